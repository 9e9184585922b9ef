//! The Qualisys client against a QTM test server on loopback.
//!
//! The server speaks the QTM RT protocol's little-endian framing (`u32` size including the
//! 8-byte header, `u32` packet type: 1 command, 2 XML, 3 data, 6 event), answers the
//! handshake the `qualisys` crate performs (welcome string, `Version 1.28` → `Version set to
//! 1.28`, `GetState` → an event, `GetParameters 6D` → 6D settings XML) and streams data
//! packets with one 6D component (type 5: `u32` body count, `u16` drop rate, `u16`
//! out-of-sync rate, per body 3 + 9 `f32`: position in mm and a column-major rotation
//! matrix). Layouts from the RT protocol documentation as the crate implements it; no bytes
//! were captured from a real QTM.

use std::io::{Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use flockd::mocap::config::{BodyMapping, MocapConfig, QualisysConfig, ValidationConfig};
use flockd::mocap::open_source;
use flockd::mocap::qualisys_frame::{self as wire, FrameError, RtPacket};
use flockd::model::{Quat, Vec3};

use crate::common::hex::hex;
use crate::common::mocap::{collect, QUALISYS_REPRODUCER};

fn text(kind: u32, s: &str) -> Vec<u8> {
    let mut p = s.as_bytes().to_vec();
    p.push(0);
    wire::encode_packet(kind, &p)
}

const SIX_D_XML: &str = "<QTM_Parameters_Ver_1.28><The_6D><Bodies>3</Bodies>\
    <Body><Name>cf1</Name><Color R=\"255\" G=\"0\" B=\"0\"/></Body>\
    <Body><Name>cf2</Name></Body>\
    <Body><Name>wand</Name></Body></The_6D></QTM_Parameters_Ver_1.28>";

/// A 6D body: position in mm and a rotation (written column-major).
fn body(p_mm: [f32; 3], q: &Quat) -> Vec<u8> {
    let mut v = Vec::new();
    for x in p_mm {
        v.extend_from_slice(&x.to_le_bytes());
    }
    let m = q.to_rotation_matrix();
    for col in 0..3 {
        for row in 0..3 {
            v.extend_from_slice(&(m[(row, col)] as f32).to_le_bytes());
        }
    }
    v
}

fn nan_body() -> Vec<u8> {
    f32::NAN.to_le_bytes().repeat(12)
}

/// A whole data packet with one 6D component holding `bodies`.
fn data_packet(frame: u32, timestamp_us: u64, bodies: &[Vec<u8>]) -> Vec<u8> {
    wire::encode_packet(3, &payload(frame, timestamp_us, &[(5, six_d(bodies))]))
}

struct QtmTestServer {
    base_port: u16,
    streaming: Arc<Mutex<Option<TcpStream>>>,
    connections: Arc<AtomicUsize>,
    /// The client's UDP port when it asked for `StreamFrames … UDP:<port> 6D`.
    udp_port: Arc<Mutex<Option<u16>>>,
}

impl QtmTestServer {
    fn start() -> Self {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let streaming = Arc::new(Mutex::new(None));
        let connections = Arc::new(AtomicUsize::new(0));
        let udp_port = Arc::new(Mutex::new(None));
        let (s, c, u) = (streaming.clone(), connections.clone(), udp_port.clone());
        std::thread::spawn(move || {
            for stream in listener.incoming() {
                let Ok(stream) = stream else { return };
                let (s, c, u) = (s.clone(), c.clone(), u.clone());
                std::thread::spawn(move || Self::serve(stream, &s, &c, &u));
            }
        });
        // The client connects to base + 1 (little-endian listener).
        Self {
            base_port: port - 1,
            streaming,
            connections,
            udp_port,
        }
    }

    fn serve(
        mut stream: TcpStream,
        streaming: &Mutex<Option<TcpStream>>,
        count: &AtomicUsize,
        udp_port: &Mutex<Option<u16>>,
    ) {
        if stream
            .write_all(&text(1, "QTM RT Interface connected"))
            .is_err()
        {
            return;
        }
        loop {
            let mut header = [0u8; 8];
            if stream.read_exact(&mut header).is_err() {
                return;
            }
            let size = u32::from_le_bytes(header[..4].try_into().unwrap()) as usize;
            let mut body = vec![0u8; size.saturating_sub(8)];
            if stream.read_exact(&mut body).is_err() {
                return;
            }
            let command = String::from_utf8_lossy(&body)
                .trim_end_matches('\0')
                .to_string();
            let reply = if let Some(v) = command.strip_prefix("Version ") {
                Some(text(1, &format!("Version set to {v}")))
            } else if command == "GetState" {
                Some(wire::encode_packet(6, &[3])) // CaptureStarted
            } else if command == "GetParameters 6D" {
                Some(text(2, SIX_D_XML))
            } else if command.starts_with("StreamFrames AllFrames") {
                assert!(command.ends_with(" 6D"), "{command}");
                if let Some(rest) = command.split(" UDP:").nth(1) {
                    let port = rest.trim_end_matches(" 6D").parse().unwrap();
                    *udp_port.lock().unwrap() = Some(port);
                }
                *streaming.lock().unwrap() = Some(stream.try_clone().unwrap());
                count.fetch_add(1, Ordering::SeqCst);
                None
            } else {
                None
            };
            if let Some(r) = reply {
                if stream.write_all(&r).is_err() {
                    return;
                }
            }
        }
    }

    fn send(&self, bytes: &[u8]) {
        if let Some(s) = self.streaming.lock().unwrap().as_mut() {
            let _ = s.write_all(bytes);
        }
    }

    fn send_udp(&self, datagram: &[u8]) {
        let port = self.udp_port.lock().unwrap().expect("client asked for UDP");
        let socket = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        socket.send_to(datagram, ("127.0.0.1", port)).unwrap();
    }

    fn is_streaming(&self) -> bool {
        self.streaming.lock().unwrap().is_some()
    }

    fn drop_connection(&self) {
        if let Some(s) = self.streaming.lock().unwrap().take() {
            let _ = s.shutdown(Shutdown::Both);
        }
    }
}

fn config(base_port: u16) -> QualisysConfig {
    QualisysConfig {
        server: "127.0.0.1".into(),
        base_port,
        udp_port: None,
        reconnect_interval_ms: 50,
        bodies: vec![
            BodyMapping {
                name: "cf1".into(),
                id: None,
                rigid_body: None,
            },
            BodyMapping {
                name: "cf2".into(),
                id: Some(2),
                rigid_body: None,
            },
        ],
        frame: Default::default(), // QTM: z-up millimetres
        validation: ValidationConfig {
            max_age_ms: 60_000.0,
            ..ValidationConfig::default()
        },
    }
}

fn wait(cond: impl Fn() -> bool) -> bool {
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

#[test]
fn six_d_frames_come_out_named_in_metres_with_the_same_rotation() {
    let server = QtmTestServer::start();
    let start = Instant::now();
    let mut source = open_source(&MocapConfig::Qualisys(config(server.base_port)), start).unwrap();
    assert!(
        wait(|| server.is_streaming()),
        "client never asked for frames"
    );
    let yaw = Quat::from_euler_angles(0.0, 0.0, 0.8);
    let tilt = Quat::from_euler_angles(0.2, -0.1, 0.0);
    for k in 0..5u32 {
        let x = 1000.0 + 10.0 * k as f32;
        server.send(&data_packet(
            100 + k,
            2_000_000 + 10_000 * u64::from(k),
            &[
                body([x, -500.0, 1250.0], &yaw),
                body([0.0, 0.0, 300.0], &tilt),
                body([5.0, 5.0, 5.0], &Quat::identity()),
            ],
        ));
    }
    let frames = collect(source.as_mut(), start, 5);
    assert_eq!(frames.len(), 5);
    for (k, f) in frames.iter().enumerate() {
        assert_eq!(f.frame_number, 100 + k as u64);
        assert!((f.source_time_s.unwrap() - (2.0 + 0.01 * k as f64)).abs() < 1e-9);
        assert_eq!(f.bodies.len(), 2, "wand is not mapped");
        let cf1 = &f.bodies[0];
        assert_eq!(cf1.name, "cf1");
        let want = Vec3::new(1.0 + 0.01 * k as f64, -0.5, 1.25);
        assert!((cf1.position - want).norm() < 1e-6, "{}", cf1.position);
        assert!(cf1.orientation.unwrap().angle_to(&yaw) < 1e-5);
        let cf2 = &f.bodies[1];
        assert_eq!((cf2.name.as_str(), cf2.id), ("cf2", Some(2)));
        assert!(cf2.orientation.unwrap().angle_to(&tilt) < 1e-5);
    }
    let stats = source.statistics().unwrap();
    assert_eq!(stats.unmapped_samples, 5);
    assert!(stats.connected);
}

#[test]
fn a_body_qtm_cannot_see_is_a_dropout_and_a_lost_connection_reconnects() {
    let server = QtmTestServer::start();
    let start = Instant::now();
    let mut source = open_source(&MocapConfig::Qualisys(config(server.base_port)), start).unwrap();
    assert!(wait(|| server.is_streaming()));
    let q = Quat::identity();
    server.send(&data_packet(
        1,
        1_000_000,
        &[nan_body(), body([0.0, 0.0, 500.0], &q)],
    ));
    let frames = collect(source.as_mut(), start, 1);
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].bodies.len(), 1);
    assert_eq!(frames[0].bodies[0].name, "cf2");
    assert_eq!(
        source.statistics().unwrap().bodies["cf1"].dropped.untracked,
        1
    );

    server.drop_connection();
    assert!(wait(|| server.connections.load(Ordering::SeqCst) >= 2));
    assert!(wait(|| server.is_streaming()));
    server.send(&data_packet(
        2,
        1_010_000,
        &[body([0.0, 0.0, 500.0], &q), body([0.0, 0.0, 510.0], &q)],
    ));
    let frames = collect(source.as_mut(), start, 1);
    assert_eq!(frames.len(), 1, "frames after reconnecting");
    assert_eq!(frames[0].bodies.len(), 2);
    let stats = source.statistics().unwrap();
    assert!(stats.connects >= 2 && stats.connected, "{stats:?}");
}

// ---- flockd's own packet checks (`flockd::mocap::qualisys_frame`): bad bytes are errors
// naming the byte offset and the field, never a panic or an abort.

use crate::common::qualisys::qualisys_packet;

/// A data payload (no packet header) with these components (type, component payload).
fn payload(frame: u32, timestamp_us: u64, components: &[(u32, Vec<u8>)]) -> Vec<u8> {
    let mut p = timestamp_us.to_le_bytes().to_vec();
    p.extend_from_slice(&frame.to_le_bytes());
    p.extend_from_slice(&(components.len() as u32).to_le_bytes());
    for (kind, body) in components {
        p.extend_from_slice(&((8 + body.len()) as u32).to_le_bytes());
        p.extend_from_slice(&kind.to_le_bytes());
        p.extend_from_slice(body);
    }
    p
}

fn u32s(values: &[u32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// A 6D component payload (type 5): count, drop rate, out-of-sync rate, bodies.
fn six_d(bodies: &[Vec<u8>]) -> Vec<u8> {
    let mut c = u32s(&[bodies.len() as u32, 0]);
    for b in bodies {
        c.extend_from_slice(b);
    }
    c
}

/// The analog component that makes the crate abort: one device, `u32::MAX` channels,
/// 0 samples.
fn analog_abort() -> Vec<u8> {
    u32s(&[1, 7, u32::MAX, 0, 0])
}

fn rejected(payload: &[u8]) -> FrameError {
    match wire::parse_data(payload) {
        Err(e) => {
            assert!(e.offset <= payload.len(), "{e}");
            // The fuzz body takes it too (and would panic on a broken invariant).
            qualisys_packet(payload);
            e
        }
        Ok(p) => panic!("accepted a malformed payload: {p:?}"),
    }
}

#[test]
fn the_fuzz_reproducer_is_an_error_naming_offset_and_field() {
    let bytes = hex(QUALISYS_REPRODUCER);
    let e = rejected(&bytes);
    // 150 components cannot fit in the 108 bytes after the 16-byte data header.
    assert_eq!(
        (e.offset, e.field.as_str()),
        (12, "data component count"),
        "{e}"
    );
    assert!(
        e.to_string().starts_with("byte 12, data component count:"),
        "{e}"
    );
    // As a whole packet the offset counts the 8-byte packet header too.
    match wire::parse_packet(&wire::encode_packet(3, &bytes)) {
        Err(e) => assert_eq!((e.offset, e.field.as_str()), (20, "data component count")),
        Ok(p) => panic!("{p:?}"),
    }
    qualisys_packet(&bytes);
    qualisys_packet(&wire::encode_packet(3, &bytes));
}

#[test]
fn the_analog_shape_that_aborts_the_crate_is_rejected() {
    let q = Quat::identity();
    let p = payload(
        1,
        0,
        &[(3, analog_abort()), (5, six_d(&[body([1.0; 3], &q)]))],
    );
    let e = rejected(&p);
    // Data header 16 + component header 8 + device count 4 + id 4 = the channel count.
    assert_eq!(e.offset, 32, "{e}");
    assert_eq!(
        e.field, "component 0 (type 3) device 0 channel count",
        "{e}"
    );
    // Channels × samples that does not fit, and one that overflows usize arithmetic on
    // 32-bit targets (65536 × 65536 × 4).
    let e = rejected(&payload(1, 0, &[(3, u32s(&[1, 7, 4, 2, 0, 0, 0]))]));
    assert_eq!(
        e.field, "component 0 (type 3) device 0 channel × sample count",
        "{e}"
    );
    let e = rejected(&payload(1, 0, &[(3, u32s(&[1, 7, 65536, 65536, 0]))]));
    assert_eq!(
        e.field, "component 0 (type 3) device 0 channel × sample count",
        "{e}"
    );
    // Device count, single-sample analog, force plates.
    let e = rejected(&payload(1, 0, &[(3, u32s(&[u32::MAX]))]));
    assert_eq!(e.field, "component 0 (type 3) device count", "{e}");
    let e = rejected(&payload(1, 0, &[(13, u32s(&[1, 7, u32::MAX]))]));
    assert_eq!(
        e.field, "component 0 (type 13) device 0 channel count",
        "{e}"
    );
    let e = rejected(&payload(1, 0, &[(4, u32s(&[u32::MAX, 0, 0]))]));
    assert_eq!(e.field, "component 0 (type 4) plate count", "{e}");
    let e = rejected(&payload(1, 0, &[(4, u32s(&[1, 2, u32::MAX, 0]))]));
    assert_eq!(e.field, "component 0 (type 4) plate 0 sample count", "{e}");
    let e = rejected(&payload(1, 0, &[(15, u32s(&[u32::MAX]))]));
    assert_eq!(e.field, "component 0 (type 15) plate count", "{e}");
    // A well-formed analog device with zero samples and a few channels is fine.
    assert!(wire::parse_data(&payload(1, 0, &[(3, u32s(&[1, 7, 8, 0, 0]))])).is_ok());
}

#[test]
fn lying_sizes_and_counts_are_errors_with_offset_and_field() {
    let q = Quat::identity();
    let good = payload(9, 5, &[(5, six_d(&[body([1.0, 2.0, 3.0], &q)]))]);
    assert!(wire::parse_data(&good).is_ok());
    // Every truncation of a valid payload is an error, never a panic.
    for cut in 0..good.len() {
        let e = rejected(&good[..cut]);
        assert!(!e.field.is_empty());
    }
    let cases: Vec<(&str, Vec<u8>, usize, &str)> = vec![
        ("short header", good[..10].to_vec(), 8, "data frame number"),
        (
            "huge component count",
            {
                let mut p = good.clone();
                p[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
                p
            },
            12,
            "data component count",
        ),
        (
            "zero component size",
            {
                let mut p = good.clone();
                p[16..20].copy_from_slice(&0u32.to_le_bytes());
                p
            },
            16,
            "component 0 size",
        ),
        (
            "component size under its header",
            {
                let mut p = good.clone();
                p[16..20].copy_from_slice(&7u32.to_le_bytes());
                p
            },
            16,
            "component 0 size",
        ),
        (
            "component larger than the packet",
            {
                let mut p = good.clone();
                p[16..20].copy_from_slice(&10_000u32.to_le_bytes());
                p
            },
            16,
            "component 0 size",
        ),
        (
            "component size u32::MAX",
            {
                let mut p = good.clone();
                p[16..20].copy_from_slice(&u32::MAX.to_le_bytes());
                p
            },
            16,
            "component 0 size",
        ),
        (
            "huge 6D body count",
            {
                let mut p = good.clone();
                p[24..28].copy_from_slice(&u32::MAX.to_le_bytes());
                p
            },
            24,
            "component 0 (type 5) body count",
        ),
        (
            "6D body count one too many",
            {
                let mut p = good.clone();
                p[24..28].copy_from_slice(&2u32.to_le_bytes());
                p
            },
            24,
            "component 0 (type 5) body count",
        ),
        (
            "6D body count one too few",
            {
                let mut p = good.clone();
                p[24..28].copy_from_slice(&0u32.to_le_bytes());
                p
            },
            32,
            "component 0 (type 5)",
        ),
        (
            "bytes after the last component",
            {
                let mut p = good.clone();
                p.extend_from_slice(&[0; 3]);
                p
            },
            good.len(),
            "data packet",
        ),
        (
            "a second component that is missing",
            {
                let mut p = good.clone();
                p[12..16].copy_from_slice(&2u32.to_le_bytes());
                p.extend_from_slice(&[0; 8]);
                p
            },
            good.len(),
            "component 1 size",
        ),
        (
            "huge 3D marker count",
            payload(1, 0, &[(1, u32s(&[u32::MAX, 0]))]),
            24,
            "component 0 (type 1) record count",
        ),
        (
            "6D with residuals at the plain stride",
            payload(1, 0, &[(11, six_d(&[body([1.0; 3], &q)]))]),
            24,
            "component 0 (type 11) body count",
        ),
        (
            "a 6D component of 3 bytes",
            payload(1, 0, &[(5, vec![1, 0, 0])]),
            24,
            "component 0 (type 5) body count",
        ),
    ];
    for (what, bytes, offset, field) in cases {
        let e = rejected(&bytes);
        assert_eq!((e.offset, e.field.as_str()), (offset, field), "{what}: {e}");
    }
}

#[test]
fn packet_framing_rejects_lying_packet_sizes() {
    let q = Quat::identity();
    let good = data_packet(1, 0, &[body([1.0; 3], &q)]);
    assert!(matches!(wire::parse_packet(&good), Ok(RtPacket::Data(_))));
    for (what, bytes) in [
        ("size under the header", {
            let mut p = good.clone();
            p[..4].copy_from_slice(&4u32.to_le_bytes());
            p
        }),
        ("size zero", {
            let mut p = good.clone();
            p[..4].copy_from_slice(&0u32.to_le_bytes());
            p
        }),
        ("size larger than the bytes", {
            let mut p = good.clone();
            p[..4].copy_from_slice(&(good.len() as u32 + 1).to_le_bytes());
            p
        }),
        ("size smaller than the bytes", {
            let mut p = good.clone();
            p[..4].copy_from_slice(&(good.len() as u32 - 1).to_le_bytes());
            p
        }),
        ("size u32::MAX", {
            let mut p = good.clone();
            p[..4].copy_from_slice(&u32::MAX.to_le_bytes());
            p
        }),
        ("header only, 5 bytes", good[..5].to_vec()),
    ] {
        match wire::parse_packet(&bytes) {
            Err(e) => assert!(e.field.starts_with("packet"), "{what}: {e}"),
            Ok(p) => panic!("{what}: accepted {p:?}"),
        }
        qualisys_packet(&bytes);
    }
    assert!(
        wire::parse_packet(&wire::encode_packet(6, &[])).is_err(),
        "event without payload"
    );
    // The stream framer refuses the same headers instead of waiting for 4 GiB.
    let mut stream = wire::PacketAssembler::new();
    stream.feed(&u32::MAX.to_le_bytes());
    stream.feed(&3u32.to_le_bytes());
    assert!(stream.next_packet().is_err());
}

#[test]
fn a_valid_6d_packet_decodes_to_the_same_poses_as_the_crate() {
    let yaw = Quat::from_euler_angles(0.0, 0.0, 0.8);
    let tilt = Quat::from_euler_angles(0.2, -0.1, 0.0);
    let bodies = [
        body([1000.0, -500.0, 1250.0], &yaw),
        body([0.0, 0.0, 300.0], &tilt),
        nan_body(),
    ];
    let bytes = data_packet(42, 2_000_000, &bodies);
    let Ok(RtPacket::Data(ours)) = wire::parse_packet(&bytes) else {
        panic!("valid packet rejected")
    };
    let theirs = qualisys::DataFrame::decode(&bytes[8..], qualisys::ByteOrder::Little).unwrap();
    assert_eq!((ours.timestamp_us, ours.frame_number), (2_000_000, 42));
    assert_eq!(ours.component_types, vec![5]);
    let ours6 = ours.bodies_6d.as_ref().unwrap();
    let theirs6 = theirs.bodies_6d().unwrap();
    assert_eq!(ours6.bodies.len(), 3);
    for (a, b) in ours6.bodies.iter().zip(&theirs6.bodies) {
        let p = [b.position.x, b.position.y, b.position.z];
        assert_eq!(a.position.map(f32::to_bits), p.map(f32::to_bits));
        assert_eq!(a.rotation.map(f32::to_bits), b.rotation.map(f32::to_bits));
    }
    // And through flockd's decoder: mm, the same rotation, NaN = not tracked.
    let names = vec!["cf1".to_string(), "cf2".to_string()];
    let raw = flockd::mocap::qualisys::decode(&ours, &names, Duration::ZERO).unwrap();
    let f = &raw.frame;
    assert_eq!(f.frame_number, 42);
    assert!((f.source_time_s.unwrap() - 2.0).abs() < 1e-12);
    assert_eq!(f.bodies[0].name, "cf1");
    assert_eq!(f.bodies[0].position, Vec3::new(1000.0, -500.0, 1250.0));
    assert!(f.bodies[0].orientation.unwrap().angle_to(&yaw) < 1e-5);
    assert!(f.bodies[1].orientation.unwrap().angle_to(&tilt) < 1e-5);
    assert_eq!(
        (f.bodies[2].name.as_str(), f.bodies[2].tracked),
        ("3", false)
    );
    // Other checked components before the 6D one do not hide it; 6D with residuals is the
    // fallback.
    let mixed = payload(
        3,
        0,
        &[
            (3, u32s(&[1, 7, 2, 1, 0, 0, 0])),
            (4, u32s(&[0])),
            (17, vec![0xAB; 5]),
            (5, six_d(&[body([1.0, 2.0, 3.0], &yaw)])),
        ],
    );
    let d = wire::parse_data(&mixed).unwrap();
    assert_eq!(d.component_types, vec![3, 4, 17, 5]);
    assert_eq!(d.bodies_6d.unwrap().bodies[0].position, [1.0, 2.0, 3.0]);
    let mut residual = body([4.0, 5.0, 6.0], &yaw);
    residual.extend_from_slice(&0.5f32.to_le_bytes());
    let d = wire::parse_data(&payload(3, 0, &[(11, six_d(&[residual]))])).unwrap();
    let b = d.bodies_6d.unwrap();
    assert_eq!((b.component_type, b.bodies[0].residual), (11, Some(0.5)));
}

#[test]
fn rejected_packets_are_counted_and_the_session_goes_on() {
    let server = QtmTestServer::start();
    let start = Instant::now();
    let mut source = open_source(&MocapConfig::Qualisys(config(server.base_port)), start).unwrap();
    assert!(wait(|| server.is_streaming()));
    let q = Quat::identity();
    let valid = |k: u32| {
        data_packet(
            k,
            1_000_000 + 10_000 * u64::from(k),
            &[body([0.0, 0.0, 500.0], &q), body([0.0, 0.0, 510.0], &q)],
        )
    };
    server.send(&valid(1));
    // The reproducer and the crate-aborting analog device, framed correctly: each is
    // counted and skipped, the stream stays in step.
    server.send(&wire::encode_packet(3, &hex(QUALISYS_REPRODUCER)));
    server.send(&wire::encode_packet(
        3,
        &payload(2, 0, &[(3, analog_abort()), (5, six_d(&[]))]),
    ));
    let mut lying = valid(3);
    // Packet header 8 + data header 16 + component header 8: the 6D body count.
    lying[32..36].copy_from_slice(&u32::MAX.to_le_bytes());
    server.send(&lying);
    server.send(&valid(4));
    let frames = collect(source.as_mut(), start, 2);
    assert_eq!(
        frames.iter().map(|f| f.frame_number).collect::<Vec<_>>(),
        vec![1, 4]
    );
    let stats = source.statistics().unwrap();
    assert_eq!(stats.malformed, 3, "{stats:?}");
    assert_eq!(
        stats.connects, 1,
        "no reconnect for a well-framed bad packet"
    );
    let last = stats.last_error.unwrap();
    assert!(
        last.contains("byte 32, component 0 (type 5) body count"),
        "{last}"
    );
    assert_eq!(server.connections.load(Ordering::SeqCst), 1);
}

#[test]
fn an_unframeable_header_ends_the_session_and_it_reconnects() {
    let server = QtmTestServer::start();
    let start = Instant::now();
    let mut source = open_source(&MocapConfig::Qualisys(config(server.base_port)), start).unwrap();
    assert!(wait(|| server.is_streaming()));
    // A size field of 4 GiB: nothing can be framed after it.
    let mut header = u32::MAX.to_le_bytes().to_vec();
    header.extend_from_slice(&3u32.to_le_bytes());
    server.send(&header);
    assert!(wait(|| server.connections.load(Ordering::SeqCst) >= 2));
    let q = Quat::identity();
    server.send(&data_packet(7, 1_000_000, &[body([0.0, 0.0, 500.0], &q)]));
    let frames = collect(source.as_mut(), start, 1);
    assert_eq!(frames.len(), 1, "frames after reconnecting");
    let stats = source.statistics().unwrap();
    assert!(stats.connects >= 2, "{stats:?}");
    // The reconnect cleared the link's current error; why it went down is kept.
    let last = stats.links[0].last_disconnect.clone().unwrap_or_default();
    assert!(last.contains("packet size"), "{last}");
}

#[test]
fn udp_datagrams_go_through_the_same_checks() {
    let server = QtmTestServer::start();
    let start = Instant::now();
    let mut cfg = config(server.base_port);
    cfg.udp_port = Some(0); // any free port; the client tells QTM which
    let mut source = open_source(&MocapConfig::Qualisys(cfg), start).unwrap();
    assert!(wait(|| server.is_streaming()));
    let q = Quat::identity();
    server.send_udp(&data_packet(1, 1_000_000, &[body([0.0, 0.0, 500.0], &q)]));
    server.send_udp(&wire::encode_packet(3, &hex(QUALISYS_REPRODUCER)));
    let mut short = data_packet(2, 1_010_000, &[body([0.0, 0.0, 500.0], &q)]);
    short.truncate(short.len() - 1); // the size field now lies about the datagram
    server.send_udp(&short);
    server.send_udp(&data_packet(3, 1_020_000, &[body([0.0, 0.0, 510.0], &q)]));
    let frames = collect(source.as_mut(), start, 2);
    assert_eq!(
        frames.iter().map(|f| f.frame_number).collect::<Vec<_>>(),
        vec![1, 3]
    );
    let stats = source.statistics().unwrap();
    assert_eq!((stats.malformed, stats.connects), (2, 1), "{stats:?}");
    let last = stats.last_error.unwrap();
    assert!(last.contains("byte 0, packet size"), "{last}");
}

/// Found by the fuzz target: nalgebra's `Rotation3::from_matrix` never returned for this
/// matrix (an infinity in the first column), so a single hostile 6D body froze the mocap
/// thread. Every one of these must come back, quickly, as "not a rotation" or a rotation.
#[test]
fn rotation_conversion_always_returns() {
    let mut cases: Vec<[f32; 9]> = vec![
        [
            f32::INFINITY,
            1.776_356_8e-15,
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            1.0,
        ],
        [0.98, 1.776_356_8e-15, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0], // 180° about x
        [-1.0, 0.0, 0.0, 0.0, -1.0, 1e-7, 0.0, -1e-7, 1.0], // ~180° about z
        [f32::MAX, 0.0, 0.0, 0.0, f32::MAX, 0.0, 0.0, 0.0, f32::MAX],
        [f32::MIN_POSITIVE; 9],
        [0.0; 9],
    ];
    for slot in 0..9 {
        for v in [f32::INFINITY, f32::NEG_INFINITY, f32::NAN] {
            let mut m = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
            m[slot] = v;
            cases.push(m);
        }
    }
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for m in cases {
            let q = flockd::mocap::qualisys::rotation_to_quat(&m);
            let norm = q.as_ref().norm();
            // A rotation (unit), "not a rotation" (0) or "not finite" (NaN).
            assert!(
                (norm - 1.0).abs() < 1e-9 || norm == 0.0 || norm.is_nan(),
                "{m:?} → {q:?}"
            );
            tx.send(()).unwrap();
        }
    });
    for i in 0..34 {
        rx.recv_timeout(Duration::from_secs(5))
            .unwrap_or_else(|e| panic!("rotation case {i} did not return: {e}"));
    }
    // 180° about x comes out as that rotation.
    let q =
        flockd::mocap::qualisys::rotation_to_quat(&[1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0]);
    let want = Quat::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
    assert!(q.angle_to(&want) < 1e-6, "{q:?}");
}
