//! `config/controller.toml`: what the daemon controls, how fast, how carefully.
//!
//! The rules of every wbc configuration file hold ([`wbc_config`]): unknown keys are
//! errors, and every error — syntax, type, unknown key, bad value, or a name the model
//! does not have — carries the file, the 1-based line and column and the dotted key path
//! (`control.gains.com_stiffness[1]`). The model path is relative to this file's
//! directory. The law's parameters (`[control]`) are checked by the law's own crate
//! ([`ControlConfig::validate`]); this module checks the rest and the names against the
//! model.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
pub use wbc_config::RealtimeConfig;
pub use wbc_config::{line_column, num, ChannelsConfig, ConfigError, KeyError};
use wbc_config::{KeyStyle, Range, Source, Table};
use wbc_control::ControlConfig;
use wbc_dynamics::Model;

/// The 23 joints the iCub balancing controllers use (the robot description's list).
pub use wbc_icub::CONTROLLED_JOINTS as DEFAULT_CONTROLLED_JOINTS;

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    pub model: ModelConfig,
    /// The balancing law (`wbc_control::ControlConfig`).
    pub control: ControlConfig,
    #[serde(rename = "loop")]
    pub loop_: LoopConfig,
    pub channels: ChannelsConfig,
    pub realtime: RealtimeConfig,
    pub safety: SafetyConfig,
}

/// `[model]`
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// URDF file, relative to the configuration file's directory (`../models/…` from
    /// `config/controller.toml` of a checkout). Required: no default could know where the
    /// file is put.
    pub path: PathBuf,
    /// Joints the controller drives, by name; every other model joint is locked.
    pub controlled_joints: Vec<String>,
    /// Positions (rad) at which to lock model joints that are not controlled and that the
    /// robot does not advertise (it holds them itself). Joints the robot advertises are
    /// locked where it reports them at take-over; unlisted ones at 0 clamped into limits.
    pub locked_positions: BTreeMap<String, f64>,
    /// Load a model whose link inertias violate the triangle inequality (no rigid body
    /// has them; some official iCub models do, by rounding), with a warning, instead of
    /// refusing it.
    pub allow_nonphysical_inertia: bool,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            path: PathBuf::new(),
            controlled_joints: DEFAULT_CONTROLLED_JOINTS.iter().map(|s| s.to_string()).collect(),
            locked_positions: BTreeMap::new(),
            allow_nonphysical_inertia: false,
        }
    }
}

/// How the loop is paced (`loop.mode`, or `--mode`: the same names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum LoopMode {
    /// Absolute-time sleeps at `rate_hz`; each wake reads the newest state.
    #[default]
    Periodic,
    /// Wake on the robot's state event; one tick per new state.
    Event,
    /// Like `event`, but every state is answered (with "no torque" when not commanding),
    /// and no wall-clock rule can send the controller to safe: deterministic runs.
    Lockstep,
}

impl LoopMode {
    pub fn name(self) -> &'static str {
        match self {
            LoopMode::Periodic => "periodic",
            LoopMode::Event => "event",
            LoopMode::Lockstep => "lockstep",
        }
    }
}

/// The most phase, rad, the sample-and-hold and the command delay may cost a feedback loop
/// of the law at its crossover (about 30° of the 60–75° its gains leave it).
pub const MAX_PHASE_LOSS: f64 = 0.5;

/// `[loop]`
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopConfig {
    /// Tick rate, Hz (the robot's state rate in `event` and `lockstep`).
    pub rate_hz: f64,
    pub mode: LoopMode,
    /// Inputs are stale after this many periods without a new state (periodic, event).
    pub stale_periods: u32,
    /// Lock-step: wall-clock seconds without a state after which the inputs are stale (the
    /// plant waits for us, so only a dead plant gets here).
    pub lockstep_timeout_s: f64,
    /// More than this many missed deadlines within `deadline_window_s` sends the
    /// controller to safe while it commands torques (not in lock-step).
    pub max_deadline_misses: u32,
    /// Sliding window of the deadline rule, s.
    pub deadline_window_s: f64,
    /// Robot time the checks must pass without interruption before taking over, s.
    pub checking_s: f64,
    /// More than this many rejected states in a row sends the controller to safe.
    pub max_consecutive_rejects: u32,
    /// Wall-clock time the robot has to answer a mode request, s.
    pub mode_timeout_s: f64,
    /// How long after the state it answers a torque command reaches the joints, s (the
    /// transport to the boards; wbc-plant's `torque_control.command_delay_s`). The law
    /// predicts the CoM and momentum that far ahead, plus half a period.
    pub expected_command_delay_s: f64,
}

impl Default for LoopConfig {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            mode: LoopMode::Periodic,
            stale_periods: 20,
            lockstep_timeout_s: 1.0,
            max_deadline_misses: 10,
            deadline_window_s: 1.0,
            checking_s: 0.5,
            max_consecutive_rejects: 3,
            mode_timeout_s: 0.5,
            expected_command_delay_s: 0.0,
        }
    }
}

/// `[safety]`
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// A joint further than this beyond its model position limits is a fault, rad.
    pub position_margin: f64,
    /// A joint faster than this for longer than `max_joint_velocity_s` is a fault, rad/s.
    pub max_joint_velocity: f64,
    /// How long a joint may stay faster than `max_joint_velocity` while the law runs, s of
    /// state time: a foot that slaps onto the ground spikes its ankle's speed for a
    /// sample or two, a runaway joint stays fast. 0: the first sample over is a fault.
    pub max_joint_velocity_s: f64,
    /// Checking: the feet's total measured normal force must be within this fraction of
    /// m·g (the F/T sensors are calibrated and the robot stands on them).
    pub weight_tolerance: f64,
    /// Checking: each foot must carry at least this fraction of m·g.
    pub min_foot_load: f64,
    /// Checking: estimate the foot F/T sensors' offsets from the legs' statics while the
    /// robot stands still, and take them off at take-over (docs/control-law.md (19)).
    pub ft_calibration: bool,
    /// Checking: a larger offset on any force axis is a check failure, N.
    pub max_ft_offset_force: f64,
    /// Checking: a larger offset on any torque axis is a check failure, N·m.
    pub max_ft_offset_torque: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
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
}

/// The plausible range of every number of the file outside `[control]` (whose ranges
/// are the law's, [`wbc_control::RANGES`]).
pub const RANGES: &[Range] = &[
    Range::new(
        "model.locked_positions.*",
        -std::f64::consts::TAU,
        std::f64::consts::TAU,
        "rad",
    ),
    Range::new("loop.rate_hz", 1.0, 10_000.0, "Hz"),
    Range::new("loop.stale_periods", 1.0, 1000.0, "periods"),
    Range::new("loop.lockstep_timeout_s", 0.0, 3600.0, "s").above_min(),
    Range::new("loop.max_deadline_misses", 0.0, 100_000.0, ""),
    Range::new("loop.deadline_window_s", 0.0, 3600.0, "s").above_min(),
    Range::new("loop.checking_s", 0.0, 3600.0, "s"),
    Range::new("loop.max_consecutive_rejects", 0.0, 1000.0, ""),
    Range::new("loop.mode_timeout_s", 0.0, 60.0, "s").above_min(),
    // The prediction is a second-order extrapolation: good for a few periods of the
    // CoM's motion, not for the tenth of a second a delay that long would need.
    Range::new("loop.expected_command_delay_s", 0.0, 0.05, "s"),
    Range::new("safety.position_margin", 0.0, std::f64::consts::PI, "rad"),
    Range::new("safety.max_joint_velocity", 0.0, 100.0, "rad/s").above_min(),
    // Longer, a runaway joint would travel far before the fault.
    Range::new("safety.max_joint_velocity_s", 0.0, 0.1, "s"),
    Range::new("safety.weight_tolerance", 0.0, 1.0, "").above_min(),
    Range::new("safety.min_foot_load", 0.0, 0.5, ""),
    // An offset as large as a foot's load is no offset: the sensor is broken.
    Range::new("safety.max_ft_offset_force", 0.0, 200.0, "N").above_min(),
    Range::new("safety.max_ft_offset_torque", 0.0, 20.0, "N·m").above_min(),
];

/// Every range table of the file, by the table it covers.
pub const TABLES: &[Table] = &[
    Table::new("", RANGES),
    Table::new("control", wbc_control::RANGES),
    Table::new("realtime", RealtimeConfig::RANGES),
];

/// A parsed and checked configuration with the text it came from (to locate later errors).
#[derive(Debug, Clone)]
pub struct LoadedConfig {
    pub config: ControllerConfig,
    pub path: PathBuf,
    source: Source,
}

impl LoadedConfig {
    /// Reads, parses and checks `path`.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        Self::from_source(Source::read(path, KeyStyle::Quoted)?)
    }

    /// Parses and checks `text`; `path` names it in errors and anchors the model path.
    pub fn from_str(text: &str, path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        Self::from_source(Source::new(text, path, KeyStyle::Quoted))
    }

    fn from_source(source: Source) -> Result<Self, ConfigError> {
        let config: ControllerConfig = source.parse(&[])?;
        config.check().map_err(|e| source.error(&e))?;
        Ok(Self {
            config,
            path: source.path.clone(),
            source,
        })
    }

    /// Locates a key problem found after parsing.
    pub fn error(&self, e: &KeyError) -> ConfigError {
        self.source.error(e)
    }

    /// The URDF to load: absolute as given, relative to the configuration file's
    /// directory.
    pub fn model_path(&self) -> Result<PathBuf, ConfigError> {
        self.source.resolve("model.path", &self.config.model.path)
    }

    /// Loads the model and checks every name the configuration gives against it.
    pub fn load_model(&self) -> Result<Model, ConfigError> {
        let path = self.model_path()?;
        let options = wbc_dynamics::UrdfOptions {
            allow_nonphysical_inertia: self.config.model.allow_nonphysical_inertia,
        };
        let model = Model::from_urdf_file_with(&path, options).map_err(|source| ConfigError::Load {
            path: path.clone(),
            what: "model",
            source: Box::new(source),
        })?;
        self.config
            .check_against_model(&model)
            .map_err(|e| self.error(&e))?;
        Ok(model)
    }
}

impl ControllerConfig {
    /// Checks every value that can be checked without the model: every number within its
    /// range ([`RANGES`], the law's [`wbc_control::RANGES`], [`RealtimeConfig::RANGES`]),
    /// then the rules between keys.
    pub fn check(&self) -> Result<(), KeyError> {
        wbc_config::check_config(self, TABLES)?;
        self.model.check()?;
        // The ranges of `[control]` are in TABLES, checked above.
        self.control.validate_rules().map_err(|e| e.within("control"))?;
        self.loop_.check()?;
        self.channels.check()?;
        self.realtime.check("realtime")?;
        self.check_gains_against_rate()
    }

    /// The law's feedback loops against the loop's timing. A PD whose crossover is `ω_c`
    /// (about its damping gain `K_d`, or `√K_p` when that is larger) loses `ω_c (T/2 + d)`
    /// of phase to the sample-and-hold of the period `T` and the command delay `d`; more
    /// than [`MAX_PHASE_LOSS`] of its margin and the loop rings or goes unstable. So each
    /// gain must satisfy `ω_c ≤ MAX_PHASE_LOSS / (T/2 + d)`: at 1 kHz any gain below 1000
    /// s⁻¹, at the iCub's 100 Hz with a 5 ms delay 50 s⁻¹ (the shipped gains are at most 40),
    /// at 20 Hz 16 s⁻¹ (docs/controller.md, *At the robot's rate*).
    fn check_gains_against_rate(&self) -> Result<(), KeyError> {
        let lag = 0.5 / self.loop_.rate_hz + self.loop_.expected_command_delay_s;
        let limit = MAX_PHASE_LOSS / lag;
        let g = &self.control.gains;
        let sw = &self.control.sequence.swing_gains;
        let mut loops: Vec<(String, f64)> = vec![
            ("control.gains.posture_damping".into(), g.posture_damping),
            (
                "control.gains.posture_stiffness".into(),
                g.posture_stiffness.sqrt(),
            ),
            (
                "control.sequence.swing_gains.position_damping".into(),
                sw.position_damping,
            ),
            (
                "control.sequence.swing_gains.position_stiffness".into(),
                sw.position_stiffness.sqrt(),
            ),
            (
                "control.sequence.swing_gains.orientation_damping".into(),
                sw.orientation_damping,
            ),
            (
                "control.sequence.swing_gains.orientation_stiffness".into(),
                sw.orientation_stiffness.sqrt(),
            ),
        ];
        for (name, [kp, kd]) in &g.posture_joint_gains {
            loops.push((format!("control.gains.posture_joint_gains.{name}[1]"), *kd));
            loops.push((format!("control.gains.posture_joint_gains.{name}[0]"), kp.sqrt()));
        }
        for k in 0..3 {
            loops.push((
                format!("control.gains.linear_momentum_damping[{k}]"),
                g.linear_momentum_damping[k],
            ));
            loops.push((
                format!("control.gains.angular_momentum_damping[{k}]"),
                g.angular_momentum_damping[k],
            ));
        }
        for (key, crossover) in loops {
            if crossover > limit {
                return Err(KeyError::new(
                    key,
                    format!(
                        "a loop crossing over at {} s⁻¹ is too fast for loop.rate_hz = {} with \
                         loop.expected_command_delay_s = {} s: half a period and the delay ({} ms) cost it {} rad \
                         of phase, more than {MAX_PHASE_LOSS}; at this rate at most {} s⁻¹ (a stiffness: its \
                         square root)",
                        num(crossover),
                        num(self.loop_.rate_hz),
                        num(self.loop_.expected_command_delay_s),
                        num((lag * 1e3 * 100.0).round() / 100.0),
                        num((crossover * lag * 100.0).round() / 100.0),
                        num(limit.floor())
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Checks the joint and frame names against the (full) model.
    pub fn check_against_model(&self, model: &Model) -> Result<(), KeyError> {
        self.model.check_against(model)?;
        for name in self.control.torque_limits.keys() {
            if !self.model.controlled_joints.contains(name) {
                return Err(KeyError::new(
                    format!("control.torque_limits.{name}"),
                    format!("`{name}` is not a controlled joint"),
                ));
            }
        }
        let c = &self.control;
        // Standing, each foot carries about half the weight, more while the CoM sways:
        // a ceiling below that leaves the checks waiting for a load they cannot accept.
        let weight = -model.total_mass() * wbc_dynamics::model::GRAVITY[2];
        let ceiling = c.distribution.max_normal_force;
        if 2.0 * ceiling < 1.2 * weight {
            return Err(KeyError::new(
                "control.distribution.max_normal_force",
                format!(
                    "{} N per foot cannot carry this robot: it weighs {} N, so each foot needs at least {} N",
                    num(ceiling),
                    num((weight * 10.0).round() / 10.0),
                    num((0.6 * weight).ceil())
                ),
            ));
        }
        let keys = ["control.left_sole", "control.right_sole"];
        let mut soles = [0; 2];
        for (i, frame) in [&c.left_sole, &c.right_sole].into_iter().enumerate() {
            soles[i] = model
                .frame_id(frame)
                .map_err(|_| KeyError::new(keys[i], format!("the model has no frame `{frame}`")))?;
        }
        if c.sole_frame_reason.trim().is_empty() {
            wbc_dynamics::check_sole_frames(model, soles[0], soles[1]).map_err(|(i, e)| {
                KeyError::new(
                    keys[i],
                    format!("{e} (control.sole_frame_reason says why, if it must be so)"),
                )
            })?;
        }
        if c.estimator.use_imu && model.frame_id(&c.estimator.imu_frame).is_err() {
            return Err(KeyError::new(
                "control.estimator.imu_frame",
                format!("the model has no frame `{}`", c.estimator.imu_frame),
            ));
        }
        for (key, joint) in [
            ("control.left_foot_ft", &c.left_foot_ft),
            ("control.right_foot_ft", &c.right_foot_ft),
        ] {
            if let Err(e) = model.urdf().rigid_inertia_below(joint) {
                return Err(KeyError::new(
                    key,
                    format!("`{joint}` cannot carry a foot F/T sensor: {e}"),
                ));
            }
        }
        Ok(())
    }

    /// The loop period, ns.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.loop_.rate_hz).round() as u64
    }
}

impl ModelConfig {
    fn check(&self) -> Result<(), KeyError> {
        if self.controlled_joints.is_empty() {
            return Err(KeyError::new("model.controlled_joints", "lists no joint"));
        }
        for (i, name) in self.controlled_joints.iter().enumerate() {
            if let Some(first) = self.controlled_joints[..i].iter().position(|n| n == name) {
                return Err(KeyError::new(
                    format!("model.controlled_joints[{i}]"),
                    format!("`{name}` is listed twice (first at index {first})"),
                ));
            }
        }
        for name in self.locked_positions.keys() {
            if self.controlled_joints.contains(name) {
                return Err(KeyError::new(
                    format!("model.locked_positions.{name}"),
                    format!("`{name}` is a controlled joint and cannot be locked"),
                ));
            }
        }
        Ok(())
    }

    fn check_against(&self, model: &Model) -> Result<(), KeyError> {
        for (i, name) in self.controlled_joints.iter().enumerate() {
            if model.joint_index(name).is_none() {
                return Err(KeyError::new(
                    format!("model.controlled_joints[{i}]"),
                    format!("the model has no moving joint `{name}`"),
                ));
            }
        }
        for (name, q) in &self.locked_positions {
            let key = format!("model.locked_positions.{name}");
            let Some(j) = model.joint_index(name) else {
                return Err(KeyError::new(
                    key,
                    format!("the model has no moving joint `{name}`"),
                ));
            };
            let l = model.joint_limits(j);
            if *q < l.lower || *q > l.upper {
                return Err(KeyError::new(
                    key,
                    format!("{q} rad is outside the joint's limits [{}, {}]", l.lower, l.upper),
                ));
            }
        }
        Ok(())
    }
}

impl LoopConfig {
    fn check(&self) -> Result<(), KeyError> {
        if self.deadline_window_s * self.rate_hz > 100_000.0 {
            return Err(KeyError::new(
                "loop.deadline_window_s",
                "spans more than 100000 periods: use a shorter window",
            ));
        }
        Ok(())
    }
}
