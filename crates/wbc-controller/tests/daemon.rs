//! The daemon's tick against a fake robot over real iceoryx2 channels, one exchange at a
//! time (deterministic: the law's time is the robot's simulated time).

mod common;

use common::*;
use wbc_controller::config::LoopMode;
use wbc_controller::{DaemonError, SafeReason, Wake};
use wbc_ipc::{
    monotonic_ns, telemetry, ChannelNames, ControlMode, ControllerState, Telemetry, FAULT_WATCHDOG,
    TORQUE_VALID,
};

fn controlled(name: &str) -> bool {
    wbc_icub::is_controlled(name)
}

#[test]
fn takes_over_a_standing_robot_and_answers_every_state() {
    let names = ChannelNames::unique_for_test("takeover");
    let model = full_model();
    let st = standing(&model);
    // All 32 joints, in reverse model order: the daemon must map by name.
    let advertised: Vec<String> = st.names.iter().rev().cloned().collect();
    let mut robot = FakeRobot::new(&names, &advertised, &model, &st);
    let mut d = daemon(test_config(LoopMode::Lockstep), &names);
    let node = wbc_ipc::create_node("test-telemetry").unwrap();
    let tele_rx = telemetry(&node, &names).unwrap().subscriber().unwrap();

    // A tick before the robot says anything: waiting.
    d.tick(Wake::event(monotonic_ns())).unwrap();
    assert_eq!(d.state(), ControllerState::Waiting);

    let mut states = vec![d.state()];
    let mut commands = Vec::new();
    let mut balancing_ticks = 0;
    for _ in 0..400 {
        commands.extend(exchange(&mut robot, &mut d));
        if *states.last().unwrap() != d.state() {
            states.push(d.state());
        }
        if d.state() == ControllerState::Balancing {
            balancing_ticks += 1;
            if balancing_ticks == 20 {
                break;
            }
        }
    }
    assert_eq!(
        states,
        [
            ControllerState::Waiting,
            ControllerState::Checking,
            ControllerState::Blending,
            ControllerState::Balancing
        ]
    );
    assert_eq!(robot.mode_requests, [ControlMode::Torque]);

    // Lock-step: one answer per state, echoing it, in order.
    let echoed: Vec<u64> = commands.iter().map(|c| c.state_seq).collect();
    assert_eq!(echoed, (1..=robot.seq).collect::<Vec<_>>());
    let first_valid = commands.iter().position(|c| c.flags & TORQUE_VALID != 0).unwrap();
    for c in &commands[..first_valid] {
        assert_eq!(
            (c.n, c.flags),
            (0, 0),
            "before take-over the answers carry no torque"
        );
    }
    let limit = |name: &str| {
        if name.contains("hip_pitch") {
            55.5
        } else if name.contains("hip") || name.contains("knee") || name.contains("ankle") {
            37.0
        } else {
            60.0
        }
    };
    for c in &commands[first_valid..] {
        assert_eq!(c.flags, TORQUE_VALID);
        assert_eq!(c.n as usize, advertised.len());
        assert_eq!(c.names_checksum, robot.info.names_checksum);
        for (i, name) in advertised.iter().enumerate() {
            if controlled(name) {
                assert!(
                    c.tau[i].is_finite() && c.tau[i].abs() <= limit(name),
                    "{name}: {}",
                    c.tau[i]
                );
            } else {
                assert_eq!(c.tau[i], 0.0, "{name} is not controlled: 0 N·m");
            }
        }
    }

    // At rest with the CoM on its reference the law holds the weight: its torques are
    // those of static equilibrium (up to how it shares the load between the feet, which
    // moves the knees' and hips' torques by a few N·m at most when the shares are near
    // the robot's own).
    let last = commands.last().unwrap();
    for (i, name) in advertised.iter().enumerate() {
        if controlled(name) {
            let j = model.joint_index(name).unwrap();
            assert!(
                (last.tau[i] - st.torque[j]).abs() < 3.0,
                "{name}: commanded {} N·m, static equilibrium {} N·m",
                last.tau[i],
                st.torque[j]
            );
        }
    }

    // Telemetry: the tick's state, the CoM where the robot has it (controller world = left
    // sole), the measured wrenches of the right feet, the command sent.
    let mut tele = Telemetry::zeroed();
    assert!(tele_rx.latest_into(&mut tele).unwrap() > 0);
    assert_eq!(tele.state_seq, robot.seq);
    assert_eq!(tele.state_sim_time_ns, robot.sim_ns);
    assert_eq!(tele.controller_state, ControllerState::Balancing as u32);
    assert_eq!(tele.fault, 0);
    assert_eq!(tele.blend, 1.0);
    assert!(tele.compute_start_ns <= tele.compute_end_ns && tele.compute_end_ns <= tele.torque_publish_ns);
    for k in 0..3 {
        assert!(
            (tele.com[k] - st.com_in_left_sole[k]).abs() < 1e-9,
            "com[{k}] {} vs {}",
            tele.com[k],
            st.com_in_left_sole[k]
        );
    }
    for foot in 0..2 {
        let fz = tele.wrench_meas[6 * foot + 2];
        assert!(
            (fz - st.normal_force[foot]).abs() < 1e-6 * st.weight,
            "foot {foot}: {fz} vs {}",
            st.normal_force[foot]
        );
    }
    assert_eq!(&tele.tau[..advertised.len()], &last.tau[..advertised.len()]);
    assert_eq!(tele.rejected_inputs, 0);
}

#[test]
fn stale_inputs_send_it_safe_and_ask_for_position_hold() {
    let names = ChannelNames::unique_for_test("stale");
    let model = full_model();
    let st = standing(&model);
    let mut robot = FakeRobot::new(&names, &st.names, &model, &st);
    let mut cfg = test_config(LoopMode::Event);
    // This test is about staleness: keep slow (debug) ticks from counting.
    cfg.loop_.max_deadline_misses = u32::MAX;
    let stale_periods = cfg.loop_.stale_periods;
    let mut d = daemon(cfg, &names);
    run_until(&mut robot, &mut d, ControllerState::Balancing, 400);

    // The robot goes quiet: one tick per period, as the event loop's timeouts give.
    for k in 1..=stale_periods {
        d.tick(Wake::event(monotonic_ns())).unwrap();
        assert_eq!(
            d.state(),
            ControllerState::Balancing,
            "still tolerated after {k} empty periods"
        );
    }
    d.tick(Wake::event(monotonic_ns())).unwrap();
    assert_eq!(d.state(), ControllerState::Safe);
    assert_eq!(d.safe_reason(), Some(SafeReason::StaleInputs));
    robot.serve_modes();
    assert_eq!(robot.mode_requests, [ControlMode::Torque, ControlMode::Position]);
    assert_eq!(d.last_telemetry().fault, SafeReason::StaleInputs as u32);

    // Safe for good: states flow again, no torque is published (event mode answers nothing).
    robot.commands();
    for _ in 0..5 {
        assert!(exchange(&mut robot, &mut d).is_empty());
    }
    assert_eq!(d.state(), ControllerState::Safe);
    assert!(d.finished());
}

#[test]
fn non_finite_states_are_rejected_counted_and_tolerated_only_briefly() {
    let names = ChannelNames::unique_for_test("nan");
    let model = full_model();
    let st = standing(&model);
    let mut robot = FakeRobot::new(&names, &st.names, &model, &st);
    let cfg = test_config(LoopMode::Lockstep);
    let max = cfg.loop_.max_consecutive_rejects;
    let mut d = daemon(cfg, &names);
    run_until(&mut robot, &mut d, ControllerState::Balancing, 400);
    let good = robot.state;

    // One NaN state: rejected, answered without torque (lock-step), still balancing.
    robot.state.velocity[3] = f64::NAN;
    let answers = exchange(&mut robot, &mut d);
    assert_eq!(answers.len(), 1);
    assert_eq!(
        (answers[0].state_seq, answers[0].flags, answers[0].n),
        (robot.seq, 0, 0)
    );
    assert_eq!(d.state(), ControllerState::Balancing);
    assert_eq!(d.rejects().non_finite, 1);
    assert_eq!(d.last_telemetry().rejected_inputs, 1);
    robot.state = good;
    let answers = exchange(&mut robot, &mut d);
    assert_eq!(
        answers[0].flags, TORQUE_VALID,
        "a good state after an isolated reject is controlled again"
    );

    // More than max_consecutive_rejects in a row: safe.
    robot.state.position[0] = f64::INFINITY;
    for _ in 0..max {
        exchange(&mut robot, &mut d);
        assert_eq!(d.state(), ControllerState::Balancing);
    }
    exchange(&mut robot, &mut d);
    assert_eq!(d.state(), ControllerState::Safe);
    assert_eq!(d.safe_reason(), Some(SafeReason::RejectedInputs));
    assert_eq!(d.rejects().non_finite, 1 + u64::from(max) + 1);
    robot.serve_modes();
    assert_eq!(robot.mode_requests.last(), Some(&ControlMode::Position));
    // Lock-step keeps answering, without torque.
    robot.state = good;
    let answers = exchange(&mut robot, &mut d);
    assert_eq!((answers.len(), answers[0].flags), (1, 0));
}

#[test]
fn a_controlled_joint_the_robot_lacks_is_refused_with_its_name() {
    let names = ChannelNames::unique_for_test("names");
    let model = full_model();
    let st = standing(&model);
    let advertised: Vec<String> = st
        .names
        .iter()
        .filter(|n| n.as_str() != "r_elbow")
        .map(|n| {
            if n == "l_knee" {
                "l_knee_joint".to_string()
            } else {
                n.clone()
            }
        })
        .collect();
    let mut robot = FakeRobot::new(&names, &advertised, &model, &st);
    let mut d = daemon(test_config(LoopMode::Lockstep), &names);
    robot.publish();
    let err = d.tick(Wake::event(monotonic_ns())).unwrap_err();
    match &err {
        DaemonError::JointMismatch { missing, .. } => assert_eq!(missing, &["r_elbow", "l_knee"]),
        other => panic!("expected a joint mismatch, got {other}"),
    }
    let text = err.to_string();
    assert!(
        text.contains("r_elbow") && text.contains("l_knee") && text.contains("l_knee_joint"),
        "{text}"
    );
    robot.serve_modes();
    assert!(
        robot.mode_requests.is_empty(),
        "nothing may be asked of a robot that does not match"
    );
}

#[test]
fn a_joint_beyond_its_limits_sends_it_safe() {
    let names = ChannelNames::unique_for_test("limits");
    let model = full_model();
    let st = standing(&model);
    let mut robot = FakeRobot::new(&names, &st.names, &model, &st);
    let cfg = test_config(LoopMode::Lockstep);
    let margin = cfg.safety.position_margin;
    let mut d = daemon(cfg, &names);
    run_until(&mut robot, &mut d, ControllerState::Balancing, 400);
    let elbow = st.names.iter().position(|n| n == "l_elbow").unwrap();
    let lower = model.joint_limits(elbow).lower;
    robot.state.position[elbow] = lower - 0.5 * margin;
    exchange(&mut robot, &mut d);
    assert_eq!(d.state(), ControllerState::Balancing, "within the margin");
    robot.state.position[elbow] = lower - 2.0 * margin;
    exchange(&mut robot, &mut d);
    assert_eq!(d.safe_reason(), Some(SafeReason::JointLimits));
}

#[test]
fn the_robot_watchdog_ends_torque_control() {
    let names = ChannelNames::unique_for_test("watchdog");
    let model = full_model();
    let st = standing(&model);
    let mut robot = FakeRobot::new(&names, &st.names, &model, &st);
    let mut d = daemon(test_config(LoopMode::Lockstep), &names);
    run_until(&mut robot, &mut d, ControllerState::Blending, 400);
    robot.mode = ControlMode::Position;
    robot.state.fault = FAULT_WATCHDOG;
    exchange(&mut robot, &mut d);
    assert_eq!(d.safe_reason(), Some(SafeReason::RobotFault));
}

#[test]
fn a_refused_torque_mode_sends_it_safe() {
    let names = ChannelNames::unique_for_test("refused");
    let model = full_model();
    let st = standing(&model);
    let mut robot = FakeRobot::new(&names, &st.names, &model, &st);
    robot.refuse_torque = true;
    let mut d = daemon(test_config(LoopMode::Lockstep), &names);
    let commands = run_until(&mut robot, &mut d, ControllerState::Safe, 400);
    assert_eq!(d.safe_reason(), Some(SafeReason::TorqueModeRefused));
    assert!(commands.iter().all(|c| c.flags == 0), "no torque ever");
    robot.serve_modes();
    assert_eq!(robot.mode_requests, [ControlMode::Torque, ControlMode::Position]);
}

#[test]
fn an_infeasible_wrench_distribution_sends_it_safe() {
    let names = ChannelNames::unique_for_test("infeasible");
    let model = full_model();
    let st = standing(&model);
    let mut robot = FakeRobot::new(&names, &st.names, &model, &st);
    let mut d = daemon(infeasible_com_config(), &names);
    run_until(&mut robot, &mut d, ControllerState::Safe, 2000);
    assert_eq!(d.safe_reason(), Some(SafeReason::ControlFault));
}

#[test]
fn a_second_controller_on_the_same_prefix_is_refused() {
    let names = ChannelNames::unique_for_test("second");
    let _first = daemon(test_config(LoopMode::Lockstep), &names);
    let cfg = test_config(LoopMode::Lockstep);
    let err = wbc_controller::Daemon::new(
        cfg,
        full_model(),
        LoopMode::Lockstep,
        names.clone(),
        std::sync::Arc::new(wbc_controller::systemd::LoopHealth::default()),
    )
    .err()
    .expect("a second torque publisher must be refused");
    let text = err.to_string();
    assert!(
        text.contains("torques:o") && text.contains("at most 1 publisher"),
        "{text}"
    );
}
