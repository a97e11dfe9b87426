//! The columns of a `wbc-probe record` CSV: one function emits every field of a row
//! with its name, unit and meaning, so that the header ([`columns`]), the sidecar's
//! descriptions and the rows cannot disagree.

use serde::{Deserialize, Serialize};
use wbc_ipc::{GroundTruth, Telemetry, MAX_JOINTS, SWING_LEFT, SWING_RIGHT, TELEMETRY_FOOTSTEPS};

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
pub(crate) enum Value {
    U(u64),
    F(f64),
    Empty,
}

/// Receives the fields of one row, in order. The header and the rows come from the same
/// function ([`emit_row`]), so they cannot disagree.
pub(crate) trait Sink {
    fn field(&mut self, name: &str, unit: &str, description: &str, value: Value);
}

/// Time bases of a recording, fixed by its first rows.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct TimeBase {
    pub(crate) first_wake_ns: Option<u64>,
    pub(crate) first_state_stamp_ns: Option<u64>,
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

/// Every field of one row, in the order of the header.
pub(crate) fn emit_row(sink: &mut dyn Sink, t: &Telemetry, gt: Option<&GroundTruth>, base: &TimeBase) {
    timing_columns(sink, t, base);
    counter_columns(sink, t);
    law_columns(sink, t);
    wrench_columns(sink, t);
    plan_columns(sink, t);
    truth_columns(sink, gt);
}

/// The tick's times, stamps and durations.
fn timing_columns(sink: &mut dyn Sink, t: &Telemetry, base: &TimeBase) {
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
}

/// The controller's counters.
fn counter_columns(sink: &mut dyn Sink, t: &Telemetry) {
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
}

/// The controller's state, the law's flags and blend, the CoM and momentum.
fn law_columns(sink: &mut dyn Sink, t: &Telemetry) {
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
}

/// The contact wrenches (desired and measured), the centres of pressure, the torques.
fn wrench_columns(sink: &mut dyn Sink, t: &Telemetry) {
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
}

/// The simulator's ground truth of the tick's state (empty without).
fn truth_columns(sink: &mut dyn Sink, gt: Option<&GroundTruth>) {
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
         8 the step abandoned (no unload in time), 16 a foot released unplanned (it unloaded on two feet)",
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
    walk_fields(sink, t);
    for (k, support) in ["two_feet", "left", "right"].iter().enumerate() {
        sink.field(
            &format!("capture_margin_{support}"),
            "m",
            &format!(
                "how far the DCM is inside the {} (positive inside)",
                match k {
                    0 => "support hull of both soles",
                    1 => "left sole's support rectangle",
                    _ => "right sole's support rectangle",
                }
            ),
            Value::F(t.capture_margin[k]),
        );
    }
}

/// The DCM, its reference, the reference's CMP and the walk's footsteps (Telemetry v4).
fn walk_fields(sink: &mut dyn Sink, t: &Telemetry) {
    for (name, what, v) in [
        ("dcm", "DCM (capture point) of the estimated CoM", &t.dcm),
        (
            "dcm_ref",
            "DCM of the CoM reference (the walk's plan)",
            &t.dcm_ref,
        ),
        ("cmp_ref", "CMP the CoM reference implies", &t.cmp_ref),
    ] {
        for (k, a) in AXES[..2].iter().enumerate() {
            sink.field(
                &format!("{name}_{a}"),
                "m",
                &format!("{what}, world {a}"),
                Value::F(v[k]),
            );
        }
    }
    sink.field(
        "footstep_count",
        "1",
        "the walk's footsteps still to land (0 standing), of which the next 4 follow",
        Value::U(u64::from(t.footstep_count)),
    );
    sink.field(
        "footstep_feet",
        "1",
        "bit k: footstep k is the right foot's",
        Value::U(u64::from(t.footstep_feet)),
    );
    for k in 0..TELEMETRY_FOOTSTEPS {
        for (c, (a, unit)) in [("x", "m"), ("y", "m"), ("yaw", "rad")].iter().enumerate() {
            sink.field(
                &format!("footstep_{k}_{a}"),
                unit,
                &format!("planned landing of footstep {k} (0: the swinging or next), world {a}; empty past footstep_count"),
                if (k as u32) < t.footstep_count.min(TELEMETRY_FOOTSTEPS as u32) {
                    Value::F(t.footsteps[3 * k + c])
                } else {
                    Value::Empty
                },
            );
        }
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

pub(crate) struct RowWriter<'a> {
    pub(crate) line: &'a mut String,
    pub(crate) first: bool,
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
