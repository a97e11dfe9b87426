//! One control tick (leg odometry, dynamics, the law) on the shipped iCub, reduced to the
//! 23 controlled joints. `cargo bench -p wbc-control`.

use criterion::{criterion_group, criterion_main, Criterion};
use wbc_control::config::{ComReference, ControlConfig};
use wbc_control::{Controller, Inputs};
use wbc_dynamics::Model;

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

fn bench(c: &mut Criterion) {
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
    let mut ctrl = Controller::new(reduced_icub(), cfg).unwrap();
    let s: Vec<f64> = ctrl
        .model()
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
    let mut t = 0.0;
    let mk = |time| Inputs {
        time,
        joint_positions: &s,
        joint_velocities: &ds,
        joint_torques: &tau,
        ft_left: [0.0, 0.0, 150.0, 0.0, 0.0, 0.0],
        ft_right: [0.0, 0.0, 150.0, 0.0, 0.0, 0.0],
    };
    ctrl.start(&mk(0.0)).unwrap();
    c.bench_function("controller_tick_23_joints", |b| {
        b.iter(|| {
            t += 1e-3;
            ctrl.update(&mk(t)).unwrap().tau[0]
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
