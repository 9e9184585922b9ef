//! The MCAP writer: one file per run, compressed chunks with indexes, a chunk closed at
//! least every second.

use std::collections::{BTreeMap, HashMap};
use std::fs::{File, OpenOptions};
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use super::messages::RunInfo;
use super::schema::RecordMessage;
use super::{topics, RecordError, FORMAT_VERSION, LIBRARY, PROFILE};
use crate::config::{FlockdConfig, RecordingCompression};

/// At most this much of `now` passes between two flushes to the file (each closes a chunk).
pub const FLUSH_INTERVAL: Duration = Duration::from_secs(1);

/// Uncompressed size at which a chunk is closed before its second is over, bytes.
pub const CHUNK_SIZE: u64 = 1024 * 1024;

/// Refuse `path` when something is there already: a recording is never overwritten. Drivers
/// call this before they create anything; [`Recorder::create_with`] opens the file
/// exclusively as well, so a file that appears in between is refused too.
pub fn refuse_existing(path: &Path) -> Result<(), RecordError> {
    if path.exists() || path.symlink_metadata().is_ok() {
        return Err(RecordError::Exists {
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

/// `log_time` of a message at `now` in a run that started at `start_unix_ns`.
pub(super) fn log_time(start_unix_ns: u64, now: Duration) -> u64 {
    start_unix_ns.saturating_add(u64::try_from(now.as_nanos()).unwrap_or(u64::MAX))
}

struct Channel {
    id: u16,
    next_sequence: u32,
}

/// Writes one recording. See the module docs for the file layout and flush guarantee.
pub struct Recorder {
    path: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    channels: HashMap<String, Channel>,
    start_unix_ns: u64,
    last_flush: Duration,
    messages_written: u64,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("messages_written", &self.messages_written)
            .finish()
    }
}

fn mcap_err(path: &Path, e: mcap::McapError) -> RecordError {
    match e {
        mcap::McapError::Io(source) => RecordError::Io {
            path: path.to_path_buf(),
            source,
        },
        other => RecordError::Mcap {
            path: path.to_path_buf(),
            detail: other.to_string(),
        },
    }
}

impl Recorder {
    /// Create `path` (and its parent directory), write the header and the `/flockd/run`
    /// message with `config`; the run starts now (wall clock). Chunks are compressed as
    /// `config.recording.compression` says. Errs with [`RecordError::Exists`] when `path`
    /// exists (never truncated).
    pub fn create(path: &Path, config: &FlockdConfig) -> Result<Self, RecordError> {
        let start = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        Self::create_with(path, config, "unknown", "", start)
    }

    /// Like [`Recorder::create`] with the driver name, config source and start time given.
    pub fn create_with(
        path: &Path,
        config: &FlockdConfig,
        driver: &str,
        config_source: &str,
        start_unix_ns: u64,
    ) -> Result<Self, RecordError> {
        refuse_existing(path)?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| RecordError::Io {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(|source| match source.kind() {
                std::io::ErrorKind::AlreadyExists => RecordError::Exists {
                    path: path.to_path_buf(),
                },
                _ => RecordError::Io {
                    path: path.to_path_buf(),
                    source,
                },
            })?;
        let compression = match config.recording.compression {
            RecordingCompression::Zstd => Some(mcap::Compression::Zstd),
            RecordingCompression::Lz4 => Some(mcap::Compression::Lz4),
            RecordingCompression::None => None,
        };
        // Chunks are built in memory and written whole (no seeking back to patch a chunk
        // header), so a crash tears the file at a record instead of leaving a placeholder.
        let options = mcap::WriteOptions::new()
            .use_chunks(true)
            .disable_seeking(true)
            .chunk_size(Some(CHUNK_SIZE))
            .compression(compression)
            // zstd level 6: on format 4's mostly protobuf chunks (float32 mocap noise,
            // protobuf doubles, JSON events) 9 % smaller than level 1 and 5 % smaller than
            // level 3, for about 2.5 times level 3's time (on the writer thread); lz4 level 1.
            .compression_level(match config.recording.compression {
                RecordingCompression::Zstd => 6,
                _ => 1,
            })
            .compression_threads(0)
            .profile(PROFILE)
            .library(LIBRARY);
        let writer = options
            .create(BufWriter::new(file))
            .map_err(|e| mcap_err(path, e))?;
        let mut recorder = Self {
            path: path.to_path_buf(),
            writer: Some(writer),
            channels: HashMap::new(),
            start_unix_ns,
            last_flush: Duration::ZERO,
            messages_written: 0,
        };
        let config_toml = config.to_toml_string().map_err(|e| RecordError::Encode {
            topic: topics::RUN.into(),
            detail: e.to_string(),
        })?;
        let info = RunInfo {
            start_unix_ns,
            flockd_version: env!("CARGO_PKG_VERSION").into(),
            driver: driver.into(),
            config_source: config_source.into(),
            config_toml,
            recording_format: FORMAT_VERSION,
        };
        recorder.write_typed(topics::RUN, Duration::ZERO, &info)?;
        recorder.flush()?;
        Ok(recorder)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Wall-clock start of the run, ns since the Unix epoch.
    pub fn start_unix_ns(&self) -> u64 {
        self.start_unix_ns
    }

    /// `log_time` of a message written at `now`.
    pub fn unix_ns_at(&self, now: Duration) -> u64 {
        log_time(self.start_unix_ns, now)
    }

    pub fn messages_written(&self) -> u64 {
        self.messages_written
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, RecordError> {
        let path = self.path.clone();
        self.writer.as_mut().ok_or(RecordError::Mcap {
            path,
            detail: "recorder already finished".into(),
        })
    }

    fn channel_for<T: RecordMessage>(&mut self, topic: &str) -> Result<u16, RecordError> {
        if let Some(c) = self.channels.get(topic) {
            return Ok(c.id);
        }
        let schema_bytes = T::schema_data();
        let path = self.path.clone();
        let w = self.writer()?;
        let schema_id = w
            .add_schema(T::SCHEMA_NAME, T::SCHEMA_ENCODING, &schema_bytes)
            .map_err(|e| mcap_err(&path, e))?;
        let id = w
            .add_channel(schema_id, topic, T::MESSAGE_ENCODING, &BTreeMap::new())
            .map_err(|e| mcap_err(&path, e))?;
        self.channels.insert(
            topic.to_string(),
            Channel {
                id,
                next_sequence: 0,
            },
        );
        Ok(id)
    }

    fn write_bytes(
        &mut self,
        topic: &str,
        channel_id: u16,
        now: Duration,
        data: &[u8],
    ) -> Result<(), RecordError> {
        let log_time = self.unix_ns_at(now);
        let sequence = match self.channels.get_mut(topic) {
            Some(c) => {
                let s = c.next_sequence;
                c.next_sequence = c.next_sequence.wrapping_add(1);
                s
            }
            None => 0,
        };
        let path = self.path.clone();
        self.writer()?
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence,
                    log_time,
                    publish_time: log_time,
                },
                data,
            )
            .map_err(|e| mcap_err(&path, e))?;
        self.messages_written += 1;
        if now.saturating_sub(self.last_flush) >= FLUSH_INTERVAL {
            self.flush()?;
            self.last_flush = now;
        }
        Ok(())
    }

    /// Write `value` on `topic` at `now`, encoded as its type says; its type's schema
    /// ([`RecordMessage`]) is declared with the topic's channel.
    pub fn write_typed<T: RecordMessage>(
        &mut self,
        topic: &str,
        now: Duration,
        value: &T,
    ) -> Result<(), RecordError> {
        let data = value.encode().map_err(|detail| RecordError::Encode {
            topic: topic.into(),
            detail,
        })?;
        self.write_encoded::<T>(topic, now, &data)
    }

    /// Write a message of type `T` already encoded ([`RecordMessage::encode`]) on `topic`
    /// at `now`; the topic's channel is declared with `T`'s schema when it is new.
    pub fn write_encoded<T: RecordMessage>(
        &mut self,
        topic: &str,
        now: Duration,
        data: &[u8],
    ) -> Result<(), RecordError> {
        let id = self.channel_for::<T>(topic)?;
        self.write_bytes(topic, id, now, data)
    }

    /// Push everything written so far to the file.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        let path = self.path.clone();
        self.writer()?.flush().map_err(|e| mcap_err(&path, e))
    }

    /// Write the summary and footer and close the file; returns its path.
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        let path = self.path.clone();
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|e| mcap_err(&path, e))?;
            let mut inner = w.into_inner();
            std::io::Write::flush(&mut inner).map_err(|source| RecordError::Io {
                path: path.clone(),
                source,
            })?;
        }
        Ok(path)
    }
}
