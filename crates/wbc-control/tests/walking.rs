//! Walking's pattern generator (`wbc_control::walking`): the footstep planner's limits
//! and collision rule over many random goals and velocities, the DCM plan's continuity
//! and its physics (a linear inverted pendulum driven by the plan's CMP comes to rest over
//! the final CMP, which only the right backward recursion gives), and the swing path's
//! ends and derivatives.

mod common;

use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;
use wbc_control::config::Support;
use wbc_control::walking::dcm::ComReference;
use wbc_control::walking::footsteps::place_beside;
use wbc_control::walking::*;

use common::icub_soles as soles;

/// Standing, the soles 0.14 m apart around `robot`.
fn standing(robot: &Pose2) -> [Pose2; 2] {
    [
        place_beside(robot, Support::Left, 0.14),
        place_beside(robot, Support::Right, 0.14),
    ]
}

/// Every footstep within the reach of the sole it steps from, on its own side, clear of
/// it, the feet alternating. Returns the feet after the plan.
fn check_steps(start: [Pose2; 2], steps: &[Footstep], l: &StepLimits, case: &str) -> [Pose2; 2] {
    let soles = soles();
    let mut feet = start;
    let eps = 1e-9;
    for (k, s) in steps.iter().enumerate() {
        if k > 0 {
            assert_ne!(s.foot, steps[k - 1].foot, "{case}: step {k}: the same foot twice");
        }
        let i = s.foot.index();
        let stance = feet[1 - i];
        let rel = stance.between(&s.pose);
        let lateral = s.foot.sign() * rel.y;
        assert!(
            rel.x <= l.forward + eps && rel.x >= -l.backward - eps,
            "{case}: step {k}: {:.4} m ahead of the stance sole",
            rel.x
        );
        assert!(
            lateral >= l.min_width - eps && lateral <= l.max_width + eps,
            "{case}: step {k}: {lateral:.4} m to its own side (a crossing if negative)"
        );
        assert!(
            rel.yaw.abs() <= l.yaw + eps,
            "{case}: step {k}: turned {:.4} rad",
            rel.yaw
        );
        assert!(
            !footprints_overlap(&stance, &soles[1 - i], &s.pose, &soles[i]),
            "{case}: step {k}: the footprints overlap"
        );
        feet[i] = s.pose;
    }
    feet
}

#[test]
fn pose_algebra_round_trips() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    for _ in 0..1000 {
        let mut p = || {
            Pose2::new(
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
                rng.random_range(-PI..PI),
            )
        };
        let (a, b) = (p(), p());
        let back = a.compose(&a.between(&b));
        assert!((back.x - b.x).abs() < 1e-12 && (back.y - b.y).abs() < 1e-12);
        assert!(wrap_angle(back.yaw - b.yaw).abs() < 1e-12);
        // A point into a pose's axes and back; a vector turned as the difference of two
        // transformed points.
        let q = b.position();
        assert!((a.transform_point(a.point_in(q)) - q).norm() < 1e-12);
        let v = nalgebra::Vector2::new(b.yaw, -b.x);
        let turned = a.transform_point(v) - a.transform_point(nalgebra::Vector2::zeros());
        assert!((a.rotate(v) - turned).norm() < 1e-12);
    }
    assert_eq!(wrap_angle(3.0 * PI), PI);
    assert_eq!(wrap_angle(-PI), PI);
}

#[test]
fn two_metres_forward_in_steps_of_twenty_centimetres_and_a_closing_step() {
    let l = StepLimits::default();
    let start = standing(&Pose2::default());
    let goal = Pose2::new(2.0, 0.0, 0.0);
    let mut out = Footsteps::default();
    let plan = plan_to_goal(start, &goal, None, false, &l, &soles(), &mut out);
    assert!(plan.reached);
    // 10 steps of 0.2 m (each foot leapfrogging the other), then the left closes.
    assert_eq!(out.len(), 11, "{:?}", out.as_slice());
    assert_eq!(out.as_slice()[0].foot, Support::Left);
    let feet = check_steps(start, out.as_slice(), &l, "2 m forward");
    for (k, s) in out.as_slice().iter().enumerate().take(10) {
        assert!(
            (s.pose.x - 0.2 * (k + 1) as f64).abs() < 1e-12,
            "step {k}: {:?}",
            s.pose
        );
    }
    let mid = Pose2::midway(&feet[0], &feet[1]);
    assert!((mid.x - 2.0).abs() < 1e-9 && mid.y.abs() < 1e-9 && mid.yaw.abs() < 1e-12);
}

/// From rest the first step goes half as far (forward and backward), the rest as far as
/// the limits allow; sideways and turning are not shortened. Both planners.
#[test]
fn the_first_step_from_rest_is_half_a_step() {
    let l = StepLimits::default();
    let start = standing(&Pose2::default());
    let mut out = Footsteps::default();
    for (goal, first_x) in [(2.0, 0.5 * l.forward), (-1.0, -0.5 * l.backward)] {
        assert!(
            plan_to_goal(
                start,
                &Pose2::new(goal, 0.0, 0.0),
                None,
                true,
                &l,
                &soles(),
                &mut out
            )
            .reached
        );
        let steps = out.as_slice();
        assert!(
            (steps[0].pose.x - first_x).abs() < 1e-12,
            "{goal}: {:?}",
            steps[0]
        );
        // The second lands a full step ahead of (or behind) the first.
        let full = if goal > 0.0 { l.forward } else { -l.backward };
        assert!(
            (steps[1].pose.x - steps[0].pose.x - full).abs() < 1e-12,
            "{goal}: {:?}",
            &steps[..2]
        );
        check_steps(start, steps, &l, "from rest");
    }
    // A turn from rest is not shortened.
    plan_to_goal(
        start,
        &Pose2::new(0.0, 0.0, PI / 2.0),
        None,
        true,
        &l,
        &soles(),
        &mut out,
    );
    assert!(
        (out.as_slice()[0].pose.yaw - l.yaw).abs() < 1e-12,
        "{:?}",
        out.as_slice()[0]
    );
    // A velocity faster than half a step per period: the first step is clipped to half.
    let v = Velocity {
        vx: 0.3,
        vy: 0.0,
        wz: 0.0,
    };
    plan_velocity(
        start,
        Pose2::midway(&start[0], &start[1]),
        Support::Left,
        true,
        v,
        1.0,
        4,
        &l,
        &soles(),
        &mut out,
    );
    assert!(
        (out.as_slice()[0].pose.x - 0.5 * l.forward).abs() < 1e-12,
        "{:?}",
        out.as_slice()[0]
    );
    plan_velocity(
        start,
        Pose2::midway(&start[0], &start[1]),
        Support::Left,
        false,
        v,
        1.0,
        4,
        &l,
        &soles(),
        &mut out,
    );
    assert!(
        (out.as_slice()[0].pose.x - l.forward).abs() < 1e-12,
        "{:?}",
        out.as_slice()[0]
    );
}

#[test]
fn turning_in_place_stays_within_fifteen_degrees_a_step_and_keeps_the_feet_apart() {
    let l = StepLimits::default();
    for yaw in [PI / 2.0, -PI / 2.0, PI] {
        let start = standing(&Pose2::default());
        let goal = Pose2::new(0.0, 0.0, yaw);
        let mut out = Footsteps::default();
        assert!(
            plan_to_goal(start, &goal, None, false, &l, &soles(), &mut out).reached,
            "{yaw}"
        );
        // The side it turns to opens first.
        let first = if yaw < 0.0 { Support::Right } else { Support::Left };
        assert_eq!(out.as_slice()[0].foot, first);
        let feet = check_steps(start, out.as_slice(), &l, &format!("turn {yaw:.3}"));
        let mid = Pose2::midway(&feet[0], &feet[1]);
        assert!(wrap_angle(mid.yaw - yaw).abs() < 1e-9 && mid.x.abs() < 1e-9 && mid.y.abs() < 1e-9);
        // About a step per 15°.
        let min_steps = (yaw.abs() / l.yaw).ceil() as usize;
        assert!(
            out.len() >= min_steps && out.len() <= min_steps + 3,
            "{yaw}: {} steps",
            out.len()
        );
    }
}

#[test]
fn random_goals_are_reached_within_the_steps_reach_and_without_collision() {
    let l = StepLimits::default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut reached = 0;
    for case in 0..500 {
        let robot = Pose2::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-PI..PI),
        );
        let start = standing(&robot);
        let goal = robot.compose(&Pose2::new(
            rng.random_range(-1.0..2.0),
            rng.random_range(-0.8..0.8),
            rng.random_range(-PI..PI),
        ));
        let mut out = Footsteps::default();
        let plan = plan_to_goal(start, &goal, None, false, &l, &soles(), &mut out);
        let feet = check_steps(start, out.as_slice(), &l, &format!("goal {case}"));
        if plan.reached {
            reached += 1;
            let mid = Pose2::midway(&feet[0], &feet[1]);
            assert!(
                (mid.x - goal.x).abs() < 1e-5 && (mid.y - goal.y).abs() < 1e-5,
                "{case}"
            );
            assert!(wrap_angle(mid.yaw - goal.yaw).abs() < 1e-5, "{case}");
        } else {
            assert_eq!(
                out.len(),
                MAX_FOOTSTEPS,
                "{case}: not reached in {} steps",
                out.len()
            );
        }
    }
    // The goals are within a few metres and half a turn: nearly all fit in one plan.
    assert!(reached >= 450, "{reached} of 500 goals reached in one plan");
}

#[test]
fn a_velocity_beyond_the_steps_is_clipped_and_reported() {
    let l = StepLimits::default();
    let t = 0.8;
    let start = standing(&Pose2::default());
    let mut out = Footsteps::default();
    // 0.25 m/s at 0.8 s a step is 0.2 m a step: followed as asked.
    let v = Velocity {
        vx: 0.25,
        vy: 0.0,
        wz: 0.0,
    };
    let clip = plan_velocity(
        start,
        Pose2::midway(&start[0], &start[1]),
        Support::Left,
        false,
        v,
        t,
        8,
        &l,
        &soles(),
        &mut out,
    );
    assert!(!clip.any());
    let feet = check_steps(start, out.as_slice(), &l, "0.25 m/s");
    // Steady state: the robot's pose advances v·T a step.
    let mid = Pose2::midway(&feet[0], &feet[1]);
    assert!((mid.x - (8.0 * 0.2 - 0.1)).abs() < 1e-9, "{mid:?}");
    // 1 m/s forward, 1 m/s sideways, 2 rad/s: each clipped, and said so.
    let v = Velocity {
        vx: 1.0,
        vy: -1.0,
        wz: 2.0,
    };
    let clip = plan_velocity(
        start,
        Pose2::midway(&start[0], &start[1]),
        Support::Right,
        false,
        v,
        t,
        8,
        &l,
        &soles(),
        &mut out,
    );
    assert!(clip.vx && clip.vy && clip.wz);
    let (fwd, _, side, turn) = l.max_velocity(t);
    assert_eq!(
        clip.followed,
        Velocity {
            vx: fwd,
            vy: -side,
            wz: turn
        }
    );
    check_steps(start, out.as_slice(), &l, "clipped");
}

#[test]
fn random_velocities_step_within_the_reach_and_without_collision() {
    let l = StepLimits::default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for case in 0..300 {
        let start = standing(&Pose2::new(0.0, 0.0, rng.random_range(-PI..PI)));
        let v = Velocity {
            vx: rng.random_range(-0.3..0.4),
            vy: rng.random_range(-0.2..0.2),
            wz: rng.random_range(-0.6..0.6),
        };
        let swing = if rng.random_bool(0.5) {
            Support::Left
        } else {
            Support::Right
        };
        let mut out = Footsteps::default();
        plan_velocity(
            start,
            Pose2::midway(&start[0], &start[1]),
            swing,
            false,
            v,
            0.8,
            12,
            &l,
            &soles(),
            &mut out,
        );
        assert_eq!(out.len(), 12);
        check_steps(start, out.as_slice(), &l, &format!("velocity {case}: {v:?}"));
    }
}

/// A plan over a walk's footsteps (1 m forward, 0.2 m left, turning 0.5 rad): the stance
/// soles' centres, then the final midpoint; and the feet standing in each double support
/// (the first, then the one after each single support).
fn walk_plan() -> (DcmPlan, Vec<Vector2<f64>>, DcmTiming, Vec<[Pose2; 2]>) {
    let l = StepLimits::default();
    let start = standing(&Pose2::default());
    let mut out = Footsteps::default();
    plan_to_goal(
        start,
        &Pose2::new(1.0, 0.2, 0.5),
        None,
        false,
        &l,
        &soles(),
        &mut out,
    );
    let soles = soles();
    let centre = |foot: Support, pose: &Pose2| pose.transform_point(soles[foot.index()].center().xy());
    // Single support k stands on the foot that does not swing in step k: the other
    // side's latest landing (or its start).
    let mut feet = start;
    let mut cmps = Vec::new();
    let mut doubles = vec![start];
    for s in out.as_slice() {
        let i = s.foot.index();
        cmps.push(centre(s.foot.other(), &feet[1 - i]));
        feet[i] = s.pose;
        doubles.push(feet);
    }
    cmps.push(0.5 * (centre(Support::Left, &feet[0]) + centre(Support::Right, &feet[1])));
    let timing = DcmTiming::default();
    let mut plan = DcmPlan::new((9.81f64 / 0.5345).sqrt());
    let xi0 = 0.5 * (centre(Support::Left, &start[0]) + centre(Support::Right, &start[1]));
    plan.plan(0.5, xi0, Vector2::zeros(), &cmps, &timing).unwrap();
    (plan, cmps, timing, doubles)
}

/// Whether `p` lies inside the convex hull of both soles' footprints at `feet`, at least
/// `margin` from its edges.
fn inside_support(p: Vector2<f64>, feet: &[Pose2; 2], margin: f64) -> bool {
    let soles = soles();
    let mut pts: Vec<Vector2<f64>> = Vec::new();
    for (f, r) in feet.iter().zip(&soles) {
        for (x, y) in [
            (r.x[0], r.y[0]),
            (r.x[1], r.y[0]),
            (r.x[1], r.y[1]),
            (r.x[0], r.y[1]),
        ] {
            pts.push(f.transform_point(Vector2::new(x, y)));
        }
    }
    // Gift wrapping: a point is inside a convex hull when it is on the inner side of
    // every edge between two of its corners that has all corners on one side.
    let cross = |o: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>| (a - o).perp(&(b - o));
    for i in 0..pts.len() {
        for j in 0..pts.len() {
            if i == j || (pts[i] - pts[j]).norm() < 1e-12 {
                continue;
            }
            let (a, b) = (pts[i], pts[j]);
            if pts.iter().all(|&q| cross(a, b, q) >= -1e-12) {
                // A hull edge, the hull to its left: p must be `margin` inside it.
                if cross(a, b, p) / (b - a).norm() < margin {
                    return false;
                }
            }
        }
    }
    true
}

#[test]
fn the_dcm_plan_is_continuous_and_holds_the_cmp_on_the_stance_sole() {
    let (plan, cmps, timing, _) = walk_plan();
    let (t0, t1) = plan.span();
    let n = cmps.len() - 1;
    assert_eq!(plan.single_supports().len(), n);
    assert!(
        (t1 - (t0 + timing.initial + n as f64 * timing.step() - timing.double_support + timing.last)).abs()
            < 1e-9
    );
    // At rest before and after.
    let s = plan.sample(t0);
    assert!(s.xi_dot.norm() < 1e-12);
    let s = plan.sample(t1 + 1.0);
    assert_eq!(s.xi, cmps[n]);
    assert!((plan.sample(t1 - 1e-9).xi - cmps[n]).norm() < 1e-9);
    // The CMP sits on the stance sole's centre through each single support.
    for (k, &(a, b)) in plan.single_supports().iter().enumerate() {
        for f in [0.0, 0.3, 0.7, 0.999] {
            let s = plan.sample(a + f * (b - a));
            assert!((s.cmp - cmps[k]).norm() < 1e-12, "single support {k}");
        }
    }
    // ξ and ξ̇ (hence the CMP) continuous across every boundary; ξ̇ the derivative of ξ.
    let mut edges = vec![t0];
    for &(a, b) in plan.single_supports() {
        edges.extend([a, b]);
    }
    edges.push(t1);
    continuous_with_its_rate(&plan, &edges, (t0, t1));
}

/// ξ, ξ̇ and the CMP continuous across every boundary in `edges`, and ξ̇ the derivative of
/// ξ (central differences) over `span`.
fn continuous_with_its_rate(plan: &DcmPlan, edges: &[f64], span: (f64, f64)) {
    let h = 1e-9;
    for &e in edges {
        let (l, r) = (plan.sample(e - h), plan.sample(e + h));
        assert!((l.xi - r.xi).norm() < 1e-8, "ξ jumps at {e}");
        assert!((l.xi_dot - r.xi_dot).norm() < 1e-6, "ξ̇ jumps at {e}");
        assert!((l.cmp - r.cmp).norm() < 1e-6, "the CMP jumps at {e}");
    }
    let mut t = span.0 + 1e-3;
    while t < span.1 {
        let d = 1e-6;
        let numeric = (plan.sample(t + d).xi - plan.sample(t - d).xi) / (2.0 * d);
        assert!((numeric - plan.sample(t).xi_dot).norm() < 1e-5, "ξ̇ at {t}");
        t += 0.0137;
    }
}

/// A push-recovery step's plan, forward from a moving DCM: the CMP held, then moved at a
/// constant rate, then held on the stance sole, and the DCM under it the exact solution
/// of `ξ̇ = ω (ξ − r)` (checked against small Euler steps of that equation with the
/// plan's own CMP), continuous everywhere, at rest over `rest` in the end.
#[test]
fn a_step_plan_is_the_dcm_under_its_own_cmps_and_ends_at_rest() {
    let mut plan = DcmPlan::new(4.3);
    let w = plan.omega();
    let step = StepPlan {
        hold: Vector2::new(-0.038, -0.15),
        hold_s: 0.03,
        unload_s: 0.08,
        stance: Vector2::new(-0.038, -0.016),
        single_support_s: 0.3,
        rest: Vector2::new(-0.13, -0.12),
        last_s: 1.0,
    };
    let (t0, xi0) = (2.0, Vector2::new(-0.055, -0.068));
    plan.plan_step(t0, xi0, &step).unwrap();
    let (lift, land) = plan.single_supports()[0];
    assert!((lift - (t0 + 0.11)).abs() < 1e-12 && (land - (lift + 0.3)).abs() < 1e-12);
    let (start, end) = plan.span();
    assert!(start == t0 && (end - (land + 1.0)).abs() < 1e-12);
    assert_eq!(plan.sample(t0).xi, xi0);
    // The CMP: held, a straight ramp to the stance point (midway at its middle), held.
    let at = |t: f64| plan.sample(t).cmp;
    assert!((at(t0 + 0.01) - step.hold).norm() < 1e-12);
    assert!((at(t0 + 0.07) - (step.hold + step.stance) * 0.5).norm() < 1e-12);
    for f in [0.0, 0.5, 0.999] {
        assert!((at(lift + f * (land - lift)) - step.stance).norm() < 1e-12);
    }
    // Euler steps of the DCM's dynamics under the sampled CMP, to the touch-down.
    let n = 400_000;
    let h = (land - t0) / n as f64;
    let mut x = xi0;
    for k in 0..n {
        let t = t0 + (k as f64 + 0.5) * h;
        x += (x - plan.sample(t).cmp) * (w * h);
    }
    assert!(
        (x - plan.sample(land).xi).norm() < 1e-6,
        "{x:?} {:?}",
        plan.sample(land).xi
    );
    // Continuous at every boundary (the CMP too: the ramp starts and ends where it is
    // held), ξ̇ the derivative of ξ.
    continuous_with_its_rate(&plan, &[t0 + 0.03, lift, land], (t0, end));
    let s = plan.sample(end + 0.5);
    assert!(s.xi == step.rest && s.xi_dot == Vector2::zeros());
    // Refused: a non-positive unloading, a non-finite point.
    let bad = StepPlan {
        unload_s: 0.0,
        ..step
    };
    assert_eq!(
        plan.plan_step(t0, xi0, &bad),
        Err(DcmPlanError::StepTiming([0.03, 0.0, 0.3, 1.0]))
    );
    let bad = StepPlan {
        rest: Vector2::new(f64::NAN, 0.0),
        ..step
    };
    assert_eq!(plan.plan_step(t0, xi0, &bad), Err(DcmPlanError::NonFinite));
}

/// The recursion itself: with the CMP held on each stance sole from switch to switch (no
/// double support), the DCM would be continuous at every switch and end at the final CMP.
/// So each single support's exponential, extended forward to the switch after it, must
/// meet the next one's extended backward, and the last must reach the final CMP, at the
/// switch times `split · double_support` into each double support.
#[test]
fn the_single_supports_dcms_meet_at_the_switches() {
    let (plan, cmps, timing, _) = walk_plan();
    let w = plan.omega();
    let singles = plan.single_supports();
    let before = timing.split * timing.double_support;
    let after = timing.double_support - before;
    for k in 0..singles.len() {
        let forward = cmps[k] + (plan.sample(singles[k].1).xi - cmps[k]) * (w * before).exp();
        let backward = match singles.get(k + 1) {
            Some(next) => cmps[k + 1] + (plan.sample(next.0).xi - cmps[k + 1]) * (-w * after).exp(),
            None => cmps[k + 1],
        };
        assert!(
            (forward - backward).norm() < 1e-12,
            "switch {k}: {forward:?} vs {backward:?}"
        );
    }
}

/// The CMP is where the contact wrenches must put the centre of pressure: through each
/// double support it must stay inside the support polygon of both feet (1 cm in from its
/// edges) as it moves from one sole's centre to the next's, whatever the cubics do
/// between. Any smooth DCM path has *some* CMP (`ξ − ξ̇/ω`); only the right DCMs at the
/// switches, from the backward recursion, keep it on the feet. And the CoM reference
/// driven by the DCM comes to rest over the final CMP.
#[test]
fn the_cmp_stays_on_the_feet_and_the_com_comes_to_rest() {
    let (plan, cmps, timing, doubles) = walk_plan();
    let w = plan.omega();
    let (t0, t1) = plan.span();
    let r_final = cmps[cmps.len() - 1];
    let singles = plan.single_supports();
    // The double supports: the first, then the one after each single support.
    let mut spans = vec![(t0, singles[0].0)];
    for k in 0..singles.len() {
        let from = singles[k].1;
        spans.push((from, singles.get(k + 1).map_or(from + timing.last, |s| s.0)));
    }
    assert_eq!(spans.len(), doubles.len());
    for ((from, to), feet) in spans.iter().zip(&doubles) {
        for i in 0..=400 {
            let t = from + (to - from) * i as f64 / 400.0;
            let p = plan.sample(t).cmp;
            assert!(
                inside_support(p, feet, 0.01),
                "the CMP {p:?} at {t:.3} s is not on the feet {feet:?}"
            );
        }
    }

    let mut com = ComReference::new(plan.sample(t0).xi);
    let dt = 1e-3;
    let mut t = t0;
    let mut last = [Vector2::zeros(); 3];
    while t < t1 + 3.0 {
        t += dt;
        last = com.advance(&plan.sample(t), w, dt);
    }
    assert!(
        (last[0] - r_final).norm() < 1e-4 && last[1].norm() < 1e-3,
        "{last:?}"
    );
}

#[test]
fn without_steps_the_dcm_shifts_to_the_point_and_rests() {
    let mut plan = DcmPlan::new(4.28);
    let timing = DcmTiming::default();
    let target = Vector2::new(0.02, -0.05);
    plan.plan(1.0, Vector2::zeros(), Vector2::zeros(), &[target], &timing)
        .unwrap();
    assert!(plan.single_supports().is_empty());
    let (_, t1) = plan.span();
    assert!((t1 - (1.0 + timing.initial + timing.last)).abs() < 1e-12);
    assert_eq!(plan.sample(t1).xi, target);
    assert_eq!(plan.sample(0.0).xi, Vector2::zeros());
    assert!(plan
        .plan(0.0, Vector2::zeros(), Vector2::zeros(), &[], &timing)
        .is_err());
    let bad = DcmTiming {
        single_support: 0.0,
        ..timing
    };
    assert!(plan
        .plan(0.0, Vector2::zeros(), Vector2::zeros(), &[target], &bad)
        .is_err());
    assert!(plan
        .plan(
            0.0,
            Vector2::new(f64::NAN, 0.0),
            Vector2::zeros(),
            &[target],
            &timing
        )
        .is_err());
    let too_many = vec![target; MAX_FOOTSTEPS + 2];
    assert!(plan
        .plan(0.0, Vector2::zeros(), Vector2::zeros(), &too_many, &timing)
        .is_err());
}

#[test]
fn the_swing_leaves_and_lands_at_rest_and_peaks_at_mid_swing() {
    let s = SwingTrajectory {
        from: Pose2::new(0.0, 0.07, 0.1),
        z0: 0.0,
        to: Pose2::new(0.4, 0.09, -0.2),
        z1: 0.01,
        height: 0.03,
        t0: 2.0,
        duration: 0.6,
    };
    let a = s.sample(2.0);
    let b = s.sample(2.6);
    assert!((a.position - nalgebra::Vector3::new(0.0, 0.07, 0.0)).norm() < 1e-15);
    assert!((b.position - nalgebra::Vector3::new(0.4, 0.09, 0.01)).norm() < 1e-15);
    for e in [a, b, s.sample(1.0), s.sample(3.0)] {
        assert!(e.velocity.norm() < 1e-15 && e.acceleration.norm() < 1e-12);
        assert!(e.yaw_rate.abs() < 1e-15 && e.yaw_acceleration.abs() < 1e-12);
    }
    assert!((b.yaw - (-0.2)).abs() < 1e-15);
    let mid = s.sample(2.3);
    assert!((mid.position.z - (0.005 + 0.03)).abs() < 1e-15);
    // The derivatives are the path's.
    let d = 1e-6;
    let mut t = 2.0 + 1e-3;
    while t < 2.6 {
        let (m, p, c) = (s.sample(t - d), s.sample(t + d), s.sample(t));
        assert!(
            ((p.position - m.position) / (2.0 * d) - c.velocity).norm() < 1e-6,
            "{t}"
        );
        assert!(
            ((p.velocity - m.velocity) / (2.0 * d) - c.acceleration).norm() < 1e-4,
            "{t}"
        );
        assert!(((p.yaw - m.yaw) / (2.0 * d) - c.yaw_rate).abs() < 1e-6, "{t}");
        t += 0.011;
    }
}
