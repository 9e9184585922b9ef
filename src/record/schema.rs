//! The schema contract of recorded messages: every type written to a recording declares its
//! own schema and encoding; nothing is inferred from a message.
//!
//! Two encodings ([`RecordMessage`]): JSON with a JSON schema (`json` / `jsonschema`, every
//! [`RecordSchema`] type that is `Serialize`), and Protocol Buffers with a
//! `FileDescriptorSet` (`protobuf` / `protobuf`, the types that implement
//! [`RecordMessage`] themselves: Foxglove's well-known types and flockd's compact ones).

use serde::Serialize;
use serde_json::Value;

/// MCAP's message encoding `json` (schema encoding `jsonschema`).
pub const JSON: &str = "json";
/// MCAP's schema encoding of JSON messages.
pub const JSON_SCHEMA: &str = "jsonschema";
/// MCAP's message and schema encoding `protobuf`.
pub const PROTOBUF: &str = "protobuf";

/// A message type with a fixed JSON schema (`jsonschema` encoding in the MCAP file). Each
/// type has its own [`RecordSchema::SCHEMA_NAME`] (`flockd.*` for flockd's types).
pub trait RecordSchema {
    /// The schema name Foxglove shows (e.g. `flockd.DroneStatus`).
    const SCHEMA_NAME: &'static str;
    fn json_schema() -> Value;
}

/// A message type as written to a recording or a live channel: its schema (name,
/// encoding, bytes) and its encoder.
pub trait RecordMessage {
    /// The schema name (`flockd.StationInputs`, `foxglove.SceneUpdate`, …): for protobuf,
    /// the fully qualified message name.
    const SCHEMA_NAME: &'static str;
    /// `json` or `protobuf`.
    const MESSAGE_ENCODING: &'static str;
    /// `jsonschema` or `protobuf`.
    const SCHEMA_ENCODING: &'static str;
    /// The schema: a JSON schema as text, or an encoded `FileDescriptorSet`.
    fn schema_data() -> Vec<u8>;
    /// The message bytes.
    fn encode(&self) -> Result<Vec<u8>, String>;
}

impl<T: Serialize + RecordSchema> RecordMessage for T {
    const SCHEMA_NAME: &'static str = <T as RecordSchema>::SCHEMA_NAME;
    const MESSAGE_ENCODING: &'static str = JSON;
    const SCHEMA_ENCODING: &'static str = JSON_SCHEMA;
    fn schema_data() -> Vec<u8> {
        T::json_schema().to_string().into_bytes()
    }
    fn encode(&self) -> Result<Vec<u8>, String> {
        serde_json::to_vec(self).map_err(|e| e.to_string())
    }
}
