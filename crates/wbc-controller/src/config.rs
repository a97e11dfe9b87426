//! `config/controller.toml`: what the daemon controls, how fast, how carefully.
//!
//! Every table rejects unknown keys. Errors — syntax, type, unknown key, bad value, or a
//! name the model does not have — carry the file, the 1-based line and column and the
//! dotted key path (`control.gains.com_stiffness[1]`), found by parsing the text a second
//! time with spans ([`toml::de::DeTable`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use toml::de::{DeTable, DeValue};
use wbc_control::config::ComReference;
use wbc_control::ControlConfig;
use wbc_dynamics::Model;

/// The 23 joints the iCub balancing controllers use (the robot description's list).
pub use wbc_icub::CONTROLLED_JOINTS as DEFAULT_CONTROLLED_JOINTS;

/// The shipped model, relative to the repository the configuration file lives in.
pub const DEFAULT_MODEL_PATH: &str = "models/iCubGenova04/model.urdf";

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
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
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// URDF file; a relative path is looked up from the configuration file's directory
    /// upwards (so `models/…` works from `config/controller.toml` of a checkout).
    pub path: PathBuf,
    /// Joints the controller drives, by name; every other model joint is locked.
    pub controlled_joints: Vec<String>,
    /// Positions (rad) at which to lock model joints that are not controlled and that the
    /// robot does not advertise (it holds them itself). Joints the robot advertises are
    /// locked where it reports them at take-over; unlisted ones at 0 clamped into limits.
    pub locked_positions: BTreeMap<String, f64>,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            path: PathBuf::from(DEFAULT_MODEL_PATH),
            controlled_joints: DEFAULT_CONTROLLED_JOINTS.iter().map(|s| s.to_string()).collect(),
            locked_positions: BTreeMap::new(),
        }
    }
}

/// How the loop is paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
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

impl std::str::FromStr for LoopMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "periodic" => Ok(LoopMode::Periodic),
            "event" => Ok(LoopMode::Event),
            "lockstep" => Ok(LoopMode::Lockstep),
            other => Err(format!("`{other}` is not one of periodic, event, lockstep")),
        }
    }
}

/// `[loop]`
#[derive(Debug, Clone, PartialEq, Deserialize)]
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
        }
    }
}

/// `[channels]`
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChannelsConfig {
    pub robot_prefix: String,
    pub controller_prefix: String,
}

impl Default for ChannelsConfig {
    fn default() -> Self {
        Self {
            robot_prefix: wbc_ipc::DEFAULT_ROBOT_PREFIX.into(),
            controller_prefix: wbc_ipc::DEFAULT_CONTROLLER_PREFIX.into(),
        }
    }
}

/// `[realtime]`
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeConfig {
    /// SCHED_FIFO priority of the loop thread, 1–99; 0 keeps the normal scheduler.
    pub priority: u32,
    /// CPU to pin the loop thread to; absent: no pinning.
    pub cpu: Option<usize>,
    /// Lock all current and future memory (`mlockall`), so that no page fault stalls a tick.
    pub mlockall: bool,
}

/// `[safety]`
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// A joint further than this beyond its model position limits is a fault, rad.
    pub position_margin: f64,
    /// A joint faster than this is a fault, rad/s.
    pub max_joint_velocity: f64,
    /// Checking: the feet's total measured normal force must be within this fraction of
    /// m·g (the F/T sensors are calibrated and the robot stands on them).
    pub weight_tolerance: f64,
    /// Checking: each foot must carry at least this fraction of m·g.
    pub min_foot_load: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            position_margin: 0.05,
            max_joint_velocity: 6.0,
            weight_tolerance: 0.2,
            min_foot_load: 0.1,
        }
    }
}

/// A problem with one key: the dotted path and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyError {
    pub key: String,
    pub message: String,
}

impl KeyError {
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            message: message.into(),
        }
    }
}

/// Why a configuration cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{}: cannot read the configuration: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Located in the file: `FILE:LINE:COLUMN: key `a.b`: message`.
    #[error("{}", located(path, *line, *column, key, message))]
    Invalid {
        path: PathBuf,
        /// 1-based; 0 when the key is not in the file (a default value is wrong for this
        /// model).
        line: usize,
        column: usize,
        /// Dotted key path; empty for a syntax error that is not about one key.
        key: String,
        message: String,
    },
    #[error("{}: cannot load the model: {source}", path.display())]
    Model {
        path: PathBuf,
        #[source]
        source: Box<wbc_dynamics::ModelError>,
    },
}

fn located(path: &Path, line: usize, column: usize, key: &str, message: &str) -> String {
    let mut s = path.display().to_string();
    if line > 0 {
        s.push_str(&format!(":{line}:{column}"));
    }
    if !key.is_empty() {
        s.push_str(&format!(": key `{key}`"));
        if line == 0 {
            s.push_str(" (not in the file: its default)");
        }
    }
    s.push_str(": ");
    s.push_str(message);
    s
}

/// A parsed and checked configuration with the text it came from (to locate later errors).
#[derive(Debug, Clone)]
pub struct LoadedConfig {
    pub config: ControllerConfig,
    pub path: PathBuf,
    text: String,
}

impl LoadedConfig {
    /// Reads, parses and checks `path`.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_str(&text, path)
    }

    /// Parses and checks `text`; `path` names it in errors and anchors the model path.
    pub fn from_str(text: &str, path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref().to_path_buf();
        let config: ControllerConfig = toml::from_str(text).map_err(|e| {
            let (line, column, key) = match e.span() {
                Some(span) => {
                    let (l, c) = line_column(text, span.start);
                    let mut key = key_at(text, span.start);
                    if key.is_empty() {
                        // A duplicate key makes the document unparsable for `key_at`; its
                        // span covers the key itself.
                        key = text.get(span).unwrap_or_default().trim().to_string();
                    }
                    (l, c, key)
                }
                None => (0, 0, String::new()),
            };
            ConfigError::Invalid {
                path: path.clone(),
                line,
                column,
                key,
                message: e.message().trim().to_string(),
            }
        })?;
        let loaded = Self {
            config,
            path,
            text: text.to_string(),
        };
        loaded.config.check().map_err(|e| loaded.error(&e))?;
        Ok(loaded)
    }

    /// Locates a key problem found after parsing.
    pub fn error(&self, e: &KeyError) -> ConfigError {
        let (line, column) = locate(&self.text, &e.key).unwrap_or((0, 0));
        ConfigError::Invalid {
            path: self.path.clone(),
            line,
            column,
            key: e.key.clone(),
            message: e.message.clone(),
        }
    }

    /// The URDF to load: absolute as given; relative, the first hit looking from the
    /// configuration file's directory upwards.
    pub fn model_path(&self) -> Result<PathBuf, ConfigError> {
        let p = &self.config.model.path;
        if p.is_absolute() {
            return Ok(p.clone());
        }
        let start = self
            .path
            .parent()
            .map(|d| {
                if d.as_os_str().is_empty() {
                    Path::new(".")
                } else {
                    d
                }
            })
            .unwrap_or(Path::new("."));
        let start = start.canonicalize().unwrap_or_else(|_| start.to_path_buf());
        for dir in start.ancestors() {
            let candidate = dir.join(p);
            if candidate.exists() {
                return Ok(candidate);
            }
        }
        Err(self.error(&KeyError::new(
            "model.path",
            format!(
                "`{}` is neither in {} nor in any directory above it",
                p.display(),
                start.display()
            ),
        )))
    }

    /// Loads the model and checks every name the configuration gives against it.
    pub fn load_model(&self) -> Result<Model, ConfigError> {
        let path = self.model_path()?;
        let model = Model::from_urdf_file(&path).map_err(|source| ConfigError::Model {
            path: path.clone(),
            source: Box::new(source),
        })?;
        self.config
            .check_against_model(&model)
            .map_err(|e| self.error(&e))?;
        Ok(model)
    }
}

/// A number as a person reads it: scientific notation when huge or tiny (`1e300`, not
/// 301 digits).
pub fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

fn finite_positive(key: &str, v: f64) -> Result<(), KeyError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!("must be a positive number, got {}", num(v)),
        ))
    }
}

fn finite_non_negative(key: &str, v: f64) -> Result<(), KeyError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!("must be a number ≥ 0, got {}", num(v)),
        ))
    }
}

/// Upper bound of a quantity already known to be finite and in sign: what no iCub (or
/// any humanoid of its size) would use, so a typo of a few orders of magnitude is caught
/// by `--check-config` instead of surfacing as a diverging law.
fn at_most(key: &str, v: f64, max: f64, unit: &str) -> Result<(), KeyError> {
    if v.abs() <= max {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!(
                "{} {unit} is beyond the plausible range (at most {} {unit})",
                num(v),
                num(max)
            ),
        ))
    }
}

impl ControllerConfig {
    /// Plausible ranges of every quantity (after the sign checks of [`Self::check`]).
    fn check_ranges(&self) -> Result<(), KeyError> {
        let c = &self.control;
        let g = &c.gains;
        let each = |key: &str, v: &[f64], max: f64, unit: &str| -> Result<(), KeyError> {
            for (i, x) in v.iter().enumerate() {
                at_most(&format!("{key}[{i}]"), *x, max, unit)?;
            }
            Ok(())
        };
        each("control.gains.com_stiffness", &g.com_stiffness, 1e5, "N/m")?;
        each(
            "control.gains.linear_momentum_damping",
            &g.linear_momentum_damping,
            1e3,
            "s⁻¹",
        )?;
        each(
            "control.gains.angular_momentum_damping",
            &g.angular_momentum_damping,
            1e3,
            "s⁻¹",
        )?;
        each(
            "control.gains.angular_momentum_integral",
            &g.angular_momentum_integral,
            1e4,
            "s⁻²",
        )?;
        at_most("control.gains.posture_stiffness", g.posture_stiffness, 1e5, "s⁻²")?;
        at_most("control.gains.posture_damping", g.posture_damping, 1e3, "s⁻¹")?;
        let d = &c.distribution;
        at_most("control.distribution.moment_weight", d.moment_weight, 1e9, "")?;
        at_most(
            "control.distribution.min_normal_force",
            d.min_normal_force,
            1e4,
            "N",
        )?;
        each("control.distribution.sole_x", &d.sole_x, 1.0, "m")?;
        each("control.distribution.sole_y", &d.sole_y, 1.0, "m")?;
        at_most(
            "control.distribution.max_saturation_s",
            d.max_saturation_s,
            3600.0,
            "s",
        )?;
        let r = &c.regularisation;
        at_most("control.regularisation.force_task", r.force_task, 1e3, "")?;
        at_most(
            "control.regularisation.force_task_rank_tolerance",
            r.force_task_rank_tolerance,
            1.0,
            "",
        )?;
        at_most("control.regularisation.posture_task", r.posture_task, 1e3, "")?;
        if let ComReference::Sinusoid {
            amplitude,
            frequency,
            ramp_s,
            start_s,
            ..
        } = &c.com_reference
        {
            // The CoM of a standing iCub can move a few centimetres within its feet.
            at_most("control.com_reference.amplitude", *amplitude, 0.2, "m")?;
            at_most("control.com_reference.frequency", *frequency, 10.0, "Hz")?;
            at_most("control.com_reference.ramp_s", *ramp_s, 3600.0, "s")?;
            at_most("control.com_reference.start_s", *start_s, 1e6, "s")?;
        }
        for (name, limit) in &c.torque_limits {
            at_most(&format!("control.torque_limits.{name}"), *limit, 1e4, "N·m")?;
        }
        at_most("control.default_torque_limit", c.default_torque_limit, 1e4, "N·m")?;
        at_most("control.torque_rate_limit", c.torque_rate_limit, 1e7, "N·m/s")?;
        at_most("control.blend_s", c.blend_s, 3600.0, "s")?;
        let l = &self.loop_;
        at_most("loop.lockstep_timeout_s", l.lockstep_timeout_s, 3600.0, "s")?;
        at_most("loop.deadline_window_s", l.deadline_window_s, 3600.0, "s")?;
        at_most("loop.checking_s", l.checking_s, 3600.0, "s")?;
        at_most("loop.mode_timeout_s", l.mode_timeout_s, 3600.0, "s")?;
        let s = &self.safety;
        at_most(
            "safety.position_margin",
            s.position_margin,
            std::f64::consts::PI,
            "rad",
        )?;
        at_most("safety.max_joint_velocity", s.max_joint_velocity, 100.0, "rad/s")?;
        for (name, q) in &self.model.locked_positions {
            at_most(
                &format!("model.locked_positions.{name}"),
                *q,
                2.0 * std::f64::consts::PI,
                "rad",
            )?;
        }
        Ok(())
    }
}

fn each_positive(key: &str, v: &[f64]) -> Result<(), KeyError> {
    for (i, x) in v.iter().enumerate() {
        finite_positive(&format!("{key}[{i}]"), *x)?;
    }
    Ok(())
}

fn each_non_negative(key: &str, v: &[f64]) -> Result<(), KeyError> {
    for (i, x) in v.iter().enumerate() {
        finite_non_negative(&format!("{key}[{i}]"), *x)?;
    }
    Ok(())
}

fn interval(key: &str, v: [f64; 2]) -> Result<(), KeyError> {
    if v.iter().all(|x| x.is_finite()) && v[0] < 0.0 && v[1] > 0.0 {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!("must be [lower, upper] with lower < 0 < upper (m, around the sole origin), got {v:?}"),
        ))
    }
}

impl ControllerConfig {
    /// Checks every value that can be checked without the model.
    pub fn check(&self) -> Result<(), KeyError> {
        let m = &self.model;
        if m.controlled_joints.is_empty() {
            return Err(KeyError::new("model.controlled_joints", "lists no joint"));
        }
        for (i, name) in m.controlled_joints.iter().enumerate() {
            if let Some(first) = m.controlled_joints[..i].iter().position(|n| n == name) {
                return Err(KeyError::new(
                    format!("model.controlled_joints[{i}]"),
                    format!("`{name}` is listed twice (first at index {first})"),
                ));
            }
        }
        for (name, q) in &m.locked_positions {
            if !q.is_finite() {
                return Err(KeyError::new(
                    format!("model.locked_positions.{name}"),
                    format!("must be a finite angle (rad), got {}", num(*q)),
                ));
            }
            if m.controlled_joints.contains(name) {
                return Err(KeyError::new(
                    format!("model.locked_positions.{name}"),
                    format!("`{name}` is a controlled joint and cannot be locked"),
                ));
            }
        }

        let c = &self.control;
        let g = &c.gains;
        each_positive("control.gains.com_stiffness", &g.com_stiffness)?;
        each_positive(
            "control.gains.linear_momentum_damping",
            &g.linear_momentum_damping,
        )?;
        each_positive(
            "control.gains.angular_momentum_damping",
            &g.angular_momentum_damping,
        )?;
        each_non_negative(
            "control.gains.angular_momentum_integral",
            &g.angular_momentum_integral,
        )?;
        finite_positive("control.gains.posture_stiffness", g.posture_stiffness)?;
        finite_positive("control.gains.posture_damping", g.posture_damping)?;
        for (name, w) in &g.posture_weights {
            finite_positive(&format!("control.gains.posture_weights.{name}"), *w)?;
        }
        let d = &c.distribution;
        finite_positive("control.distribution.moment_weight", d.moment_weight)?;
        finite_non_negative("control.distribution.min_normal_force", d.min_normal_force)?;
        interval("control.distribution.sole_x", d.sole_x)?;
        interval("control.distribution.sole_y", d.sole_y)?;
        finite_non_negative("control.distribution.max_saturation_s", d.max_saturation_s)?;
        finite_non_negative("control.distribution.max_normal_force", d.max_normal_force)?;
        finite_positive("control.distribution.friction", d.friction)?;
        if !(0.0..1.0).contains(&d.friction_margin) {
            return Err(KeyError::new(
                "control.distribution.friction_margin",
                format!("must be in [0, 1) (a fraction of μ), got {}", d.friction_margin),
            ));
        }
        finite_positive(
            "control.distribution.residual_angular_weight",
            d.residual_angular_weight,
        )?;
        let r = &c.regularisation;
        finite_non_negative("control.regularisation.force_task", r.force_task)?;
        finite_non_negative(
            "control.regularisation.force_task_rank_tolerance",
            r.force_task_rank_tolerance,
        )?;
        finite_non_negative("control.regularisation.posture_task", r.posture_task)?;
        if let ComReference::Sinusoid {
            amplitude,
            frequency,
            axis,
            ramp_s,
            start_s,
        } = &c.com_reference
        {
            finite_non_negative("control.com_reference.amplitude", *amplitude)?;
            finite_positive("control.com_reference.frequency", *frequency)?;
            finite_non_negative("control.com_reference.ramp_s", *ramp_s)?;
            finite_non_negative("control.com_reference.start_s", *start_s)?;
            let norm = axis.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm.is_nan() || (norm - 1.0).abs() > 1e-6 {
                return Err(KeyError::new(
                    "control.com_reference.axis",
                    format!("must be a unit vector (world axes), got {axis:?} of length {norm}"),
                ));
            }
        }
        for (name, limit) in &c.torque_limits {
            finite_positive(&format!("control.torque_limits.{name}"), *limit)?;
        }
        finite_positive("control.default_torque_limit", c.default_torque_limit)?;
        finite_positive("control.torque_rate_limit", c.torque_rate_limit)?;
        finite_non_negative("control.blend_s", c.blend_s)?;
        let e = &c.estimator;
        finite_non_negative("control.estimator.anchor_hysteresis", e.anchor_hysteresis)?;
        finite_non_negative("control.estimator.contact_force", e.contact_force)?;
        finite_positive("control.estimator.max_foot_tilt", e.max_foot_tilt)?;
        finite_non_negative("control.estimator.cop_edge_margin", e.cop_edge_margin)?;
        interval("control.estimator.sole_x", e.sole_x)?;
        interval("control.estimator.sole_y", e.sole_y)?;
        if let Err((key, why)) = c.sequence.check() {
            return Err(KeyError::new(format!("control.sequence.{key}"), why));
        }
        if !c.sequence.steps.is_empty() && d.solver != wbc_control::config::DistributionSolver::Qp {
            return Err(KeyError::new(
                "control.sequence.steps",
                "need control.distribution.solver = \"qp\" (the pseudoinverse cannot unload a foot)",
            ));
        }

        let l = &self.loop_;
        if !(l.rate_hz.is_finite() && l.rate_hz >= 1.0 && l.rate_hz <= 10_000.0) {
            return Err(KeyError::new(
                "loop.rate_hz",
                format!("must be within 1–10000 Hz, got {}", num(l.rate_hz)),
            ));
        }
        if l.stale_periods == 0 {
            return Err(KeyError::new("loop.stale_periods", "must be at least 1"));
        }
        finite_positive("loop.lockstep_timeout_s", l.lockstep_timeout_s)?;
        finite_positive("loop.deadline_window_s", l.deadline_window_s)?;
        if l.deadline_window_s * l.rate_hz > 100_000.0 {
            return Err(KeyError::new(
                "loop.deadline_window_s",
                "spans more than 100000 periods: use a shorter window",
            ));
        }
        finite_non_negative("loop.checking_s", l.checking_s)?;
        finite_positive("loop.mode_timeout_s", l.mode_timeout_s)?;

        wbc_ipc::ChannelNames::new(&self.channels.robot_prefix, &self.channels.controller_prefix).map_err(
            |e| {
                let key = if wbc_ipc::ChannelNames::new(&self.channels.robot_prefix, "/x").is_err() {
                    "channels.robot_prefix"
                } else {
                    "channels.controller_prefix"
                };
                KeyError::new(key, e.to_string())
            },
        )?;

        if self.realtime.priority > 99 {
            return Err(KeyError::new(
                "realtime.priority",
                format!(
                    "SCHED_FIFO priorities are 1–99 (0: off), got {}",
                    self.realtime.priority
                ),
            ));
        }
        if let Some(cpu) = self.realtime.cpu {
            if cpu >= libc::CPU_SETSIZE as usize {
                return Err(KeyError::new(
                    "realtime.cpu",
                    format!("CPU {cpu} exceeds CPU_SETSIZE"),
                ));
            }
        }

        let s = &self.safety;
        finite_non_negative("safety.position_margin", s.position_margin)?;
        finite_positive("safety.max_joint_velocity", s.max_joint_velocity)?;
        if !(s.weight_tolerance.is_finite() && s.weight_tolerance > 0.0 && s.weight_tolerance <= 1.0) {
            return Err(KeyError::new(
                "safety.weight_tolerance",
                format!("must be a fraction in (0, 1], got {}", s.weight_tolerance),
            ));
        }
        if !(s.min_foot_load.is_finite() && (0.0..=0.5).contains(&s.min_foot_load)) {
            return Err(KeyError::new(
                "safety.min_foot_load",
                format!("must be a fraction in [0, 0.5], got {}", s.min_foot_load),
            ));
        }
        self.check_ranges()
    }

    /// Checks the joint and frame names against the (full) model.
    pub fn check_against_model(&self, model: &Model) -> Result<(), KeyError> {
        for (i, name) in self.model.controlled_joints.iter().enumerate() {
            if model.joint_index(name).is_none() {
                return Err(KeyError::new(
                    format!("model.controlled_joints[{i}]"),
                    format!("the model has no moving joint `{name}`"),
                ));
            }
        }
        for (name, q) in &self.model.locked_positions {
            let Some(j) = model.joint_index(name) else {
                return Err(KeyError::new(
                    format!("model.locked_positions.{name}"),
                    format!("the model has no moving joint `{name}`"),
                ));
            };
            let l = model.joint_limits(j);
            if *q < l.lower || *q > l.upper {
                return Err(KeyError::new(
                    format!("model.locked_positions.{name}"),
                    format!("{q} rad is outside the joint's limits [{}, {}]", l.lower, l.upper),
                ));
            }
        }
        for name in self.control.torque_limits.keys() {
            if !self.model.controlled_joints.contains(name) {
                return Err(KeyError::new(
                    format!("control.torque_limits.{name}"),
                    format!("`{name}` is not a controlled joint"),
                ));
            }
        }
        let c = &self.control;
        for (key, frame) in [
            ("control.left_sole", &c.left_sole),
            ("control.right_sole", &c.right_sole),
        ] {
            if model.frame_id(frame).is_err() {
                return Err(KeyError::new(key, format!("the model has no frame `{frame}`")));
            }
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

/// 1-based line and column (in characters) of byte `offset` of `text`.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text.as_bytes()[..offset];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let start = before.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    let column = String::from_utf8_lossy(&before[start..]).chars().count() + 1;
    (line, column)
}

/// One step of a key path: a table key or an array index.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Segment {
    Key(String),
    Index(usize),
}

fn parse_key_path(path: &str) -> Vec<Segment> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (name, mut rest) = part.find('[').map_or((part, ""), |i| (&part[..i], &part[i..]));
        if !name.is_empty() {
            out.push(Segment::Key(name.to_string()));
        }
        while let (Some(open), Some(close)) = (rest.find('['), rest.find(']')) {
            if let Ok(i) = rest[open + 1..close].parse() {
                out.push(Segment::Index(i));
            }
            rest = &rest[close + 1..];
        }
    }
    out
}

fn render_key_path(path: &[Segment]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Segment::Key(k) if s.is_empty() => s.push_str(k),
            Segment::Key(k) => {
                s.push('.');
                s.push_str(k);
            }
            Segment::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// Line and column of the deepest part of `key` present in `text` (a key missing from
/// the file is reported where its table is).
fn locate(text: &str, key: &str) -> Option<(usize, usize)> {
    let doc = DeTable::parse(text).ok()?;
    let mut best = None;
    let mut value: Option<&DeValue> = None;
    let mut table: Option<&DeTable> = Some(doc.get_ref());
    for seg in parse_key_path(key) {
        let hit = match seg {
            Segment::Key(name) => table
                .and_then(|t| t.iter().find(|(k, _)| k.get_ref() == &name))
                .map(|(k, v)| (k.span().start, v.get_ref())),
            Segment::Index(i) => value
                .and_then(|v| v.as_array())
                .and_then(|items| items.get(i))
                .map(|item| (item.span().start, item.get_ref())),
        };
        let Some((start, v)) = hit else { break };
        best = Some(start);
        value = Some(v);
        table = v.as_table();
    }
    best.map(|o| line_column(text, o))
}

/// The key path at byte `offset` of `text` (where the parser or serde complained).
fn key_at(text: &str, offset: usize) -> String {
    let Ok(doc) = DeTable::parse(text) else {
        return String::new();
    };
    let mut path = Vec::new();
    find_in_table(doc.get_ref(), offset, &mut path);
    render_key_path(&path)
}

fn find_in_table(table: &DeTable, offset: usize, path: &mut Vec<Segment>) -> bool {
    for (k, v) in table.iter() {
        path.push(Segment::Key(k.get_ref().to_string()));
        if k.span().contains(&offset)
            || find_in_value(v.get_ref(), offset, path)
            || v.span().contains(&offset)
        {
            return true;
        }
        path.pop();
    }
    false
}

// A `[table]` header's span does not cover the keys below it, so tables and arrays are
// searched whatever their own span says.
fn find_in_value(value: &DeValue, offset: usize, path: &mut Vec<Segment>) -> bool {
    match value {
        DeValue::Table(t) => find_in_table(t, offset, path),
        DeValue::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                path.push(Segment::Index(i));
                if find_in_value(item.get_ref(), offset, path) || item.span().contains(&offset) {
                    return true;
                }
                path.pop();
            }
            false
        }
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_paths_round_trip() {
        for p in ["a", "a.b", "control.gains.com_stiffness[2]", "x[1][0].y"] {
            assert_eq!(render_key_path(&parse_key_path(p)), p);
        }
    }

    #[test]
    fn line_column_counts_characters() {
        let text = "a = 1\nµb = 2\n";
        assert_eq!(line_column(text, 0), (1, 1));
        let off = text.find('b').unwrap();
        assert_eq!(line_column(text, off), (2, 2));
    }

    #[test]
    fn locate_finds_nested_keys_and_array_items() {
        let text = "[control.gains]\ncom_stiffness = [1.0, 2.0, 3.0]\n\n[loop]\nrate_hz = 5.0\n";
        assert_eq!(locate(text, "loop.rate_hz"), Some((5, 1)));
        assert_eq!(locate(text, "control.gains.com_stiffness"), Some((2, 1)));
        assert_eq!(locate(text, "control.gains.com_stiffness[1]"), Some((2, 23)));
        // Missing key: reported at the deepest part that exists.
        assert_eq!(locate(text, "loop.mode"), Some((4, 2)));
    }

    #[test]
    fn key_at_names_the_enclosing_key() {
        let text = "[loop]\nrate_hz = 5.0\nmode = \"x\"\n";
        let off = text.find("\"x\"").unwrap();
        assert_eq!(key_at(text, off), "loop.mode");
    }
}
