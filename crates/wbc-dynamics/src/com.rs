//! Centre of mass, its velocity and its Jacobian.

use crate::crba::composite_inertias;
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

/// CoM velocity into `data.vcom`; needs [`crate::forward_kinematics_velocity`].
pub fn com_velocity(model: &Model, data: &mut Data) -> Vec3 {
    let mut p = Vec3::zeros();
    for (y, v) in data.oinertia.iter().zip(&data.ov) {
        p += y.mul_motion(v).lin;
    }
    data.vcom = p / model.total_mass;
    data.vcom
}

/// CoM Jacobian (3 × nv) into `data.jcom`, and the CoM into `data.com`; needs
/// [`crate::forward_kinematics`]. Column `k` is the linear momentum a unit `ν_k` gives
/// the subtree it moves, divided by the total mass.
pub fn com_jacobian(model: &Model, data: &mut Data) {
    composite_inertias(model, data);
    let inv_m = 1.0 / model.total_mass;
    let cols = base_motion_columns(&data.omi[0]);
    for (k, c) in cols.iter().enumerate() {
        let p = data.ycrb[0].mul_motion(c).lin * inv_m;
        data.jcom.column_mut(k).copy_from(&p);
    }
    for i in 1..model.nbodies() {
        let p = data.ycrb[i].mul_motion(&data.s[i]).lin * inv_m;
        data.jcom.column_mut(5 + i).copy_from(&p);
    }
    data.com = data.ycrb[0].h * inv_m;
}
