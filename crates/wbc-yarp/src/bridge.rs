//! The channel side of the bridge: the robot's joints and sensors out on the wbc channels,
//! the controller's torques and mode requests in, with the plant's safety rules
//! (docs/real-robot.md): commands validated, watchdog, position hold on anything wrong.
//!
//! Each poll (`loop.poll_period_s`, absolute schedule):
//!
//! 1. read the joints; a new sample (every board's time stamp newer, or without stamps
//!    every `loop.state_period_s`) makes a state to publish;
//! 2. mode requests: start one, answer it once the boards confirm the mode
//!    (`getControlModes`) on a later poll — states keep going out meanwhile; in torque
//!    mode, each new state checks that every joint still reports it (else hold);
//! 3. take the pending torque commands (validated; the newest valid one is applied in
//!    torque mode, saturated at the effort limits; a malformed one → position hold);
//! 4. watchdog: in torque mode, a published state unanswered by a valid command for
//!    `loop.command_timeout_s` → hold;
//! 5. for a new state: read the F/T sensors and the IMU, publish them, then the state,
//!    all with the same `seq`, then notify the state event;
//! 6. wait for the next poll, applying commands the moment their event arrives.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use tracing::{error, info, warn};
use wbc_ipc::{
    bridge_timing, create_node, ft_measure, imu_measure, joint_info, joint_state, monotonic_ns, state_event,
    torque_command, torque_event, validate_torque_command, BridgeTiming, ChannelNames, CommandFreshness,
    ControlMode, FtMeasure, Header, ImuMeasure, IpcError, IpcNode, JointInfo, JointState, ModeRejectReason,
    ModeResponse, ModeServer, Notify, PendingModeRequest, Reject, RejectCounters, Rx, TorqueCommand, Tx,
    Wait, FAULT_BAD_COMMAND, FAULT_POSITION_LIMIT, FAULT_SENSOR, FAULT_TORQUE_SATURATED, FAULT_WATCHDOG,
    MAX_JOINTS, TORQUE_VALID,
};

use crate::config::BridgeConfig;
use crate::robot::{monotonic_stamp, ImuSample, JointMode, Robot, RobotError};

/// How to run.
#[derive(Debug, Clone)]
pub struct BridgeOptions {
    pub names: ChannelNames,
    /// Set by the signal handlers: the joints go to position hold and the loop ends.
    pub stop: Arc<AtomicBool>,
    pub node_name: String,
}

/// Why the bridge stopped early.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("the configured joints cannot be advertised: {0}")]
    JointInfo(String),
    #[error("lost the robot: {0}")]
    RobotLost(String),
}

/// The figures of a run, logged at the end.
#[derive(Debug, Clone, Default)]
pub struct BridgeSummary {
    /// The bridge's own time on each path (see [`Overhead`]).
    pub overhead: Overhead,
    pub states: u64,
    pub commands_applied: u64,
    pub no_torque_answers: u64,
    pub rejected_commands: u64,
    pub watchdog_events: u64,
    /// Times the boards left torque mode on their own (see `Bridge::watch_modes`).
    pub torque_mode_lost: u64,
    pub bad_commands: u64,
    pub refused_modes: u64,
}

/// What the bridge itself adds on each path, in ns, allocation-free to record:
///
/// * `state`: from the arrival of the sample completing a state (stamped in YARP's port
///   thread; without it, the joint read that found it) to the state event notified.
///   Of it, `state_wake` is the arrival to the start of the loop's pass that read it
///   (the eventfd wake-up, or a pass already running).
/// * `command`: from the controller's publication of a command (its `header.stamp_ns`)
///   to `setRefTorques` returned. Of it, `command_wake` is the publication to the
///   bridge taking the command (iceoryx2's event, the scheduler), `command_write` the
///   robot's torque write alone (YARP: one `command:i` write per board).
#[derive(Debug, Clone)]
pub struct Overhead {
    pub state: hdrhistogram::Histogram<u64>,
    pub state_wake: hdrhistogram::Histogram<u64>,
    pub command: hdrhistogram::Histogram<u64>,
    pub command_wake: hdrhistogram::Histogram<u64>,
    pub command_write: hdrhistogram::Histogram<u64>,
}

impl Default for Overhead {
    fn default() -> Self {
        // 1 ns … 10 s at 3 significant digits: constant, valid bounds.
        let h = || hdrhistogram::Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("constant bounds");
        Overhead {
            state: h(),
            state_wake: h(),
            command: h(),
            command_wake: h(),
            command_write: h(),
        }
    }
}

impl Overhead {
    /// `p50 / p99 / max` of both paths in µs, for the log.
    pub fn text(&self) -> String {
        let q = |h: &hdrhistogram::Histogram<u64>| {
            if h.is_empty() {
                "no samples".to_string()
            } else {
                format!(
                    "p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs ({} samples)",
                    h.value_at_quantile(0.5) as f64 * 1e-3,
                    h.value_at_quantile(0.99) as f64 * 1e-3,
                    h.max() as f64 * 1e-3,
                    h.len()
                )
            }
        };
        format!(
            "bridge overhead: state {} (of which wake-up {}); command {} (of which wake-up {}, robot write {})",
            q(&self.state),
            q(&self.state_wake),
            q(&self.command),
            q(&self.command_wake),
            q(&self.command_write)
        )
    }
}

struct Ports {
    info_tx: Tx<JointInfo>,
    state_tx: Tx<JointState>,
    /// One publisher per configured F/T sensor, in `[[ft]]` order.
    ft_tx: Vec<Tx<FtMeasure>>,
    /// The IMU channel's one publisher, held even without a configured IMU (as the plant
    /// holds it), so that no other process can publish one the controller would follow;
    /// published only `with_imu`.
    imu_tx: Tx<ImuMeasure>,
    with_imu: bool,
    state_notify: Notify,
    /// The bridge's own timing, once per state (for `wbc-probe latency`).
    timing_tx: Tx<BridgeTiming>,
    torque_rx: Rx<TorqueCommand>,
    torque_wait: Wait,
    mode_server: ModeServer,
}

impl Ports {
    fn open(node: &IpcNode, names: &ChannelNames, cfg: &BridgeConfig) -> Result<Self, IpcError> {
        let mut ft_tx = Vec::with_capacity(cfg.ft.len());
        for i in 0..cfg.ft.len() {
            // Checked when the configuration was read.
            let Some(sensor) = cfg.ft_channel(i) else { continue };
            ft_tx.push(ft_measure(node, names, sensor)?.publisher()?);
        }
        Ok(Self {
            info_tx: joint_info(node, names)?.publisher()?,
            state_tx: joint_state(node, names)?.publisher()?,
            ft_tx,
            imu_tx: imu_measure(node, names)?.publisher()?,
            with_imu: cfg.imu.is_some(),
            state_notify: state_event(node, names)?.notifier()?,
            timing_tx: bridge_timing(node, names)?.publisher()?,
            torque_rx: torque_command(node, names)?.subscriber()?,
            torque_wait: torque_event(node, names)?.listener()?,
            mode_server: ModeServer::new(node, names)?,
        })
    }
}

/// A mode change asked of the boards and not confirmed yet.
struct ModeChange {
    request: PendingModeRequest,
    mode: ControlMode,
    started_ns: u64,
    /// Set when a position hold overtook the change (it is then refused).
    overtaken: Option<String>,
}

/// The bridge's state between polls. Joint arrays have `n` entries, allocated once.
struct Bridge {
    names: Vec<String>,
    n: usize,
    checksum: u64,
    effort: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// The mode in force, as confirmed by the boards (or forced to position by a hold).
    mode: ControlMode,
    /// Latched fault bits (watchdog, bad command, saturation); the sensor and limit bits
    /// are computed per state.
    fault: u32,
    q: Vec<f64>,
    dq: Vec<f64>,
    tau: Vec<f64>,
    joint_modes: Vec<JointMode>,
    /// The mode change in flight, answered once the boards confirm it.
    changing: Option<ModeChange>,
    tau_cmd: [f64; MAX_JOINTS],
    /// `seq` of the last state published (0 before the first).
    seq: u64,
    /// Which commands are fresh (`state_seq`, replacements), as at the plant.
    freshness: CommandFreshness,
    /// Since when a published state has gone unanswered by a valid command (`None`:
    /// every state published so far is answered, or torque mode was just entered). The
    /// watchdog counts from here, not from the last command: a robot whose state stream
    /// stalls gives the controller nothing to answer, and that is no dead controller
    /// (the boards' own timeouts cover a stalled robot).
    unanswered_since_ns: Option<u64>,
    /// When the latest state was published.
    last_publish_ns: u64,
    command_timeout_ns: u64,
    confirm_timeout: Duration,
    rejects: RejectCounters,
    summary: BridgeSummary,
    /// Since when the joint reads fail (`None`: they work).
    failing_since_ns: Option<u64>,
    /// The figures of the last command sent, carried by every `BridgeTiming`.
    timing: BridgeTiming,
}

impl Bridge {
    /// Position hold at the positions last read; the mode is position afterwards even if
    /// the boards did not take it (the fault bits and the log say why).
    fn hold<R: Robot>(&mut self, robot: &mut R, why: &str) {
        if let Err(e) = robot.hold(&self.q) {
            error!("position hold ({why}) failed: {e}");
        }
        self.mode = ControlMode::Position;
        if let Some(c) = self.changing.as_mut().filter(|c| c.mode != ControlMode::Position) {
            c.overtaken = Some(format!("overtaken by a position hold ({why})"));
        }
    }

    /// Whether every joint reports `mode`: `Ok(true)` yes, `Ok(false)` not yet, `Err`
    /// once the confirmation timeout has passed since `started_ns` (the joints that do
    /// not, with the mode they are in).
    fn confirmed<R: Robot>(
        &mut self,
        robot: &mut R,
        mode: ControlMode,
        started_ns: u64,
    ) -> Result<bool, String> {
        let read = robot.read_modes(&mut self.joint_modes);
        if read.is_ok() && self.joint_modes.iter().all(|m| m.is(mode)) {
            return Ok(true);
        }
        if monotonic_ns().saturating_sub(started_ns) < self.confirm_timeout.as_nanos() as u64 {
            return Ok(false);
        }
        Err(match read {
            Err(e) => format!("cannot read the control modes: {e}"),
            Ok(()) => {
                let off: Vec<String> = self
                    .names
                    .iter()
                    .zip(&self.joint_modes)
                    .filter(|(_, m)| !m.is(mode))
                    .map(|(j, m)| format!("{j} in {}", mode_text(*m)))
                    .collect();
                format!(
                    "not confirmed within {:?}: {}",
                    self.confirm_timeout,
                    off.join(", ")
                )
            }
        })
    }

    /// Asks the boards for `mode` (without waiting for them); `Err` is the answer to
    /// give at once.
    fn start_change<R: Robot>(&mut self, robot: &mut R, mode: ControlMode) -> Result<(), ModeResponse> {
        if mode == ControlMode::Torque && self.failing_since_ns.is_some() {
            self.summary.refused_modes += 1;
            warn!("refused torque mode: the joints cannot be read");
            return Err(ModeResponse::reject(
                self.mode,
                ModeRejectReason::FaultActive,
                self.fault | FAULT_SENSOR,
            ));
        }
        let asked = match mode {
            ControlMode::Torque => {
                // Bumpless: the boards start from the torques of the moment, which stay
                // until the first valid command.
                let tau = std::mem::take(&mut self.tau);
                let r = robot
                    .set_torques(&tau)
                    .and_then(|()| robot.set_mode(ControlMode::Torque))
                    .and_then(|()| robot.set_torques(&tau));
                self.tau = tau;
                r
            }
            ControlMode::Position => robot.hold(&self.q),
            ControlMode::Idle => robot.set_mode(ControlMode::Idle),
        };
        asked.map_err(|e| self.finish_change(robot, mode, Err(e.to_string())))
    }

    /// The answer to a mode change that the boards confirmed (`Ok`) or did not.
    fn finish_change<R: Robot>(
        &mut self,
        robot: &mut R,
        mode: ControlMode,
        result: Result<(), String>,
    ) -> ModeResponse {
        match result {
            Ok(()) => {
                self.mode = mode;
                if mode == ControlMode::Torque {
                    self.fault &= !(FAULT_WATCHDOG | FAULT_BAD_COMMAND | FAULT_TORQUE_SATURATED);
                    self.unanswered_since_ns = None;
                }
                info!("mode {mode}: confirmed by the boards");
                ModeResponse::accept(mode, self.fault)
            }
            Err(e) => {
                self.summary.refused_modes += 1;
                warn!("refused mode {mode}: {e}");
                if mode != ControlMode::Position {
                    // Whatever the boards did with the request, leave them holding.
                    self.hold(robot, "a mode change failed");
                }
                ModeResponse::reject(self.mode, ModeRejectReason::NotReady, self.fault)
            }
        }
    }

    /// Mode requests, one at a time and without blocking the loop: a request starts a
    /// change, later calls answer it once every board confirms it (or the confirmation
    /// timeout passes). States keep going out meanwhile — a controller that sees none
    /// for a few periods takes the robot for lost.
    fn serve_modes<R: Robot>(&mut self, robot: &mut R, server: &ModeServer) -> Result<(), IpcError> {
        if let Some(mut c) = self.changing.take() {
            let confirmed = match c.overtaken.take() {
                Some(why) => Err(why),
                None => self.confirmed(robot, c.mode, c.started_ns),
            };
            let result = match confirmed {
                Ok(false) => {
                    self.changing = Some(c);
                    return Ok(());
                }
                Ok(true) => Ok(()),
                Err(e) => Err(e),
            };
            let response = self.finish_change(robot, c.mode, result);
            c.request.answer(response)?;
        }
        let Some(request) = server.receive()? else {
            return Ok(());
        };
        match ControlMode::try_from(request.request().mode) {
            Err(_) => {
                self.summary.refused_modes += 1;
                warn!(
                    "refused mode request {}: not a control mode",
                    request.request().mode
                );
                request.answer(ModeResponse::reject(
                    self.mode,
                    ModeRejectReason::UnknownMode,
                    self.fault,
                ))
            }
            Ok(mode) => match self.start_change(robot, mode) {
                Err(response) => request.answer(response),
                Ok(()) => {
                    self.changing = Some(ModeChange {
                        request,
                        mode,
                        started_ns: monotonic_ns(),
                        overtaken: None,
                    });
                    Ok(())
                }
            },
        }
    }

    /// Takes every pending command; applies the newest valid one (torque mode only).
    fn drain_commands<R: Robot>(&mut self, robot: &mut R, rx: &Rx<TorqueCommand>) -> Result<(), IpcError> {
        let newest = self.seq;
        let mut fresh = false;
        let mut answered = 0;
        let mut sent_ns = 0;
        let mut bad = false;
        let taken_ns = monotonic_ns();
        rx.for_each(|cmd| {
            if cmd.state_seq > newest {
                self.rejects.record(Reject::FutureSeq {
                    newest,
                    got: cmd.state_seq,
                });
                return;
            }
            // As at the plant (wbc_ipc::CommandFreshness).
            if let Err(r) = self.freshness.take(cmd) {
                self.rejects.record(r);
                return;
            }
            if cmd.flags & TORQUE_VALID == 0 {
                // "No torque": the controller is not in charge; not a command.
                self.summary.no_torque_answers += 1;
                return;
            }
            match validate_torque_command(cmd, self.n, self.checksum, None) {
                Ok(()) => {
                    self.tau_cmd[..self.n].copy_from_slice(&cmd.tau[..self.n]);
                    fresh = true;
                    answered = cmd.state_seq;
                    sent_ns = cmd.header.stamp_ns;
                }
                Err(r) => {
                    self.rejects.record(r);
                    bad = true;
                }
            }
        })?;
        if bad && self.mode == ControlMode::Torque {
            self.summary.bad_commands += 1;
            self.fault |= FAULT_BAD_COMMAND;
            warn!(
                "malformed torque command ({}): position hold",
                self.rejects.last.map(|r| r.to_string()).unwrap_or_default()
            );
            self.hold(robot, "bad command");
            return Ok(());
        }
        if fresh {
            // Answering the latest state, every state is answered; an older one, the
            // latest is not (it counts from its publication, a little late for the
            // ones between: lenient by at most a period).
            self.unanswered_since_ns = if answered >= self.seq {
                None
            } else {
                Some(self.last_publish_ns)
            };
            if self.mode == ControlMode::Torque {
                let mut saturated = false;
                for i in 0..self.n {
                    let limit = self.effort[i];
                    let t = self.tau_cmd[i].clamp(-limit, limit);
                    saturated |= t != self.tau_cmd[i];
                    self.tau_cmd[i] = t;
                }
                if saturated {
                    self.fault |= FAULT_TORQUE_SATURATED;
                } else {
                    self.fault &= !FAULT_TORQUE_SATURATED;
                }
                let write_ns = monotonic_ns();
                match robot.set_torques(&self.tau_cmd[..self.n]) {
                    Ok(()) => {
                        self.summary.commands_applied += 1;
                        let done = monotonic_ns();
                        let o = &mut self.summary.overhead;
                        let _ = o.command.record(done.saturating_sub(sent_ns).max(1));
                        let _ = o.command_wake.record(taken_ns.saturating_sub(sent_ns).max(1));
                        let _ = o.command_write.record(done.saturating_sub(write_ns).max(1));
                        let t = &mut self.timing;
                        (t.command_state_seq, t.command_stamp_ns, t.command_sent_ns) =
                            (answered, sent_ns, done);
                    }
                    Err(e) => {
                        error!("cannot send the torques: {e}");
                        self.hold(robot, "torques not sent");
                    }
                }
            }
        }
        Ok(())
    }

    /// In torque mode, with no change in flight: every joint must still report torque
    /// mode. The boards can leave it on their own (their own timeout, a hardware fault,
    /// another YARP client's `setControlMode`); the bridge's own idea of the mode would
    /// then tell the controller `Torque` while its torques are ignored. A joint that left
    /// → every joint held, and the state says `Position` (the controller goes safe).
    fn watch_modes<R: Robot>(&mut self, robot: &mut R) {
        if self.mode != ControlMode::Torque || self.changing.is_some() {
            return;
        }
        if let Err(e) = robot.read_modes(&mut self.joint_modes) {
            // The joint reads' failure handling covers a board that stopped answering.
            warn!("cannot read the control modes: {e}");
            return;
        }
        if self.joint_modes.iter().all(|m| m.is(ControlMode::Torque)) {
            return;
        }
        let off: Vec<String> = self
            .names
            .iter()
            .zip(&self.joint_modes)
            .filter(|(_, m)| !m.is(ControlMode::Torque))
            .map(|(j, m)| format!("{j} in {}", mode_text(*m)))
            .collect();
        self.summary.torque_mode_lost += 1;
        error!(
            "the boards left torque mode on their own: {}; position hold on every joint",
            off.join(", ")
        );
        self.hold(robot, "the boards left torque mode");
    }

    fn watchdog<R: Robot>(&mut self, robot: &mut R, now_ns: u64) {
        let Some(since) = self.unanswered_since_ns else {
            return;
        };
        let waited = now_ns.saturating_sub(since);
        if self.mode == ControlMode::Torque && waited > self.command_timeout_ns {
            self.summary.watchdog_events += 1;
            self.fault |= FAULT_WATCHDOG;
            warn!(
                "watchdog: no valid torque command for {:.1} ms after a state was published, in torque mode: position hold",
                waited as f64 * 1e-6
            );
            self.hold(robot, "watchdog");
        }
    }
}

fn mode_text(m: JointMode) -> String {
    match m {
        JointMode::Idle => "idle".into(),
        JointMode::Position => "position".into(),
        JointMode::Torque => "torque".into(),
        #[cfg(wbc_yarp)]
        JointMode::Other(v) => format!("mode `{}`", crate::yarp::vocab_text(v)),
        #[cfg(not(wbc_yarp))]
        JointMode::Other(v) => format!("mode {v:#x}"),
    }
}

/// The messages of one state, filled in place.
struct Messages {
    ft: Vec<FtMeasure>,
    ft_ok: Vec<bool>,
    imu: ImuMeasure,
    imu_ok: bool,
    state: JointState,
    wrench: [f64; 6],
    imu_sample: ImuSample,
}

/// Runs the bridge until a stop signal or a lost robot. The joints are left in position
/// hold either way.
pub fn run<R: Robot>(
    robot: &mut R,
    lower: &[f64],
    upper: &[f64],
    cfg: &BridgeConfig,
    opts: &BridgeOptions,
) -> Result<BridgeSummary, BridgeError> {
    let names: Vec<String> = cfg.joint_names().iter().map(|s| s.to_string()).collect();
    let n = names.len();
    let effort: Vec<f64> = names.iter().map(|j| cfg.effort_limit(j)).collect();
    let mut info =
        JointInfo::new(&names, lower, upper, &effort).map_err(|e| BridgeError::JointInfo(e.to_string()))?;
    let node = create_node(&opts.node_name)?;
    let ports = Ports::open(&node, &opts.names, cfg)?;
    info.header = Header::now(1, 0);
    ports.info_tx.publish(&info)?;
    info!(
        "publishing {n} joints under {} (torques from {}), {} F/T sensor(s), {}",
        opts.names.robot(),
        opts.names.controller(),
        ports.ft_tx.len(),
        if ports.with_imu { "the IMU" } else { "no IMU" }
    );

    let t = &cfg.timing;
    let mut b = Bridge {
        checksum: info.names_checksum,
        names,
        n,
        effort,
        lower: lower.to_vec(),
        upper: upper.to_vec(),
        mode: ControlMode::Position,
        fault: 0,
        q: vec![0.0; n],
        dq: vec![0.0; n],
        tau: vec![0.0; n],
        joint_modes: vec![JointMode::Position; n],
        changing: None,
        tau_cmd: [0.0; MAX_JOINTS],
        seq: 0,
        freshness: CommandFreshness::default(),
        unanswered_since_ns: None,
        last_publish_ns: 0,
        command_timeout_ns: (t.command_timeout_s * 1e9) as u64,
        confirm_timeout: Duration::from_secs_f64(t.mode_confirm_timeout_s),
        rejects: RejectCounters::default(),
        summary: BridgeSummary::default(),
        failing_since_ns: None,
        timing: BridgeTiming::zeroed(),
    };
    let mut msgs = Messages {
        ft: vec![FtMeasure::zeroed(); ports.ft_tx.len()],
        ft_ok: vec![false; ports.ft_tx.len()],
        imu: ImuMeasure::zeroed(),
        imu_ok: false,
        state: JointState::zeroed(),
        wrench: [0.0; 6],
        imu_sample: ImuSample::default(),
    };

    // The robot starts as the plant does: position mode, holding where it stands.
    robot
        .read_joints(&mut b.q, &mut b.dq, &mut b.tau)
        .map_err(|e| BridgeError::RobotLost(format!("first read of the joints: {e}")))?;
    b.hold(robot, "start");

    let result = run_loop(robot, &mut b, &mut msgs, &ports, &mut info, cfg, opts);
    if let Err(e) = &result {
        // Said before the last hold: a call to a board that died may take long.
        error!("{e}; holding the joints that are left");
    }
    // Stopped or failed: the joints end in position mode (the boards hold them).
    b.hold(robot, "exit");
    b.summary.rejected_commands = b.rejects.total();
    result.map(|()| b.summary.clone())
}

fn run_loop<R: Robot>(
    robot: &mut R,
    b: &mut Bridge,
    msgs: &mut Messages,
    ports: &Ports,
    info: &mut JointInfo,
    cfg: &BridgeConfig,
    opts: &BridgeOptions,
) -> Result<(), BridgeError> {
    let t = &cfg.timing;
    let poll_ns = (t.poll_period_s * 1e9) as u64;
    let state_period_ns = (t.state_period_s * 1e9) as u64;
    let info_period_ns = (t.joint_info_period_s * 1e9) as u64;
    let lost_ns = (t.board_lost_timeout_s * 1e9) as u64;
    let spin_ns = (t.command_spin_s * 1e9) as u64;
    let mut last_stamp: Option<f64> = None;
    let mut next_unstamped_ns = monotonic_ns();
    let mut next_info_ns = monotonic_ns() + info_period_ns;
    let mut next_poll_ns = monotonic_ns();

    while !opts.stop.load(Ordering::SeqCst) {
        // 1. Joints.
        let read_ns = monotonic_ns();
        let robot_now = robot.now();
        let mut new_state = false;
        let mut joint_stamp_ns = read_ns;
        let read = robot.read_joints(&mut b.q, &mut b.dq, &mut b.tau);
        let read_done_ns = monotonic_ns();
        match read {
            Ok(stamp) => {
                if b.failing_since_ns.take().is_some() {
                    info!("joint reads work again");
                }
                joint_stamp_ns = monotonic_stamp(stamp, robot_now, read_ns);
                match stamp {
                    // A board stream with time stamps: a state per new sample.
                    Some(s) => {
                        new_state = last_stamp != Some(s);
                        last_stamp = Some(s);
                    }
                    None => {
                        if read_ns >= next_unstamped_ns {
                            new_state = true;
                            next_unstamped_ns =
                                next_unstamped_ns.max(read_ns - state_period_ns) + state_period_ns;
                        }
                    }
                }
            }
            Err(RobotError(e)) => {
                let since = *b.failing_since_ns.get_or_insert_with(|| {
                    error!("cannot read the joints: {e}");
                    read_ns
                });
                if b.mode != ControlMode::Position {
                    b.hold(robot, "joints unreadable");
                }
                if read_ns - since > lost_ns {
                    let board = robot.lost_board();
                    return Err(BridgeError::RobotLost(match board {
                        Some(board) => format!(
                            "control board {board} is gone (its ports left the name server); the joint reads failed for {:.2} s: {e}",
                            t.board_lost_timeout_s
                        ),
                        None => format!("the joint reads failed for {:.2} s: {e}", t.board_lost_timeout_s),
                    }));
                }
                // The controller keeps getting states, with FAULT_SENSOR, at the state period.
                if read_ns >= next_unstamped_ns {
                    new_state = true;
                    next_unstamped_ns = read_ns + state_period_ns;
                }
            }
        }

        // 2–4. Modes (requested, and kept: see `watch_modes`), commands, watchdog.
        b.serve_modes(robot, &ports.mode_server)?;
        if new_state {
            b.watch_modes(robot);
        }
        b.drain_commands(robot, &ports.torque_rx)?;
        b.watchdog(robot, monotonic_ns());

        // 5. Publish.
        if new_state {
            b.seq += 1;
            publish_state(robot, b, msgs, ports, joint_stamp_ns)?;
            b.summary.states += 1;
            b.last_publish_ns = monotonic_ns();
            // The mode and command steps in between are the bridge's too: a command
            // applied here delays the state as much.
            let arrival = robot.joints_arrival_ns();
            let o = &mut b.summary.overhead;
            let _ = o.state.record(
                b.last_publish_ns
                    .saturating_sub(arrival.unwrap_or(read_done_ns))
                    .max(1),
            );
            if let Some(a) = arrival {
                let _ = o.state_wake.record(read_ns.saturating_sub(a).max(1));
            }
            b.unanswered_since_ns.get_or_insert(b.last_publish_ns);
            // After the state's event: a reader woken by it is not kept waiting by this.
            let t = &mut b.timing;
            t.header = Header::now(b.seq, 0);
            t.sample_arrival_ns = arrival.unwrap_or(0);
            t.state_published_ns = b.last_publish_ns;
            ports.timing_tx.publish(t)?;
            // The command answering this state comes within a few hundred µs (the
            // controller's wake-up and tick): spin for it rather than sleep through
            // the kernel (see `LoopConfig::command_spin_s`).
            if spin_ns > 0 && b.mode == ControlMode::Torque {
                let until = b.last_publish_ns + spin_ns;
                while b.unanswered_since_ns.is_some() && monotonic_ns() < until {
                    b.drain_commands(robot, &ports.torque_rx)?;
                    std::hint::spin_loop();
                }
            }
        }
        let now = monotonic_ns();
        if now >= next_info_ns {
            info.header = Header::now(info.header.seq + 1, 0);
            ports.info_tx.publish(info)?;
            next_info_ns = now + info_period_ns;
        } else {
            // Hands the joint description to late subscribers (history is delivered on
            // the publisher's side).
            ports.info_tx.update_connections()?;
        }

        // 6. Wait for the next poll; a command that arrives meanwhile is applied at once.
        next_poll_ns += poll_ns;
        let now = monotonic_ns();
        if now > next_poll_ns + 50 * poll_ns {
            // A stall (suspended process): restart the schedule rather than burst.
            next_poll_ns = now;
        }
        // A joint sample that arrives meanwhile (the robot's wake descriptor) ends the
        // wait at once: the state goes out without waiting for the poll.
        let wake = robot.wake_fd();
        loop {
            let now = monotonic_ns();
            if now >= next_poll_ns || opts.stop.load(Ordering::SeqCst) {
                break;
            }
            match ports
                .torque_wait
                .wait_timeout_or(wake, Duration::from_nanos(next_poll_ns - now))
            {
                Ok(true) => b.drain_commands(robot, &ports.torque_rx)?,
                Ok(false) | Err(IpcError::Interrupted { .. }) => {}
                Err(e) => return Err(e.into()),
            }
            if robot.take_wake() {
                break;
            }
        }
    }
    info!("stop requested");
    Ok(())
}

/// F/T and IMU samples, then the state, then the event: a reader woken by the event
/// finds everything of the state. A sensor that cannot be read is not published (its
/// channel misses this `seq`) and sets `FAULT_SENSOR` in the state.
fn publish_state<R: Robot>(
    robot: &mut R,
    b: &mut Bridge,
    msgs: &mut Messages,
    ports: &Ports,
    joint_stamp_ns: u64,
) -> Result<(), IpcError> {
    let mut fault = b.fault;
    if b.failing_since_ns.is_some() {
        fault |= FAULT_SENSOR;
    }
    for k in 0..msgs.ft.len() {
        let mono = monotonic_ns();
        let robot_now = robot.now();
        match robot.read_ft(k, &mut msgs.wrench) {
            Ok(stamp) => {
                let m = &mut msgs.ft[k];
                m.header = Header::new(b.seq, monotonic_stamp(stamp, robot_now, mono), 0);
                m.wrench = msgs.wrench;
                let finite = m.wrench.iter().all(|v| v.is_finite());
                if finite && !msgs.ft_ok[k] {
                    info!("F/T sensor {k}: measures arrive");
                }
                msgs.ft_ok[k] = finite;
            }
            Err(e) => {
                if msgs.ft_ok[k] {
                    warn!("F/T sensor {k}: {e}");
                }
                msgs.ft_ok[k] = false;
            }
        }
        if !msgs.ft_ok[k] {
            fault |= FAULT_SENSOR;
        }
    }
    if ports.with_imu {
        let mono = monotonic_ns();
        let robot_now = robot.now();
        match robot.read_imu(&mut msgs.imu_sample) {
            Ok(stamp) => {
                let s = &msgs.imu_sample;
                msgs.imu.header = Header::new(b.seq, monotonic_stamp(stamp, robot_now, mono), 0);
                msgs.imu.orientation_xyzw = s.orientation_xyzw;
                msgs.imu.angular_velocity = s.angular_velocity;
                msgs.imu.linear_acceleration = s.linear_acceleration;
                if !msgs.imu_ok {
                    info!("IMU: measures arrive");
                }
                msgs.imu_ok = true;
            }
            Err(e) => {
                if msgs.imu_ok {
                    warn!("IMU: {e}");
                }
                msgs.imu_ok = false;
                fault |= FAULT_SENSOR;
            }
        }
    }
    let n = b.n;
    if (0..n).any(|i| b.q[i] <= b.lower[i] || b.q[i] >= b.upper[i]) {
        fault |= FAULT_POSITION_LIMIT;
    }
    let s = &mut msgs.state;
    s.header = Header::new(b.seq, joint_stamp_ns, 0);
    s.n = n as u32;
    s.mode = b.mode as u32;
    s.fault = fault;
    s.names_checksum = b.checksum;
    s.position[..n].copy_from_slice(&b.q);
    s.velocity[..n].copy_from_slice(&b.dq);
    s.torque[..n].copy_from_slice(&b.tau);

    for ((tx, m), ok) in ports.ft_tx.iter().zip(&msgs.ft).zip(&msgs.ft_ok) {
        if *ok {
            tx.publish(m)?;
        }
    }
    if ports.with_imu && msgs.imu_ok {
        ports.imu_tx.publish(&msgs.imu)?;
    }
    ports.state_tx.publish(&msgs.state)?;
    ports.state_notify.notify()?;
    Ok(())
}
