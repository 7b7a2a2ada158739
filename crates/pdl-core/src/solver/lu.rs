//! LU factorisation with partial pivoting for a small fixed-size matrix.
//!
//! Written by hand because nalgebra's LU over a const-generic size needs typenum bounds
//! (`Const<N>: DimMin<…>`) that would leak into every generic signature of the solver; with `N`
//! known at compile time these loops unroll into straight-line code.

use crate::system::{Matrix, Vector};

/// `P A = L U`, stored in place (unit lower triangle implicit), row-major in plain arrays so the
/// loops unroll without bounds checks.
#[derive(Debug, Clone, Copy)]
pub struct Lu<const N: usize> {
    lu: [[f64; N]; N],
    /// `1 / U_kk`, so a solve multiplies instead of divides.
    inv_diag: [f64; N],
    perm: [usize; N],
}

impl<const N: usize> Lu<N> {
    /// Factorise `m`; `None` if a pivot is zero or not finite (singular matrix).
    #[inline]
    pub fn factor(m: Matrix<N>) -> Option<Self> {
        let mut a = [[0.0; N]; N];
        for (i, row) in a.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = m[(i, j)];
            }
        }
        let mut perm = [0usize; N];
        for (i, p) in perm.iter_mut().enumerate() {
            *p = i;
        }
        let mut inv_diag = [0.0; N];
        for k in 0..N {
            let mut p = k;
            let mut best = a[k][k].abs();
            for (i, row) in a.iter().enumerate().skip(k + 1) {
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
            for row in a.iter_mut().skip(k + 1) {
                let l = row[k] * inv_pivot;
                row[k] = l;
                for j in k + 1..N {
                    row[j] -= l * pivot_row[j];
                }
            }
        }
        Some(Lu { lu: a, inv_diag, perm })
    }

    /// Solve `A x = b`.
    #[inline]
    #[allow(clippy::needless_range_loop)] // triangular index ranges read clearer, and unroll better
    pub fn solve(&self, b: &Vector<N>) -> Vector<N> {
        let mut x = [0.0; N];
        for i in 0..N {
            let mut s = b[self.perm[i]];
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
        Vector::<N>::from(x)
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
}
