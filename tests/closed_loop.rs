//! Closed-loop tests of the whole system: `wbc-plant` and `wbc-controller` as separate
//! processes over real iceoryx2 channels, in lockstep (the plant steps only when the torque
//! for its last state has arrived), so the results do not depend on machine load.
//!
//! Run with the workspace (`scripts/test`), which builds both binaries first.

use std::time::Duration;

use wbc_e2e::*;
use wbc_ipc::{ControllerState, FAULT_WATCHDOG, LAW_COP_SATURATED, LAW_LOAD_ON_LEFT, LAW_LOAD_ON_RIGHT};

#[test]
fn seed_experiment_sway_is_tracked() {
    let run = Run::new("seed");
    let cfg = run.plant_config("");
    let (w, ctrl_status) = run.to_the_end(&cfg, 25.0);
    assert!(
        ctrl_status.is_some_and(|s| s.success()),
        "controller: {ctrl_status:?}\n{}",
        run.log("controller.log")
    );

    let t0 = balancing_start(&w.seen);
    assert!(
        w.last_sim_time() >= t0 + 20.0,
        "run ended at {:.2} s, takeover at {t0:.2} s",
        w.last_sim_time()
    );
    check_stays_up(&w.seen, t0);
    let (rms, max, n) = tracking(&w.seen, t0 + 1.0, t0 + 20.0);
    let slip = max_slip(&w.seen, t0);
    eprintln!(
        "seed experiment: {n} samples, CoM lateral error rms {:.3} mm, max {:.3} mm, slip {:.4} mm",
        rms * 1e3,
        max * 1e3,
        slip * 1e3
    );
    assert!(n > 10_000, "only {n} telemetry samples while balancing");
    assert!(rms < 0.5e-3, "CoM lateral RMS error {:.3} mm", rms * 1e3);
    assert!(max < 1.5e-3, "CoM lateral max error {:.3} mm", max * 1e3);
    // The floor, from the simulator's ground truth.
    let (true_rms, true_max, true_n) = true_tracking(&w.seen, t0 + 1.0, t0 + 20.0);
    eprintln!(
        "seed experiment, ground truth: {true_n} samples, CoM lateral error rms {:.3} mm, max {:.3} mm",
        true_rms * 1e3,
        true_max * 1e3
    );
    assert!(true_n > 10_000, "only {true_n} samples with ground truth");
    assert!(
        true_rms <= 0.3e-3,
        "true CoM lateral RMS error {:.3} mm",
        true_rms * 1e3
    );
    assert!(
        true_max <= 1.0e-3,
        "true CoM lateral max error {:.3} mm",
        true_max * 1e3
    );
    assert!(slip < 1e-3, "a foot slid {:.3} mm", slip * 1e3);
    // Unpushed, the wrench distribution is comfortably feasible: never saturated.
    let distribution = LAW_COP_SATURATED | LAW_LOAD_ON_LEFT | LAW_LOAD_ON_RIGHT;
    let saturated = w
        .seen
        .telemetry
        .iter()
        .find(|t| t.t >= t0 && t.law_flags & distribution != 0);
    assert!(saturated.is_none(), "the distribution saturated: {saturated:?}");
}

#[test]
fn a_lateral_push_at_the_chest_is_survived() {
    let run = Run::new("push");
    // Pushed 30 N to the left at the chest for 0.1 s, mid-run (the takeover is at about 2 s).
    let cfg = run.plant_config(
        "[[push]]\nlink = \"chest\"\nforce = [0.0, 30.0, 0.0]\nstart_s = 12.0\nduration_s = 0.1\n",
    );
    let (w, _) = run.to_the_end(&cfg, 18.0);
    let t0 = balancing_start(&w.seen);
    assert!(t0 < 12.0, "the controller took over only at {t0:.2} s");
    check_stays_up(&w.seen, t0);
    // Still balancing after the push, and back under 2 mm of CoM error within 2 s.
    let after: Vec<_> = w.seen.telemetry.iter().filter(|t| t.t >= 14.1).collect();
    assert!(!after.is_empty(), "no telemetry after the push");
    for t in &after {
        assert_eq!(
            t.state,
            ControllerState::Balancing as u32,
            "controller left balancing at {:.3} s",
            t.t
        );
        assert!(
            t.error < 2e-3,
            "CoM error {:.2} mm at {:.3} s, 2 s after the push",
            t.error * 1e3,
            t.t
        );
    }
    let peak = w
        .seen
        .telemetry
        .iter()
        .filter(|t| t.t >= 12.0 && t.t < 14.1)
        .map(|t| t.error)
        .fold(0.0, f64::max);
    eprintln!("push: peak CoM error {:.2} mm, then under 2 mm", peak * 1e3);
}

#[test]
fn the_watchdog_holds_the_robot_when_the_controller_dies_and_a_new_one_takes_over() {
    let run = Run::new("kill");
    let cfg = run.plant_config("");
    let mut w = Watcher::new(&run.names);
    let mut plant = run.plant(&cfg, 20.0);
    let mut ctrl = run.controller("controller-1.log");
    // Balance for 3 s, then kill the controller without warning.
    let mut t_bal = None;
    watch(&mut w, &mut plant, Duration::from_secs(300), |w| {
        let b = w
            .seen
            .telemetry
            .iter()
            .find(|t| t.state == ControllerState::Balancing as u32)
            .map(|t| t.t);
        t_bal = b;
        b.is_some_and(|b| w.last_sim_time() > b + 3.0)
    });
    let t_bal = t_bal.unwrap_or_else(|| panic!("never balanced\n{}", run.log("controller-1.log")));
    ctrl.signal(SIGKILL);
    ctrl.wait(Duration::from_secs(5));
    let t_kill = w.last_sim_time();
    // The plant falls back to real-time pacing after its lock-step timeout and its
    // watchdog puts the joints in position hold.
    watch(&mut w, &mut plant, Duration::from_secs(60), |w| {
        w.last_sim_time() > t_kill + 2.0
    });
    let fault = w
        .seen
        .state
        .iter()
        .find(|s| s.t > t_kill && s.fault & FAULT_WATCHDOG != 0)
        .map(|s| s.t);
    let t_fault =
        fault.unwrap_or_else(|| panic!("no watchdog fault after the kill\n{}", run.log("plant.log")));
    assert!(
        t_fault - t_kill < 0.2,
        "watchdog fired {:.3} s after the last state",
        t_fault - t_kill
    );
    check_stays_up(&w.seen, t_bal);
    // A new controller takes over again.
    let mut ctrl2 = run.controller("controller-2.log");
    watch(&mut w, &mut plant, Duration::from_secs(300), |w| {
        w.seen
            .telemetry
            .iter()
            .any(|t| t.t > t_fault && t.state == ControllerState::Balancing as u32)
            && w.last_sim_time() > t_fault + 4.0
    });
    let again = w
        .seen
        .telemetry
        .iter()
        .any(|t| t.t > t_fault && t.state == ControllerState::Balancing as u32);
    assert!(
        again,
        "the second controller did not take over\n{}",
        run.log("controller-2.log")
    );
    check_stays_up(&w.seen, t_bal);
    ctrl2.signal(SIGTERM);
    assert!(ctrl2.wait(Duration::from_secs(10)).is_some_and(|s| s.success()));
    plant.signal(SIGTERM);
    plant.wait(Duration::from_secs(10));
}

/// 60 N outwards at the chest for 0.1 s, just before the sway's right-hand extreme: the
/// worst direction, pushing the robot further over the already loaded right foot. The
/// contact-wrench-cone distribution keeps the left foot at its normal-force floor, so the
/// right foot carries the rest of the load (the telemetry's load-on-right flag) for a
/// moment after the push and at no other time, and the robot recovers under control.
/// (Before the cone, the pseudoinverse distribution asked the left foot to pull and the
/// controller went safe here; with the QP and a 5 N floor the light left foot slipped.)
#[test]
fn a_60_newton_outward_push_at_the_sway_extreme_is_survived() {
    // The law starts (blending) at LAW_START s of robot time in these runs; the
    // reference reaches its right-hand extreme 5 s later (0.15 Hz, sin = −1).
    const LAW_START: f64 = 0.501;
    let push_at = LAW_START + 4.5;
    let run = Run::new("push60");
    let cfg = run.plant_config(&format!(
        "[[push]]\nlink = \"chest\"\nforce = [0.0, -60.0, 0.0]\nstart_s = {push_at}\nduration_s = 0.1\n"
    ));
    let (w, _) = run.to_the_end(&cfg, push_at + 3.0);
    let t0 = balancing_start(&w.seen);
    eprintln!("law start {t0:.3} s");
    assert!(
        (t0 - LAW_START).abs() < 0.05,
        "the law started at {t0:.3} s, the push timing assumes {LAW_START}"
    );
    // The left foot may leave the ground for an instant while the right carries the push;
    // it must be back down, and the robot upright, throughout the rest.
    check_upright(&w.seen, t0, false);
    let lifted: Vec<f64> = w
        .seen
        .truth
        .iter()
        .filter(|t| t.t >= t0 && t.min_normal_force <= 0.0)
        .map(|t| t.t)
        .collect();
    if let (Some(first), Some(last)) = (lifted.first(), lifted.last()) {
        assert!(
            *first >= push_at && *last < push_at + 0.5,
            "a foot was off the ground from {first:.3} s to {last:.3} s (push at {push_at:.3} s)"
        );
        eprintln!("a foot was off the ground from {first:.3} s to {last:.3} s");
    }
    let pushed: Vec<_> = w.seen.telemetry.iter().filter(|t| t.t >= push_at).collect();
    assert!(!pushed.is_empty(), "no telemetry after the push");
    // The telemetry says what the law did: the right foot carried the load alone for a
    // while after the push, and at no other time.
    let shifted: Vec<f64> = w
        .seen
        .telemetry
        .iter()
        .filter(|t| t.t >= t0 && t.law_flags & LAW_LOAD_ON_RIGHT != 0)
        .map(|t| t.t)
        .collect();
    assert!(
        !shifted.is_empty(),
        "no tick reported the load shifted onto the right foot"
    );
    let (first, last) = (shifted[0], shifted[shifted.len() - 1]);
    assert!(
        first >= push_at && last < push_at + 0.6,
        "load on the right foot alone from {first:.3} s to {last:.3} s (push at {push_at:.3} s)"
    );
    eprintln!(
        "load on the right foot alone in {} ticks between {first:.3} s and {last:.3} s",
        shifted.len()
    );
    for t in &pushed {
        assert_eq!(
            t.state,
            ControllerState::Balancing as u32,
            "controller left balancing at {:.3} s\n{}",
            t.t,
            run.log("controller.log")
        );
    }
    let peak = pushed.iter().map(|t| t.error).fold(0.0, f64::max);
    let last = pushed.last().unwrap();
    assert!(
        peak > 5e-3,
        "the push did not move the CoM (peak error {:.2} mm)",
        peak * 1e3
    );
    assert!(
        last.error < 2e-3,
        "CoM error {:.2} mm at {:.3} s, 3 s after the push",
        last.error * 1e3,
        last.t
    );
    eprintln!(
        "60 N outward push: peak CoM error {:.2} mm, {:.2} mm 3 s later",
        peak * 1e3,
        last.error * 1e3
    );
}
