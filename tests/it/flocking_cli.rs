//! `flockd plan`, `flockd bench plan` and `flockd flock` end to end (the real binary).

use crate::common::bin::flockd;

#[test]
fn plan_prints_the_documented_json() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.json");
    std::fs::write(
        &scene,
        r#"{"preset": "released", "params": {}, "k": 2, "robots": [
            {"position": [0, 0, 0], "velocity": [0, 0, 0]},
            {"position": [1, 0, 0], "velocity": [0.2, 0, 0]},
            {"position": [0, 1.5, 0], "velocity": [0, 0, 0]},
            {"position": [5, 5, 0], "velocity": [0, 0, 0], "status": "obstacle"}]}"#,
    )
    .unwrap();
    let out = flockd()
        .args(["plan", "--scene"])
        .arg(&scene)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let robots = v["robots"].as_array().unwrap();
    assert_eq!(robots.len(), 4);
    assert!(v["timing_ms"].as_f64().unwrap() >= 0.0);
    for (i, r) in robots.iter().take(3).enumerate() {
        assert_eq!(r["root"], i);
        assert_eq!(r["neighbors"][0], i);
        assert_eq!(r["neighbors"].as_array().unwrap().len(), 3);
        let label = r["label_index"].as_u64().unwrap() as usize;
        assert!(label < 25);
        // released: executed acceleration is u/2 with u on the 5×5 lattice, x outer.
        let ax = r["acceleration"][0].as_f64().unwrap();
        let ay = r["acceleration"][1].as_f64().unwrap();
        assert_eq!(ax, (-1.0 + 0.5 * (label / 5) as f64) / 2.0);
        assert_eq!(ay, (-1.0 + 0.5 * (label % 5) as f64) / 2.0);
        assert!(r["sweeps"].as_u64().unwrap() >= 1);
        assert!(r["node_updates"].as_u64().unwrap() >= 3);
        assert!(r["final_kl"].as_f64().is_some());
    }
    assert!(robots[3]["label_index"].is_null());
    assert_eq!(robots[3]["neighbors"].as_array().unwrap().len(), 0);
}

#[test]
fn plan_rejects_bad_scenes_with_a_clear_line() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (r#"{"robots": [], "k": 3, "x": 1}"#, "unknown field `x`"),
        (
            r#"{"k": 3, "robots": [{"position": [0,0,0], "velocity": [0,0,0]}]}"#,
            "flocking.k",
        ),
        (
            r#"{"robots": [{"position": [0,0], "velocity": [0,0,0]}]}"#,
            "line 1",
        ),
        (
            r#"{"params": {"d_u": 0.3}, "k": 1, "robots": [{"position": [0,0,0], "velocity": [0,0,0]}, {"position": [1,0,0], "velocity": [0,0,0]}]}"#,
            "flocking.params.d_u",
        ),
    ];
    for (text, needle) in cases {
        let scene = dir.path().join("bad.json");
        std::fs::write(&scene, text).unwrap();
        let out = flockd()
            .args(["plan", "--scene"])
            .arg(&scene)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{text}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains(needle) && err.contains("bad.json"),
            "{text}: {err}"
        );
    }
    let out = flockd()
        .args(["plan", "--scene", "/nonexistent/scene.json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn bench_plan_prints_median_and_p99() {
    let out = flockd()
        .args([
            "bench",
            "plan",
            "--robots",
            "20",
            "--k",
            "3",
            "--labels",
            "9",
            "--dims",
            "2",
            "--periods",
            "2",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["robots"], 20);
    assert_eq!(v["whole_swarm_ms"]["samples"], 2);
    assert!(v["whole_swarm_ms"]["median"].as_f64().unwrap() > 0.0);
    assert!(v["per_neighbourhood_ms"]["p99"].as_f64().unwrap() > 0.0);
    let bad = flockd()
        .args(["bench", "plan", "--labels", "24"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
}

#[test]
fn flock_writes_metrics_summary_and_pictures() {
    let dir = tempfile::tempdir().unwrap();
    // A metrics file of an earlier run with another controller, and a file flockd never
    // writes: the first goes, the second stays.
    std::fs::write(dir.path().join("metrics_boids.csv"), "stale").unwrap();
    std::fs::write(dir.path().join("notes.txt"), "mine").unwrap();
    let out = flockd()
        .args([
            "flock",
            "--controllers",
            "mfa:flockd,vicsek",
            "--robots",
            "5",
            "--duration",
            "4",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["controllers"].as_array().unwrap().len(), 2);
    assert_eq!(summary["controllers"][0]["controller"], "mfa/flockd");
    // The 20 s default window of a 4 s run covers what the run has: its real length.
    let window = summary["controllers"][0]["window"]["seconds"]
        .as_f64()
        .unwrap();
    assert!(window > 3.0 && window <= 4.0, "{window}");
    assert!(!dir.path().join("metrics_boids.csv").exists());
    assert!(dir.path().join("notes.txt").exists());
    for f in [
        "metrics_mfa_flockd.csv",
        "metrics_vicsek.csv",
        "snapshots.svg",
        "distance_velocity.svg",
    ] {
        assert!(dir.path().join(f).exists(), "{f} missing");
    }
    let csv = std::fs::read_to_string(dir.path().join("metrics_mfa_flockd.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + 20,
        "header + one row per 5 Hz tick over 4 s"
    );
    let svg = std::fs::read_to_string(dir.path().join("snapshots.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("t = 0 s"));
    // Axes with units and the arrows' legend with their scale.
    for text in [
        "x (m)",
        "y (m)",
        "velocity × 1 s",
        "acceleration × 1 s²",
        "trail",
    ] {
        assert!(svg.contains(text), "snapshots.svg lacks {text:?}");
    }
    let lines = std::fs::read_to_string(dir.path().join("distance_velocity.svg")).unwrap();
    assert!(lines.contains("time (s)") && lines.contains("(m/s)"));
    let bad = flockd()
        .args(["flock", "--controllers", "nope"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
}
