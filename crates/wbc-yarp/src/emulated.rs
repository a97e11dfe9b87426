//! `wbc-yarp robot`: the plant (`wbc-plant`, on the wbc channels) served on YARP as an
//! iCub. The reverse of the bridge: this side subscribes to the plant as a controller
//! would, writes every new plant state into the YARP devices of
//! `shim/wbc_yarp_robot.cpp` (served by YARP's own `controlBoard_nws_yarp` and
//! `multipleanalogsensorsserver`), and turns what YARP clients set into wbc messages:
//! torque references into `TorqueCommand`s, mode changes into mode requests.
//!
//! The plant runs in real time here: YARP carries no sequence numbers to lock-step on.
//! A YARP controller's `setRefTorques` reaches each board's `command:i` separately, and
//! the plant takes one command for all joints. So the parts' references are gathered:
//! once every part has a fresh one (or `loop.torque_gather_s` after the first) they go
//! out as one command for the newest plant state, or as its replacement when that state
//! was answered already (the plant takes a newer command for the same state). Without
//! fresh references for 1.2 state intervals the latest go out again, so that the plant's
//! watchdog sees commands exactly as long as a YARP controller streams them; when they
//! stop
//! for `loop.torque_timeout_s` of robot time the robot side asks for position hold itself,
//! like a board's torque timeout.

use std::ffi::{c_char, c_int, CString};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use tracing::{info, warn};
use wbc_ipc::{
    create_node, joint_info, joint_state, monotonic_ns, state_event, torque_command, torque_event,
    ChannelNames, ControlMode, FtInputs, Header, ImuInputs, JointInfo, JointState, ModePoll, ModeRequester,
    TorqueCommand, TORQUE_VALID,
};
use wbc_rt::Failure;

use crate::config::ft_sensor;
use crate::emulated_config::LoadedRobot;
use crate::ffi;
use crate::robot::{quaternion_to_rpy, DEG};
use crate::yarp::{vocab_text, CM_FORCE_IDLE, CM_IDLE, CM_POSITION, CM_POSITION_DIRECT, CM_TORQUE};

const ERR_LEN: usize = 1024;

/// What a run did.
#[derive(Debug, Clone, Default)]
pub struct RobotStats {
    pub states: u64,
    pub commands: u64,
    pub mode_requests: u64,
    pub refused_modes: u64,
    pub torque_timeouts: u64,
    /// Passes after a stall of this process, on which the torque timeout was not judged.
    pub stalls: u64,
    /// Sets of torque references sent for a plant state already answered (answers that
    /// came after the next state), replacing the earlier command.
    pub replacements: u64,
    /// Commands that repeated the latest references (no fresh set for 1.2 state intervals).
    pub keep_alives: u64,
    /// In torque mode, the longest robot time between two torque references (ns), and
    /// how many gaps exceeded half the torque timeout: how close the commander came to it.
    pub longest_gap_ns: u64,
    pub long_gaps: u64,
}

/// The C++ devices; closed on drop (their ports leave the name server).
struct Devices(*mut ffi::EmulatedRobot);

impl Drop for Devices {
    fn drop(&mut self) {
        // SAFETY: the pointer came from wbcy_robot_new and is closed once.
        unsafe { ffi::wbcy_robot_close(self.0) };
    }
}

/// An eventfd the devices write on each torque reference from YARP: the loop waits on
/// it beside the plant's state event, and forwards references the moment they come
/// (a poll fast enough for that kept a core busy). Unset from the devices before it
/// closes.
struct Wake(wbc_rt::EventFd);

impl Wake {
    fn new() -> std::io::Result<Wake> {
        let w = Wake(wbc_rt::EventFd::new()?);
        // SAFETY: a plain C call; the devices only write to the descriptor.
        unsafe { ffi::wbcy_robot_set_wake_fd(w.raw()) };
        Ok(w)
    }

    fn raw(&self) -> c_int {
        self.0.raw()
    }

    /// Sleeps until a torque reference, a plant state (`state`) or `timeout`; takes the
    /// wake-ups of both.
    fn wait(&self, state: &wbc_ipc::Wait, timeout: Duration) {
        // An error is a signal (the loop's stop flag handles it) or a gone listener (the
        // plant-lost timeout does).
        let _ = state.wait_timeout_or(Some(self.raw()), timeout);
        self.0.take();
    }
}

impl Drop for Wake {
    fn drop(&mut self) {
        // SAFETY: a plain C call.
        unsafe { ffi::wbcy_robot_set_wake_fd(-1) };
    }
}

fn err_text(buf: &[c_char]) -> String {
    let bytes: Vec<u8> = buf.iter().take_while(|&&c| c != 0).map(|&c| c as u8).collect();
    String::from_utf8_lossy(&bytes).into_owned()
}

fn cstr(what: &str, s: &str) -> Result<CString, Failure> {
    CString::new(s).map_err(|_| Failure::Usage(format!("{what} `{s}` contains a NUL byte")))
}

/// One part: its YARP index and, per axis, the plant joint index.
struct Part {
    index: c_int,
    map: Vec<usize>,
    q: Vec<f64>,
    dq: Vec<f64>,
    tau: Vec<f64>,
    /// Torque references YARP has delivered to this part, now and when the last command
    /// went to the plant: they differ while the part has a fresh one.
    torque_count: u64,
    sent_count: u64,
}

/// One sensor server: its YARP index, its F/T channels in index order, IMU or not.
struct Server {
    index: c_int,
    ft: Vec<wbc_ipc::FtSensor>,
    imu: bool,
    buf: Vec<f64>,
}

fn wbc_mode_of(vocab: c_int) -> Option<ControlMode> {
    match vocab {
        CM_POSITION | CM_POSITION_DIRECT => Some(ControlMode::Position),
        CM_TORQUE => Some(ControlMode::Torque),
        CM_IDLE | CM_FORCE_IDLE => Some(ControlMode::Idle),
        _ => None,
    }
}

fn vocab_of(mode: u32) -> c_int {
    match ControlMode::try_from(mode) {
        Ok(ControlMode::Torque) => CM_TORQUE,
        Ok(ControlMode::Position) => CM_POSITION,
        _ => CM_IDLE,
    }
}

/// The plant's robot time of a state: its simulated time, else (hardware) its stamp.
fn robot_time_ns(s: &JointState) -> u64 {
    if s.header.sim_time_ns > 0 {
        s.header.sim_time_ns
    } else {
        s.header.stamp_ns
    }
}

/// The robot's time between its states, as a board's own clock runs between its samples:
/// the latest state's robot time plus the monotonic time since it was read, at the rate
/// robot time ran over the last state interval, never more than one interval ahead (a
/// plant that stops stops the clock). At 100 Hz states the torque timeout is then judged
/// to the loop's wake-up, not to the 10 ms of a state.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct RobotClock {
    /// Robot time (ns) of the latest state, and the monotonic time it was read at.
    robot_ns: u64,
    read_ns: u64,
    /// Robot time between the last two states (ns), and robot ns per monotonic ns over it.
    interval_ns: u64,
    rate: f64,
    started: bool,
}

impl RobotClock {
    /// A new state of robot time `robot_ns`, read at monotonic `read_ns`.
    pub(crate) fn on_state(&mut self, robot_ns: u64, read_ns: u64) {
        if self.started && robot_ns > self.robot_ns && read_ns > self.read_ns {
            self.interval_ns = robot_ns - self.robot_ns;
            // A plant in real time gives 1, one slowed down less; bounded against a read
            // delayed by a stall (a burst of states read together).
            self.rate = (self.interval_ns as f64 / (read_ns - self.read_ns) as f64).clamp(0.0, 1.0);
        }
        self.robot_ns = robot_ns;
        self.read_ns = read_ns;
        self.started = true;
    }

    /// Robot time at monotonic `now_ns`.
    pub(crate) fn now(&self, now_ns: u64) -> u64 {
        let ahead = (now_ns.saturating_sub(self.read_ns) as f64 * self.rate) as u64;
        self.robot_ns + ahead.min(self.interval_ns)
    }

    /// The monotonic time at which robot time reaches `robot_ns`, if the clock gets there
    /// before the next state; `None` when it does not run or will not.
    pub(crate) fn reaches(&self, robot_ns: u64) -> Option<u64> {
        if robot_ns > self.robot_ns + self.interval_ns || self.rate <= 0.0 {
            return None;
        }
        Some(self.read_ns + ((robot_ns.saturating_sub(self.robot_ns)) as f64 / self.rate) as u64)
    }
}

/// The YARP-clock time of a `CLOCK_MONOTONIC` stamp (YARP stamps in its own clock, the
/// system clock): the sample's age carried over.
fn yarp_stamp(stamp_ns: u64, yarp_now: f64, mono_now: u64) -> f64 {
    yarp_now - mono_now.saturating_sub(stamp_ns) as f64 * 1e-9
}

/// Waits for the plant's joint description.
fn wait_info(
    rx: &wbc_ipc::Rx<JointInfo>,
    names: &ChannelNames,
    timeout: Duration,
) -> Result<JointInfo, Failure> {
    let deadline = Instant::now() + timeout;
    let mut info = JointInfo::zeroed();
    loop {
        if rx
            .latest_into(&mut info)
            .map_err(|e| Failure::Runtime(e.to_string()))?
            > 0
        {
            return Ok(info);
        }
        if Instant::now() > deadline {
            return Err(Failure::Runtime(format!(
                "no joint description from the plant on {}/joints/info:o within {:.1} s: is wbc-plant running \
                 with --prefix {} (channels.robot_prefix)?",
                names.robot(),
                timeout.as_secs_f64(),
                names.robot()
            )));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Runs until `stop` or a failure.
pub fn run(loaded: &LoadedRobot, names: &ChannelNames, stop: Arc<AtomicBool>) -> Result<RobotStats, Failure> {
    let cfg = &loaded.config;
    let rt = |e: wbc_ipc::IpcError| Failure::Runtime(e.to_string());
    let mut err = [0 as c_char; ERR_LEN];

    // SAFETY: plain C calls with a buffer of the given length.
    if unsafe { ffi::wbcy_network_init(cfg.yarp.name_server_timeout_s, err.as_mut_ptr(), ERR_LEN) } == 0 {
        return Err(Failure::Runtime(err_text(&err)));
    }

    let node = create_node("wbc-yarp-robot").map_err(rt)?;
    let info_rx = joint_info(&node, names).map_err(rt)?.subscriber().map_err(rt)?;
    let state_rx = joint_state(&node, names).map_err(rt)?.subscriber().map_err(rt)?;
    let state_wait = state_event(&node, names).map_err(rt)?.listener().map_err(rt)?;
    let wake = Wake::new().map_err(|e| Failure::Runtime(format!("cannot create an eventfd: {e}")))?;
    let mut ft_in = FtInputs::new(&node, names).map_err(rt)?;
    let mut imu_in = match cfg.imu {
        Some(_) => Some(ImuInputs::new(&node, names).map_err(rt)?),
        None => None,
    };
    let info = wait_info(
        &info_rx,
        names,
        Duration::from_secs_f64(cfg.timing.plant_timeout_s),
    )?;
    let plant_names: Vec<&str> = info.names().collect();
    let n = plant_names.len();

    // SAFETY: returns a new robot or null.
    let dev = Devices(unsafe { ffi::wbcy_robot_new(cfg.yarp.mode_answer_timeout_s) });
    if dev.0.is_null() {
        return Err(Failure::Runtime("cannot create the YARP devices".into()));
    }

    let mut parts = Vec::new();
    let mut served = vec![false; n];
    for (i, p) in cfg.parts.iter().enumerate() {
        let mut map = Vec::with_capacity(p.joints.len());
        for (k, j) in p.joints.iter().enumerate() {
            let Some(idx) = plant_names.iter().position(|x| x == j) else {
                let e = wbc_config::KeyError::new(
                    format!("parts[{i}].joints[{k}]"),
                    format!(
                        "part {}: the plant on {} advertises no joint `{j}` (it advertises: {})",
                        p.name,
                        names.robot(),
                        plant_names.join(", ")
                    ),
                );
                return Err(Failure::Usage(loaded.error(&e).to_string()));
            };
            served[idx] = true;
            map.push(idx);
        }
        let port = cfg.port(&p.name);
        let cport = cstr("part", &port)?;
        let cj: Vec<CString> = p
            .joints
            .iter()
            .map(|j| cstr("joint", j))
            .collect::<Result<_, _>>()?;
        let ptrs: Vec<*const c_char> = cj.iter().map(|c| c.as_ptr()).collect();
        let lower: Vec<f64> = map.iter().map(|&j| info.position_lower[j] / DEG).collect();
        let upper: Vec<f64> = map.iter().map(|&j| info.position_upper[j] / DEG).collect();
        // SAFETY: the arrays hold `p.joints.len()` entries and outlive the call.
        let index = unsafe {
            ffi::wbcy_robot_add_part(
                dev.0,
                cport.as_ptr(),
                ptrs.as_ptr(),
                ptrs.len() as c_int,
                lower.as_ptr(),
                upper.as_ptr(),
                cfg.yarp.board_period_s,
                err.as_mut_ptr(),
                ERR_LEN,
            )
        };
        if index < 0 {
            return Err(Failure::Runtime(err_text(&err)));
        }
        let m = map.len();
        parts.push(Part {
            index,
            map,
            q: vec![0.0; m],
            dq: vec![0.0; m],
            tau: vec![0.0; m],
            torque_count: 0,
            sent_count: 0,
        });
    }
    for (j, s) in served.iter().enumerate() {
        if !s {
            warn!(
                "plant joint {} is on no [[parts]] board: YARP cannot see it, and it gets 0 N·m in torque mode",
                plant_names[j]
            );
        }
    }

    let mut servers = Vec::new();
    let imu_name = cfg.imu.as_ref().map(|i| (i.name.clone(), i.sensor.clone()));
    let mut entries: Vec<(String, Vec<String>, Option<String>)> = cfg
        .ft_servers
        .iter()
        .map(|s| (s.name.clone(), s.sensors.clone(), None))
        .collect();
    if let Some((name, sensor)) = imu_name {
        entries.push((name, Vec::new(), Some(sensor)));
    }
    for (name, sensors, imu) in &entries {
        let port = cfg.port(name);
        let cport = cstr("server", &port)?;
        let cs: Vec<CString> = sensors
            .iter()
            .map(|s| cstr("sensor", s))
            .collect::<Result<_, _>>()?;
        let ptrs: Vec<*const c_char> = cs.iter().map(|c| c.as_ptr()).collect();
        let cimu = imu.as_deref().map(|s| cstr("sensor", s)).transpose()?;
        // SAFETY: as above; a null IMU name means none.
        let index = unsafe {
            ffi::wbcy_robot_add_sensors(
                dev.0,
                cport.as_ptr(),
                ptrs.as_ptr(),
                ptrs.len() as c_int,
                cimu.as_ref().map_or(std::ptr::null(), |c| c.as_ptr()),
                cfg.yarp.sensors_period_ms as c_int,
                err.as_mut_ptr(),
                ERR_LEN,
            )
        };
        if index < 0 {
            return Err(Failure::Runtime(err_text(&err)));
        }
        servers.push(Server {
            index,
            // Checked by the configuration.
            ft: sensors.iter().filter_map(|s| ft_sensor(s)).collect(),
            imu: imu.is_some(),
            buf: vec![0.0; 6 * sensors.len().max(1)],
        });
    }

    let torque_tx = torque_command(&node, names)
        .map_err(rt)?
        .publisher()
        .map_err(rt)?;
    let torque_notify = torque_event(&node, names).map_err(rt)?.notifier().map_err(rt)?;
    let mut modes = ModeRequester::new(&node, names).map_err(rt)?;
    info!(
        "serving the plant on {} as YARP robot {}: {} part(s), {} sensor server(s)",
        names.robot(),
        cfg.yarp.robot,
        parts.len(),
        servers.len()
    );

    let mut stats = RobotStats::default();
    let mut state = JointState::zeroed();
    let mut have_state = false;
    let mut last_state_at = Instant::now();
    let mut cmd = TorqueCommand::zeroed();
    let mut part_tau = vec![0.0; MAX_PART];
    // Robot time of the latest YARP torque reference; `None` until one came in torque mode.
    let mut torques_at: Option<u64> = None;
    let mut pending_mode: Option<(u64, Option<ControlMode>)> = None;
    let mut hold_requested = false;
    // The parts' references are gathered into one command (`loop.torque_gather_s`) and
    // sent as soon as complete, for the newest plant state: a set that completes after
    // that state's command is out replaces it (a newer `header.seq`, same `state_seq`).
    let mut sent_for: Option<u64> = None;
    // When the first fresh part came since the last command or dropped set.
    let mut fresh_since: Option<u64> = None;
    // When the last command went out, and the interval of the plant's states (stamps).
    let mut sent_at_ns: Option<u64> = None;
    let mut state_interval_ns = 0u64;
    let mut last_stamp_ns: Option<u64> = None;
    let gather_ns = (cfg.timing.torque_gather_s * 1e9) as u64;
    let mut checksum_warned = false;
    let lost = Duration::from_secs_f64(cfg.timing.plant_lost_timeout_s);
    let timeout_ns = (cfg.timing.torque_timeout_s * 1e9) as u64;
    // When the torque timeout was last judged (see `STALL_NS`).
    let mut last_pass_ns: Option<u64> = None;
    let mode_timeout_ns = (cfg.yarp.mode_answer_timeout_s * 1e9) as u64;

    let mut clock = RobotClock::default();
    // Monotonic time of the next torque deadline (the timeout of the latest reference):
    // the wait ends there rather than at the next 1 ms.
    let mut deadline_ns: Option<u64> = None;
    while !stop.load(Ordering::Relaxed) {
        let wait = deadline_ns
            .map(|d| Duration::from_nanos(d.saturating_sub(monotonic_ns())))
            .map_or(Duration::from_millis(1), |d| d.min(Duration::from_millis(1)));
        wake.wait(&state_wait, wait);
        let mono_now = monotonic_ns();
        // SAFETY: a plain C call.
        let yarp_now = unsafe { ffi::wbcy_now() };

        let new_state = state_rx.latest_into(&mut state).map_err(rt)? > 0;
        // The sensors after the state: the plant publishes a tick's F/T and IMU samples
        // before its state, so every sample of the state just read is there now. Read
        // before it, a state published in between would find only the previous tick's
        // samples, and serve them under its own stamp.
        ft_in.poll().map_err(rt)?;
        if let Some(imu) = imu_in.as_mut() {
            imu.poll().map_err(rt)?;
        }
        if new_state {
            if state.n as usize != n || state.names_checksum != info.names_checksum {
                if !checksum_warned {
                    warn!(
                        "a plant state with {} joints / names checksum {:#x} differs from the joint description ({n}, {:#x}): ignored",
                        state.n, state.names_checksum, info.names_checksum
                    );
                    checksum_warned = true;
                }
                continue;
            }
            have_state = true;
            if let Some(t) = last_stamp_ns {
                state_interval_ns = state.header.stamp_ns.saturating_sub(t);
            }
            last_stamp_ns = Some(state.header.stamp_ns);
            last_state_at = Instant::now();
            clock.on_state(robot_time_ns(&state), mono_now);
            stats.states += 1;
            let stamp = yarp_stamp(state.header.stamp_ns, yarp_now, mono_now);
            let vocab = vocab_of(state.mode);
            for p in &mut parts {
                for (k, &j) in p.map.iter().enumerate() {
                    p.q[k] = state.position[j] / DEG;
                    p.dq[k] = state.velocity[j] / DEG;
                    p.tau[k] = state.torque[j];
                }
                // SAFETY: the arrays hold the part's joint count.
                unsafe {
                    ffi::wbcy_robot_part_set_state(
                        dev.0,
                        p.index,
                        p.q.as_ptr(),
                        p.dq.as_ptr(),
                        p.tau.as_ptr(),
                        stamp,
                        vocab,
                    )
                };
            }
            publish_sensors(&dev, &mut servers, &ft_in, imu_in.as_ref(), &state, stamp);
        } else if have_state && last_state_at.elapsed() > lost {
            return Err(Failure::Runtime(format!(
                "no state from the plant on {}/joints/state:o for {:.1} s: the plant stopped",
                names.robot(),
                lost.as_secs_f64()
            )));
        }
        if !have_state {
            continue;
        }

        // Mode requests from YARP: one in flight at a time.
        if pending_mode.is_none() {
            let (mut id, mut vocab) = (0u64, 0 as c_int);
            // SAFETY: plain out-parameters.
            if unsafe { ffi::wbcy_robot_mode_take(&mut id, &mut vocab) } == 1 {
                stats.mode_requests += 1;
                match wbc_mode_of(vocab) {
                    Some(m) => {
                        info!(
                            "YARP asks for {} mode: requesting {m:?} from the plant",
                            vocab_text(vocab)
                        );
                        modes.send(m, mono_now).map_err(rt)?;
                        pending_mode = Some((id, Some(m)));
                    }
                    None => {
                        // SAFETY: plain call.
                        unsafe { ffi::wbcy_robot_mode_answer(id, 0) };
                    }
                }
            }
        }
        if let Some((id, _)) = pending_mode {
            match modes.poll(mono_now, mode_timeout_ns).map_err(rt)? {
                ModePoll::Waiting | ModePoll::Idle => {}
                ModePoll::Answered(m, r) => {
                    if !r.is_accepted() {
                        stats.refused_modes += 1;
                        warn!("the plant refused {m:?} mode (reason {})", r.reason);
                    }
                    // SAFETY: plain call.
                    unsafe { ffi::wbcy_robot_mode_answer(id, r.is_accepted() as c_int) };
                    pending_mode = None;
                    // `hold_requested` stays until a state shows the plant out of torque
                    // mode: until then the timeout still holds and would ask again.
                    if !r.is_accepted() {
                        hold_requested = false;
                    }
                }
                ModePoll::TimedOut(m) | ModePoll::ServerGone(m) => {
                    stats.refused_modes += 1;
                    warn!("no answer from the plant to a {m:?} mode request");
                    // SAFETY: plain call.
                    unsafe { ffi::wbcy_robot_mode_answer(id, 0) };
                    pending_mode = None;
                }
            }
        }

        // Torques: gather every part's references in the plant's order.
        let mut arrived = false;
        let mut fresh_parts = 0usize;
        cmd.tau = [0.0; wbc_ipc::MAX_JOINTS];
        for p in &mut parts {
            let (mut when, mut c) = (0.0, 0u64);
            // SAFETY: `part_tau` holds at least the part's joint count (MAX_PART).
            unsafe { ffi::wbcy_robot_part_torques(dev.0, p.index, part_tau.as_mut_ptr(), &mut when, &mut c) };
            arrived |= c != p.torque_count;
            p.torque_count = c;
            fresh_parts += usize::from(c != p.sent_count);
            for (k, &j) in p.map.iter().enumerate() {
                cmd.tau[j] = part_tau[k];
            }
        }
        let torque_mode = state.mode == ControlMode::Torque as u32;
        let now_robot = clock.now(mono_now);
        deadline_ns = None;
        if !torque_mode {
            hold_requested = false;
            torques_at = None;
            fresh_since = None;
            sent_at_ns = None;
            continue;
        }
        // The timeout counts from the latest reference, or from the switch to torque
        // mode when none came since: the plant may enter torque mode at the first
        // board's request, tens of ms before the YARP controller has seen every board
        // switch and sends its first torques.
        if arrived {
            if let Some(prev) = torques_at {
                let gap = now_robot.saturating_sub(prev);
                stats.longest_gap_ns = stats.longest_gap_ns.max(gap);
                stats.long_gaps += u64::from(gap > timeout_ns / 2);
            }
        }
        if arrived || torques_at.is_none() {
            torques_at = Some(now_robot);
        }
        let Some(at) = torques_at else { continue };
        // After a stall of this process (its loop waits 1 ms at most, so a longer gap is
        // the machine's scheduler, not the controller), YARP's reader threads may not
        // have delivered the references that came meanwhile: the timeout is judged on the
        // next pass, not on this one. Seen on a loaded 2-core machine: the plant moved on
        // 30 ms while this process slept, and its first pass found no new reference.
        let stalled = last_pass_ns.is_some_and(|t| mono_now.saturating_sub(t) > STALL_NS);
        last_pass_ns = Some(mono_now);
        if stalled {
            stats.stalls += 1;
            continue;
        }
        if now_robot.saturating_sub(at) >= timeout_ns {
            // The YARP controller stopped streaming: hold, as a board would.
            if !hold_requested && pending_mode.is_none() {
                stats.torque_timeouts += 1;
                warn!(
                    "no torque reference from YARP for {:.1} ms of robot time in torque mode (the last at {:.4} s): asking the plant for position hold",
                    now_robot.saturating_sub(at) as f64 * 1e-6,
                    at as f64 * 1e-9
                );
                modes.send(ControlMode::Position, mono_now).map_err(rt)?;
                pending_mode = Some((0, Some(ControlMode::Position)));
                hold_requested = true;
            }
            continue;
        }
        deadline_ns = clock.reaches(at + timeout_ns);
        if fresh_parts > 0 && fresh_since.is_none() {
            fresh_since = Some(mono_now);
        }
        // A complete set of fresh references goes out as soon as its last part arrives;
        // a partial one (a controller that streams to some boards only) once the gather
        // window has passed.
        let gathered = fresh_parts == parts.len()
            || fresh_since.is_some_and(|t| mono_now.saturating_sub(t) >= gather_ns);
        let seq = state.header.seq;
        // A set for a state already answered replaces that answer (the plant takes a
        // newer command for the same state).
        stats.replacements += u64::from(gathered && sent_for == Some(seq));
        // Without fresh references, the latest ones again once 1.2 state intervals have
        // passed since the last command: the plant's watchdog stays fed while YARP
        // streams slower than the plant, or after a late set was dropped. A controller
        // that answers every state in time never meets this.
        let keep_alive =
            !gathered && sent_at_ns.is_some_and(|t| mono_now.saturating_sub(t) >= state_interval_ns * 6 / 5);
        if !(gathered || (keep_alive && sent_for != Some(seq))) {
            continue;
        }
        for p in &mut parts {
            p.sent_count = p.torque_count;
        }
        fresh_since = None;
        sent_for = Some(seq);
        sent_at_ns = Some(mono_now);
        stats.keep_alives += u64::from(keep_alive);
        stats.commands += 1;
        cmd.header = Header::now(stats.commands, 0);
        cmd.state_seq = state.header.seq;
        cmd.state_stamp_ns = state.header.stamp_ns;
        cmd.n = state.n;
        cmd.flags = TORQUE_VALID;
        cmd.names_checksum = state.names_checksum;
        torque_tx.publish(&cmd).map_err(rt)?;
        torque_notify.notify().map_err(rt)?;
    }
    Ok(stats)
}

/// A gap between two passes of the robot side's loop longer than this is a stall of the
/// process (the loop waits 1 ms at most), ns.
const STALL_NS: u64 = 5_000_000;

/// The largest part a board may have (the channels' joint count).
const MAX_PART: usize = wbc_ipc::MAX_JOINTS;

/// Writes the F/T and IMU samples of `state`'s tick (the newest when that tick's is
/// missing) into the sensor servers.
fn publish_sensors(
    dev: &Devices,
    servers: &mut [Server],
    ft_in: &FtInputs,
    imu_in: Option<&ImuInputs>,
    state: &JointState,
    stamp: f64,
) {
    let seq = state.header.seq;
    for s in servers.iter_mut() {
        for (i, &f) in s.ft.iter().enumerate() {
            if let Some(m) = ft_in.get(f, seq).or_else(|| ft_in.latest(f)) {
                s.buf[6 * i..6 * i + 6].copy_from_slice(&m.wrench);
            }
        }
        let mut imu = None;
        if s.imu {
            if let Some(m) = imu_in.and_then(|i| i.get(seq)) {
                let q = m.orientation_xyzw;
                let (r, p, y) = quaternion_to_rpy(q);
                imu = Some((
                    [r / DEG, p / DEG, y / DEG],
                    m.angular_velocity.map(|w| w / DEG),
                    m.linear_acceleration,
                ));
            }
        }
        let (rpy, gyro, acc) = match &imu {
            Some((r, g, a)) => (r.as_ptr(), g.as_ptr(), a.as_ptr()),
            None => (std::ptr::null(), std::ptr::null(), std::ptr::null()),
        };
        if s.ft.is_empty() && imu.is_none() {
            continue;
        }
        // SAFETY: `buf` holds 6 per sensor; the IMU arrays 3 each or null.
        unsafe {
            ffi::wbcy_robot_sensors_set(
                dev.0,
                s.index,
                s.buf.as_ptr(),
                s.ft.len() as c_int,
                rpy,
                gyro,
                acc,
                stamp,
            )
        };
    }
}

#[cfg(test)]
mod tests {
    use super::RobotClock;

    const MS: u64 = 1_000_000;

    #[test]
    fn the_robot_clock_runs_between_states_at_the_plants_rate_and_stops_with_it() {
        let mut c = RobotClock::default();
        // Before two states it cannot run: it stays at the state's time.
        c.on_state(100 * MS, 5_000 * MS);
        assert_eq!(c.now(5_004 * MS), 100 * MS);
        assert_eq!(c.reaches(101 * MS), None);
        // A plant at half real time: 10 ms of robot time per 20 ms.
        c.on_state(110 * MS, 5_020 * MS);
        assert_eq!(c.now(5_020 * MS), 110 * MS);
        assert_eq!(c.now(5_026 * MS), 113 * MS);
        // Never more than one state interval ahead: a plant that stops stops the clock.
        assert_eq!(c.now(5_100 * MS), 120 * MS);
        // Robot time 115 ms comes 10 ms of monotonic time after the state was read.
        assert_eq!(c.reaches(115 * MS), Some(5_030 * MS));
        assert_eq!(c.reaches(125 * MS), None, "beyond the next state");
        // A burst read after a stall: the rate is bounded by real time.
        c.on_state(120 * MS, 5_021 * MS);
        assert_eq!(c.now(5_023 * MS), 122 * MS);
    }
}
