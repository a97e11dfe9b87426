//! `wbc-yarp robot` against real YARP: `wbc-plant` in real time on the wbc channels, the
//! robot side serving it on a private YARP network, and YARP's own tools (`yarp rpc`,
//! `yarp read`) as the clients. Skipped, with the reason printed, when the crate was
//! built without YARP.

mod common;

use std::io::Read;
use std::process::Stdio;
use std::time::{Duration, Instant};

use common::{Proc, Yarp};
use wbc_ipc::{create_node, joint_state, ChannelNames, ControlMode, JointState};

const DEG: f64 = std::f64::consts::PI / 180.0;
const LEFT_LEG: [&str; 6] = [
    "l_hip_pitch",
    "l_hip_roll",
    "l_hip_yaw",
    "l_knee",
    "l_ankle_pitch",
    "l_ankle_roll",
];

/// The numbers of the first parenthesised list in a `yarp rpc` reply.
fn numbers_in(reply: &str) -> Vec<f64> {
    let Some(open) = reply.find('(') else { return Vec::new() };
    let Some(close) = reply[open..].find(')') else { return Vec::new() };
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
    let plant = y.plant(&names, 1.0, "");
    let robot = y.robot(&names);
    let mut s = Setup { y, plant, robot, names };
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
        let rx = wbc_ipc::joint_info(&node, &s.names).unwrap().subscriber().unwrap();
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
    assert!(names_reply.contains("l_knee"), "axis 3 of left_leg: {names_reply:?}");

    // yarp read on state:o: six encoders per bottle.
    let mut reader = s
        .y
        .cmd("yarp")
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
        .map(|l| l.split_whitespace().filter_map(|w| w.parse().ok()).collect::<Vec<f64>>())
        .filter(|v| v.len() == 6)
        .collect();
    assert!(lines.len() >= 20, "state:o at 100 Hz, got {} lines:\n{out}", lines.len());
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
    assert!(seen_torque, "the plant never reported torque mode; robot log:\n{}", s.robot.log());
    assert!(s.robot.log().contains("requesting Torque"), "{}", s.robot.log());

    // A mode the plant does not have is refused by name.
    let reply = s.y.rpc("/icub/left_leg/rpc:i", "set icmd cmod 3 vel");
    assert!(reply.contains("fail"), "velocity mode: {reply:?}");
    assert!(s.plant.running() && s.robot.running());
}

/// The real-time factor of the closed-loop test's plant: `WBC_YARP_ROBOT_RTF` (for a
/// machine that cannot hold real time), else 1.
fn rtf() -> f64 {
    std::env::var("WBC_YARP_ROBOT_RTF")
        .ok()
        .and_then(|v| v.parse().ok())
        .filter(|v: &f64| *v > 0.0 && *v <= 1.0)
        .unwrap_or(1.0)
}

/// `text` with the first line starting with `key =` replaced by `line`.
fn replace_line(text: &str, key: &str, line: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let i = lines
        .iter()
        .position(|l| l.trim_start().starts_with(&format!("{key} =")))
        .unwrap_or_else(|| panic!("no line `{key} = …`"));
    lines[i] = line.to_string();
    lines.join("\n") + "\n"
}

/// Polls `w` for `wall` of wall time or until `done`.
fn watch_for(w: &mut wbc_e2e::Watcher, wall: Duration, procs: &mut [&mut Proc], done: impl Fn(&wbc_e2e::Watcher) -> bool) {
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
fn the_controller_balances_the_plant_through_yarp() {
    use wbc_ipc::{push_request, ControllerState, PushRequest};
    let Some(y) = Yarp::start("robot-loop") else { return };
    let mut y = y.with_server();
    let rtf = rtf();
    let plant_names = ChannelNames::unique_for_test("rl-plant");
    let ctrl_names = ChannelNames::unique_for_test("rl-ctrl");
    let mut plant = y.plant(&plant_names, rtf, "");
    let mut robot = y.robot(&plant_names);
    let deadline = Instant::now() + Duration::from_secs(60);
    while !y.exists("/icub/head/inertials/measures:o") {
        assert!(robot.running() && Instant::now() < deadline, "robot side:\n{}", robot.log());
        std::thread::sleep(Duration::from_millis(100));
    }

    // The bridge on the robot's YARP ports, publishing for the controller on its own
    // prefixes. Its watchdog is in wall time: at a real-time factor below 1 the
    // controller's commands come that much less often.
    let bridge_cfg = std::fs::read_to_string(common::repo().join("config/yarp.toml")).unwrap();
    let bridge_cfg = replace_line(&bridge_cfg, "robot_prefix", &format!("robot_prefix = {:?}", ctrl_names.robot()));
    let bridge_cfg = replace_line(
        &bridge_cfg,
        "controller_prefix",
        &format!("controller_prefix = {:?}", ctrl_names.controller()),
    );
    let bridge_cfg = replace_line(
        &bridge_cfg,
        "command_timeout_s",
        &format!("command_timeout_s = {}", 0.02 / rtf),
    );
    let mut bridge = y.bridge(&bridge_cfg);

    let ctrl_cfg = std::fs::read_to_string(common::repo().join("config/controller-icub.toml")).unwrap();
    let model = common::repo().join("models/iCubGenova04/model.urdf");
    let ctrl_cfg = replace_line(&ctrl_cfg, "path", &format!("path = {:?}", model.display().to_string()));
    let ctrl_path = y.dir.join("controller.toml");
    std::fs::write(&ctrl_path, ctrl_cfg).unwrap();
    let mut c = std::process::Command::new(common::workspace_bin("wbc-controller"));
    c.arg("--config")
        .arg(&ctrl_path)
        .args(["--mode", "event", "--prefix", ctrl_names.robot()])
        .args(["--controller-prefix", ctrl_names.controller()])
        .env("RUST_LOG", "info");
    let mut ctrl = Proc::spawn(c, y.dir.join("controller.log"));

    // Telemetry from the controller's prefix, ground truth and states from the plant's.
    let mut w = wbc_e2e::Watcher::new(&ChannelNames::new(plant_names.robot(), ctrl_names.controller()).unwrap());
    let balancing = |w: &wbc_e2e::Watcher| {
        w.seen
            .telemetry
            .iter()
            .any(|t| t.state == ControllerState::Balancing as u32)
    };
    watch_for(&mut w, Duration::from_secs(90), &mut [&mut plant, &mut robot, &mut ctrl], balancing);
    assert!(
        balancing(&w),
        "the controller never balanced; controller log:\n{}\nbridge log:\n{}\nrobot log:\n{}",
        ctrl.log(),
        bridge.log(),
        robot.log()
    );
    let t0 = wbc_e2e::balancing_start(&w.seen);
    let sway_s = 8.0;
    let robot_time = |w: &wbc_e2e::Watcher| w.last_sim_time();
    let until = |t: f64| move |w: &wbc_e2e::Watcher| robot_time(w) >= t;
    watch_for(
        &mut w,
        Duration::from_secs_f64(3.0 * sway_s / rtf + 10.0),
        &mut [&mut plant, &mut robot, &mut ctrl],
        until(t0 + 1.0 + sway_s),
    );
    let (rms, max, n) = wbc_e2e::true_tracking(&w.seen, t0 + 1.0, t0 + 1.0 + sway_s);
    let safe_at = |w: &wbc_e2e::Watcher, from: f64| {
        w.seen
            .telemetry
            .iter()
            .find(|t| t.t > from && t.state == ControllerState::Safe as u32)
            .map(|t| t.t)
    };
    eprintln!(
        "through YARP at real-time factor {rtf}: seed sway, {n} samples, true lateral CoM error rms {:.3} mm, max {:.3} mm; safe at {:?}",
        rms * 1e3,
        max * 1e3,
        safe_at(&w, t0)
    );
    assert!(n as f64 > 0.8 * 100.0 * sway_s, "only {n} samples with ground truth");
    assert_eq!(safe_at(&w, t0), None, "the controller went safe; its log:\n{}", ctrl.log());
    wbc_e2e::check_stays_up(&w.seen, t0);

    // ±60 N at the chest for 0.1 s, 3 s apart.
    let node = wbc_ipc::create_node("wbc-yarp-robot-push").unwrap();
    let push_tx = push_request(&node, &plant_names).unwrap().publisher().unwrap();
    let mut survived = Vec::new();
    for (k, fy) in [60.0, -60.0].into_iter().enumerate() {
        let mut p = PushRequest::new("chest", [0.0, fy, 0.0], [0.0; 3], 100_000_000, 0).unwrap();
        p.header = wbc_ipc::Header::now(k as u64 + 1, 0);
        let at = robot_time(&w);
        push_tx.publish(&p).unwrap();
        watch_for(
            &mut w,
            Duration::from_secs_f64(3.0 * 3.0 / rtf + 5.0),
            &mut [&mut plant, &mut robot, &mut ctrl],
            until(at + 3.0),
        );
        let fell = w.seen.truth.iter().any(|t| t.t >= at && t.fell != 0);
        let safe = safe_at(&w, at);
        let peak = w
            .seen
            .telemetry
            .iter()
            .filter(|t| t.t >= at)
            .map(|t| t.error)
            .fold(0.0, f64::max);
        eprintln!(
            "push {fy:+} N at robot time {at:.2} s: fell {fell}, safe at {safe:?}, peak CoM error {:.2} mm",
            peak * 1e3
        );
        survived.push(!fell && safe.is_none());
    }

    // The bridge dies: its torques stop, the robot side holds position.
    let before = robot_time(&w);
    // SAFETY: a plain kill(2) on our own child.
    unsafe { libc::kill(bridge.child.id() as i32, libc::SIGKILL) };
    let _ = bridge.child.wait();
    let killed_at = {
        w.poll();
        w.seen.state.last().map_or(before, |s| s.t)
    };
    let hold = |w: &wbc_e2e::Watcher| {
        w.seen
            .state
            .iter()
            .find(|s| s.t > killed_at && s.mode == ControlMode::Position as u32)
            .map(|s| s.t)
    };
    watch_for(&mut w, Duration::from_secs(5), &mut [&mut plant, &mut robot], |w| hold(w).is_some());
    let held = hold(&w);
    eprintln!(
        "bridge SIGKILLed at robot time {killed_at:.3} s: position hold at {held:?} ({:?} ms of robot time later); robot side: {}",
        held.map(|h| ((h - killed_at) * 1e3).round()),
        robot.log().lines().filter(|l| l.contains("torque reference")).collect::<Vec<_>>().join(" | ")
    );
    let held = held.expect("the robot side never held position after the bridge died");
    assert!(
        survived.iter().all(|s| *s),
        "a ±60 N push was not survived: {survived:?}"
    );
    assert!(
        held - killed_at <= 0.040,
        "position hold {:.0} ms of robot time after the bridge died",
        (held - killed_at) * 1e3
    );
    assert!(rms <= 0.5e-3, "seed sway through YARP: true CoM error rms {:.3} mm > 0.5 mm", rms * 1e3);
    let _ = &mut y;
}
