//! `wbc-probe jitter`: can this machine hold a periodic loop at a given rate?
//!
//! A cyclictest-like check of the scheduler, independent of the wbc channels: a thread of
//! its own sleeps to absolute `CLOCK_MONOTONIC` deadlines (`start + k · period`, the way the
//! controller's periodic loop and the real-time plant sleep) and records how late each
//! wake-up was. A wake-up one period late or more (at or after the next deadline) is
//! counted, and the deadlines it has
//! already passed are skipped rather than caught up on (as cyclictest does), so one long
//! stall counts once and does not flood the histogram with a burst of immediate wake-ups.
//!
//! The verdict: the machine can hold the rate when the p99.9 lateness is below a threshold
//! (by default 20 % of the period) and no wake-up was a period late. A controller
//! whose wake-ups are later than that misses deadlines and, by design, goes safe.
//!
//! The measuring thread optionally runs on `SCHED_FIFO` and pinned to a CPU; a setting
//! that is not permitted is a warning, and the measurement goes on without it. The loop
//! itself allocates nothing: the histogram is created, and its pages touched, before it.

use std::time::Duration;

use serde::{Deserialize, Serialize};
use wbc_ipc::{monotonic_ns, sleep_until};

use crate::stats::{DurationHistogram, Percentiles};
use crate::ProbeError;

/// Highest rate accepted, Hz (a 1 µs period).
pub const MAX_RATE_HZ: f64 = 1e6;
/// Default verdict threshold, as a fraction of the period.
pub const DEFAULT_THRESHOLD_FRACTION: f64 = 0.2;

/// What `jitter` measures.
#[derive(Debug, Clone, PartialEq)]
pub struct JitterOptions {
    /// Wake-ups per second, Hz.
    pub rate_hz: f64,
    /// How long to measure (wall clock).
    pub duration: Duration,
    /// `SCHED_FIFO` priority of the measuring thread (1–99); `None`: normal scheduler.
    pub priority: Option<u32>,
    /// CPU to pin the measuring thread to; `None`: not pinned.
    pub cpu: Option<usize>,
    /// Verdict threshold on the p99.9 lateness, µs; `None`: 20 % of the period.
    pub max_late_us: Option<f64>,
}

impl JitterOptions {
    /// Normal scheduler, not pinned, default threshold.
    pub fn new(rate_hz: f64, duration: Duration) -> Self {
        Self {
            rate_hz,
            duration,
            priority: None,
            cpu: None,
            max_late_us: None,
        }
    }

    /// Checks the values; the error names the option (`--rate`, `--duration`, …).
    pub fn validate(&self) -> Result<(), ProbeError> {
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= MAX_RATE_HZ) {
            return Err(ProbeError::Usage(format!(
                "--rate must be a positive number of Hz up to {MAX_RATE_HZ}, got {}",
                self.rate_hz
            )));
        }
        if self.wakeups_planned() == 0 {
            return Err(ProbeError::Usage(format!(
                "--duration {} s is shorter than one period at --rate {} Hz",
                self.duration.as_secs_f64(),
                self.rate_hz
            )));
        }
        if let Some(p) = self.priority {
            if !(1..=99).contains(&p) {
                return Err(ProbeError::Usage(format!(
                    "--priority must be a SCHED_FIFO priority 1–99, got {p}"
                )));
            }
        }
        if let Some(cpu) = self.cpu {
            if cpu >= libc::CPU_SETSIZE as usize {
                return Err(ProbeError::Usage(format!(
                    "--cpu must be below {}, got {cpu}",
                    libc::CPU_SETSIZE
                )));
            }
        }
        if let Some(t) = self.max_late_us {
            if !(t.is_finite() && t > 0.0) {
                return Err(ProbeError::Usage(format!(
                    "--max-late-us must be a positive number of µs, got {t}"
                )));
            }
        }
        Ok(())
    }

    /// The period, ns (not rounded: deadlines are rounded one by one, so they do not drift).
    pub fn period_ns(&self) -> f64 {
        1e9 / self.rate_hz
    }

    /// Deadlines in the measurement: ⌊rate · duration⌋.
    pub fn wakeups_planned(&self) -> u64 {
        // A saturating cast: an absurd duration just means "run for ever".
        (self.rate_hz * self.duration.as_secs_f64()).floor() as u64
    }

    /// The verdict threshold on the p99.9 lateness, µs.
    pub fn threshold_us(&self) -> f64 {
        self.max_late_us
            .unwrap_or(DEFAULT_THRESHOLD_FRACTION * self.period_ns() / 1e3)
    }
}

/// The result of `jitter` (also its `--json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JitterReport {
    /// Wake-ups per second asked for, Hz.
    pub rate_hz: f64,
    /// Measured time asked for, s.
    pub duration_s: f64,
    /// The period, µs.
    pub period_us: f64,
    /// `SCHED_FIFO` priority the measuring thread ran at; 0: the normal scheduler.
    pub priority: u32,
    /// `--priority`, when given (it differs from `priority` when it was not permitted).
    pub priority_requested: Option<u32>,
    /// CPU the measuring thread was pinned to; null: not pinned.
    pub cpu: Option<usize>,
    /// `--cpu`, when given.
    pub cpu_requested: Option<usize>,
    /// Wake-ups measured.
    pub wakeups: u64,
    /// Deadlines skipped because a late wake-up had already passed them; `wakeups +
    /// skipped_periods` = ⌊rate · duration⌋.
    pub skipped_periods: u64,
    /// Lateness of the wake-ups (wake-up time − deadline), µs.
    pub late_us: Percentiles,
    /// Wake-ups one period late or more (at or after the next deadline, which is skipped).
    pub late_over_period: u64,
    /// The verdict threshold on `late_us.p999`, µs.
    pub max_late_us: f64,
    /// True when `late_us.p999 < max_late_us` and `late_over_period` is 0: the machine
    /// can hold the rate.
    pub verdict_ok: bool,
    /// Settings that could not be applied (priority, pinning).
    pub warnings: Vec<String>,
}

impl JitterReport {
    /// The verdict line of the table.
    pub fn verdict(&self) -> String {
        if self.verdict_ok {
            format!(
                "verdict: this machine can hold {} Hz: p99.9 lateness {:.1} µs < {} µs and no \
                 wake-up a period late",
                self.rate_hz, self.late_us.p999, self.max_late_us
            )
        } else {
            let mut why = Vec::new();
            if self.late_us.p999 >= self.max_late_us {
                why.push(format!(
                    "p99.9 lateness {:.1} µs ≥ {} µs",
                    self.late_us.p999, self.max_late_us
                ));
            }
            if self.late_over_period > 0 {
                why.push(format!(
                    "{} wake-up{} one period ({:.1} µs) late or more, up to {:.1} µs",
                    self.late_over_period,
                    if self.late_over_period == 1 { "" } else { "s" },
                    self.period_us,
                    self.late_us.max
                ));
            }
            if self.wakeups == 0 {
                why.push("no wake-up measured".into());
            }
            format!(
                "verdict: this machine cannot hold {} Hz: {}",
                self.rate_hz,
                why.join(", ")
            )
        }
    }
}

/// Counters of one measurement.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    /// Wake-ups measured (and recorded into the histogram).
    pub wakeups: u64,
    /// Deadlines already past at a wake-up, skipped.
    pub skipped: u64,
    /// Wake-ups one period late or more (at or after the next deadline).
    pub late_over_period: u64,
}

/// Sleeps on the calling thread to `planned` absolute deadlines `start + k · 1e9 / rate_hz`
/// (k = 1 …, rounded to the ns, `start` = now) and records into `hist` how late each
/// wake-up was, ns. Deadlines already past at a wake-up are skipped. Allocates nothing.
pub fn measure(hist: &mut DurationHistogram, rate_hz: f64, planned: u64) -> Counts {
    let period_ns = 1e9 / rate_hz;
    let start = monotonic_ns();
    let deadline = |k: u64| start + (k as f64 * period_ns).round() as u64;
    let mut c = Counts::default();
    let mut k = 1;
    while k <= planned {
        let due = deadline(k);
        // A signal does not end the measured sleep early: it is resumed.
        while !sleep_until(due) {}
        let now = monotonic_ns();
        let late = now.saturating_sub(due);
        hist.record_ns(late);
        c.wakeups += 1;
        // One period late or more: the wake-up came at or after the next deadline, which
        // is then skipped below.
        if now >= deadline(k + 1) {
            c.late_over_period += 1;
        }
        k += 1;
        while k <= planned && deadline(k) <= now {
            c.skipped += 1;
            k += 1;
        }
    }
    c
}

/// Pins the calling thread to `cpu`; the warning says why it could not.
fn pin(cpu: usize) -> Result<(), String> {
    wbc_rt::thread::pin_to_cpu(cpu).map_err(|e| {
        let online = std::thread::available_parallelism().map_or(0, |n| n.get());
        format!(
            "cannot pin the measuring thread to CPU {cpu} ({e}); this process may use {online} CPUs: \
             measuring unpinned"
        )
    })
}

/// Switches the calling thread to `SCHED_FIFO` at `priority`; the warning names the limit.
fn fifo(priority: u32) -> Result<(), String> {
    wbc_rt::thread::set_fifo_priority(priority).map_err(|e| {
        format!(
            "cannot switch the measuring thread to SCHED_FIFO priority {priority} ({e}): measuring at \
             normal priority; raise the real-time priority limit (`ulimit -r {priority}`, or \
             LimitRTPRIO= in a systemd unit)"
        )
    })
}

/// Runs the measurement on a thread of its own (so the caller's scheduling is untouched).
/// `warn` is called with each setting that could not be applied, before the measurement.
pub fn run(opts: &JitterOptions, warn: &mut dyn FnMut(&str)) -> Result<JitterReport, ProbeError> {
    opts.validate()?;
    let planned = opts.wakeups_planned();
    let (rate_hz, priority, cpu) = (opts.rate_hz, opts.priority, opts.cpu);
    let (warn_tx, warn_rx) = std::sync::mpsc::channel::<String>();
    let thread = std::thread::Builder::new()
        .name("wbc-probe-jitter".into())
        .spawn(move || {
            let pinned = cpu.and_then(|c| match pin(c) {
                Ok(()) => Some(c),
                Err(w) => {
                    let _ = warn_tx.send(w);
                    None
                }
            });
            let applied = priority.map_or(0, |p| match fifo(p) {
                Ok(()) => p,
                Err(w) => {
                    let _ = warn_tx.send(w);
                    0
                }
            });
            drop(warn_tx);
            let mut hist = DurationHistogram::new();
            // Writes every counter once, so that the loop takes no page fault on a bucket
            // it has not touched yet.
            hist.reset();
            let counts = measure(&mut hist, rate_hz, planned);
            (hist, counts, applied, pinned)
        })
        .map_err(|e| ProbeError::Other(format!("cannot start the measuring thread: {e}")))?;
    // The sender is dropped before the measurement starts, so this ends then.
    let warnings: Vec<String> = warn_rx.iter().collect();
    for w in &warnings {
        warn(w);
    }
    let (hist, counts, applied, pinned) = thread
        .join()
        .map_err(|_| ProbeError::Other("jitter: the measuring thread panicked".into()))?;
    let late_us = hist.percentiles();
    let max_late_us = opts.threshold_us();
    let verdict_ok = counts.wakeups > 0 && late_us.p999 < max_late_us && counts.late_over_period == 0;
    Ok(JitterReport {
        rate_hz,
        duration_s: opts.duration.as_secs_f64(),
        period_us: opts.period_ns() / 1e3,
        priority: applied,
        priority_requested: priority,
        cpu: pinned,
        cpu_requested: cpu,
        wakeups: counts.wakeups,
        skipped_periods: counts.skipped,
        late_us,
        late_over_period: counts.late_over_period,
        max_late_us,
        verdict_ok,
        warnings,
    })
}

/// The report as a short table ending with the verdict line.
pub fn table(r: &JitterReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let sched = if r.priority > 0 {
        format!("SCHED_FIFO {}", r.priority)
    } else {
        "normal scheduler".into()
    };
    let cpu = r.cpu.map_or("not pinned".into(), |c| format!("CPU {c}"));
    let _ = writeln!(
        s,
        "wake-up lateness at {} Hz (period {:.1} µs) for {} s, {sched}, {cpu}: {} wake-ups, {} periods skipped",
        r.rate_hz, r.period_us, r.duration_s, r.wakeups, r.skipped_periods
    );
    let _ = writeln!(
        s,
        "{:<8}{:>10}{:>10}{:>10}{:>10}",
        "µs", "p50", "p99", "p99.9", "max"
    );
    let p = &r.late_us;
    let _ = writeln!(
        s,
        "{:<8}{:>10.1}{:>10.1}{:>10.1}{:>10.1}",
        "late", p.p50, p.p99, p.p999, p.max
    );
    let _ = writeln!(
        s,
        "wake-ups one period ({:.1} µs) late or more: {}",
        r.period_us, r.late_over_period
    );
    let _ = writeln!(s, "{}", r.verdict());
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts(rate: f64, secs: f64) -> JitterOptions {
        JitterOptions::new(rate, Duration::from_secs_f64(secs))
    }

    #[test]
    fn validation_names_the_option() {
        for (o, flag) in [
            (opts(0.0, 1.0), "--rate"),
            (opts(f64::NAN, 1.0), "--rate"),
            (opts(2e6, 1.0), "--rate"),
            (opts(1000.0, 0.0), "--duration"),
            (opts(10.0, 0.05), "--duration"),
            (
                JitterOptions {
                    priority: Some(0),
                    ..opts(1000.0, 1.0)
                },
                "--priority",
            ),
            (
                JitterOptions {
                    cpu: Some(1 << 20),
                    ..opts(1000.0, 1.0)
                },
                "--cpu",
            ),
            (
                JitterOptions {
                    max_late_us: Some(-1.0),
                    ..opts(1000.0, 1.0)
                },
                "--max-late-us",
            ),
        ] {
            let e = o.validate().unwrap_err();
            assert!(e.is_usage() && e.to_string().contains(flag), "{o:?}: {e}");
        }
        assert!(opts(1000.0, 0.001).validate().is_ok());
        assert_eq!(opts(1000.0, 2.0).wakeups_planned(), 2000);
        assert_eq!(opts(1000.0, 2.0).threshold_us(), 200.0);
        assert_eq!(opts(250.0, 1.0).threshold_us(), 800.0);
    }

    fn report(p999: f64, max: f64, over: u64) -> JitterReport {
        JitterReport {
            rate_hz: 1000.0,
            duration_s: 2.0,
            period_us: 1000.0,
            priority: 0,
            priority_requested: None,
            cpu: None,
            cpu_requested: None,
            wakeups: 2000,
            skipped_periods: 0,
            late_us: Percentiles {
                count: 2000,
                p999,
                max,
                ..Percentiles::default()
            },
            late_over_period: over,
            max_late_us: 200.0,
            verdict_ok: p999 < 200.0 && over == 0,
            warnings: Vec::new(),
        }
    }

    #[test]
    fn the_verdict_line_says_why() {
        let ok = report(50.0, 120.0, 0).verdict();
        assert!(ok.contains("can hold 1000 Hz"), "{ok}");
        let slow = report(450.0, 700.0, 0).verdict();
        assert!(
            slow.contains("cannot hold") && slow.contains("450.0 µs ≥ 200 µs"),
            "{slow}"
        );
        let stall = report(50.0, 30000.0, 3).verdict();
        assert!(
            stall.contains("cannot hold") && stall.contains("3 wake-ups one period") && !stall.contains("≥"),
            "{stall}"
        );
    }

    #[test]
    fn a_short_measurement_accounts_for_every_deadline() {
        let mut h = DurationHistogram::new();
        let c = measure(&mut h, 2000.0, 100);
        assert_eq!(c.wakeups + c.skipped, 100);
        assert_eq!(h.len(), c.wakeups);
        assert!(c.late_over_period <= c.wakeups);
    }
}
