//! Opening the bus a `flockd fly` station uses to reach the swarm's other stations.
//!
//! Contract: [`open_bus`] turns a `[swarm]` table into a [`SwarmBus`] by its `bus` key; it
//! is the one place a transport is chosen, so a new transport plugs in here (the
//! Zenoh transport does). A [`BusOpener`] in `FlyOptions::swarm_bus` replaces it (tests
//! join several `fly` stations over one in-process [`LoopbackHub`]).

use std::sync::Arc;

use crate::config::swarm::{SwarmBusKind, SwarmConfig};
use crate::swarm::{LoopbackHub, SwarmBus, SwarmBusError};

/// The bus the `[swarm]` table asks for.
pub fn open_bus(config: &SwarmConfig) -> Result<Box<dyn SwarmBus>, SwarmBusError> {
    match config.bus {
        // A hub of its own: a station alone on its bus (for tests and dry runs).
        SwarmBusKind::Loopback => Ok(Box::new(LoopbackHub::new().endpoint(&config.station))),
        SwarmBusKind::Zenoh => Ok(Box::new(super::zenoh_bus::ZenohBus::open(config)?)),
    }
}

/// What a [`BusOpener`] calls: a `[swarm]` table to a connected bus.
pub type OpenBus = dyn Fn(&SwarmConfig) -> Result<Box<dyn SwarmBus>, SwarmBusError> + Send + Sync;

/// Opens a station's bus in place of [`open_bus`] (equal only to itself).
#[derive(Clone)]
pub struct BusOpener(pub Arc<OpenBus>);

impl BusOpener {
    /// Every station gets an endpoint of `hub`, named by its `swarm.station`.
    pub fn loopback(hub: &LoopbackHub) -> Self {
        let hub = hub.clone();
        Self(Arc::new(move |config: &SwarmConfig| {
            Ok(Box::new(hub.endpoint(&config.station)) as Box<dyn SwarmBus>)
        }))
    }

    pub fn open(&self, config: &SwarmConfig) -> Result<Box<dyn SwarmBus>, SwarmBusError> {
        (self.0)(config)
    }
}

impl std::fmt::Debug for BusOpener {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("BusOpener")
    }
}

impl PartialEq for BusOpener {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}
