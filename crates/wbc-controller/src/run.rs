//! The loops: when to call [`Daemon::tick`].
//!
//! * `periodic`: absolute-time sleeps on `CLOCK_MONOTONIC` at `loop.rate_hz`; a tick
//!   that wakes more than a period late or finishes after the next wake-up is a missed
//!   deadline, and the schedule skips the slots it overran instead of bursting.
//! * `event`: block on the robot's state event for at most one period; a tick per
//!   wake-up, a timeout is a tick without a state (stale after `loop.stale_periods`).
//! * `lockstep`: as `event`, but the wait lasts up to `loop.lockstep_timeout_s` (the plant
//!   waits for our answer, so only a dead plant lets it expire).
//!
//! Stops (signal, `--duration`) go through the supervisor: safe, position hold asked for,
//! then the loop keeps ticking until the robot answered (or the mode timeout passed).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use wbc_ipc::{monotonic_ns, sleep_until, IpcError, SafeReason};

use crate::config::LoopMode;
use crate::deadline::Wake;
use crate::error::DaemonError;
use crate::supervisor::Daemon;

/// How a run ended without error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunEnd {
    /// What ended the run: [`SafeReason::Shutdown`] or [`SafeReason::DurationElapsed`].
    pub stopped_by: SafeReason,
    /// The fault that had sent the controller safe before the stop, if any.
    pub fault: Option<SafeReason>,
}

/// Longest single blocking wait, so that a stop request is noticed even when the signal
/// does not interrupt the wait.
const WAIT_SLICE: Duration = Duration::from_millis(50);

struct StopRule<'a> {
    stop: &'a AtomicBool,
    duration: Option<f64>,
    start_ns: u64,
    stopping: Option<SafeReason>,
}

impl StopRule<'_> {
    /// Turns a pending stop into a supervisor request; true once the loop may end.
    fn check(&mut self, daemon: &mut Daemon) -> bool {
        if self.stopping.is_none() {
            if self.stop.load(Ordering::SeqCst) {
                daemon.request_stop(SafeReason::Shutdown);
                self.stopping = Some(SafeReason::Shutdown);
            } else if let Some(d) = self.duration {
                // Lock-step runs are measured in robot time, so that they are repeatable.
                let elapsed = match daemon.loop_mode() {
                    LoopMode::Lockstep => daemon.robot_elapsed_s().unwrap_or(0.0),
                    _ => (monotonic_ns() - self.start_ns) as f64 * 1e-9,
                };
                if elapsed >= d {
                    daemon.request_stop(SafeReason::DurationElapsed);
                    self.stopping = Some(SafeReason::DurationElapsed);
                }
            }
        }
        self.stopping.is_some() && daemon.finished()
    }
}

/// Runs `daemon` in its loop mode until a stop (`stop` set, `duration` s elapsed) has been
/// carried out.
pub fn run(daemon: &mut Daemon, stop: &AtomicBool, duration: Option<f64>) -> Result<RunEnd, DaemonError> {
    let mut rule = StopRule {
        stop,
        duration,
        start_ns: monotonic_ns(),
        stopping: None,
    };
    match daemon.loop_mode() {
        LoopMode::Periodic => run_periodic(daemon, &mut rule)?,
        LoopMode::Event | LoopMode::Lockstep => run_event(daemon, &mut rule)?,
    }
    Ok(RunEnd {
        stopped_by: rule.stopping.unwrap_or(SafeReason::Shutdown),
        fault: daemon.safe_reason().filter(|r| r.is_fault()),
    })
}

fn run_periodic(daemon: &mut Daemon, rule: &mut StopRule) -> Result<(), DaemonError> {
    let period = daemon.period_ns();
    let mut next = monotonic_ns() + period;
    loop {
        if rule.check(daemon) {
            return Ok(());
        }
        // A signal may cut the sleep short: the wake-up check below tells.
        sleep_until(next);
        let wake = monotonic_ns();
        if wake < next {
            // A signal cut the sleep short: look at the stop flag, then sleep on.
            continue;
        }
        daemon.tick(Wake {
            wake_ns: wake,
            scheduled_ns: Some(next),
            timed_out: false,
        })?;
        next += period;
        let now = monotonic_ns();
        if now >= next {
            // Overran one or more slots (already counted as a missed deadline by the
            // tick): resume on the grid rather than catching up with a burst.
            next += ((now - next) / period + 1) * period;
        }
    }
}

fn run_event(daemon: &mut Daemon, rule: &mut StopRule) -> Result<(), DaemonError> {
    let timeout = match daemon.loop_mode() {
        LoopMode::Lockstep => Duration::from_secs_f64(daemon.config().loop_.lockstep_timeout_s),
        _ => Duration::from_nanos(daemon.period_ns()),
    };
    let mut waited = Duration::ZERO;
    loop {
        if rule.check(daemon) {
            return Ok(());
        }
        let slice = (timeout - waited).min(WAIT_SLICE);
        match daemon.state_wait().wait_timeout(slice) {
            Ok(true) => {
                waited = Duration::ZERO;
                daemon.tick(Wake::event(monotonic_ns()))?;
            }
            Ok(false) => {
                waited += slice;
                if waited >= timeout {
                    waited = Duration::ZERO;
                    daemon.tick(Wake {
                        wake_ns: monotonic_ns(),
                        scheduled_ns: None,
                        timed_out: true,
                    })?;
                }
            }
            Err(IpcError::Interrupted { .. }) => {}
            Err(e) => return Err(e.into()),
        }
    }
}
