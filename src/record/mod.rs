//! Recordings: one MCAP file per run, JSON messages with JSON schemas (Foxglove opens them),
//! and a reader that survives a torn file.
//!
//! Contract:
//! - [`Recorder::create`] opens the file and writes the run header (`/flockd/run`: start time,
//!   flockd version, the config as TOML). [`Recorder::write`] appends one JSON message on a
//!   topic at `now` (time since the run start); `log_time` = run start (Unix ns) + `now`.
//! - Messages are written **unchunked** (each one a complete MCAP Message record) through a
//!   buffered file, flushed at least once per second of `now` and on [`Recorder::flush`] /
//!   [`Recorder::finish`]. A crash or Ctrl-C therefore loses at most the last second and at
//!   most one partial record; [`RecordingReader`] reads everything before the tear and
//!   reports where it is ([`RecordingEnd::Torn`]: byte offset and the last good record).
//! - Encodings: message encoding `json`, schema encoding `jsonschema`. Types in
//!   [`messages`] carry hand-written schemas ([`RecordSchema`]); any other `Serialize` value
//!   gets a schema inferred from its first message (permissive: no required fields).
//!   Poses are also written in Foxglove's `foxglove.PosesInFrame` layout ([`PosesInFrame`]).
//! - Reading never panics on a damaged file: every problem is a [`RecordError`] or a torn end.

mod error;
pub mod messages;
mod reader;
pub mod schema;
mod writer;

pub use error::RecordError;
pub use messages::{
    DriverMessage, FoxglovePose, FoxgloveQuaternion, FoxgloveTime, FoxgloveVector3, InputsMessage,
    OperatorMessage, PacketDirection, PacketRecord, PosesInFrame, RadioStatsMessage, RunInfo,
};
pub use reader::{ChannelInfo, LastGoodRecord, RecordedMessage, RecordingEnd, RecordingReader};
pub use schema::RecordSchema;
pub use writer::Recorder;

/// Topic names used by flockd's drivers.
pub mod topics {
    /// [`super::RunInfo`]: the first message of every recording.
    pub const RUN: &str = "/flockd/run";
    /// `crate::mocap::MocapFrame` as received.
    pub const MOCAP_FRAMES: &str = "/mocap/frames";
    /// Mocap poses of all drones in `foxglove.PosesInFrame` layout.
    pub const MOCAP_POSES: &str = "/mocap/poses";
    /// The station core's events (tracker state, plans, setpoints, phases, failsafes).
    pub const STATION_EVENTS: &str = "/station/events";
    /// Per-radio [`super::PacketRecord`]s: `/radio/<name>/packets`.
    pub fn radio_packets(radio: &str) -> String {
        format!("/radio/{radio}/packets")
    }
    /// Per-radio [`super::RadioStatsMessage`]s, once per second: `/radio/<name>/stats`.
    pub fn radio_stats(radio: &str) -> String {
        format!("/radio/{radio}/stats")
    }
    /// The station core's inputs ([`super::InputsMessage`]), one message per step that had
    /// any (sim driver, fixed grid) or per step (fly driver).
    pub const STATION_INPUTS: &str = "/station/inputs";
    /// The driver description ([`super::DriverMessage`]), written once.
    pub const STATION_DRIVER: &str = "/station/driver";
    /// Operator commands ([`super::OperatorMessage`]): control socket, Ctrl-C, scripted.
    pub const OPERATOR: &str = "/operator/commands";
}

/// The MCAP profile string written in the header (none of the well-known profiles).
pub const PROFILE: &str = "";
/// The MCAP library string written in the header.
pub const LIBRARY: &str = concat!("flockd ", env!("CARGO_PKG_VERSION"));
