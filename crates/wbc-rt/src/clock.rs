//! `CLOCK_MONOTONIC`: the time base of every message stamp and of the loops' deadlines.

/// `CLOCK_MONOTONIC` in nanoseconds, the time base of every `stamp_ns`. A plain system
/// call through the vDSO: no allocation, no lock. Returns 0 in the (impossible on Linux)
/// case that the clock cannot be read, rather than panicking in a control loop.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC is always supported.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return 0;
    }
    // Monotonic time is never negative, so the casts cannot wrap.
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

/// Sleeps until `deadline_ns` on `CLOCK_MONOTONIC` ([`monotonic_ns`]'s clock), absolute,
/// so that wake-up latencies do not accumulate into drift. Returns `false` when a signal
/// interrupted the sleep before the deadline (the caller decides: look at a stop flag,
/// or sleep on with `while !sleep_until(d) {}`), `true` otherwise. No allocation.
pub fn sleep_until(deadline_ns: u64) -> bool {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: `ts` is a valid timespec; the remaining-time pointer may be null with
    // TIMER_ABSTIME.
    let rc = unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    };
    rc != libc::EINTR
}

#[cfg(test)]
mod tests {
    #[test]
    fn monotonic_clock_advances() {
        let a = super::monotonic_ns();
        std::thread::sleep(std::time::Duration::from_millis(2));
        let b = super::monotonic_ns();
        assert!(a > 0 && b >= a + 1_000_000, "{a} {b}");
    }

    #[test]
    fn sleep_until_wakes_at_or_after_its_deadline() {
        let deadline = super::monotonic_ns() + 2_000_000;
        assert!(super::sleep_until(deadline));
        assert!(super::monotonic_ns() >= deadline);
        // A deadline in the past returns at once.
        assert!(super::sleep_until(deadline - 1_000_000));
    }
}
