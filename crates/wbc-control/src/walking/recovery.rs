//! Push recovery by a step: when a push has carried the DCM (capture point) out of the
//! two feet's support, no contact wrench can hold it and the robot must change its
//! support. This is the step's choice: which foot, where it lands and when (capture-point
//! step adjustment, as in Englsberger et al.'s and Khadiv et al.'s DCM step timing and
//! location adaptation, here with the timing fixed and the location chosen).
//!
//! With the CoM at constant height the DCM obeys `ξ̇ = ω (ξ − r)`: held at one CMP `r`
//! for `T`, it goes to `r + e^{ωT} (ξ − r)`. The step is planned forward from the DCM
//! as estimated, every CMP inside the support it is in at that moment (the plan is
//! [`super::DcmPlan::plan_step`]; `cmp_margin` inside the soles' edges throughout):
//!
//! 1. the transfer (`transfer_s`, both feet down): the CMP `r_t` is held, then moved at
//!    a constant rate to the stance sole's `r₀` over the swing foot's unloading
//!    (`walk.unload_s`, at most the transfer), so the swing foot is unloaded by the
//!    plan itself when it lifts. `r₀` is the point of the stance sole nearest the DCM
//!    (its heel or toe edge for a push out behind or ahead, its inner edge for a DCM
//!    between the feet: the least the DCM drifts across in single support). The DCM goes
//!    from `ξ₀` to `ξ_lift = r₀ + (r₀ − r_t) q + e^{ωT} (ξ₀ − r_t)`,
//!    `q = (1 − e^{ω T_u}) / (ω T_u)`;
//! 2. the single support (`single_support_s`) on `r₀`: the DCM goes on to the switch
//!    `switch_s` after the touch-down, `ξ_F = r₀ + e^{ω (T_ss + T_switch)} (ξ_lift − r₀)`;
//! 3. there it comes to rest, a fraction `rest_fraction` (β) of the way from the stance
//!    sole's centre to the landing sole's.
//!
//! Along the stance sole the CMP stays at `r₀` throughout, and the landing sole's centre
//! is `(ξ_F − (1 − β) c_stance) / β`, clipped to the leg's reach (`forward`,
//! `backward`). Across, the transfer's CMP is solved for the lift-off point that brings
//! the DCM to rest beside the stance foot at `width`; a DCM that far from the stance
//! foot needs a CMP beyond the swing sole, so `r_t` is clipped to the two soles and the
//! landing moves out to where the DCM then comes to rest, at most `walk.limits.max_width`
//! (the feet never cross). The stance foot is the one nearer the DCM (it carries the
//! weight already; the other unloads in the transfer). A DCM outside the soles sideways,
//! beyond the stance foot's outer edge, is not caught by this step (only the loaded foot
//! could step out, and it cannot unload in time): no step is chosen, and the standing
//! plan keeps the robot on the foot that can hold it, if any.
//!
//! A first version fitted the transfer as a cubic from the DCM's rate to the lift-off
//! the single support needed: its CMP swung 2.5 cm out beyond the swing sole, which then
//! carried 290 N two tenths of a second before it had to lift, and the robot fell.
//!
//! [`choose_step`] is a few flops and allocates nothing.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::dcm::StepPlan;
use super::Pose2;
use crate::config::Support;
use crate::cwc::SupportRectangle;

/// `[control.walk.recovery]`: push recovery by a step while standing.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecoveryConfig {
    /// A step is taken once the DCM is this far outside the support hull of both soles, m.
    pub trigger_margin: f64,
    /// Both feet down while the swing foot unloads, s.
    #[serde(rename = "transfer_s")]
    pub transfer: f64,
    /// The swing, s.
    #[serde(rename = "single_support_s")]
    pub single_support: f64,
    /// The DCM plan's switch to the final CMP this long after the touch-down, s.
    #[serde(rename = "switch_s")]
    pub switch: f64,
    /// From the touch-down to standing, s.
    #[serde(rename = "final_s")]
    pub last: f64,
    /// The predicted CMP is held this far inside the stance sole's edges, m.
    pub cmp_margin: f64,
    /// Where the DCM comes to rest after the step, as a fraction of the way from the
    /// stance sole's centre to the landing sole's (1: over the landing foot).
    pub rest_fraction: f64,
    /// The landing sole at most this far ahead of the stance sole, m.
    pub forward: f64,
    /// ... and at most this far behind it, m.
    pub backward: f64,
    /// The lateral distance of the sole frames after the step, m.
    pub width: f64,
    /// While walking, the swing foot's landing moves once the DCM error the stance sole
    /// cannot absorb (beyond its CMP's reach, `cmp_margin` inside its edges) would have
    /// grown to this much at the touch-down, m (0: never).
    pub adjust_trigger: f64,
    /// The output stage's torque rate limit from a recovery step's decision until the
    /// robot stands again, N·m/s (0: the law's `torque_rate_limit`). Shedding the swing
    /// foot's load in a 0.1 s transfer takes faster torques than standing wants: at
    /// 300 N·m/s the foot still carried 100 N when it had to lift.
    pub torque_rate_limit: f64,
}

impl Default for RecoveryConfig {
    fn default() -> Self {
        RecoveryConfig {
            trigger_margin: 0.005,
            transfer: 0.1,
            single_support: 0.3,
            switch: 0.03,
            last: 1.0,
            cmp_margin: 0.01,
            rest_fraction: 0.9,
            forward: 0.25,
            backward: 0.2,
            width: 0.14,
            adjust_trigger: 0.01,
            torque_rate_limit: 0.0,
        }
    }
}

/// What the step's choice needs of the walk around it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepContext {
    /// The DCM's `√(g/z)`, s⁻¹.
    pub omega: f64,
    /// The swing foot's unloading at the end of the transfer (`walk.unload_s`), s: the CMP
    /// moves to the stance sole over it.
    pub unload_s: f64,
    /// The widest the soles may be after the step (`walk.limits.max_width`), m.
    pub max_width: f64,
}

/// A recovery step as chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoveryStep {
    /// The foot that steps.
    pub swing: Support,
    /// Where its sole lands (world, horizontal).
    pub landing: Pose2,
    /// The DCM plan's CMPs and timing, world ([`super::DcmPlan::plan_step`]).
    pub plan: StepPlan,
    /// The DCM predicted at the lift-off, world, m.
    pub dcm_at_lift: Vector2<f64>,
    /// The landing was clipped to the leg's reach or the widest stance: one step does not
    /// bring the DCM to rest where it was chosen to.
    pub clipped: bool,
}

/// The recovery step for the DCM at `dcm` with the soles at `feet` (their support
/// rectangles `soles`, left and right); `None` when the DCM is outside sideways (see the
/// module's text).
pub fn choose_step(
    cfg: &RecoveryConfig,
    ctx: &StepContext,
    feet: &[Pose2; 2],
    soles: &[SupportRectangle; 2],
    dcm: Vector2<f64>,
) -> Option<RecoveryStep> {
    let omega = ctx.omega;
    let centre = |f: usize| feet[f].transform_point(soles[f].center().xy());
    let stance_foot = if (dcm - centre(0)).norm() <= (dcm - centre(1)).norm() {
        Support::Left
    } else {
        Support::Right
    };
    let (stance, swing) = (stance_foot.index(), stance_foot.other().index());
    let st = feet[stance];
    let rect = &soles[stance];
    // The DCM in the stance sole's axes.
    let xi = st.point_in(dcm);
    // The right sole's rectangle is mirrored: its outer edge is its lowest y.
    let outward = stance_foot.sign();
    let outer = if stance == 0 { rect.y[1] } else { rect.y[0] };
    if outward * (xi.y - outer) > 0.0 {
        return None;
    }
    let m = cfg.cmp_margin;
    let inside = |v: f64, lo: f64, hi: f64| v.clamp(lo + m, (hi - m).max(lo + m));
    let c_stance = rect.center().xy();
    let c_swing_offset = soles[swing].center().xy();
    let unload = ctx.unload_s.min(cfg.transfer).max(1e-3);
    let hold_s = (cfg.transfer - unload).max(0.0);
    let e_hold = (omega * hold_s).exp();
    let e_unload = (omega * unload).exp();
    let e_t = e_hold * e_unload;
    let e_s = (omega * (cfg.single_support + cfg.switch)).exp();
    // The stance sole's CMP: the point of the sole nearest the DCM, the margin inside
    // (the inner edge for a DCM between the feet: the least the DCM drifts across).
    let r0 = Vector2::new(
        inside(xi.x, rect.x[0], rect.x[1]),
        inside(xi.y, rect.y[0], rect.y[1]),
    );
    // Sagittal: the CMP at that edge all along; the DCM diverges from it.
    let lift_x = r0.x + (xi.x - r0.x) * e_t;
    let rest_x = r0.x + (lift_x - r0.x) * e_s;
    // The landing: the rest point a fraction β of the way between the soles' centres.
    let beta = cfg.rest_fraction;
    let landing_for = |rest: f64, c: f64, offset: f64| (rest - (1.0 - beta) * c) / beta - offset;
    let want_x = landing_for(rest_x, c_stance.x, c_swing_offset.x);
    let land_x = want_x.clamp(-cfg.backward, cfg.forward);
    // Across, the nominal width first: the DCM's lift-off point that brings it to rest
    // there, and the transfer's CMP that takes it there, `ξ_lift = r₀ + (r₀ − r_t) q +
    // e^{ωT} (ξ₀ − r_t)` with `q = (1 − e^{ω T_u}) / (ω T_u)` (held for `T − T_u`, then
    // moved to `r₀` at a constant rate over `T_u`), within the two soles as they stand.
    let nominal = -outward * cfg.width;
    let rest_y = (1.0 - beta) * c_stance.y + beta * (nominal + c_swing_offset.y);
    let lift_y = r0.y + (rest_y - r0.y) / e_s;
    let q = (1.0 - e_unload) / (omega * unload);
    let rt_y = (r0.y * (1.0 + q) + e_t * xi.y - lift_y) / (q + e_t);
    let now = st.between(&feet[swing]).y;
    let swing_y = soles[swing].y;
    let (lo, hi) = if stance == 0 {
        (now + swing_y[0], rect.y[1])
    } else {
        (rect.y[0], now + swing_y[1])
    };
    let rt = Vector2::new(r0.x, inside(rt_y, lo, hi));
    // Where that CMP takes the DCM, and the landing across that brings it to rest
    // (wider than nominal when the transfer's CMP was clipped), within the widest stance.
    let lift_y = r0.y + (r0.y - rt.y) * q + e_t * (xi.y - rt.y);
    let rest_y = r0.y + (lift_y - r0.y) * e_s;
    let want_w = -outward * landing_for(rest_y, c_stance.y, c_swing_offset.y);
    let width = want_w.clamp(cfg.width, ctx.max_width.max(cfg.width));
    let land = Vector2::new(land_x, -outward * width);
    let c_land = land + c_swing_offset;
    let rest = c_stance * (1.0 - beta) + c_land * beta;
    let world = |p: Vector2<f64>| st.transform_point(p);
    Some(RecoveryStep {
        swing: stance_foot.other(),
        landing: st.compose(&Pose2::new(land.x, land.y, 0.0)),
        plan: StepPlan {
            hold: world(rt),
            hold_s,
            unload_s: unload,
            stance: world(r0),
            single_support_s: cfg.single_support,
            rest: world(rest),
            last_s: cfg.last,
        },
        dcm_at_lift: world(Vector2::new(lift_x, lift_y)),
        clipped: land_x != want_x || want_w > width + 1e-12,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const OMEGA: f64 = 4.3;

    fn soles() -> [SupportRectangle; 2] {
        [
            SupportRectangle {
                x: [-0.05, 0.10],
                y: [-0.03, 0.04],
            },
            SupportRectangle {
                x: [-0.05, 0.10],
                y: [-0.04, 0.03],
            },
        ]
    }

    fn side_by_side(yaw: f64, at: Vector2<f64>) -> [Pose2; 2] {
        let robot = Pose2::new(at.x, at.y, yaw);
        [
            robot.compose(&Pose2::new(0.0, 0.07, 0.0)),
            robot.compose(&Pose2::new(0.0, -0.07, 0.0)),
        ]
    }

    const UNLOAD: f64 = 0.08;

    fn ctx() -> StepContext {
        StepContext {
            omega: OMEGA,
            unload_s: UNLOAD,
            max_width: 0.22,
        }
    }

    /// `ξ̇ = ω (ξ − r(t))` from `t = 0` to `t`, integrated by small Euler steps (not the
    /// closed forms the planner uses).
    fn drift(xi: Vector2<f64>, r: impl Fn(f64) -> Vector2<f64>, t: f64) -> Vector2<f64> {
        let n = 200_000;
        let h = t / n as f64;
        let mut x = xi;
        for k in 0..n {
            x += (x - r((k as f64 + 0.5) * h)) * (OMEGA * h);
        }
        x
    }

    /// The plan's transfer CMP at `t` from the decision: held, then moved to the stance.
    fn transfer_cmp(p: &StepPlan, t: f64) -> Vector2<f64> {
        let u = ((t - p.hold_s) / p.unload_s).clamp(0.0, 1.0);
        p.hold + (p.stance - p.hold) * u
    }

    /// Where the DCM goes under the step's own CMPs: the lift-off and the rest point.
    fn simulate(s: &RecoveryStep, xi: Vector2<f64>, cfg: &RecoveryConfig) -> (Vector2<f64>, Vector2<f64>) {
        let p = &s.plan;
        let lift = drift(xi, |t| transfer_cmp(p, t), cfg.transfer);
        let rest = drift(lift, |_| p.stance, cfg.single_support + cfg.switch);
        (lift, rest)
    }

    fn inside(r: &SupportRectangle, at: &Pose2, p: Vector2<f64>, margin: f64) -> bool {
        let q = at.point_in(p);
        r.holds_inside([q.x, q.y], margin - 1e-12)
    }

    #[test]
    fn a_dcm_ahead_is_caught_by_the_far_foot_landing_where_the_dcm_comes_to_rest() {
        let cfg = RecoveryConfig::default();
        let feet = side_by_side(0.0, Vector2::zeros());
        // Ahead, 5 mm beyond the toes, nearer the left sole.
        let xi = Vector2::new(0.105, 0.05);
        let s = choose_step(&cfg, &ctx(), &feet, &soles(), xi).unwrap();
        assert_eq!(s.swing, Support::Right, "the foot farther from the DCM steps");
        assert!(!s.clipped, "{s:?}");
        // Beside the stance foot at the recovery width, ahead, turned as it.
        assert!((s.landing.y - (0.07 - cfg.width)).abs() < 1e-12, "{s:?}");
        assert!(s.landing.x > 0.1 && s.landing.x <= cfg.forward, "{s:?}");
        assert_eq!(s.landing.yaw, 0.0);
        // The transfer: held, then moved to the stance CMP over the unloading.
        assert!((s.plan.hold_s - (cfg.transfer - UNLOAD)).abs() < 1e-12);
        assert!((s.plan.unload_s - UNLOAD).abs() < 1e-12);
        // Under its own CMPs the DCM reaches the predicted lift-off point, then the
        // rest point at the switch along the sole. Across, this DCM (over the stance sole
        // already) would come to rest short of the nominal width: the step lands there
        // all the same and the last double support carries the DCM on, inside the feet.
        let (lift, rest) = simulate(&s, xi, &cfg);
        assert!(
            (lift - s.dcm_at_lift).norm() < 1e-5,
            "{lift:?} {:?}",
            s.dcm_at_lift
        );
        assert!(
            (rest.x - s.plan.rest.x).abs() < 1e-5,
            "{rest:?} {:?}",
            s.plan.rest
        );
        assert!(
            rest.y < 0.07 && rest.y > s.plan.rest.y,
            "{rest:?} {:?}",
            s.plan.rest
        );
        // The stance CMP at the left sole's toe, the margin inside; the transfer's
        // between the feet, inside one of the soles' hull.
        assert!(
            (s.plan.stance.x - (0.10 - cfg.cmp_margin)).abs() < 1e-12,
            "{:?}",
            s.plan
        );
        assert!(inside(&soles()[0], &feet[0], s.plan.stance, cfg.cmp_margin));
        assert!((s.plan.hold.x - s.plan.stance.x).abs() < 1e-12);
        assert!(
            s.plan.hold.y > -0.07 - 0.04 && s.plan.hold.y < 0.07 + 0.04,
            "{:?}",
            s.plan
        );
        // The rest point is rest_fraction of the way between the soles' centres.
        let c_stance = Vector2::new(0.025, 0.07 + 0.005);
        let c_land = Vector2::new(s.landing.x + 0.025, s.landing.y - 0.005);
        let want = c_stance + (c_land - c_stance) * cfg.rest_fraction;
        assert!((s.plan.rest - want).norm() < 1e-12, "{:?} {want:?}", s.plan.rest);
    }

    /// Between the feet (mid-sway), the DCM is too far from either sole for the transfer
    /// to bring it beside the stance foot: the transfer's CMP stops at the swing sole's
    /// edge, and the landing goes wider, where the DCM then comes to rest.
    #[test]
    fn a_dcm_between_the_feet_keeps_every_cmp_on_the_soles_and_lands_wider() {
        // A short transfer: too short to carry the DCM beside the stance foot.
        let cfg = RecoveryConfig {
            transfer: 0.06,
            ..RecoveryConfig::default()
        };
        let feet = side_by_side(0.0, Vector2::zeros());
        let xi = Vector2::new(-0.06, -0.001);
        let s = choose_step(&cfg, &ctx(), &feet, &soles(), xi).unwrap();
        assert_eq!(s.swing, Support::Left);
        let swing_edge = 0.07 + 0.04 - cfg.cmp_margin;
        assert!((s.plan.hold.y - swing_edge).abs() < 1e-12, "{:?}", s.plan);
        assert!(inside(&soles()[0], &feet[0], s.plan.hold, cfg.cmp_margin));
        assert!(inside(&soles()[1], &feet[1], s.plan.stance, cfg.cmp_margin));
        // The stance CMP at the heel and the inner edge of the right sole.
        let at = feet[1].point_in(s.plan.stance);
        assert!((at.x - (-0.05 + cfg.cmp_margin)).abs() < 1e-12, "{at:?}");
        assert!((at.y - (0.03 - cfg.cmp_margin)).abs() < 1e-12, "{at:?}");
        let width = s.landing.y - feet[1].y;
        assert!(width > cfg.width + 0.01 && width <= 0.22, "{width} {s:?}");
        assert!(!s.clipped, "{s:?}");
        let (lift, rest) = simulate(&s, xi, &cfg);
        assert!(
            (lift - s.dcm_at_lift).norm() < 1e-5,
            "{lift:?} {:?}",
            s.dcm_at_lift
        );
        assert!((rest - s.plan.rest).norm() < 1e-5, "{rest:?} {:?}", s.plan.rest);
        // Wider than the widest stance: clipped, and said.
        let narrow = StepContext {
            max_width: 0.16,
            ..ctx()
        };
        let c = choose_step(&cfg, &narrow, &feet, &soles(), xi).unwrap();
        assert!(
            c.clipped && (c.landing.y - feet[1].y - 0.16).abs() < 1e-12,
            "{c:?}"
        );
    }

    #[test]
    fn a_dcm_behind_steps_back_and_one_out_of_reach_is_clipped() {
        let cfg = RecoveryConfig::default();
        let feet = side_by_side(0.0, Vector2::zeros());
        let s = choose_step(&cfg, &ctx(), &feet, &soles(), Vector2::new(-0.06, -0.05)).unwrap();
        assert_eq!(s.swing, Support::Left);
        assert!(s.landing.x < -0.05 && s.landing.x >= -cfg.backward, "{s:?}");
        assert!((s.landing.y - (-0.07 + cfg.width)).abs() < 1e-12, "{s:?}");
        // Far ahead: the leg's reach, and said.
        let far = choose_step(&cfg, &ctx(), &feet, &soles(), Vector2::new(0.4, 0.0)).unwrap();
        assert!(
            far.clipped && (far.landing.x - cfg.forward).abs() < 1e-12,
            "{far:?}"
        );
    }

    #[test]
    fn a_dcm_out_sideways_beyond_the_stance_sole_has_no_step() {
        let cfg = RecoveryConfig::default();
        let feet = side_by_side(0.0, Vector2::zeros());
        // Beyond the left sole's outer edge (0.07 + 0.04).
        assert!(choose_step(&cfg, &ctx(), &feet, &soles(), Vector2::new(0.02, 0.12)).is_none());
        assert!(choose_step(&cfg, &ctx(), &feet, &soles(), Vector2::new(0.02, -0.12)).is_none());
        // Inside it sideways, ahead: a step.
        assert!(choose_step(&cfg, &ctx(), &feet, &soles(), Vector2::new(0.13, 0.10)).is_some());
    }

    /// The choice is the robot's, not the world's: turned and moved, the feet and the DCM
    /// give the same step turned and moved.
    #[test]
    fn the_step_turns_and_moves_with_the_robot() {
        let cfg = RecoveryConfig::default();
        let xi = Vector2::new(0.13, 0.03);
        let base = choose_step(&cfg, &ctx(), &side_by_side(0.0, Vector2::zeros()), &soles(), xi).unwrap();
        for (yaw, at) in [(0.7, Vector2::new(1.0, -2.0)), (-2.5, Vector2::new(-0.3, 0.4))] {
            let robot = Pose2::new(at.x, at.y, yaw);
            let feet = side_by_side(yaw, at);
            let s = choose_step(&cfg, &ctx(), &feet, &soles(), robot.transform_point(xi)).unwrap();
            assert_eq!(s.swing, base.swing);
            let land = robot.compose(&base.landing);
            assert!(
                (s.landing.position() - land.position()).norm() < 1e-12,
                "{s:?} {land:?}"
            );
            assert!((s.landing.yaw - land.yaw).abs() < 1e-12);
            for (p, q) in [
                (s.plan.hold, base.plan.hold),
                (s.plan.stance, base.plan.stance),
                (s.plan.rest, base.plan.rest),
                (s.dcm_at_lift, base.dcm_at_lift),
            ] {
                assert!((p - robot.transform_point(q)).norm() < 1e-12, "{p:?} {q:?}");
            }
        }
    }
}
