//! Criterion benchmarks of every wbc-dynamics algorithm on the shipped iCub, full (32
//! joints) and reduced to the 23 joints of the balancing controllers, at one seeded random
//! state each. Measurement times are short so that `cargo bench -p wbc-dynamics` stays
//! within a few minutes on a 2-core machine; for the comparison with Pinocchio see
//! `scripts/bench-vs-pinocchio` and docs/benchmarks.md.
//!
//! Functions that read kinematics from `Data` (`centroidal_momentum_bias`, `com_jacobian`,
//! `frame_jacobian`) are timed alone, with the algorithm they depend on run once before.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode};
use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use wbc_dynamics::*;

mod common;

/// The seed of `bench_algorithms`, so that state 0 there is the state here.
const SEED: u64 = 7;

fn bench_model(c: &mut Criterion, group_name: &str, model: &Model) {
    let s = common::random_state(model, &mut ChaCha8Rng::seed_from_u64(SEED));
    let (q, v, a, tau) = (&s.q, &s.v, &s.a, &s.tau);
    let mut data = Data::new(model);
    let sole = model.frame_id("l_sole").expect("the iCub has an l_sole frame");
    let mut jac = DMatrix::zeros(6, model.nv());
    let mut g = c.benchmark_group(group_name);
    // Equal samples of ~5 ms rather than criterion's linearly growing ones: on a shared
    // 2-core machine a sample that long is mostly one scheduler slice, so the median of
    // the samples reads the uncontended cost instead of the neighbours' builds.
    g.sampling_mode(SamplingMode::Flat);

    g.bench_function("forward_kinematics", |b| {
        b.iter(|| forward_kinematics(model, &mut data, black_box(q)))
    });
    g.bench_function("forward_kinematics_velocity", |b| {
        b.iter(|| forward_kinematics_velocity(model, &mut data, black_box(q), black_box(v)))
    });
    g.bench_function("crba", |b| b.iter(|| crba(model, &mut data, black_box(q))));
    g.bench_function("rnea", |b| {
        b.iter(|| {
            rnea(model, &mut data, black_box(q), black_box(v), black_box(a));
        })
    });
    g.bench_function("nonlinear_effects", |b| {
        b.iter(|| {
            nonlinear_effects(model, &mut data, black_box(q), black_box(v));
        })
    });
    g.bench_function("generalized_gravity", |b| {
        b.iter(|| {
            generalized_gravity(model, &mut data, black_box(q));
        })
    });
    g.bench_function("ccrba", |b| {
        b.iter(|| ccrba(model, &mut data, black_box(q), black_box(v)))
    });

    ccrba(model, &mut data, q, v);
    g.bench_function("centroidal_momentum_bias", |b| {
        b.iter(|| centroidal_momentum_bias(model, black_box(&mut data)))
    });

    forward_kinematics(model, &mut data, q);
    g.bench_function("com_jacobian", |b| {
        b.iter(|| com_jacobian(model, black_box(&mut data)))
    });
    g.bench_function("frame_jacobian_l_sole", |b| {
        b.iter(|| frame_jacobian(model, black_box(&data), sole, &mut jac))
    });

    g.bench_function("forward_dynamics", |b| {
        b.iter(|| {
            forward_dynamics(model, &mut data, black_box(q), black_box(v), black_box(tau), None)
                .expect("the mass matrix of a random state is positive definite")
                .sum()
        })
    });
    g.finish();
}

fn algorithms(c: &mut Criterion) {
    let path = common::icub_path();
    let full = Model::from_urdf_file(&path).unwrap_or_else(|e| panic!("loading {}: {e}", path.display()));
    let reduced = common::reduced_icub(&full).unwrap_or_else(|e| panic!("reducing {}: {e}", path.display()));
    assert_eq!(full.njoints(), 32, "{} is not the 32-joint iCub", path.display());
    assert_eq!(reduced.njoints(), 23, "the reduced iCub should keep 23 joints");
    bench_model(c, "full_32", &full);
    bench_model(c, "reduced_23", &reduced);
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1))
        .sample_size(200)
        .without_plots();
    targets = algorithms
}
criterion_main!(benches);
