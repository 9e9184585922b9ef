//! `flockd fly` on `sim://` drones stopped for a second (SIGSTOP, then SIGCONT) while the
//! swarm flocks: the stall is reported, the simulated world catches up with the wall clock,
//! every drone is tracked again, the mission finishes and everyone lands on evidence.
//! Everything asserted is read from the process's output and its recording.

use std::time::Duration;

use flockd::config::FlockdConfig;
use flockd::model::MocapFrame;
use flockd::record::{topics, RecordingReader};
use flockd::station::flight::{DronePhase, SwarmPhase};
use flockd::station::io::StationEvent;

use crate::common::fly::{spawn_fly, wait_for_exit, wait_until_flocking};

/// Send `signal` to our own child.
fn signal(pid: libc::pid_t, signal: libc::c_int) {
    // SAFETY: a signal to our own child process.
    assert_eq!(unsafe { libc::kill(pid, signal) }, 0);
}

#[test]
fn a_stopped_and_continued_fly_catches_up_and_lands_everyone() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("stall.sock");
    let recording = dir.path().join("stall.mcap");
    let config_path = dir.path().join("stall.toml");
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(3);
    config.flocking.k = 2;
    config.flight.mission_duration_s = 8.0;
    std::fs::write(&config_path, config.to_toml_string().unwrap()).unwrap();

    let mut child = spawn_fly(&config_path, &socket, Some(&recording), 90);
    if !wait_until_flocking(&socket, Duration::from_secs(40)) {
        let _ = child.kill();
        panic!("the daemon never reached the flock phase");
    }

    // Stop the whole process (core, world and edges) for about a second, mid-flock.
    let pid = child.id() as libc::pid_t;
    std::thread::sleep(Duration::from_millis(1000));
    signal(pid, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(1200));
    signal(pid, libc::SIGCONT);

    wait_for_exit(&mut child, Duration::from_secs(90), "the stall");
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "exit {:?}\n{stdout}\n{stderr}",
        out.status
    );
    assert!(stdout.contains("finished"), "{stdout}");
    // The stall is reported, as the world falling behind the wall clock, and so is the
    // world catching up after it.
    let stall = stderr.find("behind the wall clock; catching up");
    let caught_up = stderr.find("caught up with the wall clock");
    assert!(
        stall.is_some() && caught_up > stall,
        "stall and catch-up not reported: {stderr}"
    );

    let reader = RecordingReader::open(&recording).unwrap();
    assert!(reader.is_complete(), "{}", reader.end());
    let events: Vec<(Duration, StationEvent)> = reader.decode_all(topics::STATION_EVENTS).unwrap();

    // The mission ran to its end: the swarm landed because the mission was complete.
    let land_reason = events.iter().find_map(|(_, e)| match e {
        StationEvent::SwarmPhase {
            to: SwarmPhase::Land,
            reason,
            ..
        } => Some(reason.clone()),
        _ => None,
    });
    assert_eq!(land_reason.as_deref(), Some("mission complete"));

    // No failsafe fired: no drone went tracking-stale (nor anything else) over the stall.
    let failsafes: Vec<&StationEvent> = events
        .iter()
        .map(|(_, e)| e)
        .filter(|e| matches!(e, StationEvent::Failsafe { .. }))
        .collect();
    assert!(failsafes.is_empty(), "{failsafes:?}");

    // Every drone landed on a pose (then disarmed).
    for (i, d) in config.drones.iter().enumerate() {
        let landed = events.iter().any(|(_, e)| {
            matches!(e, StationEvent::DronePhase { drone, to: DronePhase::Landed, reason, .. }
                if drone.0 == i && reason == "landed")
        });
        assert!(landed, "{} never landed on evidence", d.name);
    }

    // The simulated world caught up: a mocap frame is stamped with the simulated time of
    // its exposure and recorded at the station time it was handled; the stall shows as a
    // frame handled late, and by the end the two clocks agree again.
    let frames: Vec<(Duration, MocapFrame)> = reader.mocap_frames().unwrap();
    let behind = |(handled, f): &(Duration, MocapFrame)| {
        handled.as_secs_f64()
            - f.source_time_s
                .expect("the simulated mocap stamps its frames")
    };
    let last = frames.last().expect("mocap frames");
    assert!(
        behind(last) < 0.1,
        "the world ends {:.3} s behind the station",
        behind(last)
    );
    let (_, last) = last;
    for d in &config.drones {
        assert!(
            last.bodies
                .iter()
                .any(|b| b.name == d.mocap_body_name() && b.tracked),
            "{} is not seen at the end",
            d.name
        );
    }
}
