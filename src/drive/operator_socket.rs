//! The operator socket, both ends: the daemon side ([`bind`], [`serve`]) that `flockd fly`
//! runs, and the client ([`request`]) that `flockd ctl` uses.
//!
//! Protocol (one job: the operator socket, both ends): newline-delimited JSON on a Unix
//! stream socket. A request is `{"request": "status" | "land" | "estop" | "takeoff"}`; the
//! answer is one [`Response`] line. A connection may carry several requests. Lines longer
//! than [`MAX_LINE`] bytes or that are not a request get `{"ok": false, "error": …}` and the
//! connection stays usable; nothing a client sends can stop the daemon.
//!
//! Security: the socket is created with owner-only permissions (0600) and there is no
//! network listener. Path: `[operator] socket` in the config, else
//! `$XDG_RUNTIME_DIR/flockd.sock`, else `/tmp/flockd-<uid>.sock`. A stale socket file (no
//! daemon answering) is replaced; a live one makes [`bind`] fail (one daemon per socket).

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::{UnixListener, UnixStream};
use tokio::sync::{mpsc, oneshot, watch};

use crate::station::io::StatusReport;

/// Longest request line accepted, bytes.
pub const MAX_LINE: usize = 4096;
/// How long `flockd ctl` waits for the daemon.
pub const CLIENT_TIMEOUT: Duration = Duration::from_secs(3);

/// A request line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "request", rename_all = "snake_case")]
pub enum Request {
    Status,
    Land,
    Estop,
    Takeoff,
}

/// An answer line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Response {
    pub ok: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// What the daemon did (`landing`, `emergency stop sent`, …).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub status: Option<StatusReport>,
}

impl Response {
    pub fn done(message: impl Into<String>) -> Self {
        Self {
            ok: true,
            error: None,
            message: Some(message.into()),
            status: None,
        }
    }
    pub fn error(error: impl Into<String>) -> Self {
        Self {
            ok: false,
            error: Some(error.into()),
            message: None,
            status: None,
        }
    }
    pub fn status(report: StatusReport) -> Self {
        Self {
            ok: true,
            error: None,
            message: None,
            status: Some(report),
        }
    }
}

/// One request handed to the daemon's core, with the slot for its answer.
#[derive(Debug)]
pub struct OperatorRequest {
    pub request: Request,
    pub reply: oneshot::Sender<Response>,
}

#[derive(Debug, thiserror::Error)]
pub enum CtlError {
    #[error("{path}: {detail}")]
    Socket { path: PathBuf, detail: String },
    #[error("{path}: another flockd is already listening on this socket")]
    InUse { path: PathBuf },
    #[error("{path}: no answer within {secs} s")]
    Timeout { path: PathBuf, secs: u64 },
    #[error("{path}: bad answer from the daemon: {detail}")]
    BadAnswer { path: PathBuf, detail: String },
}

fn socket_err(path: &Path, e: impl std::fmt::Display) -> CtlError {
    CtlError::Socket {
        path: path.to_path_buf(),
        detail: e.to_string(),
    }
}

/// Bind the operator socket at `path` with mode 0600 (replacing a stale socket file).
/// Must be called inside a tokio runtime.
pub fn bind(path: &Path) -> Result<UnixListener, CtlError> {
    if path.exists() {
        match std::os::unix::net::UnixStream::connect(path) {
            Ok(_) => {
                return Err(CtlError::InUse {
                    path: path.to_path_buf(),
                })
            }
            Err(_) => std::fs::remove_file(path).map_err(|e| socket_err(path, e))?,
        }
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| socket_err(dir, e))?;
    }
    let listener = UnixListener::bind(path).map_err(|e| socket_err(path, e))?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))
        .map_err(|e| socket_err(path, e))?;
    Ok(listener)
}

/// Serve operator connections until `shutdown` becomes true. Each request goes to
/// `requests`; its answer is written back. When the core is gone, requests are answered
/// with an error.
pub async fn serve(
    listener: UnixListener,
    requests: mpsc::Sender<OperatorRequest>,
    mut shutdown: watch::Receiver<bool>,
) {
    loop {
        tokio::select! {
            accepted = listener.accept() => {
                if let Ok((stream, _)) = accepted {
                    let requests = requests.clone();
                    let shutdown = shutdown.clone();
                    tokio::spawn(handle_connection(stream, requests, shutdown));
                }
            }
            changed = shutdown.changed() => {
                if changed.is_err() || *shutdown.borrow() {
                    return;
                }
            }
        }
    }
}

async fn handle_connection(
    stream: UnixStream,
    requests: mpsc::Sender<OperatorRequest>,
    mut shutdown: watch::Receiver<bool>,
) {
    let (read, mut write) = stream.into_split();
    let mut reader = BufReader::new(read);
    let mut line = Vec::new();
    loop {
        line.clear();
        let read = tokio::select! {
            r = read_line_limited(&mut reader, &mut line) => r,
            _ = shutdown.changed() => return,
        };
        let response = match read {
            Ok(LineRead::Eof) | Err(_) => return,
            Ok(LineRead::TooLong) => Response::error(format!("request longer than {MAX_LINE} bytes")),
            Ok(LineRead::Line) => match serde_json::from_slice::<Request>(&line) {
                Err(e) => Response::error(format!(
                    "bad request: {e} (expected {{\"request\": \"status\"|\"land\"|\"estop\"|\"takeoff\"}})"
                )),
                Ok(request) => {
                    let (tx, rx) = oneshot::channel();
                    if requests.send(OperatorRequest { request, reply: tx }).await.is_err() {
                        Response::error("the flight is over")
                    } else {
                        rx.await.unwrap_or_else(|_| Response::error("the flight is over"))
                    }
                }
            },
        };
        let mut text = serde_json::to_vec(&response).unwrap_or_else(|_| b"{\"ok\":false}".to_vec());
        text.push(b'\n');
        if write.write_all(&text).await.is_err() {
            return;
        }
    }
}

enum LineRead {
    Line,
    TooLong,
    Eof,
}

/// Read one `\n`-terminated line of at most [`MAX_LINE`] bytes (a longer one is consumed
/// and reported, never buffered whole).
async fn read_line_limited<R: tokio::io::AsyncBufRead + Unpin>(
    reader: &mut R,
    line: &mut Vec<u8>,
) -> std::io::Result<LineRead> {
    let mut too_long = false;
    loop {
        let buf = reader.fill_buf().await?;
        if buf.is_empty() {
            return Ok(if line.is_empty() && !too_long {
                LineRead::Eof
            } else if too_long {
                LineRead::TooLong
            } else {
                LineRead::Line
            });
        }
        let (chunk, found) = match buf.iter().position(|b| *b == b'\n') {
            Some(i) => (&buf[..i], Some(i + 1)),
            None => (buf, None),
        };
        if !too_long {
            if line.len() + chunk.len() > MAX_LINE {
                too_long = true;
                line.clear();
            } else {
                line.extend_from_slice(chunk);
            }
        }
        let consumed = found.unwrap_or(buf.len());
        reader.consume(consumed);
        if found.is_some() {
            return Ok(if too_long {
                LineRead::TooLong
            } else {
                LineRead::Line
            });
        }
    }
}

/// Send one request to the daemon at `path` and wait for its answer.
pub async fn request(path: &Path, request: Request) -> Result<Response, CtlError> {
    let exchange = async {
        let mut stream = UnixStream::connect(path)
            .await
            .map_err(|e| socket_err(path, format!("{e} (is `flockd fly` running?)")))?;
        let mut text = serde_json::to_vec(&request).map_err(|e| socket_err(path, e))?;
        text.push(b'\n');
        stream
            .write_all(&text)
            .await
            .map_err(|e| socket_err(path, e))?;
        let mut reader = BufReader::new(stream);
        let mut line = String::new();
        reader
            .read_line(&mut line)
            .await
            .map_err(|e| socket_err(path, e))?;
        serde_json::from_str::<Response>(&line).map_err(|e| CtlError::BadAnswer {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })
    };
    match tokio::time::timeout(CLIENT_TIMEOUT, exchange).await {
        Ok(r) => r,
        Err(_) => Err(CtlError::Timeout {
            path: path.to_path_buf(),
            secs: CLIENT_TIMEOUT.as_secs(),
        }),
    }
}
