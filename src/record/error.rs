//! Recording errors: which file, which topic or record, what went wrong.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: MCAP: {detail}")]
    Mcap { path: PathBuf, detail: String },
    #[error("{path}: not an MCAP file (bad magic at byte 0)")]
    NotMcap { path: PathBuf },
    #[error("topic {topic}: cannot encode message as JSON: {detail}")]
    Encode { topic: String, detail: String },
    #[error("topic {topic}, message {sequence} (record at byte {offset}): {detail}")]
    Decode {
        topic: String,
        sequence: u32,
        offset: u64,
        detail: String,
    },
    #[error("{path}: {end}")]
    Corrupt {
        path: PathBuf,
        /// Always a [`super::RecordingEnd::Corrupt`].
        end: Box<super::RecordingEnd>,
    },
    #[error("{path}: already exists; a recording is never overwritten (choose another path)")]
    Exists { path: PathBuf },
    #[error("{path}: no {topic} message: not a flockd recording")]
    MissingRunInfo { path: PathBuf, topic: String },
}
