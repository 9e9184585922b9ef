//! Streaming a recording into a [`ReportModel`]: the only part of the report that reads
//! the file.
//!
//! Contract ([`read_recording`]): the file is walked once with [`RecordingStream`] (bounded
//! memory, CRCs checked); each message the report uses is decoded into a light view of its
//! type (packet bytes and unused fields are skipped) and fed to [`ReportBuilder`].
//! `/station/events` are decoded in full only for the kinds the report shows. A corrupt
//! file, a file without a run header and a message that does not decode as its topic's
//! type are errors naming the file and the byte offset; a torn tail is not (the model
//! records it, [`RecordingState::Torn`]).

use std::path::Path;

use serde::Deserialize;

use crate::record::foxglove::LogFields;
use crate::record::view::{self, DroneStatusMessage, FlockMetricsMessage};
use crate::record::{
    topics, PacketDirection, PacketRecord, RadioStatsMessage, RecordError, RecordedMessage,
    RecordingEnd, RecordingStream, RunInfo,
};
use crate::station::io::StationEvent;

use super::build::{BodyView, PacketView, ReportBuilder};
use super::error::ReportError;
use super::model::{RecordingState, ReportModel};

/// The `event` tag of a station event (the rest is skipped unless the report uses it).
#[derive(Deserialize)]
struct EventTag<'a> {
    #[serde(borrow)]
    event: std::borrow::Cow<'a, str>,
}

/// Planner time of a period, when the recording has it (`plan_step_ms`: the wall time of
/// the station step that planned the period, as the driver measured it).
#[derive(Deserialize)]
struct PlannerTime {
    #[serde(
        default,
        alias = "plan_step_ms",
        alias = "plan_time_ms",
        alias = "planning_time_ms"
    )]
    planner_time_ms: Option<f64>,
    #[serde(default, alias = "plan_time_s", alias = "planning_time_s")]
    planner_time_s: Option<f64>,
}

impl PlannerTime {
    fn ms(&self) -> Option<f64> {
        self.planner_time_ms
            .or(self.planner_time_s.map(|s| s * 1e3))
    }
}

#[derive(Deserialize)]
struct BatchView<'a> {
    #[serde(borrow)]
    radio: std::borrow::Cow<'a, str>,
    #[serde(borrow)]
    packets: Vec<BatchedPacketView<'a>>,
}

#[derive(Deserialize)]
struct BatchedPacketView<'a> {
    t: f64,
    direction: PacketDirection,
    #[serde(borrow)]
    address: std::borrow::Cow<'a, str>,
    #[serde(borrow)]
    kind: std::borrow::Cow<'a, str>,
    #[serde(borrow)]
    outcome: std::borrow::Cow<'a, str>,
    #[serde(default)]
    retries: Option<u8>,
    #[serde(default)]
    rssi_dbm: Option<i16>,
}

impl BatchedPacketView<'_> {
    fn view(&self) -> PacketView<'_> {
        PacketView {
            t: self.t,
            uplink: self.direction == PacketDirection::Up,
            address: &self.address,
            kind: &self.kind,
            outcome: &self.outcome,
            retries: self.retries,
            rssi_dbm: self.rssi_dbm,
        }
    }
}

#[derive(Deserialize)]
struct FrameView<'a> {
    #[serde(borrow)]
    bodies: Vec<BodyJson<'a>>,
}

#[derive(Deserialize)]
struct BodyJson<'a> {
    #[serde(borrow)]
    name: std::borrow::Cow<'a, str>,
    /// `null` components are NaN poses (rejected by the station, skipped here).
    position: [Option<f64>; 3],
    tracked: bool,
}

impl BodyJson<'_> {
    fn view(&self) -> BodyView<'_> {
        BodyView {
            name: &self.name,
            position: self.position.map(|c| c.unwrap_or(f64::NAN)),
            tracked: self.tracked,
        }
    }
}

/// Format 1: the frames inside `/station/inputs`.
#[derive(Deserialize)]
struct InputsView<'a> {
    t: f64,
    #[serde(borrow)]
    inputs: InputsFrames<'a>,
}

#[derive(Deserialize)]
struct InputsFrames<'a> {
    #[serde(borrow, default)]
    mocap: Vec<FrameView<'a>>,
}

#[derive(Deserialize)]
struct LogView<'a> {
    level: u8,
    #[serde(borrow)]
    name: std::borrow::Cow<'a, str>,
    #[serde(borrow)]
    message: std::borrow::Cow<'a, str>,
}

/// The event kinds the report uses.
const EVENTS_USED: [&str; 5] = [
    "swarm_phase",
    "drone_phase",
    "failsafe",
    "mocap_rejected",
    "link_stats",
];

fn decode<'a, T: Deserialize<'a>>(m: &'a RecordedMessage) -> Result<T, RecordError> {
    serde_json::from_slice(&m.data).map_err(|e| RecordError::Decode {
        topic: m.topic.to_string(),
        sequence: m.sequence,
        offset: m.offset,
        detail: e.to_string(),
    })
}

fn is_drone_status(topic: &str) -> bool {
    topic.starts_with("/drones/") && topic.ends_with("/status")
}

/// Feed one message to the builder.
fn feed(b: &mut ReportBuilder, m: &RecordedMessage, format: u32) -> Result<(), RecordError> {
    let topic = &*m.topic;
    let now = m.now.as_secs_f64();
    b.on_time(now);
    if topic == topics::STATION_EVENTS {
        let tag: EventTag = decode(m)?;
        let used = EVENTS_USED.contains(&&*tag.event) || (tag.event == "plan" && b.wants_plans());
        if used {
            b.on_event(&decode::<StationEvent>(m)?);
        }
    } else if topic == view::topics::FLOCK_METRICS {
        let metrics: FlockMetricsMessage = decode(m)?;
        let planner: PlannerTime = decode(m)?;
        b.on_metrics(&metrics, planner.ms());
    } else if is_drone_status(topic) {
        b.on_status(&decode::<DroneStatusMessage>(m)?);
    } else if topic == topics::MOCAP_FRAMES && format >= 3 {
        let frame = m.decode_frame()?;
        b.on_frame(
            now,
            frame.bodies.iter().map(|body| BodyView {
                name: &body.name,
                position: [body.position.x, body.position.y, body.position.z],
                tracked: body.tracked,
            }),
        );
    } else if topic == topics::MOCAP_FRAMES {
        let frame: FrameView = decode(m)?;
        b.on_frame(now, frame.bodies.iter().map(BodyJson::view));
    } else if topic == topics::STATION_INPUTS && format < 2 {
        let inputs: InputsView = decode(m)?;
        for frame in &inputs.inputs.mocap {
            b.on_frame(inputs.t, frame.bodies.iter().map(BodyJson::view));
        }
    } else if topic.starts_with("/radio/") && topic.ends_with("/packets") {
        if format >= 4 {
            let batch = m.decode_packet_batch()?;
            let named: Vec<(String, std::borrow::Cow<'static, str>)> = batch
                .packets
                .iter()
                .map(|p| (p.address_name(), p.fate.name()))
                .collect();
            b.on_packets(
                &batch.radio,
                batch
                    .packets
                    .iter()
                    .zip(&named)
                    .map(|(p, (address, outcome))| PacketView {
                        t: p.at.as_secs_f64(),
                        uplink: p.direction == PacketDirection::Up,
                        address,
                        kind: &p.kind,
                        outcome,
                        retries: p.retries,
                        rssi_dbm: p.rssi_dbm,
                    }),
            );
        } else if format >= 2 {
            // Formats 2 and 3: JSON, the bytes (unused here) in base64.
            let batch: BatchView = decode(m)?;
            b.on_packets(
                &batch.radio,
                batch.packets.iter().map(BatchedPacketView::view),
            );
        } else {
            // Format 1: one packet per message, at the message's time.
            let p: PacketRecord = decode(m)?;
            let packet = BatchedPacketView {
                t: now,
                direction: p.direction,
                address: (&p.address).into(),
                kind: (&p.kind).into(),
                outcome: (&p.outcome).into(),
                retries: p.retries,
                rssi_dbm: p.rssi_dbm,
            };
            b.on_packets(&p.radio, std::iter::once(packet.view()));
        }
    } else if topic.starts_with("/radio/") && topic.ends_with("/stats") {
        b.on_radio_stats(&decode::<RadioStatsMessage>(m)?);
    } else if topic == view::topics::LOG && format >= 3 {
        // Format 3 writes Foxglove's well-known types in protobuf.
        let log = LogFields::decode(&m.data).map_err(|detail| RecordError::Decode {
            topic: m.topic.to_string(),
            sequence: m.sequence,
            offset: m.offset,
            detail,
        })?;
        b.on_log(now, log.level, &log.name, &log.message);
    } else if topic == view::topics::LOG {
        let log: LogView = decode(m)?;
        b.on_log(now, log.level, &log.name, &log.message);
    }
    Ok(())
}

/// Read the recording at `path` into a report model (see the module docs).
pub fn read_recording(path: &Path) -> Result<ReportModel, ReportError> {
    let mut stream = RecordingStream::open(path)?;
    let mut builder: Option<(ReportBuilder, u32)> = None;
    let message_error = |source| ReportError::Message {
        path: path.to_path_buf(),
        source,
    };
    for m in stream.by_ref() {
        match &mut builder {
            Some((b, format)) => feed(b, &m, *format).map_err(message_error)?,
            None if &*m.topic == topics::RUN => {
                let run: RunInfo = decode(&m).map_err(message_error)?;
                let format = run.recording_format;
                builder = Some((ReportBuilder::new(&run), format));
            }
            // Messages before the run header (not written by flockd) are skipped.
            None => {}
        }
    }
    let state = match stream.end() {
        Some(end @ RecordingEnd::Corrupt { .. }) => {
            return Err(RecordError::Corrupt {
                path: path.to_path_buf(),
                end: Box::new(end.clone()),
            }
            .into())
        }
        Some(end @ RecordingEnd::Torn { .. }) => RecordingState::Torn(end.to_string()),
        _ => RecordingState::Complete,
    };
    let (b, _) = builder.ok_or_else(|| RecordError::MissingRunInfo {
        path: path.to_path_buf(),
        topic: topics::RUN.into(),
    })?;
    Ok(b.finish(state))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planner_time_is_read_when_a_metrics_message_has_it() {
        let read = |json: &str| serde_json::from_str::<PlannerTime>(json).unwrap().ms();
        assert_eq!(read(r#"{"t": 1.0, "plan_step_ms": 12.5}"#), Some(12.5));
        assert_eq!(read(r#"{"t": 1.0, "plan_step_ms": null}"#), None);
        assert_eq!(read(r#"{"planner_time_s": 0.002}"#), Some(2.0));
        assert_eq!(read(r#"{"t": 1.0, "period": 3}"#), None);
    }
}
