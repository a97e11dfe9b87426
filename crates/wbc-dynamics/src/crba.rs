//! Composite rigid-body algorithm: the joint-space mass matrix.

use crate::data::Data;
use crate::kinematics::{base_motion_columns, forward_kinematics};
use crate::model::Model;

/// Composite inertias `data.ycrb` from the world inertias of [`forward_kinematics`].
pub(crate) fn composite_inertias(model: &Model, data: &mut Data) {
    data.ycrb.copy_from_slice(&data.oinertia);
    for i in (1..model.nbodies()).rev() {
        let y = data.ycrb[i];
        data.ycrb[model.parents[i]].add_assign(&y);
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
    let nv = model.nv();
    let x0 = data.omi[0];
    let (s, ycrb, parents) = (&data.s, &data.ycrb, &model.parents);
    // Column-major storage, written through slices: both triangles at once (M is
    // symmetric), with none of the per-entry bounds checks of `(row, col)` indexing, nor a
    // mirroring pass after (together a third of this function's instructions before).
    let m = data.mass_matrix.as_mut_slice();
    let mut set = |r: usize, c: usize, value: f64| {
        m[c * nv + r] = value;
        m[r * nv + c] = value;
    };
    // Everything is in world coordinates, so M[j, i] = S_jᵀ (Y_i^c S_i) needs no transform
    // along the chain; only the base rows need the base frame (Adᵀ).
    for i in 1..model.nbodies() {
        let f = ycrb[i].mul_motion(&s[i]);
        let col = 5 + i;
        let mut j = i;
        while j != 0 {
            set(5 + j, col, s[j].dot(&f));
            j = parents[j];
        }
        let fb = x0.act_inv_force(&f);
        for k in 0..3 {
            set(k, col, fb.lin[k]);
            set(k + 3, col, fb.ang[k]);
        }
    }
    let cols = base_motion_columns(&x0);
    for (k, c) in cols.iter().enumerate() {
        let fb = x0.act_inv_force(&ycrb[0].mul_motion(c));
        for r in 0..3 {
            set(r, k, fb.lin[r]);
            set(r + 3, k, fb.ang[r]);
        }
    }
    // Entries of joints on different branches are never written and stay zero from
    // `Data::new`.
}
