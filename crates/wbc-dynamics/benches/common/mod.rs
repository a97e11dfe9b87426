//! The benchmark models and states, shared by the criterion benchmarks and
//! `examples/bench_algorithms.rs` (which includes this file by path), so that both time
//! the same inputs.

use std::path::{Path, PathBuf};

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use wbc_dynamics::{Model, ModelError};

/// The shipped full iCub model.
pub fn icub_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/iCubGenova04/model.urdf")
}

/// The 23 joints of the iCub balancing controllers: everything but the neck and wrists,
/// which are locked at zero.
pub fn reduced_icub(full: &Model) -> Result<Model, ModelError> {
    let keep: Vec<&str> = full
        .joint_names()
        .iter()
        .map(String::as_str)
        .filter(|n| !n.starts_with("neck_") && !n.contains("wrist"))
        .collect();
    full.reduced(&keep, &vec![0.0; full.njoints()])
}

/// One benchmark state: configuration, velocity, acceleration and joint torques.
pub struct State {
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
    /// One torque per joint (the base is unactuated).
    pub tau: Vec<f64>,
}

/// Base anywhere within a metre of the origin with any orientation, joints uniform within
/// their limits: the configurations a balancing robot can be in, not just near-neutral ones.
pub fn random_state(model: &Model, rng: &mut ChaCha8Rng) -> State {
    let mut q = model.neutral();
    for x in &mut q[..3] {
        *x = rng.random_range(-1.0..1.0);
    }
    // Rejection sampling inside the unit ball gives a uniformly distributed orientation.
    let quat = loop {
        let c: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let n = c.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n > 0.1 && n <= 1.0 {
            break c.map(|x| x / n);
        }
    };
    q[3..7].copy_from_slice(&quat);
    for i in 0..model.njoints() {
        let l = model.joint_limits(i);
        let (lo, hi) = if l.lower.is_finite() && l.upper.is_finite() {
            (l.lower, l.upper)
        } else {
            (-3.0, 3.0)
        };
        q[7 + i] = rng.random_range(lo..=hi);
    }
    let mut uniform = |n: usize, r: f64| (0..n).map(|_| rng.random_range(-r..r)).collect::<Vec<f64>>();
    State {
        v: uniform(model.nv(), 1.0),
        a: uniform(model.nv(), 1.0),
        tau: uniform(model.njoints(), 10.0),
        q,
    }
}
