//! A real robot's timing, in-process: the state published less often than the physics
//! steps, a command that takes effect later than it was received, noisy joint velocities;
//! and `config/plant-icub.toml`, which sets them to the iCub's.

mod common;

use wbc_ipc::{ControlMode, FAULT_WATCHDOG};
use wbc_plant::{LoadedConfig, Plant};

/// The torque column of `torso_yaw` in the advertised order.
fn torso_yaw(plant: &Plant) -> usize {
    plant
        .advertised_joints()
        .iter()
        .position(|n| n == "torso_yaw")
        .unwrap()
}

#[test]
fn the_physics_step_does_not_depend_on_the_publish_period() {
    // 10 ms states with 0.5 ms steps: one published tick is 20 integration steps, and the
    // robot after 0.2 s is the robot of a 1 kHz plant after 0.2 s, to rounding.
    let mut slow = common::plant_with(|c| {
        c.time.publish_period = 0.01;
        c.initial_posture.settle_time = 0.2;
    });
    let mut fast = common::plant_with(|c| c.initial_posture.settle_time = 0.2);
    assert_eq!(slow.substeps(), 20);
    assert_eq!(slow.step_ns(), fast.step_ns());
    for _ in 0..20 {
        slow.step().unwrap();
    }
    for _ in 0..200 {
        fast.step().unwrap();
    }
    assert_eq!(slow.sim_time_ns(), fast.sim_time_ns());
    assert_eq!(slow.tick(), 20);
    let dq = slow
        .q()
        .iter()
        .zip(fast.q())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(dq < 1e-12, "the two plants differ by {dq:e} after 0.2 s");
}

/// A command of +5 N·m on the torso's yaw received at `t`: the transmitted torque must
/// be the old one until `t + delay`, the new one from the first integration step at or
/// after it. Watched one integration step at a time.
#[test]
fn a_command_takes_effect_after_the_transport_delay() {
    let delay = 0.0035;
    let mut plant = common::plant_with(|c| {
        c.initial_posture.settle_time = 0.5;
        c.joints.damping_scale = 0.0;
        c.torque_control.command_delay = delay;
        c.time.publish_period = 0.01;
    });
    let j = torso_yaw(&plant);
    let mut tau = plant.joint_torques().to_vec();
    let before = tau[j];
    assert!(plant.request_mode(ControlMode::Torque).accepted);
    tau[j] += 5.0;
    let sent = plant.sim_time_ns();
    plant.command_torques(&tau).unwrap();
    assert_eq!(plant.commands_in_transit(), 1);
    let due = sent + (delay * 1e9).round() as u64;
    let mut seen_new_at = None;
    for _ in 0..plant.substeps() {
        let at = plant.sim_time_ns();
        let done = plant.step_substep().unwrap();
        // The step just taken ran with the torque in force at its start; the joint torque
        // of a tick is reported once it completes, so look at the command in force.
        if at >= due && seen_new_at.is_none() {
            seen_new_at = Some(at);
            assert_eq!(plant.commands_in_transit(), 0, "due at {due} ns, step at {at} ns");
        } else if at < due {
            assert_eq!(plant.commands_in_transit(), 1, "delivered early, at {at} ns");
        }
        if done {
            break;
        }
    }
    // Delivered at the first step boundary at or after the due time: 3.5 ms after 0 on a
    // 0.5 ms grid is 3.5 ms exactly.
    assert_eq!(seen_new_at, Some(due));
    // The tick's transmitted torque is the new command's (no lag, no friction).
    let got = plant.joint_torques()[j];
    assert!(
        (got - (before + 5.0)).abs() < 1e-9,
        "after the delay the joint transmits {got} N·m, the command {} N·m",
        before + 5.0
    );
}

#[test]
fn the_same_command_is_a_different_robot_with_a_delay() {
    // The delay acts in the physics: the same inputs, with and without it, give robots
    // apart after one tick; with it, twice, bit for bit the same.
    let run = |delay: f64| {
        let mut plant = common::plant_with(|c| {
            c.initial_posture.settle_time = 0.5;
            c.torque_control.command_delay = delay;
            c.time.publish_period = 0.01;
        });
        let j = torso_yaw(&plant);
        let mut tau = plant.joint_torques().to_vec();
        assert!(plant.request_mode(ControlMode::Torque).accepted);
        tau[j] += 5.0;
        for _ in 0..3 {
            plant.command_torques(&tau).unwrap();
            plant.step().unwrap();
        }
        plant.q().to_vec()
    };
    let (a, b, c) = (run(0.005), run(0.005), run(0.0));
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn the_watchdog_counts_from_when_a_delayed_command_takes_effect() {
    let delay = 0.005;
    let mut plant = common::plant_with(|c| {
        c.initial_posture.settle_time = 0.5;
        c.torque_control.command_delay = delay;
    });
    let tau = plant.joint_torques().to_vec();
    assert!(plant.request_mode(ControlMode::Torque).accepted);
    plant.command_torques(&tau).unwrap();
    let effect = plant.sim_time_ns() + 5_000_000;
    let timeout = 20_000_000;
    let fired = loop {
        let at = plant.sim_time_ns();
        plant.step_substep().unwrap();
        if plant.fault() & FAULT_WATCHDOG != 0 {
            break at;
        }
        assert!(at < effect + timeout + 1_000_000, "the watchdog did not fire");
    };
    assert_eq!(fired, effect + timeout);
}

#[test]
fn joint_velocity_noise_has_its_level_and_leaves_the_ft_noise_alone() {
    let sigma = 0.01;
    let noisy = |velocity_noise: f64| {
        let mut plant = common::plant_with(|c| {
            c.initial_posture.settle_time = 0.2;
            c.sensors.velocity_noise = velocity_noise;
            c.sensors.ft_force_noise = 0.5;
        });
        let mut dv = Vec::new();
        let mut ft = Vec::new();
        for _ in 0..400 {
            plant.step().unwrap();
            let v = plant.v()[6..].to_vec();
            // The advertised joints are in model order without the held ones: compare
            // through the state of the same joints.
            let adv = plant.joints().advertised.clone();
            for (k, &j) in adv.iter().enumerate() {
                dv.push(plant.joint_velocities()[k] - v[j]);
            }
            ft.push(plant.ft_readings()[0][0]);
        }
        (dv, ft)
    };
    let (dv, ft_noisy) = noisy(sigma);
    let (exact, ft_plain) = noisy(0.0);
    assert!(exact.iter().all(|&d| d == 0.0));
    let n = dv.len() as f64;
    let mean = dv.iter().sum::<f64>() / n;
    let sd = (dv.iter().map(|d| (d - mean) * (d - mean)).sum::<f64>() / n).sqrt();
    // 9200 samples: the standard deviation is within 3 % of σ, the mean within 4 σ/√n.
    assert!((sd / sigma - 1.0).abs() < 0.03, "sd {sd}");
    assert!(mean.abs() < 4.0 * sigma / n.sqrt(), "mean {mean}");
    // Its own stream: the F/T noise is the same sequence with or without it (the robots
    // differ by the velocities' noise only through the sensors, not the physics).
    assert_eq!(ft_noisy, ft_plain);
}

#[test]
fn the_shipped_icub_timing_loads_and_runs() {
    let path = wbc_testkit::model::repo_root().join("config/plant-icub.toml");
    let loaded = LoadedConfig::from_file(&path).expect("config/plant-icub.toml loads");
    let c = &loaded.config;
    assert_eq!(c.time.publish_period, 0.01);
    assert_eq!(c.time.step, 0.0005);
    assert_eq!(c.torque_control.command_delay, 0.005);
    // The F/T offsets: at most ±5 N and ±0.5 N·m per axis, on every sensor.
    assert_eq!(c.sensors.ft_offset.len(), 4);
    for off in c.sensors.ft_offset.values() {
        assert!(off[..3].iter().all(|f| f.abs() <= 5.0));
        assert!(off[3..].iter().all(|t| t.abs() <= 0.5));
    }
    let mut plant = Plant::new(common::model(), c).expect("the iCub plant builds");
    assert_eq!(plant.publish_period_ns(), 10_000_000);
    for _ in 0..10 {
        plant.step().unwrap();
    }
    assert!(!plant.truth().fell);
    assert_eq!(plant.sim_time_ns(), 100_000_000);
}
