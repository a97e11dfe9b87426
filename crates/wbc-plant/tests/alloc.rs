//! A plant tick allocates nothing after construction: every buffer (the step matrix, its
//! Cholesky factor and faer's work space, the contact points, the sensor outputs) is sized
//! once from the model. Checked with a counting global allocator around standing ticks,
//! torque-mode ticks and ticks with a push under way (the pushes are queued before the
//! counted span: queueing one is a command, not part of a tick).

mod common;

use wbc_ipc::ControlMode;
use wbc_testkit::alloc::allocations;

// Counted per thread, so that tests running beside each other do not count each other's
// set-up.
wbc_testkit::count_allocations!();

#[test]
fn ticks_do_not_allocate() {
    // 150 N for 0.1 s: more than other processes may send by default (`[push_requests]`).
    let mut plant = common::plant_with(|c| {
        c.push_requests.max_force = 150.0;
        c.push_requests.max_impulse = 15.0;
    });
    plant.step().expect("the first tick");

    let before = allocations();
    for _ in 0..300 {
        plant.step().expect("a standing tick");
    }
    assert_eq!(allocations() - before, 0, "position-mode ticks allocated");

    // Torque mode, holding the measured torques, with a push under way part of the time:
    // the active set changes (corners lift and land), which the standing ticks do not show.
    plant
        .push("chest", [0.0, 150.0, 0.0], [0.0; 3], 50_000_000, 100_000_000)
        .expect("push queued");
    assert!(plant.request_mode(ControlMode::Torque).accepted);
    let tau = plant.joint_torques().to_vec();
    let before = allocations();
    let mut lifted = false;
    for _ in 0..300 {
        plant.command_torques(&tau).expect("a valid command");
        plant.step().expect("a torque-mode tick");
        lifted |= plant.truth().contact_points_active.iter().any(|&n| n < 4);
    }
    assert_eq!(allocations() - before, 0, "torque-mode ticks allocated");
    assert!(
        lifted,
        "the push changed no contact: the test does not reach the active-set update"
    );

    // The iCub's timing: 10 ms states of 20 steps, commands in transit for 5 ms, noisy
    // velocities. Receiving a command fills a slot of the ring made at construction.
    let mut plant = common::plant_with(|c| {
        c.time.publish_period = 0.01;
        c.torque_control.command_delay = 0.005;
        c.sensors.velocity_noise = 0.005;
    });
    plant.step().expect("the first tick");
    assert!(plant.request_mode(ControlMode::Torque).accepted);
    let tau = plant.joint_torques().to_vec();
    let before = allocations();
    for _ in 0..100 {
        plant.command_torques(&tau).expect("a valid command");
        plant.step().expect("a delayed torque-mode tick");
    }
    assert_eq!(allocations() - before, 0, "ticks with delayed commands allocated");

    // The counter counts.
    let before = allocations();
    std::hint::black_box(vec![0u8; 8]);
    assert_eq!(allocations() - before, 1);
}
