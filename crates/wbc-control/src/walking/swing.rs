//! A swing foot's path from lift-off to touch-down: lift, travel, lower.
//!
//! The sole's height goes from the lift-off height to the landing height along the
//! minimum-jerk profile `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵` of the normalised time `τ`
//! ([`crate::sequence::quintic`], the one-foot plan's), plus a bump `h · 64 τ³ (1 − τ)³`
//! that reaches `h` at mid-swing and leaves and meets the floor with zero vertical
//! velocity and acceleration. The sole travels horizontally, and turns, along the same
//! profile over the first [`TRAVEL`] of the swing, and comes down the rest of the way
//! over its landing spot: a foot that meets the ground before its reference does (the
//! landing height is a little below the floor, so that it presses in) has already
//! arrived. It does not slide along the floor as it lifts: it has moved 0.6 % of the
//! step's length by the time the bump is 4 % of its height.

use nalgebra::Vector3;

use super::{wrap_angle, Pose2};
use crate::sequence::quintic;

/// The part of the swing over which the sole travels and turns; the rest it comes down.
pub const TRAVEL: f64 = 0.8;

/// One swing, from `from` (at height `z0`) to `to` (at `z1`), `height` above the line
/// between them at mid-swing, over `duration` s starting at `t0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingTrajectory {
    pub from: Pose2,
    pub z0: f64,
    pub to: Pose2,
    pub z1: f64,
    pub height: f64,
    pub t0: f64,
    pub duration: f64,
}

/// The sole's reference at one instant (world axes): position, velocity and acceleration,
/// m, m/s, m/s²; heading, its rate and acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingSample {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub acceleration: Vector3<f64>,
    pub yaw: f64,
    pub yaw_rate: f64,
    pub yaw_acceleration: f64,
}

/// `b(τ) = 64 τ³ (1 − τ)³` and its first two derivatives.
fn bump(t: f64) -> [f64; 3] {
    let u = 1.0 - t;
    [
        64.0 * t.powi(3) * u.powi(3),
        192.0 * t * t * u * u * (u - t),
        384.0 * t * u * ((u - t) * (u - t) - t * u),
    ]
}

impl SwingTrajectory {
    /// The reference at time `t`; before the swing at its start, after it at its end, at
    /// rest.
    pub fn sample(&self, t: f64) -> SwingSample {
        let d = self.duration;
        let tau = ((t - self.t0) / d).clamp(0.0, 1.0);
        // The profiles' time derivatives; the bump's, by τ, scaled below.
        let (s, ds, dds) = quintic(t - self.t0, d);
        let (h, dh, ddh) = quintic(t - self.t0, TRAVEL * d);
        let [b, db, ddb] = bump(tau);
        let dyaw = wrap_angle(self.to.yaw - self.from.yaw);
        let across = Vector3::new(self.to.x - self.from.x, self.to.y - self.from.y, 0.0);
        let down = Vector3::new(0.0, 0.0, self.z1 - self.z0);
        let up = Vector3::new(0.0, 0.0, self.height);
        let start = Vector3::new(self.from.x, self.from.y, self.z0);
        SwingSample {
            position: start + across * h + down * s + up * b,
            velocity: across * dh + down * ds + up * (db / d),
            acceleration: across * ddh + down * dds + up * (ddb / (d * d)),
            yaw: wrap_angle(self.from.yaw + dyaw * h),
            yaw_rate: dyaw * dh,
            yaw_acceleration: dyaw * ddh,
        }
    }
}
