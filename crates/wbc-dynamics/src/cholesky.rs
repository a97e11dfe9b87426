//! Featherstone's tree-sparse Cholesky factor `M = LᵀL` of the mass matrix, allocation-free
//! (forward dynamics, the controller's hierarchy). Matrices without the tree's structure
//! use dense factors: the plant's step matrix faer's, the controller's 12 × 12 task Gram
//! matrices `wbc_control::small_cholesky`.
//!
//! The tree-sparse factor ([`mass_matrix_ltl`], RBDA §6.5) runs from the leaves to the
//! root. With degrees of freedom numbered parents first, `M[i][j]` is zero unless one of
//! `i`, `j` is an ancestor of the other, and eliminating from the leaves creates no
//! fill-in: `L[i][j]` is non-zero only for `j` an ancestor of `i` (or `i` itself). On the
//! reduced iCub (29 DOF, depth ≤ 13) that is a quarter of the dense factor's work, and a
//! solve with `L` or `Lᵀ` costs one multiply-add per (DOF, ancestor) pair.
//!
//! The factor and the solves are compiled a second time for AVX2 and chosen at run time
//! (`multiversion`): the same operations in the same order, so the same results to the
//! bit, with four values per instruction on the rows of a many-column solve.

use multiversion::multiversion;
use nalgebra::DMatrix;

use crate::data::Data;
use crate::model::Model;

/// The matrix was not numerically positive definite at this pivot.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("matrix is not positive definite (pivot {pivot} is {value:e})")]
pub struct NotPositiveDefinite {
    pub pivot: usize,
    pub value: f64,
}

/// The DOF preceding `k` on its path to the root: the previous coordinate of the floating
/// base for `k < 6` (its six coordinates form a chain), else the DOF of the parent body.
pub fn dof_parent(model: &Model, k: usize) -> Option<usize> {
    match k {
        0 => None,
        1..6 => Some(k - 1),
        // Body i ≥ 1 moves DOF 5 + i; the base's last DOF is 5.
        _ => match model.parents[k - 5] {
            0 => Some(5),
            p => Some(5 + p),
        },
    }
}

/// The tree-sparse factor `L` of `M = LᵀL`, stored by rows: row `k` holds `L[k][k]` and
/// `L[k][a]` for the ancestors `a` of DOF `k`, nearest first. The pattern is the model's
/// and is computed once, in [`Data::new`].
#[derive(Debug, Clone)]
pub struct TreeCholesky {
    diag: Vec<f64>,
    /// Off-diagonal values of every row, row after row.
    values: Vec<f64>,
    /// Column (ancestor DOF) of every value.
    cols: Vec<usize>,
    /// Row `k`'s values are `values[start[k]..start[k + 1]]`.
    start: Vec<usize>,
}

impl TreeCholesky {
    pub fn new(model: &Model) -> Self {
        let nv = model.nv();
        let mut cols = Vec::new();
        let mut start = Vec::with_capacity(nv + 1);
        for k in 0..nv {
            start.push(cols.len());
            let mut a = dof_parent(model, k);
            while let Some(j) = a {
                cols.push(j);
                a = dof_parent(model, j);
            }
        }
        start.push(cols.len());
        Self {
            diag: vec![0.0; nv],
            values: vec![0.0; cols.len()],
            cols,
            start,
        }
    }

    pub fn nv(&self) -> usize {
        self.diag.len()
    }

    /// Number of stored off-diagonal entries (Σ depth): the multiply-adds of one solve.
    pub fn nnz_off_diagonal(&self) -> usize {
        self.values.len()
    }

    /// `L` as a dense lower-triangular matrix (allocates: for tests and diagnostics).
    pub fn to_dense(&self) -> DMatrix<f64> {
        let nv = self.nv();
        let mut l = DMatrix::zeros(nv, nv);
        for k in 0..nv {
            l[(k, k)] = self.diag[k];
            for p in self.start[k]..self.start[k + 1] {
                l[(k, self.cols[p])] = self.values[p];
            }
        }
        l
    }
}

/// Featherstone's `M = LᵀL` of `data.mass_matrix` (from [`crate::crba()`]) into
/// `data.mass_ltl`. Reads only the lower triangle's entries on the tree's pattern. After an
/// error `data.mass_ltl` holds a partial factor and must not be used.
#[multiversion(targets("x86_64+avx2"))]
pub fn mass_matrix_ltl(model: &Model, data: &mut Data) -> Result<(), NotPositiveDefinite> {
    let (m, f) = (&data.mass_matrix, &mut data.mass_ltl);
    let nv = f.nv();
    assert_eq!(nv, model.nv(), "mass_ltl was made for another model");
    // M[k][c] of column-major storage, c < k: the lower triangle.
    let ms = m.as_slice();
    for k in 0..nv {
        f.diag[k] = ms[k * nv + k];
        let (s, e) = (f.start[k], f.start[k + 1]);
        for (v, &c) in f.values[s..e].iter_mut().zip(&f.cols[s..e]) {
            *v = ms[c * nv + k];
        }
    }
    // Every joint row ends with the six base DOFs (5, 4, …, 0): their Schur updates of the
    // base block are rank-one 6 × 6 updates, summed here and applied once before the base
    // rows are factored, instead of as 6 short row updates per joint.
    let mut base = [[0.0f64; 6]; 6];
    for k in (0..nv).rev() {
        if k == 5 {
            for a in 0..6 {
                f.diag[a] -= base[a][a];
                for b in 0..a {
                    f.values[f.start[a] + (a - 1 - b)] -= base[a][b];
                }
            }
        }
        let d = f.diag[k];
        if d.is_nan() || d <= 0.0 {
            return Err(NotPositiveDefinite { pivot: k, value: d });
        }
        let d = d.sqrt();
        f.diag[k] = d;
        let (s, e) = (f.start[k], f.start[k + 1]);
        let (before, row_k) = f.values.split_at_mut(s);
        let row_k = &mut row_k[..e - s];
        let inv = 1.0 / d;
        for v in row_k.iter_mut() {
            *v *= inv;
        }
        // The Schur complement of k on its ancestors: M[i][j] −= L[k][i] L[k][j]. The
        // ancestors of i = anc_k[m] are anc_k[m + 1..], so row i lines up with that tail.
        if k < 6 {
            for m in 0..row_k.len() {
                let i = f.cols[s + m];
                let lki = row_k[m];
                f.diag[i] -= lki * lki;
                let si = f.start[i];
                let row_i = &mut before[si..si + row_k.len() - m - 1];
                for (t, lkj) in row_i.iter_mut().zip(&row_k[m + 1..]) {
                    *t -= lki * lkj;
                }
            }
        } else {
            // A joint's row is its joint ancestors, then the six base DOFs; so is the row
            // of each joint ancestor, shorter in its joint part only. The base part is a
            // fixed six-entry update (unrolled), the joint part a short loop: one loop over
            // both cost more in its set-up than in its arithmetic.
            let joint_ancestors = row_k.len() - 6;
            let (kj, kb) = row_k.split_at(joint_ancestors);
            let b: &[f64; 6] = kb.try_into().expect("six base DOFs");
            for m in 0..joint_ancestors {
                let i = f.cols[s + m];
                let lki = kj[m];
                f.diag[i] -= lki * lki;
                let si = f.start[i];
                let tail = joint_ancestors - m - 1;
                let (ij, ib) = before[si..si + tail + 6].split_at_mut(tail);
                for (t, lkj) in ij.iter_mut().zip(&kj[m + 1..]) {
                    *t -= lki * lkj;
                }
                let ib: &mut [f64; 6] = ib.try_into().expect("six base DOFs");
                for (t, lkj) in ib.iter_mut().zip(b) {
                    *t -= lki * lkj;
                }
            }
            // row_k's last six values are L[k][5], …, L[k][0].
            for x in 0..6 {
                for y in x..6 {
                    base[5 - x][5 - y] += b[x] * b[y];
                }
            }
        }
    }
    Ok(())
}

/// Solves `Lᵀ Y = X` in place for the factor of [`mass_matrix_ltl`]; `x[k]` is row `k` of
/// `X` (`W = 1` for a vector).
#[multiversion(targets("x86_64+avx2"))]
pub fn ltl_solve_transposed<const W: usize>(l: &TreeCholesky, x: &mut [[f64; W]]) {
    let nv = l.nv();
    assert_eq!(x.len(), nv, "one row of X per DOF");
    // Every joint row ends with the six base DOFs 5, 4, …, 0 (the pattern of
    // [`dof_parent`]): their updates are summed in registers and applied once before the
    // base rows, instead of six indexed read-modify-writes per joint row (the base entries
    // are 6 · n of the factor's entries: 138 of 222 on the iCub; with the same in
    // `ltl_solve`, 2 700 of the tick's 23 100 solve instructions).
    let mut base = [[0.0f64; W]; 6];
    for i in (6..nv).rev() {
        let mut xi = x[i];
        // A row of zeros stays zero and changes nothing above it: a Jacobian's transpose
        // is zero on every DOF its frame does not depend on (for the soles: arms, torso).
        if xi.iter().all(|&v| v == 0.0) {
            continue;
        }
        let inv = 1.0 / l.diag[i];
        for v in xi.iter_mut() {
            *v *= inv;
        }
        x[i] = xi;
        let (s, e) = (l.start[i], l.start[i + 1]);
        let (joints, b) = l.values[s..e].split_at(e - s - 6);
        // Zipped slices: one bounds check per row, not two per entry.
        for (&lij, &j) in joints.iter().zip(&l.cols[s..e - 6]) {
            let xj = &mut x[j];
            for w in 0..W {
                xj[w] -= lij * xi[w];
            }
        }
        for (m, &lij) in b.iter().enumerate() {
            for w in 0..W {
                base[5 - m][w] += lij * xi[w];
            }
        }
    }
    for (xa, ba) in x.iter_mut().zip(&base) {
        for w in 0..W {
            xa[w] -= ba[w];
        }
    }
    // The base rows: row a's ancestors are a − 1, …, 0.
    for a in (0..6).rev() {
        let inv = 1.0 / l.diag[a];
        let mut xa = x[a];
        for v in xa.iter_mut() {
            *v *= inv;
        }
        x[a] = xa;
        for (m, &lab) in l.values[l.start[a]..l.start[a + 1]].iter().enumerate() {
            let xb = &mut x[a - 1 - m];
            for w in 0..W {
                xb[w] -= lab * xa[w];
            }
        }
    }
}

/// Solves `L Y = X` in place, rows as in [`ltl_solve_transposed`].
#[multiversion(targets("x86_64+avx2"))]
pub fn ltl_solve<const W: usize>(l: &TreeCholesky, x: &mut [[f64; W]]) {
    let nv = l.nv();
    assert_eq!(x.len(), nv, "one row of X per DOF");
    for a in 0..6 {
        let mut xa = x[a];
        for (m, &lab) in l.values[l.start[a]..l.start[a + 1]].iter().enumerate() {
            let xb = &x[a - 1 - m];
            for w in 0..W {
                xa[w] -= lab * xb[w];
            }
        }
        let inv = 1.0 / l.diag[a];
        for v in xa.iter_mut() {
            *v *= inv;
        }
        x[a] = xa;
    }
    // The base's solution, read by every joint row (its last six entries), kept in a
    // local copy instead of six indexed loads per row.
    let mut base = [[0.0f64; W]; 6];
    base.copy_from_slice(&x[..6]);
    for i in 6..nv {
        let mut xi = x[i];
        let (s, e) = (l.start[i], l.start[i + 1]);
        let (joints, b) = l.values[s..e].split_at(e - s - 6);
        for (&lij, &j) in joints.iter().zip(&l.cols[s..e - 6]) {
            let xj = &x[j];
            for w in 0..W {
                xi[w] -= lij * xj[w];
            }
        }
        for (m, &lij) in b.iter().enumerate() {
            for w in 0..W {
                xi[w] -= lij * base[5 - m][w];
            }
        }
        let inv = 1.0 / l.diag[i];
        for v in xi.iter_mut() {
            *v *= inv;
        }
        x[i] = xi;
    }
}
