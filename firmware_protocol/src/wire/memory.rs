//! Memory subsystem, port 4: writes into a memory the drone exposes by id (the high-level
//! commander's trajectory memory among them) and their answers.
//!
//! Firmware rules (`crtp_mem.c`): channel 0 is info (command 1: number of memories, command
//! 2: details of one memory), channel 1 reads, channel 2 writes. A write is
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
