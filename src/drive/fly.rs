//! The real-time flight (`flockd fly`): the configured radios and mocap, the operator socket
//! and Ctrl-C.
//!
//! Threads and tasks (the core never runs on the async reactor):
//! - **core thread**: owns the `Station` and the [`Edges`] (transports, mocap source, the
//!   sender to the recording writer); runs the shared exchange step ([`Edges::step`])
//!   whenever inputs arrive (mocap frames, the outcomes of the previous packets, operator
//!   commands) or the core's `next_deadline` passes, with `now` = wall time since start
//!   (held back to the simulated world's time when the mocap is simulated: its poses carry
//!   world time, so after a stall the station follows the world while it catches up
//!   instead of finding every drone unseen for the length of the stall);
//! - **tokio** (edges): Ctrl-C (first: land everyone; second: emergency stop), the operator
//!   socket (`flockd ctl`), and the recording writer (a blocking task flushing at least once
//!   per second);
//! - **world thread** for `sim://` radios: the simulated swarm (`sim::world`) stepped in real
//!   time at 1 kHz. The world, its loopback radios (`transport::sim::SimRadio` behind
//!   `transport::fault::FaultInjector`) and the simulated mocap (`mocap::sim::SimMocapSource`,
//!   `mocap.kind = "sim"`) come from [`super::sim_world`], as in `flockd sim`.
//!
//! Before the first station step the core thread runs the pre-flight checks
//! ([`super::preflight`], unless `skip_preflight`) on the same edges and records their
//! report; when they fail the run ends there, before any takeoff, with
//! [`FlyReport::refused_by_preflight`]. Then it connects every configured drone on its
//! radio ([`super::connect::connect_drones`]: safelink handshake on the Crazyradio and the
//! simulated radio); drones that do not answer are logged and the station's connect phase
//! decides.
//!
//! Real links: `radio://` opens a Crazyradio (`transport::crazyradio::rusb_dongle::open_radio`),
//! `serial://` a UART (`transport::serial::open_serial`), `udp://` a UDP link
//! (`transport::udp::open_udp`: `flockd lab`, CrazySim); real mocap comes from
//! `mocap::open::open_source`. Every step's inputs are recorded (`/station/inputs`, driver
//! `fly` with `every_step`) by a writer thread ([`super::exchange::write_items`]), so
//! `flockd replay` re-runs the flight exactly and a slow disk never delays a packet.
//!
//! Exit: the core stops when the station reports the flight finished, or at the time limit
//! (then it lands first, and gives up `LAND_GRACE` later); the world thread, the socket
//! server and the writer are stopped and joined; nothing waits on a peer.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc as std_mpsc, Arc};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};
use tokio::sync::{mpsc, watch};

use super::connect::connect_drones;
use super::exchange::{write_items, Edges, RecordItem, RecordPolicy, RecordSink, RunRecorder};
use super::faults::{self, MocapTamper, SimFault};
use super::fly_status::FlyStatusLog;
use super::last_resort::{land_everyone, LastResortReport};
use super::link_query::LinkClock;
use super::loop_timing::{LoopTiming, LoopTimingSummary};
use super::operator_socket::{self, OperatorRequest, Request, Response};
use super::plan_worker::PlanWorker;
use super::preflight::{run_preflight, PreflightMessage};
use super::sim_world::{build_world, SimScope, SimSwarm, SimWorldError};
use crate::config::{FlockdConfig, SwarmLinks, UriScheme};
use crate::mocap::MocapSource;
use crate::record::{DriverMessage, Recorder};
use crate::station::core::PlanningCounters;
use crate::station::flight::{takeoff_answer, SwarmPhase};
use crate::station::preflight::PreflightReport;
use crate::station::{OperatorCommand, Station, StationConfig, StationOptions};
use crate::transport::{Transport, TransportError};
use firmware_protocol::wire::UplinkKind;

use super::world_clock::WorldPacer;

/// After the time limit's land command, give up this much later.
pub const LAND_GRACE: Duration = Duration::from_secs(15);
/// Longest sleep of the core thread between checks for inputs.
pub const POLL: Duration = Duration::from_millis(1);

/// How to fly.
#[derive(Debug, Clone, PartialEq)]
pub struct FlyOptions {
    pub mission_s: Option<f64>,
    pub record: Option<PathBuf>,
    /// Serve the flight's topics on this live view too (`crate::live`; the caller starts
    /// and stops the server).
    pub live: Option<crate::live::LiveFeed>,
    pub socket: PathBuf,
    pub auto_takeoff: bool,
    /// Land after this long (and stop `LAND_GRACE` later).
    pub time_limit: Option<Duration>,
    /// Install the Ctrl-C handler (off in tests).
    pub handle_signals: bool,
    /// Failure drill for tests: the core fails (panics) at this run time, so the
    /// last-resort landing ([`super::last_resort`]) can be shown to work. `None` in flight.
    pub fail_core_at: Option<Duration>,
    /// Where the config came from (stored in the recording's metadata).
    pub config_source: String,
    /// Write a status line on stderr this often, and a line per operator request
    /// ([`super::fly_status`]); `None`: silent (tests).
    pub status_interval: Option<Duration>,
    /// Solve each plan inside the core's step instead of on the planner thread
    /// (`StationOptions::plan_in_step`; for comparing loop timing).
    pub plan_in_step: bool,
    /// Take off without the pre-flight checks ([`super::preflight`]). Dangerous: a low
    /// battery, a bad link or a drone the mocap does not see flies anyway.
    pub skip_preflight: bool,
    /// Opens the bus to the swarm's other stations when the config has a `[swarm]` table
    /// (`None`: `drive::swarm_bus::open_bus`, by `swarm.bus`).
    pub swarm_bus: Option<super::swarm_bus::BusOpener>,
}

/// What the flight did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlyReport {
    pub finished: bool,
    pub phases_reached: Vec<SwarmPhase>,
    pub duration_s: f64,
    pub steps: u64,
    pub recording: Option<PathBuf>,
    /// Operator and signal commands handled.
    pub commands: Vec<OperatorCommand>,
    /// How promptly the loop turned mocap into setpoints ([`super::loop_timing`]).
    pub loop_timing: LoopTimingSummary,
    /// What became of the plans the core asked for.
    pub planning: PlanningCounters,
    /// Wall time of the plan solves, ms (p50, p99, max), when any.
    pub solve_ms: Option<[f64; 3]>,
    /// The pre-flight checks run before the first station step (`None`: skipped). When
    /// they failed nothing was sent to take off and the run ended there.
    #[serde(default)]
    pub preflight: Option<PreflightReport>,
}

impl FlyReport {
    /// The pre-flight checks failed, so the swarm never took off.
    pub fn refused_by_preflight(&self) -> bool {
        self.preflight.as_ref().is_some_and(|p| !p.ok)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum FlyError {
    #[error("{0}")]
    Config(#[from] crate::config::ConfigError),
    #[error("station: {0}")]
    Station(#[from] crate::station::StationError),
    #[error("radios[{index}] ({uri}): {source}")]
    Radio {
        index: usize,
        uri: String,
        source: TransportError,
    },
    #[error("radios[{index}] ({uri}): {detail}")]
    RadioUri {
        index: usize,
        uri: String,
        detail: String,
    },
    #[error("mocap: {0}")]
    Mocap(#[from] crate::mocap::MocapError),
    #[error("simulated world: {0}")]
    World(String),
    #[error("{0}")]
    SimWorld(#[from] SimWorldError),
    #[error("operator socket: {0}")]
    Ctl(#[from] operator_socket::CtlError),
    #[error("recording: {0}")]
    Record(#[from] crate::record::RecordError),
    #[error("{0}")]
    Runtime(String),
    #[error("{0}")]
    Swarm(#[from] crate::swarm::SwarmBusError),
    /// The core failed in flight; every drone was sent land, then the emergency stop.
    #[error("the station core failed in flight ({detail}); last resort: land broadcast {} times, then emergency stop {} times on every radio", landing.land_broadcasts, landing.estop_broadcasts)]
    CoreFailed {
        detail: String,
        landing: LastResortReport,
    },
}

/// Open one transport per configured radio.
pub(crate) fn open_transports(
    config: &FlockdConfig,
    links: &SwarmLinks,
    sim: Option<&SimSwarm>,
    drills: &[SimFault],
) -> Result<Vec<Box<dyn Transport>>, FlyError> {
    use firmware_protocol::link::LinkUri;
    let mut out: Vec<Box<dyn Transport>> = Vec::new();
    for (index, (r, link)) in config.radios.iter().zip(&links.radios).enumerate() {
        let bad = |detail: String| FlyError::RadioUri {
            index,
            uri: r.uri.clone(),
            detail,
        };
        let failed = |source| FlyError::Radio {
            index,
            uri: r.uri.clone(),
            source,
        };
        match (link.scheme, &link.link) {
            (UriScheme::Sim, _) => {
                let swarm = sim.ok_or_else(|| bad("no simulated drones on this radio".into()))?;
                let radio = swarm
                    .open_radio(
                        config,
                        index,
                        r,
                        faults::transport_faults(drills, swarm, index),
                        faults::latency_windows(drills, swarm, index),
                    )
                    .map_err(|e| bad(e.to_string()))?;
                out.push(Box::new(radio));
            }
            #[cfg(not(feature = "radio"))]
            (UriScheme::Radio, _) => {
                return Err(bad(
                    "built without the `radio` feature (Crazyradio over USB)".into(),
                ));
            }
            #[cfg(feature = "radio")]
            (UriScheme::Radio, LinkUri::Radio(uri)) => {
                let t =
                    crate::transport::crazyradio::rusb_dongle::open_radio(uri).map_err(failed)?;
                out.push(Box::new(t));
            }
            #[cfg(not(feature = "serial"))]
            (UriScheme::Serial, _) => {
                return Err(bad("built without the `serial` feature (UART links)".into()));
            }
            #[cfg(feature = "serial")]
            (UriScheme::Serial, LinkUri::Serial(uri)) => {
                let t = crate::transport::serial::open_serial(uri, Default::default())
                    .map_err(failed)?;
                out.push(Box::new(t));
            }
            (UriScheme::Udp, LinkUri::Udp(uri)) => {
                let udp = crate::transport::udp::UdpConfig {
                    budget_packets_per_s: r.budget_packets_per_s,
                    ..Default::default()
                };
                let t = crate::transport::udp::open_udp(uri, udp).map_err(failed)?;
                out.push(Box::new(t));
            }
            _ => return Err(bad("the URI's scheme and link do not agree".into())),
        }
    }
    Ok(out)
}

/// The configured mocap source: the simulated mocap over `sim` (with the drills' outages)
/// for `kind = "sim"`, else the real system, its clock starting at `start`.
pub(crate) fn open_mocap(
    config: &FlockdConfig,
    sim: Option<&SimSwarm>,
    drills: &[SimFault],
    start: Instant,
) -> Result<Box<dyn MocapSource>, FlyError> {
    Ok(match (&config.mocap, sim) {
        (crate::mocap::config::MocapConfig::Sim(_), Some(swarm)) => {
            Box::new(swarm.open_mocap(config, faults::mocap_outages(drills, swarm))?)
        }
        (crate::mocap::config::MocapConfig::Sim(_), None) => {
            return Err(FlyError::World(
                "mocap.kind = \"sim\" needs simulated drones (sim:// URIs)".into(),
            ))
        }
        (other, _) => crate::mocap::open::open_source(other, start)?,
    })
}

/// Everything the core thread needs.
struct Core {
    config: FlockdConfig,
    station: Station,
    edges: Edges,
    tamper: Option<MocapTamper>,
    fail_core_at: Option<Duration>,
    requests: mpsc::Receiver<OperatorRequest>,
    signals: std_mpsc::Receiver<OperatorCommand>,
    start: Instant,
    time_limit: Option<Duration>,
    status: Option<FlyStatusLog>,
    /// The simulated world's clock, when the mocap is simulated (see [`Core::now`]).
    world: Option<WorldLink>,
    timing: LoopTiming,
    /// Run the pre-flight checks before the first step.
    preflight: bool,
    preflight_report: Option<PreflightReport>,
}

/// The simulated world's time and how far the core has looked at it (both ns), shared by the
/// world thread and the core thread: while the world catches up after a stall it waits for
/// the core ([`WorldPacer::advance_followed`]).
#[derive(Debug, Clone, Default)]
struct WorldLink {
    world: Arc<AtomicU64>,
    seen: Arc<AtomicU64>,
}

fn load_ns(t: &AtomicU64) -> Duration {
    Duration::from_nanos(t.load(Ordering::Acquire))
}

fn store_ns(t: &AtomicU64, at: Duration) {
    t.store(
        u64::try_from(at.as_nanos()).unwrap_or(u64::MAX),
        Ordering::Release,
    );
}

impl Core {
    /// Station time: the wall time since start, held back to the simulated world's time
    /// when the mocap is simulated. Its poses are stamped in world time, so after a stall
    /// (the process stopped, a loaded machine) the station follows the world as it catches
    /// up, instead of judging every drone unseen for the length of the stall.
    fn now(&self) -> Duration {
        run_time(self.start, self.world.as_ref())
    }
}

/// Each drone's setpoint interval as its radio grants it (`RatesConfig::plan`).
fn setpoint_intervals(config: &StationConfig) -> Vec<Duration> {
    let rates = &config.rates;
    config
        .drones
        .iter()
        .map(|d| {
            let on_radio = config.drones.iter().filter(|o| o.radio == d.radio).count();
            let budget = config
                .radios
                .get(d.radio)
                .map_or(0.0, |r| r.budget_packets_per_s);
            let hz = rates.plan(on_radio, budget).setpoint_hz;
            crate::model::saturating_secs(1.0 / hz.max(1e-3))
        })
        .collect()
}

/// p50, p99 and max of the solve times, ms.
fn solve_percentiles_ms(solve_s: &mut [f64]) -> Option<[f64; 3]> {
    if solve_s.is_empty() {
        return None;
    }
    solve_s.sort_by(f64::total_cmp);
    let at = |q: f64| {
        solve_s[((q * solve_s.len() as f64).ceil() as usize).clamp(1, solve_s.len()) - 1] * 1e3
    };
    Some([at(0.5), at(0.99), at(1.0)])
}

/// The wall time since `start`, held back to the simulated world's (see [`Core::now`]).
fn run_time(start: Instant, world: Option<&WorldLink>) -> Duration {
    let wall = start.elapsed();
    match world {
        Some(link) => wall.min(load_ns(&link.world)),
        None => wall,
    }
}

/// The core thread's clock while the pre-flight checks run: [`Core::now`]'s time; waiting
/// sleeps and tells the world thread how far the core has looked.
struct PreflightClock {
    start: Instant,
    world: Option<WorldLink>,
}

impl LinkClock for PreflightClock {
    fn now(&self) -> Duration {
        run_time(self.start, self.world.as_ref())
    }
    fn wait(&mut self, dt: Duration) {
        if let Some(link) = &self.world {
            store_ns(&link.seen, self.now());
        }
        std::thread::sleep(dt);
    }
}

/// Run the pre-flight checks on the core's edges and record the report; `Some` ends the
/// run (the checks failed, or could not run).
fn preflight_refusal(core: &mut Core) -> Option<FlyReport> {
    let mut clock = PreflightClock {
        start: core.start,
        world: core.world.clone(),
    };
    let report = run_preflight(&core.config, &mut core.edges, &mut clock);
    let t = core.now();
    let refusal = |preflight| FlyReport {
        finished: false,
        phases_reached: core.station.phases_reached().to_vec(),
        duration_s: t.as_secs_f64(),
        steps: 0,
        recording: None,
        commands: Vec::new(),
        loop_timing: core.timing.summary(),
        planning: core.station.planning_counters(),
        solve_ms: None,
        preflight,
    };
    let report = match report {
        Ok(r) => r,
        Err(e) => {
            eprintln!("flockd fly: the pre-flight checks could not run: {e}");
            return Some(refusal(None));
        }
    };
    if core.status.is_some() {
        eprint!("{}", report.table());
    }
    core.edges.record(RecordItem::Preflight(
        t,
        PreflightMessage {
            t: t.as_secs_f64(),
            report: report.clone(),
        },
    ));
    let refused = (!report.ok).then(|| refusal(Some(report.clone())));
    core.preflight_report = Some(report);
    refused
}

fn run_core(core: &mut Core) -> FlyReport {
    let mut next_deadline = Duration::ZERO;
    let mut steps = 0u64;
    let mut handled = Vec::new();
    let mut limit_land_sent = false;
    let mut finished = false;
    if core.preflight {
        if let Some(refused) = preflight_refusal(core) {
            return refused;
        }
    }
    // Link set-up before the first step; the station's connect phase decides the rest.
    if let Err(e) = connect_drones(
        &core.config,
        core.edges.transports_mut(),
        core.start.elapsed(),
    ) {
        tracing::warn!("link set-up: {e}");
    }
    let mut now;
    loop {
        now = core.now();
        let mut commands = Vec::new();
        while let Ok(c) = core.signals.try_recv() {
            commands.push(c);
        }
        while let Ok(r) = core.requests.try_recv() {
            let (command, answer) = match r.request {
                Request::Status => (None, Response::status(core.station.status(now))),
                Request::Land => (
                    Some(OperatorCommand::Land),
                    Response::done("landing every drone"),
                ),
                Request::Estop => (
                    Some(OperatorCommand::EmergencyStop),
                    Response::done("emergency stop sent to every drone"),
                ),
                Request::Takeoff => match takeoff_answer(core.station.phase()) {
                    Ok(m) => (Some(OperatorCommand::Takeoff), Response::done(m)),
                    Err(why) => (None, Response::error(why)),
                },
            };
            if let Some(status) = core.status.as_mut() {
                status.log_request(now, r.request, &answer);
            }
            commands.extend(command);
            let _ = r.reply.send(answer);
        }
        if let Some(limit) = core.time_limit {
            if now >= limit && !limit_land_sent {
                limit_land_sent = true;
                commands.push(OperatorCommand::Land);
            }
            if now >= limit + LAND_GRACE {
                break;
            }
        }
        let mut frames = match core.edges.poll_mocap(now) {
            Ok(f) => f,
            Err(e) => {
                tracing::warn!("mocap: {e}");
                Vec::new()
            }
        };
        if let Some(link) = &core.world {
            store_ns(&link.seen, now);
        }
        if let Some(t) = core.tamper.as_mut() {
            t.apply(&mut frames, now);
        }
        if core.fail_core_at.is_some_and(|t| now >= t) {
            panic!(
                "failure drill: the core fails at {:.3} s",
                now.as_secs_f64()
            );
        }
        if frames.is_empty()
            && !core.edges.has_pending_outcomes()
            && commands.is_empty()
            && now < next_deadline
        {
            std::thread::sleep((next_deadline - now).min(POLL));
            continue;
        }
        if let Some(status) = core.status.as_mut() {
            if status.due(now) {
                status.status(now, &core.station.status(now));
            }
        }
        handled.extend(commands.iter().copied());
        // The writer thread reports its own errors; a recording problem never stops a flight.
        core.timing.frames(frames.iter().map(|f| f.received_at));
        let out = core.edges.step(&mut core.station, now, frames, commands);
        let setpoints = out
            .packets
            .iter()
            .filter(|p| p.kind == UplinkKind::FullState);
        core.timing.setpoints(
            core.now(),
            setpoints.filter_map(|p| p.unicast_to.map(|d| d.0)),
        );
        steps += 1;
        next_deadline = out.next_deadline;
        if out.finished {
            finished = true;
            break;
        }
    }
    FlyReport {
        finished,
        phases_reached: core.station.phases_reached().to_vec(),
        duration_s: now.as_secs_f64(),
        steps,
        recording: None,
        commands: handled,
        loop_timing: core.timing.summary(),
        planning: core.station.planning_counters(),
        solve_ms: solve_percentiles_ms(&mut core.edges.solve_times_s().to_vec()),
        preflight: core.preflight_report.clone(),
    }
}

/// Fly one run. See the module docs.
pub fn run_fly(config: &FlockdConfig, options: &FlyOptions) -> Result<FlyReport, FlyError> {
    let mut config = config.clone();
    if let Some(m) = options.mission_s {
        config.flight.mission_duration_s = m;
    }
    config.validate()?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| FlyError::Runtime(e.to_string()))?;

    let links = config.links()?;
    let sim = build_world(&config, SimScope::SimUrisOnly)?;
    // Failure drills act on the simulated drones only.
    let drills = faults::from_config(&config)?;
    let transports = open_transports(&config, &links, sim.as_ref(), &drills)?;
    let tamper = sim
        .as_ref()
        .map(|swarm| MocapTamper::new(&drills, swarm, config.sim.seed.wrapping_add(11)));
    let start = Instant::now();
    let mocap = open_mocap(&config, sim.as_ref(), &drills, start)?;
    let station_options = StationOptions {
        auto_takeoff: options.auto_takeoff,
        plan_in_step: options.plan_in_step,
        ..StationOptions::default()
    };
    let station_config = config.station_config()?;
    let station = Station::new(&station_config, station_options.clone())?;

    let recorder = match &options.record {
        Some(path) => {
            let start_ns = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map(|d| d.as_nanos() as u64)
                .unwrap_or(0);
            Some(Recorder::create_with(
                path,
                &config,
                "fly",
                &options.config_source,
                start_ns,
            )?)
        }
        None => None,
    };
    let (sink, writer) = match RunRecorder::publishing(recorder, options.live.clone(), &config) {
        Some(recorder) => {
            let (tx, rx) = std_mpsc::channel();
            let writer = runtime.spawn_blocking(move || write_items(recorder, rx));
            (Some(RecordSink::Writer(tx)), Some(writer))
        }
        None => (None, None),
    };
    let policy = RecordPolicy {
        packets: config.recording.packets,
        every_step: true,
    };
    let radio_names = config.radios.iter().map(|r| r.name.clone()).collect();
    // The planner solves on its own thread: the flight loop never waits for a plan.
    let planner = PlanWorker::spawn(station.planner()?)
        .map_err(|e| FlyError::Runtime(format!("planner thread: {e}")))?;
    let mut edges = Edges::new(transports, radio_names, mocap, sink, policy, planner);
    if let Some(swarm) = &config.swarm {
        let bus = match &options.swarm_bus {
            Some(opener) => opener.open(swarm)?,
            None => super::swarm_bus::open_bus(swarm)?,
        };
        edges.set_swarm_bus(bus);
    }
    edges.record(RecordItem::Driver(DriverMessage::new(
        "fly",
        None,
        &station_options,
    )));

    // Operator socket and signals (tokio edges).
    let (req_tx, req_rx) = mpsc::channel::<OperatorRequest>(16);
    let (sig_tx, sig_rx) = std_mpsc::channel::<OperatorCommand>();
    let (stop_tx, stop_rx) = watch::channel(false);
    // SIGINT is taken over before the socket exists: a Ctrl-C from the moment the socket
    // answers lands the swarm instead of killing the daemon.
    let interrupts = if options.handle_signals {
        let _guard = runtime.enter();
        let stream = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::interrupt())
            .map_err(|e| FlyError::Runtime(format!("cannot handle Ctrl-C (SIGINT): {e}")))?;
        Some(stream)
    } else {
        None
    };
    let listener = {
        let _guard = runtime.enter();
        operator_socket::bind(&options.socket)?
    };
    let server = runtime.spawn(operator_socket::serve(listener, req_tx, stop_rx.clone()));
    let signals = if let Some(mut interrupts) = interrupts {
        let mut stop = stop_rx.clone();
        Some(runtime.spawn(async move {
            let mut presses = 0;
            loop {
                tokio::select! {
                    r = interrupts.recv() => {
                        if r.is_none() { return; }
                        presses += 1;
                        let command = if presses == 1 {
                            eprintln!("flockd fly: Ctrl-C: landing every drone (Ctrl-C again: emergency stop)");
                            OperatorCommand::Land
                        } else {
                            eprintln!("flockd fly: Ctrl-C again: EMERGENCY STOP");
                            OperatorCommand::EmergencyStop
                        };
                        if sig_tx.send(command).is_err() { return; }
                    }
                    _ = stop.changed() => return,
                }
            }
        }))
    } else {
        None
    };

    // The simulated world in real time.
    let world_stop = Arc::new(AtomicBool::new(false));
    let link = (matches!(config.mocap, crate::mocap::config::MocapConfig::Sim(_)) && sim.is_some())
        .then(WorldLink::default);
    let world_thread = sim.map(|swarm| {
        let stop = world_stop.clone();
        let link = link.clone();
        std::thread::spawn(move || run_world_clock(&swarm, start, &stop, link.as_ref()))
    });

    let mut core = Core {
        config: config.clone(),
        station,
        edges,
        tamper,
        fail_core_at: options.fail_core_at,
        requests: req_rx,
        signals: sig_rx,
        start,
        time_limit: options.time_limit,
        status: options
            .status_interval
            .map(|every| FlyStatusLog::new(every, Box::new(std::io::stderr()))),
        world: link,
        timing: LoopTiming::new(setpoint_intervals(&station_config)),
        preflight: !options.skip_preflight,
        preflight_report: None,
    };
    let core_thread = std::thread::Builder::new()
        .name("flockd-core".into())
        .spawn(move || {
            let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_core(&mut core)));
            run.map_err(|panic| {
                let detail = panic_text(panic.as_ref());
                if let Some(link) = &core.world {
                    // Nobody follows the world any more: it never waits for the core again.
                    store_ns(&link.seen, Duration::MAX);
                }
                eprintln!("flockd fly: the station core failed ({detail}): landing every drone without it");
                let landing = land_everyone(&mut core.edges, &core.config, core.start);
                FlyError::CoreFailed { detail, landing }
            })
        })
        .map_err(|e| FlyError::Runtime(e.to_string()))?;
    let joined = core_thread.join();

    // Shut the edges down; nothing waits on a peer.
    world_stop.store(true, Ordering::Relaxed);
    if let Some(t) = world_thread {
        let _ = t.join();
    }
    let _ = stop_tx.send(true);
    // The recording writer stops once the core thread (which owned its sender) is gone.
    let core_result = joined.unwrap_or_else(|panic| {
        Err(FlyError::Runtime(format!(
            "the core thread failed in its last resort: {}",
            panic_text(panic.as_ref())
        )))
    });
    runtime.block_on(async {
        let _ = tokio::time::timeout(Duration::from_secs(2), server).await;
        if let Some(s) = signals {
            s.abort();
        }
    });
    let recording = writer.map(|w| {
        runtime
            .block_on(w)
            .map_err(|e| FlyError::Runtime(format!("recording writer: {e}")))
            .and_then(|r| r.map_err(FlyError::from))
    });
    let _ = std::fs::remove_file(&options.socket);
    runtime.shutdown_timeout(Duration::from_secs(1));
    // A core failure outranks a recording problem; both leave what was recorded readable.
    let mut report = core_result?;
    if let Some(path) = recording.transpose()?.flatten() {
        report.recording = Some(path);
    }
    Ok(report)
}

/// The message of a panic payload.
fn panic_text(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "panic".into())
}

/// The simulated world kept on the wall clock by a [`WorldPacer`]. After a stall (the process
/// stopped, a loaded machine) it catches up as fast as it can — at most
/// [`super::world_clock::CATCH_UP_BURST`] ticks between checks of `stop`, and no further
/// than [`super::world_clock::CATCH_UP_LEAD`] ahead of what the core has seen when `link` is
/// given — and never skips time, so the simulated drones, their radios and the mocap stay on
/// one clock. Each stall longer than [`super::world_clock::STALL_REPORT`] is logged once, and
/// so is the moment the world is level with the wall clock again. The world's time is
/// published in `link` after every burst.
fn run_world_clock(swarm: &SimSwarm, start: Instant, stop: &AtomicBool, link: Option<&WorldLink>) {
    let mut pacer = WorldPacer::default();
    let mut catching_up = false;
    while !stop.load(Ordering::Relaxed) {
        let seen = link.map_or(Duration::MAX, |l| load_ns(&l.seen));
        let step = pacer.advance_followed(start.elapsed(), seen);
        if let Some(behind) = step.stall_began {
            catching_up = true;
            tracing::warn!(
                "the simulated world is {:.2} s behind the wall clock; catching up",
                behind.as_secs_f64()
            );
        }
        for _ in 0..step.ticks {
            swarm.step(WorldPacer::TICK);
        }
        if let Some(l) = link {
            store_ns(&l.world, pacer.simulated());
        }
        if step.caught_up {
            if catching_up {
                catching_up = false;
                tracing::warn!(
                    "the simulated world caught up with the wall clock at {:.2} s",
                    pacer.simulated().as_secs_f64()
                );
            }
            std::thread::sleep(Duration::from_micros(500));
        } else if step.ticks == 0 {
            // Waiting for the core to look at the world it has caught up so far.
            std::thread::sleep(Duration::from_micros(100));
        }
    }
}
