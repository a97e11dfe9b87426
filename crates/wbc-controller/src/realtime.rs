//! Real-time set-up of the loop thread from `[realtime]` (the system calls are
//! `wbc_rt::thread`'s, the absolute-time sleep `wbc_rt::sleep_until`).
//!
//! Each setting is optional. Missing privileges are not errors: a developer's machine runs
//! the controller without them, so each failure is returned as a warning that names the
//! limit to raise.

use wbc_rt::thread::{lock_memory, pin_to_cpu, set_fifo_priority};

use crate::config::RealtimeConfig;

/// Applies `cfg` to the calling thread (and, for `mlockall`, the process). Returns one
/// warning per setting that could not be applied, and one line per setting applied.
pub fn apply(cfg: &RealtimeConfig) -> (Vec<String>, Vec<String>) {
    let mut warnings = Vec::new();
    let mut applied = Vec::new();
    if cfg.mlockall {
        match lock_memory() {
            Ok(()) => applied.push("memory locked (mlockall MCL_CURRENT|MCL_FUTURE)".to_string()),
            Err(e) => warnings.push(format!(
                "mlockall failed ({e}): pages may fault in the loop; raise the locked-memory limit \
                 (RLIMIT_MEMLOCK: LimitMEMLOCK=infinity in the systemd unit, or `ulimit -l unlimited`)"
            )),
        }
    }
    if let Some(cpu) = cfg.cpu {
        match pin_to_cpu(cpu) {
            Ok(()) => applied.push(format!("loop thread pinned to CPU {cpu}")),
            Err(e) => {
                let online = std::thread::available_parallelism().map_or(0, |n| n.get());
                warnings.push(format!(
                    "cannot pin the loop thread to CPU {cpu} ({e}); this machine has {online} CPUs \
                     available to the process (check realtime.cpu, cgroup cpusets, CPUAffinity=)"
                ));
            }
        }
    }
    if cfg.priority > 0 {
        match set_fifo_priority(cfg.priority) {
            Ok(()) => applied.push(format!("loop thread on SCHED_FIFO priority {}", cfg.priority)),
            Err(e) => warnings.push(format!(
                "cannot switch the loop thread to SCHED_FIFO priority {} ({e}): it runs on the normal \
                 scheduler; raise the real-time priority limit (RLIMIT_RTPRIO: LimitRTPRIO={} in the \
                 systemd unit, or `ulimit -r {}`)",
                cfg.priority, cfg.priority, cfg.priority
            )),
        }
    }
    (warnings, applied)
}
