//! Composite rigid-body algorithm: the joint-space mass matrix.

use crate::data::Data;
use crate::kinematics::{base_motion_columns, forward_kinematics};
use crate::model::Model;
use crate::spatial::Force;

/// Composite inertias `data.ycrb` from the world inertias of [`forward_kinematics`].
pub(crate) fn composite_inertias(model: &Model, data: &mut Data) {
    let nb = model.nbodies();
    let ycrb = &mut data.ycrb[..nb];
    ycrb.copy_from_slice(&data.oinertia[..nb]);
    for i in (1..nb).rev() {
        let y = ycrb[i];
        ycrb[model.parents[i]].add_assign(&y);
    }
}

/// Mass matrix `M(q)` into `data.mass_matrix` (both triangles), base block in the body
/// convention. Runs forward kinematics itself.
pub fn crba(model: &Model, data: &mut Data, q: &[f64]) {
    forward_kinematics(model, data, q);
    crba_from_kinematics(model, data);
}

/// [`crba`] on the forward kinematics already in `data` (from [`forward_kinematics`] or
/// [`crate::ccrba`] at the same `q`): a control tick that has run the centroidal CRBA
/// saves a second kinematics pass.
pub fn crba_from_kinematics(model: &Model, data: &mut Data) {
    composite_inertias(model, data);
    crba_from_composite_inertias(model, data);
}

/// [`crba_from_kinematics`] on the composite inertias already in `data.ycrb`: those
/// [`crate::ccrba`] (or [`crate::ccrba_from_kinematics`]) computed from the same
/// kinematics, which the controller's tick has anyway. Computing them again was about
/// 1 100 of the tick's instructions. With any other `data.ycrb` the matrix is wrong.
pub fn crba_from_composite_inertias(model: &Model, data: &mut Data) {
    let (nb, nv) = (model.nbodies(), model.nv());
    let x0 = data.omi[0];
    // F_i = Y_i^c S_i, then M[j, i] = S_jᵀ F_i for every i in the subtree of j (everything
    // is in world coordinates, so no transform along the chain): bodies are numbered
    // depth first, so that subtree is the contiguous range j ..= subtree_end[j], a plain
    // loop where walking each body's ancestors chased parent indices.
    for i in 1..nb {
        data.of[i] = data.ycrb[i].mul_motion(&data.s[i]);
    }
    let (s, f) = (&data.s[..nb], &data.of[..nb]);
    // Column-major storage, written through a slice: both triangles at once (M is
    // symmetric), without per-entry `(row, col)` bounds checks or a mirroring pass.
    let m = data.mass_matrix.as_mut_slice();
    for j in 1..nb {
        let sj = s[j];
        for (i, fi) in f.iter().enumerate().take(model.subtree_end[j] + 1).skip(j) {
            let value = sj.dot(fi);
            m[(5 + j) * nv + 5 + i] = value;
            m[(5 + i) * nv + 5 + j] = value;
        }
    }
    // The base rows need the base frame (Adᵀ): the top of each column, contiguous, and
    // its mirror in the first six columns.
    let mut base_rows = |c: usize, f: &Force| {
        let fb = x0.act_inv_force(f);
        let top = [fb.lin.x, fb.lin.y, fb.lin.z, fb.ang.x, fb.ang.y, fb.ang.z];
        m[c * nv..c * nv + 6].copy_from_slice(&top);
        for (k, value) in top.into_iter().enumerate() {
            m[k * nv + c] = value;
        }
    };
    for (i, fi) in f.iter().enumerate().skip(1) {
        base_rows(5 + i, fi);
    }
    let cols = base_motion_columns(&x0);
    for (k, c) in cols.iter().enumerate() {
        base_rows(k, &data.ycrb[0].mul_motion(c));
    }
    // Entries of joints on different branches are never written and stay zero from
    // `Data::new`.
}
