//! The contact-wrench-cone distribution QP alone, warm and cold, feasible and not, and
//! clarabel on the same problem (why the tick does not call a general solver).
//! `cargo bench -p wbc-control --bench qp`.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Matrix3, Vector3, Vector6};
use std::hint::black_box;
use wbc_control::config::Distribution;
use wbc_control::{law, ContactDistribution};
use wbc_dynamics::spatial::Placement;

#[path = "../tests/reference/mod.rs"]
mod reference;

/// The standing iCub's problem: feet 14 cm apart, the CoM 0.5 m up, `Ḣ*` a lateral
/// push of `lateral` N plus the roll moment it takes.
fn case(lateral: f64, roll: f64) -> reference::Case {
    let left = Placement::new(Matrix3::identity(), Vector3::new(0.0, 0.07, 0.0));
    let right = Placement::new(Matrix3::identity(), Vector3::new(0.0, -0.07, 0.0));
    let com = Vector3::new(0.02, 0.0, 0.5);
    let a = law::wrench_map(&left.translation, &right.translation, &com);
    let fg = law::gravity_wrench(33.0, &Vector3::new(0.0, 0.0, -9.81));
    reference::Case {
        a,
        soles: [left, right],
        hdot: Vector6::new(0.0, lateral, 0.0, roll, 0.0, 0.0),
        fg,
    }
}

fn bench(c: &mut Criterion) {
    let cfg = Distribution::default();
    let mut dist = ContactDistribution::new(&cfg);
    let mut k = 0u32;
    // Warm: Ḣ* sways a little from tick to tick, as under the seed's reference.
    c.bench_function("distribution_qp_warm_feasible", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let s = (k % 1000) as f64 * 1e-3;
            let p = case(8.0 * s, -2.0 * s);
            black_box(dist.solve(&p.a, &p.soles, &p.hdot, &p.fg).unwrap().wrenches[0][2])
        })
    });
    // The load mostly on the right foot, the left one's CoP on its edge and a yaw-friction
    // row active: feasible, three rows in the warm set. (Up to December 2026 this case was
    // a 30 N push with a 28 N·m roll moment, which is beyond the cones: stage 1 proved it
    // infeasible and stage 2 ran, so it timed the infeasible path twice.)
    c.bench_function("distribution_qp_warm_edge", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let s = (k % 1000) as f64 * 1e-3;
            let p = case(10.0, -20.0 - 2.0 * s);
            let st = dist.solve(&p.a, &p.soles, &p.hdot, &p.fg).unwrap();
            assert!(!st.infeasible && st.cop_at_edge[0]);
            black_box(st.wrenches[0][2])
        })
    });
    // Ḣ* beyond the cones: stage 1 proves it infeasible, stage 2 finds the closest.
    c.bench_function("distribution_qp_warm_infeasible", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let s = (k % 1000) as f64 * 1e-3;
            let p = case(60.0, -60.0 - s);
            let st = dist.solve(&p.a, &p.soles, &p.hdot, &p.fg).unwrap();
            assert!(st.infeasible);
            black_box(st.wrenches[0][2])
        })
    });
    let mut cold = ContactDistribution::new(&cfg);
    c.bench_function("distribution_qp_cold_edge", |b| {
        b.iter(|| {
            cold.reset();
            let p = case(10.0, -21.0);
            black_box(cold.solve(&p.a, &p.soles, &p.hdot, &p.fg).unwrap().wrenches[0][2])
        })
    });
    // Clarabel on the edge problem at its default tolerances (1e-8): set-up and solve,
    // as a tick would need.
    let p = case(10.0, -21.0);
    let bounds = [[cfg.min_normal_force, cfg.max_normal_force]; 2];
    let (stage1, _) = reference::dense_problems(&p, &cfg, bounds);
    c.bench_function("distribution_clarabel_edge", |b| {
        // Timed whatever the status: at 1e-8 clarabel sometimes ends short of Solved.
        b.iter(|| black_box(reference::clarabel_at(black_box(&stage1), 1e-8)))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
