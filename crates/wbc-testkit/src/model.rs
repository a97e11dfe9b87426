//! The models the tests run on and the posture they stand in.

use std::path::PathBuf;

use wbc_dynamics::Model;

/// The repository's root (the tests read the shipped model and configuration from it).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The shipped iCub URDF.
pub fn icub_path() -> PathBuf {
    repo_root().join("models/iCubGenova04/model.urdf")
}

/// The shipped iCub, every joint of its URDF.
pub fn icub() -> Model {
    Model::from_urdf_file(icub_path()).expect("the shipped model loads")
}

/// The reduced model of the balancing controller: the joints of
/// [`wbc_icub::CONTROLLED_JOINTS`] in the URDF's order, the others locked at 0.
pub fn reduced_icub() -> Model {
    let full = icub();
    let keep: Vec<&str> = full
        .joint_names()
        .iter()
        .map(|s| s.as_str())
        .filter(|n| wbc_icub::is_controlled(n))
        .collect();
    full.reduced(&keep, &vec![0.0; full.njoints()])
        .expect("the reduction of the shipped model")
}

/// The standing posture ([`wbc_icub::STANDING_POSTURE`]) in `model`'s joint order.
pub fn standing_posture(model: &Model) -> Vec<f64> {
    model
        .joint_names()
        .iter()
        .map(|n| wbc_icub::standing_position(n))
        .collect()
}
