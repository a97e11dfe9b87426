//! The probe against fake plants and controllers over real iceoryx2 channels, each test on
//! its own channel prefixes.

mod common;

use std::thread;
use std::time::Duration;

use common::wait_for;
use wbc_ipc::iceoryx2::prelude::PortFactory;
use wbc_ipc::*;
use wbc_probe::latency::{self, LatencyOptions, LatencyReport, Live};
use wbc_probe::ping::{self, Payload, Peer, PingOptions, Wake};
use wbc_probe::push::{self, PushOptions, Start};
use wbc_probe::record::{self, RecordOptions, RecordingMeta};
use wbc_probe::recording::Recording;
use wbc_probe::walk::{self, WalkCommand, WalkOptions};
use wbc_probe::Stop;

fn temp_dir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("wbc-probe-chan-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The telemetry of a balancing tick `k` whose state was stamped `stamp`: latency
/// 50 + (k mod 10) µs, compute 20 µs, period 1000 + (k mod 3) µs.
fn telemetry_tick(k: u64, stamp: u64) -> Telemetry {
    Telemetry {
        header: Header::new(k, stamp + 60_000, k * 1_000_000),
        state_seq: k,
        state_stamp_ns: stamp,
        state_sim_time_ns: k * 1_000_000,
        wake_ns: stamp + 5_000,
        compute_start_ns: stamp + 10_000,
        compute_end_ns: stamp + 30_000,
        torque_publish_ns: stamp + 50_000 + (k % 10) * 1_000,
        period_ns: 1_000_000 + (k % 3) * 1_000,
        deadline_misses: k / 100,
        ticks: k,
        controller_state: ControllerState::Balancing as u32,
        com: [0.01, 0.02 * (k as f64 * 1e-3).sin(), 0.5],
        n: 2,
        tau: {
            let mut t = [0.0; MAX_JOINTS];
            t[0] = k as f64;
            t[1] = -(k as f64);
            t
        },
        ..Telemetry::zeroed()
    }
}

#[test]
fn latency_counts_every_tick_of_a_fake_controller() {
    const TICKS: u64 = 300;
    let names = ChannelNames::unique_for_test("latency");
    let dir = temp_dir("latency");
    let json = dir.join("latency.json");
    let stop = Stop::new();
    let mut opts = LatencyOptions::new(names.clone());
    opts.json = Some(json.clone());
    opts.live = Live::Quiet;
    let probe = {
        let stop = stop.clone();
        thread::spawn(move || latency::run(&opts, &stop, &mut std::io::sink()))
    };

    let node = create_node("fake-controller").unwrap();
    let tele_topic = telemetry(&node, &names).unwrap();
    let torque_topic = torque_command(&node, &names).unwrap();
    let tele_tx = tele_topic.publisher().unwrap();
    let torque_tx = torque_topic.publisher().unwrap();
    let torque_notify = torque_event(&node, &names).unwrap().notifier().unwrap();
    let state_tx = joint_state(&node, &names).unwrap().publisher().unwrap();
    wait_for("the probe's subscribers", || {
        tele_topic.port_factory().dynamic_config().number_of_subscribers() == 1
            && torque_topic
                .port_factory()
                .dynamic_config()
                .number_of_subscribers()
                == 1
    });

    for k in 1..=TICKS {
        let stamp = monotonic_ns();
        let state = JointState {
            header: Header::new(k, stamp, k * 1_000_000),
            n: 2,
            fault: if k == 7 { FAULT_WATCHDOG } else { 0 },
            ..JointState::zeroed()
        };
        state_tx.publish(&state).unwrap();
        let cmd = TorqueCommand {
            header: Header::now(k, 0),
            state_seq: k,
            state_stamp_ns: stamp,
            n: 2,
            flags: TORQUE_VALID,
            ..TorqueCommand::zeroed()
        };
        torque_tx.publish(&cmd).unwrap();
        torque_notify.notify().unwrap();
        tele_tx.publish(&telemetry_tick(k, stamp)).unwrap();
        thread::sleep(Duration::from_micros(500));
    }
    stop.request();
    let report = probe.join().unwrap().unwrap();

    let from_file: LatencyReport = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(from_file.sensor_to_torque_us, report.sensor_to_torque_us);
    assert_eq!(from_file.channels["telemetry"].received, TICKS);
    // Every tick is in the telemetry queue (256 deep, drained each millisecond) or was
    // drained before: none may be missing.
    assert_eq!(report.channels["telemetry"].received, TICKS);
    assert_eq!(report.channels["telemetry"].lost, 0);
    assert_eq!(report.sensor_to_torque_us.count, TICKS);
    assert_eq!(report.compute_us.count, TICKS);
    assert_eq!(report.period_us.count, TICKS);
    // Latencies 50..=59 µs; HdrHistogram keeps 3 significant digits.
    assert!(
        (report.sensor_to_torque_us.min - 50.0).abs() < 0.06,
        "{:?}",
        report.sensor_to_torque_us
    );
    assert!((report.sensor_to_torque_us.max - 59.0).abs() < 0.06);
    assert!((report.compute_us.p50 - 20.0).abs() < 0.03);
    assert!((report.jitter_us.max - 2.0).abs() < 0.01);
    assert_eq!(report.deadline_misses.last, 3);
    assert_eq!(report.ticks, TICKS);
    assert_eq!(report.controller_state, "balancing");
    // The 4-deep torque and state queues may overflow if the probe is descheduled; what it
    // missed between two samples it got shows up as lost (samples overwritten before the
    // first one it got cannot be told from a publisher that started later).
    for ch in ["torques", "joint_state"] {
        let c = report.channels[ch];
        assert!(c.received > 0 && c.received + c.lost <= TICKS, "{ch}: {c:?}");
    }
    // A torque command taken before the first telemetry sample (controller state not
    // known yet) does not count. The probe drains the telemetry, then the torques: a probe
    // descheduled between the two on its first pass (a loaded machine) finds up to a
    // whole torque queue (4) of commands before it has seen any telemetry; every later
    // one counts.
    let torques = report.channels["torques"].received;
    let timed = report.sensor_to_probe_us.count;
    assert!(
        timed + 4 >= torques && timed <= torques,
        "{timed} sensor-to-probe latencies for {torques} torque commands"
    );
    assert!(report.channels["ground_truth"].received == 0);
    // The faulted state (k = 7) was seen if the probe got every state; a probe starved at
    // the start may have found its queue already overwritten past it.
    if report.channels["joint_state"].received == TICKS {
        assert_eq!(report.plant_fault_bits_seen, FAULT_WATCHDOG);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn record_joins_telemetry_with_the_ground_truth_of_its_state() {
    const TICKS: u64 = 400;
    let names = ChannelNames::unique_for_test("record");
    let dir = temp_dir("record");
    let csv = dir.join("rec.csv");
    let stop = Stop::new();
    let opts = RecordOptions::csv(names.clone(), csv.clone(), None);
    let recorder = {
        let stop = stop.clone();
        thread::spawn(move || record::run(&opts, &stop))
    };

    let node = create_node("fake-system").unwrap();
    let tele_topic = telemetry(&node, &names).unwrap();
    let truth_topic = ground_truth(&node, &names).unwrap();
    let tele_tx = tele_topic.publisher().unwrap();
    let truth_tx = truth_topic.publisher().unwrap();
    let state_notify = state_event(&node, &names).unwrap().notifier().unwrap();
    let info_tx = joint_info(&node, &names).unwrap().publisher().unwrap();
    let joints = ["l_hip_pitch", "torso_yaw"];
    info_tx
        .publish(&JointInfo::new(&joints, &[-1.0; 2], &[1.0; 2], &[30.0; 2]).unwrap())
        .unwrap();
    wait_for("the recorder's subscribers", || {
        tele_topic.port_factory().dynamic_config().number_of_subscribers() == 1
            && truth_topic
                .port_factory()
                .dynamic_config()
                .number_of_subscribers()
                == 1
    });

    let t0 = monotonic_ns();
    for k in 1..=TICKS {
        info_tx.update_connections().unwrap();
        // As the plant does: ground truth of state k, then the state event; then the
        // controller's telemetry for state k.
        let truth = GroundTruth {
            header: Header::new(k, t0 + k * 1_000_000, k * 1_000_000),
            com: [k as f64 * 1e-3, 0.0, 0.55],
            sole_position: [0.0, 0.07, 0.0, 0.0, -0.07, 0.0],
            contact_wrench: [0.0, 0.0, 160.0, 0.0, 0.0, 0.0, 0.0, 0.0, 164.0, 0.0, 0.0, 0.0],
            ..GroundTruth::zeroed()
        };
        truth_tx.publish(&truth).unwrap();
        state_notify.notify().unwrap();
        tele_tx.publish(&telemetry_tick(k, t0 + k * 1_000_000)).unwrap();
        thread::sleep(Duration::from_micros(700));
    }
    stop.request();
    let report = recorder.join().unwrap().unwrap();
    assert_eq!(report.rows, TICKS);
    assert_eq!(report.telemetry_lost, 0);

    let rec = Recording::load(&csv).unwrap();
    let expected: Vec<String> = record::columns().into_iter().map(|c| c.name).collect();
    assert_eq!(rec.names(), expected.as_slice());
    assert_eq!(rec.len() as u64, TICKS);
    let seq = rec.column("state_seq").unwrap();
    let t = rec.column("t_s").unwrap();
    let lat = rec.column("latency_us").unwrap();
    let tau1 = rec.column("tau_1").unwrap();
    let gt = rec.column("gt").unwrap();
    let gt_com_x = rec.column("gt_com_x").unwrap();
    let gt_fz = rec.column("gt_wrench_r_fz").unwrap();
    for i in 0..rec.len() {
        let k = (i + 1) as f64;
        assert_eq!(seq[i], k);
        assert!((t[i] - k * 1e-3).abs() < 1e-12);
        assert_eq!(lat[i], 50.0 + ((i + 1) % 10) as f64);
        assert_eq!(tau1[i], -k);
        // The 4-deep ground-truth queue can overflow when the recorder is descheduled;
        // a row is then written without ground truth, never with another tick's.
        if gt[i] == 1.0 {
            assert_eq!(gt_com_x[i], k * 1e-3, "row {i} joined with the wrong tick");
            assert_eq!(gt_fz[i], 164.0);
        } else {
            assert!(gt_com_x[i].is_nan());
        }
    }
    assert!(report.rows_with_ground_truth >= TICKS / 2, "{report:?}");
    assert!(rec.column("tau_2").unwrap().iter().all(|v| v.is_nan()));
    let meta: RecordingMeta =
        serde_json::from_str(&std::fs::read_to_string(record::meta_path(&csv)).unwrap()).unwrap();
    assert_eq!(meta.joint_names, joints);
    assert_eq!(meta.rows, TICKS);
    assert_eq!(meta.columns.len(), expected.len());
    assert!(meta
        .columns
        .iter()
        .all(|c| !c.unit.is_empty() && !c.description.is_empty()));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ping_reports_round_trips_for_both_wake_modes() {
    let opts = PingOptions {
        count: 300,
        warmup: 30,
        payload: Payload::State,
        wakes: vec![Wake::Busy, Wake::Event],
        peer: Peer::Thread,
    };
    let r = ping::run(&opts).unwrap();
    assert_eq!(r.payload_bytes, core::mem::size_of::<JointState>());
    assert_eq!(r.results.len(), 2);
    for x in &r.results {
        let p = &x.round_trip_us;
        assert_eq!(p.count, 300);
        assert!(
            p.min > 0.0 && p.min <= p.p50 && p.p50 <= p.p99 && p.p99 <= p.p999 && p.p999 <= p.max,
            "{p:?}"
        );
    }
}

#[test]
fn ping_works_with_a_peer_process() {
    let opts = PingOptions {
        count: 100,
        warmup: 10,
        payload: Payload::Ft,
        wakes: vec![Wake::Event],
        peer: Peer::Process(env!("CARGO_BIN_EXE_wbc-probe").into()),
    };
    let r = ping::run(&opts).unwrap();
    assert_eq!(r.peer, "process");
    assert_eq!(r.results[0].round_trip_us.count, 100);
}

type Received = std::sync::Arc<std::sync::Mutex<Vec<PushRequest>>>;

/// A lock-stepped plant waiting for its controller: its simulated time stands still at
/// `sim_now_ns`, and each tick it takes the pending pushes (refusing those on a link
/// called `nolink`, as the real plant refuses an unknown link), then publishes its ground
/// truth with the acknowledgement and its state.
fn fake_plant(names: &ChannelNames, sim_now_ns: u64, stop: &Stop) -> (thread::JoinHandle<()>, Received) {
    let received = Received::default();
    let (names, stop, got) = (names.clone(), stop.clone(), received.clone());
    let handle = thread::spawn(move || {
        let node = create_node("fake-plant").unwrap();
        let push_rx = push_request(&node, &names).unwrap().subscriber().unwrap();
        let tx = joint_state(&node, &names).unwrap().publisher().unwrap();
        let truth_tx = ground_truth(&node, &names).unwrap().publisher().unwrap();
        let mut truth = GroundTruth::zeroed();
        let mut k = 1;
        while !stop.requested() {
            push_rx
                .for_each(|p| {
                    got.lock().unwrap().push(*p);
                    truth.push_ack_seq = p.header.seq;
                    truth.push_status = if p.link_name() == Some("nolink") {
                        PUSH_REFUSED_UNKNOWN_LINK
                    } else {
                        PUSH_ACCEPTED
                    };
                })
                .unwrap();
            truth.header = Header::now(k, sim_now_ns);
            truth_tx.publish(&truth).unwrap();
            let state = JointState {
                header: Header::now(k, sim_now_ns),
                ..JointState::zeroed()
            };
            tx.publish(&state).unwrap();
            k += 1;
            thread::sleep(Duration::from_millis(1));
        }
    });
    (handle, received)
}

#[test]
fn push_schedules_at_the_requested_simulated_time() {
    let names = ChannelNames::unique_for_test("push");
    let stop = Stop::new();
    let (plant, received) = fake_plant(&names, 2_500_000_000, &stop);
    let opts = PushOptions {
        names: names.clone(),
        link: "chest".into(),
        force: [0.0, 30.0, 0.0],
        torque: [0.0, 0.0, 1.5],
        start: Start::At(4.0),
        duration_s: 0.2,
        wait: Duration::from_secs(10),
    };
    let sent = push::run(&opts).unwrap();
    assert!((sent.sim_now_s - 2.5).abs() < 1e-12);
    let got = received.lock().unwrap().clone();
    assert_eq!(got.len(), 1, "the plant took the push before push::run returned");
    let req = got[0];
    assert_eq!(req.link_name(), Some("chest"));
    assert_eq!(req.force, [0.0, 30.0, 0.0]);
    assert_eq!(req.torque, [0.0, 0.0, 1.5]);
    assert_eq!(req.start_delay_ns, 1_500_000_000);
    assert_eq!(req.duration_ns, 200_000_000);

    let late = PushOptions {
        start: Start::At(1.0),
        ..opts.clone()
    };
    let e = push::run(&late).unwrap_err().to_string();
    assert!(e.contains("already 2.500 s"), "{e}");
    stop.request();
    plant.join().unwrap();
}

/// The plant's refusal (its acknowledgement in the ground truth) makes the push fail with
/// the reason; on the command line that is exit status 1. `--in` works on the command
/// line (clap once named the argument `r#in` and refused it).
#[test]
fn push_reports_the_plants_refusal_and_accepts_in() {
    let names = ChannelNames::unique_for_test("push-refused");
    let stop = Stop::new();
    let (plant, received) = fake_plant(&names, 1_000_000_000, &stop);
    let opts = PushOptions {
        names: names.clone(),
        link: "nolink".into(),
        force: [0.0, 30.0, 0.0],
        torque: [0.0; 3],
        start: Start::In(0.5),
        duration_s: 0.1,
        wait: Duration::from_secs(10),
    };
    let e = push::run(&opts).unwrap_err().to_string();
    assert_eq!(
        e,
        "the plant refused the push on link `nolink`: the model has no link of that name"
    );

    let cli = |link: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_wbc-probe"))
            .args([
                "push",
                "--link",
                link,
                "--force",
                "0,30,0",
                "--in",
                "0.5",
                "--duration",
                "0.1",
            ])
            .args([
                "--prefix",
                names.robot(),
                "--controller-prefix",
                names.controller(),
            ])
            .output()
            .unwrap()
    };
    let out = cli("chest");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("from simulated t = 1.500 s"));
    let out = cli("nolink");
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("refused the push on link `nolink`"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got = received.lock().unwrap().clone();
    assert_eq!(got.len(), 3);
    assert_eq!(got[1].start_delay_ns, 500_000_000);
    stop.request();
    plant.join().unwrap();
}

#[test]
fn push_without_a_plant_says_so() {
    let names = ChannelNames::unique_for_test("push-none");
    let opts = PushOptions {
        names: names.clone(),
        link: "chest".into(),
        force: [0.0, 30.0, 0.0],
        torque: [0.0; 3],
        start: Start::In(0.5),
        duration_s: 0.1,
        wait: Duration::from_millis(200),
    };
    let e = push::run(&opts).unwrap_err().to_string();
    assert!(e.contains("no joint state") && e.contains(names.robot()), "{e}");
}

type Walks = std::sync::Arc<std::sync::Mutex<Vec<WalkRequest>>>;

/// A controller as the walk channel sees it: at the start of each tick it takes every
/// pending walk request, at the end it publishes its telemetry (seq = its tick count).
/// With `tick = false` it subscribes to the walk channel but never ticks (a lock-stepped
/// controller without a plant).
fn fake_controller(names: &ChannelNames, tick: bool, stop: &Stop) -> (thread::JoinHandle<()>, Walks) {
    let received = Walks::default();
    let (names, stop, got) = (names.clone(), stop.clone(), received.clone());
    let handle = thread::spawn(move || {
        let node = create_node("fake-controller-walk").unwrap();
        let walk_rx = walk_request(&node, &names).unwrap().subscriber().unwrap();
        let tele_tx = telemetry(&node, &names).unwrap().publisher().unwrap();
        let mut k = 1;
        while !stop.requested() {
            if tick {
                walk_rx.for_each(|w| got.lock().unwrap().push(*w)).unwrap();
                let t = Telemetry {
                    header: Header::now(k, 0),
                    ticks: k,
                    ..Telemetry::zeroed()
                };
                tele_tx.publish(&t).unwrap();
                k += 1;
            }
            thread::sleep(Duration::from_millis(1));
        }
    });
    (handle, received)
}

/// The binary, twice, against a controller on private prefixes: the controller receives
/// each request with its kind and values, the second with a larger sequence (which the
/// real controller requires of a request it takes), and the probe says what it sent.
#[test]
fn walk_delivers_each_request_with_a_newer_sequence() {
    let names = ChannelNames::unique_for_test("walk");
    let stop = Stop::new();
    let (controller, received) = fake_controller(&names, true, &stop);
    let cli = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_wbc-probe"))
            .arg("walk")
            .args(args)
            .args(["--controller-prefix", names.controller(), "--wait", "10"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let first = cli(&["--velocity", "0.1,0,0"]);
    let service = names.service_name(Channel::Walk);
    assert!(
        first.contains("walk velocity vx = 0.1 m/s, vy = 0 m/s, ωz = 0 rad/s") && first.contains(&service),
        "{first}"
    );
    let second = cli(&["--goal", "-1,0.5,1.5"]);
    assert!(
        second.contains("walk goal x = -1 m, y = 0.5 m, yaw = 1.5 rad"),
        "{second}"
    );
    cli(&["--stop"]);
    let got = received.lock().unwrap().clone();
    assert_eq!(
        got.len(),
        3,
        "the controller read each request before the probe exited"
    );
    assert_eq!((got[0].kind, got[0].values), (WALK_VELOCITY, [0.1, 0.0, 0.0]));
    assert_eq!((got[1].kind, got[1].values), (WALK_GOAL, [-1.0, 0.5, 1.5]));
    assert_eq!((got[2].kind, got[2].values), (WALK_STOP, [0.0; 3]));
    for (a, b) in got.iter().zip(&got[1..]) {
        assert!(
            b.header.seq > a.header.seq,
            "{} then {}",
            a.header.seq,
            b.header.seq
        );
        // What the real controller checks of a request after the last one it took.
        assert_eq!(validate_walk_request(b, Some(a.header.seq)), Ok(()));
    }
    assert!(got.iter().all(|w| w._pad == 0 && w.header.stamp_ns > 0));
    // The printed sequence is the one received.
    assert!(first.contains(&format!("(seq {})", got[0].header.seq)), "{first}");
    stop.request();
    controller.join().unwrap();
}

/// No subscriber at all: the probe says that no controller subscribes, naming the channel
/// and the prefix; on the command line that is exit status 1.
#[test]
fn walk_without_a_controller_says_so() {
    let names = ChannelNames::unique_for_test("walk-none");
    let opts = WalkOptions {
        names: names.clone(),
        command: WalkCommand::Stop,
        wait: Duration::from_millis(200),
    };
    let e = walk::run(&opts).unwrap_err().to_string();
    assert!(
        e.contains("no controller subscribes to") && e.contains(&names.service_name(Channel::Walk)),
        "{e}"
    );
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_wbc-probe"))
        .args(["walk", "--velocity", "0.1,0,0", "--wait", "0.2"])
        .args(["--controller-prefix", names.controller()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no controller subscribes"));
}

/// A subscriber that never ticks: the request was delivered but may be lost when the
/// probe exits (iceoryx2 drops what the publisher leaves queued), and the probe says so
/// instead of reporting success.
#[test]
fn walk_to_a_controller_that_does_not_tick_says_so() {
    let names = ChannelNames::unique_for_test("walk-stuck");
    let stop = Stop::new();
    let (controller, _) = fake_controller(&names, false, &stop);
    let opts = WalkOptions {
        names: names.clone(),
        command: WalkCommand::Goal([0.5, 0.0, 0.0]),
        wait: Duration::from_millis(500),
    };
    let e = walk::run(&opts).unwrap_err().to_string();
    assert!(
        e.contains("delivered to 1 subscriber(s), but no controller ticked") && e.contains("may be lost"),
        "{e}"
    );
    stop.request();
    controller.join().unwrap();
}

#[test]
fn list_shows_the_services_and_who_owns_their_ports() {
    let names = ChannelNames::unique_for_test("list");
    let node = create_node("fake-plant-for-list").unwrap();
    let _state_tx = joint_state(&node, &names).unwrap().publisher().unwrap();
    let _notify = state_event(&node, &names).unwrap().notifier().unwrap();
    let reader = create_node("fake-reader-for-list").unwrap();
    let _state_rx = joint_state(&reader, &names).unwrap().subscriber().unwrap();

    let r = wbc_probe::list::run(false, false).unwrap();
    let state_name = names.service_name(Channel::JointState);
    let pubsub = r
        .services
        .iter()
        .find(|s| s.name == state_name && s.pattern == "publish-subscribe")
        .unwrap_or_else(|| panic!("{state_name} not listed: {r:?}"));
    assert_eq!(pubsub.type_name, "wbc.JointState.v1");
    assert_eq!(pubsub.writers.len(), 1);
    assert!(
        pubsub.writers[0].starts_with("fake-plant-for-list["),
        "{:?}",
        pubsub.writers
    );
    assert_eq!(pubsub.readers.len(), 1);
    assert!(
        pubsub.readers[0].starts_with("fake-reader-for-list["),
        "{:?}",
        pubsub.readers
    );
    let event = r
        .services
        .iter()
        .find(|s| s.name == state_name && s.pattern == "event")
        .expect("the state event is listed");
    assert_eq!(event.writers.len(), 1);
    assert!(event.readers.is_empty());
    let me = std::process::id() as i32;
    assert!(r
        .nodes
        .iter()
        .any(|n| n.name == "fake-plant-for-list" && n.pid == Some(me) && n.state == "alive"));
    let text = wbc_probe::list::table(&r);
    assert!(text.contains(&state_name));
}
