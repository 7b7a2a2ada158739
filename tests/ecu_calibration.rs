//! Issue 17: the ECU's calibration apart from the plant, and end-of-line calibration that
//! brings an off-nominal valve back (docs/model.md §10.4-10.5).

mod presets;

use pdl_core::fit::{StaticPoint, fit_static};
use pdl_core::params::{Params, Profile};
use pdl_core::scenario::{BrakingScenario, PEDAL_TIME_S};

/// A valve off nominal as a production spread makes it: `K_i` −4 %, `x_0` +0.05 mm.
fn off_nominal(p: &mut Params) {
    p.valve.ki *= 0.96;
    p.valve.x0 += 0.05e-3;
}

/// The end-of-line measurement: the limited Δp the valve settles at, inlet ramped slowly to
/// 6 MPa at each current, with a deterministic 5 kPa (RMS) measurement noise.
fn measure(plant: &Params) -> Vec<StaticPoint> {
    (0..10)
        .map(|k| {
            let current_a = 0.12 + 0.01 * k as f64;
            let mut p = plant.clone();
            p.inputs.current_a = Profile::Constant { value: current_a };
            p.inputs.pm_pa = Profile::Ramp {
                t_start_s: 0.1,
                t_end_s: 3.1,
                from: 0.0,
                to: 6e6,
            };
            p.inputs.t_end_s = 3.5;
            let run = pdl_core::valve_run::simulate(&p, &mut ()).expect("valve run");
            let noise_pa = 5e3 * std::f64::consts::SQRT_2 * (2.399_963 * k as f64 + 0.7).sin();
            StaticPoint {
                current_a,
                dp_pa: run.kpis.dp_final_pa + noise_pa,
            }
        })
        .collect()
}

#[test]
fn the_static_fit_recovers_an_off_nominal_valve_within_its_standard_errors() {
    // The flat valve throttles to its limit, so its settled Δp is the static curve.
    let mut plant = presets::flat_valve();
    off_nominal(&mut plant);
    let fit = fit_static(&measure(&plant), &plant.ecu).expect("a fit");
    let (ki, x0) = (plant.valve.ki, plant.valve.x0);
    println!(
        "K_i {:.5} ± {:.2e} (true {ki:.5}), x_0 {:.6e} ± {:.1e} (true {x0:e}), R² {:.6}, RMS {:.0} Pa",
        fit.ki_n_per_a, fit.ki_se_n_per_a, fit.x0_m, fit.x0_se_m, fit.r2, fit.residual_rms_pa
    );
    assert!(
        (fit.ki_n_per_a - ki).abs() < 2.0 * fit.ki_se_n_per_a,
        "K_i {}",
        fit.ki_n_per_a
    );
    assert!((fit.x0_m - x0).abs() < 2.0 * fit.x0_se_m, "x_0 {}", fit.x0_m);
    assert!((fit.ki_n_per_a / ki - 1.0).abs() < 0.01);
    // The law's offset, k_s (x_0 + x_m) / A_s, within 1 % too.
    let offset = |x0: f64| plant.valve.ks * (x0 + plant.valve.xm);
    assert!((offset(fit.x0_m) / offset(x0) - 1.0).abs() < 0.01);
    assert!(fit.r2 > 0.999 && fit.residual_rms_pa < 8e3);
}

#[test]
fn an_end_of_line_calibrated_ecu_drives_an_off_nominal_valve_as_well_as_the_nominal_one() {
    let mut plant = presets::flat_valve();
    off_nominal(&mut plant);
    let fit = fit_static(&measure(&plant), &plant.ecu).expect("a fit");
    let mild = |set: &dyn Fn(&mut Params)| {
        let mut p = BrakingScenario::Mild.params(&Params::default());
        set(&mut p);
        pdl_core::braking_run::simulate(&p, PEDAL_TIME_S, &mut ())
            .expect("braking run")
            .kpis
            .rmse_mpa
    };
    let nominal = mild(&|_| {});
    let uncalibrated = mild(&off_nominal);
    let calibrated = mild(&|p| {
        off_nominal(p);
        (p.ecu.ki, p.ecu.x0) = (fit.ki_n_per_a, fit.x0_m);
    });
    println!("nominal {nominal:.3e}, off-nominal valve {uncalibrated:.3e}, calibrated {calibrated:.3e} MPa");
    assert!(uncalibrated > 10.0 * nominal);
    assert!(calibrated < 1.5 * nominal, "{calibrated} vs {nominal}");
}
