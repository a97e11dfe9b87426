//! `config/plant.toml`: every parameter of the emulated robot.
//!
//! Every table rejects unknown keys, and every error names the file, the line, the column
//! and the key (`config/plant.toml:42:1: contact.friction: must be ≥ 0, got -0.5`).
//! Checks that need the model (joint names, links, patterns) happen in
//! [`crate::Plant::new`], which reports the key path; [`ConfigSource::locate`] turns that
//! path back into a line.
//!
//! Every key has a default, so an empty file (or no file at all) gives the robot that
//! `docs/plant.md` describes.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use toml::de::{DeTable, DeValue};

/// How the plant paces its ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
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
    /// URDF of the robot. Relative paths are resolved against the configuration file's
    /// directory; without a configuration file, against the current directory.
    /// `None`: the shipped `models/iCubGenova04/model.urdf`.
    pub model: Option<PathBuf>,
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
}

/// `[push_limits]`: the largest push the plant takes (scripted or requested). A push far
/// beyond what a person or an obstacle exerts only makes the simulation diverge.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PushLimitsConfig {
    /// Largest force magnitude, N (default 1000 N, three times the iCub's weight).
    pub max_force: f64,
    /// Largest torque magnitude, N·m (default 100 N·m, the weight on a 0.3 m lever).
    pub max_torque: f64,
}

impl Default for PushLimitsConfig {
    fn default() -> Self {
        Self {
            max_force: 1000.0,
            max_torque: 100.0,
        }
    }
}

/// `[time]`
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimeConfig {
    /// Period of the published state, s (the iCub's 1 kHz).
    pub publish_period: f64,
    /// Integration steps per publish period.
    pub substeps: u32,
    /// Pacing; `--mode` overrides it.
    pub mode: TimeMode,
    /// Lock-step: wall-clock time without an answer after which the plant falls back to
    /// real-time pacing, s.
    pub lockstep_timeout: f64,
    /// Lock-step: how long to wait for the very first answer, s; 0 waits forever.
    pub lockstep_start_timeout: f64,
    /// Period of the republished joint description, s of simulated time.
    pub joint_info_period: f64,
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
    pub lag: f64,
    /// Watchdog: simulated time without a fresh valid command after which the joints go
    /// to position hold, s.
    pub command_timeout: f64,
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
    pub settle_time: f64,
}

/// `[contact]`
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactConfig {
    /// Sole frames of the left and right foot (z up, the contact surface).
    pub left_sole: String,
    pub right_sole: String,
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
}

/// `[sensors]`
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorsConfig {
    /// Seed of the noise generator (the same seed gives the same noise).
    pub seed: u64,
    /// Encoder resolution, rad; 0: exact positions.
    pub encoder_resolution: f64,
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
    pub start: f64,
    /// s
    pub duration: f64,
}

impl Default for TimeConfig {
    fn default() -> Self {
        Self {
            publish_period: 0.001,
            substeps: 2,
            mode: TimeMode::Realtime,
            lockstep_timeout: 1.0,
            lockstep_start_timeout: 0.0,
            joint_info_period: 1.0,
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
            friction: 0.5,
            normal_stiffness: 2.0e6,
            normal_damping: 4.0e3,
            tangential_stiffness: 2.0e6,
            tangential_damping: 4.0e3,
            max_iterations: 8,
        }
    }
}

impl Default for SensorsConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            encoder_resolution: 0.0,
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
        }
    }
}

/// A problem with a configuration value, found without the model or with it: the key
/// path (`contact.friction`, `push[1].link`) and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyError {
    pub key: KeyPath,
    pub message: String,
}

/// A dotted key path with array indices, as written in TOML.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct KeyPath(pub Vec<KeySegment>);

/// One element of a [`KeyPath`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum KeySegment {
    Key(String),
    Index(usize),
}

impl KeyPath {
    /// Parses `a.b[2].c` (keys must not contain `.` or `[`; joint names do not).
    pub fn parse(path: &str) -> Self {
        let mut segs = Vec::new();
        for part in path.split('.') {
            let (name, mut rest) = match part.find('[') {
                Some(i) => (&part[..i], &part[i..]),
                None => (part, ""),
            };
            if !name.is_empty() {
                segs.push(KeySegment::Key(name.to_string()));
            }
            while let Some(end) = rest.find(']') {
                if let Ok(i) = rest[1..end].parse() {
                    segs.push(KeySegment::Index(i));
                }
                rest = &rest[end + 1..];
            }
        }
        Self(segs)
    }

    pub fn push_key(mut self, key: &str) -> Self {
        self.0.push(KeySegment::Key(key.to_string()));
        self
    }
}

impl fmt::Display for KeyPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, s) in self.0.iter().enumerate() {
            match s {
                KeySegment::Key(k) if i == 0 => write!(f, "{k}")?,
                KeySegment::Key(k) => write!(f, ".{k}")?,
                KeySegment::Index(n) => write!(f, "[{n}]")?,
            }
        }
        Ok(())
    }
}

impl KeyError {
    pub fn new(key: &str, message: impl Into<String>) -> Self {
        Self {
            key: KeyPath::parse(key),
            message: message.into(),
        }
    }
}

impl fmt::Display for KeyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.message)
    }
}

/// Why a configuration could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: cannot read the configuration: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Syntax, type, unknown key or bad value, located in the file.
    #[error("{}", display_invalid(.path, *.line, *.column, .key, .message))]
    Invalid {
        path: PathBuf,
        /// 1-based; 0 when unknown (a default value was wrong).
        line: usize,
        column: usize,
        /// Empty when the error is not about one key (a syntax error).
        key: String,
        message: String,
    },
}

fn display_invalid(path: &Path, line: usize, column: usize, key: &str, message: &str) -> String {
    let mut s = path.display().to_string();
    if line > 0 {
        s.push_str(&format!(":{line}:{column}"));
    }
    if !key.is_empty() {
        s.push_str(&format!(": {key}"));
    }
    s.push_str(": ");
    s.push_str(message);
    s
}

/// The text a configuration was read from, to locate keys in it.
#[derive(Debug, Clone)]
pub struct ConfigSource {
    pub path: PathBuf,
    pub text: String,
}

impl ConfigSource {
    /// 1-based line and column of the key at `path` (of its deepest part that exists in
    /// the file: a missing key is reported where its table starts).
    pub fn locate(&self, path: &KeyPath) -> Option<(usize, usize)> {
        let doc = DeTable::parse(&self.text).ok()?;
        let mut best: Option<usize> = None;
        let mut table: &DeTable = doc.get_ref();
        let mut value: Option<&DeValue> = None;
        for seg in &path.0 {
            match (seg, value) {
                (KeySegment::Key(k), None) | (KeySegment::Key(k), Some(DeValue::Table(_))) => {
                    if let Some(DeValue::Table(t)) = value {
                        table = t;
                    }
                    let Some((key, v)) = table.iter().find(|(key, _)| key.get_ref() == k) else {
                        break;
                    };
                    best = Some(key.span().start);
                    value = Some(v.get_ref());
                }
                (KeySegment::Index(i), Some(DeValue::Array(a))) => {
                    let Some(item) = a.get(*i) else { break };
                    best = Some(item.span().start);
                    value = Some(item.get_ref());
                }
                _ => break,
            }
        }
        best.map(|offset| line_column(&self.text, offset))
    }

    /// The key path of whatever the byte `offset` lies in.
    pub fn key_at(&self, offset: usize) -> KeyPath {
        let mut path = KeyPath::default();
        if let Ok(doc) = DeTable::parse(&self.text) {
            key_at_table(doc.get_ref(), offset, &mut path);
        }
        path
    }

    /// A located [`ConfigError`] for a [`KeyError`].
    pub fn error(&self, e: &KeyError) -> ConfigError {
        let (line, column) = self.locate(&e.key).unwrap_or((0, 0));
        ConfigError::Invalid {
            path: self.path.clone(),
            line,
            column,
            key: e.key.to_string(),
            message: e.message.clone(),
        }
    }
}

fn key_at_table(table: &DeTable, offset: usize, path: &mut KeyPath) -> bool {
    for (k, v) in table.iter() {
        if k.span().contains(&offset) {
            path.0.push(KeySegment::Key(k.get_ref().to_string()));
            return true;
        }
        if v.span().contains(&offset) || span_of_value_contains(v.get_ref(), offset) {
            path.0.push(KeySegment::Key(k.get_ref().to_string()));
            key_at_value(v.get_ref(), offset, path);
            return true;
        }
    }
    false
}

fn key_at_value(value: &DeValue, offset: usize, path: &mut KeyPath) {
    match value {
        DeValue::Table(t) => {
            key_at_table(t, offset, path);
        }
        DeValue::Array(a) => {
            for (i, item) in a.iter().enumerate() {
                if item.span().contains(&offset) || span_of_value_contains(item.get_ref(), offset) {
                    path.0.push(KeySegment::Index(i));
                    key_at_value(item.get_ref(), offset, path);
                    return;
                }
            }
        }
        _ => {}
    }
}

// A `[table]` or `[[array]]` header's value span does not always cover its keys, which
// may sit many lines below; look inside.
fn span_of_value_contains(value: &DeValue, offset: usize) -> bool {
    match value {
        DeValue::Table(t) => t.iter().any(|(k, v)| {
            k.span().contains(&offset)
                || span_of_value_contains(v.get_ref(), offset)
                || v.span().contains(&offset)
        }),
        DeValue::Array(a) => a
            .iter()
            .any(|item| item.span().contains(&offset) || span_of_value_contains(item.get_ref(), offset)),
        _ => false,
    }
}

/// 1-based line and column (in characters) of byte `offset`.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text.as_bytes()[..offset];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let line_start = before.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    let column = String::from_utf8_lossy(&before[line_start..]).chars().count() + 1;
    (line, column)
}

/// A configuration and, when it came from a file, the text to locate errors in.
#[derive(Debug, Clone)]
pub struct LoadedConfig {
    pub config: PlantConfig,
    pub source: Option<ConfigSource>,
}

impl LoadedConfig {
    /// The built-in defaults.
    pub fn defaults() -> Self {
        Self {
            config: PlantConfig::default(),
            source: None,
        }
    }

    /// Reads, parses and checks a configuration file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_str(&text, path)
    }

    /// Parses and checks configuration text; `path` names it in errors and anchors the
    /// relative model path.
    pub fn from_str(text: &str, path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let source = ConfigSource {
            path: path.as_ref().to_path_buf(),
            text: text.to_string(),
        };
        let config: PlantConfig = toml::from_str(text).map_err(|e| {
            let (line, column, key) = match e.span() {
                Some(span) => {
                    let (l, c) = line_column(text, span.start);
                    (l, c, source.key_at(span.start).to_string())
                }
                None => (0, 0, String::new()),
            };
            // A duplicate key makes the document unparsable for `key_at`; its span covers
            // the key itself.
            let key = match (key.is_empty(), e.span()) {
                (true, Some(span)) => text.get(span).unwrap_or_default().trim().to_string(),
                _ => key,
            };
            ConfigError::Invalid {
                path: source.path.clone(),
                line,
                column,
                key,
                message: e.message().trim().to_string(),
            }
        })?;
        if let Err(e) = config.check() {
            return Err(source.error(&e));
        }
        Ok(Self {
            config,
            source: Some(source),
        })
    }

    /// A [`ConfigError`] for a key problem found later (for example by the model
    /// checks of [`crate::Plant::new`]).
    pub fn error(&self, e: &KeyError) -> ConfigError {
        match &self.source {
            Some(s) => s.error(e),
            None => ConfigError::Invalid {
                path: PathBuf::from("<built-in defaults>"),
                line: 0,
                column: 0,
                key: e.key.to_string(),
                message: e.message.clone(),
            },
        }
    }

    /// The URDF to load: the configured path (relative to the configuration file), or
    /// the shipped model.
    pub fn model_path(&self) -> PathBuf {
        match (&self.config.model, &self.source) {
            (Some(p), Some(src)) if p.is_relative() => {
                src.path.parent().map_or_else(|| p.clone(), |dir| dir.join(p))
            }
            (Some(p), _) => p.clone(),
            (None, _) => default_model_path(),
        }
    }
}

/// The shipped model: `models/iCubGenova04/model.urdf` under the current directory if it
/// is there (a workspace checkout), else under the workspace this binary was built from.
pub fn default_model_path() -> PathBuf {
    let rel = Path::new("models/iCubGenova04/model.urdf");
    if rel.exists() {
        return rel.to_path_buf();
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(rel)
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

fn positive(key: &str, v: f64) -> Result<(), KeyError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!("must be a finite number > 0, got {}", num(v)),
        ))
    }
}

fn non_negative(key: &str, v: f64) -> Result<(), KeyError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(KeyError::new(
            key,
            format!("must be a finite number ≥ 0, got {}", num(v)),
        ))
    }
}

/// Upper bound of a quantity already known to be finite and in sign: what no emulated
/// iCub would use. A typo of a few orders of magnitude is caught when the file is read,
/// with its line, instead of hanging the start-up (a settling time of 1e9 s) or making the
/// simulation diverge.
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

/// Longest wait the plant accepts for anything (lock-step timeouts), s.
pub const MAX_WAIT_S: f64 = 86_400.0;

impl PlantConfig {
    /// Plausible ranges of every quantity (after the sign checks of [`Self::check`]).
    fn check_ranges(&self) -> Result<(), KeyError> {
        let t = &self.time;
        at_most("time.lockstep_timeout", t.lockstep_timeout, MAX_WAIT_S, "s")?;
        at_most(
            "time.lockstep_start_timeout",
            t.lockstep_start_timeout,
            MAX_WAIT_S,
            "s",
        )?;
        at_most("time.joint_info_period", t.joint_info_period, 3600.0, "s")?;
        let j = &self.joints;
        at_most("joints.hold_kp", j.hold_kp, 1e6, "N·m/rad")?;
        at_most("joints.hold_kd", j.hold_kd, 1e4, "N·m·s/rad")?;
        at_most("joints.damping_scale", j.damping_scale, 1e3, "")?;
        for (name, v) in &j.effort_limits {
            at_most(&format!("joints.effort_limits.{name}"), *v, 1e5, "N·m")?;
        }
        let pc = &self.position_control;
        at_most("position_control.kp", pc.kp, 1e6, "N·m/rad")?;
        at_most("position_control.kd", pc.kd, 1e4, "N·m·s/rad")?;
        for (name, g) in &pc.gains {
            at_most(&format!("position_control.gains.{name}.kp"), g.kp, 1e6, "N·m/rad")?;
            at_most(
                &format!("position_control.gains.{name}.kd"),
                g.kd,
                1e4,
                "N·m·s/rad",
            )?;
        }
        at_most("torque_control.lag", self.torque_control.lag, 10.0, "s")?;
        at_most(
            "torque_control.command_timeout",
            self.torque_control.command_timeout,
            10.0,
            "s",
        )?;
        for (name, v) in &self.initial_posture.joints {
            at_most(
                &format!("initial_posture.joints.{name}"),
                *v,
                2.0 * std::f64::consts::PI,
                "rad",
            )?;
        }
        // Settling is simulated before the first state is published: 60 s take a few
        // seconds of wall time, 1e9 s would hang the start-up.
        at_most(
            "initial_posture.settle_time",
            self.initial_posture.settle_time,
            60.0,
            "s",
        )?;
        let c = &self.contact;
        at_most("contact.friction", c.friction, 10.0, "")?;
        at_most("contact.normal_stiffness", c.normal_stiffness, 1e9, "N/m")?;
        at_most("contact.normal_damping", c.normal_damping, 1e7, "N·s/m")?;
        at_most("contact.tangential_stiffness", c.tangential_stiffness, 1e9, "N/m")?;
        at_most("contact.tangential_damping", c.tangential_damping, 1e7, "N·s/m")?;
        if c.max_iterations > 1000 {
            return Err(KeyError::new("contact.max_iterations", "must be at most 1000"));
        }
        let s = &self.sensors;
        at_most("sensors.encoder_resolution", s.encoder_resolution, 0.1, "rad")?;
        at_most("sensors.ft_force_noise", s.ft_force_noise, 1e3, "N")?;
        at_most("sensors.ft_torque_noise", s.ft_torque_noise, 1e2, "N·m")?;
        for (name, off) in &s.ft_offset {
            for (i, x) in off.iter().enumerate() {
                at_most(&format!("sensors.ft_offset.{name}[{i}]"), *x, 1e4, "N or N·m")?;
            }
        }
        at_most("fall.base_height_min", self.fall.base_height_min, 10.0, "m")?;
        at_most("fall.max_tilt", self.fall.max_tilt, std::f64::consts::PI, "rad")?;
        let l = &self.push_limits;
        at_most("push_limits.max_force", l.max_force, 1e5, "N")?;
        at_most("push_limits.max_torque", l.max_torque, 1e4, "N·m")?;
        for (i, p) in self.pushes.iter().enumerate() {
            at_most(&format!("push[{i}].start"), p.start, 1e6, "s")?;
            at_most(&format!("push[{i}].duration"), p.duration, 1e6, "s")?;
        }
        Ok(())
    }
}

impl PlantConfig {
    /// Checks every value that can be checked without the model.
    pub fn check(&self) -> Result<(), KeyError> {
        let t = &self.time;
        positive("time.publish_period", t.publish_period)?;
        if t.publish_period > 0.1 {
            return Err(KeyError::new(
                "time.publish_period",
                format!("{} s is not a control period (at most 0.1 s)", t.publish_period),
            ));
        }
        if t.substeps == 0 || t.substeps > 100 {
            return Err(KeyError::new(
                "time.substeps",
                format!("must be between 1 and 100, got {}", t.substeps),
            ));
        }
        let period_ns = t.publish_period * 1e9;
        if (period_ns - period_ns.round()).abs() > 1e-6
            || !(period_ns.round() as u64).is_multiple_of(u64::from(t.substeps))
        {
            return Err(KeyError::new(
                "time.substeps",
                format!(
                    "the publish period ({period_ns} ns) must be a whole number of nanoseconds divisible by \
                     the {} substeps",
                    t.substeps
                ),
            ));
        }
        positive("time.lockstep_timeout", t.lockstep_timeout)?;
        non_negative("time.lockstep_start_timeout", t.lockstep_start_timeout)?;
        positive("time.joint_info_period", t.joint_info_period)?;

        let j = &self.joints;
        non_negative("joints.hold_kp", j.hold_kp)?;
        non_negative("joints.hold_kd", j.hold_kd)?;
        non_negative("joints.damping_scale", j.damping_scale)?;
        for (name, v) in &j.effort_limits {
            non_negative(&format!("joints.effort_limits.{name}"), *v)?;
        }
        for (i, p) in j.held.iter().enumerate() {
            if p.is_empty() {
                return Err(KeyError::new(&format!("joints.held[{i}]"), "empty joint name"));
            }
        }

        let pc = &self.position_control;
        non_negative("position_control.kp", pc.kp)?;
        non_negative("position_control.kd", pc.kd)?;
        for (name, g) in &pc.gains {
            non_negative(&format!("position_control.gains.{name}.kp"), g.kp)?;
            non_negative(&format!("position_control.gains.{name}.kd"), g.kd)?;
        }

        non_negative("torque_control.lag", self.torque_control.lag)?;
        positive(
            "torque_control.command_timeout",
            self.torque_control.command_timeout,
        )?;

        for (name, v) in &self.initial_posture.joints {
            if !v.is_finite() {
                return Err(KeyError::new(
                    &format!("initial_posture.joints.{name}"),
                    format!("must be finite, got {v}"),
                ));
            }
        }
        non_negative("initial_posture.settle_time", self.initial_posture.settle_time)?;

        let c = &self.contact;
        non_negative("contact.friction", c.friction)?;
        positive("contact.normal_stiffness", c.normal_stiffness)?;
        non_negative("contact.normal_damping", c.normal_damping)?;
        positive("contact.tangential_stiffness", c.tangential_stiffness)?;
        non_negative("contact.tangential_damping", c.tangential_damping)?;
        if c.max_iterations == 0 {
            return Err(KeyError::new("contact.max_iterations", "must be at least 1"));
        }
        if c.left_sole == c.right_sole {
            return Err(KeyError::new(
                "contact.right_sole",
                format!("is the same frame as contact.left_sole (`{}`)", c.left_sole),
            ));
        }

        let s = &self.sensors;
        non_negative("sensors.encoder_resolution", s.encoder_resolution)?;
        non_negative("sensors.ft_force_noise", s.ft_force_noise)?;
        non_negative("sensors.ft_torque_noise", s.ft_torque_noise)?;
        for (name, off) in &s.ft_offset {
            if off.iter().any(|x| !x.is_finite()) {
                return Err(KeyError::new(
                    &format!("sensors.ft_offset.{name}"),
                    "every component must be finite",
                ));
            }
        }

        let imu = &self.imu;
        if imu.frame.is_empty() {
            return Err(KeyError::new("imu.frame", "empty frame name"));
        }
        non_negative("imu.orientation_noise", imu.orientation_noise)?;
        non_negative("imu.gyro_noise", imu.gyro_noise)?;
        non_negative("imu.accel_noise", imu.accel_noise)?;
        for (key, v) in [
            ("imu.yaw_offset", imu.yaw_offset),
            ("imu.yaw_drift", imu.yaw_drift),
        ] {
            if !v.is_finite() {
                return Err(KeyError::new(key, format!("must be finite, got {v}")));
            }
        }
        for (key, b) in [
            ("imu.gyro_bias", imu.gyro_bias),
            ("imu.accel_bias", imu.accel_bias),
        ] {
            if b.iter().any(|x| !x.is_finite()) {
                return Err(KeyError::new(key, "every component must be finite"));
            }
        }

        if !self.fall.base_height_min.is_finite() {
            return Err(KeyError::new("fall.base_height_min", "must be finite"));
        }
        positive("fall.max_tilt", self.fall.max_tilt)?;

        let l = &self.push_limits;
        positive("push_limits.max_force", l.max_force)?;
        positive("push_limits.max_torque", l.max_torque)?;
        for (i, p) in self.pushes.iter().enumerate() {
            let key = |k: &str| format!("push[{i}].{k}");
            if p.force.iter().chain(&p.torque).any(|x| !x.is_finite()) {
                return Err(KeyError::new(&key("force"), "force and torque must be finite"));
            }
            if let Err(e) = check_push_size(p.force, p.torque, l) {
                let k = if matches!(e, PushTooLarge::Force { .. }) {
                    "force"
                } else {
                    "torque"
                };
                return Err(KeyError::new(&key(k), e.to_string()));
            }
            non_negative(&key("start"), p.start)?;
            positive(&key("duration"), p.duration)?;
        }
        self.check_ranges()
    }
}

/// A push beyond [`PushLimitsConfig`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PushTooLarge {
    #[error("force of {norm:.4e} N exceeds push_limits.max_force = {max:.4e} N")]
    Force { norm: f64, max: f64 },
    #[error("torque of {norm:.4e} N·m exceeds push_limits.max_torque = {max:.4e} N·m")]
    Torque { norm: f64, max: f64 },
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

/// Whether `name` matches `pattern`, where `*` stands for any run of characters.
pub fn glob_match(pattern: &str, name: &str) -> bool {
    let parts: Vec<&str> = pattern.split('*').collect();
    if parts.len() == 1 {
        return pattern == name;
    }
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if !name.starts_with(first) || name.len() < first.len() + last.len() || !name.ends_with(last) {
        return false;
    }
    let mut rest = &name[first.len()..name.len() - last.len()];
    for mid in &parts[1..parts.len() - 1] {
        match rest.find(mid) {
            Some(i) => rest = &rest[i + mid.len()..],
            None => return false,
        }
    }
    true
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
                &format!("{table_key}.{key}"),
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
        for (key, v) in table.iter().filter(|(k, _)| k.contains('*')) {
            if glob_match(key, joint) {
                if let Some(prev) = found {
                    return Err(KeyError::new(
                        &format!("{table_key}.{key}"),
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
    }

    #[test]
    fn unknown_key_is_located() {
        let text = "[time]\npublish_period = 0.001\n\n[contact]\nfriction = 0.5\nstifness = 3\n";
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
        assert!(e.starts_with("p.toml:3:1: contact.friction: must be"), "{e}");
        let text = "[[push]]\nlink = \"chest\"\nstart = 1.0\nduration = 0.1\n\n[[push]]\nlink = \"chest\"\nstart = 1.0\nduration = -1\n";
        let e = LoadedConfig::from_str(text, "p.toml").unwrap_err().to_string();
        assert!(e.starts_with("p.toml:9:1: push[1].duration: must be"), "{e}");
    }

    #[test]
    fn wrong_type_is_located() {
        let text = "[time]\nsubsteps = \"two\"\n";
        let e = LoadedConfig::from_str(text, "p.toml").unwrap_err().to_string();
        assert!(e.starts_with("p.toml:2:12: time.substeps:"), "{e}");
    }

    #[test]
    fn syntax_error_is_located() {
        let text = "[time]\nsubsteps = = 2\n";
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
    fn key_path_round_trip() {
        assert_eq!(KeyPath::parse("push[2].link").to_string(), "push[2].link");
        assert_eq!(KeyPath::parse("a.b").to_string(), "a.b");
    }
}
