//! The daemon's channels: the read and write halves of a tick.
//!
//! [`Ports::read`] takes what the robot published since the last tick into plain
//! buffers (the newest joint description and state, the F/T and IMU samples of that
//! state, the answer to a mode request); the state machine decides on those alone. The
//! write half publishes the torque answer and sends mode requests. Nothing here decides
//! anything.

use std::time::Duration;

use tracing::{info, warn};
use wbc_ipc::{
    create_node, joint_info, joint_state, monotonic_ns, state_event, telemetry, torque_command, torque_event,
    ChannelNames, ControlMode, FtInputs, FtMeasure, FtSensor, ImuInputs, ImuMeasure, IpcError, IpcNode,
    JointInfo, JointState, ModePoll, ModeRequester, Notify, Rx, Telemetry, TorqueCommand, Tx, Wait,
    WalkRequest,
};

/// What [`Ports::read`] found besides the buffers it filled.
#[derive(Debug, Clone, Copy)]
pub struct Received {
    /// A joint description arrived (in the `info` buffer).
    pub joint_info: bool,
    /// States that arrived (the newest in the `state` buffer).
    pub states: usize,
    /// Foot F/T samples (left, right) with the new state's `seq`.
    pub ft_feet: [Option<FtMeasure>; 2],
    /// The IMU sample with the new state's `seq`.
    pub imu: Option<ImuMeasure>,
    /// What became of the mode request in flight.
    pub mode: ModePoll,
    /// The mode request still in flight.
    pub mode_pending: Option<ControlMode>,
    /// The newest walk command received since the last tick (the ones before it are
    /// superseded).
    pub walk: Option<WalkRequest>,
    /// `CLOCK_MONOTONIC` ns at the end of the reading (the telemetry's compute start).
    pub read_ns: u64,
}

/// The channels of the daemon.
pub struct Ports {
    info_rx: Rx<JointInfo>,
    state_rx: Rx<JointState>,
    pub(crate) state_wait: Wait,
    ft: FtInputs,
    /// The head IMU, optional: a robot without one never publishes on it.
    imu: ImuInputs,
    torque_tx: Tx<TorqueCommand>,
    torque_notify: Notify,
    pub(crate) tele_tx: Tx<Telemetry>,
    pub(crate) modes: ModeRequester,
    /// `{controller}/walk:i`, and its newest sample's buffer.
    walk_rx: Rx<WalkRequest>,
    walk: WalkRequest,
    // Dropped last: the ports above belong to it.
    _node: IpcNode,
}

impl Ports {
    /// Opens every channel. The torque publisher is exclusive: a second controller on the
    /// same prefix fails here.
    pub fn open(names: &ChannelNames) -> Result<Self, IpcError> {
        let node = create_node("wbc-controller")?;
        Ok(Self {
            torque_tx: torque_command(&node, names)?.publisher()?,
            torque_notify: torque_event(&node, names)?.notifier()?,
            tele_tx: telemetry(&node, names)?.publisher()?,
            info_rx: joint_info(&node, names)?.subscriber()?,
            state_rx: joint_state(&node, names)?.subscriber()?,
            state_wait: state_event(&node, names)?.listener()?,
            ft: FtInputs::new(&node, names)?,
            imu: ImuInputs::new(&node, names)?,
            modes: ModeRequester::new(&node, names)?,
            walk_rx: wbc_ipc::walk_request(&node, names)?.subscriber()?,
            walk: WalkRequest::zeroed(),
            _node: node,
        })
    }

    /// Reads everything new: the newest joint description into `info`, the newest state
    /// into `state` (both left as they were when nothing came), the F/T and IMU samples
    /// of that state, the answer to the mode request in flight (abandoned after
    /// `mode_timeout_ns`). Allocation-free.
    pub fn read(
        &mut self,
        info: &mut JointInfo,
        state: &mut JointState,
        mode_timeout_ns: u64,
    ) -> Result<Received, IpcError> {
        let joint_info = self.info_rx.latest_into(info)? > 0;
        let states = self.state_rx.latest_into(state)?;
        // After the state: the robot publishes a tick's F/T samples before its state, so
        // every sample of the state just read is in the queue by now.
        self.ft.poll()?;
        self.imu.poll()?;
        let (mut ft_feet, mut imu) = ([None; 2], None);
        if states > 0 {
            let seq = state.header.seq;
            for (k, sensor) in [FtSensor::LeftFoot, FtSensor::RightFoot].into_iter().enumerate() {
                ft_feet[k] = self.ft.get(sensor, seq).copied();
            }
            imu = self.imu.get(seq).copied();
        }
        let walk = (self.walk_rx.latest_into(&mut self.walk)? > 0).then_some(self.walk);
        let read_ns = monotonic_ns();
        let mode = self.modes.poll(read_ns, mode_timeout_ns)?;
        Ok(Received {
            joint_info,
            states,
            ft_feet,
            imu,
            mode,
            mode_pending: self.modes.pending(),
            walk,
            read_ns,
        })
    }

    /// Publishes the torque answer and wakes the robot.
    pub fn publish_command(&self, cmd: &TorqueCommand) -> Result<(), IpcError> {
        self.torque_tx.publish(cmd)?;
        self.torque_notify.notify()?;
        Ok(())
    }

    /// Sends a request for `mode` (abandoning one in flight).
    pub fn send_mode(&mut self, mode: ControlMode) -> Result<(), IpcError> {
        self.modes.send(mode, monotonic_ns())
    }

    /// The mode request in flight.
    pub fn mode_pending(&self) -> Option<ControlMode> {
        self.modes.pending()
    }

    /// Last resort on a fatal error: ask for position hold, wait up to `timeout_ns` for
    /// the answer (blocking: the loop has ended).
    pub fn hold_position(&mut self, timeout_ns: u64) {
        if self.modes.send(ControlMode::Position, monotonic_ns()).is_err() {
            return;
        }
        loop {
            match self.modes.poll(monotonic_ns(), timeout_ns) {
                Ok(ModePoll::Waiting) => std::thread::sleep(Duration::from_micros(200)),
                Ok(ModePoll::Answered(_, r)) if r.is_accepted() => {
                    info!("the robot holds position");
                    return;
                }
                other => {
                    warn!("position hold not confirmed: {other:?}");
                    return;
                }
            }
        }
    }
}
