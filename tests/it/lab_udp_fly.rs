//! `flockd fly` over `udp://` links against a simulated lab (served from a thread, as
//! `flockd lab` would from another process): the station connects, takes off, flocks and
//! lands two drones it reaches only through UDP datagrams, with the lab's simulated mocap
//! read over VRPN; the lab's report shows both flew and are back on the ground. The lab
//! also answers cflib's scan probe.

use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use flockd::config::FlockdConfig;
use flockd::drive::fly::{run_fly, FlyOptions};
use flockd::drive::lab::{Lab, LabOptions};
use flockd::station::flight::SwarmPhase;

#[test]
fn the_lab_answers_the_null_probe() {
    let config = FlockdConfig::default_config().unwrap();
    let options = LabOptions {
        drones: Some(2),
        base_port: 0,
        duration: Some(Duration::from_secs(5)),
        ..LabOptions::default()
    };
    let lab = Lab::bind(&config, &options).unwrap();
    let uris = lab.uris();
    let stop = Arc::new(AtomicBool::new(false));
    let served = {
        let stop = stop.clone();
        std::thread::spawn(move || lab.run(&stop))
    };
    let probe = UdpSocket::bind("127.0.0.1:0").unwrap();
    probe
        .set_read_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    probe.connect(uris[1].trim_start_matches("udp://")).unwrap();
    probe.send(&[0xFF]).unwrap();
    let mut answer = [0u8; 32];
    let n = probe.recv(&mut answer).unwrap();
    stop.store(true, Ordering::Relaxed);
    let report = served.join().unwrap();
    assert_eq!(&answer[..n], &[0xF3]);
    assert_eq!((report.drones[1].probes, report.drones[0].probes), (1, 0));
}

/// A fly config for the lab's drones: one `udp://` link per drone, mocap from the lab's
/// VRPN server in VRPN's UDP mode (connection request, call-back, reports by UDP).
fn fly_config(lab: &FlockdConfig, uris: &[String], vrpn: std::net::SocketAddr) -> FlockdConfig {
    let mut text = String::from(
        "description = \"two lab drones over UDP\"\n\
         [flocking]\ncontroller = \"mfa\"\npreset = \"flockd\"\nk = 1\ndims = 2\n\
         [flight]\nheight_m = 0.8\nmission_duration_s = 1.0\n",
    );
    let trackers: Vec<String> = lab
        .drones
        .iter()
        .map(|d| format!("\"{}@{vrpn}\"", d.name))
        .collect();
    text += &format!(
        "[mocap]\nkind = \"vrpn\"\ntransport = \"udp\"\ntrackers = [{}]\n",
        trackers.join(", ")
    );
    for (i, (d, uri)) in lab.drones.iter().zip(uris).enumerate() {
        let [x, y, z] = d.initial_position;
        text += &format!(
            "[[radios]]\nname = \"udp{i}\"\nuri = \"{uri}\"\n\
             [[drones]]\nname = \"{}\"\nuri = \"{uri}\"\ninitial_position = [{x}, {y}, {z}]\n",
            d.name
        );
    }
    FlockdConfig::from_toml_str(&text, "lab_udp_fly.toml").unwrap()
}

#[test]
fn flockd_flies_the_lab_over_udp_links_with_its_vrpn_mocap() {
    let dir = tempfile::tempdir().unwrap();
    let mut lab_config = FlockdConfig::default_config().unwrap();
    lab_config.drones.truncate(2);
    let options = LabOptions {
        base_port: 0,
        duration: Some(Duration::from_secs(60)),
        vrpn_port: Some(0),
        ..LabOptions::default()
    };
    let lab = Lab::bind(&lab_config, &options).unwrap();
    let config = fly_config(&lab_config, &lab.uris(), lab.vrpn_address().unwrap());
    let fly_options = FlyOptions {
        live: None,
        mission_s: None,
        record: None,
        socket: dir.path().join("flockd.sock"),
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
    let stop = Arc::new(AtomicBool::new(false));
    let served = {
        let stop = stop.clone();
        std::thread::spawn(move || lab.run(&stop))
    };
    let flown = run_fly(&config, &fly_options);
    // Let the lab see the motors stop after the landing.
    std::thread::sleep(Duration::from_millis(300));
    stop.store(true, Ordering::Relaxed);
    let report = served.join().unwrap();
    let flown = flown.unwrap();
    assert!(flown.finished, "{flown:?}");
    for phase in [SwarmPhase::TakeOff, SwarmPhase::Flock, SwarmPhase::Land] {
        assert!(
            flown.phases_reached.contains(&phase),
            "{:?}",
            flown.phases_reached
        );
    }
    assert!(report.vrpn_clients >= 1, "{report:?}");
    assert_eq!(
        report.vrpn_udp_clients, report.vrpn_clients,
        "every VRPN client called back (UDP mode): {report:?}"
    );
    for drone in &report.drones {
        assert!(drone.flew && drone.on_ground, "{drone:?}");
        assert!(
            (drone.highest_position[2] - config.flight.height_m).abs() < 0.2,
            "{drone:?}"
        );
        assert!(
            drone.datagrams_in > 100 && drone.datagrams_out > 10,
            "{drone:?}"
        );
    }
}
