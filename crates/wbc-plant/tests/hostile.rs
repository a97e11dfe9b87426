//! Inputs a broken or hostile peer sends over the real channels.

mod common;

use common::client::{Client, PlantProcess};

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
