//! CRTP over UART through a real pseudo-terminal pair: the transport opens the pty's
//! slave by path with `serialport` (the production code path); a peer thread on the
//! master speaks syslink — an echo peer, and the simulated Crazyflie firmware.

use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use firmware_protocol::link::syslink::{encode, encode_crtp, SyslinkDecoder, SyslinkType};
use firmware_protocol::link::SerialUri;
use flockd::model::Vec3;
use flockd::sim::firmware::{SimCrazyflie, SimFirmwareParams};
use flockd::transport::serial::{open_serial, SerialConfig, SERIAL_ADDRESS};
use flockd::transport::{Destination, SendOutcome, Transport, TransportError};
use rand::SeedableRng;
use serialport::{SerialPort, TTYPort};

const MS: Duration = Duration::from_millis(1);

/// What the peer does with each CRTP packet it receives: `Some(reply)` to answer.
type Behaviour = Box<dyn FnMut(&[u8]) -> Option<Vec<u8>> + Send>;

struct Peer {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    received: Arc<Mutex<Vec<Vec<u8>>>>,
}

impl Drop for Peer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Open a pty pair, start `behaviour` on the master, return the slave's path.
fn spawn_peer(mut behaviour: Behaviour, garbage_before_reply: Vec<u8>) -> (String, Peer) {
    let (mut master, slave) = TTYPort::pair().expect("pty pair");
    let path = slave.name().expect("slave name");
    drop(slave);
    master.set_timeout(5 * MS).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let received = Arc::new(Mutex::new(Vec::new()));
    let (s, r) = (stop.clone(), received.clone());
    let thread = std::thread::spawn(move || {
        let mut decoder = SyslinkDecoder::new();
        let mut buf = [0u8; 256];
        while !s.load(Ordering::SeqCst) {
            let n = match master.read(&mut buf) {
                Ok(n) => n,
                Err(_) => continue, // timeout, or EIO while no slave is open
            };
            let mut packets = Vec::new();
            decoder.feed(&buf[..n], |f| {
                if let Ok(f) = f {
                    if f.kind == SyslinkType::RadioRaw {
                        packets.push(f.data().to_vec());
                    }
                }
            });
            for p in packets {
                r.lock().unwrap().push(p.clone());
                if let Some(reply) = behaviour(&p) {
                    let mut frame = [0u8; 80];
                    let len = encode_crtp(&reply, &mut frame).unwrap();
                    let mut out = garbage_before_reply.clone();
                    out.extend_from_slice(&frame[..len]);
                    let _ = master.write_all(&out);
                }
            }
        }
    });
    (
        path,
        Peer {
            stop,
            thread: Some(thread),
            received,
        },
    )
}

fn uri(path: &str) -> SerialUri {
    SerialUri {
        port: path.to_string(),
        baud: 1_000_000,
    }
}

fn config() -> SerialConfig {
    SerialConfig {
        // Generous: the peer thread may be descheduled on a busy CI machine. No test
        // asserts on how long anything took.
        reply_timeout: Duration::from_millis(500),
        link_timeout: Duration::from_millis(1000),
    }
}

#[test]
fn echo_peer_round_trip_through_a_real_pty() {
    let (path, peer) = spawn_peer(Box::new(|p| Some(p.to_vec())), vec![]);
    let mut t = open_serial(&uri(&path), config()).unwrap();
    assert_eq!(t.baud(), 1_000_000);
    assert!(
        t.connect(Duration::ZERO, SERIAL_ADDRESS).unwrap(),
        "null ping answered"
    );
    for i in 0..20u8 {
        let packet = [0xF0, i, 0xBC, 0xCF, i];
        match t
            .send(i as u32 * MS, Destination::Unicast(SERIAL_ADDRESS), &packet)
            .unwrap()
        {
            SendOutcome::Acked(ack) => assert_eq!(ack.downlink.as_deref(), Some(&packet[..])),
            other => panic!("{other:?}"),
        }
    }
    let out = t
        .send(25 * MS, Destination::Broadcast, &[0x6E, 1, 2, 3])
        .unwrap();
    assert_eq!(out, SendOutcome::Broadcast);
    let stats = t.stats();
    assert_eq!(
        (
            stats.unicast_sent,
            stats.unicast_acked,
            stats.broadcast_sent
        ),
        (21, 21, 1)
    );
    assert_eq!(stats.downlink_received, 20);
    // The broadcast gets no reply: wait (bounded) until the peer has read it.
    for _ in 0..200 {
        if peer.received.lock().unwrap().len() >= 22 {
            break;
        }
        std::thread::sleep(5 * MS);
    }
    drop(t);
    let got = peer.received.lock().unwrap().clone();
    assert_eq!(got.len(), 22, "every frame reached the peer");
    assert_eq!(got[21], vec![0x6E, 1, 2, 3]);
}

#[test]
fn corrupted_bytes_on_the_line_are_skipped() {
    // A corrupt frame (bad checksum) and loose bytes before every reply.
    let mut garbage = vec![0x00, 0xBC, 0x55];
    let mut bad = [0u8; 16];
    let n = encode(SyslinkType::RadioRaw, &[1, 2, 3], &mut bad).unwrap();
    bad[n - 1] ^= 0xFF;
    garbage.extend_from_slice(&bad[..n]);
    let (path, _peer) = spawn_peer(Box::new(|p| Some(p.to_vec())), garbage);
    let mut t = open_serial(&uri(&path), config()).unwrap();
    for i in 0..5u8 {
        let out = t
            .send(
                Duration::ZERO,
                Destination::Unicast(SERIAL_ADDRESS),
                &[0xF0, i],
            )
            .unwrap();
        assert!(
            matches!(out, SendOutcome::Acked(ref a) if a.downlink == Some(vec![0xF0, i])),
            "{out:?}"
        );
    }
    let c = t.counters();
    assert_eq!(c.checksum_errors, 5);
    assert_eq!(c.frames_in, 5);
}

#[test]
fn silent_peer_gives_no_ack_then_link_loss_in_virtual_time() {
    let (path, _peer) = spawn_peer(Box::new(|_| None), vec![]);
    let cfg = SerialConfig {
        reply_timeout: 10 * MS,
        link_timeout: 200 * MS,
    };
    let mut t = open_serial(&uri(&path), cfg).unwrap();
    let out = t
        .send(
            Duration::ZERO,
            Destination::Unicast(SERIAL_ADDRESS),
            &[0xFF],
        )
        .unwrap();
    assert_eq!(out, SendOutcome::NoAck);
    assert!(t.lost_links(200 * MS).is_empty());
    assert_eq!(t.lost_links(201 * MS), vec![SERIAL_ADDRESS]);
}

#[test]
fn simulated_crazyflie_behind_the_pty_answers_protocol_version_and_takes_setpoints() {
    let drone = Arc::new(Mutex::new(SimCrazyflie::new(
        SERIAL_ADDRESS,
        Vec3::new(0.0, 0.0, 0.0),
        SimFirmwareParams::default(),
        rand_chacha::ChaCha8Rng::seed_from_u64(7),
    )));
    let d = drone.clone();
    let (path, _peer) = spawn_peer(
        Box::new(move |p| {
            let mut drone = d.lock().unwrap();
            let ack = drone.handle_uplink(p);
            drone.run_ms(1);
            Some(ack)
        }),
        vec![],
    );
    let mut t = open_serial(&uri(&path), config()).unwrap();
    // Platform 13:1 [0x00] = protocol version query; the answer comes in a later ack.
    let mut version = None;
    let mut now = Duration::ZERO;
    let first = t
        .send(now, Destination::Unicast(SERIAL_ADDRESS), &[0xDD, 0x00])
        .unwrap();
    assert!(matches!(first, SendOutcome::Acked(_)));
    for _ in 0..10 {
        now += MS;
        if let SendOutcome::Acked(ack) = t
            .send(now, Destination::Unicast(SERIAL_ADDRESS), &[0xFF])
            .unwrap()
        {
            if let Some(d) = ack.downlink {
                if d[0] & 0xF3 == 0xD1 && d.get(1) == Some(&0x00) {
                    version = d.get(2).copied();
                    break;
                }
            }
        }
    }
    assert_eq!(version, Some(12));
    // A stop setpoint (port 7 type 0) reaches the commander.
    let before = drone.lock().unwrap().setpoints_accepted();
    t.send(now, Destination::Unicast(SERIAL_ADDRESS), &[0x7C, 0x00])
        .unwrap();
    assert_eq!(drone.lock().unwrap().setpoints_accepted(), before + 1);
}

#[test]
fn open_errors_are_one_line() {
    let err = open_serial(&uri("/dev/does-not-exist-flockd"), config()).unwrap_err();
    assert!(matches!(err, TransportError::NotFound { .. }));
    let line = err.to_string();
    assert!(
        line.contains("/dev/does-not-exist-flockd") && !line.contains('\n'),
        "{line}"
    );
    // A path that exists but is not a tty.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("plain");
    std::fs::write(&file, b"").unwrap();
    let err = open_serial(&uri(file.to_str().unwrap()), config()).unwrap_err();
    assert!(!err.to_string().contains('\n'), "{err}");
}

#[test]
fn peer_going_away_is_an_error_not_a_hang() {
    let (path, peer) = spawn_peer(Box::new(|p| Some(p.to_vec())), vec![]);
    let mut t = open_serial(&uri(&path), config()).unwrap();
    assert!(matches!(
        t.send(
            Duration::ZERO,
            Destination::Unicast(SERIAL_ADDRESS),
            &[0xFF]
        )
        .unwrap(),
        SendOutcome::Acked(_)
    ));
    drop(peer); // master closed: the slave sees a hang-up
    let mut saw_error = false;
    for _ in 0..5 {
        match t.send(
            Duration::ZERO,
            Destination::Unicast(SERIAL_ADDRESS),
            &[0xFF],
        ) {
            Err(e) => {
                assert!(!e.to_string().contains('\n'));
                saw_error = true;
                break;
            }
            Ok(SendOutcome::NoAck) => continue,
            Ok(other) => panic!("{other:?}"),
        }
    }
    assert!(saw_error, "a closed line is reported as an error");
}
