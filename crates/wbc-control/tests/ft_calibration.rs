//! The foot F/T calibration (docs/control-law.md (19)): the offsets a reading implies, the
//! robot at rest on both feet, from each leg's statics.

mod common;

use nalgebra::{Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wbc_control::config::ControlConfig;
use wbc_control::{law, Controller, Inputs};
use wbc_dynamics::spatial::{axis_angle, Placement};
use wbc_dynamics::{forward_kinematics, frame_placement, Data};

#[test]
fn the_expected_reading_inverts_the_contact_wrench_of_a_reading() {
    let mut rng = ChaCha8Rng::seed_from_u64(19);
    let mut r = |s: f64| rng.random_range(-s..s);
    for _ in 0..200 {
        let placement = |r: &mut dyn FnMut(f64) -> f64| {
            let axis = Vector3::new(r(1.0), r(1.0), r(1.0)).normalize();
            Placement::new(axis_angle(&axis, r(3.0)), Vector3::new(r(0.5), r(0.5), r(0.5)))
        };
        let (sensor, sole) = (placement(&mut r), placement(&mut r));
        let com = Vector3::new(r(0.5), r(0.5), r(0.5));
        let g = Vector3::new(0.0, 0.0, -9.81);
        let w = Vector6::from_fn(|i, _| r(if i < 3 { 300.0 } else { 30.0 }));
        let reading = law::ft_reading_from_contact_wrench(&w, &sensor, &sole, 0.4, &com, &g);
        let back = law::contact_wrench_from_ft(&reading, &sensor, &sole, 0.4, &com, &g);
        assert!((back - w).norm() < 1e-10 * w.norm(), "{back} against {w}");
    }
}

/// At rest on its reference the law's torques hold the robot statically; the rigid-contact
/// dynamics give the wrenches each foot then carries, the sensor model the readings. With
/// offsets added to the readings, the calibration finds them.
#[test]
fn offsets_added_to_static_readings_are_found() {
    let mut ctrl = Controller::new(common::reduced_icub(), ControlConfig::default()).unwrap();
    let model = ctrl.model().clone();
    let s = common::standing_posture(&model);
    let n = s.len();
    let (zeros, ds) = (vec![0.0; n], vec![0.0; n]);
    fn at<'a>(time: f64, s: &'a [f64], ds: &'a [f64], tau: &'a [f64], ft: [[f64; 6]; 2]) -> Inputs<'a> {
        Inputs {
            time,
            joint_positions: s,
            joint_velocities: ds,
            joint_torques: tau,
            ft_left: ft[0],
            ft_right: ft[1],
            imu: None,
        }
    }
    // The holding torques and the contact wrenches they give.
    ctrl.start(&at(0.0, &s, &ds, &zeros, [[0.0; 6]; 2])).unwrap();
    let tau = ctrl
        .update(&at(0.001, &s, &ds, &zeros, [[0.0; 6]; 2]))
        .unwrap()
        .tau_law
        .clone();
    let mut data = Data::new(&model);
    let (acc, f) = common::constrained_dynamics(&ctrl, &mut data, &tau);
    assert!(acc.norm() < 1e-6, "not at rest: ‖ν̇‖ = {}", acc.norm());
    // The readings of calibrated sensors, then raw ones.
    let (q, _) = ctrl.state();
    forward_kinematics(&model, &mut data, q);
    let urdf = model.urdf();
    let mut clean = [[0.0; 6]; 2];
    for (foot, (sole, ft)) in [("l_sole", "l_foot_ft_sensor"), ("r_sole", "r_foot_ft_sensor")]
        .into_iter()
        .enumerate()
    {
        let x_sole = frame_placement(&model, &data, model.frame_id(sole).unwrap());
        let x_ft = frame_placement(&model, &data, model.frame_id(ft).unwrap());
        let below = urdf.rigid_inertia_below(ft).unwrap();
        let w = Vector6::from_fn(|i, _| f[6 * foot + i]);
        clean[foot] = law::ft_reading_from_contact_wrench(
            &w,
            &x_ft,
            &x_sole,
            below.mass,
            &x_ft.transform_point(&below.com()),
            &model.gravity(),
        );
    }
    let offsets = [
        [4.0, -3.0, 5.0, 0.3, -0.5, 0.2],
        [-5.0, 2.5, -4.0, -0.4, 0.5, -0.3],
    ];
    let raw: [[f64; 6]; 2] = std::array::from_fn(|k| std::array::from_fn(|c| clean[k][c] + offsets[k][c]));
    let reading = at(0.002, &s, &ds, &tau, raw);
    ctrl.start(&reading).unwrap();
    ctrl.update(&reading).unwrap();
    let found = ctrl.ft_offsets_at_rest(&reading).expect("six-joint legs");
    for foot in 0..2 {
        for c in 0..6 {
            let e = (found[foot][c] - offsets[foot][c]).abs();
            assert!(
                e < 1e-4,
                "foot {foot} component {c}: {} against {}",
                found[foot][c],
                offsets[foot][c]
            );
        }
    }
    // Taken off, the measured wrenches are the true ones.
    ctrl.set_ft_offsets(found);
    let out = ctrl.update(&at(0.003, &s, &ds, &tau, raw)).unwrap();
    for foot in 0..2 {
        let w = Vector6::from_fn(|i, _| f[6 * foot + i]);
        let e = (out.wrench_meas[foot] - w).norm();
        assert!(e < 1e-3, "foot {foot}: the corrected wrench is {e} off");
    }
}
