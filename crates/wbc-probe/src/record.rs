//! `wbc-probe record`: the controller's telemetry, joined with the simulator's ground truth
//! of the same tick, to CSV.
//!
//! One row per telemetry sample (one per controller tick), in the order the controller
//! published them. The ground truth of the state the tick used (`GroundTruth::header.seq
//! == Telemetry::state_seq`) fills the `gt_*` columns; without a simulator (a real robot)
//! or when the probe missed that sample, they are empty and `gt` is 0.
//!
//! The header is fixed: the same columns in the same order for every recording
//! ([`columns`]), so scripts can rely on names. A sidecar `NAME.meta.json` holds the column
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
    JointState, Rx, Telemetry, TorqueCommand, MAX_JOINTS, SWING_LEFT, SWING_RIGHT,
};

use crate::record_mcap::{McapCounts, McapMeta, McapThread, Sample};
use crate::{ProbeError, Stop};

/// One CSV column: name, unit and meaning.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Column {
    /// Header name.
    pub name: String,
    /// Unit (`1` for counts, flags and enumerations).
    pub unit: String,
    /// What the value is.
    pub description: String,
}

/// A cell.
#[derive(Debug, Clone, Copy)]
enum Value {
    U(u64),
    F(f64),
    Empty,
}

/// Receives the fields of one row, in order. The header and the rows come from the same
/// function ([`emit_row`]), so they cannot disagree.
trait Sink {
    fn field(&mut self, name: &str, unit: &str, description: &str, value: Value);
}

/// Time bases of a recording, fixed by its first rows.
#[derive(Debug, Clone, Copy, Default)]
struct TimeBase {
    first_wake_ns: Option<u64>,
    first_state_stamp_ns: Option<u64>,
}

const AXES: [&str; 3] = ["x", "y", "z"];
const WRENCH: [&str; 6] = ["fx", "fy", "fz", "tx", "ty", "tz"];
const FEET: [&str; 2] = ["l", "r"];

fn ns_to_us(a: u64, b: u64) -> Value {
    // A later stamp before an earlier one, or a missing stamp, is no duration.
    if a == 0 || b < a {
        Value::Empty
    } else {
        Value::F((b - a) as f64 / 1e3)
    }
}

fn emit_row(sink: &mut dyn Sink, t: &Telemetry, gt: Option<&GroundTruth>, base: &TimeBase) {
    let has_state = t.state_seq != 0;
    let time = if !has_state {
        Value::Empty
    } else if t.state_sim_time_ns != 0 {
        Value::F(t.state_sim_time_ns as f64 * 1e-9)
    } else {
        match base.first_state_stamp_ns {
            Some(t0) if t.state_stamp_ns >= t0 => Value::F((t.state_stamp_ns - t0) as f64 * 1e-9),
            _ => Value::Empty,
        }
    };
    sink.field(
        "t_s",
        "s",
        "time of the state the tick used: the simulated time when the plant provides one, else its \
         CLOCK_MONOTONIC stamp since the first recorded state; empty for ticks without a state",
        time,
    );
    let wall = match base.first_wake_ns {
        Some(w0) if t.wake_ns >= w0 => Value::F((t.wake_ns - w0) as f64 * 1e-9),
        _ => Value::Empty,
    };
    sink.field(
        "wall_s",
        "s",
        "controller wake-up time since the first recorded row",
        wall,
    );
    sink.field(
        "seq",
        "1",
        "telemetry sequence number (the controller's)",
        Value::U(t.header.seq),
    );
    sink.field(
        "state_seq",
        "1",
        "sequence number of the joint state the tick used (0: none)",
        Value::U(t.state_seq),
    );
    sink.field(
        "state_stamp_ns",
        "ns",
        "CLOCK_MONOTONIC stamp of that state (sensor read)",
        Value::U(t.state_stamp_ns),
    );
    sink.field(
        "state_sim_time_ns",
        "ns",
        "simulated time of that state (0 on hardware)",
        Value::U(t.state_sim_time_ns),
    );
    sink.field(
        "wake_ns",
        "ns",
        "CLOCK_MONOTONIC time the controller woke for the tick",
        Value::U(t.wake_ns),
    );
    sink.field(
        "compute_start_ns",
        "ns",
        "CLOCK_MONOTONIC start of the computation",
        Value::U(t.compute_start_ns),
    );
    sink.field(
        "compute_end_ns",
        "ns",
        "CLOCK_MONOTONIC end of the computation",
        Value::U(t.compute_end_ns),
    );
    sink.field(
        "torque_publish_ns",
        "ns",
        "CLOCK_MONOTONIC time the torque command was published (0: none)",
        Value::U(t.torque_publish_ns),
    );
    let latency = if has_state && t.torque_publish_ns != 0 {
        ns_to_us(t.state_stamp_ns, t.torque_publish_ns)
    } else {
        Value::Empty
    };
    sink.field(
        "latency_us",
        "µs",
        "sensor to torque published: torque_publish_ns − state_stamp_ns",
        latency,
    );
    sink.field(
        "compute_us",
        "µs",
        "compute_end_ns − compute_start_ns",
        ns_to_us(t.compute_start_ns, t.compute_end_ns),
    );
    let period = if t.period_ns == 0 {
        Value::Empty
    } else {
        Value::F(t.period_ns as f64 / 1e3)
    };
    sink.field("period_us", "µs", "loop period, wake to wake", period);
    sink.field(
        "deadline_misses",
        "1",
        "controller's deadline-miss counter",
        Value::U(t.deadline_misses),
    );
    sink.field(
        "rejected_inputs",
        "1",
        "controller's rejected-input counter",
        Value::U(t.rejected_inputs),
    );
    sink.field(
        "stale_ticks",
        "1",
        "controller's stale-input tick counter",
        Value::U(t.stale_ticks),
    );
    sink.field("ticks", "1", "controller's tick counter", Value::U(t.ticks));
    sink.field(
        "controller_state",
        "1",
        "0 waiting, 1 checking, 2 blending, 3 balancing, 4 safe",
        Value::U(u64::from(t.controller_state)),
    );
    sink.field(
        "fault",
        "1",
        "controller's safe reason (wbc_ipc::SafeReason code, 0 while not safe)",
        Value::U(u64::from(t.fault)),
    );
    sink.field(
        "law_flags",
        "1",
        "where the law saturated: 1 a torque, 2 a CoP of f*, 4 load all on the left foot, 8 on the right, \
         16 a friction row active, 32 the momentum rate infeasible",
        Value::U(u64::from(t.law_flags)),
    );
    sink.field(
        "blend",
        "1",
        "blend factor from the plant's position control (0) to the law's torques (1)",
        Value::F(t.blend),
    );
    let vec3 = |sink: &mut dyn Sink, stem: &str, unit: &str, what: &str, v: &[f64; 3]| {
        for (k, a) in AXES.iter().enumerate() {
            sink.field(
                &format!("{stem}_{a}"),
                unit,
                &format!("{what}, world {a}"),
                Value::F(v[k]),
            );
        }
    };
    vec3(sink, "com", "m", "controller's centre-of-mass estimate", &t.com);
    vec3(sink, "com_ref", "m", "centre-of-mass reference", &t.com_ref);
    vec3(
        sink,
        "com_vel",
        "m/s",
        "controller's centre-of-mass velocity estimate",
        &t.com_vel,
    );
    let six = |sink: &mut dyn Sink, stem: &str, units: [&str; 2], what: &str, v: &[f64]| {
        for (k, c) in ["lx", "ly", "lz", "ax", "ay", "az"].iter().enumerate() {
            let unit = units[k / 3];
            let part = if k < 3 { "linear" } else { "angular" };
            sink.field(
                &format!("{stem}_{c}"),
                unit,
                &format!("{what}, {part}, world {}", AXES[k % 3]),
                Value::F(v[k]),
            );
        }
    };
    six(
        sink,
        "momentum",
        ["kg·m/s", "kg·m²/s"],
        "centroidal momentum about the CoM",
        &t.momentum,
    );
    six(
        sink,
        "momentum_rate_ref",
        ["N", "N·m"],
        "desired rate of change of the centroidal momentum",
        &t.momentum_rate_ref,
    );
    let wrenches = |sink: &mut dyn Sink, stem: &str, what: &str, v: &[f64; 12]| {
        for (f, foot) in FEET.iter().enumerate() {
            for (k, c) in WRENCH.iter().enumerate() {
                let unit = if k < 3 { "N" } else { "N·m" };
                sink.field(
                    &format!("{stem}_{foot}_{c}"),
                    unit,
                    &format!(
                        "{what}, {} foot, at the sole origin, world axes",
                        if f == 0 { "left" } else { "right" }
                    ),
                    Value::F(v[6 * f + k]),
                );
            }
        }
    };
    wrenches(sink, "wrench_ref", "desired contact wrench", &t.wrench_ref);
    wrenches(
        sink,
        "wrench_meas",
        "measured contact wrench (from the foot F/T sensors)",
        &t.wrench_meas,
    );
    for (f, foot) in FEET.iter().enumerate() {
        for (k, a) in AXES[..2].iter().enumerate() {
            sink.field(
                &format!("cop_{foot}_{a}"),
                "m",
                &format!("centre of pressure, sole frame {a}"),
                Value::F(t.cop[2 * f + k]),
            );
        }
    }
    sink.field(
        "n",
        "1",
        "number of valid tau_* columns",
        Value::U(u64::from(t.n)),
    );
    let n = (t.n as usize).min(MAX_JOINTS);
    for i in 0..MAX_JOINTS {
        let v = if i < n { Value::F(t.tau[i]) } else { Value::Empty };
        sink.field(
            &format!("tau_{i}"),
            "N·m",
            "commanded torque of the plant's joint i (names in the .meta.json)",
            v,
        );
    }
    plan_columns(sink, t);

    let g = |f: &dyn Fn(&GroundTruth) -> f64| gt.map_or(Value::Empty, |g| Value::F(f(g)));
    sink.field(
        "gt",
        "1",
        "1 when the ground truth of the tick's state is in the gt_* columns",
        Value::U(u64::from(gt.is_some())),
    );
    for (k, a) in AXES.iter().enumerate() {
        sink.field(
            &format!("gt_base_{a}"),
            "m",
            &format!("true base position, world {a}"),
            g(&|g| g.base_position[k]),
        );
    }
    for (k, a) in ["x", "y", "z", "w"].iter().enumerate() {
        sink.field(
            &format!("gt_base_q{a}"),
            "1",
            "true base orientation quaternion",
            g(&|g| g.base_orientation_xyzw[k]),
        );
    }
    for (k, c) in ["vx", "vy", "vz", "wx", "wy", "wz"].iter().enumerate() {
        let unit = if k < 3 { "m/s" } else { "rad/s" };
        sink.field(
            &format!("gt_base_{c}"),
            unit,
            "true base velocity (mixed: base origin, world axes)",
            g(&|g| g.base_velocity[k]),
        );
    }
    for (k, a) in AXES.iter().enumerate() {
        sink.field(
            &format!("gt_com_{a}"),
            "m",
            &format!("true centre of mass, world {a}"),
            g(&|g| g.com[k]),
        );
    }
    for (k, a) in AXES.iter().enumerate() {
        sink.field(
            &format!("gt_com_v{a}"),
            "m/s",
            "true centre-of-mass velocity",
            g(&|g| g.com_velocity[k]),
        );
    }
    for (f, foot) in FEET.iter().enumerate() {
        for (k, c) in WRENCH.iter().enumerate() {
            let unit = if k < 3 { "N" } else { "N·m" };
            sink.field(
                &format!("gt_wrench_{foot}_{c}"),
                unit,
                "true contact wrench, at the sole origin, world axes",
                g(&|g| g.contact_wrench[6 * f + k]),
            );
        }
    }
    for (f, foot) in FEET.iter().enumerate() {
        for (k, a) in AXES.iter().enumerate() {
            sink.field(
                &format!("gt_sole_{foot}_{a}"),
                "m",
                "true sole origin position, world",
                g(&|g| g.sole_position[3 * f + k]),
            );
        }
    }
    for (f, foot) in FEET.iter().enumerate() {
        sink.field(
            &format!("gt_contacts_{foot}"),
            "1",
            "number of sole corners in contact",
            gt.map_or(Value::Empty, |g| Value::U(u64::from(g.contact_points_active[f]))),
        );
    }
    for (k, c) in WRENCH.iter().enumerate() {
        let unit = if k < 3 { "N" } else { "N·m" };
        sink.field(
            &format!("gt_ext_{c}"),
            unit,
            "external (push) wrench applied now, world axes",
            g(&|g| g.external_wrench[k]),
        );
    }
    sink.field(
        "gt_fell",
        "1",
        "1 when the simulator considers the robot fallen",
        gt.map_or(Value::Empty, |g| Value::U(u64::from(g.fell))),
    );
}

/// The contact plan's and the estimator's columns (Telemetry v3).
fn plan_columns(sink: &mut dyn Sink, t: &Telemetry) {
    sink.field(
        "contact_flags",
        "1",
        "the law's contact set and the step's swing foot: 1 left in contact, 2 right in contact, \
         4 left is the swing foot, 8 right is",
        Value::U(u64::from(t.contact_flags)),
    );
    sink.field(
        "phase",
        "1",
        "contact plan phase: 0 double_support, 1 shift_com, 2 unload, 3 lift, 4 single_support, \
         5 lower, 6 reload, 7 shift_back",
        Value::U(u64::from(t.phase)),
    );
    sink.field(
        "step",
        "1",
        "contact plan step under way, from 1 (0 before the first)",
        Value::U(u64::from(t.step)),
    );
    sink.field(
        "plan_events",
        "1",
        "contact plan events: 1 touch-down this tick, 2 the step's touch-down early, 4 late, \
         8 the step abandoned (no unload in time)",
        Value::U(u64::from(t.plan_events)),
    );
    sink.field(
        "estimator_flags",
        "1",
        "base estimator: 1 IMU used, 2 tilt from the IMU, 4 anchored to the right foot, 8 / 16 \
         left / right in contact, 32 / 64 left / right not flat",
        Value::U(u64::from(t.estimator_flags)),
    );
    for (f, foot) in FEET.iter().enumerate() {
        sink.field(
            &format!("normal_force_ceiling_{foot}"),
            "N",
            "upper bound of the foot's normal force in the distribution",
            Value::F(t.normal_force_ceiling[f]),
        );
    }
    let swinging = t.contact_flags & (SWING_LEFT | SWING_RIGHT) != 0;
    for (k, a) in AXES.iter().enumerate() {
        sink.field(
            &format!("swing_ref_{a}"),
            "m",
            &format!("swing sole position reference, world {a}; empty when no foot is the step's swing foot"),
            if swinging {
                Value::F(t.swing_position_ref[k])
            } else {
                Value::Empty
            },
        );
    }
    for (f, foot) in FEET.iter().enumerate() {
        for (k, a) in AXES.iter().enumerate() {
            sink.field(
                &format!("sole_{foot}_{a}"),
                "m",
                &format!("controller's estimate of the sole origin, world {a}"),
                Value::F(t.sole_position[3 * f + k]),
            );
        }
    }
    for (k, c) in ["lx", "ly", "lz", "ax", "ay", "az"].iter().enumerate() {
        let (unit, part) = if k < 3 {
            ("N", "linear")
        } else {
            ("N·m", "angular")
        };
        sink.field(
            &format!("momentum_rate_residual_{c}"),
            unit,
            &format!(
                "momentum rate the distribution could not realise (Ḣ − Ḣ*), {part}, world {}",
                AXES[k % 3]
            ),
            Value::F(t.momentum_rate_residual[k]),
        );
    }
    for (k, a) in AXES.iter().enumerate() {
        sink.field(
            &format!("base_{a}"),
            "m",
            &format!("controller's estimate of the base position, world {a}"),
            Value::F(t.base_position[k]),
        );
    }
    for (k, a) in ["x", "y", "z", "w"].iter().enumerate() {
        sink.field(
            &format!("base_q{a}"),
            "1",
            "controller's estimate of the base orientation quaternion",
            Value::F(t.base_orientation_xyzw[k]),
        );
    }
}

struct ColumnCollector(Vec<Column>);

impl Sink for ColumnCollector {
    fn field(&mut self, name: &str, unit: &str, description: &str, _value: Value) {
        self.0.push(Column {
            name: name.to_string(),
            unit: unit.to_string(),
            description: description.to_string(),
        });
    }
}

/// The fixed columns of every recording, in order.
pub fn columns() -> Vec<Column> {
    let mut c = ColumnCollector(Vec::new());
    emit_row(
        &mut c,
        &Telemetry::zeroed(),
        Some(&GroundTruth::zeroed()),
        &TimeBase::default(),
    );
    c.0
}

/// The columns as a Markdown table (the appendix of docs/probe.md, printed by
/// `wbc-probe record --columns`).
pub fn columns_markdown() -> String {
    let mut s = String::from("| column | unit | meaning |\n|---|---|---|\n");
    for c in columns() {
        s += &format!("| `{}` | {} | {} |\n", c.name, c.unit, c.description);
    }
    s
}

struct RowWriter<'a> {
    line: &'a mut String,
    first: bool,
}

impl Sink for RowWriter<'_> {
    fn field(&mut self, _name: &str, _unit: &str, _description: &str, value: Value) {
        use std::fmt::Write as _;
        if !self.first {
            self.line.push(',');
        }
        self.first = false;
        // `{}` of an f64 is the shortest text that reads back to the same number.
        let _ = match value {
            Value::U(u) => write!(self.line, "{u}"),
            Value::F(f) if f.is_finite() => write!(self.line, "{f}"),
            Value::F(_) | Value::Empty => Ok(()),
        };
    }
}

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
        Format::Csv => {
            let file = File::create(&opts.out)
                .map_err(|e| ProbeError::file(&opts.out, format!("cannot create: {e}")))?;
            Some(
                CsvRecorder::new(BufWriter::with_capacity(1 << 20, file))
                    .map_err(|e| ProbeError::file(&opts.out, e))?,
            )
        }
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
    let mut report = RecordReport {
        rows: 0,
        rows_with_ground_truth: 0,
        telemetry_lost: tele_gaps.lost,
        mcap: None,
        mcap_lost: BTreeMap::new(),
    };
    if let Some(mcap) = mcap {
        let lost = &mut report.mcap_lost;
        lost.insert(names.service_name(Channel::Telemetry), tele_gaps.lost);
        lost.insert(names.service_name(Channel::GroundTruth), truth_gaps.lost);
        if let Some(x) = &extra {
            x.lost(names, lost);
        }
        let meta = McapMeta {
            joint_names: joint_names.clone(),
            lost: lost.clone(),
        };
        report.mcap = Some(mcap.finish(meta)?);
    }
    if let Some(rec) = rec {
        report.rows = rec.rows();
        report.rows_with_ground_truth = rec.rows_with_truth();
        rec.finish().map_err(io_err)?;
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
