//! The checks of `plant.toml` that need no model, one table at a time: signs, then
//! plausible ranges.

use wbc_config::{at_most, finite, non_negative, positive, sole_interval, KeyError};

use super::*;

impl PlantConfig {
    /// Checks every value that can be checked without the model: signs, then plausible
    /// ranges — what no emulated iCub would use. A typo of a few orders of magnitude is
    /// caught when the file is read, with its line, instead of hanging the start-up (a
    /// settling time of 1e9 s) or making the simulation diverge.
    pub fn check(&self) -> Result<(), KeyError> {
        self.channels.check()?;
        self.time.check()?;
        self.joints.check()?;
        self.position_control.check()?;
        let tc = &self.torque_control;
        non_negative("torque_control.lag_s", tc.lag)?;
        non_negative("torque_control.command_delay_s", tc.command_delay)?;
        positive("torque_control.command_timeout_s", tc.command_timeout)?;
        self.initial_posture.check()?;
        self.contact.check()?;
        self.sensors.check()?;
        self.imu.check()?;
        finite("fall.base_height_min", self.fall.base_height_min)?;
        positive("fall.max_tilt", self.fall.max_tilt)?;
        let l = &self.push_limits;
        positive("push_limits.max_force", l.max_force)?;
        positive("push_limits.max_torque", l.max_torque)?;
        positive("push_limits.max_total_force", l.max_total_force)?;
        positive("push_limits.max_total_torque", l.max_total_torque)?;
        non_negative("push_limits.max_start_delay_s", l.max_start_delay)?;
        positive("push_limits.max_duration_s", l.max_duration)?;
        at_most("push_limits.max_total_force", l.max_total_force, 1e5, "N")?;
        at_most("push_limits.max_total_torque", l.max_total_torque, 1e4, "N·m")?;
        at_most("push_limits.max_start_delay_s", l.max_start_delay, 86_400.0, "s")?;
        at_most("push_limits.max_duration_s", l.max_duration, 3_600.0, "s")?;
        let mut spans = Vec::with_capacity(self.pushes.len());
        for (i, p) in self.pushes.iter().enumerate() {
            p.check(i, l)?;
            let span = p.span();
            if let Err(e) = check_push_total(span, spans.iter().copied(), l) {
                return Err(KeyError::new(format!("push[{i}]"), e.to_string()));
            }
            spans.push(span);
        }
        at_most("torque_control.lag_s", tc.lag, 10.0, "s")?;
        at_most("torque_control.command_timeout_s", tc.command_timeout, 10.0, "s")?;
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
        at_most("fall.base_height_min", self.fall.base_height_min, 10.0, "m")?;
        at_most("fall.max_tilt", self.fall.max_tilt, std::f64::consts::PI, "rad")?;
        at_most("push_limits.max_force", l.max_force, 1e5, "N")?;
        at_most("push_limits.max_torque", l.max_torque, 1e4, "N·m")
    }
}

impl TimeConfig {
    fn check(&self) -> Result<(), KeyError> {
        positive("time.publish_period_s", self.publish_period)?;
        if self.publish_period > 0.1 {
            return Err(KeyError::new(
                "time.publish_period_s",
                format!(
                    "{} s is not a control period (at most 0.1 s)",
                    self.publish_period
                ),
            ));
        }
        positive("time.step_s", self.step)?;
        at_most("time.step_s", self.step, 0.002, "s")?;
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
        positive("time.lockstep_timeout_s", self.lockstep_timeout)?;
        positive("time.real_time_factor", self.real_time_factor)?;
        at_most("time.real_time_factor", self.real_time_factor, 100.0, "")?;
        non_negative("time.lockstep_start_timeout_s", self.lockstep_start_timeout)?;
        positive("time.joint_info_period_s", self.joint_info_period)?;
        at_most("time.lockstep_timeout_s", self.lockstep_timeout, MAX_WAIT_S, "s")?;
        at_most(
            "time.lockstep_start_timeout_s",
            self.lockstep_start_timeout,
            MAX_WAIT_S,
            "s",
        )?;
        at_most("time.joint_info_period_s", self.joint_info_period, 3600.0, "s")
    }
}

/// A PD gain pair with its plausible ranges.
fn check_gains(key: &str, kp: f64, kd: f64) -> Result<(), KeyError> {
    non_negative(&format!("{key}kp"), kp)?;
    non_negative(&format!("{key}kd"), kd)?;
    at_most(&format!("{key}kp"), kp, 1e6, "N·m/rad")?;
    at_most(&format!("{key}kd"), kd, 1e4, "N·m·s/rad")
}

impl JointsConfig {
    fn check(&self) -> Result<(), KeyError> {
        check_gains("joints.hold_", self.hold_kp, self.hold_kd)?;
        non_negative("joints.damping_scale", self.damping_scale)?;
        at_most("joints.damping_scale", self.damping_scale, 1e3, "")?;
        for (name, v) in &self.effort_limits {
            let key = format!("joints.effort_limits.{name}");
            non_negative(&key, *v)?;
            at_most(&key, *v, 1e5, "N·m")?;
        }
        for (i, p) in self.held.iter().enumerate() {
            if p.is_empty() {
                return Err(KeyError::new(format!("joints.held[{i}]"), "empty joint name"));
            }
        }
        Ok(())
    }
}

impl PositionControlConfig {
    fn check(&self) -> Result<(), KeyError> {
        check_gains("position_control.", self.kp, self.kd)?;
        for (name, g) in &self.gains {
            check_gains(&format!("position_control.gains.{name}."), g.kp, g.kd)?;
        }
        Ok(())
    }
}

impl PostureConfig {
    fn check(&self) -> Result<(), KeyError> {
        for (name, v) in &self.joints {
            let key = format!("initial_posture.joints.{name}");
            finite(&key, *v)?;
            at_most(&key, *v, 2.0 * std::f64::consts::PI, "rad")?;
        }
        non_negative("initial_posture.settle_time_s", self.settle_time)?;
        // Settling is simulated before the first state is published: 60 s take a few
        // seconds of wall time, 1e9 s would hang the start-up.
        at_most("initial_posture.settle_time_s", self.settle_time, 60.0, "s")
    }
}

impl ContactConfig {
    fn check(&self) -> Result<(), KeyError> {
        non_negative("contact.friction", self.friction)?;
        positive("contact.normal_stiffness", self.normal_stiffness)?;
        non_negative("contact.normal_damping", self.normal_damping)?;
        positive("contact.tangential_stiffness", self.tangential_stiffness)?;
        non_negative("contact.tangential_damping", self.tangential_damping)?;
        if self.max_iterations == 0 {
            return Err(KeyError::new("contact.max_iterations", "must be at least 1"));
        }
        if self.left_sole == self.right_sole {
            return Err(KeyError::new(
                "contact.right_sole",
                format!("is the same frame as contact.left_sole (`{}`)", self.left_sole),
            ));
        }
        match (self.sole_x, self.sole_y) {
            (Some(x), Some(y)) => {
                sole_interval("contact.sole_x", x)?;
                sole_interval("contact.sole_y", y)?;
                at_most("contact.sole_x[0]", x[0], 1.0, "m")?;
                at_most("contact.sole_x[1]", x[1], 1.0, "m")?;
                at_most("contact.sole_y[0]", y[0], 1.0, "m")?;
                at_most("contact.sole_y[1]", y[1], 1.0, "m")?;
            }
            (None, None) => {}
            (Some(_), None) => return Err(KeyError::new("contact.sole_y", "is needed with contact.sole_x")),
            (None, Some(_)) => return Err(KeyError::new("contact.sole_x", "is needed with contact.sole_y")),
        }
        at_most("contact.friction", self.friction, 10.0, "")?;
        at_most("contact.normal_stiffness", self.normal_stiffness, 1e9, "N/m")?;
        at_most("contact.normal_damping", self.normal_damping, 1e7, "N·s/m")?;
        at_most(
            "contact.tangential_stiffness",
            self.tangential_stiffness,
            1e9,
            "N/m",
        )?;
        at_most(
            "contact.tangential_damping",
            self.tangential_damping,
            1e7,
            "N·s/m",
        )?;
        if self.max_iterations > 1000 {
            return Err(KeyError::new("contact.max_iterations", "must be at most 1000"));
        }
        Ok(())
    }
}

impl SensorsConfig {
    fn check(&self) -> Result<(), KeyError> {
        non_negative("sensors.encoder_resolution", self.encoder_resolution)?;
        non_negative("sensors.velocity_noise", self.velocity_noise)?;
        at_most("sensors.velocity_noise", self.velocity_noise, 10.0, "rad/s")?;
        non_negative("sensors.ft_force_noise", self.ft_force_noise)?;
        non_negative("sensors.ft_torque_noise", self.ft_torque_noise)?;
        for (name, off) in &self.ft_offset {
            if off.iter().any(|x| !x.is_finite()) {
                return Err(KeyError::new(
                    format!("sensors.ft_offset.{name}"),
                    "every component must be finite",
                ));
            }
        }
        at_most("sensors.encoder_resolution", self.encoder_resolution, 0.1, "rad")?;
        at_most("sensors.ft_force_noise", self.ft_force_noise, 1e3, "N")?;
        at_most("sensors.ft_torque_noise", self.ft_torque_noise, 1e2, "N·m")?;
        for (name, off) in &self.ft_offset {
            for (i, x) in off.iter().enumerate() {
                at_most(&format!("sensors.ft_offset.{name}[{i}]"), *x, 1e4, "N or N·m")?;
            }
        }
        Ok(())
    }
}

impl ImuConfig {
    fn check(&self) -> Result<(), KeyError> {
        if self.frame.is_empty() {
            return Err(KeyError::new("imu.frame", "empty frame name"));
        }
        non_negative("imu.orientation_noise", self.orientation_noise)?;
        non_negative("imu.gyro_noise", self.gyro_noise)?;
        non_negative("imu.accel_noise", self.accel_noise)?;
        finite("imu.yaw_offset", self.yaw_offset)?;
        finite("imu.yaw_drift", self.yaw_drift)?;
        for (key, b) in [
            ("imu.gyro_bias", self.gyro_bias),
            ("imu.accel_bias", self.accel_bias),
        ] {
            if b.iter().any(|x| !x.is_finite()) {
                return Err(KeyError::new(key, "every component must be finite"));
            }
        }
        // What an IMU's data sheet could give, by orders of magnitude beyond the iCub's
        // (0.5° orientation noise, 0.01 rad/s gyro noise and bias, 0.1 m/s²): a value
        // beyond these is a typo, and a gyro bias of 1e300 made the robot fall.
        at_most("imu.orientation_noise", self.orientation_noise, 0.5, "rad")?;
        at_most("imu.gyro_noise", self.gyro_noise, 5.0, "rad/s")?;
        at_most("imu.accel_noise", self.accel_noise, 20.0, "m/s²")?;
        at_most(
            "imu.yaw_offset",
            self.yaw_offset,
            2.0 * std::f64::consts::PI,
            "rad",
        )?;
        at_most("imu.yaw_drift", self.yaw_drift, 1.0, "rad/s")?;
        for (key, b, max, unit) in [
            ("imu.gyro_bias", self.gyro_bias, 5.0, "rad/s"),
            ("imu.accel_bias", self.accel_bias, 20.0, "m/s²"),
        ] {
            for x in b {
                at_most(key, x, max, unit)?;
            }
        }
        Ok(())
    }
}

impl PushConfig {
    /// The `i`-th `[[push]]` against the limits.
    fn check(&self, i: usize, limits: &PushLimitsConfig) -> Result<(), KeyError> {
        let key = |k: &str| format!("push[{i}].{k}");
        if self.force.iter().chain(&self.torque).any(|x| !x.is_finite()) {
            return Err(KeyError::new(key("force"), "force and torque must be finite"));
        }
        if let Err(e) = check_push_size(self.force, self.torque, limits) {
            let k = if matches!(e, PushTooLarge::Force { .. }) {
                "force"
            } else {
                "torque"
            };
            return Err(KeyError::new(key(k), e.to_string()));
        }
        non_negative(&key("start_s"), self.start)?;
        positive(&key("duration_s"), self.duration)?;
        at_most(&key("start_s"), self.start, 1e6, "s")?;
        at_most(
            &key("duration_s"),
            self.duration,
            limits.max_duration,
            "s (push_limits.max_duration_s)",
        )
    }

    /// Its span and magnitudes, for the total check.
    pub(crate) fn span(&self) -> PushSpan {
        let start_ns = (self.start * 1e9).round() as u64;
        let end_ns = start_ns + (self.duration * 1e9).round() as u64;
        PushSpan::new(start_ns, end_ns, self.force, self.torque)
    }
}
