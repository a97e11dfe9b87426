//! The take-over's blend (docs/control-law.md, *Output stage*, (13)): the output starts at
//! the measured torques, the law acts at full gain from the first tick, and what fades
//! out over `blend_s` is the constant difference between the measured torques and the
//! law's first torques.

mod common;

use wbc_control::config::ControlConfig;
use wbc_control::Controller;

/// The smoothstep of (13).
fn beta(t: f64, blend_s: f64) -> f64 {
    let b = (t / blend_s).clamp(0.0, 1.0);
    b * b * (3.0 - 2.0 * b)
}

/// The shipped law with a 1 s blend, no friction feed-forward and no rate limit (so the
/// output stage is (13) alone), started on `inputs` with measured torques far from the
/// law's.
fn started(inputs: &mut common::TimedInputs) -> Controller {
    let model = common::reduced_icub();
    let cfg = ControlConfig {
        blend_s: 1.0,
        torque_rate_limit: 1e12,
        friction_compensation: 0.0,
        ..common::seed_sway()
    };
    for (i, t) in inputs.torques.iter_mut().enumerate() {
        *t = 3.0 * (0.7 * i as f64).cos();
    }
    let mut ctrl = Controller::new(model, cfg).unwrap();
    ctrl.start(&inputs.at(0.0)).unwrap();
    ctrl
}

#[test]
fn the_blend_starts_at_the_measured_torques_and_fades_a_constant_offset() {
    let mut inputs = common::TimedInputs::new(&common::reduced_icub());
    let mut ctrl = started(&mut inputs);
    let measured = inputs.torques.clone();
    let first = ctrl.update(&inputs.at(0.001)).unwrap().clone();
    let offset: Vec<f64> = measured.iter().zip(&first.tau_law).map(|(m, l)| m - l).collect();
    assert!(
        offset.iter().any(|o| o.abs() > 1.0),
        "the measured torques must differ from the law's for the test to mean anything"
    );
    let b1 = beta(0.001, 1.0);
    for i in 0..measured.len() {
        let expected = measured[i] + b1 * (first.tau_law[i] - measured[i]);
        assert!(
            (first.tau[i] - expected).abs() < 1e-9,
            "joint {i} at the first tick: {} vs {expected}",
            first.tau[i]
        );
    }
    // Later ticks move the state (the joints' velocities change, the posture is
    // disturbed): the law's torques change, the offset does not.
    for (k, t) in [0.1, 0.35, 0.5, 0.8, 0.999, 1.0, 1.5].into_iter().enumerate() {
        inputs.velocities[k] += 0.05;
        inputs.positions[k + 3] += 0.01;
        let out = ctrl.update(&inputs.at(t)).unwrap();
        let fade = 1.0 - beta(t, 1.0);
        for i in 0..measured.len() {
            let expected = out.tau_law[i] + fade * offset[i];
            assert!(
                (out.tau[i] - expected).abs() < 1e-9,
                "joint {i} at t = {t} s: {} vs {expected}",
                out.tau[i]
            );
        }
        if t >= 1.0 {
            assert_eq!(out.tau, out.tau_law, "after the blend the output is the law's");
            assert_eq!(out.blend, 1.0);
        }
    }
}

/// Halfway through the blend, a disturbance of the state changes the output by the full
/// change of the law's torques: the feedback is not scaled down by the blend (a blend that
/// mixed the two torques, `(1 − β) τ_m + β τ_law`, would pass on half of it).
#[test]
fn halfway_through_the_blend_the_law_acts_at_full_gain() {
    let run = |disturb: bool| {
        let mut inputs = common::TimedInputs::new(&common::reduced_icub());
        let mut ctrl = started(&mut inputs);
        ctrl.update(&inputs.at(0.001)).unwrap();
        if disturb {
            for (i, p) in inputs.positions.iter_mut().enumerate() {
                *p += 0.02 * (1.3 * i as f64).sin();
            }
        }
        ctrl.update(&inputs.at(0.5)).unwrap().clone()
    };
    let (calm, pushed) = (run(false), run(true));
    let mut moved = 0.0f64;
    for i in 0..calm.tau.len() {
        let law = pushed.tau_law[i] - calm.tau_law[i];
        let out = pushed.tau[i] - calm.tau[i];
        assert!(
            (out - law).abs() < 1e-9,
            "joint {i}: output moved {out}, the law {law}"
        );
        moved = moved.max(law.abs());
    }
    assert!(
        moved > 0.1,
        "the disturbance must move the law's torques ({moved} N·m)"
    );
}
