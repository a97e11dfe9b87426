//! Walking's pattern generator, pure: footsteps from a command ([`footsteps`]), the
//! divergent component of motion (DCM, the capture point) and the CoM reference over
//! them ([`dcm`]), and the swing feet's paths ([`swing`]) (docs/control-law.md,
//! "Walking").
//!
//! Everything works on the floor plane: a [`Pose2`] is a sole's (or the robot's) position
//! and heading. Plans are written into storage sized once ([`MAX_FOOTSTEPS`]), so that
//! planning again and sampling a plan allocate nothing and can run in the tick.

pub mod dcm;
pub mod footsteps;
pub mod gait;
pub mod recovery;
pub mod swing;

pub use dcm::{DcmPlan, DcmPlanError, DcmSample, DcmTiming, StepPlan};
pub use footsteps::{
    footprints_overlap, plan_to_goal, plan_velocity, Footstep, Footsteps, GoalPlan, StepLimits, Velocity,
    VelocityClip,
};
pub use gait::{CommandReport, Gait, GaitError, Stage, WalkCommand, WalkConfig};
pub use recovery::{choose_step, RecoveryConfig, RecoveryStep, StepContext};
pub use swing::{SwingSample, SwingTrajectory};

use nalgebra::Vector2;

/// Most footsteps one plan holds: 2 m at 0.2 m a step with the closing step, or a half
/// turn at 15° a step, fit with room to spare.
pub const MAX_FOOTSTEPS: usize = 32;

/// A pose on the floor: position, m, and heading about the vertical, rad.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

impl Pose2 {
    pub const fn new(x: f64, y: f64, yaw: f64) -> Pose2 {
        Pose2 { x, y, yaw }
    }

    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.x, self.y)
    }

    /// The point `p`, given in this pose's axes, in the parent's.
    pub fn transform_point(&self, p: Vector2<f64>) -> Vector2<f64> {
        let (s, c) = self.yaw.sin_cos();
        Vector2::new(self.x + c * p.x - s * p.y, self.y + s * p.x + c * p.y)
    }

    /// The point `p`, given in the parent's axes, in this pose's: the inverse of
    /// [`Pose2::transform_point`].
    pub fn point_in(&self, p: Vector2<f64>) -> Vector2<f64> {
        let l = self.between(&Pose2::new(p.x, p.y, 0.0));
        Vector2::new(l.x, l.y)
    }

    /// The vector `v`, given in this pose's axes, in the parent's (turned, not moved).
    pub fn rotate(&self, v: Vector2<f64>) -> Vector2<f64> {
        let (s, c) = self.yaw.sin_cos();
        Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
    }

    /// `self ⊕ d`: the pose `d`, given in this pose's axes, in the parent's.
    pub fn compose(&self, d: &Pose2) -> Pose2 {
        let p = self.transform_point(Vector2::new(d.x, d.y));
        Pose2::new(p.x, p.y, wrap_angle(self.yaw + d.yaw))
    }

    /// `self⁻¹ ∘ other`: `other` in this pose's axes.
    pub fn between(&self, other: &Pose2) -> Pose2 {
        let (s, c) = self.yaw.sin_cos();
        let (dx, dy) = (other.x - self.x, other.y - self.y);
        Pose2::new(
            c * dx + s * dy,
            -s * dx + c * dy,
            wrap_angle(other.yaw - self.yaw),
        )
    }

    /// The pose halfway between two (the robot's frame between its feet).
    pub fn midway(a: &Pose2, b: &Pose2) -> Pose2 {
        Pose2::new(
            0.5 * (a.x + b.x),
            0.5 * (a.y + b.y),
            wrap_angle(a.yaw + 0.5 * wrap_angle(b.yaw - a.yaw)),
        )
    }
}

/// `a` in (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let w = a - t * (a / t).round();
    if w <= -std::f64::consts::PI {
        w + t
    } else {
        w
    }
}
