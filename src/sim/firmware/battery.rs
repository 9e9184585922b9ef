//! A simple battery model for the `pm.*` log variables.
//!
//! Not a cell model: electrical power is taken as 8 W at hover thrust scaled with
//! (thrust / hover)^1.5, drawn from 3 300 J (a 250 mAh, 3.7 V pack). Open-circuit voltage
//! falls linearly from 4.15 V (full) to 3.15 V (empty); the loaded voltage sags a further
//! 0.25 V at full thrust. `pm.state` is 0 (on battery) or 3 (low power, below 3.2 V).
//! A drone can start partly discharged ([`Battery::with_rest_voltage`], the config's
//! `drones[].sim_battery_v`), e.g. to make a pre-flight battery check fail.

/// Battery state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Battery {
    capacity_j: f64,
    used_j: f64,
    load_fraction: f64,
}

impl Default for Battery {
    fn default() -> Self {
        Self {
            capacity_j: 3300.0,
            used_j: 0.0,
            load_fraction: 0.0,
        }
    }
}

/// Open-circuit voltage of a full and of an empty pack, V.
pub const FULL_V: f64 = 4.15;
pub const EMPTY_V: f64 = 3.15;

impl Battery {
    /// A pack whose voltage at rest is `volts` (clamped to [`EMPTY_V`, `FULL_V`]).
    pub fn with_rest_voltage(volts: f64) -> Self {
        let full = Self::default();
        let charge = ((volts - EMPTY_V) / (FULL_V - EMPTY_V)).clamp(0.0, 1.0);
        let charge = if charge.is_finite() { charge } else { 1.0 };
        Self {
            used_j: (1.0 - charge) * full.capacity_j,
            ..full
        }
    }

    /// Draw for `dt` seconds at collective `thrust` (N), given hover and maximum thrust.
    pub fn drain(&mut self, dt: f64, thrust: f64, hover_thrust: f64, max_thrust: f64) {
        let ratio = (thrust / hover_thrust.max(1e-9)).max(0.0);
        self.used_j = (self.used_j + 8.0 * ratio.powf(1.5) * dt).min(self.capacity_j);
        self.load_fraction = (thrust / max_thrust.max(1e-9)).clamp(0.0, 1.0);
    }

    /// Remaining charge, 0..=1.
    pub fn charge(&self) -> f64 {
        1.0 - self.used_j / self.capacity_j
    }

    /// Loaded terminal voltage, V.
    pub fn voltage(&self) -> f64 {
        EMPTY_V + (FULL_V - EMPTY_V) * self.charge() - 0.25 * self.load_fraction
    }

    /// `pm.batteryLevel`, percent.
    pub fn level_percent(&self) -> u8 {
        (self.charge() * 100.0).round().clamp(0.0, 100.0) as u8
    }

    /// `pm.state`: 0 on battery, 3 low power.
    pub fn pm_state(&self) -> i8 {
        if self.voltage() < 3.2 {
            3
        } else {
            0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pack_started_at_a_rest_voltage_reads_it_and_its_level() {
        let b = Battery::with_rest_voltage(3.5);
        assert!((b.voltage() - 3.5).abs() < 1e-9);
        assert_eq!(b.level_percent(), 35);
        assert_eq!(b.pm_state(), 0);
        assert!((Battery::with_rest_voltage(9.0).voltage() - FULL_V).abs() < 1e-9);
        assert_eq!(Battery::with_rest_voltage(3.0).pm_state(), 3);
        assert_eq!(Battery::default(), Battery::with_rest_voltage(FULL_V));
    }
}
