//! Foxglove's well-known message types that flockd writes (`foxglove.FrameTransforms`,
//! `foxglove.PoseInFrame`, `foxglove.SceneUpdate`, `foxglove.Log`), Protocol Buffers
//! encoded, each channel's schema a `FileDescriptorSet`.
//!
//! Contract: message names, field names, field numbers, types and enum values are those of
//! Foxglove's published protobuf schemas (package `foxglove`, proto3, times as
//! `google.protobuf.Timestamp` / `Duration`), so Foxglove's 3D, Plot and Log panels read
//! the messages. The descriptors are flockd's own definitions of those facts
//! ([`file_set`]); a test compares them with Foxglove's published descriptors and decodes
//! every recorded message with a third-party protobuf reader. Fields at their proto3
//! default (0, empty) are left out, as protobuf encoders do.

use super::messages::{FoxglovePose, FoxgloveQuaternion, FoxgloveTime, FoxgloveVector3};
use super::proto::{
    enumeration, message, packed, repeated, scalar, well_known_time, FieldType, FileSet, ProtoEnum,
    ProtoFile, ProtoMessage, ProtoReader, ProtoWriter,
};
use super::schema::{RecordMessage, PROTOBUF};

/// A primitive kind flockd never draws: always an empty list.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Unused {}

/// `foxglove.Color`, components 0–1.
#[derive(Debug, Clone, Copy, PartialEq)]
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
#[derive(Debug, Clone, Copy, Default, PartialEq)]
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
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `foxglove.FrameTransform`.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTransform {
    pub timestamp: FoxgloveTime,
    pub parent_frame_id: String,
    pub child_frame_id: String,
    pub translation: FoxgloveVector3,
    pub rotation: FoxgloveQuaternion,
}

/// `foxglove.FrameTransforms`.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTransforms {
    pub transforms: Vec<FrameTransform>,
}

/// `foxglove.PoseInFrame`.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseInFrame {
    pub timestamp: FoxgloveTime,
    pub frame_id: String,
    pub pose: FoxglovePose,
}

/// `foxglove.KeyValuePair`.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

/// `foxglove.ArrowPrimitive`.
#[derive(Debug, Clone, PartialEq)]
pub struct ArrowPrimitive {
    pub pose: FoxglovePose,
    pub shaft_length: f64,
    pub shaft_diameter: f64,
    pub head_length: f64,
    pub head_diameter: f64,
    pub color: Color,
}

/// `foxglove.CubePrimitive` (also the shape of `foxglove.SpherePrimitive`).
#[derive(Debug, Clone, PartialEq)]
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
#[derive(Debug, Clone, PartialEq)]
pub struct LinePrimitive {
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
#[derive(Debug, Clone, PartialEq)]
pub struct TextPrimitive {
    pub pose: FoxglovePose,
    pub billboard: bool,
    pub font_size: f64,
    pub scale_invariant: bool,
    pub color: Color,
    pub text: String,
}

/// `foxglove.SceneEntity`.
#[derive(Debug, Clone, PartialEq)]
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
#[derive(Debug, Clone, PartialEq)]
pub struct SceneEntityDeletion {
    pub timestamp: FoxgloveTime,
    pub deletion_type: u8,
    pub id: String,
}

/// `foxglove.SceneUpdate`.
#[derive(Debug, Clone, PartialEq)]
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

/// `foxglove.Log`.
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    pub timestamp: FoxgloveTime,
    pub level: LogLevel,
    pub message: String,
    /// The part of flockd that logs (`station`, `operator`, a drone name, …).
    pub name: String,
    pub file: String,
    pub line: u32,
}

// ---- encoding ----

fn put_time(w: &mut ProtoWriter, field: u32, t: &FoxgloveTime) {
    w.message(field, |m| {
        m.varint_nonzero(1, u64::from(t.sec));
        m.varint_nonzero(2, u64::from(t.nsec));
    });
}

fn put_duration(w: &mut ProtoWriter, field: u32, d: &FoxgloveDuration) {
    w.message(field, |m| {
        m.varint_nonzero(1, d.sec as u64);
        m.varint_nonzero(2, u64::from(d.nsec));
    });
}

fn put_xyz(w: &mut ProtoWriter, field: u32, x: f64, y: f64, z: f64) {
    w.message(field, |m| {
        m.double_nonzero(1, x);
        m.double_nonzero(2, y);
        m.double_nonzero(3, z);
    });
}

fn put_vector(w: &mut ProtoWriter, field: u32, v: &FoxgloveVector3) {
    put_xyz(w, field, v.x, v.y, v.z);
}

fn put_quaternion(w: &mut ProtoWriter, field: u32, q: &FoxgloveQuaternion) {
    w.message(field, |m| {
        m.double_nonzero(1, q.x);
        m.double_nonzero(2, q.y);
        m.double_nonzero(3, q.z);
        m.double_nonzero(4, q.w);
    });
}

fn put_pose(w: &mut ProtoWriter, field: u32, p: &FoxglovePose) {
    w.message(field, |m| {
        put_vector(m, 1, &p.position);
        put_quaternion(m, 2, &p.orientation);
    });
}

fn put_color(w: &mut ProtoWriter, field: u32, c: &Color) {
    w.message(field, |m| {
        m.double_nonzero(1, c.r);
        m.double_nonzero(2, c.g);
        m.double_nonzero(3, c.b);
        m.double_nonzero(4, c.a);
    });
}

fn put_entity(w: &mut ProtoWriter, e: &SceneEntity) {
    put_time(w, 1, &e.timestamp);
    w.string_nonempty(2, &e.frame_id);
    w.string_nonempty(3, &e.id);
    put_duration(w, 4, &e.lifetime);
    w.bool_nonzero(5, e.frame_locked);
    for kv in &e.metadata {
        w.message(6, |m| {
            m.string_nonempty(1, &kv.key);
            m.string_nonempty(2, &kv.value);
        });
    }
    for a in &e.arrows {
        w.message(7, |m| {
            put_pose(m, 1, &a.pose);
            m.double_nonzero(2, a.shaft_length);
            m.double_nonzero(3, a.shaft_diameter);
            m.double_nonzero(4, a.head_length);
            m.double_nonzero(5, a.head_diameter);
            put_color(m, 6, &a.color);
        });
    }
    for (field, list) in [(8, &e.cubes), (9, &e.spheres)] {
        for c in list {
            w.message(field, |m| {
                put_pose(m, 1, &c.pose);
                put_vector(m, 2, &c.size);
                put_color(m, 3, &c.color);
            });
        }
    }
    for l in &e.lines {
        w.message(11, |m| {
            m.varint_nonzero(1, u64::from(l.line_type));
            put_pose(m, 2, &l.pose);
            m.double_nonzero(3, l.thickness);
            m.bool_nonzero(4, l.scale_invariant);
            for p in &l.points {
                put_xyz(m, 5, p.x, p.y, p.z);
            }
            put_color(m, 6, &l.color);
            for c in &l.colors {
                put_color(m, 7, c);
            }
            m.packed_fixed32(8, &l.indices);
        });
    }
    for t in &e.texts {
        w.message(13, |m| {
            put_pose(m, 1, &t.pose);
            m.bool_nonzero(2, t.billboard);
            m.double_nonzero(3, t.font_size);
            m.bool_nonzero(4, t.scale_invariant);
            put_color(m, 5, &t.color);
            m.string_nonempty(6, &t.text);
        });
    }
}

// ---- schemas ----

const TIMESTAMP: &str = ".google.protobuf.Timestamp";
const DURATION: &str = ".google.protobuf.Duration";
const TIMESTAMP_FILE: &str = "google/protobuf/timestamp.proto";
const DURATION_FILE: &str = "google/protobuf/duration.proto";

fn msg(name: &'static str, fields: Vec<super::proto::ProtoField>) -> ProtoMessage {
    ProtoMessage {
        name,
        fields,
        enums: Vec::new(),
    }
}

fn doubles(names: &[&'static str]) -> Vec<super::proto::ProtoField> {
    names
        .iter()
        .zip(1..)
        .map(|(n, i)| scalar(n, i, FieldType::Double))
        .collect()
}

/// The `foxglove` message definitions, by name.
fn definition(name: &str) -> Option<ProtoMessage> {
    use FieldType::{Bool, Bytes, Double, Fixed32, String as Str};
    let pose = |n| message("pose", n, ".foxglove.Pose");
    let color = |n| message("color", n, ".foxglove.Color");
    Some(match name {
        "Vector3" => msg("Vector3", doubles(&["x", "y", "z"])),
        "Point3" => msg("Point3", doubles(&["x", "y", "z"])),
        "Quaternion" => msg("Quaternion", doubles(&["x", "y", "z", "w"])),
        "Color" => msg("Color", doubles(&["r", "g", "b", "a"])),
        "Pose" => msg(
            "Pose",
            vec![
                message("position", 1, ".foxglove.Vector3"),
                message("orientation", 2, ".foxglove.Quaternion"),
            ],
        ),
        "FrameTransform" => msg(
            "FrameTransform",
            vec![
                message("timestamp", 1, TIMESTAMP),
                scalar("parent_frame_id", 2, Str),
                scalar("child_frame_id", 3, Str),
                message("translation", 4, ".foxglove.Vector3"),
                message("rotation", 5, ".foxglove.Quaternion"),
            ],
        ),
        "FrameTransforms" => msg(
            "FrameTransforms",
            vec![repeated("transforms", 1, ".foxglove.FrameTransform")],
        ),
        "PoseInFrame" => msg(
            "PoseInFrame",
            vec![
                message("timestamp", 1, TIMESTAMP),
                scalar("frame_id", 2, Str),
                pose(3),
            ],
        ),
        "Log" => ProtoMessage {
            name: "Log",
            fields: vec![
                message("timestamp", 1, TIMESTAMP),
                enumeration("level", 2, ".foxglove.Log.Level"),
                scalar("message", 3, Str),
                scalar("name", 4, Str),
                scalar("file", 5, Str),
                scalar("line", 6, Fixed32),
            ],
            enums: vec![ProtoEnum {
                name: "Level",
                values: &[
                    ("UNKNOWN", 0),
                    ("DEBUG", 1),
                    ("INFO", 2),
                    ("WARNING", 3),
                    ("ERROR", 4),
                    ("FATAL", 5),
                ],
            }],
        },
        "KeyValuePair" => msg(
            "KeyValuePair",
            vec![scalar("key", 1, Str), scalar("value", 2, Str)],
        ),
        "ArrowPrimitive" => msg(
            "ArrowPrimitive",
            vec![
                pose(1),
                scalar("shaft_length", 2, Double),
                scalar("shaft_diameter", 3, Double),
                scalar("head_length", 4, Double),
                scalar("head_diameter", 5, Double),
                color(6),
            ],
        ),
        "CubePrimitive" | "SpherePrimitive" => msg(
            if name == "CubePrimitive" {
                "CubePrimitive"
            } else {
                "SpherePrimitive"
            },
            vec![pose(1), message("size", 2, ".foxglove.Vector3"), color(3)],
        ),
        "CylinderPrimitive" => msg(
            "CylinderPrimitive",
            vec![
                pose(1),
                message("size", 2, ".foxglove.Vector3"),
                scalar("bottom_scale", 3, Double),
                scalar("top_scale", 4, Double),
                color(5),
            ],
        ),
        "LinePrimitive" => ProtoMessage {
            name: "LinePrimitive",
            fields: vec![
                enumeration("type", 1, ".foxglove.LinePrimitive.Type"),
                pose(2),
                scalar("thickness", 3, Double),
                scalar("scale_invariant", 4, Bool),
                repeated("points", 5, ".foxglove.Point3"),
                color(6),
                repeated("colors", 7, ".foxglove.Color"),
                packed("indices", 8, Fixed32),
            ],
            enums: vec![ProtoEnum {
                name: "Type",
                values: &[("LINE_STRIP", 0), ("LINE_LOOP", 1), ("LINE_LIST", 2)],
            }],
        },
        "TriangleListPrimitive" => msg(
            "TriangleListPrimitive",
            vec![
                pose(1),
                repeated("points", 2, ".foxglove.Point3"),
                color(3),
                repeated("colors", 4, ".foxglove.Color"),
                packed("indices", 5, Fixed32),
            ],
        ),
        "TextPrimitive" => msg(
            "TextPrimitive",
            vec![
                pose(1),
                scalar("billboard", 2, Bool),
                scalar("font_size", 3, Double),
                scalar("scale_invariant", 4, Bool),
                color(5),
                scalar("text", 6, Str),
            ],
        ),
        "ModelPrimitive" => msg(
            "ModelPrimitive",
            vec![
                pose(1),
                message("scale", 2, ".foxglove.Vector3"),
                color(3),
                scalar("override_color", 4, Bool),
                scalar("url", 5, Str),
                scalar("media_type", 6, Str),
                scalar("data", 7, Bytes),
            ],
        ),
        "SceneEntity" => msg(
            "SceneEntity",
            vec![
                message("timestamp", 1, TIMESTAMP),
                scalar("frame_id", 2, Str),
                scalar("id", 3, Str),
                message("lifetime", 4, DURATION),
                scalar("frame_locked", 5, Bool),
                repeated("metadata", 6, ".foxglove.KeyValuePair"),
                repeated("arrows", 7, ".foxglove.ArrowPrimitive"),
                repeated("cubes", 8, ".foxglove.CubePrimitive"),
                repeated("spheres", 9, ".foxglove.SpherePrimitive"),
                repeated("cylinders", 10, ".foxglove.CylinderPrimitive"),
                repeated("lines", 11, ".foxglove.LinePrimitive"),
                repeated("triangles", 12, ".foxglove.TriangleListPrimitive"),
                repeated("texts", 13, ".foxglove.TextPrimitive"),
                repeated("models", 14, ".foxglove.ModelPrimitive"),
            ],
        ),
        "SceneEntityDeletion" => ProtoMessage {
            name: "SceneEntityDeletion",
            fields: vec![
                message("timestamp", 1, TIMESTAMP),
                enumeration("type", 2, ".foxglove.SceneEntityDeletion.Type"),
                scalar("id", 3, Str),
            ],
            enums: vec![ProtoEnum {
                name: "Type",
                values: &[("MATCHING_ID", 0), ("ALL", 1)],
            }],
        },
        "SceneUpdate" => msg(
            "SceneUpdate",
            vec![
                repeated("deletions", 1, ".foxglove.SceneEntityDeletion"),
                repeated("entities", 2, ".foxglove.SceneEntity"),
            ],
        ),
        _ => return None,
    })
}

/// The `foxglove.*` messages `root` refers to, itself included, each once.
fn closure(root: &str) -> Vec<ProtoMessage> {
    let mut todo = vec![root.to_string()];
    let mut done: Vec<ProtoMessage> = Vec::new();
    while let Some(name) = todo.pop() {
        if done.iter().any(|m| m.name == name) {
            continue;
        }
        let Some(m) = definition(&name) else {
            continue;
        };
        for f in &m.fields {
            if let Some(t) = f.type_name.and_then(|t| t.strip_prefix(".foxglove.")) {
                if !t.contains('.') {
                    todo.push(t.to_string());
                }
            }
        }
        done.push(m);
    }
    done
}

/// The `FileDescriptorSet` of `foxglove.<root>`: `google/protobuf/timestamp.proto` and
/// `duration.proto` when used, then `foxglove/<root>.proto` with every message it needs.
pub fn file_set(root: &'static str, file: &'static str) -> FileSet {
    let messages = closure(root);
    let uses = |t: &str| {
        messages
            .iter()
            .any(|m| m.fields.iter().any(|f| f.type_name == Some(t)))
    };
    let mut files = Vec::new();
    let mut dependencies = Vec::new();
    if uses(TIMESTAMP) {
        files.push(well_known_time(TIMESTAMP_FILE, "Timestamp"));
        dependencies.push(TIMESTAMP_FILE);
    }
    if uses(DURATION) {
        files.push(well_known_time(DURATION_FILE, "Duration"));
        dependencies.push(DURATION_FILE);
    }
    files.push(ProtoFile {
        name: file,
        package: "foxglove",
        syntax: "proto3",
        dependencies,
        messages,
    });
    FileSet { files }
}

macro_rules! foxglove_message {
    ($ty:ty, $name:literal, |$v:ident, $w:ident| $body:block) => {
        impl RecordMessage for $ty {
            const SCHEMA_NAME: &'static str = concat!("foxglove.", $name);
            const MESSAGE_ENCODING: &'static str = PROTOBUF;
            const SCHEMA_ENCODING: &'static str = PROTOBUF;
            fn schema_data() -> Vec<u8> {
                file_set($name, concat!("foxglove/", $name, ".proto")).encode()
            }
            fn encode(&self) -> Result<Vec<u8>, String> {
                let mut $w = ProtoWriter::new();
                let $v = self;
                $body
                Ok($w.into_bytes())
            }
        }
    };
}

foxglove_message!(FrameTransforms, "FrameTransforms", |v, w| {
    for t in &v.transforms {
        w.message(1, |m| {
            put_time(m, 1, &t.timestamp);
            m.string_nonempty(2, &t.parent_frame_id);
            m.string_nonempty(3, &t.child_frame_id);
            put_vector(m, 4, &t.translation);
            put_quaternion(m, 5, &t.rotation);
        });
    }
});

foxglove_message!(PoseInFrame, "PoseInFrame", |v, w| {
    put_time(&mut w, 1, &v.timestamp);
    w.string_nonempty(2, &v.frame_id);
    put_pose(&mut w, 3, &v.pose);
});

foxglove_message!(SceneUpdate, "SceneUpdate", |v, w| {
    for d in &v.deletions {
        w.message(1, |m| {
            put_time(m, 1, &d.timestamp);
            m.varint_nonzero(2, u64::from(d.deletion_type));
            m.string_nonempty(3, &d.id);
        });
    }
    for e in &v.entities {
        w.message(2, |m| put_entity(m, e));
    }
});

foxglove_message!(Log, "Log", |v, w| {
    put_time(&mut w, 1, &v.timestamp);
    w.varint_nonzero(2, v.level as u64);
    w.string_nonempty(3, &v.message);
    w.string_nonempty(4, &v.name);
    w.string_nonempty(5, &v.file);
    if v.line != 0 {
        w.fixed32(6, v.line);
    }
});

/// The fields of a `foxglove.Log` readers use (`flockd report`).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LogFields {
    /// `foxglove.Log.Level` value.
    pub level: u8,
    pub name: String,
    pub message: String,
}

impl LogFields {
    /// Decode a protobuf `foxglove.Log`.
    pub fn decode(data: &[u8]) -> Result<Self, String> {
        let mut log = Self::default();
        for field in ProtoReader::new(data) {
            let (number, value) = field?;
            let text = || {
                value
                    .as_str()
                    .map(str::to_string)
                    .ok_or_else(|| format!("field {number} is not a string"))
            };
            match number {
                2 => log.level = value.as_u64().map_or(0, |l| l.min(255) as u8),
                3 => log.message = text()?,
                4 => log.name = text()?,
                _ => {}
            }
        }
        Ok(log)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_update_names_every_type_it_refers_to_once() {
        let set = file_set("SceneUpdate", "foxglove/SceneUpdate.proto");
        let names: Vec<&str> = set.files[2].messages.iter().map(|m| m.name).collect();
        for m in &set.files[2].messages {
            for (f, t) in m.fields.iter().filter_map(|f| Some((f.name, f.type_name?))) {
                let known = t == TIMESTAMP
                    || t == DURATION
                    || names.iter().any(|n| t == format!(".foxglove.{n}"))
                    || m.enums
                        .iter()
                        .any(|e| t == format!(".foxglove.{}.{}", m.name, e.name));
                assert!(known, "{}.{f} refers to unknown {t}", m.name);
            }
        }
        let mut sorted = names.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), names.len());
        assert_eq!(set.files[0].name, TIMESTAMP_FILE);
        assert_eq!(set.files[1].name, DURATION_FILE);
    }

    #[test]
    fn log_decodes_what_it_encoded() {
        let log = Log {
            timestamp: FoxgloveTime { sec: 3, nsec: 4 },
            level: LogLevel::Warning,
            message: "cf1: holding".into(),
            name: "cf1".into(),
            file: String::new(),
            line: 0,
        };
        let fields = LogFields::decode(&log.encode().unwrap()).unwrap();
        assert_eq!(fields.level, 3);
        assert_eq!(fields.name, "cf1");
        assert_eq!(fields.message, "cf1: holding");
    }
}
