//! The supervisor's state machine, as a pure function of what the ports read.
//!
//! [`Supervisor::update`] takes one tick's [`Reading`] (the newest joint description,
//! state, F/T and IMU samples, the answer to a mode request) and decides; it touches no
//! channel and no clock. What the daemon must then write comes back as [`Actions`]: a mode
//! request to send, and whether to publish the law's torques, a "no torque" answer or
//! nothing. This is the split of ros2_control's `read()` / `update()` / `write()`: the
//! most safety-critical code of the daemon is tested without shared memory
//! (`tests/machine.rs`), and [`crate::supervisor::Daemon`] is only the glue.
//!
//! One tick is two calls, because the deadline rule needs the time at which the law's
//! computation ended: [`Supervisor::update`] (supervision and the law), then
//! [`Supervisor::conclude`] with the deadline count including this tick.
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

use tracing::{error, info, warn};
use wbc_control::walking::{Pose2, Velocity, WalkCommand};
use wbc_control::{Controller, Inputs, WalkCommandOutcome};
use wbc_dynamics::Model;
use wbc_ipc::{
    Channel, ChannelNames, ControlMode, ControllerState, FtMeasure, ImuMeasure, IpcError, JointInfo,
    JointState, ModePoll, ModeRejectReason, RejectCounters, SafeReason, WalkRequest, MAX_JOINTS, WALK_GOAL,
    WALK_VELOCITY,
};

use crate::checks::{self, CheckFailure};
use crate::config::{ControllerConfig, LoopMode};
use crate::error::DaemonError;
use crate::intake::Intake;
use crate::robot_map::RobotMap;
use crate::text;

/// What the ports read in one tick, as plain data.
#[derive(Debug, Clone, Copy)]
pub struct Reading<'a> {
    /// `CLOCK_MONOTONIC` ns when the reading ended (only for the silent-robot warning:
    /// the law's time is the state's).
    pub now_ns: u64,
    /// A joint description received this tick.
    pub joint_info: Option<&'a JointInfo>,
    /// The newest state (the last one again when none came: `new_states == 0`).
    pub state: &'a JointState,
    /// How many states arrived since the last tick.
    pub new_states: usize,
    /// Lock-step: the wait for a state timed out.
    pub timed_out: bool,
    /// The foot F/T samples (left, right) with the state's `seq`, if received.
    pub ft_feet: [Option<FtMeasure>; 2],
    /// The head IMU's sample with the state's `seq`, if received.
    pub imu: Option<ImuMeasure>,
    /// What became of the mode request in flight.
    pub mode: ModePoll,
    /// The mode request still in flight after that.
    pub mode_pending: Option<ControlMode>,
    /// Missed deadlines in the window, before this tick.
    pub window_misses: u32,
    /// Missed deadlines in all, before this tick.
    pub deadline_misses: u64,
    /// The newest walk command received on `{controller}/walk:i` since the last tick.
    pub walk: Option<WalkRequest>,
}

/// What the tick publishes on the torque channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Publish {
    /// Nothing (the robot keeps its last command; its watchdog covers a silence).
    Nothing,
    /// The "no torque" answer (`flags = 0`, `n = 0`): lets a lock-step robot step.
    NoTorque,
    /// The law's torques, [`Supervisor::torques`].
    Torque,
}

/// What the daemon writes after a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Actions {
    /// A control-mode request to send (before the torque answer: a lock-step robot answers
    /// mode requests before it steps).
    pub mode_request: Option<ControlMode>,
    pub publish: Publish,
}

/// [`Supervisor::update`]'s result, for [`Supervisor::conclude`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[must_use]
pub struct Decision {
    /// The law's torques are to be commanded.
    command: bool,
    /// The state may be answered (lock-step).
    answer: bool,
}

/// Which clock stamps the law's time input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum TimeBase {
    /// The simulator's time (`sim_time_ns` ≠ 0): deterministic in lock-step.
    Simulated,
    /// The state's `CLOCK_MONOTONIC` stamp (real robot).
    Stamp,
}

/// The law's time: which clock, and the span of robot time served.
#[derive(Debug, Clone, Copy)]
struct LawClock {
    base: TimeBase,
    first: Option<f64>,
    last: f64,
}

impl LawClock {
    fn time(&self, state: &JointState) -> f64 {
        let ns = match self.base {
            TimeBase::Simulated => state.header.sim_time_ns,
            TimeBase::Stamp => state.header.stamp_ns,
        };
        ns as f64 * 1e-9
    }
}

/// Progress towards take-over.
#[derive(Debug, Clone, Copy, Default)]
struct TakeOver {
    /// Law time since which every check passed.
    checks_since: Option<f64>,
    /// The last failure, logged once per kind.
    failure: Option<CheckFailure>,
    /// How long the checks had passed when torque mode was asked for, s.
    asked_after: f64,
    /// Stamp of the robot's answer granting torque mode, until taken over.
    granted: Option<u64>,
    /// Stamp of the grant: older states still show the old mode.
    since_stamp: u64,
    /// Sum and count of the F/T offsets of the states checked since `checks_since`.
    ft_offset_sum: [[f64; 6]; 2],
    ft_offset_samples: u32,
}

impl TakeOver {
    /// The checks start over: their timer and what they averaged.
    fn restart_checks(&mut self) {
        self.checks_since = None;
        self.ft_offset_sum = [[0.0; 6]; 2];
        self.ft_offset_samples = 0;
    }
}

/// The supervisor: intake, robot map, law, checks and state.
pub struct Supervisor {
    cfg: ControllerConfig,
    mode: LoopMode,
    full_model: Model,
    names: ChannelNames,
    /// The joint description in force, once one came.
    info: Option<JointInfo>,
    robot: Option<(RobotMap, Controller)>,
    intake: Intake,
    phase: ControllerState,
    safe_reason: Option<SafeReason>,
    faulted: bool,
    clock: LawClock,
    take_over: TakeOver,
    /// The speed rule's run of over-speed samples while the law runs.
    speed_guard: checks::SpeedGuard,
    last_answered_seq: Option<u64>,
    /// The law's torques in the robot's advertised order.
    tau: [f64; MAX_JOINTS],
    /// A mode request decided and not yet handed to the daemon.
    mode_request: Option<ControlMode>,
    deadline_misses: u64,
    /// The estimator's drop of the IMU was logged (once per run).
    imu_drop_logged: bool,
    /// `header.seq` of the last walk command taken from `{controller}/walk:i`.
    last_walk_seq: Option<u64>,
}

/// One line per walk command the law took: planned (footsteps, what of a velocity was
/// clipped to the steps' reach and the velocity followed), queued for the next touch-down,
/// or refused.
fn log_walk_outcome(outcome: &WalkCommandOutcome) {
    match outcome {
        WalkCommandOutcome::Taken(r) if r.deferred => {
            info!("walk: command queued for the next touch-down (walking)")
        }
        WalkCommandOutcome::Taken(r) => {
            let c = &r.clip;
            if c.any() {
                let v = &c.followed;
                warn!(
                    "walk: velocity clipped to what the steps can follow ({}): following vx {:.3} m/s, \
                     vy {:.3} m/s, wz {:.3} rad/s; {} footsteps planned",
                    ClippedText(c),
                    v.vx,
                    v.vy,
                    v.wz,
                    r.steps
                );
            } else if r.goal_beyond_plan {
                warn!(
                    "walk: goal beyond {} footsteps; the walk goes as far as they take it",
                    r.steps
                );
            } else {
                info!("walk: command taken, {} footsteps planned", r.steps);
            }
        }
        WalkCommandOutcome::Refused(e) => {
            warn!("walk: command refused by the planner: {e}; the walk goes on as it was")
        }
        WalkCommandOutcome::NoWalk => warn!("walk: command ignored: the configuration has no [control.walk]"),
    }
}

/// The clipped components of a velocity, `vx, wz`; formatting it builds no string (the
/// line is written in the tick, as the plan's are).
struct ClippedText<'a>(&'a wbc_control::walking::VelocityClip);

impl std::fmt::Display for ClippedText<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let c = self.0;
        let mut sep = "";
        for (on, name) in [(c.vx, "vx"), (c.vy, "vy"), (c.wz, "wz")] {
            if on {
                write!(f, "{sep}{name}")?;
                sep = ", ";
            }
        }
        Ok(())
    }
}

/// Logs the estimator's drop of the IMU, once.
fn log_imu_drop(logged: &mut bool, flags: &wbc_control::EstimatorFlags) {
    if let (Some(f), false) = (flags.imu_fault, *logged) {
        *logged = true;
        error!("IMU dropped for the run: a sample with {f}; the base estimate runs on the legs alone");
    }
}

impl Supervisor {
    /// The supervisor of a robot described by `full_model`, waiting for it. `cfg` must
    /// have passed [`crate::check_controller`] on `full_model`.
    pub fn new(cfg: ControllerConfig, full_model: Model, mode: LoopMode, names: ChannelNames) -> Self {
        let n = cfg.model.controlled_joints.len();
        Self {
            mode,
            full_model,
            names,
            info: None,
            robot: None,
            intake: Intake::new(n),
            phase: ControllerState::Waiting,
            safe_reason: None,
            faulted: false,
            clock: LawClock {
                base: TimeBase::Stamp,
                first: None,
                last: 0.0,
            },
            take_over: TakeOver::default(),
            speed_guard: checks::SpeedGuard::default(),
            last_answered_seq: None,
            tau: [0.0; MAX_JOINTS],
            mode_request: None,
            imu_drop_logged: false,
            last_walk_seq: None,
            deadline_misses: 0,
            cfg,
        }
    }

    /// The supervisor state.
    pub fn phase(&self) -> ControllerState {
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

    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    pub fn loop_mode(&self) -> LoopMode {
        self.mode
    }

    pub fn names(&self) -> &ChannelNames {
        &self.names
    }

    /// The joint description in force (zeroed before the robot sent one).
    pub fn info(&self) -> &JointInfo {
        static NONE: JointInfo = JointInfo::zeroed();
        self.info.as_ref().unwrap_or(&NONE)
    }

    /// The law, once built (checking onwards).
    pub fn controller(&self) -> Option<&Controller> {
        self.robot.as_ref().map(|(_, c)| c)
    }

    /// The joint mapping, once built (checking onwards).
    pub fn robot_map(&self) -> Option<&RobotMap> {
        self.robot.as_ref().map(|(m, _)| m)
    }

    /// The law's torques of the last commanding tick, in the advertised order
    /// (`info().len()` entries; 0 N·m on the joints the law does not control).
    pub fn torques(&self) -> &[f64] {
        &self.tau[..self.info().len()]
    }

    /// Counted rejections of robot messages (states, F/T).
    pub fn rejects(&self) -> &RejectCounters {
        &self.intake.rejects
    }

    /// States dropped because their F/T samples were missing.
    pub fn ft_missing(&self) -> u64 {
        self.intake.ft_missing
    }

    /// Ticks without a new state.
    pub fn stale_ticks(&self) -> u64 {
        self.intake.stale_ticks
    }

    /// Robot time since the first accepted state, s.
    pub fn robot_elapsed_s(&self) -> Option<f64> {
        self.clock.first.map(|t0| self.clock.last - t0)
    }

    /// `loop.mode_timeout_s` in ns.
    pub fn mode_timeout_ns(&self) -> u64 {
        (self.cfg.loop_.mode_timeout_s * 1e9) as u64
    }

    /// Supervision and the law for one tick. Errors are fatal (a joint set the law cannot
    /// run on, an inconsistent joint description).
    pub fn update(&mut self, r: &Reading) -> Result<Decision, DaemonError> {
        self.deadline_misses = r.deadline_misses;
        if let Some(info) = r.joint_info {
            self.on_joint_info(info)?;
        }
        self.on_mode(r.mode);
        if let Some(req) = &r.walk {
            self.on_walk_request(req);
        }
        let mut d = Decision {
            command: false,
            answer: false,
        };
        if r.new_states == 0 {
            self.on_no_state(r.timed_out, r.now_ns);
            return Ok(d);
        }
        self.intake.no_state_ticks = 0;
        let started = self.last_answered_seq.is_some();
        match self
            .intake
            .accept(r.state, self.info.as_ref(), &r.ft_feet, r.imu.as_ref(), started)
        {
            Ok(()) => {
                d.answer = true;
                d.command = self.on_state(r.state, r.window_misses, r.mode_pending)?;
            }
            Err(answerable) => {
                d.answer = answerable;
                self.on_reject();
            }
        }
        Ok(d)
    }

    /// A command from `{controller}/walk:i`: checked, then handed to the law for its next
    /// tick while it commands the robot (what the walk made of it is logged after that
    /// tick, [`log_walk_outcome`]); refused with a log line otherwise. A bad request never
    /// counts towards the rejected states.
    fn on_walk_request(&mut self, req: &WalkRequest) {
        if let Err(e) = wbc_ipc::validate_walk_request(req, self.last_walk_seq) {
            warn!("walk:i: request {} refused: {e}", req.header.seq);
            return;
        }
        self.last_walk_seq = Some(req.header.seq);
        let [a, b, c] = req.values;
        let cmd = match req.kind {
            WALK_GOAL => WalkCommand::Goal(Pose2::new(a, b, c)),
            WALK_VELOCITY => WalkCommand::Velocity(Velocity { vx: a, vy: b, wz: c }),
            _ => WalkCommand::Stop,
        };
        let commanding = matches!(self.phase, ControllerState::Blending | ControllerState::Balancing);
        match &mut self.robot {
            Some((_, ctrl)) if commanding => ctrl.request_walk(cmd),
            _ => warn!(
                "walk:i: request {} ({cmd:?}) ignored: the controller is {}, not balancing",
                req.header.seq,
                self.phase.name()
            ),
        }
    }

    /// The end of a tick: the deadline rule (with this tick's miss counted in
    /// `window_misses`, `deadline_misses`), then what to write. `state` is the
    /// [`Reading::state`] of the tick.
    pub fn conclude(
        &mut self,
        d: Decision,
        state: &JointState,
        window_misses: u32,
        deadline_misses: u64,
    ) -> Actions {
        self.deadline_misses = deadline_misses;
        let mut command = d.command;
        if command && self.mode != LoopMode::Lockstep && window_misses > self.cfg.loop_.max_deadline_misses {
            let detail = text::deadline_misses(&self.cfg, window_misses);
            self.go_safe(SafeReason::DeadlineMisses, detail);
            command = false;
        }
        let unanswered = self.last_answered_seq.is_none_or(|s| state.header.seq > s);
        let publish = if command {
            Publish::Torque
        } else if d.answer && self.mode == LoopMode::Lockstep && unanswered {
            Publish::NoTorque
        } else {
            Publish::Nothing
        };
        if publish != Publish::Nothing {
            self.last_answered_seq = Some(state.header.seq);
        }
        Actions {
            mode_request: self.mode_request.take(),
            publish,
        }
    }

    /// [`Supervisor::update`] and [`Supervisor::conclude`] for a tick that missed no
    /// deadline.
    pub fn step(&mut self, r: &Reading) -> Result<Actions, DaemonError> {
        let d = self.update(r)?;
        Ok(self.conclude(d, r.state, r.window_misses, r.deadline_misses))
    }

    /// The daemon sent (or failed to send) the request for `mode`; returns a request to
    /// send next (position hold after a failed torque request).
    pub fn mode_sent(&mut self, mode: ControlMode, result: Result<(), &IpcError>) -> Option<ControlMode> {
        match (mode, result) {
            (ControlMode::Torque, Ok(())) => info!(
                "checks passed for {:.3} s: asked the robot for torque mode",
                self.take_over.asked_after
            ),
            (ControlMode::Torque, Err(e)) => self.go_safe(
                SafeReason::TorqueModeRefused,
                format!("cannot ask for torque mode: {e}"),
            ),
            (_, Ok(())) => info!("asked the robot for position hold"),
            (_, Err(IpcError::NoServer { .. })) => {
                warn!(
                    "no robot serves {}: cannot ask it for position hold",
                    self.names.robot()
                )
            }
            (_, Err(e)) => warn!("cannot ask the robot for position hold: {e}"),
        }
        self.mode_request.take()
    }

    /// An ordered stop (signal, duration): go safe, ask for position hold (the request
    /// returned).
    pub fn request_stop(&mut self, reason: SafeReason) -> Option<ControlMode> {
        let detail = match reason {
            SafeReason::Shutdown => "stop requested by a signal",
            _ => "the requested run duration elapsed",
        };
        self.go_safe(reason, detail.to_string());
        self.mode_request.take()
    }

    fn set_phase(&mut self, next: ControllerState, reason: &str) {
        info!("{} → {}: {reason}", self.phase.name(), next.name());
        self.phase = next;
    }

    fn go_safe(&mut self, reason: SafeReason, detail: String) {
        if self.phase == ControllerState::Safe {
            return;
        }
        let from = self.phase.name();
        if reason.is_fault() {
            error!(
                "{from} → safe ({reason}): {detail}; {}, {} deadline misses",
                self.intake.rejects, self.deadline_misses
            );
            self.faulted = true;
        } else {
            info!("{from} → safe: {detail}");
        }
        self.phase = ControllerState::Safe;
        self.safe_reason = Some(reason);
        self.take_over.granted = None;
        self.mode_request = Some(ControlMode::Position);
    }

    /// A (re)published joint description.
    fn on_joint_info(&mut self, info: &JointInfo) -> Result<(), DaemonError> {
        let Some(known) = &self.info else {
            // The count first: a corrupt count would otherwise surface as a checksum
            // over the wrong number of names.
            if info.n as usize > wbc_ipc::MAX_JOINTS {
                return Err(DaemonError::JointInfo(format!(
                    "it advertises {} joints, the channels carry at most {}",
                    info.n,
                    wbc_ipc::MAX_JOINTS
                )));
            }
            if info.computed_checksum() != info.names_checksum {
                return Err(DaemonError::JointInfo(
                    "its names_checksum does not match its names".into(),
                ));
            }
            info!(
                "the robot advertises {} joints (names checksum {:#018x})",
                info.len(),
                info.names_checksum
            );
            self.info = Some(*info);
            return Ok(());
        };
        if info.names_checksum == known.names_checksum {
            return Ok(());
        }
        match self.phase {
            ControllerState::Blending | ControllerState::Balancing => self.go_safe(
                SafeReason::JointInfoChanged,
                "the robot advertised another joint set while controlled (restarted?)".into(),
            ),
            ControllerState::Checking => {
                self.info = Some(*info);
                self.restart_waiting("the robot advertised another joint set during the checks");
            }
            ControllerState::Waiting => self.info = Some(*info),
            ControllerState::Safe => {}
        }
        Ok(())
    }

    fn restart_waiting(&mut self, reason: &str) {
        self.robot = None;
        self.take_over.restart_checks();
        self.take_over.failure = None;
        self.last_answered_seq = None;
        self.intake.forget();
        self.set_phase(ControllerState::Waiting, reason);
    }

    fn on_mode(&mut self, poll: ModePoll) {
        match poll {
            ModePoll::Idle | ModePoll::Waiting => {}
            ModePoll::Answered(ControlMode::Torque, r) => {
                if !r.is_accepted() {
                    self.go_safe(SafeReason::TorqueModeRefused, text::torque_refused(&r));
                } else if self.phase == ControllerState::Checking {
                    self.take_over.granted = Some(r.header.stamp_ns);
                }
            }
            ModePoll::Answered(mode, r) => {
                if r.is_accepted() {
                    info!("the robot confirmed {} mode", mode.name());
                } else {
                    warn!(
                        "the robot refused {} mode: {} (its mode is {})",
                        mode.name(),
                        ModeRejectReason::text_of(r.reason),
                        ControlMode::name_of(r.mode)
                    );
                }
            }
            ModePoll::TimedOut(ControlMode::Torque) | ModePoll::ServerGone(ControlMode::Torque) => {
                self.go_safe(SafeReason::TorqueModeRefused, text::torque_unanswered(&self.cfg));
            }
            ModePoll::TimedOut(mode) | ModePoll::ServerGone(mode) => warn!(
                "the robot did not answer the {} mode request within {} s",
                mode.name(),
                self.cfg.loop_.mode_timeout_s
            ),
        }
    }

    fn on_no_state(&mut self, timed_out: bool, now_ns: u64) {
        self.intake.no_state();
        if !self.intake.has_state() {
            self.warn_silent_robot(now_ns);
            return;
        }
        let stale = match self.mode {
            LoopMode::Lockstep => timed_out,
            _ => self.intake.no_state_ticks > u64::from(self.cfg.loop_.stale_periods),
        };
        if !stale {
            return;
        }
        match self.phase {
            ControllerState::Checking => {
                self.restart_waiting("the robot stopped publishing states during the checks")
            }
            ControllerState::Blending | ControllerState::Balancing => {
                let detail = text::stale_inputs(&self.cfg, self.mode, self.intake.no_state_ticks);
                self.go_safe(SafeReason::StaleInputs, detail);
            }
            ControllerState::Waiting | ControllerState::Safe => {}
        }
    }

    /// A driver that never hears from its device says so: while the robot advertises its
    /// joints but publishes no state, a warning every
    /// [`SILENT_ROBOT_WARN_NS`](crate::intake::SILENT_ROBOT_WARN_NS).
    fn warn_silent_robot(&mut self, now_ns: u64) {
        let Some(info) = &self.info else {
            return;
        };
        if let Some(silent_s) = self.intake.silent_warning(now_ns) {
            warn!(
                "the robot advertises {} joints but has published no state on {} for {silent_s:.0} s: is it \
                 stuck or paused?",
                info.len(),
                self.names.service_name(Channel::JointState),
            );
        }
    }

    fn on_reject(&mut self) {
        if self.info.is_none() {
            return;
        }
        self.intake.consecutive_rejects += 1;
        if self.intake.consecutive_rejects <= self.cfg.loop_.max_consecutive_rejects {
            return;
        }
        match self.phase {
            ControllerState::Blending | ControllerState::Balancing => {
                let i = &self.intake;
                let detail =
                    text::rejected_inputs(&self.cfg, i.consecutive_rejects, &i.rejects, i.ft_missing);
                self.go_safe(SafeReason::RejectedInputs, detail);
            }
            ControllerState::Checking => self.check_failed(CheckFailure::Rejected),
            ControllerState::Waiting | ControllerState::Safe => {}
        }
    }

    /// A valid state: run the phase. Returns whether torques are commanded.
    fn on_state(
        &mut self,
        state: &JointState,
        window_misses: u32,
        mode_pending: Option<ControlMode>,
    ) -> Result<bool, DaemonError> {
        if self.phase == ControllerState::Waiting {
            self.enter_checking(state)?;
        }
        if self.clock.base == TimeBase::Stamp
            && state.header.sim_time_ns != 0
            && self.phase == ControllerState::Checking
        {
            self.clock.base = TimeBase::Simulated;
            self.take_over.restart_checks();
            self.clock.first = None;
            info!("the robot publishes simulated time: the law's time is the simulated time from now on");
        }
        let t = self.clock.time(state);
        self.clock.first.get_or_insert(t);
        self.clock.last = t;
        if let Some((map, _)) = &self.robot {
            self.intake.gather(map, state);
        }
        Ok(match self.phase {
            ControllerState::Checking => self.checking_tick(t, state, window_misses, mode_pending),
            ControllerState::Blending | ControllerState::Balancing => self.control_tick(t, state),
            ControllerState::Waiting | ControllerState::Safe => false,
        })
    }

    /// Maps the joints by name, locks the reduced model where the robot stands, builds
    /// the law.
    fn enter_checking(&mut self, state: &JointState) -> Result<(), DaemonError> {
        let info = self.info();
        let (map, ctrl) = RobotMap::build(&self.cfg, &self.full_model, info, state)?;
        // A simulator's first state is at simulated time 0, so a zero does not prove real
        // hardware: lock-step (a simulator by definition) always uses the simulated time,
        // the other loops switch to it when a state shows a non-zero one (see on_state).
        self.clock.base = if self.mode == LoopMode::Lockstep || state.header.sim_time_ns != 0 {
            TimeBase::Simulated
        } else {
            TimeBase::Stamp
        };
        self.robot = Some((map, ctrl));
        self.take_over.restart_checks();
        self.take_over.failure = None;
        let clock = match self.clock.base {
            TimeBase::Simulated => "simulated time",
            TimeBase::Stamp => "state stamps",
        };
        self.set_phase(
            ControllerState::Checking,
            &format!("joint description and first valid state received (law time: {clock})"),
        );
        Ok(())
    }

    /// The law's inputs of the accepted state at law time `t`.
    fn law_inputs(intake: &Intake, t: f64) -> Inputs<'_> {
        Inputs {
            time: t,
            joint_positions: &intake.s,
            joint_velocities: &intake.ds,
            joint_torques: &intake.tau_meas,
            ft_left: intake.ft_feet[0],
            ft_right: intake.ft_feet[1],
            imu: intake.imu_sample,
        }
    }

    fn joint_limits(&self) -> Result<(), checks::Violation> {
        let Some((map, _)) = &self.robot else {
            return Ok(());
        };
        let i = &self.intake;
        checks::joint_limits(&self.cfg.safety, &i.s, &i.ds, &map.lower, &map.upper)
    }

    fn law_joint_names(&self) -> &[String] {
        self.controller().map_or(&[], |c| c.model().joint_names())
    }

    fn check_failed(&mut self, f: CheckFailure) {
        self.take_over.restart_checks();
        if !self.take_over.failure.is_some_and(|old| old.same_kind(&f)) {
            let i = &self.intake;
            let why = text::check_failure(
                &self.cfg,
                self.law_joint_names(),
                &f,
                i.consecutive_rejects,
                &i.rejects,
            );
            warn!("checking: {why}; the checks start over");
        }
        self.take_over.failure = Some(f);
    }

    /// One checking state; returns whether torques are commanded (on take-over).
    fn checking_tick(
        &mut self,
        t: f64,
        state: &JointState,
        window_misses: u32,
        mode_pending: Option<ControlMode>,
    ) -> bool {
        if let Some(granted_stamp) = self.take_over.granted.take() {
            return self.take_over(t, state, granted_stamp);
        }
        if mode_pending == Some(ControlMode::Torque) {
            return false;
        }
        match self.plausibility(t, state, window_misses) {
            Err(f) => self.check_failed(f),
            Ok(()) => {
                if self.take_over.failure.take().is_some() {
                    info!("checking: the checks pass again");
                }
                let since = *self.take_over.checks_since.get_or_insert(t);
                if t - since >= self.cfg.loop_.checking_s {
                    self.take_over.asked_after = t - since;
                    self.mode_request = Some(ControlMode::Torque);
                }
            }
        }
        false
    }

    fn plausibility(&mut self, t: f64, state: &JointState, window_misses: u32) -> Result<(), CheckFailure> {
        // Do not take over a robot the loop cannot serve in time.
        if self.mode != LoopMode::Lockstep && window_misses > self.cfg.loop_.max_deadline_misses {
            return Err(CheckFailure::Deadlines(window_misses));
        }
        checks::robot_ready(state)?;
        self.joint_limits().map_err(CheckFailure::Limit)?;
        let Some((map, ctrl)) = &mut self.robot else {
            return Ok(());
        };
        let inputs = Self::law_inputs(&self.intake, t);
        ctrl.start(&inputs).map_err(CheckFailure::Law)?;
        let out = ctrl.update(&inputs).map_err(CheckFailure::Law)?;
        log_imu_drop(&mut self.imu_drop_logged, &out.estimator);
        let normal = [out.wrench_meas[0][2], out.wrench_meas[1][2]];
        checks::foot_loads(&self.cfg.safety, normal, map.weight)?;
        if self.cfg.safety.ft_calibration {
            // A leg without six joints cannot be solved for its foot's wrench: no
            // calibration (the log says so at take-over).
            if let Some(offsets) = ctrl.ft_offsets_at_rest(&inputs) {
                checks::ft_offsets(&self.cfg.safety, &offsets)?;
                let t = &mut self.take_over;
                for (sum, off) in t.ft_offset_sum.iter_mut().zip(&offsets) {
                    for (s, o) in sum.iter_mut().zip(off) {
                        *s += o;
                    }
                }
                t.ft_offset_samples += 1;
            }
        }
        Ok(())
    }

    fn take_over(&mut self, t: f64, state: &JointState, granted_stamp: u64) -> bool {
        let Some((_, ctrl)) = &mut self.robot else {
            return false;
        };
        if let Err(f) = ctrl.start(&Self::law_inputs(&self.intake, t)) {
            self.go_safe(SafeReason::ControlFault, format!("the law cannot start: {f}"));
            return false;
        }
        self.take_over.since_stamp = granted_stamp;
        let n = self.take_over.ft_offset_samples;
        if n > 0 {
            let sum = &self.take_over.ft_offset_sum;
            let mean: [[f64; 6]; 2] =
                std::array::from_fn(|f| std::array::from_fn(|c| sum[f][c] / f64::from(n)));
            ctrl.set_ft_offsets(mean);
            info!("{}", text::ft_offsets(&mean, n));
        } else if self.cfg.safety.ft_calibration {
            warn!("F/T calibration: the controlled model's legs do not have six joints each; no offsets taken off");
        }
        if self.intake.imu_sample.is_some() {
            info!(
                "base estimate: tilt and angular velocity from the head IMU, yaw and position from the legs"
            );
        } else {
            info!(
                "no IMU samples on {}: base estimate from leg odometry alone",
                self.names.service_name(Channel::Imu)
            );
        }
        let blend = self.cfg.control.blend_s;
        self.speed_guard.reset();
        self.set_phase(
            ControllerState::Blending,
            &format!("the robot granted torque mode; blending in over {blend} s"),
        );
        self.control_tick(t, state)
    }

    /// Blending or balancing: checks, then the law. Returns whether torques are commanded.
    fn control_tick(&mut self, t: f64, state: &JointState) -> bool {
        let limits = self.joint_limits();
        let hold = self.cfg.safety.max_joint_velocity_s;
        if let Err(v) = self.speed_guard.judge(t, hold, limits) {
            let detail = text::violation(&self.cfg, self.law_joint_names(), &v);
            self.go_safe(SafeReason::JointLimits, detail);
            return false;
        }
        // States stamped before the robot granted torque mode still show the old mode.
        if state.header.stamp_ns >= self.take_over.since_stamp {
            if let Err(p) = checks::robot_controlled(state) {
                let reason = match p {
                    checks::RobotProblem::Fault(_) => SafeReason::RobotFault,
                    checks::RobotProblem::LeftTorqueMode(_) => SafeReason::RobotLeftTorqueMode,
                };
                self.go_safe(reason, text::robot_problem(&p));
                return false;
            }
        }
        let n = self.info().len();
        let Some((map, ctrl)) = &mut self.robot else {
            return false;
        };
        let out = match ctrl.update(&Self::law_inputs(&self.intake, t)) {
            Ok(out) => out,
            Err(f) => {
                self.go_safe(SafeReason::ControlFault, format!("the law failed: {f}"));
                return false;
            }
        };
        let blend = out.blend;
        log_imu_drop(&mut self.imu_drop_logged, &out.estimator);
        if let Some(outcome) = &out.walk.command {
            log_walk_outcome(outcome);
        }
        map.scatter(&out.tau, n, &mut self.tau);
        if self.phase == ControllerState::Blending && blend >= 1.0 {
            self.set_phase(
                ControllerState::Balancing,
                "blend complete: the law's torques only",
            );
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use wbc_control::walking::VelocityClip;

    use super::ClippedText;

    #[test]
    fn the_clipped_components_are_listed_comma_separated() {
        let clip = |vx, vy, wz| VelocityClip {
            vx,
            vy,
            wz,
            ..VelocityClip::default()
        };
        assert_eq!(ClippedText(&clip(true, false, true)).to_string(), "vx, wz");
        assert_eq!(ClippedText(&clip(false, true, false)).to_string(), "vy");
        assert_eq!(ClippedText(&clip(true, true, true)).to_string(), "vx, vy, wz");
    }
}
