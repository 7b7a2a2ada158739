//! Invariants that hold in every run: `0 ≤ x ≤ x_m`, volume conservation, finite results.

mod presets;

use pdl_core::params::{CaliperParams, MagnetLaw, Method, Params, Profile};
use pdl_core::scenario::ValveScenario;
use pdl_core::valve_run::simulate;

/// Parameter sets covering every branch: methods, magnet laws, a tabulated caliper, restitution,
/// leakage, a falling inlet pressure (reverse flow through the open valve).
fn variants() -> Vec<(String, Params)> {
    let mut out = Vec::new();
    for sc in ValveScenario::ALL {
        for method in Method::ALL {
            for case in sc.cases(&Params::default()) {
                let mut p = case.params;
                p.solver.method = method;
                out.push((format!("{} {} {}", sc.name(), case.label, method.name()), p));
            }
        }
    }
    let mut p = Params::default();
    p.valve.magnet = MagnetLaw::Reluctance;
    p.valve.ki = 16.0;
    out.push(("reluctance magnet".into(), p));
    let p = Params {
        caliper: CaliperParams {
            pv_table_m3_pa: vec![[0.0, 0.0], [2e-7, 0.05e6], [3.2e-7, 0.2e6], [4e-7, 1.5e6], [5e-7, 4e6]],
            ..CaliperParams::default()
        },
        ..Params::default()
    };
    out.push(("tabulated caliper".into(), p));
    let mut p = Params::default();
    p.valve.restitution = 0.5;
    out.push(("restitution 0.5".into(), p));
    let mut p = Params::default();
    p.valve.leak_area = 1e-10;
    out.push(("leaking seat".into(), p));
    let mut p = Params::default();
    p.valve.seat_film = pdl_core::params::SeatFilm::None;
    p.valve.balance_bore_d = 3e-3;
    p.valve.b = 0.15;
    out.push(("light damping".into(), p));
    let mut p = presets::flat_valve();
    p.inputs.pm_pa = Profile::paper_ramp(4.5e6);
    out.push(("flat valve".into(), p));
    let mut p = Params::default();
    p.inputs.pm_pa = Profile::paper_ramp(4.5e6);
    out.push(("modulating valve at 4.5 MPa".into(), p));
    let mut p = Params::default();
    p.fluid.temp_c = -40.0;
    out.push(("cold fluid".into(), p));
    let mut p = Params::default();
    p.inputs.pm_pa = Profile::Table {
        points: vec![[0.1, 0.0], [0.4, 3.0e6], [0.7, 3.0e6], [0.9, 0.5e6], [1.2, 0.5e6]],
    };
    out.push(("rise and release".into(), p));
    let mut p = Params::default();
    p.inputs.pm_pa = Profile::Step {
        t_s: 0.2,
        before: 0.0,
        after: 2.5e6,
    };
    out.push(("pressure step".into(), p));
    out
}

#[test]
fn every_run_keeps_the_core_within_its_stops_and_conserves_volume() {
    for (name, p) in variants() {
        let run = simulate(&p, &mut ()).unwrap_or_else(|e| panic!("{name}: {e}"));
        let k = run.kpis;
        let xm = p.valve.xm;
        // An impact fires once the core is past its stop by the solver's resolution of position,
        // atol × stroke (the guard floor, docs/model.md §8), and is located within one event
        // tolerance after that: |v| · tol, and the core never moves at 2 m/s (its free-fall
        // speed against B is 0.5 m/s).
        let overshoot = p.solver.atol * xm + 2.0 * p.solver.event_tol_s;
        assert!(k.x_min_m >= -overshoot, "{name}: x_min {}", k.x_min_m);
        assert!(k.x_max_m <= xm + overshoot, "{name}: x_max {}", k.x_max_m);
        assert!(
            k.volume_error_rel <= 1e-9,
            "{name}: volume error {}",
            k.volume_error_rel
        );
        for (what, v) in [
            ("dp", k.dp_final_pa),
            ("pw", k.pw_final_pa),
            ("settle", k.settle_time_s),
        ] {
            assert!(v.is_finite(), "{name}: {what} = {v}");
        }
        assert!(run.y_end.iter().all(|v| v.is_finite()), "{name}: {:?}", run.y_end);
        // Pressures stay within [0, max pm] up to the solver tolerance.
        let pm_max = p.inputs.pm_pa.max_value();
        assert!(
            k.pw_final_pa >= -1e3 && k.pw_final_pa <= pm_max * (1.0 + 1e-6) + 1e3,
            "{name}: pw {}",
            k.pw_final_pa
        );
    }
}

#[test]
fn falling_inlet_pressure_returns_through_the_check_valve_and_is_trapped_without_it() {
    // Inlet 3.5 MPa → 0 with the coil energised: Δp < 0 presses the ball into its seat, so only
    // the check valve in parallel lets the wheel follow the pedal down (docs/model.md §2.3).
    let falling = Profile::Table {
        points: vec![[0.1, 0.0], [0.6, 3.5e6], [0.8, 3.5e6], [1.0, 0.0]],
    };
    let mut p = Params::default();
    p.inputs.pm_pa = falling.clone();
    let k = simulate(&p, &mut ()).unwrap().kpis;
    assert!(k.pw_final_pa < 0.05e6, "released pw {}", k.pw_final_pa);
    // It cannot go below the master cylinder (nor far above: at most its cracking pressure).
    assert!(k.pw_final_pa > 0.0 && k.pw_final_pa < p.check_valve.crack_pa + 5e3);
    assert!(k.volume_error_rel < 1e-9, "{}", k.volume_error_rel);
    // Without it the energised valve traps the wheel at the pressure it had.
    p.check_valve.model = pdl_core::params::CheckValveModel::None;
    let k = simulate(&p, &mut ()).unwrap().kpis;
    assert!(k.pw_final_pa > 2.0e6, "trapped pw {}", k.pw_final_pa);
    assert!(k.dp_final_pa < 0.0);
    // De-energised: the valve stays open and the fluid flows back to the master cylinder.
    p.inputs.current_a = Profile::Constant { value: 0.0 };
    p.inputs.pm_pa = Profile::Table {
        points: vec![[0.1, 0.0], [0.4, 3.0e6], [0.7, 3.0e6], [0.9, 0.5e6]],
    };
    let k = simulate(&p, &mut ()).unwrap().kpis;
    assert!(
        (k.pw_final_pa - 0.5e6).abs() < 0.01e6,
        "open valve: pw {} must follow pm",
        k.pw_final_pa
    );
}
