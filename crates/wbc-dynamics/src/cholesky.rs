//! Dense Cholesky factorisation in place, for the mass matrix (allocation-free).

use nalgebra::{DMatrix, DVector};

/// The matrix was not numerically positive definite at this pivot.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("matrix is not positive definite (pivot {pivot} is {value:e})")]
pub struct NotPositiveDefinite {
    pub pivot: usize,
    pub value: f64,
}

/// Overwrites the lower triangle of `a` with `L`, `a = L Lᵀ`. The strict upper
/// triangle is left untouched.
pub fn cholesky_in_place(a: &mut DMatrix<f64>) -> Result<(), NotPositiveDefinite> {
    let n = a.nrows();
    debug_assert_eq!(n, a.ncols());
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if d.is_nan() || d <= 0.0 {
            return Err(NotPositiveDefinite { pivot: j, value: d });
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        let inv = 1.0 / d;
        // Column-oriented update: nalgebra stores by column, so walk rows innermost.
        for k in 0..j {
            let ljk = a[(j, k)];
            if ljk != 0.0 {
                for i in (j + 1)..n {
                    let lik = a[(i, k)];
                    a[(i, j)] -= lik * ljk;
                }
            }
        }
        for i in (j + 1)..n {
            a[(i, j)] *= inv;
        }
    }
    Ok(())
}

/// Solves `L Lᵀ x = b` in place, with `L` the lower triangle left by [`cholesky_in_place`].
pub fn cholesky_solve_in_place(l: &DMatrix<f64>, b: &mut DVector<f64>) {
    let n = l.nrows();
    for j in 0..n {
        let x = b[j] / l[(j, j)];
        b[j] = x;
        for i in (j + 1)..n {
            b[i] -= l[(i, j)] * x;
        }
    }
    for j in (0..n).rev() {
        let mut x = b[j];
        for i in (j + 1)..n {
            x -= l[(i, j)] * b[i];
        }
        b[j] = x / l[(j, j)];
    }
}
