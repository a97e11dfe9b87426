//! `wbc-probe record`: the controller's telemetry, joined with the simulator's ground truth
//! of the same tick, to CSV.
//!
//! One row per telemetry sample (one per controller tick), in the order the controller
//! published them. The ground truth of the state the tick used (`GroundTruth::header.seq
//! == Telemetry::state_seq`) fills the `gt_*` columns; without a simulator (a real robot)
//! or when the probe missed that sample, they are empty and `gt` is 0.
//!
//! The header is fixed: the same columns in the same order for every recording
//! ([`columns`], in [`crate::record_columns`]), so scripts can rely on names. A sidecar `NAME.meta.json` holds the column
//! descriptions with units, the joint names of the `tau_*` columns and the run's counts.

use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use wbc_ipc::{
    create_node, ft_measure, ground_truth, joint_info, joint_state, monotonic_ns, state_event, telemetry,
    torque_command, Channel, ChannelNames, FtMeasure, FtSensor, GroundTruth, IpcError, IpcNode, JointInfo,
    JointState, Rx, Telemetry, TorqueCommand,
};

pub use crate::record_columns::{columns, columns_markdown, Column};
use crate::record_columns::{emit_row, RowWriter, TimeBase};
use crate::record_mcap::{McapCounts, McapMeta, McapThread, Sample};
use crate::{ProbeError, Stop};

/// Writes recordings: the header on creation, then one line per row.
pub struct CsvRecorder<W: Write> {
    out: W,
    base: TimeBase,
    line: String,
    rows: u64,
    rows_with_truth: u64,
}

impl<W: Write> CsvRecorder<W> {
    /// Writes the header to `out`.
    pub fn new(mut out: W) -> std::io::Result<Self> {
        let header: Vec<String> = columns().into_iter().map(|c| c.name).collect();
        writeln!(out, "{}", header.join(","))?;
        Ok(Self {
            out,
            base: TimeBase::default(),
            line: String::with_capacity(4096),
            rows: 0,
            rows_with_truth: 0,
        })
    }

    /// Writes one row.
    pub fn write(&mut self, t: &Telemetry, gt: Option<&GroundTruth>) -> std::io::Result<()> {
        if self.base.first_wake_ns.is_none() && t.wake_ns != 0 {
            self.base.first_wake_ns = Some(t.wake_ns);
        }
        if self.base.first_state_stamp_ns.is_none() && t.state_seq != 0 && t.state_stamp_ns != 0 {
            self.base.first_state_stamp_ns = Some(t.state_stamp_ns);
        }
        self.line.clear();
        emit_row(
            &mut RowWriter {
                line: &mut self.line,
                first: true,
            },
            t,
            gt,
            &self.base,
        );
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())?;
        self.rows += 1;
        self.rows_with_truth += u64::from(gt.is_some());
        Ok(())
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Rows with the ground truth filled in.
    pub fn rows_with_truth(&self) -> u64 {
        self.rows_with_truth
    }

    /// Flushes and returns the writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// The sidecar of a recording (`NAME.meta.json`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RecordingMeta {
    /// `"wbc-probe recording v1"`.
    pub format: String,
    /// Robot prefix recorded.
    pub robot_prefix: String,
    /// Controller prefix recorded.
    pub controller_prefix: String,
    /// The plant's advertised joint names: `tau_i` is `joint_names[i]`; empty when the
    /// probe saw no joint description.
    pub joint_names: Vec<String>,
    /// Rows written.
    pub rows: u64,
    /// Rows with ground truth.
    pub rows_with_ground_truth: u64,
    /// Telemetry samples the probe missed (sequence gaps): rows that are not in the file.
    pub telemetry_lost: u64,
    /// Every column, with unit and meaning.
    pub columns: Vec<Column>,
}

/// The format tag of [`RecordingMeta::format`].
pub const FORMAT: &str = "wbc-probe recording v1";

/// `rec.csv` → `rec.meta.json`.
pub fn meta_path(csv: &Path) -> PathBuf {
    csv.with_extension("meta.json")
}

/// The file format of `record --out`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Telemetry joined with ground truth, one row per tick, and a `.meta.json` sidecar.
    Csv,
    /// Every channel, protobuf messages in zstd chunks ([`crate::record_mcap`]).
    Mcap,
}

impl Format {
    /// `mcap` for a path ending in `.mcap`, else `csv`.
    pub fn from_path(p: &Path) -> Self {
        if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("mcap")) {
            Self::Mcap
        } else {
            Self::Csv
        }
    }
}

/// What `record` does.
#[derive(Debug, Clone)]
pub struct RecordOptions {
    /// Channel prefixes.
    pub names: ChannelNames,
    /// The file to write, in `format`.
    pub out: PathBuf,
    /// Stop after this long; `None`: until SIGINT/SIGTERM.
    pub duration: Option<Duration>,
    /// The format of `out`.
    pub format: Format,
    /// An MCAP recording written beside a CSV one, from the same subscriptions.
    pub mcap: Option<PathBuf>,
    /// The robot's URDF, attached to an MCAP recording.
    pub urdf: Option<PathBuf>,
}

impl RecordOptions {
    /// A CSV recording to `out`.
    pub fn csv(names: ChannelNames, out: PathBuf, duration: Option<Duration>) -> Self {
        Self {
            names,
            out,
            duration,
            format: Format::Csv,
            mcap: None,
            urdf: None,
        }
    }

    /// The MCAP file to write, if any.
    pub fn mcap_path(&self) -> Option<&Path> {
        match self.format {
            Format::Mcap => Some(&self.out),
            Format::Csv => self.mcap.as_deref(),
        }
    }
}

/// Counts of a finished recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordReport {
    /// CSV rows written (0 for an MCAP-only recording).
    pub rows: u64,
    /// Rows with ground truth.
    pub rows_with_ground_truth: u64,
    /// Telemetry samples missed.
    pub telemetry_lost: u64,
    /// Messages per MCAP topic, when an MCAP file was written.
    pub mcap: Option<McapCounts>,
    /// Samples missed per MCAP topic (sequence gaps).
    pub mcap_lost: BTreeMap<String, u64>,
}

/// How long a telemetry row waits for the ground truth of its state before it is written
/// without. The plant publishes the ground truth before it notifies the state, so it is
/// normally there before the controller's telemetry; the wait only covers the probe being
/// scheduled late.
const TRUTH_WAIT_NS: u64 = 50_000_000;
/// Ground-truth samples kept for joining, by `seq` modulo this.
const TRUTH_RING: usize = 1024;

/// Sequence-gap counter of one channel.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Gaps {
    last: Option<u64>,
    /// Samples missed between two received ones.
    pub(crate) lost: u64,
}

impl Gaps {
    pub(crate) fn see(&mut self, seq: u64) {
        if let Some(last) = self.last {
            self.lost += seq.saturating_sub(last + 1);
        }
        self.last = Some(seq);
    }
}

/// The channels every MCAP recording takes beyond what the CSV needs: joint states, F/T
/// and torques, each with its gap counter.
struct ExtraChannels {
    state_rx: Rx<JointState>,
    ft_rx: Vec<(FtSensor, Rx<FtMeasure>)>,
    torque_rx: Rx<TorqueCommand>,
    gaps: [Gaps; 6],
}

impl ExtraChannels {
    fn open(node: &IpcNode, names: &ChannelNames) -> Result<Self, ProbeError> {
        let mut ft_rx = Vec::new();
        for s in FtSensor::ALL {
            ft_rx.push((s, ft_measure(node, names, s)?.subscriber()?));
        }
        Ok(Self {
            state_rx: joint_state(node, names)?.subscriber()?,
            ft_rx,
            torque_rx: torque_command(node, names)?.subscriber()?,
            gaps: [Gaps::default(); 6],
        })
    }

    /// Hands every pending sample to `mcap`.
    fn drain(&mut self, mcap: &McapThread) -> Result<(), ProbeError> {
        let gaps = &mut self.gaps;
        self.state_rx.for_each(|m| {
            gaps[0].see(m.header.seq);
            mcap.send(Sample::State(Box::new(*m)));
        })?;
        for (k, (sensor, rx)) in self.ft_rx.iter().enumerate() {
            rx.for_each(|m| {
                gaps[1 + k].see(m.header.seq);
                mcap.send(Sample::Ft(*sensor, *m));
            })?;
        }
        self.torque_rx.for_each(|m| {
            gaps[5].see(m.header.seq);
            mcap.send(Sample::Torques(Box::new(*m)));
        })?;
        Ok(())
    }

    fn lost(&self, names: &ChannelNames, out: &mut BTreeMap<String, u64>) {
        let mut put = |c: Channel, g: &Gaps| {
            out.insert(names.service_name(c), g.lost);
        };
        put(Channel::JointState, &self.gaps[0]);
        for (k, (sensor, _)) in self.ft_rx.iter().enumerate() {
            put(Channel::Ft(*sensor), &self.gaps[1 + k]);
        }
        put(Channel::Torques, &self.gaps[5]);
    }
}

/// Records until the duration elapses or `stop` is set; writes the CSV and its sidecar,
/// and/or the MCAP file.
pub fn run(opts: &RecordOptions, stop: &Stop) -> Result<RecordReport, ProbeError> {
    let mut rec = match opts.format {
        Format::Csv => Some(create_csv(&opts.out)?),
        Format::Mcap => None,
    };
    let names = &opts.names;
    let mcap = match opts.mcap_path() {
        Some(p) => Some(McapThread::start(p, names, opts.urdf.as_deref())?),
        None => None,
    };

    let node = create_node("wbc-probe-record")?;
    let telemetry_rx = telemetry(&node, names)?.subscriber()?;
    let truth_rx = ground_truth(&node, names)?.subscriber()?;
    let info_rx = joint_info(&node, names)?.subscriber()?;
    let mut extra = match &mcap {
        Some(_) => Some(ExtraChannels::open(&node, names)?),
        None => None,
    };
    // Woken once per plant tick, right after the plant published the tick's ground truth:
    // the queues (256 samples) are drained in small batches, long before they overflow.
    let state_wait = state_event(&node, names)?.listener()?;

    let mut truth: Vec<Option<GroundTruth>> = vec![None; TRUTH_RING];
    let mut pending: VecDeque<(u64, Telemetry)> = VecDeque::new();
    let mut info = JointInfo::zeroed();
    let mut have_info = false;
    let mut tele_gaps = Gaps::default();
    let mut truth_gaps = Gaps::default();
    let start = monotonic_ns();
    let io_err = |e: std::io::Error| ProbeError::file(&opts.out, e);
    loop {
        let now = monotonic_ns();
        let done = stop.requested()
            || opts
                .duration
                .is_some_and(|d| Duration::from_nanos(now - start) >= d);
        match state_wait.wait_timeout(Duration::from_millis(1)) {
            Ok(_) | Err(IpcError::Interrupted { .. }) => {}
            Err(e) => return Err(e.into()),
        }
        let now = monotonic_ns();
        info_rx.for_each(|i| {
            info = *i;
            have_info = true;
            if let Some(m) = &mcap {
                m.send(Sample::Info(Box::new(*i)));
            }
        })?;
        truth_rx.for_each(|g| {
            truth_gaps.see(g.header.seq);
            truth[(g.header.seq % TRUTH_RING as u64) as usize] = Some(*g);
            if let Some(m) = &mcap {
                m.send(Sample::Truth(Box::new(*g)));
            }
        })?;
        telemetry_rx.for_each(|t| {
            tele_gaps.see(t.header.seq);
            if rec.is_some() {
                pending.push_back((now, *t));
            }
            if let Some(m) = &mcap {
                m.send(Sample::Telemetry(Box::new(*t)));
            }
        })?;
        if let (Some(x), Some(m)) = (&mut extra, &mcap) {
            x.drain(m)?;
        }
        // Rows leave in publication order: the oldest waits for its ground truth (or
        // gives up), the others wait behind it.
        if let Some(rec) = &mut rec {
            while let Some((received, t)) = pending.front() {
                let slot =
                    truth[(t.state_seq % TRUTH_RING as u64) as usize].filter(|g| g.header.seq == t.state_seq);
                let no_state = t.state_seq == 0;
                if slot.is_some() || no_state || done || now.saturating_sub(*received) > TRUTH_WAIT_NS {
                    rec.write(t, slot.as_ref()).map_err(io_err)?;
                    pending.pop_front();
                } else {
                    break;
                }
            }
        }
        if done {
            break;
        }
    }
    let joint_names: Vec<String> = if have_info {
        info.names().map(str::to_string).collect()
    } else {
        Vec::new()
    };
    let lost = Lost {
        telemetry: tele_gaps.lost,
        truth: truth_gaps.lost,
        extra: extra.as_ref(),
    };
    finish(opts, rec, mcap, lost, joint_names)
}

/// The CSV file of `out`, its header written.
fn create_csv(out: &Path) -> Result<CsvRecorder<BufWriter<File>>, ProbeError> {
    let file = File::create(out).map_err(|e| ProbeError::file(out, format!("cannot create: {e}")))?;
    CsvRecorder::new(BufWriter::with_capacity(1 << 20, file)).map_err(|e| ProbeError::file(out, e))
}

/// The samples a recording missed, per channel.
struct Lost<'a> {
    telemetry: u64,
    truth: u64,
    /// The MCAP recording's other channels.
    extra: Option<&'a ExtraChannels>,
}

/// Closes the MCAP file and the CSV (writing its sidecar); the recording's counts.
fn finish(
    opts: &RecordOptions,
    rec: Option<CsvRecorder<BufWriter<File>>>,
    mcap: Option<McapThread>,
    lost: Lost,
    joint_names: Vec<String>,
) -> Result<RecordReport, ProbeError> {
    let names = &opts.names;
    let mut report = RecordReport {
        rows: 0,
        rows_with_ground_truth: 0,
        telemetry_lost: lost.telemetry,
        mcap: None,
        mcap_lost: BTreeMap::new(),
    };
    if let Some(mcap) = mcap {
        let out = &mut report.mcap_lost;
        out.insert(names.service_name(Channel::Telemetry), lost.telemetry);
        out.insert(names.service_name(Channel::GroundTruth), lost.truth);
        if let Some(x) = lost.extra {
            x.lost(names, out);
        }
        let meta = McapMeta {
            joint_names: joint_names.clone(),
            lost: out.clone(),
        };
        report.mcap = Some(mcap.finish(meta)?);
    }
    if let Some(rec) = rec {
        report.rows = rec.rows();
        report.rows_with_ground_truth = rec.rows_with_truth();
        rec.finish().map_err(|e| ProbeError::file(&opts.out, e))?;
        let meta = RecordingMeta {
            format: FORMAT.to_string(),
            robot_prefix: names.robot().to_string(),
            controller_prefix: names.controller().to_string(),
            joint_names,
            rows: report.rows,
            rows_with_ground_truth: report.rows_with_ground_truth,
            telemetry_lost: report.telemetry_lost,
            columns: columns(),
        };
        crate::latency::write_json(&meta_path(&opts.out), &meta)?;
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_and_rows_have_the_same_columns() {
        let cols = columns();
        let mut names: Vec<&str> = cols.iter().map(|c| c.name.as_str()).collect();
        let n = names.len();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), n, "duplicate column names");

        let mut rec = CsvRecorder::new(Vec::new()).unwrap();
        let t = Telemetry {
            state_seq: 3,
            n: 2,
            ..Telemetry::zeroed()
        };
        rec.write(&t, None).unwrap();
        rec.write(&t, Some(&GroundTruth::zeroed())).unwrap();
        let text = String::from_utf8(rec.finish().unwrap()).unwrap();
        for line in text.lines() {
            assert_eq!(line.split(',').count(), n, "{line}");
        }
    }
}
