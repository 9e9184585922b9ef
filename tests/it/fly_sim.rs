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
        mission_s: Some(0.5),
        record: Some(recording.clone()),
        socket: socket.clone(),
        auto_takeoff: true,
        time_limit: Some(Duration::from_secs(40)),
        handle_signals: false,
        fail_core_at: None,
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

    let replay = replay_file(flown.recording.as_ref().unwrap(), &ReplayOptions::default()).unwrap();
    assert!(!replay.torn, "{}", replay.recording_end);
    assert!(replay.matched, "{:?}", replay.first_mismatch);
    assert!(replay.matched_by_kind.get("plan").copied().unwrap_or(0) > 0);
    assert_eq!(replay.driver.as_deref(), Some("fly"));
}
