//! Setpoint streamer: full-state setpoints sampled along each robot's current plan.
//!
//! Contract:
//! - A plan for one planning period is the polynomial the flocking planner defines:
//!   `p(t) = p0 + v0·t + ½·u·t²`, `v(t) = v0 + u·t`, `a(t) = u`, with `t` measured from the
//!   instant the plan was made ([`PlanSegment::start`]). The streamer samples it; it never
//!   extrapolates past `horizon`: after that it holds `p(horizon)` with zero velocity and
//!   acceleration (a late planner must not fling a drone away).
//! - Planar flocking (`dims = 2`): the z component is replaced by a hold at the flight height
//!   (z velocity and acceleration 0), whatever the plan says about z.
//! - The yaw is held: the orientation is the quaternion of the configured yaw about z, with
//!   zero body rates.
//! - Every sample goes through [`Limits::clamp`] (geofence, speed, acceleration).
//! - [`SetpointShaper`] keeps the *whole* stream feasible, not only each sample: from one
//!   setpoint to the next of the same drone (`dt` apart) the velocity changes by at most
//!   `max_acceleration·dt`, its norm stays within the speed cap
//!   `v_cap = (1 −` [`SetpointShaper::SPEED_HEADROOM`]`)·max_speed − `
//!   [`SetpointShaper::TURN_HEADROOM_SHARE`]`·turn`, where `turn` is how far the stream's
//!   velocity deviates from its heading (the velocity low-passed over
//!   [`SetpointShaper::TURN_MEMORY_S`]: a turn, a weave, or a speed-up, which the drone
//!   all overshoots), and approaches it gently
//!   (each step closes at most `dt /` [`SetpointShaper::SPEED_APPROACH_S`] of the room left
//!   below `v_cap`; above a cap a turn lowered, the speed comes down by at most half of
//!   `max_acceleration·dt` per step), the position advances by the
//!   trapezoid of the two velocities (so by at most `v_cap·dt`), the stream's acceleration is
//!   the velocity change over `dt` (the drone is sent [`SetpointShaper::FEEDFORWARD_SHARE`]
//!   of it as feed-forward), and a velocity towards a geofence face never exceeds what
//!   half of `max_acceleration` can brake before it (`√(2·a·distance)`). A plan sample that already
//!   satisfies all of this (and the separation constraints) is sent unchanged; otherwise the
//!   setpoint steers towards it within the limits (closing the position gap with time
//!   constant [`SetpointShaper::CATCH_UP_S`]) and the sample is marked `reshaped`. The
//!   separation layer's velocity constraints (`station::separation`) are applied to the
//!   target velocity before the acceleration limit. A drone's first setpoint, or one after a
//!   gap longer than [`SetpointShaper::RESTART_AFTER`], starts from the plan sample.
//! - The limits hold on the flown trajectory, not only on the setpoints. The drone's own
//!   controller lags its setpoint (the simulated Crazyflie with the firmware's Lee gains by
//!   ≈ 0.1–0.3 s) and then catches up faster than the setpoint: speeding up into the cap in
//!   one step overshoots it, and after a turn of the velocity (the planner's sideways
//!   steps, 0.05–0.2 m/s within 0.2 s) the drone swings past the new velocity by up to
//!   70 % of the turn, more with the full acceleration as feed-forward (its steps reach
//!   the drone before its attitude can follow). The faster the stream weaves, the more the
//!   drone amplifies it. Hence the gentle approach, the headroom below `max_speed`, the cap
//!   lowered by the turn and the half feed-forward. Measured on the default 10-drone flight
//!   at `max_speed` 0.2 m/s, `max_acceleration` 1 m/s² (noise-free mocap,
//!   `tests/it/sim_flight_limits.rs`, seeds 1, 4, 5 and 7): flown speed max 0.179–0.180
//!   m/s, flown acceleration max 0.82–0.83 m/s². With a fixed 20 % headroom and no turn
//!   term, the same test flew seeds 4, 5 and 7 at 0.203–0.215 m/s.
//! - [`SetpointClock`] decides when the next setpoint is due at a configured rate, in
//!   virtual time, without drift (due times are multiples of the period).

use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::model::{DroneIndex, FullStateSetpoint, Quat, Vec3};
use crate::station::safety::{ClampReport, Limits};
use crate::station::separation::{project, VelocityConstraint};

/// One robot's plan for one planning period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlanSegment {
    /// When the plan was made (station time).
    #[serde(with = "crate::station::duration_secs")]
    pub start: Duration,
    pub position: Vec3,
    pub velocity: Vec3,
    /// The executed acceleration `u` of the plan.
    pub acceleration: Vec3,
    /// How long the polynomial may be followed before holding.
    #[serde(with = "crate::station::duration_secs")]
    pub horizon: Duration,
}

impl PlanSegment {
    /// Hold `position` from `start` on.
    pub fn hold(start: Duration, position: Vec3) -> Self {
        Self {
            start,
            position,
            velocity: Vec3::zeros(),
            acceleration: Vec3::zeros(),
            horizon: Duration::ZERO,
        }
    }

    /// Position, velocity, acceleration of the plan at `now`.
    pub fn sample(&self, now: Duration) -> (Vec3, Vec3, Vec3) {
        let elapsed = now.saturating_sub(self.start);
        if elapsed > self.horizon {
            let t = self.horizon.as_secs_f64();
            let p = self.position + self.velocity * t + 0.5 * self.acceleration * t * t;
            return (p, Vec3::zeros(), Vec3::zeros());
        }
        let t = elapsed.as_secs_f64();
        let p = self.position + self.velocity * t + 0.5 * self.acceleration * t * t;
        let v = self.velocity + self.acceleration * t;
        (p, v, self.acceleration)
    }
}

/// How setpoints are shaped from plans.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamerConfig {
    /// Planar flocking: hold z at `height`.
    pub planar: bool,
    pub height: f64,
    pub yaw: f64,
    pub limits: Limits,
}

/// Shapes a plan sample into a clamped full-state setpoint.
pub fn setpoint_from_plan(
    config: &StreamerConfig,
    plan: &PlanSegment,
    now: Duration,
) -> (FullStateSetpoint, ClampReport) {
    let (mut p, mut v, mut a) = plan.sample(now);
    if config.planar {
        p.z = config.height;
        v.z = 0.0;
        a.z = 0.0;
    }
    let mut sp = FullStateSetpoint {
        position: p,
        velocity: v,
        acceleration: a,
        orientation: Quat::from_euler_angles(0.0, 0.0, config.yaw),
        angular_rate: Vec3::zeros(),
    };
    let fallback = plan.position;
    let report = config.limits.clamp(&mut sp, fallback);
    (sp, report)
}

/// The last setpoint streamed to one drone.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Streamed {
    at: Duration,
    position: Vec3,
    velocity: Vec3,
    acceleration: Vec3,
    /// The stream's velocity low-passed with time constant
    /// [`SetpointShaper::TURN_MEMORY_S`]: where the drone has been heading.
    heading_velocity: Vec3,
}

/// Per-drone memory of the last setpoint, so consecutive setpoints stay feasible (see the
/// module docs).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SetpointShaper {
    last: Vec<Option<Streamed>>,
}

/// Scale `v` down to norm `max` (direction kept).
fn clamp_norm(v: Vec3, max: f64) -> Vec3 {
    let n = v.norm();
    if n > max && n > 0.0 {
        v * (max / n)
    } else {
        v
    }
}

/// `v` with every component towards a geofence face reduced to the speed that can still
/// brake at `accel` before the face, from `p`.
fn brake_before_fence(limits: &Limits, p: &Vec3, v: Vec3, accel: f64) -> Vec3 {
    let mut out = v;
    for i in 0..3 {
        let room = if v[i] > 0.0 {
            limits.geofence_max[i] - p[i]
        } else {
            p[i] - limits.geofence_min[i]
        };
        let can_brake = (2.0 * accel * room.max(0.0)).sqrt();
        if out[i].abs() > can_brake {
            out[i] = can_brake.copysign(v[i]);
        }
    }
    out
}

impl SetpointShaper {
    /// A drone whose last setpoint is older than this starts afresh from its plan.
    pub const RESTART_AFTER: Duration = Duration::from_millis(500);
    /// Time constant with which a setpoint that fell behind its plan closes the gap, s.
    pub const CATCH_UP_S: f64 = 0.3;
    /// Share of `max_acceleration` the geofence braking curve assumes (the rest is margin
    /// for the discrete steps).
    pub const FENCE_BRAKING_SHARE: f64 = 0.5;
    /// Time constant with which a setpoint's speed approaches its cap, s (see the module
    /// docs: the flown speed stays within the limit).
    pub const SPEED_APPROACH_S: f64 = 0.5;
    /// Share of `max_speed` a shaped setpoint leaves unused: its speed is capped at
    /// `(1 − SPEED_HEADROOM)·max_speed`, the headroom is for the drone's own overshoot
    /// (see the module docs).
    pub const SPEED_HEADROOM: f64 = 0.1;
    /// Share of the stream's turn (its velocity's deviation from its heading, see
    /// [`Self::TURN_MEMORY_S`]) taken off the speed cap: a drone swings past a turned
    /// velocity by a share of the turn, so the faster the stream turns, the lower it may fly
    /// (see the module docs).
    pub const TURN_HEADROOM_SHARE: f64 = 1.0;
    /// Time constant of the stream's heading (its low-passed velocity), s.
    pub const TURN_MEMORY_S: f64 = 0.5;
    /// Share of the stream's acceleration sent to the drone as feed-forward (see the module
    /// docs).
    pub const FEEDFORWARD_SHARE: f64 = 0.5;
    /// Numerical slack of the feasibility test (m, m/s).
    const SLACK: f64 = 1e-9;

    /// The largest speed the next setpoint may have, `dt` after one at `speed`: it closes
    /// the room left below the cap `max_speed` with time constant [`Self::SPEED_APPROACH_S`]
    /// (never less than `speed` itself, so a setpoint is never forced to slow down by this).
    fn speed_bound(max_speed: f64, speed: f64, dt: f64) -> f64 {
        let room = (max_speed - speed).max(0.0);
        (speed + room * (dt / Self::SPEED_APPROACH_S).min(1.0)).min(max_speed.max(speed))
    }

    /// The largest speed the next setpoint may have, `dt` after `prev`, with the cap `v_max`
    /// lowered by the stream's turn ([`Self::TURN_HEADROOM_SHARE`]): below the lowered cap
    /// the speed approaches it gently ([`Self::speed_bound`]); above it, the speed comes down
    /// by at most half of `a_max·dt` per setpoint.
    fn turning_speed_bound(v_max: f64, prev: &Streamed, a_max: f64, dt: f64) -> f64 {
        let turn = (prev.velocity - prev.heading_velocity).norm();
        let cap = (v_max - Self::TURN_HEADROOM_SHARE * turn).max(0.0);
        let speed = prev.velocity.norm();
        if speed > cap {
            (speed - 0.5 * a_max * dt).max(cap)
        } else {
            Self::speed_bound(cap, speed, dt)
        }
    }

    pub fn new(drones: usize) -> Self {
        Self {
            last: vec![None; drones],
        }
    }

    fn fresh(&self, drone: DroneIndex, now: Duration) -> Option<Streamed> {
        self.last
            .get(drone.0)
            .copied()
            .flatten()
            .filter(|s| now >= s.at && now - s.at <= Self::RESTART_AFTER)
    }

    /// When the drone's last setpoint was shaped, if it has one.
    pub fn last_at(&self, drone: DroneIndex) -> Option<Duration> {
        self.last.get(drone.0).copied().flatten().map(|s| s.at)
    }

    /// Position and velocity of the drone's last setpoint carried forward to `now` with its
    /// acceleration (what the drone is tracking at `now`); `None` when it has no recent one.
    pub fn state_at(&self, drone: DroneIndex, now: Duration) -> Option<(Vec3, Vec3)> {
        let s = self.fresh(drone, now)?;
        let dt = (now - s.at).as_secs_f64();
        Some((
            s.position + s.velocity * dt + 0.5 * s.acceleration * dt * dt,
            s.velocity + s.acceleration * dt,
        ))
    }

    /// The setpoint for `drone` at `now` from its plan, feasible after its previous one and
    /// within `constraints` (see the module docs).
    pub fn shape(
        &mut self,
        config: &StreamerConfig,
        drone: DroneIndex,
        plan: &PlanSegment,
        now: Duration,
        constraints: &[VelocityConstraint],
    ) -> (FullStateSetpoint, ClampReport) {
        let (mut sp, mut report) = setpoint_from_plan(config, plan, now);
        let limits = &config.limits;
        let v_max = limits.max_speed * (1.0 - Self::SPEED_HEADROOM);
        let a_max = limits.max_acceleration;
        let a_fence = a_max * Self::FENCE_BRAKING_SHARE;
        let allowed = |v: &Vec3| constraints.iter().all(|c| c.violation(v) <= Self::SLACK);
        match self.fresh(drone, now).filter(|s| now > s.at) {
            None => {
                if !allowed(&sp.velocity) {
                    sp.velocity = project(sp.velocity, constraints, v_max);
                    report.separation = true;
                }
            }
            Some(prev) => {
                let dt = (now - prev.at).as_secs_f64();
                let dv = sp.velocity - prev.velocity;
                let trapezoid = prev.position + 0.5 * (prev.velocity + sp.velocity) * dt;
                let speed_bound = Self::turning_speed_bound(v_max, &prev, a_max, dt);
                let feasible = dv.norm() <= a_max * dt + Self::SLACK
                    && sp.velocity.norm() <= speed_bound + Self::SLACK
                    && (sp.position - prev.position).norm() <= v_max * dt + Self::SLACK
                    && (sp.position - trapezoid).norm() <= 0.25 * a_max * dt * dt + Self::SLACK
                    && brake_before_fence(limits, &sp.position, sp.velocity, a_fence)
                        == sp.velocity;
                let separated = allowed(&sp.velocity);
                if !(feasible && separated) {
                    let gap = sp.position - prev.position;
                    let distance = gap.norm();
                    let mut target = sp.velocity;
                    if distance > 1e-9 {
                        let closing = (distance / Self::CATCH_UP_S).min((a_max * distance).sqrt());
                        target += gap * (closing / distance);
                    }
                    if config.planar {
                        target.z = 0.0;
                    }
                    target = project(target, constraints, v_max);
                    target = brake_before_fence(limits, &prev.position, target, a_fence);
                    let step = clamp_norm(target - prev.velocity, a_max * dt);
                    // Radial scaling onto the ball of the speed bound never lengthens the
                    // step when the ball holds the previous velocity; when the bound is
                    // below the previous speed (a turn lowered it), a step the scaling
                    // lengthened past `a_max·dt` is replaced by the radial slow-down,
                    // at most `a_max·dt / 2` by construction of the bound.
                    let mut velocity = clamp_norm(prev.velocity + step, speed_bound);
                    if (velocity - prev.velocity).norm() > a_max * dt + Self::SLACK {
                        velocity = clamp_norm(prev.velocity, speed_bound);
                    }
                    let step = velocity - prev.velocity;
                    sp.position = prev.position + 0.5 * (prev.velocity + velocity) * dt;
                    sp.velocity = velocity;
                    sp.acceleration = step / dt;
                    if config.planar {
                        sp.position.z = config.height;
                    }
                    let fence = limits.clamp(&mut sp, prev.position);
                    report.position |= fence.position;
                    report.not_finite |= fence.not_finite;
                    report.reshaped = !feasible;
                    report.separation = !separated;
                }
            }
        }
        let heading_velocity = match self.fresh(drone, now).filter(|s| now > s.at) {
            Some(prev) => {
                let blend = ((now - prev.at).as_secs_f64() / Self::TURN_MEMORY_S).min(1.0);
                prev.heading_velocity + (sp.velocity - prev.heading_velocity) * blend
            }
            None => sp.velocity,
        };
        if let Some(slot) = self.last.get_mut(drone.0) {
            *slot = Some(Streamed {
                at: now,
                position: sp.position,
                velocity: sp.velocity,
                acceleration: sp.acceleration,
                heading_velocity,
            });
        }
        // The stream keeps its own acceleration (what `state_at` carries forward); the drone
        // gets a share of it as feed-forward (see the module docs).
        sp.acceleration *= Self::FEEDFORWARD_SHARE;
        (sp, report)
    }
}

/// Due times of a fixed-rate stream, in virtual time.
#[derive(Debug, Clone, PartialEq)]
pub struct SetpointClock {
    period: Duration,
    next_due: Duration,
}

impl SetpointClock {
    /// A clock at `rate_hz` whose first tick is due at `start`.
    pub fn new(rate_hz: f64, start: Duration) -> Self {
        let period = if rate_hz.is_finite() && rate_hz > 0.0 {
            crate::station::saturating_secs(1.0 / rate_hz).max(Duration::from_nanos(1))
        } else {
            Duration::from_secs(1)
        };
        Self {
            period,
            next_due: start,
        }
    }

    pub fn period(&self) -> Duration {
        self.period
    }

    pub fn next_due(&self) -> Duration {
        self.next_due
    }

    /// True (once) when a tick is due at `now`; skipped ticks are not replayed.
    pub fn tick(&mut self, now: Duration) -> bool {
        if now < self.next_due {
            return false;
        }
        while self.next_due <= now {
            let Some(next) = self.next_due.checked_add(self.period) else {
                self.next_due = Duration::MAX;
                break;
            };
            self.next_due = next;
        }
        true
    }

    /// Restart the clock so the next tick is due at `start`.
    pub fn restart(&mut self, start: Duration) {
        self.next_due = start;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extreme_rates_neither_panic_nor_hang() {
        let mut slow = SetpointClock::new(1e-300, Duration::ZERO);
        assert!(slow.tick(Duration::ZERO));
        assert_eq!(slow.next_due(), Duration::MAX);
        assert!(!slow.tick(Duration::from_secs(1_000_000)));
        let mut fast = SetpointClock::new(1e300, Duration::ZERO);
        assert_eq!(fast.period(), Duration::from_nanos(1));
        assert!(fast.tick(Duration::from_micros(10)));
    }

    fn config() -> StreamerConfig {
        StreamerConfig {
            planar: true,
            height: 1.0,
            yaw: 0.5,
            limits: Limits {
                geofence_min: Vec3::new(-5.0, -5.0, 0.0),
                geofence_max: Vec3::new(5.0, 5.0, 2.0),
                max_speed: 2.0,
                max_acceleration: 3.0,
            },
        }
    }

    fn segment() -> PlanSegment {
        PlanSegment {
            start: Duration::from_secs(10),
            position: Vec3::new(1.0, 0.0, 0.9),
            velocity: Vec3::new(0.2, 0.0, 0.1),
            acceleration: Vec3::new(0.0, 1.0, 0.5),
            horizon: Duration::from_millis(300),
        }
    }

    #[test]
    fn samples_follow_the_polynomial() {
        let s = segment();
        let (p, v, a) = s.sample(Duration::from_millis(10_200));
        assert!((p - Vec3::new(1.04, 0.02, 0.93)).norm() < 1e-12, "{p}");
        assert!((v - Vec3::new(0.2, 0.2, 0.2)).norm() < 1e-12);
        assert_eq!(a, s.acceleration);
    }

    #[test]
    fn past_the_horizon_it_holds() {
        let s = segment();
        let (p_end, _, _) = s.sample(Duration::from_millis(10_300));
        let (p, v, a) = s.sample(Duration::from_secs(20));
        assert_eq!(p, p_end);
        assert_eq!(v, Vec3::zeros());
        assert_eq!(a, Vec3::zeros());
    }

    #[test]
    fn planar_setpoint_holds_height_and_yaw() {
        let (sp, report) = setpoint_from_plan(&config(), &segment(), Duration::from_millis(10_100));
        assert!(!report.any());
        assert_eq!(sp.position.z, 1.0);
        assert_eq!(sp.velocity.z, 0.0);
        assert_eq!(sp.acceleration.z, 0.0);
        assert!((sp.orientation.euler_angles().2 - 0.5).abs() < 1e-12);
        assert_eq!(sp.angular_rate, Vec3::zeros());
    }

    #[test]
    fn setpoints_are_clamped() {
        let mut s = segment();
        s.velocity = Vec3::new(10.0, 0.0, 0.0);
        s.position = Vec3::new(7.0, 0.0, 1.0);
        let (sp, report) = setpoint_from_plan(&config(), &s, Duration::from_secs(10));
        assert!(report.position);
        assert_eq!(sp.position.x, 5.0);
        assert_eq!(sp.velocity.x, 0.0);
    }

    #[test]
    fn clock_ticks_at_rate_without_drift() {
        let mut c = SetpointClock::new(50.0, Duration::ZERO);
        let ticks = (0..1000u64)
            .filter(|ms| c.tick(Duration::from_millis(*ms)))
            .count();
        assert_eq!(ticks, 50);
        // A late call does not produce a burst of missed ticks.
        assert!(c.tick(Duration::from_secs(5)));
        assert!(!c.tick(Duration::from_secs(5)));
    }

    /// Stream `plan` at 50 Hz for `seconds` through a shaper; every setpoint, in order.
    fn stream(config: &StreamerConfig, plan: &PlanSegment, seconds: f64) -> Vec<FullStateSetpoint> {
        let mut shaper = SetpointShaper::new(1);
        let start = plan.start;
        (0..(seconds * 50.0) as u64)
            .map(|k| {
                let now = start + Duration::from_millis(20 * k);
                shaper.shape(config, DroneIndex(0), plan, now, &[]).0
            })
            .collect()
    }

    /// Every consecutive pair respects the limits the shaper promises.
    fn assert_feasible(config: &StreamerConfig, sps: &[FullStateSetpoint], dt: f64) {
        let l = &config.limits;
        for (k, w) in sps.windows(2).enumerate() {
            let (a, b) = (&w[0], &w[1]);
            let tol = 1e-9;
            assert!(b.velocity.norm() <= l.max_speed + tol, "speed at {k}");
            assert!(
                b.acceleration.norm() <= l.max_acceleration + tol,
                "accel at {k}"
            );
            assert!(
                (b.velocity - a.velocity).norm() <= l.max_acceleration * dt + tol,
                "velocity step at {k}"
            );
            assert!(
                (b.position - a.position).norm() <= l.max_speed * dt + tol,
                "position step at {k}: {}",
                (b.position - a.position).norm()
            );
            assert!(l.contains(&b.position), "outside the fence at {k}");
        }
    }

    #[test]
    fn a_feasible_plan_is_streamed_unchanged() {
        let config = config();
        let plan = segment();
        let mut shaper = SetpointShaper::new(1);
        for k in 0..15u64 {
            let now = plan.start + Duration::from_millis(20 * k);
            let (sp, report) = shaper.shape(&config, DroneIndex(0), &plan, now, &[]);
            let mut expected = setpoint_from_plan(&config, &plan, now).0;
            expected.acceleration *= SetpointShaper::FEEDFORWARD_SHARE;
            assert_eq!(sp, expected, "tick {k}");
            assert!(!report.any(), "tick {k}: {report:?}");
        }
        // Carried forward, the last setpoint is the plan at the next tick.
        let next = plan.start + Duration::from_millis(300);
        let (p, v) = shaper.state_at(DroneIndex(0), next).unwrap();
        let (p_plan, v_plan, _) = plan.sample(next);
        assert!((p - Vec3::new(p_plan.x, p_plan.y, 1.0)).norm() < 1e-12);
        assert!((v - Vec3::new(v_plan.x, v_plan.y, 0.0)).norm() < 1e-12);
        assert_eq!(
            shaper.state_at(DroneIndex(0), next + Duration::from_secs(1)),
            None
        );
    }

    /// The speed cap of shaped setpoints under a `max_speed` limit.
    fn cap(max_speed: f64) -> f64 {
        max_speed * (1.0 - SetpointShaper::SPEED_HEADROOM)
    }

    /// Limits of 0.2 m/s and 1 m/s².
    fn slow_config() -> StreamerConfig {
        let mut config = config();
        config.limits.max_speed = 0.2;
        config.limits.max_acceleration = 1.0;
        config
    }

    /// From (0, 0, 1) along +x at `speed` from 10 s on, for `horizon`.
    fn along_x(speed: f64, horizon: Duration) -> PlanSegment {
        PlanSegment {
            start: Duration::from_secs(10),
            position: Vec3::new(0.0, 0.0, 1.0),
            velocity: Vec3::new(speed, 0.0, 0.0),
            acceleration: Vec3::zeros(),
            horizon,
        }
    }

    #[test]
    fn a_plan_faster_than_the_limits_is_followed_within_them() {
        // Speed limit 0.2 m/s (cap 0.16); the plan runs at 0.5 m/s for 1 s, then holds.
        let config = slow_config();
        let plan = along_x(0.5, Duration::from_secs(1));
        let sps = stream(&config, &plan, 7.0);
        assert_feasible(&config, &sps, 0.02);
        // It gets there: 0.5 m at ≤ 0.16 m/s takes ≥ 3.1 s, and it settles without overshoot
        // beyond a centimetre.
        let at = |t: f64| sps[(t * 50.0) as usize].position.x;
        assert!(at(2.0) < 0.33, "{}", at(2.0));
        assert!((sps.last().unwrap().position.x - 0.5).abs() < 0.005);
        assert!(sps.iter().all(|sp| sp.position.x < 0.51));
        // The speed approaches the cap gently (within 1 % of it at most), never beyond once
        // shaped: the first setpoint is the plan sample clamped to the limit itself, 0.04 m/s
        // above the cap, which the next ones shed at ≤ 1 m/s² (within 0.04 s).
        assert!(sps.iter().any(|sp| sp.velocity.norm() > 0.99 * cap(0.2)));
        assert!(sps[3..]
            .iter()
            .all(|sp| sp.velocity.norm() <= cap(0.2) + 1e-9));
    }

    #[test]
    fn the_speed_approaches_its_limit_with_the_approach_time_constant() {
        // From rest towards a plan at 1 m/s with a 0.2 m/s limit: every step closes at most
        // dt / SPEED_APPROACH_S of the room left below the cap, so the acceleration along
        // the velocity fades out as the speed nears the cap (no step into it).
        let config = slow_config();
        let plan = along_x(1.0, Duration::from_secs(8));
        // The drone hovers (its first setpoint holds), then the fast plan comes.
        let mut shaper = SetpointShaper::new(1);
        let hover = PlanSegment::hold(plan.start, plan.position);
        let mut sps = vec![
            shaper
                .shape(&config, DroneIndex(0), &hover, plan.start, &[])
                .0,
        ];
        for k in 1..=350u64 {
            let now = plan.start + Duration::from_millis(20 * k);
            sps.push(shaper.shape(&config, DroneIndex(0), &plan, now, &[]).0);
        }
        assert_feasible(&config, &sps, 0.02);
        let share = 0.02 / SetpointShaper::SPEED_APPROACH_S;
        for w in sps.windows(2) {
            let (before, after) = (w[0].velocity.norm(), w[1].velocity.norm());
            assert!(
                after - before <= (cap(0.2) - before) * share + 1e-9,
                "{before} → {after}"
            );
        }
        // One time constant after the start the speed is still clearly below the cap. The
        // speed-up itself lowers the cap while the stream's heading lags it
        // (`TURN_HEADROOM_SHARE`), which adds the heading's memory to the approach's time
        // constant: six of those after the start the speed is within a percent of the cap.
        let speed = |t: f64| sps[(t * 50.0) as usize].velocity.norm();
        assert!(
            speed(SetpointShaper::SPEED_APPROACH_S) < cap(0.2) * 0.7,
            "{}",
            speed(0.5)
        );
        let approach_s = SetpointShaper::SPEED_APPROACH_S
            + SetpointShaper::TURN_HEADROOM_SHARE * SetpointShaper::TURN_MEMORY_S;
        let late = speed(6.0 * approach_s);
        assert!(late > 0.99 * cap(0.2), "{late} vs cap {}", cap(0.2));
    }

    #[test]
    fn a_jump_in_the_plan_is_smoothed_within_the_limits() {
        let config = config();
        let mut shaper = SetpointShaper::new(1);
        let t0 = Duration::from_secs(1);
        let here = PlanSegment::hold(t0, Vec3::new(0.0, 0.0, 1.0));
        let there = PlanSegment::hold(t0, Vec3::new(1.0, 1.0, 1.0));
        let mut sps = vec![shaper.shape(&config, DroneIndex(0), &here, t0, &[]).0];
        let mut reshaped = 0;
        for k in 1..250u64 {
            let now = t0 + Duration::from_millis(20 * k);
            let (sp, r) = shaper.shape(&config, DroneIndex(0), &there, now, &[]);
            reshaped += usize::from(r.reshaped);
            sps.push(sp);
        }
        assert!(reshaped > 10);
        assert_feasible(&config, &sps, 0.02);
        assert!((sps.last().unwrap().position - Vec3::new(1.0, 1.0, 1.0)).norm() < 1e-3);
    }

    #[test]
    fn a_plan_into_the_geofence_brakes_before_it() {
        // Plan at 2 m/s straight at the x = 5 face from x = 4: the shaper must brake at
        // ≤ 3 m/s² and stop at the face, never beyond, without a velocity jump.
        let config = config();
        let plan = PlanSegment {
            start: Duration::from_secs(10),
            position: Vec3::new(4.0, 0.0, 1.0),
            velocity: Vec3::new(2.0, 0.0, 0.0),
            acceleration: Vec3::zeros(),
            horizon: Duration::from_secs(3),
        };
        let sps = stream(&config, &plan, 3.0);
        assert_feasible(&config, &sps, 0.02);
        let last = sps.last().unwrap();
        assert!(
            last.position.x > 4.9 && last.position.x <= 5.0,
            "{}",
            last.position
        );
        assert!(last.velocity.x.abs() < 0.1);
    }

    #[test]
    fn separation_constraints_bound_the_velocity_and_are_reported() {
        let config = config();
        let mut shaper = SetpointShaper::new(1);
        let plan = PlanSegment {
            start: Duration::from_secs(10),
            position: Vec3::new(0.0, 0.0, 1.0),
            velocity: Vec3::new(1.0, 0.0, 0.0),
            acceleration: Vec3::zeros(),
            horizon: Duration::from_secs(3),
        };
        // No more than 0.2 m/s along +x.
        let c = [VelocityConstraint {
            normal: Vec3::new(-1.0, 0.0, 0.0),
            bound: -0.2,
        }];
        let mut sps = Vec::new();
        for k in 0..100u64 {
            let now = plan.start + Duration::from_millis(20 * k);
            let (sp, r) = shaper.shape(&config, DroneIndex(0), &plan, now, &c);
            assert!(r.separation, "tick {k}");
            sps.push(sp);
        }
        assert_feasible(&config, &sps, 0.02);
        assert!(sps.iter().all(|sp| sp.velocity.x <= 0.2 + 1e-9));
        assert!((sps[99].velocity.x - 0.2).abs() < 1e-9);
    }
}
