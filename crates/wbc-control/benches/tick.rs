//! One control tick (leg odometry, dynamics, the law) on the shipped iCub, reduced to the
//! 23 controlled joints. `cargo bench -p wbc-control`.

use criterion::{criterion_group, criterion_main, Criterion};
use wbc_control::config::DistributionSolver;
use wbc_control::Controller;

#[path = "../tests/common/mod.rs"]
mod common;

fn bench(c: &mut Criterion) {
    // The distribution QP against the seed's weighted minimum norm (no constraints), on
    // the same tick.
    for (name, solver) in [
        ("controller_tick_23_joints", DistributionSolver::Qp),
        (
            "controller_tick_23_joints_pseudoinverse",
            DistributionSolver::Pseudoinverse,
        ),
    ] {
        let mut cfg = common::seed_sway();
        cfg.distribution.solver = solver;
        let mut ctrl = Controller::new(common::reduced_icub(), cfg).unwrap();
        let inputs = common::TimedInputs::new(ctrl.model());
        let mut t = 0.0;
        let mk = |time| inputs.at(time);
        ctrl.start(&mk(0.0)).unwrap();
        c.bench_function(name, |b| {
            b.iter(|| {
                t += 1e-3;
                // The inputs are a frozen robot while the reference sways: after long
                // enough the law (rightly) finds Ḣ* infeasible, or (pseudoinverse) the
                // wrenches outside the soles. Restart every 10 s of law time, or then.
                if t > 10.0 {
                    t = 0.0;
                    ctrl.start(&mk(t)).unwrap();
                }
                match ctrl.update(&mk(t)) {
                    Ok(out) => out.tau[0],
                    Err(_) => {
                        t = 0.0;
                        ctrl.start(&mk(t)).unwrap();
                        0.0
                    }
                }
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
