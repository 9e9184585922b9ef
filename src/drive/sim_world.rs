//! The simulated swarm's edges (world, loopback radios, mocap), built from a [`FlockdConfig`], shared by both drivers
//! (`flockd sim` in lock-step, `flockd fly` in real time on `sim://` links).
//!
//! - [`build_world`]: one simulated world (`sim::world`) with one drone per simulated
//!   `[[drones]]` entry, on radio channel = index of its `[[radios]]` entry, with the
//!   firmware as `[sim]` asks ([`sim_firmware_params`]), seeded with `sim.seed`, each
//!   battery at its `drones[].sim_battery_v` when set.
//!   [`SimScope`] says which drones are simulated: every one (`flockd sim` simulates any
//!   config) or only those with `sim://` URIs (`flockd fly`, which may mix real links in).
//! - [`SimSwarm::open_radio`]: one loopback `transport::sim::SimRadio` per radio (loss and
//!   latency from `[sim]`, seed `sim.seed + 1000 + radio`) behind
//!   `transport::fault::FaultInjector` with the given faults.
//! - [`SimSwarm::open_mocap`]: the simulated mocap `mocap::sim::SimMocapSource` over the
//!   same world (`[mocap]` when `kind = "sim"`, else its defaults; seed `sim.seed + 7`),
//!   with extra scheduled outages.
//!
//! Nothing here does I/O or reads a clock; the drivers step the world and pass `now`.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use crate::config::{FlockdConfig, RadioConfig, UriScheme};
use crate::mocap::config::{MocapConfig, SimMocapConfig, SimMocapOutage};
use crate::mocap::sim::SimMocapSource;
use crate::sim::firmware::SimFirmwareParams;
use crate::sim::world::{SharedWorld, SimDroneSpec, World, WorldError};
use crate::transport::fault::{Fault, FaultInjector};
use crate::transport::sim::{LatencyWindow, SimRadio, SimRadioConfig};

/// Which configured drones the world simulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimScope {
    /// Every `[[drones]]` entry, whatever its URI scheme (`flockd sim`).
    EveryDrone,
    /// Only drones with `sim://` URIs (`flockd fly`).
    SimUrisOnly,
}

/// What is wrong with the config for simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimWorldError {
    #[error("{0}")]
    Config(#[from] crate::config::ConfigError),
    #[error("drones[{index}]: {detail}")]
    Drone { index: usize, detail: String },
    #[error("radios[{index}]: {detail}")]
    Radio { index: usize, detail: String },
    #[error("simulated world: {0}")]
    World(#[from] WorldError),
    #[error("simulated mocap: {0}")]
    Mocap(String),
}

/// The simulated world and the drones in it.
pub struct SimSwarm {
    pub world: SharedWorld,
    /// One spec per simulated drone, in `[[drones]]` order.
    pub specs: Vec<SimDroneSpec>,
    /// The `[[drones]]` index of each spec.
    pub drone_indices: Vec<usize>,
}

/// The simulated firmware as `[sim]` asks: estimator mode, physics sub-steps per 1 ms tick.
pub fn sim_firmware_params(config: &FlockdConfig) -> SimFirmwareParams {
    use crate::sim::firmware::estimator::EstimatorMode;
    let mut params = SimFirmwareParams::default();
    params.estimator.mode = match config.sim.estimator {
        crate::config::SimEstimator::TrueState => EstimatorMode::TrueState,
        crate::config::SimEstimator::ExternalPose => EstimatorMode::ExternalPose,
    };
    let dt = config.sim.physics_dt_s;
    if dt.is_finite() && dt > 0.0 {
        params.physics_substeps = u32::try_from(crate::model::saturating_count(0.001 / dt))
            .map_or(u32::MAX, |n| n.max(1));
    }
    params
}

/// The simulated world for `config`; `None` when `scope` selects no drone.
pub fn build_world(
    config: &FlockdConfig,
    scope: SimScope,
) -> Result<Option<SimSwarm>, SimWorldError> {
    let links = config.links()?;
    let mut specs = Vec::new();
    let mut drone_indices = Vec::new();
    for (i, (d, link)) in config.drones.iter().zip(&links.drones).enumerate() {
        let uri = &link.uri;
        if scope == SimScope::SimUrisOnly && uri.scheme != UriScheme::Sim {
            continue;
        }
        let channel = u8::try_from(link.radio).map_err(|_| SimWorldError::Drone {
            index: i,
            detail: "more than 126 simulated radios".into(),
        })?;
        specs.push(SimDroneSpec::new(
            d.mocap_body_name(),
            uri.address,
            channel,
            d.initial_position_vec(),
        ));
        drone_indices.push(i);
    }
    if specs.is_empty() {
        return Ok(None);
    }
    let mut world = World::new(&specs, sim_firmware_params(config), config.sim.seed)?;
    for (k, &i) in drone_indices.iter().enumerate() {
        if let (Some(volts), Some(drone)) = (config.drones[i].sim_battery_v, world.drone_mut(k)) {
            drone.set_battery_rest_voltage(volts);
        }
    }
    Ok(Some(SimSwarm {
        world: Arc::new(Mutex::new(world)),
        specs,
        drone_indices,
    }))
}

impl SimSwarm {
    /// The spec of `[[drones]]` entry `drone`, when it is simulated.
    pub fn spec_of_drone(&self, drone: usize) -> Option<&SimDroneSpec> {
        self.drone_indices
            .iter()
            .position(|&i| i == drone)
            .and_then(|k| self.specs.get(k))
    }

    /// The loopback radio for `[[radios]]` entry `radio`, behind the fault injector.
    pub fn open_radio(
        &self,
        config: &FlockdConfig,
        radio: usize,
        rc: &RadioConfig,
        faults: Vec<Fault>,
        latency: Vec<LatencyWindow>,
    ) -> Result<FaultInjector<SimRadio>, SimWorldError> {
        let channel = u8::try_from(radio).map_err(|_| SimWorldError::Radio {
            index: radio,
            detail: "more than 126 simulated radios".into(),
        })?;
        let seed = config.sim.seed.wrapping_add(1000 + radio as u64);
        let radio_config = SimRadioConfig {
            name: rc.name.clone(),
            budget_packets_per_s: rc.budget_packets_per_s,
            uplink_loss: config.sim.link_loss_probability,
            latency_ms: config.sim.link_latency_ms,
            ..SimRadioConfig::on_channel(channel, seed)
        };
        let mut sim_radio = SimRadio::new(self.world.clone(), radio_config);
        for window in latency {
            sim_radio.add_latency_window(window);
        }
        Ok(FaultInjector::new(sim_radio, faults, seed))
    }

    /// The simulated mocap over the world, with `outages` added to the configured ones.
    pub fn open_mocap(
        &self,
        config: &FlockdConfig,
        outages: Vec<SimMocapOutage>,
    ) -> Result<SimMocapSource, SimWorldError> {
        let mut mocap_config = match &config.mocap {
            MocapConfig::Sim(s) => s.clone(),
            #[allow(unreachable_patterns)]
            _ => SimMocapConfig::default(),
        };
        mocap_config.outages.extend(outages);
        SimMocapSource::new(
            self.world.clone(),
            mocap_config,
            config.sim.seed.wrapping_add(7),
        )
        .map_err(|e| SimWorldError::Mocap(e.to_string()))
    }

    /// Advance the world by `dt` (the drivers' 1 ms tick).
    pub fn step(&self, dt: Duration) {
        let mut world = self.world.lock().unwrap_or_else(|p| p.into_inner());
        world.step(dt.as_secs_f64());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_simulated_drone_gets_a_spec_in_config_order() {
        let mut config = FlockdConfig::default_config().unwrap();
        config.drones.truncate(3);
        let every = build_world(&config, SimScope::EveryDrone).unwrap().unwrap();
        assert_eq!(every.drone_indices, vec![0, 1, 2]);
        let only = build_world(&config, SimScope::SimUrisOnly)
            .unwrap()
            .unwrap();
        assert_eq!(only.specs, every.specs);
        assert_eq!(
            only.spec_of_drone(2).unwrap().name,
            config.drones[2].mocap_body_name()
        );
        assert!(only.spec_of_drone(3).is_none());
    }
}
