//! Several runs at once, one per lane of a vector register (docs/model.md §13).
//!
//! Each lane is an independent run with its own time, step size, error control, breakpoints,
//! events and resets: its own `Driver`, the scalar loop itself. Only the step attempt is made
//! for all lanes together (`LaneKernel`): an explicit Runge-Kutta attempt's stages, or a Rodas4
//! attempt's Jacobian, LU and stages (`rodas4`), with the system's right-hand side ([`LaneLaw`])
//! in [`Lanes`], which are the scalar operations lane by lane. So a run's result does not depend on which runs share its lanes, or on the lane
//! width: it is the scalar path's to the bit, with the same events in the same order
//! (`tests/lanes.rs`).
//!
//! A lane whose run ends takes the next run from the queue at once, so lanes idle only when the
//! queue runs dry (they then repeat a busy lane's attempt, whose result is dropped). `auto`'s
//! implicit attempts are made lane by lane.

use super::dp5::Dp5Tableau;
use super::erk::{Erk, Tableau};
mod rodas4;

use super::lu::DENSE_UP_TO;
use super::rosenbrock::Rodas4;
use super::{Attempt, Auto, Dp5, Driver, Failure, Next, Pending, Recorder, Solution, Stats, Stepper, weighted_rms};
use crate::error::SolverError;
use crate::lanes::{Isa, Lanes, Real, dispatch};
use crate::params::{Method, SolverParams};
use crate::system::{HybridSystem, LaneLaw, Vector};

/// A stepper whose attempts can be made in lanes: those its explicit Runge-Kutta stepper
/// (tableau `T`, `K` stage vectors, `F` interpolant vectors) makes.
pub(crate) trait LaneStepper<T: Tableau, const N: usize, const K: usize, const F: usize>: Stepper<N> {
    /// Before an attempt: the explicit stepper that makes it, or `None` if this one is not
    /// explicit (then [`Stepper::attempt`] makes it).
    fn explicit(&mut self, stats: &mut Stats) -> Option<&mut Erk<T, N, K, F>>;
    /// The explicit stepper, once [`LaneStepper::explicit`] said it makes this attempt.
    fn erk(&mut self) -> &mut Erk<T, N, K, F>;
    /// After an explicit attempt made in lanes.
    fn explicit_done(&mut self) {}
}

impl<T: Tableau, const N: usize, const K: usize, const F: usize> LaneStepper<T, N, K, F> for Erk<T, N, K, F> {
    #[inline(always)]
    fn explicit(&mut self, _stats: &mut Stats) -> Option<&mut Erk<T, N, K, F>> {
        Some(self)
    }
    #[inline(always)]
    fn erk(&mut self) -> &mut Erk<T, N, K, F> {
        self
    }
}

/// A stepper whose attempts the lane loop makes for all its lanes at once: DP5 and `auto`
/// ([`LaneStepper`]), and Rodas4 for systems factorised densely.
pub(crate) trait LaneKernel<const N: usize>: Stepper<N> + Sized {
    /// Every busy lane's pending attempt, into its slot: those that can be made in lanes
    /// together (with `pack`), the others one by one.
    fn attempt_lanes<'a, S, R, P, const L: usize>(pack: Option<&P>, slots: &mut [Option<Slot<'a, S, Self, R, N>>; L])
    where
        S: HybridSystem<N> + 'a,
        P: LaneLaw<'a, S, N, L>;
}

/// DP5 and `auto`: their explicit attempts in lanes, `auto`'s implicit ones one by one.
impl<M: LaneStepper<Dp5Tableau, N, 7, 5>, const N: usize> LaneKernel<N> for M {
    #[inline(always)]
    fn attempt_lanes<'a, S, R, P, const L: usize>(pack: Option<&P>, slots: &mut [Option<Slot<'a, S, Self, R, N>>; L])
    where
        S: HybridSystem<N> + 'a,
        P: LaneLaw<'a, S, N, L>,
    {
        attempt::<S, R, Self, P, Dp5Tableau, N, 7, 5, L>(pack, slots);
    }
}

impl<const N: usize> LaneKernel<N> for Rodas4<N> {
    #[inline(always)]
    fn attempt_lanes<'a, S, R, P, const L: usize>(pack: Option<&P>, slots: &mut [Option<Slot<'a, S, Self, R, N>>; L])
    where
        S: HybridSystem<N> + 'a,
        P: LaneLaw<'a, S, N, L>,
    {
        match pack {
            Some(pack) if N <= DENSE_UP_TO => rodas4::rodas4_lanes::<S, R, P, N, L>(pack, slots),
            _ => {
                for busy in slots.iter_mut().flatten() {
                    let Driver { lp, stepper, .. } = &mut busy.driver;
                    let h = busy.pending.expect("waiting").h_try;
                    busy.attempt = Some(stepper.attempt(lp.sys, &lp.mode, lp.t, &lp.y, h, &mut lp.stats));
                }
            }
        }
    }
}

/// One run for the lanes: its system, settings, start and end, and recorder; `tag` names it to
/// the caller when it is done.
pub struct LaneJob<'a, S, R, const N: usize> {
    /// The system.
    pub sys: &'a S,
    /// Its solver settings.
    pub opts: &'a SolverParams,
    /// Start time (s).
    pub t0: f64,
    /// Start state.
    pub y0: Vector<N>,
    /// End time (s).
    pub t_end: f64,
    /// Its recorder, handed back with the result.
    pub recorder: R,
    /// The caller's name for the run.
    pub tag: usize,
}

/// How a run in the lanes ended: what [`super::integrate`] would have returned.
pub type LaneResult<const N: usize, M> = Result<Solution<N, M>, Box<Failure<N, M>>>;

/// A run in a lane, with the attempt it waits for and the attempt made.
pub(crate) struct Slot<'a, S: HybridSystem<N>, M: Stepper<N>, R, const N: usize> {
    driver: Driver<'a, S, M, N>,
    recorder: R,
    tag: usize,
    pending: Option<Pending>,
    attempt: Option<Result<Attempt<N>, SolverError>>,
}

/// A pause that never pauses: a study's runs go to their end.
fn never<M>(_t: f64, _m: &M) -> bool {
    false
}

/// Whether `method` makes its attempts in lanes: Rodas4, the default; DP5, the explicit pair the
/// valve's work-precision data puts first at the study tolerance; and `auto`'s explicit phase
/// (which is DP5). The other methods run one by one: each method in lanes is one more copy of
/// the loop per vector unit in the binary, for methods no study takes by default.
pub fn in_lanes(method: Method) -> bool {
    matches!(method, Method::Dp5 | Method::Auto | Method::Rodas4)
}

/// Integrate every run of `jobs` with `method` in `L` lanes (packed by `P`) on the widest
/// vector unit the CPU has, or `isa`; each run's result goes to `done` with its recorder and
/// tag as the run ends (in the order they end), and is [`super::integrate`]'s to the bit. Every
/// job's `opts.method` must be `method`. A method that is not [`in_lanes`] integrates the runs
/// one by one.
pub fn integrate_many<'a, S, R, P, const N: usize, const L: usize>(
    method: Method,
    isa: Option<Isa>,
    jobs: &mut dyn Iterator<Item = LaneJob<'a, S, R, N>>,
    done: &mut dyn FnMut(usize, R, LaneResult<N, S::Mode>),
) where
    S: HybridSystem<N> + 'a,
    R: Recorder<N, S::Mode>,
    P: LaneLaw<'a, S, N, L>,
{
    let mut checked = jobs.inspect(|j| assert_eq!(j.opts.method, method, "a lane job of another method"));
    let jobs: &mut dyn Iterator<Item = LaneJob<'a, S, R, N>> = &mut checked;
    match method {
        Method::Dp5 => integrate_lanes::<S, R, Dp5<N>, P, N, L>(isa, jobs, done),
        Method::Auto => integrate_lanes::<S, R, Auto<N>, P, N, L>(isa, jobs, done),
        Method::Rodas4 => integrate_lanes::<S, R, Rodas4<N>, P, N, L>(isa, jobs, done),
        _ => {
            debug_assert!(!in_lanes(method), "{method:?} is in lanes but has no lane loop");
            for mut job in jobs {
                let result = super::integrate(job.sys, job.t0, job.y0, job.t_end, job.opts, &mut job.recorder);
                done(job.tag, job.recorder, result);
            }
        }
    }
}

/// Integrate every run of `jobs` in `L` lanes with stepper `M` on the widest vector unit the CPU
/// has (or `isa`), handing each to `done` with its recorder as it ends: in the order the runs
/// end, not the order of `jobs`. Lanes whose systems cannot be packed together
/// ([`LaneLaw::pack`] is `None`) make their attempts one by one until they can.
pub(crate) fn integrate_lanes<'a, S, R, M, P, const N: usize, const L: usize>(
    isa: Option<Isa>,
    jobs: &mut dyn Iterator<Item = LaneJob<'a, S, R, N>>,
    done: &mut dyn FnMut(usize, R, LaneResult<N, S::Mode>),
) where
    S: HybridSystem<N> + 'a,
    R: Recorder<N, S::Mode>,
    M: LaneKernel<N>,
    P: LaneLaw<'a, S, N, L>,
{
    /// The loop as the operation `dispatch` compiles for the vector unit.
    struct Op<'x, 'a, S: HybridSystem<N>, R, M, P, const N: usize, const L: usize> {
        jobs: &'x mut dyn Iterator<Item = LaneJob<'a, S, R, N>>,
        done: &'x mut dyn FnMut(usize, R, LaneResult<N, S::Mode>),
        types: std::marker::PhantomData<(M, P)>,
    }
    impl<'a, S, R, M, P, const N: usize, const L: usize> pulp::WithSimd for Op<'_, 'a, S, R, M, P, N, L>
    where
        S: HybridSystem<N> + 'a,
        R: Recorder<N, S::Mode>,
        M: LaneKernel<N>,
        P: LaneLaw<'a, S, N, L>,
    {
        type Output = ();
        #[inline(always)]
        fn with_simd<Simd: pulp::Simd>(self, _simd: Simd) {
            lane_loop::<S, R, M, P, N, L>(self.jobs, self.done);
        }
    }
    dispatch(
        isa,
        Op::<S, R, M, P, N, L> {
            jobs,
            done,
            types: std::marker::PhantomData,
        },
    );
}

/// [`integrate_lanes`] on the vector unit `dispatch` chose: everything down to the lane
/// arithmetic is inlined into it.
#[inline(always)]
fn lane_loop<'a, S, R, M, P, const N: usize, const L: usize>(
    jobs: &mut dyn Iterator<Item = LaneJob<'a, S, R, N>>,
    done: &mut dyn FnMut(usize, R, LaneResult<N, S::Mode>),
) where
    S: HybridSystem<N> + 'a,
    R: Recorder<N, S::Mode>,
    M: LaneKernel<N>,
    P: LaneLaw<'a, S, N, L>,
{
    let mut slots: [Option<Slot<'a, S, M, R, N>>; L] = std::array::from_fn(|_| None);
    let mut pack: Option<P> = None;
    // The lanes' systems changed (a run ended or started) since they were last packed.
    let mut repack = true;
    loop {
        // Every lane to its next attempt, refilled from the queue as its runs end.
        for slot in slots.iter_mut() {
            loop {
                if slot.is_none() {
                    *slot = start_next(jobs, done);
                    repack |= slot.is_some();
                }
                let Some(busy) = slot.as_mut() else { break };
                match busy.driver.next(&mut busy.recorder, &mut never) {
                    Ok(Next::Attempt(p)) => {
                        busy.pending = Some(p);
                        break;
                    }
                    Ok(Next::Done(_)) => {
                        repack = true;
                        let ended = slot.take().expect("busy");
                        let solution = ended.driver.solution();
                        done(ended.tag, ended.recorder, Ok(solution));
                    }
                    Err(f) => {
                        repack = true;
                        let ended = slot.take().expect("busy");
                        done(ended.tag, ended.recorder, Err(f));
                    }
                }
            }
        }
        let Some(first) = slots.iter().position(Option::is_some) else {
            return;
        };
        // An idle lane computes a copy of the first busy one.
        let source: [usize; L] = std::array::from_fn(|l| if slots[l].is_some() { l } else { first });
        let systems: [&'a S; L] = source.map(|l| slots[l].as_ref().expect("busy").driver.lp.sys);
        if repack {
            pack = P::pack(systems);
            repack = false;
        }
        M::attempt_lanes::<S, R, P, L>(pack.as_ref(), &mut slots);
        // Every lane takes its attempt: accept or reject, events, the breakpoint.
        for slot in slots.iter_mut() {
            let Some(busy) = slot.as_mut() else { continue };
            let pending = busy.pending.take().expect("attempted");
            let attempt = busy.attempt.take().expect("attempted");
            if let Err(f) = busy.driver.finish(pending, attempt, &mut busy.recorder, &mut never) {
                repack = true;
                let ended = slot.take().expect("busy");
                done(ended.tag, ended.recorder, Err(f));
            }
        }
    }
}

/// The next run of the queue started in a lane (its initial mode chosen, its guards settled),
/// or `None` when the queue is empty. A run that fails to start is done at once.
fn start_next<'a, S, R, M, const N: usize>(
    jobs: &mut dyn Iterator<Item = LaneJob<'a, S, R, N>>,
    done: &mut dyn FnMut(usize, R, LaneResult<N, S::Mode>),
) -> Option<Slot<'a, S, M, R, N>>
where
    S: HybridSystem<N> + 'a,
    R: Recorder<N, S::Mode>,
    M: Stepper<N>,
{
    for mut job in jobs {
        match Driver::<S, M, N>::start(job.sys, job.t0, job.y0, job.t_end, job.opts, &mut job.recorder) {
            Ok(driver) => {
                return Some(Slot {
                    driver,
                    recorder: job.recorder,
                    tag: job.tag,
                    pending: None,
                    attempt: None,
                });
            }
            Err(f) => done(job.tag, job.recorder, Err(f)),
        }
    }
    None
}

/// Every busy lane's pending attempt: the explicit ones together in lanes (with `pack`), the
/// others one by one.
#[inline(always)]
fn attempt<'a, S, R, M, P, T, const N: usize, const K: usize, const F: usize, const L: usize>(
    pack: Option<&P>,
    slots: &mut [Option<Slot<'a, S, M, R, N>>; L],
) where
    S: HybridSystem<N> + 'a,
    M: LaneStepper<T, N, K, F>,
    P: LaneLaw<'a, S, N, L>,
    T: Tableau,
{
    let mut in_lanes = [false; L];
    for (l, slot) in slots.iter_mut().enumerate() {
        let Some(busy) = slot.as_mut() else { continue };
        let Driver { lp, stepper, .. } = &mut busy.driver;
        let h = busy.pending.expect("waiting").h_try;
        match (pack, stepper.explicit(&mut lp.stats)) {
            (Some(_), Some(erk)) => {
                erk.begin(lp.sys, &lp.mode, lp.t, &lp.y, &mut lp.stats);
                in_lanes[l] = true;
            }
            _ => busy.attempt = Some(stepper.attempt(lp.sys, &lp.mode, lp.t, &lp.y, h, &mut lp.stats)),
        }
    }
    let (Some(pack), Some(lead)) = (pack, in_lanes.iter().position(|&b| b)) else {
        return;
    };
    // A lane not in this attempt computes a copy of the lead lane's.
    let from: [usize; L] = std::array::from_fn(|l| if in_lanes[l] { l } else { lead });
    let run = |l: usize| &slots[from[l]].as_ref().expect("busy").driver;
    let t = Lanes::from_fn(|l| run(l).lp.t);
    let h = Lanes::from_fn(|l| slots[from[l]].as_ref().expect("busy").pending.expect("waiting").h_try);
    let y: [Lanes<L>; N] = std::array::from_fn(|i| Lanes::from_fn(|l| run(l).lp.y[i]));
    let tol = tolerances(|l| &run(l).lp);
    let step = pack.step(t.0, std::array::from_fn(|l| &run(l).lp.mode));
    let mut k = [[Lanes::<L>::splat(0.0); N]; K];
    for (l, &src) in from.iter().enumerate() {
        let busy = slots[src].as_mut().expect("busy");
        let k0 = busy.driver.stepper.erk().k[0];
        for i in 0..N {
            k[0][i].0[l] = k0[i];
        }
    }
    let stages = erk_stages::<S, P, T, N, K, L>(pack, &step, t, &y, h, &mut k);
    let norms = error_norms(&tol, &y, &stages.y1, &stages.err);
    for (l, slot) in slots.iter_mut().enumerate() {
        if !in_lanes[l] {
            continue;
        }
        let busy = slot.as_mut().expect("in lanes");
        let Driver { lp, stepper, .. } = &mut busy.driver;
        let lane = |v: &[Lanes<L>; N]| Vector::<N>::from_fn(|i, _| v[i].0[l]);
        let erk = stepper.erk();
        for (j, kj) in k.iter().enumerate().take(T::STAGES).skip(1) {
            erk.k[j] = lane(kj);
        }
        let h_l = busy.pending.expect("waiting").h_try;
        let a = erk.end(
            lp.sys,
            lp.t,
            &lp.y,
            h_l,
            lane(&stages.y1),
            &lane(&stages.y_before_last),
            lane(&stages.err),
            stages.err2.as_ref().map(lane),
            &mut lp.stats,
        );
        stepper.explicit_done();
        busy.attempt = Some(Ok(Attempt {
            norm: Some(norms.0[l]),
            ..a
        }));
    }
}

/// Every lane's `atol · scale` and `rtol`, for [`error_norms`].
#[inline(always)]
fn tolerances<'a, S: HybridSystem<N> + 'a, const N: usize, const L: usize>(
    run: impl Fn(usize) -> &'a super::Loop<'a, S, N>,
) -> ([Lanes<L>; N], Lanes<L>) {
    let atol = std::array::from_fn(|i| Lanes::from_fn(|l| run(l).atol[i]));
    (atol, Lanes::from_fn(|l| run(l).opts.rtol))
}

/// Every lane's error norm ([`weighted_rms`], `Loop::error_norm` of its own run, with its
/// [`tolerances`]): the divisions and the square root of all lanes in one vector operation each,
/// where the lanes' drivers would take them one after another.
#[inline(always)]
fn error_norms<const N: usize, const L: usize>(
    (atol, rtol): &([Lanes<L>; N], Lanes<L>),
    y: &[Lanes<L>; N],
    y1: &[Lanes<L>; N],
    err: &[Lanes<L>; N],
) -> Lanes<L> {
    weighted_rms::<Lanes<L>, N>(|i| atol[i], *rtol, |i| y[i], |i| y1[i], |i| err[i])
}

/// The stages `1..STAGES` of an explicit attempt in lanes, into `k` (stage 0 given), with the
/// end state, the last stage's input and the error estimates: [`Erk::attempt`]'s arithmetic,
/// operation for operation.
struct Stages<const N: usize, const L: usize> {
    y1: [Lanes<L>; N],
    y_before_last: [Lanes<L>; N],
    err: [Lanes<L>; N],
    err2: Option<[Lanes<L>; N]>,
}

/// `h Σ_j a_j k_j` over a non-empty tableau row in lanes, as `Erk::sum_h` sums it.
#[inline(always)]
fn sum_h<T: Tableau, const N: usize, const K: usize, const L: usize>(
    k: &[[Lanes<L>; N]; K],
    row: super::erk::Row,
    h: Lanes<L>,
) -> [Lanes<L>; N] {
    let (&(j0, a0), rest) = row.split_first().expect("a tableau row has an entry");
    if rest.is_empty() && T::ONE_TERM_H_FIRST {
        return scale(&k[j0], h * a0);
    }
    let mut s = scale(&k[j0], Lanes::splat(a0));
    for &(j, a) in rest {
        for i in 0..N {
            s[i] += k[j][i] * a;
        }
    }
    scale(&s, h)
}

// The vector helpers are loops, not `std::array::from_fn` or `map`: the closure forms were left
// as out-of-line `try_from_fn` calls in the vector unit's loop (8 % of a Rodas4 study's profile).

/// `a + b` component by component.
#[inline(always)]
fn add<const N: usize, const L: usize>(a: &[Lanes<L>; N], b: &[Lanes<L>; N]) -> [Lanes<L>; N] {
    let mut out = *a;
    for (s, b) in out.iter_mut().zip(b) {
        *s += *b;
    }
    out
}

/// `a c` component by component.
#[inline(always)]
fn scale<const N: usize, const L: usize>(a: &[Lanes<L>; N], c: Lanes<L>) -> [Lanes<L>; N] {
    let mut out = *a;
    for s in &mut out {
        *s *= c;
    }
    out
}

#[inline(always)]
fn erk_stages<'a, S, P, T, const N: usize, const K: usize, const L: usize>(
    pack: &P,
    step: &P::Step,
    t: Lanes<L>,
    y: &[Lanes<L>; N],
    h: Lanes<L>,
    k: &mut [[Lanes<L>; N]; K],
) -> Stages<N, L>
where
    S: HybridSystem<N> + 'a,
    P: LaneLaw<'a, S, N, L>,
    T: Tableau,
{
    let last = T::STAGES - 1;
    let mut y_before_last = [Lanes::<L>::splat(0.0); N];
    // A loop over the stages, not the scalar stepper's unrolled ones: one copy of the inlined
    // right-hand side instead of one per stage (the binary holds one per vector unit and width),
    // and a stage of L lanes amortises the loop.
    for i in 1..last {
        let yi = add(y, &sum_h::<T, N, K, L>(k, T::A[i], h));
        if T::STIFFNESS_TEST && i + 1 == last {
            y_before_last = yi;
        }
        k[i] = pack.rhs(t + h * T::C[i], &yi, step);
    }
    let y1 = add(y, &sum_h::<T, N, K, L>(k, T::A[last], h));
    k[last] = pack.rhs(t + h, &y1, step);
    Stages {
        y1,
        y_before_last,
        err: sum_h::<T, N, K, L>(k, T::E, h),
        err2: T::E2.map(|e2| sum_h::<T, N, K, L>(k, e2, h)),
    }
}
