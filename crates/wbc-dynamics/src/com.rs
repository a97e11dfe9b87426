//! Centre of mass, its velocity and its Jacobian.

use crate::data::Data;
use crate::kinematics::base_motion_columns;
use crate::model::Model;
use crate::spatial::Vec3;

/// CoM in world coordinates into `data.com`; needs [`crate::forward_kinematics`].
pub fn center_of_mass(model: &Model, data: &mut Data) -> Vec3 {
    let h: Vec3 = data.oinertia.iter().map(|y| y.h).sum();
    data.com = h / model.total_mass;
    data.com
}

/// CoM velocity into `data.vcom`; needs [`crate::forward_kinematics_velocity`] and
/// [`crate::world_inertias`] (or [`crate::ccrba`]).
pub fn com_velocity(model: &Model, data: &mut Data) -> Vec3 {
    let mut p = Vec3::zeros();
    for (y, v) in data.oinertia.iter().zip(&data.ov) {
        p += y.mul_motion(v).lin;
    }
    data.vcom = p / model.total_mass;
    data.vcom
}

/// CoM Jacobian (3 × nv) into `data.jcom`, and the CoM into `data.com`; needs the
/// placements and motion subspaces ([`crate::joint_jacobians`] or
/// [`crate::forward_kinematics`]). Column `k` is the linear momentum a unit `ν_k` gives
/// the subtree it moves, divided by the total mass: for a joint of subtree mass `m` and
/// world first moment `h`, `m (p × w) − h × w` with its motion subspace `(p × w, w)`. Only
/// masses and first moments: no rotational inertia is read.
pub fn com_jacobian(model: &Model, data: &mut Data) {
    // Subtree first moments, accumulated leaf to root (the subtree masses are the
    // model's constants).
    for i in 0..model.nbodies() {
        data.subtree_h[i] = data.omi[i].act_first_moment(&model.inertias[i]);
    }
    for i in (1..model.nbodies()).rev() {
        let h = data.subtree_h[i];
        data.subtree_h[model.parents[i]] += h;
    }
    let inv_m = 1.0 / model.total_mass;
    let h0 = data.subtree_h[0];
    let cols = base_motion_columns(&data.omi[0]);
    for (k, c) in cols.iter().enumerate() {
        let p = (model.total_mass * c.lin - h0.cross(&c.ang)) * inv_m;
        data.jcom.column_mut(k).copy_from(&p);
    }
    for i in 1..model.nbodies() {
        let s = &data.s[i];
        let p = (model.subtree_mass[i] * s.lin - data.subtree_h[i].cross(&s.ang)) * inv_m;
        data.jcom.column_mut(5 + i).copy_from(&p);
    }
    data.com = h0 * inv_m;
}
