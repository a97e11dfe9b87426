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
    let mut plant = common::plant_with(|c| c.initial_posture.settle_time = 0.2);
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

    let text = "[push_limits]\nmax_force = 50.0\n\n[[push]]\nlink = \"chest\"\nforce = [0.0, 60.0, 0.0]\nstart = 1.0\nduration = 0.1\n";
    let e = LoadedConfig::from_str(text, "p.toml").unwrap_err().to_string();
    assert!(
        e.starts_with("p.toml:6:1: push[0].force: force of 6.0000e1 N exceeds push_limits.max_force"),
        "{e}"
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

/// A model without a movable joint is reported as such, not as a `joints.held` that
/// "holds every joint" when `held` is empty.
#[test]
fn a_model_without_joints_is_reported_as_such() {
    let urdf = r#"<robot name="brick"><link name="base"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link></robot>"#;
    let model = wbc_dynamics::Model::from_urdf_str(urdf, "brick.urdf").unwrap();
    let mut config = wbc_plant::PlantConfig::default();
    config.joints.held.clear();
    let e = wbc_plant::Plant::new(model, &config)
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("the model has no movable joint"), "{e}");
    assert!(!e.contains("holds every joint"), "{e}");
}
