//! The station loop in lock-step with a simulated swarm, without the `flockd sim` driver:
//! build the world and its loopback radio, put them behind `drive::Edges`, and step the pure
//! station core on a 1 ms grid until the flight (takeoff, 5 s of flocking, landing) is over.
//!
//! Run: `cargo run --release --example station_loop`

use std::time::Duration;

use flockd::config::FlockdConfig;
use flockd::drive::connect::connect_drones;
use flockd::drive::plan_worker::PlanWorker;
use flockd::drive::sim_world::{build_world, SimScope};
use flockd::drive::{Edges, RecordPolicy};
use flockd::station::{Station, StationOptions};
use flockd::transport::Transport;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // Four drones of the built-in config, five seconds of flocking.
    let mut config = FlockdConfig::default_config()?;
    config.drones.truncate(4);
    config.flight.mission_duration_s = 5.0;

    // The simulated world, one loopback radio per [[radios]] entry, the simulated mocap.
    let swarm = build_world(&config, SimScope::EveryDrone)?.ok_or("no drones")?;
    let mut radios: Vec<Box<dyn Transport>> = Vec::new();
    for (r, radio) in config.radios.iter().enumerate() {
        radios.push(Box::new(swarm.open_radio(
            &config,
            r,
            radio,
            Vec::new(),
            Vec::new(),
        )?));
    }
    let mocap = Box::new(swarm.open_mocap(&config, Vec::new())?);
    let names = config.radios.iter().map(|r| r.name.clone()).collect();
    let policy = RecordPolicy {
        packets: false,
        every_step: false,
    };
    // The pure core: time is an argument, no clock, no I/O. Its plans are solved by the
    // driver's planner (inline here: virtual time).
    let mut station = Station::new(&config.station_config()?, StationOptions::default())?;
    let planner = PlanWorker::inline(station.planner()?);
    let mut edges = Edges::new(radios, names, mocap, None, policy, planner);
    connect_drones(&config, edges.transports_mut(), Duration::ZERO)?;

    let step = Duration::from_millis(1);
    let mut now = Duration::ZERO;
    let mut packets = 0usize;
    while now < Duration::from_secs(60) {
        let frames = edges.poll_mocap(now)?;
        let out = edges.step(&mut station, now, frames, Vec::new());
        packets += out.packets.len();
        if out.finished {
            break;
        }
        swarm.step(step);
        now += step;
    }
    println!(
        "{:.1} s simulated, {packets} packets sent, phases: {:?}",
        now.as_secs_f64(),
        station.phases_reached()
    );
    if station.is_finished() {
        Ok(())
    } else {
        Err("the flight did not finish within 60 s".into())
    }
}
