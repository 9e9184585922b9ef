//! The JSON form (feature `serde`): exact field names and values for representative
//! kinds of both directions, the derived and the per-kind readers agree, and unknown
//! fields are refused.
#![cfg(feature = "serde")]

use firmware_protocol::wire::{
    Downlink, DownlinkKind, FullState, LogBlockVariables, LogData, LogType, LogVariable,
    ParamSetByName, ParamValue, SupervisorQuery, SupervisorState, Uplink, UplinkKind,
};
use serde_json::{json, Value};

fn to_json<T: serde::Serialize>(packet: &T) -> Value {
    // Through text, so f32 fields print as their shortest decimal.
    serde_json::from_str(&serde_json::to_string(packet).unwrap()).unwrap()
}

/// The JSON minus `"kind"`, and the kind it names.
fn split_kind(value: &Value) -> (String, Value) {
    let mut map = value.as_object().unwrap().clone();
    let kind = map.remove("kind").unwrap().as_str().unwrap().to_string();
    (kind, Value::Object(map))
}

/// Read back with `deserialize_fields` of the kind the JSON names.
fn uplink_fields(value: &Value) -> Result<Uplink, serde_json::Error> {
    let (kind, fields) = split_kind(value);
    Uplink::deserialize_fields(kind.parse().unwrap(), fields)
}

fn downlink_fields(value: &Value) -> Result<Downlink, serde_json::Error> {
    let (kind, fields) = split_kind(value);
    Downlink::deserialize_fields(kind.parse().unwrap(), fields)
}

/// `packet` prints as `expected`, and the derived and the per-kind reader give it back.
fn assert_json_form<P>(
    packet: &P,
    expected: &Value,
    read_fields: fn(&Value) -> Result<P, serde_json::Error>,
) where
    P: serde::Serialize + serde::de::DeserializeOwned + PartialEq + std::fmt::Debug,
{
    assert_eq!(to_json(packet), *expected, "{packet:?}");
    assert_eq!(
        &serde_json::from_value::<P>(expected.clone()).unwrap(),
        packet
    );
    assert_eq!(&read_fields(expected).unwrap(), packet);
}

fn uplinks() -> Vec<(Uplink, Value)> {
    vec![
        (
            Uplink::FullState(FullState {
                position: [0.1, -2.0, 1.0],
                ..FullState::default()
            }),
            json!({"kind": "full_state", "position": [0.1, -2.0, 1.0],
                   "velocity": [0.0, 0.0, 0.0], "acceleration": [0.0, 0.0, 0.0],
                   "quaternion": [0.0, 0.0, 0.0, 1.0], "angular_rate": [0.0, 0.0, 0.0]}),
        ),
        (Uplink::EmergencyStop, json!({"kind": "emergency_stop"})),
        (
            Uplink::HlStop { group_mask: 3 },
            json!({"kind": "hl_stop", "group_mask": 3}),
        ),
        (
            Uplink::SupervisorQuery(SupervisorQuery::StateBitfield),
            json!({"kind": "supervisor_query", "query": "state_bitfield"}),
        ),
        (
            Uplink::SupervisorQuery(SupervisorQuery::Unknown(0x42)),
            json!({"kind": "supervisor_query", "query": 0x42}),
        ),
        (
            Uplink::ParamSetByName(ParamSetByName {
                group: "stabilizer".into(),
                name: "estimator".into(),
                value: ParamValue::U8(2),
            }),
            json!({"kind": "param_set_by_name", "group": "stabilizer", "name": "estimator",
                   "type": "uint8", "value": 2}),
        ),
        (
            Uplink::ParamSetByName(ParamSetByName {
                group: "g".into(),
                name: "n".into(),
                value: ParamValue::F32(0.05),
            }),
            json!({"kind": "param_set_by_name", "group": "g", "name": "n", "type": "float",
                   "value": 0.05}),
        ),
        (
            Uplink::LogCreateBlock(LogBlockVariables {
                block_id: 1,
                variables: vec![
                    LogVariable::toc(7, LogType::Float),
                    LogVariable {
                        toc_id: 8,
                        fetch: LogType::Float,
                        storage: LogType::Fp16,
                    },
                ],
            }),
            json!({"kind": "log_create_block", "block_id": 1, "variables": [
                {"toc_id": 7, "type": "float"},
                {"toc_id": 8, "type": "float", "storage_type": "fp16"}]}),
        ),
    ]
}

fn downlinks() -> Vec<(Downlink, Value)> {
    vec![
        (
            Downlink::Console {
                text: b"hello\n".to_vec(),
            },
            json!({"kind": "console", "text": "hello\n"}),
        ),
        (
            Downlink::SupervisorState(SupervisorState(
                SupervisorState::IS_ARMED | SupervisorState::IS_FLYING,
            )),
            json!({"kind": "supervisor_state", "bitfield": 18, "flags": ["is_armed", "is_flying"]}),
        ),
        (
            Downlink::LogData(LogData {
                block_id: 1,
                timestamp_ms: 123456,
                data: vec![0x00, 0xAB],
            }),
            json!({"kind": "log_data", "block_id": 1, "timestamp_ms": 123456, "data_hex": "00ab"}),
        ),
        (
            Downlink::LogTocItemMissing,
            json!({"kind": "log_toc_item_missing"}),
        ),
    ]
}

#[test]
fn uplink_json_has_the_documented_fields_and_reads_back() {
    for (packet, expected) in uplinks() {
        assert_json_form(&packet, &expected, uplink_fields);
    }
}

#[test]
fn downlink_json_has_the_documented_fields_and_reads_back() {
    for (packet, expected) in downlinks() {
        assert_json_form(&packet, &expected, downlink_fields);
    }
}

#[test]
fn kind_names_in_json_are_the_kind_vocabulary() {
    for (packet, _) in uplinks() {
        assert_eq!(to_json(&packet)["kind"], packet.kind());
    }
    for (packet, _) in downlinks() {
        assert_eq!(to_json(&packet)["kind"], packet.kind());
    }
    assert_eq!(
        to_json(&UplinkKind::ExtPosePacked),
        json!("ext_pose_packed")
    );
    assert_eq!(
        serde_json::from_value::<DownlinkKind>(json!("arm_answer")).unwrap(),
        DownlinkKind::ArmAnswer
    );
}

#[test]
fn per_kind_reader_refuses_unknown_fields_even_for_unit_kinds() {
    let err = uplink_fields(&json!({"kind": "stop", "speed": 1})).unwrap_err();
    assert!(err.to_string().contains("`speed`"), "{err}");
    let err = uplink_fields(&json!({"kind": "hl_stop", "group_mask": 0, "x": 1})).unwrap_err();
    assert!(err.to_string().contains("`x`"), "{err}");
    let err = uplink_fields(&json!({"kind": "arm"})).unwrap_err();
    assert!(err.to_string().contains("`armed`"), "{err}");
}

#[test]
fn field_rules_are_checked_when_reading() {
    let set = |ty: &str, value: Value| {
        uplink_fields(
            &json!({"kind": "param_set_by_name", "group": "g", "name": "n",
                              "type": ty, "value": value}),
        )
    };
    assert!(set("uint8", json!(300))
        .unwrap_err()
        .to_string()
        .contains("`value`"));
    assert!(set("int8", json!(-129))
        .unwrap_err()
        .to_string()
        .contains("`value`"));
    assert!(set("bool", json!(1))
        .unwrap_err()
        .to_string()
        .contains("`type`"));
    assert!(set("fp16", json!(1.0))
        .unwrap_err()
        .to_string()
        .contains("`type`"));
    assert_eq!(
        set("int64", json!(-5)).unwrap(),
        Uplink::ParamSetByName(ParamSetByName {
            group: "g".into(),
            name: "n".into(),
            value: ParamValue::I64(-5),
        })
    );
    let state = json!({"kind": "supervisor_state", "bitfield": 2, "flags": ["is_flying"]});
    assert!(downlink_fields(&state)
        .unwrap_err()
        .to_string()
        .contains("`flags`"));
    let state = json!({"kind": "supervisor_state", "bitfield": 2});
    assert_eq!(
        downlink_fields(&state).unwrap(),
        Downlink::SupervisorState(SupervisorState(2))
    );
    let hex = json!({"kind": "log_data", "block_id": 1, "timestamp_ms": 0, "data_hex": "0g"});
    assert!(downlink_fields(&hex)
        .unwrap_err()
        .to_string()
        .contains("character 0"));
    let query = json!({"kind": "supervisor_query", "query": "is_happy"});
    assert!(uplink_fields(&query).is_err());
}
