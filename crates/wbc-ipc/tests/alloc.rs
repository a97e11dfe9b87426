//! Heap allocations per operation in steady state, measured with a counting global
//! allocator (this test binary only). Counters are per thread, so the test harness's own
//! threads do not disturb the figures. Run with `--nocapture` to see the table that
//! `docs/channels.md` quotes.

use std::sync::mpsc;
use std::time::Duration;

use wbc_ipc::*;
use wbc_testkit::alloc::{allocations, bytes, frees, last_size, reset_last_size};

// Counted per thread (the test harness's threads do not disturb the figures).
wbc_testkit::count_allocations!();

#[derive(Debug, Clone, Copy)]
struct Figures {
    allocs_per_op: f64,
    frees_per_op: f64,
    bytes_per_op: f64,
    last_size: usize,
    ns_per_op: f64,
}

const WARMUP: u64 = 200;
const OPS: u64 = 2_000;

/// Runs `op` WARMUP times, then measures OPS runs.
fn measure<F: FnMut()>(mut op: F) -> Figures {
    for _ in 0..WARMUP {
        op();
    }
    let a0 = allocations();
    let f0 = frees();
    let b0 = bytes();
    reset_last_size();
    let t0 = std::time::Instant::now();
    for _ in 0..OPS {
        op();
    }
    let ns_per_op = t0.elapsed().as_nanos() as f64 / OPS as f64;
    let per = |x: u64| x as f64 / OPS as f64;
    Figures {
        allocs_per_op: per(allocations() - a0),
        frees_per_op: per(frees() - f0),
        bytes_per_op: per(bytes() - b0),
        last_size: last_size(),
        ns_per_op,
    }
}

fn report(rows: &[(&str, Figures)]) {
    println!(
        "| operation | allocs/op | frees/op | bytes/op | last alloc size | ns/op |\n|---|---|---|---|---|---|"
    );
    for (name, f) in rows {
        println!(
            "| {name} | {:.3} | {:.3} | {:.1} | {} | {:.0} |",
            f.allocs_per_op, f.frees_per_op, f.bytes_per_op, f.last_size, f.ns_per_op
        );
    }
}

#[test]
fn allocations_per_operation_in_steady_state() {
    let names = ChannelNames::unique_for_test("alloc");
    let node = create_node("test-alloc").unwrap();
    let mut rows = vec![];

    // Publish and receive: JointState (1008 B), one subscriber connected.
    let topic = joint_state(&node, &names).unwrap();
    let rx = topic.subscriber().unwrap();
    let tx = topic.publisher().unwrap();
    let mut state = JointState::zeroed();
    state.n = 32;
    let mut seq = 0u64;
    let publish = measure(|| {
        seq += 1;
        state.header.seq = seq;
        tx.publish(&state).unwrap();
        // Keep the subscriber queue from overflowing into the measurement.
        let mut out = JointState::zeroed();
        let _ = std::hint::black_box(&mut out);
    });
    rows.push(("Tx::publish (loan_uninit + write + send), 1 subscriber", publish));
    let mut out = JointState::zeroed();
    rx.latest_into(&mut out).unwrap();

    let raw = tx.port();
    let send_copy = measure(|| {
        raw.send_copy(state).unwrap();
    });
    rows.push(("Publisher::send_copy (raw iceoryx2)", send_copy));
    let loan = measure(|| {
        let mut s = raw.loan().unwrap();
        *s.payload_mut() = state;
        s.send().unwrap();
    });
    rows.push(("Publisher::loan + send (raw iceoryx2)", loan));
    rx.latest_into(&mut out).unwrap();

    let publish_receive = measure(|| {
        seq += 1;
        state.header.seq = seq;
        tx.publish(&state).unwrap();
        rx.latest_into(&mut out).unwrap();
    });
    let receive_only = Figures {
        allocs_per_op: publish_receive.allocs_per_op - publish.allocs_per_op,
        frees_per_op: publish_receive.frees_per_op - publish.frees_per_op,
        bytes_per_op: publish_receive.bytes_per_op - publish.bytes_per_op,
        last_size: 0,
        ns_per_op: publish_receive.ns_per_op - publish.ns_per_op,
    };
    rows.push(("Tx::publish + Rx::latest_into", publish_receive));

    let empty_receive = measure(|| {
        rx.latest_into(&mut out).unwrap();
    });
    rows.push(("Rx::latest_into, nothing pending", empty_receive));

    // Receive with a sample pending every time, measured on its own: publish from a
    // second thread is not possible (ports are !Send), so prefill between batches.
    let mut receive = Figures {
        allocs_per_op: 0.0,
        frees_per_op: 0.0,
        bytes_per_op: 0.0,
        last_size: 0,
        ns_per_op: f64::NAN,
    };
    for _ in 0..50 {
        for _ in 0..4 {
            seq += 1;
            state.header.seq = seq;
            tx.publish(&state).unwrap();
        }
        let a0 = allocations();
        let f0 = frees();
        for _ in 0..4 {
            assert!(rx.receive().unwrap().is_some());
        }
        receive.allocs_per_op += (allocations() - a0) as f64 / 200.0;
        receive.frees_per_op += (frees() - f0) as f64 / 200.0;
    }
    rows.push(("Rx::receive, sample pending", receive));

    // Publishing with no subscriber at all.
    let lonely = telemetry(&node, &names).unwrap().publisher().unwrap();
    let telem = Telemetry::zeroed();
    let no_sub = measure(|| {
        lonely.publish(&telem).unwrap();
    });
    rows.push(("Tx::publish Telemetry (1072 B), no subscriber", no_sub));

    let info_tx = joint_info(&node, &names).unwrap().publisher().unwrap();
    let update = measure(|| info_tx.update_connections().unwrap());
    rows.push(("Tx::update_connections, nothing changed", update));

    // Events.
    let ev = state_event(&node, &names).unwrap();
    let wait = ev.listener().unwrap();
    let notify = ev.notifier().unwrap();
    let notify_f = measure(|| {
        notify.notify().unwrap();
    });
    rows.push(("Notify::notify, 1 listener", notify_f));
    let wait_f = measure(|| {
        notify.notify().unwrap();
        assert!(wait.wait_timeout(Duration::from_secs(1)).unwrap());
    });
    rows.push(("Notify::notify + Wait::wait_timeout (woken)", wait_f));
    let wait_block = measure(|| {
        notify.notify().unwrap();
        wait.wait().unwrap();
    });
    rows.push(("Notify::notify + Wait::wait (blocking_wait)", wait_block));
    let drain = measure(|| {
        wait.drain().unwrap();
    });
    rows.push(("Wait::drain, nothing pending", drain));

    // F/T inputs.
    let mut ft = FtInputs::new(&node, &names).unwrap();
    let ft_tx: Vec<_> = FtSensor::ALL
        .iter()
        .map(|s| ft_measure(&node, &names, *s).unwrap().publisher().unwrap())
        .collect();
    let mut ft_seq = 0;
    let ft_tick = measure(|| {
        ft_seq += 1;
        let mut m = FtMeasure::zeroed();
        m.header.seq = ft_seq;
        for t in &ft_tx {
            t.publish(&m).unwrap();
        }
        ft.poll().unwrap();
        assert!(ft.get_all(ft_seq).is_some());
    });
    rows.push(("4 × Tx::publish FtMeasure + FtInputs::poll + get_all", ft_tick));

    // IMU input, with its validation.
    let mut imu = ImuInputs::new(&node, &names).unwrap();
    let imu_tx = imu_measure(&node, &names).unwrap().publisher().unwrap();
    let mut imu_seq = 0;
    let imu_tick = measure(|| {
        imu_seq += 1;
        let mut m = ImuMeasure::zeroed();
        m.header.seq = imu_seq;
        m.orientation_xyzw[3] = 1.0;
        imu_tx.publish(&m).unwrap();
        imu.poll().unwrap();
        let got = imu.get(imu_seq).expect("the sample just published");
        assert!(validate_imu(got, Some(imu_seq - 1)).is_ok());
    });
    rows.push((
        "Tx::publish ImuMeasure + ImuInputs::poll + get + validate_imu",
        imu_tick,
    ));

    // Validation and clock.
    let names32: Vec<String> = (0..32).map(|i| format!("j{i}")).collect();
    let checksum = names_checksum(&names32);
    state.names_checksum = checksum;
    let mut counters = RejectCounters::default();
    let mut last = 0u64;
    let validate = measure(|| {
        state.header.seq = last + 1;
        if counters
            .check(validate_joint_state(&state, 32, checksum, Some(last)))
            .is_ok()
        {
            last += 1;
        }
        let mut bad = state;
        bad.velocity[3] = f64::NAN;
        let _ = counters.check(validate_joint_state(&bad, 32, checksum, Some(last)));
    });
    rows.push(("validate_joint_state ×2 (one good, one NaN) + counters", validate));
    let clock = measure(|| {
        std::hint::black_box(monotonic_ns());
    });
    rows.push(("monotonic_ns", clock));
    let checksum_f = measure(|| {
        std::hint::black_box(names_checksum(&names32));
    });
    rows.push(("names_checksum (32 names)", checksum_f));

    // Mode service: idle server poll, and the server's answer, with the client on
    // another thread (its allocations are not counted here).
    let server = ModeServer::new(&node, &names).unwrap();
    let idle_poll = measure(|| {
        assert_eq!(server.poll(|_| unreachable!()).unwrap(), 0);
    });
    rows.push(("ModeServer::poll, no request", idle_poll));
    // The first requests set up the connections (allocating); measure after them.
    let (phase_tx, phase_rx) = mpsc::channel();
    let client_names = names.clone();
    let client = std::thread::spawn(move || {
        let node = create_node("test-alloc-client").unwrap();
        let mut c = ModeClient::new(&node, &client_names).unwrap();
        for round in 0..2 {
            for _ in 0..25 {
                c.request(ControlMode::Position, Duration::from_secs(5)).unwrap();
            }
            phase_tx.send(round).unwrap();
        }
    });
    let mut a0 = 0;
    let mut answered = 0;
    loop {
        let n = server
            .poll(|_| ModeResponse::accept(ControlMode::Position, 0))
            .unwrap();
        answered += n;
        match phase_rx.try_recv() {
            Ok(0) => {
                a0 = allocations();
                answered = 0;
            }
            Ok(_) => break,
            Err(_) => std::thread::sleep(Duration::from_micros(50)),
        }
    }
    client.join().unwrap();
    let answer = Figures {
        allocs_per_op: (allocations() - a0) as f64 / answered as f64,
        frees_per_op: f64::NAN,
        bytes_per_op: f64::NAN,
        last_size: last_size(),
        ns_per_op: f64::NAN,
    };
    rows.push(("ModeServer::poll answering one request (per answer)", answer));

    // Data point for docs/channels.md: iceoryx2's blackboard pattern (latest value per
    // key, no queue, no history) updates without the per-sample allocation.
    let bb_name = format!("{}/blackboard-probe", names.robot());
    let bb = node
        .service_builder(&bb_name.as_str().try_into().unwrap())
        .blackboard_creator::<u64>()
        .add::<JointState>(0, JointState::zeroed())
        .create()
        .unwrap();
    let writer = bb.writer_builder().create().unwrap();
    let entry = writer.entry::<JointState>(&0).unwrap();
    let reader = bb.reader_builder().create().unwrap();
    let read_entry = reader.entry::<JointState>(&0).unwrap();
    let bb_write = measure(|| {
        seq += 1;
        state.header.seq = seq;
        entry.update_with_copy(state);
    });
    rows.push((
        "blackboard EntryHandleMut::update_with_copy (not used by wbc)",
        bb_write,
    ));
    let bb_read = measure(|| {
        assert_eq!(read_entry.get().header.seq, seq);
    });
    rows.push(("blackboard EntryHandle::get (not used by wbc)", bb_read));

    report(&rows);

    // What the binaries rely on. Receiving, waiting, notifying and validating must not
    // allocate; publishing makes at most one allocation, freed again (no leak).
    for (name, f) in [
        ("receive", receive),
        ("receive (derived)", receive_only),
        ("empty receive", empty_receive),
        ("notify", notify_f),
        ("update_connections", update),
        ("drain", drain),
        ("validate", validate),
        ("clock", clock),
        ("checksum", checksum_f),
        ("idle mode poll", idle_poll),
        ("blackboard write", bb_write),
        ("blackboard read", bb_read),
    ] {
        assert_eq!(f.allocs_per_op, 0.0, "{name} allocates: {f:?}");
    }
    for (name, f) in [
        ("publish", publish),
        ("send_copy", send_copy),
        ("loan", loan),
        ("publish without subscriber", no_sub),
    ] {
        assert!(f.allocs_per_op <= 1.0, "{name}: {f:?}");
        assert_eq!(f.allocs_per_op, f.frees_per_op, "{name} leaks: {f:?}");
    }
    // Waiting includes the notify; it must add nothing of its own.
    assert_eq!(wait_f.allocs_per_op, notify_f.allocs_per_op, "{wait_f:?}");
    assert_eq!(wait_block.allocs_per_op, notify_f.allocs_per_op, "{wait_block:?}");
    // Answering a request, once the client is connected: iceoryx2's `Server::receive`
    // allocates an `Arc<AtomicUsize>` loan counter per request, the response loan its `Rc`.
    assert!(answer.allocs_per_op <= 2.0, "{answer:?}");
    // One IMU publish, nothing more.
    assert!(imu_tick.allocs_per_op <= publish.allocs_per_op, "{imu_tick:?}");
    // Four F/T publishes, nothing more.
    assert!(
        ft_tick.allocs_per_op <= 4.0 * publish.allocs_per_op,
        "{ft_tick:?}"
    );
}
