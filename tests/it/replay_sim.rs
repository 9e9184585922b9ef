//! Record a simulated flight, replay it through the station core: identical; a torn copy
//! replays up to the tear; other flocking settings re-plan the same data.

use std::path::Path;

use flockd::config::FlockdConfig;
use flockd::drive::replay::{replay_file, ReplayOptions};
use flockd::drive::sim::{run_sim, SimOptions};
use flockd::record::RecordingReader;

/// A short 4-drone flight (takeoff, 2 s of flocking, landing) recorded to `path`.
fn record_flight(path: &Path) {
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(4);
    config.flocking.k = 2;
    let options = SimOptions {
        mission_s: Some(2.0),
        record: Some(path.to_path_buf()),
        ..Default::default()
    };
    let report = run_sim(&config, &options).unwrap();
    assert!(report.finished, "the recorded flight did not finish");
}

#[test]
fn record_then_replay_is_identical_and_torn_copy_replays_to_the_tear() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flight.mcap");
    record_flight(&path);

    let report = replay_file(&path, &ReplayOptions::default()).unwrap();
    assert!(!report.torn);
    assert!(report.matched, "{:?}", report.first_mismatch);
    assert_eq!(report.events_recorded, report.events_replayed);
    for kind in ["plan", "setpoints", "swarm_phase"] {
        assert!(
            report.matched_by_kind.get(kind).copied().unwrap_or(0) > 0,
            "no {kind} events compared: {:?}",
            report.matched_by_kind
        );
    }

    // Tear the file at 60 % of its length: replay still matches, up to the tear.
    let bytes = std::fs::read(&path).unwrap();
    let torn_path = dir.path().join("torn.mcap");
    std::fs::write(&torn_path, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let reader = RecordingReader::open(&torn_path).unwrap();
    assert!(!reader.is_complete());
    let torn = replay_file(&torn_path, &ReplayOptions::default()).unwrap();
    assert!(torn.torn);
    assert!(torn.matched, "{:?}", torn.first_mismatch);
    assert!(torn.events_recorded < report.events_recorded);
    assert!(torn.events_recorded > 0);
    assert!(
        torn.recording_end.contains("torn at byte"),
        "{}",
        torn.recording_end
    );

    // A tampered recording (one setpoint changed, the file rewritten with valid CRCs) is
    // caught. Damage that breaks a CRC is corruption instead (record_integrity).
    let tampered_path = dir.path().join("tampered.mcap");
    {
        let file = std::fs::File::create(&tampered_path).unwrap();
        let mut out = mcap::Writer::new(std::io::BufWriter::new(file)).unwrap();
        let mut changed = false;
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let mut m = m.unwrap();
            let text = String::from_utf8_lossy(&m.data).into_owned();
            if !changed
                && m.channel.topic == flockd::record::topics::STATION_EVENTS
                && text.contains("\"setpoints\"")
            {
                // Change a digit inside the first position value.
                let i = text.find("\"position\"").unwrap();
                let k = i + text[i..].find(|c: char| c.is_ascii_digit()).unwrap();
                let mut data = text.into_bytes();
                data[k] = if data[k] == b'1' { b'2' } else { b'1' };
                m.data = data.into();
                changed = true;
            }
            out.write(&m).unwrap();
        }
        out.finish().unwrap();
        assert!(changed);
    }
    let bad = replay_file(&tampered_path, &ReplayOptions::default()).unwrap();
    assert!(!bad.matched);
    assert_eq!(bad.first_mismatch.unwrap().kind, "setpoints");

    // Re-planning the same inputs with another preset reports a difference.
    let replanned = replay_file(
        &path,
        &ReplayOptions {
            params: vec!["params.compatibility_weight = 5.0".into(), "k = 3".into()],
            ..Default::default()
        },
    )
    .unwrap();
    let diff = replanned.replanned.unwrap();
    assert!(diff.periods_compared > 0);
    assert!(diff.actions_changed > 0, "{diff:?}");
}
