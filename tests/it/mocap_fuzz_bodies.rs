//! The mocap fuzz-target bodies (`flockd::mocap::fuzz_bodies`, also run by
//! `scripts/fuzz/fuzz_targets/mocap_*.rs` under libFuzzer) as property tests: random bytes,
//! and valid messages with random mutations, so the decoders see both noise and inputs that
//! get past the first checks. Seeds are built here from the protocol layouts (VRPN framing
//! by our encoder, NatNet frames by the `natnet` crate's `SyntheticServer`, QTM data
//! payloads — 6D only and mixed components — and a whole QTM packet by hand), not captured
//! from hardware.

use flockd::mocap::fuzz_bodies;
use flockd::mocap::vrpn::wire::{self, Message, PosQuat, VrpnTime};
use proptest::prelude::*;

use crate::common::hex::hex;
use crate::common::mocap::QUALISYS_REPRODUCER;
use crate::common::qualisys::qualisys_packet;

/// A UDP-mode connection request, as a client sends it to the server's port.
fn vrpn_request_seed() -> Vec<u8> {
    wire::emit_connection_request(&wire::ConnectionRequest {
        host: "192.168.1.20".into(),
        port: 40123,
    })
}

fn vrpn_seed() -> Vec<u8> {
    let mut out = Vec::new();
    let msgs = [
        Message {
            time: VrpnTime { sec: 1, usec: 2 },
            sender: 3,
            message_type: wire::SENDER_DESCRIPTION,
            body: wire::emit_description("cf1"),
        },
        Message {
            time: VrpnTime { sec: 1, usec: 2 },
            sender: 4,
            message_type: wire::TYPE_DESCRIPTION,
            body: wire::emit_description(wire::TRACKER_POS_QUAT),
        },
        Message {
            time: VrpnTime { sec: 1, usec: 3 },
            sender: 3,
            message_type: 4,
            body: wire::emit_pos_quat(&PosQuat {
                sensor: 0,
                position: [1.0, 2.0, 3.0],
                quaternion: [0.0, 0.0, 0.0, 1.0],
            }),
        },
    ];
    for m in &msgs {
        wire::emit_message(&mut out, m);
    }
    out
}

fn natnet_seed() -> Vec<u8> {
    natnet::SyntheticServer::new(natnet::Version::V4_1, 1_000_000)
        .datagram(
            1,
            0.5,
            &[natnet::PlannedBody::tracked(
                1,
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            )],
        )
        .unwrap()
}

fn qualisys_seed() -> Vec<u8> {
    let mut component = 1u32.to_le_bytes().to_vec();
    component.extend_from_slice(&[0; 4]);
    for v in [
        100.0f32, 200.0, 300.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,
    ] {
        component.extend_from_slice(&v.to_le_bytes());
    }
    let mut p = 5u64.to_le_bytes().to_vec();
    p.extend_from_slice(&7u32.to_le_bytes());
    p.extend_from_slice(&1u32.to_le_bytes());
    p.extend_from_slice(&((8 + component.len()) as u32).to_le_bytes());
    p.extend_from_slice(&5u32.to_le_bytes());
    p.extend_from_slice(&component);
    p
}

/// A QTM data payload with every component family flockd checks structurally: analog
/// (one device, 2 channels × 1 sample), force (one plate, one sample), a size-only
/// component (timecode), 6D with residuals and 6D. Mutations of its counts reach the
/// per-type checks.
fn qualisys_mixed_seed() -> Vec<u8> {
    let u32s = |v: &[u32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let mut six_d_res = u32s(&[1, 0]);
    for v in [
        1.0f32, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.25,
    ] {
        six_d_res.extend_from_slice(&v.to_le_bytes());
    }
    let six_d = six_d_res[..8 + 48].to_vec();
    let components: [(u32, Vec<u8>); 5] = [
        (3, u32s(&[1, 7, 2, 1, 0, 0, 0])),
        (4, u32s(&[1, 2, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0])),
        (17, vec![0xAB; 6]),
        (11, six_d_res),
        (5, six_d),
    ];
    let mut p = 5u64.to_le_bytes().to_vec();
    p.extend_from_slice(&7u32.to_le_bytes());
    p.extend_from_slice(&(components.len() as u32).to_le_bytes());
    for (kind, body) in &components {
        p.extend_from_slice(&((8 + body.len()) as u32).to_le_bytes());
        p.extend_from_slice(&kind.to_le_bytes());
        p.extend_from_slice(body);
    }
    p
}

/// A whole QTM data packet (header + the 6D seed), for the framing paths.
fn qualisys_packet_seed() -> Vec<u8> {
    let payload = qualisys_seed();
    let mut p = ((8 + payload.len()) as u32).to_le_bytes().to_vec();
    p.extend_from_slice(&3u32.to_le_bytes());
    p.extend_from_slice(&payload);
    p
}

/// `seed` with up to 8 bytes overwritten and optionally truncated.
fn mutated(seed: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    let len = seed.len();
    (
        proptest::collection::vec((0..len, any::<u8>()), 0..8),
        0..=len,
    )
        .prop_map(move |(edits, cut)| {
            let mut v = seed.clone();
            for (at, b) in edits {
                v[at] = b;
            }
            v.truncate(cut.max(1));
            v
        })
}

#[test]
fn seeds_are_valid_inputs() {
    // The seeds decode (so mutations start from something real).
    assert_eq!(wire::parse_datagram(&vrpn_seed()).unwrap().len(), 3);
    assert_eq!(
        wire::parse_connection_request(&vrpn_request_seed())
            .unwrap()
            .port,
        40123
    );
    fuzz_bodies::vrpn_datagram(&vrpn_request_seed());
    assert!(qualisys::DataFrame::decode(&qualisys_seed(), qualisys::ByteOrder::Little).is_ok());
    use flockd::mocap::qualisys_frame as qtm;
    assert!(qtm::parse_data(&qualisys_seed())
        .unwrap()
        .bodies_6d
        .is_some());
    let mixed = qtm::parse_data(&qualisys_mixed_seed()).unwrap();
    assert_eq!(mixed.component_types, vec![3, 4, 17, 11, 5]);
    assert_eq!(mixed.bodies_6d.unwrap().component_type, 5);
    assert!(matches!(
        qtm::parse_packet(&qualisys_packet_seed()),
        Ok(qtm::RtPacket::Data(_))
    ));
    fuzz_bodies::vrpn_stream(&[7].into_iter().chain(vrpn_seed()).collect::<Vec<_>>());
    fuzz_bodies::vrpn_datagram(&vrpn_seed());
    fuzz_bodies::natnet_datagram(&natnet_seed());
    qualisys_packet(&qualisys_seed());
    qualisys_packet(&qualisys_mixed_seed());
    qualisys_packet(&qualisys_packet_seed());
}

#[test]
fn qualisys_reproducer_is_rejected_not_an_abort() {
    let bytes = hex(QUALISYS_REPRODUCER);
    assert!(flockd::mocap::qualisys_frame::parse_data(&bytes).is_err());
    qualisys_packet(&bytes);
}

proptest! {
    // 256 cases each by default; PROPTEST_CASES raises it (scripts/fuzz_mocap.sh does).
    #[test]
    fn vrpn_stream_random(data in proptest::collection::vec(any::<u8>(), 0..512)) {
        fuzz_bodies::vrpn_stream(&data);
    }

    #[test]
    fn vrpn_mutated(data in mutated(vrpn_seed()), chunk in 1u8..64) {
        fuzz_bodies::vrpn_datagram(&data);
        let mut stream = vec![chunk];
        stream.extend_from_slice(&data);
        fuzz_bodies::vrpn_stream(&stream);
    }

    #[test]
    fn vrpn_request_mutated(data in mutated(vrpn_request_seed())) {
        fuzz_bodies::vrpn_datagram(&data);
    }

    #[test]
    fn natnet_random(data in proptest::collection::vec(any::<u8>(), 0..512)) {
        fuzz_bodies::natnet_datagram(&data);
    }

    #[test]
    fn natnet_mutated(data in mutated(natnet_seed())) {
        fuzz_bodies::natnet_datagram(&data);
    }

    #[test]
    fn qualisys_random(data in proptest::collection::vec(any::<u8>(), 0..512)) {
        qualisys_packet(&data);
    }

    #[test]
    fn qualisys_mutated(data in mutated(qualisys_seed())) {
        qualisys_packet(&data);
    }

    #[test]
    fn qualisys_mixed_mutated(data in mutated(qualisys_mixed_seed())) {
        qualisys_packet(&data);
    }

    #[test]
    fn qualisys_packet_mutated(data in mutated(qualisys_packet_seed())) {
        qualisys_packet(&data);
    }
}
