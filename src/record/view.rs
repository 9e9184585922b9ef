//! The Foxglove view of a run: Foxglove-native topics derived from what a driver records
//! (mocap frames and station events), written beside them.
//!
//! Contract ([`SwarmView`]): fed every recorded mocap frame ([`SwarmView::on_frame`]) and
//! station event ([`SwarmView::on_event`]) in order, it writes, with drones named as in the
//! config (`cf1`, …) everywhere:
//! - every [`VIEW_PERIOD`] of frames: `/tf` (`foxglove.FrameTransforms`, `world` → each
//!   drone), `/drones/<name>/pose` (`foxglove.PoseInFrame` in `world`) and
//!   `/drones/<name>/status` ([`DroneStatusMessage`]: phase, failsafe, tracking error,
//!   setpoint and track age, speed, link counters from [`SwarmView::on_links`]);
//! - every [`SCENE_PERIOD`] of frames: `/scene` (`foxglove.SceneUpdate`: per drone a box
//!   and its name locked to the drone's `/tf` frame, entity `body/<name>`, and in `world`
//!   its setpoint and its velocity arrow, entity `<name>`; the neighbourhood links of the
//!   last plan; the geofence box; every [`TRAIL_PERIOD`] a trail per drone: a line through
//!   its last [`TRAIL_LENGTH`] of positions);
//! - on each plan: `/flock/metrics` ([`FlockMetricsMessage`]: the paper's metrics of the
//!   planned swarm, solver sweeps, the wall time of the planning step when the driver
//!   measured it, [`SwarmView::on_plan_step_time`]);
//! - on each phase change, failsafe, operator command, rejected pose and refused intent:
//!   `/log` (`foxglove.Log`).
//!
//! Only drones with a tracked pose appear in `/tf`, `/scene` and the pose topics. The view is
//! a function of what it is fed (no clock of its own): the recorded stream plus the
//! driver's link counters and planning-step times. Numbers are rounded (a view, not the
//! record): in the JSON topics to 0.1 mm / 0.1 mm/s, in the Foxglove (protobuf) ones to
//! multiples of 2^-10 m (0.98 mm; 0.001 of a quaternion component), which compress.

use std::collections::{HashMap, VecDeque};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use serde_json::json;

use super::foxglove::{
    ArrowPrimitive, Color, CubePrimitive, FrameTransform, FrameTransforms, LinePrimitive, Log,
    LogLevel, Point3, PoseInFrame, SceneEntity, SceneUpdate, TextPrimitive, LINE_LIST, LINE_STRIP,
};
use super::messages::{FoxglovePose, FoxgloveQuaternion, FoxgloveTime, FoxgloveVector3};
use super::schema::RecordSchema;
use super::{Publisher, RecordError};
use crate::config::FlockdConfig;
use crate::flocking::metrics::SwarmMetrics;
use crate::model::{MocapFrame, Quat, Vec3};
use crate::station::flight::DronePhase;
use crate::station::io::StationEvent;
use crate::station::safety::Failsafe;

/// How often the pose, transform, scene and status topics are written (of `now`).
pub const VIEW_PERIOD: Duration = Duration::from_millis(100);

/// How often `/scene` is written (of `now`): the drones' boxes ride on their `/tf` frames
/// (every [`VIEW_PERIOD`]); setpoints, velocity arrows and links are redrawn at this rate.
pub const SCENE_PERIOD: Duration = Duration::from_millis(200);

/// How much of each drone's path its trail in `/scene` shows.
pub const TRAIL_LENGTH: Duration = Duration::from_secs(3);
/// Spacing of a trail's points.
pub const TRAIL_SPACING: Duration = Duration::from_millis(200);
/// How often the trails are sent (an entity stays in the scene until replaced).
pub const TRAIL_PERIOD: Duration = Duration::from_millis(500);
/// The window of the link ack ratio in `/drones/<name>/status`.
pub const LINK_WINDOW: Duration = Duration::from_secs(1);

/// One drone's link as the driver saw it since the start: every unicast sent to it and
/// what became of it (counters only grow).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DroneLinkCounters {
    pub sent: u64,
    pub acked: u64,
    /// Retransmissions used by the acked unicasts.
    pub retries: u64,
    /// The last RSSI an ack reported, dBm (radios that report it).
    pub last_rssi_dbm: Option<i16>,
}

/// Topic names of the view.
pub mod topics {
    pub const TF: &str = "/tf";
    pub const SCENE: &str = "/scene";
    pub const LOG: &str = "/log";
    pub const FLOCK_METRICS: &str = "/flock/metrics";
    /// `/drones/<name>/pose`.
    pub fn drone_pose(name: &str) -> String {
        format!("/drones/{name}/pose")
    }
    /// `/drones/<name>/status`.
    pub fn drone_status(name: &str) -> String {
        format!("/drones/{name}/status")
    }
}

/// The world frame of every pose.
pub const WORLD_FRAME: &str = "world";

/// `/drones/<name>/status`: one drone's state as time series.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DroneStatusMessage {
    /// Station time, s.
    pub t: f64,
    pub drone: String,
    pub phase: String,
    /// The active failsafe, if any.
    pub failsafe: Option<String>,
    /// Distance from the last setpoint's position to the measured position, m.
    pub tracking_error_m: Option<f64>,
    /// Time since the last setpoint streamed, s.
    pub setpoint_age_s: Option<f64>,
    /// Time since the tracker last accepted a pose, s (from the last tracker snapshot).
    pub track_age_s: Option<f64>,
    pub track_stale: bool,
    /// Tracked speed, m/s.
    pub speed_m_s: Option<f64>,
    /// Unicasts sent to the drone since the start, and how many were acked.
    #[serde(default)]
    pub link_sent: u64,
    #[serde(default)]
    pub link_acked: u64,
    /// Acked / sent over the last [`LINK_WINDOW`] (`None`: nothing sent in it).
    #[serde(default)]
    pub link_ack_ratio: Option<f64>,
    /// Retransmissions used by acked unicasts since the start.
    #[serde(default)]
    pub link_retries: u64,
    /// The last RSSI an ack reported, dBm (`None`: the radio does not report it, e.g. the
    /// simulated one).
    #[serde(default)]
    pub rssi_dbm: Option<i16>,
    /// Battery voltage, V: the place for a battery reading once the station has one; `None`
    /// until then.
    #[serde(default)]
    pub battery_v: Option<f64>,
}

impl RecordSchema for DroneStatusMessage {
    const SCHEMA_NAME: &'static str = "flockd.DroneStatus";
    fn json_schema() -> serde_json::Value {
        let num = json!({"type": ["number", "null"]});
        json!({
            "type": "object",
            "title": <Self as RecordSchema>::SCHEMA_NAME,
            "properties": {
                "t": {"type": "number"},
                "drone": {"type": "string"},
                "phase": {"type": "string"},
                "failsafe": {"type": ["string", "null"]},
                "tracking_error_m": num, "setpoint_age_s": num, "track_age_s": num,
                "track_stale": {"type": "boolean"},
                "speed_m_s": num,
                "link_sent": {"type": "integer", "minimum": 0},
                "link_acked": {"type": "integer", "minimum": 0},
                "link_ack_ratio": num,
                "link_retries": {"type": "integer", "minimum": 0},
                "rssi_dbm": {"type": ["integer", "null"]},
                "battery_v": num
            },
            "required": ["t", "drone", "phase", "track_stale"]
        })
    }
}

/// `/flock/metrics`: the flock in one planning period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlockMetricsMessage {
    /// Station time, s.
    pub t: f64,
    pub period: u64,
    pub robots: usize,
    /// Mean nearest-neighbour distance d_nn, m.
    pub nearest_neighbour_spacing_m: f64,
    /// Mean velocity difference over the k-NN graph D_v^nb, m/s.
    pub neighbour_velocity_difference_m_s: f64,
    pub order_parameter: f64,
    pub components: usize,
    pub minimum_separation_m: f64,
    pub average_distance_m: f64,
    /// Mean and maximum solver sweeps over the robots planned by MFA.
    pub mean_sweeps: Option<f64>,
    pub max_sweeps: Option<usize>,
    /// Wall time of this period's solve, ms, as the driver measured it (the planner's, or
    /// the whole station step's when the core planned inside it); `None` when not measured.
    #[serde(default)]
    pub plan_step_ms: Option<f64>,
}

impl RecordSchema for FlockMetricsMessage {
    const SCHEMA_NAME: &'static str = "flockd.FlockMetrics";
    fn json_schema() -> serde_json::Value {
        json!({
            "type": "object",
            "title": <Self as RecordSchema>::SCHEMA_NAME,
            "properties": {
                "t": {"type": "number"},
                "period": {"type": "integer", "minimum": 0},
                "robots": {"type": "integer", "minimum": 0},
                "nearest_neighbour_spacing_m": {"type": "number"},
                "neighbour_velocity_difference_m_s": {"type": "number"},
                "order_parameter": {"type": "number"},
                "components": {"type": "integer", "minimum": 0},
                "minimum_separation_m": {"type": "number"},
                "average_distance_m": {"type": "number"},
                "mean_sweeps": {"type": ["number", "null"]},
                "max_sweeps": {"type": ["integer", "null"]},
                "plan_step_ms": {"type": ["number", "null"]}
            },
            "required": ["t", "period", "robots", "nearest_neighbour_spacing_m",
                         "neighbour_velocity_difference_m_s", "order_parameter", "components",
                         "minimum_separation_m", "average_distance_m"]
        })
    }
}

#[derive(Debug, Clone, Default)]
struct DroneState {
    pose: Option<(Vec3, Option<Quat>)>,
    setpoint: Option<(Duration, Vec3)>,
    velocity: Option<Vec3>,
    track_age_s: Option<f64>,
    track_stale: bool,
    phase: Option<DronePhase>,
    failsafe: Option<Failsafe>,
    neighbours: Vec<usize>,
    link: DroneLinkCounters,
    /// (time, sent, acked) of the last [`LINK_WINDOW`] of status messages.
    link_window: VecDeque<(Duration, u64, u64)>,
    trail: VecDeque<(Duration, Vec3)>,
}

/// See the module docs.
#[derive(Debug, Clone)]
pub struct SwarmView {
    names: Vec<String>,
    body_to_drone: HashMap<String, usize>,
    geofence: ([f64; 3], [f64; 3]),
    k: usize,
    drones: Vec<DroneState>,
    next_view: Duration,
    next_trails: Duration,
    next_scene: Duration,
    plan_step: Option<Duration>,
}

/// `x` to 0.1 mm (decimal: short in the JSON topics).
fn r4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

/// Steps of [`on_grid`]: 2^-10 m (0.98 mm).
const GRID: f64 = 1024.0;

/// `x` to a multiple of 2^-10 (0.98 mm; 0.001 of a quaternion component, 0.1°), for the
/// protobuf topics: a binary fraction leaves the low mantissa bits of the double zero, so
/// the view's doubles compress (a decimal 0.1 mm would not).
fn on_grid(x: f64) -> f64 {
    (x * GRID).round() / GRID
}

fn vector(v: &Vec3) -> FoxgloveVector3 {
    FoxgloveVector3 {
        x: on_grid(v.x),
        y: on_grid(v.y),
        z: on_grid(v.z),
    }
}

fn point(v: &Vec3) -> Point3 {
    Point3 {
        x: on_grid(v.x),
        y: on_grid(v.y),
        z: on_grid(v.z),
    }
}

fn quaternion(q: Option<&Quat>) -> FoxgloveQuaternion {
    let c = q.map_or_else(|| Quat::identity().coords, |q| q.coords);
    FoxgloveQuaternion {
        x: on_grid(c[0]),
        y: on_grid(c[1]),
        z: on_grid(c[2]),
        w: on_grid(c[3]),
    }
}

fn pose_at(p: &Vec3, q: Option<&Quat>) -> FoxglovePose {
    FoxglovePose {
        position: vector(p),
        orientation: quaternion(q),
    }
}

/// The rotation taking +x to the direction of `v` (identity for a zero vector).
fn x_to(v: &Vec3) -> FoxgloveQuaternion {
    let n = v.norm();
    if n.is_nan() || n <= 1e-9 {
        return quaternion(None);
    }
    let u = v / n;
    let (w, x, y, z) = if u.x < -0.999_999 {
        (0.0, 0.0, 0.0, 1.0)
    } else {
        (1.0 + u.x, 0.0, -u.z, u.y)
    };
    let m = (w * w + x * x + y * y + z * z).sqrt();
    FoxgloveQuaternion {
        x: on_grid(x / m),
        y: on_grid(y / m),
        z: on_grid(z / m),
        w: on_grid(w / m),
    }
}

/// The serialized name of a serde enum value (`flocking`, `tracking_stale`, …).
fn tag<T: Serialize + std::fmt::Debug>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        _ => format!("{v:?}"),
    }
}

const DRONE_COLOR: Color = Color::rgba(0.2, 0.5, 1.0, 0.9);
const FLOCKING_COLOR: Color = Color::rgba(0.1, 0.8, 0.3, 0.9);
const ALERT_COLOR: Color = Color::rgba(1.0, 0.2, 0.2, 0.9);
const SETPOINT_COLOR: Color = Color::rgba(1.0, 0.8, 0.1, 0.8);
const ARROW_COLOR: Color = Color::rgba(1.0, 0.5, 0.0, 0.9);
const LINK_COLOR: Color = Color::rgba(0.6, 0.6, 0.6, 0.6);
const FENCE_COLOR: Color = Color::rgba(1.0, 0.3, 0.3, 0.5);
const TEXT_COLOR: Color = Color::rgba(1.0, 1.0, 1.0, 1.0);
const TRAIL_COLOR: Color = Color::rgba(0.3, 0.7, 1.0, 0.6);

impl SwarmView {
    /// The view of a run flown with `config`.
    pub fn new(config: &FlockdConfig) -> Self {
        let names: Vec<String> = config.drones.iter().map(|d| d.name.clone()).collect();
        let body_to_drone = config
            .drones
            .iter()
            .enumerate()
            .map(|(i, d)| (d.mocap_body_name().to_string(), i))
            .collect();
        Self {
            drones: vec![DroneState::default(); names.len()],
            names,
            body_to_drone,
            geofence: (config.geofence.min, config.geofence.max),
            k: config.flocking.k,
            next_view: Duration::ZERO,
            next_trails: Duration::ZERO,
            next_scene: Duration::ZERO,
            plan_step: None,
        }
    }

    fn name(&self, drone: usize) -> String {
        self.names
            .get(drone)
            .cloned()
            .unwrap_or_else(|| format!("drone{drone}"))
    }

    /// A mocap frame recorded at `now`; writes the periodic topics when one is due.
    pub fn on_frame(
        &mut self,
        out: &mut Publisher,
        now: Duration,
        frame: &MocapFrame,
    ) -> Result<(), RecordError> {
        for b in &frame.bodies {
            if !b.tracked || !b.position.iter().all(|c| c.is_finite()) {
                continue;
            }
            if let Some(&i) = self.body_to_drone.get(&b.name) {
                self.drones[i].pose = Some((b.position, b.orientation));
            }
        }
        if now >= self.next_view {
            self.next_view = now + VIEW_PERIOD;
            self.write_view(out, now)?;
        }
        Ok(())
    }

    /// The driver's link counters, by drone index (shown in the next status messages).
    pub fn on_links(&mut self, links: &[DroneLinkCounters]) {
        for (d, l) in self.drones.iter_mut().zip(links) {
            d.link = *l;
        }
    }

    /// The wall time of the station step whose events come next, measured by the driver
    /// when that step planned (reported with the plan's `/flock/metrics`).
    pub fn on_plan_step_time(&mut self, step: Duration) {
        self.plan_step = Some(step);
    }

    /// A station event recorded at `now`.
    pub fn on_event(
        &mut self,
        out: &mut Publisher,
        now: Duration,
        event: &StationEvent,
    ) -> Result<(), RecordError> {
        let log = |level: LogLevel, name: String, message: String| (level, name, message);
        let entry = match event {
            StationEvent::SwarmPhase {
                from, to, reason, ..
            } => Some(log(
                LogLevel::Info,
                "swarm".into(),
                format!(
                    "swarm phase {} → {}: {reason}",
                    from.as_ref().map_or_else(|| "start".to_string(), tag),
                    tag(to)
                ),
            )),
            StationEvent::DronePhase {
                drone,
                from,
                to,
                reason,
                ..
            } => {
                if let Some(d) = self.drones.get_mut(drone.0) {
                    d.phase = Some(*to);
                }
                let level = match to {
                    DronePhase::Lost | DronePhase::Failed | DronePhase::EmergencyStopped => {
                        LogLevel::Error
                    }
                    DronePhase::Holding | DronePhase::Stopping | DronePhase::Stopped => {
                        LogLevel::Warning
                    }
                    _ => LogLevel::Info,
                };
                let name = self.name(drone.0);
                Some(log(
                    level,
                    name.clone(),
                    format!("{name}: {} → {}: {reason}", tag(from), tag(to)),
                ))
            }
            StationEvent::Failsafe {
                drone,
                failsafe,
                detail,
                ..
            } => {
                if let Some(d) = self.drones.get_mut(drone.0) {
                    d.failsafe = Some(*failsafe);
                }
                let name = self.name(drone.0);
                Some(log(
                    LogLevel::Error,
                    name.clone(),
                    format!("{name}: failsafe {}: {detail}", tag(failsafe)),
                ))
            }
            StationEvent::MocapRejected {
                drone,
                frame_number,
                reason,
                ..
            } => {
                let name = self.name(drone.0);
                Some(log(
                    LogLevel::Warning,
                    name.clone(),
                    format!(
                        "{name}: pose of frame {frame_number} rejected: {}",
                        tag(reason)
                    ),
                ))
            }
            StationEvent::Operator { command, .. } => Some(log(
                LogLevel::Info,
                "operator".into(),
                format!("operator command: {}", tag(command)),
            )),
            StationEvent::EncodeError { kind, error, .. } => Some(log(
                LogLevel::Error,
                "station".into(),
                format!("intent {kind} not sent: {error}"),
            )),
            StationEvent::SwarmCommand {
                station,
                command,
                reason,
                ..
            } => Some(log(
                LogLevel::Warning,
                "swarm".into(),
                format!(
                    "swarm command {} from station {station} ({reason})",
                    tag(command)
                ),
            )),
            StationEvent::SwarmBarrier { phase, detail, .. } => Some(log(
                LogLevel::Warning,
                "swarm".into(),
                format!("swarm barrier for {}: {detail}", tag(phase)),
            )),
            StationEvent::Tracker { tracks, .. } => {
                for t in tracks {
                    if let Some(d) = self.drones.get_mut(t.drone.0) {
                        d.velocity = Some(t.velocity);
                        d.track_age_s = t.age_s;
                        d.track_stale = t.stale;
                    }
                }
                None
            }
            StationEvent::Setpoints { setpoints, .. } => {
                for s in setpoints {
                    if let Some(d) = self.drones.get_mut(s.drone.0) {
                        d.setpoint = Some((now, s.setpoint.position));
                    }
                }
                None
            }
            StationEvent::Plan { period, robots, .. } => {
                for r in robots {
                    if let Some(d) = self.drones.get_mut(r.drone.0) {
                        d.neighbours = r.plan.neighbors.clone();
                    }
                }
                self.write_metrics(out, now, *period, robots)?;
                None
            }
            StationEvent::Answer { .. }
            | StationEvent::LinkStats { .. }
            | StationEvent::Status(_) => None,
        };
        if let Some((level, name, message)) = entry {
            let log = Log {
                timestamp: FoxgloveTime::from_unix_ns(out.unix_ns_at(now)),
                level,
                message,
                name,
                file: String::new(),
                line: 0,
            };
            out.write_typed(topics::LOG, now, &log)?;
        }
        Ok(())
    }

    fn write_metrics(
        &mut self,
        out: &mut Publisher,
        now: Duration,
        period: u64,
        robots: &[crate::station::io::PlanRecord],
    ) -> Result<(), RecordError> {
        let positions: Vec<Vec3> = robots.iter().map(|r| r.position).collect();
        let velocities: Vec<Vec3> = robots.iter().map(|r| r.velocity).collect();
        let m = SwarmMetrics::measure(&positions, &velocities, self.k);
        let sweeps: Vec<usize> = robots
            .iter()
            .filter_map(|r| r.plan.diagnostics.as_ref().map(|d| d.sweeps))
            .collect();
        let message = FlockMetricsMessage {
            t: now.as_secs_f64(),
            period,
            robots: robots.len(),
            nearest_neighbour_spacing_m: m.nearest_neighbour_spacing,
            neighbour_velocity_difference_m_s: m.neighbour_velocity_difference,
            order_parameter: m.order_parameter,
            components: m.components,
            minimum_separation_m: m.minimum_separation,
            average_distance_m: m.average_distance,
            mean_sweeps: (!sweeps.is_empty())
                .then(|| sweeps.iter().sum::<usize>() as f64 / sweeps.len() as f64),
            max_sweeps: sweeps.iter().max().copied(),
            plan_step_ms: self.plan_step.take().map(|d| r4(d.as_secs_f64() * 1e3)),
        };
        out.write_typed(topics::FLOCK_METRICS, now, &message)
    }

    /// Update each drone's link window and trail for a view written at `now`.
    fn advance(&mut self, now: Duration) {
        for d in &mut self.drones {
            d.link_window.push_back((now, d.link.sent, d.link.acked));
            while d
                .link_window
                .front()
                .is_some_and(|(t, _, _)| now.saturating_sub(*t) > LINK_WINDOW)
            {
                d.link_window.pop_front();
            }
            if let Some((p, _)) = d.pose {
                let due = d
                    .trail
                    .back()
                    .is_none_or(|(t, _)| now.saturating_sub(*t) >= TRAIL_SPACING);
                if due {
                    d.trail.push_back((now, p));
                }
            }
            while d
                .trail
                .front()
                .is_some_and(|(t, _)| now.saturating_sub(*t) > TRAIL_LENGTH)
            {
                d.trail.pop_front();
            }
        }
    }

    fn write_view(&mut self, out: &mut Publisher, now: Duration) -> Result<(), RecordError> {
        self.advance(now);
        let scene_due = now >= self.next_scene;
        if scene_due {
            self.next_scene = now + SCENE_PERIOD;
        }
        let trails_due = scene_due && now >= self.next_trails;
        if trails_due {
            self.next_trails = now + TRAIL_PERIOD;
        }
        let stamp = FoxgloveTime::from_unix_ns(out.unix_ns_at(now));
        let mut transforms = Vec::new();
        let mut entities = Vec::new();
        let mut links = Vec::new();
        for (i, d) in self.drones.iter().enumerate() {
            let name = self.name(i);
            let (window_sent, window_acked) = match (d.link_window.front(), d.link_window.back()) {
                (Some(a), Some(b)) => (b.1.saturating_sub(a.1), b.2.saturating_sub(a.2)),
                _ => (0, 0),
            };
            let status = DroneStatusMessage {
                t: now.as_secs_f64(),
                drone: name.clone(),
                phase: d.phase.as_ref().map_or_else(|| "unknown".to_string(), tag),
                failsafe: d.failsafe.as_ref().map(tag),
                tracking_error_m: match (&d.pose, &d.setpoint) {
                    (Some((p, _)), Some((_, s))) => Some(r4((p - s).norm())),
                    _ => None,
                },
                setpoint_age_s: d
                    .setpoint
                    .map(|(t, _)| r4(now.saturating_sub(t).as_secs_f64())),
                track_age_s: d.track_age_s.map(r4),
                track_stale: d.track_stale,
                speed_m_s: d.velocity.map(|v| r4(v.norm())),
                link_sent: d.link.sent,
                link_acked: d.link.acked,
                link_ack_ratio: (window_sent > 0)
                    .then(|| r4(window_acked as f64 / window_sent as f64)),
                link_retries: d.link.retries,
                rssi_dbm: d.link.last_rssi_dbm,
                battery_v: None,
            };
            out.write_typed(&topics::drone_status(&name), now, &status)?;
            let Some((p, q)) = &d.pose else {
                continue;
            };
            transforms.push(FrameTransform {
                timestamp: stamp,
                parent_frame_id: WORLD_FRAME.into(),
                child_frame_id: name.clone(),
                translation: vector(p),
                rotation: quaternion(q.as_ref()),
            });
            let pose = PoseInFrame {
                timestamp: stamp,
                frame_id: WORLD_FRAME.into(),
                pose: pose_at(p, q.as_ref()),
            };
            out.write_typed(&topics::drone_pose(&name), now, &pose)?;
            if scene_due {
                self.drone_scene(i, p, stamp, trails_due, &mut entities, &mut links);
            }
        }
        out.write_typed(topics::TF, now, &FrameTransforms { transforms })?;
        if !scene_due {
            return Ok(());
        }
        let mut links_entity = SceneEntity::new(stamp, WORLD_FRAME, "neighbourhood", 0.0);
        links_entity.lines.push(LinePrimitive {
            line_type: LINE_LIST,
            pose: pose_at(&Vec3::zeros(), None),
            thickness: 0.01,
            scale_invariant: false,
            points: links,
            color: LINK_COLOR,
            colors: Vec::new(),
            indices: Vec::new(),
        });
        entities.push(links_entity);
        entities.push(self.geofence_entity(stamp));
        out.write_typed(
            topics::SCENE,
            now,
            &SceneUpdate {
                deletions: Vec::new(),
                entities,
            },
        )
    }

    /// Drone `i`'s entities of a `/scene` at `stamp` (its trail too when `trails_due`), and
    /// its neighbourhood links, its position being `p`.
    fn drone_scene(
        &self,
        i: usize,
        p: &Vec3,
        stamp: FoxgloveTime,
        trails_due: bool,
        entities: &mut Vec<SceneEntity>,
        links: &mut Vec<Point3>,
    ) {
        let d = &self.drones[i];
        let name = self.name(i);
        // The box and the name ride on the drone's frame (`/tf`): the same bytes every
        // time, which compress to nearly nothing.
        let mut body = SceneEntity::new(stamp, &name, &format!("body/{name}"), 0.0);
        body.frame_locked = true;
        let mut e = SceneEntity::new(stamp, WORLD_FRAME, &name, 0.0);
        let color = if d.failsafe.is_some() {
            ALERT_COLOR
        } else if d.phase == Some(DronePhase::Flocking) {
            FLOCKING_COLOR
        } else {
            DRONE_COLOR
        };
        body.cubes.push(CubePrimitive {
            pose: pose_at(&Vec3::zeros(), None),
            size: FoxgloveVector3 {
                x: 0.1,
                y: 0.1,
                z: 0.03,
            },
            color,
        });
        body.texts.push(TextPrimitive {
            pose: pose_at(&Vec3::new(0.0, 0.0, 0.12), None),
            billboard: true,
            font_size: 14.0,
            scale_invariant: true,
            color: TEXT_COLOR,
            text: name.clone(),
        });
        if let Some((_, s)) = &d.setpoint {
            e.spheres.push(CubePrimitive {
                pose: pose_at(s, None),
                size: FoxgloveVector3 {
                    x: 0.05,
                    y: 0.05,
                    z: 0.05,
                },
                color: SETPOINT_COLOR,
            });
        }
        if let Some(v) = d.velocity.filter(|v| v.norm() > 1e-3) {
            // 1 m of arrow per m/s.
            let length = v.norm();
            e.arrows.push(ArrowPrimitive {
                pose: FoxglovePose {
                    position: vector(p),
                    orientation: x_to(&v),
                },
                shaft_length: on_grid(0.8 * length),
                shaft_diameter: 0.015,
                head_length: on_grid(0.2 * length),
                head_diameter: 0.04,
                color: ARROW_COLOR,
            });
        }
        entities.push(body);
        entities.push(e);
        if trails_due && d.trail.len() >= 2 {
            let mut trail = SceneEntity::new(stamp, WORLD_FRAME, &format!("trail/{name}"), 0.0);
            trail.lines.push(LinePrimitive {
                line_type: LINE_STRIP,
                pose: pose_at(&Vec3::zeros(), None),
                thickness: 0.01,
                scale_invariant: false,
                points: d.trail.iter().map(|(_, p)| point(p)).collect(),
                color: TRAIL_COLOR,
                colors: Vec::new(),
                indices: Vec::new(),
            });
            entities.push(trail);
        }
        for &j in d.neighbours.iter().skip(1) {
            let other = self.drones.get(j).and_then(|o| o.pose.as_ref());
            // Each link once: drawn by the lower index, or by the one whose neighbour
            // does not list it back.
            let listed_back = self
                .drones
                .get(j)
                .is_some_and(|o| o.neighbours.iter().skip(1).any(|&n| n == i));
            if let Some((q, _)) = other {
                if i < j || !listed_back {
                    links.push(point(p));
                    links.push(point(q));
                }
            }
        }
    }

    fn geofence_entity(&self, stamp: FoxgloveTime) -> SceneEntity {
        let (lo, hi) = self.geofence;
        let corner = |m: usize| {
            Vec3::new(
                if m & 1 == 0 { lo[0] } else { hi[0] },
                if m & 2 == 0 { lo[1] } else { hi[1] },
                if m & 4 == 0 { lo[2] } else { hi[2] },
            )
        };
        let mut points = Vec::new();
        for a in 0..8usize {
            for bit in [1usize, 2, 4] {
                if a & bit == 0 {
                    points.push(point(&corner(a)));
                    points.push(point(&corner(a | bit)));
                }
            }
        }
        let mut e = SceneEntity::new(stamp, WORLD_FRAME, "geofence", 0.0);
        e.lines.push(LinePrimitive {
            line_type: LINE_LIST,
            pose: pose_at(&Vec3::zeros(), None),
            thickness: 0.02,
            scale_invariant: false,
            points,
            color: FENCE_COLOR,
            colors: Vec::new(),
            indices: Vec::new(),
        });
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arrow_rotation_takes_x_to_the_velocity() {
        for v in [
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
            Vec3::new(0.0, 0.0, -1.0),
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(0.3, -0.4, 0.5),
        ] {
            let q = x_to(&v);
            let uq = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                q.w, q.x, q.y, q.z,
            ));
            let x = uq * Vec3::x();
            assert!((x - v.normalize()).norm() < 1e-3, "{v:?} → {x:?}");
        }
    }

    #[test]
    fn geofence_box_has_twelve_edges() {
        let config = FlockdConfig::default_config().unwrap();
        let view = SwarmView::new(&config);
        let e = view.geofence_entity(FoxgloveTime { sec: 0, nsec: 0 });
        assert_eq!(e.lines[0].points.len(), 24);
    }
}
