//! Legacy setpoint port 3, channel 0: roll/pitch/yaw-rate/thrust (RPYT).
//!
//! Wire: `f32 roll (deg), f32 pitch (deg), f32 yawrate (deg/s), u16 thrust` (14 bytes).
//! Firmware rule: while the commander is at "disabled" priority (e.g. at boot) thrust is
//! forced to 0 until one RPYT packet with thrust 0 arrives (thrust lock); port 7 has no such
//! lock. cflib's `send_setpoint(roll, pitch, yawrate, thrust)` negates `pitch` before
//! sending: [`Rpyt::pitch`] is the value as the firmware reads it.

use super::codec::{Reader, Writer};
use super::units;
use super::{EmitError, ParseError};

/// The only channel of port 3.
pub const CHANNEL: u8 = 0;

pub(crate) mod field {
    use core::ops::Range;
    pub const ROLL: Range<usize> = 0..4;
    pub const PITCH: Range<usize> = 4..8;
    pub const YAW_RATE: Range<usize> = 8..12;
    pub const THRUST: Range<usize> = 12..14;
    pub const LEN: usize = 14;
}

/// Attitude and raw thrust setpoint.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Rpyt {
    /// rad.
    pub roll: f32,
    /// rad, as the firmware reads it.
    pub pitch: f32,
    /// rad/s.
    pub yaw_rate: f32,
    /// Raw thrust 0..=65535.
    pub thrust: u16,
}

impl Rpyt {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        r.expect_len(field::LEN)?;
        Ok(Rpyt {
            roll: units::deg_to_rad(r.f32_at(field::ROLL)?),
            pitch: units::deg_to_rad(r.f32_at(field::PITCH)?),
            yaw_rate: units::deg_to_rad(r.f32_at(field::YAW_RATE)?),
            thrust: r.u16_at(field::THRUST)?,
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        w.f32_at(field::ROLL, units::rad_to_deg(self.roll), "roll")?;
        w.f32_at(field::PITCH, units::rad_to_deg(self.pitch), "pitch")?;
        w.f32_at(
            field::YAW_RATE,
            units::rad_to_deg(self.yaw_rate),
            "yaw_rate",
        )?;
        w.u16_at(field::THRUST, self.thrust);
        Ok(())
    }
}
