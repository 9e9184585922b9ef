//! The station core's inputs as recorded on `/station/inputs`: in format 4 batches of the
//! steps of [`INPUTS_BATCH_PERIOD`] ([`InputsBatch`]), `flockd.StationInputsBatch` in
//! protobuf; in formats 1–3 one JSON [`InputsMessage`] per step.
//!
//! Contract: [`InputsBatch`]'s [`RecordMessage::encode`] and [`InputsBatch::decode`]
//! round-trip every step exactly: its time in whole nanoseconds of station time (stored as
//! the difference from the previous step's, so that it compresses; `t` is that time in
//! seconds, as the driver computes it), each packet outcome (packet id as the difference
//! from the previous outcome's, result, retries, the ack's downlink bytes, a transport
//! error's text), the number of its mocap frames on `/mocap/frames`, the plan requests it
//! answered, and its operator commands and swarm messages (rare: JSON text, as formats 1–3
//! wrote them). A batch holds no mocap frames and no plan answers (replay computes them);
//! [`InputsBatch::push`] takes the [`InputsMessage::without_frames`] of a step. A batch is
//! written after the last of its steps once the first is [`INPUTS_BATCH_PERIOD`] old, and
//! when the recording ends; a step's mocap frames are on `/mocap/frames` before the batch,
//! in step order. One message per step (formats 1–3) cost more in MCAP record headers and
//! message indexes than the steps themselves. The schema ([`inputs_file_set`]) is proto2:
//!
//! ```text
//! message StationInputsBatch {
//!   repeated StationStep steps = 1;           // oldest first
//! }
//! message StationStep {
//!   optional sint64 delta_ns = 1;             // station time of the step minus the
//!                                             // previous step's (the first's: minus 0)
//!   repeated LinkOutcome outcomes = 2;
//!   optional uint32 mocap_frames = 3;         // frames of the step on /mocap/frames
//!   repeated uint64 plan_answers = 4;         // plan requests answered in the step
//!   optional string commands_json = 5;        // operator commands (JSON array), if any
//!   optional string swarm_json = 6;           // swarm messages received (JSON array), if any
//! }
//! message LinkOutcome {
//!   enum Outcome { ACKED = 0; NO_ACK = 1; BROADCAST = 2; OVER_BUDGET = 3; ERROR = 4; }
//!   optional sint64 packet_delta = 1;         // packet id minus the previous outcome's in
//!                                             // the batch (the first's: minus 0)
//!   optional Outcome outcome = 2;
//!   optional uint32 retries = 3;              // ACKED
//!   optional bytes downlink = 4;              // ACKED with downlink bytes
//!   optional string error = 5;                // ERROR: the transport's message
//! }
//! ```

use std::time::Duration;

use super::messages::InputsMessage;
use super::proto::{
    enumeration, repeated, scalar, unzigzag, FieldType, FileSet, ProtoEnum, ProtoFile,
    ProtoMessage, ProtoReader, ProtoWriter,
};
use super::schema::{RecordMessage, JSON, PROTOBUF};
use crate::station::io::{LinkOutcome, PacketOutcome, StationInputs};

/// How long `/station/inputs` gathers steps into one [`InputsBatch`] (format 4), of `now`.
pub const INPUTS_BATCH_PERIOD: Duration = Duration::from_millis(100);

/// The schema name of recorded input batches.
pub const SCHEMA_NAME: &str = "flockd.StationInputsBatch";

/// `/station/inputs` of format 4: the inputs of consecutive steps, oldest first (see the
/// module docs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InputsBatch {
    /// Station time of each step, whole ns.
    pub steps_ns: Vec<u64>,
    pub steps: Vec<InputsMessage>,
}

/// `at` in whole nanoseconds (saturating, about 584 years).
fn nanos(at: Duration) -> u64 {
    u64::try_from(at.as_nanos()).unwrap_or(u64::MAX)
}

const OUTCOMES: [(&str, i32); 5] = [
    ("ACKED", 0),
    ("NO_ACK", 1),
    ("BROADCAST", 2),
    ("OVER_BUDGET", 3),
    ("ERROR", 4),
];

impl InputsBatch {
    /// Add the inputs of a step at `now`.
    pub fn push(&mut self, now: Duration, step: InputsMessage) {
        self.steps_ns.push(nanos(now));
        self.steps.push(step);
    }

    /// The steps of a recorded `/station/inputs` message logged at `now`, each with its
    /// time: a batch (`protobuf`, format 4) or one step at `now` (`json`, formats 1–3), as
    /// `encoding` says.
    pub fn decode(
        encoding: &str,
        now: Duration,
        data: &[u8],
    ) -> Result<Vec<(Duration, InputsMessage)>, String> {
        match encoding {
            JSON => serde_json::from_slice::<InputsMessage>(data)
                .map(|m| vec![(now, m)])
                .map_err(|e| e.to_string()),
            PROTOBUF => {
                let mut steps = Vec::new();
                let mut previous = 0u64;
                for field in ProtoReader::new(data) {
                    let (number, value) = field?;
                    if number == 1 {
                        let body = value.as_bytes().ok_or("steps is not a message")?;
                        let (at, step) = decode_step(body, previous)?;
                        previous = at;
                        steps.push((Duration::from_nanos(at), step));
                    }
                }
                Ok(steps)
            }
            other => Err(format!("station inputs encoded as `{other}`")),
        }
    }
}

fn encode_step(w: &mut ProtoWriter, at_ns: u64, previous_ns: u64, step: &InputsMessage) {
    w.sint(1, at_ns.wrapping_sub(previous_ns) as i64);
    let mut previous_id = 0u64;
    for o in &step.inputs.outcomes {
        w.message(2, |m| {
            m.sint(1, o.packet_id.wrapping_sub(previous_id) as i64);
            match &o.outcome {
                LinkOutcome::Acked { retries, downlink } => {
                    m.varint(2, 0);
                    m.varint(3, u64::from(*retries));
                    if let Some(d) = downlink {
                        m.bytes(4, d);
                    }
                }
                LinkOutcome::NoAck => m.varint(2, 1),
                LinkOutcome::Broadcast => m.varint(2, 2),
                LinkOutcome::OverBudget => m.varint(2, 3),
                LinkOutcome::Error { detail } => {
                    m.varint(2, 4);
                    m.string(5, detail);
                }
            }
        });
        previous_id = o.packet_id;
    }
    if let Some(n) = step.mocap_frames {
        w.varint(3, u64::from(n));
    }
    for &request in &step.plan_answers {
        w.varint(4, request);
    }
    // Vectors of plain enums and structs: serializing them cannot fail.
    if !step.inputs.commands.is_empty() {
        w.string(
            5,
            &serde_json::to_string(&step.inputs.commands).unwrap_or_default(),
        );
    }
    if !step.inputs.swarm.is_empty() {
        w.string(
            6,
            &serde_json::to_string(&step.inputs.swarm).unwrap_or_default(),
        );
    }
}

/// A step and its time (ns) after a step at `previous_ns`.
fn decode_step(data: &[u8], previous_ns: u64) -> Result<(u64, InputsMessage), String> {
    let mut at = previous_ns;
    let mut inputs = StationInputs::default();
    let mut mocap_frames = None;
    let mut plan_answers = Vec::new();
    for field in ProtoReader::new(data) {
        let (number, value) = field?;
        let varint = |what: &str| value.as_u64().ok_or(format!("{what} is not a varint"));
        let text = |what: &str| {
            value
                .as_str()
                .ok_or(format!("{what} is not a UTF-8 string"))
        };
        match number {
            1 => at = previous_ns.wrapping_add(unzigzag(varint("delta_ns")?) as u64),
            2 => {
                let previous_id = inputs.outcomes.last().map_or(0, |o| o.packet_id);
                let body = value.as_bytes().ok_or("outcomes is not a message")?;
                inputs.outcomes.push(decode_outcome(body, previous_id)?);
            }
            3 => {
                let n = varint("mocap_frames")?;
                mocap_frames = Some(u32::try_from(n).map_err(|_| format!("mocap_frames {n}"))?);
            }
            4 => plan_answers.push(varint("plan_answers")?),
            5 => {
                inputs.commands = serde_json::from_str(text("commands_json")?)
                    .map_err(|e| format!("commands_json: {e}"))?
            }
            6 => {
                inputs.swarm = serde_json::from_str(text("swarm_json")?)
                    .map_err(|e| format!("swarm_json: {e}"))?
            }
            _ => {}
        }
    }
    let step = InputsMessage {
        t: Duration::from_nanos(at).as_secs_f64(),
        inputs,
        mocap_frames,
        plan_answers,
    };
    Ok((at, step))
}

fn decode_outcome(data: &[u8], previous_id: u64) -> Result<PacketOutcome, String> {
    let mut packet_id = previous_id;
    let mut outcome = 0;
    let mut retries = 0u8;
    let mut downlink = None;
    let mut error = String::new();
    for field in ProtoReader::new(data) {
        let (number, value) = field?;
        let varint = |what: &str| value.as_u64().ok_or(format!("{what} is not a varint"));
        match number {
            1 => packet_id = previous_id.wrapping_add(unzigzag(varint("packet_delta")?) as u64),
            2 => outcome = varint("outcome")?,
            3 => {
                let r = varint("retries")?;
                retries = u8::try_from(r).map_err(|_| format!("retries {r}"))?;
            }
            4 => downlink = Some(value.as_bytes().ok_or("downlink is not bytes")?.to_vec()),
            5 => {
                error = value
                    .as_str()
                    .ok_or("error is not a UTF-8 string")?
                    .to_string()
            }
            _ => {}
        }
    }
    let outcome = match outcome {
        0 => LinkOutcome::Acked { retries, downlink },
        1 => LinkOutcome::NoAck,
        2 => LinkOutcome::Broadcast,
        3 => LinkOutcome::OverBudget,
        4 => LinkOutcome::Error { detail: error },
        o => return Err(format!("outcome {o}")),
    };
    Ok(PacketOutcome { packet_id, outcome })
}

/// The `FileDescriptorSet` of `flockd.StationInputsBatch` (see the module docs).
pub fn inputs_file_set() -> FileSet {
    use FieldType::{Bytes, Sint64, String as Str, Uint32, Uint64};
    let step = vec![
        scalar("delta_ns", 1, Sint64),
        repeated("outcomes", 2, ".flockd.LinkOutcome"),
        scalar("mocap_frames", 3, Uint32),
        super::proto::ProtoField {
            label: super::proto::Label::Repeated,
            ..scalar("plan_answers", 4, Uint64)
        },
        scalar("commands_json", 5, Str),
        scalar("swarm_json", 6, Str),
    ];
    let outcome = vec![
        scalar("packet_delta", 1, Sint64),
        enumeration("outcome", 2, ".flockd.LinkOutcome.Outcome"),
        scalar("retries", 3, Uint32),
        scalar("downlink", 4, Bytes),
        scalar("error", 5, Str),
    ];
    FileSet {
        files: vec![ProtoFile {
            name: "flockd/StationInputsBatch.proto",
            package: "flockd",
            syntax: "proto2",
            dependencies: Vec::new(),
            messages: vec![
                ProtoMessage {
                    name: "StationInputsBatch",
                    fields: vec![repeated("steps", 1, ".flockd.StationStep")],
                    enums: Vec::new(),
                },
                ProtoMessage {
                    name: "StationStep",
                    fields: step,
                    enums: Vec::new(),
                },
                ProtoMessage {
                    name: "LinkOutcome",
                    fields: outcome,
                    enums: vec![ProtoEnum {
                        name: "Outcome",
                        values: &OUTCOMES,
                    }],
                },
            ],
        }],
    }
}

impl RecordMessage for InputsBatch {
    const SCHEMA_NAME: &'static str = SCHEMA_NAME;
    const MESSAGE_ENCODING: &'static str = PROTOBUF;
    const SCHEMA_ENCODING: &'static str = PROTOBUF;
    fn schema_data() -> Vec<u8> {
        inputs_file_set().encode()
    }
    fn encode(&self) -> Result<Vec<u8>, String> {
        if self.steps_ns.len() != self.steps.len() {
            return Err(format!(
                "{} step times for {} steps",
                self.steps_ns.len(),
                self.steps.len()
            ));
        }
        let mut w = ProtoWriter::new();
        let mut previous = 0;
        for (&at, step) in self.steps_ns.iter().zip(&self.steps) {
            w.message(1, |m| encode_step(m, at, previous, step));
            previous = at;
        }
        Ok(w.into_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::station::OperatorCommand;

    #[test]
    fn batches_round_trip_every_outcome_and_step_exactly() {
        let outcome = |packet_id, outcome| PacketOutcome { packet_id, outcome };
        let mut batch = InputsBatch::default();
        let first = StationInputs {
            outcomes: vec![
                outcome(7, LinkOutcome::NoAck),
                outcome(
                    9,
                    LinkOutcome::Acked {
                        retries: 3,
                        downlink: Some(vec![213, 0, 12]),
                    },
                ),
                outcome(
                    4,
                    LinkOutcome::Acked {
                        retries: 0,
                        downlink: Some(Vec::new()),
                    },
                ),
                outcome(5, LinkOutcome::Broadcast),
                outcome(u64::MAX, LinkOutcome::OverBudget),
                outcome(
                    0,
                    LinkOutcome::Error {
                        detail: "device gone".into(),
                    },
                ),
            ],
            commands: vec![OperatorCommand::Status],
            ..Default::default()
        };
        let mut step =
            InputsMessage::without_frames(Duration::from_millis(1).as_secs_f64(), &first);
        step.plan_answers = vec![3, 1];
        batch.push(Duration::from_millis(1), step);
        batch.push(
            Duration::from_nanos(1_000_000_007),
            InputsMessage::without_frames(
                Duration::from_nanos(1_000_000_007).as_secs_f64(),
                &StationInputs::default(),
            ),
        );
        let data = batch.encode().unwrap();
        let steps = InputsBatch::decode(PROTOBUF, Duration::ZERO, &data).unwrap();
        let expected: Vec<(Duration, InputsMessage)> = batch
            .steps_ns
            .iter()
            .map(|&ns| Duration::from_nanos(ns))
            .zip(batch.steps.iter().cloned())
            .collect();
        assert_eq!(steps, expected);
    }

    #[test]
    fn formats_1_to_3_read_as_one_step_at_the_message_time() {
        let step = InputsMessage::without_frames(0.5, &StationInputs::default());
        let data = serde_json::to_vec(&step).unwrap();
        let now = Duration::from_millis(500);
        assert_eq!(
            InputsBatch::decode(JSON, now, &data).unwrap(),
            vec![(now, step)]
        );
        assert!(InputsBatch::decode("cbor", now, &data).is_err());
    }

    #[test]
    fn damaged_batches_are_errors_not_panics() {
        let mut batch = InputsBatch::default();
        batch.push(
            Duration::from_millis(2),
            InputsMessage::without_frames(
                0.002,
                &StationInputs {
                    outcomes: vec![PacketOutcome {
                        packet_id: 1,
                        outcome: LinkOutcome::NoAck,
                    }],
                    ..Default::default()
                },
            ),
        );
        let data = batch.encode().unwrap();
        for cut in 0..data.len() {
            let _ = InputsBatch::decode(PROTOBUF, Duration::ZERO, &data[..cut]);
        }
    }
}
