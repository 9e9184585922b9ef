//! `LinkUri`: defaults, padding, all four schemes, error naming, Display round trips.

use firmware_protocol::link::uri::{parse_address, DEFAULT_BAUD};
use firmware_protocol::link::{
    Datarate, DongleSelector, LinkUri, RadioUri, SerialUri, SimUri, UdpUri, UriError,
};
use proptest::prelude::*;

fn radio(text: &str) -> RadioUri {
    match LinkUri::parse(text).unwrap() {
        LinkUri::Radio(r) => r,
        other => panic!("{other:?}"),
    }
}

#[test]
fn radio_defaults_and_padding() {
    let r = radio("radio://0");
    assert_eq!(
        (r.channel, r.datarate, r.address),
        (2, Datarate::Dr2M, [0xE7; 5])
    );
    assert!(r.safelink);
    let r = radio("radio://0/80/2M/1");
    assert_eq!(r.address, [0, 0, 0, 0, 1]);
    assert_eq!(r.drone_id(), 1);
    assert_eq!(r.to_string(), "radio://0/80/2M/0000000001");
    let r = radio("radio://0/80/2M/e7e7e7e70a");
    assert_eq!(r.drone_id(), 0x0A);
    let r = radio("radio://FD61E54B7A/80/2M/E7E7E7E701?safelink=0&rate_limit=50");
    assert_eq!(r.dongle, DongleSelector::Serial("FD61E54B7A".into()));
    assert!(!r.safelink);
    assert_eq!(r.rate_limit, Some(50));
    assert_eq!(
        r.to_string(),
        "radio://FD61E54B7A/80/2M/E7E7E7E701?rate_limit=50&safelink=0"
    );
}

#[test]
fn serial_and_sim() {
    let LinkUri::Serial(s) = LinkUri::parse("serial://ttyUSB0").unwrap() else {
        panic!()
    };
    assert_eq!(
        s,
        SerialUri {
            port: "ttyUSB0".into(),
            baud: DEFAULT_BAUD
        }
    );
    assert_eq!(s.device_path(), "/dev/ttyUSB0");
    let LinkUri::Serial(s) = LinkUri::parse("serial:///dev/pts/3?baud=1000000").unwrap() else {
        panic!()
    };
    assert_eq!(
        (s.device_path().as_str(), s.baud),
        ("/dev/pts/3", 1_000_000)
    );
    assert_eq!(s.to_string(), "serial:///dev/pts/3?baud=1000000");
    let uri = LinkUri::parse("sim://0/E7E7E7E701").unwrap();
    assert_eq!(
        uri,
        LinkUri::Sim(SimUri {
            radio: 0,
            address: [0xE7, 0xE7, 0xE7, 0xE7, 0x01]
        })
    );
    assert_eq!(uri.drone_id(), Some(1));
    assert_eq!(uri.to_string(), "sim://0/E7E7E7E701");
    assert_eq!(LinkUri::parse("serial://x").unwrap().drone_id(), None);
}

#[test]
fn errors_name_the_part() {
    let cases: &[(&str, UriError)] = &[
        ("radio:/0/80", UriError::MissingScheme),
        ("usb://0", UriError::UnknownScheme("usb".into())),
        ("radio://", UriError::MissingPart("dongle")),
        ("radio://0/126/2M", UriError::BadChannel("126".into())),
        ("radio://0/-1", UriError::BadChannel("-1".into())),
        ("radio://0/80/3M", UriError::BadDatarate("3M".into())),
        (
            "radio://0/80/2M/E7E7E7E7E7E7",
            UriError::BadAddress("E7E7E7E7E7E7".into()),
        ),
        ("radio://0/80/2M/XYZ", UriError::BadAddress("XYZ".into())),
        ("radio://0/80/2M/", UriError::BadAddress("".into())),
        (
            "radio://0/80/2M/E7/extra",
            UriError::TrailingSegments("extra".into()),
        ),
        ("radio://0/80?foo=1", UriError::UnknownParam("foo".into())),
        (
            "radio://0/80?safelink=2",
            UriError::BadParam("safelink", "2".into()),
        ),
        (
            "radio://0/80?rate_limit=fast",
            UriError::BadParam("rate_limit", "fast".into()),
        ),
        ("serial://", UriError::MissingPart("port")),
        (
            "serial://ttyUSB0?baud=0",
            UriError::BadParam("baud", "0".into()),
        ),
        ("sim://0", UriError::MissingPart("address")),
        ("sim://a/E7", UriError::BadRadioIndex("a".into())),
        ("sim://0/E7/1", UriError::TrailingSegments("1".into())),
        ("udp://:19850", UriError::MissingPart("host")),
        ("udp://127.0.0.1", UriError::MissingPart("port")),
        ("udp://127.0.0.1:0", UriError::BadParam("port", "0".into())),
        (
            "udp://127.0.0.1:70000",
            UriError::BadParam("port", "70000".into()),
        ),
        ("udp://::1:19850", UriError::BadParam("host", "::1".into())),
        ("udp://h:1/x", UriError::TrailingSegments("x".into())),
        ("udp://h:1?a=1", UriError::UnknownParam("a".into())),
    ];
    for (text, expected) in cases {
        let err = LinkUri::parse(text).unwrap_err();
        assert_eq!(&err, expected, "{text}");
        assert!(!err.to_string().is_empty());
    }
    assert!(LinkUri::parse("radio://0/126")
        .unwrap_err()
        .to_string()
        .contains("126"));
}

fn arb_uri() -> impl Strategy<Value = LinkUri> {
    let radio = (
        prop_oneof![
            (0u32..1000).prop_map(DongleSelector::Index),
            "[A-F0-9]{10}".prop_map(DongleSelector::Serial)
        ],
        0u8..=125,
        prop_oneof![
            Just(Datarate::Dr250K),
            Just(Datarate::Dr1M),
            Just(Datarate::Dr2M)
        ],
        any::<[u8; 5]>(),
        proptest::option::of(1u32..5000),
        any::<bool>(),
    )
        .prop_map(
            |(dongle, channel, datarate, address, rate_limit, safelink)| {
                LinkUri::Radio(RadioUri {
                    dongle,
                    channel,
                    datarate,
                    address,
                    rate_limit,
                    safelink,
                })
            },
        );
    let serial = ("(/dev/)?tty[A-Za-z0-9]{1,8}", 1u32..4_000_000)
        .prop_map(|(port, baud)| LinkUri::Serial(SerialUri { port, baud }));
    let sim = (0u32..100, any::<[u8; 5]>())
        .prop_map(|(radio, address)| LinkUri::Sim(SimUri { radio, address }));
    let udp = (
        prop_oneof![
            "[a-z][a-z0-9.-]{0,15}",
            "[0-9]{1,3}\\.[0-9]{1,3}\\.[0-9]{1,3}\\.[0-9]{1,3}",
            Just("[::1]".to_string())
        ],
        1u16..,
    )
        .prop_map(|(host, port)| LinkUri::Udp(UdpUri { host, port }));
    prop_oneof![radio, serial, sim, udp]
}

#[test]
fn udp_host_and_port_as_cflib_writes_them() {
    let uri = LinkUri::parse("udp://127.0.0.1:19850").unwrap();
    let LinkUri::Udp(udp) = &uri else {
        panic!("{uri:?}")
    };
    assert_eq!((udp.host.as_str(), udp.port), ("127.0.0.1", 19850));
    assert_eq!(udp.socket_address(), "127.0.0.1:19850");
    assert_eq!(uri.to_string(), "udp://127.0.0.1:19850");
    assert_eq!(uri.address(), None);
    let LinkUri::Udp(v6) = LinkUri::parse("udp://[::1]:19851/").unwrap() else {
        panic!()
    };
    assert_eq!(v6.socket_address(), "[::1]:19851");
}

proptest! {
    #[test]
    fn display_round_trips(uri in arb_uri()) {
        let text = uri.to_string();
        prop_assert_eq!(LinkUri::parse(&text).unwrap(), uri);
    }

    #[test]
    fn parse_never_panics(text in "\\PC{0,40}") {
        let _ = LinkUri::parse(&text);
        let _ = LinkUri::parse(&format!("radio://{text}"));
        let _ = LinkUri::parse(&format!("sim://{text}"));
        let _ = LinkUri::parse(&format!("udp://{text}"));
    }

    #[test]
    fn address_is_left_padded_big_endian(value in 0u64..(1u64 << 40)) {
        let text = format!("{value:X}");
        let bytes = parse_address(&text).unwrap();
        let mut be = [0u8; 8];
        be[3..].copy_from_slice(&bytes);
        prop_assert_eq!(u64::from_be_bytes(be), value);
    }
}
