//! The plant process: the simulation core behind the iceoryx2 channels.
//!
//! Each tick `k` (sequence number `k + 1` on the wire, so that 0 never appears):
//!
//! 1. pace: wait for the command that answers the last state (`lockstep`, see below), or
//!    nothing (`fast`);
//! 2. read inputs: mode requests (answered at once), pushes, torque commands (each
//!    validated; rejects are counted, malformed commands trigger the plant's bad-command
//!    hold; a valid one takes effect `torque_control.command_delay_s` after it was read);
//! 3. step the simulation by one publish period (`realtime`: one integration step at a
//!    time, each at its absolute wall time, with steps 1–2 before each);
//! 4. publish the four F/T samples and the IMU sample, then the joint state, then the
//!    ground truth, all with the same `seq`, and notify the state event.
//!
//! Lock-step: after publishing state `s` the plant waits for a `TorqueCommand` with
//! `state_seq == s`. A controller that is not commanding torques answers without the
//! `TORQUE_VALID` flag (no torques: the plant steps, the watchdog is not fed). The first
//! answer is awaited without limit (or `lockstep_start_timeout`); later, after
//! `lockstep_timeout` of wall time without an answer the plant paces itself in real time
//! (so the watchdog can fire when a controller died) until answers resume.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use tracing::{error, info, warn};
use wbc_ipc::plant_summary::{Feet, FinalState, PlantRunSummary, Range, Rejected};
use wbc_ipc::{
    create_node, ft_measure, ground_truth, imu_measure, joint_info, joint_state, monotonic_ns,
    names_checksum, push_request, sleep_until, state_event, torque_command, torque_event,
    validate_torque_command, ChannelNames, CommandFreshness, ControlMode, FtMeasure, FtSensor, GroundTruth,
    Header, ImuMeasure, IpcError, JointInfo, JointState, ModeRejectReason, ModeResponse, ModeServer, Notify,
    PushRequest, Reject, RejectCounters, Rx, TorqueCommand, Tx, Wait, FAULT_FELL, MAX_JOINTS, TORQUE_VALID,
};

use crate::config::TimeMode;
use crate::plant::{ModeRefusal, Plant, PushError, StepError};

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub mode: TimeMode,
    /// Simulated seconds to run; `None`: until stopped.
    pub duration: Option<f64>,
    pub names: ChannelNames,
    pub lockstep_timeout: Duration,
    /// `None`: wait for the first lock-step answer forever.
    pub lockstep_start_timeout: Option<Duration>,
    /// Simulated seconds between republications of the joint description.
    pub joint_info_period: f64,
    /// Real-time pacing: simulated seconds per wall-clock second (`time.real_time_factor`).
    pub real_time_factor: f64,
    /// Set by the signal handlers; the loop ends at the next tick.
    pub stop: Arc<AtomicBool>,
    pub node_name: String,
}

/// Why the run ended early.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error(transparent)]
    Step(#[from] StepError),
    #[error("the plant advertises a joint set the channels cannot carry: {0}")]
    JointInfo(String),
    #[error("no controller answered the first state within {0:?} (lock-step start timeout)")]
    NoController(Duration),
}

struct Ports {
    info_tx: Tx<JointInfo>,
    state_tx: Tx<JointState>,
    ft_tx: [Tx<FtMeasure>; 4],
    /// The IMU channel's one publisher, held whether or not the plant has an IMU: the
    /// robot side owns the channel as it owns the state, so that no other process can
    /// publish an IMU the controller would follow (a rogue 1e300 rad/s gyro made the robot
    /// fall). Nothing is published when `imu.enabled = false`.
    imu_tx: Tx<ImuMeasure>,
    with_imu: bool,
    truth_tx: Tx<GroundTruth>,
    state_notify: Notify,
    torque_rx: Rx<TorqueCommand>,
    torque_wait: Wait,
    push_rx: Rx<PushRequest>,
    mode_server: ModeServer,
}

impl Ports {
    fn open(node: &wbc_ipc::IpcNode, names: &ChannelNames, with_imu: bool) -> Result<Self, IpcError> {
        let ft = |s: FtSensor| ft_measure(node, names, s)?.publisher();
        let imu_tx = imu_measure(node, names)?.publisher()?;
        Ok(Self {
            info_tx: joint_info(node, names)?.publisher()?,
            state_tx: joint_state(node, names)?.publisher()?,
            ft_tx: [
                ft(FtSensor::LeftFoot)?,
                ft(FtSensor::RightFoot)?,
                ft(FtSensor::LeftLeg)?,
                ft(FtSensor::RightLeg)?,
            ],
            imu_tx,
            with_imu,
            truth_tx: ground_truth(node, names)?.publisher()?,
            state_notify: state_event(node, names)?.notifier()?,
            torque_rx: torque_command(node, names)?.subscriber()?,
            torque_wait: torque_event(node, names)?.listener()?,
            push_rx: push_request(node, names)?.subscriber()?,
            mode_server: ModeServer::new(node, names)?,
        })
    }
}

/// Input bookkeeping between ticks.
struct Inputs {
    nadv: usize,
    checksum: u64,
    /// Which commands are fresh (`state_seq`, replacements).
    freshness: CommandFreshness,
    /// Highest `state_seq` answered so far (valid, malformed or "no torque").
    answered: Option<u64>,
    rejects: RejectCounters,
    rejected_pushes: u64,
    refused_modes: u64,
    commands_applied: u64,
    no_torque_answers: u64,
    /// `header.seq` and outcome of the last push request, echoed in the ground truth.
    push_ack: (u64, u32),
}

impl Inputs {
    /// Reads every pending torque command.
    fn drain_commands(&mut self, plant: &mut Plant, rx: &Rx<TorqueCommand>) -> Result<(), IpcError> {
        // The state published last (see `Messages::fill`): no honest command answers a
        // later one, and taking one would count it as the answer to every state up to it.
        let newest = plant.tick() + 1;
        rx.for_each(|cmd| {
            if cmd.state_seq > newest {
                self.rejects.record(Reject::FutureSeq {
                    newest,
                    got: cmd.state_seq,
                });
                return;
            }
            // Stale on `state_seq`; a newer `seq` for the same state replaces
            // (wbc_ipc::CommandFreshness, the bridge's rule too).
            if let Err(r) = self.freshness.take(cmd) {
                self.rejects.record(r);
                return;
            }
            // Without TORQUE_VALID the message only answers a state (lock-step "no
            // torque"): it lets the plant step but is not a command.
            if cmd.flags & TORQUE_VALID == 0 {
                self.answered = self.answered.max(Some(cmd.state_seq));
                self.no_torque_answers += 1;
                return;
            }
            match validate_torque_command(cmd, self.nadv, self.checksum, None) {
                Ok(()) => {
                    self.answered = self.answered.max(Some(cmd.state_seq));
                    // Validated above: the plant accepts it.
                    let _ = plant.command_torques(&cmd.tau[..self.nadv]);
                    self.commands_applied += 1;
                }
                Err(r) => {
                    // Malformed, or meant for another joint set: never applied, and in
                    // torque mode the joints go to position hold.
                    self.rejects.record(r);
                    self.answered = self.answered.max(Some(cmd.state_seq));
                    plant.bad_command();
                }
            }
        })?;
        Ok(())
    }

    /// Step 2 of a tick: mode requests, pushes, then torque commands.
    fn read(&mut self, plant: &mut Plant, ports: &Ports) -> Result<(), IpcError> {
        self.serve_modes(plant, &ports.mode_server)?;
        self.drain_pushes(plant, &ports.push_rx)?;
        self.drain_commands(plant, &ports.torque_rx)
    }

    fn serve_modes(&mut self, plant: &mut Plant, server: &ModeServer) -> Result<(), IpcError> {
        server.poll(|req| match ControlMode::try_from(req.mode) {
            Err(_) => {
                self.refused_modes += 1;
                warn!("refused mode request {}: not a control mode", req.mode);
                ModeResponse::reject(plant.mode(), ModeRejectReason::UnknownMode, plant.fault())
            }
            Ok(mode) => {
                let answer = plant.request_mode(mode);
                if answer.accepted {
                    info!("mode {} at t = {:.4} s", answer.mode, plant.sim_time());
                    ModeResponse::accept(answer.mode, answer.fault)
                } else {
                    self.refused_modes += 1;
                    let reason = match answer.refusal {
                        Some(ModeRefusal::Fallen) | None => ModeRejectReason::FaultActive,
                    };
                    warn!("refused mode {}: the robot has fallen", mode);
                    ModeResponse::reject(answer.mode, reason, answer.fault)
                }
            }
        })?;
        Ok(())
    }

    fn drain_pushes(&mut self, plant: &mut Plant, rx: &Rx<PushRequest>) -> Result<(), IpcError> {
        rx.for_each(|p| {
            let Some(link) = p.link_name() else {
                self.rejected_pushes += 1;
                self.push_ack = (p.header.seq, wbc_ipc::PUSH_REFUSED_BAD_NAME);
                warn!("push request with a link name that is not UTF-8");
                return;
            };
            let result = plant.push(link, p.force, p.torque, p.start_delay_ns, p.duration_ns);
            self.push_ack = (p.header.seq, push_status(&result));
            match result {
                Ok(()) => info!(
                    "push on `{link}`: force {:?} N, torque {:?} N·m, in {} ms for {} ms",
                    p.force,
                    p.torque,
                    p.start_delay_ns / 1_000_000,
                    p.duration_ns / 1_000_000
                ),
                Err(e) => {
                    self.rejected_pushes += 1;
                    warn!("push request refused: {e}");
                }
            }
        })?;
        Ok(())
    }
}

/// The [`GroundTruth::push_status`] code of a push's outcome.
fn push_status(result: &Result<(), PushError>) -> u32 {
    match result {
        Ok(()) => wbc_ipc::PUSH_ACCEPTED,
        Err(PushError::UnknownLink(_)) => wbc_ipc::PUSH_REFUSED_UNKNOWN_LINK,
        Err(PushError::NonFinite) => wbc_ipc::PUSH_REFUSED_NON_FINITE,
        Err(PushError::TooMany(_)) => wbc_ipc::PUSH_REFUSED_TOO_MANY,
        Err(PushError::TooLarge(_)) => wbc_ipc::PUSH_REFUSED_TOO_LARGE,
    }
}

/// The joint description the plant advertises.
pub fn joint_info_message(plant: &Plant) -> Result<JointInfo, RunError> {
    let t = plant.joints();
    let names = plant.advertised_joints();
    let pick = |f: fn(&crate::joints::JointParams) -> f64| -> Vec<f64> {
        t.advertised.iter().map(|&j| f(&t.joints[j])).collect()
    };
    JointInfo::new(
        &names,
        &pick(|j| j.lower),
        &pick(|j| j.upper),
        &pick(|j| j.effort),
    )
    .map_err(|e| RunError::JointInfo(e.to_string()))
}

/// The messages of one tick.
struct Messages {
    ft: [FtMeasure; 4],
    imu: ImuMeasure,
    state: JointState,
    truth: GroundTruth,
}

impl Messages {
    fn fill(&mut self, plant: &Plant, checksum: u64) {
        let header = Header::now(plant.tick() + 1, plant.sim_time_ns());
        for (k, m) in self.ft.iter_mut().enumerate() {
            m.header = header;
            m.wrench = plant.ft_readings()[k];
        }
        if let Some(r) = plant.imu_reading() {
            self.imu.header = header;
            self.imu.orientation_xyzw = r.orientation_xyzw;
            self.imu.angular_velocity = r.angular_velocity;
            self.imu.linear_acceleration = r.linear_acceleration;
        }
        fill_state(plant, header, checksum, &mut self.state);
        fill_truth(plant, header, &mut self.truth);
    }

    /// F/T and IMU samples first, then the state, then the ground truth, then the event:
    /// a reader woken by the event finds everything of the tick.
    fn publish(&self, ports: &Ports) -> Result<(), IpcError> {
        for (tx, m) in ports.ft_tx.iter().zip(&self.ft) {
            tx.publish(m)?;
        }
        if ports.with_imu {
            ports.imu_tx.publish(&self.imu)?;
        }
        ports.state_tx.publish(&self.state)?;
        ports.truth_tx.publish(&self.truth)?;
        ports.state_notify.notify()?;
        Ok(())
    }
}

fn fill_state(plant: &Plant, header: Header, checksum: u64, out: &mut JointState) {
    let n = plant.joint_positions().len();
    out.header = header;
    out.n = n as u32;
    out.mode = plant.mode() as u32;
    out.fault = plant.fault();
    out.names_checksum = checksum;
    out.position[..n].copy_from_slice(plant.joint_positions());
    out.velocity[..n].copy_from_slice(plant.joint_velocities());
    out.torque[..n].copy_from_slice(plant.joint_torques());
}

fn fill_truth(plant: &Plant, header: Header, out: &mut GroundTruth) {
    let t = plant.truth();
    out.header = header;
    out.base_position = t.base_position;
    out.base_orientation_xyzw = t.base_orientation_xyzw;
    out.base_velocity = t.base_velocity;
    out.com = t.com;
    out.com_velocity = t.com_velocity;
    for i in 0..2 {
        out.contact_wrench[6 * i..6 * i + 6].copy_from_slice(&t.contact_wrench[i]);
        out.sole_position[3 * i..3 * i + 3].copy_from_slice(&t.sole_position[i]);
    }
    out.contact_points_active = t.contact_points_active;
    out.external_wrench = t.external_wrench;
    out.fell = u32::from(t.fell);
}

enum Answer {
    Got,
    TimedOut,
    Stopped,
}

/// A real-time step this late (ns) restarts the schedule instead of catching up.
const RESYNC_NS: u64 = 50_000_000;

/// Runs the plant behind the channels until `duration` or a stop signal.
pub fn run(plant: &mut Plant, opts: &RunOptions) -> Result<PlantRunSummary, RunError> {
    let node = create_node(&opts.node_name)?;
    let ports = Ports::open(&node, &opts.names, plant.imu().is_some())?;
    let mut info = announce_joints(plant, opts, &ports)?;
    let checksum = info.names_checksum;
    let nadv = info.len();

    let period_ns = plant.publish_period_ns();
    let info_every = ((opts.joint_info_period * 1e9) as u64 / period_ns).max(1);
    let end_tick = opts
        .duration
        .map(|d| (d * 1e9 / period_ns as f64).round() as u64 + plant.tick());
    let mut inputs = Inputs {
        nadv,
        checksum,
        freshness: CommandFreshness::default(),
        answered: None,
        rejects: RejectCounters::default(),
        rejected_pushes: 0,
        refused_modes: 0,
        commands_applied: 0,
        no_torque_answers: 0,
        push_ack: (0, wbc_ipc::PUSH_ACCEPTED),
    };
    let wall_start = Instant::now();
    // The wall-clock period of an integration step: the step itself at real time, longer
    // below (a slowed-down real time for a loaded machine).
    let wall_step_ns = (plant.step_ns() as f64 / opts.real_time_factor).round().max(1.0) as u64;
    let mut pacing = Pacing::new(opts.mode, wall_step_ns);

    let mut msgs = Messages {
        ft: [FtMeasure::zeroed(); 4],
        imu: ImuMeasure::zeroed(),
        state: JointState::zeroed(),
        truth: GroundTruth::zeroed(),
    };
    msgs.fill(plant, checksum);
    msgs.publish(&ports)?;

    let mut diverged: Option<StepError> = None;
    'ticks: loop {
        if opts.stop.load(Ordering::SeqCst) || end_tick.is_some_and(|e| plant.tick() >= e) {
            break;
        }
        let awaited = plant.tick() + 1;
        // Tick `awaited − 1` may be stepped: in lock-step when the controller has answered
        // state `awaited`, in real time at the tick's deadline, in `fast` at once.
        if pacing.lockstep || opts.mode == TimeMode::Fast {
            if pacing.lockstep
                && pacing.wait_lockstep(plant, &ports, &mut inputs, &msgs, opts, awaited)? == Paced::Stopped
            {
                break;
            }
            inputs.read(plant, &ports)?;
            pacing.resume_lockstep(opts.mode, &inputs, awaited);
            if let Err(e) = plant.step() {
                diverged = Some(e);
                break;
            }
        } else {
            // Real time: one integration step per wake-up, the inputs read before each, as
            // a robot's boards take commands between two published states.
            loop {
                pacing.wait_realtime();
                inputs.read(plant, &ports)?;
                pacing.resume_lockstep(opts.mode, &inputs, awaited);
                match plant.step_substep() {
                    Ok(true) => break,
                    Ok(false) => {}
                    Err(e) => {
                        diverged = Some(e);
                        break 'ticks;
                    }
                }
            }
        }
        if plant.tick().is_multiple_of(info_every) {
            info.header = Header::now(info.header.seq + 1, plant.sim_time_ns());
            ports.info_tx.publish(&info)?;
        } else {
            // Hands the joint description to subscribers that arrived since the last
            // publication (iceoryx2 delivers history on the publisher's side).
            ports.info_tx.update_connections()?;
        }
        msgs.fill(plant, checksum);
        (msgs.truth.push_ack_seq, msgs.truth.push_status) = inputs.push_ack;
        msgs.publish(&ports)?;
    }

    let wall = wall_start.elapsed().as_secs_f64();
    let mut s = summary(plant, opts, &inputs, &pacing, wall);
    if let Some(e) = diverged {
        // The step's state is not to be trusted: the last good tick's messages go out
        // once more, the robot held and fallen, so that a controller goes safe on them,
        // and the summary says why the run ended.
        error!("{e}: the robot is reported held and fallen, and the run ends");
        msgs.state.mode = ControlMode::Position as u32;
        msgs.state.fault |= FAULT_FELL;
        msgs.truth.fell = 1;
        msgs.publish(&ports)?;
        s.final_state.fell = true;
        s.final_state.fault |= FAULT_FELL;
        s.final_state.mode = ControlMode::Position.name().to_owned();
        s.final_state.base_position = msgs.truth.base_position;
        s.diverged = Some(e.to_string());
    }
    Ok(s)
}

/// Publishes the joint description once before the first tick (so that a controller
/// can match names before any state arrives) and logs what the plant serves. Returns the
/// message, republished periodically by the loop.
fn announce_joints(plant: &Plant, opts: &RunOptions, ports: &Ports) -> Result<JointInfo, RunError> {
    let mut info = joint_info_message(plant)?;
    let checksum = info.names_checksum;
    let nadv = info.len();
    debug_assert!(nadv <= MAX_JOINTS);
    info.header = Header::now(1, plant.sim_time_ns());
    ports.info_tx.publish(&info)?;
    info!(
        "publishing {} joints under {} (torques from {}), {} pacing",
        nadv,
        opts.names.robot(),
        opts.names.controller(),
        opts.mode.name()
    );
    match plant.imu() {
        Some(imu) => info!(
            "head IMU `{}` on {}",
            imu.frame_name,
            opts.names.service_name(wbc_ipc::Channel::Imu)
        ),
        None => info!("no IMU (imu.enabled = false)"),
    }
    debug_assert_eq!(names_checksum(&plant.advertised_joints()), checksum);
    Ok(info)
}

/// Whether the run goes on after pacing a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Paced {
    Go,
    Stopped,
}

/// Step 1 of a tick: when the next tick may run, and what the pacing counted on the way.
struct Pacing {
    /// Waiting for the controller's answer to each state: lock-step mode, and not fallen
    /// back to real time.
    lockstep: bool,
    /// No answer yet: the first wait has its own timeout and republishes the first state.
    first_answer: bool,
    /// Lock-step waits that timed out into real-time pacing.
    fallbacks: u64,
    /// Real-time integration steps run more than a step late.
    overruns: u64,
    max_lateness_ns: u64,
    /// Real-time schedule: integration step number `rt_ticks` is due at `rt_origin_ns +
    /// rt_ticks * period_ns` (`period_ns` the integration step), absolute, so that sleeps
    /// do not accumulate drift.
    rt_origin_ns: u64,
    rt_ticks: u64,
    period_ns: u64,
}

impl Pacing {
    fn new(mode: TimeMode, period_ns: u64) -> Self {
        Pacing {
            lockstep: mode == TimeMode::Lockstep,
            first_answer: true,
            fallbacks: 0,
            overruns: 0,
            max_lateness_ns: 0,
            rt_origin_ns: monotonic_ns(),
            rt_ticks: 0,
            period_ns,
        }
    }

    /// Lock-step wait. A controller missing at the start is an error; one that stops
    /// answering later is paced around in real time (so that the watchdog can fire).
    fn wait_lockstep(
        &mut self,
        plant: &mut Plant,
        ports: &Ports,
        inputs: &mut Inputs,
        msgs: &Messages,
        opts: &RunOptions,
        awaited: u64,
    ) -> Result<Paced, RunError> {
        let timeout = if self.first_answer {
            opts.lockstep_start_timeout
        } else {
            Some(opts.lockstep_timeout)
        };
        let republish = if self.first_answer { Some(msgs) } else { None };
        match wait_answer(plant, ports, inputs, awaited, timeout, republish, &opts.stop)? {
            Answer::Got => self.first_answer = false,
            Answer::Stopped => return Ok(Paced::Stopped),
            Answer::TimedOut if self.first_answer => {
                return Err(RunError::NoController(timeout.unwrap_or_default()));
            }
            Answer::TimedOut => {
                warn!(
                    "no answer to state {awaited} within {:?}: pacing in real time until answers resume",
                    opts.lockstep_timeout
                );
                self.lockstep = false;
                self.fallbacks += 1;
                self.rt_origin_ns = monotonic_ns();
                self.rt_ticks = 0;
            }
        }
        Ok(Paced::Go)
    }

    /// Real-time wait: sleep to the next absolute deadline, or run at once when late.
    fn wait_realtime(&mut self) {
        let period_ns = self.period_ns;
        self.rt_ticks += 1;
        let deadline = self.rt_origin_ns + self.rt_ticks * period_ns;
        let now = monotonic_ns();
        self.max_lateness_ns = self.max_lateness_ns.max(now.saturating_sub(deadline));
        if now > deadline + RESYNC_NS {
            // A stall (a debugger, a suspended VM): restart the schedule from now
            // rather than running a burst of catch-up ticks.
            self.overruns += 1;
            self.rt_origin_ns = now;
            self.rt_ticks = 0;
        } else if now > deadline + period_ns {
            // Late by more than a period: run at once and catch up over the next
            // ticks, so that the average rate stays exact.
            self.overruns += 1;
        } else {
            sleep_until(deadline);
        }
    }

    /// Back to lock-step once the controller answers the state just awaited again
    /// (after a fallback to real time).
    fn resume_lockstep(&mut self, mode: TimeMode, inputs: &Inputs, awaited: u64) {
        if mode == TimeMode::Lockstep && !self.lockstep && inputs.answered.is_some_and(|a| a >= awaited) {
            info!("answers resumed at state {awaited}: back to lock-step");
            self.lockstep = true;
        }
    }
}

/// The figures of a finished run: the simulation's statistics, the inputs' counters and
/// the pacing's, and the final state of the robot.
fn summary(plant: &Plant, opts: &RunOptions, inputs: &Inputs, pacing: &Pacing, wall: f64) -> PlantRunSummary {
    let stats = plant.stats();
    let r = &inputs.rejects;
    let rejected = Rejected {
        total: r.total() + inputs.rejected_pushes + inputs.refused_modes,
        torque_non_finite: r.non_finite,
        torque_wrong_joint_count: r.wrong_joint_count,
        torque_wrong_names_checksum: r.wrong_names_checksum,
        torque_stale_seq: r.stale_seq,
        torque_future_seq: r.future_seq,
        push_requests: inputs.rejected_pushes,
        mode_requests: inputs.refused_modes,
    };
    let mean = stats.mean_normal_force();
    let truth = plant.truth();
    PlantRunSummary {
        time_mode: opts.mode.name().to_owned(),
        ticks: stats.ticks,
        sim_time_s: plant.sim_time(),
        wall_time_s: wall,
        real_time_factor: if wall > 0.0 { plant.sim_time() / wall } else { 0.0 },
        mean_normal_force_n: Feet {
            left: mean[0],
            right: mean[1],
        },
        max_foot_slip_m: Feet {
            left: stats.max_slip[0],
            right: stats.max_slip[1],
        },
        base_height_m: Range {
            min: stats.base_height_min,
            max: stats.base_height_max,
        },
        max_penetration_m: stats.max_penetration,
        watchdog_events: stats.watchdog_events,
        bad_commands: stats.bad_commands,
        saturated_commands: stats.saturated_commands,
        commands_applied: inputs.commands_applied,
        no_torque_answers: inputs.no_torque_answers,
        rejected_messages: rejected,
        lockstep_fallbacks: pacing.fallbacks,
        realtime_overruns: pacing.overruns,
        realtime_max_lateness_s: pacing.max_lateness_ns as f64 * 1e-9,
        final_state: FinalState {
            mode: plant.mode().name().to_owned(),
            fault: plant.fault(),
            fell: truth.fell,
            base_position: truth.base_position,
        },
        diverged: None,
    }
}

/// Lock-step wait for the answer to state `awaited`, serving mode requests meanwhile (a
/// controller may switch modes before it answers). With `republish`, the last tick's
/// messages are sent again every 100 ms: the state channel keeps no history, so a
/// controller that subscribes after the first state would otherwise never see a state to
/// answer.
fn wait_answer(
    plant: &mut Plant,
    ports: &Ports,
    inputs: &mut Inputs,
    awaited: u64,
    timeout: Option<Duration>,
    republish: Option<&Messages>,
    stop: &AtomicBool,
) -> Result<Answer, IpcError> {
    // Short waits so that mode requests (which raise no event) and signals are noticed.
    const SLICE: Duration = Duration::from_micros(500);
    const REPUBLISH: Duration = Duration::from_millis(100);
    let start = Instant::now();
    let mut last_publish = Instant::now();
    loop {
        if let Some(msgs) = republish {
            if last_publish.elapsed() >= REPUBLISH {
                ports.info_tx.update_connections()?;
                msgs.publish(ports)?;
                last_publish = Instant::now();
            }
        }
        inputs.drain_commands(plant, &ports.torque_rx)?;
        if inputs.answered.is_some_and(|a| a >= awaited) {
            return Ok(Answer::Got);
        }
        inputs.serve_modes(plant, &ports.mode_server)?;
        if stop.load(Ordering::SeqCst) {
            return Ok(Answer::Stopped);
        }
        if timeout.is_some_and(|t| start.elapsed() >= t) {
            return Ok(Answer::TimedOut);
        }
        match ports.torque_wait.wait_timeout(SLICE) {
            Ok(_) | Err(IpcError::Interrupted { .. }) => {}
            Err(e) => return Err(e),
        }
    }
}
