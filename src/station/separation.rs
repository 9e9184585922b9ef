//! Separation keeping between streamed setpoints, independent of the flocking controller.
//!
//! Contract:
//! - Input: every drone's tracked estimate predicted to `now + lookahead` (position, velocity,
//!   position standard deviation σ; see `station::tracker`) and its [`Role`]: `Streamed`
//!   drones get full-state setpoints and are constrained here; `Obstacle`s (landing, lost,
//!   stopped, grounded) are avoided but not commanded; `Ignored` drones (never tracked) are
//!   skipped.
//! - For each pair (i, j) closer than their keep-out distance plus a reach band,
//!   `D_ij = min_distance_m + uncertainty_sigmas · (σ_i + σ_j) + b_i + b_j`, the gap is
//!   `h = |x_i − x_j| − D_ij` and the unit normal `n` points from j to i. The pair's
//!   separation speed must satisfy the barrier `(v_i − v_j)·n ≥ −α(h)` with
//!   `α(h) = min(h / τ, √(2·a_b·h))` for `h ≥ 0` (approach slows to zero at the boundary, at
//!   a braking deceleration `a_b` the drones can follow) and `α(h) = h / τ` for `h < 0` (a pair
//!   inside its distance is pushed apart at `|h| / τ`), `τ = response_time_s`. Two streamed
//!   drones split the barrier (each takes half: `v_i·n ≥ −α(h)/2`), a streamed drone next to
//!   an obstacle takes all of it against the obstacle's estimated velocity.
//! - A drone without fresh poses flies (or lands) on its own estimate, which drifts from the
//!   truth at the velocity error it had when the poses stopped; nobody knows where it is.
//!   Its blind radius `b = min(blind_drift_m_s · t_unseen, blind_radius_max_m)` grows
//!   around its last known (filtered) position until it is seen again, so its neighbours
//!   clear the space it may have drifted into (`b = 0` for a drone seen within the
//!   staleness limit). The centre is not extrapolated and the blind drone's velocity is
//!   taken as zero: it is landing or holding on its own estimate, so the velocity it had
//!   when last seen says nothing about where it goes, and a centre carried along that
//!   velocity leaves its true position outside the disc (the drone reappears next to a
//!   neighbour that was kept clear of an empty spot).
//! - A drone at rest (on the ground, or its motors stopped: see [`SeparationLayer::constraints`])
//!   no longer moves: its velocity is taken as zero (a tracked one's estimated velocity is
//!   only mocap noise), and a blind one's radius stops growing at the instant it came to
//!   rest (`t_unseen` counts the time it could drift: from its last pose to its rest). A
//!   radius that kept growing around a drone lying on the ground walled flyers out of a
//!   3 m disc for the rest of the flight; pressed between such a disc and the flock, a
//!   flyer's setpoint chattered at the acceleration limit until it sagged 0.6 m and climbed
//!   back into a neighbour.
//! - Output: per streamed drone a list of [`VelocityConstraint`]s (half-spaces `v·n ≥ b` on
//!   its setpoint velocity) that the streamer enforces (`station::streamer`). Distances are
//!   3D; in planar flocking (the streamer holds z) a constraint acts on the horizontal part
//!   of the gradient only, and every distance is measured horizontally (a cylinder: a
//!   flyer is kept from hovering above a drone that lands or lies on the ground, whose
//!   downwash and landing spot it would share, and a flyer that sagged below the flight
//!   height cannot pass under a neighbour it would meet when it climbs back). The
//!   result depends only on the inputs (no state), so it replays bit for bit. Every pair is
//!   looked at once per setpoint tick (n² − n distance checks: 2 450 for 50 drones).
//!
//! Buffered Voronoi cells (used by the Crazyflie firmware's collision avoidance) constrain
//! positions; this layer constrains velocities instead, because the streamed setpoints carry
//! a velocity the drones' controllers follow and the speed and acceleration limits are
//! enforced on that same velocity.

use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::model::{DroneIndex, Vec3};
use crate::station::config::StationConfig;
use crate::station::flight::DronePhase;
use crate::station::tracker::Tracker;

/// How one drone takes part in separation keeping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Role {
    /// Receives setpoints: constrained.
    Streamed(Neighbour),
    /// Not commanded by the station (landing, lost, stopped, on the ground): avoided.
    Obstacle(Neighbour),
    /// No estimate: skipped.
    Ignored,
}

/// One drone's estimated state as the separation layer sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    pub position: Vec3,
    pub velocity: Vec3,
    /// Standard deviation of the position estimate per axis, m.
    pub position_std_m: f64,
    /// Extra keep-out distance of a drone without fresh poses, m (see the module docs).
    pub blind_radius_m: f64,
}

/// Separation parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeparationParams {
    pub min_distance_m: f64,
    pub uncertainty_sigmas: f64,
    pub response_time_s: f64,
    /// Deceleration the barrier assumes for braking, m/s².
    pub braking_m_s2: f64,
    /// Largest speed a setpoint may have, m/s (bounds the push-apart speed too).
    pub max_speed_m_s: f64,
    /// Horizontal normals only (planar flocking).
    pub planar: bool,
}

/// A pair seen almost exactly one above the other has no horizontal gradient to act on.
const MIN_NORMAL_SQUARED: f64 = 1e-6;

/// `v·normal ≥ bound` on one drone's setpoint velocity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VelocityConstraint {
    /// Gradient of the pair's distance with respect to this drone's velocity: the unit
    /// vector away from the other drone (in planar flocking its horizontal part).
    pub normal: Vec3,
    /// Smallest allowed speed along `normal`, m/s (negative: approach allowed).
    pub bound: f64,
}

impl VelocityConstraint {
    /// How far `v` violates the constraint, m/s (≤ 0 when satisfied).
    pub fn violation(&self, v: &Vec3) -> f64 {
        self.bound - v.dot(&self.normal)
    }
}

impl SeparationParams {
    /// Keep-out distance of a pair with the given position standard deviations, m.
    pub fn distance(&self, std_i: f64, std_j: f64) -> f64 {
        self.min_distance_m + self.uncertainty_sigmas * (std_i + std_j)
    }

    /// The keep-out distance of a pair of neighbours, m.
    pub fn keep_out(&self, a: &Neighbour, b: &Neighbour) -> f64 {
        self.distance(a.position_std_m, b.position_std_m) + a.blind_radius_m + b.blind_radius_m
    }

    /// Largest approach speed allowed at gap `h` (negative: separation speed required).
    fn allowed_approach(&self, h: f64) -> f64 {
        let tau = self.response_time_s.max(1e-3);
        if h >= 0.0 {
            (h / tau).min((2.0 * self.braking_m_s2.max(0.0) * h).sqrt())
        } else {
            (h / tau).max(-self.max_speed_m_s)
        }
    }

    /// Gaps beyond which a pair cannot violate its barrier within one response time.
    fn reach(&self) -> f64 {
        2.0 * self.max_speed_m_s * self.response_time_s.max(1e-3)
    }
}

/// The station's separation layer: parameters from the config, roles from the drones'
/// phases (`Flocking` and `Holding` drones are streamed, every other tracked drone is an
/// obstacle), estimates from the tracker predicted by the mocap latency.
///
/// The caller says since when each drone is at rest (`None` while it may move: taking off,
/// flying, landing, stopping or lost; see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct SeparationLayer {
    params: SeparationParams,
    enabled: bool,
    blind_drift_m_s: f64,
    blind_radius_max_m: f64,
    lookahead: Duration,
}

impl SeparationLayer {
    /// Largest position standard deviation used for a pair distance, m (a drone unseen for
    /// long is avoided at its last estimate without pushing the whole flock away).
    pub const MAX_STD_M: f64 = 0.25;
    /// Share of `limits.max_acceleration_m_s2` the barrier assumes for braking.
    pub const BRAKING_SHARE: f64 = 0.5;

    pub fn from_config(config: &StationConfig, planar: bool) -> Self {
        let s = &config.separation;
        Self {
            params: SeparationParams {
                min_distance_m: s.min_distance_m,
                uncertainty_sigmas: s.uncertainty_sigmas,
                response_time_s: s.response_time_s,
                braking_m_s2: Self::BRAKING_SHARE * config.limits.max_acceleration_m_s2,
                max_speed_m_s: config.limits.max_speed_m_s,
                planar,
            },
            enabled: s.enabled,
            blind_drift_m_s: s.blind_drift_m_s,
            blind_radius_max_m: s.blind_radius_max_m,
            lookahead: crate::station::saturating_secs(config.tracking.mocap_latency() / 1000.0),
        }
    }

    pub fn params(&self) -> &SeparationParams {
        &self.params
    }

    /// How far ahead of `now` estimates are predicted (the mocap latency).
    pub fn lookahead(&self) -> Duration {
        self.lookahead
    }

    /// The blind radius of a drone unseen for `unseen_s` seconds, m (see the module docs).
    pub fn blind_radius_m(&self, unseen_s: f64) -> f64 {
        (self.blind_drift_m_s * unseen_s).min(self.blind_radius_max_m)
    }

    /// How drone `drone` is seen at `now`: a tracked drone at its estimate predicted by the
    /// lookahead; a drone without fresh poses at its last filtered position, with zero
    /// velocity and its blind radius; a drone at rest since `rest` with zero velocity and
    /// the blind radius it had then (see the module docs). `None` if it was never tracked.
    fn neighbour(
        &self,
        tracker: &Tracker,
        drone: DroneIndex,
        rest: Option<Duration>,
        now: Duration,
    ) -> Option<Neighbour> {
        // A drone at rest drifts no more: its uncertainty is the one it had when it stopped.
        let moved_until = rest.map_or(now, |t| t.min(now));
        let estimate = tracker.estimate(drone, moved_until + self.lookahead)?;
        let position_std_m = estimate.position_std_m.min(Self::MAX_STD_M);
        if !tracker.is_stale(drone, now) {
            return Some(Neighbour {
                position: estimate.position,
                velocity: if rest.is_some() {
                    Vec3::zeros()
                } else {
                    estimate.velocity
                },
                position_std_m,
                blind_radius_m: 0.0,
            });
        }
        let last = tracker.state(drone)?;
        let unseen = tracker
            .track(drone)
            .and_then(|t| t.last_sample())
            .map_or(0.0, |t0| moved_until.saturating_sub(t0).as_secs_f64());
        Some(Neighbour {
            position: last.position,
            velocity: Vec3::zeros(),
            position_std_m,
            blind_radius_m: self.blind_radius_m(unseen),
        })
    }

    /// The velocity constraints of every drone at `now` (all empty when disabled);
    /// `at_rest_since[i]` is when drone `i` came to rest (`None` while it may move).
    pub fn constraints(
        &self,
        tracker: &Tracker,
        phases: &[DronePhase],
        at_rest_since: &[Option<Duration>],
        now: Duration,
    ) -> Vec<Vec<VelocityConstraint>> {
        self.constraints_among(tracker, phases, at_rest_since, &[], now)
    }

    /// [`SeparationLayer::constraints`] with further obstacles that are not this station's
    /// drones (the drones of the swarm's other stations, `station::remote`): one list per
    /// own drone, each also keeping clear of every one of `others`.
    pub fn constraints_among(
        &self,
        tracker: &Tracker,
        phases: &[DronePhase],
        at_rest_since: &[Option<Duration>],
        others: &[Neighbour],
        now: Duration,
    ) -> Vec<Vec<VelocityConstraint>> {
        if !self.enabled {
            return vec![Vec::new(); phases.len()];
        }
        let mut roles: Vec<Role> = phases
            .iter()
            .enumerate()
            .map(|(i, phase)| {
                let rest = at_rest_since.get(i).copied().flatten();
                match self.neighbour(tracker, DroneIndex(i), rest, now) {
                    None => Role::Ignored,
                    Some(n) if matches!(phase, DronePhase::Flocking | DronePhase::Holding) => {
                        Role::Streamed(n)
                    }
                    Some(n) => Role::Obstacle(n),
                }
            })
            .collect();
        roles.extend(others.iter().map(|n| Role::Obstacle(*n)));
        let mut out = constraints(&self.params, &roles);
        out.truncate(phases.len());
        out
    }
}

/// The velocity constraints of every drone (empty for drones that are not `Streamed`).
pub fn constraints(params: &SeparationParams, roles: &[Role]) -> Vec<Vec<VelocityConstraint>> {
    let mut out = vec![Vec::new(); roles.len()];
    let reach = params.reach();
    for i in 0..roles.len() {
        let Role::Streamed(me) = roles[i] else {
            continue;
        };
        for (j, role) in roles.iter().enumerate() {
            if i == j {
                continue;
            }
            let (other, shared) = match role {
                Role::Streamed(o) => (o, true),
                Role::Obstacle(o) => (o, false),
                Role::Ignored => continue,
            };
            let mut offset = me.position - other.position;
            if params.planar {
                // A cylinder around every drone: never above or below a drone that lands,
                // lies on the ground or hovers unseen (downwash; the next landing there),
                // nor below a flyer that a sagging neighbour would climb back into.
                offset.z = 0.0;
            }
            let d = offset.norm();
            let keep_out = params.keep_out(&me, other);
            let h = d - keep_out;
            if h > reach {
                continue;
            }
            let mut normal = if d > 1e-9 {
                offset / d
            } else {
                // Coincident estimates: separate along x, the lower index going negative.
                Vec3::new(if i < j { -1.0 } else { 1.0 }, 0.0, 0.0)
            };
            if params.planar {
                // d changes with the horizontal velocity only, by this (shorter) gradient.
                normal.z = 0.0;
                if normal.norm_squared() < MIN_NORMAL_SQUARED {
                    continue;
                }
            }
            let alpha = params.allowed_approach(h);
            let bound = if shared {
                -0.5 * alpha
            } else {
                other.velocity.dot(&normal) - alpha
            };
            out[i].push(VelocityConstraint { normal, bound });
        }
    }
    out
}

/// The velocity nearest to `desired` (approximately: cyclic projections) that satisfies
/// every constraint and the speed limit; planar keeps z at zero. When the constraints
/// cannot all hold, the result is the compromise the projections settle on.
pub fn project(desired: Vec3, constraints: &[VelocityConstraint], max_speed: f64) -> Vec3 {
    const SWEEPS: usize = 50;
    let clamp_speed = |v: Vec3| {
        let s = v.norm();
        if s > max_speed && s > 0.0 {
            v * (max_speed / s)
        } else {
            v
        }
    };
    let mut v = clamp_speed(desired);
    if constraints.iter().all(|c| c.violation(&v) <= 0.0) {
        return v;
    }
    for _ in 0..SWEEPS {
        let mut worst: f64 = 0.0;
        for c in constraints {
            let gap = c.violation(&v);
            if gap > 0.0 {
                v += c.normal * (gap / c.normal.norm_squared());
                worst = worst.max(gap);
            }
        }
        v = clamp_speed(v);
        if worst < 1e-6 {
            break;
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> SeparationParams {
        SeparationParams {
            min_distance_m: 0.4,
            uncertainty_sigmas: 3.0,
            response_time_s: 0.5,
            braking_m_s2: 1.0,
            max_speed_m_s: 1.0,
            planar: true,
        }
    }

    fn at(x: f64, y: f64, vx: f64) -> Neighbour {
        Neighbour {
            position: Vec3::new(x, y, 1.0),
            velocity: Vec3::new(vx, 0.0, 0.0),
            position_std_m: 0.01,
            blind_radius_m: 0.0,
        }
    }

    #[test]
    fn a_blind_obstacle_clears_the_space_it_may_have_drifted_into() {
        let me = at(0.0, 0.0, 0.0);
        let mut blind = at(1.2, 0.0, 0.0);
        // Seen: 1.2 m is outside its 0.46 m keep-out; approaching it is allowed.
        let c = constraints(&params(), &[Role::Streamed(me), Role::Obstacle(blind)]);
        assert!(c[0].iter().all(|k| k.bound < 0.0), "{c:?}");
        // Unseen long enough for a 1 m blind radius: the streamed drone is pushed away.
        blind.blind_radius_m = 1.0;
        let c = constraints(&params(), &[Role::Streamed(me), Role::Obstacle(blind)]);
        assert_eq!(c[0].len(), 1);
        assert!(
            c[0][0].bound > 0.0 && c[0][0].normal.x < 0.0,
            "{:?}",
            c[0][0]
        );
        let v = project(Vec3::new(0.3, 0.0, 0.0), &c[0], 1.0);
        assert!(v.x < 0.0, "moves away from the blind drone: {v}");
    }

    #[test]
    fn far_pairs_are_unconstrained() {
        let roles = [
            Role::Streamed(at(0.0, 0.0, 0.0)),
            Role::Streamed(at(3.0, 0.0, 0.0)),
        ];
        let c = constraints(&params(), &roles);
        assert!(c.iter().all(|c| c.is_empty()));
    }

    #[test]
    fn approach_is_slowed_near_the_keep_out_distance_and_split_between_the_pair() {
        // Gap 0.1 m beyond D = 0.4 + 3·0.02 = 0.46 m: approach ≤ min(0.1/0.5, √0.2) = 0.2 m/s.
        let roles = [
            Role::Streamed(at(0.0, 0.0, 0.0)),
            Role::Streamed(at(0.56, 0.0, 0.0)),
        ];
        let c = constraints(&params(), &roles);
        assert_eq!(c[0].len(), 1);
        assert!((c[0][0].normal - Vec3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((c[0][0].bound + 0.1).abs() < 1e-9, "{:?}", c[0][0]);
        // Drone 0 wants to fly at 0.5 m/s towards drone 1: it gets 0.1 m/s.
        let v = project(Vec3::new(0.5, 0.2, 0.0), &c[0], 1.0);
        assert!((v - Vec3::new(0.1, 0.2, 0.0)).norm() < 1e-9, "{v}");
        // Moving away is untouched.
        let v = project(Vec3::new(-0.5, 0.0, 0.0), &c[0], 1.0);
        assert_eq!(v, Vec3::new(-0.5, 0.0, 0.0));
    }

    #[test]
    fn a_pair_inside_its_distance_is_pushed_apart_and_an_obstacle_counts_fully() {
        // 0.26 m apart, D = 0.46: h = −0.2, each streamed drone must separate at ≥ 0.2 m/s.
        let roles = [
            Role::Streamed(at(0.0, 0.0, 0.0)),
            Role::Obstacle(at(0.26, 0.0, -0.1)),
        ];
        let c = constraints(&params(), &roles);
        assert!(c[1].is_empty(), "obstacles are not commanded");
        // Against an obstacle drifting towards it at 0.1 m/s: v·n ≥ 0.1 + 0.4.
        assert!((c[0][0].bound - 0.5).abs() < 1e-9, "{:?}", c[0][0]);
        let v = project(Vec3::zeros(), &c[0], 1.0);
        assert!((v - Vec3::new(-0.5, 0.0, 0.0)).norm() < 1e-9, "{v}");
    }

    #[test]
    fn uncertainty_widens_the_distance_and_planar_keeps_normals_horizontal() {
        let mut p = params();
        let mut a = at(0.0, 0.0, 0.0);
        let mut b = at(0.7, 0.0, 0.0);
        b.position.z = 1.5;
        assert!(constraints(&p, &[Role::Streamed(a), Role::Streamed(b)])[0][0].bound < 0.0);
        a.position_std_m = 0.1;
        b.position_std_m = 0.1;
        // D = 0.4 + 0.6 = 1.0 > 0.7: push apart, horizontally.
        let c = constraints(&p, &[Role::Streamed(a), Role::Streamed(b)]);
        assert!(c[0][0].bound > 0.0);
        assert_eq!(c[0][0].normal.z, 0.0);
        p.planar = false;
        let c = constraints(&p, &[Role::Streamed(a), Role::Streamed(b)]);
        assert!(c[0][0].normal.z < 0.0);
        // A landed drone right below a planar flyer pushes it aside, horizontally: nobody
        // hovers over a drone on the ground (or lands on it).
        p.planar = true;
        let mut below = at(0.1, 0.0, 0.0);
        below.position.z = 0.0;
        let c = constraints(
            &p,
            &[Role::Streamed(at(0.0, 0.0, 0.0)), Role::Obstacle(below)],
        );
        assert_eq!(c[0].len(), 1, "{:?}", c[0]);
        assert!(
            c[0][0].bound > 0.0 && c[0][0].normal.z == 0.0,
            "{:?}",
            c[0][0]
        );
        assert!(c[0][0].normal.x < 0.0, "{:?}", c[0][0]);
    }

    #[test]
    fn projection_respects_speed_and_several_neighbours() {
        let roles = [
            Role::Streamed(at(0.0, 0.0, 0.0)),
            Role::Obstacle(at(0.3, 0.0, 0.0)),
            Role::Obstacle(at(0.0, 0.3, 0.0)),
            Role::Ignored,
        ];
        let c = constraints(&params(), &roles);
        assert_eq!(c[0].len(), 2);
        let v = project(Vec3::new(2.0, 2.0, 0.0), &c[0], 1.0);
        assert!(v.norm() <= 1.0 + 1e-12);
        for k in &c[0] {
            assert!(k.violation(&v) < 1e-6, "{k:?} {v}");
        }
        assert!(v.x < 0.0 && v.y < 0.0, "{v}");
    }

    /// A tracker of "blind" (drone 0) and "flyer" (drone 1) fed 400 frames 10 ms apart, with
    /// the bodies `bodies(k)` lists in frame `k`.
    fn tracked(bodies: impl Fn(u64) -> Vec<(&'static str, Vec3)>) -> Tracker {
        use crate::mocap::{BodySample, MocapFrame};
        use crate::model::Quat;
        let mut tracker = Tracker::new(
            crate::station::tracker::test_config(),
            &["blind".to_string(), "flyer".to_string()],
        );
        for k in 0..400u64 {
            tracker.ingest(&MocapFrame {
                frame_number: k,
                source_time_s: None,
                received_at: Duration::from_millis(10 * k),
                bodies: bodies(k)
                    .into_iter()
                    .map(|(name, position)| BodySample {
                        name: name.into(),
                        id: None,
                        position,
                        orientation: Some(Quat::identity()),
                        tracked: true,
                    })
                    .collect(),
            });
        }
        tracker
    }

    /// A layer with a 0.4 m/s blind drift up to 2 m.
    fn layer() -> SeparationLayer {
        SeparationLayer {
            params: params(),
            enabled: true,
            blind_drift_m_s: 0.4,
            blind_radius_max_m: 2.0,
            lookahead: Duration::from_millis(10),
        }
    }

    /// "blind" flies along −x at 0.7 m/s for 1 s and is unseen from then on; "flyer" hovers
    /// `flyer_offset` m on the +x side of where "blind" was last seen (x = −0.693) and stays
    /// tracked, for 4 s. The tracker and a layer with a 0.4 m/s blind drift up to 2 m.
    fn blind_and_flyer(flyer_offset: f64) -> (Tracker, SeparationLayer) {
        let last_seen_x = -0.7 * 0.99;
        let tracker = tracked(|k| {
            let mut bodies = vec![("flyer", Vec3::new(last_seen_x + flyer_offset, 0.0, 1.0))];
            if k < 100 {
                bodies.push(("blind", Vec3::new(-0.7 * k as f64 * 0.01, 0.0, 1.0)));
            }
            bodies
        });
        (tracker, layer())
    }

    /// A drone that goes unseen while moving is avoided around where it was last seen, not
    /// around a point carried along its last velocity: it lands or holds blind, and may
    /// drift the other way (this is how a flocking neighbour met a drone that reappeared
    /// after landing blind for 2.9 s, 0.175 m away).
    #[test]
    fn a_blind_drone_is_avoided_around_its_last_known_position() {
        let (tracker, layer) = blind_and_flyer(1.0);
        // 3 s unseen: a 1.2 m blind radius around x = −0.69 reaches past the flyer at +0.31.
        let now = Duration::from_millis(3990);
        let c = layer.constraints(
            &tracker,
            &[DronePhase::Landing, DronePhase::Flocking],
            &[None, None],
            now,
        );
        assert!(c[0].is_empty(), "the landing drone is not commanded");
        assert_eq!(c[1].len(), 1, "{:?}", c[1]);
        let k = c[1][0];
        assert!(
            k.normal.x > 0.99,
            "pushed away from the last known position: {k:?}"
        );
        // Inside the keep-out (h < 0) against a blind drone taken as still: v·n ≥ −h/τ > 0.
        assert!(k.bound > 0.0, "{k:?}");
        let v = project(Vec3::new(-0.3, 0.0, 0.0), &c[1], 1.0);
        assert!(v.x > 0.0, "the flyer moves away from the blind drone: {v}");
    }

    /// A blind drone whose motors were stopped 0.51 s after its last pose drifted for 0.51 s
    /// at most: 3 s after its last pose its disc is 0.2 m wide, not 1.2 m, and a flyer 1.6 m
    /// from where it was last seen may still approach (this is how a 2 m disc around a drone
    /// lying on the ground pressed a flyer against the flock until it hit a neighbour).
    #[test]
    fn a_blind_drone_at_rest_drifts_no_more() {
        let (tracker, layer) = blind_and_flyer(1.6);
        let now = Duration::from_millis(3990);
        let phases = [DronePhase::Stopped, DronePhase::Flocking];
        let moving = layer.constraints(&tracker, &phases, &[None, None], now);
        assert!(moving[1][0].bound > 0.0, "{:?}", moving[1]);
        let rest = Some(Duration::from_millis(1500));
        let c = layer.constraints(&tracker, &phases, &[rest, None], now);
        assert_eq!(c[1].len(), 1, "{:?}", c[1]);
        assert!(c[1][0].bound < 0.0, "approach allowed: {:?}", c[1][0]);
        let v = project(Vec3::new(-0.3, 0.0, 0.0), &c[1], 1.0);
        assert!(v.x < 0.0, "the flyer may move towards it: {v}");
    }

    /// A drone on the ground does not move, whatever its (noisy) track says: the constraint
    /// against it does not follow its tracked velocity.
    #[test]
    fn a_drone_at_rest_is_avoided_as_still() {
        // Drone 0's track runs along −x at 0.5 m/s (say, mocap noise on a drone on the
        // ground); the flyer, 0.9 m on its +x side, streams towards it.
        let tracker = tracked(|k| {
            let x = -0.5 * k as f64 * 0.01;
            vec![
                ("blind", Vec3::new(x, 0.0, 0.0)),
                ("flyer", Vec3::new(x + 0.9, 0.0, 1.0)),
            ]
        });
        let now = Duration::from_millis(3990);
        let phases = [DronePhase::Landed, DronePhase::Flocking];
        let moving = layer().constraints(&tracker, &phases, &[None, None], now);
        let rest = Some(Duration::from_millis(3000));
        let still = layer().constraints(&tracker, &phases, &[rest, None], now);
        let (moving, still) = (moving[1][0], still[1][0]);
        assert!(moving.normal.x > 0.99 && still.normal.x > 0.99);
        // Against a drone moving away at 0.5 m/s the flyer may approach 0.5 m/s faster.
        assert!(
            (still.bound - moving.bound - 0.5).abs() < 0.03,
            "{still:?} {moving:?}"
        );
    }

    /// In planar flocking two flyers are kept apart horizontally: one that sagged 0.6 m below
    /// the other, 0.25 m to its side, is pushed aside before it climbs back into it (the
    /// distance in 3D, 0.65 m, looked safe).
    #[test]
    fn a_sagging_flyer_is_kept_clear_of_the_neighbour_above_it() {
        let mut low = at(0.25, 0.0, 0.0);
        low.position.z = 0.4;
        let roles = [Role::Streamed(at(0.0, 0.0, 0.0)), Role::Streamed(low)];
        let c = constraints(&params(), &roles);
        assert_eq!(c[1].len(), 1, "{:?}", c[1]);
        assert!(
            c[1][0].bound > 0.0 && c[1][0].normal.x > 0.99,
            "{:?}",
            c[1][0]
        );
        assert!(
            c[0][0].bound > 0.0 && c[0][0].normal.x < -0.99,
            "{:?}",
            c[0][0]
        );
    }
}
