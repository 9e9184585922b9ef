//! `Station`: the pure core every driver steps. See `station::io` for the driver contract
//! and `station::flight` for the phases.
//!
//! One step, in order: operator commands; outcomes of the previous step's packets (acks,
//! answers in ack payloads, no-acks → link health); mocap frames → tracker; per-drone
//! procedures and failsafes; crash detection (`station::crash`: the drone's own e-stop);
//! the swarm phase; planning (every period while flocking); setpoints (at the setpoint
//! rate: separation constraints from `station::separation`, shaped feasible by
//! `station::streamer::SetpointShaper`, latest-wins slots); poses (at the pose rate, each
//! accepted mocap sample forwarded once — filtered or measured per `tracking.forward_filtered`
//! — never an old one again while the body is unseen, so the drone's own estimator predicts
//! on its IMU rather than being pulled towards a stale position); the e-stop keep-alive; status records; then each radio's scheduler picks
//! what fits in its budget now.
//!
//! Planning is asked for, not done here: at each planning tick while flocking the core emits
//! a [`PlanRequest`] due `rates.plan_lead_ms` later, with every robot predicted to that
//! instant, and applies the driver's [`PlanAnswer`] from the due time (see
//! `station::planner` for who computes it). A request still unanswered at the next tick is
//! dropped and counted ([`PlanningCounters`]); an answer after its due time is applied from
//! the due time and counted as late. Until a plan takes effect each drone keeps following
//! its current plan segment, which reaches 1.5 periods ahead.
//!
//! Trajectory mode (`[streaming] mode = "trajectory"`): no full-state setpoints. Right after
//! each plan every flocking drone's plan is shaped over the coming period under the same
//! separation constraints and limits and sent as one linear high-level go-to at command
//! priority (`station::trajectory`); a go-to that is not acked is taken back from the
//! station's replica of what the drone flies. At the setpoint rate the shaped samples are
//! recorded as `Setpoints` events (what each drone should be flying), and the radios pace
//! their poses at the rate left after one go-to per drone per period
//! (`RatesConfig::plan_for`).
//!
//! Planner input: a flocking drone enters the planner with the **reference** state it is
//! tracking (its last streamed setpoint carried forward to the planning instant, else the
//! sampled plan), and the next plan continues from it, so setpoints are continuous; when the tracked position is more than `REFERENCE_RESET_M` away from the
//! reference, the tracked state replaces it. Feeding the tracked velocity back every period
//! makes the flock oscillate: it lags the reference by the controller's response (measured
//! on the default 10-drone flight at 30 s: D_v^nb 0.88 m/s with tracked states, 0.00 m/s with
//! reference states, tracking error 0.10 m vs 0.005 m rms). Obstacles enter at their
//! tracked positions.

use std::collections::HashMap;
use std::time::Duration;

use firmware_protocol::wire::trajectory_memory::MEMORY_TYPE_TRAJECTORY;
use firmware_protocol::wire::{Uplink, UplinkKind};

use crate::flocking::{RobotInput, RobotStatus};
use crate::model::{DroneIndex, Vec3};
use crate::station::config::{StationConfig, StreamingMode, TrajectoryCommand};
use crate::station::crash::{CrashDetector, CrashLimits};
use crate::station::evidence::{
    enough_airborne, takeoff_verdict, touchdown_verdict, Evidence, FlightOutcome, TakeoffVerdict,
    Touchdown, TouchdownVerdict,
};
use crate::station::flight::{
    disarming, landing, memory_info_step, setup_after_pose, setup_before_pose, stopping,
    DronePhase, Procedure, ProcedureStatus, SwarmPhase,
};
use crate::station::intent::{Answer, Intent};
use crate::station::io::{
    DroneStatus, LinkOutcome, OperatorCommand, PlanAnswer, PlanRecord, PlanRequest,
    RadioStatsRecord, SetpointRecord, StationEvent, StationInputs, StationOutputs, StatusReport,
};
use crate::station::onboard_piece::SLOTS_LEN;
use crate::station::packets;
use crate::station::phase_barrier::BarrierState;
use crate::station::planner::PlannerGlue;
use crate::station::safety::{Failsafe, Limits, LinkHealth};
use crate::station::saturating_secs;
use crate::station::scheduler::{PoseItem, Priority, RadioScheduler};
use crate::station::separation::{Neighbour, SeparationLayer, VelocityConstraint};
use crate::station::streamer::{PlanSegment, SetpointClock, SetpointShaper, StreamerConfig};
use crate::station::swarm_member::SwarmMember;
use crate::station::tracker::{Tracker, TrackerConfig};
use crate::station::trajectory::TrajectoryStreamer;
use crate::swarm::messages::ReceivedSwarmMessage;
use crate::swarm::messages::SwarmCommand;

/// Minimum CRTP protocol version (supervisor port 9).
pub const MIN_PROTOCOL_VERSION: u8 = 12;
/// Time between the last estimator reset (just before arming) and the takeoff, so the
/// onboard estimator has converged on the mocap poses (cflib waits for the Kalman variance
/// to settle for the same reason): the HL takeoff starts from the estimated position.
pub const ESTIMATOR_SETTLE: Duration = Duration::from_millis(1000);
/// Extra time after the HL takeoff duration before flocking starts.
pub const TAKEOFF_SETTLE: Duration = Duration::from_millis(800);
/// A landing drone whose fresh pose is below this height (m) once the land duration passed
/// is landed (see `station::evidence`).
pub const LANDED_HEIGHT_M: f64 = 0.12;
/// A lost drone is offered a landing this often.
pub const LOST_RETRY: Duration = Duration::from_millis(500);
/// How far the reference may drift from the tracked position before it is reset, m.
pub const REFERENCE_RESET_M: f64 = 0.3;
/// Margin around the geofence before a tracked drone counts as a breach, m.
pub const GEOFENCE_BREACH_MARGIN_M: f64 = 0.2;
/// Margin around the geofence for plausible mocap samples, m.
pub const PLAUSIBLE_MARGIN_M: f64 = 2.0;
/// Upper bound on the time between two steps the core asks for.
pub const MAX_STEP: Duration = Duration::from_millis(10);

/// Driver-level options that are not part of the config file.
#[derive(Debug, Clone, PartialEq)]
pub struct StationOptions {
    /// Take off as soon as every drone is armed (else wait for `OperatorCommand::Takeoff`).
    pub auto_takeoff: bool,
    /// Record one `Setpoints` event per setpoint tick.
    pub record_setpoints: bool,
    /// Plan inside the step, at the planning tick, with no lead (the core keeps its own
    /// planner and emits no [`PlanRequest`]): how the core planned before the planner moved
    /// beside the flight loop. Replay uses it for such recordings; `fly --planner in-step`
    /// measures against it.
    pub plan_in_step: bool,
}

impl Default for StationOptions {
    fn default() -> Self {
        Self {
            auto_takeoff: true,
            record_setpoints: true,
            plan_in_step: false,
        }
    }
}

/// Why the core could not be built.
#[derive(Debug, thiserror::Error)]
pub enum StationError {
    #[error("flocking: {0}")]
    Flocking(#[from] crate::flocking::ParamError),
    #[error("drones[{drone}]: radio {radio} is not configured")]
    NoRadio { drone: usize, radio: usize },
}

#[derive(Debug, Clone)]
struct Drone {
    name: String,
    radio: usize,
    address: [u8; 5],
    initial_position: Vec3,
    phase: DronePhase,
    procedure: Option<Procedure>,
    /// Setup: false until the pose wait is over.
    setup_tracked: bool,
    protocol_version: Option<u8>,
    /// Polynomial trajectory mode: the id of the drone's trajectory memory, from its memory
    /// list (setup); `None` until found (a drone without one never flies).
    trajectory_memory: Option<u8>,
    /// How many memories the drone lists (its answer during setup).
    memory_count: Option<u8>,
    link: LinkHealth,
    reference: PlanSegment,
    hold_until: Option<Duration>,
    landing_since: Option<Duration>,
    failsafe: Option<Failsafe>,
    last_lost_attempt: Option<Duration>,
    armed_at: Option<Duration>,
    /// Told to take off.
    took_off: bool,
    /// Takeoff not verified: excluded from the flight.
    excluded: bool,
    /// The land was sent once more because the drone stayed in the air.
    land_retried: bool,
    /// Its motors were stopped without a fresh pose.
    stopped_blind: bool,
    /// The tracker sample last forwarded to the drone (each sample is forwarded once).
    forwarded_sample: Option<Duration>,
    /// It had no fresh pose while landing, so its land is flown on its onboard estimate to
    /// the end: no pose is forwarded to it again and it is stopped as a blind landing is
    /// (see [`Station::landing_step`]).
    landing_on_estimate: bool,
    /// Since when the drone is at rest (on the ground or motors stopped; `None` while it
    /// may move: see [`may_move`]). The separation layer stops growing its blind radius then.
    at_rest_since: Option<Duration>,
}

/// A drone in this phase may be moving: it flies, lands, is being stopped, or is lost (its
/// own firmware decides).
fn may_move(phase: DronePhase) -> bool {
    phase.is_airborne() || phase == DronePhase::Lost
}

/// What became of the plans the core asked for.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct PlanningCounters {
    /// Requests made.
    pub requested: u64,
    /// Plans applied.
    pub applied: u64,
    /// Of those, answered after their due time (applied from the due time).
    pub late: u64,
    /// Requests not answered before the next one (or before flocking ended).
    pub dropped: u64,
}

/// A request not yet applied, and its answer once it is back.
#[derive(Debug, Clone)]
struct PendingPlan {
    request: PlanRequest,
    answer: Option<(Duration, PlanAnswer)>,
}

#[derive(Debug, Clone)]
struct InFlight {
    radio: usize,
    priority: Priority,
    unicast_to: Option<DroneIndex>,
    kind: UplinkKind,
}

/// The station core. See the module docs.
pub struct Station {
    config: StationConfig,
    options: StationOptions,
    drones: Vec<Drone>,
    radios: Vec<RadioScheduler>,
    tracker: Tracker,
    /// Planning period (from the controller or `rates.planning_hz`).
    plan_period: Duration,
    /// How far ahead of its tick a plan is due.
    plan_lead: Duration,
    next_plan_request: u64,
    pending_plan: Option<PendingPlan>,
    plan_request: Option<PlanRequest>,
    /// [`StationOptions::plan_in_step`]: the core's own planner.
    in_step_planner: Option<PlannerGlue>,
    planning: PlanningCounters,
    streamer: StreamerConfig,
    shaper: SetpointShaper,
    /// Trajectory mode: the go-tos built from the plans (unused when streaming).
    trajectory: TrajectoryStreamer,
    separation: SeparationLayer,
    crash: CrashDetector,
    limits: Limits,
    phase: SwarmPhase,
    phase_since: Duration,
    phases_reached: Vec<SwarmPhase>,
    takeoff_requested: bool,
    flock_since: Option<Duration>,
    plan_clock: SetpointClock,
    setpoint_clock: SetpointClock,
    pose_clock: SetpointClock,
    status_clock: SetpointClock,
    keepalive_clock: Option<SetpointClock>,
    in_flight: HashMap<u64, InFlight>,
    next_packet_id: u64,
    events: Vec<StationEvent>,
    finished: bool,
    started: bool,
    /// This station's part in a swarm of several (`None`: it flies alone).
    swarm: Option<SwarmMember>,
    /// The takeoff was verified and enough drones are airborne: flocking may begin once
    /// the other stations are ready (`station::phase_barrier`).
    takeoff_verified: bool,
}

impl std::fmt::Debug for Station {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Station")
            .field("phase", &self.phase)
            .field("drones", &self.drones.len())
            .field("radios", &self.radios.len())
            .finish()
    }
}

fn secs(t: Duration) -> f64 {
    t.as_secs_f64()
}

impl Station {
    /// Build the core (see [`StationConfig`]; the config module builds one from a file).
    pub fn new(config: &StationConfig, options: StationOptions) -> Result<Self, StationError> {
        let mut drones = Vec::with_capacity(config.drones.len());
        for (i, d) in config.drones.iter().enumerate() {
            if d.radio >= config.radios.len() {
                return Err(StationError::NoRadio {
                    drone: i,
                    radio: d.radio,
                });
            }
            let p0 = d.initial_position;
            drones.push(Drone {
                name: d.name.clone(),
                radio: d.radio,
                address: d.address.0,
                initial_position: p0,
                phase: DronePhase::Connecting,
                procedure: None,
                setup_tracked: false,
                protocol_version: None,
                trajectory_memory: None,
                memory_count: None,
                link: LinkHealth::default(),
                reference: PlanSegment::hold(Duration::ZERO, p0),
                hold_until: None,
                landing_since: None,
                failsafe: None,
                last_lost_attempt: None,
                armed_at: None,
                took_off: false,
                excluded: false,
                land_retried: false,
                stopped_blind: false,
                landing_on_estimate: false,
                forwarded_sample: None,
                at_rest_since: Some(Duration::ZERO),
            });
        }
        let radios = config
            .radios
            .iter()
            .enumerate()
            .map(|(r, rc)| {
                let members: Vec<_> = drones
                    .iter()
                    .enumerate()
                    .filter(|(_, d)| d.radio == r)
                    .map(|(i, d)| (DroneIndex(i), d.address))
                    .collect();
                let plan = config.rates.plan_for(
                    &config.streaming,
                    members.len(),
                    rc.budget_packets_per_s,
                );
                RadioScheduler::new(r, rc.budget_packets_per_s, members, packets::encode_poses)
                    .paced(plan.setpoint_hz, plan.pose_hz)
            })
            .collect();
        let g = &config.geofence;
        let limits = Limits {
            geofence_min: g.min_vec(),
            geofence_max: g.max_vec(),
            max_speed: config.limits.max_speed_m_s,
            max_acceleration: config.limits.max_acceleration_m_s2,
        };
        let margin = Vec3::repeat(PLAUSIBLE_MARGIN_M);
        let tracker = Tracker::new(
            TrackerConfig {
                stale_after: saturating_secs(config.failsafe.tracking_stale_s),
                max_jump_m: config.failsafe.max_pose_jump_m,
                plausible_min: limits.geofence_min - margin,
                plausible_max: limits.geofence_max + margin,
                position_noise_m: config.tracking.position_noise(),
                acceleration_noise_m_s2: config.tracking.acceleration_noise_m_s2,
            },
            &config
                .drones
                .iter()
                .map(|d| d.mocap_body.clone())
                .collect::<Vec<_>>(),
        );
        let flocking = &config.flocking;
        // Built once here so a bad flocking config fails now; drivers build their own.
        let own_planner = Self::build_planner(config)?;
        let plan_period = own_planner.period();
        let in_step_planner = options.plan_in_step.then_some(own_planner);
        let streamer = StreamerConfig {
            planar: flocking.dims == 2,
            height: config.flight.height_m,
            yaw: config.flight.yaw_rad,
            limits: limits.clone(),
        };
        let plan_clock = SetpointClock::new(1.0 / plan_period.as_secs_f64(), Duration::ZERO);
        // At most half a period ahead: the current segment reaches 1.5 periods.
        let plan_lead = if options.plan_in_step {
            Duration::ZERO
        } else {
            crate::model::saturating_millis(config.rates.plan_lead_ms).min(plan_period / 2)
        };
        Ok(Self {
            options,
            drones,
            radios,
            tracker,
            plan_period,
            plan_lead,
            next_plan_request: 0,
            pending_plan: None,
            plan_request: None,
            in_step_planner,
            planning: PlanningCounters::default(),
            shaper: SetpointShaper::new(config.drones.len()),
            trajectory: TrajectoryStreamer::new(config.drones.len()),
            separation: SeparationLayer::from_config(config, streamer.planar),
            crash: CrashDetector::new(CrashLimits::from_config(config), config.drones.len()),
            streamer,
            limits,
            phase: SwarmPhase::Connect,
            phase_since: Duration::ZERO,
            phases_reached: Vec::new(),
            takeoff_requested: false,
            flock_since: None,
            plan_clock,
            setpoint_clock: SetpointClock::new(config.rates.setpoint_hz, Duration::ZERO),
            pose_clock: SetpointClock::new(config.rates.pose_hz, Duration::ZERO),
            status_clock: SetpointClock::new(config.rates.status_hz, Duration::ZERO),
            keepalive_clock: None,
            in_flight: HashMap::new(),
            next_packet_id: 0,
            events: Vec::new(),
            finished: false,
            started: false,
            swarm: config.swarm.as_ref().map(SwarmMember::new),
            takeoff_verified: false,
            config: config.clone(),
        })
    }

    fn build_planner(config: &StationConfig) -> Result<PlannerGlue, StationError> {
        Ok(PlannerGlue::new(
            &config.flocking,
            crate::station::config::planning_robots(
                config.drones.len(),
                config.flocking.k,
                config.swarm.is_some(),
            ),
            config.planner_seed,
            config.rates.planning_hz,
        )?)
    }

    /// A fresh planner for this core's requests (its controller, seed and period). The
    /// driver answers every [`PlanRequest`] with it, in order (see `station::planner`).
    pub fn planner(&self) -> Result<PlannerGlue, StationError> {
        Self::build_planner(&self.config)
    }

    /// What became of the plans asked for so far.
    pub fn planning_counters(&self) -> PlanningCounters {
        self.planning
    }

    pub fn phase(&self) -> SwarmPhase {
        self.phase
    }

    /// Every swarm phase entered so far, in order.
    pub fn phases_reached(&self) -> &[SwarmPhase] {
        &self.phases_reached
    }

    pub fn drone_phase(&self, drone: DroneIndex) -> Option<DronePhase> {
        self.drones.get(drone.0).map(|d| d.phase)
    }

    pub fn drone_failsafe(&self, drone: DroneIndex) -> Option<Failsafe> {
        self.drones.get(drone.0).and_then(|d| d.failsafe)
    }

    /// How the drone's flight ended, or stands (see `station::evidence`).
    pub fn drone_outcome(&self, drone: DroneIndex) -> Option<FlightOutcome> {
        let d = self.drones.get(drone.0)?;
        Some(match d.phase {
            DronePhase::Connecting
            | DronePhase::Configuring
            | DronePhase::Arming
            | DronePhase::Armed
            | DronePhase::Failed => FlightOutcome::NotFlown,
            DronePhase::TakingOff
            | DronePhase::Flocking
            | DronePhase::Holding
            | DronePhase::Landing
            | DronePhase::Stopping => FlightOutcome::InFlight,
            DronePhase::Landed | DronePhase::Disarmed if d.excluded => FlightOutcome::TakeoffFailed,
            DronePhase::Landed | DronePhase::Disarmed if d.took_off => FlightOutcome::Landed,
            DronePhase::Landed | DronePhase::Disarmed => FlightOutcome::NotFlown,
            DronePhase::Stopped if d.stopped_blind => FlightOutcome::StoppedBlind,
            DronePhase::Stopped => FlightOutcome::Stopped,
            DronePhase::Lost => FlightOutcome::Lost,
            DronePhase::EmergencyStopped => FlightOutcome::EmergencyStopped,
        })
    }

    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    pub fn radio_stats(&self) -> Vec<RadioStatsRecord> {
        self.radios
            .iter()
            .map(|r| RadioStatsRecord {
                radio: r.radio(),
                budget_packets_per_s: r.budget_per_s(),
                stats: r.stats().clone(),
            })
            .collect()
    }

    pub fn is_finished(&self) -> bool {
        self.finished
    }

    /// The current status (what `flockd ctl status` shows).
    pub fn status(&self, now: Duration) -> StatusReport {
        StatusReport {
            t: secs(now),
            phase: self.phase,
            drones: self
                .drones
                .iter()
                .enumerate()
                .map(|(i, d)| DroneStatus {
                    drone: DroneIndex(i),
                    name: d.name.clone(),
                    phase: d.phase,
                    failsafe: d.failsafe,
                    position: self.tracker.state(DroneIndex(i)).map(|s| s.position),
                    tracking_stale: self.tracker.is_stale(DroneIndex(i), now),
                    link_quality: d.link.quality(),
                    protocol_version: d.protocol_version,
                })
                .collect(),
            radios: self.radio_stats(),
            tracker: self.tracker.total_counters(),
            station: self.config.swarm.as_ref().map(|s| s.station.clone()),
            stations: self
                .swarm
                .as_ref()
                .map(|s| s.status(now))
                .unwrap_or_default(),
        }
    }

    /// This station's view of the swarm's other stations (`None`: it flies alone).
    pub fn swarm(&self) -> Option<&SwarmMember> {
        self.swarm.as_ref()
    }

    /// Advance the core to `now`. See `station::io` for the contract.
    pub fn step(&mut self, now: Duration, inputs: StationInputs) -> StationOutputs {
        if !self.started {
            self.started = true;
            self.enter_phase(now, SwarmPhase::Connect, "start");
        }
        for command in &inputs.commands {
            self.events.push(StationEvent::Operator {
                t: secs(now),
                command: *command,
            });
            self.operator(now, *command);
            self.forward(now, *command);
        }
        self.obey_swarm(now, &inputs.swarm);
        for outcome in &inputs.outcomes {
            self.on_outcome(now, outcome.packet_id, &outcome.outcome);
        }
        for answer in inputs.plans {
            self.on_plan_answer(now, answer);
        }
        self.in_flight.clear();
        for frame in &inputs.mocap {
            if let Some(swarm) = self.swarm.as_mut() {
                swarm.saw_frame(frame);
            }
            for r in self.tracker.ingest(frame) {
                self.events.push(StationEvent::MocapRejected {
                    t: secs(now),
                    drone: r.drone,
                    frame_number: r.frame_number,
                    reason: r.reason,
                });
            }
        }
        if !self.finished && self.phase != SwarmPhase::EmergencyStop {
            for i in 0..self.drones.len() {
                self.drone_step(now, DroneIndex(i));
            }
            self.stop_crashed(now);
            self.swarm_step(now);
            let trajectory = self.config.streaming.mode == StreamingMode::Trajectory;
            if self.phase == SwarmPhase::Flock {
                let mut applied = self.apply_due_plan(now);
                if self.plan_clock.tick(now) {
                    applied |= self.request_plan(now);
                }
                if applied && trajectory {
                    self.send_go_tos(now);
                }
            } else {
                self.forget_plans();
            }
            if self.setpoint_clock.tick(now) {
                if trajectory {
                    self.record_trajectory_samples(now);
                } else {
                    self.stream_setpoints(now);
                }
            }
            if self.pose_clock.tick(now) {
                self.forward_poses(now);
            }
            self.feed_keepalive(now);
        } else if self.phase == SwarmPhase::EmergencyStop
            && !self.finished
            && self.radios.iter().all(|r| r.pending_commands() == 0)
        {
            self.finished = true;
        }
        self.publish_to_swarm(now);
        if self.status_clock.tick(now) {
            self.events.push(StationEvent::Tracker {
                t: secs(now),
                tracks: self.tracker.snapshot(now),
            });
            self.events.push(StationEvent::LinkStats {
                t: secs(now),
                radios: self.radio_stats(),
            });
        }
        let mut packets = Vec::new();
        for radio in &mut self.radios {
            for p in radio.poll(now, &mut self.next_packet_id) {
                self.in_flight.insert(
                    p.id,
                    InFlight {
                        radio: p.radio,
                        priority: p.priority,
                        unicast_to: p.unicast_to,
                        kind: p.kind,
                    },
                );
                packets.push(p);
            }
        }
        let next_deadline = self.next_deadline(now);
        StationOutputs {
            packets,
            events: std::mem::take(&mut self.events),
            next_deadline,
            finished: self.finished,
            plan_request: self.plan_request.take(),
            swarm: self
                .swarm
                .as_mut()
                .map(SwarmMember::take_outbox)
                .unwrap_or_default(),
        }
    }

    /// Forward an operator command to the swarm's other stations (land, e-stop, takeoff).
    fn forward(&mut self, now: Duration, command: OperatorCommand) {
        let command = match command {
            OperatorCommand::Takeoff => SwarmCommand::Takeoff,
            OperatorCommand::Land => SwarmCommand::Land,
            OperatorCommand::EmergencyStop => SwarmCommand::EmergencyStop,
            OperatorCommand::Status => return,
        };
        if let Some(swarm) = self.swarm.as_mut() {
            swarm.forward(now, command, "operator");
        }
    }

    /// Take what the other stations sent; obey the commands they forwarded.
    fn obey_swarm(&mut self, now: Duration, received: &[ReceivedSwarmMessage]) {
        let Some(swarm) = self.swarm.as_mut() else {
            return;
        };
        for forwarded in swarm.ingest(received) {
            let command = match forwarded.command {
                SwarmCommand::Takeoff => OperatorCommand::Takeoff,
                SwarmCommand::Land => OperatorCommand::Land,
                SwarmCommand::EmergencyStop => OperatorCommand::EmergencyStop,
            };
            self.events.push(StationEvent::SwarmCommand {
                t: secs(now),
                station: forwarded.station,
                command,
                reason: forwarded.reason,
            });
            self.operator(now, command);
        }
    }

    /// The periodic swarm messages, when due.
    fn publish_to_swarm(&mut self, now: Duration) {
        let Some(swarm) = self.swarm.as_mut() else {
            return;
        };
        let drones: Vec<(&str, &str, DronePhase)> = self
            .drones
            .iter()
            .zip(&self.config.drones)
            .map(|(d, c)| (d.name.as_str(), c.mocap_body.as_str(), d.phase))
            .collect();
        swarm.publish_due(now, self.phase, &drones, &self.tracker);
    }

    /// Whether this station may enter `target` now: always when it flies alone, else when
    /// the swarm's phase barrier opens (it says it is ready for `target` meanwhile).
    fn swarm_allows(&mut self, now: Duration, target: SwarmPhase) -> bool {
        let Some(swarm) = self.swarm.as_mut() else {
            return true;
        };
        swarm.set_ready_for(Some(target));
        match swarm.may_enter(now, target) {
            BarrierState::Open => true,
            BarrierState::TimedOut(late) => {
                let detail = format!(
                    "entering {} without {} (swarm.phase_timeout_s)",
                    target.name(),
                    late.join(", ")
                );
                self.events.push(StationEvent::SwarmBarrier {
                    t: secs(now),
                    phase: target,
                    detail,
                });
                true
            }
            BarrierState::Waiting(_) => false,
        }
    }

    /// The other stations' drones as obstacles for the separation layer (empty alone).
    /// Every own drone's separation constraints now, against its own neighbours and the
    /// other stations' drones (one list per own drone; see `station::separation`).
    fn separation_constraints(&self, now: Duration) -> Vec<Vec<VelocityConstraint>> {
        let phases: Vec<DronePhase> = self.drones.iter().map(|d| d.phase).collect();
        let at_rest: Vec<Option<Duration>> = self.drones.iter().map(|d| d.at_rest_since).collect();
        let others = self.remote_obstacles(now);
        self.separation
            .constraints_among(&self.tracker, &phases, &at_rest, &others, now)
    }

    fn remote_obstacles(&self, now: Duration) -> Vec<Neighbour> {
        self.swarm
            .as_ref()
            .map(|s| s.remote().separation_neighbours(&self.separation, now))
            .unwrap_or_default()
    }

    fn next_deadline(&self, now: Duration) -> Duration {
        let mut t = now + MAX_STEP;
        for c in [&self.setpoint_clock, &self.pose_clock, &self.status_clock] {
            t = t.min(c.next_due().max(now));
        }
        if self.phase == SwarmPhase::Flock {
            t = t.min(self.plan_clock.next_due().max(now));
            if let Some(p) = self.pending_plan.as_ref().filter(|p| p.answer.is_some()) {
                t = t.min(p.request.due.max(now));
            }
        }
        if let Some(swarm) = &self.swarm {
            t = t.min(swarm.next_due().max(now));
        }
        for r in &self.radios {
            if let Some(d) = r.next_deadline(now) {
                t = t.min(d.max(now + Duration::from_micros(100)));
            }
        }
        t
    }

    fn enter_phase(&mut self, now: Duration, to: SwarmPhase, reason: &str) {
        let from = if self.phases_reached.is_empty() {
            None
        } else {
            Some(self.phase)
        };
        if from == Some(to) {
            return;
        }
        self.phase = to;
        self.phase_since = now;
        if let Some(swarm) = self.swarm.as_mut() {
            swarm.set_ready_for(None);
        }
        if !self.phases_reached.contains(&to) {
            self.phases_reached.push(to);
        }
        self.events.push(StationEvent::SwarmPhase {
            t: secs(now),
            from,
            to,
            reason: reason.to_string(),
        });
    }

    fn set_drone_phase(&mut self, now: Duration, drone: DroneIndex, to: DronePhase, reason: &str) {
        let Some(d) = self.drones.get_mut(drone.0) else {
            return;
        };
        if d.phase == to {
            return;
        }
        let from = d.phase;
        d.phase = to;
        if !matches!(to, DronePhase::Landing | DronePhase::Stopping) {
            d.landing_on_estimate = false;
        }
        if may_move(to) {
            d.at_rest_since = None;
        } else if d.at_rest_since.is_none() {
            d.at_rest_since = Some(now);
        }
        self.events.push(StationEvent::DronePhase {
            t: secs(now),
            drone,
            from,
            to,
            reason: reason.to_string(),
        });
    }

    fn failsafe(&mut self, now: Duration, drone: DroneIndex, failsafe: Failsafe, detail: String) {
        if let Some(d) = self.drones.get_mut(drone.0) {
            d.failsafe = Some(failsafe);
        }
        self.events.push(StationEvent::Failsafe {
            t: secs(now),
            drone,
            failsafe,
            detail,
        });
    }

    fn encode(&mut self, now: Duration, intent: &Intent) -> Option<Vec<u8>> {
        match packets::encode(intent) {
            Ok(b) => Some(b),
            Err(e) => {
                self.events.push(StationEvent::EncodeError {
                    t: secs(now),
                    kind: intent.kind().to_string(),
                    error: e.to_string(),
                });
                None
            }
        }
    }

    fn send(&mut self, now: Duration, drone: DroneIndex, intent: &Intent) {
        let Some(bytes) = self.encode(now, intent) else {
            return;
        };
        let Some(d) = self.drones.get(drone.0) else {
            return;
        };
        if let Some(r) = self.radios.get_mut(d.radio) {
            r.push_command(now, Some(drone), bytes, intent.kind(), 1);
        }
    }

    fn broadcast(&mut self, now: Duration, intent: &Intent, repeats: u32) {
        let Some(bytes) = self.encode(now, intent) else {
            return;
        };
        for r in &mut self.radios {
            if r.drones().next().is_some() {
                r.push_command(now, None, bytes.clone(), intent.kind(), repeats);
            }
        }
    }

    fn repeats(&self) -> u32 {
        self.config.flight.command_repeats.max(1)
    }

    fn operator(&mut self, now: Duration, command: OperatorCommand) {
        match command {
            OperatorCommand::Status => {
                let report = self.status(now);
                self.events.push(StationEvent::Status(report));
            }
            OperatorCommand::Takeoff => self.takeoff_requested = true,
            OperatorCommand::Land => self.begin_swarm_land(now, "operator land"),
            OperatorCommand::EmergencyStop => {
                if self.phase == SwarmPhase::EmergencyStop {
                    return;
                }
                let Some(bytes) = self.encode(now, &Intent::EmergencyStop) else {
                    return;
                };
                let repeats = self.repeats();
                for r in &mut self.radios {
                    r.push_estop(now, bytes.clone(), repeats);
                }
                for i in 0..self.drones.len() {
                    self.drones[i].procedure = None;
                    self.set_drone_phase(
                        now,
                        DroneIndex(i),
                        DronePhase::EmergencyStopped,
                        "operator e-stop",
                    );
                }
                self.enter_phase(now, SwarmPhase::EmergencyStop, "operator e-stop");
            }
        }
    }

    fn on_outcome(&mut self, now: Duration, id: u64, outcome: &LinkOutcome) {
        let Some(sent) = self.in_flight.get(&id).cloned() else {
            return;
        };
        let as_send = match outcome {
            LinkOutcome::Acked { .. } => crate::model::SendOutcome::Acked(Default::default()),
            LinkOutcome::NoAck | LinkOutcome::Error { .. } => crate::model::SendOutcome::NoAck,
            LinkOutcome::Broadcast => crate::model::SendOutcome::Broadcast,
            LinkOutcome::OverBudget => crate::model::SendOutcome::OverBudget,
        };
        if let Some(r) = self.radios.get_mut(sent.radio) {
            r.report(sent.priority, &as_send);
        }
        let Some(drone) = sent.unicast_to else {
            return;
        };
        let lost = matches!(outcome, LinkOutcome::NoAck | LinkOutcome::Error { .. });
        match sent.kind {
            UplinkKind::GoTo | UplinkKind::StartTrajectory if lost => {
                self.trajectory.not_acked(drone);
            }
            // A piece missing bytes or its definition must not be started.
            UplinkKind::MemoryWrite | UplinkKind::DefineTrajectory if lost => {
                if let Some(r) = self.radios.get_mut(sent.radio) {
                    r.cancel_commands(drone, UplinkKind::MemoryWrite);
                    r.cancel_commands(drone, UplinkKind::StartTrajectory);
                }
                self.trajectory.not_acked(drone);
            }
            _ => {}
        }
        let Some(d) = self.drones.get_mut(drone.0) else {
            return;
        };
        match outcome {
            LinkOutcome::Acked { downlink, .. } => {
                d.link.on_ack();
                if let Some(p) = d.procedure.as_mut() {
                    p.on_link_ack(sent.kind);
                }
                if let Some(bytes) = downlink {
                    let answer = packets::decode_answer(bytes);
                    if let Some(p) = d.procedure.as_mut() {
                        p.on_answer(&answer);
                    }
                    if !matches!(answer, Answer::Other { .. }) {
                        self.events.push(StationEvent::Answer {
                            t: secs(now),
                            drone,
                            answer,
                        });
                    }
                }
            }
            LinkOutcome::NoAck | LinkOutcome::Error { .. } => d.link.on_miss(now),
            LinkOutcome::Broadcast | LinkOutcome::OverBudget => {}
        }
    }

    fn link_lost_threshold(&self) -> Duration {
        saturating_secs(self.config.failsafe.link_lost_s)
    }

    fn drone_step(&mut self, now: Duration, drone: DroneIndex) {
        let i = drone.0;
        let phase = self.drones[i].phase;
        // Lost link: any phase with unicast traffic in the air.
        if phase.is_airborne() && self.drones[i].link.is_lost(now, self.link_lost_threshold()) {
            self.failsafe(
                now,
                drone,
                Failsafe::LinkLost,
                format!("no ack for {:.2} s", self.config.failsafe.link_lost_s),
            );
            self.drones[i].procedure = None;
            self.clear_setpoint(drone);
            self.set_drone_phase(now, drone, DronePhase::Lost, "link lost");
            return;
        }
        match phase {
            DronePhase::Connecting | DronePhase::Configuring | DronePhase::Arming => {
                self.setup_step(now, drone)
            }
            // A blind drone outside the geofence is stopped (the guard acts) and skips the rest.
            DronePhase::TakingOff | DronePhase::Flocking | DronePhase::Holding
                if !self.stop_if_blind_outside_fence(now, drone) =>
            {
                self.airborne_checks(now, drone)
            }
            DronePhase::Landing => self.landing_step(now, drone),
            DronePhase::Stopping => self.stopping_step(now, drone),
            DronePhase::Landed => self.disarm_step(now, drone),
            DronePhase::Lost if self.drones[i].link.last_unicast_acked() => {
                self.regain_link(now, drone)
            }
            DronePhase::Lost => {
                let d = &mut self.drones[i];
                if d.procedure.is_none()
                    && d.last_lost_attempt.is_none_or(|t| now >= t + LOST_RETRY)
                    && matches!(
                        self.phase,
                        SwarmPhase::Flock | SwarmPhase::Land | SwarmPhase::TakeOff
                    )
                {
                    d.last_lost_attempt = Some(now);
                    let land = self.land_intent();
                    self.send(now, drone, &land);
                }
            }
            _ => {}
        }
    }

    /// A lost drone acked one of the land retries: its link is back, so it is not left to
    /// the firmware. Without a fresh pose its motors are stopped (`flight::stopping`: the
    /// land it acked runs on an onboard estimate nobody corrects, which drifts); with one it
    /// lands under watch again, and a pose on the ground makes it landed at once.
    fn regain_link(&mut self, now: Duration, drone: DroneIndex) {
        self.drones[drone.0].last_lost_attempt = None;
        match self.evidence(now, drone) {
            Evidence::Blind { .. } => {
                self.begin_stopping(now, drone, true, "link regained without a pose")
            }
            evidence if evidence.on_ground(LANDED_HEIGHT_M) => {
                self.drones[drone.0].procedure = None;
                self.set_drone_phase(
                    now,
                    drone,
                    DronePhase::Landed,
                    "link regained on the ground",
                )
            }
            Evidence::Fresh(_) => self.begin_landing(now, drone, "link regained"),
        }
    }

    fn land_intent(&self) -> Intent {
        Intent::Land {
            height: 0.0,
            yaw: self.config.flight.yaw_rad as f32,
            duration_s: self.config.flight.land_duration_s as f32,
        }
    }

    fn run_procedure(&mut self, now: Duration, drone: DroneIndex) -> ProcedureStatus {
        let Some(p) = self.drones[drone.0].procedure.as_mut() else {
            return ProcedureStatus::Done;
        };
        let status = p.poll(now);
        if let ProcedureStatus::Send(intent) = &status {
            let intent = intent.clone();
            self.send(now, drone, &intent);
        }
        status
    }

    fn setup_step(&mut self, now: Duration, drone: DroneIndex) {
        let i = drone.0;
        if self.drones[i].procedure.is_none() {
            let steps = if self.drones[i].setup_tracked {
                setup_after_pose()
            } else {
                setup_before_pose(
                    self.config.flight.controller.param_value(),
                    self.needs_trajectory_memory(),
                )
            };
            self.drones[i].procedure = Some(Procedure::new(steps));
        }
        match self.run_procedure(now, drone) {
            ProcedureStatus::Answered(Some(answer)) => match answer {
                Answer::ProtocolVersion { version } => {
                    self.drones[i].protocol_version = Some(version);
                    if version < MIN_PROTOCOL_VERSION {
                        self.failsafe(
                            now,
                            drone,
                            Failsafe::ProtocolTooOld,
                            format!("protocol {version} < {MIN_PROTOCOL_VERSION}"),
                        );
                        self.drones[i].procedure = None;
                        self.set_drone_phase(now, drone, DronePhase::Failed, "protocol too old");
                    } else {
                        self.set_drone_phase(
                            now,
                            drone,
                            DronePhase::Configuring,
                            &format!("protocol {version}"),
                        );
                    }
                }
                Answer::ParamSet { group, name, error } if error != 0 => {
                    self.failsafe(
                        now,
                        drone,
                        Failsafe::SetupFailed,
                        format!("param {group}.{name}: error {error}"),
                    );
                    self.drones[i].procedure = None;
                    self.set_drone_phase(now, drone, DronePhase::Failed, "param set refused");
                }
                Answer::MemoryCount { count } => self.on_memory_count(now, drone, count),
                Answer::MemoryInfo {
                    id,
                    memory_type,
                    size,
                } => self.on_memory_info(now, drone, id, memory_type, size),
                Answer::Arm { armed, .. } => {
                    self.drones[i].procedure = None;
                    if armed {
                        self.drones[i].armed_at = Some(now);
                        self.set_drone_phase(now, drone, DronePhase::Armed, "armed");
                    } else {
                        self.failsafe(now, drone, Failsafe::SetupFailed, "arm refused".into());
                        self.set_drone_phase(now, drone, DronePhase::Failed, "arm refused");
                    }
                }
                _ => {}
            },
            ProcedureStatus::GaveUp(
                kind @ (UplinkKind::MemoryCountQuery | UplinkKind::MemoryInfoQuery),
            ) => {
                let detail = format!("no answer to {kind}: its memory list could not be read");
                self.no_trajectory_memory(now, drone, &detail);
            }
            ProcedureStatus::GaveUp(kind) => {
                self.failsafe(
                    now,
                    drone,
                    Failsafe::SetupFailed,
                    format!("no answer to {kind}"),
                );
                self.drones[i].procedure = None;
                self.set_drone_phase(now, drone, DronePhase::Failed, "no answer");
            }
            // Every answer of the memory list either finds it or fails the drone: a guard.
            ProcedureStatus::Done
                if !self.drones[i].setup_tracked
                    && self.needs_trajectory_memory()
                    && self.drones[i].trajectory_memory.is_none() =>
            {
                self.no_trajectory_memory(now, drone, "its memory list ended without one");
            }
            // Wait for a fresh pose before resetting the estimator.
            ProcedureStatus::Done
                if !self.drones[i].setup_tracked && !self.tracker.is_stale(drone, now) =>
            {
                self.drones[i].setup_tracked = true;
                self.drones[i].procedure = None;
                self.set_drone_phase(now, drone, DronePhase::Arming, "tracked");
            }
            _ => {}
        }
    }

    /// Polynomial trajectory mode: the station needs each drone's trajectory memory id.
    fn needs_trajectory_memory(&self) -> bool {
        self.config.streaming.mode == StreamingMode::Trajectory
            && self.config.streaming.trajectory_command == TrajectoryCommand::Polynomial
    }

    /// The drone lists `count` memories: ask for the first one's details.
    fn on_memory_count(&mut self, now: Duration, drone: DroneIndex, count: u8) {
        self.drones[drone.0].memory_count = Some(count);
        if count == 0 {
            self.no_trajectory_memory(now, drone, "it lists no memory");
        } else if let Some(p) = self.drones[drone.0].procedure.as_mut() {
            p.insert_next(memory_info_step(0));
        }
    }

    /// Memory `id` of the drone's list: the trajectory memory (kept when both slots fit),
    /// or ask for the next one; the list's end without one fails the drone.
    fn on_memory_info(
        &mut self,
        now: Duration,
        drone: DroneIndex,
        id: u8,
        memory_type: u8,
        size: u32,
    ) {
        if memory_type == MEMORY_TYPE_TRAJECTORY {
            if size < SLOTS_LEN {
                let detail = format!(
                    "its trajectory memory (id {id}) has {size} bytes, two pieces need {SLOTS_LEN}"
                );
                self.no_trajectory_memory(now, drone, &detail);
            } else {
                self.drones[drone.0].trajectory_memory = Some(id);
            }
            return;
        }
        match self.drones[drone.0].memory_count {
            Some(count) if u16::from(id) + 1 < u16::from(count) => {
                if let Some(p) = self.drones[drone.0].procedure.as_mut() {
                    p.insert_next(memory_info_step(id + 1));
                }
            }
            _ => {
                let detail = format!("none of its {} memories is one (type 0x12)", id + 1);
                self.no_trajectory_memory(now, drone, &detail);
            }
        }
    }

    /// The drone cannot fly polynomial pieces: failsafe naming it, and it stays on the
    /// ground (`Failed`, an obstacle to the others).
    fn no_trajectory_memory(&mut self, now: Duration, drone: DroneIndex, why: &str) {
        let name = self.drones[drone.0].name.clone();
        self.failsafe(
            now,
            drone,
            Failsafe::NoTrajectoryMemory,
            format!("drone {name}: no usable trajectory memory for polynomial pieces: {why}"),
        );
        self.drones[drone.0].procedure = None;
        self.set_drone_phase(now, drone, DronePhase::Failed, "no trajectory memory");
    }

    fn clear_setpoint(&mut self, drone: DroneIndex) {
        self.trajectory.clear(drone);
        let r = self.drones[drone.0].radio;
        if let Some(r) = self.radios.get_mut(r) {
            r.clear_setpoint(drone);
        }
    }

    /// Hand a drone to the high-level commander for landing.
    fn begin_landing(&mut self, now: Duration, drone: DroneIndex, reason: &str) {
        let i = drone.0;
        self.clear_setpoint(drone);
        let Intent::Land {
            height,
            yaw,
            duration_s,
        } = self.land_intent()
        else {
            return;
        };
        self.drones[i].procedure = Some(Procedure::new(landing(height, yaw, duration_s)));
        self.drones[i].landing_since = Some(now);
        self.drones[i].hold_until = None;
        self.set_drone_phase(now, drone, DronePhase::Landing, reason);
    }

    fn airborne_checks(&mut self, now: Duration, drone: DroneIndex) {
        let i = drone.0;
        let phase = self.drones[i].phase;
        let stale = self.tracker.is_stale(drone, now);
        if let Some(state) = self.tracker.state(drone) {
            let m = Vec3::repeat(GEOFENCE_BREACH_MARGIN_M);
            let fence = Limits {
                geofence_min: self.limits.geofence_min - m,
                geofence_max: self.limits.geofence_max + m,
                ..self.limits.clone()
            };
            if !stale && !fence.contains(&state.position) {
                self.failsafe(
                    now,
                    drone,
                    Failsafe::GeofenceBreach,
                    format!("tracked at {:?}", state.position.as_slice()),
                );
                self.begin_landing(now, drone, "geofence breach");
                return;
            }
        }
        match phase {
            DronePhase::Flocking if stale => {
                let stale_s = self.config.failsafe.tracking_stale_s;
                self.failsafe(
                    now,
                    drone,
                    Failsafe::TrackingStale,
                    format!("no valid pose for {stale_s:.2} s"),
                );
                match self.config.failsafe.tracking_lost_action {
                    crate::station::config::TrackingLostAction::Land => {
                        self.begin_landing(now, drone, "tracking stale")
                    }
                    crate::station::config::TrackingLostAction::HoldThenLand => {
                        let hold = self.config.failsafe.hold_before_land_s.max(0.0);
                        let d = &mut self.drones[i];
                        let (p, _, _) = d.reference.sample(now);
                        d.reference = PlanSegment::hold(now, p);
                        d.hold_until = Some(now.saturating_add(saturating_secs(hold)));
                        self.set_drone_phase(now, drone, DronePhase::Holding, "tracking stale");
                    }
                }
            }
            DronePhase::Holding => {
                if !stale {
                    self.set_drone_phase(now, drone, DronePhase::Flocking, "tracking back");
                    self.drones[i].hold_until = None;
                } else if self.drones[i].hold_until.is_none_or(|t| now >= t) {
                    self.begin_landing(now, drone, "tracking still stale after hold");
                }
            }
            DronePhase::TakingOff if stale && self.drones[i].setup_tracked => {
                self.failsafe(
                    now,
                    drone,
                    Failsafe::TrackingStale,
                    "tracking lost during takeoff".into(),
                );
                self.begin_landing(now, drone, "tracking stale");
            }
            _ => {}
        }
    }

    fn landing_step(&mut self, now: Duration, drone: DroneIndex) {
        let i = drone.0;
        if let ProcedureStatus::GaveUp(kind) = self.run_procedure(now, drone) {
            // The link is gone; the lost-link check takes over once it qualifies.
            self.drones[i].procedure = None;
            self.events.push(StationEvent::Failsafe {
                t: secs(now),
                drone,
                failsafe: Failsafe::LinkLost,
                detail: format!("landing hand-off got no ack ({kind})"),
            });
        }
        let since = self.drones[i].landing_since.unwrap_or(now);
        // A drone that lost its poses while landing finishes the land on its onboard
        // estimate. That estimate drifted while it was blind, and the high-level commander
        // flies the land in its frame: a pose forwarded now would snap the estimate, and the
        // controller would yank the drone across the drift towards the land's setpoint
        // (1.5 m after a 2 s outage at 0.95 m/s tilted a simulated drone past 60°). So its
        // poses are no longer forwarded (`forward_poses`) and it is stopped as a blind
        // landing is; its fresh poses still tell the others where it is, and whether it
        // ended on the ground.
        let mut evidence = self.evidence(now, drone);
        if evidence.is_blind() {
            self.drones[i].landing_on_estimate = true;
        }
        if let (Evidence::Fresh(p), true) = (evidence, self.drones[i].landing_on_estimate) {
            evidence = Evidence::Blind {
                last_known: Some(p),
            };
        }
        let touchdown = Touchdown {
            elapsed: now.saturating_sub(since),
            land: saturating_secs(self.config.flight.land_duration_s),
            retried: self.drones[i].land_retried,
            evidence,
        };
        match touchdown_verdict(&touchdown, &self.breach_fence(), LANDED_HEIGHT_M) {
            TouchdownVerdict::Wait => {}
            TouchdownVerdict::Landed => {
                self.drones[i].procedure = None;
                self.set_drone_phase(now, drone, DronePhase::Landed, "landed");
            }
            TouchdownVerdict::RetryLand => {
                self.drones[i].land_retried = true;
                self.begin_landing(now, drone, "still in the air after the land duration");
            }
            TouchdownVerdict::StopMotors { blind } => {
                let detail = if blind {
                    "no pose on the ground near the end of the land"
                } else {
                    "still in the air after landing twice"
                };
                self.begin_stopping(now, drone, blind, detail);
            }
        }
    }

    fn disarm_step(&mut self, now: Duration, drone: DroneIndex) {
        let i = drone.0;
        // Excluded drones (takeoff not verified) are disarmed where they stand at once.
        if self.phase != SwarmPhase::Disarm && !self.drones[i].excluded {
            return;
        }
        if self.drones[i].procedure.is_none() {
            self.drones[i].procedure = Some(Procedure::new(disarming()));
        }
        match self.run_procedure(now, drone) {
            ProcedureStatus::Answered(Some(Answer::Arm { .. })) | ProcedureStatus::Done => {
                self.drones[i].procedure = None;
                self.set_drone_phase(now, drone, DronePhase::Disarmed, "disarmed");
            }
            ProcedureStatus::GaveUp(kind) => {
                self.drones[i].procedure = None;
                self.set_drone_phase(
                    now,
                    drone,
                    DronePhase::Disarmed,
                    &format!("disarm unconfirmed ({kind})"),
                );
            }
            _ => {}
        }
    }

    fn begin_swarm_land(&mut self, now: Duration, reason: &str) {
        match self.phase {
            SwarmPhase::TakeOff | SwarmPhase::Flock => {
                let land = self.land_intent();
                let repeats = self.repeats();
                for i in 0..self.drones.len() {
                    self.clear_setpoint(DroneIndex(i));
                }
                self.broadcast(now, &land, repeats);
                for i in 0..self.drones.len() {
                    if matches!(
                        self.drones[i].phase,
                        DronePhase::TakingOff | DronePhase::Flocking | DronePhase::Holding
                    ) {
                        self.begin_landing(now, DroneIndex(i), reason);
                    }
                }
                self.enter_phase(now, SwarmPhase::Land, reason);
            }
            SwarmPhase::Connect | SwarmPhase::Configure | SwarmPhase::Arm | SwarmPhase::Ready => {
                for i in 0..self.drones.len() {
                    if !self.drones[i].phase.is_terminal() {
                        self.drones[i].procedure = None;
                        self.set_drone_phase(now, DroneIndex(i), DronePhase::Landed, reason);
                    }
                }
                self.enter_phase(now, SwarmPhase::Land, reason);
            }
            _ => {}
        }
    }

    fn swarm_step(&mut self, now: Duration) {
        if matches!(self.phase, SwarmPhase::TakeOff | SwarmPhase::Flock)
            && self.swarm.as_ref().is_some_and(|s| s.lost_the_swarm(now))
        {
            self.begin_swarm_land(
                now,
                "swarm lost: every other station silent (swarm.land_when_alone)",
            );
            return;
        }
        let phases: Vec<DronePhase> = self.drones.iter().map(|d| d.phase).collect();
        let any = |p: DronePhase| phases.contains(&p);
        match self.phase {
            SwarmPhase::Connect | SwarmPhase::Configure | SwarmPhase::Arm | SwarmPhase::Ready => {
                let target = if any(DronePhase::Connecting) {
                    SwarmPhase::Connect
                } else if any(DronePhase::Configuring) {
                    SwarmPhase::Configure
                } else if any(DronePhase::Arming) {
                    SwarmPhase::Arm
                } else {
                    SwarmPhase::Ready
                };
                if target > self.phase {
                    for p in [SwarmPhase::Configure, SwarmPhase::Arm, SwarmPhase::Ready] {
                        if p > self.phase && p <= target {
                            self.enter_phase(now, p, "every drone ready for it");
                        }
                    }
                }
                if self.phase == SwarmPhase::Ready {
                    if !any(DronePhase::Armed) {
                        self.enter_phase(now, SwarmPhase::Done, "no drone could be armed");
                        self.finished = true;
                    } else if self.options.auto_takeoff || self.takeoff_requested {
                        let settled = self
                            .drones
                            .iter()
                            .filter_map(|d| d.armed_at)
                            .max()
                            .is_none_or(|t| now >= t + ESTIMATOR_SETTLE);
                        if settled && self.swarm_allows(now, SwarmPhase::TakeOff) {
                            self.begin_takeoff(now);
                        }
                    }
                }
            }
            SwarmPhase::TakeOff => {
                let t = saturating_secs(self.config.flight.takeoff_duration_s);
                if !self.takeoff_verified
                    && now
                        >= self
                            .phase_since
                            .saturating_add(t)
                            .saturating_add(TAKEOFF_SETTLE)
                {
                    self.takeoff_verified = true;
                    self.verify_takeoff(now);
                }
                if self.phase == SwarmPhase::TakeOff
                    && self.takeoff_verified
                    && self.swarm_allows(now, SwarmPhase::Flock)
                {
                    self.begin_flock(now);
                }
            }
            SwarmPhase::Flock => {
                let mission = self.config.flight.mission_duration_s;
                let since = self.flock_since.unwrap_or(now);
                let complete =
                    mission > 0.0 && now >= since.saturating_add(saturating_secs(mission));
                if complete && self.swarm_allows(now, SwarmPhase::Land) {
                    self.begin_swarm_land(now, "mission complete");
                } else if !phases
                    .iter()
                    .any(|p| matches!(p, DronePhase::Flocking | DronePhase::Holding))
                {
                    self.begin_swarm_land(now, "no drone left flocking");
                }
            }
            SwarmPhase::Land => {
                if !phases.iter().any(|p| p.is_airborne()) {
                    let repeats = self.repeats();
                    self.broadcast(now, &Intent::HlStop, repeats);
                    self.enter_phase(now, SwarmPhase::Disarm, "every drone landed");
                }
            }
            SwarmPhase::Disarm => {
                if phases.iter().all(|p| p.is_terminal()) {
                    self.enter_phase(now, SwarmPhase::Done, "every drone disarmed");
                    self.finished = true;
                }
            }
            SwarmPhase::Done | SwarmPhase::EmergencyStop => {}
        }
    }

    fn begin_takeoff(&mut self, now: Duration) {
        let intent = Intent::Takeoff {
            height: self.config.flight.height_m as f32,
            yaw: self.config.flight.yaw_rad as f32,
            duration_s: self.config.flight.takeoff_duration_s as f32,
        };
        let repeats = self.repeats();
        self.broadcast(now, &intent, repeats);
        for i in 0..self.drones.len() {
            if self.drones[i].phase == DronePhase::Armed {
                self.drones[i].took_off = true;
                self.set_drone_phase(now, DroneIndex(i), DronePhase::TakingOff, "takeoff");
            }
        }
        self.enter_phase(now, SwarmPhase::TakeOff, "every drone armed");
    }

    fn begin_flock(&mut self, now: Duration) {
        for i in 0..self.drones.len() {
            if self.drones[i].phase != DronePhase::TakingOff {
                continue;
            }
            let p = match self.tracker.state(DroneIndex(i)) {
                Some(s) => s.position,
                None => self.drones[i].initial_position,
            };
            let mut p = p;
            p.z = self.config.flight.height_m;
            self.drones[i].reference = PlanSegment::hold(now, p);
            self.set_drone_phase(now, DroneIndex(i), DronePhase::Flocking, "takeoff done");
        }
        self.flock_since = Some(now);
        self.plan_clock.restart(now);
        self.setpoint_clock.restart(now);
        self.enter_phase(now, SwarmPhase::Flock, "takeoff done");
    }

    /// Ask for the next period's plan, due `plan_lead` from now; an earlier request that
    /// has not taken effect yet is dropped. True when a plan took effect now (planned
    /// inside the step).
    fn request_plan(&mut self, now: Duration) -> bool {
        if self.pending_plan.take().is_some() {
            self.planning.dropped += 1;
        }
        let due = now + self.plan_lead;
        let n = self.drones.len();
        let mut robots = Vec::with_capacity(n);
        for i in 0..n {
            let drone = DroneIndex(i);
            let d = &self.drones[i];
            let tracked = self.tracker.state(drone);
            let position = tracked.map(|s| s.position).unwrap_or(d.initial_position);
            let active = d.phase == DronePhase::Flocking && !self.tracker.is_stale(drone, now);
            robots.push(if active {
                // The planner sees the reference state the drone is tracking, its last
                // setpoint carried forward to the due time (see the module docs),
                // re-anchored to the tracked state when they drift apart.
                let (p_ref, v_ref) = self.shaper.state_at(drone, due).unwrap_or_else(|| {
                    let (p, v, _) = d.reference.sample(due);
                    (p, v)
                });
                let (mut p, mut v) = match tracked {
                    Some(s) if (p_ref - s.position).norm() > REFERENCE_RESET_M => {
                        (s.position, s.velocity)
                    }
                    _ => (p_ref, v_ref),
                };
                if self.streamer.planar {
                    p.z = self.streamer.height;
                    v.z = 0.0;
                }
                RobotInput {
                    position: p,
                    velocity: v,
                    status: RobotStatus::Active,
                }
            } else {
                RobotInput {
                    position: if self.streamer.planar {
                        Vec3::new(position.x, position.y, self.streamer.height)
                    } else {
                        position
                    },
                    velocity: Vec3::zeros(),
                    status: RobotStatus::Obstacle,
                }
            });
        }
        if let Some(swarm) = &self.swarm {
            let height = self.streamer.planar.then_some(self.streamer.height);
            robots.extend(swarm.remote().planner_inputs(due, height));
        }
        let request = PlanRequest {
            id: self.next_plan_request,
            due,
            robots,
        };
        self.next_plan_request += 1;
        self.planning.requested += 1;
        match self.in_step_planner.as_mut() {
            Some(planner) => {
                // Planned now, in order, and applied in this step (see `plan_in_step`).
                let answer = planner.answer_in_order(&request);
                self.pending_plan = Some(PendingPlan {
                    request,
                    answer: Some((now, answer)),
                });
                self.apply_due_plan(now)
            }
            None => {
                self.pending_plan = Some(PendingPlan {
                    request: request.clone(),
                    answer: None,
                });
                self.plan_request = Some(request);
                false
            }
        }
    }

    /// Keep the answer to the pending request (answers to dropped requests are ignored).
    fn on_plan_answer(&mut self, now: Duration, answer: PlanAnswer) {
        if let Some(pending) = self.pending_plan.as_mut() {
            if pending.request.id == answer.request
                && answer.robots.len() == pending.request.robots.len()
            {
                pending.answer = Some((now, answer));
            }
        }
    }

    /// Outside flocking no plan is pending: an unfinished request is dropped.
    fn forget_plans(&mut self) {
        if self.pending_plan.take().is_some() {
            self.planning.dropped += 1;
        }
    }

    /// Apply the pending plan once it is back and due: each drone still flocking follows
    /// it from the due time. True when a plan took effect.
    fn apply_due_plan(&mut self, now: Duration) -> bool {
        let ready = self
            .pending_plan
            .as_ref()
            .is_some_and(|p| p.answer.is_some() && p.request.due <= now);
        if !ready {
            return false;
        }
        let Some(PendingPlan {
            request,
            answer: Some((arrived, answer)),
        }) = self.pending_plan.take()
        else {
            return false;
        };
        let due = request.due;
        self.planning.applied += 1;
        if arrived > due {
            self.planning.late += 1;
        }
        let horizon = self.plan_period + self.plan_period / 2;
        let mut records = Vec::with_capacity(request.robots.len());
        let own = self.drones.len();
        for (i, (input, robot)) in request
            .robots
            .iter()
            .zip(answer.robots)
            .take(own)
            .enumerate()
        {
            let d = &mut self.drones[i];
            if input.status == RobotStatus::Active && d.phase == DronePhase::Flocking {
                d.reference = PlanSegment {
                    start: due,
                    position: input.position,
                    velocity: input.velocity,
                    acceleration: robot.acceleration,
                    horizon,
                };
            }
            records.push(PlanRecord {
                drone: DroneIndex(i),
                status: input.status,
                position: input.position,
                velocity: input.velocity,
                plan: robot,
            });
        }
        self.events.push(StationEvent::Plan {
            t: secs(now),
            due: self.in_step_planner.is_none().then(|| secs(due)),
            period: answer.period,
            controller: answer.controller,
            robots: records,
        });
        true
    }

    fn stream_setpoints(&mut self, now: Duration) {
        let mut records = Vec::new();
        let constraints = self.separation_constraints(now);
        for (i, constraints) in constraints.iter().enumerate() {
            let d = &self.drones[i];
            if !matches!(d.phase, DronePhase::Flocking | DronePhase::Holding) {
                continue;
            }
            let radio = d.radio;
            let (setpoint, clamped) = self.shaper.shape(
                &self.streamer,
                DroneIndex(i),
                &d.reference,
                now,
                constraints,
            );
            let Some(bytes) = self.encode(now, &Intent::FullState(setpoint)) else {
                continue;
            };
            if let Some(r) = self.radios.get_mut(radio) {
                r.set_setpoint(now, DroneIndex(i), bytes);
            }
            if self.options.record_setpoints {
                records.push(SetpointRecord {
                    drone: DroneIndex(i),
                    setpoint,
                    clamped,
                });
            }
        }
        if !records.is_empty() {
            self.events.push(StationEvent::Setpoints {
                t: secs(now),
                setpoints: records,
            });
        }
    }

    /// Trajectory mode, each planning period: every flocking (or holding) drone's plan,
    /// shaped under the separation constraints of `now`, becomes one linear go-to or one
    /// polynomial piece (`station::trajectory`), unicast at command priority.
    fn send_go_tos(&mut self, now: Duration) {
        if self.config.streaming.trajectory_command == TrajectoryCommand::Polynomial {
            self.send_pieces(now);
            return;
        }
        let constraints = self.separation_constraints(now);
        let period = self.plan_period;
        let dt = self.setpoint_clock.period();
        for (i, constraints) in constraints.iter().enumerate() {
            let d = &self.drones[i];
            if !matches!(d.phase, DronePhase::Flocking | DronePhase::Holding) {
                continue;
            }
            let (radio, reference) = (d.radio, d.reference);
            let drone = DroneIndex(i);
            let Some(plan) = self.trajectory.plan_period(
                &self.streamer,
                &mut self.shaper,
                drone,
                &reference,
                now,
                period,
                dt,
                constraints,
            ) else {
                continue;
            };
            let intent = Intent::GoTo {
                position: plan.go_to.to,
                yaw: self.streamer.yaw as f32,
                duration_s: plan.go_to.duration.as_secs_f32(),
                linear: true,
            };
            let Some(bytes) = self.encode(now, &intent) else {
                continue;
            };
            if let Some(r) = self.radios.get_mut(radio) {
                r.push_command(now, Some(drone), bytes, intent.kind(), 1);
            }
        }
    }

    /// Polynomial trajectory mode, each planning period: each drone's piece is written into
    /// the memory slot it does not fly and started, all unicast at command priority in that
    /// order. The piece starts where the drone's commander will be when the start reaches it:
    /// the radio sends commands in order at its budget, so after those already queued and
    /// this drone's own packets.
    fn send_pieces(&mut self, now: Duration) {
        let constraints = self.separation_constraints(now);
        let period = self.plan_period;
        let dt = self.setpoint_clock.period();
        for (i, constraints) in constraints.iter().enumerate() {
            let d = &self.drones[i];
            if !matches!(d.phase, DronePhase::Flocking | DronePhase::Holding) {
                continue;
            }
            let (radio, reference) = (d.radio, d.reference);
            // Setup fails a drone without one, so this only guards the invariant.
            let Some(memory_id) = d.trajectory_memory else {
                continue;
            };
            let drone = DroneIndex(i);
            let Some(r) = self.radios.get(radio) else {
                continue;
            };
            // Steady state: the writes and the start; the first piece costs more, which only
            // makes that start a little later than this estimate.
            let ahead = r.pending_commands() as f64 + self.config.streaming.packets_per_plan();
            let start = now + crate::station::saturating_secs(ahead / r.budget_per_s().max(1.0));
            let Some(plan) = self.trajectory.plan_piece(
                &self.streamer,
                &mut self.shaper,
                drone,
                &reference,
                now,
                start,
                period,
                dt,
                constraints,
                memory_id,
            ) else {
                continue;
            };
            let packets = plan
                .defines
                .iter()
                .map(|d| Uplink::DefineTrajectory(*d))
                .chain(plan.writes.iter().map(|w| Uplink::MemoryWrite(w.clone())))
                .chain(std::iter::once(Uplink::StartTrajectory(plan.start)));
            let mut encoded = Vec::new();
            for packet in packets {
                match packet.to_bytes() {
                    Ok(bytes) => encoded.push((bytes, packet.packet_kind())),
                    Err(e) => {
                        self.events.push(StationEvent::EncodeError {
                            t: secs(now),
                            kind: packet.packet_kind().as_str().to_string(),
                            error: e.to_string(),
                        });
                        encoded.clear();
                        break;
                    }
                }
            }
            if encoded.is_empty() {
                self.trajectory.not_acked(drone);
                continue;
            }
            if let Some(r) = self.radios.get_mut(radio) {
                for (bytes, kind) in encoded {
                    r.push_command(now, Some(drone), bytes, kind, 1);
                }
            }
        }
    }

    /// Trajectory mode, at the setpoint rate: records the shaped plan sample each go-to
    /// interpolates (what the drone should be flying now), as streaming records its
    /// setpoints.
    fn record_trajectory_samples(&mut self, now: Duration) {
        if !self.options.record_setpoints {
            return;
        }
        let records: Vec<SetpointRecord> = (0..self.drones.len())
            .filter(|&i| {
                matches!(
                    self.drones[i].phase,
                    DronePhase::Flocking | DronePhase::Holding
                )
            })
            .filter_map(|i| {
                let (setpoint, clamped) = self.trajectory.sample_at(DroneIndex(i), now)?;
                Some(SetpointRecord {
                    drone: DroneIndex(i),
                    setpoint,
                    clamped,
                })
            })
            .collect();
        if !records.is_empty() {
            self.events.push(StationEvent::Setpoints {
                t: secs(now),
                setpoints: records,
            });
        }
    }

    fn forward_poses(&mut self, now: Duration) {
        for i in 0..self.drones.len() {
            let drone = DroneIndex(i);
            if self.tracker.is_stale(drone, now) {
                continue;
            }
            let Some(track) = self.tracker.track(drone) else {
                continue;
            };
            let (Some(pose), Some(sample)) = (track.pose(), track.last_sample()) else {
                continue;
            };
            let d = &mut self.drones[i];
            if d.landing_on_estimate {
                continue;
            }
            // A sample is forwarded once: re-sending an old pose while the body is not seen
            // tells the onboard estimator the drone stands still, and the controller then
            // accelerates it to make up for the phantom stop.
            if d.forwarded_sample.is_some_and(|t| t >= sample) {
                continue;
            }
            d.forwarded_sample = Some(sample);
            let position = match self.tracker.state(drone) {
                Some(s) if self.config.tracking.forward_filtered => s.position,
                _ => pose.position,
            };
            let item = PoseItem {
                id: d.address[4],
                position,
                orientation: pose.orientation,
            };
            if let Some(r) = self.radios.get_mut(d.radio) {
                r.set_pose(now, drone, item);
            }
        }
    }

    /// What the tracker says about the drone now: a fresh pose, or only the last known one.
    fn evidence(&self, now: Duration, drone: DroneIndex) -> Evidence {
        let last_known = self.tracker.state(drone).map(|s| s.position);
        match last_known {
            Some(p) if !self.tracker.is_stale(drone, now) => Evidence::Fresh(p),
            _ => Evidence::Blind { last_known },
        }
    }

    /// The geofence widened by the breach margin.
    fn breach_fence(&self) -> Limits {
        let m = Vec3::repeat(GEOFENCE_BREACH_MARGIN_M);
        Limits {
            geofence_min: self.limits.geofence_min - m,
            geofence_max: self.limits.geofence_max + m,
            ..self.limits.clone()
        }
    }

    /// A drone flying blind whose last known pose is outside the geofence has its motors
    /// stopped at once. True when it did.
    fn stop_if_blind_outside_fence(&mut self, now: Duration, drone: DroneIndex) -> bool {
        let Evidence::Blind {
            last_known: Some(p),
        } = self.evidence(now, drone)
        else {
            return false;
        };
        if self.breach_fence().contains(&p) {
            return false;
        }
        self.begin_stopping(
            now,
            drone,
            true,
            &format!("blind, last known at {:?}", p.as_slice()),
        );
        true
    }

    /// Stop a drone's motors (`flight::stopping`): it may be in the air without evidence.
    /// The first failsafe cause stays the drone's failsafe; this one is recorded as an event.
    fn begin_stopping(&mut self, now: Duration, drone: DroneIndex, blind: bool, detail: &str) {
        let i = drone.0;
        self.events.push(StationEvent::Failsafe {
            t: secs(now),
            drone,
            failsafe: Failsafe::MotorsStopped,
            detail: detail.to_string(),
        });
        let d = &mut self.drones[i];
        d.failsafe.get_or_insert(Failsafe::MotorsStopped);
        d.stopped_blind = blind;
        d.procedure = Some(Procedure::new(stopping()));
        self.clear_setpoint(drone);
        self.set_drone_phase(now, drone, DronePhase::Stopping, detail);
    }

    /// Stopping: wait for the drone's supervisor to confirm the motors are stopped; a fresh
    /// pose on the ground then makes it landed, else stopped. Unconfirmed: start over (the
    /// lost-link check takes over once the drone no longer answers).
    fn stopping_step(&mut self, now: Duration, drone: DroneIndex) {
        let i = drone.0;
        let restart = match self.run_procedure(now, drone) {
            ProcedureStatus::Answered(Some(answer)) => match answer.motors_stopped() {
                Some(true) => {
                    self.drones[i].procedure = None;
                    let evidence = self.evidence(now, drone);
                    if evidence.on_ground(LANDED_HEIGHT_M) {
                        self.set_drone_phase(now, drone, DronePhase::Landed, "motors stopped");
                    } else {
                        self.drones[i].stopped_blind = evidence.is_blind();
                        self.set_drone_phase(now, drone, DronePhase::Stopped, "motors stopped");
                    }
                    false
                }
                Some(false) => true,
                None => false,
            },
            ProcedureStatus::GaveUp(_) | ProcedureStatus::Done => true,
            _ => false,
        };
        if restart {
            self.drones[i].procedure = Some(Procedure::new(stopping()));
        }
    }

    /// The end of the takeoff: every drone taking off counts as airborne only when its
    /// pose is near the takeoff height (`station::evidence`). The others are excluded
    /// (landed, or disarmed where they stand); the swarm flocks with the airborne drones,
    /// or lands when they are too few (`flight.min_airborne_fraction`).
    fn verify_takeoff(&mut self, now: Duration) {
        let n = self.drones.len();
        let height = self.config.flight.height_m;
        let mut airborne = 0;
        for i in 0..n {
            let drone = DroneIndex(i);
            if self.drones[i].phase != DronePhase::TakingOff {
                continue;
            }
            let evidence = self.evidence(now, drone);
            let verdict = takeoff_verdict(evidence, height, LANDED_HEIGHT_M);
            if verdict == TakeoffVerdict::Airborne {
                airborne += 1;
                continue;
            }
            self.drones[i].excluded = true;
            let at = match evidence {
                Evidence::Fresh(p) => format!("tracked at z = {:.2} m", p.z),
                Evidence::Blind { .. } => "no fresh pose".to_string(),
            };
            self.failsafe(
                now,
                drone,
                Failsafe::TakeoffFailed,
                format!("not near {height} m after the takeoff ({at})"),
            );
            if verdict == TakeoffVerdict::OnGround {
                self.drones[i].procedure = None;
                self.clear_setpoint(drone);
                self.set_drone_phase(now, drone, DronePhase::Landed, "did not take off");
            } else {
                self.begin_landing(now, drone, "takeoff not verified");
            }
        }
        let fraction = self.config.flight.min_airborne_fraction;
        if !enough_airborne(airborne, n, fraction) {
            let reason = format!(
                "takeoff verified for {airborne} of {n} drones (flight.min_airborne_fraction {fraction})"
            );
            self.begin_swarm_land(now, &reason);
        }
    }

    /// Crash detection (`station::crash`): a crashed drone gets its own e-stop (unicast, at
    /// command priority, repeated), leaves streaming, is recorded as a failsafe and is an
    /// obstacle to the others from then on (it is no longer `Flocking`).
    fn stop_crashed(&mut self, now: Duration) {
        let phases: Vec<DronePhase> = self.drones.iter().map(|d| d.phase).collect();
        for crash in self.crash.check(now, &self.tracker, &phases) {
            let drone = crash.drone;
            self.failsafe(now, drone, crash.failsafe, crash.detail);
            self.drones[drone.0].procedure = None;
            self.clear_setpoint(drone);
            let repeats = self.repeats();
            if let Some(bytes) = self.encode(now, &Intent::EmergencyStop) {
                if let Some(r) = self.radios.get_mut(self.drones[drone.0].radio) {
                    r.push_command(
                        now,
                        Some(drone),
                        bytes,
                        Intent::EmergencyStop.kind(),
                        repeats,
                    );
                }
            }
            self.set_drone_phase(now, drone, DronePhase::EmergencyStopped, "crash detected");
        }
    }

    fn feed_keepalive(&mut self, now: Duration) {
        if !self.config.failsafe.estop_watchdog {
            return;
        }
        let armed_any = self.drones.iter().any(|d| {
            matches!(
                d.phase,
                DronePhase::Armed
                    | DronePhase::TakingOff
                    | DronePhase::Flocking
                    | DronePhase::Holding
                    | DronePhase::Landing
                    | DronePhase::Stopping
                    | DronePhase::Landed
                    | DronePhase::Lost
            )
        });
        if !armed_any {
            return;
        }
        let period = self
            .config
            .failsafe
            .estop_watchdog_period_s
            .clamp(0.01, 0.9);
        let clock = self
            .keepalive_clock
            .get_or_insert_with(|| SetpointClock::new(1.0 / period, now));
        if clock.tick(now) {
            self.broadcast(now, &Intent::EstopKeepAlive, 2);
        }
    }
}

#[cfg(test)]
#[path = "core_tests.rs"]
mod tests;
