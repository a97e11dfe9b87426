//! Control modes, torque commands, the watchdog and pushes, in-process.

mod common;

use wbc_ipc::{ControlMode, FAULT_BAD_COMMAND, FAULT_TORQUE_SATURATED, FAULT_WATCHDOG};
use wbc_plant::{CommandError, Plant};

/// Torques that hold the robot where it stands: the position-mode torques it is applying.
fn holding_torques(plant: &Plant) -> Vec<f64> {
    plant.joint_torques().to_vec()
}

fn standing() -> Plant {
    common::plant_with(|c| {
        c.initial_posture.settle_time = 1.0;
        c.joints.damping_scale = 0.0;
    })
}

#[test]
fn watchdog_fires_within_one_period_of_the_timeout() {
    let mut plant = standing();
    let tau = holding_torques(&plant);
    assert!(plant.request_mode(ControlMode::Torque).accepted);
    let period = plant.publish_period_ns();
    let mut last_command = 0;
    for _ in 0..50 {
        plant.command_torques(&tau).unwrap();
        last_command = plant.sim_time_ns();
        plant.step().unwrap();
        assert_eq!(plant.mode(), ControlMode::Torque);
        assert_eq!(plant.fault() & FAULT_WATCHDOG, 0);
    }
    let timeout = 20_000_000;
    let fired_at = loop {
        let before = plant.sim_time_ns();
        plant.step().unwrap();
        if plant.fault() & FAULT_WATCHDOG != 0 {
            break before;
        }
        assert!(
            before - last_command < timeout + 2 * period,
            "the watchdog did not fire"
        );
    };
    let late = fired_at - last_command;
    assert!(
        (timeout..=timeout + period).contains(&late),
        "fired {late} ns after the last command (timeout {timeout} ns)"
    );
    assert_eq!(plant.mode(), ControlMode::Position);
    assert_eq!(plant.stats().watchdog_events, 1);

    // Position hold keeps the robot up and the fault stays until torque mode is asked for.
    for _ in 0..500 {
        plant.step().unwrap();
    }
    assert!(!plant.truth().fell);
    assert_ne!(plant.fault() & FAULT_WATCHDOG, 0);
    assert!(plant.request_mode(ControlMode::Position).accepted);
    assert_ne!(
        plant.fault() & FAULT_WATCHDOG,
        0,
        "position mode must not clear the fault"
    );
    let answer = plant.request_mode(ControlMode::Torque);
    assert!(answer.accepted);
    assert_eq!(answer.fault & FAULT_WATCHDOG, 0);
}

#[test]
fn watchdog_runs_from_the_switch_when_no_command_ever_came() {
    let mut plant = standing();
    assert!(plant.request_mode(ControlMode::Torque).accepted);
    let switched = plant.sim_time_ns();
    let mut steps = 0;
    while plant.fault() & FAULT_WATCHDOG == 0 {
        plant.step().unwrap();
        steps += 1;
        assert!(steps < 100, "the watchdog did not fire");
    }
    assert!(plant.sim_time_ns() - switched >= 20_000_000);
}

#[test]
fn bad_commands_are_refused_and_hold_position_in_torque_mode() {
    let mut plant = standing();
    let mut tau = holding_torques(&plant);
    let n = tau.len();

    // Outside torque mode: refused and counted, nothing else changes.
    tau[3] = f64::NAN;
    assert!(matches!(
        plant.command_torques(&tau),
        Err(CommandError::NonFinite { index: 3, value }) if value.is_nan()
    ));
    assert_eq!(plant.mode(), ControlMode::Position);
    assert_eq!(plant.fault(), 0);

    for bad in [
        {
            let mut t = holding_torques(&plant);
            t[7] = f64::INFINITY;
            t
        },
        {
            let mut t = holding_torques(&plant);
            t[0] = f64::NEG_INFINITY;
            t
        },
        holding_torques(&plant)[..n - 1].to_vec(),
        vec![0.0; n + 1],
    ] {
        assert!(plant.request_mode(ControlMode::Torque).accepted);
        plant.command_torques(&holding_torques(&plant)).unwrap();
        plant.step().unwrap();
        assert!(plant.command_torques(&bad).is_err());
        assert_eq!(
            plant.mode(),
            ControlMode::Position,
            "a bad command must end torque mode"
        );
        assert_ne!(plant.fault() & FAULT_BAD_COMMAND, 0);
        plant.step().unwrap();
        assert_ne!(plant.fault() & FAULT_BAD_COMMAND, 0, "the fault must stay");
    }
    assert_eq!(plant.stats().bad_commands, 5);
    assert!(plant.request_mode(ControlMode::Torque).accepted);
    assert_eq!(plant.fault() & FAULT_BAD_COMMAND, 0);
}

#[test]
fn commands_saturate_at_the_effort_limit() {
    let mut plant = standing();
    let names = plant.advertised_joints();
    let knee = names.iter().position(|n| n == "l_knee").unwrap();
    let limit = plant.joints().joints[plant.joints().advertised[knee]].effort;
    assert_eq!(limit, 37.0, "the URDF effort limit of the knee");
    let mut tau = holding_torques(&plant);
    tau[knee] = 500.0;
    assert!(plant.request_mode(ControlMode::Torque).accepted);
    plant.command_torques(&tau).unwrap();
    plant.step().unwrap();
    assert_ne!(plant.fault() & FAULT_TORQUE_SATURATED, 0);
    assert_eq!(plant.joint_torques()[knee], limit);
    plant.command_torques(&holding_torques(&plant)).unwrap();
    plant.step().unwrap();
    assert_eq!(plant.fault() & FAULT_TORQUE_SATURATED, 0);
}

#[test]
fn torque_follows_a_first_order_lag() {
    let lag = 0.01;
    let mut plant = common::plant_with(|c| {
        c.initial_posture.settle_time = 1.0;
        c.joints.damping_scale = 0.0;
        c.torque_control.lag = lag;
    });
    let mut tau = holding_torques(&plant);
    let hip = plant
        .advertised_joints()
        .iter()
        .position(|n| n == "torso_yaw")
        .unwrap();
    let start = tau[hip];
    tau[hip] = start + 5.0;
    assert!(plant.request_mode(ControlMode::Torque).accepted);
    let dt = plant.dt();
    let substeps = (plant.publish_period_ns() as f64 * 1e-9 / dt).round() as i32;
    for tick in 1..=10 {
        plant.command_torques(&tau).unwrap();
        plant.step().unwrap();
        let t = (tick * substeps) as f64 * dt;
        let expected = start + 5.0 * (1.0 - (-t / lag).exp());
        let got = plant.joint_torques()[hip];
        assert!(
            (got - expected).abs() < 1e-9,
            "tick {tick}: {got} instead of {expected}"
        );
    }
}

#[test]
fn idle_applies_no_torque_and_position_mode_holds_where_it_is() {
    let mut plant = common::plant_with(|c| {
        c.initial_posture.settle_time = 0.5;
        c.joints.damping_scale = 0.0;
    });
    assert!(plant.request_mode(ControlMode::Idle).accepted);
    plant.step().unwrap();
    assert!(plant.joint_torques().iter().all(|&t| t == 0.0));
    for _ in 0..100 {
        plant.step().unwrap();
    }
    // Without torque the robot collapses; catch it in position mode where it is now.
    let answer = plant.request_mode(ControlMode::Position);
    assert!(answer.accepted);
    assert_eq!(answer.mode, ControlMode::Position);
    let caught = plant.joint_positions().to_vec();
    for _ in 0..300 {
        plant.step().unwrap();
    }
    // It sags under gravity by at most torque / stiffness (37 N·m / 1000 N·m/rad).
    for (a, b) in caught.iter().zip(plant.joint_positions()) {
        assert!((a - b).abs() < 0.05, "{a} → {b}");
    }
}

#[test]
fn pushes_change_the_momentum_by_their_impulse() {
    let mut plant = common::plant_with(|c| {
        c.joints.held.clear();
        c.initial_posture.settle_time = 0.0;
        c.push_requests.max_impulse = 5.0; // 3.3 N·s below
    });
    let mut q = plant.q().to_vec();
    q[2] = 5.0;
    let v = vec![0.0; plant.model().nv()];
    plant.set_state(&q, &v);
    let force = [12.0, -30.0, 4.0];
    plant
        .push("chest", force, [0.0, 0.0, 1.5], 10_000_000, 100_000_000)
        .unwrap();
    let p0 = plant.momentum();
    let mut pushed_ticks = 0;
    for _ in 0..200 {
        plant.step().unwrap();
        if plant.truth().external_wrench != [0.0; 6] {
            pushed_ticks += 1;
            assert_eq!(plant.truth().external_wrench[..3], force);
        }
    }
    assert_eq!(pushed_ticks, 100);
    let m = plant.model().total_mass();
    let g = plant.model().gravity();
    let t = plant.sim_time();
    for k in 0..3 {
        let expected = p0[k] + m * g[k] * t + force[k] * 0.1;
        assert!((plant.momentum()[k] - expected).abs() < 1e-9, "axis {k}");
    }
    assert!(plant.push("no_such_link", force, [0.0; 3], 0, 1).is_err());
    assert!(plant.push("chest", [f64::NAN, 0.0, 0.0], [0.0; 3], 0, 1).is_err());
}

#[test]
fn standing_robot_recovers_from_a_push() {
    let mut plant = common::plant_with(|c| {
        c.pushes.push(wbc_plant::config::PushConfig {
            link: "chest".into(),
            force: [0.0, 40.0, 0.0],
            torque: [0.0; 3],
            start: 0.1,
            duration: 0.1,
        });
    });
    let y0 = plant.truth().com[1];
    let mut max_dev = 0.0f64;
    for _ in 0..2000 {
        plant.step().unwrap();
        max_dev = max_dev.max((plant.truth().com[1] - y0).abs());
    }
    assert!(
        max_dev > 1e-3,
        "a 40 N push must move the robot (moved {max_dev} m)"
    );
    assert!(!plant.truth().fell);
    assert!(
        (plant.truth().com[1] - y0).abs() < 0.2 * max_dev,
        "it must come back"
    );
}
