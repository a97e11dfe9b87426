//! A small controller over the real iceoryx2 channels, and the plant process it talks to.

use std::io::Write;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use wbc_ipc::{
    create_node, ground_truth, joint_info, joint_state, push_request, state_event, torque_command,
    torque_event, ChannelNames, ControlMode, FtInputs, GroundTruth, Header, ImuInputs, IpcNode, JointInfo,
    JointState, ModeClient, Notify, PushRequest, Rx, TorqueCommand, Tx, Wait, TORQUE_VALID,
};

/// A `wbc-plant` child process with its own configuration, prefixes and summary file.
pub struct PlantProcess {
    pub child: Child,
    pub dir: PathBuf,
    pub names: ChannelNames,
}

impl PlantProcess {
    /// Starts `wbc-plant` with `args` and a configuration of the shipped model plus
    /// `extra` TOML (the settling time is shortened to keep the tests quick).
    pub fn spawn(tag: &str, extra: &str, args: &[&str]) -> Self {
        Self::spawn_on(ChannelNames::unique_for_test(tag), tag, extra, args)
    }

    /// Like [`PlantProcess::spawn`] on given channel names.
    pub fn spawn_on(names: ChannelNames, tag: &str, extra: &str, args: &[&str]) -> Self {
        static COUNT: AtomicU64 = AtomicU64::new(0);
        let dir = std::env::temp_dir().join(format!(
            "wbc-plant-test-{}-{}-{tag}",
            std::process::id(),
            COUNT.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).unwrap();
        let config = format!(
            "model = {:?}\n{extra}\n",
            super::model_path().canonicalize().unwrap().display().to_string()
        );
        let config = if extra.contains("[initial_posture]") {
            config
        } else {
            config + "[initial_posture]\nsettle_time_s = 0.3\n"
        };
        std::fs::File::create(dir.join("plant.toml"))
            .unwrap()
            .write_all(config.as_bytes())
            .unwrap();
        let log = std::fs::File::create(dir.join("plant.log")).unwrap();
        let child = Command::new(env!("CARGO_BIN_EXE_wbc-plant"))
            .arg("--config")
            .arg(dir.join("plant.toml"))
            .arg("--prefix")
            .arg(names.robot())
            .arg("--controller-prefix")
            .arg(names.controller())
            .arg("--summary")
            .arg(dir.join("summary.json"))
            .args(args)
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .expect("wbc-plant starts");
        Self { child, dir, names }
    }

    pub fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("plant.log")).unwrap_or_default()
    }

    /// Waits for the process to end (a hang guard, not a timing check).
    pub fn wait(&mut self) -> ExitStatus {
        let deadline = Instant::now() + Duration::from_secs(120);
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status;
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                panic!("wbc-plant did not end; its log:\n{}", self.log());
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    pub fn summary(&self) -> serde_json::Value {
        let text = std::fs::read_to_string(self.dir.join("summary.json"))
            .unwrap_or_else(|e| panic!("no summary ({e}); plant log:\n{}", self.log()));
        serde_json::from_str(&text).unwrap()
    }
}

impl Drop for PlantProcess {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// The controller side of the channels.
pub struct Client {
    _node: IpcNode,
    pub names: ChannelNames,
    info_rx: Rx<JointInfo>,
    state_rx: Rx<JointState>,
    state_wait: Wait,
    truth_rx: Rx<GroundTruth>,
    pub ft: FtInputs,
    pub imu: ImuInputs,
    torque_tx: Tx<TorqueCommand>,
    torque_notify: Notify,
    push_tx: Tx<PushRequest>,
    pub modes: ModeClient,
    seq: u64,
    last_state: u64,
    pub info: JointInfo,
    pub truth: GroundTruth,
}

impl Client {
    pub fn connect(names: &ChannelNames) -> Self {
        let node = create_node("wbc-plant-test-client").unwrap();
        Self {
            info_rx: joint_info(&node, names).unwrap().subscriber().unwrap(),
            state_rx: joint_state(&node, names).unwrap().subscriber().unwrap(),
            state_wait: state_event(&node, names).unwrap().listener().unwrap(),
            truth_rx: ground_truth(&node, names).unwrap().subscriber().unwrap(),
            ft: FtInputs::new(&node, names).unwrap(),
            imu: ImuInputs::new(&node, names).unwrap(),
            torque_tx: torque_command(&node, names).unwrap().publisher().unwrap(),
            torque_notify: torque_event(&node, names).unwrap().notifier().unwrap(),
            push_tx: push_request(&node, names).unwrap().publisher().unwrap(),
            modes: ModeClient::new(&node, names).unwrap(),
            seq: 0,
            last_state: 0,
            info: JointInfo::zeroed(),
            truth: GroundTruth::zeroed(),
            names: names.clone(),
            _node: node,
        }
    }

    /// The advertised joints (waits for the plant to publish them).
    pub fn wait_info(&mut self, plant: &mut PlantProcess) -> JointInfo {
        let deadline = Instant::now() + Duration::from_secs(60);
        while self.info_rx.latest_into(&mut self.info).unwrap() == 0 {
            if let Some(status) = plant.child.try_wait().unwrap() {
                panic!("wbc-plant exited with {status}; its log:\n{}", plant.log());
            }
            assert!(
                Instant::now() < deadline,
                "no joint info; plant log:\n{}",
                plant.log()
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        self.info
    }

    /// The next state newer than the last one returned, together with its four F/T
    /// samples in `self.ft` and its IMU sample in `self.imu`, or `None` once the plant has exited and every state it
    /// published was read.
    ///
    /// The F/T samples of a state are published before it, but our F/T subscribers may
    /// have connected between the two publications of the very first state: then that
    /// state has no samples here. The plant republishes its first state (samples
    /// included) until it is answered, so waiting for the samples is enough.
    pub fn next_state(&mut self, plant: &mut PlantProcess) -> Option<JointState> {
        // A hang guard, not a timing check.
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut s = JointState::zeroed();
        let mut pending: Option<JointState> = None;
        loop {
            self.truth_rx.latest_into(&mut self.truth).unwrap();
            if self.state_rx.latest_into(&mut s).unwrap() > 0 && s.header.seq > self.last_state {
                pending = Some(s);
            }
            if let Some(p) = pending {
                self.ft.poll().unwrap();
                self.imu.poll().unwrap();
                if self.ft.get_all(p.header.seq).is_some() && self.imu.get(p.header.seq).is_some() {
                    self.last_state = p.header.seq;
                    return Some(p);
                }
            }
            if plant.child.try_wait().unwrap().is_some() {
                return None;
            }
            assert!(
                Instant::now() < deadline,
                "no state with its F/T and IMU samples for 60 s; plant log:\n{}",
                plant.log()
            );
            self.state_wait.wait_timeout(Duration::from_millis(20)).unwrap();
        }
    }

    /// Answers `state` with torques, or with the "no torque" answer (no `TORQUE_VALID`).
    pub fn answer(&mut self, state: &JointState, tau: Option<&[f64]>) {
        self.seq += 1;
        self.answer_as(self.seq, state, tau);
    }

    /// [`Client::answer`] with the command's own `header.seq` given (a duplicate).
    pub fn answer_as(&mut self, seq: u64, state: &JointState, tau: Option<&[f64]>) {
        let mut cmd = TorqueCommand {
            header: Header::now(seq, 0),
            state_seq: state.header.seq,
            state_stamp_ns: state.header.stamp_ns,
            names_checksum: self.info.names_checksum,
            ..TorqueCommand::zeroed()
        };
        if let Some(tau) = tau {
            cmd.flags = TORQUE_VALID;
            cmd.n = tau.len() as u32;
            cmd.tau[..tau.len()].copy_from_slice(tau);
        }
        self.torque_tx.publish(&cmd).unwrap();
        self.torque_notify.notify().unwrap();
    }

    pub fn push(&mut self, link: &str, force: [f64; 3], duration_ns: u64) {
        self.seq += 1;
        let mut p = PushRequest::new(link, force, [0.0; 3], duration_ns, 0).unwrap();
        p.header = Header::now(self.seq, 0);
        self.push_tx.publish(&p).unwrap();
    }

    pub fn request(&mut self, mode: ControlMode) -> wbc_ipc::ModeResponse {
        self.modes.request(mode, Duration::from_secs(10)).unwrap()
    }
}

/// A joint-space PD around `q0` on top of the torques `tau0` that held the robot there: a
/// deterministic torque controller for tests. Its gains respect the 1 ms sampling: stiff
/// on the legs and torso (the first 15 advertised joints carry the whole body), soft on
/// the light arm joints, where a stiff explicit PD at 1 kHz would be unstable.
pub fn hold_torques(state: &JointState, q0: &[f64], tau0: &[f64]) -> Vec<f64> {
    (0..q0.len())
        .map(|i| {
            let (kp, kd) = if i < 15 { (300.0, 10.0) } else { (30.0, 1.0) };
            tau0[i] + kp * (q0[i] - state.position[i]) - kd * state.velocity[i]
        })
        .collect()
}
