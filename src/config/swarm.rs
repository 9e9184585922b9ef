//! The `[swarm]` table: this station as one station of a swarm split across several
//! (see `crate::swarm` and the README's "Several stations, one swarm").
//!
//! Contract: absent, the station flies alone exactly as before. Present, `name` and
//! `station` are required; the core's keys become [`SwarmSettings`]; `bus` chooses the
//! transport `flockd fly` opens (`drive::swarm_bus::open_bus`), and its transport-specific
//! table sits beside it (`[swarm.zenoh]`). `flockd sim` with several configs connects its
//! stations over the in-process bus whatever `bus` says.

use serde::{Deserialize, Serialize};

use super::ConfigError;
use crate::station::config::SwarmSettings;

/// Which transport `flockd fly` uses to reach the other stations.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SwarmBusKind {
    /// Zenoh (peer to peer or through a router; `[swarm.zenoh]`).
    #[default]
    Zenoh,
    /// The in-process bus: a station alone on its own bus (tests; `flockd sim` joins its
    /// stations over one in-process bus whatever this says).
    Loopback,
}

/// `[swarm]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwarmConfig {
    /// The swarm's name; stations of other swarms are ignored.
    pub name: String,
    /// This station's name, unique in the swarm.
    pub station: String,
    /// Every station of the swarm (optional): the takeoff waits for each of them, up to
    /// `phase_timeout_s` for one never heard from.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stations: Vec<String>,
    /// A remote drone without a state for this long is stale (an obstacle at its last
    /// known position), and a silent station is gone, s.
    #[serde(default = "default_stale_after_s")]
    pub stale_after_s: f64,
    /// The longest a swarm phase transition waits for the other stations, s.
    #[serde(default = "default_phase_timeout_s")]
    pub phase_timeout_s: f64,
    /// State and phase messages published per second.
    #[serde(default = "default_publish_hz")]
    pub publish_hz: f64,
    /// Also publish this station's mocap poses.
    #[serde(default)]
    pub share_poses: bool,
    /// Land this station's drones when every other station it had heard is gone.
    #[serde(default = "default_true")]
    pub land_when_alone: bool,
    /// The transport `flockd fly` uses.
    #[serde(default)]
    pub bus: SwarmBusKind,
    /// How the Zenoh session finds the other stations (`[swarm.zenoh]`, see
    /// [`super::zenoh`]); absent: loopback peers by station number.
    #[serde(default)]
    pub zenoh: super::zenoh::ZenohConfig,
}

fn default_true() -> bool {
    true
}

fn default_stale_after_s() -> f64 {
    0.5
}

fn default_phase_timeout_s() -> f64 {
    30.0
}

fn default_publish_hz() -> f64 {
    20.0
}

impl SwarmConfig {
    /// Station `station` of swarm `name`, every other key at its default.
    pub fn named(name: &str, station: &str) -> Self {
        Self {
            name: name.to_string(),
            station: station.to_string(),
            stations: Vec::new(),
            stale_after_s: default_stale_after_s(),
            phase_timeout_s: default_phase_timeout_s(),
            publish_hz: default_publish_hz(),
            share_poses: false,
            land_when_alone: true,
            bus: SwarmBusKind::default(),
            zenoh: super::zenoh::ZenohConfig::default(),
        }
    }

    /// The checks between keys (ranges are checked before, see `config::ranges`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (key, value) in [("swarm.name", &self.name), ("swarm.station", &self.station)] {
            if value.trim().is_empty() {
                return Err(ConfigError::invalid(key, "must not be empty"));
            }
        }
        if let Some((i, _)) = self
            .stations
            .iter()
            .enumerate()
            .find(|(_, s)| s.trim().is_empty())
        {
            return Err(ConfigError::invalid(
                format!("swarm.stations[{i}]"),
                "a station name must not be empty",
            ));
        }
        if self.bus == SwarmBusKind::Zenoh {
            for (key, value) in [("swarm.name", &self.name), ("swarm.station", &self.station)] {
                super::zenoh::check_key_chunk("the name", value)
                    .map_err(|e| ConfigError::invalid(key, e))?;
            }
            self.zenoh.endpoints(&self.station, &self.stations)?;
        }
        let period = 1.0 / self.publish_hz;
        if self.stale_after_s < 2.0 * period {
            return Err(ConfigError::invalid(
                "swarm.stale_after_s",
                format!(
                    "{} s is shorter than two publishing periods ({} s at swarm.publish_hz {})",
                    self.stale_after_s,
                    2.0 * period,
                    self.publish_hz
                ),
            ));
        }
        Ok(())
    }

    /// The core's part.
    pub fn settings(&self) -> SwarmSettings {
        SwarmSettings {
            name: self.name.clone(),
            station: self.station.clone(),
            stations: self.stations.clone(),
            stale_after_s: self.stale_after_s,
            phase_timeout_s: self.phase_timeout_s,
            publish_hz: self.publish_hz,
            share_poses: self.share_poses,
            land_when_alone: self.land_when_alone,
        }
    }
}
