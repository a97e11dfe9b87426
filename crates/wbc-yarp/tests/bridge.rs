//! `wbc-yarp bridge` against real YARP: a private name server, fakeMotionControl boards
//! and a fakeIMU (yarpdev), the bridge process, and a controller over the wbc channels.
//! Skipped, with the reason printed, when the crate was built without YARP.

mod common;

use std::io::{BufRead, BufReader};
use std::process::Stdio;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use common::{fake_config, start_fake_robot, Controller, Yarp, DEG};
use wbc_ipc::{ChannelNames, ControlMode, ModeRejectReason, FAULT_SENSOR, FAULT_WATCHDOG};

const JOINTS: [&str; 15] = [
    "torso_pitch",
    "torso_roll",
    "torso_yaw",
    "l_hip_pitch",
    "l_hip_roll",
    "l_hip_yaw",
    "l_knee",
    "l_ankle_pitch",
    "l_ankle_roll",
    "r_hip_pitch",
    "r_hip_roll",
    "r_hip_yaw",
    "r_knee",
    "r_ankle_pitch",
    "r_ankle_roll",
];

/// A running fake robot, bridge and controller.
struct Setup {
    y: Yarp,
    bridge: common::Bridge,
    c: Controller,
}

fn setup(tag: &str) -> Option<Setup> {
    let mut y = Yarp::start(tag)?.with_server();
    start_fake_robot(&mut y);
    let names = ChannelNames::unique_for_test(tag);
    let c = Controller::new(&names, false);
    let bridge = y.bridge(&fake_config(&names));
    let mut s = Setup { y, bridge, c };
    let deadline = Instant::now() + Duration::from_secs(30);
    while s.c.state(Duration::from_millis(200)).is_none() {
        let exited = s.bridge.child.try_wait().unwrap();
        if exited.is_some() || Instant::now() > deadline {
            panic!(
                "no state from the bridge ({exited:?}); its log:\n{}",
                s.bridge.log()
            );
        }
    }
    Some(s)
}

#[test]
fn advertises_the_configured_joints_and_positions_in_radians() {
    let Some(s) = setup("names") else { return };
    let info = s.c.info(Duration::from_secs(5));
    let names: Vec<&str> = info.names().collect();
    assert_eq!(
        names, JOINTS,
        "advertised order = the configuration's, matched by name"
    );
    let st = s.c.state(Duration::from_secs(2)).unwrap();
    assert_eq!(st.n as usize, JOINTS.len());
    assert_eq!(st.names_checksum, info.names_checksum);
    assert_eq!(
        st.mode,
        ControlMode::Position as u32,
        "the bridge starts in position hold"
    );

    // l_knee is axis 3 of the left leg; torso_pitch axis 2 of the torso (advertised first).
    let r1 = s.y.rpc("/icubSim/left_leg/rpc:i", "set pos 3 30");
    let r2 = s.y.rpc("/icubSim/torso/rpc:i", "set pos 2 -12.5");
    let knee = JOINTS.iter().position(|j| *j == "l_knee").unwrap();
    let got =
        s.c.state_where(Duration::from_secs(5), |st| {
            (st.position[knee] - 30.0 * DEG).abs() < 1e-6 && (st.position[0] + 12.5 * DEG).abs() < 1e-6
        })
        .unwrap_or_else(|| {
            panic!(
                "positions not seen in rad (rpc replies {r1:?} {r2:?}); last state {:?}; log:\n{}",
                s.c.state(Duration::from_secs(1))
                    .map(|s| s.position[..JOINTS.len()].to_vec()),
                s.bridge.log()
            )
        });
    assert!(got.header.stamp_ns > 0);
    // Nothing else moved.
    for (i, j) in JOINTS.iter().enumerate() {
        if i != knee && i != 0 {
            assert!(got.position[i].abs() < 1e-9, "{j} moved: {}", got.position[i]);
        }
    }
}

/// The streamed torques the bridge sends to `board`: a `yarp read` on the bridge's command
/// output port of that board. Returns the lines it prints.
fn read_command_port(y: &Yarp, board: &str) -> (std::process::Child, mpsc::Receiver<String>, String, String) {
    let ports = y.ports();
    let out = ports
        .iter()
        .find(|p| p.starts_with("/wbc-yarp") && p.contains(board) && p.ends_with("command:o"))
        .unwrap_or_else(|| panic!("no command output port of the bridge for {board} among {ports:?}"))
        .clone();
    let reader = format!("/test/read{}", board.replace('/', "_"));
    let mut child = y
        .cmd("yarp")
        .args(["read", &reader, &out])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    (child, rx, out, reader)
}

/// A controller on its own thread: asks for torque mode, then answers every state with
/// `tau` until `stop`. Sends the mode answer back first; returns the commands sent.
fn commanding(
    names: ChannelNames,
    tau: Vec<f64>,
    stop: Arc<AtomicBool>,
) -> (
    std::thread::JoinHandle<u64>,
    mpsc::Receiver<wbc_ipc::ModeResponse>,
) {
    let (tx, rx) = mpsc::channel();
    let h = std::thread::spawn(move || {
        let mut c = Controller::new(&names, true);
        let reply = c
            .modes
            .request(ControlMode::Torque, Duration::from_secs(2))
            .unwrap();
        tx.send(reply).unwrap();
        let mut sent = 0;
        let mut last = 0;
        while !stop.load(Ordering::SeqCst) {
            if let Some(st) = c.state(Duration::from_millis(50)) {
                if st.header.seq != last {
                    last = st.header.seq;
                    c.command(&st, &tau);
                    sent += 1;
                }
            }
        }
        sent
    });
    (h, rx)
}

const BOARDS: [(&str, usize); 3] = [
    ("/icubSim/torso", 3),
    ("/icubSim/left_leg", 6),
    ("/icubSim/right_leg", 6),
];

#[test]
fn torque_mode_on_every_board_torques_on_the_wire_and_the_watchdog() {
    let Some(s) = setup("torque") else { return };
    // l_knee (advertised 6) gets 2.5 N·m, l_ankle_roll (8) −1.25; the rest 0.
    let mut tau = vec![0.0; JOINTS.len()];
    tau[6] = 2.5;
    tau[8] = -1.25;
    let stop = Arc::new(AtomicBool::new(false));
    let (thread, replies) = commanding(s.c.names.clone(), tau, stop.clone());
    let reply = replies.recv_timeout(Duration::from_secs(5)).unwrap();
    assert!(
        reply.is_accepted(),
        "torque refused: {reply:?}; log:\n{}",
        s.bridge.log()
    );
    for (board, n) in BOARDS {
        for j in 0..n {
            assert_eq!(
                s.y.board_mode(board, j),
                "torq",
                "{board} joint {j}; log:\n{}",
                s.bridge.log()
            );
        }
    }
    let st =
        s.c.state_where(Duration::from_secs(2), |st| st.mode == ControlMode::Torque as u32)
            .unwrap();
    assert_eq!(st.fault, 0, "{st:?}");

    let (mut reader, lines, out_port, reader_port) = read_command_port(&s.y, "left_leg");
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut seen = None;
    while Instant::now() < deadline && seen.is_none() {
        if let Ok(line) = lines.recv_timeout(Duration::from_millis(100)) {
            if line.contains("2.5") {
                seen = Some(line);
            }
        }
    }
    // Disconnected before it goes: the bridge's port is not left writing to a dead peer.
    let _ =
        s.y.cmd("yarp")
            .args(["disconnect", &out_port, &reader_port])
            .output();
    let _ = reader.kill();
    let _ = reader.wait();
    let line = seen.unwrap_or_else(|| {
        panic!(
            "no torques on the left leg's command port; log:\n{}",
            s.bridge.log()
        )
    });
    eprintln!("command bottle on the wire: {line}");
    // The bottle lists the board's joint indices, then their torques (N·m).
    let numbers: Vec<f64> = line
        .split(|c: char| c.is_whitespace() || c == '(' || c == ')')
        .filter_map(|w| w.parse().ok())
        .collect();
    assert!(numbers.len() >= 12, "{line}");
    let values = &numbers[numbers.len() - 6..];
    let indices = &numbers[numbers.len() - 12..numbers.len() - 6];
    assert_eq!(indices, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0], "{line}");
    assert_eq!(
        values,
        [0.0, 0.0, 0.0, 2.5, 0.0, -1.25],
        "axis 3 (l_knee) and 5 (l_ankle_roll): {line}"
    );

    // Commands stop: the watchdog holds within its 100 ms (tests/fake-robot.toml) plus a
    // poll and the boards' rpc.
    stop.store(true, Ordering::SeqCst);
    let sent = thread.join().unwrap();
    let stopped = Instant::now();
    assert!(sent > 10, "{sent} commands");
    let st =
        s.c.state_where(Duration::from_secs(2), |st| st.fault & FAULT_WATCHDOG != 0)
            .unwrap_or_else(|| panic!("no watchdog; log:\n{}", s.bridge.log()));
    let took = stopped.elapsed();
    assert_eq!(st.mode, ControlMode::Position as u32);
    assert!(took < Duration::from_millis(400), "watchdog after {took:?}");
    for (board, n) in BOARDS {
        for j in 0..n {
            assert_eq!(
                s.y.board_mode(board, j),
                "pos",
                "{board} joint {j} after the watchdog"
            );
        }
    }
    assert!(s.bridge.log().contains("watchdog"), "{}", s.bridge.log());

    // Torque mode again clears the fault (and the watchdog fires again: nobody commands).
    let mut modes = Controller::new(&s.c.names, false);
    let reply = modes
        .modes
        .request(ControlMode::Torque, Duration::from_secs(2))
        .unwrap();
    assert!(reply.is_accepted());
    assert_eq!(reply.fault & FAULT_WATCHDOG, 0);
}

/// A board that leaves torque mode on its own (its timeout, a fault, another YARP client)
/// while the controller keeps commanding: the bridge must not go on reporting torque
/// mode. Here another client sets one knee to position mode over the board's rpc.
#[test]
fn a_joint_leaving_torque_mode_on_its_board_holds_every_joint() {
    let Some(s) = setup("left") else { return };
    let stop = Arc::new(AtomicBool::new(false));
    let (thread, replies) = commanding(s.c.names.clone(), vec![0.0; JOINTS.len()], stop.clone());
    let reply = replies.recv_timeout(Duration::from_secs(5)).unwrap();
    assert!(
        reply.is_accepted(),
        "torque refused: {reply:?}; log:\n{}",
        s.bridge.log()
    );
    s.c.state_where(Duration::from_secs(2), |st| st.mode == ControlMode::Torque as u32)
        .unwrap();
    // Axis 3 of the left leg is l_knee.
    let answer = s.y.rpc("/icubSim/left_leg/rpc:i", "set icmd cmod 3 pos");
    assert!(answer.contains("ok"), "{answer:?}");
    let st =
        s.c.state_where(Duration::from_secs(2), |st| {
            st.mode == ControlMode::Position as u32
        })
        .unwrap_or_else(|| panic!("still torque mode after l_knee left it; log:\n{}", s.bridge.log()));
    // Not the watchdog: the commands kept coming.
    assert_eq!(st.fault & FAULT_WATCHDOG, 0, "{st:?}");
    stop.store(true, Ordering::SeqCst);
    assert!(thread.join().unwrap() > 0);
    let log = s.bridge.log();
    assert!(
        log.contains("left torque mode") && log.contains("l_knee in position"),
        "{log}"
    );
    for (board, n) in BOARDS {
        for j in 0..n {
            assert_eq!(s.y.board_mode(board, j), "pos", "{board} joint {j}");
        }
    }
}

#[test]
fn sigterm_leaves_the_joints_in_position_mode() {
    let Some(mut s) = setup("sigterm") else { return };
    let stop = Arc::new(AtomicBool::new(false));
    let (thread, replies) = commanding(s.c.names.clone(), vec![0.0; JOINTS.len()], stop.clone());
    assert!(replies
        .recv_timeout(Duration::from_secs(5))
        .unwrap()
        .is_accepted());
    assert_eq!(s.y.board_mode("/icubSim/right_leg", 2), "torq");
    s.bridge.terminate();
    assert_eq!(
        s.bridge.wait(Duration::from_secs(10)),
        Some(0),
        "{}",
        s.bridge.log()
    );
    stop.store(true, Ordering::SeqCst);
    thread.join().unwrap();
    for (board, n) in BOARDS {
        for j in 0..n {
            assert_eq!(s.y.board_mode(board, j), "pos", "{board} joint {j} after SIGTERM");
        }
    }
}

#[test]
fn the_imu_is_published_as_a_unit_quaternion_in_si() {
    let Some(s) = setup("imu") else { return };
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut imu = wbc_ipc::ImuMeasure::zeroed();
    while s.c.imu_rx.latest_into(&mut imu).unwrap() == 0 {
        assert!(
            Instant::now() < deadline,
            "no IMU sample; log:\n{}",
            s.bridge.log()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    wbc_ipc::validate_imu(&imu, None).unwrap();
    let norm: f64 = imu.orientation_xyzw.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!((norm - 1.0).abs() < 1e-9, "{imu:?}");
    // Published with the seq of a state, before it.
    let st = s.c.state(Duration::from_secs(1)).unwrap();
    assert!(
        imu.header.seq > 0 && imu.header.seq <= st.header.seq,
        "{imu:?} vs state {}",
        st.header.seq
    );
    eprintln!("IMU sample: {imu:?}");
}

#[test]
fn a_killed_board_is_a_sensor_fault_then_a_clear_error() {
    let Some(mut s) = setup("killed") else { return };
    let stop = Arc::new(AtomicBool::new(false));
    let (thread, replies) = commanding(s.c.names.clone(), vec![0.0; JOINTS.len()], stop.clone());
    assert!(replies
        .recv_timeout(Duration::from_secs(5))
        .unwrap()
        .is_accepted());
    s.c.state_where(Duration::from_secs(2), |st| st.mode == ControlMode::Torque as u32)
        .unwrap();
    s.y.kill("/icubSim/right_leg");
    let st =
        s.c.state_where(Duration::from_secs(3), |st| st.fault & FAULT_SENSOR != 0)
            .unwrap_or_else(|| panic!("no FAULT_SENSOR after the board died; log:\n{}", s.bridge.log()));
    assert_eq!(
        st.mode,
        ControlMode::Position as u32,
        "a lost board leaves torque mode"
    );
    stop.store(true, Ordering::SeqCst);
    thread.join().unwrap();
    let reply = Controller::new(&s.c.names, false)
        .modes
        .request(ControlMode::Torque, Duration::from_secs(2));
    if let Ok(r) = reply {
        assert!(!r.is_accepted());
        assert_eq!(r.reject_reason(), Ok(ModeRejectReason::FaultActive));
    }
    assert_eq!(
        s.bridge.wait(Duration::from_secs(20)),
        Some(1),
        "{}",
        s.bridge.log()
    );
    let log = s.bridge.log();
    assert!(
        log.contains("/icubSim/right_leg"),
        "the error names the board:\n{log}"
    );
}

#[test]
fn startup_errors_are_clear_and_have_their_exit_status() {
    let Some(y) = Yarp::start("startup") else { return };
    let names = ChannelNames::unique_for_test("startup");
    let fast = |c: String| {
        c.replace("open_attempts = 3", "open_attempts = 2")
            .replace("open_retry_delay_s = 0.5", "open_retry_delay_s = 0.1")
    };

    // No name server.
    let mut b = y.bridge(&fast(fake_config(&names)));
    assert_eq!(b.wait(Duration::from_secs(30)), Some(1), "{}", b.log());
    assert!(b.log().contains("no YARP name server answers"), "{}", b.log());
    drop(b);

    // A board missing.
    let mut y = y.with_server();
    y.board("/icubSim/torso", &["torso_yaw", "torso_roll", "torso_pitch"]);
    let mut b = y.bridge(&fast(fake_config(&names)));
    assert_eq!(b.wait(Duration::from_secs(30)), Some(1), "{}", b.log());
    assert!(
        b.log()
            .contains("control board /icubSim/left_leg: no port /icubSim/left_leg/rpc:i"),
        "{}",
        b.log()
    );
    drop(b);

    // A joint the board does not have: a configuration error, located.
    y.board(
        "/icubSim/left_leg",
        &[
            "l_hip_pitch",
            "l_hip_roll",
            "l_hip_yaw",
            "l_knee",
            "l_ankle_pitch",
            "l_ankle_roll",
        ],
    );
    y.board(
        "/icubSim/right_leg",
        &[
            "r_hip_pitch",
            "r_hip_roll",
            "r_hip_yaw",
            "r_knee",
            "r_ankle_pitch",
            "r_foot",
        ],
    );
    let mut b = y.bridge(&fast(fake_config(&names)));
    assert_eq!(b.wait(Duration::from_secs(30)), Some(2), "{}", b.log());
    let log = b.log();
    assert!(
        log.contains("boards[2].joints[5]")
            && log.contains("joint `r_ankle_roll` is not an axis of board /icubSim/right_leg"),
        "{log}"
    );
}
