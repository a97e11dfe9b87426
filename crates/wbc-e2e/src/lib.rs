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
    /// The controller's CoM estimate and its reference, controller's world, m.
    pub com: [f64; 3],
    pub com_ref: [f64; 3],
    /// The DCM of the estimate and of the reference, controller's world, m.
    pub dcm: [f64; 2],
    pub dcm_ref: [f64; 2],
    /// `Telemetry::plan_events` and `phase`.
    pub plan_events: u32,
    pub phase: u32,
    /// The walk's footsteps still to land (`Telemetry::footstep_count`) and the first of
    /// them (x, y, yaw).
    pub footstep_count: u32,
    pub next_footstep: [f64; 3],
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
    /// True normal force of the left and the right foot, N.
    pub normal_force: [f64; 2],
    /// True CoM, simulator's world, m.
    pub com: [f64; 3],
    /// Left sole origin, world, m.
    pub left_sole: [f64; 3],
    /// Height of the left and the right sole origin, world, m.
    pub sole_z: [f64; 2],
    /// Active contact points of the left and the right sole.
    pub contacts: [u32; 2],
    /// Magnitude of the pushes' summed force, N, and torque, N·m.
    pub push_force: f64,
    pub push_torque: f64,
    /// True base position (simulator's world, m) and orientation (quaternion x y z w).
    pub base_position: [f64; 3],
    pub base_orientation_xyzw: [f64; 4],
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
                com_ref: t.com_ref,
                dcm: t.dcm,
                dcm_ref: t.dcm_ref,
                plan_events: t.plan_events,
                phase: t.phase,
                footstep_count: t.footstep_count,
                next_footstep: [t.footsteps[0], t.footsteps[1], t.footsteps[2]],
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
                normal_force: [g.contact_wrench[2], g.contact_wrench[8]],
                com: g.com,
                left_sole: [g.sole_position[0], g.sole_position[1], g.sole_position[2]],
                sole_z: [g.sole_position[2], g.sole_position[5]],
                contacts: g.contact_points_active,
                push_force: g.external_wrench[..3].iter().map(|x| x * x).sum::<f64>().sqrt(),
                push_torque: g.external_wrench[3..].iter().map(|x| x * x).sum::<f64>().sqrt(),
                base_position: g.base_position,
                base_orientation_xyzw: g.base_orientation_xyzw,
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

/// The true CoM error of a tick: the simulator's CoM against the controller's reference.
#[derive(Debug, Clone, Copy)]
pub struct TrueError {
    pub t: f64,
    pub state: u32,
    /// `com_true − com_ref`, controller's world axes, m.
    pub error: [f64; 3],
    /// `com_estimate − com_true`, m.
    pub estimate_error: [f64; 3],
}

impl TrueError {
    /// Horizontal norm of `error`, m.
    pub fn horizontal(&self) -> f64 {
        self.error[0].hypot(self.error[1])
    }
}

/// Every telemetry sample that has the ground truth of its state, with the true CoM
/// carried into the controller's world. That world is the support sole at take-over, its
/// axes parallel to the simulator's (the plant starts the robot flat, facing +x), so the
/// two differ by a translation, taken at the first controlled sample as `gt_com − com`:
/// the estimate of a robot standing still is exact to a few µm.
pub fn true_errors(seen: &Observed) -> Vec<TrueError> {
    let truth: std::collections::HashMap<u64, &TruthSample> = seen
        .truth
        .iter()
        .map(|g| ((g.t * 1e9).round() as u64, g))
        .collect();
    let controlled = |s: u32| s == ControllerState::Balancing as u32 || s == ControllerState::Blending as u32;
    let joined: Vec<(&TeleSample, &TruthSample)> = seen
        .telemetry
        .iter()
        .filter_map(|t| truth.get(&((t.t * 1e9).round() as u64)).map(|g| (t, *g)))
        .collect();
    let Some((t0, g0)) = joined.iter().find(|(t, _)| controlled(t.state)) else {
        return Vec::new();
    };
    let offset: [f64; 3] = std::array::from_fn(|k| g0.com[k] - t0.com[k]);
    joined
        .iter()
        .map(|(t, g)| TrueError {
            t: t.t,
            state: t.state,
            error: std::array::from_fn(|k| g.com[k] - offset[k] - t.com_ref[k]),
            estimate_error: std::array::from_fn(|k| t.com[k] - (g.com[k] - offset[k])),
        })
        .collect()
}

/// RMS and max of the true lateral (y) CoM error over samples in `[from, to)` of
/// simulated time while balancing, and the number of samples.
pub fn true_tracking(seen: &Observed, from: f64, to: f64) -> (f64, f64, usize) {
    let errs: Vec<f64> = true_errors(seen)
        .iter()
        .filter(|s| s.t >= from && s.t < to && s.state == ControllerState::Balancing as u32)
        .map(|s| s.error[1])
        .collect();
    let n = errs.len();
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / n.max(1) as f64).sqrt();
    let max = errs.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    (rms, max, n)
}

/// One closed-loop run: channel names of its own and a folder under `target/e2e/` for
/// its configurations and logs.
pub struct Run {
    pub names: ChannelNames,
    pub dir: PathBuf,
    /// The controller's configuration (the shipped one unless replaced).
    pub controller_config: PathBuf,
    /// The URDF both configurations written here name (the shipped model unless
    /// replaced, [`Run::with_model`]).
    pub model: PathBuf,
}

impl Run {
    pub fn new(tag: &str) -> Run {
        let names = ChannelNames::unique_for_test(tag);
        let dir = repo().join("target/e2e").join(tag);
        std::fs::create_dir_all(&dir).unwrap();
        Run {
            names,
            dir,
            controller_config: repo().join("config/controller.toml"),
            model: repo().join("models/iCubGenova04/model.urdf"),
        }
    }

    /// Runs another robot: `urdf` in both configurations (call it before
    /// [`Run::with_controller_config`]; the shipped controller configuration names the
    /// shipped model).
    pub fn with_model(mut self, urdf: &Path) -> Run {
        self.model = urdf.to_path_buf();
        self
    }

    /// Runs the controller with the shipped configuration with `replace` applied: each
    /// `(key, line)` replaces the first line that starts with `key =` by `line`, and a key
    /// that is not found fails the test. The model path is [`Run::model`], absolute (the
    /// file is written under `target/e2e/`, where the shipped relative path would not
    /// lead).
    pub fn with_controller_config(self, replace: &[(&str, &str)]) -> Run {
        self.with_controller_config_from("config/controller.toml", replace)
    }

    /// [`Run::with_controller_config`] from another shipped configuration (`file`
    /// relative to the repository, e.g. `config/one-foot.toml`).
    pub fn with_controller_config_from(mut self, file: &str, replace: &[(&str, &str)]) -> Run {
        let model = ("path", format!("path = {:?}", self.model.display().to_string()));
        let text = shipped_with(file, model, replace);
        let path = self.dir.join("controller.toml");
        std::fs::write(&path, text + "\n").unwrap();
        self.controller_config = path;
        self
    }

    /// The shipped plant configuration with [`Run::model`] as an absolute path and
    /// `extra` appended.
    pub fn plant_config(&self, extra: &str) -> PathBuf {
        self.plant_config_with(&[], extra)
    }

    /// [`Run::plant_config`] with `replace` applied first, as in
    /// [`Run::with_controller_config`]: each `(key, line)` replaces the first line that
    /// starts with `key =`, and a key that is not found fails the test.
    pub fn plant_config_with(&self, replace: &[(&str, &str)], extra: &str) -> PathBuf {
        self.plant_config_from("config/plant.toml", replace, extra)
    }

    /// [`Run::plant_config_with`] from another shipped plant configuration (`file`
    /// relative to the repository, e.g. `config/plant-icub.toml`).
    pub fn plant_config_from(&self, file: &str, replace: &[(&str, &str)], extra: &str) -> PathBuf {
        let model = ("model", format!("model = {:?}", self.model.display().to_string()));
        let text = shipped_with(file, model, replace);
        let path = self.dir.join("plant.toml");
        std::fs::write(&path, format!("{text}\n{extra}\n")).unwrap();
        path
    }

    pub fn plant(&self, config: &Path, duration: f64) -> Proc {
        let d = duration.to_string();
        let summary = self.dir.join("plant-summary.json");
        Proc::spawn(
            "wbc-plant",
            &[
                "--config",
                config.to_str().unwrap(),
                "--mode",
                "lockstep",
                "--duration",
                &d,
                "--summary",
                summary.to_str().unwrap(),
                "--prefix",
                self.names.robot(),
                "--controller-prefix",
                self.names.controller(),
            ],
            &self.dir.join("plant.log"),
        )
    }

    /// Plant and controller in lockstep for `duration` s of robot time, watched to the
    /// plant's end, then the controller stopped with SIGTERM. Asserts that the plant ran
    /// to its end; returns what was seen and how the controller exited.
    pub fn to_the_end(&self, config: &Path, duration: f64) -> (Watcher, Option<std::process::ExitStatus>) {
        let mut w = Watcher::new(&self.names);
        let mut plant = self.plant(config, duration);
        let mut ctrl = self.controller("controller.log");
        // A controller that dies (a stale binary with other message versions, say) must
        // fail the test at once: the lock-step plant would wait for it forever.
        watch(&mut w, &mut plant, Duration::from_secs(600), |_| !ctrl.running());
        assert!(
            !plant.running() || ctrl.running(),
            "the controller exited before the run's end:\n{}",
            self.log("controller.log")
        );
        let status = plant.wait(Duration::from_secs(30));
        ctrl.signal(SIGTERM);
        let ctrl_status = ctrl.wait(Duration::from_secs(10));
        assert!(
            status.is_some_and(|s| s.success()),
            "plant: {status:?}\n{}",
            self.log("plant.log")
        );
        // The plant's IMU is honest: the estimator's checks (range, agreement with the
        // legs) must never drop it, through sways, pushes, steps and falls alike.
        let log = self.log("controller.log");
        assert!(
            !log.contains("IMU dropped"),
            "the controller dropped the plant's IMU:\n{log}"
        );
        (w, ctrl_status)
    }

    pub fn controller(&self, log: &str) -> Proc {
        Proc::spawn(
            "wbc-controller",
            &[
                "--config",
                self.controller_config.to_str().unwrap(),
                "--mode",
                "lockstep",
                "--prefix",
                self.names.robot(),
                "--controller-prefix",
                self.names.controller(),
            ],
            &self.dir.join(log),
        )
    }

    pub fn log(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.join(name)).unwrap_or_default()
    }
}

/// The shipped configuration `file` (relative to the repository) with its model line
/// replaced by `model`, then each `(key, line)` of `replace` in place of the first line that
/// starts with `key =`; a key that is not found fails the test. Both binaries' files take
/// the same edits: the tests write them under `target/e2e/`, where the shipped relative
/// model path would not lead.
fn shipped_with(file: &str, model: (&str, String), replace: &[(&str, &str)]) -> String {
    let text = std::fs::read_to_string(repo().join(file)).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut all = vec![model];
    all.extend(replace.iter().map(|(k, l)| (*k, l.to_string())));
    for (key, line) in all {
        let i = lines
            .iter()
            .position(|l| l.trim_start().starts_with(&format!("{key} =")))
            .unwrap_or_else(|| panic!("{file} has no line `{key} = …`"));
        lines[i] = line;
    }
    lines.join("\n")
}

/// Polls the channels until `done` says so, the plant exits, or `limit` of wall time.
pub fn watch(w: &mut Watcher, plant: &mut Proc, limit: Duration, mut done: impl FnMut(&Watcher) -> bool) {
    let end = Instant::now() + limit;
    while Instant::now() < end && plant.running() && !done(w) {
        w.poll();
        std::thread::sleep(Duration::from_micros(500));
    }
    w.poll();
}

pub fn balancing_start(seen: &Observed) -> f64 {
    seen.telemetry
        .iter()
        .find(|t| t.state == ControllerState::Balancing as u32 || t.state == ControllerState::Blending as u32)
        .map(|t| t.t)
        .expect("the controller never took over")
}

/// Largest horizontal displacement of either sole from where it was at `from`.
pub fn max_slip(seen: &Observed, from: f64) -> f64 {
    let start = seen
        .truth
        .iter()
        .find(|t| t.t >= from)
        .expect("ground truth")
        .soles;
    seen.truth
        .iter()
        .filter(|t| t.t >= from)
        .map(|t| {
            let s = t.soles;
            let l = ((s[0] - start[0]).powi(2) + (s[1] - start[1]).powi(2)).sqrt();
            let r = ((s[2] - start[2]).powi(2) + (s[3] - start[3]).powi(2)).sqrt();
            l.max(r)
        })
        .fold(0.0, f64::max)
}

pub fn check_stays_up(seen: &Observed, from: f64) {
    check_upright(seen, from, true);
}

/// The robot did not fall and its base stayed within 2 cm of its height at `from`; with
/// `both_feet`, neither foot ever lost contact.
pub fn check_upright(seen: &Observed, from: f64, both_feet: bool) {
    let h0 = seen
        .truth
        .iter()
        .find(|t| t.t >= from)
        .expect("ground truth")
        .base_height;
    for t in seen.truth.iter().filter(|t| t.t >= from) {
        assert_eq!(t.fell, 0, "the robot fell at t = {:.3} s", t.t);
        let dh = t.base_height - h0;
        assert!(
            dh.abs() < 0.02,
            "base height moved {:.1} mm at t = {:.3} s",
            dh * 1e3,
            t.t
        );
        let f = t.min_normal_force;
        assert!(
            !both_feet || f > 0.0,
            "a foot lost contact at t = {:.3} s (f_z = {f:.1} N)",
            t.t
        );
    }
}
