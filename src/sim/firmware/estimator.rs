//! The simulated state estimator: "true state" or "external pose plus noise".
//!
//! - [`EstimatorMode::TrueState`]: the controllers read the plant's true state (what the
//!   reference simulation used to check this model does).
//! - [`EstimatorMode::ExternalPose`]: a position/velocity observer standing in for the
//!   firmware's Kalman filter with mocap input. It predicts with a noisy, biased IMU
//!   (true acceleration + a per-drone constant bias + white noise, seeded) and corrects
//!   toward every external position/pose received over CRTP with continuous-time gains
//!   (double pole at −10 s⁻¹, independent of the mocap rate). Without external poses the
//!   estimate drifts as a real one would; `kalman.resetEstimation` jumps it to the last
//!   measurement with zero velocity. Attitude and gyro are the true ones (the onboard IMU
//!   attitude is accurate; yaw drift is not modelled). The estimate starts at the origin,
//!   like the firmware's filter, until poses arrive. The observer does not estimate the
//!   accelerometer bias b: it leaves a velocity-estimate offset of about k1·b/k2 and so a
//!   hover offset of about (K_v/K_p)·k1·b/k2 (≈ 0.6 mm per 5 mm/s² of bias with the
//!   default gains); the default bias σ is 5 mm/s² (the firmware calibrates at start-up).

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::model::{Quat, Vec3};
use crate::sim::setpoint::EstimatedState;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorMode {
    #[default]
    TrueState,
    ExternalPose,
}

/// Observer and IMU noise parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorParams {
    pub mode: EstimatorMode,
    /// White accelerometer noise per 1 kHz sample, m/s².
    pub accel_noise: f64,
    /// Standard deviation of the per-drone constant accelerometer bias, m/s².
    pub accel_bias: f64,
    /// Position correction rate, 1/s.
    pub position_gain: f64,
    /// Velocity correction rate, 1/s².
    pub velocity_gain: f64,
}

impl Default for EstimatorParams {
    fn default() -> Self {
        Self {
            mode: EstimatorMode::TrueState,
            accel_noise: 0.05,
            accel_bias: 0.005,
            position_gain: 20.0,
            velocity_gain: 100.0,
        }
    }
}

/// Ground truth handed to the estimator every tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthSample {
    pub position: Vec3,
    pub velocity: Vec3,
    /// World-frame acceleration, m/s².
    pub acceleration: Vec3,
    pub orientation: Quat,
    /// Body rates, rad/s.
    pub angular_velocity: Vec3,
}

#[derive(Debug, Clone)]
pub struct Estimator {
    pub params: EstimatorParams,
    position: Vec3,
    velocity: Vec3,
    bias: Vec3,
    last_measurement: Option<(u64, Vec3)>,
    truth: Option<TruthSample>,
    rng: ChaCha8Rng,
}

impl Estimator {
    pub fn new(params: EstimatorParams, mut rng: ChaCha8Rng) -> Self {
        let bias = match Normal::new(0.0, params.accel_bias) {
            Ok(normal) if params.accel_bias > 0.0 => Vec3::new(
                normal.sample(&mut rng),
                normal.sample(&mut rng),
                normal.sample(&mut rng),
            ),
            _ => Vec3::zeros(),
        };
        Self {
            params,
            position: Vec3::zeros(),
            velocity: Vec3::zeros(),
            bias,
            last_measurement: None,
            truth: None,
            rng,
        }
    }

    /// Switch between true state and the observer.
    pub fn set_mode(&mut self, mode: EstimatorMode) {
        self.params.mode = mode;
    }

    /// One 1 kHz tick with the plant's truth.
    pub fn predict(&mut self, dt: f64, truth: TruthSample) {
        self.truth = Some(truth);
        let noise = if self.params.accel_noise > 0.0 {
            let n = self.params.accel_noise;
            Vec3::new(
                self.rng.gen_range(-1.0..1.0),
                self.rng.gen_range(-1.0..1.0),
                self.rng.gen_range(-1.0..1.0),
            ) * (n * 3f64.sqrt())
        } else {
            Vec3::zeros()
        };
        self.velocity += (truth.acceleration + self.bias + noise) * dt;
        self.position += self.velocity * dt;
    }

    /// An external position measurement (port 6 channel 0 / packed / pose).
    pub fn on_external_position(&mut self, now_ms: u64, position: Vec3) {
        if !position.iter().all(|c| c.is_finite()) {
            return;
        }
        let dt = match self.last_measurement {
            Some((t, _)) => (now_ms.saturating_sub(t) as f64 / 1000.0).clamp(0.001, 0.1),
            None => 0.01,
        };
        let error = position - self.position;
        self.position += error * (1.0 - (-self.params.position_gain * dt).exp());
        self.velocity += error * (self.params.velocity_gain * dt);
        self.last_measurement = Some((now_ms, position));
    }

    /// `kalman.resetEstimation`: jump to the last measurement, zero velocity.
    pub fn reset(&mut self) {
        self.position = self
            .last_measurement
            .map(|m| m.1)
            .unwrap_or_else(Vec3::zeros);
        self.velocity = Vec3::zeros();
    }

    /// The estimate the controllers read.
    pub fn estimate(&self) -> EstimatedState {
        let truth = self.truth.unwrap_or(TruthSample {
            position: Vec3::zeros(),
            velocity: Vec3::zeros(),
            acceleration: Vec3::zeros(),
            orientation: Quat::identity(),
            angular_velocity: Vec3::zeros(),
        });
        let (position, velocity) = match self.params.mode {
            EstimatorMode::TrueState => (truth.position, truth.velocity),
            EstimatorMode::ExternalPose => (self.position, self.velocity),
        };
        EstimatedState {
            position,
            velocity,
            orientation: truth.orientation,
            gyro_deg_s: truth.angular_velocity.map(f64::to_degrees),
        }
    }
}
