//! [`Downlink`]: the drone → host answers this codec knows.

use alloc::vec::Vec;

use super::codec::{self, Reader, Writer};
use super::header::{header_byte, is_null_header, NULL_HEADER};
use super::hl_commander::{self as hl, HlAnswer};
use super::kind::packet_table;
use super::log::{self, LogControlAnswer, LogData, LogTocInfo};
use super::memory::{self as mem, MemoryInfo, MemoryWriteAnswer};
use super::param::{self, ParamReadAnswer, ParamSetByNameAnswer, ParamTocInfo, ParamWrite};
use super::platform::{self, ProtocolVersion};
use super::supervisor::{
    self as sup, read_two_flags, write_two_flags, ArmAnswer, InfoAnswer, RecoverAnswer,
    SupervisorQuery, SupervisorState,
};
use super::toc::{self, TocItem};
use super::uplink::{command_byte, unknown};
use super::{EmitError, ParseError, MAX_PAYLOAD};

packet_table! {
    /// A drone → host CRTP packet.
    pub enum Downlink;
    /// The kind of a [`Downlink`] packet; [`DownlinkKind::as_str`] is its kind name.
    pub enum DownlinkKind;
    direction = "downlink";
    {
        /// Null packet (the empty ack payload `0xF3 | down << 2`); carries no CRTP data.
        Null => "null",
        /// Console text chunk (port 0), at most 30 bytes; a line may span several chunks.
        Console {
            /// The bytes as sent (normally UTF-8; JSON shows them lossily as text).
            #[cfg_attr(feature = "serde", serde(with = "super::json::text"))]
            text: Vec<u8>,
        } => "console",

        // Supervisor, port 9.
        /// Answer to [`Uplink::Arm`](super::Uplink::Arm).
        ArmAnswer(ArmAnswer) => "arm_answer",
        /// Answer to [`Uplink::Recover`](super::Uplink::Recover).
        RecoverAnswer(RecoverAnswer) => "recover_answer",
        /// Answer to a single-flag [`SupervisorQuery`].
        SupervisorInfo(InfoAnswer) => "supervisor_info",
        /// Answer to [`SupervisorQuery::StateBitfield`].
        SupervisorState(SupervisorState) => "supervisor_state",

        // Platform, port 13.
        /// Answer to [`Uplink::PlatformArm`](super::Uplink::PlatformArm).
        PlatformArmAnswer(ArmAnswer) => "platform_arm_answer",
        /// Answer to [`Uplink::ProtocolVersionQuery`](super::Uplink::ProtocolVersionQuery).
        ProtocolVersion(ProtocolVersion) => "protocol_version",

        // High-level commander, port 8.
        /// Completion or failure of a high-level command.
        HlAnswer(HlAnswer) => "hl_answer",

        // Memory, port 4.
        /// Answer to [`Uplink::MemoryWrite`](super::Uplink::MemoryWrite).
        MemoryWriteAnswer(MemoryWriteAnswer) => "memory_write_answer",
        /// Answer to [`Uplink::MemoryCountQuery`](super::Uplink::MemoryCountQuery).
        MemoryCount {
            /// Memories the drone lists (ids 0 to count − 1).
            count: u8,
        } => "memory_count",
        /// Answer to [`Uplink::MemoryInfoQuery`](super::Uplink::MemoryInfoQuery).
        MemoryInfo(MemoryInfo) => "memory_info",

        // Param, port 2.
        /// Count and CRC of the param TOC.
        ParamTocInfo(ParamTocInfo) => "param_toc_info",
        /// One param TOC entry.
        ParamTocItem(TocItem) => "param_toc_item",
        /// The id asked for is out of range.
        ParamTocItemMissing => "param_toc_item_missing",
        /// Answer to [`Uplink::ParamRead`](super::Uplink::ParamRead).
        ParamReadAnswer(ParamReadAnswer) => "param_read_answer",
        /// Echo of a successful write, or `[id, 0x02]` for an unknown id (see
        /// [`param`]).
        ParamWriteAnswer(ParamWrite) => "param_write_answer",
        /// Answer to [`Uplink::ParamSetByName`](super::Uplink::ParamSetByName).
        ParamSetByNameAnswer(ParamSetByNameAnswer) => "param_set_by_name_answer",
        /// Unsolicited: the firmware changed a param itself.
        ParamValueUpdated(ParamWrite) => "param_value_updated",

        // Log, port 5.
        /// Count, CRC and limits of the log TOC.
        LogTocInfo(LogTocInfo) => "log_toc_info",
        /// One log TOC entry.
        LogTocItem(TocItem) => "log_toc_item",
        /// The id asked for is out of range.
        LogTocItemMissing => "log_toc_item_missing",
        /// Answer to a log block command (create, append, start, stop, delete, reset).
        LogControlAnswer(LogControlAnswer) => "log_control_answer",
        /// One sample of a running log block.
        LogData(LogData) => "log_data",
    }
}

mod port {
    pub const CONSOLE: u8 = 0;
    pub const PARAM: u8 = 2;
    pub const LOG: u8 = 5;
    pub const HL: u8 = 8;
    pub const SUPERVISOR: u8 = 9;
    pub const PLATFORM: u8 = 13;
    pub const LINK: u8 = 15;
}

impl Downlink {
    /// Parses radio bytes (header byte + payload), ignoring the header's link bits.
    pub fn parse(radio_bytes: &[u8]) -> Result<Downlink, ParseError> {
        let (&h, payload) = radio_bytes.split_first().ok_or(ParseError::Empty)?;
        if payload.len() > MAX_PAYLOAD {
            return Err(ParseError::PayloadTooLong { len: payload.len() });
        }
        if is_null_header(h) {
            return if payload.is_empty() {
                Ok(Downlink::Null)
            } else {
                Err(ParseError::LinkControl { offset: 1 })
            };
        }
        let (p, ch) = (h >> 4, h & 0x03);
        match (p, ch) {
            (port::CONSOLE, 0) => Ok(Downlink::Console {
                text: payload.to_vec(),
            }),
            (port::SUPERVISOR, sup::COMMAND_CHANNEL) => {
                let r = Reader::new(payload, "supervisor_answer");
                match command_byte(&r)? {
                    b if b == sup::RESPONSE_BIT | sup::command::ARM => {
                        let (success, armed) =
                            read_two_flags(&r.with_kind(DownlinkKind::ArmAnswer.as_str()))?;
                        Ok(Downlink::ArmAnswer(ArmAnswer { success, armed }))
                    }
                    b if b == sup::RESPONSE_BIT | sup::command::RECOVER => {
                        let (success, recovered) =
                            read_two_flags(&r.with_kind(DownlinkKind::RecoverAnswer.as_str()))?;
                        Ok(Downlink::RecoverAnswer(RecoverAnswer {
                            success,
                            recovered,
                        }))
                    }
                    other => Err(unknown(p, ch, other)),
                }
            }
            (port::SUPERVISOR, sup::INFO_CHANNEL) => {
                let r = Reader::new(payload, DownlinkKind::SupervisorInfo.as_str());
                let b = command_byte(&r)?;
                if b & sup::RESPONSE_BIT == 0 {
                    return Err(unknown(p, ch, b));
                }
                match SupervisorQuery::from_byte(b & !sup::RESPONSE_BIT) {
                    SupervisorQuery::StateBitfield => {
                        let r = r.with_kind(DownlinkKind::SupervisorState.as_str());
                        r.expect_len(3)?;
                        Ok(Downlink::SupervisorState(SupervisorState(r.u16_at(1..3)?)))
                    }
                    SupervisorQuery::Unknown(_) => Err(unknown(p, ch, b)),
                    query => Ok(Downlink::SupervisorInfo(InfoAnswer {
                        query,
                        value: platform::read_flag(&r)?,
                    })),
                }
            }
            (port::PLATFORM, platform::COMMAND_CHANNEL) => {
                let r = Reader::new(payload, DownlinkKind::PlatformArmAnswer.as_str());
                match command_byte(&r)? {
                    platform::command::ARM => {
                        let (success, armed) = read_two_flags(&r)?;
                        Ok(Downlink::PlatformArmAnswer(ArmAnswer { success, armed }))
                    }
                    other => Err(unknown(p, ch, other)),
                }
            }
            (port::PLATFORM, platform::VERSION_CHANNEL) => {
                let r = Reader::new(payload, DownlinkKind::ProtocolVersion.as_str());
                match command_byte(&r)? {
                    platform::version_query::PROTOCOL_VERSION => {
                        Ok(Downlink::ProtocolVersion(ProtocolVersion::read(&r)?))
                    }
                    other => Err(unknown(p, ch, other)),
                }
            }
            (port::HL, hl::CHANNEL) => Ok(Downlink::HlAnswer(HlAnswer::read(&Reader::new(
                payload,
                DownlinkKind::HlAnswer.as_str(),
            ))?)),
            (mem::PORT, mem::WRITE_CHANNEL) => {
                Ok(Downlink::MemoryWriteAnswer(MemoryWriteAnswer::read(
                    &Reader::new(payload, DownlinkKind::MemoryWriteAnswer.as_str()),
                )?))
            }
            (mem::PORT, mem::INFO_CHANNEL) => {
                let r = Reader::new(payload, "memory_info");
                match command_byte(&r)? {
                    mem::MEMORY_COUNT => {
                        let r = r.with_kind(DownlinkKind::MemoryCount.as_str());
                        r.expect_len(2)?;
                        Ok(Downlink::MemoryCount { count: r.u8_at(1)? })
                    }
                    mem::MEMORY_INFO => Ok(Downlink::MemoryInfo(MemoryInfo::read(
                        &mut r.with_kind(DownlinkKind::MemoryInfo.as_str()),
                    )?)),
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

    fn parse_param(ch: u8, payload: &[u8]) -> Result<Downlink, ParseError> {
        match ch {
            toc::CHANNEL => {
                let r = Reader::new(payload, "param_toc");
                match command_byte(&r)? {
                    toc::command::GET_INFO_V2 => {
                        let r = r.with_kind(DownlinkKind::ParamTocInfo.as_str());
                        r.expect_len(7)?;
                        Ok(Downlink::ParamTocInfo(ParamTocInfo {
                            count: r.u16_at(1..3)?,
                            crc: r.u32_at(3..7)?,
                        }))
                    }
                    toc::command::GET_ITEM_V2 => {
                        match toc::read_item(&mut r.with_kind(DownlinkKind::ParamTocItem.as_str()))?
                        {
                            Some(item) => Ok(Downlink::ParamTocItem(item)),
                            None => Ok(Downlink::ParamTocItemMissing),
                        }
                    }
                    other => Err(unknown(port::PARAM, ch, other)),
                }
            }
            param::READ_CHANNEL => {
                let mut r = Reader::new(payload, DownlinkKind::ParamReadAnswer.as_str());
                let id = r.next_u16()?;
                let status = r.next_u8()?;
                Ok(Downlink::ParamReadAnswer(ParamReadAnswer {
                    id,
                    status,
                    value: r.rest().to_vec(),
                }))
            }
            param::WRITE_CHANNEL => {
                let mut r = Reader::new(payload, DownlinkKind::ParamWriteAnswer.as_str());
                let (id, value) = param::read_id_and_bytes(&mut r, 0)?;
                Ok(Downlink::ParamWriteAnswer(ParamWrite { id, value }))
            }
            _ => {
                let r = Reader::new(payload, "param_misc");
                match command_byte(&r)? {
                    param::misc_command::SET_BY_NAME => {
                        Ok(Downlink::ParamSetByNameAnswer(ParamSetByNameAnswer::read(
                            &mut r.with_kind(DownlinkKind::ParamSetByNameAnswer.as_str()),
                        )?))
                    }
                    param::misc_command::VALUE_UPDATED => {
                        let mut r = r.with_kind(DownlinkKind::ParamValueUpdated.as_str());
                        let (id, value) = param::read_id_and_bytes(&mut r, 1)?;
                        Ok(Downlink::ParamValueUpdated(ParamWrite { id, value }))
                    }
                    other => Err(unknown(port::PARAM, ch, other)),
                }
            }
        }
    }

    fn parse_log(ch: u8, payload: &[u8]) -> Result<Downlink, ParseError> {
        match ch {
            toc::CHANNEL => {
                let r = Reader::new(payload, "log_toc");
                match command_byte(&r)? {
                    toc::command::GET_INFO_V2 => {
                        let r = r.with_kind(DownlinkKind::LogTocInfo.as_str());
                        r.expect_len(9)?;
                        Ok(Downlink::LogTocInfo(LogTocInfo {
                            count: r.u16_at(1..3)?,
                            crc: r.u32_at(3..7)?,
                            max_blocks: r.u8_at(7)?,
                            max_ops: r.u8_at(8)?,
                        }))
                    }
                    toc::command::GET_ITEM_V2 => {
                        match toc::read_item(&mut r.with_kind(DownlinkKind::LogTocItem.as_str()))? {
                            Some(item) => Ok(Downlink::LogTocItem(item)),
                            None => Ok(Downlink::LogTocItemMissing),
                        }
                    }
                    other => Err(unknown(port::LOG, ch, other)),
                }
            }
            log::CONTROL_CHANNEL => {
                let r = Reader::new(payload, DownlinkKind::LogControlAnswer.as_str());
                r.expect_len(3)?;
                Ok(Downlink::LogControlAnswer(LogControlAnswer {
                    command: r.u8_at(0)?,
                    block_id: r.u8_at(1)?,
                    errno: r.u8_at(2)?,
                }))
            }
            log::DATA_CHANNEL => Ok(Downlink::LogData(LogData::read(&mut Reader::new(
                payload,
                DownlinkKind::LogData.as_str(),
            ))?)),
            _ => Err(ParseError::UnknownChannel {
                port: port::LOG,
                channel: ch,
            }),
        }
    }

    /// `(port, channel)` this packet arrives on.
    pub fn port_channel(&self) -> (u8, u8) {
        use Downlink::*;
        match self {
            Null => (port::LINK, 3),
            Console { .. } => (port::CONSOLE, 0),
            ArmAnswer(_) | RecoverAnswer(_) => (port::SUPERVISOR, sup::COMMAND_CHANNEL),
            SupervisorInfo(_) | SupervisorState(_) => (port::SUPERVISOR, sup::INFO_CHANNEL),
            PlatformArmAnswer(_) => (port::PLATFORM, platform::COMMAND_CHANNEL),
            ProtocolVersion(_) => (port::PLATFORM, platform::VERSION_CHANNEL),
            HlAnswer(_) => (port::HL, hl::CHANNEL),
            MemoryWriteAnswer(_) => (mem::PORT, mem::WRITE_CHANNEL),
            MemoryCount { .. } | MemoryInfo(_) => (mem::PORT, mem::INFO_CHANNEL),
            ParamTocInfo(_) | ParamTocItem(_) | ParamTocItemMissing => (port::PARAM, toc::CHANNEL),
            ParamReadAnswer(_) => (port::PARAM, param::READ_CHANNEL),
            ParamWriteAnswer(_) => (port::PARAM, param::WRITE_CHANNEL),
            ParamSetByNameAnswer(_) | ParamValueUpdated(_) => (port::PARAM, param::MISC_CHANNEL),
            LogTocInfo(_) | LogTocItem(_) | LogTocItemMissing => (port::LOG, toc::CHANNEL),
            LogControlAnswer(_) => (port::LOG, log::CONTROL_CHANNEL),
            LogData(_) => (port::LOG, log::DATA_CHANNEL),
        }
    }

    /// Port this packet arrives on.
    pub fn port(&self) -> u8 {
        self.port_channel().0
    }

    /// Channel this packet arrives on.
    pub fn channel(&self) -> u8 {
        self.port_channel().1
    }

    /// Header byte with both link bits set (`0xFF` for the null packet); the radio link
    /// layer rewrites the link bits.
    pub fn header(&self) -> u8 {
        match self {
            Downlink::Null => NULL_HEADER,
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
        use Downlink::*;
        match self {
            Null => {}
            Console { text } => w.push(text),
            ArmAnswer(a) => {
                write_two_flags(w, sup::RESPONSE_BIT | sup::command::ARM, a.success, a.armed)
            }
            RecoverAnswer(a) => write_two_flags(
                w,
                sup::RESPONSE_BIT | sup::command::RECOVER,
                a.success,
                a.recovered,
            ),
            SupervisorInfo(a) => {
                if a.query.state_bit().is_none() {
                    return Err(EmitError::InvalidValue {
                        kind: w.kind(),
                        field: "query",
                    });
                }
                platform::write_flag(w, sup::RESPONSE_BIT | a.query.to_byte(), a.value)?;
            }
            SupervisorState(s) => {
                w.u8_at(
                    0,
                    sup::RESPONSE_BIT | SupervisorQuery::StateBitfield.to_byte(),
                );
                w.u16_at(1..3, s.0);
            }
            PlatformArmAnswer(a) => write_two_flags(w, platform::command::ARM, a.success, a.armed),
            ProtocolVersion(v) => v.write(w)?,
            HlAnswer(a) => a.write(w)?,
            MemoryWriteAnswer(a) => a.write(w)?,
            MemoryCount { count } => {
                w.u8_at(0, mem::MEMORY_COUNT);
                w.u8_at(1, *count);
            }
            MemoryInfo(i) => i.write(w)?,
            ParamTocInfo(i) => {
                w.u8_at(0, toc::command::GET_INFO_V2);
                w.u16_at(1..3, i.count);
                w.u32_at(3..7, i.crc);
            }
            ParamTocItem(item) | LogTocItem(item) => toc::write_item(w, Some(item))?,
            ParamTocItemMissing | LogTocItemMissing => toc::write_item(w, None)?,
            ParamReadAnswer(a) => {
                w.push_u16(a.id);
                w.push_u8(a.status);
                w.push(&a.value);
            }
            ParamWriteAnswer(a) => param::write_id_and_bytes(w, a.id, &a.value),
            ParamSetByNameAnswer(a) => a.write(w)?,
            ParamValueUpdated(a) => {
                w.push_u8(param::misc_command::VALUE_UPDATED);
                param::write_id_and_bytes(w, a.id, &a.value);
            }
            LogTocInfo(i) => {
                w.u8_at(0, toc::command::GET_INFO_V2);
                w.u16_at(1..3, i.count);
                w.u32_at(3..7, i.crc);
                w.u8_at(7, i.max_blocks);
                w.u8_at(8, i.max_ops);
            }
            LogControlAnswer(a) => {
                w.u8_at(0, a.command);
                w.u8_at(1, a.block_id);
                w.u8_at(2, a.errno);
            }
            LogData(d) => d.write(w)?,
        }
        Ok(())
    }
}
