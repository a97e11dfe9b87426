//! The iCub balancing law, pure: no I/O, no clocks, no threads.
//!
//! A two-level hierarchy (docs/control-law.md derives it; the equation numbers are
//! that page's): the contact wrenches `f*` realise a desired rate of change of the
//! centroidal momentum (3)–(6); the joint torques realise `f*` (2); a posture task (7)
//! acts in the null space of the force task. [`Controller::new`] allocates everything;
//! [`Controller::update`] does one tick and allocates nothing (see `tests/alloc.rs`).
//!
//! The hierarchy never inverts the mass matrix, and densely factors only its 6 × 6 base
//! block. With `M = LᵀL`
//! Featherstone's tree-sparse factor (`wbc_dynamics::cholesky`: no fill-in, a quarter of a
//! dense factor's work on the iCub), `M⁻¹ = L⁻¹L⁻ᵀ`; with `M_bb`, `M_bj`, `M_jj` the base,
//! coupling and joint blocks of `M` and `G = SᵀM⁻¹S`, `G⁻¹ = M_jj − M_jb M_bb⁻¹ M_bj` (the
//! Schur complement of the base block):
//!
//! * `Λᵀ = SᵀM⁻¹J_cᵀ = Sᵀ L⁻¹P` with `P = L⁻ᵀJ_cᵀ`: two tree-sparse solves with 12
//!   right-hand sides; and `J_c M⁻¹ y = Pᵀ L⁻ᵀy` for any `y`;
//! * force task: `Λ† = Λᵀ(ΛΛᵀ)⁻¹`;
//! * posture task: `N_Λ B†r` with `B = G N_Λ` is the `τ'` that minimises `‖Gτ' − r‖` over
//!   the null space `Λτ' = 0` (G is positive definite, so the minimiser is unique). With
//!   `u = Gτ'` the constraint reads `C u = 0`, `C = ΛG⁻¹`. As `SᵀM⁻¹ = G [−M_jb M_bb⁻¹, I]`,
//!   `Cᵀ = J_jᵀ − M_jb M_bb⁻¹ J_bᵀ`: the contact Jacobian's joint part with the base's
//!   reaction eliminated, a 6 × 6 solve away. So `u = r − Cᵀ(CCᵀ)⁻¹C r` and
//!   `τ' = G⁻¹u = M_jj u − M_jb M_bb⁻¹ M_bj u`. On the standing iCub cond(C) ≈ 40
//!   (cond(Λ) ≈ 670), so this is as accurate as it is cheap: it needs no null-space basis
//!   (a QR of Λᵀ costs more than the rest of the hierarchy in faer at this size).
//!
//! The 12 × 12 Gram matrices `ΛΛᵀ` and `CCᵀ`, their Cholesky factors and solves are faer's.
//!
//! Damping, where configured, is Tikhonov's, relative to the mean eigenvalue of the Gram
//! matrix it is added to ([`config::Regularisation`]).

pub mod config;
pub mod cwc;
pub mod distribution;
pub mod estimator;
pub mod law;
pub mod qp;
pub mod sequence;

use dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::{Accum, Mat, Par};
use nalgebra::{DMatrix, SMatrix, Vector3, Vector6};
use wbc_dynamics::cholesky::{ltl_solve, ltl_solve_transposed, mass_matrix_ltl};
use wbc_dynamics::spatial::{Inertia, Placement};
use wbc_dynamics::{
    ccrba, crba_from_kinematics, frame_classical_acceleration_bias, frame_jacobian, frame_placement,
    nonlinear_effects_from_kinematics, Data, FrameId, Model,
};

pub use config::ControlConfig;
pub use distribution::{ContactDistribution, DistributionError, DistributionStatus};
pub use estimator::{Estimator, EstimatorConfig, EstimatorFlags, ImuSample};
pub use law::ContactViolation;
pub use sequence::{ContactPlan, ContactState, Phase, SequenceConfig};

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
    #[error("torque limit for `{0}`, which the controlled model does not have")]
    UnknownJoint(String),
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
    /// Seconds since start.
    pub time: f64,
}

/// Preallocated buffers of the hierarchy (nv = n + 6 DOF, c = 12 contact rows).
struct Workspace {
    /// Rows of `P = L⁻ᵀJ_cᵀ`, then of `Q = L⁻¹P`, one block of c per DOF; Q's blocks
    /// 6.. are the columns of `Λ` (so `Λ` is a c × n column-major matrix from block 6).
    pq: Vec<[f64; C]>,
    /// Rows of `Cᵀ`, one block of c per joint: the columns of `C` (c × n).
    ct: Vec<[f64; C]>,
    /// `ΛΛᵀ (+ δI)` and its Cholesky factor (c × c, lower).
    kk: Mat<f64>,
    /// `CCᵀ (+ δI)` and its Cholesky factor (c × c, lower).
    kc: Mat<f64>,
    /// `w = L⁻ᵀ(h − J_cᵀf*)` (nv).
    w: Vec<[f64; 1]>,
    /// nv scratch.
    x: Vec<[f64; 1]>,
    /// c scratch.
    vc: Vec<f64>,
    /// `r`, then `u` (n).
    r: Vec<f64>,
    /// faer's scratch for the 12 × 12 factors and solves.
    mem: MemBuffer,
    /// Rows of the top task in the last tick (6 per foot in it).
    rows: usize,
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
    /// `√wᵢ` of the posture weights, in model joint order.
    posture_sqrt_weights: Vec<f64>,
    n: usize,
    q: Vec<f64>,
    v: Vec<f64>,
    jac: [DMatrix<f64>; 2],
    jdv: [Vector6<f64>; 2],
    estimator: Estimator,
    posture_ref: Vec<f64>,
    posture_acc: Vec<f64>,
    com0: Vector3<f64>,
    ang_integral: Vector3<f64>,
    t0: f64,
    last_time: f64,
    /// How long `Ḣ*` has been infeasible without a break, s.
    saturated_s: f64,
    distribution: ContactDistribution,
    /// Normal-force bounds set through [`Controller::set_normal_force_bounds`]; the plan's
    /// ceilings apply below them.
    user_bounds: [[f64; 2]; 2],
    plan: ContactPlan,
    tau_start: Vec<f64>,
    tau_prev: Vec<f64>,
    started: bool,
    ws: Workspace,
    out: Outputs,
}

const C: usize = 12;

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
        for name in cfg.torque_limits.keys() {
            if model.joint_index(name).is_none() {
                return Err(SetupError::UnknownJoint(name.clone()));
            }
        }
        if n < C {
            return Err(SetupError::Invalid(format!(
                "the controlled model has {n} joints; two 6-D contacts need at least {C}"
            )));
        }
        cfg.validate_law()
            .map_err(|e| SetupError::Invalid(e.to_string()))?;
        let limits = (0..n)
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
            .collect();
        let friction_scale = cfg.friction_compensation;
        let friction = (0..n).map(|i| friction_scale * model.joint_damping(i)).collect();
        let mut posture_sqrt_weights = vec![1.0; n];
        for (name, &w) in &cfg.gains.posture_weights {
            let i = model
                .joint_index(name)
                .ok_or_else(|| SetupError::UnknownJoint(name.clone()))?;
            posture_sqrt_weights[i] = w.sqrt();
        }
        let par = Par::Seq;
        let req = StackReq::any_of(&[
            llt::factor::cholesky_in_place_scratch::<f64>(C, par, Default::default()),
            llt::solve::solve_in_place_scratch::<f64>(C, 1, par),
        ]);
        let ws = Workspace {
            pq: vec![[0.0; C]; nv],
            ct: vec![[0.0; C]; n],
            kk: Mat::zeros(C, C),
            kc: Mat::zeros(C, C),
            w: vec![[0.0]; nv],
            x: vec![[0.0]; nv],
            vc: vec![0.0; C],
            r: vec![0.0; n],
            mem: MemBuffer::new(req),
            rows: C,
        };
        let out = Outputs {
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
            swing_acceleration: Vector6::zeros(),
            time: 0.0,
        };
        let weight = model.total_mass() * model.gravity().norm();
        let plan = ContactPlan::new(&cfg.sequence, cfg.distribution.max_normal_force, weight);
        let support = match cfg.support {
            config::Support::Left => 0,
            config::Support::Right => 1,
        };
        let estimator = Estimator::new(&model, &cfg.estimator, soles, support)?;
        Ok(Self {
            data: Data::new(&model),
            q: model.neutral(),
            v: vec![0.0; nv],
            jac: [DMatrix::zeros(6, nv), DMatrix::zeros(6, nv)],
            jdv: [Vector6::zeros(); 2],
            estimator,
            posture_ref: vec![0.0; n],
            posture_acc: vec![0.0; n],
            com0: Vector3::zeros(),
            ang_integral: Vector3::zeros(),
            t0: 0.0,
            last_time: 0.0,
            saturated_s: 0.0,
            distribution: ContactDistribution::new(&cfg.distribution),
            user_bounds: [[
                cfg.distribution.min_normal_force,
                cfg.distribution.max_normal_force,
            ]; 2],
            plan,
            tau_start: vec![0.0; n],
            tau_prev: vec![0.0; n],
            started: false,
            model,
            cfg,
            soles,
            fts,
            support,
            foot_below_ft,
            limits,
            friction,
            posture_sqrt_weights,
            n,
            ws,
            out,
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

    /// The contact plan (its configuration and state).
    pub fn plan(&self) -> &ContactPlan {
        &self.plan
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
            .estimate(model, data, s, ds, imu, &mut self.q, &mut self.v);
        ccrba(&self.model, &mut self.data, &self.q, &self.v);
        self.com0 = self.data.com;
        self.posture_ref.copy_from_slice(inputs.joint_positions);
        self.ang_integral = Vector3::zeros();
        self.t0 = inputs.time;
        self.last_time = inputs.time;
        self.saturated_s = 0.0;
        self.plan.reset();
        self.tau_start.copy_from_slice(inputs.joint_torques);
        self.tau_prev.copy_from_slice(inputs.joint_torques);
        self.started = true;
        Ok(())
    }

    /// One tick of the law. Allocation-free.
    pub fn update(&mut self, inputs: &Inputs) -> Result<&Outputs, ControlFault> {
        if !self.started {
            return Err(ControlFault::NotStarted);
        }
        check_inputs(inputs, self.n)?;
        let dt = (inputs.time - self.last_time).max(0.0);
        self.last_time = inputs.time;
        let t = inputs.time - self.t0;
        self.estimator.estimate(
            &self.model,
            &mut self.data,
            inputs.joint_positions,
            inputs.joint_velocities,
            inputs.imu.as_ref(),
            &mut self.q,
            &mut self.v,
        );

        let model = &self.model;
        let (q, v) = (&self.q, &self.v);
        ccrba(model, &mut self.data, q, v);
        let com = self.data.com;
        let momentum = self.data.hg;
        let mut soles = [Placement::IDENTITY; 2];
        for foot in 0..2 {
            soles[foot] = frame_placement(model, &self.data, self.soles[foot]);
            frame_jacobian(model, &self.data, self.soles[foot], &mut self.jac[foot]);
            self.jdv[foot] = frame_classical_acceleration_bias(model, &self.data, self.soles[foot]).to_vec6();
        }
        // Measured contact wrenches, for telemetry and the checks of the daemon.
        let g = model.gravity();
        let mut wrench_meas = [Vector6::zeros(); 2];
        for foot in 0..2 {
            let x_ft = frame_placement(model, &self.data, self.fts[foot]);
            let below = &self.foot_below_ft[foot];
            let com_w = x_ft.transform_point(&below.com());
            let ft = if foot == 0 {
                &inputs.ft_left
            } else {
                &inputs.ft_right
            };
            wrench_meas[foot] = law::contact_wrench_from_ft(ft, &x_ft, &soles[foot], below.mass, &com_w, &g);
        }

        // The contact plan: which feet are in J_c, which one swings, the CoM offset.
        let mut com_ref = law::com_reference(&self.cfg.com_reference, &self.com0, t);
        let feet = [0, 1].map(|foot| sequence::FootObservation {
            sole: soles[foot],
            normal_force: law::center_of_pressure(&wrench_meas[foot], &soles[foot]).0,
        });
        let plan = *self.plan.update(t, &feet, &com_ref[0]);
        for k in 0..3 {
            com_ref[k] += plan.com_offset[k];
        }
        if self.cfg.distribution.solver == config::DistributionSolver::Qp {
            for foot in 0..2 {
                let [floor, ceiling] = self.user_bounds[foot];
                self.distribution
                    .set_normal_force_bounds(foot, floor, ceiling.min(plan.ceiling[foot]))?;
            }
        }

        self.estimator.set_anchor_candidates(plan.in_contact);
        self.estimator.observe_contacts(&wrench_meas, &soles);
        self.out.estimator = self.estimator.flags();

        // Task 1: momentum rate (3) through the contact wrenches (4), (6).
        self.ang_integral += momentum.fixed_rows::<3>(3) * dt;
        let mass = model.total_mass();
        let hdot = law::momentum_rate_reference(
            &self.cfg.gains,
            mass,
            &com,
            &momentum,
            &self.ang_integral,
            &com_ref,
        );
        let a = law::wrench_map(&soles[0].translation, &soles[1].translation, &com);
        let fg = law::gravity_wrench(mass, &g);
        let limits = &self.cfg.distribution;
        let status = match limits.solver {
            config::DistributionSolver::Qp => *self.distribution.solve(&a, &soles, &hdot, &fg)?,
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
        let (contact, cop_ref) = law::check_contact_wrenches(&f_star, &soles, limits);
        // The QP's f* is inside the cones by construction; the pseudoinverse's may not be.
        let mut verdict = match limits.solver {
            config::DistributionSolver::Qp => Ok(()),
            config::DistributionSolver::Pseudoinverse => contact.map_err(ControlFault::Infeasible),
        };
        let (_, cop_meas) = law::check_contact_wrenches(&wrench_meas, &soles, limits);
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
        self.out.momentum_rate_residual = status.residual;
        self.out.distribution = status;
        self.out.com = com;
        self.out.com_velocity = self.data.vcom;
        self.out.com_ref = com_ref[0];
        self.out.momentum = momentum;
        self.out.momentum_rate_ref = hdot;
        self.out.wrench_ref = f_star;
        self.out.wrench_meas = wrench_meas;
        self.out.cop_ref = cop_ref;
        self.out.cop_meas = cop_meas;
        self.out.base_position = Vector3::new(q[0], q[1], q[2]);
        self.out.base_orientation_xyzw = [q[3], q[4], q[5], q[6]];
        self.out.contact = plan;
        self.out.sole_positions = [soles[0].translation, soles[1].translation];
        self.out.time = t;
        verdict?;

        // The feet's rows of the top task: a foot in contact must not accelerate; the
        // swing foot follows its reference (docs/control-law.md, (8)).
        let mut foot_tasks = [None; 2];
        self.out.swing_acceleration = Vector6::zeros();
        for foot in 0..2 {
            if plan.in_contact[foot] {
                foot_tasks[foot] = Some(Vector6::zeros());
            } else if plan.swing == Some(foot) {
                let vel = jacobian_times(&self.jac[foot], v);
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

        // Tasks 2 and 3: torques realising f* (2), posture in the null space (7).
        // ccrba above left the kinematics of q in data, for both.
        crba_from_kinematics(model, &mut self.data);
        nonlinear_effects_from_kinematics(model, &mut self.data, v);
        law::posture_reference(
            &self.cfg.gains,
            inputs.joint_positions,
            inputs.joint_velocities,
            &self.posture_ref,
            &mut self.posture_acc,
        );
        hierarchy(
            &mut self.ws,
            model,
            &mut self.data,
            &self.jac,
            &self.jdv,
            &foot_tasks,
            &f_star,
            &self.posture_acc,
            &self.posture_sqrt_weights,
            &self.cfg.regularisation,
            &mut self.out.tau_law,
        )?;

        // Output stage: blend in from the robot's own torques, then saturate.
        let blend = if self.cfg.blend_s > 0.0 {
            (t / self.cfg.blend_s).clamp(0.0, 1.0)
        } else {
            1.0
        };
        // Smoothstep: the blend's rate is zero at both ends, so the switch does not jolt.
        let beta = blend * blend * (3.0 - 2.0 * blend);
        for i in 0..self.n {
            // The joint's viscous friction, fed forward: what the joint must produce for the
            // law's torque to reach the links.
            let target = self.out.tau_law[i] + self.friction[i] * inputs.joint_velocities[i];
            self.out.tau[i] = (1.0 - beta) * self.tau_start[i] + beta * target;
        }
        self.out.saturated = law::saturate(
            &mut self.out.tau,
            &self.tau_prev,
            &self.limits,
            self.cfg.torque_rate_limit,
            dt.max(1e-4),
        );
        if let Some(i) = self.out.tau.iter().position(|x| !x.is_finite()) {
            return Err(ControlFault::NonFiniteOutput(i));
        }
        self.tau_prev.copy_from_slice(&self.out.tau);
        self.out.blend = blend;
        Ok(&self.out)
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
        rows_view(&self.ws.pq[6..], self.ws.rows)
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

/// Equations (2) and (7): `τ = Λ†(J_c M⁻¹(h − J_cᵀf*) − J̇_cν) + N_Λ τ₀` with
/// `τ₀ = B†(s̈* − SᵀM⁻¹(Sτ_f + J_cᵀf* − h))`, `B = SᵀM⁻¹S N_Λ`, computed through the
/// factorisations of the module documentation. `data` holds the mass matrix and `h` of
/// this tick.
#[allow(clippy::too_many_arguments)]
fn hierarchy(
    ws: &mut Workspace,
    model: &Model,
    data: &mut Data,
    jac: &[DMatrix<f64>; 2],
    jdv: &[Vector6<f64>; 2],
    foot_tasks: &[Option<Vector6<f64>>; 2],
    f_star: &[Vector6<f64>; 2],
    posture_acc: &[f64],
    sqrt_w: &[f64],
    reg: &config::Regularisation,
    tau: &mut [f64],
) -> Result<(), ControlFault> {
    let stack = MemStack::new(&mut ws.mem);
    // The task's feet, packed: rows 6k..6k+6 of every C-block are the k-th of them; the
    // entries past c stay zero and cost only the arithmetic on zeros.
    let mut feet = [0usize; 2];
    let mut nfeet = 0;
    for (foot, task) in foot_tasks.iter().enumerate() {
        if task.is_some() {
            feet[nfeet] = foot;
            nfeet += 1;
        }
    }
    let feet = &feet[..nfeet];
    let c = 6 * nfeet;
    if c == 0 {
        return Err(ControlFault::NoContact);
    }
    ws.rows = c;

    mass_matrix_ltl(model, data).map_err(|_| ControlFault::NotPositiveDefinite("mass matrix"))?;
    let (m, l, h) = (&data.mass_matrix, &data.mass_ltl, &data.nle);

    // P = L⁻ᵀ J_cᵀ (row k of J_cᵀ is column k of the task feet's sole Jacobians).
    for (k, row) in ws.pq.iter_mut().enumerate() {
        row.fill(0.0);
        for (slot, &foot) in feet.iter().enumerate() {
            row[6 * slot..6 * slot + 6].copy_from_slice(jac[foot].fixed_view::<6, 1>(0, k).as_slice());
        }
    }
    ltl_solve_transposed(l, &mut ws.pq);
    // Force task right-hand side: J_c M⁻¹(h − J_cᵀ f*) − J̇ν = Pᵀw − J̇ν.
    let w = ws.w.as_flattened_mut();
    bias_minus_contact_forces(w, h, jac, f_star);
    ltl_solve_transposed(l, &mut ws.w);
    combine_rows(&ws.pq, ws.w.iter().map(|wk| wk[0]), &mut ws.vc);
    // A foot in contact must not accelerate (its task is 0); the swing foot's is its
    // reference's: J ν̇ + J̇ν = a*.
    for (slot, &foot) in feet.iter().enumerate() {
        let target = foot_tasks[foot].unwrap_or_default();
        for r in 0..6 {
            ws.vc[6 * slot + r] += target[r] - jdv[foot][r];
        }
    }
    // Q = L⁻¹P, whose joint rows are Λᵀ.
    ltl_solve(l, &mut ws.pq);
    let lam = rows_view(&ws.pq[6..], c);

    // K = ΛΛᵀ. Its Cholesky pivots are Λ's singular-value spread: a small one means a
    // leg at a singularity.
    factor_gram(&mut ws.kk, lam, reg.force_task, "force task matrix ΛΛᵀ", stack)?;
    let (mut dmin, mut dmax) = (f64::INFINITY, 0.0f64);
    for i in 0..c {
        let d = ws.kk[(i, i)] * ws.kk[(i, i)];
        dmin = dmin.min(d);
        dmax = dmax.max(d);
    }
    if dmin.is_nan() || dmin < reg.force_task_rank_tolerance * dmax {
        return Err(ControlFault::RankDeficient { ratio: dmin / dmax });
    }
    // τ_f = Λᵀ K⁻¹ rhs.
    gram_solve(&ws.kk, &mut ws.vc[..c], stack);
    for (t, row) in tau.iter_mut().zip(&ws.pq[6..]) {
        *t = dot(row, &ws.vc);
    }

    // Posture: r = s̈* − SᵀM⁻¹(Sτ_f + J_cᵀf* − h) = s̈* − SᵀL⁻¹(L⁻ᵀSτ_f − w).
    let x = ws.x.as_flattened_mut();
    x[..6].fill(0.0);
    x[6..].copy_from_slice(tau);
    ltl_solve_transposed(l, &mut ws.x);
    for (xi, wi) in ws.x.iter_mut().zip(&ws.w) {
        xi[0] -= wi[0];
    }
    ltl_solve(l, &mut ws.x);
    for ((ri, a), xi) in ws.r.iter_mut().zip(posture_acc).zip(&ws.x[6..]) {
        *ri = a - xi[0];
    }

    // Cᵀ = J_jᵀ − M_jb M_bb⁻¹ J_bᵀ, through the base block's own 6 × 6 factor.
    let base = m
        .fixed_view::<6, 6>(0, 0)
        .into_owned()
        .cholesky()
        .ok_or(ControlFault::NotPositiveDefinite("base block of the mass matrix"))?;
    let mut jbt = SMatrix::<f64, 6, C>::zeros();
    for (slot, &foot) in feet.iter().enumerate() {
        for r in 0..6 {
            for b in 0..6 {
                jbt[(b, 6 * slot + r)] = jac[foot][(r, b)];
            }
        }
    }
    let xt = base.solve(&jbt).transpose();
    for (j, row) in ws.ct.iter_mut().enumerate() {
        // M is symmetric: row j of M_jb is the base part of column 6 + j.
        let b_j: Vector6<f64> = m.fixed_view::<6, 1>(0, 6 + j).into_owned();
        let v = xt * b_j;
        row.fill(0.0);
        // Weighted least squares: with Ĉ = C W^(−1/2) and r̂ = W^(1/2) r, the unweighted
        // projection of r̂ gives W^(1/2) u.
        let scale = 1.0 / sqrt_w[j];
        for (slot, &foot) in feet.iter().enumerate() {
            let jcol = jac[foot].fixed_view::<6, 1>(0, 6 + j);
            for r in 0..6 {
                row[6 * slot + r] = (jcol[r] - v[6 * slot + r]) * scale;
            }
        }
    }
    for (ri, w) in ws.r.iter_mut().zip(sqrt_w) {
        *ri *= w;
    }
    let cmat = rows_view(&ws.ct, c);
    factor_gram(
        &mut ws.kc,
        cmat,
        reg.posture_task,
        "posture constraint matrix CCᵀ",
        stack,
    )?;
    // u = r − Cᵀ(CCᵀ)⁻¹C r.
    combine_rows(&ws.ct, ws.r.iter().copied(), &mut ws.vc);
    gram_solve(&ws.kc, &mut ws.vc[..c], stack);
    for ((uj, row), w) in ws.r.iter_mut().zip(&ws.ct).zip(sqrt_w) {
        *uj = (*uj - dot(row, &ws.vc)) / w;
    }
    // τ' = G⁻¹u = M_jj u − M_jb M_bb⁻¹(M_bj u).
    let u = &ws.r;
    let mut bu = Vector6::zeros();
    for (i, ui) in u.iter().enumerate() {
        let col = m.column(6 + i);
        for b in 0..6 {
            bu[b] += col[b] * ui;
        }
        axpy(*ui, &col.as_slice()[6..], tau);
    }
    let a_inv_bu = base.solve(&bu);
    for (j, t) in tau.iter_mut().enumerate() {
        let col_j = m.column(6 + j);
        // Row j of M_jb, by symmetry the base part of column 6 + j.
        let mut s = 0.0;
        for b in 0..6 {
            s += col_j[b] * a_inv_bu[b];
        }
        *t -= s;
    }
    Ok(())
}

/// `out = A Aᵀ (+ δI)` factored in place into its Cholesky factor (lower triangle), `δ`
/// Tikhonov damping relative to the mean eigenvalue (`eps`, see [`damp`]).
fn factor_gram(
    out: &mut Mat<f64>,
    a: faer::MatRef<'_, f64>,
    eps: f64,
    what: &'static str,
    stack: &mut MemStack,
) -> Result<(), ControlFault> {
    use BlockStructure::{Rectangular, TriangularLower};
    let c = a.nrows();
    let mut out = out.as_mut().submatrix_mut(0, 0, c, c);
    // Only the lower triangle: the factorisation reads nothing else.
    triangular::matmul(
        out.as_mut(),
        TriangularLower,
        Accum::Replace,
        a,
        Rectangular,
        a.transpose(),
        Rectangular,
        1.0,
        Par::Seq,
    );
    damp(out.as_mut(), eps);
    llt::factor::cholesky_in_place(out, Default::default(), Par::Seq, stack, Default::default())
        .map(|_| ())
        .map_err(|_| ControlFault::NotPositiveDefinite(what))
}

/// Solves `L Lᵀ x = b` in place with a factor of [`factor_gram`] (its leading
/// `x.len()` block).
fn gram_solve(factor: &Mat<f64>, x: &mut [f64], stack: &mut MemStack) {
    let c = x.len();
    llt::solve::solve_in_place(
        factor.as_ref().submatrix(0, 0, c, c),
        faer::MatMut::from_column_major_slice_mut(x, c, 1),
        Par::Seq,
        stack,
    );
}

/// `out = Σ_k c_k row_k`.
fn combine_rows(rows: &[[f64; C]], coeffs: impl Iterator<Item = f64>, out: &mut [f64]) {
    out.fill(0.0);
    for (row, c) in rows.iter().zip(coeffs) {
        axpy(c, row, out);
    }
}

/// `y += α x`.
#[inline]
fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// `Σ a_i b_i`.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `out = h − J_cᵀ f*` (nv).
fn bias_minus_contact_forces(
    out: &mut [f64],
    h: &nalgebra::DVector<f64>,
    jac: &[DMatrix<f64>; 2],
    f: &[Vector6<f64>; 2],
) {
    for (c, (o, hc)) in out.iter_mut().zip(h.iter()).enumerate() {
        let mut s = 0.0;
        for foot in 0..2 {
            for r in 0..6 {
                s += jac[foot][(r, c)] * f[foot][r];
            }
        }
        *o = hc - s;
    }
}

/// The first `c` entries of each row block as a c × (rows) matrix: column k is block k.
fn rows_view(rows: &[[f64; C]], c: usize) -> faer::MatRef<'_, f64> {
    faer::MatRef::from_column_major_slice_with_stride(rows.as_flattened(), c, rows.len(), C)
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

/// Adds `ε · mean(diag)` to the diagonal (Tikhonov damping relative to the matrix scale).
fn damp(mut m: faer::MatMut<'_, f64>, eps: f64) {
    if eps == 0.0 {
        return;
    }
    let k = m.nrows();
    let mean = (0..k).map(|i| m[(i, i)]).sum::<f64>() / k as f64;
    let d = eps * mean.max(f64::MIN_POSITIVE);
    for i in 0..k {
        m[(i, i)] += d;
    }
}
