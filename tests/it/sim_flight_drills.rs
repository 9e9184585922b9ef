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

#[test]
fn a_configured_link_latency_reaches_the_radio_and_the_drones_lag_their_setpoints() {
    let fly = |faults: Vec<FaultDrill>| {
        let mut c = config();
        c.sim.faults = faults;
        c.validate().expect("the drills are valid");
        let options = SimOptions {
            mission_s: Some(10.0),
            ..SimOptions::default()
        };
        let r = run_sim(&c, &options).expect("sim run");
        print!("{}", flockd::cli::sim::summary(&r));
        assert!(r.finished);
        assert!(r.flock_time_s > 9.0, "flocked");
        r.tracking_error_rms_m
    };
    let baseline = fly(Vec::new());
    // From mid-flock on, every drone's own link (setpoints; the packed poses are broadcast
    // and stay on time) is 250 ms slower: each drone follows setpoints a quarter second old.
    let delayed = fly((1..=5)
        .map(|i| FaultDrill::LinkLatency {
            drone: Some(format!("cf{i}")),
            radio: None,
            from_s: 8.0,
            until_s: 1e5,
            latency_ms: 250.0,
        })
        .collect());
    assert!(
        delayed > 2.0 * baseline,
        "250 ms more latency: rms tracking error {delayed} m vs {baseline} m"
    );
    // A radio-wide latency also delays the broadcast poses: from the start, 250 ms stale poses
    // are more than the onboard estimator can fly on, and the takeoffs fail verification.
    let mut c = config();
    c.sim.faults = vec![FaultDrill::LinkLatency {
        drone: None,
        radio: Some("radio0".into()),
        from_s: 0.0,
        until_s: 1e5,
        latency_ms: 250.0,
    }];
    c.validate().expect("valid drill");
    let r = run_sim(&c, &SimOptions::default()).expect("sim run");
    assert!(
        r.per_drone
            .iter()
            .all(|d| d.outcome == FlightOutcome::TakeoffFailed && d.motors_off),
        "{:?}",
        r.per_drone
    );
}

#[test]
fn a_link_latency_drill_with_a_bad_target_or_magnitude_is_refused() {
    let mut c = config();
    let drill = |drone: Option<&str>, radio: Option<&str>, latency_ms: f64| {
        vec![FaultDrill::LinkLatency {
            drone: drone.map(Into::into),
            radio: radio.map(Into::into),
            from_s: 1.0,
            until_s: 2.0,
            latency_ms,
        }]
    };
    c.sim.faults = drill(Some("cf1"), Some("radio0"), 50.0);
    let e = c.validate().expect_err("drone and radio");
    assert_eq!(e.key_path, "sim.faults[0].radio", "{e}");
    c.sim.faults = drill(None, Some("radio9"), 50.0);
    let e = c.validate().expect_err("unknown radio");
    assert_eq!(e.key_path, "sim.faults[0].radio", "{e}");
    for bad in [-5.0, 0.0, f64::NAN, 1e300] {
        c.sim.faults = drill(Some("cf1"), None, bad);
        let e = c.validate().expect_err("bad latency");
        assert_eq!(e.key_path, "sim.faults[0].latency_ms", "{bad}: {e}");
    }
    c.sim.faults = drill(Some("cf1"), None, 50.0);
    c.validate().expect("a good drill");
}

#[test]
fn a_blind_drone_lost_while_stopping_is_stopped_once_it_answers_again() {
    // cf4 loses its pose for good at 12 s and lands blind; its stop comes due about 2.1 s
    // after it went stale (70 % of the land duration), inside a 2.5 s link cut, so it is
    // declared lost. When the cut ends it acks a land retry: it must not be left flying the
    // land on its onboard estimate, but stopped.
    let mut c = config();
    c.sim.faults = vec![
        FaultDrill::MocapOutage {
            drone: "cf4".into(),
            from_s: 12.0,
            until_s: None,
        },
        FaultDrill::LinkCut {
            drone: "cf4".into(),
            from_s: 13.6,
            until_s: Some(16.1),
        },
    ];
    c.validate().expect("the drills are valid");
    let options = SimOptions {
        mission_s: Some(20.0),
        settle_after_finish_s: 2.0,
        keep_events: true,
        ..SimOptions::default()
    };
    let r = run_sim(&c, &options).expect("sim run");
    print!("{}", flockd::cli::sim::summary(&r));
    let lost_then_regained = r.events.iter().any(|(_, e)| {
        let text = serde_json::to_string(e).unwrap();
        text.contains("\"drone\":3") && text.contains("link regained without a pose")
    });
    assert!(lost_then_regained, "cf4 never went from lost to stopping");
    assert_eq!(
        r.per_drone[3].outcome,
        FlightOutcome::StoppedBlind,
        "{:?}",
        r.per_drone[3]
    );
    assert!(r.per_drone[3].motors_off, "{:?}", r.per_drone[3]);
}
