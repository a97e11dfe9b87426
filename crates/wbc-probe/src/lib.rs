//! # wbc-probe — latency and timing inspector for the wbc channels
//!
//! The probe attaches to the running iceoryx2 channels of a plant (or robot bridge) and a
//! controller as one more subscriber. Every wbc channel overwrites its oldest sample when a
//! subscriber's queue is full, so the real-time loops never wait for the probe; a slow
//! probe only loses samples, and says how many.
//!
//! Subcommands (each a module, callable from tests):
//!
//! * [`latency`]: sensor-to-torque latency, compute time, loop period and jitter,
//!   counters and message rates as live percentiles, and a JSON summary.
//! * [`list`]: the wbc services on the machine with their ports and nodes, dead nodes
//!   included (and their clean-up).
//! * [`record`]: telemetry, joined with the simulator's ground truth, to CSV; or every
//!   channel to MCAP ([`record_mcap`], messages of [`schemas`]).
//! * [`serve`]: a Foxglove WebSocket server with the live channels and the robot's link
//!   transforms ([`serve::scene`]).
//! * [`plot`]: PNG figures from a recording.
//! * [`summarize`]: the demo's `summary.json` from a recording (the walk's figures in
//!   [`analysis::walk`]).
//! * [`ping`]: the raw round trip of the iceoryx2 transport.
//! * [`push`]: an external push on the emulated robot at a given simulated time.
//! * [`walk`]: one walking command for the controller (a goal, a velocity, a stop).
//! * [`analysis::envelope`]: the table and plot of a grid of pushed runs (`scripts/envelope`).
//! * [`jitter`]: can this machine hold a periodic loop? Wake-up lateness of absolute-time
//!   sleeps and a verdict (no channels involved).
//!
//! `docs/probe.md` documents the command line, the JSON schemas and every CSV column.

pub mod analysis;
pub mod contacts;
pub mod error;
pub mod jitter;
pub mod latency;
pub mod list;
pub mod ping;
pub mod plot;
pub mod push;
pub mod record;
pub mod record_columns;
pub mod record_mcap;
pub mod recording;
pub mod schemas;
pub mod serve;
pub mod stats;
pub mod summarize;
pub mod summary_table;
pub mod walk;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

pub use error::ProbeError;

/// A flag that ends a running subcommand at its next poll: set by SIGINT/SIGTERM in the
/// binary, by hand in tests.
#[derive(Debug, Clone, Default)]
pub struct Stop(Arc<AtomicBool>);

impl Stop {
    /// A flag that is not set.
    pub fn new() -> Self {
        Self::default()
    }

    /// A flag set by SIGINT and SIGTERM. The subcommands then finish cleanly (flush the
    /// recording, write the JSON summary) instead of dying mid-write.
    pub fn on_signals() -> Result<Self, ProbeError> {
        wbc_rt::stop_on_signals()
            .map(Self)
            .map_err(|e| ProbeError::Other(e.to_string()))
    }

    /// Asks the subcommand to finish.
    pub fn request(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// True once a stop was requested.
    pub fn requested(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// Name of the `ControllerState` carried in `Telemetry::controller_state`, for tables and
/// JSON; unknown values are shown as `state <n>`.
pub fn controller_state_name(state: u32) -> String {
    wbc_ipc::ControllerState::try_from(state).map_or_else(|_| format!("state {state}"), |s| s.name().into())
}

/// True for the controller states in which the controller drives the joints with its
/// torques (blending in, balancing): the ticks whose latency matters.
pub fn is_controlling(state: u32) -> bool {
    state == wbc_ipc::ControllerState::Blending as u32 || state == wbc_ipc::ControllerState::Balancing as u32
}
