//! Linearly implicit (Rosenbrock) methods: one LU of `I/(hγ) − J` per step, no Newton iteration.
//!
//! Both methods are L-stable and use the exact Jacobian and `∂f/∂t` from the system.

use super::lu::Lu;
use super::{Attempt, DenseOutput, Stats, Stepper};
use crate::error::SolverError;
use crate::system::{HybridSystem, Matrix, Vector};

/// Rodas4 coefficients (Hairer & Wanner, *Solving ODEs II*, §VI.4; the `h` dense-output
/// coefficients are Hairer's RODAS code's), in the implementation form of eq (7.25):
/// `(I/(hγ) − J) k_i = f(t + c_i h, y + Σ a_ij k_j) + Σ (c_ij/h) k_j + d_i h f_t`.
pub(crate) mod rodas4 {
    pub const GAMMA: f64 = 0.25;
    pub const A21: f64 = 1.544;
    pub const A31: f64 = 0.946_678_528_081_582_6;
    pub const A32: f64 = 0.255_701_169_898_328_4;
    pub const A41: f64 = 3.314_825_187_068_521;
    pub const A42: f64 = 2.896_124_015_972_201;
    pub const A43: f64 = 0.998_641_913_997_781_7;
    pub const A51: f64 = 1.221_224_509_226_641;
    pub const A52: f64 = 6.019_134_481_288_629;
    pub const A53: f64 = 12.537_083_329_320_87;
    pub const A54: f64 = -0.687_886_036_105_895;
    pub const C21: f64 = -5.6688;
    pub const C31: f64 = -2.430_093_356_833_875;
    pub const C32: f64 = -0.206_359_915_709_191_5;
    pub const C41: f64 = -0.107_352_905_815_137_5;
    pub const C42: f64 = -9.594_562_251_023_355;
    pub const C43: f64 = -20.470_286_148_096_16;
    pub const C51: f64 = 7.496_443_313_967_647;
    pub const C52: f64 = -10.246_804_314_643_52;
    pub const C53: f64 = -33.999_903_528_199_05;
    pub const C54: f64 = 11.708_908_932_061_6;
    pub const C61: f64 = 8.083_246_795_921_522;
    pub const C62: f64 = -7.981_132_988_064_893;
    pub const C63: f64 = -31.521_594_328_743_71;
    pub const C64: f64 = 16.319_305_431_231_36;
    pub const C65: f64 = -6.058_818_238_834_054;
    pub const C2: f64 = 0.386;
    pub const C3: f64 = 0.21;
    pub const C4: f64 = 0.63;
    pub const D1: f64 = 0.25;
    pub const D2: f64 = -0.1043;
    pub const D3: f64 = 0.1035;
    pub const D4: f64 = -0.036_200_000_000_000_23;
    pub const H21: f64 = 10.126_235_083_445_86;
    pub const H22: f64 = -7.487_995_877_610_167;
    pub const H23: f64 = -34.800_918_615_557_47;
    pub const H24: f64 = -7.992_771_707_568_823;
    pub const H25: f64 = 1.025_137_723_295_662;
    pub const H31: f64 = -0.676_280_339_280_125_3;
    pub const H32: f64 = 6.087_714_651_680_015;
    pub const H33: f64 = 16.430_843_208_924_78;
    pub const H34: f64 = 24.767_225_114_183_86;
    pub const H35: f64 = -6.594_389_125_716_872;
}

/// Function value, Jacobian and time derivative at the start of a step, reused after a rejection.
pub(crate) struct Linearisation<const N: usize> {
    pub(crate) f0: Vector<N>,
    pub(crate) jac: Matrix<N>,
    pub(crate) dfdt: Vector<N>,
    /// `f0`, `jac` and `dfdt` are those of the step's start (a retry after a rejection).
    pub(crate) fresh: bool,
    /// The last factorisation of `I/(hγ) − J`, kept here so a step factorises in place.
    lu: Lu<N>,
}

impl<const N: usize> Linearisation<N> {
    fn new() -> Self {
        Linearisation {
            f0: Vector::zeros(),
            jac: Matrix::zeros(),
            dfdt: Vector::zeros(),
            fresh: false,
            lu: Lu::new(),
        }
    }

    fn update<S: HybridSystem<N>>(&mut self, sys: &S, mode: &S::Mode, t: f64, y: &Vector<N>, stats: &mut Stats) {
        if !self.fresh {
            self.f0 = sys.rhs_jac(t, y, mode, &mut self.jac, &mut self.dfdt);
            stats.rhs_evals += 1;
            stats.jac_evals += 1;
            self.fresh = true;
        }
    }

    /// LU of `I/(hγ) − J`, into the step's own factorisation.
    fn factor(&mut self, h_gamma: f64, t: f64, stats: &mut Stats) -> Result<(), SolverError> {
        stats.lu_decomps += 1;
        if self.lu.factor_shifted(&self.jac, 1.0 / h_gamma) {
            Ok(())
        } else {
            Err(SolverError::SingularMatrix { t_s: t })
        }
    }
}

#[inline]
fn solve<const N: usize>(lu: &Lu<N>, b: Vector<N>) -> Vector<N> {
    lu.solve(&b)
}

/// Rodas4: order 4 with an embedded order-3 estimate, stiffly accurate, L-stable, 6 stages.
pub struct Rodas4<const N: usize> {
    pub(crate) lin: Linearisation<N>,
    t0: f64,
    t1: f64,
    h: f64,
    y0: Vector<N>,
    y1: Vector<N>,
    /// Dense-output correction vectors (Hairer's `k₁`, `k₂` of the interpolant).
    dense1: Vector<N>,
    dense2: Vector<N>,
}

impl<const N: usize> DenseOutput<N> for Rodas4<N> {
    fn t0(&self) -> f64 {
        self.t0
    }
    fn t1(&self) -> f64 {
        self.t1
    }
    #[inline]
    fn eval(&self, t: f64) -> Vector<N> {
        let th = (t - self.t0) / self.h;
        let th1 = 1.0 - th;
        self.y0 * th1 + (self.y1 + (self.dense1 + self.dense2 * th) * th1) * th
    }
}

impl<const N: usize> Rodas4<N> {
    /// Store an attempt from `(t, y0)` over `h` made elsewhere (in lanes, `solver::lanes`) as
    /// [`Stepper::attempt`] stores its own: its end and dense-output vectors.
    pub(crate) fn store_attempt(&mut self, t: f64, h: f64, y0: Vector<N>, y1: Vector<N>, dense: [Vector<N>; 2]) {
        self.t0 = t;
        self.t1 = t + h;
        self.h = h;
        self.y0 = y0;
        self.y1 = y1;
        [self.dense1, self.dense2] = dense;
    }
}

impl<const N: usize> Stepper<N> for Rodas4<N> {
    #[inline(always)]
    fn error_exponent(&self) -> u32 {
        4
    }

    fn new() -> Self {
        Rodas4 {
            lin: Linearisation::new(),
            t0: 0.0,
            t1: 0.0,
            h: 1.0,
            y0: Vector::zeros(),
            y1: Vector::zeros(),
            dense1: Vector::zeros(),
            dense2: Vector::zeros(),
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
        use rodas4::*;
        self.lin.update(sys, mode, t, y, stats);
        self.lin.factor(h * GAMMA, t, stats)?;
        let lu = &self.lin.lu;
        let inv_h = 1.0 / h;
        let ft = self.lin.dfdt * h;

        let k1 = solve(lu, self.lin.f0 + ft * D1);
        let u = y + k1 * A21;
        let f = sys.rhs(t + C2 * h, &u, mode);
        let k2 = solve(lu, f + ft * D2 + k1 * (C21 * inv_h));
        let u = y + k1 * A31 + k2 * A32;
        let f = sys.rhs(t + C3 * h, &u, mode);
        let k3 = solve(lu, f + ft * D3 + (k1 * C31 + k2 * C32) * inv_h);
        let u = y + k1 * A41 + k2 * A42 + k3 * A43;
        let f = sys.rhs(t + C4 * h, &u, mode);
        let k4 = solve(lu, f + ft * D4 + (k1 * C41 + k2 * C42 + k3 * C43) * inv_h);
        let u = y + k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54;
        let f = sys.rhs(t + h, &u, mode);
        let k5 = solve(lu, f + (k1 * C51 + k2 * C52 + k3 * C53 + k4 * C54) * inv_h);
        let u = u + k5;
        let f = sys.rhs(t + h, &u, mode);
        let k6 = solve(lu, f + (k1 * C61 + k2 * C62 + k3 * C63 + k4 * C64 + k5 * C65) * inv_h);
        stats.rhs_evals += 5;
        let y1 = u + k6;
        let dense = [
            k1 * H21 + k2 * H22 + k3 * H23 + k4 * H24 + k5 * H25,
            k1 * H31 + k2 * H32 + k3 * H33 + k4 * H34 + k5 * H35,
        ];
        self.store_attempt(t, h, *y, y1, dense);
        Ok(Attempt {
            y1,
            err: k6,
            norm: None,
        })
    }

    fn accepted(&mut self) {
        self.lin.fresh = false;
    }

    fn invalidate(&mut self) {
        self.lin.fresh = false;
    }

    fn truncate(&mut self, t: f64) {
        // The interpolant keeps its parametrisation on [t0, t0 + h]; only the end moves.
        self.t1 = t;
    }
}

/// Rosenbrock23 (Shampine & Reichelt 1997, MATLAB's ode23s): order 2 with an order-3 error
/// estimate, L-stable, 3 stages, one LU per step. Cheap at loose tolerances.
pub struct Rosenbrock23<const N: usize> {
    lin: Linearisation<N>,
    t0: f64,
    t1: f64,
    h: f64,
    y0: Vector<N>,
    k1: Vector<N>,
    k2: Vector<N>,
}

/// `d = 1/(2 + √2)`.
const R23_D: f64 = 0.292_893_218_813_452_5;
/// `e32 = 6 + √2`.
const R23_E32: f64 = 7.414_213_562_373_095;

impl<const N: usize> DenseOutput<N> for Rosenbrock23<N> {
    fn t0(&self) -> f64 {
        self.t0
    }
    fn t1(&self) -> f64 {
        self.t1
    }
    #[inline]
    fn eval(&self, t: f64) -> Vector<N> {
        let th = (t - self.t0) / self.h;
        let c = 1.0 / (1.0 - 2.0 * R23_D);
        self.y0 + (self.k1 * (th * (1.0 - th) * c) + self.k2 * (th * (th - 2.0 * R23_D) * c)) * self.h
    }
}

impl<const N: usize> Stepper<N> for Rosenbrock23<N> {
    #[inline(always)]
    fn error_exponent(&self) -> u32 {
        3
    }

    fn new() -> Self {
        Rosenbrock23 {
            lin: Linearisation::new(),
            t0: 0.0,
            t1: 0.0,
            h: 1.0,
            y0: Vector::zeros(),
            k1: Vector::zeros(),
            k2: Vector::zeros(),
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
        self.lin.update(sys, mode, t, y, stats);
        // W = I − h d J, written as (I/(h d) − J) · (h d) so the factorisation is shared in form.
        let hd = h * R23_D;
        self.lin.factor(hd, t, stats)?;
        let lu = &self.lin.lu;
        let w_solve = |b: Vector<N>| solve(lu, b) / hd;
        let f0 = self.lin.f0;
        let ft = self.lin.dfdt * hd;
        let k1 = w_solve(f0 + ft);
        let f1 = sys.rhs(t + 0.5 * h, &(y + k1 * (0.5 * h)), mode);
        let k2 = w_solve(f1 - k1) + k1;
        let y1 = y + k2 * h;
        let f2 = sys.rhs(t + h, &y1, mode);
        let k3 = w_solve(f2 - (k2 - f1) * R23_E32 - (k1 - f0) * 2.0 + ft);
        stats.rhs_evals += 2;
        let err = (k1 - k2 * 2.0 + k3) * (h / 6.0);

        self.t0 = t;
        self.t1 = t + h;
        self.h = h;
        self.y0 = *y;
        self.k1 = k1;
        self.k2 = k2;
        Ok(Attempt { y1, err, norm: None })
    }

    fn accepted(&mut self) {
        self.lin.fresh = false;
    }

    fn invalidate(&mut self) {
        self.lin.fresh = false;
    }

    fn truncate(&mut self, t: f64) {
        self.t1 = t;
    }
}
