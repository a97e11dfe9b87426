//! The wbc messages as self-describing protobuf, for MCAP recordings and the Foxglove live
//! view, generated from the wire contract itself.
//!
//! A message's protobuf schema (a `FileDescriptorSet`, stored with the data) and its
//! encoding both come from `wbc_ipc::layout`, the same description of the `#[repr(C)]`
//! payloads that `docs/channels.md` and the Python mirrors are checked against: the probe
//! keeps no second list of fields. A field added to a wire message appears in recordings
//! without a change here; the names are the wire names. So Foxglove, the `mcap` CLI and any
//! protobuf reader decode a recording without wbc's source.
//!
//! The layout gives each field's type and shape; the shape decides how it reads best in
//! Foxglove's plot paths:
//!
//! * `header` is flattened: `seq`, `stamp_ns`, `sim_time_ns`;
//! * a scalar stays a scalar (`u32` → `uint32`, `u64` → `uint64`, `f64` → `double`);
//! * an `f64[3]` is a `wbc.Vec3` `{x, y, z}` (`com.y`);
//! * a per-joint array (`MAX_JOINTS` long) is a repeated field of the message's `n` valid
//!   joints, in the plant's advertised order; the joint names (`u8[MAX_JOINTS][32]`) a
//!   repeated string;
//! * any other array is a repeated field of all its entries;
//! * `n` (the repeated fields carry it) and `_`-prefixed padding are left out.
//!
//! A message adds what its shape cannot say: which arrays are two vectors, two wrenches or
//! a quaternion (`wrench_meas` → `wrench_meas_left.force.z`, `base_orientation_xyzw` →
//! `base_orientation.w`), and a few derived fields (`latency_us`, `phase_name`, …) after
//! the wire's.
//!
//! Why protobuf and not JSON: a double costs 9 bytes instead of the ~20 of its shortest
//! decimal text, the name of a field is in the schema once instead of in every message, and
//! Foxglove's own 3D messages (`foxglove.FrameTransforms`, `foxglove.SceneUpdate`) are
//! protobuf too, so one encoding serves every channel.

use std::sync::OnceLock;

use bytemuck::Pod;
use foxglove::{Encode, Schema};
use prost::bytes::BufMut;
use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};
use wbc_ipc::layout::{self, FieldLayout, MessageLayout};
use wbc_ipc::{
    phase_name, FtMeasure, GroundTruth, JointInfo, JointState, Telemetry, TorqueCommand, CONTACT_LEFT,
    CONTACT_RIGHT, MAX_JOINTS,
};

/// The protobuf package of every wbc message and of its parts.
const PACKAGE: &str = "wbc";

/// A message of a fixed number of doubles that a field can be presented as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// One double (a split's halves of an `f64[2]`).
    Scalar,
    /// `wbc.Vec2 {x, y}`.
    Vec2,
    /// `wbc.Vec3 {x, y, z}`.
    Vec3,
    /// `wbc.Quaternion {x, y, z, w}`.
    Quat,
    /// `wbc.Wrench {force, torque}`, two `Vec3`.
    Wrench,
}

impl Part {
    /// Doubles it takes from the wire.
    const fn len(self) -> usize {
        match self {
            Part::Scalar => 1,
            Part::Vec2 => 2,
            Part::Vec3 => 3,
            Part::Quat => 4,
            Part::Wrench => 6,
        }
    }

    /// Its protobuf message name, `None` for a scalar.
    const fn type_name(self) -> Option<&'static str> {
        match self {
            Part::Scalar => None,
            Part::Vec2 => Some("Vec2"),
            Part::Vec3 => Some("Vec3"),
            Part::Quat => Some("Quaternion"),
            Part::Wrench => Some("Wrench"),
        }
    }

    /// Its encoded length as a nested message: every component is written, a double is a
    /// one-byte key and 8 bytes, a wrench two 27-byte vectors with their key and length.
    const fn encoded_len(self) -> usize {
        match self {
            Part::Wrench => 2 * (2 + Part::Vec3.encoded_len()),
            p => 9 * p.len(),
        }
    }
}

/// How a field whose shape does not say it is presented.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Present {
    /// The whole array as one `part`, under the field's name without a `_xyzw` suffix.
    As(Part),
    /// The array cut into consecutive `part`s, one field `{name}_{suffix}` each.
    Split(&'static [&'static str], Part),
    /// A `u32` that is 0 or 1, as `bool`.
    Bool,
}

const LEFT_RIGHT: &[&str] = &["left", "right"];
const LINEAR_ANGULAR: &[&str] = &["linear", "angular"];

/// A field the probe derives from the wire fields, written after them.
pub struct Derived<T> {
    /// Field name.
    pub name: &'static str,
    /// Its value.
    pub value: fn(&T) -> Value,
}

/// The value of a [`Derived`] field; the variant is its protobuf type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// `double`.
    Double(f64),
    /// `bool`.
    Bool(bool),
    /// `string`.
    Str(&'static str),
}

impl Value {
    fn proto_type(self) -> Type {
        match self {
            Value::Double(_) => Type::Double,
            Value::Bool(_) => Type::Bool,
            Value::Str(_) => Type::String,
        }
    }
}

/// A wire message recorded as protobuf: its layout name and what its shape does not say.
pub trait Presented: Pod + 'static {
    /// The message's name in `wbc_ipc::layout::messages()` (the Rust type name), also its
    /// protobuf name in package `wbc`.
    const NAME: &'static str;
    /// Fields presented otherwise than their shape says.
    const PRESENT: &'static [(&'static str, Present)] = &[];
    /// Derived fields, after the wire's.
    const DERIVED: &'static [Derived<Self>] = &[];
    /// The message's view, built once from the layout.
    fn view() -> &'static View;
}

macro_rules! presented {
    ($t:ty, $name:literal $(, present: $present:expr)? $(, derived: $derived:expr)?) => {
        impl Presented for $t {
            const NAME: &'static str = $name;
            $(const PRESENT: &'static [(&'static str, Present)] = $present;)?
            $(const DERIVED: &'static [Derived<Self>] = $derived;)?
            fn view() -> &'static View {
                static VIEW: OnceLock<View> = OnceLock::new();
                VIEW.get_or_init(|| View::new::<Self>())
            }
        }
    };
}

presented!(JointState, "JointState");
presented!(JointInfo, "JointInfo");
presented!(FtMeasure, "FtMeasure", present: &[("wrench", Present::As(Part::Wrench))]);
presented!(TorqueCommand, "TorqueCommand");
presented!(
    Telemetry,
    "Telemetry",
    present: &[
        ("momentum", Present::Split(LINEAR_ANGULAR, Part::Vec3)),
        ("momentum_rate_ref", Present::Split(LINEAR_ANGULAR, Part::Vec3)),
        ("momentum_rate_residual", Present::Split(LINEAR_ANGULAR, Part::Vec3)),
        ("wrench_ref", Present::Split(LEFT_RIGHT, Part::Wrench)),
        ("wrench_meas", Present::Split(LEFT_RIGHT, Part::Wrench)),
        ("cop", Present::Split(LEFT_RIGHT, Part::Vec2)),
        ("normal_force_ceiling", Present::Split(LEFT_RIGHT, Part::Scalar)),
        ("sole_position", Present::Split(LEFT_RIGHT, Part::Vec3)),
        ("base_orientation_xyzw", Present::As(Part::Quat)),
        ("dcm", Present::As(Part::Vec2)),
        ("dcm_ref", Present::As(Part::Vec2)),
        ("cmp_ref", Present::As(Part::Vec2)),
    ],
    derived: &[
        Derived { name: "latency_us", value: |t| Value::Double(latency_us(t)) },
        Derived { name: "compute_us", value: |t| Value::Double(span_us(t.compute_start_ns, t.compute_end_ns)) },
        Derived { name: "in_contact_left", value: |t| Value::Bool(t.contact_flags & CONTACT_LEFT != 0) },
        Derived { name: "in_contact_right", value: |t| Value::Bool(t.contact_flags & CONTACT_RIGHT != 0) },
        Derived { name: "phase_name", value: |t| Value::Str(phase_name(t.phase).unwrap_or("unknown")) },
    ]
);
presented!(
    GroundTruth,
    "GroundTruth",
    present: &[
        ("base_orientation_xyzw", Present::As(Part::Quat)),
        ("base_velocity", Present::Split(LINEAR_ANGULAR, Part::Vec3)),
        ("contact_wrench", Present::Split(LEFT_RIGHT, Part::Wrench)),
        ("sole_position", Present::Split(LEFT_RIGHT, Part::Vec3)),
        ("contact_points_active", Present::Split(LEFT_RIGHT, Part::Scalar)),
        ("external_wrench", Present::As(Part::Wrench)),
        ("fell", Present::Bool),
    ]
);

/// Sensor to torque published, µs; 0 when the tick used no state or published no torque.
fn latency_us(t: &Telemetry) -> f64 {
    if t.state_seq != 0 && t.torque_publish_ns != 0 {
        span_us(t.state_stamp_ns, t.torque_publish_ns)
    } else {
        0.0
    }
}

fn span_us(from: u64, to: u64) -> f64 {
    if from == 0 || to < from {
        0.0
    } else {
        (to - from) as f64 * 1e-3
    }
}

/// Where a protobuf field's value lies in the wire message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Source {
    U32(usize),
    U64(usize),
    F64(usize),
    /// A `u32` written as `bool`.
    Bool(usize),
    /// Consecutive doubles from this offset, as a nested message.
    Part(Part, usize),
    /// `count` elements from the offset, packed; `per_joint`: only the first `n`.
    RepeatedF64 {
        offset: usize,
        count: usize,
        per_joint: bool,
    },
    RepeatedU32 {
        offset: usize,
        count: usize,
        per_joint: bool,
    },
    RepeatedU64 {
        offset: usize,
        count: usize,
        per_joint: bool,
    },
    /// NUL-padded names of `width` bytes, the first `n`.
    Names {
        offset: usize,
        width: usize,
    },
    /// [`Presented::DERIVED`] entry.
    Derived(usize),
}

/// One field of the protobuf message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProtoField {
    /// Protobuf field name.
    pub name: String,
    /// Field number, from 1 in order.
    pub number: u32,
    source: Source,
}

/// A wire message as protobuf: its fields, schema and the offset of its `n`.
#[derive(Debug)]
pub struct View {
    name: &'static str,
    fields: Vec<ProtoField>,
    /// Offset of the `u32` joint count, for the per-joint fields.
    n_offset: Option<usize>,
    schema: Vec<u8>,
}

/// The layout of the message `name`. A name or presentation that does not fit the layout
/// is a programming error in this file: it panics, and the tests build every view.
fn layout_of(name: &str) -> MessageLayout {
    layout::messages()
        .into_iter()
        .find(|m| m.name == name)
        .unwrap_or_else(|| panic!("{name} is not a message of wbc_ipc::layout"))
}

impl View {
    fn new<T: Presented>() -> Self {
        let message = layout_of(T::NAME);
        let header = layout_of("Header");
        assert_eq!(
            message.size,
            size_of::<T>(),
            "{}: the layout is of another type",
            T::NAME
        );
        for (name, _) in T::PRESENT {
            assert!(
                message.fields.iter().any(|f| f.name == *name),
                "{}: `{name}` is presented but is not a field",
                T::NAME
            );
        }
        let mut fields = Vec::new();
        let mut push = |name: String, source: Source| {
            let number = fields.len() as u32 + 1;
            fields.push(ProtoField { name, number, source });
        };
        let mut n_offset = None;
        for f in &message.fields {
            if f.name == "n" {
                n_offset = Some(f.offset);
                continue;
            }
            if f.name.starts_with('_') {
                continue;
            }
            if f.elem == "Header" {
                for h in &header.fields {
                    push(h.name.to_string(), scalar(h, f.offset + h.offset));
                }
                continue;
            }
            match T::PRESENT.iter().find(|(name, _)| *name == f.name).map(|p| p.1) {
                Some(Present::As(part)) => {
                    assert!(
                        part != Part::Scalar,
                        "{}.{}: As(Scalar) is the field's own shape",
                        T::NAME,
                        f.name
                    );
                    check_doubles(T::NAME, f, part.len());
                    let name = f.name.strip_suffix("_xyzw").unwrap_or(f.name);
                    push(name.to_string(), Source::Part(part, f.offset));
                }
                Some(Present::Split(suffixes, part)) => {
                    check_split(T::NAME, f, part, suffixes.len() * part.len());
                    let step = f.size / suffixes.len();
                    for (k, suffix) in suffixes.iter().enumerate() {
                        let offset = f.offset + k * step;
                        let source = match (part, f.elem) {
                            (Part::Scalar, "u32") => Source::U32(offset),
                            (Part::Scalar, "u64") => Source::U64(offset),
                            (Part::Scalar, _) => Source::F64(offset),
                            (p, _) => Source::Part(p, offset),
                        };
                        push(format!("{}_{suffix}", f.name), source);
                    }
                }
                Some(Present::Bool) => {
                    assert!(
                        f.elem == "u32" && f.shape.is_empty(),
                        "{}.{}: not a u32",
                        T::NAME,
                        f.name
                    );
                    push(f.name.to_string(), Source::Bool(f.offset));
                }
                None => push(f.name.to_string(), by_shape(T::NAME, f)),
            }
        }
        for (k, d) in T::DERIVED.iter().enumerate() {
            push(d.name.to_string(), Source::Derived(k));
        }
        let per_joint = fields.iter().any(|f| {
            matches!(
                f.source,
                Source::Names { .. }
                    | Source::RepeatedF64 { per_joint: true, .. }
                    | Source::RepeatedU32 { per_joint: true, .. }
                    | Source::RepeatedU64 { per_joint: true, .. }
            )
        });
        assert!(
            !per_joint || n_offset.is_some(),
            "{}: per-joint arrays without `n`",
            T::NAME
        );
        let schema = descriptor_set::<T>(&fields);
        View {
            name: T::NAME,
            fields,
            n_offset,
            schema,
        }
    }

    /// The protobuf fields, in number order.
    pub fn fields(&self) -> &[ProtoField] {
        &self.fields
    }

    /// The schema's full name, `wbc.Telemetry`.
    pub fn full_name(&self) -> String {
        format!("{PACKAGE}.{}", self.name)
    }

    /// The encoded `FileDescriptorSet`.
    pub fn schema(&self) -> &[u8] {
        &self.schema
    }
}

/// A scalar field's source.
fn scalar(f: &FieldLayout, offset: usize) -> Source {
    match f.elem {
        "u32" => Source::U32(offset),
        "u64" => Source::U64(offset),
        "f64" => Source::F64(offset),
        e => panic!("{}: a scalar of type {e} has no protobuf presentation", f.name),
    }
}

/// The presentation a field's type and shape give it.
fn by_shape(message: &str, f: &FieldLayout) -> Source {
    let offset = f.offset;
    match (f.elem, f.shape.as_slice()) {
        (_, []) => scalar(f, offset),
        ("f64", [3]) => Source::Part(Part::Vec3, offset),
        ("u8", [MAX_JOINTS, width]) => Source::Names {
            offset,
            width: *width,
        },
        (elem, [count]) => {
            let (count, per_joint) = (*count, *count == MAX_JOINTS);
            match elem {
                "f64" => Source::RepeatedF64 {
                    offset,
                    count,
                    per_joint,
                },
                "u32" => Source::RepeatedU32 {
                    offset,
                    count,
                    per_joint,
                },
                "u64" => Source::RepeatedU64 {
                    offset,
                    count,
                    per_joint,
                },
                e => panic!(
                    "{message}.{}: an array of {e} has no protobuf presentation",
                    f.name
                ),
            }
        }
        (e, s) => panic!("{message}.{}: {e}{s:?} has no protobuf presentation", f.name),
    }
}

fn check_doubles(message: &str, f: &FieldLayout, len: usize) {
    assert!(
        f.elem == "f64" && f.shape == [len],
        "{message}.{}: {} is not f64[{len}]",
        f.name,
        f.type_string()
    );
}

fn check_split(message: &str, f: &FieldLayout, part: Part, len: usize) {
    // Only scalars may be integers: the parts are messages of doubles.
    let elem_ok = f.elem == "f64" || (part == Part::Scalar && matches!(f.elem, "u32" | "u64"));
    assert!(
        elem_ok && f.shape == [len],
        "{message}.{}: {} does not split into {len} numbers",
        f.name,
        f.type_string()
    );
}

/// The `FileDescriptorSet` of message `T`: one file, package `wbc`, the parts and `T`.
fn descriptor_set<T: Presented>(fields: &[ProtoField]) -> Vec<u8> {
    let optional = |name: &str, number: u32, ty: Type, type_name: Option<&str>| FieldDescriptorProto {
        name: Some(name.to_string()),
        number: Some(number as i32),
        label: Some(Label::Optional as i32),
        r#type: Some(ty as i32),
        type_name: type_name.map(|t| format!(".{PACKAGE}.{t}")),
        ..Default::default()
    };
    let repeated = |name: &str, number: u32, ty: Type| FieldDescriptorProto {
        label: Some(Label::Repeated as i32),
        ..optional(name, number, ty, None)
    };
    let doubles = |name: &str, components: &[&str]| DescriptorProto {
        name: Some(name.to_string()),
        field: components
            .iter()
            .enumerate()
            .map(|(k, c)| optional(c, k as u32 + 1, Type::Double, None))
            .collect(),
        ..Default::default()
    };
    let wrench = DescriptorProto {
        name: Some("Wrench".to_string()),
        field: vec![
            optional("force", 1, Type::Message, Some("Vec3")),
            optional("torque", 2, Type::Message, Some("Vec3")),
        ],
        ..Default::default()
    };
    let main = DescriptorProto {
        name: Some(T::NAME.to_string()),
        field: fields
            .iter()
            .map(|f| {
                let (name, number) = (f.name.as_str(), f.number);
                match f.source {
                    Source::U32(_) => optional(name, number, Type::Uint32, None),
                    Source::U64(_) => optional(name, number, Type::Uint64, None),
                    Source::F64(_) => optional(name, number, Type::Double, None),
                    Source::Bool(_) => optional(name, number, Type::Bool, None),
                    Source::Part(p, _) => optional(name, number, Type::Message, p.type_name()),
                    Source::RepeatedF64 { .. } => repeated(name, number, Type::Double),
                    Source::RepeatedU32 { .. } => repeated(name, number, Type::Uint32),
                    Source::RepeatedU64 { .. } => repeated(name, number, Type::Uint64),
                    Source::Names { .. } => repeated(name, number, Type::String),
                    Source::Derived(k) => {
                        // The type is the variant's; a zeroed message is a valid input to
                        // ask it (every wire message is Pod).
                        let value = (T::DERIVED[k].value)(&T::zeroed());
                        optional(name, number, value.proto_type(), None)
                    }
                }
            })
            .collect(),
        ..Default::default()
    };
    let file = FileDescriptorProto {
        name: Some(format!("{PACKAGE}/{}.proto", T::NAME)),
        package: Some(PACKAGE.to_string()),
        message_type: vec![
            doubles("Vec2", &["x", "y"]),
            doubles("Vec3", &["x", "y", "z"]),
            doubles("Quaternion", &["x", "y", "z", "w"]),
            wrench,
            main,
        ],
        syntax: Some("proto3".to_string()),
        ..Default::default()
    };
    FileDescriptorSet { file: vec![file] }.encode_to_vec()
}

// ----- Encoding: protobuf's wire format, written directly (varints, fixed64, lengths) -----

const VARINT: u32 = 0;
const FIXED64: u32 = 1;
const LENGTH: u32 = 2;

fn put_varint(buf: &mut impl BufMut, mut v: u64) {
    while v >= 0x80 {
        buf.put_u8((v as u8) | 0x80);
        v >>= 7;
    }
    buf.put_u8(v as u8);
}

fn put_key(buf: &mut impl BufMut, number: u32, wire: u32) {
    put_varint(buf, u64::from(number << 3 | wire));
}

fn put_double(buf: &mut impl BufMut, number: u32, v: f64) {
    put_key(buf, number, FIXED64);
    buf.put_f64_le(v);
}

/// A nested message of doubles. Every component is written, zero or not, so that its
/// length is [`Part::encoded_len`] and needs no second pass.
fn put_part(buf: &mut impl BufMut, number: u32, part: Part, v: &[f64]) {
    put_key(buf, number, LENGTH);
    put_varint(buf, part.encoded_len() as u64);
    match part {
        Part::Wrench => {
            put_part(buf, 1, Part::Vec3, &v[..3]);
            put_part(buf, 2, Part::Vec3, &v[3..6]);
        }
        _ => {
            for (k, x) in v[..part.len()].iter().enumerate() {
                put_double(buf, k as u32 + 1, *x);
            }
        }
    }
}

fn read<const N: usize>(bytes: &[u8], offset: usize) -> [u8; N] {
    bytes[offset..offset + N]
        .try_into()
        .expect("an offset inside the message")
}

fn f64_at(bytes: &[u8], offset: usize) -> f64 {
    f64::from_ne_bytes(read(bytes, offset))
}

fn u32_at(bytes: &[u8], offset: usize) -> u32 {
    u32::from_ne_bytes(read(bytes, offset))
}

fn u64_at(bytes: &[u8], offset: usize) -> u64 {
    u64::from_ne_bytes(read(bytes, offset))
}

fn varint_len(mut v: u64) -> usize {
    let mut n = 1;
    while v >= 0x80 {
        v >>= 7;
        n += 1;
    }
    n
}

/// Writes `msg` as the protobuf message of its [`View`].
fn encode_message<T: Presented>(msg: &T, buf: &mut impl BufMut) {
    let view = T::view();
    let bytes = bytemuck::bytes_of(msg);
    let n = view
        .n_offset
        .map_or(0, |o| (u32_at(bytes, o) as usize).min(MAX_JOINTS));
    for f in &view.fields {
        let number = f.number;
        match f.source {
            Source::U32(o) => {
                put_key(buf, number, VARINT);
                put_varint(buf, u64::from(u32_at(bytes, o)));
            }
            Source::U64(o) => {
                put_key(buf, number, VARINT);
                put_varint(buf, u64_at(bytes, o));
            }
            Source::F64(o) => put_double(buf, number, f64_at(bytes, o)),
            Source::Bool(o) => {
                put_key(buf, number, VARINT);
                put_varint(buf, u64::from(u32_at(bytes, o) != 0));
            }
            Source::Part(part, o) => {
                let mut v = [0.0; 6];
                for (k, x) in v[..part.len()].iter_mut().enumerate() {
                    *x = f64_at(bytes, o + 8 * k);
                }
                put_part(buf, number, part, &v);
            }
            Source::RepeatedF64 {
                offset,
                count,
                per_joint,
            } => {
                let count = if per_joint { n } else { count };
                put_key(buf, number, LENGTH);
                put_varint(buf, 8 * count as u64);
                for k in 0..count {
                    buf.put_f64_le(f64_at(bytes, offset + 8 * k));
                }
            }
            Source::RepeatedU32 {
                offset,
                count,
                per_joint,
            } => {
                let count = if per_joint { n } else { count };
                let values = (0..count).map(|k| u64::from(u32_at(bytes, offset + 4 * k)));
                put_packed_varints(buf, number, values);
            }
            Source::RepeatedU64 {
                offset,
                count,
                per_joint,
            } => {
                let count = if per_joint { n } else { count };
                let values = (0..count).map(|k| u64_at(bytes, offset + 8 * k));
                put_packed_varints(buf, number, values);
            }
            Source::Names { offset, width } => {
                for k in 0..n {
                    let name = &bytes[offset + k * width..offset + (k + 1) * width];
                    let len = name.iter().position(|&b| b == 0).unwrap_or(width);
                    // The contract's names are UTF-8; a peer's invalid bytes, written as
                    // they are, would make the whole message undecodable, so they are
                    // replaced.
                    let text = String::from_utf8_lossy(&name[..len]);
                    put_key(buf, number, LENGTH);
                    put_varint(buf, text.len() as u64);
                    buf.put_slice(text.as_bytes());
                }
            }
            Source::Derived(k) => match (T::DERIVED[k].value)(msg) {
                Value::Double(v) => put_double(buf, number, v),
                Value::Bool(b) => {
                    put_key(buf, number, VARINT);
                    put_varint(buf, u64::from(b));
                }
                Value::Str(s) => {
                    put_key(buf, number, LENGTH);
                    put_varint(buf, s.len() as u64);
                    buf.put_slice(s.as_bytes());
                }
            },
        }
    }
}

fn put_packed_varints(buf: &mut impl BufMut, number: u32, values: impl Iterator<Item = u64> + Clone) {
    put_key(buf, number, LENGTH);
    put_varint(buf, values.clone().map(varint_len).sum::<usize>() as u64);
    for v in values {
        put_varint(buf, v);
    }
}

/// A wire message, recorded or served as the protobuf message of its [`View`].
#[derive(Debug, Clone, Copy)]
pub struct Proto<T>(pub T);

impl<T: Presented> From<&T> for Proto<T> {
    fn from(m: &T) -> Self {
        Proto(*m)
    }
}

/// Encoding into a `BufMut` cannot fail but for a full buffer, which foxglove and the
/// recorder never hand out (both grow a `Vec`).
#[derive(Debug, thiserror::Error)]
#[error("protobuf encoding failed")]
pub struct EncodeError;

impl<T: Presented> Encode for Proto<T> {
    type Error = EncodeError;

    fn get_schema() -> Option<Schema> {
        let view = T::view();
        Some(Schema::new(view.full_name(), "protobuf", view.schema().to_vec()))
    }

    fn get_message_encoding() -> String {
        "protobuf".to_string()
    }

    fn encode(&self, buf: &mut impl BufMut) -> Result<(), Self::Error> {
        encode_message(&self.0, buf);
        Ok(())
    }
}

/// `wbc.JointState.v1` as protobuf.
pub type JointStateMsg = Proto<JointState>;
/// `wbc.JointInfo.v1` as protobuf.
pub type JointInfoMsg = Proto<JointInfo>;
/// `wbc.FtMeasure.v1` as protobuf.
pub type FtMsg = Proto<FtMeasure>;
/// `wbc.TorqueCommand.v2` as protobuf.
pub type TorqueCommandMsg = Proto<TorqueCommand>;
/// `wbc.Telemetry.v5` as protobuf.
pub type TelemetryMsg = Proto<Telemetry>;
/// `wbc.GroundTruth.v1` as protobuf.
pub type GroundTruthMsg = Proto<GroundTruth>;

#[cfg(test)]
mod tests;
