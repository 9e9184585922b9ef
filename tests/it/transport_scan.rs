//! `flockd scan`: the scan loop against the fake dongle, and the real binary without any
//! dongle on this machine.

use firmware_protocol::link::{Datarate, DongleSelector, LinkUri};
use flockd::cli::scan::{parse_channels, scan_dongle, ScanPlan};
use flockd::transport::crazyradio::fake::{AirReply, FakeDongle, FakeKind};
use flockd::transport::crazyradio::usb::request;
use flockd::transport::crazyradio::{CrazyradioConfig, CrazyradioTransport};

use crate::common::bin::flockd;

const A1: [u8; 5] = [0xE7, 0xE7, 0xE7, 0xE7, 0x01];
const A2: [u8; 5] = [0xE7, 0xE7, 0xE7, 0xE7, 0x02];

fn air(p: &flockd::transport::crazyradio::fake::AirPacket) -> AirReply {
    let here = (p.channel, p.datarate, p.address);
    if here == (80, Datarate::Dr2M, A1) || here == (90, Datarate::Dr1M, A2) {
        AirReply::ack(&[0xF3])
    } else {
        AirReply::NoAck
    }
}

fn plan() -> ScanPlan {
    ScanPlan {
        channels: parse_channels("0-125").unwrap(),
        datarates: vec![Datarate::Dr250K, Datarate::Dr1M, Datarate::Dr2M],
        addresses: vec![A1, A2],
    }
}

fn found_uris(kind: FakeKind) -> (Vec<String>, FakeDongle) {
    let fake = FakeDongle::with_air(kind, air);
    let cfg = CrazyradioConfig {
        safelink: false,
        ..CrazyradioConfig::default()
    };
    let mut t = CrazyradioTransport::open(fake.clone(), "radio://0", cfg).unwrap();
    fake.clear_log();
    let found = scan_dongle(&mut t, &DongleSelector::Index(0), &plan()).unwrap();
    (found.iter().map(|u| u.to_string()).collect(), fake)
}

#[test]
fn scan_finds_the_answering_drones_and_prints_fly_uris() {
    let (uris, fake) = found_uris(FakeKind::Crazyradio2 { bcd: 0x0504 });
    assert_eq!(
        uris,
        vec!["radio://0/90/1M/E7E7E7E702", "radio://0/80/2M/E7E7E7E701"]
    );
    for u in &uris {
        assert!(LinkUri::parse(u).is_ok(), "{u} parses as a fly URI");
    }
    // Inline mode: no control transfer at all while scanning; 250K and channels > 100
    // are refused by the CR 2.0 and skipped after one try each.
    assert!(fake.control_requests().is_empty());
    let air = fake.on_air();
    assert!(air
        .iter()
        .all(|p| p.datarate != Datarate::Dr250K && p.channel <= 100));
    assert_eq!(
        air.len(),
        2 * 101 * 2,
        "1M and 2M, channels 0..=100, two addresses"
    );
}

#[test]
fn legacy_scan_retunes_with_control_requests() {
    let (uris, fake) = found_uris(FakeKind::CrazyradioPa);
    assert_eq!(
        uris,
        vec!["radio://0/90/1M/E7E7E7E702", "radio://0/80/2M/E7E7E7E701"]
    );
    let channel_sets = fake
        .control_requests()
        .iter()
        .filter(|(r, _, _)| *r == request::SET_RADIO_CHANNEL)
        .count();
    assert!(channel_sets >= 3 * 125, "{channel_sets}");
    // The PA transmits at 250K too.
    assert!(fake.on_air().iter().any(|p| p.datarate == Datarate::Dr250K));
}

#[test]
fn channel_lists_parse_and_refuse_nonsense() {
    assert_eq!(parse_channels("80").unwrap(), vec![80]);
    assert_eq!(
        parse_channels("90, 20-22,80,21").unwrap(),
        vec![20, 21, 22, 80, 90]
    );
    for bad in ["", "126", "5-2", "x", "-1"] {
        assert!(parse_channels(bad).is_err(), "{bad}");
    }
}

#[cfg(feature = "radio")]
#[test]
fn scan_without_a_dongle_says_so_in_one_line_and_exits_nonzero() {
    let out = flockd()
        .args(["scan", "--channels", "80"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    // This machine has no Crazyradio; on one that has, this test is not meaningful.
    if stderr.contains("no Crazyradio found") || stderr.contains("cannot use USB") {
        assert_eq!(out.status.code(), Some(1));
        assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
        assert!(out.stdout.is_empty());
    }
    let out = flockd()
        .args(["scan", "--channels", "200"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--channels: `200`"));
}

#[cfg(not(feature = "radio"))]
#[test]
fn scan_without_the_radio_feature_says_so_in_one_line() {
    let out = flockd()
        .args(["scan", "--channels", "80"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("`radio` feature"), "{stderr}");
}
