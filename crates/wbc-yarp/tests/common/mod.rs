//! A private YARP network per test (its own name server on its own port, its own
//! yarp.conf), fake boards and IMU from the real YARP binaries, the bridge process, and a
//! small controller over the wbc channels.
#![allow(dead_code)]

use std::io::Write;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use wbc_ipc::{
    create_node, imu_measure, joint_info, joint_state, state_event, torque_command, torque_event,
    ChannelNames, Header, ImuMeasure, IpcNode, JointInfo, JointState, ModeClient, Notify, Rx, TorqueCommand,
    Tx, Wait, TORQUE_VALID,
};

/// YARP gives degrees, wbc radians.
pub const DEG: f64 = std::f64::consts::PI / 180.0;
/// The iCub's leg boards, in their axis order.
pub const LEFT_LEG: [&str; 6] = [
    "l_hip_pitch",
    "l_hip_roll",
    "l_hip_yaw",
    "l_knee",
    "l_ankle_pitch",
    "l_ankle_roll",
];
pub const RIGHT_LEG: [&str; 6] = [
    "r_hip_pitch",
    "r_hip_roll",
    "r_hip_yaw",
    "r_knee",
    "r_ankle_pitch",
    "r_ankle_roll",
];

/// The YARP install the crate was built against, or `None` (with the reason printed) when
/// it was built without YARP: the caller then skips.
pub fn yarp_prefix() -> Option<PathBuf> {
    match option_env!("WBC_YARP_BUILT_PREFIX") {
        Some(p) => Some(PathBuf::from(p)),
        None => {
            eprintln!(
                "SKIPPED: wbc-yarp was built without YARP (WBC_YARP_PREFIX unset at build time); \
                 run `eval \"$(scripts/yarp --print-env)\"` and rebuild to run the YARP tests"
            );
            None
        }
    }
}

/// A free TCP port with room above it: YARP's name server hands its ports out upwards
/// from its own. Below 32768, Linux's first ephemeral port: an outgoing connection of any
/// process could otherwise take a port the name server hands out.
fn free_base_port() -> u16 {
    static N: AtomicU64 = AtomicU64::new(0);
    let seed =
        (std::process::id() as u64).wrapping_mul(2654435761) ^ (N.fetch_add(1, Ordering::Relaxed) * 7919);
    for k in 0..200u64 {
        let base = 20000 + ((seed + k * 131) % 60) as u16 * 200;
        if (0..40).all(|i| TcpListener::bind(("127.0.0.1", base + i)).is_ok()) {
            return base;
        }
    }
    panic!("no free port range for a YARP name server");
}

pub struct Yarp {
    pub prefix: PathBuf,
    pub dir: PathBuf,
    pub port: u16,
    server: Option<Child>,
    devices: Vec<(String, Child)>,
    /// SCHED_FIFO priority for the processes that stand for the robot's hardware (the
    /// plant and the robot side), `None`: the normal scheduler. See [`fifo`].
    pub hardware_priority: Option<i32>,
}

/// Makes `cmd`'s process (and every thread it starts) run on SCHED_FIFO at `priority`
/// when this process may; else it runs as it would have. On a real robot the boards
/// and their servers are other machines: a closed loop on one shared 2-core machine has
/// them starved for tens of ms now and then by the bridge and the controller (which run
/// at a real-time priority, as on the robot), and their own timeouts fire.
pub fn fifo(cmd: &mut Command, priority: i32) {
    use std::os::unix::process::CommandExt;
    // SAFETY: only an async-signal-safe system call between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            let param = libc::sched_param {
                sched_priority: priority,
            };
            let _ = libc::sched_setscheduler(0, libc::SCHED_FIFO, &param);
            Ok(())
        });
    }
}

impl Yarp {
    /// A name server of its own; `None` when built without YARP.
    pub fn start(tag: &str) -> Option<Self> {
        let prefix = yarp_prefix()?;
        static COUNT: AtomicU64 = AtomicU64::new(0);
        let dir = std::env::temp_dir().join(format!(
            "wbc-yarp-test-{}-{}-{tag}",
            std::process::id(),
            COUNT.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(dir.join("conf")).unwrap();
        std::fs::create_dir_all(dir.join("data")).unwrap();
        let y = Yarp {
            prefix,
            dir,
            port: free_base_port(),
            server: None,
            devices: Vec::new(),
            hardware_priority: None,
        };
        let out = y
            .cmd("yarp")
            .args(["conf", "127.0.0.1", &y.port.to_string()])
            .output()
            .unwrap();
        assert!(out.status.success(), "yarp conf: {out:?}");
        Some(y)
    }

    /// Starts the name server and waits until it answers.
    pub fn with_server(mut self) -> Self {
        let log = std::fs::File::create(self.dir.join("yarpserver.log")).unwrap();
        let child = self
            .cmd("yarpserver")
            // --read: the yarp.conf above; --socket: its port (else 10000). Never --write/--ip.
            .args([
                "--read",
                "--portdb",
                ":memory:",
                "--subdb",
                ":memory:",
                "--socket",
                &self.port.to_string(),
            ])
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .expect("yarpserver starts");
        self.server = Some(child);
        let deadline = Instant::now() + Duration::from_secs(20);
        while !self
            .cmd("yarp")
            .args(["exists", "/root"])
            .output()
            .unwrap()
            .status
            .success()
        {
            assert!(
                Instant::now() < deadline,
                "yarpserver did not come up: {}",
                self.file("yarpserver.log")
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        self
    }

    /// A command of the YARP install with this test's network.
    pub fn cmd(&self, bin: &str) -> Command {
        let mut c = Command::new(self.prefix.join("bin").join(bin));
        c.env("YARP_CONFIG_HOME", self.dir.join("conf"))
            .env("YARP_DATA_HOME", self.dir.join("data"))
            .env("YARP_DATA_DIRS", self.prefix.join("share/yarp"))
            .env("LD_LIBRARY_PATH", self.prefix.join("lib"))
            .stdin(Stdio::null());
        c
    }

    pub fn file(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.join(name)).unwrap_or_default()
    }

    fn device(&mut self, key: &str, args: &[&str], wait_for: &str) {
        let file = format!("{}.log", key.trim_start_matches('/').replace('/', "_"));
        let log = std::fs::File::create(self.dir.join(file)).unwrap();
        let mut c = self.cmd("yarpdev");
        if let Some(p) = self.hardware_priority {
            fifo(&mut c, p);
        }
        let child = c
            .args(args)
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .expect("yarpdev starts");
        self.devices.push((key.to_string(), child));
        self.wait_port(wait_for, Duration::from_secs(20));
    }

    /// A fakeMotionControl board `name` with these axes.
    pub fn board(&mut self, name: &str, axes: &[&str]) {
        let n = axes.len().to_string();
        let mut args = vec![
            "--device",
            "controlBoard_nws_yarp",
            "--subdevice",
            "fakeMotionControl",
            "--name",
            name,
            "--period",
            "0.01",
            "--GENERAL::Joints",
            &n,
            "--GENERAL::AxisName",
        ];
        args.extend_from_slice(axes);
        let wait = format!("{name}/stateExt:o");
        self.device(name, &args, &wait);
    }

    /// A fakeIMU behind a multipleanalogsensorsserver `name`.
    pub fn imu(&mut self, name: &str) {
        let wait = format!("{name}/measures:o");
        self.device(
            name,
            &[
                "--device",
                "multipleanalogsensorsserver",
                "--subdevice",
                "fakeIMU",
                "--name",
                name,
                "--period",
                "10",
            ],
            &wait,
        );
    }

    /// Kills the device `name` (SIGKILL: a board that dies).
    pub fn kill(&mut self, name: &str) {
        if let Some(k) = self.devices.iter().position(|(n, _)| n == name) {
            let (_, mut c) = self.devices.remove(k);
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    pub fn exists(&self, port: &str) -> bool {
        self.cmd("yarp")
            .args(["exists", port])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
    }

    pub fn wait_port(&self, port: &str, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        while !self.exists(port) {
            assert!(Instant::now() < deadline, "port {port} did not appear");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// One `yarp rpc PORT` exchange; the reply's text.
    pub fn rpc(&self, port: &str, line: &str) -> String {
        let mut child = self
            .cmd("yarp")
            .args(["rpc", port])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        child
            .stdin
            .take()
            .unwrap()
            .write_all(format!("{line}\n").as_bytes())
            .unwrap();
        let out = child.wait_with_output().unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// The YARP control mode of joint `j` of `board` as its vocabulary (`torq`, `pos`).
    pub fn board_mode(&self, board: &str, j: usize) -> String {
        let reply = self.rpc(&format!("{board}/rpc:i"), &format!("get icmd cmod {j}"));
        // "Response: [is] [icmd] [cmod] 3 [torq] [ok]"-like: the vocabulary after the index.
        reply
            .split_whitespace()
            .skip_while(|w| *w != j.to_string())
            .nth(1)
            .map(|w| w.trim_matches(|c| c == '[' || c == ']').to_string())
            .unwrap_or_else(|| format!("<no mode in {reply:?}>"))
    }

    /// Every registered port name.
    pub fn ports(&self) -> Vec<String> {
        let out = self.cmd("yarp").args(["name", "list"]).output().unwrap();
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter_map(|l| {
                l.strip_prefix("registration name ")
                    .and_then(|r| r.split_whitespace().next())
            })
            .map(str::to_string)
            .collect()
    }

    /// Writes `config` and starts `wbc-yarp bridge` on it.
    pub fn bridge(&self, config: &str) -> Bridge {
        let path = self.dir.join("bridge.toml");
        std::fs::write(&path, config).unwrap();
        let log = std::fs::File::create(self.dir.join("bridge.log")).unwrap();
        let child = self
            .cmd("yarp")
            .get_envs()
            .fold(Command::new(env!("CARGO_BIN_EXE_wbc-yarp")), |mut c, (k, v)| {
                if let Some(v) = v {
                    c.env(k, v);
                }
                c
            })
            .arg("bridge")
            .arg("--config")
            .arg(&path)
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .expect("wbc-yarp starts");
        Bridge {
            child,
            log: self.dir.join("bridge.log"),
        }
    }
}

impl Drop for Yarp {
    fn drop(&mut self) {
        // Devices before the name server (they unregister); their exit status is not
        // judged (fakeMotionControl sometimes crashes on the way out).
        for (_, mut c) in self.devices.drain(..) {
            let _ = c.kill();
            let _ = c.wait();
        }
        if let Some(mut s) = self.server.take() {
            let _ = s.kill();
            let _ = s.wait();
        }
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        } else {
            eprintln!("test files kept in {}", self.dir.display());
        }
    }
}

pub struct Bridge {
    pub child: Child,
    pub log: PathBuf,
}

impl Bridge {
    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Waits for the exit (a hang guard); the status code.
    pub fn wait(&mut self, timeout: Duration) -> Option<i32> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s.code();
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                panic!("wbc-yarp did not end; its log:\n{}", self.log());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn terminate(&mut self) {
        // SAFETY: a plain kill(2) on our own child.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
    }
}

impl Drop for Bridge {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            self.terminate();
            let deadline = Instant::now() + Duration::from_secs(5);
            while Instant::now() < deadline {
                if let Ok(Some(_)) = self.child.try_wait() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// The test's configuration of the fake robot: `tests/fake-robot.toml` with the channel
/// prefixes of `names`.
pub fn fake_config(names: &ChannelNames) -> String {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fake-robot.toml")).unwrap();
    text.replace(
        "robot_prefix = \"/icubSim\"",
        &format!("robot_prefix = {:?}", names.robot()),
    )
    .replace(
        "controller_prefix = \"/wbc\"",
        &format!("controller_prefix = {:?}", names.controller()),
    )
}

/// The boards and IMU of `tests/fake-robot.toml`, started on `y`.
pub fn start_fake_robot(y: &mut Yarp) {
    y.board("/icubSim/torso", &["torso_yaw", "torso_roll", "torso_pitch"]);
    y.board("/icubSim/left_leg", &LEFT_LEG);
    y.board("/icubSim/right_leg", &RIGHT_LEG);
    y.imu("/icubSim/head/inertials");
}

/// The controller side of the wbc channels.
pub struct Controller {
    _node: IpcNode,
    pub names: ChannelNames,
    pub imu_rx: Rx<ImuMeasure>,
    pub info_rx: Rx<JointInfo>,
    pub state_rx: Rx<JointState>,
    pub state_wait: Wait,
    /// `None` for a controller that only watches (one torque publisher per channel).
    pub torque_tx: Option<(Tx<TorqueCommand>, Notify)>,
    pub modes: ModeClient,
    seq: u64,
}

impl Controller {
    pub fn new(names: &ChannelNames, with_torques: bool) -> Self {
        let node = create_node("wbc-yarp-test").unwrap();
        let torque_tx = with_torques.then(|| {
            (
                torque_command(&node, names).unwrap().publisher().unwrap(),
                torque_event(&node, names).unwrap().notifier().unwrap(),
            )
        });
        Self {
            names: names.clone(),
            imu_rx: imu_measure(&node, names).unwrap().subscriber().unwrap(),
            info_rx: joint_info(&node, names).unwrap().subscriber().unwrap(),
            state_rx: joint_state(&node, names).unwrap().subscriber().unwrap(),
            state_wait: state_event(&node, names).unwrap().listener().unwrap(),
            torque_tx,
            modes: ModeClient::new(&node, names).unwrap(),
            _node: node,
            seq: 0,
        }
    }

    pub fn info(&self, timeout: Duration) -> JointInfo {
        let deadline = Instant::now() + timeout;
        let mut info = JointInfo::zeroed();
        while self.info_rx.latest_into(&mut info).unwrap() == 0 {
            assert!(Instant::now() < deadline, "no joint info within {timeout:?}");
            std::thread::sleep(Duration::from_millis(10));
        }
        info
    }

    /// The next state (newest after a wake-up).
    pub fn state(&self, timeout: Duration) -> Option<JointState> {
        let deadline = Instant::now() + timeout;
        let mut s = JointState::zeroed();
        loop {
            if self.state_rx.latest_into(&mut s).unwrap() > 0 {
                return Some(s);
            }
            let now = Instant::now();
            if now >= deadline {
                return None;
            }
            let _ = self
                .state_wait
                .wait_timeout((deadline - now).min(Duration::from_millis(20)));
        }
    }

    /// The first state within `timeout` for which `pred` holds.
    pub fn state_where(&self, timeout: Duration, pred: impl Fn(&JointState) -> bool) -> Option<JointState> {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if let Some(s) = self.state(Duration::from_millis(100)) {
                if pred(&s) {
                    return Some(s);
                }
            }
        }
        None
    }

    /// Answers `state` with torques `tau` (advertised order).
    pub fn command(&mut self, state: &JointState, tau: &[f64]) {
        self.seq += 1;
        let mut cmd = TorqueCommand {
            header: Header::now(self.seq, 0),
            state_seq: state.header.seq,
            state_stamp_ns: state.header.stamp_ns,
            n: state.n,
            flags: TORQUE_VALID,
            names_checksum: state.names_checksum,
            ..TorqueCommand::zeroed()
        };
        cmd.tau[..tau.len()].copy_from_slice(tau);
        let (tx, notify) = self.torque_tx.as_ref().expect("a controller with torques");
        tx.publish(&cmd).unwrap();
        notify.notify().unwrap();
    }
}

pub fn output_text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// A binary of another workspace package (`wbc-plant`, `wbc-controller`), next to this
/// test's (`target/<profile>/`); built with the same profile when missing, since
/// `cargo test -p wbc-yarp` builds only this package's binaries.
pub fn workspace_bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().and_then(Path::parent).unwrap().to_path_buf();
    let path = dir.join(name);
    if !path.exists() {
        let profile = match dir.file_name().and_then(|n| n.to_str()) {
            Some("debug") => "dev".to_string(),
            Some(p) => p.to_string(),
            None => "dev".to_string(),
        };
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo)
            .args(["build", "--profile", &profile, "-p", name, "--bin", name])
            .current_dir(repo())
            .status()
            .unwrap();
        assert!(status.success(), "cannot build {name}");
    }
    path
}

/// A process of the test (plant, robot side, controller), killed when dropped; its
/// output in `log`.
pub struct Proc {
    pub child: Child,
    pub log: PathBuf,
}

impl Proc {
    pub fn spawn(mut cmd: Command, log: PathBuf) -> Proc {
        let f = std::fs::File::create(&log).unwrap();
        let child = cmd
            .stdout(f.try_clone().unwrap())
            .stderr(f)
            .stdin(Stdio::null())
            .spawn()
            .expect("process starts");
        Proc { child, log }
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    pub fn running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    pub fn signal(&self, sig: i32) {
        // SAFETY: a plain kill(2) on our own child.
        unsafe { libc::kill(self.child.id() as i32, sig) };
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if self.running() {
            self.signal(libc::SIGTERM);
            let deadline = Instant::now() + Duration::from_secs(5);
            while Instant::now() < deadline && self.running() {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

impl Yarp {
    /// A command of the YARP install, environment included, running `program`.
    pub fn with_env(&self, program: &Path) -> Command {
        self.cmd("yarp")
            .get_envs()
            .fold(Command::new(program), |mut c, (k, v)| {
                if let Some(v) = v {
                    c.env(k, v);
                }
                c
            })
    }

    /// `wbc-plant` in real time (slowed down by `real_time_factor`) on `names` with
    /// config/plant-icub.toml, each `(from, to)` of `replace` applied to its text.
    pub fn plant(&self, names: &ChannelNames, real_time_factor: f64, replace: &[(&str, &str)]) -> Proc {
        let text = std::fs::read_to_string(repo().join("config/plant-icub.toml")).unwrap();
        let model = repo().join("models/iCubGenova04/model.urdf");
        let text = text.replace(
            "model = \"../models/iCubGenova04/model.urdf\"",
            &format!("model = {:?}", model.display().to_string()),
        );
        let text = text.replacen(
            "[time]\n",
            &format!("[time]\nreal_time_factor = {real_time_factor}\n"),
            1,
        );
        let text = replace.iter().fold(text, |t, (from, to)| {
            assert!(t.contains(from), "config/plant-icub.toml has no `{from}`");
            t.replacen(from, to, 1)
        });
        // The closed loop pushes ±60 N for 0.1 s (6 N·s) through the push channel, beyond
        // what other processes may send by default.
        assert!(
            !text.contains("[push_requests]"),
            "config/plant-icub.toml has [push_requests]"
        );
        let text = text + "\n[push_requests]\nmax_impulse = 20.0\n";
        let path = self.dir.join("plant.toml");
        std::fs::write(&path, text).unwrap();
        let mut c = Command::new(workspace_bin("wbc-plant"));
        c.arg("--config")
            .arg(&path)
            .args(["--mode", "realtime", "--prefix", names.robot()])
            .args(["--controller-prefix", names.controller()])
            .env("RUST_LOG", "info");
        // One below the robot side: on SCHED_FIFO equal priorities do not share a core,
        // and the plant's catch-up ticks after a late one (a burst of physics steps)
        // would hold the robot side's YARP threads off it for milliseconds.
        if let Some(p) = self.hardware_priority {
            fifo(&mut c, (p - 1).max(1));
        }
        Proc::spawn(c, self.dir.join("plant.log"))
    }

    /// `wbc-yarp robot` on config/yarp-robot.toml with the plant's channels `names`.
    pub fn robot(&self, names: &ChannelNames) -> Proc {
        let text = std::fs::read_to_string(repo().join("config/yarp-robot.toml")).unwrap();
        let text = text
            .replace(
                "robot_prefix = \"/icub\"",
                &format!("robot_prefix = {:?}", names.robot()),
            )
            .replace(
                "controller_prefix = \"/wbc\"",
                &format!("controller_prefix = {:?}", names.controller()),
            );
        // `WBC_YARP_ROBOT_TIMEOUT_S`: a longer torque timeout for a loaded machine, where
        // a controller's commands come more than 20 ms apart now and then.
        let text = match std::env::var("WBC_YARP_ROBOT_TIMEOUT_S") {
            Ok(s) => text.replacen("torque_timeout_s = 0.02", &format!("torque_timeout_s = {s}"), 1),
            Err(_) => text,
        };
        let path = self.dir.join("yarp-robot.toml");
        std::fs::write(&path, text).unwrap();
        let mut c = self.with_env(Path::new(env!("CARGO_BIN_EXE_wbc-yarp")));
        c.arg("robot").arg("--config").arg(&path).env("RUST_LOG", "info");
        if let Some(p) = self.hardware_priority {
            fifo(&mut c, p);
        }
        Proc::spawn(c, self.dir.join("robot.log"))
    }
}

/// The real-time factor of the closed-loop test's plant: `WBC_YARP_ROBOT_RTF` (for a
/// machine that cannot hold real time), else 1.
pub fn rtf() -> f64 {
    std::env::var("WBC_YARP_ROBOT_RTF")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|v: &f64| *v > 0.0 && *v <= 1.0)
        .unwrap_or(1.0)
}

/// The SCHED_FIFO priority of the bridge and the controller in these tests, as on a
/// robot's control PC (`[realtime] priority`): `WBC_YARP_TEST_PRIORITY`, else 40 (0: the
/// normal scheduler). Without the privilege each process logs a warning and runs on the
/// normal scheduler. The plant and the robot side stay on the normal scheduler: they
/// stand for the robot.
pub fn test_priority() -> u32 {
    std::env::var("WBC_YARP_TEST_PRIORITY")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|p| *p <= 99)
        .unwrap_or(40)
}

/// `text` with the first line starting with `key =` replaced by `line`.
pub fn replace_line(text: &str, key: &str, line: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let i = lines
        .iter()
        .position(|l| l.trim_start().starts_with(&format!("{key} =")))
        .unwrap_or_else(|| panic!("no line `{key} = …`"));
    lines[i] = line.to_string();
    lines.join("\n") + "\n"
}

/// config/yarp.toml for a bridge on the robot side's YARP ports that publishes for the
/// controller on `ctrl`'s prefixes. Its watchdog is in wall time: at a real-time factor
/// `rtf` below 1 the controller's commands come that much less often.
pub fn bridge_config(ctrl_names: &ChannelNames, rtf: f64) -> String {
    let bridge_cfg = std::fs::read_to_string(repo().join("config/yarp.toml")).unwrap();
    let bridge_cfg = replace_line(
        &bridge_cfg,
        "robot_prefix",
        &format!("robot_prefix = {:?}", ctrl_names.robot()),
    );
    let bridge_cfg = replace_line(
        &bridge_cfg,
        "controller_prefix",
        &format!("controller_prefix = {:?}", ctrl_names.controller()),
    );
    let bridge_cfg = replace_line(
        &bridge_cfg,
        "priority",
        &format!("priority = {}", test_priority()),
    );
    replace_line(
        &bridge_cfg,
        "command_timeout_s",
        &format!(
            "command_timeout_s = {}",
            std::env::var("WBC_YARP_ROBOT_TIMEOUT_S")
                .ok()
                .and_then(|s| s.parse::<f64>().ok())
                .unwrap_or(0.02)
                / rtf
        ),
    )
}

impl Yarp {
    /// `wbc-controller` on config/controller-icub.toml in event mode on `ctrl_names`, at
    /// [`test_priority`].
    pub fn controller(&self, ctrl_names: &ChannelNames) -> Proc {
        let ctrl_cfg = std::fs::read_to_string(repo().join("config/controller-icub.toml")).unwrap();
        let model = repo().join("models/iCubGenova04/model.urdf");
        let ctrl_cfg = replace_line(
            &ctrl_cfg,
            "path",
            &format!("path = {:?}", model.display().to_string()),
        );
        // The deadline rule: the shipped one (10 misses a second) judges a tick late when it
        // ends more than a period after its state's stamp. Here the state is 2–6 ms old when
        // it reaches the controller (the robot side's 2 ms servers and their stamp lag, the
        // bridge's 1 ms poll), on a 2-core machine shared by seven processes without real-time
        // scheduling, and two runs in three went safe on that rule alone: the test allows 50
        // (`WBC_YARP_ROBOT_DEADLINE_MISSES` sets another value). The floors judged here are
        // the balance's.
        let misses = std::env::var("WBC_YARP_ROBOT_DEADLINE_MISSES").unwrap_or_else(|_| "50".into());
        let ctrl_cfg = replace_line(
            &ctrl_cfg,
            "max_deadline_misses",
            &format!("max_deadline_misses = {misses}"),
        );
        let ctrl_cfg = replace_line(&ctrl_cfg, "priority", &format!("priority = {}", test_priority()));
        let ctrl_path = self.dir.join("controller.toml");
        std::fs::write(&ctrl_path, ctrl_cfg).unwrap();
        let mut c = std::process::Command::new(workspace_bin("wbc-controller"));
        c.arg("--config")
            .arg(&ctrl_path)
            .args(["--mode", "event", "--prefix", ctrl_names.robot()])
            .args(["--controller-prefix", ctrl_names.controller()])
            .env("RUST_LOG", "info");
        Proc::spawn(c, self.dir.join("controller.log"))
    }
}

impl Yarp {
    /// The emulated iCub of a closed loop through YARP: `wbc-plant` (config/plant-icub.toml
    /// at `rtf`) and `wbc-yarp robot` on `plant_names`, once the robot side serves its last
    /// port. The plant's emulated transport delay (5 ms, the iCub's YARP hop) is off: the
    /// commands take the real YARP hop. Its own watchdog is a backstop behind the robot
    /// side's: the robot side's 20 ms torque timeout is the robot's watchdog under test,
    /// and a stall of the robot side on a shared machine (it forwards every command)
    /// fired the plant's 20 ms in one run in five, which no robot would see.
    pub fn emulated_icub(&self, plant_names: &ChannelNames, rtf: f64) -> (Proc, Proc) {
        let plant = self.plant(
            plant_names,
            rtf,
            &[
                ("command_delay_s = 0.005", "command_delay_s = 0.0"),
                (
                    "[torque_control]\n",
                    "[torque_control]\ncommand_timeout_s = 0.1\n",
                ),
            ],
        );
        let mut robot = self.robot(plant_names);
        let deadline = Instant::now() + Duration::from_secs(60);
        while !self.exists("/icub/head/inertials/measures:o") {
            assert!(
                robot.running() && Instant::now() < deadline,
                "robot side:\n{}",
                robot.log()
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        (plant, robot)
    }
}
