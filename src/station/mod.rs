//! The station core (pure): tracker, planner glue, separation, streamer, scheduler, flight
//! phases, safety, crash detection.
//!
//! One core, three drivers (`sim`, `fly`, `replay`): the core never does I/O, never reads a
//! clock, never spawns threads (the planner may use rayon inside). Time is an argument
//! (`now` since the start of the run), randomness is a seeded `ChaCha8Rng` from the config,
//! so the core is a deterministic function of its inputs and replays bit for bit.

pub mod config;
pub mod core;
pub mod crash;
pub mod evidence;
pub mod flight;
pub mod intent;
pub mod io;
pub mod onboard_piece;
pub mod packets;
pub mod phase_barrier;
pub mod planner;
pub mod preflight;
pub mod rate_plan;
pub mod remote;
pub mod safety;
pub mod scheduler;
pub mod separation;
pub mod streamer;
pub mod swarm_member;
pub mod tracker;
pub mod trajectory;

pub use self::config::{StationConfig, StationDrone, StationRadio};
pub use self::core::{Station, StationError, StationOptions};
pub use io::{
    LinkOutcome, OperatorCommand, PacketOutcome, PlanAnswer, PlanRequest, StationEvent,
    StationInputs, StationOutputs,
};

/// Seconds from a config value as a `Duration`, never panicking (see `model::saturating`).
pub use crate::model::saturating_secs;

/// Serde helper: a `Duration` as floating-point seconds.
pub mod duration_secs {
    use std::time::Duration;

    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(d: &Duration, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(d.as_secs_f64())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Duration, D::Error> {
        let secs = f64::deserialize(d)?;
        Duration::try_from_secs_f64(secs).map_err(serde::de::Error::custom)
    }
}
