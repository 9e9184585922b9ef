//! Safelink edge cases and link health in virtual time.

use firmware_protocol::link::safelink::{Downlink, Safelink};
use firmware_protocol::link::LinkHealth;
use std::time::Duration;

const MS: Duration = Duration::from_millis(1);

#[test]
fn inactive_safelink_passes_headers_and_delivers_non_null() {
    let mut s = Safelink::new();
    let mut p = [0x7C, 1];
    s.stamp(&mut p);
    assert_eq!(p, [0x7C, 1]);
    assert_eq!(s.on_exchange(Some(&[0x5E, 1])), Downlink::Data(&[0x5E, 1]));
    assert_eq!(s.on_exchange(Some(&[0xF3])), Downlink::Empty);
    assert_eq!(s.on_exchange(Some(&[])), Downlink::Empty);
    assert_eq!(s.on_exchange(None), Downlink::NoAck);
    assert_eq!(s.counters(), (0, 0));
}

#[test]
fn active_safelink_null_ack_toggles_down_but_is_not_data() {
    let mut s = Safelink::active();
    // nRF idle ack: F3 | down<<2 with down = 0 → fresh, not delivered.
    assert_eq!(s.on_exchange(Some(&[0xF3])), Downlink::Empty);
    assert_eq!(s.counters(), (1, 1));
    // The same null repeated (bit 2 = 0, now stale) is a duplicate.
    assert_eq!(s.on_exchange(Some(&[0xF3])), Downlink::Duplicate);
    assert_eq!(s.counters(), (0, 1));
    // Empty ack payload only toggles up.
    assert_eq!(s.on_exchange(Some(&[])), Downlink::Empty);
    assert_eq!(s.counters(), (1, 1));
    let mut p = [0xFF];
    s.stamp(&mut p);
    assert_eq!(p, [0xFF]);
    let mut empty: [u8; 0] = [];
    s.stamp(&mut empty);
}

#[test]
fn link_loss_after_timeout_in_virtual_time() {
    let mut h = LinkHealth::new(Duration::ZERO, 1000 * MS);
    assert!(!h.is_lost(1000 * MS));
    assert!(
        h.is_lost(1001 * MS),
        "never acked: lost one timeout after opening"
    );
    h.on_ack(900 * MS, 2, true, Some(-55));
    assert!(!h.is_lost(1900 * MS));
    h.on_no_ack(3);
    h.on_no_ack(3);
    assert_eq!(h.counters().consecutive_failures, 2);
    assert!(h.is_lost(1901 * MS));
    assert_eq!(h.deadline(), 1900 * MS);
    assert_eq!(h.counters().retries, 8);
    assert_eq!(h.ack_rate(), Some(1.0 / 3.0));
    // (10-2)*10 = 80, then 0, 0.
    assert!((h.quality_percent().unwrap() - 80.0 / 3.0).abs() < 1e-4);
    assert_eq!(h.last_rssi_dbm(), Some(-55));
    // An ack stamped earlier than the last one never moves the clock back.
    h.on_ack(100 * MS, 0, false, None);
    assert_eq!(h.last_ack(), 900 * MS);
}

#[test]
fn quality_window_keeps_last_100() {
    let mut h = LinkHealth::new(Duration::ZERO, 1000 * MS);
    assert_eq!(h.quality_percent(), None);
    for _ in 0..100 {
        h.on_no_ack(3);
    }
    for i in 0..100 {
        h.on_ack(i * MS, 0, false, None);
    }
    assert_eq!(h.quality_percent(), Some(100.0));
}
