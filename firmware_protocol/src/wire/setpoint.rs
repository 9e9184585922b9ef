//! Generic setpoint port 7: channel 0 setpoints `[type u8][data…]`, channel 1 meta commands.
//!
//! Firmware rules the caller must know (commander/supervisor, protocol 12):
//!
//! * Every accepted port-7 setpoint has priority CRTP (2) and **stops the high-level
//!   planner**; hand back to it with [`NotifySetpointStop`] followed by an HL command.
//! * The commander watchdog levels the drone out after **500 ms** without a setpoint and
//!   locks it (reboot required) after **2000 ms**, so streams must be kept up — also with
//!   [`Stop`] setpoints after cutting thrust, until the supervisor reports landed.
//! * Unknown types are decoded by the firmware as an all-zero setpoint (= stop).
//!
//! Units on the wire: full-state fixed point (mm, mm/s, mm/s², mrad/s as `i16`, compressed
//! quaternion); position/velocity/hover/z-distance `f32` m, m/s and **degrees** (deg/s).
//! The typed structs are SI with radians; conversion happens in [`units`].
//!
//! ```
//! use firmware_protocol::wire::{FullState, Uplink};
//!
//! // Hover at 1 m: z = 1000 mm = 0x03E8 on the wire, little-endian.
//! let setpoint = Uplink::FullState(FullState {
//!     position: [0.0, 0.0, 1.0],
//!     ..FullState::default()
//! });
//! let bytes = setpoint.to_bytes().unwrap();
//! assert_eq!(bytes[..8], [0x7C, 0x06, 0x00, 0x00, 0x00, 0x00, 0xE8, 0x03]);
//! ```

use super::codec::{Reader, Writer};
use super::quaternion;
use super::units::{self, Quantization};
use super::{EmitError, ParseError};

/// Setpoint type bytes (channel 0, payload offset 0).
pub mod setpoint_type {
    /// Stop: motors off.
    pub const STOP: u8 = 0;
    /// World velocity, yaw rate negated (protocol <= 8).
    pub const VELOCITY_WORLD_LEGACY: u8 = 1;
    /// Full state.
    pub const FULL_STATE: u8 = 6;
    /// Position and yaw.
    pub const POSITION: u8 = 7;
    /// World velocity and yaw rate.
    pub const VELOCITY_WORLD: u8 = 8;
    /// Roll, pitch, yaw rate, height.
    pub const Z_DISTANCE: u8 = 9;
    /// Hover: body velocity, yaw rate, height.
    pub const HOVER: u8 = 10;
    /// Manual: roll, pitch, yaw rate, raw thrust.
    pub const MANUAL: u8 = 11;
}

/// Meta command type bytes (channel 1).
pub mod meta_type {
    /// Notify setpoint stop.
    pub const NOTIFY_SETPOINT_STOP: u8 = 0;
}

/// Generic setpoints.
pub const SETPOINT_CHANNEL: u8 = 0;
/// Setpoint meta commands.
pub const META_CHANNEL: u8 = 1;

/// Byte ranges inside the payload (offset 0 = type byte).
pub(crate) mod field {
    use core::ops::Range;
    pub const TYPE: usize = 0;
    /// Four consecutive `f32` after the type byte (position, velocity, hover, z-distance).
    pub const F32_0: Range<usize> = 1..5;
    pub const F32_1: Range<usize> = 5..9;
    pub const F32_2: Range<usize> = 9..13;
    pub const F32_3: Range<usize> = 13..17;
    pub const FOUR_F32_LEN: usize = 17;

    pub mod full_state {
        use core::ops::Range;
        pub const POSITION: usize = 1;
        pub const VELOCITY: usize = 7;
        pub const ACCELERATION: usize = 13;
        pub const QUATERNION: Range<usize> = 19..23;
        pub const ANGULAR_RATE: usize = 23;
        pub const LEN: usize = 29;
    }

    pub mod manual {
        use core::ops::Range;
        pub const ROLL: Range<usize> = 1..5;
        pub const PITCH: Range<usize> = 5..9;
        pub const YAW_RATE: Range<usize> = 9..13;
        pub const THRUST: Range<usize> = 13..15;
        pub const RATE_MODE: usize = 15;
        pub const LEN: usize = 16;
    }

    pub mod notify {
        use core::ops::Range;
        pub const REMAIN_VALID_MS: Range<usize> = 1..5;
        pub const LEN: usize = 5;
    }
}

/// Type 0: motors off.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stop;

impl Stop {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        r.expect_len(1)?;
        Ok(Stop)
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        w.u8_at(field::TYPE, setpoint_type::STOP);
        Ok(())
    }
}

/// Reads four `f32` after the type byte, requiring exactly 17 bytes.
fn read_four(r: &Reader) -> Result<[f32; 4], ParseError> {
    r.expect_len(field::FOUR_F32_LEN)?;
    Ok([
        r.f32_at(field::F32_0)?,
        r.f32_at(field::F32_1)?,
        r.f32_at(field::F32_2)?,
        r.f32_at(field::F32_3)?,
    ])
}

fn write_four(w: &mut Writer, ty: u8, values: [(f32, &'static str); 4]) -> Result<(), EmitError> {
    w.u8_at(field::TYPE, ty);
    let ranges = [field::F32_0, field::F32_1, field::F32_2, field::F32_3];
    for (range, (v, name)) in ranges.into_iter().zip(values) {
        w.f32_at(range, v, name)?;
    }
    Ok(())
}

/// Type 7: absolute position and yaw. Wire: `f32 x, y, z` (m), `f32 yaw` (**degrees**).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Position {
    /// m, world frame.
    pub position: [f32; 3],
    /// rad.
    pub yaw: f32,
}

impl Position {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        let [x, y, z, yaw_deg] = read_four(r)?;
        Ok(Position {
            position: [x, y, z],
            yaw: units::deg_to_rad(yaw_deg),
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        let [x, y, z] = self.position;
        write_four(
            w,
            setpoint_type::POSITION,
            [
                (x, "position"),
                (y, "position"),
                (z, "position"),
                (units::rad_to_deg(self.yaw), "yaw"),
            ],
        )
    }
}

/// Type 8 (and legacy type 1): world-frame velocity and yaw rate.
/// Wire: `f32 vx, vy, vz` (m/s), `f32 yawrate` (**deg/s**; negated in legacy type 1,
/// which the firmware negates back).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct VelocityWorld {
    /// m/s, world frame.
    pub velocity: [f32; 3],
    /// rad/s, positive = counter-clockwise seen from above (same meaning for both types).
    pub yaw_rate: f32,
}

impl VelocityWorld {
    pub(crate) fn read(r: &Reader, legacy: bool) -> Result<Self, ParseError> {
        let [vx, vy, vz, rate_deg] = read_four(r)?;
        let rate_deg = if legacy { -rate_deg } else { rate_deg };
        Ok(VelocityWorld {
            velocity: [vx, vy, vz],
            yaw_rate: units::deg_to_rad(rate_deg),
        })
    }
    pub(crate) fn write(&self, w: &mut Writer, legacy: bool) -> Result<(), EmitError> {
        let [vx, vy, vz] = self.velocity;
        let rate_deg = units::rad_to_deg(self.yaw_rate);
        let (ty, rate_deg) = if legacy {
            (setpoint_type::VELOCITY_WORLD_LEGACY, -rate_deg)
        } else {
            (setpoint_type::VELOCITY_WORLD, rate_deg)
        };
        write_four(
            w,
            ty,
            [
                (vx, "velocity"),
                (vy, "velocity"),
                (vz, "velocity"),
                (rate_deg, "yaw_rate"),
            ],
        )
    }
}

/// Type 9: attitude with absolute height. Wire: `f32 roll, pitch` (deg), `f32 yawrate`
/// (deg/s), `f32 z` (m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct ZDistance {
    /// rad.
    pub roll: f32,
    /// rad.
    pub pitch: f32,
    /// rad/s.
    pub yaw_rate: f32,
    /// m above ground.
    pub z_distance: f32,
}

impl ZDistance {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        let [roll, pitch, rate, z] = read_four(r)?;
        Ok(ZDistance {
            roll: units::deg_to_rad(roll),
            pitch: units::deg_to_rad(pitch),
            yaw_rate: units::deg_to_rad(rate),
            z_distance: z,
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        write_four(
            w,
            setpoint_type::Z_DISTANCE,
            [
                (units::rad_to_deg(self.roll), "roll"),
                (units::rad_to_deg(self.pitch), "pitch"),
                (units::rad_to_deg(self.yaw_rate), "yaw_rate"),
                (self.z_distance, "z_distance"),
            ],
        )
    }
}

/// Type 10: body-frame horizontal velocity with absolute height.
/// Wire: `f32 vx, vy` (m/s, body frame), `f32 yawrate` (deg/s), `f32 z` (m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Hover {
    /// m/s, body frame (x forward, y left).
    pub velocity: [f32; 2],
    /// rad/s.
    pub yaw_rate: f32,
    /// m above ground.
    pub z_distance: f32,
}

impl Hover {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        let [vx, vy, rate, z] = read_four(r)?;
        Ok(Hover {
            velocity: [vx, vy],
            yaw_rate: units::deg_to_rad(rate),
            z_distance: z,
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        write_four(
            w,
            setpoint_type::HOVER,
            [
                (self.velocity[0], "velocity"),
                (self.velocity[1], "velocity"),
                (units::rad_to_deg(self.yaw_rate), "yaw_rate"),
                (self.z_distance, "z_distance"),
            ],
        )
    }
}

/// Type 11: manual attitude/thrust. Wire: `f32 roll, pitch` (deg), `f32 yawrate` (deg/s),
/// `u16 thrust` (raw PWM scale), `u8` rate mode (roll/pitch are rates when set). cflib's
/// `send_setpoint_manual` negates its pitch argument; [`Manual::pitch`] is the value as the
/// firmware reads it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Manual {
    /// rad (or rad/s in rate mode).
    pub roll: f32,
    /// rad (or rad/s in rate mode).
    pub pitch: f32,
    /// rad/s.
    pub yaw_rate: f32,
    /// Raw thrust, 0..=65535.
    pub thrust: u16,
    /// Roll and pitch are rates (rad/s) instead of angles.
    pub rate_mode: bool,
}

impl Manual {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        use field::manual as f;
        r.expect_len(f::LEN)?;
        Ok(Manual {
            roll: units::deg_to_rad(r.f32_at(f::ROLL)?),
            pitch: units::deg_to_rad(r.f32_at(f::PITCH)?),
            yaw_rate: units::deg_to_rad(r.f32_at(f::YAW_RATE)?),
            thrust: r.u16_at(f::THRUST)?,
            rate_mode: r.bool_at(f::RATE_MODE)?,
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        use field::manual as f;
        w.u8_at(field::TYPE, setpoint_type::MANUAL);
        w.f32_at(f::ROLL, units::rad_to_deg(self.roll), "roll")?;
        w.f32_at(f::PITCH, units::rad_to_deg(self.pitch), "pitch")?;
        w.f32_at(f::YAW_RATE, units::rad_to_deg(self.yaw_rate), "yaw_rate")?;
        w.u16_at(f::THRUST, self.thrust);
        w.bool_at(f::RATE_MODE, self.rate_mode);
        Ok(())
    }
}

/// Type 6: full state in SI units. Emitted with [`Quantization::RoundSaturate`] and the
/// firmware-exact `f32` quaternion compression; use [`FullStateWire`] for other choices.
///
/// Range on the wire: ±32.767 m, m/s, m/s², rad/s; larger values saturate.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct FullState {
    /// m.
    pub position: [f32; 3],
    /// m/s.
    pub velocity: [f32; 3],
    /// m/s².
    pub acceleration: [f32; 3],
    /// Attitude `[x, y, z, w]`; normalised before compression, must not be zero.
    pub quaternion: [f32; 4],
    /// Body rates roll, pitch, yaw in rad/s (the wire carries mrad/s).
    pub angular_rate: [f32; 3],
}

impl Default for FullState {
    fn default() -> Self {
        FullState {
            position: [0.0; 3],
            velocity: [0.0; 3],
            acceleration: [0.0; 3],
            quaternion: [0.0, 0.0, 0.0, 1.0],
            angular_rate: [0.0; 3],
        }
    }
}

impl FullState {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        Ok(FullStateWire::read(r)?.to_si())
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        FullStateWire::from_si(self, Quantization::RoundSaturate)?.write(w);
        Ok(())
    }
}

/// The full-state setpoint exactly as on the wire (29-byte payload).
///
/// | payload offset | type | field |
/// |---|---|---|
/// | 0 | u8 | type = 6 |
/// | 1, 3, 5 | i16 | x, y, z (mm) |
/// | 7, 9, 11 | i16 | vx, vy, vz (mm/s) |
/// | 13, 15, 17 | i16 | ax, ay, az (mm/s²) |
/// | 19 | u32 | compressed quaternion |
/// | 23, 25, 27 | i16 | roll, pitch, yaw rate (mrad/s) |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FullStateWire {
    /// Position (mm).
    pub position_mm: [i16; 3],
    /// Velocity (mm/s).
    pub velocity_mm_s: [i16; 3],
    /// Acceleration (mm/s²).
    pub acceleration_mm_s2: [i16; 3],
    /// Compressed attitude quaternion (see [`quaternion`]).
    pub quaternion: u32,
    /// Body rates roll, pitch, yaw (mrad/s).
    pub angular_rate_mrad_s: [i16; 3],
}

const FULL_STATE: &str = "full_state";

impl FullStateWire {
    /// Quantises an SI full state (`f32` quaternion compression, firmware-exact).
    pub fn from_si(s: &FullState, q: Quantization) -> Result<FullStateWire, EmitError> {
        let quaternion = quaternion::compress(s.quaternion).ok_or(EmitError::InvalidValue {
            kind: FULL_STATE,
            field: "quaternion",
        })?;
        Self::quantise(
            units::widen3(s.position),
            units::widen3(s.velocity),
            units::widen3(s.acceleration),
            quaternion,
            units::widen3(s.angular_rate),
            q,
        )
    }

    /// Quantises `f64` inputs as cflib's `send_full_state_setpoint(pos, vel, acc,
    /// orientation, rollrate, pitchrate, yawrate)` does when `q` is
    /// [`Quantization::CflibCompatible`] (with `f64` cflib quaternion compression); rates in
    /// rad/s.
    pub fn from_si_f64(
        position: [f64; 3],
        velocity: [f64; 3],
        acceleration: [f64; 3],
        quaternion_xyzw: [f64; 4],
        angular_rate: [f64; 3],
        q: Quantization,
    ) -> Result<FullStateWire, EmitError> {
        let quaternion =
            quaternion::compress_f64(quaternion_xyzw).ok_or(EmitError::InvalidValue {
                kind: FULL_STATE,
                field: "quaternion",
            })?;
        Self::quantise(
            position,
            velocity,
            acceleration,
            quaternion,
            angular_rate,
            q,
        )
    }

    fn quantise(
        position: [f64; 3],
        velocity: [f64; 3],
        acceleration: [f64; 3],
        quaternion: u32,
        angular_rate: [f64; 3],
        q: Quantization,
    ) -> Result<FullStateWire, EmitError> {
        Ok(FullStateWire {
            position_mm: units::milli_i16x3(position, q, FULL_STATE, "position")?,
            velocity_mm_s: units::milli_i16x3(velocity, q, FULL_STATE, "velocity")?,
            acceleration_mm_s2: units::milli_i16x3(acceleration, q, FULL_STATE, "acceleration")?,
            quaternion,
            angular_rate_mrad_s: units::milli_i16x3(angular_rate, q, FULL_STATE, "angular_rate")?,
        })
    }

    /// Back to SI: thousandths divided by 1000, quaternion decompressed as the firmware does.
    pub fn to_si(&self) -> FullState {
        FullState {
            position: units::from_milli_x3(self.position_mm),
            velocity: units::from_milli_x3(self.velocity_mm_s),
            acceleration: units::from_milli_x3(self.acceleration_mm_s2),
            quaternion: quaternion::decompress(self.quaternion),
            angular_rate: units::from_milli_x3(self.angular_rate_mrad_s),
        }
    }

    /// Parses a setpoint-channel payload (type byte included) that must be a full state.
    pub fn parse_payload(payload: &[u8]) -> Result<FullStateWire, ParseError> {
        let r = Reader::new(payload, FULL_STATE);
        let ty = r.u8_at(field::TYPE)?;
        if ty != setpoint_type::FULL_STATE {
            return Err(r.invalid("type", field::TYPE));
        }
        Self::read(&r)
    }

    /// Writes the radio bytes (header `0x7C` + 29-byte payload) into `buf`.
    pub fn emit(&self, buf: &mut [u8]) -> Result<usize, EmitError> {
        let mut w = Writer::new(FULL_STATE);
        self.write(&mut w);
        super::codec::copy_out(super::header_byte(7, SETPOINT_CHANNEL), w.finish()?, buf)
    }

    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        use field::full_state as f;
        r.expect_len(f::LEN)?;
        Ok(FullStateWire {
            position_mm: r.i16x3_at(f::POSITION)?,
            velocity_mm_s: r.i16x3_at(f::VELOCITY)?,
            acceleration_mm_s2: r.i16x3_at(f::ACCELERATION)?,
            quaternion: r.u32_at(f::QUATERNION)?,
            angular_rate_mrad_s: r.i16x3_at(f::ANGULAR_RATE)?,
        })
    }

    pub(crate) fn write(&self, w: &mut Writer) {
        use field::full_state as f;
        w.u8_at(field::TYPE, setpoint_type::FULL_STATE);
        w.i16x3_at(f::POSITION, self.position_mm);
        w.i16x3_at(f::VELOCITY, self.velocity_mm_s);
        w.i16x3_at(f::ACCELERATION, self.acceleration_mm_s2);
        w.u32_at(f::QUATERNION, self.quaternion);
        w.i16x3_at(f::ANGULAR_RATE, self.angular_rate_mrad_s);
    }
}

/// Channel 1 type 0: hand control back to the high-level commander. Wire: `u32
/// remain_valid_ms` (ignored by current firmware). Follow it with an HL command at once:
/// after the hand-off the HL commander feeds motors-off setpoints until it gets one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct NotifySetpointStop {
    /// How long the last streamed setpoint stays valid (ms).
    pub remain_valid_ms: u32,
}

impl NotifySetpointStop {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        r.expect_len(field::notify::LEN)?;
        Ok(NotifySetpointStop {
            remain_valid_ms: r.u32_at(field::notify::REMAIN_VALID_MS)?,
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        w.u8_at(field::TYPE, meta_type::NOTIFY_SETPOINT_STOP);
        w.u32_at(field::notify::REMAIN_VALID_MS, self.remain_valid_ms);
        Ok(())
    }
}
