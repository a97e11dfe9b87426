//! `record --format mcap` against a fake plant and controller over real iceoryx2 channels:
//! the file is read back with the `mcap` crate and every message decoded through the
//! protobuf schema stored in the file (prost-reflect), not through wbc's types, then
//! compared with what was published.

mod common;

use std::collections::BTreeMap;
use std::thread;
use std::time::Duration;

use common::wait_for;
use prost_reflect::{DescriptorPool, DynamicMessage, Value};
use wbc_ipc::iceoryx2::prelude::PortFactory;
use wbc_ipc::*;
use wbc_probe::record::{self, Format, RecordOptions};
use wbc_probe::Stop;

const TICKS: u64 = 300;
const JOINTS: [&str; 3] = ["l_hip_pitch", "l_knee", "torso_yaw"];

/// Simulated time of tick k, ns: 1 ms steps from 2 s.
fn sim_ns(k: u64) -> u64 {
    2_000_000_000 + k * 1_000_000
}

fn state(k: u64, stamp: u64) -> JointState {
    let mut s = JointState {
        header: Header::new(k, stamp, sim_ns(k)),
        n: JOINTS.len() as u32,
        ..JointState::zeroed()
    };
    for i in 0..JOINTS.len() {
        s.position[i] = 0.1 * i as f64 + k as f64 * 1e-4;
        s.velocity[i] = -(k as f64) * 1e-3;
        s.torque[i] = i as f64 + 0.5;
    }
    s
}

fn ft(k: u64, sensor: usize, stamp: u64) -> FtMeasure {
    FtMeasure {
        header: Header::new(k, stamp, sim_ns(k)),
        wrench: [1.0, 2.0, 150.0 + sensor as f64 + k as f64 * 1e-3, 0.1, 0.2, 0.3],
    }
}

fn torques(k: u64, stamp: u64) -> TorqueCommand {
    let mut c = TorqueCommand {
        header: Header::new(k, stamp + 40_000, sim_ns(k)),
        state_seq: k,
        state_stamp_ns: stamp,
        n: JOINTS.len() as u32,
        flags: TORQUE_VALID,
        ..TorqueCommand::zeroed()
    };
    c.tau[2] = -(k as f64) / 7.0;
    c
}

fn telemetry_msg(k: u64, stamp: u64) -> Telemetry {
    let mut t = Telemetry {
        header: Header::new(k, stamp + 50_000, sim_ns(k)),
        state_seq: k,
        state_stamp_ns: stamp,
        state_sim_time_ns: sim_ns(k),
        compute_start_ns: stamp + 10_000,
        compute_end_ns: stamp + 30_000,
        torque_publish_ns: stamp + 45_000,
        controller_state: ControllerState::Balancing as u32,
        com: [0.01, 0.02 * (k as f64 * 1e-2).sin(), 0.5],
        n: JOINTS.len() as u32,
        ..Telemetry::zeroed()
    };
    t.wrench_meas[8] = 160.0 + k as f64;
    t.tau[1] = k as f64;
    // v3: on the left foot, the right one swinging, in single support (code 4).
    t.contact_flags = CONTACT_LEFT | SWING_RIGHT;
    t.phase = 4;
    t.step = 1;
    t.swing_position_ref = [0.0, -0.1, 0.03 + k as f64 * 1e-6];
    t.sole_position[5] = -0.002;
    t.base_orientation_xyzw = [0.0, 0.0, 0.0, 1.0];
    t
}

fn truth(k: u64, stamp: u64) -> GroundTruth {
    GroundTruth {
        header: Header::new(k, stamp, sim_ns(k)),
        base_orientation_xyzw: [0.0, 0.0, (k as f64 * 1e-3).sin(), (k as f64 * 1e-3).cos()],
        com: [k as f64 * 1e-3, 0.0, 0.55],
        contact_points_active: [4, 3],
        ..GroundTruth::zeroed()
    }
}

/// A field of a decoded message by dotted path (`com.y`).
fn field(m: &DynamicMessage, path: &str) -> Value {
    let mut parts = path.split('.');
    let mut v = m
        .get_field_by_name(parts.next().unwrap())
        .unwrap_or_else(|| panic!("no field {path}"))
        .into_owned();
    for p in parts {
        let inner = v.as_message().unwrap_or_else(|| panic!("{path}: not a message"));
        v = inner
            .get_field_by_name(p)
            .unwrap_or_else(|| panic!("no field {path}"))
            .into_owned();
    }
    v
}

fn f64_at(m: &DynamicMessage, path: &str) -> f64 {
    field(m, path)
        .as_f64()
        .unwrap_or_else(|| panic!("{path} is not a double"))
}

fn u64_at(m: &DynamicMessage, path: &str) -> u64 {
    field(m, path)
        .as_u64()
        .unwrap_or_else(|| panic!("{path} is not a uint64"))
}

fn doubles(m: &DynamicMessage, path: &str) -> Vec<f64> {
    field(m, path)
        .as_list()
        .unwrap_or_else(|| panic!("{path} is not repeated"))
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

#[test]
fn mcap_recording_reads_back_with_schemas_counts_and_values() {
    let names = ChannelNames::unique_for_test("mcap");
    let dir = std::env::temp_dir().join(format!("wbc-probe-mcap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("rec.mcap");
    let urdf = dir.join("robot.urdf");
    let urdf_text = "<robot name=\"r\"><link name=\"root_link\"/></robot>\n";
    std::fs::write(&urdf, urdf_text).unwrap();
    let stop = Stop::new();
    let opts = RecordOptions {
        format: Format::Mcap,
        urdf: Some(urdf.clone()),
        ..RecordOptions::csv(names.clone(), path.clone(), None)
    };
    let recorder = {
        let stop = stop.clone();
        thread::spawn(move || record::run(&opts, &stop))
    };

    let node = create_node("fake-system").unwrap();
    let state_topic = joint_state(&node, &names).unwrap();
    let tele_topic = telemetry(&node, &names).unwrap();
    let state_tx = state_topic.publisher().unwrap();
    let tele_tx = tele_topic.publisher().unwrap();
    let truth_tx = ground_truth(&node, &names).unwrap().publisher().unwrap();
    let torque_tx = torque_command(&node, &names).unwrap().publisher().unwrap();
    let ft_tx: Vec<_> = FtSensor::ALL
        .iter()
        .map(|s| ft_measure(&node, &names, *s).unwrap().publisher().unwrap())
        .collect();
    let state_notify = state_event(&node, &names).unwrap().notifier().unwrap();
    let info_tx = joint_info(&node, &names).unwrap().publisher().unwrap();
    info_tx
        .publish(&JointInfo::new(&JOINTS, &[-1.0; 3], &[1.0; 3], &[30.0; 3]).unwrap())
        .unwrap();
    wait_for("the recorder's subscribers", || {
        tele_topic.port_factory().dynamic_config().number_of_subscribers() == 1
            && state_topic
                .port_factory()
                .dynamic_config()
                .number_of_subscribers()
                == 1
    });
    info_tx.update_connections().unwrap();

    for k in 1..=TICKS {
        let stamp = monotonic_ns();
        // The plant's order: F/T, ground truth, state, then the state event; then the
        // controller's torques and telemetry.
        for (i, tx) in ft_tx.iter().enumerate() {
            tx.publish(&ft(k, i, stamp)).unwrap();
        }
        truth_tx.publish(&truth(k, stamp)).unwrap();
        state_tx.publish(&state(k, stamp)).unwrap();
        state_notify.notify().unwrap();
        torque_tx.publish(&torques(k, stamp)).unwrap();
        tele_tx.publish(&telemetry_msg(k, stamp)).unwrap();
        thread::sleep(Duration::from_micros(700));
    }
    stop.request();
    let report = recorder.join().unwrap().unwrap();
    let counts = report.mcap.clone().expect("no MCAP counts");

    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::read::Summary::read(&bytes)
        .unwrap()
        .expect("no summary section");
    let mut topics: Vec<String> = summary.channels.values().map(|c| c.topic.clone()).collect();
    topics.sort();
    let mut expected: Vec<String> = [
        Channel::JointInfo,
        Channel::JointState,
        Channel::Ft(FtSensor::LeftFoot),
        Channel::Ft(FtSensor::RightFoot),
        Channel::Ft(FtSensor::LeftLeg),
        Channel::Ft(FtSensor::RightLeg),
        Channel::Torques,
        Channel::Telemetry,
        Channel::GroundTruth,
    ]
    .iter()
    .map(|c| names.service_name(*c))
    .collect();
    expected.sort();
    assert_eq!(topics, expected);

    // Every channel is protobuf with its schema in the file; decode with it alone.
    let mut decoders = BTreeMap::new();
    for c in summary.channels.values() {
        assert_eq!(c.message_encoding, "protobuf", "{}", c.topic);
        let schema = c
            .schema
            .as_ref()
            .unwrap_or_else(|| panic!("{}: no schema", c.topic));
        assert_eq!(schema.encoding, "protobuf");
        let pool = DescriptorPool::decode(schema.data.as_ref()).unwrap();
        let desc = pool
            .get_message_by_name(&schema.name)
            .unwrap_or_else(|| panic!("{}: schema {} not in its descriptor set", c.topic, schema.name));
        assert!(c.metadata["wbc_type"].starts_with("wbc."), "{:?}", c.metadata);
        decoders.insert(c.topic.clone(), desc);
    }

    let topic = |c: Channel| names.service_name(c);
    let mut seen: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let t = &m.channel.topic;
        let msg = DynamicMessage::decode(decoders[t].clone(), m.data.as_ref()).unwrap();
        let k = u64_at(&msg, "seq");
        seen.entry(t.clone()).or_default().push(k);
        if *t == topic(Channel::JointInfo) {
            let n: Vec<String> = field(&msg, "names")
                .as_list()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap().to_string())
                .collect();
            assert_eq!(n, JOINTS);
            assert_eq!(doubles(&msg, "effort_limit"), [30.0; 3]);
            continue;
        }
        // The time line is the simulated time.
        assert_eq!(m.log_time, sim_ns(k), "{t} seq {k}");
        let stamp = u64_at(&msg, "stamp_ns");
        if *t == topic(Channel::JointState) {
            let s = state(k, stamp);
            assert_eq!(doubles(&msg, "position"), s.position[..3]);
            assert_eq!(doubles(&msg, "velocity"), s.velocity[..3]);
            assert_eq!(doubles(&msg, "torque"), s.torque[..3]);
        } else if *t == topic(Channel::Torques) {
            let c = torques(k, u64_at(&msg, "state_stamp_ns"));
            assert_eq!(doubles(&msg, "tau"), c.tau[..3]);
            assert_eq!(u64_at(&msg, "state_seq"), k);
        } else if *t == topic(Channel::Telemetry) {
            let tm = telemetry_msg(k, u64_at(&msg, "state_stamp_ns"));
            assert_eq!(f64_at(&msg, "com.y"), tm.com[1]);
            assert_eq!(f64_at(&msg, "wrench_meas_right.force.z"), tm.wrench_meas[8]);
            assert_eq!(doubles(&msg, "tau"), tm.tau[..3]);
            assert_eq!(f64_at(&msg, "latency_us"), 45.0);
            assert_eq!(f64_at(&msg, "compute_us"), 20.0);
            assert_eq!(field(&msg, "phase").as_u32(), Some(4));
            assert_eq!(field(&msg, "phase_name").as_str(), Some("single_support"));
            assert_eq!(field(&msg, "in_contact_left").as_bool(), Some(true));
            assert_eq!(field(&msg, "in_contact_right").as_bool(), Some(false));
            assert_eq!(f64_at(&msg, "swing_position_ref.z"), tm.swing_position_ref[2]);
            assert_eq!(f64_at(&msg, "sole_position_right.z"), -0.002);
            assert_eq!(f64_at(&msg, "base_orientation.w"), 1.0);
        } else if *t == topic(Channel::GroundTruth) {
            let g = truth(k, stamp);
            assert_eq!(f64_at(&msg, "base_orientation.z"), g.base_orientation_xyzw[2]);
            assert_eq!(f64_at(&msg, "base_orientation.w"), g.base_orientation_xyzw[3]);
            assert_eq!(f64_at(&msg, "com.x"), g.com[0]);
            assert_eq!(field(&msg, "contact_points_active_right").as_u32(), Some(3));
        } else {
            let sensor = FtSensor::ALL
                .iter()
                .position(|s| topic(Channel::Ft(*s)) == *t)
                .expect("unexpected topic");
            let f = ft(k, sensor, stamp);
            assert_eq!(f64_at(&msg, "wrench.force.z"), f.wrench[2], "{t} seq {k}");
            assert_eq!(f64_at(&msg, "wrench.torque.x"), f.wrench[3]);
        }
    }

    for (t, seqs) in &seen {
        // In publication order, and the counts the recorder reported are the file's.
        assert!(seqs.windows(2).all(|w| w[0] < w[1]), "{t} out of order");
        assert_eq!(counts.messages[t], seqs.len() as u64, "{t}");
        if *t == topic(Channel::JointInfo) {
            continue;
        }
        // Every queue the recorder reads is 256 deep: none overflows here (what was missed
        // would be counted as lost). The telemetry's subscriber exists before the first
        // tick; the others may miss the first samples, published before they connected.
        let lost = report.mcap_lost[t];
        assert_eq!(lost, 0, "{t}");
        if *t == topic(Channel::Telemetry) {
            assert_eq!(seqs.len() as u64, TICKS);
        } else {
            assert!(seqs.len() as u64 >= TICKS / 2, "{t}: {} of {TICKS}", seqs.len());
            assert!(seqs.len() as u64 + lost <= TICKS, "{t}");
        }
    }
    assert_eq!(seen.len(), expected.len());

    // The URDF is attached, the joint names and counts are in the `wbc` metadata.
    assert_eq!(summary.attachment_indexes.len(), 1);
    let a = mcap::read::attachment(&bytes, &summary.attachment_indexes[0]).unwrap();
    assert_eq!(a.name, "model.urdf");
    assert_eq!(a.data.as_ref(), urdf_text.as_bytes());
    let meta_index = summary
        .metadata_indexes
        .iter()
        .find(|i| i.name == "wbc")
        .expect("no wbc metadata");
    let meta = mcap::read::metadata(&bytes, meta_index).unwrap();
    let joint_names: Vec<String> = serde_json::from_str(&meta.metadata["joint_names"]).unwrap();
    assert_eq!(joint_names, JOINTS);
    assert_eq!(meta.metadata["robot_prefix"], names.robot());
    let messages: BTreeMap<String, u64> = serde_json::from_str(&meta.metadata["messages"]).unwrap();
    assert_eq!(messages, counts.messages);
    let _ = std::fs::remove_dir_all(&dir);
}
