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
//! (the constructors do). `#[derive(Pod, Zeroable)]` (bytemuck) proves at compile time
//! that no message has implicit padding and that all-zero bytes are a valid message.
//!
//! One message family a file: [`joints`] (state, description, name checks), [`sensors`]
//! (F/T, IMU), [`control`] (torque command, telemetry and its flag bits), [`sim`]
//! (simulator ground truth, pushes), [`bridge`] (a robot bridge's own timing), [`mode`]
//! (control-mode request and answer); all re-exported here.

use core::fmt;

use bytemuck::{Pod, Zeroable};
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
    pub const TELEMETRY: &str = "wbc.Telemetry.v5";
    /// [`super::GroundTruth`]
    pub const GROUND_TRUTH: &str = "wbc.GroundTruth.v2";
    /// [`super::BridgeTiming`]
    pub const BRIDGE_TIMING: &str = "wbc.BridgeTiming.v1";
    /// [`super::PushRequest`]
    pub const PUSH_REQUEST: &str = "wbc.PushRequest.v1";
    /// [`super::ModeRequest`]
    pub const MODE_REQUEST: &str = "wbc.ModeRequest.v1";
    /// [`super::WalkRequest`]
    pub const WALK_REQUEST: &str = "wbc.WalkRequest.v1";
    /// [`super::ModeResponse`]
    pub const MODE_RESPONSE: &str = "wbc.ModeResponse.v1";
}

/// Common trait of every payload, so generic code (ports, caches) can reach the header.
pub trait Message: ZeroCopySend + Pod + fmt::Debug + 'static {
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

        impl $t {
            /// All fields zero (a quaternion too: set it before publishing).
            pub const fn zeroed() -> Self {
                // SAFETY: the type derives `Zeroable` (checked by the `Pod` bound of
                // `Message` above), so all-zero bytes are a valid value. `const`, unlike
                // `Zeroable::zeroed`, for statics.
                unsafe { core::mem::zeroed() }
            }
        }
    };
}

/// Header that starts every message.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, Pod, Zeroable)]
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

mod bridge;
mod control;
mod joints;
mod mode;
mod sensors;
mod sim;

pub use bridge::*;
pub use control::*;
pub use joints::*;
pub use mode::*;
pub use sensors::*;
pub use sim::*;

#[cfg(test)]
mod tests {
    use super::joints::{FNV_OFFSET, FNV_PRIME};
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
        assert_eq!(tn::<BridgeTiming>(), BridgeTiming::TYPE_NAME);
        assert_eq!(tn::<PushRequest>(), PushRequest::TYPE_NAME);
        assert_eq!(tn::<WalkRequest>(), WalkRequest::TYPE_NAME);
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
                + (2 + 2 + 2 + 3 * TELEMETRY_FOOTSTEPS) * 8
                + 2 * 4
                + 3 * 8
        );
        assert_eq!(
            size_of::<GroundTruth>(),
            24 + (3 + 4 + 6 + 3 + 3 + 12 + 6) * 8 + 8 + 6 * 8 + 8 + 8
        );
        // Five u64 after the header: nothing to pad.
        assert_eq!(size_of::<BridgeTiming>(), 24 + 5 * 8);
        assert_eq!(size_of::<PushRequest>(), 24 + 64 + 6 * 8 + 16);
        assert_eq!(size_of::<WalkRequest>(), 24 + 8 + 3 * 8);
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
