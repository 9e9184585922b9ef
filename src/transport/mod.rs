//! The transport trait: the one seam between the station and the drones.
//!
//! A `Transport` is **one radio** (a Crazyradio dongle, a UART link, a UDP link, or a simulated radio)
//! on one channel. It moves raw CRTP radio bytes (header + payload, ≤ 31 bytes):
//! - unicast to a 5-byte radio address, acknowledged; the ack may carry a downlink packet
//!   from the drone (the Crazyflie answers in the ack payload, as the nRF51 does);
//! - broadcast to the fixed broadcast address `FF E7 E7 E7 E7`, never acked, no downlink.
//!
//! Implementations own their link-layer details (safelink bits, inline-mode framing,
//! syslink). Callers pass `now` (time since the start of the run) so that link-loss timing
//! and packet budgets are testable in virtual time. A send never blocks for longer than one
//! radio exchange and never panics on device errors: it returns `TransportError`.
//!
//! Middlewares (capture into the recording, fault injection) wrap any `Transport`.

use std::time::Duration;

pub mod capture;
pub mod crazyradio;
pub mod fault;
pub mod serial;
pub mod sim;
pub mod udp;

pub use crate::model::{Ack, Destination, RadioAddress, SendOutcome};

/// Per-radio counters.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TransportStats {
    pub unicast_sent: u64,
    pub unicast_acked: u64,
    pub broadcast_sent: u64,
    pub over_budget: u64,
    pub retries: u64,
    pub downlink_received: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("{what}: device not found")]
    NotFound { what: String },
    #[error("{what}: permission denied (see scripts/99-crazyradio.rules)")]
    PermissionDenied { what: String },
    #[error("{what}: device busy (another process owns it)")]
    Busy { what: String },
    #[error("{what}: device disconnected")]
    Disconnected { what: String },
    #[error("{what}: {detail}")]
    Device { what: String, detail: String },
    #[error("packet of {len} bytes exceeds the 31-byte radio limit")]
    PacketTooLong { len: usize },
}

/// Largest CRTP packet on any link (header + 30-byte payload).
pub const MAX_CRTP_PACKET: usize = 31;

/// What every link checks before sending: at most [`MAX_CRTP_PACKET`] bytes, and at least
/// the header byte (`link` names the link in the error).
pub fn check_packet(link: &str, packet: &[u8]) -> Result<(), TransportError> {
    if packet.len() > MAX_CRTP_PACKET {
        return Err(TransportError::PacketTooLong { len: packet.len() });
    }
    if packet.is_empty() {
        return Err(TransportError::Device {
            what: link.to_string(),
            detail: "empty packet (a CRTP packet has at least its header byte)".into(),
        });
    }
    Ok(())
}

/// One radio. See the module docs for the contract.
pub trait Transport: Send {
    /// Human-readable name, e.g. `radio://0/80/2M` or `sim://radio0`.
    fn name(&self) -> &str;
    /// Packets per second this radio can carry (all kinds together).
    fn budget_packets_per_s(&self) -> f64;
    /// Send one CRTP packet (header + payload).
    fn send(
        &mut self,
        now: Duration,
        destination: Destination,
        packet: &[u8],
    ) -> Result<SendOutcome, TransportError>;
    /// Counters since the transport was opened.
    fn stats(&self) -> TransportStats;
    /// Connect phase: set up the link to one drone (the Crazyradio runs the safelink
    /// handshake here, up to 10 exchanges) and start its link-loss clock. Returns whether
    /// the drone answered. Optional: `send` works on links never connected (the Crazyradio
    /// then sends without safelink). Default: nothing to set up, `Ok(true)`.
    fn connect(&mut self, now: Duration, address: RadioAddress) -> Result<bool, TransportError> {
        let _ = (now, address);
        Ok(true)
    }
    /// Unicast links that had no ack for longer than the transport's link timeout at
    /// `now` (the lost-link failsafe's input). Default: none.
    fn lost_links(&self, now: Duration) -> Vec<RadioAddress> {
        let _ = now;
        Vec::new()
    }
    /// Fault injection: stop (or resume) delivering broadcasts to one drone, as if it were
    /// out of range. Only simulated radios can do this; returns whether it was applied.
    /// Default: unsupported, `false`.
    fn exclude_from_broadcast(&mut self, address: RadioAddress, excluded: bool) -> bool {
        let _ = (address, excluded);
        false
    }
}

impl<T: Transport + ?Sized> Transport for Box<T> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn budget_packets_per_s(&self) -> f64 {
        (**self).budget_packets_per_s()
    }
    fn send(
        &mut self,
        now: Duration,
        destination: Destination,
        packet: &[u8],
    ) -> Result<SendOutcome, TransportError> {
        (**self).send(now, destination, packet)
    }
    fn stats(&self) -> TransportStats {
        (**self).stats()
    }
    fn connect(&mut self, now: Duration, address: RadioAddress) -> Result<bool, TransportError> {
        (**self).connect(now, address)
    }
    fn lost_links(&self, now: Duration) -> Vec<RadioAddress> {
        (**self).lost_links(now)
    }
    fn exclude_from_broadcast(&mut self, address: RadioAddress, excluded: bool) -> bool {
        (**self).exclude_from_broadcast(address, excluded)
    }
}
