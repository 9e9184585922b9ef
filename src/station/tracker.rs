//! Per-drone tracking from mocap frames: pose, velocity estimate, staleness, rejection.
//!
//! Contract:
//! - [`Tracker::ingest`] takes one [`MocapFrame`] (already in flockd's world frame) and
//!   updates the track of every configured drone whose rigid-body name appears in it. Bodies
//!   with unknown names are ignored (counted in [`TrackerCounters::unknown_bodies`]).
//! - A sample is **rejected and counted, never used** when it is not finite (NaN/∞ in the
//!   position or orientation), when the mocap system flags it untracked, when it lies outside
//!   the plausibility box (the geofence grown by a margin), or when it jumped farther than
//!   `max_jump_m` from where the track predicts the drone to be. A track that went stale
//!   accepts the next plausible sample as a re-acquisition (velocity reset to zero), so a
//!   drone that really moved during an outage is picked up again.
//! - The sample time is the frame's `received_at` (station time), so the tracker is a pure
//!   function of its inputs and replays bit for bit. The velocity is a finite difference
//!   between accepted samples, low-pass filtered with time constant `velocity_tau_s`.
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
    /// Time constant of the velocity low-pass filter, s.
    pub velocity_tau_s: f64,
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

/// The state of one track.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Track {
    pose: Option<Pose>,
    velocity: Vec3,
    last_sample: Option<Duration>,
    counters: TrackerCounters,
}

impl Track {
    pub fn pose(&self) -> Option<&Pose> {
        self.pose.as_ref()
    }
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

/// A serializable view of one track at one instant (for the recording and `status`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackSnapshot {
    pub drone: DroneIndex,
    pub position: Option<Vec3>,
    pub velocity: Vec3,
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

    /// Update the tracks from one frame; returns the rejected samples.
    pub fn ingest(&mut self, frame: &MocapFrame) -> Vec<Rejection> {
        let mut rejections = Vec::new();
        let t = frame.received_at;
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
                    let new_pose = Pose {
                        position: body.position,
                        orientation,
                    };
                    match (reacquire, track.pose, track.last_sample) {
                        (false, Some(old), Some(t0)) if t > t0 => {
                            let dt = (t - t0).as_secs_f64();
                            let raw = (body.position - old.position) / dt;
                            let alpha = 1.0 - (-dt / self.config.velocity_tau_s.max(1e-6)).exp();
                            track.velocity += alpha * (raw - track.velocity);
                        }
                        (false, Some(_), Some(_)) => {}
                        _ => {
                            track.velocity = Vec3::zeros();
                            if track.pose.is_some() {
                                track.counters.reacquired += 1;
                            }
                        }
                    }
                    track.pose = Some(new_pose);
                    track.last_sample = Some(t);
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
        match (track.pose, track.last_sample) {
            (Some(old), Some(t0)) if !self.is_stale_track(track, t) => {
                let dt = t.saturating_sub(t0).as_secs_f64();
                let predicted = old.position + track.velocity * dt;
                if (position - predicted).norm() > self.config.max_jump_m {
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

    /// Position and velocity of a drone, if it was ever tracked (stale or not).
    pub fn state(&self, drone: DroneIndex) -> Option<KinematicState> {
        let track = self.tracks.get(drone.0)?;
        track.pose.map(|p| KinematicState {
            position: p.position,
            velocity: track.velocity,
        })
    }

    /// A serializable view of every track.
    pub fn snapshot(&self, now: Duration) -> Vec<TrackSnapshot> {
        self.tracks
            .iter()
            .enumerate()
            .map(|(i, t)| TrackSnapshot {
                drone: DroneIndex(i),
                position: t.pose.map(|p| p.position),
                velocity: t.velocity,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::BodySample;

    fn config() -> TrackerConfig {
        TrackerConfig {
            stale_after: Duration::from_millis(300),
            max_jump_m: 0.3,
            plausible_min: Vec3::new(-20.0, -20.0, -1.0),
            plausible_max: Vec3::new(20.0, 20.0, 5.0),
            velocity_tau_s: 0.02,
        }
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

    #[test]
    fn velocity_converges_to_constant_motion() {
        let mut tr = tracker();
        for k in 0..100u64 {
            let x = 0.5 * k as f64 * 0.01;
            tr.ingest(&frame(k, k * 10, &[("cf1", Vec3::new(x, 0.0, 1.0))]));
        }
        let s = tr.state(DroneIndex(0)).unwrap();
        assert!((s.velocity.x - 0.5).abs() < 1e-3, "{}", s.velocity);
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
}
