//! `Controller::update` allocates nothing: a counting global allocator around many ticks.

mod common;

use wbc_control::config::{ComReference, ControlConfig};
use wbc_control::qp::{QpProblem, QpSolver};
use wbc_control::{Controller, Inputs};
use wbc_testkit::alloc::allocations;

// Counted per thread, so that tests running beside each other do not count each other's
// set-up.
wbc_testkit::count_allocations!();

#[test]
fn update_does_not_allocate() {
    let mut ctrl = Controller::new(common::reduced_icub(), common::seed_sway()).unwrap();
    let mut inputs = common::TimedInputs::new(ctrl.model());
    // Non-zero measured torques, so that the blend-in has something to blend from.
    inputs.torques.fill(0.5);
    let mk = |time| inputs.at(time);
    ctrl.start(&mk(0.0)).unwrap();
    ctrl.update(&mk(0.001)).unwrap();
    let before = allocations();
    for k in 2..200 {
        ctrl.update(&mk(k as f64 * 1e-3)).unwrap();
    }
    let n = allocations() - before;
    assert_eq!(n, 0, "update() allocated {n} times in 198 ticks");
    // The counter counts.
    let before = allocations();
    std::hint::black_box(vec![0u8; 8]);
    assert_eq!(allocations() - before, 1);
}

/// The infeasible distribution (`Ḣ*` outside the cones: stage 2 of the QP, CoPs on the
/// sole edges) is a branch of the tick of its own: it must not allocate either.
/// At the iCub's rate with its configuration: the state predicted over the command
/// delay (18), the momentum filtered (20), F/T offsets taken off (19): still nothing.
#[test]
fn an_update_at_100_hz_with_prediction_filter_and_offsets_does_not_allocate() {
    let mut cfg = common::seed_sway();
    cfg.estimator.momentum_filter_time_constant_s = 0.005;
    let mut ctrl = Controller::new(common::reduced_icub(), cfg).unwrap();
    ctrl.set_command_delay(0.005);
    ctrl.set_ft_offsets([
        [1.0, -2.0, 3.0, 0.1, -0.2, 0.3],
        [-1.0, 2.0, -3.0, -0.1, 0.2, -0.3],
    ]);
    let mut inputs = common::TimedInputs::new(ctrl.model());
    inputs.torques.fill(0.5);
    let mk = |time| inputs.at(time);
    ctrl.start(&mk(0.0)).unwrap();
    ctrl.update(&mk(0.01)).unwrap();
    let before = allocations();
    for k in 2..100 {
        ctrl.update(&mk(k as f64 * 1e-2)).unwrap();
    }
    let n = allocations() - before;
    assert_eq!(n, 0, "{n} allocations in 98 ticks");
}

#[test]
fn a_saturated_update_does_not_allocate() {
    // A reference running 30 cm to the side of a robot whose inputs do not move.
    let cfg = ControlConfig {
        com_reference: ComReference::Sinusoid {
            amplitude: 0.3,
            frequency: 0.25,
            axis: [0.0, 1.0, 0.0],
            ramp_s: 0.001,
            start_s: 0.0,
        },
        ..ControlConfig::default()
    };
    // Infeasible for longer than the default half second is a fault; this test wants the
    // ticks, not the fault.
    let mut cfg = cfg;
    cfg.distribution.max_saturation_s = 10.0;
    let mut ctrl = Controller::new(common::reduced_icub(), cfg).unwrap();
    let inputs = common::TimedInputs::new(ctrl.model());
    ctrl.start(&inputs.at(0.0)).unwrap();
    let mut k = 1;
    while !saturated(ctrl.update(&inputs.at(k as f64 * 1e-3)).unwrap()) {
        k += 1;
        assert!(k < 300, "the distribution never saturated");
    }
    let before = allocations();
    let mut saturated_ticks = 0;
    for _ in 0..100 {
        k += 1;
        saturated_ticks += usize::from(saturated(ctrl.update(&inputs.at(k as f64 * 1e-3)).unwrap()));
    }
    let n = allocations() - before;
    assert_eq!(saturated_ticks, 100, "not every measured tick was saturated");
    assert_eq!(n, 0, "a saturated update() allocated {n} times in 100 ticks");
}

/// Stage 2 of the distribution ran: `Ḣ*` infeasible, the cone rows binding.
fn saturated(out: &wbc_control::Outputs) -> bool {
    out.distribution.infeasible
}

/// `QpSolver::solve`, cold and warm, on problems with active rows, allocates nothing.
#[test]
fn qp_solve_does_not_allocate() {
    // minimise ½‖x − (2, 2, 2)‖² over x₀ + x₁ + x₂ = 3, x_k ≤ 0.5 + k/10 and x₀ ≥ 0.
    let h = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let g = [-2.0, -2.0, -2.0];
    let ce = [1.0, 1.0, 1.0];
    let ci = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -1.0, 0.0, 0.0];
    let mut qp = QpSolver::new(3, 1, 4);
    let mut total = 0;
    for k in 0..50 {
        let shift = k as f64 * 1e-3;
        let di = [0.5 + shift, 0.6, 0.7, 0.0];
        let de = [1.75 - shift];
        let p = QpProblem {
            hessian: &h,
            gradient: &g,
            eq_matrix: &ce,
            eq_rhs: &de,
            ineq_matrix: &ci,
            ineq_rhs: &di,
        };
        let before = allocations();
        let s = qp.solve(&p, k % 2 == 1).unwrap();
        total += allocations() - before;
        assert!(s.iterations > 0);
        assert!(!qp.active_inequalities().is_empty());
    }
    assert_eq!(total, 0, "solve allocated {total} times");
}

#[test]
fn an_update_with_the_imu_and_anchor_switches_does_not_allocate() {
    let mut ctrl = Controller::new(common::reduced_icub(), common::seed_sway()).unwrap();
    let timed = common::TimedInputs::new(ctrl.model());
    // The head upright, turned 90° about gravity in the IMU's own world; a slow turn.
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let imu = wbc_control::ImuSample {
        orientation_xyzw: [0.0, 0.0, h, h],
        angular_velocity: [0.01, -0.02, 0.005],
        linear_acceleration: [0.0, 0.0, 9.81],
    };
    // The load moves from foot to foot every 20 ticks: the odometry re-anchors.
    let mk = |k: usize| {
        let (l, r) = if (k / 20).is_multiple_of(2) {
            (100.0, 300.0)
        } else {
            (300.0, 100.0)
        };
        Inputs {
            ft_left: [0.0, 0.0, l, 0.0, 0.0, 0.0],
            ft_right: [0.0, 0.0, r, 0.0, 0.0, 0.0],
            imu: Some(imu),
            ..timed.at(k as f64 * 1e-3)
        }
    };
    ctrl.start(&mk(0)).unwrap();
    ctrl.update(&mk(1)).unwrap();
    let before = allocations();
    let mut anchors = [0usize; 2];
    for k in 2..200 {
        let out = ctrl.update(&mk(k)).unwrap();
        assert!(out.estimator.imu_used);
        anchors[out.estimator.anchor] += 1;
    }
    let n = allocations() - before;
    assert_eq!(n, 0, "update() with the IMU allocated {n} times in 198 ticks");
    assert!(
        anchors[0] > 0 && anchors[1] > 0,
        "the anchor never switched: {anchors:?}"
    );
}

/// A whole step on one foot, with every phase of the plan and the swing task, through
/// both kinds of tick (one foot in contact, two): no allocation anywhere.
#[test]
fn a_step_on_one_foot_does_not_allocate() {
    use wbc_control::sequence::{SequenceConfig, Step};
    use wbc_control::{config::Support, Phase};
    let mut cfg = common::seed_sway();
    cfg.sequence = SequenceConfig {
        steps: vec![
            Step {
                stance: Support::Left,
                hold_s: 0.02,
            },
            Step {
                stance: Support::Right,
                hold_s: 0.02,
            },
        ],
        start_s: 0.01,
        shift_s: 0.02,
        unload_s: 0.02,
        lift_s: 0.02,
        lower_s: 0.02,
        reload_s: 0.02,
        pause_s: 0.01,
        unloaded_force: 50.0,
        touchdown_force: 100.0,
        ..SequenceConfig::default()
    };
    let mut ctrl = Controller::new(common::reduced_icub(), cfg).unwrap();
    let inputs = common::TimedInputs::new(ctrl.model());
    ctrl.start(&inputs.at(0.0)).unwrap();
    ctrl.update(&inputs.at(0.001)).unwrap();
    let mut seen = [false; 8];
    let before = allocations();
    for k in 2..400 {
        let mut i = inputs.at(k as f64 * 1e-3);
        // Both feet loaded (the sensors' z points down: −150 N along it is 150 N of
        // support); the swing foot reads nothing while the plan has it unloaded or in the
        // air, and lands once it is lowered.
        i.ft_left = [0.0, 0.0, -150.0, 0.0, 0.0, 0.0];
        i.ft_right = i.ft_left;
        let st = *ctrl.plan().state();
        if let Some(swing) = st.swing {
            let ft = if swing == 0 {
                &mut i.ft_left
            } else {
                &mut i.ft_right
            };
            match st.phase {
                Phase::Unload | Phase::Lift | Phase::SingleSupport => *ft = [0.0; 6],
                _ => {}
            }
        }
        let out = ctrl.update(&i).unwrap();
        seen[out.contact.phase.code() as usize] = true;
    }
    let n = allocations() - before;
    assert_eq!(n, 0, "update() allocated {n} times in a step on one foot");
    assert_eq!(seen, [true; 8], "phases visited (in code order)");
    assert!(
        ctrl.plan().finished(),
        "the plan did not finish: {:?}",
        ctrl.plan().state().phase
    );
}

/// A foot that unloads on two feet is released, lowered back and rejoins (the release of
/// the contact plan): none of it allocates.
#[test]
fn a_released_foot_and_its_return_do_not_allocate() {
    use wbc_control::sequence::{SequenceConfig, EVENT_RELEASED, EVENT_TOUCHDOWN};
    let mut cfg = common::seed_sway();
    cfg.sequence = SequenceConfig {
        reload_s: 0.02,
        shift_s: 0.02,
        ..SequenceConfig::default()
    };
    let mut ctrl = Controller::new(common::reduced_icub(), cfg).unwrap();
    let inputs = common::TimedInputs::new(ctrl.model());
    ctrl.start(&inputs.at(0.0)).unwrap();
    ctrl.update(&inputs.at(0.001)).unwrap();
    let (mut released, mut rejoined) = (false, false);
    let before = allocations();
    for k in 2..300 {
        let mut i = inputs.at(k as f64 * 1e-3);
        // Loaded (the sensors' z points down), except the left foot from tick 50 to 150.
        i.ft_left = [0.0, 0.0, -150.0, 0.0, 0.0, 0.0];
        i.ft_right = i.ft_left;
        if (50..150).contains(&k) {
            i.ft_left = [0.0; 6];
        }
        let out = ctrl.update(&i).unwrap();
        released |= out.contact.events & EVENT_RELEASED != 0 && out.contact.in_contact == [false, true];
        rejoined |= released && out.contact.events & EVENT_TOUCHDOWN != 0;
    }
    let n = allocations() - before;
    assert_eq!(n, 0, "update() allocated {n} times around a released foot");
    assert!(released && rejoined, "released {released}, rejoined {rejoined}");
}

/// Walking's pattern generator plans into storage sized once: planning footsteps (to a
/// goal and from a velocity), the DCM over them, and sampling the DCM, the CoM reference
/// and a swing allocate nothing, so a new plan can be made in the tick.
#[test]
fn walking_plans_and_samples_do_not_allocate() {
    use nalgebra::Vector2;
    use wbc_control::config::Support;
    use wbc_control::walking::dcm::ComReference;
    use wbc_control::walking::*;
    let soles = common::icub_soles();
    let feet = [Pose2::new(0.0, 0.07, 0.0), Pose2::new(0.0, -0.07, 0.0)];
    let limits = StepLimits::default();
    let timing = DcmTiming::default();
    let mut steps = Footsteps::default();
    let mut plan = DcmPlan::new(4.28);
    let mut cmps = [Vector2::zeros(); MAX_FOOTSTEPS + 1];
    let mut com = ComReference::new(Vector2::zeros());
    let before = allocations();
    let mut sum = 0.0;
    for k in 0..20 {
        let goal = Pose2::new(0.1 * k as f64, 0.02 * k as f64, 0.05 * k as f64);
        plan_to_goal(feet, &goal, None, false, &limits, &soles, &mut steps);
        let v = Velocity {
            vx: 0.2,
            vy: 0.0,
            wz: 0.1,
        };
        plan_velocity(
            feet,
            Pose2::midway(&feet[0], &feet[1]),
            Support::Left,
            false,
            v,
            timing.step(),
            6,
            &limits,
            &soles,
            &mut steps,
        );
        let n = steps.len();
        for (c, s) in cmps.iter_mut().zip(steps.as_slice()) {
            *c = s.pose.position();
        }
        plan.plan(0.0, Vector2::zeros(), Vector2::zeros(), &cmps[..=n], &timing)
            .unwrap();
        let mut t = 0.0;
        while t < plan.span().1 {
            let s = plan.sample(t);
            sum += com.advance(&s, plan.omega(), 1e-3)[2].x;
            t += 0.01;
        }
        let swing = SwingTrajectory {
            from: feet[0],
            z0: 0.0,
            to: steps.as_slice()[0].pose,
            z1: 0.0,
            height: 0.03,
            t0: 0.0,
            duration: 0.6,
        };
        sum += swing.sample(0.3).position.z;
    }
    std::hint::black_box(sum);
    let n = allocations() - before;
    assert_eq!(n, 0, "walking's planning and sampling allocated {n} times");
}

/// A walk, commanded and stepped through its lift-offs, swings, touch-downs and a replan
/// at every touch-down (a velocity, then a stop), allocates nothing.
#[test]
fn a_walk_does_not_allocate() {
    use nalgebra::Vector3;
    use wbc_control::walking::*;
    let soles = common::icub_soles();
    let weight = 33.0 * 9.81;
    let mut gait = Gait::new(&WalkConfig::default(), 4.3, soles, 1.5 * weight, weight);
    let mut feet = common::IdealFeet::standing(weight);
    let mut obs = feet.observe(gait.state());
    let home = Vector3::new(0.0, 0.0, 0.53);
    gait.update(0.0, &obs, &home);
    let mut touchdowns = 0;
    let before = allocations();
    gait.command(
        WalkCommand::Velocity(Velocity {
            vx: 0.2,
            vy: 0.05,
            wz: 0.1,
        }),
        &obs,
        home.xy(),
    )
    .unwrap();
    for k in 1..12_000 {
        let t = k as f64 * 1e-3;
        if k == 6_000 {
            gait.command(WalkCommand::Stop, &obs, home.xy()).unwrap();
        }
        let st = *gait.update(t, &obs, &home);
        touchdowns += (st.events & wbc_control::sequence::EVENT_TOUCHDOWN != 0) as usize;
        obs = feet.observe(&st);
    }
    let n = allocations() - before;
    assert_eq!(n, 0, "a walk allocated {n} times");
    assert!(
        touchdowns >= 8 && gait.stage() == Stage::Standing,
        "{touchdowns} touch-downs, {:?}",
        gait.stage()
    );
}

/// Push recovery allocates nothing: a recovery step chosen and planned from standing, then
/// walked to standing again; and, walking, a DCM pushed off its reference in a swing that
/// moves the landing and re-plans at its touch-down.
#[test]
fn a_recovery_step_and_a_step_adjustment_do_not_allocate() {
    use nalgebra::{Vector2, Vector3};
    use wbc_control::sequence::{FootObservation, EVENT_STEP_ADJUSTED, EVENT_TOUCHDOWN};
    use wbc_control::walking::*;
    let soles = common::icub_soles();
    let weight = 33.0 * 9.81;
    let cfg = WalkConfig {
        recovery: Some(RecoveryConfig::default()),
        ..WalkConfig::default()
    };
    let mut gait = Gait::new(&cfg, 4.3, soles, 1.5 * weight, weight);
    let mut feet = common::IdealFeet::standing(weight);
    let mut obs = feet.observe(gait.state());
    let home = Vector3::new(0.0, 0.0, 0.53);
    gait.update(0.0, &obs, &home);
    let (mut touchdowns, mut events) = (0, 0);
    let mut walk = |gait: &mut Gait, obs: &mut [FootObservation; 2], from: usize, to: usize, push: bool| {
        for k in from..to {
            let t = k as f64 * 1e-3;
            let mut xi = gait.com_reference() + gait.state().com_offset[1].xy() / 4.3;
            if push && matches!(gait.stage(), Stage::Swing { k: 1 }) {
                xi.y += 0.06;
            }
            gait.observe(xi, gait.com_reference());
            let st = *gait.update(t, obs, &home);
            touchdowns += (st.events & EVENT_TOUCHDOWN != 0) as usize;
            events |= st.events;
            *obs = feet.observe(&st);
        }
    };
    let before = allocations();
    let step = gait.recover(&obs, Vector2::new(0.05, -0.01), Vector2::new(0.112, -0.01));
    walk(&mut gait, &mut obs, 1, 4_000, false);
    gait.command(WalkCommand::Goal(Pose2::new(0.4, 0.0, 0.0)), &obs, home.xy())
        .unwrap();
    walk(&mut gait, &mut obs, 4_000, 16_000, true);
    let n = allocations() - before;
    assert_eq!(n, 0, "push recovery allocated {n} times");
    assert!(
        step.is_some() && events & EVENT_STEP_ADJUSTED != 0,
        "{step:?}, events {events}"
    );
    assert!(
        touchdowns >= 3 && gait.stage() == Stage::Standing,
        "{touchdowns} touch-downs, {:?}",
        gait.stage()
    );
}

/// The controller's tick with a walk configured (`[control.walk]`, a goal commanded by
/// the walk plan at 0.05 s) allocates nothing either: the command, the footsteps and the
/// DCM planned in the tick, then the double support before the first lift-off.
#[test]
fn an_update_with_a_walk_does_not_allocate() {
    use wbc_control::config::WalkPlanEntry;
    let cfg = ControlConfig {
        walk: Some(Default::default()),
        walk_plan: vec![WalkPlanEntry {
            at_s: 0.05,
            goal: Some([1.0, 0.0, 0.0]),
            velocity: None,
            stop: false,
        }],
        ..ControlConfig::default()
    };
    let mut ctrl = Controller::new(common::reduced_icub(), cfg).unwrap();
    let inputs = common::TimedInputs::new(ctrl.model());
    let mk = |time| inputs.at(time);
    ctrl.start(&mk(0.0)).unwrap();
    ctrl.update(&mk(0.001)).unwrap();
    let before = allocations();
    for k in 2..400 {
        ctrl.update(&mk(k as f64 * 1e-3)).unwrap();
    }
    let n = allocations() - before;
    assert_eq!(n, 0, "update() with a walk allocated {n} times in 398 ticks");
    let gait = ctrl.gait().expect("the walk was built at start");
    // 1 m in steps of 0.2 m, and the feet closed to the planned width.
    let n = gait.footsteps().len();
    assert!((6..=8).contains(&n), "the goal was planned in {n} steps");
    assert!(matches!(
        gait.stage(),
        wbc_control::walking::Stage::Transfer { k: 0 }
    ));
}
