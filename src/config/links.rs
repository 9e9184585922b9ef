//! The config's URIs, parsed once into typed links, and the station core's config.
//!
//! Radio assignment rule: a drone is on the radio its `radio` key names (the URI must then
//! start with that radio's URI), else on the radio whose URI equals the drone URI's radio
//! part (`radio://0/80/2M/E7E7E7E701` is on `radio://0/80/2M`), else on the only radio of
//! the same scheme when there is exactly one. Errors name the key (`drones[3].uri`).

use super::uri::{parse_drone_uri, parse_radio_uri, DroneUri, RadioUri};
use super::{ConfigError, FlockdConfig};
use crate::station::{StationConfig, StationDrone, StationRadio};

/// One drone's link.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DroneLink {
    pub uri: DroneUri,
    /// Index into `radios`.
    pub radio: usize,
}

/// Every link of a config, in `[[drones]]` and `[[radios]]` order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SwarmLinks {
    pub drones: Vec<DroneLink>,
    pub radios: Vec<RadioUri>,
}

impl FlockdConfig {
    /// Every URI of the config parsed, and the radio of each drone (see the module docs).
    pub fn links(&self) -> Result<SwarmLinks, ConfigError> {
        let mut radios = Vec::with_capacity(self.radios.len());
        for (j, r) in self.radios.iter().enumerate() {
            radios.push(
                parse_radio_uri(&r.uri)
                    .map_err(|m| ConfigError::invalid(format!("radios[{j}].uri"), m))?,
            );
        }
        let radio_parts: Vec<&str> = radios.iter().map(|r| r.radio_part.as_str()).collect();
        let mut drones = Vec::with_capacity(self.drones.len());
        for (i, d) in self.drones.iter().enumerate() {
            let uri = parse_drone_uri(&d.uri)
                .map_err(|m| ConfigError::invalid(format!("drones[{i}].uri"), m))?;
            let by_uri = radio_parts.iter().position(|p| *p == uri.radio_part);
            let index = match &d.radio {
                Some(name) => {
                    let j = self.radios.iter().position(|r| &r.name == name).ok_or_else(|| {
                        ConfigError::invalid(
                            format!("drones[{i}].radio"),
                            format!(
                                "no radio named `{name}` (radios: {})",
                                self.radios
                                    .iter()
                                    .map(|r| r.name.as_str())
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        )
                    })?;
                    if radio_parts[j] != uri.radio_part {
                        return Err(ConfigError::invalid(
                            format!("drones[{i}].uri"),
                            format!(
                                "`{}` is not on radio `{name}` ({}): the URI must start with the radio's URI",
                                d.uri, self.radios[j].uri
                            ),
                        ));
                    }
                    j
                }
                None => match by_uri {
                    Some(j) => j,
                    None if self.radios.len() == 1 && radio_parts[0].split("://").next()
                        == uri.radio_part.split("://").next() =>
                    {
                        return Err(ConfigError::invalid(
                            format!("drones[{i}].uri"),
                            format!(
                                "`{}` is not on the only radio `{}` ({})",
                                d.uri, self.radios[0].name, self.radios[0].uri
                            ),
                        ))
                    }
                    None => {
                        return Err(ConfigError::invalid(
                            format!("drones[{i}].uri"),
                            format!(
                                "no radio in `radios` carries `{}` (add a [[radios]] entry with uri = \"{}\")",
                                d.uri, uri.radio_part
                            ),
                        ))
                    }
                },
            };
            drones.push(DroneLink { uri, radio: index });
        }
        Ok(SwarmLinks { drones, radios })
    }

    /// Which radio (index into `radios`) carries each drone, in robot order.
    pub fn drone_radio_indices(&self) -> Result<Vec<usize>, ConfigError> {
        Ok(self.links()?.drones.iter().map(|d| d.radio).collect())
    }

    /// What the station core is built from: drones with their radio index and address,
    /// radios with their budgets, the station's tables and the flocking controller.
    pub fn station_config(&self) -> Result<StationConfig, ConfigError> {
        let links = self.links()?;
        Ok(StationConfig {
            drones: self
                .drones
                .iter()
                .zip(&links.drones)
                .map(|(d, link)| StationDrone {
                    name: d.name.clone(),
                    mocap_body: d.mocap_body_name().to_string(),
                    radio: link.radio,
                    address: link.uri.address,
                    initial_position: d.initial_position_vec(),
                })
                .collect(),
            radios: self
                .radios
                .iter()
                .map(|r| StationRadio {
                    name: r.name.clone(),
                    budget_packets_per_s: r.budget_packets_per_s,
                })
                .collect(),
            rates: self.rates.clone(),
            streaming: self.streaming.clone(),
            flight: self.flight.clone(),
            failsafe: self.failsafe.clone(),
            geofence: self.geofence.clone(),
            limits: self.limits.clone(),
            tracking: crate::station::config::TrackingConfig {
                position_noise_m: Some(self.mocap_position_noise_m()),
                mocap_rate_hz: Some(self.mocap_rate_hz()),
                mocap_latency_ms: Some(self.mocap_latency_ms()),
                ..self.tracking.clone()
            },
            separation: self.separation.clone(),
            flocking: self.flocking.clone(),
            planner_seed: self.flight.planner_seed.unwrap_or(self.sim.seed),
            swarm: self.swarm.as_ref().map(|s| s.settings()),
        })
    }
}
