//! Where a control tick's time goes: the dynamics the law needs, as the tick calls them
//! (support-leg kinematics for the odometry, centroidal CRBA, frames, CRBA and nonlinear
//! effects on the centroidal CRBA's kinematics) timed alone, and the whole `update()`; the
//! difference is the law and the hierarchy.
//! `cargo run --release -p wbc-control --example tick_breakdown`.

use std::time::Instant;

use wbc_control::config::{ComReference, ControlConfig};
use wbc_control::{Controller, Inputs};
use wbc_dynamics::{
    ccrba, crba_from_kinematics, forward_kinematics_chain, frame_classical_acceleration_bias, frame_jacobian,
    frame_placement, nonlinear_effects_from_kinematics, Data, Model,
};

fn reduced_icub() -> Model {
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

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let cfg = ControlConfig {
        com_reference: ComReference::Sinusoid {
            amplitude: 0.02,
            frequency: 0.15,
            axis: [0.0, 1.0, 0.0],
            ramp_s: 1.5,
            start_s: 0.0,
        },
        ..ControlConfig::default()
    };
    let model = reduced_icub();
    let mut ctrl = Controller::new(model.clone(), cfg).unwrap();
    let s: Vec<f64> = model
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
        .collect();
    let ds: Vec<f64> = (0..s.len()).map(|i| 0.01 * (i as f64).sin()).collect();
    let tau = vec![0.0; s.len()];
    let mk = |time| Inputs {
        time,
        joint_positions: &s,
        joint_velocities: &ds,
        joint_torques: &tau,
        ft_left: [0.0, 0.0, 150.0, 0.0, 0.0, 0.0],
        ft_right: [0.0, 0.0, 150.0, 0.0, 0.0, 0.0],
    };
    ctrl.start(&mk(0.0)).unwrap();
    const N: usize = 20_000;
    let mut t = 0.0;
    let mut whole = Vec::with_capacity(N);
    for _ in 0..N {
        t += 1e-3;
        let a = Instant::now();
        std::hint::black_box(ctrl.update(&mk(t)).unwrap());
        whole.push(a.elapsed().as_secs_f64() * 1e6);
    }
    let (q, v) = ctrl.state();
    let (q, v) = (q.to_vec(), v.to_vec());
    let mut data = Data::new(&model);
    let mut jac = nalgebra::DMatrix::zeros(6, model.nv());
    let soles = [
        model.frame_id("l_sole").unwrap(),
        model.frame_id("r_sole").unwrap(),
    ];
    let mut dyn_t = Vec::with_capacity(N);
    for _ in 0..N {
        let a = Instant::now();
        forward_kinematics_chain(&model, &mut data, &q, soles[0]);
        frame_jacobian(&model, &data, soles[0], &mut jac);
        ccrba(&model, &mut data, &q, &v);
        for &f in &soles {
            std::hint::black_box(frame_placement(&model, &data, f));
            frame_jacobian(&model, &data, f, &mut jac);
            std::hint::black_box(frame_classical_acceleration_bias(&model, &data, f));
        }
        crba_from_kinematics(&model, &mut data);
        nonlinear_effects_from_kinematics(&model, &mut data, &v);
        dyn_t.push(a.elapsed().as_secs_f64() * 1e6);
    }
    let (w, d) = (percentile(&mut whole, 0.5), percentile(&mut dyn_t, 0.5));
    let w99 = percentile(&mut whole, 0.99);
    println!(
        "update() median {w:.2} µs, p99 {w99:.2} µs; dynamics alone {d:.2} µs; law + hierarchy ≈ {:.2} µs",
        w - d
    );
}
