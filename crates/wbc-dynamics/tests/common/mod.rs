//! Shared helpers of the wbc-dynamics integration tests.
#![allow(dead_code)]

use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use wbc_dynamics::Model;

// The shipped and the reduced iCub are the test kit's (one copy for every crate).
#[allow(unused_imports)]
pub use wbc_testkit::model::{icub, icub_path, reduced_icub as icub_reduced, repo_root};

/// Random state: base anywhere with any orientation, joints within limits.
pub fn random_state(model: &Model, rng: &mut ChaCha8Rng) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut q = model.neutral();
    for k in 0..3 {
        q[k] = rng.random_range(-1.0..1.0);
    }
    let mut quat = [0.0; 4];
    loop {
        for x in quat.iter_mut() {
            *x = rng.random_range(-1.0..1.0);
        }
        let n = quat.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n > 0.1 && n <= 1.0 {
            quat.iter_mut().for_each(|x| *x /= n);
            break;
        }
    }
    q[3..7].copy_from_slice(&quat);
    for i in 0..model.njoints() {
        let l = model.joint_limits(i);
        let (lo, hi) = if l.lower.is_finite() {
            (l.lower, l.upper)
        } else {
            (-3.0, 3.0)
        };
        q[7 + i] = rng.random_range(lo..=hi);
    }
    let v = (0..model.nv()).map(|_| rng.random_range(-1.0..1.0)).collect();
    let a = (0..model.nv()).map(|_| rng.random_range(-1.0..1.0)).collect();
    (q, v, a)
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Relative Frobenius error `‖a − b‖ / ‖b‖` (absolute below 1e-12).
pub fn rel_err(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    assert_eq!(a.shape(), b.shape());
    let d = (a - b).norm();
    d / b.norm().max(1e-12)
}
