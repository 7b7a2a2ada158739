//! The one explicit Runge-Kutta stepper, generic over a constant tableau: DP5, Tsit5, BS3 and
//! DOP853 are [`Tableau`]s (their coefficients and dense output), and the stages, the
//! first-same-as-last bookkeeping, the error estimate and the step's state live here once.
//!
//! The stage loop is unrolled at compile time over the tableau's constant rows (a runtime loop
//! over the stages made DOP853's bare step 425 ns instead of 262), and each row is summed left
//! to right as the hand-written methods were, so the refactor moved no result by a bit.

use super::{Attempt, DenseOutput, Stats, Stepper};
use crate::error::SolverError;
use crate::system::{HybridSystem, Vector};

/// A sparse tableau row `Σ_j a_j k_j`, non-zero entries only, as `(j, a_j)`.
pub type Row = &'static [(usize, f64)];

/// An explicit Runge-Kutta pair with first-same-as-last: stage `STAGES − 1` is `f(t + h, y₁)`,
/// the next step's first.
pub trait Tableau: Sized {
    /// The exponent of the error norm in the step-size law (the lower order + 1).
    const ERROR_EXPONENT: u32;
    /// Stages of a step, the last (first-same-as-last) one included.
    const STAGES: usize;
    /// Nodes `c_i` of every stage, dense-output stages included.
    const C: &'static [f64];
    /// Rows of the Runge-Kutta matrix; row `STAGES − 1` is the weights `b`.
    const A: &'static [Row];
    /// `b − b̂`: the error estimate is `h Σ E_j k_j`.
    const E: Row;
    /// A second error estimate (DOP853's third-order one), combined by `combine_error_norms`.
    const E2: Option<Row> = None;
    /// How a one-term row is scaled: `k (a h)` (true: the fifth- and third-order methods as
    /// published in code) or `(k a) h` (false: DOP853). Kept so each method's arithmetic, and
    /// so its results, are those it always had.
    const ONE_TERM_H_FIRST: bool;
    /// Estimate `h·ρ` (DOPRI5's stiffness test, `auto`'s switch) when asked: needs the input of
    /// stage `STAGES − 2`, which must also be at `t + h`.
    const STIFFNESS_TEST: bool = false;
    /// Vectors of the interpolant.
    const DENSE: usize;

    /// Build the interpolant `f` of an attempted step from its stages (cheap ones only: a
    /// method whose dense output needs more stages builds it in [`Tableau::prepare_dense`]).
    #[inline(always)]
    fn after_attempt<const N: usize, const K: usize, const F: usize>(_s: &mut Erk<Self, N, K, F>) {}

    /// Complete the interpolant of an accepted step, with extra stages if the method has them.
    fn prepare_dense<S: HybridSystem<N>, const N: usize, const K: usize, const F: usize>(
        _s: &mut Erk<Self, N, K, F>,
        _sys: &S,
        _mode: &S::Mode,
        _stats: &mut Stats,
    ) {
    }

    /// Combine the two error norms (when there is a second estimate).
    #[inline(always)]
    fn combine_error_norms(e: f64, _e2: f64) -> f64 {
        e
    }

    /// The interpolant at `θ = (t − t₀)/h`.
    fn eval<const N: usize, const K: usize, const F: usize>(s: &Erk<Self, N, K, F>, th: f64) -> Vector<N>;
}

/// An explicit Runge-Kutta stepper of tableau `T` on `N` states, with `K` stage vectors and an
/// interpolant of `F` vectors (`K`, `F` are the tableau's, given by the aliases `Dp5`, `Tsit5`,
/// `Bs3`, `Dop853`).
pub struct Erk<T: Tableau, const N: usize, const K: usize, const F: usize> {
    f0_valid: bool,
    pub(crate) t0: f64,
    pub(crate) t1: f64,
    pub(crate) h: f64,
    /// The state at the start of the last attempt.
    pub(crate) y0: Vector<N>,
    /// Its end state.
    pub(crate) y1: Vector<N>,
    /// The stages of the last attempt; `k[STAGES − 1]` is `f(t₁, y₁)`.
    pub(crate) k: [Vector<N>; K],
    /// The interpolant's vectors (each tableau's own meaning).
    pub(crate) f: [Vector<N>; F],
    /// The second error estimate of the last attempt.
    err2: Vector<N>,
    /// Compute `h·ρ`, Hairer's estimate of the step times the dominant eigenvalue, each attempt.
    pub(crate) track_stiffness: bool,
    /// The last `h·ρ` (when tracked); above about 3.3 the step is outside the stability region.
    pub(crate) h_rho: f64,
    tableau: std::marker::PhantomData<T>,
}

impl<T: Tableau, const N: usize, const K: usize, const F: usize> Erk<T, N, K, F> {
    /// `h Σ_j a_j k_j` over a non-empty row of the last attempt's stages.
    #[inline(always)]
    pub(crate) fn combine_h(&self, row: Row, h: f64) -> Vector<N> {
        Self::sum_h(&self.k, row, h)
    }

    /// `h Σ_j a_j k_j` over a non-empty row, summed left to right.
    #[inline(always)]
    pub(crate) fn sum_h(k: &[Vector<N>; K], row: Row, h: f64) -> Vector<N> {
        let (&(j0, a0), rest) = row.split_first().expect("a tableau row has an entry");
        if rest.is_empty() && T::ONE_TERM_H_FIRST {
            return k[j0] * (a0 * h);
        }
        let mut s = k[j0] * a0;
        for &(j, a) in rest {
            s += k[j] * a;
        }
        s * h
    }
}

impl<T: Tableau, const N: usize, const K: usize, const F: usize> Erk<T, N, K, F> {
    /// Before an attempt from `(t, y)`: stage 0, `f(t, y)`, unless the last step left it.
    #[inline(always)]
    pub(crate) fn begin<S: HybridSystem<N>>(
        &mut self,
        sys: &S,
        mode: &S::Mode,
        t: f64,
        y: &Vector<N>,
        stats: &mut Stats,
    ) {
        if !self.f0_valid {
            self.k[0] = sys.rhs(t, y, mode);
            stats.rhs_evals += 1;
            self.f0_valid = true;
        }
    }

    /// After the stages `1..STAGES` of an attempt of size `h` from `(t, y)` are in `self.k`
    /// (computed here or in lanes, [`super::lanes`]): its end state `y1`, the error estimates
    /// `err` (and `err2`), the stiffness estimate from `y_before_last`, the interpolant.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn end<S: HybridSystem<N>>(
        &mut self,
        sys: &S,
        t: f64,
        y: &Vector<N>,
        h: f64,
        y1: Vector<N>,
        y_before_last: &Vector<N>,
        err: Vector<N>,
        err2: Option<Vector<N>>,
        stats: &mut Stats,
    ) -> Attempt<N> {
        let last = T::STAGES - 1;
        let k = &self.k;
        stats.rhs_evals += last as u64;
        if T::STIFFNESS_TEST && self.track_stiffness {
            // The last two stages are both at t + h: ‖f(y1) − f(y_{s−1})‖ / ‖y1 − y_{s−1}‖
            // estimates ρ(J) (DOPRI5).
            let scales = sys.scales();
            let dk = (k[last] - k[last - 1]).component_div(&scales).norm();
            let dy = (y1 - y_before_last).component_div(&scales).norm();
            self.h_rho = if dy > 0.0 { h * dk / dy } else { 0.0 };
        }
        if let Some(e2) = err2 {
            self.err2 = e2;
        }
        self.y0 = *y;
        self.y1 = y1;
        self.t0 = t;
        self.t1 = t + h;
        self.h = h;
        T::after_attempt(self);
        Attempt { y1, err, norm: None }
    }
}

impl<T: Tableau, const N: usize, const K: usize, const F: usize> DenseOutput<N> for Erk<T, N, K, F> {
    fn t0(&self) -> f64 {
        self.t0
    }
    fn t1(&self) -> f64 {
        self.t1
    }
    #[inline]
    fn eval(&self, t: f64) -> Vector<N> {
        T::eval(self, (t - self.t0) / self.h)
    }
}

impl<T: Tableau, const N: usize, const K: usize, const F: usize> Stepper<N> for Erk<T, N, K, F> {
    #[inline(always)]
    fn error_exponent(&self) -> u32 {
        T::ERROR_EXPONENT
    }

    fn new() -> Self {
        const { assert!(K >= T::STAGES && F >= T::DENSE && T::A.len() >= T::STAGES) };
        Erk {
            f0_valid: false,
            t0: 0.0,
            t1: 0.0,
            h: 1.0,
            y0: Vector::zeros(),
            y1: Vector::zeros(),
            k: [Vector::zeros(); K],
            f: [Vector::zeros(); F],
            err2: Vector::zeros(),
            track_stiffness: false,
            h_rho: 0.0,
            tableau: std::marker::PhantomData,
        }
    }

    #[inline(always)]
    fn attempt<S: HybridSystem<N>>(
        &mut self,
        sys: &S,
        mode: &S::Mode,
        t: f64,
        y: &Vector<N>,
        h: f64,
        stats: &mut Stats,
    ) -> Result<Attempt<N>, SolverError> {
        self.begin(sys, mode, t, y, stats);
        let last = T::STAGES - 1;
        // The stages go straight into the step's state (a copy on the stack, stored at the end,
        // cost 1-2 % more instructions); stage `last − 1`'s input is kept for the stiffness test.
        let k = &mut self.k;
        let mut y_before_last = Vector::<N>::zeros();
        macro_rules! stages {
            ($($i:literal)*) => {$(
                if $i < last {
                    let yi = y + Self::sum_h(k, T::A[$i], h);
                    if T::STIFFNESS_TEST && $i + 1 == last {
                        y_before_last = yi;
                    }
                    k[$i] = sys.rhs(t + T::C[$i] * h, &yi, mode);
                }
            )*};
        }
        // Spelled out up to the largest tableau (DOP853's twelve stages before the last) so each
        // row is a constant index; the `if` folds away for a smaller one.
        stages!(1 2 3 4 5 6 7 8 9 10 11);
        let y1 = y + Self::sum_h(k, T::A[last], h);
        k[last] = sys.rhs(t + h, &y1, mode);
        let err = Self::sum_h(k, T::E, h);
        let err2 = T::E2.map(|e2| Self::sum_h(k, e2, h));
        Ok(self.end(sys, t, y, h, y1, &y_before_last, err, err2, stats))
    }

    fn second_error(&self) -> Option<&Vector<N>> {
        T::E2.map(|_| &self.err2)
    }

    #[inline(always)]
    fn combine_error_norms(&self, e: f64, e2: f64) -> f64 {
        T::combine_error_norms(e, e2)
    }

    fn prepare_dense<S: HybridSystem<N>>(&mut self, sys: &S, mode: &S::Mode, stats: &mut Stats) {
        T::prepare_dense(self, sys, mode, stats);
    }

    fn accepted(&mut self) {
        self.k[0] = self.k[T::STAGES - 1];
    }

    fn invalidate(&mut self) {
        self.f0_valid = false;
    }

    fn truncate(&mut self, t: f64) {
        self.t1 = t;
    }

    fn fsal_mut(&mut self) -> Option<&mut Vector<N>> {
        self.f0_valid.then_some(&mut self.k[0])
    }
}
