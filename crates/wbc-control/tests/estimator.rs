//! The base estimator on synthetic states: a robot placed with `wbc_dynamics`, its soles'
//! and its IMU's placements computed from the model, the estimate compared with the pose
//! the robot was placed at.

mod common;

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use wbc_control::estimator::{yaw_alignment, Estimator, EstimatorConfig, ImuSample};
use wbc_dynamics::spatial::{
    axis_angle, quaternion_xyzw_to_rotation, rotation_to_quaternion_xyzw, Placement,
};
use wbc_dynamics::*;

struct Robot {
    model: Model,
    data: Data,
    soles: [FrameId; 2],
    imu: FrameId,
    s: Vec<f64>,
}

impl Robot {
    fn standing() -> Self {
        let model = common::reduced_icub();
        let soles = [
            model.frame_id("l_sole").unwrap(),
            model.frame_id("r_sole").unwrap(),
        ];
        let imu = model.frame_id("head_imu_0").unwrap();
        let s = common::standing_posture(&model);
        Self {
            data: Data::new(&model),
            model,
            soles,
            imu,
            s,
        }
    }

    /// `q` with the base placed so that the left sole is at `left_sole`.
    fn placed(&mut self, left_sole: &Placement) -> Vec<f64> {
        let mut q = self.model.neutral();
        q[7..].copy_from_slice(&self.s);
        forward_kinematics(&self.model, &mut self.data, &q);
        let base = left_sole.compose(&frame_placement(&self.model, &self.data, self.soles[0]).inverse());
        q[..3].copy_from_slice(base.translation.as_slice());
        q[3..7].copy_from_slice(&rotation_to_quaternion_xyzw(&base.rotation));
        q
    }

    fn com(&mut self, q: &[f64]) -> Vector3<f64> {
        forward_kinematics(&self.model, &mut self.data, q);
        center_of_mass(&self.model, &mut self.data)
    }

    /// What the IMU reads at `q`, `v`: its orientation in a world turned by `yaw` about z,
    /// its angular velocity in its own axes.
    fn imu_sample(&mut self, q: &[f64], v: &[f64], yaw: f64) -> ImuSample {
        forward_kinematics_velocity(&self.model, &mut self.data, q, v);
        let x = frame_placement(&self.model, &self.data, self.imu);
        let w = frame_velocity(&self.model, &self.data, self.imu).ang;
        let r = axis_angle(&Vector3::z(), yaw) * x.rotation;
        ImuSample {
            orientation_xyzw: rotation_to_quaternion_xyzw(&r),
            angular_velocity: (x.rotation.transpose() * w).into(),
            linear_acceleration: [0.0, 0.0, 9.81],
        }
    }

    fn sole(&mut self, q: &[f64], foot: usize) -> Placement {
        forward_kinematics(&self.model, &mut self.data, q);
        frame_placement(&self.model, &self.data, self.soles[foot])
    }
}

/// A contact wrench at the sole origin (world axes) of `f` newtons along the sole's
/// normal with its CoP at `cop` (sole coordinates).
fn wrench(sole: &Placement, f: f64, cop: [f64; 2]) -> Vector6<f64> {
    let force = sole.rotation.column(2) * f;
    let arm = sole.rotation * Vector3::new(cop[0], cop[1], 0.0);
    let moment = arm.cross(&force);
    Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z)
}

fn estimator(robot: &Robot, use_imu: bool) -> Estimator {
    let cfg = EstimatorConfig {
        use_imu,
        ..EstimatorConfig::default()
    };
    Estimator::new(&robot.model, &cfg, robot.soles, 0).unwrap()
}

struct Estimate {
    q: Vec<f64>,
    v: Vec<f64>,
}

fn run(est: &mut Estimator, robot: &mut Robot, ds: &[f64], imu: Option<&ImuSample>) -> Estimate {
    let mut q = vec![0.0; robot.model.nq()];
    let mut v = vec![0.0; robot.model.nv()];
    est.estimate(
        &robot.model,
        &mut robot.data,
        &robot.s,
        ds,
        imu,
        1e-3,
        &mut q,
        &mut v,
    );
    Estimate { q, v }
}

/// Position and orientation differences of two configurations' bases, m and rad.
fn pose_error(a: &[f64], b: &[f64]) -> (f64, f64) {
    let (xa, xb) = (kinematics::base_placement(a), kinematics::base_placement(b));
    let dp = (xa.translation - xb.translation).norm();
    let dr = xa.rotation.transpose() * xb.rotation;
    let angle = Vector3::new(
        dr[(2, 1)] - dr[(1, 2)],
        dr[(0, 2)] - dr[(2, 0)],
        dr[(1, 0)] - dr[(0, 1)],
    )
    .norm()
        / 2.0;
    (dp, angle.asin())
}

#[test]
fn a_foot_rolled_onto_its_edge_is_seen_by_the_imu_and_flagged() {
    let mut robot = Robot::standing();
    let zero = vec![0.0; robot.s.len()];
    let flat = robot.placed(&Placement::IDENTITY);
    let v0 = vec![0.0; robot.model.nv()];
    // The IMU's world is turned by an arbitrary heading: the estimate must not care.
    let imu_flat = robot.imu_sample(&flat, &v0, 1.3);
    let (mut with_imu, mut legs) = (estimator(&robot, true), estimator(&robot, false));
    let mut q = vec![0.0; robot.model.nq()];
    for (est, imu) in [(&mut with_imu, Some(&imu_flat)), (&mut legs, None)] {
        est.start(&robot.model, &mut robot.data, 0, &robot.s, imu, &mut q);
        let e = run(est, &mut robot, &zero, imu);
        let (dp, dr) = pose_error(&e.q, &flat);
        assert!(dp < 1e-12 && dr < 1e-9, "flat: {dp} m, {dr} rad");
        assert!(!est.flags().tilt_from_imu, "a flat foot gives the tilt");
    }
    assert!((with_imu.imu_offset() - Matrix3::identity()).norm() < 1e-9);

    // The left foot carries the robot on its outer edge (y = 0.041 m) and rolls about it
    // by 10°; the right foot lifts.
    let edge = [0.02, 0.041];
    let pivot = Vector3::new(edge[0], edge[1], 0.0);
    let roll = axis_angle(&Vector3::x(), 10f64.to_radians());
    let rolled_sole = Placement::new(roll, pivot - roll * pivot);
    let rolled = robot.placed(&rolled_sole);
    let imu_rolled = robot.imu_sample(&rolled, &v0, 1.3 + 0.2);
    let right = robot.sole(&flat, 1);
    let wrenches = [
        wrench(&Placement::IDENTITY, 320.0, edge),
        wrench(&right, 0.0, [0.0, 0.0]),
    ];
    for (est, imu) in [(&mut with_imu, Some(&imu_flat)), (&mut legs, None)] {
        // The CoP reaches the edge while the foot is still flat: that is the pivot. (The
        // pivot moves along the sole with the foot's orientation of the tick it moves in,
        // so a foot rolls in the estimate about where its CoP was a tick before.)
        est.observe_contacts(&wrenches, &[Placement::IDENTITY, right]);
        assert!(est.flags().foot_not_flat[0], "CoP on the edge: not flat");
        assert_eq!(est.flags().anchor, 0);
        run(est, &mut robot, &zero, imu);
    }
    let e = run(&mut with_imu, &mut robot, &zero, Some(&imu_rolled));
    let (dp, dr) = pose_error(&e.q, &rolled);
    let com_err = (robot.com(&e.q) - robot.com(&rolled)).norm();
    assert!(dp < 1e-9 && dr < 1e-9, "rolled, with the IMU: {dp} m, {dr} rad");
    assert!(com_err < 1e-9, "CoM off by {com_err} m");
    assert!(with_imu.flags().imu_used && with_imu.flags().tilt_from_imu);
    let rolled_sole_est = with_imu.feet()[0];
    assert!(rolled_sole_est.transform_point(&Vector3::zeros()).norm() < 1e-12);
    // Tilted by 10°: flagged by its orientation too, with its CoP away from the edges.
    let centred = [
        wrench(&rolled_sole, 320.0, [0.02, 0.0]),
        wrench(&right, 0.0, [0.0, 0.0]),
    ];
    with_imu.observe_contacts(&centred, &[rolled_sole, right]);
    assert!(with_imu.flags().foot_not_flat[0], "a 10° roll must be flagged");
    assert!(!with_imu.flags().in_contact[1]);

    // Leg odometry alone keeps the foot flat: the robot it sees is 10° off.
    let e = run(&mut legs, &mut robot, &zero, None);
    let com_err = (robot.com(&e.q) - robot.com(&rolled)).norm();
    assert!(!legs.flags().imu_used);
    assert!(com_err > 0.05, "legs alone: CoM off by only {com_err} m");
}

#[test]
fn the_anchor_switches_without_a_jump_when_the_loads_cross() {
    let mut robot = Robot::standing();
    let zero = vec![0.0; robot.s.len()];
    let flat = robot.placed(&Placement::IDENTITY);
    let v0 = vec![0.0; robot.model.nv()];
    let imu = robot.imu_sample(&flat, &v0, 0.0);
    let mut est = estimator(&robot, true);
    let mut q = vec![0.0; robot.model.nq()];
    est.start(&robot.model, &mut robot.data, 0, &robot.s, Some(&imu), &mut q);
    let left = Placement::IDENTITY;
    let right = robot.sole(&flat, 1);
    let soles = [left, right];
    let loads = |l: f64, r: f64| [wrench(&left, l, [0.01, 0.0]), wrench(&right, r, [0.03, -0.01])];
    let mut last = run(&mut est, &mut robot, &zero, Some(&imu));
    // The right knee bends a little (as if that foot slid): seen through the left leg, the
    // right foot moves, and it is where the estimate puts it that the anchor moves to.
    let k = robot.model.joint_index("r_knee").unwrap();
    robot.s[k] += 0.01;
    let moved = run(&mut est, &mut robot, &zero, Some(&imu));
    let (dp, dr) = pose_error(&moved.q, &last.q);
    assert!(dp < 1e-12 && dr < 1e-12, "the left anchor holds the base: {dp} m");
    last = moved;
    let hysteresis = est.config().anchor_hysteresis;
    let mut anchors = Vec::new();
    // Loads cross, but by less than the hysteresis, then by more, then back.
    for (l, r) in [
        (200.0, 150.0),
        (160.0, 160.0 + 0.9 * hysteresis),
        (150.0, 150.0 + 1.1 * hysteresis),
        (150.0, 200.0),
        (160.0 + 0.9 * hysteresis, 160.0),
        (200.0, 100.0),
    ] {
        est.observe_contacts(&loads(l, r), &soles);
        let e = run(&mut est, &mut robot, &zero, Some(&imu));
        anchors.push(est.flags().anchor);
        let (dp, dr) = pose_error(&e.q, &last.q);
        assert!(
            dp < 1e-12 && dr < 1e-12,
            "loads {l} / {r} N: the estimate jumped {dp} m, {dr} rad"
        );
        last = e;
    }
    assert_eq!(anchors, [0, 0, 1, 1, 1, 0]);
    // A re-anchoring at the right foot's original placement would have jumped by the
    // knee's displacement of that foot, which is not small.
    let direct = {
        let bent = robot.placed(&Placement::IDENTITY);
        let x_base_right = robot.sole(&bent, 1);
        (x_base_right.translation - right.translation).norm()
    };
    assert!(direct > 1e-3, "the knee moved the right foot by only {direct} m");
}

#[test]
fn yaw_comes_from_the_legs_and_the_twist_from_the_gyroscope() {
    let mut robot = Robot::standing();
    let n = robot.s.len();
    // The world is the left sole at start.
    let q_true = robot.placed(&Placement::IDENTITY);
    // Joints moving; the left foot fixed: ν_b from J_l ν = 0, computed here through the
    // base block of the left sole's Jacobian.
    let ds: Vec<f64> = (0..n).map(|i| 0.3 * (1.3 * i as f64).sin()).collect();
    let mut v_true = vec![0.0; robot.model.nv()];
    v_true[6..].copy_from_slice(&ds);
    forward_kinematics(&robot.model, &mut robot.data, &q_true);
    let mut j = nalgebra::DMatrix::zeros(6, robot.model.nv());
    frame_jacobian(&robot.model, &robot.data, robot.soles[0], &mut j);
    let jb = Matrix6::from_fn(|r, c| j[(r, c)]);
    let mut rhs = Vector6::zeros();
    for (k, d) in ds.iter().enumerate() {
        for r in 0..6 {
            rhs[r] -= j[(r, 6 + k)] * d;
        }
    }
    let vb = jb.lu().solve(&rhs).unwrap();
    v_true[..6].copy_from_slice(vb.as_slice());

    let mut est = estimator(&robot, true);
    let mut legs = estimator(&robot, false);
    let mut q = vec![0.0; robot.model.nq()];
    let imu0 = robot.imu_sample(&q_true, &v_true, 2.0);
    est.start(&robot.model, &mut robot.data, 0, &robot.s, Some(&imu0), &mut q);
    legs.start(&robot.model, &mut robot.data, 0, &robot.s, None, &mut q);
    // The left foot's CoP on its toe edge: the IMU gives tilt and angular velocity.
    let right = robot.sole(&q_true, 1);
    let toe = [
        wrench(&Placement::IDENTITY, 300.0, [0.105, 0.0]),
        wrench(&right, 0.0, [0.0, 0.0]),
    ];
    est.observe_contacts(&toe, &[Placement::IDENTITY, right]);
    for tick in 0..5 {
        // The IMU's yaw drifts by 0.1 rad a tick: the estimate's yaw must not.
        let imu = robot.imu_sample(&q_true, &v_true, 2.0 + 0.1 * tick as f64);
        let e = run(&mut est, &mut robot, &ds, Some(&imu));
        let l = run(&mut legs, &mut robot, &ds, None);
        assert!(est.flags().tilt_from_imu && !legs.flags().tilt_from_imu);
        let (dp, dr) = pose_error(&e.q, &q_true);
        assert!(dp < 1e-12 && dr < 1e-12, "tick {tick}: {dp} m, {dr} rad");
        for k in 0..6 {
            assert!(
                (e.v[k] - v_true[k]).abs() < 1e-12,
                "IMU twist {k}: {} vs {}",
                e.v[k],
                v_true[k]
            );
            assert!(
                (l.v[k] - v_true[k]).abs() < 1e-12,
                "leg twist {k}: {} vs {}",
                l.v[k],
                v_true[k]
            );
        }
    }
    // The yaw alignment: a pure tilt difference leaves it at zero, a turn about z is
    // recovered.
    let tilt = axis_angle(&Vector3::new(0.6, 0.8, 0.0), 0.3);
    let r = axis_angle(&Vector3::new(0.0, 0.6, 0.8), 1.1);
    assert!(yaw_alignment(&(tilt * r), &r).abs() < 1e-12);
    let turned = axis_angle(&Vector3::z(), -0.7) * r;
    assert!((yaw_alignment(&turned, &r) - 0.7).abs() < 1e-12);
}

/// A flat foot that rocks at the loop rate (its ankle turning it by ±0.01 rad/s tick to
/// tick, the rest of the robot still) is not the robot turning: the gyroscope's
/// complementary filter keeps only a small ripple of it, the legs alone (which read the
/// ankle's velocity as the body's) cancel it by their two-tick mean. A steady ankle
/// velocity, which the legs cannot tell from the robot turning, they do pass. And a
/// constant gyro bias is learned by the filter rather than read as rotation.
#[test]
fn a_rocking_foot_does_not_turn_the_estimate_and_the_gyro_bias_is_learned() {
    let mut robot = Robot::standing();
    let n = robot.s.len();
    let still = robot.placed(&Placement::IDENTITY);
    let v0 = vec![0.0; robot.model.nv()];
    let bias = Vector3::new(0.01, -0.02, 0.005);
    let mut imu = robot.imu_sample(&still, &v0, 0.4);
    // The head is still: the gyroscope reads its bias only.
    imu.angular_velocity = bias.into();
    let (mut with_imu, mut legs) = (estimator(&robot, true), estimator(&robot, false));
    let mut q = vec![0.0; robot.model.nq()];
    with_imu.start(&robot.model, &mut robot.data, 0, &robot.s, Some(&imu), &mut q);
    legs.start(&robot.model, &mut robot.data, 0, &robot.s, None, &mut q);
    let ankle = robot.model.joint_index("l_ankle_roll").unwrap();
    let tau = EstimatorConfig::default().gyro_filter_time_constant_s;
    let ticks = (20.0 * tau / 1e-3) as usize;
    let (mut worst_imu, mut worst_legs) = (0.0f64, 0.0f64);
    for tick in 0..ticks {
        let mut ds = vec![0.0; n];
        ds[ankle] = if tick % 2 == 0 { 0.01 } else { -0.01 };
        let e = run(&mut with_imu, &mut robot, &ds, Some(&imu));
        let l = run(&mut legs, &mut robot, &ds, None);
        assert!(with_imu.flags().imu_used && !with_imu.flags().tilt_from_imu);
        let w = |v: &[f64]| Vector3::new(v[3], v[4], v[5]).norm();
        if tick >= ticks / 2 {
            worst_imu = worst_imu.max(w(&e.v));
            worst_legs = worst_legs.max(w(&l.v));
        }
    }
    // The filter keeps of the foot's ±0.01 rad/s the ripple of a first-order low-pass at
    // the loop's Nyquist frequency, dt/(2τ) of it; the two-tick mean none.
    assert!(worst_imu < 0.01 * 1e-3 / tau, "with the IMU: {worst_imu} rad/s");
    assert!(worst_legs < 1e-15, "legs: {worst_legs} rad/s");
    let mut ds = vec![0.0; n];
    ds[ankle] = 0.01;
    run(&mut legs, &mut robot, &ds, None);
    let l = run(&mut legs, &mut robot, &ds, None);
    let w = Vector3::new(l.v[3], l.v[4], l.v[5]).norm();
    assert!(
        (w - 0.01).abs() < 1e-9,
        "a steady ankle velocity through the legs: {w} rad/s"
    );
    // The bias is learned to within the same ripple (the legs' rocking is in the
    // difference the filter averages).
    let learned = with_imu.gyro_bias().expect("a flat foot starts the filter");
    assert!(
        (learned - bias).norm() < 0.01 * 1e-3 / tau,
        "bias {learned:?}, true {bias:?}"
    );
    assert!((learned - bias).norm() < 0.03 * bias.norm());
}

#[test]
fn a_filter_time_constant_that_is_not_positive_is_refused_by_name() {
    let robot = Robot::standing();
    for tau in [0.0, -1.0, f64::NAN] {
        let cfg = EstimatorConfig {
            gyro_filter_time_constant_s: tau,
            ..EstimatorConfig::default()
        };
        let err = Estimator::new(&robot.model, &cfg, robot.soles, 0)
            .unwrap_err()
            .to_string();
        assert!(err.contains("estimator.gyro_filter_time_constant_s"), "{err}");
    }
}

/// An IMU sample beyond the sensor's physical range (a finite 1e300 rad/s gyro made the
/// robot fall, ±1000 rad/s alternating sent it safe) drops the IMU for the run: that
/// tick's estimate and every later one are the legs' alone, equal to a legs-only
/// estimator's, even when plausible samples come again; a restart keeps it dropped, and
/// the flag says why.
#[test]
fn an_implausible_imu_sample_drops_the_imu_for_the_run() {
    use wbc_control::estimator::ImuFault;
    let mut robot = Robot::standing();
    let mut q = robot.placed(&Placement::IDENTITY);
    let nv = robot.model.nv();
    let v0 = vec![0.0; nv];
    let zero = vec![0.0; robot.s.len()];
    let good = robot.imu_sample(&q, &v0, 0.4);
    for (bad, expect_gyro) in [
        ([1e300, 0.0, 0.0], true),
        ([1000.0, -1000.0, 0.0], true),
        ([0.0, 0.0, 0.0], false),
    ] {
        let mut sample = good;
        if expect_gyro {
            sample.angular_velocity = bad;
        } else {
            sample.linear_acceleration = [0.0, 0.0, 1e6];
        }
        let (mut est, mut legs) = (estimator(&robot, true), estimator(&robot, false));
        est.start(&robot.model, &mut robot.data, 0, &robot.s, Some(&good), &mut q);
        legs.start(&robot.model, &mut robot.data, 0, &robot.s, None, &mut q);
        let e = run(&mut est, &mut robot, &zero, Some(&good));
        assert!(est.flags().imu_used && est.flags().imu_fault.is_none());
        let _ = run(&mut legs, &mut robot, &zero, None);
        // The implausible sample: dropped at once, never used.
        let e_bad = run(&mut est, &mut robot, &zero, Some(&sample));
        let l_bad = run(&mut legs, &mut robot, &zero, None);
        let f = est.flags();
        assert!(!f.imu_used, "{f:?}");
        match (f.imu_fault, expect_gyro) {
            (Some(ImuFault::Gyro(w)), true) => assert!(w > 35.0),
            (Some(ImuFault::Accelerometer(a)), false) => assert!(a > 160.0),
            other => panic!("{other:?}"),
        }
        assert!(e_bad.v.iter().all(|x| x.is_finite()), "{:?}", e_bad.v);
        assert_eq!(e_bad.q, l_bad.q);
        // Plausible samples again: still the legs alone.
        for _ in 0..5 {
            let a = run(&mut est, &mut robot, &zero, Some(&good));
            let b = run(&mut legs, &mut robot, &zero, None);
            assert!(!est.flags().imu_used);
            assert_eq!((a.q, a.v), (b.q, b.v));
        }
        // A restart keeps it dropped.
        est.start(&robot.model, &mut robot.data, 0, &robot.s, Some(&good), &mut q);
        assert!(est.flags().imu_fault.is_some());
        assert!(e.v.iter().all(|x| x.is_finite()));
    }
    // The limits are configuration, checked by name.
    let cfg = EstimatorConfig {
        imu_max_angular_velocity: f64::NAN,
        ..EstimatorConfig::default()
    };
    let e = Estimator::new(&robot.model, &cfg, robot.soles, 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("estimator.imu_max_angular_velocity"), "{e}");
}

/// An IMU within its physical range that disagrees with the legs while they are trusted
/// (the stance foot flat) — a gyroscope 5 rad/s off, a sensor tilted 0.3 rad from its
/// calibration — is dropped once the disagreement has lasted `imu_disagreement_s`, and
/// the estimate is the legs' from then on; one that agrees, or disagrees for a moment
/// only (an impact), is kept.
#[test]
fn an_imu_that_disagrees_with_the_legs_is_dropped() {
    use wbc_control::estimator::ImuFault;
    let mut robot = Robot::standing();
    let mut q = robot.placed(&Placement::IDENTITY);
    let v0 = vec![0.0; robot.model.nv()];
    let zero = vec![0.0; robot.s.len()];
    let good = robot.imu_sample(&q, &v0, 0.4);
    let mut gyro_off = good;
    gyro_off.angular_velocity[0] += 5.0;
    let mut tilted = good;
    let r = quaternion_xyzw_to_rotation(good.orientation_xyzw) * axis_angle(&Vector3::x(), 0.3);
    tilted.orientation_xyzw = rotation_to_quaternion_xyzw(&r);
    let ticks = |s: f64| (s / 1e-3).round() as usize; // `run` steps 1 ms
    let limit = EstimatorConfig::default().imu_disagreement_s;

    // Agreeing for a second, and disagreeing for a moment between agreements: kept.
    let mut est = estimator(&robot, true);
    est.start(&robot.model, &mut robot.data, 0, &robot.s, Some(&good), &mut q);
    for k in 0..1000 {
        let brief = (300..300 + ticks(limit) - 5).contains(&k);
        run(
            &mut est,
            &mut robot,
            &zero,
            Some(if brief { &gyro_off } else { &good }),
        );
        assert!(est.flags().imu_fault.is_none(), "tick {k}: {:?}", est.flags());
    }
    assert!(est.flags().imu_used);

    for (bad, gyro) in [(gyro_off, true), (tilted, false)] {
        let (mut est, mut legs) = (estimator(&robot, true), estimator(&robot, false));
        est.start(&robot.model, &mut robot.data, 0, &robot.s, Some(&good), &mut q);
        legs.start(&robot.model, &mut robot.data, 0, &robot.s, None, &mut q);
        run(&mut est, &mut robot, &zero, Some(&good));
        run(&mut legs, &mut robot, &zero, None);
        let mut dropped_at = None;
        for k in 0..ticks(3.0 * limit) {
            run(&mut est, &mut robot, &zero, Some(&bad));
            run(&mut legs, &mut robot, &zero, None);
            if dropped_at.is_none() && est.flags().imu_fault.is_some() {
                dropped_at = Some(k);
            }
        }
        let k = dropped_at.expect("a disagreeing IMU was kept");
        // k counts from 0: the tick that completes `imu_disagreement_s` of disagreement.
        assert!(
            (ticks(limit) - 1..=ticks(limit)).contains(&k),
            "dropped after {} ticks",
            k + 1
        );
        match est.flags().imu_fault {
            Some(ImuFault::GyroDisagrees(w)) if gyro => assert!((w - 5.0).abs() < 0.1, "{w}"),
            Some(ImuFault::TiltDisagrees(t)) if !gyro => assert!((t - 0.3).abs() < 0.01, "{t}"),
            other => panic!("{other:?}"),
        }
        // From then on, the legs alone.
        let a = run(&mut est, &mut robot, &zero, Some(&good));
        let b = run(&mut legs, &mut robot, &zero, None);
        assert!(!est.flags().imu_used);
        assert_eq!((a.q, a.v), (b.q, b.v));
    }
}
