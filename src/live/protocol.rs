//! The part of the Foxglove WebSocket protocol (subprotocol `foxglove.websocket.v1`) that
//! flockd serves: the server's `serverInfo`, `advertise` and `status` text messages, the
//! binary message-data frame, and the client's `subscribe` / `unsubscribe` requests.
//!
//! Contract: [`parse_client_message`] never panics; a request flockd does not serve (any
//! other `op`, malformed JSON) is an error string naming the problem, which the server
//! answers with a `status` message and otherwise ignores.

use serde::{Deserialize, Serialize};

/// The WebSocket subprotocol a Foxglove client asks for and the server confirms.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";

/// Opcode of the binary frame that carries one message on one subscription.
pub const MESSAGE_DATA_OPCODE: u8 = 0x01;

/// Bytes of a message-data frame before its payload (opcode, subscription id, log time).
pub const MESSAGE_DATA_HEADER: usize = 1 + 4 + 8;

/// `status` levels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatusLevel {
    Info = 0,
    Warning = 1,
    Error = 2,
}

/// One channel as advertised: a topic with its message encoding and schema.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct AdvertisedChannel {
    pub id: u32,
    pub topic: String,
    /// Message encoding (`json`).
    pub encoding: String,
    pub schema_name: String,
    /// The schema: a JSON schema's text for `json` channels, the base64 of a
    /// `FileDescriptorSet` for `protobuf` ones.
    pub schema: String,
    /// `jsonschema` for `json` channels, `protobuf` for `protobuf` ones.
    pub schema_encoding: String,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct ServerInfo<'a> {
    op: &'static str,
    name: &'a str,
    capabilities: [&'static str; 0],
    supported_encodings: [&'static str; 0],
    metadata: std::collections::BTreeMap<String, String>,
    session_id: &'a str,
}

/// The `serverInfo` message sent first to every client.
pub fn server_info(name: &str, session_id: &str) -> String {
    let info = ServerInfo {
        op: "serverInfo",
        name,
        capabilities: [],
        supported_encodings: [],
        metadata: Default::default(),
        session_id,
    };
    serde_json::to_string(&info).unwrap_or_default()
}

#[derive(Serialize)]
struct Advertise<'a> {
    op: &'static str,
    channels: &'a [AdvertisedChannel],
}

/// An `advertise` message for `channels`.
pub fn advertise(channels: &[AdvertisedChannel]) -> String {
    serde_json::to_string(&Advertise {
        op: "advertise",
        channels,
    })
    .unwrap_or_default()
}

#[derive(Serialize)]
struct Status<'a> {
    op: &'static str,
    level: u8,
    message: &'a str,
}

/// A `status` message shown to the client's user.
pub fn status(level: StatusLevel, message: &str) -> String {
    serde_json::to_string(&Status {
        op: "status",
        level: level as u8,
        message,
    })
    .unwrap_or_default()
}

/// One subscription a client asks for: its own id for a channel id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "camelCase")]
pub struct Subscription {
    pub id: u32,
    pub channel_id: u32,
}

/// A request from a client that flockd serves.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(tag = "op", rename_all = "camelCase")]
pub enum ClientMessage {
    Subscribe {
        subscriptions: Vec<Subscription>,
    },
    Unsubscribe {
        #[serde(rename = "subscriptionIds")]
        subscription_ids: Vec<u32>,
    },
}

/// Parse a client's text message; the error names what is wrong with it.
pub fn parse_client_message(text: &str) -> Result<ClientMessage, String> {
    serde_json::from_str(text).map_err(|e| {
        let op = serde_json::from_str::<serde_json::Value>(text)
            .ok()
            .and_then(|v| v.get("op").and_then(|o| o.as_str()).map(str::to_string));
        match op {
            Some(op) if op != "subscribe" && op != "unsubscribe" => {
                format!("operation {op:?} is not served by flockd (only subscribe and unsubscribe)")
            }
            _ => format!("bad request: {e}"),
        }
    })
}

/// The binary frame carrying `payload` on subscription `subscription`, logged at
/// `log_time_ns` (ns since the Unix epoch).
pub fn message_data(subscription: u32, log_time_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut frame = Vec::with_capacity(MESSAGE_DATA_HEADER + payload.len());
    frame.push(MESSAGE_DATA_OPCODE);
    frame.extend_from_slice(&subscription.to_le_bytes());
    frame.extend_from_slice(&log_time_ns.to_le_bytes());
    frame.extend_from_slice(payload);
    frame
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subscribe_and_unsubscribe_parse() {
        let s = parse_client_message(
            r#"{"op":"subscribe","subscriptions":[{"id":0,"channelId":3},{"id":1,"channelId":4}]}"#,
        )
        .unwrap();
        assert_eq!(
            s,
            ClientMessage::Subscribe {
                subscriptions: vec![
                    Subscription {
                        id: 0,
                        channel_id: 3
                    },
                    Subscription {
                        id: 1,
                        channel_id: 4
                    }
                ]
            }
        );
        let u = parse_client_message(r#"{"op":"unsubscribe","subscriptionIds":[1]}"#).unwrap();
        assert_eq!(
            u,
            ClientMessage::Unsubscribe {
                subscription_ids: vec![1]
            }
        );
    }

    #[test]
    fn unserved_and_malformed_requests_are_named() {
        let e = parse_client_message(r#"{"op":"getParameters","parameterNames":[]}"#).unwrap_err();
        assert!(e.contains("getParameters"), "{e}");
        let e =
            parse_client_message(r#"{"op":"subscribe","subscriptions":[{"id":"x"}]}"#).unwrap_err();
        assert!(e.starts_with("bad request"), "{e}");
        assert!(parse_client_message("not json").is_err());
    }

    #[test]
    fn message_data_frame_layout() {
        let f = message_data(7, 0x0102_0304_0506_0708, b"{}");
        assert_eq!(f[0], MESSAGE_DATA_OPCODE);
        assert_eq!(u32::from_le_bytes(f[1..5].try_into().unwrap()), 7);
        assert_eq!(
            u64::from_le_bytes(f[5..13].try_into().unwrap()),
            0x0102_0304_0506_0708
        );
        assert_eq!(&f[MESSAGE_DATA_HEADER..], b"{}");
    }

    #[test]
    fn advertise_uses_the_protocol_field_names() {
        let a = advertise(&[AdvertisedChannel {
            id: 1,
            topic: "/tf".into(),
            encoding: "json".into(),
            schema_name: "foxglove.FrameTransforms".into(),
            schema: "{}".into(),
            schema_encoding: "jsonschema".into(),
        }]);
        let v: serde_json::Value = serde_json::from_str(&a).unwrap();
        assert_eq!(v["op"], "advertise");
        assert_eq!(v["channels"][0]["schemaName"], "foxglove.FrameTransforms");
        assert_eq!(v["channels"][0]["schemaEncoding"], "jsonschema");
        let info: serde_json::Value = serde_json::from_str(&server_info("flockd", "s1")).unwrap();
        assert_eq!(info["op"], "serverInfo");
        assert_eq!(info["sessionId"], "s1");
    }
}
