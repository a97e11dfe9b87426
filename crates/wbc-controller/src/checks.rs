//! The supervisor's checks, as plain functions of the readings: joint limits and speeds,
//! the robot's own fault bits and mode, and the feet carrying the robot's weight.
//!
//! They decide nothing: the state machine ([`crate::machine`]) turns a failure into
//! "start the checks over" (checking) or "go safe" (blending, balancing).

use wbc_control::ControlFault;
use wbc_ipc::{ControlMode, JointState, FAULT_BAD_COMMAND, FAULT_FELL, FAULT_SENSOR, FAULT_WATCHDOG};

use crate::config::SafetyConfig;

/// Robot fault bits that end torque control. `FAULT_POSITION_LIMIT` is left to the
/// controller's own limit check (with its margin), `FAULT_TORQUE_SATURATED` only means
/// the robot clipped a torque.
pub const FATAL_ROBOT_FAULTS: u32 = FAULT_WATCHDOG | FAULT_BAD_COMMAND | FAULT_FELL | FAULT_SENSOR;

/// Robot fault bits that forbid a take-over. The watchdog and bad-command bits are not
/// among them: before take-over nobody commands torques, so they describe an earlier run.
pub const CHECKING_ROBOT_FAULTS: u32 = FAULT_FELL | FAULT_SENSOR;

/// A joint outside its safe range (index in the law's joint order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Violation {
    Position {
        joint: usize,
        value: f64,
        lower: f64,
        upper: f64,
    },
    Velocity {
        joint: usize,
        value: f64,
        max: f64,
    },
}

/// Why a checking tick did not pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CheckFailure {
    RobotFault(u32),
    RobotInTorqueMode,
    Limit(Violation),
    Law(ControlFault),
    Weight {
        total: f64,
        expected: f64,
    },
    FootLoad {
        foot: usize,
        force: f64,
        min: f64,
    },
    Rejected,
    Deadlines(u32),
    /// A foot F/T offset the calibration cannot explain: larger than
    /// `safety.max_ft_offset_force` or `max_ft_offset_torque` (sensor frame component).
    FtOffset {
        foot: usize,
        component: usize,
        value: f64,
        max: f64,
    },
}

impl CheckFailure {
    /// Same kind of failure (values aside): a failure is logged once per kind.
    pub fn same_kind(&self, other: &CheckFailure) -> bool {
        std::mem::discriminant(self) == std::mem::discriminant(other)
    }
}

/// What is wrong with a robot under torque control.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotProblem {
    /// It reports these [`FATAL_ROBOT_FAULTS`] bits.
    Fault(u32),
    /// It is in this mode (a `ControlMode` as `u32`), not torque.
    LeftTorqueMode(u32),
}

/// Every controlled joint within its limits widened by `safety.position_margin`, and no
/// faster than `safety.max_joint_velocity`. `s`, `ds`, `lower`, `upper` in the law's order.
/// Every position is judged before any speed, so that a position fault is never hidden
/// behind a speed the caller chooses to tolerate for a moment (see [`SpeedGuard`]).
pub fn joint_limits(
    safety: &SafetyConfig,
    s: &[f64],
    ds: &[f64],
    lower: &[f64],
    upper: &[f64],
) -> Result<(), Violation> {
    let margin = safety.position_margin;
    for k in 0..s.len() {
        let (lower, upper) = (lower[k], upper[k]);
        if s[k] < lower - margin || s[k] > upper + margin {
            return Err(Violation::Position {
                joint: k,
                value: s[k],
                lower,
                upper,
            });
        }
    }
    let vmax = safety.max_joint_velocity;
    match (0..s.len()).find(|&k| ds[k].abs() > vmax) {
        Some(k) => Err(Violation::Velocity {
            joint: k,
            value: ds[k],
            max: vmax,
        }),
        None => Ok(()),
    }
}

/// The speed rule while the law runs: a joint over `safety.max_joint_velocity` is a fault
/// only once some joint has stayed over it for `safety.max_joint_velocity_s` of state
/// time. An impact (a released foot slapping back onto the ground: 10 rad/s at the ankle
/// for about 2 ms at 500 Hz) is not a runaway.
#[derive(Debug, Default, Clone, Copy)]
pub struct SpeedGuard {
    /// State time at which the current run of over-speed samples began, s.
    since: Option<f64>,
}

impl SpeedGuard {
    /// Judges one state at time `t` (s): `Err` passes the violation on (a position one at
    /// once, a speed one once it has lasted `hold_s`); `Ok` otherwise.
    pub fn judge(&mut self, t: f64, hold_s: f64, limits: Result<(), Violation>) -> Result<(), Violation> {
        match limits {
            Err(v @ Violation::Velocity { .. }) => {
                let since = *self.since.get_or_insert(t);
                // To a ns: state times are whole ns, their differences in s round.
                if t - since + 1e-9 >= hold_s {
                    Err(v)
                } else {
                    Ok(())
                }
            }
            other => {
                self.since = None;
                other
            }
        }
    }

    /// Forgets a run in progress (a new take-over).
    pub fn reset(&mut self) {
        self.since = None;
    }
}

/// A robot about to be taken over: no fall or sensor fault, not already in torque mode
/// (a previous controller's command?).
pub fn robot_ready(state: &JointState) -> Result<(), CheckFailure> {
    let fault = state.fault & CHECKING_ROBOT_FAULTS;
    if fault != 0 {
        return Err(CheckFailure::RobotFault(fault));
    }
    if state.mode == ControlMode::Torque as u32 {
        return Err(CheckFailure::RobotInTorqueMode);
    }
    Ok(())
}

/// A robot under torque control: no fatal fault, still in torque mode.
pub fn robot_controlled(state: &JointState) -> Result<(), RobotProblem> {
    let fault = state.fault & FATAL_ROBOT_FAULTS;
    if fault != 0 {
        return Err(RobotProblem::Fault(fault));
    }
    if state.mode != ControlMode::Torque as u32 {
        return Err(RobotProblem::LeftTorqueMode(state.mode));
    }
    Ok(())
}

/// The foot F/T offsets of the calibration (left, right; force then torque, sensor frame)
/// are within `safety.max_ft_offset_force` / `max_ft_offset_torque`: a larger one is a
/// broken or unconnected sensor, a robot that is not standing still on both feet, or joint
/// torques that do not match the model, and no subtraction makes such a sensor right.
pub fn ft_offsets(safety: &SafetyConfig, offsets: &[[f64; 6]; 2]) -> Result<(), CheckFailure> {
    for (foot, off) in offsets.iter().enumerate() {
        for (component, &value) in off.iter().enumerate() {
            let max = if component < 3 {
                safety.max_ft_offset_force
            } else {
                safety.max_ft_offset_torque
            };
            if value.abs() > max || !value.is_finite() {
                return Err(CheckFailure::FtOffset {
                    foot,
                    component,
                    value,
                    max,
                });
            }
        }
    }
    Ok(())
}

/// The feet's measured normal forces (N, left then right) carry the robot's `weight`
/// within `safety.weight_tolerance`, each at least `safety.min_foot_load` of it.
pub fn foot_loads(safety: &SafetyConfig, normal: [f64; 2], weight: f64) -> Result<(), CheckFailure> {
    let total = normal[0] + normal[1];
    if (total - weight).abs() > safety.weight_tolerance * weight {
        return Err(CheckFailure::Weight {
            total,
            expected: weight,
        });
    }
    let min = safety.min_foot_load * weight;
    for (foot, &force) in normal.iter().enumerate() {
        if force < min {
            return Err(CheckFailure::FootLoad { foot, force, min });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn safety() -> SafetyConfig {
        SafetyConfig {
            position_margin: 0.05,
            max_joint_velocity: 6.0,
            max_joint_velocity_s: 0.01,
            weight_tolerance: 0.2,
            min_foot_load: 0.1,
            ft_calibration: true,
            max_ft_offset_force: 20.0,
            max_ft_offset_torque: 2.0,
        }
    }

    #[test]
    fn an_ft_offset_beyond_its_bound_is_named_by_foot_and_axis() {
        let s = safety();
        let mut off = [[0.0; 6]; 2];
        off[0] = [19.9, -19.9, 0.0, 1.99, -1.99, 0.0];
        assert!(ft_offsets(&s, &off).is_ok());
        off[1][4] = -2.5;
        assert_eq!(
            ft_offsets(&s, &off),
            Err(CheckFailure::FtOffset {
                foot: 1,
                component: 4,
                value: -2.5,
                max: 2.0
            })
        );
        off[1][4] = 0.0;
        off[1][2] = f64::NAN;
        assert!(matches!(
            ft_offsets(&s, &off),
            Err(CheckFailure::FtOffset {
                foot: 1,
                component: 2,
                ..
            })
        ));
    }

    #[test]
    fn limits_are_widened_by_the_margin_and_speeds_bounded() {
        let (lower, upper) = ([-1.0, -1.0], [1.0, 1.0]);
        let ok = joint_limits(&safety(), &[1.04, -1.04], &[5.9, -5.9], &lower, &upper);
        assert_eq!(ok, Ok(()));
        let far = joint_limits(&safety(), &[0.0, -1.06], &[0.0, 0.0], &lower, &upper);
        assert!(
            matches!(far, Err(Violation::Position { joint: 1, .. })),
            "{far:?}"
        );
        let fast = joint_limits(&safety(), &[0.0, 0.0], &[6.1, 0.0], &lower, &upper);
        assert!(matches!(fast, Err(Violation::Velocity { joint: 0, max, .. }) if max == 6.0));
    }

    #[test]
    fn the_feet_must_carry_the_weight_each_its_share() {
        let s = safety();
        assert_eq!(foot_loads(&s, [160.0, 160.0], 320.0), Ok(()));
        // 30 % light: more than the 20 % tolerance.
        assert!(matches!(
            foot_loads(&s, [112.0, 112.0], 320.0),
            Err(CheckFailure::Weight { .. })
        ));
        // All on the left: the right carries less than 10 %.
        assert!(matches!(
            foot_loads(&s, [300.0, 20.0], 320.0),
            Err(CheckFailure::FootLoad { foot: 1, .. })
        ));
    }

    #[test]
    fn take_over_is_refused_after_a_fall_but_not_after_an_old_watchdog() {
        let mut st = JointState::zeroed();
        st.mode = ControlMode::Position as u32;
        st.fault = FAULT_WATCHDOG;
        assert_eq!(robot_ready(&st), Ok(()));
        st.fault = FAULT_FELL | FAULT_WATCHDOG;
        assert_eq!(robot_ready(&st), Err(CheckFailure::RobotFault(FAULT_FELL)));
        st.fault = 0;
        st.mode = ControlMode::Torque as u32;
        assert_eq!(robot_ready(&st), Err(CheckFailure::RobotInTorqueMode));
        assert_eq!(robot_controlled(&st), Ok(()));
        st.fault = FAULT_WATCHDOG;
        assert_eq!(robot_controlled(&st), Err(RobotProblem::Fault(FAULT_WATCHDOG)));
        st.fault = 0;
        st.mode = ControlMode::Position as u32;
        assert_eq!(
            robot_controlled(&st),
            Err(RobotProblem::LeftTorqueMode(ControlMode::Position as u32))
        );
    }

    #[test]
    fn positions_are_judged_before_any_speed() {
        let cfg = safety();
        // Joint 0 too fast, joint 1 beyond its limit: the position fault is the one told.
        let v = joint_limits(&cfg, &[0.0, 2.0], &[9.0, 0.0], &[-1.0, -1.0], &[1.0, 1.0]).unwrap_err();
        assert!(matches!(v, Violation::Position { joint: 1, .. }), "{v:?}");
        let v = joint_limits(&cfg, &[0.0, 0.0], &[0.0, -7.0], &[-1.0, -1.0], &[1.0, 1.0]).unwrap_err();
        assert!(matches!(v, Violation::Velocity { joint: 1, .. }), "{v:?}");
    }

    #[test]
    fn a_speed_spike_passes_a_lasting_speed_is_a_fault() {
        let fast = || {
            Err(Violation::Velocity {
                joint: 3,
                value: 10.0,
                max: 6.0,
            })
        };
        let hold = 0.01;
        let mut g = SpeedGuard::default();
        // 500 Hz: a 2-sample spike, then back under the limit.
        assert!(g.judge(1.000, hold, fast()).is_ok());
        assert!(g.judge(1.002, hold, fast()).is_ok());
        assert!(g.judge(1.004, hold, Ok(())).is_ok());
        // A run that lasts: a fault once 10 ms have passed since it began, not before.
        for k in 0..5 {
            assert!(
                g.judge(2.0 + 0.002 * k as f64, hold, fast()).is_ok(),
                "sample {k}"
            );
        }
        assert!(g.judge(2.010, hold, fast()).is_err());
        // At 100 Hz: one sample over passes, two in a row are a fault.
        let mut g = SpeedGuard::default();
        assert!(g.judge(3.00, hold, fast()).is_ok());
        assert!(g.judge(3.01, hold, fast()).is_err());
        // hold 0: the first sample over.
        assert!(SpeedGuard::default().judge(4.0, 0.0, fast()).is_err());
        // A position fault is never held back, even inside a run of speeds.
        let mut g = SpeedGuard::default();
        assert!(g.judge(5.000, hold, fast()).is_ok());
        let pos = Err(Violation::Position {
            joint: 0,
            value: 2.0,
            lower: -1.0,
            upper: 1.0,
        });
        assert!(g.judge(5.002, hold, pos).is_err());
    }
}
