//! This station as one member of a swarm of several stations (pure): what it tells the
//! others and what it learnt from them, for the core (`station::core`).
//!
//! Contract:
//! - Inputs: the received messages of a step ([`SwarmMember::ingest`]); forwarded commands
//!   come back for the core to obey (it obeys them like its own operator's, without
//!   forwarding them again).
//! - Outputs: [`SwarmMember::take_outbox`] — every `publish_hz` a `states` message (every
//!   own drone: tracked state, phase) and a `phase` message (swarm phase, readiness, drone
//!   counts); a `poses` message with the mocap bodies of the own drones of the last frame
//!   when `share_poses`; a `command` message for every operator command to forward (land,
//!   emergency stop, takeoff), at once. Messages carry the station time (`sent_at`) and a
//!   sequence number counting from 0.
//! - Readiness: the core says which phase it is ready for ([`SwarmMember::set_ready_for`])
//!   and asks the barrier ([`SwarmMember::may_enter`], `station::phase_barrier`).

use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::model::{DroneIndex, MocapFrame, Vec3};
use crate::station::config::SwarmSettings;
use crate::station::flight::{DronePhase, SwarmPhase};
use crate::station::phase_barrier::{BarrierState, PhaseBarrier};
use crate::station::remote::{ForwardedCommand, RemoteSwarm};
use crate::station::streamer::SetpointClock;
use crate::station::tracker::Tracker;
use crate::swarm::messages::{
    PoseSample, ReceivedSwarmMessage, RemoteDroneState, SwarmBody, SwarmCommand, SwarmMessage,
};

/// Another station in a status report (`flockd ctl status` shows the whole swarm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RemoteStationStatus {
    pub station: String,
    pub phase: Option<SwarmPhase>,
    pub ready_for: Option<SwarmPhase>,
    /// Seconds since it was last heard (local clock); `None`: never heard.
    pub silent_s: Option<f64>,
    /// Left or silent for longer than `stale_after_s`.
    pub gone: bool,
    pub drones: Vec<RemoteDroneStatus>,
}

/// One drone of another station in a status report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RemoteDroneStatus {
    pub name: String,
    pub phase: DronePhase,
    pub position: Vec3,
    pub stale: bool,
}

/// See the module docs.
#[derive(Debug, Clone)]
pub struct SwarmMember {
    settings: SwarmSettings,
    remote: RemoteSwarm,
    barrier: PhaseBarrier,
    publish_clock: SetpointClock,
    ready_for: Option<SwarmPhase>,
    next_seq: u64,
    outbox: Vec<SwarmMessage>,
    last_frame: Option<MocapFrame>,
}

impl SwarmMember {
    pub fn new(settings: &SwarmSettings) -> Self {
        let remote = RemoteSwarm::new(settings);
        Self {
            barrier: PhaseBarrier::new(
                crate::station::saturating_secs(settings.phase_timeout_s),
                remote.stale_after(),
            ),
            remote,
            publish_clock: SetpointClock::new(settings.publish_hz, Duration::ZERO),
            ready_for: None,
            next_seq: 0,
            outbox: Vec::new(),
            last_frame: None,
            settings: settings.clone(),
        }
    }

    pub fn remote(&self) -> &RemoteSwarm {
        &self.remote
    }

    /// Take this step's received messages; the commands to obey, in arrival order.
    pub fn ingest(&mut self, received: &[ReceivedSwarmMessage]) -> Vec<ForwardedCommand> {
        received
            .iter()
            .filter_map(|r| self.remote.ingest(r))
            .collect()
    }

    /// Keep the newest mocap frame for the next `poses` message.
    pub fn saw_frame(&mut self, frame: &MocapFrame) {
        if self.settings.share_poses {
            self.last_frame = Some(frame.clone());
        }
    }

    /// Tell every other station to obey `command`.
    pub fn forward(&mut self, now: Duration, command: SwarmCommand, reason: &str) {
        self.send(
            now,
            SwarmBody::Command {
                command,
                reason: reason.to_string(),
            },
        );
    }

    /// The next phase this station is ready for (`None`: not ready).
    pub fn set_ready_for(&mut self, phase: Option<SwarmPhase>) {
        self.ready_for = phase;
    }

    /// Whether the other stations let this one enter `target` now (see
    /// `station::phase_barrier`).
    pub fn may_enter(&mut self, now: Duration, target: SwarmPhase) -> BarrierState {
        self.barrier.open(now, target, self.remote.stations())
    }

    /// The periodic messages when they are due: `states`, `phase` and (`share_poses`)
    /// `poses`. `drones` names the own drones with their phases, in drone order.
    pub fn publish_due(
        &mut self,
        now: Duration,
        phase: SwarmPhase,
        drones: &[(&str, &str, DronePhase)],
        tracker: &Tracker,
    ) {
        if !self.publish_clock.tick(now) {
            return;
        }
        let states = drones
            .iter()
            .enumerate()
            .map(|(i, (name, _, drone_phase))| {
                let drone = DroneIndex(i);
                let state = tracker.state(drone);
                let stamp = tracker.track(drone).and_then(|t| t.last_sample());
                RemoteDroneState {
                    name: name.to_string(),
                    position: state.map_or(Vec3::zeros(), |s| s.position),
                    velocity: state.map_or(Vec3::zeros(), |s| s.velocity),
                    position_std_m: tracker
                        .estimate(drone, now)
                        .map_or(0.0, |e| e.position_std_m),
                    stamp: stamp.map_or(now, |t| t.min(now)).as_secs_f64(),
                    tracked: state.is_some() && !tracker.is_stale(drone, now),
                    airborne: drone_phase.is_airborne() || *drone_phase == DronePhase::Lost,
                    phase: *drone_phase,
                }
            })
            .collect::<Vec<_>>();
        let airborne = states.iter().filter(|s| s.airborne).count();
        self.send(now, SwarmBody::States { drones: states });
        self.send(
            now,
            SwarmBody::Phase {
                phase,
                ready_for: self.ready_for,
                drones: drones.len(),
                airborne,
            },
        );
        if let Some(frame) = self.last_frame.take() {
            let bodies = frame
                .bodies
                .iter()
                .filter(|b| drones.iter().any(|(_, body, _)| *body == b.name))
                .map(|b| PoseSample {
                    name: b.name.clone(),
                    position: b.position,
                    orientation: b.orientation.map(|q| {
                        let c = q.coords;
                        [c.x, c.y, c.z, c.w]
                    }),
                })
                .collect();
            self.send(
                now,
                SwarmBody::Poses {
                    frame_number: frame.frame_number,
                    bodies,
                },
            );
        }
    }

    /// Every other station this one had heard from is gone, and `land_when_alone` says to
    /// land then (see `SwarmSettings::land_when_alone`).
    pub fn lost_the_swarm(&self, now: Duration) -> bool {
        let stations = self.remote.stations();
        let stale_after = self.remote.stale_after();
        self.settings.land_when_alone
            && stations.iter().any(|s| s.last_heard.is_some())
            && stations
                .iter()
                .all(|s| s.last_heard.is_none() || s.is_gone(now, stale_after))
    }

    /// When the next periodic messages are due.
    pub fn next_due(&self) -> Duration {
        self.publish_clock.next_due()
    }

    fn send(&mut self, now: Duration, body: SwarmBody) {
        self.outbox.push(SwarmMessage {
            swarm: self.settings.name.clone(),
            station: self.settings.station.clone(),
            sent_at: now.as_secs_f64(),
            seq: self.next_seq,
            body,
        });
        self.next_seq += 1;
    }

    /// The messages to publish, oldest first.
    pub fn take_outbox(&mut self) -> Vec<SwarmMessage> {
        std::mem::take(&mut self.outbox)
    }

    /// The other stations, for a status report.
    pub fn status(&self, now: Duration) -> Vec<RemoteStationStatus> {
        let stale_after = self.remote.stale_after();
        self.remote
            .stations()
            .iter()
            .map(|s| RemoteStationStatus {
                station: s.name.clone(),
                phase: s.phase,
                ready_for: s.ready_for,
                silent_s: s.last_heard.map(|t| now.saturating_sub(t).as_secs_f64()),
                gone: s.is_gone(now, stale_after),
                drones: s
                    .drones
                    .iter()
                    .map(|d| RemoteDroneStatus {
                        name: d.state.name.clone(),
                        phase: d.state.phase,
                        position: d.state.position,
                        stale: !self.remote.is_fresh(s, d, now),
                    })
                    .collect(),
            })
            .collect()
    }
}
