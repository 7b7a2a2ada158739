//! Rodas4 attempts in lanes (docs/model.md §13): the Jacobian, the LU of `I/(hγ) − J` with each
//! lane's own partial pivoting, and the six stages, operation for operation as
//! `Rodas4::attempt` and `Lu` make them, so each lane is the scalar attempt to the bit.
//!
//! Only for systems factorised densely (`N ≤ lu::DENSE_UP_TO`, the valve's 4 states): the reduced
//! factorisation of larger systems chooses its active states per matrix.

use super::super::rosenbrock::Rodas4;
use super::super::rosenbrock::rodas4::*;
use super::super::{Attempt, Driver};
use super::{Slot, add, error_norms, scale, tolerances};
use crate::error::SolverError;
use crate::lanes::{Lanes, Real};
use crate::system::{HybridSystem, LaneLaw, Matrix, Vector};

/// `I/(hγ) − J` of every lane factorised, `P A = L U` as `Lu` stores it, each lane with its own
/// row exchanges.
struct LuLanes<const N: usize, const L: usize> {
    lu: [[Lanes<L>; N]; N],
    inv_diag: [Lanes<L>; N],
    perm: [[usize; N]; L],
    /// A pivot of the lane was zero or not finite: its attempt fails as the scalar one does.
    singular: [bool; L],
}

// Row and column indices as `Lu`'s loops use them, so the two read side by side.
#[allow(clippy::needless_range_loop)]
impl<const N: usize, const L: usize> LuLanes<N, L> {
    /// `Lu::factor_shifted(jac, d)` of every lane: the same pivots (the first largest magnitude),
    /// the same row exchanges, the same arithmetic.
    #[inline(always)]
    fn factor_shifted(jac: &[[Lanes<L>; N]; N], d: Lanes<L>) -> Self {
        let mut a = [[Lanes::<L>::splat(0.0); N]; N];
        for i in 0..N {
            for j in 0..N {
                a[i][j] = if i == j { d - jac[i][j] } else { -jac[i][j] };
            }
        }
        let mut perm = [std::array::from_fn(|i| i); L];
        let mut singular = [false; L];
        let mut inv_diag = [Lanes::splat(0.0); N];
        for k in 0..N {
            // The pivot search and the row exchange move data, lane by lane.
            for l in 0..L {
                let mut p = k;
                let mut best = a[k][k].0[l].abs();
                for (i, row) in a.iter().enumerate().skip(k + 1) {
                    if row[k].0[l].abs() > best {
                        best = row[k].0[l].abs();
                        p = i;
                    }
                }
                if best == 0.0 || !best.is_finite() {
                    singular[l] = true;
                }
                if p != k {
                    for j in 0..N {
                        let (x, y) = (a[k][j].0[l], a[p][j].0[l]);
                        a[k][j].0[l] = y;
                        a[p][j].0[l] = x;
                    }
                    perm[l].swap(p, k);
                }
            }
            let inv_pivot = Lanes::splat(1.0) / a[k][k];
            inv_diag[k] = inv_pivot;
            // The pivot row borrowed, not copied, as `Lu`'s elimination does.
            let (upper, lower) = a.split_at_mut(k + 1);
            let pivot_row = &upper[k];
            for row in lower.iter_mut() {
                let m = row[k] * inv_pivot;
                row[k] = m;
                for j in k + 1..N {
                    row[j] -= m * pivot_row[j];
                }
            }
        }
        LuLanes {
            lu: a,
            inv_diag,
            perm,
            singular,
        }
    }

    /// `Lu::solve` of every lane.
    #[inline(always)]
    fn solve(&self, b: &[Lanes<L>; N]) -> [Lanes<L>; N] {
        let mut x = [Lanes::<L>::splat(0.0); N];
        for (l, perm) in self.perm.iter().enumerate() {
            for i in 0..N {
                x[i].0[l] = b[perm[i]].0[l];
            }
        }
        for i in 0..N {
            let mut s = x[i];
            for j in 0..i {
                s -= self.lu[i][j] * x[j];
            }
            x[i] = s;
        }
        for i in (0..N).rev() {
            let mut s = x[i];
            for j in i + 1..N {
                s -= self.lu[i][j] * x[j];
            }
            x[i] = s * self.inv_diag[i];
        }
        x
    }
}

// Loops, not `std::array::from_fn`, as the parent's `add` and `scale`.

/// `Σ_j v_j c_j` component by component, left to right as nalgebra sums `v₁ * c₁ + v₂ * c₂ + …`.
#[inline(always)]
fn combine<const N: usize, const L: usize, const M: usize>(terms: [(&[Lanes<L>; N], f64); M]) -> [Lanes<L>; N] {
    let mut out = [Lanes::<L>::splat(0.0); N];
    for (i, s) in out.iter_mut().enumerate() {
        *s = terms[0].0[i] * terms[0].1;
        for (v, c) in &terms[1..] {
            *s += v[i] * *c;
        }
    }
    out
}

/// `y + v₁ c₁ + v₂ c₂ + …` component by component, left to right as nalgebra evaluates it.
#[inline(always)]
fn plus<const N: usize, const L: usize, const M: usize>(
    y: &[Lanes<L>; N],
    terms: [(&[Lanes<L>; N], f64); M],
) -> [Lanes<L>; N] {
    let mut out = *y;
    for (i, s) in out.iter_mut().enumerate() {
        for (v, c) in &terms {
            *s += v[i] * *c;
        }
    }
    out
}

/// Every busy lane's Rodas4 attempt, in lanes: `Rodas4::attempt`'s arithmetic, its statistics
/// and its failure (a singular iteration matrix) for each lane. Idle lanes compute a copy of the
/// first busy one, which is dropped.
#[inline(always)]
pub(super) fn rodas4_lanes<'a, S, R, P, const N: usize, const L: usize>(
    pack: &P,
    slots: &mut [Option<Slot<'a, S, Rodas4<N>, R, N>>; L],
) where
    S: HybridSystem<N> + 'a,
    P: LaneLaw<'a, S, N, L>,
{
    let Some(lead) = slots.iter().position(Option::is_some) else {
        return;
    };
    let from: [usize; L] = std::array::from_fn(|l| if slots[l].is_some() { l } else { lead });
    let busy = |l: usize| slots[from[l]].as_ref().expect("busy");
    let t = Lanes::from_fn(|l| busy(l).driver.lp.t);
    let h = Lanes::from_fn(|l| busy(l).pending.expect("waiting").h_try);
    let y: [Lanes<L>; N] = std::array::from_fn(|i| Lanes::from_fn(|l| busy(l).driver.lp.y[i]));
    let tol = tolerances(|l| &busy(l).driver.lp);
    let step = pack.step(t.0, std::array::from_fn(|l| &busy(l).driver.lp.mode));

    // The linearisation at the step's start; a lane retrying after a rejection has it already
    // (the same numbers) and keeps its own, as the scalar stepper does.
    let mut jac = [[Lanes::<L>::splat(0.0); N]; N];
    let mut dfdt = [Lanes::<L>::splat(0.0); N];
    let mut f0 = pack.rhs_jac(t, &y, &step, &mut jac, &mut dfdt);
    for (l, slot) in slots.iter_mut().enumerate() {
        let Some(run) = slot.as_mut() else { continue };
        let Driver { lp, stepper, .. } = &mut run.driver;
        let lin = &mut stepper.lin;
        if lin.fresh {
            for (i, row) in jac.iter_mut().enumerate() {
                f0[i].0[l] = lin.f0[i];
                dfdt[i].0[l] = lin.dfdt[i];
                for (j, v) in row.iter_mut().enumerate() {
                    v.0[l] = lin.jac[(i, j)];
                }
            }
        } else {
            lin.f0 = Vector::<N>::from_fn(|i, _| f0[i].0[l]);
            lin.jac = Matrix::<N>::from_fn(|i, j| jac[i][j].0[l]);
            lin.dfdt = Vector::<N>::from_fn(|i, _| dfdt[i].0[l]);
            lin.fresh = true;
            lp.stats.rhs_evals += 1;
            lp.stats.jac_evals += 1;
        }
        lp.stats.lu_decomps += 1;
    }

    let lu = LuLanes::<N, L>::factor_shifted(&jac, Lanes::splat(1.0) / (h * GAMMA));
    let inv_h = Lanes::splat(1.0) / h;
    let ft = scale(&dfdt, h);
    let at = |c: f64| t + h * c;

    let k1 = lu.solve(&add(&f0, &scale(&ft, Lanes::splat(D1))));
    let u = plus(&y, [(&k1, A21)]);
    let f = pack.rhs(at(C2), &u, &step);
    let k2 = lu.solve(&add(&add(&f, &scale(&ft, Lanes::splat(D2))), &scale(&k1, inv_h * C21)));
    let u = plus(&y, [(&k1, A31), (&k2, A32)]);
    let f = pack.rhs(at(C3), &u, &step);
    let k3 = lu.solve(&add(
        &add(&f, &scale(&ft, Lanes::splat(D3))),
        &scale(&combine([(&k1, C31), (&k2, C32)]), inv_h),
    ));
    let u = plus(&y, [(&k1, A41), (&k2, A42), (&k3, A43)]);
    let f = pack.rhs(at(C4), &u, &step);
    let k4 = lu.solve(&add(
        &add(&f, &scale(&ft, Lanes::splat(D4))),
        &scale(&combine([(&k1, C41), (&k2, C42), (&k3, C43)]), inv_h),
    ));
    let u = plus(&y, [(&k1, A51), (&k2, A52), (&k3, A53), (&k4, A54)]);
    let f = pack.rhs(t + h, &u, &step);
    let k5 = lu.solve(&add(
        &f,
        &scale(&combine([(&k1, C51), (&k2, C52), (&k3, C53), (&k4, C54)]), inv_h),
    ));
    let u = add(&u, &k5);
    let f = pack.rhs(t + h, &u, &step);
    let k6 = lu.solve(&add(
        &f,
        &scale(
            &combine([(&k1, C61), (&k2, C62), (&k3, C63), (&k4, C64), (&k5, C65)]),
            inv_h,
        ),
    ));
    let y1 = add(&u, &k6);
    let dense1 = combine([(&k1, H21), (&k2, H22), (&k3, H23), (&k4, H24), (&k5, H25)]);
    let dense2 = combine([(&k1, H31), (&k2, H32), (&k3, H33), (&k4, H34), (&k5, H35)]);
    let norms = error_norms(&tol, &y, &y1, &k6);

    for (l, slot) in slots.iter_mut().enumerate() {
        let Some(run) = slot.as_mut() else { continue };
        let Driver { lp, stepper, .. } = &mut run.driver;
        if lu.singular[l] {
            run.attempt = Some(Err(SolverError::SingularMatrix { t_s: lp.t }));
            continue;
        }
        let lane = |v: &[Lanes<L>; N]| Vector::<N>::from_fn(|i, _| v[i].0[l]);
        let h_l = run.pending.expect("waiting").h_try;
        let y1_l = lane(&y1);
        stepper.store_attempt(lp.t, h_l, lp.y, y1_l, [lane(&dense1), lane(&dense2)]);
        lp.stats.rhs_evals += 5;
        run.attempt = Some(Ok(Attempt {
            y1: y1_l,
            err: lane(&k6),
            norm: Some(norms.0[l]),
        }));
    }
}
