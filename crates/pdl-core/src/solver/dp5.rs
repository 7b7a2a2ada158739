//! Dormand-Prince 5(4), explicit, with Hairer's order-4 dense output (DOPRI5's `contd5`): a
//! tableau of the one explicit stepper ([`super::erk`]).

use super::erk::{Erk, Row, Tableau};
use crate::system::Vector;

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

/// The Dormand-Prince 5(4) tableau.
pub struct Dp5Tableau;

/// Dormand-Prince 5(4) with first-same-as-last reuse of the last stage; its interpolant is
/// `contd5`'s `r1..r5`.
pub type Dp5<const N: usize> = Erk<Dp5Tableau, N, 7, 5>;

const D: Row = &[(0, D1), (2, D3), (3, D4), (4, D5), (5, D6), (6, D7)];

impl Tableau for Dp5Tableau {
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
        &[(0, B1), (2, B3), (3, B4), (4, B5), (5, B6)],
    ];
    const E: Row = &[(0, E1), (2, E3), (3, E4), (4, E5), (5, E6), (6, E7)];
    const ONE_TERM_H_FIRST: bool = true;
    const STIFFNESS_TEST: bool = true;
    const DENSE: usize = 5;

    #[inline(always)]
    fn after_attempt<const N: usize, const K: usize, const F: usize>(s: &mut Erk<Self, N, K, F>) {
        let h = s.h;
        let dy = s.y1 - s.y0;
        let r3 = s.k[0] * h - dy;
        let r4 = dy - s.k[6] * h - r3;
        let r5 = s.combine_h(D, h);
        s.f[0] = s.y0;
        s.f[1] = dy;
        s.f[2] = r3;
        s.f[3] = r4;
        s.f[4] = r5;
    }

    #[inline]
    fn eval<const N: usize, const K: usize, const F: usize>(s: &Erk<Self, N, K, F>, th: f64) -> Vector<N> {
        let th1 = 1.0 - th;
        let [r1, r2, r3, r4, r5] = [&s.f[0], &s.f[1], &s.f[2], &s.f[3], &s.f[4]];
        r1 + (r2 + (r3 + (r4 + r5 * th1) * th) * th1) * th
    }
}
