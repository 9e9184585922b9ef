//! Trajectory mode end to end (virtual time, over CRTP to the simulated firmware): the
//! default 10-drone flight with `[streaming] mode = "trajectory"` takes off, flocks on one
//! high-level go-to per drone per planning period instead of full-state setpoints, lands
//! with every drone down and no collision; the go-tos are on the wire (acked commands at
//! the planning rate, no full-state setpoint during the flock) and the drones fly the
//! shaped plan closely. The same flight with `trajectory_command = "polynomial"` flocks on
//! one polynomial piece per drone per period, written into the drones' trajectory memories
//! (memory writes, acked, and a start per piece) and flown by their high-level commanders;
//! every drone's trajectory memory is found in its memory list first (id 1 on the simulated
//! Crazyflie 2.1, after the EEPROM) and no write to it is refused.

use flockd::config::{FlockdConfig, StreamingMode, TrajectoryCommand};
use flockd::drive::sim::{run_sim, SimOptions, SimReport};
use flockd::sim::firmware::crtp::TRAJECTORY_MEMORY_ID;
use flockd::station::flight::SwarmPhase;
use flockd::station::intent::Answer;
use flockd::station::StationEvent;

/// The default ten-drone flight in `mode` with `command`, its station events kept.
fn fly(mode: StreamingMode, command: TrajectoryCommand, mission_s: f64) -> SimReport {
    let mut config = FlockdConfig::default_config().expect("default config");
    config.streaming.mode = mode;
    config.streaming.trajectory_command = command;
    config.validate().expect("valid config");
    let options = SimOptions {
        mission_s: Some(mission_s),
        keep_events: true,
        ..SimOptions::default()
    };
    run_sim(&config, &options).expect("sim run")
}

#[test]
fn ten_drones_flock_and_land_on_go_tos() {
    let mission = 15.0;
    let r = fly(StreamingMode::Trajectory, TrajectoryCommand::GoTo, mission);
    assert!(r.finished, "{:?}", r.phases_reached);
    for phase in [
        SwarmPhase::TakeOff,
        SwarmPhase::Flock,
        SwarmPhase::Land,
        SwarmPhase::Done,
    ] {
        assert!(r.phases_reached.contains(&phase), "{:?}", r.phases_reached);
    }
    assert_eq!(r.collisions, 0, "{:?}", r.collision_events);
    assert!(r.all_landed, "{:?}", r.per_drone);
    assert!((r.flock_time_s - mission).abs() < 0.5, "{}", r.flock_time_s);
    let radio = &r.radios[0];
    // No full-state setpoint during the flock; the go-tos (10 drones at 5 Hz) plus the
    // e-stop keep-alive (2 repeats every 250 ms) are the commands.
    assert_eq!(radio.flock_setpoints_per_s, 0.0);
    assert!(
        radio.flock_commands_per_s >= 50.0 && radio.flock_commands_per_s <= 60.0,
        "{}",
        radio.flock_commands_per_s
    );
    assert!(
        radio.flock_poses_per_s >= 5.0 * 100.0 * 0.95,
        "{}",
        radio.flock_poses_per_s
    );
    let commands = &radio.stats.stats.command;
    assert_eq!(commands.no_ack, 0);
    assert!(
        commands.acked as f64 >= 10.0 * 5.0 * mission * 0.95,
        "{commands:?}"
    );
    // The drones fly the shaped plan the go-tos interpolate.
    assert!(
        r.tracking_error_rms_m < 0.05,
        "tracking error {} m rms",
        r.tracking_error_rms_m
    );
    let metrics = r.flock_metrics.expect("flock metrics");
    assert!(metrics.nearest_neighbour_spacing > 1.0, "{metrics:?}");
    // Go-tos need no trajectory memory: no drone's memory list is read.
    let memory_answers = r
        .events
        .iter()
        .filter(|(_, e)| {
            matches!(e, StationEvent::Answer { answer, .. }
                if matches!(answer, Answer::MemoryCount { .. } | Answer::MemoryInfo { .. }))
        })
        .count();
    assert_eq!(memory_answers, 0);
    assert_eq!(r.failsafe_events, 0);
}

#[test]
fn ten_drones_flock_and_land_on_uploaded_polynomials() {
    let mission = 12.0;
    let r = fly(
        StreamingMode::Trajectory,
        TrajectoryCommand::Polynomial,
        mission,
    );
    assert!(r.finished, "{:?}", r.phases_reached);
    assert!(
        r.phases_reached.contains(&SwarmPhase::Done),
        "{:?}",
        r.phases_reached
    );
    assert_eq!(r.collisions, 0, "{:?}", r.collision_events);
    assert!(r.all_landed, "{:?}", r.per_drone);
    assert!((r.flock_time_s - mission).abs() < 0.5, "{}", r.flock_time_s);
    let radio = &r.radios[0];
    assert_eq!(radio.flock_setpoints_per_s, 0.0);
    // Per drone and period: 4 memory writes and a start (10 drones at 5 Hz), plus the
    // e-stop keep-alive (8/s) and the first uploads (whole pieces, definitions).
    assert!(
        radio.flock_commands_per_s >= 10.0 * 5.0 * 5.0 * 0.95
            && radio.flock_commands_per_s <= 10.0 * 5.0 * 5.0 * 1.1 + 8.0,
        "{}",
        radio.flock_commands_per_s
    );
    let commands = &radio.stats.stats.command;
    assert_eq!(commands.no_ack, 0);
    assert!(
        r.tracking_error_rms_m < 0.05,
        "tracking error {} m rms",
        r.tracking_error_rms_m
    );
    let metrics = r.flock_metrics.expect("flock metrics");
    assert!(metrics.nearest_neighbour_spacing > 1.0, "{metrics:?}");
    // Each drone's memory list was read up to its trajectory memory (id 1, not 0), and
    // every piece went there: the simulated firmware refuses writes to any other id.
    let answers: Vec<_> = r
        .events
        .iter()
        .filter_map(|(_, e)| match e {
            StationEvent::Answer { drone, answer, .. } => Some((drone.0, answer)),
            _ => None,
        })
        .collect();
    assert_ne!(TRAJECTORY_MEMORY_ID, 0);
    for d in 0..r.drones {
        let found = answers.iter().any(|(i, a)| {
            *i == d
                && matches!(a, Answer::MemoryInfo { id, memory_type: 0x12, size: 4096 }
                    if *id == TRAJECTORY_MEMORY_ID)
        });
        assert!(found, "drone {d}: {answers:?}");
    }
    let refused: Vec<_> = answers
        .iter()
        .filter(|(_, a)| matches!(a, Answer::MemoryWriteRefused { .. }))
        .collect();
    assert!(refused.is_empty(), "{refused:?}");
    assert_eq!(r.failsafe_events, 0);
}
