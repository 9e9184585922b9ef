//! The operator socket protocol on a real Unix socket in a temp dir.

use std::os::unix::fs::PermissionsExt;
use std::time::Duration;

use flockd::config::FlockdConfig;
use flockd::drive::operator_socket::{
    bind, request, serve, CtlError, OperatorRequest, Request, Response,
};
use flockd::station::{Station, StationOptions};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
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
