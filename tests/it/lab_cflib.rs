//! `flockd lab` flown by cflib itself: `scripts/cflib_lab_flight.py` connects with
//! cflib's `SyncCrazyflie` over `udp://`, reads the TOCs, sets and reads back a param,
//! logs the position, takes off, goes to a point and lands with the high-level commander;
//! the lab's own report confirms the simulated drone flew and came back down.
//!
//! Skips (with a message) only when Python or cflib is missing outside CI; under CI
//! (`CI` set) it fails instead, since `.ci/run` installs cflib.

use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use flockd::config::{FlockdConfig, SimEstimator};
use flockd::drive::lab::{Lab, LabOptions};

use crate::common::python::python_imports;

fn script() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/cflib_lab_flight.py")
}

/// Whether python3 can import cflib; skips or fails as the module docs say.
fn cflib_available() -> bool {
    python_imports("cflib.crtp", "lab_cflib", "pip install cflib==0.1.34")
}

#[test]
fn cflib_connects_logs_sets_a_param_and_flies_the_lab() {
    if !cflib_available() {
        return;
    }
    let config = FlockdConfig::default_config().unwrap();
    let start = config.drones[0].initial_position;
    let options = LabOptions {
        drones: Some(1),
        base_port: 0,
        duration: Some(Duration::from_secs(90)),
        estimator: Some(SimEstimator::TrueState),
        ..LabOptions::default()
    };
    let lab = Lab::bind(&config, &options).unwrap();
    let uri = lab.uris()[0].clone();
    let stop = Arc::new(AtomicBool::new(false));
    let served = {
        let stop = stop.clone();
        std::thread::spawn(move || lab.run(&stop))
    };
    let flight = Command::new("python3")
        .arg(script())
        .arg(&uri)
        .args(["--start", &start[0].to_string(), &start[1].to_string()])
        .output()
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    let report = served.join().unwrap();
    let stdout = String::from_utf8_lossy(&flight.stdout);
    let stderr = String::from_utf8_lossy(&flight.stderr);
    assert!(
        flight.status.success(),
        "cflib flight failed ({}):\n{stdout}\n{stderr}",
        flight.status
    );
    let seen: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    for step in [
        "log_toc",
        "param_toc",
        "param_set_and_read",
        "log_data",
        "takeoff",
        "go_to",
        "land",
    ] {
        assert!(!seen[step].is_null(), "{step} not checked: {seen}");
    }
    assert_eq!(seen["failed"], serde_json::json!([]), "{seen}");

    let drone = &report.drones[0];
    assert_eq!(drone.uri, uri);
    assert!(
        drone.datagrams_in > 100 && drone.datagrams_out > 100,
        "{drone:?}"
    );
    assert!(drone.flew && drone.on_ground, "{drone:?}");
    // The script's go-to point: start + (0.4, 0.3) at 0.6 m.
    assert!((drone.highest_position[2] - 0.6).abs() < 0.08, "{drone:?}");
    let [x, y, _] = drone.final_position;
    assert!(
        (x - start[0] - 0.4).abs() < 0.1 && (y - start[1] - 0.3).abs() < 0.1,
        "{drone:?}"
    );
}
