//! The simulated lab (`flockd lab`): simulated Crazyflies served over UDP in real time, so
//! cflib scripts (`udp://127.0.0.1:19850`), `flockd fly` with `udp://` drones, or any other
//! CRTP-over-UDP client can fly flockd's physics.
//!
//! Wire (cflib's UDP driver convention, also CrazySim's): drone `i` listens on
//! `host:base_port + i` (cflib scans 19850–19859); every datagram carries exactly one CRTP
//! packet (header byte + at most 30 payload bytes). The probe, a lone `0xFF` (cflib's scan,
//! flockd's connect and poll), is answered with the null packet `0xF3`; other null packets
//! (`h & 0xF3 == 0xF3`, such as a `0xF3` answering it) are ignored; everything else is handed to the
//! drone's firmware at once ([`crate::sim::world::World::datagram`]). What the firmware
//! queues for downlink goes to the address that last sent a datagram to that port, one
//! packet per datagram, after every world step; nothing is sent before a client spoke.
//! Empty and over-long datagrams are counted and dropped.
//!
//! The drones are the config's `[[drones]]` (the first `--drones N`, at most 126; names,
//! initial positions and mocap bodies from the config, each with the default address
//! `E7E7E7E7E7` that a UDP client knows it by, on a simulated channel of its own), built by
//! [`super::sim_world::build_world`] with the config's `[sim]` settings: the same simulated
//! firmware as `flockd sim` (param and log TOCs, high-level commander, supervisor,
//! localization, platform and link services). Time: the world is stepped in 1 ms ticks up
//! to the wall clock of [`Lab::run`] (never skipping time after a stall); the world itself
//! reads no clock.
//!
//! With `vrpn_port` set, the lab also serves its simulated mocap (`mocap::sim`, the
//! config's `[mocap]` settings when `kind = "sim"`, polled at simulated time) as a VRPN
//! tracker server on `host:vrpn_port`, TCP and UDP ([`super::lab_mocap`]: VRPN's UDP mode
//! with its call-back, and TCP-only clients), one tracker per drone named as its mocap body
//! (`cf1`, ...).
//!
//! [`Lab::run`] returns a [`LabReport`] (per drone: datagrams, highest and final true
//! position, whether it flew and ended on the ground) when `duration` passes or `stop` is
//! set.

use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::lab_mocap::VrpnPublisher;
use super::sim_world::{build_world, SimScope, SimSwarm, SimWorldError};
use crate::config::{FlockdConfig, RadioConfig, SimEstimator, DEFAULT_RADIO_BUDGET};
use crate::mocap::sim::SimMocapSource;
use crate::mocap::MocapSource;

/// cflib's first simulator port.
pub const DEFAULT_BASE_PORT: u16 = 19850;
/// The probe: a lone null packet.
pub const PROBE: u8 = 0xFF;
/// The null packet the lab answers probes with.
pub const NULL_PACKET: u8 = 0xF3;
/// Largest CRTP packet (header + 30 payload bytes).
pub const MAX_DATAGRAM: usize = 31;
/// A drone higher than this (true position) has flown.
pub const FLEW_ABOVE_M: f64 = 0.1;
/// A drone lower than this at the end, motors off, is on the ground.
pub const GROUND_BELOW_M: f64 = 0.05;
/// One simulated channel per drone (see [`Lab::bind`]): at most 126.
pub const MAX_DRONES: usize = 126;
/// Ticks stepped between two looks at the sockets while catching up after a stall.
const CATCH_UP_BURST: u32 = 50;
/// Sleep between loop turns when the world is on time.
const IDLE: Duration = Duration::from_micros(300);

/// How to serve the lab.
#[derive(Debug, Clone, PartialEq)]
pub struct LabOptions {
    /// Serve the first `n` configured drones (default: all).
    pub drones: Option<usize>,
    /// Address to bind (default 127.0.0.1).
    pub host: IpAddr,
    /// Port of drone 0; drone `i` is on `base_port + i`. 0: any free port for each drone
    /// (the URIs say which).
    pub base_port: u16,
    /// Stop after this much wall time (default: until `stop`).
    pub duration: Option<Duration>,
    /// Override `[sim] estimator` (cflib scripts without mocap want `TrueState`).
    pub estimator: Option<SimEstimator>,
    /// Serve the simulated mocap as a VRPN server on this TCP port (0: any free port).
    pub vrpn_port: Option<u16>,
}

impl Default for LabOptions {
    fn default() -> Self {
        LabOptions {
            drones: None,
            host: IpAddr::V4(Ipv4Addr::LOCALHOST),
            base_port: DEFAULT_BASE_PORT,
            duration: None,
            estimator: None,
            vrpn_port: None,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LabError {
    #[error("{0}")]
    Config(#[from] crate::config::ConfigError),
    #[error("{0}")]
    World(#[from] SimWorldError),
    #[error("--drones {asked}: the config has {available} drones (1 to 126 can be served)")]
    DroneCount { asked: usize, available: usize },
    #[error("--base-port {base}: {count} drones need ports up to {last}, above 65535")]
    PortRange {
        base: u16,
        count: usize,
        last: usize,
    },
    #[error("simulated mocap: cannot serve VRPN on {address}: {source}")]
    Vrpn {
        address: SocketAddr,
        source: std::io::Error,
    },
    #[error("drone {drone} ({name}): cannot bind UDP {address}: {source}")]
    Bind {
        drone: usize,
        name: String,
        address: SocketAddr,
        source: std::io::Error,
    },
}

/// What one drone's link and flight did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LabDroneReport {
    pub name: String,
    /// The URI a client connects to, e.g. `udp://127.0.0.1:19850`.
    pub uri: String,
    pub datagrams_in: u64,
    pub datagrams_out: u64,
    /// Probes (lone `0xFF`) answered.
    pub probes: u64,
    /// Empty or over-long datagrams dropped.
    pub bad_datagrams: u64,
    /// Downlink packets that could not be sent (socket errors).
    pub send_errors: u64,
    /// True position at the highest point reached, m.
    pub highest_position: [f64; 3],
    /// True position at the end, m.
    pub final_position: [f64; 3],
    /// Rose above [`FLEW_ABOVE_M`].
    pub flew: bool,
    /// Ended below [`GROUND_BELOW_M`] with the motors off.
    pub on_ground: bool,
}

/// What the lab did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LabReport {
    /// Wall time served, s.
    pub duration_s: f64,
    /// Simulated time, s (equals the wall time unless the machine stalled at the end).
    pub sim_time_s: f64,
    pub drones: Vec<LabDroneReport>,
    /// VRPN clients that connected (0 without `vrpn_port`).
    pub vrpn_clients: u64,
    /// Of those, clients in VRPN's UDP mode (called back after a connection request).
    #[serde(default)]
    pub vrpn_udp_clients: u64,
}

/// One drone's socket and the client it answers.
struct DroneLink {
    socket: UdpSocket,
    uri: String,
    peer: Option<SocketAddr>,
    report: LabDroneReport,
}

/// The simulated lab, bound and ready to run.
pub struct Lab {
    swarm: SimSwarm,
    links: Vec<DroneLink>,
    duration: Option<Duration>,
    mocap: Option<(SimMocapSource, VrpnPublisher)>,
}

impl Lab {
    /// Build the world and bind one UDP socket per drone. See the module docs.
    pub fn bind(config: &FlockdConfig, options: &LabOptions) -> Result<Lab, LabError> {
        let mut config = config.clone();
        let available = config.drones.len();
        let count = options.drones.unwrap_or(available);
        if count == 0 || count > available || count > MAX_DRONES {
            return Err(LabError::DroneCount {
                asked: count,
                available,
            });
        }
        config.drones.truncate(count);
        // Each drone on its own simulated channel with the default address: a UDP link has
        // no radio addressing, so a client knows every drone as `E7E7E7E7E7` (my id 0xE7,
        // which packed mocap poses address), whatever the config's URIs say.
        config.radios = (0..count)
            .map(|i| RadioConfig {
                name: format!("udp{i}"),
                uri: format!("sim://{i}"),
                budget_packets_per_s: DEFAULT_RADIO_BUDGET,
            })
            .collect();
        for (i, drone) in config.drones.iter_mut().enumerate() {
            drone.uri = format!("sim://{i}/E7E7E7E7E7");
            drone.radio = None;
        }
        if let Some(e) = options.estimator {
            config.sim.estimator = e;
        }
        let last = usize::from(options.base_port) + count - 1;
        if last > usize::from(u16::MAX) {
            return Err(LabError::PortRange {
                base: options.base_port,
                count,
                last,
            });
        }
        let swarm = build_world(&config, SimScope::EveryDrone)?.ok_or(LabError::DroneCount {
            asked: count,
            available,
        })?;
        let mut links = Vec::with_capacity(count);
        for (i, spec) in swarm.specs.iter().enumerate() {
            let port = match options.base_port {
                0 => 0,
                base => base + i as u16,
            };
            let address = SocketAddr::new(options.host, port);
            let bind_error = |source| LabError::Bind {
                drone: i,
                name: spec.name.clone(),
                address,
                source,
            };
            let socket = UdpSocket::bind(address).map_err(bind_error)?;
            socket.set_nonblocking(true).map_err(bind_error)?;
            let bound = socket.local_addr().map_err(bind_error)?;
            let uri = format!("udp://{bound}");
            links.push(DroneLink {
                socket,
                peer: None,
                report: LabDroneReport {
                    name: spec.name.clone(),
                    uri: uri.clone(),
                    datagrams_in: 0,
                    datagrams_out: 0,
                    probes: 0,
                    bad_datagrams: 0,
                    send_errors: 0,
                    highest_position: spec.initial_position.into(),
                    final_position: spec.initial_position.into(),
                    flew: false,
                    on_ground: true,
                },
                uri,
            });
        }
        let mocap = match options.vrpn_port {
            None => None,
            Some(port) => {
                let address = SocketAddr::new(options.host, port);
                let source = swarm.open_mocap(&config, Vec::new())?;
                let names = swarm.specs.iter().map(|s| s.name.clone()).collect();
                let publisher = VrpnPublisher::bind(address, names)
                    .map_err(|source| LabError::Vrpn { address, source })?;
                Some((source, publisher))
            }
        };
        Ok(Lab {
            swarm,
            links,
            duration: options.duration,
            mocap,
        })
    }

    /// The VRPN server's address, when the lab serves its mocap.
    pub fn vrpn_address(&self) -> Option<SocketAddr> {
        self.mocap
            .as_ref()
            .and_then(|(_, publisher)| publisher.local_addr().ok())
    }

    /// The URIs clients connect to, in drone order.
    pub fn uris(&self) -> Vec<String> {
        self.links.iter().map(|l| l.uri.clone()).collect()
    }

    /// The simulated world (for a simulated mocap over the same drones).
    pub fn swarm(&self) -> &SimSwarm {
        &self.swarm
    }

    /// Serve until `duration` passes or `stop` is set; see the module docs.
    pub fn run(mut self, stop: &AtomicBool) -> LabReport {
        let start = Instant::now();
        let tick = Duration::from_millis(1);
        let mut simulated = Duration::ZERO;
        loop {
            let wall = start.elapsed();
            if stop.load(Ordering::Relaxed) || self.duration.is_some_and(|d| wall >= d) {
                break;
            }
            self.receive();
            let mut ticks = 0;
            while simulated + tick <= wall && ticks < CATCH_UP_BURST {
                self.swarm.step(tick);
                simulated += tick;
                ticks += 1;
            }
            if ticks > 0 {
                self.observe_and_send();
                self.publish_mocap(simulated);
            }
            if ticks < CATCH_UP_BURST {
                std::thread::sleep(IDLE);
            }
        }
        self.observe_and_send();
        LabReport {
            duration_s: start.elapsed().as_secs_f64(),
            sim_time_s: simulated.as_secs_f64(),
            vrpn_clients: self.mocap.as_ref().map_or(0, |(_, p)| p.clients_served),
            vrpn_udp_clients: self.mocap.as_ref().map_or(0, |(_, p)| p.udp_clients_served),
            drones: self.links.into_iter().map(|l| l.report).collect(),
        }
    }

    /// Accept VRPN clients and send them the mocap frames due by `now` (simulated time).
    fn publish_mocap(&mut self, now: Duration) {
        let Some((source, publisher)) = self.mocap.as_mut() else {
            return;
        };
        publisher.accept();
        // The simulated source never fails; a frame it cannot give is simply not sent.
        for frame in source.poll(now).unwrap_or_default() {
            publisher.publish(&frame);
        }
    }

    /// Read every waiting datagram of every drone and hand it to the world.
    fn receive(&mut self) {
        let mut buf = [0u8; 64];
        let mut world = self.swarm.world.lock().unwrap_or_else(|p| p.into_inner());
        for (i, link) in self.links.iter_mut().enumerate() {
            while let Ok((n, from)) = link.socket.recv_from(&mut buf) {
                link.report.datagrams_in += 1;
                link.peer = Some(from);
                let packet = &buf[..n];
                if packet.is_empty() || packet.len() > MAX_DATAGRAM {
                    link.report.bad_datagrams += 1;
                    continue;
                }
                if packet == [PROBE] {
                    link.report.probes += 1;
                    send(link, &[NULL_PACKET]);
                    continue;
                }
                world.datagram(i, packet);
            }
        }
    }

    /// Send every drone's queued downlink to its client and update the flight report.
    fn observe_and_send(&mut self) {
        let mut world = self.swarm.world.lock().unwrap_or_else(|p| p.into_inner());
        for (i, link) in self.links.iter_mut().enumerate() {
            if let Some(drone) = world.drone(i) {
                let p = drone.true_state().position;
                let r = &mut link.report;
                if p.z > r.highest_position[2] {
                    r.highest_position = p.into();
                }
                r.final_position = p.into();
                r.flew |= p.z > FLEW_ABOVE_M;
                r.on_ground =
                    p.z < GROUND_BELOW_M && drone.motor_commands().iter().all(|&f| f <= 0.0);
            }
            if link.peer.is_none() {
                continue;
            }
            for packet in world.take_downlink(i) {
                send(link, &packet);
            }
        }
    }
}

fn send(link: &mut DroneLink, packet: &[u8]) {
    let Some(peer) = link.peer else { return };
    match link.socket.send_to(packet, peer) {
        Ok(_) => link.report.datagrams_out += 1,
        Err(_) => link.report.send_errors += 1,
    }
}
