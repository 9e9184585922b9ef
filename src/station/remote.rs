//! The other stations of the swarm as this station sees them: their drones' last states,
//! their phases and readiness (pure; fed by `ReceivedSwarmMessage`s).
//!
//! Contract:
//! - Input: every [`ReceivedSwarmMessage`] in arrival order, with the local station time it
//!   arrived. Messages of another swarm or signed with this station's own name are ignored.
//!   Nothing here compares two machines' clocks: a state's age is the age the sender
//!   declared when it sent it (`sent_at − stamp`, its own clock) plus the local time since
//!   it arrived.
//! - A remote drone is **fresh** while its station has not left, its last state arrived
//!   within `stale_after_s` and its station still tracked it; otherwise it is **stale**.
//! - Planning ([`RemoteSwarm::planner_inputs`]): a fresh flocking drone is a
//!   `RobotStatus::Neighbour` predicted to the plan's due time at constant velocity
//!   (`p + v·age`, the age capped at `stale_after_s`); every other remote drone (stale,
//!   landing, on the ground, stopped) is a `RobotStatus::Obstacle` at its last known
//!   position, forever (a drone of a station that vanished is still where it was last
//!   seen, as far as anyone knows). In planar flocking both are placed at the flight height
//!   like this station's own obstacles.
//! - Separation ([`RemoteSwarm::separation_neighbours`]): every remote drone is an obstacle
//!   (its own station steers it; this one only keeps clear): a fresh one at its state
//!   predicted to `now + lookahead` with its velocity (zero once it is on the ground), a
//!   stale airborne one at its last known position with zero velocity and a blind radius
//!   growing with the time unseen exactly like a blind drone of this station
//!   (`station::separation`), a stale one that was on the ground without one.
//! - Order: stations in name order, drones in the order their station sends them, so the
//!   planner's robot order, and with it a run, is deterministic.

use std::time::Duration;

use crate::flocking::{RobotInput, RobotStatus};
use crate::model::Vec3;
use crate::station::config::SwarmSettings;
use crate::station::flight::{DronePhase, SwarmPhase};
use crate::station::separation::{Neighbour, SeparationLayer};
use crate::swarm::messages::{
    ReceivedSwarmMessage, RemoteDroneState, SwarmBody, SwarmCommand, SwarmMessage,
};

/// One drone of another station.
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteDrone {
    /// Its last state as its station sent it.
    pub state: RemoteDroneState,
    /// When that state arrived (local station time).
    pub received_at: Duration,
    /// How old the state was when it was sent, s (sender's clock: `sent_at − stamp`).
    pub age_at_send_s: f64,
}

impl RemoteDrone {
    /// Age of its last state at `now`, s (never negative).
    pub fn age_s(&self, now: Duration) -> f64 {
        now.saturating_sub(self.received_at).as_secs_f64() + self.age_at_send_s
    }

    /// Its state predicted to `at` at constant velocity, the age capped at `max_age_s`.
    pub fn predicted(&self, at: Duration, max_age_s: f64) -> (Vec3, Vec3) {
        let age = self.age_s(at).min(max_age_s);
        let s = &self.state;
        (s.position + s.velocity * age, s.velocity)
    }
}

/// Another station of the swarm.
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteStation {
    pub name: String,
    /// Last message from it (local time); `None` when only known from the config or a join.
    pub last_heard: Option<Duration>,
    /// The bus said it left (cleared when it is heard again).
    pub left: bool,
    pub phase: Option<SwarmPhase>,
    pub ready_for: Option<SwarmPhase>,
    /// Drones it flies and of those airborne, as it last said.
    pub drone_count: usize,
    pub airborne: usize,
    pub drones: Vec<RemoteDrone>,
}

impl RemoteStation {
    fn new(name: &str) -> Self {
        Self {
            name: name.to_string(),
            last_heard: None,
            left: false,
            phase: None,
            ready_for: None,
            drone_count: 0,
            airborne: 0,
            drones: Vec::new(),
        }
    }

    /// Its bus said it left, or it was heard once and has been silent for longer than
    /// `stale_after` (one never heard from is not gone: it may still come).
    pub fn is_gone(&self, now: Duration, stale_after: Duration) -> bool {
        self.left
            || self
                .last_heard
                .is_some_and(|t| now.saturating_sub(t) > stale_after)
    }
}

/// A command another station forwarded, to be obeyed here.
#[derive(Debug, Clone, PartialEq)]
pub struct ForwardedCommand {
    pub station: String,
    pub command: SwarmCommand,
    pub reason: String,
}

/// Every other station of the swarm. See the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteSwarm {
    swarm: String,
    own_station: String,
    stale_after: Duration,
    stale_after_s: f64,
    /// In name order.
    stations: Vec<RemoteStation>,
}

impl RemoteSwarm {
    pub fn new(settings: &SwarmSettings) -> Self {
        let mut swarm = Self {
            swarm: settings.name.clone(),
            own_station: settings.station.clone(),
            stale_after: crate::station::saturating_secs(settings.stale_after_s),
            stale_after_s: settings.stale_after_s,
            stations: Vec::new(),
        };
        for name in &settings.stations {
            if *name != settings.station {
                swarm.station_mut(name);
            }
        }
        swarm
    }

    pub fn stale_after(&self) -> Duration {
        self.stale_after
    }

    /// The other stations, in name order.
    pub fn stations(&self) -> &[RemoteStation] {
        &self.stations
    }

    /// Every remote drone with its station, stations in name order.
    pub fn drones(&self) -> impl Iterator<Item = (&RemoteStation, &RemoteDrone)> {
        self.stations
            .iter()
            .flat_map(|s| s.drones.iter().map(move |d| (s, d)))
    }

    /// Number of remote drones.
    pub fn drone_count(&self) -> usize {
        self.stations.iter().map(|s| s.drones.len()).sum()
    }

    fn station_mut(&mut self, name: &str) -> &mut RemoteStation {
        let at = match self
            .stations
            .binary_search_by(|s| s.name.as_str().cmp(name))
        {
            Ok(i) => i,
            Err(i) => {
                self.stations.insert(i, RemoteStation::new(name));
                i
            }
        };
        &mut self.stations[at]
    }

    /// Take one received message; a forwarded command is returned for the core to obey.
    pub fn ingest(&mut self, received: &ReceivedSwarmMessage) -> Option<ForwardedCommand> {
        match received {
            ReceivedSwarmMessage::Joined { station, .. } => {
                if *station != self.own_station {
                    self.station_mut(station);
                }
                None
            }
            ReceivedSwarmMessage::Left { station, .. } => {
                if *station != self.own_station {
                    self.station_mut(station).left = true;
                }
                None
            }
            ReceivedSwarmMessage::Message {
                received_at,
                message,
            } => self.ingest_message(*received_at, message),
        }
    }

    fn ingest_message(
        &mut self,
        received_at: Duration,
        message: &SwarmMessage,
    ) -> Option<ForwardedCommand> {
        if message.swarm != self.swarm || message.station == self.own_station {
            return None;
        }
        let station = self.station_mut(&message.station);
        station.last_heard = Some(received_at);
        station.left = false;
        match &message.body {
            SwarmBody::States { drones } => {
                station.drones = drones
                    .iter()
                    .map(|state| RemoteDrone {
                        state: state.clone(),
                        received_at,
                        age_at_send_s: finite_non_negative(message.sent_at - state.stamp),
                    })
                    .collect();
                None
            }
            SwarmBody::Phase {
                phase,
                ready_for,
                drones,
                airborne,
            } => {
                station.phase = Some(*phase);
                station.ready_for = *ready_for;
                station.drone_count = *drones;
                station.airborne = *airborne;
                None
            }
            SwarmBody::Poses { .. } => None,
            SwarmBody::Command { command, reason } => Some(ForwardedCommand {
                station: message.station.clone(),
                command: *command,
                reason: reason.clone(),
            }),
        }
    }

    /// Whether a remote drone is fresh at `now` (see the module docs).
    pub fn is_fresh(&self, station: &RemoteStation, drone: &RemoteDrone, now: Duration) -> bool {
        !station.left && drone.state.tracked && drone.age_s(now) <= self.stale_after_s
    }

    /// The remote drones as planner robots for a plan due at `due` (module docs). `height`:
    /// planar flocking's flight height.
    pub fn planner_inputs(&self, due: Duration, height: Option<f64>) -> Vec<RobotInput> {
        self.drones()
            .map(|(station, drone)| {
                let flocking = drone.state.phase == DronePhase::Flocking;
                let (mut position, mut velocity, status) =
                    if flocking && self.is_fresh(station, drone, due) {
                        let (p, v) = drone.predicted(due, self.stale_after_s);
                        (p, v, RobotStatus::Neighbour)
                    } else {
                        (drone.state.position, Vec3::zeros(), RobotStatus::Obstacle)
                    };
                if let Some(h) = height {
                    position.z = h;
                    velocity.z = 0.0;
                }
                RobotInput {
                    position,
                    velocity,
                    status,
                }
            })
            .collect()
    }

    /// The remote drones as obstacles to keep clear of at `now` (module docs).
    pub fn separation_neighbours(&self, layer: &SeparationLayer, now: Duration) -> Vec<Neighbour> {
        let at = now + layer.lookahead();
        self.drones()
            .map(|(station, drone)| {
                let s = &drone.state;
                let position_std_m = s.position_std_m.min(SeparationLayer::MAX_STD_M);
                if self.is_fresh(station, drone, now) {
                    let (position, velocity) = drone.predicted(at, self.stale_after_s);
                    Neighbour {
                        position: if s.airborne { position } else { s.position },
                        velocity: if s.airborne { velocity } else { Vec3::zeros() },
                        position_std_m,
                        blind_radius_m: 0.0,
                    }
                } else {
                    Neighbour {
                        position: s.position,
                        velocity: Vec3::zeros(),
                        position_std_m,
                        blind_radius_m: if s.airborne {
                            layer.blind_radius_m(drone.age_s(now))
                        } else {
                            0.0
                        },
                    }
                }
            })
            .collect()
    }
}

fn finite_non_negative(v: f64) -> f64 {
    if v.is_finite() {
        v.max(0.0)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> SwarmSettings {
        SwarmSettings {
            name: "lab".into(),
            station: "a".into(),
            stations: vec!["a".into(), "c".into()],
            stale_after_s: 0.5,
            phase_timeout_s: 10.0,
            publish_hz: 20.0,
            share_poses: false,
            land_when_alone: true,
        }
    }

    fn states(station: &str, sent_at: f64, drones: Vec<RemoteDroneState>) -> SwarmMessage {
        SwarmMessage {
            swarm: "lab".into(),
            station: station.into(),
            sent_at,
            seq: 0,
            body: SwarmBody::States { drones },
        }
    }

    fn flyer(name: &str, x: f64, vx: f64, stamp: f64) -> RemoteDroneState {
        RemoteDroneState {
            name: name.into(),
            position: Vec3::new(x, 0.0, 1.0),
            velocity: Vec3::new(vx, 0.0, 0.0),
            position_std_m: 0.01,
            stamp,
            tracked: true,
            airborne: true,
            phase: DronePhase::Flocking,
        }
    }

    fn at(ms: u64, message: SwarmMessage) -> ReceivedSwarmMessage {
        ReceivedSwarmMessage::Message {
            received_at: Duration::from_millis(ms),
            message,
        }
    }

    #[test]
    fn a_remote_flyer_is_a_neighbour_predicted_to_the_due_time() {
        let mut swarm = RemoteSwarm::new(&settings());
        // Sent 50 ms after its pose was measured (sender clock), received at local 1.0 s.
        swarm.ingest(&at(
            1000,
            states("b", 20.05, vec![flyer("b1", 2.0, 0.5, 20.0)]),
        ));
        let robots = swarm.planner_inputs(Duration::from_millis(1150), None);
        assert_eq!(robots.len(), 1);
        assert_eq!(robots[0].status, RobotStatus::Neighbour);
        // Age at the due time: 0.05 s at send + 0.15 s since arrival = 0.2 s at 0.5 m/s.
        assert!((robots[0].position.x - 2.1).abs() < 1e-9, "{:?}", robots[0]);
        assert_eq!(robots[0].velocity, Vec3::new(0.5, 0.0, 0.0));
        // Planar: at the flight height.
        let planar = swarm.planner_inputs(Duration::from_millis(1150), Some(1.5));
        assert_eq!(planar[0].position.z, 1.5);
    }

    #[test]
    fn a_stale_or_departed_drone_is_an_obstacle_where_it_was_last_seen() {
        let mut swarm = RemoteSwarm::new(&settings());
        swarm.ingest(&at(
            1000,
            states("b", 20.0, vec![flyer("b1", 2.0, 0.5, 20.0)]),
        ));
        // 0.6 s later: stale (0.5 s), held at its last position with no velocity.
        let robots = swarm.planner_inputs(Duration::from_millis(1600), None);
        assert_eq!(robots[0].status, RobotStatus::Obstacle);
        assert_eq!(robots[0].position, Vec3::new(2.0, 0.0, 1.0));
        assert_eq!(robots[0].velocity, Vec3::zeros());
        // Fresh again, then its station leaves: an obstacle at once.
        swarm.ingest(&at(
            1700,
            states("b", 20.7, vec![flyer("b1", 2.3, 0.5, 20.7)]),
        ));
        assert_eq!(
            swarm.planner_inputs(Duration::from_millis(1710), None)[0].status,
            RobotStatus::Neighbour
        );
        swarm.ingest(&ReceivedSwarmMessage::Left {
            received_at: Duration::from_millis(1720),
            station: "b".into(),
        });
        let robots = swarm.planner_inputs(Duration::from_millis(1730), None);
        assert_eq!(robots[0].status, RobotStatus::Obstacle);
        assert_eq!(robots[0].position, Vec3::new(2.3, 0.0, 1.0));
    }

    #[test]
    fn other_swarms_and_own_echoes_are_ignored_and_stations_sort_by_name() {
        let mut swarm = RemoteSwarm::new(&settings());
        let mut other = states("z", 1.0, vec![flyer("z1", 0.0, 0.0, 1.0)]);
        other.swarm = "elsewhere".into();
        swarm.ingest(&at(10, other));
        swarm.ingest(&at(10, states("a", 1.0, vec![flyer("a1", 0.0, 0.0, 1.0)])));
        swarm.ingest(&at(10, states("d", 1.0, vec![flyer("d1", 4.0, 0.0, 1.0)])));
        swarm.ingest(&at(10, states("b", 1.0, vec![flyer("b1", 2.0, 0.0, 1.0)])));
        let names: Vec<&str> = swarm.stations().iter().map(|s| s.name.as_str()).collect();
        // `c` is expected by the config, `a` is this station.
        assert_eq!(names, vec!["b", "c", "d"]);
        let drones: Vec<&str> = swarm.drones().map(|(_, d)| d.state.name.as_str()).collect();
        assert_eq!(drones, vec!["b1", "d1"]);
    }

    #[test]
    fn a_stale_flyer_is_kept_clear_of_with_a_growing_blind_radius() {
        let config = crate::config::FlockdConfig::default_config()
            .unwrap()
            .station_config()
            .unwrap();
        let layer = SeparationLayer::from_config(&config, false);
        let mut swarm = RemoteSwarm::new(&settings());
        swarm.ingest(&at(
            1000,
            states("b", 20.0, vec![flyer("b1", 2.0, 0.5, 20.0)]),
        ));
        let fresh = swarm.separation_neighbours(&layer, Duration::from_millis(1100));
        assert_eq!(fresh[0].blind_radius_m, 0.0);
        assert!(fresh[0].position.x > 2.0);
        let stale = swarm.separation_neighbours(&layer, Duration::from_millis(2000));
        assert_eq!(stale[0].position, Vec3::new(2.0, 0.0, 1.0));
        assert_eq!(stale[0].velocity, Vec3::zeros());
        assert_eq!(stale[0].blind_radius_m, layer.blind_radius_m(1.0));
        assert!(stale[0].blind_radius_m > 0.0);
    }
}
