//! A Python client with the `eclipse-zenoh` package (scripts/zenoh_swarm_client.py) reads a
//! station's messages as the README documents them: it subscribes to `flockd/**` over
//! loopback, decodes `states` messages (station, sequence, drone names and positions) and
//! lists the running stations from their liveliness tokens; the station sees the client's
//! own token come and go.
//!
//! Skips (with a message) only when python3 cannot import `zenoh` outside CI; under CI
//! (`CI` set) it fails instead, since `.ci/run` installs the package (scripts/setup.sh).

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use flockd::drive::zenoh_bus::ZenohBus;
use flockd::swarm::bus::{BusEvent, SwarmBus};

use crate::common::python::python_imports;
use crate::common::zenoh::{endpoint, free_port, peer, states, PATIENCE};

fn script() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/zenoh_swarm_client.py")
}

fn zenoh_python_available() -> bool {
    python_imports("zenoh", "zenoh_python", "pip install eclipse-zenoh==1.10.2")
}

#[test]
fn a_python_client_decodes_a_stations_states_and_sees_its_token() {
    if !zenoh_python_available() {
        return;
    }
    let port = free_port();
    let mut east = ZenohBus::open_with(&peer("lab", "east", Some(port), &[])).unwrap();
    let mut client = Command::new("python3")
        .arg(script())
        .args(["--connect", &endpoint(port), "--swarm", "lab"])
        .args(["--states", "5", "--token", "watcher"])
        .args(["--timeout", &PATIENCE.as_secs().to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("python3 runs");
    let stdout = client.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
            .collect::<Vec<_>>()
    });

    // Publish until the client has read its five and exited.
    let names = ["cf1", "cf2"];
    let deadline = Instant::now() + PATIENCE + Duration::from_secs(10);
    let mut events = Vec::new();
    let mut seq = 0;
    let status = loop {
        if let Some(status) = client.try_wait().unwrap() {
            break status;
        }
        assert!(Instant::now() < deadline, "the client never finished");
        east.publish(&states("lab", "east", seq, &names)).unwrap();
        seq += 1;
        events.extend(east.receive());
        std::thread::sleep(Duration::from_millis(20));
    };
    let lines = reader.join().unwrap();
    assert!(
        status.success(),
        "client exit {status:?}, output {lines:#?}"
    );
    let decoded: Vec<serde_json::Value> = lines
        .iter()
        .map(|l| serde_json::from_str(l).expect("one JSON object a line"))
        .collect();
    let states_lines: Vec<_> = decoded.iter().filter(|d| d["kind"] == "states").collect();
    assert_eq!(states_lines.len(), 5, "{lines:#?}");
    let mut last_seq = -1;
    for d in &states_lines {
        assert_eq!(d["key"], "flockd/lab/east/states");
        assert_eq!(d["station"], "east");
        assert_eq!(d["swarm"], "lab");
        let seq = d["seq"].as_i64().unwrap();
        assert!(seq > last_seq, "in order: {lines:#?}");
        last_seq = seq;
        let sent = states("lab", "east", seq as u64, &names);
        assert_eq!(d["sent_at"].as_f64().unwrap(), sent.sent_at);
        let drones = d["drones"].as_array().unwrap();
        assert_eq!(drones.len(), 2);
        for (i, drone) in drones.iter().enumerate() {
            assert_eq!(drone["name"], names[i]);
            assert_eq!(
                drone["position"],
                serde_json::json!([i as f64, 0.5, 1.0]),
                "positions are [x, y, z] in m"
            );
            assert_eq!(drone["phase"], "flocking");
        }
    }
    assert!(
        decoded.iter().all(|d| d.get("error").is_none()),
        "{lines:#?}"
    );
    let stations = &decoded.last().unwrap()["stations"];
    assert!(
        stations.as_array().unwrap().contains(&"east".into()),
        "{lines:#?}"
    );

    // The client's token: joined while it ran, gone when it exited.
    let deadline = Instant::now() + PATIENCE;
    while !events.contains(&BusEvent::StationLeft("watcher".into())) && Instant::now() < deadline {
        events.extend(east.receive());
        std::thread::sleep(Duration::from_millis(10));
    }
    let joined = events
        .iter()
        .position(|e| *e == BusEvent::StationJoined("watcher".into()));
    let left = events
        .iter()
        .position(|e| *e == BusEvent::StationLeft("watcher".into()));
    assert!(
        matches!((joined, left), (Some(j), Some(l)) if j < l),
        "{events:?}"
    );
}
