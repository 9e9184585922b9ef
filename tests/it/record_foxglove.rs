//! A `sim` recording seen by tools other than flockd: the python `mcap` reader reads every
//! message, and every `foxglove.*` message validates against Foxglove's official JSON
//! schemas (npm `@foxglove/schemas`, exported with node). Drones carry their config names.
//!
//! Needs the tools of `common::foxglove_tools` (skips without them outside CI).

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::process::Command;

use crate::common::foxglove_tools::{export_schemas, schemas_package, tools_available};
use crate::common::proto_json::JsonView;

use flockd::config::FlockdConfig;
use flockd::drive::sim::{run_sim, SimOptions};
use flockd::record::view::topics as view_topics;
use flockd::record::RecordingReader;

#[test]
fn sim_recording_validates_against_foxglove_schemas_and_reads_in_python() {
    let package = schemas_package();
    if !tools_available("record_foxglove", std::slice::from_ref(&package)) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flight.mcap");
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(4);
    config.flocking.k = 2;
    let report = run_sim(
        &config,
        &SimOptions {
            mission_s: Some(2.0),
            record: Some(path.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(report.finished);

    let schemas = dir.path().join("schemas.json");
    export_schemas(&package, &schemas);
    let script =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/check_foxglove_recording.py");
    let out = Command::new("python3")
        .arg(&script)
        .arg(&path)
        .arg(&schemas)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();

    // The python reader sees exactly the messages flockd's reader sees.
    let reader = RecordingReader::open(&path).unwrap();
    assert!(reader.is_complete(), "{}", reader.end());
    let view = JsonView::of(&reader);
    assert_eq!(summary["messages"], reader.messages().len() as u64);
    assert_eq!(summary["compressions"], serde_json::json!(["zstd"]));
    assert!(summary["chunks"].as_u64().unwrap() > 1);

    // Every Foxglove type the view writes was validated, many times.
    for name in [
        "foxglove.FrameTransforms",
        "foxglove.PoseInFrame",
        "foxglove.SceneUpdate",
        "foxglove.Log",
    ] {
        let n = summary["validated"][name].as_u64().unwrap_or(0);
        assert!(n > 0, "no {name} message validated: {summary}");
    }
    // Schemas are distinct per type: no two topics of different types share a name.
    let names: Vec<&str> = config.drones.iter().map(|d| d.name.as_str()).collect();
    for name in &names {
        for topic in [
            view_topics::drone_pose(name),
            view_topics::drone_status(name),
        ] {
            assert!(
                summary["topics"][&topic].as_u64().unwrap_or(0) > 10,
                "{topic}: {summary}"
            );
        }
    }
    assert!(
        summary["topics"][view_topics::FLOCK_METRICS]
            .as_u64()
            .unwrap_or(0)
            > 5
    );

    // Drones are named as in the config in transforms, the scene and the log.
    let mut children = BTreeSet::new();
    for m in reader.messages_on(view_topics::TF) {
        let v = view.json(m);
        for t in v["transforms"].as_array().unwrap() {
            assert_eq!(t["parent_frame_id"], "world");
            children.insert(t["child_frame_id"].as_str().unwrap().to_string());
        }
    }
    let expected: BTreeSet<String> = names.iter().map(|n| n.to_string()).collect();
    assert_eq!(children, expected);
    let scene = reader.messages_on(view_topics::SCENE).last().unwrap();
    let v = view.json(scene);
    let ids: BTreeSet<&str> = v["entities"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["id"].as_str().unwrap())
        .collect();
    for n in &names {
        assert!(ids.contains(n), "{ids:?}");
    }
    assert!(ids.contains("geofence") && ids.contains("neighbourhood"));
    let logs: Vec<String> = reader
        .messages_on(view_topics::LOG)
        .map(|m| view.json(m)["message"].as_str().unwrap().to_string())
        .collect();
    assert!(
        logs.iter()
            .any(|l| l.starts_with("cf1: ") && l.contains("flocking")),
        "{logs:?}"
    );
    assert!(logs.iter().any(|l| l.contains("swarm phase")), "{logs:?}");
}

/// The shipped layout (`foxglove/flockd-layout.json`) plots fields that a recording of the
/// default swarm has, on topics named after its drones, and logs `/log`.
#[test]
fn shipped_layout_plots_what_recordings_hold() {
    let layout: serde_json::Value =
        serde_json::from_str(include_str!("../../foxglove/flockd-layout.json")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flight.mcap");
    let config = FlockdConfig::default_config().unwrap();
    run_sim(
        &config,
        &SimOptions {
            mission_s: Some(1.0),
            record: Some(path.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    let reader = RecordingReader::open(&path).unwrap();
    let view = JsonView::of(&reader);
    let panels = layout["configById"].as_object().unwrap();
    let mut plotted = 0;
    for (id, panel) in panels {
        for p in panel["paths"].as_array().into_iter().flatten() {
            let value = p["value"].as_str().unwrap();
            let (topic, field) = value.split_once('.').unwrap();
            let m = reader
                .messages_on(topic)
                .last()
                .unwrap_or_else(|| panic!("{id}: no messages on {topic}"));
            let v = view.json(m);
            assert!(
                v.get(field).is_some(),
                "{id}: {topic} has no field {field}: {v}"
            );
            plotted += 1;
        }
    }
    // Per drone: tracking error, link ack ratio, retries, RSSI; five flock metrics.
    assert_eq!(plotted, 4 * config.drones.len() + 5);
    assert_eq!(panels["RosOut!log"]["topicToRender"], view_topics::LOG);
    assert!(reader.messages_on(view_topics::LOG).count() > 0);
}

/// The view's drone status carries link counters, `/flock/metrics` the planning step's
/// time, `/scene` trails, `/station/events` the drones' config names, `/log` operator
/// commands; `replay --record` writes a recording with the same topics that replays again.
#[test]
fn view_has_links_planning_time_trails_names_and_replay_rerecords_it() {
    use flockd::drive::replay::{replay_file, ReplayOptions};
    use flockd::station::OperatorCommand;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flight.mcap");
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(3);
    config.flocking.k = 2;
    let report = run_sim(
        &config,
        &SimOptions {
            mission_s: Some(2.0),
            record: Some(path.clone()),
            commands: vec![(1.0, OperatorCommand::Status)],
            ..Default::default()
        },
    )
    .unwrap();
    assert!(report.finished);
    let reader = RecordingReader::open(&path).unwrap();
    let view = JsonView::of(&reader);
    let json = |m| view.json(m);

    let status = json(reader.messages_on("/drones/cf1/status").last().unwrap());
    assert!(status["link_sent"].as_u64().unwrap() > 0, "{status}");
    assert!(status["link_acked"].as_u64().unwrap() > 0, "{status}");
    let flying = reader
        .messages_on("/drones/cf1/status")
        .map(json)
        .find(|s| s["phase"] == "flocking")
        .unwrap();
    let ratio = flying["link_ack_ratio"].as_f64().unwrap();
    assert!(ratio > 0.5 && ratio <= 1.0, "{flying}");
    // The simulated radio reports no RSSI; no battery reading exists yet.
    assert!(status["rssi_dbm"].is_null() && status["battery_v"].is_null());

    let planned: Vec<f64> = reader
        .messages_on(view_topics::FLOCK_METRICS)
        .filter_map(|m| json(m)["plan_step_ms"].as_f64())
        .collect();
    assert!(!planned.is_empty() && planned.iter().all(|ms| *ms > 0.0));

    let trail = reader
        .messages_on(view_topics::SCENE)
        .map(json)
        .flat_map(|s| s["entities"].as_array().unwrap().clone())
        .filter(|e| e["id"] == "trail/cf2")
        .last()
        .expect("no trail for cf2");
    assert_eq!(trail["lines"][0]["type"], 0);
    let points = trail["lines"][0]["points"].as_array().unwrap().len();
    assert!((2..=16).contains(&points), "{points} trail points");

    let mut named = 0;
    for e in reader
        .messages_on(flockd::record::topics::STATION_EVENTS)
        .map(json)
    {
        if let Some(i) = e["drone"].as_u64() {
            assert_eq!(e["drone_name"], config.drones[i as usize].name, "{e}");
            named += 1;
        }
        for r in e["robots"].as_array().into_iter().flatten() {
            let i = r["drone"].as_u64().unwrap() as usize;
            assert_eq!(r["drone_name"], config.drones[i].name);
        }
    }
    assert!(named > 0);
    let logs: Vec<String> = reader
        .messages_on(view_topics::LOG)
        .map(|m| json(m)["message"].as_str().unwrap().to_string())
        .collect();
    assert!(
        logs.iter().any(|l| l == "operator command: status"),
        "{logs:?}"
    );

    // A replay writes the same Foxglove topics, and its recording replays again.
    let again = dir.path().join("replayed.mcap");
    let replayed = replay_file(
        &path,
        &ReplayOptions {
            record: Some(again.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(replayed.matched, "{:?}", replayed.first_mismatch);
    assert_eq!(replayed.recording_written.as_ref(), Some(&again));
    let rerecorded = RecordingReader::open(&again).unwrap();
    assert!(rerecorded.is_complete());
    for topic in [
        view_topics::TF,
        view_topics::SCENE,
        view_topics::LOG,
        view_topics::FLOCK_METRICS,
        "/drones/cf3/pose",
        "/drones/cf3/status",
        "/mocap/frames",
    ] {
        assert_eq!(
            rerecorded.messages_on(topic).count(),
            reader.messages_on(topic).count(),
            "{topic}"
        );
    }
    let twice = replay_file(&again, &ReplayOptions::default()).unwrap();
    assert!(twice.matched, "{:?}", twice.first_mismatch);
    assert_eq!(twice.events_recorded, replayed.events_recorded);
}
