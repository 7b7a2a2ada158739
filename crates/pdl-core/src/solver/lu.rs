//! LU factorisation with partial pivoting for a small fixed-size matrix.
//!
//! Written by hand because nalgebra's LU over a const-generic size needs typenum bounds
//! (`Const<N>: DimMin<…>`) that would leak into every generic signature of the solver; with `N`
//! known at compile time these loops unroll into straight-line code.

use crate::system::{Matrix, Vector};

/// `P A = L U`, stored in place (unit lower triangle implicit).
#[derive(Debug, Clone, Copy)]
pub struct Lu<const N: usize> {
    lu: Matrix<N>,
    perm: [usize; N],
}

impl<const N: usize> Lu<N> {
    /// Factorise `a`; `None` if a pivot is zero or not finite (singular matrix).
    #[inline]
    pub fn factor(mut a: Matrix<N>) -> Option<Self> {
        let mut perm = [0usize; N];
        for (i, p) in perm.iter_mut().enumerate() {
            *p = i;
        }
        for k in 0..N {
            let mut p = k;
            let mut best = a[(k, k)].abs();
            for i in k + 1..N {
                let v = a[(i, k)].abs();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            if best == 0.0 || !best.is_finite() {
                return None;
            }
            if p != k {
                a.swap_rows(p, k);
                perm.swap(p, k);
            }
            let inv_pivot = 1.0 / a[(k, k)];
            for i in k + 1..N {
                let l = a[(i, k)] * inv_pivot;
                a[(i, k)] = l;
                for j in k + 1..N {
                    a[(i, j)] -= l * a[(k, j)];
                }
            }
        }
        Some(Lu { lu: a, perm })
    }

    /// Solve `A x = b`.
    #[inline]
    pub fn solve(&self, b: &Vector<N>) -> Vector<N> {
        let mut x = Vector::<N>::zeros();
        for i in 0..N {
            let mut s = b[self.perm[i]];
            for j in 0..i {
                s -= self.lu[(i, j)] * x[j];
            }
            x[i] = s;
        }
        for i in (0..N).rev() {
            let mut s = x[i];
            for j in i + 1..N {
                s -= self.lu[(i, j)] * x[j];
            }
            x[i] = s / self.lu[(i, i)];
        }
        x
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
