//! The contact wrench cone of a rectangular sole: Caron, Pham and Nakamura, "Stability of
//! surface contacts for humanoid robots: closed-form formulae of the contact wrench for
//! rectangular support areas", ICRA 2015.
//!
//! A wrench `(f, τ)` at the centre of an `2X × 2Y` rectangle, in the sole frame (z the
//! outward normal), can be made of forces at the rectangle's points, each inside its
//! friction pyramid of coefficient μ, exactly when
//!
//! * `|f_x| ≤ μ f_z`, `|f_y| ≤ μ f_z` (friction),
//! * `|τ_x| ≤ Y f_z`, `|τ_y| ≤ X f_z` (the CoP inside the rectangle),
//! * `τ_min ≤ τ_z ≤ τ_max` (yaw friction), with
//!   `τ_min = −μ(X+Y)f_z + |Y f_x − μτ_x| + |X f_y − μτ_y|`,
//!   `τ_max = +μ(X+Y)f_z − |Y f_x + μτ_x| − |X f_y + μτ_y|`;
//!
//! sixteen linear rows `a · (f, τ) ≤ 0`. The pyramid is the one of the linearised cone:
//! the caller passes the μ it wants to enforce (the controller uses `μ/√2`, the pyramid
//! inscribed in the circular cone of the plant, shrunk by a margin; see
//! [`crate::config::Distribution`]).

use nalgebra::{Matrix3, Vector3, Vector6};
use wbc_dynamics::spatial::Placement;

/// Rows of the cone.
pub const CWC_ROWS: usize = 16;

/// Which constraint each row is, by index range.
pub mod rows {
    use std::ops::Range;
    /// `±f_x ≤ μf_z`, `±f_y ≤ μf_z`.
    pub const FRICTION: Range<usize> = 0..4;
    /// `±τ_x ≤ Y f_z`, `±τ_y ≤ X f_z`: the CoP on an edge of the rectangle.
    pub const CENTER_OF_PRESSURE: Range<usize> = 4..8;
    /// `τ_min ≤ τ_z` (4 rows), `τ_z ≤ τ_max` (4 rows): yaw friction.
    pub const YAW: Range<usize> = 8..16;
}

/// A support rectangle in the sole frame: `x ∈ [x₀, x₁]` forward, `y ∈ [y₀, y₁]` left.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupportRectangle {
    pub x: [f64; 2],
    pub y: [f64; 2],
}

impl SupportRectangle {
    /// Centre in the sole frame (z = 0).
    pub fn center(&self) -> Vector3<f64> {
        Vector3::new(0.5 * (self.x[0] + self.x[1]), 0.5 * (self.y[0] + self.y[1]), 0.0)
    }

    /// Half-lengths `(X, Y)`.
    pub fn half_lengths(&self) -> (f64, f64) {
        (0.5 * (self.x[1] - self.x[0]), 0.5 * (self.y[1] - self.y[0]))
    }

    /// Whether `p` (sole frame, x y) is at least `margin` inside every edge (false for a
    /// NaN: a CoP that cannot be trusted is not inside).
    pub fn holds_inside(&self, p: [f64; 2], margin: f64) -> bool {
        let (x, y, m) = (self.x, self.y, margin);
        p[0] >= x[0] + m && p[0] <= x[1] - m && p[1] >= y[0] + m && p[1] <= y[1] - m
    }
}

/// The 16 rows for the wrench at the rectangle's centre in the sole frame, force first.
pub fn rows_at_center(mu: f64, half_x: f64, half_y: f64) -> [[f64; 6]; CWC_ROWS] {
    let (x, y) = (half_x, half_y);
    let yaw = mu * (x + y);
    let mut out = [[0.0; 6]; CWC_ROWS];
    out[0] = [1.0, 0.0, -mu, 0.0, 0.0, 0.0];
    out[1] = [-1.0, 0.0, -mu, 0.0, 0.0, 0.0];
    out[2] = [0.0, 1.0, -mu, 0.0, 0.0, 0.0];
    out[3] = [0.0, -1.0, -mu, 0.0, 0.0, 0.0];
    out[4] = [0.0, 0.0, -y, 1.0, 0.0, 0.0];
    out[5] = [0.0, 0.0, -y, -1.0, 0.0, 0.0];
    out[6] = [0.0, 0.0, -x, 0.0, 1.0, 0.0];
    out[7] = [0.0, 0.0, -x, 0.0, -1.0, 0.0];
    let signs = [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)];
    for (k, (s1, s2)) in signs.into_iter().enumerate() {
        // τ_min ≤ τ_z: s1(Y f_x − μτ_x) + s2(X f_y − μτ_y) − μ(X+Y) f_z − τ_z ≤ 0.
        out[8 + k] = [s1 * y, s2 * x, -yaw, -s1 * mu, -s2 * mu, -1.0];
        // τ_z ≤ τ_max: s1(Y f_x + μτ_x) + s2(X f_y + μτ_y) − μ(X+Y) f_z + τ_z ≤ 0.
        out[12 + k] = [s1 * y, s2 * x, -yaw, s1 * mu, s2 * mu, 1.0];
    }
    out
}

/// The same rows for the wrench at the sole origin in world axes (the law's convention),
/// the sole placed at `sole` (rotation sole → world) and the rectangle around its origin:
/// [`rows_to_world`] of [`rows_at_sole`].
pub fn rows_world(sole: &Placement, rect: &SupportRectangle, mu: f64) -> [[f64; 6]; CWC_ROWS] {
    rows_to_world(&rows_at_sole(rect, mu), &sole.rotation)
}

/// The rows for the wrench at the sole origin in the sole frame: constant for a sole, so
/// a caller that places it every tick computes them once.
///
/// With `o` the rectangle's centre in the sole frame, the wrench at the centre is
/// `f_c = f`, `τ_c = τ − o × f`; a row `(a_f, a_τ)` on it is the row `(a_f + o × a_τ, a_τ)`
/// on the wrench at the origin.
pub fn rows_at_sole(rect: &SupportRectangle, mu: f64) -> [[f64; 6]; CWC_ROWS] {
    let (hx, hy) = rect.half_lengths();
    let o = rect.center();
    let mut out = rows_at_center(mu, hx, hy);
    for row in &mut out {
        let at = Vector3::new(row[3], row[4], row[5]);
        let af = Vector3::new(row[0], row[1], row[2]) + o.cross(&at);
        *row = [af.x, af.y, af.z, at.x, at.y, at.z];
    }
    out
}

/// Rows on a wrench in the sole frame → the same rows on that wrench in world axes
/// (`f_s = Rᵀf`, `τ_s = Rᵀτ`, so `(a_f, a_τ)` becomes `(R a_f, R a_τ)`), `rotation` sole → world.
pub fn rows_to_world(rows: &[[f64; 6]; CWC_ROWS], rotation: &Matrix3<f64>) -> [[f64; 6]; CWC_ROWS] {
    let mut out = [[0.0; 6]; CWC_ROWS];
    rotate_rows(rows, rotation, &mut out);
    out
}

/// [`rows_to_world`] into `out` (any number of rows).
pub fn rotate_rows(rows: &[[f64; 6]], rotation: &Matrix3<f64>, out: &mut [[f64; 6]]) {
    for (o, row) in out.iter_mut().zip(rows) {
        let wf = rotation * Vector3::new(row[0], row[1], row[2]);
        let wt = rotation * Vector3::new(row[3], row[4], row[5]);
        *o = [wf.x, wf.y, wf.z, wt.x, wt.y, wt.z];
    }
}

/// The wrench at the rectangle's centre in the sole frame of a wrench at the sole origin
/// in world axes.
pub fn wrench_at_center(wrench: &Vector6<f64>, sole: &Placement, rect: &SupportRectangle) -> Vector6<f64> {
    let rt = sole.rotation.transpose();
    let f = rt * wrench.fixed_rows::<3>(0);
    let t = rt * wrench.fixed_rows::<3>(3) - rect.center().cross(&f);
    Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z)
}

/// Largest `a · w` over the rows (≤ 0 inside the cone), and its row.
pub fn max_violation(rows: &[[f64; 6]; CWC_ROWS], wrench: &Vector6<f64>) -> (f64, usize) {
    let mut worst = (f64::NEG_INFINITY, 0);
    for (k, row) in rows.iter().enumerate() {
        let v: f64 = row.iter().zip(wrench.iter()).map(|(a, b)| a * b).sum();
        if v > worst.0 {
            worst = (v, k);
        }
    }
    worst
}
