//! Issue 14, item 13: a tolerance too loose for the result to mean anything is refused by
//! validation, and a finished run whose result breaks a physical invariant is a failed run
//! (`invariant_violated`), not a result (docs/reliability.md, "Plausibility").

use pdl_core::error::{PdlError, SolverError};
use pdl_core::params::Params;
use pdl_core::system::valve::ValveSystem;
use pdl_core::valve_run::{simulate, simulate_system};

fn loose(rtol: f64) -> Params {
    let mut p = Params::default();
    p.solver.rtol = rtol;
    p.solver.atol = rtol;
    p
}

#[test]
fn tolerances_past_one_percent_are_refused_by_validation() {
    for rtol in [0.9, 0.5, 0.011] {
        let e = simulate(&loose(rtol), &mut ()).unwrap_err().to_string();
        assert!(e.starts_with("solver.rtol = "), "{rtol}: {e}");
        assert!(e.contains("[1e-13, 1e-2]"), "{e}");
    }
    assert!(simulate(&loose(1e-2), &mut ()).is_ok());
    assert!(simulate(&loose(1e-14), &mut ()).is_err(), "below f64 resolution");
}

/// The reported reproduction, past validation: at rtol 0.9 the wheel ended 4 MPa above the
/// inlet. Run on a system built directly (as a caller that skips `validate` would), it is refused.
#[test]
fn a_result_with_the_wheel_above_the_inlet_is_a_failed_run() {
    let p = loose(0.9);
    let sys = ValveSystem::new(&p);
    match simulate_system(&sys, &p, &mut ()) {
        Err(PdlError::Solver(SolverError::Invariant { what, t_s })) => {
            assert!(
                what.contains("above the highest inlet pressure") || what.contains("outside its stroke"),
                "{what}"
            );
            assert!(t_s > 0.0);
        }
        other => panic!("expected an invariant violation, got {other:?}"),
    }
}

/// The invariant is the highest inlet pressure, not the final one: an energised valve traps
/// the wheel pressure while the inlet falls, which is physical and must not be refused.
#[test]
fn a_trapped_wheel_pressure_above_a_falling_inlet_is_physical() {
    use pdl_core::params::Profile;
    let mut p = Params::default();
    p.inputs.pm_pa = Profile::Table {
        points: vec![[0.0, 0.0], [0.5, 3.5e6], [1.0, 3.5e6], [1.2, 0.5e6]],
    };
    let run = simulate(&p, &mut ()).expect("a physical run");
    assert!(
        run.kpis.pw_final_pa > run.kpis.pm_final_pa,
        "the wheel pressure is trapped"
    );
}

/// The kind is one a study's table and the resume check know.
#[test]
fn the_new_kinds_are_listed() {
    for k in ["interrupted", "invariant_violated"] {
        assert!(SolverError::KINDS.contains(&k), "{k}");
    }
    let e = SolverError::Invariant {
        t_s: 1.0,
        what: "x".into(),
    };
    assert_eq!(e.kind(), "invariant_violated");
    assert_eq!(e.t_s(), 1.0);
}
