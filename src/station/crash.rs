//! Crash and tumble detection from mocap (pure).
//!
//! Contract:
//! - [`CrashDetector::check`] looks at every drone that is in the air under the station's
//!   control and has a fresh track (`TakingOff`, `Flocking`, `Holding`, `Landing`), and
//!   reports a [`Crash`] for each one that, **continuously for `confirm`**:
//!   - is tilted past `max_tilt_rad` (angle between the measured body z axis and the world
//!     vertical) → [`Failsafe::Tumble`];
//!   - falls: its filtered vertical velocity is below `−max_fall_speed_m_s` by
//!     [`FALL_SIGMAS`] standard deviations of that velocity while it is not landing
//!     (`Landing` is excluded) → [`Failsafe::Falling`];
//!   - is closer than `contact_distance_m` (3D, filtered estimates) to another tracked drone
//!     → [`Failsafe::Contact`] (each drone of the pair that is checked is reported).
//! - A condition that stops holding resets its timer; a drone is reported once per
//!   condition onset (the caller stops it, after which it is no longer checked).
//! - Time is the caller's `now`; the detector keeps only the onset times, so it replays bit
//!   for bit.
//!
//! What the station does with a crash (its own e-stop packet, obstacle for the others, a
//! failsafe event) is in `station::core`.

use std::time::Duration;

use crate::model::{DroneIndex, Vec3};
use crate::station::config::StationConfig;
use crate::station::flight::DronePhase;
use crate::station::safety::Failsafe;
use crate::station::tracker::Tracker;

/// Crash thresholds (the `[failsafe]` keys `max_tilt_deg`, `max_fall_speed_m_s`,
/// `contact_distance_m`, `crash_confirm_s`).
#[derive(Debug, Clone, PartialEq)]
pub struct CrashLimits {
    pub enabled: bool,
    pub max_tilt_rad: f64,
    pub max_fall_speed_m_s: f64,
    pub contact_distance_m: f64,
    pub confirm: Duration,
}

impl CrashLimits {
    pub fn from_config(config: &StationConfig) -> Self {
        let f = &config.failsafe;
        Self {
            enabled: f.crash_detection,
            max_tilt_rad: f.max_tilt_deg.to_radians(),
            max_fall_speed_m_s: f.max_fall_speed_m_s,
            contact_distance_m: f.contact_distance_m,
            confirm: crate::station::saturating_secs(f.crash_confirm_s),
        }
    }
}

/// A drone counts as falling only when its vertical velocity is below the limit by this
/// many standard deviations of the filtered velocity (noisy mocap must not stop drones).
pub const FALL_SIGMAS: f64 = 2.0;

/// One detected crash.
#[derive(Debug, Clone, PartialEq)]
pub struct Crash {
    pub drone: DroneIndex,
    pub failsafe: Failsafe,
    /// What was measured, for the failsafe event.
    pub detail: String,
}

/// One condition of one drone: since when it holds, and whether that onset was reported.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Onset {
    since: Option<Duration>,
    reported: bool,
}

impl Onset {
    /// Feed whether the condition holds at `now`; true once per onset, when it has held
    /// for `confirm`.
    fn due(&mut self, holds: bool, now: Duration, confirm: Duration) -> bool {
        if !holds {
            *self = Self::default();
            return false;
        }
        let since = *self.since.get_or_insert(now);
        if !self.reported && now >= since + confirm {
            self.reported = true;
            return true;
        }
        false
    }
}

/// The three conditions of one drone.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Onsets {
    tilt: Onset,
    fall: Onset,
    contact: Onset,
}

/// Per-drone crash detection (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct CrashDetector {
    limits: CrashLimits,
    onsets: Vec<Onsets>,
}

/// Angle between the body z axis of `q` and the world vertical, rad.
pub fn tilt_rad(q: &crate::model::Quat) -> f64 {
    let z = q * Vec3::z();
    z.z.clamp(-1.0, 1.0).acos()
}

impl CrashDetector {
    pub fn new(limits: CrashLimits, drones: usize) -> Self {
        Self {
            limits,
            onsets: vec![Onsets::default(); drones],
        }
    }

    /// The drones that crashed by `now` (see the module docs); `phases[i]` is drone i's.
    pub fn check(&mut self, now: Duration, tracker: &Tracker, phases: &[DronePhase]) -> Vec<Crash> {
        let mut crashes = Vec::new();
        if !self.limits.enabled {
            return crashes;
        }
        let fresh: Vec<Option<Vec3>> = (0..phases.len())
            .map(|i| {
                let d = DroneIndex(i);
                (!tracker.is_stale(d, now))
                    .then(|| tracker.estimate(d, now).map(|e| e.position))
                    .flatten()
            })
            .collect();
        for (i, phase) in phases.iter().enumerate() {
            let drone = DroneIndex(i);
            let checked = matches!(
                phase,
                DronePhase::TakingOff
                    | DronePhase::Flocking
                    | DronePhase::Holding
                    | DronePhase::Landing
            );
            let (Some(onsets), Some(position), true) = (self.onsets.get_mut(i), fresh[i], checked)
            else {
                if let Some(o) = self.onsets.get_mut(i) {
                    *o = Onsets::default();
                }
                continue;
            };
            let tilt = tracker
                .track(drone)
                .and_then(|t| t.pose())
                .map_or(0.0, |p| tilt_rad(&p.orientation));
            let (vz, vz_std) = tracker
                .estimate(drone, now)
                .map_or((0.0, 0.0), |e| (e.velocity.z, e.velocity_std_m_s));
            let falling = *phase != DronePhase::Landing
                && vz + FALL_SIGMAS * vz_std < -self.limits.max_fall_speed_m_s;
            let nearest = fresh
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .filter_map(|(j, p)| p.map(|p| (j, (p - position).norm())))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let contact = nearest.filter(|(_, d)| *d < self.limits.contact_distance_m);
            let confirm = self.limits.confirm;
            let tumbled = onsets
                .tilt
                .due(tilt > self.limits.max_tilt_rad, now, confirm);
            let fell = onsets.fall.due(falling, now, confirm);
            let touched = onsets.contact.due(contact.is_some(), now, confirm);
            if tumbled {
                crashes.push(Crash {
                    drone,
                    failsafe: Failsafe::Tumble,
                    detail: format!("tilted {:.0}°", tilt.to_degrees()),
                });
            } else if fell {
                crashes.push(Crash {
                    drone,
                    failsafe: Failsafe::Falling,
                    detail: format!("falling at {:.2} m/s", -vz),
                });
            } else if touched {
                let (j, d) = contact.unwrap_or((i, 0.0));
                crashes.push(Crash {
                    drone,
                    failsafe: Failsafe::Contact,
                    detail: format!("{d:.3} m from drone {j}"),
                });
            }
        }
        crashes
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mocap::{BodySample, MocapFrame};
    use crate::model::Quat;
    use crate::station::tracker::TrackerConfig;

    fn tracker() -> Tracker {
        Tracker::new(
            TrackerConfig {
                stale_after: Duration::from_millis(300),
                max_jump_m: 0.5,
                plausible_min: Vec3::new(-10.0, -10.0, -1.0),
                plausible_max: Vec3::new(10.0, 10.0, 5.0),
                position_noise_m: 0.001,
                acceleration_noise_m_s2: 5.0,
            },
            &["a".to_string(), "b".to_string()],
        )
    }

    fn limits() -> CrashLimits {
        CrashLimits {
            enabled: true,
            max_tilt_rad: 60f64.to_radians(),
            max_fall_speed_m_s: 1.0,
            contact_distance_m: 0.12,
            confirm: Duration::from_millis(50),
        }
    }

    fn sample(name: &str, p: Vec3, q: Quat) -> BodySample {
        BodySample {
            name: name.into(),
            id: None,
            position: p,
            orientation: Some(q),
            tracked: true,
        }
    }

    /// Feed 100 Hz frames from `f(k)` and run the detector every 10 ms; the crashes with the
    /// frame index at which they were reported.
    fn run(
        phases: &[DronePhase],
        frames: u64,
        f: impl Fn(u64) -> Vec<BodySample>,
    ) -> Vec<(u64, Crash)> {
        let mut tr = tracker();
        let mut det = CrashDetector::new(limits(), 2);
        let mut out = Vec::new();
        for k in 0..frames {
            let now = Duration::from_millis(10 * k);
            tr.ingest(&MocapFrame {
                frame_number: k,
                source_time_s: None,
                received_at: now,
                bodies: f(k),
            });
            out.extend(det.check(now, &tr, phases).into_iter().map(|c| (k, c)));
        }
        out
    }

    const FLYING: [DronePhase; 2] = [DronePhase::Flocking, DronePhase::Flocking];

    #[test]
    fn steady_flight_is_no_crash() {
        let r = run(&FLYING, 100, |k| {
            let x = 0.01 * k as f64;
            vec![
                sample(
                    "a",
                    Vec3::new(x, 0.0, 1.0),
                    Quat::from_euler_angles(0.3, 0.0, 0.0),
                ),
                sample("b", Vec3::new(x, 0.5, 1.0), Quat::identity()),
            ]
        });
        assert!(r.is_empty(), "{r:?}");
    }

    #[test]
    fn a_tumble_is_reported_after_the_confirm_time() {
        // Drone a rolls over at 90°/s... from frame 10: past 60° at 0.67 s (frame 77).
        let r = run(&FLYING, 100, |k| {
            let roll = (k.saturating_sub(10) as f64 * 0.01 * 90.0).to_radians();
            vec![
                sample(
                    "a",
                    Vec3::new(0.0, 0.0, 1.0),
                    Quat::from_euler_angles(roll, 0.0, 0.0),
                ),
                sample("b", Vec3::new(1.0, 0.0, 1.0), Quat::identity()),
            ]
        });
        assert_eq!(r.len(), 1, "{r:?}");
        let (k, c) = &r[0];
        assert_eq!((c.drone, c.failsafe), (DroneIndex(0), Failsafe::Tumble));
        // First above 60° at frame 77 (66.7 frames of roll), confirmed 5 frames later.
        assert_eq!(*k, 82, "{c:?}");
    }

    #[test]
    fn falling_is_a_crash_but_landing_is_not() {
        // Free fall from 1.5 m starting at frame 20.
        let fall = |k: u64| {
            let t = k.saturating_sub(20) as f64 * 0.01;
            let z = 1.5 - 0.5 * 9.81 * t * t;
            vec![
                sample("a", Vec3::new(0.0, 0.0, z), Quat::identity()),
                sample("b", Vec3::new(2.0, 0.0, 1.0), Quat::identity()),
            ]
        };
        let r = run(&FLYING, 60, fall);
        assert_eq!(r.len(), 1, "{r:?}");
        assert_eq!(r[0].1.failsafe, Failsafe::Falling);
        // 1.5 m/s after 0.153 s of fall, the filter a little later; 50 ms to confirm.
        assert!((36..=45).contains(&r[0].0), "{r:?}");
        let landing = [DronePhase::Landing, DronePhase::Flocking];
        assert!(run(&landing, 60, fall).is_empty());
    }

    #[test]
    fn contact_stops_both_drones_and_a_disabled_detector_reports_nothing() {
        let closing = |k: u64| {
            let x = (0.5 - 0.004 * k as f64).max(0.05);
            vec![
                sample("a", Vec3::new(0.0, 0.0, 1.0), Quat::identity()),
                sample("b", Vec3::new(x, 0.0, 1.0), Quat::identity()),
            ]
        };
        let r = run(&FLYING, 120, closing);
        let stopped: Vec<_> = r.iter().map(|(_, c)| (c.drone, c.failsafe)).collect();
        assert_eq!(
            stopped,
            [
                (DroneIndex(0), Failsafe::Contact),
                (DroneIndex(1), Failsafe::Contact)
            ]
        );
        // Below 0.12 m from frame 95 on; five frames to confirm.
        assert!((99..=102).contains(&r[0].0), "{r:?}");
        // A drone on the ground (disarmed) is not checked itself.
        let parked = [DronePhase::Flocking, DronePhase::Disarmed];
        let r = run(&parked, 120, closing);
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].1.drone, DroneIndex(0));
        let mut tr = tracker();
        let mut det = CrashDetector::new(
            CrashLimits {
                enabled: false,
                ..limits()
            },
            2,
        );
        for k in 0..120 {
            let now = Duration::from_millis(10 * k);
            tr.ingest(&MocapFrame {
                frame_number: k,
                source_time_s: None,
                received_at: now,
                bodies: closing(k),
            });
            assert!(det.check(now, &tr, &FLYING).is_empty());
        }
    }
}
