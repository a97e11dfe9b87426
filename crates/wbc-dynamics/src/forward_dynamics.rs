//! Forward dynamics by CRBA and a Cholesky factor of the mass matrix.

use crate::cholesky::{cholesky_in_place, cholesky_solve_in_place, NotPositiveDefinite};
use crate::crba::crba;
use crate::data::Data;
use crate::model::Model;
use crate::rnea::nonlinear_effects;

/// `ν̇ = M⁻¹ (Sᵀ τ + τ_ext − h)` into `data.ddq`. `tau` has one entry per joint; `tau_ext`,
/// if given, is a generalised force on all nv coordinates (for example `Jᵀ f` of contact
/// or push wrenches). Leaves `M`, `h` and the Cholesky factor in `data`.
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
    crba(model, data, q);
    nonlinear_effects(model, data, q, v);
    for i in 0..model.nv() {
        let act = if i >= 6 { tau[i - 6] } else { 0.0 };
        let ext = tau_ext.map_or(0.0, |t| t[i]);
        data.ddq[i] = act + ext - data.nle[i];
    }
    data.mass_chol.copy_from(&data.mass_matrix);
    cholesky_in_place(&mut data.mass_chol)?;
    cholesky_solve_in_place(&data.mass_chol, &mut data.ddq);
    Ok(&data.ddq)
}
