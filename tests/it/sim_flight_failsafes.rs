//! Failsafes and operator commands on the default 10-drone flight, from faults injected at
//! the simulation edge (virtual time): one drone's mocap lost for 3 s, NaN poses, one link
//! cut, operator land and emergency stop.

use flockd::config::{FlockdConfig, TrackingLostAction};
use flockd::drive::sim::{run_sim, SimFault, SimOptions, SimReport};
use flockd::flocking::RobotStatus;
use flockd::model::DroneIndex;
use flockd::station::flight::{DronePhase, SwarmPhase};
use flockd::station::io::StationEvent;
use flockd::station::safety::Failsafe;
use flockd::station::OperatorCommand;

/// Flocking starts this long after the run starts in the default config (setup + takeoff);
/// checked by every test below.
const FLOCK_BY_S: f64 = 5.0;

fn fly(config: &FlockdConfig, options: SimOptions) -> SimReport {
    let r = run_sim(config, &options).expect("sim run");
    print!("{}", flockd::cli::sim::summary(&r));
    let flock = r.phase_time(SwarmPhase::Flock).expect("reached flock");
    assert!(flock < FLOCK_BY_S, "flock started at {flock} s");
    r
}

fn options(mission_s: f64, faults: Vec<SimFault>) -> SimOptions {
    SimOptions {
        mission_s: Some(mission_s),
        faults,
        keep_events: true,
        ..SimOptions::default()
    }
}

/// Status of `drone` in the first plan after `t`.
fn plan_status_after(r: &SimReport, t: f64, drone: usize) -> Option<RobotStatus> {
    r.events.iter().find_map(|(te, e)| match e {
        StationEvent::Plan { robots, .. } if *te > t => Some(robots[drone].status),
        _ => None,
    })
}

fn assert_others_fine(r: &SimReport, except: usize) {
    assert!(r.finished);
    assert_eq!(r.collisions, 0, "min separation {}", r.min_separation_m);
    for (i, d) in r.per_drone.iter().enumerate() {
        if i != except {
            assert_eq!(d.failsafe, None, "{}", d.name);
            assert_eq!(d.phase, DronePhase::Disarmed, "{}", d.name);
            assert!(d.landed, "{} not landed: {:?}", d.name, d.final_position);
        }
    }
}

#[test]
fn mocap_lost_for_three_seconds_lands_that_drone_and_the_others_avoid_it() {
    let config = FlockdConfig::default_config().unwrap();
    let (from, to) = (FLOCK_BY_S + 2.0, FLOCK_BY_S + 5.0);
    let r = fly(
        &config,
        options(
            12.0,
            vec![SimFault::MocapOutage {
                drone: 3,
                from_s: from,
                to_s: to,
            }],
        ),
    );
    assert_others_fine(&r, 3);
    let d = &r.per_drone[3];
    assert_eq!(d.failsafe, Some(Failsafe::TrackingStale));
    assert!(d.landed, "{d:?}");
    let failsafe_t = r
        .events
        .iter()
        .find_map(|(t, e)| {
            matches!(
                e,
                StationEvent::Failsafe {
                    drone: DroneIndex(3),
                    failsafe: Failsafe::TrackingStale,
                    ..
                }
            )
            .then_some(*t)
        })
        .expect("failsafe event");
    // The last pose came one 100 Hz frame before the outage.
    let stale = config.failsafe.tracking_stale_s;
    let last_pose = from - 0.01;
    assert!(
        failsafe_t > last_pose + stale && failsafe_t < last_pose + stale + 0.01,
        "failsafe at {failsafe_t}"
    );
    assert_eq!(
        plan_status_after(&r, failsafe_t, 3),
        Some(RobotStatus::Obstacle)
    );
    assert_eq!(
        plan_status_after(&r, failsafe_t, 2),
        Some(RobotStatus::Active)
    );
}

#[test]
fn hold_then_land_resumes_flocking_when_tracking_returns_within_the_hold() {
    let mut config = FlockdConfig::default_config().unwrap();
    config.failsafe.tracking_lost_action = TrackingLostAction::HoldThenLand;
    config.failsafe.hold_before_land_s = 1.0;
    let from = FLOCK_BY_S + 2.0;
    let r = fly(
        &config,
        options(
            8.0,
            vec![SimFault::MocapOutage {
                drone: 1,
                from_s: from,
                to_s: from + 0.6,
            }],
        ),
    );
    let phases: Vec<DronePhase> = r
        .events
        .iter()
        .filter_map(|(_, e)| match e {
            StationEvent::DronePhase {
                drone: DroneIndex(1),
                to,
                ..
            } => Some(*to),
            _ => None,
        })
        .collect();
    assert!(
        phases
            .windows(2)
            .any(|w| w == [DronePhase::Holding, DronePhase::Flocking]),
        "{phases:?}"
    );
    assert!(r.per_drone[1].landed);
    assert_eq!(r.collisions, 0);
}

#[test]
fn nan_poses_are_rejected_and_counted_without_a_failsafe() {
    let config = FlockdConfig::default_config().unwrap();
    let from = FLOCK_BY_S + 1.0;
    let r = fly(
        &config,
        options(
            6.0,
            vec![SimFault::NanPoses {
                drone: 2,
                from_s: from,
                to_s: from + 0.2,
            }],
        ),
    );
    // 100 Hz mocap for 0.2 s: 20 frames with a NaN pose for drone 2, none used.
    assert!(
        (19..=21).contains(&r.tracker.rejected_not_finite),
        "{:?}",
        r.tracker
    );
    assert_eq!(r.tracker.rejected(), r.tracker.rejected_not_finite);
    assert_others_fine(&r, usize::MAX);
}

#[test]
fn a_cut_link_marks_the_drone_lost_and_the_others_avoid_it() {
    let config = FlockdConfig::default_config().unwrap();
    let from = FLOCK_BY_S + 2.0;
    let r = fly(
        &config,
        options(
            10.0,
            vec![SimFault::LinkCut {
                drone: 5,
                from_s: from,
                to_s: None,
            }],
        ),
    );
    assert_others_fine(&r, 5);
    let d = &r.per_drone[5];
    assert_eq!(d.failsafe, Some(Failsafe::LinkLost));
    assert_eq!(d.phase, DronePhase::Lost);
    let lost_t = r
        .events
        .iter()
        .find_map(|(t, e)| {
            matches!(
                e,
                StationEvent::Failsafe {
                    drone: DroneIndex(5),
                    failsafe: Failsafe::LinkLost,
                    ..
                }
            )
            .then_some(*t)
        })
        .expect("link-lost event");
    let threshold = config.failsafe.link_lost_s;
    assert!(
        lost_t >= from + threshold && lost_t < from + threshold + 0.1,
        "lost at {lost_t}"
    );
    assert_eq!(
        plan_status_after(&r, lost_t, 5),
        Some(RobotStatus::Obstacle)
    );
    // Without setpoints the firmware watchdog cut its motors: it is down, locked.
    assert!(d.final_position.z < 0.05, "{d:?}");
    assert_eq!(d.supervisor, "locked");
}

#[test]
fn operator_land_ends_the_flock_early_and_everyone_lands() {
    let config = FlockdConfig::default_config().unwrap();
    let mut o = options(30.0, Vec::new());
    o.commands = vec![
        (FLOCK_BY_S + 3.0, OperatorCommand::Status),
        (FLOCK_BY_S + 3.0, OperatorCommand::Land),
    ];
    let r = fly(&config, o);
    assert_others_fine(&r, usize::MAX);
    let land = r.phase_time(SwarmPhase::Land).unwrap();
    assert!((land - (FLOCK_BY_S + 3.0)).abs() < 0.002, "land at {land}");
    assert!(r.flock_time_s < 5.0);
    assert!(r.events.iter().any(|(_, e)| matches!(e, StationEvent::Status(s) if s.phase == SwarmPhase::Flock && s.drones.len() == 10)));
}

#[test]
fn operator_estop_locks_every_drone() {
    let config = FlockdConfig::default_config().unwrap();
    let mut o = options(30.0, Vec::new());
    o.commands = vec![(FLOCK_BY_S + 1.0, OperatorCommand::EmergencyStop)];
    o.settle_after_finish_s = 1.5;
    let r = fly(&config, o);
    assert!(r.finished);
    assert_eq!(r.phases_reached.last(), Some(&SwarmPhase::EmergencyStop));
    for d in &r.per_drone {
        assert_eq!(d.phase, DronePhase::EmergencyStopped);
        assert_eq!(d.supervisor, "locked", "{}", d.name);
        assert!(
            d.final_position.z < 0.05,
            "{} still in the air: {:?}",
            d.name,
            d.final_position
        );
    }
    // E-stop goes out first on the radio: nothing else was sent after it.
    assert!(r.radios[0].stats.stats.estop.sent >= u64::from(config.flight.command_repeats));
}
