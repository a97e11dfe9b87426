//! Why the controller went safe: the meaning of [`Telemetry::fault`](crate::Telemetry::fault).
//!
//! The controller publishes the code of its [`SafeReason`] in every telemetry sample (0
//! while it is not safe); anything that reads telemetry (the probe, a dashboard, the
//! Python mirror) names the fault from here rather than from a copy of the table.

use crate::msg::InvalidEnumValue;

/// Why the controller went safe; the code is published in `Telemetry::fault`.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SafeReason {
    /// No new state for the configured time.
    StaleInputs = 1,
    /// Too many rejected states in a row.
    RejectedInputs = 2,
    /// A joint beyond its limits (with margin) or too fast.
    JointLimits = 3,
    /// The law failed (`ControlFault`, infeasible wrenches included).
    ControlFault = 4,
    /// Too many missed deadlines within the window.
    DeadlineMisses = 5,
    /// The robot reports a fault (watchdog, bad command, fell, sensor).
    RobotFault = 6,
    /// The robot left torque mode without being asked.
    RobotLeftTorqueMode = 7,
    /// The robot refused torque mode, or did not answer.
    TorqueModeRefused = 8,
    /// The robot advertised another joint set while controlled.
    JointInfoChanged = 9,
    /// SIGTERM or SIGINT.
    Shutdown = 10,
    /// `--duration` elapsed.
    DurationElapsed = 11,
}

/// `Telemetry::fault` while the controller is not safe.
pub const NO_FAULT: u32 = 0;

impl SafeReason {
    /// Every reason, in code order.
    pub const ALL: [SafeReason; 11] = [
        SafeReason::StaleInputs,
        SafeReason::RejectedInputs,
        SafeReason::JointLimits,
        SafeReason::ControlFault,
        SafeReason::DeadlineMisses,
        SafeReason::RobotFault,
        SafeReason::RobotLeftTorqueMode,
        SafeReason::TorqueModeRefused,
        SafeReason::JointInfoChanged,
        SafeReason::Shutdown,
        SafeReason::DurationElapsed,
    ];

    /// Whether this is a fault (as opposed to an ordered stop).
    pub fn is_fault(self) -> bool {
        !matches!(self, SafeReason::Shutdown | SafeReason::DurationElapsed)
    }

    /// The code published in `Telemetry::fault`.
    pub fn code(self) -> u32 {
        self as u32
    }

    /// Short text, as in logs and reports ("stale inputs").
    pub fn name(self) -> &'static str {
        match self {
            SafeReason::StaleInputs => "stale inputs",
            SafeReason::RejectedInputs => "rejected inputs",
            SafeReason::JointLimits => "joint limits",
            SafeReason::ControlFault => "control fault",
            SafeReason::DeadlineMisses => "deadline misses",
            SafeReason::RobotFault => "robot fault",
            SafeReason::RobotLeftTorqueMode => "robot left torque mode",
            SafeReason::TorqueModeRefused => "torque mode refused",
            SafeReason::JointInfoChanged => "joint description changed",
            SafeReason::Shutdown => "shutdown",
            SafeReason::DurationElapsed => "duration elapsed",
        }
    }

    /// Text of a `Telemetry::fault` code: "none" for 0, "unknown" for a code this
    /// version does not know.
    pub fn describe_code(code: u32) -> &'static str {
        match SafeReason::try_from(code) {
            Ok(r) => r.name(),
            Err(_) if code == NO_FAULT => "none",
            Err(_) => "unknown",
        }
    }
}

impl TryFrom<u32> for SafeReason {
    type Error = InvalidEnumValue;
    fn try_from(value: u32) -> Result<Self, Self::Error> {
        SafeReason::ALL
            .into_iter()
            .find(|r| *r as u32 == value)
            .ok_or(InvalidEnumValue {
                value,
                what: "SafeReason",
            })
    }
}

impl From<SafeReason> for u32 {
    fn from(r: SafeReason) -> u32 {
        r as u32
    }
}

impl std::fmt::Display for SafeReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_the_documented_table() {
        // docs/controller.md, "Safe is entered": code, reason.
        let table = [
            (1, "stale inputs"),
            (2, "rejected inputs"),
            (3, "joint limits"),
            (4, "control fault"),
            (5, "deadline misses"),
            (6, "robot fault"),
            (7, "robot left torque mode"),
            (8, "torque mode refused"),
            (9, "joint description changed"),
            (10, "shutdown"),
            (11, "duration elapsed"),
        ];
        assert_eq!(SafeReason::ALL.len(), table.len());
        for (code, text) in table {
            let r = SafeReason::try_from(code).unwrap();
            assert_eq!(
                (r.code(), r.name(), SafeReason::describe_code(code)),
                (code, text, text)
            );
            assert_eq!(r.to_string(), text);
        }
        assert_eq!(SafeReason::describe_code(0), "none");
        assert_eq!(SafeReason::describe_code(12), "unknown");
        assert!(SafeReason::try_from(0).is_err());
    }

    #[test]
    fn only_ordered_stops_are_not_faults() {
        let stops: Vec<_> = SafeReason::ALL.into_iter().filter(|r| !r.is_fault()).collect();
        assert_eq!(stops, [SafeReason::Shutdown, SafeReason::DurationElapsed]);
    }
}
