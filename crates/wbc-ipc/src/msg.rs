//! Payload types exchanged over the wbc channels.
//!
//! Every payload is `#[repr(C)]`, self-contained (fixed-size arrays only) and carries an
//! explicit, versioned iceoryx2 type name. iceoryx2 compares type name, size and alignment
//! when a process opens an existing service, so two builds that disagree on a message
//! layout fail to connect (reported as [`crate::IpcError::IncompatibleVersion`]) instead
//! of reading garbage. **Bump the `.vN` suffix whenever a layout or a meaning changes.**
//!
//! Padding is spelled out as `_pad` fields so that the layout is the same for every
//! compiler and easy to mirror from Python `ctypes`; always initialise it with zero
//! (the constructors do).

use core::fmt;

use iceoryx2::prelude::*;

use crate::MAX_JOINTS;

/// Capacity of one joint name in [`JointInfo::names`], in bytes (NUL-padded UTF-8).
pub const JOINT_NAME_LEN: usize = 32;
/// Capacity of the link name in [`PushRequest::link`], in bytes (NUL-padded UTF-8).
pub const LINK_NAME_LEN: usize = 64;

/// Joint-state fault bit: the plant received no valid torque command in time and
/// fell back to its safe behaviour (damping / position hold).
pub const FAULT_WATCHDOG: u32 = 1;
/// Joint-state fault bit: the plant rejected a torque command (non-finite value,
/// wrong joint count or names checksum, stale sequence number).
pub const FAULT_BAD_COMMAND: u32 = 2;
/// Joint-state fault bit: a joint is at or beyond its position limit.
pub const FAULT_POSITION_LIMIT: u32 = 4;
/// Joint-state fault bit: at least one commanded torque was clipped to its effort limit.
pub const FAULT_TORQUE_SATURATED: u32 = 8;
/// Joint-state fault bit: the robot fell (simulator) or an emergency stop is active.
pub const FAULT_FELL: u32 = 16;
/// Joint-state fault bit: the plant's own sensors (encoders, F/T) report an error.
pub const FAULT_SENSOR: u32 = 32;

/// Versioned iceoryx2 type names. They are the wire contract: a Python `ctypes` mirror
/// must return exactly these strings from its `type_name()`.
pub mod type_names {
    /// [`super::JointState`]
    pub const JOINT_STATE: &str = "wbc.JointState.v1";
    /// [`super::JointInfo`]
    pub const JOINT_INFO: &str = "wbc.JointInfo.v1";
    /// [`super::FtMeasure`]
    pub const FT_MEASURE: &str = "wbc.FtMeasure.v1";
    /// [`super::ImuMeasure`]
    pub const IMU_MEASURE: &str = "wbc.ImuMeasure.v1";
    /// [`super::TorqueCommand`]
    pub const TORQUE_COMMAND: &str = "wbc.TorqueCommand.v2";
    /// [`super::Telemetry`]
    pub const TELEMETRY: &str = "wbc.Telemetry.v3";
    /// [`super::GroundTruth`]
    pub const GROUND_TRUTH: &str = "wbc.GroundTruth.v2";
    /// [`super::PushRequest`]
    pub const PUSH_REQUEST: &str = "wbc.PushRequest.v1";
    /// [`super::ModeRequest`]
    pub const MODE_REQUEST: &str = "wbc.ModeRequest.v1";
    /// [`super::ModeResponse`]
    pub const MODE_RESPONSE: &str = "wbc.ModeResponse.v1";
}

/// Common trait of every payload, so generic code (ports, caches) can reach the header.
pub trait Message: ZeroCopySend + Copy + fmt::Debug + 'static {
    /// The versioned iceoryx2 type name (same string as the `#[type_name]` attribute).
    const TYPE_NAME: &'static str;
    /// The common header.
    fn header(&self) -> &Header;
    /// The common header, mutable.
    fn header_mut(&mut self) -> &mut Header;
}

macro_rules! impl_message {
    ($t:ty, $name:expr) => {
        impl Message for $t {
            const TYPE_NAME: &'static str = $name;
            fn header(&self) -> &Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }
        }

        impl Default for $t {
            fn default() -> Self {
                Self::zeroed()
            }
        }
    };
}

/// Header that starts every message.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("wbc.Header.v1")]
pub struct Header {
    /// Publisher's sequence number, strictly increasing per publisher.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` time in ns at which the content is valid (see [`crate::monotonic_ns`]).
    pub stamp_ns: u64,
    /// Simulator time in ns; 0 on real hardware.
    pub sim_time_ns: u64,
}

impl Header {
    /// Builds a header.
    pub const fn new(seq: u64, stamp_ns: u64, sim_time_ns: u64) -> Self {
        Self {
            seq,
            stamp_ns,
            sim_time_ns,
        }
    }

    /// A header stamped now (`CLOCK_MONOTONIC`) with the given sequence and simulator time.
    pub fn now(seq: u64, sim_time_ns: u64) -> Self {
        Self::new(seq, crate::monotonic_ns(), sim_time_ns)
    }
}

/// How the plant drives the joints. Carried as `u32` in the messages.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ControlMode {
    /// Joints unpowered / not driven (the plant may still damp them).
    #[default]
    Idle = 0,
    /// The plant holds a position reference on its own (start-up posture).
    Position = 1,
    /// The plant applies the torques of the latest accepted [`TorqueCommand`].
    Torque = 2,
}

/// A `u32` that is not a [`ControlMode`], [`ControllerState`] or [`ModeRejectReason`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{value} is not a valid {what}")]
pub struct InvalidEnumValue {
    /// The offending value.
    pub value: u32,
    /// Which enumeration was expected.
    pub what: &'static str,
}

impl TryFrom<u32> for ControlMode {
    type Error = InvalidEnumValue;
    fn try_from(value: u32) -> Result<Self, Self::Error> {
        match value {
            0 => Ok(Self::Idle),
            1 => Ok(Self::Position),
            2 => Ok(Self::Torque),
            _ => Err(InvalidEnumValue {
                value,
                what: "ControlMode",
            }),
        }
    }
}

impl From<ControlMode> for u32 {
    fn from(m: ControlMode) -> u32 {
        m as u32
    }
}

/// State of the controller's supervisor, published in [`Telemetry::controller_state`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ControllerState {
    /// Waiting for the plant's joint info and first valid state.
    #[default]
    Waiting = 0,
    /// Checking joint names, limits, contacts before taking over.
    Checking = 1,
    /// Blending from the plant's position control into torque control.
    Blending = 2,
    /// Balancing in full torque control.
    Balancing = 3,
    /// Safe state after a fault: commands hold / damping, needs operator action.
    Safe = 4,
}

impl TryFrom<u32> for ControllerState {
    type Error = InvalidEnumValue;
    fn try_from(value: u32) -> Result<Self, Self::Error> {
        match value {
            0 => Ok(Self::Waiting),
            1 => Ok(Self::Checking),
            2 => Ok(Self::Blending),
            3 => Ok(Self::Balancing),
            4 => Ok(Self::Safe),
            _ => Err(InvalidEnumValue {
                value,
                what: "ControllerState",
            }),
        }
    }
}

impl From<ControllerState> for u32 {
    fn from(s: ControllerState) -> u32 {
        s as u32
    }
}

/// Measured joint state. Published by the plant at 1 kHz on `{robot}/joints/state:o`,
/// after the F/T samples of the same tick (same `header.seq`).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("wbc.JointState.v1")]
pub struct JointState {
    /// `seq` counts plant ticks; `stamp_ns` is when the sensors were read.
    pub header: Header,
    /// Number of valid entries in the arrays (the joints the plant advertises).
    pub n: u32,
    /// [`ControlMode`] in force, as `u32`.
    pub mode: u32,
    /// `FAULT_*` bit flags; 0 when healthy.
    pub fault: u32,
    /// Explicit padding, always 0.
    pub _pad: u32,
    /// [`names_checksum`] of the advertised joint names, in array order.
    pub names_checksum: u64,
    /// Joint positions, rad.
    pub position: [f64; MAX_JOINTS],
    /// Joint velocities, rad/s.
    pub velocity: [f64; MAX_JOINTS],
    /// Measured joint torques, N·m.
    pub torque: [f64; MAX_JOINTS],
}

impl JointState {
    /// All fields zero.
    pub const fn zeroed() -> Self {
        Self {
            header: Header::new(0, 0, 0),
            n: 0,
            mode: 0,
            fault: 0,
            _pad: 0,
            names_checksum: 0,
            position: [0.0; MAX_JOINTS],
            velocity: [0.0; MAX_JOINTS],
            torque: [0.0; MAX_JOINTS],
        }
    }

    /// The mode as an enum, if valid.
    pub fn control_mode(&self) -> Result<ControlMode, InvalidEnumValue> {
        ControlMode::try_from(self.mode)
    }
}
impl_message!(JointState, type_names::JOINT_STATE);

/// Static description of the joints. Published by the plant on `{robot}/joints/info:o`
/// with a history of 1 (late subscribers get the last one) and republished periodically.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("wbc.JointInfo.v1")]
pub struct JointInfo {
    /// `seq` counts republications.
    pub header: Header,
    /// Number of joints.
    pub n: u32,
    /// Explicit padding, always 0.
    pub _pad: u32,
    /// [`names_checksum`] of `names[..n]`.
    pub names_checksum: u64,
    /// Joint names, NUL-padded UTF-8 (a 32-byte name has no terminator).
    pub names: [[u8; JOINT_NAME_LEN]; MAX_JOINTS],
    /// Lower position limits, rad.
    pub position_lower: [f64; MAX_JOINTS],
    /// Upper position limits, rad.
    pub position_upper: [f64; MAX_JOINTS],
    /// Effort (torque) limits, N·m, ≥ 0.
    pub effort_limit: [f64; MAX_JOINTS],
}

/// Why a [`JointInfo`] or a name field could not be built.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum JointInfoError {
    /// More joints than [`MAX_JOINTS`].
    #[error("{n} joints given, at most {max} supported")]
    TooManyJoints {
        /// Joints given.
        n: usize,
        /// [`MAX_JOINTS`].
        max: usize,
    },
    /// A limit slice does not have one entry per name.
    #[error("{field} has {got} entries for {expected} joint names")]
    LengthMismatch {
        /// Which slice.
        field: &'static str,
        /// Number of names.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// A name is empty.
    #[error("joint name {index} is empty")]
    EmptyName {
        /// Index of the joint.
        index: usize,
    },
    /// A name is longer than the fixed field.
    #[error("joint name {index} is {len} bytes long, at most {max} fit")]
    NameTooLong {
        /// Index of the joint.
        index: usize,
        /// Length in bytes.
        len: usize,
        /// Capacity in bytes.
        max: usize,
    },
    /// A name contains a NUL byte, which would truncate it on the wire.
    #[error("joint name {index} contains a NUL byte")]
    NulInName {
        /// Index of the joint.
        index: usize,
    },
    /// Two joints have the same name, so the name lists could not be compared.
    #[error("joint names {first} and {index} are the same")]
    DuplicateName {
        /// Index of the first occurrence.
        first: usize,
        /// Index of the duplicate.
        index: usize,
    },
    /// A limit is NaN, or lower > upper, or an effort limit is negative.
    #[error("invalid {field} for joint {index}: {value}")]
    InvalidLimit {
        /// Which limit.
        field: &'static str,
        /// Index of the joint.
        index: usize,
        /// The offending value.
        value: f64,
    },
}

impl JointInfo {
    /// All fields zero.
    pub const fn zeroed() -> Self {
        Self {
            header: Header::new(0, 0, 0),
            n: 0,
            _pad: 0,
            names_checksum: 0,
            names: [[0; JOINT_NAME_LEN]; MAX_JOINTS],
            position_lower: [0.0; MAX_JOINTS],
            position_upper: [0.0; MAX_JOINTS],
            effort_limit: [0.0; MAX_JOINTS],
        }
    }

    /// Builds the joint description, computing `n` and `names_checksum`; the header is
    /// left zero for the publisher to fill. Fails on more than [`MAX_JOINTS`] joints,
    /// slices of different lengths, empty/too long/NUL-containing/duplicate names, NaN
    /// limits, `lower > upper` or negative effort limits.
    pub fn new<S: AsRef<str>>(
        names: &[S],
        position_lower: &[f64],
        position_upper: &[f64],
        effort_limit: &[f64],
    ) -> Result<Self, JointInfoError> {
        let n = names.len();
        if n > MAX_JOINTS {
            return Err(JointInfoError::TooManyJoints { n, max: MAX_JOINTS });
        }
        for (field, got) in [
            ("position_lower", position_lower.len()),
            ("position_upper", position_upper.len()),
            ("effort_limit", effort_limit.len()),
        ] {
            if got != n {
                return Err(JointInfoError::LengthMismatch {
                    field,
                    expected: n,
                    got,
                });
            }
        }
        let mut info = Self::zeroed();
        for (index, name) in names.iter().enumerate() {
            let name = name.as_ref();
            info.names[index] = encode_name::<JOINT_NAME_LEN>(name, index)?;
            // Quadratic, but n ≤ 40 and this runs once at start-up.
            if let Some(first) = names[..index].iter().position(|o| o.as_ref() == name) {
                return Err(JointInfoError::DuplicateName { first, index });
            }
            let (lo, hi, eff) = (position_lower[index], position_upper[index], effort_limit[index]);
            if lo.is_nan() {
                return Err(JointInfoError::InvalidLimit {
                    field: "position_lower",
                    index,
                    value: lo,
                });
            }
            if hi.is_nan() || hi < lo {
                return Err(JointInfoError::InvalidLimit {
                    field: "position_upper",
                    index,
                    value: hi,
                });
            }
            if eff.is_nan() || eff < 0.0 {
                return Err(JointInfoError::InvalidLimit {
                    field: "effort_limit",
                    index,
                    value: eff,
                });
            }
            info.position_lower[index] = lo;
            info.position_upper[index] = hi;
            info.effort_limit[index] = eff;
        }
        // n ≤ MAX_JOINTS = 40 was checked above, so the cast is exact.
        info.n = n as u32;
        info.names_checksum = names_checksum(names);
        Ok(info)
    }

    /// Number of joints, clamped to [`MAX_JOINTS`] so that a corrupt `n` from another
    /// process cannot make callers index out of bounds.
    pub fn len(&self) -> usize {
        (self.n as usize).min(MAX_JOINTS)
    }

    /// True when no joint is advertised.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Name of joint `i`; `""` when `i` is out of range or the bytes are not UTF-8
    /// (use [`JointInfo::try_name`] to tell these apart).
    pub fn name(&self, i: usize) -> &str {
        self.try_name(i).unwrap_or("")
    }

    /// Name of joint `i`, or `None` when `i ≥ n` or the field is not valid UTF-8.
    pub fn try_name(&self, i: usize) -> Option<&str> {
        if i >= self.len() {
            return None;
        }
        decode_name(&self.names[i])
    }

    /// Iterates over the names (invalid ones as `""`).
    pub fn names(&self) -> impl Iterator<Item = &str> + '_ {
        (0..self.len()).map(move |i| self.name(i))
    }

    /// Recomputes the checksum over the stored names, to detect a corrupt message.
    pub fn computed_checksum(&self) -> u64 {
        let mut h = FNV_OFFSET;
        for raw in &self.names[..self.len()] {
            let len = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
            h = fnv1a_extend(h, &raw[..len]);
            h = fnv1a_extend(h, &[0]);
        }
        h
    }
}
impl_message!(JointInfo, type_names::JOINT_INFO);

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

fn fnv1a_extend(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(FNV_PRIME);
    }
    h
}

/// FNV-1a 64 over the names, each followed by a NUL byte. The NUL separator makes
/// `["ab", "c"]` and `["a", "bc"]` hash differently. Does not allocate.
pub fn names_checksum<S: AsRef<str>>(names: &[S]) -> u64 {
    names.iter().fold(FNV_OFFSET, |h, name| {
        fnv1a_extend(fnv1a_extend(h, name.as_ref().as_bytes()), &[0])
    })
}

fn encode_name<const N: usize>(name: &str, index: usize) -> Result<[u8; N], JointInfoError> {
    let bytes = name.as_bytes();
    if bytes.is_empty() {
        return Err(JointInfoError::EmptyName { index });
    }
    if bytes.len() > N {
        return Err(JointInfoError::NameTooLong {
            index,
            len: bytes.len(),
            max: N,
        });
    }
    if bytes.contains(&0) {
        return Err(JointInfoError::NulInName { index });
    }
    let mut out = [0u8; N];
    out[..bytes.len()].copy_from_slice(bytes);
    Ok(out)
}

fn decode_name(raw: &[u8]) -> Option<&str> {
    let len = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
    core::str::from_utf8(&raw[..len]).ok()
}

/// One joint whose place differs between the expected and the advertised lists.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Misplaced {
    /// The joint name.
    pub name: String,
    /// Index in the expected list.
    pub expected_index: usize,
    /// Index in the advertised list.
    pub advertised_index: usize,
}

/// The advertised joint list differs from the expected one. Lists every difference, so
/// that one start-up attempt tells the operator everything to fix.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct JointNamesMismatch {
    /// Expected joints that the plant does not advertise.
    pub missing: Vec<String>,
    /// Advertised joints that were not expected.
    pub extra: Vec<String>,
    /// Joints present in both lists at different indices.
    pub misplaced: Vec<Misplaced>,
    /// Indices of advertised names that are not valid UTF-8.
    pub undecodable: Vec<usize>,
    /// The advertised `n` when it exceeds [`MAX_JOINTS`] (corrupt message).
    pub bad_count: Option<u32>,
    /// True when the advertised `names_checksum` does not match the advertised names.
    pub checksum_mismatch: bool,
}

impl JointNamesMismatch {
    fn is_empty(&self) -> bool {
        self.missing.is_empty()
            && self.extra.is_empty()
            && self.misplaced.is_empty()
            && self.undecodable.is_empty()
            && self.bad_count.is_none()
            && !self.checksum_mismatch
    }
}

impl fmt::Display for JointNamesMismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "advertised joint names differ from the expected ones:")?;
        if let Some(n) = self.bad_count {
            write!(f, " advertised count {n} exceeds {MAX_JOINTS};")?;
        }
        if !self.missing.is_empty() {
            write!(f, " missing [{}];", self.missing.join(", "))?;
        }
        if !self.extra.is_empty() {
            write!(f, " extra [{}];", self.extra.join(", "))?;
        }
        if !self.misplaced.is_empty() {
            write!(f, " wrong order [")?;
            for (k, m) in self.misplaced.iter().enumerate() {
                let sep = if k == 0 { "" } else { ", " };
                write!(
                    f,
                    "{sep}{} expected at {} advertised at {}",
                    m.name, m.expected_index, m.advertised_index
                )?;
            }
            write!(f, "];")?;
        }
        if !self.undecodable.is_empty() {
            write!(f, " non-UTF-8 names at indices {:?};", self.undecodable)?;
        }
        if self.checksum_mismatch {
            write!(f, " names_checksum does not match the names;")?;
        }
        Ok(())
    }
}

impl std::error::Error for JointNamesMismatch {}

/// Compares the joint names a process expects (e.g. from its model) with those the plant
/// advertises, and lists exactly which joints are missing, extra or in another order.
/// Start-up code: allocates.
pub fn check_joint_names<S: AsRef<str>>(
    expected: &[S],
    advertised: &JointInfo,
) -> Result<(), JointNamesMismatch> {
    let mut m = JointNamesMismatch::default();
    if advertised.n as usize > MAX_JOINTS {
        m.bad_count = Some(advertised.n);
    }
    let mut adv: Vec<Option<&str>> = Vec::with_capacity(advertised.len());
    for i in 0..advertised.len() {
        let name = advertised.try_name(i);
        if name.is_none() {
            m.undecodable.push(i);
        }
        adv.push(name);
    }
    for (ei, name) in expected.iter().enumerate() {
        let name = name.as_ref();
        match adv.iter().position(|a| *a == Some(name)) {
            None => m.missing.push(name.to_owned()),
            Some(ai) if ai != ei => m.misplaced.push(Misplaced {
                name: name.to_owned(),
                expected_index: ei,
                advertised_index: ai,
            }),
            Some(_) => {}
        }
    }
    for a in adv.iter().flatten() {
        if !expected.iter().any(|e| e.as_ref() == *a) {
            m.extra.push((*a).to_owned());
        }
    }
    m.checksum_mismatch = advertised.computed_checksum() != advertised.names_checksum;
    if m.is_empty() {
        Ok(())
    } else {
        Err(m)
    }
}

/// One six-axis force/torque sample. One service per sensor
/// (`{robot}/{l,r}_{foot,leg}_ft/measures:o`); published before the [`JointState`] of the
/// same tick, with the same `header.seq`.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("wbc.FtMeasure.v1")]
pub struct FtMeasure {
    /// `seq` equals the plant tick (the `JointState::header.seq` of the same tick).
    pub header: Header,
    /// Force (N) then torque (N·m) in the sensor frame, measured child to parent
    /// (the wrench the child link exerts on the parent), as iCub F/T sensors.
    pub wrench: [f64; 6],
}

impl FtMeasure {
    /// All fields zero.
    pub const fn zeroed() -> Self {
        Self {
            header: Header::new(0, 0, 0),
            wrench: [0.0; 6],
        }
    }
}
impl_message!(FtMeasure, type_names::FT_MEASURE);

/// One sample of the head IMU (the iCub's `head_imu_0`), on
/// `{robot}/head/inertials/measures:o`; published before the [`JointState`] of the same
/// tick, with the same `header.seq`. Like the iCub's IMU (an orientation filter without a
/// magnetometer), its roll and pitch are referenced to gravity but its yaw is not: the
/// yaw of `orientation_xyzw` may start anywhere and drift.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("wbc.ImuMeasure.v1")]
pub struct ImuMeasure {
    /// `seq` equals the plant tick (the `JointState::header.seq` of the same tick).
    pub header: Header,
    /// Unit quaternion x, y, z, w of the sensor frame in the IMU's world frame (z up
    /// against gravity, yaw arbitrary and drifting).
    pub orientation_xyzw: [f64; 4],
    /// Angular velocity of the sensor frame, sensor axes, rad/s (the gyroscope).
    pub angular_velocity: [f64; 3],
    /// Proper acceleration (specific force: acceleration minus gravity), sensor axes,
    /// m/s²; reads 9.81 upwards at rest (the accelerometer).
    pub linear_acceleration: [f64; 3],
}

impl ImuMeasure {
    /// All fields zero (the quaternion too: set it before publishing).
    pub const fn zeroed() -> Self {
        Self {
            header: Header::new(0, 0, 0),
            orientation_xyzw: [0.0; 4],
            angular_velocity: [0.0; 3],
            linear_acceleration: [0.0; 3],
        }
    }
}
impl_message!(ImuMeasure, type_names::IMU_MEASURE);

/// Joint torques computed by the controller, on `{controller}/torques:o` (single publisher).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("wbc.TorqueCommand.v2")]
pub struct TorqueCommand {
    /// Controller's own sequence number and publish stamp.
    pub header: Header,
    /// `header.seq` of the [`JointState`] this command was computed from.
    pub state_seq: u64,
    /// `header.stamp_ns` of that state, for end-to-end latency.
    pub state_stamp_ns: u64,
    /// Number of valid entries in `tau`.
    pub n: u32,
    /// Bit flags: [`TORQUE_VALID`] set when `tau` is to be applied. In lockstep the
    /// controller answers every state, also when it commands no torque (flags = 0): such a
    /// message lets the plant step but does not feed its watchdog.
    pub flags: u32,
    /// [`names_checksum`] of the joint order used (must be the plant's).
    pub names_checksum: u64,
    /// Joint torques, N·m, in the order the plant advertises.
    pub tau: [f64; MAX_JOINTS],
}

/// [`TorqueCommand::flags`] bit: the torques are to be applied.
pub const TORQUE_VALID: u32 = 1;

impl TorqueCommand {
    /// All fields zero.
    pub const fn zeroed() -> Self {
        Self {
            header: Header::new(0, 0, 0),
            state_seq: 0,
            state_stamp_ns: 0,
            n: 0,
            flags: 0,
            names_checksum: 0,
            tau: [0.0; MAX_JOINTS],
        }
    }
}
impl_message!(TorqueCommand, type_names::TORQUE_COMMAND);

/// One controller tick's timing and internals, on `{controller}/telemetry:o`.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("wbc.Telemetry.v3")]
pub struct Telemetry {
    /// Controller tick sequence and publish stamp.
    pub header: Header,
    /// `header.seq` of the state used this tick.
    pub state_seq: u64,
    /// `header.stamp_ns` of that state.
    pub state_stamp_ns: u64,
    /// `header.sim_time_ns` of that state.
    pub state_sim_time_ns: u64,
    /// Monotonic ns when the tick woke up.
    pub wake_ns: u64,
    /// Monotonic ns when the computation started (inputs read).
    pub compute_start_ns: u64,
    /// Monotonic ns when the computation ended.
    pub compute_end_ns: u64,
    /// Monotonic ns when the torque command was published.
    pub torque_publish_ns: u64,
    /// Measured wake-to-wake period, ns.
    pub period_ns: u64,
    /// Ticks that overran their deadline since start.
    pub deadline_misses: u64,
    /// Inputs rejected by validation since start.
    pub rejected_inputs: u64,
    /// Ticks without a fresh state since start.
    pub stale_ticks: u64,
    /// Ticks since start.
    pub ticks: u64,
    /// [`ControllerState`] as `u32`.
    pub controller_state: u32,
    /// Why the controller is safe: a [`crate::SafeReason`] code, 0 while it is not.
    pub fault: u32,
    /// Blend factor from position to torque control, 0..1.
    pub blend: f64,
    /// Centre of mass, world, m.
    pub com: [f64; 3],
    /// CoM reference, world, m.
    pub com_ref: [f64; 3],
    /// CoM velocity, world, m/s.
    pub com_vel: [f64; 3],
    /// Centroidal momentum H about the CoM, linear (N·s) first then angular (N·m·s).
    pub momentum: [f64; 6],
    /// Momentum rate reference Ḣ*, same layout.
    pub momentum_rate_ref: [f64; 6],
    /// Desired contact wrenches f*: left then right, force then torque, at the sole origin,
    /// world axes.
    pub wrench_ref: [f64; 12],
    /// Measured contact wrenches from the F/T sensors, same layout.
    pub wrench_meas: [f64; 12],
    /// Centre of pressure x, y of the left then right foot, in its sole frame, m.
    pub cop: [f64; 4],
    /// Number of valid entries in `tau`.
    pub n: u32,
    /// Where the law saturated this tick: `LAW_*` bits.
    pub law_flags: u32,
    /// Torques sent this tick, N·m.
    pub tau: [f64; MAX_JOINTS],
    // v3: the contact plan and the estimator. Appended, so that every v2 field keeps its
    // offset.
    /// The law's contact set and the step's swing foot: `CONTACT_*` and `SWING_*` bits.
    pub contact_flags: u32,
    /// The contact plan's phase: a [`PHASE_NAMES`] index (`PHASE_*`).
    pub phase: u32,
    /// The plan's step under way, from 1; 0 before the first.
    pub step: u32,
    /// The plan's `PLAN_EVENT_*` bits: this tick's touch-down, and what went unplanned in
    /// the step under way.
    pub plan_events: u32,
    /// What the base estimator used and saw: `ESTIMATOR_*` bits.
    pub estimator_flags: u32,
    /// Explicit padding, always 0.
    pub _pad: u32,
    /// Upper bound of each foot's normal force in the distribution, left then right, N.
    pub normal_force_ceiling: [f64; 2],
    /// Position reference of the swing foot's sole origin, world, m (0 when no foot is the
    /// step's swing foot).
    pub swing_position_ref: [f64; 3],
    /// Sole origins estimated by the controller, left x y z then right x y z, world, m.
    pub sole_position: [f64; 6],
    /// `Ḣ − Ḣ*` the distribution leaves (0 but rounding while `Ḣ*` is feasible): N then
    /// N·m, world axes.
    pub momentum_rate_residual: [f64; 6],
    /// Estimated base (root link) origin, world, m.
    pub base_position: [f64; 3],
    /// Estimated base orientation quaternion x, y, z, w (world from base).
    pub base_orientation_xyzw: [f64; 4],
}

/// `Telemetry::contact_flags`: the left foot is in the law's contact set.
pub const CONTACT_LEFT: u32 = 1;
/// `Telemetry::contact_flags`: the right foot is in the law's contact set.
pub const CONTACT_RIGHT: u32 = 2;
/// `Telemetry::contact_flags`: the left foot is the step's swing foot (from `shift_com` to
/// `shift_back`; in the air when it is also out of the contact set).
pub const SWING_LEFT: u32 = 4;
/// `Telemetry::contact_flags`: the right foot is the step's swing foot.
pub const SWING_RIGHT: u32 = 8;

/// `Telemetry::estimator_flags`: an IMU sample was used this tick.
pub const ESTIMATOR_IMU_USED: u32 = 1;
/// `Telemetry::estimator_flags`: the tilt came from the IMU (the anchor foot's CoP on an
/// edge), not from the anchor foot's kinematics.
pub const ESTIMATOR_TILT_FROM_IMU: u32 = 2;
/// `Telemetry::estimator_flags`: the odometry is anchored to the right foot (clear: left).
pub const ESTIMATOR_ANCHOR_RIGHT: u32 = 4;
/// `Telemetry::estimator_flags`: the left foot's measured normal force says contact.
pub const ESTIMATOR_CONTACT_LEFT: u32 = 8;
/// `Telemetry::estimator_flags`: the right foot's measured normal force says contact.
pub const ESTIMATOR_CONTACT_RIGHT: u32 = 16;
/// `Telemetry::estimator_flags`: the left foot is in contact but not flat (tilted, or its
/// CoP on an edge).
pub const ESTIMATOR_NOT_FLAT_LEFT: u32 = 32;
/// `Telemetry::estimator_flags`: the right foot is in contact but not flat.
pub const ESTIMATOR_NOT_FLAT_RIGHT: u32 = 64;

/// `Telemetry::plan_events`: the swing foot touched down this tick (confirmed by force).
pub const PLAN_EVENT_TOUCHDOWN: u32 = 1;
/// `Telemetry::plan_events`: the step's touch-down came before the planned lowering ended.
pub const PLAN_EVENT_TOUCHDOWN_EARLY: u32 = 2;
/// `Telemetry::plan_events`: the step's planned lowering ended without a touch-down (the
/// foot searched for the ground).
pub const PLAN_EVENT_TOUCHDOWN_LATE: u32 = 4;
/// `Telemetry::plan_events`: the step was abandoned, its swing foot did not unload in time.
pub const PLAN_EVENT_UNLOAD_TIMEOUT: u32 = 8;

/// `Telemetry::phase`: both feet in contact, the CoM at its reference.
pub const PHASE_DOUBLE_SUPPORT: u32 = 0;
/// `Telemetry::phase`: both feet in contact, the CoM moving over the stance sole.
pub const PHASE_SHIFT_COM: u32 = 1;
/// `Telemetry::phase`: the swing foot's normal-force ceiling ramping to zero.
pub const PHASE_UNLOAD: u32 = 2;
/// `Telemetry::phase`: the stance foot alone in contact, the swing foot rising.
pub const PHASE_LIFT: u32 = 3;
/// `Telemetry::phase`: the stance foot alone, the swing foot held in the air.
pub const PHASE_SINGLE_SUPPORT: u32 = 4;
/// `Telemetry::phase`: the stance foot alone, the swing foot descending until its F/T
/// sensor confirms the touch-down.
pub const PHASE_LOWER: u32 = 5;
/// `Telemetry::phase`: both feet in contact again, the swing foot's ceiling ramping up.
pub const PHASE_RELOAD: u32 = 6;
/// `Telemetry::phase`: both feet, the CoM returning to where it was before the step.
pub const PHASE_SHIFT_BACK: u32 = 7;

/// The names of the `Telemetry::phase` codes, indexed by code (logs, plots, `summary.json`).
pub const PHASE_NAMES: [&str; 8] = [
    "double_support",
    "shift_com",
    "unload",
    "lift",
    "single_support",
    "lower",
    "reload",
    "shift_back",
];

/// The name of a `Telemetry::phase` code, `None` for a code this build does not know.
pub fn phase_name(code: u32) -> Option<&'static str> {
    PHASE_NAMES.get(code as usize).copied()
}

/// Whether the swing foot is out of the contact set in phase `code` (lift, single
/// support, lower).
pub fn phase_is_swinging(code: u32) -> bool {
    matches!(code, PHASE_LIFT | PHASE_SINGLE_SUPPORT | PHASE_LOWER)
}

/// `Telemetry::law_flags`: a torque was clipped to its limit or rate limit.
pub const LAW_TORQUE_SATURATED: u32 = 1;
/// `Telemetry::law_flags`: the centre of pressure of a foot's `f*` is on an edge of its
/// sole (a CoP row of the distribution QP's contact wrench cone is active).
pub const LAW_COP_SATURATED: u32 = 2;
/// `Telemetry::law_flags`: the right foot's normal force is at its floor (or ceiling):
/// the left foot carries the rest of the load.
pub const LAW_LOAD_ON_LEFT: u32 = 4;
/// `Telemetry::law_flags`: the left foot's normal force is at its floor (or ceiling).
pub const LAW_LOAD_ON_RIGHT: u32 = 8;
/// `Telemetry::law_flags`: a friction row (tangential or yaw) of a foot's cone is active.
pub const LAW_FRICTION_ACTIVE: u32 = 16;
/// `Telemetry::law_flags`: `Ḣ*` is infeasible inside the cones; the law realises the
/// closest momentum rate.
pub const LAW_MOMENTUM_INFEASIBLE: u32 = 32;

impl Telemetry {
    /// All fields zero.
    pub const fn zeroed() -> Self {
        Self {
            header: Header::new(0, 0, 0),
            state_seq: 0,
            state_stamp_ns: 0,
            state_sim_time_ns: 0,
            wake_ns: 0,
            compute_start_ns: 0,
            compute_end_ns: 0,
            torque_publish_ns: 0,
            period_ns: 0,
            deadline_misses: 0,
            rejected_inputs: 0,
            stale_ticks: 0,
            ticks: 0,
            controller_state: 0,
            fault: 0,
            blend: 0.0,
            com: [0.0; 3],
            com_ref: [0.0; 3],
            com_vel: [0.0; 3],
            momentum: [0.0; 6],
            momentum_rate_ref: [0.0; 6],
            wrench_ref: [0.0; 12],
            wrench_meas: [0.0; 12],
            cop: [0.0; 4],
            n: 0,
            law_flags: 0,
            tau: [0.0; MAX_JOINTS],
            contact_flags: 0,
            phase: 0,
            step: 0,
            plan_events: 0,
            estimator_flags: 0,
            _pad: 0,
            normal_force_ceiling: [0.0; 2],
            swing_position_ref: [0.0; 3],
            sole_position: [0.0; 6],
            momentum_rate_residual: [0.0; 6],
            base_position: [0.0; 3],
            base_orientation_xyzw: [0.0; 4],
        }
    }
}
impl_message!(Telemetry, type_names::TELEMETRY);

/// Simulator ground truth, on `{robot}/ground_truth:o` (only a simulator publishes it).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("wbc.GroundTruth.v2")]
pub struct GroundTruth {
    /// `seq` equals the plant tick of the same step.
    pub header: Header,
    /// Base (root link) origin, world, m.
    pub base_position: [f64; 3],
    /// Base orientation quaternion x, y, z, w (world from base).
    pub base_orientation_xyzw: [f64; 4],
    /// Mixed base velocity: linear velocity of the base origin then angular velocity,
    /// both in world axes.
    pub base_velocity: [f64; 6],
    /// Centre of mass, world, m.
    pub com: [f64; 3],
    /// CoM velocity, world, m/s.
    pub com_velocity: [f64; 3],
    /// True wrench each foot receives from the ground, at the sole origin, world axes,
    /// force then torque, left then right.
    pub contact_wrench: [f64; 12],
    /// Sole origins, left x y z then right x y z, world, m.
    pub sole_position: [f64; 6],
    /// Number of active contact points of the left then right foot.
    pub contact_points_active: [u32; 2],
    /// External push currently applied: force (N) then torque (N·m), world axes.
    pub external_wrench: [f64; 6],
    /// 1 when the simulator judged the robot fallen, else 0.
    pub fell: u32,
    /// What became of the push request `push_ack_seq`: [`PUSH_ACCEPTED`] or one of the
    /// `PUSH_REFUSED_*` codes (see [`push_status_text`]).
    pub push_status: u32,
    /// `header.seq` of the last push request the simulator took (accepted or refused),
    /// 0 before the first: how a sender learns whether its push was refused.
    pub push_ack_seq: u64,
}

/// [`GroundTruth::push_status`]: the push was scheduled.
pub const PUSH_ACCEPTED: u32 = 0;
/// The model has no link of that name.
pub const PUSH_REFUSED_UNKNOWN_LINK: u32 = 1;
/// A force or torque component is not finite.
pub const PUSH_REFUSED_NON_FINITE: u32 = 2;
/// Too many pushes are already scheduled.
pub const PUSH_REFUSED_TOO_MANY: u32 = 3;
/// The force or torque exceeds the simulator's push limits.
pub const PUSH_REFUSED_TOO_LARGE: u32 = 4;
/// The link name is not UTF-8.
pub const PUSH_REFUSED_BAD_NAME: u32 = 5;

/// A sentence for a [`GroundTruth::push_status`].
pub fn push_status_text(status: u32) -> &'static str {
    match status {
        PUSH_ACCEPTED => "accepted",
        PUSH_REFUSED_UNKNOWN_LINK => "the model has no link of that name",
        PUSH_REFUSED_NON_FINITE => "force and torque must be finite",
        PUSH_REFUSED_TOO_MANY => "too many pushes are already scheduled",
        PUSH_REFUSED_TOO_LARGE => "the force or torque exceeds the plant's push limits ([push_limits])",
        PUSH_REFUSED_BAD_NAME => "the link name is not UTF-8",
        _ => "refused for a reason this build does not know",
    }
}

impl GroundTruth {
    /// All fields zero.
    pub const fn zeroed() -> Self {
        Self {
            header: Header::new(0, 0, 0),
            base_position: [0.0; 3],
            base_orientation_xyzw: [0.0; 4],
            base_velocity: [0.0; 6],
            com: [0.0; 3],
            com_velocity: [0.0; 3],
            contact_wrench: [0.0; 12],
            sole_position: [0.0; 6],
            contact_points_active: [0; 2],
            external_wrench: [0.0; 6],
            fell: 0,
            push_status: 0,
            push_ack_seq: 0,
        }
    }
}
impl_message!(GroundTruth, type_names::GROUND_TRUTH);

/// A push to apply to the robot, sent by anyone to the plant on `{robot}/push:i`.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("wbc.PushRequest.v1")]
pub struct PushRequest {
    /// Sender's sequence and stamp.
    pub header: Header,
    /// Link name, NUL-padded UTF-8.
    pub link: [u8; LINK_NAME_LEN],
    /// Force, world axes, N, applied at the link origin.
    pub force: [f64; 3],
    /// Torque, world axes, N·m.
    pub torque: [f64; 3],
    /// How long the push lasts, ns.
    pub duration_ns: u64,
    /// Delay from receipt to the start of the push, ns.
    pub start_delay_ns: u64,
}

impl PushRequest {
    /// All fields zero.
    pub const fn zeroed() -> Self {
        Self {
            header: Header::new(0, 0, 0),
            link: [0; LINK_NAME_LEN],
            force: [0.0; 3],
            torque: [0.0; 3],
            duration_ns: 0,
            start_delay_ns: 0,
        }
    }

    /// Builds a push request (header zero, for the sender to fill). Fails when the link
    /// name is empty, longer than [`LINK_NAME_LEN`] bytes or contains NUL.
    pub fn new(
        link: &str,
        force: [f64; 3],
        torque: [f64; 3],
        duration_ns: u64,
        start_delay_ns: u64,
    ) -> Result<Self, JointInfoError> {
        Ok(Self {
            link: encode_name::<LINK_NAME_LEN>(link, 0)?,
            force,
            torque,
            duration_ns,
            start_delay_ns,
            ..Self::zeroed()
        })
    }

    /// The link name, or `None` if it is not valid UTF-8.
    pub fn link_name(&self) -> Option<&str> {
        decode_name(&self.link)
    }
}
impl_message!(PushRequest, type_names::PUSH_REQUEST);

/// Request to change the plant's control mode, on `{robot}/joints/control_mode:rpc`.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("wbc.ModeRequest.v1")]
pub struct ModeRequest {
    /// Client's sequence (echoed in the response) and stamp.
    pub header: Header,
    /// Requested [`ControlMode`] as `u32`.
    pub mode: u32,
    /// Explicit padding, always 0.
    pub _pad: u32,
}

impl ModeRequest {
    /// All fields zero.
    pub const fn zeroed() -> Self {
        Self {
            header: Header::new(0, 0, 0),
            mode: 0,
            _pad: 0,
        }
    }
}
impl_message!(ModeRequest, type_names::MODE_REQUEST);

/// Why the plant refused a mode change, carried in [`ModeResponse::reason`].
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ModeRejectReason {
    /// Accepted.
    #[default]
    None = 0,
    /// The requested value is not a [`ControlMode`].
    UnknownMode = 1,
    /// A fault is active (see `fault`); clear it first.
    FaultActive = 2,
    /// The plant is not ready (e.g. no valid torque command yet for `Torque`).
    NotReady = 3,
    /// The transition is not allowed from the mode in force.
    NotAllowed = 4,
}

impl TryFrom<u32> for ModeRejectReason {
    type Error = InvalidEnumValue;
    fn try_from(value: u32) -> Result<Self, Self::Error> {
        match value {
            0 => Ok(Self::None),
            1 => Ok(Self::UnknownMode),
            2 => Ok(Self::FaultActive),
            3 => Ok(Self::NotReady),
            4 => Ok(Self::NotAllowed),
            _ => Err(InvalidEnumValue {
                value,
                what: "ModeRejectReason",
            }),
        }
    }
}

/// The plant's answer to a [`ModeRequest`].
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("wbc.ModeResponse.v1")]
pub struct ModeResponse {
    /// `seq` echoes the request's `header.seq`; `stamp_ns` is when the plant answered.
    pub header: Header,
    /// 1 when the change was accepted, else 0.
    pub accepted: u32,
    /// [`ControlMode`] in force after handling the request, as `u32`.
    pub mode: u32,
    /// Plant fault bits at the time of the answer.
    pub fault: u32,
    /// [`ModeRejectReason`] as `u32` (0 when accepted).
    pub reason: u32,
}

impl ModeResponse {
    /// All fields zero.
    pub const fn zeroed() -> Self {
        Self {
            header: Header::new(0, 0, 0),
            accepted: 0,
            mode: 0,
            fault: 0,
            reason: 0,
        }
    }

    /// An acceptance: `mode` is now in force.
    pub fn accept(mode: ControlMode, fault: u32) -> Self {
        Self {
            accepted: 1,
            mode: mode as u32,
            fault,
            reason: ModeRejectReason::None as u32,
            ..Self::zeroed()
        }
    }

    /// A refusal: `in_force` stays.
    pub fn reject(in_force: ControlMode, reason: ModeRejectReason, fault: u32) -> Self {
        Self {
            accepted: 0,
            mode: in_force as u32,
            fault,
            reason: reason as u32,
            ..Self::zeroed()
        }
    }

    /// True when accepted.
    pub fn is_accepted(&self) -> bool {
        self.accepted != 0
    }

    /// The mode in force, if valid.
    pub fn control_mode(&self) -> Result<ControlMode, InvalidEnumValue> {
        ControlMode::try_from(self.mode)
    }

    /// The refusal reason, if valid.
    pub fn reject_reason(&self) -> Result<ModeRejectReason, InvalidEnumValue> {
        ModeRejectReason::try_from(self.reason)
    }
}
impl_message!(ModeResponse, type_names::MODE_RESPONSE);

#[cfg(test)]
mod tests {
    use super::*;

    fn tn<T: ZeroCopySend>() -> &'static str {
        // SAFETY: `type_name` is `unsafe` only because a hand-written impl could lie;
        // ours are derived.
        unsafe { <T as ZeroCopySend>::type_name() }
    }

    #[test]
    fn type_name_constants_match_derives() {
        assert_eq!(tn::<JointState>(), JointState::TYPE_NAME);
        assert_eq!(tn::<JointInfo>(), JointInfo::TYPE_NAME);
        assert_eq!(tn::<FtMeasure>(), FtMeasure::TYPE_NAME);
        assert_eq!(tn::<ImuMeasure>(), ImuMeasure::TYPE_NAME);
        assert_eq!(tn::<TorqueCommand>(), TorqueCommand::TYPE_NAME);
        assert_eq!(tn::<Telemetry>(), Telemetry::TYPE_NAME);
        assert_eq!(tn::<GroundTruth>(), GroundTruth::TYPE_NAME);
        assert_eq!(tn::<PushRequest>(), PushRequest::TYPE_NAME);
        assert_eq!(tn::<ModeRequest>(), ModeRequest::TYPE_NAME);
        assert_eq!(tn::<ModeResponse>(), ModeResponse::TYPE_NAME);
    }

    #[test]
    fn layouts_have_no_implicit_padding() {
        use core::mem::size_of;
        assert_eq!(size_of::<Header>(), 24);
        assert_eq!(size_of::<JointState>(), 24 + 16 + 8 + 3 * 8 * MAX_JOINTS);
        assert_eq!(
            size_of::<JointInfo>(),
            24 + 16 + JOINT_NAME_LEN * MAX_JOINTS + 3 * 8 * MAX_JOINTS
        );
        assert_eq!(size_of::<FtMeasure>(), 24 + 48);
        // Ten f64 after the header: nothing to pad.
        assert_eq!(size_of::<ImuMeasure>(), 24 + 10 * 8);
        assert_eq!(size_of::<TorqueCommand>(), 24 + 16 + 16 + 8 * MAX_JOINTS);
        assert_eq!(
            size_of::<Telemetry>(),
            24 + 12 * 8
                + 8
                + 8
                + (3 * 3 + 6 + 6 + 12 + 12 + 4) * 8
                + 8
                + 8 * MAX_JOINTS
                + 6 * 4
                + (2 + 3 + 6 + 6 + 3 + 4) * 8
        );
        assert_eq!(
            size_of::<GroundTruth>(),
            24 + (3 + 4 + 6 + 3 + 3 + 12 + 6) * 8 + 8 + 6 * 8 + 8 + 8
        );
        assert_eq!(size_of::<PushRequest>(), 24 + 64 + 6 * 8 + 16);
        assert_eq!(size_of::<ModeRequest>(), 32);
        assert_eq!(size_of::<ModeResponse>(), 40);
    }

    #[test]
    fn checksum_is_fnv1a_with_nul_separators() {
        // FNV-1a 64 of the empty input is the offset basis; of "a\0" computed by hand.
        assert_eq!(names_checksum::<&str>(&[]), FNV_OFFSET);
        let mut h = FNV_OFFSET;
        for b in [b'a', 0] {
            h ^= u64::from(b);
            h = h.wrapping_mul(FNV_PRIME);
        }
        assert_eq!(names_checksum(&["a"]), h);
        assert_ne!(names_checksum(&["ab", "c"]), names_checksum(&["a", "bc"]));
    }

    #[test]
    fn joint_info_round_trips_names() {
        let names = ["l_hip_pitch", "l_knee", "a_name_of_exactly_32_bytes_long!"];
        assert_eq!(names[2].len(), 32);
        let info = JointInfo::new(&names, &[-1.0; 3], &[1.0; 3], &[10.0; 3]).unwrap();
        assert_eq!(info.len(), 3);
        assert_eq!(info.name(1), "l_knee");
        assert_eq!(info.name(2), names[2]);
        assert_eq!(info.name(3), "");
        assert_eq!(info.names_checksum, names_checksum(&names));
        assert_eq!(info.computed_checksum(), info.names_checksum);
        assert!(check_joint_names(&names, &info).is_ok());
    }

    #[test]
    fn joint_info_rejects_bad_input() {
        let e = JointInfo::new(&["a", "a"], &[0.0; 2], &[1.0; 2], &[1.0; 2]).unwrap_err();
        assert_eq!(e, JointInfoError::DuplicateName { first: 0, index: 1 });
        let e = JointInfo::new(&["a", ""], &[0.0; 2], &[1.0; 2], &[1.0; 2]).unwrap_err();
        assert_eq!(e, JointInfoError::EmptyName { index: 1 });
        let long = "x".repeat(33);
        let e = JointInfo::new(&[long.as_str()], &[0.0], &[1.0], &[1.0]).unwrap_err();
        assert!(matches!(e, JointInfoError::NameTooLong { len: 33, .. }));
        let e = JointInfo::new(&["a\0b"], &[0.0], &[1.0], &[1.0]).unwrap_err();
        assert_eq!(e, JointInfoError::NulInName { index: 0 });
        let e = JointInfo::new(&["a"], &[0.0], &[1.0, 2.0], &[1.0]).unwrap_err();
        assert!(matches!(
            e,
            JointInfoError::LengthMismatch {
                field: "position_upper",
                ..
            }
        ));
        let e = JointInfo::new(&["a"], &[0.0], &[f64::NAN], &[1.0]).unwrap_err();
        assert!(matches!(
            e,
            JointInfoError::InvalidLimit {
                field: "position_upper",
                ..
            }
        ));
        let e = JointInfo::new(&["a"], &[0.0], &[1.0], &[-1.0]).unwrap_err();
        assert!(matches!(
            e,
            JointInfoError::InvalidLimit {
                field: "effort_limit",
                ..
            }
        ));
        let many: Vec<String> = (0..41).map(|i| format!("j{i}")).collect();
        let z = vec![0.0; 41];
        let e = JointInfo::new(&many, &z, &z, &z).unwrap_err();
        assert_eq!(e, JointInfoError::TooManyJoints { n: 41, max: 40 });
    }

    #[test]
    fn name_comparison_lists_every_difference() {
        let adv = ["a", "c", "b", "x"];
        let info = JointInfo::new(&adv, &[0.0; 4], &[1.0; 4], &[1.0; 4]).unwrap();
        let m = check_joint_names(&["a", "b", "c", "d"], &info).unwrap_err();
        assert_eq!(m.missing, vec!["d".to_owned()]);
        assert_eq!(m.extra, vec!["x".to_owned()]);
        assert_eq!(
            m.misplaced,
            vec![
                Misplaced {
                    name: "b".into(),
                    expected_index: 1,
                    advertised_index: 2
                },
                Misplaced {
                    name: "c".into(),
                    expected_index: 2,
                    advertised_index: 1
                },
            ]
        );
        assert!(!m.checksum_mismatch);
        let text = m.to_string();
        assert!(text.contains("missing [d]"), "{text}");
        assert!(text.contains("extra [x]"), "{text}");
        assert!(text.contains("b expected at 1 advertised at 2"), "{text}");

        let mut corrupt = info;
        corrupt.names[3] = [0xff; JOINT_NAME_LEN];
        corrupt.n = 99;
        let m = check_joint_names(&adv, &corrupt).unwrap_err();
        assert_eq!(m.bad_count, Some(99));
        assert_eq!(m.undecodable, vec![3]);
        assert!(m.checksum_mismatch);
        assert_eq!(corrupt.len(), MAX_JOINTS);
    }

    #[test]
    fn enums_convert_fallibly() {
        assert_eq!(ControlMode::try_from(2), Ok(ControlMode::Torque));
        assert_eq!(
            ControlMode::try_from(3),
            Err(InvalidEnumValue {
                value: 3,
                what: "ControlMode"
            })
        );
        assert_eq!(ControllerState::try_from(4), Ok(ControllerState::Safe));
        assert!(ControllerState::try_from(5).is_err());
        assert_eq!(ModeRejectReason::try_from(1), Ok(ModeRejectReason::UnknownMode));
        assert!(ModeRejectReason::try_from(9).is_err());
    }

    #[test]
    fn phase_codes_name_their_phases() {
        for (code, name) in [
            (PHASE_DOUBLE_SUPPORT, "double_support"),
            (PHASE_SHIFT_COM, "shift_com"),
            (PHASE_UNLOAD, "unload"),
            (PHASE_LIFT, "lift"),
            (PHASE_SINGLE_SUPPORT, "single_support"),
            (PHASE_LOWER, "lower"),
            (PHASE_RELOAD, "reload"),
            (PHASE_SHIFT_BACK, "shift_back"),
        ] {
            assert_eq!(phase_name(code), Some(name));
        }
        assert_eq!(phase_name(8), None);
        let swinging: Vec<u32> = (0..9).filter(|&c| phase_is_swinging(c)).collect();
        assert_eq!(swinging, [3, 4, 5]);
    }

    #[test]
    fn push_request_link_name() {
        let p = PushRequest::new("chest", [10.0, 0.0, 0.0], [0.0; 3], 100_000_000, 0).unwrap();
        assert_eq!(p.link_name(), Some("chest"));
        assert!(PushRequest::new("", [0.0; 3], [0.0; 3], 0, 0).is_err());
    }
}
