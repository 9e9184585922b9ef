//! Syslink framing (CRTP over UART) with an incremental, resynchronising decoder.
//!
//! Frame layout (Crazyflie firmware `syslink.h`/`syslink.c`, Bitcraze syslink docs):
//!
//! ```text
//! offset 0   1   2     3    4 .. 4+len   4+len  5+len
//!        BC  CF  type  len  data         ck_a   ck_b
//! ```
//!
//! The checksum is the 8-bit Fletcher pair over `type`, `len` and `data`: for every byte
//! `ck_a += byte; ck_b += ck_a` (both wrapping, starting at 0). CRTP packets travel as type
//! [`SyslinkType::RadioRaw`] (`0x00`) with the CRTP header + payload as data. The firmware
//! declares `SYSLINK_MTU` 64 in current builds (32 in older ones); a length above
//! [`MAX_DATA_LEN`] is treated as corruption.
//!
//! The decoder never panics and never allocates: feed it chunks of any size, it reports
//! every complete frame and every corrupted candidate. After a bad checksum or an
//! impossible length it restarts the search one byte after the failed start sequence, so a
//! valid frame that was hidden inside a corrupted one is still found.
//!
//! ```
//! use firmware_protocol::link::syslink::{encode_crtp, SyslinkDecoder, SyslinkType, MAX_FRAME_LEN};
//!
//! let mut frame = [0u8; MAX_FRAME_LEN];
//! let n = encode_crtp(&[0x9D, 0x03], &mut frame).unwrap(); // emergency stop
//! assert_eq!(frame[..4], [0xBC, 0xCF, 0x00, 0x02]);
//! let mut decoder = SyslinkDecoder::new();
//! let mut frames = Vec::new();
//! // Bytes arrive in any chunking.
//! decoder.feed(&frame[..3], |f| frames.push(f));
//! decoder.feed(&frame[3..n], |f| frames.push(f));
//! let frame = frames.pop().unwrap().unwrap();
//! assert_eq!((frame.kind, frame.data()), (SyslinkType::RadioRaw, &[0x9D, 0x03][..]));
//! ```

use core::fmt;

/// The two start bytes.
pub const START: [u8; 2] = [0xBC, 0xCF];
/// Largest data field accepted (firmware `SYSLINK_MTU`).
pub const MAX_DATA_LEN: usize = 64;
/// Start + type + length + checksum.
pub const OVERHEAD: usize = 6;
/// Largest encoded frame.
pub const MAX_FRAME_LEN: usize = MAX_DATA_LEN + OVERHEAD;

/// Syslink packet types (firmware `syslink.h`); unknown ones are kept raw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SyslinkType {
    /// A CRTP packet (header + payload) to or from the radio.
    RadioRaw,
    /// STM32 → nRF: set the radio channel.
    RadioChannel,
    /// STM32 → nRF: set the radio data rate.
    RadioDatarate,
    /// STM32 → nRF: continuous-wave test mode on or off.
    RadioContwave,
    /// nRF → STM32: RSSI of the last radio packet (u8, −dBm).
    RadioRssi,
    /// STM32 → nRF: set the radio address.
    RadioAddress,
    /// A CRTP packet received on the broadcast address.
    RadioRawBroadcast,
    /// nRF → STM32: power source (USB or battery).
    PmSource,
    /// STM32 → nRF: switch the power off.
    PmOnOffSwitchOff,
    /// nRF → STM32: battery voltage.
    PmBatteryVoltage,
    /// nRF → STM32: battery and charge state.
    PmBatteryState,
    /// STM32 → nRF: periodic battery updates on or off.
    PmBatteryAutoupdate,
    /// One-wire memory (deck EEPROM): scan.
    OwScan,
    /// One-wire memory: get the info of one memory.
    OwGetInfo,
    /// One-wire memory: read.
    OwRead,
    /// One-wire memory: write.
    OwWrite,
    /// A type byte this crate does not name.
    Unknown(u8),
}

impl SyslinkType {
    /// The type of a type byte.
    pub fn from_byte(byte: u8) -> SyslinkType {
        use SyslinkType::*;
        match byte {
            0x00 => RadioRaw,
            0x01 => RadioChannel,
            0x02 => RadioDatarate,
            0x03 => RadioContwave,
            0x04 => RadioRssi,
            0x05 => RadioAddress,
            0x06 => RadioRawBroadcast,
            0x10 => PmSource,
            0x11 => PmOnOffSwitchOff,
            0x12 => PmBatteryVoltage,
            0x13 => PmBatteryState,
            0x14 => PmBatteryAutoupdate,
            0x20 => OwScan,
            0x21 => OwGetInfo,
            0x22 => OwRead,
            0x23 => OwWrite,
            other => Unknown(other),
        }
    }

    /// The type byte.
    pub fn to_byte(self) -> u8 {
        use SyslinkType::*;
        match self {
            RadioRaw => 0x00,
            RadioChannel => 0x01,
            RadioDatarate => 0x02,
            RadioContwave => 0x03,
            RadioRssi => 0x04,
            RadioAddress => 0x05,
            RadioRawBroadcast => 0x06,
            PmSource => 0x10,
            PmOnOffSwitchOff => 0x11,
            PmBatteryVoltage => 0x12,
            PmBatteryState => 0x13,
            PmBatteryAutoupdate => 0x14,
            OwScan => 0x20,
            OwGetInfo => 0x21,
            OwRead => 0x22,
            OwWrite => 0x23,
            Unknown(b) => b,
        }
    }
}

/// One decoded frame (fixed capacity, no allocation).
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct SyslinkFrame {
    /// Packet type.
    pub kind: SyslinkType,
    len: u8,
    data: [u8; MAX_DATA_LEN],
}

impl SyslinkFrame {
    /// A frame of `kind` carrying `data` (at most [`MAX_DATA_LEN`] bytes).
    pub fn new(kind: SyslinkType, data: &[u8]) -> Result<SyslinkFrame, SyslinkError> {
        if data.len() > MAX_DATA_LEN {
            return Err(SyslinkError::DataTooLong { len: data.len() });
        }
        let mut frame = SyslinkFrame {
            kind,
            len: data.len() as u8,
            data: [0; MAX_DATA_LEN],
        };
        frame.data[..data.len()].copy_from_slice(data);
        Ok(frame)
    }

    /// The frame's data bytes.
    pub fn data(&self) -> &[u8] {
        &self.data[..self.len as usize]
    }

    /// Encode into `out`; returns the frame length.
    pub fn encode(&self, out: &mut [u8]) -> Result<usize, SyslinkError> {
        encode(self.kind, self.data(), out)
    }
}

impl fmt::Debug for SyslinkFrame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SyslinkFrame")
            .field("kind", &self.kind)
            .field("data", &self.data())
            .finish()
    }
}

/// Encoding and decoding failures. Offsets count bytes since the decoder was created.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum SyslinkError {
    /// Data longer than [`MAX_DATA_LEN`] (encoder side).
    DataTooLong {
        /// Data length asked for.
        len: usize,
    },
    /// Output buffer too small (encoder side).
    BufferTooSmall {
        /// Bytes the frame needs.
        needed: usize,
        /// Bytes available.
        got: usize,
    },
    /// A candidate frame starting at `offset` declared a data length above the MTU.
    LengthTooLarge {
        /// Stream offset of the frame's first start byte.
        offset: u64,
        /// The declared data length.
        len: u8,
    },
    /// A candidate frame starting at `offset` failed its checksum.
    ChecksumMismatch {
        /// Stream offset of the frame's first start byte.
        offset: u64,
        /// Checksum computed over the frame.
        expected: [u8; 2],
        /// Checksum the frame carried.
        got: [u8; 2],
    },
}

impl fmt::Display for SyslinkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SyslinkError::DataTooLong { len } => {
                write!(f, "syslink data of {len} bytes exceeds {MAX_DATA_LEN}")
            }
            SyslinkError::BufferTooSmall { needed, got } => {
                write!(f, "syslink output buffer of {got} bytes, need {needed}")
            }
            SyslinkError::LengthTooLarge { offset, len } => write!(
                f,
                "syslink frame at stream offset {offset}: length byte {len} exceeds {MAX_DATA_LEN}"
            ),
            SyslinkError::ChecksumMismatch {
                offset,
                expected,
                got,
            } => write!(
                f,
                "syslink frame at stream offset {offset}: checksum {:02x}{:02x}, expected {:02x}{:02x}",
                got[0], got[1], expected[0], expected[1]
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for SyslinkError {}

/// Fletcher-8 pair over `type`, `len`, `data`.
pub fn checksum(kind: u8, data: &[u8]) -> [u8; 2] {
    let mut a: u8 = 0;
    let mut b: u8 = 0;
    for &byte in [kind, data.len() as u8].iter().chain(data) {
        a = a.wrapping_add(byte);
        b = b.wrapping_add(a);
    }
    [a, b]
}

/// Encode one frame into `out`; returns its length (`data.len() + 6`).
pub fn encode(kind: SyslinkType, data: &[u8], out: &mut [u8]) -> Result<usize, SyslinkError> {
    if data.len() > MAX_DATA_LEN {
        return Err(SyslinkError::DataTooLong { len: data.len() });
    }
    let len = data.len() + OVERHEAD;
    let Some(frame) = out.get_mut(..len) else {
        return Err(SyslinkError::BufferTooSmall {
            needed: len,
            got: out.len(),
        });
    };
    let kind = kind.to_byte();
    frame[0] = START[0];
    frame[1] = START[1];
    frame[2] = kind;
    frame[3] = data.len() as u8;
    frame[4..4 + data.len()].copy_from_slice(data);
    let ck = checksum(kind, data);
    frame[4 + data.len()] = ck[0];
    frame[5 + data.len()] = ck[1];
    Ok(len)
}

/// Encode a CRTP packet (header + payload) as a `RadioRaw` frame.
pub fn encode_crtp(packet: &[u8], out: &mut [u8]) -> Result<usize, SyslinkError> {
    encode(SyslinkType::RadioRaw, packet, out)
}

/// Incremental syslink decoder. See the module docs.
#[derive(Clone)]
pub struct SyslinkDecoder {
    /// Bytes of the current candidate frame, starting at a `BC` byte.
    buf: [u8; MAX_FRAME_LEN],
    len: usize,
    /// Stream offset of `buf[0]`.
    buf_offset: u64,
    /// Total bytes fed so far.
    consumed: u64,
    stats: DecoderStats,
}

/// Decoder counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecoderStats {
    /// Frames decoded.
    pub frames: u64,
    /// Candidate frames dropped for a bad checksum.
    pub checksum_errors: u64,
    /// Candidate frames dropped for a length above the MTU.
    pub length_errors: u64,
    /// Bytes skipped while searching for a start sequence.
    pub skipped_bytes: u64,
}

impl Default for SyslinkDecoder {
    fn default() -> Self {
        SyslinkDecoder::new()
    }
}

impl fmt::Debug for SyslinkDecoder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SyslinkDecoder")
            .field("pending", &&self.buf[..self.len])
            .field("consumed", &self.consumed)
            .field("stats", &self.stats)
            .finish()
    }
}

impl SyslinkDecoder {
    /// A decoder at stream offset 0 with empty counters.
    pub fn new() -> SyslinkDecoder {
        SyslinkDecoder {
            buf: [0; MAX_FRAME_LEN],
            len: 0,
            buf_offset: 0,
            consumed: 0,
            stats: DecoderStats::default(),
        }
    }

    /// A copy of the counters.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Bytes held while waiting for the rest of a frame.
    pub fn pending_len(&self) -> usize {
        self.len
    }

    /// Feed a chunk; `sink` gets every complete frame or corrupted candidate in stream order.
    pub fn feed<F: FnMut(Result<SyslinkFrame, SyslinkError>)>(
        &mut self,
        bytes: &[u8],
        mut sink: F,
    ) {
        for &byte in bytes {
            if self.len == 0 {
                self.buf_offset = self.consumed;
            }
            self.consumed += 1;
            // `len < MAX_FRAME_LEN` always holds here: a full buffer is a complete
            // candidate and `settle` resolves it before the next byte.
            if let Some(slot) = self.buf.get_mut(self.len) {
                *slot = byte;
                self.len += 1;
            }
            self.settle(&mut sink);
        }
    }

    /// Convenience: feed a chunk and collect the results.
    #[cfg(feature = "std")]
    pub fn feed_collect(&mut self, bytes: &[u8]) -> Vec<Result<SyslinkFrame, SyslinkError>> {
        let mut out = Vec::new();
        self.feed(bytes, |r| out.push(r));
        out
    }

    /// Resolve the buffer as far as possible: drop non-start bytes, emit complete frames,
    /// report corrupted candidates and rescan after their first byte.
    fn settle<F: FnMut(Result<SyslinkFrame, SyslinkError>)>(&mut self, sink: &mut F) {
        loop {
            if self.len == 0 {
                return;
            }
            if self.buf[0] != START[0] || (self.len >= 2 && self.buf[1] != START[1]) {
                self.stats.skipped_bytes += 1;
                self.drop_front(1);
                continue;
            }
            if self.len < 4 {
                return;
            }
            let data_len = self.buf[3];
            if data_len as usize > MAX_DATA_LEN {
                self.stats.length_errors += 1;
                sink(Err(SyslinkError::LengthTooLarge {
                    offset: self.buf_offset,
                    len: data_len,
                }));
                self.drop_front(1);
                continue;
            }
            let total = data_len as usize + OVERHEAD;
            if self.len < total {
                return;
            }
            let kind = self.buf[2];
            let data = &self.buf[4..4 + data_len as usize];
            let expected = checksum(kind, data);
            let got = [self.buf[total - 2], self.buf[total - 1]];
            if expected != got {
                self.stats.checksum_errors += 1;
                sink(Err(SyslinkError::ChecksumMismatch {
                    offset: self.buf_offset,
                    expected,
                    got,
                }));
                self.drop_front(1);
                continue;
            }
            let mut frame = SyslinkFrame {
                kind: SyslinkType::from_byte(kind),
                len: data_len,
                data: [0; MAX_DATA_LEN],
            };
            frame.data[..data.len()].copy_from_slice(data);
            self.stats.frames += 1;
            sink(Ok(frame));
            self.drop_front(total);
        }
    }

    fn drop_front(&mut self, n: usize) {
        let n = n.min(self.len);
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
        self.buf_offset += n as u64;
    }
}
