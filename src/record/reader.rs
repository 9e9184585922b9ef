//! The MCAP readers: a streaming record walk with integrity checks ([`RecordingStream`]) and
//! an in-memory collection of it for small files ([`RecordingReader`]).
//!
//! Contract of [`RecordingStream`]:
//! - It reads the file front to back through a buffered reader, one record at a time
//!   (opcode u8, length u64 LE, body), never the whole file: memory is one record body (at
//!   most [`MAX_RECORD_LEN`]), one decompressed chunk's messages, and the schema and channel
//!   tables. Bodies are parsed by `mcap::parse_record`; chunks (zstd, lz4 or uncompressed)
//!   are decompressed to their stated size and checked against their CRC.
//! - It checks the data-section CRC at the DataEnd record (when the writer stored one, i.e.
//!   it is not 0) and the closing magic after the footer.
//! - It tells a **torn tail** from **corruption**. Torn ([`RecordingEnd::Torn`]): the file
//!   stops inside a record whose length is plausible, or at a record boundary before the
//!   footer: what a crash or Ctrl-C leaves; every message before the tear is delivered.
//!   Corrupt ([`RecordingEnd::Corrupt`]): a complete record that cannot be right: an
//!   opcode MCAP does not define, a length over [`MAX_RECORD_LEN`] (e.g. 2^48 − 1), a body
//!   that does not parse, a message on a channel never declared, a channel on an undeclared
//!   schema, a chunk or data-section CRC mismatch, bytes after the footer that are not the
//!   magic. The walk stops there; messages of a damaged chunk are not delivered.
//! - Records with opcodes 0x80–0xFF (private records, MCAP spec) are skipped.
//! - Nothing here panics on a damaged file: every problem is an end state or a
//!   [`RecordError`] (I/O, not MCAP at all).

use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use serde::de::DeserializeOwned;

use super::frames::decode_frame;
use super::messages::RunInfo;
use super::packets::PacketBatch;
use super::{topics, RecordError};
use crate::model::MocapFrame;

/// The longest record the reader accepts, bytes (and the largest decompressed chunk). flockd
/// writes 1 MiB chunks; a longer length field in the middle of a file is corruption.
pub const MAX_RECORD_LEN: u64 = 64 * 1024 * 1024;

/// A channel of the recording.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub schema_name: String,
    pub schema_encoding: String,
    /// The schema's bytes: a JSON schema's text (`jsonschema`) or an encoded
    /// `FileDescriptorSet` (`protobuf`).
    pub schema: Vec<u8>,
}

/// One message.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedMessage {
    pub topic: Arc<str>,
    /// The channel's message encoding (`json`, `protobuf`).
    pub encoding: Arc<str>,
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time_ns: u64,
    /// Time since the run start (`log_time` − the run's `start_unix_ns`; `log_time` itself
    /// when the file has no run header).
    pub now: Duration,
    /// Byte offset of the Message record in the file, or of the Chunk that holds it.
    pub offset: u64,
    /// The message bytes (JSON or protobuf, as the channel's `message_encoding` says).
    pub data: Vec<u8>,
}

impl RecordedMessage {
    /// Decode a `/mocap/frames` message, of any format ([`super::frames::decode_frame`]).
    pub fn decode_frame(&self) -> Result<MocapFrame, RecordError> {
        decode_frame(&self.encoding, &self.data).map_err(|detail| RecordError::Decode {
            topic: self.topic.to_string(),
            sequence: self.sequence,
            offset: self.offset,
            detail,
        })
    }

    /// Decode a `/radio/<name>/packets` batch, of formats 2–4 ([`PacketBatch::decode`]).
    pub fn decode_packet_batch(&self) -> Result<PacketBatch, RecordError> {
        PacketBatch::decode(&self.encoding, &self.data).map_err(|detail| RecordError::Decode {
            topic: self.topic.to_string(),
            sequence: self.sequence,
            offset: self.offset,
            detail,
        })
    }

    /// Decode the body of a `json` message.
    pub fn decode<T: DeserializeOwned>(&self) -> Result<T, RecordError> {
        serde_json::from_slice(&self.data).map_err(|e| RecordError::Decode {
            topic: self.topic.to_string(),
            sequence: self.sequence,
            offset: self.offset,
            detail: e.to_string(),
        })
    }
}

/// The last record that was read completely.
#[derive(Debug, Clone, PartialEq)]
pub struct LastGoodRecord {
    /// Byte offset where it starts.
    pub offset: u64,
    /// Byte offset just past it.
    pub end: u64,
    /// e.g. `Message on /mocap/frames #41 at log time … ns` or `Chunk of 812 records`.
    pub description: String,
}

/// How the file ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RecordingEnd {
    /// Footer and closing magic present, every CRC that was stored matches.
    Complete,
    /// The file stops at `offset` (see the module docs); records before it were read.
    Torn {
        offset: u64,
        /// File length in bytes.
        file_len: u64,
        last_good: Option<LastGoodRecord>,
        /// What was found at `offset`.
        detail: String,
        /// True when the tear is after the data section (all messages were read).
        in_summary: bool,
        /// `now` of the last message delivered (zero when none was).
        data_up_to: Duration,
    },
    /// A damaged record at `offset` in the middle of the file (see the module docs); the
    /// walk stopped there.
    Corrupt {
        offset: u64,
        file_len: u64,
        last_good: Option<LastGoodRecord>,
        /// Why the record cannot be right.
        detail: String,
    },
}

impl RecordingEnd {
    /// Whether the file is damaged in the middle (not merely torn or complete).
    pub fn is_corrupt(&self) -> bool {
        matches!(self, RecordingEnd::Corrupt { .. })
    }
}

impl std::fmt::Display for RecordingEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RecordingEnd::Complete => write!(f, "complete"),
            RecordingEnd::Torn {
                offset,
                file_len,
                last_good,
                detail,
                in_summary,
                data_up_to,
            } => {
                write!(
                    f,
                    "torn at byte {offset} of {file_len} ({detail}), data up to {:.3} s",
                    data_up_to.as_secs_f64()
                )?;
                match last_good {
                    Some(g) => write!(
                        f,
                        "; last good record: {} ending at byte {}",
                        g.description, g.end
                    )?,
                    None => write!(f, "; no complete record")?,
                }
                if *in_summary {
                    write!(f, "; all messages are before the tear")?;
                }
                Ok(())
            }
            RecordingEnd::Corrupt {
                offset,
                file_len,
                last_good,
                detail,
            } => {
                write!(f, "corrupt record at byte {offset} of {file_len}: {detail}")?;
                if let Some(g) = last_good {
                    write!(
                        f,
                        "; last good record: {} ending at byte {}",
                        g.description, g.end
                    )?;
                }
                Ok(())
            }
        }
    }
}

const MAGIC: &[u8] = mcap::MAGIC;
const RECORD_HEADER_LEN: u64 = 9;

fn opcode_name(op: u8) -> &'static str {
    match op {
        0x01 => "Header",
        0x02 => "Footer",
        0x03 => "Schema",
        0x04 => "Channel",
        0x05 => "Message",
        0x06 => "Chunk",
        0x07 => "MessageIndex",
        0x08 => "ChunkIndex",
        0x09 => "Attachment",
        0x0A => "AttachmentIndex",
        0x0B => "Statistics",
        0x0C => "Metadata",
        0x0D => "MetadataIndex",
        0x0E => "SummaryOffset",
        0x0F => "DataEnd",
        0x80..=0xFF => "private record",
        _ => "unknown record",
    }
}

/// Why the walk stopped at a record.
enum Stop {
    Torn(String),
    Corrupt(String),
}

/// Schemas and channels declared so far.
#[derive(Default)]
struct Tables {
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    channels: BTreeMap<u16, ChannelInfo>,
    /// Channel id → (topic, message encoding).
    topics: BTreeMap<u16, (Arc<str>, Arc<str>)>,
}

impl Tables {
    fn add_schema(&mut self, header: mcap::records::SchemaHeader, data: &[u8]) -> String {
        let d = format!("Schema {} `{}`", header.id, header.name);
        self.schemas
            .insert(header.id, (header.name, header.encoding, data.to_vec()));
        d
    }

    fn add_channel(&mut self, c: mcap::records::Channel) -> Result<String, Stop> {
        let (schema_name, schema_encoding, schema) = if c.schema_id == 0 {
            Default::default()
        } else {
            self.schemas.get(&c.schema_id).cloned().ok_or_else(|| {
                Stop::Corrupt(format!(
                    "Channel {} `{}` refers to schema {}, never declared",
                    c.id, c.topic, c.schema_id
                ))
            })?
        };
        let d = format!("Channel {} `{}`", c.id, c.topic);
        self.topics.insert(
            c.id,
            (
                Arc::from(c.topic.as_str()),
                Arc::from(c.message_encoding.as_str()),
            ),
        );
        self.channels.insert(
            c.id,
            ChannelInfo {
                id: c.id,
                topic: c.topic,
                message_encoding: c.message_encoding,
                schema_name,
                schema_encoding,
                schema,
            },
        );
        Ok(d)
    }

    fn message(
        &self,
        header: mcap::records::MessageHeader,
        data: &[u8],
        offset: u64,
    ) -> Result<RecordedMessage, Stop> {
        let (topic, encoding) = self
            .topics
            .get(&header.channel_id)
            .cloned()
            .ok_or_else(|| {
                Stop::Corrupt(format!(
                    "Message on channel {}, never declared",
                    header.channel_id
                ))
            })?;
        Ok(RecordedMessage {
            topic,
            encoding,
            channel_id: header.channel_id,
            sequence: header.sequence,
            log_time_ns: header.log_time,
            now: Duration::ZERO,
            offset,
            data: data.to_vec(),
        })
    }
}

/// Streams the messages of a recording in file order; see the module docs. Iterate it, then
/// ask [`RecordingStream::end`] how the file ended.
pub struct RecordingStream<R: Read = BufReader<File>> {
    path: PathBuf,
    input: R,
    file_len: u64,
    /// Offset of the next record.
    pos: u64,
    data_crc: crc32fast::Hasher,
    in_summary: bool,
    tables: Tables,
    pending: VecDeque<RecordedMessage>,
    last_good: Option<LastGoodRecord>,
    run: Option<RunInfo>,
    data_up_to: Duration,
    body: Vec<u8>,
    end: Option<RecordingEnd>,
}

impl std::fmt::Debug for RecordingStream<BufReader<File>> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingStream")
            .field("path", &self.path)
            .field("pos", &self.pos)
            .finish()
    }
}

impl RecordingStream<BufReader<File>> {
    /// Open a recording file for streaming. Errs when the file cannot be read or does not
    /// start like an MCAP file.
    pub fn open(path: &Path) -> Result<Self, RecordError> {
        let io = |source| RecordError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = File::open(path).map_err(io)?;
        let file_len = file.metadata().map_err(io)?.len();
        Self::new(path, BufReader::with_capacity(1 << 16, file), file_len)
    }
}

impl<R: Read> RecordingStream<R> {
    /// Stream `file_len` bytes from `input`; `path` names the file in messages.
    pub fn new(path: &Path, mut input: R, file_len: u64) -> Result<Self, RecordError> {
        let mut head = vec![0u8; MAGIC.len().min(file_len as usize)];
        input
            .read_exact(&mut head)
            .map_err(|source| RecordError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        if head[..] != MAGIC[..head.len()] {
            return Err(RecordError::NotMcap {
                path: path.to_path_buf(),
            });
        }
        let mut data_crc = crc32fast::Hasher::new();
        data_crc.update(&head);
        let mut stream = Self {
            path: path.to_path_buf(),
            input,
            file_len,
            pos: head.len() as u64,
            data_crc,
            in_summary: false,
            tables: Tables::default(),
            pending: VecDeque::new(),
            last_good: None,
            run: None,
            data_up_to: Duration::ZERO,
            body: Vec::new(),
            end: None,
        };
        if head.len() < MAGIC.len() {
            stream.end = Some(stream.torn("file shorter than the MCAP magic".into()));
        }
        Ok(stream)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// How the file ended; `None` until the stream is exhausted.
    pub fn end(&self) -> Option<&RecordingEnd> {
        self.end.as_ref()
    }

    /// The run header, once its message has been streamed (it is the first message).
    pub fn run_info(&self) -> Option<&RunInfo> {
        self.run.as_ref()
    }

    /// The channels declared so far.
    pub fn channels(&self) -> impl Iterator<Item = &ChannelInfo> {
        self.tables.channels.values()
    }

    fn torn(&self, detail: String) -> RecordingEnd {
        RecordingEnd::Torn {
            offset: self.pos,
            file_len: self.file_len,
            last_good: self.last_good.clone(),
            detail,
            in_summary: self.in_summary,
            data_up_to: self.data_up_to,
        }
    }

    fn corrupt(&self, detail: String) -> RecordingEnd {
        RecordingEnd::Corrupt {
            offset: self.pos,
            file_len: self.file_len,
            last_good: self.last_good.clone(),
            detail,
        }
    }

    fn read_exact(&mut self, n: u64) -> Result<(), Stop> {
        self.body.clear();
        // `n` is at most MAX_RECORD_LEN here.
        self.body.resize(n as usize, 0);
        self.input
            .read_exact(&mut self.body)
            .map_err(|e| Stop::Torn(format!("read error: {e}")))
    }

    /// Stamp a message with `now` and note the run header.
    fn deliver(&mut self, mut m: RecordedMessage) -> RecordedMessage {
        if self.run.is_none() && &*m.topic == topics::RUN {
            self.run = m.decode::<RunInfo>().ok();
        }
        let start = self.run.as_ref().map(|r| r.start_unix_ns).unwrap_or(0);
        m.now = Duration::from_nanos(m.log_time_ns.saturating_sub(start));
        self.data_up_to = self.data_up_to.max(m.now);
        m
    }

    /// Read one record; queue its messages. `Ok(true)` at the end of the file.
    fn step(&mut self) -> Result<bool, Stop> {
        let remaining = self.file_len.saturating_sub(self.pos);
        if remaining == 0 {
            return Err(Stop::Torn("end of file without a footer".into()));
        }
        if remaining < RECORD_HEADER_LEN {
            return Err(Stop::Torn(format!(
                "{remaining} bytes of a record header (need 9)"
            )));
        }
        let mut header = [0u8; RECORD_HEADER_LEN as usize];
        self.input
            .read_exact(&mut header)
            .map_err(|e| Stop::Torn(format!("read error: {e}")))?;
        let op = header[0];
        let mut len_bytes = [0u8; 8];
        len_bytes.copy_from_slice(&header[1..]);
        let len = u64::from_le_bytes(len_bytes);
        if op == 0x00 || (0x10..0x80).contains(&op) {
            return Err(Stop::Corrupt(format!(
                "opcode {op:#04x} is not an MCAP record"
            )));
        }
        if len > MAX_RECORD_LEN {
            return Err(Stop::Corrupt(format!(
                "{} record claims {len} bytes, more than the {MAX_RECORD_LEN} a record may have",
                opcode_name(op)
            )));
        }
        let available = remaining - RECORD_HEADER_LEN;
        if len > available {
            return Err(Stop::Torn(format!(
                "{} record of {len} bytes cut short ({available} bytes present)",
                opcode_name(op)
            )));
        }
        self.read_exact(len)?;
        let body = std::mem::take(&mut self.body);
        let result = self.take_record(op, &header, &body);
        self.body = body;
        let (description, done) = result?;
        let end = self.pos + RECORD_HEADER_LEN + len;
        self.last_good = Some(LastGoodRecord {
            offset: self.pos,
            end,
            description,
        });
        self.pos = end;
        if done {
            self.check_closing_magic()?;
        }
        Ok(done)
    }

    /// After the footer: exactly the magic, then the end of the file.
    fn check_closing_magic(&mut self) -> Result<(), Stop> {
        let tail_len = self.file_len - self.pos;
        let mut tail = vec![0u8; tail_len.min(MAGIC.len() as u64 + 1) as usize];
        self.input
            .read_exact(&mut tail)
            .map_err(|e| Stop::Torn(format!("read error: {e}")))?;
        if tail == MAGIC {
            return Ok(());
        }
        if tail.len() < MAGIC.len() && tail[..] == MAGIC[..tail.len()] {
            return Err(Stop::Torn(format!(
                "{} of the {} bytes of the closing magic",
                tail.len(),
                MAGIC.len()
            )));
        }
        Err(Stop::Corrupt(format!(
            "{tail_len} bytes after the footer instead of the closing magic"
        )))
    }

    /// Handle one complete record: (description, end of file reached).
    fn take_record(&mut self, op: u8, header: &[u8], body: &[u8]) -> Result<(String, bool), Stop> {
        use mcap::records::Record;
        if op >= 0x80 {
            self.hash_data(header, body);
            return Ok((format!("private record {op:#04x}"), false));
        }
        let record = mcap::parse_record(op, body).map_err(|e| {
            Stop::Corrupt(format!("{} record does not parse: {e}", opcode_name(op)))
        })?;
        if let Record::DataEnd(d) = &record {
            let computed = self.data_crc.clone().finalize();
            if d.data_section_crc != 0 && d.data_section_crc != computed && !self.in_summary {
                return Err(Stop::Corrupt(format!(
                    "data section CRC mismatch: stored {:#010x}, computed {computed:#010x}",
                    d.data_section_crc
                )));
            }
            self.in_summary = true;
            return Ok(("DataEnd".into(), false));
        }
        self.hash_data(header, body);
        let offset = self.pos;
        let description = match record {
            Record::Footer(_) => return Ok(("Footer".into(), true)),
            Record::Schema { header, data } => self.tables.add_schema(header, &data),
            Record::Channel(c) => self.tables.add_channel(c)?,
            Record::Message { header, data } => {
                let m = self.tables.message(header, &data, offset)?;
                let d = format!("Message on {} #{}", m.topic, m.sequence);
                self.pending.push_back(m);
                d
            }
            Record::Chunk { header, data } => {
                if header.uncompressed_size > MAX_RECORD_LEN {
                    return Err(Stop::Corrupt(format!(
                        "Chunk claims {} uncompressed bytes, more than {MAX_RECORD_LEN}",
                        header.uncompressed_size
                    )));
                }
                let records = decompress_chunk(&header, &data).map_err(Stop::Corrupt)?;
                let mut messages = Vec::new();
                let mut at = 0usize;
                let mut n = 0usize;
                while at < records.len() {
                    let (op, body) = inner_record(&records, at)
                        .ok_or_else(|| Stop::Corrupt(format!("Chunk record {n} is cut short")))?;
                    at += RECORD_HEADER_LEN as usize + body.len();
                    let inner = mcap::parse_record(op, body).map_err(|e| {
                        Stop::Corrupt(format!("Chunk record {n} does not parse: {e}"))
                    })?;
                    match inner {
                        Record::Schema { header, data } => {
                            self.tables.add_schema(header, &data);
                        }
                        Record::Channel(c) => {
                            self.tables.add_channel(c)?;
                        }
                        Record::Message { header, data } => {
                            messages.push(self.tables.message(header, &data, offset)?);
                        }
                        other => {
                            return Err(Stop::Corrupt(format!(
                                "Chunk record {n} is a {}, not a Schema, Channel or Message",
                                opcode_name(other.opcode())
                            )))
                        }
                    }
                    n += 1;
                }
                self.pending.extend(messages);
                format!("Chunk of {n} records")
            }
            other => opcode_name(other.opcode()).to_string(),
        };
        Ok((description, false))
    }

    fn hash_data(&mut self, header: &[u8], body: &[u8]) {
        if !self.in_summary {
            self.data_crc.update(header);
            self.data_crc.update(body);
        }
    }
}

/// A chunk's records, decompressed and checked against the chunk's size and CRC.
fn decompress_chunk(header: &mcap::records::ChunkHeader, data: &[u8]) -> Result<Vec<u8>, String> {
    // `uncompressed_size` is at most MAX_RECORD_LEN here.
    let size = header.uncompressed_size as usize;
    let records = match header.compression.as_str() {
        "" => data.to_vec(),
        "zstd" => zstd::bulk::decompress(data, size)
            .map_err(|e| format!("Chunk does not decompress (zstd): {e}"))?,
        "lz4" => {
            let mut out = Vec::with_capacity(size);
            lz4::Decoder::new(data)
                .and_then(|d| d.take(size as u64 + 1).read_to_end(&mut out))
                .map_err(|e| format!("Chunk does not decompress (lz4): {e}"))?;
            out
        }
        other => {
            return Err(format!(
                "Chunk compressed with `{other}`, which flockd cannot read"
            ))
        }
    };
    if records.len() != size {
        return Err(format!(
            "Chunk decompresses to {} bytes, its header says {size}",
            records.len()
        ));
    }
    let computed = crc32fast::hash(&records);
    if header.uncompressed_crc != 0 && header.uncompressed_crc != computed {
        return Err(format!(
            "Chunk CRC mismatch: stored {:#010x}, computed {computed:#010x}",
            header.uncompressed_crc
        ));
    }
    Ok(records)
}

/// The record at `at` of a chunk's records: (opcode, body), `None` when cut short.
fn inner_record(records: &[u8], at: usize) -> Option<(u8, &[u8])> {
    let header = records.get(at..at.checked_add(RECORD_HEADER_LEN as usize)?)?;
    let mut len = [0u8; 8];
    len.copy_from_slice(&header[1..]);
    let start = at + RECORD_HEADER_LEN as usize;
    let end = start.checked_add(usize::try_from(u64::from_le_bytes(len)).ok()?)?;
    Some((header[0], records.get(start..end)?))
}

impl<R: Read> Iterator for RecordingStream<R> {
    type Item = RecordedMessage;

    fn next(&mut self) -> Option<RecordedMessage> {
        loop {
            if let Some(m) = self.pending.pop_front() {
                return Some(self.deliver(m));
            }
            if self.end.is_some() {
                return None;
            }
            self.end = Some(match self.step() {
                Ok(false) => continue,
                Ok(true) => RecordingEnd::Complete,
                Err(Stop::Torn(detail)) => self.torn(detail),
                Err(Stop::Corrupt(detail)) => self.corrupt(detail),
            });
        }
    }
}

/// A recording read into memory (tests and small files; `replay` streams instead).
#[derive(Debug, Clone)]
pub struct RecordingReader {
    path: PathBuf,
    channels: BTreeMap<u16, ChannelInfo>,
    messages: Vec<RecordedMessage>,
    run: Option<RunInfo>,
    end: RecordingEnd,
}

impl RecordingReader {
    /// Read a recording file. A torn or corrupt end is not an error (see [`Self::end`]);
    /// an unreadable file or a file that is not MCAP is.
    pub fn open(path: &Path) -> Result<Self, RecordError> {
        Self::collect(RecordingStream::open(path)?)
    }

    /// Parse recording bytes; `path` is used in messages only.
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Self, RecordError> {
        Self::collect(RecordingStream::new(path, bytes, bytes.len() as u64)?)
    }

    fn collect<R: Read>(mut stream: RecordingStream<R>) -> Result<Self, RecordError> {
        let messages: Vec<RecordedMessage> = stream.by_ref().collect();
        let end = stream.end.take().unwrap_or(RecordingEnd::Complete);
        Ok(Self {
            path: stream.path,
            channels: stream.tables.channels,
            messages,
            run: stream.run,
            end,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Every message in file order.
    pub fn messages(&self) -> &[RecordedMessage] {
        &self.messages
    }

    /// Messages on one topic, in file order.
    pub fn messages_on<'a>(
        &'a self,
        topic: &'a str,
    ) -> impl Iterator<Item = &'a RecordedMessage> + 'a {
        self.messages.iter().filter(move |m| &*m.topic == topic)
    }

    /// Decode every message on `topic` as `T`, with its `now`.
    /// The mocap frames of `/mocap/frames` with their times, of any format.
    pub fn mocap_frames(&self) -> Result<Vec<(Duration, MocapFrame)>, RecordError> {
        self.messages_on(topics::MOCAP_FRAMES)
            .map(|m| m.decode_frame().map(|f| (m.now, f)))
            .collect()
    }

    pub fn decode_all<T: DeserializeOwned>(
        &self,
        topic: &str,
    ) -> Result<Vec<(Duration, T)>, RecordError> {
        self.messages_on(topic)
            .map(|m| m.decode::<T>().map(|v| (m.now, v)))
            .collect()
    }

    pub fn channels(&self) -> impl Iterator<Item = &ChannelInfo> {
        self.channels.values()
    }

    pub fn channel(&self, topic: &str) -> Option<&ChannelInfo> {
        self.channels.values().find(|c| c.topic == topic)
    }

    /// The run header, when the file has one (every flockd recording does).
    pub fn run_info(&self) -> Option<&RunInfo> {
        self.run.as_ref()
    }

    /// The run header, or an error naming the file.
    pub fn require_run_info(&self) -> Result<&RunInfo, RecordError> {
        self.run
            .as_ref()
            .ok_or_else(|| RecordError::MissingRunInfo {
                path: self.path.clone(),
                topic: topics::RUN.into(),
            })
    }

    pub fn end(&self) -> &RecordingEnd {
        &self.end
    }

    pub fn is_complete(&self) -> bool {
        self.end == RecordingEnd::Complete
    }
}
