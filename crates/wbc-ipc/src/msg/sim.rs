//! The simulator's channels: its ground truth and the pushes it applies.

use super::*;

/// Simulator ground truth, on `{robot}/ground_truth:o` (only a simulator publishes it).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Pod, Zeroable)]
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
/// Beyond the simulator's push limits: the push's force or torque, the total with the
/// pushes already scheduled, its start delay or its duration.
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
        PUSH_REFUSED_TOO_LARGE => {
            "beyond the plant's push limits ([push_limits]: the push's size, the total with the pushes scheduled, its start delay or its duration; [push_requests]: a request's size, or its impulse with the other requests of the window)"
        }
        PUSH_REFUSED_BAD_NAME => "the link name is not UTF-8",
        _ => "refused for a reason this build does not know",
    }
}

impl_message!(GroundTruth, type_names::GROUND_TRUTH);

/// A push to apply to the robot, sent by anyone to the plant on `{robot}/push:i`.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Pod, Zeroable)]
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
