//! Numeric flags and out-of-range config values through the built binary: refused before
//! anything starts, with the flag (or file:line:key) and the allowed range on one line, and
//! never a panic (exit status 101).

use std::process::Output;

use crate::common::bin::flockd;
use crate::common::configs::{config_path, TWO_DRONES};

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// `flockd args…` exits with status 2 and its first stderr line names `flag` and `range`.
fn refuses_flag(args: &[&str], flag: &str, range: &str) {
    let out = flockd().args(args).output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    let first = err.lines().next().unwrap_or_default();
    assert!(first.contains(flag), "{args:?}: {err}");
    assert!(first.contains(range), "{args:?}: {err}");
}

#[test]
fn flags_that_panicked_are_refused_with_their_range() {
    let default = config_path("default.toml");
    let default = default.to_str().unwrap();
    refuses_flag(
        &["sim", "--duration", "1e20"],
        "--duration",
        "[0, 604800] s",
    );
    for v in ["1e300", "nan"] {
        refuses_flag(
            &["fly", default, "--time-limit", v],
            "--time-limit",
            "(0, 604800] s",
        );
    }
    refuses_flag(
        &["replay", "missing.mcap", "--speed", "1e-300"],
        "--speed",
        "[0.01, 1000]",
    );
    refuses_flag(
        &["bench", "plan", "--robots", "18446744073709551615"],
        "--robots",
        "[2, 1000000]",
    );
    refuses_flag(
        &["flock", "--robots", "18446744073709551615"],
        "--robots",
        "[2, 10000]",
    );
}

#[test]
fn flags_are_named_as_the_user_wrote_them() {
    refuses_flag(&["flock", "--dims", "5"], "--dims", "[2, 3]");
    refuses_flag(
        &["sim-check", "--bench", "--bench-drones", "0"],
        "--bench-drones",
        "[1, 200]",
    );
}

#[test]
fn an_unknown_replay_preset_is_blamed_on_preset() {
    let config = flockd::config::FlockdConfig::default_config().unwrap();
    let options = flockd::drive::replay::ReplayOptions {
        preset: Some("bogus".into()),
        ..Default::default()
    };
    let e = flockd::drive::replay::replanned_config(&config, &options).unwrap_err();
    assert!(e.to_string().starts_with("--preset bogus: "), "{e}");
}

#[test]
fn check_and_sim_refuse_a_panicking_value_with_its_location() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.toml");
    let text = format!("{TWO_DRONES}\n[flight]\ntakeoff_duration_s = 1e300\n");
    std::fs::write(&path, &text).unwrap();
    let line = text
        .lines()
        .position(|l| l.starts_with("takeoff_duration_s"))
        .unwrap()
        + 1;
    for command in ["check", "sim"] {
        let out = flockd().arg(command).arg(&path).output().unwrap();
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{command}: {err}");
        assert_eq!(err.lines().count(), 1, "{command}: {err}");
        assert!(
            err.contains(&format!("huge.toml:{line}:")),
            "{command}: {err}"
        );
        assert!(
            err.contains("flight.takeoff_duration_s"),
            "{command}: {err}"
        );
        assert!(err.contains("[0.5, 60] s"), "{command}: {err}");
    }
}

#[test]
fn check_refuses_a_simulated_mocap_value_that_sim_refused_late() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mocap.toml");
    let text = format!("{TWO_DRONES}\n[mocap]\nkind = \"sim\"\nrate_hz = 0.0\n");
    std::fs::write(&path, &text).unwrap();
    let out = flockd().arg("check").arg(&path).output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    let line = text.lines().position(|l| l.starts_with("rate_hz")).unwrap() + 1;
    assert!(err.contains(&format!("mocap.toml:{line}:")), "{err}");
    assert!(err.contains("mocap.rate_hz"), "{err}");
}
