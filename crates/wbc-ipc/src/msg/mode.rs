//! The control-mode request to the plant and the plant's answer.

use super::*;

/// Request to change the plant's control mode, on `{robot}/joints/control_mode:rpc`.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Pod, Zeroable)]
#[type_name("wbc.ModeRequest.v1")]
pub struct ModeRequest {
    /// Client's sequence (echoed in the response) and stamp.
    pub header: Header,
    /// Requested [`ControlMode`] as `u32`.
    pub mode: u32,
    /// Explicit padding, always 0.
    pub _pad: u32,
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
#[derive(Debug, Clone, Copy, ZeroCopySend, Pod, Zeroable)]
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
