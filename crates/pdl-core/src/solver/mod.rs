//! The hybrid integrator: adaptive one-step methods, dense output, event location and resets.
//!
//! Generic over the system and its state size `N`; every vector and matrix is a fixed-size
//! nalgebra value on the stack, so the step loop does not touch the heap (a test counts it).
//!
//! Written here rather than taken from a crate because no Rust ODE crate combines fixed-size stack
//! state, Rosenbrock methods with an analytic `∂f/∂t`, dense-output event location and mode resets
//! of a hybrid automaton in one loop; diffsol is the closest and is benchmarked against this one.

mod auto;
mod bs3;
mod dop853;
mod dp5;
mod erk;
mod events;
pub mod lanes;
pub mod lu;
mod rosenbrock;
mod tsit5;

use crate::error::SolverError;
use crate::lanes::Real;
use crate::params::{Method, SolverParams};
use crate::system::{Guards, HybridSystem, MAX_EVENT_KINDS, MAX_GUARDS, Vector};

pub use auto::Auto;
pub use bs3::Bs3;
pub use dop853::Dop853;
pub use dp5::Dp5;
pub use rosenbrock::{Rodas4, Rosenbrock23};
pub use tsit5::Tsit5;

/// Work counters of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stats {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Right-hand-side evaluations (a fused `f` + Jacobian call counts once here).
    pub rhs_evals: u64,
    /// Jacobian evaluations.
    pub jac_evals: u64,
    /// LU factorisations of the iteration matrix.
    pub lu_decomps: u64,
    /// Events by kind, indexed as the system's `EVENT_KINDS`.
    pub events: [u64; MAX_EVENT_KINDS],
    /// Switches between the explicit and the implicit method (`auto` only).
    pub method_switches: u64,
}

impl Stats {
    /// All events of every kind.
    pub fn total_events(&self) -> u64 {
        self.events.iter().sum()
    }
}

/// A continuous solution over one step, valid on `[t0, t1]`.
pub trait DenseOutput<const N: usize> {
    /// Start of the interval (s).
    fn t0(&self) -> f64;
    /// End of the interval (s).
    fn t1(&self) -> f64;
    /// The interpolated state at `t` in `[t0, t1]`.
    fn eval(&self, t: f64) -> Vector<N>;
}

/// Receives the solution as the solver produces it. Every method has an empty default, so a
/// study that needs only the end state passes `()` and keeps nothing.
pub trait Recorder<const N: usize, M> {
    /// The initial state, after the initial mode is chosen.
    fn on_start(&mut self, _t: f64, _y: &Vector<N>, _mode: &M) {}
    /// An accepted step over `[dense.t0(), dense.t1()]` in `mode`.
    fn on_step(&mut self, _mode: &M, _dense: &dyn DenseOutput<N>) {}
    /// An event of `kind` at `t`: the state before the reset and after it, in the new mode.
    fn on_event(&mut self, _t: f64, _kind: usize, _before: &Vector<N>, _after: &Vector<N>, _mode: &M) {}
    /// Asked before every step attempt: `true` ends the run with [`SolverError::Interrupted`]
    /// (how Ctrl-C reaches a single long run; a study checks between runs instead).
    fn stop_requested(&mut self) -> bool {
        false
    }
}

impl<const N: usize, M> Recorder<N, M> for () {}

/// A borrowed recorder records as the recorder does (so a caller's recorder can sit in a pair).
impl<const N: usize, M, R: Recorder<N, M> + ?Sized> Recorder<N, M> for &mut R {
    fn on_start(&mut self, t: f64, y: &Vector<N>, mode: &M) {
        (**self).on_start(t, y, mode);
    }
    fn on_step(&mut self, mode: &M, dense: &dyn DenseOutput<N>) {
        (**self).on_step(mode, dense);
    }
    fn on_event(&mut self, t: f64, kind: usize, before: &Vector<N>, after: &Vector<N>, mode: &M) {
        (**self).on_event(t, kind, before, after, mode);
    }
    fn stop_requested(&mut self) -> bool {
        (**self).stop_requested()
    }
}

/// A pair records into both, the first first (a run's KPI tracker beside the caller's
/// recorder), and stops when either asks.
impl<const N: usize, M, A: Recorder<N, M>, B: Recorder<N, M>> Recorder<N, M> for (A, B) {
    fn on_start(&mut self, t: f64, y: &Vector<N>, mode: &M) {
        self.0.on_start(t, y, mode);
        self.1.on_start(t, y, mode);
    }
    fn on_step(&mut self, mode: &M, dense: &dyn DenseOutput<N>) {
        self.0.on_step(mode, dense);
        self.1.on_step(mode, dense);
    }
    fn on_event(&mut self, t: f64, kind: usize, before: &Vector<N>, after: &Vector<N>, mode: &M) {
        self.0.on_event(t, kind, before, after, mode);
        self.1.on_event(t, kind, before, after, mode);
    }
    fn stop_requested(&mut self) -> bool {
        self.0.stop_requested() || self.1.stop_requested()
    }
}

/// A recorder that records nothing and stops the run when `0()` says so (a signal handler's
/// flag, a pending Python signal); paired with the run's recorder, `(recorder, StopWhen(f))`.
pub struct StopWhen<F>(pub F);

/// Stop once `flag` is raised: one relaxed load per step.
pub fn stop_on_flag(flag: &std::sync::atomic::AtomicBool) -> StopWhen<impl FnMut() -> bool + '_> {
    StopWhen(move || flag.load(std::sync::atomic::Ordering::Relaxed))
}

impl<const N: usize, M, F: FnMut() -> bool> Recorder<N, M> for StopWhen<F> {
    fn stop_requested(&mut self) -> bool {
        (self.0)()
    }
}

/// Why a run that did not fail stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// It reached the requested end time.
    EndTime,
    /// A terminal event of this kind fired first.
    Terminal {
        /// The event kind, as the system's `EVENT_KINDS` index.
        kind: usize,
    },
}

/// How a finished run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution<const N: usize, M> {
    /// Why it stopped.
    pub reason: StopReason,
    /// Final time (s).
    pub t: f64,
    /// Final state.
    pub y: Vector<N>,
    /// Final mode.
    pub mode: M,
    /// Work counters.
    pub stats: Stats,
}

/// A run that stopped early: the error, where it happened, and the work done.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure<const N: usize, M> {
    /// Why it stopped.
    pub error: SolverError,
    /// The last accepted state.
    pub y: Vector<N>,
    /// The mode then; `None` when the run failed before it had one (a non-finite start).
    pub mode: Option<M>,
    /// Work counters until then.
    pub stats: Stats,
}

/// One step attempt of a method.
pub(crate) struct Attempt<const N: usize> {
    pub y1: Vector<N>,
    pub err: Vector<N>,
    /// The weighted norm of `err`, when the attempt computed it already ([`Loop::error_norm`]'s
    /// arithmetic in lanes, so the same number): the lane loops do, for all their lanes at once.
    pub norm: Option<f64>,
}

/// An embedded one-step method with dense output of its last attempted step.
pub(crate) trait Stepper<const N: usize>: DenseOutput<N> + Sized {
    /// Order of the error estimate plus one: the step-size exponent is `-1/error_exponent()`.
    fn error_exponent(&self) -> u32;
    fn new() -> Self;
    fn attempt<S: HybridSystem<N>>(
        &mut self,
        sys: &S,
        mode: &S::Mode,
        t: f64,
        y: &Vector<N>,
        h: f64,
        stats: &mut Stats,
    ) -> Result<Attempt<N>, SolverError>;
    /// The last attempt was accepted: cached values at its start no longer apply.
    fn accepted(&mut self);
    /// The state or mode was reset: forget every cached value.
    fn invalidate(&mut self);
    /// Shorten the dense interval to end at `t` (an event inside the step).
    fn truncate(&mut self, t: f64);
    /// The cached right-hand side at the start of the next step (first-same-as-last methods),
    /// for [`HybridSystem::patch_rhs`] after a breakpoint; `None` if there is none.
    fn fsal_mut(&mut self) -> Option<&mut Vector<N>> {
        None
    }
    /// A second, lower-order error estimate of the last attempt (DOP853's third-order one), whose
    /// weighted norm [`Stepper::combine_error_norms`] folds into the first's.
    #[inline(always)]
    fn second_error(&self) -> Option<&Vector<N>> {
        None
    }
    /// The error norm from the weighted norms of the two estimates (called only with a
    /// [`Stepper::second_error`]).
    #[inline(always)]
    fn combine_error_norms(&self, first: f64, _second: f64) -> f64 {
        first
    }
    /// The last attempt was accepted and its dense output will be read: build what it needs
    /// beyond the step's own stages (DOP853's three extra stages), so rejected steps never pay.
    #[inline(always)]
    fn prepare_dense<S: HybridSystem<N>>(&mut self, _sys: &S, _mode: &S::Mode, _stats: &mut Stats) {}
}

/// `err^(-1/k)` without `powf` for the exponents the methods use.
#[inline]
fn inverse_root(err: f64, k: u32) -> f64 {
    match k {
        3 => 1.0 / err.cbrt(),
        4 => 1.0 / err.sqrt().sqrt(),
        5 => inverse_fifth_root(err),
        8 => 1.0 / err.sqrt().sqrt().sqrt(),
        _ => err.powf(-1.0 / k as f64),
    }
}

/// `x^(-1/5)` for positive finite `x`, the DP5 / Tsit5 step-size factor: a guess from the
/// exponent bits (`bits(y) ≈ bits(1) + (bits(1) − bits(x))/5`, within 12 %) and two
/// division-free Newton steps on `y⁻⁵ = x`, `y ← y(6 − x y⁵)/5` (each takes a relative error `e`
/// to about `3e²`), which leave it below 1 %. That is all a step-size factor needs (it is scaled
/// by 0.9 and clamped to [0.2, 6]), and it takes 20 ns less a step than `powf` or four Newton
/// steps: 15 % of a bare DP5 step on a 4-state system (`cargo bench --bench valve -- step_cost`).
#[inline]
fn inverse_fifth_root(x: f64) -> f64 {
    const ONE_BITS: i64 = 0x3FF0_0000_0000_0000;
    let guess_bits = ONE_BITS + (ONE_BITS - x.to_bits() as i64) / 5;
    let mut y = f64::from_bits(guess_bits as u64);
    for _ in 0..2 {
        let y2 = y * y;
        y *= (6.0 - x * y2 * y2 * y) * 0.2;
    }
    y
}

/// `$f::<G.., M, N>(args)` with `M` the stepper of `$method`: the one dispatch from a run's
/// `solver.method` to the monomorphised loop, for every entry point.
macro_rules! for_method {
    ($method:expr, $f:ident::<$($g:ty),*>[$n:ident]($($arg:expr),* $(,)?)) => {
        match $method {
            Method::Rodas4 => $f::<$($g,)* Rodas4<$n>, $n>($($arg),*),
            Method::Rosenbrock23 => $f::<$($g,)* Rosenbrock23<$n>, $n>($($arg),*),
            Method::Dp5 => $f::<$($g,)* Dp5<$n>, $n>($($arg),*),
            Method::Tsit5 => $f::<$($g,)* Tsit5<$n>, $n>($($arg),*),
            Method::Bs3 => $f::<$($g,)* Bs3<$n>, $n>($($arg),*),
            Method::Dop853 => $f::<$($g,)* Dop853<$n>, $n>($($arg),*),
            Method::Auto => $f::<$($g,)* Auto<$n>, $n>($($arg),*),
        }
    };
}

/// Integrate `sys` from `(t0, y0)` to `t_end` with the method and tolerances of `opts`.
pub fn integrate<S, R, const N: usize>(
    sys: &S,
    t0: f64,
    y0: Vector<N>,
    t_end: f64,
    opts: &SolverParams,
    recorder: &mut R,
) -> Result<Solution<N, S::Mode>, Box<Failure<N, S::Mode>>>
where
    S: HybridSystem<N>,
    R: Recorder<N, S::Mode>,
{
    for_method!(opts.method, drive::<S, R>[N](sys, t0, y0, None, t_end, opts, recorder))
}

/// Integrate `sys` from `(t0, y0)` in `mode` (a run's state where an earlier integration left
/// it, not a start to classify) to `t_end`: a co-simulation step, whose inputs changed at `t0`.
/// The guards the new inputs violate fire first.
pub fn resume<S, R, const N: usize>(
    sys: &S,
    t0: f64,
    y0: Vector<N>,
    mode: S::Mode,
    t_end: f64,
    opts: &SolverParams,
    recorder: &mut R,
) -> Result<Solution<N, S::Mode>, Box<Failure<N, S::Mode>>>
where
    S: HybridSystem<N>,
    R: Recorder<N, S::Mode>,
{
    for_method!(
        opts.method,
        drive::<S, R>[N](sys, t0, y0, Some(mode), t_end, opts, recorder)
    )
}

/// Where a resumable integration stopped ([`Integration::advance`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// At a breakpoint the caller asked to see first: the breakpoint is applied by the next
    /// `advance`, after the caller has changed the mode (an ECU command arriving from outside).
    Paused,
    /// At the end time or a terminal event.
    Finished,
}

/// An integration the caller advances piece by piece: the same loop as [`integrate`], held
/// between calls with its step size, cached stages and guards, so a run advanced in pieces is
/// the run integrated at once, to the bit (a hardware-in-the-loop plant between ECU commands).
pub trait Integration<S: HybridSystem<N>, R, const N: usize> {
    /// Integrate until the next breakpoint at which `pause(t, mode)` is true (left unapplied), or
    /// to the end. A paused breakpoint is applied first on the next call, without asking again.
    fn advance(
        &mut self,
        recorder: &mut R,
        pause: &mut dyn FnMut(f64, &S::Mode) -> bool,
    ) -> Result<Progress, Box<Failure<N, S::Mode>>>;
    /// Current time (s).
    fn t(&self) -> f64;
    /// Current state.
    fn y(&self) -> &Vector<N>;
    /// Current mode.
    fn mode(&self) -> &S::Mode;
    /// The mode, to change before a paused breakpoint is applied.
    fn mode_mut(&mut self) -> &mut S::Mode;
    /// The run as it stands: its end if [`Progress::Finished`], else where it was left.
    fn solution(&self) -> Solution<N, S::Mode>;
}

/// Start a resumable [`Integration`] of `sys` from `(t0, y0)` to `t_end`: the initial mode is
/// chosen and its guards settled, no step is taken.
#[allow(clippy::type_complexity)]
pub fn start<'a, S, R, const N: usize>(
    sys: &'a S,
    t0: f64,
    y0: Vector<N>,
    t_end: f64,
    opts: &'a SolverParams,
    recorder: &mut R,
) -> Result<Box<dyn Integration<S, R, N> + 'a>, Box<Failure<N, S::Mode>>>
where
    S: HybridSystem<N>,
    R: Recorder<N, S::Mode> + 'a,
{
    fn boxed<'a, S, R, M, const N: usize>(
        sys: &'a S,
        t0: f64,
        y0: Vector<N>,
        t_end: f64,
        opts: &'a SolverParams,
        recorder: &mut R,
    ) -> Result<Box<dyn Integration<S, R, N> + 'a>, Box<Failure<N, S::Mode>>>
    where
        S: HybridSystem<N>,
        R: Recorder<N, S::Mode> + 'a,
        M: Stepper<N> + 'a,
    {
        Ok(Box::new(Driver::<S, M, N>::start(sys, t0, y0, t_end, opts, recorder)?))
    }
    for_method!(opts.method, boxed::<S, R>[N](sys, t0, y0, t_end, opts, recorder))
}

/// Step-size controller constants (Hairer & Wanner's usual values).
const SAFETY: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 6.0;
/// Floor of the remembered error of the last accepted step in the predictive controller, so a
/// step that was exact (a held core) does not make the next prediction blow up (Hairer's RODAS).
const ERR_ACC_MIN: f64 = 1e-2;
/// How far past a predicted guard crossing the step after a rejection aims (a fraction of the
/// predicted time to it), so the step that meets the crossing passes it by little
/// ([`events::crossing_time`], docs/model.md §8).
const CROSSING_MARGIN: f64 = 1.0 / 32.0;

/// The factor on an accepted step `h` of error `err` (docs/model.md §8): the classical
/// `0.9·err^(-1/k)`, or Gustafsson's predictive `0.9·(h/h_acc)·(err_acc/err²)^(1/k)` if that is
/// smaller (Gustafsson 1994; Hairer & Wanner II, §IV.8, eq. 8.21: RODAS's default), where
/// `(h_acc, err_acc)` is the step accepted before it since the last event or breakpoint. When
/// the step the dynamics need shrinks from step to step (a core closing on its seat), the
/// classical rule keeps proposing the step just accepted and every other attempt fails; the
/// ratio of the two errors sees the trend. Both clamped to `[0.2, fac_max]`.
#[inline]
fn predictive_factor(err: f64, h: f64, last_accepted: Option<(f64, f64)>, k: u32, fac_max: f64) -> f64 {
    let err = err.max(1e-10);
    let classical = (SAFETY * inverse_root(err, k)).clamp(FAC_MIN, fac_max);
    match last_accepted {
        Some((h_acc, err_acc)) => {
            let predicted = (SAFETY * (h / h_acc) * inverse_root(err * err / err_acc, k)).clamp(FAC_MIN, fac_max);
            classical.min(predicted)
        }
        None => classical,
    }
}

/// Weighted RMS norm of an error estimate, Hairer's `sc_i = atol_i + rtol·max(|y_i|, |y1_i|)`,
/// `√(Σ (err_i/sc_i)² / N)`: of one run (`f64`), or of several in lanes ([`lanes`]) with the
/// same operations in the same order, so each lane's is the scalar norm to the bit.
#[inline(always)]
pub(crate) fn weighted_rms<R: Real, const N: usize>(
    atol: impl Fn(usize) -> R,
    rtol: R,
    y: impl Fn(usize) -> R,
    y1: impl Fn(usize) -> R,
    err: impl Fn(usize) -> R,
) -> R {
    let mut sum = R::splat(0.0);
    for i in 0..N {
        let sc = atol(i) + rtol * y(i).abs().max(y1(i).abs());
        let e = err(i) / sc;
        sum += e * e;
    }
    (sum / R::splat(N as f64)).sqrt()
}

/// Most events that may fire at one instant before the run is declared an event storm.
const MAX_CASCADE: usize = 16;

struct Loop<'a, S: HybridSystem<N>, const N: usize> {
    sys: &'a S,
    opts: &'a SolverParams,
    atol: Vector<N>,
    t: f64,
    y: Vector<N>,
    mode: S::Mode,
    stats: Stats,
    /// Set when a terminal event fired.
    terminal: Option<usize>,
    /// Each guard's floor: it fires below `−floor` ([`events::first_crossing`]).
    floor: Guards,
    /// Start (s) of the current event-rate window, and the events in it.
    window_t0: f64,
    window_events: u64,
}

/// Width of the windows over which `solver.max_events_per_s` is counted (s).
const RATE_WINDOW_S: f64 = 1e-3;

impl<S: HybridSystem<N>, const N: usize> Loop<'_, S, N> {
    fn fail(&self, error: SolverError) -> Box<Failure<N, S::Mode>> {
        Box::new(Failure {
            error,
            y: self.y,
            mode: Some(self.mode),
            stats: self.stats,
        })
    }

    /// Weighted RMS norm of an error estimate ([`weighted_rms`]).
    #[inline]
    fn error_norm(&self, err: &Vector<N>, y1: &Vector<N>) -> f64 {
        weighted_rms::<f64, N>(|i| self.atol[i], self.opts.rtol, |i| self.y[i], |i| y1[i], |i| err[i])
    }

    /// Fire every guard already violated at the current state (after a reset or a jump in the
    /// inputs), until the state is consistent with its mode.
    fn settle<R: Recorder<N, S::Mode>>(&mut self, recorder: &mut R) -> Result<Guards, Box<Failure<N, S::Mode>>> {
        for _ in 0..MAX_CASCADE {
            let g = self.sys.guards(self.t, &self.y, &self.mode);
            if self.terminal.is_some() {
                return Ok(g);
            }
            match (0..MAX_GUARDS).find(|&i| events::violated(g[i], self.floor[i])) {
                None => return Ok(g),
                Some(i) => self.fire(i, recorder)?,
            }
        }
        Err(self.fail(SolverError::EventStorm {
            t_s: self.t,
            max_events: self.stats.total_events(),
        }))
    }

    /// Apply the breakpoint due at the current time, then settle the guards it violated.
    fn breakpoint<R: Recorder<N, S::Mode>>(&mut self, recorder: &mut R) -> Result<Guards, Box<Failure<N, S::Mode>>> {
        let before = self.y;
        let kind = self.sys.on_breakpoint(self.t, &mut self.y, &mut self.mode);
        self.count_event(kind)?;
        recorder.on_event(self.t, kind, &before, &self.y, &self.mode);
        if self.sys.is_terminal(kind) {
            self.terminal = Some(kind);
        }
        self.settle(recorder)
    }

    fn fire<R: Recorder<N, S::Mode>>(
        &mut self,
        guard: usize,
        recorder: &mut R,
    ) -> Result<(), Box<Failure<N, S::Mode>>> {
        let before = self.y;
        let kind = self.sys.on_event(self.t, &mut self.y, &mut self.mode, guard);
        self.count_event(kind)?;
        recorder.on_event(self.t, kind, &before, &self.y, &self.mode);
        if self.sys.is_terminal(kind) {
            self.terminal = Some(kind);
        }
        Ok(())
    }

    fn count_event(&mut self, kind: usize) -> Result<(), Box<Failure<N, S::Mode>>> {
        self.stats.events[kind] += 1;
        if self.t - self.window_t0 > RATE_WINDOW_S {
            self.window_t0 = self.t;
            self.window_events = 0;
        }
        self.window_events += 1;
        if self.window_events as f64 > self.opts.max_events_per_s * RATE_WINDOW_S {
            return Err(self.fail(SolverError::EventRate {
                t_s: self.t,
                max_per_s: self.opts.max_events_per_s,
            }));
        }
        if self.stats.total_events() > self.opts.max_events {
            return Err(self.fail(SolverError::EventStorm {
                t_s: self.t,
                max_events: self.opts.max_events,
            }));
        }
        Ok(())
    }

    /// Hairer's starting step: `h ≈ (0.01/max(‖f‖, ‖f'‖))^(1/p)`, capped by the interval.
    fn initial_step(&mut self, order: u32, span: f64) -> f64 {
        let f0 = self.sys.rhs(self.t, &self.y, &self.mode);
        self.stats.rhs_evals += 1;
        let norm = |v: &Vector<N>, y: &Vector<N>| {
            let mut s = 0.0;
            for i in 0..N {
                let e = v[i] / (self.atol[i] + self.opts.rtol * y[i].abs());
                s += e * e;
            }
            (s / N as f64).sqrt()
        };
        let d0 = norm(&self.y, &self.y);
        let d1 = norm(&f0, &self.y);
        let h0 = if d0 < 1e-5 || d1 < 1e-5 { 1e-6 } else { 0.01 * d0 / d1 };
        let h0 = h0.min(span);
        let y1 = self.y + f0 * h0;
        let f1 = self.sys.rhs(self.t + h0, &y1, &self.mode);
        self.stats.rhs_evals += 1;
        let d2 = norm(&(f1 - f0), &self.y) / h0;
        let dmax = d1.max(d2);
        let h1 = if dmax <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / dmax).powf(1.0 / order as f64)
        };
        (100.0 * h0).min(h1).min(span).min(self.opts.h_max_s)
    }
}

/// The loop from `(t0, y0)` to `t_end`, in `mode` if given (a resumed run), else in the mode the
/// system classifies `y0` into.
#[allow(clippy::too_many_arguments)]
fn drive<S, R, M, const N: usize>(
    sys: &S,
    t0: f64,
    y0: Vector<N>,
    mode: Option<S::Mode>,
    t_end: f64,
    opts: &SolverParams,
    recorder: &mut R,
) -> Result<Solution<N, S::Mode>, Box<Failure<N, S::Mode>>>
where
    S: HybridSystem<N>,
    R: Recorder<N, S::Mode>,
    M: Stepper<N>,
{
    let mut driver = Driver::<S, M, N>::start_in(sys, t0, y0, mode, t_end, opts, recorder)?;
    driver.run(recorder, &mut |_, _| false)?;
    Ok(driver.solution())
}

/// A step the loop is about to attempt ([`Driver::next`]).
#[derive(Debug, Clone, Copy)]
struct Pending {
    /// The step size (s), cut to land on the next breakpoint.
    h_try: f64,
    /// Whether the step ends on the breakpoint `t_stop`.
    hits_stop: bool,
    /// The next breakpoint or the end (s).
    t_stop: f64,
}

/// What the loop does next.
enum Next {
    /// Attempt this step.
    Attempt(Pending),
    /// The run finished or paused.
    Done(Progress),
}

/// A breakpoint due at the current time that a pause held back.
#[derive(Debug, Clone, Copy)]
enum Held {
    /// Due at the top of the loop (an event ended a step on it).
    Now,
    /// Due at the end of an accepted step, with the event count before it.
    AfterStep { events_before: u64 },
}

/// The integration loop with everything it carries from one step to the next.
struct Driver<'a, S: HybridSystem<N>, M: Stepper<N>, const N: usize> {
    lp: Loop<'a, S, N>,
    stepper: M,
    t_end: f64,
    fixed: bool,
    h: f64,
    g0: Guards,
    last_rejected: bool,
    /// The last accepted step `(h, max(err, 1e-2))` since the last event or breakpoint, for
    /// the predictive step-size controller ([`predictive_factor`]).
    last_accepted: Option<(f64, f64)>,
    /// The guard the last rejected attempt crossed (its end state below the guard's floor), if
    /// the step after it was then accepted short of the crossing: that step's end aims at it.
    crossing: Option<usize>,
    held: Option<Held>,
}

impl<'a, S: HybridSystem<N>, M: Stepper<N>, const N: usize> Driver<'a, S, M, N> {
    fn start<R: Recorder<N, S::Mode>>(
        sys: &'a S,
        t0: f64,
        y0: Vector<N>,
        t_end: f64,
        opts: &'a SolverParams,
        recorder: &mut R,
    ) -> Result<Self, Box<Failure<N, S::Mode>>> {
        Self::start_in(sys, t0, y0, None, t_end, opts, recorder)
    }

    /// [`Driver::start`] in `mode` if given, else in the mode the system classifies `y0` into.
    fn start_in<R: Recorder<N, S::Mode>>(
        sys: &'a S,
        t0: f64,
        mut y0: Vector<N>,
        mode: Option<S::Mode>,
        t_end: f64,
        opts: &'a SolverParams,
        recorder: &mut R,
    ) -> Result<Self, Box<Failure<N, S::Mode>>> {
        // A start the system cannot even classify into a mode is refused before it is asked to.
        if !y0.iter().all(|v| v.is_finite()) {
            return Err(Box::new(Failure {
                error: SolverError::NonFinite { t_s: t0 },
                y: y0,
                mode: None,
                stats: Stats::default(),
            }));
        }
        let mode = match mode {
            Some(m) => m,
            None => sys.initial_mode(t0, &mut y0),
        };
        let mut lp = Loop {
            sys,
            opts,
            atol: sys.scales() * opts.atol,
            t: t0,
            y: y0,
            mode,
            stats: Stats::default(),
            terminal: None,
            floor: sys.guard_scales().map(|s| s * opts.atol),
            window_t0: t0,
            window_events: 0,
        };
        let stepper = M::new();
        recorder.on_start(lp.t, &lp.y, &lp.mode);
        let g0 = lp.settle(recorder)?;
        let fixed = opts.fixed_step_s > 0.0;
        let h = if fixed {
            opts.fixed_step_s
        } else {
            lp.initial_step(stepper.error_exponent(), t_end - t0)
        };
        Ok(Driver {
            lp,
            stepper,
            t_end,
            fixed,
            h,
            g0,
            last_rejected: false,
            last_accepted: None,
            crossing: None,
            held: None,
        })
    }

    /// Apply the breakpoint due now, as the loop does where it meets one.
    fn apply_breakpoint<R: Recorder<N, S::Mode>>(
        &mut self,
        held: Held,
        recorder: &mut R,
    ) -> Result<(), Box<Failure<N, S::Mode>>> {
        let lp = &mut self.lp;
        self.last_accepted = None;
        self.crossing = None;
        match held {
            Held::Now => {
                self.stepper.invalidate();
                self.g0 = lp.breakpoint(recorder)?;
            }
            Held::AfterStep { events_before } => {
                self.g0 = lp.breakpoint(recorder)?;
                // Only the breakpoint itself fired: the system may patch the cached first
                // stage rather than have it recomputed.
                let patched = lp.stats.total_events() == events_before + 1
                    && self
                        .stepper
                        .fsal_mut()
                        .is_some_and(|f| lp.sys.patch_rhs(lp.t, &lp.y, &lp.mode, f));
                if !patched {
                    self.stepper.invalidate();
                }
            }
        }
        Ok(())
    }

    fn run<R, P>(&mut self, recorder: &mut R, pause: &mut P) -> Result<Progress, Box<Failure<N, S::Mode>>>
    where
        R: Recorder<N, S::Mode>,
        P: FnMut(f64, &S::Mode) -> bool + ?Sized,
    {
        loop {
            match self.next(recorder, pause)? {
                Next::Done(progress) => return Ok(progress),
                Next::Attempt(pending) => {
                    let lp = &mut self.lp;
                    let attempt = self
                        .stepper
                        .attempt(lp.sys, &lp.mode, lp.t, &lp.y, pending.h_try, &mut lp.stats);
                    if let Some(progress) = self.finish(pending, attempt, recorder, pause)? {
                        return Ok(progress);
                    }
                }
            }
        }
    }

    /// The loop up to its next step attempt: breakpoints due now are applied, the limits checked
    /// and the step size chosen; or the run is done (or paused). A lane integrator
    /// ([`lanes`]) makes the attempt of several runs at once between this and [`Driver::finish`].
    #[inline]
    fn next<R, P>(&mut self, recorder: &mut R, pause: &mut P) -> Result<Next, Box<Failure<N, S::Mode>>>
    where
        R: Recorder<N, S::Mode>,
        P: FnMut(f64, &S::Mode) -> bool + ?Sized,
    {
        if let Some(held) = self.held.take() {
            self.apply_breakpoint(held, recorder)?;
        }
        let (sys, opts, t_end, fixed) = (self.lp.sys, self.lp.opts, self.t_end, self.fixed);
        while self.lp.t < t_end && self.lp.terminal.is_none() {
            let lp = &mut self.lp;
            if recorder.stop_requested() {
                return Err(lp.fail(SolverError::Interrupted { t_s: lp.t }));
            }
            if lp.stats.accepted + lp.stats.rejected >= opts.max_steps {
                return Err(lp.fail(SolverError::MaxStepsExceeded {
                    t_s: lp.t,
                    max_steps: opts.max_steps,
                }));
            }
            let t_stop = sys.next_breakpoint(lp.t, &lp.mode).min(t_end);
            debug_assert!(t_stop >= lp.t, "breakpoint {t_stop} s is before t = {} s", lp.t);
            if t_stop <= lp.t && t_stop < t_end {
                // An event located at the very end of a step that ended on a breakpoint: the
                // breakpoint is due now, not after a zero-length step (which Rosenbrock cannot take).
                if pause(lp.t, &lp.mode) {
                    self.held = Some(Held::Now);
                    return Ok(Next::Done(Progress::Paused));
                }
                self.apply_breakpoint(Held::Now, recorder)?;
                continue;
            }
            let h = if fixed {
                opts.fixed_step_s
            } else {
                self.h.min(opts.h_max_s)
            };
            // Land exactly on a breakpoint rather than leave a sliver step before it.
            let hits_stop = lp.t + 1.01 * h >= t_stop;
            let h_try = if hits_stop { t_stop - lp.t } else { h };
            return Ok(Next::Attempt(Pending {
                h_try,
                hits_stop,
                t_stop,
            }));
        }
        Ok(Next::Done(Progress::Finished))
    }

    /// The rest of the loop after the attempt [`Driver::next`] asked for: accept or reject,
    /// locate events and apply them, and the breakpoint the step ended on. `Some` when the run
    /// paused there.
    #[inline]
    fn finish<R, P>(
        &mut self,
        pending: Pending,
        attempt: Result<Attempt<N>, SolverError>,
        recorder: &mut R,
        pause: &mut P,
    ) -> Result<Option<Progress>, Box<Failure<N, S::Mode>>>
    where
        R: Recorder<N, S::Mode>,
        P: FnMut(f64, &S::Mode) -> bool + ?Sized,
    {
        let (sys, opts, t_end, fixed) = (self.lp.sys, self.lp.opts, self.t_end, self.fixed);
        let Pending {
            h_try,
            hits_stop,
            t_stop,
        } = pending;
        let lp = &mut self.lp;
        let stepper = &mut self.stepper;
        let (y1, err_norm) = match attempt {
            Ok(a) => {
                let mut e = a.norm.unwrap_or_else(|| lp.error_norm(&a.err, &a.y1));
                if let Some(second) = stepper.second_error() {
                    e = stepper.combine_error_norms(e, lp.error_norm(second, &a.y1));
                }
                (
                    a.y1,
                    if e.is_finite() && a.y1.iter().all(|v| v.is_finite()) {
                        e
                    } else {
                        f64::INFINITY
                    },
                )
            }
            Err(SolverError::SingularMatrix { .. }) => (lp.y, f64::INFINITY),
            Err(e) => return Err(lp.fail(e)),
        };

        if fixed && !err_norm.is_finite() {
            return Err(lp.fail(SolverError::NonFinite { t_s: lp.t }));
        }
        if err_norm > 1.0 && !fixed {
            lp.stats.rejected += 1;
            let factor = if err_norm.is_finite() {
                (SAFETY * inverse_root(err_norm, stepper.error_exponent())).max(FAC_MIN)
            } else {
                0.25
            };
            let mut h = h_try * factor;
            // An attempt that failed past a guard crossing (a core reaching its seat, where the
            // squeeze film stiffens without bound): aim the retry just past the crossing the
            // guards' line predicts, if that is shorter, so the step that meets it overshoots
            // by little instead of failing again and again at a shrinking step.
            if err_norm.is_finite() {
                let g1 = sys.guards(lp.t + h_try, &y1, &lp.mode);
                let crossed = events::crossing_time(&self.g0, &g1, &lp.floor, h_try, None)
                    .filter(|&(_, i)| events::violated(g1[i], lp.floor[i]));
                if let Some((tau, i)) = crossed {
                    // No shorter than the error's own floor: an end state far past the crossing
                    // is itself far off, and so is a line through it.
                    h = h.min(tau * (1.0 + CROSSING_MARGIN)).max(h_try * FAC_MIN);
                    self.crossing = Some(i);
                }
            }
            self.h = h;
            self.last_rejected = true;
            if h < opts.h_min_s {
                let error = if err_norm.is_finite() {
                    SolverError::StepSizeTooSmall { t_s: lp.t, h_s: h }
                } else {
                    SolverError::NonFinite { t_s: lp.t }
                };
                return Err(lp.fail(error));
            }
            return Ok(None);
        }

        lp.stats.accepted += 1;
        let fac_max = if self.last_rejected { 1.0 } else { FAC_MAX };
        self.last_rejected = false;
        let k = stepper.error_exponent();
        // An exact step (an error estimate of 0: nothing moved, as while the core is held at a
        // stop) says nothing about how long the next may be; the run goes on at `h_max_s`, which
        // the breakpoints and guards still cut (docs/model.md §8).
        let exact = err_norm == 0.0;
        self.h = if exact && fac_max > 1.0 {
            opts.h_max_s
        } else {
            h_try * predictive_factor(err_norm, h_try, self.last_accepted, k, fac_max)
        };
        self.last_accepted = Some((h_try, err_norm.max(ERR_ACC_MIN)));

        let t1 = if hits_stop { t_stop } else { lp.t + h_try };
        stepper.prepare_dense(sys, &lp.mode, &mut lp.stats);
        let g1 = sys.guards(t1, &y1, &lp.mode);
        match events::first_crossing(sys, &lp.mode, &*stepper, &self.g0, &g1, &lp.floor, opts.event_tol_s) {
            Some((t_event, guard)) => {
                self.last_accepted = None;
                self.crossing = None;
                stepper.truncate(t_event);
                recorder.on_step(&lp.mode, &*stepper);
                lp.t = t_event;
                lp.y = stepper.eval(t_event);
                lp.fire(guard, recorder)?;
                stepper.invalidate();
                self.g0 = lp.settle(recorder)?;
                if exact && !fixed && lp.t < t_end {
                    // The event ended a held phase, whose step is no measure of the motion it
                    // starts: start that as a run starts (Hairer's estimate), if that is shorter.
                    self.h = self.h.min(lp.initial_step(k, t_end - lp.t));
                }
            }
            None => {
                // The step after a rejection past a crossing ended short of it: the next one
                // aims just past where the guard's line from this step meets the floor.
                if let Some(i) = self.crossing.take() {
                    if let Some((tau, _)) = events::crossing_time(&self.g0, &g1, &lp.floor, h_try, Some(i)) {
                        let ahead = tau - h_try;
                        if ahead > 0.0 {
                            self.h = self.h.min(ahead * (1.0 + CROSSING_MARGIN));
                        }
                    }
                }
                recorder.on_step(&lp.mode, &*stepper);
                lp.t = t1;
                lp.y = y1;
                stepper.accepted();
                self.g0 = g1;
                if hits_stop && t_stop < t_end {
                    let held = Held::AfterStep {
                        events_before: lp.stats.total_events(),
                    };
                    if pause(lp.t, &lp.mode) {
                        self.held = Some(held);
                        return Ok(Some(Progress::Paused));
                    }
                    self.apply_breakpoint(held, recorder)?;
                }
            }
        }
        Ok(None)
    }

    fn solution(&self) -> Solution<N, S::Mode> {
        let lp = &self.lp;
        Solution {
            reason: lp
                .terminal
                .map_or(StopReason::EndTime, |kind| StopReason::Terminal { kind }),
            t: lp.t,
            y: lp.y,
            mode: lp.mode,
            stats: lp.stats,
        }
    }
}

impl<'a, S, R, M, const N: usize> Integration<S, R, N> for Driver<'a, S, M, N>
where
    S: HybridSystem<N>,
    R: Recorder<N, S::Mode>,
    M: Stepper<N>,
{
    fn advance(
        &mut self,
        recorder: &mut R,
        pause: &mut dyn FnMut(f64, &S::Mode) -> bool,
    ) -> Result<Progress, Box<Failure<N, S::Mode>>> {
        self.run(recorder, pause)
    }
    fn t(&self) -> f64 {
        self.lp.t
    }
    fn y(&self) -> &Vector<N> {
        &self.lp.y
    }
    fn mode(&self) -> &S::Mode {
        &self.lp.mode
    }
    fn mode_mut(&mut self) -> &mut S::Mode {
        &mut self.lp.mode
    }
    fn solution(&self) -> Solution<N, S::Mode> {
        Driver::solution(self)
    }
}

#[cfg(test)]
mod tests {
    use super::{FAC_MAX, FAC_MIN, inverse_root, predictive_factor};

    /// The step-size factor for every method's exponent matches `powf` over the whole range the
    /// controller sees (errors from 1e-10 to 1e10 of the tolerance): exactly for the square and
    /// cube roots, within 1 % for the approximate fifth root.
    #[test]
    fn inverse_root_matches_powf() {
        for k in [3, 4, 5, 6, 8] {
            let mut worst: f64 = 0.0;
            for i in 0..=4000 {
                let err = 10f64.powf(-10.0 + 20.0 * i as f64 / 4000.0);
                let exact = err.powf(-1.0 / k as f64);
                worst = worst.max((inverse_root(err, k) / exact - 1.0).abs());
            }
            let bound = if k == 5 { 1e-2 } else { 1e-12 };
            assert!(worst < bound, "k = {k}: worst relative error {worst:e}");
        }
    }

    /// Gustafsson's predictor shortens the step when the error grows from one accepted step to
    /// the next at the same `h` (a core closing on its seat), leaves the classical factor when
    /// it falls, and without a previous step is the classical factor itself.
    #[test]
    fn predictive_factor_sees_a_growing_error() {
        let classical = |err: f64| (0.9 * err.powf(-0.25)).clamp(FAC_MIN, FAC_MAX);
        // Error 0.5 then 0.8 at the same step: the classical rule would keep h (0.951),
        // the prediction 0.9·(0.5/0.64)^(1/4) = 0.846 shortens it.
        let growing = predictive_factor(0.8, 1e-4, Some((1e-4, 0.5)), 4, FAC_MAX);
        assert!((growing - 0.9 * (0.5f64 / 0.64).powf(0.25)).abs() < 1e-12, "{growing}");
        assert!(growing < classical(0.8) - 0.1);
        // Falling error: the classical factor, which is the smaller one then.
        let falling = predictive_factor(0.3, 1e-4, Some((1e-4, 0.6)), 4, FAC_MAX);
        assert_eq!(falling, classical(0.3));
        assert_eq!(predictive_factor(0.8, 1e-4, None, 4, FAC_MAX), classical(0.8));
        // No growth right after a rejection, whatever the prediction.
        assert!(predictive_factor(1e-6, 1e-4, Some((1e-4, 0.5)), 4, 1.0) <= 1.0);
    }
}
