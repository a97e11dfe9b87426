//! The part of the Foxglove WebSocket protocol (v1) that `serve` speaks: what it sends
//! (`serverInfo`, `advertise`, `status`, `parameterValues`, binary message data) and what it
//! takes (`subscribe`, `unsubscribe`, `advertise`/`unadvertise` of a client's channels,
//! `getParameters`, binary client message data). Anything else a client sends is ignored,
//! as the protocol asks. The shapes are those of the `foxglove` crate's own encoder (its
//! tests cross-check them).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// The subprotocols a client may offer, newest first (the Foxglove app offers the first;
/// older clients the second, whose v1 messages are the same).
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];

/// Binary opcode of server → client message data and of client → server message data.
pub const OP_MESSAGE_DATA: u8 = 0x01;

/// A channel the server offers.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct ChannelAd {
    pub id: u32,
    pub topic: String,
    pub encoding: String,
    pub schema_name: String,
    pub schema_encoding: String,
    /// The schema: base64 of a protobuf `FileDescriptorSet`.
    pub schema: String,
}

/// A parameter's value (`serve` has one: the URDF text).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParameterValue<'a> {
    pub name: &'a str,
    pub value: &'a str,
}

/// Status levels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Info = 0,
    Warning = 1,
    Error = 2,
}

/// What the server sends as text.
#[derive(Debug, Serialize)]
#[serde(tag = "op", rename_all = "camelCase", rename_all_fields = "camelCase")]
pub enum ServerMessage<'a> {
    ServerInfo {
        name: &'a str,
        capabilities: Vec<&'a str>,
        #[serde(skip_serializing_if = "Vec::is_empty")]
        supported_encodings: Vec<&'a str>,
        metadata: BTreeMap<String, String>,
        session_id: String,
    },
    Advertise {
        channels: &'a [ChannelAd],
    },
    Status {
        level: u8,
        message: &'a str,
        #[serde(skip_serializing_if = "Option::is_none")]
        id: Option<&'a str>,
    },
    ParameterValues {
        parameters: Vec<ParameterValue<'a>>,
        #[serde(skip_serializing_if = "Option::is_none")]
        id: Option<&'a str>,
    },
}

impl ServerMessage<'_> {
    pub fn to_json(&self) -> String {
        // Serialising these types cannot fail: strings, numbers and maps of strings.
        serde_json::to_string(self).unwrap_or_default()
    }
}

/// A status message.
pub fn status(level: Level, message: &str) -> String {
    ServerMessage::Status {
        level: level as u8,
        message,
        id: None,
    }
    .to_json()
}

/// A subscription a client asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct Subscription {
    pub id: u32,
    pub channel_id: u32,
}

/// A channel a client publishes on.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct ClientChannel {
    pub id: u32,
    pub topic: String,
    pub encoding: String,
}

/// What a client sends as text.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "op", rename_all = "camelCase", rename_all_fields = "camelCase")]
pub enum ClientMessage {
    Subscribe {
        subscriptions: Vec<Subscription>,
    },
    Unsubscribe {
        subscription_ids: Vec<u32>,
    },
    Advertise {
        channels: Vec<ClientChannel>,
    },
    Unadvertise {
        channel_ids: Vec<u32>,
    },
    GetParameters {
        parameter_names: Vec<String>,
        #[serde(default)]
        id: Option<String>,
    },
    /// Any other operation (`setParameters`, `subscribeParameterUpdates`, …): ignored.
    #[serde(other)]
    Other,
}

/// Server → client message data: opcode, subscription, log time (ns since the epoch),
/// payload.
pub fn message_data(subscription: u32, log_time_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(13 + payload.len());
    out.push(OP_MESSAGE_DATA);
    out.extend_from_slice(&subscription.to_le_bytes());
    out.extend_from_slice(&log_time_ns.to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// Client → server message data: the client's channel and the payload; `None` for another
/// opcode or a short frame.
pub fn client_message_data(frame: &[u8]) -> Option<(u32, &[u8])> {
    let (&op, rest) = frame.split_first()?;
    if op != OP_MESSAGE_DATA || rest.len() < 4 {
        return None;
    }
    let channel = u32::from_le_bytes(rest[..4].try_into().ok()?);
    Some((channel, &rest[4..]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn server_messages_have_the_protocols_shapes() {
        let info = ServerMessage::ServerInfo {
            name: "wbc-probe",
            capabilities: vec!["parameters", "clientPublish"],
            supported_encodings: vec!["json"],
            metadata: BTreeMap::new(),
            session_id: "7".into(),
        };
        let v: serde_json::Value = serde_json::from_str(&info.to_json()).unwrap();
        assert_eq!(v["op"], "serverInfo");
        assert_eq!(v["supportedEncodings"][0], "json");
        assert_eq!(v["sessionId"], "7");
        let s: serde_json::Value = serde_json::from_str(&status(Level::Error, "no")).unwrap();
        assert_eq!(
            s,
            serde_json::json!({"op": "status", "level": 2, "message": "no"})
        );
        let ad = [ChannelAd {
            id: 3,
            topic: "/t".into(),
            encoding: "protobuf".into(),
            schema_name: "wbc.T".into(),
            schema_encoding: "protobuf".into(),
            schema: "AA==".into(),
        }];
        let a: serde_json::Value =
            serde_json::from_str(&ServerMessage::Advertise { channels: &ad }.to_json()).unwrap();
        assert_eq!(a["channels"][0]["schemaName"], "wbc.T");
        assert_eq!(a["channels"][0]["schemaEncoding"], "protobuf");
    }

    #[test]
    fn client_messages_parse_and_unknown_ones_are_other() {
        let m: ClientMessage =
            serde_json::from_str(r#"{"op":"subscribe","subscriptions":[{"id":1,"channelId":10}]}"#).unwrap();
        assert_eq!(
            m,
            ClientMessage::Subscribe {
                subscriptions: vec![Subscription {
                    id: 1,
                    channel_id: 10
                }]
            }
        );
        let m: ClientMessage =
            serde_json::from_str(r#"{"op":"unsubscribe","subscriptionIds":[1,2]}"#).unwrap();
        assert_eq!(
            m,
            ClientMessage::Unsubscribe {
                subscription_ids: vec![1, 2]
            }
        );
        let m: ClientMessage = serde_json::from_str(
            r#"{"op":"advertise","channels":[{"id":5,"topic":"/r/push:i","encoding":"json","schemaName":"x"}]}"#,
        )
        .unwrap();
        assert!(matches!(m, ClientMessage::Advertise { channels } if channels[0].id == 5));
        let m: ClientMessage = serde_json::from_str(r#"{"op":"setParameters","parameters":[]}"#).unwrap();
        assert_eq!(m, ClientMessage::Other);
        assert!(serde_json::from_str::<ClientMessage>(r#"{"subscriptions":[]}"#).is_err());
    }

    #[test]
    fn binary_frames_round_trip() {
        let f = message_data(7, 42, b"abc");
        assert_eq!(f[0], OP_MESSAGE_DATA);
        assert_eq!(u32::from_le_bytes(f[1..5].try_into().unwrap()), 7);
        assert_eq!(u64::from_le_bytes(f[5..13].try_into().unwrap()), 42);
        assert_eq!(&f[13..], b"abc");
        let mut c = vec![OP_MESSAGE_DATA];
        c.extend_from_slice(&9u32.to_le_bytes());
        c.extend_from_slice(b"{}");
        assert_eq!(client_message_data(&c), Some((9, &b"{}"[..])));
        assert_eq!(client_message_data(&[OP_MESSAGE_DATA, 1, 2]), None);
        assert_eq!(client_message_data(&[2, 0, 0, 0, 0]), None);
    }
}
