//! The Crazyradio transport against the scripted fake dongle: open sequence, inline vs
//! legacy framing, safelink, ack decoding, broadcast, link loss, USB errors.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use firmware_protocol::link::crazyradio::{parse_inline_out, InlineMode};
use firmware_protocol::link::Datarate;
use flockd::transport::crazyradio::fake::{AirReply, FakeDongle, FakeKind, UsbOp};
use flockd::transport::crazyradio::usb::{request, UsbError};
use flockd::transport::crazyradio::{CrazyradioConfig, CrazyradioTransport, UsbProtocol};
use flockd::transport::{Destination, RadioAddress, SendOutcome, Transport, TransportError};
use serde_json::Value;

use crate::common::hex::hex;

const MS: Duration = Duration::from_millis(1);
const DRONE: RadioAddress = RadioAddress([0xE7, 0xE7, 0xE7, 0xE7, 0x01]);
const CR2: FakeKind = FakeKind::Crazyradio2 { bcd: 0x0504 };

fn vector(name: &str) -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/firmware_protocol/tests/data/crtp_vectors.json"
    );
    let all: Vec<Value> = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    all.into_iter().find(|v| v["name"] == name).unwrap()
}

fn vector_transfers(name: &str) -> Vec<(u8, u16, Vec<u8>)> {
    vector(name)["usb_control_transfers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            assert_eq!(t["bmRequestType"], "0x40");
            (
                u8::from_str_radix(&t["bRequest"].as_str().unwrap()[2..], 16).unwrap(),
                t["wValue"].as_u64().unwrap() as u16,
                hex(t["data"].as_str().unwrap()),
            )
        })
        .collect()
}

fn config(channel: u8, try_inline: bool) -> CrazyradioConfig {
    CrazyradioConfig {
        channel,
        try_inline,
        ..CrazyradioConfig::default()
    }
}

#[test]
fn open_sequence_matches_cflib_then_configures_and_probes_inline() {
    let fake = FakeDongle::new(CR2);
    fake.queue_stale_in(&[0x01, 0xF3]);
    let t = CrazyradioTransport::open(fake.clone(), "radio://0/80/2M", config(80, true)).unwrap();
    let mut expected = vector_transfers("crazyradio_open_sequence");
    expected.push((request::SET_RADIO_CHANNEL, 80, vec![]));
    expected.push((request::SET_INLINE_MODE, 1, vec![]));
    expected.push((request::SET_INLINE_MODE, 2, vec![]));
    assert_eq!(fake.control_requests(), expected);
    // The stale answer was drained before anything else.
    assert_eq!(fake.log()[0], UsbOp::BulkIn(vec![0x01, 0xF3]));
    assert_eq!(t.protocol(), UsbProtocol::Inline(InlineMode::WithRssi));
    assert_eq!(t.budget_packets_per_s(), 1300.0);
}

#[test]
fn crazyradio_pa_falls_back_to_legacy() {
    let fake = FakeDongle::new(FakeKind::CrazyradioPa);
    let t = CrazyradioTransport::open(fake.clone(), "r", config(80, true)).unwrap();
    assert_eq!(t.protocol(), UsbProtocol::Legacy);
    assert_eq!(t.budget_packets_per_s(), 300.0);
    // CR 2.0 5.1/5.2: mode 1 only.
    let fake = FakeDongle::new(FakeKind::Crazyradio2 { bcd: 0x0502 });
    let t = CrazyradioTransport::open(fake, "r", config(80, true)).unwrap();
    assert_eq!(t.protocol(), UsbProtocol::Inline(InlineMode::Plain));
}

#[test]
fn config_requests_follow_the_vector_shapes() {
    // Vector `crazyradio_config_requests`: channel 80, address, 250K, ARC 10, ARD 1000 µs
    // (wValue 3), ack off, ack on. Our open sends the same request numbers and values for
    // the settings it owns.
    let fake = FakeDongle::new(FakeKind::CrazyradioPa);
    let cfg = CrazyradioConfig {
        channel: 80,
        datarate: Datarate::Dr250K,
        arc: 10,
        try_inline: false,
        ..CrazyradioConfig::default()
    };
    let mut t = CrazyradioTransport::open(fake.clone(), "r", cfg).unwrap();
    fake.clear_log();
    t.send(Duration::ZERO, Destination::Broadcast, &[0xFF])
        .unwrap();
    t.send(Duration::ZERO, Destination::Unicast(DRONE), &[0xFF])
        .unwrap();
    let vec = vector_transfers("crazyradio_config_requests");
    let got = fake.control_requests();
    // Broadcast: address FF E7.., ack off; unicast: address, ack on.
    assert_eq!(
        got[0],
        (
            request::SET_RADIO_ADDRESS,
            0,
            vec![0xFF, 0xE7, 0xE7, 0xE7, 0xE7]
        )
    );
    assert_eq!(got[1], vec[5]); // ACK_ENABLE 0
    assert_eq!(got[2], vec[1]); // SET_RADIO_ADDRESS e7e7e7e701
    assert_eq!(got[3], vec[6]); // ACK_ENABLE 1
    assert_eq!(got.len(), 4);
}

#[test]
fn legacy_unicast_decodes_acks_like_the_vectors() {
    // Replay the four `crazyradio_send_packet*` vectors through the fake's air side.
    for name in [
        "crazyradio_send_packet_null_ping",
        "crazyradio_send_packet_setpoint",
        "crazyradio_send_packet_ack_with_retries_and_payload",
        "crazyradio_send_packet_no_ack_status_zero",
    ] {
        let v = vector(name);
        let d = v["decoded"].clone();
        let acked = d["ack"].as_bool().unwrap();
        let retry = d["retry"].as_u64().unwrap() as u8;
        let payload = hex(d["data_hex"].as_str().unwrap());
        let power = d["powerDet"].as_bool().unwrap();
        let reply = if acked {
            AirReply::Ack {
                retries: retry,
                rssi_dbm: if power { -40 } else { -80 },
                payload: payload.clone(),
            }
        } else {
            AirReply::NoAck
        };
        let fake = FakeDongle::with_air(FakeKind::CrazyradioPa, move |_| reply.clone());
        let cfg = CrazyradioConfig {
            arc: retry.max(3),
            try_inline: false,
            safelink: false,
            ..CrazyradioConfig::default()
        };
        let mut t = CrazyradioTransport::open(fake.clone(), "r", cfg).unwrap();
        fake.clear_log();
        let out = hex(v["usb_bulk_out"]["data"].as_str().unwrap());
        let outcome = t
            .send(
                Duration::ZERO,
                Destination::Unicast(RadioAddress([0xE7; 5])),
                &out,
            )
            .unwrap();
        assert_eq!(fake.log()[0], UsbOp::BulkOut(out.clone()), "{name}");
        match outcome {
            SendOutcome::Acked(ack) => {
                assert!(acked, "{name}");
                assert_eq!(ack.retries, retry, "{name}");
                assert_eq!(ack.power_detector, power, "{name}");
                assert_eq!(ack.rssi_dbm, None, "{name}: legacy has no RSSI");
                let is_null = payload.first().is_some_and(|h| h & 0xF3 == 0xF3);
                let expected = if payload.is_empty() || is_null {
                    None
                } else {
                    Some(payload)
                };
                assert_eq!(ack.downlink, expected, "{name}");
            }
            SendOutcome::NoAck => {
                assert!(!acked, "{name}");
                assert_eq!(
                    t.stats().retries,
                    retry as u64,
                    "{name}: failure counts ARC"
                );
            }
            other => panic!("{name}: {other:?}"),
        }
    }
}

/// A minimal simulated nRF: answers the safelink handshake and keeps its own counters,
/// dropping uplink repeats and re-offering a downlink packet until the host's down bit
/// shows it arrived. `loss(n)` decides the fate of exchange n: delivered, lost before the
/// drone got it, or processed by the drone with the ack lost on the way back.
#[derive(Clone, Copy, PartialEq)]
enum Fate {
    Ok,
    PacketLost,
    AckLost,
}

struct NrfModel {
    last_up: Option<u8>,
    tx_bit: u8,
    delivered: Vec<Vec<u8>>,
    outbox: Vec<Vec<u8>>,
    current: Option<Vec<u8>>,
    exchanges: u32,
    loss: fn(u32) -> Fate,
}

impl NrfModel {
    fn on_packet(&mut self, p: &[u8]) -> AirReply {
        self.exchanges += 1;
        let fate = (self.loss)(self.exchanges);
        if fate == Fate::PacketLost {
            return AirReply::NoAck;
        }
        let reply = if p == [0xFF, 0x05, 0x01] {
            self.last_up = None;
            self.tx_bit = 0;
            self.current = None;
            AirReply::ack(&[0xFF, 0x05, 0x01])
        } else {
            let up = (p[0] >> 3) & 1;
            let down = (p[0] >> 2) & 1;
            // The host's down bit moved past our tx bit: it has our last packet.
            if down != self.tx_bit {
                self.current = None;
                self.tx_bit = down;
            }
            if self.last_up != Some(up) {
                self.last_up = Some(up);
                if p[0] & 0xF3 != 0xF3 {
                    self.delivered.push(p.to_vec());
                }
            }
            if self.current.is_none() && !self.outbox.is_empty() {
                self.current = Some(self.outbox.remove(0));
            }
            let mut ack = self.current.clone().unwrap_or_else(|| vec![0xF3]);
            ack[0] = (ack[0] & 0xF3) | (self.tx_bit << 2);
            AirReply::ack(&ack)
        };
        if fate == Fate::AckLost {
            AirReply::NoAck
        } else {
            reply
        }
    }
}

#[test]
fn safelink_gives_exactly_once_delivery_both_ways_under_loss() {
    // Every third packet is lost on the way up, every fifth ack on the way back.
    let model = Arc::new(Mutex::new(NrfModel {
        last_up: None,
        tx_bit: 0,
        delivered: vec![],
        outbox: (0..5u8).map(|i| vec![0x52, i]).collect(),
        current: None,
        exchanges: 0,
        loss: |n| match (n % 3, n % 5) {
            (0, _) => Fate::PacketLost,
            (_, 0) => Fate::AckLost,
            _ => Fate::Ok,
        },
    }));
    let m = model.clone();
    let fake = FakeDongle::with_air(CR2, move |p| m.lock().unwrap().on_packet(&p.payload));
    let mut t = CrazyradioTransport::open(fake, "r", config(80, true)).unwrap();
    let setup = t.connect(Duration::ZERO, DRONE).unwrap();
    assert!(setup.safelink && setup.answered);
    let mut downlink = Vec::new();
    let mut now = Duration::ZERO;
    for i in 0..10u8 {
        // Resend until acked, as the station does for commands.
        loop {
            now += MS;
            match t
                .send(now, Destination::Unicast(DRONE), &[0x7C, i])
                .unwrap()
            {
                SendOutcome::Acked(ack) => {
                    downlink.extend(ack.downlink);
                    break;
                }
                SendOutcome::NoAck => continue,
                other => panic!("{other:?}"),
            }
        }
    }
    // Poll until the drone's outbox is drained.
    for _ in 0..30 {
        now += MS;
        if let SendOutcome::Acked(ack) = t.send(now, Destination::Unicast(DRONE), &[0xFF]).unwrap()
        {
            downlink.extend(ack.downlink);
        }
    }
    let model = model.lock().unwrap();
    let delivered: Vec<u8> = model.delivered.iter().map(|p| p[1]).collect();
    assert_eq!(
        delivered,
        (0..10).collect::<Vec<u8>>(),
        "uplink exactly once, in order"
    );
    let got: Vec<u8> = downlink.iter().map(|p| p[1]).collect();
    assert_eq!(
        got,
        (0..5).collect::<Vec<u8>>(),
        "downlink exactly once, in order"
    );
    let report = t.link_report(now, DRONE).unwrap();
    assert!(report.safelink);
    assert!(report.counters.sent > report.counters.acked);
    assert_eq!(report.last_rssi_dbm, Some(-50));
}

#[test]
fn inline_frames_carry_settings_and_broadcast_address() {
    let fake = FakeDongle::new(CR2);
    let mut t = CrazyradioTransport::open(fake.clone(), "r", config(42, true)).unwrap();
    fake.clear_log();
    let out = t
        .send(Duration::ZERO, Destination::Unicast(DRONE), &[0x7C, 0x00])
        .unwrap();
    assert!(matches!(out, SendOutcome::Acked(ref a) if a.rssi_dbm == Some(-50)));
    let out = t
        .send(Duration::ZERO, Destination::Broadcast, &[0x6E, 1, 2])
        .unwrap();
    assert_eq!(out, SendOutcome::Broadcast);
    let outs: Vec<Vec<u8>> = fake
        .log()
        .into_iter()
        .filter_map(|op| match op {
            UsbOp::BulkOut(b) => Some(b),
            _ => None,
        })
        .collect();
    assert_eq!(
        outs[0],
        vec![10, 0x12, 42, 0xE7, 0xE7, 0xE7, 0xE7, 0x01, 0x7C, 0x00]
    );
    let (settings, payload) = parse_inline_out(&outs[1]).unwrap();
    assert_eq!(settings.address, RadioAddress::BROADCAST.0);
    assert!(!settings.ack_enable);
    assert_eq!(payload, &[0x6E, 1, 2]);
    assert!(
        fake.control_requests().is_empty(),
        "no control transfer per packet in inline mode"
    );
    assert_eq!(fake.inline_mode(), Some(InlineMode::WithRssi));
}

#[test]
fn inline_invalid_settings_is_a_clear_error() {
    let fake = FakeDongle::new(CR2);
    let cfg = CrazyradioConfig {
        datarate: Datarate::Dr250K,
        ..config(80, true)
    };
    let mut t = CrazyradioTransport::open(fake, "radio://0/80/250K", cfg).unwrap();
    let err = t
        .send(Duration::ZERO, Destination::Broadcast, &[0xFF])
        .unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("radio://0/80/250K") && text.contains("250K"),
        "{text}"
    );
}

#[test]
fn legacy_broadcast_pair_goes_in_one_transfer() {
    let fake = FakeDongle::new(FakeKind::CrazyradioPa);
    let mut t = CrazyradioTransport::open(fake.clone(), "r", config(80, false)).unwrap();
    fake.clear_log();
    let a: Vec<u8> = (0..24).collect();
    let b: Vec<u8> = (100..124).collect();
    t.send_broadcast_pair(Duration::ZERO, &a, &b).unwrap();
    let bulk: Vec<UsbOp> = fake
        .log()
        .into_iter()
        .filter(|op| matches!(op, UsbOp::BulkOut(_) | UsbOp::BulkIn(_)))
        .collect();
    assert_eq!(bulk.len(), 1, "one OUT, no IN for a no-ack send");
    let air = fake.on_air();
    assert_eq!(air.len(), 2);
    assert_eq!((air[0].payload.clone(), air[1].payload.clone()), (a, b));
    assert!(air
        .iter()
        .all(|p| !p.ack_enabled && p.address == RadioAddress::BROADCAST.0));
    assert_eq!(t.stats().broadcast_sent, 2);
    // Unequal lengths fall back to two transfers.
    fake.clear_log();
    t.send_broadcast_pair(Duration::ZERO, &[1; 20], &[2; 10])
        .unwrap();
    assert_eq!(fake.on_air().len(), 2);
}

#[test]
fn link_loss_after_configured_timeout_in_virtual_time() {
    let acking = Arc::new(Mutex::new(true));
    let a = acking.clone();
    let fake = FakeDongle::with_air(CR2, move |_| {
        if *a.lock().unwrap() {
            AirReply::ack(&[])
        } else {
            AirReply::NoAck
        }
    });
    let cfg = CrazyradioConfig {
        link_timeout: 300 * MS,
        safelink: false,
        ..config(80, true)
    };
    let mut t = CrazyradioTransport::open(fake, "r", cfg).unwrap();
    let send = |t: &mut CrazyradioTransport<FakeDongle>, ms: u32| {
        t.send(ms * MS, Destination::Unicast(DRONE), &[0xFF])
            .unwrap()
    };
    assert!(matches!(send(&mut t, 0), SendOutcome::Acked(_)));
    *acking.lock().unwrap() = false;
    for ms in (10u32..=300).step_by(10) {
        assert_eq!(send(&mut t, ms), SendOutcome::NoAck);
        assert!(t.lost_links(ms * MS).is_empty(), "not lost at {ms} ms");
    }
    assert_eq!(t.lost_links(301 * MS), vec![DRONE]);
    *acking.lock().unwrap() = true;
    assert!(matches!(send(&mut t, 400), SendOutcome::Acked(_)));
    assert!(t.lost_links(400 * MS).is_empty());
    let r = t.link_report(400 * MS, DRONE).unwrap();
    assert_eq!(r.counters.consecutive_failures, 0);
    assert_eq!(r.counters.sent, 32);
}

#[test]
fn usb_errors_are_one_clear_line_and_never_panic() {
    // Old firmware.
    let fake = FakeDongle::new(FakeKind::Crazyradio2 { bcd: 0x0040 });
    let err = CrazyradioTransport::open(fake, "radio://0/80/2M", config(80, true)).unwrap_err();
    assert!(err.to_string().contains("too old"), "{err}");
    // Unplugged mid-flight.
    let fake = FakeDongle::new(CR2);
    let mut t =
        CrazyradioTransport::open(fake.clone(), "radio://0/80/2M", config(80, true)).unwrap();
    fake.unplug();
    let err = t
        .send(Duration::ZERO, Destination::Broadcast, &[0xFF])
        .unwrap_err();
    assert!(matches!(err, TransportError::Disconnected { .. }));
    assert_eq!(err.to_string(), "radio://0/80/2M: device disconnected");
    // A timeout on the IN endpoint.
    let fake = FakeDongle::new(CR2);
    let mut t = CrazyradioTransport::open(fake.clone(), "r", config(80, true)).unwrap();
    fake.fail_next_bulk(UsbError::Timeout);
    let err = t
        .send(Duration::ZERO, Destination::Unicast(DRONE), &[0xFF])
        .unwrap_err();
    assert!(err.to_string().contains("timed out"), "{err}");
    // Oversized and empty packets.
    assert!(matches!(
        t.send(Duration::ZERO, Destination::Broadcast, &[0; 32]),
        Err(TransportError::PacketTooLong { len: 32 })
    ));
    assert!(t.send(Duration::ZERO, Destination::Broadcast, &[]).is_err());
    // Permission denied while opening a request.
    let fake = FakeDongle::new(CR2);
    fake.stall_request(request::SET_CONT_CARRIER);
    let err = CrazyradioTransport::open(fake, "r", config(80, true)).unwrap_err();
    assert!(err.to_string().contains("not supported"), "{err}");
}

#[test]
fn safelink_handshake_fails_cleanly_on_silent_drone() {
    let fake = FakeDongle::with_air(CR2, |_| AirReply::NoAck);
    let mut t = CrazyradioTransport::open(fake.clone(), "r", config(80, true)).unwrap();
    let setup = t.connect(Duration::ZERO, DRONE).unwrap();
    assert!(!setup.answered && !setup.safelink);
    assert_eq!(setup.attempts, 10);
    assert_eq!(fake.on_air().len(), 10);
    // An old nRF that acks but does not echo: answered, no safelink, packets unchanged.
    let fake = FakeDongle::new(CR2);
    let mut t = CrazyradioTransport::open(fake.clone(), "r", config(80, true)).unwrap();
    let setup = t.connect(Duration::ZERO, DRONE).unwrap();
    assert!(setup.answered && !setup.safelink);
    fake.clear_log();
    t.send(Duration::ZERO, Destination::Unicast(DRONE), &[0x7C, 1])
        .unwrap();
    assert_eq!(fake.on_air()[0].payload, vec![0x7C, 1]);
}

#[test]
fn radio_runner_runs_batches_in_order_on_its_thread() {
    use flockd::transport::crazyradio::runner::RadioRunner;
    let fake = FakeDongle::new(CR2);
    let t = CrazyradioTransport::open(fake.clone(), "radio://0/80/2M", config(80, true)).unwrap();
    let runner = RadioRunner::spawn(t).unwrap();
    assert_eq!(runner.name(), "radio://0/80/2M");
    assert_eq!(runner.budget_packets_per_s(), 1300.0);
    assert!(runner.connect(Duration::ZERO, DRONE).unwrap());
    fake.clear_log();
    let out = runner.run_batch(
        MS,
        vec![
            (Destination::Broadcast, vec![0x6E, 1]),
            (Destination::Unicast(DRONE), vec![0x7C, 2]),
            (Destination::Broadcast, vec![0x6E, 3]),
        ],
    );
    assert!(matches!(out[0], Ok(SendOutcome::Broadcast)));
    assert!(matches!(out[1], Ok(SendOutcome::Acked(_))));
    assert!(matches!(out[2], Ok(SendOutcome::Broadcast)));
    let order: Vec<u8> = fake.on_air().iter().map(|p| p.payload[1]).collect();
    assert_eq!(order, vec![1, 2, 3]);
    let (stats, lost) = runner.status(MS).unwrap();
    assert_eq!(stats.broadcast_sent, 2);
    assert!(lost.is_empty());
    // After an unplug the rest of the batch reports the same error, nothing hangs.
    fake.unplug();
    let out = runner.run_batch(2 * MS, vec![(Destination::Broadcast, vec![0xFF]); 3]);
    assert_eq!(out.len(), 3);
    assert!(out
        .iter()
        .all(|r| matches!(r, Err(TransportError::Disconnected { .. }))));
    drop(runner);
}
