//! The simulation core: floating-base dynamics, soft contacts, actuation, sensors.
//!
//! One [`Plant::step`] advances one publish period (1 ms by default) in `substeps`
//! integration steps. Each integration step is semi-implicit Euler with every stiff force
//! linearised in the new velocity `ν⁺`:
//!
//! ```text
//! (M + dt·Σ Jₖᵀ Wₖ Jₖ + dt·B) ν⁺ = M ν + dt (Sᵀc − h + τ_push + Σ Jₖᵀ fₖ⁰)
//! ```
//!
//! where for every floor contact point `k` the force is `fₖ = fₖ⁰ − Wₖ Jₖ ν⁺` (spring force at
//! the current position `fₖ⁰`, `Wₖ = D + dt K`), and for every joint the torque is
//! `c − b ν⁺` (a PD: `c = kp (q* − q)`, `b = kd + dt kp`; viscous friction adds to `b`;
//! commanded torques are constants `c`). Points whose normal force would pull are dropped,
//! points whose tangential force leaves the friction cone are put on the cone, PD torques
//! beyond the effort limit are clamped, and the system is solved again (an active-set
//! loop, usually one or two solves). Then `q⁺ = q ⊕ dt ν⁺` on SE(3), and the base velocity
//! is corrected so that the total momentum obeys the discrete Newton–Euler equations
//! exactly (`docs/plant.md` explains why).

use nalgebra::Vector6;
use wbc_dynamics::spatial::{quaternion_xyzw_to_rotation, Vec3};
use wbc_dynamics::{ccrba, frame_placement, Model};
use wbc_ipc::{
    ControlMode, FAULT_BAD_COMMAND, FAULT_FELL, FAULT_POSITION_LIMIT, FAULT_TORQUE_SATURATED, FAULT_WATCHDOG,
};

use crate::config::{KeyError, PlantConfig, PushSpan, PushTooLarge};
use crate::contact::{Foot, PointStatus};
use crate::data::{PlantData, ScheduledPush};
pub use crate::data::{Stats, Truth, MAX_PUSHES};
use crate::ft::{FtSensorModel, FtSetupError};
use crate::imu::{ImuReading, ImuSensor};
use crate::joints::JointTable;
use crate::model::PlantModel;
use crate::posture::InitialPosture;
use crate::step::substep;

/// Why a plant could not be built.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    /// A configuration value does not fit the model; the key locates it in the file.
    #[error("{0}")]
    Config(KeyError),
    #[error(transparent)]
    Sensor(#[from] FtSetupError),
    #[error("the initial posture is not simulable: {0}")]
    Initial(String),
}

impl From<KeyError> for PlantError {
    fn from(e: KeyError) -> Self {
        PlantError::Config(e)
    }
}

/// The simulation cannot continue.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    #[error("the simulation diverged at t = {time:.4} s: {reason}")]
    Diverged { time: f64, reason: &'static str },
}

/// A torque command the plant refused (in torque mode it also triggers position hold).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CommandError {
    #[error("the command has {got} torques, the plant advertises {expected} joints")]
    WrongLength { expected: usize, got: usize },
    #[error("torque {index} (advertised order) is {value}")]
    NonFinite { index: usize, value: f64 },
}

/// A push the plant refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PushError {
    #[error("the model has no link `{0}` to push")]
    UnknownLink(String),
    #[error("push force and torque must be finite")]
    NonFinite,
    #[error("{0} pushes are already scheduled, the plant holds at most that many")]
    TooMany(usize),
    #[error(transparent)]
    TooLarge(#[from] crate::config::PushTooLarge),
}

/// Why a mode request was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModeRefusal {
    /// The robot has fallen: no torque control until it is reset.
    Fallen,
}

/// The answer to a mode request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModeAnswer {
    pub accepted: bool,
    /// The mode in force after the request.
    pub mode: ControlMode,
    pub fault: u32,
    pub refusal: Option<ModeRefusal>,
}

/// The emulated robot: what is fixed ([`PlantModel`]: the rigid-body model, joints,
/// soles, sensors, parameters) and what each step changes ([`PlantData`]), apart so that
/// a step reads the one while it writes the other.
#[derive(Debug, Clone)]
pub struct Plant {
    model: PlantModel,
    data: PlantData,
}

impl Plant {
    /// Builds the plant for `model` and `config`, places the robot in its initial posture
    /// and lets it settle for `initial_posture.settle_time`.
    pub fn new(model: Model, config: &PlantConfig) -> Result<Self, PlantError> {
        let (model, imu) = PlantModel::new(model, config)?;
        let pushes = scripted_pushes(&model, config)?;
        let data = PlantData::new(&model, imu, pushes, config.sensors.seed);
        let mut plant = Self { model, data };
        plant.refresh_momentum();
        if config.initial_posture.settle_time > 0.0 {
            let ticks = (config.initial_posture.settle_time / config.time.publish_period).round() as u64;
            plant.settle(ticks)?;
        }
        plant.update_outputs();
        Ok(plant)
    }

    /// Runs `ticks` ticks without the scripted pushes, then starts the clock and the
    /// statistics afresh (scripted pushes are timed from time 0, after settling).
    fn settle(&mut self, ticks: u64) -> Result<(), PlantError> {
        let pushes = std::mem::take(&mut self.data.pushes);
        for _ in 0..ticks {
            self.step()
                .map_err(|e| PlantError::Initial(format!("while settling: {e}")))?;
        }
        let d = &mut self.data;
        d.pushes = pushes;
        d.state.sim_ns = 0;
        d.state.tick = 0;
        d.stats = Stats::default();
        d.drives.fault &= !FAULT_FELL;
        if d.outputs.truth.fell {
            return Err(PlantError::Initial(format!(
                "the robot falls while settling in its initial posture (base at {:.3} m)",
                d.outputs.truth.base_position[2]
            )));
        }
        Ok(())
    }

    // ----- Accessors -----

    pub fn model(&self) -> &Model {
        &self.model.multibody
    }

    pub fn joints(&self) -> &JointTable {
        &self.model.joints
    }

    /// Names of the joints the controller gets, in the order of every per-joint array.
    pub fn advertised_joints(&self) -> Vec<String> {
        self.model.joints.advertised_names()
    }

    pub fn feet(&self) -> &[Foot; 2] {
        &self.model.feet
    }

    pub fn ft_sensors(&self) -> &[FtSensorModel; 4] {
        &self.model.ft
    }

    pub fn initial_posture(&self) -> &InitialPosture {
        &self.model.initial
    }

    /// Configuration `q` (base position, quaternion xyzw, joints).
    pub fn q(&self) -> &[f64] {
        &self.data.state.q
    }

    /// Velocity `ν` (base in body axes, joints).
    pub fn v(&self) -> &[f64] {
        self.data.state.v.as_slice()
    }

    pub fn sim_time_ns(&self) -> u64 {
        self.data.state.sim_ns
    }

    pub fn sim_time(&self) -> f64 {
        self.data.state.sim_ns as f64 * 1e-9
    }

    pub fn tick(&self) -> u64 {
        self.data.state.tick
    }

    /// Integration step, s.
    pub fn dt(&self) -> f64 {
        self.model.time.dt
    }

    /// Integration step, ns.
    pub fn step_ns(&self) -> u64 {
        self.model.time.dt_ns
    }

    pub fn publish_period_ns(&self) -> u64 {
        self.model.time.dt_ns * u64::from(self.model.time.substeps)
    }

    pub fn mode(&self) -> ControlMode {
        self.data.drives.mode
    }

    /// `FAULT_*` bits of the state message.
    pub fn fault(&self) -> u32 {
        self.data.drives.fault | self.data.drives.transient_fault
    }

    /// Encoder positions of the advertised joints (quantised if configured), rad.
    pub fn joint_positions(&self) -> &[f64] {
        &self.data.outputs.position
    }

    pub fn joint_velocities(&self) -> &[f64] {
        &self.data.outputs.velocity
    }

    /// Joint torques transmitted by the advertised joints (actuator torque minus viscous
    /// friction), N·m.
    pub fn joint_torques(&self) -> &[f64] {
        &self.data.outputs.torque
    }

    /// F/T readings in [`FT_SENSOR_NAMES`](crate::FT_SENSOR_NAMES) order (noise and offset
    /// included).
    pub fn ft_readings(&self) -> &[[f64; 6]; 4] {
        &self.data.outputs.ft_meas
    }

    /// The head IMU (its last reading and the noise-free truth); `None` when disabled.
    pub fn imu(&self) -> Option<&ImuSensor> {
        self.data.imu.as_ref()
    }

    /// The last IMU sample as published; `None` when the IMU is disabled.
    pub fn imu_reading(&self) -> Option<&ImuReading> {
        self.data.imu.as_ref().map(ImuSensor::reading)
    }

    /// F/T wrenches without noise and offset.
    pub fn ft_true(&self) -> &[[f64; 6]; 4] {
        &self.data.outputs.ft_true
    }

    pub fn truth(&self) -> &Truth {
        &self.data.outputs.truth
    }

    pub fn stats(&self) -> &Stats {
        &self.data.stats
    }

    /// Centroidal momentum (linear, angular about the CoM), world axes.
    pub fn momentum(&self) -> Vector6<f64> {
        self.data.state.hg
    }

    /// Replaces the state (tests, resets): contact anchors are re-made where the points
    /// touch, the position set points become `q`'s joints.
    pub fn set_state(&mut self, q: &[f64], v: &[f64]) {
        let d = &mut self.data;
        d.state.q.copy_from_slice(q);
        d.state.v.copy_from_slice(v);
        d.drives.setpoint.copy_from_slice(&q[7..]);
        for contact in &mut d.contacts {
            for p in &mut contact.points {
                p.anchor = None;
                p.status = PointStatus::Free;
            }
        }
        self.refresh_momentum();
        self.update_outputs();
    }

    fn refresh_momentum(&mut self) {
        let (d, st) = (&mut self.data.multibody, &mut self.data.state);
        ccrba(&self.model.multibody, d, &st.q, st.v.as_slice());
        st.hg = d.hg;
        st.com = d.com;
    }

    // ----- Inputs -----

    /// Asks for a control mode; answered at once.
    ///
    /// * `Idle`: no actuator torque, only joint friction.
    /// * `Position`: hold the current position with the position-mode PD.
    /// * `Torque`: clears the watchdog and bad-command faults; the latest valid command is
    ///   applied if it is fresher than `command_timeout`, otherwise the current actuator
    ///   torques are held until one arrives (a bumpless switch); the watchdog runs from now.
    pub fn request_mode(&mut self, mode: ControlMode) -> ModeAnswer {
        match mode {
            ControlMode::Idle => self.data.drives.mode = ControlMode::Idle,
            ControlMode::Position => self.hold_current_position(),
            ControlMode::Torque => {
                if self.data.outputs.truth.fell {
                    return ModeAnswer {
                        accepted: false,
                        mode: self.mode(),
                        fault: self.fault(),
                        refusal: Some(ModeRefusal::Fallen),
                    };
                }
                let sim_ns = self.data.state.sim_ns;
                let timeout_ns = self.model.actuation.command_timeout_ns;
                let d = &mut self.data.drives;
                d.fault &= !(FAULT_WATCHDOG | FAULT_BAD_COMMAND);
                let fresh = d
                    .last_command_ns
                    .is_some_and(|t| sim_ns.saturating_sub(t) < timeout_ns);
                if d.mode != ControlMode::Torque {
                    for &j in &self.model.joints.advertised {
                        d.tau_lagged[j] = d.tau_actuator[j];
                        if !fresh {
                            d.tau_cmd[j] = d.tau_actuator[j];
                        }
                    }
                }
                d.watchdog_from_ns = sim_ns;
                d.mode = ControlMode::Torque;
            }
        }
        ModeAnswer {
            accepted: true,
            mode: self.mode(),
            fault: self.fault(),
            refusal: None,
        }
    }

    /// A torque command, one value per advertised joint (N·m). Valid commands are kept
    /// (applied in torque mode, saturated at the effort limits) and feed the watchdog; an
    /// invalid one is refused and, in torque mode, sends the joints to position hold with
    /// [`FAULT_BAD_COMMAND`].
    pub fn command_torques(&mut self, tau: &[f64]) -> Result<(), CommandError> {
        let joints = &self.model.joints;
        let check = if tau.len() != joints.advertised.len() {
            Err(CommandError::WrongLength {
                expected: joints.advertised.len(),
                got: tau.len(),
            })
        } else if let Some((index, &value)) = tau.iter().enumerate().find(|(_, t)| !t.is_finite()) {
            Err(CommandError::NonFinite { index, value })
        } else {
            Ok(())
        };
        if let Err(e) = check {
            self.bad_command();
            return Err(e);
        }
        let delay_ns = self.model.actuation.command_delay_ns;
        let now = self.data.state.sim_ns;
        let d = &mut self.data.drives;
        let saturated = joints
            .advertised
            .iter()
            .zip(tau)
            .any(|(&j, t)| t.abs() > joints.joints[j].effort);
        if saturated {
            self.data.stats.saturated_commands += 1;
        }
        if delay_ns == 0 {
            for (k, &j) in joints.advertised.iter().enumerate() {
                let limit = joints.joints[j].effort;
                d.tau_cmd[j] = tau[k].clamp(-limit, limit);
            }
            d.command_saturated = saturated;
            d.last_command_ns = Some(now);
        } else {
            // On its way to the boards: it takes effect, and feeds the watchdog, later.
            let slot = d.in_transit.push(now + delay_ns, saturated);
            for (k, &j) in joints.advertised.iter().enumerate() {
                let limit = joints.joints[j].effort;
                slot[k] = tau[k].clamp(-limit, limit);
            }
        }
        Ok(())
    }

    /// Puts the commands in transit whose time has come into effect (the newest due one
    /// wins).
    fn deliver_commands(&mut self) {
        let now = self.data.state.sim_ns;
        let joints = &self.model.joints;
        let d = &mut self.data.drives;
        while let Some((due, saturated, tau)) = d.in_transit.pop_due(now) {
            for (k, &j) in joints.advertised.iter().enumerate() {
                d.tau_cmd[j] = tau[k];
            }
            d.command_saturated = saturated;
            d.last_command_ns = Some(due);
        }
    }

    /// Commands received but not yet in effect.
    pub fn commands_in_transit(&self) -> usize {
        self.data.drives.in_transit.len()
    }

    /// A command that cannot be applied arrived (malformed, or for another joint set):
    /// counted and, in torque mode, the joints go to position hold with
    /// [`FAULT_BAD_COMMAND`].
    pub fn bad_command(&mut self) {
        self.data.stats.bad_commands += 1;
        if self.data.drives.mode == ControlMode::Torque {
            self.data.drives.fault |= FAULT_BAD_COMMAND;
            self.hold_current_position();
        }
    }

    /// Pushes `link` with a wrench (world axes, at the link origin) from `delay_ns` after
    /// now, for `duration_ns`.
    pub fn push(
        &mut self,
        link: &str,
        force: [f64; 3],
        torque: [f64; 3],
        delay_ns: u64,
        duration_ns: u64,
    ) -> Result<(), PushError> {
        if force.iter().chain(&torque).any(|x| !x.is_finite()) {
            return Err(PushError::NonFinite);
        }
        let limits = &self.model.push_limits;
        crate::config::check_push_size(force, torque, limits)?;
        let (delay, duration) = (delay_ns as f64 * 1e-9, duration_ns as f64 * 1e-9);
        if delay > limits.max_start_delay {
            return Err(PushTooLarge::StartDelay {
                delay,
                max: limits.max_start_delay,
            }
            .into());
        }
        if duration > limits.max_duration {
            return Err(PushTooLarge::Duration {
                duration,
                max: limits.max_duration,
            }
            .into());
        }
        let (frame, link_index) = self
            .model
            .find_link(link)
            .ok_or_else(|| PushError::UnknownLink(link.to_string()))?;
        if self.data.pushes.len() >= MAX_PUSHES {
            return Err(PushError::TooMany(MAX_PUSHES));
        }
        let start_ns = self.data.state.sim_ns.saturating_add(delay_ns);
        crate::config::check_push_total(
            PushSpan::new(start_ns, start_ns.saturating_add(duration_ns), force, torque),
            self.data
                .pushes
                .iter()
                .map(|p| PushSpan::new(p.start_ns, p.end_ns, p.force.into(), p.torque.into())),
            limits,
        )?;
        // What other processes sent recently, against `[push_requests]`: a request whose
        // span ended more than a window ago can never be summed with a new one.
        let window_ns = (self.model.push_requests.window * 1e9) as u64;
        self.data
            .requests
            .retain(|p| p.end_ns.saturating_add(window_ns) > self.data.state.sim_ns);
        if self.data.requests.len() >= MAX_PUSHES {
            return Err(PushError::TooMany(MAX_PUSHES));
        }
        let span = PushSpan::new(start_ns, start_ns.saturating_add(duration_ns), force, torque);
        crate::config::check_push_request(
            span,
            self.data.requests.iter().copied(),
            &self.model.push_requests,
        )?;
        self.data.requests.push(span);
        self.data.pushes.push(ScheduledPush {
            frame,
            link: link_index,
            force: Vec3::from(force),
            torque: Vec3::from(torque),
            start_ns,
            end_ns: start_ns.saturating_add(duration_ns),
        });
        Ok(())
    }

    fn hold_current_position(&mut self) {
        let d = &mut self.data.drives;
        // A command still on its way must not take effect once the joints hold.
        d.in_transit.clear();
        for &j in &self.model.joints.advertised {
            d.setpoint[j] = self.data.state.q[7 + j];
        }
        d.mode = ControlMode::Position;
    }

    // ----- Time -----

    /// Advances one publish period: [`Plant::step_substep`] until the tick is complete.
    pub fn step(&mut self) -> Result<(), StepError> {
        while !self.step_substep()? {}
        Ok(())
    }

    /// Integration steps per publish period.
    pub fn substeps(&self) -> u32 {
        self.model.time.substeps
    }

    /// Advances one integration step; `true` when it completed a tick, whose outputs
    /// (encoders, F/T, IMU, ground truth) are then those of the new state.
    ///
    /// Before the step, the commands in transit that are due take effect, and the
    /// watchdog is checked: in torque mode, when the latest valid command took effect
    /// `command_timeout` ago (or none came within `command_timeout` of the switch), the
    /// joints go to position hold at their current position and [`FAULT_WATCHDOG`] is set.
    pub fn step_substep(&mut self) -> Result<bool, StepError> {
        self.deliver_commands();
        let d = &mut self.data.drives;
        if d.mode == ControlMode::Torque {
            let since = d
                .last_command_ns
                .map_or(d.watchdog_from_ns, |t| t.max(d.watchdog_from_ns));
            if self.data.state.sim_ns.saturating_sub(since) >= self.model.actuation.command_timeout_ns {
                d.fault |= FAULT_WATCHDOG;
                self.data.stats.watchdog_events += 1;
                self.hold_current_position();
            }
        }
        let time = self.model.time;
        let last = self.data.state.substep + 1 >= time.substeps;
        if self.data.outputs.truth.fell && self.model.fall.rest_after_fall {
            // A fallen robot lies where it fell: the model's only contacts are the soles,
            // so integrating on would sink the body through the floor while its unloaded
            // joints spin up under any torque until the integration diverges (random
            // torques within the effort limits did so 0.4 s after a fall). Time goes on,
            // the state stays that of the fall, at rest.
            self.data.state.v.fill(0.0);
        } else {
            substep(&self.model, &mut self.data, last)?;
        }
        self.data.state.sim_ns += time.dt_ns;
        if !last {
            self.data.state.substep += 1;
            return Ok(false);
        }
        self.data.state.substep = 0;
        let now = self.data.state.sim_ns;
        self.data.pushes.retain(|p| p.end_ns > now);
        self.data.state.tick += 1;
        self.update_outputs();
        self.data.stats.record(&self.data.outputs.truth);
        Ok(true)
    }

    /// What the tick publishes: encoders, joint velocities and torques, the F/T readings,
    /// the IMU, the ground truth, and the faults they raise.
    fn update_outputs(&mut self) {
        self.measure_joints();
        self.measure_ft_noise();
        let (m, d) = (&self.model, &mut self.data);
        // Placements and motion subspaces in `data` are those of the current q (see below).
        if let Some(imu) = &mut d.imu {
            imu.sample_motion(
                &m.multibody,
                &d.multibody,
                d.state.v.as_slice(),
                d.state.sim_ns as f64 * 1e-9,
            );
        }
        self.update_truth();
    }

    /// Encoders (quantised), velocities and transmitted torques of the advertised joints;
    /// the tick's position-limit and saturation faults.
    fn measure_joints(&mut self) {
        let (m, d) = (&self.model, &mut self.data);
        let res = m.sensors.encoder_resolution;
        let sigma_v = m.sensors.velocity_noise;
        let mut limit_fault = false;
        for (k, &j) in m.joints.advertised.iter().enumerate() {
            let q = d.state.q[7 + j];
            let jp = &m.joints.joints[j];
            limit_fault |= q < jp.lower || q > jp.upper;
            d.outputs.position[k] = if res > 0.0 { (q / res).round() * res } else { q };
            let noise = if sigma_v > 0.0 {
                sigma_v * d.velocity_noise.sample()
            } else {
                0.0
            };
            d.outputs.velocity[k] = d.state.v[6 + j] + noise;
            d.outputs.torque[k] = d.drives.tau_measured[j];
        }
        let drives = &mut d.drives;
        drives.transient_fault = 0;
        if limit_fault {
            drives.transient_fault |= FAULT_POSITION_LIMIT;
        }
        if drives.command_saturated && drives.mode == ControlMode::Torque {
            drives.transient_fault |= FAULT_TORQUE_SATURATED;
        }
    }

    /// F/T readings: the true wrenches plus offset and noise.
    fn measure_ft_noise(&mut self) {
        let (s, d) = (&self.model.sensors, &mut self.data);
        for k in 0..4 {
            for c in 0..6 {
                let sigma = s.ft_noise[c / 3];
                let noise = if sigma > 0.0 {
                    sigma * d.noise.sample()
                } else {
                    0.0
                };
                d.outputs.ft_meas[k][c] = d.outputs.ft_true[k][c] + s.ft_offset[k][c] + noise;
            }
        }
    }

    /// The ground truth of the state, and the fall check.
    fn update_truth(&mut self) {
        let (m, d) = (&self.model, &mut self.data);
        let (q, v) = (&d.state.q, &d.state.v);
        let r = quaternion_xyzw_to_rotation([q[3], q[4], q[5], q[6]]);
        let lin = r * Vec3::new(v[0], v[1], v[2]);
        let ang = r * Vec3::new(v[3], v[4], v[5]);
        let t = &mut d.outputs.truth;
        t.base_position = [q[0], q[1], q[2]];
        t.base_orientation_xyzw = [q[3], q[4], q[5], q[6]];
        t.base_velocity = [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z];
        t.com = d.state.com.into();
        let mass = m.multibody.total_mass();
        let hg = &d.state.hg;
        t.com_velocity = [hg[0] / mass, hg[1] / mass, hg[2] / mass];
        // Body placements are those of the current q (the momentum correction ran
        // forward kinematics at q⁺).
        for (i, foot) in m.feet.iter().enumerate() {
            t.sole_position[i] = frame_placement(&m.multibody, &d.multibody, foot.sole_frame)
                .translation
                .into();
        }
        let tilt = r[(2, 2)].clamp(-1.0, 1.0).acos();
        if q[2] < m.fall.base_height_min || tilt > m.fall.max_tilt {
            t.fell = true;
            d.drives.fault |= FAULT_FELL;
        }
    }
}

/// The pushes of the configuration's `[[push]]` tables, located on the model.
fn scripted_pushes(model: &PlantModel, config: &PlantConfig) -> Result<Vec<ScheduledPush>, PlantError> {
    let mut pushes = Vec::with_capacity(MAX_PUSHES);
    for (i, p) in config.pushes.iter().enumerate() {
        let (frame, link) = model.find_link(&p.link).ok_or_else(|| {
            KeyError::new(
                format!("push[{i}].link"),
                format!("the model has no link `{}`", p.link),
            )
        })?;
        if pushes.len() == MAX_PUSHES {
            return Err(KeyError::new("push", format!("at most {MAX_PUSHES} pushes")).into());
        }
        let start_ns = (p.start * 1e9).round() as u64;
        pushes.push(ScheduledPush {
            frame,
            link,
            force: Vec3::from(p.force),
            torque: Vec3::from(p.torque),
            start_ns,
            end_ns: start_ns + (p.duration * 1e9).round() as u64,
        });
    }
    Ok(pushes)
}
