//! Every numeric value of a [`FlockdConfig`] against its [`Limit`] in `config::ranges`.
//!
//! Contract: [`FlockdConfig::numeric_values`] lists every numeric leaf of the config (the
//! `flocking` table excepted, see `config::ranges`) with its key path; the range check
//! refuses the first value outside its limit and collects the warnings of the others.

use super::ranges::{self as r, Limit};
use super::{ConfigError, FaultDrill, FlockdConfig, Warning};
use crate::mocap::config::{BodyMapping, FrameConfig, MocapConfig, ValidationConfig};

/// One numeric value of a config: where it is, its limit and the value.
#[derive(Debug, Clone, PartialEq)]
pub struct NumericValue {
    pub key_path: String,
    pub limit: &'static Limit,
    pub value: f64,
}

struct Values(Vec<NumericValue>);

impl Values {
    fn push(&mut self, key_path: impl Into<String>, limit: &'static Limit, value: f64) {
        self.0.push(NumericValue {
            key_path: key_path.into(),
            limit,
            value,
        });
    }

    fn vector(&mut self, key_path: &str, limit: &'static Limit, values: &[f64]) {
        for (i, v) in values.iter().enumerate() {
            self.push(format!("{key_path}[{i}]"), limit, *v);
        }
    }

    fn mocap(&mut self, mocap: &MocapConfig) {
        match mocap {
            MocapConfig::Sim(m) => {
                self.push("mocap.rate_hz", &r::SIM_MOCAP_RATE_HZ, m.rate_hz);
                self.push(
                    "mocap.position_noise_m",
                    &r::SIM_MOCAP_POSITION_NOISE_M,
                    m.position_noise_m,
                );
                self.push(
                    "mocap.orientation_noise_rad",
                    &r::SIM_MOCAP_ORIENTATION_NOISE_RAD,
                    m.orientation_noise_rad,
                );
                self.push("mocap.latency_ms", &r::SIM_MOCAP_LATENCY_MS, m.latency_ms);
                self.push(
                    "mocap.dropout_probability",
                    &r::SIM_MOCAP_DROPOUT_PROBABILITY,
                    m.dropout_probability,
                );
                for (i, o) in m.outages.iter().enumerate() {
                    self.push(
                        format!("mocap.outages[{i}].from_s"),
                        &r::OUTAGE_FROM_S,
                        o.from_s,
                    );
                    if let Some(u) = o.until_s {
                        self.push(format!("mocap.outages[{i}].until_s"), &r::OUTAGE_UNTIL_S, u);
                    }
                }
            }
            MocapConfig::Natnet(n) => {
                self.push(
                    "mocap.command_port",
                    &r::MOCAP_COMMAND_PORT,
                    f64::from(n.command_port),
                );
                if let Some(port) = n.data_port {
                    self.push("mocap.data_port", &r::MOCAP_DATA_PORT, f64::from(port));
                }
                self.real_mocap(&n.bodies, &n.frame, &n.validation);
            }
            MocapConfig::Vrpn(n) => {
                self.push(
                    "mocap.reconnect_interval_ms",
                    &r::RECONNECT_INTERVAL_MS,
                    n.reconnect_interval_ms as f64,
                );
                self.real_mocap(&n.bodies, &n.frame, &n.validation);
            }
            MocapConfig::Qualisys(q) => {
                self.push(
                    "mocap.base_port",
                    &r::MOCAP_BASE_PORT,
                    f64::from(q.base_port),
                );
                if let Some(port) = q.udp_port {
                    self.push("mocap.udp_port", &r::MOCAP_UDP_PORT, f64::from(port));
                }
                self.push(
                    "mocap.reconnect_interval_ms",
                    &r::RECONNECT_INTERVAL_MS,
                    q.reconnect_interval_ms as f64,
                );
                self.real_mocap(&q.bodies, &q.frame, &q.validation);
            }
        }
    }

    fn real_mocap(&mut self, bodies: &[BodyMapping], frame: &FrameConfig, v: &ValidationConfig) {
        for (i, b) in bodies.iter().enumerate() {
            if let Some(id) = b.id {
                self.push(format!("mocap.bodies[{i}].id"), &r::BODY_ID, f64::from(id));
            }
        }
        if let Some(o) = &frame.offset_m {
            self.vector("mocap.frame.offset_m", &r::FRAME_OFFSET_M, o);
        }
        let p = "mocap.validation.";
        self.push(
            format!("{p}max_speed_m_s"),
            &r::VALIDATION_MAX_SPEED_M_S,
            v.max_speed_m_s,
        );
        self.push(
            format!("{p}jump_margin_m"),
            &r::VALIDATION_JUMP_MARGIN_M,
            v.jump_margin_m,
        );
        self.push(
            format!("{p}reacquire_after_ms"),
            &r::VALIDATION_REACQUIRE_AFTER_MS,
            v.reacquire_after_ms,
        );
        self.push(
            format!("{p}max_age_ms"),
            &r::VALIDATION_MAX_AGE_MS,
            v.max_age_ms,
        );
        self.push(
            format!("{p}quaternion_norm_tolerance"),
            &r::VALIDATION_QUATERNION_TOLERANCE,
            v.quaternion_norm_tolerance,
        );
    }
}

/// The `[mocap]` table's numbers inside their ranges (what `flockd mocap` checks, which
/// reads only that table); `Ok` carries the warnings.
pub fn check_mocap_ranges(mocap: &MocapConfig) -> Result<Vec<Warning>, ConfigError> {
    let mut v = Values(Vec::new());
    v.mocap(mocap);
    check(v.0)
}

fn check(values: Vec<NumericValue>) -> Result<Vec<Warning>, ConfigError> {
    let mut warnings = Vec::new();
    for n in values {
        n.limit.check(&n.key_path, n.value)?;
        warnings.extend(n.limit.warning(&n.key_path, n.value));
    }
    Ok(warnings)
}

impl FlockdConfig {
    /// Every numeric value of the config outside `[flocking]`, with its key path and limit.
    pub fn numeric_values(&self) -> Vec<NumericValue> {
        let mut v = Values(Vec::new());
        for (i, d) in self.drones.iter().enumerate() {
            v.vector(
                &format!("drones[{i}].initial_position"),
                &r::DRONE_INITIAL_POSITION,
                &d.initial_position,
            );
            if let Some(volts) = d.sim_battery_v {
                v.push(
                    format!("drones[{i}].sim_battery_v"),
                    &r::DRONE_SIM_BATTERY_V,
                    volts,
                );
            }
        }
        for (j, radio) in self.radios.iter().enumerate() {
            v.push(
                format!("radios[{j}].budget_packets_per_s"),
                &r::RADIO_BUDGET,
                radio.budget_packets_per_s,
            );
        }
        let rt = &self.rates;
        v.push("rates.planning_hz", &r::PLANNING_HZ, rt.planning_hz);
        v.push("rates.setpoint_hz", &r::SETPOINT_HZ, rt.setpoint_hz);
        v.push("rates.pose_hz", &r::POSE_HZ, rt.pose_hz);
        v.push("rates.status_hz", &r::STATUS_HZ, rt.status_hz);
        v.push(
            "rates.min_setpoint_hz",
            &r::MIN_SETPOINT_HZ,
            rt.min_setpoint_hz,
        );
        v.push("rates.min_pose_hz", &r::MIN_POSE_HZ, rt.min_pose_hz);
        v.push("rates.plan_lead_ms", &r::PLAN_LEAD_MS, rt.plan_lead_ms);

        let f = &self.flight;
        v.push("flight.height_m", &r::HEIGHT_M, f.height_m);
        v.push(
            "flight.takeoff_duration_s",
            &r::TAKEOFF_DURATION_S,
            f.takeoff_duration_s,
        );
        v.push(
            "flight.land_duration_s",
            &r::LAND_DURATION_S,
            f.land_duration_s,
        );
        v.push(
            "flight.mission_duration_s",
            &r::MISSION_DURATION_S,
            f.mission_duration_s,
        );
        v.push("flight.yaw_rad", &r::YAW_RAD, f.yaw_rad);
        v.push(
            "flight.command_repeats",
            &r::COMMAND_REPEATS,
            f64::from(f.command_repeats),
        );
        v.push(
            "flight.min_airborne_fraction",
            &r::MIN_AIRBORNE_FRACTION,
            f.min_airborne_fraction,
        );
        if let Some(seed) = f.planner_seed {
            // Every u64 is a seed; listed so the table covers the key.
            v.push("flight.planner_seed", &r::PLANNER_SEED, seed as f64);
        }

        let fs = &self.failsafe;
        let p = "failsafe.";
        for (key, limit, value) in [
            (
                "tracking_stale_s",
                &r::TRACKING_STALE_S,
                fs.tracking_stale_s,
            ),
            (
                "hold_before_land_s",
                &r::HOLD_BEFORE_LAND_S,
                fs.hold_before_land_s,
            ),
            ("link_lost_s", &r::LINK_LOST_S, fs.link_lost_s),
            ("max_pose_jump_m", &r::MAX_POSE_JUMP_M, fs.max_pose_jump_m),
            (
                "estop_watchdog_period_s",
                &r::ESTOP_WATCHDOG_PERIOD_S,
                fs.estop_watchdog_period_s,
            ),
            ("max_tilt_deg", &r::MAX_TILT_DEG, fs.max_tilt_deg),
            (
                "max_fall_speed_m_s",
                &r::MAX_FALL_SPEED_M_S,
                fs.max_fall_speed_m_s,
            ),
            (
                "contact_distance_m",
                &r::CONTACT_DISTANCE_M,
                fs.contact_distance_m,
            ),
            ("crash_confirm_s", &r::CRASH_CONFIRM_S, fs.crash_confirm_s),
        ] {
            v.push(format!("{p}{key}"), limit, value);
        }

        v.vector("geofence.min", &r::GEOFENCE_MIN, &self.geofence.min);
        v.vector("geofence.max", &r::GEOFENCE_MAX, &self.geofence.max);
        v.push(
            "limits.max_speed_m_s",
            &r::MAX_SPEED_M_S,
            self.limits.max_speed_m_s,
        );
        v.push(
            "limits.max_acceleration_m_s2",
            &r::MAX_ACCELERATION_M_S2,
            self.limits.max_acceleration_m_s2,
        );

        let tr = &self.tracking;
        if let Some(x) = tr.position_noise_m {
            v.push(
                "tracking.position_noise_m",
                &r::TRACKING_POSITION_NOISE_M,
                x,
            );
        }
        if let Some(x) = tr.mocap_rate_hz {
            v.push("tracking.mocap_rate_hz", &r::TRACKING_MOCAP_RATE_HZ, x);
        }
        if let Some(x) = tr.mocap_latency_ms {
            v.push(
                "tracking.mocap_latency_ms",
                &r::TRACKING_MOCAP_LATENCY_MS,
                x,
            );
        }
        v.push(
            "tracking.acceleration_noise_m_s2",
            &r::ACCELERATION_NOISE_M_S2,
            tr.acceleration_noise_m_s2,
        );
        let sep = &self.separation;
        v.push(
            "separation.min_distance_m",
            &r::SEPARATION_MIN_DISTANCE_M,
            sep.min_distance_m,
        );
        v.push(
            "separation.uncertainty_sigmas",
            &r::UNCERTAINTY_SIGMAS,
            sep.uncertainty_sigmas,
        );
        v.push(
            "separation.response_time_s",
            &r::RESPONSE_TIME_S,
            sep.response_time_s,
        );
        v.push(
            "separation.blind_drift_m_s",
            &r::BLIND_DRIFT_M_S,
            sep.blind_drift_m_s,
        );
        v.push(
            "separation.blind_radius_max_m",
            &r::BLIND_RADIUS_MAX_M,
            sep.blind_radius_max_m,
        );

        let pf = &self.preflight;
        let p = "preflight.";
        for (key, limit, value) in [
            (
                "min_battery_v",
                &r::PREFLIGHT_MIN_BATTERY_V,
                pf.min_battery_v,
            ),
            (
                "probe_packets",
                &r::PREFLIGHT_PROBE_PACKETS,
                f64::from(pf.probe_packets),
            ),
            (
                "min_ack_ratio",
                &r::PREFLIGHT_MIN_ACK_RATIO,
                pf.min_ack_ratio,
            ),
            (
                "max_position_error_m",
                &r::PREFLIGHT_MAX_POSITION_ERROR_M,
                pf.max_position_error_m,
            ),
            ("max_tilt_deg", &r::PREFLIGHT_MAX_TILT_DEG, pf.max_tilt_deg),
            (
                "max_pose_age_ms",
                &r::PREFLIGHT_MAX_POSE_AGE_MS,
                pf.max_pose_age_ms,
            ),
            ("mocap_wait_s", &r::PREFLIGHT_MOCAP_WAIT_S, pf.mocap_wait_s),
            (
                "answer_timeout_s",
                &r::PREFLIGHT_ANSWER_TIMEOUT_S,
                pf.answer_timeout_s,
            ),
        ] {
            v.push(format!("{p}{key}"), limit, value);
        }

        let s = &self.sim;
        v.push("sim.seed", &r::SIM_SEED, s.seed as f64);
        v.push("sim.physics_dt_s", &r::PHYSICS_DT_S, s.physics_dt_s);
        v.push(
            "sim.link_loss_probability",
            &r::LINK_LOSS_PROBABILITY,
            s.link_loss_probability,
        );
        v.push(
            "sim.link_latency_ms",
            &r::LINK_LATENCY_MS,
            s.link_latency_ms,
        );
        for (i, fault) in s.faults.iter().enumerate() {
            let key = |k: &str| format!("sim.faults[{i}].{k}");
            let (from, until) = fault.window();
            v.push(key("from_s"), &r::FAULT_FROM_S, from);
            if let Some(u) = until {
                v.push(key("until_s"), &r::FAULT_UNTIL_S, u);
            }
            match fault {
                FaultDrill::LossBurst { probability, .. } => {
                    v.push(key("probability"), &r::FAULT_PROBABILITY, *probability)
                }
                FaultDrill::MocapNoise { noise_m, .. } => {
                    v.push(key("noise_m"), &r::FAULT_NOISE_M, *noise_m)
                }
                FaultDrill::LinkLatency { latency_ms, .. } => {
                    v.push(key("latency_ms"), &r::FAULT_LATENCY_MS, *latency_ms)
                }
                _ => {}
            }
        }

        v.mocap(&self.mocap);
        v.push(
            "live.client_queue",
            &r::LIVE_CLIENT_QUEUE,
            self.live.client_queue as f64,
        );
        if let Some(swarm) = &self.swarm {
            v.push(
                "swarm.stale_after_s",
                &r::SWARM_STALE_AFTER_S,
                swarm.stale_after_s,
            );
            v.push(
                "swarm.phase_timeout_s",
                &r::SWARM_PHASE_TIMEOUT_S,
                swarm.phase_timeout_s,
            );
            v.push("swarm.publish_hz", &r::SWARM_PUBLISH_HZ, swarm.publish_hz);
            v.push(
                "swarm.zenoh.port_base",
                &r::SWARM_ZENOH_PORT_BASE,
                f64::from(swarm.zenoh.port_base),
            );
        }
        v.0
    }

    /// Every numeric value inside its range (see `config::ranges`); `Ok` carries the
    /// warnings of legal but unsafe values.
    pub(super) fn check_ranges(&self) -> Result<Vec<Warning>, ConfigError> {
        check(self.numeric_values())
    }
}
