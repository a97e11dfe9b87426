//! # wbc-ipc — the channel contract of wbc
//!
//! The three wbc processes (`wbc-plant`, `wbc-controller`, `wbc-probe`) talk only through
//! iceoryx2 0.10 zero-copy shared memory. This crate is the single definition of that
//! contract, used by all of them:
//!
//! * [`msg`]: the `#[repr(C)]` payloads with versioned type names ([`JointState`],
//!   [`JointInfo`], [`FtMeasure`], [`ImuMeasure`], [`TorqueCommand`], [`Telemetry`], [`GroundTruth`],
//!   [`BridgeTiming`], [`PushRequest`], [`ModeRequest`]/[`ModeResponse`]), `Pod` (no implicit
//!   padding, checked when compiling), one message family a file.
//! * [`names`]: [`ChannelNames`] builds every service name from a robot prefix
//!   (default `/icub`) and a controller prefix (default `/wbc`).
//! * [`service`]: exactly one builder function per service ([`joint_state`],
//!   [`torque_command`], [`state_event`], …) because iceoryx2 takes the settings of
//!   `open_or_create` as minimum requirements and whoever comes first creates the
//!   service; plus thin allocation-aware port wrappers ([`Tx`], [`Rx`], [`Notify`],
//!   [`Wait`]).
//! * [`inputs`]: the reader's caches of the sensor samples, matched to the joint state
//!   by sequence number ([`FtInputs`], [`ImuInputs`]).
//! * [`mode`]: control-mode changes as request–response ([`ModeRequester`], which never
//!   blocks, the blocking [`ModeClient`] on top of it, [`ModeServer`]).
//! * [`fault`]: [`SafeReason`], the meaning of `Telemetry::fault`.
//! * [`display`]: names and `Display` of the wire enumerations.
//! * [`validate`]: checks on receipt ([`validate_joint_state`], [`validate_ft`],
//!   [`validate_imu`], [`validate_torque_command`]) with a precise, allocation-free [`Reject`] and
//!   [`RejectCounters`].
//!
//! `docs/channels.md` at the workspace root holds the service table, the lock-step
//! protocol and the measured allocation behaviour.
//!
//! ## Example
//!
//! ```no_run
//! use std::time::Duration;
//! use wbc_ipc::*;
//!
//! # fn main() -> Result<(), IpcError> {
//! let names = ChannelNames::default(); // /icub, /wbc
//! let node = create_node("wbc-controller")?;
//! // Subscriber side: wait for a state, take the newest, validate it.
//! let state_rx = joint_state(&node, &names)?.subscriber()?;
//! let state_wait = state_event(&node, &names)?.listener()?;
//! let mut state = JointState::zeroed();
//! let mut rejects = RejectCounters::default();
//! if state_wait.wait_timeout(Duration::from_millis(5))? && state_rx.latest_into(&mut state)? > 0 {
//!     let ok = rejects.check(validate_joint_state(&state, 32, state.names_checksum, None));
//!     // Publisher side: answer with a torque command echoing the state.
//!     let torque_tx = torque_command(&node, &names)?.publisher()?;
//!     let torque_notify = torque_event(&node, &names)?.notifier()?;
//!     if ok.is_ok() {
//!         let cmd = TorqueCommand { header: Header::now(1, state.header.sim_time_ns),
//!             state_seq: state.header.seq, state_stamp_ns: state.header.stamp_ns,
//!             n: state.n, names_checksum: state.names_checksum, ..TorqueCommand::zeroed() };
//!         torque_tx.publish(&cmd)?;
//!         torque_notify.notify()?;
//!     }
//! }
//! // Mode change, with an answer from the plant.
//! let reply = ModeClient::new(&node, &names)?.request(ControlMode::Torque, Duration::from_secs(1))?;
//! assert!(reply.is_accepted() || reply.reject_reason().is_ok());
//! # Ok(())
//! # }
//! ```
//!
//! ## Real-time notes
//!
//! Receiving, waiting on an event, notifying, validating, [`monotonic_ns`] and
//! [`sleep_until`] do not allocate. Publishing makes one small heap allocation inside iceoryx2 0.10 per sample
//! (an `Rc` per loaned sample, no publisher setting avoids it); [`Tx::publish`] is the
//! least-allocating path. Ports are `!Send`: create them on the thread that uses them.
//! History (only `joint_info` has one) reaches a late subscriber when the *publisher*
//! publishes or calls [`Tx::update_connections`].

#![warn(missing_docs)]

pub mod attributes;
pub mod contract;
pub mod display;
pub mod error;
pub mod fault;
pub mod inputs;
pub mod layout;
pub mod mode;
pub mod msg;
pub mod names;
pub mod plant_summary;
pub mod service;
pub mod validate;

pub use error::IpcError;
pub use fault::{SafeReason, NO_FAULT};
pub use mode::{
    control_mode, ModeClient, ModeFactory, ModePoll, ModeRequester, ModeServer, PendingModeRequest,
    RpcSettings, MODE_RPC_SETTINGS,
};
pub use msg::{
    check_joint_names, names_checksum, type_names, BridgeTiming, ControlMode, ControllerState, FtMeasure,
    GroundTruth, Header, ImuMeasure, InvalidEnumValue, JointInfo, JointInfoError, JointNamesMismatch,
    JointState, Message, Misplaced, ModeRejectReason, ModeRequest, ModeResponse, PushRequest, Telemetry,
    TorqueCommand, FAULT_BAD_COMMAND, FAULT_FELL, FAULT_POSITION_LIMIT, FAULT_SENSOR, FAULT_TORQUE_SATURATED,
    FAULT_WATCHDOG, JOINT_NAME_LEN, LAW_COP_SATURATED, LAW_FRICTION_ACTIVE, LAW_LOAD_ON_LEFT,
    LAW_LOAD_ON_RIGHT, LAW_MOMENTUM_INFEASIBLE, LAW_TORQUE_SATURATED, LINK_NAME_LEN, TORQUE_VALID,
};
pub use msg::{
    phase_is_swinging, phase_name, CONTACT_LEFT, CONTACT_RIGHT, ESTIMATOR_ANCHOR_RIGHT,
    ESTIMATOR_CONTACT_LEFT, ESTIMATOR_CONTACT_RIGHT, ESTIMATOR_IMU_DROPPED, ESTIMATOR_IMU_USED,
    ESTIMATOR_NOT_FLAT_LEFT, ESTIMATOR_NOT_FLAT_RIGHT, ESTIMATOR_TILT_FROM_IMU, PHASE_DOUBLE_SUPPORT,
    PHASE_LIFT, PHASE_LOWER, PHASE_NAMES, PHASE_RELOAD, PHASE_SHIFT_BACK, PHASE_SHIFT_COM,
    PHASE_SINGLE_SUPPORT, PHASE_UNLOAD, PLAN_EVENT_CAPTURE_RELEASED, PLAN_EVENT_RECOVERY_STEP,
    PLAN_EVENT_RELEASED, PLAN_EVENT_STEP_ADJUSTED, PLAN_EVENT_TOUCHDOWN, PLAN_EVENT_TOUCHDOWN_EARLY,
    PLAN_EVENT_TOUCHDOWN_LATE, PLAN_EVENT_UNLOAD_TIMEOUT, SWING_LEFT, SWING_RIGHT, TELEMETRY_FOOTSTEPS,
};
pub use msg::{
    push_status_text, PUSH_ACCEPTED, PUSH_REFUSED_BAD_NAME, PUSH_REFUSED_NON_FINITE, PUSH_REFUSED_TOO_LARGE,
    PUSH_REFUSED_TOO_MANY, PUSH_REFUSED_UNKNOWN_LINK,
};
pub use msg::{WalkRequest, WALK_GOAL, WALK_STOP, WALK_VELOCITY};
pub use names::{Channel, ChannelNames, FtSensor, DEFAULT_CONTROLLER_PREFIX, DEFAULT_ROBOT_PREFIX};
pub use service::{
    bridge_timing, create_node, create_node_with_config, event_settings, ft_measure, ground_truth,
    imu_measure, joint_info, joint_state, pubsub_settings, push_request, remove_unfinished_shared_memory,
    state_event, telemetry, torque_command, torque_event, walk_request, EventSettings, EventTopic, FtInputs,
    ImuInputs, IpcNode, IpcService, Notify, PubSubBuilder, PubSubSettings, Rx, Topic, Tx, Wait,
    FT_CACHE_DEPTH,
};
pub use validate::{
    validate_ft, validate_imu, validate_joint_state, validate_torque_command, validate_walk_request,
    CommandFreshness, Reject, RejectCounters, WalkReject, UNIT_QUATERNION_TOLERANCE,
};

/// The iceoryx2 crate this contract is built on, for code that needs its types.
pub use iceoryx2;

/// Capacity of the per-joint arrays. The full iCub has 32 joints; the margin allows
/// variants with hands or a moving head without a new message version.
pub const MAX_JOINTS: usize = 40;

/// Version of the channel contract as a whole (names, settings, protocol), published as
/// the `wbc.contract` attribute of every service and in the layout description. Message
/// layouts carry their own `.vN`.
pub const CONTRACT_VERSION: u32 = 1;

// The clock of every `stamp_ns` and the loops' absolute-time sleep live with the other OS
// helpers; re-exported here because every user of the contract stamps and waits with them.
pub use wbc_rt::{monotonic_ns, sleep_until};
