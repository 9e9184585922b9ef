//! What the station sends and what it understands back, in station vocabulary.
//!
//! Contract: the flight logic speaks [`Intent`]s (what to tell a drone) and [`Answer`]s (what
//! a drone said); `station::packets` is the only place that turns them into CRTP radio bytes
//! and back, through `firmware_protocol::wire`. Keeping the vocabulary small keeps the
//! flight logic testable without bytes.

use firmware_protocol::wire::UplinkKind;
use serde::{Deserialize, Serialize};

use crate::model::FullStateSetpoint;
use crate::station::scheduler::PoseItem;

/// One packet's meaning, host → drone.
#[derive(Debug, Clone, PartialEq)]
pub enum Intent {
    /// Platform 13:1 `[0]`: ask the CRTP protocol version.
    VersionQuery,
    /// Param misc 2:3 set-by-name of a `u8` parameter.
    ParamSetU8 {
        group: &'static str,
        name: &'static str,
        value: u8,
    },
    /// Supervisor 9:1 arm (`true`) / disarm (`false`).
    Arm(bool),
    /// Supervisor 9:1 emergency stop (latching until reboot).
    EmergencyStop,
    /// Supervisor 9:1 emergency-stop watchdog keep-alive.
    EstopKeepAlive,
    /// Supervisor 9:0 `[0x0C]`: ask for the supervisor state bitfield.
    SupervisorQuery,
    /// Generic setpoint 7:0 type 0: the stop setpoint (motors off, at streaming priority).
    StopSetpoint,
    /// High-level takeoff 2 to an absolute height, m, over `duration_s`.
    Takeoff {
        height: f32,
        yaw: f32,
        duration_s: f32,
    },
    /// High-level land 2 to an absolute height, m, over `duration_s`.
    Land {
        height: f32,
        yaw: f32,
        duration_s: f32,
    },
    /// High-level stop (planner idle: motors off).
    HlStop,
    /// High-level go-to 2, absolute: fly to `position`, m, turning to `yaw`, rad, in
    /// `duration_s`; `linear` flies the straight line at constant speed.
    GoTo {
        position: crate::model::Vec3,
        yaw: f32,
        duration_s: f32,
        linear: bool,
    },
    /// Generic setpoint meta 7:1: notify setpoints stop (hand over to the HL commander).
    NotifySetpointStop,
    /// Generic setpoint 7:0 type 6.
    FullState(FullStateSetpoint),
    /// Localization 6:1 type 9: up to two packed external poses.
    PackedPoses(Vec<PoseItem>),
    /// A null packet (`FF`): polls the drone for queued downlink data.
    Poll,
    /// Memory 4:0 `[1]`: ask how many memories the drone lists.
    MemoryCount,
    /// Memory 4:0 `[2, id]`: ask the type and size of memory `id` (below the count).
    MemoryInfo { id: u8 },
}

impl Intent {
    /// The wire kind of the packet this intent becomes (the one vocabulary of packet kinds,
    /// `firmware_protocol::wire::UplinkKind`, used in the recording and the scheduler stats).
    pub fn kind(&self) -> UplinkKind {
        match self {
            Intent::VersionQuery => UplinkKind::ProtocolVersionQuery,
            Intent::ParamSetU8 { .. } => UplinkKind::ParamSetByName,
            Intent::Arm(_) => UplinkKind::Arm,
            Intent::EmergencyStop => UplinkKind::EmergencyStop,
            Intent::EstopKeepAlive => UplinkKind::EmergencyStopWatchdog,
            Intent::SupervisorQuery => UplinkKind::SupervisorQuery,
            Intent::StopSetpoint => UplinkKind::Stop,
            Intent::Takeoff { .. } => UplinkKind::Takeoff,
            Intent::Land { .. } => UplinkKind::Land,
            Intent::HlStop => UplinkKind::HlStop,
            Intent::GoTo { .. } => UplinkKind::GoTo,
            Intent::NotifySetpointStop => UplinkKind::NotifySetpointStop,
            Intent::FullState(_) => UplinkKind::FullState,
            Intent::PackedPoses(_) => UplinkKind::ExtPosePacked,
            Intent::Poll => UplinkKind::Null,
            Intent::MemoryCount => UplinkKind::MemoryCountQuery,
            Intent::MemoryInfo { .. } => UplinkKind::MemoryInfoQuery,
        }
    }
}

/// Supervisor state bits the station reads (firmware `supervisor.info` layout).
pub mod supervisor_bits {
    pub const CAN_FLY: u16 = 1 << 3;
    pub const IS_FLYING: u16 = 1 << 4;
    pub const IS_LOCKED: u16 = 1 << 6;
}

/// What a drone said, drone → host.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "answer", rename_all = "snake_case")]
pub enum Answer {
    ProtocolVersion {
        version: u8,
    },
    ParamSet {
        group: String,
        name: String,
        /// 0 = ok, else an errno (2 not found, 13 read-only, 22 wrong type).
        error: u8,
    },
    Arm {
        success: bool,
        armed: bool,
    },
    HighLevel {
        command: u8,
        errno: u8,
    },
    /// The supervisor state bitfield (answer to [`Intent::SupervisorQuery`]).
    Supervisor {
        bits: u16,
    },
    /// How many memories the drone lists (answer to [`Intent::MemoryCount`]).
    MemoryCount {
        count: u8,
    },
    /// One memory of the drone's list (answer to [`Intent::MemoryInfo`]).
    MemoryInfo {
        id: u8,
        /// The firmware's memory type (0x12: the trajectory memory).
        memory_type: u8,
        /// Bytes.
        size: u32,
    },
    /// A memory write the drone refused (status non-zero: EIO past the memory's end or to
    /// a memory that cannot take it). Accepted writes decode as [`Answer::Other`].
    MemoryWriteRefused {
        memory_id: u8,
        address: u32,
        status: u8,
    },
    /// Something valid the station does not act on.
    Other {
        kind: String,
    },
    /// Bytes the decoder refused.
    Malformed {
        error: String,
    },
}

impl Answer {
    /// A supervisor state that says the motors are stopped: locked, or neither flying nor
    /// able to fly. `None` for any other answer.
    pub fn motors_stopped(&self) -> Option<bool> {
        match self {
            Answer::Supervisor { bits } => {
                let locked = bits & supervisor_bits::IS_LOCKED != 0;
                let flying = bits & supervisor_bits::IS_FLYING != 0;
                let can_fly = bits & supervisor_bits::CAN_FLY != 0;
                Some(locked || (!flying && !can_fly))
            }
            _ => None,
        }
    }
}
