//! Several stations, one swarm, in one process: three stations of three simulated drones
//! each over the in-process bus, in lock-step virtual time.

use std::time::Duration;

use flockd::config::FlockdConfig;
use flockd::drive::replay::{replay_file, ReplayOptions};
use flockd::drive::sim::SimOptions;
use flockd::drive::sim_stations::{split_config, station_path, SimStations, SwarmSimReport};
use flockd::flocking::RobotStatus;
use flockd::station::flight::SwarmPhase;
use flockd::station::io::StationEvent;

const STATIONS: usize = 3;
const OWN: usize = 3;

/// Nine drones of the default swarm split into three stations, flocking `mission_s`.
fn configs(mission_s: f64) -> Vec<FlockdConfig> {
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(STATIONS * OWN);
    config.flocking.k = 3;
    config.flight.mission_duration_s = mission_s;
    split_config(&config, STATIONS, "lab").unwrap()
}

fn options(commands: Vec<(f64, flockd::station::OperatorCommand)>) -> SimOptions {
    SimOptions {
        keep_events: true,
        commands,
        ..SimOptions::default()
    }
}

/// Step until `until` returns true (or the run ends); false if it ended first.
fn step_until(sim: &mut SimStations, until: impl Fn(&SimStations) -> bool) -> bool {
    while !until(sim) {
        if !sim.step().unwrap() {
            return false;
        }
    }
    true
}

fn run_to_end(mut sim: SimStations) -> SwarmSimReport {
    while sim.step().unwrap() {}
    sim.finish().unwrap()
}

fn phase_time(report: &SwarmSimReport, station: usize, phase: SwarmPhase) -> f64 {
    report.stations[station]
        .1
        .phase_time(phase)
        .unwrap_or_else(|| panic!("station {station} never entered {phase:?}"))
}

fn land_reason(report: &SwarmSimReport, station: usize) -> String {
    report.stations[station]
        .1
        .events
        .iter()
        .find_map(|(_, e)| match e {
            StationEvent::SwarmPhase {
                to: SwarmPhase::Land,
                reason,
                ..
            } => Some(reason.clone()),
            _ => None,
        })
        .unwrap_or_default()
}

fn assert_every_drone_down(report: &SwarmSimReport) {
    for (name, r) in &report.stations {
        assert!(r.finished, "{name} did not finish");
        for d in &r.per_drone {
            assert!(
                d.landed && d.motors_off,
                "{name}: {} not down: {d:?}",
                d.name
            );
        }
    }
}

/// Plans of `station` whose neighbourhoods held a drone of another station (a robot index
/// past its own drones).
fn plans_with_remote_neighbours(report: &SwarmSimReport, station: usize) -> usize {
    report.stations[station]
        .1
        .events
        .iter()
        .filter(|(_, e)| match e {
            StationEvent::Plan { robots, .. } => robots.iter().any(|r| {
                r.status == RobotStatus::Active && r.plan.neighbors.iter().any(|&j| j >= OWN)
            }),
            _ => false,
        })
        .count()
}

#[test]
fn three_stations_fly_one_swarm_and_each_replays_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let configs = configs(6.0);
    let recorded: Vec<SimOptions> = configs
        .iter()
        .map(|c| SimOptions {
            record: Some(station_path(
                &dir.path().join("swarm.mcap"),
                &c.swarm.as_ref().unwrap().station,
            )),
            ..options(Vec::new())
        })
        .collect();
    let report = run_to_end(SimStations::start(&configs, &recorded).unwrap());
    assert_every_drone_down(&report);
    assert_eq!(report.collisions(), 0, "{report:#?}");
    assert!(report.cross_min_separation_m.is_finite());
    for phase in [SwarmPhase::TakeOff, SwarmPhase::Flock, SwarmPhase::Land] {
        let times: Vec<f64> = (0..STATIONS)
            .map(|s| phase_time(&report, s, phase))
            .collect();
        let spread = times.iter().cloned().fold(f64::MIN, f64::max)
            - times.iter().cloned().fold(f64::MAX, f64::min);
        // The phase messages go out at 20 Hz: the stations agree within two of them.
        assert!(spread <= 0.1, "{phase:?} entered at {times:?}");
    }
    for s in 0..STATIONS {
        assert!(
            plans_with_remote_neighbours(&report, s) > 0,
            "station {s} never planned with a neighbour of another station"
        );
        assert_eq!(land_reason(&report, s), "mission complete");
    }

    // Each station's recording replays on its own inputs, remote states included.
    for c in &configs {
        let station = &c.swarm.as_ref().unwrap().station;
        let path = station_path(&dir.path().join("swarm.mcap"), station);
        let replay = replay_file(&path, &ReplayOptions::default()).unwrap();
        assert!(replay.matched, "{station}: {:?}", replay.first_mismatch);
        assert!(replay.events_recorded > 0);
        assert_eq!(replay.events_recorded, replay.events_replayed);
        assert!(replay.matched_by_kind.get("plan").copied().unwrap_or(0) > 0);
    }

    // The same run again, without recordings: the same events at every station.
    let again =
        run_to_end(SimStations::start(&configs, &vec![options(Vec::new()); STATIONS]).unwrap());
    for ((name, a), (_, b)) in report.stations.iter().zip(&again.stations) {
        assert_eq!(a.events.len(), b.events.len(), "{name}");
        assert!(a.events == b.events, "{name}: the two runs differ");
    }
}

#[test]
fn a_station_that_drops_off_the_bus_is_avoided_and_lands_alone() {
    let configs = configs(8.0);
    let mut sim = SimStations::start(&configs, &vec![options(Vec::new()); STATIONS]).unwrap();
    let flocking = |sim: &SimStations| {
        sim.runs()
            .iter()
            .all(|r| r.station().phase() == SwarmPhase::Flock)
    };
    assert!(step_until(&mut sim, flocking));
    let flock_at = sim.now();
    assert!(step_until(&mut sim, |s| s.now() >= flock_at + Duration::from_secs(2)));
    sim.drop_bus(2);
    assert_eq!(sim.on_bus(), vec!["s1", "s2"]);
    // A second later the others see s3's drones stale and still plan around them.
    assert!(step_until(&mut sim, |s| s.now() >= flock_at + Duration::from_secs(3)));
    for s in 0..2 {
        let run = &sim.runs()[s];
        assert_eq!(run.station().phase(), SwarmPhase::Flock, "station {s}");
        let status = run.station().status(run.now());
        let gone = status.stations.iter().find(|r| r.station == "s3").unwrap();
        assert!(gone.gone);
        assert_eq!(gone.drones.len(), OWN);
        assert!(gone.drones.iter().all(|d| d.stale));
        let remote = run.station().swarm().unwrap().remote();
        let robots = remote.planner_inputs(run.now(), None);
        let from_s3 = remote
            .drones()
            .zip(&robots)
            .filter(|((station, _), _)| station.name == "s3");
        for (_, robot) in from_s3 {
            assert_eq!(robot.status, RobotStatus::Obstacle);
        }
    }
    // s3 lost the swarm and lands by itself.
    assert_ne!(sim.runs()[2].station().phase(), SwarmPhase::Flock);
    let report = run_to_end(sim);
    assert_every_drone_down(&report);
    assert_eq!(report.collisions(), 0, "{report:#?}");
    assert!(land_reason(&report, 2).starts_with("swarm lost"));
    for s in 0..2 {
        assert_eq!(land_reason(&report, s), "mission complete", "station {s}");
    }
}

#[test]
fn a_land_command_on_one_station_lands_every_station() {
    let configs = configs(30.0);
    let mut all = vec![options(Vec::new()); STATIONS];
    // The operator of s2 lands the swarm 8 s into the run (about 3 s of flocking).
    all[1] = options(vec![(8.0, flockd::station::OperatorCommand::Land)]);
    let report = run_to_end(SimStations::start(&configs, &all).unwrap());
    assert_every_drone_down(&report);
    assert_eq!(report.collisions(), 0);
    let flock = phase_time(&report, 1, SwarmPhase::Flock);
    assert!(flock < 8.0, "flocking began at {flock} s");
    for s in 0..STATIONS {
        let land = phase_time(&report, s, SwarmPhase::Land);
        assert!((8.0..8.1).contains(&land), "station {s} landed at {land} s");
    }
    assert_eq!(land_reason(&report, 1), "operator land");
    for s in [0, 2] {
        let obeyed = report.stations[s].1.events.iter().any(
            |(_, e)| matches!(e, StationEvent::SwarmCommand { station, .. } if station == "s2"),
        );
        assert!(obeyed, "station {s} did not obey s2's land");
    }
}
