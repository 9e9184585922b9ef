//! Localization port 6: external position/pose measurements for the Kalman estimator.
//!
//! | channel | content |
//! |---|---|
//! | 0 | external position: `f32 x, y, z` (m), no type byte |
//! | 1 | `[type][data]`: 3 e-stop (legacy), 4 e-stop watchdog (legacy), 8 external pose, 9 packed external pose |
//! | 2 | packed external position: up to 4 × `{u8 id, i16 x, y, z (mm)}`, no type byte |
//!
//! Packed packets are meant for **broadcast**: every Crazyflie takes the item whose `id`
//! equals the low byte of its radio address as its own measurement and stores the others
//! as peer positions. Positions in packed items are quantised to mm with round-to-nearest
//! and saturation (±32.767 m); quaternions use [`quaternion::compress`]. The legacy e-stop
//! types are forwarded by the firmware to the supervisor; new code should use port 9.
//!
//! ```
//! use firmware_protocol::wire::{EmitError, ExtPosePacked, PackedPose, Uplink};
//!
//! let pose = |id, x| PackedPose { id, position: [x, 0.0, 1.0], quaternion: [0.0, 0.0, 0.0, 1.0] };
//! let packet = Uplink::ExtPosePacked(ExtPosePacked { items: vec![pose(1, 0.5), pose(2, -0.25)] });
//! let bytes = packet.to_bytes().unwrap();
//! assert_eq!(bytes[..2], [0x6D, 0x09]); // port 6 channel 1, type 9
//! let Uplink::ExtPosePacked(back) = Uplink::parse(&bytes).unwrap() else { unreachable!() };
//! assert_eq!(back.items[1].id, 2);
//! assert!((back.items[1].position[0] + 0.25).abs() < 1e-3); // mm on the wire
//!
//! // Three poses do not fit one packet.
//! let three = Uplink::ExtPosePacked(ExtPosePacked { items: vec![pose(1, 0.0); 3] });
//! assert!(matches!(three.to_bytes(), Err(EmitError::TooManyItems { max: 2, .. })));
//! ```

use alloc::vec::Vec;

use super::codec::{Reader, Writer};
use super::quaternion;
use super::units::{self, Quantization};
use super::{EmitError, ParseError};

/// External position `[x, y, z]`.
pub const EXT_POSITION_CHANNEL: u8 = 0;
/// Typed localization packets (first payload byte is the type).
pub const GENERIC_CHANNEL: u8 = 1;
/// Packed positions of up to four drones.
pub const EXT_POSITION_PACKED_CHANNEL: u8 = 2;

/// Type bytes on the generic channel 1.
pub mod generic_type {
    /// Legacy emergency stop (forwarded to the supervisor).
    pub const EMERGENCY_STOP: u8 = 3;
    /// Legacy emergency-stop watchdog keep-alive.
    pub const EMERGENCY_STOP_WATCHDOG: u8 = 4;
    /// External pose.
    pub const EXT_POSE: u8 = 8;
    /// Packed poses of up to two drones.
    pub const EXT_POSE_PACKED: u8 = 9;
}

/// Byte ranges inside the payload.
pub(crate) mod field {
    pub mod ext_position {
        pub const POSITION: usize = 0;
        pub const LEN: usize = 12;
    }
    pub mod ext_pose {
        use core::ops::Range;
        pub const TYPE: usize = 0;
        pub const POSITION: usize = 1;
        pub const QX: Range<usize> = 13..17;
        pub const QY: Range<usize> = 17..21;
        pub const QZ: Range<usize> = 21..25;
        pub const QW: Range<usize> = 25..29;
        pub const LEN: usize = 29;
    }
    /// One packed pose item, relative to its start (payload offset `1 + 11 * i`).
    pub mod packed_pose_item {
        use core::ops::Range;
        pub const ID: usize = 0;
        pub const POSITION: usize = 1;
        pub const QUATERNION: Range<usize> = 7..11;
        pub const LEN: usize = 11;
    }
    /// One packed position item, relative to its start (payload offset `7 * i`).
    pub mod packed_position_item {
        pub const ID: usize = 0;
        pub const POSITION: usize = 1;
        pub const LEN: usize = 7;
    }
}

/// At most this many items per packed external pose packet (`1 + 2 · 11 = 23` bytes).
pub const MAX_PACKED_POSES: usize = 2;
/// At most this many items per packed external position packet (`4 · 7 = 28` bytes).
pub const MAX_PACKED_POSITIONS: usize = 4;

/// Channel 0: external position (m, world frame).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ExtPosition {
    /// World-frame position (m).
    pub position: [f32; 3],
}

impl ExtPosition {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        r.expect_len(field::ext_position::LEN)?;
        Ok(ExtPosition {
            position: r.f32x3_at(field::ext_position::POSITION)?,
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        w.f32x3_at(field::ext_position::POSITION, self.position, "position")
    }
}

/// Channel 1 type 8: external pose. The quaternion `[x, y, z, w]` is sent as four `f32`
/// as given (nobody normalises it).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ExtPose {
    /// World-frame position (m).
    pub position: [f32; 3],
    /// Attitude quaternion `[x, y, z, w]`, sent as four f32.
    pub quaternion: [f32; 4],
}

impl Default for ExtPose {
    fn default() -> Self {
        ExtPose {
            position: [0.0; 3],
            quaternion: [0.0, 0.0, 0.0, 1.0],
        }
    }
}

impl ExtPose {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        use field::ext_pose as f;
        r.expect_len(f::LEN)?;
        Ok(ExtPose {
            position: r.f32x3_at(f::POSITION)?,
            quaternion: [
                r.f32_at(f::QX)?,
                r.f32_at(f::QY)?,
                r.f32_at(f::QZ)?,
                r.f32_at(f::QW)?,
            ],
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        use field::ext_pose as f;
        w.u8_at(f::TYPE, generic_type::EXT_POSE);
        w.f32x3_at(f::POSITION, self.position, "position")?;
        for (range, q) in [f::QX, f::QY, f::QZ, f::QW]
            .into_iter()
            .zip(self.quaternion)
        {
            w.f32_at(range, q, "quaternion")?;
        }
        Ok(())
    }
}

/// One drone's pose inside a packed external pose packet.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct PackedPose {
    /// Low byte of the drone's radio address.
    pub id: u8,
    /// m; quantised to mm on the wire.
    pub position: [f32; 3],
    /// `[x, y, z, w]`; compressed on the wire.
    pub quaternion: [f32; 4],
}

/// Channel 1 type 9: up to [`MAX_PACKED_POSES`] poses in one (broadcast) packet.
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ExtPosePacked {
    /// Poses, at most [`MAX_PACKED_POSES`]; each drone uses the one whose `id` is its own.
    pub items: Vec<PackedPose>,
}

impl ExtPosePacked {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        use field::packed_pose_item as f;
        let body = r.len().saturating_sub(1);
        let n = body / f::LEN;
        r.expect_len(1 + n * f::LEN)?;
        let mut items = Vec::with_capacity(n);
        for i in 0..n {
            let at = 1 + i * f::LEN;
            let mm = r.i16x3_at(at + f::POSITION)?;
            let comp = r.u32_at(at + f::QUATERNION.start..at + f::QUATERNION.end)?;
            items.push(PackedPose {
                id: r.u8_at(at + f::ID)?,
                position: units::from_milli_x3(mm),
                quaternion: quaternion::decompress(comp),
            });
        }
        Ok(ExtPosePacked { items })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        use field::packed_pose_item as f;
        check_items(w.kind(), self.items.len(), MAX_PACKED_POSES)?;
        w.u8_at(0, generic_type::EXT_POSE_PACKED);
        for (i, item) in self.items.iter().enumerate() {
            let at = 1 + i * f::LEN;
            let mm = units::milli_i16x3(
                units::widen3(item.position),
                Quantization::RoundSaturate,
                w.kind(),
                "items.position",
            )?;
            let comp = quaternion::compress(item.quaternion).ok_or(EmitError::InvalidValue {
                kind: w.kind(),
                field: "items.quaternion",
            })?;
            w.u8_at(at + f::ID, item.id);
            w.i16x3_at(at + f::POSITION, mm);
            w.u32_at(at + f::QUATERNION.start..at + f::QUATERNION.end, comp);
        }
        Ok(())
    }
}

/// One drone's position inside a packed external position packet.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct PackedPosition {
    /// Low byte of the drone's radio address.
    pub id: u8,
    /// m; quantised to mm on the wire.
    pub position: [f32; 3],
}

/// Channel 2: up to [`MAX_PACKED_POSITIONS`] positions in one (broadcast) packet.
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ExtPositionPacked {
    /// Positions, at most [`MAX_PACKED_POSITIONS`]; each drone uses the one whose `id` is its own.
    pub items: Vec<PackedPosition>,
}

impl ExtPositionPacked {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        use field::packed_position_item as f;
        let n = r.len() / f::LEN;
        r.expect_len(n * f::LEN)?;
        let mut items = Vec::with_capacity(n);
        for i in 0..n {
            let at = i * f::LEN;
            items.push(PackedPosition {
                id: r.u8_at(at + f::ID)?,
                position: units::from_milli_x3(r.i16x3_at(at + f::POSITION)?),
            });
        }
        Ok(ExtPositionPacked { items })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        use field::packed_position_item as f;
        check_items(w.kind(), self.items.len(), MAX_PACKED_POSITIONS)?;
        for (i, item) in self.items.iter().enumerate() {
            let at = i * f::LEN;
            let mm = units::milli_i16x3(
                units::widen3(item.position),
                Quantization::RoundSaturate,
                w.kind(),
                "items.position",
            )?;
            w.u8_at(at + f::ID, item.id);
            w.i16x3_at(at + f::POSITION, mm);
        }
        Ok(())
    }
}

fn check_items(kind: &'static str, count: usize, max: usize) -> Result<(), EmitError> {
    if count > max {
        Err(EmitError::TooManyItems {
            kind,
            field: "items",
            count,
            max,
        })
    } else {
        Ok(())
    }
}
