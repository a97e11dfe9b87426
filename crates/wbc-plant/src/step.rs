//! One integration step of the plant, stage by stage (the scheme is in [`crate::plant`]'s
//! documentation and `docs/plant.md`):
//!
//! 1. [`contact_kinematics`]: mass matrix, bias forces, every contact point's position,
//!    Jacobian and spring force at the current configuration;
//! 2. [`push_forces`] and [`advance_torque_lag`]: the pushes under way as generalised
//!    forces, the actuators' lag;
//! 3. the active-set loop: [`fill_drives`] and [`assemble`] the linear system, [`solve`] it
//!    for `ν⁺`, [`update_active_set`] (contacts released or sliding, PDs clamped) until
//!    nothing changes;
//! 4. [`external_wrenches`] of the step (and, in the tick's last step, the F/T sensors and
//!    the ground truth), then [`integrate_momentum`]: `q⁺ = q ⊕ dt ν⁺` with the base
//!    velocity corrected to the discrete balance of momentum, and [`move_sliding_anchors`].
//!
//! Every stage reads the fixed [`PlantModel`] and writes the [`PlantData`].

use nalgebra::Matrix6;
use wbc_dynamics::configuration::integrate;
use wbc_dynamics::kinematics::base_motion_columns;
use wbc_dynamics::spatial::{Force, Motion, Vec3};
use wbc_dynamics::{ccrba, crba, frame_jacobian, frame_placement, nonlinear_effects};
use wbc_ipc::ControlMode;

use crate::contact::PointStatus;
use crate::data::PlantData;
use crate::model::PlantModel;
use crate::plant::StepError;

/// Advances `data` by one integration step; `last` is the tick's last step (the one the
/// sensors and the ground truth report).
pub(crate) fn substep(model: &PlantModel, data: &mut PlantData, last: bool) -> Result<(), StepError> {
    let time = data.state.sim_ns as f64 * 1e-9;
    contact_kinematics(model, data);
    push_forces(model, data);
    advance_torque_lag(model, data);
    // Which PDs sit on their effort limit is decided afresh by each step's active set.
    data.scratch.saturated.fill(0);

    let mut iterations = 0;
    loop {
        iterations += 1;
        fill_drives(model, data);
        assemble(model, data);
        solve(data, time)?;
        if !update_active_set(model, data) || iterations >= model.contact.max_iterations {
            break;
        }
    }
    joint_torques(model, data);

    let w = external_wrenches(model, data);
    if last {
        measure_ft(model, data, &w.feet)?;
        record_contact_truth(model, data, &w);
    }
    integrate_momentum(model, data, &w.total, time)?;
    move_sliding_anchors(model, data);
    Ok(())
}

/// Mass matrix and bias forces at the current state, and every contact point's position,
/// Jacobian (on its foot's columns) and spring force; points below the floor stick (and
/// anchor where they touched down), the others are free.
fn contact_kinematics(model: &PlantModel, data: &mut PlantData) {
    let m = &model.multibody;
    let d = &mut data.multibody;
    let (q, v) = (&data.state.q, &data.state.v);
    crba(m, d, q);
    nonlinear_effects(m, d, q, v.as_slice());

    let cp = model.contact;
    let jac6 = &mut data.scratch.jac6;
    for (foot, contact) in model.feet.iter().zip(&mut data.contacts) {
        let x = frame_placement(m, d, foot.sole_frame);
        frame_jacobian(m, d, foot.sole_frame, jac6);
        for (local, p) in foot.corners.iter().zip(&mut contact.points) {
            let pos = x.transform_point(local);
            let r = pos - x.translation;
            p.position = pos;
            for (c, &col) in foot.columns.iter().enumerate() {
                let lin = Vec3::new(jac6[(0, col)], jac6[(1, col)], jac6[(2, col)]);
                let ang = Vec3::new(jac6[(3, col)], jac6[(4, col)], jac6[(5, col)]);
                let pj = lin + ang.cross(&r);
                p.jac[(0, c)] = pj.x;
                p.jac[(1, c)] = pj.y;
                p.jac[(2, c)] = pj.z;
            }
            if pos.z < 0.0 {
                let a = *p.anchor.get_or_insert([pos.x, pos.y]);
                p.status = PointStatus::Stick;
                p.f0 = Vec3::new(cp.kt * (a[0] - pos.x), cp.kt * (a[1] - pos.y), -cp.kn * pos.z);
            } else {
                p.anchor = None;
                p.status = PointStatus::Free;
                p.f0 = Vec3::zeros();
            }
            p.force = Vec3::zeros();
        }
    }
}

/// The pushes active during this step, as generalised forces (`Jᵀ w` of each).
fn push_forces(model: &PlantModel, data: &mut PlantData) {
    let m = &model.multibody;
    let s = &mut data.scratch;
    s.tau_push.fill(0.0);
    let t_ns = data.state.sim_ns;
    for push in data.pushes.iter().filter(|p| p.active_at(t_ns)) {
        frame_jacobian(m, &data.multibody, push.frame, &mut s.jac6);
        for col in 0..m.nv() {
            let mut sum = 0.0;
            for r in 0..3 {
                sum += s.jac6[(r, col)] * push.force[r] + s.jac6[(3 + r, col)] * push.torque[r];
            }
            s.tau_push[col] += sum;
        }
    }
}

/// Exact discretisation of the first-order lag τ̇ = (τ_cmd − τ) / T, one update per
/// integration step (torque mode only).
fn advance_torque_lag(model: &PlantModel, data: &mut PlantData) {
    let (dt, lag) = (model.time.dt, model.actuation.lag);
    let alpha = if lag > 0.0 { 1.0 - (-dt / lag).exp() } else { 1.0 };
    let d = &mut data.drives;
    if d.mode == ControlMode::Torque {
        for &j in &model.joints.advertised {
            d.tau_lagged[j] += alpha * (d.tau_cmd[j] - d.tau_lagged[j]);
        }
    }
}

/// Constant and velocity parts `(c, b)` of every joint torque `c − b ν⁺` for the drive
/// state (mode, set points, which PDs are clamped at their effort limit).
fn fill_drives(model: &PlantModel, data: &mut PlantData) {
    let dt = model.time.dt;
    let (d, s, q) = (&data.drives, &mut data.scratch, &data.state.q);
    for (j, jp) in model.joints.joints.iter().enumerate() {
        let (c, b) = match (jp.advertised.is_some(), d.mode) {
            (true, ControlMode::Idle) => (0.0, 0.0),
            (true, ControlMode::Torque) => (d.tau_lagged[j], 0.0),
            // Held joints and position mode: PD to the set point.
            _ if s.saturated[j] != 0 => (f64::from(s.saturated[j]) * jp.effort, 0.0),
            _ => (jp.kp * (d.setpoint[j] - q[7 + j]), jp.kd + dt * jp.kp),
        };
        s.drive_c[j] = c;
        s.drive_b[j] = b;
    }
}

/// Weights `W` (per axis) and force at the current position `f⁰` of a point in the
/// active set; `None` for a point that carries no force.
fn point_law(p: &crate::contact::ContactPoint, wn: f64, wt: f64) -> Option<([f64; 3], Vec3)> {
    match p.status {
        PointStatus::Stick => Some(([wt, wt, wn], p.f0)),
        PointStatus::Slide => Some((
            [0.0, 0.0, wn],
            Vec3::new(p.slide_force[0], p.slide_force[1], p.f0.z),
        )),
        PointStatus::Free | PointStatus::Released => None,
    }
}

/// The step's linear system `(M + dt·Σ Jₖᵀ Wₖ Jₖ + dt·B) ν⁺ = M ν + dt (Sᵀc − h + τ_push + Σ Jₖᵀ fₖ⁰)`
/// for the current active set, into `scratch.a` and `scratch.rhs`.
fn assemble(model: &PlantModel, data: &mut PlantData) {
    let dt = model.time.dt;
    let cp = model.contact;
    let (md, s) = (&data.multibody, &mut data.scratch);
    s.a.copy_from(&md.mass_matrix);
    s.rhs.gemv(1.0, &md.mass_matrix, &data.state.v, 0.0);
    for k in 0..model.multibody.nv() {
        s.rhs[k] += dt * (s.tau_push[k] - md.nle[k]);
    }
    for (j, jp) in model.joints.joints.iter().enumerate() {
        s.a[(6 + j, 6 + j)] += dt * (s.drive_b[j] + jp.damping);
        s.rhs[6 + j] += dt * s.drive_c[j];
    }
    let wn = cp.dn + dt * cp.kn;
    let wt = cp.dt_damp + dt * cp.kt;
    for (foot, contact) in model.feet.iter().zip(&data.contacts) {
        let cols = &foot.columns;
        for p in &contact.points {
            let Some((w, f0)) = point_law(p, wn, wt) else {
                continue;
            };
            for (ca, &ia) in cols.iter().enumerate() {
                s.rhs[ia] += dt * (p.jac[(0, ca)] * f0.x + p.jac[(1, ca)] * f0.y + p.jac[(2, ca)] * f0.z);
                for (cb, &ib) in cols.iter().enumerate() {
                    let sum = w[0] * p.jac[(0, ca)] * p.jac[(0, cb)]
                        + w[1] * p.jac[(1, ca)] * p.jac[(1, cb)]
                        + w[2] * p.jac[(2, ca)] * p.jac[(2, cb)];
                    s.a[(ia, ib)] += dt * sum;
                }
            }
        }
    }
}

/// Solves the assembled system for `ν⁺` (`scratch.vnext`).
fn solve(data: &mut PlantData, time: f64) -> Result<(), StepError> {
    let s = &mut data.scratch;
    if s.chol.factor(&s.a).is_err() {
        return Err(StepError::Diverged {
            time,
            reason: "the step matrix is not positive definite",
        });
    }
    s.vnext.copy_from(&s.rhs);
    s.chol.solve_in_place(&mut s.vnext);
    if s.vnext.iter().any(|x| !x.is_finite()) {
        return Err(StepError::Diverged {
            time,
            reason: "non-finite velocity",
        });
    }
    // No robot moves a joint at 1000 rad/s or its base at 1000 m/s (the iCub's joints
    // stay below 20 rad/s): such a velocity is the integration running away, caught here
    // while the state published last is still near a physical one, not steps later when
    // the step matrix finally fails.
    if s.vnext.iter().any(|x| x.abs() > MAX_SPEED) {
        return Err(StepError::Diverged {
            time,
            reason: "a velocity beyond 1000 (rad/s or m/s)",
        });
    }
    Ok(())
}

/// Largest velocity the integration takes for a physical one, rad/s or m/s.
const MAX_SPEED: f64 = 1e3;

/// The forces of the solve, and what must change for the next one: points whose normal
/// force pulls are released, sticking points outside the friction cone slide on it,
/// sliding points follow the cone; PDs beyond their effort limit are clamped. True when
/// anything changed.
fn update_active_set(model: &PlantModel, data: &mut PlantData) -> bool {
    let dt = model.time.dt;
    let cp = model.contact;
    let wn = cp.dn + dt * cp.kn;
    let wt = cp.dt_damp + dt * cp.kt;
    let vnext = &data.scratch.vnext;
    let mut changed = false;
    for (foot, contact) in model.feet.iter().zip(&mut data.contacts) {
        let cols = &foot.columns;
        for p in &mut contact.points {
            let Some((w, f0)) = point_law(p, wn, wt) else {
                p.force = Vec3::zeros();
                continue;
            };
            let mut vel = Vec3::zeros();
            for (c, &col) in cols.iter().enumerate() {
                let x = vnext[col];
                vel.x += p.jac[(0, c)] * x;
                vel.y += p.jac[(1, c)] * x;
                vel.z += p.jac[(2, c)] * x;
            }
            let f = Vec3::new(f0.x - w[0] * vel.x, f0.y - w[1] * vel.y, f0.z - w[2] * vel.z);
            p.force = f;
            if f.z < 0.0 {
                p.status = PointStatus::Released;
                changed = true;
                continue;
            }
            let ft = (f.x * f.x + f.y * f.y).sqrt();
            let limit = cp.mu * f.z;
            match p.status {
                PointStatus::Stick if ft > limit => {
                    let s = if ft > 0.0 { limit / ft } else { 0.0 };
                    p.slide_force = [f.x * s, f.y * s];
                    p.status = PointStatus::Slide;
                    changed = true;
                }
                PointStatus::Slide => {
                    let old = (p.slide_force[0].powi(2) + p.slide_force[1].powi(2)).sqrt();
                    if (old - limit).abs() > 1e-9 * (1.0 + limit) {
                        let s = if old > 0.0 { limit / old } else { 0.0 };
                        p.slide_force = [p.slide_force[0] * s, p.slide_force[1] * s];
                        changed = true;
                    }
                }
                _ => {}
            }
        }
    }
    let s = &mut data.scratch;
    for (j, jp) in model.joints.joints.iter().enumerate() {
        if s.saturated[j] != 0 || s.drive_b[j] == 0.0 || jp.advertised.is_none() {
            continue;
        }
        let tau = s.drive_c[j] - s.drive_b[j] * s.vnext[6 + j];
        if tau.abs() > jp.effort {
            s.saturated[j] = if tau > 0.0 { 1 } else { -1 };
            changed = true;
        }
    }
    changed
}

/// Joint torques of the solve (`drive_c`/`drive_b` are those of the last solve).
fn joint_torques(model: &PlantModel, data: &mut PlantData) {
    let (s, d) = (&data.scratch, &mut data.drives);
    for (j, jp) in model.joints.joints.iter().enumerate() {
        let tau = s.drive_c[j] - s.drive_b[j] * s.vnext[6 + j];
        d.tau_actuator[j] = tau;
        d.tau_measured[j] = tau - jp.damping * s.vnext[6 + j];
    }
}

/// The external wrenches of a step.
struct StepWrenches {
    /// Contacts and pushes, about the world origin.
    total: Force,
    /// Each foot's contact wrench, about the world origin.
    feet: [Force; 2],
    /// Sum of the pushes under way (forces; torques about each link origin), world axes.
    pushes: [f64; 6],
}

/// External wrenches of the step.
fn external_wrenches(model: &PlantModel, data: &PlantData) -> StepWrenches {
    let mut total = Force::ZERO;
    let mut foot_wrench = [Force::ZERO; 2];
    for (i, contact) in data.contacts.iter().enumerate() {
        for p in &contact.points {
            foot_wrench[i] = foot_wrench[i].add(&Force::new(p.force, p.position.cross(&p.force)));
        }
        total = total.add(&foot_wrench[i]);
    }
    let mut push_total = Force::ZERO;
    let mut push_sum = [0.0; 6];
    let t_ns = data.state.sim_ns;
    for push in data.pushes.iter().filter(|p| p.active_at(t_ns)) {
        let x = frame_placement(&model.multibody, &data.multibody, push.frame).translation;
        push_total = push_total.add(&Force::new(push.force, x.cross(&push.force) + push.torque));
        for r in 0..3 {
            push_sum[r] += push.force[r];
            push_sum[3 + r] += push.torque[r];
        }
    }
    StepWrenches {
        total: total.add(&push_total),
        feet: foot_wrench,
        pushes: push_sum,
    }
}

/// The ground truth of the external wrenches in the tick's last step: each foot's wrench
/// at its sole origin, its active points, the pushes, the deepest penetration.
fn record_contact_truth(model: &PlantModel, data: &mut PlantData, w: &StepWrenches) {
    let truth = &mut data.outputs.truth;
    for (i, (foot, contact)) in model.feet.iter().zip(&data.contacts).enumerate() {
        let x = frame_placement(&model.multibody, &data.multibody, foot.sole_frame);
        let at_sole = w.feet[i].about_point(&x.translation);
        truth.contact_wrench[i] = at_sole.to_vec6().into();
        truth.contact_points_active[i] = contact.active_points();
    }
    truth.external_wrench = w.pushes;
    let mut deepest: f64 = 0.0;
    for contact in &data.contacts {
        for p in &contact.points {
            deepest = deepest.max(-p.position.z);
        }
    }
    truth.max_penetration = deepest;
}

/// F/T wrenches from the Newton–Euler equations of each sensor's child side, with the
/// accelerations of the step just solved (`scratch.vnext` before the momentum
/// correction, so that they are exactly those the contact forces produced); the IMU's
/// specific force from the same accelerations.
fn measure_ft(model: &PlantModel, data: &mut PlantData, foot_wrench: &[Force; 2]) -> Result<(), StepError> {
    let m = &model.multibody;
    let dt = model.time.dt;
    let (md, s, v) = (&data.multibody, &mut data.scratch, &data.state.v);
    let cols = base_motion_columns(&md.omi[0]);
    let mut a0 = Motion::ZERO;
    for (k, c) in cols.iter().enumerate() {
        a0 = a0.add(&c.scale((s.vnext[k] - v[k]) / dt));
    }
    s.body_acc[0] = a0;
    for i in 1..m.nbodies() {
        let p = m.parent(i);
        let qdd = (s.vnext[5 + i] - v[5 + i]) / dt;
        let sv = md.s[i].scale(v[5 + i]);
        s.body_acc[i] = s.body_acc[p]
            .add(&md.s[i].scale(qdd))
            .add(&md.ov[i].cross_motion(&sv));
    }
    let t_ns = data.state.sim_ns;
    for (k, sensor) in model.ft.iter().enumerate() {
        let mut ext = Force::ZERO;
        for (i, foot) in model.feet.iter().enumerate() {
            if sensor.child_side[foot.link] {
                ext = ext.add(&foot_wrench[i]);
            }
        }
        for push in data.pushes.iter().filter(|p| p.active_at(t_ns)) {
            if sensor.child_side[push.link] {
                let x = frame_placement(m, md, push.frame).translation;
                ext = ext.add(&Force::new(push.force, x.cross(&push.force) + push.torque));
            }
        }
        let w = sensor.measure(m, md, &s.body_acc, &ext);
        if w.iter().any(|x| !x.is_finite()) {
            return Err(StepError::Diverged {
                time: t_ns as f64 * 1e-9,
                reason: "non-finite F/T wrench",
            });
        }
        data.outputs.ft_true[k] = w;
    }
    if let Some(imu) = &mut data.imu {
        imu.sample_acceleration(m, md, &s.body_acc);
    }
    Ok(())
}

/// `q⁺ = q ⊕ dt ν⁺`, with the base velocity corrected so that the momentum obeys the
/// discrete Newton–Euler equations under the step's external wrench `total` (about the
/// world origin); then `ν⁺` becomes the state.
fn integrate_momentum(
    model: &PlantModel,
    data: &mut PlantData,
    total: &Force,
    time: f64,
) -> Result<(), StepError> {
    let m = &model.multibody;
    let dt = model.time.dt;
    let (st, s) = (&mut data.state, &mut data.scratch);
    // Momentum the step must end with: gravity acts at the CoM, so about the CoM only
    // the contact and push wrenches turn the robot.
    let mass = m.total_mass();
    let about_com = total.about_point(&st.com);
    let mut target = st.hg;
    for r in 0..3 {
        target[r] += dt * (about_com.lin[r] + mass * m.gravity()[r]);
        target[3 + r] += dt * about_com.ang[r];
    }

    integrate(m, &st.q, s.vnext.as_slice(), dt, &mut s.q_next);
    // Semi-implicit Euler conserves momentum only to O(dt): the momentum matrix at q⁺
    // differs from the one the step used. Restoring the discrete balance of momentum
    // with the base velocity (which moves the whole robot and nothing relative to it)
    // makes free flight conserve angular momentum to round-off.
    let md = &mut data.multibody;
    ccrba(m, md, &s.q_next, s.vnext.as_slice());
    let a_base: Matrix6<f64> = md.ag.fixed_view::<6, 6>(0, 0).into_owned();
    let delta = target - md.hg;
    let Some(dv) = a_base.lu().solve(&delta) else {
        return Err(StepError::Diverged {
            time,
            reason: "singular locked inertia",
        });
    };
    for k in 0..6 {
        s.vnext[k] += dv[k];
    }
    st.hg = target;
    st.com = md.com;

    st.q.copy_from_slice(&s.q_next);
    st.v.copy_from(&s.vnext);
    Ok(())
}

/// Sliding points: move the anchor so that the spring holds the force on the cone.
fn move_sliding_anchors(model: &PlantModel, data: &mut PlantData) {
    let kt = model.contact.kt;
    for (foot, contact) in model.feet.iter().zip(&mut data.contacts) {
        let x = frame_placement(&model.multibody, &data.multibody, foot.sole_frame);
        for (local, p) in foot.corners.iter().zip(&mut contact.points) {
            if p.status == PointStatus::Slide {
                let pos = x.transform_point(local);
                p.anchor = Some([pos.x + p.slide_force[0] / kt, pos.y + p.slide_force[1] / kt]);
            }
        }
    }
}
