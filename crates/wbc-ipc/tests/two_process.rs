//! Two processes over real iceoryx2 channels: this test plays the plant in lock step,
//! the `wbc-ipc-echo` binary plays the controller.

mod common;

use std::process::Stdio;
use std::time::{Duration, Instant};

use common::{ready_line, spawn_echo, stdout_lines};
use wbc_ipc::*;

const JOINTS: usize = 32;
const TICKS: u64 = 300;

/// Waits for the torque command that answers state `seq`, or `None` after `timeout`.
fn wait_torque(wait: &Wait, rx: &Rx<TorqueCommand>, seq: u64, timeout: Duration) -> Option<TorqueCommand> {
    let deadline = Instant::now() + timeout;
    let mut cmd = TorqueCommand::zeroed();
    loop {
        if rx.latest_into(&mut cmd).unwrap() > 0 && cmd.state_seq == seq {
            return Some(cmd);
        }
        let now = Instant::now();
        if now >= deadline {
            return None;
        }
        wait.wait_timeout(deadline - now).unwrap();
    }
}

#[test]
fn lock_step_with_an_echo_process() {
    let names = ChannelNames::unique_for_test("twoproc");
    let node = create_node("test-plant").unwrap();
    let joint_names: Vec<String> = (0..JOINTS).map(|i| format!("joint_{i}")).collect();
    let info = JointInfo::new(&joint_names, &[-2.0; JOINTS], &[2.0; JOINTS], &[37.0; JOINTS]).unwrap();
    let checksum = info.names_checksum;

    let info_tx = joint_info(&node, &names).unwrap().publisher().unwrap();
    let state_tx = joint_state(&node, &names).unwrap().publisher().unwrap();
    let state_notify = state_event(&node, &names).unwrap().notifier().unwrap();
    let ft_tx: Vec<_> = FtSensor::ALL
        .iter()
        .map(|s| ft_measure(&node, &names, *s).unwrap().publisher().unwrap())
        .collect();
    let torque_rx = torque_command(&node, &names).unwrap().subscriber().unwrap();
    let torque_wait = torque_event(&node, &names).unwrap().listener().unwrap();
    // Published before the peer exists: it must get it through the history.
    info_tx.publish(&info).unwrap();

    let count = (TICKS + 1).to_string();
    let mut peer = spawn_echo(&names, &["--count", &count, "--idle-ms", "10000"], Stdio::piped());
    let line_rx = stdout_lines(&mut peer);
    let ready = ready_line(&info_tx, &line_rx);
    assert_eq!(ready, format!("ready n={JOINTS} checksum={checksum:#018x}"));

    let state_at = |seq: u64| JointState {
        header: Header::now(seq, seq * 1_000_000),
        n: JOINTS as u32,
        mode: ControlMode::Torque as u32,
        names_checksum: checksum,
        position: core::array::from_fn(|i| seq as f64 * 1e-3 + i as f64 * 0.01),
        ..JointState::zeroed()
    };
    let publish_tick = |state: &JointState| {
        // F/T first, same seq, then the state, then one notification.
        for (k, tx) in ft_tx.iter().enumerate() {
            let mut m = FtMeasure::zeroed();
            m.header = state.header;
            m.wrench[2] = state.header.seq as f64 * 2.0 + k as f64;
            tx.publish(&m).unwrap();
        }
        state_tx.publish(state).unwrap();
        state_notify.notify().unwrap();
    };

    let mut round_trips_ns = Vec::with_capacity(TICKS as usize);
    for seq in 1..=TICKS {
        let state = state_at(seq);
        publish_tick(&state);
        let cmd = wait_torque(&torque_wait, &torque_rx, seq, Duration::from_secs(10))
            .unwrap_or_else(|| panic!("no torque for state {seq}"));
        round_trips_ns.push(monotonic_ns() - state.header.stamp_ns);
        assert_eq!(
            validate_torque_command(&cmd, JOINTS, checksum, Some(seq - 1)),
            Ok(())
        );
        assert_eq!(cmd.header.seq, seq, "controller's own sequence");
        assert_eq!(cmd.state_stamp_ns, state.header.stamp_ns);
        assert_eq!(cmd.header.sim_time_ns, state.header.sim_time_ns);
        // tau = -position + left-foot Fz of the same seq (k = 0).
        for i in 0..JOINTS {
            assert_eq!(cmd.tau[i], -state.position[i] + seq as f64 * 2.0, "joint {i}");
        }
    }

    // A corrupt state is rejected by the peer: no answer.
    let mut bad = state_at(TICKS + 1);
    bad.velocity[7] = f64::NAN;
    publish_tick(&bad);
    assert!(wait_torque(&torque_wait, &torque_rx, TICKS + 1, Duration::from_millis(300)).is_none());
    // The next good state is answered again.
    let state = state_at(TICKS + 2);
    publish_tick(&state);
    let cmd = wait_torque(&torque_wait, &torque_rx, TICKS + 2, Duration::from_secs(10))
        .expect("torque after a rejected state");
    assert_eq!(cmd.header.seq, TICKS + 1);

    let done = line_rx.recv_timeout(Duration::from_secs(20)).expect("done line");
    assert_eq!(done, format!("done echoed={} rejected=1 ft_missing=0", TICKS + 1));
    let status = peer.0.wait().unwrap();
    assert!(status.success(), "{status}");

    round_trips_ns.sort_unstable();
    let pct = |p: usize| round_trips_ns[(round_trips_ns.len() - 1) * p / 100] as f64 / 1e3;
    println!(
        "lock-step round trip over {TICKS} ticks (publish F/T+state, notify, echo, \
         notify back): p50 {:.1} us, p99 {:.1} us, max {:.1} us",
        pct(50),
        pct(99),
        pct(100)
    );
}

/// With one torque publisher allowed, a controller killed by SIGKILL must not lock its
/// successor out: the next node creation removes the dead node's ports.
#[test]
fn killed_publisher_is_cleaned_up_by_the_next_node() {
    let names = ChannelNames::unique_for_test("crash");
    let node = create_node("test-crash-plant").unwrap();
    let info = JointInfo::new(&["a"], &[0.0], &[1.0], &[1.0]).unwrap();
    let info_tx = joint_info(&node, &names).unwrap().publisher().unwrap();
    info_tx.publish(&info).unwrap();

    let mut peer = spawn_echo(&names, &["--idle-ms", "20000"], Stdio::piped());
    let line = ready_line(&info_tx, &stdout_lines(&mut peer));
    assert!(line.starts_with("ready"), "{line}");
    // The peer holds the only torque publisher.
    let torques = torque_command(&node, &names).unwrap();
    assert!(matches!(torques.publisher(), Err(IpcError::TooManyPorts { .. })));

    peer.0.kill().unwrap(); // SIGKILL: no destructor runs in the peer.
    peer.0.wait().unwrap();

    let successor = create_node("test-crash-successor").unwrap();
    let tx = torque_command(&successor, &names)
        .unwrap()
        .publisher()
        .expect("the dead publisher was cleaned up");
    let rx = torques.subscriber().unwrap();
    tx.publish(&TorqueCommand::zeroed()).unwrap();
    assert!(rx.receive().unwrap().is_some());
}
