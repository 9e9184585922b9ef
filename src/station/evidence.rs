//! Evidence for takeoff and touchdown: what a drone's poses (or its own answers) say about
//! where it is, as verdicts the core acts on, and the vocabulary of how a drone's flight
//! ended ([`FlightOutcome`]).
//!
//! Contract (time alone is never evidence):
//! - After the takeoff, a drone counts as airborne only when a fresh pose shows it within
//!   [`TAKEOFF_HEIGHT_TOLERANCE`] of the takeoff height ([`takeoff_verdict`]). The flight
//!   goes on with the airborne drones only when they are at least
//!   `flight.min_airborne_fraction` of the swarm ([`enough_airborne`]).
//! - A landing drone is landed only when, once the land duration passed, a fresh pose shows
//!   it below `landed_height` ([`touchdown_verdict`]). A drone without a fresh pose (landing
//!   on its onboard estimate) has its motors stopped once [`BLIND_STOP_SHARE`] of the land
//!   duration passed, at once when its last known pose is outside the geofence; a tracked drone
//!   still in the air [`LAND_RETRY_AFTER`] after the land duration gets the land again,
//!   then has its motors stopped after the same time once more.
//! - Motors are stopped (see `flight::stopping`) with the stop setpoint, the drone's own
//!   emergency stop, and confirmed by its supervisor state (locked, or neither flying nor
//!   able to fly). Confirmed with a fresh pose on the ground: landed; else: stopped.

use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::model::Vec3;
use crate::station::safety::Limits;

/// A drone counts as airborne after takeoff when it is at least this fraction of the
/// takeoff height up.
pub const TAKEOFF_HEIGHT_TOLERANCE: f64 = 0.2;
/// A landing drone without a fresh pose has its motors stopped once this share of the land
/// duration passed. The high-level commander lands along a 7th-order smoothstep (zero
/// velocity, acceleration and jerk at both ends), which has covered 87 % of the descent at
/// 70 % of its duration: from 1 m the drone is 0.13 m up by its own estimate, a drop it
/// takes. Every moment longer on its drifting onboard estimate moves it sideways: a drone
/// landing blind touched down early on a height estimate that had drifted too, rose again
/// and slid 0.35 m on into a landed neighbour before its motors were stopped half a second
/// after the land duration.
pub const BLIND_STOP_SHARE: f64 = 0.7;
/// A landing drone with a fresh pose still in the air this long after the land duration
/// gets the land again (once), then has its motors stopped.
pub const LAND_RETRY_AFTER: Duration = Duration::from_millis(1500);

/// What the station knows about a drone's position now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Evidence {
    /// A fresh mocap pose.
    Fresh(Vec3),
    /// No fresh pose; the last known one, if any.
    Blind { last_known: Option<Vec3> },
}

impl Evidence {
    pub fn is_blind(&self) -> bool {
        matches!(self, Evidence::Blind { .. })
    }

    /// A fresh pose below `landed_height`.
    pub fn on_ground(&self, landed_height: f64) -> bool {
        matches!(self, Evidence::Fresh(p) if p.z < landed_height)
    }
}

/// What the poses say at the end of the takeoff.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TakeoffVerdict {
    /// Near the takeoff height: flies with the swarm.
    Airborne,
    /// Still on the ground: excluded and disarmed where it stands.
    OnGround,
    /// Up, but not near the takeoff height: excluded and landed.
    Short,
    /// No fresh pose: excluded and landed on its estimate.
    Blind,
}

/// Did the drone reach `height` (see the module docs)?
pub fn takeoff_verdict(evidence: Evidence, height: f64, landed_height: f64) -> TakeoffVerdict {
    match evidence {
        Evidence::Blind { .. } => TakeoffVerdict::Blind,
        Evidence::Fresh(p) if p.z >= height * (1.0 - TAKEOFF_HEIGHT_TOLERANCE) => {
            TakeoffVerdict::Airborne
        }
        Evidence::Fresh(p) if p.z < landed_height => TakeoffVerdict::OnGround,
        Evidence::Fresh(_) => TakeoffVerdict::Short,
    }
}

/// Are `airborne` drones of a `swarm` of drones enough to fly on? At least one, and at
/// least `min_fraction` of the swarm (clamped to 0..=1; NaN asks for every drone).
pub fn enough_airborne(airborne: usize, swarm: usize, min_fraction: f64) -> bool {
    let fraction = if min_fraction.is_nan() {
        1.0
    } else {
        min_fraction.clamp(0.0, 1.0)
    };
    let needed = (fraction * swarm as f64 - 1e-9).ceil().max(1.0);
    airborne > 0 && airborne as f64 >= needed
}

/// What to do with a landing drone now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TouchdownVerdict {
    Wait,
    /// A fresh pose on the ground after the land duration.
    Landed,
    /// Tracked, still in the air: send the land again.
    RetryLand,
    /// Stop the motors (`blind`: without a fresh pose).
    StopMotors {
        blind: bool,
    },
}

/// A landing drone's situation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touchdown {
    /// Since the landing began.
    pub elapsed: Duration,
    /// The land duration.
    pub land: Duration,
    /// The land was sent once more already.
    pub retried: bool,
    pub evidence: Evidence,
}

/// The verdict for a landing drone (see the module docs); `fence` is the geofence with
/// its breach margin.
pub fn touchdown_verdict(t: &Touchdown, fence: &Limits, landed_height: f64) -> TouchdownVerdict {
    let after_land = t.elapsed >= t.land;
    match t.evidence {
        Evidence::Fresh(p) if p.z < landed_height => {
            if after_land {
                TouchdownVerdict::Landed
            } else {
                TouchdownVerdict::Wait
            }
        }
        Evidence::Fresh(_) => {
            if t.elapsed >= t.land.saturating_add(LAND_RETRY_AFTER) {
                if t.retried {
                    TouchdownVerdict::StopMotors { blind: false }
                } else {
                    TouchdownVerdict::RetryLand
                }
            } else {
                TouchdownVerdict::Wait
            }
        }
        Evidence::Blind { last_known } => {
            let outside = last_known.is_some_and(|p| !fence.contains(&p));
            if outside
                || t.elapsed
                    >= crate::model::saturating_secs(t.land.as_secs_f64() * BLIND_STOP_SHARE)
            {
                TouchdownVerdict::StopMotors { blind: true }
            } else {
                TouchdownVerdict::Wait
            }
        }
    }
}

/// How a drone's flight ended (or stands).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlightOutcome {
    /// Never told to take off (setup failed, or the run ended before).
    NotFlown,
    /// Told to take off, but no pose showed it airborne: excluded from the flight.
    TakeoffFailed,
    /// Still taking off, flying or landing.
    InFlight,
    /// A fresh pose showed it on the ground.
    Landed,
    /// Landed on its onboard estimate without a pose; its motors were stopped and the drone
    /// confirmed it.
    StoppedBlind,
    /// Tracked but did not come down; its motors were stopped and the drone confirmed it.
    Stopped,
    /// Its link was lost while it could be flying; left to the firmware's watchdogs.
    Lost,
    /// Emergency-stopped (operator, or crash).
    EmergencyStopped,
}

/// How many drones ended each way.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct OutcomeCounts {
    pub not_flown: usize,
    pub takeoff_failed: usize,
    pub in_flight: usize,
    pub landed: usize,
    pub stopped_blind: usize,
    pub stopped: usize,
    pub lost: usize,
    pub emergency_stopped: usize,
}

impl OutcomeCounts {
    pub fn count(outcomes: impl IntoIterator<Item = FlightOutcome>) -> Self {
        let mut c = Self::default();
        for o in outcomes {
            *match o {
                FlightOutcome::NotFlown => &mut c.not_flown,
                FlightOutcome::TakeoffFailed => &mut c.takeoff_failed,
                FlightOutcome::InFlight => &mut c.in_flight,
                FlightOutcome::Landed => &mut c.landed,
                FlightOutcome::StoppedBlind => &mut c.stopped_blind,
                FlightOutcome::Stopped => &mut c.stopped,
                FlightOutcome::Lost => &mut c.lost,
                FlightOutcome::EmergencyStopped => &mut c.emergency_stopped,
            } += 1;
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    fn fence() -> Limits {
        Limits {
            geofence_min: Vec3::new(-1.0, -1.0, -0.2),
            geofence_max: Vec3::new(1.0, 1.0, 2.7),
            max_speed: 1.0,
            max_acceleration: 1.0,
        }
    }

    #[test]
    fn takeoff_needs_a_fresh_pose_near_the_height() {
        let at = |z| Evidence::Fresh(Vec3::new(0.0, 0.0, z));
        assert_eq!(
            takeoff_verdict(at(0.95), 1.0, 0.12),
            TakeoffVerdict::Airborne
        );
        assert_eq!(
            takeoff_verdict(at(0.8), 1.0, 0.12),
            TakeoffVerdict::Airborne
        );
        assert_eq!(takeoff_verdict(at(0.5), 1.0, 0.12), TakeoffVerdict::Short);
        assert_eq!(
            takeoff_verdict(at(0.01), 1.0, 0.12),
            TakeoffVerdict::OnGround
        );
        let blind = Evidence::Blind {
            last_known: Some(Vec3::new(0.0, 0.0, 1.0)),
        };
        assert_eq!(takeoff_verdict(blind, 1.0, 0.12), TakeoffVerdict::Blind);
    }

    #[test]
    fn enough_airborne_is_a_fraction_of_the_swarm_and_never_zero() {
        assert!(enough_airborne(5, 10, 0.5));
        assert!(!enough_airborne(4, 10, 0.5));
        assert!(!enough_airborne(0, 10, 0.0));
        assert!(enough_airborne(1, 10, 0.0));
        assert!(enough_airborne(10, 10, 1.0));
        assert!(!enough_airborne(9, 10, 1.0));
        assert!(!enough_airborne(9, 10, f64::NAN));
        assert!(
            enough_airborne(3, 10, 0.3),
            "0.3 · 10 is 3, not 3.0000000000000004"
        );
    }

    #[test]
    fn a_tracked_drone_lands_on_its_pose_after_the_land_duration() {
        let t = |elapsed, z| Touchdown {
            elapsed,
            land: ms(3000),
            retried: false,
            evidence: Evidence::Fresh(Vec3::new(0.0, 0.0, z)),
        };
        let v = |t: Touchdown| touchdown_verdict(&t, &fence(), 0.12);
        assert_eq!(v(t(ms(2000), 0.05)), TouchdownVerdict::Wait);
        assert_eq!(v(t(ms(3000), 0.05)), TouchdownVerdict::Landed);
        // Time is no evidence: high after the land duration is a retry, then a stop.
        assert_eq!(v(t(ms(4000), 0.5)), TouchdownVerdict::Wait);
        assert_eq!(v(t(ms(4500), 0.5)), TouchdownVerdict::RetryLand);
        let mut again = t(ms(4500), 0.5);
        again.retried = true;
        assert_eq!(v(again), TouchdownVerdict::StopMotors { blind: false });
    }

    #[test]
    fn a_blind_drone_is_stopped_near_the_end_of_its_land_or_at_once_outside_the_fence() {
        let t = |elapsed, last: Vec3| Touchdown {
            elapsed,
            land: ms(3000),
            retried: false,
            evidence: Evidence::Blind {
                last_known: Some(last),
            },
        };
        let inside = Vec3::new(0.0, 0.0, 1.0);
        let above = Vec3::new(0.0, 0.0, 3.0);
        let v = |t: Touchdown| touchdown_verdict(&t, &fence(), 0.12);
        // Stopped when the land has brought it near the ground (70 % of 3 s), not half a
        // second after the land duration: the drift on its onboard estimate goes on until then.
        assert_eq!(v(t(ms(2099), inside)), TouchdownVerdict::Wait);
        assert_eq!(
            v(t(ms(2100), inside)),
            TouchdownVerdict::StopMotors { blind: true }
        );
        assert_eq!(
            v(t(ms(0), above)),
            TouchdownVerdict::StopMotors { blind: true }
        );
        // A huge land duration saturates instead of overflowing.
        let mut long = t(Duration::MAX, inside);
        long.land = Duration::MAX;
        assert_eq!(v(long), TouchdownVerdict::StopMotors { blind: true });
    }
}
