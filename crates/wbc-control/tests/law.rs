//! The law's equations on random states of the controlled (reduced) iCub.

mod common;

use nalgebra::{DMatrix, DVector, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wbc_control::config::*;
use wbc_control::{law, Controller, Inputs};
use wbc_dynamics::Data;

/// A config whose contact checks accept anything, so that random (not physically standing)
/// states exercise the algebra of the hierarchy: the unconstrained weighted minimum norm
/// (the QP's answer whenever that is inside the cones).
fn permissive() -> ControlConfig {
    let mut cfg = ControlConfig::default();
    cfg.distribution.solver = DistributionSolver::Pseudoinverse;
    cfg.distribution.min_normal_force = f64::NEG_INFINITY;
    cfg.distribution.sole_x = [-1e9, 1e9];
    cfg.distribution.sole_y = [-1e9, 1e9];
    cfg
}

fn random_joints(ctrl: &Controller, rng: &mut ChaCha8Rng, spread: f64) -> (Vec<f64>, Vec<f64>) {
    let model = ctrl.model();
    let base = common::standing_posture(model);
    let s = (0..model.njoints())
        .map(|i| {
            let l = model.joint_limits(i);
            (base[i] + rng.random_range(-spread..spread)).clamp(l.lower, l.upper)
        })
        .collect();
    let ds = (0..model.njoints())
        .map(|_| rng.random_range(-0.5..0.5))
        .collect();
    (s, ds)
}

/// The law's inputs at `time` for joints at `s`, `ds`, zero measured torques, the left
/// foot's F/T reading `ft_left` and nothing on the right.
fn inputs<'a>(time: f64, s: &'a [f64], ds: &'a [f64], zeros: &'a [f64], ft_left: [f64; 6]) -> Inputs<'a> {
    Inputs {
        time,
        joint_positions: s,
        joint_velocities: ds,
        joint_torques: zeros,
        ft_left,
        ft_right: [0.0; 6],
        imu: None,
    }
}

fn run_tick(ctrl: &mut Controller, s: &[f64], ds: &[f64]) -> wbc_control::Outputs {
    let zeros = vec![0.0; s.len()];
    let mk = |time| inputs(time, s, ds, &zeros, [0.0; 6]);
    ctrl.start(&mk(0.0)).unwrap();
    ctrl.update(&mk(0.001)).unwrap().clone()
}

#[test]
fn torques_realise_the_desired_wrenches_in_the_constrained_dynamics() {
    let mut ctrl = Controller::new(common::reduced_icub(), permissive()).unwrap();
    let mut data = Data::new(ctrl.model());
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..20 {
        let (s, ds) = random_joints(&ctrl, &mut rng, 0.3);
        let out = run_tick(&mut ctrl, &s, &ds);
        let (_, f) = common::constrained_dynamics(&ctrl, &mut data, &out.tau_law);
        let f_star = DVector::from_iterator(12, out.wrench_ref.iter().flat_map(|w| w.iter().copied()));
        let err = (&f - &f_star).norm() / f_star.norm();
        assert!(err <= 1e-8, "f differs from f* by {err:e} (relative)");
    }
}

#[test]
fn null_space_projector_is_a_projector_orthogonal_to_the_force_task() {
    let mut ctrl = Controller::new(common::reduced_icub(), permissive()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..10 {
        let (s, ds) = random_joints(&ctrl, &mut rng, 0.3);
        run_tick(&mut ctrl, &s, &ds);
        let n = ctrl.model().njoints();
        let (np, lam) = (ctrl.null_space_projector(), ctrl.force_task_matrix());
        let np = DMatrix::from_fn(n, n, |r, c| np[(r, c)]);
        let lam = DMatrix::from_fn(12, n, |r, c| lam[(r, c)]);
        assert!((&np * &np - &np).norm() <= 1e-9 * np.norm());
        assert!((&np - np.transpose()).norm() <= 1e-12 * np.norm());
        assert!((&lam * &np).norm() <= 1e-9 * lam.norm());
        // Rank n − 12: the trace of a projector is its rank.
        assert!(
            (np.trace() - (n as f64 - 12.0)).abs() < 1e-6,
            "trace {}",
            np.trace()
        );
    }
}

/// `N_Λ SᵀM⁻¹S` at the controller's last state: how a joint-acceleration error shows in
/// the torque changes the null space of the force task allows. At the posture task's
/// optimum it maps the (weighted) posture error to zero; the tests compare its image with
/// its norm times the error's.
fn null_space_reach(ctrl: &Controller, data: &mut Data) -> DMatrix<f64> {
    let model = ctrl.model();
    let n = model.njoints();
    let (q, _) = ctrl.state();
    wbc_dynamics::crba(model, data, q);
    let m_inv = data.mass_matrix.clone().try_inverse().unwrap();
    let g = m_inv.view((6, 6), (n, n)).into_owned();
    let np = ctrl.null_space_projector();
    let np = DMatrix::from_fn(n, n, |r, c| np[(r, c)]);
    &np * &g
}

/// The posture task (7) is the best the null space allows: a torque change `N_Λ δ` leaves
/// the contact wrenches alone and changes the joint accelerations by `SᵀM⁻¹S N_Λ δ`, so at
/// the optimum the posture error `s̈ − s̈*` has no component the null space can reach:
/// `N_Λ SᵀM⁻¹S (s̈ − s̈*) = 0`. Undamped here, so that the optimum is exact (with the
/// default 1e-10 damping the gradient is that damping times `τ₀`).
///
/// Run twice: with one posture gain pair for every joint, and with per-joint gains on the
/// sagittal joints (`gains.posture_joint_gains`), the reference then computed with each
/// joint's own pair; were the law to use the common pair, its optimum would miss it.
#[test]
fn the_posture_task_is_optimal_in_the_null_space() {
    for joint_gains in [false, true] {
        posture_task_is_optimal(joint_gains);
    }
}

#[test]
fn posture_gains_for_a_joint_the_model_lacks_are_refused_naming_the_key() {
    let mut cfg = permissive();
    cfg.gains
        .posture_joint_gains
        .insert("l_hip_pich".into(), [100.0, 20.0]);
    let text = match Controller::new(common::reduced_icub(), cfg) {
        Ok(_) => panic!("a posture gain for a joint the model lacks was accepted"),
        Err(e) => e.to_string(),
    };
    assert!(
        text.contains("control.gains.posture_joint_gains") && text.contains("`l_hip_pich`"),
        "{text}"
    );
}

fn posture_task_is_optimal(joint_gains: bool) {
    let mut cfg = permissive();
    cfg.regularisation.posture_task = 0.0;
    if joint_gains {
        for name in ["l_hip_pitch", "r_knee", "torso_pitch"] {
            cfg.gains.posture_joint_gains.insert(name.into(), [400.0, 40.0]);
        }
        cfg.gains
            .posture_joint_gains
            .insert("l_ankle_roll".into(), [5.0, 2.0]);
    }
    let mut ctrl = Controller::new(common::reduced_icub(), cfg).unwrap();
    let mut data = Data::new(ctrl.model());
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let gains = law::posture_gains(&ctrl.config().gains, ctrl.model()).unwrap();
    if joint_gains {
        let i = ctrl.model().joint_index("r_knee").unwrap();
        assert_eq!(gains[i], [400.0, 40.0]);
        let j = ctrl.model().joint_index("r_ankle_roll").unwrap();
        let g = &ctrl.config().gains;
        assert_eq!(gains[j], [g.posture_stiffness, g.posture_damping]);
    }
    for _ in 0..10 {
        let (s, ds) = random_joints(&ctrl, &mut rng, 0.3);
        let out = run_tick(&mut ctrl, &s, &ds);
        let n = s.len();
        // run_tick starts at s, so the posture reference is s itself.
        let mut acc_ref = vec![0.0; n];
        law::posture_reference(&gains, &s, &ds, &s, &mut acc_ref);
        let (nu_dot, _) = common::constrained_dynamics(&ctrl, &mut data, &out.tau_law);
        let e = DVector::from_fn(n, |i, _| nu_dot[6 + i] - acc_ref[i]);
        let reach = null_space_reach(&ctrl, &mut data);
        let gradient = &reach * &e;
        let scale = reach.norm() * e.norm();
        assert!(
            gradient.norm() <= 1e-9 * scale,
            "posture gradient {:e} (scale {scale:e})",
            gradient.norm()
        );
        // And the task is not trivially met: the null space cannot cancel the error.
        assert!(e.norm() > 1e-6, "posture error {:e}", e.norm());
    }
}

/// `A f* + f_g` assembled independently of the law from the sole frames of `q`.
fn achieved_momentum_rate(ctrl: &Controller, out: &wbc_control::Outputs) -> Vector6<f64> {
    let mass = ctrl.model().total_mass();
    let mut hdot = law::gravity_wrench(mass, &ctrl.model().gravity());
    let (q, _) = ctrl.state();
    let mut d = Data::new(ctrl.model());
    wbc_dynamics::forward_kinematics(ctrl.model(), &mut d, q);
    for (foot, name) in ["l_sole", "r_sole"].iter().enumerate() {
        let id = ctrl.model().frame_id(name).unwrap();
        let p = wbc_dynamics::frame_placement(ctrl.model(), &d, id).translation;
        let f = out.wrench_ref[foot];
        let force = f.fixed_rows::<3>(0).into_owned();
        let moment = f.fixed_rows::<3>(3) + (p - out.com).cross(&force);
        hdot += Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z);
    }
    hdot
}

#[test]
fn desired_wrenches_produce_the_desired_momentum_rate() {
    let mut ctrl = Controller::new(common::reduced_icub(), permissive()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..10 {
        let (s, ds) = random_joints(&ctrl, &mut rng, 0.3);
        let out = run_tick(&mut ctrl, &s, &ds);
        let hdot = achieved_momentum_rate(&ctrl, &out);
        assert!((hdot - out.momentum_rate_ref).norm() <= 1e-9 * out.momentum_rate_ref.norm().max(1.0));
    }
}

/// The QP's `f*` realises `Ḣ*` exactly while it is feasible and `Ḣ* + residual` always,
/// inside the cones, on random states near standing.
#[test]
fn the_qp_meets_the_momentum_rate_exactly_while_feasible() {
    let mut cfg = ControlConfig::default();
    cfg.distribution.max_saturation_s = 1.0;
    let mut ctrl = Controller::new(common::reduced_icub(), cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let (mut feasible, mut infeasible) = (0, 0);
    for k in 0..40 {
        let spread = if k % 2 == 0 { 0.02 } else { 0.3 };
        let (s, mut ds) = random_joints(&ctrl, &mut rng, spread);
        ds.iter_mut().for_each(|v| *v *= spread);
        let out = run_tick(&mut ctrl, &s, &ds);
        let hdot = achieved_momentum_rate(&ctrl, &out);
        let scale = out.momentum_rate_ref.norm().max(1.0);
        assert!((hdot - out.momentum_rate_ref - out.momentum_rate_residual).norm() <= 1e-9 * scale);
        if out.distribution.infeasible {
            infeasible += 1;
            assert!(out.momentum_rate_residual.norm() > 1e-6);
        } else {
            feasible += 1;
            assert!(out.momentum_rate_residual.norm() <= 1e-9 * scale);
        }
        // Every foot pushes at least the floor, its CoP inside the sole.
        let limits = &ctrl.config().distribution;
        for foot in 0..2 {
            let (fz, cop) = law::center_of_pressure(&out.wrench_ref[foot], &sole(&ctrl, foot));
            assert!(fz >= limits.min_normal_force - 1e-9, "f_z {fz}");
            let r = limits.support_rectangle(foot);
            assert!(
                cop[0] >= r.x[0] - 1e-9 && cop[0] <= r.x[1] + 1e-9,
                "foot {foot} CoP {cop:?}"
            );
            assert!(
                cop[1] >= r.y[0] - 1e-9 && cop[1] <= r.y[1] + 1e-9,
                "foot {foot} CoP {cop:?}"
            );
        }
    }
    assert!(
        feasible >= 10 && infeasible >= 5,
        "{feasible} feasible, {infeasible} infeasible"
    );
}

fn sole(ctrl: &Controller, foot: usize) -> wbc_dynamics::spatial::Placement {
    let (q, _) = ctrl.state();
    let mut d = Data::new(ctrl.model());
    wbc_dynamics::forward_kinematics(ctrl.model(), &mut d, q);
    let id = ctrl.model().frame_id(["l_sole", "r_sole"][foot]).unwrap();
    wbc_dynamics::frame_placement(ctrl.model(), &d, id)
}

#[test]
fn at_rest_on_its_reference_the_robot_is_held_statically() {
    let mut ctrl = Controller::new(common::reduced_icub(), ControlConfig::default()).unwrap();
    let mut data = Data::new(ctrl.model());
    let s = common::standing_posture(ctrl.model());
    let ds = vec![0.0; s.len()];
    let out = run_tick(&mut ctrl, &s, &ds);
    let weight = ctrl.model().total_mass() * 9.81;
    let fz = out.wrench_ref[0][2] + out.wrench_ref[1][2];
    assert!((fz - weight).abs() <= 1e-9 * weight, "{fz} vs {weight}");
    // The symmetric posture shares the weight about equally.
    assert!((out.wrench_ref[0][2] - out.wrench_ref[1][2]).abs() < 0.05 * weight);
    let (acc, f) = common::constrained_dynamics(&ctrl, &mut data, &out.tau_law);
    assert!((f[2] + f[8] - weight).abs() <= 1e-6 * weight);
    assert!(acc.norm() < 1e-6, "the robot accelerates: ‖ν̇‖ = {}", acc.norm());
}

#[test]
fn a_momentum_rate_that_needs_a_pull_is_met_as_closely_as_possible_then_is_a_fault() {
    // Ask for a huge downward CoM acceleration: the feet would have to pull the robot down.
    let mut cfg = ControlConfig::default();
    cfg.gains.com_stiffness = [400.0, 400.0, 1e6];
    let mut ctrl = Controller::new(common::reduced_icub(), cfg).unwrap();
    let mut s = common::standing_posture(ctrl.model());
    let n = s.len();
    let zeros = vec![0.0; n];
    ctrl.start(&inputs(0.0, &s, &zeros, &zeros, [0.0; 6])).unwrap();
    // Stretching the knees raises the CoM; with the huge stiffness pulling it back down
    // asks for f_z < 0.
    for name in ["l_knee", "r_knee"] {
        s[ctrl.model().joint_index(name).unwrap()] += 0.1;
    }
    let out = ctrl
        .update(&inputs(0.001, &s, &zeros, &zeros, [0.0; 6]))
        .unwrap()
        .clone();
    let floor = ctrl.config().distribution.min_normal_force;
    assert!(out.distribution.infeasible);
    // The least vertical force the feet can give: both at the floor.
    assert_eq!(out.distribution.at_floor, [true, true]);
    for foot in 0..2 {
        let (fz, _) = law::center_of_pressure(&out.wrench_ref[foot], &sole(&ctrl, foot));
        assert!((fz - floor).abs() < 1e-6, "foot {foot}: f_z {fz}");
    }
    assert!(
        out.momentum_rate_residual[2] > 1000.0,
        "{:?}",
        out.momentum_rate_residual
    );
    // Infeasible for longer than distribution.max_saturation_s: a fault.
    let max = ctrl.config().distribution.max_saturation_s;
    let mut k = 2;
    let err = loop {
        match ctrl.update(&inputs(k as f64 * 1e-3, &s, &zeros, &zeros, [0.0; 6])) {
            Ok(o) => assert!(o.distribution.infeasible),
            Err(e) => break e,
        }
        k += 1;
        assert!((k as f64) * 1e-3 < max + 0.1, "no fault after {k} ticks");
    };
    assert!(
        matches!(err, wbc_control::ControlFault::MomentumRateInfeasible { seconds } if seconds > max),
        "{err}"
    );
    assert!((k as f64 * 1e-3) > max, "fault after {k} ticks");
    // NaN input is rejected before any computation.
    let mut bad = s.clone();
    bad[3] = f64::NAN;
    let err = ctrl
        .update(&inputs(0.002, &bad, &zeros, &zeros, [0.0; 6]))
        .unwrap_err();
    assert_eq!(
        err,
        wbc_control::ControlFault::NonFiniteInput {
            field: "joint_positions",
            index: 3
        }
    );
}

use wbc_control::{ContactDistribution, ContactViolation};

/// Feet 14 cm apart, flat, the CoM between them; `Ḣ*` leaning hard to the right.
fn two_feet() -> (
    [nalgebra::Matrix6<f64>; 2],
    [wbc_dynamics::spatial::Placement; 2],
    Vector6<f64>,
) {
    use wbc_dynamics::spatial::Placement;
    let left = Placement::new(
        nalgebra::Matrix3::identity(),
        nalgebra::Vector3::new(0.0, 0.07, 0.0),
    );
    let right = Placement::new(
        nalgebra::Matrix3::identity(),
        nalgebra::Vector3::new(0.0, -0.07, 0.0),
    );
    let com = nalgebra::Vector3::new(0.01, -0.02, 0.5);
    let a = law::wrench_map(&left.translation, &right.translation, &com);
    let fg = law::gravity_wrench(33.0, &nalgebra::Vector3::new(0.0, 0.0, -9.81));
    ([a[0], a[1]], [left, right], fg)
}

/// The limits less a nanonewton of floor and a nanometre of sole: the QP's rows hold to
/// rounding.
fn rounding(limits: &Distribution) -> Distribution {
    Distribution {
        min_normal_force: limits.min_normal_force - 1e-9,
        sole_x: [limits.sole_x[0] - 1e-9, limits.sole_x[1] + 1e-9],
        sole_y: [limits.sole_y[0] - 1e-9, limits.sole_y[1] + 1e-9],
        ..limits.clone()
    }
}

#[test]
fn a_foot_the_pseudoinverse_would_pull_on_keeps_its_floor_and_the_rate_is_met() {
    let (a, soles, fg) = two_feet();
    let limits = ControlConfig::default().distribution;
    // A rate of angular momentum that the weighted minimum norm can only meet by pulling
    // on the left foot, but that the right foot can realise inside its cone.
    let hdot = Vector6::new(0.0, 0.0, 0.0, -22.0, 0.0, 0.0);
    let f = law::distribute_wrenches(&a, limits.moment_weight, &hdot, &fg).unwrap();
    let (verdict, _) = law::check_contact_wrenches(&f, &soles, &limits);
    assert!(
        matches!(verdict, Err(ContactViolation::NormalForce { foot: 0, .. })),
        "{verdict:?}"
    );
    let mut qp = ContactDistribution::new(&limits);
    let st = *qp.solve(&a, &soles, &hdot, &fg).unwrap();
    assert!(!st.infeasible);
    assert_eq!(st.at_floor, [true, false]);
    assert_eq!(
        law::check_contact_wrenches(&st.wrenches, &soles, &rounding(&limits)).0,
        Ok(())
    );
    assert!((st.wrenches[0][2] - limits.min_normal_force).abs() < 1e-9);
    // The momentum rate is met exactly: A f + f_g = Ḣ*.
    let achieved = a[0] * st.wrenches[0] + a[1] * st.wrenches[1] + fg;
    assert!((achieved - hdot).norm() < 1e-9, "{achieved:?}");
    assert!(st.residual.norm() < 1e-9);
}

#[test]
fn a_momentum_rate_beyond_the_soles_leaves_a_residual_no_larger_than_the_old_saturation() {
    let (a, soles, fg) = two_feet();
    let limits = ControlConfig::default().distribution;
    // Far more roll than the right sole's edge allows.
    let hdot = Vector6::new(0.0, 0.0, 0.0, -60.0, 0.0, 0.0);
    let mut qp = ContactDistribution::new(&limits);
    let st = *qp.solve(&a, &soles, &hdot, &fg).unwrap();
    assert!(st.infeasible);
    assert!(st.cop_at_edge[1], "{st:?}");
    assert_eq!(
        law::check_contact_wrenches(&st.wrenches, &soles, &rounding(&limits)).0,
        Ok(())
    );
    // What the seed's heuristics did (the left foot at the floor, the right carrying the
    // rest with its CoP moved onto the edge) is feasible; the QP's residual is no larger
    // in its norm.
    let floor = limits.min_normal_force;
    let left = Vector6::new(0.0, 0.0, floor, 0.0, 0.0, 0.0);
    let b = hdot - fg - a[0] * left;
    let force = b.fixed_rows::<3>(0).into_owned();
    let mut moment = b.fixed_rows::<3>(3) - a[1].fixed_view::<3, 3>(3, 0) * force;
    let (x, y) = (-moment.y / force.z, moment.x / force.z);
    let r = limits.support_rectangle(1);
    assert!(y < r.y[0], "the example's CoP is inside the sole: {y}");
    moment.x = y.clamp(r.y[0], r.y[1]) * force.z;
    moment.y = -x.clamp(limits.sole_x[0], limits.sole_x[1]) * force.z;
    let right = Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z);
    let rho = limits.residual_angular_weight;
    let norm = |r: Vector6<f64>| {
        (r.fixed_rows::<3>(0).norm_squared() + rho * r.fixed_rows::<3>(3).norm_squared()).sqrt()
    };
    let heuristic = a[0] * left + a[1] * right + fg - hdot;
    assert!(
        norm(st.residual) <= norm(heuristic) + 1e-9,
        "{} vs {}",
        norm(st.residual),
        norm(heuristic)
    );
    assert!(norm(st.residual) > 0.0);
}

/// The law on the left foot alone, the right one swinging: a plan whose first step begins
/// at once with zero-length shift and unloading, and which counts the right foot (its F/T
/// reading zero: only the foot's own weight) as unloaded.
fn one_foot() -> ControlConfig {
    let mut cfg = ControlConfig {
        sequence: wbc_control::SequenceConfig {
            steps: vec![wbc_control::sequence::Step {
                stance: Support::Left,
                hold_s: 100.0,
            }],
            start_s: 0.0,
            shift_s: 0.0,
            unload_s: 0.0,
            unloaded_force: 50.0,
            touchdown_force: 1e4,
            com_inset: 0.0,
            ..Default::default()
        },
        ..ControlConfig::default()
    };
    cfg.gains.posture_weights = [("torso_roll".to_string(), 10.0), ("l_knee".to_string(), 0.2)]
        .into_iter()
        .collect();
    cfg
}

/// Two ticks: the start, then one in single support on the left foot (with a swing
/// reference the foot is already off, so that `a*` has a PD part).
fn one_foot_tick(ctrl: &mut Controller, s: &[f64], ds: &[f64]) -> wbc_control::Outputs {
    let zeros = vec![0.0; s.len()];
    let mk = |time| inputs(time, s, ds, &zeros, [0.0, 0.0, 300.0, 0.0, 0.0, 0.0]);
    ctrl.start(&mk(0.0)).unwrap();
    ctrl.update(&mk(0.001)).unwrap();
    ctrl.update(&mk(0.3)).unwrap().clone()
}

#[test]
fn on_one_foot_the_torques_realise_its_wrench_and_the_swing_foot_s_acceleration() {
    let mut ctrl = Controller::new(common::reduced_icub(), one_foot()).unwrap();
    let mut data = Data::new(ctrl.model());
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for case in 0..20 {
        let (s, ds) = random_joints(&ctrl, &mut rng, 0.2);
        let out = one_foot_tick(&mut ctrl, &s, &ds);
        assert_eq!(out.contact.phase, wbc_control::Phase::Lift, "case {case}");
        assert_eq!(out.contact.in_contact, [true, false]);
        assert_eq!(out.wrench_ref[1], Vector6::zeros());
        assert_eq!(ctrl.force_task_matrix().nrows(), 12);
        let (nu_dot, f) = common::constrained_dynamics_with(&ctrl, &mut data, &out.tau_law, [true, false]);
        let f_star = out.wrench_ref[0];
        let err = (Vector6::from_column_slice(f.as_slice()) - f_star).norm() / f_star.norm();
        assert!(
            err <= 1e-8,
            "case {case}: f differs from f* by {err:e} (relative)"
        );
        // The swing foot accelerates as its task asks: J ν̇ + J̇ν = a*.
        let (jac, jdv) = ctrl.contact_jacobians();
        let acc = &jac[1] * &nu_dot + DVector::from_column_slice(jdv[1].as_slice());
        let a = out.swing_acceleration;
        assert!(a.norm() > 1e-3, "case {case}: a trivial swing task");
        let err = (Vector6::from_column_slice(acc.as_slice()) - a).norm() / a.norm();
        assert!(
            err <= 1e-8,
            "case {case}: swing acceleration off by {err:e} (relative)"
        );
    }
}

#[test]
fn on_one_foot_the_weighted_posture_task_is_optimal_in_the_null_space() {
    let cfg = one_foot();
    let mut ctrl = Controller::new(common::reduced_icub(), cfg.clone()).unwrap();
    let mut data = Data::new(ctrl.model());
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let model = ctrl.model().clone();
    let n = model.njoints();
    let w = DVector::from_fn(n, |i, _| {
        cfg.gains
            .posture_weights
            .get(&model.joint_names()[i])
            .copied()
            .unwrap_or(1.0)
    });
    let gains = law::posture_gains(&cfg.gains, &model).unwrap();
    for case in 0..10 {
        let (s, ds) = random_joints(&ctrl, &mut rng, 0.2);
        let out = one_foot_tick(&mut ctrl, &s, &ds);
        let mut acc_ref = vec![0.0; n];
        law::posture_reference(&gains, &s, &ds, &s, &mut acc_ref);
        let (nu_dot, _) = common::constrained_dynamics_with(&ctrl, &mut data, &out.tau_law, [true, false]);
        // The weighted error's gradient along the null space of both feet's rows vanishes.
        let e = DVector::from_fn(n, |i, _| w[i] * (nu_dot[6 + i] - acc_ref[i]));
        let reach = null_space_reach(&ctrl, &mut data);
        let gradient = &reach * &e;
        let scale = reach.norm() * e.norm();
        assert!(
            gradient.norm() <= 1e-9 * scale,
            "case {case}: gradient {:e} (scale {scale:e})",
            gradient.norm()
        );
        assert!(e.norm() > 1e-6);
        // Unweighted, the same torques would not be optimal: the weights matter.
        let e1 = DVector::from_fn(n, |i, _| nu_dot[6 + i] - acc_ref[i]);
        assert!((&reach * &e1).norm() > 1e-6 * scale, "case {case}");
    }
}

/// (18): the state predicted over the command delay. At rest nothing moves, so the
/// prediction changes nothing; moving, the law's kinematics are those of `q ⊕ h ν` with
/// `h = delay + dt/2`, while the outputs' CoM and reference stay at the state's time.
#[test]
fn the_prediction_over_the_command_delay_moves_the_state_not_the_outputs() {
    let reduced = common::reduced_icub();
    let s = common::standing_posture(&reduced);
    let zeros = vec![0.0; s.len()];
    let tick_with = |cfg: &ControlConfig, delay: f64, ds: &[f64], t: f64| {
        let mut ctrl = Controller::new(common::reduced_icub(), cfg.clone()).unwrap();
        ctrl.set_command_delay(delay);
        ctrl.start(&inputs(0.0, &s, ds, &zeros, [0.0; 6])).unwrap();
        let out = ctrl.update(&inputs(t, &s, ds, &zeros, [0.0; 6])).unwrap().clone();
        (out, ctrl.state().0.to_vec(), ctrl.state().1.to_vec())
    };
    // At rest, with the CoM reference held: the same torques.
    let rest = vec![0.0; s.len()];
    let hold = ControlConfig::default();
    let (a, _, _) = tick_with(&hold, 0.0, &rest, 0.01);
    let (b, _, _) = tick_with(&hold, 0.005, &rest, 0.01);
    let d = a
        .tau_law
        .iter()
        .zip(&b.tau_law)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(d < 1e-9, "at rest the prediction changed a torque by {d:e} N·m");

    // Moving: the configuration is advanced by h ν (joints exactly), and the CoM reported
    // is the state's to O(h²).
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    let ds: Vec<f64> = (0..s.len()).map(|_| rng.random_range(-0.3..0.3)).collect();
    let sway = common::seed_sway();
    let tick = |delay: f64, ds: &[f64], t: f64| tick_with(&sway, delay, ds, t);
    let (dt, delay) = (0.01, 0.005);
    let h = delay + 0.5 * dt;
    let (plain, q0, _) = tick(0.0, &ds, dt);
    let (pred, q1, v1) = tick(delay, &ds, dt);
    for i in 0..s.len() {
        let expected = q0[7 + i] + h * v1[6 + i];
        assert!(
            (q1[7 + i] - expected).abs() < 1e-12,
            "joint {i}: {} against {expected}",
            q1[7 + i]
        );
    }
    let dx = (pred.com - plain.com).norm();
    assert!(dx < 5e-5, "the reported CoM moved {dx:e} m with the prediction");
    assert!(
        (pred.com_ref - plain.com_ref).norm() < 1e-12,
        "the reported reference moved"
    );
    // ... but the law acted on another state: its torques differ.
    let d = plain
        .tau_law
        .iter()
        .zip(&pred.tau_law)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(d > 1e-6, "the prediction changed nothing ({d:e} N·m)");
}

/// The base orientation feedback's error is `sin θ · k` for a rotation `exp(θ k̂)` away from
/// the reference (world axes), whatever the reference, on random rotations; and its
/// reference turns the take-over orientation by the feet's mean yaw, tilting nothing.
#[test]
fn the_orientation_error_and_the_heading_reference_are_what_they_say() {
    use nalgebra::{Rotation3, Unit, Vector3};
    use wbc_dynamics::spatial::{axis_angle, Placement};
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let unit = |rng: &mut ChaCha8Rng| {
        Unit::new_normalize(Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ))
    };
    for _ in 0..1000 {
        let r_ref = *Rotation3::from_axis_angle(&unit(&mut rng), rng.random_range(-3.0..3.0)).matrix();
        let k = unit(&mut rng);
        let theta = rng.random_range(-3.1..3.1);
        let r = axis_angle(&k, theta) * r_ref;
        let e = law::orientation_error(&r, &r_ref);
        assert!((e - k.into_inner() * theta.sin()).norm() < 1e-12, "θ {theta}");
    }
    // Heading: soles yawed by ψ_l and ψ_r (each foot tilted too, which must not count)
    // turn the base's reference by their mean about the vertical.
    for _ in 0..200 {
        let r0 = *Rotation3::from_axis_angle(&unit(&mut rng), rng.random_range(-3.0..3.0)).matrix();
        let soles0 =
            [0, 1].map(|_| *Rotation3::from_euler_angles(0.0, 0.0, rng.random_range(-3.0..3.0)).matrix());
        let (psi_l, psi_r) = (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        let soles = [psi_l, psi_r].map(|psi| *Rotation3::from_euler_angles(0.0, 0.0, psi).matrix());
        let soles = [0, 1].map(|f| Placement::new(soles[f] * soles0[f], Vector3::zeros()));
        let r_ref = law::heading_reference(&r0, &soles, &soles0);
        let expected = Rotation3::from_euler_angles(0.0, 0.0, 0.5 * (psi_l + psi_r)).matrix() * r0;
        assert!((r_ref - expected).abs().max() < 1e-12);
    }
}
