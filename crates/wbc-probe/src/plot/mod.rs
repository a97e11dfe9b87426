//! `wbc-probe plot`: PNG figures from a recording.
//!
//! * `com.png`: the CoM along the reference's axis of motion and its reference over time,
//!   and below the tracking error;
//! * `feet_normal_force.png`: the normal force of each foot, true (ground truth) and as
//!   the controller measured it;
//!
//!   both with the contact plan's phases shaded (single support darker, from the
//!   telemetry's `phase` column when the recording has it);
//! * `joint_torques.png`: the commanded joint torques, one panel per limb;
//! * `latency_histogram.png`: sensor → torque latency and compute time, controlled ticks;
//! * a walk's top view and DCM tracking, when the recording is a walk ([`walk`]).
//!
//! Text is drawn with the DejaVu Sans font compiled into the binary (crate `dejavu`), so
//! plotting needs no font installed on the machine.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::recording::Recording;
use crate::stats::Percentiles;
use crate::{is_controlling, ProbeError};

pub mod walk;

pub use walk::SoleBox;

/// Figure size in pixels.
const SIZE: (u32, u32) = (1400, 800);
pub(crate) const FONT: &str = "sans-serif";

static FONT_ONCE: Once = Once::new();

pub(crate) fn register_font() {
    FONT_ONCE.call_once(|| {
        // DejaVu Sans is a valid TrueType font; should registration ever fail, plotters
        // reports the missing font when drawing the first text, with the figure's name.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// The figures written, in order.
pub const FIGURES: [&str; 4] = [
    "com.png",
    "feet_normal_force.png",
    "joint_torques.png",
    "latency_histogram.png",
];

/// Draws every figure of `input` into `out_dir` (created if needed), a walk's with the
/// footprints of `sole`; returns their paths.
pub fn run(input: &Path, out_dir: &Path, sole: &SoleBox) -> Result<Vec<PathBuf>, ProbeError> {
    let rec = Recording::load(input)?;
    if rec.is_empty() {
        return Err(ProbeError::file(input, "the recording has no rows"));
    }
    std::fs::create_dir_all(out_dir).map_err(|e| ProbeError::file(out_dir, format!("cannot create: {e}")))?;
    register_font();
    let paths: Vec<PathBuf> = FIGURES.iter().map(|f| out_dir.join(f)).collect();
    com(&rec, &paths[0])?;
    feet(&rec, &paths[1])?;
    torques(&rec, &paths[2])?;
    latency(&rec, &paths[3])?;
    let mut paths = paths;
    paths.extend(walk::run(&rec, out_dir, sole)?);
    Ok(paths)
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
/// Points of one curve.
type Curve = Vec<(f64, f64)>;
/// A curve to draw: legend label, points, style, dashed.
type StyledCurve = (String, Curve, ShapeStyle, bool);
/// One panel of joint torques: limb name and its (joint name, curve) pairs.
type Panel = (String, Vec<(String, Curve)>);

fn plot_err(path: &Path) -> impl Fn(String) -> ProbeError + '_ {
    move |message| ProbeError::Plot {
        path: path.to_path_buf(),
        message,
    }
}

/// Range covering `values` (finite ones) with a margin; `fallback` when there are none.
fn range_of<'a>(values: impl IntoIterator<Item = &'a f64>, fallback: Range<f64>) -> Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &v in values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if lo > hi {
        return fallback;
    }
    let pad = if hi - lo > 1e-12 {
        0.05 * (hi - lo)
    } else {
        lo.abs().max(1.0) * 0.05
    };
    (lo - pad)..(hi + pad)
}

/// (t, y) pairs of the rows where both are finite.
fn series(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    t.iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(&a, &b)| (a, b))
        .collect()
}

/// The time of the first controlled row (take-over), if any.
fn takeover(rec: &Recording) -> Result<Option<f64>, ProbeError> {
    let t = rec.column("t_s")?;
    let s = rec.column("controller_state")?;
    Ok((0..rec.len())
        .find(|&i| s[i].is_finite() && is_controlling(s[i] as u32) && t[i].is_finite())
        .map(|i| t[i]))
}

/// The axis along which the CoM reference moves most over the controlled rows, as in
/// `summarize`.
fn reference_axis(rec: &Recording) -> Result<&'static str, ProbeError> {
    let rows = controlled_rows(rec)?;
    Ok(crate::summarize::AXIS_NAMES[crate::summarize::moving_axis(rec, &rows)?])
}

/// The rows the controller was in charge of (blending or balancing).
fn controlled_rows(rec: &Recording) -> Result<Vec<usize>, ProbeError> {
    let s = rec.column("controller_state")?;
    Ok((0..rec.len())
        .filter(|&i| s[i].is_finite() && is_controlling(s[i] as u32))
        .collect())
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn draw_takeover<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    at: Option<f64>,
    y: &Range<f64>,
) -> Result<(), String> {
    if let Some(t0) = at {
        chart
            .draw_series(DashedLineSeries::new(
                vec![(t0, y.start), (t0, y.end)],
                6,
                4,
                BLACK.mix(0.5).stroke_width(1),
            ))
            .map_err(|e| e.to_string())?
            .label("controller takes over")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
    }
    Ok(())
}

/// The shaded spans of the contact plan: (start, end, single support). Phases other than
/// double support are shaded, single support (the swing foot out of the contact set: lift,
/// single_support, lower) darker than the transitions around it.
fn plan_spans(rec: &Recording) -> Result<Vec<(f64, f64, bool)>, ProbeError> {
    let t = rec.column("t_s")?;
    let s = rec.column("controller_state")?;
    let controlled: Vec<bool> = s
        .iter()
        .map(|&v| v.is_finite() && is_controlling(v as u32))
        .collect();
    Ok(crate::contacts::phase_spans(rec, t, &controlled)
        .into_iter()
        .filter(|p| p.name != "double_support" && p.end_s > p.start_s)
        .map(|p| {
            let single = matches!(p.name.as_str(), "lift" | "single_support" | "lower");
            (p.start_s, p.end_s, single)
        })
        .collect())
}

const SINGLE_SUPPORT_SHADE: RGBColor = RGBColor(255, 160, 60);
const TRANSITION_SHADE: RGBColor = RGBColor(150, 150, 150);

/// Shades the plan's spans under the curves, with one legend entry per kind present.
fn draw_plan<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    spans: &[(f64, f64, bool)],
    y: &Range<f64>,
) -> Result<(), String> {
    for (single, colour, alpha, label) in [
        (
            true,
            SINGLE_SUPPORT_SHADE,
            0.35,
            "single support (lift, hold, lower)",
        ),
        (false, TRANSITION_SHADE, 0.18, "CoM shift, unload, reload"),
    ] {
        let rects: Vec<_> = spans
            .iter()
            .filter(|s| s.2 == single)
            .map(|&(a, b, _)| Rectangle::new([(a, y.start), (b, y.end)], colour.mix(alpha).filled()))
            .collect();
        if rects.is_empty() {
            continue;
        }
        chart
            .draw_series(rects)
            .map_err(|e| e.to_string())?
            .label(label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], colour.mix(alpha).filled()));
    }
    Ok(())
}

/// Draws each curve (dashed or solid) with its legend entry.
fn draw_curves<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    curves: Vec<StyledCurve>,
) -> Result<(), String> {
    for (label, pts, style, dashed) in curves {
        let anno = if dashed {
            chart
                .draw_series(DashedLineSeries::new(pts, 6, 4, style))
                .map_err(|e| e.to_string())?
        } else {
            chart
                .draw_series(LineSeries::new(pts, style))
                .map_err(|e| e.to_string())?
        };
        anno.label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    Ok(())
}

fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    at: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(at)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font((FONT, 15))
        .draw()
        .map_err(|e| e.to_string())
}

fn com(rec: &Recording, path: &Path) -> Result<(), ProbeError> {
    let err = plot_err(path);
    let axis = reference_axis(rec)?;
    let t = rec.column("t_s")?;
    let com = rec.column(&format!("com_{axis}"))?;
    let reference = rec.column(&format!("com_ref_{axis}"))?;
    let state = rec.column("controller_state")?;
    let at = takeover(rec)?;
    // The reference is only meaningful once the controller runs; the CoM is shown
    // throughout.
    let ref_pts: Vec<(f64, f64)> = (0..rec.len())
        .filter(|&i| state[i].is_finite() && is_controlling(state[i] as u32))
        .filter(|&i| t[i].is_finite() && reference[i].is_finite())
        .map(|i| (t[i], reference[i]))
        .collect();
    let com_pts = series(t, com);
    let spans = plan_spans(rec)?;
    let err_pts: Vec<(f64, f64)> = (0..rec.len())
        .filter(|&i| state[i].is_finite() && is_controlling(state[i] as u32))
        .filter(|&i| t[i].is_finite() && com[i].is_finite() && reference[i].is_finite())
        .map(|i| (t[i], (com[i] - reference[i]) * 1e3))
        .collect();

    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let (top, bottom) = root.split_vertically(SIZE.1 * 62 / 100);
    let x = range_of(t, 0.0..1.0);
    let y = range_of(com_pts.iter().chain(&ref_pts).map(|p| &p.1), -0.05..0.05);
    {
        let mut chart = ChartBuilder::on(&top)
            .caption(
                format!("Centre of mass along {axis} and its reference"),
                (FONT, 24),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(80)
            .build_cartesian_2d(x.clone(), y.clone())
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .y_desc(format!("CoM {axis} [m]"))
            .label_style((FONT, 15))
            .draw()
            .map_err(|e| err(e.to_string()))?;
        draw_plan(&mut chart, &spans, &y).map_err(&err)?;
        chart
            .draw_series(LineSeries::new(com_pts, BLUE.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?
            .label("CoM (controller's estimate)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
        chart
            .draw_series(DashedLineSeries::new(ref_pts, 8, 5, RED.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?
            .label("CoM reference")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
        draw_takeover(&mut chart, at, &y).map_err(&err)?;
        legend(&mut chart, SeriesLabelPosition::UpperRight).map_err(&err)?;
    }
    let ye = range_of(err_pts.iter().map(|p| &p.1), -1.0..1.0);
    let mut chart = ChartBuilder::on(&bottom)
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(80)
        .build_cartesian_2d(x, ye.clone())
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc("error [mm]")
        .label_style((FONT, 15))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    for &(a, b, single) in &spans {
        let (colour, alpha) = if single {
            (SINGLE_SUPPORT_SHADE, 0.35)
        } else {
            (TRANSITION_SHADE, 0.18)
        };
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(a, ye.start), (b, ye.end)],
                colour.mix(alpha).filled(),
            )))
            .map_err(|e| err(e.to_string()))?;
    }
    chart
        .draw_series(LineSeries::new(err_pts, GREEN.mix(0.9).stroke_width(1)))
        .map_err(|e| err(e.to_string()))?
        .label(format!("CoM − reference along {axis} (under control)"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREEN));
    legend(&mut chart, SeriesLabelPosition::UpperRight).map_err(&err)?;
    root.present().map_err(|e| err(e.to_string()))
}

fn feet(rec: &Recording, path: &Path) -> Result<(), ProbeError> {
    let err = plot_err(path);
    let t = rec.column("t_s")?;
    let at = takeover(rec)?;
    let mut lines: Vec<StyledCurve> = Vec::new();
    let colours = [RGBColor(31, 119, 180), RGBColor(214, 39, 40)];
    for (f, (foot, name)) in [("l", "left"), ("r", "right")].into_iter().enumerate() {
        if let Some(gt) = rec.get(&format!("gt_wrench_{foot}_fz")) {
            let pts = series(t, gt);
            if !pts.is_empty() {
                lines.push((
                    format!("{name} foot, true"),
                    pts,
                    colours[f].stroke_width(2),
                    false,
                ));
            }
        }
        let meas = series(t, rec.column(&format!("wrench_meas_{foot}_fz"))?);
        lines.push((
            format!("{name} foot, measured by the controller"),
            meas,
            colours[f].mix(0.6).stroke_width(1),
            true,
        ));
    }
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let x = range_of(t, 0.0..1.0);
    let y = range_of(lines.iter().flat_map(|l| l.1.iter().map(|p| &p.1)), 0.0..400.0);
    let y = y.start.min(0.0)..y.end;
    let mut chart = ChartBuilder::on(&root)
        .caption("Normal contact force of each foot", (FONT, 24))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(80)
        .build_cartesian_2d(x, y.clone())
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc("normal force f_z [N]")
        .label_style((FONT, 15))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    draw_plan(&mut chart, &plan_spans(rec)?, &y).map_err(&err)?;
    draw_curves(&mut chart, lines).map_err(&err)?;
    draw_takeover(&mut chart, at, &y).map_err(&err)?;
    legend(&mut chart, SeriesLabelPosition::LowerRight).map_err(&err)?;
    root.present().map_err(|e| err(e.to_string()))
}

/// The limb a joint belongs to, from the iCub naming (`l_hip_pitch`, `torso_yaw`, …).
fn limb(name: &str) -> &'static str {
    let side_leg = |p: &str| {
        ["hip", "knee", "ankle"]
            .iter()
            .any(|j| name.starts_with(&format!("{p}_{j}")))
    };
    let side_arm = |p: &str| {
        ["shoulder", "elbow", "wrist"]
            .iter()
            .any(|j| name.starts_with(&format!("{p}_{j}")))
    };
    if side_leg("l") {
        "left leg"
    } else if side_leg("r") {
        "right leg"
    } else if name.starts_with("torso") {
        "torso"
    } else if side_arm("l") {
        "left arm"
    } else if side_arm("r") {
        "right arm"
    } else {
        "other joints"
    }
}

fn torques(rec: &Recording, path: &Path) -> Result<(), ProbeError> {
    let err = plot_err(path);
    let t = rec.column("t_s")?;
    let n = max_valid_joints(rec)?;
    let named = rec.meta.as_ref().is_some_and(|m| !m.joint_names.is_empty());
    // Panels in a fixed order; without names, groups of eight by index.
    let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
    for i in 0..n {
        let g = if named {
            limb(&rec.joint_name(i)).to_string()
        } else {
            format!(
                "joints {}–{}",
                i / 8 * 8,
                (i / 8 * 8 + 7).min(n.saturating_sub(1))
            )
        };
        match groups.iter_mut().find(|(k, _)| *k == g) {
            Some((_, v)) => v.push(i),
            None => groups.push((g, vec![i])),
        }
    }
    let order = [
        "left leg",
        "right leg",
        "torso",
        "left arm",
        "right arm",
        "other joints",
    ];
    groups.sort_by_key(|(g, _)| order.iter().position(|o| o == g).unwrap_or(0));
    // Joints the controller never drives (all zero) are left out and counted.
    let mut zero = 0usize;
    let mut panels: Vec<Panel> = Vec::new();
    for (g, joints) in groups {
        let mut lines = Vec::new();
        for i in joints {
            let c = rec.column(&format!("tau_{i}"))?;
            if c.iter().all(|v| !v.is_finite() || *v == 0.0) {
                zero += 1;
                continue;
            }
            lines.push((rec.joint_name(i), series(t, c)));
        }
        if !lines.is_empty() {
            panels.push((g, lines));
        }
    }
    let root = BitMapBackend::new(path, (SIZE.0, SIZE.1 * 3 / 2)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let title = if zero > 0 {
        format!("Commanded joint torques ({zero} joints always at 0 N·m not shown)")
    } else {
        "Commanded joint torques".to_string()
    };
    let body = root.titled(&title, (FONT, 26)).map_err(|e| err(e.to_string()))?;
    if panels.is_empty() {
        body.draw(&Text::new(
            "no joint torque in the recording",
            (40, 40),
            (FONT, 20),
        ))
        .map_err(|e| err(e.to_string()))?;
        return root.present().map_err(|e| err(e.to_string()));
    }
    let cols = if panels.len() > 1 { 2 } else { 1 };
    let rows = panels.len().div_ceil(cols);
    let areas = body.split_evenly((rows, cols));
    let x = range_of(t, 0.0..1.0);
    for ((group, lines), area) in panels.into_iter().zip(areas.iter()) {
        draw_torque_panel(area, &group, lines, x.clone()).map_err(&err)?;
    }
    root.present().map_err(|e| err(e.to_string()))
}

fn draw_torque_panel(
    area: &Area<'_>,
    group: &str,
    lines: Vec<(String, Vec<(f64, f64)>)>,
    x: Range<f64>,
) -> Result<(), String> {
    let y = range_of(lines.iter().flat_map(|l| l.1.iter().map(|p| &p.1)), -1.0..1.0);
    let mut chart = ChartBuilder::on(area)
        .caption(group, (FONT, 18))
        .margin(8)
        .x_label_area_size(34)
        .y_label_area_size(60)
        .build_cartesian_2d(x, y)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc("torque [N·m]")
        .label_style((FONT, 13))
        .draw()
        .map_err(|e| e.to_string())?;
    for (k, (name, pts)) in lines.into_iter().enumerate() {
        let colour = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(pts, colour.stroke_width(1)))
            .map_err(|e| e.to_string())?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font((FONT, 12))
        .draw()
        .map_err(|e| e.to_string())
}

fn max_valid_joints(rec: &Recording) -> Result<usize, ProbeError> {
    let n = rec.column("n")?;
    let mut k = n.iter().copied().filter(|v| v.is_finite()).fold(0.0, f64::max) as usize;
    // A recording without `n` rows of torques still plots whatever tau_i columns exist.
    k = k.min(rec.names().iter().filter(|c| c.starts_with("tau_")).count());
    Ok(k)
}

fn latency(rec: &Recording, path: &Path) -> Result<(), ProbeError> {
    let err = plot_err(path);
    let state = rec.column("controller_state")?;
    let pick = |name: &str| -> Result<Vec<f64>, ProbeError> {
        let c = rec.column(name)?;
        Ok((0..rec.len())
            .filter(|&i| state[i].is_finite() && is_controlling(state[i] as u32))
            .map(|i| c[i])
            .filter(|v| v.is_finite())
            .collect())
    };
    let lat = pick("latency_us")?;
    let comp = pick("compute_us")?;
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let body = root
        .titled(
            "Timing of the controlled ticks (blending and balancing)",
            (FONT, 24),
        )
        .map_err(|e| err(e.to_string()))?;
    let (left, right) = body.split_horizontally(SIZE.0 / 2);
    histogram(&left, "sensor → torque published", &lat, RGBColor(31, 119, 180)).map_err(&err)?;
    histogram(&right, "controller compute time", &comp, RGBColor(255, 127, 14)).map_err(&err)?;
    root.present().map_err(|e| err(e.to_string()))
}

/// Log-spaced bins on a logarithmic time axis, counts on a logarithmic axis too: the body
/// of the distribution (tens of µs) and its tail (scheduling hiccups of milliseconds) are
/// both visible, and a single late tick still shows as a bar.
fn histogram(area: &Area<'_>, what: &str, values: &[f64], colour: RGBColor) -> Result<(), String> {
    let p = Percentiles::of_values(values);
    if p.count == 0 {
        area.draw(&Text::new(format!("{what}: no samples"), (40, 60), (FONT, 18)))
            .map_err(|e| e.to_string())?;
        return Ok(());
    }
    const BINS: usize = 60;
    // Durations below 0.1 µs are below the stamps' meaning; clamp so the log axis exists.
    let lo = (p.min.max(0.1) * 0.9).max(0.1);
    let hi = (p.max.max(lo * 2.0) * 1.1).max(lo * 1.5);
    let ratio = (hi / lo).ln() / BINS as f64;
    let mut counts = vec![0u64; BINS];
    for &v in values {
        let k = ((v.max(lo) / lo).ln() / ratio).floor();
        counts[(k.max(0.0) as usize).min(BINS - 1)] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(1).max(1) as f64 * 3.0;
    let floor = 0.7;
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{what}: {} ticks, max {:.1} µs", p.count, p.max),
            (FONT, 18),
        )
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(70)
        .build_cartesian_2d((lo..hi).log_scale(), (floor..top).log_scale())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("µs (log scale)")
        .y_desc("ticks (log scale)")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style((FONT, 14))
        .draw()
        .map_err(|e| e.to_string())?;
    chart
        .draw_series(counts.iter().enumerate().filter(|(_, &c)| c > 0).map(|(k, &c)| {
            let x0 = lo * (ratio * k as f64).exp();
            let x1 = lo * (ratio * (k + 1) as f64).exp();
            Rectangle::new([(x0, floor), (x1, c as f64)], colour.mix(0.8).filled())
        }))
        .map_err(|e| e.to_string())?;
    for (label, v, style) in [
        ("p50", p.p50, BLACK.stroke_width(2)),
        ("p99", p.p99, RED.stroke_width(2)),
        ("p99.9", p.p999, MAGENTA.stroke_width(2)),
    ] {
        chart
            .draw_series(DashedLineSeries::new(vec![(v, floor), (v, top)], 6, 4, style))
            .map_err(|e| e.to_string())?
            .label(format!("{label} {v:.1} µs"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font((FONT, 15))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::limb;

    #[test]
    fn plan_spans_shade_all_but_double_support() {
        // 0.1 s rows: checking, then double support, shift, lift, lift, single support,
        // lower, reload, double support.
        let text = "t_s,controller_state,phase,step\n\
                    0.0,1,0,0\n0.1,3,0,0\n0.2,3,1,1\n0.3,3,3,1\n0.4,3,3,1\n\
                    0.5,3,4,1\n0.6,3,5,1\n0.7,3,6,1\n0.8,3,0,1\n";
        let rec = crate::recording::Recording::parse(text, std::path::Path::new("x.csv")).unwrap();
        let spans = super::plan_spans(&rec).unwrap();
        let want = [
            (0.2, 0.3, false),
            (0.3, 0.5, true),
            (0.5, 0.6, true),
            (0.6, 0.7, true),
            (0.7, 0.8, false),
        ];
        assert_eq!(spans.len(), want.len(), "{spans:?}");
        for (g, w) in spans.iter().zip(want) {
            assert!(
                (g.0 - w.0).abs() < 1e-12 && (g.1 - w.1).abs() < 1e-12 && g.2 == w.2,
                "{g:?}"
            );
        }
    }

    #[test]
    fn icub_joints_map_to_limbs() {
        assert_eq!(limb("l_hip_pitch"), "left leg");
        assert_eq!(limb("r_ankle_roll"), "right leg");
        assert_eq!(limb("torso_yaw"), "torso");
        assert_eq!(limb("l_elbow"), "left arm");
        assert_eq!(limb("r_wrist_prosup"), "right arm");
        assert_eq!(limb("neck_pitch"), "other joints");
    }
}
