//! Walking (config/walk.toml) in lockstep, plant and controller as processes: a goal 1 m
//! ahead, and a quarter turn each way, each the configured plan's one command. Positions,
//! headings, slip and falls are the simulator's ground truth; touch-downs, the DCM's
//! tracking and torque saturation the controller's telemetry.
//!
//! Floors asserted (issue "Walking"): the robot never falls or goes safe and stands at the
//! end on both feet; every planned footstep lands, confirmed by force (the plan's
//! touch-down events: a touch-down is only ever confirmed by the foot's F/T force); the
//! DCM within 1 cm RMS of its reference while walking; no sole slipping 2 mm while it
//! stands; torques saturated on fewer than 1 % of the ticks; forward, the final base
//! position within 5 cm and heading within 3° of the goal; turning, within 3° of the
//! quarter turn and at most 15° a step. The speed floor (0.20 m/s) with
//! config/walk-fast.toml, 2 m forward; walk.toml walks at 0.07 m/s (README, "Walking").

use wbc_e2e::*;
use wbc_ipc::{ControllerState, LAW_TORQUE_SATURATED, PLAN_EVENT_TOUCHDOWN};

const WALK: &str = "config/walk.toml";
const PLANT: &str = "config/plant.toml";
/// The iCub's rate: states every 10 ms, commands 5 ms late, raw sensors.
const WALK_ICUB: &str = "config/walk-icub.toml";
const WALK_FAST: &str = "config/walk-fast.toml";
const PLANT_ICUB: &str = "config/plant-icub.toml";

/// Yaw of a quaternion (x, y, z, w), rad.
fn yaw(q: &[f64; 4]) -> f64 {
    let [x, y, z, w] = *q;
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// The true base's displacement from `a` to `b`, forward and left in the robot's heading at
/// `a`: the normal of the line from the right sole to the left one (the iCub's root link
/// faces backwards, so the base's own yaw would not do).
fn moved_between(a: &TruthSample, b: &TruthSample) -> [f64; 2] {
    let h = (-(a.soles[0] - a.soles[2])).atan2(a.soles[1] - a.soles[3]);
    let (c, s) = (h.cos(), h.sin());
    let (dx, dy) = (
        b.base_position[0] - a.base_position[0],
        b.base_position[1] - a.base_position[1],
    );
    [c * dx + s * dy, -s * dx + c * dy]
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

struct Walk {
    /// Base displacement from take-over to the end in the base's heading at take-over
    /// (forward, left; m) and the heading's change, rad.
    moved: [f64; 2],
    turned: f64,
    touchdowns: usize,
    /// Footsteps the plan had when the walk started.
    planned: usize,
    /// From the first lift-off to the last touch-down, s.
    walking_s: f64,
    dcm_rms: f64,
    /// Largest horizontal travel of a sole over a stretch on the ground, m.
    slip: f64,
    /// Largest heading change from one touch-down to the next, rad.
    largest_turn_per_step: f64,
    saturated: f64,
}

/// The walk plan's goal replaced by `goal` (`[x, y, yaw]`), run for `duration` s of
/// simulated time, with the floors every walk shares asserted.
fn walked(tag: &str, goal: &str, duration: f64) -> Walk {
    walked_with(tag, goal, duration, WALK, PLANT)
}

/// [`walked`] with these controller and plant configurations.
fn walked_with(tag: &str, goal: &str, duration: f64, controller: &str, plant: &str) -> Walk {
    let run = Run::new(tag).with_controller_config_from(controller, &[("goal", &format!("goal = {goal}"))]);
    let cfg = run.plant_config_from(plant, &[], "");
    let (w, status) = run.to_the_end(&cfg, duration);
    assert!(
        status.is_some_and(|s| s.success()),
        "{tag}: the plant failed: {status:?}"
    );
    let seen = w.seen;
    let t0 = balancing_start(&seen);
    let after: Vec<&TeleSample> = seen.telemetry.iter().filter(|t| t.t >= t0).collect();
    assert!(
        after
            .iter()
            .skip_while(|t| t.state != ControllerState::Balancing as u32)
            .all(|t| t.state == ControllerState::Balancing as u32),
        "{tag}: the controller stopped balancing\n{}",
        run.log("controller.log")
    );
    assert!(seen.truth.iter().all(|g| g.fell == 0), "{tag}: the robot fell");

    // The walk: from the first tick with footsteps to land to the last.
    let walking: Vec<&&TeleSample> = after.iter().filter(|t| t.footstep_count > 0).collect();
    assert!(!walking.is_empty(), "{tag}: the robot never walked");
    let (w0, w1) = (walking[0].t, walking.last().unwrap().t);
    let planned = walking[0].footstep_count as usize;
    let touchdown_times: Vec<f64> = after
        .iter()
        .filter(|t| t.plan_events & PLAN_EVENT_TOUCHDOWN != 0)
        .map(|t| t.t)
        .collect();
    let dcm_sq: Vec<f64> = walking
        .iter()
        .map(|t| (t.dcm[0] - t.dcm_ref[0]).powi(2) + (t.dcm[1] - t.dcm_ref[1]).powi(2))
        .collect();
    let dcm_rms = (dcm_sq.iter().sum::<f64>() / dcm_sq.len() as f64).sqrt();
    let saturated = after
        .iter()
        .filter(|t| t.law_flags & LAW_TORQUE_SATURATED != 0)
        .count() as f64
        / after.len() as f64;

    // Stands at the end: no footstep left, both feet loaded.
    let last = seen.truth.last().unwrap();
    assert_eq!(
        after.last().unwrap().footstep_count,
        0,
        "{tag}: still walking at the end"
    );
    assert!(
        last.normal_force.iter().all(|&f| f > 50.0),
        "{tag}: not on both feet at the end: {:?} N",
        last.normal_force
    );

    // Ground truth: the base's displacement in the robot's heading at take-over.
    let g0 = seen.truth.iter().find(|g| g.t >= t0).unwrap();
    let moved = moved_between(g0, last);
    let turned = wrap(yaw(&last.base_orientation_xyzw) - yaw(&g0.base_orientation_xyzw));

    // Slip: each sole's horizontal travel while on the ground, from 50 ms after it lands
    // (an impact's settling) to its lift-off.
    let mut slip = 0.0f64;
    for foot in 0..2 {
        let mut stretch: Option<(f64, Option<[f64; 2]>)> = None;
        for g in seen.truth.iter().filter(|g| g.t >= t0) {
            if g.contacts[foot] == 0 {
                stretch = None;
                continue;
            }
            let xy = [g.soles[2 * foot], g.soles[2 * foot + 1]];
            let (landed, reference) = stretch.get_or_insert((g.t, None));
            if g.t - *landed < 0.05 {
                continue;
            }
            let r = *reference.get_or_insert(xy);
            slip = slip.max((xy[0] - r[0]).hypot(xy[1] - r[1]));
        }
    }
    // Per step, the turn of each landed footstep from the one before it (the stance foot
    // it was placed beside): the footstep is the plan's, taken at the tick before its
    // touch-down; the final heading above is the ground truth's check that they landed.
    let mut largest_turn_per_step = 0.0f64;
    let mut prev_yaw = 0.0;
    for pair in after.windows(2) {
        if pair[1].plan_events & PLAN_EVENT_TOUCHDOWN != 0 && pair[0].footstep_count > 0 {
            let landed = pair[0].next_footstep[2];
            largest_turn_per_step = largest_turn_per_step.max(wrap(landed - prev_yaw).abs());
            prev_yaw = landed;
        }
    }
    let walking_s = touchdown_times.last().copied().unwrap_or(w1)
        - after
            .iter()
            .find(|t| wbc_ipc::phase_is_swinging(t.phase))
            .map_or(w0, |t| t.t);
    let walk = Walk {
        moved,
        turned,
        touchdowns: touchdown_times.len(),
        planned,
        walking_s,
        dcm_rms,
        slip,
        largest_turn_per_step,
        saturated,
    };
    eprintln!(
        "{tag}: moved {:.4} m forward, {:.4} m left, turned {:.2}°; {} touch-downs of {} footsteps; \
         walking {:.2} s ({:.3} m/s); DCM error {:.2} mm RMS; slip {:.2} mm; {:.1}° largest turn a step; \
         torque saturated {:.2} % of ticks",
        walk.moved[0],
        walk.moved[1],
        walk.turned.to_degrees(),
        walk.touchdowns,
        walk.planned,
        walk.walking_s,
        walk.moved[0].hypot(walk.moved[1]) / walk.walking_s,
        walk.dcm_rms * 1e3,
        walk.slip * 1e3,
        walk.largest_turn_per_step.to_degrees(),
        walk.saturated * 100.0
    );
    assert_eq!(
        walk.touchdowns, walk.planned,
        "{tag}: every footstep lands, confirmed by force"
    );
    assert!(walk.dcm_rms <= 0.01, "{tag}: DCM error {} m RMS", walk.dcm_rms);
    assert!(
        walk.slip < 0.002,
        "{tag}: a sole slipped {} m on the ground",
        walk.slip
    );
    assert!(
        walk.saturated < 0.01,
        "{tag}: torques saturated on {} % of ticks",
        walk.saturated * 100.0
    );
    walk
}

/// The base within 5 cm and 3° of the goal `metres` ahead.
fn assert_ahead(w: &Walk, metres: f64) {
    assert!(
        (w.moved[0] - metres).abs() < 0.05 && w.moved[1].abs() < 0.05,
        "base moved {:?}",
        w.moved
    );
    assert!(
        w.turned.abs() < 3f64.to_radians(),
        "turned {}°",
        w.turned.to_degrees()
    );
}

#[test]
fn the_robot_walks_a_metre_forward_and_stands() {
    assert_ahead(&walked("walk-forward", "[1.0, 0.0, 0.0]", 26.0), 1.0);
}

/// The same metre at the iCub's rate (config/plant-icub.toml: states every 10 ms, the
/// command 5 ms late, F/T offsets and sensor noise), with config/walk-icub.toml.
#[test]
fn at_the_icubs_rate_the_robot_walks_a_metre_forward_and_stands() {
    let w = walked_with(
        "walk-forward-100hz",
        "[1.0, 0.0, 0.0]",
        26.0,
        WALK_ICUB,
        PLANT_ICUB,
    );
    assert_ahead(&w, 1.0);
}

/// 2 m forward with config/walk-fast.toml: the floor of 0.20 m/s from the first
/// lift-off to the last touch-down (0.15 m steps, 0.67 s each), within 5 cm and 3° of the
/// goal, with every floor the walks share (above).
#[test]
fn walking_fast_the_robot_covers_two_metres_at_a_fifth_of_a_metre_a_second() {
    let w = walked_with("walk-fast", "[2.0, 0.0, 0.0]", 22.0, WALK_FAST, PLANT);
    assert_ahead(&w, 2.0);
    let speed = w.moved[0].hypot(w.moved[1]) / w.walking_s;
    assert!(speed >= 0.20, "{speed} m/s");
}

#[test]
fn the_robot_turns_a_quarter_each_way_on_the_spot() {
    for (tag, sign) in [("walk-turn-left", 1.0), ("walk-turn-right", -1.0)] {
        let quarter = sign * std::f64::consts::FRAC_PI_2;
        let w = walked(tag, &format!("[0.0, 0.0, {quarter}]"), 20.0);
        assert!(
            w.largest_turn_per_step <= 15.01f64.to_radians(),
            "{tag}: {}° in one step",
            w.largest_turn_per_step.to_degrees()
        );
        assert!(w.moved[0].hypot(w.moved[1]) < 0.05, "{tag}: moved {:?}", w.moved);
        assert!(
            wrap(w.turned - quarter).abs() < 3f64.to_radians(),
            "{tag}: turned {}°",
            w.turned.to_degrees()
        );
    }
}

/// Sends a walk command through `wbc-probe walk` (the binary) to the run's controller.
fn probe_walk(run: &Run, args: &[&str]) {
    let mut all = vec!["walk"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--controller-prefix", run.names.controller()]);
    let out = std::process::Command::new(bin("wbc-probe"))
        .args(&all)
        .output()
        .expect("wbc-probe runs");
    assert!(
        out.status.success(),
        "wbc-probe {all:?}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The walk with no configured command (the plan's goal put past the run's end), run for
/// `duration` s with each `(at, args)` of `commands` sent through `wbc-probe walk` once the
/// simulated time passes `at`; asserts the plant ran to its end, every command went out,
/// the controller balanced throughout and the robot never fell. Returns what was seen,
/// the times the commands went out, and the controller's log.
fn commanded_at_run_time(
    tag: &str,
    duration: f64,
    commands: &[(f64, &[&str])],
) -> (Observed, Vec<f64>, String) {
    let run = Run::new(tag).with_controller_config_from(WALK, &[("at_s", "at_s = 1000.0")]);
    let cfg = run.plant_config_from(PLANT, &[], "");
    let mut w = Watcher::new(&run.names);
    let mut plant = run.plant(&cfg, duration);
    let mut ctrl = run.controller("controller.log");
    let mut sent = Vec::new();
    watch(&mut w, &mut plant, std::time::Duration::from_secs(600), |w| {
        if let Some((at, args)) = commands.get(sent.len()) {
            if w.last_sim_time() >= *at {
                probe_walk(&run, args);
                sent.push(w.last_sim_time());
            }
        }
        !ctrl.running()
    });
    let status = plant.wait(std::time::Duration::from_secs(30));
    ctrl.signal(SIGTERM);
    ctrl.wait(std::time::Duration::from_secs(10));
    assert!(
        status.is_some_and(|s| s.success()),
        "{tag}: plant: {status:?}\n{}",
        run.log("plant.log")
    );
    assert_eq!(sent.len(), commands.len(), "{tag}: commands sent at {sent:?}");
    let log = run.log("controller.log");
    let seen = w.seen;
    let t0 = balancing_start(&seen);
    assert!(
        seen.telemetry
            .iter()
            .filter(|t| t.t > t0 + 1.5)
            .all(|t| t.state == ControllerState::Balancing as u32),
        "{tag}: the controller stopped balancing\n{log}"
    );
    assert!(seen.truth.iter().all(|g| g.fell == 0), "{tag}: the robot fell");
    (seen, sent, log)
}

/// Velocity commands at run time through `wbc-probe walk`: forward, then turning on the
/// spot, then a stop. Each is followed within a step (the walk takes a command at its next
/// touch-down) and the stop ends standing on both feet.
#[test]
fn velocity_commands_from_the_probe_are_followed_and_the_stop_stands() {
    const STEP_S: f64 = 1.3; // single + double support of config/walk.toml
                             // No configured command: the plan's goal is put past the run's end.
    let commands: [(f64, &[&str]); 3] = [
        (3.0, &["--velocity", "0.07,0,0"]),
        (10.0, &["--velocity", "0,0,0.15"]),
        (16.0, &["--stop"]),
    ];
    let (seen, sent, log) = commanded_at_run_time("walk-velocity", 24.0, &commands);
    let seen = &seen;
    let truth_at = |t: f64| seen.truth.iter().rfind(|g| g.t <= t).unwrap();
    let forward = |a: &TruthSample, b: &TruthSample| moved_between(a, b)[0];
    // Forward: the first lift-off within a step of the command (the walk's initial double
    // support), then 0.07 m/s (clipped to nothing: 0.077 m/s is the most 0.1 m steps of
    // 1.3 s follow) until the turn is commanded.
    // From the tick that took the command (its footsteps in the telemetry): `sent` is
    // the simulated time when the probe was started, and lock step goes on, at several
    // times real time, while the probe process starts and sends.
    let taken = seen
        .telemetry
        .iter()
        .find(|t| t.t > sent[0] && t.footstep_count > 0)
        .map(|t| t.t)
        .expect("the command was taken");
    let lifted = seen
        .telemetry
        .iter()
        .find(|t| t.t > sent[0] && wbc_ipc::phase_is_swinging(t.phase))
        .map(|t| t.t)
        .expect("a foot lifted");
    eprintln!(
        "taken {:.2} s after the probe started, first lift-off {:.2} s after that",
        taken - sent[0],
        lifted - taken
    );
    assert!(
        lifted - taken <= STEP_S,
        "first lift-off {:.2} s after the command was taken",
        lifted - taken
    );
    let ahead = forward(truth_at(sent[0]), truth_at(sent[1]));
    eprintln!("forward: {ahead:.3} m in {:.1} s", sent[1] - sent[0]);
    assert!(ahead > 0.3, "walked {ahead} m forward");
    // Turning: the heading changes by 5° within two steps of the command (it is taken at
    // the next touch-down), and the robot stops going forward.
    let heading = |t: f64| yaw(&truth_at(t).base_orientation_xyzw);
    let turning = seen
        .truth
        .iter()
        .find(|g| {
            g.t > sent[1] && wrap(yaw(&g.base_orientation_xyzw) - heading(sent[1])).abs() > 5f64.to_radians()
        })
        .map(|g| g.t)
        .expect("the robot turned");
    eprintln!("turning 5° {:.2} s after the command", turning - sent[1]);
    assert!(
        turning - sent[1] <= 2.0 * STEP_S,
        "turned {:.2} s after the command",
        turning - sent[1]
    );
    let turned = wrap(heading(sent[2]) - heading(sent[1]));
    eprintln!("turned {:.1}° in {:.1} s", turned.to_degrees(), sent[2] - sent[1]);
    assert!(turned > 20f64.to_radians(), "turned {}°", turned.to_degrees());
    // The stop: standing on both feet, no footstep left. It is taken at the next touch-down
    // and closes the feet in the steps the turn needs (three, measured), so within four.
    let stood = seen
        .telemetry
        .iter()
        .find(|t| t.t > sent[2] + STEP_S && t.footstep_count == 0)
        .map(|t| t.t)
        .expect("the walk ended");
    eprintln!("standing {:.2} s after the stop", stood - sent[2]);
    assert!(
        stood - sent[2] <= 4.0 * STEP_S,
        "stood {:.2} s after the stop",
        stood - sent[2]
    );
    let last = seen.truth.last().unwrap();
    assert!(
        last.normal_force.iter().all(|&f| f > 50.0),
        "feet {:?} N at the end",
        last.normal_force
    );
    // Every command is in the log: taken or queued for the next touch-down.
    assert!(log.matches("walk: command").count() >= 3, "{log}");
}

/// A goal sent at run time through `wbc-probe walk` (the configured plan has none in the
/// run): walked and stood at, as the configured goal is.
#[test]
fn a_goal_from_the_probe_is_walked_and_stood_at() {
    let (seen, _, log) = commanded_at_run_time("walk-probe-goal", 18.0, &[(3.0, &["--goal", "0.5,0,0"])]);
    let seen = &seen;
    let t0 = balancing_start(seen);
    assert!(log.contains("walk: command taken"), "{log}");
    let (a, z) = (
        seen.truth.iter().find(|g| g.t >= t0).unwrap(),
        seen.truth.last().unwrap(),
    );
    let [ahead, left] = moved_between(a, z);
    eprintln!("probe goal 0.5 m: walked {ahead:.4} m ahead, {left:.4} m left");
    assert!(
        (ahead - 0.5).abs() < 0.05 && left.abs() < 0.05,
        "walked {ahead} m ahead, {left} m left"
    );
    assert_eq!(
        seen.telemetry.last().unwrap().footstep_count,
        0,
        "still walking at the end"
    );
    assert!(
        z.normal_force.iter().all(|&f| f > 50.0),
        "feet {:?} N at the end",
        z.normal_force
    );
}
