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

/// `flockd ARGS`, and the same under `strace` with every `socket()` call failing, which
/// makes libusb's start fail the way it does on a machine without a USB subsystem (Debian's
/// libusb opens a udev netlink socket in `libusb_init`; rusb's global context panicked
/// there). `None` for the second when strace is not installed.
#[cfg(feature = "radio")]
fn run_with_and_without_usb(
    args: &[&std::ffi::OsStr],
) -> (std::process::Output, Option<std::process::Output>) {
    let plain = flockd().args(args).output().unwrap();
    let strace = std::process::Command::new("strace")
        .args(["-f", "-o", "/dev/null", "-e", "inject=socket:error=EPERM"])
        .arg(env!("CARGO_BIN_EXE_flockd"))
        .args(args)
        .output()
        .ok()
        .filter(|o| !String::from_utf8_lossy(&o.stderr).starts_with("strace:"));
    if strace.is_none() {
        eprintln!("strace not available: the libusb start failure is not forced");
    }
    (plain, strace)
}

/// One clean line on stderr (after `extra` progress lines), no panic, the expected exit.
#[cfg(feature = "radio")]
fn one_line_error(out: &std::process::Output, extra: usize, code: i32) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(code), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), extra + 1, "{stderr}");
    stderr
        .trim_end()
        .lines()
        .last()
        .unwrap_or_default()
        .to_string()
}

#[cfg(feature = "radio")]
#[test]
fn scan_without_usb_or_dongle_says_so_in_one_line_and_exits_1() {
    // `--dongle 99` selects no dongle on any machine: with USB the answer is that there is
    // no Crazyradio or nobody answered; without USB, that USB is unavailable and why.
    let args = ["scan", "--channels", "80", "--dongle", "99"].map(std::ffi::OsStr::new);
    let (plain, without_usb) = run_with_and_without_usb(&args);
    let line = one_line_error(&plain, 0, 1);
    assert!(plain.stdout.is_empty());
    assert!(line.starts_with("flockd scan: "), "{line}");
    if let Some(out) = without_usb {
        let line = one_line_error(&out, 0, 1);
        assert!(line.contains("Crazyradio"), "{line}");
        assert!(
            line.contains("USB unavailable: libusb cannot start"),
            "{line}"
        );
    }
    let out = flockd()
        .args(["scan", "--channels", "200"])
        .output()
        .unwrap();
    let line = one_line_error(&out, 0, 2);
    assert!(line.contains("--channels: `200`"), "{line}");
}

#[cfg(feature = "radio")]
#[test]
fn fly_on_a_radio_it_cannot_open_names_the_radio_and_the_cause() {
    // Dongle 99 exists nowhere: with USB the radio is not found, without USB libusb
    // cannot start; either way one line names `radios[0]`, its URI and the cause.
    let dir = tempfile::tempdir().unwrap();
    let lab = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/lab_radio.toml"
    ))
    .unwrap();
    let config = dir.path().join("lab_radio99.toml");
    std::fs::write(&config, lab.replace("radio://0/", "radio://99/")).unwrap();
    let socket = dir.path().join("flockd.sock");
    let args = [
        "fly".as_ref(),
        config.as_os_str(),
        "--no-record".as_ref(),
        "--socket".as_ref(),
        socket.as_os_str(),
    ];
    let (plain, without_usb) = run_with_and_without_usb(&args);
    // First the banner (`flockd fly: 6 drones, …`), then the error.
    let line = one_line_error(&plain, 1, 2);
    assert!(line.contains("radios[0] (radio://99/80/2M)"), "{line}");
    assert!(
        line.contains("Crazyradio 99: device not found") || line.contains("USB unavailable"),
        "{line}"
    );
    if let Some(out) = without_usb {
        let line = one_line_error(&out, 1, 2);
        assert!(line.contains("radios[0] (radio://99/80/2M)"), "{line}");
        assert!(
            line.contains("USB unavailable: libusb cannot start"),
            "{line}"
        );
    }
}

#[cfg(feature = "radio")]
#[test]
fn usb_failures_are_errors_that_name_their_cause() {
    use flockd::transport::crazyradio::rusb_dongle::{open_radio, usb_unavailable, RusbDongle};
    use flockd::transport::crazyradio::UsbError;

    let cause = usb_unavailable(&"Other error");
    let text = cause.to_string();
    assert!(
        text.starts_with("USB unavailable: libusb cannot start (Other error)"),
        "{text}"
    );
    if cfg!(target_os = "linux") && !std::path::Path::new("/dev/bus/usb").exists() {
        assert!(text.contains("/dev/bus/usb is missing"), "{text}");
    }
    // No dongle 99 anywhere: an error (not found, or USB unavailable), never a panic.
    let opened = RusbDongle::open(&DongleSelector::Index(99)).map(|_| ());
    assert!(
        matches!(opened, Err(UsbError::NotFound | UsbError::Unavailable(_))),
        "{opened:?}"
    );
    let uri = match LinkUri::parse("radio://99/80/2M/E7E7E7E701").unwrap() {
        LinkUri::Radio(uri) => uri,
        other => panic!("{other:?}"),
    };
    let e = open_radio(&uri).map(|_| ()).unwrap_err().to_string();
    assert!(e.starts_with("radio://99/80/2M: "), "{e}");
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
