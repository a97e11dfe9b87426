//! `wbc-probe summarize`: the figures of a run (the demo's `summary.json`) from a
//! recording, optionally completed by the live probe's JSON and the plant's summary.
//!
//! Definitions (also in docs/probe.md):
//!
//! * *controlled rows*: ticks in which the controller drives the joints (blending or
//!   balancing). Latency, compute time and foot forces are taken over them.
//! * *CoM tracking*: `com − com_ref` on one axis (the one along which the reference moves
//!   most, unless given), over the controlled rows from `skip` seconds after the first one
//!   (the take-over transient is not tracking); RMS and largest magnitude.
//! * *slip*: horizontal distance of each true sole position from where it was in the first
//!   ground-truth row; the largest over the run and both feet.
//! * *min normal force*: the smallest vertical contact force of either foot over the
//!   controlled rows, true (ground truth) when available, else measured.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::contacts::{contact_figures, PhaseSpan, SwingTracking, Touchdown};
use crate::jitter::JitterReport;
use crate::latency::{ChannelReport, LatencyReport};
use crate::recording::Recording;
use crate::stats::Percentiles;
use wbc_ipc::plant_summary::PlantRunSummary;
use wbc_ipc::{SafeReason, LAW_COP_SATURATED, LAW_LOAD_ON_LEFT, LAW_LOAD_ON_RIGHT, LAW_TORQUE_SATURATED};

pub use crate::summary_table::table;
use crate::{controller_state_name, is_controlling, ProbeError};

/// Which CoM axis the tracking figures use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisChoice {
    /// The axis along which the reference moves most (y when it does not move).
    Auto,
    /// A given axis, 0 = x, 1 = y, 2 = z.
    Fixed(usize),
}

/// What `summarize` reads and writes.
#[derive(Debug, Clone)]
pub struct SummarizeOptions {
    /// The CSV written by `record`.
    pub recording: PathBuf,
    /// The JSON of `latency --json`, for the probe-side figures.
    pub latency: Option<PathBuf>,
    /// The plant's `--summary` JSON, for its fall flag.
    pub plant_summary: Option<PathBuf>,
    /// Where to write `summary.json`.
    pub out: Option<PathBuf>,
    /// CoM axis.
    pub axis: AxisChoice,
    /// Seconds of control excluded from the tracking figures.
    pub skip_s: f64,
    /// Time mode of the run, copied into the summary (`realtime`, `lockstep`, …).
    pub mode: String,
    /// The mode that was asked for, when it differs from `mode` (the demo falls back to
    /// lockstep on a machine that cannot hold real time); `None`: the same as `mode`.
    pub requested_mode: Option<String>,
    /// Why the run used `mode`, copied into the summary.
    pub mode_reason: Option<String>,
    /// The JSON of `jitter --json` (the demo's machine check), copied into the summary.
    pub jitter: Option<PathBuf>,
}

impl SummarizeOptions {
    /// Defaults: automatic axis, first second skipped, mode `unknown`.
    pub fn new(recording: PathBuf) -> Self {
        Self {
            recording,
            latency: None,
            plant_summary: None,
            out: None,
            axis: AxisChoice::Auto,
            skip_s: 1.0,
            mode: "unknown".into(),
            requested_mode: None,
            mode_reason: None,
            jitter: None,
        }
    }
}

/// CoM tracking error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComTracking {
    /// Whose CoM: `ground_truth` (the simulator's, the reference carried into its world,
    /// see [`summarize`]) or `estimate` (the controller's own, from its base estimate).
    #[serde(default = "estimate_source")]
    pub source: String,
    /// `x`, `y` or `z`.
    pub axis: String,
    /// RMS of `com − com_ref`, m (null without samples).
    pub rms_m: Option<f64>,
    /// Largest |`com − com_ref`|, m.
    pub max_m: Option<f64>,
    /// Samples used.
    pub samples: u64,
    /// Time from which samples are used, s (recording time).
    pub from_s: Option<f64>,
}

/// Per-foot contact figures.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FootFigures {
    /// Largest horizontal sole displacement, m.
    pub max_slip_m: Option<f64>,
    /// Smallest normal force over the controlled rows, N.
    pub min_normal_force_n: Option<f64>,
    /// Mean normal force over the controlled rows, N.
    pub mean_normal_force_n: Option<f64>,
}

/// How often the law saturated, in controlled ticks (`law_flags` of the telemetry).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Saturation {
    /// Ticks in which a torque was clipped to its limit or rate limit.
    pub torque_ticks: u64,
    /// Ticks in which a centre of pressure of `f*` was saturated onto its sole.
    pub cop_ticks: u64,
    /// Ticks in which one foot carried the whole load (the other was asked to pull).
    pub one_foot_ticks: u64,
}

/// Contact figures of both feet.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Feet {
    /// Largest slip of either sole, m (null without ground truth).
    pub max_slip_m: Option<f64>,
    /// Smallest normal force of either foot, N.
    pub min_normal_force_n: Option<f64>,
    /// `ground_truth` or `measured` (the controller's F/T-based estimate).
    pub force_source: String,
    /// `plant_summary` (every simulation step, when `--plant-summary` is given) or
    /// `ground_truth` (the recorded rows).
    pub slip_source: String,
    /// Left foot.
    pub left: FootFigures,
    /// Right foot.
    pub right: FootFigures,
}

/// Figures only the live probe sees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProbeFigures {
    /// Sensor → torque command taken by the probe, µs.
    pub sensor_to_probe_us: Percentiles,
    /// Loop period jitter, µs.
    pub jitter_us: Percentiles,
    /// Message rates and losses per channel.
    pub channels: std::collections::BTreeMap<String, ChannelReport>,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Span of the recording's time column, s.
    pub duration_s: f64,
    /// Time mode of the run: what actually ran.
    pub mode: String,
    /// The mode asked for (the same as `mode` unless the run fell back to another one).
    #[serde(default)]
    pub requested_mode: String,
    /// Why the run used `mode` (null when not given).
    #[serde(default)]
    pub mode_reason: Option<String>,
    /// The machine check of the run (`jitter --json`), when given; else null.
    #[serde(default)]
    pub jitter: Option<JitterReport>,
    /// True when the robot fell (ground truth, plant summary, or probe).
    pub fell: bool,
    /// CoM tracking after the first `skip` seconds of control, from the simulator's
    /// ground truth when the recording has it (`source` says which).
    pub com_tracking: ComTracking,
    /// The same from the controller's own CoM estimate (telemetry `com`), to set beside
    /// the truth: the estimate can hide an error the truth shows.
    #[serde(default)]
    pub com_tracking_estimate: Option<ComTracking>,
    /// How far the controller's CoM estimate is from the true CoM (3-D distance, the
    /// truth carried into the controller's world), over the controlled rows; null
    /// without ground truth.
    #[serde(default)]
    pub com_estimate_error: Option<EstimateError>,
    /// Each push the ground truth saw, in time order, with the robot's answer.
    #[serde(default)]
    pub pushes: Vec<PushResponse>,
    /// Slip and normal forces.
    pub feet: Feet,
    /// The contact plan's phases over the controlled rows, in order (from the telemetry's
    /// `phase` and `step`); empty for a recording without them.
    #[serde(default)]
    pub phases: Vec<PhaseSpan>,
    /// Seconds with exactly one sole in contact (null when the recording cannot tell).
    #[serde(default)]
    pub single_support_s: Option<f64>,
    /// Where `single_support_s` comes from: `ground_truth` (the plant's sole corners in
    /// contact) or `telemetry` (the law's contact set).
    #[serde(default)]
    pub single_support_source: Option<String>,
    /// Swing sole against its reference during lift, single support and lower, from the
    /// ground truth when the recording has it (`source` says which); null without swing.
    #[serde(default)]
    pub swing_tracking: Option<SwingTracking>,
    /// The same from the controller's own sole estimate, beside the truth.
    #[serde(default)]
    pub swing_tracking_estimate: Option<SwingTracking>,
    /// Largest horizontal slip of the true stance sole within a single support, mm.
    #[serde(default)]
    pub stance_slip_mm: Option<f64>,
    /// Every touch-down, in time order.
    #[serde(default)]
    pub touchdowns: Vec<Touchdown>,
    /// Times a foot was released by the capture point (the robot stood on one foot).
    #[serde(default)]
    pub capture_releases: u32,
    /// Push-recovery steps decided.
    #[serde(default)]
    pub recovery_steps: u32,
    /// Landings moved by the step adjustment while walking.
    #[serde(default)]
    pub step_adjustments: u32,
    /// Sensor → torque published, µs, controlled rows.
    pub latency_us: Percentiles,
    /// Compute time per tick, µs, controlled rows.
    pub compute_us: Percentiles,
    /// Saturation of the law in controlled ticks; null for a recording without the
    /// `law_flags` column.
    #[serde(default)]
    pub saturation: Option<Saturation>,
    /// Controller's deadline-miss counter at the end.
    pub deadline_misses: u64,
    /// Controller's tick counter at the end.
    pub ticks: u64,
    /// Controller's rejected-input counter at the end.
    pub rejected_inputs: u64,
    /// Controller's stale-tick counter at the end.
    pub stale_ticks: u64,
    /// Controller states in the order visited.
    pub controller_states: Vec<String>,
    /// The fault that sent the controller safe (`wbc_ipc::SafeReason`, e.g. "joint
    /// limits"), if one did; an ordered stop is not a fault.
    #[serde(default)]
    pub controller_fault: Option<String>,
    /// Time spent under control (blending or balancing), s.
    pub controlled_s: f64,
    /// Rows of the run: up to the last tick that got a new state from the robot.
    pub rows: u64,
    /// Rows after that (the controller ticking on stale inputs once the robot stopped),
    /// left out of every figure.
    pub rows_after_last_state: u64,
    /// Rows with ground truth.
    pub rows_with_ground_truth: u64,
    /// From `latency --json`, when given.
    pub probe: Option<ProbeFigures>,
    /// What a walk did (distance, speed, DCM error, slip, odometry drift); null for a run
    /// without footsteps or without ground truth.
    #[serde(default)]
    pub walk: Option<crate::analysis::walk::WalkFigures>,
}

fn estimate_source() -> String {
    "estimate".into()
}

/// How the robot answered one push (rows where the ground truth's external wrench is
/// not zero), from the CoM error of `com_tracking`'s source on the horizontal plane.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PushResponse {
    /// First and last recorded time the push was applied, s (recording time).
    pub start_s: f64,
    pub end_s: f64,
    /// Largest force applied, N (norm).
    pub force_n: f64,
    /// Largest horizontal CoM error from the push's start to the next push or the end, m.
    pub peak_error_m: Option<f64>,
    /// Seconds after the push's end until the horizontal CoM error stays below
    /// [`RECOVERED_BELOW_M`] for the rest of that interval; null when it never does.
    pub recovered_after_s: Option<f64>,
}

/// Distance between the controller's CoM estimate and the true CoM.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimateError {
    pub rms_m: Option<f64>,
    pub max_m: Option<f64>,
    /// Time of the largest distance, s (recording time).
    pub max_at_s: Option<f64>,
    pub samples: u64,
}

/// The error a push must be back under to count as recovered, m.
pub const RECOVERED_BELOW_M: f64 = 2.0e-3;

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

fn max_of(v: &[f64]) -> Option<f64> {
    v.iter().copied().filter(|x| x.is_finite()).reduce(f64::max)
}

/// What the plant's own summary (`wbc-plant --summary`) adds: it sees every simulation
/// step, the recording only the ticks the probe caught.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlantFacts {
    /// `final.fell`.
    pub fell: bool,
    /// `max_foot_slip_m`, the largest slip of either sole over the run.
    pub max_foot_slip_m: Option<f64>,
}

/// Computes the summary from `rec` (and the optional side inputs).
pub fn summarize(
    rec: &Recording,
    axis: AxisChoice,
    skip_s: f64,
    mode: &str,
    latency: Option<&LatencyReport>,
    plant: &PlantFacts,
) -> Result<Summary, ProbeError> {
    // After the robot's last state the controller keeps ticking on stale inputs until it
    // is stopped (and goes safe for that reason): those rows describe the shutdown, not
    // the run.
    let end = rows_with_state(rec);
    let rows_after_last_state = (rec.len() - end) as u64;
    let rec = &rec.truncated(end);
    let t = rec.column("t_s")?;
    let state = rec.column("controller_state")?;
    let n = rec.len();
    let controlled: Vec<bool> = state
        .iter()
        .map(|&s| s.is_finite() && is_controlling(s as u32))
        .collect();

    let times: Vec<f64> = t.iter().copied().filter(|x| x.is_finite()).collect();
    let duration_s = match (times.first(), times.last()) {
        (Some(a), Some(b)) => b - a,
        _ => 0.0,
    };

    let visited = visited_states(state);
    let controller_fault = controller_fault(rec);
    let controlled_s = controlled_time(t, &controlled);

    let estimate = com_tracking(rec, t, &controlled, axis, skip_s, None)?;
    let truth = match truth_offset(rec, &controlled)? {
        Some(offset) => Some(com_tracking(rec, t, &controlled, axis, skip_s, Some(offset))?),
        None => None,
    };
    let offset = truth_offset(rec, &controlled)?;
    let pushes = push_responses(rec, t, &controlled, offset)?;
    let com_estimate_error = match offset {
        Some(o) => Some(estimate_error(rec, t, &controlled, o)?),
        None => None,
    };
    let (com_tracking, com_tracking_estimate) = match truth {
        Some(truth) => (truth, Some(estimate)),
        None => (estimate, None),
    };
    let plan = contact_figures(rec, t, &controlled, offset)?;
    let mut feet = feet(rec, &controlled)?;
    if let Some(slip) = plant.max_foot_slip_m.filter(|v| v.is_finite()) {
        feet.max_slip_m = Some(slip);
        feet.slip_source = "plant_summary".into();
    }

    let pick = |name: &str| -> Result<Vec<f64>, ProbeError> {
        let c = rec.column(name)?;
        Ok((0..n).filter(|&i| controlled[i]).map(|i| c[i]).collect())
    };
    let latency_us = Percentiles::of_values(&pick("latency_us")?);
    let compute_us = Percentiles::of_values(&pick("compute_us")?);
    let counter =
        |name: &str| -> Result<u64, ProbeError> { Ok(max_of(rec.column(name)?).unwrap_or(0.0) as u64) };

    let saturation = saturation(rec, &controlled);
    let truth_fell = rec.get("gt_fell").is_some_and(|c| c.iter().any(|&v| v >= 1.0));
    let rows_with_ground_truth = rec
        .get("gt")
        .map_or(0, |c| c.iter().filter(|&&v| v >= 1.0).count()) as u64;
    Ok(Summary {
        duration_s,
        mode: mode.to_string(),
        requested_mode: mode.to_string(),
        mode_reason: None,
        jitter: None,
        fell: truth_fell || plant.fell || latency.is_some_and(|l| l.fell),
        com_tracking,
        com_tracking_estimate,
        com_estimate_error,
        pushes,
        feet,
        phases: plan.phases,
        single_support_s: plan.single_support_s,
        single_support_source: plan.single_support_source,
        swing_tracking: plan.swing_tracking,
        swing_tracking_estimate: plan.swing_tracking_estimate,
        stance_slip_mm: plan.stance_slip_mm,
        touchdowns: plan.touchdowns,
        capture_releases: plan.capture_releases,
        recovery_steps: plan.recovery_steps,
        step_adjustments: plan.step_adjustments,
        latency_us,
        compute_us,
        saturation,
        deadline_misses: counter("deadline_misses")?,
        ticks: counter("ticks")?,
        rejected_inputs: counter("rejected_inputs")?,
        stale_ticks: counter("stale_ticks")?,
        controller_states: visited,
        controller_fault,
        controlled_s,
        rows: n as u64,
        rows_after_last_state,
        rows_with_ground_truth,
        probe: latency.map(|l| ProbeFigures {
            sensor_to_probe_us: l.sensor_to_probe_us,
            jitter_us: l.jitter_us,
            channels: l.channels.clone(),
        }),
        walk: crate::analysis::walk::walk_figures(rec, &controlled),
    })
}

/// The rows up to the last tick that got a new state from the robot (all of them for a
/// recording without `state_seq`).
fn rows_with_state(rec: &Recording) -> usize {
    match rec.get("state_seq") {
        Some(seq) => (1..seq.len())
            .rev()
            .find(|&i| seq[i] > seq[i - 1])
            .map_or(seq.len(), |i| i + 1),
        None => rec.len(),
    }
}

/// The controller states in the order visited.
fn visited_states(state: &[f64]) -> Vec<String> {
    let mut visited: Vec<String> = Vec::new();
    let mut last_state: Option<u32> = None;
    for &s in state {
        if s.is_finite() && last_state != Some(s as u32) {
            last_state = Some(s as u32);
            visited.push(controller_state_name(s as u32));
        }
    }
    visited
}

/// The name of the first fault that sent the controller safe, if one did.
fn controller_fault(rec: &Recording) -> Option<String> {
    rec.get("fault").and_then(|codes| {
        codes
            .iter()
            .filter(|c| c.is_finite())
            .find_map(|&c| SafeReason::try_from(c as u32).ok().filter(|r| r.is_fault()))
            .map(|r| r.name().to_string())
    })
}

/// Time under control: sum of the time steps between consecutive controlled rows.
fn controlled_time(t: &[f64], controlled: &[bool]) -> f64 {
    let mut controlled_s = 0.0;
    let mut prev: Option<f64> = None;
    for i in 0..t.len() {
        if controlled[i] && t[i].is_finite() {
            if let Some(p) = prev {
                controlled_s += (t[i] - p).max(0.0);
            }
            prev = Some(t[i]);
        } else {
            prev = None;
        }
    }
    controlled_s
}

/// How often the law saturated in controlled rows; `None` without `law_flags`.
fn saturation(rec: &Recording, controlled: &[bool]) -> Option<Saturation> {
    rec.get("law_flags").map(|flags| {
        let mut out = Saturation::default();
        for i in (0..rec.len()).filter(|&i| controlled[i] && flags[i].is_finite()) {
            let f = flags[i] as u32;
            out.torque_ticks += u64::from(f & LAW_TORQUE_SATURATED != 0);
            out.cop_ticks += u64::from(f & LAW_COP_SATURATED != 0);
            out.one_foot_ticks += u64::from(f & (LAW_LOAD_ON_LEFT | LAW_LOAD_ON_RIGHT) != 0);
        }
        out
    })
}

/// Names of the CoM axes, by index.
pub const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

/// The axis (0 x, 1 y, 2 z) along which `com_ref` spans the largest range over `rows`;
/// y, the seed's lateral sway, when the reference does not move.
pub fn moving_axis(rec: &Recording, rows: &[usize]) -> Result<usize, ProbeError> {
    let mut best = (1usize, 1e-9);
    for (k, a) in AXIS_NAMES.iter().enumerate() {
        let c = rec.column(&format!("com_ref_{a}"))?;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in rows.iter().map(|&i| c[i]).filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if hi - lo > best.1 {
            best = (k, hi - lo);
        }
    }
    Ok(best.0)
}

/// The controller's world in the simulator's: the controller puts its world at the
/// support sole at take-over (z up, axes those of the sole, which the plant starts flat and
/// facing +x), so its frame and the simulator's differ by a translation, fixed from then
/// on. It is taken at the first controlled row with ground truth as `gt_com − com`, where
/// the controller's estimate is exact up to its model (a few µm on a robot standing
/// still). `None` without ground-truth CoM columns.
pub fn truth_offset(rec: &Recording, controlled: &[bool]) -> Result<Option<[f64; 3]>, ProbeError> {
    let (Some(gt), Some(_)) = (rec.get("gt"), rec.get("gt_com_x")) else {
        return Ok(None);
    };
    let Some(i) = (0..rec.len()).find(|&i| controlled[i] && gt[i] >= 1.0) else {
        return Ok(None);
    };
    let mut offset = [0.0; 3];
    for (k, a) in AXIS_NAMES.iter().enumerate() {
        offset[k] = rec.column(&format!("gt_com_{a}"))?[i] - rec.column(&format!("com_{a}"))?[i];
    }
    Ok(offset.iter().all(|v| v.is_finite()).then_some(offset))
}

/// The CoM of row `i` on axis `k`: the controller's estimate (`offset` None) or the
/// ground truth carried into the controller's world (NaN on rows without ground truth).
fn com_at(rec: &Recording, offset: Option<[f64; 3]>, k: usize) -> Result<Vec<f64>, ProbeError> {
    let a = AXIS_NAMES[k];
    Ok(match offset {
        None => rec.column(&format!("com_{a}"))?.to_vec(),
        Some(o) => {
            let gt = rec.column("gt")?;
            rec.column(&format!("gt_com_{a}"))?
                .iter()
                .zip(gt)
                .map(|(&c, &g)| if g >= 1.0 { c - o[k] } else { f64::NAN })
                .collect()
        }
    })
}

fn com_tracking(
    rec: &Recording,
    t: &[f64],
    controlled: &[bool],
    axis: AxisChoice,
    skip_s: f64,
    truth_offset: Option<[f64; 3]>,
) -> Result<ComTracking, ProbeError> {
    let first = (0..t.len())
        .find(|&i| controlled[i] && t[i].is_finite())
        .map(|i| t[i]);
    let from = first.map(|t0| t0 + skip_s);
    let rows: Vec<usize> = match from {
        Some(from) => (0..t.len()).filter(|&i| controlled[i] && t[i] >= from).collect(),
        None => Vec::new(),
    };
    let axis = match axis {
        AxisChoice::Fixed(k) => k.min(2),
        AxisChoice::Auto => moving_axis(rec, &rows)?,
    };
    let a = AXIS_NAMES[axis];
    let com = com_at(rec, truth_offset, axis)?;
    let com_ref = rec.column(&format!("com_ref_{a}"))?;
    let errors: Vec<f64> = rows
        .iter()
        .map(|&i| com[i] - com_ref[i])
        .filter(|e| e.is_finite())
        .collect();
    let (rms, max) = if errors.is_empty() {
        (None, None)
    } else {
        let ms = errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64;
        (Some(ms.sqrt()), errors.iter().map(|e| e.abs()).reduce(f64::max))
    };
    Ok(ComTracking {
        source: if truth_offset.is_some() {
            "ground_truth"
        } else {
            "estimate"
        }
        .into(),
        axis: a.to_string(),
        rms_m: rms,
        max_m: max,
        samples: errors.len() as u64,
        from_s: from,
    })
}

fn estimate_error(
    rec: &Recording,
    t: &[f64],
    controlled: &[bool],
    offset: [f64; 3],
) -> Result<EstimateError, ProbeError> {
    let mut truth = Vec::with_capacity(3);
    let mut estimate = Vec::with_capacity(3);
    for k in 0..3 {
        truth.push(com_at(rec, Some(offset), k)?);
        estimate.push(com_at(rec, None, k)?);
    }
    let d: Vec<(f64, f64)> = (0..rec.len())
        .filter(|&i| controlled[i])
        .map(|i| {
            let e = (0..3)
                .map(|k| (estimate[k][i] - truth[k][i]).powi(2))
                .sum::<f64>();
            (t[i], e.sqrt())
        })
        .filter(|(_, e)| e.is_finite())
        .collect();
    let worst = d.iter().copied().reduce(|a, b| if b.1 > a.1 { b } else { a });
    Ok(EstimateError {
        rms_m: (!d.is_empty()).then(|| (d.iter().map(|(_, e)| e * e).sum::<f64>() / d.len() as f64).sqrt()),
        max_m: worst.map(|w| w.1),
        max_at_s: worst.map(|w| w.0),
        samples: d.len() as u64,
    })
}

/// The pushes of the ground truth's `gt_ext_*` columns and the CoM error around each,
/// horizontal (x, y) norm of `com − com_ref`, from the truth when `truth_offset` is given.
fn push_responses(
    rec: &Recording,
    t: &[f64],
    controlled: &[bool],
    truth_offset: Option<[f64; 3]>,
) -> Result<Vec<PushResponse>, ProbeError> {
    let (Some(fx), Some(fy), Some(fz)) = (rec.get("gt_ext_fx"), rec.get("gt_ext_fy"), rec.get("gt_ext_fz"))
    else {
        return Ok(Vec::new());
    };
    let force: Vec<f64> = (0..rec.len())
        .map(|i| (fx[i] * fx[i] + fy[i] * fy[i] + fz[i] * fz[i]).sqrt())
        .collect();
    // Windows of rows with a force on the robot, consecutive among the rows with ground
    // truth: a recorder that lost a few rows to a busy machine does not split a push.
    let mut windows: Vec<(usize, usize)> = Vec::new();
    let mut pushing = false;
    for i in (0..rec.len()).filter(|&i| force[i].is_finite()) {
        if force[i] > 0.0 {
            match windows.last_mut() {
                Some((_, end)) if pushing => *end = i,
                _ => windows.push((i, i)),
            }
        }
        pushing = force[i] > 0.0;
    }
    let ex = com_at(rec, truth_offset, 0)?;
    let ey = com_at(rec, truth_offset, 1)?;
    let (rx, ry) = (rec.column("com_ref_x")?, rec.column("com_ref_y")?);
    let error: Vec<f64> = (0..rec.len())
        .map(|i| (ex[i] - rx[i]).hypot(ey[i] - ry[i]))
        .collect();
    let mut out = Vec::new();
    for (w, &(start, end)) in windows.iter().enumerate() {
        let until = windows.get(w + 1).map_or(rec.len(), |next| next.0);
        let rows: Vec<usize> = (start..until)
            .filter(|&i| controlled[i] && error[i].is_finite())
            .collect();
        let peak = max_of(&rows.iter().map(|&i| error[i]).collect::<Vec<_>>());
        // The last row at or above the bound; recovered just after it.
        let recovered = match rows.iter().rev().find(|&&i| error[i] >= RECOVERED_BELOW_M) {
            None => Some(0.0),
            Some(&i) if rows.last() != Some(&i) => Some((t[i] - t[end]).max(0.0)),
            Some(_) => None,
        };
        out.push(PushResponse {
            start_s: t[start],
            end_s: t[end],
            force_n: force[start..=end].iter().copied().fold(0.0, f64::max),
            peak_error_m: peak,
            recovered_after_s: recovered,
        });
    }
    Ok(out)
}

fn feet(rec: &Recording, controlled: &[bool]) -> Result<Feet, ProbeError> {
    let n = rec.len();
    let truth_rows: Vec<usize> = match rec.get("gt") {
        Some(g) => (0..n).filter(|&i| g[i] >= 1.0).collect(),
        None => Vec::new(),
    };
    let use_truth = truth_rows.iter().any(|&i| controlled[i]);
    let mut out = Feet {
        force_source: if use_truth { "ground_truth" } else { "measured" }.to_string(),
        slip_source: "ground_truth".into(),
        ..Feet::default()
    };
    for (f, foot) in ["l", "r"].iter().enumerate() {
        let mut fig = FootFigures::default();
        if let (Some(x), Some(y), Some(&i0)) = (
            rec.get(&format!("gt_sole_{foot}_x")),
            rec.get(&format!("gt_sole_{foot}_y")),
            truth_rows.iter().find(|&&i| {
                rec.get(&format!("gt_sole_{foot}_x"))
                    .is_some_and(|c| c[i].is_finite())
            }),
        ) {
            let slip: Vec<f64> = truth_rows
                .iter()
                .map(|&i| (x[i] - x[i0]).hypot(y[i] - y[i0]))
                .collect();
            fig.max_slip_m = max_of(&slip);
        }
        let fz = if use_truth {
            rec.column(&format!("gt_wrench_{foot}_fz"))?
        } else {
            rec.column(&format!("wrench_meas_{foot}_fz"))?
        };
        let forces: Vec<f64> = (0..n)
            .filter(|&i| controlled[i] && (!use_truth || truth_rows.binary_search(&i).is_ok()))
            .map(|i| fz[i])
            .filter(|v| v.is_finite())
            .collect();
        fig.min_normal_force_n = forces.iter().copied().reduce(f64::min);
        if !forces.is_empty() {
            fig.mean_normal_force_n = finite(forces.iter().sum::<f64>() / forces.len() as f64);
        }
        if f == 0 {
            out.left = fig;
        } else {
            out.right = fig;
        }
    }
    let both = |a: Option<f64>, b: Option<f64>, pick: fn(f64, f64) -> f64| match (a, b) {
        (Some(a), Some(b)) => Some(pick(a, b)),
        (a, b) => a.or(b),
    };
    out.max_slip_m = both(out.left.max_slip_m, out.right.max_slip_m, f64::max);
    out.min_normal_force_n = both(
        out.left.min_normal_force_n,
        out.right.min_normal_force_n,
        f64::min,
    );
    Ok(out)
}

/// The facts the summary takes from a plant's `--summary` file: `final.fell`, and the
/// larger of the two feet's `max_foot_slip_m` (the plant writes one figure per foot).
pub fn plant_facts(plant: &PlantRunSummary) -> PlantFacts {
    PlantFacts {
        fell: plant.final_state.fell,
        max_foot_slip_m: Some(plant.max_foot_slip_m.max()),
    }
}

/// Reads the inputs, computes the summary and writes it to `opts.out`.
pub fn run(opts: &SummarizeOptions) -> Result<Summary, ProbeError> {
    let rec = Recording::load(&opts.recording)?;
    let latency = match &opts.latency {
        Some(p) => Some(read_json::<LatencyReport>(p)?),
        None => None,
    };
    let plant = match &opts.plant_summary {
        Some(p) => plant_facts(&read_json::<PlantRunSummary>(p)?),
        None => PlantFacts::default(),
    };
    let mut summary = summarize(&rec, opts.axis, opts.skip_s, &opts.mode, latency.as_ref(), &plant)?;
    if let Some(m) = &opts.requested_mode {
        summary.requested_mode = m.clone();
    }
    summary.mode_reason = opts.mode_reason.clone();
    if let Some(p) = &opts.jitter {
        summary.jitter = Some(read_json::<JitterReport>(p)?);
    }
    if let Some(out) = &opts.out {
        crate::latency::write_json(out, &summary)?;
    }
    Ok(summary)
}

/// Reads a JSON file the probe wrote (a report, a case, a summary); an error names the file
/// and, for a parse error, the line. The one reader of the probe's files, so that every
/// command reports a bad file alike.
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, ProbeError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| ProbeError::file(path, format!("cannot read: {e}")))?;
    serde_json::from_str(&text).map_err(|e| ProbeError::Parse {
        path: path.to_path_buf(),
        line: e.line(),
        message: e.to_string(),
    })
}
