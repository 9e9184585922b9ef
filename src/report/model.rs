//! The report model: what `flockd report` shows of one recorded flight, as plain data
//! (built by [`super::build::ReportBuilder`], drawn by [`super::figures`] and
//! [`super::html`]).
//!
//! Times are station time in seconds since the run start. Every series is a
//! [`BoundedSeries`] (bounded size, extremes kept); every statistic (maximum, RMS, counts)
//! is computed on all recorded samples, not on the kept points. Lists that could grow
//! without bound on a pathological flight (phase spans, failsafe markers, log lines,
//! collisions) keep their first entries up to a cap and count the rest.

use crate::station::evidence::{FlightOutcome, OutcomeCounts};
use crate::station::scheduler::SchedulerStats;
use crate::transport::TransportStats;

use super::series::BoundedSeries;

/// The longest list of spans, markers, collisions or log lines kept.
pub const MAX_LIST: usize = 500;

/// A list capped at [`MAX_LIST`] entries that counts what it left out.
#[derive(Debug, Clone, PartialEq)]
pub struct Capped<T> {
    pub items: Vec<T>,
    /// Entries not kept.
    pub dropped: usize,
}

impl<T> Default for Capped<T> {
    fn default() -> Self {
        Self {
            items: Vec::new(),
            dropped: 0,
        }
    }
}

impl<T> Capped<T> {
    pub fn push(&mut self, item: T) {
        if self.items.len() < MAX_LIST {
            self.items.push(item);
        } else {
            self.dropped += 1;
        }
    }

    pub fn last_mut(&mut self) -> Option<&mut T> {
        self.items.last_mut()
    }

    /// Entries seen, kept or not.
    pub fn seen(&self) -> usize {
        self.items.len() + self.dropped
    }
}

/// A stretch of time in one phase (`label`: the phase's snake_case name).
#[derive(Debug, Clone, PartialEq)]
pub struct Span {
    pub start: f64,
    /// Where the next phase began, or the end of the recording.
    pub end: f64,
    pub label: String,
}

/// An instant event (a failsafe) with what the station said about it.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    pub t: f64,
    pub label: String,
    pub detail: String,
}

/// How the recording ended, for the page.
#[derive(Debug, Clone, PartialEq)]
pub enum RecordingState {
    Complete,
    /// Torn (a crash or Ctrl-C): the reader's description of where and what was read.
    Torn(String),
}

/// The page header.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// Where the config came from (`configs/default.toml`, `built-in default`, …).
    pub config_source: String,
    /// The config's `description`, when it has one.
    pub description: Option<String>,
    /// The driver that wrote the file (`sim`, `fly`, …).
    pub driver: String,
    pub flockd_version: String,
    pub recording_format: u32,
    /// Wall-clock start, ns since the Unix epoch.
    pub start_unix_ns: u64,
    /// Time of the last message, s.
    pub duration_s: f64,
    pub drone_names: Vec<String>,
    pub radio_names: Vec<String>,
    /// Swarm phases in the order entered.
    pub phases_reached: Vec<String>,
    pub outcomes: OutcomeCounts,
    /// Pairs closer than [`super::build::COLLISION_M`] in the mocap frames (once per
    /// approach).
    pub collisions: usize,
    /// Smallest distance between two tracked drones in any mocap frame, m; with when and
    /// which pair.
    pub min_separation: Option<ClosestPair>,
    pub mocap_frames: u64,
    pub failsafes: usize,
    pub rejected_poses: usize,
    /// Why the recorded config could not be read in full (drone names then come from the
    /// recording's own topics; link statistics per drone are not attributed).
    pub config_note: Option<String>,
    pub recording: RecordingState,
}

/// The closest approach of two drones.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosestPair {
    pub distance_m: f64,
    pub t: f64,
    pub drones: [String; 2],
}

/// Two drones closer than the collision distance.
#[derive(Debug, Clone, PartialEq)]
pub struct Collision {
    /// When the approach began.
    pub t: f64,
    pub drones: [String; 2],
    pub closest_m: f64,
}

/// The flock's metrics per planning period (`/flock/metrics`), paper Fig. 4.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FlockSeries {
    /// Planning periods recorded.
    pub periods: u64,
    /// Mean nearest-neighbour distance d_nn, m.
    pub nearest_neighbour_m: BoundedSeries,
    /// Neighbourhood velocity difference D_v^nb, m/s.
    pub velocity_difference_m_s: BoundedSeries,
    /// Order (alignment) parameter, 0–1.
    pub order: BoundedSeries,
    /// Connected components of the neighbourhood graph.
    pub components: BoundedSeries,
    /// Minimum separation of the planned swarm, m.
    pub minimum_separation_m: BoundedSeries,
    pub mean_sweeps: BoundedSeries,
    pub max_sweeps: BoundedSeries,
    /// Planner time per period, ms (empty when the recording has none).
    pub planner_ms: BoundedSeries,
    /// Over every period: planner time (ms), mean and max sweeps.
    pub planner_ms_stats: Stat,
    pub mean_sweeps_stats: Stat,
    pub max_sweeps_stats: Stat,
    /// Periods computed from the station's plans (format 1 has no `/flock/metrics`).
    pub from_plans: bool,
}

/// Count, sum and maximum of a quantity over every sample.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Stat {
    pub n: u64,
    pub sum: f64,
    pub max: Option<f64>,
}

impl Stat {
    pub fn add(&mut self, x: f64) {
        self.n += 1;
        self.sum += x;
        self.max = Some(self.max.map_or(x, |m| m.max(x)));
    }

    pub fn mean(&self) -> Option<f64> {
        (self.n > 0).then(|| self.sum / self.n as f64)
    }
}

/// One drone's tracking-error statistics over every status sample.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackingStats {
    pub samples: u64,
    pub max_m: f64,
    pub sum_sq: f64,
    /// The same while the drone was flocking.
    pub flocking_samples: u64,
    pub flocking_max_m: f64,
    pub flocking_sum_sq: f64,
}

impl TrackingStats {
    pub fn add(&mut self, e: f64, flocking: bool) {
        self.samples += 1;
        self.max_m = self.max_m.max(e);
        self.sum_sq += e * e;
        if flocking {
            self.flocking_samples += 1;
            self.flocking_max_m = self.flocking_max_m.max(e);
            self.flocking_sum_sq += e * e;
        }
    }

    pub fn rms_m(&self) -> Option<f64> {
        (self.samples > 0).then(|| (self.sum_sq / self.samples as f64).sqrt())
    }

    pub fn flocking_rms_m(&self) -> Option<f64> {
        (self.flocking_samples > 0)
            .then(|| (self.flocking_sum_sq / self.flocking_samples as f64).sqrt())
    }
}

/// One drone's unicast traffic, from the recorded packets.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LinkCounts {
    pub unicast_sent: u64,
    pub acked: u64,
    pub no_ack: u64,
    pub over_budget: u64,
    /// Transport errors (counted as no ack by the station).
    pub errors: u64,
    /// Retries over all acked packets.
    pub retries: u64,
    pub downlink: u64,
    pub rssi_n: u64,
    pub rssi_sum: f64,
    pub rssi_min: Option<i16>,
    pub rssi_max: Option<i16>,
}

impl LinkCounts {
    /// Share of unicasts that got no ack (no ack or error) among those that went out.
    pub fn loss(&self) -> Option<f64> {
        let out = self.acked + self.no_ack + self.errors;
        (out > 0).then(|| (self.no_ack + self.errors) as f64 / out as f64)
    }

    pub fn mean_retries(&self) -> Option<f64> {
        (self.acked > 0).then(|| self.retries as f64 / self.acked as f64)
    }

    pub fn mean_rssi_dbm(&self) -> Option<f64> {
        (self.rssi_n > 0).then(|| self.rssi_sum / self.rssi_n as f64)
    }
}

/// One drone.
#[derive(Debug, Clone, PartialEq)]
pub struct DroneReport {
    pub name: String,
    /// Radio that carries it (from the config), if known.
    pub radio: Option<String>,
    /// Distance from its setpoint, m (`/drones/<name>/status`).
    pub tracking_error_m: BoundedSeries,
    pub tracking: TrackingStats,
    pub phases: Capped<Span>,
    pub failsafes: Capped<Marker>,
    pub link: LinkCounts,
    pub outcome: FlightOutcome,
    /// Its last phase (snake_case name).
    pub final_phase: String,
}

/// Traffic classes of the packets/s figure, by packet kind.
pub const PACKET_CLASSES: [&str; 5] = [
    "setpoints",
    "poses",
    "commands",
    "emergency stop",
    "downlink",
];

/// One radio.
#[derive(Debug, Clone, PartialEq)]
pub struct RadioReport {
    pub name: String,
    /// Packets per second per [`PACKET_CLASSES`] entry, in 1 s bins.
    pub packets_per_s: Vec<BoundedSeries>,
    /// Packets per class over the whole recording.
    pub packets: [u64; PACKET_CLASSES.len()],
    /// Largest number of uplink packets in one 1 s bin.
    pub peak_uplink_per_s: u64,
    /// Scheduler counters from the last link-statistics event.
    pub scheduler: Option<SchedulerStats>,
    pub budget_packets_per_s: Option<f64>,
    /// Transport counters from the last `/radio/<name>/stats` message.
    pub transport: Option<TransportStats>,
}

/// One `/log` line.
#[derive(Debug, Clone, PartialEq)]
pub struct LogLine {
    pub t: f64,
    /// `foxglove.LogLevel` (2 info, 3 warning, 4 error, …).
    pub level: u8,
    pub name: String,
    pub message: String,
}

/// Everything the report shows.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportModel {
    pub header: Header,
    /// Swarm phases over time.
    pub swarm_phases: Capped<Span>,
    pub flock: FlockSeries,
    pub drones: Vec<DroneReport>,
    /// Mean and maximum tracking error over the drones with a sample at the same instant
    /// (the status topics of all drones are written together), m.
    pub swarm_tracking_mean_m: BoundedSeries,
    pub swarm_tracking_max_m: BoundedSeries,
    pub radios: Vec<RadioReport>,
    /// Whether `/radio/*/packets` held any packet (`[recording] packets = false` records none).
    pub packets_recorded: bool,
    pub collisions: Capped<Collision>,
    pub log: Capped<LogLine>,
}
