//! The VRPN client against a VRPN test server on loopback, and against the lab's server.
//!
//! The server below is written here, independently of `flockd::mocap::vrpn::wire` (its own
//! byte writers and readers), from the VRPN protocol facts: the connection request of
//! VRPN's UDP mode (one datagram to the server's port, the same number as its TCP port:
//! NUL-terminated text `"<client address> <client TCP port>"`; the server connects back to
//! that port), 24-byte cookie `"vrpn: ver. 07.35  0"`, message header of five big-endian
//! `i32` (length = 24 + unpadded body, tv_sec, tv_usec, sender, type) padded to 24 bytes,
//! bodies padded to 8, sender/type descriptions (−1/−2: `u32` length with NUL, name, NUL;
//! the header's sender field is the described id), the UDP description (−3: the sender
//! field is the client's UDP port, the body its address) and the `vrpn_Tracker Pos_Quat`
//! body (`i32` sensor, 4 padding bytes, 3 + 4 `f64`, quaternion x y z w). As a real server
//! does, it sends reports by UDP (from a socket of its own) only to clients it called back
//! and that described a UDP port, and by TCP to clients that dialled its TCP port. No bytes
//! here were captured from a real server.
//!
//! Tests assert behaviour (what comes out, what is counted); waits are bounded deadlines,
//! never timing assertions.

use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use flockd::drive::lab_mocap::VrpnPublisher;
use flockd::mocap::config::{
    BodyMapping, FrameConfig, MocapConfig, UpAxis, ValidationConfig, VrpnConfig, VrpnTransport,
};
use flockd::mocap::frame_convert::{FrameConversion, SystemFrameDefaults};
use flockd::mocap::{open_source, BodySample, MocapFrame, MocapSource};
use flockd::model::{DroneIndex, Quat, Vec3};
use flockd::station::tracker::{Tracker, TrackerConfig};

use crate::common::bin::flockd;
use crate::common::mocap::collect;

// ---------------------------------------------------------------- test server

const SERVER_TRACKERS: [(i32, &str); 3] = [(5, "cf1"), (6, "cf2"), (9, "other")];
const POS_QUAT_TYPE: i32 = 4;

fn pad8(v: &mut Vec<u8>) {
    while !v.len().is_multiple_of(8) {
        v.push(0);
    }
}

fn framed(sender: i32, kind: i32, time: f64, body: &[u8]) -> Vec<u8> {
    let mut v = Vec::new();
    v.extend_from_slice(&((24 + body.len()) as i32).to_be_bytes());
    v.extend_from_slice(&(time.floor() as i32).to_be_bytes());
    v.extend_from_slice(&(((time - time.floor()) * 1e6).round() as i32).to_be_bytes());
    v.extend_from_slice(&sender.to_be_bytes());
    v.extend_from_slice(&kind.to_be_bytes());
    v.extend_from_slice(&[0; 4]);
    v.extend_from_slice(body);
    pad8(&mut v);
    v
}

fn description(id: i32, kind: i32, name: &str) -> Vec<u8> {
    let mut body = ((name.len() + 1) as u32).to_be_bytes().to_vec();
    body.extend_from_slice(name.as_bytes());
    body.push(0);
    framed(id, kind, 0.0, &body)
}

fn pos_quat(sensor: i32, p: [f64; 3], q_xyzw: [f64; 4]) -> Vec<u8> {
    let mut body = sensor.to_be_bytes().to_vec();
    body.extend_from_slice(&[0xa5; 4]); // padding: any value
    for v in p.iter().chain(q_xyzw.iter()) {
        body.extend_from_slice(&v.to_be_bytes());
    }
    body
}

/// Read one framed message from a blocking stream: (sender, type, body).
fn read_message(s: &mut TcpStream) -> std::io::Result<(i32, i32, Vec<u8>)> {
    let mut header = [0u8; 24];
    s.read_exact(&mut header)?;
    let word = |i: usize| i32::from_be_bytes(header[i * 4..i * 4 + 4].try_into().unwrap());
    let len = word(0) as usize;
    let padded = (len - 24).div_ceil(8) * 8;
    let mut body = vec![0u8; padded];
    s.read_exact(&mut body)?;
    body.truncate(len - 24);
    Ok((word(3), word(4), body))
}

/// The request text: `"<host> <port>"` up to the NUL (the test's own reading of it).
fn call_back_address(datagram: &[u8]) -> SocketAddr {
    let end = datagram
        .iter()
        .position(|&b| b == 0)
        .expect("the request is NUL-terminated");
    assert_eq!(end + 1, datagram.len(), "nothing after the NUL");
    let text = std::str::from_utf8(&datagram[..end]).unwrap();
    let (host, port) = text.split_once(' ').expect("\"<host> <port>\"");
    SocketAddr::new(host.parse().unwrap(), port.parse().unwrap())
}

struct Connection {
    tcp: TcpStream,
    udp_to: Option<SocketAddr>,
}

#[derive(Default)]
struct Shared {
    conn: Mutex<Option<Connection>>,
    ready: Condvar,
    client_trackers: Mutex<Vec<String>>,
    /// The client described a UDP port (whether or not the server uses it).
    announced_udp: Mutex<bool>,
    /// The last connection was a call-back after a UDP request.
    called_back: Mutex<bool>,
}

struct VrpnTestServer {
    port: u16,
    shared: Arc<Shared>,
    connections: Arc<AtomicUsize>,
    /// Connection request datagrams received.
    requests: Arc<AtomicUsize>,
    /// Reports go out from a socket of their own, as a real server's do.
    udp: UdpSocket,
}

impl VrpnTestServer {
    fn start() -> Self {
        Self::start_ignoring_requests(0)
    }

    /// A server that leaves the first `ignored` connection requests unanswered.
    fn start_ignoring_requests(ignored: usize) -> Self {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        listener.set_nonblocking(true).unwrap();
        let port = listener.local_addr().unwrap().port();
        let requests_in = UdpSocket::bind(("127.0.0.1", port)).unwrap();
        requests_in
            .set_read_timeout(Some(Duration::from_millis(5)))
            .unwrap();
        let shared = Arc::new(Shared::default());
        let connections = Arc::new(AtomicUsize::new(0));
        let requests = Arc::new(AtomicUsize::new(0));
        let (s, c, r) = (shared.clone(), connections.clone(), requests.clone());
        std::thread::spawn(move || {
            let mut buf = [0u8; 512];
            loop {
                if let Ok((mut tcp, _)) = listener.accept() {
                    tcp.set_nonblocking(false).unwrap();
                    if Self::handshake(&mut tcp, &s, false).is_ok() {
                        c.fetch_add(1, Ordering::SeqCst);
                    }
                }
                if let Ok((n, _)) = requests_in.recv_from(&mut buf) {
                    let seen = r.fetch_add(1, Ordering::SeqCst) + 1;
                    if seen <= ignored {
                        continue;
                    }
                    let to = call_back_address(&buf[..n]);
                    let Ok(mut tcp) = TcpStream::connect(to) else {
                        continue; // e.g. a repeated request after the call-back
                    };
                    if Self::handshake(&mut tcp, &s, true).is_ok() {
                        c.fetch_add(1, Ordering::SeqCst);
                    }
                }
            }
        });
        Self {
            port,
            shared,
            connections,
            requests,
            udp: UdpSocket::bind("127.0.0.1:0").unwrap(),
        }
    }

    fn handshake(tcp: &mut TcpStream, shared: &Shared, called_back: bool) -> std::io::Result<()> {
        tcp.set_read_timeout(Some(Duration::from_secs(5)))?;
        let mut cookie = [0u8; 24];
        tcp.read_exact(&mut cookie)?;
        assert!(
            cookie.starts_with(b"vrpn: ver. 07."),
            "client cookie {cookie:?}"
        );
        let mut mine = b"vrpn: ver. 07.35  0".to_vec();
        mine.resize(24, 0);
        tcp.write_all(&mine)?;
        // The server describes its senders and types (a velocity type the client ignores).
        let mut out = Vec::new();
        for (id, name) in SERVER_TRACKERS {
            out.extend(description(id, -1, name));
        }
        out.extend(description(3, -2, "vrpn_Tracker Velocity"));
        out.extend(description(POS_QUAT_TYPE, -2, "vrpn_Tracker Pos_Quat"));
        tcp.write_all(&out)?;
        // The client's greeting: optional UDP description, its senders, then its types.
        let mut udp_to = None;
        let mut trackers = Vec::new();
        loop {
            let (sender, kind, body) = read_message(tcp)?;
            match kind {
                -3 => {
                    let end = body.iter().position(|&b| b == 0).unwrap_or(body.len());
                    let ip = std::str::from_utf8(&body[..end]).unwrap();
                    udp_to = Some(SocketAddr::new(ip.parse().unwrap(), sender as u16));
                }
                -1 => trackers.push(String::from_utf8(body[4..body.len() - 1].to_vec()).unwrap()),
                -2 => {
                    assert_eq!(&body[4..body.len() - 1], b"vrpn_Tracker Pos_Quat");
                    break;
                }
                other => panic!("unexpected message type {other} in the greeting"),
            }
        }
        *shared.client_trackers.lock().unwrap() = trackers;
        *shared.announced_udp.lock().unwrap() = udp_to.is_some();
        *shared.called_back.lock().unwrap() = called_back;
        *shared.conn.lock().unwrap() = Some(Connection {
            tcp: tcp.try_clone()?,
            // A client that dialled in is TCP-only: its UDP description is ignored.
            udp_to: udp_to.filter(|_| called_back),
        });
        shared.ready.notify_all();
        Ok(())
    }

    fn wait_connected(&self) -> bool {
        let guard = self.shared.conn.lock().unwrap();
        let (guard, _) = self
            .shared
            .ready
            .wait_timeout_while(guard, Duration::from_secs(10), |c| c.is_none())
            .unwrap();
        guard.is_some()
    }

    fn uses_udp(&self) -> bool {
        self.shared
            .conn
            .lock()
            .unwrap()
            .as_ref()
            .is_some_and(|c| c.udp_to.is_some())
    }

    /// Send messages as one datagram (UDP) or one write (TCP).
    fn send(&self, bytes: &[u8]) {
        let mut conn = self.shared.conn.lock().unwrap();
        let Some(c) = conn.as_mut() else { return };
        match c.udp_to {
            Some(to) => {
                self.udp.send_to(bytes, to).unwrap();
            }
            None => {
                let _ = c.tcp.write_all(bytes);
            }
        }
    }

    fn report(&self, tracker_id: i32, time: f64, p: [f64; 3], q_xyzw: [f64; 4]) {
        self.send(&framed(
            tracker_id,
            POS_QUAT_TYPE,
            time,
            &pos_quat(0, p, q_xyzw),
        ));
    }

    fn drop_connection(&self) {
        if let Some(c) = self.shared.conn.lock().unwrap().take() {
            let _ = c.tcp.shutdown(Shutdown::Both);
        }
    }
}

// ---------------------------------------------------------------- helpers

fn config(port: u16, transport: VrpnTransport) -> VrpnConfig {
    VrpnConfig {
        trackers: vec![
            format!("cf1@127.0.0.1:{port}"),
            format!("cf2@127.0.0.1:{port}"),
        ],
        server: None,
        transport,
        reconnect_interval_ms: 50,
        bodies: vec![],
        frame: FrameConfig::default(),
        // Real sockets on a loaded CI machine: staleness is tested in virtual time in the
        // unit tests; here it must not drop frames that a slow scheduler delayed.
        validation: ValidationConfig {
            max_age_ms: 60_000.0,
            ..ValidationConfig::default()
        },
    }
}

fn open(cfg: VrpnConfig) -> (Box<dyn MocapSource>, Instant) {
    let start = Instant::now();
    (open_source(&MocapConfig::Vrpn(cfg), start).unwrap(), start)
}

/// Poll (discarding frames) until `cond` holds on the statistics or 10 s passed.
fn wait_for(
    source: &mut dyn MocapSource,
    start: Instant,
    cond: impl Fn(&flockd::mocap::SourceStatistics) -> bool,
) -> bool {
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline {
        let _ = source.poll(start.elapsed()).unwrap();
        if cond(&source.statistics().unwrap()) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

const IDENTITY: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

/// Report tracker `id` at `p` (identity attitude) every 5 ms until the source gives a
/// frame or 10 s passed: until the client has read the descriptions, reports by UDP can
/// arrive first and are ignored.
fn report_until_a_frame(
    server: &VrpnTestServer,
    source: &mut dyn MocapSource,
    start: Instant,
    id: i32,
    p: [f64; 3],
) -> Vec<MocapFrame> {
    let mut got = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut t = 1.0;
    while got.is_empty() && Instant::now() < deadline {
        t += 0.01;
        server.report(id, t, p, IDENTITY);
        std::thread::sleep(Duration::from_millis(5));
        got.extend(source.poll(start.elapsed()).unwrap());
    }
    got
}

/// `flockd mocap CONFIG --once --duration SECONDS` against `server`, which reports each
/// `(tracker id, position)` of `feed` every 10 ms until flockd exits.
fn flockd_mocap_once(
    server: VrpnTestServer,
    config_text: &str,
    seconds: &str,
    feed: &'static [(i32, [f64; 3])],
) -> std::process::Output {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mocap.toml");
    std::fs::write(&path, config_text).unwrap();
    let child = flockd()
        .args([
            "mocap",
            path.to_str().unwrap(),
            "--once",
            "--duration",
            seconds,
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    assert!(server.wait_connected());
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let feeder = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut t = 0.0;
            while !stop.load(Ordering::Relaxed) {
                t += 0.01;
                for &(id, p) in feed {
                    server.report(id, t, p, IDENTITY);
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        })
    };
    let out = child.wait_with_output().unwrap();
    stop.store(true, Ordering::Relaxed);
    feeder.join().unwrap();
    out
}

// ---------------------------------------------------------------- tests

#[test]
fn udp_reports_from_two_trackers_on_one_connection() {
    let server = VrpnTestServer::start();
    let (mut source, start) = open(config(server.port, VrpnTransport::Udp));
    assert!(
        server.wait_connected(),
        "client never completed the handshake"
    );
    assert!(
        *server.shared.called_back.lock().unwrap(),
        "UDP mode: the server calls the client back"
    );
    assert!(server.requests.load(Ordering::SeqCst) >= 1);
    assert!(server.uses_udp(), "client did not announce a UDP port");
    assert_eq!(
        *server.shared.client_trackers.lock().unwrap(),
        vec!["cf1", "cf2"]
    );
    // Until the client's source has seen our descriptions (TCP) UDP reports may be ignored:
    // keep sending until both come through.
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut got: Vec<MocapFrame> = Vec::new();
    let mut t = 100.0;
    while Instant::now() < deadline
        && !(got.iter().any(|f| f.bodies[0].name == "cf1")
            && got.iter().any(|f| f.bodies[0].name == "cf2"))
    {
        t += 0.01;
        // Two messages in one datagram, plus a tracker nobody asked for.
        let mut d = framed(5, POS_QUAT_TYPE, t, &pos_quat(0, [1.0, 2.0, 0.5], IDENTITY));
        d.extend(framed(
            6,
            POS_QUAT_TYPE,
            t,
            &pos_quat(0, [-1.0, 0.0, 1.5], [0.0, 0.0, s, s]),
        ));
        d.extend(framed(
            9,
            POS_QUAT_TYPE,
            t,
            &pos_quat(0, [9.0; 3], IDENTITY),
        ));
        server.send(&d);
        std::thread::sleep(Duration::from_millis(5));
        got.extend(source.poll(start.elapsed()).unwrap());
    }
    let cf1 = got
        .iter()
        .find(|f| f.bodies[0].name == "cf1")
        .expect("cf1 report");
    let cf2 = got
        .iter()
        .find(|f| f.bodies[0].name == "cf2")
        .expect("cf2 report");
    assert!(got
        .iter()
        .all(|f| f.bodies.len() == 1 && f.bodies[0].name != "other"));
    assert_eq!(cf1.bodies[0].position, Vec3::new(1.0, 2.0, 0.5));
    assert_eq!(cf2.bodies[0].position, Vec3::new(-1.0, 0.0, 1.5));
    let yaw90 = Quat::from_axis_angle(&Vec3::z_axis(), std::f64::consts::FRAC_PI_2);
    assert!(cf2.bodies[0].orientation.unwrap().angle_to(&yaw90) < 1e-12);
    // Per-body timestamps are the report's own.
    assert!(cf1.source_time_s.unwrap() > 100.0);
    let stats = source.statistics().unwrap();
    assert!(stats.connected);
    assert_eq!(stats.malformed, 0);
    assert!(!stats.bodies.contains_key("other"));
}

#[test]
fn tcp_transport_and_reconnect_after_the_server_drops_us() {
    let server = VrpnTestServer::start();
    let (mut source, start) = open(config(server.port, VrpnTransport::Tcp));
    assert!(server.wait_connected());
    assert!(
        !*server.shared.announced_udp.lock().unwrap(),
        "tcp transport must not announce UDP"
    );
    assert!(
        !*server.shared.called_back.lock().unwrap(),
        "TCP mode dials"
    );
    assert_eq!(server.requests.load(Ordering::SeqCst), 0, "no UDP request");
    server.report(5, 1.0, [0.1, 0.2, 0.3], IDENTITY);
    let first = collect(source.as_mut(), start, 1);
    assert_eq!(first.len(), 1, "report over TCP");
    assert_eq!(first[0].bodies[0].position, Vec3::new(0.1, 0.2, 0.3));

    server.drop_connection();
    assert!(
        wait_for(source.as_mut(), start, |s| s.connects >= 2 && s.connected),
        "client did not reconnect: {:?}",
        source.statistics()
    );
    assert!(server.wait_connected());
    assert_eq!(server.connections.load(Ordering::SeqCst), 2);
    server.report(5, 2.0, [0.15, 0.2, 0.3], IDENTITY);
    let second = collect(source.as_mut(), start, 1);
    assert_eq!(second.len(), 1, "report after reconnecting");
    assert_eq!(second[0].source_time_s, Some(2.0));
    let stats = source.statistics().unwrap();
    assert_eq!(
        stats.last_error, None,
        "cleared by the reconnect: {stats:?}"
    );
    let link = &stats.links[0];
    assert_eq!(link.name, format!("127.0.0.1:{}", server.port));
    assert!(link.connected && link.connects == 2, "{link:?}");
    assert!(
        link.last_disconnect
            .as_deref()
            .is_some_and(|e| e.contains("closed the connection")),
        "{link:?}"
    );
}

#[test]
fn udp_mode_repeats_its_request_until_the_server_calls_back() {
    let server = VrpnTestServer::start_ignoring_requests(1);
    let (mut source, start) = open(config(server.port, VrpnTransport::Udp));
    assert!(server.wait_connected(), "never called back");
    assert!(
        server.requests.load(Ordering::SeqCst) >= 2,
        "request repeated"
    );
    assert!(*server.shared.called_back.lock().unwrap() && server.uses_udp());
    // Until the call-back the status said why nothing streamed; once connected it is clear.
    assert!(wait_for(source.as_mut(), start, |s| s.connected));
    let got = report_until_a_frame(&server, source.as_mut(), start, 5, [0.5, 0.5, 0.5]);
    assert_eq!(got[0].bodies[0].position, Vec3::new(0.5, 0.5, 0.5));
    let stats = source.statistics().unwrap();
    assert_eq!(stats.last_error, None, "{stats:?}");
    assert!(
        stats.links[0]
            .last_disconnect
            .as_deref()
            .is_some_and(|e| e.contains("no call-back yet")),
        "{stats:?}"
    );
}

#[test]
fn a_tracker_the_server_does_not_have_is_named_against_its_senders() {
    let server = VrpnTestServer::start();
    let mut cfg = config(server.port, VrpnTransport::Udp);
    cfg.trackers[1] = format!("cf7@127.0.0.1:{}", server.port);
    let (mut source, start) = open(cfg);
    assert!(server.wait_connected());
    let want = format!(
        "127.0.0.1:{}: tracker \"cf7\" not among the server's senders: cf1, cf2, other",
        server.port
    );
    assert!(
        wait_for(source.as_mut(), start, |s| s.last_error.as_deref()
            == Some(want.as_str())),
        "{:?}",
        source.statistics()
    );
    // The configured tracker the server has still streams, and the link stays up.
    let got = report_until_a_frame(&server, source.as_mut(), start, 5, [0.1, 0.2, 0.3]);
    assert_eq!(got[0].bodies[0].name, "cf1");
    let stats = source.statistics().unwrap();
    assert!(stats.connected && stats.connects == 1, "{stats:?}");
    assert_eq!(stats.malformed, 0);
}

#[test]
fn with_one_of_two_servers_down_the_status_does_not_flap() {
    let live = VrpnTestServer::start();
    // A port nobody serves: bound, read, and closed again.
    let dead_port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mut cfg = config(live.port, VrpnTransport::Tcp);
    cfg.trackers[1] = format!("cf2@127.0.0.1:{dead_port}");
    let (mut source, start) = open(cfg);
    assert!(live.wait_connected());
    let live_name = format!("127.0.0.1:{}", live.port);
    let dead_name = format!("127.0.0.1:{dead_port}");
    let mut frames = 0;
    let deadline = Instant::now() + Duration::from_secs(20);
    // Many retries of the dead server (every 50 ms) while the live one streams.
    while frames < 30 && Instant::now() < deadline {
        live.report(5, 10.0 + frames as f64 * 0.01, [0.0, 0.0, 1.0], IDENTITY);
        std::thread::sleep(Duration::from_millis(10));
        frames += source.poll(start.elapsed()).unwrap().len();
        let s = source.statistics().unwrap();
        let (a, b) = (&s.links[0], &s.links[1]);
        assert_eq!(
            (a.name.as_str(), b.name.as_str()),
            (live_name.as_str(), dead_name.as_str())
        );
        assert!(!s.connected, "one server down: the source is not connected");
        assert!(!b.connected, "{b:?}");
        if frames > 0 {
            assert!(a.connected && a.connects == 1, "{a:?}");
            assert_eq!(a.last_error, None);
        }
        if let Some(e) = &b.last_error {
            assert!(e.starts_with(&dead_name), "{e}");
        }
    }
    assert!(frames >= 30, "the live server streamed {frames} frames");
    let s = source.statistics().unwrap();
    assert!(
        s.last_error
            .as_deref()
            .is_some_and(|e| e.starts_with(&dead_name)),
        "{s:?}"
    );
}

#[test]
fn nan_jumps_and_duplicates_are_dropped_and_counted() {
    let server = VrpnTestServer::start();
    let (mut source, start) = open(config(server.port, VrpnTransport::Tcp));
    assert!(server.wait_connected());
    server.report(5, 10.00, [0.0, 0.0, 1.0], IDENTITY); // ok
    server.report(5, 10.01, [f64::NAN, 0.0, 1.0], IDENTITY); // NaN
    server.report(5, 10.02, [0.0, 0.0, 1.0], [0.0, 0.0, 0.0, f64::NAN]); // NaN quaternion
    server.report(5, 10.03, [3.0, 0.0, 1.0], IDENTITY); // 3 m in 30 ms: jump
    server.report(5, 10.00, [0.01, 0.0, 1.0], IDENTITY); // repeats the last accepted time
    server.report(5, 10.04, [0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.5]); // not a unit quaternion
    server.report(5, 10.05, [0.02, 0.0, 1.0], IDENTITY); // ok
    assert!(wait_for(source.as_mut(), start, |s| {
        s.bodies
            .get("cf1")
            .is_some_and(|b| b.accepted + b.dropped.total() == 7)
    }));
    let stats = source.statistics().unwrap();
    let cf1 = &stats.bodies["cf1"];
    assert_eq!(cf1.accepted, 2);
    assert_eq!(cf1.dropped.non_finite, 2);
    assert_eq!(cf1.dropped.jump, 1);
    assert_eq!(cf1.dropped.out_of_order, 1);
    assert_eq!(cf1.dropped.bad_quaternion, 1);
    assert_eq!(cf1.last_position, Some(Vec3::new(0.02, 0.0, 1.0)));
}

/// Simulated poses (two drones on circles, generated here) go out through the test server
/// in a y-up mocap frame, through real TCP on loopback, into the `MocapSource`, and come out
/// as exactly the world-frame poses that went in, frame for frame; then into the station's
/// tracker.
#[test]
fn simulated_poses_travel_through_the_socket_unchanged() {
    let server = VrpnTestServer::start();
    let mut cfg = config(server.port, VrpnTransport::Tcp);
    cfg.frame = FrameConfig {
        up_axis: Some(UpAxis::Y),
        ..FrameConfig::default()
    };
    cfg.bodies = vec![
        BodyMapping {
            name: "drone-a".into(),
            id: None,
            rigid_body: Some("cf1".into()),
        },
        BodyMapping {
            name: "drone-b".into(),
            id: None,
            rigid_body: Some("cf2".into()),
        },
    ];
    let to_mocap = FrameConversion::from_config(
        &cfg.frame,
        SystemFrameDefaults {
            up_axis: UpAxis::Z,
            units: flockd::mocap::config::LengthUnit::M,
        },
    )
    .unwrap();
    let (mut source, start) = open(cfg);
    assert!(server.wait_connected());

    // World-frame truth: two drones on circles, 100 Hz, 1 s.
    let truth = |drone: usize, k: usize| -> (Vec3, Quat) {
        let t = k as f64 * 0.01;
        let phase = drone as f64 * std::f64::consts::PI;
        let p = Vec3::new(
            (t + phase).cos(),
            (t + phase).sin(),
            1.0 + 0.1 * drone as f64,
        );
        (p, Quat::from_euler_angles(0.0, 0.0, t + phase))
    };
    let steps = 100;
    for k in 0..steps {
        let mut d = Vec::new();
        for (drone, id) in [(0usize, 5), (1usize, 6)] {
            let (p, q) = truth(drone, k);
            let pm = to_mocap.position_to_mocap(p);
            let qm = to_mocap.orientation_to_mocap(q);
            let qv = [qm.i, qm.j, qm.k, qm.w];
            d.extend(framed(
                id,
                POS_QUAT_TYPE,
                50.0 + k as f64 * 0.01,
                &pos_quat(0, pm.into(), qv),
            ));
        }
        server.send(&d);
    }
    let frames = collect(source.as_mut(), start, 2 * steps);
    assert_eq!(frames.len(), 2 * steps);
    for (i, f) in frames.iter().enumerate() {
        let (drone, k) = (i % 2, i / 2);
        let (p, q) = truth(drone, k);
        let b = &f.bodies[0];
        assert_eq!(b.name, ["drone-a", "drone-b"][drone]);
        assert!(
            (b.position - p).norm() < 1e-12,
            "frame {i}: {} vs {p}",
            b.position
        );
        assert!(b.orientation.unwrap().angle_to(&q) < 1e-9, "frame {i}");
        assert!((f.source_time_s.unwrap() - (50.0 + k as f64 * 0.01)).abs() < 1e-6);
    }
    // Into the station's tracker: every drone tracked, at the last pose sent. (The tracker
    // times samples by arrival, which a burst over loopback compresses; its jump gate is
    // opened wide here because this test is about the pipe, not the gate.)
    let mut tracker = Tracker::new(
        TrackerConfig {
            stale_after: Duration::from_secs(60),
            max_jump_m: 100.0,
            plausible_min: Vec3::new(-10.0, -10.0, -1.0),
            plausible_max: Vec3::new(10.0, 10.0, 10.0),
            position_noise_m: 0.001,
            acceleration_noise_m_s2: 5.0,
        },
        &["drone-a".to_string(), "drone-b".to_string()],
    );
    for f in &frames {
        assert!(tracker.ingest(f).is_empty(), "tracker rejected {f:?}");
    }
    for drone in 0..2 {
        let pose = *tracker.track(DroneIndex(drone)).unwrap().pose().unwrap();
        let (p, q) = truth(drone, steps - 1);
        assert!((pose.position - p).norm() < 1e-12);
        assert!(pose.orientation.angle_to(&q) < 1e-9);
    }
    assert_eq!(tracker.unknown_bodies(), 0);

    let stats = source.statistics().unwrap();
    assert_eq!(stats.bodies["drone-a"].accepted, steps as u64);
    assert_eq!(stats.bodies["drone-b"].dropped.total(), 0);
    let rate = stats.bodies["drone-a"].rate_hz.unwrap();
    assert!(
        (rate - 100.0).abs() < 1.0,
        "rate from source timestamps: {rate}"
    );
}

#[test]
fn flockd_mocap_once_shows_the_bodies() {
    let server = VrpnTestServer::start();
    let config = format!(
        "[mocap]\nkind = \"vrpn\"\ntrackers = [\"cf1@127.0.0.1:{0}\", \"cf2@127.0.0.1:{0}\"]\n\
         transport = \"tcp\"\n[mocap.validation]\nmax_age_ms = 60000.0\n\
         [[mocap.bodies]]\nname = \"cf1\"\n[[mocap.bodies]]\nname = \"cf2\"\n",
        server.port
    );
    const FEED: &[(i32, [f64; 3])] = &[(5, [1.0, 2.0, 0.25]), (6, [-1.0, 0.5, 0.75])];
    let out = flockd_mocap_once(server, &config, "20", FEED);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "stdout {stdout} stderr {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let cf1 = stdout
        .lines()
        .find(|l| l.starts_with("cf1"))
        .expect("a cf1 line");
    assert!(cf1.contains("1.000,  2.000,  0.250"), "{cf1}");
    assert!(stdout.lines().any(|l| l.starts_with("cf2")));
}

#[test]
fn flockd_mocap_reports_a_bad_config_with_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, "[mocap]\nkind = \"vrpn\"\ntrackers = [\"cf1\"]\n").unwrap();
    let out = flockd()
        .args(["mocap", path.to_str().unwrap(), "--once"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("mocap.trackers[0]"), "{stderr}");
}

#[test]
fn flockd_mocap_once_with_a_flight_config_names_the_drone_it_never_saw() {
    let server = VrpnTestServer::start();
    // A full flight config: the drones' mocap names are the bodies `--once` waits for.
    let config = format!(
        "[flocking]\nk = 1\n\n[[radios]]\nname = \"r0\"\nuri = \"sim://0\"\n\n\
         [[drones]]\nname = \"cf1\"\nuri = \"sim://0/E7E7E7E701\"\ninitial_position = [0.0, 0.0, 0.0]\n\n\
         [[drones]]\nname = \"cf2\"\nuri = \"sim://0/E7E7E7E702\"\ninitial_position = [1.0, 0.0, 0.0]\n\n\
         [mocap]\nkind = \"vrpn\"\ntrackers = [\"cf1@127.0.0.1:{0}\", \"cf2@127.0.0.1:{0}\"]\n\
         transport = \"tcp\"\n[mocap.validation]\nmax_age_ms = 60000.0\n",
        server.port
    );
    const CF1_ONLY: &[(i32, [f64; 3])] = &[(5, [1.0, 2.0, 0.25])];
    let out = flockd_mocap_once(server, &config, "3", CF1_ONLY);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(1),
        "stdout {stdout} stderr {stderr}"
    );
    assert!(stderr.contains("never seen: cf2"), "{stderr}");
    assert!(stdout
        .lines()
        .any(|l| l.starts_with("cf2") && l.contains("never seen")));
    assert!(stdout
        .lines()
        .any(|l| l.starts_with("cf1") && l.contains("0.250")));
}

#[test]
fn flockd_mocap_once_names_a_tracker_the_server_does_not_have() {
    let server = VrpnTestServer::start();
    // transport left at its default: UDP mode.
    let config = format!(
        "[mocap]\nkind = \"vrpn\"\ntrackers = [\"cf1@127.0.0.1:{0}\", \"cf7@127.0.0.1:{0}\"]\n\
         [mocap.validation]\nmax_age_ms = 60000.0\n\
         [[mocap.bodies]]\nname = \"cf1\"\n[[mocap.bodies]]\nname = \"cf7\"\n",
        server.port
    );
    let udp = server.shared.clone();
    const CF1_ONLY: &[(i32, [f64; 3])] = &[(5, [1.0, 2.0, 0.25])];
    let out = flockd_mocap_once(server, &config, "3", CF1_ONLY);
    assert!(*udp.called_back.lock().unwrap(), "UDP mode: called back");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("never seen: cf7"), "{stderr}");
    assert!(
        stderr.contains("tracker \"cf7\" not among the server's senders: cf1, cf2, other"),
        "{stderr}"
    );
}

// ---------------------------------------------------------------- the lab's server

fn lab_frame(k: u64) -> MocapFrame {
    MocapFrame {
        frame_number: k,
        source_time_s: Some(20.0 + k as f64 * 0.01),
        received_at: Duration::ZERO,
        bodies: ["cf1", "cf2"]
            .iter()
            .enumerate()
            .map(|(i, name)| BodySample {
                name: name.to_string(),
                id: None,
                position: Vec3::new(i as f64, 0.25, 0.01 * k as f64),
                orientation: Some(Quat::identity()),
                tracked: true,
            })
            .collect(),
    }
}

/// The lab's VRPN server and flockd's client, in both connection modes: every frame the
/// lab publishes after the handshake arrives with its poses, the lab counts the client in
/// the right mode, and a garbage datagram on its port is counted, not fatal.
#[test]
fn the_labs_server_serves_udp_and_tcp_mode_clients() {
    for transport in [VrpnTransport::Udp, VrpnTransport::Tcp] {
        let mut lab = VrpnPublisher::bind(
            "127.0.0.1:0".parse().unwrap(),
            vec!["cf1".into(), "cf2".into()],
        )
        .unwrap();
        let port = lab.local_addr().unwrap().port();
        let garbage = UdpSocket::bind("127.0.0.1:0").unwrap();
        garbage
            .send_to(b"\x07hello 80\0", ("127.0.0.1", port))
            .unwrap();
        let (mut source, start) = open(config(port, transport));
        let mut got: Vec<MocapFrame> = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(10);
        let mut k = 0;
        while got.len() < 20 && Instant::now() < deadline {
            lab.accept();
            k += 1;
            lab.publish(&lab_frame(k));
            std::thread::sleep(Duration::from_millis(5));
            got.extend(source.poll(start.elapsed()).unwrap());
        }
        assert!(got.len() >= 20, "{transport:?}: {} frames", got.len());
        for f in &got {
            let b = &f.bodies[0];
            let k = ((f.source_time_s.unwrap() - 20.0) / 0.01).round();
            let x = if b.name == "cf1" { 0.0 } else { 1.0 };
            assert!(
                (b.position - Vec3::new(x, 0.25, 0.01 * k)).norm() < 1e-12,
                "{transport:?}: {f:?}"
            );
        }
        assert_eq!(lab.clients_served, 1, "{transport:?}");
        let udp_clients = u64::from(transport == VrpnTransport::Udp);
        assert_eq!(lab.udp_clients_served, udp_clients, "{transport:?}");
        assert_eq!(lab.bad_requests, 1, "{transport:?}: the garbage datagram");
        let stats = source.statistics().unwrap();
        assert!(stats.connected && stats.malformed == 0, "{stats:?}");
    }
}
