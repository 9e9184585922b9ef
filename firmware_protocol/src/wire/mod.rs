//! CRTP packets, one module per port, and the typed [`Uplink`] / [`Downlink`] API.
//!
//! Radio bytes = one header byte + at most [`MAX_PAYLOAD`] payload bytes, all multi-byte
//! fields little-endian, all structs packed. Module map (firmware protocol version 12):
//!
//! | module | port | contents |
//! |---|---|---|
//! | [`header`] | all | port / channel / link bits, null packet |
//! | [`setpoint`] | 7 | stop, velocity world, z-distance, hover, full state, position, manual; notify-setpoint-stop |
//! | [`legacy_setpoint`] | 3 | roll/pitch/yaw-rate/thrust |
//! | [`localization`] | 6 | external position / pose, packed pose (≤ 2) and position (≤ 4), legacy e-stop |
//! | [`supervisor`] | 9 | arm, recover, e-stop, e-stop watchdog, info queries and state bitfield |
//! | [`platform`] | 13, 15 | protocol version, legacy arm, user notification, link source |
//! | [`hl_commander`] | 8 | takeoff, land, stop, go-to, trajectories, group mask, answers |
//! | [`param`], [`toc`] | 2 | TOC v2, read / write by id, set by name |
//! | [`log`], [`toc`] | 5 | TOC v2, block control, data decoded against a layout |
//! | [`memory`] | 4 | memory writes and their answers |
//! | [`trajectory_memory`] | – | the HL commander's trajectory memory: piece layout |
//! | [`quaternion`] | – | compressed quaternions bit-exact with the firmware |
//!
//! Parsing never panics: every problem is a [`ParseError`] naming the packet kind and the
//! radio-byte offset. Emitting never wraps: fixed-point values saturate (or are refused in
//! cflib mode), NaN/∞ and oversize lists are [`EmitError`]s, and nothing is written to the
//! output buffer on error.
//!
//! ```
//! use firmware_protocol::wire::{Header, Port, Uplink, UplinkKind};
//!
//! let packet = Uplink::parse(&[0x9D, 0x03]).unwrap();
//! assert_eq!(packet, Uplink::EmergencyStop);
//! assert_eq!(packet.packet_kind(), UplinkKind::EmergencyStop);
//! assert_eq!((packet.port(), packet.channel()), (9, 1));
//! assert_eq!(Header::from_byte(0x9D).port, Port::Supervisor);
//! ```

pub mod downlink;
pub mod error;
pub mod header;
pub mod hl_commander;
#[cfg(feature = "serde")]
pub mod json;
pub mod kind;
pub mod legacy_setpoint;
pub mod localization;
pub mod log;
pub mod memory;
pub mod param;
pub mod platform;
pub mod quaternion;
pub mod setpoint;
pub mod supervisor;
pub mod toc;
pub mod trajectory_memory;
pub mod units;
pub mod uplink;

mod codec;

pub use downlink::{Downlink, DownlinkKind};
pub use error::{EmitError, ParseError};
pub use header::{header_byte, is_null_header, Header, Port};
pub use hl_commander::{DefineTrajectory, GoTo, HlAnswer, StartTrajectory, TakeoffLand};
pub use kind::UnknownKind;
pub use legacy_setpoint::Rpyt;
pub use localization::{
    ExtPose, ExtPosePacked, ExtPosition, ExtPositionPacked, PackedPose, PackedPosition,
};
pub use log::{
    LogBlockVariables, LogControlAnswer, LogData, LogStartBlock, LogStartBlockLegacy, LogTocInfo,
    LogType, LogValue, LogVariable,
};
pub use memory::{MemoryInfo, MemoryWrite, MemoryWriteAnswer};
pub use param::{
    ParamRead, ParamReadAnswer, ParamSetByName, ParamSetByNameAnswer, ParamTocInfo, ParamType,
    ParamTypeCode, ParamValue, ParamWrite,
};
pub use platform::{ProtocolVersion, UserNotification};
pub use setpoint::{
    FullState, FullStateWire, Hover, Manual, NotifySetpointStop, Position, VelocityWorld, ZDistance,
};
pub use supervisor::{Arm, ArmAnswer, InfoAnswer, RecoverAnswer, SupervisorQuery, SupervisorState};
pub use toc::TocItem;
pub use trajectory_memory::TrajectoryPiece;
pub use units::Quantization;
pub use uplink::{Uplink, UplinkKind};

/// Largest CRTP payload (firmware `CRTP_MAX_DATA_SIZE`, cflib `MAX_DATA_SIZE`).
pub const MAX_PAYLOAD: usize = 30;
/// Largest radio packet: header + payload.
pub const MAX_PACKET: usize = 1 + MAX_PAYLOAD;
/// The CRTP protocol version of the firmware this codec follows.
pub const PROTOCOL_VERSION: u32 = 12;
