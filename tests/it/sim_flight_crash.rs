//! Crash and tumble detection on the default 10-drone flight (virtual time): a simulated
//! drone knocked into a tumble, and two drones pushed into each other, are emergency-stopped
//! on their own (their own e-stop, the others keep flocking and avoid them), and the events
//! are recorded as failsafes.
//!
//! The disturbance is applied to the simulated world between steps, so this file drives
//! the station and the simulated edges itself (the same lock-step loop as `flockd sim`,
//! without recording or metrics).

use std::time::Duration;

use flockd::config::FlockdConfig;
use flockd::flocking::RobotStatus;
use flockd::mocap::MocapSource;
use flockd::model::{DroneIndex, Quat, Vec3};
use flockd::sim::world::World;
use flockd::station::flight::{DronePhase, SwarmPhase};
use flockd::station::io::StationEvent;
use flockd::station::safety::Failsafe;
use flockd::station::{Station, StationInputs, StationOptions};

const STEP: Duration = Duration::from_millis(1);

struct Flight {
    events: Vec<(f64, StationEvent)>,
    station: Station,
    supervisors: Vec<String>,
    heights: Vec<f64>,
    min_separation_others: f64,
}

/// Fly `config` to the end, calling `disturb(now, world)` before every world step. The
/// smallest distance between two drones other than `excluded` is kept.
fn fly(
    config: &FlockdConfig,
    excluded: &[usize],
    mut disturb: impl FnMut(Duration, &mut World),
) -> Flight {
    let (swarm, mut radios, mut mocap) = crate::common::lockstep::sim_edges(config);
    let mut station = Station::new(&config.station_config().unwrap(), StationOptions::default())
        .expect("station");
    let mut planner = station.planner().expect("planner");
    let mut plans = Vec::new();
    let mut outcomes = Vec::new();
    let mut events = Vec::new();
    let mut min_separation_others = f64::INFINITY;
    let mut now = Duration::ZERO;
    let limit = Duration::from_secs(40);
    loop {
        let inputs = StationInputs {
            mocap: mocap.poll(now).expect("mocap frames"),
            outcomes: std::mem::take(&mut outcomes),
            commands: Vec::new(),
            swarm: Vec::new(),
            plans: std::mem::take(&mut plans),
        };
        let out = station.step(now, inputs);
        if let Some(request) = &out.plan_request {
            plans.push(planner.answer(request));
        }
        events.extend(out.events.into_iter().map(|e| (now.as_secs_f64(), e)));
        outcomes = crate::common::lockstep::send_packets(&mut radios, now, &out.packets);
        if out.finished || now >= limit {
            break;
        }
        let mut w = swarm.world.lock().expect("world lock");
        disturb(now, &mut w);
        let states = w.true_states();
        for i in 0..states.len() {
            for j in (i + 1)..states.len() {
                if !excluded.contains(&i) && !excluded.contains(&j) {
                    let d = (states[i].position - states[j].position).norm();
                    min_separation_others = min_separation_others.min(d);
                }
            }
        }
        w.step(STEP.as_secs_f64());
        now += STEP;
    }
    // Let the stopped drones finish falling.
    let mut w = swarm.world.lock().expect("world lock");
    for _ in 0..1500 {
        w.step(STEP.as_secs_f64());
    }
    Flight {
        events,
        station,
        supervisors: (0..w.len())
            .map(|i| {
                w.drone(i)
                    .expect("drone")
                    .supervisor_state()
                    .name()
                    .to_string()
            })
            .collect(),
        heights: w.true_states().iter().map(|s| s.position.z).collect(),
        min_separation_others,
    }
}

fn flock_start(f: &Flight) -> f64 {
    f.events
        .iter()
        .find_map(|(t, e)| match e {
            StationEvent::SwarmPhase {
                to: SwarmPhase::Flock,
                ..
            } => Some(*t),
            _ => None,
        })
        .expect("reached flock")
}

fn failsafes(f: &Flight) -> Vec<(f64, DroneIndex, Failsafe)> {
    f.events
        .iter()
        .filter_map(|(t, e)| match e {
            StationEvent::Failsafe {
                drone, failsafe, ..
            } => Some((*t, *drone, *failsafe)),
            _ => None,
        })
        .collect()
}

/// Status of `drone` in the last plan of the flight.
fn last_plan_status(f: &Flight, drone: usize) -> Option<RobotStatus> {
    f.events.iter().rev().find_map(|(_, e)| match e {
        StationEvent::Plan { robots, .. } => Some(robots[drone].status),
        _ => None,
    })
}

fn config() -> FlockdConfig {
    let mut c = FlockdConfig::default_config().unwrap();
    c.flight.mission_duration_s = 8.0;
    c
}

/// Drones 0..n except `stopped` finished the flight normally, without failsafes.
fn assert_others_fine(f: &Flight, stopped: &[usize]) {
    assert_eq!(f.station.phase(), SwarmPhase::Done);
    for i in 0..f.heights.len() {
        if stopped.contains(&i) {
            continue;
        }
        assert_eq!(
            f.station.drone_phase(DroneIndex(i)),
            Some(DronePhase::Disarmed),
            "drone {i}"
        );
        assert_eq!(f.station.drone_failsafe(DroneIndex(i)), None, "drone {i}");
        assert!(f.heights[i] < 0.05, "drone {i} not landed");
    }
    assert!(
        f.min_separation_others > 0.2,
        "the others came {} m close",
        f.min_separation_others
    );
}

#[test]
fn a_drone_knocked_into_a_tumble_is_stopped_on_its_own() {
    let config = config();
    let knock_at = Duration::from_secs(7);
    let f = fly(&config, &[4], |now, w| {
        // A blow that rolls it at 30 rad/s for 0.1 s, whatever its controller does.
        if now >= knock_at && now < knock_at + Duration::from_millis(100) {
            let d = w.drone_mut(4).expect("drone 4");
            let mut s = *d.true_state();
            s.angular_velocity = Vec3::new(30.0, 0.0, 0.0);
            d.set_true_state(s);
        }
    });
    assert!(flock_start(&f) < 5.0);
    let fs = failsafes(&f);
    assert_eq!(fs.len(), 1, "{fs:?}");
    let (t, drone, failsafe) = fs[0];
    assert_eq!((drone, failsafe), (DroneIndex(4), Failsafe::Tumble));
    // 60° at 30 rad/s takes 35 ms, 100 ms to confirm, a mocap frame or two of latency.
    let knocked = knock_at.as_secs_f64();
    assert!(t > knocked + 0.135 && t < knocked + 0.2, "stopped at {t}");
    assert_eq!(
        f.station.drone_phase(DroneIndex(4)),
        Some(DronePhase::EmergencyStopped)
    );
    // Its own e-stop reached it (the firmware locks), and no one else's.
    assert_eq!(f.supervisors[4], "locked");
    assert!(f.heights[4] < 0.05, "still in the air at {}", f.heights[4]);
    assert!(f.events.iter().all(|(_, e)| !matches!(
        e,
        StationEvent::SwarmPhase {
            to: SwarmPhase::EmergencyStop,
            ..
        }
    )));
    assert_eq!(last_plan_status(&f, 4), Some(RobotStatus::Obstacle));
    assert_eq!(last_plan_status(&f, 3), Some(RobotStatus::Active));
    assert_others_fine(&f, &[4]);
}

#[test]
fn two_drones_pushed_into_each_other_are_both_stopped() {
    let config = config();
    let (a, b) = (0, 1);
    let push_from = Duration::from_secs(7);
    let mut contact_since: Option<Duration> = None;
    let f = fly(&config, &[a, b], |now, w| {
        if now < push_from || contact_since.is_some_and(|t| now > t + Duration::from_millis(300)) {
            return;
        }
        // Drag b towards a at 3 m/s until their centres are 8 cm apart, then hold it there
        // (stuck together) for 0.3 s.
        let a_state = *w.drone(a).expect("drone a").true_state();
        let d = w.drone_mut(b).expect("drone b");
        let mut s = *d.true_state();
        let gap = a_state.position - s.position;
        if contact_since.is_none() && gap.norm() > 0.08 {
            s.velocity = gap.normalize() * 3.0;
            s.position += s.velocity * STEP.as_secs_f64();
        } else {
            contact_since.get_or_insert(now);
            s.position = a_state.position - gap.normalize() * 0.08;
            s.velocity = a_state.velocity;
        }
        s.orientation = Quat::identity();
        s.angular_velocity = Vec3::zeros();
        d.set_true_state(s);
    });
    let fs = failsafes(&f);
    let stopped: Vec<_> = fs.iter().map(|(_, d, k)| (*d, *k)).collect();
    assert_eq!(
        stopped,
        [
            (DroneIndex(a), Failsafe::Contact),
            (DroneIndex(b), Failsafe::Contact)
        ],
        "{fs:?}"
    );
    for i in [a, b] {
        assert_eq!(
            f.station.drone_phase(DroneIndex(i)),
            Some(DronePhase::EmergencyStopped)
        );
        assert_eq!(f.supervisors[i], "locked", "drone {i}");
        assert_eq!(last_plan_status(&f, i), Some(RobotStatus::Obstacle));
    }
    assert_others_fine(&f, &[a, b]);
}
