//! Parameter port 2: channel 0 TOC ([`toc`](super::toc)), 1 read, 2 write, 3 misc.
//!
//! * Read (ch 1) `[u16 id]` → `[u16 id, u8 status (0 or ENOENT), value…]`.
//! * Write (ch 2) `[u16 id, value…]` → the firmware echoes the packet on success and
//!   answers `[u16 id, 0x02]` for an unknown id; **read-only params get no answer at all**.
//!   (An echo of a one-byte value 2 looks exactly like the error; match on the value sent.)
//! * Set by name (ch 3 cmd 0) `[0x00, group\0, name\0, u8 type, value LE]` → `[0x00,
//!   group\0, name\0, u8 error]` (0 ok, ENOENT 2, EINVAL 22 wrong type, EACCES 13
//!   read-only). The type byte must equal the param's type without the core / read-only /
//!   extended flags. Needs no TOC: the daemon's way to configure drones. Length limit:
//!   `1 + len(group) + 1 + len(name) + 1 + 1 + size <= 30`.
//! * Unsolicited (ch 3 cmd 1) `[0x01, u16 id, value…]` when the firmware changes a param.
//!
//! Values are little-endian of the param's size; by-id packets carry raw bytes (the type
//! is in the TOC, not the packet) and [`ParamValue::from_le_bytes`] decodes them.
//!
//! ```
//! use firmware_protocol::wire::{ParamSetByName, ParamValue, Uplink};
//!
//! let set = Uplink::ParamSetByName(ParamSetByName {
//!     group: "stabilizer".into(),
//!     name: "estimator".into(),
//!     value: ParamValue::U8(2), // the Kalman estimator
//! });
//! let bytes = set.to_bytes().unwrap();
//! assert_eq!(bytes[..2], [0x2F, 0x00]); // port 2 channel 3, set by name
//! assert_eq!(bytes[bytes.len() - 2..], [0x08, 0x02]); // type uint8, value 2
//! ```

use alloc::string::String;
use alloc::vec::Vec;

use super::codec::{Reader, Writer};
use super::toc::push_cstr;
use super::{EmitError, ParseError};

/// Read by id.
pub const READ_CHANNEL: u8 = 1;
/// Write by id.
pub const WRITE_CHANNEL: u8 = 2;
/// Set by name, unsolicited value updates.
pub const MISC_CHANNEL: u8 = 3;

/// Command bytes on the misc channel.
pub mod misc_command {
    /// Set a param by group and name.
    pub const SET_BY_NAME: u8 = 0x00;
    /// The firmware changed a param (unsolicited).
    pub const VALUE_UPDATED: u8 = 0x01;
}

/// The value type of a param (low nibble of the TOC type byte).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ParamType {
    /// Code 0x08: `uint8_t`.
    U8,
    /// Code 0x09: `uint16_t`.
    U16,
    /// Code 0x0A: `uint32_t`.
    U32,
    /// Code 0x0B: `uint64_t`.
    U64,
    /// Code 0x00: `int8_t`.
    I8,
    /// Code 0x01: `int16_t`.
    I16,
    /// Code 0x02: `int32_t`.
    I32,
    /// Code 0x03: `int64_t`.
    I64,
    /// Code 0x05: IEEE half precision.
    F16,
    /// Code 0x06: `float`.
    F32,
    /// Code 0x07: `double`.
    F64,
    /// A low nibble this crate does not know.
    Unknown(u8),
}

impl ParamType {
    /// The type of a TOC type byte (its low nibble; the flags are ignored).
    pub fn from_code(code: u8) -> ParamType {
        use ParamType::*;
        match code & 0x0F {
            0x08 => U8,
            0x09 => U16,
            0x0A => U32,
            0x0B => U64,
            0x00 => I8,
            0x01 => I16,
            0x02 => I32,
            0x03 => I64,
            0x05 => F16,
            0x06 => F32,
            0x07 => F64,
            other => Unknown(other),
        }
    }
    /// The type code (low nibble).
    pub fn code(self) -> u8 {
        use ParamType::*;
        match self {
            U8 => 0x08,
            U16 => 0x09,
            U32 => 0x0A,
            U64 => 0x0B,
            I8 => 0x00,
            I16 => 0x01,
            I32 => 0x02,
            I64 => 0x03,
            F16 => 0x05,
            F32 => 0x06,
            F64 => 0x07,
            Unknown(c) => c & 0x0F,
        }
    }
    /// Size in bytes (bits 1–0 of the code: 1, 2, 4, 8).
    pub fn size(self) -> usize {
        1 << (self.code() & 0x03)
    }
    /// Name used in JSON and docs: `uint8`, `int16`, `float`, ...
    pub fn name(self) -> &'static str {
        use ParamType::*;
        match self {
            U8 => "uint8",
            U16 => "uint16",
            U32 => "uint32",
            U64 => "uint64",
            I8 => "int8",
            I16 => "int16",
            I32 => "int32",
            I64 => "int64",
            F16 => "fp16",
            F32 => "float",
            F64 => "double",
            Unknown(_) => "unknown",
        }
    }
    /// The type of a [`name`](Self::name).
    pub fn from_name(name: &str) -> Option<ParamType> {
        use ParamType::*;
        Some(match name {
            "uint8" => U8,
            "uint16" => U16,
            "uint32" => U32,
            "uint64" => U64,
            "int8" => I8,
            "int16" => I16,
            "int32" => I32,
            "int64" => I64,
            "fp16" => F16,
            "float" => F32,
            "double" => F64,
            _ => return None,
        })
    }
}

/// A TOC type byte with its flags.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ParamTypeCode(pub u8);

impl ParamTypeCode {
    /// The value type (low nibble).
    pub fn value_type(self) -> ParamType {
        ParamType::from_code(self.0)
    }
    /// Bit 4: extended type (query with misc command 7).
    pub fn is_extended(self) -> bool {
        self.0 & 0x10 != 0
    }
    /// Bit 5: core param (stable across firmware builds).
    pub fn is_core(self) -> bool {
        self.0 & 0x20 != 0
    }
    /// Bit 6: read-only (writes get no answer; set-by-name answers EACCES).
    pub fn is_read_only(self) -> bool {
        self.0 & 0x40 != 0
    }
}

/// A typed param value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamValue {
    /// `uint8_t`.
    U8(u8),
    /// `uint16_t`.
    U16(u16),
    /// `uint32_t`.
    U32(u32),
    /// `uint64_t`.
    U64(u64),
    /// `int8_t`.
    I8(i8),
    /// `int16_t`.
    I16(i16),
    /// `int32_t`.
    I32(i32),
    /// `int64_t`.
    I64(i64),
    /// IEEE half precision, raw bits.
    F16(u16),
    /// `float`.
    F32(f32),
    /// `double`.
    F64(f64),
}

impl ParamValue {
    /// The type of the value.
    pub fn param_type(&self) -> ParamType {
        match self {
            ParamValue::U8(_) => ParamType::U8,
            ParamValue::U16(_) => ParamType::U16,
            ParamValue::U32(_) => ParamType::U32,
            ParamValue::U64(_) => ParamType::U64,
            ParamValue::I8(_) => ParamType::I8,
            ParamValue::I16(_) => ParamType::I16,
            ParamValue::I32(_) => ParamType::I32,
            ParamValue::I64(_) => ParamType::I64,
            ParamValue::F16(_) => ParamType::F16,
            ParamValue::F32(_) => ParamType::F32,
            ParamValue::F64(_) => ParamType::F64,
        }
    }

    /// Little-endian bytes of the value's size.
    pub fn to_le_bytes(&self) -> Vec<u8> {
        match *self {
            ParamValue::U8(v) => v.to_le_bytes().to_vec(),
            ParamValue::U16(v) => v.to_le_bytes().to_vec(),
            ParamValue::U32(v) => v.to_le_bytes().to_vec(),
            ParamValue::U64(v) => v.to_le_bytes().to_vec(),
            ParamValue::I8(v) => v.to_le_bytes().to_vec(),
            ParamValue::I16(v) => v.to_le_bytes().to_vec(),
            ParamValue::I32(v) => v.to_le_bytes().to_vec(),
            ParamValue::I64(v) => v.to_le_bytes().to_vec(),
            ParamValue::F16(v) => v.to_le_bytes().to_vec(),
            ParamValue::F32(v) => v.to_le_bytes().to_vec(),
            ParamValue::F64(v) => v.to_le_bytes().to_vec(),
        }
    }

    /// Decodes exactly `ty.size()` little-endian bytes; `None` on a size mismatch or an
    /// unknown type.
    pub fn from_le_bytes(ty: ParamType, b: &[u8]) -> Option<ParamValue> {
        fn arr<const N: usize>(b: &[u8]) -> Option<[u8; N]> {
            b.try_into().ok()
        }
        Some(match ty {
            ParamType::U8 => ParamValue::U8(u8::from_le_bytes(arr(b)?)),
            ParamType::U16 => ParamValue::U16(u16::from_le_bytes(arr(b)?)),
            ParamType::U32 => ParamValue::U32(u32::from_le_bytes(arr(b)?)),
            ParamType::U64 => ParamValue::U64(u64::from_le_bytes(arr(b)?)),
            ParamType::I8 => ParamValue::I8(i8::from_le_bytes(arr(b)?)),
            ParamType::I16 => ParamValue::I16(i16::from_le_bytes(arr(b)?)),
            ParamType::I32 => ParamValue::I32(i32::from_le_bytes(arr(b)?)),
            ParamType::I64 => ParamValue::I64(i64::from_le_bytes(arr(b)?)),
            ParamType::F16 => ParamValue::F16(u16::from_le_bytes(arr(b)?)),
            ParamType::F32 => ParamValue::F32(f32::from_le_bytes(arr(b)?)),
            ParamType::F64 => ParamValue::F64(f64::from_le_bytes(arr(b)?)),
            ParamType::Unknown(_) => return None,
        })
    }
}

/// Ch 1 `[u16 id]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ParamRead {
    /// TOC id.
    pub id: u16,
}

/// Ch 2 `[u16 id, value…]`: raw value bytes of the param's TOC type.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ParamWrite {
    /// TOC id.
    pub id: u16,
    #[cfg_attr(
        feature = "serde",
        serde(rename = "value_hex", with = "super::json::hex")
    )]
    /// Value bytes, little-endian, of the param's TOC type.
    pub value: Vec<u8>,
}

impl ParamWrite {
    /// A write of `value` to param `id`.
    pub fn new(id: u16, value: &ParamValue) -> ParamWrite {
        ParamWrite {
            id,
            value: value.to_le_bytes(),
        }
    }
}

/// `[u16 id, bytes…]` on the read/write channels (write request, write answer, value
/// update without its command byte).
pub(crate) fn read_id_and_bytes(
    r: &mut Reader,
    start: usize,
) -> Result<(u16, Vec<u8>), ParseError> {
    r.seek(start);
    let id = r.next_u16()?;
    Ok((id, r.rest().to_vec()))
}

pub(crate) fn write_id_and_bytes(w: &mut Writer, id: u16, bytes: &[u8]) {
    w.push_u16(id);
    w.push(bytes);
}

/// Ch 3 cmd 0: set a param by `group.name` without a TOC.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSetByName {
    /// Group name (e.g. `stabilizer`).
    pub group: String,
    /// Name within the group (e.g. `estimator`).
    pub name: String,
    /// Its type must be the param's declared type (e.g. `U8` for `stabilizer.estimator`).
    pub value: ParamValue,
}

impl ParamSetByName {
    pub(crate) fn read(r: &mut Reader) -> Result<Self, ParseError> {
        r.seek(1);
        let group = r.next_cstr("group")?;
        let name = r.next_cstr("name")?;
        let type_at = r.offset() - 1;
        let ty = ParamType::from_code(r.next_u8()?);
        if let ParamType::Unknown(_) = ty {
            return Err(r.invalid("type", type_at));
        }
        let value_at = r.offset() - 1;
        let bytes = r.next_bytes(ty.size())?;
        r.finish()?;
        let value = ParamValue::from_le_bytes(ty, bytes).ok_or(r.invalid("value", value_at))?;
        Ok(ParamSetByName { group, name, value })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        w.push_u8(misc_command::SET_BY_NAME);
        push_cstr(w, &self.group, "group")?;
        push_cstr(w, &self.name, "name")?;
        w.push_u8(self.value.param_type().code());
        w.push(&self.value.to_le_bytes());
        Ok(())
    }
}

/// Ch 1 answer `[u16 id, u8 status, value…]`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ParamReadAnswer {
    /// TOC id.
    pub id: u16,
    /// 0 ok, ENOENT (2) unknown id.
    pub status: u8,
    #[cfg_attr(
        feature = "serde",
        serde(rename = "value_hex", with = "super::json::hex")
    )]
    /// Value bytes (empty on error).
    pub value: Vec<u8>,
}

/// Ch 3 answer to set-by-name `[0x00, group\0, name\0, u8 error]`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ParamSetByNameAnswer {
    /// Group name, as sent.
    pub group: String,
    /// Name, as sent.
    pub name: String,
    /// 0 ok, ENOENT 2 not found, EINVAL 22 wrong type, EACCES 13 read-only.
    pub error: u8,
}

impl ParamSetByNameAnswer {
    pub(crate) fn read(r: &mut Reader) -> Result<Self, ParseError> {
        r.seek(1);
        let group = r.next_cstr("group")?;
        let name = r.next_cstr("name")?;
        let error = r.next_u8()?;
        r.finish()?;
        Ok(ParamSetByNameAnswer { group, name, error })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        w.push_u8(misc_command::SET_BY_NAME);
        push_cstr(w, &self.group, "group")?;
        push_cstr(w, &self.name, "name")?;
        w.push_u8(self.error);
        Ok(())
    }
}

/// Param TOC info answer `[0x03, u16 count, u32 crc]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ParamTocInfo {
    /// Number of params.
    pub count: u16,
    /// TOC checksum: equal CRCs mean the same TOC.
    pub crc: u32,
}
