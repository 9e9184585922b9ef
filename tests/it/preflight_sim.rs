//! The pre-flight checks against simulated drones: `flockd preflight` (virtual time) passes
//! on the default swarm and fails naming the drone and the check on a low battery or a
//! missing mocap body; `flockd fly` refuses to take off on a failing check and records why.

use std::time::Duration;

use flockd::config::FlockdConfig;
use flockd::drive::fly::{run_fly, FlyOptions};
use flockd::drive::preflight::{run_standalone, PreflightMessage, PREFLIGHT_TOPIC};
use flockd::mocap::config::{MocapConfig, SimMocapOutage};
use flockd::record::RecordingReader;
use flockd::station::preflight::{CheckName, CheckStatus, PreflightReport};

use crate::common::bin::flockd;
use crate::common::configs::TWO_DRONES;

fn status(report: &PreflightReport, drone: &str, check: CheckName) -> CheckStatus {
    report
        .drones
        .iter()
        .find(|d| d.name == drone)
        .and_then(|d| d.checks.iter().find(|c| c.check == check))
        .map(|c| c.status)
        .expect("the drone and check are in the report")
}

/// Drones that have a FAIL, in config order.
fn failed(report: &PreflightReport) -> Vec<&str> {
    report
        .drones
        .iter()
        .filter(|d| !d.ok)
        .map(|d| d.name.as_str())
        .collect()
}

#[test]
fn the_default_swarm_passes_every_check_with_measured_values() {
    let config = FlockdConfig::default_config().unwrap();
    let report = run_standalone(&config).expect("preflight runs");
    assert!(report.ok, "{}", report.table());
    assert_eq!(report.drones.len(), config.drones.len());
    for d in &report.drones {
        let names: Vec<_> = d.checks.iter().map(|c| c.check).collect();
        assert_eq!(
            names,
            [
                CheckName::Link,
                CheckName::Battery,
                CheckName::Mocap,
                CheckName::FirmwareParams
            ]
        );
        for c in &d.checks {
            assert_eq!(c.status, CheckStatus::Pass, "{}: {c:?}", d.name);
        }
        let battery = &d.checks[1].values;
        // A full simulated pack at rest: 4.15 V.
        assert!((battery["vbat_v"] - 4.15).abs() < 0.01, "{battery:?}");
        assert_eq!(battery["level_percent"], 100.0);
        assert_eq!(battery["pm_state"], 0.0);
        assert_eq!(d.checks[0].values["ack_ratio"], 1.0);
        assert!(d.checks[2].values["position_error_m"] < 0.05);
        let params = &d.checks[3].values;
        assert_eq!(params["stabilizer.estimator"], 2.0);
        assert_eq!(params["stabilizer.controller"], 5.0);
    }
    // Virtual time: the same seed measures the same.
    assert_eq!(run_standalone(&config).unwrap(), report);
}

#[test]
fn a_low_battery_fails_that_drone_only_and_names_it() {
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones[2].sim_battery_v = Some(3.5);
    let report = run_standalone(&config).unwrap();
    assert!(!report.ok);
    assert_eq!(failed(&report), ["cf3"]);
    assert_eq!(
        status(&report, "cf3", CheckName::Battery),
        CheckStatus::Fail
    );
    assert_eq!(status(&report, "cf3", CheckName::Mocap), CheckStatus::Pass);
    let problems = report.problems();
    assert_eq!(problems.len(), 1, "{problems:?}");
    assert!(
        problems[0].starts_with(
            "cf3: battery: FAIL: pm.vbat 3.50 V is below preflight.min_battery_v = 3.8 V"
        ),
        "{}",
        problems[0]
    );
    assert!(report
        .table()
        .contains("preflight: FAIL (1 of 10 drones: cf3 (battery))"));
}

#[test]
fn a_drone_the_mocap_does_not_see_fails_its_mocap_check() {
    let mut config = FlockdConfig::default_config().unwrap();
    let MocapConfig::Sim(sim) = &mut config.mocap else {
        panic!("the default config has the simulated mocap");
    };
    sim.outages.push(SimMocapOutage {
        body: "cf2".into(),
        from_s: 0.0,
        until_s: None,
    });
    let report = run_standalone(&config).unwrap();
    assert_eq!(failed(&report), ["cf2"]);
    assert_eq!(status(&report, "cf2", CheckName::Mocap), CheckStatus::Fail);
    assert_eq!(
        status(&report, "cf2", CheckName::Battery),
        CheckStatus::Pass
    );
    assert!(
        report.problems()[0].starts_with("cf2: mocap: FAIL: rigid body \"cf2\" not seen in 5.0 s"),
        "{:?}",
        report.problems()
    );
}

#[test]
fn fly_refuses_to_take_off_on_a_failing_check_and_records_why() {
    let dir = tempfile::tempdir().unwrap();
    let recording = dir.path().join("refused.mcap");
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(3);
    config.flocking.k = 2;
    config.drones[1].sim_battery_v = Some(3.4);
    let options = FlyOptions {
        mission_s: Some(0.5),
        record: Some(recording.clone()),
        socket: dir.path().join("flockd.sock"),
        auto_takeoff: true,
        time_limit: Some(Duration::from_secs(30)),
        handle_signals: false,
        fail_core_at: None,
        config_source: String::new(),
        status_interval: None,
        skip_preflight: false,
        swarm_bus: None,
        plan_in_step: false,
        live: None,
    };
    let report = run_fly(&config, &options).expect("fly runs");
    assert!(report.refused_by_preflight(), "{report:?}");
    assert!(!report.finished);
    assert_eq!(report.steps, 0, "the station never stepped");
    let preflight = report.preflight.as_ref().unwrap();
    assert_eq!(failed(preflight), ["cf2"]);

    let rec = RecordingReader::open(&recording).unwrap();
    assert!(rec.is_complete(), "{}", rec.end());
    let recorded: Vec<(Duration, PreflightMessage)> = rec.decode_all(PREFLIGHT_TOPIC).unwrap();
    assert_eq!(recorded.len(), 1);
    assert_eq!(&recorded[0].1.report, preflight);
    // Nothing was sent by the station: no packets, no events.
    assert!(rec
        .decode_all::<serde_json::Value>(flockd::record::topics::STATION_EVENTS)
        .unwrap()
        .is_empty());
}

/// [`TWO_DRONES`] without recording, drone `b`'s battery at `battery_v`.
fn write_config(dir: &std::path::Path, battery_v: Option<f64>) -> std::path::PathBuf {
    let mut text = TWO_DRONES.to_string();
    if let Some(v) = battery_v {
        text = text.replace(
            "initial_position = [1.0, 0.0, 0.0]",
            &format!("initial_position = [1.0, 0.0, 0.0]\nsim_battery_v = {v}"),
        );
    }
    text.push_str("\n[recording]\nenabled = false\n");
    let path = dir.join("two.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn the_cli_prints_json_and_exits_by_the_verdict() {
    let dir = tempfile::tempdir().unwrap();
    let good = write_config(dir.path(), None);
    let out = flockd()
        .args(["preflight", good.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["ok"], true);
    let drones = json["drones"].as_array().unwrap();
    assert_eq!(drones.len(), 2);
    assert_eq!(drones[1]["name"], "b");
    let checks: Vec<&str> = drones[1]["checks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["check"].as_str().unwrap())
        .collect();
    assert_eq!(checks, ["link", "battery", "mocap", "firmware_params"]);
    assert_eq!(drones[1]["checks"][1]["status"], "pass");
    assert!(drones[1]["checks"][1]["values"]["vbat_v"].as_f64().unwrap() > 4.1);

    let low = write_config(dir.path(), Some(3.5));
    let out = flockd()
        .args(["preflight", low.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("preflight: b: battery: FAIL: pm.vbat 3.50 V"),
        "{stderr}"
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("  FAIL  battery"), "{stdout}");
    assert!(
        stdout.ends_with("preflight: FAIL (1 of 2 drones: b (battery))\n"),
        "{stdout}"
    );

    let out = flockd()
        .args(["preflight", "no/such/config.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn the_fly_cli_refuses_to_take_off_and_says_how_to_override() {
    let dir = tempfile::tempdir().unwrap();
    let low = write_config(dir.path(), Some(3.5));
    let out = flockd()
        .args([
            "fly",
            low.to_str().unwrap(),
            "--duration",
            "0.5",
            "--time-limit",
            "20",
            "--socket",
            dir.path().join("s.sock").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(
            "flockd fly: refused to take off: the pre-flight checks failed for b (battery)"
        ),
        "{stderr}"
    );
    assert!(stderr.contains("--skip-preflight"), "{stderr}");
}
