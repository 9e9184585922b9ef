//! After a simulated flight every drone's firmware supervisor has left "flying": the
//! station disarms each landed drone, and the firmware's state machine resets a disarmed
//! drone at once instead of waiting out its 2 s is-flying hysteresis.

use flockd::config::FlockdConfig;
use flockd::drive::sim::{run_sim, SimOptions};
use flockd::station::flight::DronePhase;

#[test]
fn landed_and_disarmed_drones_do_not_report_flying() {
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(3);
    config.flocking.k = 2;
    let report = run_sim(
        &config,
        &SimOptions {
            mission_s: Some(1.0),
            ..SimOptions::default()
        },
    )
    .unwrap();
    assert!(report.finished);
    for d in &report.per_drone {
        assert_eq!(d.phase, DronePhase::Disarmed, "{d:?}");
        assert!(d.landed && d.motors_off, "{d:?}");
        assert_eq!(d.supervisor, "pre_flight_checks_passed", "{d:?}");
    }
}
