//! What another process may send over `{robot}/sim/push:i` cannot fell the robot (issue
//! "Hardening, second round", item 1): lockstep runs of the shipped plant and controller
//! under bursts of push requests sent while they run, standing through the seed's sway and
//! through the whole one-foot plan.
//!
//! Each burst is the attack the hostile pass found, 64 requests of 999 N at once (they
//! made the plant's step diverge, and one alone felled the robot), followed by 64 requests
//! at the `[push_requests]` ceiling, `max_force` for `max_impulse / max_force`, and 64
//! torques about the vertical (the hardest to stand on one foot) at `max_torque` for
//! `max_angular_impulse / max_torque`; of each kind only the first fits its budget, and
//! the two are applied together. Bursts come one window apart, each in the next of eight
//! horizontal directions (the torque alternating up and down), so they land at many
//! phases of the sway and of the plan. The robot must never fall and the controller never
//! leave balancing; every burst must have pushed and twisted (the test is not passed by
//! refusing everything: one request of each kind taken per burst, the rest refused), and
//! no more than one request of each kind was ever applied at once.

use std::time::Duration;
use wbc_e2e::*;
use wbc_ipc::{create_node, push_request, ControllerState, Header, PushRequest};

/// The `[push_requests]` the README documents: config/plant.toml's and the built-in
/// defaults config/plant-icub.toml takes (checked against what the plant loads).
const MAX_FORCE: f64 = 100.0;
const MAX_IMPULSE: f64 = 2.0;
const MAX_TORQUE: f64 = 2.0;
const MAX_ANGULAR_IMPULSE: f64 = 0.2;
const WINDOW_S: f64 = 2.0;

struct Attacked {
    seen: Observed,
    /// Robot times of the bursts, s.
    bursts: Vec<f64>,
    log: String,
}

/// The controller's loop at the iCub's rate, told of its command delay, with the momentum
/// filter for raw sensors (as config/controller-icub.toml; tests/one_foot.rs's).
const ICUB_RATE: &[(&str, &str)] = &[
    ("rate_hz", "rate_hz = 100.0"),
    ("expected_command_delay_s", "expected_command_delay_s = 0.005"),
    (
        "momentum_filter_time_constant_s",
        "momentum_filter_time_constant_s = 0.005",
    ),
];

/// Runs `controller_file` (with `replace`) on the shipped plant file `plant_file` for
/// `duration` s, sending a burst every window (plus the push itself) from `first` s on.
fn attacked(
    tag: &str,
    controller_file: &str,
    replace: &[(&str, &str)],
    plant_file: &str,
    first: f64,
    duration: f64,
) -> Attacked {
    let run = Run::new(tag).with_controller_config_from(controller_file, replace);
    let cfg = run.plant_config_from(plant_file, &[], "");
    let text = std::fs::read_to_string(&cfg).unwrap();
    let l = wbc_plant::LoadedConfig::from_str(&text, &cfg)
        .unwrap()
        .config
        .push_requests;
    assert_eq!(
        [
            l.max_force,
            l.max_impulse,
            l.max_torque,
            l.max_angular_impulse,
            l.window
        ],
        [MAX_FORCE, MAX_IMPULSE, MAX_TORQUE, MAX_ANGULAR_IMPULSE, WINDOW_S],
        "{plant_file}'s [push_requests] are not the documented ones"
    );
    let node = create_node("wbc-e2e-push-requests").unwrap();
    let tx = push_request(&node, &run.names).unwrap().publisher().unwrap();
    let mut w = Watcher::new(&run.names);
    let mut plant = run.plant(&cfg, duration);
    let mut ctrl = run.controller("controller.log");
    let duration_ns = (MAX_IMPULSE / MAX_FORCE * 1e9) as u64;
    let twist_ns = (MAX_ANGULAR_IMPULSE / MAX_TORQUE * 1e9) as u64;
    let (mut next, mut seq, mut bursts) = (first, 0u64, Vec::new());
    let mut sent_at = f64::NEG_INFINITY;
    // The burst being sent: the plant keeps 16 requests queued and drains them every
    // tick, so a burst goes out 4 at a time, once per tick the test sees.
    let mut queue: std::collections::VecDeque<([f64; 3], [f64; 3], u64)> = Default::default();
    watch(&mut w, &mut plant, Duration::from_secs(600), |w| {
        if !ctrl.running() {
            return true;
        }
        let t = w.last_sim_time();
        // The next burst a window after the last push was seen applied: the request taken
        // is the first of the burst's second half to arrive, a few ticks after the burst.
        if let Some(g) = w
            .seen
            .truth
            .last()
            .filter(|g| g.push_force > 0.0 || g.push_torque > 0.0)
        {
            next = next.max(g.t + WINDOW_S + 0.5);
        }
        if queue.is_empty() && t >= next && next < duration - 2.0 {
            let angle = bursts.len() as f64 * std::f64::consts::FRAC_PI_4;
            let dir = [angle.cos(), angle.sin(), 0.0];
            for force in [999.0, MAX_FORCE] {
                queue.extend(std::iter::repeat_n(
                    (dir.map(|x| x * force), [0.0; 3], duration_ns),
                    64,
                ));
            }
            let up = if bursts.len() % 2 == 0 { 1.0 } else { -1.0 };
            queue.extend(std::iter::repeat_n(
                ([0.0; 3], [0.0, 0.0, up * MAX_TORQUE], twist_ns),
                64,
            ));
            bursts.push(t);
            next = t + WINDOW_S;
        }
        // Paced by the robot's ticks, not the wall clock: however slowly the lock step
        // goes, the queue never holds more than two ticks' worth.
        if t <= sent_at {
            return false;
        }
        sent_at = t;
        for (force, torque, ns) in queue.drain(..queue.len().min(4)) {
            let mut p = PushRequest::new("chest", force, torque, ns, 0).unwrap();
            seq += 1;
            p.header = Header::now(seq, 0);
            tx.publish(&p).unwrap();
        }
        false
    });
    assert!(
        ctrl.running(),
        "the controller exited:\n{}",
        run.log("controller.log")
    );
    let status = plant.wait(Duration::from_secs(30));
    ctrl.signal(wbc_e2e::SIGTERM);
    ctrl.wait(Duration::from_secs(10));
    assert!(
        status.is_some_and(|s| s.success()),
        "plant: {status:?}\n{}",
        run.log("plant.log")
    );
    Attacked {
        seen: w.seen,
        bursts,
        log: run.log("plant.log"),
    }
}

fn check(tag: &str, a: &Attacked, expected_bursts: usize) {
    assert!(
        a.bursts.len() >= expected_bursts,
        "{tag}: only {} bursts sent: {:?}",
        a.bursts.len(),
        a.bursts
    );
    let t0 = balancing_start(&a.seen);
    for t in &a.seen.truth {
        assert_eq!(t.fell, 0, "{tag}: the robot fell at t = {:.3} s", t.t);
        assert!(
            t.push_force <= MAX_FORCE * (1.0 + 1e-9) && t.push_torque <= MAX_TORQUE * (1.0 + 1e-9),
            "{tag}: {:.1} N and {:.1} N·m applied at once at t = {:.3} s",
            t.push_force,
            t.push_torque,
            t.t
        );
    }
    let safe: Vec<f64> = a
        .seen
        .telemetry
        .iter()
        .filter(|s| {
            s.t > t0
                && s.state != ControllerState::Balancing as u32
                && s.state != ControllerState::Blending as u32
        })
        .map(|s| s.t)
        .collect();
    assert!(
        safe.is_empty(),
        "{tag}: the controller left balancing at {:?}…",
        &safe[..safe.len().min(3)]
    );
    // What the plant took, from its log (the ground truth is sampled by this process,
    // which may miss a 20 ms push on a loaded machine; a fall or a safe controller stays
    // visible in every later sample, so nothing above can be missed that way).
    let taken: Vec<&str> = a.log.lines().filter(|l| l.contains("push on `chest`")).collect();
    let forces = taken
        .iter()
        .filter(|l| l.contains("torque [0.0, 0.0, 0.0]"))
        .count();
    let torques = taken
        .iter()
        .filter(|l| l.contains("force [0.0, 0.0, 0.0]"))
        .count();
    assert!(
        forces == a.bursts.len() && torques == a.bursts.len(),
        "{tag}: {forces} pushes and {torques} twists taken over {} bursts:\n{}",
        a.bursts.len(),
        taken.join("\n")
    );
    assert!(
        a.seen.truth.iter().any(|t| t.push_force > 0.5 * MAX_FORCE),
        "{tag}: no push seen in the ground truth"
    );
    // 190 of each burst's 192 are refused (a request the plant's 16-deep queue dropped
    // would be neither taken nor refused: the pacing keeps that from happening).
    let refused = a.log.matches("push request refused").count();
    assert!(
        refused == a.bursts.len() * 190,
        "{tag}: {refused} requests refused over {} bursts",
        a.bursts.len()
    );
    let peak = a
        .seen
        .telemetry
        .iter()
        .filter(|s| s.t >= a.bursts[0])
        .map(|s| s.error)
        .fold(0.0, f64::max);
    eprintln!(
        "{tag}: {} bursts, {forces} pushes and {torques} twists taken, {refused} requests refused, never fell, never safe; peak CoM error (controller's estimate) {:.1} mm",
        a.bursts.len(),
        peak * 1e3
    );
}

#[test]
fn push_requests_cannot_fell_the_robot_standing() {
    // 8 bursts, one per direction, from 8 s (well after the take-over) through the sway.
    let a = attacked(
        "push-requests-standing",
        "config/controller.toml",
        &[],
        "config/plant.toml",
        8.0,
        33.0,
    );
    check("standing", &a, 8);
}

#[test]
fn push_requests_cannot_fell_the_robot_on_the_one_foot_plan() {
    // From the take-over's end through both stances and the returns to two feet.
    let a = attacked(
        "push-requests-one-foot",
        "config/one-foot.toml",
        &[],
        "config/plant.toml",
        2.5,
        42.0,
    );
    // About 3 s a burst (a window after its push was seen applied, and the sending): 14
    // fit, the last within tenths of a second of the cut (`duration − 2`), which depends
    // on how many ticks the test sees (a CI run saw 13); 13 are counted on.
    check("one-foot plan", &a, 13);
}

/// The same at the iCub's rate: its 100 Hz state, 5 ms command delay and raw sensors
/// (config/plant-icub.toml, which takes the built-in `[push_requests]`), standing on
/// config/controller-icub.toml.
#[test]
fn push_requests_cannot_fell_the_robot_standing_at_100_hz() {
    let a = attacked(
        "push-requests-standing-100hz",
        "config/controller-icub.toml",
        &[],
        "config/plant-icub.toml",
        8.0,
        33.0,
    );
    check("standing at 100 Hz", &a, 8);
}

/// ... and through the one-foot plan at that rate.
#[test]
fn push_requests_cannot_fell_the_robot_on_the_one_foot_plan_at_100_hz() {
    let a = attacked(
        "push-requests-one-foot-100hz",
        "config/one-foot.toml",
        ICUB_RATE,
        "config/plant-icub.toml",
        2.5,
        42.0,
    );
    // A burst takes 48 ticks to send, half a second at this rate, and the next waits a
    // window after its push was seen applied: about 3.1 s a burst, 12 in the plan. A 13th
    // starts within a few tenths of a second of the cut (`duration − 2`), depending on how
    // many of the quick 100 Hz ticks the test sees, so it is not counted on.
    check("one-foot plan at 100 Hz", &a, 12);
}
