//! Safelink: the per-unicast-link sequence bits that give exactly-once delivery over ESB.
//!
//! Rules (read from the nRF51 firmware, cflib and the crazyflie-link libraries):
//! - Enable: send the raw null-port packet [`ENABLE_PACKET`] (`FF 05 01`) until the ack
//!   payload is exactly `FF 05 01`; the Crazyflie's nRF then resets its own counters and
//!   both host counters start at 0. `FF 05 00` ([`DISABLE_PACKET`]) turns it off.
//! - Every uplink packet: `header = (header & 0xF3) | up << 3 | down << 2`.
//! - On an ack, `up` toggles. An ack payload whose first byte has bit 2 equal to `down` is
//!   new downlink data: `down` toggles and the payload is delivered (unless it is a null
//!   packet, `header & 0xF3 == 0xF3`). A non-empty payload with the other bit 2 is a
//!   duplicate of the last one and is dropped (crazyflie-link-cpp/-rs behaviour; cflib
//!   0.1.34 still delivers it). An empty payload changes nothing but `up`.
//! - No ack: nothing changes, so [`Safelink::stamp`] writes the *same bytes* again; the
//!   Crazyflie drops a packet whose up bit equals the last one it accepted.
//! - Never on broadcasts: they are not acked, so the counters would drift.
//!
//! The machine is pure: the transport calls [`Safelink::stamp`] before each unicast send
//! and [`Safelink::on_exchange`] with the result.
//!
//! ```
//! use firmware_protocol::link::safelink::{Downlink, Safelink, ENABLE_PACKET};
//!
//! let mut link = Safelink::new();
//! assert!(link.on_enable_answer(Some(&ENABLE_PACKET)));
//! let mut packet = [0x7C, 0x00]; // a stop setpoint
//! link.stamp(&mut packet);
//! assert_eq!(packet[0], 0x70); // both sequence bits 0
//! // The drone answers console data with its down bit 0: new data.
//! assert_eq!(link.on_exchange(Some(&[0x03, 0x41])), Downlink::Data(&[0x03, 0x41]));
//! // The same bits again: a repeat of what was delivered.
//! assert_eq!(link.on_exchange(Some(&[0x03, 0x41])), Downlink::Duplicate);
//! assert_eq!(link.on_exchange(None), Downlink::NoAck);
//! ```

/// `FF 05 01`: ask the nRF to enable safelink (it echoes this in the ack).
pub const ENABLE_PACKET: [u8; 3] = [0xFF, 0x05, 0x01];
/// `FF 05 00`: disable safelink.
pub const DISABLE_PACKET: [u8; 3] = [0xFF, 0x05, 0x00];
/// How many times cflib and crazyflie-link-rs try the handshake before giving up.
pub const ENABLE_ATTEMPTS: u32 = 10;

const UP_BIT: u8 = 0x08;
const DOWN_BIT: u8 = 0x04;

/// What the ack of one unicast exchange meant for the station.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Downlink<'a> {
    /// The packet was not acknowledged; resend the same bytes.
    NoAck,
    /// Acked with nothing to deliver (empty payload or a null packet).
    Empty,
    /// Acked with new CRTP data from the drone (header + payload).
    Data(&'a [u8]),
    /// Acked, but the payload repeats the last downlink packet (dropped).
    Duplicate,
}

/// Safelink state for one unicast link (one Crazyflie).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Safelink {
    active: bool,
    up: bool,
    down: bool,
}

impl Safelink {
    /// A link with safelink not (yet) enabled: headers pass through unchanged and every
    /// non-null ack payload is delivered.
    pub fn new() -> Self {
        Safelink::default()
    }

    /// A link whose handshake already succeeded (both counters 0).
    pub fn active() -> Self {
        Safelink {
            active: true,
            up: false,
            down: false,
        }
    }

    /// Whether the handshake succeeded.
    pub fn is_active(&self) -> bool {
        self.active
    }

    /// `(up, down)` counters as 0/1, for tests and diagnostics.
    pub fn counters(&self) -> (u8, u8) {
        (self.up as u8, self.down as u8)
    }

    /// Feed the ack of an [`ENABLE_PACKET`] send (`None` when it was not acked). Returns
    /// whether safelink is now active. Counters reset to 0 on success.
    pub fn on_enable_answer(&mut self, ack_payload: Option<&[u8]>) -> bool {
        if ack_payload == Some(&ENABLE_PACKET[..]) {
            *self = Safelink::active();
        }
        self.active
    }

    /// Rewrite the link bits 3–2 of `packet[0]` for the next send (no-op when inactive or
    /// on an empty slice). Stamping the same packet twice gives the same bytes until
    /// [`Safelink::on_exchange`] reports an ack.
    pub fn stamp(&self, packet: &mut [u8]) {
        if !self.active {
            return;
        }
        if let Some(header) = packet.first_mut() {
            *header = (*header & 0xF3)
                | if self.up { UP_BIT } else { 0 }
                | if self.down { DOWN_BIT } else { 0 };
        }
    }

    /// Feed the result of one unicast exchange: `None` when not acked, else the ack payload.
    pub fn on_exchange<'a>(&mut self, ack_payload: Option<&'a [u8]>) -> Downlink<'a> {
        let Some(payload) = ack_payload else {
            return Downlink::NoAck;
        };
        let Some(&header) = payload.first() else {
            if self.active {
                self.up = !self.up;
            }
            return Downlink::Empty;
        };
        if !self.active {
            return if is_null_header(header) {
                Downlink::Empty
            } else {
                Downlink::Data(payload)
            };
        }
        self.up = !self.up;
        let carries_expected_down = (header & DOWN_BIT != 0) == self.down;
        if !carries_expected_down {
            return Downlink::Duplicate;
        }
        self.down = !self.down;
        if is_null_header(header) {
            Downlink::Empty
        } else {
            Downlink::Data(payload)
        }
    }
}

/// A null packet (port 15, channel 3): ignored as CRTP data by both ends.
pub fn is_null_header(header: u8) -> bool {
    header & 0xF3 == 0xF3
}
