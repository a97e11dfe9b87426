//! A machine-readable description of every message's byte layout, taken from the Rust
//! types themselves (`size_of`, `align_of`, `offset_of!`), so that the field tables of
//! `docs/channels.md` and the Python mirrors in `python/wbc_channels` can be checked
//! against the code instead of against a copy of it.
//!
//! [`messages`] lists every message once, one line each: the type and its field names in
//! declaration order. Offsets, sizes and field types are computed, not written. A field
//! left out of its line leaves a gap the tests find (the fields must tile the message
//! exactly), so the list cannot silently fall behind a new field; a new *message* needs
//! its one line here, and `docs/channels.md` then needs its table (the example
//! `cargo run -p wbc-ipc --example layout -- --update docs/channels.md` writes it).

use core::fmt::{self, Write as _};
use core::mem::{align_of, offset_of, size_of};

use iceoryx2::prelude::ZeroCopySend;

use crate::msg::{
    BridgeTiming, FtMeasure, GroundTruth, Header, ImuMeasure, JointInfo, JointState, ModeRequest,
    ModeResponse, PushRequest, Telemetry, TorqueCommand, WalkRequest,
};
use crate::{CONTRACT_VERSION, MAX_JOINTS};

/// The element type and shape of a field, as it lies in memory.
pub trait WireField {
    /// The element type: `u8`, `u32`, `u64`, `f64` or a nested message (`Header`).
    fn elem() -> &'static str;
    /// Appends the array dimensions, outermost first (nothing for a scalar).
    fn shape(_out: &mut Vec<usize>) {}
}

macro_rules! scalar {
    ($($t:ty => $name:expr),+) => {
        $(impl WireField for $t {
            fn elem() -> &'static str {
                $name
            }
        })+
    };
}
scalar!(u8 => "u8", u32 => "u32", u64 => "u64", f64 => "f64", Header => "Header");

impl<T: WireField, const N: usize> WireField for [T; N] {
    fn elem() -> &'static str {
        T::elem()
    }
    fn shape(out: &mut Vec<usize>) {
        out.push(N);
        T::shape(out);
    }
}

/// One field of a message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldLayout {
    /// The Rust field name (the Python mirror uses the same).
    pub name: &'static str,
    /// Byte offset from the start of the message.
    pub offset: usize,
    /// Size in bytes.
    pub size: usize,
    /// Element type (`f64`, `u32`, `Header`, …).
    pub elem: &'static str,
    /// Array dimensions, outermost first; empty for a scalar.
    pub shape: Vec<usize>,
}

impl FieldLayout {
    /// The type in C notation: `u32`, `f64[40]`, `u8[40][32]`.
    pub fn type_string(&self) -> String {
        let mut s = self.elem.to_owned();
        for n in &self.shape {
            let _ = write!(s, "[{n}]");
        }
        s
    }
}

/// The layout of one message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MessageLayout {
    /// The Rust type name (`JointState`).
    pub name: &'static str,
    /// The versioned iceoryx2 type name (`wbc.JointState.v1`), as the derive declares it.
    pub type_name: &'static str,
    /// `size_of`.
    pub size: usize,
    /// `align_of`.
    pub align: usize,
    /// The fields in declaration (= offset) order.
    pub fields: Vec<FieldLayout>,
}

#[doc(hidden)]
pub fn field<M, F: WireField>(name: &'static str, offset: usize, _get: fn(&M) -> &F) -> FieldLayout {
    let mut shape = Vec::new();
    F::shape(&mut shape);
    FieldLayout {
        name,
        offset,
        size: size_of::<F>(),
        elem: F::elem(),
        shape,
    }
}

#[doc(hidden)]
pub fn type_name_of<T: ZeroCopySend>() -> &'static str {
    // SAFETY: `type_name` is unsafe only because a hand-written impl could lie about the
    // type; every wbc message derives it.
    unsafe { <T as ZeroCopySend>::type_name() }
}

/// `message!(Type: field, field, …)`: the layout of `Type`. The accessor closure makes the
/// compiler check every name and yields each field's type.
macro_rules! message {
    ($t:ident : $($f:ident),+ $(,)?) => {
        MessageLayout {
            name: stringify!($t),
            type_name: type_name_of::<$t>(),
            size: size_of::<$t>(),
            align: align_of::<$t>(),
            fields: vec![$(field(stringify!($f), offset_of!($t, $f), |m: &$t| &m.$f)),+],
        }
    };
}

/// Every message of the contract (and the common [`Header`]), one line each.
pub fn messages() -> Vec<MessageLayout> {
    vec![
        message!(Header: seq, stamp_ns, sim_time_ns),
        message!(JointState: header, n, mode, fault, _pad, names_checksum, position, velocity, torque),
        message!(JointInfo: header, n, _pad, names_checksum, names, position_lower, position_upper, effort_limit),
        message!(FtMeasure: header, wrench),
        message!(ImuMeasure: header, orientation_xyzw, angular_velocity, linear_acceleration),
        message!(TorqueCommand: header, state_seq, state_stamp_ns, n, flags, names_checksum, tau),
        message!(Telemetry: header, state_seq, state_stamp_ns, state_sim_time_ns, wake_ns, compute_start_ns,
            compute_end_ns, torque_publish_ns, period_ns, deadline_misses, rejected_inputs, stale_ticks, ticks,
            controller_state, fault, blend, com, com_ref, com_vel, momentum, momentum_rate_ref, wrench_ref,
            wrench_meas, cop, n, law_flags, tau, contact_flags, phase, step, plan_events, estimator_flags, _pad,
            normal_force_ceiling, swing_position_ref, sole_position, momentum_rate_residual, base_position,
            base_orientation_xyzw, dcm, dcm_ref, cmp_ref, footsteps, footstep_count, footstep_feet,
            capture_margin),
        message!(GroundTruth: header, base_position, base_orientation_xyzw, base_velocity, com, com_velocity,
            contact_wrench, sole_position, contact_points_active, external_wrench, fell, push_status, push_ack_seq),
        message!(BridgeTiming: header, sample_arrival_ns, state_published_ns, command_state_seq, command_stamp_ns,
            command_sent_ns),
        message!(PushRequest: header, link, force, torque, duration_ns, start_delay_ns),
        message!(WalkRequest: header, kind, _pad, values),
        message!(ModeRequest: header, mode, _pad),
        message!(ModeResponse: header, accepted, mode, fault, reason),
    ]
}

/// A message whose listed fields do not tile it exactly: a field is missing from its line
/// in [`messages`], or the compiler inserted padding the contract forbids.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}: {problem} at byte {offset} (fields must cover the {size} bytes exactly, in order)")]
pub struct TilingError {
    /// The message.
    pub message: &'static str,
    /// What is wrong.
    pub problem: &'static str,
    /// Where.
    pub offset: usize,
    /// The message's size.
    pub size: usize,
}

impl MessageLayout {
    /// Checks that the fields follow each other without a gap or an overlap and end at
    /// the message's size.
    pub fn check_tiling(&self) -> Result<(), TilingError> {
        let err = |problem, offset| TilingError {
            message: self.name,
            problem,
            offset,
            size: self.size,
        };
        let mut end = 0;
        for f in &self.fields {
            if f.offset > end {
                return Err(err(
                    "a gap (a field missing from the description, or padding)",
                    end,
                ));
            }
            if f.offset < end {
                return Err(err("fields overlap or are out of order", f.offset));
            }
            end = f.offset + f.size;
        }
        if end != self.size {
            return Err(err(
                "the fields end before the message (a field missing, or padding)",
                end,
            ));
        }
        Ok(())
    }
}

fn json_str(out: &mut String, s: &str) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

/// The description as JSON: `{"contract", "max_joints", "messages": [{"name", "type_name",
/// "size", "align", "fields": [{"name", "offset", "size", "elem", "shape", "type"}]}],
/// "constants": {name: value}, "phases": [name], "settings": {"pubsub": {suffix: {…}}, "event": {…}, "rpc": {…}}}`.
pub fn to_json(messages: &[MessageLayout]) -> String {
    let mut o = String::new();
    let _ = write!(
        o,
        "{{\n  \"contract\": {CONTRACT_VERSION},\n  \"max_joints\": {MAX_JOINTS},\n  \"messages\": ["
    );
    for (i, m) in messages.iter().enumerate() {
        o.push_str(if i == 0 { "\n    {" } else { ",\n    {" });
        o.push_str("\"name\": ");
        json_str(&mut o, m.name);
        o.push_str(", \"type_name\": ");
        json_str(&mut o, m.type_name);
        let _ = write!(o, ", \"size\": {}, \"align\": {}, \"fields\": [", m.size, m.align);
        for (k, f) in m.fields.iter().enumerate() {
            o.push_str(if k == 0 { "\n      {" } else { ",\n      {" });
            o.push_str("\"name\": ");
            json_str(&mut o, f.name);
            let _ = write!(o, ", \"offset\": {}, \"size\": {}, \"elem\": ", f.offset, f.size);
            json_str(&mut o, f.elem);
            let shape: Vec<String> = f.shape.iter().map(ToString::to_string).collect();
            let _ = write!(o, ", \"shape\": [{}], \"type\": ", shape.join(", "));
            json_str(&mut o, &f.type_string());
            o.push('}');
        }
        o.push_str("\n    ]}");
    }
    o.push_str("\n  ],\n");
    constants_json(&mut o);
    settings_json(&mut o);
    o.push_str("}\n");
    o
}

/// The contract's named bits and codes, as `(name, value)`: what a mirror must spell the
/// same.
pub fn constants() -> Vec<(&'static str, u32)> {
    use crate::msg::*;
    macro_rules! named {
        ($($c:ident),+ $(,)?) => { vec![$((stringify!($c), $c)),+] };
    }
    named![
        FAULT_WATCHDOG,
        FAULT_BAD_COMMAND,
        FAULT_POSITION_LIMIT,
        FAULT_TORQUE_SATURATED,
        FAULT_FELL,
        FAULT_SENSOR,
        TORQUE_VALID,
        LAW_TORQUE_SATURATED,
        LAW_COP_SATURATED,
        LAW_LOAD_ON_LEFT,
        LAW_LOAD_ON_RIGHT,
        LAW_FRICTION_ACTIVE,
        LAW_MOMENTUM_INFEASIBLE,
        CONTACT_LEFT,
        CONTACT_RIGHT,
        SWING_LEFT,
        SWING_RIGHT,
        ESTIMATOR_IMU_USED,
        ESTIMATOR_TILT_FROM_IMU,
        ESTIMATOR_ANCHOR_RIGHT,
        ESTIMATOR_CONTACT_LEFT,
        ESTIMATOR_CONTACT_RIGHT,
        ESTIMATOR_NOT_FLAT_LEFT,
        ESTIMATOR_NOT_FLAT_RIGHT,
        ESTIMATOR_IMU_DROPPED,
        PLAN_EVENT_TOUCHDOWN,
        PLAN_EVENT_TOUCHDOWN_EARLY,
        PLAN_EVENT_TOUCHDOWN_LATE,
        PLAN_EVENT_UNLOAD_TIMEOUT,
        PLAN_EVENT_RELEASED,
        PLAN_EVENT_CAPTURE_RELEASED,
        PLAN_EVENT_RECOVERY_STEP,
        PLAN_EVENT_STEP_ADJUSTED,
    ]
}

/// `"constants"` ([`constants`]) and `"phases"` (the names of the `Telemetry::phase` codes,
/// by code).
fn constants_json(o: &mut String) {
    o.push_str("  \"constants\": {");
    for (i, (name, value)) in constants().iter().enumerate() {
        let _ = write!(o, "{}\n    \"{name}\": {value}", if i == 0 { "" } else { "," });
    }
    o.push_str("\n  },\n  \"phases\": [");
    for (i, name) in crate::msg::PHASE_NAMES.iter().enumerate() {
        if i > 0 {
            o.push_str(", ");
        }
        json_str(o, name);
    }
    o.push_str("],\n");
}

/// `"settings"`: every service's settings as `wbc_ipc` gives them (the Python package's
/// tests compare its own with these).
fn settings_json(o: &mut String) {
    use crate::names::Channel;
    // Publish–subscribe services only: the mode service's settings are in "rpc".
    let channels: Vec<Channel> = Channel::ALL
        .into_iter()
        .filter(|c| *c != Channel::ControlMode)
        .collect();
    o.push_str("  \"settings\": {\n    \"pubsub\": {");
    for (i, c) in channels.iter().enumerate() {
        let s = crate::pubsub_settings(*c);
        let _ = write!(
            o,
            "{}\n      \"{}\": {{\"max_publishers\": {}, \"max_subscribers\": {}, \"max_nodes\": {}, \
             \"history_size\": {}, \"subscriber_buffer\": {}, \"subscriber_max_borrowed\": {}, \"safe_overflow\": {}}}",
            if i == 0 { "" } else { "," },
            c.suffix(),
            s.max_publishers,
            s.max_subscribers,
            s.max_nodes,
            s.history_size,
            s.subscriber_buffer,
            s.subscriber_max_borrowed,
            s.safe_overflow
        );
    }
    let e = crate::event_settings(Channel::JointState);
    let r = crate::MODE_RPC_SETTINGS;
    let _ = write!(
        o,
        "\n    }},\n    \"event\": {{\"max_notifiers\": {}, \"max_listeners\": {}, \"max_nodes\": {}, \
         \"event_id_max_value\": {}}},\n    \"rpc\": {{\"max_servers\": {}, \"max_clients\": {}, \"max_nodes\": {}, \
         \"max_active_requests_per_client\": {}, \"max_response_buffer_size\": {}}}\n  }}\n",
        e.max_notifiers,
        e.max_listeners,
        e.max_nodes,
        e.event_id_max_value,
        r.max_servers,
        r.max_clients,
        r.max_nodes,
        r.max_active_requests_per_client,
        r.max_response_buffer_size
    );
}

/// The placeholder a new field's last column gets until someone writes its unit and frame.
pub const TODO_CELL: &str = "TODO: unit, frame, meaning";

const BEGIN: &str = "<!-- layout: ";
const END: &str = "<!-- /layout -->";

/// A `docs/channels.md` whose layout blocks cannot be brought up to date.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LayoutDocError {
    /// A block names a message the description does not have.
    #[error("line {line}: layout block for unknown message `{name}`")]
    UnknownMessage {
        /// 1-based line of the marker.
        line: usize,
        /// The name in the marker.
        name: String,
    },
    /// A block has no end marker.
    #[error("line {line}: layout block `{name}` has no `{END}` line")]
    Unterminated {
        /// 1-based line of the marker.
        line: usize,
        /// The message.
        name: String,
    },
    /// Two blocks describe the same message.
    #[error("line {line}: a second layout block for `{name}`")]
    Duplicate {
        /// 1-based line of the second marker.
        line: usize,
        /// The message.
        name: String,
    },
    /// Messages of the description without a block in the document.
    #[error("no layout block for {names:?}: add `{BEGIN}NAME -->` and `{END}` lines where each belongs")]
    Missing {
        /// The messages.
        names: Vec<&'static str>,
    },
}

/// The regenerated document and the fields whose last column still needs writing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SyncedDoc {
    /// The document with every layout block regenerated.
    pub text: String,
    /// `Message.field` of every row whose meaning is empty or [`TODO_CELL`].
    pub undocumented: Vec<String>,
}

/// The hand-written last column of each row of an existing block, by field name.
fn meanings(rows: &[&str]) -> Vec<(String, String)> {
    rows.iter()
        .filter_map(|row| {
            let cells: Vec<&str> = row.splitn(6, '|').collect();
            if cells.len() < 6 || !cells[0].trim().is_empty() {
                return None;
            }
            let name = cells[2].trim().trim_matches('`').to_owned();
            let rest = cells[5].trim_end();
            let meaning = rest.strip_suffix('|').unwrap_or(rest).trim().to_owned();
            Some((name, meaning))
        })
        .collect()
}

/// Writes the block of `m`, keeping the meanings already written for its fields.
fn render_block(
    out: &mut String,
    m: &MessageLayout,
    kept: &[(String, String)],
    undocumented: &mut Vec<String>,
) {
    let _ = writeln!(out, "{BEGIN}{} -->", m.name);
    let _ = writeln!(out, "`{}`: {} bytes, alignment {}.", m.type_name, m.size, m.align);
    out.push('\n');
    out.push_str("| offset | field | type | bytes | unit, frame, meaning |\n");
    out.push_str("|---:|---|---|---:|---|\n");
    for f in &m.fields {
        let meaning = kept
            .iter()
            .find(|(name, _)| name == f.name)
            .map(|(_, text)| text.as_str())
            .filter(|text| !text.is_empty())
            .unwrap_or(TODO_CELL);
        if meaning == TODO_CELL {
            undocumented.push(format!("{}.{}", m.name, f.name));
        }
        let _ = writeln!(
            out,
            "| {} | `{}` | `{}` | {} | {} |",
            f.offset,
            f.name,
            f.type_string(),
            f.size,
            meaning
        );
    }
    out.push_str(END);
    out.push('\n');
}

/// Regenerates every layout block of `doc` (from its `<!-- layout: NAME -->` line to the
/// next `<!-- /layout -->`) from `messages`, keeping each row's last column. The document
/// is up to date exactly when the result equals it.
pub fn sync_doc(doc: &str, messages: &[MessageLayout]) -> Result<SyncedDoc, LayoutDocError> {
    let lines: Vec<&str> = doc.lines().collect();
    let mut text = String::with_capacity(doc.len());
    let mut undocumented = Vec::new();
    let mut seen: Vec<&'static str> = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        let Some(name) = line.strip_prefix(BEGIN).and_then(|r| r.strip_suffix(" -->")) else {
            text.push_str(line);
            text.push('\n');
            i += 1;
            continue;
        };
        let name = name.trim();
        let Some(m) = messages.iter().find(|m| m.name == name) else {
            return Err(LayoutDocError::UnknownMessage {
                line: i + 1,
                name: name.to_owned(),
            });
        };
        if seen.contains(&m.name) {
            return Err(LayoutDocError::Duplicate {
                line: i + 1,
                name: name.to_owned(),
            });
        }
        seen.push(m.name);
        let Some(len) = lines[i..].iter().position(|l| l.trim() == END) else {
            return Err(LayoutDocError::Unterminated {
                line: i + 1,
                name: name.to_owned(),
            });
        };
        render_block(&mut text, m, &meanings(&lines[i + 1..i + len]), &mut undocumented);
        i += len + 1;
    }
    let missing: Vec<&'static str> = messages
        .iter()
        .map(|m| m.name)
        .filter(|n| !seen.contains(n))
        .collect();
    if !missing.is_empty() {
        return Err(LayoutDocError::Missing { names: missing });
    }
    if !doc.ends_with('\n') {
        text.pop();
    }
    Ok(SyncedDoc { text, undocumented })
}

/// Every block, fresh (no meanings), for pasting into a new document.
pub fn to_markdown(messages: &[MessageLayout]) -> String {
    let mut out = String::new();
    let mut ignored = Vec::new();
    for m in messages {
        render_block(&mut out, m, &[], &mut ignored);
        out.push('\n');
    }
    out
}

impl fmt::Display for MessageLayout {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ({}, {} bytes, align {})",
            self.name, self.type_name, self.size, self.align
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_message_is_tiled_by_its_fields() {
        for m in messages() {
            m.check_tiling().unwrap_or_else(|e| panic!("{e}"));
        }
    }

    #[test]
    fn tiling_check_finds_a_missing_field() {
        let mut m =
            message!(JointState: header, n, mode, fault, _pad, names_checksum, position, velocity, torque);
        assert!(m.check_tiling().is_ok());
        let mut without_last = m.clone();
        let dropped = m.fields.remove(2);
        assert_eq!(m.check_tiling().unwrap_err().offset, dropped.offset);
        without_last.fields.pop();
        let e = without_last.check_tiling().unwrap_err();
        assert_eq!(e.offset, size_of::<JointState>() - 8 * MAX_JOINTS);
    }

    #[test]
    fn field_types_come_from_the_rust_types() {
        let info = message!(JointInfo: header, n, _pad, names_checksum, names, position_lower, position_upper, effort_limit);
        let names = &info.fields[4];
        assert_eq!(
            names.type_string(),
            format!("u8[{MAX_JOINTS}][{}]", crate::JOINT_NAME_LEN)
        );
        assert_eq!(names.size, MAX_JOINTS * crate::JOINT_NAME_LEN);
        assert_eq!(info.fields[0].type_string(), "Header");
        assert_eq!(info.type_name, "wbc.JointInfo.v1");
        // Offsets independently: header 24 bytes, then n and the pad, then the checksum.
        assert_eq!(
            info.fields.iter().map(|f| f.offset).take(5).collect::<Vec<_>>(),
            [0, 24, 28, 32, 40]
        );
    }

    #[test]
    fn the_list_names_every_message_once_with_its_type_name() {
        let all = messages();
        let mut names: Vec<_> = all.iter().map(|m| m.type_name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), all.len());
        for t in [
            crate::type_names::JOINT_STATE,
            crate::type_names::JOINT_INFO,
            crate::type_names::FT_MEASURE,
            crate::type_names::IMU_MEASURE,
            crate::type_names::TORQUE_COMMAND,
            crate::type_names::TELEMETRY,
            crate::type_names::GROUND_TRUTH,
            crate::type_names::BRIDGE_TIMING,
            crate::type_names::PUSH_REQUEST,
            crate::type_names::MODE_REQUEST,
            crate::type_names::MODE_RESPONSE,
        ] {
            assert!(names.contains(&t), "{t} missing from layout::messages()");
        }
    }

    #[test]
    fn sync_keeps_meanings_marks_new_fields_and_reports_errors() {
        let all = messages();
        let one: Vec<_> = all.iter().filter(|m| m.name == "ModeRequest").cloned().collect();
        let doc = "intro\n<!-- layout: ModeRequest -->\nstale\n| 0 | `header` | `X` | 1 | the header |\n<!-- /layout -->\nend\n";
        let synced = sync_doc(doc, &one).unwrap();
        assert!(synced
            .text
            .starts_with("intro\n<!-- layout: ModeRequest -->\n`wbc.ModeRequest.v1`: 32 bytes"));
        assert!(synced
            .text
            .contains("| 0 | `header` | `Header` | 24 | the header |\n"));
        assert!(synced
            .text
            .contains(&format!("| 24 | `mode` | `u32` | 4 | {TODO_CELL} |\n")));
        assert!(synced.text.ends_with("<!-- /layout -->\nend\n"));
        assert_eq!(synced.undocumented, ["ModeRequest.mode", "ModeRequest._pad"]);
        // Idempotent once generated.
        assert_eq!(sync_doc(&synced.text, &one).unwrap().text, synced.text);

        let e = sync_doc("<!-- layout: Nope -->\n<!-- /layout -->\n", &one).unwrap_err();
        assert!(matches!(e, LayoutDocError::UnknownMessage { line: 1, .. }));
        let e = sync_doc("<!-- layout: ModeRequest -->\n", &one).unwrap_err();
        assert!(matches!(e, LayoutDocError::Unterminated { .. }));
        let e = sync_doc("nothing\n", &one).unwrap_err();
        assert_eq!(
            e,
            LayoutDocError::Missing {
                names: vec!["ModeRequest"]
            }
        );
    }

    #[test]
    fn json_names_every_field() {
        let json = to_json(&messages());
        assert!(json.contains(
            "\"name\": \"names\", \"offset\": 40, \"size\": 1280, \"elem\": \"u8\", \"shape\": [40, 32]"
        ));
        assert_eq!(json.matches("\"type_name\"").count(), messages().len());
        assert!(json.contains("\n    \"PLAN_EVENT_UNLOAD_TIMEOUT\": 8"), "{json}");
        assert!(
            json.contains("\"phases\": [\"double_support\", \"shift_com\", "),
            "{json}"
        );
    }
}
