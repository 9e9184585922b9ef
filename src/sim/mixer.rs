//! Firmware power distribution for the Crazyflie X quadrotor (force/torque mode), the cap,
//! and ideal battery compensation with the THRUST_MIN dead-zone (crazyflie-firmware
//! `power_distribution_quadrotor.c` and `motors.c`, Crazyflie 2.1+ thrust model).
//!
//! Steps, as the firmware's `powerDistributionForceTorque` + `powerDistributionCap`:
//! 1. r = τx/(4a), p = τy/(4a), y = τz/(4c), t = T/4 with a = 0.707106781·arm.
//! 2. f1 = t − r − p − y, f2 = t − r + p + y, f3 = t + r + p − y, f4 = t + r − p + y.
//! 3. Negative forces are clamped to 0, then each becomes an int32 "PWM" value
//!    f/THRUST_MAX·65535, truncated toward zero (uncapped; may exceed 65535).
//! 4. Cap: if the largest value exceeds 65535, the excess is subtracted from all four
//!    (torque differences kept, thrust given up), then each is clamped at idle (0).
//! 5. Ideal compensation: PWM/65535·THRUST_MAX newtons; a motor asked for less than
//!    THRUST_MIN gets 0.
//!
//! The firmware compensates the battery between steps 3 and 4 (each value becomes the
//! PWM ratio that gives its force at the measured voltage, 0 below THRUST_MIN) and caps
//! that. The plant here takes forces, so the compensation is ideal and the cap acts on
//! the force-proportional values; steps 1–3 are the firmware's arithmetic (in f64: a value
//! within a few 1e-6 of an integer may truncate one count away from the firmware's f32).
//! The defaults are the firmware's CF2 build constants for 2.1+ propellers (arm 0.046 m,
//! THRUST_MAX 0.12 N, THRUST2TORQUE 0.0069928948992470565 m, THRUST_MIN
//! 0.012817578393224994 N).

use serde::{Deserialize, Serialize};

use crate::model::Vec3;

/// Mixer parameters as the firmware build knows them (may differ from the plant's).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MixerParams {
    pub arm_length: f64,
    pub thrust_to_torque: f64,
    /// THRUST_MAX per motor, N.
    pub thrust_max: f64,
    /// THRUST_MIN dead-zone per motor, N.
    pub thrust_min: f64,
}

impl Default for MixerParams {
    fn default() -> Self {
        Self {
            arm_length: 0.046,
            thrust_to_torque: 0.0069928948992470565,
            thrust_max: 0.12,
            thrust_min: 0.012817578393224994,
        }
    }
}

/// The motors' maximum PWM value.
pub const PWM_MAX: i64 = 65535;

/// What one mixer call produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixerOutput {
    /// PWM per motor before the cap (may exceed 65535).
    pub uncapped: [i64; 4],
    /// PWM per motor after the cap, 0..=65535.
    pub capped: [u16; 4],
    /// Whether the cap reduced the motors (firmware `isCapped`).
    pub is_capped: bool,
    /// Force each motor is commanded to, N (after compensation and dead-zone).
    pub forces: [f64; 4],
}

/// Distribute collective thrust `thrust` (N) and body torque `torque` (N·m) to M1..M4.
pub fn mix(params: &MixerParams, thrust: f64, torque: &Vec3) -> MixerOutput {
    let arm = std::f64::consts::FRAC_1_SQRT_2 * params.arm_length;
    let r = torque.x / arm / 4.0;
    let p = torque.y / arm / 4.0;
    let y = torque.z / params.thrust_to_torque / 4.0;
    let t = thrust / 4.0;
    let raw = [t - r - p - y, t - r + p + y, t + r + p - y, t + r - p + y];
    let mut uncapped = [0i64; 4];
    for (out, force) in uncapped.iter_mut().zip(raw) {
        let force = if force.is_finite() {
            force.max(0.0)
        } else {
            0.0
        };
        // Truncation toward zero, like the firmware's float → int32 cast (saturating).
        *out = (force / params.thrust_max * PWM_MAX as f64) as i64;
    }
    let highest = uncapped.iter().copied().max().unwrap_or(0);
    let excess = (highest - PWM_MAX).max(0);
    let is_capped = excess > 0;
    let mut capped = [0u16; 4];
    let mut forces = [0.0; 4];
    for i in 0..4 {
        let value = (uncapped[i] - excess).clamp(0, PWM_MAX);
        capped[i] = value as u16;
        let force = value as f64 / PWM_MAX as f64 * params.thrust_max;
        forces[i] = if force < params.thrust_min {
            0.0
        } else {
            force
        };
    }
    MixerOutput {
        uncapped,
        capped,
        is_capped,
        forces,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::quadrotor::QuadrotorParams;

    #[test]
    fn hover_pwm_matches_firmware() {
        let out = mix(&MixerParams::default(), 0.029 * 9.81, &Vec3::zeros());
        assert_eq!(out.capped, [38841; 4]);
        assert!(!out.is_capped);
    }

    #[test]
    fn round_trip_through_plant_wrench() {
        let mixer = MixerParams {
            thrust_min: 0.0,
            ..Default::default()
        };
        let torque = Vec3::new(2e-4, -3e-4, 1e-4);
        let out = mix(&mixer, 0.3, &torque);
        let (t, m) = QuadrotorParams::default().wrench(&out.forces);
        // PWM truncation costs at most 0.12/65535 N per motor.
        assert!((t - 0.3).abs() < 1e-5);
        assert!((m - torque).norm() < 1e-6, "{m:?}");
    }

    #[test]
    fn dead_zone_zeroes_small_motors() {
        let out = mix(&MixerParams::default(), 0.04, &Vec3::zeros());
        assert_eq!(out.forces, [0.0; 4]);
        assert!(out.capped.iter().all(|&pwm| pwm > 0));
    }
}
