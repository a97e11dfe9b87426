//! Helpers shared by the plant's tests.

#![allow(dead_code)]

use std::path::PathBuf;

use wbc_dynamics::Model;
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

pub mod client;
