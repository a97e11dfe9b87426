//! The iCub balancing law, pure: no I/O, no clocks, no threads.
//!
//! A two-level hierarchy (see `shared/design/control-law.md`, equation numbers of the
//! seed paper): the contact wrenches `f*` realise a desired rate of change of the
//! centroidal momentum (3)–(6); the joint torques realise `f*` (2); a posture task (7)
//! acts in the null space of the force task. [`Controller::new`] allocates everything;
//! [`Controller::update`] does one tick and allocates nothing (see `tests/alloc.rs`).
//!
//! Linear algebra of the hierarchy is in faer. With `L Lᵀ = M`, `Y = L⁻¹J_cᵀ` and
//! `Z = L⁻¹S`: `Λ = J_c M⁻¹ S = YᵀZ` and `SᵀM⁻¹S = ZᵀZ`, so the mass matrix is factored once
//! and never inverted. Pseudoinverses are damped least squares, `X† = Xᵀ(XXᵀ + δI)⁻¹`,
//! with `δ` relative to the mean eigenvalue of `XXᵀ` ([`config::Regularisation`]).

pub mod config;
pub mod law;

use dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Accum, Mat, Par};
use nalgebra::{DMatrix, Matrix6, Vector3, Vector6};
use wbc_dynamics::spatial::{rotation_to_quaternion_xyzw, Inertia, Placement};
use wbc_dynamics::{
    ccrba, crba, frame_classical_acceleration_bias, frame_jacobian, frame_placement, nonlinear_effects, Data,
    FrameId, Model,
};

pub use config::ControlConfig;
pub use law::ContactViolation;

/// Why a tick produced no torques. The daemon goes safe on any of these.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ControlFault {
    #[error("input `{field}` index {index} is not finite")]
    NonFiniteInput { field: &'static str, index: usize },
    #[error("update() called before start()")]
    NotStarted,
    #[error("the wrench distribution is singular (feet at the same place?)")]
    SingularDistribution,
    #[error("desired contact wrenches infeasible: {0:?}")]
    Infeasible(ContactViolation),
    #[error("the {0} is not positive definite")]
    NotPositiveDefinite(&'static str),
    #[error("the force task is rank deficient (pivot ratio {ratio:e}): a leg is at a singularity")]
    RankDeficient { ratio: f64 },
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
}

/// What one tick computed; also the telemetry.
#[derive(Debug, Clone)]
pub struct Outputs {
    /// Joint torques to apply, N·m (blended, saturated).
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
    /// Base pose from leg odometry: position, quaternion (x, y, z, w).
    pub base_position: Vector3<f64>,
    pub base_orientation_xyzw: [f64; 4],
    /// 0 at start, 1 when the controller's torques are fully applied.
    pub blend: f64,
    /// Whether saturation changed any torque this tick.
    pub saturated: bool,
    /// Seconds since start.
    pub time: f64,
}

/// Preallocated faer matrices of the hierarchy.
struct Workspace {
    l: Mat<f64>,
    y: Mat<f64>,
    z: Mat<f64>,
    lam: Mat<f64>,
    kk: Mat<f64>,
    p: Mat<f64>,
    nproj: Mat<f64>,
    g: Mat<f64>,
    b: Mat<f64>,
    bbt: Mat<f64>,
    vnv: Mat<f64>,
    vc: Mat<f64>,
    vn: Mat<f64>,
    vn2: Mat<f64>,
    mem: MemBuffer,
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
    n: usize,
    q: Vec<f64>,
    v: Vec<f64>,
    jac: [DMatrix<f64>; 2],
    jdv: [Vector6<f64>; 2],
    world_support: Placement,
    posture_ref: Vec<f64>,
    posture_acc: Vec<f64>,
    com0: Vector3<f64>,
    ang_integral: Vector3<f64>,
    t0: f64,
    last_time: f64,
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
        if cfg.distribution.moment_weight.is_nan() || cfg.distribution.moment_weight <= 0.0 {
            return Err(SetupError::Invalid(
                "distribution.moment_weight must be positive".into(),
            ));
        }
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
        let par = Par::Seq;
        let req = StackReq::any_of(&[
            llt::factor::cholesky_in_place_scratch::<f64>(nv, par, Default::default()),
            llt::factor::cholesky_in_place_scratch::<f64>(n, par, Default::default()),
            llt::solve::solve_in_place_scratch::<f64>(n, n, par),
        ]);
        let ws = Workspace {
            l: Mat::zeros(nv, nv),
            y: Mat::zeros(nv, C),
            z: Mat::zeros(n, n),
            lam: Mat::zeros(C, n),
            kk: Mat::zeros(C, C),
            p: Mat::zeros(C, n),
            nproj: Mat::zeros(n, n),
            g: Mat::zeros(n, n),
            b: Mat::zeros(n, n),
            bbt: Mat::zeros(n, n),
            vnv: Mat::zeros(nv, 1),
            vc: Mat::zeros(C, 1),
            vn: Mat::zeros(n, 1),
            vn2: Mat::zeros(n, 1),
            mem: MemBuffer::new(req),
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
            blend: 0.0,
            saturated: false,
            time: 0.0,
        };
        let support = match cfg.support {
            config::Support::Left => 0,
            config::Support::Right => 1,
        };
        Ok(Self {
            data: Data::new(&model),
            q: model.neutral(),
            v: vec![0.0; nv],
            jac: [DMatrix::zeros(6, nv), DMatrix::zeros(6, nv)],
            jdv: [Vector6::zeros(); 2],
            world_support: Placement::IDENTITY,
            posture_ref: vec![0.0; n],
            posture_acc: vec![0.0; n],
            com0: Vector3::zeros(),
            ang_integral: Vector3::zeros(),
            t0: 0.0,
            last_time: 0.0,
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

    /// (Re)starts the law at this sample: the world frame is put at the support sole, the
    /// posture reference at the current posture, the CoM reference at the current CoM,
    /// the angular-momentum integral at zero, and the blend-in starts from the measured
    /// torques.
    pub fn start(&mut self, inputs: &Inputs) -> Result<(), ControlFault> {
        check_inputs(inputs, self.n)?;
        self.world_support = Placement::IDENTITY;
        self.leg_odometry(inputs.joint_positions, inputs.joint_velocities);
        ccrba(&self.model, &mut self.data, &self.q, &self.v);
        self.com0 = self.data.com;
        self.posture_ref.copy_from_slice(inputs.joint_positions);
        self.ang_integral = Vector3::zeros();
        self.t0 = inputs.time;
        self.last_time = inputs.time;
        self.tau_start.copy_from_slice(inputs.joint_torques);
        self.tau_prev.copy_from_slice(inputs.joint_torques);
        self.started = true;
        Ok(())
    }

    /// Base pose and twist from the support sole, assumed fixed in the world:
    /// `H_world_base = H_world_sole H_sole_base(s)` and `v_b = −J_b⁻¹ J_s ṡ`.
    fn leg_odometry(&mut self, s: &[f64], ds: &[f64]) {
        let model = &self.model;
        let q = &mut self.q;
        q[..7].copy_from_slice(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        q[7..].copy_from_slice(s);
        wbc_dynamics::forward_kinematics(model, &mut self.data, q);
        let sole = self.soles[self.support];
        let x_base_sole = frame_placement(model, &self.data, sole);
        // The sole twist is a physical quantity: the constraint J ν = 0 holds whatever
        // world placement the Jacobian was computed at, so the base-at-identity one serves.
        frame_jacobian(model, &self.data, sole, &mut self.jac[0]);
        let x_world_base = self.world_support.compose(&x_base_sole.inverse());
        q[..3].copy_from_slice(x_world_base.translation.as_slice());
        q[3..7].copy_from_slice(&rotation_to_quaternion_xyzw(&x_world_base.rotation));
        let j = &self.jac[0];
        let jb = Matrix6::from_fn(|r, c| j[(r, c)]);
        let mut rhs = Vector6::zeros();
        for (k, dsk) in ds.iter().enumerate() {
            for r in 0..6 {
                rhs[r] -= j[(r, 6 + k)] * dsk;
            }
        }
        // J_b is always invertible: [R, −[p]×R; 0, R] in the body base convention.
        let vb = jb.lu().solve(&rhs).unwrap_or_else(Vector6::zeros);
        self.v[..6].copy_from_slice(vb.as_slice());
        self.v[6..].copy_from_slice(ds);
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
        self.leg_odometry(inputs.joint_positions, inputs.joint_velocities);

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

        // Task 1: momentum rate (3) through the contact wrenches (4), (6).
        self.ang_integral += momentum.fixed_rows::<3>(3) * dt;
        let com_ref = law::com_reference(&self.cfg.com_reference, &self.com0, t);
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
        let f_star = law::distribute_wrenches(&a, self.cfg.distribution.moment_weight, &hdot, &fg)
            .ok_or(ControlFault::SingularDistribution)?;
        let (verdict, cop_ref) = law::check_contact_wrenches(&f_star, &soles, &self.cfg.distribution);
        let (_, cop_meas) = law::check_contact_wrenches(&wrench_meas, &soles, &self.cfg.distribution);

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
        self.out.time = t;
        verdict.map_err(ControlFault::Infeasible)?;

        // Tasks 2 and 3: torques realising f* (2), posture in the null space (7).
        crba(model, &mut self.data, q);
        nonlinear_effects(model, &mut self.data, q, v);
        law::posture_reference(
            &self.cfg.gains,
            inputs.joint_positions,
            inputs.joint_velocities,
            &self.posture_ref,
            &mut self.posture_acc,
        );
        hierarchy(
            &mut self.ws,
            &self.data.mass_matrix,
            &self.data.nle,
            &self.jac,
            &self.jdv,
            &f_star,
            &self.posture_acc,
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
            self.out.tau[i] = (1.0 - beta) * self.tau_start[i] + beta * self.out.tau_law[i];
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

    /// The model state of the last tick: `q` (base from odometry) and `ν` (body base
    /// convention), for tests and diagnostics.
    pub fn state(&self) -> (&[f64], &[f64]) {
        (&self.q, &self.v)
    }

    /// Stacked sole Jacobians and `J̇ν` of the last tick (left rows first).
    pub fn contact_jacobians(&self) -> (&[DMatrix<f64>; 2], &[Vector6<f64>; 2]) {
        (&self.jac, &self.jdv)
    }

    /// The null-space projector `N_Λ` of the last tick (n × n).
    pub fn null_space_projector(&self) -> faer::MatRef<'_, f64> {
        self.ws.nproj.as_ref()
    }

    /// `Λ = J_c M⁻¹ S` of the last tick (12 × n).
    pub fn force_task_matrix(&self) -> faer::MatRef<'_, f64> {
        self.ws.lam.as_ref()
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
/// `τ₀ = B†(s̈* − SᵀM⁻¹(Sτ_f + J_cᵀf* − h))`, `B = SᵀM⁻¹S N_Λ`.
fn hierarchy(
    ws: &mut Workspace,
    mass_matrix: &DMatrix<f64>,
    h: &nalgebra::DVector<f64>,
    jac: &[DMatrix<f64>; 2],
    jdv: &[Vector6<f64>; 2],
    f_star: &[Vector6<f64>; 2],
    posture_acc: &[f64],
    reg: &config::Regularisation,
    tau: &mut [f64],
) -> Result<(), ControlFault> {
    let nv = mass_matrix.nrows();
    let n = nv - 6;
    let par = Par::Seq;
    let stack = MemStack::new(&mut ws.mem);

    // L Lᵀ = M.
    for c in 0..nv {
        for r in c..nv {
            ws.l[(r, c)] = mass_matrix[(r, c)];
        }
    }
    llt::factor::cholesky_in_place(ws.l.as_mut(), Default::default(), par, stack, Default::default())
        .map_err(|_| ControlFault::NotPositiveDefinite("mass matrix"))?;
    for c in 0..nv {
        for r in 0..c {
            ws.l[(r, c)] = 0.0;
        }
    }
    // Y = L⁻¹ J_cᵀ. With S = [0; I], L⁻¹S = [0; L₂₂⁻¹] (L₂₂ the joint block of L), so
    // only Z = L₂₂⁻¹ is formed: Λ = YᵀL⁻¹S = Y₂ᵀZ and SᵀM⁻¹S = ZᵀZ, Y₂ the joint rows of Y.
    for foot in 0..2 {
        for r in 0..6 {
            for c in 0..nv {
                ws.y[(c, 6 * foot + r)] = jac[foot][(r, c)];
            }
        }
    }
    solve_lower_triangular_in_place(ws.l.as_ref(), ws.y.as_mut(), par);
    ws.z.fill(0.0);
    for i in 0..n {
        ws.z[(i, i)] = 1.0;
    }
    let l22 = ws.l.as_ref().submatrix(6, 6, n, n);
    solve_lower_triangular_in_place(l22, ws.z.as_mut(), par);
    matmul(
        ws.lam.as_mut(),
        Accum::Replace,
        ws.y.as_ref().subrows(6, n).transpose(),
        ws.z.as_ref(),
        1.0,
        par,
    );
    matmul(
        ws.g.as_mut(),
        Accum::Replace,
        ws.z.transpose(),
        ws.z.as_ref(),
        1.0,
        par,
    );

    // Λ† through K = ΛΛᵀ + δI.
    matmul(
        ws.kk.as_mut(),
        Accum::Replace,
        ws.lam.as_ref(),
        ws.lam.transpose(),
        1.0,
        par,
    );
    damp(&mut ws.kk, reg.force_task);
    llt::factor::cholesky_in_place(ws.kk.as_mut(), Default::default(), par, stack, Default::default())
        .map_err(|_| ControlFault::NotPositiveDefinite("force task matrix ΛΛᵀ"))?;
    let (mut dmin, mut dmax) = (f64::INFINITY, 0.0f64);
    for i in 0..C {
        let d = ws.kk[(i, i)] * ws.kk[(i, i)];
        dmin = dmin.min(d);
        dmax = dmax.max(d);
    }
    if dmin < reg.force_task_rank_tolerance * dmax {
        return Err(ControlFault::RankDeficient { ratio: dmin / dmax });
    }
    ws.p.copy_from(&ws.lam);
    llt::solve::solve_in_place(ws.kk.as_ref(), ws.p.as_mut(), par, stack);
    // N_Λ = I − Λᵀ K⁻¹ Λ.
    matmul(
        ws.nproj.as_mut(),
        Accum::Replace,
        ws.lam.transpose(),
        ws.p.as_ref(),
        -1.0,
        par,
    );
    for i in 0..n {
        ws.nproj[(i, i)] += 1.0;
    }

    // Force task: rhs = J_c M⁻¹(h − J_cᵀ f*) − J̇ν = Yᵀ L⁻¹(h − J_cᵀ f*) − J̇ν.
    contact_generalised_force(&mut ws.vnv, jac, f_star, -1.0);
    for i in 0..nv {
        ws.vnv[(i, 0)] += h[i];
    }
    solve_lower_triangular_in_place(ws.l.as_ref(), ws.vnv.as_mut(), par);
    matmul(
        ws.vc.as_mut(),
        Accum::Replace,
        ws.y.transpose(),
        ws.vnv.as_ref(),
        1.0,
        par,
    );
    for foot in 0..2 {
        for r in 0..6 {
            ws.vc[(6 * foot + r, 0)] -= jdv[foot][r];
        }
    }
    llt::solve::solve_in_place(ws.kk.as_ref(), ws.vc.as_mut(), par, stack);
    // τ_f = Λᵀ K⁻¹ rhs.
    matmul(
        ws.vn.as_mut(),
        Accum::Replace,
        ws.lam.transpose(),
        ws.vc.as_ref(),
        1.0,
        par,
    );

    // Posture: free joint accelerations SᵀM⁻¹(Sτ_f + J_cᵀf* − h) = Zᵀ (L⁻¹(…))₂, the joint rows.
    contact_generalised_force(&mut ws.vnv, jac, f_star, 1.0);
    for i in 0..nv {
        ws.vnv[(i, 0)] -= h[i];
    }
    for i in 0..n {
        ws.vnv[(6 + i, 0)] += ws.vn[(i, 0)];
    }
    solve_lower_triangular_in_place(ws.l.as_ref(), ws.vnv.as_mut(), par);
    matmul(
        ws.vn2.as_mut(),
        Accum::Replace,
        ws.z.transpose(),
        ws.vnv.as_ref().subrows(6, n),
        1.0,
        par,
    );
    for i in 0..n {
        ws.vn2[(i, 0)] = posture_acc[i] - ws.vn2[(i, 0)];
    }
    // τ₀ = Bᵀ(BBᵀ + δI)⁻¹ r with B = SᵀM⁻¹S N_Λ.
    matmul(
        ws.b.as_mut(),
        Accum::Replace,
        ws.g.as_ref(),
        ws.nproj.as_ref(),
        1.0,
        par,
    );
    matmul(
        ws.bbt.as_mut(),
        Accum::Replace,
        ws.b.as_ref(),
        ws.b.transpose(),
        1.0,
        par,
    );
    damp(&mut ws.bbt, reg.posture_task);
    llt::factor::cholesky_in_place(
        ws.bbt.as_mut(),
        Default::default(),
        par,
        stack,
        Default::default(),
    )
    .map_err(|_| ControlFault::NotPositiveDefinite("posture task matrix BBᵀ"))?;
    llt::solve::solve_in_place(ws.bbt.as_ref(), ws.vn2.as_mut(), par, stack);
    // Reuse vnv's top n rows as τ₀.
    let mut tau0 = ws.vnv.as_mut().subrows_mut(0, n);
    matmul(
        tau0.as_mut(),
        Accum::Replace,
        ws.b.transpose(),
        ws.vn2.as_ref(),
        1.0,
        par,
    );
    // τ = τ_f + N_Λ τ₀.
    matmul(
        ws.vn.as_mut(),
        Accum::Add,
        ws.nproj.as_ref(),
        ws.vnv.as_ref().subrows(0, n),
        1.0,
        par,
    );
    for i in 0..n {
        tau[i] = ws.vn[(i, 0)];
    }
    Ok(())
}

/// `out = sign · J_cᵀ f*` (nv × 1).
fn contact_generalised_force(out: &mut Mat<f64>, jac: &[DMatrix<f64>; 2], f: &[Vector6<f64>; 2], sign: f64) {
    let nv = out.nrows();
    for c in 0..nv {
        let mut s = 0.0;
        for foot in 0..2 {
            for r in 0..6 {
                s += jac[foot][(r, c)] * f[foot][r];
            }
        }
        out[(c, 0)] = sign * s;
    }
}

/// Adds `ε · mean(diag)` to the diagonal (Tikhonov damping relative to the matrix scale).
fn damp(m: &mut Mat<f64>, eps: f64) {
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
