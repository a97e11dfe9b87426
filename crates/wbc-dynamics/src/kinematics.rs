//! Forward kinematics: body placements, joint motion subspaces, velocities and the
//! velocity-product accelerations.

use crate::data::Data;
use crate::model::{FrameId, Model};
use crate::spatial::{mat3_mul, quaternion_xyzw_to_rotation, Motion, Placement, Vec3};
use crate::urdf::JointKind;

/// World placement of the floating base from `q = (p, quat xyzw, s)`.
/// The quaternion is taken as given; callers keep it normalised.
#[inline]
pub fn base_placement(q: &[f64]) -> Placement {
    Placement::new(
        quaternion_xyzw_to_rotation([q[3], q[4], q[5], q[6]]),
        Vec3::new(q[0], q[1], q[2]),
    )
}

/// The six world-frame motions produced by unit base velocities in the body convention
/// (`ν_b = e_k`): the columns of `Ad(oM0)`.
#[inline]
pub fn base_motion_columns(omi0: &Placement) -> [Motion; 6] {
    let r = &omi0.rotation;
    let p = &omi0.translation;
    let mut cols = [Motion::ZERO; 6];
    for k in 0..3 {
        let e = r.column(k).into_owned();
        cols[k] = Motion::new(e, Vec3::zeros());
        cols[k + 3] = Motion::new(p.cross(&e), e);
    }
    cols
}

#[inline]
pub(crate) fn update_body(model: &Model, data: &mut Data, i: usize, qi: f64) {
    update_body_motion(model, data, i, qi);
    data.oinertia[i] = data.omi[i].act_inertia(&model.inertias[i]);
}

/// Placement and motion subspace of body `i`, not its world inertia.
#[inline]
fn update_body_motion(model: &Model, data: &mut Data, i: usize, qi: f64) {
    let xj = &model.joint_placements[i];
    let parent = data.omi[model.parents[i]];
    let (x, s) = match model.joint_kinds[i] {
        JointKind::Revolute { axis } => {
            let r = mat3_mul(
                &parent.rotation,
                &mat3_mul(&xj.rotation, &crate::spatial::axis_angle(&axis, qi)),
            );
            let p = parent.transform_point(&xj.translation);
            let w = r * axis;
            (Placement::new(r, p), Motion::new(p.cross(&w), w))
        }
        JointKind::Prismatic { axis } => {
            let r = mat3_mul(&parent.rotation, &xj.rotation);
            let p = parent.transform_point(&(xj.translation + xj.rotation * axis * qi));
            (Placement::new(r, p), Motion::new(r * axis, Vec3::zeros()))
        }
        JointKind::Fixed => unreachable!("fixed joints are merged at model build"),
    };
    data.omi[i] = x;
    data.s[i] = s;
}

fn check_q(model: &Model, q: &[f64]) {
    assert_eq!(
        q.len(),
        model.nq(),
        "configuration has {} entries, the model needs nq = {}",
        q.len(),
        model.nq()
    );
}

fn check_v(model: &Model, v: &[f64]) {
    assert_eq!(
        v.len(),
        model.nv(),
        "velocity has {} entries, the model needs nv = {}",
        v.len(),
        model.nv()
    );
}

/// Body placements, joint motion subspaces (world-frame joint Jacobians) and world
/// inertias for configuration `q`.
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) {
    check_q(model, q);
    data.omi[0] = base_placement(q);
    data.oinertia[0] = data.omi[0].act_inertia(&model.inertias[0]);
    for i in 1..model.nbodies() {
        update_body(model, data, i, q[6 + i]);
    }
}

/// Placements and joint motion subspaces of `frame`'s body and its ancestors only: what
/// [`crate::frame_placement`] and [`crate::frame_jacobian`] of that frame (or of any frame
/// on the same chain) read. Leg odometry needs one sole of a 30-body robot, 7 bodies.
/// Every other body's entries in `data`, and every world inertia, are left as they were.
pub fn forward_kinematics_chain(model: &Model, data: &mut Data, q: &[f64], frame: FrameId) {
    check_q(model, q);
    update_chain(model, data, q, model.frames[frame].body);
}

/// Root first; recursion instead of a list keeps it allocation-free (depth = chain length).
fn update_chain(model: &Model, data: &mut Data, q: &[f64], body: usize) {
    if body == 0 {
        data.omi[0] = base_placement(q);
        return;
    }
    update_chain(model, data, q, model.parents[body]);
    update_body_motion(model, data, body, q[6 + body]);
}

/// [`forward_kinematics`] plus body velocities `data.ov` and the accelerations for
/// `ν̇ = 0` without gravity, `data.oa_bias` (from which `J̇ν` terms are read).
pub fn forward_kinematics_velocity(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    check_q(model, q);
    check_v(model, v);
    data.omi[0] = base_placement(q);
    data.oinertia[0] = data.omi[0].act_inertia(&model.inertias[0]);
    let cols = base_motion_columns(&data.omi[0]);
    let mut v0 = Motion::ZERO;
    for (k, c) in cols.iter().enumerate() {
        v0 = v0.add(&c.scale(v[k]));
    }
    data.ov[0] = v0;
    // With body-frame base velocities the world-frame base acceleration is Ad ν̇_b exactly
    // (d/dt Ad = v × Ad, and v × v = 0), so it is zero for ν̇ = 0.
    data.oa_bias[0] = Motion::ZERO;
    for i in 1..model.nbodies() {
        update_body(model, data, i, q[6 + i]);
        let p = model.parents[i];
        let sv = data.s[i].scale(v[5 + i]);
        let vi = data.ov[p].add(&sv);
        data.oa_bias[i] = data.oa_bias[p].add(&vi.cross_motion(&sv));
        data.ov[i] = vi;
    }
}
