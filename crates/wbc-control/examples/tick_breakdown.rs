//! Where a control tick's time goes: the dynamics the law needs, as the tick calls them
//! (support-leg kinematics for the odometry, centroidal CRBA, frames, CRBA and nonlinear
//! effects on the centroidal CRBA's kinematics) timed alone, and the whole `update()`; the
//! difference is the law and the hierarchy.
//! `cargo run --release -p wbc-control --example tick_breakdown`.

use std::time::Instant;

use wbc_control::Controller;
use wbc_dynamics::{
    ccrba, crba_from_composite_inertias, forward_kinematics_chain, frame_classical_acceleration_bias,
    frame_jacobian, frame_placement, nonlinear_effects_from_kinematics, Data,
};

#[path = "../tests/common/mod.rs"]
mod common;

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let model = common::reduced_icub();
    let mut ctrl = Controller::new(model.clone(), common::seed_sway()).unwrap();
    let inputs = common::TimedInputs::new(&model);
    let mk = |time| inputs.at(time);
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
        crba_from_composite_inertias(&model, &mut data);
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
