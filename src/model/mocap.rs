//! Motion-capture frames as every source delivers them and the core consumes them.
//!
//! Contract: positions are in flockd's world frame (metres, z up), orientations body → world;
//! `BodySample::name` is flockd's name for the body (the drone's mocap name after the
//! config's body mapping, else the system's own name). Sources (`crate::mocap`) build these;
//! the station's tracker validates and filters them.

use std::time::Duration;

use super::{Quat, Vec3};

/// One rigid body in one frame.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BodySample {
    /// flockd's name for the body (see the module docs): the mapped name, or the system's
    /// own name (or the stringified id) when no mapping is configured.
    pub name: String,
    /// Numeric id where the system has one.
    pub id: Option<i32>,
    pub position: Vec3,
    /// `None` when the system gives position only.
    pub orientation: Option<Quat>,
    /// The system's own "tracked" flag for this body in this frame.
    pub tracked: bool,
}

/// One mocap frame.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MocapFrame {
    /// The system's frame counter.
    pub frame_number: u64,
    /// The system's own timestamp of the exposure, seconds, when it sends one.
    pub source_time_s: Option<f64>,
    /// When flockd received it (time since the start of the run).
    pub received_at: Duration,
    pub bodies: Vec<BodySample>,
}
