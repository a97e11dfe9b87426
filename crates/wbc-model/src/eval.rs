//! Dynamics quantities of a state, in the base velocity convention the user chose.
//!
//! wbc-dynamics works in the body convention `ν_b`. The mixed one is `ν_m = T ν_b` with
//! `T = blkdiag(R, R, I)`, so
//!
//! * matrices acting on velocities (`J`, `A_g`, `J_com`) become `J T⁻¹`, and `M` becomes
//!   `T⁻ᵀ M T⁻¹` (same kinetic energy);
//! * generalised forces become `T⁻ᵀ f` (same power `fᵀν`);
//! * accelerations pick up a velocity term, because `T` moves with the base:
//!   `ν̇_m = T ν̇_b + Ṫ ν_b` with `Ṫ ν_b = (R (ω_b × v_b), 0, 0)`. A mixed acceleration is
//!   therefore the body one `ν̇_b = T⁻¹ ν̇_m − (ω_b × v_b, 0, 0)`.
//!
//! Every bias term (`h`, `J̇ν`, `Ȧ_g ν`) is the value of its quantity when the
//! acceleration *in the declared convention* is zero, so it is evaluated at the body
//! acceleration `−(ω_b × v_b, 0, 0)` rather than at zero; then `τ = M ν̇ + h` and
//! `ẍ = J ν̇ + J̇ν` hold in either convention.

use nalgebra::DMatrix;
use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;
use wbc_dynamics::configuration::{
    base_velocity_mixed_to_body, force_body_to_mixed, jacobian_body_to_mixed, mass_matrix_body_to_mixed,
};
use wbc_dynamics::spatial::Vec3;
use wbc_dynamics::*;

use crate::states::State;

/// Names of the velocity coordinates: the six base ones, then the joints in model order.
pub fn dof_names(model: &Model) -> Vec<String> {
    ["base_vx", "base_vy", "base_vz", "base_wx", "base_wy", "base_wz"]
        .iter()
        .map(|s| s.to_string())
        .chain(model.joint_names().iter().cloned())
        .collect()
}

#[derive(Debug, Serialize)]
pub struct FrameResult {
    /// Origin in world coordinates.
    pub position: [f64; 3],
    /// Orientation in world, row-major (columns are the frame's axes).
    pub rotation: Vec<Vec<f64>>,
    /// 6 × nv: linear velocity of the origin, then angular velocity, world axes.
    pub jacobian: Vec<Vec<f64>>,
    /// `J ν`: linear velocity of the origin, then angular velocity, world axes.
    pub velocity: [f64; 6],
    /// `J̇ ν`: classical acceleration of the origin (and angular acceleration) for zero
    /// acceleration in the declared convention.
    pub classical_acceleration_bias: [f64; 6],
}

/// Frames in the order they were asked for (a JSON object, unlike a Rust map, keeps it).
#[derive(Debug)]
pub struct Frames(pub Vec<(String, FrameResult)>);

impl Serialize for Frames {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (name, f) in &self.0 {
            map.serialize_entry(name, f)?;
        }
        map.end()
    }
}

#[derive(Debug, Serialize)]
pub struct StateResult {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    pub total_mass: f64,
    pub com: [f64; 3],
    pub com_velocity: [f64; 3],
    pub com_jacobian: Vec<Vec<f64>>,
    pub mass_matrix: Vec<Vec<f64>>,
    pub bias_forces: Vec<f64>,
    pub gravity_forces: Vec<f64>,
    pub inverse_dynamics: Vec<f64>,
    pub centroidal_momentum_matrix: Vec<Vec<f64>>,
    pub centroidal_momentum: [f64; 6],
    pub centroidal_momentum_bias: [f64; 6],
    pub frames: Frames,
}

impl StateResult {
    /// The first quantity with an infinite or NaN entry (JSON cannot carry them: serde_json
    /// would print `null`), e.g. after a base placed at 1e200 m.
    pub fn non_finite(&self) -> Option<String> {
        let bad = |x: &[f64]| x.iter().any(|v| !v.is_finite());
        let bad_m = |m: &[Vec<f64>]| m.iter().any(|r| bad(r));
        let checks: [(&str, bool); 11] = [
            ("total_mass", !self.total_mass.is_finite()),
            ("com", bad(&self.com)),
            ("com_velocity", bad(&self.com_velocity)),
            ("com_jacobian", bad_m(&self.com_jacobian)),
            ("mass_matrix", bad_m(&self.mass_matrix)),
            ("bias_forces", bad(&self.bias_forces)),
            ("gravity_forces", bad(&self.gravity_forces)),
            ("inverse_dynamics", bad(&self.inverse_dynamics)),
            (
                "centroidal_momentum_matrix",
                bad_m(&self.centroidal_momentum_matrix),
            ),
            ("centroidal_momentum", bad(&self.centroidal_momentum)),
            ("centroidal_momentum_bias", bad(&self.centroidal_momentum_bias)),
        ];
        if let Some((name, _)) = checks.iter().find(|(_, b)| *b) {
            return Some(name.to_string());
        }
        for (name, f) in &self.frames.0 {
            let parts: [(&str, bool); 5] = [
                ("position", bad(&f.position)),
                ("rotation", bad_m(&f.rotation)),
                ("jacobian", bad_m(&f.jacobian)),
                ("velocity", bad(&f.velocity)),
                ("classical_acceleration_bias", bad(&f.classical_acceleration_bias)),
            ];
            if let Some((part, _)) = parts.iter().find(|(_, b)| *b) {
                return Some(format!("frames.{name}.{part}"));
            }
        }
        None
    }
}

/// Evaluates states of one model; buffers are reused from state to state.
pub struct Evaluator<'m> {
    model: &'m Model,
    data: Data,
    convention: VelocityConvention,
    frames: Vec<(String, FrameId)>,
    jacobian: DMatrix<f64>,
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn six(x: &[f64]) -> [f64; 6] {
    [x[0], x[1], x[2], x[3], x[4], x[5]]
}

fn three(x: &Vec3) -> [f64; 3] {
    [x.x, x.y, x.z]
}

impl<'m> Evaluator<'m> {
    pub fn new(model: &'m Model, convention: VelocityConvention, frames: Vec<(String, FrameId)>) -> Self {
        Self {
            model,
            data: Data::new(model),
            convention,
            frames,
            jacobian: DMatrix::zeros(6, model.nv()),
        }
    }

    /// All quantities of `state`, whose base velocity and acceleration are in the
    /// evaluator's convention.
    pub fn evaluate(&mut self, state: &State) -> StateResult {
        let model = self.model;
        let nv = model.nv();
        let q = &state.q;
        let mixed = self.convention == VelocityConvention::Mixed;

        let mut v_body = state.v.clone();
        let mut a_body = state.a.clone();
        // Body acceleration standing for a zero acceleration in the declared convention.
        let mut a_zero = vec![0.0; nv];
        if mixed {
            base_velocity_mixed_to_body(q, &mut v_body);
            base_velocity_mixed_to_body(q, &mut a_body);
            let lin = Vec3::new(v_body[0], v_body[1], v_body[2]);
            let ang = Vec3::new(v_body[3], v_body[4], v_body[5]);
            let offset = -ang.cross(&lin);
            for k in 0..3 {
                a_body[k] += offset[k];
                a_zero[k] = offset[k];
            }
        }
        let to_mixed_force = |f: &[f64]| -> Vec<f64> {
            let mut f = f.to_vec();
            if mixed {
                force_body_to_mixed(q, &mut f);
            }
            f
        };
        // `X a_zero` for a matrix X on body velocities: only the three linear base
        // columns meet a non-zero entry.
        let bias_offset =
            |m: &DMatrix<f64>, row: usize| -> f64 { (0..3).map(|k| m[(row, k)] * a_zero[k]).sum() };

        let data = &mut self.data;
        crba(model, data, q);
        let mut mass = data.mass_matrix.clone();
        if mixed {
            mass_matrix_body_to_mixed(q, &mut mass);
        }

        rnea(model, data, q, &v_body, &a_zero);
        let bias_forces = to_mixed_force(data.tau.as_slice());
        generalized_gravity(model, data, q);
        let gravity_forces = to_mixed_force(data.gravity_forces.as_slice());
        rnea(model, data, q, &v_body, &a_body);
        let inverse_dynamics = to_mixed_force(data.tau.as_slice());

        ccrba(model, data, q, &v_body);
        let mut momentum_bias = centroidal_momentum_bias(model, data);
        for r in 0..6 {
            momentum_bias[r] += bias_offset(&data.ag, r);
        }
        let mut ag = data.ag.clone();
        let momentum = data.hg;
        let com = data.com;
        let com_velocity = data.vcom;

        com_jacobian(model, data);
        let mut jcom = data.jcom.clone();
        if mixed {
            jacobian_body_to_mixed(q, &mut ag);
            jacobian_body_to_mixed(q, &mut jcom);
        }

        forward_kinematics_velocity(model, data, q, &v_body);
        let mut frames = Vec::with_capacity(self.frames.len());
        for (name, id) in &self.frames {
            let x = frame_placement(model, data, *id);
            frame_jacobian(model, data, *id, &mut self.jacobian);
            let velocity = frame_velocity(model, data, *id).to_vec6();
            let mut acc_bias = frame_classical_acceleration_bias(model, data, *id).to_vec6();
            for r in 0..6 {
                acc_bias[r] += bias_offset(&self.jacobian, r);
            }
            if mixed {
                jacobian_body_to_mixed(q, &mut self.jacobian);
            }
            frames.push((
                name.clone(),
                FrameResult {
                    position: three(&x.translation),
                    rotation: x
                        .rotation
                        .row_iter()
                        .map(|r| r.iter().copied().collect())
                        .collect(),
                    jacobian: rows(&self.jacobian),
                    velocity: six(velocity.as_slice()),
                    classical_acceleration_bias: six(acc_bias.as_slice()),
                },
            ));
        }

        StateResult {
            label: state.label.clone(),
            total_mass: model.total_mass(),
            com: three(&com),
            com_velocity: three(&com_velocity),
            com_jacobian: rows(&jcom),
            mass_matrix: rows(&mass),
            bias_forces,
            gravity_forces,
            inverse_dynamics,
            centroidal_momentum_matrix: rows(&ag),
            centroidal_momentum: six(momentum.as_slice()),
            centroidal_momentum_bias: six(momentum_bias.as_slice()),
            frames: Frames(frames),
        }
    }
}
