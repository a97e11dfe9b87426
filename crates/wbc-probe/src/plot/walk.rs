//! The walk's figures, written when the recording is a walk (its `footstep_count` column,
//! Telemetry v4, ever above 0):
//!
//! * `walk_top.png`: the top view in the controller's world: the footprints where each
//!   footstep landed and where the soles stood at take-over, the CoM (estimate and, with
//!   ground truth, the truth mapped onto the controller's world), the DCM and its
//!   reference, and the reference's CMP;
//! * `walk_dcm.png`: the DCM's x and y against the plan over time, and below the error's
//!   norm while footsteps are left to land; the contact plan's phases shaded.

use std::ops::Range;
use std::path::Path;

use plotters::prelude::*;

use super::{
    controlled_rows, draw_curves, draw_plan, legend, plan_spans, plot_err, range_of, Curve, StyledCurve,
    FONT, SIZE,
};
pub use crate::analysis::walk::SoleBox;
use crate::analysis::walk::{sole_line_heading, TruthToWorld};
use crate::recording::Recording;
use crate::ProbeError;

/// The figures of a walk, in the order they are written.
pub const WALK_FIGURES: [&str; 2] = ["walk_top.png", "walk_dcm.png"];

const LEFT: RGBColor = RGBColor(31, 119, 180);
const RIGHT: RGBColor = RGBColor(214, 39, 40);

/// Whether the recording is a walk.
pub fn is_walk(rec: &Recording) -> bool {
    rec.get("footstep_count")
        .is_some_and(|c| c.iter().any(|&n| n > 0.0))
}

/// A footprint: where a sole stands (x, y, yaw) and whether it is the right one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub right: bool,
}

impl Footprint {
    /// The corners of the sole box placed here.
    fn corners(&self, sole: &SoleBox) -> Vec<(f64, f64)> {
        let (s, c) = self.yaw.sin_cos();
        let (x, y) = sole.edges(self.right);
        [
            (x[0], y[0]),
            (x[1], y[0]),
            (x[1], y[1]),
            (x[0], y[1]),
            (x[0], y[0]),
        ]
        .iter()
        .map(|&(a, b)| (self.x + c * a - s * b, self.y + s * a + c * b))
        .collect()
    }
}

/// Where the soles stood at take-over (their heading the normal of the line between them:
/// the recording has the soles' positions, not their yaw) and where every footstep landed:
/// the plan's first footstep on the row before each one its count drops (a touch-down).
pub fn footprints(rec: &Recording) -> Result<Vec<Footprint>, ProbeError> {
    let rows = controlled_rows(rec)?;
    let col = |n: &str| rec.column(n);
    let (count, feet) = (col("footstep_count")?, col("footstep_feet")?);
    let (fx, fy, fyaw) = (col("footstep_0_x")?, col("footstep_0_y")?, col("footstep_0_yaw")?);
    let mut out = Vec::new();
    if let Some(&a) = rows.first() {
        let (lx, ly, rx, ry) = (
            col("sole_l_x")?[a],
            col("sole_l_y")?[a],
            col("sole_r_x")?[a],
            col("sole_r_y")?[a],
        );
        let yaw = sole_line_heading([lx, ly], [rx, ry]);
        if yaw.is_finite() {
            out.push(Footprint {
                x: lx,
                y: ly,
                yaw,
                right: false,
            });
            out.push(Footprint {
                x: rx,
                y: ry,
                yaw,
                right: true,
            });
        }
    }
    for pair in rows.windows(2) {
        let (i, j) = (pair[0], pair[1]);
        if count[i] > 0.0 && count[j] < count[i] && [fx[i], fy[i], fyaw[i]].iter().all(|v| v.is_finite()) {
            out.push(Footprint {
                x: fx[i],
                y: fy[i],
                yaw: fyaw[i],
                right: (feet[i] as u32) & 1 != 0,
            });
        }
    }
    Ok(out)
}

/// The (x, y) path of two columns over `rows`, finite points only.
fn path(rec: &Recording, x: &str, y: &str, rows: &[usize]) -> Result<Curve, ProbeError> {
    let (x, y) = (rec.column(x)?, rec.column(y)?);
    Ok(rows
        .iter()
        .filter(|&&i| x[i].is_finite() && y[i].is_finite())
        .map(|&i| (x[i], y[i]))
        .collect())
}

/// `range` widened about its middle so that `width / height` of the two ranges is
/// `aspect`: one metre is as long on both axes.
fn equal_aspect(x: Range<f64>, y: Range<f64>, aspect: f64) -> (Range<f64>, Range<f64>) {
    let (w, h) = (x.end - x.start, y.end - y.start);
    if w / h > aspect {
        let (m, half) = (0.5 * (y.start + y.end), 0.5 * w / aspect);
        (x, m - half..m + half)
    } else {
        let (m, half) = (0.5 * (x.start + x.end), 0.5 * h * aspect);
        (m - half..m + half, y)
    }
}

/// Draws the walk's figures into `out_dir`; returns their paths (none when the recording
/// is not a walk).
pub fn run(rec: &Recording, out_dir: &Path, sole: &SoleBox) -> Result<Vec<std::path::PathBuf>, ProbeError> {
    if !is_walk(rec) {
        return Ok(Vec::new());
    }
    super::register_font();
    let paths: Vec<_> = WALK_FIGURES.iter().map(|f| out_dir.join(f)).collect();
    top_view(rec, &paths[0], sole)?;
    dcm(rec, &paths[1])?;
    Ok(paths)
}

const TOP_MARGIN: u32 = 12;
const TOP_X_LABELS: u32 = 44;
const TOP_Y_LABELS: u32 = 70;
const TOP_CAPTION: u32 = 40;

fn top_view(rec: &Recording, path: &Path, sole: &SoleBox) -> Result<(), ProbeError> {
    let err = plot_err(path);
    let rows = controlled_rows(rec)?;
    let prints = footprints(rec)?;
    let com = path_or_empty(rec, "com_x", "com_y", &rows)?;
    let dcm = path_or_empty(rec, "dcm_x", "dcm_y", &rows)?;
    // The reference and its CMP only while footsteps are left to land (standing, the
    // reference is the held CoM).
    let count = rec.column("footstep_count")?;
    let walking: Vec<usize> = rows.iter().copied().filter(|&i| count[i] > 0.0).collect();
    let dcm_ref = path_or_empty(rec, "dcm_ref_x", "dcm_ref_y", &walking)?;
    let cmp_ref = path_or_empty(rec, "cmp_ref_x", "cmp_ref_y", &walking)?;
    let truth = match rows.first().and_then(|&a| TruthToWorld::at(rec, a)) {
        Some(m) => match (rec.get("gt_com_x"), rec.get("gt_com_y"), rec.get("gt")) {
            (Some(x), Some(y), Some(gt)) => rows
                .iter()
                .filter(|&&i| gt[i] >= 1.0 && x[i].is_finite() && y[i].is_finite())
                .map(|&i| {
                    let p = m.apply(x[i], y[i]);
                    (p[0], p[1])
                })
                .collect(),
            _ => Vec::new(),
        },
        None => Vec::new(),
    };
    let outlines: Vec<(Vec<(f64, f64)>, bool)> = prints.iter().map(|f| (f.corners(sole), f.right)).collect();

    let xs: Vec<f64> = outlines
        .iter()
        .flat_map(|o| o.0.iter().map(|p| p.0))
        .chain(com.iter().chain(&dcm).chain(&dcm_ref).map(|p| p.0))
        .collect();
    let ys: Vec<f64> = outlines
        .iter()
        .flat_map(|o| o.0.iter().map(|p| p.1))
        .chain(com.iter().chain(&dcm).chain(&dcm_ref).map(|p| p.1))
        .collect();
    let plot_w = SIZE.0 - 2 * TOP_MARGIN - TOP_Y_LABELS;
    let plot_h = SIZE.1 - 2 * TOP_MARGIN - TOP_X_LABELS - TOP_CAPTION;
    let (x, y) = equal_aspect(
        range_of(&xs, -0.2..0.2),
        range_of(&ys, -0.2..0.2),
        plot_w as f64 / plot_h as f64,
    );

    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|x| err(x.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Walk, top view (controller's world): footprints, CoM and DCM",
            (FONT, 24),
        )
        .margin(TOP_MARGIN)
        .x_label_area_size(TOP_X_LABELS)
        .y_label_area_size(TOP_Y_LABELS)
        .build_cartesian_2d(x, y)
        .map_err(|x| err(x.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .label_style((FONT, 15))
        .draw()
        .map_err(|x| err(x.to_string()))?;
    for (right, colour, label) in [
        (false, LEFT, "left footprints"),
        (true, RIGHT, "right footprints"),
    ] {
        let mine: Vec<_> = outlines.iter().filter(|o| o.1 == right).collect();
        if mine.is_empty() {
            continue;
        }
        chart
            .draw_series(
                mine.iter()
                    .map(|o| Polygon::new(o.0.clone(), colour.mix(0.12).filled())),
            )
            .map_err(|x| err(x.to_string()))?;
        chart
            .draw_series(
                mine.iter()
                    .map(|o| PathElement::new(o.0.clone(), colour.stroke_width(2))),
            )
            .map_err(|x| err(x.to_string()))?
            .label(label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], colour.stroke_width(2)));
    }
    let mut lines: Vec<StyledCurve> = vec![
        (
            "CMP of the reference".into(),
            cmp_ref,
            RGBColor(255, 127, 14).mix(0.6).stroke_width(1),
            false,
        ),
        ("DCM reference".into(), dcm_ref, RED.stroke_width(2), true),
        (
            "DCM (controller's estimate)".into(),
            dcm,
            GREEN.mix(0.9).stroke_width(2),
            false,
        ),
        (
            "CoM (controller's estimate)".into(),
            com,
            BLUE.stroke_width(2),
            false,
        ),
        (
            "CoM, true (ground truth)".into(),
            truth,
            BLACK.mix(0.6).stroke_width(1),
            true,
        ),
    ];
    // An older recording lacks some: no legend entry for what is not there.
    lines.retain(|l| !l.1.is_empty());
    draw_curves(&mut chart, lines).map_err(&err)?;
    legend(&mut chart, SeriesLabelPosition::UpperLeft).map_err(&err)?;
    root.present().map_err(|x| err(x.to_string()))
}

/// [`path`], or none when the recording lacks the columns (an older recording).
fn path_or_empty(rec: &Recording, x: &str, y: &str, rows: &[usize]) -> Result<Curve, ProbeError> {
    if rec.get(x).is_none() || rec.get(y).is_none() {
        return Ok(Vec::new());
    }
    path(rec, x, y, rows)
}

fn dcm(rec: &Recording, path: &Path) -> Result<(), ProbeError> {
    let err = plot_err(path);
    let t = rec.column("t_s")?;
    let rows = controlled_rows(rec)?;
    let count = rec.column("footstep_count")?;
    let spans = plan_spans(rec)?;
    let timed = |name: &str, only_walking: bool| -> Result<Curve, ProbeError> {
        let v = rec.column(name)?;
        Ok(rows
            .iter()
            .filter(|&&i| !only_walking || count[i] > 0.0)
            .filter(|&&i| t[i].is_finite() && v[i].is_finite())
            .map(|&i| (t[i], v[i]))
            .collect())
    };
    let (dx, dy) = (rec.column("dcm_x")?, rec.column("dcm_y")?);
    let (rx, ry) = (rec.column("dcm_ref_x")?, rec.column("dcm_ref_y")?);
    let error: Curve = rows
        .iter()
        .filter(|&&i| count[i] > 0.0 && t[i].is_finite())
        .map(|&i| (t[i], (dx[i] - rx[i]).hypot(dy[i] - ry[i]) * 1e3))
        .filter(|p| p.1.is_finite())
        .collect();
    let tr = range_of(rows.iter().map(|&i| &t[i]), 0.0..1.0);

    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|x| err(x.to_string()))?;
    let panels = root.split_evenly((3, 1));
    for (k, axis) in ["x", "y"].into_iter().enumerate() {
        let est = timed(&format!("dcm_{axis}"), false)?;
        let reference = timed(&format!("dcm_ref_{axis}"), true)?;
        let y = range_of(est.iter().chain(&reference).map(|p| &p.1), -0.1..0.1);
        let mut b = ChartBuilder::on(&panels[k]);
        b.margin(10).x_label_area_size(28).y_label_area_size(80);
        if k == 0 {
            b.caption("DCM and its plan while walking", (FONT, 24));
        }
        let mut chart = b
            .build_cartesian_2d(tr.clone(), y.clone())
            .map_err(|x| err(x.to_string()))?;
        chart
            .configure_mesh()
            .y_desc(format!("DCM {axis} [m]"))
            .label_style((FONT, 15))
            .draw()
            .map_err(|x| err(x.to_string()))?;
        draw_plan(&mut chart, &spans, &y).map_err(&err)?;
        chart
            .draw_series(LineSeries::new(est, GREEN.mix(0.9).stroke_width(2)))
            .map_err(|x| err(x.to_string()))?
            .label("DCM (controller's estimate)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], GREEN.stroke_width(2)));
        chart
            .draw_series(DashedLineSeries::new(reference, 6, 4, RED.stroke_width(2)))
            .map_err(|x| err(x.to_string()))?
            .label("DCM reference (footsteps left to land)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
        legend(&mut chart, SeriesLabelPosition::UpperLeft).map_err(&err)?;
    }
    let ye = range_of(error.iter().map(|p| &p.1), 0.0..1.0);
    let ye = 0.0..ye.end;
    let mut chart = ChartBuilder::on(&panels[2])
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(tr, ye.clone())
        .map_err(|x| err(x.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc("|DCM − plan| [mm]")
        .label_style((FONT, 15))
        .draw()
        .map_err(|x| err(x.to_string()))?;
    draw_plan(&mut chart, &spans, &ye).map_err(&err)?;
    chart
        .draw_series(LineSeries::new(error, BLACK.mix(0.8).stroke_width(1)))
        .map_err(|x| err(x.to_string()))?
        .label("DCM error, horizontal norm")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    legend(&mut chart, SeriesLabelPosition::UpperLeft).map_err(&err)?;
    root.present().map_err(|x| err(x.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_footprint_is_the_sole_box_turned_and_placed() {
        let sole = SoleBox {
            x: [-0.05, 0.10],
            y: [-0.03, 0.04],
        };
        let quarter = Footprint {
            x: 1.0,
            y: 2.0,
            yaw: std::f64::consts::FRAC_PI_2,
            right: false,
        };
        let c = quarter.corners(&sole);
        assert_eq!(c.len(), 5);
        assert_eq!(c[0], c[4]);
        // Heel-inner corner (−0.05, −0.03) turned 90°: (0.03, −0.05).
        assert!(
            (c[0].0 - 1.03).abs() < 1e-12 && (c[0].1 - 1.95).abs() < 1e-12,
            "{c:?}"
        );
        // The right sole is mirrored: its inner edge is at +y of its frame.
        let right = Footprint {
            yaw: 0.0,
            right: true,
            ..quarter
        };
        let ys: Vec<f64> = right.corners(&sole).iter().map(|p| p.1 - 2.0).collect();
        assert!(
            ys.iter().all(|&y| (-0.04 - 1e-12..=0.03 + 1e-12).contains(&y)),
            "{ys:?}"
        );
    }

    #[test]
    fn equal_aspect_widens_the_short_side_about_its_middle() {
        let (x, y) = equal_aspect(0.0..2.0, 0.0..0.5, 2.0);
        assert_eq!(x, 0.0..2.0);
        assert!(
            (y.start + 0.25).abs() < 1e-12 && (y.end - 0.75).abs() < 1e-12,
            "{y:?}"
        );
        let (x, y) = equal_aspect(0.0..0.2, -1.0..1.0, 1.5);
        assert!(
            (x.start + 1.4).abs() < 1e-12 && (x.end - 1.6).abs() < 1e-12,
            "{x:?}"
        );
        assert_eq!(y, -1.0..1.0);
    }
}
