//! Issue 17: the ECU's calibration apart from the plant, and end-of-line calibration that
//! brings an off-nominal valve back (docs/model.md §10.4-10.5).

mod presets;

use pdl_core::fit::{StaticPoint, fit_static};
use pdl_core::params::Params;
use pdl_core::scenario::{BrakingScenario, PEDAL_TIME_S};

/// A valve off nominal as a production spread makes it: `K_i` −4 %, `x_0` +0.05 mm.
fn off_nominal(p: &mut Params) {
    p.valve.ki *= 0.96;
    p.valve.x0 += 0.05e-3;
}

/// The end-of-line measurement: the rig's settled Δp at its ten currents (120-210 mA, a slow
/// ramp to 6 MPa; `fit::end_of_line_points`) with a deterministic 5 kPa (RMS) measurement noise.
fn measure(plant: &Params) -> Vec<StaticPoint> {
    pdl_core::fit::end_of_line_points(plant)
        .expect("valve runs")
        .into_iter()
        .enumerate()
        .map(|(k, pt)| StaticPoint {
            dp_pa: pt.dp_pa + 5e3 * std::f64::consts::SQRT_2 * (2.399_963 * k as f64 + 0.7).sin(),
            ..pt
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

#[test]
fn table3_under_tolerances_calibrates_each_unit_on_its_own_sweep() {
    use pdl_core::batch::{Design, MonteCarlo, Sampling, Study, StudyScenario, Tolerance};
    let base = Params::default();
    let tolerances = vec![Tolerance::parse("valve.ki=norm:5%", &base).unwrap()];
    let metrics = ["mild_pdl_rmse_mpa", "mild_pdl_eol_rmse_mpa", "eol_ki_n_per_a"].map(String::from);
    let design = Design::MonteCarlo(MonteCarlo {
        tolerances,
        samples: 3,
        seed: 1,
        sampling: Sampling::Random,
    });
    let study = Study::new(&base, StudyScenario::Table3, design, metrics.to_vec()).unwrap();
    let nominal = study.scenario.run(&study.nominal, &study.metrics).unwrap();
    // The rig's fit of the nominal unit is not the law's K_i (the modulating valve re-seats a
    // little below it), but it is the unit's own: its ratio to the plant's K_i is the same for
    // every unit.
    let ratio0 = nominal[2] / base.valve.ki;
    for i in 0..study.len() {
        let r = study.run(i);
        let v = r.outcome.expect("the unit runs");
        let ki = r.inputs[0];
        println!(
            "unit {i}: K_i {ki:.4} ({:+.2} %), fitted {:.4}; PDL mild nominal ECU {:.3e}, calibrated {:.3e} (nominal unit {:.3e})",
            100.0 * (ki / base.valve.ki - 1.0),
            v[2],
            v[0],
            v[1],
            nominal[0]
        );
        assert!((v[2] / ki / ratio0 - 1.0).abs() < 5e-3, "fitted {} for K_i {ki}", v[2]);
        // Calibrated on its own sweep, every unit brakes about as well as the nominal one ...
        assert!(v[1] < 1.5 * nominal[0], "{} vs {}", v[1], nominal[0]);
        // ... and one more than 1 % off brakes much worse with the nominal ECU.
        if (ki / base.valve.ki - 1.0).abs() > 0.01 {
            assert!(v[0] > 2.0 * nominal[0], "{} vs {}", v[0], nominal[0]);
        }
    }
}
