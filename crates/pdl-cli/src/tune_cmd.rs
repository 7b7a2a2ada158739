//! `pdl tune-pwm`: the documented grid search that tunes the PWM baseline for its own best RMSE,
//! judged at every current-regulator time constant of `--tau-ms` (docs/model.md §10.2): the
//! regulator's is an estimate, and a baseline that fails when it moves is no baseline.

use clap::Args;
use pdl_core::batch::design::{Axis, Grid};
use pdl_core::batch::{Completion, Design, Progress, RunRecord, Study, StudyScenario, execute};
use pdl_core::params::{ControllerKind, paths};
use pdl_core::scenario::BrakingScenario;

use crate::CliError;
use crate::progress::{ProgressMode, Reporter};

/// Flags of `pdl tune-pwm`. Each list is comma separated.
#[derive(Debug, Args)]
pub struct TuneArgs {
    /// PWM frequencies to try (Hz).
    #[arg(long, value_delimiter = ',', default_value = "333,500")]
    hz: Vec<f64>,
    /// Proportional gains to try (duty per MPa).
    #[arg(long, value_delimiter = ',', default_value = "4,6,8")]
    kp: Vec<f64>,
    /// Integral gains to try (duty per MPa·s).
    #[arg(long, value_delimiter = ',', default_value = "384,512,768")]
    ki: Vec<f64>,
    /// Dead bands to try (kPa).
    #[arg(long, value_delimiter = ',', default_value = "0,5")]
    deadband_kpa: Vec<f64>,
    /// Hold-state hysteresis bands to try (kPa).
    #[arg(long, value_delimiter = ',', default_value = "2,5")]
    hold_band_kpa: Vec<f64>,
    /// Current-regulator time constants (`coil.regulator_tau_s`, ms) each setting is judged at:
    /// the rank is by the worst, over them, of the mean RMSE over the three scenarios.
    #[arg(long, value_delimiter = ',', default_value = "0.3,0.4,0.5,0.6,0.8,1")]
    tau_ms: Vec<f64>,
    #[command(flatten)]
    model: crate::ParamArgs,
    /// How many of the best settings to print.
    #[arg(long, default_value_t = 10)]
    top: usize,
    /// Worker threads (default: all cores; at most 4 per core). The ranking is identical for any value.
    #[arg(long, allow_hyphen_values = true)]
    jobs: Option<u64>,
    /// Progress on stderr (the default grid is 1296 braking runs, about 2 min on 2 cores).
    #[arg(long, value_enum, default_value_t = ProgressMode::Auto)]
    progress: ProgressMode,
}

/// Run `pdl tune-pwm`: every combination on mild, medium and dynamic, as three sweeps of the
/// batch engine (threads, progress, Ctrl-C as `pdl sweep`); ranked by the worst, over the
/// regulator time constants, of the mean RMSE over the scenarios.
pub fn run(args: &TuneArgs) -> Result<(), CliError> {
    let mut base = args.model.load()?;
    base.control.controller = ControllerKind::Pwm;
    let kpa = |v: &[f64]| v.iter().map(|x| x * 1e3).collect::<Vec<f64>>();
    let axes = [
        ("control.pwm_hz", args.hz.clone()),
        ("control.pwm_kp_per_mpa", args.kp.clone()),
        ("control.pwm_ki_per_mpa_s", args.ki.clone()),
        ("control.pwm_deadband_pa", kpa(&args.deadband_kpa)),
        ("control.pwm_hold_band_pa", kpa(&args.hold_band_kpa)),
        ("coil.regulator_tau_s", args.tau_ms.iter().map(|x| x * 1e-3).collect()),
    ];
    let grid = Grid {
        axes: axes
            .iter()
            .map(|(path, values)| {
                Ok(Axis {
                    param: paths::resolve(path).map_err(|e| CliError::Input(e.to_string()))?,
                    values: values.clone(),
                })
            })
            .collect::<Result<_, CliError>>()?,
    };
    // Every value of every list must be a valid parameter on its own: bad input before any run
    // (exit 2), not a failed run (each value is checked once, not every combination).
    for (axis, flag) in grid
        .axes
        .iter()
        .zip(["--hz", "--kp", "--ki", "--deadband-kpa", "--hold-band-kpa", "--tau-ms"])
    {
        for &v in &axis.values {
            let mut p = base.clone();
            axis.param
                .set(&mut p, v)
                .and_then(|()| p.validate())
                .map_err(|e| crate::flag_error(e, flag))?;
        }
    }
    let studies = BrakingScenario::ALL
        .iter()
        .map(|sc| {
            let scenario = StudyScenario::from_name(sc.name()).map_err(|e| CliError::Input(e.to_string()))?;
            Study::new(&base, scenario, Design::Sweep(grid.clone()), vec!["rmse_mpa".into()])
                .map_err(|e| CliError::Input(e.to_string()))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let n = studies[0].len();
    let jobs = pdl_core::limits::check_jobs("--jobs", args.jobs).map_err(|e| CliError::Input(e.to_string()))?;
    let total = n * studies.len() as u64;
    let reporter = Reporter::new(args.progress, total, 0, "runs");
    let stop = crate::signals::stop_flag();
    // rmse[k][i]: scenario k, setting i.
    let mut rmse: Vec<Vec<f64>> = Vec::with_capacity(studies.len());
    for (k, study) in studies.iter().enumerate() {
        let mut col = Vec::with_capacity(n as usize);
        let mut failure: Option<String> = None;
        let offset = k as u64 * n;
        let completion = execute(
            study,
            0..n,
            jobs,
            stop,
            &mut |records: &[RunRecord]| -> Result<(), CliError> {
                for r in records {
                    match &r.outcome {
                        Ok(v) => col.push(v[0]),
                        Err(f) => {
                            col.push(f64::NAN);
                            failure.get_or_insert_with(|| {
                                let s = &r.inputs;
                                format!(
                                    "{}: {} Hz, K_p {}, K_i {}, dead band {} kPa, hold band {} kPa, τ {} ms: {}",
                                    study.scenario.name(),
                                    s[0],
                                    s[1],
                                    s[2],
                                    s[3] / 1e3,
                                    s[4] / 1e3,
                                    s[5] * 1e3,
                                    f.message
                                )
                            });
                        }
                    }
                }
                Ok(())
            },
            &mut |p| {
                reporter.update(&Progress {
                    done: p.done + offset,
                    total,
                    ..p
                })
            },
        )?;
        if let Completion::Cancelled { next } = completion {
            reporter.finish();
            return Err(CliError::Interrupted(format!(
                "stopped by {} after {} of {total} runs; nothing is ranked",
                crate::signals::received().map_or("a signal", crate::signals::name),
                offset + next
            )));
        }
        // A setting the solver cannot run is a simulation failure (exit 1), not bad input.
        if let Some(why) = failure {
            reporter.finish();
            return Err(CliError::Simulation(why));
        }
        rmse.push(col);
    }
    reporter.finish();
    // Runs are setting-major, the time constants fastest: setting i at τ j is run i n_tau + j.
    let n_tau = args.tau_ms.len();
    let settings = grid_points(&studies[0], n_tau);
    let mut results: Vec<(f64, [f64; 5], [f64; 3])> = settings
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let runs = i * n_tau..(i + 1) * n_tau;
            // Each scenario's worst over τ, and the worst over τ of the scenarios' mean.
            let worst = |k: usize| rmse[k][runs.clone()].iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let worst_mean = runs
                .clone()
                .map(|j| (rmse[0][j] + rmse[1][j] + rmse[2][j]) / 3.0)
                .fold(f64::NEG_INFINITY, f64::max);
            (worst_mean, *s, [worst(0), worst(1), worst(2)])
        })
        .collect();
    results.sort_by(|a, b| a.0.total_cmp(&b.0));
    outln!(
        "| rank | pwm_hz | kp_per_mpa | ki_per_mpa_s | deadband_kpa | hold_band_kpa | mild | medium | dynamic | worst mean RMSE (MPa) |"
    );
    outln!("|---|---|---|---|---|---|---|---|---|---|");
    for (k, (mean, s, r)) in results.iter().take(args.top).enumerate() {
        outln!(
            "| {} | {} | {} | {} | {} | {} | {:.4e} | {:.4e} | {:.4e} | {mean:.4e} |",
            k + 1,
            s[0],
            s[1],
            s[2],
            s[3] / 1e3,
            s[4] / 1e3,
            r[0],
            r[1],
            r[2]
        );
    }
    outln!(
        "(each scenario's worst RMSE over coil.regulator_tau_s = {} ms, and the worst over them of the three scenarios' mean)",
        args.tau_ms.iter().map(|t| t.to_string()).collect::<Vec<_>>().join(", ")
    );
    Ok(())
}

/// The grid's PWM settings in run order, each once (its runs at the `n_tau` time constants
/// follow one another).
fn grid_points(study: &Study, n_tau: usize) -> Vec<[f64; 5]> {
    (0..study.len())
        .step_by(n_tau.max(1))
        .map(|i| {
            let (v, _) = study.params_of(i);
            [v[0], v[1], v[2], v[3], v[4]]
        })
        .collect()
}
