//! Composite rigid-body algorithm: the joint-space mass matrix.

use crate::data::Data;
use crate::kinematics::{base_motion_columns, forward_kinematics};
use crate::model::Model;
use crate::spatial::Force;

/// Composite inertias `data.ycrb` from the world inertias of [`forward_kinematics`].
pub(crate) fn composite_inertias(model: &Model, data: &mut Data) {
    data.ycrb.copy_from_slice(&data.oinertia);
    for i in (1..model.nbodies()).rev() {
        let y = data.ycrb[i];
        data.ycrb[model.parents[i]].add_assign(&y);
    }
}

#[inline]
fn set_base_rows(m: &mut nalgebra::DMatrix<f64>, col: usize, f: &Force) {
    for k in 0..3 {
        m[(k, col)] = f.lin[k];
        m[(k + 3, col)] = f.ang[k];
    }
}

/// Mass matrix `M(q)` into `data.mass_matrix` (both triangles), base block in the body
/// convention. Runs forward kinematics itself.
pub fn crba(model: &Model, data: &mut Data, q: &[f64]) {
    forward_kinematics(model, data, q);
    crba_from_kinematics(model, data);
}

/// [`crba`] on the forward kinematics already in `data` (from [`forward_kinematics`],
/// [`crate::forward_kinematics_velocity`] or [`crate::ccrba`] at the same `q`): a control
/// tick that has run the centroidal CRBA saves a second kinematics pass.
pub fn crba_from_kinematics(model: &Model, data: &mut Data) {
    composite_inertias(model, data);
    let x0 = data.omi[0];
    let m = &mut data.mass_matrix;
    // Everything is in world coordinates, so M[j, i] = S_jᵀ (Y_i^c S_i) needs no transform
    // along the chain; only the base rows need the base frame (Adᵀ).
    for i in 1..model.nbodies() {
        let f = data.ycrb[i].mul_motion(&data.s[i]);
        let col = 5 + i;
        let mut j = i;
        while j != 0 {
            m[(5 + j, col)] = data.s[j].dot(&f);
            j = model.parents[j];
        }
        set_base_rows(m, col, &x0.act_inv_force(&f));
    }
    let cols = base_motion_columns(&x0);
    for (k, c) in cols.iter().enumerate() {
        let f = data.ycrb[0].mul_motion(c);
        set_base_rows(m, k, &x0.act_inv_force(&f));
    }
    // Entries of joints on different branches are never written and stay zero from
    // `Data::new`; mirror the upper triangle.
    m.fill_lower_triangle_with_upper_triangle();
}
