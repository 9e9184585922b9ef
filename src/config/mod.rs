//! Configuration files: the `FlockdConfig` TOML structs, defaults, loading and validation.
//!
//! Contract:
//! - Every table uses `deny_unknown_fields`: a misspelt key is an error, never ignored.
//! - [`FlockdConfig::from_toml_str`] parses and validates; every error is a [`ConfigError`]
//!   that names the file, the key path (`drones[3].uri`, `geofence.max`) and, when the key
//!   exists in the text, its 1-based line and column.
//! - Validation ([`FlockdConfig::validate`]) is pure: it only looks at the values. Every
//!   numeric value is first checked against its range in [`ranges`] (the table the README
//!   shows), then the values are checked together. It returns
//!   warnings (things that fly but look wrong, e.g. a radio over its packet budget) and the
//!   first hard error otherwise.
//! - Every table except `drones` has defaults that fly the default simulated swarm, so a
//!   minimal config is a list of drones.
//!
//! Vocabulary follows Crazyswarm2 where it fits (`name`, `uri`, `initial_position`), URIs are
//! cflib's (`radio://0/80/2M/E7E7E7E701`, `serial://ttyUSB0`) plus `sim://<radio>/<address>`.
//! Drones are assigned to radios by the `radio` key, or else by URI prefix (the drone URI
//! `radio://0/80/2M/E7E7E7E701` belongs to the radio `radio://0/80/2M`), or else to the only
//! radio. The budget is a radio's packet rate: about 1 300 packets/s for a Crazyradio 2.0 in
//! inline mode, the rate Bitcraze published for it. Poses are broadcast two per packet, setpoints are one unicast per drone, so one radio needs
//! ⌈N/2⌉·pose_rate + N·setpoint_rate packets per second.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::mocap::config::{MocapConfig, SimMocapConfig};
use crate::model::Vec3;

mod error;
mod faults;
mod links;
mod mocap_tables;
mod range_check;
pub mod ranges;
mod span;
pub mod swarm;
mod uri;
mod validate;
pub mod zenoh;

pub use error::{ConfigError, ConfigErrorKind, Warning};
pub use faults::FaultDrill;
pub use links::{DroneLink, SwarmLinks};
pub use range_check::{check_mocap_ranges, NumericValue};
pub use uri::{parse_drone_uri, parse_radio_uri, DroneUri, RadioUri, UriScheme};
pub use validate::{RadioLoad, SeparationBudget};

pub use crate::station::preflight::PreflightConfig;

pub use crate::station::config::{
    FailsafeConfig, FirmwareController, FlightConfig, GeofenceConfig, LimitsConfig, RatesConfig,
    SeparationConfig, StreamingConfig, StreamingMode, TrackingConfig, TrackingLostAction,
    TrajectoryCommand,
};

/// The default config (`configs/default.toml`), embedded so `flockd sim` runs anywhere.
pub const DEFAULT_CONFIG_TOML: &str = include_str!("../../configs/default.toml");
/// The file name reported in errors about [`DEFAULT_CONFIG_TOML`].
pub const DEFAULT_CONFIG_NAME: &str = "configs/default.toml (built in)";

/// Flocking controller settings (the `[flocking]` table): the flocking module's own config.
pub type FlockingConfig = crate::flocking::ControllerConfig;

/// The whole config file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlockdConfig {
    /// Free text shown by `flockd check` and stored in recordings.
    #[serde(default)]
    pub description: String,
    /// The swarm, in robot order (the position in this list is the `DroneIndex`).
    pub drones: Vec<DroneConfig>,
    /// Radios (Crazyradio dongles on one channel, UART links, simulated radios).
    #[serde(default = "default_radios")]
    pub radios: Vec<RadioConfig>,
    #[serde(default)]
    pub flocking: FlockingConfig,
    #[serde(default = "default_mocap")]
    pub mocap: MocapConfig,
    #[serde(default)]
    pub rates: RatesConfig,
    /// How plans reach the drones: full-state streaming or onboard trajectories.
    #[serde(default)]
    pub streaming: StreamingConfig,
    #[serde(default)]
    pub flight: FlightConfig,
    #[serde(default)]
    pub failsafe: FailsafeConfig,
    #[serde(default)]
    pub geofence: GeofenceConfig,
    #[serde(default)]
    pub limits: LimitsConfig,
    #[serde(default)]
    pub tracking: TrackingConfig,
    #[serde(default)]
    pub separation: SeparationConfig,
    /// Pre-flight check thresholds (`flockd preflight`, and `flockd fly` before takeoff).
    #[serde(default)]
    pub preflight: PreflightConfig,
    #[serde(default)]
    pub recording: RecordingConfig,
    #[serde(default)]
    pub sim: SimConfig,
    #[serde(default)]
    pub operator: OperatorConfig,
    #[serde(default)]
    pub live: LiveConfig,
    /// This station as one of several flying one swarm (`[swarm]`); absent: alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub swarm: Option<swarm::SwarmConfig>,
}

fn default_radios() -> Vec<RadioConfig> {
    vec![RadioConfig {
        name: "radio0".into(),
        uri: "sim://0".into(),
        budget_packets_per_s: DEFAULT_RADIO_BUDGET,
    }]
}

fn default_mocap() -> MocapConfig {
    MocapConfig::Sim(SimMocapConfig::default())
}

/// Packets per second of one Crazyradio 2.0 in inline mode (about 1 300/s, the rate Bitcraze
/// published for inline mode; legacy re-addressing manages about 300/s).
pub const DEFAULT_RADIO_BUDGET: f64 = 1300.0;

/// One drone (`[[drones]]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DroneConfig {
    /// Unique name, e.g. `cf1`.
    pub name: String,
    /// Link URI: `radio://0/80/2M/E7E7E7E701`, `serial://ttyUSB0`, `sim://0/E7E7E7E701`.
    pub uri: String,
    /// Name of the radio in `radios` that carries this drone; by URI prefix when absent.
    #[serde(default)]
    pub radio: Option<String>,
    /// Mocap rigid-body name; the drone's `name` when absent.
    #[serde(default)]
    pub mocap_body: Option<String>,
    /// Where the drone sits before takeoff, m (world frame, z up).
    pub initial_position: [f64; 3],
    /// Simulated drones only: the battery's voltage at rest at the start, V (absent: full,
    /// 4.15 V). A low value makes the pre-flight battery check fail.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sim_battery_v: Option<f64>,
}

impl DroneConfig {
    /// The rigid-body name the mocap system uses for this drone.
    pub fn mocap_body_name(&self) -> &str {
        self.mocap_body.as_deref().unwrap_or(&self.name)
    }

    pub fn initial_position_vec(&self) -> Vec3 {
        Vec3::new(
            self.initial_position[0],
            self.initial_position[1],
            self.initial_position[2],
        )
    }
}

/// One radio (`[[radios]]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RadioConfig {
    /// Unique name, e.g. `radio0`.
    pub name: String,
    /// Radio URI without the address: `radio://0/80/2M`, `serial://ttyUSB0`, `sim://0`.
    pub uri: String,
    /// Packets per second this radio can carry (all kinds together).
    #[serde(default = "default_budget")]
    pub budget_packets_per_s: f64,
}

fn default_budget() -> f64 {
    DEFAULT_RADIO_BUDGET
}

/// Recording (`[recording]`): one MCAP file per run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordingConfig {
    pub enabled: bool,
    /// Directory for `flockd-<timestamp>.mcap` files (relative to the working directory).
    pub dir: PathBuf,
    /// Exact file path; overrides `dir` when set.
    pub path: Option<PathBuf>,
    /// Records every packet sent and received (raw bytes + decoded kind).
    pub packets: bool,
    /// How the recording's chunks are compressed: `zstd` (default), `lz4` or `none`.
    pub compression: RecordingCompression,
}

/// `[recording] compression`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RecordingCompression {
    #[default]
    Zstd,
    Lz4,
    None,
}

impl Default for RecordingConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            dir: PathBuf::from("recordings"),
            path: None,
            packets: true,
            compression: RecordingCompression::Zstd,
        }
    }
}

impl RecordingConfig {
    /// The file to write for a run started at `unix_seconds`.
    pub fn file_for_run(&self, unix_seconds: u64) -> PathBuf {
        match &self.path {
            Some(p) => p.clone(),
            None => self.dir.join(format!("flockd-{unix_seconds}.mcap")),
        }
    }
}

/// Simulation settings (`[sim]`), used by `flockd sim` and by `fly` with `sim://` links.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Seed of every random number generator in the run (world, radios, planner).
    pub seed: u64,
    /// Physics integration step, s.
    pub physics_dt_s: f64,
    /// Probability that one radio packet is lost.
    pub link_loss_probability: f64,
    /// One-way radio latency, ms.
    pub link_latency_ms: f64,
    /// Onboard estimator: `true_state` or `external_pose` (pose input plus noise).
    pub estimator: SimEstimator,
    /// Failure drills (`[[sim.faults]]`), see [`FaultDrill`].
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<FaultDrill>,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            physics_dt_s: 0.001,
            link_loss_probability: 0.0,
            link_latency_ms: 0.0,
            estimator: SimEstimator::ExternalPose,
            faults: Vec::new(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SimEstimator {
    TrueState,
    ExternalPose,
}

/// The live view (`[live]`): the run's topics over the Foxglove WebSocket protocol
/// ([`crate::live`]). Off unless `enabled` or `--live` says so; loopback by default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiveConfig {
    /// Serve every `fly` and `sim` run live (`--live` serves one run).
    pub enabled: bool,
    /// Where to listen (`host:port`); a non-loopback address serves the whole network.
    pub address: std::net::SocketAddr,
    /// Messages a client's outbox holds before its oldest is dropped.
    pub client_queue: usize,
}

impl Default for LiveConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            address: crate::live::DEFAULT_ADDRESS,
            client_queue: crate::live::DEFAULT_CLIENT_QUEUE,
        }
    }
}

/// Operator interface (`[operator]`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OperatorConfig {
    /// Unix socket path; `$XDG_RUNTIME_DIR/flockd.sock` (or `/tmp/flockd-<uid>/flockd.sock`) when absent.
    pub socket: Option<PathBuf>,
}

impl OperatorConfig {
    /// The socket path to use: the configured one, else `$XDG_RUNTIME_DIR/flockd.sock`,
    /// else `/tmp/flockd-<uid>/flockd.sock`.
    pub fn socket_path(&self) -> PathBuf {
        if let Some(p) = &self.socket {
            return p.clone();
        }
        default_socket_path()
    }
}

/// `$XDG_RUNTIME_DIR/flockd.sock`, else `/tmp/flockd-<uid>/flockd.sock` (the rules:
/// [`crate::drive::socket_path`]).
pub fn default_socket_path() -> PathBuf {
    crate::drive::socket_path::default_socket_path()
}

impl FlockdConfig {
    /// The simulated mocap's settings when `[mocap] kind = "sim"`.
    fn sim_mocap(&self) -> Option<&SimMocapConfig> {
        match &self.mocap {
            MocapConfig::Sim(s) => Some(s),
            _ => None,
        }
    }

    /// Standard deviation of one mocap position sample per axis, m (see [`TrackingConfig`]).
    pub fn mocap_position_noise_m(&self) -> f64 {
        self.tracking
            .position_noise_m
            .or_else(|| self.sim_mocap().map(|s| s.position_noise_m))
            .unwrap_or(TrackingConfig::DEFAULT_POSITION_NOISE_M)
    }

    /// Mocap frames per second (see [`TrackingConfig`]).
    pub fn mocap_rate_hz(&self) -> f64 {
        self.tracking
            .mocap_rate_hz
            .or_else(|| self.sim_mocap().map(|s| s.rate_hz))
            .unwrap_or(TrackingConfig::DEFAULT_MOCAP_RATE_HZ)
    }

    /// Mocap latency, ms (see [`TrackingConfig`]).
    pub fn mocap_latency_ms(&self) -> f64 {
        self.tracking
            .mocap_latency_ms
            .or_else(|| self.sim_mocap().map(|s| s.latency_ms))
            .unwrap_or(TrackingConfig::DEFAULT_MOCAP_LATENCY_MS)
    }

    /// Parse and validate `text`; `file_name` is used in error messages only.
    pub fn from_toml_str(text: &str, file_name: &str) -> Result<Self, ConfigError> {
        Self::from_toml_str_with_warnings(text, file_name).map(|(c, _)| c)
    }

    /// Like [`FlockdConfig::from_toml_str`], also returning the validation warnings.
    pub fn from_toml_str_with_warnings(
        text: &str,
        file_name: &str,
    ) -> Result<(Self, Vec<Warning>), ConfigError> {
        let config: FlockdConfig =
            toml::from_str(text).map_err(|e| ConfigError::from_toml(file_name, text, &e))?;
        match config.validate() {
            Ok(warnings) => Ok((config, warnings)),
            Err(e) => Err(e.located(file_name, text)),
        }
    }

    /// Read, parse and validate a config file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::load_with_warnings(path).map(|(c, _)| c)
    }

    /// Read, parse and validate a config file, also returning the warnings.
    pub fn load_with_warnings(path: &Path) -> Result<(Self, Vec<Warning>), ConfigError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::io(&name, &e))?;
        Self::from_toml_str_with_warnings(&text, &name)
    }

    /// The built-in default config (`configs/default.toml`).
    pub fn default_config() -> Result<Self, ConfigError> {
        Self::from_toml_str(DEFAULT_CONFIG_TOML, DEFAULT_CONFIG_NAME)
    }

    /// Serialize back to TOML (stored in recordings; loads again with `from_toml_str`).
    pub fn to_toml_string(&self) -> Result<String, ConfigError> {
        toml::to_string_pretty(self).map_err(|e| ConfigError {
            file: String::new(),
            key_path: String::new(),
            line: None,
            column: None,
            kind: ConfigErrorKind::Serialize(e.to_string()),
        })
    }
}
