//! Parameters of the control law, with their units. Deserialised from the `[control]`
//! part of `config/controller.toml`; every field's default is the shipped value (docs/control-law.md, Gains).

use serde::{Deserialize, Serialize};
use wbc_config::{non_negative, positive, sole_interval, KeyError, Range, Table};

/// Gains of the momentum, CoM and posture tasks.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Gains {
    /// CoM stiffness `K_p^com`, N/m, per world axis (the stiffness per unit mass is this / m).
    pub com_stiffness: [f64; 3],
    /// Linear momentum damping `K_d^h` (linear rows), s⁻¹.
    pub linear_momentum_damping: [f64; 3],
    /// Angular momentum damping `K_d^h` (angular rows), s⁻¹.
    pub angular_momentum_damping: [f64; 3],
    /// Integral gain on the angular momentum `K_i^ang`, s⁻²: restores the orientation the
    /// angular momentum integrates to (without it three closed-loop poles sit at zero).
    pub angular_momentum_integral: [f64; 3],
    /// `K_R`, N·m/rad per world axis: the base's orientation error from its reference (the
    /// take-over orientation, turned with the feet's mean yaw) fed into the angular rows
    /// of `Ḣ*`, `−K_R e_R`. The ground then turns the whole body back when the swing leg's
    /// momentum has turned the trunk the other way. 0 (the default): off.
    pub base_orientation_stiffness: [f64; 3],
    /// Posture stiffness `K_p^q`, s⁻² (acceleration level: the same for every joint).
    pub posture_stiffness: f64,
    /// Posture damping `K_d^q`, s⁻¹.
    pub posture_damping: f64,
    /// Weight of each named joint's posture error in the posture task (1 for joints not
    /// named): the task realises `s̈*` in the least squares of `Σ wᵢ (s̈ᵢ − s̈ᵢ*)²` inside the
    /// null space of the tasks above. When the CoM must move far (over one foot), the
    /// unweighted least squares leans the light torso, whose roll moves the CoM most per
    /// radian; weighting the torso makes the legs carry the move.
    pub posture_weights: std::collections::BTreeMap<String, f64>,
    /// `[K_p^q, K_d^q]` (s⁻², s⁻¹) of each named joint, in place of `posture_stiffness`
    /// and `posture_damping` for that joint: a posture stiff in the sagittal joints
    /// (hip, knee and ankle pitch, torso pitch) and soft in the others, say.
    pub posture_joint_gains: std::collections::BTreeMap<String, [f64; 2]>,
}

impl Default for Gains {
    fn default() -> Self {
        Self {
            com_stiffness: [400.0; 3],
            linear_momentum_damping: [6.0; 3],
            angular_momentum_damping: [4.0; 3],
            angular_momentum_integral: [4.0; 3],
            base_orientation_stiffness: [0.0; 3],
            posture_stiffness: 50.0,
            posture_damping: 14.0,
            posture_weights: Default::default(),
            posture_joint_gains: Default::default(),
        }
    }
}

/// Which solver shares `Ḣ*` between the feet.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum DistributionSolver {
    /// The contact-wrench-cone QP ([`crate::distribution`]).
    #[default]
    Qp,
    /// The seed's weighted minimum norm without any contact constraint, kept as the
    /// baseline of the benchmarks: a wrench outside the support rectangle or below the
    /// floor is a fault at once.
    Pseudoinverse,
}

/// How the desired wrenches are shared between the feet.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Distribution {
    pub solver: DistributionSolver,
    /// Weight `w` of the sole moments relative to the forces in the norm the distribution
    /// minimises, `W = diag(1, 1, 1, w, w, w)` per foot (moments cost `w` times more than
    /// forces). Large values keep each centre of pressure near the middle of its sole.
    pub moment_weight: f64,
    /// Floor of each foot's normal force, N: a row of the QP (the foot stays loaded).
    /// [`crate::Controller::set_normal_force_bounds`] changes it per foot.
    pub min_normal_force: f64,
    /// Ceiling of each foot's normal force, N (changed per foot likewise; 0 makes the
    /// foot's wrench zero, to unload it before it lifts). The floor in force is the
    /// smaller of the two.
    pub max_normal_force: f64,
    /// Support rectangle of the left sole around its frame origin, m: x forward (heel to
    /// toe), y left (inner to outer edge); the right sole's mirrors it (y negated). The
    /// centre of pressure stays inside it (rows of the contact wrench cone): it must lie
    /// inside the real sole, with a margin, or a foot asked for a CoP beyond its edge
    /// rolls onto that edge. The default is the shipped model's sole (its foot collision
    /// box, x −0.0535…0.1065, y −0.031…0.041) shrunk by 5 mm on every side.
    pub sole_x: [f64; 2],
    pub sole_y: [f64; 2],
    /// Friction coefficient μ of the sole on the ground (the plant's is 0.5).
    pub friction: f64,
    /// Fraction of μ kept as a margin: the cone enforced is the pyramid of coefficient
    /// `(1 − margin) μ / √2`, inscribed in the circular cone of the shrunk μ (the
    /// pyramid of μ itself would circumscribe the plant's cone).
    pub friction_margin: f64,
    /// Weight of the angular rows against the linear ones (N² per (N·m)²) in the norm
    /// of `Ḣ − Ḣ*` that the distribution minimises when `Ḣ*` is infeasible: small, so that
    /// the CoM is served before the angular momentum.
    pub residual_angular_weight: f64,
    /// Longest run of ticks with an infeasible `Ḣ*` (the feet realise only the closest
    /// momentum rate), s: a push is over within a few tenths of a second, a reference the
    /// feet cannot realise is not, and the tick then is a fault.
    pub max_saturation_s: f64,
}

impl Default for Distribution {
    fn default() -> Self {
        Self {
            solver: DistributionSolver::Qp,
            moment_weight: 2500.0,
            min_normal_force: 30.0,
            max_normal_force: 1000.0,
            sole_x: [-0.0485, 0.1015],
            sole_y: [-0.026, 0.036],
            friction: 0.5,
            friction_margin: 0.1,
            residual_angular_weight: 0.001,
            max_saturation_s: 0.5,
        }
    }
}

impl Distribution {
    /// The support rectangle of `foot` (0 left, 1 right: the left's mirrored in y).
    pub fn support_rectangle(&self, foot: usize) -> crate::cwc::SupportRectangle {
        let y = self.sole_y;
        crate::cwc::SupportRectangle {
            x: self.sole_x,
            y: if foot == 0 { y } else { [-y[1], -y[0]] },
        }
    }

    /// The μ of the pyramid the QP enforces.
    pub fn pyramid_friction(&self) -> f64 {
        (1.0 - self.friction_margin) * self.friction / std::f64::consts::SQRT_2
    }
}

/// Regularisation of the pseudoinverses.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Regularisation {
    /// Damping of `Λ† = Λᵀ(ΛΛᵀ + ε tr(ΛΛᵀ)/c · I)⁻¹`, relative to the mean eigenvalue.
    /// 0 (the default) is the exact pseudoinverse: `Λ` has full row rank whenever both feet
    /// are down and no leg is stretched to a singularity, and the force task must be met
    /// exactly (on the iCub standing, cond(Λ) ≈ 670, so even 1e-12 shifts `f` by 1e-7).
    pub force_task: f64,
    /// Rank tolerance of `ΛΛᵀ`: its Cholesky pivots `dᵢ` must satisfy
    /// `min dᵢ ≥ tol · max dᵢ`, otherwise the tick is a fault (a leg is singular).
    pub force_task_rank_tolerance: f64,
    /// Damping of the posture task's constraint Gram matrix `CCᵀ` (`C = Λ(SᵀM⁻¹S)⁻¹`, see
    /// the crate documentation), relative likewise. `CCᵀ` is well conditioned (cond(C) ≈ 40
    /// on the standing iCub), so 0 is the default: the posture torques then leave the
    /// contact wrenches exactly alone; a positive value trades that for robustness.
    pub posture_task: f64,
}

impl Default for Regularisation {
    fn default() -> Self {
        Self {
            force_task: 0.0,
            force_task_rank_tolerance: 1e-12,
            posture_task: 0.0,
        }
    }
}

/// The CoM reference.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq, Default)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "snake_case")]
pub enum ComReference {
    /// Hold the CoM where it was at start.
    #[default]
    Hold,
    /// `x_d(t) = x₀ + A r(t) sin(2π f t) e`, with the amplitude ramped in by a quintic
    /// `r(t)` over `ramp_s` so that the reference starts with zero velocity and acceleration.
    Sinusoid {
        /// Amplitude, m.
        amplitude: f64,
        /// Frequency, Hz.
        frequency: f64,
        /// World axis, unit vector (the seed's experiment: `[0, 1, 0]`, left–right).
        axis: [f64; 3],
        /// Ramp-in duration, s.
        #[serde(default = "default_ramp")]
        ramp_s: f64,
        /// Delay before the motion starts, s.
        #[serde(default)]
        start_s: f64,
    },
}

fn default_ramp() -> f64 {
    1.5
}

/// Which sole the world frame is put at when the law starts (and the odometry's first
/// anchor).
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Support {
    #[default]
    Left,
    Right,
}

impl Support {
    /// The other foot.
    pub fn other(self) -> Support {
        match self {
            Support::Left => Support::Right,
            Support::Right => Support::Left,
        }
    }

    /// The foot's index in the left-then-right arrays of the law (soles, F/T sensors,
    /// contact flags): 0 left, 1 right.
    pub fn index(self) -> usize {
        match self {
            Support::Left => 0,
            Support::Right => 1,
        }
    }

    /// +1 for the left foot, −1 for the right: the side of the robot's y axis it is on.
    pub fn sign(self) -> f64 {
        match self {
            Support::Left => 1.0,
            Support::Right => -1.0,
        }
    }
}

/// Everything the law needs besides the model.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    pub left_sole: String,
    pub right_sole: String,
    /// Why the soles are not checked to be feet, if they must not be (a robot whose URDF
    /// is not straight with every joint at 0, a sole on a tool): non-empty skips
    /// `wbc_dynamics::check_sole_frame` and is logged as a warning. Empty (the default):
    /// each sole must be on the last link of a leg, near the robot's lowest point.
    pub sole_frame_reason: String,
    /// Fixed joints carrying the foot F/T sensors (their frames are the sensor frames).
    pub left_foot_ft: String,
    pub right_foot_ft: String,
    pub support: Support,
    pub gains: Gains,
    pub distribution: Distribution,
    pub regularisation: Regularisation,
    pub com_reference: ComReference,
    /// Torque limits, N·m, by joint name; joints not named use the model's effort limit.
    pub torque_limits: std::collections::BTreeMap<String, f64>,
    /// Limit applied to every joint whose model effort limit is a placeholder (≥ 1000 N·m,
    /// as the iCub URDFs have for the torso and arms) and that `torque_limits` does not name.
    pub default_torque_limit: f64,
    /// Torque rate limit, N·m/s.
    pub torque_rate_limit: f64,
    /// Time to blend from the robot's own torques into the controller's, s.
    pub blend_s: f64,
    /// Feed-forward compensation of the joints' viscous friction, as a fraction of the
    /// model's `<dynamics damping>` (N·m·s/rad): `τ += scale · b_i ṡ_i`. The law computes
    /// the torque the joint must transmit; a joint that loses `b ṡ` of it to friction
    /// realises the force task late, a lag that was most of the tracking error on the
    /// emulated iCub (0.32 mm of 0.33 mm RMS). 0 turns it off (a robot whose torque loop
    /// already compensates friction); above 1 it overcompensates, which is negative
    /// damping.
    pub friction_compensation: f64,
    /// The floating-base estimator (IMU, anchor switching, foot flags).
    pub estimator: crate::estimator::EstimatorConfig,
    /// The contact plan: standing on one foot and back ([`crate::sequence`]).
    pub sequence: crate::sequence::SequenceConfig,
    /// Walking ([`crate::walking::Gait`]): present, the walk takes the contact plan's
    /// place (`sequence.steps` must then be empty).
    pub walk: Option<crate::walking::WalkConfig>,
    /// Walk commands at law times, for deterministic runs (`[[control.walk_plan]]`).
    pub walk_plan: Vec<WalkPlanEntry>,
}

/// One entry of `[[control.walk_plan]]`: at `at_s` (s since the law started) a goal
/// `[x, y, yaw]` (m, m, rad; the robot's frame then), a velocity `[vx, vy, ωz]` (m/s,
/// rad/s), or a stop; exactly one of the three.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct WalkPlanEntry {
    pub at_s: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub stop: bool,
}

impl WalkPlanEntry {
    /// The command, or why the entry is not one.
    pub fn command(&self) -> Result<crate::walking::WalkCommand, &'static str> {
        use crate::walking::{Pose2, Velocity, WalkCommand};
        match (self.goal, self.velocity, self.stop) {
            (Some([x, y, yaw]), None, false) => Ok(WalkCommand::Goal(Pose2::new(x, y, yaw))),
            (None, Some([vx, vy, wz]), false) => Ok(WalkCommand::Velocity(Velocity { vx, vy, wz })),
            (None, None, true) => Ok(WalkCommand::Stop),
            _ => Err("give exactly one of goal = [x, y, yaw], velocity = [vx, vy, wz] or stop = true"),
        }
    }
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            left_sole: wbc_icub::LEFT_SOLE.into(),
            right_sole: wbc_icub::RIGHT_SOLE.into(),
            sole_frame_reason: String::new(),
            left_foot_ft: wbc_icub::LEFT_FOOT_FT.into(),
            right_foot_ft: wbc_icub::RIGHT_FOOT_FT.into(),
            support: Support::Left,
            gains: Gains::default(),
            distribution: Distribution::default(),
            regularisation: Regularisation::default(),
            com_reference: ComReference::Hold,
            torque_limits: Default::default(),
            default_torque_limit: 60.0,
            torque_rate_limit: 300.0,
            blend_s: 1.0,
            friction_compensation: 1.0,
            estimator: Default::default(),
            sequence: Default::default(),
            walk: None,
            walk_plan: Vec::new(),
        }
    }
}

/// The plausible range of every number of `[control]`, keys relative to the table: what
/// no iCub (or any humanoid of its size) would use, so that a typo of a few orders of
/// magnitude is refused when the file is read, not met as a diverging law
/// ([`wbc_config::Range`]; the rules between keys are in [`ControlConfig::validate`]).
pub const RANGES: &[Range] = &[
    Range::new("gains.com_stiffness[]", 0.0, 1e5, "N/m").above_min(),
    Range::new("gains.linear_momentum_damping[]", 0.0, 1e3, "s⁻¹").above_min(),
    Range::new("gains.angular_momentum_damping[]", 0.0, 1e3, "s⁻¹").above_min(),
    Range::new("gains.angular_momentum_integral[]", 0.0, 1e4, "s⁻²"),
    Range::new("gains.base_orientation_stiffness[]", 0.0, 1e4, "N·m/rad"),
    Range::new("gains.posture_stiffness", 0.0, 1e5, "s⁻²").above_min(),
    Range::new("gains.posture_damping", 0.0, 1e3, "s⁻¹").above_min(),
    Range::new("gains.posture_weights.*", 0.0, 1e6, "").above_min(),
    Range::new("gains.posture_joint_gains.*[]", 0.0, 1e5, "s⁻², s⁻¹").above_min(),
    Range::new("distribution.moment_weight", 0.0, 1e9, "").above_min(),
    Range::new("distribution.min_normal_force", 0.0, 1e4, "N"),
    // Below about a sixth of the iCub's weight per foot, two feet could not carry a robot
    // of its size, and the checks before take-over would wait for ever.
    Range::new("distribution.max_normal_force", 50.0, 1e5, "N"),
    Range::new("distribution.sole_x[]", -0.5, 0.5, "m"),
    Range::new("distribution.sole_y[]", -0.5, 0.5, "m"),
    Range::new("distribution.friction", 0.0, 2.0, "").above_min(),
    Range::new("distribution.friction_margin", 0.0, 0.9, ""),
    Range::new("distribution.residual_angular_weight", 0.0, 1e3, "N²/(N·m)²").above_min(),
    Range::new("distribution.max_saturation_s", 0.0, 3600.0, "s"),
    Range::new("regularisation.force_task", 0.0, 1e3, ""),
    Range::new("regularisation.force_task_rank_tolerance", 0.0, 1.0, ""),
    Range::new("regularisation.posture_task", 0.0, 1e3, ""),
    // The CoM of a standing iCub can move a few centimetres within its feet.
    Range::new("com_reference.amplitude", 0.0, 0.2, "m"),
    Range::new("com_reference.frequency", 0.0, 10.0, "Hz").above_min(),
    Range::new("com_reference.axis[]", -1.0, 1.0, ""),
    Range::new("com_reference.ramp_s", 0.0, 3600.0, "s"),
    Range::new("com_reference.start_s", 0.0, 1e6, "s"),
    Range::new("torque_limits.*", 0.0, 1e3, "N·m").above_min(),
    Range::new("default_torque_limit", 0.0, 1e3, "N·m").above_min(),
    Range::new("torque_rate_limit", 0.0, 1e7, "N·m/s").above_min(),
    Range::new("blend_s", 0.0, 3600.0, "s"),
    // Above 1 it overcompensates (negative damping); twice is a typo.
    Range::new("friction_compensation", 0.0, 2.0, ""),
    Range::new("estimator.anchor_hysteresis", 0.0, 1e3, "N"),
    Range::new("estimator.contact_force", 0.0, 500.0, "N"),
    Range::new("estimator.max_foot_tilt", 0.0, 0.5, "rad").above_min(),
    Range::new("estimator.cop_edge_margin", 0.0, 0.05, "m"),
    Range::new("estimator.gyro_filter_time_constant_s", 1e-3, 10.0, "s"),
    // A lag longer than the momentum task's own time scale (its damping, 1/6 s) would be
    // a slower loop, not a filter.
    Range::new("estimator.momentum_filter_time_constant_s", 0.0, 0.05, "s"),
    Range::new("estimator.sole_x[]", -0.5, 0.5, "m"),
    Range::new("estimator.sole_y[]", -0.5, 0.5, "m"),
    Range::new("estimator.imu_max_angular_velocity", 0.0, 100.0, "rad/s").above_min(),
    Range::new("estimator.imu_max_acceleration", 0.0, 1e3, "m/s²").above_min(),
    Range::new("estimator.imu_max_tilt_disagreement", 0.0, 1.0, "rad").above_min(),
    Range::new("estimator.imu_max_gyro_disagreement", 0.0, 35.0, "rad/s").above_min(),
    Range::new("estimator.imu_disagreement_s", 0.0, 1.0, "s"),
    Range::new("sequence.steps[].hold_s", 0.0, 3600.0, "s"),
    Range::new("sequence.start_s", 0.0, 3600.0, "s"),
    // The plan's ramps divide by their durations: each takes a moment at least.
    Range::new("sequence.shift_s", 0.05, 60.0, "s"),
    Range::new("sequence.unload_s", 0.01, 60.0, "s"),
    Range::new("sequence.lift_s", 0.05, 60.0, "s"),
    Range::new("sequence.lower_s", 0.05, 60.0, "s"),
    Range::new("sequence.reload_s", 0.01, 60.0, "s"),
    Range::new("sequence.pause_s", 0.0, 3600.0, "s"),
    Range::new("sequence.unload_timeout_s", 0.01, 60.0, "s"),
    Range::new("sequence.lift_height", 0.0, 0.3, "m").above_min(),
    Range::new("sequence.com_offset[]", -0.2, 0.2, "m"),
    Range::new("sequence.com_inset", 0.0, 0.1, "m"),
    Range::new("sequence.unloaded_force", 0.0, 500.0, "N"),
    Range::new("sequence.touchdown_force", 0.0, 1e3, "N").above_min(),
    Range::new("sequence.release_force", 0.0, 500.0, "N"),
    Range::new("sequence.rejoin_force", 0.0, 1e3, "N"),
    // A sole tilted by more than about 30° is on its edge, not back on the ground.
    Range::new("sequence.rejoin_tilt", 0.0, 0.5, "rad").above_min(),
    Range::new("sequence.capture_release_margin", 0.0, 0.2, "m"),
    Range::new("sequence.capture_rejoin_margin", 0.0, 0.2, "m"),
    Range::new("sequence.capture_lift_height", 0.0, 0.1, "m"),
    Range::new("sequence.touchdown_depth", 0.0, 0.05, "m"),
    Range::new("sequence.search_depth", 0.0, 0.2, "m"),
    Range::new("sequence.search_speed", 0.0, 1.0, "m/s").above_min(),
    Range::new("sequence.swing_gains.position_stiffness", 0.0, 1e5, "s⁻²").above_min(),
    Range::new("sequence.swing_gains.position_damping", 0.0, 1e3, "s⁻¹").above_min(),
    Range::new("sequence.swing_gains.orientation_stiffness", 0.0, 1e5, "s⁻²").above_min(),
    Range::new("sequence.swing_gains.orientation_damping", 0.0, 1e3, "s⁻¹").above_min(),
    Range::new("walk.limits.forward", 0.0, 0.6, "m"),
    Range::new("walk.limits.backward", 0.0, 0.4, "m"),
    Range::new("walk.limits.width", 0.02, 0.5, "m"),
    Range::new("walk.limits.min_width", 0.02, 0.5, "m"),
    Range::new("walk.limits.max_width", 0.02, 0.6, "m"),
    Range::new("walk.limits.yaw", 0.0, 1.0, "rad"),
    Range::new("walk.timing.initial_s", 0.05, 10.0, "s"),
    Range::new("walk.timing.single_support_s", 0.1, 5.0, "s"),
    Range::new("walk.timing.double_support_s", 0.02, 5.0, "s"),
    Range::new("walk.timing.final_s", 0.05, 10.0, "s"),
    Range::new("walk.timing.split", 0.0, 1.0, ""),
    Range::new("walk.swing_height", 0.0, 0.2, "m").above_min(),
    Range::new("walk.touchdown_depth", 0.0, 0.05, "m"),
    Range::new("walk.unload_s", 0.0, 5.0, "s").above_min(),
    Range::new("walk.reload_s", 0.0, 5.0, "s").above_min(),
    Range::new("walk.unloaded_force", 0.0, 500.0, "N"),
    Range::new("walk.touchdown_force", 0.0, 1e3, "N").above_min(),
    Range::new("walk.touchdown_cop_margin", 0.0, 0.05, "m"),
    Range::new("walk.touchdown_flat_s", 0.0, 1.0, "s"),
    Range::new("walk.touchdown_flat_timeout_s", 0.0, 5.0, "s"),
    Range::new("walk.unload_timeout_s", 0.01, 60.0, "s"),
    Range::new("walk.search_depth", 0.0, 0.2, "m"),
    Range::new("walk.search_speed", 0.0, 1.0, "m/s").above_min(),
    Range::new("walk.search_diverge_s", 0.0, 1.0, "s"),
    Range::new("walk.velocity_horizon", 1.0, 16.0, ""),
    Range::new("walk.crouch", 0.0, 0.2, "m"),
    Range::new("walk.crouch_s", 0.0, 10.0, "s").above_min(),
    Range::new("walk.recovery.trigger_margin", 0.0, 0.2, "m"),
    Range::new("walk.recovery.transfer_s", 0.0, 2.0, "s").above_min(),
    Range::new("walk.recovery.single_support_s", 0.0, 2.0, "s").above_min(),
    Range::new("walk.recovery.switch_s", 0.0, 1.0, "s").above_min(),
    Range::new("walk.recovery.final_s", 0.0, 10.0, "s").above_min(),
    Range::new("walk.recovery.cmp_margin", 0.0, 0.05, "m"),
    Range::new("walk.recovery.rest_fraction", 0.0, 1.0, "").above_min(),
    Range::new("walk.recovery.forward", 0.0, 0.6, "m"),
    Range::new("walk.recovery.backward", 0.0, 0.4, "m"),
    Range::new("walk.recovery.width", 0.02, 0.5, "m"),
    Range::new("walk.recovery.adjust_trigger", 0.0, 0.5, "m"),
    Range::new("walk.recovery.torque_rate_limit", 0.0, 1e7, "N·m/s"),
    Range::new("walk_plan[].at_s", 0.0, 1e5, "s"),
    Range::new("walk_plan[].goal[]", -100.0, 100.0, "m, rad"),
    Range::new("walk_plan[].velocity[]", -5.0, 5.0, "m/s, rad/s"),
];

impl ControlConfig {
    /// Checks every parameter of the law that can be checked without the model, as a
    /// configuration file must have them: every number within its range of [`RANGES`],
    /// [`Self::validate_law`], then the rules between keys. Keys are relative to the
    /// `[control]` table (`gains.com_stiffness[1]`); the daemon names them `control.…`
    /// with the file and the line.
    pub fn validate(&self) -> Result<(), KeyError> {
        wbc_config::check_config(self, &[Table::new("", RANGES)])?;
        self.validate_rules()
    }

    /// [`Self::validate`] without the ranges: for a file whose own range check covers
    /// `[control]` already (the daemon's, with [`RANGES`] among its tables).
    pub fn validate_rules(&self) -> Result<(), KeyError> {
        self.validate_law()?;
        let d = &self.distribution;
        for (key, v) in [
            ("distribution.sole_x", d.sole_x),
            ("distribution.sole_y", d.sole_y),
        ] {
            sole_interval(key, v)?;
        }
        if d.min_normal_force >= d.max_normal_force {
            return Err(KeyError::new(
                "distribution.min_normal_force",
                format!(
                    "{} N is not below distribution.max_normal_force ({} N): the floor must be below the ceiling",
                    wbc_config::num(d.min_normal_force),
                    wbc_config::num(d.max_normal_force)
                ),
            ));
        }
        self.com_reference.validate()?;
        let e = &self.estimator;
        sole_interval("estimator.sole_x", e.sole_x)?;
        sole_interval("estimator.sole_y", e.sole_y)
    }

    /// What the law needs to be well defined, and no more: [`crate::Controller::new`]
    /// calls it, so that a configuration built in code may go where no file should (the
    /// tests' unbounded soles and stiff gains) but never where the law breaks.
    pub fn validate_law(&self) -> Result<(), KeyError> {
        let d = &self.distribution;
        positive("distribution.moment_weight", d.moment_weight)?;
        if d.solver == DistributionSolver::Qp && !d.min_normal_force.is_finite() {
            return Err(KeyError::new(
                "distribution.min_normal_force",
                "must be finite with the QP solver",
            ));
        }
        for (key, r) in [
            ("distribution.sole_x", d.sole_x),
            ("distribution.sole_y", d.sole_y),
        ] {
            if !(r[0].is_finite() && r[1].is_finite() && r[0] < r[1]) {
                return Err(KeyError::new(
                    key,
                    format!("must be a finite interval [lower, upper] with lower < upper, got {r:?}"),
                ));
            }
        }
        non_negative("distribution.max_normal_force", d.max_normal_force)?;
        positive("distribution.friction", d.friction)?;
        if !(0.0..1.0).contains(&d.friction_margin) {
            return Err(KeyError::new(
                "distribution.friction_margin",
                format!("must be in [0, 1) (a fraction of μ), got {}", d.friction_margin),
            ));
        }
        positive("distribution.residual_angular_weight", d.residual_angular_weight)?;
        for (name, w) in &self.gains.posture_weights {
            positive(&format!("gains.posture_weights.{name}"), *w)?;
        }
        for (name, [kp, kd]) in &self.gains.posture_joint_gains {
            positive(&format!("gains.posture_joint_gains.{name}[0]"), *kp)?;
            positive(&format!("gains.posture_joint_gains.{name}[1]"), *kd)?;
        }
        let f = self.friction_compensation;
        if !(f.is_finite() && (0.0..=2.0).contains(&f)) {
            return Err(KeyError::new(
                "friction_compensation",
                format!("must be within [0, 2], got {}", wbc_config::num(f)),
            ));
        }
        if let Err((key, why)) = self.sequence.check() {
            return Err(KeyError::new(format!("sequence.{key}"), why));
        }
        if !self.sequence.steps.is_empty() && d.solver != DistributionSolver::Qp {
            return Err(KeyError::new(
                "sequence.steps",
                "need control.distribution.solver = \"qp\" (the pseudoinverse cannot unload a foot)",
            ));
        }
        self.validate_walk()
    }

    /// The walk's rules between keys.
    fn validate_walk(&self) -> Result<(), KeyError> {
        let Some(w) = &self.walk else {
            if !self.walk_plan.is_empty() {
                return Err(KeyError::new("walk_plan", "needs a [control.walk] table"));
            }
            return Ok(());
        };
        let bad = |key: &str, why: String| Err(KeyError::new(format!("walk.{key}"), why));
        let l = &w.limits;
        if !(l.min_width <= l.width && l.width <= l.max_width) {
            return bad(
                "limits.width",
                format!(
                    "{} m is not between limits.min_width ({} m) and limits.max_width ({} m)",
                    wbc_config::num(l.width),
                    wbc_config::num(l.min_width),
                    wbc_config::num(l.max_width)
                ),
            );
        }
        for foot in 0..2 {
            let (hx, hy) = self.distribution.support_rectangle(foot).half_lengths();
            if w.touchdown_cop_margin >= hx.min(hy) {
                return bad(
                    "touchdown_cop_margin",
                    format!(
                        "{} m leaves no room inside the sole's support rectangle (distribution.sole_x, sole_y: half-lengths {} m and {} m): no touch-down could be confirmed before touchdown_flat_timeout_s",
                        wbc_config::num(w.touchdown_cop_margin),
                        wbc_config::num(hx),
                        wbc_config::num(hy)
                    ),
                );
            }
        }
        let t = &w.timing;
        if w.unload + w.reload > t.double_support + 1e-12 {
            return bad(
                "unload_s",
                format!(
                    "unload_s + reload_s ({} s) is longer than timing.double_support_s ({} s): both feet's ceilings would ramp down at once",
                    wbc_config::num(w.unload + w.reload),
                    wbc_config::num(t.double_support)
                ),
            );
        }
        if w.crouch > 0.0 && w.crouch_time > t.initial + 1e-12 {
            return bad(
                "crouch_s",
                format!(
                    "{} s is longer than timing.initial_s ({} s): the robot would still be going down at its first lift-off",
                    wbc_config::num(w.crouch_time),
                    wbc_config::num(t.initial)
                ),
            );
        }
        if w.unload > t.initial {
            return bad(
                "unload_s",
                format!(
                    "{} s is longer than timing.initial_s ({} s), the double support before the first lift-off",
                    wbc_config::num(w.unload),
                    wbc_config::num(t.initial)
                ),
            );
        }
        if !self.sequence.steps.is_empty() {
            return Err(KeyError::new(
                "walk",
                "a walk and sequence.steps cannot both drive the contacts: give one",
            ));
        }
        if self.distribution.solver != DistributionSolver::Qp {
            return bad(
                "timing",
                "walking needs control.distribution.solver = \"qp\"".into(),
            );
        }
        for (i, e) in self.walk_plan.iter().enumerate() {
            if let Err(why) = e.command() {
                return Err(KeyError::new(format!("walk_plan[{i}]"), why));
            }
            if i > 0 && e.at_s < self.walk_plan[i - 1].at_s {
                return Err(KeyError::new(
                    format!("walk_plan[{i}].at_s"),
                    "the entries must be in time order",
                ));
            }
        }
        Ok(())
    }
}

impl ComReference {
    fn validate(&self) -> Result<(), KeyError> {
        let ComReference::Sinusoid { axis, .. } = self else {
            return Ok(());
        };
        let norm = axis.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm.is_nan() || (norm - 1.0).abs() > 1e-6 {
            return Err(KeyError::new(
                "com_reference.axis",
                format!("must be a unit vector (world axes), got {axis:?} of length {norm}"),
            ));
        }
        Ok(())
    }
}
