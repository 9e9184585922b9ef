//! The drivers: what runs the pure station core against the world.
//!
//! One core, three drivers, one exchange step:
//! - [`sim::run_sim`] (`flockd sim`): the core in lock-step with the simulated swarm on a
//!   1 ms grid of virtual time, as fast as the CPU allows or paced to the wall clock;
//!   [`sim_stations`] steps several stations so in one process, [`sim_joined`] one station
//!   of a swarm whose stations run in separate processes, on one simulated clock over
//!   Zenoh;
//! - [`fly::run_fly`] (`flockd fly`): real time, real radios and mocap (or `sim://` drones
//!   in a world stepped in real time), the operator socket and Ctrl-C;
//! - [`lab::Lab`] (`flockd lab`): no station; simulated drones served over UDP in real time
//!   for cflib scripts and `udp://` links;
//! - [`replay::replay_file`] (`flockd replay`): the recorded inputs fed to a fresh core,
//!   its events compared with the recorded ones.
//!
//! `sim` and `fly` share [`exchange::Edges`]: transports + mocap + recording behind one
//! [`exchange::Edges::step`], so both record the same topics with the same
//! [`crate::record::messages`] types, which `replay` reads back. Around them:
//! [`connect::connect_drones`] (link set-up before the first step), [`sim_world`] (the
//! simulated world, its loopback radios and mocap, built from a config), [`world_clock`] (the
//! `sim://` world paced to the wall clock in `fly`), [`preflight`] (the pre-flight checks
//! over the real links, with [`link_query`] for the drone's TOCs, params and log blocks)
//! and [`operator_socket`] (the daemon side
//! of `flockd ctl`) with [`socket_path`] (where that socket lives and whether to trust the
//! place).
//!
//! Threads live here and at the edges, never in the core: `fly` runs the core on its own
//! thread, the world on another, and tokio only for the socket and signals.

pub mod connect;
pub mod exchange;
pub mod faults;
pub mod fly;
pub mod fly_status;
pub mod lab;
pub mod lab_mocap;
pub mod last_resort;
pub mod link_query;
pub mod loop_timing;
pub mod operator_socket;
pub mod plan_worker;
pub mod preflight;
pub mod replay;
pub mod sim;
pub mod sim_joined;
pub mod sim_stations;
pub mod sim_world;
pub mod socket_path;
pub mod swarm_bus;
pub mod world_clock;
pub mod zenoh_bus;

pub use exchange::{Edges, RecordItem, RecordPolicy, RecordSink};
pub use fly::{run_fly, FlyError, FlyOptions, FlyReport};
pub use replay::{replay_file, ReplayError, ReplayOptions, ReplayReport};
pub use sim::{run_sim, SimError, SimFault, SimOptions, SimReport};
