//! `pdl tune-pwm`: the documented grid search that tunes the PWM baseline for its own best RMSE.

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
    #[arg(long, value_delimiter = ',', default_value = "125,250,333,500")]
    hz: Vec<f64>,
    /// Proportional gains to try (duty per MPa).
    #[arg(long, value_delimiter = ',', default_value = "1,1.75,2.5,4")]
    kp: Vec<f64>,
    /// Integral gains to try (duty per MPa·s).
    #[arg(long, value_delimiter = ',', default_value = "64,96,128")]
    ki: Vec<f64>,
    /// Dead bands to try (kPa).
    #[arg(long, value_delimiter = ',', default_value = "0,5")]
    deadband_kpa: Vec<f64>,
    /// Hold-state hysteresis bands to try (kPa).
    #[arg(long, value_delimiter = ',', default_value = "15,25,35")]
    hold_band_kpa: Vec<f64>,
    #[command(flatten)]
    model: crate::ParamArgs,
    /// How many of the best settings to print.
    #[arg(long, default_value_t = 10)]
    top: usize,
    /// Worker threads (default: all cores; at most 4 per core). The ranking is identical for any value.
    #[arg(long, allow_hyphen_values = true)]
    jobs: Option<u64>,
    /// Progress on stderr (the default grid is 864 braking runs, about 45 s on 2 cores).
    #[arg(long, value_enum, default_value_t = ProgressMode::Auto)]
    progress: ProgressMode,
}

/// Run `pdl tune-pwm`: every combination on mild, medium and dynamic, as three sweeps of the
/// batch engine (threads, progress, Ctrl-C as `pdl sweep`); ranked by mean RMSE.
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
                                    "{}: {} Hz, K_p {}, K_i {}, dead band {} kPa, hold band {} kPa: {}",
                                    study.scenario.name(),
                                    s[0],
                                    s[1],
                                    s[2],
                                    s[3] / 1e3,
                                    s[4] / 1e3,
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
    let settings = grid_points(&studies[0]);
    let mut results: Vec<(f64, [f64; 5], [f64; 3])> = settings
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let r = [rmse[0][i], rmse[1][i], rmse[2][i]];
            (r.iter().sum::<f64>() / 3.0, *s, r)
        })
        .collect();
    results.sort_by(|a, b| a.0.total_cmp(&b.0));
    outln!(
        "| rank | pwm_hz | kp_per_mpa | ki_per_mpa_s | deadband_kpa | hold_band_kpa | mild | medium | dynamic | mean RMSE (MPa) |"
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
    Ok(())
}

/// The grid's settings in run order, as the study gives them to its runs.
fn grid_points(study: &Study) -> Vec<[f64; 5]> {
    (0..study.len())
        .map(|i| {
            let (v, _) = study.params_of(i);
            [v[0], v[1], v[2], v[3], v[4]]
        })
        .collect()
}
