//! wbc-dynamics against Pinocchio 4.1 on the shipped iCub model (fixtures written by
//! `scripts/gen-fixtures`), to 1e-9 relative per matrix (Frobenius norm).

mod common;

use nalgebra::{DMatrix, DVector};
use serde::Deserialize;
use std::collections::HashMap;
use wbc_dynamics::*;

const TOL: f64 = 1e-9;

#[derive(Deserialize)]
struct Fixture {
    joint_names: Vec<String>,
    frames: Vec<String>,
    states: Vec<State>,
}

#[derive(Deserialize)]
struct FrameRef {
    translation: Vec<f64>,
    rotation: Vec<Vec<f64>>,
    jacobian: Vec<Vec<f64>>,
    velocity: Vec<f64>,
    classical_acceleration_bias: Vec<f64>,
}

#[derive(Deserialize)]
struct State {
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    mass_matrix: Vec<Vec<f64>>,
    bias_forces: Vec<f64>,
    gravity_forces: Vec<f64>,
    rnea: Vec<f64>,
    total_mass: f64,
    com: Vec<f64>,
    com_jacobian: Vec<Vec<f64>>,
    centroidal_momentum_matrix: Vec<Vec<f64>>,
    centroidal_momentum: Vec<f64>,
    centroidal_momentum_bias: Vec<f64>,
    frames: HashMap<String, FrameRef>,
}

fn load(name: &str) -> Fixture {
    let path = common::repo_root().join(format!("crates/wbc-dynamics/tests/fixtures/{name}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("fixture parses")
}

fn rows(m: &[Vec<f64>]) -> DMatrix<f64> {
    DMatrix::from_fn(m.len(), m[0].len(), |r, c| m[r][c])
}

fn col(v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_column_slice(v.len(), 1, v)
}

/// Maps the fixture's velocity indices to the model's (the fixture lists its joint names).
struct Perm(Vec<usize>);

impl Perm {
    fn new(model: &Model, names: &[String]) -> Self {
        assert_eq!(
            names.len(),
            model.njoints(),
            "joint count differs from Pinocchio's"
        );
        let mut p: Vec<usize> = (0..6).collect();
        for n in names {
            p.push(
                6 + model
                    .joint_index(n)
                    .unwrap_or_else(|| panic!("model lacks joint {n}")),
            );
        }
        Perm(p)
    }
    /// Fixture velocity vector → model order.
    fn v(&self, x: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; x.len()];
        for (k, &i) in self.0.iter().enumerate() {
            out[i] = x[k];
        }
        out
    }
    fn q(&self, x: &[f64]) -> Vec<f64> {
        let mut out = x[..7].to_vec();
        out.resize(x.len(), 0.0);
        for (k, &i) in self.0.iter().enumerate().skip(6) {
            out[i + 1] = x[k + 1];
        }
        out
    }
    /// Fixture matrix with velocity columns → model column order.
    fn cols(&self, m: &DMatrix<f64>) -> DMatrix<f64> {
        let mut out = m.clone();
        for (k, &i) in self.0.iter().enumerate() {
            out.set_column(i, &m.column(k));
        }
        out
    }
    fn rows_cols(&self, m: &DMatrix<f64>) -> DMatrix<f64> {
        self.cols(&self.cols(m).transpose()).transpose()
    }
}

fn check(what: &str, state: usize, got: &DMatrix<f64>, want: &DMatrix<f64>) {
    let e = common::rel_err(got, want);
    if std::env::var("WBC_SHOW_ERR").is_ok() {
        eprintln!("{state} {what}: {e:e} (norm {:e})", want.norm());
    }
    assert!(
        e <= TOL,
        "state {state}: {what} differs from Pinocchio by {e:e} (relative)"
    );
}

fn compare(model: &Model, fix: &Fixture) {
    let perm = Perm::new(model, &fix.joint_names);
    let mut data = Data::new(model);
    let nv = model.nv();
    let mut jac = DMatrix::zeros(6, nv);
    for (s, st) in fix.states.iter().enumerate() {
        let q = perm.q(&st.q);
        let v = perm.v(&st.v);
        let a = perm.v(&st.a);
        assert!((model.total_mass() - st.total_mass).abs() <= TOL * st.total_mass);

        crba(model, &mut data, &q);
        check("M", s, &data.mass_matrix, &perm.rows_cols(&rows(&st.mass_matrix)));
        nonlinear_effects(model, &mut data, &q, &v);
        check("h", s, &col(data.nle.as_slice()), &col(&perm.v(&st.bias_forces)));
        generalized_gravity(model, &mut data, &q);
        check(
            "g",
            s,
            &col(data.gravity_forces.as_slice()),
            &col(&perm.v(&st.gravity_forces)),
        );
        rnea(model, &mut data, &q, &v, &a);
        check("rnea", s, &col(data.tau.as_slice()), &col(&perm.v(&st.rnea)));

        forward_kinematics(model, &mut data, &q);
        let c = center_of_mass(model, &mut data);
        check("com", s, &col(c.as_slice()), &col(&st.com));
        com_jacobian(model, &mut data);
        check("J_com", s, &data.jcom, &perm.cols(&rows(&st.com_jacobian)));

        ccrba(model, &mut data, &q, &v);
        check(
            "A_g",
            s,
            &data.ag,
            &perm.cols(&rows(&st.centroidal_momentum_matrix)),
        );
        check("h_g", s, &col(data.hg.as_slice()), &col(&st.centroidal_momentum));
        let dh = centroidal_momentum_bias(model, &mut data);
        check(
            "Ȧ_g ν",
            s,
            &col(dh.as_slice()),
            &col(&st.centroidal_momentum_bias),
        );

        forward_kinematics_velocity(model, &mut data, &q, &v);
        for name in &fix.frames {
            let r = &st.frames[name];
            let id = model.frame_id(name).unwrap();
            let x = update_frame_placement(model, &mut data, id);
            check(
                &format!("{name} position"),
                s,
                &col(x.translation.as_slice()),
                &col(&r.translation),
            );
            let rot = DMatrix::from_fn(3, 3, |i, j| x.rotation[(i, j)]);
            check(&format!("{name} rotation"), s, &rot, &rows(&r.rotation));
            frame_jacobian(model, &data, id, &mut jac);
            check(
                &format!("{name} Jacobian"),
                s,
                &jac,
                &perm.cols(&rows(&r.jacobian)),
            );
            let fv = frame_velocity(model, &data, id).to_vec6();
            check(
                &format!("{name} velocity"),
                s,
                &col(fv.as_slice()),
                &col(&r.velocity),
            );
            let jdv = frame_classical_acceleration_bias(model, &data, id).to_vec6();
            check(
                &format!("{name} J̇ν"),
                s,
                &col(jdv.as_slice()),
                &col(&r.classical_acceleration_bias),
            );
        }
        // The lighter passes, each on a Data of its own (nothing left over from the
        // richer ones): placements alone give the frame placements, placements and motion
        // subspaces the frame and CoM Jacobians.
        let mut light = Data::new(model);
        forward_kinematics_placements(model, &mut light, &q);
        for name in &fix.frames {
            let r = &st.frames[name];
            let x = frame_placement(model, &light, model.frame_id(name).unwrap());
            check(
                &format!("{name} position (placements)"),
                s,
                &col(x.translation.as_slice()),
                &col(&r.translation),
            );
            let rot = DMatrix::from_fn(3, 3, |i, j| x.rotation[(i, j)]);
            check(
                &format!("{name} rotation (placements)"),
                s,
                &rot,
                &rows(&r.rotation),
            );
        }
        let mut light = Data::new(model);
        joint_jacobians(model, &mut light, &q);
        for name in &fix.frames {
            let r = &st.frames[name];
            frame_jacobian(model, &light, model.frame_id(name).unwrap(), &mut jac);
            check(
                &format!("{name} Jacobian (joint_jacobians)"),
                s,
                &jac,
                &perm.cols(&rows(&r.jacobian)),
            );
        }
        com_jacobian(model, &mut light);
        check(
            "J_com (joint_jacobians)",
            s,
            &light.jcom,
            &perm.cols(&rows(&st.com_jacobian)),
        );
        check(
            "com (joint_jacobians)",
            s,
            &col(light.com.as_slice()),
            &col(&st.com),
        );
        let mut light = Data::new(model);
        forward_kinematics(model, &mut light, &q);
        ccrba_from_kinematics(model, &mut light, &v);
        check(
            "A_g (from kinematics)",
            s,
            &light.ag,
            &perm.cols(&rows(&st.centroidal_momentum_matrix)),
        );
        check(
            "h_g (from kinematics)",
            s,
            &col(light.hg.as_slice()),
            &col(&st.centroidal_momentum),
        );
        let mut light = Data::new(model);
        generalized_gravity(model, &mut light, &q);
        check(
            "g (fresh)",
            s,
            &col(light.gravity_forces.as_slice()),
            &col(&perm.v(&st.gravity_forces)),
        );
        let _ = DVector::<f64>::zeros(0);
    }
}

#[test]
fn full_model_matches_pinocchio() {
    let model = common::icub();
    let fix = load("full");
    assert!(fix.states.len() >= 20);
    // The joint order is Pinocchio's, not merely a permutation of it.
    assert_eq!(model.joint_names(), fix.joint_names.as_slice());
    compare(&model, &fix);
}

#[test]
fn reduced_model_matches_pinocchio_build_reduced_model() {
    #[derive(Deserialize)]
    struct Locked {
        controlled: Vec<String>,
        locked: HashMap<String, f64>,
    }
    let path = common::repo_root().join("crates/wbc-dynamics/tests/fixtures/reduced_locked.json");
    let locked: Locked = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let full = common::icub();
    let q: Vec<f64> = full
        .joint_names()
        .iter()
        .map(|n| locked.locked.get(n).copied().unwrap_or(0.0))
        .collect();
    let reduced = full.reduced(&locked.controlled, &q).expect("reduce");
    assert_eq!(reduced.njoints(), 23);
    let fix = load("reduced");
    compare(&reduced, &fix);
}
