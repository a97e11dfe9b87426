//! Scratch buffers of every algorithm, sized once from a [`Model`].

use nalgebra::{DMatrix, DVector};

use crate::model::Model;
use crate::spatial::{Force, Inertia, Motion, Placement, Vec3, Vec6};

/// Everything the algorithms compute, preallocated. After [`Data::new`] no algorithm of
/// this crate allocates; the allocation test in `tests/alloc.rs` checks it.
///
/// Per-body arrays are indexed by body (0 = floating base); quantities are in world
/// axes about the world origin unless a field says otherwise.
#[derive(Debug, Clone)]
pub struct Data {
    /// World placement of each body (`forward_kinematics`).
    pub omi: Vec<Placement>,
    /// Motion subspace of the joint moving body `i`, world frame (`s[0]` unused). Together
    /// with the base columns this is the world-frame joint Jacobian.
    pub s: Vec<Motion>,
    /// Body inertias in the world frame.
    pub oinertia: Vec<Inertia>,
    /// Body spatial velocities (`forward_kinematics_velocity`).
    pub ov: Vec<Motion>,
    /// Body spatial accelerations for `ν̇ = 0`, without gravity: the velocity-product terms
    /// that `J̇ν` is made of (`forward_kinematics_velocity`).
    pub oa_bias: Vec<Motion>,
    /// Composite (subtree) inertias.
    pub ycrb: Vec<Inertia>,
    /// World placement of each frame, valid for the frames last updated.
    pub omf: Vec<Placement>,
    /// Joint-space mass matrix `M`, full symmetric (`crba`).
    pub mass_matrix: DMatrix<f64>,
    /// Output of `rnea`.
    pub tau: DVector<f64>,
    /// Bias forces `h = C ν + g` (`nonlinear_effects`).
    pub nle: DVector<f64>,
    /// Generalised gravity `g` (`generalized_gravity`).
    pub gravity_forces: DVector<f64>,
    /// Centroidal momentum matrix `A_g` (6 × nv, linear rows first, about the CoM).
    pub ag: DMatrix<f64>,
    /// Centroidal momentum `h_g = A_g ν`.
    pub hg: Vec6,
    /// `Ȧ_g ν`, the momentum rate for `ν̇ = 0`.
    pub dag_v: Vec6,
    pub com: Vec3,
    pub vcom: Vec3,
    /// CoM Jacobian (3 × nv).
    pub jcom: DMatrix<f64>,
    /// Output of `forward_dynamics`.
    pub ddq: DVector<f64>,
    /// Tree-sparse factor `L` of `M = LᵀL` from [`crate::cholesky::mass_matrix_ltl`]
    /// (also left by `forward_dynamics`).
    pub mass_ltl: crate::cholesky::TreeCholesky,
    pub(crate) of: Vec<Force>,
    /// World first moment `Σ m c` of each body's subtree (`com_jacobian`).
    pub(crate) subtree_h: Vec<Vec3>,
    pub(crate) oa: Vec<Motion>,
}

impl Data {
    pub fn new(model: &Model) -> Self {
        let nb = model.nbodies();
        let nv = model.nv();
        Self {
            omi: vec![Placement::IDENTITY; nb],
            s: vec![Motion::ZERO; nb],
            oinertia: vec![Inertia::ZERO; nb],
            ov: vec![Motion::ZERO; nb],
            oa_bias: vec![Motion::ZERO; nb],
            ycrb: vec![Inertia::ZERO; nb],
            omf: vec![Placement::IDENTITY; model.frames().len()],
            mass_matrix: DMatrix::zeros(nv, nv),
            tau: DVector::zeros(nv),
            nle: DVector::zeros(nv),
            gravity_forces: DVector::zeros(nv),
            ag: DMatrix::zeros(6, nv),
            hg: Vec6::zeros(),
            dag_v: Vec6::zeros(),
            com: Vec3::zeros(),
            vcom: Vec3::zeros(),
            jcom: DMatrix::zeros(3, nv),
            ddq: DVector::zeros(nv),
            mass_ltl: crate::cholesky::TreeCholesky::new(model),
            of: vec![Force::ZERO; nb],
            subtree_h: vec![Vec3::zeros(); nb],
            oa: vec![Motion::ZERO; nb],
        }
    }
}
