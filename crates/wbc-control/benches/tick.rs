//! One control tick (leg odometry, dynamics, the law) on the shipped iCub, reduced to the
//! 23 controlled joints. `cargo bench -p wbc-control`.

use criterion::{criterion_group, criterion_main, Criterion};
use wbc_control::Controller;

#[path = "../tests/common/mod.rs"]
mod common;

fn bench(c: &mut Criterion) {
    let mut ctrl = Controller::new(common::reduced_icub(), common::seed_sway()).unwrap();
    let inputs = common::TimedInputs::new(ctrl.model());
    let mut t = 0.0;
    let mk = |time| inputs.at(time);
    ctrl.start(&mk(0.0)).unwrap();
    c.bench_function("controller_tick_23_joints", |b| {
        b.iter(|| {
            t += 1e-3;
            // The inputs are a frozen robot while the reference sways: after long enough
            // the law (rightly) finds the distribution infeasible. Restart every 10 s of
            // law time (one tick in 10 000 also pays for `start`).
            if t > 10.0 {
                t = 0.0;
                ctrl.start(&mk(t)).unwrap();
            }
            ctrl.update(&mk(t)).unwrap().tau[0]
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
