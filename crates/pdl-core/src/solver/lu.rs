//! LU factorisation with partial pivoting for a small fixed-size matrix.
//!
//! Written by hand because nalgebra's LU over a const-generic size needs typenum bounds
//! (`Const<N>: DimMin<…>`) that would leak into every generic signature of the solver; with `N`
//! known at compile time these loops unroll into straight-line code.
//!
//! Above [`DENSE_UP_TO`] states the factorisation first sets aside the *passive* columns, those
//! whose only non-zero is on the diagonal: states no derivative depends on (the braking system's
//! energy integrals, distance, delivered volume and SOC, 10 of its 20). With the active states first,
//! `W = [[A, 0], [C, D]]`, `D` diagonal, so `W x = b` is `A x_a = b_a` by LU with partial
//! pivoting and `x_p = D⁻¹ (b_p − C x_a)`: exact, as stable as the LU of `A`, and for the braking
//! system a 10 × 10 factorisation instead of 20 × 20 (an eighth of the work).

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
    /// Row `i` of the permuted right-hand side is `b[source[i]]` (`index` after `perm`, for the
    /// active rows), fused once per factorisation rather than looked up twice per solve.
    source: [usize; N],
    /// For each passive row, the active columns its coupling `C` is non-zero in (the first
    /// `coupled[i]` entries of `coupling_cols[i]`): the braking system's energy integrals depend on
    /// two or three states each, so a solve skips the other products, which are exact zeros.
    coupling_cols: [[u8; N]; N],
    coupled: [u8; N],
}

impl<const N: usize> Default for Lu<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> Lu<N> {
    /// An unfactorised placeholder, for [`Lu::factor_shifted`] to overwrite.
    pub fn new() -> Self {
        Lu {
            lu: [[0.0; N]; N],
            inv_diag: [0.0; N],
            perm: perm_identity(),
            index: perm_identity(),
            m: N,
            source: perm_identity(),
            coupling_cols: [[0; N]; N],
            coupled: [0; N],
        }
    }

    /// Factorise `m`; `None` if a pivot is zero or not finite (singular matrix).
    pub fn factor(m: Matrix<N>) -> Option<Self> {
        let mut lu = Self::new();
        lu.refactor(|i, j| m[(i, j)]).then_some(lu)
    }

    /// Factorise the Rosenbrock iteration matrix `d I − J` in place, read straight from `J` (no
    /// matrix is built or moved: for the braking system's 20 states each copy was 3.2 kB);
    /// `false` if it is singular.
    #[inline]
    pub fn factor_shifted(&mut self, jac: &Matrix<N>, d: f64) -> bool {
        // `d − J_ii` is the same double as `(−J_ii) + d`, the sum this replaced.
        self.refactor(|i, j| if i == j { d - jac[(i, j)] } else { -jac[(i, j)] })
    }

    /// Factorise the matrix whose entries `at(i, j)` gives, in place; `false` if a pivot is zero
    /// or not finite.
    #[inline(always)]
    fn refactor(&mut self, at: impl Fn(usize, usize) -> f64) -> bool {
        if N <= DENSE_UP_TO {
            self.refactor_dense(at)
        } else {
            self.refactor_reduced(at)
        }
    }

    #[inline(always)]
    fn refactor_dense(&mut self, at: impl Fn(usize, usize) -> f64) -> bool {
        for (i, row) in self.lu.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = at(i, j);
            }
        }
        self.perm = perm_identity();
        self.index = perm_identity();
        self.m = N;
        let ok = eliminate(&mut self.lu, &mut self.perm, &mut self.inv_diag, N);
        self.source = self.perm;
        ok
    }

    #[allow(clippy::needless_range_loop)] // rows and columns by index read clearer here
    fn refactor_reduced(&mut self, at: impl Fn(usize, usize) -> f64) -> bool {
        const { assert!(N <= 256, "the coupling's column indices are u8") };
        let active: [bool; N] = std::array::from_fn(|j| (0..N).any(|i| i != j && at(i, j) != 0.0));
        let n_active = active.iter().filter(|&&a| a).count();
        let (mut next_active, mut next_passive) = (0, n_active);
        for (j, &is_active) in active.iter().enumerate() {
            let slot = if is_active { &mut next_active } else { &mut next_passive };
            self.index[*slot] = j;
            *slot += 1;
        }
        let index = self.index;
        for (ci, row) in self.lu.iter_mut().enumerate() {
            for (cj, v) in row.iter_mut().take(n_active).enumerate() {
                *v = at(index[ci], index[cj]);
            }
        }
        self.perm = perm_identity();
        self.m = n_active;
        if !eliminate(&mut self.lu, &mut self.perm, &mut self.inv_diag, n_active) {
            return false;
        }
        for i in 0..n_active {
            self.source[i] = index[self.perm[i]];
        }
        for ci in n_active..N {
            let d = at(index[ci], index[ci]);
            if d == 0.0 || !d.is_finite() {
                return false;
            }
            self.inv_diag[ci] = 1.0 / d;
            self.source[ci] = index[ci];
            let mut count = 0;
            for cj in 0..n_active {
                if self.lu[ci][cj] != 0.0 {
                    self.coupling_cols[ci][count] = cj as u8;
                    count += 1;
                }
            }
            self.coupled[ci] = count as u8;
        }
        true
    }

    /// Solve `A x = b`.
    #[inline]
    pub fn solve(&self, b: &Vector<N>) -> Vector<N> {
        if N <= DENSE_UP_TO {
            let mut x = [0.0; N];
            for (i, xi) in x.iter_mut().enumerate() {
                *xi = b[self.source[i]];
            }
            substitute(&self.lu, &self.inv_diag, &mut x, N);
            Vector::<N>::from(x)
        } else {
            let m = self.m;
            let mut z = [0.0; N];
            for (zi, &src) in z.iter_mut().zip(&self.source).take(m) {
                *zi = b[src];
            }
            substitute(&self.lu, &self.inv_diag, &mut z, m);
            for i in m..N {
                let cols = &self.coupling_cols[i][..self.coupled[i] as usize];
                let coupling: f64 = cols.iter().map(|&j| self.lu[i][j as usize] * z[j as usize]).sum();
                z[i] = (b[self.source[i]] - coupling) * self.inv_diag[i];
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
/// passive rows' coupling, are left as they are); `perm` records the row swaps, `inv_diag[..m]`
/// receives `1/U_kk`. `false` if a pivot is zero or not finite.
#[inline(always)]
fn eliminate<const N: usize>(a: &mut [[f64; N]; N], perm: &mut [usize; N], inv_diag: &mut [f64; N], m: usize) -> bool {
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
            return false;
        }
        if p != k {
            a.swap(p, k);
            perm.swap(p, k);
        }
        let inv_pivot = 1.0 / a[k][k];
        inv_diag[k] = inv_pivot;
        // The pivot row is borrowed, not copied (a copy of a 20-wide row is a `memcpy` call).
        let (upper, lower) = a.split_at_mut(k + 1);
        let pivot_row = &upper[k];
        for row in lower.iter_mut().take(m - k - 1) {
            let l = row[k] * inv_pivot;
            row[k] = l;
            for j in k + 1..m {
                row[j] -= l * pivot_row[j];
            }
        }
    }
    true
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
        let mut dense = Lu::new();
        assert!(dense.refactor_dense(|i, j| a[(i, j)]));
        let dense = dense.solve(&b);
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
