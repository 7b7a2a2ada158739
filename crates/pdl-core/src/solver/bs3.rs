//! Bogacki-Shampine 3(2), explicit, first-same-as-last, with cubic Hermite dense output.
//!
//! P. Bogacki, L. F. Shampine, "A 3(2) pair of Runge-Kutta formulas", Appl. Math. Lett. 2 (1989)
//! 321-325; MATLAB's `ode23`, OrdinaryDiffEq.jl's `BS3`. Three new stages a step against the fifth
//! -order methods' six: the cheaper choice where something other than accuracy bounds the step,
//! as a controller's sample period does on the braking run (one step per 1 ms sample at loose
//! tolerances with either order).

use super::{Attempt, DenseOutput, Stats, Stepper};
use crate::error::SolverError;
use crate::system::{HybridSystem, Vector};

const C2: f64 = 0.5;
const C3: f64 = 0.75;
const A21: f64 = 0.5;
const A32: f64 = 0.75;
const B1: f64 = 2.0 / 9.0;
const B2: f64 = 1.0 / 3.0;
const B3: f64 = 4.0 / 9.0;
/// `b − b̂` with the embedded order-2 weights `b̂ = (7/24, 1/4, 1/3, 1/8)`.
const E: [f64; 4] = [-5.0 / 72.0, 1.0 / 12.0, 1.0 / 9.0, -1.0 / 8.0];

/// Bogacki-Shampine 3(2) with first-same-as-last reuse of the last stage.
pub struct Bs3<const N: usize> {
    f0_valid: bool,
    t0: f64,
    t1: f64,
    h: f64,
    y0: Vector<N>,
    y1: Vector<N>,
    /// `f(t₀, y₀)`, the first stage of the attempt.
    f0: Vector<N>,
    /// `f(t₁, y₁)`, the last stage, the next step's first.
    f1: Vector<N>,
}

impl<const N: usize> DenseOutput<N> for Bs3<N> {
    fn t0(&self) -> f64 {
        self.t0
    }
    fn t1(&self) -> f64 {
        self.t1
    }
    /// Cubic Hermite interpolation on `y₀, y₁, f₀, f₁`: third order, like the method.
    #[inline]
    fn eval(&self, t: f64) -> Vector<N> {
        let th = (t - self.t0) / self.h;
        let dy = self.y1 - self.y0;
        self.y0
            + dy * th
            + (dy * (1.0 - 2.0 * th) + self.f0 * ((th - 1.0) * self.h) + self.f1 * (th * self.h)) * (th * (th - 1.0))
    }
}

impl<const N: usize> Stepper<N> for Bs3<N> {
    #[inline(always)]
    fn error_exponent(&self) -> u32 {
        3
    }

    fn new() -> Self {
        Bs3 {
            f0_valid: false,
            t0: 0.0,
            t1: 0.0,
            h: 1.0,
            y0: Vector::zeros(),
            y1: Vector::zeros(),
            f0: Vector::zeros(),
            f1: Vector::zeros(),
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
        let k3 = sys.rhs(t + C3 * h, &(y + k2 * (A32 * h)), mode);
        let y1 = y + (k1 * B1 + k2 * B2 + k3 * B3) * h;
        let k4 = sys.rhs(t + h, &y1, mode);
        stats.rhs_evals += 3;
        let err = (k1 * E[0] + k2 * E[1] + k3 * E[2] + k4 * E[3]) * h;
        self.y0 = *y;
        self.y1 = y1;
        self.f1 = k4;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Order conditions up to 3 (`Σb = 1, Σbc = 1/2, Σbc² = 1/3, Σb a c = 1/6`), the embedded
    /// pair's order 2, and the last stage at `(t + h, y₁)` (first same as last).
    #[test]
    fn tableau_is_consistent() {
        let b = [B1, B2, B3, 0.0];
        let c = [0.0, C2, C3, 1.0];
        let bh: Vec<f64> = b.iter().zip(&E).map(|(b, e)| b - e).collect();
        for w in [&b[..], &bh[..]] {
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
            let s: f64 = w.iter().zip(&c).map(|(w, c)| w * c).sum();
            assert!((s - 0.5).abs() < 1e-15, "Σ w c = {s}");
        }
        let s2: f64 = b.iter().zip(&c).map(|(b, c)| b * c * c).sum();
        assert!((s2 - 1.0 / 3.0).abs() < 1e-15);
        // Σ b_i a_ij c_j: only a32 c2 is non-zero.
        assert!((B3 * A32 * C2 - 1.0 / 6.0).abs() < 1e-15);
        assert_eq!((A21, A32), (C2, C3));
    }
}
