//! The joints: their measured state, their static description, and the name checks
//! between the two ends.

use super::*;

/// Measured joint state. Published by the plant at 1 kHz on `{robot}/joints/state:o`,
/// after the F/T samples of the same tick (same `header.seq`).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Pod, Zeroable)]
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
    /// The mode as an enum, if valid.
    pub fn control_mode(&self) -> Result<ControlMode, InvalidEnumValue> {
        ControlMode::try_from(self.mode)
    }
}
impl_message!(JointState, type_names::JOINT_STATE);

/// Static description of the joints. Published by the plant on `{robot}/joints/info:o`
/// with a history of 1 (late subscribers get the last one) and republished periodically.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Pod, Zeroable)]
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

pub(super) const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
pub(super) const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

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

pub(super) fn encode_name<const N: usize>(name: &str, index: usize) -> Result<[u8; N], JointInfoError> {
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

pub(super) fn decode_name(raw: &[u8]) -> Option<&str> {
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
