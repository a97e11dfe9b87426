//! Balancing on one foot (config/one-foot.toml) in lockstep, plant and controller as
//! processes: on the left foot for 10 s, back to two feet, on the right foot for 10 s,
//! back to two feet. Every figure is from the simulator's ground truth.
//!
//! Floors (issue "Balancing on one foot"): the robot stands throughout with the controller
//! balancing to the end; ≥ 18 s with exactly one sole in contact; true CoM error ≤ 2 mm
//! RMS during single support; the swing foot held at its lift height within 2 mm RMS;
//! stance slip < 1 mm; both landings loaded past the touch-down force; a 20 N lateral chest
//! push of 0.1 s in single support, on either foot and either way, survived.

use wbc_e2e::*;
use wbc_ipc::{ControllerState, LAW_TORQUE_SATURATED};

/// The plan's length after take-over (`wbc-controller --check-config` prints it) and a
/// margin for the take-over and the return to two feet.
const DURATION: f64 = 37.0 + 6.0;
/// The shipped plan's lift height and touch-down force.
const LIFT: f64 = 0.03;
const TOUCHDOWN_N: f64 = 30.0;
/// The ideal 1 kHz robot.
const PLANT: &str = "config/plant.toml";
/// The controller's loop at the iCub's rate, told of its command delay, with the momentum
/// filter for raw sensors (as config/controller-icub.toml).
const ICUB_RATE: &[(&str, &str)] = &[
    ("rate_hz", "rate_hz = 100.0"),
    ("expected_command_delay_s", "expected_command_delay_s = 0.005"),
    (
        "momentum_filter_time_constant_s",
        "momentum_filter_time_constant_s = 0.005",
    ),
];

struct Spans {
    /// Intervals with exactly one sole in contact: (stance foot, start, end).
    single: Vec<(usize, f64, f64)>,
}

fn single_support(seen: &Observed, from: f64) -> Spans {
    let mut single = Vec::new();
    let mut open: Option<(usize, f64)> = None;
    for g in seen.truth.iter().filter(|g| g.t >= from) {
        let down = [g.contacts[0] > 0, g.contacts[1] > 0];
        let stance = match down {
            [true, false] => Some(0),
            [false, true] => Some(1),
            _ => None,
        };
        match (open, stance) {
            (None, Some(f)) => open = Some((f, g.t)),
            (Some((f, t0)), s) if s != Some(f) => {
                single.push((f, t0, g.t));
                open = s.map(|f| (f, g.t));
            }
            _ => {}
        }
    }
    if let Some((f, t0)) = open {
        single.push((f, t0, seen.truth.last().unwrap().t));
    }
    // Contact-point flicker at lift-off and landing makes a few short spans: keep the long.
    single.retain(|s| s.2 - s.1 > 0.5);
    Spans { single }
}

fn left_balancing_at(seen: &Observed) -> Option<f64> {
    let balancing = seen
        .telemetry
        .iter()
        .find(|t| t.state == ControllerState::Balancing as u32)
        .map_or(f64::INFINITY, |t| t.t);
    seen.telemetry
        .iter()
        .find(|t| t.t > balancing && t.state != ControllerState::Balancing as u32)
        .map(|t| t.t)
}

/// The one-foot plan run to its end (`replace` applied to its configuration as in
/// [`Run::with_controller_config`], the plant configured by the shipped file `plant` with
/// `plant_replace` applied and `plant_extra` appended),
/// with the floors every run shares asserted: the plant ran to its end, the controller
/// balanced from take-over to the end and the robot stood throughout. Returns what was seen
/// and the take-over time.
fn stood_through_the_plan(
    tag: &str,
    replace: &[(&str, &str)],
    plant: &str,
    plant_replace: &[(&str, &str)],
    plant_extra: &str,
) -> (Observed, f64) {
    let run = Run::new(tag).with_controller_config_from("config/one-foot.toml", replace);
    let cfg = run.plant_config_from(plant, plant_replace, plant_extra);
    let (w, status) = run.to_the_end(&cfg, DURATION);
    assert!(
        status.is_some_and(|s| s.success()),
        "the plant failed: {status:?}"
    );
    let seen = w.seen;
    let t0 = balancing_start(&seen);
    assert_eq!(
        left_balancing_at(&seen),
        None,
        "{tag}: the controller stopped balancing"
    );
    check_upright(&seen, t0, false);
    (seen, t0)
}

#[test]
fn the_robot_stands_on_each_foot_for_10_seconds_and_comes_back_to_two() {
    stands_on_each_foot("one-foot", &[], PLANT, &[]);
}

/// The plan at the iCub's own timing (`config/plant-icub.toml`: states every 10 ms, a
/// 5 ms command delay, a 2 ms torque lag, F/T offsets and noise on every sensor) with the
/// controller at 100 Hz told of the delay: the same floors as at 1 kHz.
#[test]
fn at_the_icubs_100_hz_the_robot_stands_on_each_foot_too() {
    stands_on_each_foot("one-foot-icub", ICUB_RATE, "config/plant-icub.toml", &[]);
}

/// The same sensors and delay with states at 200 Hz and 500 Hz: the same floors (the
/// torque-saturation floor is what the momentum filter is for: without it 1.9 % and 64 %).
#[test]
fn with_the_icubs_sensors_at_200_and_500_hz_the_robot_stands_on_each_foot_too() {
    for (hz, period) in [(200.0, 0.005), (500.0, 0.002)] {
        let rate = format!("rate_hz = {hz:.1}");
        let mut replace = ICUB_RATE.to_vec();
        replace[0] = ("rate_hz", &rate);
        let publish = format!("publish_period_s = {period}");
        stands_on_each_foot(
            &format!("one-foot-icub-{hz}"),
            &replace,
            "config/plant-icub.toml",
            &[("publish_period_s", &publish)],
        );
    }
}

/// The same without the IMU: leg odometry alone, whose two-tick mean of the angular
/// velocity keeps the stance ankle out of its rate limit (docs/control-law.md, (10a)).
#[test]
fn without_the_imu_the_robot_stands_on_each_foot_too() {
    stands_on_each_foot("one-foot-legs", &[("use_imu", "use_imu = false")], PLANT, &[]);
}

fn stands_on_each_foot(tag: &str, replace: &[(&str, &str)], plant: &str, plant_replace: &[(&str, &str)]) {
    let (observed, t0) = stood_through_the_plan(tag, replace, plant, plant_replace, "");
    let seen = &observed;

    let spans = single_support(seen, t0);
    let total: f64 = spans.single.iter().map(|s| s.2 - s.1).sum();
    eprintln!(
        "single support spans (stance, from, to): {:?}, total {total:.2} s",
        spans.single
    );
    assert_eq!(
        spans.single.iter().map(|s| s.0).collect::<Vec<_>>(),
        [0, 1],
        "one span on the left foot, then one on the right"
    );
    assert!(total >= 18.0, "single support {total:.2} s");

    let errors = true_errors(seen);
    for &(stance, from, to) in &spans.single {
        let swing = 1 - stance;
        // True CoM error while on one foot.
        let e: Vec<f64> = errors
            .iter()
            .filter(|e| e.t >= from && e.t <= to)
            .map(TrueError::horizontal)
            .collect();
        let rms = (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
        // The swing foot during the hold (from 1.5 s after lift-off to 1.5 s before the
        // landing: the lift and the lowering take 1 s each): at the lift height above the
        // ground it left.
        let ground = seen.truth.iter().rfind(|g| g.t < from).unwrap().sole_z[swing];
        let held: Vec<f64> = seen
            .truth
            .iter()
            .filter(|g| g.t >= from + 1.5 && g.t <= to - 1.5)
            .map(|g| g.sole_z[swing] - ground - LIFT)
            .collect();
        let swing_rms = (held.iter().map(|x| x * x).sum::<f64>() / held.len() as f64).sqrt();
        // The landing: the swing foot loaded past the touch-down force within 0.5 s.
        let landed = seen
            .truth
            .iter()
            .filter(|g| g.t >= to && g.t <= to + 0.5)
            .map(|g| g.normal_force[swing])
            .fold(0.0, f64::max);
        // Stance slip: the stance sole's horizontal travel while it carries the robot alone.
        // Landing: where the swing sole came down against where it lifted off (the plan
        // puts it back; its horizontal tracking decides how close).
        let xy = |g: &TruthSample, foot: usize| [g.soles[2 * foot], g.soles[2 * foot + 1]];
        let dist = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        let at = |t: f64| seen.truth.iter().rfind(|g| g.t <= t).unwrap();
        let stance_start = xy(at(from), stance);
        let slip = seen
            .truth
            .iter()
            .filter(|g| g.t >= from && g.t <= to)
            .map(|g| dist(xy(g, stance), stance_start))
            .fold(0.0, f64::max);
        let landing_offset = dist(xy(at(to + 1.0), swing), xy(at(from - 0.5), swing));
        // The law's torques within their rate limits: before the gyroscope's complementary
        // filter (docs/control-law.md, (10a)) the stance ankle alternated at its rate limit
        // on 82 % of these ticks.
        let ticks: Vec<u32> = seen
            .telemetry
            .iter()
            .filter(|t| t.t >= from && t.t <= to)
            .map(|t| t.law_flags)
            .collect();
        let saturated =
            ticks.iter().filter(|&&f| f & LAW_TORQUE_SATURATED != 0).count() as f64 / ticks.len() as f64;
        eprintln!(
            "stance {stance}: CoM error {:.3} mm RMS, swing height error {:.3} mm RMS, landing {landed:.1} N, {:.2} mm from lift-off, stance slip {:.3} mm, torque-saturated ticks {:.2} %",
            rms * 1e3,
            swing_rms * 1e3,
            landing_offset * 1e3,
            slip * 1e3,
            saturated * 100.0
        );
        assert!(
            saturated < 0.01,
            "stance {stance}: torques saturated on {:.1} % of the ticks",
            saturated * 100.0
        );
        assert!(rms <= 2e-3, "stance {stance}: CoM error {:.3} mm RMS", rms * 1e3);
        assert!(
            swing_rms <= 2e-3,
            "stance {stance}: swing foot {:.3} mm RMS off its height",
            swing_rms * 1e3
        );
        assert!(
            landed > TOUCHDOWN_N,
            "stance {stance}: the landing reached {landed:.1} N"
        );
        assert!(slip < 1e-3, "stance {stance}: slip {:.3} mm", slip * 1e3);
        assert!(
            landing_offset < 1e-2,
            "stance {stance}: the swing foot landed {:.1} mm from where it lifted off",
            landing_offset * 1e3
        );
    }
    // Back on two feet, each carrying a share.
    let last = seen.truth.last().unwrap();
    assert!(
        last.normal_force.iter().all(|&f| f > 100.0),
        "at the end the feet carry {:?} N",
        last.normal_force
    );
}

/// Pushes 20 N for 0.1 s sideways at the chest in the middle of each single support (10 s
/// and 29 s of robot time: the holds run from about 5.5 to 15.5 s and 24 to 34 s).
fn pushed(tag: &str, fy: f64) {
    let push = |at: f64| {
        format!("[[push]]\nlink = \"chest\"\nforce = [0.0, {fy}, 0.0]\nstart_s = {at}\nduration_s = 0.1\n")
    };
    let (observed, t0) = stood_through_the_plan(tag, &[], PLANT, &[], &(push(10.0) + &push(29.0)));
    let seen = &observed;
    let spans = single_support(seen, t0);
    for at in [10.0, 29.0] {
        assert!(
            spans.single.iter().any(|s| s.1 < at && s.2 > at + 1.0),
            "{tag}: not on one foot through the push at {at} s: {:?}",
            spans.single
        );
    }
    let peak = true_errors(seen)
        .iter()
        .filter(|e| e.t >= 10.0)
        .map(TrueError::horizontal)
        .fold(0.0, f64::max);
    eprintln!("{tag}: peak true CoM error after the pushes {:.2} mm", peak * 1e3);
}

#[test]
fn a_20_newton_push_to_the_left_in_single_support_is_survived() {
    pushed("one-foot-push-left", 20.0);
}

#[test]
fn a_20_newton_push_to_the_right_in_single_support_is_survived() {
    pushed("one-foot-push-right", -20.0);
}
