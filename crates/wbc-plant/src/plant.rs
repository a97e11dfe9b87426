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

use std::sync::Arc;

use nalgebra::{DMatrix, DVector, Matrix6, Vector6};
use wbc_dynamics::cholesky::{cholesky_in_place, cholesky_solve_in_place};
use wbc_dynamics::configuration::integrate;
use wbc_dynamics::kinematics::base_motion_columns;
use wbc_dynamics::spatial::{quaternion_xyzw_to_rotation, Force, Motion, Vec3};
use wbc_dynamics::{
    ccrba, crba, frame_jacobian, frame_placement, nonlinear_effects, Data, FrameId, FrameKind, Model,
};
use wbc_ipc::{
    ControlMode, FAULT_BAD_COMMAND, FAULT_FELL, FAULT_POSITION_LIMIT, FAULT_TORQUE_SATURATED, FAULT_WATCHDOG,
};

use crate::config::{ContactConfig, FallConfig, KeyError, PlantConfig};
use crate::contact::{Foot, PointStatus};
use crate::ft::{FtSensorModel, FtSetupError, FT_SENSOR_NAMES};
use crate::imu::{ImuReading, ImuSensor};
use crate::joints::JointTable;
use crate::noise::Gaussian;
use crate::posture::{initial_configuration, InitialPosture};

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

/// Ground truth of the last tick (what only a simulator knows).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Truth {
    pub base_position: [f64; 3],
    pub base_orientation_xyzw: [f64; 4],
    /// Linear velocity of the base origin and angular velocity, world axes.
    pub base_velocity: [f64; 6],
    pub com: [f64; 3],
    pub com_velocity: [f64; 3],
    /// Wrench the floor applies to each foot (left, right) at its sole origin, world axes,
    /// force then torque.
    pub contact_wrench: [[f64; 6]; 2],
    pub sole_position: [[f64; 3]; 2],
    pub contact_points_active: [u32; 2],
    /// Sum of the pushes being applied (force; torques about each link origin), world.
    pub external_wrench: [f64; 6],
    pub fell: bool,
    /// Deepest penetration of a contact point, m (positive below the floor).
    pub max_penetration: f64,
}

/// Running statistics for the summary.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stats {
    pub ticks: u64,
    pub normal_force_sum: [f64; 2],
    /// Largest horizontal displacement of each sole origin since it last touched down, m.
    pub max_slip: [f64; 2],
    pub base_height_min: f64,
    pub base_height_max: f64,
    pub max_penetration: f64,
    pub watchdog_events: u64,
    pub bad_commands: u64,
    pub saturated_commands: u64,
    slip_origin: [Option<[f64; 2]>; 2],
}

#[derive(Debug, Clone, Copy)]
struct ScheduledPush {
    frame: FrameId,
    link: usize,
    force: Vec3,
    torque: Vec3,
    start_ns: u64,
    end_ns: u64,
}

/// Most pushes queued or active at once.
pub const MAX_PUSHES: usize = 64;

#[derive(Debug, Clone, Copy)]
struct ContactParams {
    mu: f64,
    kn: f64,
    dn: f64,
    kt: f64,
    dt_damp: f64,
    max_iterations: u32,
}

impl From<&ContactConfig> for ContactParams {
    fn from(c: &ContactConfig) -> Self {
        Self {
            mu: c.friction,
            kn: c.normal_stiffness,
            dn: c.normal_damping,
            kt: c.tangential_stiffness,
            dt_damp: c.tangential_damping,
            max_iterations: c.max_iterations,
        }
    }
}

/// The emulated robot.
#[derive(Debug, Clone)]
pub struct Plant {
    // Shared so that a step can hold the model while it mutates the rest of the plant.
    model: Arc<Model>,
    data: Data,
    joints: JointTable,
    feet: [Foot; 2],
    ft: [FtSensorModel; 4],
    /// The head IMU; `None` when `imu.enabled` is false.
    imu: Option<ImuSensor>,
    initial: InitialPosture,

    dt: f64,
    dt_ns: u64,
    substeps: u32,
    contact: ContactParams,
    lag: f64,
    command_timeout_ns: u64,
    fall: FallConfig,
    encoder_resolution: f64,
    ft_noise: [f64; 2],
    ft_offset: [[f64; 6]; 4],

    q: Vec<f64>,
    v: DVector<f64>,
    /// Centroidal momentum (linear, angular about the CoM), world axes.
    hg: Vector6<f64>,
    com: Vec3,
    sim_ns: u64,
    tick: u64,
    mode: ControlMode,
    /// Latched faults (watchdog, bad command, fell).
    fault: u32,
    /// Faults of the last tick only (position limit, saturation).
    transient_fault: u32,
    /// The command being applied was clipped at an effort limit.
    command_saturated: bool,
    setpoint: Vec<f64>,
    tau_cmd: Vec<f64>,
    tau_lagged: Vec<f64>,
    tau_actuator: Vec<f64>,
    tau_measured: Vec<f64>,
    last_command_ns: Option<u64>,
    watchdog_from_ns: u64,
    pushes: Vec<ScheduledPush>,
    push_limits: crate::config::PushLimitsConfig,

    // Scratch, sized once.
    a: DMatrix<f64>,
    chol: DMatrix<f64>,
    rhs: DVector<f64>,
    vnext: DVector<f64>,
    tau_push: DVector<f64>,
    q_next: Vec<f64>,
    jac6: DMatrix<f64>,
    body_acc: Vec<Motion>,
    drive_c: Vec<f64>,
    drive_b: Vec<f64>,
    saturated: Vec<i8>,

    // Outputs of the last tick.
    meas_position: Vec<f64>,
    meas_velocity: Vec<f64>,
    meas_torque: Vec<f64>,
    ft_true: [[f64; 6]; 4],
    ft_meas: [[f64; 6]; 4],
    truth: Truth,
    noise: Gaussian,
    stats: Stats,
}

impl Plant {
    /// Builds the plant for `model` and `config`, places the robot in its initial posture
    /// and lets it settle for `initial_posture.settle_time`.
    pub fn new(model: Model, config: &PlantConfig) -> Result<Self, PlantError> {
        config.check()?;
        let joints = JointTable::new(&model, config)?;
        let feet = [
            Foot::new(&model, &config.contact, 0)?,
            Foot::new(&model, &config.contact, 1)?,
        ];
        let ft = [
            FtSensorModel::new(&model, FT_SENSOR_NAMES[0])?,
            FtSensorModel::new(&model, FT_SENSOR_NAMES[1])?,
            FtSensorModel::new(&model, FT_SENSOR_NAMES[2])?,
            FtSensorModel::new(&model, FT_SENSOR_NAMES[3])?,
        ];
        let imu = if config.imu.enabled {
            Some(ImuSensor::new(&model, &config.imu)?)
        } else {
            None
        };
        let mut ft_offset = [[0.0; 6]; 4];
        for (name, off) in &config.sensors.ft_offset {
            let i = FT_SENSOR_NAMES.iter().position(|n| n == name).ok_or_else(|| {
                KeyError::new(
                    &format!("sensors.ft_offset.{name}"),
                    format!("no such F/T sensor; the plant has {}", FT_SENSOR_NAMES.join(", ")),
                )
            })?;
            ft_offset[i] = *off;
        }
        let contact = ContactParams::from(&config.contact);
        let npoints = 8.0;
        let weight = -model.total_mass() * model.gravity().z;
        let sink = weight / (npoints * contact.kn);
        let initial = initial_configuration(&model, &config.initial_posture, &feet, sink)?;

        let substeps = config.time.substeps;
        let period_ns = (config.time.publish_period * 1e9).round() as u64;
        let dt_ns = period_ns / u64::from(substeps);
        let n = model.njoints();
        let nv = model.nv();
        let nadv = joints.advertised.len();
        let data = Data::new(&model);
        let mut pushes = Vec::with_capacity(MAX_PUSHES);
        for (i, p) in config.pushes.iter().enumerate() {
            let (frame, link) = find_link(&model, &p.link).ok_or_else(|| {
                KeyError::new(
                    &format!("push[{i}].link"),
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
        let setpoint: Vec<f64> = initial.q[7..].to_vec();
        let mut plant = Self {
            data,
            joints,
            feet,
            ft,
            imu,
            dt: dt_ns as f64 * 1e-9,
            dt_ns,
            substeps,
            contact,
            lag: config.torque_control.lag,
            command_timeout_ns: (config.torque_control.command_timeout * 1e9).round() as u64,
            fall: config.fall.clone(),
            encoder_resolution: config.sensors.encoder_resolution,
            ft_noise: [config.sensors.ft_force_noise, config.sensors.ft_torque_noise],
            ft_offset,
            q: initial.q.clone(),
            v: DVector::zeros(nv),
            hg: Vector6::zeros(),
            com: Vec3::zeros(),
            sim_ns: 0,
            tick: 0,
            mode: ControlMode::Position,
            fault: 0,
            transient_fault: 0,
            command_saturated: false,
            setpoint,
            tau_cmd: vec![0.0; n],
            tau_lagged: vec![0.0; n],
            tau_actuator: vec![0.0; n],
            tau_measured: vec![0.0; n],
            last_command_ns: None,
            watchdog_from_ns: 0,
            pushes,
            push_limits: config.push_limits.clone(),
            a: DMatrix::zeros(nv, nv),
            chol: DMatrix::zeros(nv, nv),
            rhs: DVector::zeros(nv),
            vnext: DVector::zeros(nv),
            tau_push: DVector::zeros(nv),
            q_next: vec![0.0; model.nq()],
            jac6: DMatrix::zeros(6, nv),
            body_acc: vec![Motion::ZERO; model.nbodies()],
            drive_c: vec![0.0; n],
            drive_b: vec![0.0; n],
            saturated: vec![0; n],
            meas_position: vec![0.0; nadv],
            meas_velocity: vec![0.0; nadv],
            meas_torque: vec![0.0; nadv],
            ft_true: [[0.0; 6]; 4],
            ft_meas: [[0.0; 6]; 4],
            truth: Truth::default(),
            noise: Gaussian::new(config.sensors.seed),
            stats: Stats::default(),
            initial,
            model: Arc::new(model),
        };
        plant.refresh_momentum();
        if config.initial_posture.settle_time > 0.0 {
            // Scripted pushes are timed from time 0, after settling.
            let pushes = std::mem::take(&mut plant.pushes);
            let ticks = (config.initial_posture.settle_time / config.time.publish_period).round() as u64;
            for _ in 0..ticks {
                plant
                    .step()
                    .map_err(|e| PlantError::Initial(format!("while settling: {e}")))?;
            }
            plant.pushes = pushes;
            plant.sim_ns = 0;
            plant.tick = 0;
            plant.stats = Stats::default();
            plant.fault &= !FAULT_FELL;
            if plant.truth.fell {
                return Err(PlantError::Initial(format!(
                    "the robot falls while settling in its initial posture (base at {:.3} m)",
                    plant.truth.base_position[2]
                )));
            }
        }
        plant.update_outputs();
        Ok(plant)
    }

    // ----- Accessors -----

    pub fn model(&self) -> &Model {
        &self.model
    }

    pub fn joints(&self) -> &JointTable {
        &self.joints
    }

    /// Names of the joints the controller gets, in the order of every per-joint array.
    pub fn advertised_joints(&self) -> Vec<String> {
        self.joints.advertised_names()
    }

    pub fn feet(&self) -> &[Foot; 2] {
        &self.feet
    }

    pub fn ft_sensors(&self) -> &[FtSensorModel; 4] {
        &self.ft
    }

    pub fn initial_posture(&self) -> &InitialPosture {
        &self.initial
    }

    /// Configuration `q` (base position, quaternion xyzw, joints).
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Velocity `ν` (base in body axes, joints).
    pub fn v(&self) -> &[f64] {
        self.v.as_slice()
    }

    pub fn sim_time_ns(&self) -> u64 {
        self.sim_ns
    }

    pub fn sim_time(&self) -> f64 {
        self.sim_ns as f64 * 1e-9
    }

    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Integration step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    pub fn publish_period_ns(&self) -> u64 {
        self.dt_ns * u64::from(self.substeps)
    }

    pub fn mode(&self) -> ControlMode {
        self.mode
    }

    /// `FAULT_*` bits of the state message.
    pub fn fault(&self) -> u32 {
        self.fault | self.transient_fault
    }

    /// Encoder positions of the advertised joints (quantised if configured), rad.
    pub fn joint_positions(&self) -> &[f64] {
        &self.meas_position
    }

    pub fn joint_velocities(&self) -> &[f64] {
        &self.meas_velocity
    }

    /// Joint torques transmitted by the advertised joints (actuator torque minus viscous
    /// friction), N·m.
    pub fn joint_torques(&self) -> &[f64] {
        &self.meas_torque
    }

    /// F/T readings in [`FT_SENSOR_NAMES`] order (noise and offset included).
    pub fn ft_readings(&self) -> &[[f64; 6]; 4] {
        &self.ft_meas
    }

    /// The head IMU (its last reading and the noise-free truth); `None` when disabled.
    pub fn imu(&self) -> Option<&ImuSensor> {
        self.imu.as_ref()
    }

    /// The last IMU sample as published; `None` when the IMU is disabled.
    pub fn imu_reading(&self) -> Option<&ImuReading> {
        self.imu.as_ref().map(ImuSensor::reading)
    }

    /// F/T wrenches without noise and offset.
    pub fn ft_true(&self) -> &[[f64; 6]; 4] {
        &self.ft_true
    }

    pub fn truth(&self) -> &Truth {
        &self.truth
    }

    pub fn stats(&self) -> &Stats {
        &self.stats
    }

    /// Centroidal momentum (linear, angular about the CoM), world axes.
    pub fn momentum(&self) -> Vector6<f64> {
        self.hg
    }

    /// Replaces the state (tests, resets): contact anchors are re-made where the points
    /// touch, the position set points become `q`'s joints.
    pub fn set_state(&mut self, q: &[f64], v: &[f64]) {
        self.q.copy_from_slice(q);
        self.v.copy_from_slice(v);
        self.setpoint.copy_from_slice(&q[7..]);
        for foot in &mut self.feet {
            for p in &mut foot.points {
                p.anchor = None;
                p.status = PointStatus::Free;
            }
        }
        self.refresh_momentum();
        self.update_outputs();
    }

    fn refresh_momentum(&mut self) {
        ccrba(&self.model, &mut self.data, &self.q, self.v.as_slice());
        self.hg = self.data.hg;
        self.com = self.data.com;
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
            ControlMode::Idle => self.mode = ControlMode::Idle,
            ControlMode::Position => self.hold_current_position(),
            ControlMode::Torque => {
                if self.truth.fell {
                    return ModeAnswer {
                        accepted: false,
                        mode: self.mode,
                        fault: self.fault(),
                        refusal: Some(ModeRefusal::Fallen),
                    };
                }
                self.fault &= !(FAULT_WATCHDOG | FAULT_BAD_COMMAND);
                let fresh = self
                    .last_command_ns
                    .is_some_and(|t| self.sim_ns.saturating_sub(t) < self.command_timeout_ns);
                if self.mode != ControlMode::Torque {
                    for &j in &self.joints.advertised {
                        self.tau_lagged[j] = self.tau_actuator[j];
                        if !fresh {
                            self.tau_cmd[j] = self.tau_actuator[j];
                        }
                    }
                }
                self.watchdog_from_ns = self.sim_ns;
                self.mode = ControlMode::Torque;
            }
        }
        ModeAnswer {
            accepted: true,
            mode: self.mode,
            fault: self.fault(),
            refusal: None,
        }
    }

    /// A torque command, one value per advertised joint (N·m). Valid commands are kept
    /// (applied in torque mode, saturated at the effort limits) and feed the watchdog; an
    /// invalid one is refused and, in torque mode, sends the joints to position hold with
    /// [`FAULT_BAD_COMMAND`].
    pub fn command_torques(&mut self, tau: &[f64]) -> Result<(), CommandError> {
        let check = if tau.len() != self.joints.advertised.len() {
            Err(CommandError::WrongLength {
                expected: self.joints.advertised.len(),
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
        let mut saturated = false;
        for (k, &j) in self.joints.advertised.iter().enumerate() {
            let limit = self.joints.joints[j].effort;
            let t = tau[k].clamp(-limit, limit);
            saturated |= t != tau[k];
            self.tau_cmd[j] = t;
        }
        if saturated {
            self.stats.saturated_commands += 1;
        }
        self.command_saturated = saturated;
        self.last_command_ns = Some(self.sim_ns);
        Ok(())
    }

    /// A command that cannot be applied arrived (malformed, or for another joint set):
    /// counted and, in torque mode, the joints go to position hold with
    /// [`FAULT_BAD_COMMAND`].
    pub fn bad_command(&mut self) {
        self.stats.bad_commands += 1;
        if self.mode == ControlMode::Torque {
            self.fault |= FAULT_BAD_COMMAND;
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
        crate::config::check_push_size(force, torque, &self.push_limits)?;
        let (frame, link_index) =
            find_link(&self.model, link).ok_or_else(|| PushError::UnknownLink(link.to_string()))?;
        if self.pushes.len() >= MAX_PUSHES {
            return Err(PushError::TooMany(MAX_PUSHES));
        }
        let start_ns = self.sim_ns.saturating_add(delay_ns);
        self.pushes.push(ScheduledPush {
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
        for &j in &self.joints.advertised {
            self.setpoint[j] = self.q[7 + j];
        }
        self.mode = ControlMode::Position;
    }

    // ----- Time -----

    /// Advances one publish period.
    ///
    /// The watchdog is checked first: in torque mode, when the latest valid command is
    /// `command_timeout` old (or none came within `command_timeout` of the switch), the
    /// joints go to position hold at their current position and [`FAULT_WATCHDOG`] is set.
    pub fn step(&mut self) -> Result<(), StepError> {
        if self.mode == ControlMode::Torque {
            let since = self
                .last_command_ns
                .map_or(self.watchdog_from_ns, |t| t.max(self.watchdog_from_ns));
            if self.sim_ns.saturating_sub(since) >= self.command_timeout_ns {
                self.fault |= FAULT_WATCHDOG;
                self.stats.watchdog_events += 1;
                self.hold_current_position();
            }
        }
        for s in 0..self.substeps {
            self.substep(s + 1 == self.substeps)?;
            self.sim_ns += self.dt_ns;
        }
        self.pushes.retain(|p| p.end_ns > self.sim_ns);
        self.tick += 1;
        self.update_outputs();
        self.update_stats();
        Ok(())
    }

    fn substep(&mut self, last: bool) -> Result<(), StepError> {
        let dt = self.dt;
        let n = self.model.njoints();
        let nv = self.model.nv();
        let model = Arc::clone(&self.model);
        let m: &Model = &model;
        let time = self.sim_ns as f64 * 1e-9;
        crba(m, &mut self.data, &self.q);
        nonlinear_effects(m, &mut self.data, &self.q, self.v.as_slice());

        // Contact points at the current position.
        let cp = self.contact;
        for foot in &mut self.feet {
            let x = frame_placement(m, &self.data, foot.sole_frame);
            frame_jacobian(m, &self.data, foot.sole_frame, &mut self.jac6);
            for p in &mut foot.points {
                let pos = x.transform_point(&p.local);
                let r = pos - x.translation;
                p.position = pos;
                for (c, &col) in foot.columns.iter().enumerate() {
                    let lin = Vec3::new(self.jac6[(0, col)], self.jac6[(1, col)], self.jac6[(2, col)]);
                    let ang = Vec3::new(self.jac6[(3, col)], self.jac6[(4, col)], self.jac6[(5, col)]);
                    let pj = lin + ang.cross(&r);
                    p.jac[(0, c)] = pj.x;
                    p.jac[(1, c)] = pj.y;
                    p.jac[(2, c)] = pj.z;
                }
                if pos.z < 0.0 {
                    let a = *p.anchor.get_or_insert([pos.x, pos.y]);
                    p.status = PointStatus::Stick;
                    p.f0 = Vec3::new(cp.kt * (a[0] - pos.x), cp.kt * (a[1] - pos.y), -cp.kn * pos.z);
                } else {
                    p.anchor = None;
                    p.status = PointStatus::Free;
                    p.f0 = Vec3::zeros();
                }
                p.force = Vec3::zeros();
            }
        }

        // Pushes active during this step, as generalised forces.
        self.tau_push.fill(0.0);
        let t_ns = self.sim_ns;
        for push in self
            .pushes
            .iter()
            .filter(|p| p.start_ns <= t_ns && t_ns < p.end_ns)
        {
            frame_jacobian(m, &self.data, push.frame, &mut self.jac6);
            for col in 0..nv {
                let mut s = 0.0;
                for r in 0..3 {
                    s += self.jac6[(r, col)] * push.force[r] + self.jac6[(3 + r, col)] * push.torque[r];
                }
                self.tau_push[col] += s;
            }
        }

        // Exact discretisation of the first-order lag τ̇ = (τ_cmd − τ) / T, one update per
        // integration step.
        let alpha = if self.lag > 0.0 {
            1.0 - (-dt / self.lag).exp()
        } else {
            1.0
        };
        if self.mode == ControlMode::Torque {
            for &j in &self.joints.advertised {
                self.tau_lagged[j] += alpha * (self.tau_cmd[j] - self.tau_lagged[j]);
            }
        }
        // Which PDs sit on their effort limit is decided afresh by each step's active set.
        self.saturated.fill(0);

        let mut iterations = 0;
        loop {
            iterations += 1;
            fill_drives(
                &self.joints,
                self.mode,
                dt,
                &self.q,
                &self.setpoint,
                &self.tau_lagged,
                &self.saturated,
                &mut self.drive_c,
                &mut self.drive_b,
            );
            // Matrix and right-hand side.
            self.a.copy_from(&self.data.mass_matrix);
            self.rhs.gemv(1.0, &self.data.mass_matrix, &self.v, 0.0);
            for k in 0..nv {
                self.rhs[k] += dt * (self.tau_push[k] - self.data.nle[k]);
            }
            for j in 0..n {
                let jp = &self.joints.joints[j];
                self.a[(6 + j, 6 + j)] += dt * (self.drive_b[j] + jp.damping);
                self.rhs[6 + j] += dt * self.drive_c[j];
            }
            let wn = cp.dn + dt * cp.kn;
            let wt = cp.dt_damp + dt * cp.kt;
            for foot in &self.feet {
                let cols = &foot.columns;
                for p in &foot.points {
                    let (w, f0) = match p.status {
                        PointStatus::Stick => ([wt, wt, wn], p.f0),
                        PointStatus::Slide => (
                            [0.0, 0.0, wn],
                            Vec3::new(p.slide_force[0], p.slide_force[1], p.f0.z),
                        ),
                        PointStatus::Free | PointStatus::Released => continue,
                    };
                    for (ca, &ia) in cols.iter().enumerate() {
                        self.rhs[ia] +=
                            dt * (p.jac[(0, ca)] * f0.x + p.jac[(1, ca)] * f0.y + p.jac[(2, ca)] * f0.z);
                        for (cb, &ib) in cols.iter().enumerate() {
                            let s = w[0] * p.jac[(0, ca)] * p.jac[(0, cb)]
                                + w[1] * p.jac[(1, ca)] * p.jac[(1, cb)]
                                + w[2] * p.jac[(2, ca)] * p.jac[(2, cb)];
                            self.a[(ia, ib)] += dt * s;
                        }
                    }
                }
            }
            self.chol.copy_from(&self.a);
            if cholesky_in_place(&mut self.chol).is_err() {
                return Err(StepError::Diverged {
                    time,
                    reason: "the step matrix is not positive definite",
                });
            }
            self.vnext.copy_from(&self.rhs);
            cholesky_solve_in_place(&self.chol, &mut self.vnext);
            if self.vnext.iter().any(|x| !x.is_finite()) {
                return Err(StepError::Diverged {
                    time,
                    reason: "non-finite velocity",
                });
            }

            // Forces of this solve, and what must change for the next one.
            let mut changed = false;
            for foot in &mut self.feet {
                let cols = &foot.columns;
                for p in &mut foot.points {
                    let (w, f0) = match p.status {
                        PointStatus::Stick => ([wt, wt, wn], p.f0),
                        PointStatus::Slide => (
                            [0.0, 0.0, wn],
                            Vec3::new(p.slide_force[0], p.slide_force[1], p.f0.z),
                        ),
                        PointStatus::Free | PointStatus::Released => {
                            p.force = Vec3::zeros();
                            continue;
                        }
                    };
                    let mut vel = Vec3::zeros();
                    for (c, &col) in cols.iter().enumerate() {
                        let x = self.vnext[col];
                        vel.x += p.jac[(0, c)] * x;
                        vel.y += p.jac[(1, c)] * x;
                        vel.z += p.jac[(2, c)] * x;
                    }
                    let f = Vec3::new(f0.x - w[0] * vel.x, f0.y - w[1] * vel.y, f0.z - w[2] * vel.z);
                    p.force = f;
                    if f.z < 0.0 {
                        p.status = PointStatus::Released;
                        changed = true;
                        continue;
                    }
                    let ft = (f.x * f.x + f.y * f.y).sqrt();
                    let limit = cp.mu * f.z;
                    match p.status {
                        PointStatus::Stick if ft > limit => {
                            let s = if ft > 0.0 { limit / ft } else { 0.0 };
                            p.slide_force = [f.x * s, f.y * s];
                            p.status = PointStatus::Slide;
                            changed = true;
                        }
                        PointStatus::Slide => {
                            let old = (p.slide_force[0].powi(2) + p.slide_force[1].powi(2)).sqrt();
                            if (old - limit).abs() > 1e-9 * (1.0 + limit) {
                                let s = if old > 0.0 { limit / old } else { 0.0 };
                                p.slide_force = [p.slide_force[0] * s, p.slide_force[1] * s];
                                changed = true;
                            }
                        }
                        _ => {}
                    }
                }
            }
            for j in 0..n {
                let jp = &self.joints.joints[j];
                if self.saturated[j] != 0 || self.drive_b[j] == 0.0 || jp.advertised.is_none() {
                    continue;
                }
                let tau = self.drive_c[j] - self.drive_b[j] * self.vnext[6 + j];
                if tau.abs() > jp.effort {
                    self.saturated[j] = if tau > 0.0 { 1 } else { -1 };
                    changed = true;
                }
            }
            if !changed || iterations >= cp.max_iterations {
                break;
            }
        }

        // Joint torques of the solve (drive_c/drive_b are those of the last solve).
        for j in 0..n {
            let tau = self.drive_c[j] - self.drive_b[j] * self.vnext[6 + j];
            self.tau_actuator[j] = tau;
            self.tau_measured[j] = tau - self.joints.joints[j].damping * self.vnext[6 + j];
        }

        // External wrenches of the step (about the world origin) and their momentum rates.
        let mut total = Force::ZERO;
        let mut foot_wrench = [Force::ZERO; 2];
        for (i, foot) in self.feet.iter().enumerate() {
            for p in &foot.points {
                foot_wrench[i] = foot_wrench[i].add(&Force::new(p.force, p.position.cross(&p.force)));
            }
            total = total.add(&foot_wrench[i]);
        }
        let mut push_total = Force::ZERO;
        let mut push_sum = [0.0; 6];
        for push in self
            .pushes
            .iter()
            .filter(|p| p.start_ns <= t_ns && t_ns < p.end_ns)
        {
            let x = frame_placement(m, &self.data, push.frame).translation;
            push_total = push_total.add(&Force::new(push.force, x.cross(&push.force) + push.torque));
            for r in 0..3 {
                push_sum[r] += push.force[r];
                push_sum[3 + r] += push.torque[r];
            }
        }
        total = total.add(&push_total);

        if last {
            self.measure_ft(&foot_wrench)?;
            for (i, foot) in self.feet.iter().enumerate() {
                let x = frame_placement(m, &self.data, foot.sole_frame);
                let at_sole = foot_wrench[i].about_point(&x.translation);
                self.truth.contact_wrench[i] = at_sole.to_vec6().into();
                self.truth.contact_points_active[i] = foot.active_points();
            }
            self.truth.external_wrench = push_sum;
            let mut deepest: f64 = 0.0;
            for foot in &self.feet {
                for p in &foot.points {
                    deepest = deepest.max(-p.position.z);
                }
            }
            self.truth.max_penetration = deepest;
        }

        // Momentum the step must end with: gravity acts at the CoM, so about the CoM only
        // the contact and push wrenches turn the robot.
        let mass = m.total_mass();
        let about_com = total.about_point(&self.com);
        let mut target = self.hg;
        for r in 0..3 {
            target[r] += dt * (about_com.lin[r] + mass * m.gravity()[r]);
            target[3 + r] += dt * about_com.ang[r];
        }

        integrate(m, &self.q, self.vnext.as_slice(), dt, &mut self.q_next);
        // Semi-implicit Euler conserves momentum only to O(dt): the momentum matrix at q⁺
        // differs from the one the step used. Restoring the discrete balance of momentum
        // with the base velocity (which moves the whole robot and nothing relative to it)
        // makes free flight conserve angular momentum to round-off.
        ccrba(m, &mut self.data, &self.q_next, self.vnext.as_slice());
        let a_base: Matrix6<f64> = self.data.ag.fixed_view::<6, 6>(0, 0).into_owned();
        let delta = target - self.data.hg;
        let Some(dv) = a_base.lu().solve(&delta) else {
            return Err(StepError::Diverged {
                time,
                reason: "singular locked inertia",
            });
        };
        for k in 0..6 {
            self.vnext[k] += dv[k];
        }
        self.hg = target;
        self.com = self.data.com;

        self.q.copy_from_slice(&self.q_next);
        self.v.copy_from(&self.vnext);

        // Sliding points: move the anchor so that the spring holds the force on the cone.
        for foot in &mut self.feet {
            let x = frame_placement(m, &self.data, foot.sole_frame);
            for p in &mut foot.points {
                if p.status == PointStatus::Slide {
                    let pos = x.transform_point(&p.local);
                    p.anchor = Some([pos.x + p.slide_force[0] / cp.kt, pos.y + p.slide_force[1] / cp.kt]);
                }
            }
        }
        Ok(())
    }

    /// F/T wrenches from the Newton–Euler equations of each sensor's child side, with the
    /// accelerations of the step just solved (`self.vnext` before the momentum correction,
    /// so that they are exactly those the contact forces produced).
    fn measure_ft(&mut self, foot_wrench: &[Force; 2]) -> Result<(), StepError> {
        let model = Arc::clone(&self.model);
        let m: &Model = &model;
        let dt = self.dt;
        let cols = base_motion_columns(&self.data.omi[0]);
        let mut a0 = Motion::ZERO;
        for (k, c) in cols.iter().enumerate() {
            a0 = a0.add(&c.scale((self.vnext[k] - self.v[k]) / dt));
        }
        self.body_acc[0] = a0;
        for i in 1..m.nbodies() {
            let p = m.parent(i);
            let qdd = (self.vnext[5 + i] - self.v[5 + i]) / dt;
            let sv = self.data.s[i].scale(self.v[5 + i]);
            self.body_acc[i] = self.body_acc[p]
                .add(&self.data.s[i].scale(qdd))
                .add(&self.data.ov[i].cross_motion(&sv));
        }
        let t_ns = self.sim_ns;
        for (k, sensor) in self.ft.iter().enumerate() {
            let mut ext = Force::ZERO;
            for (i, foot) in self.feet.iter().enumerate() {
                if sensor.child_side[foot.link] {
                    ext = ext.add(&foot_wrench[i]);
                }
            }
            for push in self
                .pushes
                .iter()
                .filter(|p| p.start_ns <= t_ns && t_ns < p.end_ns)
            {
                if sensor.child_side[push.link] {
                    let x = frame_placement(m, &self.data, push.frame).translation;
                    ext = ext.add(&Force::new(push.force, x.cross(&push.force) + push.torque));
                }
            }
            let w = sensor.measure(m, &self.data, &self.body_acc, &ext);
            if w.iter().any(|x| !x.is_finite()) {
                return Err(StepError::Diverged {
                    time: t_ns as f64 * 1e-9,
                    reason: "non-finite F/T wrench",
                });
            }
            self.ft_true[k] = w;
        }
        if let Some(imu) = &mut self.imu {
            imu.sample_acceleration(m, &self.data, &self.body_acc);
        }
        Ok(())
    }

    fn update_outputs(&mut self) {
        let res = self.encoder_resolution;
        let mut limit_fault = false;
        for (k, &j) in self.joints.advertised.iter().enumerate() {
            let q = self.q[7 + j];
            let jp = &self.joints.joints[j];
            limit_fault |= q < jp.lower || q > jp.upper;
            self.meas_position[k] = if res > 0.0 { (q / res).round() * res } else { q };
            self.meas_velocity[k] = self.v[6 + j];
            self.meas_torque[k] = self.tau_measured[j];
        }
        self.transient_fault = 0;
        if limit_fault {
            self.transient_fault |= FAULT_POSITION_LIMIT;
        }
        if self.command_saturated && self.mode == ControlMode::Torque {
            self.transient_fault |= FAULT_TORQUE_SATURATED;
        }
        for k in 0..4 {
            for c in 0..6 {
                let sigma = self.ft_noise[c / 3];
                let noise = if sigma > 0.0 {
                    sigma * self.noise.sample()
                } else {
                    0.0
                };
                self.ft_meas[k][c] = self.ft_true[k][c] + self.ft_offset[k][c] + noise;
            }
        }
        // Placements and motion subspaces in `data` are those of the current q (see below).
        if let Some(imu) = &mut self.imu {
            imu.sample_motion(
                &self.model,
                &self.data,
                self.v.as_slice(),
                self.sim_ns as f64 * 1e-9,
            );
        }
        let q = &self.q;
        let r = quaternion_xyzw_to_rotation([q[3], q[4], q[5], q[6]]);
        let lin = r * Vec3::new(self.v[0], self.v[1], self.v[2]);
        let ang = r * Vec3::new(self.v[3], self.v[4], self.v[5]);
        let t = &mut self.truth;
        t.base_position = [q[0], q[1], q[2]];
        t.base_orientation_xyzw = [q[3], q[4], q[5], q[6]];
        t.base_velocity = [lin.x, lin.y, lin.z, ang.x, ang.y, ang.z];
        t.com = self.com.into();
        let mass = self.model.total_mass();
        t.com_velocity = [self.hg[0] / mass, self.hg[1] / mass, self.hg[2] / mass];
        // Body placements are those of the current q (the momentum correction ran
        // forward kinematics at q⁺).
        for (i, foot) in self.feet.iter().enumerate() {
            t.sole_position[i] = frame_placement(&self.model, &self.data, foot.sole_frame)
                .translation
                .into();
        }
        let tilt = r[(2, 2)].clamp(-1.0, 1.0).acos();
        if q[2] < self.fall.base_height_min || tilt > self.fall.max_tilt {
            t.fell = true;
            self.fault |= FAULT_FELL;
        }
    }

    fn update_stats(&mut self) {
        let s = &mut self.stats;
        let t = &self.truth;
        if s.ticks == 0 {
            s.base_height_min = t.base_position[2];
            s.base_height_max = t.base_position[2];
        }
        s.ticks += 1;
        s.base_height_min = s.base_height_min.min(t.base_position[2]);
        s.base_height_max = s.base_height_max.max(t.base_position[2]);
        s.max_penetration = s.max_penetration.max(t.max_penetration);
        for i in 0..2 {
            s.normal_force_sum[i] += t.contact_wrench[i][2];
            let xy = [t.sole_position[i][0], t.sole_position[i][1]];
            if t.contact_points_active[i] == 0 {
                s.slip_origin[i] = None;
                continue;
            }
            let o = *s.slip_origin[i].get_or_insert(xy);
            let d = ((xy[0] - o[0]).powi(2) + (xy[1] - o[1]).powi(2)).sqrt();
            s.max_slip[i] = s.max_slip[i].max(d);
        }
    }
}

impl Stats {
    /// Mean normal force of each foot over the ticks so far, N.
    pub fn mean_normal_force(&self) -> [f64; 2] {
        if self.ticks == 0 {
            return [0.0; 2];
        }
        let n = self.ticks as f64;
        [self.normal_force_sum[0] / n, self.normal_force_sum[1] / n]
    }
}

/// Constant and velocity parts `(c, b)` of every joint torque `c − b ν⁺` for the drive
/// state (mode, set points, which PDs are clamped at their effort limit).
#[allow(clippy::too_many_arguments)]
fn fill_drives(
    joints: &JointTable,
    mode: ControlMode,
    dt: f64,
    q: &[f64],
    setpoint: &[f64],
    tau_lagged: &[f64],
    saturated: &[i8],
    drive_c: &mut [f64],
    drive_b: &mut [f64],
) {
    for (j, jp) in joints.joints.iter().enumerate() {
        let (c, b) = match (jp.advertised.is_some(), mode) {
            (true, ControlMode::Idle) => (0.0, 0.0),
            (true, ControlMode::Torque) => (tau_lagged[j], 0.0),
            // Held joints and position mode: PD to the set point.
            _ if saturated[j] != 0 => (f64::from(saturated[j]) * jp.effort, 0.0),
            _ => (jp.kp * (setpoint[j] - q[7 + j]), jp.kd + dt * jp.kp),
        };
        drive_c[j] = c;
        drive_b[j] = b;
    }
}

/// The link frame named `name`, and its URDF link index.
fn find_link(model: &Model, name: &str) -> Option<(FrameId, usize)> {
    let link = model.urdf().link_index(name)?;
    let frame = model
        .frames()
        .iter()
        .position(|f| f.kind == FrameKind::Link && f.name == name)?;
    Some((frame, link))
}
