//! Several stations, one swarm: the messages stations exchange and the bus that carries them.
//!
//! A swarm may be split across stations (flockd processes, or several station cores in one
//! `flockd sim`). Each station owns its radios and drones, plans only its own drones, and
//! learns about the others' from [`SwarmMessage`]s: their tracked states (planning
//! neighbours and obstacles), optionally their mocap poses, their swarm phase and readiness
//! (the phase barrier), and forwarded operator commands (land, emergency stop, takeoff).
//!
//! - [`messages`]: the message types, plain serde (JSON on the wire, so other tools can read
//!   the swarm), each stamped with the sender's clock.
//! - [`bus`]: the [`SwarmBus`] trait every transport implements (best effort, never
//!   blocking), and [`LoopbackHub`], an in-process bus for tests and lock-step simulations.
//! - [`lockstep`]: when a simulated station in its own process may step on, so stations
//!   simulated by several processes keep one simulated clock.
//!
//! The messages are pure data; the station core consumes them as
//! inputs and produces them as outputs, so a station's recording holds everything it
//! received and replays exactly.

pub mod bus;
pub mod lockstep;
pub mod messages;

pub use bus::{BusEvent, LoopbackEndpoint, LoopbackHub, SwarmBus, SwarmBusError};
pub use lockstep::LockstepBoard;
pub use messages::{
    PoseSample, ReceivedSwarmMessage, RemoteDroneState, SwarmBody, SwarmCommand, SwarmMessage,
};
