//! Configuration integration and base velocity conventions.
//!
//! wbc's native base velocity is the **body** convention (Pinocchio's `LOCAL`): the linear
//! velocity of the base origin and the angular velocity, both in base axes. The **mixed**
//! convention used by the iCub controllers has the same two vectors in world axes:
//! `ν_mixed = T ν_body` with `T = blkdiag(R, R, I)`. Use these functions to convert, never
//! an ad-hoc sign flip.

use nalgebra::DMatrix;

use crate::kinematics::base_placement;
use crate::model::Model;
use crate::spatial::{axis_angle, rotation_to_quaternion_xyzw, skew, Mat3, Vec3};

/// Base velocity convention.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VelocityConvention {
    Body,
    Mixed,
}

impl VelocityConvention {
    pub fn name(&self) -> &'static str {
        match self {
            VelocityConvention::Body => "body",
            VelocityConvention::Mixed => "mixed",
        }
    }
}

/// Base-rotation `R` of configuration `q`.
pub fn base_rotation(q: &[f64]) -> Mat3 {
    base_placement(q).rotation
}

/// Base part of a velocity (or acceleration, for the linear map) from body to mixed.
/// Works in place on the first six entries.
pub fn base_velocity_body_to_mixed(q: &[f64], v: &mut [f64]) {
    let r = base_rotation(q);
    let lin = r * Vec3::new(v[0], v[1], v[2]);
    let ang = r * Vec3::new(v[3], v[4], v[5]);
    v[..3].copy_from_slice(lin.as_slice());
    v[3..6].copy_from_slice(ang.as_slice());
}

/// Inverse of [`base_velocity_body_to_mixed`].
pub fn base_velocity_mixed_to_body(q: &[f64], v: &mut [f64]) {
    let rt = base_rotation(q).transpose();
    let lin = rt * Vec3::new(v[0], v[1], v[2]);
    let ang = rt * Vec3::new(v[3], v[4], v[5]);
    v[..3].copy_from_slice(lin.as_slice());
    v[3..6].copy_from_slice(ang.as_slice());
}

/// Re-expresses the columns of a matrix that multiplies body velocities (a Jacobian,
/// `A_g`) so that it multiplies mixed ones: `J_mixed = J T⁻¹`.
pub fn jacobian_body_to_mixed(q: &[f64], j: &mut DMatrix<f64>) {
    let r = base_rotation(q);
    for row in 0..j.nrows() {
        for block in [0usize, 3] {
            let x = Vec3::new(j[(row, block)], j[(row, block + 1)], j[(row, block + 2)]);
            // (x Rᵀ)ᵀ = R xᵀ.
            let y = r * x;
            for k in 0..3 {
                j[(row, block + k)] = y[k];
            }
        }
    }
}

/// A mass-like matrix (`M`, rows and columns on velocities) from body to mixed:
/// `M_mixed = T⁻ᵀ M T⁻¹`.
pub fn mass_matrix_body_to_mixed(q: &[f64], m: &mut DMatrix<f64>) {
    jacobian_body_to_mixed(q, m);
    let t = m.transpose();
    m.copy_from(&t);
    jacobian_body_to_mixed(q, m);
}

/// A generalised force on velocities from body to mixed: `f_mixed = T⁻ᵀ f`.
pub fn force_body_to_mixed(q: &[f64], f: &mut [f64]) {
    base_velocity_body_to_mixed(q, f);
}

/// `q ⊕ v dt`: joints advance linearly; the base moves along the screw of its body twist
/// for `dt` (the exponential map of SE(3)), so a constant twist is integrated exactly.
pub fn integrate(model: &Model, q: &[f64], v: &[f64], dt: f64, out: &mut [f64]) {
    assert_eq!(out.len(), model.nq());
    let x = base_placement(q);
    let vl = Vec3::new(v[0], v[1], v[2]) * dt;
    let w = Vec3::new(v[3], v[4], v[5]) * dt;
    let theta = w.norm();
    let (dr, dp) = if theta < 1e-9 {
        (Mat3::identity() + skew(&w), vl + 0.5 * w.cross(&vl))
    } else {
        let axis = w / theta;
        let k = skew(&axis);
        let vmat =
            Mat3::identity() + (1.0 - theta.cos()) / theta * k + (theta - theta.sin()) / theta * (k * k);
        (axis_angle(&axis, theta), vmat * vl)
    };
    let r = x.rotation * dr;
    let p = x.translation + x.rotation * dp;
    out[..3].copy_from_slice(p.as_slice());
    let quat = rotation_to_quaternion_xyzw(&r);
    // Keep the hemisphere of the input quaternion so that q stays continuous.
    let sign = if quat[0] * q[3] + quat[1] * q[4] + quat[2] * q[5] + quat[3] * q[6] < 0.0 {
        -1.0
    } else {
        1.0
    };
    for k in 0..4 {
        out[3 + k] = sign * quat[k];
    }
    for i in 0..model.njoints() {
        out[7 + i] = q[7 + i] + v[6 + i] * dt;
    }
}
