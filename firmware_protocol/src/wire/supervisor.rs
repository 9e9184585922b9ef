//! Supervisor port 9 (protocol >= 12).
//!
//! Channel 1 commands are handled in the firmware's RX callback (immediately):
//! `[0x01, arm]` → `[0x81, success, is_armed]`, `[0x02]` recover → `[0x82, success,
//! recovered]`, `[0x03]` emergency stop (no answer; **latching: the drone stays locked until
//! reboot**), `[0x04]` emergency-stop watchdog keep-alive (no answer; after the first one it
//! must be repeated at least every **1000 ms** or the drone e-stops and locks).
//! Channel 0 info queries `[0x01..=0x0B]` answer `[cmd | 0x80, 0/1]`; `[0x0C]` answers
//! `[0x8C, u16 state bitfield]` (see [`SupervisorState`]).
//!
//! ```
//! use firmware_protocol::wire::{Downlink, SupervisorQuery, SupervisorState};
//!
//! // Answer to the state-bitfield query: armed and flying.
//! let answer = Downlink::parse(&[0x9C, 0x8C, 0x12, 0x00]).unwrap();
//! let Downlink::SupervisorState(state) = answer else { unreachable!() };
//! assert!(state.has(SupervisorState::IS_FLYING));
//! assert_eq!(state.flag_names().collect::<Vec<_>>(), ["is_armed", "is_flying"]);
//! assert_eq!(SupervisorQuery::from_byte(0x05).name(), Some("is_flying"));
//! ```

use super::codec::{Reader, Writer};
use super::{EmitError, ParseError};

/// Info queries and their answers.
pub const INFO_CHANNEL: u8 = 0;
/// Commands (arm, recover, emergency stop, watchdog).
pub const COMMAND_CHANNEL: u8 = 1;
/// Answers carry the command byte with this bit set.
pub const RESPONSE_BIT: u8 = 0x80;

/// Command bytes on channel 1.
pub mod command {
    /// Arm or disarm.
    pub const ARM: u8 = 0x01;
    /// Recover after a crash or tumble.
    pub const RECOVER: u8 = 0x02;
    /// Emergency stop (latching).
    pub const EMERGENCY_STOP: u8 = 0x03;
    /// Emergency-stop watchdog keep-alive.
    pub const EMERGENCY_STOP_WATCHDOG: u8 = 0x04;
}

/// Info queries on channel 0 (payload `[query]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SupervisorQuery {
    /// `0x01`: can the drone be armed.
    CanBeArmed,
    /// `0x02`: is it armed.
    IsArmed,
    /// `0x03`: does it arm automatically.
    IsAutoArmed,
    /// `0x04`: can it fly.
    CanFly,
    /// `0x05`: is it flying.
    IsFlying,
    /// `0x06`: is it tumbled.
    IsTumbled,
    /// `0x07`: is it locked (only a reboot unlocks).
    IsLocked,
    /// `0x08`: has it crashed.
    IsCrashed,
    /// `0x09`: is the high-level commander in control.
    HlControlActive,
    /// `0x0A`: has the high-level trajectory finished.
    HlTrajectoryFinished,
    /// `0x0B`: is high-level control disabled.
    HlControlDisabled,
    /// `0x0C`: the whole state bitfield.
    StateBitfield,
    /// A query byte this crate does not name.
    Unknown(u8),
}

impl SupervisorQuery {
    /// The query of a query byte.
    pub fn from_byte(b: u8) -> Self {
        use SupervisorQuery::*;
        match b {
            0x01 => CanBeArmed,
            0x02 => IsArmed,
            0x03 => IsAutoArmed,
            0x04 => CanFly,
            0x05 => IsFlying,
            0x06 => IsTumbled,
            0x07 => IsLocked,
            0x08 => IsCrashed,
            0x09 => HlControlActive,
            0x0A => HlTrajectoryFinished,
            0x0B => HlControlDisabled,
            0x0C => StateBitfield,
            other => Unknown(other),
        }
    }
    /// The query byte.
    pub fn to_byte(self) -> u8 {
        use SupervisorQuery::*;
        match self {
            CanBeArmed => 0x01,
            IsArmed => 0x02,
            IsAutoArmed => 0x03,
            CanFly => 0x04,
            IsFlying => 0x05,
            IsTumbled => 0x06,
            IsLocked => 0x07,
            IsCrashed => 0x08,
            HlControlActive => 0x09,
            HlTrajectoryFinished => 0x0A,
            HlControlDisabled => 0x0B,
            StateBitfield => 0x0C,
            Unknown(b) => b,
        }
    }
    /// The query's name (`can_be_armed`, …, `state_bitfield`: the firmware's names in
    /// snake_case); `None` for [`SupervisorQuery::Unknown`].
    pub fn name(self) -> Option<&'static str> {
        match self {
            SupervisorQuery::StateBitfield => Some("state_bitfield"),
            SupervisorQuery::Unknown(_) => None,
            query => query
                .state_bit()
                .map(|bit| SupervisorState::FLAG_NAMES[usize::from(bit)]),
        }
    }

    /// The query of a [`name`](Self::name).
    pub fn from_name(name: &str) -> Option<Self> {
        (0x01..=0x0C)
            .map(Self::from_byte)
            .find(|query| query.name() == Some(name))
    }

    /// Bit of [`SupervisorState`] a single-flag query reports (queries 1..=11 map to bits
    /// 0..=10).
    pub fn state_bit(self) -> Option<u8> {
        match self.to_byte() {
            b @ 0x01..=0x0B => Some(b - 1),
            _ => None,
        }
    }
}

/// The supervisor state bitfield answered to query `0x0C`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct SupervisorState(pub u16);

impl SupervisorState {
    /// Bit 0: can be armed.
    pub const CAN_BE_ARMED: u16 = 1 << 0;
    /// Bit 1: armed.
    pub const IS_ARMED: u16 = 1 << 1;
    /// Bit 2: auto-arm.
    pub const IS_AUTO_ARMED: u16 = 1 << 2;
    /// Bit 3: can fly.
    pub const CAN_FLY: u16 = 1 << 3;
    /// Bit 4: flying.
    pub const IS_FLYING: u16 = 1 << 4;
    /// Bit 5: tumbled.
    pub const IS_TUMBLED: u16 = 1 << 5;
    /// Locked: only a reboot gets the drone out of this state.
    pub const IS_LOCKED: u16 = 1 << 6;
    /// Bit 7: crashed.
    pub const IS_CRASHED: u16 = 1 << 7;
    /// Bit 8: high-level commander in control.
    pub const HL_CONTROL_ACTIVE: u16 = 1 << 8;
    /// Bit 9: high-level trajectory finished.
    pub const HL_TRAJECTORY_FINISHED: u16 = 1 << 9;
    /// Bit 10: high-level control disabled.
    pub const HL_CONTROL_DISABLED: u16 = 1 << 10;
    /// Exists in the firmware; cflib's name list stops at bit 10.
    pub const DECK_FAULT: u16 = 1 << 11;

    /// Names of the bits 0..=11, in bit order (a single-flag query has its bit's name).
    pub const FLAG_NAMES: [&'static str; 12] = [
        "can_be_armed",
        "is_armed",
        "is_auto_armed",
        "can_fly",
        "is_flying",
        "is_tumbled",
        "is_locked",
        "is_crashed",
        "hl_control_active",
        "hl_trajectory_finished",
        "hl_control_disabled",
        "deck_fault",
    ];

    /// Whether any bit of the mask `bit` (one of the constants above) is set.
    pub fn has(self, bit: u16) -> bool {
        self.0 & bit != 0
    }

    /// The names of the set bits, lowest bit first (bits above 11 have no name).
    pub fn flag_names(self) -> impl Iterator<Item = &'static str> {
        Self::FLAG_NAMES
            .into_iter()
            .enumerate()
            .filter(move |(bit, _)| self.0 & (1 << bit) != 0)
            .map(|(_, name)| name)
    }
}

/// `[0x01, arm]`: arm (`true`) or disarm. Brushed Crazyflie 2.x auto-arm; brushless
/// platforms need it before the motors spin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Arm {
    /// Arm (`true`) or disarm.
    pub armed: bool,
}

impl Arm {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        r.expect_len(2)?;
        Ok(Arm {
            armed: r.bool_at(1)?,
        })
    }
    pub(crate) fn write(&self, w: &mut Writer, command: u8) -> Result<(), EmitError> {
        w.u8_at(0, command);
        w.bool_at(1, self.armed);
        Ok(())
    }
}

/// `[0x81, success, is_armed]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ArmAnswer {
    /// The command was carried out.
    pub success: bool,
    /// The drone is armed now.
    pub armed: bool,
}

/// `[0x82, success, recovered]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct RecoverAnswer {
    /// The command was carried out.
    pub success: bool,
    /// The drone has recovered.
    pub recovered: bool,
}

/// A three-byte `[cmd, a, b]` answer with two booleans (arm and recover answers, and the
/// legacy platform arm answer).
pub(crate) fn read_two_flags(r: &Reader) -> Result<(bool, bool), ParseError> {
    r.expect_len(3)?;
    Ok((r.bool_at(1)?, r.bool_at(2)?))
}

pub(crate) fn write_two_flags(w: &mut Writer, command: u8, a: bool, b: bool) {
    w.u8_at(0, command);
    w.bool_at(1, a);
    w.bool_at(2, b);
}

/// `[query | 0x80, value]` for single-flag queries 0x01..=0x0B.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct InfoAnswer {
    /// The query answered.
    pub query: SupervisorQuery,
    /// The flag's value.
    pub value: bool,
}
