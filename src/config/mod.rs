//! Configuration files: the `FlockdConfig` TOML structs, defaults, loading and validation.
//!
//! Contract:
//! - Every table uses `deny_unknown_fields`: a misspelt key is an error, never ignored.
//! - [`FlockdConfig::from_toml_str`] parses and validates; every error is a [`ConfigError`]
//!   that names the file, the key path (`drones[3].uri`, `geofence.max`) and, when the key
//!   exists in the text, its 1-based line and column.
//! - Validation ([`FlockdConfig::validate`]) is pure: it only looks at the values. It returns
//!   warnings (things that fly but look wrong, e.g. a radio over its packet budget) and the
//!   first hard error otherwise.
//! - Every table except `drones` has defaults that fly the default simulated swarm, so a
//!   minimal config is a list of drones.
//!
//! Vocabulary follows Crazyswarm2 where it fits (`name`, `uri`, `initial_position`), URIs are
//! cflib's (`radio://0/80/2M/E7E7E7E701`, `serial://ttyUSB0`) plus `sim://<radio>/<address>`.
//! Drones are assigned to radios by the `radio` key, or else by URI prefix (the drone URI
//! `radio://0/80/2M/E7E7E7E701` belongs to the radio `radio://0/80/2M`), or else to the only
//! radio. The budget arithmetic is that of the Crazyradio (see `ECOSYSTEM.md`): poses are
//! broadcast two per packet, setpoints are one unicast per drone, so one radio needs
//! ⌈N/2⌉·pose_rate + N·setpoint_rate packets per second.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::mocap::config::{MocapConfig, SimMocapConfig};
use crate::model::Vec3;

mod error;
mod span;
mod uri;
mod validate;

pub use error::{ConfigError, ConfigErrorKind, Warning};
pub use uri::{parse_drone_uri, parse_radio_uri, DroneUri, UriScheme};
pub use validate::{RadioLoad, SeparationBudget};

/// The default config (`configs/default.toml`), embedded so `flockd sim` runs anywhere.
pub const DEFAULT_CONFIG_TOML: &str = include_str!("../../configs/default.toml");
/// The file name reported in errors about [`DEFAULT_CONFIG_TOML`].
pub const DEFAULT_CONFIG_NAME: &str = "configs/default.toml (built in)";

/// Flocking controller settings (the `[flocking]` table): engineer B's controller config.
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
    #[serde(default)]
    pub recording: RecordingConfig,
    #[serde(default)]
    pub sim: SimConfig,
    #[serde(default)]
    pub operator: OperatorConfig,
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

/// Packets per second of one Crazyradio 2.0 in inline mode (ECOSYSTEM.md).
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

/// Loop rates (`[rates]`), Hz.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RatesConfig {
    /// Planning periods per second (1/T_H; the paper uses 5 Hz).
    pub planning_hz: f64,
    /// Full-state setpoints per drone per second.
    pub setpoint_hz: f64,
    /// External poses forwarded per drone per second.
    pub pose_hz: f64,
    /// Link-statistics / tracker-state records per second in the recording.
    pub status_hz: f64,
}

impl Default for RatesConfig {
    fn default() -> Self {
        Self {
            planning_hz: 5.0,
            setpoint_hz: 50.0,
            pose_hz: 100.0,
            status_hz: 10.0,
        }
    }
}

/// Flight profile (`[flight]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlightConfig {
    /// Takeoff and flocking height, m.
    pub height_m: f64,
    /// High-level commander takeoff duration, s.
    pub takeoff_duration_s: f64,
    /// High-level commander land duration, s.
    pub land_duration_s: f64,
    /// Flocking time before the automatic landing, s; 0 = until an operator command.
    pub mission_duration_s: f64,
    /// Yaw held during flocking, rad.
    pub yaw_rad: f64,
    /// Firmware controller: `lee` (5) or `mellinger` (2). PID ignores feed-forward.
    pub controller: FirmwareController,
    /// How often each broadcast command (takeoff, land, e-stop) is repeated.
    pub command_repeats: u32,
}

impl Default for FlightConfig {
    fn default() -> Self {
        Self {
            height_m: 1.0,
            takeoff_duration_s: 2.5,
            land_duration_s: 3.0,
            mission_duration_s: 30.0,
            yaw_rad: 0.0,
            controller: FirmwareController::Lee,
            command_repeats: 15,
        }
    }
}

/// The onboard controller selected through `stabilizer.controller`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FirmwareController {
    Lee,
    Mellinger,
}

impl FirmwareController {
    /// The value of the firmware parameter `stabilizer.controller`.
    pub fn param_value(self) -> u8 {
        match self {
            FirmwareController::Lee => 5,
            FirmwareController::Mellinger => 2,
        }
    }
}

/// What a drone does when its tracking goes stale.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackingLostAction {
    /// Land at once (high-level land from the last known position).
    Land,
    /// Hold the last setpoint for `hold_before_land_s`, then land if still lost.
    HoldThenLand,
}

/// Failsafe thresholds (`[failsafe]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FailsafeConfig {
    /// A drone's tracking is stale when no valid pose arrived for this long, s.
    pub tracking_stale_s: f64,
    pub tracking_lost_action: TrackingLostAction,
    /// Hold time for `hold_then_land`, s.
    pub hold_before_land_s: f64,
    /// A link is lost after this long without an ack, s.
    pub link_lost_s: f64,
    /// A pose that moved farther than this from the previous one in one frame is rejected, m.
    pub max_pose_jump_m: f64,
    /// Feed the supervisor's e-stop keep-alive (firmware: must come every 1000 ms once armed).
    pub estop_watchdog: bool,
    /// Keep-alive period, s (must be < 1 s).
    pub estop_watchdog_period_s: f64,
    /// Emergency-stop a drone on its own when mocap shows it crashed (tilted past
    /// `max_tilt_deg`, falling faster than `max_fall_speed_m_s`, or closer than
    /// `contact_distance_m` to another drone) for `crash_confirm_s`.
    pub crash_detection: bool,
    /// Tilt of the body z axis from the vertical beyond which a drone counts as tumbling, deg.
    pub max_tilt_deg: f64,
    /// Downward speed beyond which a drone that is not landing counts as falling, m/s.
    pub max_fall_speed_m_s: f64,
    /// Distance between two tracked drones' centres that counts as contact, m.
    pub contact_distance_m: f64,
    /// How long a crash condition must hold before the drone is stopped, s.
    pub crash_confirm_s: f64,
}

impl Default for FailsafeConfig {
    fn default() -> Self {
        Self {
            tracking_stale_s: 0.3,
            tracking_lost_action: TrackingLostAction::Land,
            hold_before_land_s: 1.0,
            link_lost_s: 0.5,
            max_pose_jump_m: 0.5,
            estop_watchdog: true,
            estop_watchdog_period_s: 0.25,
            crash_detection: true,
            max_tilt_deg: 60.0,
            max_fall_speed_m_s: 1.0,
            contact_distance_m: 0.12,
            crash_confirm_s: 0.1,
        }
    }
}

/// An axis-aligned box every setpoint is clamped to (`[geofence]`), m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeofenceConfig {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Default for GeofenceConfig {
    fn default() -> Self {
        Self {
            min: [-10.0, -10.0, 0.0],
            max: [10.0, 10.0, 2.5],
        }
    }
}

impl GeofenceConfig {
    pub fn min_vec(&self) -> Vec3 {
        Vec3::new(self.min[0], self.min[1], self.min[2])
    }
    pub fn max_vec(&self) -> Vec3 {
        Vec3::new(self.max[0], self.max[1], self.max[2])
    }
    pub fn contains(&self, p: &Vec3) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }
}

/// Kinematic limits applied to every setpoint (`[limits]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsConfig {
    /// Maximum speed, m/s.
    pub max_speed_m_s: f64,
    /// Maximum acceleration, m/s².
    pub max_acceleration_m_s2: f64,
}

impl Default for LimitsConfig {
    fn default() -> Self {
        Self {
            max_speed_m_s: 1.5,
            max_acceleration_m_s2: 3.0,
        }
    }
}

/// The mocap tracking filter (`[tracking]`, see `station::tracker`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingConfig {
    /// Standard deviation of one mocap position sample per axis, m. Absent: the simulated
    /// mocap's `position_noise_m` for `[mocap] kind = "sim"`, else
    /// [`TrackingConfig::DEFAULT_POSITION_NOISE_M`].
    pub position_noise_m: Option<f64>,
    /// Mocap frames per second. Absent: the simulated mocap's `rate_hz`, else
    /// [`TrackingConfig::DEFAULT_MOCAP_RATE_HZ`].
    pub mocap_rate_hz: Option<f64>,
    /// Delay between exposure and arrival of a mocap frame, ms. Absent: the simulated
    /// mocap's `latency_ms`, else [`TrackingConfig::DEFAULT_MOCAP_LATENCY_MS`].
    pub mocap_latency_ms: Option<f64>,
    /// Process noise of the constant-velocity filter: white acceleration of this standard
    /// deviation over one second, m/s².
    pub acceleration_noise_m_s2: f64,
    /// Forward the filtered position to the drones (else the last measured one).
    pub forward_filtered: bool,
}

impl TrackingConfig {
    /// A good marker-based mocap system (sub-millimetre jitter, with margin).
    pub const DEFAULT_POSITION_NOISE_M: f64 = 0.001;
    pub const DEFAULT_MOCAP_RATE_HZ: f64 = 100.0;
    pub const DEFAULT_MOCAP_LATENCY_MS: f64 = 10.0;
}

impl Default for TrackingConfig {
    fn default() -> Self {
        Self {
            position_noise_m: None,
            mocap_rate_hz: None,
            mocap_latency_ms: None,
            acceleration_noise_m_s2: 3.0,
            forward_filtered: true,
        }
    }
}

/// The separation-keeping layer between planner and streamer (`[separation]`, see
/// `station::separation`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SeparationConfig {
    pub enabled: bool,
    /// Distance kept between two drones' estimated centres, m, before the uncertainty margin.
    pub min_distance_m: f64,
    /// Margin added per drone, in standard deviations of its tracked position.
    pub uncertainty_sigmas: f64,
    /// Time constant with which a pair closer than its distance is pushed apart, s.
    pub response_time_s: f64,
}

impl Default for SeparationConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            min_distance_m: 0.4,
            uncertainty_sigmas: 3.0,
            response_time_s: 0.5,
        }
    }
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
}

impl Default for RecordingConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            dir: PathBuf::from("recordings"),
            path: None,
            packets: true,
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
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            physics_dt_s: 0.001,
            link_loss_probability: 0.0,
            link_latency_ms: 0.0,
            estimator: SimEstimator::ExternalPose,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SimEstimator {
    TrueState,
    ExternalPose,
}

/// Operator interface (`[operator]`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OperatorConfig {
    /// Unix socket path; `$XDG_RUNTIME_DIR/flockd.sock` (or `/tmp/flockd-<uid>.sock`) when absent.
    pub socket: Option<PathBuf>,
}

impl OperatorConfig {
    /// The socket path to use: the configured one, else `$XDG_RUNTIME_DIR/flockd.sock`,
    /// else `/tmp/flockd-<uid>.sock`.
    pub fn socket_path(&self) -> PathBuf {
        if let Some(p) = &self.socket {
            return p.clone();
        }
        default_socket_path()
    }
}

/// `$XDG_RUNTIME_DIR/flockd.sock`, or `/tmp/flockd-<uid>.sock` without it.
pub fn default_socket_path() -> PathBuf {
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir).join("flockd.sock"),
        _ => {
            // SAFETY: getuid has no preconditions and cannot fail.
            let uid = unsafe { libc::getuid() };
            PathBuf::from(format!("/tmp/flockd-{uid}.sock"))
        }
    }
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
