//! High-level commander port 8, channel 0: `[command u8][data…]`.
//!
//! Firmware rules: every command is answered (unicast only) with `[cmd, b1, b2, errno]`
//! ([`HlAnswer`]; errno 0 ok, EBUSY while the supervisor says the drone cannot fly, ENOEXEC
//! unknown). `group_mask` 0 addresses every drone, otherwise the command applies when
//! `mask & hlCommander.groupmask != 0`. Yaw in **radians**, durations in s, positions in m.
//! While the HL commander is active it refreshes the setpoint every 10 ms, so the 500/2000
//! ms commander watchdog cannot fire; [`Uplink::HlStop`](super::Uplink::HlStop) puts the planner to idle = **motors off**.
//! A streamed port-7 setpoint stops the HL planner.
//!
//! Commands built here are the current versions cflib uses (takeoff 2, land 2, go-to 2,
//! start trajectory 2) plus stop, set group mask, define trajectory and the legacy go-to
//! (cmd 4, for firmware with protocol < 8).
//!
//! ```
//! use firmware_protocol::wire::{TakeoffLand, Uplink};
//!
//! // Every drone (mask 0) takes off to 0.5 m in 2 s, as cflib encodes it.
//! let takeoff = Uplink::Takeoff(TakeoffLand { height: 0.5, duration: 2.0, ..TakeoffLand::default() });
//! let hex: String = takeoff.to_bytes().unwrap().iter().map(|b| format!("{b:02x}")).collect();
//! assert_eq!(hex, "8c07000000003f000000000000000040");
//! ```

use super::codec::{Reader, Writer};
use super::{EmitError, ParseError};

/// The only channel of port 8.
pub const CHANNEL: u8 = 0;

/// Command bytes.
pub mod command {
    /// Set the drone's group mask.
    pub const SET_GROUP_MASK: u8 = 0;
    /// Stop: planner idle, motors off.
    pub const STOP: u8 = 3;
    /// Go-to for protocol < 8 (no `linear` byte).
    pub const GO_TO_LEGACY: u8 = 4;
    /// Define a trajectory stored in memory.
    pub const DEFINE_TRAJECTORY: u8 = 6;
    /// Takeoff v2.
    pub const TAKEOFF_2: u8 = 7;
    /// Land v2.
    pub const LAND_2: u8 = 8;
    /// Go-to v2.
    pub const GO_TO_2: u8 = 12;
    /// Start trajectory v2.
    pub const START_TRAJECTORY_2: u8 = 13;
}

/// Byte ranges inside the payload (offset 0 = command byte, 1 = group mask where present).
pub(crate) mod field {
    use core::ops::Range;
    pub const COMMAND: usize = 0;
    pub const GROUP_MASK: usize = 1;
    pub const MASK_ONLY_LEN: usize = 2;

    pub mod takeoff_land {
        use core::ops::Range;
        pub const HEIGHT: Range<usize> = 2..6;
        pub const YAW: Range<usize> = 6..10;
        pub const USE_CURRENT_YAW: usize = 10;
        pub const DURATION: Range<usize> = 11..15;
        pub const LEN: usize = 15;
    }
    pub mod go_to {
        use core::ops::Range;
        pub const RELATIVE: usize = 2;
        pub const LINEAR: usize = 3;
        pub const POSITION: usize = 4;
        pub const YAW: Range<usize> = 16..20;
        pub const DURATION: Range<usize> = 20..24;
        pub const LEN: usize = 24;
    }
    pub mod go_to_legacy {
        use core::ops::Range;
        pub const RELATIVE: usize = 2;
        pub const POSITION: usize = 3;
        pub const YAW: Range<usize> = 15..19;
        pub const DURATION: Range<usize> = 19..23;
        pub const LEN: usize = 23;
    }
    pub mod start_trajectory {
        use core::ops::Range;
        pub const RELATIVE_POSITION: usize = 2;
        pub const RELATIVE_YAW: usize = 3;
        pub const REVERSED: usize = 4;
        pub const TRAJECTORY_ID: usize = 5;
        pub const TIME_SCALE: Range<usize> = 6..10;
        pub const LEN: usize = 10;
    }
    pub mod define_trajectory {
        use core::ops::Range;
        pub const TRAJECTORY_ID: usize = 1;
        pub const LOCATION: usize = 2;
        pub const TRAJECTORY_TYPE: usize = 3;
        pub const OFFSET: Range<usize> = 4..8;
        pub const N_PIECES: usize = 8;
        pub const LEN: usize = 9;
    }
    /// The 4-byte answer.
    pub const ANSWER_DATA: Range<usize> = 1..3;
    pub const ANSWER_ERRNO: usize = 3;
    pub const ANSWER_LEN: usize = 4;
}

/// Takeoff 2 (cmd 7) and land 2 (cmd 8) share this layout: `u8 mask, f32 height (absolute,
/// m), f32 yaw (rad), u8 use_current_yaw, f32 duration (s)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct TakeoffLand {
    /// Group bit mask; 0 means every drone.
    pub group_mask: u8,
    /// Target height above the world origin (m).
    pub height: f32,
    /// Ignored by the firmware when `use_current_yaw` is set.
    pub yaw: f32,
    /// Keep the current yaw instead of `yaw`.
    pub use_current_yaw: bool,
    /// Duration of the manoeuvre (s).
    pub duration: f32,
}

impl TakeoffLand {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        use field::takeoff_land as f;
        r.expect_len(f::LEN)?;
        Ok(TakeoffLand {
            group_mask: r.u8_at(field::GROUP_MASK)?,
            height: r.f32_at(f::HEIGHT)?,
            yaw: r.f32_at(f::YAW)?,
            use_current_yaw: r.bool_at(f::USE_CURRENT_YAW)?,
            duration: r.f32_at(f::DURATION)?,
        })
    }
    pub(crate) fn write(&self, w: &mut Writer, command: u8) -> Result<(), EmitError> {
        use field::takeoff_land as f;
        w.u8_at(field::COMMAND, command);
        w.u8_at(field::GROUP_MASK, self.group_mask);
        w.f32_at(f::HEIGHT, self.height, "height")?;
        w.f32_at(f::YAW, self.yaw, "yaw")?;
        w.bool_at(f::USE_CURRENT_YAW, self.use_current_yaw);
        w.f32_at(f::DURATION, self.duration, "duration")
    }
}

/// Go-to 2 (cmd 12): `u8 mask, u8 relative, u8 linear, f32 x, y, z (m), f32 yaw (rad), f32
/// duration (s)`. The legacy go-to (cmd 4) has no `linear` byte.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct GoTo {
    /// Group bit mask; 0 means every drone.
    pub group_mask: u8,
    /// `position` and `yaw` are relative to the current position and yaw.
    pub relative: bool,
    /// Linear interpolation instead of a smooth polynomial (ignored by legacy go-to).
    pub linear: bool,
    /// Target position (m).
    pub position: [f32; 3],
    /// Target yaw (rad).
    pub yaw: f32,
    /// Duration of the flight (s).
    pub duration: f32,
}

impl GoTo {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        use field::go_to as f;
        r.expect_len(f::LEN)?;
        Ok(GoTo {
            group_mask: r.u8_at(field::GROUP_MASK)?,
            relative: r.bool_at(f::RELATIVE)?,
            linear: r.bool_at(f::LINEAR)?,
            position: r.f32x3_at(f::POSITION)?,
            yaw: r.f32_at(f::YAW)?,
            duration: r.f32_at(f::DURATION)?,
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        use field::go_to as f;
        w.u8_at(field::COMMAND, command::GO_TO_2);
        w.u8_at(field::GROUP_MASK, self.group_mask);
        w.bool_at(f::RELATIVE, self.relative);
        w.bool_at(f::LINEAR, self.linear);
        w.f32x3_at(f::POSITION, self.position, "position")?;
        w.f32_at(f::YAW, self.yaw, "yaw")?;
        w.f32_at(f::DURATION, self.duration, "duration")
    }
    pub(crate) fn read_legacy(r: &Reader) -> Result<Self, ParseError> {
        use field::go_to_legacy as f;
        r.expect_len(f::LEN)?;
        Ok(GoTo {
            group_mask: r.u8_at(field::GROUP_MASK)?,
            relative: r.bool_at(f::RELATIVE)?,
            linear: false,
            position: r.f32x3_at(f::POSITION)?,
            yaw: r.f32_at(f::YAW)?,
            duration: r.f32_at(f::DURATION)?,
        })
    }
    pub(crate) fn write_legacy(&self, w: &mut Writer) -> Result<(), EmitError> {
        use field::go_to_legacy as f;
        if self.linear {
            return Err(EmitError::InvalidValue {
                kind: w.kind(),
                field: "linear",
            });
        }
        w.u8_at(field::COMMAND, command::GO_TO_LEGACY);
        w.u8_at(field::GROUP_MASK, self.group_mask);
        w.bool_at(f::RELATIVE, self.relative);
        w.f32x3_at(f::POSITION, self.position, "position")?;
        w.f32_at(f::YAW, self.yaw, "yaw")?;
        w.f32_at(f::DURATION, self.duration, "duration")
    }
}

/// Start trajectory 2 (cmd 13): `u8 mask, u8 relative_position, u8 relative_yaw, u8
/// reversed, u8 trajectory_id, f32 time_scale`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct StartTrajectory {
    /// Group bit mask; 0 means every drone.
    pub group_mask: u8,
    /// Trajectory positions are relative to the current position.
    pub relative_position: bool,
    /// Trajectory yaw is relative to the current yaw.
    pub relative_yaw: bool,
    /// Fly the trajectory backwards.
    pub reversed: bool,
    /// Id given in [`DefineTrajectory`].
    pub trajectory_id: u8,
    /// Time stretch: 1 as defined, 2 half the speed.
    pub time_scale: f32,
}

impl StartTrajectory {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        use field::start_trajectory as f;
        r.expect_len(f::LEN)?;
        Ok(StartTrajectory {
            group_mask: r.u8_at(field::GROUP_MASK)?,
            relative_position: r.bool_at(f::RELATIVE_POSITION)?,
            relative_yaw: r.bool_at(f::RELATIVE_YAW)?,
            reversed: r.bool_at(f::REVERSED)?,
            trajectory_id: r.u8_at(f::TRAJECTORY_ID)?,
            time_scale: r.f32_at(f::TIME_SCALE)?,
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        use field::start_trajectory as f;
        w.u8_at(field::COMMAND, command::START_TRAJECTORY_2);
        w.u8_at(field::GROUP_MASK, self.group_mask);
        w.bool_at(f::RELATIVE_POSITION, self.relative_position);
        w.bool_at(f::RELATIVE_YAW, self.relative_yaw);
        w.bool_at(f::REVERSED, self.reversed);
        w.u8_at(f::TRAJECTORY_ID, self.trajectory_id);
        w.f32_at(f::TIME_SCALE, self.time_scale, "time_scale")
    }
}

/// Define trajectory (cmd 6): `u8 id, u8 location (1 = trajectory memory), u8 type (0
/// poly4d, 1 compressed), u32 offset, u8 n_pieces`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct DefineTrajectory {
    /// Id to define (used by [`StartTrajectory`]).
    pub trajectory_id: u8,
    /// Memory holding it (1 = trajectory memory).
    pub location: u8,
    /// 0 = poly4d, 1 = compressed.
    pub trajectory_type: u8,
    /// Byte offset in that memory.
    pub offset: u32,
    /// Number of polynomial pieces.
    pub n_pieces: u8,
}

impl DefineTrajectory {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        use field::define_trajectory as f;
        r.expect_len(f::LEN)?;
        Ok(DefineTrajectory {
            trajectory_id: r.u8_at(f::TRAJECTORY_ID)?,
            location: r.u8_at(f::LOCATION)?,
            trajectory_type: r.u8_at(f::TRAJECTORY_TYPE)?,
            offset: r.u32_at(f::OFFSET)?,
            n_pieces: r.u8_at(f::N_PIECES)?,
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        use field::define_trajectory as f;
        w.u8_at(field::COMMAND, command::DEFINE_TRAJECTORY);
        w.u8_at(f::TRAJECTORY_ID, self.trajectory_id);
        w.u8_at(f::LOCATION, self.location);
        w.u8_at(f::TRAJECTORY_TYPE, self.trajectory_type);
        w.u32_at(f::OFFSET, self.offset);
        w.u8_at(f::N_PIECES, self.n_pieces);
        Ok(())
    }
}

/// `[command, u8 group_mask]` (stop, set group mask).
pub(crate) fn read_mask(r: &Reader) -> Result<u8, ParseError> {
    r.expect_len(field::MASK_ONLY_LEN)?;
    r.u8_at(field::GROUP_MASK)
}

pub(crate) fn write_mask(w: &mut Writer, command: u8, mask: u8) -> Result<(), EmitError> {
    w.u8_at(field::COMMAND, command);
    w.u8_at(field::GROUP_MASK, mask);
    Ok(())
}

/// The firmware's answer to every HL command: `[cmd, b1, b2, errno]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct HlAnswer {
    /// Command byte answered.
    pub command: u8,
    /// Bytes 1–2 as sent (no defined meaning; kept for byte-exact round trips).
    pub data: [u8; 2],
    /// 0 = ok, EBUSY (16) = refused because the drone cannot fly, ENOEXEC (8) = unknown.
    pub errno: u8,
}

impl HlAnswer {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        r.expect_len(field::ANSWER_LEN)?;
        Ok(HlAnswer {
            command: r.u8_at(field::COMMAND)?,
            data: [r.u8_at(1)?, r.u8_at(2)?],
            errno: r.u8_at(field::ANSWER_ERRNO)?,
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        w.u8_at(field::COMMAND, self.command);
        w.put(field::ANSWER_DATA.start, &self.data);
        w.u8_at(field::ANSWER_ERRNO, self.errno);
        Ok(())
    }
}
