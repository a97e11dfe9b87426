//! The contact plan's figures of a recording (part of `summary.json`): the phases, the time
//! in single support, how well the swing foot followed its reference, how much the stance
//! foot slipped, and the touch-downs.
//!
//! Definitions (also in docs/probe.md):
//!
//! * *phases*: the runs of equal (`phase`, `step`) over the controlled rows; a run ends
//!   where the next begins (the last where the rows end).
//! * *single support*: rows with exactly one sole in contact. From the plant's ground truth
//!   (`gt_contacts_*`, corners on the ground) when the recording has it, else from the
//!   law's contact set (`contact_flags`). Time is summed over consecutive such rows.
//! * *swing rows*: controlled rows in `lift`, `single_support` or `lower` whose swing foot
//!   (`contact_flags`) and reference (`swing_ref_*`) are known. The error is the 3-D
//!   distance from the swing sole to `swing_ref`; the true sole is carried into the
//!   controller's world by the same offset as the CoM (`summarize::truth_offset`).
//! * *stance slip*: in each window of consecutive swing rows, the horizontal distance of the
//!   true stance sole from where it was at the window's first row; the largest.
//! * *touch-down*: a foot entering the law's contact set between two consecutive controlled
//!   rows (the plan puts a lifted foot back only once its F/T force confirms the contact;
//!   the bit stays set, so a lost row does not hide it); `early` / `late` / `recovery`
//!   from that row's `plan_events`.
//! * *capture releases*, *recovery steps*: controlled rows where `plan_events` gains the
//!   capture-release bit (a foot released by the capture point: the robot stood on one
//!   foot) or the recovery-step bit (a push-recovery step was decided), counted.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use wbc_ipc::{
    phase_is_swinging, phase_name, CONTACT_LEFT, CONTACT_RIGHT, PLAN_EVENT_CAPTURE_RELEASED,
    PLAN_EVENT_RECOVERY_STEP, PLAN_EVENT_STEP_ADJUSTED, PLAN_EVENT_TOUCHDOWN_EARLY,
    PLAN_EVENT_TOUCHDOWN_LATE, SWING_LEFT, SWING_RIGHT,
};

use crate::recording::Recording;
use crate::ProbeError;

const FEET: [&str; 2] = ["l", "r"];
const FOOT_NAMES: [&str; 2] = ["left", "right"];
const CONTACT: [u32; 2] = [CONTACT_LEFT, CONTACT_RIGHT];
const SWING: [u32; 2] = [SWING_LEFT, SWING_RIGHT];

/// One run of a phase.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseSpan {
    /// `double_support`, `shift_com`, … (`unknown` for a code this build does not know).
    pub name: String,
    /// The plan's step (0 before the first).
    pub step: u32,
    /// Recording time of its first row, s.
    pub start_s: f64,
    /// Recording time of the next phase's first row (the last row for the last phase), s.
    pub end_s: f64,
}

/// Error figures of one set of rows.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorFigures {
    /// RMS of the error, m (null without samples).
    pub rms_m: Option<f64>,
    /// Largest error, m.
    pub max_m: Option<f64>,
    /// Rows used.
    pub samples: u64,
}

impl ErrorFigures {
    fn of(errors: &[f64]) -> Self {
        let e: Vec<f64> = errors.iter().copied().filter(|v| v.is_finite()).collect();
        if e.is_empty() {
            return Self::default();
        }
        Self {
            rms_m: Some((e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt()),
            max_m: e.iter().copied().reduce(f64::max),
            samples: e.len() as u64,
        }
    }
}

/// How far the swing sole was from its reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SwingTracking {
    /// `ground_truth` (the simulator's sole, carried into the controller's world) or
    /// `estimate` (the controller's own `sole_*`).
    pub source: String,
    /// Over every swing row.
    pub all: ErrorFigures,
    /// Per phase: `lift`, `single_support`, `lower` (those with rows).
    pub phases: BTreeMap<String, ErrorFigures>,
}

/// One touch-down.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Touchdown {
    /// `left` or `right`.
    pub foot: String,
    /// Recording time of the first row with the foot back in the contact set, s.
    pub time_s: f64,
    /// The plan's step.
    pub step: u32,
    /// Before the planned lowering ended.
    pub early: bool,
    /// After the planned lowering ended (the foot searched for the ground).
    pub late: bool,
    /// The landing of a push-recovery step.
    #[serde(default)]
    pub recovery: bool,
}

/// The contact plan's figures.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ContactFigures {
    pub phases: Vec<PhaseSpan>,
    pub single_support_s: Option<f64>,
    /// `ground_truth` or `telemetry`.
    pub single_support_source: Option<String>,
    pub swing_tracking: Option<SwingTracking>,
    pub swing_tracking_estimate: Option<SwingTracking>,
    pub stance_slip_mm: Option<f64>,
    pub touchdowns: Vec<Touchdown>,
    pub capture_releases: u32,
    pub recovery_steps: u32,
    /// Landings moved by the step adjustment while walking.
    pub step_adjustments: u32,
}

/// A column's value at row `i` as a `u32` code or bit set; `None` when empty.
fn code(c: &[f64], i: usize) -> Option<u32> {
    let v = c[i];
    (v.is_finite() && v >= 0.0 && v <= f64::from(u32::MAX)).then_some(v as u32)
}

/// The figures of `rec`; `t` its time column, `controlled` the controlled rows,
/// `truth_offset` the simulator's world origin in the controller's (`None` without ground
/// truth). A recording without the plan's columns (older than Telemetry v3) gives empty
/// figures, not an error.
pub fn contact_figures(
    rec: &Recording,
    t: &[f64],
    controlled: &[bool],
    truth_offset: Option<[f64; 3]>,
) -> Result<ContactFigures, ProbeError> {
    let mut out = ContactFigures {
        phases: phase_spans(rec, t, controlled),
        ..ContactFigures::default()
    };
    if let Some((s, source)) = single_support(rec, t, controlled) {
        out.single_support_s = Some(s);
        out.single_support_source = Some(source.into());
    }
    let Some(flags) = rec.get("contact_flags") else {
        return Ok(out);
    };
    out.touchdowns = touchdowns(rec, t, controlled, flags);
    if let Some(events) = rec.get("plan_events") {
        out.capture_releases = rising_edges(events, controlled, PLAN_EVENT_CAPTURE_RELEASED);
        out.recovery_steps = rising_edges(events, controlled, PLAN_EVENT_RECOVERY_STEP);
        out.step_adjustments = rising_edges(events, controlled, PLAN_EVENT_STEP_ADJUSTED);
    }
    let (Some(phase), Some(_)) = (rec.get("phase"), rec.get("swing_ref_x")) else {
        return Ok(out);
    };
    // The swing foot of every swing row.
    let swing_rows: Vec<(usize, usize)> = (0..rec.len())
        .filter(|&i| controlled[i] && code(phase, i).is_some_and(phase_is_swinging))
        .filter_map(|i| {
            let f = code(flags, i)?;
            let foot = (0..2).find(|&k| f & SWING[k] != 0)?;
            Some((i, foot))
        })
        .collect();
    if swing_rows.is_empty() {
        return Ok(out);
    }
    let reference: Vec<&[f64]> = ["x", "y", "z"]
        .iter()
        .map(|a| rec.column(&format!("swing_ref_{a}")))
        .collect::<Result<_, _>>()?;
    let sole = |prefix: &str, foot: usize| -> Option<Vec<&[f64]>> {
        ["x", "y", "z"]
            .iter()
            .map(|a| rec.get(&format!("{prefix}sole_{}_{a}", FEET[foot])))
            .collect()
    };
    // Sole position of `foot` at row `i` in the controller's world: the estimate, or the
    // truth moved by the offset (NaN where the row has none).
    let position = |truth: bool, foot: usize, i: usize| -> Option<[f64; 3]> {
        let cols = sole(if truth { "gt_" } else { "" }, foot)?;
        let o = if truth { truth_offset? } else { [0.0; 3] };
        Some([cols[0][i] - o[0], cols[1][i] - o[1], cols[2][i] - o[2]])
    };
    let tracking = |truth: bool| -> Option<SwingTracking> {
        let mut all = Vec::new();
        let mut by_phase: BTreeMap<String, Vec<f64>> = BTreeMap::new();
        for &(i, foot) in &swing_rows {
            let p = position(truth, foot, i)?;
            let e = (0..3)
                .map(|k| (p[k] - reference[k][i]).powi(2))
                .sum::<f64>()
                .sqrt();
            if e.is_finite() {
                all.push(e);
                let name = code(phase, i).and_then(phase_name).unwrap_or("unknown");
                by_phase.entry(name.to_string()).or_default().push(e);
            }
        }
        Some(SwingTracking {
            source: if truth { "ground_truth" } else { "estimate" }.into(),
            all: ErrorFigures::of(&all),
            phases: by_phase
                .iter()
                .map(|(k, v)| (k.clone(), ErrorFigures::of(v)))
                .collect(),
        })
    };
    let estimate = tracking(false);
    let truth = truth_offset
        .and_then(|_| tracking(true))
        .filter(|s| s.all.samples > 0);
    (out.swing_tracking, out.swing_tracking_estimate) = match truth {
        Some(truth) => (Some(truth), estimate),
        None => (estimate, None),
    };
    out.stance_slip_mm = stance_slip(rec, &swing_rows)?;
    Ok(out)
}

/// Runs of equal (`phase`, `step`) over the controlled rows with a time and a phase.
pub fn phase_spans(rec: &Recording, t: &[f64], controlled: &[bool]) -> Vec<PhaseSpan> {
    let Some(phase) = rec.get("phase") else {
        return Vec::new();
    };
    let step = rec.get("step");
    let mut spans: Vec<PhaseSpan> = Vec::new();
    let mut current: Option<(u32, u32)> = None;
    for i in (0..rec.len()).filter(|&i| controlled[i] && t[i].is_finite()) {
        let Some(p) = code(phase, i) else { continue };
        let s = step.and_then(|c| code(c, i)).unwrap_or(0);
        if current != Some((p, s)) {
            if let Some(last) = spans.last_mut() {
                last.end_s = t[i];
            }
            spans.push(PhaseSpan {
                name: phase_name(p).unwrap_or("unknown").to_string(),
                step: s,
                start_s: t[i],
                end_s: t[i],
            });
            current = Some((p, s));
        } else if let Some(last) = spans.last_mut() {
            last.end_s = t[i];
        }
    }
    spans
}

/// Seconds with exactly one sole in contact, and where that came from.
fn single_support(rec: &Recording, t: &[f64], controlled: &[bool]) -> Option<(f64, &'static str)> {
    // Ground truth: corners on the ground of each sole, on the rows that have them.
    if let (Some(l), Some(r)) = (rec.get("gt_contacts_l"), rec.get("gt_contacts_r")) {
        let rows: Vec<(usize, bool)> = (0..rec.len())
            .filter(|&i| t[i].is_finite() && l[i].is_finite() && r[i].is_finite())
            .map(|i| (i, (l[i] > 0.0) != (r[i] > 0.0)))
            .collect();
        if !rows.is_empty() {
            return Some((summed(t, &rows), "ground_truth"));
        }
    }
    let flags = rec.get("contact_flags")?;
    let rows: Vec<(usize, bool)> = (0..rec.len())
        .filter(|&i| controlled[i] && t[i].is_finite())
        .filter_map(|i| {
            let f = code(flags, i)?;
            Some((i, (f & CONTACT_LEFT != 0) != (f & CONTACT_RIGHT != 0)))
        })
        .collect();
    (!rows.is_empty()).then(|| (summed(t, &rows), "telemetry"))
}

/// Sum of the time steps between consecutive rows (of those given) that both hold.
fn summed(t: &[f64], rows: &[(usize, bool)]) -> f64 {
    // A fold from +0: `sum` of no terms is −0.0, which would print as such.
    rows.windows(2)
        .filter(|w| w[0].1 && w[1].1)
        .map(|w| (t[w[1].0] - t[w[0].0]).max(0.0))
        .fold(0.0, |a, b| a + b)
}

/// Controlled rows where `bit` of `events` is set and was not on the controlled row before
/// (the first controlled row counts when set).
fn rising_edges(events: &[f64], controlled: &[bool], bit: u32) -> u32 {
    let mut prev = false;
    let mut n = 0;
    for (i, &c) in controlled.iter().enumerate() {
        if !c {
            continue;
        }
        let on = code(events, i).is_some_and(|e| e & bit != 0);
        if on && !prev {
            n += 1;
        }
        prev = on;
    }
    n
}

fn touchdowns(rec: &Recording, t: &[f64], controlled: &[bool], flags: &[f64]) -> Vec<Touchdown> {
    let events = rec.get("plan_events");
    let step = rec.get("step");
    let mut out = Vec::new();
    let mut prev: Option<u32> = None;
    for i in 0..rec.len() {
        let f = if controlled[i] { code(flags, i) } else { None };
        // A row without control or flags breaks the chain: the contact set of the first
        // controlled row after it is not a touch-down.
        let Some(f) = f else {
            if !controlled[i] {
                prev = None;
            }
            continue;
        };
        if let Some(p) = prev {
            for foot in 0..2 {
                if p & CONTACT[foot] == 0 && f & CONTACT[foot] != 0 {
                    let e = events.and_then(|c| code(c, i)).unwrap_or(0);
                    out.push(Touchdown {
                        foot: FOOT_NAMES[foot].into(),
                        time_s: t[i],
                        step: step.and_then(|c| code(c, i)).unwrap_or(0),
                        early: e & PLAN_EVENT_TOUCHDOWN_EARLY != 0,
                        late: e & PLAN_EVENT_TOUCHDOWN_LATE != 0,
                        recovery: e & PLAN_EVENT_RECOVERY_STEP != 0,
                    });
                }
            }
        }
        prev = Some(f);
    }
    out
}

/// The largest horizontal displacement of the true stance sole within a window of
/// consecutive swing rows (same swing foot), from its first row with ground truth, mm.
fn stance_slip(rec: &Recording, swing_rows: &[(usize, usize)]) -> Result<Option<f64>, ProbeError> {
    let cols: Option<Vec<[&[f64]; 2]>> = (0..2)
        .map(|f| {
            Some([
                rec.get(&format!("gt_sole_{}_x", FEET[f]))?,
                rec.get(&format!("gt_sole_{}_y", FEET[f]))?,
            ])
        })
        .collect();
    let Some(cols) = cols else {
        return Ok(None);
    };
    let mut worst: Option<f64> = None;
    let mut start: Option<[f64; 2]> = None;
    let mut last: Option<(usize, usize)> = None;
    for &(i, swing) in swing_rows {
        let stance = 1 - swing;
        // A new window: the first row, another swing foot, or a gap in the swing rows.
        let new_window = match last {
            Some((j, s)) => s != swing || !contiguous(rec, j, i),
            None => true,
        };
        if new_window {
            start = None;
        }
        last = Some((i, swing));
        let [x, y] = cols[stance];
        if !(x[i].is_finite() && y[i].is_finite()) {
            continue;
        }
        match start {
            None => start = Some([x[i], y[i]]),
            Some(p0) => {
                let d = (x[i] - p0[0]).hypot(y[i] - p0[1]) * 1e3;
                worst = Some(worst.map_or(d, |w| w.max(d)));
            }
        }
    }
    Ok(worst.or(start.map(|_| 0.0)))
}

/// Whether rows `j < i` belong to the same swing window: every row between them is in
/// a swinging phase (rows the swing list left out for lack of a reference do not split it).
fn contiguous(rec: &Recording, j: usize, i: usize) -> bool {
    let Some(phase) = rec.get("phase") else {
        return false;
    };
    (j + 1..i).all(|k| code(phase, k).is_none_or(phase_is_swinging))
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    /// A CSV from rows of (column, values) pairs: every column the same length.
    fn csv(cols: &[(&str, Vec<f64>)]) -> Recording {
        let n = cols[0].1.len();
        let mut text = cols.iter().map(|c| c.0).collect::<Vec<_>>().join(",");
        text.push('\n');
        for i in 0..n {
            let row: Vec<String> = cols
                .iter()
                .map(|c| {
                    let v = c.1[i];
                    if v.is_nan() {
                        String::new()
                    } else {
                        v.to_string()
                    }
                })
                .collect();
            text += &row.join(",");
            text.push('\n');
        }
        Recording::parse(&text, Path::new("synthetic.csv")).unwrap()
    }

    const NAN: f64 = f64::NAN;

    /// Twelve rows 0.1 s apart, all controlled: a step on the left foot (the right one
    /// swings). Phases by row: 0–1 double support (step 0), 2 shift_com, 3 unload, 4–5
    /// lift, 6–7 single support, 8 lower, 9 reload, 10 shift back, 11 double support
    /// (all step 1).
    fn step_on_the_left() -> Vec<(&'static str, Vec<f64>)> {
        let t: Vec<f64> = (0..12).map(|i| i as f64 * 0.1).collect();
        let phase = vec![0., 0., 1., 2., 3., 3., 4., 4., 5., 6., 7., 0.];
        let step = vec![0., 0., 1., 1., 1., 1., 1., 1., 1., 1., 1., 1.];
        // Both in contact (3); from shift_com the right is the swing foot (+8); out of the
        // contact set in lift, single support and lower (1 + 8 = 9); touch-down at row 9,
        // late (plan_events 1 | 4 there, 4 stays).
        let flags = vec![3., 3., 11., 11., 9., 9., 9., 9., 9., 11., 11., 3.];
        let events = vec![0., 0., 0., 0., 0., 0., 0., 0., 4., 5., 4., 4.];
        // The reference of the right sole: lifts 10 mm and 30 mm, holds 30, lowers to 10.
        let ref_z = vec![NAN, NAN, 0., 0., 0.01, 0.03, 0.03, 0.03, 0.01, 0., 0., NAN];
        let ref_x = vec![NAN, NAN, 0., 0., 0., 0., 0., 0., 0., 0., 0., NAN];
        let ref_y = vec![
            NAN, NAN, -0.1, -0.1, -0.1, -0.1, -0.1, -0.1, -0.1, -0.1, -0.1, NAN,
        ];
        // The estimate of the right sole: 1 mm below the reference on every swing row.
        let sole_z: Vec<f64> = ref_z
            .iter()
            .map(|z| if z.is_nan() { 0.0 } else { z - 0.001 })
            .collect();
        vec![
            ("t_s", t),
            ("controller_state", vec![3.; 12]),
            ("phase", phase),
            ("step", step),
            ("contact_flags", flags),
            ("plan_events", events),
            ("swing_ref_x", ref_x),
            ("swing_ref_y", ref_y),
            ("swing_ref_z", ref_z),
            ("sole_l_x", vec![0.; 12]),
            ("sole_l_y", vec![0.; 12]),
            ("sole_l_z", vec![0.; 12]),
            ("sole_r_x", vec![0.; 12]),
            ("sole_r_y", vec![-0.1; 12]),
            ("sole_r_z", sole_z),
        ]
    }

    fn figures(cols: &[(&str, Vec<f64>)], offset: Option<[f64; 3]>) -> ContactFigures {
        let rec = csv(cols);
        let t = rec.column("t_s").unwrap().to_vec();
        let controlled = vec![true; rec.len()];
        contact_figures(&rec, &t, &controlled, offset).unwrap()
    }

    #[test]
    fn phases_tile_the_controlled_rows() {
        let f = figures(&step_on_the_left(), None);
        let names: Vec<(&str, u32, f64, f64)> = f
            .phases
            .iter()
            .map(|p| (p.name.as_str(), p.step, p.start_s, p.end_s))
            .collect();
        let expected = [
            ("double_support", 0, 0.0, 0.2),
            ("shift_com", 1, 0.2, 0.3),
            ("unload", 1, 0.3, 0.4),
            ("lift", 1, 0.4, 0.6),
            ("single_support", 1, 0.6, 0.8),
            ("lower", 1, 0.8, 0.9),
            ("reload", 1, 0.9, 1.0),
            ("shift_back", 1, 1.0, 1.1),
            ("double_support", 1, 1.1, 1.1),
        ];
        assert_eq!(names.len(), expected.len(), "{names:?}");
        for (got, want) in names.iter().zip(expected) {
            assert_eq!((got.0, got.1), (want.0, want.1));
            assert!(
                (got.2 - want.2).abs() < 1e-12 && (got.3 - want.3).abs() < 1e-12,
                "{got:?}"
            );
        }
    }

    #[test]
    fn single_support_from_the_telemetry_without_ground_truth() {
        let f = figures(&step_on_the_left(), None);
        // Rows 4–8 have one foot in the contact set: four steps of 0.1 s between them.
        assert!((f.single_support_s.unwrap() - 0.4).abs() < 1e-12);
        assert_eq!(f.single_support_source.as_deref(), Some("telemetry"));
    }

    #[test]
    fn single_support_prefers_the_ground_truth() {
        let mut cols = step_on_the_left();
        // The true right sole leaves the ground one row after the law lifts it (row 5) and
        // stays up through row 8; row 6 has no ground truth (lost), which does not split
        // the single support.
        let r = vec![4., 4., 4., 4., 4., 0., NAN, 0., 0., 4., 4., 4.];
        let l = vec![4., 4., 4., 4., 4., 4., NAN, 4., 4., 4., 4., 4.];
        cols.push(("gt_contacts_l", l));
        cols.push(("gt_contacts_r", r));
        let f = figures(&cols, None);
        assert_eq!(f.single_support_source.as_deref(), Some("ground_truth"));
        // Rows with truth 0–5, 7–11; single at 5, 7, 8: (5, 7) 0.2 s and (7, 8) 0.1 s;
        // (8, 9) not, row 9 has both feet down.
        assert!(
            (f.single_support_s.unwrap() - 0.3).abs() < 1e-12,
            "{:?}",
            f.single_support_s
        );
    }

    #[test]
    fn swing_error_of_the_estimate_per_phase() {
        let f = figures(&step_on_the_left(), None);
        let s = f.swing_tracking.unwrap();
        assert_eq!(s.source, "estimate");
        assert!(f.swing_tracking_estimate.is_none());
        // Rows 4–8: the estimate 1 mm below the reference everywhere.
        assert_eq!(s.all.samples, 5);
        assert!((s.all.rms_m.unwrap() - 0.001).abs() < 1e-12);
        assert!((s.all.max_m.unwrap() - 0.001).abs() < 1e-12);
        let keys: Vec<&str> = s.phases.keys().map(String::as_str).collect();
        assert_eq!(keys, ["lift", "lower", "single_support"]);
        assert_eq!(s.phases["lift"].samples, 2);
        assert_eq!(s.phases["lower"].samples, 1);
        // No ground truth, no stance slip.
        assert_eq!(f.stance_slip_mm, None);
    }

    #[test]
    fn swing_error_and_stance_slip_from_the_ground_truth() {
        let mut cols = step_on_the_left();
        // The simulator's world is the controller's moved by (1, 2, 0): the true right sole
        // is at the reference, 3 mm to its side (y) during the lift (rows 4, 5) and 4 mm
        // ahead (x) in single support and lower (rows 6–8).
        let o = [1.0, 2.0, 0.0];
        let ref_y = cols.iter().find(|c| c.0 == "swing_ref_y").unwrap().1.clone();
        let ref_z = cols.iter().find(|c| c.0 == "swing_ref_z").unwrap().1.clone();
        let mut x = vec![o[0]; 12];
        let mut y: Vec<f64> = (0..12).map(|_| -0.1 + o[1]).collect();
        let z: Vec<f64> = ref_z.iter().map(|v| if v.is_nan() { 0.0 } else { *v }).collect();
        for i in 4..6 {
            y[i] = ref_y[i] + o[1] + 0.003;
        }
        for xi in &mut x[6..9] {
            *xi += 0.004;
        }
        cols.push(("gt_sole_r_x", x));
        cols.push(("gt_sole_r_y", y));
        cols.push(("gt_sole_r_z", z));
        // The true stance (left) sole slides 0.3 mm along x and 0.4 mm along y during the
        // swing rows: 0.5 mm from where it was at the window's first row (row 4).
        let mut lx = vec![o[0]; 12];
        let mut ly = vec![o[1]; 12];
        lx[7] += 0.0003;
        ly[7] += 0.0004;
        lx[8] += 0.0001;
        cols.push(("gt_sole_l_x", lx));
        cols.push(("gt_sole_l_y", ly));
        cols.push(("gt_sole_l_z", vec![0.0; 12]));
        let f = figures(&cols, Some(o));
        let s = f.swing_tracking.unwrap();
        assert_eq!(s.source, "ground_truth");
        // Errors 3, 3, 4, 4, 4 mm: RMS √((2·9 + 3·16)/5) = √13.2 mm.
        assert!((s.all.rms_m.unwrap() - 13.2f64.sqrt() * 1e-3).abs() < 1e-12);
        assert!((s.all.max_m.unwrap() - 0.004).abs() < 1e-12);
        assert!((s.phases["lift"].rms_m.unwrap() - 0.003).abs() < 1e-12);
        assert!((s.phases["single_support"].max_m.unwrap() - 0.004).abs() < 1e-12);
        // The estimate is still 1 mm off.
        let e = f.swing_tracking_estimate.unwrap();
        assert!((e.all.rms_m.unwrap() - 0.001).abs() < 1e-12);
        assert!(
            (f.stance_slip_mm.unwrap() - 0.5).abs() < 1e-9,
            "{:?}",
            f.stance_slip_mm
        );
    }

    #[test]
    fn touchdowns_are_feet_entering_the_contact_set() {
        let f = figures(&step_on_the_left(), None);
        assert_eq!(
            f.touchdowns,
            [Touchdown {
                foot: "right".into(),
                time_s: 0.9,
                step: 1,
                early: false,
                late: true,
                recovery: false,
            }]
        );
        // An early touch-down of the left foot in a second recording, with the row of the
        // touch-down lost: found on the next row, whose flags say early.
        let cols = vec![
            ("t_s", vec![0.0, 0.1, 0.2, 0.3]),
            ("controller_state", vec![3.; 4]),
            ("contact_flags", vec![6., 6., 7., 7.]),
            ("plan_events", vec![0., 0., 2., 2.]),
            ("step", vec![2.; 4]),
        ];
        let f = figures(&cols, None);
        assert_eq!(f.touchdowns.len(), 1);
        assert_eq!(f.touchdowns[0].foot, "left");
        assert!(f.touchdowns[0].early && !f.touchdowns[0].late && !f.touchdowns[0].recovery);
        assert_eq!((f.capture_releases, f.recovery_steps), (0, 0));
        // No phase column: no phases, no swing figures; single support from the flags
        // (rows 0–1 have the right foot only: 0.1 s).
        assert!(f.phases.is_empty() && f.swing_tracking.is_none());
        assert!((f.single_support_s.unwrap() - 0.1).abs() < 1e-12);
    }

    /// A capture release and two recovery steps, each bit counted once per rising edge
    /// over the controlled rows (the first controlled row counts); the recovery's landing
    /// is marked.
    #[test]
    fn capture_releases_and_recovery_steps_are_counted_once_each() {
        let cols = vec![
            ("t_s", (0..9).map(|i| 0.1 * i as f64).collect()),
            ("controller_state", vec![3., 3., 3., 3., 3., 3., 1., 3., 3.]),
            ("contact_flags", vec![3., 3., 1., 3., 3., 3., 3., 1., 3.]),
            ("plan_events", vec![64., 96., 64., 193., 128., 32., 0., 64., 193.]),
            ("step", vec![1.; 9]),
        ];
        let f = figures(&cols, None);
        // 64 on rows 0–3, again on 7–8 (row 6 is not controlled; row 5 had it off);
        // 32 on rows 1 and 5; 128 (a landing moved) on rows 3–4 and 8.
        assert_eq!((f.capture_releases, f.recovery_steps), (2, 2));
        assert_eq!(f.step_adjustments, 2);
        assert_eq!(f.touchdowns.len(), 2, "{:?}", f.touchdowns);
        assert!(f.touchdowns.iter().all(|t| t.recovery && t.foot == "right"));
    }

    #[test]
    fn the_first_controlled_row_is_no_touchdown() {
        // Before the take-over the flags are 0 (no law yet); under control both feet.
        let cols = vec![
            ("t_s", vec![0.0, 0.1, 0.2]),
            ("controller_state", vec![1., 3., 3.]),
            ("contact_flags", vec![0., 3., 3.]),
        ];
        let rec = csv(&cols);
        let t = rec.column("t_s").unwrap().to_vec();
        let controlled = [false, true, true];
        let f = contact_figures(&rec, &t, &controlled, None).unwrap();
        assert!(f.touchdowns.is_empty());
        let s = f.single_support_s.unwrap();
        assert!(s == 0.0 && s.is_sign_positive(), "{s}");
    }
}
