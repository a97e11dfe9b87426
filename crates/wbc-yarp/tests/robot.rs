//! `wbc-yarp robot` against real YARP: `wbc-plant` in real time on the wbc channels, the
//! robot side serving it on a private YARP network, and YARP's own tools (`yarp rpc`,
//! `yarp read`) as the clients. Skipped, with the reason printed, when the crate was
//! built without YARP.

mod common;

use std::io::Read;
use std::process::Stdio;
use std::time::{Duration, Instant};

use common::{Proc, Yarp, DEG, LEFT_LEG};
use wbc_ipc::{create_node, joint_state, ChannelNames, ControlMode, JointState};

/// The numbers of the first parenthesised list in a `yarp rpc` reply.
fn numbers_in(reply: &str) -> Vec<f64> {
    let Some(open) = reply.find('(') else {
        return Vec::new();
    };
    let Some(close) = reply[open..].find(')') else {
        return Vec::new();
    };
    reply[open + 1..open + close]
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect()
}

/// Plant and robot side up, the robot's left leg on the name server.
struct Setup {
    y: Yarp,
    plant: Proc,
    robot: Proc,
    names: ChannelNames,
}

fn setup(tag: &str) -> Option<Setup> {
    let y = Yarp::start(tag)?.with_server();
    let names = ChannelNames::unique_for_test(tag);
    let plant = y.plant(&names, 1.0, &[]);
    let robot = y.robot(&names);
    let mut s = Setup {
        y,
        plant,
        robot,
        names,
    };
    let deadline = Instant::now() + Duration::from_secs(60);
    while !s.y.exists("/icub/head/inertials/measures:o") {
        if !s.robot.running() || !s.plant.running() || Instant::now() > deadline {
            panic!(
                "the robot side did not come up; its log:\n{}\nplant log:\n{}",
                s.robot.log(),
                s.plant.log()
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    Some(s)
}

#[test]
fn yarp_tools_read_the_plant_and_switch_it_to_torque_mode() {
    let Some(mut s) = setup("robot-tools") else { return };
    let node = create_node("wbc-yarp-robot-test").unwrap();
    let rx = joint_state(&node, &s.names).unwrap().subscriber().unwrap();
    let mut st = JointState::zeroed();
    let deadline = Instant::now() + Duration::from_secs(10);
    while rx.latest_into(&mut st).unwrap() == 0 {
        assert!(Instant::now() < deadline, "no plant state");
        std::thread::sleep(Duration::from_millis(10));
    }
    let info = {
        let rx = wbc_ipc::joint_info(&node, &s.names)
            .unwrap()
            .subscriber()
            .unwrap();
        let mut i = wbc_ipc::JointInfo::zeroed();
        while rx.latest_into(&mut i).unwrap() == 0 {
            std::thread::sleep(Duration::from_millis(10));
        }
        i
    };
    let plant_names: Vec<String> = info.names().map(str::to_string).collect();

    // get encs: the plant's positions, in degrees, in the board's axis order.
    let reply = s.y.rpc("/icub/left_leg/rpc:i", "get encs");
    let encs = numbers_in(&reply);
    rx.latest_into(&mut st).unwrap();
    assert_eq!(encs.len(), 6, "get encs: {reply:?}");
    for (k, name) in LEFT_LEG.iter().enumerate() {
        let j = plant_names.iter().position(|n| n == name).unwrap();
        let expected = st.position[j] / DEG;
        // The robot stands still in position mode: the reply and the newest state agree
        // to the settling motion of a few ms.
        assert!(
            (encs[k] - expected).abs() < 0.05,
            "{name}: YARP {} deg, plant {expected} deg ({reply:?})",
            encs[k]
        );
    }
    assert!(
        encs.iter().any(|e| e.abs() > 1.0),
        "the initial posture bends the leg: {encs:?}"
    );
    let names_reply = s.y.rpc("/icub/left_leg/rpc:i", "get name 3");
    assert!(
        names_reply.contains("l_knee"),
        "axis 3 of left_leg: {names_reply:?}"
    );

    // yarp read on state:o: six encoders per bottle.
    let mut reader =
        s.y.cmd("yarp")
            .args(["read", "/test/reader", "/icub/left_leg/state:o"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let _ = reader.kill();
    let mut out = String::new();
    reader.stdout.take().unwrap().read_to_string(&mut out).unwrap();
    let _ = reader.wait();
    let lines: Vec<Vec<f64>> = out
        .lines()
        .map(|l| {
            l.split_whitespace()
                .filter_map(|w| w.parse().ok())
                .collect::<Vec<f64>>()
        })
        .filter(|v| v.len() == 6)
        .collect();
    assert!(
        lines.len() >= 20,
        "state:o at 100 Hz, got {} lines:\n{out}",
        lines.len()
    );
    assert!((lines[0][3] - encs[3]).abs() < 0.5, "{:?} vs {encs:?}", lines[0]);

    // Torque mode through YARP reaches the plant. No torques follow, so the plant's
    // watchdog puts it back in position mode 20 ms later: look at every state.
    let reply = s.y.rpc("/icub/left_leg/rpc:i", "set icmd cmod 3 torq");
    assert!(reply.contains("ok"), "set icmd cmod: {reply:?}");
    let deadline = Instant::now() + Duration::from_secs(3);
    let mut seen_torque = false;
    while Instant::now() < deadline && !seen_torque {
        while let Some(m) = rx.receive().unwrap() {
            seen_torque |= m.mode == ControlMode::Torque as u32;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(
        seen_torque,
        "the plant never reported torque mode; robot log:\n{}",
        s.robot.log()
    );
    assert!(s.robot.log().contains("requesting Torque"), "{}", s.robot.log());

    // A mode the plant does not have is refused by name.
    let reply = s.y.rpc("/icub/left_leg/rpc:i", "set icmd cmod 3 vel");
    assert!(reply.contains("fail"), "velocity mode: {reply:?}");
    assert!(s.plant.running() && s.robot.running());
}

/// What the closed-loop test sees: the controller's telemetry (on its prefix), the
/// plant's ground truth and states (on the plant's). The bridge's states carry no
/// simulated time (a robot's do not), so telemetry is joined to the ground truth by the
/// state's `CLOCK_MONOTONIC` stamp, which the plant set and YARP carried (to a few µs).
struct Seen {
    _node: wbc_ipc::IpcNode,
    tele_rx: wbc_ipc::Rx<wbc_ipc::Telemetry>,
    truth_rx: wbc_ipc::Rx<wbc_ipc::GroundTruth>,
    state_rx: wbc_ipc::Rx<JointState>,
    /// (state stamp ns, controller state, com, com_ref)
    tele: Vec<(u64, u32, [f64; 3], [f64; 3])>,
    /// (stamp ns, sim time s, com, fell)
    truth: Vec<(u64, f64, [f64; 3], u32)>,
    /// (sim time s, mode, stamp ns: CLOCK_MONOTONIC at publication)
    states: Vec<(f64, u32, u64)>,
    /// Every telemetry and ground-truth sample, for the blend's trace on a failure.
    tele_all: Vec<wbc_ipc::Telemetry>,
    truth_all: Vec<wbc_ipc::GroundTruth>,
}

impl Seen {
    fn new(plant: &ChannelNames, ctrl: &ChannelNames) -> Seen {
        let node = create_node("wbc-yarp-robot-watch").unwrap();
        Seen {
            tele_rx: wbc_ipc::telemetry(&node, ctrl).unwrap().subscriber().unwrap(),
            truth_rx: wbc_ipc::ground_truth(&node, plant).unwrap().subscriber().unwrap(),
            state_rx: joint_state(&node, plant).unwrap().subscriber().unwrap(),
            _node: node,
            tele: Vec::new(),
            truth: Vec::new(),
            states: Vec::new(),
            tele_all: Vec::new(),
            truth_all: Vec::new(),
        }
    }

    /// The true CoM and base pitch of the ground-truth sample nearest a state stamp.
    fn truth_near(&self, stamp_ns: u64) -> Option<([f64; 3], f64)> {
        self.truth_all
            .iter()
            .min_by_key(|g| g.header.stamp_ns.abs_diff(stamp_ns))
            .map(|g| (g.com, pitch_of(&g.base_orientation_xyzw)))
    }

    /// The first `seconds` of control, every 50 ms: what the controller estimated beside
    /// the plant's ground truth (printed when the controller went safe early).
    fn blend_trace(&self, seconds: f64) -> String {
        let Some(first) = self
            .tele_all
            .iter()
            .position(|t| t.controller_state == wbc_ipc::ControllerState::Blending as u32)
        else {
            return "no blend".into();
        };
        let t0 = self.tele_all[first].state_stamp_ns;
        let mut out = String::from(
            "t s | state blend | com est x y z | com true x y z | base pitch est, true (rad) | fz ref L R | fz meas L R | law_flags | tau[0..3]\n",
        );
        for t in self.tele_all[first..].iter().step_by(5) {
            let dt = (t.state_stamp_ns.saturating_sub(t0)) as f64 * 1e-9;
            if dt > seconds {
                break;
            }
            let (gc, gp) = self.truth_near(t.state_stamp_ns).unwrap_or(([0.0; 3], 0.0));
            out += &format!(
                "{dt:.2} | {} {:.2} | {:.4} {:.4} {:.4} | {:.4} {:.4} {:.4} | {:.4} {:.4} | {:.0} {:.0} | {:.0} {:.0} | {} | {:.1} {:.1} {:.1}\n",
                t.controller_state,
                t.blend,
                t.com[0],
                t.com[1],
                t.com[2],
                gc[0],
                gc[1],
                gc[2],
                pitch_of(&t.base_orientation_xyzw),
                gp,
                t.wrench_ref[2],
                t.wrench_ref[8],
                t.wrench_meas[2],
                t.wrench_meas[8],
                t.law_flags,
                t.tau[0],
                t.tau[1],
                t.tau[2]
            );
        }
        out
    }

    /// Every telemetry sample beside the ground truth nearest its state's stamp, as CSV:
    /// written into the test's directory, which is kept when the test fails.
    fn write_trace(&self, path: &std::path::Path) {
        use std::fmt::Write as _;
        let mut out = String::from(
            "state_stamp_ns,controller_state,blend,phase,contact_flags,plan_events,law_flags,estimator_flags,\
             com_x,com_y,com_z,com_ref_x,com_ref_y,com_ref_z,true_com_x,true_com_y,true_com_z,\
             pitch_est,pitch_true,fz_ref_l,fz_ref_r,fz_meas_l,fz_meas_r,\
             hdot_ref_0,hdot_ref_1,hdot_ref_2,hdot_ref_3,hdot_ref_4,hdot_ref_5,\
             h_0,h_1,h_2,h_3,h_4,h_5,period_ns,stale_ticks",
        );
        let n = self.tele_all.iter().map(|t| t.n as usize).max().unwrap_or(0);
        for k in 0..n {
            let _ = write!(out, ",tau_{k}");
        }
        out.push('\n');
        for t in &self.tele_all {
            let (gc, gp) = self
                .truth_near(t.state_stamp_ns)
                .unwrap_or(([f64::NAN; 3], f64::NAN));
            let _ = write!(
                out,
                "{},{},{},{},{},{},{},{}",
                t.state_stamp_ns,
                t.controller_state,
                t.blend,
                t.phase,
                t.contact_flags,
                t.plan_events,
                t.law_flags,
                t.estimator_flags
            );
            let v = t.com.iter().chain(&t.com_ref).chain(&gc).copied().chain([
                pitch_of(&t.base_orientation_xyzw),
                gp,
                t.wrench_ref[2],
                t.wrench_ref[8],
                t.wrench_meas[2],
                t.wrench_meas[8],
            ]);
            for x in v.chain(t.momentum_rate_ref).chain(t.momentum) {
                let _ = write!(out, ",{x:.6e}");
            }
            let _ = write!(out, ",{},{}", t.period_ns, t.stale_ticks);
            for x in &t.tau[..n] {
                let _ = write!(out, ",{x:.4}");
            }
            out.push('\n');
        }
        if let Err(e) = std::fs::write(path, out) {
            eprintln!("cannot write {}: {e}", path.display());
        }
    }

    /// The largest change of the base's true pitch from the take-over (the first blending
    /// tick) over the next `seconds` of robot time, rad: the posture mode a take-over can
    /// excite (the base pitching while the torso folds, the CoM still).
    fn takeover_pitch_excursion(&self, seconds: f64) -> Option<f64> {
        let first = self
            .tele_all
            .iter()
            .find(|t| t.controller_state == wbc_ipc::ControllerState::Blending as u32)?;
        let t0 = first.state_stamp_ns;
        let t1 = t0 + (seconds * 1e9) as u64;
        let pitches: Vec<f64> = self
            .truth_all
            .iter()
            .filter(|g| g.header.stamp_ns >= t0 && g.header.stamp_ns <= t1)
            .map(|g| pitch_of(&g.base_orientation_xyzw))
            .collect();
        let p0 = *pitches.first()?;
        Some(pitches.iter().fold(0.0f64, |m, p| m.max((p - p0).abs())))
    }

    fn poll(&mut self) {
        while let Ok(Some(m)) = self.tele_rx.receive() {
            self.tele
                .push((m.state_stamp_ns, m.controller_state, m.com, m.com_ref));
            self.tele_all.push(m);
        }
        while let Ok(Some(g)) = self.truth_rx.receive() {
            self.truth_all.push(g);
            self.truth.push((
                g.header.stamp_ns,
                g.header.sim_time_ns as f64 * 1e-9,
                g.com,
                g.fell,
            ));
        }
        while let Ok(Some(s)) = self.state_rx.receive() {
            self.states
                .push((s.header.sim_time_ns as f64 * 1e-9, s.mode, s.header.stamp_ns));
        }
    }

    fn robot_time(&self) -> f64 {
        self.truth.last().map_or(0.0, |g| g.1)
    }

    /// The ground-truth sample of a state stamp (within 0.5 ms).
    fn truth_at(&self, stamp: u64) -> Option<&(u64, f64, [f64; 3], u32)> {
        let i = self.truth.partition_point(|g| g.0 < stamp);
        [i.checked_sub(1), Some(i)]
            .into_iter()
            .flatten()
            .filter_map(|k| self.truth.get(k))
            .min_by_key(|g| g.0.abs_diff(stamp))
            .filter(|g| g.0.abs_diff(stamp) < 500_000)
    }

    /// Robot time at which the controller first balanced.
    fn balancing_from(&self) -> Option<f64> {
        use wbc_ipc::ControllerState;
        self.tele
            .iter()
            .filter(|t| t.1 == ControllerState::Balancing as u32)
            .find_map(|t| self.truth_at(t.0).map(|g| g.1))
    }

    /// Robot time of the first telemetry sample in state Safe after `from`.
    fn safe_after(&self, from: f64) -> Option<f64> {
        self.tele
            .iter()
            .filter(|t| t.1 == wbc_ipc::ControllerState::Safe as u32)
            .filter_map(|t| self.truth_at(t.0).map(|g| g.1))
            .find(|&s| s > from)
    }

    /// The lateral CoM error while balancing in `[from, to)` of robot time, true and as
    /// the controller estimates it. The true one is the ground truth's CoM in the
    /// controller's world (offset at the first controlled sample, as
    /// wbc_e2e::true_errors) against the reference; a true error far from the estimate's
    /// is the join's, not the robot's.
    fn lateral(&self, from: f64, to: f64) -> Lateral {
        use wbc_ipc::ControllerState;
        let controlled =
            |s: u32| s == ControllerState::Balancing as u32 || s == ControllerState::Blending as u32;
        let joined: Vec<_> = self
            .tele
            .iter()
            .filter_map(|t| self.truth_at(t.0).map(|g| (t, g)))
            .collect();
        let Some((t0, g0)) = joined.iter().find(|(t, _)| controlled(t.1)) else {
            return Lateral {
                offset: f64::NAN,
                ..Lateral::default()
            };
        };
        let offset = g0.2[1] - t0.2[1];
        let (truth, estimate): (Vec<f64>, Vec<f64>) = joined
            .iter()
            .filter(|(t, g)| g.1 >= from && g.1 < to && t.1 == ControllerState::Balancing as u32)
            .map(|(t, g)| (g.2[1] - offset - t.3[1], t.2[1] - t.3[1]))
            .unzip();
        let rms = |e: &[f64]| (e.iter().map(|e| e * e).sum::<f64>() / e.len().max(1) as f64).sqrt();
        let max = |e: &[f64]| e.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        Lateral {
            true_rms: rms(&truth),
            true_max: max(&truth),
            estimate_rms: rms(&estimate),
            estimate_max: max(&estimate),
            offset,
            samples: truth.len(),
        }
    }
}

/// [`Seen::lateral`]: m, or 0 without a controlled sample (the offset then NaN).
#[derive(Default)]
struct Lateral {
    true_rms: f64,
    true_max: f64,
    estimate_rms: f64,
    estimate_max: f64,
    offset: f64,
    samples: usize,
}

/// The pitch of an orientation `[x, y, z, w]`, rad (about the world's y axis).
fn pitch_of(q: &[f64; 4]) -> f64 {
    let (x, y, z, w) = (q[0], q[1], q[2], q[3]);
    (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin()
}

/// Polls `w` for `wall` of wall time or until `done`.
fn watch_for(w: &mut Seen, wall: Duration, procs: &mut [&mut Proc], done: impl Fn(&Seen) -> bool) {
    let end = Instant::now() + wall;
    while Instant::now() < end && !done(w) {
        w.poll();

        for p in procs.iter_mut() {
            assert!(p.running(), "{} exited:\n{}", p.log.display(), p.log());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    w.poll();
}

/// plant ⇄ wbc-yarp robot ⇄ YARP ⇄ wbc-yarp bridge ⇄ wbc-controller: the seed's sway
/// balanced through YARP, two ±60 N lateral pushes, then the bridge killed.
#[test]
#[ignore = "real time through seven processes: scripts/test runs it alone after the rest"]
fn the_controller_balances_the_plant_through_yarp() {
    use wbc_ipc::{push_request, PushRequest};
    let Some(y) = Yarp::start("robot-loop") else {
        return;
    };
    let mut y = y.with_server();
    // The plant and the robot side stand for the robot's hardware, which has computers
    // of its own: on SCHED_FIFO too, so that the test's own threads, the name server
    // and the probe do not starve them, but below the bridge and the controller
    // (`test_priority`), whose latency is measured here.
    y.hardware_priority = (common::test_priority() > 5).then(|| common::test_priority() as i32 - 5);
    let rtf = common::rtf();
    let plant_names = ChannelNames::unique_for_test("rl-plant");
    let ctrl_names = ChannelNames::unique_for_test("rl-ctrl");
    let (mut plant, mut robot) = y.emulated_icub(&plant_names, rtf);

    let bridge_cfg = common::bridge_config(&ctrl_names, rtf);
    let mut bridge = y.bridge(&bridge_cfg);

    let mut ctrl = y.controller(&ctrl_names);

    let mut w = Seen::new(&plant_names, &ctrl_names);
    watch_for(
        &mut w,
        Duration::from_secs(90),
        &mut [&mut plant, &mut robot, &mut ctrl],
        |w| w.balancing_from().is_some() || w.safe_after(0.0).is_some(),
    );
    let Some(t0) = w.balancing_from() else {
        panic!(
            "the controller never balanced; the blend:\n{}\ncontroller log:\n{}\nbridge log:\n{}\nrobot log:\n{}",
            w.blend_trace(1.5),
            ctrl.log(),
            bridge.log(),
            robot.log()
        );
    };
    let sway_s = 8.0;
    let until = |t: f64| move |w: &Seen| w.robot_time() >= t;
    // `wbc-probe latency` over the sway: it reports the bridge's own overhead (from the
    // bridge's timing channel) beside the controller's figures.
    let probe_json = y.dir.join("latency.json");
    let mut probe = std::process::Command::new(common::workspace_bin("wbc-probe"));
    probe
        .args(["latency", "--display", "none", "--nominal-period-us", "10000"])
        .args([
            "--prefix",
            ctrl_names.robot(),
            "--controller-prefix",
            ctrl_names.controller(),
        ])
        .args(["--duration", &format!("{}", sway_s / rtf)])
        .arg("--json")
        .arg(&probe_json);
    let mut probe = Proc::spawn(probe, y.dir.join("probe.log"));
    watch_for(
        &mut w,
        Duration::from_secs_f64(3.0 * sway_s / rtf + 10.0),
        &mut [&mut plant, &mut robot, &mut ctrl],
        until(t0 + 1.0 + sway_s),
    );
    let sway = w.lateral(t0 + 1.0, t0 + 1.0 + sway_s);
    let _ = probe.child.wait();
    let latency: serde_json::Value = std::fs::read_to_string(&probe_json)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_else(|| panic!("no latency report from wbc-probe:\n{}", probe.log()));
    let figure = |k: &str| {
        let p = &latency[k];
        format!(
            "p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs ({} samples)",
            p["p50"].as_f64().unwrap_or(f64::NAN),
            p["p99"].as_f64().unwrap_or(f64::NAN),
            p["max"].as_f64().unwrap_or(f64::NAN),
            p["count"]
        )
    };
    eprintln!(
        "wbc-probe latency over the sway: bridge sample → state {}; bridge command → robot {}; sensor → torque published {}",
        figure("bridge_state_us"),
        figure("bridge_command_us"),
        figure("sensor_to_torque_us")
    );
    let (rms, max, n) = (sway.true_rms, sway.true_max, sway.samples);
    let (est_rms, est_max, truth_offset) = (sway.estimate_rms, sway.estimate_max, sway.offset);
    let excursion = w.takeover_pitch_excursion(2.0).unwrap_or(f64::NAN);
    eprintln!(
        "through YARP at real-time factor {rtf}: take-over, true base pitch within {:.4} rad of its start for 2 s; seed sway, {n} samples, true lateral CoM error rms {:.3} mm, max {:.3} mm (estimate: {:.3} mm rms); safe at {:?}",
        excursion,
        rms * 1e3,
        max * 1e3,
        est_rms * 1e3,
        w.safe_after(t0)
    );
    assert_eq!(
        w.safe_after(t0),
        None,
        "the controller went safe; its log:\n{}\nthe bridge's errors: {}\nthe robot side's torque timeouts: {}",
        ctrl.log(),
        bridge.log().lines().filter(|l| l.contains("ERROR")).collect::<Vec<_>>().join(" | "),
        robot.log().lines().filter(|l| l.contains("torque reference")).collect::<Vec<_>>().join(" | ")
    );
    // The take-over is bumpless: 2–5 mrad measured. A blend that mixed the measured and
    // the law's torques let the base pitch 0.35 rad (the torso past its limit) in half
    // the runs, and 0.05 rad in the others.
    assert!(
        excursion <= 0.02,
        "the take-over moved the base's pitch by {excursion:.4} rad (floor 0.02); the blend:\n{}",
        w.blend_trace(2.0)
    );
    assert!(
        n as f64 > 0.5 * 100.0 * sway_s,
        "only {n} samples joined to the ground truth"
    );
    assert!(w.truth.iter().all(|g| g.3 == 0), "the robot fell");

    // ±60 N at the chest for 0.1 s, 3 s apart.
    let node = wbc_ipc::create_node("wbc-yarp-robot-push").unwrap();
    let push_tx = push_request(&node, &plant_names).unwrap().publisher().unwrap();
    let mut survived = Vec::new();
    for (k, fy) in [60.0, -60.0].into_iter().enumerate() {
        let mut p = PushRequest::new("chest", [0.0, fy, 0.0], [0.0; 3], 100_000_000, 0).unwrap();
        p.header = wbc_ipc::Header::now(k as u64 + 1, 0);
        let at = w.robot_time();
        push_tx.publish(&p).unwrap();
        watch_for(
            &mut w,
            Duration::from_secs_f64(3.0 * 3.0 / rtf + 5.0),
            &mut [&mut plant, &mut robot, &mut ctrl],
            until(at + 3.0),
        );
        let fell = w.truth.iter().any(|g| g.1 >= at && g.3 != 0);
        let safe = w.safe_after(at);
        let peak = w.lateral(at, at + 3.0).true_max;
        eprintln!(
            "push {fy:+} N at robot time {at:.2} s: fell {fell}, safe at {safe:?}, peak true lateral CoM error {:.2} mm",
            peak * 1e3
        );
        survived.push(!fell && safe.is_none());
    }

    // The bridge dies: its torques stop, the robot side holds position.
    // The kill's robot time: the plant's last state before it, plus the monotonic time
    // since that state was published (its stamp) at the plant's rate. The hold's: the
    // plant's own log of the mode change (its 0.5 ms step). States alone would give both
    // only to their 10 ms.
    // SAFETY: a plain kill(2) on our own child.
    unsafe { libc::kill(bridge.child.id() as i32, libc::SIGKILL) };
    let kill_ns = wbc_ipc::monotonic_ns();
    let _ = bridge.child.wait();
    let hold_line = |plant: &Proc, after: f64| {
        plant.log().lines().find_map(|l| {
            let t: f64 = l
                .split("mode position at t = ")
                .nth(1)?
                .split_whitespace()
                .next()?
                .parse()
                .ok()?;
            (t > after).then_some(t)
        })
    };
    watch_for(
        &mut w,
        Duration::from_secs(5),
        &mut [&mut plant, &mut robot],
        |w| {
            w.states
                .last()
                .is_some_and(|s| s.2 > kill_ns && s.1 == ControlMode::Position as u32)
        },
    );
    let last = w.states.iter().rev().find(|s| s.2 <= kill_ns).copied();
    let killed_at = last.map(|(t, _, stamp)| t + (kill_ns - stamp) as f64 * 1e-9 * rtf);
    let held = killed_at.and_then(|k| hold_line(&plant, k - 0.0005));
    w.write_trace(&y.dir.join("trace.csv"));
    eprintln!(
        "bridge SIGKILLed at robot time {killed_at:.4?} s: position hold at {held:.4?} s ({:.1?} ms of robot time later); robot side: {}",
        killed_at.zip(held).map(|(k, h)| (h - k) * 1e3),
        robot.log().lines().filter(|l| l.contains("torque reference")).collect::<Vec<_>>().join(" | ")
    );
    let killed_at = killed_at.expect("no plant state before the kill");
    let held = held.unwrap_or_else(|| {
        panic!(
            "the robot side never held position after the bridge died; plant log:\n{}",
            plant.log()
        )
    });
    assert!(
        survived.iter().all(|s| *s),
        "a ±60 N push was not survived: {survived:?}"
    );
    // The robot side's torque timeout is 20 ms of robot time from the last reference it
    // received, which came before the kill, or after it by the YARP hop of a command
    // already sent (under 1 ms); the plant takes the hold at its next 0.5 ms step.
    assert!(
        held - killed_at <= 0.020 + 0.0015,
        "position hold {:.1} ms of robot time after the bridge died",
        (held - killed_at) * 1e3
    );
    // The probe saw the bridge's own figures on both paths (their values are this
    // machine's, printed above and in docs/real-robot.md, not judged here).
    for k in ["bridge_state_us", "bridge_command_us"] {
        assert!(
            latency[k]["count"].as_u64().unwrap_or(0) > 100,
            "wbc-probe latency saw no bridge figures ({k}): {latency}"
        );
    }
    assert!(
        rms <= 0.5e-3,
        "seed sway through YARP: true CoM error rms {:.3} mm > 0.5 mm (the controller's own estimate: {:.3} mm rms, {:.3} mm max; the truth's offset to the controller's world, taken at the first controlled sample: {:.3} mm)",
        rms * 1e3,
        est_rms * 1e3,
        est_max * 1e3,
        truth_offset * 1e3
    );
    let _ = &mut y;
}

/// Samples of one wbc channel, kept by their `CLOCK_MONOTONIC` stamp.
fn drain<T: wbc_ipc::Message>(rx: &wbc_ipc::Rx<T>, stamp: impl Fn(&T) -> u64, into: &mut Vec<(u64, T)>) {
    while let Ok(Some(m)) = rx.receive() {
        into.push((stamp(&m), m));
    }
}

/// plant ⇄ wbc-yarp robot ⇄ YARP ⇄ wbc-yarp bridge: what the bridge publishes is what
/// the plant published, joint by joint by name (positions, velocities, torques), F/T and
/// IMU, with the plant's stamps: every hop converts units and order and back again, and
/// a slip in any of them is seen here and not as a controller that cannot balance.
#[test]
fn the_bridge_republishes_the_plants_state_through_yarp() {
    use wbc_ipc::{ft_measure, imu_measure, joint_info, FtMeasure, FtSensor, ImuMeasure, JointInfo};
    let Some(mut s) = setup("robot-echo") else {
        return;
    };
    let ctrl_names = ChannelNames::unique_for_test("echo-ctrl");
    let mut bridge = s.y.bridge(&common::bridge_config(&ctrl_names, 1.0));
    let node = create_node("wbc-yarp-echo").unwrap();
    let sides = [&s.names, &ctrl_names];
    let info = |n: &ChannelNames| -> JointInfo {
        let rx = joint_info(&node, n).unwrap().subscriber().unwrap();
        let end = Instant::now() + Duration::from_secs(60);
        loop {
            if let Ok(Some(m)) = rx.receive() {
                return m;
            }
            assert!(Instant::now() < end, "no joint description on {}", n.robot());
            std::thread::sleep(Duration::from_millis(10));
        }
    };
    let infos = sides.map(info);
    let state_rx = sides.map(|n| joint_state(&node, n).unwrap().subscriber().unwrap());
    let ft_rx = sides.map(|n| {
        ft_measure(&node, n, FtSensor::LeftFoot)
            .unwrap()
            .subscriber()
            .unwrap()
    });
    let leg_rx = sides.map(|n| {
        ft_measure(&node, n, FtSensor::RightLeg)
            .unwrap()
            .subscriber()
            .unwrap()
    });
    let imu_rx = sides.map(|n| imu_measure(&node, n).unwrap().subscriber().unwrap());
    let mut states: [Vec<(u64, JointState)>; 2] = Default::default();
    let mut fts: [Vec<(u64, FtMeasure)>; 2] = Default::default();
    let mut legs: [Vec<(u64, FtMeasure)>; 2] = Default::default();
    let mut imus: [Vec<(u64, ImuMeasure)>; 2] = Default::default();
    let end = Instant::now() + Duration::from_secs(3);
    while Instant::now() < end {
        for k in 0..2 {
            drain(&state_rx[k], |m| m.header.stamp_ns, &mut states[k]);
            drain(&ft_rx[k], |m| m.header.stamp_ns, &mut fts[k]);
            drain(&leg_rx[k], |m| m.header.stamp_ns, &mut legs[k]);
            drain(&imu_rx[k], |m| m.header.stamp_ns, &mut imus[k]);
        }
        assert!(
            bridge.child.try_wait().unwrap().is_none(),
            "bridge exited:\n{}",
            bridge.log()
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    // The same sample on both sides: the stamp YARP carried, to a few µs.
    fn pairs<'a, T>(a: &'a [(u64, T)], b: &'a [(u64, T)]) -> Vec<(&'a T, &'a T)> {
        b.iter()
            .filter_map(|(t, m)| {
                a.iter()
                    .min_by_key(|(u, _)| u.abs_diff(*t))
                    .filter(|(u, _)| u.abs_diff(*t) < 50_000)
                    .map(|(_, p)| (p, m))
            })
            .collect()
    }
    let (plant_info, bridge_info) = (&infos[0], &infos[1]);
    // Matched by name. YARP 3.5's controlBoard_nws_yarp stamps each message with the
    // time stamps of its previous read of the device (its `run()` averages `times`
    // before `getEncodersTimed` refreshes them), so a board's message can carry the next
    // sample's values under this sample's stamp: each bridge value is the plant's of its
    // stamp or of the sample after, and most are of their stamp.
    let map: Vec<usize> = (0..bridge_info.len())
        .map(|j| {
            let name = bridge_info.name(j);
            plant_info
                .names()
                .position(|n| n == name)
                .unwrap_or_else(|| panic!("the bridge advertises {name}, the plant does not"))
        })
        .collect();
    let same = |p: &JointState, b: &JointState, i: usize, j: usize| {
        // YARP carries doubles in degrees: a round trip through ×180/π and back.
        (p.position[i] - b.position[j]).abs() < 1e-9
            && (p.velocity[i] - b.velocity[j]).abs() < 1e-9
            && (p.torque[i] - b.torque[j]).abs() < 1e-9
    };
    let (mut exact, mut next) = (0usize, 0usize);
    for (t, b) in &states[1] {
        let Some(k) = states[0].iter().position(|(u, _)| u.abs_diff(*t) < 50_000) else {
            continue;
        };
        for (j, &i) in map.iter().enumerate() {
            let p = &states[0][k].1;
            if same(p, b, i, j) {
                exact += 1;
            } else if states[0].get(k + 1).is_some_and(|(_, p1)| same(p1, b, i, j)) {
                next += 1;
            } else {
                panic!(
                    "{}: bridge q {} v {} τ {} at stamp {t} is neither the plant's state of that stamp (q {} v {} τ {}) nor the next",
                    bridge_info.name(j),
                    b.position[j],
                    b.velocity[j],
                    b.torque[j],
                    p.position[i],
                    p.velocity[i],
                    p.torque[i]
                );
            }
        }
    }
    let total = exact + next;
    assert!(
        total > 100 * map.len(),
        "only {total} joint values matched a plant state by stamp ({} bridge states)",
        states[1].len()
    );
    assert!(
        exact as f64 >= 0.8 * total as f64,
        "only {exact} of {total} joint values are the plant's of their own stamp"
    );
    for (what, a, b) in [
        ("l_foot F/T", &fts[0], &fts[1]),
        ("r_leg F/T", &legs[0], &legs[1]),
    ] {
        let p = pairs(a, b);
        assert!(p.len() > 100, "{what}: only {} samples matched", p.len());
        for (a, b) in p {
            for k in 0..6 {
                assert!(
                    (a.wrench[k] - b.wrench[k]).abs() < 1e-9,
                    "{what}: plant {:?}, bridge {:?}",
                    a.wrench,
                    b.wrench
                );
            }
        }
    }
    let p = pairs(&imus[0], &imus[1]);
    assert!(p.len() > 100, "IMU: only {} samples matched", p.len());
    for (a, b) in p {
        let dot: f64 = (0..4)
            .map(|k| a.orientation_xyzw[k] * b.orientation_xyzw[k])
            .sum();
        assert!(
            1.0 - dot.abs() < 1e-12,
            "IMU orientation: plant {:?}, bridge {:?}",
            a.orientation_xyzw,
            b.orientation_xyzw
        );
        for k in 0..3 {
            assert!(
                (a.angular_velocity[k] - b.angular_velocity[k]).abs() < 1e-9,
                "IMU gyro: plant {:?}, bridge {:?}",
                a.angular_velocity,
                b.angular_velocity
            );
            assert!(
                (a.linear_acceleration[k] - b.linear_acceleration[k]).abs() < 1e-9,
                "IMU accelerometer: plant {:?}, bridge {:?}",
                a.linear_acceleration,
                b.linear_acceleration
            );
        }
    }
    eprintln!(
        "{} bridge states: {exact} joint values of their own stamp, {next} of the next sample (YARP's stamp lag)",
        states[1].len()
    );
    bridge.terminate();
    let _ = bridge.child.wait();
    for l in bridge.log().lines().filter(|l| l.contains("bridge overhead")) {
        eprintln!("{l}");
    }
    let _ = (&mut s.plant, &mut s.robot);
}
