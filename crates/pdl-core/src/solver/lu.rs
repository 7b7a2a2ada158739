//! LU factorisation with partial pivoting for a small fixed-size matrix.
//!
//! Written by hand because nalgebra's LU over a const-generic size needs typenum bounds
//! (`Const<N>: DimMin<…>`) that would leak into every generic signature of the solver; with `N`
//! known at compile time these loops unroll into straight-line code.
//!
//! Above [`DENSE_UP_TO`] states the factorisation first sets aside the *passive* columns, those
//! whose only non-zero is on the diagonal: states no derivative depends on (the braking system's
//! energy integrals, distance and delivered volume, 9 of its 20). With the active states first,
//! `W = [[A, 0], [C, D]]`, `D` diagonal, so `W x = b` is `A x_a = b_a` by LU with partial
//! pivoting and `x_p = D⁻¹ (b_p − C x_a)`: exact, as stable as the LU of `A`, and for the braking
//! system an 11 × 11 factorisation instead of 20 × 20 (a sixth of the work).

use crate::system::{Matrix, Vector};

/// Largest size factorised densely, with no search for passive columns (the valve's 4 states).
pub const DENSE_UP_TO: usize = 8;

/// `P A = L U`, stored in place (unit lower triangle implicit), row-major in plain arrays so the
/// loops unroll without bounds checks. Above [`DENSE_UP_TO`], in the order `index` (the `m`
/// active states, then the passive ones): rows `0..m` hold the LU of the active block, rows
/// `m..N` its coupling `C` to the passive rows.
#[derive(Debug, Clone, Copy)]
pub struct Lu<const N: usize> {
    lu: [[f64; N]; N],
    /// `1 / U_kk` (and `1 / D_kk` for the passive rows), so a solve multiplies instead of divides.
    inv_diag: [f64; N],
    perm: [usize; N],
    /// Active states first, then passive ones (identity when factorised densely).
    index: [usize; N],
    /// Number of active states.
    m: usize,
}

impl<const N: usize> Lu<N> {
    /// Factorise `m`; `None` if a pivot is zero or not finite (singular matrix).
    #[inline]
    pub fn factor(m: Matrix<N>) -> Option<Self> {
        if N <= DENSE_UP_TO {
            Self::factor_dense(m)
        } else {
            Self::factor_reduced(m)
        }
    }

    fn factor_dense(m: Matrix<N>) -> Option<Self> {
        let mut a = [[0.0; N]; N];
        for (i, row) in a.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = m[(i, j)];
            }
        }
        let mut perm = perm_identity();
        let inv_diag = eliminate(&mut a, &mut perm, N)?;
        Some(Lu {
            lu: a,
            inv_diag,
            perm,
            index: perm_identity(),
            m: N,
        })
    }

    fn factor_reduced(w: Matrix<N>) -> Option<Self> {
        let active: [bool; N] = std::array::from_fn(|j| (0..N).any(|i| i != j && w[(i, j)] != 0.0));
        let mut index = [0usize; N];
        let n_active = active.iter().filter(|&&a| a).count();
        let (mut next_active, mut next_passive) = (0, n_active);
        for (j, &is_active) in active.iter().enumerate() {
            let slot = if is_active { &mut next_active } else { &mut next_passive };
            index[*slot] = j;
            *slot += 1;
        }
        let mut a = [[0.0; N]; N];
        for (ci, row) in a.iter_mut().enumerate() {
            for (cj, v) in row.iter_mut().take(n_active).enumerate() {
                *v = w[(index[ci], index[cj])];
            }
        }
        let mut perm = perm_identity();
        let mut inv_diag = eliminate(&mut a, &mut perm, n_active)?;
        for ci in n_active..N {
            let d = w[(index[ci], index[ci])];
            if d == 0.0 || !d.is_finite() {
                return None;
            }
            inv_diag[ci] = 1.0 / d;
        }
        Some(Lu {
            lu: a,
            inv_diag,
            perm,
            index,
            m: n_active,
        })
    }

    /// Solve `A x = b`.
    #[inline]
    pub fn solve(&self, b: &Vector<N>) -> Vector<N> {
        if N <= DENSE_UP_TO {
            let mut x = [0.0; N];
            for (i, xi) in x.iter_mut().enumerate() {
                *xi = b[self.perm[i]];
            }
            substitute(&self.lu, &self.inv_diag, &mut x, N);
            Vector::<N>::from(x)
        } else {
            let m = self.m;
            let mut z = [0.0; N];
            for (i, zi) in z.iter_mut().enumerate().take(m) {
                *zi = b[self.index[self.perm[i]]];
            }
            substitute(&self.lu, &self.inv_diag, &mut z, m);
            for i in m..N {
                let coupling: f64 = self.lu[i].iter().zip(&z).take(m).map(|(c, zj)| c * zj).sum();
                z[i] = (b[self.index[i]] - coupling) * self.inv_diag[i];
            }
            let mut x = Vector::<N>::zeros();
            for (i, &zi) in z.iter().enumerate() {
                x[self.index[i]] = zi;
            }
            x
        }
    }
}

fn perm_identity<const N: usize>() -> [usize; N] {
    let mut perm = [0usize; N];
    for (i, p) in perm.iter_mut().enumerate() {
        *p = i;
    }
    perm
}

/// LU with partial pivoting of the leading `m × m` block of `a` in place (rows `m..`, the
/// passive rows' coupling, are left as they are); `perm` records the row swaps. Returns `1/U_kk`.
#[inline(always)]
fn eliminate<const N: usize>(a: &mut [[f64; N]; N], perm: &mut [usize; N], m: usize) -> Option<[f64; N]> {
    let mut inv_diag = [0.0; N];
    for k in 0..m {
        let mut p = k;
        let mut best = a[k][k].abs();
        for (i, row) in a.iter().enumerate().take(m).skip(k + 1) {
            if row[k].abs() > best {
                best = row[k].abs();
                p = i;
            }
        }
        if best == 0.0 || !best.is_finite() {
            return None;
        }
        if p != k {
            a.swap(p, k);
            perm.swap(p, k);
        }
        let inv_pivot = 1.0 / a[k][k];
        inv_diag[k] = inv_pivot;
        let pivot_row = a[k];
        for row in a.iter_mut().take(m).skip(k + 1) {
            let l = row[k] * inv_pivot;
            row[k] = l;
            for j in k + 1..m {
                row[j] -= l * pivot_row[j];
            }
        }
    }
    Some(inv_diag)
}

/// Forward and back substitution with the unit-lower / upper factors of the leading `m × m`
/// block, on `x` already permuted.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // triangular index ranges read clearer, and unroll better
fn substitute<const N: usize>(lu: &[[f64; N]; N], inv_diag: &[f64; N], x: &mut [f64; N], m: usize) {
    for i in 0..m {
        let mut s = x[i];
        for j in 0..i {
            s -= lu[i][j] * x[j];
        }
        x[i] = s;
    }
    for i in (0..m).rev() {
        let mut s = x[i];
        for j in i + 1..m {
            s -= lu[i][j] * x[j];
        }
        x[i] = s * inv_diag[i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_system_that_needs_pivoting() {
        let a = Matrix::<4>::new(
            0.0, 2.0, 1.0, 0.0, 1.0, 1.0, 0.0, 3.0, 4.0, 0.0, 1.0, 1.0, 0.0, 5.0, 2.0, 1.0,
        );
        let x = Vector::<4>::new(1.0, -2.0, 3.0, 0.5);
        let b = a * x;
        let lu = Lu::factor(a).unwrap();
        assert!((lu.solve(&b) - x).norm() < 1e-13);
        assert!(Lu::factor(Matrix::<4>::zeros()).is_none());
    }

    /// A 12 × 12 matrix shaped like a Rosenbrock iteration matrix with passive states (columns
    /// 1, 5, 6, 11 diagonal only, their rows coupled to the active states), whose active block
    /// needs pivoting (a zero on its first diagonal): the reduced factorisation solves it to
    /// rounding, agrees with the dense one, and still reports singular matrices — a zero
    /// passive diagonal, and an active block with a zero row.
    #[test]
    fn passive_columns_are_solved_after_the_active_block() {
        const M: usize = 12;
        let passive = [1, 5, 6, 11];
        let mut a = Matrix::<M>::zeros();
        for i in 0..M {
            for j in 0..M {
                if !passive.contains(&j) {
                    a[(i, j)] = ((i * 7 + j * 3) % 11) as f64 - 5.0 + if i == j { 20.0 } else { 0.0 };
                }
            }
        }
        for &p in &passive {
            a[(p, p)] = 3.0 + p as f64;
        }
        a[(0, 0)] = 0.0;
        let x = Vector::<M>::from_fn(|i, _| (i as f64 * 0.37).sin() + 0.1);
        let b = a * x;
        let lu = Lu::factor(a).unwrap();
        assert_eq!(lu.m, M - passive.len());
        let solved = lu.solve(&b);
        assert!((solved - x).norm() < 1e-12 * x.norm(), "{:e}", (solved - x).norm());
        let dense = Lu::factor_dense(a).unwrap().solve(&b);
        assert!((dense - solved).norm() < 1e-12 * x.norm());

        let mut zero_passive = a;
        zero_passive[(5, 5)] = 0.0;
        assert!(Lu::factor(zero_passive).is_none());
        let mut singular_active = a;
        for j in 0..M {
            singular_active[(3, j)] = 0.0;
        }
        assert!(Lu::factor(singular_active).is_none());
    }
}
