//! Crazyradio 2.0 inline-mode frames and the ack status byte.

use firmware_protocol::link::crazyradio::{
    build_inline_answer, build_inline_out, parse_inline_answer, parse_inline_out,
    parse_legacy_answer, AckStatus, FrameError, InlineMode, InlineSettings, MAX_INLINE_OUT_LEN,
};
use firmware_protocol::link::Datarate;
use proptest::prelude::*;

#[test]
fn inline_out_layout() {
    let settings = InlineSettings {
        datarate: Datarate::Dr2M,
        channel: 80,
        address: [0xE7, 0xE7, 0xE7, 0xE7, 0x01],
        ack_enable: true,
    };
    let mut out = [0xA5u8; MAX_INLINE_OUT_LEN + 2];
    let n = build_inline_out(&settings, &[0x7C, 0x00], &mut out).unwrap();
    assert_eq!(
        &out[..n],
        &[10, 0x12, 80, 0xE7, 0xE7, 0xE7, 0xE7, 0x01, 0x7C, 0x00]
    );
    assert_eq!(out[n], 0xA5);
    let broadcast = InlineSettings {
        ack_enable: false,
        address: [0xFF, 0xE7, 0xE7, 0xE7, 0xE7],
        ..settings
    };
    let n = build_inline_out(&broadcast, &[0xFF], &mut out).unwrap();
    assert_eq!(
        &out[..n],
        &[9, 0x02, 80, 0xFF, 0xE7, 0xE7, 0xE7, 0xE7, 0xFF]
    );
    assert_eq!(
        parse_inline_out(&out[..n]).unwrap(),
        (broadcast, &[0xFF][..])
    );
    assert_eq!(
        build_inline_out(&settings, &[0; 33], &mut out),
        Err(FrameError::PayloadTooLong { len: 33 })
    );
    assert!(build_inline_out(
        &InlineSettings {
            channel: 126,
            ..settings
        },
        &[],
        &mut out
    )
    .is_err());
    assert!(build_inline_out(&settings, &[1, 2, 3], &mut out[..10]).is_err());
}

#[test]
fn inline_answers() {
    // Mode 2, acked, 1 retry, RSSI 60 → −60 dBm, payload F3.
    let a = parse_inline_answer(InlineMode::WithRssi, &[4, 0x13, 60, 0xF3]).unwrap();
    assert!(a.status.acked && a.status.power_detector);
    assert_eq!(
        (a.status.retries, a.rssi_dbm, a.payload),
        (1, Some(-60), &[0xF3][..])
    );
    // Mode 1 has no RSSI byte.
    let a = parse_inline_answer(InlineMode::Plain, &[3, 0x01, 0xF7]).unwrap();
    assert_eq!((a.rssi_dbm, a.payload), (None, &[0xF7][..]));
    // No-ack sends are answered too; RSSI is not valid then.
    let a = parse_inline_answer(InlineMode::WithRssi, &[3, 0x00, 0x00]).unwrap();
    assert!(!a.status.acked);
    assert_eq!(a.rssi_dbm, None);
    // Invalid settings (250K on a CR 2.0).
    assert!(
        parse_inline_answer(InlineMode::Plain, &[2, 0x04])
            .unwrap()
            .status
            .invalid_settings
    );
    assert_eq!(
        parse_inline_answer(InlineMode::WithRssi, &[2, 0x01]),
        Err(FrameError::Truncated { needed: 3, got: 2 })
    );
    assert_eq!(
        parse_inline_answer(InlineMode::Plain, &[5, 0x01, 0xF3]),
        Err(FrameError::LengthMismatch {
            declared: 5,
            actual: 3
        })
    );
    assert!(parse_legacy_answer(&[]).is_err());
    assert!(parse_legacy_answer(&[0x01; 34]).is_err());
}

proptest! {
    #[test]
    fn status_byte_round_trip(byte in any::<u8>()) {
        let s = AckStatus::from_byte(byte);
        prop_assert_eq!(s.to_byte(), byte & !0x08);
    }

    #[test]
    fn inline_answer_round_trip(
        rssi in 0i16..=120, retries in 0u8..16, acked in any::<bool>(),
        payload in prop::collection::vec(any::<u8>(), 0..=32),
    ) {
        let status = AckStatus { acked, power_detector: rssi < 64, invalid_settings: false, retries };
        let mut out = [0u8; 40];
        let n = build_inline_answer(InlineMode::WithRssi, status, -rssi, &payload, &mut out).unwrap();
        let a = parse_inline_answer(InlineMode::WithRssi, &out[..n]).unwrap();
        prop_assert_eq!(a.status, status);
        prop_assert_eq!(a.rssi_dbm, if acked { Some(-rssi) } else { None });
        let expected: &[u8] = if acked { &payload } else { &[] };
        prop_assert_eq!(a.payload, expected);
    }

    #[test]
    fn parsers_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..70)) {
        let _ = parse_inline_answer(InlineMode::Plain, &bytes);
        let _ = parse_inline_answer(InlineMode::WithRssi, &bytes);
        let _ = parse_inline_out(&bytes);
        let _ = parse_legacy_answer(&bytes);
    }
}
