//! The daemon's supervisor and its tick.
//!
//! [`Daemon`] owns the channels, the state machine and the control law. One call of
//! [`Daemon::tick`] reads whatever the robot published since the last one, runs the
//! supervisor (and the law when it commands torques), answers and publishes telemetry.
//! The loops of [`crate::run`] only decide *when* to call it, which is what lets the tests
//! drive the real tick over real channels, one step at a time.
//!
//! States (`wbc_ipc::ControllerState`), every transition logged with its reason:
//!
//! * **Waiting**: no joint description or no valid state yet.
//! * **Checking**: the joints are mapped by name (a controlled joint the robot does not
//!   advertise is fatal), the reduced model is locked where the robot stands, and every
//!   state is checked (limits, speeds, robot faults, a dry run of the law, the feet carry
//!   the robot's weight). After `checking_s` of uninterrupted passes torque mode is
//!   requested; the answer is awaited without blocking the loop.
//! * **Blending**: torque mode granted; the law blends from the measured torques into its
//!   own over `control.blend_s`.
//! * **Balancing**: fully the law's torques.
//! * **Safe**: position hold requested, no valid torque published any more (in lock-step
//!   the states are still answered, with "no torque"). Left only by a restart.

use std::sync::atomic::Ordering;
use std::sync::Arc;

use tracing::{error, info, warn};
use wbc_control::{ControlFault, Controller, ImuSample, Inputs};
use wbc_dynamics::Model;
use wbc_ipc::{
    create_node, joint_info, joint_state, monotonic_ns, state_event, telemetry, torque_command, torque_event,
    validate_ft, validate_imu, validate_joint_state, ChannelNames, ControlMode, ControllerState, FtInputs,
    FtSensor, Header, ImuInputs, IpcError, IpcNode, JointInfo, JointState, ModeRejectReason, Notify, Reject,
    RejectCounters, Rx, Telemetry, TorqueCommand, Tx, Wait, FAULT_BAD_COMMAND, FAULT_FELL, FAULT_SENSOR,
    FAULT_WATCHDOG, MAX_JOINTS, TORQUE_VALID,
};

use crate::config::{ControllerConfig, LoopMode};
use crate::mode::{ModePoll, ModeRequester};
use crate::systemd::LoopHealth;

/// Robot fault bits that end torque control. `FAULT_POSITION_LIMIT` is left to the
/// controller's own limit check (with its margin), `FAULT_TORQUE_SATURATED` only means
/// the robot clipped a torque.
pub const FATAL_ROBOT_FAULTS: u32 = FAULT_WATCHDOG | FAULT_BAD_COMMAND | FAULT_FELL | FAULT_SENSOR;

/// Why the controller went safe; the code is published in `Telemetry::fault`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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

impl SafeReason {
    /// Whether this is a fault (as opposed to an ordered stop).
    pub fn is_fault(self) -> bool {
        !matches!(self, SafeReason::Shutdown | SafeReason::DurationElapsed)
    }

    /// Text of a `Telemetry::fault` code.
    pub fn describe_code(code: u32) -> &'static str {
        match code {
            0 => "none",
            1 => "stale inputs",
            2 => "rejected inputs",
            3 => "joint limits",
            4 => "control fault",
            5 => "deadline misses",
            6 => "robot fault",
            7 => "robot left torque mode",
            8 => "torque mode refused",
            9 => "joint description changed",
            10 => "shutdown",
            11 => "duration elapsed",
            _ => "unknown",
        }
    }
}

/// How a tick was started.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wake {
    /// `CLOCK_MONOTONIC` ns at wake-up.
    pub wake_ns: u64,
    /// Periodic loop: the scheduled wake time (the deadline's start). `None` when woken by
    /// a state event: the deadline then runs from the state's stamp.
    pub scheduled_ns: Option<u64>,
    /// Lock-step: the wait for a state timed out (`loop.lockstep_timeout_s`).
    pub timed_out: bool,
}

impl Wake {
    /// A wake-up at `now` for a tick started by a state event (or a test).
    pub fn event(now_ns: u64) -> Self {
        Self {
            wake_ns: now_ns,
            scheduled_ns: None,
            timed_out: false,
        }
    }
}

/// Errors that end the daemon.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error(
        "the robot does not advertise the controlled joint(s) [{}]; it advertises [{}]: \
         fix model.controlled_joints or the robot's joint set",
        missing.join(", "),
        advertised.join(", ")
    )]
    JointMismatch {
        missing: Vec<String>,
        advertised: Vec<String>,
    },
    #[error("the robot's joint description is unusable: {0}")]
    JointInfo(String),
    #[error("cannot build the controller: {0}")]
    Setup(String),
}

/// A joint outside its safe range.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Violation {
    Position {
        joint: usize,
        value: f64,
        lower: f64,
        upper: f64,
    },
    Velocity {
        joint: usize,
        value: f64,
        max: f64,
    },
}

/// Why a checking tick did not pass.
#[derive(Debug, Clone, Copy, PartialEq)]
enum CheckFailure {
    RobotFault(u32),
    RobotInTorqueMode,
    Limit(Violation),
    Law(ControlFault),
    Weight { total: f64, expected: f64 },
    FootLoad { foot: usize, force: f64, min: f64 },
    Rejected,
    Deadlines(u32),
}

impl CheckFailure {
    fn same_kind(&self, other: &CheckFailure) -> bool {
        std::mem::discriminant(self) == std::mem::discriminant(other)
    }
}

/// Which clock stamps the law's time input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum TimeBase {
    /// The simulator's time (`sim_time_ns` ≠ 0): deterministic in lock-step.
    Simulated,
    /// The state's `CLOCK_MONOTONIC` stamp (real robot).
    Stamp,
}

/// Sliding count of missed deadlines over the last `len` ticks (allocated once).
#[derive(Debug)]
struct DeadlineWindow {
    missed: Vec<bool>,
    next: usize,
    count: u32,
}

impl DeadlineWindow {
    fn new(len: usize) -> Self {
        Self {
            missed: vec![false; len.max(1)],
            next: 0,
            count: 0,
        }
    }

    fn record(&mut self, missed: bool) {
        if self.missed[self.next] {
            self.count -= 1;
        }
        self.missed[self.next] = missed;
        if missed {
            self.count += 1;
        }
        self.next = (self.next + 1) % self.missed.len();
    }
}

/// The channels of the daemon.
struct Ports {
    info_rx: Rx<JointInfo>,
    state_rx: Rx<JointState>,
    state_wait: Wait,
    ft: FtInputs,
    /// The head IMU, optional: a robot without one never publishes on it.
    imu: ImuInputs,
    torque_tx: Tx<TorqueCommand>,
    torque_notify: Notify,
    tele_tx: Tx<Telemetry>,
    modes: ModeRequester,
    // Dropped last: the ports above belong to it.
    _node: IpcNode,
}

/// What the controller was built for at checking: the mapping and the joint limits.
struct Robot {
    /// Advertised index of each controlled joint.
    adv_index: Vec<usize>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    weight: f64,
}

/// The daemon: channels, supervisor, law.
pub struct Daemon {
    cfg: ControllerConfig,
    mode: LoopMode,
    period_ns: u64,
    full_model: Model,
    names: ChannelNames,
    ports: Ports,
    health: Arc<LoopHealth>,

    info: JointInfo,
    info_scratch: JointInfo,
    info_known: bool,
    robot: Option<Robot>,
    ctrl: Option<Controller>,

    state: JointState,
    s: Vec<f64>,
    ds: Vec<f64>,
    tau_meas: Vec<f64>,
    ft_feet: [[f64; 6]; 2],
    /// The IMU sample of the state being served, if the robot sent a valid one.
    imu_sample: Option<ImuSample>,
    last_imu_seq: Option<u64>,
    cmd: TorqueCommand,
    tele: Telemetry,
    /// The contact plan's last phase and events, for its log lines.
    plan_log: crate::telemetry::PlanLog,

    phase: ControllerState,
    safe_reason: Option<SafeReason>,
    faulted: bool,
    time_base: TimeBase,
    check_since: Option<f64>,
    check_failure: Option<CheckFailure>,
    torque_granted: Option<u64>,
    torque_since_stamp: u64,

    last_state_seq: Option<u64>,
    last_answered_seq: Option<u64>,
    last_ft_seq: [Option<u64>; 2],
    rejects: RejectCounters,
    ft_missing: u64,
    consecutive_rejects: u32,
    no_state_ticks: u64,
    /// While the robot advertises its joints but has published no state yet: since when
    /// (monotonic ns) and when to warn next.
    silent_robot: Option<(u64, u64)>,
    stale_ticks: u64,
    ticks: u64,
    deadline_misses: u64,
    window: DeadlineWindow,
    last_wake_ns: u64,
    cmd_seq: u64,
    first_state_time: Option<f64>,
    last_state_time: f64,
}

/// Interval of the warning that the robot publishes no state, ns.
const SILENT_ROBOT_WARN_NS: u64 = 5_000_000_000;

fn phase_name(s: ControllerState) -> &'static str {
    match s {
        ControllerState::Waiting => "waiting",
        ControllerState::Checking => "checking",
        ControllerState::Blending => "blending",
        ControllerState::Balancing => "balancing",
        ControllerState::Safe => "safe",
    }
}

fn mode_name(m: u32) -> &'static str {
    match ControlMode::try_from(m) {
        Ok(ControlMode::Idle) => "idle",
        Ok(ControlMode::Position) => "position",
        Ok(ControlMode::Torque) => "torque",
        Err(_) => "invalid",
    }
}

fn reject_reason_text(code: u32) -> &'static str {
    match ModeRejectReason::try_from(code) {
        Ok(ModeRejectReason::None) => "no reason given",
        Ok(ModeRejectReason::UnknownMode) => "unknown mode",
        Ok(ModeRejectReason::FaultActive) => "a fault is active",
        Ok(ModeRejectReason::NotReady) => "not ready",
        Ok(ModeRejectReason::NotAllowed) => "transition not allowed",
        Err(_) => "unrecognised reason",
    }
}

/// Builds the reduced model locked at `full_positions` and the law on it.
fn build_controller(
    cfg: &ControllerConfig,
    full: &Model,
    full_positions: &[f64],
) -> Result<Controller, DaemonError> {
    let reduced = full
        .reduced(&cfg.model.controlled_joints, full_positions)
        .map_err(|e| DaemonError::Setup(e.to_string()))?;
    Controller::new(reduced, cfg.control.clone()).map_err(|e| DaemonError::Setup(e.to_string()))
}

/// Lock position of a model joint that is neither controlled nor reported by the robot.
fn default_lock(cfg: &ControllerConfig, full: &Model, joint: usize) -> f64 {
    let name = &full.joint_names()[joint];
    let l = full.joint_limits(joint);
    cfg.model
        .locked_positions
        .get(name)
        .copied()
        .unwrap_or_else(|| 0.0f64.clamp(l.lower, l.upper))
}

/// Checks that the law can be built on `model` for `cfg` (frames, joint count, limits),
/// with the uncontrolled joints at their default lock positions. Used before touching the
/// robot and by `--check-config`.
pub fn check_controller(cfg: &ControllerConfig, model: &Model) -> Result<Controller, DaemonError> {
    let q: Vec<f64> = (0..model.njoints())
        .map(|j| default_lock(cfg, model, j))
        .collect();
    build_controller(cfg, model, &q)
}

impl Daemon {
    /// Opens every channel (the torque publisher is exclusive: a second controller on the
    /// same prefix fails here) and checks that the law can be built on `model`.
    pub fn new(
        cfg: ControllerConfig,
        model: Model,
        mode: LoopMode,
        names: ChannelNames,
        health: Arc<LoopHealth>,
    ) -> Result<Self, DaemonError> {
        check_controller(&cfg, &model)?;
        let node = create_node("wbc-controller")?;
        let ports = Ports {
            torque_tx: torque_command(&node, &names)?.publisher()?,
            torque_notify: torque_event(&node, &names)?.notifier()?,
            tele_tx: telemetry(&node, &names)?.publisher()?,
            info_rx: joint_info(&node, &names)?.subscriber()?,
            state_rx: joint_state(&node, &names)?.subscriber()?,
            state_wait: state_event(&node, &names)?.listener()?,
            ft: FtInputs::new(&node, &names)?,
            imu: ImuInputs::new(&node, &names)?,
            modes: ModeRequester::new(&node, &names)?,
            _node: node,
        };
        let period_ns = cfg.period_ns();
        let window_ticks = (cfg.loop_.deadline_window_s * cfg.loop_.rate_hz).round() as usize;
        let n = cfg.model.controlled_joints.len();
        Ok(Self {
            mode,
            period_ns,
            full_model: model,
            names,
            ports,
            health,
            info: JointInfo::zeroed(),
            info_scratch: JointInfo::zeroed(),
            info_known: false,
            robot: None,
            ctrl: None,
            state: JointState::zeroed(),
            s: vec![0.0; n],
            ds: vec![0.0; n],
            tau_meas: vec![0.0; n],
            ft_feet: [[0.0; 6]; 2],
            imu_sample: None,
            last_imu_seq: None,
            cmd: TorqueCommand::zeroed(),
            tele: Telemetry::zeroed(),
            plan_log: Default::default(),
            phase: ControllerState::Waiting,
            safe_reason: None,
            faulted: false,
            time_base: TimeBase::Stamp,
            check_since: None,
            check_failure: None,
            torque_granted: None,
            torque_since_stamp: 0,
            last_state_seq: None,
            last_answered_seq: None,
            last_ft_seq: [None; 2],
            rejects: RejectCounters::default(),
            ft_missing: 0,
            consecutive_rejects: 0,
            no_state_ticks: 0,
            silent_robot: None,
            stale_ticks: 0,
            ticks: 0,
            deadline_misses: 0,
            window: DeadlineWindow::new(window_ticks),
            last_wake_ns: 0,
            cmd_seq: 0,
            first_state_time: None,
            last_state_time: 0.0,
            cfg,
        })
    }

    /// The supervisor state.
    pub fn state(&self) -> ControllerState {
        self.phase
    }

    /// Why the controller is safe, if it is.
    pub fn safe_reason(&self) -> Option<SafeReason> {
        self.safe_reason
    }

    /// Whether it went safe because of a fault (not an ordered stop).
    pub fn faulted(&self) -> bool {
        self.faulted
    }

    /// The loop mode the daemon answers for.
    pub fn loop_mode(&self) -> LoopMode {
        self.mode
    }

    /// The loop period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    pub fn names(&self) -> &ChannelNames {
        &self.names
    }

    /// The listener of the robot's state event (the event and lock-step loops block on it).
    pub fn state_wait(&self) -> &Wait {
        &self.ports.state_wait
    }

    /// Counted rejections of robot messages (states, F/T).
    pub fn rejects(&self) -> &RejectCounters {
        &self.rejects
    }

    /// States dropped because their F/T samples were missing.
    pub fn ft_missing(&self) -> u64 {
        self.ft_missing
    }

    pub fn deadline_misses(&self) -> u64 {
        self.deadline_misses
    }

    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The law, once built (checking onwards).
    pub fn controller(&self) -> Option<&Controller> {
        self.ctrl.as_ref()
    }

    /// The last telemetry message published.
    pub fn last_telemetry(&self) -> &Telemetry {
        &self.tele
    }

    /// Robot time since the first accepted state, s.
    pub fn robot_elapsed_s(&self) -> Option<f64> {
        self.first_state_time.map(|t0| self.last_state_time - t0)
    }

    /// True once safe with no mode request left in flight: the daemon may exit.
    pub fn finished(&self) -> bool {
        self.phase == ControllerState::Safe && self.ports.modes.pending().is_none()
    }

    /// An ordered stop (signal, duration): go safe, ask for position hold. Keep ticking
    /// until [`Daemon::finished`].
    pub fn request_stop(&mut self, reason: SafeReason) {
        let detail = match reason {
            SafeReason::Shutdown => "stop requested by a signal",
            _ => "the requested run duration elapsed",
        };
        self.go_safe(reason, detail.to_string());
    }

    /// Last resort on a fatal error: ask for position hold, wait up to the mode timeout.
    pub fn emergency_position_hold(&mut self) {
        if self
            .ports
            .modes
            .send(ControlMode::Position, monotonic_ns())
            .is_err()
        {
            return;
        }
        let timeout = self.mode_timeout_ns();
        loop {
            match self.ports.modes.poll(monotonic_ns(), timeout) {
                Ok(ModePoll::Waiting) => std::thread::sleep(std::time::Duration::from_micros(200)),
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

    fn mode_timeout_ns(&self) -> u64 {
        (self.cfg.loop_.mode_timeout_s * 1e9) as u64
    }

    fn set_phase(&mut self, next: ControllerState, reason: &str) {
        info!("{} → {}: {reason}", phase_name(self.phase), phase_name(next));
        self.phase = next;
        self.health.state.store(next as u32, Ordering::Relaxed);
    }

    fn go_safe(&mut self, reason: SafeReason, detail: String) {
        if self.phase == ControllerState::Safe {
            return;
        }
        let from = phase_name(self.phase);
        if reason.is_fault() {
            error!(
                "{from} → safe ({}): {detail}; {}, {} deadline misses",
                SafeReason::describe_code(reason as u32),
                self.rejects,
                self.deadline_misses
            );
            self.faulted = true;
        } else {
            info!("{from} → safe: {detail}");
        }
        self.phase = ControllerState::Safe;
        self.safe_reason = Some(reason);
        self.health
            .state
            .store(ControllerState::Safe as u32, Ordering::Relaxed);
        self.health.safe_reason.store(reason as u32, Ordering::Relaxed);
        self.torque_granted = None;
        match self.ports.modes.send(ControlMode::Position, monotonic_ns()) {
            Ok(()) => info!("asked the robot for position hold"),
            Err(IpcError::NoServer { .. }) => {
                warn!(
                    "no robot serves {}: cannot ask it for position hold",
                    self.names.robot()
                )
            }
            Err(e) => warn!("cannot ask the robot for position hold: {e}"),
        }
    }

    fn state_time(&self) -> f64 {
        let ns = match self.time_base {
            TimeBase::Simulated => self.state.header.sim_time_ns,
            TimeBase::Stamp => self.state.header.stamp_ns,
        };
        ns as f64 * 1e-9
    }

    /// One tick: read, supervise, compute, answer, publish telemetry.
    ///
    /// In steady state (blending, balancing) this allocates nothing but iceoryx2's one
    /// allocation per publish: two per tick (torque command, telemetry).
    pub fn tick(&mut self, wake: Wake) -> Result<(), DaemonError> {
        self.ticks += 1;
        let period_ns = if self.last_wake_ns > 0 {
            wake.wake_ns.saturating_sub(self.last_wake_ns)
        } else {
            0
        };
        self.last_wake_ns = wake.wake_ns;

        self.poll_joint_info()?;
        let drained = self.ports.state_rx.latest_into(&mut self.state)?;
        // After the state: the robot publishes a tick's F/T samples before its state, so
        // every sample of the state just read is in the queue by now.
        self.ports.ft.poll()?;
        self.ports.imu.poll()?;
        let compute_start = monotonic_ns();
        self.poll_mode(compute_start)?;

        let mut answer = false;
        let mut command = false;
        if drained == 0 {
            self.on_no_state(wake.timed_out);
        } else {
            self.no_state_ticks = 0;
            match self.accept_state() {
                Ok(()) => {
                    answer = true;
                    command = self.on_state()?;
                }
                Err(answerable) => {
                    answer = answerable;
                    self.on_reject();
                }
            }
        }
        let compute_end = monotonic_ns();

        let deadline_start = wake.scheduled_ns.or(if drained > 0 {
            Some(self.state.header.stamp_ns)
        } else {
            None
        });
        let late_wake = wake
            .scheduled_ns
            .is_some_and(|s| wake.wake_ns > s.saturating_add(self.period_ns));
        let overrun = deadline_start.is_some_and(|s| compute_end > s.saturating_add(self.period_ns));
        // A skipped state in the event loop means a tick came too late for it.
        let skipped = self.mode == LoopMode::Event && drained > 1;
        let missed = late_wake || overrun || skipped;
        self.window.record(missed);
        if missed {
            self.deadline_misses += 1;
        }
        if command
            && self.mode != LoopMode::Lockstep
            && self.window.count > self.cfg.loop_.max_deadline_misses
        {
            let detail = format!(
                "{} deadlines missed within the last {} s (more than loop.max_deadline_misses = {})",
                self.window.count, self.cfg.loop_.deadline_window_s, self.cfg.loop_.max_deadline_misses
            );
            self.go_safe(SafeReason::DeadlineMisses, detail);
            command = false;
        }

        let mut torque_publish_ns = 0;
        let unanswered = self.last_answered_seq.is_none_or(|s| self.state.header.seq > s);
        if command || (answer && self.mode == LoopMode::Lockstep && unanswered) {
            self.publish_command(command)?;
            torque_publish_ns = monotonic_ns();
        }
        self.publish_telemetry(
            wake.wake_ns,
            period_ns,
            compute_start,
            compute_end,
            torque_publish_ns,
            command,
        )?;
        self.health.ticks.store(self.ticks, Ordering::Relaxed);
        Ok(())
    }

    /// Picks up a (re)published joint description.
    fn poll_joint_info(&mut self) -> Result<(), DaemonError> {
        if self.ports.info_rx.latest_into(&mut self.info_scratch)? == 0 {
            return Ok(());
        }
        if !self.info_known {
            if self.info_scratch.computed_checksum() != self.info_scratch.names_checksum {
                return Err(DaemonError::JointInfo(
                    "its names_checksum does not match its names".into(),
                ));
            }
            self.info = self.info_scratch;
            self.info_known = true;
            info!(
                "the robot advertises {} joints (names checksum {:#018x})",
                self.info.len(),
                self.info.names_checksum
            );
            return Ok(());
        }
        if self.info_scratch.names_checksum == self.info.names_checksum {
            return Ok(());
        }
        match self.phase {
            ControllerState::Blending | ControllerState::Balancing => self.go_safe(
                SafeReason::JointInfoChanged,
                "the robot advertised another joint set while controlled (restarted?)".into(),
            ),
            ControllerState::Checking => {
                self.info = self.info_scratch;
                self.restart_waiting("the robot advertised another joint set during the checks");
            }
            ControllerState::Waiting => self.info = self.info_scratch,
            ControllerState::Safe => {}
        }
        Ok(())
    }

    fn restart_waiting(&mut self, reason: &str) {
        self.robot = None;
        self.ctrl = None;
        self.check_since = None;
        self.check_failure = None;
        self.last_state_seq = None;
        self.last_answered_seq = None;
        self.last_ft_seq = [None; 2];
        self.last_imu_seq = None;
        self.set_phase(ControllerState::Waiting, reason);
    }

    fn poll_mode(&mut self, now: u64) -> Result<(), DaemonError> {
        match self.ports.modes.poll(now, self.mode_timeout_ns())? {
            ModePoll::Idle | ModePoll::Waiting => {}
            ModePoll::Answered(ControlMode::Torque, r) => {
                if !r.is_accepted() {
                    let detail = format!(
                        "the robot refused torque mode ({}; its mode is {}, faults {:#x})",
                        reject_reason_text(r.reason),
                        mode_name(r.mode),
                        r.fault
                    );
                    self.go_safe(SafeReason::TorqueModeRefused, detail);
                } else if self.phase == ControllerState::Checking {
                    self.torque_granted = Some(r.header.stamp_ns);
                }
            }
            ModePoll::Answered(mode, r) => {
                if r.is_accepted() {
                    info!("the robot confirmed {} mode", mode_name(mode as u32));
                } else {
                    warn!(
                        "the robot refused {} mode: {} (its mode is {})",
                        mode_name(mode as u32),
                        reject_reason_text(r.reason),
                        mode_name(r.mode)
                    );
                }
            }
            ModePoll::TimedOut(ControlMode::Torque) | ModePoll::ServerGone(ControlMode::Torque) => {
                let detail = format!(
                    "the robot did not answer the torque-mode request within loop.mode_timeout_s = {} s",
                    self.cfg.loop_.mode_timeout_s
                );
                self.go_safe(SafeReason::TorqueModeRefused, detail);
            }
            ModePoll::TimedOut(mode) | ModePoll::ServerGone(mode) => warn!(
                "the robot did not answer the {} mode request within {} s",
                mode_name(mode as u32),
                self.cfg.loop_.mode_timeout_s
            ),
        }
        Ok(())
    }

    fn on_no_state(&mut self, timed_out: bool) {
        self.stale_ticks += 1;
        self.no_state_ticks += 1;
        if self.last_state_seq.is_none() {
            self.warn_silent_robot();
            return;
        }
        let stale = match self.mode {
            LoopMode::Lockstep => timed_out,
            _ => self.no_state_ticks > u64::from(self.cfg.loop_.stale_periods),
        };
        if !stale {
            return;
        }
        match self.phase {
            ControllerState::Checking => {
                self.restart_waiting("the robot stopped publishing states during the checks")
            }
            ControllerState::Blending | ControllerState::Balancing => {
                let detail = match self.mode {
                    LoopMode::Lockstep => format!(
                        "no state for loop.lockstep_timeout_s = {} s",
                        self.cfg.loop_.lockstep_timeout_s
                    ),
                    _ => format!(
                        "no new state for {} periods (loop.stale_periods = {})",
                        self.no_state_ticks, self.cfg.loop_.stale_periods
                    ),
                };
                self.go_safe(SafeReason::StaleInputs, detail);
            }
            ControllerState::Waiting | ControllerState::Safe => {}
        }
    }

    /// A driver that never hears from its device says so: while the robot advertises its
    /// joints but publishes no state, a warning every [`SILENT_ROBOT_WARN_NS`].
    fn warn_silent_robot(&mut self) {
        if !self.info_known {
            return;
        }
        let now = monotonic_ns();
        let (since, next) = *self
            .silent_robot
            .get_or_insert((now, now.saturating_add(SILENT_ROBOT_WARN_NS)));
        if now >= next {
            warn!(
                "the robot advertises {} joints but has published no state on {} for {:.0} s: is it stuck \
                 or paused?",
                self.info.len(),
                self.names.service_name(wbc_ipc::Channel::JointState),
                (now - since) as f64 * 1e-9
            );
            self.silent_robot = Some((since, now.saturating_add(SILENT_ROBOT_WARN_NS)));
        }
    }

    /// Validates the state just read and fetches its F/T samples. `Err(answerable)`: a
    /// rejection; `answerable` tells whether lock-step should still answer it (it is not
    /// an old state).
    ///
    /// A state that is incomplete here (joint description or F/T samples not arrived yet)
    /// is left unanswered while nothing has been answered: a lock-step robot republishes
    /// its first state until it is answered, so the controller starts from that state, F/T
    /// included, whatever the order in which its subscribers connected. Answering it
    /// instead would let the robot step and start the law one tick later in some runs.
    fn accept_state(&mut self) -> Result<(), bool> {
        let started = self.last_answered_seq.is_some();
        if !self.info_known {
            // Cannot be checked yet; not counted, the robot just came up.
            return Err(started);
        }
        let n = self.info.len();
        if let Err(r) = self.rejects.check(validate_joint_state(
            &self.state,
            n,
            self.info.names_checksum,
            self.last_state_seq,
        )) {
            return Err(!matches!(r, Reject::StaleSeq { .. }));
        }
        let seq = self.state.header.seq;
        for (k, sensor) in [FtSensor::LeftFoot, FtSensor::RightFoot].into_iter().enumerate() {
            let Some(m) = self.ports.ft.get(sensor, seq) else {
                self.ft_missing += 1;
                return Err(started);
            };
            if self.rejects.check(validate_ft(m, self.last_ft_seq[k])).is_err() {
                return Err(true);
            }
            self.ft_feet[k] = m.wrench;
        }
        self.last_ft_seq = [Some(seq); 2];
        self.accept_imu(seq);
        self.last_state_seq = Some(seq);
        self.consecutive_rejects = 0;
        Ok(())
    }

    /// The IMU sample of state `seq`, if there is a valid one: the law runs on leg
    /// odometry alone without it (a robot without an IMU, a sample lost or rejected).
    fn accept_imu(&mut self, seq: u64) {
        self.imu_sample = None;
        let Some(m) = self.ports.imu.get(seq) else {
            return;
        };
        if self.rejects.check(validate_imu(m, self.last_imu_seq)).is_ok() {
            self.last_imu_seq = Some(seq);
            self.imu_sample = Some(ImuSample {
                orientation_xyzw: m.orientation_xyzw,
                angular_velocity: m.angular_velocity,
                linear_acceleration: m.linear_acceleration,
            });
        }
    }

    fn on_reject(&mut self) {
        if !self.info_known {
            return;
        }
        self.consecutive_rejects += 1;
        if self.consecutive_rejects <= self.cfg.loop_.max_consecutive_rejects {
            return;
        }
        match self.phase {
            ControllerState::Blending | ControllerState::Balancing => {
                let detail = format!(
                    "{} robot messages rejected in a row (loop.max_consecutive_rejects = {}); {}, {} F/T missing",
                    self.consecutive_rejects,
                    self.cfg.loop_.max_consecutive_rejects,
                    self.rejects,
                    self.ft_missing
                );
                self.go_safe(SafeReason::RejectedInputs, detail);
            }
            ControllerState::Checking => self.check_failed(CheckFailure::Rejected),
            ControllerState::Waiting | ControllerState::Safe => {}
        }
    }

    /// A valid state: run the phase. Returns whether torques are commanded.
    fn on_state(&mut self) -> Result<bool, DaemonError> {
        if self.phase == ControllerState::Waiting {
            self.enter_checking()?;
        }
        if self.time_base == TimeBase::Stamp
            && self.state.header.sim_time_ns != 0
            && self.phase == ControllerState::Checking
        {
            self.time_base = TimeBase::Simulated;
            self.check_since = None;
            self.first_state_time = None;
            info!("the robot publishes simulated time: the law's time is the simulated time from now on");
        }
        let t = self.state_time();
        self.first_state_time.get_or_insert(t);
        self.last_state_time = t;
        if let Some(robot) = &self.robot {
            for (k, &a) in robot.adv_index.iter().enumerate() {
                self.s[k] = self.state.position[a];
                self.ds[k] = self.state.velocity[a];
                self.tau_meas[k] = self.state.torque[a];
            }
        }
        match self.phase {
            ControllerState::Checking => Ok(self.checking_tick(t)),
            ControllerState::Blending | ControllerState::Balancing => Ok(self.control_tick(t)),
            ControllerState::Waiting | ControllerState::Safe => Ok(false),
        }
    }

    /// Maps the joints by name, locks the reduced model where the robot stands, builds
    /// the law.
    fn enter_checking(&mut self) -> Result<(), DaemonError> {
        let advertised: Vec<String> = (0..self.info.len())
            .map(|i| match self.info.try_name(i) {
                Some(name) => name.to_string(),
                None => format!("<non-UTF-8 name at {i}>"),
            })
            .collect();
        let missing: Vec<String> = self
            .cfg
            .model
            .controlled_joints
            .iter()
            .filter(|name| !advertised.contains(name))
            .cloned()
            .collect();
        if !missing.is_empty() {
            return Err(DaemonError::JointMismatch { missing, advertised });
        }
        let full = &self.full_model;
        let mut q = Vec::with_capacity(full.njoints());
        let mut locked = Vec::new();
        for (j, name) in full.joint_names().iter().enumerate() {
            if self.cfg.model.controlled_joints.contains(name) {
                q.push(0.0);
                continue;
            }
            let (value, source) = match advertised.iter().position(|a| a == name) {
                Some(i) => (self.state.position[i], "reported"),
                None => (default_lock(&self.cfg, full, j), "not advertised"),
            };
            q.push(value);
            locked.push(format!("{name} {value:.4} ({source})"));
        }
        let extra: Vec<&str> = advertised
            .iter()
            .filter(|a| !self.cfg.model.controlled_joints.contains(a))
            .map(|s| s.as_str())
            .collect();
        let ctrl = build_controller(&self.cfg, full, &q)?;
        let model = ctrl.model();
        let lower = (0..model.njoints())
            .map(|i| model.joint_limits(i).lower)
            .collect();
        let upper = (0..model.njoints())
            .map(|i| model.joint_limits(i).upper)
            .collect();
        let weight = model.total_mass() * model.gravity().norm();
        // The law's joint order is the reduced model's; map it, not the configuration's.
        let adv_index = model
            .joint_names()
            .iter()
            .map(|name| advertised.iter().position(|a| a == name).unwrap_or(0))
            .collect();
        info!(
            "controlling {} joints; locked: [{}]; advertised but not controlled (commanded 0 N·m): [{}]",
            model.njoints(),
            locked.join(", "),
            extra.join(", ")
        );
        for (i, name) in model.joint_names().iter().enumerate() {
            let a: usize = self.info.len().min(MAX_JOINTS);
            if let Some(k) = (0..a).find(|&k| self.info.name(k) == name) {
                let robot_limit = self.info.effort_limit[k];
                let ours = ctrl.torque_limits()[i];
                if robot_limit > 0.0 && robot_limit < ours {
                    warn!(
                        "{name}: the robot saturates at {robot_limit} N·m, below the controller's limit {ours} N·m"
                    );
                }
            }
        }
        // A simulator's first state is at simulated time 0, so a zero does not prove real
        // hardware: lock-step (a simulator by definition) always uses the simulated time,
        // the other loops switch to it when a state shows a non-zero one (see on_state).
        self.time_base = if self.mode == LoopMode::Lockstep || self.state.header.sim_time_ns != 0 {
            TimeBase::Simulated
        } else {
            TimeBase::Stamp
        };
        self.robot = Some(Robot {
            adv_index,
            lower,
            upper,
            weight,
        });
        self.ctrl = Some(ctrl);
        self.check_since = None;
        self.check_failure = None;
        let clock = match self.time_base {
            TimeBase::Simulated => "simulated time",
            TimeBase::Stamp => "state stamps",
        };
        self.set_phase(
            ControllerState::Checking,
            &format!("joint description and first valid state received (law time: {clock})"),
        );
        Ok(())
    }

    fn limits_check(&self) -> Result<(), Violation> {
        let Some(robot) = &self.robot else {
            return Ok(());
        };
        let margin = self.cfg.safety.position_margin;
        let vmax = self.cfg.safety.max_joint_velocity;
        for k in 0..self.s.len() {
            let (lower, upper) = (robot.lower[k], robot.upper[k]);
            if self.s[k] < lower - margin || self.s[k] > upper + margin {
                return Err(Violation::Position {
                    joint: k,
                    value: self.s[k],
                    lower,
                    upper,
                });
            }
            if self.ds[k].abs() > vmax {
                return Err(Violation::Velocity {
                    joint: k,
                    value: self.ds[k],
                    max: vmax,
                });
            }
        }
        Ok(())
    }

    fn joint_name(&self, k: usize) -> &str {
        self.ctrl
            .as_ref()
            .and_then(|c| c.model().joint_names().get(k))
            .map_or("?", |s| s.as_str())
    }

    fn describe_violation(&self, v: &Violation) -> String {
        match *v {
            Violation::Position {
                joint,
                value,
                lower,
                upper,
            } => format!(
                "joint {} at {value:.4} rad, beyond its limits [{lower:.4}, {upper:.4}] by more than \
                 safety.position_margin = {} rad",
                self.joint_name(joint),
                self.cfg.safety.position_margin
            ),
            Violation::Velocity { joint, value, max } => format!(
                "joint {} moves at {value:.3} rad/s, faster than safety.max_joint_velocity = {max} rad/s",
                self.joint_name(joint)
            ),
        }
    }

    fn describe_check(&self, f: &CheckFailure) -> String {
        match f {
            CheckFailure::RobotFault(bits) => format!("the robot reports faults {bits:#x}"),
            CheckFailure::RobotInTorqueMode => {
                "the robot is in torque mode (a previous controller's command?)".into()
            }
            CheckFailure::Limit(v) => self.describe_violation(v),
            CheckFailure::Law(fault) => format!("a dry run of the law fails: {fault}"),
            CheckFailure::Weight { total, expected } => format!(
                "the foot F/T sensors carry {total:.1} N, not the robot's weight {expected:.1} N \
                 (± safety.weight_tolerance = {})",
                self.cfg.safety.weight_tolerance
            ),
            CheckFailure::FootLoad { foot, force, min } => format!(
                "the {} foot carries {force:.1} N, less than safety.min_foot_load ({min:.1} N)",
                if *foot == 0 { "left" } else { "right" }
            ),
            CheckFailure::Deadlines(n) => format!(
                "{n} deadlines missed within the last {} s (more than loop.max_deadline_misses = {})",
                self.cfg.loop_.deadline_window_s, self.cfg.loop_.max_deadline_misses
            ),
            CheckFailure::Rejected => format!(
                "{} robot messages rejected in a row; {}",
                self.consecutive_rejects, self.rejects
            ),
        }
    }

    fn check_failed(&mut self, f: CheckFailure) {
        self.check_since = None;
        if !self.check_failure.is_some_and(|old| old.same_kind(&f)) {
            warn!("checking: {}; the checks start over", self.describe_check(&f));
        }
        self.check_failure = Some(f);
    }

    /// One checking state; returns whether torques are commanded (on take-over).
    fn checking_tick(&mut self, t: f64) -> bool {
        if let Some(granted_stamp) = self.torque_granted.take() {
            return self.take_over(t, granted_stamp);
        }
        if self.ports.modes.pending() == Some(ControlMode::Torque) {
            return false;
        }
        match self.plausibility(t) {
            Err(f) => {
                self.check_failed(f);
                false
            }
            Ok(()) => {
                if self.check_failure.take().is_some() {
                    info!("checking: the checks pass again");
                }
                let since = *self.check_since.get_or_insert(t);
                if t - since >= self.cfg.loop_.checking_s {
                    match self.ports.modes.send(ControlMode::Torque, monotonic_ns()) {
                        Ok(()) => info!(
                            "checks passed for {:.3} s: asked the robot for torque mode",
                            t - since
                        ),
                        Err(e) => self.go_safe(
                            SafeReason::TorqueModeRefused,
                            format!("cannot ask for torque mode: {e}"),
                        ),
                    }
                }
                false
            }
        }
    }

    fn plausibility(&mut self, t: f64) -> Result<(), CheckFailure> {
        // Do not take over a robot the loop cannot serve in time.
        if self.mode != LoopMode::Lockstep && self.window.count > self.cfg.loop_.max_deadline_misses {
            return Err(CheckFailure::Deadlines(self.window.count));
        }
        let fault = self.state.fault & (FAULT_FELL | FAULT_SENSOR);
        if fault != 0 {
            return Err(CheckFailure::RobotFault(fault));
        }
        if self.state.mode == ControlMode::Torque as u32 {
            return Err(CheckFailure::RobotInTorqueMode);
        }
        self.limits_check().map_err(CheckFailure::Limit)?;
        let (Some(robot), Some(ctrl)) = (&self.robot, &mut self.ctrl) else {
            return Ok(());
        };
        let inputs = Inputs {
            time: t,
            joint_positions: &self.s,
            joint_velocities: &self.ds,
            joint_torques: &self.tau_meas,
            ft_left: self.ft_feet[0],
            ft_right: self.ft_feet[1],
            imu: self.imu_sample,
        };
        ctrl.start(&inputs).map_err(CheckFailure::Law)?;
        let out = ctrl.update(&inputs).map_err(CheckFailure::Law)?;
        let normal = [out.wrench_meas[0][2], out.wrench_meas[1][2]];
        let total = normal[0] + normal[1];
        if (total - robot.weight).abs() > self.cfg.safety.weight_tolerance * robot.weight {
            return Err(CheckFailure::Weight {
                total,
                expected: robot.weight,
            });
        }
        let min = self.cfg.safety.min_foot_load * robot.weight;
        for (foot, &force) in normal.iter().enumerate() {
            if force < min {
                return Err(CheckFailure::FootLoad { foot, force, min });
            }
        }
        Ok(())
    }

    fn take_over(&mut self, t: f64, granted_stamp: u64) -> bool {
        let Some(ctrl) = &mut self.ctrl else {
            return false;
        };
        let inputs = Inputs {
            time: t,
            joint_positions: &self.s,
            joint_velocities: &self.ds,
            joint_torques: &self.tau_meas,
            ft_left: self.ft_feet[0],
            ft_right: self.ft_feet[1],
            imu: self.imu_sample,
        };
        if let Err(f) = ctrl.start(&inputs) {
            self.go_safe(SafeReason::ControlFault, format!("the law cannot start: {f}"));
            return false;
        }
        self.torque_since_stamp = granted_stamp;
        if self.imu_sample.is_some() {
            info!(
                "base estimate: tilt and angular velocity from the head IMU, yaw and position from the legs"
            );
        } else {
            info!(
                "no IMU samples on {}: base estimate from leg odometry alone",
                self.names.service_name(wbc_ipc::Channel::Imu)
            );
        }
        let blend = self.cfg.control.blend_s;
        self.set_phase(
            ControllerState::Blending,
            &format!("the robot granted torque mode; blending in over {blend} s"),
        );
        self.control_tick(t)
    }

    /// Blending or balancing: checks, then the law. Returns whether torques are commanded.
    fn control_tick(&mut self, t: f64) -> bool {
        if let Err(v) = self.limits_check() {
            let detail = self.describe_violation(&v);
            self.go_safe(SafeReason::JointLimits, detail);
            return false;
        }
        // States stamped before the robot granted torque mode still show the old mode.
        if self.state.header.stamp_ns >= self.torque_since_stamp {
            let fault = self.state.fault & FATAL_ROBOT_FAULTS;
            if fault != 0 {
                self.go_safe(
                    SafeReason::RobotFault,
                    format!(
                        "the robot reports faults {fault:#x} (1 watchdog, 2 bad command, 16 fell, 32 sensor)"
                    ),
                );
                return false;
            }
            if self.state.mode != ControlMode::Torque as u32 {
                let detail = format!(
                    "the robot switched to {} mode on its own",
                    mode_name(self.state.mode)
                );
                self.go_safe(SafeReason::RobotLeftTorqueMode, detail);
                return false;
            }
        }
        let Some(ctrl) = &mut self.ctrl else {
            return false;
        };
        let inputs = Inputs {
            time: t,
            joint_positions: &self.s,
            joint_velocities: &self.ds,
            joint_torques: &self.tau_meas,
            ft_left: self.ft_feet[0],
            ft_right: self.ft_feet[1],
            imu: self.imu_sample,
        };
        let out = match ctrl.update(&inputs) {
            Ok(out) => out,
            Err(f) => {
                self.go_safe(SafeReason::ControlFault, format!("the law failed: {f}"));
                return false;
            }
        };
        let blend = out.blend;
        let n = self.info.len();
        self.cmd.tau[..n].fill(0.0);
        if let Some(robot) = &self.robot {
            for (k, &a) in robot.adv_index.iter().enumerate() {
                self.cmd.tau[a] = out.tau[k];
            }
        }
        if self.phase == ControllerState::Blending && blend >= 1.0 {
            self.set_phase(
                ControllerState::Balancing,
                "blend complete: the law's torques only",
            );
        }
        true
    }

    fn publish_command(&mut self, valid: bool) -> Result<(), DaemonError> {
        self.cmd_seq += 1;
        let c = &mut self.cmd;
        c.header = Header::new(self.cmd_seq, monotonic_ns(), self.state.header.sim_time_ns);
        c.state_seq = self.state.header.seq;
        c.state_stamp_ns = self.state.header.stamp_ns;
        c.names_checksum = self.info.names_checksum;
        if valid {
            c.n = self.info.n;
            c.flags = TORQUE_VALID;
        } else {
            // "No torque": lets a lock-step plant step without feeding its watchdog. The
            // plant of this repository recognises it by n = 0, the contract by flags = 0.
            c.n = 0;
            c.flags = 0;
            c.tau.fill(0.0);
        }
        self.ports.torque_tx.publish(c)?;
        self.ports.torque_notify.notify()?;
        self.last_answered_seq = Some(self.state.header.seq);
        Ok(())
    }

    fn publish_telemetry(
        &mut self,
        wake_ns: u64,
        period_ns: u64,
        compute_start_ns: u64,
        compute_end_ns: u64,
        torque_publish_ns: u64,
        commanded: bool,
    ) -> Result<(), DaemonError> {
        let t = &mut self.tele;
        t.header = Header::new(self.ticks, monotonic_ns(), self.state.header.sim_time_ns);
        t.state_seq = self.state.header.seq;
        t.state_stamp_ns = self.state.header.stamp_ns;
        t.state_sim_time_ns = self.state.header.sim_time_ns;
        t.wake_ns = wake_ns;
        t.compute_start_ns = compute_start_ns;
        t.compute_end_ns = compute_end_ns;
        t.torque_publish_ns = torque_publish_ns;
        t.period_ns = period_ns;
        t.deadline_misses = self.deadline_misses;
        t.rejected_inputs = self.rejects.total() + self.ft_missing;
        t.stale_ticks = self.stale_ticks;
        t.ticks = self.ticks;
        t.controller_state = self.phase as u32;
        t.fault = self.safe_reason.map_or(0, |r| r as u32);
        t.law_flags = 0;
        if let Some(ctrl) = &self.ctrl {
            let o = ctrl.outputs();
            crate::telemetry::fill_law(t, o);
            self.plan_log.log(&o.contact);
        } else {
            self.plan_log.reset();
        }
        let n = self.info.len();
        t.n = n as u32;
        if commanded {
            t.tau[..n].copy_from_slice(&self.cmd.tau[..n]);
        } else {
            t.tau.fill(0.0);
        }
        self.ports.tele_tx.publish(t)?;
        Ok(())
    }
}
