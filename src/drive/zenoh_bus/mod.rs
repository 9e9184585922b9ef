//! The swarm bus over Zenoh: the stations of one swarm, each its own `flockd fly` process
//! (on one machine or several), exchange their messages through Zenoh sessions.
//!
//! - [`keys`]: the key space (pure): `flockd/<swarm>/<station>/<topic>` for messages, the
//!   liveliness token `flockd/<swarm>/<station>` for a running station.
//! - [`link`]: one session for any JSON message type ([`link::ZenohLink`]): publishers per
//!   topic, a subscriber on the swarm's messages, liveliness for presence, traffic counts.
//! - [`ZenohBus`]: that link carrying [`SwarmMessage`]s, as the station's [`SwarmBus`],
//!   opened from the `[swarm]` table ([`ZenohBus::open`]).
//!
//! # Reading the swarm from other tools
//!
//! Everything is plain Zenoh, so any Zenoh client (the Python `eclipse-zenoh` package,
//! `zenoh-c`, ROS 2's `rmw_zenoh` routers and bridges) can watch a swarm:
//!
//! | key expression | kind | what |
//! |---|---|---|
//! | `flockd/<swarm>/<station>/states` | put, JSON | the station's drones, every publishing period |
//! | `flockd/<swarm>/<station>/poses` | put, JSON | the mocap bodies it read (`share_poses`) |
//! | `flockd/<swarm>/<station>/phase` | put, JSON | its swarm phase and what it is ready for |
//! | `flockd/<swarm>/<station>/command` | put, JSON | a takeoff / land / emergency stop for the whole swarm |
//! | `flockd/<swarm>/<station>/clock` | put, JSON | lock-stepped `flockd sim --join-swarm` only: the simulated time it has finished (`finished_us`) |
//! | `flockd/<swarm>/<station>` | liveliness token | the station is running |
//!
//! Each payload is one JSON object (encoding `application/json`): `swarm`, `station`,
//! `sent_at` (s on the sender's clock), `seq` (per sender, 0, 1, …) and `body`, whose
//! `kind` is the topic's name (`crate::swarm::messages` documents every field). A station
//! ignores payloads whose key and contents disagree, and never hears its own.
//!
//! The session's threads are Zenoh's own: publishing drops a message rather than waiting
//! when the link is congested, and receiving only drains a queue, so the flight loop never
//! blocks on the network.

pub mod keys;
pub mod link;

pub use link::{
    BusMessage, ClockAnnouncement, LinkError, LinkEvent, LinkSettings, Lockstep, Traffic,
    ZenohLink, CLOCK_TOPIC,
};

use crate::config::swarm::SwarmConfig;
use crate::swarm::bus::{BusEvent, SwarmBus, SwarmBusError};
use crate::swarm::messages::SwarmMessage;

impl BusMessage for SwarmMessage {
    fn swarm(&self) -> &str {
        &self.swarm
    }
    fn station(&self) -> &str {
        SwarmMessage::station(self)
    }
    fn topic(&self) -> &'static str {
        SwarmMessage::topic(self)
    }
}

/// A station's [`SwarmBus`] over Zenoh. See the module docs.
pub struct ZenohBus {
    link: ZenohLink<SwarmMessage>,
}

impl ZenohBus {
    /// Open this station's session as `[swarm]` and `[swarm.zenoh]` say.
    pub fn open(swarm: &SwarmConfig) -> Result<Self, SwarmBusError> {
        let endpoints = swarm
            .zenoh
            .endpoints(&swarm.station, &swarm.stations)
            .map_err(|e| SwarmBusError::Config(e.to_string()))?;
        let settings = LinkSettings {
            swarm: swarm.name.clone(),
            station: swarm.station.clone(),
            mode: swarm.zenoh.mode,
            listen: endpoints.listen,
            connect: endpoints.connect,
            multicast_scouting: swarm.zenoh.multicast_scouting,
            multicast_interface: swarm.zenoh.multicast_interface.clone(),
            inbox_limit: link::DEFAULT_INBOX_LIMIT,
        };
        Self::open_with(&settings)
    }

    /// Open a session with explicit settings.
    pub fn open_with(settings: &LinkSettings) -> Result<Self, SwarmBusError> {
        ZenohLink::open(settings)
            .map(|link| Self { link })
            .map_err(|e| match e {
                LinkError::Config(detail) => SwarmBusError::Config(detail),
                other => SwarmBusError::Transport {
                    detail: other.to_string(),
                },
            })
    }

    /// Messages and bytes sent and received since the session opened.
    pub fn traffic(&self) -> Traffic {
        self.link.traffic()
    }

    /// This station's side of a lock-stepped simulation (see [`link`]), expecting the
    /// stations `expected`.
    pub fn lockstep(&self, expected: &[String]) -> Result<Lockstep, SwarmBusError> {
        self.link
            .lockstep(expected)
            .map_err(|e| SwarmBusError::Transport {
                detail: e.to_string(),
            })
    }

    /// The underlying link (its session, its names).
    pub fn link(&self) -> &ZenohLink<SwarmMessage> {
        &self.link
    }
}

impl SwarmBus for ZenohBus {
    fn publish(&mut self, message: &SwarmMessage) -> Result<(), SwarmBusError> {
        self.link.publish(message).map_err(|e| match e {
            LinkError::Encode { topic, detail } => SwarmBusError::Encode { topic, detail },
            other => SwarmBusError::Transport {
                detail: other.to_string(),
            },
        })
    }

    fn receive(&mut self) -> Vec<BusEvent> {
        self.link
            .receive()
            .into_iter()
            .map(|event| match event {
                LinkEvent::Message(m) => BusEvent::Message(m),
                LinkEvent::Joined(s) => BusEvent::StationJoined(s),
                LinkEvent::Left(s) => BusEvent::StationLeft(s),
            })
            .collect()
    }
}
