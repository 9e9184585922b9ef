//! `flockd sim` through the built binary: the default flight prints its summary, writes the
//! report and the recording; bad input is one line on stderr and exit status 2.

use crate::common::bin::flockd;

#[test]
fn default_flight_prints_a_summary_and_writes_report_and_recording() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report.json");
    let record = dir.path().join("run.mcap");
    let out = flockd()
        .args(["sim", "--duration", "2", "--report"])
        .arg(&report)
        .arg("--record")
        .arg(&record)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("flockd sim: 10 drones"), "{stdout}");
    assert!(
        stdout.contains(
            "connect → configure → arm → ready → take_off → flock → land → disarm → done"
        ),
        "{stdout}"
    );
    assert!(stdout.contains("recording: "), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(json["finished"], true);
    assert_eq!(json["drones"], 10);
    assert_eq!(json["collisions"], 0);
    assert_eq!(json["all_landed"], true);
    assert!(json["real_time_factor"].as_f64().unwrap() > 0.0);
    assert!(
        json["radios"][0]["stats"]["stats"]["setpoint"]["sent"]
            .as_u64()
            .unwrap()
            > 500
    );
    assert!(json["flock_metrics"]["nearest_neighbour_spacing"]
        .as_f64()
        .is_some());
    assert!(std::fs::metadata(&record).unwrap().len() > 100_000);
    let rec = flockd::record::RecordingReader::open(&record).unwrap();
    assert!(rec.is_complete());
}

#[test]
fn bad_input_is_one_line_and_exit_status_2() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "[[drones]]\nname = \"cf1\"\nuri = \"sim://0/E7E7E7E701\"\nbogus = 1\n",
    )
    .unwrap();
    let out = flockd().arg("sim").arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml") && err.contains("bogus"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");

    let out = flockd()
        .args(["sim", "--duration=-3", "--no-record"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--duration"));

    let out = flockd()
        .args(["sim", "/nonexistent/flockd.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn an_unwritable_recording_is_one_line_naming_each_cause_once() {
    let out = flockd()
        .args(["sim", "--duration", "1", "--record", "/proc/nope.mcap"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.starts_with("error: "), "{err}");
    assert_eq!(err.matches("/proc/nope.mcap").count(), 1, "{err}");
    assert_eq!(err.matches("(os error").count(), 1, "{err}");
}
