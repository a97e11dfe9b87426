//! The daemon and its tick: read → update → write.
//!
//! [`Daemon`] owns the channels ([`crate::ports`]), the state machine
//! ([`crate::machine::Supervisor`], which owns the law) and the message buffers. One call
//! of [`Daemon::tick`] reads whatever the robot published since the last one, lets the
//! state machine decide on those readings, applies the deadline rule
//! ([`crate::deadline`]), then writes: the mode request, the torque answer, the
//! telemetry. The loops of [`crate::run`] only decide *when* to call it, which is what
//! lets the tests drive the real tick over real channels, one step at a time.
//!
//! ```text
//!   read (ports)            update (machine, pure)              write (ports)
//!   joint info ─┐        ┌ intake: accept / reject / stale ┐   ┌ mode request
//!   state ──────┤        │ robot map (checking)            │   │ torque answer
//!   F/T, IMU ───┼─ Reading ─▶ checks, state machine, law ──┼─ Actions ─▶
//!   mode answer ┘        └ deadline rule (conclude)        ┘   └ telemetry
//! ```

use std::sync::atomic::Ordering;
use std::sync::Arc;

use wbc_control::Controller;
use wbc_ipc::{
    monotonic_ns, ChannelNames, ControllerState, Header, JointInfo, JointState, RejectCounters, Telemetry,
    TorqueCommand, Wait, TORQUE_VALID,
};

pub use crate::checks::FATAL_ROBOT_FAULTS;
use crate::config::{ControllerConfig, LoopMode};
pub use crate::deadline::Wake;
use crate::deadline::{self, DeadlineWindow};
pub use crate::error::DaemonError;
use crate::machine::{Publish, Reading, Supervisor};
use crate::ports::Ports;
pub use crate::robot_map::check_controller;
use crate::systemd::LoopHealth;
pub use wbc_ipc::SafeReason;

/// The daemon: channels, state machine, buffers.
pub struct Daemon {
    period_ns: u64,
    ports: Ports,
    health: Arc<LoopHealth>,
    sup: Supervisor,

    /// Read buffers: the newest joint description and state.
    info_scratch: JointInfo,
    state: JointState,
    /// Write buffers.
    cmd: TorqueCommand,
    tele: Telemetry,
    /// The contact plan's last phase and events, for its log lines.
    plan_log: crate::telemetry::PlanLog,

    ticks: u64,
    deadline_misses: u64,
    window: DeadlineWindow,
    last_wake_ns: u64,
    cmd_seq: u64,
}

impl Daemon {
    /// Opens every channel (the torque publisher is exclusive: a second controller on the
    /// same prefix fails here) and checks that the law can be built on `model`.
    pub fn new(
        cfg: ControllerConfig,
        model: wbc_dynamics::Model,
        mode: LoopMode,
        names: ChannelNames,
        health: Arc<LoopHealth>,
    ) -> Result<Self, DaemonError> {
        check_controller(&cfg, &model)?;
        let ports = Ports::open(&names)?;
        let period_ns = cfg.period_ns();
        let window_ticks = (cfg.loop_.deadline_window_s * cfg.loop_.rate_hz).round() as usize;
        Ok(Self {
            period_ns,
            ports,
            health,
            sup: Supervisor::new(cfg, model, mode, names),
            info_scratch: JointInfo::zeroed(),
            state: JointState::zeroed(),
            cmd: TorqueCommand::zeroed(),
            tele: Telemetry::zeroed(),
            plan_log: Default::default(),
            ticks: 0,
            deadline_misses: 0,
            window: DeadlineWindow::new(window_ticks),
            last_wake_ns: 0,
            cmd_seq: 0,
        })
    }

    /// The supervisor state.
    pub fn state(&self) -> ControllerState {
        self.sup.phase()
    }

    /// Why the controller is safe, if it is.
    pub fn safe_reason(&self) -> Option<SafeReason> {
        self.sup.safe_reason()
    }

    /// Whether it went safe because of a fault (not an ordered stop).
    pub fn faulted(&self) -> bool {
        self.sup.faulted()
    }

    /// The loop mode the daemon answers for.
    pub fn loop_mode(&self) -> LoopMode {
        self.sup.loop_mode()
    }

    /// The loop period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    pub fn config(&self) -> &ControllerConfig {
        self.sup.config()
    }

    pub fn names(&self) -> &ChannelNames {
        self.sup.names()
    }

    /// The listener of the robot's state event (the event and lock-step loops block on it).
    pub fn state_wait(&self) -> &Wait {
        &self.ports.state_wait
    }

    /// Counted rejections of robot messages (states, F/T).
    pub fn rejects(&self) -> &RejectCounters {
        self.sup.rejects()
    }

    /// States dropped because their F/T samples were missing.
    pub fn ft_missing(&self) -> u64 {
        self.sup.ft_missing()
    }

    pub fn deadline_misses(&self) -> u64 {
        self.deadline_misses
    }

    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The law, once built (checking onwards).
    pub fn controller(&self) -> Option<&Controller> {
        self.sup.controller()
    }

    /// The last telemetry message published.
    pub fn last_telemetry(&self) -> &Telemetry {
        &self.tele
    }

    /// Robot time since the first accepted state, s.
    pub fn robot_elapsed_s(&self) -> Option<f64> {
        self.sup.robot_elapsed_s()
    }

    /// True once safe with no mode request left in flight: the daemon may exit.
    pub fn finished(&self) -> bool {
        self.sup.phase() == ControllerState::Safe && self.ports.mode_pending().is_none()
    }

    /// An ordered stop (signal, duration): go safe, ask for position hold. Keep ticking
    /// until [`Daemon::finished`].
    pub fn request_stop(&mut self, reason: SafeReason) {
        let request = self.sup.request_stop(reason);
        self.send_modes(request);
        self.publish_health();
    }

    /// Last resort on a fatal error: ask for position hold, wait up to the mode timeout.
    pub fn emergency_position_hold(&mut self) {
        self.ports.hold_position(self.sup.mode_timeout_ns());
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

        // Read.
        let got = self.ports.read(
            &mut self.info_scratch,
            &mut self.state,
            self.sup.mode_timeout_ns(),
        )?;
        let compute_start = got.read_ns;

        // Update.
        let reading = Reading {
            now_ns: compute_start,
            joint_info: got.joint_info.then_some(&self.info_scratch),
            state: &self.state,
            new_states: got.states,
            timed_out: wake.timed_out,
            ft_feet: got.ft_feet,
            imu: got.imu,
            mode: got.mode,
            mode_pending: got.mode_pending,
            window_misses: self.window.count(),
            deadline_misses: self.deadline_misses,
            walk: got.walk,
        };
        let decision = self.sup.update(&reading)?;
        let compute_end = monotonic_ns();
        let missed = deadline::missed(
            self.sup.loop_mode(),
            self.period_ns,
            &wake,
            got.states,
            self.state.header.stamp_ns,
            compute_end,
        );
        self.window.record(missed);
        if missed {
            self.deadline_misses += 1;
        }
        let actions = self
            .sup
            .conclude(decision, &self.state, self.window.count(), self.deadline_misses);

        // Write: the mode request first (a lock-step robot answers it before it steps on
        // the torque answer), then the answer, then the telemetry.
        self.send_modes(actions.mode_request);
        let mut torque_publish_ns = 0;
        if actions.publish != Publish::Nothing {
            self.publish_command(actions.publish == Publish::Torque)?;
            torque_publish_ns = monotonic_ns();
        }
        self.publish_telemetry(
            wake.wake_ns,
            period_ns,
            compute_start,
            compute_end,
            torque_publish_ns,
            actions.publish == Publish::Torque,
        )?;
        self.publish_health();
        self.health.ticks.store(self.ticks, Ordering::Relaxed);
        Ok(())
    }

    /// Sends `request`, and whatever the state machine asks next when a send fails.
    fn send_modes(&mut self, mut request: Option<wbc_ipc::ControlMode>) {
        while let Some(mode) = request {
            let sent = self.ports.send_mode(mode);
            request = self.sup.mode_sent(mode, sent.as_ref().map(|_| ()));
        }
    }

    /// The supervisor state for the systemd notifier thread.
    fn publish_health(&self) {
        self.health
            .state
            .store(self.sup.phase() as u32, Ordering::Relaxed);
        if let Some(reason) = self.sup.safe_reason() {
            self.health.safe_reason.store(reason as u32, Ordering::Relaxed);
        }
    }

    fn publish_command(&mut self, valid: bool) -> Result<(), DaemonError> {
        self.cmd_seq += 1;
        let info = self.sup.info();
        let c = &mut self.cmd;
        c.header = Header::new(self.cmd_seq, monotonic_ns(), self.state.header.sim_time_ns);
        c.state_seq = self.state.header.seq;
        c.state_stamp_ns = self.state.header.stamp_ns;
        c.names_checksum = info.names_checksum;
        if valid {
            c.n = info.n;
            c.flags = TORQUE_VALID;
            let torques = self.sup.torques();
            c.tau[..torques.len()].copy_from_slice(torques);
        } else {
            // "No torque": lets a lock-step plant step without feeding its watchdog. The
            // plant of this repository recognises it by n = 0, the contract by flags = 0.
            c.n = 0;
            c.flags = 0;
            c.tau.fill(0.0);
        }
        self.ports.publish_command(c)?;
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
        t.rejected_inputs = self.sup.rejects().total() + self.sup.ft_missing();
        t.stale_ticks = self.sup.stale_ticks();
        t.ticks = self.ticks;
        t.controller_state = self.sup.phase() as u32;
        t.fault = self.sup.safe_reason().map_or(0, |r| r as u32);
        t.law_flags = 0;
        if let Some(ctrl) = self.sup.controller() {
            let o = ctrl.outputs();
            crate::telemetry::fill_law(t, o);
            self.plan_log.log(
                &o.contact,
                &o.capture,
                o.walk.recovery.as_ref(),
                o.walk.followed.map(|d| [d.x, d.y]),
            );
        } else {
            self.plan_log.reset();
        }
        let n = self.sup.info().len();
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
