//! `pdl tune-pwm`: the documented grid search that tunes the PWM baseline for its own best RMSE.

use clap::Args;
use pdl_core::braking_run::simulate;
use pdl_core::params::ControllerKind;
use pdl_core::scenario::{BrakingScenario, PEDAL_TIME_S};

use crate::CliError;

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
    #[arg(long, value_delimiter = ',', default_value = "64,128,192")]
    ki: Vec<f64>,
    /// Dead bands to try (kPa).
    #[arg(long, value_delimiter = ',', default_value = "0,5")]
    deadband_kpa: Vec<f64>,
    /// Hold-state hysteresis bands to try (kPa).
    #[arg(long, value_delimiter = ',', default_value = "20,30,40")]
    hold_band_kpa: Vec<f64>,
    #[command(flatten)]
    model: crate::ParamArgs,
    /// How many of the best settings to print.
    #[arg(long, default_value_t = 10)]
    top: usize,
}

/// One point of the grid: `[pwm_hz, kp_per_mpa, ki_per_mpa_s, deadband_kpa, hold_band_kpa]`.
type Setting = [f64; 5];

/// Run `pdl tune-pwm`: every combination on mild, medium and dynamic; ranked by mean RMSE.
pub fn run(args: &TuneArgs) -> Result<(), CliError> {
    let base = args.model.load()?;
    let mut grid: Vec<Setting> = Vec::new();
    for &hz in &args.hz {
        for &kp in &args.kp {
            for &ki in &args.ki {
                for &db in &args.deadband_kpa {
                    for &hb in &args.hold_band_kpa {
                        grid.push([hz, kp, ki, db, hb]);
                    }
                }
            }
        }
    }
    let evaluate = |s: &Setting| -> Result<[f64; 3], CliError> {
        let mut p = base.clone();
        p.control.controller = ControllerKind::Pwm;
        p.control.pwm_hz = s[0];
        p.control.pwm_kp_per_mpa = s[1];
        p.control.pwm_ki_per_mpa_s = s[2];
        p.control.pwm_deadband_pa = s[3] * 1e3;
        p.control.pwm_hold_band_pa = s[4] * 1e3;
        let mut rmse = [0.0; 3];
        for (r, sc) in rmse.iter_mut().zip(BrakingScenario::ALL) {
            let run = simulate(&sc.params(&p), PEDAL_TIME_S, &mut ()).map_err(|e| {
                CliError::Input(format!(
                    "{} Hz, K_p {}, K_i {}, dead band {} kPa, hold band {} kPa: {e}",
                    s[0], s[1], s[2], s[3], s[4]
                ))
            })?;
            *r = run.kpis.rmse_mpa;
        }
        Ok(rmse)
    };
    // Settings are independent: split the grid over the cores (each result keeps its index, so
    // the ranking does not depend on the thread count).
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(grid.len().max(1));
    let chunk = grid.len().div_ceil(threads).max(1);
    let rmses: Vec<Result<[f64; 3], CliError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = grid
            .chunks(chunk)
            .map(|part| scope.spawn(|| part.iter().map(evaluate).collect::<Vec<_>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a tuning thread panicked"))
            .collect()
    });
    let mut results = Vec::with_capacity(grid.len());
    for (s, r) in grid.iter().zip(rmses) {
        let r = r?;
        results.push((r.iter().sum::<f64>() / 3.0, *s, r));
    }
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
            s[3],
            s[4],
            r[0],
            r[1],
            r[2]
        );
    }
    Ok(())
}
