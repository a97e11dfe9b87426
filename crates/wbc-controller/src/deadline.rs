//! The deadline rule: which ticks missed their deadline, and how many did recently.
//!
//! A tick's deadline is one period after its start: the scheduled wake-up in the
//! periodic loop, the state's stamp when a state woke it. It is missed when the wake-up
//! itself came more than a period late, when the computation ended after the deadline,
//! or (event loop) when more than one state arrived since the last tick, i.e. one was
//! skipped. The supervisor refuses to take over, and leaves torque control, when more
//! than `loop.max_deadline_misses` fall within `loop.deadline_window_s` (never in
//! lock-step, where the wall clock must not change the outcome).

use crate::config::LoopMode;

/// How a tick was started.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wake {
    /// `CLOCK_MONOTONIC` ns at wake-up.
    pub wake_ns: u64,
    /// Periodic loop: the scheduled wake time (the deadline's start). `None` when woken by
    /// a state event: the deadline then runs from the state's stamp.
    pub scheduled_ns: Option<u64>,
    /// Lock-step: the wait for a state timed out (`loop.lockstep_timeout_s`).
    pub timed_out: bool,
}

impl Wake {
    /// A wake-up at `now` for a tick started by a state event (or a test).
    pub fn event(now_ns: u64) -> Self {
        Self {
            wake_ns: now_ns,
            scheduled_ns: None,
            timed_out: false,
        }
    }
}

/// Whether the tick started by `wake`, which read `new_states` states (the newest
/// stamped `state_stamp_ns`) and ended its computation at `compute_end_ns`, missed its
/// deadline.
pub fn missed(
    mode: LoopMode,
    period_ns: u64,
    wake: &Wake,
    new_states: usize,
    state_stamp_ns: u64,
    compute_end_ns: u64,
) -> bool {
    let deadline_start = wake.scheduled_ns.or(if new_states > 0 {
        Some(state_stamp_ns)
    } else {
        None
    });
    let late_wake = wake
        .scheduled_ns
        .is_some_and(|s| wake.wake_ns > s.saturating_add(period_ns));
    let overrun = deadline_start.is_some_and(|s| compute_end_ns > s.saturating_add(period_ns));
    // A skipped state in the event loop means a tick came too late for it.
    let skipped = mode == LoopMode::Event && new_states > 1;
    late_wake || overrun || skipped
}

/// Sliding count of missed deadlines over the last `len` ticks (allocated once).
#[derive(Debug)]
pub struct DeadlineWindow {
    missed: Vec<bool>,
    next: usize,
    count: u32,
}

impl DeadlineWindow {
    /// A window of `len` ticks (at least one), none missed.
    pub fn new(len: usize) -> Self {
        Self {
            missed: vec![false; len.max(1)],
            next: 0,
            count: 0,
        }
    }

    /// Records one tick.
    pub fn record(&mut self, missed: bool) {
        if self.missed[self.next] {
            self.count -= 1;
        }
        self.missed[self.next] = missed;
        if missed {
            self.count += 1;
        }
        self.next = (self.next + 1) % self.missed.len();
    }

    /// Missed deadlines among the last `len` ticks.
    pub fn count(&self) -> u32 {
        self.count
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn the_window_forgets_what_slid_out() {
        let mut w = DeadlineWindow::new(3);
        for m in [true, false, true] {
            w.record(m);
        }
        assert_eq!(w.count(), 2);
        w.record(false); // the first miss slides out
        assert_eq!(w.count(), 1);
        w.record(false);
        w.record(false);
        assert_eq!(w.count(), 0);
    }

    #[test]
    fn late_wakes_overruns_and_skipped_states_are_misses() {
        let on_time = Wake {
            wake_ns: 100 * MS,
            scheduled_ns: Some(100 * MS),
            timed_out: false,
        };
        assert!(!missed(
            LoopMode::Periodic,
            MS,
            &on_time,
            1,
            99 * MS,
            100 * MS + MS / 2
        ));
        // Computation ends after the next grid point.
        assert!(missed(LoopMode::Periodic, MS, &on_time, 1, 99 * MS, 101 * MS + 1));
        let late = Wake {
            wake_ns: 101 * MS + 1,
            ..on_time
        };
        assert!(missed(LoopMode::Periodic, MS, &late, 1, 99 * MS, 101 * MS + 2));
        // Event loop: the deadline runs from the state's stamp; two states in one tick
        // means one was skipped.
        let event = Wake::event(100 * MS);
        assert!(!missed(
            LoopMode::Event,
            MS,
            &event,
            1,
            100 * MS,
            100 * MS + MS / 2
        ));
        assert!(missed(LoopMode::Event, MS, &event, 1, 100 * MS, 101 * MS + 1));
        assert!(missed(LoopMode::Event, MS, &event, 2, 100 * MS, 100 * MS + 1));
        // Lock-step reads every state; a tick without a state has no deadline.
        assert!(!missed(LoopMode::Lockstep, MS, &event, 2, 100 * MS, 100 * MS + 1));
        assert!(!missed(LoopMode::Lockstep, MS, &event, 0, 0, 500 * MS));
    }
}
