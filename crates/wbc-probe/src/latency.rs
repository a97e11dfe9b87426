//! `wbc-probe latency`: timing of the control loop, live.
//!
//! Every figure except the probe's own receipt times comes from the controller's
//! [`Telemetry`], which carries the stamps the controller took during the tick:
//!
//! * sensor → torque published = `torque_publish_ns − state_stamp_ns`: from the moment the
//!   plant read its sensors to the moment the torque command computed from them was
//!   published;
//! * compute = `compute_end_ns − compute_start_ns`;
//! * loop period = `period_ns` (wake to wake), jitter = |period − nominal|;
//! * the controller's counters (deadline misses, rejected inputs, stale ticks).
//!
//! The probe also subscribes to the torque commands and measures sensor → probe receipt
//! = `monotonic_ns()` when the probe took the command − `state_stamp_ns`. The probe is
//! woken by the same torque event the plant waits on, so this is a close proxy of "sensor
//! to the moment the plant received it", plus the probe's own wake-up; the plant does not
//! publish its receipt time.
//!
//! Behind a robot bridge (`wbc-yarp bridge`), the bridge's own overhead comes from its
//! [`BridgeTiming`] on `{robot}/bridge/timing:o`, measured by the bridge:
//!
//! * bridge: sample → state = `state_published_ns − sample_arrival_ns`, from the robot's
//!   sample arriving in the bridge to the state's event;
//! * bridge: command → robot = `command_sent_ns − command_stamp_ns`, from the
//!   controller's publication of a command to the robot's torque write returning (once
//!   per command, counted by `command_state_seq`).
//!
//! A plant publishes no `BridgeTiming`: those rows then stay empty.
//!
//! The probe never slows the loop down: all channels overwrite their oldest sample when a
//! reader's queue is full (the telemetry queue holds 256 samples, so the probe polls at
//! least every few milliseconds), and lost samples are counted from sequence-number gaps.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use wbc_ipc::{
    bridge_timing, create_node, ground_truth, joint_state, monotonic_ns, telemetry, torque_command,
    torque_event, BridgeTiming, ChannelNames, GroundTruth, IpcError, JointState, SafeReason, Telemetry,
    TorqueCommand, FAULT_FELL, TORQUE_VALID,
};

use crate::stats::{DurationHistogram, Percentiles};
use crate::{controller_state_name, is_controlling, ProbeError, Stop};

/// How the live figures are shown while running.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Live {
    /// Redraw the table in place once a second (a terminal).
    Redraw,
    /// Print the final table only (a log file or a pipe).
    Final,
    /// Print nothing.
    Quiet,
}

/// What `latency` measures and for how long.
#[derive(Debug, Clone)]
pub struct LatencyOptions {
    /// Channel prefixes.
    pub names: ChannelNames,
    /// Stop after this long; `None`: until SIGINT/SIGTERM.
    pub duration: Option<Duration>,
    /// The controller's nominal loop period, the reference of the jitter.
    pub nominal_period: Duration,
    /// Write the JSON summary here at the end.
    pub json: Option<PathBuf>,
    /// Live display.
    pub live: Live,
    /// Include ticks in every controller state, not only blending and balancing.
    pub all_states: bool,
}

impl LatencyOptions {
    /// Defaults: 1 ms nominal period, no duration, no JSON, final table only.
    pub fn new(names: ChannelNames) -> Self {
        Self {
            names,
            duration: None,
            nominal_period: Duration::from_millis(1),
            json: None,
            live: Live::Final,
            all_states: false,
        }
    }
}

/// A monotonic counter of the controller, as seen during the probe's run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counter {
    /// Value in the first telemetry sample the probe saw.
    pub first: u64,
    /// Value in the last one.
    pub last: u64,
    /// `last − first`: what happened while the probe watched.
    pub increase: u64,
}

impl Counter {
    fn observe(&mut self, seen_before: bool, value: u64) {
        if !seen_before {
            self.first = value;
        }
        self.last = value;
        self.increase = value.saturating_sub(self.first);
    }
}

/// Traffic on one channel as the probe saw it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ChannelReport {
    /// Samples the probe received.
    pub received: u64,
    /// Samples the publisher sent that the probe missed (sequence-number gaps): the
    /// probe was too slow, the publisher was not affected.
    pub lost: u64,
    /// Publication rate, Hz, from the sequence numbers over the receipt times.
    pub rate_hz: f64,
}

/// The JSON summary of a `latency` run (`--json`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LatencyReport {
    /// Robot prefix watched.
    pub robot_prefix: String,
    /// Controller prefix watched.
    pub controller_prefix: String,
    /// Wall time the probe ran, s.
    pub duration_s: f64,
    /// Reference of the jitter, µs.
    pub nominal_period_us: f64,
    /// Which ticks the timing figures include: `"blending+balancing"` or `"all"`.
    pub ticks_included: String,
    /// Sensor read (state stamp) → torque command published, µs.
    pub sensor_to_torque_us: Percentiles,
    /// Sensor read → torque command taken by the probe, µs (a proxy of the plant's
    /// receipt; applied commands only).
    pub sensor_to_probe_us: Percentiles,
    /// Sensor read → joint state taken by the probe, µs (transport plus the probe's
    /// wake-up).
    pub state_to_probe_us: Percentiles,
    /// Controller compute time per tick, µs.
    pub compute_us: Percentiles,
    /// Loop period (wake to wake), µs.
    pub period_us: Percentiles,
    /// |period − nominal|, µs.
    pub jitter_us: Percentiles,
    /// A robot bridge's own time from a robot sample's arrival to its state's event, µs
    /// (its `BridgeTiming`; empty behind a plant).
    pub bridge_state_us: Percentiles,
    /// A robot bridge's own time from a command's publication to the robot's torque
    /// write returning, µs (empty behind a plant).
    pub bridge_command_us: Percentiles,
    /// Controller's deadline-miss counter.
    pub deadline_misses: Counter,
    /// Controller's rejected-input counter.
    pub rejected_inputs: Counter,
    /// Controller's stale-tick counter.
    pub stale_ticks: Counter,
    /// Controller's tick counter in the last telemetry sample.
    pub ticks: u64,
    /// Controller state in the last telemetry sample (`waiting`, `checking`, `blending`,
    /// `balancing`, `safe`; empty when no telemetry arrived).
    pub controller_state: String,
    /// OR of every `fault` bit seen in the joint states.
    pub plant_fault_bits_seen: u32,
    /// True when the ground truth or a joint state reported a fall.
    pub fell: bool,
    /// Per channel: `joint_state`, `torques`, `telemetry`, `ground_truth`,
    /// `bridge_timing`.
    pub channels: BTreeMap<String, ChannelReport>,
}

#[derive(Debug, Default)]
struct SeqTracker {
    report: ChannelReport,
    first: Option<(u64, u64)>,
    last: Option<(u64, u64)>,
}

impl SeqTracker {
    fn observe(&mut self, seq: u64, now_ns: u64) {
        self.report.received += 1;
        match self.last {
            Some((last, _)) if seq > last => self.report.lost += seq - last - 1,
            // A restarted publisher counts from the beginning again: restart the rate.
            Some((last, _)) if seq <= last => self.first = None,
            _ => {}
        }
        if self.first.is_none() {
            self.first = Some((seq, now_ns));
        }
        self.last = Some((seq, now_ns));
        if let (Some((s0, t0)), Some((s1, t1))) = (self.first, self.last) {
            if t1 > t0 && s1 > s0 {
                self.report.rate_hz = (s1 - s0) as f64 / ((t1 - t0) as f64 * 1e-9);
            }
        }
    }
}

/// One timing figure: the whole run, the current second and the last complete one.
#[derive(Debug, Default)]
struct Metric {
    total: DurationHistogram,
    window: DurationHistogram,
    previous: DurationHistogram,
}

impl Metric {
    fn record(&mut self, ns: u64) {
        self.total.record_ns(ns);
        self.window.record_ns(ns);
    }

    /// The current window, or the last complete one when the current has just begun.
    fn recent(&self) -> &DurationHistogram {
        if self.window.is_empty() {
            &self.previous
        } else {
            &self.window
        }
    }

    fn next_window(&mut self) {
        std::mem::swap(&mut self.window, &mut self.previous);
        self.window.reset();
    }
}

/// Accumulates everything `latency` reports; fed sample by sample, so that tests can
/// drive it without channels.
#[derive(Debug)]
pub struct LatencyStats {
    nominal_ns: u64,
    all_states: bool,
    sensor_to_torque: Metric,
    sensor_to_probe: Metric,
    state_to_probe: Metric,
    compute: Metric,
    period: Metric,
    jitter: Metric,
    bridge_state: Metric,
    bridge_command: Metric,
    /// `command_state_seq` of the last bridge command figure recorded.
    bridge_command_seq: u64,
    telemetry_seen: bool,
    deadline_misses: Counter,
    rejected_inputs: Counter,
    stale_ticks: Counter,
    ticks: u64,
    controller_state: Option<u32>,
    /// The controller's `Telemetry::fault` code in the last sample.
    controller_fault: u32,
    fault_bits: u32,
    fell: bool,
    state_seq: SeqTracker,
    torque_seq: SeqTracker,
    telemetry_seq: SeqTracker,
    truth_seq: SeqTracker,
    bridge_seq: SeqTracker,
}

impl LatencyStats {
    /// Empty statistics; `nominal_period` is the jitter's reference.
    pub fn new(nominal_period: Duration, all_states: bool) -> Self {
        Self {
            nominal_ns: u64::try_from(nominal_period.as_nanos()).unwrap_or(u64::MAX),
            all_states,
            sensor_to_torque: Metric::default(),
            sensor_to_probe: Metric::default(),
            state_to_probe: Metric::default(),
            compute: Metric::default(),
            period: Metric::default(),
            jitter: Metric::default(),
            bridge_state: Metric::default(),
            bridge_command: Metric::default(),
            bridge_command_seq: 0,
            telemetry_seen: false,
            deadline_misses: Counter::default(),
            rejected_inputs: Counter::default(),
            stale_ticks: Counter::default(),
            ticks: 0,
            controller_state: None,
            controller_fault: 0,
            fault_bits: 0,
            fell: false,
            state_seq: SeqTracker::default(),
            torque_seq: SeqTracker::default(),
            telemetry_seq: SeqTracker::default(),
            truth_seq: SeqTracker::default(),
            bridge_seq: SeqTracker::default(),
        }
    }

    /// One telemetry sample, received at `now_ns`.
    pub fn on_telemetry(&mut self, t: &Telemetry, now_ns: u64) {
        self.telemetry_seq.observe(t.header.seq, now_ns);
        let seen = self.telemetry_seen;
        self.deadline_misses.observe(seen, t.deadline_misses);
        self.rejected_inputs.observe(seen, t.rejected_inputs);
        self.stale_ticks.observe(seen, t.stale_ticks);
        self.telemetry_seen = true;
        self.ticks = t.ticks;
        self.controller_state = Some(t.controller_state);
        self.controller_fault = t.fault;
        if !(self.all_states || is_controlling(t.controller_state)) {
            return;
        }
        // A tick without a state (state_seq 0) or without a torque publication has no
        // sensor-to-torque latency; a stamp pair out of order would be a controller bug,
        // and is skipped rather than recorded as a huge unsigned difference.
        if t.state_seq != 0 && t.state_stamp_ns != 0 && t.torque_publish_ns >= t.state_stamp_ns {
            self.sensor_to_torque
                .record(t.torque_publish_ns - t.state_stamp_ns);
        }
        if t.compute_start_ns != 0 && t.compute_end_ns >= t.compute_start_ns {
            self.compute.record(t.compute_end_ns - t.compute_start_ns);
        }
        if t.period_ns != 0 {
            self.period.record(t.period_ns);
            self.jitter.record(t.period_ns.abs_diff(self.nominal_ns));
        }
    }

    /// One torque command, taken by the probe at `now_ns`.
    pub fn on_torque(&mut self, c: &TorqueCommand, now_ns: u64) {
        self.torque_seq.observe(c.header.seq, now_ns);
        let controlling = self.controller_state.is_some_and(is_controlling);
        if c.flags & TORQUE_VALID != 0
            && (self.all_states || controlling)
            && c.state_stamp_ns != 0
            && now_ns >= c.state_stamp_ns
        {
            self.sensor_to_probe.record(now_ns - c.state_stamp_ns);
        }
    }

    /// One joint state, taken by the probe at `now_ns`.
    pub fn on_state(&mut self, s: &JointState, now_ns: u64) {
        self.state_seq.observe(s.header.seq, now_ns);
        self.fault_bits |= s.fault;
        self.fell |= s.fault & FAULT_FELL != 0;
        if s.header.stamp_ns != 0 && now_ns >= s.header.stamp_ns {
            self.state_to_probe.record(now_ns - s.header.stamp_ns);
        }
    }

    /// One ground-truth sample, taken by the probe at `now_ns`.
    pub fn on_truth(&mut self, g: &GroundTruth, now_ns: u64) {
        self.truth_seq.observe(g.header.seq, now_ns);
        self.fell |= g.fell != 0;
    }

    /// One bridge timing sample, taken by the probe at `now_ns`. Every state's figure
    /// counts; a command's once (the bridge repeats the last one until the next).
    pub fn on_bridge(&mut self, b: &BridgeTiming, now_ns: u64) {
        self.bridge_seq.observe(b.header.seq, now_ns);
        if b.sample_arrival_ns != 0 && b.state_published_ns >= b.sample_arrival_ns {
            self.bridge_state
                .record(b.state_published_ns - b.sample_arrival_ns);
        }
        if b.command_state_seq != 0
            && b.command_state_seq != self.bridge_command_seq
            && b.command_sent_ns >= b.command_stamp_ns
            && b.command_stamp_ns != 0
        {
            self.bridge_command_seq = b.command_state_seq;
            self.bridge_command.record(b.command_sent_ns - b.command_stamp_ns);
        }
    }

    /// The summary so far.
    pub fn report(&self, names: &ChannelNames, duration: Duration) -> LatencyReport {
        let channels = [
            ("joint_state", &self.state_seq),
            ("torques", &self.torque_seq),
            ("telemetry", &self.telemetry_seq),
            ("ground_truth", &self.truth_seq),
            ("bridge_timing", &self.bridge_seq),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.report))
        .collect();
        LatencyReport {
            robot_prefix: names.robot().to_string(),
            controller_prefix: names.controller().to_string(),
            duration_s: duration.as_secs_f64(),
            nominal_period_us: self.nominal_ns as f64 / 1e3,
            ticks_included: if self.all_states {
                "all"
            } else {
                "blending+balancing"
            }
            .to_string(),
            sensor_to_torque_us: self.sensor_to_torque.total.percentiles(),
            sensor_to_probe_us: self.sensor_to_probe.total.percentiles(),
            state_to_probe_us: self.state_to_probe.total.percentiles(),
            compute_us: self.compute.total.percentiles(),
            period_us: self.period.total.percentiles(),
            jitter_us: self.jitter.total.percentiles(),
            bridge_state_us: self.bridge_state.total.percentiles(),
            bridge_command_us: self.bridge_command.total.percentiles(),
            deadline_misses: self.deadline_misses,
            rejected_inputs: self.rejected_inputs,
            stale_ticks: self.stale_ticks,
            ticks: self.ticks,
            controller_state: self
                .controller_state
                .map(controller_state_name)
                .unwrap_or_default(),
            plant_fault_bits_seen: self.fault_bits,
            fell: self.fell,
            channels,
        }
    }

    fn metrics(&self) -> [(&'static str, &Metric); 8] {
        [
            ("sensor -> torque published", &self.sensor_to_torque),
            ("sensor -> probe receipt", &self.sensor_to_probe),
            ("sensor -> state at probe", &self.state_to_probe),
            ("compute", &self.compute),
            ("loop period", &self.period),
            ("period jitter", &self.jitter),
            ("bridge: sample -> state", &self.bridge_state),
            ("bridge: command -> robot", &self.bridge_command),
        ]
    }

    /// The live table: whole-run percentiles plus the largest value of the last window.
    pub fn table(&self, names: &ChannelNames, elapsed: Duration) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let mut state = self
            .controller_state
            .map(controller_state_name)
            .unwrap_or_else(|| "no telemetry yet".into());
        if self.controller_fault != wbc_ipc::NO_FAULT {
            let _ = write!(state, " ({})", SafeReason::describe_code(self.controller_fault));
        }
        let _ = writeln!(
            s,
            "wbc-probe latency  robot {}  controller {}  t = {:.0} s  controller: {}  ticks {}",
            names.robot(),
            names.controller(),
            elapsed.as_secs_f64(),
            state,
            self.ticks
        );
        let _ = writeln!(
            s,
            "{:<28}{:>9}{:>10}{:>10}{:>10}{:>10}{:>10}",
            "µs", "count", "p50", "p99", "p99.9", "max", "max 1 s"
        );
        for (label, m) in self.metrics() {
            let p = m.total.percentiles();
            let w = m.recent().percentiles();
            let _ = writeln!(
                s,
                "{label:<28}{:>9}{:>10.1}{:>10.1}{:>10.1}{:>10.1}{:>10.1}",
                p.count, p.p50, p.p99, p.p999, p.max, w.max
            );
        }
        let _ = writeln!(
            s,
            "deadline misses {} (+{})   rejected inputs {} (+{})   stale ticks {} (+{})   plant faults {:#x}{}",
            self.deadline_misses.last,
            self.deadline_misses.increase,
            self.rejected_inputs.last,
            self.rejected_inputs.increase,
            self.stale_ticks.last,
            self.stale_ticks.increase,
            self.fault_bits,
            if self.fell { "   FELL" } else { "" }
        );
        let rate = |t: &SeqTracker| format!("{:.1} Hz (lost {})", t.report.rate_hz, t.report.lost);
        let _ = writeln!(
            s,
            "rates: state {}  torques {}  telemetry {}  ground truth {}  bridge timing {}",
            rate(&self.state_seq),
            rate(&self.torque_seq),
            rate(&self.telemetry_seq),
            rate(&self.truth_seq),
            rate(&self.bridge_seq)
        );
        s
    }

    fn reset_window(&mut self) {
        for m in [
            &mut self.sensor_to_torque,
            &mut self.sensor_to_probe,
            &mut self.state_to_probe,
            &mut self.compute,
            &mut self.period,
            &mut self.jitter,
            &mut self.bridge_state,
            &mut self.bridge_command,
        ] {
            m.next_window();
        }
    }
}

/// How long the probe sleeps between polls when no torque event wakes it. The telemetry
/// queue holds 256 samples (256 ms at 1 kHz); the state, torque and ground-truth queues
/// only 4, so the probe polls every millisecond to see most of them.
const POLL: Duration = Duration::from_millis(1);

/// Runs `latency` until the duration elapses or `stop` is set; writes the live table to
/// `out` and the JSON summary to `opts.json`.
pub fn run(opts: &LatencyOptions, stop: &Stop, out: &mut dyn Write) -> Result<LatencyReport, ProbeError> {
    let node = create_node("wbc-probe-latency")?;
    let names = &opts.names;
    let telemetry_rx = telemetry(&node, names)?.subscriber()?;
    let torque_rx = torque_command(&node, names)?.subscriber()?;
    let state_rx = joint_state(&node, names)?.subscriber()?;
    let truth_rx = ground_truth(&node, names)?.subscriber()?;
    let torque_wait = torque_event(&node, names)?.listener()?;
    let bridge_rx = bridge_timing(&node, names)?.subscriber()?;

    let mut stats = LatencyStats::new(opts.nominal_period, opts.all_states);
    let start = monotonic_ns();
    let mut next_refresh = start + 1_000_000_000;
    let mut drawn_lines = 0usize;
    loop {
        let now = monotonic_ns();
        let elapsed = Duration::from_nanos(now - start);
        if stop.requested() || opts.duration.is_some_and(|d| elapsed >= d) {
            break;
        }
        // Woken by the same event the plant waits on, so the receipt stamp is taken as
        // soon as the command exists; the timeout keeps the other queues drained when no
        // controller runs.
        match torque_wait.wait_timeout(POLL) {
            Ok(_) | Err(IpcError::Interrupted { .. }) => {}
            Err(e) => return Err(e.into()),
        }
        let now = monotonic_ns();
        // Telemetry first: it tells whether the controller is in charge, which decides
        // whether the torque commands of the same ticks count.
        telemetry_rx.for_each(|t| stats.on_telemetry(t, now))?;
        torque_rx.for_each(|c| stats.on_torque(c, now))?;
        state_rx.for_each(|s| stats.on_state(s, now))?;
        truth_rx.for_each(|g| stats.on_truth(g, now))?;
        bridge_rx.for_each(|b| stats.on_bridge(b, now))?;
        if now >= next_refresh {
            next_refresh += 1_000_000_000;
            if opts.live == Live::Redraw {
                drawn_lines = redraw(
                    out,
                    drawn_lines,
                    &stats.table(names, Duration::from_nanos(now - start)),
                );
            }
            stats.reset_window();
        }
    }
    let elapsed = Duration::from_nanos(monotonic_ns() - start);
    let report = stats.report(names, elapsed);
    match opts.live {
        Live::Redraw => {
            redraw(out, drawn_lines, &stats.table(names, elapsed));
        }
        Live::Final => {
            let _ = write!(out, "{}", stats.table(names, elapsed));
        }
        Live::Quiet => {}
    }
    if let Some(path) = &opts.json {
        write_json(path, &report)?;
    }
    Ok(report)
}

/// Replaces the previous table (its `lines` lines) with `table`; returns its line count.
fn redraw(out: &mut dyn Write, lines: usize, table: &str) -> usize {
    if lines > 0 {
        // Cursor to the start of the old table, then clear to the end of the screen.
        let _ = write!(out, "\x1b[{lines}F\x1b[J");
    }
    let _ = write!(out, "{table}");
    let _ = out.flush();
    table.lines().count()
}

/// Writes `value` as pretty JSON to `path`.
pub fn write_json<T: Serialize>(path: &std::path::Path, value: &T) -> Result<(), ProbeError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| ProbeError::file(path, e))?;
    std::fs::write(path, text + "\n").map_err(|e| ProbeError::file(path, format!("cannot write: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use wbc_ipc::ControllerState;

    fn tick(
        seq: u64,
        state: ControllerState,
        stamp: u64,
        latency: u64,
        compute: u64,
        period: u64,
    ) -> Telemetry {
        Telemetry {
            header: wbc_ipc::Header::new(seq, stamp + latency, 0),
            state_seq: seq,
            state_stamp_ns: stamp,
            compute_start_ns: stamp + 1_000,
            compute_end_ns: stamp + 1_000 + compute,
            torque_publish_ns: stamp + latency,
            period_ns: period,
            controller_state: state as u32,
            ticks: seq,
            deadline_misses: seq / 10,
            ..Telemetry::zeroed()
        }
    }

    #[test]
    fn only_controlling_ticks_count_by_default() {
        let mut s = LatencyStats::new(Duration::from_micros(1000), false);
        s.on_telemetry(
            &tick(1, ControllerState::Checking, 1_000_000, 999_000, 5_000, 1_000_000),
            0,
        );
        for k in 2..=11 {
            s.on_telemetry(
                &tick(
                    k,
                    ControllerState::Balancing,
                    k * 1_000_000,
                    40_000,
                    20_000,
                    1_000_000 + 3_000,
                ),
                0,
            );
        }
        let r = s.report(&ChannelNames::default(), Duration::from_secs(1));
        assert_eq!(r.sensor_to_torque_us.count, 10);
        assert!((r.sensor_to_torque_us.max - 40.0).abs() < 0.05);
        assert!((r.compute_us.p50 - 20.0).abs() < 0.05);
        assert!((r.jitter_us.max - 3.0).abs() < 0.01);
        assert_eq!(
            r.deadline_misses,
            Counter {
                first: 0,
                last: 1,
                increase: 1
            }
        );
        assert_eq!(r.controller_state, "balancing");
        assert_eq!(r.channels["telemetry"].received, 11);
    }

    #[test]
    fn sequence_gaps_count_as_lost_and_give_the_rate() {
        let mut t = SeqTracker::default();
        for (seq, ns) in [(1, 0), (2, 1_000_000), (5, 4_000_000), (6, 5_000_000)] {
            t.observe(seq, ns);
        }
        assert_eq!(t.report.received, 4);
        assert_eq!(t.report.lost, 2);
        assert!((t.report.rate_hz - 1000.0).abs() < 1e-9);
    }

    #[test]
    fn a_bridge_state_counts_every_time_and_its_command_once() {
        let mut s = LatencyStats::new(Duration::from_millis(10), false);
        let timing = |seq: u64, command_state_seq: u64| BridgeTiming {
            header: wbc_ipc::Header::new(seq, seq * 10_000_000 + 60_000, 0),
            sample_arrival_ns: seq * 10_000_000,
            state_published_ns: seq * 10_000_000 + 40_000 + seq * 1_000,
            command_state_seq,
            command_stamp_ns: command_state_seq * 10_000_000 + 2_000_000,
            command_sent_ns: command_state_seq * 10_000_000 + 2_070_000,
        };
        // States 1–4; a command answering state 1 is repeated with states 2 and 3 (the
        // bridge carries its last one), then state 3's arrives.
        for (seq, cmd) in [(1, 0), (2, 1), (3, 1), (4, 3)] {
            s.on_bridge(&timing(seq, cmd), 0);
        }
        let r = s.report(&ChannelNames::default(), Duration::from_secs(1));
        assert_eq!(r.bridge_state_us.count, 4);
        assert!(
            (r.bridge_state_us.max - 44.0).abs() < 0.05,
            "{:?}",
            r.bridge_state_us
        );
        assert_eq!(r.bridge_command_us.count, 2);
        assert!(
            (r.bridge_command_us.max - 70.0).abs() < 0.05,
            "{:?}",
            r.bridge_command_us
        );
        assert_eq!(r.channels["bridge_timing"].received, 4);
        // Behind a plant nothing is published: the rows stay empty.
        let plain = LatencyStats::new(Duration::from_millis(1), false)
            .report(&ChannelNames::default(), Duration::from_secs(1));
        assert_eq!(plain.bridge_state_us.count, 0);
    }
}
