//! Helpers of the end-to-end tests in the repository's top-level `tests/` folder: start the
//! plant and the controller as separate processes on private channel names, watch their
//! channels, stop them.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use wbc_ipc::*;

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .expect("repo root")
}

/// A binary of the workspace, built next to the running test (`target/<profile>/`).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable");
    let dir = exe.parent().and_then(Path::parent).expect("target/<profile>");
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} is not built (cargo test --workspace builds it)",
        path.display()
    );
    path
}

/// A child process killed when dropped.
pub struct Proc {
    pub name: &'static str,
    pub child: Child,
}

impl Proc {
    pub fn spawn(name: &'static str, args: &[&str], log: &Path) -> Proc {
        let out = std::fs::File::create(log).expect("log file");
        let err = out.try_clone().unwrap();
        let child = Command::new(bin(name))
            .args(args)
            .current_dir(repo())
            .env("RUST_LOG", "info")
            .stdout(Stdio::from(out))
            .stderr(Stdio::from(err))
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
        Proc { name, child }
    }

    pub fn signal(&self, sig: i32) {
        unsafe {
            libc_kill(self.child.id() as i32, sig);
        }
    }

    /// Waits for the exit, at most `timeout`; kills the process after it.
    pub fn wait(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        None
    }

    pub fn running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if self.running() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

pub const SIGTERM: i32 = 15;
pub const SIGKILL: i32 = 9;

/// One telemetry sample, as the tests use it.
#[derive(Debug, Clone, Copy)]
pub struct TeleSample {
    /// Simulated time of the state the tick used, s.
    pub t: f64,
    pub state: u32,
    /// Lateral CoM error `com_y − com_ref_y`, m.
    pub lateral_error: f64,
    /// `‖com − com_ref‖`, m.
    pub error: f64,
    /// `Telemetry::law_flags`: where the law saturated.
    pub law_flags: u32,
    /// The controller's CoM estimate, its world frame, m.
    pub com: [f64; 3],
}

/// One ground-truth sample.
#[derive(Debug, Clone, Copy)]
pub struct TruthSample {
    pub t: f64,
    pub base_height: f64,
    /// The smaller of the two feet's true normal forces, N.
    pub min_normal_force: f64,
    pub fell: u32,
    /// Left sole x, y, right sole x, y, m.
    pub soles: [f64; 4],
    /// The true CoM, the plant's world frame, m.
    pub com: [f64; 3],
    /// Left sole origin, world, m.
    pub left_sole: [f64; 3],
}

/// One joint-state sample.
#[derive(Debug, Clone, Copy)]
pub struct StateSample {
    pub t: f64,
    pub fault: u32,
    pub mode: u32,
}

/// What the test sees of a run, from the telemetry and ground-truth channels.
#[derive(Debug, Default, Clone)]
pub struct Observed {
    pub telemetry: Vec<TeleSample>,
    pub truth: Vec<TruthSample>,
    pub state: Vec<StateSample>,
}

/// Subscribes to a run's channels; `poll` drains what arrived.
pub struct Watcher {
    _node: IpcNode,
    tele: Rx<Telemetry>,
    truth: Rx<GroundTruth>,
    state: Rx<JointState>,
    pub seen: Observed,
}

impl Watcher {
    pub fn new(names: &ChannelNames) -> Watcher {
        let node = create_node("wbc-e2e-watcher").expect("node");
        let tele = telemetry(&node, names).unwrap().subscriber().unwrap();
        let truth = ground_truth(&node, names).unwrap().subscriber().unwrap();
        let state = joint_state(&node, names).unwrap().subscriber().unwrap();
        Watcher {
            _node: node,
            tele,
            truth,
            state,
            seen: Observed::default(),
        }
    }

    pub fn poll(&mut self) {
        while let Ok(Some(t)) = self.tele.receive() {
            let dy = t.com[1] - t.com_ref[1];
            let d = ((t.com[0] - t.com_ref[0]).powi(2) + dy * dy + (t.com[2] - t.com_ref[2]).powi(2)).sqrt();
            self.seen.telemetry.push(TeleSample {
                t: t.state_sim_time_ns as f64 * 1e-9,
                state: t.controller_state,
                lateral_error: dy,
                error: d,
                law_flags: t.law_flags,
                com: t.com,
            });
        }
        while let Ok(Some(g)) = self.truth.receive() {
            let fz = g.contact_wrench[2].min(g.contact_wrench[8]);
            self.seen.truth.push(TruthSample {
                t: g.header.sim_time_ns as f64 * 1e-9,
                base_height: g.base_position[2],
                min_normal_force: fz,
                fell: g.fell,
                soles: [
                    g.sole_position[0],
                    g.sole_position[1],
                    g.sole_position[3],
                    g.sole_position[4],
                ],
                com: g.com,
                left_sole: [g.sole_position[0], g.sole_position[1], g.sole_position[2]],
            });
        }
        while let Ok(Some(s)) = self.state.receive() {
            self.seen.state.push(StateSample {
                t: s.header.sim_time_ns as f64 * 1e-9,
                fault: s.fault,
                mode: s.mode,
            });
        }
    }

    pub fn last_sim_time(&self) -> f64 {
        self.seen.truth.last().map_or(0.0, |t| t.t)
    }
}

/// RMS and max of the lateral CoM tracking error over telemetry samples in `[from, to)`
/// of simulated time, while balancing.
pub fn tracking(seen: &Observed, from: f64, to: f64) -> (f64, f64, usize) {
    let errs: Vec<f64> = seen
        .telemetry
        .iter()
        .filter(|s| s.t >= from && s.t < to && s.state == ControllerState::Balancing as u32)
        .map(|s| s.lateral_error)
        .collect();
    let n = errs.len();
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / n.max(1) as f64).sqrt();
    let max = errs.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    (rms, max, n)
}
