//! The checks of `plant.toml` that need no model: every number within its plausible
//! range ([`RANGES`]: what no emulated iCub would use, so that a typo of a few orders of
//! magnitude is caught when the file is read, with its line, instead of hanging the
//! start-up (a settling time of 1e9 s) or making the simulation diverge), then the rules
//! between keys.

use std::f64::consts::{PI, TAU};

use wbc_config::{sole_interval, KeyError, Range, Table};

use super::*;

/// The plausible range of every number of `plant.toml`.
pub const RANGES: &[Range] = &[
    Range::new("time.publish_period_s", 0.0, 0.1, "s (a control period)").above_min(),
    Range::new("time.step_s", 1e-6, 0.002, "s"),
    Range::new("time.lockstep_timeout_s", 0.0, MAX_WAIT_S, "s").above_min(),
    Range::new("time.lockstep_start_timeout_s", 0.0, MAX_WAIT_S, "s"),
    Range::new("time.joint_info_period_s", 0.0, 3600.0, "s").above_min(),
    Range::new("time.real_time_factor", 0.0, 100.0, "").above_min(),
    Range::new("joints.hold_kp", 0.0, 1e6, "N·m/rad"),
    Range::new("joints.hold_kd", 0.0, 1e4, "N·m·s/rad"),
    Range::new("joints.damping_scale", 0.0, 1e3, ""),
    Range::new("joints.effort_limits.*", 0.0, 1e5, "N·m"),
    Range::new("position_control.kp", 0.0, 1e6, "N·m/rad"),
    Range::new("position_control.kd", 0.0, 1e4, "N·m·s/rad"),
    Range::new("position_control.gains.*.kp", 0.0, 1e6, "N·m/rad"),
    Range::new("position_control.gains.*.kd", 0.0, 1e4, "N·m·s/rad"),
    Range::new("torque_control.lag_s", 0.0, 10.0, "s"),
    Range::new("torque_control.command_timeout_s", 0.0, 10.0, "s").above_min(),
    Range::new("torque_control.command_delay_s", 0.0, 10.0, "s"),
    Range::new("initial_posture.joints.*", -TAU, TAU, "rad"),
    // Settling is simulated before the first state is published: 60 s take a few
    // seconds of wall time, 1e9 s would hang the start-up.
    Range::new("initial_posture.settle_time_s", 0.0, 60.0, "s"),
    Range::new("contact.friction", 0.0, 10.0, ""),
    Range::new("contact.normal_stiffness", 0.0, 1e9, "N/m").above_min(),
    Range::new("contact.normal_damping", 0.0, 1e7, "N·s/m"),
    Range::new("contact.tangential_stiffness", 0.0, 1e9, "N/m").above_min(),
    Range::new("contact.tangential_damping", 0.0, 1e7, "N·s/m"),
    Range::new("contact.max_iterations", 1.0, 1000.0, ""),
    Range::new("contact.sole_x[]", -1.0, 1.0, "m"),
    Range::new("contact.sole_y[]", -1.0, 1.0, "m"),
    Range::new("sensors.seed", 0.0, i64::MAX as f64, ""),
    Range::new("sensors.encoder_resolution", 0.0, 0.1, "rad"),
    Range::new("sensors.velocity_noise", 0.0, 10.0, "rad/s"),
    Range::new("sensors.ft_force_noise", 0.0, 1e3, "N"),
    Range::new("sensors.ft_torque_noise", 0.0, 1e2, "N·m"),
    Range::new("sensors.ft_offset.*[]", -1e4, 1e4, "N or N·m"),
    // What an IMU's data sheet could give, by orders of magnitude beyond the iCub's
    // (0.5° orientation noise, 0.01 rad/s gyro noise and bias, 0.1 m/s²): a value
    // beyond these is a typo, and a gyro bias of 1e300 made the robot fall.
    Range::new("imu.seed", 0.0, i64::MAX as f64, ""),
    Range::new("imu.orientation_noise", 0.0, 0.5, "rad"),
    Range::new("imu.yaw_offset", -TAU, TAU, "rad"),
    Range::new("imu.yaw_drift", -1.0, 1.0, "rad/s"),
    Range::new("imu.gyro_noise", 0.0, 5.0, "rad/s"),
    Range::new("imu.gyro_bias[]", -5.0, 5.0, "rad/s"),
    Range::new("imu.accel_noise", 0.0, 20.0, "m/s²"),
    Range::new("imu.accel_bias[]", -20.0, 20.0, "m/s²"),
    Range::new("fall.base_height_min", -10.0, 10.0, "m"),
    Range::new("fall.max_tilt", 0.0, PI, "rad").above_min(),
    // A push's size and duration are bounded by `[push_limits]` as well (below).
    Range::new("push[].force[]", -1e5, 1e5, "N"),
    Range::new("push[].torque[]", -1e4, 1e4, "N·m"),
    Range::new("push[].start_s", 0.0, 1e6, "s"),
    Range::new("push[].duration_s", 0.0, 3600.0, "s").above_min(),
    Range::new("push_limits.max_force", 0.0, 1e5, "N").above_min(),
    Range::new("push_limits.max_torque", 0.0, 1e4, "N·m").above_min(),
    Range::new("push_limits.max_total_force", 0.0, 1e5, "N").above_min(),
    Range::new("push_limits.max_total_torque", 0.0, 1e4, "N·m").above_min(),
    Range::new("push_limits.max_start_delay_s", 0.0, 86_400.0, "s"),
    Range::new("push_limits.max_duration_s", 0.0, 3_600.0, "s").above_min(),
    Range::new("push_requests.max_force", 0.0, 1e5, "N").above_min(),
    Range::new("push_requests.max_torque", 0.0, 1e4, "N·m").above_min(),
    Range::new("push_requests.max_impulse", 0.0, 1e5, "N·s").above_min(),
    Range::new("push_requests.max_angular_impulse", 0.0, 1e4, "N·m·s").above_min(),
    Range::new("push_requests.window_s", 0.0, 3_600.0, "s"),
];

/// The range tables of the file.
pub const TABLES: &[Table] = &[Table::new("", RANGES)];

impl PlantConfig {
    /// Checks every value that can be checked without the model: the ranges, then the
    /// rules between keys.
    pub fn check(&self) -> Result<(), KeyError> {
        wbc_config::check_config(self, TABLES)?;
        self.channels.check()?;
        self.time.check()?;
        for (i, p) in self.joints.held.iter().enumerate() {
            if p.is_empty() {
                return Err(KeyError::new(format!("joints.held[{i}]"), "empty joint name"));
            }
        }
        let tc = &self.torque_control;
        // A command this late is no command: the watchdog would hold the joints first.
        if tc.command_delay >= tc.command_timeout {
            return Err(KeyError::new(
                "torque_control.command_delay_s",
                format!(
                    "{} s is not shorter than torque_control.command_timeout_s ({} s): every command would arrive \
                     after the watchdog fired",
                    num(tc.command_delay),
                    num(tc.command_timeout)
                ),
            ));
        }
        self.contact.check()?;
        if self.imu.frame.is_empty() {
            return Err(KeyError::new("imu.frame", "empty frame name"));
        }
        let l = &self.push_limits;
        let mut spans = Vec::with_capacity(self.pushes.len());
        for (i, p) in self.pushes.iter().enumerate() {
            p.check(i, l)?;
            let span = p.span();
            if let Err(e) = check_push_total(span, spans.iter().copied(), l) {
                return Err(KeyError::new(format!("push[{i}]"), e.to_string()));
            }
            spans.push(span);
        }
        Ok(())
    }
}

impl TimeConfig {
    fn check(&self) -> Result<(), KeyError> {
        let steps = self.publish_period / self.step;
        let step_ns = self.step * 1e9;
        if (step_ns - step_ns.round()).abs() > 1e-6 || (steps - steps.round()).abs() > 1e-9 * steps.max(1.0) {
            return Err(KeyError::new(
                "time.publish_period_s",
                format!(
                    "must be a whole number of integration steps (time.step_s = {} s, a whole number of ns), got {} s",
                    num(self.step),
                    num(self.publish_period)
                ),
            ));
        }
        Ok(())
    }
}

impl ContactConfig {
    fn check(&self) -> Result<(), KeyError> {
        if self.left_sole == self.right_sole {
            return Err(KeyError::new(
                "contact.right_sole",
                format!("is the same frame as contact.left_sole (`{}`)", self.left_sole),
            ));
        }
        match (self.sole_x, self.sole_y) {
            (Some(x), Some(y)) => {
                sole_interval("contact.sole_x", x)?;
                sole_interval("contact.sole_y", y)
            }
            (None, None) => Ok(()),
            (Some(_), None) => Err(KeyError::new("contact.sole_y", "is needed with contact.sole_x")),
            (None, Some(_)) => Err(KeyError::new("contact.sole_x", "is needed with contact.sole_y")),
        }
    }
}

impl PushConfig {
    /// The `i`-th `[[push]]` against the limits.
    fn check(&self, i: usize, limits: &PushLimitsConfig) -> Result<(), KeyError> {
        let key = |k: &str| format!("push[{i}].{k}");
        if let Err(e) = check_push_size(self.force, self.torque, limits) {
            let k = if matches!(e, PushTooLarge::Force { .. }) {
                "force"
            } else {
                "torque"
            };
            return Err(KeyError::new(key(k), e.to_string()));
        }
        if self.duration > limits.max_duration {
            return Err(KeyError::new(
                key("duration_s"),
                format!(
                    "{} s is longer than push_limits.max_duration_s ({} s)",
                    num(self.duration),
                    num(limits.max_duration)
                ),
            ));
        }
        Ok(())
    }

    /// Its span and magnitudes, for the total check.
    pub(crate) fn span(&self) -> PushSpan {
        let start_ns = (self.start * 1e9).round() as u64;
        let end_ns = start_ns + (self.duration * 1e9).round() as u64;
        PushSpan::new(start_ns, end_ns, self.force, self.torque)
    }
}
