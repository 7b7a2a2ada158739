//! Bogacki-Shampine 3(2), explicit, first-same-as-last, with cubic Hermite dense output.
//!
//! P. Bogacki, L. F. Shampine, "A 3(2) pair of Runge-Kutta formulas", Appl. Math. Lett. 2 (1989)
//! 321-325; MATLAB's `ode23`, OrdinaryDiffEq.jl's `BS3`. Three new stages a step against the fifth
//! -order methods' six: the cheaper choice where something other than accuracy bounds the step,
//! as a controller's sample period does on the braking run (one step per 1 ms sample at loose
//! tolerances with either order).

use super::erk::{Erk, Row, Tableau};
use crate::system::Vector;

const C2: f64 = 0.5;
const C3: f64 = 0.75;
const A21: f64 = 0.5;
const A32: f64 = 0.75;
const B1: f64 = 2.0 / 9.0;
const B2: f64 = 1.0 / 3.0;
const B3: f64 = 4.0 / 9.0;
/// `b − b̂` with the embedded order-2 weights `b̂ = (7/24, 1/4, 1/3, 1/8)`.
const E: [f64; 4] = [-5.0 / 72.0, 1.0 / 12.0, 1.0 / 9.0, -1.0 / 8.0];

/// The Bogacki-Shampine 3(2) tableau.
pub struct Bs3Tableau;

/// Bogacki-Shampine 3(2) with first-same-as-last reuse of the last stage and cubic Hermite
/// dense output on `y₀, y₁, f₀, f₁`.
pub type Bs3<const N: usize> = Erk<Bs3Tableau, N, 4, 0>;

impl Tableau for Bs3Tableau {
    const ERROR_EXPONENT: u32 = 3;
    const STAGES: usize = 4;
    const C: &'static [f64] = &[0.0, C2, C3, 1.0];
    const A: &'static [Row] = &[&[], &[(0, A21)], &[(1, A32)], &[(0, B1), (1, B2), (2, B3)]];
    const E: Row = &[(0, E[0]), (1, E[1]), (2, E[2]), (3, E[3])];
    const ONE_TERM_H_FIRST: bool = true;
    const DENSE: usize = 0;

    /// Cubic Hermite interpolation on `y₀, y₁, f₀, f₁`: third order, like the method.
    #[inline]
    fn eval<const N: usize, const K: usize, const F: usize>(s: &Erk<Self, N, K, F>, th: f64) -> Vector<N> {
        let dy = s.y1 - s.y0;
        let (f0, f1) = (s.k[0], s.k[3]);
        s.y0 + dy * th + (dy * (1.0 - 2.0 * th) + f0 * ((th - 1.0) * s.h) + f1 * (th * s.h)) * (th * (th - 1.0))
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
