//! The plant's run summary (`wbc-plant --summary FILE.json`): what the simulator saw over
//! the whole run, every simulation step, which a recording of the channels cannot know
//! (it catches only the ticks its subscriber was scheduled for). The plant writes it, the
//! probe's `summarize` reads it; one type for both, so a renamed or restructured field is
//! a compile error, not a figure silently missing from the demo's summary.
//!
//! Not a channel: a JSON file written once at the end of a run. docs/plant.md describes
//! every field.

use serde::{Deserialize, Serialize};

/// One figure per foot, left then right.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Feet {
    /// The left foot's (`l_sole`).
    pub left: f64,
    /// The right foot's (`r_sole`).
    pub right: f64,
}

impl Feet {
    /// The larger of the two feet's figures.
    pub fn max(&self) -> f64 {
        self.left.max(self.right)
    }
}

/// The smallest and largest value over the run.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Range {
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
}

/// Rejected inputs, by channel and reason.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq)]
pub struct Rejected {
    /// All refusals, every channel.
    pub total: u64,
    /// Torque commands with a NaN or ±∞.
    pub torque_non_finite: u64,
    /// Torque commands whose joint count is not the advertised one.
    pub torque_wrong_joint_count: u64,
    /// Torque commands for another joint description (names checksum).
    pub torque_wrong_names_checksum: u64,
    /// Torque commands answering a state older than the last one answered.
    pub torque_stale_seq: u64,
    /// Commands answering a state not published yet.
    pub torque_future_seq: u64,
    /// Push requests refused (unknown link, not finite, above the configured bound).
    pub push_requests: u64,
    /// Control-mode requests refused.
    pub mode_requests: u64,
}

/// The state at the end of the run.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FinalState {
    /// The control mode's name (`idle`, `position`, `torque`; [`crate::ControlMode::name`]).
    pub mode: String,
    /// The robot's fault bits (`FAULT_*`).
    pub fault: u32,
    /// Whether the robot fell (the base below the plant's fall height).
    pub fell: bool,
    /// World frame of the simulator, m.
    pub base_position: [f64; 3],
}

/// What `wbc-plant --summary FILE.json` contains.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PlantRunSummary {
    /// `realtime`, `lockstep` or `fast`.
    pub time_mode: String,
    /// States published.
    pub ticks: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall-clock time of the run, s.
    pub wall_time_s: f64,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
    /// Mean true normal force under each sole, N.
    pub mean_normal_force_n: Feet,
    /// Largest horizontal displacement of each sole origin since it last touched down, m.
    pub max_foot_slip_m: Feet,
    /// Height of the floating base over the run, m.
    pub base_height_m: Range,
    /// Deepest penetration of a sole corner into the ground, m.
    pub max_penetration_m: f64,
    /// Times the command watchdog fired (no valid torque in time: position hold).
    pub watchdog_events: u64,
    /// Torque commands that could not be applied (malformed, or for another joint set).
    pub bad_commands: u64,
    /// Applied commands with at least one torque clamped to its limit.
    pub saturated_commands: u64,
    /// Torque commands applied.
    pub commands_applied: u64,
    /// "No torque" answers (`n = 0`) received in lock-step.
    pub no_torque_answers: u64,
    /// Refusals by channel and reason.
    pub rejected_messages: Rejected,
    /// Lock-step waits that timed out and fell back to real time.
    pub lockstep_fallbacks: u64,
    /// Real-time ticks that started more than one period late (caught up; after a stall
    /// of 50 periods the schedule restarts instead).
    pub realtime_overruns: u64,
    /// Largest delay of a real-time tick behind its schedule, s.
    pub realtime_max_lateness_s: f64,
    /// The state at the end (`final` in the file).
    #[serde(rename = "final")]
    pub final_state: FinalState,
    /// Why the simulation stopped early, when a step failed (it diverged): the plant then
    /// published its last good state with the robot held and fallen, and ended the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diverged: Option<String>,
}
