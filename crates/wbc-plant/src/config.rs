//! `config/plant.toml`: every parameter of the emulated robot.
//!
//! The rules of every wbc configuration file hold ([`wbc_config`]): every table rejects
//! unknown keys, and every error names the file, the line, the column and the key
//! (`config/plant.toml:42:1: contact.friction: must be a finite number ≥ 0, got -0.5`).
//! Checks that need the model (joint names, links, patterns) happen in
//! [`crate::Plant::new`], which reports the key path; [`LoadedConfig::error`] turns that
//! path back into a line. Durations end in `_s`; the names they had before are refused
//! with the new one ([`RENAMED`]).
//!
//! Every key but `model` has a default, so an empty file gives the robot that
//! `docs/plant.md` describes; without a file at all the model is the shipped one, from
//! the current directory (a checkout's root).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
pub use wbc_config::{num, ChannelsConfig, ConfigError, KeyError};
use wbc_config::{KeyStyle, Renamed, Source};

/// How the plant paces its ticks (`time.mode`, or `--mode`: the same names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum TimeMode {
    /// One tick per publish period of wall-clock time (absolute-time sleeps).
    Realtime,
    /// After each state, wait for the torque command that answers it.
    Lockstep,
    /// As fast as possible.
    Fast,
}

impl TimeMode {
    /// The name used in the configuration and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            TimeMode::Realtime => "realtime",
            TimeMode::Lockstep => "lockstep",
            TimeMode::Fast => "fast",
        }
    }
}

/// The whole plant configuration.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// URDF of the robot, relative to the configuration file's directory. Required in a
    /// file (no default could know where the file is put); without a file, the shipped
    /// [`SHIPPED_MODEL`] in the current directory.
    pub model: Option<PathBuf>,
    /// Load a `model` whose link inertias violate the triangle inequality (no rigid body
    /// has them; some official iCub models do, by rounding), with a warning, instead of
    /// refusing it.
    pub allow_nonphysical_inertia: bool,
    pub channels: ChannelsConfig,
    pub time: TimeConfig,
    pub joints: JointsConfig,
    pub position_control: PositionControlConfig,
    pub torque_control: TorqueControlConfig,
    pub initial_posture: PostureConfig,
    pub contact: ContactConfig,
    pub sensors: SensorsConfig,
    pub imu: ImuConfig,
    pub fall: FallConfig,
    /// Scripted pushes, `[[push]]` tables.
    #[serde(rename = "push")]
    pub pushes: Vec<PushConfig>,
    pub push_limits: PushLimitsConfig,
    pub push_requests: PushRequestsConfig,
}

/// `[push_limits]`: what the plant takes in pushes (scripted or requested), each and in
/// total. A push far beyond what a person or an obstacle exerts only makes the simulation
/// diverge, and so do many acceptable ones at once; a push scheduled far ahead, or for
/// ever, only holds one of the plant's [`crate::MAX_PUSHES`] slots.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PushLimitsConfig {
    /// Largest force magnitude, N (default 1000 N, three times the iCub's weight).
    pub max_force: f64,
    /// Largest torque magnitude, N·m (default 100 N·m, the weight on a 0.3 m lever).
    pub max_torque: f64,
    /// Largest sum of the force magnitudes of the pushes applied at one time, N (default
    /// 1000 N: the largest single push).
    pub max_total_force: f64,
    /// Largest sum of their torque magnitudes, N·m (default 100 N·m).
    pub max_total_torque: f64,
    /// Latest start a requested push may ask for, s from now (default 60 s).
    #[serde(rename = "max_start_delay_s")]
    pub max_start_delay: f64,
    /// Longest push, s (default 10 s).
    #[serde(rename = "max_duration_s")]
    pub max_duration: f64,
}

impl Default for PushLimitsConfig {
    fn default() -> Self {
        Self {
            max_force: 1000.0,
            max_torque: 100.0,
            max_total_force: 1000.0,
            max_total_torque: 100.0,
            max_start_delay: 60.0,
            max_duration: 10.0,
        }
    }
}

/// `[push_requests]`: what the plant takes from other processes over
/// `{robot}/sim/push:i` (`wbc-probe push`, `serve --accept-push`, any process of the
/// user), on top of `[push_limits]`. Any local process of the user can send pushes, so by
/// default they are held to what the emulated iCub was measured to survive standing and
/// on the one-foot plan (README, "Pushes other processes may send"): a request cannot fell
/// the robot, alone or with the others sent close to it. A lab that wants to push harder
/// from outside raises these; the plant's own `[[push]]` tables are the operator's
/// experiment and are bounded by `[push_limits]` only.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PushRequestsConfig {
    /// Largest force magnitude of a requested push, N (default 100 N).
    pub max_force: f64,
    /// Largest torque magnitude, N·m (default 2 N·m: a torque about the vertical is the
    /// hardest push to stand on one foot; 5 N·m for 0.1 s spun the arms past the
    /// controller's joint-speed limit).
    pub max_torque: f64,
    /// Largest linear impulse, N·s: the force magnitudes × durations of a request and of
    /// every other request whose span comes within `window_s` of it, summed (default 2 N·s).
    pub max_impulse: f64,
    /// The same for the torques, N·m·s (default 0.2 N·m·s).
    pub max_angular_impulse: f64,
    /// Requests whose spans come closer than this are summed, s (default 2 s: the time
    /// the robot takes to settle after a push).
    #[serde(rename = "window_s")]
    pub window: f64,
}

impl Default for PushRequestsConfig {
    fn default() -> Self {
        Self {
            max_force: 100.0,
            max_torque: 2.0,
            max_impulse: 2.0,
            max_angular_impulse: 0.2,
            window: 2.0,
        }
    }
}

/// `[time]`
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimeConfig {
    /// Period of the published state, s (1 kHz by default; the iCub's YARP servers
    /// publish every 10 ms). A whole number of integration steps.
    #[serde(rename = "publish_period_s")]
    pub publish_period: f64,
    /// Integration step of the physics, s, whatever the publish period: a robot's state
    /// published less often does not make its physics coarser.
    #[serde(rename = "step_s")]
    pub step: f64,
    /// Pacing; `--mode` overrides it.
    pub mode: TimeMode,
    /// Lock-step: wall-clock time without an answer after which the plant falls back to
    /// real-time pacing, s.
    #[serde(rename = "lockstep_timeout_s")]
    pub lockstep_timeout: f64,
    /// Lock-step: how long to wait for the very first answer, s; 0 waits forever.
    #[serde(rename = "lockstep_start_timeout_s")]
    pub lockstep_start_timeout: f64,
    /// Period of the republished joint description, s of simulated time.
    #[serde(rename = "joint_info_period_s")]
    pub joint_info_period: f64,
    /// Real-time mode: simulated seconds per wall-clock second (0.5 = half speed), for a
    /// machine that cannot hold real time with everything else it runs.
    pub real_time_factor: f64,
}

/// `[joints]`
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointsConfig {
    /// Joints (names or `*` patterns) the controller does not get: held at their initial
    /// position by the plant's internal position control, and not advertised.
    pub held: Vec<String>,
    /// Gains of the internal position control of the held joints.
    pub hold_kp: f64,
    pub hold_kd: f64,
    /// Multiplies the URDF `<dynamics damping>` of every joint (viscous friction, present
    /// in every mode); 0 removes it.
    pub damping_scale: f64,
    /// Effort limits replacing the URDF's, N·m, by joint name or `*` pattern.
    pub effort_limits: BTreeMap<String, f64>,
}

/// PD gains of one joint.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    /// N·m/rad
    pub kp: f64,
    /// N·m·s/rad
    pub kd: f64,
}

/// `[position_control]`: the `position` mode of the exposed joints.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PositionControlConfig {
    pub kp: f64,
    pub kd: f64,
    /// Per-joint gains, by joint name or `*` pattern.
    pub gains: BTreeMap<String, Gains>,
}

/// `[torque_control]`
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TorqueControlConfig {
    /// Time constant of a first-order lag between command and joint torque, s; 0: none.
    #[serde(rename = "lag_s")]
    pub lag: f64,
    /// Watchdog: simulated time without a fresh valid command after which the joints go
    /// to position hold, s.
    #[serde(rename = "command_timeout_s")]
    pub command_timeout: f64,
    /// Transport delay: a torque command takes effect this long after the plant received
    /// it (simulated time, also in lock-step, where a command is received at the time of
    /// the state it answers), s; 0: at once.
    #[serde(rename = "command_delay_s")]
    pub command_delay: f64,
}

/// `[initial_posture]`
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PostureConfig {
    /// Joint positions, rad, by name; joints not listed start at 0 (clamped into limits).
    pub joints: BTreeMap<String, f64>,
    /// Adjust each ankle's pitch and roll so that its sole is exactly level.
    pub level_soles: bool,
    /// Simulated time spent settling in position mode before time 0, s.
    #[serde(rename = "settle_time_s")]
    pub settle_time: f64,
}

/// `[contact]`
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactConfig {
    /// Sole frames of the left and right foot (z up, the contact surface).
    pub left_sole: String,
    pub right_sole: String,
    /// Why the soles are not checked to be feet, if they must not be: non-empty skips
    /// `wbc_dynamics::check_sole_frame` (logged). Empty: each must be a foot.
    pub sole_frame_reason: String,
    /// Coulomb friction coefficient μ.
    pub friction: f64,
    /// Normal spring of each corner point, N/m.
    pub normal_stiffness: f64,
    /// Normal damper of each corner point, N·s/m.
    pub normal_damping: f64,
    /// Tangential (sticking) spring of each corner point, N/m.
    pub tangential_stiffness: f64,
    /// Tangential damper of each corner point, N·s/m.
    pub tangential_damping: f64,
    /// Most re-solves per step while contact points lift off or start sliding.
    pub max_iterations: u32,
    /// The sole rectangle of the left foot in its sole frame, m: x heel to toe, y inner to
    /// outer edge, as the controller's `control.estimator.sole_x`/`sole_y` (the right foot
    /// mirrors it, y negated). Both or neither; absent, each sole is its foot's collision
    /// box. For a model whose feet have mesh collisions (`iCubGenova11`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sole_x: Option<[f64; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sole_y: Option<[f64; 2]>,
}

/// `[sensors]`
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorsConfig {
    /// Seed of the noise generator (the same seed gives the same noise).
    pub seed: u64,
    /// Encoder resolution, rad; 0: exact positions.
    pub encoder_resolution: f64,
    /// Standard deviation of the white noise on the joint velocities, rad/s (a robot's
    /// boards estimate them from the encoders); 0: exact.
    pub velocity_noise: f64,
    /// Standard deviation of the F/T force noise, N.
    pub ft_force_noise: f64,
    /// Standard deviation of the F/T torque noise, N·m.
    pub ft_torque_noise: f64,
    /// Constant offsets (force then torque, sensor frame) by sensor name
    /// (`l_foot_ft`, `r_foot_ft`, `l_leg_ft`, `r_leg_ft`).
    pub ft_offset: BTreeMap<String, [f64; 6]>,
}

/// `[imu]`: the head IMU (the iCub's `head_imu_0`), see [`crate::imu`].
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuConfig {
    /// Publish `{robot}/head/inertials/measures:o`; `false` emulates a robot (or a
    /// bridge) without an IMU.
    pub enabled: bool,
    /// The sensor frame in the model.
    pub frame: String,
    /// Seed of the IMU's own noise generator.
    pub seed: u64,
    /// Standard deviation of a random rotation of each orientation sample, rad.
    pub orientation_noise: f64,
    /// Yaw of the IMU's world frame about gravity at time 0, rad (an IMU without a
    /// magnetometer starts with an arbitrary heading).
    pub yaw_offset: f64,
    /// Rate at which that yaw drifts, rad/s.
    pub yaw_drift: f64,
    /// Standard deviation of the gyroscope's white noise, rad/s.
    pub gyro_noise: f64,
    /// Constant gyroscope bias, sensor axes, rad/s.
    pub gyro_bias: [f64; 3],
    /// Standard deviation of the accelerometer's white noise, m/s².
    pub accel_noise: f64,
    /// Constant accelerometer bias, sensor axes, m/s².
    pub accel_bias: [f64; 3],
}

/// `[fall]`
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct FallConfig {
    /// The robot counts as fallen when its base origin is lower than this, m.
    pub base_height_min: f64,
    /// … or when its base z axis tilts more than this from vertical, rad.
    pub max_tilt: f64,
    /// Once fallen, the robot lies where it fell (default `true`): the plant stops
    /// integrating, since its only contacts are the soles and a fallen body would sink
    /// through the floor while its unloaded joints spin up under any torque until the
    /// integration diverges. `false` integrates on (free-flight studies, far from the floor).
    pub rest_after_fall: bool,
}

/// One `[[push]]`: a wrench held on a link for a while.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PushConfig {
    /// Link name (the wrench acts at its origin).
    pub link: String,
    /// Force, world axes, N.
    #[serde(default)]
    pub force: [f64; 3],
    /// Torque, world axes, N·m.
    #[serde(default)]
    pub torque: [f64; 3],
    /// Simulated start time, s.
    #[serde(rename = "start_s")]
    pub start: f64,
    /// s
    #[serde(rename = "duration_s")]
    pub duration: f64,
}

impl Default for TimeConfig {
    fn default() -> Self {
        Self {
            publish_period: 0.001,
            step: 0.0005,
            mode: TimeMode::Realtime,
            lockstep_timeout: 1.0,
            lockstep_start_timeout: 0.0,
            joint_info_period: 1.0,
            real_time_factor: 1.0,
        }
    }
}

impl Default for JointsConfig {
    fn default() -> Self {
        Self {
            held: vec!["neck_*".into(), "*_wrist_*".into()],
            hold_kp: 100.0,
            hold_kd: 2.0,
            damping_scale: 1.0,
            // The shipped model has a 50000 N·m placeholder on the torso and arms; the
            // iCub balancing controllers saturate at about 60 N·m.
            effort_limits: [("torso_*", 60.0), ("*_shoulder_*", 60.0), ("*_elbow", 60.0)]
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect(),
        }
    }
}

impl Default for PositionControlConfig {
    fn default() -> Self {
        Self {
            kp: 1000.0,
            kd: 60.0,
            gains: BTreeMap::new(),
        }
    }
}

impl Default for TorqueControlConfig {
    fn default() -> Self {
        Self {
            lag: 0.0,
            command_timeout: 0.020,
            command_delay: 0.0,
        }
    }
}

/// The standing posture with both soles flat (the robot description's).
pub use wbc_icub::STANDING_POSTURE;

impl Default for PostureConfig {
    fn default() -> Self {
        Self {
            joints: STANDING_POSTURE
                .iter()
                .map(|(k, v)| (k.to_string(), *v))
                .collect(),
            level_soles: true,
            settle_time: 1.0,
        }
    }
}

impl Default for ContactConfig {
    fn default() -> Self {
        Self {
            left_sole: "l_sole".into(),
            right_sole: "r_sole".into(),
            sole_frame_reason: String::new(),
            friction: 0.5,
            normal_stiffness: 2.0e6,
            normal_damping: 4.0e3,
            tangential_stiffness: 2.0e6,
            tangential_damping: 4.0e3,
            max_iterations: 8,
            sole_x: None,
            sole_y: None,
        }
    }
}

impl ContactConfig {
    /// The sole rectangle of foot `foot` (0 left, 1 right) from the configuration, as
    /// x from, x to, y from, y to in its sole frame; `None`: take it from the model.
    pub fn sole_rectangle(&self, foot: usize) -> Option<[f64; 4]> {
        let (x, y) = (self.sole_x?, self.sole_y?);
        let y = if foot == 0 { y } else { [-y[1], -y[0]] };
        Some([x[0], x[1], y[0], y[1]])
    }
}

impl Default for SensorsConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            encoder_resolution: 0.0,
            velocity_noise: 0.0,
            ft_force_noise: 0.0,
            ft_torque_noise: 0.0,
            ft_offset: BTreeMap::new(),
        }
    }
}

impl Default for ImuConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            frame: "head_imu_0".into(),
            seed: 2,
            orientation_noise: 0.0,
            yaw_offset: 0.0,
            yaw_drift: 0.0,
            gyro_noise: 0.0,
            gyro_bias: [0.0; 3],
            accel_noise: 0.0,
            accel_bias: [0.0; 3],
        }
    }
}

impl Default for FallConfig {
    fn default() -> Self {
        Self {
            base_height_min: 0.35,
            max_tilt: 1.0,
            rest_after_fall: true,
        }
    }
}

/// The shipped model, for the built-in defaults (no configuration file): relative to the
/// current directory, so the plant run from a checkout's root finds it.
pub const SHIPPED_MODEL: &str = "models/iCubGenova04/model.urdf";

/// Keys that were renamed: every duration ends in `_s`, as in `controller.toml`.
pub const RENAMED: [Renamed; 10] = [
    // Not a rename of the same quantity: the step used to be the publish period divided
    // by `substeps`; it is now given in seconds, apart from the publish period.
    Renamed {
        old: "time.substeps",
        new: "time.step_s",
    },
    Renamed {
        old: "time.publish_period",
        new: "time.publish_period_s",
    },
    Renamed {
        old: "time.lockstep_timeout",
        new: "time.lockstep_timeout_s",
    },
    Renamed {
        old: "time.lockstep_start_timeout",
        new: "time.lockstep_start_timeout_s",
    },
    Renamed {
        old: "time.joint_info_period",
        new: "time.joint_info_period_s",
    },
    Renamed {
        old: "torque_control.lag",
        new: "torque_control.lag_s",
    },
    Renamed {
        old: "torque_control.command_timeout",
        new: "torque_control.command_timeout_s",
    },
    Renamed {
        old: "initial_posture.settle_time",
        new: "initial_posture.settle_time_s",
    },
    Renamed {
        old: "push.start",
        new: "push.start_s",
    },
    Renamed {
        old: "push.duration",
        new: "push.duration_s",
    },
];

/// A configuration and, when it came from a file, the text to locate errors in.
#[derive(Debug, Clone)]
pub struct LoadedConfig {
    pub config: PlantConfig,
    pub source: Option<Source>,
}

impl LoadedConfig {
    /// The built-in defaults, with the shipped model from the current directory.
    pub fn defaults() -> Self {
        Self {
            config: PlantConfig {
                model: Some(SHIPPED_MODEL.into()),
                ..PlantConfig::default()
            },
            source: None,
        }
    }

    /// Reads, parses and checks a configuration file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        Self::from_source(Source::read(path, KeyStyle::Bare)?)
    }

    /// Parses and checks configuration text; `path` names it in errors and anchors the
    /// relative model path.
    pub fn from_str(text: &str, path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        Self::from_source(Source::new(text, path, KeyStyle::Bare))
    }

    fn from_source(source: Source) -> Result<Self, ConfigError> {
        let config: PlantConfig = source.parse(&RENAMED)?;
        config.check().map_err(|e| source.error(&e))?;
        Ok(Self {
            config,
            source: Some(source),
        })
    }

    /// A [`ConfigError`] for a key problem found later (for example by the model
    /// checks of [`crate::Plant::new`]).
    pub fn error(&self, e: &KeyError) -> ConfigError {
        self.source().error(e)
    }

    fn source(&self) -> Source {
        self.source
            .clone()
            .unwrap_or_else(|| Source::new("", "<built-in defaults>", KeyStyle::Bare))
    }

    /// The URDF to load: the configured path, relative to the configuration file's
    /// directory (to the current directory for the built-in defaults).
    pub fn model_path(&self) -> Result<PathBuf, ConfigError> {
        let path = self.config.model.clone().unwrap_or_default();
        // The built-in defaults' source has no directory: the current one.
        self.source().resolve("model", &path)
    }
}

/// Longest wait the plant accepts for anything (lock-step timeouts), s.
pub const MAX_WAIT_S: f64 = 86_400.0;

// The checks of each table, [`PlantConfig::check`].
mod checks;
pub use checks::{RANGES, TABLES};

/// A push beyond [`PushLimitsConfig`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PushTooLarge {
    #[error("force of {norm:.4e} N exceeds push_limits.max_force = {max:.4e} N")]
    Force { norm: f64, max: f64 },
    #[error("torque of {norm:.4e} N·m exceeds push_limits.max_torque = {max:.4e} N·m")]
    Torque { norm: f64, max: f64 },
    #[error("with the pushes already scheduled, {total:.4e} N would be applied at once: push_limits.max_total_force = {max:.4e} N")]
    TotalForce { total: f64, max: f64 },
    #[error("with the pushes already scheduled, {total:.4e} N·m would be applied at once: push_limits.max_total_torque = {max:.4e} N·m")]
    TotalTorque { total: f64, max: f64 },
    #[error("a start {delay:.4e} s from now is beyond push_limits.max_start_delay_s = {max:.4e} s")]
    StartDelay { delay: f64, max: f64 },
    #[error("a duration of {duration:.4e} s is beyond push_limits.max_duration_s = {max:.4e} s")]
    Duration { duration: f64, max: f64 },
    #[error("a requested force of {norm:.4e} N exceeds push_requests.max_force = {max:.4e} N")]
    RequestForce { norm: f64, max: f64 },
    #[error("a requested torque of {norm:.4e} N·m exceeds push_requests.max_torque = {max:.4e} N·m")]
    RequestTorque { norm: f64, max: f64 },
    #[error("with the requests within push_requests.window_s = {window:.4e} s of it, {total:.4e} N·s would be applied: push_requests.max_impulse = {max:.4e} N·s")]
    Impulse { total: f64, max: f64, window: f64 },
    #[error("with the requests within push_requests.window_s = {window:.4e} s of it, {total:.4e} N·m·s would be applied: push_requests.max_angular_impulse = {max:.4e} N·m·s")]
    AngularImpulse { total: f64, max: f64, window: f64 },
}

/// A push's time span and magnitudes, for [`check_push_total`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushSpan {
    pub start_ns: u64,
    pub end_ns: u64,
    /// Force and torque magnitudes, N and N·m.
    pub force: f64,
    pub torque: f64,
}

impl PushSpan {
    /// The span `[start_ns, end_ns)` of a push of `force` (N) and `torque` (N·m).
    pub fn new(start_ns: u64, end_ns: u64, force: [f64; 3], torque: [f64; 3]) -> Self {
        let norm = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        Self {
            start_ns,
            end_ns,
            force: norm(force),
            torque: norm(torque),
        }
    }

    fn active_at(&self, t: u64) -> bool {
        self.start_ns <= t && t < self.end_ns
    }

    fn seconds(&self) -> f64 {
        (self.end_ns - self.start_ns) as f64 * 1e-9
    }

    /// Force magnitude × duration, N·s.
    pub fn impulse(&self) -> f64 {
        self.force * self.seconds()
    }

    /// Torque magnitude × duration, N·m·s.
    pub fn angular_impulse(&self) -> f64 {
        self.torque * self.seconds()
    }
}

/// Checks that `new`, applied with `scheduled`, never makes the force or torque
/// magnitudes of the pushes active at one time sum above the limits. The sum over
/// `new`'s span is largest at a push's start, so only those instants are tried.
pub fn check_push_total(
    new: PushSpan,
    scheduled: impl Iterator<Item = PushSpan> + Clone,
    l: &PushLimitsConfig,
) -> Result<(), PushTooLarge> {
    let starts = std::iter::once(new.start_ns).chain(
        scheduled
            .clone()
            .map(|p| p.start_ns)
            .filter(|&t| new.active_at(t)),
    );
    for t in starts {
        let (mut f, mut m) = (new.force, new.torque);
        for p in scheduled.clone().filter(|p| p.active_at(t)) {
            f += p.force;
            m += p.torque;
        }
        if f > l.max_total_force {
            return Err(PushTooLarge::TotalForce {
                total: f,
                max: l.max_total_force,
            });
        }
        if m > l.max_total_torque {
            return Err(PushTooLarge::TotalTorque {
                total: m,
                max: l.max_total_torque,
            });
        }
    }
    Ok(())
}

/// Checks a requested push, `new`, against `[push_requests]`: its size, and its impulses
/// summed with those of the earlier requests `recent` whose spans come within the window
/// of its own.
pub fn check_push_request(
    new: PushSpan,
    recent: impl Iterator<Item = PushSpan>,
    l: &PushRequestsConfig,
) -> Result<(), PushTooLarge> {
    if new.force > l.max_force {
        return Err(PushTooLarge::RequestForce {
            norm: new.force,
            max: l.max_force,
        });
    }
    if new.torque > l.max_torque {
        return Err(PushTooLarge::RequestTorque {
            norm: new.torque,
            max: l.max_torque,
        });
    }
    let window_ns = (l.window * 1e9) as u64;
    let (mut impulse, mut angular) = (new.impulse(), new.angular_impulse());
    for p in recent.filter(|p| {
        p.start_ns < new.end_ns.saturating_add(window_ns) && new.start_ns < p.end_ns.saturating_add(window_ns)
    }) {
        impulse += p.impulse();
        angular += p.angular_impulse();
    }
    if impulse > l.max_impulse {
        return Err(PushTooLarge::Impulse {
            total: impulse,
            max: l.max_impulse,
            window: l.window,
        });
    }
    if angular > l.max_angular_impulse {
        return Err(PushTooLarge::AngularImpulse {
            total: angular,
            max: l.max_angular_impulse,
            window: l.window,
        });
    }
    Ok(())
}

/// Checks a push's force and torque magnitudes against the limits.
pub fn check_push_size(force: [f64; 3], torque: [f64; 3], l: &PushLimitsConfig) -> Result<(), PushTooLarge> {
    let norm = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let (f, t) = (norm(force), norm(torque));
    if f.is_nan() || f > l.max_force {
        return Err(PushTooLarge::Force {
            norm: f,
            max: l.max_force,
        });
    }
    if t.is_nan() || t > l.max_torque {
        return Err(PushTooLarge::Torque {
            norm: t,
            max: l.max_torque,
        });
    }
    Ok(())
}

/// Whether `name` matches `pattern`, a shell-style glob (`glob::Pattern`): `*` stands for
/// any run of characters, `?` for one, `[…]` for one of a set. A key that is not a valid
/// pattern matches only itself, so it is then reported as matching no joint.
pub fn glob_match(pattern: &str, name: &str) -> bool {
    match glob::Pattern::new(pattern) {
        Ok(p) => p.matches(name),
        Err(_) => pattern == name,
    }
}

/// Whether a table key is a pattern rather than a joint name.
fn is_pattern(key: &str) -> bool {
    key.contains(['*', '?', '['])
}

/// Resolves a `name or pattern → value` table over the joints: an exact name wins over
/// patterns, two patterns matching one joint is an error, and so is an entry that
/// matches no joint (most likely a typo). Returns one `Option` per joint.
pub fn resolve_by_joint<T: Copy>(
    table_key: &str,
    table: &BTreeMap<String, T>,
    joints: &[String],
) -> Result<Vec<Option<T>>, KeyError> {
    let mut out = vec![None; joints.len()];
    for (key, _) in table.iter() {
        if !joints.iter().any(|j| glob_match(key, j)) {
            return Err(KeyError::new(
                format!("{table_key}.{key}"),
                "matches no joint of the model",
            ));
        }
    }
    for (i, joint) in joints.iter().enumerate() {
        if let Some(v) = table.get(joint) {
            out[i] = Some(*v);
            continue;
        }
        let mut found: Option<&String> = None;
        for (key, v) in table.iter().filter(|(k, _)| is_pattern(k)) {
            if glob_match(key, joint) {
                if let Some(prev) = found {
                    return Err(KeyError::new(
                        format!("{table_key}.{key}"),
                        format!("joint `{joint}` is matched by both `{prev}` and `{key}`"),
                    ));
                }
                found = Some(key);
                out[i] = Some(*v);
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glob_patterns() {
        assert!(glob_match("neck_*", "neck_pitch"));
        assert!(glob_match("*_wrist_*", "l_wrist_prosup"));
        assert!(glob_match("*_elbow", "r_elbow"));
        assert!(!glob_match("*_elbow", "r_elbow_x"));
        assert!(glob_match("l_knee", "l_knee"));
        assert!(!glob_match("l_knee", "r_knee"));
        assert!(glob_match("*", "anything"));
        assert!(!glob_match("a*a", "a"));
        assert!(glob_match("?_knee", "l_knee"));
        assert!(glob_match("[lr]_ankle_roll", "r_ankle_roll"));
        assert!(!glob_match("[lr]_ankle_roll", "x_ankle_roll"));
        // Not a valid pattern: only the same text matches.
        assert!(!glob_match("l_[knee", "l_knee"));
        assert!(glob_match("l_[knee", "l_[knee"));
    }

    #[test]
    fn unknown_key_is_located() {
        let text = "[time]\npublish_period_s = 0.001\n\n[contact]\nfriction = 0.5\nstifness = 3\n";
        let e = LoadedConfig::from_str(text, "x/plant.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("x/plant.toml:6:1: contact.stifness: unknown field"),
            "{e}"
        );
    }

    #[test]
    fn bad_value_is_located() {
        let text = "[contact]\n\nfriction = -0.5\n";
        let e = LoadedConfig::from_str(text, "p.toml").unwrap_err().to_string();
        assert!(
            e.starts_with("p.toml:3:1: contact.friction: -0.5 is outside the plausible range 0 ≤ value ≤ 10"),
            "{e}"
        );
        let text = "[[push]]\nlink = \"chest\"\nstart_s = 1.0\nduration_s = 0.1\n\n[[push]]\nlink = \"chest\"\nstart_s = 1.0\nduration_s = -1\n";
        let e = LoadedConfig::from_str(text, "p.toml").unwrap_err().to_string();
        assert!(
            e.starts_with("p.toml:9:1: push[1].duration_s: -1 s is outside"),
            "{e}"
        );
    }

    #[test]
    fn wrong_type_is_located() {
        let text = "[time]\nstep_s = \"two\"\n";
        let e = LoadedConfig::from_str(text, "p.toml").unwrap_err().to_string();
        assert!(e.starts_with("p.toml:2:10: time.step_s:"), "{e}");
    }

    #[test]
    fn time_step_and_delay_are_checked() {
        let err = |text: &str| LoadedConfig::from_str(text, "p.toml").unwrap_err().to_string();
        // The old key points at the new one.
        let e = err("[time]\nsubsteps = 2\n");
        assert!(e.starts_with("p.toml:2:1: time.substeps: is now `step_s`"), "{e}");
        let e = err("[time]\npublish_period_s = 0.0102\n");
        assert!(
            e.starts_with("p.toml:2:1: time.publish_period_s: must be a whole number of integration steps"),
            "{e}"
        );
        let e = err("[time]\nstep_s = 0.01\n");
        assert!(e.starts_with("p.toml:2:1: time.step_s:"), "{e}");
        let e = err("[time]\nreal_time_factor = 0\n");
        assert!(e.starts_with("p.toml:2:1: time.real_time_factor:"), "{e}");
        let ok = LoadedConfig::from_str("[time]\nreal_time_factor = 0.5\n", "p.toml");
        assert_eq!(ok.unwrap().config.time.real_time_factor, 0.5);
        let e = err("[torque_control]\ncommand_delay_s = 0.03\n");
        assert!(
            e.starts_with("p.toml:2:1: torque_control.command_delay_s: 0.03 s is not shorter than"),
            "{e}"
        );
        let e = err("[sensors]\nvelocity_noise = -1\n");
        assert!(e.starts_with("p.toml:2:1: sensors.velocity_noise:"), "{e}");
        let ok = LoadedConfig::from_str("[time]\npublish_period_s = 0.01\nstep_s = 0.0005\n", "p.toml");
        assert!(ok.is_ok(), "{:?}", ok.err());
    }

    #[test]
    fn syntax_error_is_located() {
        let text = "[time]\nstep_s = = 2\n";
        let e = LoadedConfig::from_str(text, "p.toml").unwrap_err().to_string();
        assert!(e.starts_with("p.toml:2:"), "{e}");
    }

    #[test]
    fn patterns_resolve() {
        let joints: Vec<String> = ["l_knee", "r_knee", "torso_yaw"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let mut t = BTreeMap::new();
        t.insert("*_knee".to_string(), 1.0);
        t.insert("l_knee".to_string(), 2.0);
        assert_eq!(
            resolve_by_joint("x", &t, &joints).unwrap(),
            vec![Some(2.0), Some(1.0), None]
        );
        t.insert("r_*".to_string(), 3.0);
        let e = resolve_by_joint("x", &t, &joints).unwrap_err();
        assert!(e.message.contains("matched by both"), "{e}");
        let mut t = BTreeMap::new();
        t.insert("neck_*".to_string(), 1.0);
        let e = resolve_by_joint("x", &t, &joints).unwrap_err();
        assert_eq!(e.key.to_string(), "x.neck_*");
    }

    #[test]
    fn an_old_seconds_key_names_the_new_one() {
        let e = LoadedConfig::from_str("[time]\nlockstep_timeout = 1.0\n", "p.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("p.toml:2:1: time.lockstep_timeout: is now `lockstep_timeout_s`"),
            "{e}"
        );
    }

    #[test]
    fn a_sole_needs_both_sides() {
        let e = LoadedConfig::from_str("[contact]\nsole_x = [-0.05, 0.1]\n", "p.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("contact.sole_y: is needed with contact.sole_x"), "{e}");
        let text = "[contact]\nsole_x = [-0.05, 0.1]\nsole_y = [-0.03, 0.04]\n";
        let c = LoadedConfig::from_str(text, "p.toml").unwrap().config.contact;
        assert_eq!(c.sole_rectangle(0), Some([-0.05, 0.1, -0.03, 0.04]));
        assert_eq!(c.sole_rectangle(1), Some([-0.05, 0.1, -0.04, 0.03]));
    }

    #[test]
    fn a_file_must_name_its_model() {
        let loaded = LoadedConfig::from_str("", "some/dir/p.toml").unwrap();
        let e = loaded.model_path().unwrap_err().to_string();
        assert!(e.starts_with("some/dir/p.toml: model: names no file"), "{e}");
    }
}
