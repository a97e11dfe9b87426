//! Cholesky factor and solve of a small symmetric positive definite matrix held in a
//! fixed `N × N` array: the hierarchy's task Gram matrices `ΛΛᵀ` and `CCᵀ` (c × c, c ≤ 12).
//!
//! faer's factor and solve are built for matrices of any size: at 12 × 12 their blocking,
//! dispatch and SIMD set-up cost 6 100 instructions per matrix (2 800 the factor, 3 300
//! the solve) against 3 000 for the loops below (docs/benchmarks.md). The storage is
//! column-major, as faer's (column `j` is `a[j]`), so that faer's product can fill it.
//! Only the lower triangle of the leading block is written; the factor reads whole
//! columns (fixed-length loops) and throws away what it computes from the rest.
//! Cross-checked against faer's factor and solve on random matrices
//! (`tests/small_cholesky.rs`).

/// The pivot at which the matrix was found not positive definite (its value there).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NotPositiveDefinite {
    pub pivot: usize,
    pub value: f64,
}

/// Factors the leading `n × n` block of `a` (column-major, lower triangle: `a[j][i]` is
/// entry `(i, j)`, `i ≥ j`) in place into `L` with `A = L Lᵀ`, left-looking: column `j` is
/// updated by the columns before it, then scaled by its pivot. The strict upper triangle
/// and the entries past `n` are never written, and what they hold (finite or not) never
/// reaches the factor.
///
/// # Panics
/// If `n > N`.
#[inline(always)]
pub fn factor_in_place<const N: usize>(a: &mut [[f64; N]; N], n: usize) -> Result<(), NotPositiveDefinite> {
    assert!(n <= N, "a {n} × {n} block of a {N} × {N} matrix");
    for j in 0..n {
        // Column j less the earlier columns' share: col[i] −= L[i][k] L[j][k], i ≥ j.
        // Whole columns, in a local copy: fixed-length loops the compiler unrolls and
        // vectorises (per entry a range loop cost five times the arithmetic). The entries
        // above j and past n come out meaningless and are not written back.
        let mut col = a[j];
        for a_k in &a[..j] {
            let ljk = a_k[j];
            for (x, l) in col.iter_mut().zip(a_k) {
                *x -= ljk * l;
            }
        }
        let d = col[j];
        if d.is_nan() || d <= 0.0 {
            return Err(NotPositiveDefinite { pivot: j, value: d });
        }
        let d = d.sqrt();
        let inv = 1.0 / d;
        let out = &mut a[j];
        out[j] = d;
        for i in j + 1..n {
            out[i] = col[i] * inv;
        }
    }
    Ok(())
}

/// Solves `L Lᵀ x = b` in place (`x` holds `b`, length `n`) with a factor of
/// [`factor_in_place`]: forward by columns of `L`, back by dot products with them.
///
/// # Panics
/// If `x.len() > N`.
#[inline(always)]
pub fn solve_in_place<const N: usize>(l: &[[f64; N]; N], x: &mut [f64]) {
    let n = x.len();
    assert!(n <= N, "a right-hand side of {n} for a {N} × {N} factor");
    // L y = b.
    for j in 0..n {
        let yj = x[j] / l[j][j];
        x[j] = yj;
        for (xi, lij) in x[j + 1..].iter_mut().zip(&l[j][j + 1..n]) {
            *xi -= lij * yj;
        }
    }
    // Lᵀ x = y.
    for j in (0..n).rev() {
        let s: f64 = x[j + 1..]
            .iter()
            .zip(&l[j][j + 1..n])
            .map(|(xi, lij)| xi * lij)
            .sum();
        x[j] = (x[j] - s) / l[j][j];
    }
}
