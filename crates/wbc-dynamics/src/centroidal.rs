//! Centroidal momentum: the matrix `A_g`, the momentum `h_g` and `Ȧ_g ν`.
//!
//! Momentum is about the centre of mass in world axes, linear part first.

use crate::crba::composite_inertias;
use crate::data::Data;
use crate::kinematics::{base_motion_columns, forward_kinematics_velocity, world_inertias};
use crate::model::Model;
use crate::spatial::{Force, Vec6};

/// Centroidal CRBA: `A_g` into `data.ag`, `h_g = A_g ν` into `data.hg`, the CoM into
/// `data.com` and its velocity into `data.vcom`. Runs forward kinematics with velocities
/// and the world inertias (so `data.ov`, `data.oa_bias` and `data.oinertia` are valid
/// afterwards).
pub fn ccrba(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    forward_kinematics_velocity(model, data, q, v);
    world_inertias(model, data);
    ccrba_from_kinematics(model, data, v);
}

/// [`ccrba`] on the placements, motion subspaces and world inertias already in `data`
/// ([`crate::forward_kinematics`], or [`crate::forward_kinematics_velocity`] and
/// [`world_inertias`], at the same `q`): what Pinocchio's `ccrba(q, v)` computes, which
/// needs no body velocities.
pub fn ccrba_from_kinematics(model: &Model, data: &mut Data, v: &[f64]) {
    assert_eq!(v.len(), model.nv(), "velocity needs nv = {} entries", model.nv());
    composite_inertias(model, data);
    let c = data.ycrb[0].h / model.total_mass;
    data.com = c;
    let nv = model.nv();
    // Column-major 6 × nv, written through a slice (no per-entry bounds checks).
    let ag = data.ag.as_mut_slice();
    let mut set = |col: usize, f: &Force| {
        let f = f.about_point(&c);
        let out = &mut ag[6 * col..6 * col + 6];
        out[..3].copy_from_slice(f.lin.as_slice());
        out[3..].copy_from_slice(f.ang.as_slice());
    };
    let cols = base_motion_columns(&data.omi[0]);
    for (k, m) in cols.iter().enumerate() {
        set(k, &data.ycrb[0].mul_motion(m));
    }
    for i in 1..model.nbodies() {
        set(5 + i, &data.ycrb[i].mul_motion(&data.s[i]));
    }
    let mut h = Vec6::zeros();
    for (col, vk) in data.ag.as_slice().chunks_exact(6).zip(&v[..nv]) {
        for r in 0..6 {
            h[r] += col[r] * vk;
        }
    }
    data.hg = h;
    data.vcom = Vec6::from(h).fixed_rows::<3>(0) / model.total_mass;
}

/// `Ȧ_g ν` into `data.dag_v`: the rate of change of the centroidal momentum when
/// `ν̇ = 0`. Needs [`ccrba`] (or [`crate::forward_kinematics_velocity`] and
/// [`crate::world_inertias`]).
pub fn centroidal_momentum_bias(model: &Model, data: &mut Data) -> Vec6 {
    let c = data.oinertia.iter().map(|y| y.h).sum::<crate::spatial::Vec3>() / model.total_mass;
    let mut dh = Force::ZERO;
    for i in 0..model.nbodies() {
        let y = &data.oinertia[i];
        let v = &data.ov[i];
        dh = dh.add(
            &y.mul_motion(&data.oa_bias[i])
                .add(&v.cross_force(&y.mul_motion(v))),
        );
    }
    // d/dt (n_O − c × p) = ṅ_O − c × ṗ, since ċ × p = ċ × m ċ = 0.
    data.dag_v = dh.about_point(&c).to_vec6();
    data.dag_v
}
