//! A swing foot's path from lift-off to touch-down: lift, travel, lower.
//!
//! The sole travels horizontally, and turns, along a minimum-jerk profile
//! `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵` of the normalised time `τ`, at rest at both ends; its height
//! goes from the lift-off height to the landing height along the same profile, plus a bump
//! `h · 64 τ³ (1 − τ)³` that reaches `h` at mid-swing and leaves and meets the floor with
//! zero vertical velocity and acceleration. The foot does not slide along the floor as it
//! lifts and lands: the horizontal profile's velocity is zero at both ends, and it has
//! moved only 0.4 % of the step's length by the time the bump is 4 % of its height.

use nalgebra::Vector3;

use super::{wrap_angle, Pose2};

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

/// `s(τ)`, `ds/dτ`, `d²s/dτ²` of the minimum-jerk profile.
fn min_jerk(t: f64) -> [f64; 3] {
    let (t2, t3) = (t * t, t * t * t);
    [
        t3 * (10.0 - 15.0 * t + 6.0 * t2),
        30.0 * t2 * (1.0 - t) * (1.0 - t),
        60.0 * t * (1.0 - t) * (1.0 - 2.0 * t),
    ]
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
        let [s, ds, dds] = min_jerk(tau);
        let [b, db, ddb] = bump(tau);
        let dyaw = wrap_angle(self.to.yaw - self.from.yaw);
        let delta = Vector3::new(
            self.to.x - self.from.x,
            self.to.y - self.from.y,
            self.z1 - self.z0,
        );
        let up = Vector3::new(0.0, 0.0, self.height);
        let start = Vector3::new(self.from.x, self.from.y, self.z0);
        SwingSample {
            position: start + delta * s + up * b,
            velocity: (delta * ds + up * db) / d,
            acceleration: (delta * dds + up * ddb) / (d * d),
            yaw: wrap_angle(self.from.yaw + dyaw * s),
            yaw_rate: dyaw * ds / d,
            yaw_acceleration: dyaw * dds / (d * d),
        }
    }
}
