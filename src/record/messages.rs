//! Message types flockd writes to recordings, with their JSON schemas.

use serde::{Deserialize, Serialize};
use serde_json::json;

use super::schema::RecordSchema;
use std::time::Duration;

use crate::model::{MocapFrame, Quat, Vec3};
use crate::station::io::{OperatorCommand, StationEvent, StationInputs};
use crate::station::StationOptions;
use crate::transport::TransportStats;

/// `/flockd/run`: written first, once.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// Wall-clock start of the run, ns since the Unix epoch (`log_time` = this + `now`).
    pub start_unix_ns: u64,
    pub flockd_version: String,
    /// `sim`, `fly`, `replay`, … (the driver that wrote the file).
    pub driver: String,
    /// Where the config came from (file name).
    pub config_source: String,
    /// The config used, as TOML (loads with `FlockdConfig::from_toml_str`).
    pub config_toml: String,
    /// [`super::FORMAT_VERSION`] of the writer; 1 when absent (older files).
    #[serde(default = "format_v1")]
    pub recording_format: u32,
}

fn format_v1() -> u32 {
    1
}

impl RecordSchema for RunInfo {
    const SCHEMA_NAME: &'static str = "flockd.RunInfo";
    fn json_schema() -> serde_json::Value {
        json!({
            "type": "object",
            "title": "flockd.RunInfo",
            "properties": {
                "start_unix_ns": {"type": "integer", "minimum": 0},
                "flockd_version": {"type": "string"},
                "driver": {"type": "string"},
                "config_source": {"type": "string"},
                "config_toml": {"type": "string"},
                "recording_format": {"type": "integer", "minimum": 1}
            },
            "required": ["start_unix_ns", "flockd_version", "driver", "config_source", "config_toml"]
        })
    }
}

/// Direction of a recorded packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PacketDirection {
    /// Host → drone.
    Up,
    /// Drone → host (carried in an ack).
    Down,
}

/// `/radio/<name>/packets` of format 1: one packet sent or received (later formats batch
/// them, [`super::PacketBatch`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PacketRecord {
    pub radio: String,
    pub direction: PacketDirection,
    /// `broadcast` or the 5-byte address as 10 hex digits.
    pub address: String,
    /// Radio bytes (header + payload), lowercase hex.
    pub bytes_hex: String,
    /// Decoded packet kind (`firmware_protocol::wire`), or `unknown: <why>`.
    pub kind: String,
    /// For uplink packets: `acked`, `no_ack`, `broadcast`, `over_budget`, `error: …`.
    pub outcome: String,
    /// Retries used, when acked.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub retries: Option<u8>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rssi_dbm: Option<i16>,
}

impl RecordSchema for PacketRecord {
    const SCHEMA_NAME: &'static str = "flockd.PacketRecord";
    fn json_schema() -> serde_json::Value {
        json!({
            "type": "object",
            "title": "flockd.PacketRecord",
            "properties": {
                "radio": {"type": "string"},
                "direction": {"type": "string", "enum": ["up", "down"]},
                "address": {"type": "string"},
                "bytes_hex": {"type": "string"},
                "kind": {"type": "string"},
                "outcome": {"type": "string"},
                "retries": {"type": "integer"},
                "rssi_dbm": {"type": "integer"}
            },
            "required": ["radio", "direction", "address", "bytes_hex", "kind", "outcome"]
        })
    }
}

/// Foxglove's `foxglove.Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FoxgloveTime {
    pub sec: u32,
    pub nsec: u32,
}

impl FoxgloveTime {
    pub fn from_unix_ns(ns: u64) -> Self {
        Self {
            sec: u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX),
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// Foxglove's `foxglove.Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FoxgloveVector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// Foxglove's `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FoxgloveQuaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

/// Foxglove's `foxglove.Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FoxglovePose {
    pub position: FoxgloveVector3,
    pub orientation: FoxgloveQuaternion,
}

impl FoxglovePose {
    pub fn new(position: &Vec3, orientation: Option<&Quat>) -> Self {
        let q = orientation
            .map(|q| q.coords)
            .unwrap_or_else(|| Quat::identity().coords);
        Self {
            position: FoxgloveVector3 {
                x: position.x,
                y: position.y,
                z: position.z,
            },
            orientation: FoxgloveQuaternion {
                x: q[0],
                y: q[1],
                z: q[2],
                w: q[3],
            },
        }
    }
}

/// Foxglove's `foxglove.PosesInFrame` (JSON field names as in Foxglove's schemas).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PosesInFrame {
    pub timestamp: FoxgloveTime,
    pub frame_id: String,
    pub poses: Vec<FoxglovePose>,
}

impl PosesInFrame {
    /// The tracked bodies of a mocap frame in frame `world`, stamped `unix_ns`.
    pub fn from_mocap_frame(frame: &MocapFrame, unix_ns: u64) -> Self {
        Self {
            timestamp: FoxgloveTime::from_unix_ns(unix_ns),
            frame_id: "world".into(),
            poses: frame
                .bodies
                .iter()
                .filter(|b| b.tracked && b.position.iter().all(|c| c.is_finite()))
                .map(|b| FoxglovePose::new(&b.position, b.orientation.as_ref()))
                .collect(),
        }
    }
}

impl RecordSchema for PosesInFrame {
    const SCHEMA_NAME: &'static str = "foxglove.PosesInFrame";
    fn json_schema() -> serde_json::Value {
        let vector3 = json!({
            "type": "object", "title": "foxglove.Vector3",
            "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}
        });
        let quaternion = json!({
            "type": "object", "title": "foxglove.Quaternion",
            "properties": {"x": {"type": "number"}, "y": {"type": "number"},
                           "z": {"type": "number"}, "w": {"type": "number"}}
        });
        json!({
            "title": "foxglove.PosesInFrame",
            "description": "An array of timestamped poses for an object or reference frame in 3D space",
            "type": "object",
            "properties": {
                "timestamp": {
                    "type": "object", "title": "time",
                    "properties": {
                        "sec": {"type": "integer", "minimum": 0},
                        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}
                    }
                },
                "frame_id": {"type": "string"},
                "poses": {
                    "type": "array",
                    "items": {
                        "type": "object", "title": "foxglove.Pose",
                        "properties": {"position": vector3, "orientation": quaternion}
                    }
                }
            }
        })
    }
}

/// `/station/driver`: how the driver stepped the core, written once before the first step;
/// `flockd replay` steps a fresh core the same way.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DriverMessage {
    /// `sim` or `fly`.
    pub driver: String,
    /// The fixed step grid, s, when the driver steps on one (`sim`: 0.001); inputs are then
    /// recorded only for steps that had any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step_s: Option<f64>,
    /// Every step's inputs are recorded (`fly`: steps happen when inputs arrive).
    #[serde(default)]
    pub every_step: bool,
    /// [`StationOptions::auto_takeoff`] of the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub auto_takeoff: Option<bool>,
    /// [`StationOptions::record_setpoints`] of the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub record_setpoints: Option<bool>,
    /// [`StationOptions::plan_in_step`] of the run. Recordings without it were written by
    /// builds whose core always planned inside its step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan_in_step: Option<bool>,
}

impl DriverMessage {
    /// The message for a driver that runs the core with `options`.
    pub fn new(driver: &str, step: Option<Duration>, options: &StationOptions) -> Self {
        Self {
            driver: driver.to_string(),
            step_s: step.map(|s| s.as_secs_f64()),
            every_step: step.is_none(),
            auto_takeoff: Some(options.auto_takeoff),
            record_setpoints: Some(options.record_setpoints),
            plan_in_step: Some(options.plan_in_step),
        }
    }

    /// The station options the run used (defaults for what older recordings lack).
    pub fn station_options(&self) -> StationOptions {
        let defaults = StationOptions::default();
        StationOptions {
            auto_takeoff: self.auto_takeoff.unwrap_or(defaults.auto_takeoff),
            record_setpoints: self.record_setpoints.unwrap_or(defaults.record_setpoints),
            plan_in_step: self.plan_in_step.unwrap_or(true),
        }
    }
}

impl RecordSchema for DriverMessage {
    const SCHEMA_NAME: &'static str = "flockd.DriverMessage";
    fn json_schema() -> serde_json::Value {
        json!({
            "type": "object",
            "title": "flockd.DriverMessage",
            "properties": {
                "driver": {"type": "string"},
                "step_s": {"type": "number"},
                "every_step": {"type": "boolean"},
                "auto_takeoff": {"type": "boolean"},
                "record_setpoints": {"type": "boolean"},
                "plan_in_step": {"type": "boolean"}
            },
            "required": ["driver"]
        })
    }
}

/// `/station/inputs`: what the core was given in one step.
///
/// Format 2 stores each mocap frame once, on `/mocap/frames`: `inputs.mocap` is then empty
/// and `mocap_frames` counts the `/mocap/frames` messages written for this step, just
/// before this message ([`InputsMessage::without_frames`]). Format 1 kept the frames inside.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputsMessage {
    /// Station time of the step, s.
    pub t: f64,
    pub inputs: StationInputs,
    /// Frames of this step recorded on `/mocap/frames` (format 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mocap_frames: Option<u32>,
    /// The plan requests answered in this step (`inputs.plans` is then empty: replay
    /// computes the answers again, see `station::planner`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub plan_answers: Vec<u64>,
}

impl InputsMessage {
    /// The format-2 message of a step at `t` whose frames go to `/mocap/frames`.
    pub fn without_frames(t: f64, inputs: &StationInputs) -> Self {
        Self {
            t,
            inputs: StationInputs {
                mocap: Vec::new(),
                outcomes: inputs.outcomes.clone(),
                commands: inputs.commands.clone(),
                plans: Vec::new(),
                swarm: inputs.swarm.clone(),
            },
            mocap_frames: Some(u32::try_from(inputs.mocap.len()).unwrap_or(u32::MAX)),
            plan_answers: inputs.plans.iter().map(|p| p.request).collect(),
        }
    }
}

impl RecordSchema for InputsMessage {
    const SCHEMA_NAME: &'static str = "flockd.StationInputs";
    fn json_schema() -> serde_json::Value {
        json!({
            "type": "object",
            "title": "flockd.StationInputs",
            "properties": {
                "t": {"type": "number"},
                "inputs": {
                    "type": "object",
                    "properties": {
                        "mocap": {"type": "array", "items": {"type": "object"}},
                        "outcomes": {"type": "array", "items": {"type": "object"}},
                        "commands": {"type": "array", "items": {"type": "string"}},
                        "swarm": {"type": "array", "items": {"type": "object"},
                            "description": "swarm messages received from the other stations (absent when none)"}
                    },
                    "required": ["mocap", "outcomes", "commands"]
                },
                "mocap_frames": {"type": "integer", "minimum": 0,
                    "description": "frames of this step on /mocap/frames, just before this message"},
                "plan_answers": {"type": "array", "items": {"type": "integer", "minimum": 0},
                    "description": "plan requests answered in this step (replay computes the plans)"}
            },
            "required": ["t", "inputs"]
        })
    }
}

impl RecordSchema for StationEvent {
    const SCHEMA_NAME: &'static str = "flockd.StationEvent";
    fn json_schema() -> serde_json::Value {
        json!({
            "type": "object",
            "title": "flockd.StationEvent",
            "description": "One event of the station core; `event` names the variant, the other fields depend on it.",
            "properties": {
                "event": {"type": "string", "enum": [
                    "swarm_phase", "drone_phase", "failsafe", "mocap_rejected", "tracker", "plan",
                    "setpoints", "answer", "link_stats", "operator", "encode_error", "status",
                    "swarm_command", "swarm_barrier"
                ]},
                "t": {"type": "number"}
            },
            "required": ["event"]
        })
    }
}

/// `/operator/commands`: one operator command (control socket, Ctrl-C, a scripted test).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OperatorMessage {
    pub t: f64,
    pub command: OperatorCommand,
}

impl RecordSchema for OperatorMessage {
    const SCHEMA_NAME: &'static str = "flockd.OperatorCommand";
    fn json_schema() -> serde_json::Value {
        json!({
            "type": "object",
            "title": "flockd.OperatorCommand",
            "properties": {
                "t": {"type": "number"},
                "command": {"type": "string", "enum": ["takeoff", "land", "emergency_stop", "status"]}
            },
            "required": ["t", "command"]
        })
    }
}

/// `/radio/<name>/stats`: one radio's transport counters since it was opened.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RadioStatsMessage {
    pub radio: String,
    pub stats: TransportStats,
}

impl RecordSchema for RadioStatsMessage {
    const SCHEMA_NAME: &'static str = "flockd.RadioStats";
    fn json_schema() -> serde_json::Value {
        let count = json!({"type": "integer", "minimum": 0});
        json!({
            "type": "object",
            "title": "flockd.RadioStats",
            "properties": {
                "radio": {"type": "string"},
                "stats": {
                    "type": "object",
                    "properties": {
                        "unicast_sent": count, "unicast_acked": count, "broadcast_sent": count,
                        "over_budget": count, "retries": count, "downlink_received": count
                    }
                }
            },
            "required": ["radio", "stats"]
        })
    }
}

/// Lowercase hex, two digits per byte.
pub(super) fn hex(bytes: &[u8]) -> String {
    use std::fmt::Write;
    bytes
        .iter()
        .fold(String::with_capacity(2 * bytes.len()), |mut s, b| {
            let _ = write!(s, "{b:02x}");
            s
        })
}

/// The bytes of lowercase or uppercase hex digits (pairs that are not hex are skipped).
pub(super) fn hex_decode(s: &str) -> Vec<u8> {
    s.as_bytes()
        .chunks(2)
        .filter_map(|c| std::str::from_utf8(c).ok())
        .filter_map(|c| u8::from_str_radix(c, 16).ok())
        .collect()
}

const BASE64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Standard base64 with padding.
pub(super) fn base64_encode(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for (i, shift) in [18u32, 12, 6, 0].into_iter().enumerate() {
            if i <= c.len() {
                s.push(BASE64[((n >> shift) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

pub(super) fn base64_decode(s: &str) -> Option<Vec<u8>> {
    let digits: Vec<u32> = s
        .bytes()
        .filter(|&b| b != b'=')
        .map(|b| BASE64.iter().position(|&x| x == b).map(|p| p as u32))
        .collect::<Option<_>>()?;
    let mut out = Vec::with_capacity(digits.len() * 3 / 4);
    for c in digits.chunks(4) {
        if c.len() == 1 {
            return None;
        }
        let n = c
            .iter()
            .enumerate()
            .fold(0u32, |n, (i, d)| n | (d << (18 - 6 * i as u32)));
        out.push((n >> 16) as u8);
        if c.len() > 2 {
            out.push((n >> 8) as u8);
        }
        if c.len() > 3 {
            out.push(n as u8);
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trips_every_length() {
        for n in 0..40usize {
            let bytes: Vec<u8> = (0..n).map(|i| (i * 37 + 11) as u8).collect();
            let s = base64_encode(&bytes);
            assert_eq!(s.len() % 4, 0);
            assert_eq!(base64_decode(&s), Some(bytes));
        }
        assert_eq!(base64_encode(b"Man"), "TWFu");
        assert_eq!(base64_encode(b"Ma"), "TWE=");
        assert_eq!(base64_decode("T"), None);
        assert_eq!(base64_decode("T$=="), None);
    }
}
