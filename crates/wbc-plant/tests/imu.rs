//! The head IMU against the simulation's ground truth: orientation from the base pose and
//! the kinematics, angular velocity from the kinematics and from finite differences of the
//! orientation, specific force at rest and from finite differences of the sensor's
//! velocity; then the imperfections of `[imu]`.

mod common;

use wbc_dynamics::spatial::{axis_angle, quaternion_xyzw_to_rotation, Mat3, Vec3};
use wbc_dynamics::{forward_kinematics, forward_kinematics_velocity, frame_placement, frame_velocity, Data};
use wbc_ipc::ControlMode;
use wbc_plant::{LoadedConfig, Plant, PlantError};

/// Rotation angle of `a`ᵀ`b`, rad (from the skew part, accurate for small angles).
fn angle_between(a: &Mat3, b: &Mat3) -> f64 {
    log(&(a.transpose() * b)).norm()
}

/// The rotation vector of `r` (its logarithm), for rotations well below π.
fn log(r: &Mat3) -> Vec3 {
    let angle = ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
    let axis = Vec3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    );
    if angle < 1e-12 {
        return axis / 2.0;
    }
    axis * (angle / (2.0 * angle.sin()))
}

/// What the ground truth says the sensor does: its world orientation, its angular velocity
/// (sensor axes) and the world velocity of its origin, from the plant's `q`, `v` through
/// an independent kinematics pass.
struct Kinematic {
    rotation: Mat3,
    angular_velocity: Vec3,
    velocity: Vec3,
}

fn kinematic(plant: &Plant, data: &mut Data) -> Kinematic {
    let model = plant.model();
    let frame = plant.imu().expect("the IMU is on").frame;
    forward_kinematics(model, data, plant.q());
    let x = frame_placement(model, data, frame);
    forward_kinematics_velocity(model, data, plant.q(), plant.v());
    let twist = frame_velocity(model, data, frame);
    Kinematic {
        rotation: x.rotation,
        angular_velocity: x.rotation.transpose() * twist.ang,
        velocity: twist.lin,
    }
}

#[test]
fn orientation_and_angular_velocity_are_those_of_the_kinematics() {
    let mut plant = common::tumbling(|_| {});
    let mut data = Data::new(plant.model());
    let dt = plant.dt() * 2.0;
    let (mut worst_r, mut worst_w, mut worst_fd, mut peak_w) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut previous: Option<(Mat3, Vec3)> = None;
    for _ in 0..600 {
        plant.step().unwrap();
        let k = kinematic(&plant, &mut data);
        let r = plant.imu_reading().unwrap();
        let rotation = quaternion_xyzw_to_rotation(r.orientation_xyzw);
        let w = Vec3::from(r.angular_velocity);
        worst_r = worst_r.max(angle_between(&rotation, &k.rotation));
        worst_w = worst_w.max((w - k.angular_velocity).norm());
        peak_w = peak_w.max(w.norm());
        // ω (sensor axes) at mid-tick ≈ log(R_kᵀ R_k+1) / dt, against the mean of the two
        // samples: both are second-order accurate there.
        if let Some((r0, w0)) = previous {
            let fd = log(&(r0.transpose() * rotation)) / dt;
            let mean = (w0 + w) / 2.0;
            worst_fd = worst_fd.max((fd - mean).norm() / (1.0 + mean.norm()));
        }
        previous = Some((rotation, w));
    }
    assert!(plant.dt() * 2.0 == 1e-3, "the test assumes 2 substeps of 0.5 ms");
    eprintln!(
        "orientation {worst_r:.2e} rad, angular velocity {worst_w:.2e} rad/s (peak {peak_w:.2} rad/s), \
         finite differences {worst_fd:.2e} relative"
    );
    assert!(peak_w > 1.0, "the head hardly turned ({peak_w} rad/s)");
    assert!(worst_r < 1e-12, "orientation off the kinematics by {worst_r} rad");
    assert!(
        worst_w < 1e-9,
        "angular velocity off the kinematics by {worst_w} rad/s"
    );
    assert!(
        worst_fd < 1e-2,
        "angular velocity off the finite differences by {worst_fd}"
    );
}

#[test]
fn at_rest_the_accelerometer_reads_gravity_in_the_sensor_frame() {
    let mut plant = common::plant_with(|_| {});
    let mut data = Data::new(plant.model());
    let mut worst = 0.0f64;
    for _ in 0..200 {
        plant.step().unwrap();
        let k = kinematic(&plant, &mut data);
        let expected = k.rotation.transpose() * Vec3::new(0.0, 0.0, 9.81);
        let f = Vec3::from(plant.imu_reading().unwrap().linear_acceleration);
        worst = worst.max((f - expected).norm());
        assert!((f.norm() - 9.81).abs() < 1e-2, "|f| = {}", f.norm());
    }
    eprintln!("standing: specific force off R_wsᵀ(−g) by at most {worst:.2e} m/s²");
    assert!(worst < 1e-2, "{worst} m/s²");
}

#[test]
fn the_accelerometer_follows_the_sensors_acceleration() {
    let mut plant = common::tumbling(|_| {});
    let mut data = Data::new(plant.model());
    let dt = 1e-3;
    let g = Vec3::new(0.0, 0.0, -9.81);
    let (mut worst, mut peak) = (0.0f64, 0.0f64);
    let mut previous: Option<Vec3> = None;
    for _ in 0..500 {
        plant.step().unwrap();
        let k = kinematic(&plant, &mut data);
        let f = Vec3::from(plant.imu_reading().unwrap().linear_acceleration);
        if let Some(v0) = previous {
            // The reading comes from the tick's last 0.5 ms step, the difference quotient
            // spans the whole tick: they agree to the change of acceleration within it.
            let a = (k.velocity - v0) / dt;
            let expected = k.rotation.transpose() * (a - g);
            worst = worst.max((f - expected).norm());
            peak = peak.max((a - g).norm());
        }
        previous = Some(k.velocity);
    }
    eprintln!(
        "tumbling: specific force off the finite differences by {worst:.2e} m/s² (up to {peak:.2} m/s²)"
    );
    // In free flight gravity is not felt: what the accelerometer reads is the rotation's.
    assert!(peak > 0.2, "the head hardly accelerated ({peak} m/s²)");
    assert!(
        worst < 0.02 * peak,
        "{worst} m/s² with specific forces up to {peak}"
    );
}

#[test]
fn in_free_fall_the_accelerometer_reads_nothing() {
    let mut plant = common::plant_with(|c| {
        c.joints.damping_scale = 0.0;
        c.initial_posture.settle_time = 0.0;
    });
    assert!(plant.request_mode(ControlMode::Idle).accepted);
    let mut q = plant.q().to_vec();
    q[2] = 10.0;
    plant.set_state(&q, &vec![0.0; plant.model().nv()]);
    let mut worst = 0.0f64;
    for _ in 0..300 {
        plant.step().unwrap();
        worst = worst.max(Vec3::from(plant.imu_reading().unwrap().linear_acceleration).norm());
    }
    // The held neck and wrists and the unpowered joints barely move: a falling body feels
    // no gravity.
    assert!(plant.truth().base_velocity[2] < -2.5, "it does not fall");
    assert!(worst < 1e-3, "a falling IMU reads {worst} m/s²");
}

#[test]
fn yaw_offset_and_drift_turn_the_orientation_about_gravity_only() {
    let (offset, drift) = (0.7, 0.05);
    let mut exact = common::plant_with(|_| {});
    let mut drifting = common::plant_with(|c| {
        c.imu.yaw_offset = offset;
        c.imu.yaw_drift = drift;
    });
    for _ in 0..500 {
        exact.step().unwrap();
        drifting.step().unwrap();
    }
    let t = drifting.sim_time();
    let r0 = quaternion_xyzw_to_rotation(exact.imu_reading().unwrap().orientation_xyzw);
    let r1 = quaternion_xyzw_to_rotation(drifting.imu_reading().unwrap().orientation_xyzw);
    let expected = axis_angle(&Vec3::z(), offset + drift * t) * r0;
    assert!(angle_between(&r1, &expected) < 1e-12);
    // Gravity in the sensor frame, what roll and pitch are made of, is unchanged.
    let z = Vec3::z();
    assert!((r1.transpose() * z - r0.transpose() * z).norm() < 1e-12);
    assert_eq!(
        exact.imu_reading().unwrap().angular_velocity,
        drifting.imu_reading().unwrap().angular_velocity
    );
    // The truth is the plant's world orientation, without the offset.
    let truth = quaternion_xyzw_to_rotation(drifting.imu().unwrap().truth().orientation_xyzw);
    assert!(angle_between(&truth, &r0) < 1e-12);
}

#[test]
fn noise_and_bias_have_the_configured_statistics_and_are_reproducible() {
    let (gyro_noise, accel_noise) = (0.01, 0.05);
    let (gyro_bias, accel_bias) = ([0.002, -0.001, 0.003], [0.1, 0.0, -0.2]);
    let noisy = |seed: u64| {
        common::plant_with(move |c| {
            c.imu.seed = seed;
            c.imu.gyro_noise = gyro_noise;
            c.imu.accel_noise = accel_noise;
            c.imu.gyro_bias = gyro_bias;
            c.imu.accel_bias = accel_bias;
            c.imu.orientation_noise = 1e-3;
        })
    };
    let mut a = noisy(5);
    let mut b = noisy(5);
    let mut c = noisy(6);
    let mut clean = common::plant_with(|_| {});
    let n = 4000;
    let (mut gyro_err, mut accel_err, mut tilt_err) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..n {
        for p in [&mut a, &mut b, &mut c, &mut clean] {
            p.step().unwrap();
        }
        let (ra, rb, rc) = (
            a.imu_reading().unwrap(),
            b.imu_reading().unwrap(),
            c.imu_reading().unwrap(),
        );
        assert_eq!(ra, rb, "the same seed gives the same readings");
        assert_ne!(ra.angular_velocity, rc.angular_velocity);
        // The IMU's noise has a generator of its own: the F/T readings do not change.
        assert_eq!(a.ft_readings(), clean.ft_readings());
        let truth = a.imu().unwrap().truth();
        for k in 0..3 {
            gyro_err.push((k, ra.angular_velocity[k] - truth.angular_velocity[k]));
            accel_err.push((k, ra.linear_acceleration[k] - truth.linear_acceleration[k]));
        }
        let (r, t) = (
            quaternion_xyzw_to_rotation(ra.orientation_xyzw),
            quaternion_xyzw_to_rotation(truth.orientation_xyzw),
        );
        tilt_err.push(angle_between(&r, &t));
    }
    let stats = |errs: &[(usize, f64)], axis: usize| {
        let xs: Vec<f64> = errs.iter().filter(|(k, _)| *k == axis).map(|(_, e)| *e).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        (mean, var.sqrt())
    };
    for k in 0..3 {
        // 4000 samples: the mean is within 4σ/√n, the standard deviation within 5 %.
        let (m, s) = stats(&gyro_err, k);
        assert!(
            (m - gyro_bias[k]).abs() < 4.0 * gyro_noise / (n as f64).sqrt(),
            "gyro mean {m}"
        );
        assert!((s / gyro_noise - 1.0).abs() < 0.05, "gyro σ {s}");
        let (m, s) = stats(&accel_err, k);
        assert!(
            (m - accel_bias[k]).abs() < 4.0 * accel_noise / (n as f64).sqrt(),
            "accel mean {m}"
        );
        assert!((s / accel_noise - 1.0).abs() < 0.05, "accel σ {s}");
    }
    // The angle of a rotation vector with three N(0, σ²) components has mean σ √(8/π).
    let mean_tilt = tilt_err.iter().sum::<f64>() / n as f64;
    let expected = 1e-3 * (8.0 / std::f64::consts::PI).sqrt();
    assert!(
        (mean_tilt / expected - 1.0).abs() < 0.05,
        "mean angle {mean_tilt}, expected {expected}"
    );
}

#[test]
fn the_imu_can_be_switched_off_and_its_frame_is_checked() {
    let plant = common::plant_with(|c| c.imu.enabled = false);
    assert!(plant.imu().is_none() && plant.imu_reading().is_none());

    let loaded = LoadedConfig::from_str("[imu]\nframe = \"head_imu_9\"\n", "test/plant.toml").unwrap();
    match Plant::new(common::model(), &loaded.config) {
        Err(PlantError::Config(k)) => {
            let e = loaded.error(&k).to_string();
            assert!(
                e.starts_with("test/plant.toml:2:1: imu.frame: the model has no frame `head_imu_9`"),
                "{e}"
            );
        }
        Err(other) => panic!("expected a configuration error, got {other}"),
        Ok(_) => panic!("accepted an unknown IMU frame"),
    }
    for (text, key) in [
        ("[imu]\ngyro_noise = -0.1\n", "imu.gyro_noise"),
        ("[imu]\n\naccel_bias = [0.0, nan, 0.0]\n", "imu.accel_bias[1]"),
        ("[imu]\nyaw_drift = inf\n", "imu.yaw_drift"),
        ("[imu]\nenable = true\n", "imu.enable"),
    ] {
        let e = LoadedConfig::from_str(text, "p.toml").unwrap_err().to_string();
        assert!(
            e.starts_with("p.toml:") && e.contains(&format!(" {key}: ")),
            "{e}"
        );
    }
}
