//! # wbc-controller — the balancing daemon
//!
//! Runs the law of `wbc-control` against a robot behind the wbc channels (`wbc-ipc`): the
//! emulated iCub of `wbc-plant` today, the real torque-controlled joints tomorrow. The
//! binary `wbc-controller` is a thin shell around this library, so that the tests can
//! drive the very tick the daemon runs over real iceoryx2 channels.
//!
//! * [`config`]: `config/controller.toml`, with errors located by file, line and key.
//! * [`supervisor`]: [`Daemon`] and its tick: read ([`ports`]) → update ([`machine`]) →
//!   write ([`ports`]).
//! * [`machine`]: the supervisor's state machine, a pure function of what the ports read
//!   (no channel, no clock): it returns the mode request and torque answer to write.
//! * [`intake`]: acceptance of states and F/T samples, reject and staleness counters.
//! * [`robot_map`]: joint mapping by name, locked joints, building the law.
//! * [`checks`]: joint limits and speeds, robot faults, the feet carrying the weight.
//! * [`deadline`]: the deadline rule and its sliding window.
//! * [`text`]: the supervisor's log text.
//! * [`ports`]: the daemon's channels, the read and write halves of a tick.
//! * [`run`]: the periodic, event and lock-step loops.
//! * [`systemd`]: readiness, status and watchdog via `sd_notify`.
//! * [`telemetry`]: the law's outputs packed into the telemetry message, the contact plan's log lines.
//!
//! See `docs/controller.md` for the configuration reference and the safety rules.

pub mod checks;
pub mod config;
pub mod deadline;
pub mod error;
pub mod intake;
pub mod machine;
pub mod ports;
pub mod robot_map;
pub mod run;
pub mod supervisor;
pub mod systemd;
pub mod telemetry;
pub mod text;

pub use config::{ControllerConfig, LoadedConfig, LoopMode};
pub use deadline::Wake;
pub use error::DaemonError;
pub use robot_map::check_controller;
pub use supervisor::Daemon;
pub use wbc_ipc::SafeReason;
