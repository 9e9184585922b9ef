//! `flockd crtp` through the built binary: the main packet kinds go JSON → hex →
//! JSON → hex, the decoded JSON matches the input within the wire's quantisation, and bad
//! input exits with status 2 and one line naming the byte offset or JSON field.

use serde_json::Value;

fn flockd(args: &[&str]) -> (i32, String, String) {
    let out = crate::common::bin::flockd()
        .args(args)
        .output()
        .expect("run flockd");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).trim().to_string(),
        String::from_utf8_lossy(&out.stderr).trim().to_string(),
    )
}

fn encode(json: &str) -> String {
    let (code, out, err) = flockd(&["crtp", "encode", json]);
    assert_eq!(code, 0, "encode {json}: {err}");
    assert!(
        !out.is_empty()
            && out
                .chars()
                .all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase()),
        "not lowercase hex: {out}"
    );
    out
}

fn decode(hex: &str) -> Value {
    let (code, out, err) = flockd(&["crtp", "decode", hex]);
    assert_eq!(code, 0, "decode {hex}: {err}");
    serde_json::from_str(&out).expect("decode prints one JSON object")
}

/// Numbers equal within `tol`, everything else exactly; `port`/`channel` only in `decoded`.
fn matches(input: &Value, decoded: &Value, tol: f64, path: &str) {
    match (input, decoded) {
        (Value::Number(a), Value::Number(b)) => {
            let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
            assert!((a - b).abs() <= tol, "{path}: input {a}, decoded {b}");
        }
        (Value::Array(a), Value::Array(b)) => {
            assert_eq!(a.len(), b.len(), "{path}: length");
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                matches(x, y, tol, &format!("{path}[{i}]"));
            }
        }
        (Value::Object(a), Value::Object(b)) => {
            for (k, v) in a {
                let d = b
                    .get(k)
                    .unwrap_or_else(|| panic!("{path}.{k} missing in {decoded}"));
                matches(v, d, tol, &format!("{path}.{k}"));
            }
        }
        _ => assert_eq!(input, decoded, "{path}"),
    }
}

/// (JSON input, expected port, channel, tolerance)
const KINDS: &[(&str, u64, u64, f64)] = &[
    (
        r#"{"kind":"full_state","position":[1.0,-2.0,0.75],"velocity":[0.5,0,-0.1],"acceleration":[0,0,-9.81],"quaternion":[0,0,0.38268343,0.9238795],"angular_rate":[0.1,-0.2,1.5]}"#,
        7,
        0,
        0.002,
    ),
    (
        r#"{"kind":"position","position":[-1.25,2.5,1.0],"yaw":-1.5707964}"#,
        7,
        0,
        1e-6,
    ),
    (
        r#"{"kind":"velocity_world","velocity":[0.5,0,0],"yaw_rate":0.25}"#,
        7,
        0,
        1e-6,
    ),
    (r#"{"kind":"stop"}"#, 7, 0, 0.0),
    (
        r#"{"kind":"notify_setpoint_stop","remain_valid_ms":100}"#,
        7,
        1,
        0.0,
    ),
    (
        r#"{"kind":"ext_position","position":[-1.5,2.25,-0.125]}"#,
        6,
        0,
        0.0,
    ),
    (
        r#"{"kind":"ext_pose","position":[1,-1,0.5],"quaternion":[0,0,0.70710677,0.70710677]}"#,
        6,
        1,
        0.0,
    ),
    (
        r#"{"kind":"ext_pose_packed","items":[{"id":1,"position":[0.5,-0.25,1.0],"quaternion":[0,0,0,1]},{"id":10,"position":[-1.2,2.0,0.3],"quaternion":[0,0,0.70710677,0.70710677]}]}"#,
        6,
        1,
        0.002,
    ),
    (
        r#"{"kind":"ext_position_packed","items":[{"id":1,"position":[0.5,-0.25,1]},{"id":2,"position":[1,1,0.2]},{"id":3,"position":[-0.75,0,0.05]},{"id":4,"position":[32.767,-32.768,0]}]}"#,
        6,
        2,
        0.0006,
    ),
    (r#"{"kind":"emergency_stop"}"#, 9, 1, 0.0),
    (r#"{"kind":"emergency_stop_watchdog"}"#, 9, 1, 0.0),
    (r#"{"kind":"arm","armed":true}"#, 9, 1, 0.0),
    (r#"{"kind":"arm","armed":false}"#, 9, 1, 0.0),
    (
        r#"{"kind":"takeoff","group_mask":0,"height":0.5,"yaw":0,"use_current_yaw":true,"duration":2}"#,
        8,
        0,
        0.0,
    ),
    (
        r#"{"kind":"land","group_mask":3,"height":0,"yaw":1.5,"use_current_yaw":false,"duration":3}"#,
        8,
        0,
        0.0,
    ),
    (r#"{"kind":"hl_stop","group_mask":0}"#, 8, 0, 0.0),
    (
        r#"{"kind":"go_to","group_mask":0,"relative":false,"linear":true,"position":[1,-0.5,1.2],"yaw":1.5707963,"duration":4}"#,
        8,
        0,
        0.0,
    ),
    (
        r#"{"kind":"param_set_by_name","group":"stabilizer","name":"estimator","type":"uint8","value":2}"#,
        2,
        3,
        0.0,
    ),
    (
        r#"{"kind":"param_set_by_name","group":"g","name":"i8","type":"int8","value":-7}"#,
        2,
        3,
        0.0,
    ),
    (
        r#"{"kind":"param_set_by_name","group":"g","name":"u16","type":"uint16","value":65535}"#,
        2,
        3,
        0.0,
    ),
    (
        r#"{"kind":"param_set_by_name","group":"g","name":"i16","type":"int16","value":-32768}"#,
        2,
        3,
        0.0,
    ),
    (
        r#"{"kind":"param_set_by_name","group":"g","name":"u32","type":"uint32","value":4000000000}"#,
        2,
        3,
        0.0,
    ),
    (
        r#"{"kind":"param_set_by_name","group":"g","name":"i32","type":"int32","value":-2000000000}"#,
        2,
        3,
        0.0,
    ),
    (
        r#"{"kind":"param_set_by_name","group":"locSrv","name":"extQuatStdDev","type":"float","value":0.05}"#,
        2,
        3,
        0.0,
    ),
];

#[test]
fn main_kinds_round_trip_through_the_binary() {
    for &(json, port, channel, tol) in KINDS {
        let input: Value = serde_json::from_str(json).unwrap();
        let hex = encode(json);
        let decoded = decode(&hex);
        assert_eq!(decoded["kind"], input["kind"], "{json}");
        assert_eq!(decoded["port"], port, "{json}");
        assert_eq!(decoded["channel"], channel, "{json}");
        matches(&input, &decoded, tol, input["kind"].as_str().unwrap());
        // The decoded JSON (with port and channel) encodes to the same bytes.
        assert_eq!(encode(&decoded.to_string()), hex, "{json}");
    }
}

#[test]
fn golden_bytes_from_the_vectors() {
    assert_eq!(
        encode(
            r#"{"kind":"takeoff","group_mask":0,"height":0.5,"yaw":0,"use_current_yaw":false,"duration":2}"#
        ),
        "8c07000000003f000000000000000040"
    );
    assert_eq!(
        encode(
            r#"{"kind":"param_set_by_name","group":"stabilizer","name":"estimator","type":"uint8","value":2}"#
        ),
        "2f0073746162696c697a657200657374696d61746f72000802"
    );
    assert_eq!(encode(r#"{"kind":"emergency_stop"}"#), "9d03");
    assert_eq!(encode(r#"{"kind":"stop"}"#), "7c00");
    let fs = decode("7c0624fa36f7f401d4fec8009cff18fcf401aed9000000c09cffc800d4fe");
    assert_eq!(fs["position"], serde_json::json!([-1.5, -2.25, 0.5]));
    assert_eq!(fs["acceleration"], serde_json::json!([-1.0, 0.5, -9.81]));
    assert_eq!(fs["angular_rate"], serde_json::json!([-0.1, 0.2, -0.3]));
}

#[test]
fn downlink_decode_and_encode() {
    let (code, out, err) = flockd(&["crtp", "decode", "--downlink", "9d810101"]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["kind"], "arm_answer");
    assert_eq!(v["armed"], true);
    let (code, out, _) = flockd(&["crtp", "encode", "--downlink", &out]);
    assert_eq!((code, out.as_str()), (0, "9d810101"));
    let (code, out, err) = flockd(&[
        "crtp",
        "decode",
        "--downlink",
        "5e0140e2010000803f000000c00000003f930f",
        "--layout",
        "float,float,float,uint16",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["timestamp_ms"], 123456);
    assert_eq!(v["values"], serde_json::json!([1.0, -2.0, 0.5, 3987]));
}

fn assert_bad(args: &[&str], must_mention: &str) {
    let (code, out, err) = flockd(args);
    assert_eq!(code, 2, "{args:?}: stdout {out:?} stderr {err:?}");
    assert!(out.is_empty(), "{args:?} printed {out}");
    assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
    assert!(
        err.contains(must_mention),
        "{args:?}: {err:?} lacks {must_mention:?}"
    );
}

#[test]
fn bad_input_exits_2_naming_offset_or_field() {
    assert_bad(&["crtp", "decode", "7c06"], "offset 2");
    assert_bad(&["crtp", "decode", "7c0000"], "offset 2");
    assert_bad(&["crtp", "decode", "7c63"], "offset 1");
    assert_bad(&["crtp", "decode", "4f00"], "offset 0");
    assert_bad(&["crtp", "decode", "4c00"], "offset 1");
    assert_bad(&["crtp", "decode", "7c0"], "byte 1");
    assert_bad(&["crtp", "decode", "zz"], "character 0");
    assert_bad(&["crtp", "decode", "--downlink", "9d8101"], "offset 3");
    assert_bad(&["crtp", "encode", "{"], "invalid JSON");
    assert_bad(&["crtp", "encode", r#"{"kind":"warp"}"#], "`kind`");
    assert_bad(
        &["crtp", "encode", r#"{"kind":"position","yaw":0}"#],
        "`position`",
    );
    assert_bad(
        &[
            "crtp",
            "encode",
            r#"{"kind":"position","position":[0,0,"x"],"yaw":0}"#,
        ],
        "`position[2]`",
    );
    assert_bad(
        &["crtp", "encode", r#"{"kind":"arm","armed":1}"#],
        "`armed`",
    );
    assert_bad(
        &["crtp", "encode", r#"{"kind":"stop","speed":1}"#],
        "`speed`",
    );
    assert_bad(
        &[
            "crtp",
            "encode",
            r#"{"kind":"takeoff","group_mask":256,"height":0.5,"yaw":0,"use_current_yaw":false,"duration":2}"#,
        ],
        "`group_mask`",
    );
    assert_bad(
        &[
            "crtp",
            "encode",
            r#"{"kind":"param_set_by_name","group":"g","name":"n","type":"uint8","value":300}"#,
        ],
        "`value`",
    );
    assert_bad(
        &[
            "crtp",
            "encode",
            r#"{"kind":"param_set_by_name","group":"g","name":"n","type":"bool","value":1}"#,
        ],
        "`type`",
    );
    assert_bad(
        &[
            "crtp",
            "encode",
            r#"{"kind":"ext_position_packed","items":[{"id":1,"position":[0,0,0]},{"id":2,"position":[0,0,0]},{"id":3,"position":[0,0,0]},{"id":4,"position":[0,0,0]},{"id":5,"position":[0,0,0]}]}"#,
        ],
        "`items`",
    );
    assert_bad(
        &[
            "crtp",
            "encode",
            r#"{"kind":"ext_pose_packed","items":[{"id":1,"position":[0,0,0],"quaternion":[0,0,0,0]}]}"#,
        ],
        "quaternion",
    );
    assert_bad(&["crtp", "encode", r#"{"kind":"stop","port":8}"#], "`port`");
}
