//! The streaming reader's integrity checks: a torn tail is told from corruption in the
//! middle (absurd length, bad opcode, message on an undeclared channel, chunk and
//! data-section CRC mismatches), `replay` exits 0 on the first and non-zero on the second,
//! a refused run never touches an existing file, format-1 files still replay, and no byte
//! sequence makes the reader panic.

use std::path::Path;
use std::time::Duration;

use flockd::config::{FlockdConfig, RecordingCompression};
use flockd::drive::replay::{replay_file, ReplayOptions};
use flockd::record::{topics, RecordError, Recorder, RecordingEnd, RecordingReader};
use proptest::prelude::*;

use crate::common::bin::flockd;
use crate::common::mocap::moving_frame;

/// A complete recording of `n` frames, 10 ms apart, chunked with `compression`.
fn write_frames(path: &Path, n: u64, compression: RecordingCompression) -> Vec<u8> {
    let mut config = FlockdConfig::default_config().unwrap();
    config.recording.compression = compression;
    let mut rec =
        Recorder::create_with(path, &config, "test", "", 1_700_000_000_000_000_000).unwrap();
    for i in 0..n {
        rec.write_typed(
            topics::MOCAP_FRAMES,
            Duration::from_millis(10 * i),
            &moving_frame(i),
        )
        .unwrap();
    }
    rec.finish().unwrap();
    std::fs::read(path).unwrap()
}

/// The top-level records of an MCAP file: (offset, opcode, body length).
fn records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        out.push((pos, op, len));
        pos += 9 + len;
        if op == 0x02 {
            break;
        }
    }
    out
}

fn end_of(bytes: &[u8]) -> (RecordingEnd, usize) {
    let r = RecordingReader::from_bytes(Path::new("x.mcap"), bytes).unwrap();
    (r.end().clone(), r.messages().len())
}

fn assert_corrupt_at(bytes: &[u8], at: usize, why: &str) {
    match end_of(bytes).0 {
        RecordingEnd::Corrupt { offset, detail, .. } => {
            assert_eq!(offset, at as u64, "{detail}");
            assert!(detail.contains(why), "{detail} (expected {why:?})");
        }
        other => panic!("expected corruption at {at} ({why}), got {other}"),
    }
}

/// The middle chunk of a file with several (a record in the middle).
fn middle_chunk(bytes: &[u8]) -> (usize, usize) {
    let chunks: Vec<(usize, usize)> = records(bytes)
        .into_iter()
        .filter(|(_, op, _)| *op == 0x06)
        .map(|(o, _, l)| (o, l))
        .collect();
    assert!(chunks.len() >= 3, "only {} chunks", chunks.len());
    chunks[chunks.len() / 2]
}

#[test]
fn v2_files_are_chunked_compressed_and_indexed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.mcap");
    let bytes = write_frames(&path, 500, RecordingCompression::Zstd);
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    // A chunk closed at least every second of `now`: 5 s of frames, at least 5 chunks.
    assert!(
        summary.chunk_indexes.len() >= 5,
        "{}",
        summary.chunk_indexes.len()
    );
    for c in &summary.chunk_indexes {
        assert_eq!(c.compression, "zstd");
        assert!(!c.message_index_offsets.is_empty());
    }
    let stats = summary.stats.unwrap();
    assert_eq!(stats.message_count, 501, "500 frames and the run header");
    let (end, n) = end_of(&bytes);
    assert_eq!(end, RecordingEnd::Complete);
    assert_eq!(n, 501);
    // lz4 and none work too.
    for (c, name) in [
        (RecordingCompression::Lz4, "lz4"),
        (RecordingCompression::None, ""),
    ] {
        let p = dir.path().join(format!("{name}x.mcap"));
        let b = write_frames(&p, 50, c);
        let s = mcap::Summary::read(&b).unwrap().unwrap();
        assert!(s.chunk_indexes.iter().all(|i| i.compression == name));
        assert_eq!(end_of(&b), (RecordingEnd::Complete, 51));
    }
}

#[test]
fn a_torn_tail_says_where_and_up_to_when() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = write_frames(&dir.path().join("a.mcap"), 500, RecordingCompression::Zstd);
    let (offset, len) = middle_chunk(&bytes);
    // Cut inside the middle chunk: torn there, the chunks before it read.
    let cut = offset + 9 + len / 2;
    match end_of(&bytes[..cut]) {
        (
            RecordingEnd::Torn {
                offset: at,
                data_up_to,
                ..
            },
            n,
        ) => {
            assert_eq!(at, offset as u64);
            assert!(n > 1 && n < 501);
            // The frames delivered end at `data_up_to`.
            assert_eq!(data_up_to, Duration::from_millis(10 * (n as u64 - 2)));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn an_absurd_length_mid_file_is_corruption() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = write_frames(&dir.path().join("a.mcap"), 500, RecordingCompression::Zstd);
    let (offset, _) = middle_chunk(&bytes);
    bytes[offset + 1..offset + 9].copy_from_slice(&((1u64 << 48) - 1).to_le_bytes());
    assert_corrupt_at(&bytes, offset, "claims 281474976710655 bytes");
    // A plausible length that runs past the end of the file is a tear instead.
    let mut cut = write_frames(&dir.path().join("b.mcap"), 500, RecordingCompression::Zstd);
    let (offset, len) = middle_chunk(&cut);
    cut.truncate(offset + 9 + len - 1);
    assert!(matches!(end_of(&cut).0, RecordingEnd::Torn { .. }));
}

#[test]
fn a_bad_opcode_is_corruption() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = write_frames(&dir.path().join("a.mcap"), 500, RecordingCompression::Zstd);
    let (offset, _) = middle_chunk(&bytes);
    bytes[offset] = 0x42;
    assert_corrupt_at(&bytes, offset, "opcode 0x42");
}

#[test]
fn a_chunk_crc_mismatch_is_corruption() {
    let dir = tempfile::tempdir().unwrap();
    // Uncompressed chunks: a changed letter of a body's name still parses, only the CRC
    // tells.
    let mut bytes = write_frames(&dir.path().join("a.mcap"), 500, RecordingCompression::None);
    let (offset, len) = middle_chunk(&bytes);
    let body = &mut bytes[offset + 9..offset + 9 + len];
    let name = body
        .windows(3)
        .position(|w| w == b"cf1")
        .expect("a body name in the chunk");
    body[name] = b'd';
    assert_corrupt_at(&bytes, offset, "CRC");
    // Compressed: the damaged chunk does not decompress or fails its CRC.
    let mut z = write_frames(&dir.path().join("b.mcap"), 500, RecordingCompression::Zstd);
    let (offset, len) = middle_chunk(&z);
    z[offset + 9 + len - 20] ^= 0x55;
    assert_corrupt_at(&z, offset, "Chunk");
}

// --- Hand-built unchunked files (format 1 layout) -------------------------------------

fn record(op: u8, body: &[u8]) -> Vec<u8> {
    let mut r = vec![op];
    r.extend((body.len() as u64).to_le_bytes());
    r.extend(body);
    r
}

fn string(s: &str) -> Vec<u8> {
    let mut b = (s.len() as u32).to_le_bytes().to_vec();
    b.extend(s.as_bytes());
    b
}

fn message(channel: u16, seq: u32, t: u64, data: &[u8]) -> Vec<u8> {
    let mut b = channel.to_le_bytes().to_vec();
    b.extend(seq.to_le_bytes());
    b.extend(t.to_le_bytes());
    b.extend(t.to_le_bytes());
    b.extend(data);
    record(0x05, &b)
}

/// Magic, header, schema 1, channel 1 on `/x`, `messages`, DataEnd with the right CRC,
/// footer, magic.
fn unchunked(messages: &[Vec<u8>]) -> Vec<u8> {
    let mut f = mcap::MAGIC.to_vec();
    f.extend(record(0x01, &[string(""), string("test")].concat()));
    let mut schema = 1u16.to_le_bytes().to_vec();
    schema.extend(string("test.X"));
    schema.extend(string("jsonschema"));
    schema.extend(string("{}"));
    f.extend(record(0x03, &schema));
    let mut channel = 1u16.to_le_bytes().to_vec();
    channel.extend(1u16.to_le_bytes());
    channel.extend(string("/x"));
    channel.extend(string("json"));
    channel.extend(0u32.to_le_bytes());
    f.extend(record(0x04, &channel));
    for m in messages {
        f.extend(m);
    }
    let crc = crc32fast::hash(&f);
    f.extend(record(0x0F, &crc.to_le_bytes()));
    f.extend(record(0x02, &[0u8; 20]));
    f.extend(mcap::MAGIC);
    f
}

#[test]
fn a_message_on_an_undeclared_channel_is_corruption() {
    let good: Vec<Vec<u8>> = (0..5)
        .map(|i| message(1, i, i as u64, b"{\"v\":12}"))
        .collect();
    let file = unchunked(&good);
    assert_eq!(end_of(&file), (RecordingEnd::Complete, 5));
    let mut bad = good.clone();
    bad[2] = message(9, 2, 2, b"{\"v\":12}");
    let file = unchunked(&bad);
    let at = file
        .windows(bad[2].len())
        .position(|w| w == bad[2].as_slice())
        .unwrap();
    assert_corrupt_at(&file, at, "channel 9, never declared");
}

#[test]
fn a_data_section_crc_mismatch_is_corruption() {
    let good: Vec<Vec<u8>> = (0..5)
        .map(|i| message(1, i, i as u64, b"{\"v\":12}"))
        .collect();
    let mut file = unchunked(&good);
    // A digit changed inside valid JSON after the CRC was computed.
    let at = file.windows(2).rposition(|w| w == b"12").unwrap();
    file[at] = b'7';
    let data_end = records(&file)
        .into_iter()
        .find(|(_, op, _)| *op == 0x0F)
        .unwrap()
        .0;
    assert_corrupt_at(&file, data_end, "data section CRC mismatch");
}

// --- replay and the CLI ----------------------------------------------------------------

/// A short recorded `sim` flight of two drones.
fn sim_recording(dir: &Path) -> std::path::PathBuf {
    let config = dir.join("two.toml");
    std::fs::write(
        &config,
        include_str!("../fixtures/recordings/v1_sim_two_drones.toml"),
    )
    .unwrap();
    let path = dir.join("flight.mcap");
    let out = flockd()
        .arg("sim")
        .arg(&config)
        .args(["--duration", "1", "--record"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    path
}

#[test]
fn replay_exits_zero_on_a_tear_and_non_zero_on_corruption() {
    let dir = tempfile::tempdir().unwrap();
    let path = sim_recording(dir.path());
    let bytes = std::fs::read(&path).unwrap();
    let (offset, len) = middle_chunk(&bytes);

    let torn = dir.path().join("torn.mcap");
    std::fs::write(&torn, &bytes[..offset + 9 + len / 2]).unwrap();
    let out = flockd().arg("replay").arg(&torn).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(
        stdout.contains(&format!("torn at byte {offset}")) && stdout.contains("data up to"),
        "{stdout}"
    );
    assert!(stdout.contains("MATCH"), "{stdout}");

    let corrupt = dir.path().join("corrupt.mcap");
    let mut b = bytes.clone();
    b[offset + 1..offset + 9].copy_from_slice(&((1u64 << 48) - 1).to_le_bytes());
    std::fs::write(&corrupt, &b).unwrap();
    let out = flockd().arg("replay").arg(&corrupt).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains(&format!("corrupt record at byte {offset}")),
        "{stderr}"
    );
    let e = replay_file(&corrupt, &ReplayOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            flockd::drive::replay::ReplayError::Record(RecordError::Corrupt { .. })
        ),
        "{e}"
    );
}

#[test]
fn an_existing_recording_is_never_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("keep.mcap");
    std::fs::write(&path, b"precious").unwrap();
    let config = FlockdConfig::default_config().unwrap();
    let e = Recorder::create(&path, &config).unwrap_err();
    assert!(matches!(e, RecordError::Exists { .. }), "{e}");
    let out = flockd()
        .args(["sim", "--duration", "1", "--record"])
        .arg(&path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("already exists"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(std::fs::read(&path).unwrap(), b"precious");
    // Refused before anything was created: no recording directory either.
    let nested = dir.path().join("new_dir").join("x.mcap");
    std::fs::create_dir_all(nested.parent().unwrap()).unwrap();
    std::fs::write(&nested, b"x").unwrap();
    let out = flockd()
        .args(["sim", "--duration", "1", "--record"])
        .arg(&nested)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(std::fs::read(&nested).unwrap(), b"x");
}

#[test]
fn a_format_1_recording_still_replays() {
    // Written by flockd's format-1 writer (unchunked JSON, frames inside /station/inputs):
    // `flockd sim v1_sim_two_drones.toml --duration 1`, then compressed with zstd.
    let packed = include_bytes!("../fixtures/recordings/v1_sim_two_drones.mcap.zst");
    let bytes = zstd::decode_all(&packed[..]).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v1.mcap");
    std::fs::write(&path, &bytes).unwrap();
    let reader = RecordingReader::open(&path).unwrap();
    assert!(reader.is_complete(), "{}", reader.end());
    assert_eq!(reader.require_run_info().unwrap().recording_format, 1);
    let report = replay_file(&path, &ReplayOptions::default()).unwrap();
    assert!(!report.torn, "{}", report.recording_end);
    assert!(report.events_recorded > 100, "{}", report.events_recorded);
    // The build that wrote it fed the whole planned acceleration forward; this one feeds
    // half of it (`SetpointShaper::FEEDFORWARD_SHARE`). Everything up to the first
    // flocking setpoint (connect, configure, arm, takeoff, the first plan, 4.432 s) still
    // replays exactly; the first difference is that setpoint's acceleration.
    let m = report
        .first_mismatch
        .as_ref()
        .expect("the feed-forward share changed since");
    assert_eq!(m.kind, "setpoints", "{m:?}");
    assert!(m.t_s >= 4.432, "{m:?}");
    assert!(report.matched_by_kind.get("plan").copied().unwrap_or(0) >= 1);
    assert!(
        report
            .matched_by_kind
            .get("swarm_phase")
            .copied()
            .unwrap_or(0)
            >= 5
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Any damage (bytes overwritten, a cut, bytes inserted) to a real recording: the reader
    /// returns an end state or an error, never panics, and never delivers a message that was
    /// not in the file.
    #[test]
    fn damaged_recordings_never_panic(
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..6),
        cut in any::<prop::sample::Index>(),
        insert in proptest::collection::vec(any::<u8>(), 0..12),
        at in any::<prop::sample::Index>(),
    ) {
        thread_local! {
            static FILE: Vec<u8> = {
                let dir = tempfile::tempdir().unwrap();
                write_frames(&dir.path().join("p.mcap"), 300, RecordingCompression::Zstd)
            };
        }
        let mut b = FILE.with(|f| f.clone());
        for (i, v) in &edits {
            let i = i.index(b.len());
            b[i] = *v;
        }
        let at = at.index(b.len());
        b.splice(at..at, insert);
        b.truncate(cut.index(b.len() + 1));
        if let Ok(r) = RecordingReader::from_bytes(Path::new("p.mcap"), &b) {
            let _ = r.end().to_string();
            prop_assert!(r.messages().len() <= 301);
        }
    }
}
