//! Recursive Newton–Euler algorithm: inverse dynamics, bias forces, gravity.

use crate::data::Data;
use crate::kinematics::{base_motion_columns, forward_kinematics, joint_jacobians};
use crate::model::Model;
use crate::spatial::{Force, Motion};

/// `τ = M(q) a + h(q, v)` into `data.tau` (base rows: the wrench on the base, body frame).
pub fn rnea<'a>(
    model: &Model,
    data: &'a mut Data,
    q: &[f64],
    v: &[f64],
    a: &[f64],
) -> &'a nalgebra::DVector<f64> {
    assert_eq!(
        a.len(),
        model.nv(),
        "acceleration needs nv = {} entries",
        model.nv()
    );
    rnea_impl(model, data, q, v, Some(a));
    &data.tau
}

/// Bias forces `h(q, v) = C(q, v) v + g(q)` into `data.nle`.
pub fn nonlinear_effects<'a>(
    model: &Model,
    data: &'a mut Data,
    q: &[f64],
    v: &[f64],
) -> &'a nalgebra::DVector<f64> {
    rnea_impl(model, data, q, v, None);
    data.nle.copy_from(&data.tau);
    &data.nle
}

/// Generalised gravity `g(q)` into `data.gravity_forces` (and `data.tau`).
///
/// RNEA with `ν = ν̇ = 0`: every body then has the base's acceleration `a₀ = (−g, 0)`
/// (Featherstone's trick), and its force `Y a₀ = (m a₀, h × a₀)` needs only the mass and
/// the world first moment `h = m p + R h_body` of its inertia, not the rotated
/// rotational inertia that [`forward_kinematics`] computes: the placements and motion
/// subspaces are the whole kinematics pass.
pub fn generalized_gravity<'a>(model: &Model, data: &'a mut Data, q: &[f64]) -> &'a nalgebra::DVector<f64> {
    joint_jacobians(model, data, q);
    let a0 = -model.gravity;
    for i in 0..model.nbodies() {
        let (y, x) = (&model.inertias[i], &data.omi[i]);
        data.of[i] = Force::new(y.mass * a0, x.act_first_moment(y).cross(&a0));
    }
    force_pass(model, data);
    data.gravity_forces.copy_from(&data.tau);
    &data.gravity_forces
}

/// RNEA in world coordinates, with gravity. `None` accelerations mean zero. The result is
/// in `data.tau`; `data.of[0]` is left holding the total wrench about the world origin.
fn rnea_impl(model: &Model, data: &mut Data, q: &[f64], v: &[f64], a: Option<&[f64]>) {
    assert_eq!(
        q.len(),
        model.nq(),
        "configuration needs nq = {} entries",
        model.nq()
    );
    forward_kinematics(model, data, q);
    rnea_from_kinematics(model, data, v, a);
}

/// [`nonlinear_effects`] on the forward kinematics already in `data` (from
/// [`forward_kinematics`] or [`crate::ccrba`] at the same `q`): a control tick that has
/// run the centroidal CRBA saves a kinematics pass.
pub fn nonlinear_effects_from_kinematics<'a>(
    model: &Model,
    data: &'a mut Data,
    v: &[f64],
) -> &'a nalgebra::DVector<f64> {
    rnea_from_kinematics(model, data, v, None);
    data.nle.copy_from(&data.tau);
    &data.nle
}

/// The velocity, acceleration and force passes of RNEA over the placements, motion
/// subspaces and world inertias in `data`, with gravity.
fn rnea_from_kinematics(model: &Model, data: &mut Data, v: &[f64], a: Option<&[f64]>) {
    assert_eq!(v.len(), model.nv(), "velocity needs nv = {} entries", model.nv());
    let x0 = data.omi[0];
    let cols = base_motion_columns(&x0);
    let mut v0 = Motion::ZERO;
    let mut a0 = Motion::ZERO;
    for (k, c) in cols.iter().enumerate() {
        v0 = v0.add(&c.scale(v[k]));
        if let Some(a) = a {
            a0 = a0.add(&c.scale(a[k]));
        }
    }
    // Gravity enters as an upward acceleration of the base (Featherstone's trick).
    a0.lin -= model.gravity;
    data.ov[0] = v0;
    data.oa[0] = a0;
    let y0 = data.oinertia[0];
    data.of[0] = y0.mul_motion(&a0).add(&v0.cross_force(&y0.mul_motion(&v0)));
    for i in 1..model.nbodies() {
        let p = model.parents[i];
        let qdd = a.map_or(0.0, |a| a[5 + i]);
        let sv = data.s[i].scale(v[5 + i]);
        let vi = data.ov[p].add(&sv);
        let ai = data.oa[p].add(&data.s[i].scale(qdd)).add(&vi.cross_motion(&sv));
        let y = data.oinertia[i];
        data.of[i] = y.mul_motion(&ai).add(&vi.cross_force(&y.mul_motion(&vi)));
        data.ov[i] = vi;
        data.oa[i] = ai;
    }
    force_pass(model, data);
}

/// RNEA's backward pass over the body forces in `data.of`: each joint's torque, each
/// subtree's force carried to its parent, the base's wrench in the base frame, into
/// `data.tau`.
fn force_pass(model: &Model, data: &mut Data) {
    for i in (1..model.nbodies()).rev() {
        data.tau[5 + i] = data.s[i].dot(&data.of[i]);
        let f = data.of[i];
        let p = model.parents[i];
        data.of[p] = data.of[p].add(&f);
    }
    let fb = data.omi[0].act_inv_force(&data.of[0]);
    for k in 0..3 {
        data.tau[k] = fb.lin[k];
        data.tau[k + 3] = fb.ang[k];
    }
}
