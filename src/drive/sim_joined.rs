//! One station of a swarm whose stations are simulated by separate processes
//! (`flockd sim STATION.toml --join-swarm`): this station's simulated world, radios, mocap,
//! core and recording, as `flockd sim` runs them, joined to the other stations over the
//! config's Zenoh bus (`[swarm]`, `[swarm.zenoh]`) and kept on one simulated clock with
//! them.
//!
//! Contract:
//! - Before its first step the station waits for every station of `[swarm] stations` to
//!   be on the bus, at most `swarm.phase_timeout_s` of wall time; it starts without those
//!   still missing (named in the report).
//! - After each 1 ms step it announces the simulated time it has reached and waits until
//!   every peer has reached it too (`crate::swarm::lockstep`): a peer's messages of one
//!   millisecond reach the core in this station's next one, however fast each process
//!   runs. Simulated time is the only clock the stations share; `--realtime` also paces
//!   it to the wall clock.
//! - A peer that leaves (its run ended, its process died) is not waited for again: its
//!   drones go stale for the core as over any bus. One that stays on the bus but does not
//!   step for [`STALL_PATIENCE`] of wall time is given up on the same way, and named.
//! - When this station's run is over it leaves the bus, and the others fly on.
//!
//! Two stations are deterministic (each sees one peer's messages, in its sending order);
//! with three or more, the order in which two peers' messages of the same millisecond
//! arrive may vary between runs.

use std::time::{Duration, Instant};

use serde::Serialize;

use super::sim::{SimError, SimOptions, SimReport, SimRun};
use super::zenoh_bus::ZenohBus;
use crate::config::swarm::SwarmBusKind;
use crate::config::FlockdConfig;
use crate::model::saturating_secs;

/// A peer that stays on the bus without reaching the next millisecond for this long of
/// wall time is no longer waited for.
pub const STALL_PATIENCE: Duration = Duration::from_secs(30);
/// While waiting, the last announcement is repeated this often (a peer that joined late
/// hears it).
pub const REPEAT_ANNOUNCEMENT: Duration = Duration::from_millis(100);

/// What one station of a lock-stepped swarm flew, and how the lock step went.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JoinedSimReport {
    pub station: String,
    /// The station's own report (as `flockd sim` gives for one station).
    pub report: SimReport,
    /// Expected stations that had not joined when this one started.
    pub missing_at_start: Vec<String>,
    /// Peers that left or were given up on during the run, in name order.
    pub peers_gone: Vec<String>,
    /// Peers given up on because they stalled ([`STALL_PATIENCE`]).
    pub given_up_on: Vec<String>,
    /// Wall time spent waiting for peers (start included), s.
    pub waited_s: f64,
    /// Swarm messages and bytes sent and received over the bus.
    pub sent_messages: u64,
    pub sent_bytes: u64,
    pub received_messages: u64,
    pub received_bytes: u64,
}

/// Fly this station's part of the swarm to the end (see the module docs).
pub fn run_sim_joined(
    config: &FlockdConfig,
    options: &SimOptions,
) -> Result<JoinedSimReport, SimError> {
    let invalid = |detail: String| SimError::Stations(detail);
    let swarm = config
        .swarm
        .as_ref()
        .ok_or_else(|| invalid("--join-swarm needs a [swarm] table (name, station)".into()))?;
    if swarm.bus != SwarmBusKind::Zenoh {
        return Err(invalid(format!(
            "--join-swarm joins the other processes over Zenoh; swarm.bus is {:?}",
            swarm.bus
        )));
    }
    let mut run = SimRun::start(config, options)?;
    let bus = ZenohBus::open(swarm).map_err(|e| invalid(e.to_string()))?;
    let mut clock = bus
        .lockstep(&swarm.stations)
        .map_err(|e| invalid(e.to_string()))?;
    run.edges_mut().set_swarm_bus(Box::new(bus));

    let waiting = Instant::now();
    let missing_at_start = clock.wait_for_peers(saturating_secs(swarm.phase_timeout_s));
    let mut waited = waiting.elapsed();
    for station in &missing_at_start {
        tracing::warn!("station {station} has not joined the swarm: starting without it");
        clock.give_up_on(station);
    }
    let mut given_up_on = Vec::new();
    loop {
        let more = run.step()?;
        clock
            .announce(run.now())
            .map_err(|e| invalid(e.to_string()))?;
        if !more {
            break;
        }
        let waiting = Instant::now();
        let holding = clock.wait_for_time(run.now(), STALL_PATIENCE, REPEAT_ANNOUNCEMENT);
        waited += waiting.elapsed();
        for station in holding {
            tracing::warn!(
                "station {station} has not stepped past {:.3} s for {} s: no longer waiting for it",
                run.now().as_secs_f64(),
                STALL_PATIENCE.as_secs()
            );
            clock.give_up_on(&station);
            given_up_on.push(station);
        }
        run.pace();
    }
    let traffic = clock.traffic();
    let peers_gone = clock.gone();
    drop(clock);
    run.edges_mut().drop_swarm_bus();
    let report = run.finish()?;
    Ok(JoinedSimReport {
        station: swarm.station.clone(),
        report,
        missing_at_start,
        peers_gone,
        given_up_on,
        waited_s: waited.as_secs_f64(),
        sent_messages: traffic.sent_messages,
        sent_bytes: traffic.sent_bytes,
        received_messages: traffic.received_messages,
        received_bytes: traffic.received_bytes,
    })
}
