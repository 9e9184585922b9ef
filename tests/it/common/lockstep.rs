//! The packet half of a lock-step driver loop, for tests that step the station core and
//! the simulated edges themselves (as `flockd sim` does, without its recording).

use std::time::Duration;

use flockd::station::scheduler::ScheduledPacket;
use flockd::station::{LinkOutcome, PacketOutcome};
use flockd::transport::Transport;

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
