//! `pdl valve`: one valve run, or a paper scenario, with CSV trajectories and a summary.

use std::io::Write;
use std::path::PathBuf;

use clap::{Args, ValueEnum};
use pdl_core::params::{Method, Params, Profile};
use pdl_core::scenario::{ValveCase, ValveScenario};
use pdl_core::solver::stop_on_flag;
use pdl_core::valve_run;
use pdl_core::{ParamError, PdlError};
use serde_json::Value;

use crate::CliError;
use crate::atomic_file::AtomicFile;
use crate::{csv_out, summary_out};
use pdl_core::trace::{VALVE_COLUMNS, ValveTrace};

/// How to print the summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SummaryFormat {
    /// Aligned, human-readable.
    Table,
    /// One JSON object (an array of them for a scenario).
    Json,
}

/// The paper's valve scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ScenarioName {
    /// 140 mA, inlet plateaus 1.5 / 2.5 / 3.5 / 4.5 MPa.
    Fig7,
    /// 3 MPa, currents 130 / 150 / 170 / 190 mA.
    Fig9,
}

/// Flags of `pdl valve`. Precedence: defaults, then `--params`, then these flags.
#[derive(Debug, Args)]
pub struct ValveArgs {
    /// Plateau of the inlet (master-cylinder) pressure ramp (MPa) [default: 3.5].
    #[arg(long, value_name = "MPA", conflicts_with = "scenario", allow_hyphen_values = true)]
    pm_mpa: Option<f64>,
    /// Coil current, constant from t = 0 (mA) [default: 140].
    #[arg(long, value_name = "MA", conflicts_with = "scenario", allow_hyphen_values = true)]
    current_ma: Option<f64>,
    /// Start of the inlet pressure ramp (s) [default: 0.1].
    #[arg(long, value_name = "S", conflicts_with = "scenario", allow_hyphen_values = true)]
    ramp_start_s: Option<f64>,
    /// End of the inlet pressure ramp, where the plateau is reached (s) [default: 0.6].
    #[arg(long, value_name = "S", conflicts_with = "scenario", allow_hyphen_values = true)]
    ramp_end_s: Option<f64>,
    /// End of the simulation (s) [default: 1.5].
    #[arg(long, value_name = "S", conflicts_with = "scenario", allow_hyphen_values = true)]
    t_end_s: Option<f64>,
    #[command(flatten)]
    model: crate::ParamArgs,
    /// Relative tolerance (also sets the absolute one, in units of each state's scale) [default: 1e-6].
    #[arg(long, allow_hyphen_values = true)]
    rtol: Option<f64>,
    /// Integration method: rodas4, rosenbrock23, dp5, tsit5, bs3, dop853 or auto (docs/model.md
    /// §8) [default: rodas4].
    #[arg(long, value_parser = parse_method)]
    method: Option<Method>,
    /// Run a paper scenario (several runs) and print a table.
    #[arg(long, value_enum)]
    scenario: Option<ScenarioName>,
    /// Write the trajectory as CSV (a `case` column is added for a scenario).
    #[arg(long, value_name = "FILE.csv")]
    out: Option<PathBuf>,
    /// Draw the run as a PNG: core position, Δp and p_w with the static law, flow, and the
    /// core's forces against time (a scenario: its four cases in one figure, as Figs 7-10).
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
    /// Output sampling interval of the CSV and the picture (s).
    #[arg(long, value_name = "S", default_value_t = 1e-4, allow_hyphen_values = true)]
    dt_out_s: f64,
    /// Summary format.
    #[arg(long, value_enum, default_value_t = SummaryFormat::Table)]
    summary: SummaryFormat,
    /// Largest trajectory held in memory for --out (bytes); a finer --dt-out-s is refused
    /// before the run [default: 2 GiB].
    #[arg(long, value_name = "BYTES", default_value_t = pdl_core::limits::MAX_TRACE_BYTES)]
    max_trace_bytes: u64,
}

fn parse_method(s: &str) -> Result<Method, String> {
    s.parse::<Method>().map_err(|e| e.to_string())
}

/// Which flag set which parameter, so an error can name what the user typed.
struct FlagOrigin {
    path: &'static str,
    flag: &'static str,
}

/// Check a flag's own range, in the unit the user typed, before it is converted to SI.
fn check_flag(flag: &str, value: Option<f64>, unit: &str, strictly_positive: bool) -> Result<(), CliError> {
    let Some(v) = value else { return Ok(()) };
    let ok = v.is_finite() && if strictly_positive { v > 0.0 } else { v >= 0.0 };
    if ok {
        Ok(())
    } else {
        let rule = if strictly_positive { "> 0" } else { "≥ 0" };
        Err(CliError::Input(format!(
            "{flag} {v}: must be a finite number {rule} {unit}"
        )))
    }
}

fn build_params(args: &ValveArgs) -> Result<(Params, Vec<FlagOrigin>), CliError> {
    check_flag("--pm-mpa", args.pm_mpa, "MPa", false)?;
    check_flag("--current-ma", args.current_ma, "mA", false)?;
    check_flag("--ramp-start-s", args.ramp_start_s, "s", false)?;
    check_flag("--ramp-end-s", args.ramp_end_s, "s", false)?;
    check_flag("--t-end-s", args.t_end_s, "s", true)?;
    check_flag("--dt-out-s", Some(args.dt_out_s), "s", true)?;
    let mut p = args.model.load()?;
    let mut origins = Vec::new();
    let ramp_flags = args.pm_mpa.is_some() || args.ramp_start_s.is_some() || args.ramp_end_s.is_some();
    if ramp_flags {
        // The flags describe the paper's ramp; unspecified parts keep the paper's values.
        let (start, end, plateau) = match &p.inputs.pm_pa {
            Profile::Ramp {
                t_start_s, t_end_s, to, ..
            } => (*t_start_s, *t_end_s, *to),
            _ => (0.1, 0.6, 3.5e6),
        };
        p.inputs.pm_pa = Profile::Ramp {
            t_start_s: args.ramp_start_s.unwrap_or(start),
            t_end_s: args.ramp_end_s.unwrap_or(end),
            from: 0.0,
            to: args.pm_mpa.map_or(plateau, |v| v * 1e6),
        };
        origins.push(FlagOrigin {
            path: "inputs.pm_pa.to",
            flag: "--pm-mpa",
        });
        origins.push(FlagOrigin {
            path: "inputs.pm_pa.t_start_s",
            flag: "--ramp-start-s",
        });
        origins.push(FlagOrigin {
            path: "inputs.pm_pa.t_end_s",
            flag: "--ramp-end-s",
        });
    }
    if let Some(i) = args.current_ma {
        p.inputs.current_a = Profile::Constant { value: i * 1e-3 };
        origins.push(FlagOrigin {
            path: "inputs.current_a.value",
            flag: "--current-ma",
        });
    }
    if let Some(t) = args.t_end_s {
        p.inputs.t_end_s = t;
        origins.push(FlagOrigin {
            path: "inputs.t_end_s",
            flag: "--t-end-s",
        });
    }
    if let Some(r) = args.rtol {
        p.solver.rtol = r;
        p.solver.atol = r;
        origins.push(FlagOrigin {
            path: "solver.rtol",
            flag: "--rtol",
        });
    }
    if let Some(m) = args.method {
        p.solver.method = m;
    }
    Ok((p, origins))
}

fn param_error(e: ParamError, origins: &[FlagOrigin]) -> CliError {
    if let ParamError::Invalid { path, .. } = &e
        && let Some(o) = origins.iter().find(|o| o.path == path)
    {
        return CliError::Input(format!("{} ({e})", o.flag));
    }
    CliError::Input(e.to_string())
}

/// Run `pdl valve`.
pub fn run(args: &ValveArgs) -> Result<(), CliError> {
    let (params, origins) = build_params(args)?;
    params.validate().map_err(|e| param_error(e, &origins))?;
    let cases = match args.scenario {
        None => vec![ValveCase {
            label: String::new(),
            pm_plateau_pa: params.inputs.pm_pa.max_value(),
            current_a: params.inputs.current_a.max_value(),
            params,
        }],
        Some(ScenarioName::Fig7) => ValveScenario::Fig7.cases(&params),
        Some(ScenarioName::Fig9) => ValveScenario::Fig9.cases(&params),
    };
    let multi = args.scenario.is_some();
    if let Some(p) = &args.plot {
        crate::plot::check_png(p)?;
    }
    let traced = args.out.is_some() || args.plot.is_some();
    if traced {
        for case in &cases {
            ValveTrace::check_size(
                args.dt_out_s,
                case.params.inputs.t_end_s,
                args.max_trace_bytes,
                "--dt-out-s",
                "a coarser --dt-out-s, or --max-trace-bytes",
            )
            .map_err(|e| CliError::Input(e.to_string()))?;
        }
    }
    let stop = crate::signals::stop_flag();
    let mut out = args.out.as_deref().map(AtomicFile::create).transpose()?;
    let target = args.out.clone().unwrap_or_default();
    let io_err = |e: std::io::Error| crate::atomic_file::write_failed(&target, e);
    if let Some(f) = out.as_mut() {
        writeln!(f.writer(), "{}", csv_out::header(&VALVE_COLUMNS, multi)).map_err(io_err)?;
    }

    let mut summaries = Vec::with_capacity(cases.len());
    let mut pictures = Vec::new();
    for case in &cases {
        let result = if traced {
            let t = valve_run::simulate_traced(&case.params, args.dt_out_s, &mut stop_on_flag(stop));
            if let Some(f) = out.as_mut()
                && crate::signals::received().is_none()
            {
                csv_out::write_valve(&t.columns, f.writer(), multi.then_some(case.label.as_str())).map_err(io_err)?;
            }
            if args.plot.is_some() {
                pictures.push(t.columns);
            }
            t.run
        } else {
            valve_run::simulate(&case.params, &mut stop_on_flag(stop))
        };
        if let Some(sig) = crate::signals::received() {
            // The temporary file goes with `out` when this returns: nothing is left behind.
            return Err(interrupted(sig, &case.label, args.out.is_some()));
        }
        let run = match result {
            Ok(run) => run,
            Err(PdlError::Param(p)) => return Err(param_error(p, &origins)),
            // A solver fault keeps what was computed: the file holds every earlier case and this
            // one up to its last accepted step, and the error says so.
            Err(PdlError::Solver(s)) => {
                let kept = match out.take() {
                    Some(f) => {
                        f.commit()?;
                        format!("; the trajectory up to t = {} s is in {}", s.t_s(), target.display())
                    }
                    None => String::new(),
                };
                return Err(CliError::Simulation(format!("{}{s}{kept}", prefix(&case.label))));
            }
        };
        summaries.push(valve_run::summary(&run, multi.then_some(case.label.as_str())));
    }
    if let Some(sig) = crate::signals::received() {
        return Err(interrupted(sig, "", args.out.is_some()));
    }
    if let Some(f) = out {
        f.commit()?;
    }
    if let Some(path) = &args.plot {
        let labels: Vec<&str> = cases.iter().map(|c| c.label.as_str()).collect();
        crate::valve_plot::draw(path, &labels, &pictures, &summaries)?;
    }

    match (args.summary, multi) {
        (SummaryFormat::Json, false) => outln!("{}", summary_out::to_json(&summaries[0])),
        (SummaryFormat::Json, true) => outln!("{}", Value::Array(summaries.iter().map(summary_out::to_json).collect())),
        (SummaryFormat::Table, false) => summary_out::print_table(&summaries[0], &valve_run::SUMMARY),
        (SummaryFormat::Table, true) => summary_out::print_columns(&summaries, &SCENARIO_TABLE),
    }
    Ok(())
}

/// The keys a scenario's table shows, one row per case (all of them are in `--summary json`).
const SCENARIO_TABLE: [&str; 10] = [
    "case",
    "pm_plateau_mpa",
    "current_ma",
    "dp_final_mpa",
    "pw_final_mpa",
    "dp_lim_static_mpa",
    "settle_time_s",
    "openings",
    "steps",
    "wall_s",
];

/// A run stopped by a signal: what was kept (nothing: a half trajectory is not a result).
pub(crate) fn interrupted(sig: i32, label: &str, had_out: bool) -> CliError {
    CliError::Interrupted(format!(
        "{}stopped by {}{}",
        prefix(label),
        crate::signals::name(sig),
        if had_out { "; no output file was written" } else { "" }
    ))
}

fn prefix(label: &str) -> String {
    if label.is_empty() {
        String::new()
    } else {
        format!("{label}: ")
    }
}
