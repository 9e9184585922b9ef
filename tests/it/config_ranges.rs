//! The range table (`flockd::config::ranges`): every numeric key has a range, every value
//! outside it is refused at its key and line, and the cases once measured to panic, hang or
//! pass silently are refused with the range.

use flockd::config::ranges::{self, config_limit, pattern_of, Bound, Limit, FLOCKING_PREFIX};
use flockd::config::{ConfigError, FlockdConfig};

use crate::common::configs::{every_key_fixtures, TWO_DRONES};
use crate::common::toml_paths::{line_of, line_of_value, numeric_leaves, with_raw_value};

/// A fixture as the loader writes it back: every key present, defaults included.
fn full_text(fixture: &str) -> String {
    FlockdConfig::from_toml_str(fixture, "fixture.toml")
        .unwrap_or_else(|e| panic!("fixture does not load: {e}"))
        .to_toml_string()
        .unwrap()
}

/// A float as TOML writes it.
pub fn toml_float(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v == f64::INFINITY {
        "inf".into()
    } else if v == f64::NEG_INFINITY {
        "-inf".into()
    } else {
        format!("{v:?}")
    }
}

fn error_of(text: &str) -> ConfigError {
    FlockdConfig::from_toml_str(text, "bad.toml").unwrap_err()
}

#[test]
fn every_numeric_key_has_a_range_and_every_range_is_checked() {
    for (name, fixture) in every_key_fixtures() {
        let text = full_text(&fixture);
        let config = FlockdConfig::from_toml_str(&text, name).unwrap();
        let mut leaves: Vec<String> = numeric_leaves(&text)
            .into_iter()
            .map(|(p, _)| p)
            .filter(|p| !p.starts_with(FLOCKING_PREFIX))
            .collect();
        for p in &leaves {
            assert!(
                config_limit(p).is_some(),
                "{name}: `{p}` has no range in config::ranges"
            );
        }
        let mut checked: Vec<String> = config
            .numeric_values()
            .into_iter()
            .map(|v| v.key_path)
            .collect();
        leaves.sort();
        checked.sort();
        assert_eq!(
            checked, leaves,
            "{name}: the range check misses or invents keys"
        );
    }
}

/// Values just outside `limit` (whole numbers for an integer key), and the ones outside
/// every range.
fn outside(limit: &Limit, integer: bool) -> Vec<f64> {
    let mut out = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
    let step = |m: f64| {
        if integer {
            1.0
        } else {
            m.abs().max(1.0) * 1e-3
        }
    };
    match limit.min {
        Bound::Inclusive(m) if m > -1e18 => out.push(m - step(m)),
        Bound::Exclusive(m) => out.push(m),
        _ => {}
    }
    match limit.max {
        Bound::Inclusive(m) if m < 1e18 => out.push(m + step(m)),
        Bound::Exclusive(m) => out.push(m),
        _ => {}
    }
    out
}

#[test]
fn every_value_outside_its_range_is_refused_at_its_key_and_line() {
    for (name, fixture) in every_key_fixtures() {
        let text = full_text(&fixture);
        for (path, integer) in numeric_leaves(&text) {
            let Some(limit) = config_limit(&path) else {
                continue;
            };
            for v in outside(limit, integer) {
                let raw = if integer && v.is_finite() {
                    format!("{}", v.floor() as i64)
                } else {
                    toml_float(v)
                };
                let bad = with_raw_value(&text, &path, &raw).unwrap();
                let e = error_of(&bad);
                assert_eq!(e.key_path, path, "{name}: {path} = {raw}: {e}");
                let line = line_of_value(&text, &path).unwrap();
                assert_eq!(e.line, Some(line), "{name}: {path} = {raw}: {e}");
                if !integer {
                    assert!(e.to_string().contains(&limit.range_text()), "{e}");
                }
            }
        }
    }
}

/// `TWO_DRONES` with `table` holding `key = value`; the error names `table.key`, its line
/// and the range.
fn refused(table: &str, key: &str, value: &str) -> ConfigError {
    let text = format!("{TWO_DRONES}\n[{table}]\n{key} = {value}\n");
    let e = error_of(&text);
    assert_eq!(e.key_path, format!("{table}.{key}"), "{e}");
    let line = text
        .lines()
        .position(|l| l.starts_with(&format!("{key} =")))
        .unwrap()
        + 1;
    assert_eq!(e.line, Some(line), "{e}");
    let shown = e.to_string();
    assert!(shown.starts_with(&format!("bad.toml:{line}:")), "{shown}");
    assert!(shown.contains("allowed range"), "{shown}");
    e
}

#[test]
fn durations_that_panicked_are_refused() {
    for (table, key) in [
        ("flight", "takeoff_duration_s"),
        ("flight", "land_duration_s"),
        ("flight", "mission_duration_s"),
        ("failsafe", "tracking_stale_s"),
        ("failsafe", "link_lost_s"),
        ("sim", "link_latency_ms"),
    ] {
        refused(table, key, "1e300");
    }
    let text = format!("{TWO_DRONES}\n[mocap]\nkind = \"sim\"\nlatency_ms = 1e300\n");
    let e = error_of(&text);
    assert_eq!(e.key_path, "mocap.latency_ms", "{e}");
    assert_eq!(e.line, line_of(&text, "latency_ms"), "{e}");
}

#[test]
fn rates_that_panicked_or_hung_are_refused() {
    for key in ["planning_hz", "pose_hz", "status_hz"] {
        refused("rates", key, "1e-300");
    }
    refused("rates", "pose_hz", "1e12");
    refused("rates", "setpoint_hz", "1e12");
    refused("rates", "status_hz", "1e9");
    let text = format!(
        "{TWO_DRONES}\n[[radios]]\nname = \"radio0\"\nuri = \"sim://0\"\nbudget_packets_per_s = 1e-300\n"
    );
    let e = error_of(&text);
    assert_eq!(e.key_path, "radios[0].budget_packets_per_s", "{e}");
    assert_eq!(e.line, line_of(&text, "1e-300"), "{e}");
}

#[test]
fn a_physics_step_that_hung_is_refused() {
    let e = refused("sim", "physics_dt_s", "1e-9");
    assert!(e.to_string().contains("[1e-5, 0.01] s"), "{e}");
}

#[test]
fn values_accepted_silently_are_refused() {
    refused("limits", "max_speed_m_s", "1e300");
    refused("limits", "max_acceleration_m_s2", "1e308");
    refused("failsafe", "link_lost_s", "1e9");
    refused("flight", "height_m", "1e299");
    refused("flight", "height_m", "1e-300");
}

#[test]
fn a_long_link_loss_timer_is_a_warning() {
    let text = format!("{TWO_DRONES}\n[failsafe]\nlink_lost_s = 5.0\n");
    let (_, warnings) = FlockdConfig::from_toml_str_with_warnings(&text, "w.toml").unwrap();
    assert!(
        warnings
            .iter()
            .any(|w| w.key_path == "failsafe.link_lost_s" && w.message.contains("2 s")),
        "{warnings:?}"
    );
}

#[test]
fn an_outage_of_an_unknown_body_and_a_nan_start_are_refused() {
    let outage = |body: &str, from: &str| {
        format!(
            "{TWO_DRONES}\n[mocap]\nkind = \"sim\"\n\n[[mocap.outages]]\nbody = \"{body}\"\nfrom_s = {from}\n"
        )
    };
    let text = outage("ghost", "1.0");
    let e = error_of(&text);
    assert_eq!(e.key_path, "mocap.outages[0].body", "{e}");
    assert_eq!(e.line, line_of(&text, "ghost"), "{e}");
    assert!(e.to_string().contains("ghost"), "{e}");

    let text = outage("a", "nan");
    let e = error_of(&text);
    assert_eq!(e.key_path, "mocap.outages[0].from_s", "{e}");
    assert_eq!(e.line, line_of(&text, "from_s"), "{e}");
}

#[test]
fn a_drone_starting_at_the_geofence_top_is_refused() {
    let text = TWO_DRONES.replace("[1.0, 0.0, 0.0]", "[1.0, 0.0, 2.4]");
    let e = error_of(&text);
    assert_eq!(e.key_path, "drones[1].initial_position", "{e}");
    assert_eq!(e.line, line_of(&text, "2.4"), "{e}");
    assert!(e.to_string().contains("flight.height_m"), "{e}");
    let text = TWO_DRONES.replace("[1.0, 0.0, 0.0]", "[1.0, 0.0, 2.6]");
    let e = error_of(&text);
    assert!(e.to_string().contains("outside the geofence"), "{e}");
}

#[test]
fn simulated_mocap_values_that_failed_late_are_refused_by_the_loader() {
    for (key, value) in [
        ("position_noise_m", "nan"),
        ("rate_hz", "0.0"),
        ("latency_ms", "-5.0"),
        ("dropout_probability", "-0.5"),
    ] {
        let text = format!("{TWO_DRONES}\n[mocap]\nkind = \"sim\"\n{key} = {value}\n");
        let e = error_of(&text);
        assert_eq!(e.key_path, format!("mocap.{key}"), "{e}");
        assert_eq!(e.line, line_of(&text, &format!("{key} =")), "{e}");
        assert!(e.to_string().contains("allowed range"), "{e}");
    }
}

#[test]
fn a_wrong_type_inside_mocap_names_the_key_and_its_line() {
    let text = format!("{TWO_DRONES}\n[mocap]\nkind = \"sim\"\nrate_hz = \"fast\"\n");
    let e = error_of(&text);
    assert_eq!(e.key_path, "mocap.rate_hz", "{e}");
    assert_eq!(e.line, line_of(&text, "\"fast\""), "{e}");

    let text = format!("{TWO_DRONES}\n[mocap]\nkind = \"natnet\"\nserver = \"10.0.0.1\"\n\n[mocap.validation]\nmax_age_ms = \"old\"\n");
    let e = error_of(&text);
    assert_eq!(e.key_path, "mocap.validation.max_age_ms", "{e}");
    assert_eq!(e.line, line_of(&text, "\"old\""), "{e}");

    let text = format!("{TWO_DRONES}\n[mocap]\nkind = \"natnet\"\n");
    let e = error_of(&text);
    assert_eq!(e.key_path, "mocap.server", "{e}");
}

#[test]
fn a_file_with_only_mocap_misses_the_drones_at_the_top() {
    let e = error_of("[mocap]\nkind = \"sim\"\nrate_hz = 100.0\n");
    assert_eq!(e.key_path, "drones", "{e}");
    assert!(e.to_string().contains("missing field `drones`"), "{e}");
}

#[test]
fn the_readme_shows_the_range_table() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    assert!(
        readme.contains(&ranges::markdown_table()),
        "README.md's range table differs from config::ranges::markdown_table(); paste:\n{}",
        ranges::markdown_table()
    );
}

#[test]
fn flag_limits_name_their_command_and_flag() {
    for l in ranges::FLAG_LIMITS {
        let (command, flag) = l.key.rsplit_once(' ').unwrap();
        assert!(!command.is_empty() && flag.starts_with("--"), "{}", l.key);
        assert_eq!(pattern_of(l.key), l.key);
    }
}
