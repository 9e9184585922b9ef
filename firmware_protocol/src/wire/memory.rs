//! Memory subsystem, port 4: writes into a memory the drone exposes by id (the high-level
//! commander's trajectory memory among them) and their answers.
//!
//! Firmware rules (`crtp_mem.c`, `mem.c`): channel 0 is info, channel 1 reads, channel 2
//! writes. Info command 1 ([`MEMORY_COUNT`], `[1]`) is answered `[1, count]`; command 2
//! ([`MEMORY_INFO`], `[2, id]`) with `[2, id, type, size u32, serial…]` ([`MemoryInfo`]),
//! the serial at least 8 bytes (zeros for a memory without one) and at most
//! [`MAX_SERIAL`]. Ids are the order the firmware registered its memories in, 0 to
//! count − 1, so a memory's id (the trajectory memory's among them) is only known from
//! this list; the firmware asserts (halts) on an info request past the count, so a client
//! asks only for ids below it (cflib asks 0, 1, … in turn). A write is
//! `u8 memory_id, u32 address, data…` (the data is whatever follows the 5-byte head, at
//! most 25 bytes); the answer, on channel 2, repeats the first 5 bytes and adds one status
//! byte (0 ok, EIO when the memory refuses, e.g. past its end). cflib splits a long write
//! into packets of at most [`WRITE_CHUNK`] = 24 data bytes at consecutive addresses and
//! sends the next one after the previous answer ([`write_chunks`] splits the same way).
//!
//! ```
//! use firmware_protocol::wire::memory::{write_chunks, MemoryWrite};
//! use firmware_protocol::wire::Uplink;
//!
//! // 30 bytes at address 0x100 of memory 2: one full packet and one of 6 bytes.
//! let chunks: Vec<MemoryWrite> = write_chunks(2, 0x100, &[0xAB; 30]).collect();
//! assert_eq!(chunks.len(), 2);
//! assert_eq!(chunks[1].address, 0x100 + 24);
//! let bytes = Uplink::MemoryWrite(chunks[1].clone()).to_bytes().unwrap();
//! assert_eq!(bytes[..6], [0x4E, 2, 0x18, 0x01, 0, 0]);
//! ```

use alloc::vec::Vec;

use super::codec::{Reader, Writer};
use super::{EmitError, ParseError};

/// The port.
pub const PORT: u8 = 4;
/// Info channel (memory count and details).
pub const INFO_CHANNEL: u8 = 0;
/// Info command: the number of memories.
pub const MEMORY_COUNT: u8 = 1;
/// Info command: one memory's id, type, size and serial.
pub const MEMORY_INFO: u8 = 2;
/// Serial bytes the firmware sends at most in a [`MemoryInfo`] (it pads to at least 8).
pub const MAX_SERIAL: usize = 12;
/// Serial bytes every [`MemoryInfo`] carries at least.
pub const MIN_SERIAL: usize = 8;
/// Write channel.
pub const WRITE_CHANNEL: u8 = 2;
/// Data bytes per write packet, as cflib sends them.
pub const WRITE_CHUNK: usize = 24;
/// The head of a write: memory id and address.
const HEAD_LEN: usize = 5;
/// Status byte of a write the memory accepted.
pub const STATUS_OK: u8 = 0;
/// Status byte of a write the memory refused (the firmware's EIO).
pub const STATUS_EIO: u8 = 5;

/// A write of `data` at `address` into memory `memory_id`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct MemoryWrite {
    /// The memory, by the id the drone gave it in its memory list.
    pub memory_id: u8,
    /// Byte address inside that memory.
    pub address: u32,
    /// The bytes to write (at most 25 fit a packet).
    #[cfg_attr(
        feature = "serde",
        serde(rename = "data_hex", with = "super::json::hex")
    )]
    pub data: Vec<u8>,
}

impl MemoryWrite {
    pub(crate) fn read(r: &mut Reader) -> Result<Self, ParseError> {
        if r.len() < HEAD_LEN {
            r.expect_len(HEAD_LEN)?;
        }
        let memory_id = r.u8_at(0)?;
        let address = r.u32_at(1..5)?;
        r.seek(HEAD_LEN);
        Ok(MemoryWrite {
            memory_id,
            address,
            data: r.rest().to_vec(),
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        w.u8_at(0, self.memory_id);
        w.u32_at(1..5, self.address);
        w.put(HEAD_LEN, &self.data);
        Ok(())
    }
}

/// The drone's answer to a [`MemoryWrite`]: its memory id and address, and the status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct MemoryWriteAnswer {
    /// The memory written.
    pub memory_id: u8,
    /// The address of the write answered.
    pub address: u32,
    /// [`STATUS_OK`], or the firmware's errno ([`STATUS_EIO`]).
    pub status: u8,
}

impl MemoryWriteAnswer {
    pub(crate) fn read(r: &Reader) -> Result<Self, ParseError> {
        r.expect_len(HEAD_LEN + 1)?;
        Ok(MemoryWriteAnswer {
            memory_id: r.u8_at(0)?,
            address: r.u32_at(1..5)?,
            status: r.u8_at(HEAD_LEN)?,
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        w.u8_at(0, self.memory_id);
        w.u32_at(1..5, self.address);
        w.u8_at(HEAD_LEN, self.status);
        Ok(())
    }

    /// The answer the firmware gives to `write` with `status`.
    pub fn to(write: &MemoryWrite, status: u8) -> Self {
        MemoryWriteAnswer {
            memory_id: write.memory_id,
            address: write.address,
            status,
        }
    }
}

/// One memory of the drone's list: the answer to an info request for its id.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct MemoryInfo {
    /// The id asked for.
    pub memory_id: u8,
    /// The memory's type (the firmware's `MEM_TYPE_*`: 0x12 the trajectory memory).
    pub memory_type: u8,
    /// Its size in bytes.
    pub size: u32,
    /// Its serial (1-wire deck memories; zeros otherwise), [`MIN_SERIAL`] to
    /// [`MAX_SERIAL`] bytes on the wire (shorter is padded with zeros when emitted).
    #[cfg_attr(
        feature = "serde",
        serde(rename = "serial_hex", with = "super::json::hex")
    )]
    pub serial: Vec<u8>,
}

/// `[command, id, type, size]` before the serial.
const INFO_HEAD_LEN: usize = 7;

impl MemoryInfo {
    pub(crate) fn read(r: &mut Reader) -> Result<Self, ParseError> {
        if r.len() < INFO_HEAD_LEN + MIN_SERIAL {
            r.expect_len(INFO_HEAD_LEN + MIN_SERIAL)?;
        }
        if r.len() > INFO_HEAD_LEN + MAX_SERIAL {
            r.expect_len(INFO_HEAD_LEN + MAX_SERIAL)?;
        }
        let info = MemoryInfo {
            memory_id: r.u8_at(1)?,
            memory_type: r.u8_at(2)?,
            size: r.u32_at(3..7)?,
            serial: Vec::new(),
        };
        r.seek(INFO_HEAD_LEN);
        Ok(MemoryInfo {
            serial: r.rest().to_vec(),
            ..info
        })
    }
    pub(crate) fn write(&self, w: &mut Writer) -> Result<(), EmitError> {
        if self.serial.len() > MAX_SERIAL {
            return Err(EmitError::InvalidValue {
                kind: w.kind(),
                field: "serial",
            });
        }
        w.u8_at(0, MEMORY_INFO);
        w.u8_at(1, self.memory_id);
        w.u8_at(2, self.memory_type);
        w.u32_at(3..7, self.size);
        let mut serial = [0u8; MAX_SERIAL];
        serial[..self.serial.len()].copy_from_slice(&self.serial);
        w.put(INFO_HEAD_LEN, &serial[..self.serial.len().max(MIN_SERIAL)]);
        Ok(())
    }
}

/// `bytes` written at `address` of memory `memory_id` as cflib splits them: packets of at
/// most [`WRITE_CHUNK`] data bytes at consecutive addresses, in order.
pub fn write_chunks(
    memory_id: u8,
    address: u32,
    bytes: &[u8],
) -> impl Iterator<Item = MemoryWrite> + '_ {
    bytes
        .chunks(WRITE_CHUNK)
        .enumerate()
        .map(move |(i, chunk)| MemoryWrite {
            memory_id,
            address: address.wrapping_add((i * WRITE_CHUNK) as u32),
            data: chunk.to_vec(),
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{Downlink, Uplink};

    #[test]
    fn info_queries_and_answers_have_the_firmware_layout() {
        assert_eq!(Uplink::MemoryCountQuery.to_bytes().unwrap(), [0x4C, 0x01]);
        let query = Uplink::MemoryInfoQuery { memory_id: 1 };
        assert_eq!(query.to_bytes().unwrap(), [0x4C, 0x02, 0x01]);
        let count = Downlink::MemoryCount { count: 5 }.to_bytes().unwrap();
        assert_eq!(count, [0x4C, 0x01, 0x05]);
        // The trajectory memory as id 1: type 0x12, 4096 bytes, 8 zero serial bytes.
        let info = Downlink::MemoryInfo(MemoryInfo {
            memory_id: 1,
            memory_type: 0x12,
            size: 4096,
            serial: Vec::new(),
        });
        let bytes = info.to_bytes().unwrap();
        assert_eq!(
            bytes,
            [0x4C, 0x02, 0x01, 0x12, 0x00, 0x10, 0x00, 0x00, 0, 0, 0, 0, 0, 0, 0, 0]
        );
        match Downlink::parse(&bytes).unwrap() {
            Downlink::MemoryInfo(i) => {
                assert_eq!((i.memory_id, i.size, i.serial.len()), (1, 4096, 8))
            }
            other => panic!("{other:?}"),
        }
        // Shorter than the firmware's 8 serial bytes: refused, not guessed.
        assert!(Downlink::parse(&bytes[..12]).is_err());
    }
}
