//! Pure validation of a parsed [`FlockdConfig`]: every error and warning names its key path.

use std::collections::HashMap;

use super::uri::{parse_drone_uri, parse_radio_uri};
use super::{ConfigError, FlockdConfig, Warning};
use crate::flocking::ParamError;

/// Longer blind holds (`failsafe.hold_before_land_s` with `hold_then_land`) get a warning:
/// an onboard estimate without mocap drifts, and the others avoid its last known position.
const MAX_QUIET_BLIND_HOLD_S: f64 = 5.0;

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
    /// N · setpoint_hz (one unicast full-state setpoint per drone).
    pub setpoint_packets_per_s: f64,
    pub total_packets_per_s: f64,
    pub budget_packets_per_s: f64,
}

impl RadioLoad {
    /// Fraction of the budget used (1.0 = full).
    pub fn utilisation(&self) -> f64 {
        self.total_packets_per_s / self.budget_packets_per_s
    }
}

fn finite_positive(v: f64, key: &str) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            key,
            format!("must be a positive number, got {v}"),
        ))
    }
}

fn finite_non_negative(v: f64, key: &str) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::invalid(key, format!("must be ≥ 0, got {v}")))
    }
}

fn probability(v: f64, key: &str) -> Result<(), ConfigError> {
    if (0.0..1.0).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            key,
            format!("must be a probability in [0, 1), got {v}"),
        ))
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

impl FlockdConfig {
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
                let setpoint = n * self.rates.setpoint_hz;
                RadioLoad {
                    radio: j,
                    name: r.name.clone(),
                    drones,
                    pose_packets_per_s: pose,
                    setpoint_packets_per_s: setpoint,
                    total_packets_per_s: pose + setpoint,
                    budget_packets_per_s: r.budget_packets_per_s,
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

        // Geofence first: other checks refer to it.
        let g = &self.geofence;
        for axis in 0..3 {
            let name = ["x", "y", "z"][axis];
            if !(g.min[axis].is_finite() && g.max[axis].is_finite()) {
                return Err(ConfigError::invalid(
                    "geofence",
                    format!("{name} bounds must be finite"),
                ));
            }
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
            if !p.iter().all(|c| c.is_finite()) {
                return Err(ConfigError::invalid(
                    format!("drones[{i}].initial_position"),
                    "must be finite",
                ));
            }
            if !g.contains(&p) {
                return Err(ConfigError::invalid(
                    format!("drones[{i}].initial_position"),
                    format!(
                        "[{}, {}, {}] is outside the geofence {:?}..{:?}",
                        p.x, p.y, p.z, g.min, g.max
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
            finite_positive(
                r.budget_packets_per_s,
                &format!("radios[{j}].budget_packets_per_s"),
            )?;
        }

        // Rates (before the budget arithmetic).
        finite_positive(self.rates.planning_hz, "rates.planning_hz")?;
        finite_positive(self.rates.setpoint_hz, "rates.setpoint_hz")?;
        finite_positive(self.rates.pose_hz, "rates.pose_hz")?;
        finite_positive(self.rates.status_hz, "rates.status_hz")?;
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
            if load.total_packets_per_s > load.budget_packets_per_s {
                warnings.push(Warning {
                    key_path: format!("radios[{}].budget_packets_per_s", load.radio),
                    message: format!(
                        "radio `{}` needs {:.0} packets/s ({} drones: ⌈{}/2⌉·{} Hz poses + {}·{} Hz setpoints) but its budget is {:.0}; the scheduler will drop poses",
                        load.name,
                        load.total_packets_per_s,
                        load.drones.len(),
                        load.drones.len(),
                        self.rates.pose_hz,
                        load.drones.len(),
                        self.rates.setpoint_hz,
                        load.budget_packets_per_s
                    ),
                });
            }
        }

        // Flocking (engineer B's validator; its errors name `flocking.…` keys).
        match self.flocking.validate(n) {
            Ok(ws) => warnings.extend(ws.into_iter().map(|w| Warning {
                key_path: w.field,
                message: w.message,
            })),
            Err(e) => return Err(flocking_error(&e)),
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
        finite_positive(fl.height_m, "flight.height_m")?;
        if fl.height_m > g.max[2] || fl.height_m < g.min[2] {
            return Err(ConfigError::invalid(
                "flight.height_m",
                format!(
                    "{} m is outside the geofence's z range {}..{}",
                    fl.height_m, g.min[2], g.max[2]
                ),
            ));
        }
        finite_positive(fl.takeoff_duration_s, "flight.takeoff_duration_s")?;
        finite_positive(fl.land_duration_s, "flight.land_duration_s")?;
        finite_non_negative(fl.mission_duration_s, "flight.mission_duration_s")?;
        if !fl.yaw_rad.is_finite() {
            return Err(ConfigError::invalid("flight.yaw_rad", "must be finite"));
        }
        if fl.command_repeats == 0 {
            return Err(ConfigError::invalid(
                "flight.command_repeats",
                "must be at least 1",
            ));
        }
        if !(0.0..=1.0).contains(&fl.min_airborne_fraction) {
            return Err(ConfigError::invalid(
                "flight.min_airborne_fraction",
                format!("{} is not a fraction in 0..=1", fl.min_airborne_fraction),
            ));
        }

        // Failsafes.
        let fs = &self.failsafe;
        finite_positive(fs.tracking_stale_s, "failsafe.tracking_stale_s")?;
        finite_non_negative(fs.hold_before_land_s, "failsafe.hold_before_land_s")?;
        finite_positive(fs.link_lost_s, "failsafe.link_lost_s")?;
        finite_positive(fs.max_pose_jump_m, "failsafe.max_pose_jump_m")?;
        finite_positive(
            fs.estop_watchdog_period_s,
            "failsafe.estop_watchdog_period_s",
        )?;
        if fs.estop_watchdog_period_s >= 1.0 {
            return Err(ConfigError::invalid(
                "failsafe.estop_watchdog_period_s",
                "the firmware's e-stop keep-alive must be fed within 1000 ms; use < 1 s",
            ));
        }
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
        if fs.tracking_stale_s >= 0.5 {
            warnings.push(Warning {
                key_path: "failsafe.tracking_stale_s".into(),
                message: "at ≥ 0.5 s a drone flies blind for longer than the firmware's setpoint watchdog".into(),
            });
        }

        // Limits.
        finite_positive(self.limits.max_speed_m_s, "limits.max_speed_m_s")?;
        finite_positive(
            self.limits.max_acceleration_m_s2,
            "limits.max_acceleration_m_s2",
        )?;

        // Sim.
        let s = &self.sim;
        finite_positive(s.physics_dt_s, "sim.physics_dt_s")?;
        if s.physics_dt_s > 0.01 {
            return Err(ConfigError::invalid(
                "sim.physics_dt_s",
                format!("{} s is too coarse (≤ 0.01 s)", s.physics_dt_s),
            ));
        }
        probability(s.link_loss_probability, "sim.link_loss_probability")?;
        finite_non_negative(s.link_latency_ms, "sim.link_latency_ms")?;

        self.validate_fault_drills()?;

        Ok(warnings)
    }
}
