//! Every packet vector of `tests/data/crtp_vectors.json` (cflib 0.1.34 and firmware C
//! outputs) both ways: the typed value built from the
//! vector's inputs emits exactly the recorded radio bytes, and parsing those bytes gives
//! the inputs back within the wire's quantisation.
//!
//! Link-layer vectors (URIs, Crazyradio USB, safelink) are checked by the `link_*` tests;
//! they are listed here by name prefix so that a new packet vector cannot be skipped
//! silently.

use firmware_protocol::wire::quaternion;
use firmware_protocol::wire::{
    Arm, DefineTrajectory, Downlink, ExtPose, ExtPosePacked, ExtPosition, ExtPositionPacked,
    FullStateWire, GoTo, Hover, LogBlockVariables, LogStartBlockLegacy, LogType, LogVariable,
    Manual, NotifySetpointStop, PackedPose, PackedPosition, ParamRead, ParamSetByName, ParamType,
    ParamValue, ParamWrite, Position, Quantization, Rpyt, StartTrajectory, TakeoffLand, Uplink,
    UserNotification, VelocityWorld, ZDistance,
};
use serde_json::Value;

const LINK_LAYER_PREFIXES: &[&str] = &["uri_parse ", "crazyradio_", "safelink_"];

fn vectors() -> Vec<Value> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/crtp_vectors.json");
    let text = std::fs::read_to_string(path).expect("vectors file");
    match serde_json::from_str(&text).expect("vectors JSON") {
        Value::Array(v) => v,
        _ => panic!("vectors file is not an array"),
    }
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
        .collect()
}

fn f(v: &Value) -> f64 {
    v.as_f64().expect("number")
}

fn f3(v: &Value) -> [f64; 3] {
    [f(&v[0]), f(&v[1]), f(&v[2])]
}

fn f4(v: &Value) -> [f64; 4] {
    [f(&v[0]), f(&v[1]), f(&v[2]), f(&v[3])]
}

fn n32<const N: usize>(v: [f64; N]) -> [f32; N] {
    v.map(|x| x as f32)
}

fn rad(deg: f64) -> f32 {
    deg.to_radians() as f32
}

fn u8v(v: &Value) -> u8 {
    v.as_u64().expect("integer") as u8
}

fn close(a: f32, b: f64, tol: f64, what: &str, name: &str) {
    assert!(
        (f64::from(a) - b).abs() <= tol,
        "{name}: {what} decoded {a}, input {b} (tolerance {tol})"
    );
}

fn close3(a: [f32; 3], b: [f64; 3], tol: f64, what: &str, name: &str) {
    for i in 0..3 {
        close(a[i], b[i], tol, what, name);
    }
}

/// Same rotation within `tol` per component (q and -q are equal rotations).
fn same_rotation(a: [f32; 4], b: [f64; 4], tol: f64, name: &str) {
    let n = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    let b = b.map(|x| x / n);
    let plus = (0..4).all(|i| (f64::from(a[i]) - b[i]).abs() <= tol);
    let minus = (0..4).all(|i| (f64::from(a[i]) + b[i]).abs() <= tol);
    assert!(plus || minus, "{name}: quaternion {a:?} vs input {b:?}");
}

/// Quantisation of fixed-point fields: cflib truncates, so up to 1 unit (1e-3) off.
const MILLI: f64 = 1.0e-3 + 1e-9;
/// One compressed-quaternion LSB is about 0.0014 per component; the recovered largest
/// component can be off by a bit more.
const QUAT: f64 = 3.0e-3;
/// Relative precision of f32 values carried as-is.
const F32: f64 = 1e-6;

/// Builds the typed packet for a vector, or `None` for link-layer vectors.
fn typed(v: &Value) -> Option<Uplink> {
    let name = v["name"].as_str().unwrap();
    let method = v["method"].as_str().unwrap_or("");
    let i = &v["inputs"];
    let radio = v["radio_bytes_hex"].as_str().unwrap_or("");
    Some(match method {
        "Commander.send_position_setpoint" => Uplink::Position(Position {
            position: [f(&i["x"]) as f32, f(&i["y"]) as f32, f(&i["z"]) as f32],
            yaw: rad(f(&i["yaw"])),
        }),
        "Commander.send_velocity_world_setpoint" => {
            let vw = VelocityWorld {
                velocity: [f(&i["vx"]) as f32, f(&i["vy"]) as f32, f(&i["vz"]) as f32],
                yaw_rate: rad(f(&i["yawrate"])),
            };
            if name.contains("legacy") {
                Uplink::VelocityWorldLegacy(vw)
            } else {
                Uplink::VelocityWorld(vw)
            }
        }
        "Commander.send_hover_setpoint" => Uplink::Hover(Hover {
            velocity: [f(&i["vx"]) as f32, f(&i["vy"]) as f32],
            yaw_rate: rad(f(&i["yawrate"])),
            z_distance: f(&i["zdistance"]) as f32,
        }),
        "Commander.send_zdistance_setpoint" => Uplink::ZDistance(ZDistance {
            roll: rad(f(&i["roll"])),
            pitch: rad(f(&i["pitch"])),
            yaw_rate: rad(f(&i["yawrate"])),
            z_distance: f(&i["zdistance"]) as f32,
        }),
        "Commander.send_stop_setpoint" => Uplink::Stop,
        "Commander.send_notify_setpoint_stop" => {
            Uplink::NotifySetpointStop(NotifySetpointStop { remain_valid_ms: 0 })
        }
        // cflib negates pitch before packing; the typed value is what the firmware reads.
        "Commander.send_setpoint" => Uplink::Rpyt(Rpyt {
            roll: rad(f(&i["roll"])),
            pitch: rad(-f(&i["pitch"])),
            yaw_rate: rad(f(&i["yawrate"])),
            thrust: i["thrust"].as_u64().unwrap() as u16,
        }),
        // cflib maps thrust percentage p to 10001 + p/100 · (60000 − 10001), truncated,
        // and negates pitch as for RPYT (0.0 becomes -0.0 on the wire).
        "Commander.send_setpoint_manual" => Uplink::Manual(Manual {
            roll: rad(f(&i["roll"])),
            pitch: rad(-f(&i["pitch"])),
            yaw_rate: rad(f(&i["yawrate"])),
            thrust: (10001.0 + f(&i["thrust_percentage"]) / 100.0 * 49999.0) as u16,
            rate_mode: i["rate"].as_bool().unwrap(),
        }),
        "Localization.send_extpos" => Uplink::ExtPosition(ExtPosition {
            position: n32(f3(&i["pos"])),
        }),
        "Localization.send_extpose" => Uplink::ExtPose(ExtPose {
            position: n32(f3(&i["pos"])),
            quaternion: n32(f4(&i["quat_xyzw"])),
        }),
        "Localization.send_emergency_stop" | "Supervisor.send_emergency_stop" => {
            if radio.starts_with("6d") {
                Uplink::EmergencyStopLegacy
            } else {
                Uplink::EmergencyStop
            }
        }
        "Localization.send_emergency_stop_watchdog" => {
            if radio.starts_with("6d") {
                Uplink::EmergencyStopWatchdogLegacy
            } else {
                Uplink::EmergencyStopWatchdog
            }
        }
        "Supervisor.send_arming_request" => {
            let arm = Arm {
                armed: i["do_arm"].as_bool().unwrap(),
            };
            if radio.starts_with("dc") {
                Uplink::PlatformArm(arm)
            } else {
                Uplink::Arm(arm)
            }
        }
        "Supervisor.send_crash_recovery_request" => Uplink::Recover,
        "HighLevelCommander.takeoff" | "HighLevelCommander.land" => {
            let tl = TakeoffLand {
                group_mask: u8v(&i["group_mask"]),
                height: f(&i["absolute_height_m"]) as f32,
                yaw: f(&i["yaw"]) as f32,
                use_current_yaw: false,
                duration: f(&i["duration_s"]) as f32,
            };
            if method.ends_with("takeoff") {
                Uplink::Takeoff(tl)
            } else {
                Uplink::Land(tl)
            }
        }
        "HighLevelCommander.stop" => Uplink::HlStop {
            group_mask: u8v(&i["group_mask"]),
        },
        "HighLevelCommander.go_to" => {
            let g = GoTo {
                group_mask: i.get("group_mask").map(u8v).unwrap_or(0),
                relative: i.get("relative").and_then(Value::as_bool).unwrap_or(false),
                linear: i.get("linear").and_then(Value::as_bool).unwrap_or(false),
                position: [f(&i["x"]) as f32, f(&i["y"]) as f32, f(&i["z"]) as f32],
                yaw: f(&i["yaw"]) as f32,
                duration: f(&i["duration_s"]) as f32,
            };
            if name.contains("v1") {
                Uplink::GoToLegacy(g)
            } else {
                Uplink::GoTo(g)
            }
        }
        "HighLevelCommander.start_trajectory" => Uplink::StartTrajectory(StartTrajectory {
            group_mask: u8v(&i["group_mask"]),
            relative_position: i["relative_position"].as_bool().unwrap(),
            relative_yaw: i["relative_yaw"].as_bool().unwrap(),
            reversed: i["reversed"].as_bool().unwrap(),
            trajectory_id: u8v(&i["trajectory_id"]),
            time_scale: f(&i["time_scale"]) as f32,
        }),
        "HighLevelCommander.set_group_mask" => Uplink::SetGroupMask {
            group_mask: u8v(&i["group_mask"]),
        },
        // cflib defines from trajectory memory (location 1) as poly4d (type 0).
        "HighLevelCommander.define_trajectory" => Uplink::DefineTrajectory(DefineTrajectory {
            trajectory_id: u8v(&i["trajectory_id"]),
            location: 1,
            trajectory_type: 0,
            offset: i["offset"].as_u64().unwrap() as u32,
            n_pieces: u8v(&i["n_pieces"]),
        }),
        "Param.set_value_raw" => {
            let (group, pname) = i["complete_name"]
                .as_str()
                .unwrap()
                .split_once('.')
                .unwrap();
            Uplink::ParamSetByName(ParamSetByName {
                group: group.into(),
                name: pname.into(),
                value: param_value(&i["type"], &i["value"]),
            })
        }
        "Param.set_value" => Uplink::ParamWrite(ParamWrite::new(
            i["toc_id"].as_u64().unwrap() as u16,
            &param_value(&i["toc_type"], &i["value"]),
        )),
        "TocFetcher.start" => {
            assert_eq!(i["port"], 2);
            Uplink::ParamTocInfoRequest
        }
        "TocFetcher._request_toc_element" => Uplink::ParamTocItemRequest {
            id: i["index"].as_u64().unwrap() as u16,
        },
        "_ParamUpdater.request_param_update" => Uplink::ParamRead(ParamRead {
            id: i["var_id"].as_u64().unwrap() as u16,
        }),
        "LogConfig.create" => Uplink::LogCreateBlock(LogBlockVariables {
            block_id: u8v(&i["block_id"]),
            variables: i["variables"]
                .as_array()
                .unwrap()
                .iter()
                .map(|var| {
                    let ty = var[1].as_str().unwrap().trim_end_matches("_t");
                    LogVariable::toc(
                        var[2].as_u64().unwrap() as u16,
                        LogType::from_name(ty).unwrap(),
                    )
                })
                .collect(),
        }),
        "LogConfig.start" => Uplink::LogStartBlockLegacy(LogStartBlockLegacy {
            block_id: u8v(&i["block_id"]),
            period_10ms: (i["period_in_ms"].as_u64().unwrap() / 10) as u8,
        }),
        "PlatformService._request_protocol_version" => Uplink::LinkSourceRequest,
        "PlatformService._crt_service_callback" => Uplink::ProtocolVersionQuery,
        "PlatformService.send_user_notification" => Uplink::UserNotification(UserNotification {
            success: i["success"].as_bool().unwrap(),
        }),
        m if m.starts_with("derived: port 6 ch 1 type 9") => Uplink::ExtPosePacked(ExtPosePacked {
            items: i["items"]
                .as_array()
                .unwrap()
                .iter()
                .map(|it| PackedPose {
                    id: u8v(&it["id"]),
                    position: n32(f3(&it["pos"])),
                    quaternion: n32(f4(&it["quat_xyzw"])),
                })
                .collect(),
        }),
        m if m.starts_with("derived: port 6 ch 2") => {
            Uplink::ExtPositionPacked(ExtPositionPacked {
                items: i["items"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|it| PackedPosition {
                        id: u8v(&it["id"]),
                        position: n32(f3(&it["pos"])),
                    })
                    .collect(),
            })
        }
        _ => return None,
    })
}

fn param_value(ty: &Value, value: &Value) -> ParamValue {
    let code = u8::from_str_radix(ty.as_str().unwrap().trim_start_matches("0x"), 16).unwrap();
    match ParamType::from_code(code) {
        ParamType::U8 => ParamValue::U8(value.as_u64().unwrap() as u8),
        ParamType::F32 => ParamValue::F32(f(value) as f32),
        other => panic!("vector uses param type {other:?}"),
    }
}

/// Compares a decoded packet with the vector's inputs within quantisation.
fn check_decoded(name: &str, v: &Value, decoded: &Uplink, expected: &Uplink) {
    let i = &v["inputs"];
    match (decoded, expected) {
        (Uplink::FullState(_), _) => unreachable!("full state is checked separately"),
        (Uplink::ExtPosePacked(d), Uplink::ExtPosePacked(e)) => {
            assert_eq!(d.items.len(), e.items.len(), "{name}");
            for (a, b) in d.items.iter().zip(&e.items) {
                assert_eq!(a.id, b.id, "{name}");
                close3(
                    a.position,
                    b.position.map(f64::from),
                    5e-4 + 1e-6,
                    "position",
                    name,
                );
                same_rotation(a.quaternion, b.quaternion.map(f64::from), QUAT, name);
            }
        }
        (Uplink::ExtPositionPacked(d), Uplink::ExtPositionPacked(e)) => {
            assert_eq!(d.items.len(), e.items.len(), "{name}");
            for (a, b) in d.items.iter().zip(&e.items) {
                assert_eq!(a.id, b.id, "{name}");
                close3(
                    a.position,
                    b.position.map(f64::from),
                    5e-4 + 1e-6,
                    "position",
                    name,
                );
            }
        }
        (Uplink::Position(d), _) => {
            close3(
                d.position,
                [f(&i["x"]), f(&i["y"]), f(&i["z"])],
                F32,
                "position",
                name,
            );
            close(d.yaw.to_degrees(), f(&i["yaw"]), 1e-4, "yaw", name);
        }
        // Values carried as f32 (or exactly) come back equal to the typed input.
        _ => assert_eq!(decoded, expected, "{name}"),
    }
}

fn check_full_state(name: &str, v: &Value) {
    let i = &v["inputs"];
    let rates = [f(&i["rollrate"]), f(&i["pitchrate"]), f(&i["yawrate"])];
    let wire = FullStateWire::from_si_f64(
        f3(&i["pos"]),
        f3(&i["vel"]),
        f3(&i["acc"]),
        f4(&i["orientation"]),
        rates,
        Quantization::CflibCompatible,
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"));
    let expected = hex(v["radio_bytes_hex"].as_str().unwrap());
    let mut buf = [0u8; 31];
    let n = wire.emit(&mut buf).unwrap();
    assert_eq!(&buf[..n], &expected[..], "{name}: cflib-compatible bytes");

    let Uplink::FullState(fs) = Uplink::parse(&expected).unwrap() else {
        panic!("{name}: not decoded as full state");
    };
    close3(fs.position, f3(&i["pos"]), MILLI, "position", name);
    close3(fs.velocity, f3(&i["vel"]), MILLI, "velocity", name);
    close3(fs.acceleration, f3(&i["acc"]), MILLI, "acceleration", name);
    close3(fs.angular_rate, rates, MILLI, "angular_rate", name);
    same_rotation(fs.quaternion, f4(&i["orientation"]), QUAT, name);

    // The default (round, saturate, f32) encoding of the same inputs stays within half a
    // unit and decodes to the same rotation.
    let typed = Uplink::FullState(firmware_protocol::wire::FullState {
        position: n32(f3(&i["pos"])),
        velocity: n32(f3(&i["vel"])),
        acceleration: n32(f3(&i["acc"])),
        quaternion: n32(f4(&i["orientation"])),
        angular_rate: n32(rates),
    });
    let Uplink::FullState(rs) = Uplink::parse(&typed.to_bytes().unwrap()).unwrap() else {
        panic!("{name}: default encoding not a full state");
    };
    close3(
        rs.position,
        f3(&i["pos"]),
        5e-4 + 1e-6,
        "position (rounded)",
        name,
    );
    close3(
        rs.angular_rate,
        rates,
        5e-4 + 1e-6,
        "angular_rate (rounded)",
        name,
    );
    same_rotation(rs.quaternion, f4(&i["orientation"]), QUAT, name);
}

fn check_quaternion(name: &str, v: &Value) {
    let q = f4(&v["inputs"]["quat_xyzw"]);
    let parse_u32 =
        |s: &Value| u32::from_str_radix(s.as_str().unwrap().trim_start_matches("0x"), 16).unwrap();
    let cflib = parse_u32(&v["compressed_u32"]);
    let firmware = parse_u32(&v["firmware_c_compressed_u32"]);
    assert_eq!(
        quaternion::compress_f64(q),
        Some(cflib),
        "{name}: cflib (f64)"
    );
    // f32 arithmetic is the firmware's; where the firmware skips normalisation (the
    // unnormalised vector) this codec normalises and so agrees with cflib instead.
    let expected_f32 = if name.contains("unnormalized") {
        cflib
    } else {
        firmware
    };
    assert_eq!(
        quaternion::compress(n32(q)),
        Some(expected_f32),
        "{name}: firmware (f32)"
    );
    assert_eq!(
        v["compressed_le_bytes"].as_str().unwrap(),
        cflib
            .to_le_bytes()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect::<String>()
    );
    let fw_decoded = v["firmware_c_decompressed_xyzw"].as_array().unwrap();
    let ours = quaternion::decompress(firmware);
    for k in 0..4 {
        close(
            ours[k],
            f(&fw_decoded[k]),
            1e-6,
            "decompressed component",
            name,
        );
    }
}

#[test]
fn every_vector_both_ways() {
    let mut checked = 0;
    for v in vectors().iter().skip(1) {
        let name = v["name"].as_str().unwrap();
        let method = v["method"].as_str().unwrap_or("");
        if LINK_LAYER_PREFIXES.iter().any(|p| name.starts_with(p)) {
            continue;
        }
        if name.starts_with("quatcompress_") {
            check_quaternion(name, v);
        } else if name == "null_packet" {
            assert_eq!(Uplink::parse(&[0xFF]).unwrap(), Uplink::Null);
            assert_eq!(Uplink::Null.to_bytes().unwrap(), vec![0xFF]);
            assert_eq!(Downlink::parse(&[0xF7]).unwrap(), Downlink::Null);
        } else if name == "full_state_overflow_behaviour" {
            let e = FullStateWire::from_si_f64(
                f3(&v["inputs"]["pos"]),
                [0.0; 3],
                [0.0; 3],
                [0.0, 0.0, 0.0, 1.0],
                [0.0; 3],
                Quantization::CflibCompatible,
            );
            assert!(e.is_err(), "{name}: cflib mode must refuse 32.768 m");
            let s = FullStateWire::from_si_f64(
                f3(&v["inputs"]["pos"]),
                [0.0; 3],
                [0.0; 3],
                [0.0, 0.0, 0.0, 1.0],
                [0.0; 3],
                Quantization::RoundSaturate,
            )
            .unwrap();
            assert_eq!(s.position_mm, [i16::MAX, 0, 0], "{name}: saturation");
        } else if method == "Commander.send_full_state_setpoint" {
            check_full_state(name, v);
        } else {
            let typed = typed(v).unwrap_or_else(|| panic!("vector {name} ({method}) not covered"));
            let expected = hex(v["radio_bytes_hex"].as_str().unwrap());
            assert_eq!(typed.to_bytes().unwrap(), expected, "{name}: encode");
            assert_eq!(
                (typed.port(), typed.channel()),
                (
                    v["port"].as_u64().unwrap() as u8,
                    v["channel"].as_u64().unwrap() as u8
                ),
                "{name}: port/channel"
            );
            let decoded = Uplink::parse(&expected).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(decoded.kind(), typed.kind(), "{name}: kind");
            check_decoded(name, v, &decoded, &typed);
        }
        checked += 1;
    }
    assert!(checked >= 60, "only {checked} vectors checked");
}

/// A log data packet: `5E | 01 40E201 0000803F 000000C0 0000003F 930F`.
#[test]
fn log_data_decode_example() {
    let bytes = hex("5e0140e2010000803f000000c00000003f930f");
    let Downlink::LogData(d) = Downlink::parse(&bytes).unwrap() else {
        panic!("not log data")
    };
    assert_eq!((d.block_id, d.timestamp_ms), (1, 123_456));
    let layout = [LogType::Float, LogType::Float, LogType::Float, LogType::U16];
    let values: Vec<f64> = d
        .decode(&layout)
        .unwrap()
        .iter()
        .map(|v| v.as_f64())
        .collect();
    assert_eq!(values, vec![1.0, -2.0, 0.5, 3987.0]);
    // A layout that asks for more bytes than the packet has names the offset.
    let err = d.decode(&[LogType::Float; 5]).unwrap_err();
    assert_eq!(err.offset(), bytes.len());
    assert_eq!(d.decode(&layout[..3]).unwrap_err().offset(), 17);
}
