//! The walk's figures in `summary.json` (`walk`): how far and how fast the robot walked,
//! how well the DCM followed its plan, how much a sole moved while on the ground, and how
//! far the controller's odometry drifted, from the ground truth where the recording has it.
//!
//! A recording is a walk when its `footstep_count` column (Telemetry v4) is ever above 0.

use serde::{Deserialize, Serialize};

use crate::recording::Recording;

/// A sole counts as on the ground from this long after it lands (an impact's settling).
const SETTLE_S: f64 = 0.05;

/// What the walk did. Positions and slip are the plant's ground truth; the DCM error and
/// the odometry's drift compare the controller's estimate with its reference and with the
/// truth.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct WalkFigures {
    /// The true base's horizontal displacement from the first controlled row to the last,
    /// m, and its components along and across the robot's heading at the start (forward,
    /// left: the heading is the normal of the line from the right sole to the left one).
    pub distance_m: f64,
    pub forward_m: f64,
    pub left_m: f64,
    /// The true base's heading change, degrees (left positive).
    pub turned_deg: f64,
    /// From the first lift-off to the last touch-down, s, and the distance over it, m/s.
    pub walking_s: f64,
    pub mean_speed_mps: f64,
    /// Touch-downs the plan confirmed (each by the foot's measured force).
    pub touchdowns: usize,
    /// `‖dcm − dcm_ref‖` while footsteps were left to land, RMS and max, m (the
    /// controller's estimate against its plan).
    pub dcm_error_rms_m: f64,
    pub dcm_error_max_m: f64,
    /// Largest horizontal travel of a true sole while on the ground (from 50 ms after it
    /// lands to its lift-off), mm.
    pub max_slip_mm: f64,
    /// The controller's estimated base displacement against the true one (in the
    /// controller's world, whose x is the robot's heading at take-over), at the end, m.
    pub odometry_drift_m: f64,
}

/// The robot's heading from its soles' positions: the normal of the line from the right
/// sole `r` to the left one `l` (x, y), rad. The recordings carry the soles' positions, not
/// their yaw.
pub fn sole_line_heading(l: [f64; 2], r: [f64; 2]) -> f64 {
    (-(l[0] - r[0])).atan2(l[1] - r[1])
}

/// The plant's world mapped onto the controller's at one row, for drawing the truth beside
/// the estimate: the soles' midpoint of the one matched to that of the other, and the
/// normal of the line from the right sole to the left one (the robot's heading) turned
/// onto the other's. Rows without both frames' soles give none.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthToWorld {
    cos: f64,
    sin: f64,
    truth_mid: [f64; 2],
    world_mid: [f64; 2],
}

impl TruthToWorld {
    pub fn at(rec: &Recording, i: usize) -> Option<TruthToWorld> {
        let g = |n: &str| rec.get(n).map(|c| c[i]).filter(|v| v.is_finite());
        let (tl, tr) = (
            [g("gt_sole_l_x")?, g("gt_sole_l_y")?],
            [g("gt_sole_r_x")?, g("gt_sole_r_y")?],
        );
        let (wl, wr) = ([g("sole_l_x")?, g("sole_l_y")?], [g("sole_r_x")?, g("sole_r_y")?]);
        let turn = sole_line_heading(wl, wr) - sole_line_heading(tl, tr);
        let mid = |l: [f64; 2], r: [f64; 2]| [0.5 * (l[0] + r[0]), 0.5 * (l[1] + r[1])];
        Some(TruthToWorld {
            cos: turn.cos(),
            sin: turn.sin(),
            truth_mid: mid(tl, tr),
            world_mid: mid(wl, wr),
        })
    }

    /// A horizontal point of the plant's world in the controller's.
    pub fn apply(&self, x: f64, y: f64) -> [f64; 2] {
        let (dx, dy) = (x - self.truth_mid[0], y - self.truth_mid[1]);
        [
            self.world_mid[0] + self.cos * dx - self.sin * dy,
            self.world_mid[1] + self.sin * dx + self.cos * dy,
        ]
    }
}

/// The left sole's support box in its own frame (heel to toe, inner to outer edge, m); the
/// right sole's is its mirror. A walk's footprints are drawn with it (`plot`, `serve`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoleBox {
    pub x: [f64; 2],
    pub y: [f64; 2],
}

impl Default for SoleBox {
    /// The shipped iCub model's sole (its collision box, the estimator's default).
    fn default() -> Self {
        SoleBox {
            x: [-0.0535, 0.1065],
            y: [-0.031, 0.041],
        }
    }
}

impl SoleBox {
    /// The box's edges in the sole's frame, x then y (the right sole's y mirrored).
    pub fn edges(&self, right: bool) -> ([f64; 2], [f64; 2]) {
        let y = if right { [-self.y[1], -self.y[0]] } else { self.y };
        (self.x, y)
    }
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

fn yaw(x: f64, y: f64, z: f64, w: f64) -> f64 {
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// The walk's figures over the `controlled` rows with ground truth, or `None` when the
/// recording is not a walk or has no ground truth (a real robot: no true positions).
pub fn walk_figures(rec: &Recording, controlled: &[bool]) -> Option<WalkFigures> {
    let count = rec.get("footstep_count")?;
    let gt = rec.get("gt")?;
    if !count.iter().any(|&c| c > 0.0) {
        return None;
    }
    let col = |n: &str| rec.get(n);
    let (t, phase, events) = (col("t_s")?, col("phase")?, col("plan_events")?);
    let rows: Vec<usize> = (0..rec.len())
        .filter(|&i| controlled[i] && gt[i] >= 1.0)
        .collect();
    let (&a, &z) = (rows.first()?, rows.last()?);
    let g = |n: &str, i: usize| col(n).map_or(f64::NAN, |c| c[i]);

    let h0 = sole_line_heading(
        [g("gt_sole_l_x", a), g("gt_sole_l_y", a)],
        [g("gt_sole_r_x", a), g("gt_sole_r_y", a)],
    );
    let (dx, dy) = (
        g("gt_base_x", z) - g("gt_base_x", a),
        g("gt_base_y", z) - g("gt_base_y", a),
    );
    let (forward, left) = (h0.cos() * dx + h0.sin() * dy, -h0.sin() * dx + h0.cos() * dy);
    let q = |i: usize| {
        yaw(
            g("gt_base_qx", i),
            g("gt_base_qy", i),
            g("gt_base_qz", i),
            g("gt_base_qw", i),
        )
    };
    let turned = wrap(q(z) - q(a));

    let touchdown_rows: Vec<usize> = rows
        .iter()
        .copied()
        .filter(|&i| (events[i] as u32) & wbc_ipc::PLAN_EVENT_TOUCHDOWN != 0)
        .collect();
    let first_lift = rows
        .iter()
        .copied()
        .find(|&i| wbc_ipc::phase_is_swinging(phase[i] as u32));
    let walking_s = match (first_lift, touchdown_rows.last()) {
        (Some(l), Some(&d)) => t[d] - t[l],
        _ => 0.0,
    };
    let distance = dx.hypot(dy);

    let walking: Vec<usize> = rows.iter().copied().filter(|&i| count[i] > 0.0).collect();
    let dcm: Vec<f64> = walking
        .iter()
        .map(|&i| (g("dcm_x", i) - g("dcm_ref_x", i)).hypot(g("dcm_y", i) - g("dcm_ref_y", i)))
        .collect();
    let dcm_rms = (dcm.iter().map(|e| e * e).sum::<f64>() / dcm.len().max(1) as f64).sqrt();
    let dcm_max = dcm.iter().copied().fold(0.0, f64::max);

    let mut slip = 0.0f64;
    for foot in ["l", "r"] {
        let (contacts, x, y) = (
            col(&format!("gt_contacts_{foot}"))?,
            col(&format!("gt_sole_{foot}_x"))?,
            col(&format!("gt_sole_{foot}_y"))?,
        );
        let mut stretch: Option<(f64, Option<[f64; 2]>)> = None;
        for &i in &rows {
            if contacts[i] < 1.0 {
                stretch = None;
                continue;
            }
            let (landed, reference) = stretch.get_or_insert((t[i], None));
            if t[i] - *landed < SETTLE_S {
                continue;
            }
            let r = *reference.get_or_insert([x[i], y[i]]);
            slip = slip.max((x[i] - r[0]).hypot(y[i] - r[1]));
        }
    }

    let (ex, ey) = (g("base_x", z) - g("base_x", a), g("base_y", z) - g("base_y", a));
    let drift = (ex - forward).hypot(ey - left);
    let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
    Some(WalkFigures {
        distance_m: distance,
        forward_m: forward,
        left_m: left,
        turned_deg: turned.to_degrees(),
        walking_s,
        mean_speed_mps: if walking_s > 0.0 {
            distance / walking_s
        } else {
            0.0
        },
        touchdowns: touchdown_rows.len(),
        dcm_error_rms_m: finite(dcm_rms),
        dcm_error_max_m: finite(dcm_max),
        max_slip_mm: slip * 1e3,
        odometry_drift_m: finite(drift),
    })
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    /// The plant's world turned 90° and shifted from the controller's: the soles, the
    /// midpoint and a point ahead of the robot land where they are in the controller's.
    #[test]
    fn truth_maps_onto_the_controllers_world() {
        // Controller: left sole (0, 0), right (0, −0.14): heading +x. Plant: the robot at
        // (2, 3) facing +y, so its left sole is at −x of its right.
        let text = "sole_l_x,sole_l_y,sole_r_x,sole_r_y,gt_sole_l_x,gt_sole_l_y,gt_sole_r_x,gt_sole_r_y\n\
                    0,0,0,-0.14,1.93,3,2.07,3\n";
        let rec = Recording::parse(text, Path::new("frames.csv")).unwrap();
        let m = TruthToWorld::at(&rec, 0).unwrap();
        let close = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-12;
        assert!(close(m.apply(1.93, 3.0), [0.0, 0.0]), "{:?}", m.apply(1.93, 3.0));
        assert!(close(m.apply(2.07, 3.0), [0.0, -0.14]));
        // 0.5 m ahead of the plant's robot (+y there) is 0.5 m along +x here.
        assert!(close(m.apply(2.0, 3.5), [0.5, -0.07]), "{:?}", m.apply(2.0, 3.5));
        let missing = Recording::parse("sole_l_x\n0\n", Path::new("f.csv")).unwrap();
        assert!(TruthToWorld::at(&missing, 0).is_none());
    }

    /// A synthetic walk along the robot's heading rotated 30° in the simulator's world: the
    /// base goes 0.5 m ahead over 5 s while turning 10°; one touch-down; the left sole slides
    /// 3 mm after it settles; the DCM 1 cm off its plan half the time; the estimate short
    /// by 2 mm. Every figure is checked against its value by construction.
    #[test]
    fn figures_of_a_synthetic_walk() {
        let h = 30f64.to_radians();
        let (c, s) = (h.cos(), h.sin());
        let cols =
            "t_s,controller_state,gt,phase,plan_events,footstep_count,dcm_x,dcm_y,dcm_ref_x,dcm_ref_y,\
                    gt_base_x,gt_base_y,gt_base_qx,gt_base_qy,gt_base_qz,gt_base_qw,base_x,base_y,\
                    gt_sole_l_x,gt_sole_l_y,gt_sole_r_x,gt_sole_r_y,gt_contacts_l,gt_contacts_r";
        let mut text = String::from(cols);
        text.push('\n');
        let n = 501;
        for k in 0..n {
            let t = k as f64 * 0.01;
            let p = 0.1 * t; // along the heading, m
            let turn = (10f64.to_radians() * t / 5.0) / 2.0;
            let (qz, qw) = (turn.sin(), turn.cos());
            // Soles: left 0.07 m to the robot's left, right 0.07 m to its right, at the start
            // heading; the left one slides 3 mm (across) from t = 2 s on.
            let slide = if t >= 2.0 { 0.003 } else { 0.0 };
            let (lx, ly) = (-s * 0.07 - s * slide, c * 0.07 + c * slide);
            let (rx, ry) = (s * 0.07, -c * 0.07);
            let phase = if (1.0..2.0).contains(&t) { 4 } else { 0 };
            let events = if k == 200 { 1 } else { 0 };
            let dcm_off = if k % 2 == 0 { 0.01 } else { 0.0 };
            text.push_str(&format!(
                "{t},3,1,{phase},{events},{},{dcm_off},0,0,0,{},{},0,0,{qz},{qw},{},0,{lx},{ly},{rx},{ry},4,4\n",
                if t < 4.0 { 3 } else { 0 },
                c * p,
                s * p,
                p * 0.996,
            ));
        }
        let rec = Recording::parse(&text, Path::new("walk.csv")).unwrap();
        let w = walk_figures(&rec, &vec![true; n]).unwrap();
        assert!((w.forward_m - 0.5).abs() < 1e-9 && w.left_m.abs() < 1e-9, "{w:?}");
        assert!((w.distance_m - 0.5).abs() < 1e-9);
        assert!((w.turned_deg - 10.0).abs() < 1e-9, "{}", w.turned_deg);
        assert_eq!(w.touchdowns, 1);
        // First lift-off at 1.0 s, the touch-down at 2.0 s.
        assert!((w.walking_s - 1.0).abs() < 1e-9 && (w.mean_speed_mps - 0.5).abs() < 1e-9);
        // While walking (t < 4 s: 400 rows) every other row 1 cm off.
        assert!((w.dcm_error_rms_m - (0.5f64 * 1e-4).sqrt()).abs() < 1e-9 && w.dcm_error_max_m == 0.01);
        assert!((w.max_slip_mm - 3.0).abs() < 1e-6, "{}", w.max_slip_mm);
        assert!(
            (w.odometry_drift_m - 0.002).abs() < 1e-9,
            "{}",
            w.odometry_drift_m
        );
    }

    #[test]
    fn no_figures_without_footsteps_or_ground_truth() {
        let rec = Recording::parse(
            "t_s,controller_state,gt,footstep_count\n0,3,1,0\n",
            Path::new("a.csv"),
        )
        .unwrap();
        assert_eq!(walk_figures(&rec, &[true]), None);
        let rec =
            Recording::parse("t_s,controller_state,footstep_count\n0,3,2\n", Path::new("b.csv")).unwrap();
        assert_eq!(walk_figures(&rec, &[true]), None);
    }
}
