//! Every file in `configs/` loads and validates; errors name file, key path and line.

use flockd::config::{ConfigErrorKind, FlockdConfig, DEFAULT_CONFIG_TOML};

use crate::common::configs::configs_dir;

#[test]
fn every_config_file_loads() {
    let mut count = 0;
    for entry in std::fs::read_dir(configs_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let (config, _warnings) = FlockdConfig::load_with_warnings(&path)
            .unwrap_or_else(|e| panic!("{} does not load: {e}", path.display()));
        assert!(!config.drones.is_empty());
        // Budgets of the shipped configs are respected.
        for load in config.radio_loads().unwrap() {
            assert!(
                load.total_packets_per_s <= load.budget_packets_per_s,
                "{}: radio {} over budget",
                path.display(),
                load.name
            );
        }
        // Round trip through TOML gives the same config.
        let text = config.to_toml_string().unwrap();
        let again = FlockdConfig::from_toml_str(&text, "roundtrip").unwrap();
        assert_eq!(again, config, "{}", path.display());
        count += 1;
    }
    assert!(count >= 4, "expected at least 4 configs, found {count}");
}

#[test]
fn default_config_is_ten_sim_drones_with_mfa() {
    let c = FlockdConfig::default_config().unwrap();
    assert_eq!(c.drones.len(), 10);
    assert_eq!(c.flocking.controller, flockd::flocking::ControllerKind::Mfa);
    assert!(c.drones.iter().all(|d| d.uri.starts_with("sim://")));
    let on_disk = std::fs::read_to_string(configs_dir().join("default.toml")).unwrap();
    assert_eq!(on_disk, DEFAULT_CONFIG_TOML);
}

#[test]
fn sim_50_splits_over_two_radios() {
    let c = FlockdConfig::load(&configs_dir().join("sim_50.toml")).unwrap();
    let loads = c.radio_loads().unwrap();
    assert_eq!(loads.len(), 2);
    assert_eq!(loads[0].drones.len(), 25);
    assert_eq!(loads[1].drones.len(), 25);
    // ⌈25/2⌉·30 + 25·20 = 390 + 500
    assert_eq!(loads[0].total_packets_per_s, 890.0);
}

const MINIMAL: &str = r#"
[[drones]]
name = "a"
uri = "sim://0/E7E7E7E701"
initial_position = [0.0, 0.0, 0.0]

[[drones]]
name = "b"
uri = "sim://0/E7E7E7E702"
initial_position = [1.0, 0.0, 0.0]
"#;

#[test]
fn minimal_config_gets_defaults() {
    let mut text = MINIMAL.to_string();
    text.push_str("[flocking]\nk = 1\n");
    let c = FlockdConfig::from_toml_str(&text, "min.toml").unwrap();
    assert_eq!(c.radios.len(), 1);
    assert_eq!(c.rates.setpoint_hz, 50.0);
    assert_eq!(c.drone_radio_indices().unwrap(), vec![0, 0]);
}

fn error_of(text: &str) -> flockd::config::ConfigError {
    FlockdConfig::from_toml_str(text, "bad.toml").unwrap_err()
}

#[test]
fn unknown_key_names_path_and_line() {
    let text = format!("{MINIMAL}\n[flocking]\nk = 1\n\n[geofence]\nminimum = [0.0, 0.0, 0.0]\n");
    let e = error_of(&text);
    assert!(matches!(e.kind, ConfigErrorKind::Parse(_)));
    assert_eq!(e.key_path, "geofence.minimum");
    let line = text.lines().position(|l| l.starts_with("minimum")).unwrap() + 1;
    assert_eq!(e.line, Some(line));
    let shown = e.to_string();
    assert!(shown.starts_with(&format!("bad.toml:{line}:")), "{shown}");
    assert!(shown.contains("unknown field"), "{shown}");
}

#[test]
fn wrong_type_in_array_of_tables_names_index() {
    let text = MINIMAL.replace(
        "initial_position = [1.0, 0.0, 0.0]",
        "initial_position = \"here\"",
    );
    let e = error_of(&text);
    assert_eq!(e.key_path, "drones[1].initial_position", "{e}");
    let line = text.lines().position(|l| l.contains("\"here\"")).unwrap() + 1;
    assert_eq!(e.line, Some(line));
}

#[test]
fn missing_key_is_named() {
    let text = MINIMAL.replace("name = \"b\"\n", "");
    let e = error_of(&text);
    assert!(e.key_path.ends_with("name"), "{e}");
    assert!(e.to_string().contains("missing field"), "{e}");
}

#[test]
fn invalid_uri_is_located() {
    let text =
        format!("{MINIMAL}\n[flocking]\nk = 1\n").replace("sim://0/E7E7E7E702", "sim://0/E7E7ZZ");
    let e = error_of(&text);
    assert!(matches!(e.kind, ConfigErrorKind::Invalid(_)));
    assert_eq!(e.key_path, "drones[1].uri");
    let line = text.lines().position(|l| l.contains("E7E7ZZ")).unwrap() + 1;
    assert_eq!(e.line, Some(line), "{e}");
}

#[test]
fn duplicate_names_and_addresses() {
    let dup_name =
        format!("{MINIMAL}\n[flocking]\nk = 1\n").replace("name = \"b\"", "name = \"a\"");
    let e = error_of(&dup_name);
    assert_eq!(e.key_path, "drones[1].name");
    assert!(e.to_string().contains("duplicate"), "{e}");

    let dup_addr = format!("{MINIMAL}\n[flocking]\nk = 1\n").replace("E7E7E7E702", "E7E7E7E701");
    let e = error_of(&dup_addr);
    assert_eq!(e.key_path, "drones[1].uri");
    assert!(e.to_string().contains("same radio and address"), "{e}");
}

#[test]
fn k_not_below_n_is_refused() {
    let text = format!("{MINIMAL}\n[flocking]\nk = 2\n");
    let e = error_of(&text);
    assert_eq!(e.key_path, "flocking.k");
    let line = text.lines().position(|l| l.starts_with("k = 2")).unwrap() + 1;
    assert_eq!(e.line, Some(line));
}

#[test]
fn inverted_geofence_is_refused() {
    let text = format!(
        "{MINIMAL}\n[flocking]\nk = 1\n[geofence]\nmin = [-1.0, -1.0, 2.0]\nmax = [1.0, 1.0, 1.0]\n"
    );
    let e = error_of(&text);
    assert_eq!(e.key_path, "geofence.max");
    assert!(e.to_string().contains("inverted on z"), "{e}");
}

#[test]
fn radio_without_drones_is_refused() {
    let text = format!(
        "{MINIMAL}\n[flocking]\nk = 1\n[[radios]]\nname = \"r0\"\nuri = \"sim://0\"\n[[radios]]\nname = \"r1\"\nuri = \"sim://1\"\n"
    );
    let e = error_of(&text);
    assert_eq!(e.key_path, "radios[1]");
    assert!(e.to_string().contains("carries no drones"), "{e}");
}

#[test]
fn drone_on_unknown_radio_is_refused() {
    let text = format!("{MINIMAL}\n[flocking]\nk = 1\n")
        .replace("sim://0/E7E7E7E702", "radio://0/80/2M/E7E7E7E702");
    let e = error_of(&text);
    assert_eq!(e.key_path, "drones[1].uri");
    assert!(e.to_string().contains("no radio"), "{e}");
}

#[test]
fn over_budget_is_a_warning_and_below_the_floor_an_error() {
    let with_budget = |budget: f64| {
        format!("{MINIMAL}\n[flocking]\nk = 1\n[[radios]]\nname = \"r0\"\nuri = \"sim://0\"\nbudget_packets_per_s = {budget:.1}\n")
    };
    // 2 drones: ⌈2/2⌉·100 + 2·50 = 200 > 150, but the floors fit (2·20 + 1·30 = 70 ≤ 95 % of
    // 150): poses yield first.
    let (_, warnings) =
        FlockdConfig::from_toml_str_with_warnings(&with_budget(150.0), "w.toml").unwrap();
    assert!(
        warnings
            .iter()
            .any(|w| w.key_path == "radios[0].budget_packets_per_s" && w.message.contains("200")),
        "{warnings:?}"
    );
    let granted = "each drone gets 50.0 Hz setpoints and 42.5 Hz poses";
    assert!(
        warnings.iter().any(|w| w.message.contains(granted)),
        "{warnings:?}"
    );
    // 95 % of 60 < 70: the radio cannot carry its drones even at the floors.
    let e = error_of(&with_budget(60.0));
    assert_eq!(e.key_path, "radios[0].budget_packets_per_s");
    assert!(e.to_string().contains("cannot carry"), "{e}");
}

#[test]
fn a_long_blind_hold_is_a_warning_and_an_endless_one_is_refused() {
    let with_hold = |hold: &str| {
        format!(
            "{MINIMAL}\n[flocking]\nk = 1\n[failsafe]\ntracking_lost_action = \"hold_then_land\"\nhold_before_land_s = {hold}\n"
        )
    };
    let (config, warnings) =
        FlockdConfig::from_toml_str_with_warnings(&with_hold("20.0"), "w.toml").unwrap();
    assert_eq!(config.failsafe.hold_before_land_s, 20.0);
    assert!(
        warnings
            .iter()
            .any(|w| w.key_path == "failsafe.hold_before_land_s"),
        "{warnings:?}"
    );
    let e = error_of(&with_hold("1e20"));
    assert_eq!(e.key_path, "failsafe.hold_before_land_s");
    assert!(e.to_string().contains("[0, 60] s"), "{e}");
}

#[test]
fn min_airborne_fraction_must_be_a_fraction() {
    let text = format!("{MINIMAL}\n[flocking]\nk = 1\n[flight]\nmin_airborne_fraction = 1.5\n");
    let e = error_of(&text);
    assert_eq!(e.key_path, "flight.min_airborne_fraction");
}

#[test]
fn garbage_never_panics() {
    for text in [
        "",
        "[[drones]]",
        "drones = 3",
        "[[drones]]\nname = 1",
        "\u{0}\u{1}",
        "[a\n",
    ] {
        let e = FlockdConfig::from_toml_str(text, "g.toml").unwrap_err();
        assert!(e.to_string().starts_with("g.toml"), "{e}");
    }
}
