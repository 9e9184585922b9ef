//! Errors of the wire codec: small structured enums saying what was wrong and where.
//!
//! Offsets in [`ParseError`] count from the start of the **radio bytes** (offset 0 is the
//! CRTP header byte, offset 1 the first payload byte), so they can be matched against a
//! hex dump of the packet as it went over the air.

use core::fmt;

/// Why a byte string is not a valid CRTP packet of the expected direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ParseError {
    /// No bytes at all: not even a header.
    Empty,
    /// More than [`MAX_PAYLOAD`](super::MAX_PAYLOAD) payload bytes; `len` is the payload
    /// length. The first offending byte is at radio offset 31.
    PayloadTooLong {
        /// Payload length.
        len: usize,
    },
    /// The packet ended at `offset` but `kind` needs `needed` bytes there.
    Truncated {
        /// Packet kind (or port part) being read.
        kind: &'static str,
        /// Radio-byte offset where the packet ended.
        offset: usize,
        /// Bytes missing.
        needed: usize,
    },
    /// `kind` is complete at `offset`; the bytes from there on are not part of it.
    TrailingBytes {
        /// Packet kind that was read.
        kind: &'static str,
        /// Radio-byte offset of the first extra byte.
        offset: usize,
    },
    /// Port/channel pair (from the header byte at offset 0) that this codec does not know
    /// in this direction.
    UnknownChannel {
        /// Port from the header.
        port: u8,
        /// Channel from the header.
        channel: u8,
    },
    /// The command/type byte at `offset` is not one this codec knows for this port/channel.
    UnknownCommand {
        /// Port from the header.
        port: u8,
        /// Channel from the header.
        channel: u8,
        /// Radio-byte offset of the command byte.
        offset: usize,
        /// The command byte.
        value: u8,
    },
    /// The field `field` of `kind` starting at `offset` holds a value that cannot be
    /// represented (missing string terminator, non-UTF-8 name, unknown type code, ...).
    InvalidField {
        /// Packet kind being read.
        kind: &'static str,
        /// Field name.
        field: &'static str,
        /// Radio-byte offset where the field starts.
        offset: usize,
    },
    /// A null-port packet (`header & 0xF3 == 0xF3`) with payload: a link-layer control
    /// packet (safelink, radio commands) handled by `link`, never CRTP data.
    LinkControl {
        /// Radio-byte offset of the first payload byte.
        offset: usize,
    },
}

impl ParseError {
    /// Radio-byte offset at which the problem was detected.
    pub fn offset(&self) -> usize {
        match *self {
            ParseError::Empty => 0,
            ParseError::PayloadTooLong { .. } => 1 + super::MAX_PAYLOAD,
            ParseError::Truncated { offset, .. }
            | ParseError::TrailingBytes { offset, .. }
            | ParseError::UnknownCommand { offset, .. }
            | ParseError::InvalidField { offset, .. }
            | ParseError::LinkControl { offset } => offset,
            ParseError::UnknownChannel { .. } => 0,
        }
    }
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ParseError::Empty => write!(f, "empty packet: no CRTP header byte at offset 0"),
            ParseError::PayloadTooLong { len } => write!(
                f,
                "payload of {len} bytes exceeds the CRTP limit of {} (offset {})",
                super::MAX_PAYLOAD,
                1 + super::MAX_PAYLOAD
            ),
            ParseError::Truncated {
                kind,
                offset,
                needed,
            } => write!(
                f,
                "{kind}: packet ends at offset {offset}, {needed} more byte(s) needed"
            ),
            ParseError::TrailingBytes { kind, offset } => {
                write!(f, "{kind}: unexpected trailing bytes from offset {offset}")
            }
            ParseError::UnknownChannel { port, channel } => write!(
                f,
                "unknown port {port} channel {channel} (header byte at offset 0)"
            ),
            ParseError::UnknownCommand {
                port,
                channel,
                offset,
                value,
            } => write!(
                f,
                "unknown command/type 0x{value:02x} at offset {offset} on port {port} channel {channel}"
            ),
            ParseError::InvalidField {
                kind,
                field,
                offset,
            } => write!(f, "{kind}: invalid {field} at offset {offset}"),
            ParseError::LinkControl { offset } => write!(
                f,
                "null-port packet with payload at offset {offset}: link-layer control, not CRTP data"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ParseError {}

/// Why a typed packet could not be written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum EmitError {
    /// The output buffer holds `available` bytes; the packet needs `needed`.
    BufferTooSmall {
        /// Bytes the packet needs.
        needed: usize,
        /// Bytes the buffer has.
        available: usize,
    },
    /// The payload would exceed [`MAX_PAYLOAD`](super::MAX_PAYLOAD) bytes (`len` is what it
    /// would need).
    PayloadTooLong {
        /// Packet kind.
        kind: &'static str,
        /// Payload bytes needed.
        len: usize,
    },
    /// `field` holds NaN or an infinity.
    NonFinite {
        /// Packet kind.
        kind: &'static str,
        /// Field name.
        field: &'static str,
    },
    /// `field` does not fit the wire type and the encoding mode refuses to saturate.
    OutOfRange {
        /// Packet kind.
        kind: &'static str,
        /// Field name.
        field: &'static str,
    },
    /// `field` is a list with `count` entries; at most `max` fit one packet.
    TooManyItems {
        /// Packet kind.
        kind: &'static str,
        /// Field name.
        field: &'static str,
        /// Entries given.
        count: usize,
        /// Entries that fit.
        max: usize,
    },
    /// `field` holds a value the wire cannot carry (zero quaternion, a NUL byte inside a
    /// name, a value whose type does not match its declared type, ...).
    InvalidValue {
        /// Packet kind.
        kind: &'static str,
        /// Field name.
        field: &'static str,
    },
}

impl fmt::Display for EmitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            EmitError::BufferTooSmall { needed, available } => write!(
                f,
                "output buffer too small: {needed} bytes needed, {available} available"
            ),
            EmitError::PayloadTooLong { kind, len } => write!(
                f,
                "{kind}: payload of {len} bytes exceeds the CRTP limit of {}",
                super::MAX_PAYLOAD
            ),
            EmitError::NonFinite { kind, field } => {
                write!(f, "{kind}: field `{field}` is not a finite number")
            }
            EmitError::OutOfRange { kind, field } => {
                write!(
                    f,
                    "{kind}: field `{field}` is out of range for its wire type"
                )
            }
            EmitError::TooManyItems {
                kind,
                field,
                count,
                max,
            } => write!(
                f,
                "{kind}: field `{field}` has {count} entries, at most {max} fit one packet"
            ),
            EmitError::InvalidValue { kind, field } => {
                write!(
                    f,
                    "{kind}: field `{field}` holds a value the wire cannot carry"
                )
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for EmitError {}
