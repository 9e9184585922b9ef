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

/// Every kind's name is a unique snake_case word that parses back to the kind; returns
/// how many kinds there are.
fn check_vocabulary<K>(all: &[K]) -> usize
where
    K: Copy + PartialEq + std::fmt::Debug + std::fmt::Display + std::str::FromStr,
    K::Err: std::fmt::Debug,
{
    let mut seen = HashSet::new();
    for &kind in all {
        let name = kind.to_string();
        assert!(is_snake_case(&name), "{name}");
        assert_eq!(name.parse::<K>().unwrap(), kind);
        assert!(seen.insert(name.clone()), "duplicate {name}");
    }
    seen.len()
}

#[test]
fn kind_names_round_trip_and_are_unique() {
    assert_eq!(check_vocabulary(UplinkKind::ALL), 51);
    assert_eq!(check_vocabulary(DownlinkKind::ALL), 24);
    assert_eq!(UplinkKind::EmergencyStop.as_str(), "emergency_stop");
    assert_eq!(DownlinkKind::ArmAnswer.to_string(), "arm_answer");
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
