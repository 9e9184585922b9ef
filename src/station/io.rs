//! The core's inputs, outputs and recorded events (all serde, so drivers can record and
//! replay them).
//!
//! Contract for drivers: call `Station::step(now, inputs)` with non-decreasing `now`; send
//! every packet of the returned [`StationOutputs::packets`] (in order, on its `radio`), and
//! pass what became of each one (by [`ScheduledPacket::id`]) in the next step's
//! [`StationInputs::outcomes`]. Call again no later than [`StationOutputs::next_deadline`]
//! (earlier is fine: mocap frames, outcomes and operator commands may arrive any time).
//! Stop when [`StationOutputs::finished`] is true. A station of a swarm of several also
//! publishes every message of [`StationOutputs::swarm`] on its bus and passes everything the
//! bus received in the next step's [`StationInputs::swarm`], stamped with the station time
//! it was received.

use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::flocking::{RobotInput, RobotPlan, RobotStatus};
use crate::model::MocapFrame;
use crate::model::SendOutcome;
use crate::model::{DroneIndex, FullStateSetpoint, Vec3};
use crate::station::flight::{DronePhase, SwarmPhase};
use crate::station::intent::Answer;
use crate::station::safety::{ClampReport, Failsafe};
use crate::station::scheduler::{ScheduledPacket, SchedulerStats};
use crate::station::swarm_member::RemoteStationStatus;
use crate::station::tracker::{RejectReason, TrackSnapshot, TrackerCounters};
use crate::swarm::messages::{ReceivedSwarmMessage, SwarmMessage};

/// An operator command (from `flockd ctl`, Ctrl-C, or a test).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OperatorCommand {
    /// Start the takeoff (when the config does not take off by itself).
    Takeoff,
    /// End the flight: every airborne drone lands.
    Land,
    /// Emergency stop every drone (latching in the firmware until reboot).
    EmergencyStop,
    /// Emit a [`StationEvent::Status`].
    Status,
}

/// What became of one sent packet, as recorded (mirrors `transport::SendOutcome`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum LinkOutcome {
    Acked {
        retries: u8,
        /// Downlink radio bytes carried by the ack.
        downlink: Option<Vec<u8>>,
    },
    NoAck,
    Broadcast,
    OverBudget,
    /// The transport returned an error (device gone, …); counted as no ack.
    Error {
        detail: String,
    },
}

impl From<&SendOutcome> for LinkOutcome {
    fn from(o: &SendOutcome) -> Self {
        match o {
            SendOutcome::Acked(ack) => LinkOutcome::Acked {
                retries: ack.retries,
                downlink: ack.downlink.clone(),
            },
            SendOutcome::NoAck => LinkOutcome::NoAck,
            SendOutcome::Broadcast => LinkOutcome::Broadcast,
            SendOutcome::OverBudget => LinkOutcome::OverBudget,
        }
    }
}

/// The outcome of one packet of the previous step.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PacketOutcome {
    pub packet_id: u64,
    pub outcome: LinkOutcome,
}

/// Everything that happened since the previous step.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StationInputs {
    pub mocap: Vec<MocapFrame>,
    pub outcomes: Vec<PacketOutcome>,
    pub commands: Vec<OperatorCommand>,
    /// Plans the driver's planner finished since the previous step, answering
    /// [`StationOutputs::plan_request`]s (see [`PlanRequest`]). Recordings keep only their
    /// request numbers: the planner is a deterministic function of its requests, so replay
    /// computes the answers again.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub plans: Vec<PlanAnswer>,
    /// What the other stations of the swarm sent (and joins and departures), in arrival
    /// order, each with the local time it arrived (`station::remote`). Always empty for a
    /// station alone.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub swarm: Vec<ReceivedSwarmMessage>,
}

/// What the core wants done now.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StationOutputs {
    /// Packets to send now, every radio, in priority order per radio.
    pub packets: Vec<ScheduledPacket>,
    pub events: Vec<StationEvent>,
    /// Call `step` again no later than this.
    #[serde(with = "crate::station::duration_secs")]
    pub next_deadline: Duration,
    /// The run is over (landed and disarmed, or emergency-stopped).
    pub finished: bool,
    /// A plan the core wants computed (at most one per step; see [`PlanRequest`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan_request: Option<PlanRequest>,
    /// Messages to publish to the swarm's other stations, in order (`station::swarm_member`);
    /// always empty for a station alone.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub swarm: Vec<SwarmMessage>,
}

/// One planning period the core asks its driver to compute.
///
/// The planner runs outside the core, on the driver's threads
/// (`station::planner::PlannerGlue::answer`), so setpoints and poses keep their rates while
/// it solves. The robots are predicted to `due`, the instant the plan takes effect: a plan
/// that arrives before `due` waits for it, one that arrives later is used from `due` (it is
/// counted as late), and one that is not back when the next request is made is dropped
/// (counted). Drivers answer every request, in order, with the same planner (its random
/// state advances once per request).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanRequest {
    /// Request number, 0, 1, … in order.
    pub id: u64,
    /// When the plan takes effect (station time).
    #[serde(with = "crate::station::duration_secs")]
    pub due: Duration,
    /// Every robot, in drone order, predicted to `due`.
    pub robots: Vec<RobotInput>,
}

/// A planner's answer to one [`PlanRequest`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanAnswer {
    /// The [`PlanRequest::id`] answered.
    pub request: u64,
    /// Planning periods the planner has computed, this one included.
    pub period: u64,
    /// The controller's short name (`mfa/flockd`, `vicsek`, …).
    pub controller: String,
    /// One plan per robot of the request, in its order.
    pub robots: Vec<RobotPlan>,
}

/// One robot in one planning period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanRecord {
    pub drone: DroneIndex,
    pub status: RobotStatus,
    pub position: Vec3,
    pub velocity: Vec3,
    pub plan: RobotPlan,
}

/// One setpoint as streamed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SetpointRecord {
    pub drone: DroneIndex,
    pub setpoint: FullStateSetpoint,
    pub clamped: ClampReport,
}

/// One radio's counters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RadioStatsRecord {
    pub radio: usize,
    pub budget_packets_per_s: f64,
    pub stats: SchedulerStats,
}

/// One drone in a status report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DroneStatus {
    pub drone: DroneIndex,
    pub name: String,
    pub phase: DronePhase,
    pub failsafe: Option<Failsafe>,
    pub position: Option<Vec3>,
    pub tracking_stale: bool,
    /// Fraction of unicasts acked over the run.
    pub link_quality: f64,
    pub protocol_version: Option<u8>,
}

/// The answer to [`OperatorCommand::Status`] (and the shape `flockd ctl status` prints).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StatusReport {
    pub t: f64,
    pub phase: SwarmPhase,
    pub drones: Vec<DroneStatus>,
    pub radios: Vec<RadioStatsRecord>,
    pub tracker: TrackerCounters,
    /// This station's name in its swarm (absent: a station alone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub station: Option<String>,
    /// The swarm's other stations and their drones, as last heard.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stations: Vec<RemoteStationStatus>,
}

/// A recorded event. `t` is station time in seconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum StationEvent {
    SwarmPhase {
        t: f64,
        from: Option<SwarmPhase>,
        to: SwarmPhase,
        reason: String,
    },
    DronePhase {
        t: f64,
        drone: DroneIndex,
        from: DronePhase,
        to: DronePhase,
        reason: String,
    },
    Failsafe {
        t: f64,
        drone: DroneIndex,
        failsafe: Failsafe,
        detail: String,
    },
    MocapRejected {
        t: f64,
        drone: DroneIndex,
        frame_number: u64,
        reason: RejectReason,
    },
    Tracker {
        t: f64,
        tracks: Vec<TrackSnapshot>,
    },
    Plan {
        t: f64,
        /// When the plan took effect (its request's due time), s; absent when the core
        /// planned inside its step (`StationOptions::plan_in_step`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        due: Option<f64>,
        period: u64,
        controller: String,
        robots: Vec<PlanRecord>,
    },
    Setpoints {
        t: f64,
        setpoints: Vec<SetpointRecord>,
    },
    Answer {
        t: f64,
        drone: DroneIndex,
        answer: Answer,
    },
    LinkStats {
        t: f64,
        radios: Vec<RadioStatsRecord>,
    },
    Operator {
        t: f64,
        command: OperatorCommand,
    },
    /// An intent the codec refused (never sent).
    EncodeError {
        t: f64,
        kind: String,
        error: String,
    },
    Status(StatusReport),
    /// A command another station of the swarm forwarded, obeyed here.
    SwarmCommand {
        t: f64,
        station: String,
        command: OperatorCommand,
        reason: String,
    },
    /// The swarm phase barrier opened by its timeout, without some stations.
    SwarmBarrier {
        t: f64,
        phase: SwarmPhase,
        detail: String,
    },
}
