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
use crate::lanes::{LaneMask, Lanes, Real};
use crate::system::{HybridSystem, LaneLaw, Matrix, Vector};

/// `I/(hγ) − J` of every lane factorised, `P A = L U` as `Lu` stores it, each lane with its own
/// row exchanges.
struct LuLanes<const N: usize, const L: usize> {
    lu: [[Lanes<L>; N]; N],
    inv_diag: [Lanes<L>; N],
    /// Lane by lane, row `i` of `P A` is row `j` of `A` where `takes[i][j]` is set: `P` as the
    /// masks the solves select with, built once a factorisation; `None` where no lane exchanged
    /// rows (`P = I`).
    takes: Option<[[LaneMask<L>; N]; N]>,
    /// A pivot of the lane was zero or not finite: its attempt fails as the scalar one does.
    singular: LaneMask<L>,
}

// Row and column indices as `Lu`'s loops use them, so the two read side by side.
#[allow(clippy::needless_range_loop)]
impl<const N: usize, const L: usize> LuLanes<N, L> {
    /// `Lu::factor_shifted(jac, d)` of every lane: the same pivots (the first largest magnitude),
    /// the same row exchanges, the same arithmetic. The search and the exchanges are selects
    /// in all lanes at once (a lane by lane search branched on each lane's data, and a quarter
    /// of the columns of a study's matrices exchange rows in some lane).
    #[inline(always)]
    fn factor_shifted(jac: &[[Lanes<L>; N]; N], d: Lanes<L>) -> Self {
        let mut a = [[Lanes::<L>::splat(0.0); N]; N];
        for i in 0..N {
            for j in 0..N {
                a[i][j] = if i == j { d - jac[i][j] } else { -jac[i][j] };
            }
        }
        // Row `i` of `P A` is row `source[i]` of `A`, lane by lane (an index as an `f64`, exact).
        let mut source = [Lanes::<L>::splat(0.0); N];
        for (i, s) in source.iter_mut().enumerate() {
            *s = Lanes::splat(i as f64);
        }
        let mut pivoted = false;
        let mut singular = LaneMask::from_bools([false; L]);
        let mut inv_diag = [Lanes::splat(0.0); N];
        for k in 0..N {
            // The first largest magnitude on or below the diagonal (a NaN is never larger).
            let mut best = a[k][k].abs();
            let mut p = Lanes::splat(k as f64);
            for i in k + 1..N {
                let v = a[i][k].abs();
                let larger = v.gt(best);
                best = Lanes::select(larger, v, best);
                p = Lanes::select(larger, Lanes::splat(i as f64), p);
            }
            // Zero, or not finite (+∞ or NaN: not below +∞).
            singular = singular | best.eq(Lanes::splat(0.0)) | !best.lt(Lanes::splat(f64::INFINITY));
            for i in k + 1..N {
                let swap = p.eq(Lanes::splat(i as f64));
                if !Lanes::any(swap) {
                    continue;
                }
                pivoted = true;
                for j in 0..N {
                    let (rk, ri) = (a[k][j], a[i][j]);
                    a[k][j] = Lanes::select(swap, ri, rk);
                    a[i][j] = Lanes::select(swap, rk, ri);
                }
                let (sk, si) = (source[k], source[i]);
                source[k] = Lanes::select(swap, si, sk);
                source[i] = Lanes::select(swap, sk, si);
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
        // Row i's source row, as the masks the solves select with.
        let takes =
            pivoted.then(|| std::array::from_fn(|i| std::array::from_fn(|j| source[i].eq(Lanes::splat(j as f64)))));
        LuLanes {
            lu: a,
            inv_diag,
            takes,
            singular,
        }
    }

    /// `Lu::solve` of every lane.
    #[inline(always)]
    fn solve(&self, b: &[Lanes<L>; N]) -> [Lanes<L>; N] {
        let mut x = *b;
        if let Some(takes) = &self.takes {
            // `P b`: each row picks its source row's bits, lane by lane.
            for i in 0..N {
                let mut v = b[0];
                for j in 1..N {
                    v = Lanes::select(takes[i][j], b[j], v);
                }
                x[i] = v;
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
        if lu.singular.lane(l) {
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

#[cfg(test)]
mod tests {
    use super::LuLanes;
    use crate::lanes::Lanes;
    use crate::solver::lu::Lu;
    use crate::system::{Matrix, Vector};

    /// The lanes' factorisation and solve are `Lu`'s, lane by lane, to the bit: matrices that
    /// exchange rows in some lanes and not others, at different columns, one singular (a zero
    /// column) and one with a NaN, side by side.
    #[test]
    fn lanes_factorise_and_solve_as_lu_does_in_each_lane() {
        const L: usize = 4;
        let entry = |l: usize, i: usize, j: usize| -> f64 {
            let base = ((i * 7 + j * 3 + l * 5) % 11) as f64 - 5.0;
            match l {
                0 => base + if i == j { 30.0 } else { 0.0 }, // diagonally dominant: no exchange
                1 => base * (1.0 + j as f64),                // exchanges at several columns
                2 if j == 2 => f64::from(i == 2),            // d I − J has a zero column (d = 1)
                3 if (i, j) == (3, 1) => f64::NAN,
                _ => base,
            }
        };
        let jac: [[Lanes<L>; 4]; 4] =
            std::array::from_fn(|i| std::array::from_fn(|j| Lanes(std::array::from_fn(|l| entry(l, i, j)))));
        let d = Lanes([0.5, 2.0, 1.0, 3.0]);
        let b: [Lanes<L>; 4] =
            std::array::from_fn(|i| Lanes(std::array::from_fn(|l| (i as f64 + 1.0) * (l as f64 - 1.5))));
        let lanes = LuLanes::<4, L>::factor_shifted(&jac, d);
        assert!(lanes.takes.is_some(), "lane 1 exchanges rows");
        let x = lanes.solve(&b);
        for l in 0..L {
            let mut lu = Lu::<4>::new();
            let ok = lu.factor_shifted(&Matrix::<4>::from_fn(|i, j| jac[i][j].0[l]), d.0[l]);
            assert_eq!(!ok, lanes.singular.lane(l), "lane {l}: singular");
            if ok {
                let want = lu.solve(&Vector::<4>::from_fn(|i, _| b[i].0[l]));
                for i in 0..4 {
                    assert_eq!(x[i].0[l].to_bits(), want[i].to_bits(), "lane {l}, row {i}");
                }
            }
        }
        assert!(!lanes.singular.lane(0) && !lanes.singular.lane(1));
        assert!(lanes.singular.lane(2) && lanes.singular.lane(3));
    }
}
