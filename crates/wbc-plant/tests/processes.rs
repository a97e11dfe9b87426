//! The `wbc-plant` process against a small controller over real iceoryx2 channels.

mod common;

use common::client::{hold_torques, Client, PlantProcess};
use wbc_ipc::iceoryx2::prelude::*;
use wbc_ipc::{
    check_joint_names, create_node, torque_command, ControlMode, IpcError, JointState, FAULT_BAD_COMMAND,
    FAULT_WATCHDOG,
};

/// What a lock-step run looked like from the controller's side, bit for bit.
#[derive(Debug, PartialEq, Eq)]
struct Trace {
    states: Vec<Vec<u64>>,
    commands: u64,
    no_torque: u64,
}

fn bits(s: &JointState, ft: &[wbc_ipc::FtMeasure; 4], imu: &wbc_ipc::ImuMeasure) -> Vec<u64> {
    let n = s.n as usize;
    let mut v = vec![
        s.header.seq,
        s.header.sim_time_ns,
        u64::from(s.mode),
        u64::from(s.fault),
    ];
    for a in [&s.position[..n], &s.velocity[..n], &s.torque[..n]] {
        v.extend(a.iter().map(|x| x.to_bits()));
    }
    for m in ft {
        v.extend(m.wrench.iter().map(|x| x.to_bits()));
    }
    for a in [
        &imu.orientation_xyzw[..],
        &imu.angular_velocity[..],
        &imu.linear_acceleration[..],
    ] {
        v.extend(a.iter().map(|x| x.to_bits()));
    }
    v
}

/// The controller of the lock-step tests: "no torque" answers, torque mode at state
/// `switch`, then a PD hold on top of the torques measured at the switch; a push through
/// the push channel at state `push`.
fn lockstep_scenario(tag: &str, duration: &str, switch: u64, push: u64) -> (Trace, serde_json::Value) {
    // A generous fallback timeout: a loaded machine must not turn a slow answer into a
    // real-time tick, which would make the run depend on timing.
    let mut plant = PlantProcess::spawn(
        tag,
        "[time]\nlockstep_timeout_s = 30.0\n",
        &["--mode", "lockstep", "--duration", duration],
    );
    let mut client = Client::connect(&plant.names);
    let info = client.wait_info(&mut plant);
    let mut trace = Trace {
        states: Vec::new(),
        commands: 0,
        no_torque: 0,
    };
    let mut hold: Option<(Vec<f64>, Vec<f64>)> = None;
    let mut last_seq = 0;
    while let Some(state) = client.next_state(&mut plant) {
        let seq = state.header.seq;
        assert_eq!(seq, last_seq + 1, "lock-step must not skip states");
        last_seq = seq;
        assert_eq!(state.header.sim_time_ns, (seq - 1) * 1_000_000);
        assert_eq!(state.n, info.n);
        let ft = client
            .ft
            .get_all(seq)
            .unwrap_or_else(|| panic!("no F/T samples with the seq {seq} of the state"));
        // The IMU sample of the same tick, published before the state like the F/T.
        let imu = *client
            .imu
            .get(seq)
            .unwrap_or_else(|| panic!("no IMU sample with the seq {seq} of the state"));
        assert_eq!(wbc_ipc::validate_imu(&imu, Some(seq - 1)), Ok(()));
        assert_eq!(imu.header.sim_time_ns, state.header.sim_time_ns);
        trace.states.push(bits(&state, &ft, &imu));
        if seq == switch {
            let r = client.request(ControlMode::Torque);
            assert!(r.is_accepted(), "{r:?}");
            let n = state.n as usize;
            hold = Some((state.position[..n].to_vec(), state.torque[..n].to_vec()));
        }
        if seq == push {
            client.push("chest", [0.0, 30.0, 0.0], 50_000_000);
        }
        match &hold {
            Some((q0, tau0)) => {
                client.answer(&state, Some(&hold_torques(&state, q0, tau0)));
                trace.commands += 1;
            }
            None => {
                client.answer(&state, None);
                trace.no_torque += 1;
            }
        }
    }
    let status = plant.wait();
    assert!(
        status.success(),
        "wbc-plant failed: {status}; log:\n{}",
        plant.log()
    );
    (trace, plant.summary())
}

#[test]
fn a_controller_drives_the_plant_over_real_channels() {
    let (trace, summary) = lockstep_scenario("drive", "1.0", 100, u64::MAX);
    assert_eq!(trace.states.len(), 1001, "states 1 (t = 0) to 1001 (t = 1 s)");
    for s in &trace.states {
        let (seq, mode, fault) = (s[0], s[2], s[3]);
        let expected = if seq <= 100 {
            ControlMode::Position
        } else {
            ControlMode::Torque
        };
        assert_eq!(mode, expected as u64, "mode of state {seq}");
        assert_eq!(fault, 0, "fault of state {seq}");
    }
    assert_eq!(summary["ticks"], 1000);
    assert_eq!(summary["commands_applied"].as_u64(), Some(trace.commands - 1));
    assert_eq!(summary["no_torque_answers"].as_u64(), Some(trace.no_torque));
    assert_eq!(summary["watchdog_events"], 0);
    assert_eq!(summary["rejected_messages"]["total"], 0);
    assert_eq!(summary["final"]["mode"], "torque");
    assert_eq!(summary["final"]["fell"], false);
    let left = summary["mean_normal_force_n"]["left"].as_f64().unwrap();
    let right = summary["mean_normal_force_n"]["right"].as_f64().unwrap();
    assert!(
        (left + right - 33.0617 * 9.81).abs() < 0.01 * 324.0,
        "{left} + {right}"
    );
}

#[test]
fn lockstep_runs_are_bit_for_bit_repeatable() {
    let (a, sa) = lockstep_scenario("repeat_a", "0.4", 50, 120);
    let (b, sb) = lockstep_scenario("repeat_b", "0.4", 50, 120);
    assert_eq!(a.states.len(), 401);
    let first_difference = a.states.iter().zip(&b.states).position(|(x, y)| x != y);
    assert_eq!(
        first_difference, None,
        "the runs differ from state index {first_difference:?}"
    );
    assert_eq!(a, b);
    for key in ["mean_normal_force_n", "max_foot_slip_m", "base_height_m", "final"] {
        assert_eq!(sa[key], sb[key], "{key}");
    }
}

#[test]
fn joint_names_and_the_single_torque_publisher() {
    let mut plant = PlantProcess::spawn("names", "", &["--mode", "lockstep", "--duration", "0.01"]);
    let mut client = Client::connect(&plant.names);
    let info = client.wait_info(&mut plant);
    let model = common::model();
    let expected: Vec<&String> = model
        .joint_names()
        .iter()
        .filter(|n| !n.starts_with("neck_") && !n.contains("_wrist_"))
        .collect();
    assert_eq!(expected.len(), 23);
    check_joint_names(&expected, &info).unwrap();
    // A controller that expects the full 32 joints is told which ones are missing.
    let full = check_joint_names(model.joint_names(), &info).unwrap_err();
    assert_eq!(full.extra, Vec::<String>::new());
    assert_eq!(full.missing.len(), 9);

    let node = create_node("second-controller").unwrap();
    match torque_command(&node, &plant.names).unwrap().publisher() {
        Err(IpcError::TooManyPorts { role, max, .. }) => assert_eq!((role, max), ("publisher", 1)),
        other => panic!("a second torque publisher must be refused, got {other:?}"),
    }
    while let Some(state) = client.next_state(&mut plant) {
        client.answer(&state, None);
    }
    assert!(plant.wait().success(), "{}", plant.log());
}

#[test]
fn watchdog_and_bad_commands_over_the_channels() {
    let mut plant = PlantProcess::spawn("watchdog", "", &["--mode", "lockstep", "--duration", "0.4"]);
    let mut client = Client::connect(&plant.names);
    client.wait_info(&mut plant);
    let (timeout, period) = (20_000_000, 1_000_000);
    let mut hold: Option<(Vec<f64>, Vec<f64>)> = None;
    let mut last_command_sim = None;
    let mut watchdog_seen = None;
    let mut nan_sent_at = None;
    let mut bad_seen = false;
    while let Some(state) = client.next_state(&mut plant) {
        let seq = state.header.seq;
        let n = state.n as usize;
        if state.fault & FAULT_WATCHDOG != 0 && watchdog_seen.is_none() {
            watchdog_seen = Some(seq);
            let late = state.header.sim_time_ns - last_command_sim.expect("a command came first");
            assert!(
                (timeout..=timeout + period).contains(&late),
                "watchdog shown {late} ns after the last command"
            );
            assert_eq!(state.mode, ControlMode::Position as u32);
        }
        if let Some(at) = nan_sent_at {
            if seq == at + 1 {
                assert_ne!(
                    state.fault & FAULT_BAD_COMMAND,
                    0,
                    "state {seq} after the NaN command"
                );
                assert_eq!(state.mode, ControlMode::Position as u32);
                bad_seen = true;
            }
        }
        match seq {
            50 | 200 => {
                let r = client.request(ControlMode::Torque);
                assert!(r.is_accepted());
                assert_eq!(
                    r.fault & FAULT_WATCHDOG,
                    0,
                    "asking for torque mode clears the fault"
                );
                hold = Some((state.position[..n].to_vec(), state.torque[..n].to_vec()));
            }
            // Commands stop here (the answers go on, with no torque).
            100 => hold = None,
            250 => {
                let mut tau = hold_torques(&state, &hold.as_ref().unwrap().0, &hold.as_ref().unwrap().1);
                tau[4] = f64::NAN;
                client.answer(&state, Some(&tau));
                nan_sent_at = Some(seq);
                hold = None;
                continue;
            }
            _ => {}
        }
        match &hold {
            Some((q0, tau0)) => {
                client.answer(&state, Some(&hold_torques(&state, q0, tau0)));
                last_command_sim = Some(state.header.sim_time_ns);
            }
            None => client.answer(&state, None),
        }
    }
    assert!(plant.wait().success(), "{}", plant.log());
    assert!(watchdog_seen.is_some(), "the watchdog never fired");
    assert!(bad_seen);
    let s = plant.summary();
    assert_eq!(s["watchdog_events"], 1);
    assert_eq!(s["bad_commands"], 1);
    assert_eq!(s["rejected_messages"]["torque_non_finite"], 1);
    assert_eq!(s["rejected_messages"]["total"], 1);
}

#[test]
fn a_silent_controller_makes_lockstep_fall_back_to_real_time() {
    let mut plant = PlantProcess::spawn(
        "fallback",
        "[time]\nlockstep_timeout_s = 0.5\n",
        &["--mode", "lockstep", "--duration", "0.6"],
    );
    let mut client = Client::connect(&plant.names);
    client.wait_info(&mut plant);
    let mut hold: Option<(Vec<f64>, Vec<f64>)> = None;
    let mut silent_from = None;
    let mut watchdog_while_silent = false;
    while let Some(state) = client.next_state(&mut plant) {
        let seq = state.header.seq;
        let n = state.n as usize;
        if seq == 20 {
            assert!(client.request(ControlMode::Torque).is_accepted());
            hold = Some((state.position[..n].to_vec(), state.torque[..n].to_vec()));
        }
        if seq == 100 {
            silent_from = Some(seq);
        }
        if let Some(from) = silent_from {
            // Dead controller: no answers. The plant must keep running on its own and
            // its watchdog must catch the missing commands.
            watchdog_while_silent |= state.fault & FAULT_WATCHDOG != 0;
            if watchdog_while_silent && seq > from + 30 {
                silent_from = None;
                hold = None;
            } else {
                continue;
            }
        }
        match &hold {
            Some((q0, tau0)) => client.answer(&state, Some(&hold_torques(&state, q0, tau0))),
            None => client.answer(&state, None),
        }
    }
    assert!(plant.wait().success(), "{}", plant.log());
    assert!(
        watchdog_while_silent,
        "no watchdog fault while the controller was silent"
    );
    let s = plant.summary();
    assert_eq!(s["lockstep_fallbacks"], 1);
    assert_eq!(s["watchdog_events"], 1);
    assert!(plant.log().contains("back to lock-step"), "{}", plant.log());
}

fn services_under(prefix: &str) -> Vec<String> {
    let mut found = Vec::new();
    ipc::Service::list(&Config::default(), |d| {
        let name = d.static_details.name().to_string();
        if name.starts_with(prefix) {
            found.push(name);
        }
        CallbackProgression::Continue
    })
    .unwrap();
    found
}

fn send_signal(plant: &PlantProcess, signal: i32) {
    // SAFETY: plain kill(2) on our own child's pid.
    let rc = unsafe { libc::kill(plant.child.id() as libc::pid_t, signal) };
    assert_eq!(rc, 0);
}

/// A second command for the state last answered, with a newer `header.seq`, replaces
/// the first (docs/channels.md); the same `header.seq` again, or an older state, is stale.
#[test]
fn a_newer_command_for_the_same_state_replaces_the_first() {
    let mut plant = PlantProcess::spawn("replace", "", &["--mode", "lockstep", "--duration", "0.004"]);
    let mut client = Client::connect(&plant.names);
    client.wait_info(&mut plant);
    let first = client.next_state(&mut plant).expect("state 1");
    client.answer(&first, None);
    let second = client.next_state(&mut plant).expect("state 2");
    client.answer(&second, None);
    // Replacements of the answer to state 2 (taken), then a duplicate of the last one,
    // then one for state 1 (both stale).
    client.answer(&second, None);
    client.answer(&second, None);
    client.answer_as(3, &second, None);
    client.answer(&first, None);
    while let Some(s) = client.next_state(&mut plant) {
        client.answer(&s, None);
    }
    let status = plant.wait();
    assert!(status.success(), "{status}; {}", plant.log());
    let s = plant.summary();
    assert_eq!(s["rejected_messages"]["torque_stale_seq"], 2, "{s}");
    let answered = s["no_torque_answers"].as_u64().unwrap();
    let ticks = s["ticks"].as_u64().unwrap();
    assert_eq!(
        answered,
        ticks + 2,
        "every tick's answer and the two replacements: {s}"
    );
}

#[test]
fn sigterm_stops_cleanly_and_leaves_no_channels_behind() {
    let mut plant = PlantProcess::spawn("sigterm", "", &["--mode", "realtime"]);
    {
        let mut client = Client::connect(&plant.names);
        client.wait_info(&mut plant);
        for _ in 0..20 {
            client.next_state(&mut plant).expect("states in real time");
        }
        let open = services_under(plant.names.robot());
        assert!(
            open.len() >= 8,
            "the plant's services are listed while it runs: {open:?}"
        );
        send_signal(&plant, libc::SIGTERM);
        let status = plant.wait();
        assert!(status.success(), "{status}; {}", plant.log());
    }
    let s = plant.summary();
    assert!(s["ticks"].as_u64().unwrap() >= 20);
    assert_eq!(s["time_mode"], "realtime");
    let left = services_under(plant.names.robot());
    assert!(left.is_empty(), "services left behind: {left:?}");
}

#[test]
fn a_plant_restarted_after_a_crash_gets_its_channels_back() {
    let mut first = PlantProcess::spawn("crash", "", &["--mode", "realtime"]);
    let names = first.names.clone();
    {
        let mut client = Client::connect(&names);
        client.wait_info(&mut first);
    }
    send_signal(&first, libc::SIGKILL);
    first.wait();
    let mut second = PlantProcess::spawn_on(
        names.clone(),
        "crash2",
        "",
        &["--mode", "realtime", "--duration", "0.05"],
    );
    let mut client = Client::connect(&names);
    client.wait_info(&mut second);
    let status = second.wait();
    assert!(status.success(), "the restarted plant failed: {}", second.log());
}

#[test]
fn a_real_time_factor_slows_the_real_time_pacing() {
    // 0.5 s of robot time at half speed: about 1 s of wall time (the start-up is not in
    // the summary's wall time).
    let mut plant = PlantProcess::spawn(
        "rtf",
        "[time]\nreal_time_factor = 0.5\npublish_period_s = 0.01\n",
        &["--mode", "realtime", "--duration", "0.5"],
    );
    let status = plant.wait();
    assert!(status.success(), "{status}; {}", plant.log());
    let s = plant.summary();
    let (sim, wall) = (
        s["sim_time_s"].as_f64().unwrap(),
        s["wall_time_s"].as_f64().unwrap(),
    );
    assert!((sim - 0.5).abs() < 0.011, "{sim}");
    assert!(
        wall > 0.95 && wall < 1.5,
        "0.5 s at half speed took {wall} s of wall time"
    );
}
