//! Landed and airborne need evidence (virtual time, a 6-drone default flight): a drone
//! without a pose lands on its estimate and has its motors stopped; a lost drone is counted
//! lost and brought down by its own firmware; a drone not seen near the takeoff height is
//! excluded, and too few airborne drones abort the flight.

use flockd::config::{FlockdConfig, TrackingLostAction};
use flockd::drive::sim::{run_sim, SimFault, SimOptions, SimReport};
use flockd::model::DroneIndex;
use flockd::station::evidence::{FlightOutcome, BLIND_STOP_SHARE};
use flockd::station::flight::{DronePhase, SwarmPhase};
use flockd::station::io::StationEvent;
use flockd::station::safety::Failsafe;

const DRONES: usize = 6;
/// The cut drones in the takeoff tests lose their link here: after arming, before the
/// takeoff (checked by each test).
const CUT_BEFORE_TAKEOFF_S: f64 = 0.5;

fn config() -> FlockdConfig {
    let mut c = FlockdConfig::default_config().expect("default config");
    c.drones.truncate(DRONES);
    c
}

fn fly(config: &FlockdConfig, mission_s: f64, faults: Vec<SimFault>) -> SimReport {
    let options = SimOptions {
        mission_s: Some(mission_s),
        faults,
        keep_events: true,
        // Keep simulating after the station finished: nothing may climb or spin up again.
        settle_after_finish_s: 2.0,
        ..SimOptions::default()
    };
    let r = run_sim(config, &options).expect("sim run");
    print!("{}", flockd::cli::sim::summary(&r));
    assert!(r.finished, "the flight did not finish");
    r
}

fn flock_start(r: &SimReport) -> f64 {
    r.phase_time(SwarmPhase::Flock).expect("reached flock")
}

/// Times `drone` entered `phase`.
fn entered(r: &SimReport, drone: usize, phase: DronePhase) -> Vec<f64> {
    r.events
        .iter()
        .filter_map(|(t, e)| match e {
            StationEvent::DronePhase { drone: d, to, .. } if d.0 == drone && *to == phase => {
                Some(*t)
            }
            _ => None,
        })
        .collect()
}

fn failsafe_time(r: &SimReport, drone: usize, failsafe: Failsafe) -> Option<f64> {
    r.events.iter().find_map(|(t, e)| match e {
        StationEvent::Failsafe {
            drone: d,
            failsafe: f,
            ..
        } if d.0 == drone && *f == failsafe => Some(*t),
        _ => None,
    })
}

/// Down (true state), and the firmware's supervisor locked (motors off until reboot).
fn assert_down_and_locked(r: &SimReport, drone: usize) {
    let d = &r.per_drone[drone];
    assert!(d.final_position.z < 0.1, "{} not down: {d:?}", d.name);
    assert_eq!(d.supervisor, "locked", "{d:?}");
}

fn assert_others_landed(r: &SimReport, except: &[usize]) {
    for (i, d) in r.per_drone.iter().enumerate() {
        if !except.contains(&i) {
            assert_eq!(d.outcome, FlightOutcome::Landed, "{d:?}");
            assert_eq!(d.phase, DronePhase::Disarmed, "{d:?}");
            assert!(d.landed, "{d:?}");
        }
    }
    assert_eq!(r.outcomes.landed, DRONES - except.len(), "{:?}", r.outcomes);
    assert_eq!(r.collisions, 0, "min separation {}", r.min_separation_m);
}

fn blind_drone_is_stopped_on_the_ground(r: &SimReport, drone: usize, stale_at: f64) {
    let d = &r.per_drone[drone];
    assert_eq!(d.outcome, FlightOutcome::StoppedBlind, "{d:?}");
    assert_eq!(d.phase, DronePhase::Stopped, "{d:?}");
    assert_eq!(r.outcomes.stopped_blind, 1, "{:?}", r.outcomes);
    assert!(
        entered(r, drone, DronePhase::Landed).is_empty(),
        "landed without a pose"
    );
    assert_down_and_locked(r, drone);
    // Motors stopped once the share of the land duration passed (plus the radio round
    // trips of the stop procedure) after the landing began.
    let stopped = entered(r, drone, DronePhase::Stopped);
    let landing = entered(r, drone, DronePhase::Landing);
    assert_eq!(stopped.len(), 1, "{stopped:?}");
    let landing_at = *landing.last().expect("landed blind with the HL commander");
    assert!(
        landing_at >= stale_at,
        "landing at {landing_at}, stale at {stale_at}"
    );
    let deadline = landing_at + config().flight.land_duration_s * BLIND_STOP_SHARE;
    assert!(
        stopped[0] > deadline - 0.6 && stopped[0] < deadline + 0.3,
        "stopped at {}, landing at {landing_at}",
        stopped[0]
    );
}

/// Fly `config` with `drone`'s mocap gone for good from 6.5 s (while flocking); the report
/// and when its tracking went stale.
fn lose_mocap_for_good(config: &FlockdConfig, drone: usize) -> (SimReport, f64) {
    let from = 6.5;
    let outage = SimFault::MocapOutage {
        drone,
        from_s: from,
        to_s: f64::INFINITY,
    };
    let r = fly(config, 8.0, vec![outage]);
    assert!(flock_start(&r) < from - 1.0);
    let stale_at = failsafe_time(&r, drone, Failsafe::TrackingStale).expect("tracking stale");
    (r, stale_at)
}

/// A drone whose mocap comes back while it lands blind finishes the land on its onboard
/// estimate: a pose forwarded then would snap the drifted estimate, and the controller would
/// yank the drone across the drift (it tumbled, and was emergency-stopped).
#[test]
fn a_drone_whose_mocap_returns_while_it_lands_blind_finishes_the_land_on_its_estimate() {
    let drone = 1;
    let from = 6.5;
    let outage = SimFault::MocapOutage {
        drone,
        from_s: from,
        to_s: from + 2.3,
    };
    let r = fly(&config(), 8.0, vec![outage]);
    assert!(flock_start(&r) < from - 1.0);
    let stale_at = failsafe_time(&r, drone, Failsafe::TrackingStale).expect("tracking stale");
    let landing = entered(&r, drone, DronePhase::Landing);
    assert_eq!(landing, vec![stale_at], "one landing, begun blind");
    let land_s = config().flight.land_duration_s;
    assert!(
        from + 2.3 < stale_at + land_s * BLIND_STOP_SHARE,
        "the mocap returns during the landing"
    );
    for crash in [Failsafe::Tumble, Failsafe::Falling, Failsafe::Contact] {
        assert_eq!(failsafe_time(&r, drone, crash), None, "{crash:?}");
    }
    let d = &r.per_drone[drone];
    // Its motors were stopped as a blind landing's are, and its fresh pose on the ground
    // then made it landed.
    assert_eq!(d.outcome, FlightOutcome::Landed, "{d:?}");
    assert!(failsafe_time(&r, drone, Failsafe::MotorsStopped).is_some());
    assert_down_and_locked(&r, drone);
    // Every drone, this one included, landed.
    assert_others_landed(&r, &[]);
}

#[test]
fn a_drone_losing_mocap_for_good_lands_blind_and_has_its_motors_stopped() {
    let (r, stale_at) = lose_mocap_for_good(&config(), 1);
    assert_eq!(r.per_drone[1].failsafe, Some(Failsafe::TrackingStale));
    assert!(failsafe_time(&r, 1, Failsafe::MotorsStopped).is_some());
    blind_drone_is_stopped_on_the_ground(&r, 1, stale_at);
    assert_others_landed(&r, &[1]);
}

#[test]
fn an_endless_hold_without_mocap_does_not_panic_and_ends_stopped_blind() {
    let mut config = config();
    config.failsafe.tracking_lost_action = TrackingLostAction::HoldThenLand;
    config.failsafe.hold_before_land_s = 1e20;
    let (r, stale_at) = lose_mocap_for_good(&config, 2);
    let held = entered(&r, 2, DronePhase::Holding);
    assert_eq!(held.len(), 1, "{held:?}");
    // It held until the swarm landed at the end of the mission, then landed blind.
    let land = r.phase_time(SwarmPhase::Land).expect("land phase");
    assert_eq!(entered(&r, 2, DronePhase::Landing), vec![land]);
    blind_drone_is_stopped_on_the_ground(&r, 2, stale_at);
    assert_others_landed(&r, &[2]);
}

/// Cut drone 3's link while flocking: counted lost, never landed, brought down and locked by
/// its own firmware.
fn cut_link_while_flocking(config: &FlockdConfig) {
    let from = 6.0;
    let r = fly(
        config,
        8.0,
        vec![SimFault::LinkCut {
            drone: 3,
            from_s: from,
            to_s: None,
        }],
    );
    assert!(flock_start(&r) < from);
    let d = &r.per_drone[3];
    assert_eq!(d.outcome, FlightOutcome::Lost, "{d:?}");
    assert_eq!(r.outcomes.lost, 1, "{:?}", r.outcomes);
    assert!(entered(&r, 3, DronePhase::Landed).is_empty());
    assert!(failsafe_time(&r, 3, Failsafe::LinkLost).is_some());
    assert_down_and_locked(&r, 3);
    assert_others_landed(&r, &[3]);
}

#[test]
fn a_cut_link_is_counted_lost_never_landed_and_the_estop_watchdog_brings_it_down() {
    cut_link_while_flocking(&config());
}

#[test]
fn without_keep_alives_the_setpoint_watchdog_brings_a_cut_drone_down() {
    // No e-stop keep-alive: only the commander watchdog (level out at 0.5 s, lock at 2 s
    // without setpoints) acts.
    let mut config = config();
    config.failsafe.estop_watchdog = false;
    cut_link_while_flocking(&config);
}

/// The swarm's phases and the cut drones' outcome after a link cut of `cut` before the
/// takeoff.
fn cut_before_takeoff(cut: &[usize]) -> SimReport {
    let config = config();
    let faults = cut
        .iter()
        .map(|&drone| SimFault::LinkCut {
            drone,
            from_s: CUT_BEFORE_TAKEOFF_S,
            to_s: None,
        })
        .collect();
    let r = fly(&config, 6.0, faults);
    let ready = r.phase_time(SwarmPhase::Ready).expect("ready");
    let takeoff = r.phase_time(SwarmPhase::TakeOff).expect("takeoff");
    assert!(
        ready < CUT_BEFORE_TAKEOFF_S && CUT_BEFORE_TAKEOFF_S < takeoff,
        "the cut at {CUT_BEFORE_TAKEOFF_S} s is not between ready {ready} s and takeoff {takeoff} s"
    );
    for &i in cut {
        let d = &r.per_drone[i];
        assert_eq!(d.outcome, FlightOutcome::TakeoffFailed, "{d:?}");
        assert!(failsafe_time(&r, i, Failsafe::TakeoffFailed).is_some());
        assert!(entered(&r, i, DronePhase::Flocking).is_empty());
        assert!(d.final_position.z < 0.05, "{d:?}");
    }
    assert_eq!(r.outcomes.takeoff_failed, cut.len(), "{:?}", r.outcomes);
    r
}

#[test]
fn a_drone_that_did_not_take_off_is_excluded_and_the_others_flock() {
    let r = cut_before_takeoff(&[4]);
    flock_start(&r);
    assert_others_landed(&r, &[4]);
    // It is an obstacle to the flock.
    let in_plan = r.events.iter().find_map(|(_, e)| match e {
        StationEvent::Plan { robots, .. } => Some(robots[4].status),
        _ => None,
    });
    assert_eq!(in_plan, Some(flockd::flocking::RobotStatus::Obstacle));
}

#[test]
fn too_few_airborne_drones_abort_the_flight_before_flocking() {
    let r = cut_before_takeoff(&[0, 1, 2, 3]);
    assert!(
        !r.phases_reached.contains(&SwarmPhase::Flock),
        "{:?}",
        r.phases_reached
    );
    assert!(r.phases_reached.contains(&SwarmPhase::Land));
    assert_others_landed(&r, &[0, 1, 2, 3]);
}

#[test]
fn at_95_percent_loss_no_drone_flocks_on_the_floor() {
    let mut config = config();
    config.sim.link_loss_probability = 0.95;
    let options = SimOptions {
        mission_s: Some(6.0),
        keep_events: true,
        ..SimOptions::default()
    };
    let r = run_sim(&config, &options).expect("sim run");
    print!("{}", flockd::cli::sim::summary(&r));
    assert!(
        r.phases_reached.contains(&SwarmPhase::TakeOff),
        "{:?}",
        r.phases_reached
    );
    // Every drone that flocked had a fresh tracked pose near the takeoff height when it
    // started to.
    let height = config.flight.height_m;
    let mut flocked = 0;
    for i in 0..DRONES {
        for t in entered(&r, i, DronePhase::Flocking) {
            flocked += 1;
            let z = r
                .events
                .iter()
                .filter(|(te, _)| *te <= t)
                .filter_map(|(_, e)| match e {
                    StationEvent::Tracker { tracks, .. } => tracks
                        .iter()
                        .find(|s| s.drone == DroneIndex(i) && !s.stale)
                        .and_then(|s| s.position)
                        .map(|p| p.z),
                    _ => None,
                })
                .next_back()
                .expect("a fresh track before flocking");
            assert!(z > 0.7 * height, "drone {i} flocked at z = {z}");
        }
    }
    // Either the flock had enough airborne drones, or the flight aborted.
    let failed = r
        .per_drone
        .iter()
        .filter(|d| d.outcome == FlightOutcome::TakeoffFailed)
        .count();
    assert_eq!(failed, r.outcomes.takeoff_failed);
    if r.phases_reached.contains(&SwarmPhase::Flock) {
        let need = (config.flight.min_airborne_fraction * DRONES as f64).ceil() as usize;
        assert!(flocked >= need, "flocked {flocked} < {need}");
    } else {
        assert_eq!(flocked, 0);
    }
    assert!(
        failed > 0,
        "at 95 % loss some takeoff broadcasts are lost: {:?}",
        r.outcomes
    );
}
