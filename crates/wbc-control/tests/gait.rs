//! The walk as a contact plan (`wbc_control::walking::Gait`), against ideal feet: the
//! swing foot is where the plan puts it, a foot in the contact set carries its share of
//! the weight within its ceiling, and a foot touches the ground (30 N more than the
//! touch-down force) once its sole is at the floor's height. Every contact change must
//! come from those forces: lift-off only unloaded, touch-down only loaded, the plan's
//! clock held while the robot keeps it waiting.

mod common;

use nalgebra::{Vector2, Vector3};
use wbc_control::config::Support;
use wbc_control::sequence::{
    Phase, EVENT_RECOVERY_STEP, EVENT_STEP_ADJUSTED, EVENT_TOUCHDOWN, EVENT_TOUCHDOWN_EARLY,
    EVENT_TOUCHDOWN_LATE, EVENT_UNLOAD_TIMEOUT,
};
use wbc_control::walking::*;

use common::icub_soles as soles;
use common::IdealFeet;

const WEIGHT: f64 = 33.0 * 9.81;
const DT: f64 = 0.001;

struct Walked {
    touchdowns: usize,
    events: u32,
    phases: Vec<Phase>,
    ticks: usize,
    largest_com_jump: f64,
    /// The DCM reference's (`x + ẋ/ω` of the CoM offset, the law's) largest move in a
    /// tick, m.
    largest_dcm_step: f64,
    /// Ticks the walk spent searching for the ground with a late foot.
    search_ticks: usize,
}

/// Runs `gait` from `t0` until it stands (or `limit` s), commanding `later` at its time.
fn walk(
    gait: &mut Gait,
    feet: &mut IdealFeet,
    t0: f64,
    limit: f64,
    later: Option<(f64, WalkCommand)>,
) -> Walked {
    let home = home();
    let mut out = Walked {
        touchdowns: 0,
        events: 0,
        phases: Vec::new(),
        ticks: 0,
        largest_com_jump: 0.0,
        largest_dcm_step: 0.0,
        search_ticks: 0,
    };
    let omega = gait.dcm().omega();
    let dcm_of = |st: &wbc_control::ContactState| (st.com_offset[0] + st.com_offset[1] / omega).xy();
    let mut t = t0;
    let mut last = gait.state().com_offset[0];
    let mut last_dcm = dcm_of(gait.state());
    let mut state = *gait.state();
    let mut later = later;
    while t < t0 + limit {
        let obs = feet.observe(&state);
        if let Some((at, cmd)) = later {
            if t >= at {
                gait.command(cmd, &obs, home.xy()).unwrap();
                later = None;
            }
        }
        state = *gait.update(t, &obs, &home);
        out.ticks += 1;
        out.events |= state.events;
        if state.events & EVENT_TOUCHDOWN != 0 {
            out.touchdowns += 1;
        }
        if out.phases.last() != Some(&state.phase) {
            out.phases.push(state.phase);
        }
        out.largest_com_jump = out.largest_com_jump.max((state.com_offset[0] - last).norm());
        last = state.com_offset[0];
        let dcm = dcm_of(&state);
        out.largest_dcm_step = out.largest_dcm_step.max((dcm - last_dcm).norm());
        last_dcm = dcm;
        if matches!(gait.stage(), Stage::Search { .. }) {
            out.search_ticks += 1;
        }
        if gait.stage() == Stage::Standing && later.is_none() && t > t0 + 0.1 {
            break;
        }
        t += DT;
    }
    out
}

fn gait() -> Gait {
    Gait::new(
        &WalkConfig::default(),
        (9.81f64 / 0.53).sqrt(),
        soles(),
        1.5 * WEIGHT,
        WEIGHT,
    )
}

/// The CoM reference the walk's offset adds to.
fn home() -> Vector3<f64> {
    Vector3::new(0.02, 0.0, 0.53)
}

/// A gait on ideal feet standing, one tick done, then `cmd` given.
fn commanded(cmd: WalkCommand) -> (Gait, IdealFeet, CommandReport) {
    let mut g = gait();
    let mut feet = IdealFeet::standing(WEIGHT);
    let obs = feet.observe(g.state());
    g.update(0.0, &obs, &home());
    let report = g.command(cmd, &obs, home().xy()).unwrap();
    (g, feet, report)
}

/// Standing, before any command, the CoM reference stays where it started (home): the
/// empty plan's DCM rests there. It rested at the origin before, and the reference drifted
/// to it (on the iCub: onto the left sole, where the world is put).
#[test]
fn standing_without_a_command_the_com_reference_stays_home() {
    let mut g = gait();
    let mut feet = IdealFeet::standing(WEIGHT);
    let home = home();
    let mut t = 0.0;
    while t < 3.0 {
        let obs = feet.observe(g.state());
        g.update(t, &obs, &home);
        t += DT;
    }
    let offset = g.state().com_offset;
    assert!(offset[0].norm() < 1e-12 && offset[1].norm() < 1e-12, "{offset:?}");
    assert_eq!(g.stage(), Stage::Standing);
}

#[test]
fn a_goal_is_walked_step_by_step_each_contact_confirmed_by_force() {
    let (mut g, mut feet, report) = commanded(WalkCommand::Goal(Pose2::new(1.0, 0.0, 0.0)));
    // From standing the first step is half of the 0.2 m limit: the robot's pose advances
    // 0.1, 0.3, 0.5, 0.7, 0.9 and 1.0 m, then the feet close.
    assert_eq!(report.steps, 7, "{report:?}");
    let planned: Vec<Footstep> = g.footsteps().as_slice().to_vec();
    assert!((planned[0].pose.x - 0.1).abs() < 1e-9, "{:?}", planned[0]);
    let w = walk(&mut g, &mut feet, DT, 30.0, None);
    assert_eq!(w.touchdowns, planned.len());
    assert_eq!(g.stage(), Stage::Standing);
    assert_eq!(w.events & (EVENT_TOUCHDOWN_LATE | EVENT_UNLOAD_TIMEOUT), 0);
    // Each foot stands where its last footstep put it.
    for f in [Support::Left, Support::Right] {
        let last = planned.iter().rev().find(|s| s.foot == f).unwrap();
        let i = f.index();
        let p = feet.soles[i].translation;
        assert!(
            (p.x - last.pose.x).abs() < 1e-3 && (p.y - last.pose.y).abs() < 1e-3,
            "{f:?} at {p:?}, planned {last:?}"
        );
    }
    // The CoM reference went with the walk, smoothly, and rests between the feet as it
    // stood before the walk: 0.02 m ahead of their midpoint (home), now 1 m on.
    let offset = g.state().com_offset;
    assert!(
        (offset[0].x - 1.0).abs() < 1e-3 && offset[0].y.abs() < 1e-3,
        "{offset:?}"
    );
    assert!(
        offset[1].norm() < 1e-3 && w.largest_com_jump < 1e-3,
        "{offset:?}, jump {}",
        w.largest_com_jump
    );
    // Through the phases of a walk, ending on both feet.
    for p in [Phase::Unload, Phase::SingleSupport, Phase::Reload] {
        assert!(w.phases.contains(&p), "{:?}", w.phases);
    }
    assert_eq!(*w.phases.last().unwrap(), Phase::DoubleSupport);
    // The clock never held (the law's time and the plan's went together), and the walk
    // ended after the plan did, once the CoM reference had come to rest.
    let (_, t1) = g.dcm().span();
    let law = w.ticks as f64 * DT;
    assert!(
        (g.clock() - law).abs() < 2.0 * DT,
        "plan {} s, law {law} s",
        g.clock()
    );
    assert!(
        g.clock() >= t1 && g.clock() < t1 + 1.5,
        "{} s, the plan to {t1} s",
        g.clock()
    );
}

/// A walk commanded before the gait's first tick (a `[[control.walk_plan]]` entry at
/// 0 s) is walked: the first tick's rest of the DCM where the CoM reference starts
/// dropped its plan, and the robot stood.
#[test]
fn a_walk_commanded_before_the_first_tick_is_walked() {
    let mut g = gait();
    let mut feet = IdealFeet::standing(WEIGHT);
    let obs = feet.observe(g.state());
    let report = g
        .command(WalkCommand::Goal(Pose2::new(0.4, 0.0, 0.0)), &obs, home().xy())
        .unwrap();
    assert!(report.steps > 0, "{report:?}");
    let planned = g.footsteps().len();
    let w = walk(&mut g, &mut feet, 0.0, 30.0, None);
    assert_eq!(w.touchdowns, planned, "{:?}", w.phases);
    assert!(w.phases.contains(&Phase::SingleSupport), "{:?}", w.phases);
    assert_eq!(g.stage(), Stage::Standing);
}

#[test]
fn a_late_foot_searches_and_the_plan_waits_for_it() {
    let (mut g, mut feet, _) = commanded(WalkCommand::Goal(Pose2::new(0.4, 0.0, 0.0)));
    // The left foot's ground is 12 mm low: below the swing's end (5 mm), within the search (20 mm).
    feet.floor[0] = -0.012;
    let w = walk(&mut g, &mut feet, DT, 30.0, None);
    assert!(w.events & EVENT_TOUCHDOWN_LATE != 0);
    assert!(w.phases.contains(&Phase::Lower), "{:?}", w.phases);
    assert_eq!(g.stage(), Stage::Standing);
    assert!((feet.soles[0].translation.z + 0.012).abs() < 1e-9);
    // The clock waited: the plan ends later than planned on the law's time.
    let (_, t1) = g.dcm().span();
    assert!(
        w.ticks as f64 * DT > t1 + 0.05,
        "{} s of ticks, plan to {t1}",
        w.ticks as f64 * DT
    );
}

#[test]
fn a_foot_that_does_not_unload_ends_the_walk_on_both_feet() {
    let (mut g, mut feet, _) = commanded(WalkCommand::Goal(Pose2::new(0.4, 0.0, 0.0)));
    feet.stuck = Some(0);
    let w = walk(&mut g, &mut feet, DT, 10.0, None);
    assert!(w.events & EVENT_UNLOAD_TIMEOUT != 0);
    assert_eq!(w.touchdowns, 0);
    assert!(!w.phases.contains(&Phase::SingleSupport));
    assert_eq!(g.stage(), Stage::Standing);
    assert_eq!(g.state().in_contact, [true, true]);
}

/// A foot that unloads 60 ms after its planned lift-off: the plan's clock waits, its DCM
/// stands still with the CMP on it, and the CoM reference goes on towards it; the DCM
/// reference (`x + ẋ/ω` of the CoM offset) never jumps. Before, the CoM reference
/// stopped dead, so the DCM reference jumped to the CoM at the wait's first tick.
#[test]
fn waiting_for_a_lift_off_holds_the_dcm_still_and_the_com_moving() {
    let (mut g, mut feet, _) = commanded(WalkCommand::Goal(Pose2::new(0.4, 0.0, 0.0)));
    feet.stuck = Some(0);
    let omega = g.dcm().omega();
    let home = home();
    let dcm_of = |st: &wbc_control::ContactState| (st.com_offset[0] + st.com_offset[1] / omega).xy();
    let mut state = *g.state();
    let mut prev: Option<Vector2<f64>> = None;
    let (mut largest_jump, mut waited_ticks, mut moving_while_waiting) = (0.0f64, 0, 0.0f64);
    let mut released_at: Option<f64> = None;
    let mut t = DT;
    while t < 6.0 && state.swing.is_none() {
        let obs = feet.observe(&state);
        let before = g.clock();
        state = *g.update(t, &obs, &home);
        if g.clock() == before && state.phase == Phase::Unload {
            waited_ticks += 1;
            moving_while_waiting = moving_while_waiting.max(state.com_offset[1].xy().norm());
            if waited_ticks == 60 {
                feet.stuck = None;
                released_at = Some(t);
            }
        }
        let dcm = dcm_of(&state);
        if let Some(p) = prev {
            largest_jump = largest_jump.max((dcm - p).norm());
        }
        prev = Some(dcm);
        t += DT;
    }
    assert!(
        released_at.is_some() && state.swing == Some(0),
        "the left foot never lifted"
    );
    assert!(waited_ticks >= 60, "waited {waited_ticks} ticks");
    // The plan's DCM moves at most ~0.3 m/s: 0.3 mm a tick; the CoM kept moving.
    assert!(
        largest_jump < 5e-4,
        "the DCM reference jumped {largest_jump} m in a tick"
    );
    assert!(
        moving_while_waiting > 1e-3,
        "the CoM reference stopped: {moving_while_waiting} m/s"
    );
}

#[test]
fn a_velocity_is_followed_until_a_stop_closes_the_feet() {
    let v = Velocity {
        vx: 0.2,
        vy: 0.0,
        wz: 0.0,
    };
    let (mut g, mut feet, r) = commanded(WalkCommand::Velocity(v));
    assert!(!r.clip.any() && r.steps == 4);
    // Stop after 5 s: taken at the next touch-down, the walk ends within two steps.
    let w = walk(&mut g, &mut feet, DT, 30.0, Some((5.0, WalkCommand::Stop)));
    assert_eq!(g.stage(), Stage::Standing);
    let walked = 0.5 * (feet.soles[0].translation.x + feet.soles[1].translation.x);
    let period = WalkConfig::default().timing.step();
    // About 0.2 m/s for the 5 s and the steps to stop, replanned at every touch-down.
    assert!(
        walked > 0.2 * (5.0 - 1.0) && walked < 0.2 * (5.0 + 3.0 * period),
        "walked {walked} m"
    );
    assert!(w.touchdowns >= 6, "{} touch-downs", w.touchdowns);
    // Standing: the feet side by side, 0.14 m apart.
    let d = feet.soles[0].translation - feet.soles[1].translation;
    assert!(d.x.abs() < 1e-3 && (d.y - 0.14).abs() < 1e-3, "{d:?}");
    assert!(
        w.largest_com_jump < 1e-3,
        "the CoM reference jumped {} m",
        w.largest_com_jump
    );
}

#[test]
fn no_early_touchdown_on_a_flat_floor_and_one_on_a_raised_one() {
    let (mut g, mut feet, _) = commanded(WalkCommand::Goal(Pose2::new(0.4, 0.0, 0.0)));
    let w = walk(&mut g, &mut feet, DT, 30.0, None);
    assert_eq!(w.events & EVENT_TOUCHDOWN_EARLY, 0);
    // A floor 1 cm up under the left foot's landing: it touches before the swing's end.
    let (mut g, mut feet, _) = commanded(WalkCommand::Goal(Pose2::new(0.4, 0.0, 0.0)));
    feet.floor[0] = 0.01;
    let w = walk(&mut g, &mut feet, DT, 30.0, None);
    assert!(w.events & EVENT_TOUCHDOWN_EARLY != 0);
    assert_eq!(g.stage(), Stage::Standing);
}

/// With `crouch` the CoM reference goes down by it over `crouch_s` from the command — all
/// the way before the first lift-off — stays down while walking and comes back up once the
/// walk stands, smoothly (quintic: the height's rate starts and ends at 0).
#[test]
fn the_walk_crouches_before_its_first_lift_off_and_stands_up_after() {
    let cfg = WalkConfig {
        crouch: 0.02,
        crouch_time: 0.8,
        ..WalkConfig::default()
    };
    let mut g = Gait::new(&cfg, (9.81f64 / 0.53).sqrt(), soles(), 1.5 * WEIGHT, WEIGHT);
    let mut feet = IdealFeet::standing(WEIGHT);
    let obs = feet.observe(g.state());
    g.update(0.0, &obs, &home());
    g.command(WalkCommand::Goal(Pose2::new(0.3, 0.0, 0.0)), &obs, home().xy())
        .unwrap();
    let (mut t, mut state) = (0.0, *g.state());
    let (mut at_lift_off, mut stood_at, mut largest_step) = (None, None, 0.0f64);
    let mut last_z = 0.0;
    while t < 30.0 {
        t += DT;
        let obs = feet.observe(&state);
        state = *g.update(t, &obs, &home());
        let [z, vz, _] = [
            state.com_offset[0].z,
            state.com_offset[1].z,
            state.com_offset[2].z,
        ];
        largest_step = largest_step.max((z - last_z).abs());
        last_z = z;
        if at_lift_off.is_none() && state.swing.is_some() {
            at_lift_off = Some((z, vz));
        }
        if stood_at.is_none() && g.stage() == Stage::Standing {
            stood_at = Some(t);
        }
        if stood_at.is_some_and(|s| t > s + 1.0) {
            break;
        }
    }
    let (z, vz) = at_lift_off.expect("the walk lifted a foot");
    assert!(
        (z + 0.02).abs() < 1e-12 && vz.abs() < 1e-12,
        "at lift-off: z {z}, ż {vz}"
    );
    assert!(stood_at.is_some(), "the walk ended standing");
    assert!(state.com_offset[0].z.abs() < 1e-12 && state.com_offset[1].z.abs() < 1e-12);
    // Quintic over 0.8 s: at most 1.875 · 0.02 / 0.8 m/s, i.e. 47 µm a 1 ms tick.
    assert!(largest_step < 1.875 * 0.02 / 0.8 * DT * 1.01, "{largest_step}");
}

/// A velocity is planned again at every touch-down; after an early one (a raised floor)
/// the new plan keeps the schedule it replaces (its first double support ends at the
/// lift-off the old plan had), and its CMP never leaves the soles' support: planned over a
/// nominal double support from the DCM where it was, the CMP swung out 1.6 cm past the
/// stance sole on the emulated robot, which went safe at the next touch-down.
#[test]
fn an_early_touch_down_keeps_the_velocity_walks_schedule_and_its_cmp_on_the_feet() {
    let v = WalkCommand::Velocity(Velocity {
        vx: 0.1,
        vy: 0.0,
        wz: 0.0,
    });
    let (mut g, mut feet, _) = commanded(v);
    // 1 cm up under every landing: each touch-down comes before its swing's end.
    feet.floor = [0.01, 0.01];
    let first_lift = g.dcm().single_supports()[0].0;
    let (mut t, mut state) = (0.0, *g.state());
    let (mut early, mut worst_out) = (0, 0.0f64);
    let rects = soles();
    while t < 8.0 {
        t += DT;
        let obs = feet.observe(&state);
        // The plan's lift-off after this touch-down, before the re-plan.
        let planned_next = match g.stage() {
            Stage::Swing { k } => g.dcm().single_supports().get(k + 1).map(|s| s.0),
            _ => None,
        };
        state = *g.update(t, &obs, &home());
        if state.events & EVENT_TOUCHDOWN != 0 && state.events & EVENT_TOUCHDOWN_EARLY != 0 && t > first_lift
        {
            early += 1;
            let replanned = g.dcm().single_supports()[0].0;
            if let Some(p) = planned_next {
                assert!(
                    (replanned - p).abs() < 2.0 * DT,
                    "lift-off moved from {p} to {replanned} s"
                );
            }
        }
        // The CMP against both soles' footprints (it may be anywhere between them in a
        // double support): its distance outside their bounding box.
        let cmp = g.dcm().sample(g.clock()).cmp;
        let pts: Vec<Vector3<f64>> = (0..2)
            .flat_map(|f| {
                let r = rects[f];
                let s = feet.soles[f];
                [
                    (r.x[0], r.y[0]),
                    (r.x[0], r.y[1]),
                    (r.x[1], r.y[0]),
                    (r.x[1], r.y[1]),
                ]
                .map(|(x, y)| s.transform_point(&Vector3::new(x, y, 0.0)))
            })
            .collect();
        let (lo, hi) = pts
            .iter()
            .fold(([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]), |(lo, hi), p| {
                ([lo[0].min(p.x), lo[1].min(p.y)], [hi[0].max(p.x), hi[1].max(p.y)])
            });
        let out = (lo[0] - cmp.x)
            .max(cmp.x - hi[0])
            .max(lo[1] - cmp.y)
            .max(cmp.y - hi[1]);
        worst_out = worst_out.max(out);
    }
    assert!(early >= 2, "{early} early touch-downs");
    assert!(worst_out <= 1e-9, "the CMP left the feet by {worst_out} m");
}

/// A late touch-down (the left foot's ground 12 mm low: it searches) never makes the DCM
/// reference jump, and the walk lands the footsteps it planned. The DCM reference is
/// `x + ẋ/ω` of the CoM offset, the law's. Before, the CoM reference stopped dead while
/// the foot searched: the DCM reference jumped to the CoM (4–6 cm at 0.2 m/s).
#[test]
fn a_late_touch_down_keeps_the_dcm_reference_continuous_and_the_footsteps() {
    let goal = WalkCommand::Goal(Pose2::new(0.4, 0.0, 0.0));
    let (mut g, mut feet, report) = commanded(goal);
    feet.floor[0] = -0.012;
    let w = walk(&mut g, &mut feet, DT, 30.0, None);
    assert!(
        w.events & EVENT_TOUCHDOWN_LATE != 0 && w.search_ticks > 20,
        "no search ({} ticks)",
        w.search_ticks
    );
    assert_eq!(g.stage(), Stage::Standing);
    assert_eq!(w.touchdowns, report.steps, "footsteps landed against planned");
    // This walk's DCM reference moves at up to 0.7 m/s: 0.7 mm a tick.
    assert!(
        w.largest_dcm_step < 1e-3,
        "the DCM reference moved {} m in a tick",
        w.largest_dcm_step
    );
}

/// A foot that meets the ground on its toe edge is not put back in the contact set while
/// its CoP is on that edge: its touch-down is confirmed once the CoP has been
/// `touchdown_cop_margin` inside the sole for `touchdown_flat_s` (here 30 ms after it
/// touched, when it lies flat), or, if it never does, `touchdown_flat_timeout_s` after
/// it carried `touchdown_force`.
#[test]
fn a_touch_down_on_an_edge_waits_for_the_foot_to_lie_flat() {
    let cfg = WalkConfig::default();
    for flattens in [true, false] {
        let (mut g, mut feet, _) = commanded(WalkCommand::Goal(Pose2::new(0.2, 0.0, 0.0)));
        feet.on_edge = true;
        let mut state = *g.state();
        let (mut touched, mut confirmed) = (None, None);
        let mut t = DT;
        while t < 10.0 && confirmed.is_none() {
            let obs = feet.observe(&state);
            let swing_loaded = state
                .swing
                .is_some_and(|f| obs[f].normal_force > cfg.touchdown_force);
            if touched.is_none() && swing_loaded {
                touched = Some(t);
            }
            if let Some(t0) = touched {
                if flattens && t - t0 >= 0.030 - 1e-9 {
                    feet.on_edge = false;
                }
            }
            state = *g.update(t, &obs, &home());
            if state.events & EVENT_TOUCHDOWN != 0 {
                confirmed = Some(t);
            }
            t += DT;
        }
        let (t0, t1) = (
            touched.expect("never touched"),
            confirmed.expect("never confirmed"),
        );
        let expected = if flattens {
            0.030 + cfg.touchdown_flat
        } else {
            cfg.touchdown_flat_timeout
        };
        assert!(
            (t1 - t0 - expected).abs() < 1.5 * DT,
            "flattens {flattens}: confirmed {} s after touching, expected {expected} s",
            t1 - t0
        );
    }
}

/// Standing, the CoM reference is the standing one, moving or not (the seed's sway), plus
/// what the walks have moved it: a reference at rest where the last walk ended cancelled
/// the sway, before a walk and after it.
#[test]
fn standing_the_reference_follows_a_moving_home_before_and_after_a_walk() {
    let mut g = gait();
    let mut feet = IdealFeet::standing(WEIGHT);
    let home_at = |t: f64| Vector3::new(0.02, 0.02 * (2.0 * std::f64::consts::PI * 0.15 * t).sin(), 0.53);
    let mut t = 0.0;
    let mut state = *g.state();
    let mut walked = false;
    let mut after = None;
    while t < 20.0 {
        let obs = feet.observe(&state);
        let home = home_at(t);
        if t >= 1.0 && !walked {
            g.command(WalkCommand::Goal(Pose2::new(0.2, 0.0, 0.0)), &obs, home.xy())
                .unwrap();
            walked = true;
        }
        state = *g.update(t, &obs, &home);
        if !walked {
            assert!(
                state.com_offset[0].norm() < 1e-12,
                "{t} s: {:?}",
                state.com_offset
            );
        } else if g.stage() == Stage::Standing {
            // Once stood again, the offset is the walk's and stays: the sway goes on.
            let o = state.com_offset[0];
            let first = *after.get_or_insert(o);
            assert!((o - first).norm() < 1e-12, "{t} s: {o:?} against {first:?}");
            assert!(state.com_offset[1].norm() < 1e-12);
        }
        t += DT;
    }
    let o = after.expect("the walk never ended");
    assert!((o.x - 0.2).abs() < 5e-3 && o.y.abs() < 5e-3, "{o:?}");
}

fn recovering() -> Gait {
    let cfg = WalkConfig {
        recovery: Some(RecoveryConfig::default()),
        ..WalkConfig::default()
    };
    Gait::new(&cfg, (9.81f64 / 0.53).sqrt(), soles(), 1.5 * WEIGHT, WEIGHT)
}

/// A recovery step is planned from the robot as the push left it: the CoM reference
/// starts at the estimated CoM and the DCM reference at the estimated DCM, so the law
/// does not pull the robot back to where it stood. Then it is a walk of one step, each
/// contact confirmed by force, ending standing with the landing foot where it was chosen
/// and the DCM at rest where the step put it; the event marks it from the decision to the
/// end.
#[test]
fn a_recovery_step_starts_from_the_pushed_robot_and_ends_standing() {
    let mut g = recovering();
    let mut feet = IdealFeet::standing(WEIGHT);
    let home = home();
    let mut state = *g.state();
    let mut t = 0.0;
    while t < 0.5 {
        let obs = feet.observe(&state);
        state = *g.update(t, &obs, &home);
        t += DT;
    }
    // Pushed forward: the DCM 5 mm beyond the toes (x ≤ 0.1065), a little to the left.
    let (com, dcm) = (Vector2::new(0.05, 0.01), Vector2::new(0.1115, 0.01));
    let obs = feet.observe(&state);
    let step = g.recover(&obs, com, dcm).expect("a step");
    assert_eq!(step.swing, Support::Right, "{step:?}");
    assert!(!step.clipped && step.landing.x > 0.1, "{step:?}");
    // Every CMP of the plan is where the feet can put it: in the two soles' hull while
    // both are down, on the stance sole once the swing foot has lifted.
    let sole = soles();
    let (lift, land) = g.dcm().single_supports()[0];
    let mut s = t;
    while s < land {
        let r = g.dcm().sample(s).cmp;
        let on = |f: usize| {
            let p = obs[f]
                .sole
                .inverse()
                .transform_point(&Vector3::new(r.x, r.y, 0.0));
            sole[f].holds_inside([p.x, p.y], -1e-9)
        };
        let hull_y = r.y <= 0.07 + sole[0].y[1] + 1e-9 && r.y >= -0.07 + sole[1].y[0] - 1e-9;
        let in_x = r.x >= sole[0].x[0] - 1e-9 && r.x <= sole[0].x[1] + 1e-9;
        if s < lift {
            assert!(hull_y && in_x, "the CMP {r:?} at {s} s is off both feet");
        } else {
            assert!(on(0), "the CMP {r:?} at {s} s is off the stance sole");
        }
        s += 0.001;
    }
    // Not twice: the step under way is not standing.
    assert!(g.recover(&obs, com, dcm).is_none());
    state = *g.update(t, &obs, &home);
    t += DT;
    assert!(state.events & EVENT_RECOVERY_STEP != 0);
    let omega = g.dcm().omega();
    let c = state.com_offset[0].xy() + home.xy();
    let xi = c + state.com_offset[1].xy() / omega;
    // One tick on from the estimate: the reference moved by its velocity times dt.
    assert!((c - com).norm() < 1e-3, "CoM reference {c:?}, estimate {com:?}");
    assert!((xi - dcm).norm() < 1e-3, "DCM reference {xi:?}, estimate {dcm:?}");
    let w = walk(&mut g, &mut feet, t, 10.0, None);
    assert_eq!(w.touchdowns, 1);
    assert_eq!(g.stage(), Stage::Standing);
    assert!(w.events & EVENT_RECOVERY_STEP != 0);
    assert_eq!(g.state().events & EVENT_RECOVERY_STEP, 0, "cleared once standing");
    assert!(
        w.largest_com_jump < 1e-3 && w.largest_dcm_step < 1e-3,
        "{} {}",
        w.largest_com_jump,
        w.largest_dcm_step
    );
    let p = feet.soles[1].translation;
    assert!(
        (p.x - step.landing.x).abs() < 1e-3 && (p.y - step.landing.y).abs() < 1e-3,
        "landed at {p:?}, chosen {step:?}"
    );
    let rest = g.state().com_offset[0].xy() + home.xy();
    assert!(
        (rest - step.plan.rest).norm() < 2e-3,
        "rests at {rest:?}, planned {:?}",
        step.plan.rest
    );
}

#[test]
fn no_recovery_step_without_its_table() {
    let mut g = gait();
    let mut feet = IdealFeet::standing(WEIGHT);
    let obs = feet.observe(g.state());
    g.update(0.0, &obs, &home());
    assert!(g
        .recover(&obs, Vector2::new(0.05, 0.0), Vector2::new(0.12, 0.0))
        .is_none());
    assert_eq!(g.stage(), Stage::Standing);
}

/// While walking, a DCM pushed off its reference by more than the stance sole can absorb
/// moves the swing foot's landing with it (within the step limits), the event marks the
/// step, and after the touch-down the walk goes on from the robot as it is and ends
/// standing. A DCM on its reference moves nothing.
#[test]
fn a_push_in_single_support_moves_the_landing() {
    let mut g = recovering();
    let mut feet = IdealFeet::standing(WEIGHT);
    let home = home();
    let obs = feet.observe(g.state());
    g.update(0.0, &obs, &home);
    g.command(WalkCommand::Goal(Pose2::new(0.6, 0.0, 0.0)), &obs, home.xy())
        .unwrap();
    let planned: Vec<Footstep> = g.footsteps().as_slice().to_vec();
    let mut state = *g.state();
    let mut t = DT;
    let mut pushed = false;
    let mut shift = Vector2::zeros();
    let mut events = 0;
    let mut landed_at = None;
    let mut reports = 0;
    while t < 20.0 {
        let obs = feet.observe(&state);
        let before = g.stage();
        let omega = g.dcm().omega();
        let mut xi = g.com_reference() + state.com_offset[1].xy() / omega;
        // Step 3 (k = 2) in the air, a third of its swing gone: 6 cm to the swing
        // foot's side, as a lateral push leaves it.
        if let Stage::Swing { k: 2 } = g.stage() {
            let (a, b) = g.dcm().single_supports()[2];
            if g.clock() > a + (b - a) / 3.0 {
                pushed = true;
            }
        }
        let side = if planned[2].foot == Support::Left {
            1.0
        } else {
            -1.0
        };
        if pushed && matches!(g.stage(), Stage::Swing { k: 2 }) {
            xi.y += side * 0.06;
        }
        g.observe(xi, g.com_reference());
        state = *g.update(t, &obs, &home);
        events |= state.events;
        reports += usize::from(g.footsteps_followed().is_some());
        if before == (Stage::Swing { k: 2 }) && state.events & EVENT_TOUCHDOWN != 0 {
            landed_at = Some(obs[planned[2].foot.index()].sole.translation);
            // Planned again from the pushed DCM: the new plan's CMP goes on from the
            // stance sole's centre, where the old plan had it (with the old plan's DCM
            // rate it started as far out as the push had moved the DCM: 6 cm, beyond
            // the stance sole when the push is towards it).
            let r = g.dcm().sample(g.clock()).cmp;
            let stance = obs[1 - planned[2].foot.index()].sole.translation;
            let centre = soles()[1 - planned[2].foot.index()].center();
            let c = Vector2::new(stance.x + centre.x, stance.y + centre.y);
            // The footsteps after it moved with the DCM too (the next one towards the
            // push, within the walk's widths of the landed foot); before, they stayed
            // where they were, and the re-plan's CMP left the feet.
            let next = g.footsteps().as_slice()[0];
            assert_eq!(next.foot, planned[3].foot);
            let side = if planned[2].foot == Support::Left {
                1.0
            } else {
                -1.0
            };
            let moved = next.pose.position() - planned[3].pose.position();
            assert!(
                side * moved.y > 0.02 && moved.x.abs() < 1e-9,
                "step 4 moved by {moved:?}"
            );
            // ... and the gait says by how much (the controller logs it).
            let followed = g
                .footsteps_followed()
                .expect("the move reported at the touch-down");
            assert!(
                (followed - moved).norm() < 1e-12,
                "{followed:?} against {moved:?}"
            );
            let width = (next.pose.y - obs[planned[2].foot.index()].sole.translation.y).abs();
            let l = WalkConfig::default().limits;
            assert!(
                width >= l.min_width - 1e-9 && width <= l.max_width + 1e-9,
                "{width}"
            );
            // (The gait's soles and these differ by 1.5 mm in their centres.)
            assert!(
                (r - c).norm() < 5e-3,
                "the re-planned CMP {r:?}, the stance sole's centre {c:?}"
            );
        }
        if let Stage::Swing { k } = g.stage() {
            if k < 2 {
                assert_eq!(g.landing_shift(), Vector2::zeros(), "step {k}: nothing to adjust");
            } else if k == 2 {
                shift = g.landing_shift();
            }
        }
        if g.stage() == Stage::Standing && t > 1.0 {
            break;
        }
        t += DT;
    }
    assert!(pushed && events & EVENT_STEP_ADJUSTED != 0);
    assert_eq!(g.stage(), Stage::Standing);
    // The footsteps' move is reported once: at the moved landing's touch-down.
    assert_eq!(reports, 1);
    // Outwards, by the error less what the stance sole absorbs (more than 2 cm), within
    // the widest step (0.22 m between the soles); the foot landed there, and stood on.
    let side = if planned[2].foot == Support::Left {
        1.0
    } else {
        -1.0
    };
    assert!(side * shift.y > 0.02 && shift.x.abs() < 1e-9, "{shift:?}");
    let i = planned[2].foot.index();
    let stance_y = feet.soles[1 - i].translation.y;
    let landed = planned[2].pose.y + shift.y;
    assert!(side * (landed - stance_y) <= WalkConfig::default().limits.max_width + 1e-9);
    let p = landed_at.expect("step 3 never landed");
    assert!(
        (p.y - landed).abs() < 1e-3 && (p.x - planned[2].pose.x).abs() < 1e-3,
        "touched down at {p:?}, the landing moved to y = {landed}"
    );
}
