//! Report errors: which file, what went wrong, where in it.

use std::path::PathBuf;

use crate::flocking::plots::PlotError;
use crate::record::RecordError;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The recording cannot be read: not there, not MCAP, corrupt (with the byte offset), or
    /// without a run header.
    #[error("{0}")]
    Recording(#[from] RecordError),
    /// A message that does not decode as its topic's type.
    #[error("{path}: {source}")]
    Message {
        path: PathBuf,
        #[source]
        source: RecordError,
    },
    /// An output file exists and `--force` was not given.
    #[error("{path}: already exists (use --force to overwrite the report's files)")]
    Exists { path: PathBuf },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Plot {
        path: PathBuf,
        #[source]
        source: PlotError,
    },
}
