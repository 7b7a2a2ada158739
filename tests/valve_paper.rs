//! The paper's valve results (docs/model.md §7): the static law, fig 7 and fig 9.

mod presets;

use pdl_core::params::{ContactModel, Params};
use pdl_core::physics::inlet_valve::static_dp_limit_pa;
use pdl_core::scenario::ValveScenario;
use pdl_core::valve_run::{ValveRun, simulate};

fn run(params: &Params) -> ValveRun {
    simulate(params, &mut ()).expect("run finishes")
}

#[test]
fn static_law_gives_model_md_values() {
    let p = Params::default();
    for (i_ma, expected) in [(130.0, 0.94), (140.0, 1.17), (190.0, 2.29)] {
        let dp = static_dp_limit_pa(&p.valve, i_ma * 1e-3) * 1e-6;
        assert!(
            (dp - expected).abs() <= 0.01,
            "{i_ma} mA: {dp:.4} MPa, expected {expected}"
        );
    }
}

#[test]
fn fig7_limits_dp_to_the_same_level_for_every_plateau() {
    let base = Params::default();
    let cases = ValveScenario::Fig7.cases(&base);
    let dp_static = static_dp_limit_pa(&base.valve, 0.14);
    let kpis: Vec<_> = cases.iter().map(|c| run(&c.params).kpis).collect();
    let finals: Vec<f64> = kpis.iter().map(|k| k.dp_final_pa).collect();
    let (lo, hi) = finals
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), &d| (l.min(d), h.max(d)));
    // Within the 5 % of the static law each case must meet (the 1.5 MPa case closes during the
    // ramp, 4.8 % low; docs/model.md §7).
    assert!((hi - lo) / hi <= 0.05, "fig7 final Δp spread {finals:?}");
    // docs/model.md §7: outlet 0.3 / 1.3 / 2.3 / 3.3 MPa, each within 5 % of the static law in Δp.
    for ((c, k), pw_paper) in cases.iter().zip(&kpis).zip([0.3e6, 1.3e6, 2.3e6, 3.3e6]) {
        assert!(
            (k.dp_final_pa / dp_static - 1.0).abs() <= 0.05,
            "{}: Δp {} vs static {dp_static}",
            c.label,
            k.dp_final_pa
        );
        assert!(
            (k.pw_final_pa - pw_paper).abs() <= 0.1e6,
            "{}: pw {} vs paper {pw_paper}",
            c.label,
            k.pw_final_pa
        );
        assert!(k.openings >= 1, "{}: the valve must modulate", c.label);
    }
}

#[test]
fn fig9_outlet_pressure_falls_linearly_with_current() {
    let base = Params::default();
    let cases = ValveScenario::Fig9.cases(&base);
    let pw: Vec<f64> = cases.iter().map(|c| run(&c.params).kpis.pw_final_pa).collect();
    // docs/model.md §7: 2.1 → 0.7 MPa from 130 to 190 mA.
    assert!((pw[0] - 2.1e6).abs() <= 0.1e6, "130 mA: pw {}", pw[0]);
    assert!((pw[3] - 0.7e6).abs() <= 0.1e6, "190 mA: pw {}", pw[3]);
    for (c, pw) in cases.iter().zip(&pw) {
        let expected = 3e6 - static_dp_limit_pa(&base.valve, c.current_a);
        assert!(
            (pw - expected).abs() <= 0.1e6,
            "{}: pw {pw} vs static {expected}",
            c.label
        );
    }
    assert!(pw.windows(2).all(|w| w[1] < w[0]), "more current, lower outlet: {pw:?}");
}

#[test]
fn penalty_contact_agrees_with_event_contact_on_the_plateau() {
    // The penalty stop bounces (its 20 N·s/m give a restitution near 0.8, the event model's is
    // 0), so the last re-seat differs a little; the plateau must not. The flat valve re-seats
    // once, within 3 %; the modulating one after 1-25 cycles of bounces, within 7 % (6.1 % at
    // 1.5 MPa, where it closes during the ramp, 0.4-3.0 % above).
    for (base, bound) in [(presets::flat_valve(), 0.03), (Params::default(), 0.07)] {
        for case in ValveScenario::Fig7.cases(&base) {
            let event = run(&case.params).kpis;
            let mut p = case.params.clone();
            p.valve.contact = ContactModel::Penalty;
            let penalty = run(&p).kpis;
            // An impact at v ≈ 0.5 m/s sinks v·sqrt(m/k) ≈ 7 µm into the 1e7 N/m stop; held, 0.1 µm.
            assert!(penalty.x_min_m < 0.0 && penalty.x_min_m > -1e-5, "{}", penalty.x_min_m);
            let rel = (penalty.dp_final_pa / event.dp_final_pa - 1.0).abs();
            assert!(
                rel < bound,
                "{:?} {}: penalty {} vs event {} ({rel})",
                base.valve.magnet,
                case.label,
                penalty.dp_final_pa,
                event.dp_final_pa
            );
        }
    }
}

#[test]
fn fixed_step_penalty_run_matches_the_adaptive_event_run() {
    // The real-time use of docs/model.md §2: penalty contact on a fixed 10 µs step.
    let p = Params::default();
    let event = run(&p).kpis;
    let mut fixed = p.clone();
    fixed.valve.contact = ContactModel::Penalty;
    fixed.solver.fixed_step_s = 10e-6;
    let r = run(&fixed);
    assert_eq!(r.stats.rejected, 0);
    assert!(
        (r.kpis.dp_final_pa / event.dp_final_pa - 1.0).abs() < 0.03,
        "{} vs {}",
        r.kpis.dp_final_pa,
        event.dp_final_pa
    );
    // One step per 10 µs, plus at most one more for each event that splits a step.
    let grid = (p.inputs.t_end_s / 10e-6).round() as u64;
    assert!(
        r.stats.accepted >= grid && r.stats.accepted <= grid + r.stats.total_events(),
        "{} steps",
        r.stats.accepted
    );
}

#[test]
fn no_current_means_no_limit_and_a_strong_magnet_holds_shut() {
    // 0 mA: the spring keeps the valve open and pw follows pm.
    let mut p = Params::default();
    p.inputs.current_a = pdl_core::params::Profile::Constant { value: 0.0 };
    let k = run(&p).kpis;
    assert!(k.dp_final_pa.abs() < 0.01e6, "open valve: Δp {}", k.dp_final_pa);
    assert_eq!(k.openings, 0);
    // 400 mA: Δp_lim = 6.98 MPa > 3.5 MPa, so the valve never lifts and the caliper stays empty.
    p.inputs.current_a = pdl_core::params::Profile::Constant { value: 0.4 };
    let k = run(&p).kpis;
    assert_eq!(k.openings, 0);
    assert!(k.pw_final_pa.abs() < 1.0, "closed valve: pw {}", k.pw_final_pa);
}

#[test]
fn auto_switching_pays_off_on_the_stiff_penalty_contact_and_costs_nothing_otherwise() {
    let with = |contact: ContactModel, method: pdl_core::params::Method| {
        let mut p = Params::default();
        // Without the seat's squeeze film (5.3 N·s/m at contact, a 0.4 ms time constant near the
        // seat, which makes auto switch once) event contact is not stiff at all.
        p.valve.seat_film = pdl_core::params::SeatFilm::None;
        p.valve.contact = contact;
        p.solver.method = method;
        run(&p)
    };
    use pdl_core::params::Method;
    // Event contact is not stiff: auto stays explicit and takes DP5's steps exactly.
    let (dp5, auto) = (
        with(ContactModel::Event, Method::Dp5),
        with(ContactModel::Event, Method::Auto),
    );
    assert_eq!(auto.stats.method_switches, 0);
    assert_eq!(auto.stats.accepted, dp5.stats.accepted);
    // Penalty contact (1e7 N/m) is: auto switches to Rodas4 while the core sits in the stop.
    let (dp5, rodas, auto) = (
        with(ContactModel::Penalty, Method::Dp5),
        with(ContactModel::Penalty, Method::Rodas4),
        with(ContactModel::Penalty, Method::Auto),
    );
    assert!(auto.stats.method_switches >= 1);
    assert!(
        auto.stats.rhs_evals * 10 < dp5.stats.rhs_evals,
        "{} vs {}",
        auto.stats.rhs_evals,
        dp5.stats.rhs_evals
    );
    assert!(
        auto.stats.rhs_evals < rodas.stats.rhs_evals,
        "{} vs {}",
        auto.stats.rhs_evals,
        rodas.stats.rhs_evals
    );
    for r in [&dp5, &rodas] {
        // The modulating core bounces on the penalty stop (restitution near 0.8) through 20
        // cycles, so where it last seats is sensitive to each method's error: they agree within
        // 0.65 % (the flat valve's within 0.1 %).
        let rel = (auto.kpis.dp_final_pa / r.kpis.dp_final_pa - 1.0).abs();
        assert!(rel < 1e-2, "{rel}");
    }
}
