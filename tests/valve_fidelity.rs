//! The paper's statements about its Figs 7-10, one test each, on the default valve, which
//! modulates as the paper's does (docs/model.md §7). Each asserts the direction the paper
//! states with a margin, so a sign flip in the physics fails it.

mod presets;

use pdl_core::params::Params;
use pdl_core::scenario::ValveScenario;
use pdl_core::valve_run::simulate;

use pdl_core::metrics::valve::ValveKpis;

fn modulating() -> Params {
    Params::default()
}

/// One KPI of each case of a scenario on the default valve.
fn each(scenario: ValveScenario, kpi: impl Fn(&ValveKpis) -> f64) -> Vec<f64> {
    cases(scenario, &modulating()).iter().map(kpi).collect()
}

fn cases(scenario: ValveScenario, base: &Params) -> Vec<ValveKpis> {
    scenario
        .cases(base)
        .iter()
        .map(|c| simulate(&c.params, &mut ()).expect("run finishes").kpis)
        .collect()
}

#[test]
fn fig7_the_limited_dp_levels_off_at_the_static_law_whatever_the_inlet_pressure() {
    for base in [presets::flat_valve(), modulating()] {
        for k in cases(ValveScenario::Fig7, &base) {
            let err = k.dp_final_pa / k.dp_lim_static_pa - 1.0;
            assert!(err.abs() < 0.05, "{:?}: {err}", base.valve.magnet);
        }
    }
}

#[test]
fn fig7_the_outlet_pressures_are_the_inlet_less_the_same_limit() {
    // The paper: outlet 0.3 / 1.3 / 2.3 / 3.3 MPa for inlets 1.5 / 2.5 / 3.5 / 4.5 MPa.
    let k = cases(ValveScenario::Fig7, &modulating());
    for (k, paper_mpa) in k.iter().zip([0.3, 1.3, 2.3, 3.3]) {
        assert!(
            (k.pw_final_pa * 1e-6 - paper_mpa).abs() < 0.1,
            "{} MPa",
            k.pw_final_pa * 1e-6
        );
    }
}

#[test]
fn fig8_the_core_opens_and_closes_repeatedly_while_the_inlet_ramps() {
    let k = cases(ValveScenario::Fig7, &modulating());
    for k in &k[1..] {
        assert!(k.openings >= 10, "{} openings", k.openings);
        assert!(k.seat_contacts >= k.openings);
    }
    // More cycles at a higher inlet pressure (a faster ramp to follow).
    assert!(k[1].openings < k[2].openings && k[2].openings < k[3].openings);
}

#[test]
fn fig8_the_fully_open_period_grows_with_the_inlet_pressure() {
    let open: Vec<f64> = each(ValveScenario::Fig7, |k| k.full_open_time_s);
    assert!(open[0] <= open[1] && open[1] < open[2] && open[2] < open[3], "{open:?}");
    assert!(open[3] > 2.0 * open[2] && open[3] > 5e-3, "{open:?}");
}

#[test]
fn fig8_a_higher_inlet_pressure_opens_the_core_wider() {
    // The cases that modulate (the 1.5 MPa core opens once): the median peak opening of the
    // cycles, 9.6 / 14.2 / 18.7 µm.
    let peak: Vec<f64> = each(ValveScenario::Fig7, |k| k.peak_opening_m)[1..].to_vec();
    assert!(peak.windows(2).all(|w| w[1] > 1.2 * w[0]), "{peak:?}");
}

#[test]
fn fig8_the_pressure_overshoot_grows_with_the_inlet_pressure() {
    let over: Vec<f64> = each(ValveScenario::Fig7, |k| k.overshoot_pa);
    assert!(over.windows(2).all(|w| w[0] < w[1]), "{over:?}");
}

#[test]
fn fig9_a_larger_current_limits_a_larger_dp_so_the_outlet_falls_from_2_1_to_0_7_mpa() {
    let k = cases(ValveScenario::Fig9, &modulating());
    assert!(k.windows(2).all(|w| w[0].dp_final_pa < w[1].dp_final_pa));
    assert!((k[0].pw_final_pa * 1e-6 - 2.1).abs() < 0.1, "{}", k[0].pw_final_pa);
    assert!((k[3].pw_final_pa * 1e-6 - 0.7).abs() < 0.1, "{}", k[3].pw_final_pa);
    for k in &k {
        assert!((k.dp_final_pa / k.dp_lim_static_pa - 1.0).abs() < 0.05);
    }
}

#[test]
fn fig10_a_larger_current_a_smaller_orifice_opening() {
    // The median peak opening of the cycles, 14.7 / 10.0 / 7.5 / 6.0 µm at 130-190 mA (a larger
    // current limits a larger Δp, which passes the flow through a smaller opening and whose
    // steady flow force, ∝ A_j Δp, closes the core sooner).
    let peak: Vec<f64> = each(ValveScenario::Fig9, |k| k.peak_opening_m);
    assert!(peak.windows(2).all(|w| w[1] < 0.9 * w[0]), "{peak:?}");
    assert!(peak[3] > 1e-6 && peak[0] < 0.1 * 0.3e-3, "{peak:?}");
}

#[test]
fn fig10_the_modulation_period_shortens_as_the_current_rises() {
    let k = cases(ValveScenario::Fig9, &modulating());
    for k in &k {
        assert!(k.openings >= 3, "{} openings", k.openings);
    }
    let period: Vec<f64> = k.iter().map(|k| k.modulation_period_s).collect();
    assert!(period.windows(2).all(|w| w[0] > w[1]), "{period:?}");
    assert!(period[0] > 1.3 * period[3], "{period:?}");
}

#[test]
fn cold_fluid_damps_the_modulation_out() {
    // Not a claim of the paper (its bench was at room temperature): at −20 °C DOT 4 is ten
    // times as viscous, and the core no longer cycles.
    let warm = cases(ValveScenario::Fig7, &modulating());
    let mut cold = modulating();
    cold.fluid.temp_c = -20.0;
    let cold = cases(ValveScenario::Fig7, &cold);
    for (w, c) in warm.iter().zip(&cold).skip(2) {
        assert!(
            c.openings * 4 < w.openings,
            "{} cold vs {} warm",
            c.openings,
            w.openings
        );
        assert!((c.dp_final_pa / c.dp_lim_static_pa - 1.0).abs() < 0.05);
    }
}
