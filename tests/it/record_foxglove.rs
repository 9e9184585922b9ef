//! A `sim` recording seen by tools other than flockd: the python `mcap` reader reads every
//! message, and every `foxglove.*` message validates against Foxglove's official JSON
//! schemas (npm `@foxglove/schemas`, exported with node). Drones carry their config names.
//!
//! Needs python3 with `mcap` and `jsonschema`, node, and the schemas package, which
//! `scripts/setup.sh` installs under `$FLOCKD_TOOLS_DIR` (default `~/.cache/flockd`). Skips
//! with a message when one is missing outside CI; under CI (`CI` set) it fails instead.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

use flockd::config::FlockdConfig;
use flockd::drive::sim::{run_sim, SimOptions};
use flockd::record::view::topics as view_topics;
use flockd::record::RecordingReader;

fn schemas_package() -> PathBuf {
    let tools = std::env::var_os("FLOCKD_TOOLS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(std::env::var_os("HOME").unwrap_or_default()).join(".cache/flockd")
        });
    tools.join("foxglove-schemas/node_modules/@foxglove/schemas")
}

fn tools_available(package: &Path) -> bool {
    let python = Command::new("python3")
        .args(["-c", "import mcap.reader, jsonschema"])
        .output()
        .is_ok_and(|o| o.status.success());
    let node = Command::new("node")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    let ok = python && node && package.join("package.json").exists();
    if !ok {
        assert!(
            std::env::var_os("CI").is_none(),
            "python3 (mcap, jsonschema), node or {} missing under CI: .ci/run installs them (scripts/setup.sh)",
            package.display()
        );
        eprintln!(
            "SKIPPED record_foxglove: python3 with mcap and jsonschema, node, or {} missing (run scripts/setup.sh)",
            package.display()
        );
    }
    ok
}

/// Foxglove's official JSON schemas, by name (`SceneUpdate`, …), written to `out`.
fn export_schemas(package: &Path, out: &Path) {
    let script = format!(
        "process.stdout.write(JSON.stringify(require({:?})))",
        package.join("jsonschema").display().to_string()
    );
    let o = Command::new("node").args(["-e", &script]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(out, &o.stdout).unwrap();
}

#[test]
fn sim_recording_validates_against_foxglove_schemas_and_reads_in_python() {
    let package = schemas_package();
    if !tools_available(&package) {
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
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        for t in v["transforms"].as_array().unwrap() {
            assert_eq!(t["parent_frame_id"], "world");
            children.insert(t["child_frame_id"].as_str().unwrap().to_string());
        }
    }
    let expected: BTreeSet<String> = names.iter().map(|n| n.to_string()).collect();
    assert_eq!(children, expected);
    let scene = reader.messages_on(view_topics::SCENE).last().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&scene.data).unwrap();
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
        .map(|m| {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            v["message"].as_str().unwrap().to_string()
        })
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
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert!(
                v.get(field).is_some(),
                "{id}: {topic} has no field {field}: {v}"
            );
            plotted += 1;
        }
    }
    assert_eq!(plotted, config.drones.len() + 5);
    assert_eq!(panels["RosOut!log"]["topicToRender"], view_topics::LOG);
    assert!(reader.messages_on(view_topics::LOG).count() > 0);
}
