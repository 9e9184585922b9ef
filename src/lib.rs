//! flockd: a ground-station daemon that flies a Crazyflie swarm with the mean-field flocking
//! controller of Fernando, "Online Flocking Control of UAVs with Mean-Field Approximation"
//! (ICRA 2021).
//!
//! # Layout
//!
//! ```text
//!            firmware_protocol        (separate crate, pure: CRTP bytes <-> typed packets, links)
//!                   ^
//!   model  <-  flocking               (pure: energies, lattice, neighbourhoods, MFA, baselines)
//!     ^           ^
//!     |        station                (pure core: Station::step(now, inputs) -> outputs)
//!     |        ^     ^      ^
//!   sim    transport  mocap  record   (edges: radios, mocap sources, MCAP files, the live
//!                              live   view over WebSocket) + config
//!     ^        ^       ^       ^
//!     +------ drive                   (sim | fly | replay on one exchange step)
//!                   ^
//!                cli, main            (arguments, summaries, exit codes)
//! ```
//!
//! - **Pure layers** ([`model`], [`flocking`], [`sim`], [`station`]) never do I/O, never
//!   read a clock and never spawn: time, bytes and seeded RNGs are arguments, so a run is a
//!   deterministic function of its inputs, testable in virtual time and replayable bit for
//!   bit. They import only [`model`] and `firmware_protocol`.
//! - **Edges**: [`transport`] (the one seam to the drones: Crazyradio, UART, the loopback
//!   simulated radio, fault injection), [`mocap`] (NatNet, VRPN, Qualisys, simulated,
//!   recorded), [`record`] (MCAP recordings with typed messages), [`live`] (the same topics
//!   served live over the Foxglove WebSocket protocol), [`config`] (TOML files,
//!   validation, and the [`station::StationConfig`] the core is built from).
//! - **Drivers** ([`drive`]): the simulated flight, the real-time flight and replay; `sim`
//!   and `fly` share one exchange step ([`drive::Edges::step`]).
//! - [`report`]: a recorded flight as an HTML page with figures (`flockd report`): streams a
//!   recording ([`record`]) into a report model, draws it with `flocking::plots`' styling.
//! - [`cli`]: one file per subcommand.
//!
//! # Front door
//!
//! Fly a simulated swarm through the whole flight and look at the report:
//!
//! ```no_run
//! let config = flockd::FlockdConfig::default_config()?;
//! let report = flockd::run_sim(&config, &flockd::SimOptions::default())?;
//! println!("{}", flockd::cli::sim::summary(&report));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! The station loop written out by hand is `scripts/examples/station_loop.rs`
//! (`cargo run --release --example station_loop`).

pub mod cli;
pub mod config;
pub mod drive;
pub mod flocking;
pub mod live;
pub mod mocap;
pub mod model;
pub mod record;
pub mod report;
pub mod sim;
pub mod station;
pub mod swarm;
pub mod transport;

pub use config::FlockdConfig;
pub use drive::{
    replay_file, run_fly, run_sim, FlyOptions, FlyReport, ReplayOptions, ReplayReport, SimOptions,
    SimReport,
};
pub use model::{DroneIndex, FullStateSetpoint, MocapFrame, Pose, Quat, Vec3};
pub use station::{Station, StationConfig, StationInputs, StationOptions, StationOutputs};
