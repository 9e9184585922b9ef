//! Turning a recording's messages into the [`ReportModel`] (pure: fed decoded messages in
//! file order, no I/O, no clock).
//!
//! Contract ([`ReportBuilder`]):
//! - Built from the run header ([`RunInfo`]): drone names, mocap body names, radio
//!   addresses and radios come from the recorded config. A config this flockd cannot load
//!   is noted ([`super::model::Header::config_note`]); drone names then come from the
//!   config's `[[drones]]` names as far as they parse, else from the recording's topics.
//! - Flock metrics (paper Fig. 4: d_nn, D_v^nb, order, components), sweeps and planner time
//!   come from `/flock/metrics` ([`ReportBuilder::on_metrics`]); a format-1 file has none
//!   and its metrics are computed from the station's plans as the recorder's view does.
//! - Tracking error per drone comes from `/drones/<name>/status` while setpoints stream (the
//!   setpoint at most [`STREAMING_AGE_S`] old); its RMS and maximum count every such sample,
//!   and separately the samples taken while the drone was flocking.
//! - Phases and failsafes come from `/station/events`; each drone's outcome is decided as
//!   the station decides it (last phase, whether it took off, whether its takeoff failed,
//!   whether it was tracked when its motors were confirmed stopped: the last status).
//! - Minimum separation and collisions (pairs closer than [`COLLISION_M`], once per
//!   approach, as `flockd sim` counts them) come from the tracked drones of every mocap
//!   frame.
//! - Link statistics per drone come from the recorded packets (unicasts to its address on
//!   its radio: acked, no ack, retries, RSSI when recorded); per radio, packets per second
//!   by class in 1 s bins, the last scheduler counters (`link_stats` events) and the last
//!   transport counters (`/radio/<name>/stats`).

use std::collections::{HashMap, HashSet};

use crate::config::FlockdConfig;
use crate::flocking::metrics::SwarmMetrics;
use crate::model::Vec3;
use crate::record::view::{DroneStatusMessage, FlockMetricsMessage};
use crate::record::{RadioStatsMessage, RunInfo};
use crate::station::evidence::{FlightOutcome, OutcomeCounts};
use crate::station::flight::DronePhase;
use crate::station::io::{PlanRecord, StationEvent};
use crate::station::safety::Failsafe;

use super::model::{
    Capped, ClosestPair, Collision, DroneReport, FlockSeries, Header, LinkCounts, LogLine, Marker,
    RadioReport, RecordingState, ReportModel, Span, TrackingStats, PACKET_CLASSES,
};
use super::series::BoundedSeries;

/// Two drones closer than this count as a collision, m (as `flockd sim` counts them).
pub const COLLISION_M: f64 = crate::drive::sim::COLLISION_M;

/// A tracking-error sample counts only while setpoints stream: its setpoint is at most this
/// old, s (the high-level commander's takeoff and landing stream none, and the distance to
/// the last streamed setpoint then says nothing about tracking).
pub const STREAMING_AGE_S: f64 = 0.5;

/// One recorded packet, as the builder needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PacketView<'a> {
    pub t: f64,
    /// Host → drone.
    pub uplink: bool,
    /// `broadcast` or the 5-byte address as 10 hex digits.
    pub address: &'a str,
    pub kind: &'a str,
    pub outcome: &'a str,
    pub retries: Option<u8>,
    pub rssi_dbm: Option<i16>,
}

/// One body of a mocap frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyView<'a> {
    pub name: &'a str,
    pub position: [f64; 3],
    pub tracked: bool,
}

/// The [`PACKET_CLASSES`] index of a packet.
fn packet_class(uplink: bool, kind: &str) -> usize {
    const SETPOINTS: [&str; 10] = [
        "full_state",
        "stop",
        "velocity_world",
        "velocity_world_legacy",
        "z_distance",
        "hover",
        "position",
        "manual",
        "rpyt",
        "notify_setpoint_stop",
    ];
    if !uplink {
        4
    } else if kind.contains("emergency_stop") {
        3
    } else if SETPOINTS.contains(&kind) {
        0
    } else if kind.starts_with("ext_") {
        1
    } else {
        2
    }
}

#[derive(Debug, Clone)]
struct DroneState {
    report: DroneReport,
    phase: Option<DronePhase>,
    took_off: bool,
    excluded: bool,
    stale: bool,
    stopped_blind: bool,
}

impl DroneState {
    fn new(name: String, radio: Option<String>) -> Self {
        Self {
            report: DroneReport {
                name,
                radio,
                tracking_error_m: BoundedSeries::default(),
                tracking: TrackingStats::default(),
                phases: Capped::default(),
                failsafes: Capped::default(),
                link: LinkCounts::default(),
                outcome: FlightOutcome::NotFlown,
                final_phase: DronePhase::Connecting.name().to_string(),
            },
            phase: None,
            took_off: false,
            excluded: false,
            stale: false,
            stopped_blind: false,
        }
    }

    /// The outcome the station gives a drone in this state.
    fn outcome(&self) -> FlightOutcome {
        use DronePhase as P;
        match self.phase {
            None | Some(P::Connecting | P::Configuring | P::Arming | P::Armed | P::Failed) => {
                FlightOutcome::NotFlown
            }
            Some(P::TakingOff | P::Flocking | P::Holding | P::Landing | P::Stopping) => {
                FlightOutcome::InFlight
            }
            Some(P::Landed | P::Disarmed) if self.excluded => FlightOutcome::TakeoffFailed,
            Some(P::Landed | P::Disarmed) if self.took_off => FlightOutcome::Landed,
            Some(P::Landed | P::Disarmed) => FlightOutcome::NotFlown,
            Some(P::Stopped) if self.stopped_blind => FlightOutcome::StoppedBlind,
            Some(P::Stopped) => FlightOutcome::Stopped,
            Some(P::Lost) => FlightOutcome::Lost,
            Some(P::EmergencyStopped) => FlightOutcome::EmergencyStopped,
        }
    }
}

#[derive(Debug, Clone)]
struct RadioState {
    report: RadioReport,
    /// The 1 s bin being counted and its counts per class.
    bin: Option<i64>,
    counts: [u64; PACKET_CLASSES.len()],
}

impl RadioState {
    fn new(name: String) -> Self {
        Self {
            report: RadioReport {
                name,
                packets_per_s: vec![BoundedSeries::default(); PACKET_CLASSES.len()],
                packets: [0; PACKET_CLASSES.len()],
                peak_uplink_per_s: 0,
                scheduler: None,
                budget_packets_per_s: None,
                transport: None,
            },
            bin: None,
            counts: [0; PACKET_CLASSES.len()],
        }
    }

    /// Count one packet of `class` at `t`, closing the current bin when `t` is past it.
    fn count(&mut self, t: f64, class: usize) {
        let sec = if t.is_finite() { t.floor() as i64 } else { 0 };
        match self.bin {
            Some(b) if sec > b => {
                self.flush();
                if sec > b + 1 {
                    // A silent gap: zero at both ends of it.
                    for s in &mut self.report.packets_per_s {
                        s.push(b as f64 + 1.5, 0.0);
                        s.push(sec as f64 - 0.5, 0.0);
                    }
                }
                self.bin = Some(sec);
            }
            None => self.bin = Some(sec),
            _ => {}
        }
        self.counts[class] += 1;
        self.report.packets[class] += 1;
    }

    fn flush(&mut self) {
        let Some(b) = self.bin else {
            return;
        };
        for (s, n) in self.report.packets_per_s.iter_mut().zip(self.counts) {
            s.push(b as f64 + 0.5, n as f64);
        }
        let uplink: u64 = self.counts[..4].iter().sum();
        self.report.peak_uplink_per_s = self.report.peak_uplink_per_s.max(uplink);
        self.counts = [0; PACKET_CLASSES.len()];
    }
}

/// Enter phase `label` at `t`: the previous span ends there.
fn enter(spans: &mut Capped<Span>, t: f64, label: &str) {
    if spans.dropped == 0 {
        if let Some(last) = spans.last_mut() {
            last.end = t;
        }
    }
    spans.push(Span {
        start: t,
        end: t,
        label: label.to_string(),
    });
}

/// See the module docs.
#[derive(Debug, Clone)]
pub struct ReportBuilder {
    header: Header,
    k: usize,
    drones: Vec<DroneState>,
    by_name: HashMap<String, usize>,
    by_body: HashMap<String, usize>,
    by_address: HashMap<(String, String), usize>,
    radios: Vec<RadioState>,
    radio_by_name: HashMap<String, usize>,
    swarm_phases: Capped<Span>,
    flock: FlockSeries,
    metrics_seen: bool,
    close_pairs: HashSet<(usize, usize)>,
    collisions: Capped<Collision>,
    log: Capped<LogLine>,
    packets_recorded: bool,
    frame: Vec<(usize, Vec3)>,
    /// Tracking errors at one instant: (t, sum, count, max).
    instant: Option<(f64, f64, u32, f64)>,
    swarm_tracking_mean_m: BoundedSeries,
    swarm_tracking_max_m: BoundedSeries,
}

impl ReportBuilder {
    /// A builder for the run described by `run` (see the module docs).
    pub fn new(run: &RunInfo) -> Self {
        let mut header = Header {
            config_source: run.config_source.clone(),
            description: None,
            driver: run.driver.clone(),
            flockd_version: run.flockd_version.clone(),
            recording_format: run.recording_format,
            start_unix_ns: run.start_unix_ns,
            duration_s: 0.0,
            drone_names: Vec::new(),
            radio_names: Vec::new(),
            phases_reached: Vec::new(),
            outcomes: OutcomeCounts::default(),
            collisions: 0,
            min_separation: None,
            mocap_frames: 0,
            failsafes: 0,
            rejected_poses: 0,
            config_note: None,
            recording: RecordingState::Complete,
        };
        let mut b = Self {
            header: header.clone(),
            k: 3,
            drones: Vec::new(),
            by_name: HashMap::new(),
            by_body: HashMap::new(),
            by_address: HashMap::new(),
            radios: Vec::new(),
            radio_by_name: HashMap::new(),
            swarm_phases: Capped::default(),
            flock: FlockSeries::default(),
            metrics_seen: false,
            close_pairs: HashSet::new(),
            collisions: Capped::default(),
            log: Capped::default(),
            packets_recorded: false,
            frame: Vec::new(),
            instant: None,
            swarm_tracking_mean_m: BoundedSeries::default(),
            swarm_tracking_max_m: BoundedSeries::default(),
        };
        match FlockdConfig::from_toml_str(&run.config_toml, &run.config_source) {
            Ok(config) => {
                if !config.description.trim().is_empty() {
                    header.description = Some(config.description.trim().to_string());
                }
                b.k = config.flocking.k;
                for r in &config.radios {
                    b.radio(&r.name);
                }
                let links = config.links().ok();
                for (i, d) in config.drones.iter().enumerate() {
                    let link = links.as_ref().and_then(|l| l.drones.get(i));
                    let radio = link.and_then(|l| config.radios.get(l.radio));
                    let index = b.add_drone(d.name.clone(), radio.map(|r| r.name.clone()));
                    b.by_body.insert(d.mocap_body_name().to_string(), index);
                    if let (Some(link), Some(radio)) = (link, radio) {
                        let address: String = link
                            .uri
                            .address
                            .0
                            .iter()
                            .map(|x| format!("{x:02x}"))
                            .collect();
                        b.by_address.insert((radio.name.clone(), address), index);
                    }
                }
            }
            Err(e) => {
                header.config_note = Some(e.to_string());
                for name in loose_drone_names(&run.config_toml) {
                    let index = b.add_drone(name.clone(), None);
                    b.by_body.insert(name, index);
                }
            }
        }
        b.header = header;
        b
    }

    fn add_drone(&mut self, name: String, radio: Option<String>) -> usize {
        if let Some(&i) = self.by_name.get(&name) {
            return i;
        }
        let i = self.drones.len();
        self.by_name.insert(name.clone(), i);
        self.by_body.entry(name.clone()).or_insert(i);
        self.drones.push(DroneState::new(name, radio));
        i
    }

    /// The drone with robot index `i` (named `drone<i>` when the config does not list it).
    fn drone_at(&mut self, i: usize) -> &mut DroneState {
        while self.drones.len() <= i {
            let n = self.drones.len();
            self.add_drone(format!("drone{n}"), None);
        }
        &mut self.drones[i]
    }

    fn radio(&mut self, name: &str) -> &mut RadioState {
        let i = match self.radio_by_name.get(name) {
            Some(&i) => i,
            None => {
                self.radio_by_name
                    .insert(name.to_string(), self.radios.len());
                self.radios.push(RadioState::new(name.to_string()));
                self.radios.len() - 1
            }
        };
        &mut self.radios[i]
    }

    /// A message was recorded at `now` s (the recording's length is the last one).
    pub fn on_time(&mut self, now: f64) {
        if now.is_finite() {
            self.header.duration_s = self.header.duration_s.max(now);
        }
    }

    /// Whether the builder needs the station's plans (`/station/events` `plan`): only for a
    /// file without `/flock/metrics` (format 1).
    pub fn wants_plans(&self) -> bool {
        self.header.recording_format < 2 && !self.metrics_seen
    }

    /// One `/flock/metrics` message, with the planner time of that period when recorded.
    pub fn on_metrics(&mut self, m: &FlockMetricsMessage, planner_ms: Option<f64>) {
        if !self.metrics_seen && self.flock.from_plans {
            self.flock = FlockSeries::default();
        }
        self.metrics_seen = true;
        let f = &mut self.flock;
        f.periods += 1;
        f.nearest_neighbour_m
            .push(m.t, m.nearest_neighbour_spacing_m);
        f.velocity_difference_m_s
            .push(m.t, m.neighbour_velocity_difference_m_s);
        f.order.push(m.t, m.order_parameter);
        f.components.push(m.t, m.components as f64);
        f.minimum_separation_m.push(m.t, m.minimum_separation_m);
        if let Some(s) = m.mean_sweeps.filter(|s| s.is_finite()) {
            f.mean_sweeps.push(m.t, s);
            f.mean_sweeps_stats.add(s);
        }
        if let Some(s) = m.max_sweeps {
            f.max_sweeps.push(m.t, s as f64);
            f.max_sweeps_stats.add(s as f64);
        }
        if let Some(p) = planner_ms.filter(|p| p.is_finite()) {
            f.planner_ms.push(m.t, p);
            f.planner_ms_stats.add(p);
        }
    }

    /// The metrics of one planning period from the station's plan (format 1).
    fn on_plan(&mut self, t: f64, robots: &[PlanRecord]) {
        if robots.len() < 2 {
            return;
        }
        let positions: Vec<Vec3> = robots.iter().map(|r| r.position).collect();
        let velocities: Vec<Vec3> = robots.iter().map(|r| r.velocity).collect();
        let m = SwarmMetrics::measure(&positions, &velocities, self.k.min(robots.len() - 1));
        let sweeps: Vec<usize> = robots
            .iter()
            .filter_map(|r| r.plan.diagnostics.as_ref().map(|d| d.sweeps))
            .collect();
        let f = &mut self.flock;
        f.from_plans = true;
        f.periods += 1;
        f.nearest_neighbour_m.push(t, m.nearest_neighbour_spacing);
        f.velocity_difference_m_s
            .push(t, m.neighbour_velocity_difference);
        f.order.push(t, m.order_parameter);
        f.components.push(t, m.components as f64);
        f.minimum_separation_m.push(t, m.minimum_separation);
        if !sweeps.is_empty() {
            let mean = sweeps.iter().sum::<usize>() as f64 / sweeps.len() as f64;
            let max = sweeps.iter().copied().max().unwrap_or(0) as f64;
            f.mean_sweeps.push(t, mean);
            f.mean_sweeps_stats.add(mean);
            f.max_sweeps.push(t, max);
            f.max_sweeps_stats.add(max);
        }
    }

    /// One `/drones/<name>/status` message.
    pub fn on_status(&mut self, s: &DroneStatusMessage) {
        let i = self.add_drone(s.drone.clone(), None);
        let d = &mut self.drones[i];
        d.stale = s.track_stale;
        let streaming = s.setpoint_age_s.is_some_and(|a| a <= STREAMING_AGE_S);
        if let Some(e) = s.tracking_error_m.filter(|e| e.is_finite() && streaming) {
            d.report.tracking_error_m.push(s.t, e);
            d.report
                .tracking
                .add(e, s.phase == DronePhase::Flocking.name());
            match &mut self.instant {
                Some((t, sum, n, max)) if *t == s.t => {
                    *sum += e;
                    *n += 1;
                    *max = max.max(e);
                }
                _ => {
                    self.flush_instant();
                    self.instant = Some((s.t, e, 1, e));
                }
            }
        }
    }

    fn flush_instant(&mut self) {
        if let Some((t, sum, n, max)) = self.instant.take() {
            self.swarm_tracking_mean_m.push(t, sum / f64::from(n));
            self.swarm_tracking_max_m.push(t, max);
        }
    }

    /// One `/station/events` event.
    pub fn on_event(&mut self, event: &StationEvent) {
        match event {
            StationEvent::SwarmPhase { t, to, .. } => {
                enter(&mut self.swarm_phases, *t, to.name());
                self.header.phases_reached.push(to.name().to_string());
            }
            StationEvent::DronePhase {
                t, drone, from, to, ..
            } => {
                let d = self.drone_at(drone.0);
                if d.report.phases.seen() == 0 && *t > 0.0 {
                    enter(&mut d.report.phases, 0.0, from.name());
                }
                enter(&mut d.report.phases, *t, to.name());
                d.phase = Some(*to);
                match to {
                    DronePhase::TakingOff => d.took_off = true,
                    DronePhase::Stopped => d.stopped_blind = d.stale,
                    _ => {}
                }
            }
            StationEvent::Failsafe {
                t,
                drone,
                failsafe,
                detail,
            } => {
                self.header.failsafes += 1;
                let d = self.drone_at(drone.0);
                if *failsafe == Failsafe::TakeoffFailed {
                    d.excluded = true;
                }
                d.report.failsafes.push(Marker {
                    t: *t,
                    label: failsafe.name().to_string(),
                    detail: detail.clone(),
                });
            }
            StationEvent::MocapRejected { .. } => self.header.rejected_poses += 1,
            StationEvent::LinkStats { radios, .. } => {
                for r in radios {
                    if let Some(radio) = self.radios.get_mut(r.radio) {
                        radio.report.scheduler = Some(r.stats.clone());
                        radio.report.budget_packets_per_s = Some(r.budget_packets_per_s);
                    }
                }
            }
            StationEvent::Plan { t, robots, .. } if self.wants_plans() => self.on_plan(*t, robots),
            _ => {}
        }
    }

    /// The packets of one `/radio/<name>/packets` message of radio `radio`.
    pub fn on_packets<'a>(
        &mut self,
        radio: &str,
        packets: impl IntoIterator<Item = PacketView<'a>>,
    ) {
        let r = match self.radio_by_name.get(radio) {
            Some(&i) => i,
            None => {
                self.radio(radio);
                self.radios.len() - 1
            }
        };
        for p in packets {
            self.packets_recorded = true;
            self.radios[r].count(p.t, packet_class(p.uplink, p.kind));
            if p.address == "broadcast" {
                continue;
            }
            let key = (radio.to_string(), p.address.to_ascii_lowercase());
            let Some(&i) = self.by_address.get(&key) else {
                continue;
            };
            let link = &mut self.drones[i].report.link;
            if p.uplink {
                link.unicast_sent += 1;
                match p.outcome {
                    "acked" => {
                        link.acked += 1;
                        link.retries += u64::from(p.retries.unwrap_or(0));
                    }
                    "no_ack" => link.no_ack += 1,
                    "over_budget" => link.over_budget += 1,
                    o if o.starts_with("error") => link.errors += 1,
                    _ => {}
                }
            } else {
                link.downlink += 1;
            }
            if let Some(rssi) = p.rssi_dbm {
                link.rssi_n += 1;
                link.rssi_sum += f64::from(rssi);
                link.rssi_min = Some(link.rssi_min.map_or(rssi, |m| m.min(rssi)));
                link.rssi_max = Some(link.rssi_max.map_or(rssi, |m| m.max(rssi)));
            }
        }
    }

    /// One mocap frame recorded at `t`.
    pub fn on_frame<'a>(&mut self, t: f64, bodies: impl IntoIterator<Item = BodyView<'a>>) {
        self.header.mocap_frames += 1;
        self.frame.clear();
        for b in bodies {
            if !b.tracked || !b.position.iter().all(|c| c.is_finite()) {
                continue;
            }
            if let Some(&i) = self.by_body.get(b.name) {
                if !self.frame.iter().any(|(j, _)| *j == i) {
                    let [x, y, z] = b.position;
                    self.frame.push((i, Vec3::new(x, y, z)));
                }
            }
        }
        self.frame.sort_by_key(|(i, _)| *i);
        for a in 0..self.frame.len() {
            for c in (a + 1)..self.frame.len() {
                let (i, p) = self.frame[a];
                let (j, q) = self.frame[c];
                let d = (p - q).norm();
                if self
                    .header
                    .min_separation
                    .as_ref()
                    .is_none_or(|m| d < m.distance_m)
                {
                    self.header.min_separation = Some(ClosestPair {
                        distance_m: d,
                        t,
                        drones: [
                            self.drones[i].report.name.clone(),
                            self.drones[j].report.name.clone(),
                        ],
                    });
                }
                let close = d < COLLISION_M;
                let was = self.close_pairs.contains(&(i, j));
                if close && !was {
                    self.close_pairs.insert((i, j));
                    self.header.collisions += 1;
                    self.collisions.push(Collision {
                        t,
                        drones: [
                            self.drones[i].report.name.clone(),
                            self.drones[j].report.name.clone(),
                        ],
                        closest_m: d,
                    });
                } else if close {
                    let names = [&self.drones[i].report.name, &self.drones[j].report.name];
                    if let Some(c) = self
                        .collisions
                        .items
                        .iter_mut()
                        .rev()
                        .find(|c| [&c.drones[0], &c.drones[1]] == names)
                    {
                        c.closest_m = c.closest_m.min(d);
                    }
                } else if was {
                    self.close_pairs.remove(&(i, j));
                }
            }
        }
    }

    /// One `/radio/<name>/stats` message.
    pub fn on_radio_stats(&mut self, m: &RadioStatsMessage) {
        self.radio(&m.radio).report.transport = Some(m.stats.clone());
    }

    /// One `/log` line.
    pub fn on_log(&mut self, t: f64, level: u8, name: &str, message: &str) {
        self.log.push(LogLine {
            t,
            level,
            name: name.to_string(),
            message: message.to_string(),
        });
    }

    /// The model, once every message was fed; `recording` says how the file ended.
    pub fn finish(mut self, recording: RecordingState) -> ReportModel {
        let end = self.header.duration_s;
        if self.swarm_phases.dropped == 0 {
            if let Some(last) = self.swarm_phases.last_mut() {
                last.end = end.max(last.start);
            }
        }
        for r in &mut self.radios {
            r.flush();
        }
        self.flush_instant();
        let mut drones = Vec::with_capacity(self.drones.len());
        for mut d in self.drones {
            if d.report.phases.dropped == 0 {
                if let Some(last) = d.report.phases.last_mut() {
                    last.end = end.max(last.start);
                }
            }
            d.report.outcome = d.outcome();
            d.report.final_phase = d.phase.unwrap_or(DronePhase::Connecting).name().to_string();
            drones.push(d.report);
        }
        self.header.outcomes = OutcomeCounts::count(drones.iter().map(|d| d.outcome));
        self.header.drone_names = drones.iter().map(|d| d.name.clone()).collect();
        self.header.radio_names = self.radios.iter().map(|r| r.report.name.clone()).collect();
        self.header.recording = recording;
        ReportModel {
            header: self.header,
            swarm_phases: self.swarm_phases,
            flock: self.flock,
            drones,
            swarm_tracking_mean_m: self.swarm_tracking_mean_m,
            swarm_tracking_max_m: self.swarm_tracking_max_m,
            radios: self.radios.into_iter().map(|r| r.report).collect(),
            packets_recorded: self.packets_recorded,
            collisions: self.collisions,
            log: self.log,
        }
    }
}

/// The `[[drones]]` names of a config that does not load in full.
fn loose_drone_names(toml_text: &str) -> Vec<String> {
    let Ok(value) = toml_text.parse::<toml::Table>() else {
        return Vec::new();
    };
    value
        .get("drones")
        .and_then(|d| d.as_array())
        .map(|drones| {
            drones
                .iter()
                .filter_map(|d| d.get("name").and_then(|n| n.as_str()).map(str::to_string))
                .collect()
        })
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::DroneIndex;
    use crate::station::flight::SwarmPhase;

    fn run() -> RunInfo {
        let config = FlockdConfig::default_config().unwrap();
        RunInfo {
            start_unix_ns: 0,
            flockd_version: "test".into(),
            driver: "sim".into(),
            config_source: "configs/default.toml".into(),
            config_toml: config.to_toml_string().unwrap(),
            recording_format: 2,
        }
    }

    fn phase(b: &mut ReportBuilder, t: f64, drone: usize, from: DronePhase, to: DronePhase) {
        b.on_event(&StationEvent::DronePhase {
            t,
            drone: DroneIndex(drone),
            from,
            to,
            reason: String::new(),
        });
    }

    fn status(
        drone: &str,
        t: f64,
        error: Option<f64>,
        age: Option<f64>,
        phase: &str,
    ) -> DroneStatusMessage {
        DroneStatusMessage {
            t,
            drone: drone.into(),
            phase: phase.into(),
            failsafe: None,
            tracking_error_m: error,
            setpoint_age_s: age,
            track_age_s: Some(0.01),
            track_stale: false,
            speed_m_s: None,
            link_sent: 0,
            link_acked: 0,
            link_ack_ratio: None,
            link_retries: 0,
            rssi_dbm: None,
            battery_v: None,
        }
    }

    #[test]
    fn drones_are_named_from_the_config_and_outcomes_follow_the_station_rules() {
        use DronePhase as P;
        let mut b = ReportBuilder::new(&run());
        b.on_event(&StationEvent::SwarmPhase {
            t: 1.0,
            from: None,
            to: SwarmPhase::TakeOff,
            reason: String::new(),
        });
        // cf1: a normal flight.
        phase(&mut b, 0.5, 0, P::Armed, P::TakingOff);
        phase(&mut b, 3.0, 0, P::TakingOff, P::Flocking);
        phase(&mut b, 20.0, 0, P::Flocking, P::Landing);
        phase(&mut b, 23.0, 0, P::Landing, P::Landed);
        // cf2: its takeoff failed, then it was landed.
        phase(&mut b, 0.5, 1, P::Armed, P::TakingOff);
        b.on_event(&StationEvent::Failsafe {
            t: 3.0,
            drone: DroneIndex(1),
            failsafe: Failsafe::TakeoffFailed,
            detail: "not near 1 m".into(),
        });
        phase(&mut b, 6.0, 1, P::Landing, P::Landed);
        // cf3: stopped without a pose (its last status says the track is stale).
        phase(&mut b, 0.5, 2, P::Armed, P::TakingOff);
        let mut stale = status("cf3", 9.9, None, None, "stopping");
        stale.track_stale = true;
        b.on_status(&stale);
        phase(&mut b, 10.0, 2, P::Stopping, P::Stopped);
        // cf4: stopped while tracked; cf5: lost; cf6: e-stopped.
        phase(&mut b, 10.0, 3, P::Stopping, P::Stopped);
        phase(&mut b, 10.0, 4, P::Flocking, P::Lost);
        phase(&mut b, 10.0, 5, P::Flocking, P::EmergencyStopped);
        // cf7: still flying at the end; cf8–cf10: no phase event at all.
        phase(&mut b, 0.5, 6, P::Armed, P::TakingOff);
        b.on_time(30.0);
        let m = b.finish(RecordingState::Complete);
        let names: Vec<&str> = m.drones.iter().map(|d| d.name.as_str()).collect();
        assert_eq!(names[..3], ["cf1", "cf2", "cf3"]);
        assert_eq!(m.drones.len(), 10);
        let outcome = |i: usize| m.drones[i].outcome;
        assert_eq!(outcome(0), FlightOutcome::Landed);
        assert_eq!(outcome(1), FlightOutcome::TakeoffFailed);
        assert_eq!(outcome(2), FlightOutcome::StoppedBlind);
        assert_eq!(outcome(3), FlightOutcome::Stopped);
        assert_eq!(outcome(4), FlightOutcome::Lost);
        assert_eq!(outcome(5), FlightOutcome::EmergencyStopped);
        assert_eq!(outcome(6), FlightOutcome::InFlight);
        assert_eq!(outcome(7), FlightOutcome::NotFlown);
        let o = m.header.outcomes;
        assert_eq!((o.landed, o.not_flown, o.takeoff_failed), (1, 3, 1));
        assert_eq!(m.header.failsafes, 1);
        assert_eq!(m.drones[1].failsafes.items[0].label, "takeoff_failed");
        // Spans: from 0 in the first `from` phase, each ending where the next begins,
        // the last at the end of the recording.
        let spans: Vec<(f64, f64, &str)> = m.drones[0]
            .phases
            .items
            .iter()
            .map(|s| (s.start, s.end, s.label.as_str()))
            .collect();
        assert_eq!(
            spans,
            [
                (0.0, 0.5, "armed"),
                (0.5, 3.0, "taking_off"),
                (3.0, 20.0, "flocking"),
                (20.0, 23.0, "landing"),
                (23.0, 30.0, "landed")
            ]
        );
        assert_eq!(m.swarm_phases.items[0].end, 30.0);
        assert_eq!(m.header.phases_reached, ["take_off"]);
    }

    fn body(name: &str, x: f64) -> BodyView<'_> {
        BodyView {
            name,
            position: [x, 0.0, 1.0],
            tracked: true,
        }
    }

    #[test]
    fn separation_and_collisions_come_from_the_tracked_bodies_of_each_frame() {
        let mut b = ReportBuilder::new(&run());
        // cf1 and cf2 approach to 0.15 m, part, and approach again to 0.1 m.
        for (t, d) in [
            (0.0, 1.0),
            (0.01, 0.15),
            (0.02, 0.18),
            (0.03, 0.5),
            (0.04, 0.1),
        ] {
            b.on_frame(t, [body("cf1", 0.0), body("cf2", d), body("cf3", 5.0)]);
        }
        // Untracked, unknown and NaN bodies are not drones.
        b.on_frame(
            0.05,
            [
                BodyView {
                    tracked: false,
                    ..body("cf1", 0.0)
                },
                body("cf2", 0.01),
                body("wand", 0.0),
                BodyView {
                    position: [f64::NAN, 0.0, 0.0],
                    ..body("cf3", 0.0)
                },
            ],
        );
        let m = b.finish(RecordingState::Complete);
        assert_eq!(m.header.mocap_frames, 6);
        assert_eq!(m.header.collisions, 2);
        let c = &m.collisions.items;
        assert_eq!((c[0].t, c[0].closest_m), (0.01, 0.15));
        assert_eq!(c[0].drones, ["cf1".to_string(), "cf2".to_string()]);
        assert_eq!((c[1].t, c[1].closest_m), (0.04, 0.1));
        let closest = m.header.min_separation.unwrap();
        assert_eq!((closest.distance_m, closest.t), (0.1, 0.04));
    }

    fn packet<'a>(t: f64, address: &'a str, kind: &'a str, outcome: &'a str) -> PacketView<'a> {
        PacketView {
            t,
            uplink: true,
            address,
            kind,
            outcome,
            retries: None,
            rssi_dbm: None,
        }
    }

    #[test]
    fn packets_are_counted_per_drone_by_address_and_per_radio_by_class_per_second() {
        let mut b = ReportBuilder::new(&run());
        let cf1 = "E7E7E7E701";
        let acked = PacketView {
            retries: Some(2),
            rssi_dbm: Some(-40),
            ..packet(0.1, cf1, "full_state", "acked")
        };
        b.on_packets(
            "radio0",
            [
                acked,
                packet(0.2, cf1, "full_state", "no_ack"),
                packet(0.3, "e7e7e7e702", "hl_takeoff", "error: gone"),
                packet(0.4, "broadcast", "ext_pose_packed", "broadcast"),
                PacketView {
                    uplink: false,
                    rssi_dbm: Some(-50),
                    ..packet(0.5, cf1, "console", "received")
                },
            ],
        );
        // Nothing in seconds 1–3, one setpoint in second 4.
        b.on_packets("radio0", [packet(4.2, cf1, "full_state", "acked")]);
        let m = b.finish(RecordingState::Complete);
        assert!(m.packets_recorded);
        let l = &m.drones[0].link;
        assert_eq!(
            (l.unicast_sent, l.acked, l.no_ack, l.downlink),
            (3, 2, 1, 1)
        );
        assert_eq!(l.retries, 2);
        assert_eq!(l.loss(), Some(1.0 / 3.0));
        assert_eq!(
            (l.rssi_min, l.rssi_max, l.mean_rssi_dbm()),
            (Some(-50), Some(-40), Some(-45.0))
        );
        assert_eq!(m.drones[1].link.errors, 1);
        assert_eq!(m.drones[0].radio.as_deref(), Some("radio0"));
        let r = &m.radios[0];
        assert_eq!(r.packets, [3, 1, 1, 0, 1]);
        assert_eq!(r.peak_uplink_per_s, 4);
        assert_eq!(
            r.packets_per_s[0].points(),
            [(0.5, 2.0), (1.5, 0.0), (3.5, 0.0), (4.5, 1.0)]
        );
    }

    #[test]
    fn tracking_error_counts_only_while_setpoints_stream() {
        let mut b = ReportBuilder::new(&run());
        b.on_status(&status("cf1", 1.0, Some(0.3), Some(0.02), "taking_off"));
        b.on_status(&status("cf1", 2.0, Some(0.4), Some(0.02), "flocking"));
        // The landing streams no setpoint: the distance to the last one is not an error.
        b.on_status(&status("cf1", 3.0, Some(1.0), Some(2.0), "landing"));
        b.on_status(&status("cf1", 4.0, None, None, "landed"));
        let m = b.finish(RecordingState::Complete);
        let t = &m.drones[0].tracking;
        assert_eq!(t.samples, 2);
        assert_eq!(t.max_m, 0.4);
        assert!((t.rms_m().unwrap() - 0.125f64.sqrt()).abs() < 1e-12);
        assert_eq!((t.flocking_samples, t.flocking_rms_m()), (1, Some(0.4)));
        assert_eq!(
            m.drones[0].tracking_error_m.points(),
            [(1.0, 0.3), (2.0, 0.4)]
        );
        assert_eq!(m.drones[1].tracking.rms_m(), None);
        assert_eq!(m.swarm_tracking_max_m.points(), [(1.0, 0.3), (2.0, 0.4)]);
    }

    #[test]
    fn the_swarm_tracking_error_is_the_mean_and_max_over_drones_at_each_instant() {
        let mut b = ReportBuilder::new(&run());
        for (t, errors) in [(1.0, [0.1, 0.3, 0.2]), (1.1, [0.4, 0.0, 0.2])] {
            for (i, e) in errors.into_iter().enumerate() {
                b.on_status(&status(
                    &format!("cf{}", i + 1),
                    t,
                    Some(e),
                    Some(0.0),
                    "flocking",
                ));
            }
        }
        let m = b.finish(RecordingState::Complete);
        assert_eq!(m.swarm_tracking_max_m.points(), [(1.0, 0.3), (1.1, 0.4)]);
        let mean = m.swarm_tracking_mean_m.points();
        assert!((mean[0].1 - 0.2).abs() < 1e-12 && (mean[1].1 - 0.2).abs() < 1e-12);
    }

    #[test]
    fn flock_metrics_and_planner_time_are_series_per_period() {
        let mut b = ReportBuilder::new(&run());
        let metrics = |t: f64, sweeps: usize| FlockMetricsMessage {
            t,
            period: 0,
            robots: 10,
            nearest_neighbour_spacing_m: 1.5,
            neighbour_velocity_difference_m_s: 0.1,
            order_parameter: 0.9,
            components: 1,
            minimum_separation_m: 1.2,
            average_distance_m: 2.0,
            mean_sweeps: Some(sweeps as f64),
            max_sweeps: Some(sweeps + 1),
            plan_step_ms: None,
        };
        b.on_metrics(&metrics(1.0, 3), Some(4.0));
        b.on_metrics(&metrics(1.2, 5), None);
        assert!(!b.wants_plans());
        let m = b.finish(RecordingState::Complete);
        let f = &m.flock;
        assert_eq!(f.periods, 2);
        assert_eq!(f.order.points(), [(1.0, 0.9), (1.2, 0.9)]);
        assert_eq!(f.mean_sweeps_stats.mean(), Some(4.0));
        assert_eq!(f.max_sweeps_stats.max, Some(6.0));
        assert_eq!(
            (f.planner_ms_stats.n, f.planner_ms_stats.max),
            (1, Some(4.0))
        );
        assert!(!f.from_plans);
    }

    #[test]
    fn a_config_that_does_not_load_is_noted_and_drones_keep_their_names() {
        let mut info = run();
        info.config_toml =
            "[[drones]]\nname = \"alpha\"\nuri = \"nowhere\"\n\n[[drones]]\nname = \"beta\"\n"
                .into();
        let mut b = ReportBuilder::new(&info);
        phase(&mut b, 1.0, 2, DronePhase::Armed, DronePhase::TakingOff);
        b.on_status(&status("gamma", 1.0, None, None, "armed"));
        let m = b.finish(RecordingState::Complete);
        assert!(m.header.config_note.is_some());
        let names: Vec<&str> = m.drones.iter().map(|d| d.name.as_str()).collect();
        assert_eq!(names, ["alpha", "beta", "drone2", "gamma"]);
    }

    #[test]
    fn a_format_one_file_gets_its_metrics_from_the_plans() {
        let mut info = run();
        info.recording_format = 1;
        let mut b = ReportBuilder::new(&info);
        assert!(b.wants_plans());
        let robot = |i: usize, x: f64| PlanRecord {
            drone: DroneIndex(i),
            status: Default::default(),
            position: Vec3::new(x, 0.0, 1.0),
            velocity: Vec3::new(0.1, 0.0, 0.0),
            plan: crate::flocking::RobotPlan::hold(),
        };
        b.on_event(&StationEvent::Plan {
            t: 5.0,
            due: None,
            period: 1,
            controller: "mfa".into(),
            robots: vec![robot(0, 0.0), robot(1, 1.0), robot(2, 3.0)],
        });
        let m = b.finish(RecordingState::Complete);
        assert!(m.flock.from_plans);
        assert_eq!(m.flock.periods, 1);
        assert_eq!(m.flock.minimum_separation_m.points(), [(5.0, 1.0)]);
        assert_eq!(m.flock.order.points(), [(5.0, 1.0)]);
    }
}
