//! Issue 17, item 2: the coil's driver, its heating and the magnet's saturation in the braking
//! system (docs/model.md §2 "Saturation", §9 "Warnings", §10.1 "Coil and driver").

use pdl_core::braking_run::{BrakingRun, simulate};
use pdl_core::params::{CoilDriver, CoilTemperature, ControllerKind, Params};
use pdl_core::scenario::{BrakingScenario, PEDAL_TIME_S};

fn run(sc: BrakingScenario, set: &dyn Fn(&mut Params)) -> BrakingRun {
    let mut p = sc.params(&Params::default());
    set(&mut p);
    simulate(&p, PEDAL_TIME_S, &mut ()).expect("braking run finishes")
}

#[test]
fn a_current_regulator_does_not_care_how_hot_the_coil_is_and_a_voltage_driver_does() {
    let dynamic = BrakingScenario::Dynamic;
    let hot = |p: &mut Params| p.coil.temp_c = 60.0;
    let voltage = |p: &mut Params| p.coil.driver = CoilDriver::Voltage;
    let cold = run(dynamic, &|_| {}).kpis.rmse_mpa;
    let warm = run(dynamic, &hot).kpis.rmse_mpa;
    println!("current driver: PDL {cold:.4e} MPa from 20 °C, {warm:.4e} from 60 °C");
    assert!((warm / cold - 1.0).abs() < 0.01, "{warm} vs {cold}");
    // A voltage driver calibrated at 20 °C drives a 60 °C coil 13 % short of its current ...
    let v_cold = run(dynamic, &voltage).kpis.rmse_mpa;
    let v_hot = run(dynamic, &|p| {
        voltage(p);
        hot(p);
    })
    .kpis
    .rmse_mpa;
    // ... unless it knows the coil's temperature.
    let v_measured = run(dynamic, &|p| {
        voltage(p);
        hot(p);
        p.ecu.coil_temperature = CoilTemperature::Measured;
    })
    .kpis
    .rmse_mpa;
    println!("voltage driver: {v_cold:.4e} from 20 °C, {v_hot:.4e} from 60 °C, {v_measured:.4e} measured");
    assert!(v_hot > 20.0 * v_cold, "{v_hot} vs {v_cold}");
    assert!(v_measured < 1.5 * v_cold, "{v_measured} vs {v_cold}");
}

#[test]
fn the_coil_warms_by_its_joule_heat_and_more_under_pwm_which_holds_half_an_ampere() {
    let pdl = run(BrakingScenario::Dynamic, &|_| {});
    let pwm = run(BrakingScenario::Dynamic, &|p| {
        p.control.controller = ControllerKind::Pwm
    });
    let (t_pdl, t_pwm) = (pdl.kpis.extremes.coil_temp_max_c, pwm.kpis.extremes.coil_temp_max_c);
    println!("coil warms to {t_pdl:.3} °C under PDL, {t_pwm:.3} °C under PWM");
    // An upper bound: all of 0.5 A's Joule heat in 7.4 Ω (+ a little as it warms) for the whole
    // run, none lost to the block.
    let p = Params::default();
    let bound = 0.25 * p.coil.r_ohm * 1.01 * pwm.kpis.stop_time_s.max(11.0) / p.coil.thermal_capacity_j_per_k;
    assert!(t_pdl > 20.0 && t_pwm > t_pdl + 0.5, "{t_pdl} {t_pwm}");
    assert!(t_pwm - 20.0 < bound, "{t_pwm} vs +{bound} K");
    assert!(pdl.warnings.is_empty() && pwm.warnings.is_empty(), "{:?}", pwm.warnings);
}

#[test]
fn a_current_the_supply_cannot_drive_is_limited_saturates_the_magnet_and_says_so() {
    // PWM shuts the inlet with 2 A: 14.8 V in 7.4 Ω, more than the 13.5 V supply.
    let r = run(BrakingScenario::Mild, &|p| {
        p.control.controller = ControllerKind::Pwm;
        p.control.i_close_a = 2.0;
    });
    let x = r.kpis.extremes;
    println!("{:?}; {:?}", x, r.warnings);
    assert!((x.current_max_a - 13.5 / 7.4).abs() < 0.02, "{}", x.current_max_a);
    assert!(x.supply_limited_s > 1.0, "{}", x.supply_limited_s);
    let w = r.warnings.join("; ");
    assert!(w.contains("valve.sat_current_a") && w.contains("coil.supply_v"), "{w}");
    // With more supply it reaches its 2 A.
    let r = run(BrakingScenario::Mild, &|p| {
        p.control.controller = ControllerKind::Pwm;
        p.control.i_close_a = 2.0;
        p.coil.supply_v = 24.0;
    });
    assert!((r.kpis.extremes.current_max_a - 2.0).abs() < 0.01 && r.kpis.extremes.supply_limited_s == 0.0);
}

#[test]
fn the_regulator_s_gain_error_moves_pdl_s_limit_with_its_sign() {
    // 2 % more current than commanded: the valve limits more Δp, the wheel brakes less, the car
    // stops later; 2 % less, the other way.
    let mild = BrakingScenario::Mild;
    let nominal = run(mild, &|_| {}).kpis;
    let high = run(mild, &|p| p.coil.gain_error = 0.02).kpis;
    let low = run(mild, &|p| p.coil.gain_error = -0.02).kpis;
    println!(
        "mean decel {:.4} nominal, {:.4} at +2 %, {:.4} at −2 %",
        nominal.mean_decel_mps2, high.mean_decel_mps2, low.mean_decel_mps2
    );
    assert!(high.mean_decel_mps2 < nominal.mean_decel_mps2 - 0.02);
    assert!(low.mean_decel_mps2 > nominal.mean_decel_mps2 + 0.02);
    assert!(high.rmse_mpa > 5.0 * nominal.rmse_mpa && low.rmse_mpa > 5.0 * nominal.rmse_mpa);
}
