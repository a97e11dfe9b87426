//! The generated schemas against the wire layout, decoded by prost-reflect.

use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor, ReflectMessage, Value as Pv};

use super::*;

/// A number or a name of the wire, as the protobuf decoder gives it back.
#[derive(Debug, Clone, PartialEq)]
enum Num {
    U(u64),
    F(f64),
    S(String),
}

/// A message of type `T` whose every wire number is different (so that a value in the
/// wrong place, or twice, shows), with `n` valid joints and names `j0`, `j1`, ….
fn distinct<T: Presented>(n: u32) -> T {
    let layout = layout_of(T::NAME);
    let mut msg = T::zeroed();
    let bytes = bytemuck::bytes_of_mut(&mut msg);
    let mut k = 1u64;
    for f in &layout.fields {
        let count: usize = f.shape.iter().product();
        for i in 0..count {
            let o = f.offset + i * (f.size / count.max(1));
            match f.elem {
                "f64" => bytes[o..o + 8].copy_from_slice(&(k as f64 + 0.25).to_ne_bytes()),
                "u32" => bytes[o..o + 4].copy_from_slice(&(k as u32).to_ne_bytes()),
                "u64" => bytes[o..o + 8].copy_from_slice(&(k << 40 | k).to_ne_bytes()),
                "Header" => {
                    for j in 0..3 {
                        let v = 1000 * k + j as u64;
                        bytes[o + 8 * j..o + 8 * j + 8].copy_from_slice(&v.to_ne_bytes());
                    }
                }
                _ => {}
            }
            k += 1;
        }
        if f.elem == "u8" {
            let width = f.shape[1];
            for j in 0..f.shape[0] {
                let name = format!("j{j}");
                let o = f.offset + j * width;
                bytes[o..o + name.len()].copy_from_slice(name.as_bytes());
            }
        }
    }
    let n_field = layout.fields.iter().find(|f| f.name == "n");
    if let Some(f) = n_field {
        bytes[f.offset..f.offset + 4].copy_from_slice(&n.to_ne_bytes());
    }
    msg
}

/// The wire's numbers in offset order, as a reader of the contract sees them: the
/// header's three, every element of every field but `n` and the padding, only the first
/// `n` of a per-joint array. Taken from the layout, not from the view.
fn wire_numbers<T: Presented>(msg: &T) -> Vec<Num> {
    let layout = layout_of(T::NAME);
    let bytes = bytemuck::bytes_of(msg);
    let n = layout
        .fields
        .iter()
        .find(|f| f.name == "n")
        .map_or(0, |f| u32_at(bytes, f.offset) as usize);
    let mut out = Vec::new();
    for f in &layout.fields {
        if f.name == "n" || f.name.starts_with('_') {
            continue;
        }
        let count = match f.shape.first() {
            Some(&MAX_JOINTS) => n,
            _ => f.shape.iter().product(),
        };
        for i in 0..count {
            match f.elem {
                "f64" => out.push(Num::F(f64_at(bytes, f.offset + 8 * i))),
                "u32" => out.push(Num::U(u64::from(u32_at(bytes, f.offset + 4 * i)))),
                "u64" => out.push(Num::U(u64_at(bytes, f.offset + 8 * i))),
                "Header" => (0..3).for_each(|j| out.push(Num::U(u64_at(bytes, f.offset + 8 * j)))),
                "u8" if f.shape.len() == 2 => {
                    let w = f.shape[1];
                    let name = &bytes[f.offset + i * w..f.offset + (i + 1) * w];
                    let len = name.iter().position(|&b| b == 0).unwrap_or(w);
                    out.push(Num::S(String::from_utf8(name[..len].to_vec()).unwrap()));
                }
                e => panic!("{}: {e}", f.name),
            }
        }
    }
    out
}

/// Every value of a decoded message, depth first in field order, but the derived ones.
fn flatten(m: &DynamicMessage, skip: &[&str], out: &mut Vec<Num>) {
    fn value(v: &Pv, out: &mut Vec<Num>) {
        match v {
            Pv::F64(x) => out.push(Num::F(*x)),
            Pv::U64(x) => out.push(Num::U(*x)),
            Pv::U32(x) => out.push(Num::U(u64::from(*x))),
            Pv::Bool(b) => out.push(Num::U(u64::from(*b))),
            Pv::String(s) => out.push(Num::S(s.clone())),
            Pv::Message(m) => flatten(m, &[], out),
            Pv::List(l) => l.iter().for_each(|v| value(v, out)),
            other => panic!("unexpected {other:?}"),
        }
    }
    for f in m.descriptor().fields() {
        if !skip.contains(&f.name()) {
            value(&m.get_field(&f), out);
        }
    }
}

fn descriptor<T: Presented>() -> MessageDescriptor {
    let schema = Proto::<T>::get_schema().unwrap();
    assert_eq!(schema.encoding, "protobuf");
    let pool = DescriptorPool::decode(schema.data.as_ref()).expect("a valid FileDescriptorSet");
    pool.get_message_by_name(&schema.name)
        .unwrap_or_else(|| panic!("{} is not in its own schema", schema.name))
}

/// A repeated string field of a decoded message.
fn strings(m: &DynamicMessage, name: &str) -> Vec<String> {
    let v = m
        .get_field_by_name(name)
        .unwrap_or_else(|| panic!("no field {name}"));
    v.as_list()
        .unwrap_or_else(|| panic!("{name} is not repeated"))
        .iter()
        .map(|s| s.as_str().expect("a string").to_string())
        .collect()
}

fn decode<T: Presented>(msg: &T) -> DynamicMessage {
    let mut buf = Vec::new();
    Proto(*msg).encode(&mut buf).unwrap();
    DynamicMessage::decode(descriptor::<T>(), buf.as_slice()).expect("decodes with its schema")
}

/// The protobuf message holds exactly the wire's numbers, once each and in the wire's
/// order, whatever the presentation; only the derived fields are added. Decoded by
/// prost-reflect with the schema alone.
fn holds_the_wire_numbers<T: Presented>(bool_fields: &[&str]) {
    for n in [0, 3, MAX_JOINTS as u32] {
        let mut msg = distinct::<T>(n);
        // A field presented as bool carries 0 or 1.
        let layout = layout_of(T::NAME);
        for name in bool_fields {
            let f = layout.fields.iter().find(|f| f.name == *name).unwrap();
            bytemuck::bytes_of_mut(&mut msg)[f.offset..f.offset + 4].copy_from_slice(&1u32.to_ne_bytes());
        }
        let derived: Vec<&str> = T::DERIVED.iter().map(|d| d.name).collect();
        let mut got = Vec::new();
        flatten(&decode(&msg), &derived, &mut got);
        let want = wire_numbers(&msg);
        assert_eq!(got.len(), want.len(), "{} with n = {n}", T::NAME);
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(g, w, "{} with n = {n}: value {k}", T::NAME);
        }
    }
}

#[test]
fn every_message_holds_its_wire_numbers() {
    holds_the_wire_numbers::<JointState>(&[]);
    holds_the_wire_numbers::<JointInfo>(&[]);
    holds_the_wire_numbers::<FtMeasure>(&[]);
    holds_the_wire_numbers::<TorqueCommand>(&[]);
    holds_the_wire_numbers::<Telemetry>(&[]);
    holds_the_wire_numbers::<GroundTruth>(&["fell"]);
}

/// The plot paths the documentation promises (docs/probe.md), and the derived fields.
#[test]
fn paths_read_like_the_physics() {
    let mut t = distinct::<Telemetry>(3);
    t.state_seq = 7;
    t.state_stamp_ns = 1_000;
    t.torque_publish_ns = 46_000;
    t.compute_start_ns = 10_000;
    t.compute_end_ns = 30_000;
    t.contact_flags = CONTACT_LEFT;
    t.phase = 4;
    let m = decode(&t);
    let at = |path: &str| -> Pv {
        let mut parts = path.split('.');
        let mut v = m.get_field_by_name(parts.next().unwrap()).unwrap().into_owned();
        for p in parts {
            v = v.as_message().unwrap().get_field_by_name(p).unwrap().into_owned();
        }
        v
    };
    assert_eq!(at("com.y"), Pv::F64(t.com[1]));
    assert_eq!(at("wrench_meas_left.force.z"), Pv::F64(t.wrench_meas[2]));
    assert_eq!(at("wrench_meas_right.torque.x"), Pv::F64(t.wrench_meas[9]));
    assert_eq!(at("momentum_angular.z"), Pv::F64(t.momentum[5]));
    assert_eq!(at("cop_right.x"), Pv::F64(t.cop[2]));
    assert_eq!(
        at("normal_force_ceiling_right"),
        Pv::F64(t.normal_force_ceiling[1])
    );
    assert_eq!(at("sole_position_right.z"), Pv::F64(t.sole_position[5]));
    assert_eq!(at("base_orientation.w"), Pv::F64(t.base_orientation_xyzw[3]));
    assert_eq!(at("stamp_ns"), Pv::U64(t.header.stamp_ns));
    assert_eq!(at("latency_us"), Pv::F64(45.0));
    assert_eq!(at("compute_us"), Pv::F64(20.0));
    assert_eq!(at("in_contact_left"), Pv::Bool(true));
    assert_eq!(at("in_contact_right"), Pv::Bool(false));
    assert_eq!(at("phase_name"), Pv::String("single_support".into()));
    assert!(m.get_field_by_name("n").is_none() && m.get_field_by_name("_pad").is_none());

    let g = distinct::<GroundTruth>(0);
    let m = decode(&g);
    let get = |name: &str| {
        m.get_field_by_name(name)
            .unwrap_or_else(|| panic!("no {name}"))
            .into_owned()
    };
    assert_eq!(
        get("contact_points_active_right"),
        Pv::U32(g.contact_points_active[1])
    );
    let v = get("base_velocity_angular");
    assert_eq!(
        v.as_message().unwrap().get_field_by_name("x").unwrap().as_f64(),
        Some(g.base_velocity[3])
    );

    let i = JointInfo::new(&["l_hip_pitch", "r_hip_pitch"], &[-1.0; 2], &[1.0; 2], &[30.0; 2]).unwrap();
    let m = decode(&i);
    assert_eq!(strings(&m, "names"), ["l_hip_pitch", "r_hip_pitch"]);
}

/// Schema names are the layout's, in package `wbc`, with the shared parts beside them.
#[test]
fn schemas_are_named_after_the_wire_messages() {
    let d = descriptor::<Telemetry>();
    assert_eq!(d.full_name(), "wbc.Telemetry");
    let pool = d.parent_pool();
    for part in ["wbc.Vec2", "wbc.Vec3", "wbc.Quaternion", "wbc.Wrench"] {
        assert!(pool.get_message_by_name(part).is_some(), "{part}");
    }
    assert_eq!(descriptor::<FtMeasure>().full_name(), "wbc.FtMeasure");
    assert_eq!(descriptor::<GroundTruth>().full_name(), "wbc.GroundTruth");
    // Field numbers are 1, 2, … in order.
    for (k, f) in Telemetry::view().fields().iter().enumerate() {
        assert_eq!(f.number as usize, k + 1);
    }
}

/// What a peer may write that the contract forbids does not stop the recording: a joint
/// count beyond `MAX_JOINTS` is clamped to it, names that are not UTF-8 are written with
/// replacement characters, and the message still decodes.
#[test]
fn a_hostile_message_is_recorded_not_a_panic() {
    let s = distinct::<JointState>(1000);
    let m = decode(&s);
    let position = m.get_field_by_name("position").unwrap();
    assert_eq!(position.as_list().unwrap().len(), MAX_JOINTS);

    let mut i = distinct::<JointInfo>(2);
    let names = layout_of("JointInfo")
        .fields
        .into_iter()
        .find(|f| f.name == "names")
        .unwrap();
    bytemuck::bytes_of_mut(&mut i)[names.offset..names.offset + 3].copy_from_slice(&[0xff, 0xfe, b'x']);
    let m = decode(&i);
    assert_eq!(strings(&m, "names"), ["\u{fffd}\u{fffd}x", "j1"]);
}
