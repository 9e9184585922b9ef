//! The operator socket protocol on a real Unix socket in a temp dir: requests and answers,
//! the peer uid checks of both ends, and the connection limits.

use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::time::Duration;

use flockd::config::FlockdConfig;
use flockd::drive::operator_socket::{
    bind, request, request_from, serve, serve_with, CtlError, OperatorRequest, PeerRule, Request,
    Response, ServeLimits, IDLE_TIMEOUT, MAX_CONNECTIONS,
};
use flockd::drive::socket_path::own_uid;
use flockd::station::{Station, StationOptions};
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::UnixStream;
use tokio::sync::{mpsc, watch};

/// A stand-in core: answers status from a real `Station`, records the other commands.
async fn core(mut rx: mpsc::Receiver<OperatorRequest>, seen: mpsc::UnboundedSender<Request>) {
    let config = FlockdConfig::default_config().unwrap();
    let station =
        Station::new(&config.station_config().unwrap(), StationOptions::default()).unwrap();
    while let Some(r) = rx.recv().await {
        let answer = match r.request {
            Request::Status => Response::status(station.status(Duration::from_secs(1))),
            other => {
                let _ = seen.send(other);
                Response::done(format!("{other:?} sent"))
            }
        };
        let _ = r.reply.send(answer);
    }
}

#[tokio::test]
async fn status_land_estop_over_a_real_socket() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flockd.sock");
    let listener = bind(&path).unwrap();
    let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600, "socket mode {mode:o}");

    let (tx, rx) = mpsc::channel(8);
    let (seen_tx, mut seen_rx) = mpsc::unbounded_channel();
    let (stop_tx, stop_rx) = watch::channel(false);
    let server = tokio::spawn(serve(listener, tx, stop_rx));
    tokio::spawn(core(rx, seen_tx));

    let status = request(&path, Request::Status).await.unwrap();
    assert!(status.ok);
    let report = status.status.unwrap();
    assert_eq!(report.drones.len(), 10);
    assert_eq!(report.drones[0].name, "cf1");

    for r in [Request::Land, Request::Estop, Request::Takeoff] {
        let answer = request(&path, r).await.unwrap();
        assert!(answer.ok, "{answer:?}");
        assert_eq!(seen_rx.recv().await, Some(r));
    }

    // A second daemon on the same socket is refused while the first is live.
    assert!(matches!(bind(&path), Err(CtlError::InUse { .. })));

    // Garbage and over-long lines get an error answer; the connection stays usable.
    let stream = tokio::net::UnixStream::connect(&path).await.unwrap();
    let (read, mut write) = stream.into_split();
    let mut lines = BufReader::new(read).lines();
    write.write_all(b"not json\n").await.unwrap();
    let answer: Response =
        serde_json::from_str(&lines.next_line().await.unwrap().unwrap()).unwrap();
    assert!(!answer.ok);
    assert!(answer.error.unwrap().contains("bad request"));
    let long = vec![b'x'; 10_000];
    write.write_all(&long).await.unwrap();
    write.write_all(b"\n").await.unwrap();
    let answer: Response =
        serde_json::from_str(&lines.next_line().await.unwrap().unwrap()).unwrap();
    assert!(answer.error.unwrap().contains("longer than"));
    write
        .write_all(b"{\"request\":\"status\"}\n")
        .await
        .unwrap();
    let answer: Response =
        serde_json::from_str(&lines.next_line().await.unwrap().unwrap()).unwrap();
    assert!(answer.ok && answer.status.is_some());

    // Shutdown stops the server promptly.
    stop_tx.send(true).unwrap();
    tokio::time::timeout(Duration::from_secs(5), server)
        .await
        .expect("server did not stop")
        .unwrap();
}

#[tokio::test]
async fn stale_socket_file_is_replaced_and_missing_daemon_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("stale.sock");
    {
        // A socket file nobody listens on any more.
        let l = std::os::unix::net::UnixListener::bind(&path).unwrap();
        drop(l);
    }
    assert!(path.exists());
    let e = request(&path, Request::Status).await.unwrap_err();
    assert!(e.to_string().contains("stale.sock"), "{e}");
    let listener = bind(&path).unwrap();
    drop(listener);

    let missing = dir.path().join("none.sock");
    let e = request(&missing, Request::Land).await.unwrap_err();
    assert!(matches!(e, CtlError::Socket { .. }), "{e}");
}

#[tokio::test]
async fn answers_error_when_the_core_is_gone() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gone.sock");
    let listener = bind(&path).unwrap();
    let (tx, rx) = mpsc::channel(1);
    drop(rx);
    let (_stop_tx, stop_rx) = watch::channel(false);
    tokio::spawn(serve(listener, tx, stop_rx));
    let answer = request(&path, Request::Status).await.unwrap();
    assert!(!answer.ok);
    assert!(answer.error.unwrap().contains("over"));
}

/// A daemon at `path` with `limits` and the stand-in core; returns what the core saw.
fn daemon(
    path: &Path,
    limits: ServeLimits,
) -> (mpsc::UnboundedReceiver<Request>, watch::Sender<bool>) {
    let listener = bind(path).unwrap();
    let (tx, rx) = mpsc::channel(8);
    let (seen_tx, seen_rx) = mpsc::unbounded_channel();
    let (stop_tx, stop_rx) = watch::channel(false);
    tokio::spawn(serve_with(listener, tx, stop_rx, limits));
    tokio::spawn(core(rx, seen_tx));
    (seen_rx, stop_tx)
}

/// Connect, retrying while the listen backlog is full.
async fn connect(path: &Path) -> UnixStream {
    for _ in 0..100_000 {
        match UnixStream::connect(path).await {
            Ok(s) => return s,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => tokio::task::yield_now().await,
            Err(e) => panic!("connect {}: {e}", path.display()),
        }
    }
    panic!("the daemon never accepted");
}

/// Whether the daemon closed `stream` without an answer: end of file, or a reset when it
/// closed with our request unread.
async fn closed_by_daemon(stream: &mut UnixStream) -> bool {
    let mut buf = [0u8; 64];
    match stream.read(&mut buf).await {
        Ok(n) => n == 0,
        Err(e) => e.kind() == std::io::ErrorKind::ConnectionReset,
    }
}

#[tokio::test]
async fn the_daemon_serves_only_the_uids_it_allows() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flockd.sock");
    let me = own_uid();
    let limits = ServeLimits {
        peers: PeerRule { uids: vec![me + 1] },
        ..ServeLimits::default()
    };
    let (mut seen, _stop) = daemon(&path, limits);

    let mut stream = connect(&path).await;
    stream.write_all(b"{\"request\":\"estop\"}\n").await.ok();
    let mut lines = BufReader::new(stream).lines();
    let answer: Response =
        serde_json::from_str(&lines.next_line().await.unwrap().unwrap()).unwrap();
    assert!(!answer.ok);
    let error = answer.error.unwrap();
    assert!(
        error.contains(&format!("uid {me} may not use this socket")),
        "{error}"
    );
    assert_eq!(
        lines.next_line().await.unwrap_or(None),
        None,
        "closed after the refusal"
    );
    assert!(seen.try_recv().is_err(), "the core heard a refused peer");

    // The default rule: this process's uid and root.
    let own = PeerRule::own();
    assert!(own.allows(me) && own.allows(0) && !own.allows(me + 1));
}

#[tokio::test]
async fn ctl_talks_only_to_a_daemon_of_its_own_uid() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flockd.sock");
    let (mut seen, _stop) = daemon(&path, ServeLimits::default());
    let me = own_uid();

    let e = request_from(&path, Request::Estop, me + 1)
        .await
        .unwrap_err();
    match &e {
        CtlError::WrongDaemon {
            daemon, expected, ..
        } => {
            assert_eq!((*daemon, *expected), (me, me + 1));
        }
        other => panic!("{other}"),
    }
    assert!(e.to_string().contains("nothing sent"), "{e}");
    // The daemon of our own uid is talked to; the refused estop never reached the core.
    let answer = request(&path, Request::Land).await.unwrap();
    assert!(answer.ok);
    assert_eq!(seen.recv().await, Some(Request::Land));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn thousands_of_idle_connections_never_silence_ctl_status() {
    const IDLE: usize = 3000;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flockd.sock");
    let (_seen, _stop) = daemon(&path, ServeLimits::default());
    let mut idle = Vec::with_capacity(IDLE);
    for _ in 0..IDLE {
        idle.push(connect(&path).await);
    }
    let status = request(&path, Request::Status).await.unwrap();
    assert!(status.ok && status.status.is_some(), "{status:?}");
    // The daemon kept the newest connections only: every older one was closed.
    for stream in &mut idle[..IDLE - MAX_CONNECTIONS] {
        assert!(closed_by_daemon(stream).await);
    }
}

#[tokio::test]
async fn connections_waiting_on_the_core_are_capped() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flockd.sock");
    let listener = bind(&path).unwrap();
    let (tx, mut rx) = mpsc::channel(16);
    let (_stop_tx, stop_rx) = watch::channel(false);
    let max = 2;
    let limits = ServeLimits {
        max_connections: max,
        ..ServeLimits::default()
    };
    tokio::spawn(serve_with(listener, tx, stop_rx, limits));

    // A core that takes requests and does not answer yet: every connection waits on it.
    let mut waiting = Vec::new();
    let mut pending = Vec::new();
    for _ in 0..2 * max {
        let mut stream = connect(&path).await;
        stream
            .write_all(b"{\"request\":\"status\"}\n")
            .await
            .unwrap();
        let r: OperatorRequest = rx.recv().await.unwrap();
        pending.push(r.reply);
        waiting.push(stream);
    }
    // Twice the cap are waiting: a new connection is closed unheard.
    let mut refused = connect(&path).await;
    refused.write_all(b"{\"request\":\"estop\"}\n").await.ok();
    assert!(closed_by_daemon(&mut refused).await);
    assert!(
        rx.try_recv().is_err(),
        "the core heard a connection over the cap"
    );

    // Answered, the oldest ones (beyond the cap) close; the newest `max` stay usable.
    for reply in pending {
        reply.send(Response::done("ok")).unwrap();
    }
    for (i, stream) in waiting.iter_mut().enumerate() {
        let mut reader = BufReader::new(&mut *stream);
        let mut line = String::new();
        reader.read_line(&mut line).await.unwrap();
        let answer: Response = serde_json::from_str(&line).unwrap();
        assert!(answer.ok, "connection {i}: {answer:?}");
        if i < max {
            assert!(closed_by_daemon(stream).await, "connection {i} stayed open");
        } else {
            stream.write_all(b"{\"request\":\"land\"}\n").await.unwrap();
            let again = rx.recv().await.unwrap();
            assert_eq!(again.request, Request::Land, "connection {i}");
        }
    }
}

#[tokio::test(start_paused = true)]
async fn an_idle_connection_is_closed_after_the_idle_timeout() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flockd.sock");
    let (_seen, _stop) = daemon(&path, ServeLimits::default());

    let mut stream = connect(&path).await;
    stream
        .write_all(b"{\"request\":\"status\"}\n")
        .await
        .unwrap();
    let mut reader = BufReader::new(&mut stream);
    let mut line = String::new();
    reader.read_line(&mut line).await.unwrap();
    assert!(serde_json::from_str::<Response>(&line).unwrap().ok);

    // Quiet for less than the idle timeout: still open.
    let mut buf = [0u8; 16];
    let early =
        tokio::time::timeout(IDLE_TIMEOUT - Duration::from_secs(1), stream.read(&mut buf)).await;
    assert!(early.is_err(), "closed before the idle timeout: {early:?}");
    // Then the daemon closes it.
    assert!(closed_by_daemon(&mut stream).await);
}

/// The squatter: another user listening at the socket path first. `flockd ctl` must refuse
/// it, whatever it is asked to send. Needs root (to run a process as another uid).
#[test]
fn ctl_refuses_a_socket_another_user_listens_on() {
    use std::os::unix::ffi::OsStrExt;
    use std::os::unix::process::CommandExt;

    const SQUATTER: u32 = 65534;
    if own_uid() != 0 {
        eprintln!("skipped: only root can start a listener of another uid here");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o711)).unwrap();
    let theirs = dir.path().join("theirs");
    std::fs::create_dir(&theirs).unwrap();
    std::os::unix::fs::chown(&theirs, Some(SQUATTER), Some(SQUATTER)).unwrap();
    let path = theirs.join("flockd.sock");

    // SAFETY: all-zero is a valid sockaddr_un; the path fits (checked).
    let mut addr: libc::sockaddr_un = unsafe { std::mem::zeroed() };
    addr.sun_family = libc::AF_UNIX as libc::sa_family_t;
    let bytes = path.as_os_str().as_bytes();
    assert!(bytes.len() < addr.sun_path.len());
    for (slot, b) in addr.sun_path.iter_mut().zip(bytes) {
        *slot = *b as libc::c_char;
    }
    let mut squatter = std::process::Command::new("sleep");
    squatter.arg("60").uid(SQUATTER).gid(SQUATTER);
    // SAFETY: runs in the forked child after the uid change; only async-signal-safe calls.
    unsafe {
        squatter.pre_exec(move || {
            let fd = libc::socket(libc::AF_UNIX, libc::SOCK_STREAM, 0);
            let len = std::mem::size_of::<libc::sockaddr_un>() as libc::socklen_t;
            if fd < 0
                || libc::bind(fd, &addr as *const _ as *const libc::sockaddr, len) != 0
                || libc::listen(fd, 8) != 0
            {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let mut squatter = squatter.spawn().unwrap();
    let out = crate::common::bin::flockd()
        .args(["ctl", "estop", "--socket"])
        .arg(&path)
        .output();
    let _ = squatter.kill();
    let _ = squatter.wait();
    let out = out.unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!("runs as uid {SQUATTER}")),
        "{stderr}"
    );
    assert!(stderr.contains("nothing sent"), "{stderr}");
    assert!(
        out.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}
