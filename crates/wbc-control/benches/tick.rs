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
        ctrl.start(&inputs.at(0.0)).unwrap();
        bench_ticks(c, name, &mut ctrl, |time| inputs.at(time));
    }
    // The QP tick with the head IMU's sample: the estimator's gyroscope path (the
    // complementary filter, the head chain's angular velocity) instead of the legs'.
    let mut ctrl = Controller::new(common::reduced_icub(), common::seed_sway()).unwrap();
    let inputs = common::TimedInputs::new(ctrl.model());
    let imu = wbc_control::ImuSample {
        orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
        angular_velocity: [0.01, -0.02, 0.005],
        linear_acceleration: [0.0, 0.0, 9.81],
    };
    let mk = |time| wbc_control::Inputs {
        imu: Some(imu),
        ..inputs.at(time)
    };
    ctrl.start(&mk(0.0)).unwrap();
    assert!(ctrl.update(&mk(1e-3)).unwrap().estimator.imu_used);
    bench_ticks(c, "controller_tick_23_joints_imu", &mut ctrl, mk);
}

/// Times one tick after another of law time, 1 ms apart. The inputs are a frozen robot
/// while the references move: after long enough the law (rightly) finds Ḣ* infeasible, or
/// (pseudoinverse) the wrenches outside the soles. Restarts every 10 s of law time, or then.
fn bench_ticks<'a>(
    c: &mut Criterion,
    name: &str,
    ctrl: &mut Controller,
    mk: impl Fn(f64) -> wbc_control::Inputs<'a>,
) {
    let mut t = 0.0;
    c.bench_function(name, |b| {
        b.iter(|| {
            t += 1e-3;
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

/// The same tick on one foot: the left sole in contact, the right one moved by the swing
/// task (12 rows in the top task as with two feet, 6 of them the swing foot's), the QP with
/// the right foot's wrench fixed to zero.
///
/// The frozen inputs are the two-foot standing robot, whose CoM is about 7 cm inside the
/// left sole: on the real sole that stance cannot be held on one foot, and every tick
/// would take the QP's infeasible path (a 30 N·m roll residual, then the saturation fault
/// after 0.5 s), which is not what single support costs. The bench's support rectangle is
/// therefore widened on the inner side so that the frozen CoM lies over it: the tick then
/// solves the feasible one-foot problem, with the same sizes as on the robot.
fn bench_one_foot(c: &mut Criterion) {
    use wbc_control::sequence::{SequenceConfig, Step};
    let mut cfg = common::seed_sway();
    cfg.com_reference = wbc_control::config::ComReference::Hold;
    cfg.distribution.sole_y[0] = -0.12;
    cfg.sequence = SequenceConfig {
        steps: vec![Step {
            stance: wbc_control::config::Support::Left,
            hold_s: 1e9,
        }],
        start_s: 0.0,
        shift_s: 0.0,
        unload_s: 0.0,
        com_inset: 0.0,
        unloaded_force: 50.0,
        touchdown_force: 1e4,
        ..SequenceConfig::default()
    };
    let mut ctrl = Controller::new(common::reduced_icub(), cfg).unwrap();
    let timed = common::TimedInputs::new(ctrl.model());
    let mk = |time| {
        let mut i = timed.at(time);
        // Loaded left sole (the sensors' z points down), nothing under the right one.
        i.ft_left = [0.0, 0.0, -300.0, 0.0, 0.0, 0.0];
        i.ft_right = [0.0; 6];
        i
    };
    ctrl.start(&mk(0.0)).unwrap();
    ctrl.update(&mk(1e-3)).unwrap();
    let infeasible = ctrl.update(&mk(2e-3)).unwrap().distribution.infeasible;
    assert!(
        ctrl.plan().state().phase.swinging(),
        "the bench is not on one foot"
    );
    assert!(
        !infeasible,
        "the bench's one-foot problem is infeasible: it would time the wrong path"
    );
    bench_ticks(c, "controller_tick_23_joints_one_foot", &mut ctrl, mk);
}

/// The tick while walking, in single support: the walk's gait (footsteps, DCM, swing
/// trajectory, the contact plan) on top of the one-foot tick. As in [`bench_one_foot`] the
/// frozen standing robot is made to stand on its right sole (the left, the walk's first
/// swing foot towards a goal ahead, reads no force), with the support widened (inwards and
/// along the foot: the walk moves the CoM reference ahead of the frozen CoM) so that the
/// one-foot problem is feasible. The walk lifts the left foot after its initial double
/// support (1 s of law time, run before timing), swings it, and then, as it never reads a
/// touch-down, searches for the ground and waits on one foot: every timed tick is a
/// single-support tick with the swing task and the gait's work.
fn bench_walking(c: &mut Criterion) {
    use wbc_control::config::WalkPlanEntry;
    let mut cfg = common::seed_sway();
    cfg.com_reference = wbc_control::config::ComReference::Hold;
    // Widened also along x: the walk moves the CoM reference ahead of the frozen CoM.
    cfg.distribution.sole_y[0] = -0.12;
    cfg.distribution.sole_x = [-0.3, 0.3];
    cfg.walk = Some(Default::default());
    cfg.walk_plan = vec![WalkPlanEntry {
        at_s: 0.0,
        goal: Some([1.0, 0.0, 0.0]),
        velocity: None,
        stop: false,
    }];
    let mut ctrl = Controller::new(common::reduced_icub(), cfg).unwrap();
    let timed = common::TimedInputs::new(ctrl.model());
    let mk = |time| {
        let mut i = timed.at(time);
        i.ft_left = [0.0; 6];
        i.ft_right = [0.0, 0.0, -300.0, 0.0, 0.0, 0.0];
        i
    };
    ctrl.start(&mk(0.0)).unwrap();
    let mut t = 0.0;
    let mut lifted = false;
    while t < 1.5 {
        t += 1e-3;
        let out = ctrl.update(&mk(t)).unwrap();
        lifted |= out.contact.swing.is_some();
    }
    let stage = ctrl.gait().unwrap().stage();
    assert!(
        lifted
            && matches!(
                stage,
                wbc_control::walking::Stage::Swing { .. } | wbc_control::walking::Stage::Search { .. }
            ),
        "the bench is not walking on one foot: {stage:?}"
    );
    let o = ctrl.outputs();
    assert!(
        !o.distribution.infeasible,
        "the bench's one-foot problem is infeasible: it would time the wrong path (residual {:?}, com {:?}, ref {:?}, ḣ* {:?})",
        o.momentum_rate_residual, o.com, o.com_ref, o.momentum_rate_ref
    );
    c.bench_function("controller_tick_23_joints_walking", |b| {
        b.iter(|| {
            t += 1e-3;
            ctrl.update(&mk(t)).map_or(0.0, |out| out.tau[0])
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = bench, bench_one_foot, bench_walking
}
criterion_main!(benches);
