//! `wbc-probe walk-envelope`: the table of a grid of walks, each checked against the
//! walking floors.
//!
//! `scripts/walk-envelope` runs the grid (one lockstep `scripts/demo` run per goal) and
//! leaves one folder per run with the demo's `summary.json` and a `case.json`:
//!
//! ```json
//! { "name": "forward_2m", "goal": [2.0, 0.0, 0.0], "exit": 0 }
//! ```
//!
//! The goal is `[x, y, yaw]` (m, m, rad) in the robot's frame at the start. Each run is
//! checked against the floors its goal calls for ([`floors`]) and the whole grid written to
//! `walk-envelope.json` and `walk-envelope.md`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::walk::WalkFigures;
use crate::analysis::envelope::{outcome_of, Outcome};
use crate::summarize::{read_json, Summary};
use crate::ProbeError;

/// What `scripts/walk-envelope` writes beside each run's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WalkCase {
    pub name: String,
    /// The goal in the robot's frame at the start: x, y (m), yaw (rad).
    pub goal: [f64; 3],
    /// Exit status of the demo.
    pub exit: i32,
}

/// One walk with its figures and the floors it did not meet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WalkResult {
    #[serde(flatten)]
    pub case: WalkCase,
    pub outcome: Outcome,
    /// The summary's walk figures (null: no walk, or no ground truth).
    pub walk: Option<WalkFigures>,
    /// Distance of the true final pose from the goal, m, and its heading's, degrees.
    pub position_error_m: Option<f64>,
    pub heading_error_deg: Option<f64>,
    /// Share of the controller's ticks with a torque at its limit or rate limit.
    pub saturated_fraction: Option<f64>,
    /// The floors missed, in words (empty: every floor met).
    pub unmet: Vec<String>,
    pub run: String,
}

/// `walk-envelope.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WalkEnvelope {
    pub runs: Vec<WalkResult>,
}

/// The floors of the issue "Walking": every run never falls or goes safe, slips under
/// 2 mm, saturates under 1 % of ticks and tracks the DCM within 1 cm RMS; a forward goal
/// is walked at ≥ 0.20 m/s and reached within 5 cm and 3°; a sideways one at ≥ 0.05 m/s;
/// a turn ends within 3°. The text of each floor missed.
pub fn floors(goal: &[f64; 3], outcome: Outcome, r: &WalkResult) -> Vec<String> {
    let mut unmet = Vec::new();
    if outcome != Outcome::Survived {
        unmet.push(format!("balanced to the end ({outcome:?})").to_lowercase());
        return unmet;
    }
    let Some(w) = &r.walk else {
        unmet.push("walked (no walk figures)".into());
        return unmet;
    };
    if w.max_slip_mm >= 2.0 {
        unmet.push(format!("slip < 2 mm ({:.2} mm)", w.max_slip_mm));
    }
    if let Some(s) = r.saturated_fraction.filter(|&s| s >= 0.01) {
        unmet.push(format!("saturation < 1 % ({:.2} %)", 100.0 * s));
    }
    if w.dcm_error_rms_m > 0.01 {
        unmet.push(format!("DCM ≤ 1 cm RMS ({:.1} mm)", 1e3 * w.dcm_error_rms_m));
    }
    let [x, y, yaw] = *goal;
    if x > 0.0 && y == 0.0 && yaw == 0.0 {
        if w.mean_speed_mps < 0.20 {
            unmet.push(format!("≥ 0.20 m/s ({:.3} m/s)", w.mean_speed_mps));
        }
        if r.position_error_m.is_some_and(|e| e > 0.05) {
            unmet.push(format!(
                "within 5 cm ({:.1} cm)",
                100.0 * r.position_error_m.unwrap_or(0.0)
            ));
        }
    }
    if y != 0.0 && w.mean_speed_mps < 0.05 {
        unmet.push(format!("≥ 0.05 m/s ({:.3} m/s)", w.mean_speed_mps));
    }
    if (yaw != 0.0 || (x > 0.0 && y == 0.0)) && r.heading_error_deg.is_some_and(|e| e.abs() > 3.0) {
        unmet.push(format!("within 3° ({:.1}°)", r.heading_error_deg.unwrap_or(0.0)));
    }
    unmet
}

/// The outcome and figures of one walk from its demo summary (None: the run failed).
pub fn classify(case: WalkCase, summary: Option<&Summary>, run: &str) -> WalkResult {
    let outcome = outcome_of(summary, case.exit);
    let walk = summary.and_then(|s| s.walk.clone());
    let [gx, gy, gyaw] = case.goal;
    let mut r = WalkResult {
        position_error_m: walk.as_ref().map(|w| (w.forward_m - gx).hypot(w.left_m - gy)),
        heading_error_deg: walk.as_ref().map(|w| w.turned_deg - gyaw.to_degrees()),
        saturated_fraction: summary
            .and_then(|s| s.saturation.as_ref().map(|sat| (sat.torque_ticks, s.ticks)))
            .filter(|&(_, ticks)| ticks > 0)
            .map(|(sat, ticks)| sat as f64 / ticks as f64),
        walk,
        outcome,
        unmet: Vec::new(),
        case,
        run: run.to_string(),
    };
    r.unmet = floors(&r.case.goal, outcome, &r);
    r
}

/// Reads every `*/case.json` under `runs`, writes `walk-envelope.json` and
/// `walk-envelope.md` into `out`.
pub fn run(runs: &Path, out: &Path) -> Result<WalkEnvelope, ProbeError> {
    let mut results = Vec::new();
    for d in &crate::analysis::envelope::run_folders(runs)? {
        let case: WalkCase = read_json(&d.join("case.json"))?;
        let summary_path = d.join("summary.json");
        let summary: Option<Summary> = if summary_path.is_file() {
            Some(read_json(&summary_path)?)
        } else {
            None
        };
        results.push(classify(case, summary.as_ref(), &d.display().to_string()));
    }
    let env = WalkEnvelope { runs: results };
    std::fs::create_dir_all(out).map_err(|e| ProbeError::file(out, format!("cannot create: {e}")))?;
    let json = out.join("walk-envelope.json");
    let text = serde_json::to_string_pretty(&env).map_err(|e| ProbeError::file(&json, e.to_string()))?;
    std::fs::write(&json, text + "\n").map_err(|e| ProbeError::file(&json, format!("cannot write: {e}")))?;
    let md = out.join("walk-envelope.md");
    std::fs::write(&md, markdown(&env)).map_err(|e| ProbeError::file(&md, format!("cannot write: {e}")))?;
    Ok(env)
}

/// The grid as a Markdown table, one row per walk.
pub fn markdown(env: &WalkEnvelope) -> String {
    let mut s = String::from(
        "| walk | goal (x m, y m, yaw °) | outcome | forward m | left m | turned ° | off the goal | speed m/s | touch-downs | DCM mm RMS | slip mm | saturated % | drift mm | floors |\n\
         |---|---|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---|\n",
    );
    let num = |v: Option<f64>, digits: usize| v.map_or("–".to_string(), |v| format!("{v:.digits$}"));
    for r in &env.runs {
        let w = r.walk.as_ref();
        let [x, y, yaw] = r.case.goal;
        s.push_str(&format!(
            "| {} | {x}, {y}, {:.0} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.case.name,
            yaw.to_degrees(),
            format!("{:?}", r.outcome).to_lowercase(),
            num(w.map(|w| w.forward_m), 3),
            num(w.map(|w| w.left_m), 3),
            num(w.map(|w| w.turned_deg), 1),
            match (r.position_error_m, r.heading_error_deg) {
                (Some(p), Some(h)) => format!("{:.1} cm, {h:.1}°", 100.0 * p),
                _ => "–".into(),
            },
            num(w.map(|w| w.mean_speed_mps), 3),
            w.map_or("–".into(), |w| w.touchdowns.to_string()),
            num(w.map(|w| 1e3 * w.dcm_error_rms_m), 1),
            num(w.map(|w| w.max_slip_mm), 2),
            num(r.saturated_fraction.map(|f| 100.0 * f), 2),
            num(w.map(|w| 1e3 * w.odometry_drift_m), 1),
            if r.unmet.is_empty() {
                "met".to_string()
            } else {
                format!("**not met**: {}", r.unmet.join("; "))
            },
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn figures(speed: f64, slip_mm: f64, forward: f64, turned: f64) -> WalkFigures {
        WalkFigures {
            distance_m: forward.abs(),
            forward_m: forward,
            left_m: 0.0,
            turned_deg: turned,
            walking_s: 10.0,
            mean_speed_mps: speed,
            touchdowns: 10,
            dcm_error_rms_m: 0.002,
            dcm_error_max_m: 0.01,
            max_slip_mm: slip_mm,
            odometry_drift_m: 0.001,
        }
    }

    fn result(goal: [f64; 3], outcome: Outcome, walk: Option<WalkFigures>, saturated: f64) -> WalkResult {
        let [gx, gy, gyaw] = goal;
        let mut r = WalkResult {
            case: WalkCase {
                name: "w".into(),
                goal,
                exit: 0,
            },
            outcome,
            position_error_m: walk.as_ref().map(|w| (w.forward_m - gx).hypot(w.left_m - gy)),
            heading_error_deg: walk.as_ref().map(|w| w.turned_deg - gyaw.to_degrees()),
            walk,
            saturated_fraction: Some(saturated),
            unmet: Vec::new(),
            run: "runs/w".into(),
        };
        r.unmet = floors(&goal, outcome, &r);
        r
    }

    #[test]
    fn each_goal_is_held_to_its_floors() {
        // Forward: speed and pose; met with 0.25 m/s, 2 cm and 1° off.
        let ok = result(
            [2.0, 0.0, 0.0],
            Outcome::Survived,
            Some(figures(0.25, 0.5, 1.98, 1.0)),
            0.002,
        );
        assert!(ok.unmet.is_empty(), "{:?}", ok.unmet);
        let slow = result(
            [2.0, 0.0, 0.0],
            Outcome::Survived,
            Some(figures(0.07, 2.5, 1.9, 4.0)),
            0.02,
        );
        let text = slow.unmet.join("; ");
        for floor in [
            "0.20 m/s",
            "within 5 cm",
            "within 3°",
            "slip < 2 mm",
            "saturation < 1 %",
        ] {
            assert!(text.contains(floor), "{floor} missing from {text}");
        }
        // A turn is held to its heading, not to a speed.
        let turn = result(
            [0.0, 0.0, std::f64::consts::FRAC_PI_2],
            Outcome::Survived,
            Some(figures(0.0, 0.1, 0.0, 86.0)),
            0.0,
        );
        assert_eq!(turn.unmet, ["within 3° (-4.0°)"]);
        // Sideways at 0.03 m/s misses its speed only.
        let side = result(
            [0.0, 0.5, 0.0],
            Outcome::Survived,
            Some(figures(0.03, 0.1, 0.0, 0.0)),
            0.0,
        );
        assert_eq!(side.unmet, ["≥ 0.05 m/s (0.030 m/s)"]);
        // Backward: completed is all.
        let back = result(
            [-1.0, 0.0, 0.0],
            Outcome::Survived,
            Some(figures(0.06, 0.1, -0.97, 0.0)),
            0.0,
        );
        assert!(back.unmet.is_empty(), "{:?}", back.unmet);
        let fell = result([-1.0, 0.0, 0.0], Outcome::Fell, None, 0.0);
        assert_eq!(fell.unmet, ["balanced to the end (fell)"]);
        let md = markdown(&WalkEnvelope {
            runs: vec![ok, slow, fell],
        });
        assert_eq!(md.lines().count(), 5, "{md}");
        assert!(
            md.contains("| met |") && md.contains("**not met**: slip < 2 mm (2.50 mm); saturation"),
            "{md}"
        );
        assert!(md.contains("| fell | – |"), "{md}");
    }
}
