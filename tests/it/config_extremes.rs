//! Extreme values for every key of a config (±0, ±1e-300, ±1e300, NaN, ±∞, huge integers,
//! wrong types, random numbers): the loader never panics or hangs, refuses what is outside
//! a range with a located one-line error, and what it accepts is inside every range. A few
//! keys at the ends of their ranges also fly a short simulation.

use flockd::config::ranges::config_limit;
use flockd::config::FlockdConfig;
use flockd::drive::sim::{run_sim, SimOptions};
use proptest::prelude::*;

use crate::common::configs::{every_key_fixtures, TWO_DRONES};
use crate::common::toml_paths::{scalar_leaves, with_raw_value};
use crate::config_ranges::toml_float;

/// Every (fixture text, key path) pair, `flocking` included.
fn cases() -> Vec<(String, String)> {
    let mut out = Vec::new();
    for (_, fixture) in every_key_fixtures() {
        let text = FlockdConfig::from_toml_str(&fixture, "fixture.toml")
            .unwrap()
            .to_toml_string()
            .unwrap();
        for (path, _) in scalar_leaves(&text) {
            out.push((text.clone(), path));
        }
    }
    out
}

const EXTREMES: &[&str] = &[
    "0.0",
    "-0.0",
    "1e-300",
    "-1e-300",
    "1e300",
    "-1e300",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "0",
    "-1",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551615",
    "4294967296",
    "\"fast\"",
    "true",
    "[1.0]",
    "{ x = 1 }",
    "1979-05-27",
];

/// The number a raw TOML value stands for, when it is one.
fn number(raw: &str) -> Option<f64> {
    match raw {
        "nan" | "-nan" => Some(f64::NAN),
        "inf" => Some(f64::INFINITY),
        "-inf" => Some(f64::NEG_INFINITY),
        _ => raw.parse().ok(),
    }
}

/// Load `text` with `path` set to `raw` and check the contract.
fn check_one(text: &str, path: &str, raw: &str) {
    let Some(bad) = with_raw_value(text, path, raw) else {
        return;
    };
    match FlockdConfig::from_toml_str(&bad, "x.toml") {
        Ok(config) => {
            for v in config.numeric_values() {
                assert!(
                    v.limit.contains(v.value),
                    "{path} = {raw}: accepted {} = {} outside {}",
                    v.key_path,
                    v.value,
                    v.limit.range_text()
                );
            }
        }
        Err(e) => {
            let shown = e.to_string();
            assert!(shown.starts_with("x.toml:"), "{path} = {raw}: {shown}");
            assert!(e.line.is_some(), "{path} = {raw}: no line: {shown}");
            assert!(!shown.contains('\n'), "{path} = {raw}: {shown}");
            // A number outside the key's range is blamed on the key itself (a drill's
            // wrong type is blamed on its `[[sim.faults]]` entry: the tag hides the key;
            // a number beyond i64 or f64 is not TOML and has no key path at all).
            let toml_number = toml::from_str::<toml::Table>(&format!("v = {raw}")).is_ok();
            if let (Some(limit), Some(v)) = (config_limit(path), number(raw)) {
                if !limit.contains(v) && toml_number && !path.starts_with("sim.faults[") {
                    assert_eq!(e.key_path, path, "{path} = {raw}: {shown}");
                }
            }
        }
    }
}

#[test]
fn every_key_survives_every_extreme() {
    for (text, path) in cases() {
        for raw in EXTREMES {
            check_one(&text, &path, raw);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn every_key_survives_random_numbers(
        pick in any::<prop::sample::Index>(),
        raw in prop_oneof![
            any::<f64>().prop_map(toml_float),
            any::<i64>().prop_map(|i| i.to_string()),
            (-350i32..350).prop_map(|e| format!("1e{e}")),
            prop::sample::select(EXTREMES).prop_map(str::to_string),
        ],
    ) {
        let cases = cases();
        let (text, path) = pick.get(&cases);
        check_one(text, path, &raw);
    }
}

#[test]
fn keys_at_the_ends_of_their_ranges_fly_a_short_simulation() {
    for (table, key, value) in [
        ("rates", "pose_hz", "1000.0"),
        ("rates", "status_hz", "100.0"),
        ("failsafe", "link_lost_s", "10.0"),
        ("sim", "link_latency_ms", "1000.0"),
        ("flight", "mission_duration_s", "604800.0"),
    ] {
        let text = format!("{TWO_DRONES}\n[{table}]\n{key} = {value}\n");
        let config = FlockdConfig::from_toml_str(&text, "edge.toml")
            .unwrap_or_else(|e| panic!("{table}.{key} = {value}: {e}"));
        let options = SimOptions {
            mission_s: Some(1.0),
            time_limit_s: 8.0,
            ..SimOptions::default()
        };
        let report =
            run_sim(&config, &options).unwrap_or_else(|e| panic!("{table}.{key} = {value}: {e}"));
        assert!(
            report.sim_time_s <= 8.01,
            "{table}.{key}: {}",
            report.sim_time_s
        );
    }
}
