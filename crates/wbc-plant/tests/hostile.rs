//! Inputs a broken or hostile peer sends over the real channels.

mod common;

use common::client::{Client, PlantProcess};
use wbc_ipc::{PUSH_ACCEPTED, PUSH_REFUSED_TOO_LARGE, PUSH_REFUSED_UNKNOWN_LINK};
use wbc_plant::config::PushTooLarge;
use wbc_plant::{LoadedConfig, PushError};

/// One command echoing a state 1000 ahead must not count as the answer to the 1000 states
/// in between: it is refused and counted, the plant keeps waiting for the answer to the
/// state it published, and the real answers that follow are taken (none is stale).
#[test]
fn a_command_answering_a_future_state_is_refused() {
    let mut plant = PlantProcess::spawn("future", "", &["--mode", "lockstep", "--duration", "0.1"]);
    let mut client = Client::connect(&plant.names);
    client.wait_info(&mut plant);
    let mut seen = Vec::new();
    while let Some(state) = client.next_state(&mut plant) {
        seen.push(state.header.seq);
        if state.header.seq == 20 {
            let mut forged = state;
            forged.header.seq += 1000;
            client.answer(&forged, None);
        }
        client.answer(&state, None);
    }
    assert!(plant.wait().success(), "{}", plant.log());
    // Every state from the first to the last was published and seen in order: the plant
    // did not run ahead on the forged answer.
    let first = seen[0];
    assert_eq!(seen, (first..first + seen.len() as u64).collect::<Vec<_>>());
    let s = plant.summary();
    let r = &s["rejected_messages"];
    assert_eq!(r["torque_future_seq"], 1, "{s}");
    assert_eq!(r["torque_stale_seq"], 0, "{s}");
    assert_eq!(r["total"], 1, "{s}");
    assert_eq!(s["ticks"], 100, "{s}");
    assert_eq!(s["no_torque_answers"], 100, "{s}");
}

/// A finite but absurd push (1e9 N made the step matrix lose positive definiteness) is
/// refused with the limit named, leaves the robot standing, and a scripted one is refused
/// at load time with its line and key.
#[test]
fn pushes_beyond_the_limits_are_refused() {
    let mut plant = common::plant_with(|c| {
        c.initial_posture.settle_time = 0.2;
        widen_requests(c);
    });
    let e = plant
        .push("chest", [1e9, 0.0, 0.0], [0.0; 3], 0, 100_000_000)
        .unwrap_err();
    assert!(
        matches!(e, PushError::TooLarge(PushTooLarge::Force { .. })),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "force of 1.0000e9 N exceeds push_limits.max_force = 1.0000e3 N"
    );
    let e = plant
        .push("chest", [0.0; 3], [0.0, 0.0, 101.0], 0, 100_000_000)
        .unwrap_err();
    assert!(
        matches!(e, PushError::TooLarge(PushTooLarge::Torque { .. })),
        "{e:?}"
    );

    // The refused pushes left the robot as it was: standing, the integration going on.
    for _ in 0..1000 {
        plant.step().expect("nothing was applied");
    }
    assert!(!plant.truth().fell);
    assert_eq!(plant.truth().external_wrench, [0.0; 6]);

    let text = "[push_limits]\nmax_force = 50.0\n\n[[push]]\nlink = \"chest\"\nforce = [0.0, 60.0, 0.0]\nstart_s = 1.0\nduration_s = 0.1\n";
    let e = LoadedConfig::from_str(text, "p.toml").unwrap_err().to_string();
    assert!(
        e.starts_with("p.toml:6:1: push[0].force: force of 6.0000e1 N exceeds push_limits.max_force"),
        "{e}"
    );
}

/// The plant bounds what it takes in total, not only per push: 64 pushes of 999 N at
/// once (each under `max_force`) made the step matrix lose positive definiteness and the
/// plant exit. Now the second is refused, naming the total; a push that starts after the
/// first has ended is taken. A start delay or a duration beyond the limits (a push
/// scheduled for ever held one of the 64 slots for good) is refused.
#[test]
fn pushes_are_bounded_in_total_start_and_duration() {
    let mut plant = common::plant_with(|c| {
        c.initial_posture.settle_time = 0.2;
        widen_requests(c);
    });
    let ms = 1_000_000u64;
    plant
        .push("chest", [999.0, 0.0, 0.0], [0.0; 3], 0, 100 * ms)
        .unwrap();
    let e = plant
        .push("chest", [999.0, 0.0, 0.0], [0.0; 3], 50 * ms, 100 * ms)
        .unwrap_err();
    assert!(
        matches!(e, PushError::TooLarge(PushTooLarge::TotalForce { .. })),
        "{e:?}"
    );
    assert!(e.to_string().contains("push_limits.max_total_force"), "{e}");
    for _ in 1..64 {
        assert!(plant
            .push("chest", [999.0, 0.0, 0.0], [0.0; 3], 0, 10 * ms)
            .is_err());
    }
    // After the first one: taken.
    plant
        .push("chest", [999.0, 0.0, 0.0], [0.0; 3], 100 * ms, 10 * ms)
        .unwrap();
    plant
        .push("chest", [0.0; 3], [0.0, 60.0, 0.0], 200 * ms, 10 * ms)
        .unwrap();
    let e = plant
        .push("chest", [0.0; 3], [0.0, 0.0, 60.0], 205 * ms, 10 * ms)
        .unwrap_err();
    assert!(
        matches!(e, PushError::TooLarge(PushTooLarge::TotalTorque { .. })),
        "{e:?}"
    );
    let e = plant
        .push("chest", [1.0, 0.0, 0.0], [0.0; 3], u64::MAX, 10 * ms)
        .unwrap_err();
    assert!(
        matches!(e, PushError::TooLarge(PushTooLarge::StartDelay { .. })),
        "{e:?}"
    );
    assert!(e.to_string().contains("push_limits.max_start_delay_s"), "{e}");
    let e = plant
        .push("chest", [1.0, 0.0, 0.0], [0.0; 3], 0, u64::MAX)
        .unwrap_err();
    assert!(
        matches!(e, PushError::TooLarge(PushTooLarge::Duration { .. })),
        "{e:?}"
    );
    // Scripted pushes obey the same total, located at the one that breaks it.
    let text = "[[push]]\nlink = \"chest\"\nforce = [0.0, 600.0, 0.0]\nstart_s = 1.0\nduration_s = 0.1\n\n[[push]]\nlink = \"chest\"\nforce = [0.0, 600.0, 0.0]\nstart_s = 1.05\nduration_s = 0.1\n";
    let e = config_error(text);
    assert!(
        e.starts_with("p.toml:7:1: push[1]:") && e.contains("max_total_force"),
        "{e}"
    );
    assert!(
        config_error("[push_limits]\nmax_start_delay_s = 1e300\n").contains("push_limits.max_start_delay_s")
    );
}

/// `[push_requests]` no tighter than `[push_limits]`, for the tests of the latter.
fn widen_requests(c: &mut wbc_plant::PlantConfig) {
    let r = &mut c.push_requests;
    r.max_force = c.push_limits.max_force;
    r.max_torque = c.push_limits.max_torque;
    r.max_impulse = 1e5;
    r.max_angular_impulse = 1e4;
}

/// What another process may ask for is held to what the robot survives (`[push_requests]`,
/// on top of `[push_limits]`): one request of 999 N felled the robot before, and
/// 64 at the force limit, one after the other, would have. A request beyond the force or torque ceiling is refused;
/// requests are summed by impulse (force × duration) with every other request within
/// the window, and taken again once the window has passed; the plant's own `[[push]]`
/// tables (the operator's experiment) are bounded by `[push_limits]` only.
#[test]
fn requested_pushes_are_held_to_what_the_robot_survives() {
    let mut plant = common::plant_with(|c| c.initial_posture.settle_time = 0.2);
    let ms = 1_000_000u64;
    let e = plant
        .push("chest", [999.0, 0.0, 0.0], [0.0; 3], 0, ms)
        .unwrap_err();
    assert!(
        matches!(e, PushError::TooLarge(PushTooLarge::RequestForce { .. })),
        "{e:?}"
    );
    assert!(e.to_string().contains("push_requests.max_force"), "{e}");
    let e = plant.push("chest", [0.0; 3], [0.0, 0.0, 2.5], 0, ms).unwrap_err();
    assert!(
        matches!(e, PushError::TooLarge(PushTooLarge::RequestTorque { .. })),
        "{e:?}"
    );
    // The default budget, 2 N·s: 100 N for 10 ms, then 100 N for 9 ms later in the window.
    plant
        .push("chest", [0.0, 100.0, 0.0], [0.0; 3], 0, 10 * ms)
        .unwrap();
    plant
        .push("chest", [0.0, -100.0, 0.0], [0.0; 3], 1000 * ms, 9 * ms)
        .unwrap();
    // 64 more at once: every one refused by the sum, none by the slots.
    for _ in 0..64 {
        let e = plant
            .push("chest", [0.0, 100.0, 0.0], [0.0; 3], 0, 2 * ms)
            .unwrap_err();
        assert!(
            matches!(e, PushError::TooLarge(PushTooLarge::Impulse { .. })),
            "{e:?}"
        );
        assert!(e.to_string().contains("push_requests.max_impulse"), "{e}");
    }
    // The angular budget, 0.2 N·m·s, far ahead: 0.16 taken, 0.06 more refused.
    plant
        .push("chest", [0.0; 3], [0.0, 0.0, 2.0], 20_000 * ms, 80 * ms)
        .unwrap();
    let e = plant
        .push("chest", [0.0; 3], [0.0, 0.0, 2.0], 20_500 * ms, 30 * ms)
        .unwrap_err();
    assert!(
        matches!(e, PushError::TooLarge(PushTooLarge::AngularImpulse { .. })),
        "{e:?}"
    );
    assert!(e.to_string().contains("push_requests.max_angular_impulse"), "{e}");
    // A window after the last push ended (1.009 s + 2 s, robot time) the linear budget is
    // whole again; the torque-only request ahead adds nothing to it.
    while plant.sim_time_ns() < 3100 * ms {
        plant.step().unwrap();
    }
    plant
        .push("chest", [0.0, 100.0, 0.0], [0.0; 3], 0, 18 * ms)
        .unwrap();
    for _ in 0..500 {
        plant.step().unwrap();
    }
    assert!(!plant.truth().fell);

    // The operator's own experiment is bounded by [push_limits] alone.
    let text = "[[push]]\nlink = \"chest\"\nforce = [0.0, 999.0, 0.0]\nstart_s = 1.0\nduration_s = 0.1\n";
    assert!(LoadedConfig::from_str(text, "p.toml").is_ok());
    assert!(config_error("[push_requests]\nwindow_s = -1.0\n").contains("push_requests.window_s"));
}

/// No sequence of accepted inputs makes the plant diverge: random pushes within the
/// limits (each and in total) on random links at random times, and random torque
/// commands within the effort limits every tick, for 2 s on each of 6 seeds. The robot
/// may fall; the integration must go on, and the applied wrench stays within the total.
#[test]
fn random_pushes_and_torques_within_the_limits_never_diverge() {
    use rand::{Rng, SeedableRng};
    use wbc_ipc::ControlMode;
    let links = [
        "chest",
        "root_link",
        "l_hand",
        "r_hand",
        "head",
        "l_foot",
        "r_lower_leg",
    ];
    // The shipped configuration: its effort limits replace the URDF's 50000 N·m
    // placeholders on the torso and arms (random torques of that size are no input a
    // robot can take).
    let path = wbc_testkit::model::repo_root().join("config/plant.toml");
    let mut config = LoadedConfig::from_str(&std::fs::read_to_string(&path).unwrap(), &path)
        .unwrap()
        .config;
    config.initial_posture.settle_time = 0.1;
    widen_requests(&mut config);
    for seed in 0..6u64 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut plant = wbc_plant::Plant::new(common::model(), &config).unwrap();
        let limits = config.push_limits.clone();
        let efforts: Vec<f64> = {
            let t = plant.joints();
            t.advertised.iter().map(|&j| t.joints[j].effort).collect()
        };
        assert!(plant.request_mode(ControlMode::Torque).accepted);
        let (mut taken, mut refused) = (0, 0);
        let mut tau = vec![0.0; efforts.len()];
        for tick in 0..2000 {
            if rng.random::<f64>() < 0.05 {
                let dir = |rng: &mut rand_chacha::ChaCha8Rng| {
                    let v: [f64; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
                    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-9);
                    v.map(|x| x / n)
                };
                let f = rng.random_range(0.0..=limits.max_force);
                let t = rng.random_range(0.0..=limits.max_torque);
                let link = links[rng.random_range(0..links.len())];
                let delay = rng.random_range(0..300_000_000u64);
                let duration = rng.random_range(1_000_000..300_000_000u64);
                match plant.push(
                    link,
                    dir(&mut rng).map(|x| x * f),
                    dir(&mut rng).map(|x| x * t),
                    delay,
                    duration,
                ) {
                    Ok(()) => taken += 1,
                    Err(_) => refused += 1,
                }
            }
            for (x, &e) in tau.iter_mut().zip(&efforts) {
                *x = rng.random_range(-e..=e);
            }
            let _ = plant.command_torques(&tau);
            plant
                .step()
                .unwrap_or_else(|e| panic!("seed {seed}, tick {tick}: {e}"));
            let w = plant.truth().external_wrench;
            let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!(
                norm(&w[..3]) <= limits.max_total_force * (1.0 + 1e-12),
                "seed {seed}: {w:?}"
            );
            assert!(
                norm(&w[3..]) <= limits.max_total_torque * (1.0 + 1e-12) + limits.max_total_force * 2.0,
                "seed {seed}: {w:?}"
            );
        }
        assert!(
            taken > 10 && refused > 0,
            "seed {seed}: {taken} taken, {refused} refused"
        );
    }
}

/// A step that fails anyway (here made to: 100 kN on a hand, the limits raised to let
/// it in, the fallen robot integrated on) does not kill the plant without a word: the
/// last good state goes out once more, held and fallen, the summary is written with the
/// reason and the last good base position, and the exit status is 1. Before, the plant
/// exited with the error and no summary.
#[test]
fn a_step_that_fails_is_reported_held_fallen_and_summarised() {
    let extra = "[fall]\nrest_after_fall = false\n[push_limits]\nmax_force = 100000.0\nmax_total_force = 100000.0\n[[push]]\nlink = \"l_hand\"\nforce = [0.0, 100000.0, 0.0]\nstart_s = 0.05\nduration_s = 0.5\n";
    let mut plant = PlantProcess::spawn("diverge", extra, &["--mode", "fast", "--duration", "2"]);
    let status = plant.wait();
    assert_eq!(status.code(), Some(1), "{}", plant.log());
    assert!(plant.log().contains("the simulation diverged"), "{}", plant.log());
    let s = plant.summary();
    assert!(
        s["diverged"].as_str().is_some_and(|d| d.contains("diverged")),
        "{s}"
    );
    assert_eq!(s["final"]["fell"], true, "{s}");
    assert_eq!(s["final"]["mode"], "position", "{s}");
    let z = s["final"]["base_position"][2].as_f64().unwrap();
    assert!(
        z.abs() < 10.0,
        "the last good base position, not a diverged one: {s}"
    );
}

/// Over the channels: refused pushes are counted in the summary like other refusals, and
/// the ground truth acknowledges each request with its outcome (what `wbc-probe push`
/// reports).
#[test]
fn push_requests_are_acknowledged_in_the_ground_truth() {
    let mut plant = PlantProcess::spawn("bigpush", "", &["--mode", "lockstep", "--duration", "0.05"]);
    let mut client = Client::connect(&plant.names);
    client.wait_info(&mut plant);
    let mut acks = Vec::new();
    let mut last_ack = 0;
    while let Some(state) = client.next_state(&mut plant) {
        if client.truth.push_ack_seq != last_ack {
            last_ack = client.truth.push_ack_seq;
            acks.push(client.truth.push_status);
        }
        match state.header.seq {
            3 => client.push("nolink", [10.0, 0.0, 0.0], 10_000_000),
            10 => client.push("chest", [1e9, 0.0, 0.0], 10_000_000),
            20 => client.push("chest", [10.0, 0.0, 0.0], 10_000_000),
            _ => {}
        }
        client.answer(&state, None);
    }
    assert!(plant.wait().success(), "{}", plant.log());
    assert_eq!(
        acks,
        [PUSH_REFUSED_UNKNOWN_LINK, PUSH_REFUSED_TOO_LARGE, PUSH_ACCEPTED]
    );
    let s = plant.summary();
    assert_eq!(s["rejected_messages"]["push_requests"], 2, "{s}");
    assert!(
        plant.log().contains("exceeds push_limits.max_force"),
        "{}",
        plant.log()
    );
}

/// A mode request that is not a control mode is refused by the plant with
/// `UnknownMode`, its mode unchanged, and counted (the Python package no longer sends
/// one: this is the plant's own check).
#[test]
fn a_mode_that_is_not_one_is_refused_by_the_plant() {
    let mut plant = PlantProcess::spawn("badmode", "", &["--mode", "realtime", "--duration", "1.5"]);
    let mut client = Client::connect(&plant.names);
    client.wait_info(&mut plant);
    let r = client
        .modes
        .request_raw(7, std::time::Duration::from_secs(2))
        .expect("an answer");
    assert!(!r.is_accepted(), "{r:?}");
    assert_eq!(r.reject_reason(), Ok(wbc_ipc::ModeRejectReason::UnknownMode));
    assert_eq!(r.control_mode(), Ok(wbc_ipc::ControlMode::Position));
    assert!(plant.wait().success(), "{}", plant.log());
    assert_eq!(plant.summary()["rejected_messages"]["mode_requests"], 1);
}

/// One robot, one IMU: a plant without an IMU (`imu.enabled = false`) still holds the
/// IMU channel's one publisher, so another process cannot publish an IMU the controller
/// would follow (it could before: a rogue 1e300 rad/s gyro made the robot fall). And the
/// plant's own IMU keys have plausible ranges (`gyro_bias = [1e300, 0, 0]` was taken).
#[test]
fn nobody_else_publishes_the_imu_and_the_plants_imu_keys_have_ranges() {
    let mut plant = PlantProcess::spawn(
        "noimu",
        "[imu]\nenabled = false\n",
        &["--mode", "realtime", "--duration", "1.5"],
    );
    let mut client = Client::connect(&plant.names);
    client.wait_info(&mut plant);
    let node = wbc_ipc::create_node("rogue-imu").unwrap();
    let e = wbc_ipc::imu_measure(&node, &plant.names)
        .and_then(|s| s.publisher())
        .map(|_| ())
        .unwrap_err();
    assert!(matches!(e, wbc_ipc::IpcError::TooManyPorts { .. }), "{e}");
    assert!(plant.wait().success(), "{}", plant.log());

    for (text, key) in [
        ("[imu]\ngyro_bias = [1e300, 0.0, 0.0]\n", "imu.gyro_bias"),
        ("[imu]\naccel_bias = [0.0, -1e3, 0.0]\n", "imu.accel_bias"),
        ("[imu]\ngyro_noise = 1e300\n", "imu.gyro_noise"),
        ("[imu]\norientation_noise = 3.0\n", "imu.orientation_noise"),
        ("[imu]\nyaw_drift = 1e9\n", "imu.yaw_drift"),
    ] {
        let e = config_error(text);
        assert!(e.contains(key) && e.contains("plausible range"), "{text}: {e}");
        assert!(!e.contains("0000000000"), "numbers printed readably: {e}");
    }
}

/// A model without a movable joint is reported as such, not as a `joints.held` that
/// "holds every joint" when `held` is empty.
#[test]
fn a_model_without_joints_is_reported_as_such() {
    let urdf = r#"<robot name="brick"><link name="base"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link></robot>"#;
    let model = wbc_dynamics::Model::from_urdf_str(urdf, "brick.urdf").unwrap();
    let mut config = wbc_plant::PlantConfig::default();
    config.joints.held.clear();
    let Err(e) = wbc_plant::Plant::new(model, &config) else {
        panic!("a model without joints was accepted")
    };
    let e = e.to_string();
    assert!(e.contains("the model has no movable joint"), "{e}");
    assert!(!e.contains("holds every joint"), "{e}");
}

fn config_error(text: &str) -> String {
    LoadedConfig::from_str(text, "p.toml").unwrap_err().to_string()
}

/// Values far outside what an emulated iCub uses are refused when the file is read, with
/// file, line and key, and printed in scientific notation.
#[test]
fn implausible_values_are_refused_with_their_line_and_key() {
    assert_eq!(
        config_error("[initial_posture]\nsettle_time_s = 1e9\n"),
        "p.toml:2:1: initial_posture.settle_time_s: 1e9 s is outside the plausible range 0 ≤ value ≤ 60 s"
    );
    assert_eq!(
        config_error("[time]\n\nlockstep_timeout_s = 1e300\n"),
        "p.toml:3:1: time.lockstep_timeout_s: 1e300 s is outside the plausible range 0 < value ≤ 86400 s"
    );
    let e = config_error("[position_control]\nkp = 1e308\n");
    assert!(
        e.starts_with("p.toml:2:1: position_control.kp: 1e308 N·m/rad is outside"),
        "{e}"
    );
    let e = config_error("[contact]\nfriction = -1e-300\n");
    assert!(e.contains("contact.friction: -1e-300 is outside"), "{e}");
    // The shipped configuration is within every range.
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/plant.toml");
    LoadedConfig::from_file(shipped).unwrap();
}

#[test]
fn a_duplicate_key_is_named() {
    let e = config_error("[contact]\nfriction = 0.5\nfriction = 0.6\n");
    assert!(e.starts_with("p.toml:3:1: friction: duplicate key"), "{e}");
}

/// `--lockstep-start-timeout` takes the same range as the file: -1 and NaN used to wait
/// forever without a word.
#[test]
fn a_negative_or_nan_start_timeout_is_a_usage_error() {
    for bad in ["-1", "nan", "1e300"] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_wbc-plant"))
            .arg(format!("--lockstep-start-timeout={bad}"))
            .args(["--mode", "lockstep", "--duration", "0.01"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad}: {err}");
        assert!(err.contains("--lockstep-start-timeout must be"), "{bad}: {err}");
    }
}

/// The containment of docs/security.md: a plant whose `/dev/shm` and `/tmp/iceoryx2` are
/// private directories (a mount namespace, as the service drop-in makes) runs normally, and every
/// iceoryx2 file it makes, the world-writable global one included, lands in them, out of
/// other users' reach. Skips, saying so, where no unprivileged mount namespace is allowed.
#[test]
fn a_plant_runs_in_a_private_dev_shm() {
    let probe = std::process::Command::new("unshare")
        .args(["-rm", "true"])
        .output();
    if !probe.is_ok_and(|o| o.status.success()) {
        eprintln!("skipped: `unshare -rm` is not available here (no unprivileged mount namespaces)");
        return;
    }
    let dir = std::env::temp_dir().join(format!("wbc-private-shm-{}", std::process::id()));
    let (shm, tmp) = (dir.join("shm"), dir.join("tmp"));
    std::fs::create_dir_all(&shm).unwrap();
    std::fs::create_dir_all(&tmp).unwrap();
    // Only iceoryx2's own folder of /tmp is replaced, not /tmp itself: the binary and the
    // model may live under /tmp (a CI clone does), and must stay visible.
    let summary_path = tmp.join("summary.json");
    let script = format!(
        "mkdir -p /tmp/iceoryx2 && mount --bind {shm:?} /dev/shm && mount --bind {tmp:?} /tmp/iceoryx2 && \
         exec {plant:?} --mode fast --duration 0.05 --summary {summary_path:?} --prefix /private-shm",
        plant = env!("CARGO_BIN_EXE_wbc-plant"),
    );
    // Without a configuration, the shipped model of the current directory: the
    // repository's root.
    let out = std::process::Command::new("unshare")
        .args(["-rm", "sh", "-c", &script])
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    let summary = std::fs::read_to_string(tmp.join("summary.json"));
    let global: Vec<_> = std::fs::read_dir(&shm)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with("global_mgmt"))
        .collect();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(out.status.success(), "{err}");
    assert!(summary.is_ok_and(|s| s.contains("\"ticks\"")), "{err}");
    assert_eq!(
        global.len(),
        1,
        "iceoryx2's global file is in the private /dev/shm"
    );
}
