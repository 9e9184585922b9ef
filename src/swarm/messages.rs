//! The messages stations of one swarm exchange.
//!
//! Contract: every message is a [`SwarmMessage`] — the swarm's name, the sending station's
//! name, the sender's clock stamp (`sent_at`, seconds since the sender's run started; only
//! differences between two messages of one sender are meaningful), a per-sender sequence
//! number, and one [`SwarmBody`]. Bodies are tagged by `kind` and are plain JSON (vectors are
//! `[x, y, z]` arrays, quaternions `[i, j, k, w]`, phases snake_case strings), so a client in
//! any language can read them. [`SwarmMessage::topic`] names the stream a body belongs to
//! (`states`, `poses`, `phase`, `command`); a transport may use it in its key expressions.
//!
//! Times inside bodies (`stamp`) are on the sender's clock, like `sent_at`; a receiver
//! relates them to its own clock only through the local time it received the message
//! ([`ReceivedSwarmMessage::received_at`]) and the age the sender declares (`sent_at -
//! stamp`), never by comparing clocks of two machines.

use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::model::Vec3;
use crate::station::flight::{DronePhase, SwarmPhase};

/// One message of one station to the rest of the swarm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SwarmMessage {
    /// The swarm's name (`[swarm] name`); receivers ignore other swarms' messages.
    pub swarm: String,
    /// The sending station (`[swarm] station`).
    pub station: String,
    /// The sender's clock when it sent this, seconds since its run started.
    pub sent_at: f64,
    /// Per-sender sequence number, 0, 1, … in sending order.
    pub seq: u64,
    pub body: SwarmBody,
}

/// What a [`SwarmMessage`] says.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SwarmBody {
    /// The station's drones as its tracker sees them (every drone, every period).
    States { drones: Vec<RemoteDroneState> },
    /// The mocap bodies the station read (when it reads mocap), as received.
    Poses {
        frame_number: u64,
        bodies: Vec<PoseSample>,
    },
    /// The station's swarm phase and what it is ready for: the phase barrier.
    Phase {
        phase: SwarmPhase,
        /// The next phase this station is ready to enter (`take_off` when armed and ready,
        /// `land` when its flock time is over or it must land); `None` when not ready.
        ready_for: Option<SwarmPhase>,
        /// Drones this station flies.
        drones: usize,
        /// Of those, how many are airborne.
        airborne: usize,
    },
    /// An operator or failsafe command every station obeys.
    Command {
        command: SwarmCommand,
        /// Why (operator on which station, failsafe, …), for logs.
        reason: String,
    },
}

/// A command forwarded to the whole swarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SwarmCommand {
    Takeoff,
    Land,
    EmergencyStop,
}

/// One drone of a station, as that station's tracker sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RemoteDroneState {
    /// The drone's name (unique in the swarm).
    pub name: String,
    /// Last tracked position, m (world frame).
    pub position: Vec3,
    /// Last tracked velocity, m/s.
    pub velocity: Vec3,
    /// Standard deviation of the tracked position per axis, m.
    pub position_std_m: f64,
    /// When `position` was measured, on the sender's clock (s since its run started).
    pub stamp: f64,
    /// The sender's tracker holds a fresh pose of it.
    pub tracked: bool,
    /// In the air (taking off, flocking, holding, landing, lost in the air, stopping).
    pub airborne: bool,
    /// Its phase at the sender.
    pub phase: DronePhase,
}

/// One mocap body as a station received it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseSample {
    pub name: String,
    pub position: Vec3,
    /// `[i, j, k, w]`; absent when the mocap gives positions only.
    pub orientation: Option<[f64; 4]>,
}

impl SwarmMessage {
    /// The sending station's name.
    pub fn station(&self) -> &str {
        &self.station
    }

    /// The stream this message belongs to: `states`, `poses`, `phase` or `command`.
    pub fn topic(&self) -> &'static str {
        self.body.topic()
    }
}

impl SwarmBody {
    /// Every topic, in a fixed order.
    pub const TOPICS: [&'static str; 4] = ["states", "poses", "phase", "command"];

    /// See [`SwarmMessage::topic`].
    pub fn topic(&self) -> &'static str {
        match self {
            SwarmBody::States { .. } => "states",
            SwarmBody::Poses { .. } => "poses",
            SwarmBody::Phase { .. } => "phase",
            SwarmBody::Command { .. } => "command",
        }
    }
}

/// A message as a station received it: what the core takes as input (and recordings keep).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "received", rename_all = "snake_case")]
pub enum ReceivedSwarmMessage {
    /// A message, with the receiver's station time of its arrival.
    Message {
        #[serde(with = "crate::station::duration_secs")]
        received_at: Duration,
        message: SwarmMessage,
    },
    /// The bus saw a station appear.
    Joined {
        #[serde(with = "crate::station::duration_secs")]
        received_at: Duration,
        station: String,
    },
    /// The bus saw a station leave (its session closed, its endpoint dropped).
    Left {
        #[serde(with = "crate::station::duration_secs")]
        received_at: Duration,
        station: String,
    },
}

impl ReceivedSwarmMessage {
    /// The receiver's station time of its arrival.
    pub fn received_at(&self) -> Duration {
        match self {
            ReceivedSwarmMessage::Message { received_at, .. }
            | ReceivedSwarmMessage::Joined { received_at, .. }
            | ReceivedSwarmMessage::Left { received_at, .. } => *received_at,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn states() -> SwarmMessage {
        SwarmMessage {
            swarm: "lab".into(),
            station: "east".into(),
            sent_at: 12.5,
            seq: 7,
            body: SwarmBody::States {
                drones: vec![RemoteDroneState {
                    name: "cf3".into(),
                    position: Vec3::new(1.0, 2.0, 0.5),
                    velocity: Vec3::new(0.1, 0.0, 0.0),
                    position_std_m: 0.002,
                    stamp: 12.49,
                    tracked: true,
                    airborne: true,
                    phase: DronePhase::Flocking,
                }],
            },
        }
    }

    #[test]
    fn messages_are_plain_json_and_round_trip() {
        let message = states();
        let json = serde_json::to_value(&message).unwrap();
        assert_eq!(json["body"]["kind"], "states");
        assert_eq!(json["station"], "east");
        assert_eq!(
            json["body"]["drones"][0]["position"],
            serde_json::json!([1.0, 2.0, 0.5])
        );
        assert_eq!(json["body"]["drones"][0]["phase"], "flocking");
        let back: SwarmMessage = serde_json::from_value(json).unwrap();
        assert_eq!(back, message);
        assert_eq!(back.topic(), "states");
        assert_eq!(back.station(), "east");
    }

    #[test]
    fn topics_are_stable_names() {
        let phase = SwarmBody::Phase {
            phase: SwarmPhase::Flock,
            ready_for: Some(SwarmPhase::Land),
            drones: 3,
            airborne: 3,
        };
        let json = serde_json::to_value(&phase).unwrap();
        assert_eq!(json["ready_for"], "land");
        assert_eq!(phase.topic(), "phase");
        let command = SwarmBody::Command {
            command: SwarmCommand::EmergencyStop,
            reason: "operator".into(),
        };
        assert_eq!(
            serde_json::to_value(&command).unwrap()["command"],
            "emergency_stop"
        );
        assert!(SwarmBody::TOPICS.contains(&command.topic()));
    }
}
