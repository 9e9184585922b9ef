//! Pure validation of a parsed [`FlockdConfig`]: every error and warning names its key path.

use std::collections::HashMap;

use super::uri::{parse_drone_uri, parse_radio_uri};
use super::{ConfigError, FlockdConfig, StreamingMode, Warning};
use crate::flocking::ParamError;
use crate::station::rate_plan::{RatePlan, STREAMING_SHARE};

/// Longer blind holds (`failsafe.hold_before_land_s` with `hold_then_land`) get a warning:
/// an onboard estimate without mocap drifts, and the others avoid its last known position.
const MAX_QUIET_BLIND_HOLD_S: f64 = 5.0;

/// A drone starts at least this far below `flight.height_m`, m: the takeoff climbs.
const MIN_TAKEOFF_CLIMB_M: f64 = 0.1;

/// Packet load of one radio per the budget arithmetic in the module docs.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RadioLoad {
    /// Index into `radios`.
    pub radio: usize,
    pub name: String,
    /// Drone indices carried by this radio, in robot order.
    pub drones: Vec<usize>,
    /// ⌈N/2⌉ · pose_hz (poses broadcast two per packet).
    pub pose_packets_per_s: f64,
    /// N · setpoint_hz (one unicast full-state setpoint per drone), or in trajectory mode
    /// N · planning_hz (one go-to per drone per planning period).
    pub setpoint_packets_per_s: f64,
    pub total_packets_per_s: f64,
    pub budget_packets_per_s: f64,
    /// The rates the scheduler grants each of its drones (`station::rate_plan`).
    pub plan: RatePlan,
}

impl RadioLoad {
    /// Fraction of the budget used (1.0 = full).
    pub fn utilisation(&self) -> f64 {
        self.total_packets_per_s / self.budget_packets_per_s
    }

    /// Poses per drone per second the scheduler grants, at most `pose_hz`.
    pub fn pose_rate_per_drone(&self, pose_hz: f64) -> f64 {
        self.plan.pose_hz.min(pose_hz)
    }
}

/// A flocking parameter error as a config error at the key it names.
fn flocking_error(e: &ParamError) -> ConfigError {
    let key_path = match e {
        ParamError::NeighbourCount { .. } => "flocking.k".to_string(),
        ParamError::Dims(_) => "flocking.dims".to_string(),
        ParamError::Field { field, .. } => format!("flocking.params.{field}"),
        ParamError::LatticeStep { .. } => "flocking.params.d_u".to_string(),
        ParamError::MorseLengths { .. } => "flocking.params.morse_ka".to_string(),
        ParamError::Mission(m) => m.key_path().to_string(),
        _ => "flocking.params".to_string(),
    };
    let message = e.to_string();
    // B's messages start with `flocking.x = v: `; keep only what follows the key.
    let message = match message.split_once(": ") {
        Some((head, rest)) if head.starts_with("flocking") => rest.to_string(),
        _ => message,
    };
    ConfigError::invalid(key_path, message)
}

/// Distance between two Crazyflie centres at which their frames touch, m (the simulator's
/// collision distance).
pub const BODY_CLEARANCE_M: f64 = 0.2;
/// Equivalent noise bandwidth of the onboard estimator's correction from external poses,
/// Hz: a double pole at 10 rad/s, which averages pose noise over about 80 ms.
pub const ONBOARD_NOISE_BANDWIDTH_HZ: f64 = 12.5;
/// Poses per drone per second below which its onboard estimate is starved, Hz.
pub const MIN_POSE_RATE_HZ: f64 = 10.0;

/// What the separation check of [`FlockdConfig::validate`] computed (`flockd check` shows
/// the warnings derived from it).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SeparationBudget {
    /// Mocap position noise per axis, m.
    pub mocap_noise_m: f64,
    /// The station filter's settled position standard deviation per axis, m.
    pub filtered_std_m: f64,
    /// Poses per drone per second on the most loaded radio, Hz.
    pub pose_rate_hz: f64,
    /// Expected error per axis of each drone's own position estimate, m.
    pub onboard_std_m: f64,
    /// Smallest `separation.min_distance_m` that keeps bodies apart at 3σ of that error, m.
    pub required_min_distance_m: f64,
    /// Mocap latency + pose period + setpoint period (+ simulated radio latency), s.
    pub loop_delay_s: f64,
}

impl FlockdConfig {
    /// The separation budget (see [`SeparationBudget`]) for the given radio loads.
    pub fn separation_budget(&self, loads: &[RadioLoad]) -> SeparationBudget {
        let rate = self.mocap_rate_hz();
        let tracker = crate::station::tracker::TrackerConfig {
            stale_after: std::time::Duration::ZERO,
            max_jump_m: f64::INFINITY,
            plausible_min: crate::model::Vec3::repeat(f64::NEG_INFINITY),
            plausible_max: crate::model::Vec3::repeat(f64::INFINITY),
            position_noise_m: self.mocap_position_noise_m(),
            acceleration_noise_m_s2: self.tracking.acceleration_noise_m_s2,
        };
        let filtered_std_m = tracker.steady_position_std_m(rate);
        let pose_rate_hz = loads
            .iter()
            .map(|l| l.pose_rate_per_drone(self.rates.pose_hz))
            .fold(self.rates.pose_hz, f64::min);
        let forwarded = if self.tracking.forward_filtered {
            filtered_std_m
        } else {
            self.mocap_position_noise_m()
        };
        let averaging = (ONBOARD_NOISE_BANDWIDTH_HZ / pose_rate_hz.max(1e-3)).min(1.0);
        let onboard_std_m = if self.tracking.forward_filtered {
            forwarded
        } else {
            forwarded * averaging.sqrt()
        };
        let sim_radio = self.radios.iter().any(|r| r.uri.starts_with("sim://"));
        let link_s = if sim_radio {
            self.sim.link_latency_ms / 1000.0
        } else {
            0.0
        };
        SeparationBudget {
            mocap_noise_m: self.mocap_position_noise_m(),
            filtered_std_m,
            pose_rate_hz,
            onboard_std_m,
            required_min_distance_m: BODY_CLEARANCE_M + 3.0 * 2f64.sqrt() * onboard_std_m,
            loop_delay_s: self.mocap_latency_ms() / 1000.0
                + 1.0 / pose_rate_hz.max(1e-3)
                + 1.0 / self.rates.setpoint_hz
                + link_s,
        }
    }

    /// Warnings when noise, latency or the packet budget make the separation unsafe.
    fn separation_warnings(&self, loads: &[RadioLoad]) -> Vec<Warning> {
        let mut warnings = Vec::new();
        let b = self.separation_budget(loads);
        let sep = &self.separation;
        let why = format!(
            "mocap noise {:.3} m ({:.3} m filtered), {:.0} poses/s per drone: each drone's own estimate is off by ≈ {:.3} m per axis",
            b.mocap_noise_m, b.filtered_std_m, b.pose_rate_hz, b.onboard_std_m
        );
        if !sep.enabled {
            if b.required_min_distance_m > BODY_CLEARANCE_M + 0.05 {
                warnings.push(Warning {
                    key_path: "separation.enabled".into(),
                    message: format!("{why}; without separation keeping drones may touch"),
                });
            }
            return warnings;
        }
        if sep.min_distance_m < b.required_min_distance_m {
            warnings.push(Warning {
                key_path: "separation.min_distance_m".into(),
                message: format!(
                    "{} m is unsafe: {why}; keep at least {:.2} m (bodies touch at {BODY_CLEARANCE_M} m)",
                    sep.min_distance_m, b.required_min_distance_m
                ),
            });
        }
        if b.loop_delay_s >= sep.response_time_s {
            warnings.push(Warning {
                key_path: "separation.response_time_s".into(),
                message: format!(
                    "{} s is shorter than the loop delay {:.3} s (mocap latency + pose and setpoint periods): pairs overshoot their distance; use at least {:.2} s",
                    sep.response_time_s,
                    b.loop_delay_s,
                    2.0 * b.loop_delay_s
                ),
            });
        }
        for l in loads {
            let per_drone = l.pose_rate_per_drone(self.rates.pose_hz);
            if per_drone < MIN_POSE_RATE_HZ {
                warnings.push(Warning {
                    key_path: format!("radios[{}].budget_packets_per_s", l.radio),
                    message: format!(
                        "radio `{}` leaves {per_drone:.1} poses/s per drone after the setpoints: the drones' own estimates drift and separation is not kept; carry fewer drones or lower rates.setpoint_hz",
                        l.name
                    ),
                });
            }
        }
        warnings
    }

    /// Packet load per radio (see [`RadioLoad`]).
    pub fn radio_loads(&self) -> Result<Vec<RadioLoad>, ConfigError> {
        let assignment = self.drone_radio_indices()?;
        Ok(self
            .radios
            .iter()
            .enumerate()
            .map(|(j, r)| {
                let drones: Vec<usize> = assignment
                    .iter()
                    .enumerate()
                    .filter(|(_, &a)| a == j)
                    .map(|(i, _)| i)
                    .collect();
                let n = drones.len() as f64;
                let pose = (drones.len().div_ceil(2)) as f64 * self.rates.pose_hz;
                let setpoint = n * self.rates.uplink_hz(&self.streaming);
                RadioLoad {
                    radio: j,
                    name: r.name.clone(),
                    pose_packets_per_s: pose,
                    setpoint_packets_per_s: setpoint,
                    total_packets_per_s: pose + setpoint,
                    budget_packets_per_s: r.budget_packets_per_s,
                    plan: self.rates.plan_for(
                        &self.streaming,
                        drones.len(),
                        r.budget_packets_per_s,
                    ),
                    drones,
                }
            })
            .collect())
    }

    /// Check everything; `Ok` carries the warnings. Errors are not yet located in a file
    /// (the loader adds file, line and column).
    pub fn validate(&self) -> Result<Vec<Warning>, ConfigError> {
        let mut warnings = Vec::new();
        let n = self.drones.len();
        if n == 0 {
            return Err(ConfigError::invalid(
                "drones",
                "the swarm is empty: add [[drones]] entries",
            ));
        }

        // Every number inside its range first (`config::ranges`): the checks below
        // combine values and may rely on them being finite and sensible.
        warnings.extend(self.check_ranges()?);
        if let Some(swarm) = &self.swarm {
            swarm.validate()?;
        }

        // Geofence: other checks refer to it.
        let g = &self.geofence;
        for axis in 0..3 {
            let name = ["x", "y", "z"][axis];
            if g.min[axis] >= g.max[axis] {
                return Err(ConfigError::invalid(
                    "geofence.max",
                    format!(
                        "geofence inverted on {name}: max {} ≤ min {}",
                        g.max[axis], g.min[axis]
                    ),
                ));
            }
        }

        // Drones.
        let mut names: HashMap<&str, usize> = HashMap::new();
        let mut bodies: HashMap<&str, usize> = HashMap::new();
        let mut addresses: HashMap<(String, [u8; 5]), usize> = HashMap::new();
        for (i, d) in self.drones.iter().enumerate() {
            if d.name.trim().is_empty() {
                return Err(ConfigError::invalid(
                    format!("drones[{i}].name"),
                    "is empty",
                ));
            }
            if let Some(j) = names.insert(&d.name, i) {
                return Err(ConfigError::invalid(
                    format!("drones[{i}].name"),
                    format!("duplicate name `{}` (also drones[{j}])", d.name),
                ));
            }
            if let Some(j) = bodies.insert(d.mocap_body_name(), i) {
                return Err(ConfigError::invalid(
                    format!("drones[{i}].mocap_body"),
                    format!(
                        "rigid body `{}` is also used by drones[{j}]",
                        d.mocap_body_name()
                    ),
                ));
            }
            let uri = parse_drone_uri(&d.uri)
                .map_err(|m| ConfigError::invalid(format!("drones[{i}].uri"), m))?;
            if let Some(j) = addresses.insert((uri.radio_part.clone(), uri.address.0), i) {
                return Err(ConfigError::invalid(
                    format!("drones[{i}].uri"),
                    format!(
                        "`{}` has the same radio and address as drones[{j}] (`{}`)",
                        d.uri, self.drones[j].uri
                    ),
                ));
            }
            let p = d.initial_position_vec();
            if !g.contains(&p) {
                return Err(ConfigError::invalid(
                    format!("drones[{i}].initial_position"),
                    format!(
                        "[{}, {}, {}] is outside the geofence {:?}..{:?}",
                        p.x, p.y, p.z, g.min, g.max
                    ),
                ));
            }
            if p.z > self.flight.height_m - MIN_TAKEOFF_CLIMB_M {
                return Err(ConfigError::invalid(
                    format!("drones[{i}].initial_position"),
                    format!(
                        "starts at z = {} m, but a drone starts on the ground: at least {MIN_TAKEOFF_CLIMB_M} m below flight.height_m = {} m",
                        p.z, self.flight.height_m
                    ),
                ));
            }
        }
        for i in 0..n {
            for j in (i + 1)..n {
                let d = (self.drones[i].initial_position_vec()
                    - self.drones[j].initial_position_vec())
                .norm();
                if d < 0.2 {
                    return Err(ConfigError::invalid(
                        format!("drones[{j}].initial_position"),
                        format!(
                            "{d:.3} m from drones[{i}] (`{}`): closer than 0.2 m",
                            self.drones[i].name
                        ),
                    ));
                } else if d < 0.4 {
                    warnings.push(Warning {
                        key_path: format!("drones[{j}].initial_position"),
                        message: format!("only {d:.2} m from drones[{i}]; downwash below 0.4 m"),
                    });
                }
            }
        }

        // Radios.
        if self.radios.is_empty() {
            return Err(ConfigError::invalid(
                "radios",
                "no radios: add a [[radios]] entry",
            ));
        }
        let mut radio_names: HashMap<&str, usize> = HashMap::new();
        let mut radio_uris: HashMap<String, usize> = HashMap::new();
        for (j, r) in self.radios.iter().enumerate() {
            if r.name.trim().is_empty() {
                return Err(ConfigError::invalid(
                    format!("radios[{j}].name"),
                    "is empty",
                ));
            }
            if let Some(k) = radio_names.insert(&r.name, j) {
                return Err(ConfigError::invalid(
                    format!("radios[{j}].name"),
                    format!("duplicate radio name `{}` (also radios[{k}])", r.name),
                ));
            }
            let part = parse_radio_uri(&r.uri)
                .map_err(|m| ConfigError::invalid(format!("radios[{j}].uri"), m))?
                .radio_part;
            if let Some(k) = radio_uris.insert(part, j) {
                return Err(ConfigError::invalid(
                    format!("radios[{j}].uri"),
                    format!("same radio as radios[{k}] (`{}`)", self.radios[k].uri),
                ));
            }
        }

        // Rates (before the budget arithmetic).
        if self.rates.setpoint_hz < self.rates.planning_hz {
            return Err(ConfigError::invalid(
                "rates.setpoint_hz",
                format!(
                    "{} Hz is slower than planning ({} Hz): every plan needs setpoints",
                    self.rates.setpoint_hz, self.rates.planning_hz
                ),
            ));
        }
        if self.rates.setpoint_hz < 2.0 {
            warnings.push(Warning {
                key_path: "rates.setpoint_hz".into(),
                message: "below 2 Hz the firmware's 500 ms setpoint watchdog levels out".into(),
            });
        }

        let loads = self.radio_loads()?;
        for load in &loads {
            if load.drones.is_empty() {
                return Err(ConfigError::invalid(
                    format!("radios[{}]", load.radio),
                    format!("radio `{}` carries no drones", load.name),
                ));
            }
            let k = load.drones.len();
            let rt = &self.rates;
            let trajectory = self.streaming.mode == StreamingMode::Trajectory;
            if !load.plan.floors_met {
                let message = if trajectory {
                    format!(
                        "radio `{}` cannot carry its {k} drones in trajectory mode: {k}·{} Hz {} (rates.planning_hz × {} per plan) + ⌈{k}/2⌉·{} Hz poses do not fit in {:.0}% of its budget of {:.0} packets/s; add a radio or lower rates.min_pose_hz",
                        load.name,
                        rt.uplink_hz(&self.streaming),
                        self.streaming.plan_packets_name(),
                        self.streaming.packets_per_plan(),
                        rt.min_pose_hz.min(rt.pose_hz),
                        100.0 * STREAMING_SHARE,
                        load.budget_packets_per_s
                    )
                } else {
                    format!(
                        "radio `{}` cannot carry its {k} drones even at the floors: {k}·{} Hz setpoints + ⌈{k}/2⌉·{} Hz poses do not fit in {:.0}% of its budget of {:.0} packets/s; add a radio, lower rates.min_setpoint_hz / rates.min_pose_hz or set streaming.mode = \"trajectory\"",
                        load.name,
                        rt.min_setpoint_hz.min(rt.setpoint_hz),
                        rt.min_pose_hz.min(rt.pose_hz),
                        100.0 * STREAMING_SHARE,
                        load.budget_packets_per_s
                    )
                };
                return Err(ConfigError::invalid(
                    format!("radios[{}].budget_packets_per_s", load.radio),
                    message,
                ));
            }
            let uplink_hz = rt.uplink_hz(&self.streaming);
            let full = load.plan.pose_hz >= rt.pose_hz && load.plan.setpoint_hz >= uplink_hz;
            if !full {
                let what = self.streaming.plan_packets_name();
                let (what, policy) = if trajectory {
                    (what, format!("{what} never yield"))
                } else {
                    (
                        "setpoints",
                        format!("rates.yield_first = \"{}\"", rt.yield_first.name()),
                    )
                };
                warnings.push(Warning {
                    key_path: format!("radios[{}].budget_packets_per_s", load.radio),
                    message: format!(
                        "radio `{}` needs {:.0} packets/s ({k} drones: ⌈{k}/2⌉·{} Hz poses + {k}·{} Hz {what}) but streams in {:.0}% of its budget of {:.0}; each drone gets {:.1} Hz {what} and {:.1} Hz poses ({policy})",
                        load.name,
                        load.total_packets_per_s,
                        rt.pose_hz,
                        uplink_hz,
                        100.0 * STREAMING_SHARE,
                        load.budget_packets_per_s,
                        load.plan.setpoint_hz,
                        load.plan.pose_hz,
                    ),
                });
            }
        }

        // Flocking (`flocking::config`'s validator; its errors name `flocking.…` keys).
        // A station of a swarm of several finds neighbours at the other stations too.
        let planned_with =
            crate::station::config::planning_robots(n, self.flocking.k, self.swarm.is_some());
        match self.flocking.validate(planned_with) {
            Ok(ws) => warnings.extend(ws.into_iter().map(|w| Warning {
                key_path: w.field,
                message: w.message,
            })),
            Err(e) => return Err(flocking_error(&e)),
        }
        for (i, w) in self.flocking.mission.waypoints.iter().enumerate() {
            if !g.contains(&crate::model::Vec3::new(w[0], w[1], w[2])) {
                return Err(ConfigError::invalid(
                    format!("flocking.mission.waypoints[{i}]"),
                    format!("{w:?} is outside the geofence {:?}..{:?}", g.min, g.max),
                ));
            }
        }
        let controller_hz = self.flocking.resolve().planning_rate_hz;
        if (controller_hz - self.rates.planning_hz).abs() > 1e-9 {
            warnings.push(Warning {
                key_path: "rates.planning_hz".into(),
                message: format!(
                    "{} Hz, but the flocking preset assumes {} Hz (flocking.params.planning_rate_hz)",
                    self.rates.planning_hz, controller_hz
                ),
            });
        }

        // Flight.
        let fl = &self.flight;
        if fl.height_m > g.max[2] || fl.height_m < g.min[2] {
            return Err(ConfigError::invalid(
                "flight.height_m",
                format!(
                    "{} m is outside the geofence's z range {}..{}",
                    fl.height_m, g.min[2], g.max[2]
                ),
            ));
        }

        // Failsafes.
        let fs = &self.failsafe;
        if fs.tracking_lost_action == crate::station::config::TrackingLostAction::HoldThenLand
            && fs.hold_before_land_s > MAX_QUIET_BLIND_HOLD_S
        {
            warnings.push(Warning {
                key_path: "failsafe.hold_before_land_s".into(),
                message: format!(
                    "with hold_then_land a drone without poses holds longer than \
                     {MAX_QUIET_BLIND_HOLD_S} s on its onboard estimate, which drifts while the \
                     others avoid its last known position"
                ),
            });
        }
        warnings.extend(self.separation_warnings(&loads));

        // The simulated mocap's outages name drones' bodies.
        if let Some(m) = self.sim_mocap() {
            for (i, o) in m.outages.iter().enumerate() {
                if !self.drones.iter().any(|d| d.mocap_body_name() == o.body) {
                    return Err(ConfigError::invalid(
                        format!("mocap.outages[{i}].body"),
                        format!("no drone has the mocap body `{}`", o.body),
                    ));
                }
                if let Some(u) = o.until_s.filter(|u| *u <= o.from_s) {
                    return Err(ConfigError::invalid(
                        format!("mocap.outages[{i}].until_s"),
                        format!("{u} s is not after from_s = {} s", o.from_s),
                    ));
                }
            }
        }

        self.validate_fault_drills()?;

        Ok(warnings)
    }
}
