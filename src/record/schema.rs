//! The schema contract of recorded messages: every type written to a recording declares its
//! own JSON schema; nothing is inferred from a message.

use serde_json::Value;

/// A message type with a fixed JSON schema (`jsonschema` encoding in the MCAP file). Each
/// type has its own [`RecordSchema::SCHEMA_NAME`] (`flockd.*` for flockd's types,
/// `foxglove.*` for Foxglove's well-known types).
pub trait RecordSchema {
    /// The schema name Foxglove shows (e.g. `foxglove.PosesInFrame`).
    const SCHEMA_NAME: &'static str;
    fn json_schema() -> Value;
}
