//! [`Uplink`]: every host → drone packet this codec knows, with dispatch on port, channel
//! and command byte.

use super::codec::{self, Reader, Writer};
use super::header::{header_byte, is_null_header, NULL_HEADER};
use super::hl_commander::{self as hl, DefineTrajectory, GoTo, StartTrajectory, TakeoffLand};
use super::kind::packet_table;
use super::legacy_setpoint::{self, Rpyt};
use super::localization::{self as loc, ExtPose, ExtPosePacked, ExtPosition, ExtPositionPacked};
use super::log::{self, LogBlockVariables, LogStartBlock, LogStartBlockLegacy};
use super::memory::{self as mem, MemoryWrite};
use super::param::{self, ParamRead, ParamSetByName, ParamWrite};
use super::platform::{self, UserNotification};
use super::setpoint::{
    self as sp, FullState, Hover, Manual, NotifySetpointStop, Position, Stop, VelocityWorld,
    ZDistance,
};
use super::supervisor::{self as sup, Arm, SupervisorQuery};
use super::toc;
use super::{EmitError, ParseError, MAX_PAYLOAD};

use alloc::vec::Vec;

packet_table! {
    /// A host → drone CRTP packet. SI units throughout (see the port modules for the wire
    /// units and firmware rules).
    pub enum Uplink;
    /// The kind of an [`Uplink`] packet; [`UplinkKind::as_str`] is its kind name.
    pub enum UplinkKind;
    direction = "uplink";
    {
        /// Null packet `0xFF` (poll); carries no CRTP data.
        Null => "null",

        // Generic setpoint, port 7 channel 0.
        /// Type 0: stop the motors (the drone falls).
        Stop => "stop",
        /// Type 8: world-frame velocity and yaw rate.
        VelocityWorld(VelocityWorld) => "velocity_world",
        /// Type 1 (protocol <= 8): yaw rate negated on the wire, same meaning as type 8.
        VelocityWorldLegacy(VelocityWorld) => "velocity_world_legacy",
        /// Type 9: roll, pitch, yaw rate and height.
        ZDistance(ZDistance) => "z_distance",
        /// Type 10: body-frame velocity, yaw rate and height.
        Hover(Hover) => "hover",
        /// Type 6: position, velocity, acceleration, attitude and body rates.
        FullState(FullState) => "full_state",
        /// Type 7: world position and yaw.
        Position(Position) => "position",
        /// Type 11: roll, pitch, yaw rate and raw thrust.
        Manual(Manual) => "manual",
        /// Legacy port 3 roll/pitch/yaw-rate/thrust.
        Rpyt(Rpyt) => "rpyt",
        /// Port 7 channel 1: hand back from streamed setpoints to the high-level commander.
        NotifySetpointStop(NotifySetpointStop) => "notify_setpoint_stop",

        // Localization, port 6.
        /// Channel 0: one measured position for the drone that receives it.
        ExtPosition(ExtPosition) => "ext_position",
        /// Channel 1 type 8: one measured pose for the drone that receives it.
        ExtPose(ExtPose) => "ext_pose",
        /// Channel 1 type 9: broadcast poses of up to two drones.
        ExtPosePacked(ExtPosePacked) => "ext_pose_packed",
        /// Channel 2: broadcast positions of up to four drones.
        ExtPositionPacked(ExtPositionPacked) => "ext_position_packed",
        /// Port 6 type 3 (deprecated; forwarded to the supervisor; latching).
        EmergencyStopLegacy => "emergency_stop_legacy",
        /// Port 6 type 4 (deprecated; forwarded to the supervisor).
        EmergencyStopWatchdogLegacy => "emergency_stop_watchdog_legacy",

        // Supervisor, port 9.
        /// Command 1: arm or disarm.
        Arm(Arm) => "arm",
        /// Command 2: recover from a crash or tumble.
        Recover => "recover",
        /// Command 3. Latching: the drone is locked until reboot.
        EmergencyStop => "emergency_stop",
        /// Command 4. Keep-alive; once sent, repeat at least every 1000 ms or the drone
        /// e-stops.
        EmergencyStopWatchdog => "emergency_stop_watchdog",
        /// Channel 0: ask one supervisor flag or the whole state bitfield.
        SupervisorQuery(
            #[cfg_attr(feature = "serde", serde(with = "super::json::query_field"))]
            SupervisorQuery
        ) => "supervisor_query",

        // Platform, port 13, and link source, port 15.
        /// 13:0 cmd 1 (deprecated: use [`Uplink::Arm`] for protocol >= 12).
        PlatformArm(Arm) => "platform_arm",
        /// 13:0 cmd 3: let the drone signal success or failure to the user.
        UserNotification(UserNotification) => "user_notification",
        /// 13:1 cmd 0: ask the CRTP protocol version.
        ProtocolVersionQuery => "protocol_version_query",
        /// 15:1: ask which link the drone listens on.
        LinkSourceRequest => "link_source_request",

        // High-level commander, port 8.
        /// Command 7: take off to a height.
        Takeoff(TakeoffLand) => "takeoff",
        /// Command 8: land to a height.
        Land(TakeoffLand) => "land",
        /// Command 3: stop the drones of a group (they fall).
        HlStop {
            /// Group bit mask; 0 means every drone.
            group_mask: u8,
        } => "hl_stop",
        /// Command 12: fly to a position.
        GoTo(GoTo) => "go_to",
        /// Command 4 (protocol < 8); `linear` must be false.
        GoToLegacy(GoTo) => "go_to_legacy",
        /// Command 13: start a stored trajectory.
        StartTrajectory(StartTrajectory) => "start_trajectory",
        /// Command 6: tell the drone where a trajectory is stored.
        DefineTrajectory(DefineTrajectory) => "define_trajectory",
        /// Command 0: set the drone's group membership.
        SetGroupMask {
            /// Group bit mask the drone belongs to.
            group_mask: u8,
        } => "set_group_mask",

        // Memory, port 4.
        /// Write channel: bytes into a memory (e.g. the trajectory memory).
        MemoryWrite(MemoryWrite) => "memory_write",
        /// Info channel, command 1: ask how many memories the drone lists.
        MemoryCountQuery => "memory_count_query",
        /// Info channel, command 2: ask the type, size and serial of one memory.
        MemoryInfoQuery {
            /// The memory asked about, below the count.
            memory_id: u8,
        } => "memory_info_query",

        // Param, port 2.
        /// TOC channel, get info v2: count and CRC of the param TOC.
        ParamTocInfoRequest => "param_toc_info_request",
        /// TOC channel, get item v2.
        ParamTocItemRequest {
            /// TOC index asked for.
            id: u16,
        } => "param_toc_item_request",
        /// Read channel: read one param by TOC id.
        ParamRead(ParamRead) => "param_read",
        /// Write channel: write one param by TOC id.
        ParamWrite(ParamWrite) => "param_write",
        /// Misc channel: set a param by group and name.
        ParamSetByName(ParamSetByName) => "param_set_by_name",

        // Log, port 5.
        /// TOC channel, get info v2: count, CRC and limits of the log TOC.
        LogTocInfoRequest => "log_toc_info_request",
        /// TOC channel, get item v2.
        LogTocItemRequest {
            /// TOC index asked for.
            id: u16,
        } => "log_toc_item_request",
        /// Control channel: create a log block.
        LogCreateBlock(LogBlockVariables) => "log_create_block",
        /// Control channel: add variables to a log block.
        LogAppendBlock(LogBlockVariables) => "log_append_block",
        /// Control channel: start a block with a period in milliseconds.
        LogStartBlock(LogStartBlock) => "log_start_block",
        /// Control channel: start a block with a period in units of 10 ms.
        LogStartBlockLegacy(LogStartBlockLegacy) => "log_start_block_legacy",
        /// Control channel: stop a block.
        LogStopBlock {
            /// Block to stop.
            block_id: u8,
        } => "log_stop_block",
        /// Control channel: delete a block.
        LogDeleteBlock {
            /// Block to delete.
            block_id: u8,
        } => "log_delete_block",
        /// Control channel: delete every block.
        LogReset => "log_reset",
    }
}

/// Port numbers used in the dispatch tables.
mod port {
    pub const LEGACY_SETPOINT: u8 = 3;
    pub const PARAM: u8 = 2;
    pub const LOG: u8 = 5;
    pub const LOCALIZATION: u8 = 6;
    pub const SETPOINT: u8 = 7;
    pub const HL: u8 = 8;
    pub const SUPERVISOR: u8 = 9;
    pub const PLATFORM: u8 = 13;
    pub const LINK: u8 = 15;
}

/// Reads the command/type byte at payload offset 0.
pub(crate) fn command_byte(r: &Reader) -> Result<u8, ParseError> {
    r.u8_at(0)
}

pub(crate) fn unknown(port: u8, channel: u8, value: u8) -> ParseError {
    ParseError::UnknownCommand {
        port,
        channel,
        offset: 1,
        value,
    }
}

impl Uplink {
    /// Parses radio bytes (header byte + payload). The link bits (3–2) of the header are
    /// ignored, as the firmware does.
    pub fn parse(radio_bytes: &[u8]) -> Result<Uplink, ParseError> {
        let (&h, payload) = radio_bytes.split_first().ok_or(ParseError::Empty)?;
        if payload.len() > MAX_PAYLOAD {
            return Err(ParseError::PayloadTooLong { len: payload.len() });
        }
        if is_null_header(h) {
            return if payload.is_empty() {
                Ok(Uplink::Null)
            } else {
                Err(ParseError::LinkControl { offset: 1 })
            };
        }
        let (p, ch) = (h >> 4, h & 0x03);
        match (p, ch) {
            (port::SETPOINT, sp::SETPOINT_CHANNEL) => Self::parse_setpoint(payload),
            (port::SETPOINT, sp::META_CHANNEL) => {
                let r = Reader::new(payload, "setpoint_meta");
                match command_byte(&r)? {
                    sp::meta_type::NOTIFY_SETPOINT_STOP => {
                        Ok(Uplink::NotifySetpointStop(NotifySetpointStop::read(
                            &r.with_kind(UplinkKind::NotifySetpointStop.as_str()),
                        )?))
                    }
                    other => Err(unknown(p, ch, other)),
                }
            }
            (port::LOCALIZATION, loc::EXT_POSITION_CHANNEL) => Ok(Uplink::ExtPosition(
                ExtPosition::read(&Reader::new(payload, UplinkKind::ExtPosition.as_str()))?,
            )),
            (port::LOCALIZATION, loc::GENERIC_CHANNEL) => {
                let r = Reader::new(payload, "localization");
                match command_byte(&r)? {
                    loc::generic_type::EXT_POSE => Ok(Uplink::ExtPose(ExtPose::read(
                        &r.with_kind(UplinkKind::ExtPose.as_str()),
                    )?)),
                    loc::generic_type::EXT_POSE_PACKED => Ok(Uplink::ExtPosePacked(
                        ExtPosePacked::read(&r.with_kind(UplinkKind::ExtPosePacked.as_str()))?,
                    )),
                    loc::generic_type::EMERGENCY_STOP => {
                        platform::read_single(
                            &r.with_kind(UplinkKind::EmergencyStopLegacy.as_str()),
                        )?;
                        Ok(Uplink::EmergencyStopLegacy)
                    }
                    loc::generic_type::EMERGENCY_STOP_WATCHDOG => {
                        platform::read_single(
                            &r.with_kind(UplinkKind::EmergencyStopWatchdogLegacy.as_str()),
                        )?;
                        Ok(Uplink::EmergencyStopWatchdogLegacy)
                    }
                    other => Err(unknown(p, ch, other)),
                }
            }
            (port::LOCALIZATION, loc::EXT_POSITION_PACKED_CHANNEL) => {
                Ok(Uplink::ExtPositionPacked(ExtPositionPacked::read(
                    &Reader::new(payload, UplinkKind::ExtPositionPacked.as_str()),
                )?))
            }
            (port::SUPERVISOR, sup::COMMAND_CHANNEL) => {
                let r = Reader::new(payload, "supervisor");
                match command_byte(&r)? {
                    sup::command::ARM => Ok(Uplink::Arm(Arm::read(
                        &r.with_kind(UplinkKind::Arm.as_str()),
                    )?)),
                    sup::command::RECOVER => {
                        platform::read_single(&r.with_kind(UplinkKind::Recover.as_str()))?;
                        Ok(Uplink::Recover)
                    }
                    sup::command::EMERGENCY_STOP => {
                        platform::read_single(&r.with_kind(UplinkKind::EmergencyStop.as_str()))?;
                        Ok(Uplink::EmergencyStop)
                    }
                    sup::command::EMERGENCY_STOP_WATCHDOG => {
                        platform::read_single(
                            &r.with_kind(UplinkKind::EmergencyStopWatchdog.as_str()),
                        )?;
                        Ok(Uplink::EmergencyStopWatchdog)
                    }
                    other => Err(unknown(p, ch, other)),
                }
            }
            (port::SUPERVISOR, sup::INFO_CHANNEL) => {
                let r = Reader::new(payload, UplinkKind::SupervisorQuery.as_str());
                let q = command_byte(&r)?;
                platform::read_single(&r)?;
                Ok(Uplink::SupervisorQuery(SupervisorQuery::from_byte(q)))
            }
            (port::PLATFORM, platform::COMMAND_CHANNEL) => {
                let r = Reader::new(payload, "platform");
                match command_byte(&r)? {
                    platform::command::ARM => Ok(Uplink::PlatformArm(Arm::read(
                        &r.with_kind(UplinkKind::PlatformArm.as_str()),
                    )?)),
                    platform::command::USER_NOTIFICATION => {
                        let success = platform::read_flag(
                            &r.with_kind(UplinkKind::UserNotification.as_str()),
                        )?;
                        Ok(Uplink::UserNotification(UserNotification { success }))
                    }
                    other => Err(unknown(p, ch, other)),
                }
            }
            (port::PLATFORM, platform::VERSION_CHANNEL) => {
                let r = Reader::new(payload, UplinkKind::ProtocolVersionQuery.as_str());
                match command_byte(&r)? {
                    platform::version_query::PROTOCOL_VERSION => {
                        platform::read_single(&r)?;
                        Ok(Uplink::ProtocolVersionQuery)
                    }
                    other => Err(unknown(p, ch, other)),
                }
            }
            (port::LINK, platform::LINK_SOURCE_CHANNEL) => {
                let r = Reader::new(payload, UplinkKind::LinkSourceRequest.as_str());
                match command_byte(&r)? {
                    0 => {
                        platform::read_single(&r)?;
                        Ok(Uplink::LinkSourceRequest)
                    }
                    other => Err(unknown(p, ch, other)),
                }
            }
            (port::LEGACY_SETPOINT, legacy_setpoint::CHANNEL) => Ok(Uplink::Rpyt(Rpyt::read(
                &Reader::new(payload, UplinkKind::Rpyt.as_str()),
            )?)),
            (port::HL, hl::CHANNEL) => Self::parse_hl(payload),
            (mem::PORT, mem::WRITE_CHANNEL) => Ok(Uplink::MemoryWrite(MemoryWrite::read(
                &mut Reader::new(payload, UplinkKind::MemoryWrite.as_str()),
            )?)),
            (mem::PORT, mem::INFO_CHANNEL) => {
                let r = Reader::new(payload, "memory_info");
                match command_byte(&r)? {
                    mem::MEMORY_COUNT => {
                        platform::read_single(&r.with_kind(UplinkKind::MemoryCountQuery.as_str()))?;
                        Ok(Uplink::MemoryCountQuery)
                    }
                    mem::MEMORY_INFO => {
                        let r = r.with_kind(UplinkKind::MemoryInfoQuery.as_str());
                        r.expect_len(2)?;
                        Ok(Uplink::MemoryInfoQuery {
                            memory_id: r.u8_at(1)?,
                        })
                    }
                    other => Err(unknown(p, ch, other)),
                }
            }
            (port::PARAM, _) => Self::parse_param(ch, payload),
            (port::LOG, _) => Self::parse_log(ch, payload),
            _ => Err(ParseError::UnknownChannel {
                port: p,
                channel: ch,
            }),
        }
    }

    fn parse_setpoint(payload: &[u8]) -> Result<Uplink, ParseError> {
        use sp::setpoint_type as t;
        let r = Reader::new(payload, "setpoint");
        let ty = command_byte(&r)?;
        let r = r.with_kind(match ty {
            t::STOP => UplinkKind::Stop.as_str(),
            t::VELOCITY_WORLD_LEGACY => UplinkKind::VelocityWorldLegacy.as_str(),
            t::FULL_STATE => UplinkKind::FullState.as_str(),
            t::POSITION => UplinkKind::Position.as_str(),
            t::VELOCITY_WORLD => UplinkKind::VelocityWorld.as_str(),
            t::Z_DISTANCE => UplinkKind::ZDistance.as_str(),
            t::HOVER => UplinkKind::Hover.as_str(),
            t::MANUAL => UplinkKind::Manual.as_str(),
            other => return Err(unknown(port::SETPOINT, sp::SETPOINT_CHANNEL, other)),
        });
        Ok(match ty {
            t::STOP => {
                Stop::read(&r)?;
                Uplink::Stop
            }
            t::VELOCITY_WORLD_LEGACY => Uplink::VelocityWorldLegacy(VelocityWorld::read(&r, true)?),
            t::FULL_STATE => Uplink::FullState(FullState::read(&r)?),
            t::POSITION => Uplink::Position(Position::read(&r)?),
            t::VELOCITY_WORLD => Uplink::VelocityWorld(VelocityWorld::read(&r, false)?),
            t::Z_DISTANCE => Uplink::ZDistance(ZDistance::read(&r)?),
            t::HOVER => Uplink::Hover(Hover::read(&r)?),
            _ => Uplink::Manual(Manual::read(&r)?),
        })
    }

    fn parse_hl(payload: &[u8]) -> Result<Uplink, ParseError> {
        use hl::command as c;
        let r = Reader::new(payload, "high_level_commander");
        Ok(match command_byte(&r)? {
            c::TAKEOFF_2 => Uplink::Takeoff(TakeoffLand::read(
                &r.with_kind(UplinkKind::Takeoff.as_str()),
            )?),
            c::LAND_2 => Uplink::Land(TakeoffLand::read(&r.with_kind(UplinkKind::Land.as_str()))?),
            c::STOP => Uplink::HlStop {
                group_mask: hl::read_mask(&r.with_kind(UplinkKind::HlStop.as_str()))?,
            },
            c::GO_TO_2 => Uplink::GoTo(GoTo::read(&r.with_kind(UplinkKind::GoTo.as_str()))?),
            c::GO_TO_LEGACY => Uplink::GoToLegacy(GoTo::read_legacy(
                &r.with_kind(UplinkKind::GoToLegacy.as_str()),
            )?),
            c::START_TRAJECTORY_2 => Uplink::StartTrajectory(StartTrajectory::read(
                &r.with_kind(UplinkKind::StartTrajectory.as_str()),
            )?),
            c::DEFINE_TRAJECTORY => Uplink::DefineTrajectory(DefineTrajectory::read(
                &r.with_kind(UplinkKind::DefineTrajectory.as_str()),
            )?),
            c::SET_GROUP_MASK => Uplink::SetGroupMask {
                group_mask: hl::read_mask(&r.with_kind(UplinkKind::SetGroupMask.as_str()))?,
            },
            other => return Err(unknown(port::HL, hl::CHANNEL, other)),
        })
    }

    fn parse_param(ch: u8, payload: &[u8]) -> Result<Uplink, ParseError> {
        match ch {
            toc::CHANNEL => {
                let r = Reader::new(payload, "param_toc");
                match command_byte(&r)? {
                    toc::command::GET_INFO_V2 => {
                        platform::read_single(
                            &r.with_kind(UplinkKind::ParamTocInfoRequest.as_str()),
                        )?;
                        Ok(Uplink::ParamTocInfoRequest)
                    }
                    toc::command::GET_ITEM_V2 => Ok(Uplink::ParamTocItemRequest {
                        id: toc::read_item_request(
                            &r.with_kind(UplinkKind::ParamTocItemRequest.as_str()),
                        )?,
                    }),
                    other => Err(unknown(port::PARAM, ch, other)),
                }
            }
            param::READ_CHANNEL => {
                let r = Reader::new(payload, UplinkKind::ParamRead.as_str());
                r.expect_len(2)?;
                Ok(Uplink::ParamRead(ParamRead {
                    id: r.u16_at(0..2)?,
                }))
            }
            param::WRITE_CHANNEL => {
                let mut r = Reader::new(payload, UplinkKind::ParamWrite.as_str());
                let (id, value) = param::read_id_and_bytes(&mut r, 0)?;
                Ok(Uplink::ParamWrite(ParamWrite { id, value }))
            }
            _ => {
                let r = Reader::new(payload, "param_misc");
                match command_byte(&r)? {
                    param::misc_command::SET_BY_NAME => {
                        Ok(Uplink::ParamSetByName(ParamSetByName::read(
                            &mut r.with_kind(UplinkKind::ParamSetByName.as_str()),
                        )?))
                    }
                    other => Err(unknown(port::PARAM, ch, other)),
                }
            }
        }
    }

    fn parse_log(ch: u8, payload: &[u8]) -> Result<Uplink, ParseError> {
        use log::command as c;
        match ch {
            toc::CHANNEL => {
                let r = Reader::new(payload, "log_toc");
                match command_byte(&r)? {
                    toc::command::GET_INFO_V2 => {
                        platform::read_single(
                            &r.with_kind(UplinkKind::LogTocInfoRequest.as_str()),
                        )?;
                        Ok(Uplink::LogTocInfoRequest)
                    }
                    toc::command::GET_ITEM_V2 => Ok(Uplink::LogTocItemRequest {
                        id: toc::read_item_request(
                            &r.with_kind(UplinkKind::LogTocItemRequest.as_str()),
                        )?,
                    }),
                    other => Err(unknown(port::LOG, ch, other)),
                }
            }
            log::CONTROL_CHANNEL => {
                let r = Reader::new(payload, "log_control");
                Ok(match command_byte(&r)? {
                    c::CREATE_BLOCK_V2 => Uplink::LogCreateBlock(LogBlockVariables::read(
                        &mut r.with_kind(UplinkKind::LogCreateBlock.as_str()),
                    )?),
                    c::APPEND_BLOCK_V2 => Uplink::LogAppendBlock(LogBlockVariables::read(
                        &mut r.with_kind(UplinkKind::LogAppendBlock.as_str()),
                    )?),
                    c::START_BLOCK_V2 => {
                        let r = r.with_kind(UplinkKind::LogStartBlock.as_str());
                        r.expect_len(4)?;
                        Uplink::LogStartBlock(LogStartBlock {
                            block_id: r.u8_at(1)?,
                            period_ms: r.u16_at(2..4)?,
                        })
                    }
                    c::START_BLOCK_LEGACY => {
                        let r = r.with_kind(UplinkKind::LogStartBlockLegacy.as_str());
                        r.expect_len(3)?;
                        Uplink::LogStartBlockLegacy(LogStartBlockLegacy {
                            block_id: r.u8_at(1)?,
                            period_10ms: r.u8_at(2)?,
                        })
                    }
                    c::STOP_BLOCK => Uplink::LogStopBlock {
                        block_id: log::read_block_id(
                            &r.with_kind(UplinkKind::LogStopBlock.as_str()),
                        )?,
                    },
                    c::DELETE_BLOCK => Uplink::LogDeleteBlock {
                        block_id: log::read_block_id(
                            &r.with_kind(UplinkKind::LogDeleteBlock.as_str()),
                        )?,
                    },
                    c::RESET => {
                        platform::read_single(&r.with_kind(UplinkKind::LogReset.as_str()))?;
                        Uplink::LogReset
                    }
                    other => return Err(unknown(port::LOG, ch, other)),
                })
            }
            _ => Err(ParseError::UnknownChannel {
                port: port::LOG,
                channel: ch,
            }),
        }
    }

    /// `(port, channel)` this packet is sent on.
    pub fn port_channel(&self) -> (u8, u8) {
        use Uplink::*;
        match self {
            Null => (port::LINK, 3),
            Stop
            | VelocityWorld(_)
            | VelocityWorldLegacy(_)
            | ZDistance(_)
            | Hover(_)
            | FullState(_)
            | Position(_)
            | Manual(_) => (port::SETPOINT, sp::SETPOINT_CHANNEL),
            NotifySetpointStop(_) => (port::SETPOINT, sp::META_CHANNEL),
            Rpyt(_) => (port::LEGACY_SETPOINT, legacy_setpoint::CHANNEL),
            ExtPosition(_) => (port::LOCALIZATION, loc::EXT_POSITION_CHANNEL),
            ExtPose(_) | ExtPosePacked(_) | EmergencyStopLegacy | EmergencyStopWatchdogLegacy => {
                (port::LOCALIZATION, loc::GENERIC_CHANNEL)
            }
            ExtPositionPacked(_) => (port::LOCALIZATION, loc::EXT_POSITION_PACKED_CHANNEL),
            Arm(_) | Recover | EmergencyStop | EmergencyStopWatchdog => {
                (port::SUPERVISOR, sup::COMMAND_CHANNEL)
            }
            SupervisorQuery(_) => (port::SUPERVISOR, sup::INFO_CHANNEL),
            PlatformArm(_) | UserNotification(_) => (port::PLATFORM, platform::COMMAND_CHANNEL),
            ProtocolVersionQuery => (port::PLATFORM, platform::VERSION_CHANNEL),
            LinkSourceRequest => (port::LINK, platform::LINK_SOURCE_CHANNEL),
            Takeoff(_)
            | Land(_)
            | HlStop { .. }
            | GoTo(_)
            | GoToLegacy(_)
            | StartTrajectory(_)
            | DefineTrajectory(_)
            | SetGroupMask { .. } => (port::HL, hl::CHANNEL),
            MemoryWrite(_) => (mem::PORT, mem::WRITE_CHANNEL),
            MemoryCountQuery | MemoryInfoQuery { .. } => (mem::PORT, mem::INFO_CHANNEL),
            ParamTocInfoRequest | ParamTocItemRequest { .. } => (port::PARAM, toc::CHANNEL),
            ParamRead(_) => (port::PARAM, param::READ_CHANNEL),
            ParamWrite(_) => (port::PARAM, param::WRITE_CHANNEL),
            ParamSetByName(_) => (port::PARAM, param::MISC_CHANNEL),
            LogTocInfoRequest | LogTocItemRequest { .. } => (port::LOG, toc::CHANNEL),
            LogCreateBlock(_)
            | LogAppendBlock(_)
            | LogStartBlock(_)
            | LogStartBlockLegacy(_)
            | LogStopBlock { .. }
            | LogDeleteBlock { .. }
            | LogReset => (port::LOG, log::CONTROL_CHANNEL),
        }
    }

    /// Port this packet is sent on.
    pub fn port(&self) -> u8 {
        self.port_channel().0
    }

    /// Channel this packet is sent on.
    pub fn channel(&self) -> u8 {
        self.port_channel().1
    }

    /// The header byte as cflib builds it (`0xFF` for the null packet).
    pub fn header(&self) -> u8 {
        match self {
            Uplink::Null => NULL_HEADER,
            _ => {
                let (p, c) = self.port_channel();
                header_byte(p, c)
            }
        }
    }

    /// Writes the radio bytes into `buf` and returns their length. On error nothing is
    /// written; bytes of `buf` beyond the returned length are never touched.
    pub fn emit(&self, buf: &mut [u8]) -> Result<usize, EmitError> {
        let mut w = Writer::new(self.kind());
        self.write_payload(&mut w)?;
        codec::copy_out(self.header(), w.finish()?, buf)
    }

    /// The radio bytes as a vector.
    pub fn to_bytes(&self) -> Result<Vec<u8>, EmitError> {
        let mut w = Writer::new(self.kind());
        self.write_payload(&mut w)?;
        Ok(codec::to_vec(self.header(), w.finish()?))
    }

    fn write_payload(&self, w: &mut Writer) -> Result<(), EmitError> {
        use Uplink::*;
        match self {
            Null => Ok(()),
            Stop => sp::Stop.write(w),
            VelocityWorld(v) => v.write(w, false),
            VelocityWorldLegacy(v) => v.write(w, true),
            ZDistance(v) => v.write(w),
            Hover(v) => v.write(w),
            FullState(v) => v.write(w),
            Position(v) => v.write(w),
            Manual(v) => v.write(w),
            Rpyt(v) => v.write(w),
            NotifySetpointStop(v) => v.write(w),
            ExtPosition(v) => v.write(w),
            ExtPose(v) => v.write(w),
            ExtPosePacked(v) => v.write(w),
            ExtPositionPacked(v) => v.write(w),
            EmergencyStopLegacy => platform::write_single(w, loc::generic_type::EMERGENCY_STOP),
            EmergencyStopWatchdogLegacy => {
                platform::write_single(w, loc::generic_type::EMERGENCY_STOP_WATCHDOG)
            }
            Arm(v) => v.write(w, sup::command::ARM),
            Recover => platform::write_single(w, sup::command::RECOVER),
            EmergencyStop => platform::write_single(w, sup::command::EMERGENCY_STOP),
            EmergencyStopWatchdog => {
                platform::write_single(w, sup::command::EMERGENCY_STOP_WATCHDOG)
            }
            SupervisorQuery(q) => platform::write_single(w, q.to_byte()),
            PlatformArm(v) => v.write(w, platform::command::ARM),
            UserNotification(v) => {
                platform::write_flag(w, platform::command::USER_NOTIFICATION, v.success)
            }
            ProtocolVersionQuery => {
                platform::write_single(w, platform::version_query::PROTOCOL_VERSION)
            }
            LinkSourceRequest => platform::write_single(w, 0),
            Takeoff(v) => v.write(w, hl::command::TAKEOFF_2),
            Land(v) => v.write(w, hl::command::LAND_2),
            HlStop { group_mask } => hl::write_mask(w, hl::command::STOP, *group_mask),
            GoTo(v) => v.write(w),
            GoToLegacy(v) => v.write_legacy(w),
            StartTrajectory(v) => v.write(w),
            DefineTrajectory(v) => v.write(w),
            SetGroupMask { group_mask } => {
                hl::write_mask(w, hl::command::SET_GROUP_MASK, *group_mask)
            }
            ParamTocInfoRequest | LogTocInfoRequest => {
                platform::write_single(w, toc::command::GET_INFO_V2)
            }
            ParamTocItemRequest { id } | LogTocItemRequest { id } => {
                toc::write_item_request(w, *id)
            }
            ParamRead(v) => {
                w.u16_at(0..2, v.id);
                Ok(())
            }
            ParamWrite(v) => {
                param::write_id_and_bytes(w, v.id, &v.value);
                Ok(())
            }
            ParamSetByName(v) => v.write(w),
            MemoryWrite(v) => v.write(w),
            MemoryCountQuery => platform::write_single(w, mem::MEMORY_COUNT),
            MemoryInfoQuery { memory_id } => {
                w.u8_at(0, mem::MEMORY_INFO);
                w.u8_at(1, *memory_id);
                Ok(())
            }
            LogCreateBlock(v) => v.write(w, log::command::CREATE_BLOCK_V2),
            LogAppendBlock(v) => v.write(w, log::command::APPEND_BLOCK_V2),
            LogStartBlock(v) => {
                w.u8_at(0, log::command::START_BLOCK_V2);
                w.u8_at(1, v.block_id);
                w.u16_at(2..4, v.period_ms);
                Ok(())
            }
            LogStartBlockLegacy(v) => {
                w.u8_at(0, log::command::START_BLOCK_LEGACY);
                w.u8_at(1, v.block_id);
                w.u8_at(2, v.period_10ms);
                Ok(())
            }
            LogStopBlock { block_id } => {
                log::write_block_id(w, log::command::STOP_BLOCK, *block_id)
            }
            LogDeleteBlock { block_id } => {
                log::write_block_id(w, log::command::DELETE_BLOCK, *block_id)
            }
            LogReset => platform::write_single(w, log::command::RESET),
        }
    }
}
