//! The contact plan on its own: phases in order, the transitions that wait on the robot
//! (unloading, touch-down), and what it does when the robot does not do what was planned.
//! The feet are synthetic: a sole pose each and a normal force the test chooses per tick.

use nalgebra::{Matrix3, Vector3};
use wbc_control::config::Support;
use wbc_control::sequence::*;
use wbc_dynamics::spatial::Placement;

const DT: f64 = 1e-3;
const WEIGHT: f64 = 320.0;

fn soles() -> [Placement; 2] {
    [
        Placement::new(Matrix3::identity(), Vector3::new(0.0, 0.0, 0.0)),
        Placement::new(Matrix3::identity(), Vector3::new(0.0, -0.14, 0.0)),
    ]
}

/// Both soles where [`soles`] puts them, each measuring `normal_force`.
fn feet_carrying(normal_force: f64) -> [FootObservation; 2] {
    soles().map(|sole| FootObservation {
        sole,
        normal_force,
        cop: [0.0; 2],
    })
}

fn config(steps: &[(Support, f64)]) -> SequenceConfig {
    SequenceConfig {
        steps: steps
            .iter()
            .map(|&(stance, hold_s)| Step { stance, hold_s })
            .collect(),
        ..SequenceConfig::default()
    }
}

/// What the synthetic robot does with the swing foot.
#[derive(Clone, Copy, PartialEq)]
enum Robot {
    /// Carries what the ceiling allows (up to half the weight) while in contact, nothing in
    /// the air, and touches the ground once the reference is 1 mm below the lift-off height.
    Obedient,
    /// Something 1 cm above the floor, put under the swing foot while it is held up: it
    /// touches as soon as the lowering reference is below 1 cm.
    Obstacle,
    /// The swing foot is pressed on while held up (someone steps under it).
    Bumped,
    /// The ground is not where it was: never touches.
    Hole,
    /// The foot stays loaded whatever the ceiling.
    Stuck,
}

struct Trace {
    phases: Vec<(Phase, f64)>,
    states: Vec<(f64, ContactState)>,
}

fn run(plan: &mut ContactPlan, robot: Robot, seconds: f64) -> Trace {
    let home = Vector3::new(0.0, -0.07, 0.53);
    let mut trace = Trace {
        phases: vec![(Phase::DoubleSupport, 0.0)],
        states: Vec::new(),
    };
    let mut last = *plan.state();
    for k in 0..(seconds / DT).round() as usize {
        let t = k as f64 * DT;
        let mut feet = feet_carrying(WEIGHT / 2.0);
        if let Some(swing) = last.swing {
            let z = last.swing_ref.position.z;
            let force = if last.phase.swinging() {
                match robot {
                    Robot::Obedient => (z < -1e-3) as u8 as f64 * 80.0,
                    Robot::Obstacle => (last.phase == Phase::Lower && z < 0.01) as u8 as f64 * 80.0,
                    Robot::Bumped => (last.phase == Phase::SingleSupport) as u8 as f64 * 80.0,
                    Robot::Hole => 0.0,
                    Robot::Stuck => 100.0,
                }
            } else if robot == Robot::Stuck {
                100.0
            } else {
                last.ceiling[swing].min(WEIGHT / 2.0)
            };
            feet[swing].normal_force = force;
            if last.phase.swinging() {
                feet[swing].sole.translation = last.swing_ref.position;
            }
            feet[1 - swing].normal_force = WEIGHT - force;
        }
        let st = *plan.update(t, &feet, &home);
        if st.phase != trace.phases.last().unwrap().0 {
            trace.phases.push((st.phase, t));
        }
        trace.states.push((t, st));
        last = st;
    }
    trace
}

/// The time and state of the first tick that reports a touch-down.
fn first_touchdown(trace: &Trace) -> &(f64, ContactState) {
    trace
        .states
        .iter()
        .find(|(_, s)| s.events & EVENT_TOUCHDOWN != 0)
        .expect("a touch-down in the trace")
}

fn names(trace: &Trace) -> Vec<&'static str> {
    trace.phases.iter().map(|(p, _)| p.name()).collect()
}

/// One step: every phase once, in code order (the codes are numbered along a step), then
/// standing again.
fn one_step() -> Vec<&'static str> {
    Phase::ALL
        .iter()
        .chain([&Phase::DoubleSupport])
        .map(|p| p.name())
        .collect()
}

#[test]
fn a_step_goes_through_every_phase_in_order_and_then_stands() {
    let cfg = config(&[(Support::Left, 3.0)]);
    let mut plan = ContactPlan::new(&cfg, 1000.0, WEIGHT);
    let trace = run(&mut plan, Robot::Obedient, 20.0);
    assert_eq!(names(&trace), one_step());
    assert!(plan.finished());
    // The planned times: start, shift, unload (the foot is unloaded at the ramp's end),
    // lift, hold.
    let starts: Vec<f64> = trace.phases.iter().map(|p| p.1).collect();
    let expect = [2.0, 4.0, 4.5, 5.5, 8.5];
    for (i, &e) in expect.iter().enumerate() {
        assert!(
            (starts[i + 1] - e).abs() < 1.5 * DT,
            "phase {} at {} s, planned {e}",
            i + 1,
            starts[i + 1]
        );
    }
    // Touch-down on time: once the reference is 1 mm below the ground, within the planned
    // lowering (which ends 5 mm below), neither early nor late.
    let touch = first_touchdown(&trace);
    assert_eq!(touch.1.phase, Phase::Reload);
    assert!(touch.0 > 8.5 && touch.0 < 9.5, "touch-down at {}", touch.0);
    assert_eq!(touch.1.events & (EVENT_TOUCHDOWN_EARLY | EVENT_TOUCHDOWN_LATE), 0);
    for (t, s) in &trace.states {
        // The swing foot is out of the contact set exactly while it swings, with no force.
        assert_eq!(s.in_contact[1], !s.phase.swinging(), "t = {t}");
        assert!(s.in_contact[0]);
        if s.phase.swinging() {
            assert_eq!(s.ceiling[1], 0.0);
            assert_eq!(s.swing, Some(1));
        }
    }
}

#[test]
fn the_com_goes_over_the_stance_sole_the_swing_foot_rises_flat_and_everything_comes_back() {
    let cfg = config(&[(Support::Right, 2.0)]);
    let mut plan = ContactPlan::new(&cfg, 1000.0, WEIGHT);
    let trace = run(&mut plan, Robot::Obedient, 16.0);
    let at = |time: f64| trace.states.iter().find(|(t, _)| *t >= time - 1e-9).unwrap().1;
    // End of the shift: the inset short of the right sole (y = −0.14), on the home's side.
    let home_y = -0.07;
    let s = at(3.999);
    assert!((home_y + s.com_offset[0].y - (-0.14 + cfg.com_inset)).abs() < 1e-6);
    // Held in single support: over the sole, the swing foot (left) at the lift height,
    // above where it lifted off, flat.
    let s = at(6.5);
    assert_eq!(s.phase, Phase::SingleSupport);
    assert!((home_y + s.com_offset[0].y + 0.14).abs() < 1e-9);
    assert_eq!(s.com_offset[0].z, 0.0);
    assert!((s.swing_ref.position - Vector3::new(0.0, 0.0, cfg.lift_height)).norm() < 1e-12);
    assert_eq!(s.swing_ref.rotation, Matrix3::identity());
    assert_eq!(s.swing, Some(0));
    // The references are smooth: velocity and acceleration of the quintics vanish at the
    // phase ends, and the position is continuous tick to tick.
    let mut prev: Option<ContactState> = None;
    for (t, s) in &trace.states {
        if let Some(p) = prev {
            let jump = (s.com_offset[0] - p.com_offset[0]).norm();
            assert!(jump < 1e-4, "t = {t}: the CoM offset jumps {jump}");
            if s.phase.swinging() && p.phase.swinging() {
                let dz = (s.swing_ref.position - p.swing_ref.position).norm();
                assert!(dz < 1e-4, "t = {t}: the swing reference jumps {dz}");
            }
        }
        prev = Some(*s);
    }
    // Back where it started.
    let s = at(15.9);
    assert!(plan.finished());
    assert!(s.com_offset[0].norm() < 1e-12);
    assert_eq!(s.in_contact, [true, true]);
    assert_eq!(s.ceiling, [1000.0, 1000.0]);
}

#[test]
fn an_obstacle_under_the_swing_foot_is_an_early_touch_down_and_reloads_at_once() {
    let cfg = config(&[(Support::Left, 3.0)]);
    let mut plan = ContactPlan::new(&cfg, 1000.0, WEIGHT);
    let trace = run(&mut plan, Robot::Obstacle, 20.0);
    assert_eq!(names(&trace), one_step());
    let touch = first_touchdown(&trace);
    assert_ne!(touch.1.events & EVENT_TOUCHDOWN_EARLY, 0);
    // At 1 cm on the way down, before the reference is back at the ground.
    let lower = trace.phases.iter().find(|p| p.0 == Phase::Lower).unwrap().1;
    assert!(
        touch.0 > lower && touch.0 < lower + 0.9 * cfg.lower_s,
        "touched at {}",
        touch.0
    );
    assert!(touch.1.swing_ref.position.z > 0.0);
    assert!(plan.finished());
}

#[test]
fn a_force_on_the_foot_while_it_is_held_up_is_a_touch_down_too() {
    let cfg = config(&[(Support::Left, 3.0)]);
    let mut plan = ContactPlan::new(&cfg, 1000.0, WEIGHT);
    let trace = run(&mut plan, Robot::Bumped, 20.0);
    let expect = [
        "double_support",
        "shift_com",
        "unload",
        "lift",
        "single_support",
        "reload",
        "shift_back",
        "double_support",
    ];
    assert_eq!(names(&trace), expect);
    let touch = first_touchdown(&trace);
    assert_ne!(touch.1.events & EVENT_TOUCHDOWN_EARLY, 0);
    assert_eq!(touch.1.in_contact, [true, true]);
    assert!(plan.finished());
}

#[test]
fn a_foot_that_finds_no_ground_searches_below_and_stays_out_of_the_contact_set() {
    let cfg = config(&[(Support::Left, 1.0)]);
    let mut plan = ContactPlan::new(&cfg, 1000.0, WEIGHT);
    let trace = run(&mut plan, Robot::Hole, 30.0);
    assert_eq!(names(&trace), &one_step()[..6]);
    let (_, last) = trace.states.last().unwrap();
    assert_eq!(last.phase, Phase::Lower);
    assert_ne!(last.events & EVENT_TOUCHDOWN_LATE, 0);
    assert_eq!(last.in_contact, [true, false]);
    // Held at the bottom of the search, at rest.
    assert!((last.swing_ref.position.z + cfg.search_depth).abs() < 1e-12);
    assert_eq!(last.swing_ref.velocity, Vector3::zeros());
    assert!(!plan.finished());
    // The ground turns up after all: it touches down, late, and the plan goes on.
    let mut feet = feet_carrying(80.0);
    feet[1].sole.translation = last.swing_ref.position;
    let st = *plan.update(30.0, &feet, &Vector3::new(0.0, -0.07, 0.53));
    assert_eq!(st.phase, Phase::Reload);
    assert_ne!(st.events & EVENT_TOUCHDOWN_LATE, 0);
    assert_eq!(st.events & EVENT_TOUCHDOWN_EARLY, 0);
    assert_eq!(st.in_contact, [true, true]);
}

#[test]
fn a_foot_that_does_not_unload_abandons_the_step_and_the_plan_goes_on() {
    let cfg = config(&[(Support::Left, 1.0), (Support::Right, 1.0)]);
    let mut plan = ContactPlan::new(&cfg, 1000.0, WEIGHT);
    let trace = run(&mut plan, Robot::Stuck, 30.0);
    // Each step: shift, unload, wait for the timeout, reload, back — never a lift.
    let expect = [
        "double_support",
        "shift_com",
        "unload",
        "reload",
        "shift_back",
        "double_support",
        "shift_com",
        "unload",
        "reload",
        "shift_back",
        "double_support",
    ];
    assert_eq!(names(&trace), expect);
    let unload_to_reload = trace.phases[3].1 - trace.phases[2].1;
    assert!((unload_to_reload - cfg.unload_s - cfg.unload_timeout_s).abs() < 1.5 * DT);
    assert!(trace.states.iter().all(|(_, s)| s.in_contact == [true, true]));
    let reload = trace
        .states
        .iter()
        .find(|(_, s)| s.phase == Phase::Reload)
        .unwrap();
    assert_ne!(reload.1.events & EVENT_UNLOAD_TIMEOUT, 0);
    assert!(plan.finished());
}

#[test]
fn the_unloading_ramp_starts_from_the_foot_s_load_and_the_reload_ramps_to_the_weight() {
    let cfg = config(&[(Support::Left, 1.0)]);
    let mut plan = ContactPlan::new(&cfg, 1000.0, WEIGHT);
    let trace = run(&mut plan, Robot::Obedient, 16.0);
    let unload: Vec<f64> = trace
        .states
        .iter()
        .filter(|(_, s)| s.phase == Phase::Unload)
        .map(|(_, s)| s.ceiling[1])
        .collect();
    // The foot carried half the weight when its unloading began; the ramp falls from
    // there to zero without rising.
    assert!((unload[0] - WEIGHT / 2.0).abs() < 1.0, "{}", unload[0]);
    assert!(unload.windows(2).all(|w| w[1] <= w[0]));
    assert!(*unload.last().unwrap() < 1e-3);
    let reload: Vec<f64> = trace
        .states
        .iter()
        .filter(|(_, s)| s.phase == Phase::Reload)
        .map(|(_, s)| s.ceiling[1])
        .collect();
    assert!(reload.windows(2).all(|w| w[1] >= w[0]));
    assert!(reload.iter().all(|&c| c <= WEIGHT + 1e-9));
}

#[test]
fn without_steps_the_plan_is_double_support_for_ever() {
    let mut plan = ContactPlan::new(&SequenceConfig::default(), 1000.0, WEIGHT);
    let trace = run(&mut plan, Robot::Obedient, 5.0);
    assert_eq!(names(&trace), ["double_support"]);
    assert!(plan.finished());
}

#[test]
fn unusable_values_name_their_key() {
    let bad = [
        SequenceConfig {
            lift_s: 0.0,
            ..Default::default()
        },
        SequenceConfig {
            shift_s: f64::NAN,
            ..Default::default()
        },
        SequenceConfig {
            lift_height: -0.01,
            ..Default::default()
        },
        SequenceConfig {
            unloaded_force: 40.0,
            touchdown_force: 30.0,
            ..Default::default()
        },
        SequenceConfig {
            search_depth: 0.001,
            touchdown_depth: 0.005,
            ..Default::default()
        },
        SequenceConfig {
            com_inset: -1.0,
            ..Default::default()
        },
        config(&[(Support::Left, f64::INFINITY)]),
    ];
    let keys = [
        "lift_s",
        "shift_s",
        "lift_height",
        "unloaded_force",
        "search_depth",
        "com_inset",
        "steps",
    ];
    for (cfg, key) in bad.iter().zip(keys) {
        assert_eq!(cfg.check().map_err(|e| e.0), Err(key));
    }
    assert_eq!(SequenceConfig::default().check(), Ok(()));
}

#[test]
fn the_swing_acceleration_is_the_pd_of_the_pose_error_plus_the_feed_forward() {
    let gains = SwingGains::default();
    let reference = SwingReference {
        position: Vector3::new(0.0, 0.0, 0.03),
        velocity: Vector3::new(0.0, 0.0, 0.01),
        acceleration: Vector3::new(0.0, 0.0, 0.2),
        rotation: Matrix3::identity(),
        ..SwingReference::default()
    };
    // 1 mm low, at rest, turned 0.01 rad about z.
    let (c, s) = (0.01f64.cos(), 0.01f64.sin());
    let rot = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    let sole = Placement::new(rot, Vector3::new(0.0, 0.0, 0.029));
    let a = swing_acceleration(&gains, &reference, &sole, &nalgebra::Vector6::zeros());
    assert!((a[2] - (0.2 + 400.0 * 0.001 + 40.0 * 0.01)).abs() < 1e-12);
    assert!(a[0].abs() < 1e-15 && a[1].abs() < 1e-15);
    // The rotation error turns back about −z.
    assert!((a[5] + 400.0 * 0.01).abs() < 1e-9, "{}", a[5]);
}

/// A pushed robot, tick by tick: both feet loaded, then from `lift_at` the left foot
/// carries `air_force` (lifted 3 mm and tipped 0.1 rad about x while it does), from
/// `back_at` it carries `back_force`.
fn pushed(
    cfg: &SequenceConfig,
    lift_at: f64,
    air_force: [f64; 2],
    back_at: f64,
    back_force: f64,
    seconds: f64,
) -> Vec<(f64, ContactState)> {
    let mut plan = ContactPlan::new(cfg, 1000.0, WEIGHT);
    let home = Vector3::new(0.0, -0.07, 0.53);
    let tipped = Placement::new(
        *nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), 0.1).matrix(),
        Vector3::new(0.002, 0.001, 0.003),
    );
    let mut out = Vec::new();
    for k in 0..(seconds / DT).round() as usize {
        let t = k as f64 * DT;
        let mut feet = feet_carrying(WEIGHT / 2.0);
        if t >= lift_at && t < back_at {
            feet[0].sole = tipped;
            feet[0].normal_force = air_force[0];
            feet[1].normal_force = air_force[1];
        } else if t >= back_at {
            feet[0].normal_force = back_force;
            feet[1].normal_force = WEIGHT - back_force;
        }
        out.push((t, *plan.update(t, &feet, &home)));
    }
    out
}

#[test]
fn a_foot_that_unloads_on_two_feet_is_released_lowered_from_where_it_is_and_rejoins_by_force() {
    let cfg = SequenceConfig::default();
    let trace = pushed(&cfg, 1.0, [0.0, WEIGHT], 1.5, 20.0, 5.0);
    let (k, (t_rel, rel)) = trace
        .iter()
        .enumerate()
        .find(|(_, (_, s))| s.events & EVENT_RELEASED != 0)
        .expect("the unloaded foot is released");
    assert!(
        (t_rel - 1.0).abs() < 1e-9,
        "released at the first tick below release_force: {t_rel}"
    );
    assert_eq!(rel.phase, Phase::Lower);
    assert_eq!(rel.in_contact, [false, true]);
    assert_eq!(rel.swing, Some(0));
    assert_eq!(rel.ceiling[0], 0.0, "a released foot carries nothing in the QP");
    assert_eq!(rel.step, 0, "no step of the plan began");
    assert!(!trace[..k].iter().any(|(_, s)| s.events & EVENT_RELEASED != 0));
    // The lowering starts at the pose the foot is in (no jump of the reference)...
    let tipped = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), 0.1);
    assert!((rel.swing_ref.position - Vector3::new(0.002, 0.001, 0.003)).norm() < 1e-12);
    assert!((rel.swing_ref.rotation - tipped.matrix()).norm() < 1e-12);
    // ... and ends flat, `touchdown_depth` below where the foot last carried weight, at
    // the planned lowering's pace over the larger of its height (8 of 35 mm) and its tilt
    // (0.1 of 1 rad): 0.229 s.
    let duration = cfg.lower_s * ((0.003 + cfg.touchdown_depth) / (cfg.lift_height + cfg.touchdown_depth));
    let at = |dt: f64| &trace.iter().find(|(t, _)| *t >= t_rel + dt - 1e-9).unwrap().1;
    let mid = at(0.5 * duration);
    assert!(mid.swing_ref.position.z > -cfg.touchdown_depth && mid.swing_ref.position.z < 0.003);
    let end = at(duration + 0.002);
    assert!((end.swing_ref.position - Vector3::new(0.0, 0.0, -cfg.touchdown_depth)).norm() < 1e-4);
    assert!((end.swing_ref.rotation - Matrix3::identity()).norm() < 1e-12);
    // 10 N would not confirm a planned touch-down (30 N); a released foot rejoins above
    // `rejoin_force` (15 N), and its reload starts from the force it measures.
    let (t_td, td) = trace
        .iter()
        .find(|(_, s)| s.events & EVENT_TOUCHDOWN != 0)
        .expect("the foot rejoins");
    assert!((t_td - 1.5).abs() < 1e-9, "rejoined at {t_td}");
    assert_eq!(td.phase, Phase::Reload);
    assert_eq!(td.in_contact, [true, true]);
    assert!(
        (td.ceiling[0] - 20.0).abs() < 1e-9,
        "reload from 20 N, not from 0: {}",
        td.ceiling[0]
    );
    assert_eq!(td.events & EVENT_TOUCHDOWN_EARLY, 0);
    let last = &trace.last().unwrap().1;
    assert_eq!(last.phase, Phase::DoubleSupport);
    assert_eq!(last.swing, None);
    assert_eq!(last.ceiling, [1000.0; 2]);
}

#[test]
fn a_released_foot_below_rejoin_force_stays_out() {
    let trace = pushed(&SequenceConfig::default(), 1.0, [0.0, WEIGHT], 1.5, 10.0, 3.0);
    assert!(trace.iter().any(|(_, s)| s.events & EVENT_RELEASED != 0));
    assert!(!trace.iter().any(|(_, s)| s.events & EVENT_TOUCHDOWN != 0));
    assert_eq!(trace.last().unwrap().1.in_contact, [false, true]);
}

#[test]
fn nothing_is_released_when_both_feet_unload_or_the_release_is_off_or_a_step_is_planned() {
    let released = |trace: &[(f64, ContactState)]| trace.iter().any(|(_, s)| s.events & EVENT_RELEASED != 0);
    // Both feet light (the robot in the air, or a sensor fault): no swing task catches that.
    assert!(!released(&pushed(
        &SequenceConfig::default(),
        1.0,
        [0.0, 2.0],
        1.5,
        160.0,
        3.0
    )));
    // 0 switches it off.
    let off = SequenceConfig {
        release_force: 0.0,
        ..SequenceConfig::default()
    };
    assert!(!released(&pushed(&off, 1.0, [0.0, WEIGHT], 1.5, 160.0, 3.0)));
    // A planned step unloads its swing foot to nothing by design.
    let mut plan = ContactPlan::new(&config(&[(Support::Left, 1.0)]), 1000.0, WEIGHT);
    let trace = run(&mut plan, Robot::Obedient, 15.0);
    assert_eq!(names(&trace), one_step());
    assert!(!released(&trace.states));
}

#[test]
fn release_and_rejoin_forces_are_checked() {
    let bad = [
        (
            SequenceConfig {
                release_force: 30.0,
                ..Default::default()
            },
            "release_force",
        ),
        (
            SequenceConfig {
                release_force: f64::NAN,
                ..Default::default()
            },
            "release_force",
        ),
        (
            SequenceConfig {
                rejoin_force: 5.0,
                ..Default::default()
            },
            "rejoin_force",
        ),
        (
            SequenceConfig {
                rejoin_force: 31.0,
                ..Default::default()
            },
            "rejoin_force",
        ),
        (
            SequenceConfig {
                rejoin_tilt: 0.0,
                ..Default::default()
            },
            "rejoin_tilt",
        ),
        (
            SequenceConfig {
                rejoin_tilt: 1e300,
                ..Default::default()
            },
            "rejoin_tilt",
        ),
        (
            SequenceConfig {
                rejoin_tilt: f64::NAN,
                ..Default::default()
            },
            "rejoin_tilt",
        ),
    ];
    for (cfg, key) in bad {
        assert_eq!(cfg.check().map_err(|e| e.0), Err(key));
    }
}

/// A released foot that bounces onto its edge measures `rejoin_force` while still tipped:
/// it rejoins only once it is back within `rejoin_tilt` of flat.
#[test]
fn a_released_foot_rejoins_only_once_it_is_flat_again() {
    let cfg = SequenceConfig::default();
    let mut plan = ContactPlan::new(&cfg, 1000.0, WEIGHT);
    let home = Vector3::new(0.0, -0.07, 0.53);
    let tipped = |angle: f64| {
        Placement::new(
            *nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), angle).matrix(),
            Vector3::zeros(),
        )
    };
    let mut touchdown = None;
    for k in 0..2000 {
        let t = k as f64 * DT;
        let mut feet = feet_carrying(WEIGHT / 2.0);
        // Loaded until 1 s; released (0 N, 0.2 rad); 40 N on its edge from 1.01 s; the
        // tilt back to 0.06 rad at 1.3 s, 0.04 rad at 1.6 s.
        if t >= 1.0 {
            let angle = if t < 1.3 {
                0.2
            } else if t < 1.6 {
                0.06
            } else {
                0.04
            };
            feet[0].sole = tipped(angle);
            feet[0].normal_force = if t < 1.01 { 0.0 } else { 40.0 };
        }
        let st = *plan.update(t, &feet, &home);
        if st.events & EVENT_TOUCHDOWN != 0 && touchdown.is_none() {
            touchdown = Some(t);
        }
    }
    assert!(plan.state().events & EVENT_RELEASED != 0);
    let t = touchdown.expect("the foot rejoins once flat");
    assert!(
        (t - 1.6).abs() < 1e-9,
        "rejoined at {t} s, not when back within 0.05 rad (1.6 s)"
    );
}

/// A foot that never carried `touchdown_force` since the start has no pose to go back to:
/// light from the start, it stays in the contact set.
#[test]
fn a_foot_that_never_carried_weight_is_not_released() {
    let mut plan = ContactPlan::new(&SequenceConfig::default(), 1000.0, WEIGHT);
    let home = Vector3::new(0.0, -0.07, 0.53);
    for k in 0..1000 {
        let mut feet = feet_carrying(WEIGHT);
        feet[0].normal_force = 2.0;
        let st = *plan.update(k as f64 * DT, &feet, &home);
        assert_eq!(st.events & EVENT_RELEASED, 0, "released at tick {k}");
        assert_eq!(st.in_contact, [true, true]);
    }
}

/// The standing plan with a capture release, fed margins the test chooses per tick: the
/// DCM inside the left sole and `near` from the support edge over `[from, to)`, back in
/// the middle outside it. Both feet carry half the weight throughout (a light foot at
/// its floor is what the capture release is for: its force never falls below
/// `release_force`), the released foot touching again once its reference is back down.
fn captured(near: f64, from: f64, to: f64, seconds: f64) -> (SequenceConfig, Vec<(f64, ContactState)>) {
    let cfg = SequenceConfig {
        capture_release_margin: 0.025,
        capture_rejoin_margin: 0.035,
        ..SequenceConfig::default()
    };
    let mut plan = ContactPlan::new(&cfg, 1000.0, WEIGHT);
    let home = Vector3::new(0.0, -0.07, 0.53);
    let mut out = Vec::new();
    let mut last = *plan.state();
    for k in 0..(seconds / DT).round() as usize {
        let t = k as f64 * DT;
        let mut feet = feet_carrying(WEIGHT / 2.0);
        if last.swing == Some(1) && !last.in_contact[1] {
            // The right foot where its reference is, touching only at the ground.
            feet[1].sole = Placement::new(last.swing_ref.rotation, last.swing_ref.position);
            feet[1].normal_force = if last.swing_ref.position.z < 0.0 {
                40.0
            } else {
                0.0
            };
        }
        let margins = if (from..to).contains(&t) {
            wbc_control::capture::CaptureMargins {
                two_feet: near,
                left: near,
                right: -0.1,
            }
        } else {
            wbc_control::capture::CaptureMargins {
                two_feet: 0.056,
                left: -0.026,
                right: -0.026,
            }
        };
        plan.set_capture_margins(margins);
        last = *plan.update(t, &feet, &home);
        out.push((t, last));
    }
    (cfg, out)
}

#[test]
fn a_capture_point_near_the_support_edge_releases_the_light_foot_lifts_it_and_puts_it_back() {
    let (cfg, trace) = captured(0.015, 1.0, 1.6, 6.0);
    let (k, (t_rel, rel)) = trace
        .iter()
        .enumerate()
        .find(|(_, (_, s))| s.events & EVENT_RELEASED != 0)
        .expect("the light foot is released");
    assert!((t_rel - 1.0).abs() < 1e-9, "released at once: {t_rel}");
    assert_ne!(rel.events & EVENT_CAPTURE_RELEASED, 0, "by the capture point");
    assert_eq!(rel.in_contact, [true, false]);
    assert_eq!(rel.swing, Some(1));
    assert_eq!(rel.ceiling[1], 0.0);
    assert!(!trace[..k].iter().any(|(_, s)| s.events & EVENT_RELEASED != 0));
    // Lifted by capture_lift_height over CAPTURE_LIFT_S, and held there while the
    // capture point stays out (the foot measures 40 N only below the ground).
    let at = |t: f64| &trace.iter().find(|(s, _)| *s >= t - 1e-9).unwrap().1;
    assert!(at(1.0 + 0.5 * CAPTURE_LIFT_S).swing_ref.position.z > 0.0);
    for t in [1.0 + CAPTURE_LIFT_S + 0.01, 1.5, 1.599] {
        let s = at(t);
        assert_eq!(s.in_contact, [true, false], "still out at {t}");
        assert!(
            (s.swing_ref.position.z - cfg.capture_lift_height).abs() < 1e-9,
            "held {} m up at {t}",
            s.swing_ref.position.z
        );
    }
    // Back in the middle at 1.6 s: lowered from the held pose, no jump, rejoined by force,
    // reloaded and standing on both feet again.
    let before = at(1.599).swing_ref.position;
    let after = at(1.601).swing_ref.position;
    assert!((after - before).norm() < 1e-4, "{before} → {after}");
    let (t_td, td) = trace
        .iter()
        .find(|(_, s)| s.events & EVENT_TOUCHDOWN != 0)
        .expect("the foot is put back");
    assert!(*t_td > 1.6, "{t_td}");
    assert_eq!(td.in_contact, [true, true]);
    let last = &trace.last().unwrap().1;
    assert_eq!(last.phase, Phase::DoubleSupport);
    assert_eq!(last.in_contact, [true, true]);
}

#[test]
fn a_capture_point_far_enough_inside_releases_nothing() {
    // 30 mm from the edge (a ±80 N push comes this close): above the 25 mm threshold.
    let (_, trace) = captured(0.030, 1.0, 1.6, 2.0);
    assert!(!trace.iter().any(|(_, s)| s.events & EVENT_RELEASED != 0));
    assert!(trace.iter().all(|(_, s)| s.in_contact == [true, true]));
    // Off (the default): nothing, however near.
    let cfg = SequenceConfig::default();
    assert_eq!(cfg.capture_release_margin, 0.0);
}
