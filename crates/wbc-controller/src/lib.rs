//! # wbc-controller — the balancing daemon
//!
//! Runs the law of `wbc-control` against a robot behind the wbc channels (`wbc-ipc`): the
//! emulated iCub of `wbc-plant` today, the real torque-controlled joints tomorrow. The
//! binary `wbc-controller` is a thin shell around this library, so that the tests can
//! drive the very tick the daemon runs over real iceoryx2 channels.
//!
//! * [`config`]: `config/controller.toml`, with errors located by file, line and key.
//! * [`supervisor`]: [`Daemon`], the state machine and the tick.
//! * [`run`]: the periodic, event and lock-step loops.
//! * [`mode`]: non-blocking control-mode requests.
//! * [`realtime`]: `mlockall`, SCHED_FIFO, CPU affinity, absolute-time sleep.
//! * [`systemd`]: readiness, status and watchdog via `sd_notify`.
//! * [`telemetry`]: the law's outputs packed into the telemetry message, the contact plan's log lines.
//!
//! See `docs/controller.md` for the configuration reference and the safety rules.

pub mod config;
pub mod mode;
pub mod realtime;
pub mod run;
pub mod supervisor;
pub mod systemd;
pub mod telemetry;

pub use config::{ControllerConfig, LoadedConfig, LoopMode};
pub use supervisor::{check_controller, Daemon, DaemonError, SafeReason, Wake};
