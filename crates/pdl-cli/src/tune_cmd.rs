//! `pdl tune-pwm`: the documented grid search that tunes the PWM baseline for its own best RMSE.

use std::path::PathBuf;

use clap::Args;
use pdl_core::hil_run::simulate;
use pdl_core::params::ControllerKind;
use pdl_core::scenario::{BrakeScenario, PEDAL_TIME_S};

use crate::{CliError, load_params};

/// Flags of `pdl tune-pwm`. Each list is comma separated.
#[derive(Debug, Args)]
pub struct TuneArgs {
    /// PWM frequencies to try (Hz).
    #[arg(long, value_delimiter = ',', default_value = "125,250,333,500")]
    hz: Vec<f64>,
    /// Proportional gains to try (duty per MPa).
    #[arg(long, value_delimiter = ',', default_value = "2,4,8")]
    kp: Vec<f64>,
    /// Integral gains to try (duty per MPa·s).
    #[arg(long, value_delimiter = ',', default_value = "32,64,128")]
    ki: Vec<f64>,
    /// Dead bands to try (kPa).
    #[arg(long, value_delimiter = ',', default_value = "0,5")]
    deadband_kpa: Vec<f64>,
    /// Parameter file (TOML) for the plant.
    #[arg(long, value_name = "FILE.toml")]
    params: Option<PathBuf>,
    /// How many of the best settings to print.
    #[arg(long, default_value_t = 10)]
    top: usize,
}

/// Run `pdl tune-pwm`: every combination on mild, medium and dynamic; ranked by mean RMSE.
pub fn run(args: &TuneArgs) -> Result<(), CliError> {
    let base = load_params(args.params.as_deref())?;
    let mut results = Vec::new();
    for &hz in &args.hz {
        for &kp in &args.kp {
            for &ki in &args.ki {
                for &db in &args.deadband_kpa {
                    let mut p = base.clone();
                    p.control.controller = ControllerKind::Pwm;
                    p.control.pwm_hz = hz;
                    p.control.pwm_kp_per_mpa = kp;
                    p.control.pwm_ki_per_mpa_s = ki;
                    p.control.pwm_deadband_pa = db * 1e3;
                    let mut rmse = [0.0; 3];
                    for (r, sc) in rmse.iter_mut().zip(BrakeScenario::ALL) {
                        let run = simulate(&sc.params(&p), PEDAL_TIME_S, &mut ())
                            .map_err(|e| CliError::Input(format!("{hz} Hz, K_p {kp}, K_i {ki}: {e}")))?;
                        *r = run.kpis.rmse_mpa;
                    }
                    results.push((rmse.iter().sum::<f64>() / 3.0, hz, kp, ki, db, rmse));
                }
            }
        }
    }
    results.sort_by(|a, b| a.0.total_cmp(&b.0));
    println!(
        "| rank | pwm_hz | kp_per_mpa | ki_per_mpa_s | deadband_kpa | mild | medium | dynamic | mean RMSE (MPa) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for (k, (mean, hz, kp, ki, db, r)) in results.iter().take(args.top).enumerate() {
        println!(
            "| {} | {hz} | {kp} | {ki} | {db} | {:.4e} | {:.4e} | {:.4e} | {mean:.4e} |",
            k + 1,
            r[0],
            r[1],
            r[2]
        );
    }
    Ok(())
}
