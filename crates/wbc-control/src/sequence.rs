//! The contact plan: which feet are in contact, which one swings, where the CoM and the
//! swing foot go (docs/control-law.md, "Contacts and the swing foot").
//!
//! A step stands the robot on one foot and back: [`Phase::ShiftCom`] moves the CoM over
//! the stance sole, [`Phase::Unload`] ramps the swing foot's normal-force ceiling to zero
//! in the distribution QP, [`Phase::Lift`] takes the foot out of the contact set and
//! raises it, [`Phase::SingleSupport`] holds, [`Phase::Lower`] brings it down until its
//! F/T sensor confirms the touch-down, [`Phase::Reload`] puts it back in the contact set
//! and ramps its ceiling up, [`Phase::ShiftBack`] returns the CoM, and
//! [`Phase::DoubleSupport`] pauses before the next step.
//!
//! Transitions that wait on the robot rather than the clock, and what happens when the
//! robot does not do what was planned:
//!
//! * **Unload → Lift** only when the measured normal force of the swing foot is below
//!   `unloaded_force`. If it is not by `unload_timeout_s` after the ramp ended, the step
//!   is abandoned ([`EVENT_UNLOAD_TIMEOUT`]): the foot is reloaded, the CoM returns and
//!   the plan goes on with the next step.
//! * **Lower → Reload** only when the measured normal force exceeds `touchdown_force`:
//!   the time of the plan does not count. The planned lowering ends `touchdown_depth`
//!   below the height the foot lifted off from, so that the foot presses into the ground
//!   it left. Touching down while the reference is still above that height (or while
//!   the foot is meant to be in the air: an obstacle) is early ([`EVENT_TOUCHDOWN_EARLY`])
//!   and reloads at once. A foot that has not touched down when the planned lowering is
//!   over keeps descending at `search_speed` down to `search_depth` below where it lifted
//!   off ([`EVENT_TOUCHDOWN_LATE`]), and is held there, balanced on the stance foot, until
//!   the force confirms: the plan never puts a foot that has not touched into the
//!   contact set.
//! * **A foot that unloads on its own** while the robot stands on two feet (double
//!   support, or shifting back; below `release_force`, a push tipping the robot onto the
//!   other foot) is released ([`EVENT_RELEASED`]): out of the contact set, lowered by the
//!   swing task from the pose it is in to where it last carried `touchdown_force`, back in
//!   above `rejoin_force` once within `rejoin_tilt` of flat, reloaded from the force it
//!   measures, then the plan shifts back (a zero move) to double support.
//!
//! [`ContactPlan::update`] allocates nothing.

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use wbc_dynamics::spatial::Placement;

use crate::capture::CaptureMargins;
use crate::config::Support;

/// Where the plan is. The wire codes are [`Phase::code`], in this order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Phase {
    /// Both feet in contact, the CoM at its reference.
    #[default]
    DoubleSupport,
    /// Both feet in contact, the CoM moving over the stance sole.
    ShiftCom,
    /// Both feet in contact, the swing foot's normal-force ceiling ramping to zero.
    Unload,
    /// The stance foot alone in contact; the swing foot rising.
    Lift,
    /// The stance foot alone; the swing foot held in the air.
    SingleSupport,
    /// The stance foot alone; the swing foot descending until its F/T sensor confirms.
    Lower,
    /// Both feet in contact again, the swing foot's ceiling ramping up.
    Reload,
    /// Both feet, the CoM returning to where it was before the step.
    ShiftBack,
}

impl Phase {
    /// Every phase, in code order.
    pub const ALL: [Phase; 8] = [
        Phase::DoubleSupport,
        Phase::ShiftCom,
        Phase::Unload,
        Phase::Lift,
        Phase::SingleSupport,
        Phase::Lower,
        Phase::Reload,
        Phase::ShiftBack,
    ];

    /// The phase's code on the wire (telemetry), 0–7.
    pub fn code(self) -> u32 {
        self as u32
    }

    /// The phase's name in logs, plots and `summary.json` (snake case).
    pub fn name(self) -> &'static str {
        match self {
            Phase::DoubleSupport => "double_support",
            Phase::ShiftCom => "shift_com",
            Phase::Unload => "unload",
            Phase::Lift => "lift",
            Phase::SingleSupport => "single_support",
            Phase::Lower => "lower",
            Phase::Reload => "reload",
            Phase::ShiftBack => "shift_back",
        }
    }

    /// Whether the swing foot is out of the contact set in this phase.
    pub fn swinging(self) -> bool {
        matches!(self, Phase::Lift | Phase::SingleSupport | Phase::Lower)
    }
}

/// [`ContactState::events`]: the swing foot touched down this tick (confirmed by force).
pub const EVENT_TOUCHDOWN: u32 = 1;
/// The touch-down of the current step came before the planned lowering ended.
pub const EVENT_TOUCHDOWN_EARLY: u32 = 2;
/// The planned lowering of the current step ended without a touch-down: the foot is
/// searching for the ground.
pub const EVENT_TOUCHDOWN_LATE: u32 = 4;
/// The current step was abandoned: the swing foot did not unload in time.
pub const EVENT_UNLOAD_TIMEOUT: u32 = 8;
/// A foot left the contact set unplanned: it unloaded below `release_force` while the
/// robot stood on two feet (a push tipping the robot onto the other foot). The swing task
/// lowers it back to where it last carried weight; it rejoins by force.
pub const EVENT_RELEASED: u32 = 16;
/// With [`EVENT_RELEASED`]: the foot was released by the capture point, not by its force.
/// The DCM lay inside the other sole, within `capture_release_margin` of the two feet's
/// support edge. The swing task lifts the foot by `capture_lift_height` and holds it
/// there until the DCM is `capture_rejoin_margin` inside that edge, then lowers it back.
pub const EVENT_CAPTURE_RELEASED: u32 = 32;
/// The step under way is a push-recovery step ([`crate::walking::recovery`]): the DCM left
/// the two feet's support and the walk chose a step to catch it; set from the decision
/// until the robot stands again.
pub const EVENT_RECOVERY_STEP: u32 = 64;
/// The swing foot's landing was moved by the DCM's error while walking (a push in single
/// support: [`crate::walking::recovery`]'s step adjustment); set until the next lift-off.
pub const EVENT_STEP_ADJUSTED: u32 = 128;

/// How long a foot released by the capture point takes to lift and turn flat, s.
pub const CAPTURE_LIFT_S: f64 = 0.2;

/// One step of the plan: stand on `stance` for `hold_s`.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Step {
    /// The foot that stays on the ground.
    pub stance: Support,
    /// Time in single support, with the swing foot at its lift height, s.
    pub hold_s: f64,
}

/// Gains of the swing-foot task, acceleration level.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SwingGains {
    /// Position stiffness, s⁻².
    pub position_stiffness: f64,
    /// Position damping, s⁻¹.
    pub position_damping: f64,
    /// Orientation stiffness, s⁻².
    pub orientation_stiffness: f64,
    /// Orientation damping, s⁻¹.
    pub orientation_damping: f64,
}

impl Default for SwingGains {
    fn default() -> Self {
        // Critically damped, 2 s⁻¹·√K: a 2 mm error decays in ~0.2 s.
        Self {
            position_stiffness: 400.0,
            position_damping: 40.0,
            orientation_stiffness: 400.0,
            orientation_damping: 40.0,
        }
    }
}

/// The contact plan's parameters (`[control.sequence]`).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SequenceConfig {
    /// The steps, in order. Empty (the default): both feet stay in contact.
    pub steps: Vec<Step>,
    /// Time after the law starts before the first step, s (after the blend-in).
    pub start_s: f64,
    /// Duration of the CoM's move over the stance sole, and of its return, s.
    pub shift_s: f64,
    /// Duration of the swing foot's ceiling ramp to zero, s.
    pub unload_s: f64,
    /// Duration of the rise, s.
    pub lift_s: f64,
    /// Duration of the planned lowering, s.
    pub lower_s: f64,
    /// Duration of the ceiling's ramp back to the robot's weight, s.
    pub reload_s: f64,
    /// Double support between two steps, s.
    pub pause_s: f64,
    /// Height of the lift, m.
    pub lift_height: f64,
    /// Where the CoM goes over the stance sole, sole frame (x forward, y to the left of
    /// the left sole and to the right of the right one, i.e. outward positive), m.
    pub com_offset: [f64; 2],
    /// How far short of that target the CoM stops while the swing foot is still loaded,
    /// m: the foot keeps a share of the weight (about `weight × inset / stance width`)
    /// until its ceiling ramps it off, instead of sliding to a few newtons in the shift
    /// where friction and the sole edge hold it only barely. The rest of the move is made
    /// during the lift.
    pub com_inset: f64,
    /// The swing foot counts as unloaded below this measured normal force, N.
    pub unloaded_force: f64,
    /// Longest wait for the swing foot to unload after its ramp, s.
    pub unload_timeout_s: f64,
    /// The touch-down is confirmed above this measured normal force, N.
    pub touchdown_force: f64,
    /// A foot of the contact set whose measured normal force falls below this while the
    /// robot stands on two feet leaves the contact set, N (0: never). The law keeps a
    /// foot it believes fixed at its force floor; one that has lifted or tips on its edge
    /// turns those wrenches into the foot spinning about its ankle. Released, the swing
    /// task holds it flat and lowers it back where it last carried weight.
    pub release_force: f64,
    /// A released foot rejoins the contact set above this measured normal force, N
    /// (between `release_force` and `touchdown_force`): it comes back to the ground it
    /// left while the robot still leans on the other foot, and waiting for
    /// `touchdown_force` there left the robot on one foot until its torso reached a limit.
    pub rejoin_force: f64,
    /// ... and only once its sole is within this angle of its pose when it last carried
    /// weight, rad: a foot still on its edge that bounced past `rejoin_force` (at 500 Hz,
    /// a tick after its release) would be held as if flat, and spun about its ankle.
    pub rejoin_tilt: f64,
    /// While the robot stands on two feet, the light foot is released when the DCM lies
    /// inside the other sole and closer than this to the edge of the two feet's support,
    /// m (0: never). Held at its force floor there, the light foot pulls the CoP the law can
    /// place back towards itself (30 N at 0.14 m of a 324 N robot: 13 mm): a push that
    /// carries the DCM this far out made the momentum rate infeasible, rolled the light
    /// foot on its edge while it stayed in `J_c`, and took the torso past its roll limit.
    pub capture_release_margin: f64,
    /// A foot released by the capture point is held lifted until the DCM is this far
    /// inside the two feet's support edge, m (≥ `capture_release_margin`), then lowered.
    pub capture_rejoin_margin: f64,
    /// How far the swing task lifts a foot released by the capture point, m: off the
    /// ground, so that the law's model (one foot carrying all) is the robot's.
    pub capture_lift_height: f64,
    /// How far below its lift-off height the planned lowering ends, m: the foot must
    /// press into the ground to load its sensor past `touchdown_force`.
    pub touchdown_depth: f64,
    /// How far below its lift-off height a late foot keeps looking for the ground, m.
    pub search_depth: f64,
    /// Speed of that search, m/s.
    pub search_speed: f64,
    pub swing_gains: SwingGains,
}

impl Default for SequenceConfig {
    fn default() -> Self {
        Self {
            steps: Vec::new(),
            start_s: 2.0,
            shift_s: 2.0,
            unload_s: 0.5,
            lift_s: 1.0,
            lower_s: 1.0,
            reload_s: 0.5,
            pause_s: 1.0,
            lift_height: 0.03,
            com_offset: [0.0, 0.0],
            com_inset: 0.02,
            unloaded_force: 10.0,
            unload_timeout_s: 1.0,
            touchdown_force: 30.0,
            release_force: 5.0,
            rejoin_force: 15.0,
            rejoin_tilt: 0.05,
            capture_release_margin: 0.0,
            capture_rejoin_margin: 0.0,
            capture_lift_height: 0.01,
            touchdown_depth: 0.005,
            search_depth: 0.02,
            search_speed: 0.01,
            swing_gains: SwingGains::default(),
        }
    }
}

impl SequenceConfig {
    /// Seconds from the law's start to the end of the last step as planned (touch-downs on
    /// time), 0 without steps.
    pub fn planned_duration(&self) -> f64 {
        if self.steps.is_empty() {
            return 0.0;
        }
        let per_step = 2.0 * self.shift_s + self.unload_s + self.lift_s + self.lower_s + self.reload_s;
        let holds: f64 = self.steps.iter().map(|s| s.hold_s).sum();
        self.start_s
            + per_step * self.steps.len() as f64
            + holds
            + self.pause_s * (self.steps.len() - 1) as f64
    }

    /// The first key whose value cannot be used, and why.
    pub fn check(&self) -> Result<(), (&'static str, &'static str)> {
        let durations = [
            ("start_s", self.start_s),
            ("shift_s", self.shift_s),
            ("unload_s", self.unload_s),
            ("lift_s", self.lift_s),
            ("lower_s", self.lower_s),
            ("reload_s", self.reload_s),
            ("pause_s", self.pause_s),
            ("unload_timeout_s", self.unload_timeout_s),
        ];
        for (key, v) in durations {
            if !(v.is_finite() && v >= 0.0) {
                return Err((key, "must be a finite number of seconds ≥ 0"));
            }
        }
        for (key, v) in [("lift_s", self.lift_s), ("lower_s", self.lower_s)] {
            if v <= 0.0 {
                return Err((key, "must be positive"));
            }
        }
        if self
            .steps
            .iter()
            .any(|s| !(s.hold_s.is_finite() && s.hold_s >= 0.0))
        {
            return Err(("steps", "every hold_s must be a finite number of seconds ≥ 0"));
        }
        let positive = [
            ("lift_height", self.lift_height),
            ("touchdown_force", self.touchdown_force),
            ("search_speed", self.search_speed),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err((key, "must be a positive number"));
            }
        }
        if !(self.touchdown_depth.is_finite() && self.touchdown_depth >= 0.0) {
            return Err(("touchdown_depth", "must be a finite number ≥ 0"));
        }
        if !(self.search_depth.is_finite() && self.search_depth >= self.touchdown_depth) {
            return Err(("search_depth", "must be a finite number ≥ touchdown_depth"));
        }
        if !(self.unloaded_force.is_finite() && self.unloaded_force >= 0.0) {
            return Err(("unloaded_force", "must be a finite number ≥ 0"));
        }
        if self.unloaded_force >= self.touchdown_force {
            return Err(("unloaded_force", "must be below touchdown_force"));
        }
        if !(self.release_force.is_finite() && self.release_force >= 0.0) {
            return Err(("release_force", "must be a finite number ≥ 0"));
        }
        if self.release_force >= self.touchdown_force {
            return Err(("release_force", "must be below touchdown_force"));
        }
        if !(self.rejoin_force > self.release_force && self.rejoin_force <= self.touchdown_force) {
            return Err((
                "rejoin_force",
                "must be above release_force and at most touchdown_force",
            ));
        }
        // A sole tilted by more than about 30° is on its edge, not back on the ground.
        if !(self.rejoin_tilt > 0.0 && self.rejoin_tilt <= 0.5) {
            return Err(("rejoin_tilt", "must be an angle in (0, 0.5] rad"));
        }
        if !(self.capture_release_margin.is_finite() && (0.0..=0.2).contains(&self.capture_release_margin)) {
            return Err(("capture_release_margin", "must be a distance in [0, 0.2] m"));
        }
        if !(self.capture_rejoin_margin.is_finite()
            && self.capture_rejoin_margin >= self.capture_release_margin
            && self.capture_rejoin_margin <= 0.2)
        {
            return Err((
                "capture_rejoin_margin",
                "must be a distance in [capture_release_margin, 0.2] m",
            ));
        }
        if !(self.capture_lift_height.is_finite() && (0.0..=0.1).contains(&self.capture_lift_height)) {
            return Err(("capture_lift_height", "must be a height in [0, 0.1] m"));
        }
        if !self.com_offset.iter().all(|x| x.is_finite()) {
            return Err(("com_offset", "must be finite"));
        }
        if !(self.com_inset.is_finite() && self.com_inset >= 0.0) {
            return Err(("com_inset", "must be a finite distance ≥ 0"));
        }
        let g = &self.swing_gains;
        for (key, v) in [
            ("swing_gains.position_stiffness", g.position_stiffness),
            ("swing_gains.position_damping", g.position_damping),
            ("swing_gains.orientation_stiffness", g.orientation_stiffness),
            ("swing_gains.orientation_damping", g.orientation_damping),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((key, "must be a finite number ≥ 0"));
            }
        }
        Ok(())
    }
}

/// The swing foot's reference: its sole's pose, velocity and acceleration, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingReference {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub acceleration: Vector3<f64>,
    /// The sole's orientation: constant in the one-foot plan (as it lifted off, flat on
    /// the ground); turning with a walk's step.
    pub rotation: Matrix3<f64>,
    /// Its angular velocity and acceleration, world axes (zero but in a walk's turning
    /// step).
    pub angular_velocity: Vector3<f64>,
    pub angular_acceleration: Vector3<f64>,
}

impl Default for SwingReference {
    fn default() -> Self {
        Self {
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
            rotation: Matrix3::identity(),
            angular_velocity: Vector3::zeros(),
            angular_acceleration: Vector3::zeros(),
        }
    }
}

/// What the plan decided for this tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactState {
    pub phase: Phase,
    /// The step under way, from 1; 0 before the first step.
    pub step: u32,
    /// The feet in the law's contact set (their rows in `J_c`), left then right.
    pub in_contact: [bool; 2],
    /// The foot the swing task moves, if any (0 left, 1 right).
    pub swing: Option<usize>,
    /// The swing foot's reference while it swings.
    pub swing_ref: SwingReference,
    /// Normal-force ceiling of each foot for the distribution, N.
    pub ceiling: [f64; 2],
    /// Offset the plan adds to the CoM reference: position, velocity, acceleration.
    pub com_offset: [Vector3<f64>; 3],
    /// `EVENT_*` bits: this tick's touch-down, and what went unplanned in this step.
    pub events: u32,
}

/// What the plan reads each tick.
#[derive(Debug, Clone, Copy)]
pub struct FootObservation {
    /// The sole's placement in the world (estimate).
    pub sole: Placement,
    /// The measured normal force on the sole, N (along the sole's z).
    pub normal_force: f64,
    /// The measured centre of pressure in the sole frame (x forward, y left), m; the sole
    /// origin when the foot carries nothing.
    pub cop: [f64; 2],
}

/// The plan's state between ticks.
#[derive(Debug, Clone)]
pub struct ContactPlan {
    cfg: SequenceConfig,
    max_normal_force: f64,
    weight: f64,
    state: ContactState,
    /// When the current phase started, s since the law started.
    phase_t0: f64,
    /// Index of the next step to begin.
    next_step: usize,
    /// Index of the step under way.
    step: usize,
    /// CoM offset at the start of the current CoM motion, its target, and the step's
    /// final target (over the stance sole).
    com_from: Vector3<f64>,
    com_to: Vector3<f64>,
    com_final: Vector3<f64>,
    /// The swing foot's normal-force ceiling when its unloading started, N.
    unload_from: f64,
    /// The swing sole's placement when it lifted off.
    lift_off: Placement,
    /// The swing reference's height above `lift_off` when the lowering started, m.
    lower_from: f64,
    /// A released foot's sole when it was released.
    release_from: Placement,
    /// How long the lowering's quintic lasts, s: `lower_s` after a planned hold; for a
    /// released foot the same speed over its shorter way down.
    lower_duration: f64,
    /// The CoM reference the offset adds to, this tick.
    home: Vector3<f64>,
    /// Each sole's placement the last tick it carried at least `touchdown_force`: where a
    /// released foot goes back to; `None` until it has (such a foot is never released).
    loaded_sole: [Option<Placement>; 2],
    /// The swing foot's normal-force ceiling when its reload starts, N: 0 after a planned
    /// step (the ramp starts from nothing), the measured force after a released foot
    /// touched down (the robot is falling onto it: a ceiling below its force would pull
    /// it off again).
    reload_from: f64,
    /// The capture margins of the last tick ([`ContactPlan::set_capture_margins`]).
    capture: CaptureMargins,
    /// A foot released by the capture point: its sole then, and the law time.
    capture_from: Placement,
    capture_t: f64,
}

impl ContactPlan {
    /// `max_normal_force`: each foot's ceiling outside transitions, N; `weight`: the
    /// robot's, N (the reload ramps the ceiling up to it).
    pub fn new(cfg: &SequenceConfig, max_normal_force: f64, weight: f64) -> Self {
        let mut plan = Self {
            cfg: cfg.clone(),
            max_normal_force,
            weight,
            state: ContactState::default(),
            phase_t0: 0.0,
            next_step: 0,
            step: 0,
            com_from: Vector3::zeros(),
            com_to: Vector3::zeros(),
            com_final: Vector3::zeros(),
            unload_from: 0.0,
            lift_off: Placement::IDENTITY,
            lower_from: 0.0,
            lower_duration: 0.0,
            release_from: Placement::IDENTITY,
            home: Vector3::zeros(),
            loaded_sole: [None; 2],
            reload_from: 0.0,
            capture: CaptureMargins::default(),
            capture_from: Placement::IDENTITY,
            capture_t: 0.0,
        };
        plan.reset();
        plan
    }

    pub fn config(&self) -> &SequenceConfig {
        &self.cfg
    }

    pub fn state(&self) -> &ContactState {
        &self.state
    }

    /// Back to the start: double support, no step done.
    pub fn reset(&mut self) {
        self.state = ContactState {
            in_contact: [true; 2],
            ceiling: [self.max_normal_force; 2],
            ..ContactState::default()
        };
        self.phase_t0 = 0.0;
        self.next_step = 0;
        self.step = 0;
        self.com_from = Vector3::zeros();
        self.com_to = Vector3::zeros();
        self.loaded_sole = [None; 2];
    }

    /// Whether every step is done and the plan stays in double support.
    pub fn finished(&self) -> bool {
        self.next_step >= self.cfg.steps.len() && self.state.phase == Phase::DoubleSupport
    }

    /// The DCM's margins over the soles ([`crate::capture`]) the next [`ContactPlan::update`]
    /// decides a capture release by (the controller passes the last tick's).
    pub fn set_capture_margins(&mut self, margins: CaptureMargins) {
        self.capture = margins;
    }

    /// One tick at `t` (s since the law started) with what the feet tell; `com_home` is
    /// the CoM reference without the plan's offset (the offset of a step is computed
    /// against it when the step begins).
    pub fn update(&mut self, t: f64, feet: &[FootObservation; 2], com_home: &Vector3<f64>) -> &ContactState {
        self.home = *com_home;
        self.state.events &= !EVENT_TOUCHDOWN;
        for foot in 0..2 {
            if self.state.in_contact[foot] && feet[foot].normal_force >= self.cfg.touchdown_force {
                self.loaded_sole[foot] = Some(feet[foot].sole);
            }
        }
        // Transitions first (a chain of them in one tick is possible: a zero duration),
        // then the references of the phase we are in.
        for _ in 0..Phase::ALL.len() {
            if !self.transition(t, feet) {
                break;
            }
        }
        self.references(t, feet);
        &self.state
    }

    fn enter(&mut self, phase: Phase, t: f64) {
        self.state.phase = phase;
        self.phase_t0 = t;
    }

    fn stance(&self) -> usize {
        self.cfg.steps[self.step].stance.index()
    }

    /// Whether the swing foot's touch-down is confirmed: above `touchdown_force` for a
    /// planned foot; for a released one above `rejoin_force` and back within `rejoin_tilt`
    /// of its loaded pose.
    fn touched_down(&self, foot: &FootObservation) -> bool {
        if self.state.events & EVENT_RELEASED == 0 {
            return foot.normal_force > self.cfg.touchdown_force;
        }
        let tilt = rotation_between(&foot.sole.rotation, &self.lift_off.rotation).angle();
        foot.normal_force > self.cfg.rejoin_force && tilt <= self.cfg.rejoin_tilt
    }

    /// The one foot whose measured force is below `release_force` (not both: a robot
    /// lifting off both feet is not caught by a swing task), and the pose it last carried
    /// weight in (a foot that never carried `touchdown_force` has no ground to go back
    /// to, and is not released).
    fn unloaded_foot(&self, feet: &[FootObservation; 2]) -> Option<(usize, Placement)> {
        let low = feet.map(|f| f.normal_force < self.cfg.release_force);
        let foot = match low {
            [true, false] => 0,
            [false, true] => 1,
            _ => return None,
        };
        self.loaded_sole[foot].map(|sole| (foot, sole))
    }

    /// The light foot, and the pose it last carried weight in, when the DCM lies inside the
    /// other sole within `capture_release_margin` of the two feet's support edge.
    fn captured_foot(&self) -> Option<(usize, Placement)> {
        let m = &self.capture;
        if self.cfg.capture_release_margin <= 0.0 || m.two_feet >= self.cfg.capture_release_margin {
            return None;
        }
        let heavy = match (m.left >= 0.0, m.right >= 0.0) {
            (true, false) => 0,
            (false, true) => 1,
            _ => return None,
        };
        let foot = 1 - heavy;
        self.loaded_sole[foot].map(|sole| (foot, sole))
    }

    /// Whether a foot released by the capture point is still held up: the DCM not yet
    /// `capture_rejoin_margin` inside the two feet's support edge.
    fn capture_hold(&self) -> bool {
        self.state.events & EVENT_CAPTURE_RELEASED != 0
            && self.state.phase == Phase::Lower
            && self.capture.two_feet < self.cfg.capture_rejoin_margin
    }

    /// Where a foot released by the capture point is held at law time `t`: lifted by
    /// `capture_lift_height` from its pose at the release, and turned back to its pose
    /// when it last carried weight, along a quintic over [`CAPTURE_LIFT_S`].
    fn capture_held_pose(&self, t: f64) -> Placement {
        let (s, _, _) = quintic(t - self.capture_t, CAPTURE_LIFT_S);
        let from = &self.capture_from;
        let turn = rotation_between(&from.rotation, &self.lift_off.rotation).scaled_axis();
        Placement::new(
            *Rotation3::from_scaled_axis(turn * s).matrix() * from.rotation,
            from.translation + Vector3::z() * (self.cfg.capture_lift_height * s),
        )
    }

    /// A released foot's lowering, from `from` to where it last carried weight: the
    /// planned lowering's pace over this shorter way, its height against the lift's, its
    /// tilt against one radian.
    fn lower_released_from(&mut self, from: Placement) {
        let c = &self.cfg;
        self.release_from = from;
        self.lower_from = (from.translation.z - self.lift_off.translation.z).max(0.0);
        let height = (self.lower_from + c.touchdown_depth) / (c.lift_height + c.touchdown_depth);
        let tilt = rotation_between(&from.rotation, &self.lift_off.rotation).angle();
        self.lower_duration = c.lower_s * height.max(tilt).min(1.0);
    }

    /// Takes at most one transition; true if it did.
    fn transition(&mut self, t: f64, feet: &[FootObservation; 2]) -> bool {
        let c = &self.cfg;
        let tau = t - self.phase_t0;
        let phase = self.state.phase;
        let swing = self.state.swing.unwrap_or(0);
        let swing_force = feet[swing].normal_force;
        if matches!(phase, Phase::DoubleSupport | Phase::ShiftBack) && self.state.in_contact == [true; 2] {
            let capture = self.captured_foot();
            if let Some((foot, loaded)) = self.unloaded_foot(feet).or(capture) {
                // Which of the two releases this is (a bit left from an earlier release
                // of the same stand must not hold a foot that unloaded by force).
                self.state.events &= !EVENT_CAPTURE_RELEASED;
                if capture.is_some_and(|(f, _)| f == foot) {
                    self.state.events |= EVENT_CAPTURE_RELEASED;
                    self.capture_from = feet[foot].sole;
                    self.capture_t = t;
                }
                // Lowered from where it is to where it last carried weight (the planned
                // lowering's quintic and search), then reloaded like a planned foot.
                self.state.swing = Some(foot);
                self.state.in_contact[foot] = false;
                self.state.events |= EVENT_RELEASED;
                self.lift_off = loaded;
                self.lower_released_from(feet[foot].sole);
                self.enter(Phase::Lower, t);
                return true;
            }
        }
        match phase {
            Phase::DoubleSupport => {
                let wait = if self.next_step == 0 { c.start_s } else { c.pause_s };
                if self.next_step < c.steps.len() && tau >= wait {
                    self.step = self.next_step;
                    self.next_step += 1;
                    let stance = self.stance();
                    self.state.step = self.next_step as u32;
                    self.state.swing = Some(1 - stance);
                    self.state.events = 0;
                    // Over the stance sole, at the CoM's height: the target offset is the
                    // horizontal distance from the reference to the point.
                    let sole = &feet[stance].sole;
                    let side = if stance == 0 { 1.0 } else { -1.0 };
                    let local = Vector3::new(c.com_offset[0], side * c.com_offset[1], 0.0);
                    let target = sole.translation + sole.rotation * local;
                    self.com_from = self.state.com_offset[0];
                    // The target offset puts reference + offset over the target, at the
                    // reference's height.
                    let d = target - self.home;
                    self.com_final = Vector3::new(d.x, d.y, 0.0);
                    let way = self.com_final - self.com_from;
                    let inset = c.com_inset.min(way.norm());
                    self.com_to = self.com_final - way.normalize() * inset;
                    if !self.com_to.iter().all(|x| x.is_finite()) {
                        self.com_to = self.com_final;
                    }
                    self.enter(Phase::ShiftCom, t);
                    return true;
                }
                false
            }
            Phase::ShiftCom if tau >= c.shift_s => {
                self.state.com_offset[0] = self.com_to;
                self.unload_from = self.state.ceiling[swing].min(swing_force.max(c.unloaded_force));
                self.enter(Phase::Unload, t);
                true
            }
            Phase::Unload if tau >= c.unload_s => {
                if swing_force < c.unloaded_force {
                    self.lift_off = feet[swing].sole;
                    self.state.in_contact[swing] = false;
                    self.com_from = self.state.com_offset[0];
                    self.com_to = self.com_final;
                    self.enter(Phase::Lift, t);
                    true
                } else if tau >= c.unload_s + c.unload_timeout_s {
                    self.state.events |= EVENT_UNLOAD_TIMEOUT;
                    self.enter(Phase::Reload, t);
                    true
                } else {
                    false
                }
            }
            Phase::Lower if self.capture_hold() => {
                // Held up; the lowering starts from the held pose once the DCM is back.
                self.phase_t0 = t;
                self.lower_released_from(self.capture_held_pose(t));
                false
            }
            Phase::Lift | Phase::SingleSupport | Phase::Lower if self.touched_down(&feet[swing]) => {
                // Touched: early while the reference is still above the height the foot
                // left (something is in the way), late once the planned lowering is over
                // (the flag was set then), on time in between.
                let above = self.state.swing_ref.position.z > self.lift_off.translation.z;
                let released = self.state.events & EVENT_RELEASED != 0;
                if !released && (phase != Phase::Lower || above) {
                    self.state.events |= EVENT_TOUCHDOWN_EARLY;
                }
                self.state.events |= EVENT_TOUCHDOWN;
                self.state.in_contact[swing] = true;
                self.reload_from = if released { swing_force } else { 0.0 };
                self.enter(Phase::Reload, t);
                true
            }
            Phase::Lift if tau >= c.lift_s => {
                self.state.com_offset[0] = self.com_to;
                self.enter(Phase::SingleSupport, t);
                true
            }
            Phase::SingleSupport if tau >= c.steps[self.step].hold_s => {
                self.lower_from = self.state.swing_ref.position.z - self.lift_off.translation.z;
                self.lower_duration = c.lower_s;
                self.enter(Phase::Lower, t);
                true
            }
            Phase::Reload if tau >= c.reload_s => {
                self.com_from = self.state.com_offset[0];
                self.com_to = Vector3::zeros();
                self.enter(Phase::ShiftBack, t);
                true
            }
            Phase::ShiftBack if tau >= c.shift_s => {
                self.state.com_offset[0] = self.com_to;
                self.state.swing = None;
                self.enter(Phase::DoubleSupport, t);
                true
            }
            _ => false,
        }
    }

    fn references(&mut self, t: f64, feet: &[FootObservation; 2]) {
        let c = &self.cfg;
        let tau = t - self.phase_t0;
        let st = &mut self.state;
        let swing = st.swing.unwrap_or(0);
        // CoM offset: a quintic between the ends of a move, constant otherwise.
        match st.phase {
            Phase::ShiftCom | Phase::ShiftBack | Phase::Lift => {
                let duration = if st.phase == Phase::Lift {
                    c.lift_s
                } else {
                    c.shift_s
                };
                let (s, ds, dds) = quintic(tau, duration);
                let d = self.com_to - self.com_from;
                st.com_offset = [self.com_from + d * s, d * ds, d * dds];
            }
            _ => st.com_offset = [st.com_offset[0], Vector3::zeros(), Vector3::zeros()],
        }
        // Ceilings: the swing foot's ramps; the other's never changes.
        st.ceiling = [self.max_normal_force; 2];
        match st.phase {
            Phase::Unload => {
                let (s, _, _) = quintic(tau, c.unload_s);
                st.ceiling[swing] = self.unload_from * (1.0 - s);
            }
            Phase::Lift | Phase::SingleSupport | Phase::Lower => st.ceiling[swing] = 0.0,
            Phase::Reload => {
                let (s, _, _) = quintic(tau, c.reload_s);
                st.ceiling[swing] = if tau >= c.reload_s {
                    self.max_normal_force
                } else {
                    self.reload_from + (self.weight - self.reload_from).max(0.0) * s
                };
            }
            _ => {}
        }
        // Swing foot: up by a quintic, held, down by a quintic, then a slow search.
        let base = &self.lift_off;
        let (z, dz, ddz) = match st.phase {
            Phase::Lift => {
                let (s, ds, dds) = quintic(tau, c.lift_s);
                (c.lift_height * s, c.lift_height * ds, c.lift_height * dds)
            }
            Phase::SingleSupport => (c.lift_height, 0.0, 0.0),
            Phase::Lower if tau < self.lower_duration => {
                // From the hold height to touchdown_depth below the lift-off height.
                let (s, ds, dds) = quintic(tau, self.lower_duration);
                let h = self.lower_from + c.touchdown_depth;
                (self.lower_from - h * s, -h * ds, -h * dds)
            }
            Phase::Lower => {
                st.events |= EVENT_TOUCHDOWN_LATE;
                let depth = c.touchdown_depth + c.search_speed * (tau - self.lower_duration);
                if depth < c.search_depth {
                    (-depth, -c.search_speed, 0.0)
                } else {
                    (-c.search_depth, 0.0, 0.0)
                }
            }
            _ => (0.0, 0.0, 0.0),
        };
        let released = st.events & EVENT_RELEASED != 0;
        let holding = self.capture_hold();
        let st = &mut self.state;
        if holding {
            // A foot released by the capture point, lifted and held: the transition put
            // this tick's held pose in `release_from` (velocity and acceleration of the
            // quintic omitted: 1 cm over 0.2 s, the PD follows).
            st.swing_ref = SwingReference {
                position: self.release_from.translation,
                rotation: self.release_from.rotation,
                ..SwingReference::default()
            };
        } else if st.phase == Phase::Lower && released && tau < self.lower_duration {
            // From the pose it was released in (lifted, perhaps tipped on an edge) to the
            // lowering's end over where it last carried weight, position and orientation
            // together: a reference that jumped to the flat pose would snap the light foot
            // round its ankle.
            let (s, ds, dds) = quintic(tau, self.lower_duration);
            let from = &self.release_from;
            let to = base.translation - Vector3::z() * c.touchdown_depth;
            let d = to - from.translation;
            let turn = rotation_between(&from.rotation, &base.rotation).scaled_axis();
            st.swing_ref = SwingReference {
                position: from.translation + d * s,
                velocity: d * ds,
                acceleration: d * dds,
                rotation: *Rotation3::from_scaled_axis(turn * s).matrix() * from.rotation,
                ..SwingReference::default()
            };
        } else if st.phase.swinging() {
            let up = Vector3::z();
            st.swing_ref = SwingReference {
                position: base.translation + up * z,
                velocity: up * dz,
                acceleration: up * ddz,
                rotation: base.rotation,
                ..SwingReference::default()
            };
        } else {
            st.swing_ref = SwingReference {
                position: feet[swing].sole.translation,
                rotation: feet[swing].sole.rotation,
                ..SwingReference::default()
            };
        }
    }
}

/// The rotation from `from` to `to`, world axes: `to fromᵀ`.
fn rotation_between(from: &Matrix3<f64>, to: &Matrix3<f64>) -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(to * from.transpose())
}

/// The swing task's desired sole acceleration (linear, angular; world axes):
/// PD on the pose error plus the reference's acceleration. `velocity` is the sole's
/// (linear velocity of its origin, angular velocity), world axes.
pub fn swing_acceleration(
    gains: &SwingGains,
    reference: &SwingReference,
    sole: &Placement,
    velocity: &nalgebra::Vector6<f64>,
) -> nalgebra::Vector6<f64> {
    let v = velocity.fixed_rows::<3>(0);
    let w = velocity.fixed_rows::<3>(3);
    let lin = reference.acceleration
        + gains.position_stiffness * (reference.position - sole.translation)
        + gains.position_damping * (reference.velocity - v);
    // The rotation error as a world-axes rotation vector: R_ref Rᵀ = exp([e]).
    let err = rotation_between(&sole.rotation, &reference.rotation).scaled_axis();
    let ang = reference.angular_acceleration
        + gains.orientation_stiffness * err
        + gains.orientation_damping * (reference.angular_velocity - w);
    let mut out = nalgebra::Vector6::zeros();
    out.fixed_rows_mut::<3>(0).copy_from(&lin);
    out.fixed_rows_mut::<3>(3).copy_from(&ang);
    out
}

/// The quintic `s(τ/T) = 10σ³ − 15σ⁴ + 6σ⁵` and its first two time derivatives; `s = 1`
/// past the end (and for `T = 0`).
pub fn quintic(tau: f64, duration: f64) -> (f64, f64, f64) {
    if duration <= 0.0 || tau >= duration {
        return (1.0, 0.0, 0.0);
    }
    if tau <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    let s = tau / duration;
    (
        s * s * s * (10.0 - 15.0 * s + 6.0 * s * s),
        30.0 * s * s * (1.0 - s) * (1.0 - s) / duration,
        60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (duration * duration),
    )
}
