//! `[flocking]` config: presets with exactly their documented values (`released` as the
//! authors' code, `paper` as the paper's text, `flockd`), overrides, validation errors naming the
//! field, warnings where the paper's own constraint fails.

use flockd::flocking::{
    build_controller, CompatibilityMode, ControllerConfig, ControllerKind, MfaParams, ParamError,
    Preset, ScheduleMode, SpeedLimitMode,
};

#[test]
fn default_is_flockd_k3_2d_mfa() {
    let c = ControllerConfig::default();
    assert_eq!(
        (c.controller, c.preset, c.k, c.dims),
        (ControllerKind::Mfa, Preset::Flockd, 3, 2)
    );
    let parsed: ControllerConfig = toml::from_str("").unwrap();
    assert_eq!(parsed, c);
}

#[test]
fn presets_match_the_table() {
    let r = MfaParams::preset(Preset::Released);
    assert_eq!(
        (
            r.morse_a,
            r.morse_b,
            r.morse_ka,
            r.morse_kr,
            r.pair_scale,
            r.pair_offset
        ),
        (1.0, 3.0, 1.5, 0.5, 5.0, 1.0)
    );
    assert_eq!(
        (r.roost_weight, r.roost_length, r.roost_center),
        (3.0, 30.0, [0.0; 3])
    );
    assert_eq!(
        (r.u_max, r.d_u, r.execution_scale, r.lookahead_s, r.v_max),
        (1.0, 0.5, 0.5, 1.0, 1.0)
    );
    assert_eq!(r.speed_limit, SpeedLimitMode::PerAxis);
    assert_eq!(
        (r.compatibility, r.compatibility_weight),
        (CompatibilityMode::Constant, 1.5)
    );
    assert_eq!(
        (r.schedule, r.tolerance, r.planning_rate_hz),
        (ScheduleMode::Sequential, 1e-2, 3.0)
    );
    assert_eq!(r.n_labels(), 25);
    let p = MfaParams::preset(Preset::Paper);
    assert_eq!(
        (p.morse_a, p.morse_b, p.pair_scale, p.pair_offset),
        (5.0, 15.0, 1.0, 0.0)
    );
    assert_eq!(
        (p.compatibility, p.schedule, p.speed_limit),
        (
            CompatibilityMode::Multiplicative,
            ScheduleMode::Sequential,
            SpeedLimitMode::Norm
        )
    );
    assert_eq!((p.lookahead_s, p.planning_rate_hz), (0.2, 5.0));
    let f = MfaParams::preset(Preset::Flockd);
    assert_eq!(
        (f.compatibility, f.schedule, f.kl_epsilon, f.max_sweeps),
        (
            CompatibilityMode::AdditiveLocal,
            ScheduleMode::Synchronous,
            1e-6,
            50
        )
    );
    assert_eq!(
        (f.lookahead_s, f.v_max, f.speed_limit, f.planning_rate_hz),
        (1.0, 1.0, SpeedLimitMode::Norm, 5.0)
    );
    assert_eq!(
        (
            f.label_hold_s,
            f.roost_weight,
            f.roost_velocity_weight,
            f.compatibility_weight
        ),
        (Some(0.2), 5.0, 0.1, 0.3)
    );
    // released and paper hold a label over the whole look-ahead and have no velocity
    // damping toward the roost.
    assert_eq!((r.label_hold_s, r.roost_velocity_weight), (None, 0.0));
    assert_eq!((p.label_hold_s, p.roost_velocity_weight), (None, 0.0));
}

#[test]
fn every_field_is_overridable_from_toml() {
    let c: ControllerConfig = toml::from_str(
        r#"
        controller = "mfa"
        preset = "released"
        k = 5
        dims = 3
        [params]
        morse_a = 2.0
        d_u = 0.25
        compatibility = "additive"
        schedule = "synchronous"
        roost_center = [1.0, 2.0, 0.5]
        planning_rate_hz = 5.0
        "#,
    )
    .unwrap();
    let p = c.resolve();
    assert_eq!((p.morse_a, p.morse_b, p.d_u, p.dims), (2.0, 3.0, 0.25, 3));
    assert_eq!(p.compatibility, CompatibilityMode::Additive);
    assert_eq!(p.roost_center, [1.0, 2.0, 0.5]);
    assert_eq!(p.n_labels(), 9 * 9 * 9);
    assert!(c.validate(10).is_ok());
    // flockd's label hold follows a changed planning rate unless overridden.
    let slower: ControllerConfig = toml::from_str("[params]\nplanning_rate_hz = 2.0\n").unwrap();
    assert_eq!(slower.resolve().label_hold_s, Some(0.5));
    let held: ControllerConfig = toml::from_str("[params]\nlabel_hold_s = 0.1\n").unwrap();
    assert_eq!(held.resolve().label_hold_s, Some(0.1));
    let too_long: ControllerConfig = toml::from_str("[params]\nlabel_hold_s = 2.0\n").unwrap();
    assert!(too_long
        .validate(10)
        .unwrap_err()
        .to_string()
        .contains("label_hold_s"));
    let err = toml::from_str::<ControllerConfig>("[params]\nmorse_c = 1.0\n").unwrap_err();
    assert!(err.to_string().contains("morse_c"), "{err}");
    let err = toml::from_str::<ControllerConfig>("preset = \"fast\"\n").unwrap_err();
    assert!(err.to_string().contains("fast"), "{err}");
}

fn with(toml_text: &str) -> ControllerConfig {
    toml::from_str(toml_text).unwrap()
}

#[test]
fn validation_names_the_field() {
    let e = with("k = 10").validate(10).unwrap_err();
    assert_eq!(
        e,
        ParamError::NeighbourCount {
            k: 10,
            n_robots: 10
        }
    );
    assert!(e.to_string().contains("flocking.k"));
    assert!(matches!(
        with("dims = 4").validate(10),
        Err(ParamError::Dims(4))
    ));
    let e = with("[params]\nd_u = 0.3").validate(10).unwrap_err();
    assert!(matches!(e, ParamError::LatticeStep { .. }));
    assert!(e.to_string().contains("flocking.params.d_u"), "{e}");
    let e = with("[params]\nmorse_ka = 0.4").validate(10).unwrap_err();
    assert!(matches!(e, ParamError::MorseLengths { .. }), "{e}");
    let e = with("[params]\nv_max = -1.0").validate(10).unwrap_err();
    assert!(e.to_string().contains("flocking.params.v_max"), "{e}");
    let e = with("[params]\ndamping = 0.0").validate(10).unwrap_err();
    assert!(e.to_string().contains("damping"), "{e}");
    assert!(build_controller(&with("k = 3"), 3).is_err());
}

#[test]
fn morse_values_on_the_papers_boundary_warn_only_when_the_user_set_them() {
    // Every preset keeps the paper's own numbers, which sit on its boundary: no warning
    // about keys the user never wrote.
    for preset in ["released", "paper", "flockd"] {
        let w = with(&format!("preset = \"{preset}\""))
            .validate(10)
            .unwrap();
        assert!(
            !w.iter().any(|w| w.field.contains("morse")),
            "{preset}: {w:?}"
        );
    }
    // Set to a value on (or past) the boundary: warned, under the key that was set.
    let w = with("[params]\nmorse_a = 4.0").validate(10).unwrap();
    assert!(
        w.iter().any(|w| w.field == "flocking.params.morse_a"),
        "{w:?}"
    );
    let w = with("[params]\nmorse_b = 15.0").validate(10).unwrap();
    assert!(
        w.iter().any(|w| w.field == "flocking.params.morse_b"),
        "{w:?}"
    );
    // Inside the paper's bound: no warning.
    let w = with("[params]\nmorse_b = 10.0").validate(10).unwrap();
    assert!(!w.iter().any(|w| w.field.contains("morse")), "{w:?}");
    let w = with("preset = \"paper\"").validate(10).unwrap();
    assert!(w.iter().any(|w| w.field == "flocking.params.compatibility"));
}

#[test]
fn the_mission_table_is_checked_against_the_geofence_by_key() {
    use flockd::config::FlockdConfig;
    let base = flockd::config::DEFAULT_CONFIG_TOML;
    let c = FlockdConfig::from_toml_str(base, "default.toml").unwrap();
    assert!(
        c.flocking.roost_path().unwrap().moves(),
        "the default flight moves the roost"
    );
    let outside = base.replace("[3.0, 3.0, 1.0]", "[30.0, 3.0, 1.0]");
    let err = FlockdConfig::from_toml_str(&outside, "m.toml").unwrap_err();
    assert!(
        err.to_string().contains("flocking.mission.waypoints[2]"),
        "{err}"
    );
    let no_speed = base.replace("speed_m_s = 0.25\n", "");
    let err = FlockdConfig::from_toml_str(&no_speed, "m.toml").unwrap_err();
    assert!(
        err.to_string().contains("flocking.mission.speed_m_s"),
        "{err}"
    );
    let typo = base.replace("cyclic = true", "cylic = true");
    let err = FlockdConfig::from_toml_str(&typo, "m.toml").unwrap_err();
    assert!(err.to_string().contains("cylic"), "{err}");
}
