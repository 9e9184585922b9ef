//! Safety limits every setpoint passes through, and the failsafe vocabulary.
//!
//! Contract:
//! - [`Limits::clamp`] is applied to **every** full-state setpoint before it is encoded:
//!   the position is clamped into the geofence box; a velocity component that points out of
//!   the box at a face the position touches is zeroed; the speed is scaled down to
//!   `max_speed`, the acceleration to `max_acceleration` (direction kept). Non-finite input
//!   becomes a hold at the clamped last good position (the caller passes a fallback).
//! - The decisions about *when* a drone fails safe (stale tracking, lost link, geofence
//!   breach, operator command) live in `flight` and `core`, crash detection in `crash`; this module names them ([`Failsafe`]) so
//!   the recording and `status` use one vocabulary.
//!
//! Firmware rules this relies on (crazyflie-firmware `supervisor.c`, `commander.c`): a setpoint older than 500 ms levels the
//! drone out, older than 2 s cuts the motors and locks it until reboot; so a failsafe never
//! just stops streaming: it hands the drone to the high-level commander (land) first.

use serde::{Deserialize, Serialize};

use crate::model::{FullStateSetpoint, Vec3};

/// Geofence and kinematic limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Limits {
    pub geofence_min: Vec3,
    pub geofence_max: Vec3,
    pub max_speed: f64,
    pub max_acceleration: f64,
}

/// What was changed by [`Limits::clamp`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClampReport {
    pub position: bool,
    pub speed: bool,
    pub acceleration: bool,
    pub not_finite: bool,
    /// The plan sample was out of reach of the previous setpoint within the speed and
    /// acceleration limits, and the setpoint was steered towards it instead.
    #[serde(default)]
    pub reshaped: bool,
    /// The separation layer changed the setpoint velocity.
    #[serde(default)]
    pub separation: bool,
}

impl ClampReport {
    pub fn any(&self) -> bool {
        self.position
            || self.speed
            || self.acceleration
            || self.not_finite
            || self.reshaped
            || self.separation
    }
}

impl Limits {
    /// True when `p` lies inside the geofence (faces included).
    pub fn contains(&self, p: &Vec3) -> bool {
        (0..3).all(|i| p[i] >= self.geofence_min[i] && p[i] <= self.geofence_max[i])
    }

    /// Clamp a setpoint in place; `fallback` is used when the position is not finite.
    pub fn clamp(&self, sp: &mut FullStateSetpoint, fallback: Vec3) -> ClampReport {
        let mut report = ClampReport::default();
        let finite = |v: &Vec3| v.iter().all(|c| c.is_finite());
        if !finite(&sp.position) {
            sp.position = fallback;
            report.not_finite = true;
        }
        if !finite(&sp.velocity) || !finite(&sp.position) {
            sp.velocity = Vec3::zeros();
            report.not_finite = true;
        }
        if !finite(&sp.acceleration) {
            sp.acceleration = Vec3::zeros();
            report.not_finite = true;
        }
        if !finite(&sp.angular_rate) {
            sp.angular_rate = Vec3::zeros();
            report.not_finite = true;
        }
        for i in 0..3 {
            let (lo, hi) = (self.geofence_min[i], self.geofence_max[i]);
            if !sp.position[i].is_finite() {
                sp.position[i] = 0.5 * (lo + hi);
                report.not_finite = true;
            }
            if sp.position[i] <= lo {
                report.position |= sp.position[i] < lo;
                sp.position[i] = lo;
                if sp.velocity[i] < 0.0 {
                    sp.velocity[i] = 0.0;
                }
                if sp.acceleration[i] < 0.0 {
                    sp.acceleration[i] = 0.0;
                }
            } else if sp.position[i] >= hi {
                report.position |= sp.position[i] > hi;
                sp.position[i] = hi;
                if sp.velocity[i] > 0.0 {
                    sp.velocity[i] = 0.0;
                }
                if sp.acceleration[i] > 0.0 {
                    sp.acceleration[i] = 0.0;
                }
            }
        }
        let speed = sp.velocity.norm();
        if speed > self.max_speed {
            sp.velocity *= self.max_speed / speed;
            report.speed = true;
        }
        let accel = sp.acceleration.norm();
        if accel > self.max_acceleration {
            sp.acceleration *= self.max_acceleration / accel;
            report.acceleration = true;
        }
        report
    }
}

/// Why a drone left the flock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Failsafe {
    /// No valid mocap pose for longer than the stale threshold.
    TrackingStale,
    /// No ack for longer than the link-lost threshold.
    LinkLost,
    /// The tracked position left the geofence.
    GeofenceBreach,
    /// The drone did not answer during connect/configure/arm.
    SetupFailed,
    /// The drone's protocol version is too old for the supervisor port.
    ProtocolTooOld,
    /// Polynomial trajectory mode: the drone's memory list has no trajectory memory that
    /// holds two pieces, or could not be read; the drone does not fly.
    NoTrajectoryMemory,
    /// Mocap shows the drone tilted past `failsafe.max_tilt_deg`: it is e-stopped.
    Tumble,
    /// Mocap shows the drone falling faster than `failsafe.max_fall_speed_m_s` while not
    /// landing: it is e-stopped.
    Falling,
    /// Mocap shows the drone closer than `failsafe.contact_distance_m` to another: it is
    /// e-stopped.
    Contact,
    /// No pose showed the drone near the takeoff height after the takeoff: excluded.
    TakeoffFailed,
    /// No pose showed the drone on the ground after its landing (or it flew blind out of the
    /// geofence): its motors were stopped.
    MotorsStopped,
}

impl Failsafe {
    /// The failsafe's name as every output writes it (the same as its serialized form).
    pub fn name(self) -> &'static str {
        match self {
            Failsafe::TrackingStale => "tracking_stale",
            Failsafe::LinkLost => "link_lost",
            Failsafe::GeofenceBreach => "geofence_breach",
            Failsafe::SetupFailed => "setup_failed",
            Failsafe::ProtocolTooOld => "protocol_too_old",
            Failsafe::NoTrajectoryMemory => "no_trajectory_memory",
            Failsafe::Tumble => "tumble",
            Failsafe::Falling => "falling",
            Failsafe::Contact => "contact",
            Failsafe::TakeoffFailed => "takeoff_failed",
            Failsafe::MotorsStopped => "motors_stopped",
        }
    }
}

/// Link health of one drone, from the outcomes of its unicasts.
///
/// The link is lost when at least [`LinkHealth::MIN_MISSES`] unicasts in a row went
/// unacknowledged and the first of them is older than the threshold (so one burst of loss
/// shorter than the threshold never declares a drone lost). Any ack resets it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkHealth {
    pub unicast_sent: u64,
    pub unicast_acked: u64,
    consecutive_misses: u32,
    #[serde(skip)]
    first_miss: Option<std::time::Duration>,
}

impl LinkHealth {
    pub const MIN_MISSES: u32 = 3;

    pub fn on_ack(&mut self) {
        self.unicast_sent += 1;
        self.unicast_acked += 1;
        self.consecutive_misses = 0;
        self.first_miss = None;
    }

    pub fn on_miss(&mut self, now: std::time::Duration) {
        self.unicast_sent += 1;
        self.consecutive_misses += 1;
        self.first_miss.get_or_insert(now);
    }

    pub fn is_lost(&self, now: std::time::Duration, threshold: std::time::Duration) -> bool {
        self.consecutive_misses >= Self::MIN_MISSES
            && self
                .first_miss
                .is_some_and(|t| now.saturating_sub(t) >= threshold)
    }

    /// The latest unicast was acked (a drone declared lost has answered again).
    pub fn last_unicast_acked(&self) -> bool {
        self.unicast_acked > 0 && self.consecutive_misses == 0
    }

    /// Fraction of unicasts acked (1.0 before any was sent).
    pub fn quality(&self) -> f64 {
        if self.unicast_sent == 0 {
            1.0
        } else {
            self.unicast_acked as f64 / self.unicast_sent as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failsafe_names_are_their_serialized_form() {
        use Failsafe::*;
        for f in [
            TrackingStale,
            LinkLost,
            GeofenceBreach,
            SetupFailed,
            ProtocolTooOld,
            NoTrajectoryMemory,
            Tumble,
            Falling,
            Contact,
            TakeoffFailed,
            MotorsStopped,
        ] {
            let json = serde_json::to_string(&f).unwrap();
            assert_eq!(json, format!("\"{}\"", f.name()));
        }
    }

    fn limits() -> Limits {
        Limits {
            geofence_min: Vec3::new(-1.0, -1.0, 0.0),
            geofence_max: Vec3::new(1.0, 1.0, 2.0),
            max_speed: 1.0,
            max_acceleration: 2.0,
        }
    }

    #[test]
    fn link_is_lost_only_after_misses_spanning_the_threshold() {
        use std::time::Duration;
        let ms = Duration::from_millis;
        let mut h = LinkHealth::default();
        let threshold = ms(500);
        for t in [0, 20, 40, 60] {
            h.on_miss(ms(t));
        }
        assert!(!h.is_lost(ms(499), threshold));
        assert!(h.is_lost(ms(500), threshold));
        h.on_ack();
        assert!(!h.is_lost(ms(10_000), threshold));
        h.on_miss(ms(10_000));
        assert!(
            !h.is_lost(ms(20_000), threshold),
            "one miss is not a lost link"
        );
        assert!((h.quality() - 1.0 / 6.0).abs() < 1e-12);
    }

    #[test]
    fn inside_setpoint_is_untouched() {
        let mut sp = FullStateSetpoint::hold(Vec3::new(0.5, 0.0, 1.0), 0.0);
        sp.velocity = Vec3::new(0.3, 0.0, 0.0);
        let before = sp;
        assert!(!limits().clamp(&mut sp, Vec3::zeros()).any());
        assert_eq!(sp, before);
    }

    #[test]
    fn outside_position_is_clamped_and_outward_velocity_zeroed() {
        let mut sp = FullStateSetpoint::hold(Vec3::new(3.0, -0.2, 1.0), 0.0);
        sp.velocity = Vec3::new(0.5, -0.5, 0.0);
        sp.acceleration = Vec3::new(1.0, 0.0, 0.0);
        let r = limits().clamp(&mut sp, Vec3::zeros());
        assert!(r.position);
        assert_eq!(sp.position, Vec3::new(1.0, -0.2, 1.0));
        assert_eq!(sp.velocity, Vec3::new(0.0, -0.5, 0.0));
        assert_eq!(sp.acceleration, Vec3::zeros());
    }

    #[test]
    fn speed_and_acceleration_are_scaled_keeping_direction() {
        let mut sp = FullStateSetpoint::hold(Vec3::new(0.0, 0.0, 1.0), 0.0);
        sp.velocity = Vec3::new(3.0, 4.0, 0.0);
        sp.acceleration = Vec3::new(0.0, 0.0, -10.0);
        let r = limits().clamp(&mut sp, Vec3::zeros());
        assert!(r.speed && r.acceleration);
        assert!((sp.velocity - Vec3::new(0.6, 0.8, 0.0)).norm() < 1e-12);
        assert!((sp.acceleration - Vec3::new(0.0, 0.0, -2.0)).norm() < 1e-12);
    }

    #[test]
    fn nan_becomes_hold_at_fallback() {
        let mut sp = FullStateSetpoint::hold(Vec3::new(f64::NAN, 0.0, 1.0), 0.0);
        sp.acceleration = Vec3::new(f64::INFINITY, 0.0, 0.0);
        let r = limits().clamp(&mut sp, Vec3::new(0.2, 0.2, 1.0));
        assert!(r.not_finite);
        assert_eq!(sp.position, Vec3::new(0.2, 0.2, 1.0));
        assert_eq!(sp.velocity, Vec3::zeros());
        assert_eq!(sp.acceleration, Vec3::zeros());
    }
}
