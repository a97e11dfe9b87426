//! The joints' viscous friction fed forward: the commanded torque is the law's plus
//! `scale · b_i ṡ_i`, with `b_i` the URDF's `<dynamics damping>`.

mod common;

use wbc_control::config::ControlConfig;
use wbc_control::Controller;

/// Fully blended in, no rate limit: the output is the law's torque plus the friction term.
fn torques(scale: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let model = common::reduced_icub();
    let cfg = ControlConfig {
        blend_s: 0.0,
        torque_rate_limit: 1e12,
        friction_compensation: scale,
        ..common::seed_sway()
    };
    let inputs = common::TimedInputs::new(&model);
    let mut ctrl = Controller::new(model, cfg).unwrap();
    ctrl.start(&inputs.at(0.0)).unwrap();
    let out = ctrl.update(&inputs.at(0.001)).unwrap();
    (out.tau.clone(), out.tau_law.clone(), inputs.velocities.clone())
}

#[test]
fn the_output_adds_the_urdf_joint_damping_times_the_velocity() {
    let model = common::reduced_icub();
    let (tau1, law1, v) = torques(1.0);
    let (tau0, law0, _) = torques(0.0);
    let (tau_half, _, _) = torques(0.5);
    // The law itself does not change.
    assert_eq!(law1, law0);
    assert_eq!(tau0, law0, "without compensation the output is the law's torque");
    let mut nonzero = 0;
    for i in 0..v.len() {
        // The shipped URDF: 0.223 N·m·s/rad on the legs, 0.1 elsewhere, read here from the
        // model the plant also simulates.
        let b = model.joint_damping(i);
        assert!(b > 0.0, "joint {i} has no damping in the model");
        let expected = b * v[i];
        assert!(
            (tau1[i] - tau0[i] - expected).abs() < 1e-12,
            "joint {i}: {} vs {expected}",
            tau1[i] - tau0[i]
        );
        assert!(
            (tau_half[i] - tau0[i] - 0.5 * expected).abs() < 1e-12,
            "joint {i} at half scale"
        );
        nonzero += usize::from(expected.abs() > 1e-6);
    }
    assert!(nonzero > 10, "the test velocities must move most joints");
}

#[test]
fn a_compensation_outside_0_to_2_is_refused() {
    for bad in [-0.1, 2.5, f64::NAN, f64::INFINITY] {
        let cfg = ControlConfig {
            friction_compensation: bad,
            ..ControlConfig::default()
        };
        let e = Controller::new(common::reduced_icub(), cfg)
            .err()
            .expect("refused");
        assert!(e.to_string().contains("friction_compensation"), "{e}");
    }
}
