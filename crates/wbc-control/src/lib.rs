//! The iCub balancing law, pure: no I/O, no clocks, no threads.
//!
//! A two-level hierarchy (docs/control-law.md derives it; the equation numbers are
//! that page's): the contact wrenches `f*` realise a desired rate of change of the
//! centroidal momentum (3)–(6); the joint torques realise `f*` (2); a posture task (7)
//! acts in the null space of the force task. [`Controller::new`] allocates everything;
//! [`Controller::update`] does one tick and allocates nothing (see `tests/alloc.rs`).
//!
//! The hierarchy never inverts the mass matrix: [`hierarchy`] explains how it works
//! through Featherstone's tree-sparse factor of it and two 12 × 12 Gram matrices.
//!
//! One stage a file: [`estimator`] (the floating base), [`law`] (the references and the
//! checks), [`distribution`] with [`cwc`] and [`qp`] (the contact wrenches), [`sequence`]
//! (the contact plan), [`hierarchy`] (the torques); [`Controller::update`] runs them in
//! that order.

pub mod capture;
pub mod config;
pub mod cwc;
pub mod distribution;
pub mod estimator;
pub mod hierarchy;
pub mod law;
pub mod qp;
pub mod sequence;
pub mod small_cholesky;
pub mod walking;

use faer::Mat;
use nalgebra::{DMatrix, Matrix3, Vector3, Vector6};
use wbc_dynamics::spatial::{quaternion_xyzw_to_rotation, Inertia, Placement};
use wbc_dynamics::{
    ccrba, crba_from_composite_inertias, frame_classical_acceleration_bias, frame_jacobian, frame_placement,
    nonlinear_effects_from_kinematics, Data, FrameId, Model,
};

use hierarchy::{Hierarchy, Tasks, C};

pub use config::{ControlConfig, RANGES};
pub use distribution::{ContactDistribution, DistributionError, DistributionStatus};
pub use estimator::{Estimator, EstimatorConfig, EstimatorFlags, ImuSample};
pub use law::ContactViolation;
pub use sequence::{ContactPlan, ContactState, Phase, SequenceConfig};

/// A CoM reference: position, velocity, acceleration (world, m, m/s, m/s²).
type ComTarget = [Vector3<f64>; 3];

/// The verdict on a solved `f*`: a fault that stops the tick (reported after the
/// contact plan's outputs are written), or none.
type Verdict = Result<(), ControlFault>;

/// Why a tick produced no torques. The daemon goes safe on any of these.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ControlFault {
    #[error("input `{field}` index {index} is not finite")]
    NonFiniteInput { field: &'static str, index: usize },
    #[error("update() called before start()")]
    NotStarted,
    #[error("the wrench distribution is singular (feet at the same place?)")]
    SingularDistribution,
    /// Only with `distribution.solver = "pseudoinverse"`, which knows no constraint.
    #[error("desired contact wrenches infeasible: {0:?}")]
    Infeasible(ContactViolation),
    #[error("contact wrench distribution failed: {0}")]
    Distribution(#[from] DistributionError),
    #[error(
        "the desired momentum rate has been infeasible for {seconds:.3} s (distribution.max_saturation_s)"
    )]
    MomentumRateInfeasible { seconds: f64 },
    #[error("the {0} is not positive definite")]
    NotPositiveDefinite(&'static str),
    #[error("the force task is rank deficient (pivot ratio {ratio:e}): a leg is at a singularity")]
    RankDeficient { ratio: f64 },
    #[error("no foot is in contact or moved by the swing task")]
    NoContact,
    #[error("computed torque of joint {0} is not finite")]
    NonFiniteOutput(usize),
}

/// Errors of [`Controller::new`].
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Model(#[from] wbc_dynamics::ModelError),
    /// A joint named under `key` that the controlled model does not have.
    #[error("`{key}` names `{name}`, which the controlled model does not have")]
    UnknownJoint { key: &'static str, name: String },
    #[error("{0}")]
    Invalid(String),
}

/// What one tick reads, in the controlled model's joint order.
#[derive(Debug, Clone, Copy)]
pub struct Inputs<'a> {
    /// Time of the sample, s (monotonic; only differences matter).
    pub time: f64,
    pub joint_positions: &'a [f64],
    pub joint_velocities: &'a [f64],
    /// Measured joint torques: the torques the robot applies when the controller starts
    /// are where the blend-in starts from.
    pub joint_torques: &'a [f64],
    /// Foot F/T readings, force then moment, sensor frame, child-to-parent.
    pub ft_left: [f64; 6],
    pub ft_right: [f64; 6],
    /// The head IMU's sample of the same tick, if the robot has one (see [`estimator`]).
    pub imu: Option<ImuSample>,
}

/// What one tick computed; also the telemetry.
#[derive(Debug, Clone)]
pub struct Outputs {
    /// Joint torques to apply, N·m: the law's plus the joints' friction fed forward
    /// ([`ControlConfig::friction_compensation`]), blended in, saturated.
    pub tau: Vec<f64>,
    /// Torques of the law before blending and saturation.
    pub tau_law: Vec<f64>,
    pub com: Vector3<f64>,
    pub com_velocity: Vector3<f64>,
    pub com_ref: Vector3<f64>,
    /// Centroidal momentum `H`, linear first.
    pub momentum: Vector6<f64>,
    /// `Ḣ*` of (3).
    pub momentum_rate_ref: Vector6<f64>,
    /// `f*`, left then right, at the sole origins, world axes.
    pub wrench_ref: [Vector6<f64>; 2],
    /// Contact wrenches from the F/T sensors, same layout.
    pub wrench_meas: [Vector6<f64>; 2],
    /// CoP of `f*` and of the measured wrenches, (x, y) per foot in the sole frames.
    pub cop_ref: [f64; 4],
    pub cop_meas: [f64; 4],
    /// Base pose from the estimator: position, quaternion (x, y, z, w).
    pub base_position: Vector3<f64>,
    pub base_orientation_xyzw: [f64; 4],
    /// What the base estimator used and saw: IMU or legs only, anchor foot, feet in
    /// contact and not flat.
    pub estimator: EstimatorFlags,
    /// 0 at start, 1 when the controller's torques are fully applied.
    pub blend: f64,
    /// Whether saturation changed any torque this tick.
    pub saturated: bool,
    /// `Ḣ − Ḣ* = A f* + f_g − Ḣ*`: zero (rounding) while `Ḣ*` is feasible, else the
    /// smallest the contact wrench cones allow (see [`distribution`]).
    pub momentum_rate_residual: Vector6<f64>,
    /// What the distribution QP tells: `Ḣ*` infeasible, which feet have their normal force
    /// at the floor or ceiling, a CoP on a sole edge, friction active.
    pub distribution: DistributionStatus,
    /// The contact plan this tick: phase, step, the law's contact set, the swing foot and
    /// its reference, the normal-force ceilings (see [`sequence`]).
    pub contact: ContactState,
    /// Sole origins, left then right, world (estimate), m.
    pub sole_positions: [Vector3<f64>; 2],
    /// The swing task's desired sole acceleration `a*` (linear, angular; world axes),
    /// zero while no foot swings.
    pub swing_acceleration: Vector6<f64>,
    /// The capture point and the walk's footsteps (docs/control-law.md, "Walking").
    pub walk: WalkOutputs,
    /// How far the DCM (`walk.dcm`) is inside the two soles' support hull and inside
    /// each sole's rectangle (the distribution's), m, positive inside ([`capture`]).
    pub capture: capture::CaptureMargins,
    /// Seconds since start.
    pub time: f64,
}

/// Footsteps the outputs carry ahead, at most.
pub const UPCOMING_FOOTSTEPS: usize = 4;

/// The walk's part of the outputs; the DCM also without a walk.
#[derive(Debug, Clone, Copy)]
pub struct WalkOutputs {
    /// The DCM (capture point) `ξ = x + ẋ/ω` of the estimated CoM, horizontal, world, m
    /// (`ω = √(g/z)` of the CoM's height at take-over, less the walk's `crouch`).
    pub dcm: nalgebra::Vector2<f64>,
    /// The same of the CoM reference: the walk's DCM plan while walking (its CoM
    /// reference is integrated from it, `ẋ = ω(ξ − x)`, so this is the plan's `ξ`).
    pub dcm_ref: nalgebra::Vector2<f64>,
    /// The CMP the reference implies, `r = x − ẍ/ω²`, horizontal, world, m.
    pub cmp_ref: nalgebra::Vector2<f64>,
    /// The footsteps still to land, the swinging (or next) one first: `remaining` in all,
    /// the first `upcoming_len` (at most [`UPCOMING_FOOTSTEPS`]) in `upcoming`.
    pub upcoming: [walking::Footstep; UPCOMING_FOOTSTEPS],
    pub upcoming_len: usize,
    pub remaining: usize,
    /// A push-recovery step chosen this tick ([`walking::recovery`]).
    pub recovery: Option<walking::RecoveryStep>,
    /// At the touch-down of a landing the step adjustment moved: how far the footsteps
    /// after it moved with it (world, m; [`walking::Gait::footsteps_followed`]).
    pub followed: Option<nalgebra::Vector2<f64>>,
    /// A walk command taken this tick, and how (from [`Controller::request_walk`] or the
    /// configured plan; a command given while walking is planned at the next touch-down,
    /// and reported again then, `deferred` false).
    pub command: Option<WalkCommandOutcome>,
}

/// What became of a walk command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WalkCommandOutcome {
    /// Planned (or, while walking, queued for the next touch-down: `deferred`); what of a
    /// velocity was clipped, how many footsteps.
    Taken(walking::CommandReport),
    /// The planner could not plan it; the walk goes on as it was.
    Refused(walking::GaitError),
    /// The controller has no `[control.walk]`.
    NoWalk,
}

impl Outputs {
    /// Zeroed outputs for `n` joints (identity base orientation).
    fn new(n: usize) -> Self {
        Self {
            tau: vec![0.0; n],
            tau_law: vec![0.0; n],
            com: Vector3::zeros(),
            com_velocity: Vector3::zeros(),
            com_ref: Vector3::zeros(),
            momentum: Vector6::zeros(),
            momentum_rate_ref: Vector6::zeros(),
            wrench_ref: [Vector6::zeros(); 2],
            wrench_meas: [Vector6::zeros(); 2],
            cop_ref: [0.0; 4],
            cop_meas: [0.0; 4],
            base_position: Vector3::zeros(),
            base_orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            estimator: EstimatorFlags::default(),
            blend: 0.0,
            saturated: false,
            momentum_rate_residual: Vector6::zeros(),
            distribution: DistributionStatus::default(),
            contact: ContactState::default(),
            sole_positions: [Vector3::zeros(); 2],
            walk: WalkOutputs {
                dcm: Default::default(),
                dcm_ref: Default::default(),
                cmp_ref: Default::default(),
                upcoming: [walking::Footstep {
                    foot: config::Support::Left,
                    pose: Default::default(),
                }; UPCOMING_FOOTSTEPS],
                upcoming_len: 0,
                remaining: 0,
                command: None,
                recovery: None,
                followed: None,
            },
            capture: capture::CaptureMargins::default(),
            swing_acceleration: Vector6::zeros(),
            time: 0.0,
        }
    }
}

/// The balancing controller: model, law state and every buffer.
pub struct Controller {
    model: Model,
    data: Data,
    cfg: ControlConfig,
    soles: [FrameId; 2],
    fts: [FrameId; 2],
    support: usize,
    /// Mass and CoM of what each foot F/T sensor carries, in the sensor frame.
    foot_below_ft: [Inertia; 2],
    limits: Vec<f64>,
    /// `friction_compensation · b_i`, N·m·s/rad, in model joint order.
    friction: Vec<f64>,
    /// The joints from the base to each sole (model joint order), when each leg has six:
    /// the F/T calibration solves each leg's statics with them.
    leg_joints: Option<[[usize; 6]; 2]>,
    /// Constant offsets taken off each foot F/T reading (left, right; sensor frame, force
    /// then torque), [`Controller::set_ft_offsets`].
    ft_offsets: [[f64; 6]; 2],
    /// Scratch: the generalised gravity of the calibration.
    rest_gravity: Vec<f64>,
    /// `√wᵢ` of the posture weights, in model joint order.
    posture_sqrt_weights: Vec<f64>,
    /// Each joint's posture `[K_p, K_d]`, in model joint order ([`law::posture_gains`]).
    posture_gains: Vec<[f64; 2]>,
    n: usize,
    q: Vec<f64>,
    v: Vec<f64>,
    /// The estimated configuration, before the prediction moves `q` ahead.
    q_estimate: Vec<f64>,
    jac: [DMatrix<f64>; 2],
    jdv: [Vector6<f64>; 2],
    estimator: Estimator,
    posture_ref: Vec<f64>,
    posture_acc: Vec<f64>,
    com0: Vector3<f64>,
    /// The base's orientation and the soles' at take-over: the base orientation feedback's
    /// reference ([`law::heading_reference`]).
    base_rotation0: Matrix3<f64>,
    sole_rotations0: [Matrix3<f64>; 2],
    ang_integral: Vector3<f64>,
    /// `√(g/z)` of the CoM's height at take-over (less the walk's `crouch`), s⁻¹: the DCM's.
    omega: f64,
    t0: f64,
    last_time: f64,
    /// How long `Ḣ*` has been infeasible without a break, s.
    saturated_s: f64,
    /// How long after its state a torque command takes effect, s (the transport; see
    /// [`Controller::set_command_delay`]).
    command_delay: f64,
    distribution: ContactDistribution,
    /// Normal-force bounds set through [`Controller::set_normal_force_bounds`]; the plan's
    /// ceilings apply below them.
    user_bounds: [[f64; 2]; 2],
    plan: ContactPlan,
    /// The walk, when `[control.walk]` is given: it takes the contact plan's place. Built
    /// at [`Controller::start`] (its `ω` from the CoM's height then).
    gait: Option<walking::Gait>,
    /// The next `[[control.walk_plan]]` entry to command.
    walk_next: usize,
    /// A walk command from outside, for the next tick ([`Controller::request_walk`]).
    walk_request: Option<walking::WalkCommand>,
    tau_start: Vec<f64>,
    /// The blend's offset (13): the measured torques at start minus the law's torques of
    /// the first tick after it; valid once `offset_set`.
    blend_offset: Vec<f64>,
    offset_set: bool,
    tau_prev: Vec<f64>,
    started: bool,
    /// The momentum filter's state (`estimator.momentum_filter_time_constant_s`); `None`
    /// until the first tick after a start.
    momentum_filtered: Option<Vector6<f64>>,
    hierarchy: Hierarchy,
    out: Outputs,
}

impl Controller {
    /// Builds the controller for `model` (the controlled, usually reduced, model). All
    /// allocation happens here.
    pub fn new(model: Model, cfg: ControlConfig) -> Result<Self, SetupError> {
        let n = model.njoints();
        let nv = model.nv();
        let soles = [model.frame_id(&cfg.left_sole)?, model.frame_id(&cfg.right_sole)?];
        let fts = [
            model.frame_id(&cfg.left_foot_ft)?,
            model.frame_id(&cfg.right_foot_ft)?,
        ];
        let foot_below_ft = [
            model.urdf().rigid_inertia_below(&cfg.left_foot_ft)?,
            model.urdf().rigid_inertia_below(&cfg.right_foot_ft)?,
        ];
        let limits = torque_limits(&model, &cfg)?;
        if n < C {
            return Err(SetupError::Invalid(format!(
                "the controlled model has {n} joints; two 6-D contacts need at least {C}"
            )));
        }
        cfg.validate_law()
            .map_err(|e| SetupError::Invalid(e.to_string()))?;
        let friction_scale = cfg.friction_compensation;
        let friction = (0..n).map(|i| friction_scale * model.joint_damping(i)).collect();
        let posture_sqrt_weights = posture_sqrt_weights(&model, &cfg)?;
        let posture_gains =
            law::posture_gains(&cfg.gains, &model).map_err(|name| SetupError::UnknownJoint {
                key: "control.gains.posture_joint_gains",
                name,
            })?;
        let weight = model.total_mass() * model.gravity().norm();
        let plan = ContactPlan::new(&cfg.sequence, cfg.distribution.max_normal_force, weight);
        let support = cfg.support.index();
        let estimator = Estimator::new(&model, &cfg.estimator, soles, support)?;
        let leg_joints = leg_joints(&model, soles);
        Ok(Self {
            leg_joints,
            ft_offsets: [[0.0; 6]; 2],
            rest_gravity: vec![0.0; nv],
            data: Data::new(&model),
            q: model.neutral(),
            q_estimate: model.neutral(),
            v: vec![0.0; nv],
            jac: [DMatrix::zeros(6, nv), DMatrix::zeros(6, nv)],
            jdv: [Vector6::zeros(); 2],
            estimator,
            posture_ref: vec![0.0; n],
            posture_acc: vec![0.0; n],
            com0: Vector3::zeros(),
            base_rotation0: Matrix3::identity(),
            omega: 1.0,
            sole_rotations0: [Matrix3::identity(); 2],
            ang_integral: Vector3::zeros(),
            t0: 0.0,
            last_time: 0.0,
            saturated_s: 0.0,
            command_delay: 0.0,
            distribution: ContactDistribution::new(&cfg.distribution),
            user_bounds: [[
                cfg.distribution.min_normal_force,
                cfg.distribution.max_normal_force,
            ]; 2],
            plan,
            gait: None,
            walk_next: 0,
            walk_request: None,
            tau_start: vec![0.0; n],
            blend_offset: vec![0.0; n],
            offset_set: false,
            tau_prev: vec![0.0; n],
            started: false,
            momentum_filtered: None,
            model,
            cfg,
            soles,
            fts,
            support,
            foot_below_ft,
            limits,
            friction,
            posture_sqrt_weights,
            posture_gains,
            n,
            hierarchy: Hierarchy::new(n, nv),
            out: Outputs::new(n),
        })
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    pub fn config(&self) -> &ControlConfig {
        &self.cfg
    }

    /// Torque limits in use, N·m, in model joint order.
    pub fn torque_limits(&self) -> &[f64] {
        &self.limits
    }

    pub fn outputs(&self) -> &Outputs {
        &self.out
    }

    /// Floor and ceiling of `foot`'s normal force from the next tick on, N (0 left, 1
    /// right); see [`ContactDistribution::set_normal_force_bounds`]. Ramp the ceiling to 0
    /// to unload a foot before it lifts.
    pub fn set_normal_force_bounds(
        &mut self,
        foot: usize,
        floor: f64,
        ceiling: f64,
    ) -> Result<(), DistributionError> {
        self.distribution.set_normal_force_bounds(foot, floor, ceiling)?;
        self.user_bounds[foot] = [floor, ceiling];
        Ok(())
    }

    /// How long after the state it answers a torque command takes effect on the robot, s
    /// (`loop.expected_command_delay_s`: the transport to the joints). When it is not 0,
    /// the tick computes its torques for the state predicted for the middle of the time
    /// they act, `h = delay + dt/2` after the state it read (dt the measured period): the
    /// configuration `q ⊕ h ν` at constant velocity, with the CoM reference of that time
    /// (docs/control-law.md (18)). 0 (the default): the state as read.
    pub fn set_command_delay(&mut self, seconds: f64) {
        self.command_delay = if seconds.is_finite() {
            seconds.max(0.0)
        } else {
            0.0
        };
    }

    /// Constant offsets to take off the foot F/T readings from the next tick on (left,
    /// right; the sensor's frame and units, force then torque), e.g. those of
    /// [`Controller::ft_offsets_at_rest`] averaged over the checks before take-over.
    pub fn set_ft_offsets(&mut self, offsets: [[f64; 6]; 2]) {
        self.ft_offsets = offsets;
    }

    pub fn ft_offsets(&self) -> &[[f64; 6]; 2] {
        &self.ft_offsets
    }

    /// The foot F/T sensors' offsets this reading implies, the robot at rest on both feet
    /// (docs/control-law.md (19)): each leg's statics `g_leg − J_legᵀ f = τ_leg` (six joints,
    /// six unknowns: the legs' joint torques tell what each foot carries, which the
    /// robot's weight alone cannot split) give the contact wrench, the foot's weight turns
    /// it into the reading a calibrated sensor would give, and the offset is what was read
    /// beyond that. Uses the base estimate of the last [`Controller::start`] or
    /// [`Controller::update`] on the same reading (velocities are taken as zero). `None`
    /// when a leg does not have six joints, or its Jacobian is singular (a straight knee).
    ///
    /// The joint torques must not themselves come from these F/T sensors (the iCub's
    /// `wholeBodyDynamics` estimates its joint torques from them: there, calibrate the
    /// sensors with the robot's own tools).
    pub fn ft_offsets_at_rest(&mut self, inputs: &Inputs) -> Option<[[f64; 6]; 2]> {
        let legs = self.leg_joints?;
        let (model, data) = (&self.model, &mut self.data);
        let g = wbc_dynamics::generalized_gravity(model, data, &self.q);
        self.rest_gravity.copy_from_slice(g.as_slice());
        // Kinematics of q for the frames (the gravity pass left them, but not the
        // Jacobians' subspaces in every case: recompute as the tick does).
        let zero = &mut self.v;
        zero.iter_mut().for_each(|x| *x = 0.0);
        ccrba(model, data, &self.q, zero);
        let grav = model.gravity();
        let mut offsets = [[0.0; 6]; 2];
        for foot in 0..2 {
            frame_jacobian(model, data, self.soles[foot], &mut self.jac[foot]);
            let mut a = nalgebra::Matrix6::zeros();
            let mut rhs = Vector6::zeros();
            for (k, &j) in legs[foot].iter().enumerate() {
                for r in 0..6 {
                    // Row k of J_legᵀ: joint j's column of the sole's Jacobian.
                    a[(k, r)] = self.jac[foot][(r, 6 + j)];
                }
                rhs[k] = self.rest_gravity[6 + j] - inputs.joint_torques[j];
            }
            let contact = a.lu().solve(&rhs)?;
            let sole = frame_placement(model, data, self.soles[foot]);
            let x_ft = frame_placement(model, data, self.fts[foot]);
            let below = &self.foot_below_ft[foot];
            let com_w = x_ft.transform_point(&below.com());
            let expected =
                law::ft_reading_from_contact_wrench(&contact, &x_ft, &sole, below.mass, &com_w, &grav);
            let read = if foot == 0 {
                &inputs.ft_left
            } else {
                &inputs.ft_right
            };
            for c in 0..6 {
                offsets[foot][c] = read[c] - expected[c];
            }
        }
        offsets.iter().flatten().all(|x| x.is_finite()).then_some(offsets)
    }

    /// The contact plan (its configuration and state).
    pub fn plan(&self) -> &ContactPlan {
        &self.plan
    }

    /// A walk command to take at the next tick (the daemon's `{controller}/walk:i`): it
    /// replaces one not yet taken. [`WalkOutputs::command`] of that tick says what became
    /// of it. Allocation-free.
    pub fn request_walk(&mut self, cmd: walking::WalkCommand) {
        self.walk_request = Some(cmd);
    }

    /// The walk, with `[control.walk]` once started.
    pub fn gait(&self) -> Option<&walking::Gait> {
        self.gait.as_ref()
    }

    /// The distribution QP (bounds, friction in force).
    pub fn distribution(&self) -> &ContactDistribution {
        &self.distribution
    }

    /// (Re)starts the law at this sample: the world frame is put at the support sole (z
    /// up, see [`Estimator::start`]), the posture reference at the current posture, the CoM reference at the current CoM,
    /// the angular-momentum integral at zero, and the blend-in starts from the measured
    /// torques.
    pub fn start(&mut self, inputs: &Inputs) -> Result<(), ControlFault> {
        check_inputs(inputs, self.n)?;
        let imu = inputs.imu.as_ref();
        let (s, ds) = (inputs.joint_positions, inputs.joint_velocities);
        let (model, data) = (&self.model, &mut self.data);
        self.estimator
            .start(model, data, self.support, s, imu, &mut self.q);
        self.estimator
            .estimate(model, data, s, ds, imu, 0.0, &mut self.q, &mut self.v);
        ccrba(&self.model, &mut self.data, &self.q, &self.v);
        self.com0 = self.data.com;
        self.base_rotation0 = quaternion_xyzw_to_rotation([self.q[3], self.q[4], self.q[5], self.q[6]]);
        self.sole_rotations0 = self
            .soles
            .map(|f| frame_placement(&self.model, &self.data, f).rotation);
        self.posture_ref.copy_from_slice(inputs.joint_positions);
        self.ang_integral = Vector3::zeros();
        self.t0 = inputs.time;
        self.last_time = inputs.time;
        self.saturated_s = 0.0;
        self.plan.reset();
        // The world is at the support sole: the CoM's height above the floor; the walk's DCM
        // is that of the CoM at its walking height.
        let crouch = self.cfg.walk.as_ref().map_or(0.0, |w| w.crouch);
        self.omega = (self.model.gravity().norm() / (self.com0.z - crouch).max(0.05)).sqrt();
        let omega = self.omega;
        self.gait = self.cfg.walk.as_ref().map(|w| {
            let d = &self.cfg.distribution;
            let weight = self.model.total_mass() * self.model.gravity().norm();
            walking::Gait::new(
                w,
                omega,
                [d.support_rectangle(0), d.support_rectangle(1)],
                d.max_normal_force,
                weight,
            )
        });
        self.walk_next = 0;
        self.walk_request = None;
        self.tau_start.copy_from_slice(inputs.joint_torques);
        self.offset_set = false;
        self.tau_prev.copy_from_slice(inputs.joint_torques);
        self.momentum_filtered = None;
        self.started = true;
        Ok(())
    }

    /// One tick of the law. Allocation-free. The stages: odometry (base and kinematics),
    /// the measured wrenches, the contact plan, the momentum task and its distribution,
    /// the feet's tasks, the torque hierarchy, the output stage.
    pub fn update(&mut self, inputs: &Inputs) -> Result<&Outputs, ControlFault> {
        if !self.started {
            return Err(ControlFault::NotStarted);
        }
        check_inputs(inputs, self.n)?;
        let dt = (inputs.time - self.last_time).max(0.0);
        self.last_time = inputs.time;
        let t = inputs.time - self.t0;
        // The torques of this tick act from `command_delay` after the state for one period
        // (the robot holds them until the next): with a known delay, the law aims at the
        // middle of that time.
        let horizon = if self.command_delay > 0.0 {
            self.command_delay + 0.5 * dt
        } else {
            0.0
        };
        let soles = self.odometry(inputs, dt, horizon);
        let wrench_meas = self.measured_wrenches(inputs, &soles);
        let (plan, com_ref, com_ref_now) = self.plan_contacts(t, horizon, &soles, &wrench_meas)?;
        self.estimator.set_anchor_candidates(plan.in_contact);
        self.estimator.observe_contacts(&wrench_meas, &soles);
        self.out.estimator = self.estimator.flags();
        // A failed solve stops the tick here; a verdict on f* only after the plan's
        // outputs are written, so the telemetry of a faulted tick shows where it was.
        let (f_star, verdict) =
            self.momentum_task(dt, horizon, &soles, &wrench_meas, &com_ref, com_ref_now)?;
        self.out.contact = plan;
        self.out.sole_positions = [soles[0].translation, soles[1].translation];
        self.out.time = t;
        verdict?;
        let foot_tasks = self.foot_tasks(&plan, &soles);
        self.torques(inputs, &foot_tasks, &f_star)?;
        self.output_stage(inputs, t, dt)?;
        Ok(&self.out)
    }

    /// The base estimate, moved `horizon` ahead at constant velocity, then the kinematics
    /// of this tick's `q`, `ν` in `data` (ccrba: CoM, centroidal momentum) and the soles'
    /// placements, Jacobians and `J̇ν`.
    fn odometry(&mut self, inputs: &Inputs, dt: f64, horizon: f64) -> [Placement; 2] {
        self.estimator.estimate(
            &self.model,
            &mut self.data,
            inputs.joint_positions,
            inputs.joint_velocities,
            inputs.imu.as_ref(),
            dt,
            &mut self.q,
            &mut self.v,
        );
        let model = &self.model;
        if horizon > 0.0 {
            self.q_estimate.copy_from_slice(&self.q);
            wbc_dynamics::configuration::integrate(model, &self.q_estimate, &self.v, horizon, &mut self.q);
        }
        ccrba(model, &mut self.data, &self.q, &self.v);
        let mut soles = [Placement::IDENTITY; 2];
        for foot in 0..2 {
            soles[foot] = frame_placement(model, &self.data, self.soles[foot]);
            frame_jacobian(model, &self.data, self.soles[foot], &mut self.jac[foot]);
            self.jdv[foot] = frame_classical_acceleration_bias(model, &self.data, self.soles[foot]).to_vec6();
        }
        soles
    }

    /// The contact wrenches the F/T sensors measure, at the sole origins, world axes (for
    /// the plan, the estimator, telemetry and the checks of the daemon).
    fn measured_wrenches(&self, inputs: &Inputs, soles: &[Placement; 2]) -> [Vector6<f64>; 2] {
        let g = self.model.gravity();
        let mut wrench_meas = [Vector6::zeros(); 2];
        for foot in 0..2 {
            let x_ft = frame_placement(&self.model, &self.data, self.fts[foot]);
            let below = &self.foot_below_ft[foot];
            let com_w = x_ft.transform_point(&below.com());
            let raw = if foot == 0 {
                &inputs.ft_left
            } else {
                &inputs.ft_right
            };
            let off = &self.ft_offsets[foot];
            let ft: [f64; 6] = std::array::from_fn(|c| raw[c] - off[c]);
            wrench_meas[foot] = law::contact_wrench_from_ft(&ft, &x_ft, &soles[foot], below.mass, &com_w, &g);
        }
        wrench_meas
    }

    /// The contact plan: which feet are in `J_c`, which one swings, the CoM reference with
    /// the plan's offset; the QP's normal-force ceilings follow the plan.
    /// The CoM reference is that of `horizon` after `t`, the time the momentum task aims at;
    /// the last value returned is its position at `t` (for the outputs, beside the CoM).
    fn plan_contacts(
        &mut self,
        t: f64,
        horizon: f64,
        soles: &[Placement; 2],
        wrench_meas: &[Vector6<f64>; 2],
    ) -> Result<(ContactState, ComTarget, Vector3<f64>), ControlFault> {
        let mut com_ref = law::com_reference(&self.cfg.com_reference, &self.com0, t + horizon);
        let mut com_ref_now = if horizon > 0.0 {
            law::com_reference(&self.cfg.com_reference, &self.com0, t)[0]
        } else {
            com_ref[0]
        };
        let feet = [0, 1].map(|foot| {
            let (normal_force, cop) = law::center_of_pressure(&wrench_meas[foot], &soles[foot]);
            let cop = if normal_force > 1.0 { cop } else { [0.0; 2] };
            sequence::FootObservation {
                sole: soles[foot],
                normal_force,
                cop,
            }
        });
        self.out.walk.command = None;
        let plan = match self.gait.as_mut() {
            Some(gait) => {
                let outcome = |r: Result<_, _>| match r {
                    Ok(report) => WalkCommandOutcome::Taken(report),
                    Err(e) => WalkCommandOutcome::Refused(e),
                };
                // The walk plan's commands that are due (validated when loaded), then one
                // from outside. A command the planner cannot take leaves the walk as it is.
                while let Some(e) = self.cfg.walk_plan.get(self.walk_next).filter(|e| t >= e.at_s) {
                    if let Ok(cmd) = e.command() {
                        self.out.walk.command = Some(outcome(gait.command(cmd, &feet, com_ref[0].xy())));
                    }
                    self.walk_next += 1;
                }
                if let Some(cmd) = self.walk_request.take() {
                    self.out.walk.command = Some(outcome(gait.command(cmd, &feet, com_ref[0].xy())));
                }
                // Push recovery: standing on both feet (none released by the standing plan),
                // a DCM out of the two feet's support by the trigger margin is caught by a
                // step (`recover` takes it only while the walk stands); walking, the step
                // adjustment judges the swing by the same estimate. The margins, CoM and
                // DCM are the last tick's.
                let recovery = self.cfg.walk.as_ref().and_then(|w| w.recovery);
                self.out.walk.recovery = None;
                if let Some(rc) = recovery {
                    let both_down =
                        self.plan.state().swing.is_none() && self.plan.state().in_contact == [true; 2];
                    if both_down && self.out.capture.two_feet < -rc.trigger_margin {
                        self.out.walk.recovery = gait.recover(&feet, self.out.com.xy(), self.out.walk.dcm);
                        if self.out.walk.recovery.is_some() {
                            self.plan.reset();
                        }
                    }
                    gait.observe(self.out.walk.dcm, self.out.com.xy());
                }
                let mut state = *gait.update(t, &feet, &com_ref[0]);
                self.out.walk.followed = gait.footsteps_followed();
                if recovery.is_some() && gait.stage() == walking::Stage::Standing {
                    // Standing, the standing plan holds the contacts (a foot the capture
                    // point releases included), on the walk's CoM reference.
                    self.plan.set_capture_margins(self.out.capture);
                    let offset = state.com_offset;
                    state = *self.plan.update(t, &feet, &com_ref[0]);
                    for k in 0..3 {
                        state.com_offset[k] += offset[k];
                    }
                }
                if let Some(r) = gait.take_deferred_report() {
                    self.out.walk.command = Some(outcome(r));
                }
                let up = gait.upcoming();
                let w = &mut self.out.walk;
                w.remaining = up.len();
                w.upcoming_len = up.len().min(UPCOMING_FOOTSTEPS);
                w.upcoming[..w.upcoming_len].copy_from_slice(&up[..w.upcoming_len]);
                state
            }
            None => {
                if self.walk_request.take().is_some() {
                    self.out.walk.command = Some(WalkCommandOutcome::NoWalk);
                }
                self.plan.set_capture_margins(self.out.capture);
                *self.plan.update(t, &feet, &com_ref[0])
            }
        };
        for k in 0..3 {
            com_ref[k] += plan.com_offset[k];
        }
        com_ref_now += plan.com_offset[0];
        if self.cfg.distribution.solver == config::DistributionSolver::Qp {
            for foot in 0..2 {
                let [floor, ceiling] = self.user_bounds[foot];
                self.distribution
                    .set_normal_force_bounds(foot, floor, ceiling.min(plan.ceiling[foot]))?;
            }
        }
        Ok((plan, com_ref, com_ref_now))
    }

    /// Task 1: the momentum rate `Ḣ*` (3) and the contact wrenches `f*` that realise it
    /// (4), (6), with the infeasibility clock; the momentum quantities go to the outputs.
    /// Returns `f*` and the verdict on it (a fault that stops the tick, or none).
    fn momentum_task(
        &mut self,
        dt: f64,
        horizon: f64,
        soles: &[Placement; 2],
        wrench_meas: &[Vector6<f64>; 2],
        com_ref: &[Vector3<f64>; 3],
        com_ref_now: Vector3<f64>,
    ) -> Result<([Vector6<f64>; 2], Verdict), ControlFault> {
        // `data` holds the kinematics of the predicted state (`odometry`): `x`, `H` are
        // those of `horizon` after the state read.
        let (com, measured) = (self.data.com, self.data.hg);
        let momentum = self.filtered_momentum(&measured, dt);
        let model = &self.model;
        let g = model.gravity();
        let k_r = &self.cfg.gains.base_orientation_stiffness;
        for k in 0..3 {
            // With heading feedback (K_R about z), ∫L_z dt is not integrated: it is the
            // whole body's turn since take-over times its inertia, and an integral pulling
            // it back to zero fights the heading reference, which turns with the feet
            // (measured: every quarter turn stopped 5.5° short, the two in balance). The
            // tilt's reference does not move, so x and y keep their integral.
            if k != 2 || k_r[2] == 0.0 {
                self.ang_integral[k] += momentum[3 + k] * dt;
            }
        }
        let mass = model.total_mass();
        let mut hdot = law::momentum_rate_reference(
            &self.cfg.gains,
            mass,
            &com,
            &momentum,
            &self.ang_integral,
            com_ref,
        );
        if k_r.iter().any(|&k| k > 0.0) {
            let q = &self.q;
            let r = quaternion_xyzw_to_rotation([q[3], q[4], q[5], q[6]]);
            let r_ref = law::heading_reference(&self.base_rotation0, soles, &self.sole_rotations0);
            let e = law::orientation_error(&r, &r_ref);
            for k in 0..3 {
                hdot[3 + k] -= k_r[k] * e[k];
            }
        }
        let a = law::wrench_map(&soles[0].translation, &soles[1].translation, &com);
        let fg = law::gravity_wrench(mass, &g);
        let limits = &self.cfg.distribution;
        let status = match limits.solver {
            config::DistributionSolver::Qp => *self.distribution.solve(&a, soles, &hdot, &fg)?,
            config::DistributionSolver::Pseudoinverse => {
                let f = law::distribute_wrenches(&a, limits.moment_weight, &hdot, &fg)
                    .ok_or(ControlFault::SingularDistribution)?;
                DistributionStatus {
                    wrenches: f,
                    residual: a[0] * f[0] + a[1] * f[1] + fg - hdot,
                    ..DistributionStatus::default()
                }
            }
        };
        let f_star = status.wrenches;
        let (contact, cop_ref) = law::check_contact_wrenches(&f_star, soles, limits);
        // The QP's f* is inside the cones by construction; the pseudoinverse's may not be.
        let mut verdict = match limits.solver {
            config::DistributionSolver::Qp => Ok(()),
            config::DistributionSolver::Pseudoinverse => contact.map_err(ControlFault::Infeasible),
        };
        let (_, cop_meas) = law::check_contact_wrenches(wrench_meas, soles, limits);
        if status.infeasible {
            self.saturated_s += dt;
            if self.saturated_s > limits.max_saturation_s {
                verdict = Err(ControlFault::MomentumRateInfeasible {
                    seconds: self.saturated_s,
                });
            }
        } else {
            self.saturated_s = 0.0;
        }
        let (q, out) = (&self.q, &mut self.out);
        out.momentum_rate_residual = status.residual;
        out.distribution = status;
        // The estimate at the state's time (the prediction moved `q` by `h ν`, and the CoM
        // with it by `h ẋ` to first order).
        out.com = com - self.data.vcom * horizon;
        out.com_velocity = self.data.vcom;
        out.com_ref = com_ref_now;
        let w2 = self.omega * self.omega;
        out.walk.dcm = (out.com + out.com_velocity / self.omega).xy();
        out.walk.dcm_ref = (com_ref[0] + com_ref[1] / self.omega).xy();
        out.walk.cmp_ref = (com_ref[0] - com_ref[2] / w2).xy();
        let rects = [limits.support_rectangle(0), limits.support_rectangle(1)];
        out.capture = capture::capture_margins(&out.walk.dcm, soles, &rects);
        // The estimate, unfiltered (the law fed back the filtered one).
        out.momentum = measured;
        out.momentum_rate_ref = hdot;
        out.wrench_ref = f_star;
        out.wrench_meas = *wrench_meas;
        out.cop_ref = cop_ref;
        out.cop_meas = cop_meas;
        let q = if horizon > 0.0 { &self.q_estimate } else { q };
        out.base_position = Vector3::new(q[0], q[1], q[2]);
        out.base_orientation_xyzw = [q[3], q[4], q[5], q[6]];
        Ok((f_star, verdict))
    }

    /// Equation (20): the momentum the momentum task feeds back, low-passed at a fixed
    /// bandwidth (exact first-order discretisation over the measured `dt`), or as measured
    /// when `estimator.momentum_filter_time_constant_s` is 0.
    fn filtered_momentum(&mut self, measured: &Vector6<f64>, dt: f64) -> Vector6<f64> {
        let tau = self.cfg.estimator.momentum_filter_time_constant_s;
        if tau <= 0.0 {
            return *measured;
        }
        let h = match self.momentum_filtered {
            Some(h) => h + (measured - h) * (1.0 - (-dt / tau).exp()),
            None => *measured,
        };
        self.momentum_filtered = Some(h);
        h
    }

    /// The feet's rows of the top task: a foot in contact must not accelerate; the swing
    /// foot follows its reference (docs/control-law.md, (8)).
    fn foot_tasks(&mut self, plan: &ContactState, soles: &[Placement; 2]) -> [Option<Vector6<f64>>; 2] {
        let mut foot_tasks = [None; 2];
        self.out.swing_acceleration = Vector6::zeros();
        for foot in 0..2 {
            if plan.in_contact[foot] {
                foot_tasks[foot] = Some(Vector6::zeros());
            } else if plan.swing == Some(foot) {
                let vel = jacobian_times(&self.jac[foot], &self.v);
                let a = sequence::swing_acceleration(
                    &self.cfg.sequence.swing_gains,
                    &plan.swing_ref,
                    &soles[foot],
                    &vel,
                );
                self.out.swing_acceleration = a;
                foot_tasks[foot] = Some(a);
            }
        }
        foot_tasks
    }

    /// Tasks 2 and 3: torques realising `f*` (2), posture in the null space (7), into
    /// `out.tau_law`. The odometry's ccrba left the kinematics of `q` in `data`, for both.
    fn torques(
        &mut self,
        inputs: &Inputs,
        foot_tasks: &[Option<Vector6<f64>>; 2],
        f_star: &[Vector6<f64>; 2],
    ) -> Result<(), ControlFault> {
        // The odometry's ccrba left the composite inertias of these kinematics in `data`.
        crba_from_composite_inertias(&self.model, &mut self.data);
        nonlinear_effects_from_kinematics(&self.model, &mut self.data, &self.v);
        law::posture_reference(
            &self.posture_gains,
            &self.q[7..],
            inputs.joint_velocities,
            &self.posture_ref,
            &mut self.posture_acc,
        );
        let tasks = Tasks {
            jac: &self.jac,
            jdv: &self.jdv,
            foot_tasks,
            f_star,
            posture_acc: &self.posture_acc,
            sqrt_w: &self.posture_sqrt_weights,
        };
        self.hierarchy.solve(
            &self.model,
            &mut self.data,
            &tasks,
            &self.cfg.regularisation,
            &mut self.out.tau_law,
        )
    }

    /// The output stage: blend in from the robot's own torques, feed the joints' friction
    /// forward, saturate (magnitude and rate).
    fn output_stage(&mut self, inputs: &Inputs, t: f64, dt: f64) -> Result<(), ControlFault> {
        let blend = if self.cfg.blend_s > 0.0 {
            (t / self.cfg.blend_s).clamp(0.0, 1.0)
        } else {
            1.0
        };
        // Smoothstep: the blend's rate is zero at both ends, so the switch does not jolt.
        let beta = blend * blend * (3.0 - 2.0 * blend);
        // The law acts at full gain from the first tick; what fades out is the difference
        // between the measured torques at start and the law's first torques. Mixing the
        // two torques instead ((1 − β) τ_m + β τ_law) scales every feedback gain by β,
        // and a posture mode (base pitching, torso folding, CoM still) grew through the
        // window: over YARP it took half the take-overs past the torso's limit
        // (docs/control-law.md, *Output stage*).
        let first = !self.offset_set;
        for i in 0..self.n {
            // The joint's viscous friction, fed forward: what the joint must produce for the
            // law's torque to reach the links.
            let target = self.out.tau_law[i] + self.friction[i] * inputs.joint_velocities[i];
            if first {
                self.blend_offset[i] = self.tau_start[i] - target;
            }
            self.out.tau[i] = target + (1.0 - beta) * self.blend_offset[i];
        }
        self.offset_set = true;
        // A recovery step sheds a foot's load in a tenth of a second: its own rate limit.
        let recovery_rate = match (&self.gait, self.cfg.walk.as_ref().and_then(|w| w.recovery)) {
            (Some(g), Some(rc)) if g.recovering() && rc.torque_rate_limit > 0.0 => Some(rc.torque_rate_limit),
            _ => None,
        };
        self.out.saturated = law::saturate(
            &mut self.out.tau,
            &self.tau_prev,
            &self.limits,
            recovery_rate.unwrap_or(self.cfg.torque_rate_limit),
            dt.max(1e-4),
        );
        if let Some(i) = self.out.tau.iter().position(|x| !x.is_finite()) {
            return Err(ControlFault::NonFiniteOutput(i));
        }
        self.tau_prev.copy_from_slice(&self.out.tau);
        self.out.blend = blend;
        Ok(())
    }

    /// The model state of the last tick: `q` (base from the estimator) and `ν` (body base
    /// convention), for tests and diagnostics.
    pub fn state(&self) -> (&[f64], &[f64]) {
        (&self.q, &self.v)
    }

    /// Stacked sole Jacobians and `J̇ν` of the last tick (left rows first).
    pub fn contact_jacobians(&self) -> (&[DMatrix<f64>; 2], &[Vector6<f64>; 2]) {
        (&self.jac, &self.jdv)
    }

    /// The null-space projector `N_Λ = I − Λᵀ(ΛΛᵀ)⁻¹Λ` of the last tick (n × n). A
    /// diagnostic: it allocates, and the tick itself never forms it.
    pub fn null_space_projector(&self) -> Mat<f64> {
        use faer::linalg::solvers::Solve;
        let lam = self.force_task_matrix();
        let k = lam * lam.transpose();
        let p = k
            .llt(faer::Side::Lower)
            .map_or_else(|_| Mat::zeros(lam.nrows(), self.n), |f| f.solve(lam));
        Mat::<f64>::identity(self.n, self.n) - lam.transpose() * p
    }

    /// `Λ = J M⁻¹ S` of the last tick (c × n): the rows of the feet in the top task, those
    /// in contact and the swing foot, left first (12 rows with two feet, 6 with one).
    pub fn force_task_matrix(&self) -> faer::MatRef<'_, f64> {
        self.hierarchy.force_task_matrix()
    }
}

fn check_inputs(inputs: &Inputs, n: usize) -> Result<(), ControlFault> {
    let fields: [(&'static str, &[f64]); 5] = [
        ("joint_positions", inputs.joint_positions),
        ("joint_velocities", inputs.joint_velocities),
        ("joint_torques", inputs.joint_torques),
        ("ft_left", &inputs.ft_left),
        ("ft_right", &inputs.ft_right),
    ];
    for (field, values) in fields {
        if let Some(index) = values.iter().position(|x| !x.is_finite()) {
            return Err(ControlFault::NonFiniteInput { field, index });
        }
    }
    assert!(
        inputs.joint_positions.len() == n
            && inputs.joint_velocities.len() == n
            && inputs.joint_torques.len() == n,
        "inputs must have one entry per controlled joint ({n})"
    );
    if !inputs.time.is_finite() {
        return Err(ControlFault::NonFiniteInput {
            field: "time",
            index: 0,
        });
    }
    Ok(())
}

/// `J ν` for a 6-row Jacobian, without allocating.
fn jacobian_times(jac: &DMatrix<f64>, v: &[f64]) -> Vector6<f64> {
    let mut out = Vector6::zeros();
    for (k, vk) in v.iter().enumerate() {
        for r in 0..6 {
            out[r] += jac[(r, k)] * vk;
        }
    }
    out
}

/// The torque limit of every joint, N·m, in model joint order: the configuration's, else
/// the model's effort limit where it is plausible, else the configured default.
fn torque_limits(model: &Model, cfg: &ControlConfig) -> Result<Vec<f64>, SetupError> {
    for name in cfg.torque_limits.keys() {
        if model.joint_index(name).is_none() {
            return Err(SetupError::UnknownJoint {
                key: "control.torque_limits",
                name: name.clone(),
            });
        }
    }
    Ok((0..model.njoints())
        .map(|i| {
            let name = &model.joint_names()[i];
            cfg.torque_limits.get(name).copied().unwrap_or_else(|| {
                let e = model.joint_limits(i).effort;
                if e.is_finite() && e > 0.0 && e < 1000.0 {
                    e
                } else {
                    cfg.default_torque_limit
                }
            })
        })
        .collect())
}

/// The joints from the base to each sole, base first (model joint order), when each leg
/// has exactly six.
fn leg_joints(model: &Model, soles: [FrameId; 2]) -> Option<[[usize; 6]; 2]> {
    let mut legs = [[0; 6]; 2];
    for (foot, &frame) in soles.iter().enumerate() {
        let mut chain = Vec::new();
        let mut b = model.frame(frame).body;
        while b != 0 {
            chain.push(b - 1);
            b = model.parent(b);
        }
        chain.reverse();
        legs[foot] = chain.try_into().ok()?;
    }
    Some(legs)
}

/// `√wᵢ` of the posture weights in model joint order (1 where none is configured).
fn posture_sqrt_weights(model: &Model, cfg: &ControlConfig) -> Result<Vec<f64>, SetupError> {
    let mut sqrt_w = vec![1.0; model.njoints()];
    for (name, &w) in &cfg.gains.posture_weights {
        let i = model.joint_index(name).ok_or_else(|| SetupError::UnknownJoint {
            key: "control.gains.posture_weights",
            name: name.clone(),
        })?;
        sqrt_w[i] = w.sqrt();
    }
    Ok(sqrt_w)
}
