//! The controller's base estimate against the plant's ground truth, in lock step over the
//! real channels: the CoM the law acts on (telemetry) against the true CoM
//! (`{robot}/ground_truth:o`), through the seed's sway and through a hard push.
//!
//! The law's world frame is the left sole at take-over (z up, x along the sole); the
//! plant's soles face its +x and are level, so the two frames differ by the left sole's
//! true position at take-over, which is all the comparison removes.
//!
//! Run with the workspace (`scripts/test`), which builds both binaries first.

use std::collections::HashMap;
use std::time::Duration;

use wbc_e2e::*;
use wbc_ipc::ControllerState;

/// Plant (shipped configuration with `extra` appended, `imu.enabled` as `imu` says) and
/// controller in lock step for `duration` s of robot time; what the channels showed.
fn observe(run: &Run, extra: &str, imu: bool, duration: f64) -> Observed {
    // `imu.enabled` is the plant file's only `enabled` key.
    let enabled = format!("enabled = {imu}");
    let config = run.plant_config_with(&[("enabled", &enabled)], extra);
    let mut w = Watcher::new(&run.names);
    let mut plant = run.plant(&config, duration);
    let mut ctrl = run.controller("controller.log");
    watch(&mut w, &mut plant, Duration::from_secs(900), |_| !ctrl.running());
    let status = plant.wait(Duration::from_secs(30));
    ctrl.signal(SIGTERM);
    ctrl.wait(Duration::from_secs(10));
    assert!(
        !run.log("controller.log").contains("IMU dropped"),
        "the controller dropped the plant's IMU:\n{}",
        run.log("controller.log")
    );
    assert!(
        status.is_some_and(|s| s.success()),
        "plant: {status:?}\n{}\ncontroller:\n{}",
        run.log("plant.log"),
        run.log("controller.log")
    );
    w.seen
}

/// Estimate-vs-truth CoM error while the law runs, from take-over until `until` (s):
/// (RMS, max, time of the max, samples).
fn com_error(seen: &Observed, until: f64) -> (f64, f64, f64, usize) {
    let law = |s: u32| s == ControllerState::Blending as u32 || s == ControllerState::Balancing as u32;
    let t0 = seen
        .telemetry
        .iter()
        .find(|t| law(t.state))
        .map(|t| t.t)
        .expect("the controller never took over");
    let key = |t: f64| (t * 1e6).round() as i64;
    let truth: HashMap<i64, &TruthSample> = seen.truth.iter().map(|g| (key(g.t), g)).collect();
    // The first truth sample from take-over on (the watcher may have lost the very one).
    let origin = seen
        .truth
        .iter()
        .find(|g| g.t >= t0)
        .expect("ground truth after take-over")
        .left_sole;
    let (mut sq, mut max, mut at, mut n) = (0.0, 0.0f64, t0, 0);
    for t in seen.telemetry.iter().filter(|t| law(t.state) && t.t < until) {
        let Some(g) = truth.get(&key(t.t)) else { continue };
        let e: f64 = (0..3)
            .map(|k| (t.com[k] + origin[k] - g.com[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        sq += e * e;
        n += 1;
        if e > max {
            max = e;
            at = t.t;
        }
    }
    ((sq / n.max(1) as f64).sqrt(), max, at, n)
}

/// The floor of every run: the estimated CoM never more than 5 mm off the true one (`max`,
/// reached at `at` s).
fn assert_within_5_mm(max: f64, at: f64) {
    assert!(
        max < 5e-3,
        "CoM estimate {:.2} mm off the truth at {at:.3} s",
        max * 1e3
    );
}

/// The first time the plant judged the robot fallen, if it did.
fn fell_at(seen: &Observed) -> Option<f64> {
    seen.truth.iter().find(|g| g.fell != 0).map(|g| g.t)
}

#[test]
fn the_estimate_follows_the_truth_through_the_seed_sway() {
    let run = Run::new("est-seed");
    let seen = observe(&run, "", true, 12.0);
    let (rms, max, at, n) = com_error(&seen, f64::INFINITY);
    eprintln!(
        "seed sway with the IMU: CoM estimate vs truth over {n} ticks: rms {:.3} mm, max {:.3} mm at {at:.3} s",
        rms * 1e3,
        max * 1e3
    );
    // A starved test thread loses telemetry (the queue holds 256 samples): a sample of
    // the ticks is what is compared.
    assert!(n > 2000, "only {n} ticks under the law");
    assert!(fell_at(&seen).is_none());
    assert!(
        run.log("controller.log")
            .contains("tilt and angular velocity from the head IMU"),
        "the controller did not use the IMU:\n{}",
        run.log("controller.log")
    );
    assert_within_5_mm(max, at);
}

#[test]
fn without_an_imu_the_legs_alone_follow_the_truth_through_the_seed_sway() {
    let run = Run::new("est-noimu");
    let seen = observe(&run, "", false, 12.0);
    let (rms, max, at, n) = com_error(&seen, f64::INFINITY);
    eprintln!(
        "seed sway without an IMU: CoM estimate vs truth over {n} ticks: rms {:.3} mm, max {:.3} mm at {at:.3} s",
        rms * 1e3,
        max * 1e3
    );
    // A starved test thread loses telemetry (the queue holds 256 samples): a sample of
    // the ticks is what is compared.
    assert!(n > 2000, "only {n} ticks under the law");
    assert!(
        run.log("controller.log")
            .contains("base estimate from leg odometry alone"),
        "{}",
        run.log("controller.log")
    );
    assert_within_5_mm(max, at);
}

/// 60 N outwards at the chest for 0.1 s at 12 s (`wbc-probe push chest,0,-60,0,12,0.1`):
/// the left foot rolls onto its edge. With the pseudoinverse distribution the robot may
/// fall; the estimate must follow the truth for as long as it is up.
#[test]
fn the_estimate_follows_the_truth_through_a_hard_push() {
    let run = Run::new("est-push");
    let push = "[[push]]\nlink = \"chest\"\nforce = [0.0, -60.0, 0.0]\nstart_s = 12.0\nduration_s = 0.1\n";
    let seen = observe(&run, push, true, 15.0);
    let fell = fell_at(&seen);
    let (rms, max, at, n) = com_error(&seen, fell.unwrap_or(f64::INFINITY));
    let (_, max_push, at_push, _) = {
        let after: Observed = Observed {
            telemetry: seen.telemetry.iter().filter(|t| t.t >= 12.0).copied().collect(),
            truth: seen.truth.clone(),
            state: Vec::new(),
        };
        com_error(&after, fell.unwrap_or(f64::INFINITY))
    };
    eprintln!(
        "60 N push: fell {fell:?}; CoM estimate vs truth over {n} ticks up to then: rms {:.3} mm, max {:.3} mm at \
         {at:.3} s; after the push max {:.3} mm at {at_push:.3} s",
        rms * 1e3,
        max * 1e3,
        max_push * 1e3
    );
    assert_within_5_mm(max, at);
}
