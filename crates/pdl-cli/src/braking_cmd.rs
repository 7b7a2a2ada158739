//! `pdl braking` and `pdl compare`: braking runs of the whole regenerative system.

use std::path::PathBuf;

use clap::Args;
use pdl_core::braking_run::{self, BrakingRun};
use pdl_core::params::{ControllerKind, Params};
use pdl_core::scenario::{self, BrakingScenario, Pedal};
use pdl_core::solver::stop_on_flag;
use pdl_core::trace::{BrakingColumns, BrakingTrace};
use pdl_core::{ParamError, PdlError};
use serde_json::{Value, json};

use crate::CliError;
use crate::atomic_file::AtomicFile;
use crate::summary_out;
use crate::valve_cmd::SummaryFormat;

/// Flags of `pdl braking`.
#[derive(Debug, Args)]
pub struct BrakingArgs {
    /// `mild`, `medium`, `dynamic`, or a pedal CSV file with columns `t_s,pm_mpa`.
    #[arg(long, default_value = "mild")]
    scenario: String,
    /// Valve modulation: pdl (the paper's method) or pwm (the tuned baseline).
    #[arg(long, default_value = "pdl", value_parser = parse_controller)]
    controller: ControllerKind,
    #[command(flatten)]
    model: crate::ParamArgs,
    /// Write the run at the ECU rate as CSV.
    #[arg(long, value_name = "FILE.csv")]
    out: Option<PathBuf>,
    /// Summary format.
    #[arg(long, value_enum, default_value_t = SummaryFormat::Table)]
    summary: SummaryFormat,
    /// Draw speed, pressures and coil current against time as a PNG.
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
    /// Largest trace held in memory for --out/--plot (bytes); a longer run is refused before
    /// it starts [default: 2 GiB].
    #[arg(long, value_name = "BYTES", default_value_t = pdl_core::limits::MAX_TRACE_BYTES)]
    max_trace_bytes: u64,
    /// Re-run the plant offline on the commands of a `pdl plant --messages` log (the same
    /// --scenario and parameters as the plant's): it reproduces the plant's trace.
    #[arg(long, value_name = "MESSAGES.csv")]
    replay: Option<PathBuf>,
}

/// Flags of `pdl compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    #[command(flatten)]
    model: crate::ParamArgs,
    /// Print JSON instead of the markdown table.
    #[arg(long)]
    json: bool,
    /// With tolerances (`--tol`, `--tolerances`): Table 3 over a Monte Carlo of the plant, each
    /// unit with the ECU nominal and end-of-line calibrated, as P5 / P50 / P95 (docs/model.md §10.6).
    #[command(flatten)]
    design: crate::study_cmd::McDesignArgs,
    #[command(flatten)]
    run: crate::study_cmd::RunArgs,
}

fn parse_controller(s: &str) -> Result<ControllerKind, String> {
    s.parse::<ControllerKind>().map_err(|e| e.to_string())
}

/// The pedal of `--scenario` ([`scenario::pedal`]); an error names the flag.
fn pedal(name: &str) -> Result<Pedal, CliError> {
    scenario::pedal(name).map_err(|e| crate::flag_error(e, "--scenario"))
}

fn run_one(base: &Params, pedal: &Pedal, controller: ControllerKind) -> Result<BrakingRun, CliError> {
    let p = run_params(base, pedal, controller)?;
    let result = simulate(&p, pedal);
    if let Some(sig) = crate::signals::received() {
        return Err(crate::valve_cmd::interrupted(sig, &pedal.label, false));
    }
    result.map_err(|e| run_error(pedal, e, ""))
}

/// The parameters of a run of `pedal` with `controller` over `base`, validated.
fn run_params(base: &Params, pedal: &Pedal, controller: ControllerKind) -> Result<Params, CliError> {
    let mut p = scenario::with_pedal(base, pedal.profile.clone());
    p.control.controller = controller;
    p.validate().map_err(param_err)?;
    Ok(p)
}

/// The run, stoppable by a signal; the caller reports a fault or an interruption.
fn simulate(p: &Params, pedal: &Pedal) -> Result<BrakingRun, PdlError> {
    braking_run::simulate(p, pedal.pedal_time_s, &mut stop_on_flag(crate::signals::stop_flag()))
}

/// A failed run as the CLI reports it; `kept` says where its partial trajectory went.
fn run_error(pedal: &Pedal, e: PdlError, kept: &str) -> CliError {
    match e {
        PdlError::Param(p) => param_err(p),
        PdlError::Solver(s) => CliError::Simulation(format!("{}: {s}{kept}", pedal.label)),
    }
}

fn param_err(e: ParamError) -> CliError {
    CliError::Input(e.to_string())
}

/// The paper's Figure 14-16 panels, each curve named by its trajectory column's meaning.
fn panels(c: &BrakingColumns) -> Vec<crate::plot::Panel> {
    use crate::plot::{PALETTE, Panel, Series, Style};
    let pts = |ys: &[f64]| c.t_s.iter().copied().zip(ys.iter().copied()).collect::<Vec<_>>();
    let one = |name: &str, k: usize, ys: &[f64]| Series {
        name: name.to_string(),
        color: PALETTE[k],
        points: pts(ys),
        style: Style::Line,
    };
    let t = "time (s)";
    vec![
        Panel::curves("Vehicle speed", t, "speed (km/h)", vec![one("v", 0, &c.v_kmh)]),
        Panel::curves(
            "Driver demand and equivalent pressure",
            t,
            "pressure (MPa)",
            vec![
                one("p_m (demand)", 0, &c.pm_mpa),
                one("p_equiv = p_regen + p_w", 3, &c.p_equiv_mpa),
            ],
        ),
        Panel::curves(
            "Master and wheel cylinder",
            t,
            "pressure (MPa)",
            vec![one("p_m", 0, &c.pm_mpa), one("p_w", 1, &c.pw_mpa)],
        ),
        Panel::curves(
            "Regenerative braking, equivalent pressure",
            t,
            "pressure (MPa)",
            vec![one("p_regen", 2, &c.p_regen_mpa)],
        ),
        Panel::curves(
            "Inlet coil current",
            t,
            "current (mA)",
            vec![one("I_cmd (command)", 0, &c.i_cmd_ma), one("I", 3, &c.i_ma)],
        ),
        Panel::curves(
            "Inlet coil temperature",
            t,
            "temperature (°C)",
            vec![one("T_coil", 4, &c.t_coil_c)],
        ),
    ]
}

/// Run `pdl braking`.
pub fn run(args: &BrakingArgs) -> Result<(), CliError> {
    let base = args.model.load()?;
    let pedal = pedal(&args.scenario)?;
    let controller = args.controller;
    if let Some(p) = &args.plot {
        crate::plot::check_png(p)?;
    }
    let p = run_params(&base, &pedal, controller)?;
    let traced = args.out.is_some() || args.plot.is_some();
    if traced {
        BrakingTrace::check_size(
            &p,
            args.max_trace_bytes,
            "a lower control.sample_hz, or --max-trace-bytes",
        )
        .map_err(|e| CliError::Input(e.to_string()))?;
    }
    let replay = match &args.replay {
        None => None,
        Some(path) => {
            let flag = format!("--replay {}", path.display());
            let text = pdl_core::limits::read_input(path, &flag).map_err(|e| CliError::Input(e.to_string()))?;
            Some(pdl_hil::log::read_commands(&text).map_err(|e| CliError::Input(format!("{flag}: {e}")))?)
        }
    };
    let mut out = args.out.as_deref().map(AtomicFile::create).transpose()?;
    let (result, columns) = if let Some(commands) = &replay {
        match pdl_core::plant::replay(&p, pedal.pedal_time_s, commands) {
            Ok(t) => (t.run, t.columns),
            Err(e) => (Err(e), BrakingColumns::default()),
        }
    } else if traced {
        let t = braking_run::simulate_traced(&p, pedal.pedal_time_s, &mut stop_on_flag(crate::signals::stop_flag()));
        (t.run, t.columns)
    } else {
        (simulate(&p, &pedal), BrakingColumns::default())
    };
    if let Some(sig) = crate::signals::received() {
        // The temporary file goes with `out` when this returns: nothing is left behind.
        return Err(crate::valve_cmd::interrupted(sig, &pedal.label, args.out.is_some()));
    }
    if let Some(f) = out.as_mut() {
        crate::csv_out::write_braking(&columns, f.writer())
            .map_err(|e| crate::atomic_file::write_failed(f.target(), e))?;
    }
    // A solver fault keeps what was computed: `--out` holds the trajectory up to the last
    // accepted step, and the error says so.
    let run = match result {
        Ok(run) => run,
        Err(PdlError::Solver(s)) if out.is_some() => {
            let f = out.take().expect("checked");
            let target = f.target().display().to_string();
            f.commit()?;
            let kept = format!("; the trajectory up to t = {} s is in {target}", s.t_s());
            return Err(run_error(&pedal, PdlError::Solver(s), &kept));
        }
        Err(e) => return Err(run_error(&pedal, e, "")),
    };
    if let Some(path) = &args.plot {
        let name = controller.name().to_uppercase();
        let title = format!(
            "{} braking, {name}: RMSE {:.2e} MPa, mean deceleration {:.2} m/s²",
            pedal.label, run.kpis.rmse_mpa, run.kpis.mean_decel_mps2
        );
        crate::plot::draw(path, &title, &panels(&columns))?;
    }
    if let Some(sig) = crate::signals::received() {
        return Err(crate::valve_cmd::interrupted(sig, &pedal.label, args.out.is_some()));
    }
    if let Some(f) = out {
        f.commit()?;
    }
    let summary = braking_run::summary(&run, &pedal.label);
    match args.summary {
        SummaryFormat::Json => outln!("{}", summary_out::to_json(&summary)),
        SummaryFormat::Table => summary_out::print_table(&summary, &braking_run::SUMMARY),
    }
    Ok(())
}

/// Run `pdl compare`: Table 3 of the paper beside ours.
pub fn compare(args: &CompareArgs) -> Result<(), CliError> {
    let base = args.model.load()?;
    if args.design.any() {
        let format = if args.json {
            crate::study_cmd::StudyFormat::Json
        } else {
            crate::study_cmd::StudyFormat::Table
        };
        return crate::study_cmd::robustness(&base, &args.design, &args.run, format);
    }
    if let Some(flag) = args.run.given().or(args.design.samples_given()) {
        return Err(CliError::Input(format!(
            "{flag} applies to a study over tolerances: give --tol PATH=DIST:TOL or --tolerances FILE.toml"
        )));
    }
    let mut rows = Vec::new();
    for sc in BrakingScenario::ALL {
        let pedal = pedal(sc.name())?;
        let pwm = run_one(&base, &pedal, ControllerKind::Pwm)?;
        let pdl = run_one(&base, &pedal, ControllerKind::Pdl)?;
        rows.push((sc, pwm, pdl));
    }
    if args.json {
        let v: Vec<Value> = rows
            .iter()
            .map(|(sc, pwm, pdl)| {
                let ((pwm_decel, pwm_rmse), (pdl_decel, pdl_rmse)) = sc.paper_table3();
                json!({
                    "scenario": sc.name(),
                    "pwm": summary_out::to_json(&braking_run::summary(pwm, sc.name())),
                    "pdl": summary_out::to_json(&braking_run::summary(pdl, sc.name())),
                    "improvement": 1.0 - pdl.kpis.rmse_mpa / pwm.kpis.rmse_mpa,
                    "paper": {"pwm_mean_decel_mps2": pwm_decel, "pwm_rmse_mpa": pwm_rmse,
                              "pdl_mean_decel_mps2": pdl_decel, "pdl_rmse_mpa": pdl_rmse,
                              "improvement": 1.0 - pdl_rmse / pwm_rmse},
                })
            })
            .collect();
        outln!("{}", Value::Array(v));
        return Ok(());
    }
    outln!("| scenario | controller | mean decel (m/s²) | paper | RMSE (MPa) | paper | improvement | paper |");
    outln!("|---|---|---|---|---|---|---|---|");
    for (sc, pwm, pdl) in &rows {
        let ((pwm_decel, pwm_rmse), (pdl_decel, pdl_rmse)) = sc.paper_table3();
        outln!(
            "| {} | PWM | {:.3} | {:.3} | {:.3e} | {:.3e} | | |",
            sc.name(),
            pwm.kpis.mean_decel_mps2,
            pwm_decel,
            pwm.kpis.rmse_mpa,
            pwm_rmse
        );
        outln!(
            "| {} | PDL | {:.3} | {:.3} | {:.3e} | {:.3e} | {:.2} % | {:.2} % |",
            sc.name(),
            pdl.kpis.mean_decel_mps2,
            pdl_decel,
            pdl.kpis.rmse_mpa,
            pdl_rmse,
            100.0 * (1.0 - pdl.kpis.rmse_mpa / pwm.kpis.rmse_mpa),
            100.0 * (1.0 - pdl_rmse / pwm_rmse)
        );
    }
    Ok(())
}
