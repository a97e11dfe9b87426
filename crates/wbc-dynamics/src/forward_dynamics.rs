//! Forward dynamics by CRBA and the tree-sparse factor `M = LᵀL` of the mass matrix.

use crate::cholesky::{ltl_solve, ltl_solve_transposed, mass_matrix_ltl, NotPositiveDefinite};
use crate::crba::crba_from_kinematics;
use crate::data::Data;
use crate::kinematics::{forward_kinematics_velocity, world_inertias};
use crate::model::Model;
use crate::rnea::nonlinear_effects_from_kinematics;

/// `ν̇ = M⁻¹ (Sᵀ τ + τ_ext − h)` into `data.ddq`. `tau` has one entry per joint; `tau_ext`,
/// if given, is a generalised force on all nv coordinates (for example `Jᵀ f` of contact
/// or push wrenches). Leaves `M`, `h` and the factor (`data.mass_ltl`) in `data`.
pub fn forward_dynamics<'a>(
    model: &Model,
    data: &'a mut Data,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
    tau_ext: Option<&[f64]>,
) -> Result<&'a nalgebra::DVector<f64>, NotPositiveDefinite> {
    assert_eq!(
        tau.len(),
        model.njoints(),
        "forward_dynamics needs one torque per joint"
    );
    // One kinematics pass serves both (tested bit for bit against `crba` and
    // `nonlinear_effects`, which each run their own).
    forward_kinematics_velocity(model, data, q, v);
    world_inertias(model, data);
    crba_from_kinematics(model, data);
    nonlinear_effects_from_kinematics(model, data, v);
    for i in 0..model.nv() {
        let act = if i >= 6 { tau[i - 6] } else { 0.0 };
        let ext = tau_ext.map_or(0.0, |t| t[i]);
        data.ddq[i] = act + ext - data.nle[i];
    }
    mass_matrix_ltl(model, data)?;
    let (ddq, _) = data.ddq.as_mut_slice().as_chunks_mut::<1>();
    ltl_solve_transposed(&data.mass_ltl, ddq);
    ltl_solve(&data.mass_ltl, ddq);
    Ok(&data.ddq)
}
