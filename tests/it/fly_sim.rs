//! `flockd fly` in real time on `sim://` links: the operator socket answers during the
//! flight, the flight finishes, and its recording replays identically.

use std::time::Duration;

use flockd::config::FlockdConfig;
use flockd::drive::fly::{run_fly, FlyOptions};
use flockd::drive::operator_socket::{request, Request};
use flockd::drive::replay::{replay_file, ReplayOptions};
use flockd::station::flight::SwarmPhase;

#[test]
fn real_time_sim_flight_answers_ctl_and_replays() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("flockd.sock");
    let recording = dir.path().join("fly.mcap");
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(3);
    config.flocking.k = 2;
    let options = FlyOptions {
        live: None,
        mission_s: Some(0.5),
        record: Some(recording.clone()),
        socket: socket.clone(),
        auto_takeoff: true,
        time_limit: Some(Duration::from_secs(40)),
        handle_signals: false,
        fail_core_at: None,
        config_source: String::new(),
        status_interval: None,
        plan_in_step: false,
        skip_preflight: false,
        swarm_bus: None,
    };
    let flight = std::thread::spawn(move || run_fly(&config, &options));

    // Ask for the status over the real socket while flying.
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let mut status = None;
    for _ in 0..200 {
        if let Ok(r) = runtime.block_on(request(&socket, Request::Status)) {
            status = Some(r);
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = status.expect("the operator socket never answered");
    assert!(status.ok);
    let report = status.status.unwrap();
    assert_eq!(report.drones.len(), 3);

    let flown = flight.join().unwrap().unwrap();
    assert!(flown.finished, "{flown:?}");
    for phase in [SwarmPhase::TakeOff, SwarmPhase::Flock, SwarmPhase::Land] {
        assert!(
            flown.phases_reached.contains(&phase),
            "{:?}",
            flown.phases_reached
        );
    }
    assert!(!socket.exists(), "socket file left behind");
    // The planner thread answered the core's requests while the loop streamed.
    assert!(flown.planning.applied > 0, "{:?}", flown.planning);
    assert!(flown.solve_ms.is_some());
    let timing = flown
        .loop_timing
        .frame_to_setpoint
        .expect("frames were timed");
    assert!(timing.samples > 10, "{timing:?}");

    let replay = replay_file(flown.recording.as_ref().unwrap(), &ReplayOptions::default()).unwrap();
    assert!(!replay.torn, "{}", replay.recording_end);
    assert!(replay.matched, "{:?}", replay.first_mismatch);
    assert!(replay.matched_by_kind.get("plan").copied().unwrap_or(0) > 0);
    assert_eq!(replay.driver.as_deref(), Some("fly"));
}

/// The core fails (a deliberate panic) while the swarm flocks: the last-resort path lands
/// every drone without it, stops the motors, closes the recording and returns the error.
#[test]
fn a_core_failure_in_flight_lands_everyone_without_the_core() {
    use flockd::drive::fly::FlyError;
    use flockd::model::MocapFrame;
    use flockd::record::{topics, PacketBatch, PacketRecord, RecordingReader};
    use flockd::station::io::StationEvent;

    let dir = tempfile::tempdir().unwrap();
    let recording = dir.path().join("fly.mcap");
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(3);
    config.flocking.k = 2;
    let fail_at = Duration::from_secs(9);
    let options = FlyOptions {
        live: None,
        mission_s: Some(60.0),
        record: Some(recording.clone()),
        socket: dir.path().join("flockd.sock"),
        auto_takeoff: true,
        time_limit: Some(Duration::from_secs(60)),
        handle_signals: false,
        fail_core_at: Some(fail_at),
        config_source: String::new(),
        status_interval: None,
        plan_in_step: false,
        skip_preflight: false,
        swarm_bus: None,
    };
    let err = run_fly(&config, &options).expect_err("the core was made to fail");
    let FlyError::CoreFailed { landing, .. } = &err else {
        panic!("{err}");
    };
    assert!(
        landing.land_broadcasts > 0 && landing.estop_broadcasts > 0,
        "{err}"
    );

    let rec = RecordingReader::open(&recording).unwrap();
    assert!(rec.is_complete(), "{}", rec.end());
    let events: Vec<(Duration, StationEvent)> = rec.decode_all(topics::STATION_EVENTS).unwrap();
    let flocking_since = events.iter().find_map(|(_, e)| match e {
        StationEvent::SwarmPhase {
            t,
            to: SwarmPhase::Flock,
            ..
        } => Some(*t),
        _ => None,
    });
    assert!(
        flocking_since.is_some_and(|t| t < fail_at.as_secs_f64()),
        "the swarm was not flocking when the core failed: {flocking_since:?}"
    );
    // The last pose of every drone, recorded by the last resort, is on the floor.
    let frames: Vec<(Duration, MocapFrame)> = rec.mocap_frames().unwrap();
    for d in &config.drones {
        let last = frames
            .iter()
            .rev()
            .find_map(|(_, f)| f.bodies.iter().find(|b| b.name == d.mocap_body_name()))
            .expect("poses of every drone");
        assert!(
            last.position.z < 0.1,
            "{} ends at {:?}",
            d.name,
            last.position
        );
    }
    let batches: Vec<PacketBatch> = rec
        .messages_on(&topics::radio_packets("radio0"))
        .map(|m| m.decode_packet_batch().unwrap())
        .collect();
    let packets: Vec<(Duration, PacketRecord)> =
        batches.iter().flat_map(PacketBatch::records).collect();
    let last_kinds: Vec<&str> = packets
        .iter()
        .rev()
        .take(3)
        .map(|(_, p)| p.kind.as_str())
        .collect();
    assert!(
        last_kinds.iter().all(|k| *k == "emergency_stop"),
        "the last packets are {last_kinds:?}"
    );
}
