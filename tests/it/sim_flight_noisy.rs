//! Separation under noisy mocap (virtual time): 16 drones of `configs/sim_50.toml` on one
//! simulated radio, mocap position noise 0.1 m per axis, a short flock, three seeds. The
//! swarm flies the topological Vicsek baseline from a 0.5 m grid; Vicsek has no repulsion
//! of its own, so what
//! keeps the simulated bodies apart is the station's separation layer (with the tracker's
//! filter); with the layer switched off the same flight collides.

use std::path::Path;

use flockd::config::FlockdConfig;
use flockd::drive::sim::SimReport;
use flockd::drive::sim::{run_sim, SimOptions, COLLISION_M};
use flockd::flocking::ControllerKind;
use flockd::mocap::config::MocapConfig;
use flockd::station::flight::SwarmPhase;

/// Smallest distance between two simulated bodies this test accepts, m.
const MIN_SEPARATION_M: f64 = 0.25;

fn noisy_sixteen(seed: u64, noise_m: f64) -> FlockdConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/sim_50.toml");
    let mut config = FlockdConfig::load(&path).expect("configs/sim_50.toml");
    config.drones.truncate(16);
    config.radios.truncate(1);
    for d in &mut config.drones {
        d.uri = d.uri.replace("sim://1/", "sim://0/");
    }
    let MocapConfig::Sim(mocap) = &mut config.mocap else {
        panic!("sim_50 uses the simulated mocap");
    };
    mocap.position_noise_m = noise_m;
    config.sim.seed = seed;
    config.validate().expect("valid config");
    config
}

/// The Vicsek swarm on a 0.5 m grid (half of `sim_50`'s), so neighbours start close.
fn close_vicsek(seed: u64) -> FlockdConfig {
    let mut config = noisy_sixteen(seed, 0.1);
    config.flocking.controller = ControllerKind::Vicsek;
    for d in &mut config.drones {
        d.initial_position[0] *= 0.5;
        d.initial_position[1] *= 0.5;
    }
    config.validate().expect("valid config");
    config
}

fn fly(config: &FlockdConfig) -> SimReport {
    let options = SimOptions {
        mission_s: Some(8.0),
        ..SimOptions::default()
    };
    let r = run_sim(config, &options).expect("sim run");
    print!(
        "seed {}: {}",
        config.sim.seed,
        flockd::cli::sim::summary(&r)
    );
    r
}

#[test]
fn sixteen_close_vicsek_drones_keep_apart_under_a_tenth_of_a_metre_of_mocap_noise() {
    for seed in 1..=3 {
        let r = fly(&close_vicsek(seed));
        assert!(r.finished, "seed {seed}");
        assert_eq!(r.phases_reached.last(), Some(&SwarmPhase::Done));
        assert_eq!(
            r.collisions, 0,
            "seed {seed}: pairs closer than {COLLISION_M} m, min separation {}",
            r.min_separation_m
        );
        assert!(
            r.min_separation_m > MIN_SEPARATION_M,
            "seed {seed}: min separation {}",
            r.min_separation_m
        );
        assert_eq!(r.failsafe_events, 0, "seed {seed}");
        assert!(r.all_landed, "seed {seed}");
    }
    // The same flight without the separation layer.
    let mut config = close_vicsek(1);
    config.separation.enabled = false;
    let r = fly(&config);
    assert!(
        r.min_separation_m < COLLISION_M,
        "min separation {} without the layer",
        r.min_separation_m
    );
}

#[test]
fn sixteen_mfa_drones_keep_apart_under_a_tenth_of_a_metre_of_mocap_noise() {
    let r = fly(&noisy_sixteen(1, 0.1));
    assert!(r.finished && r.all_landed);
    assert_eq!(r.collisions, 0, "min separation {}", r.min_separation_m);
    assert!(r.min_separation_m > MIN_SEPARATION_M);
    assert_eq!(r.failsafe_events, 0);
}

#[test]
fn the_check_warns_when_noise_makes_the_separation_unsafe() {
    let mut config = noisy_sixteen(1, 0.1);
    let warns = |c: &FlockdConfig| {
        c.validate()
            .expect("valid")
            .into_iter()
            .filter(|w| w.key_path.starts_with("separation"))
            .map(|w| format!("{}: {}", w.key_path, w.message))
            .collect::<Vec<_>>()
    };
    assert!(warns(&config).is_empty(), "{:?}", warns(&config));
    // Raw poses forwarded at 30 Hz: each drone's own estimate is off by ≈ 6.5 cm per axis.
    config.tracking.forward_filtered = false;
    let w = warns(&config);
    assert!(
        w.len() == 1 && w[0].starts_with("separation.min_distance_m"),
        "{w:?}"
    );
    config.separation.min_distance_m = 0.6;
    assert!(warns(&config).is_empty(), "{:?}", warns(&config));
    // 450 ms of mocap latency against the 0.5 s response time.
    config.tracking.mocap_latency_ms = Some(450.0);
    let w = warns(&config);
    assert!(
        w.len() == 1 && w[0].starts_with("separation.response_time_s"),
        "{w:?}"
    );
    config.tracking.mocap_latency_ms = None;
    // 16 drones at 20 Hz on 380 packets/s: 7.5 poses/s per drone would be left, below the
    // floor every radio must carry, so `check` refuses the config.
    config.radios[0].budget_packets_per_s = 380.0;
    let e = config.validate().expect_err("a starved radio is an error");
    assert_eq!(e.key_path, "radios[0].budget_packets_per_s", "{e}");
    assert!(e.to_string().contains("cannot carry"), "{e}");
    config.radios[0].budget_packets_per_s = 1300.0;
    config.separation.enabled = false;
    let w = warns(&config);
    assert!(
        w.len() == 1 && w[0].starts_with("separation.enabled"),
        "{w:?}"
    );
}
