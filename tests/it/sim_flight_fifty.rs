//! A 50-drone flight on two simulated radios (`configs/sim_50.toml`, shortened flocking time
//! to keep CI fast): every radio stays within its packet budget while streaming every
//! drone's setpoints and its own drones' poses, and the flight completes safely.

use flockd::config::FlockdConfig;
use flockd::drive::sim::{run_sim, SimOptions};
use flockd::station::flight::SwarmPhase;

use crate::common::configs::config_path;

#[test]
fn fifty_drones_on_two_radios_respect_the_budget() {
    let path = config_path("sim_50.toml");
    let config = FlockdConfig::load(&path).expect("configs/sim_50.toml");
    assert_eq!(config.drones.len(), 50);
    assert_eq!(config.radios.len(), 2);
    let options = SimOptions {
        mission_s: Some(6.0),
        ..SimOptions::default()
    };
    let r = run_sim(&config, &options).expect("sim run");
    print!("{}", flockd::cli::sim::summary(&r));
    assert!(r.finished);
    assert_eq!(r.phases_reached.last(), Some(&SwarmPhase::Done));
    assert_eq!(r.collisions, 0, "min separation {}", r.min_separation_m);
    assert!(r.all_landed);
    assert_eq!(r.failsafe_events, 0);
    for radio in &r.radios {
        let n = radio.drones as f64;
        assert_eq!(radio.drones, 25, "{}", radio.name);
        // The scheduler never exceeds the budget in any 1 s window (token bucket burst: 4 ms).
        let burst = (radio.budget_packets_per_s * 0.004).max(2.0);
        assert!(
            radio.peak_packets_per_s as f64 <= radio.budget_packets_per_s + burst,
            "{}: peak {} > budget {}",
            radio.name,
            radio.peak_packets_per_s,
            radio.budget_packets_per_s
        );
        // Every setpoint and every pose packet the config asks for went out while flocking.
        let setpoints = n * config.rates.setpoint_hz;
        let poses = (n / 2.0).ceil() * config.rates.pose_hz;
        assert!(
            (radio.flock_setpoints_per_s - setpoints).abs() < 0.05 * setpoints,
            "{}: {} setpoints/s, expected {setpoints}",
            radio.name,
            radio.flock_setpoints_per_s
        );
        assert!(
            (radio.flock_poses_per_s - poses).abs() < 0.05 * poses,
            "{}: {} pose packets/s, expected {poses}",
            radio.name,
            radio.flock_poses_per_s
        );
        assert_eq!(radio.stats.stats.setpoint.no_ack, 0);
        assert!(radio.stats.stats.setpoint.queue_age_max_s < 0.05);
    }
}

#[test]
fn an_overloaded_radio_sheds_poses_first_and_keeps_the_budget() {
    let path = config_path("sim_50.toml");
    let mut config = FlockdConfig::load(&path).unwrap();
    // 25 drones: 500 setpoints/s + 390 pose packets/s asked of a 700 packets/s radio.
    for radio in &mut config.radios {
        radio.budget_packets_per_s = 700.0;
    }
    // Poses may yield down to 5 Hz (the default floor, 30 Hz, is this config's full rate).
    config.rates.min_pose_hz = 5.0;
    let options = SimOptions {
        mission_s: Some(3.0),
        ..SimOptions::default()
    };
    let r = run_sim(&config, &options).expect("sim run");
    print!("{}", flockd::cli::sim::summary(&r));
    assert!(r.finished);
    assert_eq!(r.collisions, 0);
    for radio in &r.radios {
        assert!(
            radio.peak_packets_per_s as f64 <= 700.0 + 3.0,
            "peak {}",
            radio.peak_packets_per_s
        );
        // Setpoints (higher priority) all went out; poses got what was left.
        let setpoints = radio.drones as f64 * config.rates.setpoint_hz;
        assert!((radio.flock_setpoints_per_s - setpoints).abs() < 0.05 * setpoints);
        assert!(radio.flock_poses_per_s < 700.0 - setpoints + 10.0);
        // ... and every pose pair its granted slots (poses yield first, 95 % of the budget).
        let plan = config.rates.plan(radio.drones, 700.0);
        let granted = radio.drones.div_ceil(2) as f64 * plan.pose_hz;
        assert!(
            radio.flock_poses_per_s > 0.9 * granted,
            "{} pose packets/s, granted {granted}",
            radio.flock_poses_per_s
        );
        assert!(radio.stats.stats.pose.superseded > 0);
    }
}
