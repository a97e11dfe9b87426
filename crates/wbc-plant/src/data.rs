//! What each step of the plant changes: the state, the control boards' drive state, the
//! pushes, the contact active sets, the IMU, the sensor outputs, the statistics and the
//! step's scratch (the "data" half of the project's Model/Data rule; what stays fixed is
//! in [`crate::model`]). Sized once, from the model: a step allocates nothing.

use dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::{MatMut, MatRef, Par};
use nalgebra::{DMatrix, DVector, Vector6};
use wbc_dynamics::spatial::{Motion, Vec3};
use wbc_dynamics::{Data, FrameId};
use wbc_ipc::ControlMode;

use crate::contact::SoleContact;
use crate::imu::ImuSensor;
use crate::model::PlantModel;
use crate::noise::Gaussian;

/// Ground truth of the last tick (what only a simulator knows).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Truth {
    pub base_position: [f64; 3],
    pub base_orientation_xyzw: [f64; 4],
    /// Linear velocity of the base origin and angular velocity, world axes.
    pub base_velocity: [f64; 6],
    pub com: [f64; 3],
    pub com_velocity: [f64; 3],
    /// Wrench the floor applies to each foot (left, right) at its sole origin, world axes,
    /// force then torque.
    pub contact_wrench: [[f64; 6]; 2],
    pub sole_position: [[f64; 3]; 2],
    pub contact_points_active: [u32; 2],
    /// Sum of the pushes being applied (force; torques about each link origin), world.
    pub external_wrench: [f64; 6],
    pub fell: bool,
    /// Deepest penetration of a contact point, m (positive below the floor).
    pub max_penetration: f64,
}

/// Running statistics for the summary.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stats {
    pub ticks: u64,
    pub normal_force_sum: [f64; 2],
    /// Largest horizontal displacement of each sole origin since it last touched down, m.
    pub max_slip: [f64; 2],
    pub base_height_min: f64,
    pub base_height_max: f64,
    pub max_penetration: f64,
    pub watchdog_events: u64,
    pub bad_commands: u64,
    pub saturated_commands: u64,
    slip_origin: [Option<[f64; 2]>; 2],
}

impl Stats {
    /// Mean normal force of each foot over the ticks so far, N.
    pub fn mean_normal_force(&self) -> [f64; 2] {
        if self.ticks == 0 {
            return [0.0; 2];
        }
        let n = self.ticks as f64;
        [self.normal_force_sum[0] / n, self.normal_force_sum[1] / n]
    }

    /// Counts the tick whose ground truth is `t`.
    pub(crate) fn record(&mut self, t: &Truth) {
        if self.ticks == 0 {
            self.base_height_min = t.base_position[2];
            self.base_height_max = t.base_position[2];
        }
        self.ticks += 1;
        self.base_height_min = self.base_height_min.min(t.base_position[2]);
        self.base_height_max = self.base_height_max.max(t.base_position[2]);
        self.max_penetration = self.max_penetration.max(t.max_penetration);
        for i in 0..2 {
            self.normal_force_sum[i] += t.contact_wrench[i][2];
            let xy = [t.sole_position[i][0], t.sole_position[i][1]];
            if t.contact_points_active[i] == 0 {
                self.slip_origin[i] = None;
                continue;
            }
            let o = *self.slip_origin[i].get_or_insert(xy);
            let d = ((xy[0] - o[0]).powi(2) + (xy[1] - o[1]).powi(2)).sqrt();
            self.max_slip[i] = self.max_slip[i].max(d);
        }
    }
}

/// A push on a link, scheduled or under way.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ScheduledPush {
    pub frame: FrameId,
    /// URDF link index (which F/T sensors carry it).
    pub link: usize,
    pub force: Vec3,
    pub torque: Vec3,
    pub start_ns: u64,
    pub end_ns: u64,
}

impl ScheduledPush {
    /// Applied at simulated time `t_ns`.
    pub fn active_at(&self, t_ns: u64) -> bool {
        self.start_ns <= t_ns && t_ns < self.end_ns
    }
}

/// Mixed into `sensors.seed` for the joint velocities' noise stream.
const VELOCITY_NOISE_STREAM: u64 = 0x9e37_79b9_7f4a_7c15;

/// Most pushes queued or active at once.
pub const MAX_PUSHES: usize = 64;

/// The simulated state.
#[derive(Debug, Clone)]
pub(crate) struct State {
    /// Configuration (base position, quaternion xyzw, joints).
    pub q: Vec<f64>,
    /// Velocity (base in body axes, joints).
    pub v: DVector<f64>,
    /// Centroidal momentum (linear, angular about the CoM), world axes.
    pub hg: Vector6<f64>,
    pub com: Vec3,
    pub sim_ns: u64,
    pub tick: u64,
    /// Integration steps of the current tick already taken.
    pub substep: u32,
}

/// The control boards: mode, faults, set points and torques, the watchdog.
#[derive(Debug, Clone)]
pub(crate) struct Drives {
    pub mode: ControlMode,
    /// Latched faults (watchdog, bad command, fell).
    pub fault: u32,
    /// Faults of the last tick only (position limit, saturation).
    pub transient_fault: u32,
    /// The command being applied was clipped at an effort limit.
    pub command_saturated: bool,
    /// Position-mode set points, per model joint.
    pub setpoint: Vec<f64>,
    /// Torques: commanded, after the actuator lag, applied by the actuator, transmitted
    /// (actuator minus viscous friction), per model joint.
    pub tau_cmd: Vec<f64>,
    pub tau_lagged: Vec<f64>,
    pub tau_actuator: Vec<f64>,
    pub tau_measured: Vec<f64>,
    /// When the latest valid command took effect, ns of simulated time.
    pub last_command_ns: Option<u64>,
    /// The watchdog counts from here (the switch to torque mode) when no command is newer.
    pub watchdog_from_ns: u64,
    /// Commands received but not yet in effect (`torque_control.command_delay_s`).
    pub in_transit: InTransit,
}

/// The commands on their way to the joints, oldest first: a ring of fixed capacity, so
/// that receiving one allocates nothing. Each is the clipped torque per advertised joint,
/// whether clipping changed it, and when it takes effect.
#[derive(Debug, Clone)]
pub(crate) struct InTransit {
    n: usize,
    due_ns: Vec<u64>,
    saturated: Vec<bool>,
    tau: Vec<f64>,
    head: usize,
    len: usize,
}

impl InTransit {
    /// More commands than this within one delay (a controller far faster than the
    /// plant's state) drop the oldest, which a newer one would have replaced anyway.
    pub const CAPACITY: usize = 64;

    pub fn new(n: usize) -> Self {
        Self {
            n,
            due_ns: vec![0; Self::CAPACITY],
            saturated: vec![false; Self::CAPACITY],
            tau: vec![0.0; Self::CAPACITY * n],
            head: 0,
            len: 0,
        }
    }

    /// The slot of a new command taking effect at `due_ns`, to fill with its torques.
    pub fn push(&mut self, due_ns: u64, saturated: bool) -> &mut [f64] {
        if self.len == Self::CAPACITY {
            self.head = (self.head + 1) % Self::CAPACITY;
            self.len -= 1;
        }
        let slot = (self.head + self.len) % Self::CAPACITY;
        self.len += 1;
        self.due_ns[slot] = due_ns;
        self.saturated[slot] = saturated;
        &mut self.tau[slot * self.n..(slot + 1) * self.n]
    }

    /// The oldest command if it is due at `now_ns`, removed: when it was due, whether it
    /// was clipped, its torques.
    pub fn pop_due(&mut self, now_ns: u64) -> Option<(u64, bool, &[f64])> {
        if self.len == 0 || self.due_ns[self.head] > now_ns {
            return None;
        }
        let slot = self.head;
        self.head = (self.head + 1) % Self::CAPACITY;
        self.len -= 1;
        Some((
            self.due_ns[slot],
            self.saturated[slot],
            &self.tau[slot * self.n..(slot + 1) * self.n],
        ))
    }

    pub fn len(&self) -> usize {
        self.len
    }

    /// Forgets every command in transit (the joints left torque mode).
    pub fn clear(&mut self) {
        self.len = 0;
    }
}

/// The step matrix's dense Cholesky factor `A = LLᵀ` (faer's, on the nalgebra matrix's
/// column-major storage) and the work space faer asks for, sized once: the step allocates
/// nothing.
pub(crate) struct StepFactor {
    /// `L` in the lower triangle; the strict upper triangle is not read.
    pub l: DMatrix<f64>,
    mem: MemBuffer,
}

impl StepFactor {
    pub fn new(nv: usize) -> Self {
        let req = StackReq::any_of(&[
            llt::factor::cholesky_in_place_scratch::<f64>(nv, Par::Seq, Default::default()),
            llt::solve::solve_in_place_scratch::<f64>(nv, 1, Par::Seq),
        ]);
        Self {
            l: DMatrix::zeros(nv, nv),
            mem: MemBuffer::new(req),
        }
    }

    /// Factors `a` into `L`. Fails when `a` is not numerically positive definite.
    pub fn factor(&mut self, a: &DMatrix<f64>) -> Result<(), llt::factor::LltError> {
        self.l.copy_from(a);
        let n = self.l.nrows();
        let l = MatMut::from_column_major_slice_mut(self.l.as_mut_slice(), n, n);
        llt::factor::cholesky_in_place(
            l,
            Default::default(),
            Par::Seq,
            MemStack::new(&mut self.mem),
            Default::default(),
        )
        .map(|_| ())
    }

    /// Overwrites `b` with `A⁻¹ b`, `A` the matrix of the last successful [`Self::factor`].
    pub fn solve_in_place(&mut self, b: &mut DVector<f64>) {
        let n = self.l.nrows();
        let l = MatRef::from_column_major_slice(self.l.as_slice(), n, n);
        let x = MatMut::from_column_major_slice_mut(b.as_mut_slice(), n, 1);
        llt::solve::solve_in_place(l, x, Par::Seq, MemStack::new(&mut self.mem));
    }
}

impl std::fmt::Debug for StepFactor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StepFactor")
            .field("l", &self.l)
            .finish_non_exhaustive()
    }
}

impl Clone for StepFactor {
    /// The factor, with work space of its own.
    fn clone(&self) -> Self {
        let mut c = Self::new(self.l.nrows());
        c.l.copy_from(&self.l);
        c
    }
}

/// Buffers of the integration step, sized once.
#[derive(Debug, Clone)]
pub(crate) struct Scratch {
    /// The step matrix and its Cholesky factor.
    pub a: DMatrix<f64>,
    pub chol: StepFactor,
    pub rhs: DVector<f64>,
    /// The solved velocity `ν⁺`.
    pub vnext: DVector<f64>,
    /// Generalised forces of the pushes under way.
    pub tau_push: DVector<f64>,
    pub q_next: Vec<f64>,
    /// A frame Jacobian (6 × nv).
    pub jac6: DMatrix<f64>,
    /// Spatial accelerations of the bodies in the step (F/T sensors, IMU).
    pub body_acc: Vec<Motion>,
    /// Joint torques `c − b ν⁺` of the solve: constant and velocity parts.
    pub drive_c: Vec<f64>,
    pub drive_b: Vec<f64>,
    /// PDs clamped at their effort limit in the active set: +1, −1, or 0 when not.
    pub saturated: Vec<i8>,
}

/// What the last tick publishes.
#[derive(Debug, Clone)]
pub(crate) struct Outputs {
    /// Encoders, velocities and transmitted torques of the advertised joints.
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub torque: Vec<f64>,
    /// F/T wrenches without and with noise and offset.
    pub ft_true: [[f64; 6]; 4],
    pub ft_meas: [[f64; 6]; 4],
    pub truth: Truth,
}

/// The changing part of the plant.
#[derive(Debug, Clone)]
pub(crate) struct PlantData {
    /// Kinematics and dynamics buffers of the rigid-body algorithms.
    pub multibody: Data,
    pub state: State,
    pub drives: Drives,
    pub pushes: Vec<ScheduledPush>,
    /// The pushes other processes requested, while they can still count against
    /// `[push_requests]` (at most [`MAX_PUSHES`]).
    pub requests: Vec<crate::config::PushSpan>,
    /// The soles' contact points ([`PlantModel::feet`] order).
    pub contacts: [SoleContact; 2],
    /// The head IMU; `None` when `imu.enabled` is false.
    pub imu: Option<ImuSensor>,
    pub scratch: Scratch,
    pub outputs: Outputs,
    /// The F/T sensors' noise.
    pub noise: Gaussian,
    /// The joint velocities' noise (a stream of its own, so that the F/T noise does not
    /// change with it).
    pub velocity_noise: Gaussian,
    pub stats: Stats,
}

impl PlantData {
    /// At rest in the model's initial posture, position mode, nothing measured yet.
    pub fn new(model: &PlantModel, imu: Option<ImuSensor>, pushes: Vec<ScheduledPush>, seed: u64) -> Self {
        let m = &model.multibody;
        let n = m.njoints();
        let nv = m.nv();
        let nadv = model.joints.advertised.len();
        let q = model.initial.q.clone();
        Self {
            multibody: Data::new(m),
            drives: Drives {
                mode: ControlMode::Position,
                fault: 0,
                transient_fault: 0,
                command_saturated: false,
                setpoint: q[7..].to_vec(),
                tau_cmd: vec![0.0; n],
                tau_lagged: vec![0.0; n],
                tau_actuator: vec![0.0; n],
                tau_measured: vec![0.0; n],
                last_command_ns: None,
                watchdog_from_ns: 0,
                in_transit: InTransit::new(nadv),
            },
            state: State {
                q,
                v: DVector::zeros(nv),
                hg: Vector6::zeros(),
                com: Vec3::zeros(),
                sim_ns: 0,
                tick: 0,
                substep: 0,
            },
            pushes,
            requests: Vec::with_capacity(MAX_PUSHES),
            contacts: [SoleContact::new(&model.feet[0]), SoleContact::new(&model.feet[1])],
            imu,
            scratch: Scratch {
                a: DMatrix::zeros(nv, nv),
                chol: StepFactor::new(nv),
                rhs: DVector::zeros(nv),
                vnext: DVector::zeros(nv),
                tau_push: DVector::zeros(nv),
                q_next: vec![0.0; m.nq()],
                jac6: DMatrix::zeros(6, nv),
                body_acc: vec![Motion::ZERO; m.nbodies()],
                drive_c: vec![0.0; n],
                drive_b: vec![0.0; n],
                saturated: vec![0; n],
            },
            outputs: Outputs {
                position: vec![0.0; nadv],
                velocity: vec![0.0; nadv],
                torque: vec![0.0; nadv],
                ft_true: [[0.0; 6]; 4],
                ft_meas: [[0.0; 6]; 4],
                truth: Truth::default(),
            },
            noise: Gaussian::new(seed),
            velocity_noise: Gaussian::new(seed ^ VELOCITY_NOISE_STREAM),
            stats: Stats::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::StepFactor;

    /// faer's factor and solve on the plant's storage agree with nalgebra's dense Cholesky
    /// (an independent implementation) on random symmetric positive definite systems of
    /// the plant's size, conditioned like a step matrix (mass-matrix scale plus a stiff
    /// contact term), and refuse a matrix that is not positive definite.
    #[test]
    fn step_factor_solves_like_nalgebra() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let nv = 35;
        let mut f = StepFactor::new(nv);
        for case in 0..50 {
            let g = DMatrix::from_fn(nv, nv, |_, _| rng.random_range(-1.0..1.0));
            let j = DMatrix::from_fn(3, nv, |_, _| rng.random_range(-1.0..1.0));
            let stiff = rng.random_range(1.0..1e4);
            let a = &g * g.transpose() * 0.1 + j.transpose() * &j * stiff + DMatrix::identity(nv, nv) * 1e-3;
            let b = DVector::from_fn(nv, |_, _| rng.random_range(-10.0..10.0));
            f.factor(&a).expect("positive definite");
            let mut x = b.clone();
            f.solve_in_place(&mut x);
            let want = a.clone().cholesky().expect("nalgebra factors it").solve(&b);
            let err = (&x - &want).norm() / want.norm();
            // Both are backward stable: they agree to the condition number times rounding.
            let eig = a.clone().symmetric_eigen().eigenvalues;
            let cond = eig.max() / eig.min();
            assert!(
                err <= 1e-15 * cond.max(1.0) * nv as f64,
                "case {case}: {err:e} (κ {cond:e})"
            );
            let residual = (&a * &x - &b).norm() / (a.norm() * x.norm());
            assert!(residual < 1e-14, "case {case}: residual {residual:e}");
        }
        let mut neg = DMatrix::identity(nv, nv);
        neg[(20, 20)] = -1.0;
        assert!(f.factor(&neg).is_err());
        neg[(20, 20)] = f64::NAN;
        assert!(f.factor(&neg).is_err());
    }
}
