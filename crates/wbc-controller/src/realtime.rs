//! Real-time set-up of the loop thread (the absolute-time sleep is `wbc_ipc::sleep_until`).
//!
//! Each setting is optional. Missing privileges are not errors: a developer's machine runs
//! the controller without them, so each failure is returned as a warning that names the
//! limit to raise.

use crate::config::RealtimeConfig;

/// Applies `cfg` to the calling thread (and, for `mlockall`, the process). Returns one
/// warning per setting that could not be applied, and one line per setting applied.
pub fn apply(cfg: &RealtimeConfig) -> (Vec<String>, Vec<String>) {
    let mut warnings = Vec::new();
    let mut applied = Vec::new();
    if cfg.mlockall {
        // SAFETY: plain system call with constant flags.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 {
            applied.push("memory locked (mlockall MCL_CURRENT|MCL_FUTURE)".to_string());
        } else {
            let e = std::io::Error::last_os_error();
            warnings.push(format!(
                "mlockall failed ({e}): pages may fault in the loop; raise the locked-memory limit \
                 (RLIMIT_MEMLOCK: LimitMEMLOCK=infinity in the systemd unit, or `ulimit -l unlimited`)"
            ));
        }
    }
    if let Some(cpu) = cfg.cpu {
        // SAFETY: `set` is a properly sized, zero-initialised cpu_set_t; CPU_SET writes
        // inside it (cpu < CPU_SETSIZE was checked with the configuration).
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc == 0 {
            applied.push(format!("loop thread pinned to CPU {cpu}"));
        } else {
            let e = std::io::Error::last_os_error();
            let online = std::thread::available_parallelism().map_or(0, |n| n.get());
            warnings.push(format!(
                "cannot pin the loop thread to CPU {cpu} ({e}); this machine has {online} CPUs \
                 available to the process (check realtime.cpu, cgroup cpusets, CPUAffinity=)"
            ));
        }
    }
    if cfg.priority > 0 {
        let param = libc::sched_param {
            sched_priority: cfg.priority as libc::c_int,
        };
        // SAFETY: `param` is valid; pid 0 is the calling thread on Linux.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if rc == 0 {
            applied.push(format!("loop thread on SCHED_FIFO priority {}", cfg.priority));
        } else {
            let e = std::io::Error::last_os_error();
            warnings.push(format!(
                "cannot switch the loop thread to SCHED_FIFO priority {} ({e}): it runs on the normal \
                 scheduler; raise the real-time priority limit (RLIMIT_RTPRIO: LimitRTPRIO={} in the \
                 systemd unit, or `ulimit -r {}`)",
                cfg.priority, cfg.priority, cfg.priority
            ));
        }
    }
    (warnings, applied)
}
