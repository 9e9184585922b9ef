//! Recordings: one MCAP file per run, typed messages with declared schemas (Foxglove opens
//! them), compressed in indexed chunks, and a streaming reader that tells a torn file from a
//! corrupt one.
//!
//! Contract:
//! - [`Recorder::create`] opens the file exclusively (an existing file is refused, never
//!   truncated: [`RecordError::Exists`]; drivers call [`refuse_existing`] before they create
//!   anything) and writes the run header (`/flockd/run`: start time, flockd version, the
//!   config as TOML, [`FORMAT_VERSION`]). [`Recorder::write_typed`] appends one JSON message
//!   on a topic at `now` (time since the run start); `log_time` = run start (Unix ns) + `now`.
//! - Format 2: messages go into chunks compressed as `[recording] compression` says (`zstd`
//!   by default, `lz4`, `none`), closed at [`writer::CHUNK_SIZE`] uncompressed bytes and
//!   at least once per second of `now` ([`writer::FLUSH_INTERVAL`]), and on
//!   [`Recorder::flush`] / [`Recorder::finish`]; each chunk is built in memory and written
//!   whole. [`Recorder::finish`] writes message indexes, chunk indexes, statistics and the
//!   summary. A crash or Ctrl-C therefore loses at most the last second and tears the file
//!   at a record boundary or inside one record; [`RecordingStream`] reads everything before
//!   the tear and reports where it is ([`RecordingEnd::Torn`]).
//! - Each mocap frame is stored once (`/mocap/frames`; `/station/inputs` counts them).
//! - Encodings: every type declares its schema and encoding ([`RecordMessage`], one name per
//!   type), none is inferred: Foxglove's well-known types are `protobuf` with a
//!   `FileDescriptorSet` ([`foxglove`], [`proto`]), and so are the mocap frames
//!   (`flockd.MocapFrame`, [`frames`]), the packet batches (`flockd.PacketBatch`,
//!   [`packets`]) and the input batches (`flockd.StationInputsBatch`, [`inputs`]);
//!   flockd's other types are `json` with a JSON schema ([`RecordSchema`]).
//! - Readers stream ([`RecordingStream`]: bounded memory, CRCs checked, torn vs corrupt);
//!   [`RecordingReader`] collects a stream in memory for tests and small files. Format-1
//!   files (unchunked, frames inside `/station/inputs`) read the same way.
//! - Reading never panics on a damaged file: every problem is a [`RecordError`] or an end
//!   state.
//! - Drivers publish through [`Publisher`]: each message encoded once, written to the
//!   recording and served live ([`crate::live`]) from the same bytes.

mod error;
pub mod foxglove;
pub mod frames;
pub mod inputs;
pub mod messages;
pub mod names;
pub mod packets;
pub mod proto;
mod publish;
mod reader;
pub mod schema;
pub mod view;
mod writer;

pub use error::RecordError;
pub use inputs::{InputsBatch, INPUTS_BATCH_PERIOD};
pub use messages::{
    DriverMessage, FoxglovePose, FoxgloveQuaternion, FoxgloveTime, FoxgloveVector3, InputsMessage,
    OperatorMessage, PacketDirection, PacketRecord, PosesInFrame, RadioStatsMessage, RunInfo,
};
pub use packets::{BatchedPacket, PacketBatch, PacketFate, PACKET_BATCH_PERIOD};
pub use publish::Publisher;
pub use reader::{
    ChannelInfo, LastGoodRecord, RecordedMessage, RecordingEnd, RecordingReader, RecordingStream,
    MAX_RECORD_LEN,
};
pub use schema::{RecordMessage, RecordSchema};
pub use writer::{refuse_existing, Recorder};

/// Topic names used by flockd's drivers.
pub mod topics {
    /// [`super::RunInfo`]: the first message of every recording.
    pub const RUN: &str = "/flockd/run";
    /// `crate::mocap::MocapFrame` as received.
    pub const MOCAP_FRAMES: &str = "/mocap/frames";
    /// Mocap poses of all drones in `foxglove.PosesInFrame` layout (format 1; format 2 writes
    /// per-drone poses, see [`super::view`]).
    pub const MOCAP_POSES: &str = "/mocap/poses";
    /// The station core's events (tracker state, plans, setpoints, phases, failsafes).
    pub const STATION_EVENTS: &str = "/station/events";
    /// Per-radio [`super::PacketBatch`]es (formats 2–4; one [`super::PacketRecord`] per
    /// message in format 1): `/radio/<name>/packets`.
    pub fn radio_packets(radio: &str) -> String {
        format!("/radio/{radio}/packets")
    }
    /// Per-radio [`super::RadioStatsMessage`]s, once per second: `/radio/<name>/stats`.
    pub fn radio_stats(radio: &str) -> String {
        format!("/radio/{radio}/stats")
    }
    /// The station core's inputs ([`super::InputsMessage`]) of every step that had any (sim
    /// driver, fixed grid) or of every step (fly driver): one message per step in formats
    /// 1–3, [`super::InputsBatch`]es of 100 ms in format 4.
    pub const STATION_INPUTS: &str = "/station/inputs";
    /// The driver description ([`super::DriverMessage`]), written once.
    pub const STATION_DRIVER: &str = "/station/driver";
    /// Operator commands ([`super::OperatorMessage`]): control socket, Ctrl-C, scripted.
    pub const OPERATOR: &str = "/operator/commands";
}

/// The recording format written ([`RunInfo::recording_format`]): 4 = format 3 with the
/// packet batches in protobuf (raw bytes as bytes, [`packets`]), float32 mocap vectors
/// as `float`s ([`frames`]) and the steps' inputs in protobuf batches ([`inputs`]). 3 = format 2 with
/// Foxglove's well-known types (`/tf`, `/scene`, `/drones/<name>/pose`, `/log`) and the mocap
/// frames ([`frames`]) in protobuf. 2 = chunked, each mocap frame once (on `/mocap/frames`, counted by
/// `/station/inputs`), packets batched with raw bytes, everything JSON. Files without the
/// field are format 1 (unchunked JSON, frames inside the inputs).
pub const FORMAT_VERSION: u32 = 4;

/// The MCAP profile string written in the header (none of the well-known profiles).
pub const PROFILE: &str = "";
/// The MCAP library string written in the header.
pub const LIBRARY: &str = concat!("flockd ", env!("CARGO_PKG_VERSION"));
