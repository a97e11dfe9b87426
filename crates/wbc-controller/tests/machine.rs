//! The supervisor's state machine on its own: no channel, no shared memory, no clock.
//! Each test hands it [`Reading`]s built from a standing iCub (the fake robot's state of
//! `common`, built with the dynamics library independently of the law) and looks at the
//! decisions: the state, the safe reason, the mode requests, what is published.

mod common;

use common::*;
use wbc_controller::config::{ControllerConfig, LoopMode};
use wbc_controller::machine::{Actions, Publish, Reading, Supervisor};
use wbc_controller::DaemonError;
use wbc_ipc::{
    ChannelNames, ControlMode, ControllerState, FtMeasure, Header, JointInfo, JointState, ModePoll,
    ModeRejectReason, ModeResponse, SafeReason, FAULT_TORQUE_SATURATED, FAULT_WATCHDOG,
};

/// The robot's side, pure: a standing iCub advertising all its joints in reverse model
/// order, stepping 1 ms of simulated time per tick, answering mode requests at once
/// (what a lock-step plant does before its next state) unless told otherwise.
struct Bench {
    sup: Supervisor,
    info: JointInfo,
    state: JointState,
    ft: [FtMeasure; 2],
    seq: u64,
    /// The answer the next reading carries.
    mode_answer: ModePoll,
    /// Requests sent by the supervisor and not yet answered.
    pending: Option<ControlMode>,
    /// Answer requests (false: leave them pending, as a robot that does not answer).
    answer_modes: bool,
    refuse_torque: bool,
    /// No robot serves the mode service: every send fails.
    no_server: bool,
    /// The left foot's F/T sample of each state is lost.
    lose_left_ft: bool,
    requests: Vec<ControlMode>,
    info_sent: bool,
    window_misses: u32,
}

impl Bench {
    fn new(cfg: ControllerConfig) -> Self {
        let model = full_model();
        let st = standing(&model);
        let advertised: Vec<String> = st.names.iter().rev().cloned().collect();
        let lookup = |n: &String| model.joint_index(n).unwrap();
        let lower: Vec<f64> = advertised
            .iter()
            .map(|n| model.joint_limits(lookup(n)).lower)
            .collect();
        let upper: Vec<f64> = advertised
            .iter()
            .map(|n| model.joint_limits(lookup(n)).upper)
            .collect();
        let effort = vec![100.0; advertised.len()];
        let info = JointInfo::new(&advertised, &lower, &upper, &effort).unwrap();
        let mut state = JointState::zeroed();
        state.n = info.n;
        state.names_checksum = info.names_checksum;
        state.mode = ControlMode::Position as u32;
        for (i, n) in advertised.iter().enumerate() {
            state.position[i] = st.position[lookup(n)];
            state.torque[i] = st.torque[lookup(n)];
        }
        let mut ft = [FtMeasure::zeroed(); 2];
        ft[0].wrench = st.ft[0];
        ft[1].wrench = st.ft[1];
        let mode = cfg.loop_.mode;
        Self {
            sup: Supervisor::new(cfg, model, mode, ChannelNames::default()),
            info,
            state,
            ft,
            seq: 0,
            mode_answer: ModePoll::Idle,
            pending: None,
            answer_modes: true,
            refuse_torque: false,
            no_server: false,
            lose_left_ft: false,
            requests: Vec::new(),
            info_sent: false,
            window_misses: 0,
        }
    }

    fn lockstep() -> Self {
        Self::new(test_config(LoopMode::Lockstep))
    }

    /// Index of joint `name` in the advertised order.
    fn joint(&self, name: &str) -> usize {
        (0..self.info.len()).find(|&k| self.info.name(k) == name).unwrap()
    }

    /// One tick with a new state (`states == 1`) or none (`states == 0`).
    fn tick_with(&mut self, states: usize, timed_out: bool) -> Actions {
        self.try_tick_with(states, timed_out).unwrap()
    }

    fn try_tick_with(&mut self, states: usize, timed_out: bool) -> Result<Actions, DaemonError> {
        if states > 0 {
            self.seq += 1;
            let header = Header::new(self.seq, self.seq * 1_000_000, self.seq * 1_000_000);
            self.state.header = header;
            for m in &mut self.ft {
                m.header = header;
            }
        }
        let info_now = !self.info_sent;
        self.info_sent = true;
        let mode = std::mem::replace(&mut self.mode_answer, ModePoll::Idle);
        let reading = Reading {
            now_ns: self.seq * 1_000_000,
            joint_info: info_now.then_some(&self.info),
            state: &self.state,
            new_states: states,
            timed_out,
            ft_feet: if states > 0 {
                [Some(self.ft[0]).filter(|_| !self.lose_left_ft), Some(self.ft[1])]
            } else {
                [None; 2]
            },
            imu: None,
            mode,
            mode_pending: self.pending,
            window_misses: self.window_misses,
            deadline_misses: 0,
            walk: None,
        };
        let actions = self.sup.step(&reading)?;
        // The daemon's write half: send, report, send what the supervisor asks next.
        let no_server = wbc_ipc::IpcError::NoServer {
            channel: wbc_ipc::Channel::ControlMode,
        };
        let mut request = actions.mode_request;
        while let Some(m) = request {
            self.requests.push(m);
            if self.no_server {
                request = self.sup.mode_sent(m, Err(&no_server));
            } else {
                request = self.sup.mode_sent(m, Ok(()));
                self.pending = Some(m);
            }
        }
        if self.answer_modes {
            if let Some(m) = self.pending.take() {
                self.mode_answer = if m == ControlMode::Torque && self.refuse_torque {
                    ModePoll::Answered(
                        m,
                        ModeResponse::reject(ControlMode::Position, ModeRejectReason::NotAllowed, 0),
                    )
                } else {
                    self.state.mode = m as u32;
                    ModePoll::Answered(m, ModeResponse::accept(m, 0))
                };
            }
        }
        Ok(actions)
    }

    fn tick(&mut self) -> Actions {
        self.tick_with(1, false)
    }

    /// Ticks until the supervisor is in `phase` (at most `max` ticks); returns the
    /// actions of every tick.
    fn run_until(&mut self, phase: ControllerState, max: usize) -> Vec<Actions> {
        let mut all = Vec::new();
        for _ in 0..max {
            all.push(self.tick());
            if self.sup.phase() == phase {
                return all;
            }
        }
        panic!("not {phase:?} after {max} ticks: {:?}", self.sup.phase());
    }

    fn balancing() -> Self {
        let mut b = Self::lockstep();
        b.run_until(ControllerState::Balancing, 400);
        b
    }

    fn assert_safe(&self, reason: SafeReason) {
        assert_eq!(self.sup.phase(), ControllerState::Safe);
        assert_eq!(self.sup.safe_reason(), Some(reason));
    }
}

fn torques(a: &[Actions]) -> usize {
    a.iter().filter(|a| a.publish == Publish::Torque).count()
}

#[test]
fn takes_over_in_order_and_asks_for_torque_mode_once() {
    let mut b = Bench::lockstep();
    // Nothing from the robot yet.
    let a = b.tick_with(0, false);
    assert_eq!(
        (b.sup.phase(), a.publish),
        (ControllerState::Waiting, Publish::Nothing)
    );
    b.info_sent = false;

    let mut phases = vec![b.sup.phase()];
    let mut actions = Vec::new();
    for _ in 0..400 {
        actions.push(b.tick());
        if *phases.last().unwrap() != b.sup.phase() {
            phases.push(b.sup.phase());
        }
        if b.sup.phase() == ControllerState::Balancing {
            break;
        }
    }
    use ControllerState::*;
    assert_eq!(phases, [Waiting, Checking, Blending, Balancing]);
    assert_eq!(b.requests, [ControlMode::Torque]);
    // Lock-step: every state answered; "no torque" until take-over, torques after.
    let first = actions.iter().position(|a| a.publish == Publish::Torque).unwrap();
    assert!(
        first >= 20,
        "checking_s = 0.02 s of passes at 1 ms per state: {first}"
    );
    assert!(actions[..first].iter().all(|a| a.publish == Publish::NoTorque));
    assert!(actions[first..].iter().all(|a| a.publish == Publish::Torque));
    // The uncontrolled joints get 0 N·m, the legs carry the robot.
    let tau = b.sup.torques();
    assert_eq!(tau.len(), b.info.len());
    for name in ["neck_pitch", "l_wrist_prosup", "r_wrist_yaw"] {
        assert_eq!(tau[b.joint(name)], 0.0, "{name}");
    }
    assert!(tau[b.joint("l_knee")].abs() > 1.0, "{}", tau[b.joint("l_knee")]);
    assert!(!b.sup.faulted());
}

#[test]
fn a_missing_controlled_joint_is_fatal_and_named() {
    let mut cfg = test_config(LoopMode::Lockstep);
    cfg.model.controlled_joints.push("l_wrist_yaw".into());
    let mut b = Bench::new(cfg);
    // Advertise all but l_wrist_yaw.
    let names: Vec<String> = (0..b.info.len())
        .map(|k| b.info.name(k).to_string())
        .filter(|n| n != "l_wrist_yaw")
        .collect();
    let n = names.len();
    b.info = JointInfo::new(&names, &vec![-1.0; n], &vec![1.0; n], &vec![10.0; n]).unwrap();
    b.state.n = b.info.n;
    b.state.names_checksum = b.info.names_checksum;
    let Err(err) = b.try_tick_with(1, false) else {
        panic!("a missing joint is fatal");
    };
    assert!(err.to_string().contains("[l_wrist_yaw]"), "{err}");
}

/// A joint description whose count is corrupt is reported as a count, not as the bad
/// checksum the names read with that count would give.
#[test]
fn a_corrupt_joint_count_is_named_as_such() {
    let mut b = Bench::new(test_config(LoopMode::Lockstep));
    b.info.n = 1000;
    let Err(err) = b.try_tick_with(1, false) else {
        panic!("a corrupt joint count was accepted");
    };
    let e = err.to_string();
    assert!(
        e.contains("advertises 1000 joints") && !e.contains("checksum"),
        "{e}"
    );
}

#[test]
fn checks_that_fail_delay_the_take_over() {
    let mut b = Bench::lockstep();
    // The feet carry half the weight: the checks keep failing.
    for m in &mut b.ft {
        for x in &mut m.wrench {
            *x *= 0.5;
        }
    }
    for _ in 0..100 {
        b.tick();
    }
    assert_eq!(b.sup.phase(), ControllerState::Checking);
    assert!(b.requests.is_empty(), "no torque request while the checks fail");
    // Restored: the take-over follows checking_s later.
    for m in &mut b.ft {
        for x in &mut m.wrench {
            *x *= 2.0;
        }
    }
    b.run_until(ControllerState::Blending, 100);
    assert_eq!(b.requests, [ControlMode::Torque]);
}

#[test]
fn a_robot_already_in_torque_mode_is_not_taken_over() {
    let mut b = Bench::lockstep();
    b.state.mode = ControlMode::Torque as u32;
    for _ in 0..100 {
        b.tick();
    }
    assert_eq!(b.sup.phase(), ControllerState::Checking);
    assert!(b.requests.is_empty());
}

#[test]
fn stale_states_send_it_safe_with_position_hold() {
    let mut b = Bench::balancing();
    // Lock-step: only a timed-out wait is stale.
    let a = b.tick_with(0, false);
    assert_eq!(b.sup.phase(), ControllerState::Balancing);
    assert_eq!(a.publish, Publish::Nothing);
    let a = b.tick_with(0, true);
    b.assert_safe(SafeReason::StaleInputs);
    assert_eq!(a.mode_request, Some(ControlMode::Position));
    assert!(b.sup.faulted());
    // The robot comes back: answered, but never with torques again.
    let after: Vec<Actions> = (0..20).map(|_| b.tick()).collect();
    assert_eq!(torques(&after), 0);
    assert!(after.iter().all(|a| a.publish == Publish::NoTorque));
    assert_eq!(b.sup.stale_ticks(), 2);
}

#[test]
fn stale_states_in_the_event_loop_count_periods() {
    let mut cfg = test_config(LoopMode::Event);
    cfg.loop_.stale_periods = 3;
    let mut b = Bench::new(cfg);
    b.run_until(ControllerState::Balancing, 400);
    for _ in 0..3 {
        let a = b.tick_with(0, false);
        assert_eq!(
            a.publish,
            Publish::Nothing,
            "event loop: no answer without a state"
        );
        assert_eq!(b.sup.phase(), ControllerState::Balancing);
    }
    b.tick_with(0, false);
    b.assert_safe(SafeReason::StaleInputs);
}

#[test]
fn robot_faults_end_torque_control_but_clipping_does_not() {
    let mut b = Bench::balancing();
    b.state.fault = FAULT_TORQUE_SATURATED;
    assert_eq!(b.tick().publish, Publish::Torque);
    b.state.fault = FAULT_WATCHDOG;
    let a = b.tick();
    b.assert_safe(SafeReason::RobotFault);
    assert_eq!(
        (a.publish, a.mode_request),
        (Publish::NoTorque, Some(ControlMode::Position))
    );
}

#[test]
fn a_law_that_fails_is_a_control_fault() {
    let mut b = Bench::new(infeasible_com_config());
    b.run_until(ControllerState::Safe, 2000);
    b.assert_safe(SafeReason::ControlFault);
    assert_eq!(b.requests.last(), Some(&ControlMode::Position));
}

#[test]
fn a_robot_leaving_torque_mode_ends_torque_control() {
    let mut b = Bench::balancing();
    b.state.mode = ControlMode::Position as u32;
    b.tick();
    b.assert_safe(SafeReason::RobotLeftTorqueMode);
}

#[test]
fn joint_limits_apply_with_their_margin() {
    let model = full_model();
    let knee = model.joint_limits(model.joint_index("l_knee").unwrap());
    let margin = test_config(LoopMode::Lockstep).safety.position_margin;
    let mut b = Bench::balancing();
    let k = b.joint("l_knee");
    b.state.position[k] = knee.upper + 0.5 * margin;
    assert_eq!(b.tick().publish, Publish::Torque, "inside the margin");
    b.state.position[k] = knee.upper + 1.5 * margin;
    b.tick();
    b.assert_safe(SafeReason::JointLimits);
}

#[test]
fn a_joint_too_fast_for_longer_than_its_hold_is_a_limit_violation() {
    let cfg = test_config(LoopMode::Lockstep);
    let (vmax, hold) = (cfg.safety.max_joint_velocity, cfg.safety.max_joint_velocity_s);
    let mut b = Bench::balancing();
    let k = b.joint("r_ankle_roll");
    // An impact's spike (3 states of 1 ms over the limit, then under) is not a fault.
    b.state.velocity[k] = -1.01 * vmax;
    for i in 0..3 {
        assert_eq!(b.tick().publish, Publish::Torque, "spike, state {i}");
    }
    b.state.velocity[k] = 0.0;
    assert_eq!(b.tick().publish, Publish::Torque);
    // A lasting one is, once `max_joint_velocity_s` has passed since it began.
    b.state.velocity[k] = -1.01 * vmax;
    let states = (hold * 1e3).round() as usize;
    assert!(states >= 5, "the test needs a hold of a few states: {hold} s");
    for i in 0..states {
        assert_eq!(b.tick().publish, Publish::Torque, "lasting, state {i}");
    }
    // The state `hold` after the first.
    b.tick();
    b.assert_safe(SafeReason::JointLimits);
}

#[test]
fn an_unanswered_torque_request_times_out_into_safe() {
    let mut b = Bench::lockstep();
    b.answer_modes = false;
    for _ in 0..200 {
        b.tick();
        if b.pending.is_some() {
            break;
        }
    }
    assert_eq!(b.pending, Some(ControlMode::Torque));
    // While the request is in flight the checks pause and nothing is asked again.
    for _ in 0..10 {
        assert_eq!(b.tick().mode_request, None);
    }
    assert_eq!(b.sup.phase(), ControllerState::Checking);
    // The requester gives up after loop.mode_timeout_s.
    b.pending = None;
    b.mode_answer = ModePoll::TimedOut(ControlMode::Torque);
    let a = b.tick();
    b.assert_safe(SafeReason::TorqueModeRefused);
    assert_eq!(a.mode_request, Some(ControlMode::Position));
    assert_eq!(a.publish, Publish::NoTorque);
}

#[test]
fn a_refused_or_failed_torque_request_is_safe_and_asks_for_position_hold() {
    // Refused by the robot; and not even sent, no robot serving the mode service.
    for no_server in [false, true] {
        let mut b = Bench::lockstep();
        b.refuse_torque = !no_server;
        b.no_server = no_server;
        b.run_until(ControllerState::Safe, 200);
        b.assert_safe(SafeReason::TorqueModeRefused);
        assert_eq!(
            b.requests,
            [ControlMode::Torque, ControlMode::Position],
            "no server: {no_server}"
        );
    }
}

#[test]
fn sigterm_stops_balancing_into_position_hold_without_a_fault() {
    let mut b = Bench::balancing();
    assert_eq!(
        b.sup.request_stop(SafeReason::Shutdown),
        Some(ControlMode::Position)
    );
    b.assert_safe(SafeReason::Shutdown);
    assert!(!b.sup.faulted());
    // A second stop asks for nothing more.
    assert_eq!(b.sup.request_stop(SafeReason::DurationElapsed), None);
    b.assert_safe(SafeReason::Shutdown);
    let after: Vec<Actions> = (0..5).map(|_| b.tick()).collect();
    assert_eq!(torques(&after), 0);
}

#[test]
fn too_many_rejected_states_in_a_row_are_safe() {
    let max = test_config(LoopMode::Lockstep).loop_.max_consecutive_rejects;
    let mut b = Bench::balancing();
    let k = b.joint("torso_pitch");
    let good = b.state.position[k];
    // A rejected state now and then is tolerated (and answered with no torque).
    b.state.position[k] = f64::NAN;
    assert_eq!(b.tick().publish, Publish::NoTorque);
    b.state.position[k] = good;
    assert_eq!(b.tick().publish, Publish::Torque);
    b.state.position[k] = f64::NAN;
    for _ in 0..max {
        b.tick();
        assert_eq!(b.sup.phase(), ControllerState::Balancing);
    }
    b.tick();
    b.assert_safe(SafeReason::RejectedInputs);
    assert_eq!(b.sup.rejects().total(), u64::from(max) + 2);
}

#[test]
fn missed_deadlines_end_torque_control_outside_lock_step() {
    let mut cfg = test_config(LoopMode::Periodic);
    cfg.loop_.max_deadline_misses = 2;
    let mut b = Bench::new(cfg);
    // Checking waits while the loop misses deadlines.
    b.window_misses = 3;
    for _ in 0..100 {
        b.tick();
    }
    assert!(b.requests.is_empty());
    b.window_misses = 0;
    b.run_until(ControllerState::Balancing, 400);
    // Commanding: the rule applies at the end of the tick, with this tick's miss.
    b.window_misses = 3;
    let a = b.tick();
    b.assert_safe(SafeReason::DeadlineMisses);
    assert_eq!(a.publish, Publish::Nothing);
}

#[test]
fn missed_deadlines_do_not_count_in_lock_step() {
    let mut b = Bench::balancing();
    b.window_misses = 1000;
    assert_eq!(b.tick().publish, Publish::Torque);
    assert_eq!(b.sup.phase(), ControllerState::Balancing);
}

#[test]
fn another_joint_set_while_controlled_is_safe() {
    let mut b = Bench::balancing();
    let names: Vec<String> = (0..b.info.len() - 1)
        .map(|k| b.info.name(k).to_string())
        .collect();
    let n = names.len();
    b.info = JointInfo::new(&names, &vec![-1.0; n], &vec![1.0; n], &vec![10.0; n]).unwrap();
    b.info_sent = false;
    b.tick();
    b.assert_safe(SafeReason::JointInfoChanged);
}

#[test]
fn a_state_without_its_ft_samples_is_not_answered_before_the_start() {
    let mut b = Bench::lockstep();
    b.lose_left_ft = true;
    let a = b.tick();
    // The lock-step robot republishes it until answered: the law starts from it whole.
    assert_eq!(a.publish, Publish::Nothing);
    assert_eq!(b.sup.phase(), ControllerState::Waiting);
    assert_eq!(b.sup.ft_missing(), 1);
}

/// The F/T calibration of the checks (docs/control-law.md (19)): offsets on the standing
/// robot's foot sensors are found from the legs' joint torques and taken off at take-over;
/// one beyond `safety.max_ft_offset_force` is a failed check, and the take-over waits.
#[test]
fn foot_ft_offsets_are_found_while_checking_and_taken_off_at_take_over() {
    let offsets = [
        [4.0, -3.0, 5.0, 0.3, -0.5, 0.2],
        [-5.0, 2.5, -4.0, -0.4, 0.5, -0.3],
    ];
    let mut b = Bench::lockstep();
    for (m, off) in b.ft.iter_mut().zip(&offsets) {
        for (x, o) in m.wrench.iter_mut().zip(off) {
            *x += o;
        }
    }
    b.run_until(ControllerState::Blending, 1000);
    let found = *b.sup.controller().expect("the law").ft_offsets();
    for foot in 0..2 {
        for c in 0..6 {
            let e = (found[foot][c] - offsets[foot][c]).abs();
            assert!(
                e < 0.05,
                "foot {foot}, component {c}: found {} for {}",
                found[foot][c],
                offsets[foot][c]
            );
        }
    }

    let mut b = Bench::lockstep();
    b.ft[1].wrench[1] += 30.0;
    for _ in 0..200 {
        b.tick();
    }
    assert_eq!(b.sup.phase(), ControllerState::Checking);
    assert!(b.requests.is_empty(), "no torque request with an offset of 30 N");
    // Without the calibration the same robot is taken over (the weight check passes).
    let mut cfg = test_config(LoopMode::Lockstep);
    cfg.safety.ft_calibration = false;
    let mut b = Bench::new(cfg);
    b.ft[1].wrench[1] += 30.0;
    b.run_until(ControllerState::Blending, 1000);
    assert_eq!(b.sup.controller().unwrap().ft_offsets(), &[[0.0; 6]; 2]);
}
