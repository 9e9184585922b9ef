//! Protobuf messages of a recording as JSON, decoded with the `FileDescriptorSet` their
//! channel declares (not with flockd's encoder types): what a reader that knows nothing but
//! the file sees. Field names are the descriptor's; proto3 scalars left out read as their
//! default (0, "", false), repeated fields as `[]`, absent messages as absent.

use std::collections::HashMap;

use flockd::record::proto::{doubles, floats, unzigzag, ProtoReader, ProtoValue};
use flockd::record::{RecordedMessage, RecordingReader};
use serde_json::{json, Map, Value};

#[derive(Debug, Clone)]
struct Field {
    name: String,
    number: u32,
    repeated: bool,
    kind: u64,
    type_name: String,
}

/// The message types of one descriptor set, by fully qualified name (`foxglove.Pose`).
#[derive(Debug, Default)]
pub struct Descriptors {
    messages: HashMap<String, Vec<Field>>,
}

fn fields(data: &[u8]) -> Vec<(u32, ProtoValue<'_>)> {
    ProtoReader::new(data)
        .collect::<Result<_, _>>()
        .expect("malformed descriptor")
}

fn text(v: &ProtoValue<'_>) -> String {
    v.as_str().expect("descriptor string").to_string()
}

impl Descriptors {
    /// Parse an encoded `google.protobuf.FileDescriptorSet`.
    pub fn parse(set: &[u8]) -> Self {
        let mut d = Self::default();
        for (_, file) in fields(set).into_iter().filter(|(n, _)| *n == 1) {
            let file = fields(file.as_bytes().unwrap());
            let package = file
                .iter()
                .find(|(n, _)| *n == 2)
                .map(|(_, v)| text(v))
                .unwrap_or_default();
            for (_, m) in file.iter().filter(|(n, _)| *n == 4) {
                d.add_message(&package, m.as_bytes().unwrap());
            }
        }
        d
    }

    fn add_message(&mut self, scope: &str, data: &[u8]) {
        let m = fields(data);
        let name = m
            .iter()
            .find(|(n, _)| *n == 1)
            .map(|(_, v)| text(v))
            .unwrap();
        let full = if scope.is_empty() {
            name
        } else {
            format!("{scope}.{name}")
        };
        let mut list = Vec::new();
        for (n, v) in &m {
            match n {
                2 => {
                    let f = fields(v.as_bytes().unwrap());
                    let get = |k| f.iter().find(|(n, _)| *n == k).map(|(_, v)| *v);
                    list.push(Field {
                        name: text(&get(1).unwrap()),
                        number: get(3).and_then(|v| v.as_u64()).unwrap() as u32,
                        repeated: get(4).and_then(|v| v.as_u64()) == Some(3),
                        kind: get(5).and_then(|v| v.as_u64()).unwrap(),
                        type_name: get(6)
                            .map(|v| text(&v).trim_start_matches('.').to_string())
                            .unwrap_or_default(),
                    });
                }
                3 => self.add_message(&full, v.as_bytes().unwrap()),
                _ => {}
            }
        }
        self.messages.insert(full, list);
    }

    /// Decode `data` as message `name`.
    pub fn decode(&self, name: &str, data: &[u8]) -> Value {
        let declared = self
            .messages
            .get(name)
            .unwrap_or_else(|| panic!("{name} not in the descriptor set"));
        let mut out = Map::new();
        for f in declared {
            let default = match f.kind {
                _ if f.repeated => json!([]),
                1 | 2 => json!(0.0),
                3..=7 | 13 | 14 | 17 | 18 => json!(0),
                8 => json!(false),
                9 => json!(""),
                12 => json!([]),
                _ => continue,
            };
            out.insert(f.name.clone(), default);
        }
        for field in ProtoReader::new(data) {
            let (number, value) = field.unwrap_or_else(|e| panic!("{name}: {e}"));
            let Some(f) = declared.iter().find(|f| f.number == number) else {
                panic!("{name}: field {number} not declared");
            };
            let values: Vec<Value> = match (f.kind, value) {
                (1, v) => {
                    let mut d = Vec::new();
                    doubles(&v, &mut d).unwrap();
                    d.into_iter().map(|x| json!(x)).collect()
                }
                (2, v) => {
                    let mut d = Vec::new();
                    floats(&v, &mut d).unwrap();
                    d.into_iter().map(|x| json!(x)).collect()
                }
                (17 | 18, ProtoValue::Varint(x)) => vec![json!(unzigzag(x))],
                (12, ProtoValue::Len(b)) => vec![json!(b)],
                (7, ProtoValue::Fixed32(x)) => vec![json!(x)],
                (7, ProtoValue::Len(b)) => b
                    .chunks_exact(4)
                    .map(|c| json!(u32::from_le_bytes(c.try_into().unwrap())))
                    .collect(),
                (8, ProtoValue::Varint(x)) => vec![json!(x != 0)],
                (3 | 4 | 5 | 13 | 14, ProtoValue::Varint(x)) => vec![json!(x)],
                (9, v) => vec![json!(v.as_str().expect("utf-8 string"))],
                (11, ProtoValue::Len(b)) => vec![self.decode(&f.type_name, b)],
                (kind, v) => panic!("{name}.{}: type {kind} with {v:?}", f.name),
            };
            for v in values {
                if f.repeated {
                    out[&f.name].as_array_mut().unwrap().push(v);
                } else {
                    out.insert(f.name.clone(), v);
                }
            }
        }
        Value::Object(out)
    }
}

/// Every message of a recording as JSON: protobuf ones decoded with their channel's
/// descriptors, JSON ones parsed.
pub struct JsonView {
    descriptors: HashMap<String, (String, Descriptors)>,
}

impl JsonView {
    pub fn of(reader: &RecordingReader) -> Self {
        let descriptors = reader
            .channels()
            .filter(|c| c.message_encoding == "protobuf")
            .map(|c| {
                assert_eq!(c.schema_encoding, "protobuf", "{}", c.topic);
                (
                    c.topic.clone(),
                    (c.schema_name.clone(), Descriptors::parse(&c.schema)),
                )
            })
            .collect();
        Self { descriptors }
    }

    pub fn json(&self, m: &RecordedMessage) -> Value {
        match self.descriptors.get(&*m.topic) {
            Some((name, d)) => d.decode(name, &m.data),
            None => serde_json::from_slice(&m.data).unwrap(),
        }
    }
}
