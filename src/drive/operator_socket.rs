//! The operator socket, both ends: the daemon side ([`bind`], [`serve`]) that `flockd fly`
//! runs, and the client ([`request`]) that `flockd ctl` uses.
//!
//! Protocol (one job: the operator socket, both ends): newline-delimited JSON on a Unix
//! stream socket. A request is `{"request": "status" | "land" | "estop" | "takeoff"}`; the
//! answer is one [`Response`] line. A connection may carry several requests. Lines longer
//! than [`MAX_LINE`] bytes or that are not a request get `{"ok": false, "error": …}` and the
//! connection stays usable; nothing a client sends can stop the daemon.
//!
//! Trust (there is no network listener):
//! - where the socket lives and what [`bind`] may replace: [`super::socket_path`] (default
//!   `$XDG_RUNTIME_DIR/flockd.sock`, else `/tmp/flockd-<uid>/flockd.sock`; a directory
//!   nobody else can write; only a stale socket of ours is ever removed). The socket itself
//!   is made owner-only (0600);
//! - peers: both ends read the other's uid from the kernel (`SO_PEERCRED`). The daemon
//!   serves only its own uid and root ([`PeerRule`]); another uid gets one error line and
//!   the connection is closed. The client talks only to a daemon of its own uid
//!   ([`CtlError::WrongDaemon`]) and sends nothing to any other;
//! - load: at most [`MAX_CONNECTIONS`] connections are kept; a newer one closes the oldest
//!   (as soon as it is between requests), so a fresh `flockd ctl` is always heard, and past
//!   twice that many (every connection waiting on the core) new ones are closed unanswered.
//!   A connection that sends no complete request for [`IDLE_TIMEOUT`], or does not take its
//!   answer within that time, is closed. A failed
//!   accept (e.g. out of file descriptors) waits [`ACCEPT_BACKOFF`] before the next, so the
//!   server never spins. The flight loop runs on its own thread and never waits on the
//!   socket.

use std::collections::VecDeque;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use serde::{Deserialize, Serialize};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::{UnixListener, UnixStream};
use tokio::sync::{mpsc, oneshot, watch};

use super::socket_path::{own_uid, prepare};
use crate::station::io::StatusReport;

/// Longest request line accepted, bytes.
pub const MAX_LINE: usize = 4096;
/// How long `flockd ctl` waits for the daemon.
pub const CLIENT_TIMEOUT: Duration = Duration::from_secs(3);
/// Connections the daemon keeps open at once (see the module docs).
pub const MAX_CONNECTIONS: usize = 32;
/// A connection without a complete request for this long is closed.
pub const IDLE_TIMEOUT: Duration = Duration::from_secs(30);
/// Pause after a failed accept.
pub const ACCEPT_BACKOFF: Duration = Duration::from_millis(50);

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
    #[error("{path}: {reason}; the operator socket's directory must be a real directory of yours (or root's) that nobody else can write")]
    UnsafeDir { path: PathBuf, reason: String },
    #[error("{path}: {what} is in the way of the operator socket; flockd leaves it alone (remove it or choose another socket path)")]
    Occupied { path: PathBuf, what: String },
    #[error("{path}: the daemon there runs as uid {daemon}, not as uid {expected}; nothing sent")]
    WrongDaemon {
        path: PathBuf,
        daemon: u32,
        expected: u32,
    },
}

fn socket_err(path: &Path, e: impl std::fmt::Display) -> CtlError {
    CtlError::Socket {
        path: path.to_path_buf(),
        detail: e.to_string(),
    }
}

/// Bind the operator socket at `path` with mode 0600, after [`prepare`] checked its
/// directory and cleared a stale socket of ours. Must be called inside a tokio runtime.
pub fn bind(path: &Path) -> Result<UnixListener, CtlError> {
    prepare(path, own_uid())?;
    let listener = UnixListener::bind(path).map_err(|e| socket_err(path, e))?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))
        .map_err(|e| socket_err(path, e))?;
    Ok(listener)
}

/// Which peers the daemon serves: processes running as one of `uids`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PeerRule {
    pub uids: Vec<u32>,
}

impl PeerRule {
    /// This process's uid and root: what `flockd fly` serves.
    pub fn own() -> Self {
        let own = own_uid();
        PeerRule {
            uids: if own == 0 { vec![0] } else { vec![own, 0] },
        }
    }

    pub fn allows(&self, uid: u32) -> bool {
        self.uids.contains(&uid)
    }
}

impl std::fmt::Display for PeerRule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let uids: Vec<String> = self.uids.iter().map(|u| format!("uid {u}")).collect();
        f.write_str(&uids.join(", "))
    }
}

/// How [`serve_with`] guards the daemon; [`ServeLimits::default`] is what `flockd fly` uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServeLimits {
    pub peers: PeerRule,
    /// Connections kept open; a newer one closes the oldest.
    pub max_connections: usize,
    /// A connection without a complete request for this long is closed.
    pub idle_timeout: Duration,
}

impl Default for ServeLimits {
    fn default() -> Self {
        ServeLimits {
            peers: PeerRule::own(),
            max_connections: MAX_CONNECTIONS,
            idle_timeout: IDLE_TIMEOUT,
        }
    }
}

/// Serve operator connections until `shutdown` becomes true, with the default limits.
/// Each request goes to `requests`; its answer is written back. When the core is gone,
/// requests are answered with an error.
pub async fn serve(
    listener: UnixListener,
    requests: mpsc::Sender<OperatorRequest>,
    shutdown: watch::Receiver<bool>,
) {
    serve_with(listener, requests, shutdown, ServeLimits::default()).await
}

/// As [`serve`], with explicit limits.
pub async fn serve_with(
    listener: UnixListener,
    requests: mpsc::Sender<OperatorRequest>,
    mut shutdown: watch::Receiver<bool>,
    limits: ServeLimits,
) {
    // One close signal per kept connection, oldest first (dropping it closes the
    // connection once it is between requests); `running` has one clone per connection task.
    let mut kept: VecDeque<oneshot::Sender<()>> = VecDeque::new();
    let running = Arc::new(());
    loop {
        tokio::select! {
            accepted = listener.accept() => {
                let stream = match accepted {
                    Ok((stream, _)) => stream,
                    Err(_) => {
                        tokio::time::sleep(ACCEPT_BACKOFF).await;
                        continue;
                    }
                };
                match stream.peer_cred() {
                    Ok(peer) if limits.peers.allows(peer.uid()) => {}
                    Ok(peer) => {
                        refuse(stream, &format!(
                            "uid {} may not use this socket (it serves {})",
                            peer.uid(),
                            limits.peers
                        ));
                        continue;
                    }
                    Err(_) => continue,
                }
                kept.retain(|close| !close.is_closed());
                // `running` counts itself too, so this is: twice the cap of connection tasks
                // still running (kept ones, and closed ones still waiting on the core).
                if Arc::strong_count(&running) > 2 * limits.max_connections {
                    continue;
                }
                while kept.len() >= limits.max_connections {
                    kept.pop_front();
                }
                let (close_tx, close_rx) = oneshot::channel();
                kept.push_back(close_tx);
                let connection = Connection {
                    requests: requests.clone(),
                    shutdown: shutdown.clone(),
                    close: close_rx,
                    idle_timeout: limits.idle_timeout,
                    _running: running.clone(),
                };
                tokio::spawn(connection.handle(stream));
            }
            changed = shutdown.changed() => {
                if changed.is_err() || *shutdown.borrow() {
                    return;
                }
            }
        }
    }
}

/// Tell a refused peer why, if its socket takes the line at once, and close.
fn refuse(stream: UnixStream, why: &str) {
    use std::io::Write;
    let mut text = serde_json::to_vec(&Response::error(why)).unwrap_or_default();
    text.push(b'\n');
    // The std socket stays non-blocking: a full buffer loses the line, never the server.
    if let Ok(stream) = stream.into_std() {
        let _ = (&stream).write(&text);
    }
}

/// One accepted connection and what ends it.
struct Connection {
    requests: mpsc::Sender<OperatorRequest>,
    shutdown: watch::Receiver<bool>,
    /// Resolves (its sender dropped) when the server wants this connection closed.
    close: oneshot::Receiver<()>,
    idle_timeout: Duration,
    _running: Arc<()>,
}

impl Connection {
    async fn handle(mut self, stream: UnixStream) {
        let (read, mut write) = stream.into_split();
        let mut reader = BufReader::new(read);
        let mut line = Vec::new();
        loop {
            line.clear();
            // A request already sent wins over a close signal that arrives with it.
            let read = tokio::select! {
                biased;
                r = tokio::time::timeout(self.idle_timeout, read_line_limited(&mut reader, &mut line)) => match r {
                    Ok(r) => r,
                    Err(_) => return,
                },
                _ = &mut self.close => return,
                _ = self.shutdown.changed() => return,
            };
            let response = match read {
                Ok(LineRead::Eof) | Err(_) => return,
                Ok(LineRead::TooLong) => {
                    Response::error(format!("request longer than {MAX_LINE} bytes"))
                }
                Ok(LineRead::Line) => match serde_json::from_slice::<Request>(&line) {
                    Err(e) => Response::error(format!(
                        "bad request: {e} (expected {{\"request\": \"status\"|\"land\"|\"estop\"|\"takeoff\"}})"
                    )),
                    Ok(request) => self.ask_core(request).await,
                },
            };
            let mut text =
                serde_json::to_vec(&response).unwrap_or_else(|_| b"{\"ok\":false}".to_vec());
            text.push(b'\n');
            // A client that stops reading is treated as idle too.
            match tokio::time::timeout(self.idle_timeout, write.write_all(&text)).await {
                Ok(Ok(())) => {}
                Ok(Err(_)) | Err(_) => return,
            }
        }
    }

    async fn ask_core(&self, request: Request) -> Response {
        let (tx, rx) = oneshot::channel();
        if self
            .requests
            .send(OperatorRequest { request, reply: tx })
            .await
            .is_err()
        {
            return Response::error("the flight is over");
        }
        rx.await
            .unwrap_or_else(|_| Response::error("the flight is over"))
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

/// Send one request to the daemon at `path` and wait for its answer; only a daemon of
/// this process's uid is talked to.
pub async fn request(path: &Path, request: Request) -> Result<Response, CtlError> {
    request_from(path, request, own_uid()).await
}

/// As [`request`], to a daemon that must run as `daemon_uid` (checked with `SO_PEERCRED`
/// before anything is sent).
pub async fn request_from(
    path: &Path,
    request: Request,
    daemon_uid: u32,
) -> Result<Response, CtlError> {
    let exchange = async {
        let mut stream = UnixStream::connect(path)
            .await
            .map_err(|e| socket_err(path, format!("{e} (is `flockd fly` running?)")))?;
        let peer = stream.peer_cred().map_err(|e| socket_err(path, e))?.uid();
        if peer != daemon_uid {
            return Err(CtlError::WrongDaemon {
                path: path.to_path_buf(),
                daemon: peer,
                expected: daemon_uid,
            });
        }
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
