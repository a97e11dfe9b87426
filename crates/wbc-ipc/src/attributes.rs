//! iceoryx2 service attributes that say what each wbc service is, so that iceoryx2's own
//! tools (`iox2 service details NAME`) and any other process can explain a channel to
//! someone who has never seen wbc: contract version, who publishes it, rate, units,
//! frames and the section of `docs/channels.md` to read.
//!
//! The attributes are *defined* by whichever process creates a service and *never
//! required* of an existing one: a service created by a tool that knows nothing of them
//! (a Python script with plain iceoryx2 calls) still opens. They are ASCII, one key per
//! fact, at most 8 per service and 256 bytes per value (iceoryx2 0.10's limits).

use iceoryx2::prelude::AttributeSpecifier;
use iceoryx2::service::attribute::{AttributeKey, AttributeValue};

use crate::names::Channel;
use crate::{IpcError, CONTRACT_VERSION};

/// Which of the two services of one name (the data or its event) is described.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pattern {
    /// Publish–subscribe or, for the mode channel, request–response.
    Data,
    /// The event service of the same name (state and torques only).
    Event,
}

/// What a service is, in the words its attributes carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceDescription {
    /// `wbc.summary`: what flows, in one sentence.
    pub summary: &'static str,
    /// `wbc.sender`: who writes (and how many may).
    pub sender: &'static str,
    /// `wbc.rate`: how often.
    pub rate: &'static str,
    /// `wbc.units`: the units of the payload's quantities.
    pub units: &'static str,
    /// `wbc.frames`: the frames and orders the quantities are expressed in.
    pub frames: &'static str,
    /// `wbc.doc`: the section of the contract to read.
    pub doc: &'static str,
}

/// The description of a service.
pub const fn describe(channel: Channel, pattern: Pattern) -> ServiceDescription {
    const STATE_EVENT: ServiceDescription = ServiceDescription {
        summary: "event: the plant published the four F/T samples and the joint state of one tick",
        sender: "wbc-plant or the robot bridge (1 notifier)",
        rate: "once per state (1 kHz emulated, the robot's rate through a bridge: 100 Hz on the iCub); wake-ups coalesce, so drain the data channel after each",
        units: "none (event id 0)",
        frames: "none",
        doc: "docs/channels.md#events",
    };
    const TORQUE_EVENT: ServiceDescription = ServiceDescription {
        summary: "event: the controller published a torque command",
        sender: "wbc-controller (1 notifier)",
        ..STATE_EVENT
    };
    match (channel, pattern) {
        (Channel::JointState, Pattern::Event) => STATE_EVENT,
        (_, Pattern::Event) => TORQUE_EVENT,
        (Channel::JointState, Pattern::Data) => ServiceDescription {
            summary: "measured joint state: positions, velocities, torques of the advertised joints, \
                      control mode, fault bits",
            sender: "wbc-plant or the robot bridge (1 publisher)",
            rate: "one per tick of the robot's state rate (1 kHz emulated, 100 Hz on the iCub), after the tick's F/T samples (same header.seq)",
            units: "position rad, velocity rad/s, torque Nm; stamp_ns CLOCK_MONOTONIC ns",
            frames: "joint space, in the order of {robot}/joints/info:o (names_checksum)",
            doc: "docs/channels.md#jointstate",
        },
        (Channel::JointInfo, _) => ServiceDescription {
            summary: "joint names, position limits and effort limits of the advertised joints",
            sender: "wbc-plant or the robot bridge (1 publisher)",
            rate: "at start, then periodically (1 s); history 1 for late subscribers",
            units: "limits rad, effort Nm; names NUL-padded UTF-8",
            frames: "joint space; this order is the order of every joint array",
            doc: "docs/channels.md#jointinfo",
        },
        (Channel::Ft(_), _) => ServiceDescription {
            summary: "six-axis force/torque sensor: wrench the child link exerts on the parent",
            sender: "wbc-plant or the robot bridge (1 publisher)",
            rate: "one per state tick, before the joint state of the same tick (same header.seq)",
            units: "force N then torque Nm",
            frames: "sensor frame (URDF fixed joint *_ft_sensor), torque about the sensor origin",
            doc: "docs/channels.md#ftmeasure",
        },
        (Channel::Imu, _) => ServiceDescription {
            summary: "head IMU head_imu_0: orientation, angular velocity, specific force",
            sender: "wbc-plant or the robot bridge (1 publisher); absent on a robot without one",
            rate: "one per state tick, after the F/T samples and before the joint state (same header.seq)",
            units: "quaternion x y z w, rad/s, m/s2 (+9.81 up at rest)",
            frames: "sensor frame; orientation in a gravity-aligned world with arbitrary, drifting yaw",
            doc: "docs/channels.md#imumeasure",
        },
        (Channel::Torques, _) => ServiceDescription {
            summary: "joint torque command answering one joint state (flags & 1: apply tau; flags 0, n 0: no torque)",
            sender: "wbc-controller (1 publisher)",
            rate: "one per joint state in lock-step and event mode; loop.rate_hz periodic",
            units: "tau Nm; state_stamp_ns CLOCK_MONOTONIC ns",
            frames: "joint space, in the plant's advertised order (names_checksum)",
            doc: "docs/channels.md#torquecommand",
        },
        (Channel::Telemetry, _) => ServiceDescription {
            summary: "controller internals per tick: timing, counters, state, CoM, momentum, wrenches, CoP, torques",
            sender: "wbc-controller (1 publisher)",
            rate: "every controller tick (loop.rate_hz, or one per state)",
            units: "m, m/s, N, Nm, N s, Nm s; times CLOCK_MONOTONIC ns",
            frames: "world = support sole at take-over (z up); wrenches at the sole origins, world axes",
            doc: "docs/channels.md#telemetry",
        },
        (Channel::GroundTruth, _) => ServiceDescription {
            summary: "simulator ground truth: base pose and twist, CoM, true contact wrenches, push, fall",
            sender: "wbc-plant (simulator only, 1 publisher)",
            rate: "one per published state tick (time.publish_period_s)",
            units: "m, m/s, rad/s, N, Nm; quaternion x y z w",
            frames: "simulator world (floor z = 0, z up); wrenches at the sole origins, world axes",
            doc: "docs/channels.md#groundtruth",
        },
        (Channel::BridgeTiming, _) => ServiceDescription {
            summary: "the robot bridge's own overhead per state: robot sample arrival to state published, \
                      controller's command publication to the robot's torque write returning",
            sender: "the robot bridge (wbc-yarp bridge, 1 publisher); a plant does not publish it",
            rate: "one per joint state the bridge publishes, right after that state's event (same header.seq)",
            units: "times CLOCK_MONOTONIC ns (0: not known); command_state_seq a sequence number",
            frames: "none",
            doc: "docs/channels.md#bridgetiming",
        },
        (Channel::Push, _) => ServiceDescription {
            summary: "request to push a link of the simulated robot",
            sender: "anyone (at most 4 publishers)",
            rate: "on demand",
            units: "force N, torque Nm, durations ns",
            frames: "simulator world axes, at the link origin",
            doc: "docs/channels.md#pushrequest",
        },
        (Channel::Walk, _) => ServiceDescription {
            summary: "walking command for the controller: a goal pose, a velocity held until changed, or a stop",
            sender: "anyone (at most 4 publishers: wbc-probe walk, a joypad node, scripts)",
            rate: "on demand; the controller takes the newest at its next tick (while walking, at the next touch-down)",
            units: "goal m, m, rad; velocity m/s, m/s, rad/s",
            frames: "the robot's frame when the command is taken (x forward, y left, midway between the soles)",
            doc: "docs/channels.md#walkrequest",
        },
        (Channel::ControlMode, _) => ServiceDescription {
            summary: "request-response: ask the plant for a control mode (0 idle, 1 position, 2 torque)",
            sender: "clients: controller, tools (at most 8); server: the plant (1)",
            rate: "on demand; the plant answers within its next tick, a bridge once the robot confirmed the mode",
            units: "mode, accepted, reason: enumerations",
            frames: "none",
            doc: "docs/channels.md#moderequest",
        },
    }
}

/// The attribute keys in the order they are defined.
pub const KEYS: [&str; 7] = [
    "wbc.contract",
    "wbc.summary",
    "wbc.sender",
    "wbc.rate",
    "wbc.units",
    "wbc.frames",
    "wbc.doc",
];

/// The key–value pairs of a service's attributes.
pub fn key_values(channel: Channel, pattern: Pattern) -> [(&'static str, String); 7] {
    let d = describe(channel, pattern);
    let v = [
        CONTRACT_VERSION.to_string(),
        d.summary.to_owned(),
        d.sender.to_owned(),
        d.rate.to_owned(),
        d.units.to_owned(),
        d.frames.to_owned(),
        d.doc.to_owned(),
    ];
    let mut k = KEYS.iter();
    v.map(|value| (*k.next().unwrap_or(&"wbc.?"), value))
}

/// The attributes a wbc process defines when it creates the service.
pub fn specifier(service: &str, channel: Channel, pattern: Pattern) -> Result<AttributeSpecifier, IpcError> {
    let mut spec = AttributeSpecifier::new();
    for (key, value) in key_values(channel, pattern) {
        let bad = |what: &'static str| IpcError::InvalidAttribute {
            service: service.to_owned(),
            key,
            what,
        };
        let k = AttributeKey::try_from(key).map_err(|_| bad("key"))?;
        let v =
            AttributeValue::try_from(value.as_str()).map_err(|_| bad("value (longer than 256 bytes?)"))?;
        spec = spec
            .define(&k, &v)
            .map_err(|_| bad("count (more than 8 attributes)"))?;
    }
    Ok(spec)
}

/// Opens the service if it exists (requiring no attribute), else creates it with
/// `attributes`; when either step fails for any other reason (a concurrent creation, a
/// service still being created, incompatible settings) it leaves the decision and the
/// error to iceoryx2's own `open_or_create`, which retries and reports.
pub(crate) fn open_or_create_described<F, OpenErr, CreateErr, Err>(
    open: impl FnOnce() -> Result<F, OpenErr>,
    does_not_exist: impl FnOnce(&OpenErr) -> bool,
    create: impl FnOnce() -> Result<F, CreateErr>,
    open_or_create: impl FnOnce() -> Result<F, Err>,
) -> Result<F, Err> {
    match open() {
        Ok(factory) => return Ok(factory),
        Err(e) if does_not_exist(&e) => {
            if let Ok(factory) = create() {
                return Ok(factory);
            }
        }
        Err(_) => {}
    }
    open_or_create()
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [Channel; 14] = Channel::ALL;

    #[test]
    fn every_attribute_fits_iceoryx2_limits() {
        for channel in ALL {
            for pattern in [Pattern::Data, Pattern::Event] {
                specifier("/test", channel, pattern).unwrap_or_else(|e| panic!("{channel}: {e}"));
                for (key, value) in key_values(channel, pattern) {
                    assert!(
                        value.is_ascii() && !value.is_empty() && value.len() <= 256,
                        "{channel} {key}"
                    );
                }
            }
        }
    }

    #[test]
    fn doc_anchors_exist_in_the_contract() {
        let doc = include_str!("../../../docs/channels.md");
        for channel in ALL {
            for pattern in [Pattern::Data, Pattern::Event] {
                let anchor = describe(channel, pattern)
                    .doc
                    .trim_start_matches("docs/channels.md#");
                // GitHub's anchor of a heading: lower case, spaces to dashes, punctuation dropped.
                let found = doc.lines().filter_map(|l| l.strip_prefix('#')).any(|h| {
                    let text = h.trim_start_matches('#').trim();
                    let slug: String = text
                        .to_lowercase()
                        .chars()
                        .filter(|c| c.is_alphanumeric() || *c == ' ' || *c == '-' || *c == '_')
                        .map(|c| if c == ' ' { '-' } else { c })
                        .collect();
                    slug == anchor
                });
                assert!(found, "{channel}: no heading for #{anchor} in docs/channels.md");
            }
        }
    }
}
