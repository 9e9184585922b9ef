//! Motion-capture sources: the source trait and one adapter per system.
//!
//! Contract: a source yields `MocapFrame`s already converted to flockd's world frame
//! (metres, z up, quaternion body→world). Decoders (`natnet`, `vrpn`, `qualisys` wire
//! formats) are pure functions on bytes; socket handling lives beside them and runs on its
//! own thread or tokio task, handing frames over a channel. `poll` never blocks.
//! Validation (NaN, absurd jumps, stale timestamps) happens before frames reach the
//! planner; rejected samples are counted, never passed on.
//!
//! Layout: pure parts — `frame_convert` (axes, units), `mapping` (rigid body ↔ flockd
//! name), `validate` (NaN, jumps, staleness), `pipeline` (the three in order, plus
//! statistics), and each system's decoder (`natnet::decode`, `vrpn::wire`/`vrpn::session`,
//! `qualisys::decode`); edges — `worker` (socket threads behind a channel) and each system's
//! client loop; `open::open_source` builds a source from the config.
//!
//! Names: `BodySample::name` is flockd's name for the body after the `[[mocap.bodies]]`
//! mapping (the drone's mocap name); without a mapping it is the system's own name.

use std::time::Duration;

pub mod config;
pub mod frame_convert;
#[doc(hidden)]
pub mod fuzz_bodies;
pub mod mapping;
pub mod natnet;
pub mod open;
pub mod pipeline;
pub mod qualisys;
pub mod qualisys_frame;
pub mod replay;
pub mod sim;
pub mod validate;
pub mod vrpn;
pub mod worker;

pub use open::open_source;
pub use pipeline::{BodyStatistics, LinkStatistics, SourceStatistics};

pub use crate::model::{BodySample, MocapFrame};

#[derive(Debug, thiserror::Error)]
pub enum MocapError {
    #[error("mocap source {source_name}: {detail}")]
    Io { source_name: String, detail: String },
    #[error("mocap source {source_name}: connection lost: {detail}")]
    Disconnected { source_name: String, detail: String },
    #[error("mocap source {source_name}: bad config: {detail}")]
    Config { source_name: String, detail: String },
}

/// A stream of mocap frames.
pub trait MocapSource: Send {
    fn name(&self) -> &str;
    /// Every frame that arrived up to `now`, oldest first. Never blocks.
    fn poll(&mut self, now: Duration) -> Result<Vec<MocapFrame>, MocapError>;
    /// Counters (frames, drops by reason, per-body rate and latency), when the source keeps
    /// them. The real-system sources do; the default is `None`.
    fn statistics(&self) -> Option<SourceStatistics> {
        None
    }
}
