//! One swarm, three `flockd fly` processes over loopback Zenoh: nine simulated drones, three
//! per station, each station its own process with explicit loopback endpoints (multicast
//! off). All three take off together and flock; one station is killed (SIGKILL) mid-flock;
//! the other two see it leave, keep flocking with its drones as stale obstacles, finish
//! the mission, land and exit 0, and their recordings replay exactly.
//!
//! Real time is unavoidable here (three processes, one real network stack): the test
//! asserts what happened, never how fast; every wait is bounded generously.

use std::path::{Path, PathBuf};
use std::process::Child;
use std::time::{Duration, Instant};

use flockd::drive::replay::{replay_file, ReplayOptions};

use crate::common::bin::flockd;
use crate::common::fly::{spawn_fly, wait_for_exit, wait_until_flocking};
use crate::common::zenoh::{free_port, zenoh_station_configs};

const STATIONS: usize = 3;

/// `flockd ctl status --json` of the station on `socket`, when it answers.
fn status(socket: &Path) -> Option<serde_json::Value> {
    let out = flockd()
        .args(["ctl", "status", "--json", "--socket"])
        .arg(socket)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| serde_json::from_slice(&out.stdout).ok())
        .flatten()
}

/// Whether station `name` is gone in `status` with all its drones stale.
fn sees_gone(status: &serde_json::Value, name: &str) -> bool {
    status["status"]["stations"]
        .as_array()
        .into_iter()
        .flatten()
        .any(|s| {
            s["station"] == name
                && s["gone"] == true
                && s["drones"]
                    .as_array()
                    .is_some_and(|d| !d.is_empty() && d.iter().all(|d| d["stale"] == true))
        })
}

struct Station {
    name: String,
    socket: PathBuf,
    recording: PathBuf,
    child: Child,
}

#[test]
fn three_processes_fly_one_swarm_and_survive_one_killed_mid_flock() {
    let dir = tempfile::tempdir().unwrap();
    let ports: Vec<u16> = (0..STATIONS).map(|_| free_port()).collect();
    let mut stations: Vec<Station> = zenoh_station_configs(STATIONS, 10.0, "ci", &ports)
        .into_iter()
        .map(|config| {
            let name = config.swarm.as_ref().unwrap().station.clone();
            let path = dir.path().join(format!("{name}.toml"));
            std::fs::write(&path, config.to_toml_string().unwrap()).unwrap();
            let socket = dir.path().join(format!("{name}.sock"));
            let recording = dir.path().join(format!("{name}.mcap"));
            let child = spawn_fly(&path, &socket, Some(&recording), 90);
            Station {
                name,
                socket,
                recording,
                child,
            }
        })
        .collect();

    for s in &stations {
        assert!(
            wait_until_flocking(&s.socket, Duration::from_secs(60)),
            "{} never reached the flock phase",
            s.name
        );
    }
    // A moment of flocking together, then the last station dies without a word.
    std::thread::sleep(Duration::from_secs(2));
    let killed = stations.pop().unwrap();
    let mut victim = killed.child;
    victim.kill().unwrap(); // SIGKILL
    victim.wait().unwrap();

    // The others see it gone, its drones stale, and keep flocking.
    for s in &stations {
        let deadline = Instant::now() + Duration::from_secs(20);
        let mut last = None;
        while Instant::now() < deadline {
            last = status(&s.socket);
            if last.as_ref().is_some_and(|v| sees_gone(v, &killed.name)) {
                break;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let last = last.unwrap_or_default();
        assert!(
            sees_gone(&last, &killed.name),
            "{} does not see {} gone: {last:#}",
            s.name,
            killed.name
        );
        assert_eq!(last["status"]["phase"], "flock", "{}: {last:#}", s.name);
    }

    for mut s in stations {
        let status = wait_for_exit(&mut s.child, Duration::from_secs(90), "the mission");
        let out = s.child.wait_with_output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            status.success(),
            "{}: exit {status:?}\n{stdout}\n{stderr}",
            s.name
        );
        assert!(stdout.contains("finished"), "{}: {stdout}", s.name);
        let replay = replay_file(&s.recording, &ReplayOptions::default()).unwrap();
        assert!(replay.matched, "{}: {:?}", s.name, replay.first_mismatch);
        assert!(replay.events_recorded > 0);
        assert_eq!(replay.events_recorded, replay.events_replayed);
    }
}
