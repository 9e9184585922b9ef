//! Crazyradio USB framing: the ack status byte, legacy IN answers, and Crazyradio 2.0
//! inline-mode OUT frames and IN answers.
//!
//! Facts (from the Crazyradio PA and 2.0 firmwares and the `crazyradio` crate):
//! - Status byte: bit 0 ack received, bit 1 power detector (signal stronger than about
//!   −64 dBm), bit 2 invalid settings (inline mode only: 250K on a CR 2.0, or a channel
//!   above 100), bits 4–7 retransmissions used. A failed exchange answers the single byte
//!   `0x00`: no retry count is reported, cflib then assumes ARC retries.
//! - Legacy IN answer: `[status, ack payload 0..=32]`; no RSSI.
//! - Inline OUT: `[total length incl. 8-byte header, flags, channel, address ×5, payload]`
//!   with flags bits 0–1 datarate code and bit 4 ack-enable.
//! - Inline IN: `[total length, status, (rssi if mode 2), payload…]`; RSSI is a positive
//!   −dBm value (60 → −60 dBm), valid only when acked. Every inline OUT gets an IN, also
//!   no-ack sends.
//!
//! ```
//! use firmware_protocol::link::crazyradio::parse_legacy_answer;
//!
//! // Acked after 3 retransmissions, with the drone's null packet as ack payload.
//! let answer = parse_legacy_answer(&[0x31, 0xF3]).unwrap();
//! assert!(answer.status.acked);
//! assert_eq!((answer.status.retries, answer.payload), (3, &[0xF3][..]));
//! // A failed exchange is the single byte 0x00.
//! assert!(!parse_legacy_answer(&[0x00]).unwrap().status.acked);
//! ```

use super::uri::Datarate;
use core::fmt;

/// Largest radio payload (ESB limit).
pub const MAX_RADIO_PAYLOAD: usize = 32;
/// Bytes of the inline-mode OUT header.
pub const INLINE_OUT_HEADER_LEN: usize = 8;
/// Largest inline OUT frame.
pub const MAX_INLINE_OUT_LEN: usize = INLINE_OUT_HEADER_LEN + MAX_RADIO_PAYLOAD;

const STATUS_ACK: u8 = 0x01;
const STATUS_POWER_DETECTOR: u8 = 0x02;
const STATUS_INVALID_SETTINGS: u8 = 0x04;
const INLINE_FLAG_ACK_ENABLE: u8 = 0x10;

/// The decoded status byte of one radio exchange.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AckStatus {
    /// The radio link acked the packet.
    pub acked: bool,
    /// The dongle's power detector saw a carrier on the channel (cflib counts it as noise).
    pub power_detector: bool,
    /// Inline mode only: the dongle refused the settings (250K on CR 2.0, channel > 100).
    pub invalid_settings: bool,
    /// Retransmissions used (0..=15), as reported by the dongle.
    pub retries: u8,
}

impl AckStatus {
    /// Decode a status byte (reserved bit 3 is ignored).
    pub fn from_byte(byte: u8) -> AckStatus {
        AckStatus {
            acked: byte & STATUS_ACK != 0,
            power_detector: byte & STATUS_POWER_DETECTOR != 0,
            invalid_settings: byte & STATUS_INVALID_SETTINGS != 0,
            retries: byte >> 4,
        }
    }

    /// Encode (what a dongle would send); `retries` above 15 saturate at 15.
    pub fn to_byte(self) -> u8 {
        (self.retries.min(15) << 4)
            | if self.acked { STATUS_ACK } else { 0 }
            | if self.power_detector {
                STATUS_POWER_DETECTOR
            } else {
                0
            }
            | if self.invalid_settings {
                STATUS_INVALID_SETTINGS
            } else {
                0
            }
    }

    /// Retries to account for: the reported count when acked, else the whole `arc`
    /// budget (cflib's rule — the failure byte `0x00` carries no count).
    pub fn effective_retries(self, arc: u8) -> u8 {
        if self.acked {
            self.retries
        } else {
            arc
        }
    }
}

/// A parsed IN answer (legacy or inline).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RadioAnswer<'a> {
    /// What the dongle reported about the exchange.
    pub status: AckStatus,
    /// RSSI in dBm (negative), only in inline mode 2 and only when acked.
    pub rssi_dbm: Option<i16>,
    /// Ack payload (empty when none or not acked).
    pub payload: &'a [u8],
}

/// Why an IN answer or an OUT request could not be framed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum FrameError {
    /// The answer is shorter than its header (`needed` bytes, `got`).
    Truncated {
        /// Bytes the header needs.
        needed: usize,
        /// Bytes received.
        got: usize,
    },
    /// Byte 0 (the length field) disagrees with the transfer size.
    LengthMismatch {
        /// Length in byte 0.
        declared: usize,
        /// Length of the transfer.
        actual: usize,
    },
    /// The ack payload exceeds 32 bytes (`len`).
    PayloadTooLong {
        /// Payload length received.
        len: usize,
    },
    /// Channel above 125.
    BadChannel {
        /// The channel asked for.
        channel: u8,
    },
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FrameError::Truncated { needed, got } => write!(
                f,
                "radio answer truncated: {got} bytes, header needs {needed} (offset 0)"
            ),
            FrameError::LengthMismatch { declared, actual } => write!(
                f,
                "radio answer length byte at offset 0 says {declared}, transfer had {actual}"
            ),
            FrameError::PayloadTooLong { len } => {
                write!(f, "radio payload of {len} bytes exceeds 32")
            }
            FrameError::BadChannel { channel } => {
                write!(f, "radio channel {channel} exceeds 125")
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for FrameError {}

/// Parse a legacy-mode IN answer `[status, payload…]`.
pub fn parse_legacy_answer(answer: &[u8]) -> Result<RadioAnswer<'_>, FrameError> {
    let Some((&status, payload)) = answer.split_first() else {
        return Err(FrameError::Truncated { needed: 1, got: 0 });
    };
    if payload.len() > MAX_RADIO_PAYLOAD {
        return Err(FrameError::PayloadTooLong { len: payload.len() });
    }
    let status = AckStatus::from_byte(status);
    Ok(RadioAnswer {
        status,
        rssi_dbm: None,
        payload: if status.acked { payload } else { &[] },
    })
}

/// Which inline mode the dongle is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InlineMode {
    /// `SET_INLINE_MODE` 1: `[len, status, payload…]`.
    Plain = 1,
    /// `SET_INLINE_MODE` 2: `[len, status, rssi, payload…]`.
    WithRssi = 2,
}

impl InlineMode {
    /// The `wValue` of `SET_INLINE_MODE`.
    pub fn code(self) -> u16 {
        self as u16
    }
    fn in_header_len(self) -> usize {
        match self {
            InlineMode::Plain => 2,
            InlineMode::WithRssi => 3,
        }
    }
}

/// Radio settings carried by every inline OUT frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InlineSettings {
    /// Radio data rate.
    pub datarate: Datarate,
    /// Radio channel 0..=125 (2400 + channel MHz).
    pub channel: u8,
    /// Radio address, in dongle byte order.
    pub address: [u8; 5],
    /// Whether the drone is to ack the packet (false for broadcasts).
    pub ack_enable: bool,
}

/// Build an inline OUT frame into `out`; returns its length. `out` must hold
/// `8 + payload.len()` bytes (`MAX_INLINE_OUT_LEN` always suffices).
pub fn build_inline_out(
    settings: &InlineSettings,
    payload: &[u8],
    out: &mut [u8],
) -> Result<usize, FrameError> {
    if payload.len() > MAX_RADIO_PAYLOAD {
        return Err(FrameError::PayloadTooLong { len: payload.len() });
    }
    if settings.channel > super::uri::MAX_CHANNEL {
        return Err(FrameError::BadChannel {
            channel: settings.channel,
        });
    }
    let len = INLINE_OUT_HEADER_LEN + payload.len();
    let Some(frame) = out.get_mut(..len) else {
        return Err(FrameError::Truncated {
            needed: len,
            got: out.len(),
        });
    };
    frame[0] = len as u8;
    frame[1] = settings.datarate.code()
        | if settings.ack_enable {
            INLINE_FLAG_ACK_ENABLE
        } else {
            0
        };
    frame[2] = settings.channel;
    frame[3..8].copy_from_slice(&settings.address);
    frame[8..].copy_from_slice(payload);
    Ok(len)
}

/// Parse an inline OUT frame (what a dongle sees); used by fakes and tests.
pub fn parse_inline_out(frame: &[u8]) -> Result<(InlineSettings, &[u8]), FrameError> {
    if frame.len() < INLINE_OUT_HEADER_LEN {
        return Err(FrameError::Truncated {
            needed: INLINE_OUT_HEADER_LEN,
            got: frame.len(),
        });
    }
    if frame[0] as usize != frame.len() {
        return Err(FrameError::LengthMismatch {
            declared: frame[0] as usize,
            actual: frame.len(),
        });
    }
    let payload = &frame[INLINE_OUT_HEADER_LEN..];
    if payload.len() > MAX_RADIO_PAYLOAD {
        return Err(FrameError::PayloadTooLong { len: payload.len() });
    }
    let mut address = [0u8; 5];
    address.copy_from_slice(&frame[3..8]);
    let settings = InlineSettings {
        // Unknown datarate code 3: the dongle flags it invalid; report it as 2M here.
        datarate: Datarate::from_code(frame[1] & 0x03).unwrap_or(Datarate::Dr2M),
        channel: frame[2],
        address,
        ack_enable: frame[1] & INLINE_FLAG_ACK_ENABLE != 0,
    };
    Ok((settings, payload))
}

/// Parse an inline IN answer.
pub fn parse_inline_answer(mode: InlineMode, answer: &[u8]) -> Result<RadioAnswer<'_>, FrameError> {
    let header = mode.in_header_len();
    if answer.len() < header {
        return Err(FrameError::Truncated {
            needed: header,
            got: answer.len(),
        });
    }
    if answer[0] as usize != answer.len() {
        return Err(FrameError::LengthMismatch {
            declared: answer[0] as usize,
            actual: answer.len(),
        });
    }
    let payload = &answer[header..];
    if payload.len() > MAX_RADIO_PAYLOAD {
        return Err(FrameError::PayloadTooLong { len: payload.len() });
    }
    let status = AckStatus::from_byte(answer[1]);
    let rssi_dbm = match mode {
        InlineMode::WithRssi if status.acked => Some(-(answer[2] as i16)),
        _ => None,
    };
    Ok(RadioAnswer {
        status,
        rssi_dbm,
        payload: if status.acked { payload } else { &[] },
    })
}

/// Build an inline IN answer into `out` (what a dongle sends); returns its length.
/// `rssi_dbm` is only written in [`InlineMode::WithRssi`] (clamped to −255..=0 dBm).
pub fn build_inline_answer(
    mode: InlineMode,
    status: AckStatus,
    rssi_dbm: i16,
    payload: &[u8],
    out: &mut [u8],
) -> Result<usize, FrameError> {
    if payload.len() > MAX_RADIO_PAYLOAD {
        return Err(FrameError::PayloadTooLong { len: payload.len() });
    }
    let header = mode.in_header_len();
    let len = header + payload.len();
    let Some(frame) = out.get_mut(..len) else {
        return Err(FrameError::Truncated {
            needed: len,
            got: out.len(),
        });
    };
    frame[0] = len as u8;
    frame[1] = status.to_byte();
    if mode == InlineMode::WithRssi {
        frame[2] = (-(rssi_dbm.clamp(-255, 0))) as u8;
    }
    frame[header..].copy_from_slice(payload);
    Ok(len)
}
