//! What a send to a drone is and what becomes of it: radio addresses, destinations, acks.
//!
//! Contract: these are the values the station core schedules and receives back; the
//! `crate::transport` implementations (Crazyradio, UART, the simulated radio) produce them.
//! A unicast is acknowledged (the ack may carry the drone's queued downlink packet, as the
//! Crazyflie's nRF51 answers in the ack payload); a broadcast never is.

/// The 5 address bytes sent to the dongle, in URI order (most significant first).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub struct RadioAddress(pub [u8; 5]);

impl RadioAddress {
    /// The broadcast address every Crazyflie also listens on.
    pub const BROADCAST: RadioAddress = RadioAddress([0xFF, 0xE7, 0xE7, 0xE7, 0xE7]);

    /// Firmware "my id" for packed localization: the lowest address byte.
    pub fn drone_id(&self) -> u8 {
        self.0[4]
    }
}

/// Where a packet goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Destination {
    Unicast(RadioAddress),
    Broadcast,
}

/// An acknowledgement from the drone.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Ack {
    /// Retransmissions used (0..=15).
    pub retries: u8,
    /// Received signal stronger than about −64 dBm.
    pub power_detector: bool,
    /// RSSI in dBm when the radio reports it (CR 2.0 inline mode 2).
    pub rssi_dbm: Option<i16>,
    /// New downlink CRTP bytes carried by the ack (header + payload); `None` when the ack
    /// was empty, a null packet, or a safelink duplicate.
    pub downlink: Option<Vec<u8>>,
}

/// What became of one send.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SendOutcome {
    /// Unicast delivered and acknowledged.
    Acked(Ack),
    /// Unicast sent but no ack after all retries.
    NoAck,
    /// Broadcast handed to the radio (no acknowledgement exists).
    Broadcast,
    /// Not sent: the radio's packet budget for this instant is exhausted.
    OverBudget,
}
