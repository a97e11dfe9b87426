#![allow(dead_code)]
//! Shared helpers of the wbc-control tests (and, through `#[path]`, of the tick benchmark
//! and `examples/tick_breakdown.rs`): the reduced iCub, a standing posture, the timed
//! tick's inputs and the rigid-contact dynamics the law is derived from.

use nalgebra::{DMatrix, DVector};
use wbc_control::config::{ComReference, ControlConfig};
use wbc_control::{Controller, Inputs};
use wbc_dynamics::{crba, nonlinear_effects, Data, Model};

/// The reduced iCub and the standing posture are the test kit's (one copy for every crate).
/// Not every test binary uses them, as not every one uses each helper (`dead_code` above).
#[allow(unused_imports)]
pub use wbc_testkit::model::{reduced_icub, standing_posture};

/// The iCub's footprints (left, right) in their sole frames: the whole sole, as the
/// estimator's defaults have it (the right one mirrored), for the walking planner's tests.
pub fn icub_soles() -> [wbc_control::cwc::SupportRectangle; 2] {
    let e = wbc_control::EstimatorConfig::default();
    let (x, y) = (e.sole_x, e.sole_y);
    [
        wbc_control::cwc::SupportRectangle { x, y },
        wbc_control::cwc::SupportRectangle { x, y: [-y[1], -y[0]] },
    ]
}

/// The shipped law with the seed's sway (2 cm at 0.15 Hz), as the timed ticks run it.
pub fn seed_sway() -> ControlConfig {
    ControlConfig {
        com_reference: ComReference::Sinusoid {
            amplitude: 0.02,
            frequency: 0.15,
            axis: [0.0, 1.0, 0.0],
            ramp_s: 1.5,
            start_s: 0.0,
        },
        ..ControlConfig::default()
    }
}

/// The timed tick's inputs: standing, small joint velocities, 150 N on each foot.
pub struct TimedInputs {
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    pub torques: Vec<f64>,
}

impl TimedInputs {
    pub fn new(model: &Model) -> Self {
        let positions = standing_posture(model);
        let velocities = (0..positions.len()).map(|i| 0.01 * (i as f64).sin()).collect();
        let torques = vec![0.0; positions.len()];
        Self {
            positions,
            velocities,
            torques,
        }
    }

    pub fn at(&self, time: f64) -> Inputs<'_> {
        Inputs {
            time,
            joint_positions: &self.positions,
            joint_velocities: &self.velocities,
            joint_torques: &self.torques,
            ft_left: [0.0, 0.0, 150.0, 0.0, 0.0, 0.0],
            ft_right: [0.0, 0.0, 150.0, 0.0, 0.0, 0.0],
            imu: None,
        }
    }
}

/// The constrained dynamics (1a)–(1b) for torques `tau` at the controller's last state:
/// returns `(ν̇, f)` with `f` the 12 contact wrench components (left then right).
pub fn constrained_dynamics(ctrl: &Controller, data: &mut Data, tau: &[f64]) -> (DVector<f64>, DVector<f64>) {
    let model = ctrl.model();
    let (q, v) = ctrl.state();
    let (jac, jdv) = ctrl.contact_jacobians();
    let nv = model.nv();
    crba(model, data, q);
    let m = data.mass_matrix.clone();
    nonlinear_effects(model, data, q, v);
    let h = data.nle.clone();
    let mut kkt = DMatrix::zeros(nv + 12, nv + 12);
    let mut rhs = DVector::zeros(nv + 12);
    kkt.view_mut((0, 0), (nv, nv)).copy_from(&m);
    for foot in 0..2 {
        let j = &jac[foot];
        kkt.view_mut((nv + 6 * foot, 0), (6, nv)).copy_from(j);
        kkt.view_mut((0, nv + 6 * foot), (nv, 6))
            .copy_from(&(-j.transpose()));
        for r in 0..6 {
            rhs[nv + 6 * foot + r] = -jdv[foot][r];
        }
    }
    for i in 0..nv {
        rhs[i] = -h[i] + if i >= 6 { tau[i - 6] } else { 0.0 };
    }
    let sol = kkt.lu().solve(&rhs).expect("KKT system solvable");
    (sol.rows(0, nv).into_owned(), sol.rows(nv, 12).into_owned())
}

/// The constrained dynamics with only the feet in `contact` held (the others free): returns
/// `(ν̇, f)` with `f` the 6 wrench components of each held foot, left first.
pub fn constrained_dynamics_with(
    ctrl: &Controller,
    data: &mut Data,
    tau: &[f64],
    contact: [bool; 2],
) -> (DVector<f64>, DVector<f64>) {
    let model = ctrl.model();
    let (q, v) = ctrl.state();
    let (jac, jdv) = ctrl.contact_jacobians();
    let nv = model.nv();
    let feet: Vec<usize> = (0..2).filter(|&f| contact[f]).collect();
    let c = 6 * feet.len();
    crba(model, data, q);
    let m = data.mass_matrix.clone();
    nonlinear_effects(model, data, q, v);
    let h = data.nle.clone();
    let mut kkt = DMatrix::zeros(nv + c, nv + c);
    let mut rhs = DVector::zeros(nv + c);
    kkt.view_mut((0, 0), (nv, nv)).copy_from(&m);
    for (k, &foot) in feet.iter().enumerate() {
        let j = &jac[foot];
        kkt.view_mut((nv + 6 * k, 0), (6, nv)).copy_from(j);
        kkt.view_mut((0, nv + 6 * k), (nv, 6))
            .copy_from(&(-j.transpose()));
        for r in 0..6 {
            rhs[nv + 6 * k + r] = -jdv[foot][r];
        }
    }
    for i in 0..nv {
        rhs[i] = -h[i] + if i >= 6 { tau[i - 6] } else { 0.0 };
    }
    let sol = kkt.lu().solve(&rhs).expect("KKT system solvable");
    (sol.rows(0, nv).into_owned(), sol.rows(nv, c).into_owned())
}

/// Ideal feet under a walking planner's contact plan (the gait tests and the allocation
/// tests): the floor under each foot, the feet's poses, a foot that will not unload, and
/// whether a foot out of the contact set that touches the ground does so on its toe edge
/// (its CoP there) rather than flat. Allocation-free, for `tests/alloc.rs`.
pub struct IdealFeet {
    pub soles: [wbc_dynamics::spatial::Placement; 2],
    pub floor: [f64; 2],
    pub stuck: Option<usize>,
    pub on_edge: bool,
    /// The robot's weight, N, shared by the loaded feet.
    pub weight: f64,
}

impl IdealFeet {
    /// Flat on the floor, 14 cm apart, carrying `weight` N.
    pub fn standing(weight: f64) -> IdealFeet {
        use nalgebra::{Matrix3, Vector3};
        let at =
            |y: f64| wbc_dynamics::spatial::Placement::new(Matrix3::identity(), Vector3::new(0.0, y, 0.0));
        IdealFeet {
            soles: [at(0.07), at(-0.07)],
            floor: [0.0; 2],
            stuck: None,
            on_edge: false,
            weight,
        }
    }

    /// What the feet tell, given what the plan decided last tick: the swing foot follows
    /// its reference, but not into the floor; the feet in contact and on the floor share
    /// the weight (half each, within their ceilings); a foot out of the contact set that
    /// touches the floor reads 60 N; a stuck foot at least 100 N.
    pub fn observe(&mut self, st: &wbc_control::ContactState) -> [wbc_control::sequence::FootObservation; 2] {
        if let Some(f) = st.swing {
            let mut p = st.swing_ref.position;
            p.z = p.z.max(self.floor[f]);
            self.soles[f] = wbc_dynamics::spatial::Placement::new(st.swing_ref.rotation, p);
        }
        let touching = |f: usize| self.soles[f].translation.z <= self.floor[f] + 1e-12;
        let loaded = [0, 1].map(|f| st.in_contact[f] && touching(f));
        let w = self.weight;
        let mut force = [0.0; 2];
        match loaded {
            [true, true] => {
                // Half each, within the ceilings.
                force[0] = (0.5 * w).min(st.ceiling[0]);
                force[1] = (w - force[0]).min(st.ceiling[1]);
                force[0] = w - force[1];
            }
            [true, false] => force[0] = w,
            [false, true] => force[1] = w,
            [false, false] => {}
        }
        for f in 0..2 {
            if !st.in_contact[f] && touching(f) {
                force[f] = 60.0;
            }
        }
        if let Some(f) = self.stuck {
            force[f] = force[f].max(100.0);
        }
        // The toe edge of the iCub's support rectangle (x up to 0.1015 m).
        let edge = |f: usize| self.on_edge && !st.in_contact[f] && touching(f);
        [0, 1].map(|f| wbc_control::sequence::FootObservation {
            sole: self.soles[f],
            normal_force: force[f],
            cop: if edge(f) { [0.1015, 0.0] } else { [0.0; 2] },
        })
    }
}
