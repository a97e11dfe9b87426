//! What the law's outputs put into a [`Telemetry`] message, and the log lines of the
//! contact plan.
//!
//! The supervisor stamps the message (sequence, timing, counters, state) and calls
//! [`fill_law`] for everything the law computed this tick; the packing is a plain function
//! of [`Outputs`], so the tests check it without shared memory. [`PlanLog`] turns the
//! contact plan's phase changes and events into one log line each. Neither allocates.

use core::fmt;

use tracing::{info, warn};
use wbc_control::capture::CaptureMargins;
use wbc_control::sequence::{
    EVENT_CAPTURE_RELEASED, EVENT_RECOVERY_STEP, EVENT_RELEASED, EVENT_STEP_ADJUSTED, EVENT_TOUCHDOWN,
    EVENT_TOUCHDOWN_EARLY, EVENT_TOUCHDOWN_LATE, EVENT_UNLOAD_TIMEOUT,
};
use wbc_control::walking::RecoveryStep;
use wbc_control::{ContactState, EstimatorFlags, Outputs, Phase};
use wbc_ipc::{
    Telemetry, CONTACT_LEFT, CONTACT_RIGHT, ESTIMATOR_ANCHOR_RIGHT, ESTIMATOR_CONTACT_LEFT,
    ESTIMATOR_CONTACT_RIGHT, ESTIMATOR_IMU_DROPPED, ESTIMATOR_IMU_USED, ESTIMATOR_NOT_FLAT_LEFT,
    ESTIMATOR_NOT_FLAT_RIGHT, ESTIMATOR_TILT_FROM_IMU, LAW_COP_SATURATED, LAW_FRICTION_ACTIVE,
    LAW_LOAD_ON_LEFT, LAW_LOAD_ON_RIGHT, LAW_MOMENTUM_INFEASIBLE, LAW_TORQUE_SATURATED,
    PLAN_EVENT_CAPTURE_RELEASED, PLAN_EVENT_RECOVERY_STEP, PLAN_EVENT_RELEASED, PLAN_EVENT_STEP_ADJUSTED,
    PLAN_EVENT_TOUCHDOWN, PLAN_EVENT_TOUCHDOWN_EARLY, PLAN_EVENT_TOUCHDOWN_LATE, PLAN_EVENT_UNLOAD_TIMEOUT,
    SWING_LEFT, SWING_RIGHT, TELEMETRY_FOOTSTEPS,
};

/// Fills the fields of `t` that come from the law: the CoM, momentum and wrenches, the CoP,
/// `law_flags`, the contact plan, the estimator's flags and pose, the soles, the residual.
/// The header, timing, counters, state and torques are the supervisor's.
pub fn fill_law(t: &mut Telemetry, o: &Outputs) {
    t.blend = o.blend;
    t.com.copy_from_slice(o.com.as_slice());
    t.com_ref.copy_from_slice(o.com_ref.as_slice());
    t.com_vel.copy_from_slice(o.com_velocity.as_slice());
    t.momentum.copy_from_slice(o.momentum.as_slice());
    t.momentum_rate_ref
        .copy_from_slice(o.momentum_rate_ref.as_slice());
    for foot in 0..2 {
        t.wrench_ref[6 * foot..6 * foot + 6].copy_from_slice(o.wrench_ref[foot].as_slice());
        t.wrench_meas[6 * foot..6 * foot + 6].copy_from_slice(o.wrench_meas[foot].as_slice());
        t.sole_position[3 * foot..3 * foot + 3].copy_from_slice(o.sole_positions[foot].as_slice());
    }
    t.cop = o.cop_meas;
    t.law_flags = law_flags(o);

    let c = &o.contact;
    t.contact_flags = contact_flags(c);
    t.phase = c.phase.code();
    t.step = c.step;
    t.plan_events = plan_events(c.events);
    t.normal_force_ceiling = c.ceiling;
    match c.swing {
        Some(_) => t
            .swing_position_ref
            .copy_from_slice(c.swing_ref.position.as_slice()),
        None => t.swing_position_ref = [0.0; 3],
    }
    t.estimator_flags = estimator_flags(&o.estimator);
    t._pad = 0;
    t.momentum_rate_residual
        .copy_from_slice(o.momentum_rate_residual.as_slice());
    t.base_position.copy_from_slice(o.base_position.as_slice());
    t.base_orientation_xyzw = o.base_orientation_xyzw;
    fill_walk(t, &o.walk);
    fill_capture(t, &o.capture);
}

/// The DCM, its reference, the reference's CMP and the footsteps still to land.
fn fill_walk(t: &mut Telemetry, w: &wbc_control::WalkOutputs) {
    t.dcm.copy_from_slice(w.dcm.as_slice());
    t.dcm_ref.copy_from_slice(w.dcm_ref.as_slice());
    t.cmp_ref.copy_from_slice(w.cmp_ref.as_slice());
    let n = w.upcoming_len.min(TELEMETRY_FOOTSTEPS);
    t.footsteps = [0.0; 3 * TELEMETRY_FOOTSTEPS];
    t.footstep_feet = 0;
    for (k, s) in w.upcoming[..n].iter().enumerate() {
        t.footsteps[3 * k..3 * k + 3].copy_from_slice(&[s.pose.x, s.pose.y, s.pose.yaw]);
        if s.foot == wbc_control::config::Support::Right {
            t.footstep_feet |= 1 << k;
        }
    }
    t.footstep_count = w.remaining as u32;
}

/// The DCM's margins in the support hull of both soles and in each sole.
fn fill_capture(t: &mut Telemetry, c: &wbc_control::capture::CaptureMargins) {
    t.capture_margin = [c.two_feet, c.left, c.right];
}

/// The `LAW_*` bits of [`Telemetry::law_flags`] for the law's outputs.
pub fn law_flags(o: &Outputs) -> u32 {
    let d = &o.distribution;
    let mut f = 0;
    if o.saturated {
        f |= LAW_TORQUE_SATURATED;
    }
    if d.cop_at_edge[0] || d.cop_at_edge[1] {
        f |= LAW_COP_SATURATED;
    }
    // A foot whose normal force is at its floor (or ceiling) leaves the rest to the other.
    if d.at_floor[1] || d.at_ceiling[1] {
        f |= LAW_LOAD_ON_LEFT;
    }
    if d.at_floor[0] || d.at_ceiling[0] {
        f |= LAW_LOAD_ON_RIGHT;
    }
    if d.friction_active[0] || d.friction_active[1] {
        f |= LAW_FRICTION_ACTIVE;
    }
    if d.infeasible {
        f |= LAW_MOMENTUM_INFEASIBLE;
    }
    f
}

/// The `CONTACT_*` and `SWING_*` bits of [`Telemetry::contact_flags`].
pub fn contact_flags(c: &ContactState) -> u32 {
    let mut f = 0;
    if c.in_contact[0] {
        f |= CONTACT_LEFT;
    }
    if c.in_contact[1] {
        f |= CONTACT_RIGHT;
    }
    match c.swing {
        Some(0) => f |= SWING_LEFT,
        Some(1) => f |= SWING_RIGHT,
        _ => {}
    }
    f
}

/// The plan's `EVENT_*` bits as the contract's `PLAN_EVENT_*` (the same values today, a
/// test says so; mapped one by one so that neither side can renumber silently).
pub fn plan_events(events: u32) -> u32 {
    let mut f = 0;
    for (law, wire) in [
        (EVENT_TOUCHDOWN, PLAN_EVENT_TOUCHDOWN),
        (EVENT_TOUCHDOWN_EARLY, PLAN_EVENT_TOUCHDOWN_EARLY),
        (EVENT_TOUCHDOWN_LATE, PLAN_EVENT_TOUCHDOWN_LATE),
        (EVENT_UNLOAD_TIMEOUT, PLAN_EVENT_UNLOAD_TIMEOUT),
        (EVENT_RELEASED, PLAN_EVENT_RELEASED),
        (EVENT_CAPTURE_RELEASED, PLAN_EVENT_CAPTURE_RELEASED),
        (EVENT_RECOVERY_STEP, PLAN_EVENT_RECOVERY_STEP),
        (EVENT_STEP_ADJUSTED, PLAN_EVENT_STEP_ADJUSTED),
    ] {
        if events & law != 0 {
            f |= wire;
        }
    }
    f
}

/// The `ESTIMATOR_*` bits of [`Telemetry::estimator_flags`].
pub fn estimator_flags(e: &EstimatorFlags) -> u32 {
    let bits = [
        (e.imu_used, ESTIMATOR_IMU_USED),
        (e.tilt_from_imu, ESTIMATOR_TILT_FROM_IMU),
        (e.anchor == 1, ESTIMATOR_ANCHOR_RIGHT),
        (e.in_contact[0], ESTIMATOR_CONTACT_LEFT),
        (e.in_contact[1], ESTIMATOR_CONTACT_RIGHT),
        (e.foot_not_flat[0], ESTIMATOR_NOT_FLAT_LEFT),
        (e.foot_not_flat[1], ESTIMATOR_NOT_FLAT_RIGHT),
        (e.imu_fault.is_some(), ESTIMATOR_IMU_DROPPED),
    ];
    bits.iter().filter(|(on, _)| *on).fold(0, |f, (_, b)| f | b)
}

const FOOT: [&str; 2] = ["left", "right"];

/// What changed in the contact plan since the previous tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PlanChange {
    /// The phase before and after, when it changed.
    pub phase: Option<(Phase, Phase)>,
    /// `EVENT_*` bits that appeared this tick.
    pub new_events: u32,
}

/// Remembers the plan's phase and events between ticks, to log each change once.
#[derive(Debug, Clone, Copy, Default)]
pub struct PlanLog {
    last: Option<(Phase, u32)>,
}

impl PlanLog {
    /// Forgets the last state (a new law starts in double support without a log line).
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// Compares this tick's plan with the last one seen.
    pub fn observe(&mut self, c: &ContactState) -> PlanChange {
        let change = match self.last {
            None => PlanChange {
                phase: None,
                new_events: c.events,
            },
            Some((phase, events)) => PlanChange {
                phase: (phase != c.phase).then_some((phase, c.phase)),
                new_events: c.events & !events,
            },
        };
        self.last = Some((c.phase, c.events));
        change
    }

    /// [`PlanLog::observe`], and one log line per phase change and per event. The lines
    /// go through `tracing` as the supervisor's state changes do; formatting them builds
    /// no string. `recovery`: the push-recovery step chosen this tick, if any; `followed`:
    /// how far the footsteps after a moved landing moved with it at this tick's touch-down.
    pub fn log(
        &mut self,
        c: &ContactState,
        capture: &CaptureMargins,
        recovery: Option<&RecoveryStep>,
        followed: Option<[f64; 2]>,
    ) {
        let change = self.observe(c);
        if let Some((from, to)) = change.phase {
            info!("phase: {} → {} ({})", from.name(), to.name(), StepText(c));
        }
        let swing = c.swing.map_or("swing", |s| FOOT[s.min(1)]);
        let e = change.new_events;
        if e & EVENT_TOUCHDOWN != 0 {
            let how = if c.events & EVENT_TOUCHDOWN_EARLY != 0 {
                " early, before the planned lowering ended"
            } else if c.events & EVENT_TOUCHDOWN_LATE != 0 {
                " late, after searching for the ground"
            } else {
                ""
            };
            info!(
                "plan: the {swing} foot touched down{how}, confirmed by its force ({})",
                StepText(c)
            );
        } else if e & EVENT_TOUCHDOWN_EARLY != 0 {
            // Early is only ever set with the touch-down; kept for a plan that changes.
            info!("plan: the {swing} foot touched down early ({})", StepText(c));
        }
        if e & EVENT_TOUCHDOWN_LATE != 0 && e & EVENT_TOUCHDOWN == 0 {
            warn!(
                "plan: the {swing} foot has not touched down when the planned lowering ended; \
                 it keeps descending to find the ground ({})",
                StepText(c)
            );
        }
        if e & EVENT_CAPTURE_RELEASED != 0 {
            warn!(
                "plan: the capture point is inside the other sole, within capture_release_margin \
                 of the two feet's support edge (two feet {:.1} mm, left {:.1} mm, right {:.1} mm); \
                 the {swing} foot is released from the contact set and held lifted until the \
                 capture point is back ({})",
                1e3 * capture.two_feet,
                1e3 * capture.left,
                1e3 * capture.right,
                StepText(c)
            );
        } else if e & EVENT_RELEASED != 0 {
            warn!(
                "plan: the {swing} foot unloaded below release_force while standing on two feet; \
                 released from the contact set and lowered back ({})",
                StepText(c)
            );
        }
        if let (true, Some(r)) = (e & EVENT_RECOVERY_STEP != 0, recovery) {
            warn!(
                "plan: the capture point is {:.1} mm outside the two feet's support; a recovery step: \
                 the {} foot to ({:.3}, {:.3}) m{}, the capture point predicted at ({:.3}, {:.3}) m at its \
                 lift-off and at rest at ({:.3}, {:.3}) m",
                -1e3 * capture.two_feet,
                FOOT[r.swing.index()],
                r.landing.x,
                r.landing.y,
                if r.clipped {
                    " (clipped to the leg's reach: one step falls short)"
                } else {
                    ""
                },
                r.dcm_at_lift.x,
                r.dcm_at_lift.y,
                r.plan.rest.x,
                r.plan.rest.y,
            );
        }
        if e & EVENT_STEP_ADJUSTED != 0 {
            warn!(
                "plan: the capture point has left its reference by more than the stance sole can \
                 absorb (a push); the {swing} foot's landing moves with it ({})",
                StepText(c)
            );
        }
        if let Some(d) = followed_now(e, followed) {
            warn!(
                "plan: the moved landing is down; the footsteps after it move with it by \
                 ({:+.1}, {:+.1}) mm, so that the walk goes on from where the push put the \
                 capture point (the next one within the walk's widths of the landed foot; {})",
                1e3 * d[0],
                1e3 * d[1],
                StepText(c)
            );
        }
        if e & EVENT_UNLOAD_TIMEOUT != 0 {
            warn!(
                "plan: the {swing} foot did not unload in time; the step is abandoned, the foot \
                 reloaded ({})",
                StepText(c)
            );
        }
    }
}

/// The footsteps' move to log: only with the touch-down that made it (`new_events`, the
/// bits new since the last observation). The outputs it comes from are published again on
/// a wake without a new state, and the line must not be.
fn followed_now(new_events: u32, followed: Option<[f64; 2]>) -> Option<[f64; 2]> {
    followed.filter(|_| new_events & EVENT_TOUCHDOWN != 0)
}

/// `step 1, stance left`, or `step 0` before the first step.
struct StepText<'a>(&'a ContactState);

impl fmt::Display for StepText<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "step {}", self.0.step)?;
        if let Some(s) = self.0.swing {
            write!(f, ", stance {}", FOOT[1 - s.min(1)])?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Vector3, Vector6};
    use wbc_control::DistributionStatus;

    use super::*;

    /// Outputs whose every vector holds distinct numbers, so a field copied from the wrong
    /// source or to the wrong place shows.
    fn outputs() -> Outputs {
        let v3 = |a: f64| Vector3::new(a, a + 0.1, a + 0.2);
        let v6 = |a: f64| Vector6::from_fn(|i, _| a + i as f64);
        Outputs {
            tau: vec![0.0; 3],
            tau_law: vec![0.0; 3],
            com: v3(1.0),
            com_velocity: v3(2.0),
            com_ref: v3(3.0),
            momentum: v6(10.0),
            momentum_rate_ref: v6(20.0),
            wrench_ref: [v6(30.0), v6(40.0)],
            wrench_meas: [v6(50.0), v6(60.0)],
            cop_ref: [0.0; 4],
            cop_meas: [0.01, 0.02, 0.03, 0.04],
            base_position: v3(4.0),
            base_orientation_xyzw: [0.1, 0.2, 0.3, 0.9],
            estimator: EstimatorFlags {
                imu_used: true,
                tilt_from_imu: false,
                anchor: 0,
                in_contact: [true, false],
                foot_not_flat: [false, true],
                imu_fault: None,
            },
            blend: 0.5,
            saturated: false,
            momentum_rate_residual: v6(70.0),
            distribution: DistributionStatus::default(),
            contact: ContactState {
                phase: Phase::SingleSupport,
                step: 2,
                in_contact: [true, false],
                swing: Some(1),
                swing_ref: wbc_control::sequence::SwingReference {
                    position: v3(5.0),
                    ..Default::default()
                },
                ceiling: [900.0, 0.0],
                com_offset: [Vector3::zeros(); 3],
                events: EVENT_TOUCHDOWN_LATE,
            },
            sole_positions: [v3(6.0), v3(7.0)],
            swing_acceleration: nalgebra::Vector6::zeros(),
            walk: wbc_control::WalkOutputs {
                dcm: nalgebra::Vector2::new(8.0, 8.1),
                dcm_ref: nalgebra::Vector2::new(8.2, 8.3),
                cmp_ref: nalgebra::Vector2::new(8.4, 8.5),
                upcoming: [0, 1, 2, 3].map(|k| wbc_control::walking::Footstep {
                    foot: if k % 2 == 0 {
                        wbc_control::config::Support::Right
                    } else {
                        wbc_control::config::Support::Left
                    },
                    pose: wbc_control::walking::Pose2::new(9.0 + k as f64, 9.1 + k as f64, 0.1 * k as f64),
                }),
                upcoming_len: 3,
                remaining: 7,
                command: None,
                recovery: None,
                followed: None,
            },
            capture: wbc_control::capture::CaptureMargins {
                two_feet: 0.05,
                left: -0.04,
                right: -0.03,
            },
            time: 1.0,
        }
    }

    #[test]
    fn every_law_field_lands_in_its_place() {
        let o = outputs();
        let mut t = Telemetry {
            _pad: 7,
            ..Telemetry::zeroed()
        };
        fill_law(&mut t, &o);
        assert_eq!(t.blend, 0.5);
        assert_eq!(t.com, [1.0, 1.1, 1.2]);
        assert_eq!(t.com_vel, [2.0, 2.1, 2.2]);
        assert_eq!(t.com_ref, [3.0, 3.1, 3.2]);
        assert_eq!(t.momentum, [10.0, 11.0, 12.0, 13.0, 14.0, 15.0]);
        assert_eq!(t.momentum_rate_ref[5], 25.0);
        assert_eq!(t.wrench_ref[0], 30.0);
        assert_eq!(t.wrench_ref[6], 40.0);
        assert_eq!(t.wrench_meas[11], 65.0);
        assert_eq!(t.cop, [0.01, 0.02, 0.03, 0.04]);
        // Left on the ground, right the swing foot out of the contact set: 1 | 8.
        assert_eq!(t.contact_flags, 9);
        assert_eq!(t.phase, 4);
        assert_eq!(t.step, 2);
        assert_eq!(t.plan_events, 4);
        // IMU used (1), left in contact (8), right not flat (64).
        assert_eq!(t.estimator_flags, 1 + 8 + 64);
        assert_eq!(t._pad, 0);
        assert_eq!(t.normal_force_ceiling, [900.0, 0.0]);
        assert_eq!(t.swing_position_ref, [5.0, 5.1, 5.2]);
        assert_eq!(t.sole_position, [6.0, 6.1, 6.2, 7.0, 7.1, 7.2]);
        assert_eq!(
            (t.dcm, t.dcm_ref, t.cmp_ref),
            ([8.0, 8.1], [8.2, 8.3], [8.4, 8.5])
        );
        // Seven still to land, of which three are given (the fourth entry zeroed); right,
        // left, right: bits 0, 2.
        assert_eq!(t.footstep_count, 7);
        assert_eq!(t.footstep_feet, 0b101);
        assert_eq!(
            &t.footsteps[..9],
            &[9.0, 9.1, 0.0, 10.0, 10.1, 0.1, 11.0, 11.1, 0.2]
        );
        assert_eq!(&t.footsteps[9..], &[0.0; 3]);
        assert_eq!(t.capture_margin, [0.05, -0.04, -0.03]);
        assert_eq!(t.momentum_rate_residual, [70.0, 71.0, 72.0, 73.0, 74.0, 75.0]);
        assert_eq!(t.base_position, [4.0, 4.1, 4.2]);
        assert_eq!(t.base_orientation_xyzw, [0.1, 0.2, 0.3, 0.9]);
        assert_eq!(t.law_flags, 0);
    }

    #[test]
    fn no_swing_foot_zeroes_the_swing_reference() {
        let mut o = outputs();
        o.contact.swing = None;
        o.contact.in_contact = [true, true];
        o.estimator.anchor = 1;
        o.estimator.tilt_from_imu = true;
        let mut t = Telemetry {
            swing_position_ref: [9.0; 3],
            ..Telemetry::zeroed()
        };
        fill_law(&mut t, &o);
        assert_eq!(t.swing_position_ref, [0.0; 3]);
        assert_eq!(t.contact_flags, 3);
        assert_eq!(t.estimator_flags, 1 + 2 + 4 + 8 + 64);
        // A dropped IMU: its bit.
        o.estimator.imu_fault = Some(wbc_control::estimator::ImuFault::Gyro(1e300));
        fill_law(&mut t, &o);
        assert_eq!(t.estimator_flags, 1 + 2 + 4 + 8 + 64 + 128);
    }

    #[test]
    fn law_flags_name_the_foot_that_carries_the_load() {
        let mut o = outputs();
        o.saturated = true;
        o.distribution.at_ceiling = [false, true];
        o.distribution.cop_at_edge = [true, false];
        o.distribution.infeasible = true;
        assert_eq!(law_flags(&o), 1 + 2 + 4 + 32);
        o.saturated = false;
        o.distribution = DistributionStatus {
            at_floor: [true, false],
            friction_active: [false, true],
            ..DistributionStatus::default()
        };
        assert_eq!(law_flags(&o), 8 + 16);
    }

    #[test]
    fn the_laws_phases_are_the_contracts() {
        assert_eq!(Phase::ALL.len(), wbc_ipc::PHASE_NAMES.len());
        for (k, p) in Phase::ALL.iter().enumerate() {
            assert_eq!(p.code() as usize, k, "{p:?}");
            assert_eq!(wbc_ipc::phase_name(p.code()), Some(p.name()), "{p:?}");
            assert_eq!(wbc_ipc::phase_is_swinging(p.code()), p.swinging(), "{p:?}");
        }
    }

    #[test]
    fn the_laws_events_are_the_contracts() {
        assert_eq!(EVENT_TOUCHDOWN, PLAN_EVENT_TOUCHDOWN);
        assert_eq!(EVENT_TOUCHDOWN_EARLY, PLAN_EVENT_TOUCHDOWN_EARLY);
        assert_eq!(EVENT_TOUCHDOWN_LATE, PLAN_EVENT_TOUCHDOWN_LATE);
        assert_eq!(EVENT_UNLOAD_TIMEOUT, PLAN_EVENT_UNLOAD_TIMEOUT);
        assert_eq!(EVENT_RELEASED, PLAN_EVENT_RELEASED);
        assert_eq!(EVENT_CAPTURE_RELEASED, PLAN_EVENT_CAPTURE_RELEASED);
        assert_eq!(EVENT_RECOVERY_STEP, PLAN_EVENT_RECOVERY_STEP);
        assert_eq!(EVENT_STEP_ADJUSTED, PLAN_EVENT_STEP_ADJUSTED);
        assert_eq!(plan_events(EVENT_TOUCHDOWN | EVENT_UNLOAD_TIMEOUT), 9);
    }

    #[test]
    fn the_plan_log_sees_each_change_once() {
        let mut log = PlanLog::default();
        let mut c = ContactState {
            in_contact: [true; 2],
            ..ContactState::default()
        };
        // The first tick: nothing to compare with.
        assert_eq!(log.observe(&c), PlanChange::default());
        assert_eq!(log.observe(&c), PlanChange::default());
        c.phase = Phase::Lower;
        c.swing = Some(0);
        assert_eq!(log.observe(&c).phase, Some((Phase::DoubleSupport, Phase::Lower)));
        c.events = EVENT_TOUCHDOWN_LATE;
        let ch = log.observe(&c);
        assert_eq!((ch.phase, ch.new_events), (None, EVENT_TOUCHDOWN_LATE));
        // Late stays set; the touch-down is new, and so is the phase.
        c.events = EVENT_TOUCHDOWN_LATE | EVENT_TOUCHDOWN;
        c.phase = Phase::Reload;
        let ch = log.observe(&c);
        assert_eq!(ch.phase, Some((Phase::Lower, Phase::Reload)));
        assert_eq!(ch.new_events, EVENT_TOUCHDOWN);
        c.events = EVENT_TOUCHDOWN_LATE;
        assert_eq!(log.observe(&c), PlanChange::default());
        log.reset();
        assert_eq!(log.observe(&c).phase, None);
    }

    /// The footsteps' move is logged with its touch-down, once: the same outputs observed
    /// again (a wake without a new state) log nothing.
    #[test]
    fn the_footsteps_move_is_logged_once_with_its_touch_down() {
        let mut log = PlanLog::default();
        let mut c = ContactState {
            in_contact: [true; 2],
            ..ContactState::default()
        };
        log.observe(&c);
        c.events = EVENT_TOUCHDOWN;
        let d = Some([0.0, 0.013]);
        assert_eq!(followed_now(log.observe(&c).new_events, d), d);
        assert_eq!(followed_now(log.observe(&c).new_events, d), None);
        // Nothing moved: nothing to log, touch-down or not.
        c.events = 0;
        log.observe(&c);
        c.events = EVENT_TOUCHDOWN;
        assert_eq!(followed_now(log.observe(&c).new_events, None), None);
    }

    #[test]
    fn the_step_text_names_the_stance_foot() {
        let mut c = ContactState::default();
        assert_eq!(StepText(&c).to_string(), "step 0");
        c.step = 1;
        c.swing = Some(1);
        assert_eq!(StepText(&c).to_string(), "step 1, stance left");
        c.swing = Some(0);
        assert_eq!(StepText(&c).to_string(), "step 1, stance right");
    }
}
