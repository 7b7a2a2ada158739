//! Issue 17, item 5: PDL with a wheel-pressure sensor (`control.pdl_feedback = "measured"`,
//! docs/model.md §10.8) learns the error of its law that the sensorless PDL carries.

use pdl_core::braking_run::{simulate, simulate_traced};
use pdl_core::params::{Params, PdlFeedback};
use pdl_core::scenario::{BrakingScenario, PEDAL_TIME_S};

fn mild(ki_factor: f64, feedback: PdlFeedback) -> Params {
    let mut p = BrakingScenario::Mild.params(&Params::default());
    p.valve.ki *= ki_factor;
    p.control.pdl_feedback = feedback;
    p
}

fn rmse(p: &Params) -> f64 {
    simulate(p, PEDAL_TIME_S, &mut ()).expect("a braking run").kpis.rmse_mpa
}

/// Mean commanded inlet current over the stop (mA).
fn mean_command_ma(p: &Params) -> f64 {
    let run = simulate_traced(p, PEDAL_TIME_S, &mut ());
    run.run.expect("a braking run");
    let i = &run.columns.i_cmd_ma;
    i.iter().sum::<f64>() / i.len() as f64
}

#[test]
fn a_sensor_brings_an_off_nominal_valve_back_and_costs_the_nominal_one_nothing() {
    let nominal_open = rmse(&mild(1.0, PdlFeedback::Off));
    let nominal_fb = rmse(&mild(1.0, PdlFeedback::Measured));
    let weak_open = rmse(&mild(0.97, PdlFeedback::Off));
    let weak_fb = rmse(&mild(0.97, PdlFeedback::Measured));
    let strong_open = rmse(&mild(1.03, PdlFeedback::Off));
    let strong_fb = rmse(&mild(1.03, PdlFeedback::Measured));
    println!(
        "mild RMSE, open loop / with the sensor: nominal {nominal_open:.3e} / {nominal_fb:.3e}, K_i −3 % {weak_open:.3e} / {weak_fb:.3e}, +3 % {strong_open:.3e} / {strong_fb:.3e}"
    );
    assert!(nominal_fb < 1.05 * nominal_open, "{nominal_fb} vs {nominal_open}");
    assert!(weak_fb < weak_open / 5.0, "{weak_fb} vs {weak_open}");
    assert!(strong_fb < 0.75 * strong_open, "{strong_fb} vs {strong_open}");
}

#[test]
fn the_correction_has_the_sign_of_the_law_error() {
    // A weak magnet (K_i −3 %) limits less Δp at the ECU's current: the sensor sees it and the
    // controller commands more current; a strong one, less.
    let open = mean_command_ma(&mild(1.0, PdlFeedback::Off));
    let weak = mean_command_ma(&mild(0.97, PdlFeedback::Measured));
    let strong = mean_command_ma(&mild(1.03, PdlFeedback::Measured));
    let weak_open = mean_command_ma(&mild(0.97, PdlFeedback::Off));
    println!(
        "mean command: nominal open {open:.2} mA, weak open {weak_open:.2}, weak with the sensor {weak:.2}, strong {strong:.2}"
    );
    assert!(weak > weak_open + 0.5, "{weak} vs {weak_open}");
    assert!(strong < open - 0.5, "{strong} vs {open}");
}
