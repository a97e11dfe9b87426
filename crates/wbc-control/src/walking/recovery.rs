//! Push recovery by a step: when a push has carried the DCM (capture point) out of the
//! two feet's support, no contact wrench can hold it and the robot must change its
//! support. This is the step's choice: which foot, where it lands and when (capture-point
//! step adjustment, as in Englsberger et al.'s and Khadiv et al.'s DCM step timing and
//! location adaptation, here with the timing fixed and the location chosen).
//!
//! With the CoM at constant height the DCM obeys `ξ̇ = ω (ξ − r)`: held at one CMP `r`
//! for `T`, it goes to `r + e^{ωT} (ξ − r)`. The step is predicted with the CMP where the
//! feet can best slow the DCM, `cmp_margin` inside the stance sole's edge nearest it:
//!
//! 1. the transfer (`transfer_s`, both feet down, the swing foot unloading): the DCM goes
//!    from `ξ₀` to `ξ_lift`;
//! 2. the single support (`single_support_s`, on the stance foot): on to the switch
//!    `switch_s` after the touch-down, `ξ_F = r₀ + e^{ω (T_ss + T_switch)} (ξ_lift − r₀)`;
//! 3. there the DCM comes to rest: `ξ_F` is the final CMP of the plan, a fraction
//!    `rest_fraction` of the way from the stance sole's centre to the landing sole's.
//!
//! So the landing sole's centre is `(ξ_F − (1 − β) c_stance) / β` along the stance
//! sole's axis, and `width` beside it across (the feet never cross); both clipped to the
//! leg's reach (`forward`, `backward`). The stance foot is the one nearer the DCM (it
//! carries the weight already; the other unloads in the transfer). A DCM outside the
//! soles sideways, beyond the stance foot's outer edge, is not caught by this step (only
//! the loaded foot could step out, and it cannot unload in time): no step is chosen, and
//! the standing plan keeps the robot on the foot that can hold it, if any.
//!
//! [`choose_step`] is a few flops and allocates nothing.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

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
        }
    }
}

/// A recovery step as chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecoveryStep {
    /// The foot that steps.
    pub swing: Support,
    /// Where its sole lands (world, horizontal).
    pub landing: Pose2,
    /// The CMPs of the plan, world: the stance foot's during the single support, then the
    /// final one, where the DCM comes to rest.
    pub cmps: [Vector2<f64>; 2],
    /// The DCM's rate at the decision as predicted (the CMP of the transfer), m/s.
    pub dcm_rate: Vector2<f64>,
    /// The DCM predicted at the lift-off, world, m.
    pub dcm_at_lift: Vector2<f64>,
    /// The landing was clipped to the leg's reach: one step does not bring the DCM to
    /// rest where it was chosen to.
    pub clipped: bool,
}

/// The recovery step for the DCM at `dcm` with the soles at `feet` (their support
/// rectangles `soles`, left and right), `omega` the DCM's `√(g/z)`; `None` when the DCM
/// is outside sideways (see the module's text).
pub fn choose_step(
    cfg: &RecoveryConfig,
    omega: f64,
    feet: &[Pose2; 2],
    soles: &[SupportRectangle; 2],
    dcm: Vector2<f64>,
) -> Option<RecoveryStep> {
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
    let clamp_x = |x: f64| x.clamp(rect.x[0] + m, (rect.x[1] - m).max(rect.x[0] + m));
    let c_stance = rect.center().xy();
    let c_swing_offset = soles[swing].center().xy();
    // 1. The transfer, sagittal: the CMP at the edge nearest the DCM.
    let e_t = (omega * cfg.transfer).exp();
    let rt_x = clamp_x(xi.x);
    let lift_x = rt_x + (xi.x - rt_x) * e_t;
    // 2. The single support on the stance sole's CMP nearest the DCM then.
    let e_s = (omega * (cfg.single_support + cfg.switch)).exp();
    let r0 = Vector2::new(clamp_x(lift_x), c_stance.y);
    let rest_x = r0.x + (lift_x - r0.x) * e_s;
    // 3. The landing: the rest point a fraction β of the way between the soles' centres.
    let beta = cfg.rest_fraction;
    let want_x = (rest_x - (1.0 - beta) * c_stance.x) / beta - c_swing_offset.x;
    let land_x = want_x.clamp(-cfg.backward, cfg.forward);
    let land = Vector2::new(land_x, -outward * cfg.width);
    let c_land = land + c_swing_offset;
    let rest = c_stance * (1.0 - beta) + c_land * beta;
    // Across, the transfer's CMP is the one that brings the DCM to where the plan has it
    // at the lift-off (`ξ_lift = r₀ + (ξ_F − r₀) e^{−ω (T_ss + T_switch)}`), within the
    // two soles as they stand.
    let lift_y = r0.y + (rest.y - r0.y) / e_s;
    let rt_y = (lift_y - xi.y * e_t) / (1.0 - e_t);
    let now = st.between(&feet[swing]).y;
    let (lo, hi) = if stance == 0 {
        (now + soles[swing].y[0] + m, rect.y[1] - m)
    } else {
        (rect.y[0] + m, now + soles[swing].y[1] - m)
    };
    let rt = Vector2::new(rt_x, rt_y.clamp(lo.min(hi), hi.max(lo)));
    let world = |p: Vector2<f64>| st.transform_point(p);
    Some(RecoveryStep {
        swing: stance_foot.other(),
        landing: st.compose(&Pose2::new(land.x, land.y, 0.0)),
        cmps: [world(r0), world(rest)],
        dcm_rate: st.rotate((xi - rt) * omega),
        dcm_at_lift: world(Vector2::new(lift_x, lift_y)),
        clipped: land_x != want_x,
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

    /// `ξ̇ = ω (ξ − r)` with `r` fixed, integrated by small Euler steps (not the closed
    /// form the planner uses).
    fn drift(xi: Vector2<f64>, r: Vector2<f64>, t: f64) -> Vector2<f64> {
        let n = 200_000;
        let h = t / n as f64;
        let mut x = xi;
        for _ in 0..n {
            x += (x - r) * (OMEGA * h);
        }
        x
    }

    #[test]
    fn a_dcm_ahead_is_caught_by_the_far_foot_landing_where_the_dcm_comes_to_rest() {
        let cfg = RecoveryConfig::default();
        let feet = side_by_side(0.0, Vector2::zeros());
        // Ahead, 5 mm beyond the toes, nearer the left sole.
        let xi = Vector2::new(0.105, 0.02);
        let s = choose_step(&cfg, OMEGA, &feet, &soles(), xi).unwrap();
        assert_eq!(s.swing, Support::Right, "the foot farther from the DCM steps");
        assert!(!s.clipped, "{s:?}");
        // Beside the stance foot at the recovery width, ahead, turned as it.
        assert!((s.landing.y - (0.07 - cfg.width)).abs() < 1e-12, "{s:?}");
        assert!(s.landing.x > 0.1 && s.landing.x <= cfg.forward, "{s:?}");
        assert_eq!(s.landing.yaw, 0.0);
        // The transfer's CMP is where the rate says; held there, the DCM reaches the
        // predicted lift-off point in transfer_s; then held on the stance CMP, it
        // reaches the rest point at the switch.
        let rt = xi - s.dcm_rate / OMEGA;
        let lift = drift(xi, rt, cfg.transfer);
        assert!(
            (lift - s.dcm_at_lift).norm() < 1e-4,
            "{lift:?} {:?}",
            s.dcm_at_lift
        );
        let rest = drift(lift, s.cmps[0], cfg.single_support + cfg.switch);
        assert!((rest - s.cmps[1]).norm() < 1e-4, "{rest:?} {:?}", s.cmps);
        // The transfer's and the stance CMPs are inside their soles by the margin: the
        // toe of the left sole, and between the feet across.
        assert!((rt.x - (0.10 - cfg.cmp_margin)).abs() < 1e-12, "{rt:?}");
        assert!(rt.y > -0.07 - 0.04 && rt.y < 0.07 + 0.04, "{rt:?}");
        assert!(
            (s.cmps[0].x - (0.10 - cfg.cmp_margin)).abs() < 1e-12,
            "{:?}",
            s.cmps
        );
        // The rest point is rest_fraction of the way between the soles' centres.
        let c_stance = Vector2::new(0.025, 0.07 + 0.005);
        let c_land = Vector2::new(s.landing.x + 0.025, s.landing.y - 0.005);
        let want = c_stance + (c_land - c_stance) * cfg.rest_fraction;
        assert!((s.cmps[1] - want).norm() < 1e-12, "{:?} {want:?}", s.cmps[1]);
    }

    #[test]
    fn a_dcm_behind_steps_back_and_one_out_of_reach_is_clipped() {
        let cfg = RecoveryConfig::default();
        let feet = side_by_side(0.0, Vector2::zeros());
        let s = choose_step(&cfg, OMEGA, &feet, &soles(), Vector2::new(-0.06, -0.01)).unwrap();
        assert_eq!(s.swing, Support::Left);
        assert!(s.landing.x < -0.05 && s.landing.x >= -cfg.backward, "{s:?}");
        assert!((s.landing.y - (-0.07 + cfg.width)).abs() < 1e-12, "{s:?}");
        // Far ahead: the leg's reach, and said.
        let far = choose_step(&cfg, OMEGA, &feet, &soles(), Vector2::new(0.4, 0.0)).unwrap();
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
        assert!(choose_step(&cfg, OMEGA, &feet, &soles(), Vector2::new(0.02, 0.12)).is_none());
        assert!(choose_step(&cfg, OMEGA, &feet, &soles(), Vector2::new(0.02, -0.12)).is_none());
        // Inside it sideways, ahead: a step.
        assert!(choose_step(&cfg, OMEGA, &feet, &soles(), Vector2::new(0.13, 0.10)).is_some());
    }

    /// The choice is the robot's, not the world's: turned and moved, the feet and the DCM
    /// give the same step turned and moved.
    #[test]
    fn the_step_turns_and_moves_with_the_robot() {
        let cfg = RecoveryConfig::default();
        let xi = Vector2::new(0.13, 0.03);
        let base = choose_step(&cfg, OMEGA, &side_by_side(0.0, Vector2::zeros()), &soles(), xi).unwrap();
        for (yaw, at) in [(0.7, Vector2::new(1.0, -2.0)), (-2.5, Vector2::new(-0.3, 0.4))] {
            let robot = Pose2::new(at.x, at.y, yaw);
            let feet = side_by_side(yaw, at);
            let s = choose_step(&cfg, OMEGA, &feet, &soles(), robot.transform_point(xi)).unwrap();
            assert_eq!(s.swing, base.swing);
            let land = robot.compose(&base.landing);
            assert!(
                (s.landing.position() - land.position()).norm() < 1e-12,
                "{s:?} {land:?}"
            );
            assert!((s.landing.yaw - land.yaw).abs() < 1e-12);
            for k in 0..2 {
                assert!((s.cmps[k] - robot.transform_point(base.cmps[k])).norm() < 1e-12);
            }
            let rate = robot.rotate(base.dcm_rate);
            assert!((s.dcm_rate - rate).norm() < 1e-12);
        }
    }
}
