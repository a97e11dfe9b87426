//! Service names: the YARP-like port names of every channel, built from two prefixes.

use core::fmt;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::IpcError;

/// Default robot prefix.
pub const DEFAULT_ROBOT_PREFIX: &str = "/icub";
/// Default controller prefix.
pub const DEFAULT_CONTROLLER_PREFIX: &str = "/wbc";
/// Longest accepted prefix. iceoryx2 service names are limited to 255 bytes; the longest
/// suffix is 30 bytes, so 128 leaves ample room.
pub const MAX_PREFIX_LEN: usize = 128;

/// The four six-axis F/T sensors the plant publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum FtSensor {
    /// `l_foot_ft_sensor` (between ankle roll and foot).
    LeftFoot,
    /// `r_foot_ft_sensor`.
    RightFoot,
    /// `l_leg_ft_sensor` (between hip roll and hip yaw).
    LeftLeg,
    /// `r_leg_ft_sensor`.
    RightLeg,
}

impl FtSensor {
    /// All sensors, in the order used by [`crate::FtInputs`].
    pub const ALL: [FtSensor; 4] = [
        FtSensor::LeftFoot,
        FtSensor::RightFoot,
        FtSensor::LeftLeg,
        FtSensor::RightLeg,
    ];

    /// Port stem, e.g. `l_foot_ft` (the service is `{robot}/l_foot_ft/measures:o`).
    pub const fn port_stem(self) -> &'static str {
        match self {
            FtSensor::LeftFoot => "l_foot_ft",
            FtSensor::RightFoot => "r_foot_ft",
            FtSensor::LeftLeg => "l_leg_ft",
            FtSensor::RightLeg => "r_leg_ft",
        }
    }

    /// Name of the fixed joint carrying the sensor in the iCub URDF.
    pub const fn urdf_joint(self) -> &'static str {
        match self {
            FtSensor::LeftFoot => wbc_icub::LEFT_FOOT_FT,
            FtSensor::RightFoot => wbc_icub::RIGHT_FOOT_FT,
            FtSensor::LeftLeg => wbc_icub::LEFT_LEG_FT,
            FtSensor::RightLeg => wbc_icub::RIGHT_LEG_FT,
        }
    }

    /// Index in [`FtSensor::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }

    const fn suffix(self) -> &'static str {
        match self {
            FtSensor::LeftFoot => "/l_foot_ft/measures:o",
            FtSensor::RightFoot => "/r_foot_ft/measures:o",
            FtSensor::LeftLeg => "/l_leg_ft/measures:o",
            FtSensor::RightLeg => "/r_leg_ft/measures:o",
        }
    }
}

/// Identifies a channel without its prefix. `Copy` and allocation-free, so hot-path errors
/// can say which channel failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    /// `{robot}/joints/state:o` (publish–subscribe, and an event service of the same name).
    JointState,
    /// `{robot}/joints/info:o`.
    JointInfo,
    /// `{robot}/{sensor}/measures:o`.
    Ft(FtSensor),
    /// `{robot}/head/inertials/measures:o`: the head IMU (the iCub's YARP port name).
    Imu,
    /// `{controller}/torques:o` (publish–subscribe, and an event service of the same name).
    Torques,
    /// `{controller}/telemetry:o`.
    Telemetry,
    /// `{robot}/ground_truth:o`.
    GroundTruth,
    /// `{robot}/bridge/timing:o`: a robot bridge's own overhead per state.
    BridgeTiming,
    /// `{robot}/push:i`.
    Push,
    /// `{controller}/walk:i`.
    Walk,
    /// `{robot}/joints/control_mode:rpc` (request–response).
    ControlMode,
}

impl Channel {
    /// Every service of the contract, in the order of docs/channels.md: the one list the
    /// layout description and the attribute tests go through (a second list once missed
    /// the IMU).
    pub const ALL: [Channel; 14] = [
        Channel::JointState,
        Channel::JointInfo,
        Channel::Ft(FtSensor::LeftFoot),
        Channel::Ft(FtSensor::RightFoot),
        Channel::Ft(FtSensor::LeftLeg),
        Channel::Ft(FtSensor::RightLeg),
        Channel::Imu,
        Channel::Torques,
        Channel::Telemetry,
        Channel::GroundTruth,
        Channel::BridgeTiming,
        Channel::Push,
        Channel::Walk,
        Channel::ControlMode,
    ];
}

impl Channel {
    /// True for channels under the controller prefix, false for the robot prefix.
    pub const fn under_controller(self) -> bool {
        matches!(self, Channel::Torques | Channel::Telemetry | Channel::Walk)
    }

    /// The part after the prefix, e.g. `/joints/state:o`.
    pub const fn suffix(self) -> &'static str {
        match self {
            Channel::JointState => "/joints/state:o",
            Channel::JointInfo => "/joints/info:o",
            Channel::Ft(s) => s.suffix(),
            Channel::Imu => "/head/inertials/measures:o",
            Channel::Torques => "/torques:o",
            Channel::Telemetry => "/telemetry:o",
            Channel::GroundTruth => "/ground_truth:o",
            Channel::BridgeTiming => "/bridge/timing:o",
            Channel::Push => "/push:i",
            Channel::Walk => "/walk:i",
            Channel::ControlMode => "/joints/control_mode:rpc",
        }
    }
}

impl fmt::Display for Channel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let prefix = if self.under_controller() {
            "{controller}"
        } else {
            "{robot}"
        };
        write!(f, "{prefix}{}", self.suffix())
    }
}

/// The two prefixes from which every service name is built. Service names are global on
/// the machine: two robots (or two parallel tests) need different prefixes.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ChannelNames {
    robot: String,
    controller: String,
}

impl Default for ChannelNames {
    fn default() -> Self {
        Self {
            robot: DEFAULT_ROBOT_PREFIX.to_owned(),
            controller: DEFAULT_CONTROLLER_PREFIX.to_owned(),
        }
    }
}

impl ChannelNames {
    /// Custom prefixes. Each must start with `/`, not end with `/`, be at most
    /// [`MAX_PREFIX_LEN`] bytes and contain only ASCII letters, digits and `/_-.`
    /// (what YARP port names and file-system-backed iceoryx2 services both accept).
    pub fn new(robot: &str, controller: &str) -> Result<Self, IpcError> {
        check_prefix(robot)?;
        check_prefix(controller)?;
        Ok(Self {
            robot: robot.to_owned(),
            controller: controller.to_owned(),
        })
    }

    /// Prefixes unique to this process and call (`/t{pid}-{n}-{tag}/icub` and `…/wbc`),
    /// for tests that run in parallel. `tag` is sanitised to the allowed characters.
    pub fn unique_for_test(tag: &str) -> Self {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        // The low bits of the clock separate runs that reuse a pid after a crash left
        // services behind (they are cleaned anyway, this just avoids surprises).
        let salt = crate::monotonic_ns() % 1_000_000;
        let tag: String = tag
            .chars()
            .filter(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == '-')
            .take(40)
            .collect();
        let root = format!("/t{}-{salt}-{n}-{tag}", std::process::id());
        Self {
            robot: format!("{root}/icub"),
            controller: format!("{root}/wbc"),
        }
    }

    /// The robot prefix (default `/icub`).
    pub fn robot(&self) -> &str {
        &self.robot
    }

    /// The controller prefix (default `/wbc`).
    pub fn controller(&self) -> &str {
        &self.controller
    }

    /// Full service name of a channel.
    pub fn service_name(&self, channel: Channel) -> String {
        let prefix = if channel.under_controller() {
            &self.controller
        } else {
            &self.robot
        };
        format!("{prefix}{}", channel.suffix())
    }
}

fn check_prefix(p: &str) -> Result<(), IpcError> {
    let reason = if !p.starts_with('/') {
        Some("must start with '/'")
    } else if p.len() < 2 {
        Some("must name something after '/'")
    } else if p.ends_with('/') {
        Some("must not end with '/'")
    } else if p.len() > MAX_PREFIX_LEN {
        Some("is longer than 128 bytes")
    } else if p.contains("//") {
        Some("must not contain '//'")
    } else if !p
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'/' | b'_' | b'-' | b'.'))
    {
        Some("may contain only ASCII letters, digits and '/', '_', '-', '.'")
    } else {
        None
    };
    match reason {
        Some(reason) => Err(IpcError::InvalidPrefix {
            prefix: p.to_owned(),
            reason,
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_names() {
        let n = ChannelNames::default();
        assert_eq!(n.service_name(Channel::JointState), "/icub/joints/state:o");
        assert_eq!(n.service_name(Channel::JointInfo), "/icub/joints/info:o");
        assert_eq!(
            n.service_name(Channel::Ft(FtSensor::RightLeg)),
            "/icub/r_leg_ft/measures:o"
        );
        assert_eq!(n.service_name(Channel::Imu), "/icub/head/inertials/measures:o");
        assert_eq!(n.service_name(Channel::Torques), "/wbc/torques:o");
        assert_eq!(n.service_name(Channel::Telemetry), "/wbc/telemetry:o");
        assert_eq!(n.service_name(Channel::GroundTruth), "/icub/ground_truth:o");
        assert_eq!(n.service_name(Channel::BridgeTiming), "/icub/bridge/timing:o");
        assert_eq!(n.service_name(Channel::Push), "/icub/push:i");
        assert_eq!(
            n.service_name(Channel::ControlMode),
            "/icub/joints/control_mode:rpc"
        );
        assert_eq!(Channel::Torques.to_string(), "{controller}/torques:o");
    }

    #[test]
    fn prefixes_are_checked() {
        assert!(ChannelNames::new("/icubSim", "/wbc2").is_ok());
        for bad in ["icub", "/", "/icub/", "/a//b", "/ic ub", "/icüb"] {
            assert!(ChannelNames::new(bad, "/wbc").is_err(), "{bad}");
        }
        let long = format!("/{}", "a".repeat(MAX_PREFIX_LEN));
        assert!(ChannelNames::new("/icub", &long).is_err());
    }

    #[test]
    fn test_names_are_unique_and_valid() {
        let a = ChannelNames::unique_for_test("x y");
        let b = ChannelNames::unique_for_test("x y");
        assert_ne!(a, b);
        assert!(ChannelNames::new(a.robot(), a.controller()).is_ok());
    }
}
