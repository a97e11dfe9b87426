//! Names of the wire enumerations, as every wbc process writes them in logs, reports and
//! recordings ("torque", "balancing", "transition not allowed"), and the names of their
//! values as carried in a `u32` field (which may hold a value that is none).

use std::fmt;

use crate::msg::{ControlMode, ControllerState, ModeRejectReason};

impl ControlMode {
    /// "idle", "position", "torque".
    pub fn name(self) -> &'static str {
        match self {
            ControlMode::Idle => "idle",
            ControlMode::Position => "position",
            ControlMode::Torque => "torque",
        }
    }

    /// The name of a mode carried as `u32` (`JointState::mode`, `ModeResponse::mode`):
    /// "invalid" for a value that is no mode.
    pub fn name_of(value: u32) -> &'static str {
        ControlMode::try_from(value).map_or("invalid", ControlMode::name)
    }
}

impl ControllerState {
    /// "waiting", "checking", "blending", "balancing", "safe".
    pub fn name(self) -> &'static str {
        match self {
            ControllerState::Waiting => "waiting",
            ControllerState::Checking => "checking",
            ControllerState::Blending => "blending",
            ControllerState::Balancing => "balancing",
            ControllerState::Safe => "safe",
        }
    }
}

impl ModeRejectReason {
    /// Why a mode was refused, as a phrase ("a fault is active").
    pub fn text(self) -> &'static str {
        match self {
            ModeRejectReason::None => "no reason given",
            ModeRejectReason::UnknownMode => "unknown mode",
            ModeRejectReason::FaultActive => "a fault is active",
            ModeRejectReason::NotReady => "not ready",
            ModeRejectReason::NotAllowed => "transition not allowed",
        }
    }

    /// The text of a reason carried as `u32` (`ModeResponse::reason`).
    pub fn text_of(value: u32) -> &'static str {
        ModeRejectReason::try_from(value).map_or("unrecognised reason", ModeRejectReason::text)
    }
}

impl fmt::Display for ControlMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl fmt::Display for ControllerState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl fmt::Display for ModeRejectReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.text())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_of_raw_values_cover_the_invalid_ones() {
        assert_eq!(ControlMode::name_of(ControlMode::Torque as u32), "torque");
        assert_eq!(ControlMode::name_of(7), "invalid");
        assert_eq!(ControllerState::Balancing.to_string(), "balancing");
        assert_eq!(
            ModeRejectReason::text_of(ModeRejectReason::NotAllowed as u32),
            "transition not allowed"
        );
        assert_eq!(ModeRejectReason::text_of(99), "unrecognised reason");
        assert_eq!(ControlMode::Position.to_string(), "position");
    }
}
