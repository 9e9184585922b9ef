//! flockd's own framing and validation of the QTM RT protocol (little-endian port), pure:
//! bytes in, `Result` out, no I/O.
//!
//! Why not the `qualisys` crate's decoder: 0.2.1 aborts the process on some malformed data
//! packets (its analog decoder reserves `channel_count` vectors when `sample_count` is 0, so
//! a huge channel count passes its size check and the allocation aborts), and its
//! `Protocol::receive` decodes internally, so a caller cannot guard it. Every byte flockd
//! reads from QTM goes through this module instead, and nothing here allocates more than
//! the bytes it was given justify.
//!
//! Layout (RT protocol 1.22–1.28, as the crate and QTM's documentation give it; all fields
//! little-endian): packet = size `u32` (whole packet, header included) + type `u32` +
//! payload. A data packet (type 3) payload = timestamp `u64` (µs) + frame number `u32` +
//! component count `u32` + components; a component = size `u32` (its 8-byte header
//! included) + type `u32` + payload. The packet's components must fill the packet exactly.
//!
//! Component checks: every component's size against the bytes left; for the types with a
//! fixed record layout, the record counts against the component size, exactly (3D markers
//! and 6DOF bodies: count + drop rate `u16` + out-of-sync rate `u16` + count × stride;
//! analog: devices of id, channel count, sample count, sample number then channels ×
//! samples `f32`; single-sample analog, force and single-sample force likewise; an empty
//! payload means "nothing this frame"). Other types (2D markers, images, gaze, eye tracker,
//! timecode, skeleton, unknown) are checked by size only and skipped: flockd asks QTM for
//! 6D only. The 6D matrix component (type 5, or 6D with residuals, type 11) is decoded
//! here. Every error names the byte offset (from the start of the packet, header included,
//! or of the data payload for [`parse_data`]) and the field.

use std::fmt;

/// Packet and component header: size `u32` + type `u32`.
pub const HEADER_SIZE: usize = 8;
/// Largest packet flockd accepts (a 6D frame of a few hundred bodies is a few kB).
pub const MAX_PACKET_SIZE: usize = 16 * 1024 * 1024;
/// Most channels one analog device may declare (QTM's analog boards have tens to a few
/// hundred); checked even when the sample count is 0 and the channels take no bytes.
pub const MAX_ANALOG_CHANNELS: u32 = 65_536;
/// Data payload header: timestamp, frame number, component count.
const DATA_HEADER_SIZE: usize = 16;

/// Packet types (RT protocol `EPacketType`).
pub mod packet_type {
    pub const ERROR: u32 = 0;
    pub const COMMAND: u32 = 1;
    pub const XML: u32 = 2;
    pub const DATA: u32 = 3;
    pub const NO_MORE_DATA: u32 = 4;
    pub const EVENT: u32 = 6;
}

/// Component types (RT protocol `EComponentType`).
pub mod component_type {
    pub const MARKERS_3D: u32 = 1;
    pub const MARKERS_3D_NO_LABELS: u32 = 2;
    pub const ANALOG: u32 = 3;
    pub const FORCE: u32 = 4;
    pub const BODIES_6D: u32 = 5;
    pub const BODIES_6D_EULER: u32 = 6;
    pub const MARKERS_3D_RESIDUAL: u32 = 9;
    pub const MARKERS_3D_NO_LABELS_RESIDUAL: u32 = 10;
    pub const BODIES_6D_RESIDUAL: u32 = 11;
    pub const BODIES_6D_EULER_RESIDUAL: u32 = 12;
    pub const ANALOG_SINGLE: u32 = 13;
    pub const FORCE_SINGLE: u32 = 15;
}

/// Events (RT protocol `EEvent`) flockd reacts to.
pub mod event {
    pub const CAMERA_SETTINGS_CHANGED: u8 = 11;
    pub const QTM_SHUTTING_DOWN: u8 = 12;
}

/// A rejected packet: what was wrong, and where.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameError {
    /// Byte offset of the offending field (see the module docs for the origin).
    pub offset: usize,
    /// Which field, e.g. `component 1 (type 3) device 0 channel count`.
    pub field: String,
    pub detail: String,
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "byte {}, {}: {}", self.offset, self.field, self.detail)
    }
}

impl std::error::Error for FrameError {}

fn error(offset: usize, field: impl Into<String>, detail: impl Into<String>) -> FrameError {
    FrameError {
        offset,
        field: field.into(),
        detail: detail.into(),
    }
}

/// A bounds-checked little-endian reader; `base` is added to every reported offset.
struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
    base: usize,
}

impl<'a> Reader<'a> {
    fn new(data: &'a [u8], base: usize) -> Self {
        Self { data, pos: 0, base }
    }

    fn offset(&self) -> usize {
        self.base + self.pos
    }

    fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    fn take<const N: usize>(&mut self, field: &dyn Fn() -> String) -> Result<[u8; N], FrameError> {
        match self.data.get(self.pos..self.pos + N) {
            Some(b) => {
                let mut out = [0u8; N];
                out.copy_from_slice(b);
                self.pos += N;
                Ok(out)
            }
            None => Err(error(
                self.offset(),
                field(),
                format!("needs {N} bytes, {} left (truncated)", self.remaining()),
            )),
        }
    }

    fn u16(&mut self, field: &dyn Fn() -> String) -> Result<u16, FrameError> {
        self.take::<2>(field).map(u16::from_le_bytes)
    }

    fn u32(&mut self, field: &dyn Fn() -> String) -> Result<u32, FrameError> {
        self.take::<4>(field).map(u32::from_le_bytes)
    }

    fn u64(&mut self, field: &dyn Fn() -> String) -> Result<u64, FrameError> {
        self.take::<8>(field).map(u64::from_le_bytes)
    }

    fn f32(&mut self, field: &dyn Fn() -> String) -> Result<f32, FrameError> {
        self.u32(field).map(f32::from_bits)
    }

    /// `count` records of `stride` bytes must fit in what is left (checked arithmetic).
    fn check_records(
        &self,
        count: u32,
        stride: usize,
        at: usize,
        field: &dyn Fn() -> String,
    ) -> Result<usize, FrameError> {
        let need = (count as usize)
            .checked_mul(stride)
            .filter(|n| *n <= self.remaining());
        need.ok_or_else(|| {
            error(
                at,
                field(),
                format!(
                    "{count} × {stride} bytes does not fit in the {} bytes left",
                    self.remaining()
                ),
            )
        })
    }

    /// Nothing may be left: the declared counts must account for every byte.
    fn finish(&self, field: &dyn Fn() -> String) -> Result<(), FrameError> {
        if self.remaining() == 0 {
            Ok(())
        } else {
            Err(error(
                self.offset(),
                field(),
                format!(
                    "{} bytes left over after the declared contents",
                    self.remaining()
                ),
            ))
        }
    }
}

/// A packet header that passed the size checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PacketHeader {
    /// Whole packet, header included; `HEADER_SIZE..=MAX_PACKET_SIZE`.
    pub size: usize,
    pub kind: u32,
}

/// Read and check a packet header (offset 0 = the packet's first byte).
pub fn parse_header(bytes: &[u8]) -> Result<PacketHeader, FrameError> {
    let mut r = Reader::new(bytes, 0);
    let size = r.u32(&|| "packet size".into())? as usize;
    let kind = r.u32(&|| "packet type".into())?;
    if size < HEADER_SIZE {
        return Err(error(
            0,
            "packet size",
            format!("{size} is smaller than the {HEADER_SIZE}-byte header"),
        ));
    }
    if size > MAX_PACKET_SIZE {
        return Err(error(
            0,
            "packet size",
            format!("{size} exceeds the {MAX_PACKET_SIZE}-byte limit"),
        ));
    }
    Ok(PacketHeader { size, kind })
}

/// One checked packet.
#[derive(Debug, Clone, PartialEq)]
pub enum RtPacket {
    Error(String),
    Command(String),
    Xml(String),
    Data(DataPacket),
    NoMoreData,
    Event(u8),
    /// C3D/QTM files, discovery and unknown types: flockd has no use for them.
    Other {
        kind: u32,
        size: usize,
    },
}

/// A string payload up to its first NUL; invalid UTF-8 is replaced, not an error.
fn text(payload: &[u8]) -> String {
    let end = payload
        .iter()
        .position(|&b| b == 0)
        .unwrap_or(payload.len());
    String::from_utf8_lossy(&payload[..end]).into_owned()
}

/// Check and decode one whole packet (header included; its size field must equal the
/// number of bytes). Offsets in errors count from the packet's first byte.
pub fn parse_packet(bytes: &[u8]) -> Result<RtPacket, FrameError> {
    let header = parse_header(bytes)?;
    if header.size != bytes.len() {
        return Err(error(
            0,
            "packet size",
            format!(
                "declares {} bytes, the packet has {}",
                header.size,
                bytes.len()
            ),
        ));
    }
    let payload = &bytes[HEADER_SIZE..];
    Ok(match header.kind {
        packet_type::ERROR => RtPacket::Error(text(payload)),
        packet_type::COMMAND => RtPacket::Command(text(payload)),
        packet_type::XML => RtPacket::Xml(text(payload)),
        packet_type::DATA => RtPacket::Data(parse_data_at(payload, HEADER_SIZE)?),
        packet_type::NO_MORE_DATA => RtPacket::NoMoreData,
        packet_type::EVENT => match payload.first() {
            Some(&e) => RtPacket::Event(e),
            None => return Err(error(HEADER_SIZE, "event", "event packet has no payload")),
        },
        kind => RtPacket::Other {
            kind,
            size: header.size,
        },
    })
}

/// One 6DOF body: position (mm) and the nine rotation-matrix floats as sent
/// (column-major, see `qualisys` module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body6d {
    pub position: [f32; 3],
    pub rotation: [f32; 9],
    pub residual: Option<f32>,
}

/// A decoded 6D matrix component (type 5 or 11).
#[derive(Debug, Clone, PartialEq)]
pub struct Bodies6d {
    pub component_type: u32,
    pub drop_rate: u16,
    pub out_of_sync_rate: u16,
    pub bodies: Vec<Body6d>,
}

/// A checked data packet.
#[derive(Debug, Clone, PartialEq)]
pub struct DataPacket {
    /// Capture timestamp, µs.
    pub timestamp_us: u64,
    pub frame_number: u32,
    /// Every component's type, in packet order (all were checked).
    pub component_types: Vec<u32>,
    /// The first 6D component (type 5), else the first 6D-with-residuals (type 11).
    pub bodies_6d: Option<Bodies6d>,
}

/// Check and decode a data packet payload (everything after the packet header). Offsets in
/// errors count from the payload's first byte.
pub fn parse_data(payload: &[u8]) -> Result<DataPacket, FrameError> {
    parse_data_at(payload, 0)
}

fn parse_data_at(payload: &[u8], base: usize) -> Result<DataPacket, FrameError> {
    let mut r = Reader::new(payload, base);
    let timestamp_us = r.u64(&|| "data timestamp".into())?;
    let frame_number = r.u32(&|| "data frame number".into())?;
    let count_at = r.offset();
    let count = r.u32(&|| "data component count".into())?;
    // Every component has at least its 8-byte header: bounds the loop and the Vec.
    r.check_records(count, HEADER_SIZE, count_at, &|| {
        "data component count".into()
    })?;
    debug_assert_eq!(r.pos, DATA_HEADER_SIZE);
    let mut component_types = Vec::with_capacity(count as usize);
    let mut six_d: Option<Bodies6d> = None;
    let mut six_d_residual: Option<Bodies6d> = None;
    for index in 0..count {
        let at = r.offset();
        let size = r.u32(&|| format!("component {index} size"))? as usize;
        let kind = r.u32(&|| format!("component {index} type"))?;
        if size < HEADER_SIZE {
            return Err(error(
                at,
                format!("component {index} size"),
                format!("{size} is smaller than the {HEADER_SIZE}-byte component header"),
            ));
        }
        let body_len = size - HEADER_SIZE;
        if body_len > r.remaining() {
            return Err(error(
                at,
                format!("component {index} size"),
                format!(
                    "declares {size} bytes, only {} are left in the packet",
                    r.remaining() + HEADER_SIZE
                ),
            ));
        }
        let body = &r.data[r.pos..r.pos + body_len];
        let body_at = r.offset();
        r.pos += body_len;
        let decoded = check_component(index, kind, body, body_at)?;
        component_types.push(kind);
        match (kind, decoded) {
            (component_type::BODIES_6D, Some(b)) if six_d.is_none() => six_d = Some(b),
            (component_type::BODIES_6D_RESIDUAL, Some(b)) if six_d_residual.is_none() => {
                six_d_residual = Some(b)
            }
            _ => {}
        }
    }
    r.finish(&|| "data packet".into())?;
    Ok(DataPacket {
        timestamp_us,
        frame_number,
        component_types,
        bodies_6d: six_d.or(six_d_residual),
    })
}

/// Check one component payload (`body`, after its header, at `at`); decode it when it is a
/// 6D matrix component.
fn check_component(
    index: u32,
    kind: u32,
    body: &[u8],
    at: usize,
) -> Result<Option<Bodies6d>, FrameError> {
    use component_type as c;
    let name = move || format!("component {index} (type {kind})");
    let mut r = Reader::new(body, at);
    if body.is_empty() {
        // QTM sends an empty component when it has nothing for it this frame.
        return Ok(match kind {
            c::BODIES_6D | c::BODIES_6D_RESIDUAL => Some(Bodies6d {
                component_type: kind,
                drop_rate: 0,
                out_of_sync_rate: 0,
                bodies: Vec::new(),
            }),
            _ => None,
        });
    }
    match kind {
        c::MARKERS_3D
        | c::MARKERS_3D_NO_LABELS
        | c::MARKERS_3D_RESIDUAL
        | c::MARKERS_3D_NO_LABELS_RESIDUAL
        | c::BODIES_6D_EULER
        | c::BODIES_6D_EULER_RESIDUAL => {
            let stride = match kind {
                c::MARKERS_3D => 12,
                c::MARKERS_3D_NO_LABELS | c::MARKERS_3D_RESIDUAL => 16,
                c::MARKERS_3D_NO_LABELS_RESIDUAL => 20,
                c::BODIES_6D_EULER => 24,
                _ => 28,
            };
            let count_at = r.offset();
            let count = r.u32(&|| format!("{} record count", name()))?;
            r.u16(&|| format!("{} drop rate", name()))?;
            r.u16(&|| format!("{} out-of-sync rate", name()))?;
            let bytes = r.check_records(count, stride, count_at, &|| {
                format!("{} record count", name())
            })?;
            r.pos += bytes;
            r.finish(&name)?;
            Ok(None)
        }
        c::BODIES_6D | c::BODIES_6D_RESIDUAL => {
            let residual = kind == c::BODIES_6D_RESIDUAL;
            let stride = if residual { 52 } else { 48 };
            let count_at = r.offset();
            let count = r.u32(&|| format!("{} body count", name()))?;
            let drop_rate = r.u16(&|| format!("{} drop rate", name()))?;
            let out_of_sync_rate = r.u16(&|| format!("{} out-of-sync rate", name()))?;
            r.check_records(count, stride, count_at, &|| {
                format!("{} body count", name())
            })?;
            let mut bodies = Vec::with_capacity(count as usize);
            for i in 0..count {
                let field = || format!("{} body {i}", name());
                let mut f = [0f32; 12];
                for v in &mut f {
                    *v = r.f32(&field)?;
                }
                let residual = if residual { Some(r.f32(&field)?) } else { None };
                let mut rotation = [0f32; 9];
                rotation.copy_from_slice(&f[3..]);
                bodies.push(Body6d {
                    position: [f[0], f[1], f[2]],
                    rotation,
                    residual,
                });
            }
            r.finish(&name)?;
            Ok(Some(Bodies6d {
                component_type: kind,
                drop_rate,
                out_of_sync_rate,
                bodies,
            }))
        }
        c::ANALOG | c::ANALOG_SINGLE => {
            let single = kind == c::ANALOG_SINGLE;
            let count_at = r.offset();
            let devices = r.u32(&|| format!("{} device count", name()))?;
            let header = if single { 8 } else { 16 };
            r.check_records(devices, header, count_at, &|| {
                format!("{} device count", name())
            })?;
            for d in 0..devices {
                r.u32(&|| format!("{} device {d} id", name()))?;
                let channels_at = r.offset();
                let channels = r.u32(&|| format!("{} device {d} channel count", name()))?;
                let samples = if single {
                    1
                } else {
                    let s = r.u32(&|| format!("{} device {d} sample count", name()))?;
                    r.u32(&|| format!("{} device {d} sample number", name()))?;
                    s
                };
                // With zero samples a channel count costs no bytes, so the size cannot bound
                // it (the crate's abort): cap it at what an analog device can have.
                if channels > MAX_ANALOG_CHANNELS {
                    return Err(error(
                        channels_at,
                        format!("{} device {d} channel count", name()),
                        format!("{channels} exceeds the {MAX_ANALOG_CHANNELS}-channel limit"),
                    ));
                }
                let values = (channels as usize).checked_mul(samples as usize);
                let bytes = values
                    .and_then(|v| v.checked_mul(4))
                    .filter(|b| *b <= r.remaining())
                    .ok_or_else(|| {
                        error(
                            channels_at,
                            format!("{} device {d} channel × sample count", name()),
                            format!(
                                "{channels} channels × {samples} samples × 4 bytes does not \
                                 fit in the {} bytes left",
                                r.remaining()
                            ),
                        )
                    })?;
                r.pos += bytes;
            }
            r.finish(&name)?;
            Ok(None)
        }
        c::FORCE | c::FORCE_SINGLE => {
            let single = kind == c::FORCE_SINGLE;
            let count_at = r.offset();
            let plates = r.u32(&|| format!("{} plate count", name()))?;
            let header = if single { 4 + 36 } else { 12 };
            r.check_records(plates, header, count_at, &|| {
                format!("{} plate count", name())
            })?;
            for p in 0..plates {
                r.u32(&|| format!("{} plate {p} id", name()))?;
                if single {
                    r.check_records(1, 36, r.offset(), &|| {
                        format!("{} plate {p} sample", name())
                    })?;
                    r.pos += 36;
                } else {
                    let samples_at = r.offset();
                    let samples = r.u32(&|| format!("{} plate {p} sample count", name()))?;
                    r.u32(&|| format!("{} plate {p} force number", name()))?;
                    let bytes = r.check_records(samples, 36, samples_at, &|| {
                        format!("{} plate {p} sample count", name())
                    })?;
                    r.pos += bytes;
                }
            }
            r.finish(&name)?;
            Ok(None)
        }
        // 2D markers, images, gaze vectors, timecode, skeletons, eye trackers and types
        // this build does not know: the size was checked; flockd does not read them.
        _ => Ok(None),
    }
}

/// Reassembles packets from a byte stream (TCP). Bytes go in with [`feed`](Self::feed);
/// [`next_packet`](Self::next_packet) hands out one whole packet at a time. A header that
/// fails [`parse_header`] leaves the stream unframeable: the error is returned, and the
/// caller must reconnect.
#[derive(Debug, Default)]
pub struct PacketAssembler {
    buf: Vec<u8>,
    start: usize,
}

impl PacketAssembler {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn feed(&mut self, bytes: &[u8]) {
        if self.start > 0 && self.start == self.buf.len() {
            self.buf.clear();
            self.start = 0;
        } else if self.start > 64 * 1024 {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// Bytes received but not yet handed out.
    pub fn pending(&self) -> usize {
        self.buf.len() - self.start
    }

    /// How many more bytes the packet in progress needs (0 when none is in progress or the
    /// header is not complete yet, or the header is invalid).
    pub fn needed(&self) -> usize {
        match parse_header(&self.buf[self.start..]) {
            Ok(h) => h.size.saturating_sub(self.pending()),
            Err(_) => 0,
        }
    }

    /// The next whole packet (header included), `Ok(None)` when more bytes are needed.
    pub fn next_packet(&mut self) -> Result<Option<&[u8]>, FrameError> {
        let rest = &self.buf[self.start..];
        if rest.len() < HEADER_SIZE {
            return Ok(None);
        }
        let header = parse_header(rest)?;
        if rest.len() < header.size {
            return Ok(None);
        }
        let packet = &self.buf[self.start..self.start + header.size];
        self.start += header.size;
        Ok(Some(packet))
    }
}

/// Encode a packet (header + payload), little-endian. For commands, XML and tests.
pub fn encode_packet(kind: u32, payload: &[u8]) -> Vec<u8> {
    let mut v = Vec::with_capacity(HEADER_SIZE + payload.len());
    v.extend_from_slice(&((HEADER_SIZE + payload.len()) as u32).to_le_bytes());
    v.extend_from_slice(&kind.to_le_bytes());
    v.extend_from_slice(payload);
    v
}

/// A command packet: the text and a terminating NUL.
pub fn encode_command(command: &str) -> Vec<u8> {
    let mut p = command.as_bytes().to_vec();
    p.push(0);
    encode_packet(packet_type::COMMAND, &p)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn six_d_payload(bodies: &[[f32; 12]]) -> Vec<u8> {
        let mut component = (bodies.len() as u32).to_le_bytes().to_vec();
        component.extend_from_slice(&[0; 4]);
        for b in bodies {
            for v in b {
                component.extend_from_slice(&v.to_le_bytes());
            }
        }
        let mut p = 5u64.to_le_bytes().to_vec();
        p.extend_from_slice(&7u32.to_le_bytes());
        p.extend_from_slice(&1u32.to_le_bytes());
        p.extend_from_slice(&((8 + component.len()) as u32).to_le_bytes());
        p.extend_from_slice(&5u32.to_le_bytes());
        p.extend_from_slice(&component);
        p
    }

    #[test]
    fn a_6d_payload_decodes() {
        let b = [1.0, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let d = parse_data(&six_d_payload(&[b])).unwrap();
        assert_eq!((d.timestamp_us, d.frame_number), (5, 7));
        let bodies = d.bodies_6d.unwrap().bodies;
        assert_eq!(bodies.len(), 1);
        assert_eq!(bodies[0].position, [1.0, 2.0, 3.0]);
        assert_eq!(bodies[0].rotation[0], 1.0);
    }

    #[test]
    fn assembler_splits_and_joins() {
        let a = encode_command("one");
        let b = encode_command("two");
        let mut all = a.clone();
        all.extend_from_slice(&b);
        let mut asm = PacketAssembler::new();
        asm.feed(&all[..5]);
        assert_eq!(asm.next_packet().unwrap(), None);
        asm.feed(&all[5..a.len() + 3]);
        assert_eq!(asm.next_packet().unwrap(), Some(&a[..]));
        assert_eq!(asm.next_packet().unwrap(), None);
        // Three bytes of b's header: its size is not known yet.
        assert_eq!(asm.needed(), 0);
        asm.feed(&all[a.len() + 3..a.len() + 8]);
        assert_eq!(asm.next_packet().unwrap(), None);
        assert_eq!(asm.needed(), b.len() - 8);
        asm.feed(&all[a.len() + 8..]);
        assert_eq!(asm.next_packet().unwrap(), Some(&b[..]));
        assert_eq!(asm.pending(), 0);
    }
}
