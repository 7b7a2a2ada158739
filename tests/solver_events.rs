//! Event location and resets on problems with known answers: a bouncing ball and a terminal event.

use pdl_core::params::{Method, SolverParams};
use pdl_core::solver::{Recorder, StopReason, integrate};
use pdl_core::system::{Guards, HybridSystem, MAX_GUARDS, Matrix, Vector};

const G: f64 = 9.81;

/// A ball dropped from 1 m onto a floor with restitution `e`: `y = [height, velocity]`.
struct Ball {
    e: f64,
}

impl HybridSystem<2> for Ball {
    type Mode = ();
    const EVENT_KINDS: &'static [&'static str] = &["bounce", "breakpoint"];
    const BREAKPOINT_KIND: usize = 1;
    fn rhs(&self, _: f64, y: &Vector<2>, _: &()) -> Vector<2> {
        Vector::<2>::new(y[1], -G)
    }
    fn rhs_jac(&self, t: f64, y: &Vector<2>, m: &(), jac: &mut Matrix<2>, dfdt: &mut Vector<2>) -> Vector<2> {
        *jac = Matrix::<2>::new(0.0, 1.0, 0.0, 0.0);
        dfdt.fill(0.0);
        self.rhs(t, y, m)
    }
    fn guards(&self, _: f64, y: &Vector<2>, _: &()) -> Guards {
        let mut g = [f64::INFINITY; MAX_GUARDS];
        g[0] = y[0];
        g
    }
    fn on_event(&self, _: f64, y: &mut Vector<2>, _: &mut (), _: usize) -> usize {
        y[0] = 1e-15; // nudge off the floor so the next impact is a sign change
        y[1] *= -self.e;
        0
    }
    fn initial_mode(&self, _: f64, _: &mut Vector<2>) {}
    fn next_breakpoint(&self, _: f64, _: &()) -> f64 {
        f64::INFINITY
    }
    fn scales(&self) -> Vector<2> {
        Vector::<2>::new(1.0, 1.0)
    }
}

#[derive(Default)]
struct Impacts(Vec<f64>);

impl Recorder<2, ()> for Impacts {
    fn on_event(&mut self, t: f64, kind: usize, _: &Vector<2>, _: &Vector<2>, _: &()) {
        if kind == 0 {
            self.0.push(t);
        }
    }
}

#[test]
fn bouncing_ball_impact_times_match_the_analytic_ones() {
    let e: f64 = 0.8;
    let t1 = (2.0 / G).sqrt();
    let v1 = G * t1;
    // Impact k+1 follows impact k after a flight of 2 e^k v1 / g.
    let mut expected = vec![t1];
    for k in 1..6 {
        expected.push(expected[k - 1] + 2.0 * e.powi(k as i32) * v1 / G);
    }
    for method in Method::ALL {
        let opts = SolverParams {
            method,
            rtol: 1e-10,
            atol: 1e-12,
            ..SolverParams::default()
        };
        let mut rec = Impacts::default();
        integrate(
            &Ball { e },
            0.0,
            Vector::<2>::new(1.0, 0.0),
            expected[5] + 0.01,
            &opts,
            &mut rec,
        )
        .unwrap();
        assert_eq!(rec.0.len(), 6, "{}: {:?}", method.name(), rec.0);
        for (t, te) in rec.0.iter().zip(&expected) {
            assert!((t - te).abs() < 1e-9, "{}: impact at {t}, analytic {te}", method.name());
        }
    }
}

/// `y' = −y` with a terminal event at `y = 1/2`.
struct Decay;

impl HybridSystem<1> for Decay {
    type Mode = ();
    const EVENT_KINDS: &'static [&'static str] = &["half", "breakpoint"];
    const BREAKPOINT_KIND: usize = 1;
    fn rhs(&self, _: f64, y: &Vector<1>, _: &()) -> Vector<1> {
        -y
    }
    fn rhs_jac(&self, _: f64, y: &Vector<1>, _: &(), jac: &mut Matrix<1>, dfdt: &mut Vector<1>) -> Vector<1> {
        jac[(0, 0)] = -1.0;
        dfdt[0] = 0.0;
        -y
    }
    fn guards(&self, _: f64, y: &Vector<1>, _: &()) -> Guards {
        let mut g = [f64::INFINITY; MAX_GUARDS];
        g[0] = y[0] - 0.5;
        g
    }
    fn on_event(&self, _: f64, _: &mut Vector<1>, _: &mut (), _: usize) -> usize {
        0
    }
    fn initial_mode(&self, _: f64, _: &mut Vector<1>) {}
    fn next_breakpoint(&self, t: f64, _: &()) -> f64 {
        // A breakpoint the run must not pass: the terminal event comes first.
        if t < 0.3 { 0.3 } else { f64::INFINITY }
    }
    fn scales(&self) -> Vector<1> {
        Vector::<1>::new(1.0)
    }
    fn is_terminal(&self, kind: usize) -> bool {
        kind == 0
    }
}

#[test]
fn a_terminal_event_stops_the_run_at_the_located_time() {
    for method in Method::ALL {
        let opts = SolverParams {
            method,
            rtol: 1e-11,
            atol: 1e-13,
            ..SolverParams::default()
        };
        let sol = integrate(&Decay, 0.0, Vector::<1>::new(1.0), 10.0, &opts, &mut ()).unwrap();
        assert_eq!(sol.reason, StopReason::Terminal { kind: 0 });
        // The event time is as accurate as the solution and its dense output (order 2 for Rosenbrock23).
        let tol = if method == Method::Rosenbrock23 { 3e-8 } else { 1e-9 };
        assert!(
            (sol.t - 2f64.ln()).abs() < tol,
            "{}: stopped at {}",
            method.name(),
            sol.t
        );
        assert_eq!(sol.stats.events[1], 1, "the breakpoint at 0.3 s was honoured");
        // Ending before the crossing, it runs to the end time.
        let sol = integrate(&Decay, 0.0, Vector::<1>::new(1.0), 0.6, &opts, &mut ()).unwrap();
        assert_eq!(sol.reason, StopReason::EndTime);
        assert_eq!(sol.t, 0.6);
        // Starting past the crossing, the violated guard fires at once.
        let sol = integrate(&Decay, 0.0, Vector::<1>::new(0.4), 1.0, &opts, &mut ()).unwrap();
        assert_eq!((sol.reason, sol.t), (StopReason::Terminal { kind: 0 }, 0.0));
    }
}

/// A relay with no hysteresis to speak of: `y' = ±1`, switching at `y = ±1e-9`, so it chatters
/// every 2 ns, far faster than anything physical here.
struct Relay;

impl HybridSystem<1> for Relay {
    type Mode = bool;
    const EVENT_KINDS: &'static [&'static str] = &["switch", "breakpoint"];
    const BREAKPOINT_KIND: usize = 1;
    fn rhs(&self, _: f64, _: &Vector<1>, up: &bool) -> Vector<1> {
        Vector::<1>::new(if *up { 1.0 } else { -1.0 })
    }
    fn rhs_jac(&self, t: f64, y: &Vector<1>, m: &bool, jac: &mut Matrix<1>, dfdt: &mut Vector<1>) -> Vector<1> {
        jac.fill(0.0);
        dfdt.fill(0.0);
        self.rhs(t, y, m)
    }
    fn guards(&self, _: f64, y: &Vector<1>, up: &bool) -> Guards {
        let mut g = [f64::INFINITY; MAX_GUARDS];
        g[0] = if *up { 1e-9 - y[0] } else { y[0] + 1e-9 };
        g
    }
    fn on_event(&self, _: f64, _: &mut Vector<1>, up: &mut bool, _: usize) -> usize {
        *up = !*up;
        0
    }
    fn initial_mode(&self, _: f64, _: &mut Vector<1>) -> bool {
        true
    }
    fn next_breakpoint(&self, _: f64, _: &bool) -> f64 {
        f64::INFINITY
    }
    fn scales(&self) -> Vector<1> {
        Vector::<1>::new(1.0)
    }
}

/// Chatter is stopped by the event-rate guard within the first millisecond of simulated time,
/// with a typed error that says when; without it, by the total-events guard; both are
/// parameters, and the state at the failure is kept.
#[test]
fn chatter_ends_in_a_typed_error_from_the_rate_or_count_guard() {
    use pdl_core::error::SolverError;
    for method in Method::ALL {
        let opts = SolverParams {
            method,
            ..SolverParams::default()
        };
        let f = integrate(&Relay, 0.0, Vector::<1>::new(0.0), 1.0, &opts, &mut ()).unwrap_err();
        match f.error {
            SolverError::EventRate { t_s, max_per_s } => {
                assert!(t_s < 1e-5, "{}: stopped at {t_s} s", method.name());
                assert_eq!(max_per_s, 1e6);
            }
            other => panic!("{}: {other:?}", method.name()),
        }
        assert!(f.y[0].abs() <= 1.1e-9, "{}: state {}", method.name(), f.y[0]);
        assert!(f.stats.total_events() > 1000 && f.stats.total_events() < 1100);

        let opts = SolverParams {
            method,
            max_events_per_s: 1e15,
            max_events: 3000,
            ..SolverParams::default()
        };
        let f = integrate(&Relay, 0.0, Vector::<1>::new(0.0), 1.0, &opts, &mut ()).unwrap_err();
        assert!(
            matches!(f.error, SolverError::EventStorm { max_events: 3000, .. }),
            "{}: {:?}",
            method.name(),
            f.error
        );
    }
}

/// A mass held at rest until `t = 1 s` (every derivative 0, as the core held at its seat), then
/// released into an oscillation of 10 Hz: `y = [position, velocity]`.
struct HeldThenReleased;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Hold {
    Held,
    Free,
}

const OMEGA: f64 = 2.0 * std::f64::consts::PI * 10.0;

impl HybridSystem<2> for HeldThenReleased {
    type Mode = Hold;
    const EVENT_KINDS: &'static [&'static str] = &["release", "breakpoint"];
    const BREAKPOINT_KIND: usize = 1;
    fn rhs(&self, _: f64, y: &Vector<2>, m: &Hold) -> Vector<2> {
        match m {
            Hold::Held => Vector::<2>::zeros(),
            Hold::Free => Vector::<2>::new(y[1], -OMEGA * OMEGA * y[0]),
        }
    }
    fn rhs_jac(&self, t: f64, y: &Vector<2>, m: &Hold, jac: &mut Matrix<2>, dfdt: &mut Vector<2>) -> Vector<2> {
        *jac = match m {
            Hold::Held => Matrix::<2>::zeros(),
            Hold::Free => Matrix::<2>::new(0.0, 1.0, -OMEGA * OMEGA, 0.0),
        };
        dfdt.fill(0.0);
        self.rhs(t, y, m)
    }
    fn guards(&self, t: f64, _: &Vector<2>, m: &Hold) -> Guards {
        let mut g = [f64::INFINITY; MAX_GUARDS];
        if *m == Hold::Held {
            g[0] = 1.0 - t;
        }
        g
    }
    fn on_event(&self, _: f64, y: &mut Vector<2>, m: &mut Hold, _: usize) -> usize {
        *m = Hold::Free;
        y[1] = 1.0;
        0
    }
    fn initial_mode(&self, _: f64, _: &mut Vector<2>) -> Hold {
        Hold::Held
    }
    fn next_breakpoint(&self, _: f64, _: &Hold) -> f64 {
        f64::INFINITY
    }
    fn scales(&self) -> Vector<2> {
        Vector::<2>::new(1.0 / OMEGA, 1.0)
    }
}

/// Steps taken while held, and the attempts rejected after the release.
#[derive(Default)]
struct HeldSteps {
    held: usize,
    released: bool,
}

impl Recorder<2, Hold> for HeldSteps {
    fn on_step(&mut self, mode: &Hold, _: &dyn pdl_core::solver::DenseOutput<2>) {
        if *mode == Hold::Held {
            self.held += 1;
        }
    }
    fn on_event(&mut self, _: f64, kind: usize, _: &Vector<2>, _: &Vector<2>, _: &Hold) {
        self.released |= kind == 0;
    }
}

/// docs/model.md §8, exact steps: a held phase (an error estimate of exactly 0) goes on at
/// `h_max_s` rather than growing six-fold a step from the start's tiny step, and the release
/// located in it restarts the step size from the motion's own scale, so the first steps of the
/// oscillation are not attempted with the held phase's 0.1 s and rejected one after another.
#[test]
fn a_held_phase_runs_at_the_longest_step_and_its_release_restarts_the_step_size() {
    for method in Method::ALL {
        let opts = SolverParams {
            method,
            ..SolverParams::default()
        };
        let mut rec = HeldSteps::default();
        // Half a period of the oscillation after the release.
        let sol = integrate(&HeldThenReleased, 0.0, Vector::<2>::zeros(), 1.05, &opts, &mut rec).unwrap();
        assert!(rec.released, "{}", method.name());
        // The start's step, then 0.1 s steps to the release at 1 s (the last one holds it).
        assert!(rec.held <= 12, "{}: {} steps while held", method.name(), rec.held);
        assert!(
            sol.stats.rejected <= 1,
            "{}: {} attempts rejected after the release",
            method.name(),
            sol.stats.rejected
        );
        // The oscillation itself is integrated: x(1.05) = sin(ω·0.05)/ω = 0 at half a period,
        // to 0.1 % of its amplitude 1/ω = 16 mm (Rosenbrock23, of order 2: 2.2e-6 m).
        assert!(sol.y[0].abs() < 1e-3 / OMEGA, "{}: x = {:e}", method.name(), sol.y[0]);
    }
}

/// A state decaying towards −1 mm (`x' = −r (x + 1 mm)`) through a wall at `x = 0` beyond which
/// its law stiffens without bound (`− K x²` for `x < 0`, as the valve's squeeze film does past its
/// seat): an attempt that passes the wall by much fails its error test. The contact is terminal.
struct Wall;

const WALL_RATE: f64 = 100.0;
const WALL_STIFFNESS: f64 = 1e9;

impl HybridSystem<1> for Wall {
    type Mode = ();
    const EVENT_KINDS: &'static [&'static str] = &["contact", "breakpoint"];
    const BREAKPOINT_KIND: usize = 1;
    fn rhs(&self, _: f64, y: &Vector<1>, _: &()) -> Vector<1> {
        let beyond = y[0].min(0.0);
        Vector::<1>::new(-WALL_RATE * (y[0] + 1e-3) - WALL_STIFFNESS * beyond * beyond)
    }
    fn rhs_jac(&self, t: f64, y: &Vector<1>, m: &(), jac: &mut Matrix<1>, dfdt: &mut Vector<1>) -> Vector<1> {
        let beyond = y[0].min(0.0);
        jac[(0, 0)] = -WALL_RATE - 2.0 * WALL_STIFFNESS * beyond;
        dfdt.fill(0.0);
        self.rhs(t, y, m)
    }
    fn guards(&self, _: f64, y: &Vector<1>, _: &()) -> Guards {
        let mut g = [f64::INFINITY; MAX_GUARDS];
        g[0] = y[0];
        g
    }
    fn on_event(&self, _: f64, _: &mut Vector<1>, _: &mut (), _: usize) -> usize {
        0
    }
    fn initial_mode(&self, _: f64, _: &mut Vector<1>) {}
    fn next_breakpoint(&self, _: f64, _: &()) -> f64 {
        f64::INFINITY
    }
    fn scales(&self) -> Vector<1> {
        Vector::<1>::new(1e-3)
    }
    fn is_terminal(&self, kind: usize) -> bool {
        kind == 0
    }
}

/// docs/model.md §8, crossings: an attempt rejected with its end past a guard's crossing aims
/// its retry just past the crossing the guard's line predicts, and the step accepted short of it
/// aims the next one there, so the wall is met in a step or two instead of by a string of failed
/// attempts at a step shrinking by the error's factor alone.
#[test]
fn an_attempt_failed_past_a_crossing_retries_just_past_it() {
    for method in Method::ALL {
        let opts = SolverParams {
            method,
            ..SolverParams::default()
        };
        // From 1 mm: x = 2 mm e^(−r t) − 1 mm meets the wall at t = ln 2 / r.
        let y0 = Vector::<1>::new(1e-3);
        let sol = integrate(&Wall, 0.0, y0, 1.0, &opts, &mut ()).unwrap();
        let t_wall = std::f64::consts::LN_2 / WALL_RATE;
        assert_eq!(sol.reason, StopReason::Terminal { kind: 0 }, "{}", method.name());
        assert!(
            (sol.t - t_wall).abs() < 1e-4 * t_wall,
            "{}: t = {} s against {t_wall} s",
            method.name(),
            sol.t
        );
        // Rodas4, the default: one attempt fails past the wall and its retry meets it (five
        // failed without the rule, each retry shrunk by the error's factor alone).
        if method == Method::Rodas4 {
            assert!(sol.stats.rejected <= 2, "{} attempts rejected", sol.stats.rejected);
        }
    }
}
