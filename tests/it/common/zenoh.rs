//! Zenoh stations in one test process: free loopback ports, link settings without
//! multicast, messages to send, and waiting (bounded) for what a bus receives.

use std::net::TcpListener;
use std::time::{Duration, Instant};

use flockd::config::swarm::SwarmBusKind;
use flockd::config::zenoh::ZenohMode;
use flockd::config::FlockdConfig;
use flockd::drive::sim_stations::split_config;
use flockd::drive::zenoh_bus::LinkSettings;
use flockd::station::flight::DronePhase;
use flockd::swarm::bus::{BusEvent, SwarmBus};
use flockd::swarm::messages::{RemoteDroneState, SwarmBody, SwarmMessage};
use flockd::Vec3;

/// How long a test waits for something to arrive over loopback before it fails (a loaded
/// CI machine may be slow; nothing here depends on how fast it is).
pub const PATIENCE: Duration = Duration::from_secs(30);

/// A TCP port on 127.0.0.1 that was free a moment ago.
pub fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// The default swarm cut to `stations` × 3 drones (k = 3) flying a `mission_s` mission,
/// split into stations of swarm `swarm` that find each other over Zenoh on `ports` (station
/// i listens on ports[i] and connects to the others').
pub fn zenoh_station_configs(
    stations: usize,
    mission_s: f64,
    swarm: &str,
    ports: &[u16],
) -> Vec<FlockdConfig> {
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(3 * stations);
    config.flocking.k = 3;
    config.flight.mission_duration_s = mission_s;
    let mut configs = split_config(&config, stations, swarm).unwrap();
    for (i, c) in configs.iter_mut().enumerate() {
        let bus = c.swarm.as_mut().unwrap();
        bus.bus = SwarmBusKind::Zenoh;
        bus.zenoh.listen = vec![endpoint(ports[i])];
        bus.zenoh.connect = (0..stations)
            .filter(|&j| j != i)
            .map(|j| endpoint(ports[j]))
            .collect();
    }
    configs
}

/// A loopback peer: listens on `listen`, connects to `connect`, no multicast.
pub fn peer(swarm: &str, station: &str, listen: Option<u16>, connect: &[u16]) -> LinkSettings {
    LinkSettings {
        swarm: swarm.into(),
        station: station.into(),
        mode: ZenohMode::Peer,
        listen: vec![endpoint(listen.unwrap_or(0))],
        connect: connect.iter().copied().map(endpoint).collect(),
        multicast_scouting: false,
        multicast_interface: "auto".into(),
        inbox_limit: 10_000,
    }
}

/// A `states` message of `station` with drones `names` at x = 0, 1, 2, … m.
pub fn states(swarm: &str, station: &str, seq: u64, names: &[&str]) -> SwarmMessage {
    let drones = names
        .iter()
        .enumerate()
        .map(|(i, name)| RemoteDroneState {
            name: name.to_string(),
            position: Vec3::new(i as f64, 0.5, 1.0),
            velocity: Vec3::new(0.1, 0.0, 0.0),
            position_std_m: 0.01,
            stamp: seq as f64 * 0.05,
            tracked: true,
            airborne: true,
            phase: DronePhase::Flocking,
        })
        .collect();
    SwarmMessage {
        swarm: swarm.into(),
        station: station.into(),
        sent_at: seq as f64 * 0.05,
        seq,
        body: SwarmBody::States { drones },
    }
}

/// Receive on `bus` (every 10 ms) until `done` holds for everything received so far, or
/// [`PATIENCE`] runs out; returns everything received.
pub fn receive_until(
    bus: &mut dyn SwarmBus,
    mut done: impl FnMut(&[BusEvent]) -> bool,
) -> Vec<BusEvent> {
    let deadline = Instant::now() + PATIENCE;
    let mut got = Vec::new();
    loop {
        got.extend(bus.receive());
        if done(&got) || Instant::now() > deadline {
            return got;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Whether `events` hold `StationJoined` for every one of `stations`.
pub fn joined_all(events: &[BusEvent], stations: &[&str]) -> bool {
    stations
        .iter()
        .all(|s| events.contains(&BusEvent::StationJoined(s.to_string())))
}
