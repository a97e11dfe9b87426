//! The law in closed loop with the rigid-contact dynamics it is derived from (1a)–(1b),
//! in process, at 1 kHz: is the closed loop stable, does it track the seed's sway, does it
//! reject a push? (The plant-in-the-loop tests in `tests/` use the compliant-contact plant
//! over real channels; this one isolates the law.)

mod common;

use nalgebra::{DMatrix, DVector, Vector3};
use wbc_control::config::*;
use wbc_control::{Controller, Inputs};
use wbc_dynamics::configuration::integrate;
use wbc_dynamics::spatial::Placement;
use wbc_dynamics::*;

struct Sim {
    model: Model,
    data: Data,
    q: Vec<f64>,
    v: Vec<f64>,
    soles: [FrameId; 2],
    sole0: [Placement; 2],
    jac: DMatrix<f64>,
}

impl Sim {
    /// The robot standing with its left sole at the world origin.
    fn standing(model: Model) -> Self {
        let mut data = Data::new(&model);
        let mut q = model.neutral();
        q[7..].copy_from_slice(&common::standing_posture(&model));
        let soles = [
            model.frame_id("l_sole").unwrap(),
            model.frame_id("r_sole").unwrap(),
        ];
        forward_kinematics(&model, &mut data, &q);
        let base = frame_placement(&model, &data, soles[0]).inverse();
        q[..3].copy_from_slice(base.translation.as_slice());
        q[3..7].copy_from_slice(&wbc_dynamics::spatial::rotation_to_quaternion_xyzw(
            &base.rotation,
        ));
        forward_kinematics(&model, &mut data, &q);
        let sole0 = [
            frame_placement(&model, &data, soles[0]),
            frame_placement(&model, &data, soles[1]),
        ];
        let nv = model.nv();
        Self {
            v: vec![0.0; nv],
            jac: DMatrix::zeros(6, nv),
            model,
            data,
            q,
            soles,
            sole0,
        }
    }

    /// One step of rigid-contact dynamics with Baumgarte stabilisation of the soles.
    /// Returns the contact wrenches (left then right).
    fn step(&mut self, tau: &[f64], ext: Option<(FrameId, Vector3<f64>)>, dt: f64) -> DVector<f64> {
        let (model, nv) = (&self.model, self.model.nv());
        crba(model, &mut self.data, &self.q);
        let m = self.data.mass_matrix.clone();
        nonlinear_effects(model, &mut self.data, &self.q, &self.v);
        let mut rhs = DVector::zeros(nv + 12);
        for i in 0..nv {
            rhs[i] = -self.data.nle[i] + if i >= 6 { tau[i - 6] } else { 0.0 };
        }
        forward_kinematics_velocity(model, &mut self.data, &self.q, &self.v);
        if let Some((frame, force)) = ext {
            frame_jacobian(model, &self.data, frame, &mut self.jac);
            for i in 0..nv {
                rhs[i] += (0..3).map(|k| self.jac[(k, i)] * force[k]).sum::<f64>();
            }
        }
        let mut kkt = DMatrix::zeros(nv + 12, nv + 12);
        kkt.view_mut((0, 0), (nv, nv)).copy_from(&m);
        let w = 40.0;
        for foot in 0..2 {
            frame_jacobian(model, &self.data, self.soles[foot], &mut self.jac);
            kkt.view_mut((nv + 6 * foot, 0), (6, nv)).copy_from(&self.jac);
            kkt.view_mut((0, nv + 6 * foot), (nv, 6))
                .copy_from(&(-self.jac.transpose()));
            let jdv = frame_classical_acceleration_bias(model, &self.data, self.soles[foot]).to_vec6();
            let vel = &self.jac * DVector::from_column_slice(&self.v);
            let x = frame_placement(model, &self.data, self.soles[foot]);
            let dp = x.translation - self.sole0[foot].translation;
            let dr = x.rotation * self.sole0[foot].rotation.transpose();
            let dth = 0.5
                * Vector3::new(
                    dr[(2, 1)] - dr[(1, 2)],
                    dr[(0, 2)] - dr[(2, 0)],
                    dr[(1, 0)] - dr[(0, 1)],
                );
            for r in 0..6 {
                let e = if r < 3 { dp[r] } else { dth[r - 3] };
                rhs[nv + 6 * foot + r] = -jdv[r] - 2.0 * w * vel[r] - w * w * e;
            }
        }
        let sol = kkt.lu().solve(&rhs).expect("KKT solvable");
        for i in 0..nv {
            self.v[i] += dt * sol[i];
        }
        let q = self.q.clone();
        integrate(model, &q, &self.v, dt, &mut self.q);
        sol.rows(nv, 12).into_owned()
    }

    fn com(&mut self) -> Vector3<f64> {
        forward_kinematics(&self.model, &mut self.data, &self.q);
        center_of_mass(&self.model, &mut self.data)
    }
}

struct Run {
    rms: f64,
    max: f64,
    min_fz: f64,
    err_after_push: f64,
}

fn seed_experiment(seconds: f64, push: Option<(f64, f64, Vector3<f64>)>) -> Run {
    let model = common::reduced_icub();
    let cfg = ControlConfig {
        blend_s: 0.0,
        // This simulation's joints have no friction: nothing to compensate.
        friction_compensation: 0.0,
        ..common::seed_sway()
    };
    let mut sim = Sim::standing(model.clone());
    let chest = model.frame_id("chest").unwrap();
    let mut ctrl = Controller::new(model, cfg).unwrap();
    let dt = 1e-3;
    let n = ctrl.model().njoints();
    let zeros = vec![0.0; n];
    let mut tau = vec![0.0; n];
    let (mut sq, mut count, mut max, mut min_fz, mut err_after_push) =
        (0.0, 0, 0.0f64, f64::INFINITY, 0.0f64);
    let steps = (seconds / dt) as usize;
    for k in 0..steps {
        let t = k as f64 * dt;
        let inputs = Inputs {
            time: t,
            joint_positions: &sim.q[7..],
            joint_velocities: &sim.v[6..],
            joint_torques: &zeros,
            ft_left: [0.0; 6],
            ft_right: [0.0; 6],
            imu: None,
        };
        if k == 0 {
            ctrl.start(&inputs).unwrap();
        }
        let out = ctrl.update(&inputs).unwrap_or_else(|e| panic!("t = {t:.3}: {e}"));
        tau.copy_from_slice(&out.tau);
        let com_ref = out.com_ref;
        let com = sim.com();
        let err = com[1] - com_ref[1];
        if t >= 1.0 {
            sq += err * err;
            count += 1;
            max = max.max(err.abs());
        }
        let ext = push.and_then(|(start, dur, f)| (t >= start && t < start + dur).then_some((chest, f)));
        if let Some((start, dur, _)) = push {
            if t >= start + dur + 2.0 {
                err_after_push = err_after_push.max((com - com_ref).norm());
            }
        }
        let f = sim.step(&tau, ext, dt);
        min_fz = min_fz.min(f[2]).min(f[8]);
    }
    Run {
        rms: (sq / count as f64).sqrt(),
        max,
        min_fz,
        err_after_push,
    }
}

#[test]
fn seed_sway_is_tracked_with_rigid_contacts() {
    let r = seed_experiment(10.0, None);
    eprintln!(
        "sway: rms {:.3} mm, max {:.3} mm, min f_z {:.1} N",
        r.rms * 1e3,
        r.max * 1e3,
        r.min_fz
    );
    assert!(r.rms < 0.5e-3, "RMS CoM error {:.3} mm", r.rms * 1e3);
    assert!(r.max < 1.5e-3, "max CoM error {:.3} mm", r.max * 1e3);
    assert!(r.min_fz > 0.0, "a foot pulled: {:.1} N", r.min_fz);
}

fn lateral_push(newtons: f64) {
    let r = seed_experiment(8.0, Some((4.0, 0.1, Vector3::new(0.0, newtons, 0.0))));
    eprintln!(
        "{newtons} N push: min f_z {:.1} N, CoM error 2 s after {:.3} mm",
        r.min_fz,
        r.err_after_push * 1e3
    );
    assert!(r.min_fz > 0.0, "a foot pulled: {:.1} N", r.min_fz);
    assert!(
        r.err_after_push < 2e-3,
        "CoM error {:.3} mm 2 s after the push",
        r.err_after_push * 1e3
    );
}

#[test]
fn a_30_newton_lateral_push_at_the_chest_is_rejected() {
    lateral_push(30.0);
}

#[test]
fn a_60_newton_lateral_push_at_the_chest_is_rejected() {
    lateral_push(60.0);
}
