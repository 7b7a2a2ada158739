//! Regressions (issue 7) from the `one_step` fuzz target (`fuzz/`, docs/reliability.md): short
//! runs of the valve and the braking system from states and start times no scenario produces.

use pdl_core::Params;
use pdl_core::SolverError;
use pdl_core::params::Method;
use pdl_core::solver::integrate;
use pdl_core::system::Vector;
use pdl_core::system::braking::{BrakingSystem, event, ix};
use pdl_core::system::valve::ValveSystem;

fn params(method: Method) -> Params {
    let mut p = Params::default();
    p.solver.method = method;
    p
}

/// A braking run started at 1.17 s, not at 0, used to take its controller's sample grid from 0:
/// its next sample (1 ms) lay in the past, and the solver stepped backwards to it. The ECU grid
/// is now absolute (k/f_s) with the first sample the first grid time at or after the start.
#[test]
fn a_braking_run_started_late_samples_on_its_grid_and_runs_forward() {
    for method in Method::ALL {
        let p = params(method);
        let sys = BrakingSystem::new(&p);
        let (t0, t1) = (1.1703, 1.1753);
        let run = integrate(&sys, t0, sys.initial_state(), t1, &p.solver, &mut ())
            .unwrap_or_else(|f| panic!("{}: {}", method.name(), f.error));
        assert_eq!(run.t, t1, "{}", method.name());
        // Samples at 1.171, 1.172, 1.173, 1.174, 1.175 s: five, none at the off-grid start.
        assert_eq!(run.stats.events[event::CONTROL_SAMPLE], 5, "{}", method.name());
        assert_eq!(run.mode.act.sample, 1176, "{}", method.name());
    }
}

/// A start with NaN or ∞ in it went into the system's initial mode (the PDL controller's clamp
/// panicked on a NaN coil current), or, with the vehicle at rest, came back as a finished run
/// with the NaN still in it. It is now refused with a typed error at the start time.
#[test]
fn a_non_finite_start_is_a_typed_error_for_every_method() {
    for method in Method::ALL {
        let p = params(method);
        let brake = BrakingSystem::new(&p);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut y = brake.initial_state();
            y[ix::COIL] = bad;
            y[ix::SPEED] = 0.0;
            let err = integrate(&brake, 0.25, y, 0.26, &p.solver, &mut ()).expect_err("non-finite start");
            assert_eq!(err.error, SolverError::NonFinite { t_s: 0.25 }, "{}", method.name());
            assert!(err.mode.is_none());

            let valve = ValveSystem::new(&p);
            let mut y: Vector<4> = valve.initial_state();
            y[0] = bad;
            let err = integrate(&valve, 0.0, y, 0.01, &p.solver, &mut ()).expect_err("non-finite start");
            assert_eq!(err.error, SolverError::NonFinite { t_s: 0.0 }, "{}", method.name());
        }
    }
}

/// A core started fully open and moving at 1.2 m/s 5.5 ps before a controller sample: its stop
/// impact was located at the end of the step that ended on the sample, so the sample was due at
/// once; the solver tried a zero-length step for it (Rosenbrock cannot take one). The
/// breakpoint is now applied at once.
#[test]
fn an_event_at_a_controller_sample_applies_the_sample_at_once() {
    let t0 = 0.599_999_999_994_541_6;
    for method in Method::ALL {
        let p = params(method);
        let sys = BrakingSystem::new(&p);
        let mut y = sys.initial_state();
        y[ix::X] = 0.002_015_606_689_453_125;
        y[ix::V] = 1.218_658_447_265_624_8;
        let run = integrate(&sys, t0, y, t0 + 2e-3, &p.solver, &mut ())
            .unwrap_or_else(|f| panic!("{}: {}", method.name(), f.error));
        assert_eq!(run.t, t0 + 2e-3, "{}", method.name());
        // Samples at 0.600 and 0.601 s.
        assert_eq!(run.stats.events[event::CONTROL_SAMPLE], 2, "{}", method.name());
        assert!(run.y.iter().all(|v| v.is_finite()));
        assert!((0.0..=p.valve.xm).contains(&run.y[ix::X]));
    }
}
