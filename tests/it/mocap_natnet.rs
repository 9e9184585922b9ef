//! The NatNet client against a NatNet test server on loopback.
//!
//! The server answers the real command exchange (NAT_CONNECT → SERVERINFO,
//! NAT_REQUEST_MODELDEF → MODELDEF) and streams FrameOfData datagrams, all encoded by the
//! `natnet` crate's encoders and its `SyntheticServer` (built from the NatNet SDK layouts,
//! not captured from Motive). Unicast frames go to the client's command socket, as Motive
//! sends them; the multicast test runs only where loopback multicast works (it probes first
//! and says so when it skips).

use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use flockd::mocap::config::{
    BodyMapping, FrameConfig, MocapConfig, NatnetConfig, NatnetTransport, ValidationConfig,
};
use flockd::mocap::{open_source, MocapFrame, MocapSource};
use flockd::model::Vec3;
use natnet::{
    ConnectionInfo, DataSet, ModelDef, PlannedBody, RigidBodyDef, ServerInfo, SyntheticServer,
    Version, NAT_CONNECT, NAT_KEEPALIVE, NAT_REQUEST_MODELDEF,
};

struct NatnetTestServer {
    command: UdpSocket,
    client: Arc<Mutex<Option<SocketAddr>>>,
    connects: Arc<AtomicUsize>,
    keepalives: Arc<AtomicUsize>,
    synth: SyntheticServer,
    multicast: Option<(Ipv4Addr, u16)>,
}

impl NatnetTestServer {
    fn start(version: Version, multicast: Option<(Ipv4Addr, u16)>) -> Self {
        let command = UdpSocket::bind("127.0.0.1:0").unwrap();
        command
            .set_read_timeout(Some(Duration::from_millis(50)))
            .unwrap();
        // Multicast frames stay on this host (TTL 0, delivered by multicast loopback).
        command.set_multicast_ttl_v4(0).unwrap();
        command.set_multicast_loop_v4(true).unwrap();
        let info = ServerInfo {
            application_name: "Motive".into(),
            server_version: Version::new(3, 1, 0, 0),
            protocol_version: version,
            high_res_clock_frequency: 1_000_000,
            connection: ConnectionInfo {
                data_port: multicast.map_or(1511, |m| m.1),
                multicast: multicast.is_some(),
                multicast_group: multicast.map_or([239, 255, 42, 99], |m| m.0.octets()),
            },
        };
        let model = ModelDef {
            datasets: [(1, "Crazyflie 1"), (2, "Crazyflie 2")]
                .into_iter()
                .map(|(id, name)| {
                    DataSet::RigidBody(RigidBodyDef {
                        name: name.into(),
                        id,
                        parent_id: -1,
                        offset: [0.0; 3],
                        tail: vec![0, 0, 0, 0], // no markers
                    })
                })
                .collect(),
        };
        let server_info = info.to_datagram().unwrap();
        let model_def = model.to_datagram(version).unwrap();
        let client = Arc::new(Mutex::new(None));
        let connects = Arc::new(AtomicUsize::new(0));
        let keepalives = Arc::new(AtomicUsize::new(0));
        let sock = command.try_clone().unwrap();
        let (c, n, k) = (client.clone(), connects.clone(), keepalives.clone());
        std::thread::spawn(move || {
            let mut buf = [0u8; 2048];
            loop {
                let Ok((len, from)) = sock.recv_from(&mut buf) else {
                    continue;
                };
                if len < 4 {
                    continue;
                }
                match u16::from_le_bytes([buf[0], buf[1]]) {
                    NAT_CONNECT => {
                        *c.lock().unwrap() = Some(from);
                        n.fetch_add(1, Ordering::SeqCst);
                        let _ = sock.send_to(&server_info, from);
                    }
                    NAT_REQUEST_MODELDEF => {
                        let _ = sock.send_to(&model_def, from);
                    }
                    NAT_KEEPALIVE => {
                        k.fetch_add(1, Ordering::SeqCst);
                    }
                    _ => {}
                }
            }
        });
        Self {
            command,
            client,
            connects,
            keepalives,
            synth: SyntheticServer::new(version, 1_000_000),
            multicast,
        }
    }

    fn port(&self) -> u16 {
        self.command.local_addr().unwrap().port()
    }

    fn send_frame(&self, number: i32, t: f64, bodies: &[PlannedBody]) {
        let d = self.synth.datagram(number, t, bodies).unwrap();
        match self.multicast {
            Some((group, port)) => {
                let _ = self.command.send_to(&d, (group, port));
            }
            None => {
                if let Some(to) = *self.client.lock().unwrap() {
                    let _ = self.command.send_to(&d, to);
                }
            }
        }
    }
}

fn config(port: u16) -> NatnetConfig {
    NatnetConfig {
        server: Ipv4Addr::LOCALHOST,
        command_port: port,
        local_address: Ipv4Addr::LOCALHOST,
        transport: NatnetTransport::Auto,
        multicast_group: None,
        data_port: None,
        bodies: vec![
            BodyMapping {
                name: "cf1".into(),
                id: Some(1),
                rigid_body: None,
            },
            BodyMapping {
                name: "cf2".into(),
                id: None,
                rigid_body: Some("Crazyflie 2".into()),
            },
        ],
        frame: FrameConfig::default(), // Motive: y-up metres
        validation: ValidationConfig {
            max_age_ms: 60_000.0,
            ..ValidationConfig::default()
        },
    }
}

/// Motive-frame (y-up) pose of body `id` in frame `k`.
fn motive_position(id: i32, k: i32) -> [f32; 3] {
    let t = k as f32 * 0.01;
    [0.5 * id as f32 + t, 1.0 + 0.25 * id as f32, -t]
}

/// Stream frames until `want` frames came out of `source` (or 10 s).
fn stream(
    server: &NatnetTestServer,
    source: &mut dyn MocapSource,
    start: Instant,
    want: usize,
    bodies_for: impl Fn(i32) -> Vec<PlannedBody>,
) -> Vec<MocapFrame> {
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut out = Vec::new();
    let mut k = 0;
    while out.len() < want && Instant::now() < deadline {
        k += 1;
        server.send_frame(k, k as f64 * 0.01, &bodies_for(k));
        std::thread::sleep(Duration::from_millis(3));
        out.extend(source.poll(start.elapsed()).unwrap());
    }
    out
}

fn tracked(k: i32) -> Vec<PlannedBody> {
    vec![
        PlannedBody::tracked(1, motive_position(1, k), [0.0, 0.0, 0.0, 1.0]),
        PlannedBody::tracked(2, motive_position(2, k), [0.0, 0.0, 0.0, 1.0]),
    ]
}

#[test]
fn unicast_frames_from_motive_2_and_3_layouts_are_mapped_and_converted() {
    // NatNet 3.0 is what Motive 2.x streams, 4.1 what Motive 3.1 streams.
    for version in [Version::new(3, 0, 0, 0), Version::V4_1] {
        let server = NatnetTestServer::start(version, None);
        let start = Instant::now();
        let mut source = open_source(&MocapConfig::Natnet(config(server.port())), start).unwrap();
        let frames = stream(&server, source.as_mut(), start, 20, tracked);
        assert!(
            frames.len() >= 20,
            "NatNet {version}: {} frames",
            frames.len()
        );
        for f in &frames {
            let k = f.frame_number as i32;
            assert_eq!(f.bodies.len(), 2);
            for (b, id) in f.bodies.iter().zip([1, 2]) {
                assert_eq!(b.name, ["cf1", "cf2"][id as usize - 1]);
                let [x, y, z] = motive_position(id, k).map(f64::from);
                // Y-up → Z-up: world = (x, −z, y).
                assert!((b.position - Vec3::new(x, -z, y)).norm() < 1e-12);
            }
            assert!((f.source_time_s.unwrap() - k as f64 * 0.01).abs() < 1e-9);
        }
        // Unicast clients keep the stream alive.
        let deadline = Instant::now() + Duration::from_secs(5);
        while server.keepalives.load(Ordering::SeqCst) == 0 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(
            server.keepalives.load(Ordering::SeqCst) > 0,
            "no NAT_KEEPALIVE"
        );
        let stats = source.statistics().unwrap();
        assert!(stats.connected);
        assert_eq!(stats.malformed, 0);
        assert_eq!(server.connects.load(Ordering::SeqCst), 1);
        // Motive's own latency (0 from the synthetic server) plus the loopback delay above
        // the fastest frame seen.
        let latency = stats.bodies["cf1"].latency_s.unwrap();
        assert!((0.0..1.0).contains(&latency), "{latency}");
    }
}

#[test]
fn dropouts_nan_and_garbage_are_counted_not_passed_on() {
    let server = NatnetTestServer::start(Version::V4_1, None);
    let start = Instant::now();
    let mut source = open_source(&MocapConfig::Natnet(config(server.port())), start).unwrap();
    // Warm up until the client streams, then a scripted sequence.
    assert!(!stream(&server, source.as_mut(), start, 1, tracked).is_empty());
    let base = 1000;
    let q = [0.0, 0.0, 0.0, 1.0];
    let script: Vec<Vec<PlannedBody>> = vec![
        vec![
            PlannedBody::tracked(1, motive_position(1, 0), q),
            PlannedBody::dropout(2),
        ],
        vec![
            PlannedBody::tracked(1, [f32::NAN, 0.0, 0.0], q),
            PlannedBody::tracked(2, motive_position(2, 0), q),
        ],
        vec![PlannedBody::dropout(1), PlannedBody::dropout(2)],
    ];
    for (i, bodies) in script.iter().enumerate() {
        server.send_frame(base + i as i32, 10.0 + i as f64 * 0.01, bodies);
    }
    // A datagram that is not NatNet at all, then a truncated frame.
    let to = server.client.lock().unwrap().unwrap();
    server
        .command
        .send_to(b"\x07\x00\xff\x00garbage", to)
        .unwrap();
    let good = server.synth.datagram(7, 1.0, &tracked(7)).unwrap();
    server.command.send_to(&good[..good.len() / 2], to).unwrap();

    let deadline = Instant::now() + Duration::from_secs(10);
    let mut frames = Vec::new();
    loop {
        frames.extend(source.poll(start.elapsed()).unwrap());
        let s = source.statistics().unwrap();
        if s.malformed >= 2 && s.bodies["cf2"].dropped.untracked >= 2 {
            break;
        }
        assert!(Instant::now() < deadline, "{s:?}");
        std::thread::sleep(Duration::from_millis(5));
    }
    let scripted: Vec<&MocapFrame> = frames
        .iter()
        .filter(|f| f.frame_number >= base as u64)
        .collect();
    // Frame base: only cf1; base+1: only cf2; base+2: nothing (not passed on at all).
    assert_eq!(scripted.len(), 2, "{scripted:?}");
    assert_eq!(scripted[0].bodies.len(), 1);
    assert_eq!(scripted[0].bodies[0].name, "cf1");
    assert_eq!(scripted[1].bodies[0].name, "cf2");
    let s = source.statistics().unwrap();
    assert_eq!(s.bodies["cf1"].dropped.non_finite, 1);
    assert_eq!(s.bodies["cf1"].dropped.untracked, 1);
    assert_eq!(s.bodies["cf2"].dropped.untracked, 2);
    assert!(s.last_error.unwrap().contains("NatNet 4.1.0.0 datagram"));
}

fn loopback_multicast_works(group: Ipv4Addr) -> bool {
    let Ok(rx) = UdpSocket::bind((Ipv4Addr::UNSPECIFIED, 0)) else {
        return false;
    };
    let port = rx.local_addr().unwrap().port();
    if rx.join_multicast_v4(&group, &Ipv4Addr::LOCALHOST).is_err() {
        return false;
    }
    rx.set_read_timeout(Some(Duration::from_millis(300)))
        .unwrap();
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let _ = tx.set_multicast_loop_v4(true);
    // TTL 0: the datagram never leaves this host.
    tx.set_multicast_ttl_v4(0).unwrap();
    let _ = tx.send_to(b"probe", (group, port));
    let mut b = [0u8; 8];
    rx.recv_from(&mut b).is_ok()
}

#[test]
fn multicast_frames_arrive_on_the_announced_group() {
    let group = Ipv4Addr::new(239, 255, 42, 99);
    if !loopback_multicast_works(group) {
        eprintln!("SKIPPED: this host does not deliver loopback multicast (no route for {group})");
        return;
    }
    let port = {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        s.local_addr().unwrap().port()
    };
    let server = NatnetTestServer::start(Version::new(4, 0, 0, 0), Some((group, port)));
    let start = Instant::now();
    let mut source = open_source(&MocapConfig::Natnet(config(server.port())), start).unwrap();
    let frames = stream(&server, source.as_mut(), start, 10, tracked);
    assert!(frames.len() >= 10, "{} multicast frames", frames.len());
    assert_eq!(frames[0].bodies[0].name, "cf1");
    assert_eq!(
        server.keepalives.load(Ordering::SeqCst),
        0,
        "multicast needs no keep-alive"
    );
}

#[test]
fn a_silent_server_is_handshaken_again() {
    let server = NatnetTestServer::start(Version::V4_1, None);
    let start = Instant::now();
    let mut source = open_source(&MocapConfig::Natnet(config(server.port())), start).unwrap();
    assert!(!stream(&server, source.as_mut(), start, 1, tracked).is_empty());
    // Motive restarted or stopped streaming: no frames. The client must say NAT_CONNECT
    // again (after 3 s of silence) and stream on.
    let deadline = Instant::now() + Duration::from_secs(15);
    while server.connects.load(Ordering::SeqCst) < 2 && Instant::now() < deadline {
        let _ = source.poll(start.elapsed()).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        server.connects.load(Ordering::SeqCst) >= 2,
        "no second NAT_CONNECT"
    );
    let frames = stream(&server, source.as_mut(), start, 1, tracked);
    assert!(!frames.is_empty(), "no frames after the second handshake");
    let stats = source.statistics().unwrap();
    assert!(stats.connects >= 2, "{stats:?}");
    // The new handshake cleared the link's current error; why it went down is kept.
    assert!(stats.links[0]
        .last_disconnect
        .as_deref()
        .is_some_and(|e| e.contains("no frame for 3 s")));
}
