//! One swarm simulated by several `flockd sim --join-swarm` processes over loopback Zenoh,
//! on one simulated clock: two processes of three drones fly the whole mission as one
//! swarm, twice, with the same flight both times (lock step makes it independent of how
//! fast each process runs); three processes paced to the wall clock, one killed with
//! SIGKILL mid-flock, and the other two fly on, land and finish.
//!
//! The processes run as fast as the machine lets them; the tests assert what was flown,
//! never how fast, and every wait is bounded generously.

use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::Duration;

use flockd::config::FlockdConfig;
use flockd::drive::replay::{replay_file, ReplayOptions};

use crate::common::bin::flockd;
use crate::common::fly::wait_for_exit;
use crate::common::zenoh::{free_port, zenoh_station_configs};

struct Joined {
    name: String,
    report: PathBuf,
    recording: PathBuf,
    child: Child,
}

/// Start one `flockd sim --join-swarm` process per config (`extra` arguments appended).
fn spawn_stations(dir: &Path, configs: &[FlockdConfig], run: &str, extra: &[&str]) -> Vec<Joined> {
    configs
        .iter()
        .map(|config| {
            let name = config.swarm.as_ref().unwrap().station.clone();
            let path = dir.join(format!("{run}-{name}.toml"));
            std::fs::write(&path, config.to_toml_string().unwrap()).unwrap();
            let report = dir.join(format!("{run}-{name}.json"));
            let recording = dir.join(format!("{run}-{name}.mcap"));
            let child = flockd()
                .arg("sim")
                .arg(&path)
                .arg("--join-swarm")
                .arg("--report")
                .arg(&report)
                .arg("--record")
                .arg(&recording)
                .args(extra)
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .expect("flockd sim starts");
            Joined {
                name,
                report,
                recording,
                child,
            }
        })
        .collect()
}

/// Wait for every station to exit 0; their reports.
fn finish(stations: Vec<Joined>) -> Vec<serde_json::Value> {
    stations
        .into_iter()
        .map(|mut s| {
            let status = wait_for_exit(&mut s.child, Duration::from_secs(240), "the mission");
            let out = s.child.wait_with_output().unwrap();
            let stdout = String::from_utf8_lossy(&out.stdout);
            assert!(
                status.success(),
                "{}: exit {status:?}\n{stdout}\n{}",
                s.name,
                String::from_utf8_lossy(&out.stderr)
            );
            assert!(stdout.contains("lock-step: waited"), "{}: {stdout}", s.name);
            let replay = replay_file(&s.recording, &ReplayOptions::default()).unwrap();
            assert!(replay.matched, "{}: {:?}", s.name, replay.first_mismatch);
            assert_eq!(replay.events_recorded, replay.events_replayed);
            serde_json::from_slice(&std::fs::read(&s.report).unwrap()).unwrap()
        })
        .collect()
}

/// What was flown, without what depends on the wall clock.
fn flown(report: &serde_json::Value) -> serde_json::Value {
    let r = &report["report"];
    serde_json::json!({
        "finished": r["finished"],
        "sim_time_s": r["sim_time_s"],
        "phase_times": r["phase_times"],
        "tracking_error_rms_m": r["tracking_error_rms_m"],
        "outcomes": r["outcomes"],
        "collisions": r["collisions"],
        "min_separation_m": r["min_separation_m"],
        "flock_metrics": r["flock_metrics"],
        "per_drone": r["per_drone"],
    })
}

#[test]
fn two_processes_fly_one_swarm_on_one_clock_the_same_way_twice() {
    let dir = tempfile::tempdir().unwrap();
    let mut flights = Vec::new();
    for run in ["first", "second"] {
        // New ports each time: the first run's sockets may linger.
        let ports: Vec<u16> = (0..2).map(|_| free_port()).collect();
        let configs = zenoh_station_configs(2, 6.0, "lockstep", &ports);
        let reports = finish(spawn_stations(dir.path(), &configs, run, &[]));
        for r in &reports {
            assert_eq!(r["report"]["finished"], true, "{r:#}");
            assert_eq!(r["report"]["collisions"], 0, "{r:#}");
            assert!(
                r["missing_at_start"].as_array().unwrap().is_empty(),
                "{r:#}"
            );
            assert!(r["given_up_on"].as_array().unwrap().is_empty(), "{r:#}");
            assert!(r["received_messages"].as_u64().unwrap() > 0, "{r:#}");
            let phases: Vec<&str> = r["report"]["phases_reached"]
                .as_array()
                .unwrap()
                .iter()
                .filter_map(|p| p.as_str())
                .collect();
            assert!(
                phases.contains(&"flock") && phases.contains(&"land"),
                "{phases:?}"
            );
        }
        flights.push(reports.iter().map(flown).collect::<Vec<_>>());
    }
    assert_eq!(
        flights[0], flights[1],
        "two lock-stepped runs of the same configs flew differently"
    );
}

#[test]
fn a_killed_process_is_not_waited_for_and_the_others_finish() {
    let dir = tempfile::tempdir().unwrap();
    let ports: Vec<u16> = (0..3).map(|_| free_port()).collect();
    let configs = zenoh_station_configs(3, 6.0, "lockstep", &ports);
    // Paced to the wall clock, so that the kill falls inside the flight.
    let mut stations = spawn_stations(dir.path(), &configs, "kill", &["--realtime"]);
    // Let the swarm take off together and flock, then the last station dies without a word.
    std::thread::sleep(Duration::from_secs(7));
    let killed = stations.pop().unwrap();
    let mut victim = killed.child;
    assert!(
        victim.try_wait().unwrap().is_none(),
        "{} ended before it was killed",
        killed.name
    );
    victim.kill().unwrap(); // SIGKILL
    victim.wait().unwrap();
    for r in finish(stations) {
        assert_eq!(r["report"]["finished"], true, "{r:#}");
        // The survivors flocked and landed after the kill: the swarm went on without it.
        let landed_at = r["report"]["phase_times"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["phase"] == "land")
            .and_then(|p| p["t"].as_f64());
        assert!(landed_at.is_some_and(|t| t > 7.0), "{r:#}");
        assert_eq!(r["report"]["collisions"], 0, "{r:#}");
        let gone: Vec<&str> = r["peers_gone"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|s| s.as_str())
            .collect();
        assert!(gone.contains(&killed.name.as_str()), "{r:#}");
    }
}
