//! Per-drone tracking from mocap frames: a constant-velocity Kalman filter per drone, its
//! position uncertainty, staleness and sample rejection.
//!
//! Contract:
//! - [`Tracker::ingest`] takes one [`MocapFrame`] (already in flockd's world frame) and
//!   updates the track of every configured drone whose rigid-body name appears in it. Bodies
//!   with unknown names are ignored (counted in [`TrackerCounters::unknown_bodies`]).
//! - A sample is **rejected and counted, never used** when it is not finite (NaN/∞ in the
//!   position or orientation), when the mocap system flags it untracked, when it lies outside
//!   the plausibility box (the geofence grown by a margin), or when it lies farther than
//!   `max_jump_m` plus [`Tracker::JUMP_GATE_SIGMAS`] standard deviations of the innovation
//!   (prediction and measurement noise) from where the filter predicts the drone to be. A track that went stale
//!   accepts the next plausible sample as a re-acquisition (filter restarted there with zero
//!   velocity), so a drone that really moved during an outage is picked up again.
//! - The sample time is the frame's `received_at` (station time), so the tracker is a pure
//!   function of its inputs and replays bit for bit.
//! - Filter: per axis, state (position, velocity) with white-acceleration process noise of
//!   spectral density `acceleration_noise_m_s2² · 1 s` and measurement noise
//!   `position_noise_m²`; the three axes share one 2×2 covariance (isotropic noise, one
//!   measurement time). [`Tracker::state`] is the filtered state at the last accepted sample,
//!   [`Tracker::estimate`] the state predicted to `now` with its position standard deviation
//!   (which grows while no sample arrives). [`Track::pose`] stays the last *measured* pose.
//! - A track is *stale* at `now` when its last accepted sample is older than `stale_after`
//!   (or when it never had one). Staleness is what the safety layer acts on.

use std::collections::HashMap;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::model::MocapFrame;
use crate::model::{DroneIndex, KinematicState, Pose, Quat, Vec3};

/// Tracker parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerConfig {
    /// A track with no accepted sample for longer than this is stale.
    pub stale_after: Duration,
    /// Largest distance between the predicted and the measured position in one sample, m.
    pub max_jump_m: f64,
    /// Samples outside this box are absurd and rejected (world frame, m).
    pub plausible_min: Vec3,
    pub plausible_max: Vec3,
    /// Standard deviation of one mocap position sample per axis, m.
    pub position_noise_m: f64,
    /// Process noise of the constant-velocity model: white acceleration with this standard
    /// deviation over one second, m/s² (how hard the drones may manoeuvre).
    pub acceleration_noise_m_s2: f64,
}

impl TrackerConfig {
    /// Initial velocity standard deviation of a new or re-acquired track, m/s.
    pub const INITIAL_VELOCITY_STD_M_S: f64 = 1.0;

    /// Standard deviation per axis of the filtered position once the filter settled, for
    /// samples every `1 / rate_hz` seconds, m (just after a sample).
    pub fn steady_position_std_m(&self, rate_hz: f64) -> f64 {
        let dt = 1.0 / rate_hz.max(1e-3);
        let q = self.acceleration_noise_m_s2 * self.acceleration_noise_m_s2;
        let r = (self.position_noise_m * self.position_noise_m).max(1e-12);
        let v0 = Self::INITIAL_VELOCITY_STD_M_S;
        let mut p = AxisCovariance {
            pp: r,
            pv: 0.0,
            vv: v0 * v0,
        };
        for _ in 0..10_000 {
            let m = p.predicted(dt, q);
            let s = m.pp + r;
            let (kp, kv) = (m.pp / s, m.pv / s);
            let next = AxisCovariance {
                pp: (1.0 - kp) * m.pp,
                pv: (1.0 - kp) * m.pv,
                vv: m.vv - kv * m.pv,
            };
            let settled = (next.pp - p.pp).abs() <= 1e-12 * next.pp;
            p = next;
            if settled {
                break;
            }
        }
        p.pp.max(0.0).sqrt()
    }
}

/// Why a sample was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RejectReason {
    NotFinite,
    Untracked,
    OutsidePlausibleBox,
    Jump,
}

/// One rejected sample (for the recording).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rejection {
    pub drone: DroneIndex,
    pub frame_number: u64,
    pub reason: RejectReason,
}

/// Counters of one track.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrackerCounters {
    pub accepted: u64,
    pub rejected_not_finite: u64,
    pub rejected_untracked: u64,
    pub rejected_outside: u64,
    pub rejected_jump: u64,
    pub reacquired: u64,
    /// Bodies whose name matched no drone (only counted on the tracker's total).
    pub unknown_bodies: u64,
}

impl TrackerCounters {
    pub fn rejected(&self) -> u64 {
        self.rejected_not_finite
            + self.rejected_untracked
            + self.rejected_outside
            + self.rejected_jump
    }
}

/// Covariance of one axis of the constant-velocity filter (shared by the three axes).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct AxisCovariance {
    pp: f64,
    pv: f64,
    vv: f64,
}

impl AxisCovariance {
    /// The covariance `dt` seconds later under white acceleration of density `q`.
    fn predicted(&self, dt: f64, q: f64) -> Self {
        Self {
            pp: self.pp + 2.0 * dt * self.pv + dt * dt * self.vv + q * dt * dt * dt / 3.0,
            pv: self.pv + dt * self.vv + q * dt * dt / 2.0,
            vv: self.vv + q * dt,
        }
    }
}

/// The state of one track.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Track {
    /// The last accepted (measured) pose.
    pose: Option<Pose>,
    /// Filtered position and velocity at `last_sample`.
    position: Vec3,
    velocity: Vec3,
    covariance: AxisCovariance,
    last_sample: Option<Duration>,
    counters: TrackerCounters,
}

impl Track {
    /// The last accepted mocap pose, as measured.
    pub fn pose(&self) -> Option<&Pose> {
        self.pose.as_ref()
    }
    /// Filtered velocity at the last accepted sample.
    pub fn velocity(&self) -> Vec3 {
        self.velocity
    }
    pub fn last_sample(&self) -> Option<Duration> {
        self.last_sample
    }
    pub fn counters(&self) -> &TrackerCounters {
        &self.counters
    }
}

/// A track's filtered state predicted to one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackEstimate {
    pub position: Vec3,
    pub velocity: Vec3,
    /// Standard deviation of the position estimate per axis, m.
    pub position_std_m: f64,
    /// Standard deviation of the velocity estimate per axis, m/s.
    pub velocity_std_m_s: f64,
}

/// A serializable view of one track at one instant (for the recording and `status`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackSnapshot {
    pub drone: DroneIndex,
    /// Filtered position at the last accepted sample.
    pub position: Option<Vec3>,
    /// Filtered velocity at the last accepted sample.
    pub velocity: Vec3,
    /// The last accepted sample as measured.
    #[serde(default)]
    pub measured: Option<Vec3>,
    /// Position standard deviation per axis predicted to the snapshot's instant, m.
    #[serde(default)]
    pub position_std_m: Option<f64>,
    /// Seconds since the last accepted sample; `None` when there never was one.
    pub age_s: Option<f64>,
    pub stale: bool,
    pub counters: TrackerCounters,
}

/// Tracks of every configured drone.
#[derive(Debug, Clone)]
pub struct Tracker {
    config: TrackerConfig,
    by_body_name: HashMap<String, DroneIndex>,
    tracks: Vec<Track>,
    unknown_bodies: u64,
}

impl Tracker {
    /// `body_names[i]` is the mocap rigid-body name of drone `i`.
    pub fn new(config: TrackerConfig, body_names: &[String]) -> Self {
        let by_body_name = body_names
            .iter()
            .enumerate()
            .map(|(i, n)| (n.clone(), DroneIndex(i)))
            .collect();
        Self {
            config,
            by_body_name,
            tracks: vec![Track::default(); body_names.len()],
            unknown_bodies: 0,
        }
    }

    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    pub fn len(&self) -> usize {
        self.tracks.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tracks.is_empty()
    }

    pub fn track(&self, drone: DroneIndex) -> Option<&Track> {
        self.tracks.get(drone.0)
    }

    /// Bodies seen in frames whose names matched no drone.
    pub fn unknown_bodies(&self) -> u64 {
        self.unknown_bodies
    }

    /// The jump gate is `max_jump_m` plus this many standard deviations of the innovation
    /// (the 3D distance of pure noise exceeds 4σ in about one sample in a thousand).
    pub const JUMP_GATE_SIGMAS: f64 = 4.0;

    fn process_density(&self) -> f64 {
        let a = self.config.acceleration_noise_m_s2;
        a * a
    }

    fn measurement_variance(&self) -> f64 {
        let r = self.config.position_noise_m;
        (r * r).max(1e-12)
    }

    /// Update the tracks from one frame; returns the rejected samples.
    pub fn ingest(&mut self, frame: &MocapFrame) -> Vec<Rejection> {
        let mut rejections = Vec::new();
        let t = frame.received_at;
        let q = self.process_density();
        let r = self.measurement_variance();
        for body in &frame.bodies {
            let Some(&drone) = self.by_body_name.get(&body.name) else {
                self.unknown_bodies += 1;
                continue;
            };
            let verdict = self.check(
                drone,
                t,
                &body.position,
                body.orientation.as_ref(),
                body.tracked,
            );
            let Some(track) = self.tracks.get_mut(drone.0) else {
                continue;
            };
            match verdict {
                Err(reason) => {
                    match reason {
                        RejectReason::NotFinite => track.counters.rejected_not_finite += 1,
                        RejectReason::Untracked => track.counters.rejected_untracked += 1,
                        RejectReason::OutsidePlausibleBox => track.counters.rejected_outside += 1,
                        RejectReason::Jump => track.counters.rejected_jump += 1,
                    }
                    rejections.push(Rejection {
                        drone,
                        frame_number: frame.frame_number,
                        reason,
                    });
                }
                Ok(reacquire) => {
                    let orientation = body
                        .orientation
                        .or_else(|| track.pose.map(|p| p.orientation))
                        .unwrap_or_else(Quat::identity);
                    match (reacquire, track.last_sample) {
                        (false, Some(t0)) => {
                            let dt = t.saturating_sub(t0).as_secs_f64();
                            let p = track.covariance.predicted(dt, q);
                            let predicted = track.position + track.velocity * dt;
                            let innovation = body.position - predicted;
                            let s = p.pp + r;
                            let (kp, kv) = (p.pp / s, p.pv / s);
                            track.position = predicted + kp * innovation;
                            track.velocity += kv * innovation;
                            track.covariance = AxisCovariance {
                                pp: (1.0 - kp) * p.pp,
                                pv: (1.0 - kp) * p.pv,
                                vv: p.vv - kv * p.pv,
                            };
                        }
                        _ => {
                            if track.pose.is_some() {
                                track.counters.reacquired += 1;
                            }
                            let v0 = TrackerConfig::INITIAL_VELOCITY_STD_M_S;
                            track.position = body.position;
                            track.velocity = Vec3::zeros();
                            track.covariance = AxisCovariance {
                                pp: r,
                                pv: 0.0,
                                vv: v0 * v0,
                            };
                        }
                    }
                    track.pose = Some(Pose {
                        position: body.position,
                        orientation,
                    });
                    track.last_sample = Some(t.max(track.last_sample.unwrap_or(t)));
                    track.counters.accepted += 1;
                }
            }
        }
        rejections
    }

    /// `Ok(reacquire)` when the sample is usable, `Err(reason)` when it is rejected.
    fn check(
        &self,
        drone: DroneIndex,
        t: Duration,
        position: &Vec3,
        orientation: Option<&Quat>,
        tracked: bool,
    ) -> Result<bool, RejectReason> {
        let finite_q = orientation.is_none_or(|q| q.coords.iter().all(|c| c.is_finite()));
        if !position.iter().all(|c| c.is_finite()) || !finite_q {
            return Err(RejectReason::NotFinite);
        }
        if !tracked {
            return Err(RejectReason::Untracked);
        }
        let (lo, hi) = (&self.config.plausible_min, &self.config.plausible_max);
        if (0..3).any(|i| position[i] < lo[i] || position[i] > hi[i]) {
            return Err(RejectReason::OutsidePlausibleBox);
        }
        let Some(track) = self.tracks.get(drone.0) else {
            return Err(RejectReason::Untracked);
        };
        match track.last_sample {
            Some(t0) if !self.is_stale_track(track, t) => {
                let dt = t.saturating_sub(t0).as_secs_f64();
                let predicted = track.position + track.velocity * dt;
                let innovation_std = (track.covariance.predicted(dt, self.process_density()).pp
                    + self.measurement_variance())
                .sqrt();
                let gate = self.config.max_jump_m + Self::JUMP_GATE_SIGMAS * innovation_std;
                if (position - predicted).norm() > gate {
                    Err(RejectReason::Jump)
                } else {
                    Ok(false)
                }
            }
            _ => Ok(true),
        }
    }

    fn is_stale_track(&self, track: &Track, now: Duration) -> bool {
        match track.last_sample {
            None => true,
            Some(t0) => now.saturating_sub(t0) > self.config.stale_after,
        }
    }

    /// True when drone `drone` has no accepted sample newer than `stale_after`.
    pub fn is_stale(&self, drone: DroneIndex, now: Duration) -> bool {
        self.tracks
            .get(drone.0)
            .is_none_or(|t| self.is_stale_track(t, now))
    }

    /// Filtered position and velocity at the last accepted sample, if the drone was ever
    /// tracked (stale or not).
    pub fn state(&self, drone: DroneIndex) -> Option<KinematicState> {
        let track = self.tracks.get(drone.0)?;
        track.last_sample.map(|_| KinematicState {
            position: track.position,
            velocity: track.velocity,
        })
    }

    /// The filtered state predicted to `now` (constant velocity since the last sample) with
    /// its uncertainty, if the drone was ever tracked (stale or not).
    pub fn estimate(&self, drone: DroneIndex, now: Duration) -> Option<TrackEstimate> {
        let track = self.tracks.get(drone.0)?;
        let t0 = track.last_sample?;
        let dt = now.saturating_sub(t0).as_secs_f64();
        let p = track.covariance.predicted(dt, self.process_density());
        Some(TrackEstimate {
            position: track.position + track.velocity * dt,
            velocity: track.velocity,
            position_std_m: p.pp.max(0.0).sqrt(),
            velocity_std_m_s: p.vv.max(0.0).sqrt(),
        })
    }

    /// A serializable view of every track.
    pub fn snapshot(&self, now: Duration) -> Vec<TrackSnapshot> {
        self.tracks
            .iter()
            .enumerate()
            .map(|(i, t)| TrackSnapshot {
                drone: DroneIndex(i),
                position: t.last_sample.map(|_| t.position),
                velocity: t.velocity,
                measured: t.pose.map(|p| p.position),
                position_std_m: self.estimate(DroneIndex(i), now).map(|e| e.position_std_m),
                age_s: t.last_sample.map(|t0| now.saturating_sub(t0).as_secs_f64()),
                stale: self.is_stale_track(t, now),
                counters: t.counters.clone(),
            })
            .collect()
    }

    /// Counters summed over every track (plus the unknown bodies).
    pub fn total_counters(&self) -> TrackerCounters {
        let mut total = TrackerCounters {
            unknown_bodies: self.unknown_bodies,
            ..Default::default()
        };
        for t in &self.tracks {
            total.accepted += t.counters.accepted;
            total.rejected_not_finite += t.counters.rejected_not_finite;
            total.rejected_untracked += t.counters.rejected_untracked;
            total.rejected_outside += t.counters.rejected_outside;
            total.rejected_jump += t.counters.rejected_jump;
            total.reacquired += t.counters.reacquired;
        }
        total
    }
}

/// The tracker configuration of unit tests: stale after 300 ms, jumps beyond 0.3 m
/// rejected, a 40 × 40 × 6 m plausible box, 1 mm noise, 5 m/s² process noise.
#[cfg(test)]
pub(crate) fn test_config() -> TrackerConfig {
    TrackerConfig {
        stale_after: Duration::from_millis(300),
        max_jump_m: 0.3,
        plausible_min: Vec3::new(-20.0, -20.0, -1.0),
        plausible_max: Vec3::new(20.0, 20.0, 5.0),
        position_noise_m: 0.001,
        acceleration_noise_m_s2: 5.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::BodySample;

    fn config() -> TrackerConfig {
        test_config()
    }

    fn frame(n: u64, ms: u64, bodies: &[(&str, Vec3)]) -> MocapFrame {
        MocapFrame {
            frame_number: n,
            source_time_s: None,
            received_at: Duration::from_millis(ms),
            bodies: bodies
                .iter()
                .map(|(name, p)| BodySample {
                    name: name.to_string(),
                    id: None,
                    position: *p,
                    orientation: Some(Quat::identity()),
                    tracked: true,
                })
                .collect(),
        }
    }

    fn tracker() -> Tracker {
        Tracker::new(config(), &["cf1".to_string(), "cf2".to_string()])
    }

    /// One second of cf1 flying along x at 0.5 m/s, 100 Hz frames, noise-free.
    fn ramp(tr: &mut Tracker) {
        for k in 0..100u64 {
            let x = 0.5 * k as f64 * 0.01;
            tr.ingest(&frame(k, k * 10, &[("cf1", Vec3::new(x, 0.0, 1.0))]));
        }
    }

    #[test]
    fn velocity_converges_to_constant_motion() {
        let mut tr = tracker();
        ramp(&mut tr);
        let s = tr.state(DroneIndex(0)).unwrap();
        assert!((s.velocity.x - 0.5).abs() < 1e-3, "{}", s.velocity);
        assert!((s.position.x - 0.495).abs() < 1e-6, "{}", s.position);
        assert!(s.velocity.y.abs() < 1e-9);
        assert!(tr.state(DroneIndex(1)).is_none());
        assert!(tr.is_stale(DroneIndex(1), Duration::from_secs(1)));
    }

    #[test]
    fn nan_and_jumps_are_rejected_and_counted() {
        let mut tr = tracker();
        tr.ingest(&frame(0, 0, &[("cf1", Vec3::new(0.0, 0.0, 1.0))]));
        let r = tr.ingest(&frame(1, 10, &[("cf1", Vec3::new(f64::NAN, 0.0, 1.0))]));
        assert_eq!(r[0].reason, RejectReason::NotFinite);
        let r = tr.ingest(&frame(2, 20, &[("cf1", Vec3::new(3.0, 0.0, 1.0))]));
        assert_eq!(r[0].reason, RejectReason::Jump);
        let r = tr.ingest(&frame(3, 30, &[("cf1", Vec3::new(100.0, 0.0, 1.0))]));
        assert_eq!(r[0].reason, RejectReason::OutsidePlausibleBox);
        let r = tr.ingest(&frame(4, 40, &[("zz", Vec3::new(0.0, 0.0, 1.0))]));
        assert!(r.is_empty());
        let c = tr.track(DroneIndex(0)).unwrap().counters().clone();
        assert_eq!(
            (
                c.accepted,
                c.rejected_not_finite,
                c.rejected_jump,
                c.rejected_outside
            ),
            (1, 1, 1, 1)
        );
        assert_eq!(tr.unknown_bodies(), 1);
        // The track still holds the last good pose.
        assert_eq!(
            tr.state(DroneIndex(0)).unwrap().position,
            Vec3::new(0.0, 0.0, 1.0)
        );
    }

    #[test]
    fn stale_track_reacquires_after_an_outage() {
        let mut tr = tracker();
        tr.ingest(&frame(0, 0, &[("cf1", Vec3::new(0.0, 0.0, 1.0))]));
        assert!(!tr.is_stale(DroneIndex(0), Duration::from_millis(300)));
        assert!(tr.is_stale(DroneIndex(0), Duration::from_millis(301)));
        // One second later the drone is 1 m away: a jump if fresh, a re-acquisition if stale.
        let r = tr.ingest(&frame(1, 1000, &[("cf1", Vec3::new(1.0, 0.0, 1.0))]));
        assert!(r.is_empty());
        let t = tr.track(DroneIndex(0)).unwrap();
        assert_eq!(t.counters().reacquired, 1);
        assert_eq!(t.velocity(), Vec3::zeros());
        assert!(!tr.is_stale(DroneIndex(0), Duration::from_millis(1000)));
    }

    #[test]
    fn untracked_flag_is_rejected() {
        let mut tr = tracker();
        let mut f = frame(0, 0, &[("cf2", Vec3::new(0.0, 0.0, 1.0))]);
        f.bodies[0].tracked = false;
        let r = tr.ingest(&f);
        assert_eq!(r[0].reason, RejectReason::Untracked);
        assert!(tr.state(DroneIndex(1)).is_none());
    }

    #[test]
    fn filter_reduces_mocap_noise_and_reports_its_uncertainty() {
        let sigma = 0.05;
        let mut tr = Tracker::new(
            TrackerConfig {
                position_noise_m: sigma,
                acceleration_noise_m_s2: 2.0,
                max_jump_m: 1.0,
                ..config()
            },
            &["cf1".to_string()],
        );
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let noise = Normal::new(0.0, sigma).unwrap();
        let (mut raw_sq, mut filtered_sq, mut v_sq, mut n) = (0.0, 0.0, 0.0, 0.0);
        let velocity = Vec3::new(0.3, -0.2, 0.0);
        for k in 0..2000u64 {
            let truth = Vec3::new(0.0, 0.0, 1.0) + velocity * (k as f64 * 0.01);
            let e = Vec3::new(
                noise.sample(&mut rng),
                noise.sample(&mut rng),
                noise.sample(&mut rng),
            );
            tr.ingest(&frame(k, k * 10, &[("cf1", truth + e)]));
            if k >= 200 {
                let s = tr.state(DroneIndex(0)).unwrap();
                raw_sq += e.norm_squared() / 3.0;
                filtered_sq += (s.position - truth).norm_squared() / 3.0;
                v_sq += (s.velocity - velocity).norm_squared() / 3.0;
                n += 1.0;
            }
        }
        let raw = (raw_sq / n).sqrt();
        let filtered = (filtered_sq / n).sqrt();
        let velocity_rms = (v_sq / n).sqrt();
        assert!((raw - sigma).abs() < 0.005, "raw {raw}");
        assert!(filtered < 0.5 * raw, "filtered {filtered} vs raw {raw}");
        // Finite differences of the raw samples would be off by σ·√2 / 10 ms ≈ 7 m/s.
        assert!(velocity_rms < 0.3, "velocity error {velocity_rms}");
        // The settled filter's standard deviation is what the estimate reports.
        let cfg = tr.config().clone();
        let steady = cfg.steady_position_std_m(100.0);
        let reported = tr
            .estimate(DroneIndex(0), Duration::from_millis(19_990))
            .unwrap();
        assert!((steady - reported.position_std_m).abs() < 1e-9 * steady.max(1.0));
        // The reported standard deviation matches the error actually made (within 30 %).
        let est = tr
            .estimate(DroneIndex(0), Duration::from_millis(19_990))
            .unwrap();
        assert!(
            (est.position_std_m - filtered).abs() < 0.3 * filtered,
            "reported {} vs measured {filtered}",
            est.position_std_m
        );
    }

    #[test]
    fn estimate_extrapolates_and_its_uncertainty_grows_without_samples() {
        let mut tr = tracker();
        ramp(&mut tr);
        let at_sample = tr
            .estimate(DroneIndex(0), Duration::from_millis(990))
            .unwrap();
        let later = tr
            .estimate(DroneIndex(0), Duration::from_millis(1190))
            .unwrap();
        assert!((later.position.x - at_sample.position.x - 0.1).abs() < 1e-3);
        assert!(later.position_std_m > 2.0 * at_sample.position_std_m);
        assert!(tr.estimate(DroneIndex(1), Duration::ZERO).is_none());
        // The snapshot carries the measured sample next to the filtered one.
        let snap = tr.snapshot(Duration::from_millis(990));
        assert_eq!(snap[0].measured, Some(Vec3::new(0.495, 0.0, 1.0)));
        assert!(snap[0].position_std_m.unwrap() > 0.0);
        assert_eq!(snap[1].position_std_m, None);
    }
}
