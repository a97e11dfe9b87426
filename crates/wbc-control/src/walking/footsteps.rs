//! Footsteps from a command: a goal pose of the robot, or a velocity held until changed.
//!
//! Both are planned by one rule, step by step: the foot that swings aims at where it
//! should be (its place beside the goal, or beside where the velocity takes the robot
//! after this step), seen from the stance sole, and the aim is clipped into the step's
//! reach ([`StepLimits`]): at most `forward` ahead and `backward` behind, `yaw` turned,
//! and between `min_width` and `max_width` to its own side of the stance sole. The feet
//! alternate, never cross (a foot always lands on its own side), and a landing whose
//! footprint would overlap the stance sole's (a turn that brings the toes together) is
//! moved outwards until it does not, or turned less. A goal is reached when both feet
//! stand at their places beside it, `width` apart.

use serde::{Deserialize, Serialize};

use super::{wrap_angle, Pose2, MAX_FOOTSTEPS};
use crate::config::Support;
use crate::cwc::SupportRectangle;
use nalgebra::Vector2;

/// One footstep: which foot lands, and the pose of its sole frame on the floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footstep {
    pub foot: Support,
    pub pose: Pose2,
}

/// A plan's footsteps in order, in storage sized once ([`MAX_FOOTSTEPS`]).
#[derive(Debug, Clone)]
pub struct Footsteps {
    steps: [Footstep; MAX_FOOTSTEPS],
    len: usize,
}

impl Default for Footsteps {
    fn default() -> Self {
        Footsteps {
            steps: [Footstep {
                foot: Support::Left,
                pose: Pose2::default(),
            }; MAX_FOOTSTEPS],
            len: 0,
        }
    }
}

impl Footsteps {
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Appends `f`; false (and nothing appended) when full.
    pub fn push(&mut self, f: Footstep) -> bool {
        if self.len == MAX_FOOTSTEPS {
            return false;
        }
        self.steps[self.len] = f;
        self.len += 1;
        true
    }

    pub fn as_slice(&self) -> &[Footstep] {
        &self.steps[..self.len]
    }

    pub fn as_mut_slice(&mut self) -> &mut [Footstep] {
        &mut self.steps[..self.len]
    }

    /// Forgets the first `n` footsteps (those landed), keeping the rest in order.
    pub fn drop_front(&mut self, n: usize) {
        let n = n.min(self.len);
        self.steps.copy_within(n..self.len, 0);
        self.len -= n;
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// A step's reach, in the stance sole's axes (x forward, y to the swing foot's side).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct StepLimits {
    /// The swing sole lands at most this far ahead of the stance sole, m.
    pub forward: f64,
    /// ... and at most this far behind it, m.
    pub backward: f64,
    /// The lateral distance of the sole frames standing and walking straight, m.
    pub width: f64,
    /// The narrowest a step may land (the feet's clearance), m.
    pub min_width: f64,
    /// The widest, m.
    pub max_width: f64,
    /// The most a step turns the swing sole from the stance sole's heading, rad.
    pub yaw: f64,
}

impl Default for StepLimits {
    fn default() -> Self {
        StepLimits {
            forward: 0.20,
            backward: 0.10,
            width: 0.14,
            min_width: 0.11,
            max_width: 0.22,
            yaw: 15f64.to_radians(),
        }
    }
}

/// How a goal was planned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalPlan {
    /// Both feet stand at their places beside the goal after the last footstep; false
    /// when the goal is further than [`MAX_FOOTSTEPS`] steps (the plan goes as far as
    /// they take it: plan again from there).
    pub reached: bool,
}

/// Tolerances for "a foot is at its place".
const AT_PLACE_M: f64 = 1e-6;
const AT_PLACE_RAD: f64 = 1e-6;

/// Where `foot` stands beside the robot's pose `robot` (the frame midway between the
/// soles), `width` apart.
pub fn place_beside(robot: &Pose2, foot: Support, width: f64) -> Pose2 {
    robot.compose(&Pose2::new(0.0, foot.sign() * 0.5 * width, 0.0))
}

/// Footsteps that take the robot, standing with its soles at `feet` (left, right; world
/// poses), to stand at `goal` (the world pose of the frame midway between the soles),
/// into `out`. The robot's pose advances towards the goal by at most a step's worth each
/// step ([`StepLimits::per_step`]); the swinging foot aims at its place beside that pose,
/// within the step's reach, and once the pose is at the goal the feet close up to their
/// places beside it. The first foot to swing is `first`, or (`None`) the one on the side
/// the goal lies or turns to (left when straight ahead or behind), so that the feet open
/// rather than cross. `soles` are the footprints (left, right) in the sole frames, for the
/// collision check. `from_rest`: the robot stands still, and its first step goes at most
/// half as far forward or backward ([`StepLimits::from_rest`]).
pub fn plan_to_goal(
    feet: [Pose2; 2],
    goal: &Pose2,
    first: Option<Support>,
    from_rest: bool,
    limits: &StepLimits,
    soles: &[SupportRectangle; 2],
    out: &mut Footsteps,
) -> GoalPlan {
    out.clear();
    let mut feet = feet;
    let mut robot = Pose2::midway(&feet[0], &feet[1]);
    let local = robot.between(goal);
    let mut swing = first.unwrap_or_else(|| first_swing(local.y, local.yaw));
    let places = [
        place_beside(goal, Support::Left, limits.width),
        place_beside(goal, Support::Right, limits.width),
    ];
    for k in 0..MAX_FOOTSTEPS {
        if at_place(&feet[0], &places[0]) && at_place(&feet[1], &places[1]) {
            return GoalPlan { reached: true };
        }
        let limits = if k == 0 && from_rest {
            &limits.from_rest()
        } else {
            limits
        };
        let (dx_max, dx_min, dy_max, dyaw_max) = limits.per_step();
        let d = robot.between(goal);
        robot = robot.compose(&Pose2::new(
            d.x.clamp(dx_min, dx_max),
            d.y.clamp(-dy_max, dy_max),
            d.yaw.clamp(-dyaw_max, dyaw_max),
        ));
        step_beside(&robot, &mut feet, &mut swing, limits, soles, out);
    }
    GoalPlan {
        reached: at_place(&feet[0], &places[0]) && at_place(&feet[1], &places[1]),
    }
}

/// A walking velocity in the robot's frame: forward and leftward, m/s, and turning
/// about the vertical, rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Velocity {
    pub vx: f64,
    pub vy: f64,
    pub wz: f64,
}

/// Which components of a velocity command were clipped to what the steps can do, and
/// the velocity followed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VelocityClip {
    pub vx: bool,
    pub vy: bool,
    pub wz: bool,
    pub followed: Velocity,
}

impl VelocityClip {
    pub fn any(&self) -> bool {
        self.vx || self.vy || self.wz
    }
}

impl StepLimits {
    /// The limits of a first step from standing: half as far forward and backward. The CoM
    /// starts at rest between the feet and is still close to the stance foot when the first
    /// swing lands; a full step there is beyond the leg's reach (on the iCub, measured: the
    /// knee straight at a 0.15 m first touch-down, the foot landing on its toe).
    pub fn from_rest(&self) -> StepLimits {
        StepLimits {
            forward: 0.5 * self.forward,
            backward: 0.5 * self.backward,
            ..*self
        }
    }

    /// How far the robot's pose may advance in one step: forward, backward (negative),
    /// sideways either way, and turned either way. A step lands the swing foot up to
    /// `forward` ahead of the stance foot, so the pose between them advances by as much;
    /// sideways the leading foot opens to `max_width` and the other closes to `width`, half
    /// the difference a step; a turn of `yaw` a step keeps each sole within `yaw` of the
    /// other's heading.
    pub fn per_step(&self) -> (f64, f64, f64, f64) {
        (
            self.forward,
            -self.backward,
            0.5 * (self.max_width - self.width),
            self.yaw,
        )
    }

    /// The fastest velocity components steps of period `step_s` can follow: forward,
    /// backward, sideways and turning speeds, [`StepLimits::per_step`] each step.
    pub fn max_velocity(&self, step_s: f64) -> (f64, f64, f64, f64) {
        let (fwd, back, side, turn) = self.per_step();
        (fwd / step_s, -back / step_s, side / step_s, turn / step_s)
    }

    /// `v` clipped to [`StepLimits::max_velocity`], reporting each clipped component.
    pub fn clip(&self, v: Velocity, step_s: f64) -> VelocityClip {
        let (fwd, back, side, turn) = self.max_velocity(step_s);
        let vx = v.vx.clamp(-back, fwd);
        let vy = v.vy.clamp(-side, side);
        let wz = v.wz.clamp(-turn, turn);
        VelocityClip {
            vx: vx != v.vx,
            vy: vy != v.vy,
            wz: wz != v.wz,
            followed: Velocity { vx, vy, wz },
        }
    }
}

/// The next `steps` footsteps (at most [`MAX_FOOTSTEPS`]) of a walk at `v` (the robot's
/// frame, clipped first: the report says what was clipped), each `step_s` long, from
/// the soles at `feet` with `swing` the next foot to lift, into `out`. The robot's pose
/// after step `k` is where the velocity, held, takes `robot` (its pose now: midway between
/// the soles standing; on the way, the pose beside the foot that last landed) in
/// `k · step_s`; each foot aims at its place beside that pose, within the step's reach
/// (`from_rest`: the first within [`StepLimits::from_rest`]).
#[allow(clippy::too_many_arguments)]
pub fn plan_velocity(
    feet: [Pose2; 2],
    robot: Pose2,
    swing: Support,
    from_rest: bool,
    v: Velocity,
    step_s: f64,
    steps: usize,
    limits: &StepLimits,
    soles: &[SupportRectangle; 2],
    out: &mut Footsteps,
) -> VelocityClip {
    out.clear();
    let clip = limits.clip(v, step_s);
    let v = clip.followed;
    let mut feet = feet;
    let mut swing = swing;
    let mut robot = robot;
    for k in 0..steps.min(MAX_FOOTSTEPS) {
        robot = advance(&robot, &v, step_s);
        let limits = if k == 0 && from_rest {
            &limits.from_rest()
        } else {
            limits
        };
        step_beside(&robot, &mut feet, &mut swing, limits, soles, out);
    }
    clip
}

/// One footstep of either planner: the `swing` foot aims at its place beside `robot`,
/// lands within reach of the other, and the other foot swings next.
fn step_beside(
    robot: &Pose2,
    feet: &mut [Pose2; 2],
    swing: &mut Support,
    limits: &StepLimits,
    soles: &[SupportRectangle; 2],
    out: &mut Footsteps,
) {
    let i = swing.index();
    let aim = place_beside(robot, *swing, limits.width);
    let landing = reachable(&feet[1 - i], *swing, &aim, limits, soles);
    out.push(Footstep {
        foot: *swing,
        pose: landing,
    });
    feet[i] = landing;
    *swing = swing.other();
}

/// `pose` moved by the velocity `v` (its own frame) held for `dt`: the exact arc.
fn advance(pose: &Pose2, v: &Velocity, dt: f64) -> Pose2 {
    let dyaw = v.wz * dt;
    // The chord of the arc, in the pose's frame at the arc's start.
    let (sx, sy) = if dyaw.abs() < 1e-9 {
        (v.vx * dt, v.vy * dt)
    } else {
        let (s, c) = dyaw.sin_cos();
        let (a, b) = (s / v.wz, (1.0 - c) / v.wz);
        (a * v.vx - b * v.vy, b * v.vx + a * v.vy)
    };
    pose.compose(&Pose2::new(sx, sy, dyaw))
}

/// The first foot to swing towards a goal at lateral offset `y` and heading `yaw` from the
/// robot: the one on that side, so that the feet open rather than cross.
fn first_swing(y: f64, yaw: f64) -> Support {
    if y.abs() > 1e-6 {
        if y > 0.0 {
            Support::Left
        } else {
            Support::Right
        }
    } else if yaw < -1e-6 {
        Support::Right
    } else {
        Support::Left
    }
}

fn at_place(foot: &Pose2, place: &Pose2) -> bool {
    (foot.x - place.x).abs() < AT_PLACE_M
        && (foot.y - place.y).abs() < AT_PLACE_M
        && wrap_angle(foot.yaw - place.yaw).abs() < AT_PLACE_RAD
}

/// Where the `swing` foot lands aiming at `aim`, from the sole at `stance`: the aim in the
/// stance sole's axes, clipped into the step's reach, then moved outwards (and, failing
/// that, turned back towards the stance heading) until the footprints are clear.
fn reachable(
    stance: &Pose2,
    swing: Support,
    aim: &Pose2,
    limits: &StepLimits,
    soles: &[SupportRectangle; 2],
) -> Pose2 {
    let s = swing.sign();
    let rel = stance.between(aim);
    let x = rel.x.clamp(-limits.backward, limits.forward);
    let lateral = (s * rel.y).clamp(limits.min_width, limits.max_width);
    let mut yaw = rel.yaw.clamp(-limits.yaw, limits.yaw);
    let (swing_sole, stance_sole) = (&soles[swing.index()], &soles[swing.other().index()]);
    // Turning a foot towards the other brings its toe (or heel) in: first widen, in
    // 5 mm steps up to max_width, then halve the turn, until the soles are clear.
    for _ in 0..8 {
        let mut w = lateral;
        while w <= limits.max_width + 1e-12 {
            let landing = stance.compose(&Pose2::new(x, s * w, yaw));
            if !footprints_overlap(stance, stance_sole, &landing, swing_sole) {
                return landing;
            }
            w += 0.005;
        }
        yaw *= 0.5;
    }
    stance.compose(&Pose2::new(x, s * limits.max_width, 0.0))
}

/// Whether two soles' footprints (rectangles in their sole frames, at floor poses `a`
/// and `b`) overlap: the separating-axis test on the four edge normals.
pub fn footprints_overlap(a: &Pose2, ra: &SupportRectangle, b: &Pose2, rb: &SupportRectangle) -> bool {
    let ca = corners(a, ra);
    let cb = corners(b, rb);
    for pose in [a, b] {
        let (s, c) = pose.yaw.sin_cos();
        for axis in [Vector2::new(c, s), Vector2::new(-s, c)] {
            let (lo_a, hi_a) = project(&ca, &axis);
            let (lo_b, hi_b) = project(&cb, &axis);
            if hi_a < lo_b || hi_b < lo_a {
                return false;
            }
        }
    }
    true
}

fn corners(pose: &Pose2, r: &SupportRectangle) -> [Vector2<f64>; 4] {
    [
        pose.transform_point(Vector2::new(r.x[0], r.y[0])),
        pose.transform_point(Vector2::new(r.x[1], r.y[0])),
        pose.transform_point(Vector2::new(r.x[1], r.y[1])),
        pose.transform_point(Vector2::new(r.x[0], r.y[1])),
    ]
}

fn project(points: &[Vector2<f64>; 4], axis: &Vector2<f64>) -> (f64, f64) {
    points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            let d = p.dot(axis);
            (lo.min(d), hi.max(d))
        })
}
