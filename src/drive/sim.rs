//! The simulated flight (`flockd sim`): the station core in lock-step with the simulated
//! swarm.
//!
//! The driver owns the simulated world (`sim::world`), one loopback
//! `transport::sim::SimRadio` per configured radio and the simulated mocap source (all
//! built by [`super::sim_world`], shared with `flockd fly`), connects every drone on its
//! radio at t = 0 ([`super::connect::connect_drones`]; non-answering drones are logged, the
//! station's connect phase decides), and steps them with the pure `station::Station` on a
//! fixed 1 ms grid of virtual time through the shared exchange step
//! ([`super::exchange::Edges::step`]):
//!
//! ```text
//! loop { frames = mocap.poll(now); out = edges.step(station, now, frames, commands);
//!        measure(world, out); world.step(1 ms); now += 1 ms }
//! ```
//!
//! It runs as fast as the CPU allows (or paced to the wall clock: `--realtime`, what a live
//! view ([`SimOptions::live`]) wants), stops when the station
//! reports the flight finished (or at a time limit) and returns a [`SimReport`]; the
//! recording (when asked for) holds the inputs of every step that had any, on the 1 ms grid,
//! so `flockd replay` re-runs it exactly. Faults for tests are injected at the edges, never
//! in the core: mocap outages as the simulated mocap's scheduled outages, link cuts by
//! `transport::fault::FaultInjector` around each radio, NaN poses by this driver, operator
//! commands at given times.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use firmware_protocol::wire::UplinkKind;
use serde::{Deserialize, Serialize};

use super::connect::connect_drones;
use super::exchange::{Edges, RecordItem, RecordPolicy, RecordSink, RunRecorder};
pub use super::faults::SimFault;
use super::faults::{self, MocapTamper};
use super::plan_worker::PlanWorker;
use super::sim_world::{build_world, SimScope, SimWorldError};
use crate::config::{DroneConfig, FlockdConfig};
use crate::flocking::metrics::SwarmMetrics;
use crate::live::LiveFeed;
use crate::model::{saturating_secs, DroneIndex, Vec3};
use crate::record::{DriverMessage, Recorder};
use crate::sim::world::SharedWorld;
use crate::station::evidence::{FlightOutcome, OutcomeCounts};
use crate::station::flight::{DronePhase, SwarmPhase};
use crate::station::io::{RadioStatsRecord, StationEvent};
use crate::station::safety::Failsafe;
use crate::station::tracker::TrackerCounters;
use crate::station::{OperatorCommand, Station, StationOptions};
use crate::transport::Transport;

/// The driver's time step (the world's firmware tick).
pub const STEP: Duration = Duration::from_millis(1);
/// Distance between two quadrotors that counts as a collision, m (CF radius 0.1 m).
pub const COLLISION_M: f64 = 0.2;

/// How to run one simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// Overrides `flight.mission_duration_s`.
    pub mission_s: Option<f64>,
    pub realtime: bool,
    /// Where to write the recording (`None`: no recording).
    pub record: Option<PathBuf>,
    /// Serve the run's topics on this live view too (`crate::live`; the caller starts and
    /// stops the server).
    pub live: Option<LiveFeed>,
    /// Faults injected besides the config's `[[sim.faults]]`.
    pub faults: Vec<SimFault>,
    /// Operator commands at given times (s).
    pub commands: Vec<(f64, OperatorCommand)>,
    /// Give up after this much simulated time, s (0: derived from the config).
    pub time_limit_s: f64,
    /// Keep simulating the world this long after the station finished, s (e.g. to let
    /// emergency-stopped drones fall).
    pub settle_after_finish_s: f64,
    /// Keep every station event in [`SimReport::events`] (tests).
    pub keep_events: bool,
    /// Where the config came from (stored in the recording).
    pub config_source: String,
    pub station: StationOptions,
    /// Told the run's progress once per simulated second (`None`: silent).
    pub progress: Option<ProgressHook>,
}

/// How far a simulation is, for a progress display.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimProgress {
    /// Simulated time so far, s.
    pub t_s: f64,
    /// The expected length of the run, s (takeoff, flocking and landing; set-up and the
    /// wait for evidence make the real one somewhat longer).
    pub expected_s: f64,
    pub phase: SwarmPhase,
    pub airborne: usize,
    pub drones: usize,
}

/// A callback for [`SimProgress`] (equal only to itself).
#[derive(Clone)]
pub struct ProgressHook(pub std::sync::Arc<dyn Fn(&SimProgress) + Send + Sync>);

impl std::fmt::Debug for ProgressHook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ProgressHook")
    }
}

impl PartialEq for ProgressHook {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            mission_s: None,
            realtime: false,
            record: None,
            live: None,
            faults: Vec::new(),
            commands: Vec::new(),
            time_limit_s: 0.0,
            settle_after_finish_s: 0.0,
            keep_events: false,
            config_source: String::new(),
            station: StationOptions::default(),
            progress: None,
        }
    }
}

/// What went wrong before or outside the flight.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("{0}")]
    Config(#[from] crate::config::ConfigError),
    #[error("station: {0}")]
    Station(#[from] crate::station::StationError),
    #[error("simulated world: {0}")]
    World(#[from] crate::sim::world::WorldError),
    #[error("recording: {0}")]
    Record(#[from] crate::record::RecordError),
    #[error("report {path}: {detail}")]
    Report { path: String, detail: String },
    #[error("drones[{index}]: {detail}")]
    Drone { index: usize, detail: String },
    #[error("simulated mocap: {0}")]
    Mocap(String),
    #[error("{0}")]
    SimWorld(#[from] SimWorldError),
    #[error("stations: {0}")]
    Stations(String),
}

/// Two simulated quadrotors that came closer than [`COLLISION_M`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CollisionReport {
    /// When the pair first came closer than [`COLLISION_M`], s of simulated time.
    pub t_s: f64,
    /// The two drones' configured names.
    pub drones: [String; 2],
    /// Their phases at that instant.
    pub phases: [DronePhase; 2],
    /// The smallest distance over this approach, m.
    pub closest_m: f64,
}

/// One drone at the end of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DroneReport {
    pub name: String,
    pub phase: DronePhase,
    pub failsafe: Option<Failsafe>,
    pub final_position: Vec3,
    /// On the ground (z < 5 cm) and still (< 0.1 m/s) at the end.
    pub landed: bool,
    /// The simulated firmware's supervisor state when the run ended, by
    /// `SupervisorState::name` (`locked` after an e-stop). Like the real firmware's, it says
    /// `flying` until the motors have been idle for `IS_FLYING_HOLD_MS` (2 s), so a drone
    /// that landed just before the end still reads `flying`: `landed` and `motors_off` are
    /// the fields that tell whether it is down.
    pub supervisor: String,
    /// The simulated firmware commands no motor thrust at the end.
    pub motors_off: bool,
    /// How the station saw its flight end (`station::evidence`).
    pub outcome: FlightOutcome,
}

/// When the swarm entered a phase.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseTime {
    pub phase: SwarmPhase,
    pub t: f64,
}

/// One radio's traffic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RadioReport {
    pub name: String,
    pub drones: usize,
    pub budget_packets_per_s: f64,
    /// Mean packets per second over the run, all kinds.
    pub mean_packets_per_s: f64,
    /// Largest number of packets sent in any 1 s window.
    pub peak_packets_per_s: u64,
    /// Mean packets per second per kind over the flocking phase.
    pub flock_setpoints_per_s: f64,
    pub flock_poses_per_s: f64,
    pub flock_commands_per_s: f64,
    pub stats: RadioStatsRecord,
}

/// The run's metrics (`--report`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimReport {
    pub config: String,
    pub drones: usize,
    pub finished: bool,
    pub phases_reached: Vec<SwarmPhase>,
    pub phase_times: Vec<PhaseTime>,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    pub real_time_factor: f64,
    pub flock_time_s: f64,
    /// Smallest distance between two simulated quadrotors over the run, m.
    pub min_separation_m: f64,
    /// Pairs that came closer than 0.2 m (counted once per approach).
    pub collisions: usize,
    /// Each of those approaches: when, which pair, how close.
    pub collision_events: Vec<CollisionReport>,
    /// Swarm metrics of the flocking drones' true states at the end of the flock phase.
    pub flock_metrics: Option<SwarmMetrics>,
    /// The same metrics every 100 ms of the flock phase (time s, metrics), oldest first.
    #[serde(skip)]
    pub flock_samples: Vec<(f64, SwarmMetrics)>,
    /// RMS / max distance between a flocking drone and its streamed setpoint, m.
    pub tracking_error_rms_m: f64,
    pub tracking_error_max_m: f64,
    pub all_landed: bool,
    /// The station's outcomes, counted (landed with a pose, stopped blind, lost, ...).
    pub outcomes: OutcomeCounts,
    pub per_drone: Vec<DroneReport>,
    pub radios: Vec<RadioReport>,
    pub tracker: TrackerCounters,
    pub failsafe_events: usize,
    pub recording: Option<PathBuf>,
    /// Every station event, when [`SimOptions::keep_events`] was set.
    #[serde(skip)]
    pub events: Vec<(f64, StationEvent)>,
}

impl SimReport {
    /// When the swarm entered `phase`, s.
    pub fn phase_time(&self, phase: SwarmPhase) -> Option<f64> {
        self.phase_times
            .iter()
            .find(|p| p.phase == phase)
            .map(|p| p.t)
    }
}

struct Metrics {
    min_separation: f64,
    /// Per pair: the index into `collision_events` of its ongoing approach.
    close_pairs: Vec<Option<usize>>,
    collisions: usize,
    collision_events: Vec<CollisionReport>,
    err_sum_sq: f64,
    err_n: u64,
    err_max: f64,
    flock_metrics: Option<SwarmMetrics>,
    flock_samples: Vec<(f64, SwarmMetrics)>,
    /// Packets per radio per millisecond slot of the last second (ring buffer).
    window: Vec<Vec<u32>>,
    window_sum: Vec<u64>,
    peak: Vec<u64>,
    flock_counts: Vec<[u64; 3]>,
}

/// Run one simulated flight. See the module docs.
pub fn run_sim(config: &FlockdConfig, options: &SimOptions) -> Result<SimReport, SimError> {
    let mut run = SimRun::start(config, options)?;
    while run.step()? {
        run.pace();
    }
    run.finish()
}

/// One simulated station's flight, stepped 1 ms at a time: [`run_sim`] for one station,
/// `drive::sim_stations` for several in lock-step.
pub struct SimRun {
    config: FlockdConfig,
    options: SimOptions,
    n: usize,
    radio_of: Vec<usize>,
    world: SharedWorld,
    tamper: MocapTamper,
    station: Station,
    edges: Edges,
    time_limit: Duration,
    expected_s: f64,
    commands: std::iter::Peekable<std::vec::IntoIter<(f64, OperatorCommand)>>,
    n_radios: usize,
    m: Metrics,
    k: usize,
    last_setpoint: Vec<Option<Vec3>>,
    flock_start: Option<Duration>,
    flock_end: Option<Duration>,
    failsafe_events: usize,
    phase_times: Vec<PhaseTime>,
    kept_events: Vec<(f64, StationEvent)>,
    finished_at: Option<Duration>,
    mocap_errors: Vec<String>,
    wall_start: Instant,
    now: Duration,
    finished: bool,
}

impl SimRun {
    /// Build the world, the radios, the mocap and the core, connect the drones.
    pub fn start(config: &FlockdConfig, options: &SimOptions) -> Result<Self, SimError> {
        let mut config = config.clone();
        if let Some(m) = options.mission_s {
            config.flight.mission_duration_s = m;
        }
        let n = config.drones.len();
        let radio_of = config.drone_radio_indices()?;
        let swarm = build_world(&config, SimScope::EveryDrone)?.ok_or(SimError::Drone {
            index: 0,
            detail: "no drones to simulate".into(),
        })?;
        let world = swarm.world.clone();
        // The config's failure drills, then the caller's.
        let mut drills = faults::from_config(&config)?;
        drills.extend(options.faults.iter().cloned());
        let radios: Vec<Box<dyn Transport>> = config
            .radios
            .iter()
            .enumerate()
            .map(|(r, rc)| {
                let cuts = faults::transport_faults(&drills, &swarm, r);
                let latency = faults::latency_windows(&drills, &swarm, r);
                swarm
                    .open_radio(&config, r, rc, cuts, latency)
                    .map(|t| Box::new(t) as Box<dyn Transport>)
            })
            .collect::<Result<_, _>>()?;
        let mocap = swarm.open_mocap(&config, faults::mocap_outages(&drills, &swarm))?;
        let tamper = MocapTamper::new(&drills, &swarm, config.sim.seed.wrapping_add(11));
        let station = Station::new(&config.station_config()?, options.station.clone())?;
        let recorder = match &options.record {
            Some(p) => {
                let start = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_nanos() as u64)
                    .unwrap_or(0);
                Some(Recorder::create_with(
                    p,
                    &config,
                    "sim",
                    &options.config_source,
                    start,
                )?)
            }
            None => None,
        };
        let sink = RunRecorder::publishing(recorder, options.live.clone(), &config)
            .map(RecordSink::spawn)
            .transpose()?;
        let policy = RecordPolicy {
            packets: config.recording.packets,
            every_step: false,
        };
        let radio_names = config.radios.iter().map(|r| r.name.clone()).collect();
        // Virtual time: each plan is solved when asked for and seen by the next step.
        let planner = PlanWorker::inline(station.planner()?);
        let mut edges = Edges::new(radios, radio_names, Box::new(mocap), sink, policy, planner);
        connect_drones(&config, edges.transports_mut(), Duration::ZERO)?;
        let driver = DriverMessage::new("sim", Some(STEP), &options.station);
        edges.record(RecordItem::Driver(driver));
        let time_limit = if options.time_limit_s > 0.0 {
            options.time_limit_s
        } else {
            let f = &config.flight;
            let mission = if f.mission_duration_s > 0.0 {
                f.mission_duration_s
            } else {
                60.0
            };
            20.0 + f.takeoff_duration_s + mission + 2.0 * f.land_duration_s
        };
        let time_limit = saturating_secs(time_limit);
        let expected_s = {
            let f = &config.flight;
            f.takeoff_duration_s + f.mission_duration_s + f.land_duration_s
        };
        let mut commands = options.commands.clone();
        commands.sort_by(|a, b| a.0.total_cmp(&b.0));
        let commands = commands.into_iter().peekable();

        let n_radios = config.radios.len();
        let m = Metrics {
            min_separation: f64::INFINITY,
            close_pairs: vec![None; n * n.saturating_sub(1) / 2],
            collisions: 0,
            collision_events: Vec::new(),
            err_sum_sq: 0.0,
            err_n: 0,
            err_max: 0.0,
            flock_metrics: None,
            flock_samples: Vec::new(),
            window: vec![vec![0; 1000]; n_radios],
            window_sum: vec![0; n_radios],
            peak: vec![0; n_radios],
            flock_counts: vec![[0; 3]; n_radios],
        };
        let k = config.flocking.k;
        let last_setpoint: Vec<Option<Vec3>> = vec![None; n];
        let flock_start: Option<Duration> = None;
        let flock_end: Option<Duration> = None;
        let failsafe_events = 0;
        let phase_times = Vec::new();
        let kept_events = Vec::new();
        let finished_at: Option<Duration> = None;
        let mocap_errors: Vec<String> = Vec::new();
        let wall_start = Instant::now();
        let now = Duration::ZERO;
        let finished = false;
        Ok(Self {
            config,
            options: options.clone(),
            n,
            radio_of,
            world,
            tamper,
            station,
            edges,
            time_limit,
            expected_s,
            commands,
            n_radios,
            m,
            k,
            last_setpoint,
            flock_start,
            flock_end,
            failsafe_events,
            phase_times,
            kept_events,
            finished_at,
            mocap_errors,
            wall_start,
            now,
            finished,
        })
    }

    /// One 1 ms step: mocap, the exchange step, the measurements, the world. False when
    /// the run is over (finished and settled, or at its time limit); the world is then not
    /// stepped again.
    pub fn step(&mut self) -> Result<bool, SimError> {
        let mut frames = match self.edges.poll_mocap(self.now) {
            Ok(f) => f,
            Err(e) => {
                self.mocap_errors.push(e.to_string());
                Vec::new()
            }
        };
        self.tamper.apply(&mut frames, self.now);
        let mut due_commands = Vec::new();
        while let Some((t, c)) = self.commands.peek() {
            if saturating_secs(*t) <= self.now {
                due_commands.push(*c);
                self.commands.next();
            } else {
                break;
            }
        }
        let out = self
            .edges
            .step(&mut self.station, self.now, frames, due_commands);
        if let Some(e) = self.edges.take_record_error() {
            return Err(e.into());
        }
        for e in &out.events {
            match e {
                StationEvent::SwarmPhase { to, .. } => {
                    self.phase_times.push(PhaseTime {
                        phase: *to,
                        t: self.now.as_secs_f64(),
                    });
                    if *to == SwarmPhase::Flock {
                        self.flock_start = Some(self.now);
                    }
                    if *to == SwarmPhase::Land
                        && self.flock_start.is_some()
                        && self.flock_end.is_none()
                    {
                        self.flock_end = Some(self.now);
                    }
                }
                StationEvent::Setpoints { setpoints, .. } => {
                    for s in setpoints {
                        if let Some(slot) = self.last_setpoint.get_mut(s.drone.0) {
                            *slot = Some(s.setpoint.position);
                        }
                    }
                }
                StationEvent::Failsafe { .. } => self.failsafe_events += 1,
                _ => {}
            }
        }
        if self.options.keep_events {
            self.kept_events.extend(
                out.events
                    .iter()
                    .map(|e| (self.now.as_secs_f64(), e.clone())),
            );
        }
        let slot = (self.now.as_millis() % 1000) as usize;
        for r in 0..self.n_radios {
            self.m.window_sum[r] -= u64::from(self.m.window[r][slot]);
            self.m.window[r][slot] = 0;
        }
        let flocking = self.station.phase() == SwarmPhase::Flock;
        for p in &out.packets {
            if p.radio < self.n_radios {
                self.m.window[p.radio][slot] += 1;
                self.m.window_sum[p.radio] += 1;
                self.m.peak[p.radio] = self.m.peak[p.radio].max(self.m.window_sum[p.radio]);
                if flocking {
                    let class = match p.kind {
                        UplinkKind::FullState => 0,
                        UplinkKind::ExtPosePacked => 1,
                        _ => 2,
                    };
                    self.m.flock_counts[p.radio][class] += 1;
                }
            }
        }
        if self.now.as_millis().is_multiple_of(10) {
            sample_safety(
                &self.world,
                &self.station,
                &self.last_setpoint,
                self.now,
                &self.config.drones,
                &mut self.m,
            );
        }
        if flocking && self.now.as_millis().is_multiple_of(100) {
            // The last sample of the flock phase is the one reported.
            if let Some(fm) = flock_metrics(&self.world, &self.station, self.k) {
                self.m.flock_samples.push((self.now.as_secs_f64(), fm));
                self.m.flock_metrics = Some(fm);
            }
        }
        if let Some(hook) = &self.options.progress {
            if self.now.as_millis().is_multiple_of(1000) {
                let status = self.station.status(self.now);
                hook.0(&SimProgress {
                    t_s: self.now.as_secs_f64(),
                    expected_s: self.expected_s,
                    phase: status.phase,
                    airborne: status
                        .drones
                        .iter()
                        .filter(|d| d.phase.is_airborne())
                        .count(),
                    drones: status.drones.len(),
                });
            }
        }
        if out.finished && self.finished_at.is_none() {
            self.finished = true;
            self.finished_at = Some(self.now);
        }
        if let Some(t) = self.finished_at {
            if self.now >= t.saturating_add(saturating_secs(self.options.settle_after_finish_s)) {
                return Ok(false);
            }
        }
        if self.now >= self.time_limit {
            return Ok(false);
        }
        if let Ok(mut w) = self.world.lock() {
            w.step(STEP.as_secs_f64());
        }
        self.now += STEP;
        Ok(true)
    }

    /// Sleep until the wall clock catches up with the simulated time (`--realtime`).
    pub fn pace(&self) {
        if self.options.realtime {
            let target = self.wall_start + self.now;
            let wall = Instant::now();
            if target > wall {
                std::thread::sleep(target - wall);
            }
        }
    }

    /// The simulated time, since the start of the run.
    pub fn now(&self) -> Duration {
        self.now
    }

    pub fn station(&self) -> &Station {
        &self.station
    }

    /// The exchange step's edges (e.g. to connect or cut a swarm bus).
    pub fn edges_mut(&mut self) -> &mut Edges {
        &mut self.edges
    }

    /// The simulated world of this station's drones.
    pub fn world(&self) -> &SharedWorld {
        &self.world
    }

    pub fn config(&self) -> &FlockdConfig {
        &self.config
    }

    /// End the run: the report (and the recording closed).
    pub fn finish(self) -> Result<SimReport, SimError> {
        let Self {
            config,
            n,
            radio_of,
            world,
            station,
            edges,
            m,
            flock_start,
            flock_end,
            failsafe_events,
            phase_times,
            kept_events,
            wall_start,
            now,
            finished,
            ..
        } = self;
        let wall_time_s = wall_start.elapsed().as_secs_f64();
        let sim_time_s = now.as_secs_f64();
        let (states, supervisors) = world
            .lock()
            .map(|w| {
                let sup = (0..w.len())
                    .map(|i| {
                        w.drone(i).map_or((String::new(), true), |d| {
                            (
                                d.supervisor_state().name().to_string(),
                                d.motor_commands().iter().all(|&m| m <= 0.0),
                            )
                        })
                    })
                    .collect::<Vec<_>>();
                (w.true_states(), sup)
            })
            .unwrap_or_default();
        let per_drone: Vec<DroneReport> = (0..n)
            .map(|i| {
                let (p, v) = states
                    .get(i)
                    .map(|s| (s.position, s.velocity))
                    .unwrap_or((Vec3::zeros(), Vec3::zeros()));
                DroneReport {
                    name: config.drones[i].name.clone(),
                    phase: station
                        .drone_phase(DroneIndex(i))
                        .unwrap_or(DronePhase::Failed),
                    failsafe: station.drone_failsafe(DroneIndex(i)),
                    final_position: p,
                    landed: p.z < 0.05 && v.norm() < 0.1,
                    supervisor: supervisors.get(i).map(|s| s.0.clone()).unwrap_or_default(),
                    motors_off: supervisors.get(i).is_none_or(|s| s.1),
                    outcome: station
                        .drone_outcome(DroneIndex(i))
                        .unwrap_or(FlightOutcome::NotFlown),
                }
            })
            .collect();
        let flock_time_s = match (flock_start, flock_end) {
            (Some(a), Some(b)) => (b - a).as_secs_f64(),
            (Some(a), None) => (now - a).as_secs_f64(),
            _ => 0.0,
        };
        let flock_s = flock_time_s.max(1e-9);
        let radio_stats = station.radio_stats();
        let radios_report = config
            .radios
            .iter()
            .enumerate()
            .map(|(r, rc)| RadioReport {
                name: rc.name.clone(),
                drones: radio_of.iter().filter(|x| **x == r).count(),
                budget_packets_per_s: rc.budget_packets_per_s,
                mean_packets_per_s: radio_stats
                    .get(r)
                    .map_or(0.0, |s| s.stats.total_sent() as f64 / sim_time_s.max(1e-9)),
                peak_packets_per_s: m.peak.get(r).copied().unwrap_or(0),
                flock_setpoints_per_s: m.flock_counts[r][0] as f64 / flock_s,
                flock_poses_per_s: m.flock_counts[r][1] as f64 / flock_s,
                flock_commands_per_s: m.flock_counts[r][2] as f64 / flock_s,
                stats: radio_stats.get(r).cloned().unwrap_or(RadioStatsRecord {
                    radio: r,
                    budget_packets_per_s: rc.budget_packets_per_s,
                    stats: Default::default(),
                }),
            })
            .collect();
        let recording = edges.finish()?;
        Ok(SimReport {
            config: String::new(),
            drones: n,
            finished,
            phases_reached: station.phases_reached().to_vec(),
            phase_times,
            sim_time_s,
            wall_time_s,
            real_time_factor: sim_time_s / wall_time_s.max(1e-9),
            flock_time_s,
            min_separation_m: m.min_separation,
            collisions: m.collisions,
            collision_events: m.collision_events,
            flock_metrics: m.flock_metrics,
            flock_samples: m.flock_samples,
            tracking_error_rms_m: if m.err_n > 0 {
                (m.err_sum_sq / m.err_n as f64).sqrt()
            } else {
                0.0
            },
            tracking_error_max_m: m.err_max,
            all_landed: per_drone.iter().all(|d| d.landed),
            outcomes: OutcomeCounts::count(per_drone.iter().map(|d| d.outcome)),
            per_drone,
            radios: radios_report,
            tracker: station.tracker().total_counters(),
            failsafe_events,
            recording,
            events: kept_events,
        })
    }
}

/// Pairwise separation, collisions, and tracking error of streamed drones.
fn sample_safety(
    world: &SharedWorld,
    station: &Station,
    last_setpoint: &[Option<Vec3>],
    now: Duration,
    drones: &[DroneConfig],
    m: &mut Metrics,
) {
    let Ok(w) = world.lock() else {
        return;
    };
    let states = w.true_states();
    let n = states.len();
    let mut pair = 0;
    for i in 0..n {
        for j in (i + 1)..n {
            let d = (states[i].position - states[j].position).norm();
            m.min_separation = m.min_separation.min(d);
            if let Some(ongoing) = m.close_pairs.get_mut(pair) {
                match (*ongoing, d < COLLISION_M) {
                    (None, true) => {
                        m.collisions += 1;
                        *ongoing = Some(m.collision_events.len());
                        let name = |k: usize| drones.get(k).map(|c| c.name.clone());
                        let phase = |k: usize| {
                            station
                                .drone_phase(DroneIndex(k))
                                .unwrap_or(DronePhase::Failed)
                        };
                        m.collision_events.push(CollisionReport {
                            t_s: now.as_secs_f64(),
                            drones: [name(i).unwrap_or_default(), name(j).unwrap_or_default()],
                            phases: [phase(i), phase(j)],
                            closest_m: d,
                        });
                    }
                    (Some(e), true) => {
                        if let Some(event) = m.collision_events.get_mut(e) {
                            event.closest_m = event.closest_m.min(d);
                        }
                    }
                    (_, false) => *ongoing = None,
                }
            }
            pair += 1;
        }
    }
    if station.phase() == SwarmPhase::Flock {
        for (i, s) in states.iter().enumerate() {
            if station.drone_phase(DroneIndex(i)) != Some(DronePhase::Flocking) {
                continue;
            }
            if let Some(Some(sp)) = last_setpoint.get(i) {
                let e = (s.position - sp).norm();
                m.err_sum_sq += e * e;
                m.err_n += 1;
                m.err_max = m.err_max.max(e);
            }
        }
    }
}

/// Flocking metrics of the drones still flocking, from their true states.
fn flock_metrics(world: &SharedWorld, station: &Station, k: usize) -> Option<SwarmMetrics> {
    let w = world.lock().ok()?;
    let states = w.true_states();
    let (p, v): (Vec<Vec3>, Vec<Vec3>) = states
        .iter()
        .enumerate()
        .filter(|(i, _)| station.drone_phase(DroneIndex(*i)) == Some(DronePhase::Flocking))
        .map(|(_, s)| (s.position, s.velocity))
        .unzip();
    if p.len() < 2 {
        return None;
    }
    Some(SwarmMetrics::measure(&p, &v, k.min(p.len() - 1)))
}
