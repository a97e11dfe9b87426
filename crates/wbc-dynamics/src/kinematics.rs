//! Forward kinematics: body placements, joint motion subspaces, velocities and the
//! velocity-product accelerations.

use crate::data::Data;
use crate::model::{FrameId, Model};
use crate::spatial::{mat3_mul, quaternion_xyzw_to_rotation, Mat3, Motion, Placement, Vec3};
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

/// World placement of body `i` from its parent's and its joint's coordinate `qi`.
#[inline]
fn body_placement(model: &Model, parent: &Placement, i: usize, qi: f64) -> Placement {
    let xj = &model.joint_placements[i];
    let [c0, c1, c2] = &model.joint_rotation_terms[i];
    match model.joint_kinds[i] {
        JointKind::Revolute { .. } => {
            let (s, c) = crate::sincos::sin_cos(qi);
            let vc = 1.0 - c;
            // The joint's rotation in the parent body, Rodrigues' formula on the
            // precomputed terms (Model::joint_rotation_terms).
            let local = Mat3::from_fn(|r, k| c0[(r, k)] + s * c1[(r, k)] + vc * c2[(r, k)]);
            Placement::new(
                mat3_mul(&parent.rotation, &local),
                parent.transform_point(&xj.translation),
            )
        }
        JointKind::Prismatic { axis } => Placement::new(
            mat3_mul(&parent.rotation, c0),
            parent.transform_point(&(xj.translation + c0 * axis * qi)),
        ),
        JointKind::Fixed => unreachable!("fixed joints are merged at model build"),
    }
}

/// Motion subspace (world frame) of the joint of body `i`, placed at `x`.
#[inline]
fn joint_motion(model: &Model, x: &Placement, i: usize) -> Motion {
    match model.joint_kinds[i] {
        JointKind::Revolute { axis } => {
            let w = x.rotation * axis;
            Motion::new(x.translation.cross(&w), w)
        }
        JointKind::Prismatic { axis } => Motion::new(x.rotation * axis, Vec3::zeros()),
        JointKind::Fixed => unreachable!("fixed joints are merged at model build"),
    }
}

/// Placement and motion subspace of body `i`, not its world inertia.
#[inline]
fn update_body_motion(model: &Model, data: &mut Data, i: usize, qi: f64) {
    let x = body_placement(model, &data.omi[model.parents[i]], i, qi);
    data.s[i] = joint_motion(model, &x, i);
    data.omi[i] = x;
}

/// The lengths every per-body loop indexes up to, checked once so that the compiler can
/// drop the checks of each indexing in the loop (callgrind: 3 % of a placements pass).
#[inline]
fn assert_body_arrays(model: &Model, data: &Data, q: &[f64]) -> usize {
    let nb = model.nbodies();
    assert!(
        data.omi.len() >= nb
            && data.s.len() >= nb
            && data.ov.len() >= nb
            && data.oa_bias.len() >= nb
            && model.joint_placements.len() >= nb
            && model.joint_rotation_terms.len() >= nb
            && model.joint_kinds.len() >= nb
            && model.parents.len() >= nb
            && q.len() >= 6 + nb,
        "Data was not made for this model"
    );
    nb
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

/// Body placements `data.omi` for configuration `q`, nothing else: Pinocchio's
/// `forwardKinematics(q)`, for callers that read placements only (frame placements).
pub fn forward_kinematics_placements(model: &Model, data: &mut Data, q: &[f64]) {
    check_q(model, q);
    let nb = assert_body_arrays(model, data, q);
    data.omi[0] = base_placement(q);
    for i in 1..nb {
        data.omi[i] = body_placement(model, &data.omi[model.parents[i]], i, q[6 + i]);
    }
}

/// Body placements and joint motion subspaces `data.s` (the world-frame joint Jacobian,
/// Pinocchio's `computeJointJacobians(q)`), not the world inertias: what frame Jacobians
/// and the CoM Jacobian read.
pub fn joint_jacobians(model: &Model, data: &mut Data, q: &[f64]) {
    check_q(model, q);
    let nb = assert_body_arrays(model, data, q);
    data.omi[0] = base_placement(q);
    for i in 1..nb {
        update_body_motion(model, data, i, q[6 + i]);
    }
}

/// Body placements, joint motion subspaces (world-frame joint Jacobians) and world
/// inertias for configuration `q`: [`joint_jacobians`], then [`world_inertias`].
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) {
    joint_jacobians(model, data, q);
    world_inertias(model, data);
}

/// Each body's inertia in world axes about the world origin, `data.oinertia`, from the
/// placements in `data`: what the mass matrix, RNEA and the centroidal quantities read.
pub fn world_inertias(model: &Model, data: &mut Data) {
    for i in 0..model.nbodies() {
        data.oinertia[i] = data.omi[i].act_inertia(&model.inertias[i]);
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

/// [`joint_jacobians`] plus body velocities `data.ov` and the accelerations for `ν̇ = 0`
/// without gravity, `data.oa_bias` (from which `J̇ν` terms are read): what frame
/// velocities and `J̇ν` need. Not the world inertias: [`world_inertias`] adds them (the
/// centroidal CRBA and forward dynamics run it).
pub fn forward_kinematics_velocity(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    check_q(model, q);
    check_v(model, v);
    data.omi[0] = base_placement(q);
    let cols = base_motion_columns(&data.omi[0]);
    let mut v0 = Motion::ZERO;
    for (k, c) in cols.iter().enumerate() {
        v0 = v0.add(&c.scale(v[k]));
    }
    data.ov[0] = v0;
    // With body-frame base velocities the world-frame base acceleration is Ad ν̇_b exactly
    // (d/dt Ad = v × Ad, and v × v = 0), so it is zero for ν̇ = 0.
    data.oa_bias[0] = Motion::ZERO;
    let nb = assert_body_arrays(model, data, q);
    assert!(v.len() >= 5 + nb);
    for i in 1..nb {
        update_body_motion(model, data, i, q[6 + i]);
        let p = model.parents[i];
        let sv = data.s[i].scale(v[5 + i]);
        let vi = data.ov[p].add(&sv);
        data.oa_bias[i] = data.oa_bias[p].add(&vi.cross_motion(&sv));
        data.ov[i] = vi;
    }
}
