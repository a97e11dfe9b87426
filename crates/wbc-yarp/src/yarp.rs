//! [`Robot`] over YARP: a `remotecontrolboardremapper` over the configured joints and a
//! `multipleanalogsensorsclient` per sensor server, through the C++ shim (`shim/`).

use std::collections::BTreeMap;
use std::ffi::{c_char, c_int, CStr, CString};
use std::time::Duration;

use tracing::{info, warn};
use wbc_config::KeyError;
use wbc_ipc::ControlMode;

use crate::config::BridgeConfig;
use crate::ffi;
use crate::robot::{ImuSample, JointMode, Robot, RobotError, RobotStamp, DEG};

/// Why the robot could not be opened: a configuration that does not match the robot
/// (exit status 2) or a robot that is not there (exit status 1).
#[derive(Debug)]
pub enum OpenError {
    Config(KeyError),
    Robot(String),
}

const ERR_LEN: usize = 512;

/// The limits advertised for a joint whose boards report none, rad.
pub const UNKNOWN_LIMIT_RAD: f64 = 2.0 * std::f64::consts::PI;

/// An error buffer on the stack and the message in it.
struct ErrBuf([u8; ERR_LEN]);

impl ErrBuf {
    fn new() -> Self {
        Self([0; ERR_LEN])
    }
    fn ptr(&mut self) -> *mut c_char {
        self.0.as_mut_ptr().cast()
    }
    fn text(&self) -> String {
        CStr::from_bytes_until_nul(&self.0)
            .map(|c| c.to_string_lossy().into_owned())
            .unwrap_or_else(|_| String::from_utf8_lossy(&self.0).into_owned())
    }
}

fn cstring(what: &str, s: &str) -> Result<CString, OpenError> {
    CString::new(s).map_err(|_| OpenError::Robot(format!("{what} `{s}` contains a NUL byte")))
}

/// YARP's control-mode vocabulary (`yarp::os::createVocab32`).
const fn vocab(s: &[u8]) -> i32 {
    let mut v: u32 = 0;
    let mut i = 0;
    while i < s.len() {
        v |= (s[i] as u32) << (8 * i);
        i += 1;
    }
    v as i32
}
pub(crate) const CM_IDLE: i32 = vocab(b"idl");
pub(crate) const CM_FORCE_IDLE: i32 = vocab(b"fidl");
pub(crate) const CM_TORQUE: i32 = vocab(b"torq");
pub(crate) const CM_POSITION: i32 = vocab(b"pos");
pub(crate) const CM_POSITION_DIRECT: i32 = vocab(b"posd");
const CM_MIXED: i32 = vocab(b"mix");

/// A vocabulary as its letters (`hwfa`), for messages.
pub fn vocab_text(v: i32) -> String {
    v.to_le_bytes()
        .iter()
        .take_while(|&&b| b != 0)
        .map(|&b| if b.is_ascii_graphic() { b as char } else { '?' })
        .collect()
}

fn joint_mode(v: i32) -> JointMode {
    match v {
        CM_IDLE | CM_FORCE_IDLE => JointMode::Idle,
        CM_TORQUE => JointMode::Torque,
        // Position direct and mixed hold a position too: what wbc calls position.
        CM_POSITION | CM_POSITION_DIRECT | CM_MIXED => JointMode::Position,
        other => JointMode::Other(other),
    }
}

struct FtSource {
    server: usize,
    index: c_int,
}

struct ImuSource {
    server: usize,
    orientation: c_int,
    gyro: c_int,
    accelerometer: c_int,
}

pub struct YarpRobot {
    board: *mut ffi::Board,
    /// Each board's `stateExt:o`, read whole: the joint state comes from these, not from
    /// the remapper's getters.
    states: Vec<BoardState>,
    /// Age after which a board's last message counts as missing, s.
    stream_timeout_s: f64,
    /// An eventfd every board's reader adds to when a message arrives.
    wake: wbc_rt::EventFd,
    /// When the newest message of the last joint read arrived, `CLOCK_MONOTONIC` ns.
    arrival_ns: Option<u64>,
    sensors: Vec<*mut ffi::Sensors>,
    ft: Vec<FtSource>,
    imu: Option<ImuSource>,
    n: usize,
    /// Scratch in YARP's units (deg), so that no tick allocates.
    scratch: Vec<f64>,
    pub lower_rad: Vec<f64>,
    pub upper_rad: Vec<f64>,
}

/// One board's state stream and where its axes go in wbc's joint order.
struct BoardState {
    reader: *mut ffi::StateReader,
    remote: String,
    /// (wbc joint index, board axis index) of each controlled joint on this board.
    map: Vec<(usize, usize)>,
    /// The board's last message, every axis, YARP units: sized at open.
    q: Vec<f64>,
    dq: Vec<f64>,
    tau: Vec<f64>,
    modes: Vec<c_int>,
}

/// `attempts` tries of `f`, `delay` apart; the last error if all fail.
fn retry<T>(
    attempts: u32,
    delay: Duration,
    what: &str,
    mut f: impl FnMut() -> Result<T, String>,
) -> Result<T, String> {
    let mut last = String::new();
    for k in 1..=attempts {
        match f() {
            Ok(v) => return Ok(v),
            Err(e) => {
                if k < attempts {
                    warn!("{what}: attempt {k} of {attempts} failed: {e}; retrying in {delay:?}");
                    std::thread::sleep(delay);
                }
                last = e;
            }
        }
    }
    Err(format!("{last} (after {attempts} attempts)"))
}

impl YarpRobot {
    /// Joins the YARP network, checks every configured joint on its board by name, opens
    /// the remapper and the sensor servers.
    pub fn open(cfg: &BridgeConfig) -> Result<Self, OpenError> {
        let y = &cfg.yarp;
        let attempts = y.open_attempts;
        let delay = Duration::from_secs_f64(y.open_retry_delay_s);
        retry(attempts, delay, "YARP name server", || {
            let mut err = ErrBuf::new();
            // SAFETY: the buffer outlives the call and its length is given.
            if unsafe { ffi::wbcy_network_init(y.name_server_timeout_s, err.ptr(), ERR_LEN) } == 1 {
                Ok(())
            } else {
                Err(err.text())
            }
        })
        .map_err(OpenError::Robot)?;

        // Each board on its own first: its axis names, to report a missing board or joint
        // by name (the remapper only says that it failed), and to place its state's axes.
        let names = cfg.joint_names();
        let mut board_axes = Vec::with_capacity(cfg.boards.len());
        for (i, b) in cfg.boards.iter().enumerate() {
            let remote = cstring("board", &b.remote)?;
            let local = cstring("port", &format!("{}/probe{i}", y.local_prefix))?;
            let axes = retry(attempts, delay, &format!("board {}", b.remote), || {
                let mut err = ErrBuf::new();
                let mut names = vec![0u8; 64 * 64];
                let mut count: c_int = 0;
                // SAFETY: NUL-terminated strings and buffers that outlive the call, lengths given.
                let ok = unsafe {
                    ffi::wbcy_board_axes(
                        remote.as_ptr(),
                        local.as_ptr(),
                        y.stream_timeout_s,
                        names.as_mut_ptr().cast(),
                        names.len(),
                        &mut count,
                        err.ptr(),
                        ERR_LEN,
                    )
                };
                if ok != 1 {
                    return Err(err.text());
                }
                Ok(names
                    .split(|&c| c == 0)
                    .take(count.max(0) as usize)
                    .map(|s| String::from_utf8_lossy(s).into_owned())
                    .collect::<Vec<_>>())
            })
            .map_err(OpenError::Robot)?;
            for (k, j) in b.joints.iter().enumerate() {
                if !axes.contains(j) {
                    return Err(OpenError::Config(KeyError::new(
                        format!("boards[{i}].joints[{k}]"),
                        format!(
                            "joint `{j}` is not an axis of board {} (its axes: {})",
                            b.remote,
                            axes.join(", ")
                        ),
                    )));
                }
            }
            info!(
                "board {}: {} axes, {} controlled",
                b.remote,
                axes.len(),
                b.joints.len()
            );
            board_axes.push(axes);
        }

        let n = names.len();
        let joints: Vec<CString> = names
            .iter()
            .map(|j| cstring("joint", j))
            .collect::<Result<_, _>>()?;
        let remotes: Vec<CString> = cfg
            .boards
            .iter()
            .map(|b| cstring("board", &b.remote))
            .collect::<Result<_, _>>()?;
        let joint_ptrs: Vec<*const c_char> = joints.iter().map(|c| c.as_ptr()).collect();
        let remote_ptrs: Vec<*const c_char> = remotes.iter().map(|c| c.as_ptr()).collect();
        let local = cstring("port", &y.local_prefix)?;
        let carrier = cstring("carrier", &y.carrier)?;
        let board = retry(attempts, delay, "remotecontrolboardremapper", || {
            let mut err = ErrBuf::new();
            // SAFETY: arrays of NUL-terminated strings that outlive the call, counts given.
            let b = unsafe {
                ffi::wbcy_board_open(
                    joint_ptrs.as_ptr(),
                    n as c_int,
                    remote_ptrs.as_ptr(),
                    remote_ptrs.len() as c_int,
                    local.as_ptr(),
                    carrier.as_ptr(),
                    y.stream_timeout_s,
                    err.ptr(),
                    ERR_LEN,
                )
            };
            if b.is_null() {
                Err(err.text())
            } else {
                Ok(b)
            }
        })
        .map_err(OpenError::Robot)?;
        let mut robot = YarpRobot {
            board,
            states: Vec::with_capacity(cfg.boards.len()),
            stream_timeout_s: y.stream_timeout_s,
            wake: wbc_rt::EventFd::new()
                .map_err(|e| OpenError::Robot(format!("cannot create the wake-up eventfd: {e}")))?,
            arrival_ns: None,
            sensors: Vec::new(),
            ft: Vec::new(),
            imu: None,
            n,
            scratch: vec![0.0; n],
            lower_rad: vec![0.0; n],
            upper_rad: vec![0.0; n],
        };
        {
            let mut err = ErrBuf::new();
            let mut missing: c_int = 0;
            // SAFETY: both arrays have n entries; the board is open.
            let ok = unsafe {
                ffi::wbcy_board_limits(
                    robot.board,
                    robot.lower_rad.as_mut_ptr(),
                    robot.upper_rad.as_mut_ptr(),
                    &mut missing,
                    err.ptr(),
                    ERR_LEN,
                )
            };
            if ok != 1 {
                return Err(OpenError::Robot(err.text()));
            }
            let mut unknown = Vec::new();
            for (i, j) in names.iter().enumerate() {
                let (l, u) = (&mut robot.lower_rad[i], &mut robot.upper_rad[i]);
                if l.is_nan() || u.is_nan() || *l > *u {
                    // No range from the boards: advertised as a full turn each way, and
                    // not judged for FAULT_POSITION_LIMIT (the boards keep their own).
                    unknown.push(*j);
                    (*l, *u) = (-UNKNOWN_LIMIT_RAD, UNKNOWN_LIMIT_RAD);
                } else {
                    *l *= DEG;
                    *u *= DEG;
                }
            }
            if !unknown.is_empty() {
                warn!(
                    "the boards give no position limits for {}: advertised as ±{UNKNOWN_LIMIT_RAD:.3} rad",
                    unknown.join(", ")
                );
            }
        }

        // Each board's state stream, read whole (see `read_joints`).
        let wake_fd = robot.wake.raw();
        let local_prefix = cstring("port", &y.local_prefix)?;
        for ((i, b), axes) in cfg.boards.iter().enumerate().zip(&board_axes) {
            let map = b
                .joints
                .iter()
                .map(|j| {
                    let wbc = names.iter().position(|n| n == j);
                    let axis = axes.iter().position(|a| a == j);
                    // Both exist: the names come from this board's joints, checked above.
                    (wbc.unwrap_or(0), axis.unwrap_or(0))
                })
                .collect();
            let remote = cstring("board", &b.remote)?;
            let local = cstring("port", &format!("{}/board{i}/stateExt:i", y.local_prefix))?;
            let reader = retry(attempts, delay, &format!("board {} stateExt:o", b.remote), || {
                let mut err = ErrBuf::new();
                // SAFETY: NUL-terminated strings that outlive the call; the buffer's length is given.
                let r = unsafe {
                    ffi::wbcy_state_open(
                        remote.as_ptr(),
                        local.as_ptr(),
                        carrier.as_ptr(),
                        axes.len() as c_int,
                        wake_fd,
                        err.ptr(),
                        ERR_LEN,
                    )
                };
                if r.is_null() {
                    Err(err.text())
                } else {
                    Ok(r)
                }
            })
            .map_err(OpenError::Robot)?;
            robot.states.push(BoardState {
                reader,
                remote: b.remote.clone(),
                map,
                q: vec![0.0; axes.len()],
                dq: vec![0.0; axes.len()],
                tau: vec![0.0; axes.len()],
                modes: vec![0; axes.len()],
            });
            // The remapper's own copy of this stream is not read (see the shim).
            // SAFETY: NUL-terminated strings that outlive the call.
            if unsafe { ffi::wbcy_board_drop_stream(remote.as_ptr(), local_prefix.as_ptr()) } != 1 {
                warn!(
                    "board {}: the remapper's own state stream could not be disconnected: it stays (only extra load)",
                    b.remote
                );
            }
        }

        // One client per sensor server, shared by the sensors on it.
        let mut servers: BTreeMap<String, usize> = BTreeMap::new();
        let mut open_server = |robot: &mut YarpRobot, remote: &str| -> Result<usize, OpenError> {
            if let Some(&s) = servers.get(remote) {
                return Ok(s);
            }
            let k = robot.sensors.len();
            let c_remote = cstring("sensor server", remote)?;
            let c_local = cstring("port", &format!("{}/sensors{k}", y.local_prefix))?;
            let s = retry(attempts, delay, &format!("sensor server {remote}"), || {
                let mut err = ErrBuf::new();
                // SAFETY: NUL-terminated strings that outlive the call.
                let s = unsafe {
                    ffi::wbcy_sensors_open(
                        c_remote.as_ptr(),
                        c_local.as_ptr(),
                        y.stream_timeout_s,
                        err.ptr(),
                        ERR_LEN,
                    )
                };
                if s.is_null() {
                    Err(err.text())
                } else {
                    Ok(s)
                }
            })
            .map_err(OpenError::Robot)?;
            robot.sensors.push(s);
            servers.insert(remote.to_string(), k);
            Ok(k)
        };
        for (i, f) in cfg.ft.iter().enumerate() {
            let server = open_server(&mut robot, &f.remote)?;
            let index = robot.check_sensor(
                server,
                ffi::FT,
                "six-axis F/T sensor",
                &format!("ft[{i}]"),
                &f.remote,
                f.index,
                f.name.as_deref(),
            )?;
            robot.ft.push(FtSource { server, index });
        }
        if let Some(imu) = &cfg.imu {
            let server = open_server(&mut robot, &imu.remote)?;
            let r = &imu.remote;
            let orientation = robot.check_sensor(
                server,
                ffi::ORIENTATION,
                "orientation sensor",
                "imu.orientation_index",
                r,
                imu.orientation_index,
                None,
            )?;
            let gyro = robot.check_sensor(
                server,
                ffi::GYRO,
                "gyroscope",
                "imu.gyro_index",
                r,
                imu.gyro_index,
                None,
            )?;
            let accelerometer = robot.check_sensor(
                server,
                ffi::ACCELEROMETER,
                "accelerometer",
                "imu.accelerometer_index",
                r,
                imu.accelerometer_index,
                None,
            )?;
            robot.imu = Some(ImuSource {
                server,
                orientation,
                gyro,
                accelerometer,
            });
        }
        Ok(robot)
    }

    /// The sensor `index` of `kind` exists on the server (and has the name `name`).
    fn check_sensor(
        &self,
        server: usize,
        kind: c_int,
        what: &str,
        key: &str,
        remote: &str,
        index: u32,
        name: Option<&str>,
    ) -> Result<c_int, OpenError> {
        let s = self.sensors[server];
        // SAFETY: an open sensor client.
        let count = unsafe { ffi::wbcy_sensors_count(s, kind) };
        if index >= count.max(0) as u32 {
            return Err(OpenError::Config(KeyError::new(
                key,
                format!("sensor server {remote} has {count} {what}(s), no index {index}"),
            )));
        }
        let index = index as c_int;
        if let Some(expected) = name {
            let mut out = ErrBuf::new();
            // SAFETY: an open sensor client; the buffer's length is given.
            unsafe { ffi::wbcy_sensors_name(s, kind, index, out.ptr(), ERR_LEN) };
            let got = out.text();
            if got != expected {
                return Err(OpenError::Config(KeyError::new(
                    format!("{key}.name"),
                    format!("{what} {index} of {remote} is `{got}`, not `{expected}`"),
                )));
            }
        }
        Ok(index)
    }

    fn board_call(
        &mut self,
        f: impl FnOnce(*mut ffi::Board, *mut c_char) -> c_int,
    ) -> Result<(), RobotError> {
        let mut err = ErrBuf::new();
        if f(self.board, err.ptr()) == 1 {
            Ok(())
        } else {
            Err(RobotError(err.text()))
        }
    }

    fn read_sensor(
        &mut self,
        server: usize,
        kind: c_int,
        index: c_int,
        out: &mut [f64],
    ) -> Result<RobotStamp, RobotError> {
        let mut err = ErrBuf::new();
        let mut stamp = 0.0;
        // SAFETY: `out` holds the 6 (F/T) or 3 values the shim writes; the client is open.
        let ok = unsafe {
            ffi::wbcy_sensors_read(
                self.sensors[server],
                kind,
                index,
                out.as_mut_ptr(),
                &mut stamp,
                err.ptr(),
                ERR_LEN,
            )
        };
        if ok != 1 {
            return Err(RobotError(err.text()));
        }
        Ok((stamp > 0.0).then_some(stamp))
    }

    /// The position limits read from the boards, rad.
    pub fn limits(&self) -> (&[f64], &[f64]) {
        (&self.lower_rad, &self.upper_rad)
    }
}

impl Drop for YarpRobot {
    fn drop(&mut self) {
        // SAFETY: each handle came from its open function and is closed once.
        unsafe {
            for s in self.sensors.drain(..) {
                ffi::wbcy_sensors_close(s);
            }
            for s in self.states.drain(..) {
                ffi::wbcy_state_close(s.reader);
            }
            ffi::wbcy_board_close(self.board);
            ffi::wbcy_network_fini();
        }
    }
}

impl Robot for YarpRobot {
    fn now(&self) -> f64 {
        // SAFETY: no arguments.
        unsafe { ffi::wbcy_now() }
    }

    fn read_joints(
        &mut self,
        q: &mut [f64],
        dq: &mut [f64],
        tau: &mut [f64],
    ) -> Result<RobotStamp, RobotError> {
        assert!(q.len() == self.n && dq.len() == self.n && tau.len() == self.n);
        // The oldest board's stamp: a new state once every board has delivered a new
        // sample, so that a state never joins one board's new sample to another's
        // previous one. A board without stamps makes the state unstamped.
        let mut stamp = f64::INFINITY;
        let mut arrival: u64 = 0;
        self.arrival_ns = None;
        for b in &mut self.states {
            let mut err = ErrBuf::new();
            let (mut s, mut age, mut at) = (0.0, 0.0, 0);
            // SAFETY: the board's arrays have its axis count, which the reader was opened
            // with; the reader is open.
            let ok = unsafe {
                ffi::wbcy_state_read(
                    b.reader,
                    b.q.as_mut_ptr(),
                    b.dq.as_mut_ptr(),
                    b.tau.as_mut_ptr(),
                    &mut s,
                    &mut age,
                    &mut at,
                    err.ptr(),
                    ERR_LEN,
                )
            };
            if ok != 1 {
                return Err(RobotError(err.text()));
            }
            arrival = arrival.max(at);
            if age > self.stream_timeout_s {
                return Err(RobotError(format!(
                    "control board {}: no message on its stateExt:o for {age:.3} s (timeout {} s)",
                    b.remote, self.stream_timeout_s
                )));
            }
            for &(j, a) in &b.map {
                q[j] = b.q[a] * DEG;
                dq[j] = b.dq[a] * DEG;
                tau[j] = b.tau[a];
            }
            stamp = if s > 0.0 { stamp.min(s) } else { 0.0 };
        }
        self.arrival_ns = (arrival > 0).then_some(arrival);
        Ok((stamp > 0.0 && stamp.is_finite()).then_some(stamp))
    }

    fn read_modes(&mut self, out: &mut [JointMode]) -> Result<(), RobotError> {
        // From the boards' state messages, as the joints (the remapper's getters read a
        // stream the bridge disconnected).
        for b in &mut self.states {
            let mut err = ErrBuf::new();
            // SAFETY: `modes` has the board's axis count; the reader is open.
            if unsafe { ffi::wbcy_state_modes(b.reader, b.modes.as_mut_ptr(), err.ptr(), ERR_LEN) } != 1 {
                return Err(RobotError(err.text()));
            }
            for &(j, a) in &b.map {
                out[j] = joint_mode(b.modes[a]);
            }
        }
        Ok(())
    }

    fn set_mode(&mut self, mode: ControlMode) -> Result<(), RobotError> {
        let v = match mode {
            ControlMode::Idle => CM_IDLE,
            ControlMode::Position => CM_POSITION,
            ControlMode::Torque => CM_TORQUE,
        };
        // SAFETY: an open board.
        self.board_call(|b, e| unsafe { ffi::wbcy_board_set_modes(b, v, e, ERR_LEN) })
    }

    fn set_torques(&mut self, tau: &[f64]) -> Result<(), RobotError> {
        assert_eq!(tau.len(), self.n);
        // SAFETY: n entries (asserted).
        self.board_call(|b, e| unsafe { ffi::wbcy_board_set_torques(b, tau.as_ptr(), e, ERR_LEN) })
    }

    fn hold(&mut self, q: &[f64]) -> Result<(), RobotError> {
        assert_eq!(q.len(), self.n);
        for (s, &v) in self.scratch.iter_mut().zip(q) {
            *s = v / DEG;
        }
        let ptr = self.scratch.as_ptr();
        // SAFETY: n entries.
        self.board_call(|b, e| unsafe { ffi::wbcy_board_hold(b, ptr, e, ERR_LEN) })
    }

    fn read_ft(&mut self, k: usize, out: &mut [f64; 6]) -> Result<RobotStamp, RobotError> {
        let (server, index) = (self.ft[k].server, self.ft[k].index);
        self.read_sensor(server, ffi::FT, index, out)
    }

    fn read_imu(&mut self, out: &mut ImuSample) -> Result<RobotStamp, RobotError> {
        let Some(imu) = &self.imu else {
            return Err(RobotError("no IMU configured".into()));
        };
        let (server, o, g, a) = (imu.server, imu.orientation, imu.gyro, imu.accelerometer);
        let mut rpy = [0.0; 3];
        let stamp = self.read_sensor(server, ffi::ORIENTATION, o, &mut rpy)?;
        self.read_sensor(server, ffi::GYRO, g, &mut out.angular_velocity)?;
        self.read_sensor(server, ffi::ACCELEROMETER, a, &mut out.linear_acceleration)?;
        out.orientation_xyzw = crate::robot::rpy_to_quaternion(rpy[0] * DEG, rpy[1] * DEG, rpy[2] * DEG);
        for w in &mut out.angular_velocity {
            *w *= DEG;
        }
        Ok(stamp)
    }

    fn wake_fd(&self) -> Option<std::os::fd::RawFd> {
        Some(self.wake.raw())
    }

    fn take_wake(&mut self) -> bool {
        self.wake.take()
    }

    fn joints_arrival_ns(&self) -> Option<u64> {
        self.arrival_ns
    }

    fn lost_board(&mut self) -> Option<String> {
        let mut out = ErrBuf::new();
        // SAFETY: an open board; the buffer's length is given.
        unsafe { ffi::wbcy_board_missing(self.board, out.ptr(), ERR_LEN) };
        let s = out.text();
        (!s.is_empty()).then_some(s)
    }
}

/// Whether `port` is registered and answers (tests and tools).
pub fn port_exists(port: &str) -> bool {
    CString::new(port)
        .map(|c| {
            // SAFETY: a NUL-terminated string.
            unsafe { ffi::wbcy_port_exists(c.as_ptr()) == 1 }
        })
        .unwrap_or(false)
}
