//! The soft contact: Coulomb friction, sticking, lift-off; and the sensor options.

mod common;

use wbc_plant::config::PushConfig;
use wbc_plant::Plant;

fn pushed(mu: f64, force: [f64; 3]) -> Plant {
    common::plant_with(|c| {
        c.contact.friction = mu;
        c.pushes.push(PushConfig {
            link: "root_link".into(),
            force,
            torque: [0.0; 3],
            start: 0.05,
            duration: 0.3,
        });
    })
}

/// Runs `ticks` and returns the largest ratio |f_t| / f_n over both feet and all ticks.
fn run(plant: &mut Plant, ticks: usize) -> f64 {
    let mut worst: f64 = 0.0;
    for _ in 0..ticks {
        plant.step().unwrap();
        for w in plant.truth().contact_wrench {
            assert!(w[2] >= 0.0, "the floor pulled a foot: {w:?}");
            if w[2] > 1.0 {
                worst = worst.max(w[0].hypot(w[1]) / w[2]);
            }
        }
    }
    worst
}

#[test]
fn feet_slide_on_the_friction_cone_when_pushed_beyond_it() {
    // 30 N sideways against μ m g ≈ 16 N: the robot must slide, with the friction force
    // on the cone.
    let mu = 0.05;
    let mut plant = pushed(mu, [0.0, 30.0, 0.0]);
    let start = plant.truth().sole_position;
    let ratio = run(&mut plant, 400);
    let end = plant.truth().sole_position;
    let slid = (end[0][1] - start[0][1]).min(end[1][1] - start[1][1]);
    assert!(
        slid > 5e-3,
        "both soles must slide along the push (slid {slid} m)"
    );
    assert!(
        ratio <= mu * (1.0 + 1e-6),
        "friction {ratio} f_n exceeds the cone μ = {mu}"
    );
    assert!(
        ratio > 0.99 * mu,
        "while sliding the friction sits on the cone ({ratio})"
    );
}

#[test]
fn feet_stick_inside_the_friction_cone() {
    let mu = 0.5;
    let mut plant = pushed(mu, [0.0, 30.0, 0.0]);
    let start = plant.truth().sole_position;
    let ratio = run(&mut plant, 400);
    let end = plant.truth().sole_position;
    for (a, b) in start.iter().zip(&end) {
        let d = (a[0] - b[0]).hypot(a[1] - b[1]);
        assert!(d < 1e-4, "a sole slid {d} m inside the cone");
    }
    assert!(ratio < mu, "{ratio}");
    assert!(!plant.truth().fell);
}

#[test]
fn a_foot_lifts_off_when_pushed_sideways_hard() {
    // A hard push at the base tips the robot onto one foot: the other foot's corners
    // must leave the floor (no adhesion) and its normal force must vanish.
    let mut plant = common::plant_with(|c| {
        c.pushes.push(PushConfig {
            link: "root_link".into(),
            force: [0.0, 120.0, 0.0],
            torque: [0.0; 3],
            start: 0.0,
            duration: 0.15,
        });
    });
    let mut lifted = false;
    for _ in 0..300 {
        plant.step().unwrap();
        let t = plant.truth();
        if t.contact_points_active[1] == 0 {
            lifted = true;
            assert_eq!(t.contact_wrench[1], [0.0; 6]);
        }
    }
    assert!(lifted, "the right foot never left the floor");
}

#[test]
fn noise_offset_and_quantisation_are_as_configured() {
    let offset = [1.0, -2.0, 3.0, 0.1, -0.2, 0.3];
    let make = |seed| {
        common::plant_with(|c| {
            c.initial_posture.settle_time = 0.2;
            c.sensors.seed = seed;
            c.sensors.ft_force_noise = 0.5;
            c.sensors.ft_torque_noise = 0.02;
            c.sensors.encoder_resolution = 1e-3;
            c.sensors.ft_offset.insert("r_leg_ft".into(), offset);
        })
    };
    let (mut a, mut b, mut c) = (make(3), make(3), make(4));
    let mut sum = [0.0; 6];
    let mut sq = [0.0; 6];
    let n = 2000;
    let mut same_as_other_seed = 0;
    for _ in 0..n {
        a.step().unwrap();
        b.step().unwrap();
        c.step().unwrap();
        assert_eq!(a.ft_readings(), b.ft_readings(), "same seed, same noise");
        if a.ft_readings()[0][0] == c.ft_readings()[0][0] {
            same_as_other_seed += 1;
        }
        for k in 0..6 {
            let e = a.ft_readings()[3][k] - a.ft_true()[3][k] - offset[k];
            sum[k] += e;
            sq[k] += e * e;
        }
        for q in a.joint_positions() {
            let steps = q / 1e-3;
            assert!(
                (steps - steps.round()).abs() < 1e-6,
                "{q} is not a multiple of the resolution"
            );
        }
    }
    assert!(same_as_other_seed < 5);
    for k in 0..6 {
        let sigma = if k < 3 { 0.5 } else { 0.02 };
        let mean = sum[k] / n as f64;
        let sd = (sq[k] / n as f64 - mean * mean).sqrt();
        // Standard errors: σ/√n for the mean, σ/√(2n) for the deviation.
        assert!(
            mean.abs() < 5.0 * sigma / (n as f64).sqrt(),
            "component {k}: mean {mean}"
        );
        assert!(
            (sd / sigma - 1.0).abs() < 0.1,
            "component {k}: deviation {sd}, configured {sigma}"
        );
    }
}
