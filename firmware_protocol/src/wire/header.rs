//! The CRTP header byte: port, link bits, channel.
//!
//! ```text
//! bit  7 6 5 4 | 3 2  | 1 0
//!      port    | link | channel
//! ```
//!
//! The link bits are not part of the CRTP address: the STM32 firmware ignores them and on
//! the radio link they carry the safelink sequence bits (bit 3 uplink, bit 2 downlink),
//! rewritten by the link layer. Headers are built as cflib builds them,
//! `(port << 4) | 0x0C | channel`, which is also what goes out unchanged on broadcasts.
//! `header & 0xF3 == 0xF3` (port 15, channel 3) is the **null packet**; a bare `0xFF` is the
//! canonical uplink poll and the Crazyflie's empty ack payload is `0xF3 | down << 2`.

/// CRTP ports of the current firmware (protocol version 12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Port {
    /// Port 0: console text from the drone.
    Console,
    /// Port 2: parameters (TOC, read, write, set by name).
    Param,
    /// Legacy roll/pitch/yaw-rate/thrust setpoints.
    LegacySetpoint,
    /// Port 4: memory access (decks, trajectories, LED rings).
    Memory,
    /// Port 5: logging (TOC, blocks, data).
    Log,
    /// Port 6: external position and pose, packed broadcasts.
    Localization,
    /// Port 7: streamed setpoints.
    GenericSetpoint,
    /// Port 8: high-level commander (takeoff, land, go-to, trajectories).
    HighLevelCommander,
    /// Protocol >= 12.
    Supervisor,
    /// Port 13: platform commands and version queries.
    Platform,
    /// Client-side debug only.
    Debug,
    /// Port 15: link service (echo, source, null packets).
    Link,
    /// A port number (0..=15) with no assigned meaning.
    Unknown(u8),
}

impl Port {
    /// Port from the 4-bit number (bits above 3 are ignored).
    pub fn from_number(n: u8) -> Port {
        match n & 0x0F {
            0 => Port::Console,
            2 => Port::Param,
            3 => Port::LegacySetpoint,
            4 => Port::Memory,
            5 => Port::Log,
            6 => Port::Localization,
            7 => Port::GenericSetpoint,
            8 => Port::HighLevelCommander,
            9 => Port::Supervisor,
            13 => Port::Platform,
            14 => Port::Debug,
            15 => Port::Link,
            other => Port::Unknown(other),
        }
    }

    /// The 4-bit port number.
    pub fn number(self) -> u8 {
        match self {
            Port::Console => 0,
            Port::Param => 2,
            Port::LegacySetpoint => 3,
            Port::Memory => 4,
            Port::Log => 5,
            Port::Localization => 6,
            Port::GenericSetpoint => 7,
            Port::HighLevelCommander => 8,
            Port::Supervisor => 9,
            Port::Platform => 13,
            Port::Debug => 14,
            Port::Link => 15,
            Port::Unknown(n) => n & 0x0F,
        }
    }
}

/// The mask of the two link (safelink) bits in the header byte.
pub const LINK_BITS_MASK: u8 = 0x0C;
/// The null packet's header as sent by the host to poll (`0xFF`).
pub const NULL_HEADER: u8 = 0xFF;

/// A decoded header byte. Every byte is a valid header, so conversion is infallible.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Header {
    /// Port (bits 7–4).
    pub port: Port,
    /// 0..=3.
    pub channel: u8,
    /// Bits 3–2 as a number 0..=3 (bit 3 → 2, bit 2 → 1).
    pub link_bits: u8,
}

impl Header {
    /// Header as cflib builds it: both link bits set.
    pub fn new(port: Port, channel: u8) -> Header {
        Header {
            port,
            channel: channel & 0x03,
            link_bits: 0x03,
        }
    }

    /// Decodes a header byte.
    pub fn from_byte(b: u8) -> Header {
        Header {
            port: Port::from_number(b >> 4),
            channel: b & 0x03,
            link_bits: (b >> 2) & 0x03,
        }
    }

    /// Encodes the header byte.
    pub fn to_byte(self) -> u8 {
        (self.port.number() << 4) | ((self.link_bits & 0x03) << 2) | (self.channel & 0x03)
    }

    /// Port 15, channel 3: the null packet, ignored as CRTP data by both ends.
    pub fn is_null(self) -> bool {
        self.port == Port::Link && self.channel == 3
    }
}

/// The cflib header byte for a port number and channel: `(port << 4) | 0x0C | channel`.
pub const fn header_byte(port: u8, channel: u8) -> u8 {
    ((port & 0x0F) << 4) | LINK_BITS_MASK | (channel & 0x03)
}

/// True for the null packet header (`byte & 0xF3 == 0xF3`), whatever its link bits.
pub const fn is_null_header(byte: u8) -> bool {
    byte & 0xF3 == 0xF3
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_byte_round_trips() {
        for b in 0..=255u8 {
            assert_eq!(Header::from_byte(b).to_byte(), b);
        }
    }

    #[test]
    fn cflib_headers() {
        assert_eq!(header_byte(7, 0), 0x7C);
        assert_eq!(header_byte(9, 1), 0x9D);
        assert_eq!(header_byte(13, 1), 0xDD);
        assert_eq!(Header::new(Port::Param, 3).to_byte(), 0x2F);
        assert!(is_null_header(0xFF) && is_null_header(0xF3) && is_null_header(0xF7));
        assert!(!is_null_header(0xFE));
    }
}
