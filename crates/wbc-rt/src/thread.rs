//! Real-time settings of the calling thread (and, for [`lock_memory`], the process).
//!
//! Each returns the system's error unchanged: missing privileges are the normal case on a
//! developer's machine, and only the caller knows which of its settings to name in the
//! warning.

use std::io;

/// Locks all current and future pages of the process in memory (`mlockall`
/// `MCL_CURRENT | MCL_FUTURE`), so that no page fault stalls a tick. Needs
/// `RLIMIT_MEMLOCK`.
pub fn lock_memory() -> io::Result<()> {
    // SAFETY: plain system call with constant flags.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// Pins the calling thread to CPU `cpu`. A `cpu` past `CPU_SETSIZE` is refused as
/// `InvalidInput` (writing it into the set would overflow it).
pub fn pin_to_cpu(cpu: usize) -> io::Result<()> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("CPU {cpu} is past CPU_SETSIZE ({})", libc::CPU_SETSIZE),
        ));
    }
    // SAFETY: `set` is a properly sized, zero-initialised cpu_set_t; CPU_SET writes inside
    // it (cpu < CPU_SETSIZE was checked above).
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// Switches the calling thread to `SCHED_FIFO` at `priority` (1–99). Needs
/// `RLIMIT_RTPRIO` ≥ `priority` (or `CAP_SYS_NICE`).
pub fn set_fifo_priority(priority: u32) -> io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority as libc::c_int,
    };
    // SAFETY: `param` is valid; pid 0 is the calling thread on Linux.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// A loop thread's real-time set-up (`[realtime]` of the controller and the bridge),
/// applied to the calling thread (and, for `mlockall`, the process): `priority` > 0
/// switches it to SCHED_FIFO, `cpu` pins it, `mlockall` locks the memory. Threads it
/// creates later inherit the policy. Missing privileges are not errors (a developer's
/// machine runs without them): returns one warning per setting that could not be
/// applied, naming the limit to raise, and one line per setting applied.
pub fn apply_realtime(priority: u32, cpu: Option<usize>, mlockall: bool) -> (Vec<String>, Vec<String>) {
    let mut warnings = Vec::new();
    let mut applied = Vec::new();
    if mlockall {
        match lock_memory() {
            Ok(()) => applied.push("memory locked (mlockall MCL_CURRENT|MCL_FUTURE)".to_string()),
            Err(e) => warnings.push(format!(
                "mlockall failed ({e}): pages may fault in the loop; raise the locked-memory limit \
                 (RLIMIT_MEMLOCK: LimitMEMLOCK=infinity in the systemd unit, or `ulimit -l unlimited`)"
            )),
        }
    }
    if let Some(cpu) = cpu {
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
    if priority > 0 {
        match set_fifo_priority(priority) {
            Ok(()) => applied.push(format!("loop thread on SCHED_FIFO priority {}", priority)),
            Err(e) => warnings.push(format!(
                "cannot switch the loop thread to SCHED_FIFO priority {} ({e}): it runs on the normal \
                 scheduler; raise the real-time priority limit (RLIMIT_RTPRIO: LimitRTPRIO={} in the \
                 systemd unit, or `ulimit -r {}`)",
                priority, priority, priority
            )),
        }
    }
    (warnings, applied)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cpu_past_the_set_is_refused_without_a_system_call() {
        let e = pin_to_cpu(1 << 20).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
    }

    #[test]
    fn priority_zero_is_not_a_fifo_priority() {
        assert!(set_fifo_priority(0).is_err());
    }
}
