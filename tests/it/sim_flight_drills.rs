//! Failure drills from the config (`[[sim.faults]]`): the same faults a test injects through
//! `SimOptions::faults`, named by drone and radio, reach the simulated edges.

use flockd::config::{FaultDrill, FlockdConfig};
use flockd::drive::sim::{run_sim, SimOptions};
use flockd::station::evidence::FlightOutcome;

fn config() -> FlockdConfig {
    let mut c = FlockdConfig::default_config().expect("default config");
    c.drones.truncate(5);
    c
}

#[test]
fn a_configured_link_cut_and_mocap_outage_reach_their_drones() {
    let mut c = config();
    c.sim.faults = vec![
        FaultDrill::LinkCut {
            drone: "cf2".into(),
            from_s: 12.0,
            until_s: None,
        },
        FaultDrill::MocapOutage {
            drone: "cf4".into(),
            from_s: 12.0,
            until_s: None,
        },
    ];
    c.validate().expect("the drills are valid");
    let options = SimOptions {
        // Flocking from well before 12 s to well after it.
        mission_s: Some(20.0),
        settle_after_finish_s: 2.0,
        ..SimOptions::default()
    };
    let r = run_sim(&c, &options).expect("sim run");
    print!("{}", flockd::cli::sim::summary(&r));
    let flock = r
        .phase_time(flockd::station::flight::SwarmPhase::Flock)
        .unwrap();
    assert!(flock < 11.0, "flocking started at {flock} s");
    assert_eq!(
        r.per_drone[1].outcome,
        FlightOutcome::Lost,
        "{:?}",
        r.per_drone[1]
    );
    assert_eq!(
        r.per_drone[3].outcome,
        FlightOutcome::StoppedBlind,
        "{:?}",
        r.per_drone[3]
    );
    for i in [0, 2, 4] {
        assert_eq!(
            r.per_drone[i].outcome,
            FlightOutcome::Landed,
            "{:?}",
            r.per_drone[i]
        );
    }
    assert!(
        !flockd::cli::sim::verdict(&r).is_empty(),
        "a lost drone fails the run"
    );
}

#[test]
fn a_drill_naming_an_unknown_drone_or_a_bad_window_is_refused() {
    let mut c = config();
    c.sim.faults = vec![FaultDrill::LinkCut {
        drone: "cf99".into(),
        from_s: 1.0,
        until_s: None,
    }];
    let e = c.validate().expect_err("unknown drone");
    assert_eq!(e.key_path, "sim.faults[0].drone", "{e}");
    c.sim.faults = vec![FaultDrill::LossBurst {
        radio: "radio0".into(),
        from_s: 5.0,
        until_s: 4.0,
        probability: 0.5,
    }];
    let e = c.validate().expect_err("until before from");
    assert_eq!(e.key_path, "sim.faults[0].until_s", "{e}");
}
