//! VRPN tracker client (Vicon Tracker, Motive, NOKOV and any other VRPN server).
//!
//! No Rust VRPN crate exists, so this is our own client: [`wire`] (framing, cookie,
//! descriptions, connection request, Pos_Quat; pure), [`session`] (remote id tables, the
//! server's sender list; pure), [`readiness`] (one wait over both sockets) and the socket
//! loop here. One connection per server carries every tracker configured on it
//! (`cf1@host`, `cf2@host` → one connection to `host:3883`):
//!
//! 1. **`transport = "udp"`** (default; what a real `vrpn_Tracker_Remote` does): open a TCP
//!    listening port and a UDP report socket on the interface that routes to the server,
//!    send the connection request datagram (`"<our address> <listening port>"`) to the
//!    server's UDP port (the same number as its TCP port) once a second until the server
//!    connects back, then stop listening (IPv4 only: the request names an IPv4 host).
//!    **`transport = "tcp"`**: dial the server's TCP port (VRPN's TCP-only mode; a real
//!    server then sends every report by TCP).
//! 2. Exchange 24-byte cookies on the TCP connection, check the major version.
//! 3. Send our UDP description (UDP mode: the report socket's address and port), a
//!    description of each tracker and of the Pos_Quat type, all by TCP.
//! 4. Read: one readiness wait over the TCP stream and the UDP socket, then every pending
//!    datagram and byte without blocking; reports by UDP (only from the server's address)
//!    or TCP, descriptions by TCP. Once the server's own sender list is complete, configured
//!    trackers it lacks are reported by name against that list (a warning on this link;
//!    the others stream on).
//! 5. On EOF, a socket error, a desynchronised TCP stream or the server's disconnect
//!    message: report `Disconnected`, wait `reconnect_interval_ms`, start again at 1.
//!
//! Each report becomes a one-body frame with the report's own timestamp (VRPN timestamps
//! each tracker separately), so per-body timing is preserved. Each server is its own link
//! in the source's statistics (`host:port`).

pub mod readiness;
pub mod session;
pub mod wire;

use std::io::{self, Read, Write};
use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpListener, TcpStream, ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use self::session::{client_greeting, report_to_frame, Session, SessionEvent};
use self::wire::{ConnectionRequest, Message, StreamDecoder, VrpnTime, COOKIE_LEN};
use super::config::{LengthUnit, UpAxis, VrpnConfig, VrpnTransport};
use super::frame_convert::SystemFrameDefaults;
use super::pipeline::Pipeline;
use super::worker::{ThreadedSource, WorkerContext, WorkerEvent, WorkerLoop};
use super::MocapError;

/// VRPN's default port.
pub const DEFAULT_PORT: u16 = 3883;

/// VRPN servers stream z-up metres unless configured otherwise.
pub const FRAME_DEFAULTS: SystemFrameDefaults = SystemFrameDefaults {
    up_axis: UpAxis::Z,
    units: LengthUnit::M,
};

const CONNECT_TIMEOUT: Duration = Duration::from_secs(1);
const COOKIE_TIMEOUT: Duration = Duration::from_secs(2);
/// UDP mode: how often the connection request is repeated until the server calls back.
pub const CALL_BACK_RETRY: Duration = Duration::from_secs(1);
/// Longest readiness wait, so the loop sees a stop request in time.
const WAIT_SLICE: Duration = Duration::from_millis(50);
/// Datagrams taken per wake-up before the TCP stream gets its turn.
const DATAGRAMS_PER_WAKE: usize = 256;

/// One server and the trackers read from it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServerTarget {
    pub host: String,
    pub port: u16,
    pub trackers: Vec<String>,
}

fn split_host_port(text: &str) -> Result<(String, u16), String> {
    match text.rsplit_once(':') {
        Some((host, port)) if !host.contains(':') => port
            .parse::<u16>()
            .map(|p| (host.to_string(), p))
            .map_err(|_| format!("{port:?} is not a port number")),
        _ => Ok((text.to_string(), DEFAULT_PORT)),
    }
}

/// Group `trackers` (`name@host[:port]` or `name` with `server`) by server. Pure.
pub fn server_targets(config: &VrpnConfig) -> Result<Vec<ServerTarget>, String> {
    if config.trackers.is_empty() {
        return Err("mocap.trackers: list at least one tracker (e.g. \"cf1@192.168.1.10\")".into());
    }
    let mut out: Vec<ServerTarget> = Vec::new();
    for (i, entry) in config.trackers.iter().enumerate() {
        let (name, server) = match entry.split_once('@') {
            Some((name, server)) => (name, server.to_string()),
            None => match &config.server {
                Some(server) => (entry.as_str(), server.clone()),
                None => {
                    return Err(format!(
                        "mocap.trackers[{i}]: {entry:?} has no @host and mocap.server is not set"
                    ))
                }
            },
        };
        if name.is_empty() || server.is_empty() {
            return Err(format!(
                "mocap.trackers[{i}]: {entry:?} is not name@host[:port]"
            ));
        }
        let (host, port) =
            split_host_port(&server).map_err(|e| format!("mocap.trackers[{i}]: {e}"))?;
        match out.iter_mut().find(|t| t.host == host && t.port == port) {
            Some(t) if t.trackers.iter().any(|n| n == name) => {
                return Err(format!("mocap.trackers[{i}]: {entry:?} is listed twice"))
            }
            Some(t) => t.trackers.push(name.to_string()),
            None => out.push(ServerTarget {
                host,
                port,
                trackers: vec![name.to_string()],
            }),
        }
    }
    Ok(out)
}

/// Start the VRPN source (one socket thread per server).
pub fn open(config: &VrpnConfig, run_start: Instant) -> Result<ThreadedSource, MocapError> {
    let targets = server_targets(config).map_err(|detail| MocapError::Config {
        source_name: "vrpn".into(),
        detail,
    })?;
    let name = format!(
        "vrpn {}",
        targets
            .iter()
            .map(|t| format!("{}:{}", t.host, t.port))
            .collect::<Vec<_>>()
            .join(",")
    );
    let pipeline = Pipeline::new(
        &name,
        &config.bodies,
        &config.frame,
        FRAME_DEFAULTS,
        &config.validation,
    )?;
    let transport = config.transport;
    let reconnect = Duration::from_millis(config.reconnect_interval_ms);
    let loops: Vec<(String, WorkerLoop)> = targets
        .into_iter()
        .map(|target| -> (String, WorkerLoop) {
            let link = format!("{}:{}", target.host, target.port);
            let body: WorkerLoop =
                Box::new(move |ctx| run_server(&target, transport, reconnect, &ctx));
            (link, body)
        })
        .collect();
    ThreadedSource::spawn_links(name, pipeline, run_start, loops)
}

/// The connect → read → reconnect loop for one server.
pub fn run_server(
    target: &ServerTarget,
    transport: VrpnTransport,
    reconnect: Duration,
    ctx: &WorkerContext,
) {
    let mut frame_number = 0u64;
    let peer = format!("{}:{}", target.host, target.port);
    ctx.reconnect_loop(&peer, reconnect, || {
        run_session(target, transport, ctx, &mut frame_number)
    });
}

fn wall_time() -> VrpnTime {
    let t = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    VrpnTime {
        sec: t.as_secs() as i32,
        usec: t.subsec_micros() as i32,
    }
}

fn is_would_block(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
    )
}

fn io_err(what: &str, e: io::Error) -> String {
    format!("{what}: {e}")
}

/// What one message does to the session; `Err` ends the connection.
fn dispatch(
    peer: &str,
    session: &mut Session,
    message: &Message,
    ctx: &WorkerContext,
    frame_number: &mut u64,
    reliable: bool,
) -> Result<(), String> {
    let result = match session.handle(message) {
        Ok(Some(SessionEvent::Report {
            tracker,
            time,
            report,
        })) => {
            *frame_number += 1;
            ctx.send(WorkerEvent::Frame(report_to_frame(
                &tracker,
                time,
                &report,
                *frame_number,
                ctx.now(),
            )));
            Ok(())
        }
        Ok(Some(SessionEvent::Disconnect)) => Err("the server sent its disconnect message".into()),
        Ok(None) => Ok(()),
        Err(e) if reliable => Err(e.to_string()),
        Err(e) => {
            ctx.send(WorkerEvent::Malformed(e.to_string()));
            Ok(())
        }
    };
    if let Some(missing) = session.take_missing_trackers() {
        ctx.send(WorkerEvent::Warning(format!("{peer}: {missing}")));
    }
    result
}

fn resolve(target: &ServerTarget) -> Result<SocketAddr, String> {
    (target.host.as_str(), target.port)
        .to_socket_addrs()
        .map_err(|e| format!("cannot resolve: {e}"))?
        .next()
        .ok_or_else(|| "the host name resolves to no address".to_string())
}

/// UDP mode's connection: request a call-back until the server connects to our listening
/// port. Returns the call-back stream and the UDP socket reports will arrive on, or `None`
/// when asked to stop.
fn await_call_back(
    peer: &str,
    server: SocketAddr,
    ctx: &WorkerContext,
) -> Result<Option<(TcpStream, UdpSocket)>, String> {
    if server.is_ipv6() {
        // A server accepts only letters, digits and dots as the call-back host.
        return Err(format!(
            "{server} is an IPv6 address: VRPN's UDP connection request names an IPv4 host; \
             use transport = \"tcp\""
        ));
    }
    let request_socket = UdpSocket::bind((Ipv4Addr::UNSPECIFIED, 0))
        .map_err(|e| io_err("bind the request socket", e))?;
    // Connecting a UDP socket sends nothing; it picks the interface that routes to the
    // server, whose address the server must call back.
    request_socket
        .connect(server)
        .map_err(|e| io_err("route to the server", e))?;
    let local_ip = request_socket
        .local_addr()
        .map_err(|e| io_err("local address", e))?
        .ip();
    let listener =
        TcpListener::bind((local_ip, 0)).map_err(|e| io_err("open the call-back port", e))?;
    listener
        .set_nonblocking(true)
        .map_err(|e| io_err("set nonblocking", e))?;
    let reports = UdpSocket::bind((local_ip, 0)).map_err(|e| io_err("bind the UDP socket", e))?;
    let request = wire::emit_connection_request(&ConnectionRequest {
        host: local_ip.to_string(),
        port: listener
            .local_addr()
            .map_err(|e| io_err("call-back port", e))?
            .port(),
    });
    let mut sent = 0u32;
    loop {
        match request_socket.send(&request) {
            // No server on that port yet (an ICMP answer to the previous request): retry.
            Err(e) if e.kind() != io::ErrorKind::ConnectionRefused => {
                return Err(io_err("send the connection request", e))
            }
            _ => sent += 1,
        }
        if sent == 2 {
            // Said once per attempt: the status shows why nothing streams yet.
            ctx.send(WorkerEvent::Disconnected(format!(
                "{peer}: no call-back yet to the connection request (UDP to {server}, repeated every {} s)",
                CALL_BACK_RETRY.as_secs()
            )));
        }
        let next_request = Instant::now() + CALL_BACK_RETRY;
        loop {
            if ctx.should_stop() {
                return Ok(None);
            }
            match listener.accept() {
                Ok((stream, _)) => return Ok(Some((stream, reports))),
                Err(e) if is_would_block(&e) => {}
                Err(e) => return Err(io_err("accept the call-back", e)),
            }
            let left = next_request.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            readiness::wait_readable(&[&listener], left.min(WAIT_SLICE))
                .map_err(|e| io_err("wait for the call-back", e))?;
        }
    }
}

fn run_session(
    target: &ServerTarget,
    transport: VrpnTransport,
    ctx: &WorkerContext,
    frame_number: &mut u64,
) -> Result<(), String> {
    let server = resolve(target)?;
    let peer = format!("{}:{}", target.host, target.port);
    let (mut tcp, udp) = match transport {
        VrpnTransport::Udp => match await_call_back(&peer, server, ctx)? {
            Some((tcp, udp)) => (tcp, Some(udp)),
            None => return Ok(()),
        },
        VrpnTransport::Tcp => (
            TcpStream::connect_timeout(&server, CONNECT_TIMEOUT)
                .map_err(|e| io_err("connect", e))?,
            None,
        ),
    };
    tcp.set_nonblocking(false)
        .map_err(|e| io_err("set blocking", e))?;
    tcp.set_nodelay(true)
        .map_err(|e| io_err("set_nodelay", e))?;
    tcp.set_read_timeout(Some(COOKIE_TIMEOUT))
        .map_err(|e| io_err("set timeout", e))?;
    tcp.write_all(&wire::cookie())
        .map_err(|e| io_err("send cookie", e))?;
    let mut cookie = [0u8; COOKIE_LEN];
    tcp.read_exact(&mut cookie)
        .map_err(|e| io_err("read the server's cookie", e))?;
    wire::check_cookie(&cookie).map_err(|e| e.to_string())?;

    let udp_address = match &udp {
        Some(socket) => Some(socket.local_addr().map_err(|e| io_err("UDP address", e))?),
        None => None,
    };
    let udp_ip_text = udp_address.map(|a| a.ip().to_string());
    let greeting = client_greeting(
        target.trackers.iter().map(String::as_str),
        udp_address
            .zip(udp_ip_text.as_deref())
            .map(|(a, ip)| (ip, a.port())),
        wall_time(),
    );
    tcp.write_all(&greeting)
        .map_err(|e| io_err("send descriptions", e))?;
    ctx.send(WorkerEvent::Connected(format!(
        "{}:{} ({} trackers, reports by {})",
        target.host,
        target.port,
        target.trackers.len(),
        if udp.is_some() { "UDP" } else { "TCP" }
    )));
    let mut session = Session::new(target.trackers.iter().map(String::as_str));
    stream(
        &peer,
        &mut tcp,
        udp.as_ref(),
        server.ip(),
        &mut session,
        ctx,
        frame_number,
    )
}

/// Read both sockets until the connection ends (`Err`) or the loop is asked to stop.
fn stream(
    peer: &str,
    tcp: &mut TcpStream,
    udp: Option<&UdpSocket>,
    server_ip: IpAddr,
    session: &mut Session,
    ctx: &WorkerContext,
    frame_number: &mut u64,
) -> Result<(), String> {
    tcp.set_nonblocking(true)
        .map_err(|e| io_err("set nonblocking", e))?;
    if let Some(socket) = udp {
        socket
            .set_nonblocking(true)
            .map_err(|e| io_err("set nonblocking", e))?;
    }
    let mut decoder = StreamDecoder::new();
    let mut buf = vec![0u8; 65_536];
    loop {
        if ctx.should_stop() {
            return Ok(());
        }
        let ready = match udp {
            Some(socket) => readiness::wait_readable(&[&*tcp, socket], WAIT_SLICE),
            None => readiness::wait_readable(&[&*tcp], WAIT_SLICE),
        }
        .map_err(|e| io_err("wait for data", e))?;
        // TCP first: it carries the descriptions this wake-up's reports may need.
        if ready.first() == Some(&true) {
            loop {
                match tcp.read(&mut buf) {
                    Ok(0) => return Err("the server closed the connection".into()),
                    Ok(n) => {
                        decoder.feed(&buf[..n]);
                        while let Some(m) = decoder
                            .next_message()
                            .map_err(|e| format!("TCP stream: {e}"))?
                        {
                            dispatch(peer, session, &m, ctx, frame_number, true)?;
                        }
                    }
                    Err(e) if is_would_block(&e) => break,
                    Err(e) => return Err(io_err("TCP receive", e)),
                }
            }
        }
        if let (Some(socket), Some(true)) = (udp, ready.get(1)) {
            for _ in 0..DATAGRAMS_PER_WAKE {
                match socket.recv_from(&mut buf) {
                    Ok((n, from)) if from.ip() == server_ip => {
                        match wire::parse_datagram(&buf[..n]) {
                            Ok(messages) => {
                                for m in &messages {
                                    dispatch(peer, session, m, ctx, frame_number, false)?;
                                }
                            }
                            Err(e) => {
                                ctx.send(WorkerEvent::Malformed(format!(
                                    "UDP datagram from {from}: {e}"
                                )));
                            }
                        }
                    }
                    Ok(_) => {}
                    Err(e) if is_would_block(&e) => break,
                    Err(e) => return Err(io_err("UDP receive", e)),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(trackers: &[&str], server: Option<&str>) -> VrpnConfig {
        VrpnConfig {
            trackers: trackers.iter().map(|s| s.to_string()).collect(),
            server: server.map(Into::into),
            transport: VrpnTransport::Udp,
            reconnect_interval_ms: 100,
            bodies: vec![],
            frame: Default::default(),
            validation: Default::default(),
        }
    }

    #[test]
    fn trackers_on_one_server_share_a_connection() {
        let t = server_targets(&cfg(
            &[
                "cf1@10.0.0.1",
                "cf2@10.0.0.1:3883",
                "cf3@10.0.0.2:4000",
                "cf4",
            ],
            Some("10.0.0.2:4000"),
        ))
        .unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t[0].trackers, vec!["cf1", "cf2"]);
        assert_eq!((t[1].host.as_str(), t[1].port), ("10.0.0.2", 4000));
        assert_eq!(t[1].trackers, vec!["cf3", "cf4"]);
    }

    #[test]
    fn bad_tracker_entries_name_the_index() {
        let e = server_targets(&cfg(&["cf1@h", "cf2"], None)).unwrap_err();
        assert!(e.starts_with("mocap.trackers[1]:"), "{e}");
        let e = server_targets(&cfg(&["cf1@h:99999"], None)).unwrap_err();
        assert!(e.starts_with("mocap.trackers[0]:"), "{e}");
        let e = server_targets(&cfg(&["cf1@h", "cf1@h"], None)).unwrap_err();
        assert!(e.contains("twice"), "{e}");
        assert!(server_targets(&cfg(&[], None)).is_err());
    }
}
