//! Dormand-Prince 8(5,3), explicit, with its order-7 dense output (Hairer's DOP853).
//!
//! E. Hairer, S. P. Nørsett, G. Wanner, *Solving Ordinary Differential Equations I*, 2nd ed.,
//! Springer 1993, §II.10; coefficients as in Hairer's `dop853.f` (and scipy's `DOP853`). Twelve
//! stages a step (the last, `f(t + h, y₁)`, is the next step's first), and three more for the
//! dense output of an accepted step. Order 8 against Tsit5's 5: at tight tolerances on a smooth
//! stretch it takes a fraction of the steps, which pays for its 2.5× stages.
//!
//! The tableau is data (sparse rows of `(j, a_ij)`), a [`Tableau`] of the one explicit stepper
//! ([`super::erk`]), as every explicit method is.

use super::Stats;
use super::erk::{Erk, Row, Tableau};
use crate::system::{HybridSystem, Vector};

/// Stages of a step, the first-same-as-last one included (`k[12] = f(t + h, y₁)`).
const STAGES: usize = 13;
/// Nodes `c_i` of the twelve stages, the FSAL stage and the three dense-output stages.
const C: [f64; 16] = [
    0.0,
    0.05260015195876773,
    0.0789002279381516,
    0.1183503419072274,
    0.2816496580927726,
    0.3333333333333333,
    0.25,
    0.3076923076923077,
    0.6512820512820513,
    0.6,
    0.8571428571428571,
    1.0,
    1.0,
    0.1,
    0.2,
    0.7777777777777778,
];
/// Row `i` of the Runge-Kutta matrix, non-zero entries only, as `(j, a_ij)`; row 12 is the
/// weights `b` (its stage is `f(t + h, y₁)`), rows 13-15 the dense-output stages.
const A: [&[(usize, f64)]; 16] = [
    &[],
    &[(0, 0.05260015195876773)],
    &[(0, 0.0197250569845379), (1, 0.0591751709536137)],
    &[(0, 0.02958758547680685), (2, 0.08876275643042054)],
    &[
        (0, 0.2413651341592667),
        (2, -0.8845494793282861),
        (3, 0.924834003261792),
    ],
    &[
        (0, 0.037037037037037035),
        (3, 0.17082860872947386),
        (4, 0.12546768756682242),
    ],
    &[
        (0, 0.037109375),
        (3, 0.17025221101954405),
        (4, 0.06021653898045596),
        (5, -0.017578125),
    ],
    &[
        (0, 0.03709200011850479),
        (3, 0.17038392571223998),
        (4, 0.10726203044637328),
        (5, -0.015319437748624402),
        (6, 0.008273789163814023),
    ],
    &[
        (0, 0.6241109587160757),
        (3, -3.3608926294469414),
        (4, -0.868219346841726),
        (5, 27.59209969944671),
        (6, 20.154067550477894),
        (7, -43.48988418106996),
    ],
    &[
        (0, 0.47766253643826434),
        (3, -2.4881146199716677),
        (4, -0.590290826836843),
        (5, 21.230051448181193),
        (6, 15.279233632882423),
        (7, -33.28821096898486),
        (8, -0.020331201708508627),
    ],
    &[
        (0, -0.9371424300859873),
        (3, 5.186372428844064),
        (4, 1.0914373489967295),
        (5, -8.149787010746927),
        (6, -18.52006565999696),
        (7, 22.739487099350505),
        (8, 2.4936055526796523),
        (9, -3.0467644718982196),
    ],
    &[
        (0, 2.273310147516538),
        (3, -10.53449546673725),
        (4, -2.0008720582248625),
        (5, -17.9589318631188),
        (6, 27.94888452941996),
        (7, -2.8589982771350235),
        (8, -8.87285693353063),
        (9, 12.360567175794303),
        (10, 0.6433927460157636),
    ],
    &[
        (0, 0.054293734116568765),
        (5, 4.450312892752409),
        (6, 1.8915178993145003),
        (7, -5.801203960010585),
        (8, 0.3111643669578199),
        (9, -0.1521609496625161),
        (10, 0.20136540080403034),
        (11, 0.04471061572777259),
    ],
    &[
        (0, 0.056167502283047954),
        (6, 0.25350021021662483),
        (7, -0.2462390374708025),
        (8, -0.12419142326381637),
        (9, 0.15329179827876568),
        (10, 0.00820105229563469),
        (11, 0.007567897660545699),
        (12, -0.008298),
    ],
    &[
        (0, 0.03183464816350214),
        (5, 0.028300909672366776),
        (6, 0.053541988307438566),
        (7, -0.05492374857139099),
        (10, -0.00010834732869724932),
        (11, 0.0003825710908356584),
        (12, -0.00034046500868740456),
        (13, 0.1413124436746325),
    ],
    &[
        (0, -0.42889630158379194),
        (5, -4.697621415361164),
        (6, 7.683421196062599),
        (7, 4.06898981839711),
        (8, 0.3567271874552811),
        (12, -0.0013990241651590145),
        (13, 2.9475147891527724),
        (14, -9.15095847217987),
    ],
];
/// The fifth-order error estimate `h Σ E5_i k_i`.
const E5: [(usize, f64); 8] = [
    (0, 0.01312004499419488),
    (5, -1.2251564463762044),
    (6, -0.4957589496572502),
    (7, 1.6643771824549864),
    (8, -0.35032884874997366),
    (9, 0.3341791187130175),
    (10, 0.08192320648511571),
    (11, -0.022355307863886294),
];
/// The third-order error estimate `h Σ E3_i k_i`.
const E3: [(usize, f64); 8] = [
    (0, -0.18980075407240762),
    (5, 4.450312892752409),
    (6, 1.8915178993145003),
    (7, -5.801203960010585),
    (8, -0.4226823213237919),
    (9, -0.1521609496625161),
    (10, 0.20136540080403034),
    (11, 0.02265179219836082),
];
/// Rows 3-6 of the interpolant `F_r = h Σ D_rj k_j` (rows 0-2 come from `y₀, y₁, f₀, f₁`).
const D: [&[(usize, f64)]; 4] = [
    &[
        (0, -8.428938276109013),
        (5, 0.5667149535193777),
        (6, -3.0689499459498917),
        (7, 2.38466765651207),
        (8, 2.117034582445028),
        (9, -0.871391583777973),
        (10, 2.2404374302607883),
        (11, 0.6315787787694688),
        (12, -0.08899033645133331),
        (13, 18.148505520854727),
        (14, -9.194632392478356),
        (15, -4.436036387594894),
    ],
    &[
        (0, 10.427508642579134),
        (5, 242.28349177525817),
        (6, 165.20045171727028),
        (7, -374.5467547226902),
        (8, -22.113666853125306),
        (9, 7.733432668472264),
        (10, -30.674084731089398),
        (11, -9.332130526430229),
        (12, 15.697238121770845),
        (13, -31.139403219565178),
        (14, -9.35292435884448),
        (15, 35.81684148639408),
    ],
    &[
        (0, 19.985053242002433),
        (5, -387.0373087493518),
        (6, -189.17813819516758),
        (7, 527.8081592054236),
        (8, -11.57390253995963),
        (9, 6.8812326946963),
        (10, -1.0006050966910838),
        (11, 0.7777137798053443),
        (12, -2.778205752353508),
        (13, -60.19669523126412),
        (14, 84.32040550667716),
        (15, 11.99229113618279),
    ],
    &[
        (0, -25.69393346270375),
        (5, -154.18974869023643),
        (6, -231.5293791760455),
        (7, 357.6391179106141),
        (8, 93.40532418362432),
        (9, -37.45832313645163),
        (10, 104.0996495089623),
        (11, 29.8402934266605),
        (12, -43.53345659001114),
        (13, 96.32455395918828),
        (14, -39.17726167561544),
        (15, -149.72683625798564),
    ],
];

/// The DOP853 tableau.
pub struct Dop853Tableau;

/// DOP853 with first-same-as-last reuse of `f(t₁, y₁)` and a dense output built only for
/// accepted steps (in `Stepper::prepare_dense`): sixteen stage vectors, the interpolant
/// `F_0 … F_6`, `y(t₀ + θh) = y₀ + θ(F₀ + θ'(F₁ + θ(F₂ + θ'(F₃ + θ(F₄ + θ'(F₅ + θ F₆))))))`,
/// `θ' = 1 − θ`.
pub type Dop853<const N: usize> = Erk<Dop853Tableau, N, 16, 7>;

impl Tableau for Dop853Tableau {
    const ERROR_EXPONENT: u32 = 8;
    const STAGES: usize = STAGES;
    const C: &'static [f64] = &C;
    const A: &'static [Row] = &A;
    const E: Row = &E5;
    const E2: Option<Row> = Some(&E3);
    const ONE_TERM_H_FIRST: bool = false;
    const DENSE: usize = 7;

    #[inline(always)]
    fn after_attempt<const N: usize, const K: usize, const F: usize>(s: &mut Erk<Self, N, K, F>) {
        s.f[0] = s.y1 - s.y0;
    }

    /// Hairer's combination of the two estimates, `‖e₅‖² / √(‖e₅‖² + 0.01 ‖e₃‖²)`: of order 8
    /// as `h → 0` (the third-order estimate dominates the denominator), and never more
    /// pessimistic than the fifth-order one alone.
    #[inline(always)]
    fn combine_error_norms(e5: f64, e3: f64) -> f64 {
        let denominator = (e5 * e5 + 0.01 * e3 * e3).sqrt();
        if denominator > 0.0 { e5 * e5 / denominator } else { 0.0 }
    }

    fn prepare_dense<S: HybridSystem<N>, const N: usize, const K: usize, const F: usize>(
        s: &mut Erk<Self, N, K, F>,
        sys: &S,
        mode: &S::Mode,
        stats: &mut Stats,
    ) {
        let (t, h) = (s.t0, s.h);
        macro_rules! stages {
            ($($i:literal)*) => {$(
                let yi = s.y0 + s.combine_h(A[$i], h);
                s.k[$i] = sys.rhs(t + C[$i] * h, &yi, mode);
            )*};
        }
        stages!(13 14 15);
        stats.rhs_evals += 16 - STAGES as u64;
        let dy = s.f[0];
        s.f[1] = s.k[0] * h - dy;
        s.f[2] = dy * 2.0 - (s.k[STAGES - 1] + s.k[0]) * h;
        s.f[3] = s.combine_h(D[0], h);
        s.f[4] = s.combine_h(D[1], h);
        s.f[5] = s.combine_h(D[2], h);
        s.f[6] = s.combine_h(D[3], h);
    }

    #[inline]
    fn eval<const N: usize, const K: usize, const F: usize>(s: &Erk<Self, N, K, F>, th: f64) -> Vector<N> {
        let th1 = 1.0 - th;
        let f = &s.f;
        let inner = f[4] + (f[5] + f[6] * th) * th1;
        s.y0 + (f[0] + (f[1] + (f[2] + (f[3] + inner * th) * th1) * th) * th1) * th
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dense_row(i: usize) -> [f64; 16] {
        let mut a = [0.0; 16];
        for &(j, v) in A[i] {
            a[j] = v;
        }
        a
    }

    /// Row sums are the nodes; the weights satisfy the quadrature conditions `Σ b c^q = 1/(q+1)`
    /// to order 8 and the bushy-tree conditions `Σ b_i a_ij c_j^q = 1/((q+1)(q+2))` to order 8;
    /// both error estimates annihilate constants (they are differences of consistent weights).
    #[test]
    fn tableau_satisfies_its_order_conditions() {
        for (i, row) in A.iter().enumerate() {
            let s: f64 = row.iter().map(|&(_, a)| a).sum();
            assert!((s - C[i]).abs() < 1e-13, "row {i}: Σ a = {s} vs c = {}", C[i]);
        }
        let b = dense_row(STAGES - 1);
        for q in 0..8 {
            let s: f64 = (0..16).map(|i| b[i] * C[i].powi(q)).sum();
            assert!((s - 1.0 / (q + 1) as f64).abs() < 1e-13, "Σ b c^{q} = {s}");
        }
        for q in 0..7 {
            let s: f64 = (0..16)
                .map(|i| b[i] * dense_row(i).iter().zip(&C).map(|(a, c)| a * c.powi(q)).sum::<f64>())
                .sum();
            let expect = 1.0 / ((q + 1) * (q + 2)) as f64;
            assert!((s - expect).abs() < 1e-13, "Σ b a c^{q} = {s} vs {expect}");
        }
        for e in [&E5[..], &E3[..]] {
            assert!(e.iter().map(|&(_, v)| v).sum::<f64>().abs() < 1e-13);
        }
        // The third-order estimate is b − b̂ with b̂ of order 3: Σ b̂ c^q = 1/(q+1) for q ≤ 2.
        let mut e3 = [0.0; 16];
        for &(j, v) in &E3 {
            e3[j] = v;
        }
        for q in 0..3 {
            let s: f64 = (0..16).map(|i| e3[i] * C[i].powi(q)).sum();
            assert!(s.abs() < 1e-13, "Σ (b − b̂) c^{q} = {s}");
        }
    }
}
