//! The supervisor's log text in one place: why a check failed, why the controller went
//! safe. Every text names the configuration key that sets the threshold, so that an
//! operator reading the log knows what to change.

use wbc_ipc::{ControlMode, ModeRejectReason, ModeResponse, RejectCounters};

use crate::checks::{CheckFailure, RobotProblem, Violation};
use crate::config::{ControllerConfig, LoopMode};

/// `joints`: the law's joint names (the violation's index is into them).
pub fn violation(cfg: &ControllerConfig, joints: &[String], v: &Violation) -> String {
    let name = |k: usize| joints.get(k).map_or("?", |s| s.as_str());
    match *v {
        Violation::Position {
            joint,
            value,
            lower,
            upper,
        } => format!(
            "joint {} at {value:.4} rad, beyond its limits [{lower:.4}, {upper:.4}] by more than \
             safety.position_margin = {} rad",
            name(joint),
            cfg.safety.position_margin
        ),
        Violation::Velocity { joint, value, max } => format!(
            "joint {} moves at {value:.3} rad/s, faster than safety.max_joint_velocity = {max} rad/s",
            name(joint)
        ),
    }
}

/// A failed check during checking. `consecutive_rejects` and `rejects` describe a
/// [`CheckFailure::Rejected`].
pub fn check_failure(
    cfg: &ControllerConfig,
    joints: &[String],
    f: &CheckFailure,
    consecutive_rejects: u32,
    rejects: &RejectCounters,
) -> String {
    match f {
        CheckFailure::RobotFault(bits) => format!("the robot reports faults {bits:#x}"),
        CheckFailure::RobotInTorqueMode => {
            "the robot is in torque mode (a previous controller's command?)".into()
        }
        CheckFailure::Limit(v) => violation(cfg, joints, v),
        CheckFailure::Law(fault) => format!("a dry run of the law fails: {fault}"),
        CheckFailure::Weight { total, expected } => format!(
            "the foot F/T sensors carry {total:.1} N, not the robot's weight {expected:.1} N \
             (± safety.weight_tolerance = {})",
            cfg.safety.weight_tolerance
        ),
        CheckFailure::FootLoad { foot, force, min } => format!(
            "the {} foot carries {force:.1} N, less than safety.min_foot_load ({min:.1} N)",
            if *foot == 0 { "left" } else { "right" }
        ),
        CheckFailure::Deadlines(n) => deadline_misses(cfg, *n),
        CheckFailure::Rejected => {
            format!("{consecutive_rejects} robot messages rejected in a row; {rejects}")
        }
        CheckFailure::FtOffset {
            foot,
            component,
            value,
            max,
        } => {
            let (what, unit, key) = if *component < 3 {
                ("force", "N", "max_ft_offset_force")
            } else {
                ("torque", "N·m", "max_ft_offset_torque")
            };
            format!(
                "the {} foot F/T sensor reads {value:.2} {unit} of {what} along its {} axis beyond what the \
                 legs' joint torques say it carries: more than safety.{key} = {max} {unit} (a broken sensor, \
                 a robot not standing still on both feet, or joint torques that do not match the model)",
                if *foot == 0 { "left" } else { "right" },
                ["x", "y", "z"][component % 3],
            )
        }
    }
}

/// The F/T offsets found at take-over, for the log.
pub fn ft_offsets(offsets: &[[f64; 6]; 2], samples: u32) -> String {
    let one = |o: &[f64; 6]| {
        format!(
            "force [{:.2}, {:.2}, {:.2}] N, torque [{:.3}, {:.3}, {:.3}] N·m",
            o[0], o[1], o[2], o[3], o[4], o[5]
        )
    };
    format!(
        "F/T offsets taken off from now on (mean of {samples} checked states, sensor frames): left foot {}; right foot {}",
        one(&offsets[0]),
        one(&offsets[1])
    )
}

/// Too many missed deadlines in the window.
pub fn deadline_misses(cfg: &ControllerConfig, n: u32) -> String {
    format!(
        "{n} deadlines missed within the last {} s (more than loop.max_deadline_misses = {})",
        cfg.loop_.deadline_window_s, cfg.loop_.max_deadline_misses
    )
}

/// What went wrong with the robot under torque control.
pub fn robot_problem(p: &RobotProblem) -> String {
    match *p {
        RobotProblem::Fault(fault) => {
            format!("the robot reports faults {fault:#x} (1 watchdog, 2 bad command, 16 fell, 32 sensor)")
        }
        RobotProblem::LeftTorqueMode(mode) => {
            format!(
                "the robot switched to {} mode on its own",
                ControlMode::name_of(mode)
            )
        }
    }
}

/// No new state for too long while controlling.
pub fn stale_inputs(cfg: &ControllerConfig, mode: LoopMode, no_state_ticks: u64) -> String {
    match mode {
        LoopMode::Lockstep => format!(
            "no state for loop.lockstep_timeout_s = {} s",
            cfg.loop_.lockstep_timeout_s
        ),
        _ => format!(
            "no new state for {no_state_ticks} periods (loop.stale_periods = {})",
            cfg.loop_.stale_periods
        ),
    }
}

/// Too many rejected states in a row while controlling.
pub fn rejected_inputs(
    cfg: &ControllerConfig,
    consecutive: u32,
    rejects: &RejectCounters,
    ft_missing: u64,
) -> String {
    format!(
        "{consecutive} robot messages rejected in a row (loop.max_consecutive_rejects = {}); {rejects}, {ft_missing} F/T missing",
        cfg.loop_.max_consecutive_rejects,
    )
}

/// The robot's refusal of torque mode.
pub fn torque_refused(r: &ModeResponse) -> String {
    format!(
        "the robot refused torque mode ({}; its mode is {}, faults {:#x})",
        ModeRejectReason::text_of(r.reason),
        ControlMode::name_of(r.mode),
        r.fault
    )
}

/// No answer to the torque-mode request.
pub fn torque_unanswered(cfg: &ControllerConfig) -> String {
    format!(
        "the robot did not answer the torque-mode request within loop.mode_timeout_s = {} s",
        cfg.loop_.mode_timeout_s
    )
}
