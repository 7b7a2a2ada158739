//! Dormand-Prince 5(4), explicit, with Hairer's order-4 dense output (DOPRI5's `contd5`).

use super::{Attempt, DenseOutput, Stats, Stepper};
use crate::error::SolverError;
use crate::system::{HybridSystem, Vector};

const C2: f64 = 0.2;
const C3: f64 = 0.3;
const C4: f64 = 0.8;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 0.2;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// Dormand-Prince 5(4) with first-same-as-last reuse of the last stage.
pub struct Dp5<const N: usize> {
    f0: Vector<N>,
    f0_valid: bool,
    f1: Vector<N>,
    t0: f64,
    t1: f64,
    h: f64,
    /// `contd5` coefficients `r1..r5`.
    r: [Vector<N>; 5],
    /// Compute `h·ρ`, Hairer's estimate of the step times the dominant eigenvalue, each attempt.
    pub(crate) track_stiffness: bool,
    /// The last `h·ρ` (when tracked); above about 3.3 the step is outside the stability region.
    pub(crate) h_rho: f64,
}

impl<const N: usize> DenseOutput<N> for Dp5<N> {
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
        let [r1, r2, r3, r4, r5] = &self.r;
        r1 + (r2 + (r3 + (r4 + r5 * th1) * th) * th1) * th
    }
}

impl<const N: usize> Stepper<N> for Dp5<N> {
    #[inline(always)]
    fn error_exponent(&self) -> u32 {
        5
    }

    fn new() -> Self {
        Dp5 {
            f0: Vector::zeros(),
            f0_valid: false,
            f1: Vector::zeros(),
            t0: 0.0,
            t1: 0.0,
            h: 1.0,
            r: [Vector::zeros(); 5],
            track_stiffness: false,
            h_rho: 0.0,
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
        if !self.f0_valid {
            self.f0 = sys.rhs(t, y, mode);
            stats.rhs_evals += 1;
            self.f0_valid = true;
        }
        let k1 = self.f0;
        let k2 = sys.rhs(t + C2 * h, &(y + k1 * (A21 * h)), mode);
        let k3 = sys.rhs(t + C3 * h, &(y + (k1 * A31 + k2 * A32) * h), mode);
        let k4 = sys.rhs(t + C4 * h, &(y + (k1 * A41 + k2 * A42 + k3 * A43) * h), mode);
        let k5 = sys.rhs(t + C5 * h, &(y + (k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54) * h), mode);
        let y6 = y + (k1 * A61 + k2 * A62 + k3 * A63 + k4 * A64 + k5 * A65) * h;
        let k6 = sys.rhs(t + h, &y6, mode);
        let y1 = y + (k1 * B1 + k3 * B3 + k4 * B4 + k5 * B5 + k6 * B6) * h;
        let k7 = sys.rhs(t + h, &y1, mode);
        if self.track_stiffness {
            // Stages 6 and 7 are both at t + h: ‖f(y1) − f(y6)‖ / ‖y1 − y6‖ estimates ρ(J) (DOPRI5).
            let scales = sys.scales();
            let dk = (k7 - k6).component_div(&scales).norm();
            let dy = (y1 - y6).component_div(&scales).norm();
            self.h_rho = if dy > 0.0 { h * dk / dy } else { 0.0 };
        }
        stats.rhs_evals += 6;
        let err = (k1 * E1 + k3 * E3 + k4 * E4 + k5 * E5 + k6 * E6 + k7 * E7) * h;

        let dy = y1 - y;
        let r3 = k1 * h - dy;
        let r4 = dy - k7 * h - r3;
        let r5 = (k1 * D1 + k3 * D3 + k4 * D4 + k5 * D5 + k6 * D6 + k7 * D7) * h;
        self.r = [*y, dy, r3, r4, r5];
        self.f1 = k7;
        self.t0 = t;
        self.t1 = t + h;
        self.h = h;
        Ok(Attempt { y1, err })
    }

    fn accepted(&mut self) {
        self.f0 = self.f1;
    }

    fn invalidate(&mut self) {
        self.f0_valid = false;
    }

    fn truncate(&mut self, t: f64) {
        self.t1 = t;
    }

    fn fsal_mut(&mut self) -> Option<&mut Vector<N>> {
        self.f0_valid.then_some(&mut self.f0)
    }
}
