//! The swarm bus over Zenoh: the stations of one swarm, each its own `flockd fly` process
//! (on one machine or several), exchange their messages through Zenoh sessions.
//!
//! - [`keys`]: the key space (pure): `flockd/<swarm>/<station>/<topic>` for messages, the
//!   liveliness token `flockd/<swarm>/<station>` for a running station.
//! - [`link`]: one session for any JSON message type ([`link::ZenohLink`]): publishers per
//!   topic, a subscriber on the swarm's messages, liveliness for presence, traffic counts.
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

pub use link::{BusMessage, LinkError, LinkEvent, LinkSettings, Traffic, ZenohLink};
