//! The kind vocabulary: every kind name parses back to its kind, names are unique
//! snake_case words, and packets report the kind their table row gives them.

use std::collections::HashSet;

use firmware_protocol::wire::{
    Downlink, DownlinkKind, FullState, TakeoffLand, UnknownKind, Uplink, UplinkKind,
};

fn is_snake_case(name: &str) -> bool {
    !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
}

#[test]
fn uplink_kind_names_round_trip_and_are_unique() {
    let mut seen = HashSet::new();
    for &kind in UplinkKind::ALL {
        let name = kind.as_str();
        assert!(is_snake_case(name), "{name}");
        assert!(seen.insert(name), "duplicate {name}");
        assert_eq!(name.parse::<UplinkKind>(), Ok(kind));
        assert_eq!(kind.to_string(), name);
    }
    assert_eq!(seen.len(), 48);
}

#[test]
fn downlink_kind_names_round_trip_and_are_unique() {
    let mut seen = HashSet::new();
    for &kind in DownlinkKind::ALL {
        let name = kind.as_str();
        assert!(is_snake_case(name), "{name}");
        assert!(seen.insert(name), "duplicate {name}");
        assert_eq!(name.parse::<DownlinkKind>(), Ok(kind));
    }
    assert_eq!(seen.len(), 21);
}

#[test]
fn packets_report_their_kind() {
    let cases = [
        (
            Uplink::EmergencyStop,
            UplinkKind::EmergencyStop,
            "emergency_stop",
        ),
        (
            Uplink::Takeoff(TakeoffLand::default()),
            UplinkKind::Takeoff,
            "takeoff",
        ),
        (
            Uplink::FullState(FullState::default()),
            UplinkKind::FullState,
            "full_state",
        ),
        (
            Uplink::HlStop { group_mask: 0 },
            UplinkKind::HlStop,
            "hl_stop",
        ),
    ];
    for (packet, kind, name) in cases {
        assert_eq!(packet.packet_kind(), kind);
        assert_eq!(packet.kind(), name);
    }
    assert_eq!(
        Downlink::LogTocItemMissing.packet_kind(),
        DownlinkKind::LogTocItemMissing
    );
    assert_eq!(Downlink::Null.kind(), "null");
}

#[test]
fn unknown_names_are_errors_naming_the_direction() {
    let err = "estop".parse::<UplinkKind>().unwrap_err();
    assert_eq!(
        err,
        UnknownKind {
            direction: "uplink",
            name: "estop".into()
        }
    );
    assert_eq!(err.to_string(), r#"unknown uplink packet kind "estop""#);
    assert!("full_state".parse::<DownlinkKind>().is_err());
    assert!("FULL_STATE".parse::<UplinkKind>().is_err());
}
