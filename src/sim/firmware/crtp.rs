//! CRTP dispatch of the simulated firmware: decode with `firmware_protocol::wire::Uplink`,
//! apply to the subsystems, answer with `wire::Downlink` packets queued for the next acks.
//!
//! Decoders build the setpoints as the firmware's port 7 decoders do
//! (crazyflie-firmware `crtp_commander_generic.c`, `crtp_commander_rpyt.c`): full state → x, y, z abs with velocity and acceleration, quaternion
//! abs, rates in deg/s, jerk 0; position → x, y, z abs, yaw abs (degrees); velocity world →
//! x, y, z and yaw in velocity mode; hover → x, y body velocity, z abs, yaw rate; z-distance
//! → roll/pitch abs, z abs, yaw rate; manual → roll/pitch (abs or rate), yaw rate, thrust;
//! legacy RPYT (port 3) → roll/pitch abs, yaw rate, thrust, with the firmware's thrust lock
//! (thrust forced to 0 until one packet with thrust 0 arrived since boot);
//! stop → the null setpoint. Every accepted port 7 setpoint has CRTP priority and stops the
//! high-level planner.
//!
//! Packets the codec cannot parse are counted and otherwise ignored (the firmware drops
//! them too). HL trajectories: define and start go to the high-level commander; memory
//! writes (port 4 ch 2) to the trajectory memory's id go to its trajectory memory and
//! are answered with the firmware's status (0, or EIO past the end or for another id: the
//! simulation models no other memory, so a write meant for the trajectory memory that
//! names another id fails visibly instead of landing in, say, the EEPROM).
//!
//! Memory list (port 4 ch 0): by default [`MEMORIES`], the memories the firmware (`mem.c`,
//! registration order of `system.c`) lists on a Crazyflie 2.1 without decks: the EEPROM
//! (id 0), the trajectory memory (id 1), the memory tester, the deck memory and the deck
//! controller DFU memory. [`SimFirmwareParams::trajectory_memory`] moves the trajectory
//! memory to another id (the others keep their order around it) or leaves it out, so
//! tests see a list where it is not where a client might assume ([`memory_list`]). The
//! count query is answered `[1, count]`, an info query for an id below the count `[2, id,
//! type, size u32, 8 zero serial bytes]`; an info query past the count is not answered
//! (the firmware halts on its ASSERT there).
//!
//! Services the codec does not model are answered as raw packets, because cflib's
//! connection sequence waits for them (see [`raw_service_answer`]): the link echo
//! (port 15 ch 0, the packet sent back as it came) and the link source (port 15 ch 1: 30
//! bytes, "Bitcraze Crazyflie" then zeros).

use firmware_protocol::wire::{
    self, ArmAnswer, Downlink, HlAnswer, InfoAnswer, LogControlAnswer, LogTocInfo, ParamReadAnswer,
    ParamSetByNameAnswer, ParamTocInfo, ParamWrite, ProtocolVersion, RecoverAnswer,
    SupervisorQuery, TocItem, Uplink,
};

use firmware_protocol::wire::memory::{MemoryInfo, MemoryWriteAnswer, STATUS_EIO, STATUS_OK};
use firmware_protocol::wire::trajectory_memory::{MEMORY_TYPE_TRAJECTORY, TRAJECTORY_MEMORY_SIZE};

use super::high_level::HighLevelCommand;
use super::log::{LOG_VARIABLES, MAX_BLOCKS};
use super::params::ParamWriteError;
use super::piecewise::TrajectoryDefinition;
use super::SimCrazyflie;
use crate::model::{Quat, Vec3};
use crate::sim::setpoint::{AxisMode, Setpoint};

fn vec3(v: [f32; 3]) -> Vec3 {
    Vec3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))
}

/// Quaternion from wire order (x, y, z, w); identity when it cannot be normalised.
fn quat_xyzw(q: [f32; 4]) -> Quat {
    let raw = nalgebra::Quaternion::new(
        f64::from(q[3]),
        f64::from(q[0]),
        f64::from(q[1]),
        f64::from(q[2]),
    );
    if raw.norm() > 1e-9 && raw.coords.iter().all(|c| c.is_finite()) {
        Quat::new_normalize(raw)
    } else {
        Quat::identity()
    }
}

/// Handle one CRTP packet (header + payload).
pub(super) fn dispatch(cf: &mut SimCrazyflie, bytes: &[u8]) {
    if let Some(answer) = raw_service_answer(bytes) {
        cf.radio.queue(answer);
        return;
    }
    let packet = match Uplink::parse(bytes) {
        Ok(p) => p,
        Err(_) => {
            cf.malformed_packets += 1;
            // The firmware decodes an unknown setpoint type as the all-zero setpoint.
            if bytes.first().is_some_and(|h| h >> 4 == 7 && h & 0x03 == 0) {
                cf.accept_crtp_setpoint(Setpoint::default());
            }
            return;
        }
    };
    match packet {
        Uplink::Null => {}
        Uplink::Stop => cf.accept_crtp_setpoint(Setpoint::default()),
        Uplink::VelocityWorld(v) | Uplink::VelocityWorldLegacy(v) => {
            cf.accept_crtp_setpoint(Setpoint::velocity_world(
                vec3(v.velocity),
                f64::from(v.yaw_rate).to_degrees(),
            ));
        }
        Uplink::FullState(fs) => cf.accept_crtp_setpoint(Setpoint::full_state(
            vec3(fs.position),
            vec3(fs.velocity),
            vec3(fs.acceleration),
            quat_xyzw(fs.quaternion),
            vec3(fs.angular_rate),
        )),
        Uplink::Position(p) => cf.accept_crtp_setpoint(Setpoint::position(
            vec3(p.position),
            f64::from(p.yaw).to_degrees(),
        )),
        Uplink::Hover(h) => {
            let mut sp = Setpoint {
                velocity: Vec3::new(f64::from(h.velocity[0]), f64::from(h.velocity[1]), 0.0),
                velocity_body: true,
                ..Setpoint::default()
            };
            sp.position.z = f64::from(h.z_distance);
            sp.attitude_rate.z = f64::from(h.yaw_rate).to_degrees();
            sp.mode.x = AxisMode::Velocity;
            sp.mode.y = AxisMode::Velocity;
            sp.mode.z = AxisMode::Abs;
            sp.mode.yaw = AxisMode::Velocity;
            cf.accept_crtp_setpoint(sp);
        }
        Uplink::ZDistance(z) => {
            let mut sp = Setpoint::default();
            sp.attitude.x = f64::from(z.roll).to_degrees();
            sp.attitude.y = f64::from(z.pitch).to_degrees();
            sp.attitude_rate.z = f64::from(z.yaw_rate).to_degrees();
            sp.position.z = f64::from(z.z_distance);
            sp.mode.roll = AxisMode::Abs;
            sp.mode.pitch = AxisMode::Abs;
            sp.mode.z = AxisMode::Abs;
            sp.mode.yaw = AxisMode::Velocity;
            cf.accept_crtp_setpoint(sp);
        }
        Uplink::Manual(m) => {
            let mut sp = Setpoint::default();
            let angle_mode = if m.rate_mode {
                AxisMode::Velocity
            } else {
                AxisMode::Abs
            };
            if m.rate_mode {
                sp.attitude_rate.x = f64::from(m.roll).to_degrees();
                sp.attitude_rate.y = f64::from(m.pitch).to_degrees();
            } else {
                sp.attitude.x = f64::from(m.roll).to_degrees();
                sp.attitude.y = f64::from(m.pitch).to_degrees();
            }
            sp.attitude_rate.z = f64::from(m.yaw_rate).to_degrees();
            sp.thrust = f64::from(m.thrust);
            sp.mode.roll = angle_mode;
            sp.mode.pitch = angle_mode;
            sp.mode.yaw = AxisMode::Velocity;
            cf.accept_crtp_setpoint(sp);
        }
        Uplink::Rpyt(r) => {
            // Thrust lock: legacy thrust stays 0 until one packet with thrust 0 arrived.
            if r.thrust == 0 {
                cf.legacy_thrust_unlocked = true;
            }
            let mut sp = Setpoint::default();
            sp.attitude.x = f64::from(r.roll).to_degrees();
            sp.attitude.y = f64::from(r.pitch).to_degrees();
            sp.attitude_rate.z = f64::from(r.yaw_rate).to_degrees();
            sp.thrust = if cf.legacy_thrust_unlocked {
                f64::from(r.thrust)
            } else {
                0.0
            };
            sp.mode.roll = AxisMode::Abs;
            sp.mode.pitch = AxisMode::Abs;
            sp.mode.yaw = AxisMode::Velocity;
            cf.accept_crtp_setpoint(sp);
        }
        Uplink::NotifySetpointStop(_) => cf.notify_setpoints_stop(),

        Uplink::ExtPosition(p) => cf.external_position(vec3(p.position)),
        Uplink::ExtPose(p) => cf.external_position(vec3(p.position)),
        Uplink::ExtPosePacked(packed) => {
            let id = cf.id();
            if let Some(item) = packed.items.iter().find(|i| i.id == id) {
                cf.external_position(vec3(item.position));
            }
        }
        Uplink::ExtPositionPacked(packed) => {
            let id = cf.id();
            if let Some(item) = packed.items.iter().find(|i| i.id == id) {
                cf.external_position(vec3(item.position));
            }
        }
        Uplink::EmergencyStop | Uplink::EmergencyStopLegacy => cf.emergency_stop(),
        Uplink::EmergencyStopWatchdog | Uplink::EmergencyStopWatchdogLegacy => cf.keep_alive(),

        Uplink::Arm(arm) => {
            let (success, armed) = cf.supervisor.request_arming(arm.armed);
            cf.send(Downlink::ArmAnswer(ArmAnswer { success, armed }));
        }
        Uplink::PlatformArm(arm) => {
            let (success, armed) = cf.supervisor.request_arming(arm.armed);
            cf.send(Downlink::PlatformArmAnswer(ArmAnswer { success, armed }));
        }
        Uplink::Recover => {
            // Crash detection is not modelled, so there is never a crash to recover from;
            // Locked is not recoverable.
            cf.send(Downlink::RecoverAnswer(RecoverAnswer {
                success: !cf.supervisor.is_locked(),
                recovered: false,
            }));
        }
        Uplink::SupervisorQuery(query) => {
            let bits = cf.supervisor.info_bits(
                cf.tick,
                cf.high_level.is_active(),
                cf.high_level.is_finished(),
            );
            match query {
                SupervisorQuery::StateBitfield => {
                    cf.send(Downlink::SupervisorState(wire::SupervisorState(bits)));
                }
                SupervisorQuery::Unknown(_) => {}
                known => {
                    if let Some(bit) = known.state_bit() {
                        cf.send(Downlink::SupervisorInfo(InfoAnswer {
                            query: known,
                            value: bits & (1u16 << bit) != 0,
                        }));
                    }
                }
            }
        }
        Uplink::UserNotification(_) => {}
        Uplink::ProtocolVersionQuery => {
            cf.send(Downlink::ProtocolVersion(ProtocolVersion {
                version: super::PROTOCOL_VERSION as u32,
            }));
        }

        Uplink::Takeoff(t) => {
            let yaw = (!t.use_current_yaw).then_some(f64::from(t.yaw));
            let command = HighLevelCommand::Takeoff {
                group_mask: t.group_mask,
                height: f64::from(t.height),
                yaw,
                duration_s: f64::from(t.duration),
            };
            high_level(cf, bytes, command);
        }
        Uplink::Land(t) => {
            let yaw = (!t.use_current_yaw).then_some(f64::from(t.yaw));
            let command = HighLevelCommand::Land {
                group_mask: t.group_mask,
                height: f64::from(t.height),
                yaw,
                duration_s: f64::from(t.duration),
            };
            high_level(cf, bytes, command);
        }
        Uplink::HlStop { group_mask } => {
            high_level(cf, bytes, HighLevelCommand::Stop { group_mask });
        }
        Uplink::GoTo(g) | Uplink::GoToLegacy(g) => {
            let command = HighLevelCommand::GoTo {
                group_mask: g.group_mask,
                relative: g.relative,
                linear: g.linear,
                position: vec3(g.position),
                yaw: f64::from(g.yaw),
                duration_s: f64::from(g.duration),
            };
            high_level(cf, bytes, command);
        }
        Uplink::SetGroupMask { group_mask } => {
            high_level(cf, bytes, HighLevelCommand::SetGroupMask(group_mask));
        }
        Uplink::StartTrajectory(t) => {
            let command = HighLevelCommand::StartTrajectory {
                group_mask: t.group_mask,
                relative_position: t.relative_position,
                relative_yaw: t.relative_yaw,
                reversed: t.reversed,
                id: t.trajectory_id,
                timescale: f64::from(t.time_scale),
            };
            high_level(cf, bytes, command);
        }
        Uplink::DefineTrajectory(d) => {
            let command = HighLevelCommand::DefineTrajectory {
                id: d.trajectory_id,
                definition: TrajectoryDefinition {
                    location: d.location,
                    trajectory_type: d.trajectory_type,
                    offset: d.offset,
                    n_pieces: d.n_pieces,
                },
            };
            high_level(cf, bytes, command);
        }
        Uplink::MemoryCountQuery => cf.send(Downlink::MemoryCount {
            count: memory_list(cf.params.trajectory_memory).len() as u8,
        }),
        Uplink::MemoryInfoQuery { memory_id } => {
            let list = memory_list(cf.params.trajectory_memory);
            if let Some(&(memory_type, size)) = list.get(usize::from(memory_id)) {
                cf.send(Downlink::MemoryInfo(MemoryInfo {
                    memory_id,
                    memory_type,
                    size,
                    serial: Vec::new(),
                }));
            }
        }
        Uplink::MemoryWrite(write) => {
            let written = trajectory_memory_id(cf.params.trajectory_memory)
                == Some(write.memory_id)
                && cf.high_level.memory_mut().write(write.address, &write.data);
            let status = if written { STATUS_OK } else { STATUS_EIO };
            cf.send(Downlink::MemoryWriteAnswer(MemoryWriteAnswer::to(
                &write, status,
            )));
        }

        Uplink::ParamTocInfoRequest => {
            let count = u16::try_from(cf.param_table.entries().len()).unwrap_or(u16::MAX);
            let crc = cf.param_table.toc_crc();
            cf.send(Downlink::ParamTocInfo(ParamTocInfo { count, crc }));
        }
        Uplink::ParamTocItemRequest { id } => match cf.param_table.by_id(id) {
            Some(entry) => {
                let item = TocItem {
                    id,
                    type_code: entry.type_byte(),
                    group: entry.group.to_string(),
                    name: entry.name.to_string(),
                };
                cf.send(Downlink::ParamTocItem(item));
            }
            None => cf.send(Downlink::ParamTocItemMissing),
        },
        Uplink::ParamRead(read) => {
            let answer = match cf.param_table.by_id(read.id) {
                Some(entry) => ParamReadAnswer {
                    id: read.id,
                    status: 0,
                    value: entry.value.to_bytes(),
                },
                None => ParamReadAnswer {
                    id: read.id,
                    status: super::params::ENOENT,
                    value: Vec::new(),
                },
            };
            cf.send(Downlink::ParamReadAnswer(answer));
        }
        Uplink::ParamWrite(write) => match cf.param_table.write_by_id(write.id, &write.value) {
            Ok(value) => {
                if let Some(entry) = cf.param_table.by_id(write.id) {
                    let (group, name) = (entry.group, entry.name);
                    cf.on_param_written(group, name, value);
                }
                cf.send(Downlink::ParamWriteAnswer(ParamWrite {
                    id: write.id,
                    value: value.to_bytes(),
                }));
            }
            // Read-only params get no answer at all.
            Err(ParamWriteError::ReadOnly) => {}
            Err(e) => cf.send(Downlink::ParamWriteAnswer(ParamWrite {
                id: write.id,
                value: vec![e.errno()],
            })),
        },
        Uplink::ParamSetByName(set) => {
            let result = cf.param_table.set_by_name(
                &set.group,
                &set.name,
                set.value.param_type().code(),
                &set.value.to_le_bytes(),
            );
            let error = match result {
                Ok((id, value)) => {
                    if let Some(entry) = cf.param_table.by_id(id) {
                        let (group, name) = (entry.group, entry.name);
                        cf.on_param_written(group, name, value);
                    }
                    0
                }
                Err(e) => e.errno(),
            };
            cf.send(Downlink::ParamSetByNameAnswer(ParamSetByNameAnswer {
                group: set.group,
                name: set.name,
                error,
            }));
        }

        Uplink::LogTocInfoRequest => {
            cf.send(Downlink::LogTocInfo(LogTocInfo {
                count: LOG_VARIABLES.len() as u16,
                crc: log_toc_crc(),
                max_blocks: MAX_BLOCKS as u8,
                max_ops: 128,
            }));
        }
        Uplink::LogTocItemRequest { id } => match LOG_VARIABLES.get(usize::from(id)) {
            Some(var) => cf.send(Downlink::LogTocItem(TocItem {
                id,
                type_code: var.type_code,
                group: var.group.to_string(),
                name: var.name.to_string(),
            })),
            None => cf.send(Downlink::LogTocItemMissing),
        },
        Uplink::LogCreateBlock(block) => {
            let items: Vec<(u16, u8)> = block
                .variables
                .iter()
                .map(|v| (v.toc_id, v.fetch.code()))
                .collect();
            let errno = cf.log_blocks.create(block.block_id, &items);
            log_answer(
                cf,
                wire::log::command::CREATE_BLOCK_V2,
                block.block_id,
                errno,
            );
        }
        Uplink::LogAppendBlock(block) => {
            let items: Vec<(u16, u8)> = block
                .variables
                .iter()
                .map(|v| (v.toc_id, v.fetch.code()))
                .collect();
            let errno = cf.log_blocks.append(block.block_id, &items);
            log_answer(
                cf,
                wire::log::command::APPEND_BLOCK_V2,
                block.block_id,
                errno,
            );
        }
        Uplink::LogStartBlock(start) => {
            let errno = cf
                .log_blocks
                .start(start.block_id, u64::from(start.period_ms), cf.tick);
            log_answer(
                cf,
                wire::log::command::START_BLOCK_V2,
                start.block_id,
                errno,
            );
        }
        Uplink::LogStartBlockLegacy(start) => {
            let errno =
                cf.log_blocks
                    .start(start.block_id, u64::from(start.period_10ms) * 10, cf.tick);
            log_answer(
                cf,
                wire::log::command::START_BLOCK_LEGACY,
                start.block_id,
                errno,
            );
        }
        Uplink::LogStopBlock { block_id } => {
            let errno = cf.log_blocks.stop(block_id);
            log_answer(cf, wire::log::command::STOP_BLOCK, block_id, errno);
        }
        Uplink::LogDeleteBlock { block_id } => {
            let errno = cf.log_blocks.delete(block_id);
            log_answer(cf, wire::log::command::DELETE_BLOCK, block_id, errno);
        }
        Uplink::LogReset => {
            cf.log_blocks.reset();
            log_answer(cf, wire::log::command::RESET, 0, 0);
        }
        // A kind the codec learns later: ignored until the simulated firmware handles it.
        _ => {}
    }
}

/// The link source text the firmware answers with (cflib checks its first 18 bytes).
pub const LINK_SOURCE_TEXT: &[u8] = b"Bitcraze Crazyflie";
const LINK_PORT: u8 = 15;
const LINK_ECHO_CHANNEL: u8 = 0;
const LINK_SOURCE_CHANNEL: u8 = 1;
/// The memories the simulated firmware lists, by id: (type, size) as the firmware's
/// `mem.h` types and its handlers' sizes give them (see the module docs).
pub const MEMORIES: [(u8, u32); 5] = [
    // EEPROM (`eeprom.c`, EEPROM_SIZE 0x1FFF), registered by the config block first.
    (0x00, 0x1FFF),
    // The high-level commander's trajectory memory (`crtp_commander_high_level.c`).
    (MEMORY_TYPE_TRAJECTORY, TRAJECTORY_MEMORY_SIZE),
    // Memory tester (`mem.c`, 0x1000).
    (0x15, 0x1000),
    // Deck memory (`deck_memory.c`: 0x10000000 per deck and one more, 4 decks).
    (0x19, 0x5000_0000),
    // Deck controller DFU memory (`deckctrl_dfu_memory.c`: 0x10000 + 0x8000).
    (0x20, 0x1_8000),
];
/// The id of the trajectory memory in [`MEMORIES`].
pub const TRAJECTORY_MEMORY_ID: u8 = 1;

/// The memory list with the trajectory memory at `trajectory_memory` (an id past the other
/// memories puts it last) or, with `None`, without it: [`MEMORIES`]'s other memories in
/// their order around it.
pub fn memory_list(trajectory_memory: Option<u8>) -> Vec<(u8, u32)> {
    let trajectory = MEMORIES[usize::from(TRAJECTORY_MEMORY_ID)];
    let mut list: Vec<(u8, u32)> = MEMORIES
        .iter()
        .enumerate()
        .filter(|&(id, _)| id != usize::from(TRAJECTORY_MEMORY_ID))
        .map(|(_, &m)| m)
        .collect();
    if let Some(id) = trajectory_memory {
        list.insert(usize::from(id).min(list.len()), trajectory);
    }
    list
}

/// The id the trajectory memory has in [`memory_list`]`(trajectory_memory)`, if listed.
pub fn trajectory_memory_id(trajectory_memory: Option<u8>) -> Option<u8> {
    let others = MEMORIES.len() - 1;
    trajectory_memory.map(|id| id.min(others as u8))
}

/// The answer to a link echo or link source request (see the module docs);
/// `None` for every other packet. The answer's header is the codec's for the same port
/// and channel ([`wire::header_byte`]).
fn raw_service_answer(bytes: &[u8]) -> Option<Vec<u8>> {
    let (&header, payload) = bytes.split_first()?;
    let (port, channel) = (header >> 4, header & 0x03);
    let answer_header = wire::header_byte(port, channel);
    match (port, channel) {
        (LINK_PORT, LINK_ECHO_CHANNEL) => {
            let mut echo = vec![answer_header];
            echo.extend_from_slice(payload);
            Some(echo)
        }
        (LINK_PORT, LINK_SOURCE_CHANNEL) => {
            let mut source = vec![0u8; 1 + wire::MAX_PAYLOAD];
            source[0] = answer_header;
            source[1..=LINK_SOURCE_TEXT.len()].copy_from_slice(LINK_SOURCE_TEXT);
            Some(source)
        }
        _ => None,
    }
}

fn high_level(cf: &mut SimCrazyflie, bytes: &[u8], command: HighLevelCommand) {
    let can_fly = cf.supervisor.can_fly();
    let errno = cf
        .high_level
        .handle(cf.tick as f64 / 1000.0, command, can_fly);
    hl_answer(cf, bytes, errno);
}

/// The firmware answers every HL command with `[cmd, data[1], data[2], errno]`.
fn hl_answer(cf: &mut SimCrazyflie, bytes: &[u8], errno: u8) {
    let byte = |i: usize| bytes.get(i).copied().unwrap_or(0);
    cf.send(Downlink::HlAnswer(HlAnswer {
        command: byte(1),
        data: [byte(2), byte(3)],
        errno,
    }));
}

fn log_answer(cf: &mut SimCrazyflie, command: u8, block_id: u8, errno: u8) {
    cf.send(Downlink::LogControlAnswer(LogControlAnswer {
        command,
        block_id,
        errno,
    }));
}

fn log_toc_crc() -> u32 {
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);
    let mut digest = crc.digest();
    for v in LOG_VARIABLES {
        digest.update(v.group.as_bytes());
        digest.update(b".");
        digest.update(v.name.as_bytes());
        digest.update(&[v.type_code]);
    }
    digest.finalize()
}
