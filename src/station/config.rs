//! The station's own settings, as the config file's `[rates]`, `[streaming]`, `[flight]`,
//! `[failsafe]`, `[geofence]` and `[limits]` tables hold them, and [`StationConfig`]: everything the core
//! needs, with URIs already resolved to radio indices and addresses.
//!
//! Contract: these types are plain values (serde, `deny_unknown_fields`, defaults that fly
//! the default simulated swarm); the `config` module reads them from TOML, validates them and
//! builds the [`StationConfig`] ([`crate::config::FlockdConfig::station_config`]). The core
//! never sees file names, URI strings or the simulator's settings.

use serde::{Deserialize, Serialize};

use crate::flocking::ControllerConfig;
use crate::model::{RadioAddress, Vec3};
use crate::station::rate_plan::{plan_rates, RatePlan, RatePolicy, StreamRates, YieldFirst};

/// One drone as the core knows it.
#[derive(Debug, Clone, PartialEq)]
pub struct StationDrone {
    /// The drone's name (`[[drones]] name`).
    pub name: String,
    /// The rigid body the mocap reports for it.
    pub mocap_body: String,
    /// Index of its radio in [`StationConfig::radios`].
    pub radio: usize,
    /// Its radio address (`E7E7E7E7<id>`; the last byte is its id in packed poses).
    pub address: RadioAddress,
    /// Where it stands before takeoff, m.
    pub initial_position: Vec3,
}

/// One radio as the core schedules it.
#[derive(Debug, Clone, PartialEq)]
pub struct StationRadio {
    pub name: String,
    /// Packets per second it carries, all kinds together.
    pub budget_packets_per_s: f64,
}

/// Everything the station core is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct StationConfig {
    pub drones: Vec<StationDrone>,
    pub radios: Vec<StationRadio>,
    pub rates: RatesConfig,
    pub streaming: StreamingConfig,
    pub flight: FlightConfig,
    pub failsafe: FailsafeConfig,
    pub geofence: GeofenceConfig,
    pub limits: LimitsConfig,
    /// The tracking filter, with the mocap's noise, rate and latency resolved.
    pub tracking: TrackingConfig,
    pub separation: SeparationConfig,
    /// The flocking controller.
    pub flocking: ControllerConfig,
    /// Seed of the planner's random choices.
    pub planner_seed: u64,
    /// The swarm this station is one station of; `None`: it flies alone.
    pub swarm: Option<SwarmSettings>,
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
    /// When a radio cannot carry both rates in full, which one slows down first
    /// (`station::rate_plan`).
    pub yield_first: YieldFirst,
    /// Fewest setpoints per drone per second a radio grants before the other rate yields.
    pub min_setpoint_hz: f64,
    /// Fewest poses per drone per second a radio grants before the other rate yields.
    pub min_pose_hz: f64,
    /// How long before it takes effect each plan is asked for, ms (at most half a planning
    /// period): the planner's time to solve without the drones waiting for it.
    pub plan_lead_ms: f64,
}

impl RatesConfig {
    /// The streaming rates asked for.
    pub fn requested(&self) -> StreamRates {
        StreamRates {
            setpoint_hz: self.setpoint_hz,
            pose_hz: self.pose_hz,
        }
    }

    /// How a radio past its budget degrades.
    pub fn policy(&self) -> RatePolicy {
        RatePolicy {
            yield_first: self.yield_first,
            min_setpoint_hz: self.min_setpoint_hz,
            min_pose_hz: self.min_pose_hz,
        }
    }

    /// The rates a radio with `drones` drones and `budget_per_s` packets/s grants to
    /// full-state streaming.
    pub fn plan(&self, drones: usize, budget_per_s: f64) -> RatePlan {
        plan_rates(drones, budget_per_s, self.requested(), &self.policy())
    }

    /// Unicast plan packets per drone per second under `streaming`: full-state setpoints at
    /// `setpoint_hz`, or the high-level packets of one plan per planning period
    /// ([`StreamingConfig::packets_per_plan`]).
    pub fn uplink_hz(&self, streaming: &StreamingConfig) -> f64 {
        match streaming.mode {
            StreamingMode::FullState => self.setpoint_hz,
            StreamingMode::Trajectory => self.planning_hz * streaming.packets_per_plan(),
        }
    }

    /// The rates a radio grants under `streaming`. In trajectory mode the "setpoint" rate
    /// of the plan is the high-level packet rate (every packet of one plan per planning
    /// period), which never yields: the poses take what is left, down to their floor.
    pub fn plan_for(
        &self,
        streaming: &StreamingConfig,
        drones: usize,
        budget_per_s: f64,
    ) -> RatePlan {
        match streaming.mode {
            StreamingMode::FullState => self.plan(drones, budget_per_s),
            StreamingMode::Trajectory => {
                let uplink_hz = self.uplink_hz(streaming);
                let requested = StreamRates {
                    setpoint_hz: uplink_hz,
                    pose_hz: self.pose_hz,
                };
                let policy = RatePolicy {
                    yield_first: YieldFirst::Poses,
                    min_setpoint_hz: uplink_hz,
                    min_pose_hz: self.min_pose_hz,
                };
                plan_rates(drones, budget_per_s, requested, &policy)
            }
        }
    }
}

/// How plans reach the drones (`[streaming] mode`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StreamingMode {
    /// Full-state setpoints sampled from the plan at `rates.setpoint_hz` (default).
    #[default]
    FullState,
    /// One high-level-commander linear go-to per drone per planning period; the firmware
    /// interpolates it (`station::trajectory`).
    Trajectory,
}

impl StreamingMode {
    /// The config value (`full_state`, `trajectory`).
    pub fn name(self) -> &'static str {
        match self {
            StreamingMode::FullState => "full_state",
            StreamingMode::Trajectory => "trajectory",
        }
    }
}

/// Which high-level command carries a plan in trajectory mode
/// (`[streaming] trajectory_command`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrajectoryCommand {
    /// One linear go-to per period (default; `station::trajectory`).
    #[default]
    GoTo,
    /// One polynomial piece per period, written into the drone's trajectory memory and
    /// started (`station::onboard_piece`).
    Polynomial,
}

impl TrajectoryCommand {
    /// The config value (`go_to`, `polynomial`).
    pub fn name(self) -> &'static str {
        match self {
            TrajectoryCommand::GoTo => "go_to",
            TrajectoryCommand::Polynomial => "polynomial",
        }
    }
}

/// Plan delivery (`[streaming]`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StreamingConfig {
    pub mode: StreamingMode,
    /// Trajectory mode only: go-to or polynomial piece.
    pub trajectory_command: TrajectoryCommand,
}

/// Packets of one polynomial plan in steady state: its x, y, z coefficients (96 bytes in
/// 24-byte memory writes) and the start.
pub const POLYNOMIAL_PACKETS_PER_PLAN: f64 = 5.0;

impl StreamingConfig {
    /// Unicast packets that carry one drone's plan of one period in trajectory mode: one
    /// go-to, or [`POLYNOMIAL_PACKETS_PER_PLAN`] (the first piece in each memory slot and
    /// the two definitions cost 4 more packets once).
    pub fn packets_per_plan(&self) -> f64 {
        match self.trajectory_command {
            TrajectoryCommand::GoTo => 1.0,
            TrajectoryCommand::Polynomial => POLYNOMIAL_PACKETS_PER_PLAN,
        }
    }

    /// What the plan packets are called in messages.
    pub fn plan_packets_name(&self) -> &'static str {
        match (self.mode, self.trajectory_command) {
            (StreamingMode::FullState, _) => "setpoints",
            (StreamingMode::Trajectory, TrajectoryCommand::GoTo) => "go-tos",
            (StreamingMode::Trajectory, TrajectoryCommand::Polynomial) => "piece packets",
        }
    }
}

impl Default for RatesConfig {
    fn default() -> Self {
        Self {
            planning_hz: 5.0,
            setpoint_hz: 50.0,
            pose_hz: 100.0,
            status_hz: 10.0,
            yield_first: YieldFirst::Poses,
            min_setpoint_hz: 20.0,
            min_pose_hz: 30.0,
            plan_lead_ms: 50.0,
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
    /// Flocking starts only when at least this fraction of the swarm (`[[drones]]`) was seen
    /// near the takeoff height after the takeoff; else every drone lands (0..=1).
    pub min_airborne_fraction: f64,
    /// Seed of the planner's random choices; absent: `[sim] seed`, so one seed makes a
    /// simulated run reproducible.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planner_seed: Option<u64>,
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
            min_airborne_fraction: 0.5,
            planner_seed: None,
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

    /// Standard deviation of one mocap position sample per axis, m.
    pub fn position_noise(&self) -> f64 {
        self.position_noise_m
            .unwrap_or(Self::DEFAULT_POSITION_NOISE_M)
    }

    /// Mocap frames per second.
    pub fn mocap_rate(&self) -> f64 {
        self.mocap_rate_hz.unwrap_or(Self::DEFAULT_MOCAP_RATE_HZ)
    }

    /// Delay between exposure and arrival of a mocap frame, ms.
    pub fn mocap_latency(&self) -> f64 {
        self.mocap_latency_ms
            .unwrap_or(Self::DEFAULT_MOCAP_LATENCY_MS)
    }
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
    /// How fast a drone without fresh poses may drift from its last known position on its
    /// own estimate, m/s: its keep-out distance grows by this much per second unseen.
    pub blind_drift_m_s: f64,
    /// The most that growth adds to a blind drone's keep-out distance, m.
    pub blind_radius_max_m: f64,
}

impl Default for SeparationConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            min_distance_m: 0.4,
            uncertainty_sigmas: 3.0,
            response_time_s: 0.5,
            blind_drift_m_s: 0.4,
            blind_radius_max_m: 2.0,
        }
    }
}

/// How many robots a station's controller is built and checked for: its own drones, or, in
/// a swarm of several stations (whose other drones are neighbours too), at least `k + 1`.
pub fn planning_robots(own_drones: usize, k: usize, in_swarm: bool) -> usize {
    if in_swarm {
        own_drones.max(k.saturating_add(1))
    } else {
        own_drones
    }
}

/// This station's place in a swarm of several stations (the core's part of `[swarm]`; see
/// `station::remote` and `station::phase_barrier`). Absent: the station flies alone, exactly
/// as without a swarm.
#[derive(Debug, Clone, PartialEq)]
pub struct SwarmSettings {
    /// The swarm's name: messages of other swarms are ignored.
    pub name: String,
    /// This station's name, unique in the swarm.
    pub station: String,
    /// Every station the swarm expects (this one may be listed): the takeoff waits for each
    /// of them, up to `phase_timeout_s` for one never heard from. Empty: the stations heard.
    pub stations: Vec<String>,
    /// A remote drone whose state is older than this is stale (an obstacle at its last
    /// known position); a station silent for this long is gone, s.
    pub stale_after_s: f64,
    /// The longest a phase transition waits for the other stations to be ready, s.
    pub phase_timeout_s: f64,
    /// States and phase messages this station publishes per second.
    pub publish_hz: f64,
    /// Also publish the mocap poses of this station's drones.
    pub share_poses: bool,
    /// Land this station's drones when every other station it had heard is gone (it lost
    /// the swarm: its own bus may be the one that failed).
    pub land_when_alone: bool,
}
