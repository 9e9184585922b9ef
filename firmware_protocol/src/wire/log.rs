//! Log port 5: channel 0 TOC ([`toc`](super::toc)), 1 control, 2 data.
//!
//! Control (ch 1) `[cmd, block_id, …]`, answered `[cmd, block_id, errno]`
//! ([`LogControlAnswer`]; ENOMEM, EEXIST, ENOENT, E2BIG): 2 delete, 3 start (legacy,
//! period in 10 ms units as `u8`), 4 stop, 5 reset `[5]`, 6 create block v2 `[6, id,
//! {u8 type, u16 var_id}…]`, 7 append v2 (same body), 8 start v2 `[8, id, u16 period_ms]`.
//! In the per-variable type byte the low nibble is the fetch type and the high nibble the
//! storage type (the firmware ignores the storage nibble for TOC variables; cflib sends
//! `fetch | fetch << 4`, e.g. `0x77` for float). Var id `0xFFFF` means "raw memory address
//! follows": this codec refuses it (flockd only logs TOC variables).
//!
//! Data (ch 2) `[u8 block_id][u24 timestamp ms LE][values in block order…]` (values ≤ 26
//! bytes); decode with [`LogData::decode`] against the block's layout. Blocks keep running
//! after a link loss: send [`LogReset`](super::Uplink::LogReset) on (re)connect.
//!
//! ```
//! use firmware_protocol::wire::{Downlink, LogType, LogValue};
//!
//! let bytes = [0x5E, 0x01, 0x40, 0xE2, 0x01, 0x00, 0x00, 0x80, 0x3F, 0x93, 0x0F];
//! let Downlink::LogData(data) = Downlink::parse(&bytes).unwrap() else { unreachable!() };
//! assert_eq!((data.block_id, data.timestamp_ms), (1, 123_456));
//! let values = data.decode(&[LogType::Float, LogType::U16]).unwrap();
//! assert_eq!(values, [LogValue::Float(1.0), LogValue::U16(3987)]);
//! // A layout that does not fit the data is an error, not a guess.
//! assert!(data.decode(&[LogType::Float]).is_err());
//! ```

use alloc::vec::Vec;

use super::codec::{Reader, Writer};
use super::{EmitError, ParseError};

/// Block control commands and their answers.
pub const CONTROL_CHANNEL: u8 = 1;
/// Log data from running blocks.
pub const DATA_CHANNEL: u8 = 2;

/// Control command bytes.
pub mod command {
    /// Delete a block.
    pub const DELETE_BLOCK: u8 = 2;
    /// Start a block, period in 10 ms units.
    pub const START_BLOCK_LEGACY: u8 = 3;
    /// Stop a block.
    pub const STOP_BLOCK: u8 = 4;
    /// Delete every block.
    pub const RESET: u8 = 5;
    /// Create a block (v2, u16 TOC ids).
    pub const CREATE_BLOCK_V2: u8 = 6;
    /// Append variables to a block (v2).
    pub const APPEND_BLOCK_V2: u8 = 7;
    /// Start a block, period in ms (v2).
    pub const START_BLOCK_V2: u8 = 8;
}

/// Var id meaning "a raw memory address follows" (not supported here).
pub const MEMORY_VAR_ID: u16 = 0xFFFF;
/// Block layouts hold at most this many variables in one create packet (`2 + 3 · 9`).
pub const MAX_VARIABLES_PER_PACKET: usize = 9;

/// Log variable types.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LogType {
    /// Code 1: `uint8_t`.
    U8,
    /// Code 2: `uint16_t`.
    U16,
    /// Code 3: `uint32_t`.
    U32,
    /// Code 4: `int8_t`.
    I8,
    /// Code 5: `int16_t`.
    I16,
    /// Code 6: `int32_t`.
    I32,
    /// Code 7: `float`.
    Float,
    /// Code 8: IEEE half precision.
    Fp16,
    /// A code this crate does not know (not accepted in block packets).
    Unknown(u8),
}

impl LogType {
    /// The type of a type code (low nibble of a block's type byte, or a TOC type byte).
    pub fn from_code(code: u8) -> LogType {
        use LogType::*;
        match code {
            1 => U8,
            2 => U16,
            3 => U32,
            4 => I8,
            5 => I16,
            6 => I32,
            7 => Float,
            8 => Fp16,
            other => Unknown(other),
        }
    }
    /// The type code.
    pub fn code(self) -> u8 {
        use LogType::*;
        match self {
            U8 => 1,
            U16 => 2,
            U32 => 3,
            I8 => 4,
            I16 => 5,
            I32 => 6,
            Float => 7,
            Fp16 => 8,
            Unknown(c) => c,
        }
    }
    /// Bytes in a data packet; `None` for unknown types.
    pub fn size(self) -> Option<usize> {
        use LogType::*;
        match self {
            U8 | I8 => Some(1),
            U16 | I16 | Fp16 => Some(2),
            U32 | I32 | Float => Some(4),
            Unknown(_) => None,
        }
    }
    /// Name used in JSON: `uint8`, `uint16`, `uint32`, `int8`, `int16`, `int32`, `float`,
    /// `fp16`.
    pub fn name(self) -> &'static str {
        use LogType::*;
        match self {
            U8 => "uint8",
            U16 => "uint16",
            U32 => "uint32",
            I8 => "int8",
            I16 => "int16",
            I32 => "int32",
            Float => "float",
            Fp16 => "fp16",
            Unknown(_) => "unknown",
        }
    }
    /// The type of a [`name`](Self::name).
    pub fn from_name(name: &str) -> Option<LogType> {
        use LogType::*;
        Some(match name {
            "uint8" => U8,
            "uint16" => U16,
            "uint32" => U32,
            "int8" => I8,
            "int16" => I16,
            "int32" => I32,
            "float" => Float,
            "fp16" => Fp16,
            _ => return None,
        })
    }
}

/// One variable of a block layout: TOC id, the type the firmware fetches and the type it
/// stores (sends) it as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(
        from = "super::json::VariableFields",
        into = "super::json::VariableFields"
    )
)]
pub struct LogVariable {
    /// TOC id of the variable.
    pub toc_id: u16,
    /// Type the firmware reads the variable as.
    pub fetch: LogType,
    /// Type the firmware sends it as (equal to `fetch` for what cflib sends).
    pub storage: LogType,
}

impl LogVariable {
    /// A TOC variable logged as its own type (what cflib sends).
    pub fn toc(toc_id: u16, ty: LogType) -> LogVariable {
        LogVariable {
            toc_id,
            fetch: ty,
            storage: ty,
        }
    }
}

/// Create (cmd 6) or append (cmd 7) block v2.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct LogBlockVariables {
    /// Block id (chosen by the host).
    pub block_id: u8,
    /// Variables in block order, at most [`MAX_VARIABLES_PER_PACKET`] per packet.
    pub variables: Vec<LogVariable>,
}

impl LogBlockVariables {
    pub(crate) fn read(r: &mut Reader) -> Result<Self, ParseError> {
        r.seek(1);
        let block_id = r.next_u8()?;
        let mut variables = Vec::new();
        while r.remaining() > 0 {
            let at = r.offset() - 1;
            let ty = r.next_u8()?;
            let toc_id = r.next_u16()?;
            let fetch = LogType::from_code(ty & 0x0F);
            let storage = LogType::from_code(ty >> 4);
            if fetch.size().is_none() || storage.size().is_none() {
                return Err(r.invalid("variables.type", at));
            }
            if toc_id == MEMORY_VAR_ID {
                return Err(r.invalid("variables.toc_id", at + 1));
            }
            variables.push(LogVariable {
                toc_id,
                fetch,
                storage,
            });
        }
        Ok(LogBlockVariables {
            block_id,
            variables,
        })
    }
    pub(crate) fn write(&self, w: &mut Writer, command: u8) -> Result<(), EmitError> {
        if self.variables.len() > MAX_VARIABLES_PER_PACKET {
            return Err(EmitError::TooManyItems {
                kind: w.kind(),
                field: "variables",
                count: self.variables.len(),
                max: MAX_VARIABLES_PER_PACKET,
            });
        }
        w.push_u8(command);
        w.push_u8(self.block_id);
        for v in &self.variables {
            let (fetch, storage) = (v.fetch.code(), v.storage.code());
            if fetch > 0x0F || storage > 0x0F || v.fetch.size().is_none() {
                return Err(EmitError::InvalidValue {
                    kind: w.kind(),
                    field: "variables.type",
                });
            }
            if v.toc_id == MEMORY_VAR_ID {
                return Err(EmitError::InvalidValue {
                    kind: w.kind(),
                    field: "variables.toc_id",
                });
            }
            w.push_u8(fetch | (storage << 4));
            w.push_u16(v.toc_id);
        }
        Ok(())
    }
}

/// `[cmd, block_id]` (stop, delete).
pub(crate) fn read_block_id(r: &Reader) -> Result<u8, ParseError> {
    r.expect_len(2)?;
    r.u8_at(1)
}

pub(crate) fn write_block_id(w: &mut Writer, command: u8, block_id: u8) -> Result<(), EmitError> {
    w.u8_at(0, command);
    w.u8_at(1, block_id);
    Ok(())
}

/// Start v2 (cmd 8) `[8, id, u16 period_ms]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct LogStartBlock {
    /// Block to start.
    pub block_id: u8,
    /// Sampling period (ms).
    pub period_ms: u16,
}

/// Legacy start (cmd 3) `[3, id, u8 period in 10 ms units]` (what cflib sends).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct LogStartBlockLegacy {
    /// Block to start.
    pub block_id: u8,
    /// Sampling period in units of 10 ms.
    pub period_10ms: u8,
}

/// Answer on the control channel `[cmd, block_id, errno]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct LogControlAnswer {
    /// Command byte answered.
    pub command: u8,
    /// Block the command was for.
    pub block_id: u8,
    /// 0 ok; ENOMEM 12, EEXIST 17, ENOENT 2, E2BIG 7.
    pub errno: u8,
}

/// Log TOC info answer `[0x03, u16 count, u32 crc, u8 max_blocks, u8 max_ops]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct LogTocInfo {
    /// Number of log variables.
    pub count: u16,
    /// TOC checksum: equal CRCs mean the same TOC.
    pub crc: u32,
    /// Blocks the firmware can hold.
    pub max_blocks: u8,
    /// Variables the firmware can hold over all blocks.
    pub max_ops: u8,
}

/// A data packet: block id, 24-bit firmware timestamp (ms) and the raw values.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct LogData {
    /// Block the sample belongs to.
    pub block_id: u8,
    /// 0..=0xFF_FFFF ms; wraps after about 4.7 hours.
    pub timestamp_ms: u32,
    #[cfg_attr(
        feature = "serde",
        serde(rename = "data_hex", with = "super::json::hex")
    )]
    /// The values, packed in block order (see [`LogData::decode`]).
    pub data: Vec<u8>,
}

/// Largest 24-bit timestamp.
pub const MAX_TIMESTAMP_MS: u32 = 0x00FF_FFFF;

impl LogData {
    pub(crate) fn read(r: &mut Reader) -> Result<Self, ParseError> {
        let block_id = r.next_u8()?;
        let ts = r.next_bytes(3)?;
        let timestamp_ms = u32::from(ts[0]) | u32::from(ts[1]) << 8 | u32::from(ts[2]) << 16;
        Ok(LogData {
            block_id,
            timestamp_ms,
            data: r.rest().to_vec(),
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        if self.timestamp_ms > MAX_TIMESTAMP_MS {
            return Err(EmitError::OutOfRange {
                kind: w.kind(),
                field: "timestamp_ms",
            });
        }
        w.push_u8(self.block_id);
        w.push(&self.timestamp_ms.to_le_bytes()[..3]);
        w.push(&self.data);
        Ok(())
    }

    /// Decodes the values against the block layout (the storage types, in order). Errors
    /// name the radio-byte offset of the value that does not fit, or of the first byte
    /// left over.
    pub fn decode(&self, layout: &[LogType]) -> Result<Vec<LogValue>, ParseError> {
        const KIND: &str = "log_data";
        /// Radio offset of data byte 0: header, block id, 3 timestamp bytes.
        const DATA_BASE: usize = 5;
        let mut values = Vec::with_capacity(layout.len());
        let mut at = 0usize;
        for ty in layout {
            let Some(size) = ty.size() else {
                return Err(ParseError::InvalidField {
                    kind: KIND,
                    field: "layout",
                    offset: DATA_BASE + at,
                });
            };
            let Some(b) = self.data.get(at..at + size) else {
                return Err(ParseError::Truncated {
                    kind: KIND,
                    offset: DATA_BASE + self.data.len(),
                    needed: at + size - self.data.len(),
                });
            };
            values.push(
                LogValue::from_le_bytes(*ty, b).ok_or(ParseError::InvalidField {
                    kind: KIND,
                    field: "layout",
                    offset: DATA_BASE + at,
                })?,
            );
            at += size;
        }
        if at < self.data.len() {
            return Err(ParseError::TrailingBytes {
                kind: KIND,
                offset: DATA_BASE + at,
            });
        }
        Ok(values)
    }
}

/// One decoded log value.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize), serde(untagged))]
pub enum LogValue {
    /// `uint8_t`.
    U8(u8),
    /// `uint16_t`.
    U16(u16),
    /// `uint32_t`.
    U32(u32),
    /// `int8_t`.
    I8(i8),
    /// `int16_t`.
    I16(i16),
    /// `int32_t`.
    I32(i32),
    /// `float`.
    Float(f32),
    /// Half-precision value converted to `f32`.
    Fp16(f32),
}

impl LogValue {
    fn from_le_bytes(ty: LogType, b: &[u8]) -> Option<LogValue> {
        fn arr<const N: usize>(b: &[u8]) -> Option<[u8; N]> {
            b.try_into().ok()
        }
        Some(match ty {
            LogType::U8 => LogValue::U8(arr::<1>(b)?[0]),
            LogType::U16 => LogValue::U16(u16::from_le_bytes(arr(b)?)),
            LogType::U32 => LogValue::U32(u32::from_le_bytes(arr(b)?)),
            LogType::I8 => LogValue::I8(i8::from_le_bytes(arr(b)?)),
            LogType::I16 => LogValue::I16(i16::from_le_bytes(arr(b)?)),
            LogType::I32 => LogValue::I32(i32::from_le_bytes(arr(b)?)),
            LogType::Float => LogValue::Float(f32::from_le_bytes(arr(b)?)),
            LogType::Fp16 => LogValue::Fp16(f16_to_f32(u16::from_le_bytes(arr(b)?))),
            LogType::Unknown(_) => return None,
        })
    }

    /// The value as f64 (exact for every type).
    pub fn as_f64(self) -> f64 {
        match self {
            LogValue::U8(v) => v.into(),
            LogValue::U16(v) => v.into(),
            LogValue::U32(v) => v.into(),
            LogValue::I8(v) => v.into(),
            LogValue::I16(v) => v.into(),
            LogValue::I32(v) => v.into(),
            LogValue::Float(v) | LogValue::Fp16(v) => v.into(),
        }
    }

    /// The log type the value was decoded as.
    pub fn log_type(self) -> LogType {
        match self {
            LogValue::U8(_) => LogType::U8,
            LogValue::U16(_) => LogType::U16,
            LogValue::U32(_) => LogType::U32,
            LogValue::I8(_) => LogType::I8,
            LogValue::I16(_) => LogType::I16,
            LogValue::I32(_) => LogType::I32,
            LogValue::Float(_) => LogType::Float,
            LogValue::Fp16(_) => LogType::Fp16,
        }
    }
}

/// IEEE 754 binary16 → binary32 (exact; subnormals, infinities and NaN preserved).
pub fn f16_to_f32(h: u16) -> f32 {
    let sign = u32::from(h >> 15) << 31;
    let exp = u32::from((h >> 10) & 0x1F);
    let frac = u32::from(h & 0x3FF);
    let bits = match (exp, frac) {
        (0, 0) => sign,
        (0, _) => {
            // Subnormal: value = frac · 2^-24, exact in f32.
            let v = frac as f32 * (1.0 / 16_777_216.0);
            return if sign != 0 { -v } else { v };
        }
        (0x1F, 0) => sign | 0x7F80_0000,
        (0x1F, _) => sign | 0x7F80_0000 | (frac << 13),
        _ => sign | ((exp + 127 - 15) << 23) | (frac << 13),
    };
    f32::from_bits(bits)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_floats() {
        assert_eq!(f16_to_f32(0x3C00), 1.0);
        assert_eq!(f16_to_f32(0xC000), -2.0);
        assert_eq!(f16_to_f32(0x7BFF), 65504.0);
        assert_eq!(f16_to_f32(0x0001), 5.960_464_5e-8);
        assert!(f16_to_f32(0x7E00).is_nan());
        assert_eq!(f16_to_f32(0xFC00), f32::NEG_INFINITY);
    }
}
