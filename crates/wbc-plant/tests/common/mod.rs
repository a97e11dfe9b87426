//! Helpers shared by the plant's tests.

#![allow(dead_code)]

use std::path::PathBuf;

use wbc_dynamics::Model;
use wbc_ipc::ControlMode;
use wbc_plant::{Plant, PlantConfig};

pub fn model_path() -> PathBuf {
    wbc_testkit::model::icub_path()
}

pub fn model() -> Model {
    wbc_testkit::model::icub()
}

/// A plant of the shipped model with the default configuration changed by `edit`.
pub fn plant_with(edit: impl FnOnce(&mut PlantConfig)) -> Plant {
    let mut config = PlantConfig::default();
    edit(&mut config);
    Plant::new(model(), &config).expect("the plant builds")
}

/// A robot tumbling in free flight 10 m above the floor: every joint (the neck too) unheld,
/// undamped and moving, the base translating and turning (the head at about a rad/s), no
/// settling; `edit` changes the rest of the configuration. Far from the floor, with nothing
/// holding a joint, only gravity and the robot's own dynamics act: the smooth motion the
/// free-flight invariants and the IMU's kinematics are checked on.
pub fn tumbling(edit: impl FnOnce(&mut PlantConfig)) -> Plant {
    let mut plant = plant_with(|c| {
        c.joints.held.clear();
        c.joints.damping_scale = 0.0;
        c.initial_posture.settle_time = 0.0;
        // Tumbling counts as a fall (its tilt): integrate on.
        c.fall.rest_after_fall = false;
        edit(c);
    });
    assert!(plant.request_mode(ControlMode::Idle).accepted);
    let mut q = plant.q().to_vec();
    q[2] = 10.0;
    let nv = plant.model().nv();
    let mut v = vec![0.0; nv];
    v[..6].copy_from_slice(&[0.3, -0.2, 1.0, 0.5, -0.8, 0.3]);
    for (k, x) in v[6..].iter_mut().enumerate() {
        *x = 0.8 * (1.7 * k as f64).sin();
    }
    plant.set_state(&q, &v);
    plant
}

pub mod client;
