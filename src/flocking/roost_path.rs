//! Moving roosts: where the flock is drawn to, as a function of mission time.
//!
//! Contract:
//! - [`RoostPath::at`] is a pure function of the mission time t (s, from the first planning
//!   period; negative t is treated as 0) and returns the roost position C_R(t) and its
//!   velocity Ċ_R(t) ([`RoostState`]).
//! - [`RoostPath::Fixed`]: C_R(t) = c, Ċ_R = 0 (the classic roost).
//! - [`RoostPath::Migration`]: C_R(t) = c₀ + v·t, a constant migration velocity.
//! - [`RoostPath::Waypoints`]: C_R starts at the first waypoint and moves along the polyline
//!   through the others at `speed_m_s`; after the last one it stays there (velocity 0), or,
//!   with `cyclic`, it returns to the first waypoint and starts again. Zero-length legs are
//!   skipped.
//! - Controllers receive the state through [`super::Controller::set_roost`] before a plan;
//!   MFA scores its predicted positions at t + τ against C_R(t) + Ċ_R·τ.
//! - [`RoostPath::new_waypoints`] rejects bad input (no points, a non-finite coordinate, a
//!   speed that is not a finite number > 0) with an error naming it.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::model::Vec3;

/// The roost at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RoostState {
    pub position: Vec3,
    pub velocity: Vec3,
}

impl RoostState {
    /// A roost at rest.
    pub fn fixed(position: Vec3) -> Self {
        Self {
            position,
            velocity: Vec3::zeros(),
        }
    }

    /// Where the roost will be after `seconds` at its current velocity.
    pub fn ahead(&self, seconds: f64) -> Vec3 {
        self.position + self.velocity * seconds
    }
}

/// Why a roost path is invalid.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RoostPathError {
    #[error("waypoints: at least one waypoint is needed")]
    NoWaypoints,
    #[error("waypoints[{index}] = {point:?}: every coordinate must be finite")]
    WaypointNotFinite { index: usize, point: [f64; 3] },
    #[error("speed_m_s = {0}: must be a finite speed > 0")]
    Speed(f64),
    #[error("migration_velocity = {0:?}: every component must be finite")]
    Velocity([f64; 3]),
}

/// The roost as a function of mission time.
#[derive(Debug, Clone, PartialEq)]
pub enum RoostPath {
    Fixed(Vec3),
    Migration {
        start: Vec3,
        velocity: Vec3,
    },
    Waypoints {
        points: Vec<Vec3>,
        speed_m_s: f64,
        cyclic: bool,
    },
}

fn finite(v: &Vec3) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl RoostPath {
    /// A constant migration velocity from `start`.
    pub fn new_migration(start: Vec3, velocity: Vec3) -> Result<Self, RoostPathError> {
        if !finite(&velocity) {
            return Err(RoostPathError::Velocity([
                velocity.x, velocity.y, velocity.z,
            ]));
        }
        Ok(Self::Migration { start, velocity })
    }

    /// A polyline through `points` at `speed_m_s`.
    pub fn new_waypoints(
        points: Vec<Vec3>,
        speed_m_s: f64,
        cyclic: bool,
    ) -> Result<Self, RoostPathError> {
        if points.is_empty() {
            return Err(RoostPathError::NoWaypoints);
        }
        if let Some((index, p)) = points.iter().enumerate().find(|(_, p)| !finite(p)) {
            return Err(RoostPathError::WaypointNotFinite {
                index,
                point: [p.x, p.y, p.z],
            });
        }
        if !(speed_m_s.is_finite() && speed_m_s > 0.0) {
            return Err(RoostPathError::Speed(speed_m_s));
        }
        Ok(Self::Waypoints {
            points,
            speed_m_s,
            cyclic,
        })
    }

    /// Whether the roost ever moves.
    pub fn moves(&self) -> bool {
        match self {
            Self::Fixed(_) => false,
            Self::Migration { velocity, .. } => velocity.norm() > 0.0,
            Self::Waypoints { points, .. } => points.windows(2).any(|w| w[0] != w[1]),
        }
    }

    /// C_R(t) and Ċ_R(t).
    pub fn at(&self, t: f64) -> RoostState {
        let t = if t.is_finite() { t.max(0.0) } else { 0.0 };
        match self {
            Self::Fixed(c) => RoostState::fixed(*c),
            Self::Migration { start, velocity } => RoostState {
                position: start + velocity * t,
                velocity: *velocity,
            },
            Self::Waypoints {
                points,
                speed_m_s,
                cyclic,
            } => along_polyline(points, *speed_m_s, *cyclic, t),
        }
    }
}

fn along_polyline(points: &[Vec3], speed: f64, cyclic: bool, t: f64) -> RoostState {
    let Some(&first) = points.first() else {
        return RoostState::fixed(Vec3::zeros());
    };
    let mut legs: Vec<(Vec3, Vec3)> = points.windows(2).map(|w| (w[0], w[1])).collect();
    if cyclic && points.len() > 1 {
        legs.push((points[points.len() - 1], first));
    }
    legs.retain(|(a, b)| (b - a).norm() > 0.0);
    let total: f64 = legs.iter().map(|(a, b)| (b - a).norm()).sum();
    if legs.is_empty() || total <= 0.0 {
        return RoostState::fixed(points[points.len() - 1]);
    }
    let mut s = speed * t;
    if cyclic {
        s %= total;
    } else if s >= total {
        return RoostState::fixed(points[points.len() - 1]);
    }
    for (a, b) in &legs {
        let length = (b - a).norm();
        if s < length {
            let direction = (b - a) / length;
            return RoostState {
                position: a + direction * s,
                velocity: direction * speed,
            };
        }
        s -= length;
    }
    // Rounding at the very end of a cyclic lap: the start of the first leg.
    let (a, b) = legs[0];
    RoostState {
        position: a,
        velocity: (b - a) / (b - a).norm() * speed,
    }
}

/// The `[flocking.mission]` table: a moving roost for `flockd sim` / `fly`. Either
/// `waypoints` (with `speed_m_s`, optional `cyclic`) or `migration_velocity` (from
/// `params.roost_center`); neither keeps the roost fixed.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MissionConfig {
    /// Roost waypoints, world frame (m).
    pub waypoints: Vec<[f64; 3]>,
    /// Roost speed along the waypoints (m/s).
    pub speed_m_s: Option<f64>,
    /// Go back to the first waypoint after the last and repeat.
    pub cyclic: bool,
    /// Constant roost velocity (m/s) instead of waypoints.
    pub migration_velocity: Option<[f64; 3]>,
}

/// Why a `[flocking.mission]` table is invalid (names the key).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MissionError {
    #[error("flocking.mission: give either waypoints or migration_velocity, not both")]
    Both,
    #[error("flocking.mission.speed_m_s: required with waypoints")]
    MissingSpeed,
    #[error("flocking.mission.{0}")]
    Path(RoostPathError),
}

impl MissionError {
    /// The config key the error is about.
    pub fn key_path(&self) -> &'static str {
        match self {
            Self::Both => "flocking.mission",
            Self::MissingSpeed | Self::Path(RoostPathError::Speed(_)) => {
                "flocking.mission.speed_m_s"
            }
            Self::Path(RoostPathError::Velocity(_)) => "flocking.mission.migration_velocity",
            Self::Path(_) => "flocking.mission.waypoints",
        }
    }
}

impl MissionConfig {
    /// The roost path this mission flies; `roost_center` is the fixed roost (and the start of
    /// a migration).
    pub fn roost_path(&self, roost_center: Vec3) -> Result<RoostPath, MissionError> {
        let to_vec = |p: &[f64; 3]| Vec3::new(p[0], p[1], p[2]);
        match (&self.migration_velocity, self.waypoints.is_empty()) {
            (Some(_), false) => Err(MissionError::Both),
            (Some(v), true) => {
                RoostPath::new_migration(roost_center, to_vec(v)).map_err(MissionError::Path)
            }
            (None, true) => Ok(RoostPath::Fixed(roost_center)),
            (None, false) => {
                let speed = self.speed_m_s.ok_or(MissionError::MissingSpeed)?;
                RoostPath::new_waypoints(
                    self.waypoints.iter().map(to_vec).collect(),
                    speed,
                    self.cyclic,
                )
                .map_err(MissionError::Path)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vec3 {
        Vec3::new(x, y, z)
    }

    #[test]
    fn fixed_and_migrating_roosts() {
        let fixed = RoostPath::Fixed(v(1.0, 2.0, 0.0));
        assert_eq!(fixed.at(17.0), RoostState::fixed(v(1.0, 2.0, 0.0)));
        assert!(!fixed.moves());
        let m = RoostPath::new_migration(v(1.0, 0.0, 0.0), v(0.5, -0.25, 0.0)).unwrap();
        let s = m.at(4.0);
        assert_eq!(s.position, v(3.0, -1.0, 0.0));
        assert_eq!(s.velocity, v(0.5, -0.25, 0.0));
        assert_eq!(m.at(-3.0).position, v(1.0, 0.0, 0.0));
        assert_eq!(s.ahead(2.0), v(4.0, -1.5, 0.0));
        assert!(m.moves());
    }

    #[test]
    fn waypoints_are_followed_at_the_speed_then_held() {
        let path = RoostPath::new_waypoints(
            vec![v(0.0, 0.0, 1.0), v(4.0, 0.0, 1.0), v(4.0, 3.0, 1.0)],
            0.5,
            false,
        )
        .unwrap();
        assert_eq!(path.at(0.0).position, v(0.0, 0.0, 1.0));
        let mid = path.at(4.0);
        assert!((mid.position - v(2.0, 0.0, 1.0)).norm() < 1e-12);
        assert!((mid.velocity - v(0.5, 0.0, 0.0)).norm() < 1e-12);
        let turn = path.at(10.0); // 5 m along: 1 m up the second leg
        assert!((turn.position - v(4.0, 1.0, 1.0)).norm() < 1e-12);
        assert!((turn.velocity - v(0.0, 0.5, 0.0)).norm() < 1e-12);
        let end = path.at(100.0);
        assert_eq!(end, RoostState::fixed(v(4.0, 3.0, 1.0)));
    }

    #[test]
    fn cyclic_waypoints_return_to_the_start() {
        let path =
            RoostPath::new_waypoints(vec![v(0.0, 0.0, 0.0), v(2.0, 0.0, 0.0)], 1.0, true).unwrap();
        // A lap is 4 m: at 5 s the roost is 1 m along the first leg again.
        assert!((path.at(5.0).position - v(1.0, 0.0, 0.0)).norm() < 1e-12);
        let back = path.at(3.0);
        assert!((back.position - v(1.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((back.velocity - v(-1.0, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn degenerate_paths_hold_still() {
        let one = RoostPath::new_waypoints(vec![v(1.0, 1.0, 1.0)], 1.0, true).unwrap();
        assert_eq!(one.at(9.0), RoostState::fixed(v(1.0, 1.0, 1.0)));
        assert!(!one.moves());
        let repeated =
            RoostPath::new_waypoints(vec![v(1.0, 0.0, 0.0), v(1.0, 0.0, 0.0)], 1.0, false).unwrap();
        assert_eq!(repeated.at(3.0).velocity, Vec3::zeros());
    }

    #[test]
    fn bad_paths_are_rejected_by_name() {
        assert_eq!(
            RoostPath::new_waypoints(vec![], 1.0, false),
            Err(RoostPathError::NoWaypoints)
        );
        assert!(matches!(
            RoostPath::new_waypoints(vec![v(0.0, 0.0, 0.0), v(f64::NAN, 0.0, 0.0)], 1.0, false),
            Err(RoostPathError::WaypointNotFinite { index: 1, .. })
        ));
        assert_eq!(
            RoostPath::new_waypoints(vec![v(0.0, 0.0, 0.0)], 0.0, false),
            Err(RoostPathError::Speed(0.0))
        );
        assert!(RoostPath::new_migration(Vec3::zeros(), v(f64::INFINITY, 0.0, 0.0)).is_err());
    }

    #[test]
    fn mission_tables_become_paths() {
        let c = v(0.0, 0.0, 1.0);
        assert_eq!(
            MissionConfig::default().roost_path(c),
            Ok(RoostPath::Fixed(c))
        );
        let migrate = MissionConfig {
            migration_velocity: Some([0.2, 0.0, 0.0]),
            ..MissionConfig::default()
        };
        assert_eq!(
            migrate.roost_path(c).unwrap().at(5.0).position,
            v(1.0, 0.0, 1.0)
        );
        let no_speed = MissionConfig {
            waypoints: vec![[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]],
            ..MissionConfig::default()
        };
        assert_eq!(no_speed.roost_path(c), Err(MissionError::MissingSpeed));
        let both = MissionConfig {
            migration_velocity: Some([0.2, 0.0, 0.0]),
            ..no_speed.clone()
        };
        assert_eq!(both.roost_path(c), Err(MissionError::Both));
        let bad_speed = MissionConfig {
            speed_m_s: Some(-1.0),
            ..no_speed
        };
        assert!(bad_speed
            .roost_path(c)
            .unwrap_err()
            .to_string()
            .contains("flocking.mission.speed_m_s"));
    }
}
