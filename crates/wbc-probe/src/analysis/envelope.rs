//! `wbc-probe envelope`: the table and the plot of a grid of pushed runs.
//!
//! `scripts/envelope` runs the grid (one lockstep `scripts/demo` run per push) and leaves
//! one folder per run with the demo's `summary.json` and a `case.json` that says what the
//! run was (written by the script):
//!
//! ```json
//! { "direction": "+y", "force_n": 60, "phase": 3, "phases": 8, "push_time_s": 12.5,
//!   "push_duration_s": 0.1, "exit": 0 }
//! ```
//!
//! A grid of pushes while walking (`scripts/envelope --walk-steps`) adds `walk_step`, the
//! step in whose single support's middle the push starts (its `phase` is the index among
//! the steps pushed), and `walk_touchdowns`, the touch-downs of the same walk unpushed: the
//! walk *resumed* when the pushed one touches down as often.
//!
//! This module reads them all and classifies each run:
//!
//! * `fell`: the simulator says the robot fell;
//! * `safe`: the robot stood, but the controller left balancing (position hold);
//! * `survived`: the controller balanced to the end. A survived run also says whether
//!   both feet kept contact (each sole's true normal force ≥ [`CONTACT_N`] throughout),
//!   its slip and its peak CoM error (ground truth when the recording has it).
//!
//! and says how the robot answered the push ([`Recovery`]): it stood on both feet, stood
//! on one (a foot released by the capture point), or stepped (push-recovery steps, with
//! their count), from the plan's events in the recording; while walking, how many landings
//! the step adjustment moved.
//!
//! It writes `envelope.json` (every case and its figures), `envelope.md` (one table per
//! direction: force × phase) and `envelope.png` (the same as markers).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use crate::summarize::{read_json, Summary};
use crate::ProbeError;

/// Normal force a sole must keep to count as in contact, N.
pub const CONTACT_N: f64 = 1.0;

/// What `scripts/envelope` writes beside each run's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// `+x` (forward), `-x`, `+y` (to the robot's left), `-y`.
    pub direction: String,
    /// Magnitude of the push, N.
    pub force_n: f64,
    /// Index of the push time among `phases` equally spaced in one sway period.
    pub phase: u32,
    pub phases: u32,
    /// Robot time at which the push starts, s.
    pub push_time_s: f64,
    pub push_duration_s: f64,
    /// Exit status of the demo.
    pub exit: i32,
    /// While walking: the step in whose single support's middle the push starts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub walk_step: Option<u32>,
    /// While walking: the touch-downs of the same walk unpushed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub walk_touchdowns: Option<u32>,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Survived,
    Safe,
    Fell,
    /// The run failed (a process error): no figures.
    Error,
}

/// How the robot answered a push, from the plan's events: the strongest answer wins
/// (a run that stood on one foot and then stepped stepped).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "by")]
pub enum Recovery {
    /// On both feet throughout (a foot may have unloaded: see `both_feet_in_contact`).
    Stood,
    /// A foot released by the capture point: on the other one, then back on both.
    OneFoot,
    /// Push-recovery steps decided (`steps`), landed (`landed`, by force).
    Stepped { steps: u32, landed: u32 },
}

impl Recovery {
    pub fn of(s: &Summary) -> Recovery {
        if s.recovery_steps > 0 {
            Recovery::Stepped {
                steps: s.recovery_steps,
                landed: s.touchdowns.iter().filter(|t| t.recovery).count() as u32,
            }
        } else if s.capture_releases > 0 {
            Recovery::OneFoot
        } else {
            Recovery::Stood
        }
    }

    /// The envelope table's mark: none for standing, `1f` one foot, `s1` one step.
    fn mark(self) -> String {
        match self {
            Recovery::Stood => String::new(),
            Recovery::OneFoot => " 1f".into(),
            Recovery::Stepped { steps, .. } => format!(" s{steps}"),
        }
    }
}

/// One run with its figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseResult {
    #[serde(flatten)]
    pub case: Case,
    pub outcome: Outcome,
    /// Both soles kept at least [`CONTACT_N`] of true normal force under control.
    pub both_feet_in_contact: Option<bool>,
    pub min_normal_force_n: [Option<f64>; 2],
    pub max_slip_m: Option<f64>,
    /// Largest horizontal CoM error after the push, m, and where it came from.
    pub peak_error_m: Option<f64>,
    pub error_source: Option<String>,
    /// Seconds after the push until the CoM error stays under 2 mm; null: never.
    pub recovered_after_s: Option<f64>,
    /// How the robot answered the push (null: the run failed).
    #[serde(default)]
    pub recovery: Option<Recovery>,
    /// Landings the step adjustment moved (null: the run failed).
    #[serde(default)]
    pub adjusted_landings: Option<u32>,
    /// While walking: the pushed walk touched down as often as the unpushed one (null:
    /// not a walk, or the run failed).
    #[serde(default)]
    pub walk_resumed: Option<bool>,
    /// The folder of the run.
    pub run: String,
}

/// `envelope.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    pub cases: Vec<CaseResult>,
    /// Per direction, the largest force survived at every phase tried (null: none).
    pub survived_at_every_phase_n: BTreeMap<String, Option<f64>>,
    /// Per direction, the largest force survived at every phase with both feet keeping
    /// contact and slip under 1 mm (while walking: with the walk resumed).
    pub both_feet_at_every_phase_n: BTreeMap<String, Option<f64>>,
}

/// The folders under `runs` that hold a `case.json`, sorted; an error when there is none.
pub fn run_folders(runs: &Path) -> Result<Vec<PathBuf>, ProbeError> {
    let entries = std::fs::read_dir(runs).map_err(|e| ProbeError::file(runs, format!("cannot read: {e}")))?;
    let mut dirs: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.join("case.json").is_file())
        .collect();
    dirs.sort();
    if dirs.is_empty() {
        return Err(ProbeError::file(runs, "no run folder with a case.json in it"));
    }
    Ok(dirs)
}

/// Reads every `*/case.json` under `runs`.
pub fn collect(runs: &Path) -> Result<Vec<CaseResult>, ProbeError> {
    run_folders(runs)?.iter().map(|d| read_case(d)).collect()
}

fn read_case(dir: &Path) -> Result<CaseResult, ProbeError> {
    let case: Case = read_json(&dir.join("case.json"))?;
    let summary_path = dir.join("summary.json");
    let summary: Option<Summary> = if summary_path.is_file() {
        Some(read_json(&summary_path)?)
    } else {
        None
    };
    Ok(classify(case, summary.as_ref(), &dir.display().to_string()))
}

/// How a run of the demo ended, from its summary (None: it left none) and exit status:
/// the simulator's fall first, then the controller going safe.
pub fn outcome_of(summary: Option<&Summary>, exit: i32) -> Outcome {
    match summary {
        None => Outcome::Error,
        Some(s) if s.fell => Outcome::Fell,
        Some(s) if s.controller_states.iter().any(|st| st == "safe") => Outcome::Safe,
        Some(_) if exit == 0 => Outcome::Survived,
        Some(_) => Outcome::Error,
    }
}

/// The outcome and figures of one run from its demo summary (None: the run failed).
pub fn classify(case: Case, summary: Option<&Summary>, run: &str) -> CaseResult {
    let Some(s) = summary else {
        return CaseResult {
            case,
            outcome: Outcome::Error,
            both_feet_in_contact: None,
            min_normal_force_n: [None, None],
            max_slip_m: None,
            peak_error_m: None,
            error_source: None,
            recovered_after_s: None,
            recovery: None,
            adjusted_landings: None,
            walk_resumed: None,
            run: run.to_string(),
        };
    };
    let outcome = outcome_of(Some(s), case.exit);
    let forces = [s.feet.left.min_normal_force_n, s.feet.right.min_normal_force_n];
    let push = s.pushes.first();
    CaseResult {
        both_feet_in_contact: match forces {
            [Some(l), Some(r)] => Some(l >= CONTACT_N && r >= CONTACT_N),
            _ => None,
        },
        min_normal_force_n: forces,
        max_slip_m: s.feet.max_slip_m,
        peak_error_m: push.and_then(|p| p.peak_error_m),
        error_source: push.map(|_| s.com_tracking.source.clone()),
        recovered_after_s: push.and_then(|p| p.recovered_after_s),
        recovery: Some(Recovery::of(s)),
        adjusted_landings: Some(s.step_adjustments),
        walk_resumed: case.walk_touchdowns.map(|n| {
            outcome == Outcome::Survived && s.walk.as_ref().is_some_and(|w| w.touchdowns >= n as usize)
        }),
        outcome,
        case,
        run: run.to_string(),
    }
}

/// A run that survived with both feet down, slip under 1 mm; while walking, one whose
/// walk resumed.
fn clean(c: &CaseResult) -> bool {
    if c.case.walk_step.is_some() {
        return c.outcome == Outcome::Survived && c.walk_resumed == Some(true);
    }
    c.outcome == Outcome::Survived
        && c.both_feet_in_contact == Some(true)
        && c.max_slip_m.is_some_and(|s| s < 1e-3)
}

/// The largest force of `direction` at which every phase tried passes `ok`; the forces
/// are checked in increasing order and a failure at one stops the count (an envelope
/// with a hole is reported up to the hole).
fn largest_at_every_phase(cases: &[CaseResult], direction: &str, ok: fn(&CaseResult) -> bool) -> Option<f64> {
    let mut forces: Vec<f64> = cases
        .iter()
        .filter(|c| c.case.direction == direction)
        .map(|c| c.case.force_n)
        .collect();
    forces.sort_by(f64::total_cmp);
    forces.dedup();
    let mut best = None;
    for f in forces {
        if cases
            .iter()
            .filter(|c| c.case.direction == direction && c.case.force_n == f)
            .all(ok)
        {
            best = Some(f);
        } else {
            break;
        }
    }
    best
}

/// Directions in the order the table shows them.
fn directions(cases: &[CaseResult]) -> Vec<String> {
    let order = ["+y", "-y", "+x", "-x"];
    let mut d: Vec<String> = cases.iter().map(|c| c.case.direction.clone()).collect();
    d.sort_by_key(|x| {
        (
            order.iter().position(|o| o == x).unwrap_or(order.len()),
            x.clone(),
        )
    });
    d.dedup();
    d
}

/// The envelope of `cases`.
pub fn envelope(cases: Vec<CaseResult>) -> Envelope {
    let mut survived = BTreeMap::new();
    let mut both = BTreeMap::new();
    for d in directions(&cases) {
        survived.insert(
            d.clone(),
            largest_at_every_phase(&cases, &d, |c| c.outcome == Outcome::Survived),
        );
        both.insert(d.clone(), largest_at_every_phase(&cases, &d, clean));
    }
    Envelope {
        cases,
        survived_at_every_phase_n: survived,
        both_feet_at_every_phase_n: both,
    }
}

fn direction_name(d: &str) -> &'static str {
    match d {
        "+y" => "lateral, towards the robot's left (+y)",
        "-y" => "lateral, towards the robot's right (−y)",
        "+x" => "forward (+x)",
        "-x" => "backward (−x)",
        _ => "other",
    }
}

/// `envelope.md`: per direction, a force × phase table of outcomes and peak errors.
pub fn markdown(env: &Envelope) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(o, "# Push envelope\n");
    let _ = writeln!(
        o,
        "Chest pushes in lockstep, one run each. Cell: `ok` survived with both feet in contact \
         (each true normal force ≥ {CONTACT_N} N) and slip < 1 mm, `lift` survived but a foot \
         unloaded or slipped, `SAFE` the controller left balancing, `FELL` the robot fell, `err` \
         the run failed; then the peak horizontal CoM error after the push, mm (ground truth); \
         then how the robot answered: nothing for on both feet, `1f` on one foot (released by \
         the capture point), `sN` N push-recovery steps, `aN` N landings moved by the step \
         adjustment. While walking `ok` is survived with the walk resumed (as many touch-downs \
         as unpushed) and `stop` survived but stopped.\n"
    );
    for d in directions(&env.cases) {
        let cases: Vec<&CaseResult> = env.cases.iter().filter(|c| c.case.direction == d).collect();
        let phases = cases.iter().map(|c| c.case.phases).max().unwrap_or(0);
        let mut forces: Vec<f64> = cases.iter().map(|c| c.case.force_n).collect();
        forces.sort_by(f64::total_cmp);
        forces.dedup();
        let _ = writeln!(o, "## {}\n", direction_name(&d));
        let times: Vec<String> = (0..phases)
            .map(|p| {
                cases
                    .iter()
                    .find(|c| c.case.phase == p)
                    .map_or(format!("{p}"), |c| match c.case.walk_step {
                        Some(k) => format!("step {k} ({:.2} s)", c.case.push_time_s),
                        None => format!("{p} ({:.2} s)", c.case.push_time_s),
                    })
            })
            .collect();
        let _ = writeln!(o, "| force | {} |", times.join(" | "));
        let _ = writeln!(o, "|---:|{}", ":---:|".repeat(phases as usize));
        for f in &forces {
            let cells: Vec<String> = (0..phases)
                .map(|p| {
                    cases
                        .iter()
                        .find(|c| c.case.force_n == *f && c.case.phase == p)
                        .map_or("".into(), |c| cell(c))
                })
                .collect();
            let _ = writeln!(o, "| {f:.0} N | {} |", cells.join(" | "));
        }
        let show = |v: Option<&Option<f64>>| match v {
            Some(Some(f)) => format!("{f:.0} N"),
            _ => "none".into(),
        };
        let walking = cases.iter().any(|c| c.case.walk_step.is_some());
        let _ = if walking {
            writeln!(
                o,
                "\nSurvived at every step up to {}; with the walk resumed up to {}.\n",
                show(env.survived_at_every_phase_n.get(&d)),
                show(env.both_feet_at_every_phase_n.get(&d))
            )
        } else {
            writeln!(
                o,
                "\nSurvived at every phase up to {}; with both feet in contact and slip < 1 mm up to {}.\n",
                show(env.survived_at_every_phase_n.get(&d)),
                show(env.both_feet_at_every_phase_n.get(&d))
            )
        };
    }
    o
}

fn cell(c: &CaseResult) -> String {
    let tag = match c.outcome {
        Outcome::Survived if clean(c) => "ok",
        Outcome::Survived if c.case.walk_step.is_some() => "stop",
        Outcome::Survived => "lift",
        Outcome::Safe => "SAFE",
        Outcome::Fell => "FELL",
        Outcome::Error => "err",
    };
    let mut how = c.recovery.map_or(String::new(), Recovery::mark);
    if let Some(n) = c.adjusted_landings.filter(|&n| n > 0) {
        how += &format!(" a{n}");
    }
    match c.peak_error_m {
        Some(e) if c.outcome != Outcome::Error => format!("{tag} {:.1}{how}", e * 1e3),
        _ => format!("{tag}{how}"),
    }
}

/// `envelope.png`: one panel per direction, phase on x, force on y, a marker per run.
pub fn plot(env: &Envelope, path: &Path) -> Result<(), ProbeError> {
    crate::plot::register_font();
    let err = |e: String| ProbeError::Plot {
        path: path.to_path_buf(),
        message: e,
    };
    let dirs = directions(&env.cases);
    let root = BitMapBackend::new(path, (1400, 30 + 420 * dirs.len().div_ceil(2) as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let (band, panels) = root.split_vertically(30);
    let areas = panels.split_evenly((dirs.len().div_ceil(2), 2.min(dirs.len())));
    let fmax = env.cases.iter().map(|c| c.case.force_n).fold(0.0, f64::max) * 1.1 + 1.0;
    for (d, area) in dirs.iter().zip(areas.iter()) {
        let cases: Vec<&CaseResult> = env.cases.iter().filter(|c| &c.case.direction == d).collect();
        let phases = cases.iter().map(|c| c.case.phases).max().unwrap_or(1) as f64;
        let mut chart = ChartBuilder::on(area)
            .caption(direction_name(d), (crate::plot::FONT, 20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.5..phases - 0.5, 0.0..fmax)
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc(if cases.iter().any(|c| c.case.walk_step.is_some()) {
                format!("push time: mid single support of the k-th of {phases} steps pushed")
            } else {
                format!("push time: phase k of {phases} in one sway period")
            })
            .y_desc(format!(
                "push force [N], {} s",
                cases.first().map_or(0.0, |c| c.case.push_duration_s)
            ))
            .x_labels(phases as usize)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .label_style((crate::plot::FONT, 14))
            .draw()
            .map_err(|e| err(e.to_string()))?;
        for c in &cases {
            let at = (f64::from(c.case.phase), c.case.force_n);
            let (colour, filled) = match c.outcome {
                Outcome::Survived if clean(c) => (GREEN.mix(0.9), true),
                Outcome::Survived => (GREEN.mix(0.9), false),
                Outcome::Safe => (RGBColor(230, 140, 0).mix(1.0), true),
                Outcome::Fell => (RED.mix(1.0), true),
                Outcome::Error => (BLACK.mix(0.5), false),
            };
            let style = if filled {
                colour.filled()
            } else {
                colour.stroke_width(3)
            };
            if c.outcome == Outcome::Fell {
                chart
                    .draw_series(std::iter::once(Cross::new(at, 9, RED.stroke_width(3))))
                    .map_err(|e| err(e.to_string()))?;
            } else {
                chart
                    .draw_series(std::iter::once(Circle::new(at, 9, style)))
                    .map_err(|e| err(e.to_string()))?;
            }
            if let Some(e) = c.peak_error_m.filter(|_| c.outcome != Outcome::Error) {
                let how = c.recovery.map_or(String::new(), Recovery::mark);
                chart
                    .draw_series(std::iter::once(Text::new(
                        format!("{:.0}{how}", e * 1e3),
                        (at.0 + 0.13, at.1),
                        (crate::plot::FONT, 13),
                    )))
                    .map_err(|e| err(e.to_string()))?;
            }
        }
    }
    band.draw(&Text::new(
        "filled green: survived, both feet down, slip < 1 mm; hollow green: survived, a foot unloaded \
         or slipped; orange: controller safe; red cross: fell; number: peak CoM error [mm], \
         1f: on one foot, sN: N recovery steps",
        (10, 8),
        (crate::plot::FONT, 14),
    ))
    .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))
}

/// Reads the runs under `runs` and writes `envelope.json`, `envelope.md` and
/// `envelope.png` into `out`; returns the envelope.
pub fn run(runs: &Path, out: &Path) -> Result<Envelope, ProbeError> {
    let env = envelope(collect(runs)?);
    std::fs::create_dir_all(out).map_err(|e| ProbeError::file(out, format!("cannot create: {e}")))?;
    crate::latency::write_json(&out.join("envelope.json"), &env)?;
    let md = out.join("envelope.md");
    std::fs::write(&md, markdown(&env)).map_err(|e| ProbeError::file(&md, format!("cannot write: {e}")))?;
    plot(&env, &out.join("envelope.png"))?;
    Ok(env)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A demo summary of a survived run with both feet down, as the demo writes it
    /// (trimmed of the optional parts).
    fn summary(fell: bool, safe: bool, min_right_n: f64, slip_m: f64, peak_m: f64) -> Summary {
        let mut states = vec!["checking", "blending", "balancing"];
        if safe {
            states.push("safe");
        }
        let tracking = |source: &str| serde_json::json!({"source": source, "axis": "y", "rms_m": 1e-3, "max_m": 2e-2, "samples": 100, "from_s": 1.5});
        let p = serde_json::json!({"count": 1, "min": 1.0, "mean": 1.0, "p50": 1.0, "p99": 1.0, "p999": 1.0, "max": 1.0});
        serde_json::from_value(serde_json::json!({
            "duration_s": 15.0, "mode": "lockstep", "fell": fell,
            "com_tracking": tracking("ground_truth"), "com_tracking_estimate": tracking("estimate"),
            "pushes": [{"start_s": 10.0, "end_s": 10.1, "force_n": 60.0, "peak_error_m": peak_m, "recovered_after_s": 1.2}],
            "feet": {"max_slip_m": slip_m, "min_normal_force_n": min_right_n, "force_source": "ground_truth",
                     "slip_source": "ground_truth",
                     "left": {"max_slip_m": 0.0, "min_normal_force_n": 120.0, "mean_normal_force_n": 160.0},
                     "right": {"max_slip_m": slip_m, "min_normal_force_n": min_right_n, "mean_normal_force_n": 160.0}},
            "latency_us": p, "compute_us": p, "deadline_misses": 0, "ticks": 15001, "rejected_inputs": 0,
            "stale_ticks": 0, "controller_states": states, "controlled_s": 13.0, "rows": 15001,
            "rows_after_last_state": 0, "rows_with_ground_truth": 15001, "probe": null
        }))
        .unwrap()
    }

    fn case(direction: &str, force_n: f64, phase: u32, exit: i32) -> Case {
        Case {
            direction: direction.into(),
            force_n,
            phase,
            phases: 2,
            push_time_s: 10.0 + f64::from(phase),
            push_duration_s: 0.1,
            exit,
            walk_step: None,
            walk_touchdowns: None,
        }
    }

    /// A pushed walk: `touchdowns` of the unpushed walk's `planned`, `adjusted` landings
    /// moved; the cells say whether the walk resumed, and the summary line speaks of steps.
    #[test]
    fn a_pushed_walk_survives_when_it_walks_on() {
        let walked = |touchdowns: u32, adjusted: u32, safe: bool| {
            let mut s = summary(false, safe, 0.0, 2e-3, 0.03);
            s.step_adjustments = adjusted;
            s.walk = Some(
                serde_json::from_value(serde_json::json!({
                    "distance_m": 2.0, "forward_m": 2.0, "left_m": 0.0, "turned_deg": 0.0,
                    "walking_s": 9.7, "mean_speed_mps": 0.2, "touchdowns": touchdowns,
                    "dcm_error_rms_m": 5e-3, "dcm_error_max_m": 2e-2, "max_slip_mm": 0.1,
                    "odometry_drift_m": 1e-3
                }))
                .unwrap(),
            );
            s
        };
        let step = |phase: u32, exit: i32| Case {
            walk_step: Some(3 + phase),
            walk_touchdowns: Some(15),
            push_duration_s: 0.05,
            ..case("+y", 150.0, phase, exit)
        };
        let on = classify(step(0, 0), Some(&walked(15, 1, false)), "a");
        let stopped = classify(step(1, 0), Some(&walked(6, 1, false)), "b");
        let safe = classify(step(1, 4), Some(&walked(6, 0, true)), "c");
        assert_eq!(
            (on.walk_resumed, stopped.walk_resumed, safe.walk_resumed),
            (Some(true), Some(false), Some(false))
        );
        // A walk lifts its feet: that is no `lift`.
        assert_eq!(
            [cell(&on), cell(&stopped), cell(&safe)],
            ["ok 30.0 a1", "stop 30.0 a1", "SAFE 30.0"]
        );
        let env = envelope(vec![on.clone(), stopped]);
        assert_eq!(env.survived_at_every_phase_n["+y"], Some(150.0));
        assert_eq!(env.both_feet_at_every_phase_n["+y"], None, "one walk stopped");
        let md = markdown(&env);
        assert!(
            md.contains("step 3 (10.00 s)") && md.contains("step 4 (11.00 s)"),
            "{md}"
        );
        assert!(
            md.contains("Survived at every step up to 150 N; with the walk resumed up to none."),
            "{md}"
        );
        // A standing grid's case.json has no walking fields, and writes none.
        let json = serde_json::to_value(case("+y", 60.0, 0, 0)).unwrap();
        assert!(json.get("walk_step").is_none(), "{json}");
        let back: Case = serde_json::from_value(serde_json::to_value(&on.case).unwrap()).unwrap();
        assert_eq!(back, on.case);
    }

    /// How the robot answered: from the summary's plan events, the step over the one
    /// foot, and marked in the table's cells.
    #[test]
    fn the_answer_to_a_push_is_stood_one_foot_or_stepped() {
        let stood = summary(false, false, 40.0, 1e-4, 0.02);
        let mut one_foot = stood.clone();
        one_foot.capture_releases = 1;
        let mut stepped = one_foot.clone();
        stepped.recovery_steps = 1;
        stepped.touchdowns = serde_json::from_value(serde_json::json!([
            {"foot": "right", "time_s": 10.6, "step": 1, "early": false, "late": false, "recovery": true},
            {"foot": "left", "time_s": 12.0, "step": 2, "early": false, "late": false}
        ]))
        .unwrap();
        assert_eq!(Recovery::of(&stood), Recovery::Stood);
        assert_eq!(Recovery::of(&one_foot), Recovery::OneFoot);
        assert_eq!(Recovery::of(&stepped), Recovery::Stepped { steps: 1, landed: 1 });
        let cells: Vec<String> = [&stood, &one_foot, &stepped]
            .iter()
            .map(|s| cell(&classify(case("-x", 100.0, 0, 0), Some(s), "r")))
            .collect();
        assert_eq!(cells, ["ok 20.0", "ok 20.0 1f", "ok 20.0 s1"]);
        let json = serde_json::to_value(classify(case("-x", 100.0, 0, 0), Some(&stepped), "r")).unwrap();
        assert_eq!(
            json["recovery"],
            serde_json::json!({"by": "stepped", "steps": 1, "landed": 1})
        );
    }

    #[test]
    fn runs_are_classified_by_fall_safe_contact_and_slip() {
        let ok = classify(
            case("+y", 60.0, 0, 0),
            Some(&summary(false, false, 40.0, 1e-4, 0.02)),
            "a",
        );
        assert_eq!(
            (ok.outcome, ok.both_feet_in_contact),
            (Outcome::Survived, Some(true))
        );
        assert!(clean(&ok));
        assert_eq!(ok.peak_error_m, Some(0.02));
        assert_eq!(ok.error_source.as_deref(), Some("ground_truth"));
        let lifted = classify(
            case("+y", 60.0, 0, 0),
            Some(&summary(false, false, 0.5, 1e-4, 0.02)),
            "b",
        );
        assert_eq!(
            (lifted.outcome, lifted.both_feet_in_contact),
            (Outcome::Survived, Some(false))
        );
        let slipped = classify(
            case("+y", 60.0, 0, 0),
            Some(&summary(false, false, 40.0, 2e-3, 0.02)),
            "c",
        );
        assert!(slipped.outcome == Outcome::Survived && !clean(&slipped));
        let safe = classify(
            case("+y", 60.0, 0, 4),
            Some(&summary(false, true, 40.0, 0.0, 0.02)),
            "d",
        );
        assert_eq!(safe.outcome, Outcome::Safe);
        // A fall wins over going safe (the controller goes safe as the robot falls).
        let fell = classify(
            case("+y", 60.0, 0, 3),
            Some(&summary(true, true, 0.0, 0.9, 0.5)),
            "e",
        );
        assert_eq!(fell.outcome, Outcome::Fell);
        let failed = classify(case("+y", 60.0, 0, 1), None, "f");
        assert_eq!(failed.outcome, Outcome::Error);
        // A demo that failed after writing its summary is not a survival.
        let late_failure = classify(
            case("+y", 60.0, 0, 1),
            Some(&summary(false, false, 40.0, 0.0, 0.02)),
            "g",
        );
        assert_eq!(late_failure.outcome, Outcome::Error);
    }

    #[test]
    fn the_envelope_stops_at_the_first_force_that_fails_at_some_phase() {
        let s_ok = summary(false, false, 40.0, 1e-4, 0.02);
        let s_lift = summary(false, false, 0.0, 1e-4, 0.03);
        let s_safe = summary(false, true, 40.0, 1e-4, 0.03);
        let mut cases = Vec::new();
        for (force, p0, p1) in [
            (40.0, &s_ok, &s_ok),
            (60.0, &s_ok, &s_lift),
            (80.0, &s_safe, &s_ok),
            (100.0, &s_ok, &s_ok),
        ] {
            cases.push(classify(case("-y", force, 0, 0), Some(p0), "r"));
            cases.push(classify(case("-y", force, 1, 0), Some(p1), "r"));
        }
        let env = envelope(cases);
        // 60 N survived at both phases (one with a foot unloaded), 80 N went safe at
        // phase 0: the envelope ends there even though 100 N survived.
        assert_eq!(env.survived_at_every_phase_n["-y"], Some(60.0));
        assert_eq!(env.both_feet_at_every_phase_n["-y"], Some(40.0));
        let md = markdown(&env);
        assert!(md.contains("| 60 N | ok 20.0 | lift 30.0 |"), "{md}");
        assert!(md.contains("| 80 N | SAFE 30.0 | ok 20.0 |"), "{md}");
        assert!(
            md.contains("up to 60 N; with both feet in contact and slip < 1 mm up to 40 N"),
            "{md}"
        );
    }

    #[test]
    fn run_reads_the_folders_and_writes_the_three_files() {
        let dir = std::env::temp_dir().join(format!("wbc-envelope-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        for (name, c, s) in [
            (
                "a",
                case("+x", 40.0, 0, 0),
                Some(summary(false, false, 40.0, 0.0, 0.01)),
            ),
            (
                "b",
                case("+x", 40.0, 1, 3),
                Some(summary(true, false, 0.0, 0.3, 0.4)),
            ),
            ("c", case("-x", 40.0, 0, 1), None),
        ] {
            let run = dir.join("runs").join(name);
            std::fs::create_dir_all(&run).unwrap();
            std::fs::write(run.join("case.json"), serde_json::to_string(&c).unwrap()).unwrap();
            if let Some(s) = s {
                std::fs::write(run.join("summary.json"), serde_json::to_string(&s).unwrap()).unwrap();
            }
        }
        let env = run(&dir.join("runs"), &dir).unwrap();
        let outcomes: Vec<Outcome> = env.cases.iter().map(|c| c.outcome).collect();
        assert_eq!(outcomes, [Outcome::Survived, Outcome::Fell, Outcome::Error]);
        for f in ["envelope.json", "envelope.md", "envelope.png"] {
            assert!(std::fs::metadata(dir.join(f)).unwrap().len() > 100, "{f}");
        }
        let back: Envelope =
            serde_json::from_str(&std::fs::read_to_string(dir.join("envelope.json")).unwrap()).unwrap();
        assert_eq!(back, env);
        // No run folder: a clear error naming the folder.
        let empty = dir.join("empty");
        std::fs::create_dir_all(&empty).unwrap();
        let e = run(&empty, &dir).unwrap_err().to_string();
        assert!(e.contains("empty") && e.contains("case.json"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
