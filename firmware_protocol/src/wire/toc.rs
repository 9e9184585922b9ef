//! Table-of-contents (TOC v2, protocol >= 4) messages shared by the param (2) and log (5)
//! ports, channel 0.
//!
//! * `[0x03]` get info → param `[0x03, u16 count, u32 crc]`, log `[0x03, u16 count, u32
//!   crc, u8 max_blocks, u8 max_ops]`. The CRC identifies the TOC: cache it.
//! * `[0x02, u16 id]` get item → `[0x02, u16 id, u8 type, group\0, name\0]`; an id out of
//!   range answers just `[0x02]`. Ids index the non-group entries and are stable only for
//!   one firmware build (one TOC CRC).

use alloc::string::String;

use super::codec::{Reader, Writer};
use super::{EmitError, ParseError};

/// Channel 0 of the param and log ports.
pub const CHANNEL: u8 = 0;

/// TOC command bytes (v2).
pub mod command {
    /// Get one item by id.
    pub const GET_ITEM_V2: u8 = 0x02;
    /// Get count and CRC.
    pub const GET_INFO_V2: u8 = 0x03;
}

/// `[0x02, u16 id]`.
pub(crate) fn read_item_request(r: &Reader) -> Result<u16, ParseError> {
    r.expect_len(3)?;
    r.u16_at(1..3)
}

pub(crate) fn write_item_request(w: &mut Writer, id: u16) -> Result<(), EmitError> {
    w.u8_at(0, command::GET_ITEM_V2);
    w.u16_at(1..3, id);
    Ok(())
}

/// One TOC entry. `type_code` is the port's type byte (param: size/float/unsigned bits
/// plus flags, see [`ParamTypeCode`](super::param::ParamTypeCode); log: a
/// [`LogType`](super::log::LogType) code).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct TocItem {
    /// Index in the TOC.
    pub id: u16,
    /// Type byte: a [`ParamTypeCode`](super::param::ParamTypeCode) or a log type code.
    pub type_code: u8,
    /// Group name (e.g. `stabilizer`).
    pub group: String,
    /// Name within the group (e.g. `estimator`).
    pub name: String,
}

/// Reads the answer to a get-item request: `None` when the id was out of range.
pub(crate) fn read_item(r: &mut Reader) -> Result<Option<TocItem>, ParseError> {
    if r.len() == 1 {
        return Ok(None);
    }
    r.seek(1);
    let id = r.next_u16()?;
    let type_code = r.next_u8()?;
    let group = r.next_cstr("group")?;
    let name = r.next_cstr("name")?;
    r.finish()?;
    Ok(Some(TocItem {
        id,
        type_code,
        group,
        name,
    }))
}

pub(crate) fn write_item(w: &mut Writer, item: Option<&TocItem>) -> Result<(), EmitError> {
    w.u8_at(0, command::GET_ITEM_V2);
    if let Some(item) = item {
        w.u16_at(1..3, item.id);
        w.u8_at(3, item.type_code);
        push_cstr(w, &item.group, "group")?;
        push_cstr(w, &item.name, "name")?;
    }
    Ok(())
}

/// Appends `text` and its NUL terminator; a NUL inside `text` is refused.
pub(crate) fn push_cstr(w: &mut Writer, text: &str, field: &'static str) -> Result<(), EmitError> {
    if text.as_bytes().contains(&0) {
        return Err(EmitError::InvalidValue {
            kind: w.kind(),
            field,
        });
    }
    w.push(text.as_bytes());
    w.push_u8(0);
    Ok(())
}
