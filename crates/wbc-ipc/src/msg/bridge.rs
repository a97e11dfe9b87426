//! What only a robot bridge publishes: its own timing, so that its overhead can be told
//! apart from the controller's and the robot's.

use super::*;

/// The bridge's own overhead on both paths, measured by the bridge, on
/// `{robot}/bridge/timing:o`: published once per [`JointState`] the bridge publishes, right
/// after that state's event. Only a bridge publishes it (a plant has no robot to wait for);
/// `wbc-probe latency` reports `sample_arrival_ns → state_published_ns` as the state
/// overhead and `command_stamp_ns → command_sent_ns` as the command overhead.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Pod, Zeroable)]
#[type_name("wbc.BridgeTiming.v1")]
pub struct BridgeTiming {
    /// `seq`: the `seq` of the joint state these figures belong to; `stamp_ns`: when this
    /// message was published (`CLOCK_MONOTONIC` ns); `sim_time_ns` 0.
    pub header: Header,
    /// `CLOCK_MONOTONIC` ns at which the newest robot sample of that state arrived in the
    /// bridge (YARP: the board message completing the state, in the port's reader
    /// callback); 0 when not known.
    pub sample_arrival_ns: u64,
    /// `CLOCK_MONOTONIC` ns at which that state's event was notified (the state and its F/T
    /// and IMU samples published).
    pub state_published_ns: u64,
    /// `state_seq` of the last torque command the bridge sent to the robot (0: none yet).
    pub command_state_seq: u64,
    /// That command's `header.stamp_ns` (its publication by the controller).
    pub command_stamp_ns: u64,
    /// `CLOCK_MONOTONIC` ns at which the robot's torque write for that command returned
    /// (YARP: `setRefTorques`).
    pub command_sent_ns: u64,
}

impl_message!(BridgeTiming, type_names::BRIDGE_TIMING);
