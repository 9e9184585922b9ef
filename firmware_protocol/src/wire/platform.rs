//! Platform port 13 and the link-service source channel (port 15).
//!
//! * 13:0 platform commands: `[0x01, arm]` legacy arm/disarm (deprecated since the
//!   supervisor port, answer `[0x01, success, is_armed]`), `[0x03, success]` user
//!   notification (LED pattern).
//! * 13:1 version queries: `[0x00]` CRTP protocol version → `[0x00, version as u32 LE]`
//!   (cflib reads only byte 1; current firmware answers 12). cflib gates features on it:
//!   supervisor port >= 12, `START_TRAJECTORY_2` >= 10, `GO_TO_2` >= 8, TOC v2 >= 4.
//! * 15:1 link source `[0x00]`: the firmware answers a 30-byte "Bitcraze Crazyflie" text
//!   (cflib uses it to detect protocol >= 1).

use super::codec::{Reader, Writer};
use super::{EmitError, ParseError};

/// 13:0 platform commands.
pub const COMMAND_CHANNEL: u8 = 0;
/// 13:1 version queries.
pub const VERSION_CHANNEL: u8 = 1;
/// Port 15 channel 1.
pub const LINK_SOURCE_CHANNEL: u8 = 1;

/// Command bytes on 13:0.
pub mod command {
    /// Legacy arm/disarm.
    pub const ARM: u8 = 0x01;
    /// User notification (LED pattern for success or failure).
    pub const USER_NOTIFICATION: u8 = 0x03;
}

/// Query bytes on 13:1.
pub mod version_query {
    /// The CRTP protocol version.
    pub const PROTOCOL_VERSION: u8 = 0x00;
}

/// `[0x00, version…]` on 13:1. Accepts the short 2-byte form (one version byte) and the
/// firmware's 5-byte form; emits the 5-byte form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ProtocolVersion {
    /// CRTP protocol version (12 for current firmware).
    pub version: u32,
}

impl ProtocolVersion {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        let version = match r.len() {
            2 => u32::from(r.u8_at(1)?),
            _ => {
                r.expect_len(5)?;
                r.u32_at(1..5)?
            }
        };
        Ok(ProtocolVersion { version })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        w.u8_at(0, version_query::PROTOCOL_VERSION);
        w.u32_at(1..5, self.version);
        Ok(())
    }
}

/// `[0x03, success]` on 13:0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct UserNotification {
    /// Success (`true`) or failure pattern.
    pub success: bool,
}

/// A payload that is exactly one command byte.
pub(crate) fn read_single(r: &Reader) -> Result<(), ParseError> {
    r.expect_len(1)
}

pub(crate) fn write_single(w: &mut Writer, command: u8) -> Result<(), EmitError> {
    w.u8_at(0, command);
    Ok(())
}

/// `[command, flag]`.
pub(crate) fn read_flag(r: &Reader) -> Result<bool, ParseError> {
    r.expect_len(2)?;
    r.bool_at(1)
}

pub(crate) fn write_flag(w: &mut Writer, command: u8, flag: bool) -> Result<(), EmitError> {
    w.u8_at(0, command);
    w.bool_at(1, flag);
    Ok(())
}
