//! A walk as the law's contact plan: footsteps planned from a command, the DCM and the CoM
//! reference over them, and the feet's contacts, each change confirmed by the feet's
//! forces, never by the clock alone.
//!
//! The walk runs on a clock of its own, the plan's time, which follows the law's except
//! while the robot keeps it waiting: a swing foot still loaded at its planned lift-off
//! (it lifts only below `unloaded_force`; after `unload_timeout_s` the walk is given up
//! and the robot stays on both feet), or a foot that has not touched down when its swing
//! ended (it goes on down at `search_speed`, at most `search_depth` below the planned
//! landing, until it touches down). A touch-down is confirmed by the foot's F/T sensor:
//! above `touchdown_force` with the centre of pressure inside the sole, not on an edge
//! (the foot lies flat), for `touchdown_flat_s`. While the plan waits for a lift-off its
//! DCM stands still with the CMP on it and the CoM reference goes on towards it; while a
//! late foot searches, on one foot, the DCM reference goes on diverging from the stance
//! CMP as the robot's does, and at the touch-down the DCM over the same footsteps is
//! planned again from where it has come. A touch-down before the swing's end, once past
//! half of it, is taken at once.
//!
//! In each double support the foot that landed has its normal-force ceiling ramped up
//! over `reload_s` and the foot that will swing next has its ceiling ramped down over
//! the last `unload_s` before its lift-off; both feet are in the contact set. In single
//! support only the stance foot is; the swing foot follows a [`SwingTrajectory`].
//!
//! A new command while walking (another goal or velocity, or a stop) is taken at the next
//! touch-down: the footsteps are planned again from where the feet then are, and the DCM
//! from where its reference then is, moving, so that neither it nor the CMP jumps. A
//! velocity is planned `velocity_horizon` steps ahead and again at every touch-down. A
//! stop closes the feet beside the one that landed: the walk always ends standing, in
//! double support, the DCM at rest between the feet.
//!
//! [`Gait::update`] allocates nothing, nor does a command.

use nalgebra::{Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use wbc_dynamics::spatial::rotation_z;

use super::dcm::{ComReference, DcmPlanError};
use super::footsteps::place_beside;
use super::recovery::{choose_step, RecoveryConfig, RecoveryStep, StepContext};
use super::swing::TRAVEL;
use super::{
    plan_to_goal, plan_velocity, DcmPlan, DcmTiming, Footstep, Footsteps, Pose2, StepLimits, SwingTrajectory,
    Velocity, VelocityClip, MAX_FOOTSTEPS,
};
use crate::config::Support;
use crate::cwc::SupportRectangle;
use crate::sequence::{
    quintic, ContactState, FootObservation, Phase, SwingReference, EVENT_RECOVERY_STEP, EVENT_STEP_ADJUSTED,
    EVENT_TOUCHDOWN, EVENT_TOUCHDOWN_EARLY, EVENT_TOUCHDOWN_LATE, EVENT_UNLOAD_TIMEOUT,
};

/// `[control.walk]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct WalkConfig {
    pub limits: StepLimits,
    pub timing: DcmTiming,
    /// The swing sole's height above the line between lift-off and landing at mid-swing, m.
    pub swing_height: f64,
    /// The swing ends this far below its landing height (the foot presses into the
    /// ground it expects), m.
    pub touchdown_depth: f64,
    /// The swing foot's ceiling ramps to 0 over this much of the double support before its
    /// lift-off, s.
    #[serde(rename = "unload_s")]
    pub unload: f64,
    /// The landed foot's ceiling ramps up over this much after its touch-down, s.
    #[serde(rename = "reload_s")]
    pub reload: f64,
    /// A foot lifts only below this measured normal force, N.
    pub unloaded_force: f64,
    /// A touch-down is confirmed above this measured normal force, N ...
    pub touchdown_force: f64,
    /// ... with the measured CoP at least this far inside the sole's support rectangle, m
    /// (0: by the force alone). A foot that meets the ground on an edge or a corner has
    /// its CoP there; loaded then, it slaps down flat (590 N for a sample, measured).
    pub touchdown_cop_margin: f64,
    /// ... both held this long without a break, s (the impact's F/T spike passes the CoP
    /// test for a sample or two).
    #[serde(rename = "touchdown_flat_s")]
    pub touchdown_flat: f64,
    /// A foot above `touchdown_force` this long is confirmed even with its CoP on an
    /// edge, s: the walk does not wait for ever on a sole that will not lie flat.
    #[serde(rename = "touchdown_flat_timeout_s")]
    pub touchdown_flat_timeout: f64,
    /// A foot still loaded this long after its planned lift-off ends the walk, s.
    #[serde(rename = "unload_timeout_s")]
    pub unload_timeout: f64,
    /// A late foot goes on down at most this far below its planned landing, m.
    pub search_depth: f64,
    /// ... at this speed, m/s.
    pub search_speed: f64,
    /// While a late foot searches, the DCM reference goes on diverging from the stance
    /// CMP (as the robot's does, on one foot) for at most this long, then stands still,
    /// s. Held at once, it stopped the fast walk at every late touch-down (5 of 17 walks
    /// stood); diverging for as long as a search lasted, it ran away during the long
    /// searches of the 100 Hz backward walk.
    #[serde(rename = "search_diverge_s")]
    pub search_diverge: f64,
    /// Footsteps planned ahead for a velocity command.
    pub velocity_horizon: usize,
    /// The CoM is lowered this much while walking, m: standing, the iCub's knees are
    /// nearly straight (hip to ankle 0.423 m of the 0.435 m the leg reaches), so a foot
    /// 0.1 m ahead of the hip is already out of reach; 4 cm lower, 0.2 m is in it.
    pub crouch: f64,
    /// ... over this time (quintic, at rest at both ends), from the command that starts a
    /// walk, and back up once it has ended, s. At most `timing.initial_s`: the robot is
    /// down before its first lift-off.
    #[serde(rename = "crouch_s")]
    pub crouch_time: f64,
    /// Push recovery by a step while standing (`[control.walk.recovery]`); `None`: none.
    pub recovery: Option<RecoveryConfig>,
}

impl Default for WalkConfig {
    fn default() -> Self {
        WalkConfig {
            limits: StepLimits::default(),
            timing: DcmTiming::default(),
            swing_height: 0.03,
            touchdown_depth: 0.005,
            unload: 0.1,
            reload: 0.1,
            unloaded_force: 10.0,
            touchdown_force: 30.0,
            touchdown_cop_margin: 0.005,
            touchdown_flat: 0.005,
            touchdown_flat_timeout: 0.1,
            unload_timeout: 0.5,
            search_depth: 0.02,
            search_speed: 0.05,
            search_diverge: 0.05,
            velocity_horizon: 4,
            crouch: 0.0,
            crouch_time: 1.0,
            recovery: None,
        }
    }
}

/// What the user asks of the walk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WalkCommand {
    /// Stand at this pose of the robot (the frame midway between the soles), given in the
    /// robot's frame when the command is taken.
    Goal(Pose2),
    /// Walk at this velocity (the robot's frame) until told otherwise.
    Velocity(Velocity),
    /// Close the feet and stand.
    Stop,
}

/// How a command was taken.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CommandReport {
    /// Footsteps planned.
    pub steps: usize,
    /// A goal beyond [`MAX_FOOTSTEPS`] steps: the walk goes as far as they take it.
    pub goal_beyond_plan: bool,
    /// What of a velocity was clipped to the steps' reach.
    pub clip: VelocityClip,
    /// Taken at the next touch-down rather than now (the robot was walking).
    pub deferred: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum GaitError {
    #[error(transparent)]
    Plan(#[from] DcmPlanError),
}

/// Where the walk is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// On both feet, nothing to do.
    Standing,
    /// Double support before single support `k` (or, after the last, until the DCM rests).
    Transfer { k: usize },
    /// Foot of step `k` in the air, on its swing.
    Swing { k: usize },
    /// Foot of step `k` past its swing's end without a touch-down, going on down.
    Search { k: usize },
}

/// The walk's state between ticks; storage sized once.
#[derive(Debug, Clone)]
pub struct Gait {
    cfg: WalkConfig,
    soles: [SupportRectangle; 2],
    max_normal_force: f64,
    weight: f64,
    steps: Footsteps,
    dcm: DcmPlan,
    cmps: [Vector2<f64>; MAX_FOOTSTEPS + 1],
    com: ComReference,
    /// The CoM reference's velocity and acceleration this tick (horizontal).
    com_rates: [Vector2<f64>; 2],
    stage: Stage,
    /// The plan's clock, s; the law's time at the last update.
    tau: f64,
    last_t: Option<f64>,
    /// The feet's soles as the plan has them (landed where planned, or where they touched).
    feet: [Pose2; 2],
    feet_z: [f64; 2],
    swing: SwingTrajectory,
    /// Plan time of the last touch-down and which foot it was.
    touchdown: Option<(f64, usize)>,
    /// A command waiting for the next touch-down.
    pending: Option<WalkCommand>,
    /// The velocity being followed, planned again at every touch-down.
    velocity: Option<Velocity>,
    state: ContactState,
    /// Law time the walk started waiting for a lift-off.
    waiting_since: Option<f64>,
    /// The CoM's height offset: from, to (m), since (law time, s).
    height: (f64, f64, f64),
    /// How a command that waited for a touch-down was planned when it was taken, until
    /// [`Gait::take_deferred_report`] collects it.
    deferred_report: Option<Result<CommandReport, GaitError>>,
    /// How much earlier than planned the touch-down being planned from came, s: the
    /// first double support of that plan lasts this much longer, keeping the schedule.
    early_by: f64,
    /// Where the DCM rests standing, in the frame midway between the feet: taken from the
    /// CoM reference when a command comes while standing, and where every walk ends.
    stance_offset: Vector2<f64>,
    /// Law times since when the swing foot has carried `touchdown_force`, and since when
    /// its measured CoP has been inside its sole by the margin (touch-down confirmation).
    loaded_since: Option<f64>,
    flat_since: Option<f64>,
    /// The last update's time step, s.
    dt: f64,
    /// Lift-offs since the walk started from standing (the telemetry's step number:
    /// footsteps planned again count on).
    lifts: u32,
    /// The timing of the plan under way: the walk's, or a recovery step's.
    timing: DcmTiming,
    /// Standing, the CoM reference is the standing one (`com_home`, which may move: a
    /// sway) plus this, the walks' displacement so far (horizontal, m).
    standing_offset: Vector2<f64>,
    /// The last update's `com_home`, horizontal.
    home: Vector2<f64>,
    /// The standing reference when the walk under way began: the walk moves the standing
    /// offset by where it ends less this.
    walk_start: Vector2<f64>,
    /// The estimated DCM and CoM (horizontal, world) of the last tick, for the step
    /// adjustment ([`Gait::observe`]).
    measured: Option<(Vector2<f64>, Vector2<f64>)>,
    /// The swing's landing moved (plan time since when) by this much (world, m).
    adjust_since: Option<f64>,
    adjust_offset: Vector2<f64>,
    /// The landing's move the DCM asked for, before the step limits (world): the later
    /// footsteps follow it.
    adjust_wanted: Vector2<f64>,
    /// How far the footsteps after a moved landing moved with it at this tick's
    /// touch-down (world, m), if they did ([`Gait::footsteps_followed`]).
    followed: Option<Vector2<f64>>,
}

fn pose_of(sole: &FootObservation) -> (Pose2, f64) {
    let r = &sole.sole.rotation;
    let p = &sole.sole.translation;
    (Pose2::new(p.x, p.y, r[(1, 0)].atan2(r[(0, 0)])), p.z)
}

fn yaw_rotation(yaw: f64) -> Matrix3<f64> {
    let (s, c) = yaw.sin_cos();
    rotation_z(s, c)
}

impl Gait {
    /// `omega`: `√(g/z)` of the CoM's height, s⁻¹; `soles`: the footprints (left, right)
    /// in the sole frames; `max_normal_force` each foot's ceiling outside transitions and
    /// `weight` the robot's, N (the reload ramps the ceiling up to it).
    pub fn new(
        cfg: &WalkConfig,
        omega: f64,
        soles: [SupportRectangle; 2],
        max_normal_force: f64,
        weight: f64,
    ) -> Gait {
        Gait {
            cfg: *cfg,
            soles,
            max_normal_force,
            weight,
            steps: Footsteps::default(),
            dcm: DcmPlan::new(omega),
            cmps: [Vector2::zeros(); MAX_FOOTSTEPS + 1],
            com: ComReference::new(Vector2::zeros()),
            com_rates: [Vector2::zeros(); 2],
            stage: Stage::Standing,
            tau: 0.0,
            last_t: None,
            feet: [Pose2::default(); 2],
            feet_z: [0.0; 2],
            swing: SwingTrajectory {
                from: Pose2::default(),
                z0: 0.0,
                to: Pose2::default(),
                z1: 0.0,
                height: 0.0,
                t0: 0.0,
                duration: 1.0,
            },
            touchdown: None,
            pending: None,
            velocity: None,
            state: ContactState {
                in_contact: [true; 2],
                ceiling: [max_normal_force; 2],
                ..ContactState::default()
            },
            waiting_since: None,
            height: (0.0, 0.0, 0.0),
            deferred_report: None,
            early_by: 0.0,
            stance_offset: Vector2::zeros(),
            loaded_since: None,
            flat_since: None,
            lifts: 0,
            dt: 0.0,
            timing: cfg.timing,
            standing_offset: Vector2::zeros(),
            home: Vector2::zeros(),
            walk_start: Vector2::zeros(),
            measured: None,
            adjust_since: None,
            adjust_offset: Vector2::zeros(),
            adjust_wanted: Vector2::zeros(),
            followed: None,
        }
    }

    pub fn stage(&self) -> Stage {
        self.stage
    }

    pub fn state(&self) -> &ContactState {
        &self.state
    }

    /// The footsteps of the plan under way.
    pub fn footsteps(&self) -> &Footsteps {
        &self.steps
    }

    /// How the command that waited for this tick's touch-down was planned (once; `None`
    /// when no waiting command was taken since the last call).
    pub fn take_deferred_report(&mut self) -> Option<Result<CommandReport, GaitError>> {
        self.deferred_report.take()
    }

    /// The footsteps still to land: the one swinging (or next to swing) first; empty
    /// standing.
    pub fn upcoming(&self) -> &[Footstep] {
        let steps = self.steps.as_slice();
        match self.stage {
            Stage::Standing => &[],
            Stage::Transfer { k } | Stage::Swing { k } | Stage::Search { k } => &steps[k.min(steps.len())..],
        }
    }

    /// The plan's clock, s (the law's time, less what the robot kept it waiting).
    pub fn clock(&self) -> f64 {
        self.tau
    }

    pub fn dcm(&self) -> &DcmPlan {
        &self.dcm
    }

    /// The CoM reference's horizontal position, m.
    pub fn com_reference(&self) -> Vector2<f64> {
        self.com.position
    }

    /// Takes `cmd`: at once when standing (the soles where `feet` says, the CoM reference
    /// at `com`, horizontal, if the walk has none yet), at the next touch-down when walking.
    pub fn command(
        &mut self,
        cmd: WalkCommand,
        feet: &[FootObservation; 2],
        com: Vector2<f64>,
    ) -> Result<CommandReport, GaitError> {
        if self.stage != Stage::Standing {
            self.pending = Some(cmd);
            return Ok(CommandReport {
                deferred: true,
                ..CommandReport::default()
            });
        }
        for (i, f) in feet.iter().enumerate() {
            (self.feet[i], self.feet_z[i]) = pose_of(f);
        }
        if self.last_t.is_none() {
            // Before the first tick: the reference starts where the caller has it.
            self.rest_at(com);
        }
        let xi = self.com.position;
        self.walk_start = xi;
        let mid = Pose2::midway(&self.feet[0], &self.feet[1]);
        self.stance_offset = mid.point_in(xi);
        self.plan(cmd, xi, Vector2::zeros(), None)
    }

    /// A recovery step is under way: from its decision until the robot stands again.
    pub fn recovering(&self) -> bool {
        self.state.events & EVENT_RECOVERY_STEP != 0
    }

    /// The estimated DCM and CoM (horizontal, world) the next update's step adjustment
    /// judges the swing by ([`RecoveryConfig::adjust_trigger`]).
    pub fn observe(&mut self, dcm: Vector2<f64>, com: Vector2<f64>) {
        self.measured = Some((dcm, com));
    }

    /// How far the landing of the step in the air has been moved by the step adjustment
    /// (world, m); zero when it has not.
    pub fn landing_shift(&self) -> Vector2<f64> {
        self.adjust_offset
    }

    /// At the touch-down of a moved landing, how far the footsteps after it moved with it
    /// (world, m; the next one kept within the walk's widths of the landed foot): `Some`
    /// on that tick only.
    pub fn footsteps_followed(&self) -> Option<Vector2<f64>> {
        self.followed
    }

    /// A push-recovery step from standing ([`super::recovery`]), planned from the DCM
    /// `dcm` and the CoM `com` as estimated (horizontal, world), the soles where `feet`
    /// says: the CoM reference starts at the CoM and the DCM reference at the DCM, so
    /// that the law aims at the robot where the push has put it, not where it stood.
    /// `None`, the walk as it was, unless standing with `[control.walk.recovery]` and a
    /// step that can be chosen.
    pub fn recover(
        &mut self,
        feet: &[FootObservation; 2],
        com: Vector2<f64>,
        dcm: Vector2<f64>,
    ) -> Option<RecoveryStep> {
        let rc = self.cfg.recovery?;
        if self.stage != Stage::Standing {
            return None;
        }
        let mut poses = [Pose2::default(); 2];
        let mut z = [0.0; 2];
        for (i, f) in feet.iter().enumerate() {
            (poses[i], z[i]) = pose_of(f);
        }
        let ctx = StepContext {
            omega: self.dcm.omega(),
            unload_s: self.cfg.unload,
            max_width: self.cfg.limits.max_width,
        };
        let step = choose_step(&rc, &ctx, &poses, &self.soles, dcm)?;
        self.dcm.plan_step(self.tau, dcm, &step.plan).ok()?;
        // The transfer as the plan has it: the swing foot unloads over the plan's ramp.
        self.timing = DcmTiming {
            initial: step.plan.hold_s + step.plan.unload_s,
            single_support: rc.single_support,
            double_support: 2.0 * rc.switch,
            last: rc.last,
            split: 0.5,
        };
        self.cmps[0] = step.plan.stance;
        self.cmps[1] = step.plan.rest;
        (self.feet, self.feet_z) = (poses, z);
        self.steps.clear();
        self.steps.push(Footstep {
            foot: step.swing,
            pose: step.landing,
        });
        // Where the DCM rests after the step, in the frame midway between the feet then:
        // a late touch-down plans the DCM again to it.
        let mut after = poses;
        after[step.swing.index()] = step.landing;
        self.stance_offset = Pose2::midway(&after[0], &after[1]).point_in(step.plan.rest);
        // The standing reference, not the CoM: where the push moved the robot to counts.
        self.walk_start = self.com.position;
        self.com.position = com;
        self.velocity = None;
        self.pending = None;
        self.lifts = 0;
        self.stage = Stage::Transfer { k: 0 };
        self.state.events |= EVENT_RECOVERY_STEP;
        Some(step)
    }

    /// Plans `cmd` from the feet as the plan has them, the DCM at `xi` moving at
    /// `xi_dot`, now; `swing` the next foot to lift when walking on (`None`: standing, the
    /// planner chooses).
    fn plan(
        &mut self,
        cmd: WalkCommand,
        xi: Vector2<f64>,
        xi_dot: Vector2<f64>,
        swing: Option<Support>,
    ) -> Result<CommandReport, GaitError> {
        let c = &self.cfg;
        let robot = Pose2::midway(&self.feet[0], &self.feet[1]);
        let mut report = CommandReport::default();
        self.velocity = None;
        self.timing = c.timing;
        self.state.events &= !EVENT_RECOVERY_STEP;
        match cmd {
            WalkCommand::Goal(g) => {
                let goal = robot.compose(&g);
                report.goal_beyond_plan = !plan_to_goal(
                    self.feet,
                    &goal,
                    swing,
                    swing.is_none(),
                    &c.limits,
                    &self.soles,
                    &mut self.steps,
                )
                .reached;
            }
            WalkCommand::Velocity(v) => {
                let first = swing.unwrap_or(if v.vy < 0.0 || v.vy == 0.0 && v.wz < 0.0 {
                    Support::Right
                } else {
                    Support::Left
                });
                // Standing, the robot is between its feet; on the way, beside the foot
                // that landed (the velocity goes on from where it had taken the robot).
                let from = match swing {
                    Some(next) => {
                        let landed = next.other().index();
                        let off = Pose2::new(0.0, -next.other().sign() * 0.5 * c.limits.width, 0.0);
                        self.feet[landed].compose(&off)
                    }
                    None => robot,
                };
                report.clip = plan_velocity(
                    self.feet,
                    from,
                    first,
                    swing.is_none(),
                    v,
                    c.timing.step(),
                    c.velocity_horizon,
                    &c.limits,
                    &self.soles,
                    &mut self.steps,
                );
                self.velocity = Some(report.clip.followed);
            }
            WalkCommand::Stop => match swing {
                // Close beside the foot that landed last.
                Some(next) => {
                    let a = next.other().index();
                    let beside = place_beside(&self.feet[a], next, c.limits.width);
                    let goal = Pose2::midway(&self.feet[a], &beside);
                    plan_to_goal(
                        self.feet,
                        &goal,
                        swing,
                        false,
                        &c.limits,
                        &self.soles,
                        &mut self.steps,
                    );
                }
                // Standing already.
                None => self.steps.clear(),
            },
        }
        report.steps = self.steps.len();
        self.plan_dcm(0, xi, xi_dot, swing.is_some())?;
        if swing.is_none() {
            self.lifts = 0;
        }
        let n = self.steps.len();
        self.stage = if n == 0 && swing.is_none() {
            Stage::Standing
        } else {
            Stage::Transfer { k: 0 }
        };
        Ok(report)
    }

    /// The DCM over the footsteps from `first` on, from `xi` moving at `xi_dot` now;
    /// `walking`: planned at a touch-down (the double support under way is the first).
    fn plan_dcm(
        &mut self,
        first: usize,
        xi: Vector2<f64>,
        xi_dot: Vector2<f64>,
        walking: bool,
    ) -> Result<(), GaitError> {
        // The CMPs: each single support's stance sole centre, then where the robot stood
        // before the walk, relative to the feet (its standing posture: between the sole
        // centres instead moved the CoM 1.9 cm ahead of it on the iCub, and the base
        // with it).
        let mut feet = self.feet;
        let steps = &self.steps.as_slice()[first.min(self.steps.len())..];
        let n = steps.len();
        for (k, s) in steps.iter().enumerate() {
            let i = s.foot.index();
            self.cmps[k] = self.centre(1 - i, &feet[1 - i]);
            feet[i] = s.pose;
        }
        self.cmps[n] = Pose2::midway(&feet[0], &feet[1]).transform_point(self.stance_offset);
        let mut timing = self.timing;
        if walking {
            // Planned again at a touch-down: the double support under way is the first,
            // to the lift-off the plan it replaces had.
            timing.initial = self.timing.double_support + self.early_by;
        }
        self.dcm.plan(self.tau, xi, xi_dot, &self.cmps[..=n], &timing)?;
        Ok(())
    }

    /// The CoM reference and the empty plan's DCM at rest at `xi`.
    fn rest_at(&mut self, xi: Vector2<f64>) {
        self.com.position = xi;
        self.dcm.rest_at(xi);
    }

    fn centre(&self, foot: usize, pose: &Pose2) -> Vector2<f64> {
        pose.transform_point(self.soles[foot].center().xy())
    }

    /// One tick at the law's time `t`, with what the feet tell; `com_home` is the CoM
    /// reference the walk's offset adds to.
    pub fn update(&mut self, t: f64, feet: &[FootObservation; 2], com_home: &Vector3<f64>) -> &ContactState {
        let dt = self.last_t.map_or(0.0, |l| (t - l).max(0.0));
        self.dt = dt;
        self.home = com_home.xy();
        if self.last_t.is_none() && self.stage == Stage::Standing {
            // The DCM rests where the CoM reference starts. The empty plan's rest at the
            // origin (the left sole, where the world is put) pulled the standing robot onto
            // its left foot in the second before every walk, the right one at its 30 N floor.
            // A walk commanded before this first tick has put its reference there already
            // (`command`): resting now would drop its plan.
            self.rest_at(com_home.xy());
        }
        self.last_t = Some(t);
        self.state.events &= !EVENT_TOUCHDOWN;
        self.followed = None;
        let c = self.cfg;
        let mut held = false;
        let mut waiting_for_lift = false;
        match self.stage {
            Stage::Standing => {
                self.state.phase = Phase::DoubleSupport;
                self.state.in_contact = [true; 2];
                self.state.swing = None;
                self.state.ceiling = [self.max_normal_force; 2];
            }
            Stage::Transfer { k } => {
                self.state.swing = None;
                self.state.in_contact = [true; 2];
                match self.dcm.single_supports().get(k).copied() {
                    Some((a, _)) => {
                        let f = self.steps.as_slice()[k].foot.index();
                        self.state.phase = Phase::Unload;
                        self.state.ceiling = [self.reloaded(0), self.reloaded(1)];
                        let down = ((a - self.tau) / c.unload).clamp(0.0, 1.0);
                        self.state.ceiling[f] = self.state.ceiling[f].min(down * self.weight);
                        if self.tau >= a {
                            if feet[f].normal_force < c.unloaded_force {
                                self.lift(k, f, &feet[f]);
                            } else {
                                waiting_for_lift = true;
                                let since = *self.waiting_since.get_or_insert(t);
                                if t - since > c.unload_timeout {
                                    // The foot will not unload: give the walk up on both feet.
                                    self.state.events |= EVENT_UNLOAD_TIMEOUT;
                                    self.finish();
                                }
                            }
                        }
                    }
                    None => {
                        // After the last touch-down: stand once the DCM rests and the CoM
                        // reference has come to it (under 1 mm/s).
                        self.state.phase = Phase::Reload;
                        self.state.ceiling = [self.reloaded(0), self.reloaded(1)];
                        if self.tau >= self.dcm.span().1 && self.com_rates[0].norm() < 1e-3 {
                            self.finish();
                        }
                    }
                }
            }
            Stage::Swing { k } | Stage::Search { k } => {
                let (a, b) = self.dcm.single_supports()[k];
                let f = self.steps.as_slice()[k].foot.index();
                let searching = matches!(self.stage, Stage::Search { .. });
                if !searching && self.tau >= b {
                    self.stage = Stage::Search { k };
                    self.state.events |= EVENT_TOUCHDOWN_LATE;
                }
                if !searching {
                    self.adjust_landing(k, f);
                }
                let past_half = self.tau >= 0.5 * (a + b);
                if self.touchdown_confirmed(f, &feet[f], t) && past_half {
                    // Early: while its reference was still above the height it lifted
                    // off from (an obstacle, a raised floor).
                    if self.state.swing_ref.position.z > self.swing.z1 + c.touchdown_depth + 1e-9 {
                        self.state.events |= EVENT_TOUCHDOWN_EARLY;
                    }
                    self.land(k, f, &feet[f]);
                } else {
                    self.state.phase = if searching {
                        Phase::Lower
                    } else {
                        Phase::SingleSupport
                    };
                    held = matches!(self.stage, Stage::Search { .. });
                    self.state.swing = Some(f);
                    self.state.in_contact = [true; 2];
                    self.state.in_contact[f] = false;
                    self.state.ceiling = [self.max_normal_force; 2];
                    self.state.ceiling[f] = 0.0;
                    self.swing_reference();
                }
            }
        }
        if waiting_for_lift {
            // On both feet, the plan's clock stopped: the DCM stays where the plan has it
            // and the CMP goes to it (what holds a DCM still), so the CoM reference goes
            // on towards it without a jump in its velocity. Stopping the CoM instead
            // made the DCM reference jump to the CoM: 3.8 cm for a few ticks at every
            // late lift-off of a forward walk, the momentum task jolted each time.
            let mut s = self.dcm.sample(self.tau);
            s.xi_dot = Vector2::zeros();
            s.cmp = s.xi;
            let [_, v, a] = self.com.advance(&s, self.dcm.omega(), dt);
            self.com_rates = [v, a];
        } else if held {
            // On one foot the DCM cannot be held: its reference goes on diverging from the
            // stance CMP, as the robot's does, and the CoM reference follows it. Stopping
            // the CoM reference instead made the DCM reference jump to it (4–6 cm at
            // 0.2 m/s) at every late touch-down, and the stance foot rolled onto its toe
            // as the law pulled the DCM back.
            let s = self.searching_dcm();
            let [_, v, a] = self.com.advance(&s, self.dcm.omega(), dt);
            self.com_rates = [v, a];
        } else if self.stage == Stage::Standing {
            // The standing reference, moved by the walks so far: it may move itself (the
            // seed's sway), which a reference at rest where the last walk ended would
            // cancel.
            self.tau += dt;
            self.com.position = self.home + self.standing_offset;
            self.com_rates = [Vector2::zeros(); 2];
        } else {
            self.tau += dt;
            let s = self.dcm.sample(self.tau);
            let [_, v, a] = self.com.advance(&s, self.dcm.omega(), dt);
            self.com_rates = [v, a];
        }
        let [z, vz, az] = self.height_offset(t);
        let x = self.com.position - com_home.xy();
        let (v, a) = (self.com_rates[0], self.com_rates[1]);
        self.state.com_offset = [
            Vector3::new(x.x, x.y, z),
            Vector3::new(v.x, v.y, vz),
            Vector3::new(a.x, a.y, az),
        ];
        &self.state
    }

    /// The CoM's height offset at law time `t` and its rates: down by `crouch` while
    /// walking, back to 0 standing, each change a quintic over `crouch_s` from where the
    /// last one had come to.
    fn height_offset(&mut self, t: f64) -> [f64; 3] {
        let target = if self.stage == Stage::Standing {
            0.0
        } else {
            -self.cfg.crouch
        };
        let quintic = |(from, to, since): (f64, f64, f64), d: f64| {
            let tau = if d > 0.0 {
                ((t - since) / d).clamp(0.0, 1.0)
            } else {
                1.0
            };
            let h = to - from;
            [
                from + h * tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau),
                h * 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / d.max(1e-9),
                h * 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (d * d).max(1e-18),
            ]
        };
        let d = self.cfg.crouch_time;
        if target != self.height.1 {
            let now = quintic(self.height, d)[0];
            self.height = (now, target, t);
        }
        quintic(self.height, d)
    }

    /// The ceiling of `foot` as its reload since its touch-down allows, N.
    fn reloaded(&self, foot: usize) -> f64 {
        match self.touchdown {
            Some((t0, f)) if f == foot => {
                let up = ((self.tau - t0) / self.cfg.reload).clamp(0.0, 1.0);
                if up < 1.0 {
                    up * self.weight
                } else {
                    self.max_normal_force
                }
            }
            _ => self.max_normal_force,
        }
    }

    fn lift(&mut self, k: usize, f: usize, foot: &FootObservation) {
        self.waiting_since = None;
        let (_, b) = self.dcm.single_supports()[k];
        let (from, z0) = pose_of(foot);
        let to = self.steps.as_slice()[k].pose;
        self.swing = SwingTrajectory {
            from,
            z0,
            to,
            z1: self.feet_z[f] - self.cfg.touchdown_depth,
            height: self.cfg.swing_height,
            t0: self.tau,
            duration: (b - self.tau).max(0.05),
        };
        self.stage = Stage::Swing { k };
        self.state.phase = Phase::SingleSupport;
        self.lifts += 1;
        self.state.step = self.lifts;
        self.state.events &= !(EVENT_TOUCHDOWN_EARLY | EVENT_TOUCHDOWN_LATE | EVENT_STEP_ADJUSTED);
        self.adjust_since = None;
        self.adjust_offset = Vector2::zeros();
        self.adjust_wanted = Vector2::zeros();
    }

    fn land(&mut self, k: usize, f: usize, foot: &FootObservation) {
        self.loaded_since = None;
        self.flat_since = None;
        let late = matches!(self.stage, Stage::Search { .. });
        let mut s = if late {
            self.searching_dcm()
        } else {
            self.dcm.sample(self.tau)
        };
        // A landing moved by a push: the references go on from the robot as it is, not
        // from the plan it was pushed off.
        let adjusted = self.adjust_since.take().is_some();
        // The DCM's rate is the one the plan's CMP gives it there, not the plan's own
        // rate: kept with the measured DCM, that rate put the new plan's first CMP as far
        // outside the stance sole as the push had moved the DCM (8 cm beyond its outer
        // edge after a 100 N push, and the arms whipped past their velocity limit).
        if let (true, Some((dcm, com))) = (adjusted, self.measured) {
            s.xi = dcm;
            s.xi_dot = (dcm - s.cmp) * self.dcm.omega();
            self.com.position = com;
        }
        let (pose, z) = pose_of(foot);
        self.feet[f] = pose;
        self.feet_z[f] = z;
        self.waiting_since = None;
        self.touchdown = Some((self.tau, f));
        self.state.events |= EVENT_TOUCHDOWN;
        self.state.phase = Phase::Reload;
        self.state.swing = None;
        self.state.in_contact = [true; 2];
        self.state.ceiling = [self.reloaded(0), self.reloaded(1)];
        self.stage = Stage::Transfer { k: k + 1 };
        // A command that waited, or a velocity being followed: plan again from here.
        let waited = self.pending.take();
        let next = waited.or(self.velocity.map(WalkCommand::Velocity));
        if next.is_none() && (late || adjusted) {
            // The DCM reference left the plan while the foot searched (it diverged, as
            // the robot's does), or the robot left it with a push: the same footsteps,
            // the DCM planned again from where it is. Should that fail, the plan under
            // way goes on.
            if adjusted {
                self.follow_adjustment(k, f);
            }
            if self.plan_dcm(k + 1, s.xi, s.xi_dot, true).is_ok() {
                self.steps.drop_front(k + 1);
                self.stage = Stage::Transfer { k: 0 };
            }
        }
        if let Some(cmd) = next {
            let swing = self.steps.as_slice()[k].foot.other();
            // An early touch-down (the swing ends below the floor, so the foot meets it
            // before its planned time) must not shorten the schedule: planned from the
            // DCM where it is, a double support of the nominal length would have to carry
            // it further in less time, and its CMP swings out past the stance foot
            // (measured: 1.6 cm outside the sole, then safe at the next touch-down).
            self.early_by = (self.dcm.single_supports()[k].1 - self.tau).max(0.0);
            // A plan that cannot be made keeps the one under way.
            let report = self.plan(cmd, s.xi, s.xi_dot, Some(swing));
            self.early_by = 0.0;
            if waited.is_some() {
                self.deferred_report = Some(report);
            }
            self.touchdown = Some((self.tau, f));
        }
    }

    /// Back to standing on both feet.
    fn finish(&mut self) {
        self.stage = Stage::Standing;
        self.standing_offset += self.com.position - self.walk_start;
        self.timing = self.cfg.timing;
        self.state.events &= !EVENT_RECOVERY_STEP;
        self.velocity = None;
        self.pending = None;
        self.waiting_since = None;
        self.state.phase = Phase::DoubleSupport;
        self.state.swing = None;
        self.state.in_contact = [true; 2];
        self.state.ceiling = [self.max_normal_force; 2];
    }

    fn swing_reference(&mut self) {
        let s = self.swing.sample(self.tau);
        let mut position = s.position;
        let mut velocity = s.velocity;
        let mut acceleration = s.acceleration;
        if let Stage::Search { .. } = self.stage {
            // Past the swing's end: on down at the search speed, as far as allowed.
            let waited = self.search_time();
            let depth = (waited * self.cfg.search_speed).min(self.cfg.search_depth);
            position.z = self.swing.z1 - depth;
            velocity = Vector3::new(
                0.0,
                0.0,
                if depth < self.cfg.search_depth {
                    -self.cfg.search_speed
                } else {
                    0.0
                },
            );
            acceleration = Vector3::zeros();
        }
        if let Some(since) = self.adjust_since {
            // The landing's shift, brought in by the end of the swing's travel (the foot
            // then comes down on it), or over at least 0.1 s when the push came late: in
            // the 80 ms left of the travel, 2 cm whipped the hip yaw to 23 rad/s. The
            // foot may then touch down before it is all in.
            let travel_end = self.swing.t0 + TRAVEL * self.swing.duration;
            let end = travel_end
                .max(since + 0.1)
                .min(self.swing.t0 + self.swing.duration);
            let (s, ds, dds) = quintic(self.tau - since, (end - since).max(1e-3));
            let o = Vector3::new(self.adjust_offset.x, self.adjust_offset.y, 0.0);
            position += o * s;
            velocity += o * ds;
            acceleration += o * dds;
        }
        self.state.swing_ref = SwingReference {
            position,
            velocity,
            acceleration,
            rotation: yaw_rotation(s.yaw),
            angular_velocity: Vector3::new(0.0, 0.0, s.yaw_rate),
            angular_acceleration: Vector3::new(0.0, 0.0, s.yaw_acceleration),
        };
    }

    /// The step adjustment while walking: the DCM's error from its reference, less what
    /// the stance sole can absorb (its CMP moved from the plan's up to `cmp_margin` inside
    /// its edges holds an error that small), grows as `e^{ω t}` until the touch-down of
    /// step `k` (foot `f` in the air). Once that would be `adjust_trigger` at the
    /// touch-down, the landing moves by it (within the walk's step limits from the stance
    /// sole, on its side), once: following the estimate for the rest of the swing closed a
    /// loop through the swing leg's reaction on the stance foot, whose slip then ran the
    /// DCM estimate away (0.14 to 0.61 m/s of CoM velocity in 10 ms, the truth 0.19).
    fn adjust_landing(&mut self, k: usize, f: usize) {
        let (Some(rc), Some((dcm, _))) = (self.cfg.recovery, self.measured) else {
            return;
        };
        if rc.adjust_trigger <= 0.0 || self.adjust_since.is_some() {
            return;
        }
        let (_, b) = self.dcm.single_supports()[k];
        let s = self.dcm.sample(self.tau);
        let st = self.feet[1 - f];
        let e = st.point_in(dcm) - st.point_in(s.xi);
        let r = st.point_in(s.cmp);
        let rect = &self.soles[1 - f];
        let m = rc.cmp_margin;
        let beyond = |e: f64, r: f64, lo: f64, hi: f64| {
            let room = if e > 0.0 { hi - m - r } else { r - (lo + m) }.max(0.0);
            e.signum() * (e.abs() - room).max(0.0)
        };
        let excess = Vector2::new(
            beyond(e.x, r.x, rect.x[0], rect.x[1]),
            beyond(e.y, r.y, rect.y[0], rect.y[1]),
        );
        let shift = excess * (self.dcm.omega() * (b - self.tau).max(0.0)).exp();
        if shift.norm() < rc.adjust_trigger {
            return;
        }
        self.adjust_since = Some(self.tau);
        self.state.events |= EVENT_STEP_ADJUSTED;
        let swing = self.steps.as_slice()[k];
        let planned = st.between(&swing.pose);
        let l = &self.cfg.limits;
        // A recovery step's reach is its own (it may land farther than a walk's steps).
        let (back, ahead, narrow) = if self.recovering() {
            (
                rc.backward.max(l.backward),
                rc.forward.max(l.forward),
                rc.width.min(l.min_width),
            )
        } else {
            (l.backward, l.forward, l.min_width)
        };
        let side = swing.foot.sign();
        let x = (planned.x + shift.x).clamp(-back, ahead);
        let y = side * (side * (planned.y + shift.y)).clamp(narrow, l.max_width);
        let d = Vector2::new(x - planned.x, y - planned.y);
        self.adjust_offset = st.rotate(d);
        self.adjust_wanted = st.rotate(shift);
    }

    /// After a moved landing (step `k`, foot `f`): the footsteps after it move as the DCM
    /// asked the landing to (`adjust_wanted`), so that the DCM, where the push put it
    /// relative to the landed foot, is where the plan has it relative to the next ones.
    /// Planned again over the footsteps where they were, the DCM plan had to carry the
    /// pushed DCM back to them within one double support, and its CMP left the feet (5 cm
    /// beyond the stance sole's edge after a 100 N push). The next footstep stays within
    /// the walk's widths of the landed foot; the ones after keep their places relative to
    /// it.
    fn follow_adjustment(&mut self, k: usize, f: usize) {
        let d = self.adjust_wanted;
        let landed = self.feet[f];
        let l = self.cfg.limits;
        let steps = self.steps.as_mut_slice();
        let Some(next) = steps.get(k + 1).copied() else {
            return;
        };
        let mut moved = Pose2::new(next.pose.x + d.x, next.pose.y + d.y, next.pose.yaw);
        let rel = landed.between(&moved);
        let side = next.foot.sign();
        let y = side * (side * rel.y).clamp(l.min_width, l.max_width);
        moved = landed.compose(&Pose2::new(rel.x, y, rel.yaw));
        let delta = moved.position() - next.pose.position();
        for s in &mut steps[k + 1..] {
            s.pose = Pose2::new(s.pose.x + delta.x, s.pose.y + delta.y, s.pose.yaw);
        }
        self.followed = Some(delta);
    }

    /// Whether the swing foot `f` has touched down at law time `t`: above
    /// `touchdown_force` with its CoP `touchdown_cop_margin` inside its sole, both for
    /// `touchdown_flat_s`; or above the force for `touchdown_flat_timeout_s`.
    fn touchdown_confirmed(&mut self, f: usize, foot: &FootObservation, t: f64) -> bool {
        let c = &self.cfg;
        if foot.normal_force <= c.touchdown_force {
            self.loaded_since = None;
            self.flat_since = None;
            return false;
        }
        if c.touchdown_cop_margin <= 0.0 {
            return true;
        }
        let loaded = *self.loaded_since.get_or_insert(t);
        let flat = self.soles[f].holds_inside(foot.cop, c.touchdown_cop_margin);
        // The times are sums of ticks: 1e-9 s of slack for their rounding.
        if flat {
            let since = *self.flat_since.get_or_insert(t);
            if t - since >= c.touchdown_flat - 1e-9 {
                return true;
            }
        } else {
            self.flat_since = None;
        }
        t - loaded >= c.touchdown_flat_timeout - 1e-9
    }

    /// The DCM reference while a late foot searches: the plan's at the swing's end, on
    /// from there as the single support's dynamics take it, `ξ = r + e^{ω w}(ξ_b − r)`
    /// with `r` that instant's CMP and `w` the time searched (so `ξ` and `ξ̇` are
    /// continuous where the search starts), for at most `search_diverge_s`; then held.
    fn searching_dcm(&self) -> super::DcmSample {
        let s = self.dcm.sample(self.tau);
        // The plan's clock stopped at the tick before the search's first: that tick's
        // step counts too.
        let searched = self.searched() + self.dt;
        let w = searched.min(self.cfg.search_diverge);
        let grow = (self.dcm.omega() * w).exp();
        let xi = s.cmp + (s.xi - s.cmp) * grow;
        if searched > self.cfg.search_diverge {
            // Held where it came to, the CMP on it: the CoM reference goes on to it
            // without a jump in its velocity.
            return super::DcmSample {
                xi,
                xi_dot: Vector2::zeros(),
                cmp: xi,
            };
        }
        super::DcmSample {
            xi,
            xi_dot: s.xi_dot * grow,
            cmp: s.cmp,
        }
    }

    /// How long the search has gone on: the plan's clock is held from the swing's end, so
    /// the law's time counts it.
    fn search_time(&mut self) -> f64 {
        let now = self.last_t.unwrap_or(0.0);
        self.waiting_since.get_or_insert(now);
        self.searched()
    }

    /// How long the search has gone on, 0 before it began.
    fn searched(&self) -> f64 {
        self.waiting_since
            .map_or(0.0, |since| self.last_t.unwrap_or(since) - since)
    }
}
