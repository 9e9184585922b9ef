//! `flockd fly` as a process: `flockd ctl status` answers, Ctrl-C (SIGINT) lands everyone
//! and the daemon exits cleanly, leaving a complete recording.

use std::time::{Duration, Instant};

use flockd::config::FlockdConfig;
use flockd::record::RecordingReader;

use crate::common::bin::flockd;
use crate::common::fly::{spawn_fly, wait_for_exit, wait_until_flocking};

#[test]
fn sigint_lands_and_exits_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("fly.sock");
    let recording = dir.path().join("fly.mcap");
    let config_path = dir.path().join("fly.toml");
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(3);
    config.flocking.k = 2;
    config.flight.mission_duration_s = 0.0; // flock until told otherwise
    std::fs::write(&config_path, config.to_toml_string().unwrap()).unwrap();

    let mut child = spawn_fly(&config_path, &socket, Some(&recording), 60);
    assert!(
        wait_until_flocking(&socket, Duration::from_secs(30)),
        "the daemon never reached the flock phase"
    );

    // Ctrl-C: land everyone, then exit on its own.
    let pid = child.id() as libc::pid_t;
    // SAFETY: sending a signal to our own child process.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGINT) }, 0);
    let status = wait_for_exit(&mut child, Duration::from_secs(30), "Ctrl-C");
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(status.success(), "exit {status:?}\n{stdout}\n{stderr}");
    assert!(stderr.contains("Ctrl-C: landing"), "{stderr}");
    assert!(stdout.contains("finished"), "{stdout}");
    assert!(stdout.contains("land"), "{stdout}");
    assert!(!socket.exists());

    let reader = RecordingReader::open(&recording).unwrap();
    assert!(reader.is_complete(), "{}", reader.end());
    // The land command is in the recorded inputs.
    assert!(reader
        .messages_on(flockd::record::topics::STATION_INPUTS)
        .any(|m| String::from_utf8_lossy(&m.data).contains("\"land\"")));
}

#[test]
fn ctl_estop_stops_everyone_and_ends_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("estop.sock");
    let recording = dir.path().join("estop.mcap");
    let config_path = dir.path().join("estop.toml");
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(2);
    config.flocking.k = 1;
    config.flight.mission_duration_s = 0.0;
    std::fs::write(&config_path, config.to_toml_string().unwrap()).unwrap();
    let mut child = spawn_fly(&config_path, &socket, Some(&recording), 60);
    // E-stop as soon as the daemon answers (during takeoff or flocking).
    let start = Instant::now();
    let mut sent = false;
    while start.elapsed() < Duration::from_secs(30) && !sent {
        let out = flockd()
            .args(["ctl", "estop", "--socket"])
            .arg(&socket)
            .output()
            .unwrap();
        sent = out.status.success();
        if !sent {
            std::thread::sleep(Duration::from_millis(100));
        }
    }
    assert!(sent, "ctl estop never got through");
    wait_for_exit(&mut child, Duration::from_secs(20), "the e-stop");
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("emergency_stop"), "{stdout}");
    // An e-stopped flight is never a success, and the daemon logged the request.
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("ctl estop at") && stderr.contains("emergency stop sent"),
        "{stderr}"
    );
    let reader = RecordingReader::open(&recording).unwrap();
    assert!(reader.is_complete(), "{}", reader.end());
    // The recording names the config it flew.
    let info = reader.run_info().expect("run info");
    assert_eq!(info.config_source, config_path.display().to_string());
    let estops = reader
        .messages()
        .iter()
        .filter(|m| m.topic.starts_with("/radio/") && m.topic.ends_with("/packets"))
        .flat_map(|m| m.decode_packet_batch().unwrap().packets)
        .filter(|p| p.kind == "emergency_stop")
        .count();
    assert!(estops > 0, "no emergency-stop packet was sent");
}

/// Two drones that flock until told otherwise, without a recording.
fn write_two_drone_flock(config_path: &std::path::Path) {
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(2);
    config.flocking.k = 1;
    config.flight.mission_duration_s = 0.0;
    config.recording.enabled = false;
    std::fs::write(config_path, config.to_toml_string().unwrap()).unwrap();
}

#[test]
fn second_sigint_is_an_emergency_stop() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("twice.sock");
    let config_path = dir.path().join("twice.toml");
    write_two_drone_flock(&config_path);
    let mut child = spawn_fly(&config_path, &socket, None, 60);
    // In flight, so that the landing the first Ctrl-C starts is still under way when the
    // second one comes.
    assert!(
        wait_until_flocking(&socket, Duration::from_secs(30)),
        "the daemon never reached the flock phase"
    );
    let pid = child.id() as libc::pid_t;
    // SAFETY: signals to our own child process.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGINT) }, 0);
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(unsafe { libc::kill(pid, libc::SIGINT) }, 0);
    wait_for_exit(&mut child, Duration::from_secs(20), "two Ctrl-C");
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stderr.contains("EMERGENCY STOP"), "{stderr}");
    assert!(stdout.contains("emergency_stop"), "{stdout}");
}

#[test]
fn ctrl_c_is_handled_from_the_moment_the_socket_answers() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("early.sock");
    let config_path = dir.path().join("early.toml");
    write_two_drone_flock(&config_path);
    let mut child = spawn_fly(&config_path, &socket, None, 60);
    let start = Instant::now();
    while !socket.exists() && start.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(socket.exists(), "the daemon never opened its socket");
    // SAFETY: a signal to our own child process.
    assert_eq!(
        unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) },
        0
    );
    let status = wait_for_exit(&mut child, Duration::from_secs(30), "an early Ctrl-C");
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    // Killed by the signal, the daemon would have no exit code and print nothing.
    assert!(
        status.code().is_some(),
        "killed by SIGINT: {status:?}\n{stderr}"
    );
    assert!(stderr.contains("Ctrl-C: landing"), "{stderr}");
}
