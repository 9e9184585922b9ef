//! The packets of one radio as recorded on `/radio/<name>/packets`: batches of
//! [`PACKET_BATCH_PERIOD`], `flockd.PacketBatch` in protobuf (format 4), raw bytes as bytes.
//!
//! Contract: [`PacketBatch`]'s [`RecordMessage::encode`] and [`PacketBatch::decode`]
//! round-trip every packet exactly (time in whole nanoseconds of station time, stored as the
//! difference from the previous packet's so that it compresses; direction,
//! address, radio bytes, decoded kind, outcome with a transport error's text, retries,
//! RSSI). [`PacketBatch::decode`] also reads the JSON batches of formats 2 and 3 (time in
//! seconds, address in hex, bytes in base64). A packet is built from what the station sent
//! ([`BatchedPacket::sent`], [`BatchedPacket::broadcast`]) without formatting anything but
//! a transport error. The schema ([`packet_file_set`]) is proto2:
//!
//! ```text
//! message PacketBatch {
//!   optional string radio = 1;
//!   repeated RadioPacket packets = 2;       // oldest first
//! }
//! message RadioPacket {
//!   enum Direction { UP = 0; DOWN = 1; }    // host → drone; drone → host (in an ack)
//!   enum Outcome { ACKED = 0; NO_ACK = 1; BROADCAST = 2; OVER_BUDGET = 3; ERROR = 4;
//!                  RECEIVED = 5; }          // RECEIVED: a downlink
//!   optional sint64 delta_ns = 1;           // station time sent (ack received) minus
//!                                           // the previous packet's (the first's: 0)
//!   optional Direction direction = 2;
//!   optional bytes address = 3;             // 5 bytes; absent: broadcast
//!   optional bytes data = 4;                // CRTP header + payload
//!   optional string kind = 5;               // decoded kind, or `unknown: <why>`
//!   optional Outcome outcome = 6;
//!   optional string error = 7;              // outcome ERROR: the transport's message
//!   optional uint32 retries = 8;            // acked uplinks
//!   optional sint32 rssi_dbm = 9;           // radios that report it
//! }
//! ```

use std::borrow::Cow;
use std::time::Duration;

use serde::Deserialize;

use super::messages::{base64_decode, hex, hex_decode, PacketDirection, PacketRecord};
use super::proto::{
    enumeration, repeated, scalar, FieldType, FileSet, ProtoEnum, ProtoFile, ProtoMessage,
    ProtoReader, ProtoWriter,
};
use super::schema::{RecordMessage, JSON, PROTOBUF};
use crate::station::io::LinkOutcome;
use crate::station::scheduler::ScheduledPacket;

/// How long packets are gathered into one [`PacketBatch`] message, of `now`.
pub const PACKET_BATCH_PERIOD: Duration = Duration::from_millis(100);

/// The schema name of recorded packet batches.
pub const SCHEMA_NAME: &str = "flockd.PacketBatch";

/// What became of a recorded packet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PacketFate {
    Acked,
    NoAck,
    Broadcast,
    OverBudget,
    /// The transport returned an error (its text).
    Error(String),
    /// A downlink packet, carried by an ack.
    Received,
}

const FATES: [(&str, i32); 6] = [
    ("ACKED", 0),
    ("NO_ACK", 1),
    ("BROADCAST", 2),
    ("OVER_BUDGET", 3),
    ("ERROR", 4),
    ("RECEIVED", 5),
];

impl PacketFate {
    /// The outcome as formats 1–3 wrote it: `acked`, `no_ack`, `broadcast`,
    /// `over_budget`, `error: <why>`, `received`.
    pub fn name(&self) -> Cow<'static, str> {
        match self {
            PacketFate::Acked => "acked".into(),
            PacketFate::NoAck => "no_ack".into(),
            PacketFate::Broadcast => "broadcast".into(),
            PacketFate::OverBudget => "over_budget".into(),
            PacketFate::Error(detail) => format!("error: {detail}").into(),
            PacketFate::Received => "received".into(),
        }
    }

    fn parse(name: &str) -> Self {
        match name {
            "acked" => PacketFate::Acked,
            "no_ack" => PacketFate::NoAck,
            "broadcast" => PacketFate::Broadcast,
            "over_budget" => PacketFate::OverBudget,
            "received" => PacketFate::Received,
            other => PacketFate::Error(other.strip_prefix("error: ").unwrap_or(other).into()),
        }
    }

    fn number(&self) -> u64 {
        match self {
            PacketFate::Acked => 0,
            PacketFate::NoAck => 1,
            PacketFate::Broadcast => 2,
            PacketFate::OverBudget => 3,
            PacketFate::Error(_) => 4,
            PacketFate::Received => 5,
        }
    }
}

/// One packet inside a [`PacketBatch`].
#[derive(Debug, Clone, PartialEq)]
pub struct BatchedPacket {
    /// Station time the packet was sent (or its ack received).
    pub at: Duration,
    pub direction: PacketDirection,
    /// The radio address of a unicast; `None`: broadcast.
    pub address: Option<[u8; 5]>,
    /// Radio bytes (CRTP header + payload).
    pub data: Vec<u8>,
    /// Decoded kind (`firmware_protocol::wire`), or `unknown: <why>`.
    pub kind: Cow<'static, str>,
    pub fate: PacketFate,
    /// Retries used, when acked.
    pub retries: Option<u8>,
    pub rssi_dbm: Option<i16>,
}

impl BatchedPacket {
    /// The packets of one sent packet at `now`: the uplink, and the downlink its ack
    /// carried, if any (kind decoded by `firmware_protocol::wire::Downlink`).
    pub fn sent(
        now: Duration,
        packet: &ScheduledPacket,
        outcome: &LinkOutcome,
    ) -> (Self, Option<Self>) {
        let (fate, retries, downlink) = match outcome {
            LinkOutcome::Acked { retries, downlink } => {
                (PacketFate::Acked, Some(*retries), downlink.as_deref())
            }
            LinkOutcome::NoAck => (PacketFate::NoAck, None, None),
            LinkOutcome::Broadcast => (PacketFate::Broadcast, None, None),
            LinkOutcome::OverBudget => (PacketFate::OverBudget, None, None),
            LinkOutcome::Error { detail } => (PacketFate::Error(detail.clone()), None, None),
        };
        let up = BatchedPacket {
            at: now,
            direction: PacketDirection::Up,
            address: packet.address,
            data: packet.bytes.clone(),
            kind: Cow::Borrowed(packet.kind.as_str()),
            fate,
            retries,
            rssi_dbm: None,
        };
        let down = downlink.map(|d| BatchedPacket {
            at: now,
            direction: PacketDirection::Down,
            address: packet.address,
            data: d.to_vec(),
            kind: match firmware_protocol::wire::Downlink::parse(d) {
                Ok(x) => Cow::Borrowed(x.kind()),
                Err(e) => format!("unknown: {e}").into(),
            },
            fate: PacketFate::Received,
            retries: None,
            rssi_dbm: None,
        });
        (up, down)
    }

    /// Raw bytes broadcast at `now` outside the core's schedule.
    pub fn broadcast(now: Duration, bytes: &[u8], outcome: &LinkOutcome) -> Self {
        BatchedPacket {
            at: now,
            direction: PacketDirection::Up,
            address: None,
            data: bytes.to_vec(),
            kind: match firmware_protocol::wire::Uplink::parse(bytes) {
                Ok(u) => Cow::Borrowed(u.kind()),
                Err(e) => format!("unknown: {e}").into(),
            },
            fate: match outcome {
                LinkOutcome::Error { detail } => PacketFate::Error(detail.clone()),
                LinkOutcome::OverBudget => PacketFate::OverBudget,
                _ => PacketFate::Broadcast,
            },
            retries: None,
            rssi_dbm: None,
        }
    }

    /// The address as formats 1–3 wrote it: `broadcast` or 10 lowercase hex digits.
    pub fn address_name(&self) -> String {
        self.address
            .map_or_else(|| "broadcast".to_string(), |a| hex(&a))
    }

    /// The packet as a format-1 [`PacketRecord`] of radio `radio`.
    pub fn record(&self, radio: &str) -> PacketRecord {
        PacketRecord {
            radio: radio.to_string(),
            direction: self.direction,
            address: self.address_name(),
            bytes_hex: hex(&self.data),
            kind: self.kind.to_string(),
            outcome: self.fate.name().into_owned(),
            retries: self.retries,
            rssi_dbm: self.rssi_dbm,
        }
    }

    /// Encoded after a packet at `previous_ns` (ns of station time).
    fn encode(&self, w: &mut ProtoWriter, previous_ns: u64) {
        w.sint(1, nanos(self.at).wrapping_sub(previous_ns) as i64);
        w.varint(2, u64::from(self.direction == PacketDirection::Down));
        if let Some(a) = &self.address {
            w.bytes(3, a);
        }
        w.bytes(4, &self.data);
        w.string(5, &self.kind);
        w.varint(6, self.fate.number());
        if let PacketFate::Error(detail) = &self.fate {
            w.string(7, detail);
        }
        if let Some(r) = self.retries {
            w.varint(8, u64::from(r));
        }
        if let Some(rssi) = self.rssi_dbm {
            w.sint(9, i64::from(rssi));
        }
    }

    /// Decoded after a packet at `previous_ns`.
    fn decode(data: &[u8], previous_ns: u64) -> Result<Self, String> {
        let mut p = BatchedPacket {
            at: Duration::ZERO,
            direction: PacketDirection::Up,
            address: None,
            data: Vec::new(),
            kind: Cow::Borrowed(""),
            fate: PacketFate::Acked,
            retries: None,
            rssi_dbm: None,
        };
        let mut fate = 0;
        let mut error = String::new();
        for field in ProtoReader::new(data) {
            let (number, value) = field?;
            let varint = |what: &str| value.as_u64().ok_or(format!("{what} is not a varint"));
            match number {
                1 => {
                    let delta = super::proto::unzigzag(varint("delta_ns")?);
                    p.at = Duration::from_nanos(previous_ns.wrapping_add(delta as u64));
                }
                2 => {
                    p.direction = match varint("direction")? {
                        0 => PacketDirection::Up,
                        1 => PacketDirection::Down,
                        d => return Err(format!("direction {d}")),
                    }
                }
                3 => {
                    let a = value.as_bytes().ok_or("address is not bytes")?;
                    p.address = Some(
                        a.try_into()
                            .map_err(|_| format!("address of {} bytes", a.len()))?,
                    );
                }
                4 => p.data = value.as_bytes().ok_or("data is not bytes")?.to_vec(),
                5 => {
                    p.kind = value
                        .as_str()
                        .ok_or("kind is not a string")?
                        .to_string()
                        .into()
                }
                6 => fate = varint("outcome")?,
                7 => error = value.as_str().ok_or("error is not a string")?.to_string(),
                8 => {
                    let r = varint("retries")?;
                    p.retries = Some(u8::try_from(r).map_err(|_| format!("retries {r}"))?);
                }
                9 => {
                    let v = super::proto::unzigzag(varint("rssi_dbm")?);
                    p.rssi_dbm = Some(i16::try_from(v).map_err(|_| format!("rssi_dbm {v}"))?);
                }
                _ => {}
            }
        }
        p.fate = match fate {
            0 => PacketFate::Acked,
            1 => PacketFate::NoAck,
            2 => PacketFate::Broadcast,
            3 => PacketFate::OverBudget,
            4 => PacketFate::Error(error),
            5 => PacketFate::Received,
            f => return Err(format!("outcome {f}")),
        };
        Ok(p)
    }
}

/// `/radio/<name>/packets` (formats 2–4): the packets of one radio over at most
/// [`PACKET_BATCH_PERIOD`], oldest first (one message per packet would cost more in
/// message indexes than the packets themselves).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PacketBatch {
    pub radio: String,
    pub packets: Vec<BatchedPacket>,
}

/// A packet of a format-2 or format-3 batch (JSON).
#[derive(Deserialize)]
struct JsonPacket {
    t: f64,
    direction: PacketDirection,
    address: String,
    /// base64
    data: String,
    kind: String,
    outcome: String,
    #[serde(default)]
    retries: Option<u8>,
    #[serde(default)]
    rssi_dbm: Option<i16>,
}

#[derive(Deserialize)]
struct JsonBatch {
    radio: String,
    packets: Vec<JsonPacket>,
}

impl PacketBatch {
    /// A recorded batch: `protobuf` (format 4) or `json` (formats 2 and 3), as `encoding`
    /// says.
    pub fn decode(encoding: &str, data: &[u8]) -> Result<Self, String> {
        match encoding {
            PROTOBUF => {
                let mut batch = PacketBatch::default();
                for field in ProtoReader::new(data) {
                    let (number, value) = field?;
                    match number {
                        1 => {
                            batch.radio = value
                                .as_str()
                                .ok_or("radio is not a UTF-8 string")?
                                .to_string()
                        }
                        2 => {
                            let previous = batch.packets.last().map_or(0, |p| nanos(p.at));
                            let data = value.as_bytes().ok_or("packets")?;
                            batch.packets.push(BatchedPacket::decode(data, previous)?);
                        }
                        _ => {}
                    }
                }
                Ok(batch)
            }
            JSON => {
                let json: JsonBatch = serde_json::from_slice(data).map_err(|e| e.to_string())?;
                let packets = json
                    .packets
                    .into_iter()
                    .map(|p| {
                        let address = match p.address.as_str() {
                            "broadcast" => None,
                            hex => Some(
                                hex_decode(hex)
                                    .try_into()
                                    .map_err(|_| format!("address `{hex}`"))?,
                            ),
                        };
                        Ok(BatchedPacket {
                            at: crate::model::saturating_secs(p.t),
                            direction: p.direction,
                            address,
                            data: base64_decode(&p.data)
                                .ok_or_else(|| format!("packet bytes `{}` not base64", p.data))?,
                            kind: p.kind.into(),
                            fate: PacketFate::parse(&p.outcome),
                            retries: p.retries,
                            rssi_dbm: p.rssi_dbm,
                        })
                    })
                    .collect::<Result<_, String>>()?;
                Ok(PacketBatch {
                    radio: json.radio,
                    packets,
                })
            }
            other => Err(format!("packet batches encoded as `{other}`")),
        }
    }

    /// The packets as format-1 [`PacketRecord`]s with their times.
    pub fn records(&self) -> Vec<(Duration, PacketRecord)> {
        self.packets
            .iter()
            .map(|p| (p.at, p.record(&self.radio)))
            .collect()
    }
}

/// `at` in whole nanoseconds (saturating, about 584 years).
fn nanos(at: Duration) -> u64 {
    u64::try_from(at.as_nanos()).unwrap_or(u64::MAX)
}

/// The `FileDescriptorSet` of `flockd.PacketBatch` (see the module docs).
pub fn packet_file_set() -> FileSet {
    use FieldType::{Bytes, Sint32, Sint64, String as Str, Uint32};
    let packet = vec![
        scalar("delta_ns", 1, Sint64),
        enumeration("direction", 2, ".flockd.RadioPacket.Direction"),
        scalar("address", 3, Bytes),
        scalar("data", 4, Bytes),
        scalar("kind", 5, Str),
        enumeration("outcome", 6, ".flockd.RadioPacket.Outcome"),
        scalar("error", 7, Str),
        scalar("retries", 8, Uint32),
        scalar("rssi_dbm", 9, Sint32),
    ];
    FileSet {
        files: vec![ProtoFile {
            name: "flockd/PacketBatch.proto",
            package: "flockd",
            syntax: "proto2",
            dependencies: Vec::new(),
            messages: vec![
                ProtoMessage {
                    name: "PacketBatch",
                    fields: vec![
                        scalar("radio", 1, Str),
                        repeated("packets", 2, ".flockd.RadioPacket"),
                    ],
                    enums: Vec::new(),
                },
                ProtoMessage {
                    name: "RadioPacket",
                    fields: packet,
                    enums: vec![
                        ProtoEnum {
                            name: "Direction",
                            values: &[("UP", 0), ("DOWN", 1)],
                        },
                        ProtoEnum {
                            name: "Outcome",
                            values: &FATES,
                        },
                    ],
                },
            ],
        }],
    }
}

impl RecordMessage for PacketBatch {
    const SCHEMA_NAME: &'static str = SCHEMA_NAME;
    const MESSAGE_ENCODING: &'static str = PROTOBUF;
    const SCHEMA_ENCODING: &'static str = PROTOBUF;
    fn schema_data() -> Vec<u8> {
        packet_file_set().encode()
    }
    fn encode(&self) -> Result<Vec<u8>, String> {
        let mut w = ProtoWriter::new();
        w.string(1, &self.radio);
        let mut previous = 0;
        for p in &self.packets {
            w.message(2, |m| p.encode(m, previous));
            previous = nanos(p.at);
        }
        Ok(w.into_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn batch() -> PacketBatch {
        let packet = |at_us: u64, fate: PacketFate| BatchedPacket {
            at: Duration::from_micros(at_us),
            direction: PacketDirection::Up,
            address: Some([0xe7, 0xe7, 0xe7, 0xe7, 0x01]),
            data: vec![0x70, 1, 2, 3, 0xff],
            kind: Cow::Borrowed("full_state"),
            fate,
            retries: None,
            rssi_dbm: None,
        };
        PacketBatch {
            radio: "radio0".into(),
            packets: vec![
                BatchedPacket {
                    retries: Some(3),
                    rssi_dbm: Some(-47),
                    ..packet(1_001, PacketFate::Acked)
                },
                BatchedPacket {
                    direction: PacketDirection::Down,
                    kind: "unknown: short".to_string().into(),
                    data: Vec::new(),
                    ..packet(1_001, PacketFate::Received)
                },
                packet(2_000, PacketFate::NoAck),
                BatchedPacket {
                    address: None,
                    ..packet(2_500, PacketFate::Broadcast)
                },
                packet(3_000, PacketFate::OverBudget),
                // Out of order: the difference is negative.
                packet(2_999, PacketFate::NoAck),
                packet(4_000, PacketFate::Error("device gone".into())),
            ],
        }
    }

    #[test]
    fn batches_round_trip_exactly() {
        let b = batch();
        let bytes = b.encode().unwrap();
        assert_eq!(PacketBatch::decode(PROTOBUF, &bytes).unwrap(), b);
        let records = b.records();
        assert_eq!(records[0].1.address, "e7e7e7e701");
        assert_eq!(records[0].1.bytes_hex, "70010203ff");
        assert_eq!(records[3].1.address, "broadcast");
        assert_eq!(records[6].1.outcome, "error: device gone");
        for cut in 1..bytes.len() {
            // Never a panic; a cut inside a packet is an error.
            let _ = PacketBatch::decode(PROTOBUF, &bytes[..cut]);
        }
        assert!(PacketBatch::decode(PROTOBUF, &bytes[..bytes.len() - 2]).is_err());
        assert!(PacketBatch::decode("cbor", &bytes).is_err());
    }

    #[test]
    fn json_batches_of_formats_two_and_three_still_read() {
        let json = br#"{"radio":"radio0","packets":[
            {"t":0.001,"direction":"up","address":"e7e7e7e701","data":"cAECA/8=",
             "kind":"full_state","outcome":"acked","retries":3,"rssi_dbm":-47},
            {"t":0.004,"direction":"up","address":"broadcast","data":"cAECA/8=",
             "kind":"full_state","outcome":"error: device gone"}]}"#;
        let b = PacketBatch::decode(JSON, json).unwrap();
        assert_eq!(b.packets[0].at, Duration::from_millis(1));
        assert_eq!(b.packets[0].data, [0x70, 1, 2, 3, 0xff]);
        assert_eq!(b.packets[0].address, Some([0xe7, 0xe7, 0xe7, 0xe7, 0x01]));
        assert_eq!(b.packets[0].retries, Some(3));
        assert_eq!(b.packets[1].address, None);
        assert_eq!(b.packets[1].fate, PacketFate::Error("device gone".into()));
        let bad = br#"{"radio":"r","packets":[{"t":0,"direction":"up","address":"e7",
            "data":"cA==","kind":"k","outcome":"acked"}]}"#;
        assert!(PacketBatch::decode(JSON, bad).is_err());
    }
}
