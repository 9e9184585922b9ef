//! `flockd check` through the built binary: explains good configs, names file/line/key of bad ones.

use crate::common::bin::flockd;
use crate::common::configs::config_path;

#[test]
fn check_explains_the_default_config() {
    let path = config_path("default.toml");
    let out = flockd().arg("check").arg(&path).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("config OK: 10 drones, 1 radio\n"), "{text}");
    // Nothing to warn about in the shipped config (the presets' Morse numbers are not the
    // user's), and counts are singular where they are one.
    assert!(text.contains("\nno warnings\n"), "{text}");
    // The budget arithmetic for 10 drones at 100 Hz poses and 50 Hz setpoints.
    assert!(
        text.contains("⌈10/2⌉·100 + 10·50 = 500 + 500 = 1000 packets/s of 1300"),
        "{text}"
    );
    // What each drone will get: the full rates, staggered.
    assert!(
        text.contains("each drone gets 50.0 Hz setpoints + 100.0 Hz poses, staggered"),
        "{text}"
    );
    assert!(text.contains("full rates"), "{text}");
}

#[test]
fn check_keeps_drone_columns_aligned_past_index_ten() {
    let out = flockd()
        .arg("check")
        .arg(config_path("sim_50.toml"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let rows: Vec<&str> = text
        .lines()
        .filter(|l| l.trim_start().starts_with('['))
        .collect();
    assert_eq!(rows.len(), 50, "{text}");
    for column in [" radio ", " body ", " start "] {
        let at = |l: &str| l.find(column).unwrap();
        assert!(
            rows.iter().all(|l| at(l) == at(rows[0])),
            "{column}: {text}"
        );
    }
}

#[test]
fn check_rejects_a_malformed_config_with_location() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(
        &path,
        "[[drones]]\nname = \"a\"\nuri = \"radio://0/200/2M/E7E7E7E701\"\ninitial_position = [0.0, 0.0, 0.0]\n",
    )
    .unwrap();
    let out = flockd().arg("check").arg(&path).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("bad.toml:3:"), "{err}");
    assert!(err.contains("drones[0].uri"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn check_reports_a_missing_file() {
    let out = flockd()
        .arg("check")
        .arg("/nonexistent/flockd.toml")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("/nonexistent/flockd.toml"), "{err}");
}
