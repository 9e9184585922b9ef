//! Protocol Buffers, as much as recordings need: the wire format (writing and reading) and
//! the `FileDescriptorSet` that declares a message type's schema in an MCAP file or on a
//! live channel (schema encoding `protobuf`).
//!
//! Contract:
//! - [`ProtoWriter`] appends fields in the proto wire format: varints, `fixed32`, doubles
//!   (`fixed64`), strings and nested messages (length-delimited), packed repeated scalars.
//!   Fields equal to their proto3 default are left out by the `*_nonzero` helpers only;
//!   the plain helpers always write.
//! - [`ProtoReader`] walks the fields of one message: each is a field number and a
//!   [`ProtoValue`]; a truncated or malformed message is an error naming the byte offset,
//!   never a panic. Unknown fields are the caller's to skip.
//! - [`FileSet`] builds a `google.protobuf.FileDescriptorSet` from [`ProtoFile`]s
//!   ([`ProtoMessage`] and [`ProtoEnum`] definitions) with the field numbers of
//!   `google/protobuf/descriptor.proto`.

/// Wire types.
const VARINT: u8 = 0;
const FIXED64: u8 = 1;
const LEN: u8 = 2;
const FIXED32: u8 = 5;

/// Appends proto-encoded fields to a buffer.
#[derive(Debug, Default)]
pub struct ProtoWriter {
    buf: Vec<u8>,
}

fn put_varint(buf: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        buf.push((v as u8) | 0x80);
        v >>= 7;
    }
    buf.push(v as u8);
}

impl ProtoWriter {
    pub fn new() -> Self {
        Self::default()
    }

    /// The encoded message.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }

    fn tag(&mut self, field: u32, wire: u8) {
        put_varint(&mut self.buf, (u64::from(field) << 3) | u64::from(wire));
    }

    /// A `uint32`/`uint64`/`bool`/enum field, or an `int32`/`int64` one (negative values as
    /// their 64-bit two's complement, as protobuf does).
    pub fn varint(&mut self, field: u32, v: u64) {
        self.tag(field, VARINT);
        put_varint(&mut self.buf, v);
    }

    /// [`ProtoWriter::varint`] unless `v` is 0.
    pub fn varint_nonzero(&mut self, field: u32, v: u64) {
        if v != 0 {
            self.varint(field, v);
        }
    }

    /// An `int32` / `int64` field.
    pub fn int(&mut self, field: u32, v: i64) {
        self.varint(field, v as u64);
    }

    /// A `sint32` / `sint64` field (zigzag).
    pub fn sint(&mut self, field: u32, v: i64) {
        self.varint(field, ((v << 1) ^ (v >> 63)) as u64);
    }

    pub fn bool_nonzero(&mut self, field: u32, v: bool) {
        self.varint_nonzero(field, u64::from(v));
    }

    pub fn double(&mut self, field: u32, v: f64) {
        self.tag(field, FIXED64);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// [`ProtoWriter::double`] unless `v` is +0.0 (proto3's default).
    pub fn double_nonzero(&mut self, field: u32, v: f64) {
        if v.to_bits() != 0 {
            self.double(field, v);
        }
    }

    pub fn fixed32(&mut self, field: u32, v: u32) {
        self.tag(field, FIXED32);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn bytes(&mut self, field: u32, v: &[u8]) {
        self.tag(field, LEN);
        put_varint(&mut self.buf, v.len() as u64);
        self.buf.extend_from_slice(v);
    }

    pub fn string(&mut self, field: u32, v: &str) {
        self.bytes(field, v.as_bytes());
    }

    /// [`ProtoWriter::string`] unless `v` is empty.
    pub fn string_nonempty(&mut self, field: u32, v: &str) {
        if !v.is_empty() {
            self.string(field, v);
        }
    }

    /// A nested message written by `body` (always present, even when empty).
    pub fn message(&mut self, field: u32, body: impl FnOnce(&mut ProtoWriter)) {
        self.tag(field, LEN);
        // Encode in place after a one-byte length, then widen the length if it needs more.
        let at = self.buf.len();
        self.buf.push(0);
        body(self);
        let len = self.buf.len() - at - 1;
        if len < 0x80 {
            self.buf[at] = len as u8;
        } else {
            let mut prefix = Vec::with_capacity(4);
            put_varint(&mut prefix, len as u64);
            self.buf.splice(at..=at, prefix);
        }
    }

    /// A packed `repeated double` (nothing when empty).
    pub fn packed_doubles(&mut self, field: u32, values: &[f64]) {
        if values.is_empty() {
            return;
        }
        self.tag(field, LEN);
        put_varint(&mut self.buf, 8 * values.len() as u64);
        for v in values {
            self.buf.extend_from_slice(&v.to_le_bytes());
        }
    }

    /// A packed `repeated float` (nothing when empty).
    pub fn packed_floats(&mut self, field: u32, values: impl ExactSizeIterator<Item = f32>) {
        if values.len() == 0 {
            return;
        }
        self.tag(field, LEN);
        put_varint(&mut self.buf, 4 * values.len() as u64);
        for v in values {
            self.buf.extend_from_slice(&v.to_le_bytes());
        }
    }

    /// A packed `repeated fixed32` (nothing when empty).
    pub fn packed_fixed32(&mut self, field: u32, values: &[u32]) {
        if values.is_empty() {
            return;
        }
        self.tag(field, LEN);
        put_varint(&mut self.buf, 4 * values.len() as u64);
        for v in values {
            self.buf.extend_from_slice(&v.to_le_bytes());
        }
    }
}

/// One field's value as read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ProtoValue<'a> {
    Varint(u64),
    Fixed64(u64),
    Len(&'a [u8]),
    Fixed32(u32),
}

impl<'a> ProtoValue<'a> {
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            ProtoValue::Fixed64(bits) => Some(f64::from_bits(bits)),
            _ => None,
        }
    }
    pub fn as_u64(&self) -> Option<u64> {
        match *self {
            ProtoValue::Varint(v) => Some(v),
            _ => None,
        }
    }
    pub fn as_bytes(&self) -> Option<&'a [u8]> {
        match *self {
            ProtoValue::Len(b) => Some(b),
            _ => None,
        }
    }
    pub fn as_str(&self) -> Option<&'a str> {
        self.as_bytes().and_then(|b| std::str::from_utf8(b).ok())
    }
}

/// Iterates the fields of one message: `(field number, value)`, or an error (then stops).
#[derive(Debug, Clone)]
pub struct ProtoReader<'a> {
    data: &'a [u8],
    at: usize,
    failed: bool,
}

impl<'a> ProtoReader<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        Self {
            data,
            at: 0,
            failed: false,
        }
    }

    fn varint(&mut self) -> Result<u64, String> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = *self
                .data
                .get(self.at)
                .ok_or_else(|| format!("varint cut at byte {}", self.at))?;
            self.at += 1;
            v |= u64::from(b & 0x7f) << shift;
            if b < 0x80 {
                return Ok(v);
            }
        }
        Err(format!("varint longer than 10 bytes at byte {}", self.at))
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.data.len())
            .ok_or_else(|| format!("{n}-byte field cut at byte {}", self.at))?;
        let s = &self.data[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn field(&mut self) -> Result<(u32, ProtoValue<'a>), String> {
        let start = self.at;
        let key = self.varint()?;
        let number = u32::try_from(key >> 3)
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| format!("bad field number at byte {start}"))?;
        let value = match (key & 7) as u8 {
            VARINT => ProtoValue::Varint(self.varint()?),
            FIXED64 => {
                let b = self.take(8)?;
                ProtoValue::Fixed64(u64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
            }
            LEN => {
                let n = self.varint()?;
                let n = usize::try_from(n).map_err(|_| format!("length {n} at byte {start}"))?;
                ProtoValue::Len(self.take(n)?)
            }
            FIXED32 => {
                let b = self.take(4)?;
                ProtoValue::Fixed32(u32::from_le_bytes(b.try_into().unwrap_or([0; 4])))
            }
            w => return Err(format!("wire type {w} at byte {start}")),
        };
        Ok((number, value))
    }
}

impl<'a> Iterator for ProtoReader<'a> {
    type Item = Result<(u32, ProtoValue<'a>), String>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.at >= self.data.len() {
            return None;
        }
        let r = self.field();
        self.failed = r.is_err();
        Some(r)
    }
}

/// The value of a `sint32` / `sint64` field from its varint (zigzag).
pub fn unzigzag(v: u64) -> i64 {
    ((v >> 1) as i64) ^ -((v & 1) as i64)
}

/// The doubles of a `repeated double` field value: packed (`Len`) or one element.
pub fn doubles(value: &ProtoValue<'_>, out: &mut Vec<f64>) -> Result<(), String> {
    match value {
        ProtoValue::Len(b) if b.len() % 8 == 0 => {
            out.extend(
                b.chunks_exact(8)
                    .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8]))),
            );
            Ok(())
        }
        ProtoValue::Fixed64(bits) => {
            out.push(f64::from_bits(*bits));
            Ok(())
        }
        other => Err(format!("not a repeated double: {other:?}")),
    }
}

/// The floats of a `repeated float` field value (packed or one element), widened to
/// doubles (exactly).
pub fn floats(value: &ProtoValue<'_>, out: &mut Vec<f64>) -> Result<(), String> {
    match value {
        ProtoValue::Len(b) if b.len() % 4 == 0 => {
            out.extend(
                b.chunks_exact(4)
                    .map(|c| f64::from(f32::from_le_bytes(c.try_into().unwrap_or([0; 4])))),
            );
            Ok(())
        }
        ProtoValue::Fixed32(bits) => {
            out.push(f64::from(f32::from_bits(*bits)));
            Ok(())
        }
        other => Err(format!("not a repeated float: {other:?}")),
    }
}

/// `FieldDescriptorProto.Type` values used by flockd's schemas.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldType {
    Double = 1,
    Float = 2,
    Int64 = 3,
    Uint64 = 4,
    Int32 = 5,
    Fixed32 = 7,
    Bool = 8,
    String = 9,
    Message = 11,
    Bytes = 12,
    Uint32 = 13,
    Enum = 14,
    Sint32 = 17,
    Sint64 = 18,
}

/// `FieldDescriptorProto.Label`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Label {
    Optional = 1,
    Repeated = 3,
}

/// One field of a [`ProtoMessage`].
#[derive(Debug, Clone, PartialEq)]
pub struct ProtoField {
    pub name: &'static str,
    pub number: u32,
    pub label: Label,
    pub kind: FieldType,
    /// Fully qualified with a leading dot (`.foxglove.Pose`) for messages and enums.
    pub type_name: Option<&'static str>,
    /// `[packed = true]` (proto2 repeated scalars; proto3 packs them by default).
    pub packed: bool,
}

/// A singular scalar field.
pub const fn scalar(name: &'static str, number: u32, kind: FieldType) -> ProtoField {
    ProtoField {
        name,
        number,
        label: Label::Optional,
        kind,
        type_name: None,
        packed: false,
    }
}

/// A repeated scalar field, packed.
pub const fn packed(name: &'static str, number: u32, kind: FieldType) -> ProtoField {
    ProtoField {
        name,
        number,
        label: Label::Repeated,
        kind,
        type_name: None,
        packed: true,
    }
}

/// A singular message field of type `type_name` (`.package.Name`).
pub const fn message(name: &'static str, number: u32, type_name: &'static str) -> ProtoField {
    ProtoField {
        name,
        number,
        label: Label::Optional,
        kind: FieldType::Message,
        type_name: Some(type_name),
        packed: false,
    }
}

/// A repeated message field.
pub const fn repeated(name: &'static str, number: u32, type_name: &'static str) -> ProtoField {
    ProtoField {
        name,
        number,
        label: Label::Repeated,
        kind: FieldType::Message,
        type_name: Some(type_name),
        packed: false,
    }
}

/// An enum field of type `type_name`.
pub const fn enumeration(name: &'static str, number: u32, type_name: &'static str) -> ProtoField {
    ProtoField {
        name,
        number,
        label: Label::Optional,
        kind: FieldType::Enum,
        type_name: Some(type_name),
        packed: false,
    }
}

/// An enum definition: its name and `(value name, number)` pairs.
#[derive(Debug, Clone, PartialEq)]
pub struct ProtoEnum {
    pub name: &'static str,
    pub values: &'static [(&'static str, i32)],
}

/// A message definition.
#[derive(Debug, Clone, PartialEq)]
pub struct ProtoMessage {
    pub name: &'static str,
    pub fields: Vec<ProtoField>,
    pub enums: Vec<ProtoEnum>,
}

/// One `.proto` file's definitions.
#[derive(Debug, Clone, PartialEq)]
pub struct ProtoFile {
    /// File name (`foxglove/SceneUpdate.proto`).
    pub name: &'static str,
    pub package: &'static str,
    /// `proto2` or `proto3`.
    pub syntax: &'static str,
    pub dependencies: Vec<&'static str>,
    pub messages: Vec<ProtoMessage>,
}

fn enum_descriptor(w: &mut ProtoWriter, e: &ProtoEnum) {
    // EnumDescriptorProto: name = 1, value = 2 (EnumValueDescriptorProto: name = 1,
    // number = 2).
    w.string(1, e.name);
    for (name, number) in e.values {
        w.message(2, |v| {
            v.string(1, name);
            v.int(2, i64::from(*number));
        });
    }
}

fn field_descriptor(w: &mut ProtoWriter, f: &ProtoField) {
    // FieldDescriptorProto: name = 1, number = 3, label = 4, type = 5, type_name = 6,
    // options = 8 (FieldOptions.packed = 2), json_name = 10.
    w.string(1, f.name);
    w.int(3, i64::from(f.number));
    w.varint(4, f.label as u64);
    w.varint(5, f.kind as u64);
    if let Some(t) = f.type_name {
        w.string(6, t);
    }
    if f.packed {
        w.message(8, |o| o.varint(2, 1));
    }
}

fn message_descriptor(w: &mut ProtoWriter, m: &ProtoMessage) {
    // DescriptorProto: name = 1, field = 2, enum_type = 4.
    w.string(1, m.name);
    for f in &m.fields {
        w.message(2, |fw| field_descriptor(fw, f));
    }
    for e in &m.enums {
        w.message(4, |ew| enum_descriptor(ew, e));
    }
}

/// A `google.protobuf.FileDescriptorSet`: dependencies first.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FileSet {
    pub files: Vec<ProtoFile>,
}

impl FileSet {
    /// The encoded set (`FileDescriptorSet.file = 1`; `FileDescriptorProto`: name = 1,
    /// package = 2, dependency = 3, message_type = 4, syntax = 12).
    pub fn encode(&self) -> Vec<u8> {
        let mut w = ProtoWriter::new();
        for file in &self.files {
            w.message(1, |fw| {
                fw.string(1, file.name);
                fw.string(2, file.package);
                for d in &file.dependencies {
                    fw.string(3, d);
                }
                for m in &file.messages {
                    fw.message(4, |mw| message_descriptor(mw, m));
                }
                fw.string(12, file.syntax);
            });
        }
        w.into_bytes()
    }
}

/// `google/protobuf/timestamp.proto` or `duration.proto`: one message `name` with `int64
/// seconds = 1` and `int32 nanos = 2`.
pub fn well_known_time(file: &'static str, name: &'static str) -> ProtoFile {
    ProtoFile {
        name: file,
        package: "google.protobuf",
        syntax: "proto3",
        dependencies: Vec::new(),
        messages: vec![ProtoMessage {
            name,
            fields: vec![
                scalar("seconds", 1, FieldType::Int64),
                scalar("nanos", 2, FieldType::Int32),
            ],
            enums: Vec::new(),
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_round_trip_through_the_reader() {
        let mut w = ProtoWriter::new();
        w.varint(1, 300);
        w.double(2, -1.5);
        w.string(3, "cf1");
        w.message(4, |m| m.string(1, &"x".repeat(200)));
        w.packed_doubles(5, &[1.0, 2.0]);
        w.fixed32(6, 7);
        w.int(7, -2);
        w.packed_floats(8, [0.5f32, -3.25].into_iter());
        w.sint(9, -47);
        w.sint(10, i64::MIN);
        let bytes = w.into_bytes();
        let fields: Vec<_> = ProtoReader::new(&bytes).collect::<Result<_, _>>().unwrap();
        assert_eq!(fields[0], (1, ProtoValue::Varint(300)));
        assert_eq!(fields[1].1.as_f64(), Some(-1.5));
        assert_eq!(fields[2].1.as_str(), Some("cf1"));
        let inner: Vec<_> = ProtoReader::new(fields[3].1.as_bytes().unwrap())
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(inner[0].1.as_str().map(str::len), Some(200));
        let mut d = Vec::new();
        doubles(&fields[4].1, &mut d).unwrap();
        assert_eq!(d, [1.0, 2.0]);
        assert_eq!(fields[5], (6, ProtoValue::Fixed32(7)));
        assert_eq!(fields[6].1.as_u64().map(|v| v as i64), Some(-2));
        let mut f = Vec::new();
        floats(&fields[7].1, &mut f).unwrap();
        assert_eq!(f, [0.5, -3.25]);
        assert_eq!(fields[8], (9, ProtoValue::Varint(93)));
        assert_eq!(fields[8].1.as_u64().map(unzigzag), Some(-47));
        assert_eq!(fields[9].1.as_u64().map(unzigzag), Some(i64::MIN));
    }

    #[test]
    fn truncated_and_malformed_messages_are_errors() {
        let mut w = ProtoWriter::new();
        w.string(1, "hello");
        let bytes = w.into_bytes();
        for cut in 1..bytes.len() {
            let r: Result<Vec<_>, _> = ProtoReader::new(&bytes[..cut]).collect();
            assert!(r.is_err(), "cut at {cut}");
        }
        assert!(ProtoReader::new(&[0x0f]).next().unwrap().is_err());
        assert!(ProtoReader::new(&[0x00, 0x01]).next().unwrap().is_err());
        assert!(ProtoReader::new(&[0xff; 12]).next().unwrap().is_err());
    }
}
