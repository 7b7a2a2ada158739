//! Convergence: the fig7 trajectory converges as rtol tightens, and each method shows its order.

mod presets;

use pdl_core::params::{Method, Params, SolverParams};
use pdl_core::solver::{DenseOutput, Recorder, integrate};
use pdl_core::system::valve::{VW, ValveMode, ValveSystem};
use pdl_core::system::{Guards, HybridSystem, MAX_GUARDS, Matrix, Vector};
use pdl_core::valve_run::simulate_system;

/// Largest error at rtol 1e-8 on the modulating valve's fig7 3.5 MPa run (Pa): Rosenbrock23, the
/// lowest order, measures 38 Pa, the others 0.5-6.3 (1.4e-5 of the plateau at most).
const BOUND_MODULATING_PA: f64 = 50.0;

/// Largest error at rtol 1e-3, the loosest tolerance of the scan (Pa): 2 % of the 3.5 MPa
/// plateau; the methods measure 3.0-53 kPa on the modulating valve, 47 kPa at most on the flat.
const UNRESOLVED_BOUND_PA: f64 = 70e3;

/// How strictly the error must fall as rtol tightens from 1e-3 to 1e-8.
#[derive(Clone, Copy)]
enum Monotone {
    /// At every tightening.
    Strict,
    /// Over every two decades from 1e-4 on.
    FromRtol1e4,
}

/// Wheel pressure sampled every millisecond.
struct PwSampler<'a> {
    sys: &'a ValveSystem,
    next: usize,
    pw: Vec<f64>,
}

impl Recorder<4, ValveMode> for PwSampler<'_> {
    fn on_step(&mut self, mode: &ValveMode, dense: &dyn DenseOutput<4>) {
        while (self.next as f64) * 1e-3 <= dense.t1() {
            let y = dense.eval(self.next as f64 * 1e-3);
            self.pw.push(self.sys.pw_pa(y[VW], mode.segment));
            self.next += 1;
        }
    }
}

fn fig7_pw(base: &Params, method: Method, rtol: f64) -> Vec<f64> {
    let mut p = base.clone();
    p.solver.method = method;
    p.solver.rtol = rtol;
    p.solver.atol = rtol;
    let sys = ValveSystem::new(&p);
    let mut rec = PwSampler {
        sys: &sys,
        next: 0,
        pw: Vec::new(),
    };
    simulate_system(&sys, &p, &mut rec).unwrap();
    rec.pw
}

fn max_error(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn fig7_trajectory_converges_monotonically_as_rtol_tightens() {
    // The flat valve throttles smoothly: every method's error falls at every tightening.
    // The default valve opens and closes 20 times, and each cycle carries the step error into
    // the next, so its error at a tolerance is larger and partly a matter of where the impacts
    // land: a shifted cycle that lines up with the reference's makes a loose run look accurate.
    // So at rtol 1e-3 the error is only bounded (BS3 measured 3.0 kPa there and 17.4 kPa at
    // 1e-4), and from 1e-4 on it must fall over every two decades, not at every one (DOP853,
    // which takes few steps at loose tolerances: 113 Pa at 1e-4, 406 at 1e-5, 3.7 at 1e-6, and
    // 3.9 then 4.6 Pa at 1e-6 and 1e-7 before the exact-step rules of docs/model.md §8).
    let cases = [
        (presets::flat_valve(), 3.5, Monotone::Strict),
        (Params::default(), BOUND_MODULATING_PA, Monotone::FromRtol1e4),
    ];
    for (base, bound_pa, monotone) in cases {
        let reference = fig7_pw(&base, Method::Rodas4, 1e-10);
        // Every fixed method (auto is two of them).
        for method in Method::ALL.into_iter().filter(|m| *m != Method::Auto) {
            let errors: Vec<f64> = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8]
                .iter()
                .map(|&r| max_error(&fig7_pw(&base, method, r), &reference))
                .collect();
            let valve = base.valve.magnet;
            println!("{valve:?} {}: max |pw − pw_ref| (Pa) {errors:.3?}", method.name());
            let converges = match monotone {
                Monotone::Strict => errors.windows(2).all(|w| w[1] < w[0]),
                Monotone::FromRtol1e4 => errors[1..].windows(3).all(|w| w[2] < w[0]),
            };
            assert!(converges, "{valve:?} {}: {errors:?}", method.name());
            assert!(
                errors[0] < UNRESOLVED_BOUND_PA,
                "{valve:?} {}: at rtol 1e-3 within {UNRESOLVED_BOUND_PA} Pa: {errors:?}",
                method.name()
            );
            assert!(
                errors[5] < bound_pa,
                "{valve:?} {}: at rtol 1e-8 within {bound_pa} Pa of the 3.5 MPa plateau",
                method.name()
            );
        }
        // Independent methods agree on the reference (no method-specific bias).
        let other = fig7_pw(&base, Method::Dp5, 1e-10);
        assert!(max_error(&other, &reference) < 0.1 * bound_pa / 3.5);
    }
}

/// Prothero-Robinson: `y' = λ (y − φ(t)) + φ'(t)`, `φ = sin t`; exact `y = sin t` from `y(0) = 0`.
/// Non-autonomous, so the order test also exercises the `∂f/∂t` term of the Rosenbrock methods.
struct ProtheroRobinson {
    lambda: f64,
}

impl HybridSystem<1> for ProtheroRobinson {
    type Mode = ();
    const EVENT_KINDS: &'static [&'static str] = &["breakpoint"];
    const BREAKPOINT_KIND: usize = 0;
    fn rhs(&self, t: f64, y: &Vector<1>, _: &()) -> Vector<1> {
        Vector::<1>::new(self.lambda * (y[0] - t.sin()) + t.cos())
    }
    fn rhs_jac(&self, t: f64, y: &Vector<1>, m: &(), jac: &mut Matrix<1>, dfdt: &mut Vector<1>) -> Vector<1> {
        jac[(0, 0)] = self.lambda;
        dfdt[0] = -self.lambda * t.cos() - t.sin();
        self.rhs(t, y, m)
    }
    fn guards(&self, _: f64, _: &Vector<1>, _: &()) -> Guards {
        [f64::INFINITY; MAX_GUARDS]
    }
    fn on_event(&self, _: f64, _: &mut Vector<1>, _: &mut (), _: usize) -> usize {
        unreachable!()
    }
    fn initial_mode(&self, _: f64, _: &mut Vector<1>) {}
    fn next_breakpoint(&self, _: f64, _: &()) -> f64 {
        f64::INFINITY
    }
    fn scales(&self) -> Vector<1> {
        Vector::<1>::new(1.0)
    }
}

fn fixed_step_error(method: Method, h: f64) -> f64 {
    fixed_step_errors(method, h).0
}

/// The end-point error and the largest dense-output error at the midpoints of the steps.
fn fixed_step_errors(method: Method, h: f64) -> (f64, f64) {
    let sys = ProtheroRobinson { lambda: -2.0 };
    let opts = SolverParams {
        method,
        fixed_step_s: h,
        ..SolverParams::default()
    };
    let mut midpoints = MidpointError(0.0);
    let sol = integrate(&sys, 0.0, Vector::<1>::new(0.0), 2.0, &opts, &mut midpoints).unwrap();
    ((sol.y[0] - 2.0f64.sin()).abs(), midpoints.0)
}

/// Largest `|y(t) − sin t|` of the dense output at each step's midpoint.
struct MidpointError(f64);

impl Recorder<1, ()> for MidpointError {
    fn on_step(&mut self, _: &(), dense: &dyn DenseOutput<1>) {
        let t = 0.5 * (dense.t0() + dense.t1());
        self.0 = self.0.max((dense.eval(t)[0] - t.sin()).abs());
    }
}

/// Every method's order `p`, its dense output's order `q`, and the step that shows them on
/// Prothero-Robinson (coarser for the eighth-order method, whose error at h = 0.05 is at rounding).
const ORDERS: [(Method, f64, f64, f64); 6] = [
    (Method::Rodas4, 4.0, 3.0, 0.1),
    (Method::Rosenbrock23, 2.0, 2.0, 0.1),
    (Method::Dp5, 5.0, 4.0, 0.1),
    (Method::Tsit5, 5.0, 4.0, 0.1),
    (Method::Bs3, 3.0, 3.0, 0.1),
    (Method::Dop853, 8.0, 7.0, 0.4),
];

#[test]
fn each_method_shows_its_order_on_a_smooth_problem() {
    for (method, order, _, h) in ORDERS {
        let (e1, e2) = (fixed_step_error(method, h), fixed_step_error(method, h / 2.0));
        let observed = (e1 / e2).log2();
        println!(
            "{}: errors {e1:.3e} {e2:.3e}, observed order {observed:.2}",
            method.name()
        );
        assert!(
            (observed - order).abs() < 0.35,
            "{}: observed order {observed}",
            method.name()
        );
    }
}

#[test]
fn rosenbrock_methods_are_stable_on_a_very_stiff_problem() {
    // λ = −1e6 with h = 0.05: far outside any explicit method's stability region.
    let sys = ProtheroRobinson { lambda: -1e6 };
    // Rodas4 is stiffly accurate (error O(h^p/λ)); Rosenbrock23 is L-stable but of stage order 1.
    for (method, tol) in [(Method::Rodas4, 1e-6), (Method::Rosenbrock23, 1e-3)] {
        let opts = SolverParams {
            method,
            fixed_step_s: 0.05,
            ..SolverParams::default()
        };
        let sol = integrate(&sys, 0.0, Vector::<1>::new(0.0), 2.0, &opts, &mut ()).unwrap();
        assert!((sol.y[0] - 2.0f64.sin()).abs() < tol, "{}: {}", method.name(), sol.y[0]);
    }
    // The explicit method blows up on the same fixed step and says so with a typed error.
    let opts = SolverParams {
        method: Method::Dp5,
        fixed_step_s: 0.05,
        ..SolverParams::default()
    };
    let err = integrate(&sys, 0.0, Vector::<1>::new(0.0), 2.0, &opts, &mut ()).unwrap_err();
    assert!(
        matches!(err.error, pdl_core::SolverError::NonFinite { .. }),
        "{:?}",
        err.error
    );
    // Adaptive, it survives by taking tiny steps: stiffness costs an explicit method work, not accuracy.
    let opts = SolverParams {
        method: Method::Dp5,
        ..SolverParams::default()
    };
    let adaptive = integrate(&sys, 0.0, Vector::<1>::new(0.0), 0.01, &opts, &mut ()).unwrap();
    let implicit = integrate(
        &sys,
        0.0,
        Vector::<1>::new(0.0),
        0.01,
        &SolverParams::default(),
        &mut (),
    )
    .unwrap();
    assert!(
        adaptive.stats.accepted > 100 * implicit.stats.accepted,
        "{} vs {}",
        adaptive.stats.accepted,
        implicit.stats.accepted
    );
}

/// The dense output has the order each method documents: the midpoint error of a fixed-step
/// run falls as `h^min(q+1, p)` for an interpolant of order `q` on a method of order `p` (its
/// local error `h^(q+1)`, or the global error of the steps where that is larger).
#[test]
fn each_dense_output_shows_its_order() {
    for (method, order, dense_order, h) in ORDERS {
        let expect = f64::min(dense_order + 1.0, order);
        let (m1, m2) = (fixed_step_errors(method, h).1, fixed_step_errors(method, h / 2.0).1);
        let observed = (m1 / m2).log2();
        println!(
            "{}: midpoint errors {m1:.3e} {m2:.3e}, observed order {observed:.2}",
            method.name()
        );
        assert!(
            (observed - expect).abs() < 0.35,
            "{}: dense output of observed order {observed}, expected {expect}",
            method.name()
        );
    }
}
