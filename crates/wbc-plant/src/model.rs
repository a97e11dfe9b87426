//! What the plant keeps fixed while it runs: the rigid-body model, the joints' drive
//! parameters and limits, the soles' geometry, the F/T sensors, the integration step and
//! the contact, actuation, sensor and fall parameters (the "model" half of the project's
//! Model/Data rule; what each step changes is in [`crate::data`]).

use wbc_dynamics::{FrameId, FrameKind, Model};

use crate::config::{ContactConfig, FallConfig, KeyError, PlantConfig, PushLimitsConfig, PushRequestsConfig};
use crate::contact::Foot;
use crate::ft::{FtSensorModel, FT_SENSOR_NAMES};
use crate::imu::ImuSensor;
use crate::joints::JointTable;
use crate::plant::PlantError;
use crate::posture::{initial_configuration, InitialPosture};

/// Contact points per foot, times two feet: how many springs carry the robot's weight at
/// rest (the initial sink).
const CONTACT_POINTS: f64 = 8.0;

/// The soft contact's parameters (`[contact]`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContactParams {
    /// Friction coefficient.
    pub mu: f64,
    /// Normal stiffness and damping of each point.
    pub kn: f64,
    pub dn: f64,
    /// Tangential stiffness and damping of each point.
    pub kt: f64,
    pub dt_damp: f64,
    /// Most solves of the active-set loop per integration step.
    pub max_iterations: u32,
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

/// The clock: integration step and publish period.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TimeStep {
    /// Integration step, s, and the same in ns (exact, so that simulated time does not drift).
    pub dt: f64,
    pub dt_ns: u64,
    /// Integration steps per publish period.
    pub substeps: u32,
}

/// The control boards' torque mode: the actuator lag and the command watchdog.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Actuation {
    /// Time constant of the first-order lag from commanded to applied torque, s.
    pub lag: f64,
    pub command_timeout_ns: u64,
    /// A command takes effect this long after it was received, ns.
    pub command_delay_ns: u64,
}

/// The sensors' imperfections that do not change: encoder quantisation, F/T noise levels
/// and offsets.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SensorParams {
    /// Encoder quantum, rad (0: none).
    pub encoder_resolution: f64,
    /// Standard deviation of the joint velocities' noise, rad/s (0: none).
    pub velocity_noise: f64,
    /// Standard deviation of the F/T noise: force, torque.
    pub ft_noise: [f64; 2],
    /// Constant offset of every F/T sensor, [`FT_SENSOR_NAMES`] order.
    pub ft_offset: [[f64; 6]; 4],
}

/// The fixed part of the plant.
#[derive(Debug, Clone)]
pub(crate) struct PlantModel {
    /// The rigid-body model.
    pub multibody: Model,
    pub joints: JointTable,
    /// The soles' geometry (their contact state is in [`crate::data::PlantData`]).
    pub feet: [Foot; 2],
    pub ft: [FtSensorModel; 4],
    pub initial: InitialPosture,
    pub time: TimeStep,
    pub contact: ContactParams,
    pub actuation: Actuation,
    pub fall: FallConfig,
    pub sensors: SensorParams,
    pub push_limits: PushLimitsConfig,
    /// `[push_requests]`: what other processes may ask for on top.
    pub push_requests: PushRequestsConfig,
}

impl PlantModel {
    /// The fixed part of the plant for `multibody` and `config` (checked first), and the
    /// head IMU it places (`None` when disabled): the IMU carries its own noise and last
    /// readings, so the plant keeps it with what each step changes.
    pub fn new(multibody: Model, config: &PlantConfig) -> Result<(Self, Option<ImuSensor>), PlantError> {
        config.check()?;
        let joints = JointTable::new(&multibody, config)?;
        let feet = [
            Foot::new(&multibody, &config.contact, 0)?,
            Foot::new(&multibody, &config.contact, 1)?,
        ];
        let ft = [
            FtSensorModel::new(&multibody, FT_SENSOR_NAMES[0])?,
            FtSensorModel::new(&multibody, FT_SENSOR_NAMES[1])?,
            FtSensorModel::new(&multibody, FT_SENSOR_NAMES[2])?,
            FtSensorModel::new(&multibody, FT_SENSOR_NAMES[3])?,
        ];
        let imu = if config.imu.enabled {
            Some(ImuSensor::new(&multibody, &config.imu)?)
        } else {
            None
        };
        let mut ft_offset = [[0.0; 6]; 4];
        for (name, off) in &config.sensors.ft_offset {
            let i = FT_SENSOR_NAMES.iter().position(|n| n == name).ok_or_else(|| {
                KeyError::new(
                    format!("sensors.ft_offset.{name}"),
                    format!("no such F/T sensor; the plant has {}", FT_SENSOR_NAMES.join(", ")),
                )
            })?;
            ft_offset[i] = *off;
        }
        let contact = ContactParams::from(&config.contact);
        let weight = -multibody.total_mass() * multibody.gravity().z;
        let sink = weight / (CONTACT_POINTS * contact.kn);
        let initial = initial_configuration(&multibody, &config.initial_posture, &feet, sink)?;

        let period_ns = (config.time.publish_period * 1e9).round() as u64;
        let dt_ns = (config.time.step * 1e9).round() as u64;
        // Checked (`TimeConfig::check`): the period is a whole number of steps.
        let substeps = (period_ns / dt_ns) as u32;
        let model = Self {
            multibody,
            joints,
            feet,
            ft,
            initial,
            time: TimeStep {
                dt: dt_ns as f64 * 1e-9,
                dt_ns,
                substeps,
            },
            contact,
            actuation: Actuation {
                lag: config.torque_control.lag,
                command_timeout_ns: (config.torque_control.command_timeout * 1e9).round() as u64,
                command_delay_ns: (config.torque_control.command_delay * 1e9).round() as u64,
            },
            fall: config.fall.clone(),
            sensors: SensorParams {
                encoder_resolution: config.sensors.encoder_resolution,
                velocity_noise: config.sensors.velocity_noise,
                ft_noise: [config.sensors.ft_force_noise, config.sensors.ft_torque_noise],
                ft_offset,
            },
            push_limits: config.push_limits.clone(),
            push_requests: config.push_requests.clone(),
        };
        Ok((model, imu))
    }

    /// The link frame named `name`, and its URDF link index.
    pub fn find_link(&self, name: &str) -> Option<(FrameId, usize)> {
        let m = &self.multibody;
        let link = m.urdf().link_index(name)?;
        let frame = m
            .frames()
            .iter()
            .position(|f| f.kind == FrameKind::Link && f.name == name)?;
        Some((frame, link))
    }
}
