//! Recording round trip, Foxglove-compatible fields, and torn files.

use std::time::Duration;

use flockd::config::FlockdConfig;
use flockd::mocap::{BodySample, MocapFrame};
use flockd::model::{Quat, Vec3};
use flockd::record::{
    topics, PacketDirection, PacketRecord, PosesInFrame, Recorder, RecordingEnd, RecordingReader,
};

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Custom {
    step: u32,
    value: f64,
    tag: Option<String>,
}

impl flockd::record::RecordSchema for Custom {
    const SCHEMA_NAME: &'static str = "test.Custom";
    fn json_schema() -> serde_json::Value {
        serde_json::json!({"type": "object", "title": "test.Custom", "properties": {
            "step": {"type": "integer"}, "value": {"type": "number"},
            "tag": {"type": ["string", "null"]}}})
    }
}

fn frame(i: u64) -> MocapFrame {
    MocapFrame {
        frame_number: i,
        source_time_s: Some(i as f64 * 0.01),
        received_at: Duration::from_millis(10 * i),
        bodies: vec![
            BodySample {
                name: "cf1".into(),
                id: Some(1),
                position: Vec3::new(0.1 * i as f64, 0.0, 1.0),
                orientation: Some(Quat::from_euler_angles(0.0, 0.0, 0.1)),
                tracked: true,
            },
            BodySample {
                name: "cf2".into(),
                id: None,
                position: Vec3::new(1.0, 0.5, 1.0),
                orientation: None,
                tracked: true,
            },
        ],
    }
}

/// Writes a small recording: 200 frames + poses + packets + a custom topic.
fn write_sample(path: &std::path::Path) -> (FlockdConfig, Vec<MocapFrame>) {
    let config = FlockdConfig::default_config().unwrap();
    let mut rec = Recorder::create_with(
        path,
        &config,
        "test",
        "configs/default.toml",
        1_700_000_000_000_000_000,
    )
    .unwrap();
    let mut frames = Vec::new();
    for i in 0..200u64 {
        let now = Duration::from_millis(10 * i);
        let f = frame(i);
        rec.write_typed(topics::MOCAP_FRAMES, now, &f).unwrap();
        rec.write_typed(
            topics::MOCAP_POSES,
            now,
            &PosesInFrame::from_mocap_frame(&f, rec.unix_ns_at(now)),
        )
        .unwrap();
        rec.write_typed(
            &topics::radio_packets("radio0"),
            now,
            &PacketRecord {
                radio: "radio0".into(),
                direction: PacketDirection::Up,
                address: "e7e7e7e701".into(),
                bytes_hex: "ff".into(),
                kind: "null".into(),
                outcome: "acked".into(),
                retries: Some(0),
                rssi_dbm: None,
            },
        )
        .unwrap();
        rec.write_typed(
            "/test/custom",
            now,
            &Custom {
                step: i as u32,
                value: i as f64 / 3.0,
                tag: (i % 2 == 0).then(|| "even".into()),
            },
        )
        .unwrap();
        frames.push(f);
    }
    rec.finish().unwrap();
    (config, frames)
}

#[test]
fn round_trip_keeps_every_message() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let (config, frames) = write_sample(&path);
    let reader = RecordingReader::open(&path).unwrap();
    assert!(reader.is_complete(), "{}", reader.end());
    let run = reader.require_run_info().unwrap();
    assert_eq!(run.driver, "test");
    let again = FlockdConfig::from_toml_str(&run.config_toml, "recorded").unwrap();
    assert_eq!(again, config);

    let read: Vec<(Duration, MocapFrame)> = reader.mocap_frames().unwrap();
    assert_eq!(read.len(), frames.len());
    for (i, ((now, f), orig)) in read.iter().zip(&frames).enumerate() {
        assert_eq!(*now, Duration::from_millis(10 * i as u64));
        assert_eq!(f, orig);
    }
    let custom: Vec<(Duration, Custom)> = reader.decode_all("/test/custom").unwrap();
    assert_eq!(custom.len(), 200);
    assert_eq!(custom[7].1.value, 7.0 / 3.0);
    assert_eq!(custom[8].1.tag.as_deref(), Some("even"));
    // Sequences count per channel.
    let seqs: Vec<u32> = reader
        .messages_on("/test/custom")
        .map(|m| m.sequence)
        .collect();
    assert_eq!(seqs, (0..200).collect::<Vec<_>>());
}

#[test]
fn channels_declare_their_encodings_and_schemas() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    write_sample(&path);
    let reader = RecordingReader::open(&path).unwrap();
    // Mocap frames are protobuf, with their FileDescriptorSet (decoded in common::proto_json).
    let frames = reader.channel(topics::MOCAP_FRAMES).unwrap();
    assert_eq!(
        (
            frames.message_encoding.as_str(),
            frames.schema_encoding.as_str()
        ),
        ("protobuf", "protobuf")
    );
    assert_eq!(frames.schema_name, "flockd.MocapFrame");
    let frame = crate::common::proto_json::Descriptors::parse(&frames.schema).decode(
        "flockd.MocapFrame",
        &reader
            .messages_on(topics::MOCAP_FRAMES)
            .nth(5)
            .unwrap()
            .data,
    );
    assert_eq!(frame["frame_number"], 5, "{frame}");
    // 0.5, 0, 1: float32 values exactly, so written as floats (doubles stay empty).
    assert_eq!(
        frame["bodies"][0]["position_f32"].as_array().unwrap().len(),
        3
    );
    assert_eq!(frame["bodies"][0]["position"].as_array().unwrap().len(), 0);
    for c in reader
        .channels()
        .filter(|c| c.topic != topics::MOCAP_FRAMES)
    {
        assert_eq!(c.message_encoding, "json", "{}", c.topic);
        assert_eq!(c.schema_encoding, "jsonschema", "{}", c.topic);
        let schema: serde_json::Value = serde_json::from_slice(&c.schema).unwrap();
        assert_eq!(schema["type"], "object", "{}", c.topic);
    }
    let poses = reader.channel(topics::MOCAP_POSES).unwrap();
    assert_eq!(poses.schema_name, "foxglove.PosesInFrame");
    let schema: serde_json::Value = serde_json::from_slice(&poses.schema).unwrap();
    for field in ["timestamp", "frame_id", "poses"] {
        assert!(schema["properties"][field].is_object(), "{field}");
    }
    // A PosesInFrame message has Foxglove's field names and the log time as its stamp.
    let m = reader.messages_on(topics::MOCAP_POSES).nth(5).unwrap();
    let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
    assert_eq!(v["frame_id"], "world");
    assert_eq!(v["poses"].as_array().unwrap().len(), 2);
    assert!(v["poses"][0]["orientation"]["w"].is_number());
    let stamp = v["timestamp"]["sec"].as_u64().unwrap() * 1_000_000_000
        + v["timestamp"]["nsec"].as_u64().unwrap();
    assert_eq!(stamp, m.log_time_ns);
    // The custom topic's schema is its type's own, by name.
    let custom = reader.channel("/test/custom").unwrap();
    assert_eq!(custom.schema_name, "test.Custom");
    let schema: serde_json::Value = serde_json::from_slice(&custom.schema).unwrap();
    assert_eq!(schema["properties"]["value"]["type"], "number");
    // The official mcap crate reads the file too (summary, message stream).
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.channels.len(), reader.channels().count());
    let n = mcap::MessageStream::new(&bytes).unwrap().count();
    assert_eq!(n, reader.messages().len());
}

#[test]
fn truncation_at_any_offset_reads_up_to_the_tear() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    write_sample(&path);
    let bytes = std::fs::read(&path).unwrap();
    let full = RecordingReader::from_bytes(&path, &bytes).unwrap();
    let total = full.messages().len();
    // Where the last chunk ends (the data section's last message is in it).
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let data_end = summary
        .chunk_indexes
        .iter()
        .map(|c| (c.chunk_start_offset + c.chunk_length) as usize)
        .max()
        .unwrap();
    let mut previous = 0;
    let mut offsets: Vec<usize> = (0..bytes.len()).step_by(97).collect();
    offsets.extend([0, 1, 7, 8, 9, 16, bytes.len() - 1, bytes.len() - 8]);
    offsets.sort_unstable();
    for cut in offsets {
        let torn = RecordingReader::from_bytes(&path, &bytes[..cut]).unwrap();
        let n = torn.messages().len();
        match torn.end() {
            RecordingEnd::Torn {
                offset,
                file_len,
                last_good,
                ..
            } => {
                assert_eq!(*file_len, cut as u64);
                assert!(*offset <= cut as u64);
                if let Some(g) = last_good {
                    assert_eq!(g.end, *offset, "cut {cut}");
                }
            }
            RecordingEnd::Complete => panic!("cut at {cut} of {} reported complete", bytes.len()),
            RecordingEnd::Corrupt { detail, .. } => {
                panic!("cut at {cut} reported corrupt: {detail}")
            }
        }
        // Every message before the tear survives, unchanged; never more than the file had.
        assert!(n >= previous && n <= total, "cut {cut}");
        assert_eq!(torn.messages(), &full.messages()[..n]);
        if cut >= data_end {
            assert_eq!(n, total, "cut {cut} after the data section");
        }
        previous = n;
    }
}

#[test]
fn corrupted_bytes_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    write_sample(&path);
    let bytes = std::fs::read(&path).unwrap();
    let mut rng = 12345u64;
    for _ in 0..300 {
        let mut b = bytes.clone();
        for _ in 0..4 {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let i = (rng >> 33) as usize % b.len();
            b[i] = (rng >> 13) as u8;
        }
        // Either an error (bad magic) or a reader; never a panic.
        if let Ok(r) = RecordingReader::from_bytes(&path, &b) {
            let _ = r.end().to_string();
        }
    }
}

#[test]
fn recorder_flushes_so_an_unfinished_file_is_readable() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("live.mcap");
    let config = FlockdConfig::default_config().unwrap();
    let mut rec = Recorder::create(&path, &config).unwrap();
    // Three seconds of frames at 100 Hz, never finished (as after a crash).
    for i in 0..300u64 {
        rec.write_typed(
            topics::MOCAP_FRAMES,
            Duration::from_millis(10 * i),
            &frame(i),
        )
        .unwrap();
    }
    let on_disk = RecordingReader::open(&path).unwrap();
    let n = on_disk.messages_on(topics::MOCAP_FRAMES).count();
    // Flushed at least once per second: at most the last second (100 frames) is missing.
    assert!(n >= 200, "only {n} of 300 frames on disk");
    assert!(!on_disk.is_complete());
    std::mem::forget(rec); // simulate a crash: no finish, no drop
}

#[test]
fn not_mcap_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.mcap");
    std::fs::write(&path, b"hello world, not mcap").unwrap();
    let e = RecordingReader::open(&path).unwrap_err();
    assert!(e.to_string().contains("not an MCAP file"), "{e}");
}
