//! `[realtime]`, the table the controller and the YARP bridge share: how their loop
//! thread runs (SCHED_FIFO, a pinned CPU, locked memory). Applied by
//! `wbc_rt::thread::apply_realtime`.

use serde::{Deserialize, Serialize};

use crate::{KeyError, Range};

/// `[realtime]`
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeConfig {
    /// SCHED_FIFO priority of the loop thread, 1–99; 0 keeps the normal scheduler.
    pub priority: u32,
    /// CPU to pin the loop thread to; absent: no pinning.
    pub cpu: Option<usize>,
    /// Lock all current and future memory (`mlockall`), so that no page fault stalls a tick.
    pub mlockall: bool,
}

impl RealtimeConfig {
    /// The ranges of the table's numbers, keys relative to it.
    pub const RANGES: &'static [Range] = &[
        Range::new("priority", 0.0, 99.0, ""),
        Range::new("cpu", 0.0, libc::CPU_SETSIZE as f64 - 1.0, ""),
    ];

    /// The ranges, with the key at fault under `table` (`realtime`).
    pub fn check(&self, table: &str) -> Result<(), KeyError> {
        crate::check_config(self, &[crate::Table::new("", Self::RANGES)]).map_err(|e| e.within(table))
    }
}
