//! The edges of a lock-step driver loop, for tests that step the station core and the
//! simulated edges themselves (as `flockd sim` does, without its recording).

use std::time::Duration;

use flockd::config::FlockdConfig;
use flockd::drive::connect::connect_drones;
use flockd::drive::sim_world::{build_world, SimScope, SimSwarm};
use flockd::mocap::sim::SimMocapSource;
use flockd::station::scheduler::ScheduledPacket;
use flockd::station::{LinkOutcome, PacketOutcome};
use flockd::transport::Transport;

/// The simulated world of every drone of `config`, its radios (links set up) and its mocap.
pub fn sim_edges(config: &FlockdConfig) -> (SimSwarm, Vec<Box<dyn Transport>>, SimMocapSource) {
    let swarm = build_world(config, SimScope::EveryDrone)
        .expect("world")
        .expect("drones");
    let mut radios: Vec<Box<dyn Transport>> = config
        .radios
        .iter()
        .enumerate()
        .map(|(r, rc)| {
            Box::new(
                swarm
                    .open_radio(config, r, rc, Vec::new(), Vec::new())
                    .expect("radio"),
            ) as Box<dyn Transport>
        })
        .collect();
    let mocap = swarm.open_mocap(config, Vec::new()).expect("mocap");
    connect_drones(config, &mut radios, Duration::ZERO).expect("connect");
    (swarm, radios, mocap)
}

/// Send every packet on its radio at `now`; what became of each, for the next step.
pub fn send_packets(
    radios: &mut [Box<dyn Transport>],
    now: Duration,
    packets: &[ScheduledPacket],
) -> Vec<PacketOutcome> {
    packets
        .iter()
        .map(|p| {
            let outcome = match radios[p.radio].send(now, p.destination(), &p.bytes) {
                Ok(o) => LinkOutcome::from(&o),
                Err(e) => LinkOutcome::Error {
                    detail: e.to_string(),
                },
            };
            PacketOutcome {
                packet_id: p.id,
                outcome,
            }
        })
        .collect()
}
