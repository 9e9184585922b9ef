//! Qualisys Track Manager over its real-time protocol (RT 1.22–1.28, little-endian port).
//!
//! flockd speaks the protocol itself: the handshake (welcome, version negotiation,
//! `GetState`, `GetParameters 6D`, `StreamFrames`) and the packet framing run here over a
//! plain `TcpStream` (and `UdpSocket`), and every packet is checked by
//! [`qualisys_frame`](super::qualisys_frame) before anything reads it. The `qualisys`
//! crate's client is not used: 0.2.1 aborts the process on some malformed data packets and
//! decodes inside `Protocol::receive`, where flockd could not guard it. A packet that fails
//! the checks is counted (`malformed`) with the error (byte offset and field) as
//! `last_error`, logged, and skipped; a header that cannot be framed (size < 8 or over
//! 16 MiB), a packet that stops arriving mid-way (2 s) or a closed socket ends the session
//! and the loop reconnects. The client is blocking, so it runs on its own thread
//! ([`run_client`]); [`decode`] and [`body_names_from_6d_xml`] are pure.
//!
//! Protocol facts used: bodies arrive in the order of the 6DOF settings XML
//! (`GetParameters 6D` → `<The_6D><Body><Name>…</Name>…</Body>…`); positions are
//! millimetres in QTM's frame (z up by default); the rotation is a 3×3 matrix of nine
//! floats in **column-major** order (QTM's RT protocol documentation; Crazyswarm's
//! libmotioncapture reads it the same way); a body QTM cannot see comes with NaN in every
//! field. So: all-NaN position → `tracked = false` (a dropout); a rotation matrix that is not
//! orthonormal within 0.05 becomes a zero quaternion, which validation rejects as
//! `bad_quaternion`. The data packet's timestamp (µs) is the source time. Ids are the
//! 1-based position in the 6DOF list, as QTM's project options number them.

use std::io::{ErrorKind, Read, Write};
use std::net::{TcpStream, ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

use nalgebra::{Matrix3, Quaternion, Rotation3};

use super::config::{LengthUnit, QualisysConfig, UpAxis};
use super::frame_convert::SystemFrameDefaults;
use super::pipeline::{Pipeline, RawFrame};
use super::qualisys_frame::{
    self as wire, event, parse_packet, DataPacket, FrameError, PacketAssembler, RtPacket,
};
use super::worker::{ThreadedSource, WorkerContext, WorkerEvent, WorkerLoop};
use super::{BodySample, MocapError, MocapFrame};
use crate::model::{Quat, Vec3};

/// QTM streams z-up millimetres by default.
pub const FRAME_DEFAULTS: SystemFrameDefaults = SystemFrameDefaults {
    up_axis: UpAxis::Z,
    units: LengthUnit::Mm,
};

const READ_TIMEOUT: Duration = Duration::from_millis(50);
const COMMAND_TIMEOUT: Duration = Duration::from_secs(2);
const ORTHONORMAL_TOLERANCE: f64 = 0.05;

fn unescape(text: &str) -> String {
    text.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// Body names, in stream order, from the `GetParameters 6D` XML. Pure; tolerant of other
/// elements and attributes; a `<Body>` without `<Name>` gets an empty name.
pub fn body_names_from_6d_xml(xml: &str) -> Vec<String> {
    let section = match (xml.find("<The_6D"), xml.find("</The_6D>")) {
        (Some(start), Some(end)) if start < end => &xml[start..end],
        (Some(start), _) => &xml[start..],
        _ => xml,
    };
    let mut names = Vec::new();
    let mut rest = section;
    while let Some(at) = rest.find("<Body") {
        rest = &rest[at + 5..];
        // `<Bodies>` (the count) is not a body.
        if !rest.starts_with('>') && !rest.starts_with(' ') {
            continue;
        }
        let end = rest.find("</Body>").unwrap_or(rest.len());
        let body = &rest[..end];
        let name = body
            .find("<Name>")
            .and_then(|s| {
                let after = &body[s + 6..];
                after.find("</Name>").map(|e| unescape(after[..e].trim()))
            })
            .unwrap_or_default();
        names.push(name);
        rest = &rest[end..];
    }
    names
}

/// A QTM rotation matrix (nine floats, column-major) as a quaternion; a zero quaternion when
/// it is not a rotation (see module docs), NaN when a value is not finite.
///
/// Closed form, no iteration: nalgebra's `Rotation3::from_matrix` (the nearest-rotation
/// iteration) never returns for some inputs, e.g. an infinity in the matrix (found by the
/// fuzz target), and its perturbation loop is unbounded whatever `max_iter` says. A matrix
/// within the tolerance goes through the trace-branch (Shepperd) conversion and is
/// normalised; for QTM's float-rounded rotations that is exact to float precision.
pub fn rotation_to_quat(m: &[f32; 9]) -> Quat {
    let not_a_rotation = |w: f64| Quat::new_unchecked(Quaternion::new(w, 0.0, 0.0, 0.0));
    if m.iter().any(|v| !v.is_finite()) {
        return not_a_rotation(f64::NAN);
    }
    let r = Matrix3::from_column_slice(&m.map(f64::from));
    let error = (r.transpose() * r - Matrix3::identity()).abs().max();
    if !(error.is_finite() && error <= ORTHONORMAL_TOLERANCE && r.determinant() > 0.0) {
        return not_a_rotation(0.0);
    }
    let q = Quat::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)).into_inner();
    let norm = q.norm();
    if !(norm.is_finite() && norm > 0.5) {
        return not_a_rotation(0.0);
    }
    Quat::new_unchecked(q / norm)
}

/// One checked QTM data packet → a frame in QTM's frame and units (pure). `None` when the
/// packet has no 6D component (type 5, else 6D with residuals, type 11).
pub fn decode(frame: &DataPacket, names: &[String], received_at: Duration) -> Option<RawFrame> {
    let bodies = frame.bodies_6d.as_ref()?;
    let samples = bodies
        .bodies
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let p = b.position.map(f64::from);
            let id = i32::try_from(i + 1).unwrap_or(i32::MAX);
            BodySample {
                name: names
                    .get(i)
                    .filter(|n| !n.is_empty())
                    .cloned()
                    .unwrap_or_else(|| id.to_string()),
                id: Some(id),
                position: Vec3::from(p),
                orientation: Some(rotation_to_quat(&b.rotation)),
                tracked: !p.iter().all(|v| v.is_nan()),
            }
        })
        .collect();
    Some(RawFrame {
        frame: MocapFrame {
            frame_number: u64::from(frame.frame_number),
            source_time_s: Some(frame.timestamp_us as f64 * 1e-6),
            received_at,
            bodies: samples,
        },
        system_latency_s: None,
    })
}

/// Start the Qualisys source.
pub fn open(config: &QualisysConfig, run_start: Instant) -> Result<ThreadedSource, MocapError> {
    let name = format!("qualisys {}:{}", config.server, config.base_port);
    let pipeline = Pipeline::new(
        &name,
        &config.bodies,
        &config.frame,
        FRAME_DEFAULTS,
        &config.validation,
    )?;
    let config = config.clone();
    let body: WorkerLoop = Box::new(move |ctx| run_client(&config, &ctx));
    ThreadedSource::spawn(name, pipeline, run_start, vec![body])
}

/// The connect → stream → reconnect loop.
pub fn run_client(config: &QualisysConfig, ctx: &WorkerContext) {
    let peer = format!("{}:{}", config.server, config.base_port);
    ctx.reconnect_loop(
        &peer,
        Duration::from_millis(config.reconnect_interval_ms),
        || run_session(config, ctx),
    );
}

const WELCOME_MESSAGE: &str = "QTM RT Interface connected";
/// Newest to oldest, as the `qualisys` crate (and QTM's C++ SDK) negotiate.
const VERSIONS: std::ops::RangeInclusive<u32> = 22..=28;
const CONNECT_TIMEOUT: Duration = Duration::from_secs(1);
/// A packet whose header arrived but whose rest has not within this is truncated.
const STALL_TIMEOUT: Duration = Duration::from_secs(2);
/// Log the first rejected packet of a session, then every this many.
const LOG_EVERY: u64 = 1000;

/// What one read produced.
enum Received {
    Packet(RtPacket),
    /// Framed but failed the checks: skip it, the stream stays in step.
    Rejected(FrameError),
    /// Nothing within the timeout.
    Idle,
}

/// Counts and logs rejected packets, and reports them to the source.
struct Rejections<'a> {
    ctx: &'a WorkerContext,
    peer: &'a str,
    count: u64,
}

impl Rejections<'_> {
    fn report(&mut self, what: &str, e: &FrameError) {
        let detail = format!("QTM {what} rejected: {e}");
        if self.count.is_multiple_of(LOG_EVERY) {
            tracing::warn!(
                peer = self.peer,
                rejected = self.count + 1,
                "{detail} (packet skipped)"
            );
        }
        self.count += 1;
        self.ctx.send(WorkerEvent::Malformed(detail));
    }
}

/// One TCP connection to QTM's little-endian port, framed by [`PacketAssembler`].
struct RtConnection {
    stream: TcpStream,
    assembler: PacketAssembler,
    chunk: Vec<u8>,
    /// When the packet in progress last grew (for [`STALL_TIMEOUT`]).
    last_progress: Instant,
}

impl RtConnection {
    fn connect(host: &str, base_port: u16) -> Result<Self, String> {
        // base + 1 is the little-endian listener (base itself speaks RT 1.0).
        let port = base_port
            .checked_add(1)
            .ok_or_else(|| format!("base port {base_port} + 1 is not a port"))?;
        let addr = (host, port)
            .to_socket_addrs()
            .map_err(|e| format!("resolve {host}:{port}: {e}"))?
            .next()
            .ok_or_else(|| format!("resolve {host}:{port}: no address"))?;
        let stream = TcpStream::connect_timeout(&addr, CONNECT_TIMEOUT)
            .map_err(|e| format!("connect {addr}: {e}"))?;
        stream
            .set_nodelay(true)
            .and_then(|()| stream.set_write_timeout(Some(CONNECT_TIMEOUT)))
            .map_err(|e| format!("socket options: {e}"))?;
        Ok(Self {
            stream,
            assembler: PacketAssembler::new(),
            chunk: vec![0; 64 * 1024],
            last_progress: Instant::now(),
        })
    }

    fn send(&mut self, command: &str) -> Result<(), String> {
        self.stream
            .write_all(&wire::encode_command(command))
            .map_err(|e| format!("send {command:?}: {e}"))
    }

    /// The next packet, waiting at most `timeout` for bytes. `Err` ends the session.
    fn receive(&mut self, timeout: Duration) -> Result<Received, String> {
        let deadline = Instant::now() + timeout;
        loop {
            match self.assembler.next_packet() {
                Ok(Some(bytes)) => {
                    return Ok(match parse_packet(bytes) {
                        Ok(p) => Received::Packet(p),
                        Err(e) => Received::Rejected(e),
                    })
                }
                Ok(None) => {}
                Err(e) => {
                    return Err(format!(
                        "packet header rejected: {e}: stream cannot be framed"
                    ))
                }
            }
            let pending = self.assembler.pending();
            if pending > 0 && self.last_progress.elapsed() > STALL_TIMEOUT {
                return Err(format!(
                    "packet truncated ({pending} bytes received, {} more never arrived): \
                     stream desynchronised",
                    self.assembler.needed().max(1)
                ));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(Received::Idle);
            }
            self.stream
                .set_read_timeout(Some(left.max(Duration::from_millis(1))))
                .map_err(|e| format!("connection: {e}"))?;
            match self.stream.read(&mut self.chunk) {
                Ok(0) => return Err("connection closed by QTM".into()),
                Ok(n) => {
                    self.last_progress = Instant::now();
                    self.assembler.feed(&self.chunk[..n]);
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(format!("connection: {e}")),
            }
        }
    }

    /// Wait up to `timeout` for a packet `pick` accepts (`Some`); others are skipped,
    /// rejected ones reported. `Ok(None)` on timeout.
    fn wait_for<T>(
        &mut self,
        timeout: Duration,
        rejections: &mut Rejections<'_>,
        mut pick: impl FnMut(RtPacket) -> Option<T>,
    ) -> Result<Option<T>, String> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            match self.receive(left)? {
                Received::Packet(p) => {
                    if let Some(t) = pick(p) {
                        return Ok(Some(t));
                    }
                }
                Received::Rejected(e) => rejections.report("packet", &e),
                Received::Idle => {}
            }
        }
    }

    /// Send a command; its reply (`Ok(Ok)` a command response, `Ok(Err)` QTM's error
    /// packet). Events and other packets in between are skipped.
    fn command(
        &mut self,
        command: &str,
        rejections: &mut Rejections<'_>,
    ) -> Result<Result<String, String>, String> {
        self.send(command)?;
        self.wait_for(COMMAND_TIMEOUT, rejections, |p| match p {
            RtPacket::Command(s) => Some(Ok(s)),
            RtPacket::Error(e) => Some(Err(e)),
            _ => None,
        })?
        .ok_or_else(|| format!("{command}: no reply within {COMMAND_TIMEOUT:?}"))
    }

    /// Welcome and version negotiation (1.28 down to 1.22); the negotiated minor version.
    fn handshake(&mut self, rejections: &mut Rejections<'_>) -> Result<u32, String> {
        let welcome = self.wait_for(CONNECT_TIMEOUT, rejections, Some)?;
        match welcome {
            Some(RtPacket::Command(s)) if s == WELCOME_MESSAGE => {}
            Some(RtPacket::Error(e)) => return Err(format!("QTM refused: {e}")),
            other => return Err(format!("expected the QTM welcome, got {other:?}")),
        }
        let mut tried = Vec::new();
        for minor in VERSIONS.rev() {
            let want = format!("Version set to 1.{minor}");
            match self.command(&format!("Version 1.{minor}"), rejections)? {
                Ok(reply) if reply.trim().eq_ignore_ascii_case(&want) => {
                    // Prime QTM's state as the C++ SDK does; not every setup answers.
                    self.send("GetState")?;
                    let _ = self.wait_for(COMMAND_TIMEOUT, rejections, |p| match p {
                        RtPacket::Event(e) => Some(e),
                        _ => None,
                    })?;
                    return Ok(minor);
                }
                Ok(reply) => tried.push(format!("1.{minor} ({reply:?})")),
                Err(e) => tried.push(format!("1.{minor} (QTM error {e:?})")),
            }
        }
        Err(format!(
            "no protocol version accepted: {}",
            tried.join(", ")
        ))
    }

    fn body_names(&mut self, rejections: &mut Rejections<'_>) -> Result<Vec<String>, String> {
        self.send("GetParameters 6D")?;
        match self.wait_for(COMMAND_TIMEOUT, rejections, |p| match p {
            RtPacket::Xml(x) => Some(Ok(x)),
            RtPacket::Error(e) => Some(Err(e)),
            _ => None,
        })? {
            Some(Ok(xml)) => Ok(body_names_from_6d_xml(&xml)),
            Some(Err(e)) => Err(format!("GetParameters 6D: QTM error: {e}")),
            None => Err(format!(
                "GetParameters 6D: no reply within {COMMAND_TIMEOUT:?}"
            )),
        }
    }

    fn stream_frames(&mut self, udp_port: Option<u16>) -> Result<(), String> {
        match udp_port {
            Some(port) => self.send(&format!("StreamFrames AllFrames UDP:{port} 6D")),
            None => self.send("StreamFrames AllFrames 6D"),
        }
    }
}

/// QTM's UDP stream: one whole packet per datagram.
struct UdpStream {
    socket: UdpSocket,
    buf: Vec<u8>,
}

impl UdpStream {
    fn bind(port: u16) -> Result<(Self, u16), String> {
        let socket = UdpSocket::bind(("0.0.0.0", port))
            .and_then(|s| s.set_read_timeout(Some(READ_TIMEOUT)).map(|()| s))
            .map_err(|e| format!("bind UDP port {port}: {e}"))?;
        let local = socket
            .local_addr()
            .map_err(|e| format!("bind UDP port {port}: {e}"))?
            .port();
        let buf = vec![0; 65536];
        Ok((Self { socket, buf }, local))
    }

    fn receive(&mut self) -> Result<Received, String> {
        match self.socket.recv(&mut self.buf) {
            Ok(n) => Ok(match parse_packet(&self.buf[..n]) {
                Ok(p) => Received::Packet(p),
                Err(e) => Received::Rejected(e),
            }),
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                ) =>
            {
                Ok(Received::Idle)
            }
            Err(e) => Err(format!("UDP: {e}")),
        }
    }
}

fn run_session(config: &QualisysConfig, ctx: &WorkerContext) -> Result<(), String> {
    let peer = format!("{}:{}", config.server, config.base_port);
    let mut rejections = Rejections {
        ctx,
        peer: &peer,
        count: 0,
    };
    let mut rt = RtConnection::connect(&config.server, config.base_port)?;
    let minor = rt.handshake(&mut rejections)?;
    let mut names = rt.body_names(&mut rejections)?;
    let mut udp = match config.udp_port {
        Some(port) => {
            let (socket, port) = UdpStream::bind(port)?;
            rt.stream_frames(Some(port))?;
            Some(socket)
        }
        None => {
            rt.stream_frames(None)?;
            None
        }
    };
    ctx.send(WorkerEvent::Connected(format!(
        "QTM RT 1.{minor} ({} bodies)",
        names.len()
    )));
    let mut refresh_names = false;
    loop {
        if ctx.should_stop() {
            let _ = rt.send("StreamFrames Stop");
            return Ok(());
        }
        if refresh_names {
            // Settings changed: the body list may have too. Re-read it, then stream on.
            rt.send("StreamFrames Stop")?;
            if let Ok(n) = rt.body_names(&mut rejections) {
                names = n;
            }
            rt.stream_frames(None)?;
            refresh_names = false;
        }
        let received = match udp.as_mut() {
            Some(u) => u.receive()?,
            None => rt.receive(READ_TIMEOUT)?,
        };
        match received {
            Received::Packet(RtPacket::Data(frame)) => {
                if let Some(raw) = decode(&frame, &names, ctx.now()) {
                    ctx.send(WorkerEvent::Frame(raw));
                }
            }
            Received::Packet(RtPacket::Event(event::CAMERA_SETTINGS_CHANGED)) if udp.is_none() => {
                refresh_names = true
            }
            Received::Packet(RtPacket::Event(event::QTM_SHUTTING_DOWN)) => {
                return Err("QTM is shutting down".into())
            }
            Received::Packet(RtPacket::Error(e)) => {
                ctx.send(WorkerEvent::Malformed(format!("QTM error: {e}")));
            }
            Received::Packet(_) | Received::Idle => {}
            Received::Rejected(e) => rejections.report("packet", &e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_come_from_body_elements_in_order() {
        // Shape of QTM's 6D settings XML (RT protocol docs), trimmed.
        let xml = "<QTM_Parameters_Ver_1.25><The_6D><Bodies>3</Bodies>\
            <Body><Name>cf1</Name><Color R=\"255\" G=\"0\" B=\"0\"/><Point><X>1</X></Point></Body>\
            <Body><Name> cf &amp; 2 </Name></Body>\
            <Body><Color R=\"0\" G=\"0\" B=\"0\"/></Body>\
            </The_6D></QTM_Parameters_Ver_1.25>";
        assert_eq!(body_names_from_6d_xml(xml), vec!["cf1", "cf & 2", ""]);
        assert!(body_names_from_6d_xml("<not xml").is_empty());
    }

    #[test]
    fn column_major_matrix_becomes_the_same_rotation() {
        let q = Quat::from_euler_angles(0.1, -0.2, 0.7);
        let m = q.to_rotation_matrix();
        let mut cols = [0f32; 9];
        for (i, v) in m.matrix().as_slice().iter().enumerate() {
            cols[i] = *v as f32; // nalgebra stores column-major too
        }
        let back = rotation_to_quat(&cols);
        assert!(back.angle_to(&q) < 1e-5);
        // Row-major reading would be the inverse rotation: make sure we are not doing that.
        assert!(back.angle_to(&q.inverse()) > 0.1);
        let bad = rotation_to_quat(&[2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        assert_eq!(bad.as_ref().norm(), 0.0);
        let nan = rotation_to_quat(&[f32::NAN; 9]);
        assert!(nan.as_ref().coords.iter().any(|v| v.is_nan()));
    }
}
