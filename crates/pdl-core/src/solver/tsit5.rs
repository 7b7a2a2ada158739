//! Tsitouras 5(4), explicit, first-same-as-last, with its free order-4 dense output.
//!
//! Ch. Tsitouras, "Runge-Kutta pairs of order 5(4) satisfying only the first column simplifying
//! assumption", Comput. Math. Appl. 62 (2011) 770-775. Same cost per step as Dormand-Prince (six
//! new stages), smaller principal error coefficients, so fewer steps at a given accuracy on the
//! valve. Coefficients as in OrdinaryDiffEq.jl's `Tsit5` (and diffsol's `tsit45`).

use super::erk::{Erk, Row, Tableau};
use crate::system::Vector;

const C2: f64 = 0.161;
const C3: f64 = 0.327;
const C4: f64 = 0.9;
const C5: f64 = 0.980_025_540_904_509_7;
const A32: f64 = 0.335_480_655_492_357;
const A42: f64 = -6.359_448_489_975_075;
const A43: f64 = 4.362_295_432_869_581;
const A52: f64 = -11.748_883_564_062_83;
const A53: f64 = 7.495_539_342_889_836;
const A54: f64 = -0.092_495_066_361_755_25;
const A62: f64 = -12.920_969_317_847_11;
const A63: f64 = 8.159_367_898_576_159;
const A64: f64 = -0.071_584_973_281_401;
const A65: f64 = -0.028_269_050_394_068_38;
// First column from the row sums, `a_i1 = c_i − Σ_j a_ij`.
const A21: f64 = C2;
const A31: f64 = C3 - A32;
const A41: f64 = C4 - A42 - A43;
const A51: f64 = C5 - A52 - A53 - A54;
const A61: f64 = 1.0 - A62 - A63 - A64 - A65;
const B1: f64 = 0.096_460_766_818_065_23;
const B2: f64 = 0.01;
const B3: f64 = 0.479_889_650_414_499_6;
const B4: f64 = 1.379_008_574_103_742;
const B5: f64 = -3.290_069_515_436_081;
const B6: f64 = 2.324_710_524_099_774;
/// `b − b̂`: the embedded order-4 error estimate is `h Σ E_i k_i`.
const E: [f64; 7] = [
    -0.001_780_011_052_225_777,
    -0.000_816_434_459_656_746_9,
    0.007_880_878_010_261_995,
    -0.144_711_007_173_262_9,
    0.582_357_165_452_555_2,
    -0.458_082_105_929_186_97,
    1.0 / 66.0,
];
/// Dense output: `y(t₀ + θh) = y₀ + h Σ_i b_i(θ) k_i`, `b_i(θ) = Σ_j R[i][j] θ^(j+1)`.
const R: [[f64; 4]; 7] = [
    [
        1.0,
        -2.763_706_197_274_826,
        2.913_255_461_821_912_6,
        -1.053_088_497_729_021_6,
    ],
    [0.0, 0.131_699_999_999_999_98, -0.2234, 0.1017],
    [
        0.0,
        3.930_296_236_894_751_6,
        -5.941_033_872_131_505,
        2.490_627_285_651_253,
    ],
    [
        0.0,
        -12.411_077_166_933_676,
        30.338_188_630_282_32,
        -16.548_102_889_244_902,
    ],
    [0.0, 37.509_313_416_511_04, -88.178_904_894_766_4, 47.379_521_962_819_28],
    [
        0.0,
        -27.896_526_289_197_286,
        65.091_894_674_793_66,
        -34.870_657_861_496_61,
    ],
    [0.0, 1.5, -4.0, 2.5],
];

/// The Tsitouras 5(4) tableau.
pub struct Tsit5Tableau;

/// Tsitouras 5(4) with first-same-as-last reuse of the last stage; its dense output is read
/// from the stages themselves.
pub type Tsit5<const N: usize> = Erk<Tsit5Tableau, N, 7, 0>;

impl Tableau for Tsit5Tableau {
    const ERROR_EXPONENT: u32 = 5;
    const STAGES: usize = 7;
    const C: &'static [f64] = &[0.0, C2, C3, C4, C5, 1.0, 1.0];
    const A: &'static [Row] = &[
        &[],
        &[(0, A21)],
        &[(0, A31), (1, A32)],
        &[(0, A41), (1, A42), (2, A43)],
        &[(0, A51), (1, A52), (2, A53), (3, A54)],
        &[(0, A61), (1, A62), (2, A63), (3, A64), (4, A65)],
        &[(0, B1), (1, B2), (2, B3), (3, B4), (4, B5), (5, B6)],
    ];
    const E: Row = &[
        (0, E[0]),
        (1, E[1]),
        (2, E[2]),
        (3, E[3]),
        (4, E[4]),
        (5, E[5]),
        (6, E[6]),
    ];
    const ONE_TERM_H_FIRST: bool = true;
    const DENSE: usize = 0;

    #[inline]
    fn eval<const N: usize, const K: usize, const F: usize>(s: &Erk<Self, N, K, F>, th: f64) -> Vector<N> {
        let mut y = s.y0;
        for (k, r) in s.k.iter().zip(&R) {
            let b = th * (r[0] + th * (r[1] + th * (r[2] + th * r[3])));
            y += k * (b * s.h);
        }
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tableau's consistency conditions: row sums are the nodes (by construction), the
    /// weights sum to 1, the error weights to 0, and the dense output ends on `y₁` with the
    /// weights `b` and starts with slope `k₁`.
    #[test]
    fn tableau_is_consistent() {
        let b = [B1, B2, B3, B4, B5, B6, 0.0];
        assert!((b.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        assert!(E.iter().sum::<f64>().abs() < 1e-14);
        // Order conditions Σ b_i c_i = 1/2, Σ b_i c_i² = 1/3, Σ b_i c_i³ = 1/4, Σ b_i c_i⁴ = 1/5.
        let c = [0.0, C2, C3, C4, C5, 1.0, 1.0];
        for (q, expect) in [(1, 0.5), (2, 1.0 / 3.0), (3, 0.25), (4, 0.2)] {
            let s: f64 = b.iter().zip(&c).map(|(bi, ci)| bi * ci.powi(q)).sum();
            assert!((s - expect).abs() < 1e-12, "Σ b c^{q} = {s}");
        }
        for (i, r) in R.iter().enumerate() {
            let at_one: f64 = r.iter().sum();
            assert!((at_one - b[i]).abs() < 1e-12, "b_{i}(1) = {at_one} vs {}", b[i]);
        }
    }
}
