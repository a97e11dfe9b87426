#![allow(dead_code)]
//! Shared helpers of the wbc-control tests: the reduced iCub, a standing posture and the
//! rigid-contact dynamics the law is derived from.

use nalgebra::{DMatrix, DVector};
use wbc_control::Controller;
use wbc_dynamics::{crba, nonlinear_effects, Data, Model};

pub fn reduced_icub() -> Model {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/iCubGenova04/model.urdf"
    );
    let full = Model::from_urdf_file(path).unwrap();
    let keep: Vec<&str> = full
        .joint_names()
        .iter()
        .map(|s| s.as_str())
        .filter(|n| !n.starts_with("neck") && !n.contains("wrist"))
        .collect();
    full.reduced(&keep, &vec![0.0; full.njoints()]).unwrap()
}

/// Both feet flat, knees bent (the values of facts.md).
pub fn standing_posture(model: &Model) -> Vec<f64> {
    model
        .joint_names()
        .iter()
        .map(|n| match n.as_str() {
            "l_hip_pitch" | "r_hip_pitch" => 0.3,
            "l_knee" | "r_knee" => -0.6,
            "l_ankle_pitch" | "r_ankle_pitch" => -0.3,
            "l_shoulder_pitch" | "r_shoulder_pitch" => -0.35,
            "l_shoulder_roll" | "r_shoulder_roll" => 0.52,
            "l_elbow" | "r_elbow" => 0.78,
            _ => 0.0,
        })
        .collect()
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
