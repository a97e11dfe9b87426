//! `serve`'s Foxglove messages against the `foxglove` crate's own encoder and parser (the
//! reference implementation of the protocol; a dev-dependency only): what `serve` sends
//! parses there into the same values, and what that crate's clients send parses here.

use foxglove::websocket::ws_protocol::client as fx_client;
use foxglove::websocket::ws_protocol::server::ServerMessage as FxServer;
use foxglove::websocket::ws_protocol::JsonMessage;
use wbc_probe::serve::protocol::{self, ChannelAd, ClientMessage, Level, ServerMessage, Subscription};

#[test]
fn what_serve_sends_parses_in_the_reference() {
    let info = ServerMessage::ServerInfo {
        name: "wbc-probe",
        capabilities: vec!["parameters", "clientPublish"],
        supported_encodings: vec!["json"],
        metadata: Default::default(),
        session_id: "17".into(),
    }
    .to_json();
    let FxServer::ServerInfo(i) = FxServer::parse_json(&info).unwrap() else {
        panic!("{info}")
    };
    assert_eq!(i.name, "wbc-probe");
    assert_eq!(i.capabilities.len(), 2);
    assert_eq!(i.supported_encodings, ["json"]);
    assert_eq!(i.session_id.as_deref(), Some("17"));

    let ads = [ChannelAd {
        id: 4,
        topic: "/wbc/telemetry:o".into(),
        encoding: "protobuf".into(),
        schema_name: "wbc.Telemetry".into(),
        schema_encoding: "protobuf".into(),
        schema: "CgA=".into(),
    }];
    let ad = ServerMessage::Advertise { channels: &ads }.to_json();
    let FxServer::Advertise(a) = FxServer::parse_json(&ad).unwrap() else {
        panic!("{ad}")
    };
    let c = &a.channels[0];
    assert_eq!(
        (c.id, &*c.topic, &*c.encoding, &*c.schema_name),
        (4, "/wbc/telemetry:o", "protobuf", "wbc.Telemetry")
    );
    assert_eq!(c.schema_encoding.as_deref(), Some("protobuf"));

    for (level, n) in [(Level::Info, 0), (Level::Warning, 1), (Level::Error, 2)] {
        let s = protocol::status(level, "push 3: accepted");
        let FxServer::Status(st) = FxServer::parse_json(&s).unwrap() else {
            panic!("{s}")
        };
        assert_eq!(st.message, "push 3: accepted");
        assert_eq!(st.level as u8, n);
    }

    let pv = ServerMessage::ParameterValues {
        parameters: vec![protocol::ParameterValue {
            name: "/robot_description",
            value: "<robot/>",
        }],
        id: Some("u"),
    }
    .to_json();
    let FxServer::ParameterValues(p) = FxServer::parse_json(&pv).unwrap() else {
        panic!("{pv}")
    };
    assert_eq!(p.id.as_deref(), Some("u"));
    assert_eq!(p.parameters[0].name, "/robot_description");
    assert!(format!("{:?}", p.parameters[0].value).contains("<robot/>"));

    let frame = protocol::message_data(9, 1_700_000_000_000_000_000, b"\x08\x01");
    let FxServer::MessageData(m) = FxServer::parse_binary(&frame).unwrap() else {
        panic!("not message data")
    };
    assert_eq!(
        (m.subscription_id, m.log_time, &*m.data),
        (9, 1_700_000_000_000_000_000, &b"\x08\x01"[..])
    );
}

#[test]
fn what_a_reference_client_sends_parses_in_serve() {
    let sub = fx_client::Subscribe::new([
        fx_client::Subscription::new(1, 10),
        fx_client::Subscription::new(2, 11),
    ]);
    let m: ClientMessage = serde_json::from_str(&sub.to_string()).unwrap();
    assert_eq!(
        m,
        ClientMessage::Subscribe {
            subscriptions: vec![
                Subscription {
                    id: 1,
                    channel_id: 10
                },
                Subscription {
                    id: 2,
                    channel_id: 11
                }
            ]
        }
    );
    let un = fx_client::Unsubscribe::new([1, 2]);
    let m: ClientMessage = serde_json::from_str(&un.to_string()).unwrap();
    assert_eq!(
        m,
        ClientMessage::Unsubscribe {
            subscription_ids: vec![1, 2]
        }
    );
    let gp = fx_client::GetParameters::new(["/robot_description"]).with_id("q");
    let m: ClientMessage = serde_json::from_str(&gp.to_string()).unwrap();
    assert_eq!(
        m,
        ClientMessage::GetParameters {
            parameter_names: vec!["/robot_description".into()],
            id: Some("q".into())
        }
    );
}
