//! The pre-flight check's I/O (`flockd preflight`, and `flockd fly` before takeoff): the
//! measurements of `station::preflight`, taken over each drone's real CRTP link and from
//! the mocap source, then evaluated there.
//!
//! Order, per run: the link set-up of every drone ([`super::connect::connect_drones`]),
//! then per drone in config order, over [`super::link_query::DroneSession`]:
//! 1. **link**: `preflight.probe_packets` null packets, counting acks, retries and RSSI;
//!    a drone that acks none is not asked anything else;
//! 2. **battery**: `pm.vbat`, `pm.batteryLevel`, `pm.state` found in the log TOC (each
//!    TOC read once per firmware build, by its CRC, for the whole swarm), logged in
//!    block [`LOG_BLOCK_ID`] every [`LOG_PERIOD_MS`] ms for [`LOG_SAMPLES`] samples (the
//!    voltage is their mean), the block deleted again;
//! 3. **firmware_params**: each param the station sets at connect set by name, found in
//!    the param TOC and read back by id;
//!
//! then the mocap is watched until every drone's body has a pose newer than
//! `preflight.max_pose_age_ms`, at most `preflight.mocap_wait_s`.
//!
//! Time is a [`LinkClock`]: [`run_standalone`] steps a simulated world in virtual time
//! when every radio and the mocap are simulated (fast and deterministic), else it runs on
//! the wall clock (stepping any simulated drones along); `fly` passes its own clock.
//! The report is recorded on [`PREFLIGHT_TOPIC`] by `fly` ([`PreflightMessage`]).

use std::time::{Duration, Instant};

use firmware_protocol::wire::LogValue;
use serde::{Deserialize, Serialize};

use super::connect::connect_drones;
use super::exchange::Edges;
use super::faults;
use super::fly::{open_mocap, open_transports, FlyError};
use super::link_query::{DroneSession, LinkClock, QueryError, Toc, TocCache};
use super::sim_world::{build_world, SimScope, SimSwarm};
use crate::config::{ConfigError, FlockdConfig, UriScheme};
use crate::mocap::{MocapError, MocapSource};
use crate::model::{saturating_secs, MocapFrame, Vec3};
use crate::record::schema::RecordSchema;
use crate::station::preflight::{
    evaluate, station_params, BatteryMeasurement, DroneMeasurements, LinkMeasurement,
    ParamMeasurement, PoseMeasurement, PreflightReport,
};
use crate::transport::Transport;

/// The recording topic of the pre-flight report.
pub const PREFLIGHT_TOPIC: &str = "/station/preflight";
/// The log block the battery is read with.
pub const LOG_BLOCK_ID: u8 = 200;
/// Its period, ms.
pub const LOG_PERIOD_MS: u16 = 20;
/// Samples averaged.
pub const LOG_SAMPLES: usize = 3;
/// Between two mocap polls.
const MOCAP_POLL: Duration = Duration::from_millis(5);

/// What the check needs from a run's edges: the transports, then the mocap.
pub trait PreflightEdges {
    /// Indexed like `[[radios]]`.
    fn transports(&mut self) -> &mut [Box<dyn Transport>];
    fn poll_mocap(&mut self, now: Duration) -> Result<Vec<MocapFrame>, MocapError>;
}

impl PreflightEdges for Edges {
    fn transports(&mut self) -> &mut [Box<dyn Transport>] {
        self.transports_mut()
    }
    fn poll_mocap(&mut self, now: Duration) -> Result<Vec<MocapFrame>, MocapError> {
        Edges::poll_mocap(self, now)
    }
}

/// Transports and a mocap source of their own (`flockd preflight`).
pub struct OwnEdges {
    pub transports: Vec<Box<dyn Transport>>,
    pub mocap: Box<dyn MocapSource>,
}

impl PreflightEdges for OwnEdges {
    fn transports(&mut self) -> &mut [Box<dyn Transport>] {
        &mut self.transports
    }
    fn poll_mocap(&mut self, now: Duration) -> Result<Vec<MocapFrame>, MocapError> {
        self.mocap.poll(now)
    }
}

/// `/station/preflight`: the report and when the check ended (s since the run's start).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PreflightMessage {
    pub t: f64,
    pub report: PreflightReport,
}

impl RecordSchema for PreflightMessage {
    const SCHEMA_NAME: &'static str = "flockd.Preflight";
    fn json_schema() -> serde_json::Value {
        serde_json::json!({
            "type": "object",
            "title": "flockd.Preflight",
            "properties": {
                "t": {"type": "number"},
                "report": {
                    "type": "object",
                    "properties": {
                        "ok": {"type": "boolean"},
                        "drones": {"type": "array", "items": {
                            "type": "object",
                            "properties": {
                                "name": {"type": "string"},
                                "uri": {"type": "string"},
                                "ok": {"type": "boolean"},
                                "checks": {"type": "array", "items": {
                                    "type": "object",
                                    "properties": {
                                        "check": {"type": "string", "enum": ["link", "battery", "mocap", "firmware_params"]},
                                        "status": {"type": "string", "enum": ["pass", "warn", "fail"]},
                                        "measured": {"type": "string"},
                                        "problem": {"type": ["string", "null"]},
                                        "values": {"type": "object", "additionalProperties": {"type": "number"}}
                                    },
                                    "required": ["check", "status", "measured", "values"]
                                }}
                            },
                            "required": ["name", "uri", "ok", "checks"]
                        }}
                    },
                    "required": ["ok", "drones"]
                }
            },
            "required": ["t", "report"]
        })
    }
}

/// What the radio side measured of one drone.
struct LinkSide {
    link: LinkMeasurement,
    battery: Result<BatteryMeasurement, String>,
    params: Result<Vec<ParamMeasurement>, String>,
}

/// Run every check; see the module docs. Errs only on a config whose links do not resolve
/// (validation refuses those first).
pub fn run_preflight(
    config: &FlockdConfig,
    edges: &mut dyn PreflightEdges,
    clock: &mut dyn LinkClock,
) -> Result<PreflightReport, ConfigError> {
    let links = config.links()?;
    let pf = &config.preflight;
    let timeout = saturating_secs(pf.answer_timeout_s);
    connect_drones(config, edges.transports(), clock.now())?;
    let mut sides = Vec::with_capacity(config.drones.len());
    let mut tocs = TocCache::default();
    for link in &links.drones {
        let side = match edges.transports().get_mut(link.radio) {
            Some(t) => {
                let mut drone = DroneSession::new(t.as_mut(), link.uri.address, clock, timeout);
                measure_drone(config, &mut drone, &mut tocs)
            }
            None => unreachable_radio(link.radio),
        };
        sides.push(side);
    }
    let (poses, waited) = watch_mocap(config, edges, clock);
    let drones = config
        .drones
        .iter()
        .zip(sides)
        .zip(poses)
        .map(|((d, side), pose)| {
            evaluate(
                pf,
                &DroneMeasurements {
                    name: d.name.clone(),
                    uri: d.uri.clone(),
                    mocap_body: d.mocap_body_name().to_string(),
                    initial_position: d.initial_position,
                    link: side.link,
                    battery: side.battery,
                    pose,
                    mocap_waited_s: waited.as_secs_f64(),
                    params: side.params,
                },
            )
        })
        .collect();
    Ok(PreflightReport::new(drones))
}

fn unreachable_radio(radio: usize) -> LinkSide {
    let why = format!("no transport for radios[{radio}]");
    LinkSide {
        link: LinkMeasurement {
            error: Some(why.clone()),
            ..LinkMeasurement::default()
        },
        battery: Err(why.clone()),
        params: Err(why),
    }
}

fn measure_drone(config: &FlockdConfig, drone: &mut DroneSession, tocs: &mut TocCache) -> LinkSide {
    let probe = drone.probe(config.preflight.probe_packets);
    let link = match &probe {
        Ok(p) => LinkMeasurement {
            sent: p.sent,
            acked: p.acked,
            retries: p.retries,
            rssi_dbm: p.rssi_dbm,
            error: None,
        },
        Err(e) => LinkMeasurement {
            sent: config.preflight.probe_packets,
            error: Some(e.to_string()),
            ..LinkMeasurement::default()
        },
    };
    if link.acked == 0 {
        let why = "no link to the drone".to_string();
        return LinkSide {
            link,
            battery: Err(why.clone()),
            params: Err(why),
        };
    }
    let battery = read_battery(drone, tocs).map_err(|e| e.to_string());
    let params = read_params(config, drone, tocs).map_err(|e| e.to_string());
    if let Err(e) = drone.drain() {
        tracing::warn!("preflight: draining the drone's answers: {e}");
    }
    LinkSide {
        link,
        battery,
        params,
    }
}

fn read_battery(
    drone: &mut DroneSession,
    tocs: &mut TocCache,
) -> Result<BatteryMeasurement, QueryError> {
    let wanted = [("pm", "vbat"), ("pm", "batteryLevel"), ("pm", "state")];
    let found = drone.find_in_toc(Toc::Log, &wanted, tocs)?;
    // Block order: vbat first, then what else the TOC has.
    let mut items = Vec::new();
    for (g, n) in wanted {
        if let Some(item) = found.iter().find(|i| i.group == g && i.name == n) {
            items.push(item.clone());
        }
    }
    if items.first().is_none_or(|i| i.name != "vbat") {
        return Err(QueryError::Refused(
            "the firmware's log TOC has no pm.vbat".into(),
        ));
    }
    let samples = drone.log_samples(LOG_BLOCK_ID, &items, LOG_PERIOD_MS, LOG_SAMPLES)?;
    let value_of = |sample: &[LogValue], name: &str| {
        items
            .iter()
            .position(|i| i.name == name)
            .and_then(|k| sample.get(k))
            .map(|v| v.as_f64())
    };
    let vbat: Vec<f64> = samples.iter().filter_map(|s| value_of(s, "vbat")).collect();
    let last = samples.last().map(Vec::as_slice).unwrap_or(&[]);
    Ok(BatteryMeasurement {
        vbat_v: vbat.iter().sum::<f64>() / vbat.len().max(1) as f64,
        level_percent: value_of(last, "batteryLevel"),
        pm_state: value_of(last, "state").map(|s| s as i64),
    })
}

fn read_params(
    config: &FlockdConfig,
    drone: &mut DroneSession,
    tocs: &mut TocCache,
) -> Result<Vec<ParamMeasurement>, QueryError> {
    let params = station_params(config.flight.controller);
    let mut accepted = Vec::new();
    for p in &params {
        accepted.push(drone.set_param_u8(p.group, p.name, p.value)?);
    }
    let wanted: Vec<(&str, &str)> = params.iter().map(|p| (p.group, p.name)).collect();
    let found = drone.find_in_toc(Toc::Param, &wanted, tocs)?;
    let mut out = Vec::new();
    for (p, errno) in params.iter().zip(accepted) {
        let item = found
            .iter()
            .find(|i| i.group == p.group && i.name == p.name);
        let read = match (errno, item) {
            (_, None) => Err("not in the firmware's param TOC".to_string()),
            (0, Some(item)) => drone.read_param(item).map_err(|e| e.to_string()),
            (e, Some(_)) => Err(format!(
                "the firmware refused the value {} (error {e})",
                p.value
            )),
        };
        out.push(ParamMeasurement {
            param: format!("{}.{}", p.group, p.name),
            expected: f64::from(p.value),
            read,
        });
    }
    Ok(out)
}

/// The newest pose of every drone's body (config order) and how long the mocap was
/// watched.
fn watch_mocap(
    config: &FlockdConfig,
    edges: &mut dyn PreflightEdges,
    clock: &mut dyn LinkClock,
) -> (Vec<Option<PoseMeasurement>>, Duration) {
    let pf = &config.preflight;
    let bodies: Vec<&str> = config.drones.iter().map(|d| d.mocap_body_name()).collect();
    let mut newest: Vec<Option<(Vec3, Option<f64>, Duration)>> = vec![None; bodies.len()];
    let start = clock.now();
    let wait = saturating_secs(pf.mocap_wait_s);
    let max_age = saturating_secs(pf.max_pose_age_ms / 1000.0);
    let mut last_error = None;
    loop {
        let now = clock.now();
        match edges.poll_mocap(now) {
            Ok(frames) => {
                for frame in frames {
                    for b in frame.bodies.iter().filter(|b| b.tracked) {
                        if let Some(k) = bodies.iter().position(|n| *n == b.name) {
                            let tilt = b.orientation.map(|q| {
                                let z = q * Vec3::z();
                                z.z.clamp(-1.0, 1.0).acos().to_degrees()
                            });
                            newest[k] = Some((b.position, tilt, frame.received_at));
                        }
                    }
                }
            }
            Err(e) => last_error = Some(e.to_string()),
        }
        let all_fresh = newest
            .iter()
            .all(|n| n.is_some_and(|(_, _, at)| now.saturating_sub(at) <= max_age));
        if all_fresh || now.saturating_sub(start) >= wait {
            break;
        }
        clock.wait(MOCAP_POLL);
    }
    if let Some(e) = last_error {
        tracing::warn!("preflight: mocap: {e}");
    }
    let end = clock.now();
    let poses = newest
        .into_iter()
        .map(|n| {
            n.map(|(p, tilt, at)| PoseMeasurement {
                position: [p.x, p.y, p.z],
                tilt_deg: tilt,
                age_s: end.saturating_sub(at).as_secs_f64(),
            })
        })
        .collect();
    (poses, end.saturating_sub(start))
}

/// `flockd preflight`'s clock: virtual time stepping the simulated world, or the wall
/// clock (stepping any simulated world along).
pub struct StandaloneClock {
    start: Instant,
    virtual_now: Duration,
    world: Option<SimSwarm>,
    world_time: Duration,
    lockstep: bool,
}

/// The simulated world's tick.
const TICK: Duration = Duration::from_millis(1);

impl StandaloneClock {
    fn step_world_to(&mut self, t: Duration) {
        if let Some(w) = &self.world {
            while self.world_time + TICK <= t {
                w.step(TICK);
                self.world_time += TICK;
            }
        }
    }
}

impl LinkClock for StandaloneClock {
    fn now(&self) -> Duration {
        if self.lockstep {
            self.virtual_now
        } else {
            self.start.elapsed()
        }
    }

    fn wait(&mut self, dt: Duration) {
        if self.lockstep {
            self.virtual_now += dt;
            let t = self.virtual_now;
            self.step_world_to(t);
        } else {
            std::thread::sleep(dt);
            let t = self.start.elapsed();
            self.step_world_to(t);
        }
    }
}

/// `flockd preflight CONFIG`: open the configured radios and mocap (simulated drones in
/// their own world) and run every check.
pub fn run_standalone(config: &FlockdConfig) -> Result<PreflightReport, FlyError> {
    config.validate()?;
    let links = config.links()?;
    let sim = build_world(config, SimScope::SimUrisOnly)?;
    let drills = faults::from_config(config)?;
    let transports = open_transports(config, &links, sim.as_ref(), &drills)?;
    let start = Instant::now();
    let mocap = open_mocap(config, sim.as_ref(), &drills, start)?;
    let lockstep = links.radios.iter().all(|r| r.scheme == UriScheme::Sim)
        && matches!(config.mocap, crate::mocap::config::MocapConfig::Sim(_));
    let mut clock = StandaloneClock {
        start,
        virtual_now: Duration::ZERO,
        world: sim,
        world_time: Duration::ZERO,
        lockstep,
    };
    let mut edges = OwnEdges { transports, mocap };
    Ok(run_preflight(config, &mut edges, &mut clock)?)
}
