//! The allowed range of every numeric config key and every numeric command-line flag: one
//! table, checked by `flockd check`, by every command before anything starts, and shown in
//! the README (`flockd check` and the flags print the same ranges).
//!
//! Contract:
//! - Every numeric leaf of a [`super::FlockdConfig`] has a [`Limit`] in [`CONFIG_LIMITS`]
//!   (array elements as `drones[].initial_position`); a test of the crate serializes a full
//!   config and fails on a numeric key without one. `flocking.*` is the flocking module's
//!   own table (`flocking::config` validates it) and is listed here only by name.
//! - Every numeric flag has a [`Limit`] in [`FLAG_LIMITS`] whose clap parser
//!   ([`float_flag`], [`count_flag`]) refuses a value outside it, naming the
//!   flag and the range, before the command starts.
//! - A value outside its range is an error naming the key path and the range
//!   (`flight.takeoff_duration_s: 1e300 s is outside [0.5, 60] s`); NaN and ±∞ are
//!   outside every range. A value inside its range but past [`Limit::warn_from`] is a
//!   warning (legal but unsafe, e.g. a link-loss timer longer than the firmware's own).
//! - Some keys have a further rule that depends on other keys (heights inside the
//!   geofence, start positions apart); [`Limit::also`] says which, and the validator
//!   checks it after the range.
//!
//! The bounds are what a Crazyflie lab flies: rates up to the firmware's 1 kHz commander
//! loop (the simulator's 1 ms step), mocap up to 2 kHz, physics steps down to 10 µs,
//! missions up to a week, failsafe timers of seconds, distances and speeds of a room.
//! [`markdown_table`] renders the table for the README.

use super::{ConfigError, Warning};

/// One end of a range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// The value may equal the bound.
    Inclusive(f64),
    /// The value must stay strictly on the inside.
    Exclusive(f64),
}

/// The allowed range of one config key or flag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit {
    /// Key path (`flight.takeoff_duration_s`, `drones[].initial_position`) or flag
    /// (`sim --duration`).
    pub key: &'static str,
    /// Unit shown after the numbers (`s`, `Hz`, `m`; empty for pure numbers).
    pub unit: &'static str,
    pub min: Bound,
    pub max: Bound,
    /// From this value on (inclusive) the value is legal but unsafe: `(threshold, why)`.
    pub warn_from: Option<(f64, &'static str)>,
    /// A further rule checked against other keys, for the docs (empty when none).
    pub also: &'static str,
}

const fn limit(key: &'static str, unit: &'static str, min: Bound, max: Bound) -> Limit {
    Limit {
        key,
        unit,
        min,
        max,
        warn_from: None,
        also: "",
    }
}

use Bound::{Exclusive as Ex, Inclusive as In};

/// A week, s: the longest mission or drill time.
pub const WEEK_S: f64 = 7.0 * 86_400.0;

impl Limit {
    const fn warn(mut self, from: f64, why: &'static str) -> Self {
        self.warn_from = Some((from, why));
        self
    }

    const fn also(mut self, rule: &'static str) -> Self {
        self.also = rule;
        self
    }

    /// Whether `v` lies inside the range (never for NaN).
    pub fn contains(&self, v: f64) -> bool {
        let above = match self.min {
            Bound::Inclusive(m) => v >= m,
            Bound::Exclusive(m) => v > m,
        };
        let below = match self.max {
            Bound::Inclusive(m) => v <= m,
            Bound::Exclusive(m) => v < m,
        };
        above && below
    }

    /// The range in interval notation with its unit: `[0.5, 60] s`, `[0, 1)`.
    pub fn range_text(&self) -> String {
        let (open, lo) = match self.min {
            Bound::Inclusive(m) => ('[', m),
            Bound::Exclusive(m) => ('(', m),
        };
        let (close, hi) = match self.max {
            Bound::Inclusive(m) => (']', m),
            Bound::Exclusive(m) => (')', m),
        };
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        format!("{open}{}, {}{close}{unit}", number(lo), number(hi))
    }

    /// The value with its unit, for messages.
    fn value_text(&self, v: f64) -> String {
        if self.unit.is_empty() {
            number(v)
        } else {
            format!("{} {}", number(v), self.unit)
        }
    }

    /// The message for a value outside the range.
    pub fn outside_message(&self, v: f64) -> String {
        format!(
            "{} is outside the allowed range {}",
            self.value_text(v),
            self.range_text()
        )
    }

    /// `Ok` when `v` is inside; else an error at `key_path` naming the range.
    pub fn check(&self, key_path: &str, v: f64) -> Result<(), ConfigError> {
        if self.contains(v) {
            Ok(())
        } else {
            Err(ConfigError::invalid(key_path, self.outside_message(v)))
        }
    }

    /// The warning for a legal but unsafe `v`, if any.
    pub fn warning(&self, key_path: &str, v: f64) -> Option<Warning> {
        let (from, why) = self.warn_from?;
        (v >= from).then(|| Warning {
            key_path: key_path.to_string(),
            message: format!("{}: {why}", self.value_text(v)),
        })
    }

    /// Parse a flag's text as a number inside the range (clap value parser: the error
    /// names the range, clap adds the flag).
    pub fn parse_f64(&self, text: &str) -> Result<f64, String> {
        let v: f64 = text
            .trim()
            .parse()
            .map_err(|_| format!("`{text}` is not a number; allowed {}", self.range_text()))?;
        if self.contains(v) {
            Ok(v)
        } else {
            Err(self.outside_message(v))
        }
    }

    /// Parse a flag's text as a whole number inside the range.
    pub fn parse_count(&self, text: &str) -> Result<u64, String> {
        let v: u64 = text.trim().parse().map_err(|_| {
            format!(
                "`{text}` is not a whole number; allowed {}",
                self.range_text()
            )
        })?;
        // Bounds of counts are far below 2^53, so the comparison in f64 is exact.
        let as_f64 = v as f64;
        if self.contains(as_f64) {
            Ok(v)
        } else {
            Err(format!(
                "{v} is outside the allowed range {}",
                self.range_text()
            ))
        }
    }
}

/// A clap value parser for a floating-point flag with `limit`'s range
/// (`#[arg(long, value_parser = float_flag(&SIM_DURATION))]`).
pub fn float_flag(
    limit: &'static Limit,
) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync {
    move |text| limit.parse_f64(text)
}

/// A clap value parser for a count flag (`usize`) with `limit`'s range.
pub fn count_flag(
    limit: &'static Limit,
) -> impl Fn(&str) -> Result<usize, String> + Clone + Send + Sync {
    move |text| {
        let v = limit.parse_count(text)?;
        usize::try_from(v)
            .map_err(|_| format!("{v} is outside the allowed range {}", limit.range_text()))
    }
}

/// A clap value parser for a count flag (`u64`) with `limit`'s range.
pub fn u64_flag(
    limit: &'static Limit,
) -> impl Fn(&str) -> Result<u64, String> + Clone + Send + Sync {
    move |text| limit.parse_count(text)
}

/// A number as written in messages: integers without a fraction, tiny and huge ones in
/// exponent form.
fn number(v: f64) -> String {
    if v.is_finite() && v != 0.0 && (v.abs() >= 1e7 || v.abs() < 1e-3) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

const TWO_PI: f64 = 2.0 * std::f64::consts::PI;

// ---- config keys -------------------------------------------------------------------------

pub const DRONE_INITIAL_POSITION: Limit = limit("drones[].initial_position", "m", In(-1000.0), In(1000.0))
    .also("inside the geofence, below flight.height_m by at least 0.1 m, at least 0.2 m from every other drone (a warning under 0.4 m)");
pub const DRONE_SIM_BATTERY_V: Limit = limit("drones[].sim_battery_v", "V", In(3.15), In(4.15))
    .also("simulated drones only: the battery at rest at the start");
pub const RADIO_BUDGET: Limit = limit(
    "radios[].budget_packets_per_s",
    "packets/s",
    In(10.0),
    In(20_000.0),
)
.also(
    "carries its drones at rates.min_setpoint_hz and rates.min_pose_hz at least (a warning when the full rates do not fit)",
);

pub const PLANNING_HZ: Limit = limit("rates.planning_hz", "Hz", In(0.1), In(100.0)).also(
    "with streaming.mode = \"trajectory\" also the go-to rate per drone, in every radio's budget",
);
pub const SETPOINT_HZ: Limit = limit("rates.setpoint_hz", "Hz", In(1.0), In(1000.0))
    .also("at least rates.planning_hz; a warning below 2 Hz");
pub const POSE_HZ: Limit = limit("rates.pose_hz", "Hz", In(1.0), In(1000.0));
pub const STATUS_HZ: Limit = limit("rates.status_hz", "Hz", In(0.1), In(100.0));
pub const MIN_SETPOINT_HZ: Limit = limit("rates.min_setpoint_hz", "Hz", In(1.0), In(1000.0))
    .also("a floor above rates.setpoint_hz is rates.setpoint_hz; every radio's floors must fit its budget");
pub const MIN_POSE_HZ: Limit = limit("rates.min_pose_hz", "Hz", In(1.0), In(1000.0))
    .also("a floor above rates.pose_hz is rates.pose_hz; every radio's floors must fit its budget");
pub const PLAN_LEAD_MS: Limit = limit("rates.plan_lead_ms", "ms", In(0.0), In(1000.0))
    .also("at most half a planning period is used");

pub const HEIGHT_M: Limit =
    limit("flight.height_m", "m", In(0.1), In(100.0)).also("inside the geofence's z range");
pub const TAKEOFF_DURATION_S: Limit = limit("flight.takeoff_duration_s", "s", In(0.5), In(60.0));
pub const LAND_DURATION_S: Limit = limit("flight.land_duration_s", "s", In(0.5), In(60.0));
pub const MISSION_DURATION_S: Limit = limit("flight.mission_duration_s", "s", In(0.0), In(WEEK_S))
    .warn(
        900.0,
        "longer than a Crazyflie battery flies (about 7 min for the 250 mAh pack)",
    )
    .also("0 = until an operator command");
pub const YAW_RAD: Limit = limit("flight.yaw_rad", "rad", In(-TWO_PI), In(TWO_PI));
pub const COMMAND_REPEATS: Limit = limit("flight.command_repeats", "", In(1.0), In(100.0));
pub const MIN_AIRBORNE_FRACTION: Limit =
    limit("flight.min_airborne_fraction", "", In(0.0), In(1.0));
pub const PLANNER_SEED: Limit = limit("flight.planner_seed", "", In(0.0), In(u64::MAX as f64))
    .also("any 64-bit seed; absent: sim.seed");

pub const TRACKING_STALE_S: Limit = limit("failsafe.tracking_stale_s", "s", In(0.01), In(5.0))
    .warn(
        0.5,
        "a drone flies blind for longer than the firmware's 500 ms setpoint watchdog",
    );
pub const HOLD_BEFORE_LAND_S: Limit = limit("failsafe.hold_before_land_s", "s", In(0.0), In(60.0))
    .also("a warning above 5 s with hold_then_land");
pub const LINK_LOST_S: Limit = limit("failsafe.link_lost_s", "s", In(0.05), In(10.0)).warn(
    2.0,
    "the firmware stops the motors 2 s after its last setpoint, so the station would notice a lost link only after the drone fell",
);
pub const MAX_POSE_JUMP_M: Limit = limit("failsafe.max_pose_jump_m", "m", In(0.01), In(10.0));
pub const ESTOP_WATCHDOG_PERIOD_S: Limit =
    limit("failsafe.estop_watchdog_period_s", "s", In(0.01), Ex(1.0))
        .also("the firmware's e-stop keep-alive must come within 1000 ms");
pub const MAX_TILT_DEG: Limit = limit("failsafe.max_tilt_deg", "deg", In(5.0), Ex(180.0));
pub const MAX_FALL_SPEED_M_S: Limit =
    limit("failsafe.max_fall_speed_m_s", "m/s", In(0.1), In(20.0));
pub const CONTACT_DISTANCE_M: Limit = limit("failsafe.contact_distance_m", "m", In(0.0), In(1.0));
pub const CRASH_CONFIRM_S: Limit = limit("failsafe.crash_confirm_s", "s", In(0.0), In(5.0));

pub const GEOFENCE_MIN: Limit =
    limit("geofence.min", "m", In(-1000.0), In(1000.0)).also("below geofence.max on every axis");
pub const GEOFENCE_MAX: Limit = limit("geofence.max", "m", In(-1000.0), In(1000.0));

pub const MAX_SPEED_M_S: Limit = limit("limits.max_speed_m_s", "m/s", In(0.01), In(10.0));
pub const MAX_ACCELERATION_M_S2: Limit =
    limit("limits.max_acceleration_m_s2", "m/s²", In(0.01), In(30.0));

pub const TRACKING_POSITION_NOISE_M: Limit =
    limit("tracking.position_noise_m", "m", In(0.0), In(0.5));
pub const TRACKING_MOCAP_RATE_HZ: Limit =
    limit("tracking.mocap_rate_hz", "Hz", In(1.0), In(2000.0));
pub const TRACKING_MOCAP_LATENCY_MS: Limit =
    limit("tracking.mocap_latency_ms", "ms", In(0.0), In(1000.0));
pub const ACCELERATION_NOISE_M_S2: Limit = limit(
    "tracking.acceleration_noise_m_s2",
    "m/s²",
    In(0.01),
    In(100.0),
);

pub const SEPARATION_MIN_DISTANCE_M: Limit =
    limit("separation.min_distance_m", "m", In(0.05), In(10.0));
pub const UNCERTAINTY_SIGMAS: Limit = limit("separation.uncertainty_sigmas", "", In(0.0), In(10.0));
pub const RESPONSE_TIME_S: Limit = limit("separation.response_time_s", "s", In(0.01), In(10.0));
pub const BLIND_DRIFT_M_S: Limit = limit("separation.blind_drift_m_s", "m/s", In(0.0), In(5.0));
pub const BLIND_RADIUS_MAX_M: Limit =
    limit("separation.blind_radius_max_m", "m", In(0.0), In(20.0));

pub const PREFLIGHT_MIN_BATTERY_V: Limit = limit("preflight.min_battery_v", "V", In(3.0), In(4.2))
    .also("a 1-cell LiPo reads about 4.2 V full, 3.0 V empty");
pub const PREFLIGHT_PROBE_PACKETS: Limit =
    limit("preflight.probe_packets", "packets", In(1.0), In(1000.0));
pub const PREFLIGHT_MIN_ACK_RATIO: Limit = limit("preflight.min_ack_ratio", "", In(0.0), In(1.0));
pub const PREFLIGHT_MAX_POSITION_ERROR_M: Limit =
    limit("preflight.max_position_error_m", "m", Ex(0.0), In(10.0));
pub const PREFLIGHT_MAX_TILT_DEG: Limit = limit("preflight.max_tilt_deg", "deg", Ex(0.0), In(90.0));
pub const PREFLIGHT_MAX_POSE_AGE_MS: Limit =
    limit("preflight.max_pose_age_ms", "ms", Ex(0.0), In(10_000.0));
pub const PREFLIGHT_MOCAP_WAIT_S: Limit = limit("preflight.mocap_wait_s", "s", Ex(0.0), In(60.0));
pub const PREFLIGHT_ANSWER_TIMEOUT_S: Limit =
    limit("preflight.answer_timeout_s", "s", In(0.01), In(10.0));

pub const SIM_SEED: Limit = limit("sim.seed", "", In(0.0), In(u64::MAX as f64));
pub const PHYSICS_DT_S: Limit = limit("sim.physics_dt_s", "s", In(1e-5), In(0.01));
pub const LINK_LOSS_PROBABILITY: Limit = limit("sim.link_loss_probability", "", In(0.0), Ex(1.0));
pub const LINK_LATENCY_MS: Limit = limit("sim.link_latency_ms", "ms", In(0.0), In(1000.0));
pub const FAULT_FROM_S: Limit = limit("sim.faults[].from_s", "s", In(0.0), In(WEEK_S));
pub const FAULT_UNTIL_S: Limit =
    limit("sim.faults[].until_s", "s", In(0.0), In(WEEK_S)).also("after from_s");
pub const FAULT_PROBABILITY: Limit = limit("sim.faults[].probability", "", In(0.0), In(1.0));
pub const FAULT_NOISE_M: Limit = limit("sim.faults[].noise_m", "m", In(0.0), In(10.0));
pub const FAULT_LATENCY_MS: Limit = limit("sim.faults[].latency_ms", "ms", Ex(0.0), In(10_000.0))
    .also("added to sim.link_latency_ms");

pub const SIM_MOCAP_RATE_HZ: Limit = limit("mocap.rate_hz", "Hz", In(1.0), In(1000.0))
    .also("`kind = \"sim\"`: the simulated world steps every 1 ms");
pub const SIM_MOCAP_POSITION_NOISE_M: Limit =
    limit("mocap.position_noise_m", "m", In(0.0), In(0.5));
pub const SIM_MOCAP_ORIENTATION_NOISE_RAD: Limit =
    limit("mocap.orientation_noise_rad", "rad", In(0.0), In(0.5));
pub const SIM_MOCAP_LATENCY_MS: Limit = limit("mocap.latency_ms", "ms", In(0.0), In(1000.0));
pub const SIM_MOCAP_DROPOUT_PROBABILITY: Limit =
    limit("mocap.dropout_probability", "", In(0.0), In(1.0));
pub const OUTAGE_FROM_S: Limit = limit("mocap.outages[].from_s", "s", In(0.0), In(WEEK_S))
    .also("`body` is a drone's mocap body");
pub const OUTAGE_UNTIL_S: Limit =
    limit("mocap.outages[].until_s", "s", In(0.0), In(WEEK_S)).also("after from_s");

pub const MOCAP_COMMAND_PORT: Limit = limit("mocap.command_port", "", In(1.0), In(65535.0));
pub const MOCAP_DATA_PORT: Limit = limit("mocap.data_port", "", In(1.0), In(65535.0));
pub const MOCAP_BASE_PORT: Limit =
    limit("mocap.base_port", "", In(1.0), In(65534.0)).also("QTM listens on base_port + 1 too");
pub const MOCAP_UDP_PORT: Limit =
    limit("mocap.udp_port", "", In(0.0), In(65535.0)).also("0 = any free port");
pub const RECONNECT_INTERVAL_MS: Limit =
    limit("mocap.reconnect_interval_ms", "ms", In(10.0), In(60_000.0));
pub const BODY_ID: Limit = limit(
    "mocap.bodies[].id",
    "",
    In(i32::MIN as f64),
    In(i32::MAX as f64),
);
pub const FRAME_OFFSET_M: Limit = limit("mocap.frame.offset_m", "m", In(-1000.0), In(1000.0));
pub const VALIDATION_MAX_SPEED_M_S: Limit =
    limit("mocap.validation.max_speed_m_s", "m/s", In(0.1), In(100.0));
pub const VALIDATION_JUMP_MARGIN_M: Limit =
    limit("mocap.validation.jump_margin_m", "m", In(0.0), In(10.0));
pub const VALIDATION_REACQUIRE_AFTER_MS: Limit = limit(
    "mocap.validation.reacquire_after_ms",
    "ms",
    In(0.0),
    In(60_000.0),
);
pub const VALIDATION_MAX_AGE_MS: Limit =
    limit("mocap.validation.max_age_ms", "ms", In(1.0), In(600_000.0));
pub const VALIDATION_QUATERNION_TOLERANCE: Limit = limit(
    "mocap.validation.quaternion_norm_tolerance",
    "",
    In(0.0),
    In(1.0),
);

/// Every numeric config key, in file order.
pub const CONFIG_LIMITS: &[&Limit] = &[
    &DRONE_INITIAL_POSITION,
    &DRONE_SIM_BATTERY_V,
    &RADIO_BUDGET,
    &PLANNING_HZ,
    &SETPOINT_HZ,
    &POSE_HZ,
    &STATUS_HZ,
    &MIN_SETPOINT_HZ,
    &MIN_POSE_HZ,
    &PLAN_LEAD_MS,
    &HEIGHT_M,
    &TAKEOFF_DURATION_S,
    &LAND_DURATION_S,
    &MISSION_DURATION_S,
    &YAW_RAD,
    &COMMAND_REPEATS,
    &MIN_AIRBORNE_FRACTION,
    &PLANNER_SEED,
    &TRACKING_STALE_S,
    &HOLD_BEFORE_LAND_S,
    &LINK_LOST_S,
    &MAX_POSE_JUMP_M,
    &ESTOP_WATCHDOG_PERIOD_S,
    &MAX_TILT_DEG,
    &MAX_FALL_SPEED_M_S,
    &CONTACT_DISTANCE_M,
    &CRASH_CONFIRM_S,
    &GEOFENCE_MIN,
    &GEOFENCE_MAX,
    &MAX_SPEED_M_S,
    &MAX_ACCELERATION_M_S2,
    &TRACKING_POSITION_NOISE_M,
    &TRACKING_MOCAP_RATE_HZ,
    &TRACKING_MOCAP_LATENCY_MS,
    &ACCELERATION_NOISE_M_S2,
    &SEPARATION_MIN_DISTANCE_M,
    &UNCERTAINTY_SIGMAS,
    &RESPONSE_TIME_S,
    &BLIND_DRIFT_M_S,
    &BLIND_RADIUS_MAX_M,
    &PREFLIGHT_MIN_BATTERY_V,
    &PREFLIGHT_PROBE_PACKETS,
    &PREFLIGHT_MIN_ACK_RATIO,
    &PREFLIGHT_MAX_POSITION_ERROR_M,
    &PREFLIGHT_MAX_TILT_DEG,
    &PREFLIGHT_MAX_POSE_AGE_MS,
    &PREFLIGHT_MOCAP_WAIT_S,
    &PREFLIGHT_ANSWER_TIMEOUT_S,
    &SIM_SEED,
    &PHYSICS_DT_S,
    &LINK_LOSS_PROBABILITY,
    &LINK_LATENCY_MS,
    &FAULT_FROM_S,
    &FAULT_UNTIL_S,
    &FAULT_PROBABILITY,
    &FAULT_NOISE_M,
    &FAULT_LATENCY_MS,
    &SIM_MOCAP_RATE_HZ,
    &SIM_MOCAP_POSITION_NOISE_M,
    &SIM_MOCAP_ORIENTATION_NOISE_RAD,
    &SIM_MOCAP_LATENCY_MS,
    &SIM_MOCAP_DROPOUT_PROBABILITY,
    &OUTAGE_FROM_S,
    &OUTAGE_UNTIL_S,
    &MOCAP_COMMAND_PORT,
    &MOCAP_DATA_PORT,
    &MOCAP_BASE_PORT,
    &MOCAP_UDP_PORT,
    &RECONNECT_INTERVAL_MS,
    &BODY_ID,
    &FRAME_OFFSET_M,
    &VALIDATION_MAX_SPEED_M_S,
    &VALIDATION_JUMP_MARGIN_M,
    &VALIDATION_REACQUIRE_AFTER_MS,
    &VALIDATION_MAX_AGE_MS,
    &VALIDATION_QUATERNION_TOLERANCE,
    &LIVE_CLIENT_QUEUE,
    &SWARM_STALE_AFTER_S,
    &SWARM_PHASE_TIMEOUT_S,
    &SWARM_PUBLISH_HZ,
    &SWARM_ZENOH_PORT_BASE,
];

pub const LIVE_CLIENT_QUEUE: Limit =
    limit("live.client_queue", "messages", In(1.0), In(1_000_000.0))
        .also("per live-view client; the oldest message is dropped when full");

pub const SWARM_STALE_AFTER_S: Limit = limit("swarm.stale_after_s", "s", Ex(0.0), In(60.0))
    .warn(
        2.0,
        "remote drones move on unseen for that long before they count as stale",
    )
    .also("at least two publishing periods (1 / swarm.publish_hz)");
pub const SWARM_PHASE_TIMEOUT_S: Limit = limit("swarm.phase_timeout_s", "s", In(0.0), In(3600.0));
pub const SWARM_PUBLISH_HZ: Limit = limit("swarm.publish_hz", "Hz", In(1.0), In(1000.0));
pub const SWARM_ZENOH_PORT_BASE: Limit = limit("swarm.zenoh.port_base", "", In(1.0), In(65535.0))
    .also("plus the number of swarm.stations, at most 65536");

/// The config table validated by the flocking module (`flocking::config`) instead.
pub const FLOCKING_PREFIX: &str = "flocking.";

// ---- flags -------------------------------------------------------------------------------

pub const SIM_DURATION: Limit = limit("sim --duration", "s", In(0.0), In(WEEK_S));
pub const SIM_STATIONS: Limit =
    limit("sim --stations", "", In(1.0), In(64.0)).also("at most the number of drones");
pub const FLY_DURATION: Limit = limit("fly --duration", "s", In(0.0), In(WEEK_S));
pub const FLY_TIME_LIMIT: Limit = limit("fly --time-limit", "s", Ex(0.0), In(WEEK_S));
pub const FLY_STATUS_INTERVAL: Limit = limit("fly --status-interval", "s", In(0.1), In(3600.0));
pub const REPLAY_SPEED: Limit = limit("replay --speed", "× real time", In(0.01), In(1000.0));
pub const MOCAP_DURATION: Limit = limit("mocap --duration", "s", Ex(0.0), In(WEEK_S));
pub const MOCAP_INTERVAL: Limit = limit("mocap --interval", "s", In(0.01), In(3600.0));
pub const LAB_DURATION: Limit = limit("lab --duration", "s", Ex(0.0), In(WEEK_S));
pub const LAB_DRONES: Limit =
    limit("lab --drones", "", In(1.0), In(126.0)).also("one simulated channel per drone");
pub const BENCH_ROBOTS: Limit = limit("bench plan --robots", "", In(2.0), In(1_000_000.0));
pub const BENCH_K: Limit = limit("bench plan --k", "", In(1.0), In(100.0)).also("below --robots");
pub const BENCH_LABELS: Limit =
    limit("bench plan --labels", "", In(9.0), In(4096.0)).also("m^dims for an odd m ≥ 3");
pub const BENCH_DIMS: Limit = limit("bench plan --dims", "", In(2.0), In(3.0));
pub const BENCH_PERIODS: Limit = limit("bench plan --periods", "", In(1.0), In(100_000.0));
pub const FLOCK_ROBOTS: Limit = limit("flock --robots", "", In(2.0), In(10_000.0));
pub const FLOCK_DIMS: Limit = limit("flock --dims", "", In(2.0), In(3.0));
pub const FLOCK_ARENA: Limit = limit("flock --arena", "m", In(0.1), In(100_000.0));
pub const FLOCK_K: Limit = limit("flock --k", "", In(1.0), In(100.0)).also("below --robots");
pub const FLOCK_LABELS: Limit =
    limit("flock --labels", "", In(9.0), In(4096.0)).also("m^dims for an odd m ≥ 3");
pub const FLOCK_DURATION: Limit = limit("flock --duration", "s", Ex(0.0), In(86_400.0));
pub const FLOCK_WINDOW: Limit = limit("flock --window", "s", Ex(0.0), In(86_400.0));
pub const FLOCK_SUBSTEPS: Limit = limit("flock --substeps", "", In(1.0), In(1000.0));
pub const FLOCK_SPEED: Limit = limit("flock --speed", "m/s", Ex(0.0), In(100.0));
pub const FLOCK_SUITE_SEEDS: Limit = limit("flock --suite-seeds", "", In(1.0), In(1000.0));
pub const SIM_CHECK_DRONES: Limit = limit("sim-check --drones", "", In(1.0), In(200.0));
pub const SIM_CHECK_RADIUS: Limit = limit("sim-check --radius", "m", In(0.01), In(5.0));
pub const SIM_CHECK_CIRCLE_S: Limit =
    limit("sim-check --circle-duration", "s", In(0.1), In(3600.0));
pub const SIM_CHECK_MAX_RMS_M: Limit = limit("sim-check --max-rms", "m", Ex(0.0), In(10.0));
pub const SIM_CHECK_BENCH_DRONES: Limit = limit("sim-check --bench-drones", "", In(1.0), In(200.0));
pub const SIM_CHECK_BENCH_S: Limit = limit("sim-check --bench-duration", "s", In(0.1), In(3600.0));

/// Every numeric flag (seeds are any 64-bit number and not listed).
pub const FLAG_LIMITS: &[&Limit] = &[
    &SIM_DURATION,
    &SIM_STATIONS,
    &FLY_DURATION,
    &FLY_TIME_LIMIT,
    &FLY_STATUS_INTERVAL,
    &REPLAY_SPEED,
    &MOCAP_DURATION,
    &MOCAP_INTERVAL,
    &LAB_DURATION,
    &LAB_DRONES,
    &BENCH_ROBOTS,
    &BENCH_K,
    &BENCH_LABELS,
    &BENCH_DIMS,
    &BENCH_PERIODS,
    &FLOCK_ROBOTS,
    &FLOCK_DIMS,
    &FLOCK_ARENA,
    &FLOCK_K,
    &FLOCK_LABELS,
    &FLOCK_DURATION,
    &FLOCK_WINDOW,
    &FLOCK_SUBSTEPS,
    &FLOCK_SPEED,
    &FLOCK_SUITE_SEEDS,
    &SIM_CHECK_DRONES,
    &SIM_CHECK_RADIUS,
    &SIM_CHECK_CIRCLE_S,
    &SIM_CHECK_MAX_RMS_M,
    &SIM_CHECK_BENCH_DRONES,
    &SIM_CHECK_BENCH_S,
];

/// The limit of a config key path (`drones[3].initial_position[2]` finds
/// `drones[].initial_position`), if it has one.
pub fn config_limit(key_path: &str) -> Option<&'static Limit> {
    let pattern = pattern_of(key_path);
    CONFIG_LIMITS.iter().copied().find(|l| l.key == pattern)
}

/// A key path with its indices removed: `drones[3].initial_position[2]` →
/// `drones[].initial_position`.
pub fn pattern_of(key_path: &str) -> String {
    let mut out = String::with_capacity(key_path.len());
    let mut in_index = false;
    for c in key_path.chars() {
        match c {
            '[' => {
                in_index = true;
                out.push('[');
            }
            ']' => {
                in_index = false;
                out.push(']');
            }
            _ if in_index => {}
            _ => out.push(c),
        }
    }
    out.strip_suffix("[]").map(str::to_string).unwrap_or(out)
}

/// The table as Markdown (the README's configuration section holds this text).
pub fn markdown_table() -> String {
    let mut s =
        String::from("| key or flag | allowed | warning from | also |\n|---|---|---|---|\n");
    for l in CONFIG_LIMITS.iter().chain(FLAG_LIMITS) {
        let warn = l
            .warn_from
            .map(|(v, _)| l.value_text(v))
            .unwrap_or_default();
        s += &format!(
            "| `{}` | {} | {} | {} |\n",
            l.key,
            l.range_text(),
            warn,
            l.also
        );
    }
    s += &format!(
        "| `{FLOCKING_PREFIX}*` | checked by the flocking module (`flocking::config`) | | |\n"
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_refuse_nan_infinities_and_their_ends() {
        assert!(TAKEOFF_DURATION_S.contains(0.5));
        assert!(TAKEOFF_DURATION_S.contains(60.0));
        for v in [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e300,
            1e-300,
            0.0,
        ] {
            assert!(!TAKEOFF_DURATION_S.contains(v), "{v}");
        }
        assert!(!ESTOP_WATCHDOG_PERIOD_S.contains(1.0));
        assert!(LINK_LOSS_PROBABILITY.contains(0.0));
        assert!(!LINK_LOSS_PROBABILITY.contains(1.0));
        assert!(!LINK_LOSS_PROBABILITY.contains(-0.5));
    }

    #[test]
    fn messages_name_the_value_and_the_range() {
        let e = TAKEOFF_DURATION_S
            .check("flight.takeoff_duration_s", 1e300)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "flight.takeoff_duration_s: 1e300 s is outside the allowed range [0.5, 60] s"
        );
        assert_eq!(
            LINK_LOSS_PROBABILITY.range_text(),
            "[0, 1)",
            "probabilities have no unit"
        );
        assert_eq!(PHYSICS_DT_S.range_text(), "[1e-5, 0.01] s");
    }

    #[test]
    fn flag_parsers_refuse_text_and_values_outside() {
        assert_eq!(SIM_DURATION.parse_f64("12.5"), Ok(12.5));
        assert!(SIM_DURATION
            .parse_f64("1e20")
            .unwrap_err()
            .contains("[0, 604800] s"));
        assert!(SIM_DURATION.parse_f64("nan").is_err());
        assert!(SIM_DURATION
            .parse_f64("soon")
            .unwrap_err()
            .contains("not a number"));
        assert_eq!(FLOCK_ROBOTS.parse_count("10"), Ok(10));
        assert!(FLOCK_ROBOTS
            .parse_count("18446744073709551615")
            .unwrap_err()
            .contains("[2, 10000]"));
        assert!(FLOCK_ROBOTS.parse_count("18446744073709551616").is_err());
        assert!(FLOCK_ROBOTS.parse_count("-1").is_err());
        assert!(FLOCK_ROBOTS.parse_count("2.5").is_err());
    }

    #[test]
    fn warnings_start_at_their_threshold() {
        assert!(LINK_LOST_S.warning("failsafe.link_lost_s", 1.0).is_none());
        let w = LINK_LOST_S.warning("failsafe.link_lost_s", 5.0).unwrap();
        assert!(
            w.message.starts_with("5 s: the firmware stops the motors"),
            "{w}"
        );
    }

    #[test]
    fn key_paths_find_their_limit() {
        assert_eq!(
            config_limit("drones[3].initial_position[2]").map(|l| l.key),
            Some("drones[].initial_position")
        );
        assert_eq!(
            config_limit("flight.height_m").map(|l| l.key),
            Some("flight.height_m")
        );
        assert_eq!(config_limit("flight.nothing"), None);
    }

    #[test]
    fn every_key_and_flag_is_listed_once() {
        let mut keys: Vec<&str> = CONFIG_LIMITS
            .iter()
            .chain(FLAG_LIMITS)
            .map(|l| l.key)
            .collect();
        let n = keys.len();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), n, "a key is listed twice");
        for l in CONFIG_LIMITS.iter().chain(FLAG_LIMITS) {
            let (Bound::Inclusive(lo) | Bound::Exclusive(lo)) = l.min;
            let (Bound::Inclusive(hi) | Bound::Exclusive(hi)) = l.max;
            assert!(lo < hi, "{}: empty range", l.key);
            assert!(l.contains((lo + hi) / 2.0), "{}", l.key);
        }
    }
}
