//! Balance at the real robot's rate: the plant with the iCub's timing and sensors
//! (`config/plant-icub.toml`: states every 10 ms while the physics steps every 0.5 ms, a
//! torque command taking effect 5 ms after it was sent, a 2 ms torque lag, F/T offsets of
//! up to 5 N and 0.5 N·m, noise on the encoders, velocities, F/T and IMU), the controller at
//! 100 Hz told of the delay (`config/controller-icub.toml`:
//! `loop.expected_command_delay_s = 0.005`), plant and controller as processes in lockstep. Every figure is from the simulator's ground truth.
//!
//! Floors (issue "Balance at the real robot's rate"): the seed's sway ≤ 0.3 mm RMS and
//! ≤ 1 mm max true CoM error, the F/T offsets found before take-over; ±60 N lateral chest
//! pushes of 0.1 s survived with both feet down and slip < 1 mm, ±80 N survived balancing
//! to the end (here 4 phases × 2 directions each; `scripts/envelope` runs all 8).
//! The one-foot plan at this rate is in `tests/one_foot.rs`. What the prediction of the
//! state over the delay buys is measured here too: without it the sway's error is larger.

use wbc_e2e::*;
use wbc_ipc::ControllerState;

/// The shipped configurations at the iCub's rate: the controller's loop at 100 Hz, told
/// of its command delay, and the plant with the iCub's timing and sensors.
const ICUB_CONTROLLER: &str = "config/controller-icub.toml";
const ICUB_PLANT: &str = "config/plant-icub.toml";

/// The seed's sway at 100 Hz; returns the true lateral CoM error (RMS, max) after the ramp
/// and the largest slip, with the floors every run shares asserted (balanced to the end,
/// upright with both feet down).
fn sway(tag: &str, replace: &[(&str, &str)]) -> (f64, f64, f64) {
    let run = Run::new(tag).with_controller_config_from(ICUB_CONTROLLER, replace);
    let cfg = run.plant_config_from(ICUB_PLANT, &[], "");
    let (w, ctrl_status) = run.to_the_end(&cfg, 21.0);
    assert!(
        ctrl_status.is_some_and(|s| s.success()),
        "controller: {ctrl_status:?}\n{}",
        run.log("controller.log")
    );
    let seen = &w.seen;
    let t0 = balancing_start(seen);
    assert!(
        seen.telemetry
            .iter()
            .filter(|t| t.t > t0 + 1.5)
            .all(|t| t.state == ControllerState::Balancing as u32),
        "{tag}: the controller stopped balancing"
    );
    check_stays_up(seen, t0);
    let (rms, max, n) = true_tracking(seen, t0 + 1.0, t0 + 20.0);
    // 100 states a second.
    assert!(n > 1_800, "{tag}: only {n} samples with ground truth");
    (rms, max, max_slip(seen, t0))
}

/// The six numbers after `label` in `line`, e.g. `force [4.09, -3.03, 5.07] N, torque [...]`.
fn offsets_after(line: &str, label: &str) -> [f64; 6] {
    let rest = &line[line
        .find(label)
        .unwrap_or_else(|| panic!("no `{label}` in {line}"))
        + label.len()..];
    let numbers: Vec<f64> = rest
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .filter(|t| !t.is_empty() && t.chars().any(|c| c.is_ascii_digit()))
        .take(6)
        .map(|t| t.parse().unwrap())
        .collect();
    numbers.try_into().unwrap()
}

#[test]
fn the_seed_sway_is_tracked_at_the_icubs_rate_and_delay() {
    let (rms, max, slip) = sway("icub-seed", &[]);
    // The F/T offsets the plant gives its raw sensors, found by the checks and taken off.
    let log = std::fs::read_to_string(repo().join("target/e2e/icub-seed/controller.log")).unwrap();
    let line = log
        .lines()
        .find(|l| l.contains("F/T offsets taken off"))
        .expect("the controller reports the F/T offsets it found");
    let plant = wbc_plant::LoadedConfig::from_file(repo().join(ICUB_PLANT))
        .unwrap()
        .config;
    for (foot, label) in [("l_foot_ft", "left foot"), ("r_foot_ft", "right foot")] {
        let found = offsets_after(line, label);
        let given = plant.sensors.ft_offset[foot];
        for c in 0..6 {
            let tol = if c < 3 { 0.2 } else { 0.01 };
            assert!(
                (found[c] - given[c]).abs() < tol,
                "{foot}[{c}]: found {} for {}\n{line}",
                found[c],
                given[c]
            );
        }
    }
    eprintln!(
        "seed at 100 Hz, 5 ms delay, iCub sensors: true CoM lateral error {:.3} mm RMS, {:.3} mm max, slip {:.4} mm",
        rms * 1e3,
        max * 1e3,
        slip * 1e3
    );
    assert!(rms <= 0.3e-3, "true CoM RMS error {:.3} mm", rms * 1e3);
    assert!(max <= 1.0e-3, "true CoM max error {:.3} mm", max * 1e3);
    assert!(slip < 1e-3, "a foot slid {:.3} mm", slip * 1e3);
}

/// The prediction over the command delay and half a period, against none: the same run
/// with `expected_command_delay_s = 0` lags the reference (measured 0.57 mm RMS against
/// 0.15 mm).
#[test]
fn predicting_the_state_over_the_delay_halves_the_sway_error() {
    let (with, _, _) = sway("icub-seed-predicted", &[]);
    let (without, _, _) = sway(
        "icub-seed-unpredicted",
        &[("expected_command_delay_s", "expected_command_delay_s = 0.0")],
    );
    eprintln!(
        "seed at 100 Hz: {:.3} mm RMS with the prediction, {:.3} mm without",
        with * 1e3,
        without * 1e3
    );
    assert!(with < 0.5 * without, "{with} against {without}");
}

/// What a set of pushes must show.
#[derive(Clone, Copy, PartialEq)]
enum Floor {
    /// Survived with the controller balancing to the end, both feet loaded (≥ 1 N) and
    /// slip < 1 mm.
    BothFeetDown,
    /// Survived with the controller balancing to the end (a foot may lift or slip).
    Balances,
}

/// Lateral chest pushes of `force` newtons for 0.1 s at the given phases of the sway (k/8
/// of its period from t = 10 s), both ways, against `floor`. All cases run, then a table,
/// then the verdict.
fn lateral_pushes(force: f64, phases: &[u32], floor: Floor) {
    lateral_pushes_at(100, force, phases, floor, &[-1.0, 1.0]);
}

/// [`lateral_pushes`] with the robot's states at `rate_hz` (the iCub's delay, lag, offsets
/// and noise kept), pushing each way of `signs` (+1 towards the robot's left).
fn lateral_pushes_at(rate_hz: u32, force: f64, phases: &[u32], floor: Floor, signs: &[f64]) {
    let period = 1.0 / 0.15;
    let rate = format!("rate_hz = {rate_hz}.0");
    let publish = format!("publish_period_s = {}", 1.0 / f64::from(rate_hz));
    let mut rows = Vec::new();
    let mut failures = Vec::new();
    for &k in phases {
        for fy in signs.iter().map(|s| s * force) {
            let at = 10.0 + period * f64::from(k) / 8.0;
            let tag = format!(
                "icub-push-{rate_hz}-{force}-{}-{k}",
                if fy > 0.0 { "left" } else { "right" }
            );
            let run =
                Run::new(&tag).with_controller_config_from(ICUB_CONTROLLER, &[("rate_hz", rate.as_str())]);
            let cfg = run.plant_config_from(
                ICUB_PLANT,
                &[("publish_period_s", publish.as_str())],
                &format!("[[push]]\nlink = \"chest\"\nforce = [0.0, {fy}, 0.0]\nstart_s = {at}\nduration_s = 0.1\n"),
            );
            let (w, _) = run.to_the_end(&cfg, at + 3.0);
            let seen = &w.seen;
            let t0 = balancing_start(seen);
            let balancing = seen
                .telemetry
                .iter()
                .filter(|t| t.t > t0 + 1.5)
                .all(|t| t.state == ControllerState::Balancing as u32);
            let fell = seen.truth.iter().any(|g| g.fell != 0);
            let min_force = seen
                .truth
                .iter()
                .filter(|g| g.t >= t0)
                .map(|g| g.min_normal_force)
                .fold(f64::INFINITY, f64::min);
            let slip = max_slip(seen, t0);
            let row = format!(
                "{fy:+.0} N at phase {k} ({at:.2} s): balancing {balancing}, fell {fell}, min f_z {min_force:.1} N, slip {:.3} mm",
                slip * 1e3
            );
            let feet_ok = min_force >= 1.0 && slip < 1e-3;
            let ok = match floor {
                Floor::BothFeetDown => balancing && !fell && feet_ok,
                Floor::Balances => balancing && !fell,
            };
            if !ok {
                failures.push(row.clone());
            }
            rows.push(row);
        }
    }
    eprintln!("{}", rows.join("\n"));
    assert!(failures.is_empty(), "failed:\n{}", failures.join("\n"));
}

#[test]
fn lateral_pushes_of_60_newtons_are_survived_on_both_feet_at_the_icubs_rate() {
    lateral_pushes(60.0, &[1, 3, 5, 7], Floor::BothFeetDown);
}

/// ±80 N, balanced to the end. −80 N at phase 2 unloads the left foot below
/// `release_force`: the plan releases it and lowers it back (docs/control-law.md, *A foot
/// that unloads on its own*); before, its ankle spun past `safety.max_joint_velocity`.
#[test]
fn lateral_pushes_of_80_newtons_are_balanced_to_the_end_at_the_icubs_rate() {
    lateral_pushes(80.0, &[0, 2, 4, 6], Floor::Balances);
}

/// At 500 Hz, −80 N at phase 2 rocks the left foot onto its outer edge; the plan releases
/// it, and it slaps back flat: its ankle roll at 10 rad/s for about 2 ms. That spike went
/// safe on `safety.max_joint_velocity` until the speed rule waited `max_joint_velocity_s`
/// (README, *A foot that unloads on its own*).
#[test]
fn at_500_hz_a_foot_slapping_back_flat_is_no_runaway() {
    lateral_pushes_at(500, 80.0, &[2], Floor::Balances, &[-1.0]);
}

/// The keys whose lines differ between two configuration files of the same lines
/// (comments aside).
fn differing_keys(a: &str, b: &str) -> Vec<String> {
    let read = |f: &str| std::fs::read_to_string(repo().join(f)).unwrap();
    let code = |text: &str| -> Vec<String> {
        text.lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| l.split('#').next().unwrap().trim_end().to_string())
            .collect()
    };
    let (a_lines, b_lines) = (code(&read(a)), code(&read(b)));
    assert_eq!(a_lines.len(), b_lines.len(), "{a} and {b} have different lines");
    a_lines
        .iter()
        .zip(&b_lines)
        .filter(|(x, y)| x != y)
        .map(|(_, y)| y.split('=').next().unwrap().trim().to_string())
        .collect()
}

/// `config/controller-icub.toml` is `config/controller.toml` with `[loop]` at the robot's
/// rate, the momentum filter for its raw sensors and the torso's posture weight of 1,
/// nothing else changed (the header comment aside): the two files cannot drift apart.
/// Likewise `config/walk-icub.toml` and `config/walk.toml`, with backward steps shorter and
/// standing's gyroscope filter.
#[test]
fn the_icub_configurations_differ_from_the_shipped_ones_only_where_they_say() {
    let rate = [
        "momentum_filter_time_constant_s",
        "rate_hz",
        "mode",
        "expected_command_delay_s",
    ];
    // And the torso's posture weight: controller.toml's 3 (what holds the ±100 N lateral
    // pushes at 1 kHz) made backward 60 N pushes slip at 100 Hz.
    let icub = ["posture_weights", rate[0], rate[1], rate[2], rate[3]];
    assert_eq!(differing_keys("config/controller.toml", ICUB_CONTROLLER), icub);
    // And the late foot's search: its DCM reference stands still at once (the 100 Hz
    // backward walk's searches are long; diverging for 0.05 s it slipped 4.9 mm). And the
    // gyroscope filter of standing, 0.02 s: walk.toml's 0.005 s is half a tick at 100 Hz,
    // and was not measured there.
    let walk = [
        "gyro_filter_time_constant_s",
        rate[0],
        "search_diverge_s",
        "backward",
        rate[1],
        rate[2],
        rate[3],
    ];
    assert_eq!(differing_keys("config/walk.toml", "config/walk-icub.toml"), walk);
    // And config/walk-fast.toml: walk.toml at 0.20 m/s, with the gains that pace needs
    // (its header says why each; its gyroscope filter's line, why 0.01 s and not 0.005).
    let fast = [
        "torque_rate_limit",
        "angular_momentum_damping",
        "base_orientation_stiffness",
        "posture_stiffness",
        "posture_damping",
        "gyro_filter_time_constant_s",
        "position_stiffness",
        "position_damping",
        "orientation_stiffness",
        "orientation_damping",
        "touchdown_depth",
        "unload_s",
        "reload_s",
        "forward",
        "backward",
        "single_support_s",
        "double_support_s",
    ];
    assert_eq!(differing_keys("config/walk.toml", "config/walk-fast.toml"), fast);
}
