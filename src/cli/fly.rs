//! `flockd fly CONFIG`: fly in real time with the configured radios and mocap.
//!
//! Threads and tasks (the core never runs on the async reactor):
//! - **core thread**: owns the `Station`, the transports and the mocap source; steps the
//!   core whenever inputs arrive (mocap frames, the outcomes of the previous packets,
//!   operator commands) or its `next_deadline` passes, with `now` = wall time since start,
//!   sends the chosen packets and feeds their outcomes to the next step;
//! - **tokio** (edges): Ctrl-C (first: land everyone; second: emergency stop), the operator
//!   socket (`flockd ctl`), and the recording writer (a blocking task flushing at least once
//!   per second);
//! - **world thread** for `sim://` radios: the simulated swarm (`sim::world`) stepped in real
//!   time at 1 kHz. The world, its loopback radios (`transport::sim::SimRadio` behind
//!   `transport::fault::FaultInjector`) and the simulated mocap (`mocap::sim::SimMocapSource`,
//!   `mocap.kind = "sim"`) come from [`super::sim_edges`], as in `flockd sim`.
//!
//! Before the first station step the core thread connects every configured drone on its
//! radio ([`super::connect::connect_drones`]: safelink handshake on the Crazyradio and the
//! simulated radio); drones that do not answer are logged and the station's connect phase
//! decides.
//!
//! Real links: `radio://` opens a Crazyradio (`transport::crazyradio::rusb_dongle::open_radio`),
//! `serial://` a UART (`transport::serial::open_serial`); real mocap comes from
//! `mocap::open::open_source`. Every step's inputs are recorded (`/station/inputs`, driver
//! `fly` with `every_step`), so `flockd replay` re-runs the flight exactly.
//!
//! Exit: the core stops when the station reports the flight finished, or at the time limit
//! (then it lands first, and gives up `LAND_GRACE` later); the world thread, the socket
//! server and the writer are stopped and joined; nothing waits on a peer.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc as std_mpsc, Arc};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};
use tokio::sync::{mpsc, watch};

use super::connect::connect_drones;
use super::ctl::{self, OperatorRequest, Request, Response};
use super::sim_edges::{build_world, SimEdgesError, SimScope, SimSwarm};
use super::CliResult;
use crate::config::{FlockdConfig, UriScheme};
use crate::mocap::{MocapFrame, MocapSource};
use crate::record::{topics, PacketDirection, PacketRecord, PosesInFrame, Recorder};
use crate::station::flight::SwarmPhase;
use crate::station::scheduler::ScheduledPacket;
use crate::station::{
    LinkOutcome, OperatorCommand, PacketOutcome, Station, StationInputs, StationOptions,
};
use crate::transport::{Transport, TransportError};

/// After the time limit's land command, give up this much later.
pub const LAND_GRACE: Duration = Duration::from_secs(15);
/// Longest sleep of the core thread between checks for inputs.
pub const POLL: Duration = Duration::from_millis(1);

#[derive(Debug, clap::Args)]
pub struct FlyArgs {
    /// Config file (TOML).
    pub config: PathBuf,
    /// Flocking time before the automatic landing, s (overrides `flight.mission_duration_s`).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Write the recording here (default: the config's `[recording]` settings).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Do not write a recording.
    #[arg(long)]
    pub no_record: bool,
    /// Operator socket path (default: the config's `[operator] socket`).
    #[arg(long)]
    pub socket: Option<PathBuf>,
    /// Wait for `flockd ctl takeoff` instead of taking off when armed.
    #[arg(long)]
    pub wait_for_takeoff: bool,
    /// Land at this many seconds after start if the flight is not over.
    #[arg(long)]
    pub time_limit: Option<f64>,
}

/// How to fly.
#[derive(Debug, Clone, PartialEq)]
pub struct FlyOptions {
    pub mission_s: Option<f64>,
    pub record: Option<PathBuf>,
    pub socket: PathBuf,
    pub auto_takeoff: bool,
    /// Land after this long (and stop `LAND_GRACE` later).
    pub time_limit: Option<Duration>,
    /// Install the Ctrl-C handler (off in tests).
    pub handle_signals: bool,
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
    SimEdges(#[from] SimEdgesError),
    #[error("operator socket: {0}")]
    Ctl(#[from] ctl::CtlError),
    #[error("recording: {0}")]
    Record(#[from] crate::record::RecordError),
    #[error("{0}")]
    Runtime(String),
}

/// One item for the recording writer.
enum RecordItem {
    Frame(Duration, MocapFrame),
    Packet(Duration, String, PacketRecord),
    Json(Duration, &'static str, serde_json::Value),
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Open one transport per configured radio.
fn open_transports(
    config: &FlockdConfig,
    sim: Option<&SimSwarm>,
) -> Result<Vec<Box<dyn Transport>>, FlyError> {
    #[cfg(any(feature = "radio", feature = "serial"))]
    use firmware_protocol::link::LinkUri;
    let mut out: Vec<Box<dyn Transport>> = Vec::new();
    for (index, r) in config.radios.iter().enumerate() {
        let bad = |detail: String| FlyError::RadioUri {
            index,
            uri: r.uri.clone(),
            detail,
        };
        let (scheme, _) = crate::config::parse_radio_uri(&r.uri).map_err(bad)?;
        match scheme {
            UriScheme::Sim => {
                let swarm = sim.ok_or_else(|| bad("no simulated drones on this radio".into()))?;
                let radio = swarm
                    .open_radio(config, index, r, Vec::new())
                    .map_err(|e| bad(e.to_string()))?;
                out.push(Box::new(radio));
            }
            #[cfg(not(feature = "radio"))]
            UriScheme::Radio => {
                return Err(bad(
                    "built without the `radio` feature (Crazyradio over USB)".into(),
                ));
            }
            #[cfg(feature = "radio")]
            UriScheme::Radio => {
                let Ok(LinkUri::Radio(uri)) = LinkUri::parse(&r.uri) else {
                    return Err(bad("not a radio:// URI".into()));
                };
                let t = crate::transport::crazyradio::rusb_dongle::open_radio(&uri).map_err(
                    |source| FlyError::Radio {
                        index,
                        uri: r.uri.clone(),
                        source,
                    },
                )?;
                out.push(Box::new(t));
            }
            #[cfg(not(feature = "serial"))]
            UriScheme::Serial => {
                return Err(bad("built without the `serial` feature (UART links)".into()));
            }
            #[cfg(feature = "serial")]
            UriScheme::Serial => {
                let Ok(LinkUri::Serial(uri)) = LinkUri::parse(&r.uri) else {
                    return Err(bad("not a serial:// URI".into()));
                };
                let t = crate::transport::serial::open_serial(&uri, Default::default()).map_err(
                    |source| FlyError::Radio {
                        index,
                        uri: r.uri.clone(),
                        source,
                    },
                )?;
                out.push(Box::new(t));
            }
        }
    }
    Ok(out)
}

fn packet_record(
    config: &FlockdConfig,
    p: &ScheduledPacket,
    outcome: &LinkOutcome,
) -> (String, Vec<PacketRecord>) {
    let radio = config
        .radios
        .get(p.radio)
        .map_or_else(|| format!("radio{}", p.radio), |r| r.name.clone());
    let address = p
        .address
        .map_or_else(|| "broadcast".to_string(), |a| hex(&a));
    let (name, retries, downlink) = match outcome {
        LinkOutcome::Acked { retries, downlink } => {
            ("acked".to_string(), Some(*retries), downlink.clone())
        }
        LinkOutcome::NoAck => ("no_ack".into(), None, None),
        LinkOutcome::Broadcast => ("broadcast".into(), None, None),
        LinkOutcome::OverBudget => ("over_budget".into(), None, None),
        LinkOutcome::Error { detail } => (format!("error: {detail}"), None, None),
    };
    let mut records = vec![PacketRecord {
        radio: radio.clone(),
        direction: PacketDirection::Up,
        address: address.clone(),
        bytes_hex: hex(&p.bytes),
        kind: p.kind.clone(),
        outcome: name,
        retries,
        rssi_dbm: None,
    }];
    if let Some(d) = downlink {
        let kind = firmware_protocol::wire::Downlink::parse(&d)
            .map(|x| x.kind().to_string())
            .unwrap_or_else(|e| format!("unknown: {e}"));
        records.push(PacketRecord {
            radio: radio.clone(),
            direction: PacketDirection::Down,
            address,
            bytes_hex: hex(&d),
            kind,
            outcome: "received".into(),
            retries: None,
            rssi_dbm: None,
        });
    }
    (crate::record::topics::radio_packets(&radio), records)
}

/// Everything the core thread needs.
struct Core {
    config: FlockdConfig,
    station: Station,
    transports: Vec<Box<dyn Transport>>,
    mocap: Box<dyn MocapSource>,
    requests: mpsc::Receiver<OperatorRequest>,
    signals: std_mpsc::Receiver<OperatorCommand>,
    record: Option<std_mpsc::Sender<RecordItem>>,
    start: Instant,
    time_limit: Option<Duration>,
}

fn run_core(mut core: Core) -> FlyReport {
    let mut outcomes: Vec<PacketOutcome> = Vec::new();
    let mut next_deadline = Duration::ZERO;
    let mut steps = 0u64;
    let mut handled = Vec::new();
    let mut limit_land_sent = false;
    let mut finished = false;
    let record = |item: RecordItem| {
        if let Some(tx) = &core.record {
            let _ = tx.send(item);
        }
    };
    // Link set-up before the first step; the station's connect phase decides the rest.
    if let Err(e) = connect_drones(&core.config, &mut core.transports, core.start.elapsed()) {
        tracing::warn!("link set-up: {e}");
    }
    let mut now;
    loop {
        now = core.start.elapsed();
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
                Request::Takeoff => (
                    Some(OperatorCommand::Takeoff),
                    Response::done("takeoff requested"),
                ),
            };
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
        let frames = match core.mocap.poll(now) {
            Ok(f) => f,
            Err(e) => {
                tracing::warn!("mocap: {e}");
                Vec::new()
            }
        };
        if frames.is_empty() && outcomes.is_empty() && commands.is_empty() && now < next_deadline {
            std::thread::sleep((next_deadline - now).min(POLL));
            continue;
        }
        handled.extend(commands.iter().copied());
        let inputs = StationInputs {
            mocap: frames,
            outcomes: std::mem::take(&mut outcomes),
            commands,
        };
        if core.record.is_some() {
            for f in &inputs.mocap {
                record(RecordItem::Frame(now, f.clone()));
            }
            record(RecordItem::Json(
                now,
                topics::STATION_INPUTS,
                serde_json::json!({"t": now.as_secs_f64(), "inputs": &inputs}),
            ));
        }
        let out = core.station.step(now, inputs);
        steps += 1;
        if core.record.is_some() {
            for e in &out.events {
                if let Ok(v) = serde_json::to_value(e) {
                    record(RecordItem::Json(now, topics::STATION_EVENTS, v));
                }
            }
        }
        for p in &out.packets {
            let outcome = match core.transports.get_mut(p.radio) {
                Some(t) => match t.send(now, p.destination(), &p.bytes) {
                    Ok(o) => LinkOutcome::from(&o),
                    Err(e) => LinkOutcome::Error {
                        detail: e.to_string(),
                    },
                },
                None => LinkOutcome::Error {
                    detail: format!("no radio {}", p.radio),
                },
            };
            if core.record.is_some() && core.config.recording.packets {
                let (topic, records) = packet_record(&core.config, p, &outcome);
                for r in records {
                    record(RecordItem::Packet(now, topic.clone(), r));
                }
            }
            outcomes.push(PacketOutcome {
                packet_id: p.id,
                outcome,
            });
        }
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
    }
}

/// The recording writer: drains `rx` into `recorder`, flushing at least every second.
fn write_recording(
    mut recorder: Recorder,
    rx: std_mpsc::Receiver<RecordItem>,
) -> Result<PathBuf, crate::record::RecordError> {
    loop {
        match rx.recv_timeout(Duration::from_millis(500)) {
            Ok(item) => match item {
                RecordItem::Frame(now, f) => {
                    recorder.write_typed(topics::MOCAP_FRAMES, now, &f)?;
                    let poses = PosesInFrame::from_mocap_frame(&f, recorder.unix_ns_at(now));
                    recorder.write_typed(topics::MOCAP_POSES, now, &poses)?;
                }
                RecordItem::Packet(now, topic, p) => recorder.write_typed(&topic, now, &p)?,
                RecordItem::Json(now, topic, v) => recorder.write(topic, now, &v)?,
            },
            Err(std_mpsc::RecvTimeoutError::Timeout) => recorder.flush()?,
            Err(std_mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    recorder.finish()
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

    let sim = build_world(&config, SimScope::SimUrisOnly)?;
    let transports = open_transports(&config, sim.as_ref())?;
    let start = Instant::now();
    let mocap: Box<dyn MocapSource> = match (&config.mocap, &sim) {
        (crate::mocap::config::MocapConfig::Sim(_), Some(swarm)) => {
            Box::new(swarm.open_mocap(&config, Vec::new())?)
        }
        (crate::mocap::config::MocapConfig::Sim(_), None) => {
            return Err(FlyError::World(
                "mocap.kind = \"sim\" needs simulated drones (sim:// URIs)".into(),
            ))
        }
        (other, _) => crate::mocap::open::open_source(other, start)?,
    };
    let station = Station::new(
        &config,
        StationOptions {
            auto_takeoff: options.auto_takeoff,
            ..StationOptions::default()
        },
    )?;

    let (record_tx, writer) = match &options.record {
        Some(path) => {
            let start_ns = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map(|d| d.as_nanos() as u64)
                .unwrap_or(0);
            let mut recorder = Recorder::create_with(path, &config, "fly", "", start_ns)?;
            recorder.write(
                topics::STATION_DRIVER,
                Duration::ZERO,
                &serde_json::json!({"driver": "fly", "every_step": true,
                    "auto_takeoff": options.auto_takeoff, "record_setpoints": true}),
            )?;
            let (tx, rx) = std_mpsc::channel();
            let writer = runtime.spawn_blocking(move || write_recording(recorder, rx));
            (Some(tx), Some(writer))
        }
        None => (None, None),
    };

    // Operator socket and signals (tokio edges).
    let (req_tx, req_rx) = mpsc::channel::<OperatorRequest>(16);
    let (sig_tx, sig_rx) = std_mpsc::channel::<OperatorCommand>();
    let (stop_tx, stop_rx) = watch::channel(false);
    let listener = {
        let _guard = runtime.enter();
        ctl::bind(&options.socket)?
    };
    let server = runtime.spawn(ctl::serve(listener, req_tx, stop_rx.clone()));
    let signals = if options.handle_signals {
        let mut stop = stop_rx.clone();
        Some(runtime.spawn(async move {
            let mut presses = 0;
            loop {
                tokio::select! {
                    r = tokio::signal::ctrl_c() => {
                        if r.is_err() { return; }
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
    let world_thread = sim.map(|swarm| {
        let stop = world_stop.clone();
        std::thread::spawn(move || {
            let dt = Duration::from_millis(1);
            let mut simulated = Duration::ZERO;
            while !stop.load(Ordering::Relaxed) {
                let wall = start.elapsed();
                let mut n = 0;
                while simulated + dt <= wall && n < 50 {
                    swarm.step(dt);
                    simulated += dt;
                    n += 1;
                }
                if n == 50 {
                    // Too far behind: skip ahead rather than spiral.
                    simulated = wall;
                }
                std::thread::sleep(Duration::from_micros(500));
            }
        })
    });

    let core = Core {
        config: config.clone(),
        station,
        transports,
        mocap,
        requests: req_rx,
        signals: sig_rx,
        record: record_tx,
        start,
        time_limit: options.time_limit,
    };
    let core_thread = std::thread::Builder::new()
        .name("flockd-core".into())
        .spawn(move || run_core(core))
        .map_err(|e| FlyError::Runtime(e.to_string()))?;
    let joined = core_thread.join();

    // Shut the edges down; nothing waits on a peer.
    world_stop.store(true, Ordering::Relaxed);
    if let Some(t) = world_thread {
        let _ = t.join();
    }
    let _ = stop_tx.send(true);
    let mut report = joined.map_err(|_| FlyError::Runtime("the core thread panicked".into()))?;
    runtime.block_on(async {
        let _ = tokio::time::timeout(Duration::from_secs(2), server).await;
        if let Some(s) = signals {
            s.abort();
        }
    });
    if let Some(w) = writer {
        let path = runtime
            .block_on(w)
            .map_err(|e| FlyError::Runtime(format!("recording writer: {e}")))??;
        report.recording = Some(path);
    }
    let _ = std::fs::remove_file(&options.socket);
    runtime.shutdown_timeout(Duration::from_secs(1));
    Ok(report)
}

pub fn run(args: FlyArgs) -> CliResult {
    let config = match FlockdConfig::load(&args.config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    let record = if args.no_record || !config.recording.enabled {
        None
    } else {
        Some(args.record.clone().unwrap_or_else(|| {
            let unix = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0);
            config.recording.file_for_run(unix)
        }))
    };
    let options = FlyOptions {
        mission_s: args.duration,
        record,
        socket: args
            .socket
            .clone()
            .unwrap_or_else(|| config.operator.socket_path()),
        auto_takeoff: !args.wait_for_takeoff,
        time_limit: args.time_limit.map(Duration::from_secs_f64),
        handle_signals: true,
    };
    eprintln!(
        "flockd fly: {} drones, {} radios; operator socket {}",
        config.drones.len(),
        config.radios.len(),
        options.socket.display()
    );
    match run_fly(&config, &options) {
        Ok(report) => {
            let phases: Vec<String> = report
                .phases_reached
                .iter()
                .map(|p| format!("{p:?}").to_lowercase())
                .collect();
            println!(
                "flockd fly: {} after {:.1} s ({} steps); phases: {}",
                if report.finished {
                    "finished"
                } else {
                    "stopped"
                },
                report.duration_s,
                report.steps,
                phases.join(" → ")
            );
            if let Some(p) = &report.recording {
                println!("  recording: {}", p.display());
            }
            Ok(if report.finished {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
        Err(e) => {
            eprintln!("error: {e}");
            Ok(ExitCode::from(2))
        }
    }
}
