//! `[realtime]`, the table the controller and the YARP bridge share: how their loop
//! thread runs (SCHED_FIFO, a pinned CPU, locked memory). Applied by
//! `wbc_rt::thread::apply_realtime`.

use serde::Deserialize;

use crate::KeyError;

/// `[realtime]`
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Default)]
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
    /// The ranges, with the key at fault under `table` (`realtime`).
    pub fn check(&self, table: &str) -> Result<(), KeyError> {
        if self.priority > 99 {
            return Err(KeyError::new(
                format!("{table}.priority"),
                format!("SCHED_FIFO priorities are 1–99 (0: off), got {}", self.priority),
            ));
        }
        if let Some(cpu) = self.cpu {
            if cpu >= libc::CPU_SETSIZE as usize {
                return Err(KeyError::new(
                    format!("{table}.cpu"),
                    format!("CPU {cpu} exceeds CPU_SETSIZE"),
                ));
            }
        }
        Ok(())
    }
}
