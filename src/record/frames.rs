//! Mocap frames as recorded on `/mocap/frames` (formats 3 and 4): `flockd.MocapFrame` in
//! protobuf, exact.
//!
//! Contract: [`MocapFrame`]'s [`RecordMessage::encode`] and [`decode_frame`] round-trip
//! every frame bit for bit (positions and orientations, NaN included; the receive time in
//! whole nanoseconds, saturating at `u64::MAX` ns, about 584 years). Mocap systems deliver
//! float32 (NatNet, QTM): a body's position (or orientation) whose every component is a
//! float32 exactly is written as `float`s (format 4: half the bytes, and they compress),
//! any other as `double`s; the choice is made per body and per vector, so a source of
//! doubles (VRPN, a converted rotation) stays exact. [`decode_frame`] reads both, and the
//! JSON frames of formats 1 and 2. The schema ([`frame_file_set`]) is proto2 (presence for
//! the optional fields):
//!
//! ```text
//! message MocapFrame {
//!   optional uint64 frame_number = 1;      // always written
//!   optional double source_time_s = 2;     // absent: the system sends none
//!   optional uint64 received_at_ns = 3;    // since the run start
//!   repeated MocapBody bodies = 4;
//! }
//! message MocapBody {
//!   optional string name = 1;
//!   optional int32 id = 2;                 // absent: the system has none
//!   repeated double position = 3 [packed = true];     // x, y, z (not all float32)
//!   repeated double orientation = 4 [packed = true];  // x, y, z, w (not all float32)
//!   optional bool tracked = 5;
//!   repeated float position_f32 = 6 [packed = true];    // x, y, z, each a float32
//!   repeated float orientation_f32 = 7 [packed = true]; // x, y, z, w, each a float32
//! }                                        // no orientation field: none
//! ```

use std::time::Duration;

use super::proto::{
    doubles, floats, packed, repeated, scalar, FieldType, FileSet, ProtoFile, ProtoMessage,
    ProtoReader, ProtoWriter,
};
use super::schema::{RecordMessage, JSON, PROTOBUF};
use crate::model::{BodySample, MocapFrame, Quat, Vec3};

/// The schema name of recorded mocap frames.
pub const SCHEMA_NAME: &str = "flockd.MocapFrame";

/// The `FileDescriptorSet` of `flockd.MocapFrame` (see the module docs).
pub fn frame_file_set() -> FileSet {
    use FieldType::{Bool, Double, Float, Int32, String as Str, Uint64};
    let frame = vec![
        scalar("frame_number", 1, Uint64),
        scalar("source_time_s", 2, Double),
        scalar("received_at_ns", 3, Uint64),
        repeated("bodies", 4, ".flockd.MocapBody"),
    ];
    let body = vec![
        scalar("name", 1, Str),
        scalar("id", 2, Int32),
        packed("position", 3, Double),
        packed("orientation", 4, Double),
        scalar("tracked", 5, Bool),
        packed("position_f32", 6, Float),
        packed("orientation_f32", 7, Float),
    ];
    FileSet {
        files: vec![ProtoFile {
            name: "flockd/MocapFrame.proto",
            package: "flockd",
            syntax: "proto2",
            dependencies: Vec::new(),
            messages: vec![
                ProtoMessage {
                    name: "MocapFrame",
                    fields: frame,
                    enums: Vec::new(),
                },
                ProtoMessage {
                    name: "MocapBody",
                    fields: body,
                    enums: Vec::new(),
                },
            ],
        }],
    }
}

impl RecordMessage for MocapFrame {
    const SCHEMA_NAME: &'static str = SCHEMA_NAME;
    const MESSAGE_ENCODING: &'static str = PROTOBUF;
    const SCHEMA_ENCODING: &'static str = PROTOBUF;
    fn schema_data() -> Vec<u8> {
        frame_file_set().encode()
    }
    fn encode(&self) -> Result<Vec<u8>, String> {
        let mut w = ProtoWriter::new();
        w.varint(1, self.frame_number);
        if let Some(t) = self.source_time_s {
            w.double(2, t);
        }
        w.varint(
            3,
            u64::try_from(self.received_at.as_nanos()).unwrap_or(u64::MAX),
        );
        for b in &self.bodies {
            w.message(4, |m| {
                m.string(1, &b.name);
                if let Some(id) = b.id {
                    m.int(2, i64::from(id));
                }
                exact_vector(m, 3, 6, b.position.as_slice());
                if let Some(q) = &b.orientation {
                    exact_vector(m, 4, 7, q.coords.as_slice());
                }
                m.varint(5, u64::from(b.tracked));
            });
        }
        Ok(w.into_bytes())
    }
}

/// `values` as packed `float`s in `float_field` when each is a float32 exactly (bit for
/// bit back), else as packed `double`s in `double_field`.
fn exact_vector(w: &mut ProtoWriter, double_field: u32, float_field: u32, values: &[f64]) {
    let exact = values
        .iter()
        .all(|&v| f64::from(v as f32).to_bits() == v.to_bits());
    if exact {
        w.packed_floats(float_field, values.iter().map(|&v| v as f32));
    } else {
        w.packed_doubles(double_field, values);
    }
}

fn decode_body(data: &[u8]) -> Result<BodySample, String> {
    let mut name = String::new();
    let mut id = None;
    let mut position = Vec::with_capacity(3);
    let mut orientation = Vec::with_capacity(4);
    let mut tracked = false;
    for field in ProtoReader::new(data) {
        let (number, value) = field?;
        match number {
            1 => {
                name = value
                    .as_str()
                    .ok_or("body name is not a UTF-8 string")?
                    .to_string()
            }
            2 => {
                let v = value.as_u64().ok_or("body id is not a varint")?;
                id = Some(i32::try_from(v as i64).map_err(|_| format!("body id {v}"))?);
            }
            3 => doubles(&value, &mut position)?,
            4 => doubles(&value, &mut orientation)?,
            5 => tracked = value.as_u64().ok_or("tracked is not a varint")? != 0,
            6 => floats(&value, &mut position)?,
            7 => floats(&value, &mut orientation)?,
            _ => {}
        }
    }
    let position = match position[..] {
        [x, y, z] => Vec3::new(x, y, z),
        _ => {
            return Err(format!(
                "body `{name}`: {} position components",
                position.len()
            ))
        }
    };
    let orientation = match orientation[..] {
        [] => None,
        [x, y, z, w] => Some(Quat::new_unchecked(nalgebra::Quaternion::new(w, x, y, z))),
        _ => {
            return Err(format!(
                "body `{name}`: {} orientation components",
                orientation.len()
            ))
        }
    };
    Ok(BodySample {
        name,
        id,
        position,
        orientation,
        tracked,
    })
}

/// A recorded frame: `protobuf` (formats 3 and 4) or `json` (formats 1 and 2), as `encoding`
/// says.
pub fn decode_frame(encoding: &str, data: &[u8]) -> Result<MocapFrame, String> {
    match encoding {
        JSON => serde_json::from_slice(data).map_err(|e| e.to_string()),
        PROTOBUF => {
            let mut frame = MocapFrame {
                frame_number: 0,
                source_time_s: None,
                received_at: Duration::ZERO,
                bodies: Vec::new(),
            };
            for field in ProtoReader::new(data) {
                let (number, value) = field?;
                match number {
                    1 => frame.frame_number = value.as_u64().ok_or("frame_number")?,
                    2 => frame.source_time_s = Some(value.as_f64().ok_or("source_time_s")?),
                    3 => {
                        frame.received_at =
                            Duration::from_nanos(value.as_u64().ok_or("received_at_ns")?)
                    }
                    4 => frame
                        .bodies
                        .push(decode_body(value.as_bytes().ok_or("bodies")?)?),
                    _ => {}
                }
            }
            Ok(frame)
        }
        other => Err(format!("mocap frames encoded as `{other}`")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> MocapFrame {
        MocapFrame {
            frame_number: 12_345,
            source_time_s: Some(1.234_567_890_123),
            received_at: Duration::new(3, 999_999_999),
            bodies: vec![
                BodySample {
                    name: "cf1".into(),
                    id: Some(-7),
                    position: Vec3::new(-2.000_759_639_479_161_6, 0.1 + 0.2, f64::NAN),
                    orientation: Some(Quat::new_unchecked(nalgebra::Quaternion::new(
                        0.999_999_8,
                        1e-4,
                        -2e-4,
                        5e-4,
                    ))),
                    tracked: true,
                },
                BodySample {
                    name: "lost".into(),
                    id: None,
                    position: Vec3::new(0.0, -0.0, 1.0),
                    orientation: None,
                    tracked: false,
                },
                BodySample {
                    // Float32 position (NaN included), orientation with one double.
                    name: "cf2".into(),
                    id: Some(2),
                    position: Vec3::new(f64::from(1.234_567_9_f32), f64::from(f32::NAN), -0.5),
                    orientation: Some(Quat::new_unchecked(nalgebra::Quaternion::new(
                        f64::from(0.999_9_f32),
                        0.1,
                        f64::from(-2e-4_f32),
                        0.0,
                    ))),
                    tracked: true,
                },
            ],
        }
    }

    fn bits(f: &MocapFrame) -> Vec<u64> {
        f.bodies
            .iter()
            .flat_map(|b| {
                let q = b.orientation.map(|q| q.coords.as_slice().to_vec());
                b.position
                    .iter()
                    .copied()
                    .chain(q.into_iter().flatten())
                    .map(f64::to_bits)
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    #[test]
    fn frames_round_trip_bit_for_bit() {
        let f = frame();
        let back = decode_frame(PROTOBUF, &f.encode().unwrap()).unwrap();
        assert_eq!(bits(&back), bits(&f));
        assert_eq!(back.frame_number, f.frame_number);
        assert_eq!(back.source_time_s, f.source_time_s);
        assert_eq!(back.received_at, f.received_at);
        assert_eq!(back.bodies[0].id, Some(-7));
        assert_eq!(back.bodies[1].id, None);
        assert_eq!(back.bodies[1].orientation, None);
        assert!(!back.bodies[1].tracked);
        assert_eq!(back.bodies[0].name, "cf1");
    }

    #[test]
    fn float32_vectors_are_written_as_floats_and_others_as_doubles() {
        let vector_fields = |f: &MocapFrame| -> Vec<Vec<u32>> {
            let bytes = f.encode().unwrap();
            ProtoReader::new(&bytes)
                .filter_map(|field| match field.unwrap() {
                    (4, v) => Some(
                        ProtoReader::new(v.as_bytes().unwrap())
                            .map(|b| b.unwrap().0)
                            .filter(|n| [3, 4, 6, 7].contains(n))
                            .collect(),
                    ),
                    _ => None,
                })
                .collect()
        };
        // cf1: doubles; lost: a float32 position, no orientation; cf2: float32 position,
        // an orientation with a component that is not a float32.
        assert_eq!(vector_fields(&frame()), [vec![3, 4], vec![6], vec![6, 4]]);
        let mut f = frame();
        f.bodies.truncate(1);
        let doubles = f.encode().unwrap().len();
        let p = f.bodies[0].position.map(|c| f64::from(c as f32));
        f.bodies[0].position = p;
        let q = f.bodies[0]
            .orientation
            .map(|q| q.coords.map(|c| f64::from(c as f32)))
            .unwrap();
        f.bodies[0].orientation = Some(Quat::new_unchecked(nalgebra::Quaternion::from(q)));
        let bytes = f.encode().unwrap();
        assert_eq!(doubles - bytes.len(), 7 * 4);
        assert_eq!(bits(&decode_frame(PROTOBUF, &bytes).unwrap()), bits(&f));
    }

    #[test]
    fn json_frames_of_older_formats_still_read_and_damage_is_an_error() {
        let mut f = frame();
        f.bodies[0].position.z = 1.0;
        f.bodies[2].position.y = 1.0;
        let json = serde_json::to_vec(&f).unwrap();
        assert_eq!(decode_frame(JSON, &json).unwrap(), f);
        let bytes = f.encode().unwrap();
        for cut in 1..bytes.len() {
            // A cut inside a body or a field is an error; a cut between fields of the
            // frame reads fewer bodies, never a panic.
            let _ = decode_frame(PROTOBUF, &bytes[..cut]);
        }
        assert!(decode_frame(PROTOBUF, &bytes[..bytes.len() - 3]).is_err());
        assert!(decode_frame("cbor", &bytes).is_err());
    }
}
