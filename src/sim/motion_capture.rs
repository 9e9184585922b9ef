//! Simulated motion capture: frames from the world's true states at a fixed rate, with
//! seeded noise, latency, random dropouts and scheduled outages per body.
//!
//! Contract:
//! - Exposures happen at `k / rate_hz` seconds of world time (k = 0, 1, …). Call
//!   [`SimMocap::capture`] after each world step; it takes one exposure when the world's
//!   time has reached the next exposure time. If several exposures were missed (a caller
//!   polling less often than the frame rate), only one frame is produced from the current
//!   state, with the latest due exposure time, and the skipped ones are counted.
//! - Each body: position + N(0, σ_p²) per axis; orientation rotated by a random small
//!   rotation with N(0, σ_q²) per axis; missing with `dropout_probability`, or during a
//!   scheduled outage (config `outages`, or [`SimMocap::schedule_outage`]). A missing body
//!   is left out of the frame (as NatNet/VRPN do for untracked bodies).
//! - A frame is delivered `latency_ms` after its exposure: [`SimMocap::poll`] returns the
//!   frames with `exposure + latency <= now`, oldest first, `received_at` = that delivery
//!   time and `source_time_s` = the exposure time.
//! - Bodies are named after the drone specs (`cf1`, …), id = the drone's address low byte.
//! - Positions and orientation components are float32 values (widened to `f64`), as NatNet
//!   and QTM deliver them.

use std::collections::VecDeque;
use std::time::Duration;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use serde::{Deserialize, Serialize};

use crate::model::{BodySample, MocapFrame, Quat, Vec3};
use crate::sim::world::World;

/// `v` rounded to the nearest float32, as a mocap system's wire carries it.
fn float32(v: f64) -> f64 {
    f64::from(v as f32)
}

/// Simulated mocap: rate, noise, latency and dropouts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimMocapConfig {
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Standard deviation of position noise, m.
    pub position_noise_m: f64,
    /// Standard deviation of orientation noise, rad.
    pub orientation_noise_rad: f64,
    /// Delay between exposure and delivery, ms.
    pub latency_ms: f64,
    /// Probability that one body is missing from one frame.
    pub dropout_probability: f64,
    /// Scheduled long outages of single bodies (e.g. a marker occluded for seconds).
    pub outages: Vec<SimMocapOutage>,
}

/// One body missing from every simulated frame from `from_s` until `until_s` (or forever).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimMocapOutage {
    /// Rigid-body name, e.g. `cf1`.
    pub body: String,
    /// Start, seconds since the start of the run.
    pub from_s: f64,
    /// End, seconds since the start of the run; absent = never comes back.
    #[serde(default)]
    pub until_s: Option<f64>,
}

impl Default for SimMocapConfig {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            position_noise_m: 0.0005,
            orientation_noise_rad: 0.002,
            latency_ms: 5.0,
            dropout_probability: 0.0,
            outages: Vec::new(),
        }
    }
}

/// Invalid simulated-mocap settings.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SimMocapError {
    #[error("mocap.rate_hz must be a positive finite number of Hz, got {0}")]
    BadRate(f64),
    #[error("mocap.{field} must be finite and >= 0, got {value}")]
    BadValue { field: &'static str, value: f64 },
    #[error("mocap.dropout_probability must be within 0..=1, got {0}")]
    BadProbability(f64),
}

/// The simulated mocap system.
#[derive(Debug, Clone)]
pub struct SimMocap {
    config: SimMocapConfig,
    rng: ChaCha8Rng,
    next_exposure: u64,
    frame_number: u64,
    pending: VecDeque<MocapFrame>,
    skipped_exposures: u64,
}

impl SimMocap {
    pub fn new(config: SimMocapConfig, seed: u64) -> Result<Self, SimMocapError> {
        if !(config.rate_hz.is_finite() && config.rate_hz > 0.0) {
            return Err(SimMocapError::BadRate(config.rate_hz));
        }
        for (field, value) in [
            ("position_noise_m", config.position_noise_m),
            ("orientation_noise_rad", config.orientation_noise_rad),
            ("latency_ms", config.latency_ms),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(SimMocapError::BadValue { field, value });
            }
        }
        if !(0.0..=1.0).contains(&config.dropout_probability) {
            return Err(SimMocapError::BadProbability(config.dropout_probability));
        }
        Ok(Self {
            config,
            rng: ChaCha8Rng::seed_from_u64(seed),
            next_exposure: 0,
            frame_number: 0,
            pending: VecDeque::new(),
            skipped_exposures: 0,
        })
    }

    pub fn config(&self) -> &SimMocapConfig {
        &self.config
    }

    /// Exposures skipped because `capture` was called less often than the frame rate.
    pub fn skipped_exposures(&self) -> u64 {
        self.skipped_exposures
    }

    /// Hide `body` from `from` until `until` (or forever).
    pub fn schedule_outage(&mut self, body: &str, from: Duration, until: Option<Duration>) {
        self.config.outages.push(SimMocapOutage {
            body: body.to_string(),
            from_s: from.as_secs_f64(),
            until_s: until.map(|u| u.as_secs_f64()),
        });
    }

    fn exposure_time(&self, k: u64) -> f64 {
        k as f64 / self.config.rate_hz
    }

    fn in_outage(&self, body: &str, t: f64) -> bool {
        self.config
            .outages
            .iter()
            .any(|o| o.body == body && t >= o.from_s && o.until_s.is_none_or(|u| t < u))
    }

    /// Take an exposure if one is due at the world's current time.
    pub fn capture(&mut self, world: &World) {
        let now = world.time().as_secs_f64() + 1e-9;
        if self.exposure_time(self.next_exposure) > now {
            return;
        }
        // The latest due exposure index.
        let latest = crate::model::saturating_count((now * self.config.rate_hz).floor());
        let latest = latest.max(self.next_exposure);
        self.skipped_exposures += latest - self.next_exposure;
        let t = self.exposure_time(latest);
        self.next_exposure = latest + 1;

        let position_noise = Normal::new(0.0, self.config.position_noise_m).ok();
        let angle_noise = Normal::new(0.0, self.config.orientation_noise_rad).ok();
        let mut bodies = Vec::with_capacity(world.len());
        for drone in world.drones() {
            let name = &drone.spec.name;
            let dropped = self.config.dropout_probability > 0.0
                && self.rng.gen_bool(self.config.dropout_probability);
            if dropped || self.in_outage(name, t) {
                continue;
            }
            let truth = drone.firmware.true_state();
            let mut sample3 = |n: &Option<Normal<f64>>| match n {
                Some(n) if n.std_dev() > 0.0 => Vec3::new(
                    n.sample(&mut self.rng),
                    n.sample(&mut self.rng),
                    n.sample(&mut self.rng),
                ),
                _ => Vec3::zeros(),
            };
            let position = (truth.position + sample3(&position_noise)).map(float32);
            let rotation = Quat::from_scaled_axis(sample3(&angle_noise));
            let orientation = (rotation * truth.orientation)
                .into_inner()
                .coords
                .map(float32);
            bodies.push(BodySample {
                name: name.clone(),
                id: Some(i32::from(drone.spec.address.drone_id())),
                position,
                orientation: Some(Quat::new_unchecked(nalgebra::Quaternion::from(orientation))),
                tracked: true,
            });
        }
        let latency = crate::model::saturating_millis(self.config.latency_ms);
        self.pending.push_back(MocapFrame {
            frame_number: self.frame_number,
            source_time_s: Some(t),
            received_at: crate::model::saturating_secs(t).saturating_add(latency),
            bodies,
        });
        self.frame_number += 1;
    }

    /// Frames delivered by `now`, oldest first.
    pub fn poll(&mut self, now: Duration) -> Vec<MocapFrame> {
        let mut out = Vec::new();
        while self.pending.front().is_some_and(|f| f.received_at <= now) {
            if let Some(f) = self.pending.pop_front() {
                out.push(f);
            }
        }
        out
    }
}
