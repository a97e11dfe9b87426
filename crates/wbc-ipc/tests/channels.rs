//! In-process tests over real iceoryx2 services. Each test uses its own prefixes
//! (`ChannelNames::unique_for_test`) because service names are global on the machine and
//! cargo runs tests in parallel.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use wbc_ipc::*;

fn bytes<T: Message>(m: &T) -> &[u8] {
    // SAFETY: every wbc payload is repr(C) with explicit padding fields, so all bytes
    // are initialised and comparing them compares the values.
    unsafe { core::slice::from_raw_parts((m as *const T).cast::<u8>(), core::mem::size_of::<T>()) }
}

fn node(tag: &str) -> IpcNode {
    create_node(&format!("test-{tag}")).expect("node")
}

/// Publishes `msg` and checks that the subscriber gets exactly the same bytes.
fn round_trip<T: Message>(topic: &Topic<T>, msg: T) {
    let rx = topic.subscriber().expect("subscriber");
    let tx = topic.publisher().expect("publisher");
    assert_eq!(tx.publish(&msg).expect("publish"), 1, "{}", topic.service_name());
    let got = rx.receive().expect("receive").expect("a sample");
    assert_eq!(bytes(&got), bytes(&msg), "{}", topic.service_name());
    assert!(rx.receive().expect("receive").is_none());
}

fn ramp<const N: usize>(base: f64) -> [f64; N] {
    core::array::from_fn(|i| base + i as f64 * 0.25)
}

#[test]
fn every_message_type_round_trips() {
    let names = ChannelNames::unique_for_test("roundtrip");
    let node = node("roundtrip");
    let h = Header::new(7, 123_456, 789);

    round_trip(
        &joint_state(&node, &names).unwrap(),
        JointState {
            header: h,
            n: 32,
            mode: ControlMode::Torque as u32,
            fault: FAULT_WATCHDOG | FAULT_BAD_COMMAND,
            names_checksum: 0xdead_beef,
            position: ramp(0.1),
            velocity: ramp(-3.0),
            torque: ramp(10.0),
            ..JointState::zeroed()
        },
    );
    let names32: Vec<String> = (0..32).map(|i| format!("joint_{i}")).collect();
    let mut info = JointInfo::new(&names32, &[-1.0; 32], &[1.0; 32], &[37.0; 32]).unwrap();
    info.header = h;
    round_trip(&joint_info(&node, &names).unwrap(), info);
    for sensor in FtSensor::ALL {
        round_trip(
            &ft_measure(&node, &names, sensor).unwrap(),
            FtMeasure {
                header: h,
                wrench: ramp(sensor.index() as f64),
            },
        );
    }
    round_trip(
        &torque_command(&node, &names).unwrap(),
        TorqueCommand {
            header: h,
            state_seq: 6,
            state_stamp_ns: 99,
            n: 32,
            names_checksum: 5,
            tau: ramp(-1.0),
            ..TorqueCommand::zeroed()
        },
    );
    round_trip(
        &telemetry(&node, &names).unwrap(),
        Telemetry {
            header: h,
            state_seq: 1,
            state_stamp_ns: 2,
            state_sim_time_ns: 3,
            wake_ns: 4,
            compute_start_ns: 5,
            compute_end_ns: 6,
            torque_publish_ns: 7,
            period_ns: 1_000_000,
            deadline_misses: 8,
            rejected_inputs: 9,
            stale_ticks: 10,
            ticks: 11,
            controller_state: ControllerState::Balancing as u32,
            fault: 1,
            blend: 0.5,
            com: ramp(0.0),
            com_ref: ramp(1.0),
            com_vel: ramp(2.0),
            momentum: ramp(3.0),
            momentum_rate_ref: ramp(4.0),
            wrench_ref: ramp(5.0),
            wrench_meas: ramp(6.0),
            cop: ramp(7.0),
            n: 32,
            tau: ramp(8.0),
            ..Telemetry::zeroed()
        },
    );
    round_trip(
        &ground_truth(&node, &names).unwrap(),
        GroundTruth {
            header: h,
            base_position: ramp(0.0),
            base_orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            base_velocity: ramp(1.0),
            com: ramp(2.0),
            com_velocity: ramp(3.0),
            contact_wrench: ramp(4.0),
            sole_position: ramp(5.0),
            contact_points_active: [4, 3],
            external_wrench: ramp(6.0),
            fell: 1,
            ..GroundTruth::zeroed()
        },
    );
    round_trip(
        &bridge_timing(&node, &names).unwrap(),
        BridgeTiming {
            header: h,
            sample_arrival_ns: 1,
            state_published_ns: 2,
            command_state_seq: 3,
            command_stamp_ns: 4,
            command_sent_ns: 5,
        },
    );
    let mut push = PushRequest::new("chest", [50.0, 0.0, 0.0], [0.0; 3], 100_000_000, 5).unwrap();
    push.header = h;
    round_trip(&push_request(&node, &names).unwrap(), push);
}

#[test]
fn joint_info_reaches_late_subscribers() {
    let names = ChannelNames::unique_for_test("history");
    let node = node("history");
    let topic = joint_info(&node, &names).unwrap();
    let tx = topic.publisher().unwrap();
    let info = JointInfo::new(&["a", "b"], &[0.0; 2], &[1.0; 2], &[2.0; 2]).unwrap();
    tx.publish(&info).unwrap();
    // Subscribed after the publication, through a second node as another process would.
    let other = create_node("test-history-late").unwrap();
    let rx = joint_info(&other, &names).unwrap().subscriber().unwrap();
    let mut got = JointInfo::zeroed();
    // iceoryx2 hands history over from the publisher's side only.
    assert_eq!(rx.latest_into(&mut got).unwrap(), 0);
    tx.update_connections().unwrap();
    assert_eq!(rx.latest_into(&mut got).unwrap(), 1);
    assert_eq!(got.name(1), "b");
    assert!(check_joint_names(&["a", "b"], &got).is_ok());
}

#[test]
fn readers_see_the_newest_state() {
    let names = ChannelNames::unique_for_test("newest");
    let node = node("newest");
    let topic = joint_state(&node, &names).unwrap();
    let rx = topic.subscriber().unwrap();
    let tx = topic.publisher().unwrap();
    // More than the subscriber buffer: safe overflow drops the oldest, never blocks.
    let depth = pubsub_settings(Channel::JointState).subscriber_buffer as u64;
    for seq in 1..=depth + 6 {
        let mut s = JointState::zeroed();
        s.header.seq = seq;
        tx.publish(&s).unwrap();
    }
    let mut s = JointState::zeroed();
    let drained = rx.latest_into(&mut s).unwrap();
    assert_eq!(s.header.seq, depth + 6);
    assert_eq!(drained as u64, depth);
    assert_eq!(rx.latest_into(&mut s).unwrap(), 0);
}

#[test]
fn ports_outlive_their_topic() {
    let names = ChannelNames::unique_for_test("outlive");
    let node = node("outlive");
    let (tx, rx) = {
        let topic = torque_command(&node, &names).unwrap();
        (topic.publisher().unwrap(), topic.subscriber().unwrap())
    };
    let mut t = TorqueCommand::zeroed();
    t.state_seq = 3;
    tx.publish(&t).unwrap();
    assert_eq!(rx.receive().unwrap().unwrap().state_seq, 3);
}

/// The same layout under an older type name, as an older build would declare it.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("wbc.JointState.v0")]
struct JointStateV0 {
    raw: [u64; core::mem::size_of::<JointState>() / 8],
}

/// The current type name with another size, as a build that changed the layout without
/// bumping the version would declare it.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("wbc.JointState.v1")]
struct JointStateWrongSize {
    raw: [u64; 3],
}

#[test]
fn another_message_version_is_refused_clearly() {
    let names = ChannelNames::unique_for_test("version");
    let node = node("version");
    let service = names.service_name(Channel::JointState);
    let s = pubsub_settings(Channel::JointState);
    let _old = s
        .configure(
            node.service_builder(&service.as_str().try_into().unwrap())
                .publish_subscribe::<JointStateV0>(),
        )
        .create()
        .unwrap();
    let err = joint_state(&node, &names).unwrap_err();
    assert!(err.is_version_mismatch(), "{err:?}");
    let text = err.to_string();
    assert!(
        text.contains(&format!("channel {service} has another message version")),
        "{text}"
    );
    assert!(text.contains("wbc.JointState.v1"), "{text}");

    let names = ChannelNames::unique_for_test("size");
    let _wrong = node
        .service_builder(
            &names
                .service_name(Channel::JointState)
                .as_str()
                .try_into()
                .unwrap(),
        )
        .publish_subscribe::<JointStateWrongSize>()
        .create()
        .unwrap();
    let err = joint_state(&node, &names).unwrap_err();
    assert!(err.is_version_mismatch(), "{err:?}");
}

#[test]
fn other_settings_are_refused_clearly() {
    let names = ChannelNames::unique_for_test("settings");
    let node = node("settings");
    // Created by a tool that did not go through wbc-ipc: same limits, no safe overflow.
    let s = PubSubSettings {
        safe_overflow: false,
        ..pubsub_settings(Channel::Telemetry)
    };
    let _foreign = s
        .configure(
            node.service_builder(
                &names
                    .service_name(Channel::Telemetry)
                    .as_str()
                    .try_into()
                    .unwrap(),
            )
            .publish_subscribe::<Telemetry>(),
        )
        .create()
        .unwrap();
    match telemetry(&node, &names).unwrap_err() {
        IpcError::IncompatibleSettings { detail, .. } => {
            assert_eq!(detail, "enable_safe_overflow differs (the contract: true)")
        }
        e => panic!("unexpected {e:?}"),
    }
    // And one with smaller limits (the default subscriber buffer is 2, ours 256).
    let names = ChannelNames::unique_for_test("settings2");
    let _small = node
        .service_builder(
            &names
                .service_name(Channel::Telemetry)
                .as_str()
                .try_into()
                .unwrap(),
        )
        .publish_subscribe::<Telemetry>()
        .create()
        .unwrap();
    let err = telemetry(&node, &names).unwrap_err();
    assert!(
        err.to_string()
            .contains("subscriber buffer size too small (the contract: 256)"),
        "{err}"
    );
}

#[test]
fn second_torque_publisher_is_refused() {
    let names = ChannelNames::unique_for_test("twopub");
    let node_a = node("twopub-a");
    let node_b = create_node("test-twopub-b").unwrap();
    let _first = torque_command(&node_a, &names).unwrap().publisher().unwrap();
    let err = torque_command(&node_b, &names).unwrap().publisher().unwrap_err();
    match &err {
        IpcError::TooManyPorts { role, max, service } => {
            assert_eq!(*role, "publisher");
            assert_eq!(*max, 1);
            assert_eq!(service, &names.service_name(Channel::Torques));
        }
        e => panic!("unexpected {e:?}"),
    }
    assert!(err.to_string().contains("allows at most 1 publisher"), "{err}");
    // The same holds for the torque event's notifier.
    let _n = torque_event(&node_a, &names).unwrap().notifier().unwrap();
    assert!(matches!(
        torque_event(&node_b, &names).unwrap().notifier(),
        Err(IpcError::TooManyPorts { role: "notifier", .. })
    ));
    // Pushes, by contrast, may come from several tools.
    let p = push_request(&node_a, &names).unwrap();
    let _p1 = p.publisher().unwrap();
    let _p2 = p.publisher().unwrap();
}

#[test]
fn bad_inputs_are_rejected_and_counted_on_receipt() {
    let names = ChannelNames::unique_for_test("reject");
    let node = node("reject");
    let topic = joint_state(&node, &names).unwrap();
    let rx = topic.subscriber().unwrap();
    let tx = topic.publisher().unwrap();
    let checksum = names_checksum(&["a", "b", "c"]);
    let good = |seq: u64| JointState {
        header: Header::now(seq, 0),
        n: 3,
        names_checksum: checksum,
        ..JointState::zeroed()
    };
    let mut nan = good(2);
    nan.velocity[1] = f64::NAN;
    let mut inf = good(3);
    inf.torque[2] = f64::NEG_INFINITY;
    let mut wrong_n = good(4);
    wrong_n.n = 2;
    let mut counters = RejectCounters::default();
    let mut last = None;
    let mut accepted = vec![];
    for m in [good(1), nan, inf, wrong_n, good(1), good(5)] {
        tx.publish(&m).unwrap();
        let got = rx.receive().unwrap().unwrap();
        if counters
            .check(validate_joint_state(&got, 3, checksum, last))
            .is_ok()
        {
            last = Some(got.header.seq);
            accepted.push(got.header.seq);
        }
    }
    assert_eq!(accepted, vec![1, 5]);
    assert_eq!(counters.non_finite, 2);
    assert_eq!(counters.wrong_joint_count, 1);
    assert_eq!(counters.stale_seq, 1);
    assert_eq!(counters.total(), 4);
}

#[test]
fn events_wake_and_time_out() {
    let names = ChannelNames::unique_for_test("event");
    let node = node("event");
    let ev = state_event(&node, &names).unwrap();
    let wait = ev.listener().unwrap();
    let notify = ev.notifier().unwrap();
    let t0 = Instant::now();
    assert!(!wait.wait_timeout(Duration::from_millis(20)).unwrap());
    assert!(t0.elapsed() >= Duration::from_millis(15));
    assert_eq!(notify.notify().unwrap(), 1);
    assert!(wait.wait_timeout(Duration::from_secs(5)).unwrap());
    notify.notify().unwrap();
    notify.notify().unwrap();
    assert!(wait.drain().unwrap() >= 1);
    assert_eq!(wait.drain().unwrap(), 0);
    notify.notify().unwrap();
    wait.wait().unwrap();
}

#[test]
fn ft_samples_are_found_by_sequence() {
    let names = ChannelNames::unique_for_test("ftseq");
    let node = node("ftseq");
    let mut ft = FtInputs::new(&node, &names).unwrap();
    let txs: Vec<_> = FtSensor::ALL
        .iter()
        .map(|s| ft_measure(&node, &names, *s).unwrap().publisher().unwrap())
        .collect();
    for seq in 1..=3u64 {
        for (k, tx) in txs.iter().enumerate() {
            let mut m = FtMeasure::zeroed();
            m.header.seq = seq;
            m.wrench[0] = seq as f64 * 10.0 + k as f64;
            tx.publish(&m).unwrap();
        }
    }
    assert_eq!(ft.poll().unwrap(), 12);
    let all = ft.get_all(2).unwrap();
    for (k, m) in all.iter().enumerate() {
        assert_eq!(m.wrench[0], 20.0 + k as f64);
    }
    assert_eq!(ft.latest(FtSensor::RightLeg).unwrap().header.seq, 3);
    assert!(ft.get(FtSensor::LeftFoot, 4).is_none());
}

/// Runs a mode server on its own thread (ports are !Send) until `stop` is dropped.
fn spawn_mode_server(names: ChannelNames) -> (mpsc::Sender<()>, std::thread::JoinHandle<usize>) {
    let (ready_tx, ready_rx) = mpsc::channel();
    let (stop_tx, stop_rx) = mpsc::channel::<()>();
    let handle = std::thread::spawn(move || {
        let node = create_node("test-mode-server").unwrap();
        let server = ModeServer::new(&node, &names).unwrap();
        ready_tx.send(()).unwrap();
        let mut mode = ControlMode::Idle;
        let mut answered = 0;
        while stop_rx.try_recv() == Err(mpsc::TryRecvError::Empty) {
            answered += server
                .poll(|req| match ControlMode::try_from(req.mode) {
                    Ok(m) => {
                        mode = m;
                        ModeResponse::accept(m, 0)
                    }
                    Err(_) => ModeResponse::reject(mode, ModeRejectReason::UnknownMode, 0),
                })
                .unwrap();
            std::thread::sleep(Duration::from_micros(100));
        }
        answered
    });
    ready_rx.recv_timeout(Duration::from_secs(10)).unwrap();
    (stop_tx, handle)
}

#[test]
fn mode_change_round_trip() {
    let names = ChannelNames::unique_for_test("mode");
    let node = node("mode-client");
    let (stop, server) = spawn_mode_server(names.clone());
    let mut client = ModeClient::new(&node, &names).unwrap();
    let timeout = Duration::from_secs(5);

    let r = client.request(ControlMode::Position, timeout).unwrap();
    assert!(r.is_accepted());
    assert_eq!(r.control_mode(), Ok(ControlMode::Position));
    assert_eq!(r.reject_reason(), Ok(ModeRejectReason::None));

    let r = client.request_raw(9, timeout).unwrap();
    assert!(!r.is_accepted());
    assert_eq!(r.control_mode(), Ok(ControlMode::Position));
    assert_eq!(r.reject_reason(), Ok(ModeRejectReason::UnknownMode));

    let r = client.request(ControlMode::Torque, timeout).unwrap();
    assert!(r.is_accepted());
    assert_eq!(r.mode, ControlMode::Torque as u32);
    assert_eq!(r.header.seq, 3);
    assert!(r.header.stamp_ns > 0);

    // A second plant cannot take over the service.
    let other = create_node("test-mode-second").unwrap();
    assert!(matches!(
        ModeServer::new(&other, &names),
        Err(IpcError::TooManyPorts { role: "server", .. })
    ));

    drop(stop);
    assert_eq!(server.join().unwrap(), 3);
}

#[test]
fn mode_request_without_server_fails_fast() {
    let names = ChannelNames::unique_for_test("noserver");
    let node = node("noserver");
    let mut client = ModeClient::new(&node, &names).unwrap();
    let t0 = Instant::now();
    let err = client
        .request(ControlMode::Torque, Duration::from_secs(5))
        .unwrap_err();
    assert!(matches!(err, IpcError::NoServer { .. }), "{err:?}");
    assert!(t0.elapsed() < Duration::from_secs(1));
}

#[test]
fn mode_request_times_out_when_the_server_does_not_answer() {
    let names = ChannelNames::unique_for_test("modetimeout");
    let node = node("modetimeout");
    let _silent = ModeServer::new(&node, &names).unwrap();
    let mut client = ModeClient::new(&node, &names).unwrap();
    let err = client
        .request(ControlMode::Idle, Duration::from_millis(30))
        .unwrap_err();
    assert!(matches!(err, IpcError::Timeout { .. }), "{err:?}");
}

#[test]
fn invalid_prefixes_and_node_names_are_errors() {
    assert!(matches!(
        ChannelNames::new("icub", "/wbc"),
        Err(IpcError::InvalidPrefix { .. })
    ));
    assert!(matches!(
        create_node("bad/\0name"),
        Err(IpcError::InvalidNodeName { .. })
    ));
}

#[test]
fn a_sub_microsecond_wait_returns_at_once() {
    // iceoryx2's socket wait would turn it into "no timeout" and block until notified.
    let names = ChannelNames::unique_for_test("short-wait");
    let node = node("short-wait");
    let ev = state_event(&node, &names).unwrap();
    let wait = ev.listener().unwrap();
    let t = Instant::now();
    for ns in [0, 1, 500, 999] {
        assert!(!wait.wait_timeout(Duration::from_nanos(ns)).unwrap());
    }
    assert!(!wait.wait_timeout(Duration::from_micros(2)).unwrap());
    assert!(t.elapsed() < Duration::from_secs(1), "{:?}", t.elapsed());
    ev.notifier().unwrap().notify().unwrap();
    assert!(wait.wait_timeout(Duration::from_nanos(500)).unwrap());
}

#[test]
fn a_short_timed_wait_is_short() {
    // iceoryx2's timed wait (SO_RCVTIMEO) slept 8 ms for any timeout from 100 µs to
    // 2 ms here. Not a speed target: a wait of 250 µs that sleeps for whole scheduler
    // ticks is a wrong wait. Median of 21, so that a loaded machine's odd late wake-up
    // does not decide it; 4 ms is half of what the broken wait slept.
    let names = ChannelNames::unique_for_test("timed-wait");
    let node = node("timed-wait");
    let ev = state_event(&node, &names).unwrap();
    let wait = ev.listener().unwrap();
    let mut slept: Vec<Duration> = (0..21)
        .map(|_| {
            let t = Instant::now();
            assert!(!wait.wait_timeout(Duration::from_micros(250)).unwrap());
            t.elapsed()
        })
        .collect();
    slept.sort();
    assert!(
        slept[0] >= Duration::from_micros(250),
        "woke early: {:?}",
        slept[0]
    );
    assert!(
        slept[10] < Duration::from_millis(4),
        "a 250 µs wait slept {:?} (median)",
        slept[10]
    );
    // A notification still wakes it, and is consumed.
    ev.notifier().unwrap().notify().unwrap();
    assert!(wait.wait_timeout(Duration::from_secs(5)).unwrap());
    assert!(!wait.wait_timeout(Duration::from_micros(250)).unwrap());
}

#[test]
fn a_timed_wait_also_returns_for_another_descriptor() {
    let names = ChannelNames::unique_for_test("timed-wait-or");
    let node = node("timed-wait-or");
    let ev = state_event(&node, &names).unwrap();
    let wait = ev.listener().unwrap();
    // SAFETY: plain syscalls on a descriptor this test owns and closes.
    let fd = unsafe { libc::eventfd(0, libc::EFD_NONBLOCK) };
    assert!(fd >= 0);
    let t = Instant::now();
    assert!(!wait.wait_timeout_or(Some(fd), Duration::from_millis(20)).unwrap());
    assert!(t.elapsed() >= Duration::from_millis(20), "{:?}", t.elapsed());
    let one = 1u64;
    // SAFETY: writes the 8-byte counter.
    assert_eq!(unsafe { libc::write(fd, (&one as *const u64).cast(), 8) }, 8);
    let t = Instant::now();
    // Readable: it returns long before the timeout, not notified.
    assert!(!wait.wait_timeout_or(Some(fd), Duration::from_secs(5)).unwrap());
    assert!(t.elapsed() < Duration::from_secs(4), "{:?}", t.elapsed());
    // A notification still counts, with the descriptor readable or not.
    ev.notifier().unwrap().notify().unwrap();
    assert!(wait.wait_timeout_or(Some(fd), Duration::from_secs(5)).unwrap());
    // SAFETY: closes the descriptor opened above.
    unsafe { libc::close(fd) };
}
