//! The push and sway envelope in CI: a representative subset of `scripts/envelope`'s grid,
//! plant and controller as processes in lockstep, every figure from the simulator's ground
//! truth.
//!
//! The floors (issue "Balance that holds"): chest pushes of 0.1 s during the reference sway
//! (2 cm at 0.15 Hz), at phases k/8 of one sway period from t = 10 s:
//!
//! * ±60 N lateral at all 8 phases: survived with the controller balancing to the end,
//!   both feet in contact (each true normal force ≥ 1 N throughout), slip < 1 mm, the true
//!   CoM error back under 2 mm within 2 s of the push;
//! * ±80 N lateral (phases 0, 2, 4, 6 here; all 8 in `scripts/envelope`): survived with the
//!   controller balancing to the end;
//! * ±40 N forward and backward (phases 1, 3, 5, 7 here): likewise;
//! * ±100 N lateral (issue "Push recovery beyond standing"; phases 0, 6, 7 leftwards and
//!   2, 3, 4 rightwards here, the four that went safe before the capture release among
//!   them): balancing to the end, a foot released if need be, the true CoM error under
//!   2 cm 2 s after the push;
//! * a 5 cm sway at 0.5 Hz for 20 s: stands, balancing to the end, slip < 1 mm, true CoM
//!   error ≤ 1.5 mm RMS.
//!
//! Each test runs its cases one after the other and reports them all in a table before it
//! asserts, so that one failure shows the whole picture.
//!
//! Every floor above holds and is asserted. What made the outward cases hold: the QP's
//! 30 N normal-force floor (with 5 N the light foot slipped 4.5–4.9 mm under 60 N) and a
//! small angular weight ρ = 0.001 when `Ḣ*` is infeasible (with 0.1, ±80 N went safe at 3 of
//! 16 phases); docs/control-law.md explains both.

use wbc_e2e::*;
use wbc_ipc::ControllerState;

/// The sway's period, s (config/controller.toml: 0.15 Hz).
const PERIOD: f64 = 1.0 / 0.15;
const FIRST_PUSH: f64 = 10.0;
const PUSH_S: f64 = 0.1;
/// Robot time each run goes on after its push ends, s: the recovery is checked over the
/// last half second.
const AFTER: f64 = 2.5;

/// What a pushed run did, from the ground truth.
#[derive(Debug)]
struct Result {
    case: String,
    fell: bool,
    /// First time after the take-over the controller was neither blending nor balancing.
    left_balancing_at: Option<f64>,
    min_normal_force: [f64; 2],
    slip: f64,
    peak_error: f64,
    /// Largest true horizontal CoM error from 2 s after the push to the end.
    error_after_2s: f64,
    /// Largest distance between the controller's CoM estimate and the truth.
    estimate_error: f64,
    /// When the telemetry first said a push-recovery step was decided.
    recovery_step_at: Option<f64>,
}

impl Result {
    fn balanced(&self) -> bool {
        !self.fell && self.left_balancing_at.is_none()
    }

    fn both_feet_down(&self) -> bool {
        self.min_normal_force.iter().all(|&f| f >= 1.0)
    }

    fn row(&self) -> String {
        format!(
            "{:<22} fell {:<5} safe at {:<8} min f_z {:>6.1} / {:>6.1} N  slip {:>6.3} mm  peak {:>5.1} mm  \
             2 s later {:>5.2} mm  estimate off {:>5.2} mm",
            self.case,
            self.fell,
            self.left_balancing_at.map_or("-".into(), |t| format!("{t:.3}")),
            self.min_normal_force[0],
            self.min_normal_force[1],
            self.slip * 1e3,
            self.peak_error * 1e3,
            self.error_after_2s * 1e3,
            self.estimate_error * 1e3,
        )
    }
}

/// Push time of phase `k` of 8.
fn phase_time(k: u32) -> f64 {
    FIRST_PUSH + PERIOD * f64::from(k) / 8.0
}

fn pushed_run(tag: &str, force: [f64; 2], k: u32) -> Result {
    pushed_run_with(Run::new(tag), tag, force, k)
}

/// [`pushed_run`] of `run` (another controller configuration).
fn pushed_run_with(run: Run, tag: &str, force: [f64; 2], k: u32) -> Result {
    let at = phase_time(k);
    let cfg = run.plant_config(&format!(
        "[[push]]\nlink = \"chest\"\nforce = [{}, {}, 0.0]\nstart_s = {at}\nduration_s = {PUSH_S}\n",
        force[0], force[1]
    ));
    let (w, _) = run.to_the_end(&cfg, at + PUSH_S + AFTER);
    let seen = &w.seen;
    let t0 = balancing_start(seen);
    let balancing = seen
        .telemetry
        .iter()
        .find(|t| t.state == ControllerState::Balancing as u32)
        .map_or(f64::INFINITY, |t| t.t);
    let left_balancing_at = seen
        .telemetry
        .iter()
        .find(|t| t.t > balancing && t.state != ControllerState::Balancing as u32)
        .map(|t| t.t);
    let truth: Vec<&TruthSample> = seen.truth.iter().filter(|g| g.t >= t0).collect();
    let min_normal_force = [0, 1].map(|f| {
        truth
            .iter()
            .map(|g| g.normal_force[f])
            .fold(f64::INFINITY, f64::min)
    });
    let errors = true_errors(seen);
    let peak_error = errors
        .iter()
        .filter(|e| e.t >= at)
        .map(TrueError::horizontal)
        .fold(0.0, f64::max);
    let error_after_2s = errors
        .iter()
        .filter(|e| e.t >= at + PUSH_S + 2.0)
        .map(TrueError::horizontal)
        .fold(0.0, f64::max);
    let estimate_error = errors
        .iter()
        .filter(|e| e.t >= t0)
        .map(|e| e.estimate_error.iter().map(|d| d * d).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    let recovery_step_at = seen
        .telemetry
        .iter()
        .find(|t| t.plan_events & wbc_ipc::PLAN_EVENT_RECOVERY_STEP != 0)
        .map(|t| t.t);
    Result {
        recovery_step_at,
        case: format!("{tag} at {at:.3} s"),
        fell: truth.iter().any(|g| g.fell != 0),
        left_balancing_at,
        min_normal_force,
        slip: max_slip(seen, t0),
        peak_error,
        error_after_2s,
        estimate_error,
    }
}

/// Runs every case, prints the table, then fails with the cases that miss `floor`.
fn check(title: &str, cases: &[(&str, [f64; 2], u32)], floor: fn(&Result) -> Option<String>) {
    let results: Vec<Result> = cases
        .iter()
        .map(|(tag, f, k)| pushed_run(&format!("{tag}-p{k}"), *f, *k))
        .collect();
    eprintln!("{title}:");
    for r in &results {
        eprintln!("  {}", r.row());
    }
    let failed: Vec<String> = results
        .iter()
        .filter_map(|r| floor(r).map(|why| format!("{}: {why}", r.case)))
        .collect();
    assert!(
        failed.is_empty(),
        "{title}: {} of {} cases missed the floor:\n{}",
        failed.len(),
        results.len(),
        failed.join("\n")
    );
}

fn strict_floor(r: &Result) -> Option<String> {
    if !r.balanced() {
        return Some(format!(
            "fell {} / left balancing at {:?}",
            r.fell, r.left_balancing_at
        ));
    }
    if !r.both_feet_down() {
        return Some(format!("a foot unloaded (min f_z {:?} N)", r.min_normal_force));
    }
    if r.slip >= 1e-3 {
        return Some(format!("slip {:.3} mm", r.slip * 1e3));
    }
    if r.error_after_2s >= 2e-3 {
        return Some(format!(
            "CoM error {:.2} mm 2 s after the push",
            r.error_after_2s * 1e3
        ));
    }
    None
}

fn survival_floor(r: &Result) -> Option<String> {
    (!r.balanced()).then(|| format!("fell {} / left balancing at {:?}", r.fell, r.left_balancing_at))
}

/// The strict floor at every phase, either way: survived with the controller balancing,
/// both feet loaded, slip < 1 mm, the CoM back within 2 mm 2 s after the push. (With a
/// 5 N normal-force floor the light foot slipped 4.5–4.9 mm at the four outward phases;
/// docs/control-law.md on the 30 N floor.)
#[test]
fn lateral_60_newton_pushes_at_every_phase_keep_both_feet_down_without_slipping() {
    let mut cases: Vec<_> = (0..8).map(|k| ("left60", [0.0, 60.0], k)).collect();
    cases.extend((0..8).map(|k| ("right60", [0.0, -60.0], k)));
    check("±60 N lateral, every phase", &cases, strict_floor);
}

#[test]
fn lateral_80_newton_pushes_are_survived_under_control() {
    let mut cases = Vec::new();
    for k in [0, 2, 4, 6] {
        cases.push(("left80", [0.0, 80.0], k));
        cases.push(("right80", [0.0, -80.0], k));
    }
    check("±80 N lateral", &cases, survival_floor);
}

/// Balanced to the end and the CoM back within 2 cm of its reference 2 s after the push
/// (issue "Push recovery beyond standing": within 3 s).
fn recovery_floor(r: &Result) -> Option<String> {
    survival_floor(r).or_else(|| {
        (r.error_after_2s >= 0.02)
            .then(|| format!("CoM error {:.1} mm 2 s after the push", r.error_after_2s * 1e3))
    })
}

/// ±100 N lateral, at the four phases that went safe before the capture release (the
/// light foot at its floor rolled on its edge while still in `J_c`, the torso past its
/// roll limit) and two more: the DCM inside the heavy sole near the support edge releases
/// the light foot, which is lifted, held and put back (README, "The push envelope").
#[test]
fn lateral_100_newton_pushes_are_balanced_on_one_foot_if_need_be() {
    let mut cases = Vec::new();
    for k in [0, 6, 7] {
        cases.push(("left100", [0.0, 100.0], k));
    }
    for k in [2, 3, 4] {
        cases.push(("right100", [0.0, -100.0], k));
    }
    check("±100 N lateral", &cases, recovery_floor);
}

#[test]
fn forward_and_backward_40_newton_pushes_are_survived_under_control() {
    let mut cases = Vec::new();
    for k in [1, 3, 5, 7] {
        cases.push(("fwd40", [40.0, 0.0], k));
        cases.push(("back40", [-40.0, 0.0], k));
    }
    check("±40 N sagittal", &cases, survival_floor);
}

#[test]
fn a_5_cm_sway_at_half_a_hertz_is_tracked_without_slipping() {
    let run = Run::new("sway05").with_controller_config(&[(
        "com_reference",
        "com_reference = { kind = \"sinusoid\", amplitude = 0.05, frequency = 0.5, axis = [0, 1, 0], ramp_s = 1.5 }",
    )]);
    let cfg = run.plant_config("");
    let (w, _) = run.to_the_end(&cfg, 22.0);
    let seen = &w.seen;
    let t0 = balancing_start(seen);
    check_upright(seen, t0, false);
    let left = seen
        .telemetry
        .iter()
        .find(|t| t.t > t0 + 1.5 && t.state != ControllerState::Balancing as u32);
    assert!(
        left.is_none(),
        "the controller left balancing: {left:?}\n{}",
        run.log("controller.log")
    );
    let (rms, max, n) = true_tracking(seen, t0 + 1.0, t0 + 21.0);
    let (est_rms, _, _) = tracking(seen, t0 + 1.0, t0 + 21.0);
    let slip = max_slip(seen, t0);
    let min_f = seen
        .truth
        .iter()
        .filter(|g| g.t >= t0)
        .map(|g| g.min_normal_force)
        .fold(f64::INFINITY, f64::min);
    eprintln!(
        "5 cm at 0.5 Hz: true CoM error rms {:.3} mm, max {:.3} mm ({n} samples; estimate's rms {:.3} mm), \
         slip {:.4} mm, min normal force {min_f:.1} N",
        rms * 1e3,
        max * 1e3,
        est_rms * 1e3,
        slip * 1e3
    );
    assert!(n > 10_000, "only {n} samples with ground truth");
    assert!(slip < 1e-3, "a foot slid {:.3} mm", slip * 1e3);
    assert!(rms <= 1.5e-3, "true CoM error {:.3} mm RMS", rms * 1e3);
}

/// Push recovery by a step (issue 18, config/recovery.toml): no step where standing does
/// (±60 N sagittal: balanced, both feet down, no step decided), and a backward push that
/// takes the DCM over the heels decides one within 50 ms of the push's end. That the robot
/// then survives it is one of the floors not met yet (README, *Push recovery by a
/// step*): not asserted here.
#[test]
fn a_recovery_step_is_decided_only_when_the_dcm_leaves_the_feet() {
    let run = |tag: &str| Run::new(tag).with_controller_config_from("config/recovery.toml", &[]);
    let quiet: Vec<Result> = [
        ("fwd60", [60.0, 0.0], 3),
        ("back60", [-60.0, 0.0], 1),
        ("back60", [-60.0, 0.0], 5),
    ]
    .iter()
    .map(|(tag, f, k)| {
        let tag = format!("rec-{tag}-p{k}");
        pushed_run_with(run(&tag), &tag, *f, *k)
    })
    .collect();
    let stepped = pushed_run_with(run("rec-back100-p0"), "rec-back100-p0", [-100.0, 0.0], 0);
    eprintln!("config/recovery.toml:");
    for r in quiet.iter().chain([&stepped]) {
        eprintln!("  {}  recovery step at {:?}", r.row(), r.recovery_step_at);
    }
    for r in &quiet {
        assert!(r.balanced() && r.both_feet_down(), "{}", r.row());
        assert_eq!(r.recovery_step_at, None, "a needless step: {}", r.row());
    }
    let at = stepped
        .recovery_step_at
        .expect("no recovery step decided at -100 N backward");
    let end = phase_time(0) + PUSH_S;
    assert!(
        at <= end + 0.05,
        "decided at {at:.3} s, the push ended at {end:.3} s"
    );
}
