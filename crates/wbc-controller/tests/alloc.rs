//! The steady-state tick allocates only what iceoryx2 0.10 allocates per publish: one
//! small block per sample, two samples per tick (torque command, telemetry). Everything
//! else — receiving, validating, mapping, the law, building the messages — must not
//! touch the heap (docs/channels.md, "Allocation").

mod common;

use common::*;
use wbc_controller::config::LoopMode;
use wbc_controller::Wake;
use wbc_ipc::{monotonic_ns, ControllerState, TORQUE_VALID};
use wbc_testkit::alloc;

// Counted on the ticking thread only (the counters are per thread).
wbc_testkit::count_allocations!();

#[test]
fn a_balancing_tick_allocates_only_for_its_two_publishes() {
    let names = wbc_ipc::ChannelNames::unique_for_test("alloc");
    let model = full_model();
    let st = standing(&model);
    let mut robot = FakeRobot::new(&names, &st.names, &model, &st);
    let mut cfg = test_config(LoopMode::Lockstep);
    // A moving CoM reference, so that the measured ticks do real work.
    cfg.control.com_reference = wbc_control::config::ComReference::Sinusoid {
        amplitude: 0.002,
        frequency: 0.5,
        axis: [0.0, 1.0, 0.0],
        ramp_s: 0.1,
        start_s: 0.0,
    };
    let mut d = daemon(cfg, &names);
    run_until(&mut robot, &mut d, ControllerState::Balancing, 400);
    // Warm up the steady state (lazy initialisation in iceoryx2's ports, tcache).
    for _ in 0..50 {
        exchange(&mut robot, &mut d);
    }

    const TICKS: u64 = 300;
    let mut allocations = 0;
    for _ in 0..TICKS {
        robot.publish();
        let (result, n) = alloc::count(|| d.tick(Wake::event(monotonic_ns())));
        result.unwrap();
        allocations += n;
        let answers = robot.commands();
        assert_eq!(answers.len(), 1);
        assert_eq!(answers[0].flags, TORQUE_VALID);
    }
    assert_eq!(d.state(), ControllerState::Balancing);
    assert_eq!(
        allocations,
        2 * TICKS,
        "expected exactly 2 allocations per tick (torque + telemetry publish), got {allocations} in {TICKS} ticks"
    );
}
