//! What the controller publishes: the torque command and its telemetry (with the flag
//! bits and phase codes of the telemetry's fields).

use super::*;

/// Joint torques computed by the controller, on `{controller}/torques:o` (single publisher).
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Pod, Zeroable)]
#[type_name("wbc.TorqueCommand.v2")]
pub struct TorqueCommand {
    /// Controller's own sequence number and publish stamp.
    pub header: Header,
    /// `header.seq` of the [`JointState`] this command was computed from.
    pub state_seq: u64,
    /// `header.stamp_ns` of that state, for end-to-end latency.
    pub state_stamp_ns: u64,
    /// Number of valid entries in `tau`.
    pub n: u32,
    /// Bit flags: [`TORQUE_VALID`] set when `tau` is to be applied. In lockstep the
    /// controller answers every state, also when it commands no torque (flags = 0): such a
    /// message lets the plant step but does not feed its watchdog.
    pub flags: u32,
    /// [`names_checksum`] of the joint order used (must be the plant's).
    pub names_checksum: u64,
    /// Joint torques, N·m, in the order the plant advertises.
    pub tau: [f64; MAX_JOINTS],
}

/// [`TorqueCommand::flags`] bit: the torques are to be applied.
pub const TORQUE_VALID: u32 = 1;

impl_message!(TorqueCommand, type_names::TORQUE_COMMAND);

/// One controller tick's timing and internals, on `{controller}/telemetry:o`.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Pod, Zeroable)]
#[type_name("wbc.Telemetry.v5")]
pub struct Telemetry {
    /// Controller tick sequence and publish stamp.
    pub header: Header,
    /// `header.seq` of the state used this tick.
    pub state_seq: u64,
    /// `header.stamp_ns` of that state.
    pub state_stamp_ns: u64,
    /// `header.sim_time_ns` of that state.
    pub state_sim_time_ns: u64,
    /// Monotonic ns when the tick woke up.
    pub wake_ns: u64,
    /// Monotonic ns when the computation started (inputs read).
    pub compute_start_ns: u64,
    /// Monotonic ns when the computation ended.
    pub compute_end_ns: u64,
    /// Monotonic ns when the torque command was published.
    pub torque_publish_ns: u64,
    /// Measured wake-to-wake period, ns.
    pub period_ns: u64,
    /// Ticks that overran their deadline since start.
    pub deadline_misses: u64,
    /// Inputs rejected by validation since start.
    pub rejected_inputs: u64,
    /// Ticks without a fresh state since start.
    pub stale_ticks: u64,
    /// Ticks since start.
    pub ticks: u64,
    /// [`ControllerState`] as `u32`.
    pub controller_state: u32,
    /// Why the controller is safe: a [`crate::SafeReason`] code, 0 while it is not.
    pub fault: u32,
    /// Blend factor from position to torque control, 0..1.
    pub blend: f64,
    /// Centre of mass, world, m.
    pub com: [f64; 3],
    /// CoM reference, world, m.
    pub com_ref: [f64; 3],
    /// CoM velocity, world, m/s.
    pub com_vel: [f64; 3],
    /// Centroidal momentum H about the CoM, linear (N·s) first then angular (N·m·s).
    pub momentum: [f64; 6],
    /// Momentum rate reference Ḣ*, same layout.
    pub momentum_rate_ref: [f64; 6],
    /// Desired contact wrenches f*: left then right, force then torque, at the sole origin,
    /// world axes.
    pub wrench_ref: [f64; 12],
    /// Measured contact wrenches from the F/T sensors, same layout.
    pub wrench_meas: [f64; 12],
    /// Centre of pressure x, y of the left then right foot, in its sole frame, m.
    pub cop: [f64; 4],
    /// Number of valid entries in `tau`.
    pub n: u32,
    /// Where the law saturated this tick: `LAW_*` bits.
    pub law_flags: u32,
    /// Torques sent this tick, N·m.
    pub tau: [f64; MAX_JOINTS],
    // v3: the contact plan and the estimator. Appended, so that every v2 field keeps its
    // offset.
    /// The law's contact set and the step's swing foot: `CONTACT_*` and `SWING_*` bits.
    pub contact_flags: u32,
    /// The contact plan's phase: a [`PHASE_NAMES`] index (`PHASE_*`).
    pub phase: u32,
    /// The plan's step under way, from 1; 0 before the first.
    pub step: u32,
    /// The plan's `PLAN_EVENT_*` bits: this tick's touch-down, and what went unplanned in
    /// the step under way.
    pub plan_events: u32,
    /// What the base estimator used and saw: `ESTIMATOR_*` bits.
    pub estimator_flags: u32,
    /// Explicit padding, always 0.
    pub _pad: u32,
    /// Upper bound of each foot's normal force in the distribution, left then right, N.
    pub normal_force_ceiling: [f64; 2],
    /// Position reference of the swing foot's sole origin, world, m (0 when no foot is the
    /// step's swing foot).
    pub swing_position_ref: [f64; 3],
    /// Sole origins estimated by the controller, left x y z then right x y z, world, m.
    pub sole_position: [f64; 6],
    /// `Ḣ − Ḣ*` the distribution leaves (0 but rounding while `Ḣ*` is feasible): N then
    /// N·m, world axes.
    pub momentum_rate_residual: [f64; 6],
    /// Estimated base (root link) origin, world, m.
    pub base_position: [f64; 3],
    /// Estimated base orientation quaternion x, y, z, w (world from base).
    pub base_orientation_xyzw: [f64; 4],
    /// m, the DCM (capture point) `ξ = x + ẋ/ω` of the estimated CoM, x y, world.
    pub dcm: [f64; 2],
    /// m, the DCM of the CoM reference (while walking: the walk's DCM plan), x y, world.
    pub dcm_ref: [f64; 2],
    /// m, the CMP the CoM reference implies, `x − ẍ/ω²`, x y, world.
    pub cmp_ref: [f64; 2],
    /// The footsteps still to land, the swinging (or next) one first: x, y (m), yaw (rad)
    /// of each sole, world; the first `min(footstep_count, TELEMETRY_FOOTSTEPS)` valid,
    /// the rest 0.
    pub footsteps: [f64; 3 * TELEMETRY_FOOTSTEPS],
    /// How many footsteps are still to land (of which `footsteps` holds the first four).
    pub footstep_count: u32,
    /// Bit k set: footstep k is the right foot's (clear: the left's).
    pub footstep_feet: u32,
    /// m, how far the DCM (`dcm`) is inside the support hull of both soles, inside the
    /// left sole's support rectangle and inside the right's (the distribution's
    /// rectangles, wherever each foot is), positive inside: what the contact wrenches could
    /// still hold it with on each support.
    pub capture_margin: [f64; 3],
}

/// Footsteps [`Telemetry`] carries ahead.
pub const TELEMETRY_FOOTSTEPS: usize = 4;

/// `Telemetry::contact_flags`: the left foot is in the law's contact set.
pub const CONTACT_LEFT: u32 = 1;
/// `Telemetry::contact_flags`: the right foot is in the law's contact set.
pub const CONTACT_RIGHT: u32 = 2;
/// `Telemetry::contact_flags`: the left foot is the step's swing foot (from `shift_com` to
/// `shift_back`; in the air when it is also out of the contact set).
pub const SWING_LEFT: u32 = 4;
/// `Telemetry::contact_flags`: the right foot is the step's swing foot.
pub const SWING_RIGHT: u32 = 8;

/// `Telemetry::estimator_flags`: an IMU sample was used this tick.
pub const ESTIMATOR_IMU_USED: u32 = 1;
/// `Telemetry::estimator_flags`: the tilt came from the IMU (the anchor foot's CoP on an
/// edge), not from the anchor foot's kinematics.
pub const ESTIMATOR_TILT_FROM_IMU: u32 = 2;
/// `Telemetry::estimator_flags`: the odometry is anchored to the right foot (clear: left).
pub const ESTIMATOR_ANCHOR_RIGHT: u32 = 4;
/// `Telemetry::estimator_flags`: the left foot's measured normal force says contact.
pub const ESTIMATOR_CONTACT_LEFT: u32 = 8;
/// `Telemetry::estimator_flags`: the right foot's measured normal force says contact.
pub const ESTIMATOR_CONTACT_RIGHT: u32 = 16;
/// `Telemetry::estimator_flags`: the left foot is in contact but not flat (tilted, or its
/// CoP on an edge).
pub const ESTIMATOR_NOT_FLAT_LEFT: u32 = 32;
/// `Telemetry::estimator_flags`: the right foot is in contact but not flat.
pub const ESTIMATOR_NOT_FLAT_RIGHT: u32 = 64;
/// `Telemetry::estimator_flags`: the IMU was dropped for the run (a sample beyond its
/// physical range): the estimate runs on the legs alone.
pub const ESTIMATOR_IMU_DROPPED: u32 = 128;

/// `Telemetry::plan_events`: the swing foot touched down this tick (confirmed by force).
pub const PLAN_EVENT_TOUCHDOWN: u32 = 1;
/// `Telemetry::plan_events`: the step's touch-down came before the planned lowering ended.
pub const PLAN_EVENT_TOUCHDOWN_EARLY: u32 = 2;
/// `Telemetry::plan_events`: the step's planned lowering ended without a touch-down (the
/// foot searched for the ground).
pub const PLAN_EVENT_TOUCHDOWN_LATE: u32 = 4;
/// `Telemetry::plan_events`: the step was abandoned, its swing foot did not unload in time.
pub const PLAN_EVENT_UNLOAD_TIMEOUT: u32 = 8;
/// `Telemetry::plan_events`: a foot left the contact set unplanned (its measured force
/// fell below `release_force` on two feet); the swing task lowers it back.
pub const PLAN_EVENT_RELEASED: u32 = 16;
/// `Telemetry::plan_events`, with [`PLAN_EVENT_RELEASED`]: the foot was released by the
/// capture point (the DCM inside the other sole, near the two feet's support edge:
/// `capture_release_margin`), not by its force; it is lifted and held until the DCM is
/// back inside `capture_rejoin_margin`, then lowered.
pub const PLAN_EVENT_CAPTURE_RELEASED: u32 = 32;
/// `Telemetry::plan_events`: the step under way is a push-recovery step (the DCM left the
/// two feet's support while standing; `[control.walk.recovery]`), set from the decision
/// until the robot stands again.
pub const PLAN_EVENT_RECOVERY_STEP: u32 = 64;
/// `Telemetry::plan_events`: while walking, the swing foot's landing was moved by the
/// DCM's error (a push in single support: `walk.recovery.adjust_trigger`); set until the
/// next lift-off.
pub const PLAN_EVENT_STEP_ADJUSTED: u32 = 128;

/// `Telemetry::phase`: both feet in contact, the CoM at its reference.
pub const PHASE_DOUBLE_SUPPORT: u32 = 0;
/// `Telemetry::phase`: both feet in contact, the CoM moving over the stance sole.
pub const PHASE_SHIFT_COM: u32 = 1;
/// `Telemetry::phase`: the swing foot's normal-force ceiling ramping to zero.
pub const PHASE_UNLOAD: u32 = 2;
/// `Telemetry::phase`: the stance foot alone in contact, the swing foot rising.
pub const PHASE_LIFT: u32 = 3;
/// `Telemetry::phase`: the stance foot alone, the swing foot held in the air.
pub const PHASE_SINGLE_SUPPORT: u32 = 4;
/// `Telemetry::phase`: the stance foot alone, the swing foot descending until its F/T
/// sensor confirms the touch-down.
pub const PHASE_LOWER: u32 = 5;
/// `Telemetry::phase`: both feet in contact again, the swing foot's ceiling ramping up.
pub const PHASE_RELOAD: u32 = 6;
/// `Telemetry::phase`: both feet, the CoM returning to where it was before the step.
pub const PHASE_SHIFT_BACK: u32 = 7;

/// The names of the `Telemetry::phase` codes, indexed by code (logs, plots, `summary.json`).
pub const PHASE_NAMES: [&str; 8] = [
    "double_support",
    "shift_com",
    "unload",
    "lift",
    "single_support",
    "lower",
    "reload",
    "shift_back",
];

/// The name of a `Telemetry::phase` code, `None` for a code this build does not know.
pub fn phase_name(code: u32) -> Option<&'static str> {
    PHASE_NAMES.get(code as usize).copied()
}

/// Whether the swing foot is out of the contact set in phase `code` (lift, single
/// support, lower).
pub fn phase_is_swinging(code: u32) -> bool {
    matches!(code, PHASE_LIFT | PHASE_SINGLE_SUPPORT | PHASE_LOWER)
}

/// `Telemetry::law_flags`: a torque was clipped to its limit or rate limit.
pub const LAW_TORQUE_SATURATED: u32 = 1;
/// `Telemetry::law_flags`: the centre of pressure of a foot's `f*` is on an edge of its
/// sole (a CoP row of the distribution QP's contact wrench cone is active).
pub const LAW_COP_SATURATED: u32 = 2;
/// `Telemetry::law_flags`: the right foot's normal force is at its floor (or ceiling):
/// the left foot carries the rest of the load.
pub const LAW_LOAD_ON_LEFT: u32 = 4;
/// `Telemetry::law_flags`: the left foot's normal force is at its floor (or ceiling).
pub const LAW_LOAD_ON_RIGHT: u32 = 8;
/// `Telemetry::law_flags`: a friction row (tangential or yaw) of a foot's cone is active.
pub const LAW_FRICTION_ACTIVE: u32 = 16;
/// `Telemetry::law_flags`: `Ḣ*` is infeasible inside the cones; the law realises the
/// closest momentum rate.
pub const LAW_MOMENTUM_INFEASIBLE: u32 = 32;

impl_message!(Telemetry, type_names::TELEMETRY);

/// A walking command for the controller, on `{controller}/walk:i` (anyone: `wbc-probe
/// walk`, a joypad node, the Python package). The controller takes it at its next tick
/// (while walking: at the next touch-down), clips what the steps cannot follow and logs
/// what it clipped.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend, Pod, Zeroable)]
#[type_name("wbc.WalkRequest.v1")]
pub struct WalkRequest {
    /// Sender's sequence and stamp.
    pub header: Header,
    /// [`WALK_GOAL`], [`WALK_VELOCITY`] or [`WALK_STOP`].
    pub kind: u32,
    /// Explicit padding, 0.
    pub _pad: u32,
    /// A goal: x, y (m) and yaw (rad) of the robot's pose to stand at, in the robot's
    /// frame when the command is taken (x forward, y left). A velocity: vx, vy (m/s) and
    /// ωz (rad/s) in the robot's frame, held until changed. A stop: unused (0).
    pub values: [f64; 3],
}

/// [`WalkRequest::kind`]: stand at a pose.
pub const WALK_GOAL: u32 = 1;
/// [`WalkRequest::kind`]: walk at a velocity until told otherwise.
pub const WALK_VELOCITY: u32 = 2;
/// [`WalkRequest::kind`]: close the feet and stand.
pub const WALK_STOP: u32 = 3;

impl_message!(WalkRequest, type_names::WALK_REQUEST);
