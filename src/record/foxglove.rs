//! Foxglove's well-known message types that flockd writes (`foxglove.FrameTransforms`,
//! `foxglove.PoseInFrame`, `foxglove.SceneUpdate`, `foxglove.Log`), JSON-encoded with their
//! JSON schemas.
//!
//! Contract: field names, nesting and enum values are those of Foxglove's published schemas
//! (every field present, as those schemas require), so Foxglove's 3D, Plot and Log panels
//! read the messages. The schemas written to the file ([`RecordSchema::json_schema`]) list
//! the same fields; a test validates recorded messages against Foxglove's own schemas.

use serde::Serialize;
use serde_json::{json, Value};

use super::messages::{FoxglovePose, FoxgloveQuaternion, FoxgloveTime, FoxgloveVector3};
use super::schema::RecordSchema;

/// A primitive kind flockd never draws: always an empty list.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Unused {}

/// `foxglove.Color`, components 0–1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

impl Color {
    pub const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Self {
        Self { r, g, b, a }
    }
}

/// Foxglove's `duration` (a negative or non-finite length of time is zero).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct FoxgloveDuration {
    pub sec: i32,
    pub nsec: u32,
}

impl FoxgloveDuration {
    pub fn from_seconds(s: f64) -> Self {
        let s = if s.is_finite() { s.max(0.0) } else { 0.0 };
        let sec = s.floor().min(i32::MAX as f64);
        Self {
            sec: sec as i32,
            nsec: (((s - sec) * 1e9) as u32).min(999_999_999),
        }
    }
}

/// `foxglove.Point3`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Point3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `foxglove.FrameTransform`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransform {
    pub timestamp: FoxgloveTime,
    pub parent_frame_id: String,
    pub child_frame_id: String,
    pub translation: FoxgloveVector3,
    pub rotation: FoxgloveQuaternion,
}

/// `foxglove.FrameTransforms`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransforms {
    pub transforms: Vec<FrameTransform>,
}

/// `foxglove.PoseInFrame`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoseInFrame {
    pub timestamp: FoxgloveTime,
    pub frame_id: String,
    pub pose: FoxglovePose,
}

/// `foxglove.KeyValuePair`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

/// `foxglove.ArrowPrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArrowPrimitive {
    pub pose: FoxglovePose,
    pub shaft_length: f64,
    pub shaft_diameter: f64,
    pub head_length: f64,
    pub head_diameter: f64,
    pub color: Color,
}

/// `foxglove.CubePrimitive` (also the shape of `foxglove.SpherePrimitive`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CubePrimitive {
    pub pose: FoxglovePose,
    pub size: FoxgloveVector3,
    pub color: Color,
}

/// `foxglove.LineType`: `LINE_STRIP` draws one line through every point in order.
pub const LINE_STRIP: u8 = 0;
/// `foxglove.LineType`: `LINE_LIST` draws segments 0–1, 2–3, …
pub const LINE_LIST: u8 = 2;

/// `foxglove.LinePrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinePrimitive {
    #[serde(rename = "type")]
    pub line_type: u8,
    pub pose: FoxglovePose,
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Point3>,
    pub color: Color,
    pub colors: Vec<Color>,
    pub indices: Vec<u32>,
}

/// `foxglove.TextPrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TextPrimitive {
    pub pose: FoxglovePose,
    pub billboard: bool,
    pub font_size: f64,
    pub scale_invariant: bool,
    pub color: Color,
    pub text: String,
}

/// `foxglove.SceneEntity`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntity {
    pub timestamp: FoxgloveTime,
    pub frame_id: String,
    pub id: String,
    pub lifetime: FoxgloveDuration,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    pub arrows: Vec<ArrowPrimitive>,
    pub cubes: Vec<CubePrimitive>,
    pub spheres: Vec<CubePrimitive>,
    pub cylinders: Vec<Unused>,
    pub lines: Vec<LinePrimitive>,
    pub triangles: Vec<Unused>,
    pub texts: Vec<TextPrimitive>,
    pub models: Vec<Unused>,
}

impl SceneEntity {
    /// An empty entity `id` in `frame_id`, shown for `lifetime_s` (0: until replaced).
    pub fn new(timestamp: FoxgloveTime, frame_id: &str, id: &str, lifetime_s: f64) -> Self {
        Self {
            timestamp,
            frame_id: frame_id.to_string(),
            id: id.to_string(),
            lifetime: FoxgloveDuration::from_seconds(lifetime_s),
            frame_locked: false,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: Vec::new(),
        }
    }
}

/// `foxglove.SceneEntityDeletion` (`type` 0 = the entity `id`, 1 = all).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntityDeletion {
    pub timestamp: FoxgloveTime,
    #[serde(rename = "type")]
    pub deletion_type: u8,
    pub id: String,
}

/// `foxglove.SceneUpdate`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneUpdate {
    pub deletions: Vec<SceneEntityDeletion>,
    pub entities: Vec<SceneEntity>,
}

/// `foxglove.LogLevel`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogLevel {
    Debug = 1,
    Info = 2,
    Warning = 3,
    Error = 4,
    Fatal = 5,
}

impl Serialize for LogLevel {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(*self as u8)
    }
}

/// `foxglove.Log`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Log {
    pub timestamp: FoxgloveTime,
    pub level: LogLevel,
    pub message: String,
    /// The part of flockd that logs (`station`, `operator`, a drone name, …).
    pub name: String,
    pub file: String,
    pub line: u32,
}

fn time_schema() -> Value {
    json!({"type": "object", "title": "time", "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}})
}

fn vector3_schema() -> Value {
    json!({"type": "object", "title": "foxglove.Vector3", "properties": {
        "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}},
        "required": ["x", "y", "z"]})
}

fn point3_schema() -> Value {
    json!({"type": "object", "title": "foxglove.Point3", "properties": {
        "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}},
        "required": ["x", "y", "z"]})
}

fn quaternion_schema() -> Value {
    json!({"type": "object", "title": "foxglove.Quaternion", "properties": {
        "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"},
        "w": {"type": "number"}}, "required": ["x", "y", "z", "w"]})
}

fn pose_schema() -> Value {
    json!({"type": "object", "title": "foxglove.Pose", "properties": {
        "position": vector3_schema(), "orientation": quaternion_schema()},
        "required": ["position", "orientation"]})
}

fn color_schema() -> Value {
    json!({"type": "object", "title": "foxglove.Color", "properties": {
        "r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"},
        "a": {"type": "number"}}, "required": ["r", "g", "b", "a"]})
}

fn object(title: &str, properties: Value) -> Value {
    let required: Vec<String> = properties
        .as_object()
        .map(|p| p.keys().cloned().collect())
        .unwrap_or_default();
    json!({"type": "object", "title": title, "properties": properties, "required": required})
}

fn array(items: Value) -> Value {
    json!({"type": "array", "items": items})
}

impl RecordSchema for FrameTransforms {
    const SCHEMA_NAME: &'static str = "foxglove.FrameTransforms";
    fn json_schema() -> Value {
        let transform = object(
            "foxglove.FrameTransform",
            json!({
                "timestamp": time_schema(),
                "parent_frame_id": {"type": "string"},
                "child_frame_id": {"type": "string"},
                "translation": vector3_schema(),
                "rotation": quaternion_schema()
            }),
        );
        object(Self::SCHEMA_NAME, json!({"transforms": array(transform)}))
    }
}

impl RecordSchema for PoseInFrame {
    const SCHEMA_NAME: &'static str = "foxglove.PoseInFrame";
    fn json_schema() -> Value {
        object(
            Self::SCHEMA_NAME,
            json!({"timestamp": time_schema(), "frame_id": {"type": "string"}, "pose": pose_schema()}),
        )
    }
}

impl RecordSchema for SceneUpdate {
    const SCHEMA_NAME: &'static str = "foxglove.SceneUpdate";
    fn json_schema() -> Value {
        let sized = |title: &str| {
            object(
                title,
                json!({"pose": pose_schema(), "size": vector3_schema(), "color": color_schema()}),
            )
        };
        let arrow = object(
            "foxglove.ArrowPrimitive",
            json!({
                "pose": pose_schema(), "shaft_length": {"type": "number"},
                "shaft_diameter": {"type": "number"}, "head_length": {"type": "number"},
                "head_diameter": {"type": "number"}, "color": color_schema()
            }),
        );
        let line = object(
            "foxglove.LinePrimitive",
            json!({
                "type": {"title": "foxglove.LineType", "enum": [0, 1, 2],
                         "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
                "pose": pose_schema(), "thickness": {"type": "number", "minimum": 0},
                "scale_invariant": {"type": "boolean"}, "points": array(point3_schema()),
                "color": color_schema(), "colors": array(color_schema()),
                "indices": array(json!({"type": "integer", "minimum": 0}))
            }),
        );
        let text = object(
            "foxglove.TextPrimitive",
            json!({
                "pose": pose_schema(), "billboard": {"type": "boolean"},
                "font_size": {"type": "number"}, "scale_invariant": {"type": "boolean"},
                "color": color_schema(), "text": {"type": "string"}
            }),
        );
        let unused = |title: &str| json!({"type": "array", "maxItems": 0, "description": format!("{title} (flockd draws none)")});
        let entity = object(
            "foxglove.SceneEntity",
            json!({
                "timestamp": time_schema(),
                "frame_id": {"type": "string"},
                "id": {"type": "string"},
                "lifetime": {"type": "object", "title": "duration", "properties": {
                    "sec": {"type": "integer"},
                    "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}},
                "frame_locked": {"type": "boolean"},
                "metadata": array(object("foxglove.KeyValuePair",
                    json!({"key": {"type": "string"}, "value": {"type": "string"}}))),
                "arrows": array(arrow),
                "cubes": array(sized("foxglove.CubePrimitive")),
                "spheres": array(sized("foxglove.SpherePrimitive")),
                "cylinders": unused("foxglove.CylinderPrimitive"),
                "lines": array(line),
                "triangles": unused("foxglove.TriangleListPrimitive"),
                "texts": array(text),
                "models": unused("foxglove.ModelPrimitive")
            }),
        );
        let deletion = object(
            "foxglove.SceneEntityDeletion",
            json!({"timestamp": time_schema(),
                   "type": {"title": "foxglove.SceneEntityDeletionType", "enum": [0, 1],
                            "description": "0 MATCHING_ID, 1 ALL"},
                   "id": {"type": "string"}}),
        );
        object(
            Self::SCHEMA_NAME,
            json!({"deletions": array(deletion), "entities": array(entity)}),
        )
    }
}

impl RecordSchema for Log {
    const SCHEMA_NAME: &'static str = "foxglove.Log";
    fn json_schema() -> Value {
        object(
            Self::SCHEMA_NAME,
            json!({
                "timestamp": time_schema(),
                "level": {"title": "foxglove.LogLevel", "enum": [0, 1, 2, 3, 4, 5],
                          "description": "0 UNKNOWN, 1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL"},
                "message": {"type": "string"},
                "name": {"type": "string"},
                "file": {"type": "string"},
                "line": {"type": "integer", "minimum": 0}
            }),
        )
    }
}
