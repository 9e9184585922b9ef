//! The link-layer entries of `crtp_vectors.json` (produced with cflib 0.1.34):
//! `uri_parse*`, `crazyradio_send_packet*`, `safelink_*`, `null_packet`.

use firmware_protocol::link::crazyradio::{parse_legacy_answer, AckStatus};
use firmware_protocol::link::safelink::{Downlink, Safelink, ENABLE_PACKET};
use firmware_protocol::link::{DongleSelector, LinkUri, NULL_PACKET};
use serde_json::Value;

fn vectors() -> Vec<Value> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/crtp_vectors.json");
    let text = std::fs::read_to_string(path).expect("vectors file");
    serde_json::from_str(&text).expect("vectors JSON")
}

fn named(prefix: &str) -> Vec<Value> {
    vectors()
        .into_iter()
        .filter(|v| v["name"].as_str().unwrap_or("").starts_with(prefix))
        .collect()
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

#[test]
fn uri_parse_vectors() {
    let cases = named("uri_parse");
    assert_eq!(cases.len(), 6);
    for case in cases {
        let text = case["inputs"]["uri"].as_str().unwrap();
        let d = &case["decoded"];
        let LinkUri::Radio(uri) = LinkUri::parse(text).unwrap() else {
            panic!("{text} is not a radio URI")
        };
        assert_eq!(
            uri.dongle,
            DongleSelector::Index(d["devid"].as_u64().unwrap() as u32),
            "{text}"
        );
        assert_eq!(uri.channel as u64, d["channel"].as_u64().unwrap(), "{text}");
        assert_eq!(
            uri.datarate.code() as u64,
            d["datarate"].as_u64().unwrap(),
            "{text}"
        );
        assert_eq!(
            uri.address.to_vec(),
            hex(d["address_bytes_hex"].as_str().unwrap()),
            "{text}"
        );
        assert_eq!(
            uri.rate_limit.map(u64::from),
            d["rate_limit"].as_u64(),
            "{text}"
        );
        assert_eq!(uri.drone_id(), uri.address[4]);
        // Canonical display parses back to the same value.
        let shown = uri.to_string();
        assert_eq!(
            LinkUri::parse(&shown).unwrap(),
            LinkUri::Radio(uri),
            "{shown}"
        );
    }
}

/// The vectors give the decoded ack; the dongle's IN bytes are `[status, payload]` with
/// the status byte rebuilt from those fields. Decoding must give the fields back, and the
/// failure byte `0x00` must count ARC retries as cflib does.
#[test]
fn crazyradio_ack_vectors() {
    let cases = named("crazyradio_send_packet");
    assert_eq!(cases.len(), 4);
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let d = &case["decoded"];
        let acked = d["ack"].as_bool().unwrap();
        let retry = d["retry"].as_u64().unwrap() as u8;
        let status = AckStatus {
            acked,
            power_detector: d["powerDet"].as_bool().unwrap(),
            invalid_settings: false,
            retries: if acked { retry } else { 0 },
        };
        let mut answer = vec![status.to_byte()];
        answer.extend(hex(d["data_hex"].as_str().unwrap()));
        if !acked {
            assert_eq!(
                answer,
                vec![0x00],
                "{name}: failure is the single byte 0x00"
            );
        }
        let parsed = parse_legacy_answer(&answer).unwrap();
        assert_eq!(parsed.status.acked, acked, "{name}");
        assert_eq!(
            parsed.status.power_detector, status.power_detector,
            "{name}"
        );
        assert_eq!(parsed.status.effective_retries(retry), retry, "{name}");
        assert_eq!(
            parsed.payload,
            &hex(d["data_hex"].as_str().unwrap())[..],
            "{name}"
        );
        assert_eq!(parsed.rssi_dbm, None);
        let out = hex(case["usb_bulk_out"]["data"].as_str().unwrap());
        assert_eq!(out, hex(case["inputs"]["out_bytes_hex"].as_str().unwrap()));
    }
    // Concrete status bytes: retries live in bits 4-7, not 2-5.
    let s = AckStatus::from_byte(0x23);
    assert!(s.acked && s.power_detector && s.retries == 2);
    assert_eq!(AckStatus::from_byte(0x00).effective_retries(3), 3);
}

#[test]
fn literal_packets() {
    let enable = &named("safelink_enable_packet")[0];
    let mut bytes = hex(&enable["header"].as_str().unwrap()[2..]);
    bytes.extend(hex(enable["payload_hex"].as_str().unwrap()));
    assert_eq!(bytes, ENABLE_PACKET.to_vec());
    let null = &named("null_packet")[0];
    assert_eq!(
        hex(&null["header"].as_str().unwrap()[2..]),
        NULL_PACKET.to_vec()
    );
}

/// Replays `safelink_header_bits_trace`. The trace records the state before and after
/// each step; the ack each step received is implied by the note: step 1 and 2 acked
/// with fresh data (bit 2 = expected down), step 3 not acked, step 4 acked with a
/// duplicate (bit 2 = the other value), step 5 acked with fresh data.
#[test]
fn safelink_header_bits_trace() {
    let trace = named("safelink_header_bits_trace")[0]["trace"]
        .as_array()
        .unwrap()
        .clone();
    assert_eq!(trace.len(), 5);
    let mut link = Safelink::new();
    assert!(!link.on_enable_answer(None));
    assert!(!link.on_enable_answer(Some(&[0xF3])));
    assert!(link.on_enable_answer(Some(&ENABLE_PACKET)));
    let mut last_sent: Option<Vec<u8>> = None;
    for (i, step) in trace.iter().enumerate() {
        let before: Vec<u8> = step["state_before_up_down"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as u8)
            .collect();
        let after: Vec<u8> = step["state_after_up_down"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as u8)
            .collect();
        assert_eq!(link.counters(), (before[0], before[1]), "step {i} before");
        let mut packet = hex(step["in_hex"].as_str().unwrap());
        link.stamp(&mut packet);
        assert_eq!(
            packet,
            hex(step["sent_hex"].as_str().unwrap()),
            "step {i} sent"
        );
        // Derive the ack from the recorded transition.
        let down = before[1];
        let up_toggled = after[0] != before[0];
        let down_toggled = after[1] != before[1];
        // Fresh data carries bit 2 == down; a duplicate carries the other value.
        let bit = if down_toggled { down } else { 1 - down };
        // A log-data downlink (port 5, channel 2) with the link bits as derived.
        let ack = [0x52 | (bit << 2), 0x01];
        let outcome = if up_toggled {
            link.on_exchange(Some(&ack))
        } else {
            link.on_exchange(None)
        };
        assert_eq!(link.counters(), (after[0], after[1]), "step {i} after");
        match i {
            2 => assert_eq!(outcome, Downlink::NoAck),
            3 => {
                assert_eq!(outcome, Downlink::Duplicate);
                // The step after a no-ack resends the very same bytes.
                assert_eq!(last_sent.as_deref(), Some(&packet[..]));
            }
            _ => assert_eq!(outcome, Downlink::Data(&ack[..]), "step {i}"),
        }
        last_sent = Some(packet);
    }
}
