//! `serve` against the emulated iCub and the controller in lock step (their libraries, in
//! threads, on private prefixes), watched by a WebSocket client speaking the Foxglove
//! protocol on the loopback address: the advertised channels, at least one message on
//! each, decoded through the advertised schemas, the URDF parameter, and a push published
//! by the client reaching the plant.

use std::collections::BTreeMap;
use std::net::TcpStream;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use base64::Engine;
use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor};
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};
use wbc_controller::config::{LoadedConfig, LoopMode};
use wbc_controller::systemd::LoopHealth;
use wbc_controller::Daemon;
use wbc_ipc::{Channel, ChannelNames, FtSensor};
use wbc_plant::run::RunOptions;
use wbc_plant::{Plant, PlantConfig, TimeMode};
use wbc_probe::serve::{self, ServeOptions, CONTACT_TOPIC, FIGURE_TOPIC, TF_TOPIC, URDF_PARAMETER};
use wbc_probe::Stop;

const MODEL: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../models/iCubGenova04/model.urdf"
);

type Ws = WebSocket<MaybeTlsStream<TcpStream>>;

struct Advertised {
    topic: String,
    desc: MessageDescriptor,
}

const TOKEN: &str = "serve-test-token-0123456789";

fn connect(port: u16) -> Ws {
    let mut req = format!("ws://127.0.0.1:{port}/?token={TOKEN}")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (ws, _) = tungstenite::connect(req).expect("cannot connect to serve");
    if let MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    }
    ws
}

fn send_json(ws: &mut Ws, v: serde_json::Value) {
    ws.send(Message::text(v.to_string())).unwrap();
}

/// Reads one message; `None` on a read timeout.
fn read(ws: &mut Ws) -> Option<Message> {
    match ws.read() {
        Ok(m) => Some(m),
        Err(tungstenite::Error::Io(e))
            if matches!(
                e.kind(),
                std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
            ) =>
        {
            None
        }
        Err(e) => panic!("websocket: {e}"),
    }
}

fn field_f64(m: &DynamicMessage, path: &str) -> f64 {
    let mut parts = path.split('.');
    let mut v = m.get_field_by_name(parts.next().unwrap()).unwrap().into_owned();
    for p in parts {
        v = v.as_message().unwrap().get_field_by_name(p).unwrap().into_owned();
    }
    v.as_f64().unwrap()
}

#[test]
#[cfg_attr(debug_assertions, ignore = "slow without optimisation: run with --release")]
fn serve_shows_a_lockstep_run_to_a_websocket_client() {
    let names = ChannelNames::unique_for_test("serve");
    let stop = Stop::new();
    let (port_tx, port_rx) = std::sync::mpsc::channel();
    let serve_opts = ServeOptions {
        names: names.clone(),
        bind: "127.0.0.1:0".parse().unwrap(),
        urdf: Some(MODEL.into()),
        rate_hz: 50.0,
        accept_push: true,
        duration: None,
        token: TOKEN.into(),
        max_clients: 4,
        allow_remote: false,
        sole: Default::default(),
    };
    let server = {
        let stop = stop.clone();
        std::thread::spawn(move || serve::run(&serve_opts, &stop, |p| port_tx.send(p).unwrap()))
    };
    let port = port_rx
        .recv_timeout(Duration::from_secs(30))
        .expect("serve did not start");

    // Lock step: the plant steps only on the controller's answer; long enough for the
    // client to see everything, the test stops both when done.
    let plant_stop = Arc::new(AtomicBool::new(false));
    let plant_opts = RunOptions {
        mode: TimeMode::Lockstep,
        duration: Some(600.0),
        names: names.clone(),
        lockstep_timeout: Duration::from_secs(5),
        lockstep_start_timeout: Some(Duration::from_secs(60)),
        joint_info_period: 1.0,
        real_time_factor: 1.0,
        stop: Arc::clone(&plant_stop),
        node_name: "serve-test-plant".into(),
    };
    let plant = std::thread::spawn(move || {
        let model = wbc_dynamics::Model::from_urdf_file(MODEL).unwrap();
        let mut plant = Plant::new(model, &PlantConfig::default()).unwrap();
        wbc_plant::run::run(&mut plant, &plant_opts).unwrap()
    });
    let ctrl_stop = Arc::new(AtomicBool::new(false));
    let controller = {
        let names = names.clone();
        let ctrl_stop = Arc::clone(&ctrl_stop);
        std::thread::spawn(move || {
            let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/controller.toml");
            let loaded = LoadedConfig::from_file(path).unwrap();
            let model = loaded.load_model().unwrap();
            let mut cfg = loaded.config;
            cfg.loop_.mode = LoopMode::Lockstep;
            let mut d = Daemon::new(
                cfg,
                model,
                LoopMode::Lockstep,
                names,
                Arc::new(LoopHealth::default()),
            )
            .unwrap();
            wbc_controller::run::run(&mut d, &ctrl_stop, None).unwrap()
        })
    };

    let mut ws = connect(port);
    let mut channels: BTreeMap<u64, Advertised> = BTreeMap::new();
    let mut received: BTreeMap<String, usize> = BTreeMap::new();
    let mut decoded: BTreeMap<String, DynamicMessage> = BTreeMap::new();
    let mut urdf_len = None;
    let mut pushed = false;
    let mut push_seen = false;
    let mut statuses: Vec<String> = Vec::new();
    let mut base_positions = std::collections::HashSet::new();
    let want: Vec<String> = [
        names.service_name(Channel::Telemetry),
        names.service_name(Channel::JointState),
        names.service_name(Channel::GroundTruth),
        names.service_name(Channel::Ft(FtSensor::LeftFoot)),
        names.service_name(Channel::Ft(FtSensor::RightLeg)),
        TF_TOPIC.to_string(),
        FIGURE_TOPIC.to_string(),
        CONTACT_TOPIC.to_string(),
    ]
    .into();
    let push_topic = names.service_name(Channel::Push);
    send_json(
        &mut ws,
        serde_json::json!({"op": "getParameters", "parameterNames": [URDF_PARAMETER], "id": "urdf"}),
    );
    let start = Instant::now();
    loop {
        let all = want.iter().all(|t| received.contains_key(t));
        // Each push answered: taken by the plant, refused by the plant (beyond its
        // [push_limits]), refused by the server (a negative duration).
        let answered = ["accepted", "refused by the plant", "push refused: duration_s"]
            .iter()
            .all(|k| statuses.iter().any(|s| s.contains(k)));
        if all && urdf_len.is_some() && push_seen && answered {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(240),
            "timed out: advertised {:?}, received {received:?}, URDF {urdf_len:?}, push seen {push_seen}, statuses {statuses:?}",
            channels.values().map(|c| &c.topic).collect::<Vec<_>>()
        );
        // Once the controller balances, push the chest sideways through the server.
        let balancing = decoded
            .get(&want[0])
            .is_some_and(|t| t.get_field_by_name("controller_state").unwrap().as_u32() == Some(3));
        if balancing && !pushed {
            send_json(
                &mut ws,
                serde_json::json!({"op": "advertise", "channels": [
                    {"id": 7, "topic": push_topic, "encoding": "json", "schemaName": "wbc.PushJson"}]}),
            );
            for body in [
                // 1.8 N·s: within what other processes may send ([push_requests]), and long
                // enough to be seen at the server's rate: lock step runs about 7× faster than
                // real time here, so 0.9 s of simulated time is some 130 ms of the server's
                // 20 ms rounds (a 0.19 s push was 27 ms, and missed under load).
                serde_json::json!({"link": "chest", "force": [0.0, 2.0, 0.0], "duration_s": 0.9}),
                serde_json::json!({"link": "chest", "force": [0.0, 1e9, 0.0], "duration_s": 0.5}),
                serde_json::json!({"link": "chest", "force": [0.0, 1.0, 0.0], "duration_s": -1.0}),
            ] {
                let mut frame = vec![0x01u8];
                frame.extend_from_slice(&7u32.to_le_bytes());
                frame.extend_from_slice(body.to_string().as_bytes());
                ws.send(Message::binary(frame)).unwrap();
                // One at a time: the plant acknowledges the last push it took.
                std::thread::sleep(Duration::from_millis(50));
            }
            pushed = true;
        }
        let Some(msg) = read(&mut ws) else { continue };
        match msg {
            Message::Text(t) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                match v["op"].as_str() {
                    Some("advertise") => {
                        let mut subs = Vec::new();
                        for c in v["channels"].as_array().unwrap() {
                            let id = c["id"].as_u64().unwrap();
                            assert_eq!(c["encoding"], "protobuf", "{c}");
                            let schema = base64::engine::general_purpose::STANDARD
                                .decode(c["schema"].as_str().unwrap())
                                .unwrap();
                            let pool = DescriptorPool::decode(schema.as_slice()).unwrap();
                            let desc = pool
                                .get_message_by_name(c["schemaName"].as_str().unwrap())
                                .unwrap();
                            let topic = c["topic"].as_str().unwrap().to_string();
                            channels.insert(id, Advertised { topic, desc });
                            subs.push(serde_json::json!({"id": id, "channelId": id}));
                        }
                        send_json(
                            &mut ws,
                            serde_json::json!({"op": "subscribe", "subscriptions": subs}),
                        );
                    }
                    Some("status") => statuses.push(v["message"].as_str().unwrap_or_default().to_string()),
                    Some("parameterValues") => {
                        let p = &v["parameters"][0];
                        assert_eq!(p["name"], URDF_PARAMETER);
                        let text = p["value"].as_str().unwrap();
                        assert!(text.contains("<robot"), "not a URDF");
                        urdf_len = Some(text.len());
                    }
                    _ => {}
                }
            }
            Message::Binary(b) => {
                // 0x01 message data: subscription id (= channel id here), log time, payload.
                if b.first() != Some(&0x01) {
                    continue;
                }
                let sub = u32::from_le_bytes(b[1..5].try_into().unwrap()) as u64;
                let c = &channels[&sub];
                let m = DynamicMessage::decode(c.desc.clone(), &b[13..]).unwrap();
                *received.entry(c.topic.clone()).or_default() += 1;
                if c.topic == want[2] {
                    push_seen |= field_f64(&m, "external_wrench.force.y") == 2.0;
                    let p = ["x", "y", "z"].map(|a| field_f64(&m, &format!("base_position.{a}")).to_bits());
                    base_positions.insert(p);
                }
                decoded.insert(c.topic.clone(), m);
            }
            _ => {}
        }
    }
    stop.request();
    ctrl_stop.store(true, std::sync::atomic::Ordering::Relaxed);
    plant_stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let report = server.join().unwrap().unwrap();
    let _ = controller.join();
    let _ = plant.join();

    for t in &want {
        assert!(channels.values().any(|c| c.topic == *t), "{t} not advertised");
    }
    assert_eq!(
        report.pushes, 2,
        "two forwarded to the plant, one refused by the server"
    );
    // Each forwarded push has its own seq (every push was stamped seq 1 before).
    let seqs: std::collections::BTreeSet<u64> = statuses
        .iter()
        .filter_map(|s| s.strip_prefix("push ")?.split([':', ' ']).next()?.parse().ok())
        .collect();
    assert_eq!(seqs.len(), 2, "{statuses:?}");
    assert!(urdf_len.unwrap() > 100_000);
    // The transforms cover the whole URDF tree (212 joints + world → root link), then the
    // controller's world, and the root hangs from the world at a base position the ground
    // truth reported (the server sends the ground truth and the transforms made from it in
    // the same round).
    let tf = &decoded[TF_TOPIC];
    let transforms = tf.get_field_by_name("transforms").unwrap();
    let list = transforms.as_list().unwrap();
    assert_eq!(list.len(), 214);
    let controller_world = list[213].as_message().unwrap();
    assert_eq!(
        controller_world
            .get_field_by_name("child_frame_id")
            .unwrap()
            .as_str(),
        Some("wbc_world")
    );
    let root = list[0].as_message().unwrap();
    assert_eq!(
        root.get_field_by_name("parent_frame_id").unwrap().as_str(),
        Some("world")
    );
    assert_eq!(
        root.get_field_by_name("child_frame_id").unwrap().as_str(),
        Some("root_link")
    );
    let p = ["x", "y", "z"].map(|a| field_f64(root, &format!("translation.{a}")).to_bits());
    assert!(
        base_positions.contains(&p),
        "the root transform {:?} is no base position of the ground truth",
        p.map(f64::from_bits)
    );
}
