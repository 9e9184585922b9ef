//! Station intents ⇄ CRTP radio bytes, through `firmware_protocol::wire` (the only codec).
//!
//! Contract: [`encode`] turns an [`Intent`] into radio bytes (header + payload) or an
//! `EmitError` (only for non-finite or out-of-range values; the safety layer clamps
//! setpoints before they get here, fixed-point fields saturate). [`decode_answer`] never
//! fails: bytes the codec refuses become [`Answer::Malformed`] with the codec's message
//! (which names the packet kind and byte offset).

use firmware_protocol::wire::{
    Arm, Downlink, EmitError, ExtPosePacked, FullState, GoTo, NotifySetpointStop, PackedPose,
    ParamSetByName, ParamValue, SupervisorQuery, TakeoffLand, Uplink,
};

use crate::station::intent::{Answer, Intent};
use crate::station::scheduler::PoseItem;

fn v3(v: &crate::model::Vec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn quat(q: &crate::model::Quat) -> [f32; 4] {
    let c = q.coords; // x, y, z, w
    [c.x as f32, c.y as f32, c.z as f32, c.w as f32]
}

/// The wire packet for an intent.
pub fn to_uplink(intent: &Intent) -> Uplink {
    match intent {
        Intent::VersionQuery => Uplink::ProtocolVersionQuery,
        Intent::ParamSetU8 { group, name, value } => Uplink::ParamSetByName(ParamSetByName {
            group: (*group).to_string(),
            name: (*name).to_string(),
            value: ParamValue::U8(*value),
        }),
        Intent::Arm(armed) => Uplink::Arm(Arm { armed: *armed }),
        Intent::EmergencyStop => Uplink::EmergencyStop,
        Intent::EstopKeepAlive => Uplink::EmergencyStopWatchdog,
        Intent::SupervisorQuery => Uplink::SupervisorQuery(SupervisorQuery::StateBitfield),
        Intent::StopSetpoint => Uplink::Stop,
        Intent::Takeoff {
            height,
            yaw,
            duration_s,
        } => Uplink::Takeoff(TakeoffLand {
            group_mask: 0,
            height: *height,
            yaw: *yaw,
            use_current_yaw: false,
            duration: *duration_s,
        }),
        Intent::Land {
            height,
            yaw,
            duration_s,
        } => Uplink::Land(TakeoffLand {
            group_mask: 0,
            height: *height,
            yaw: *yaw,
            use_current_yaw: false,
            duration: *duration_s,
        }),
        Intent::HlStop => Uplink::HlStop { group_mask: 0 },
        Intent::GoTo {
            position,
            yaw,
            duration_s,
            linear,
        } => Uplink::GoTo(GoTo {
            group_mask: 0,
            relative: false,
            linear: *linear,
            position: v3(position),
            yaw: *yaw,
            duration: *duration_s,
        }),
        Intent::NotifySetpointStop => {
            Uplink::NotifySetpointStop(NotifySetpointStop { remain_valid_ms: 0 })
        }
        Intent::FullState(sp) => Uplink::FullState(FullState {
            position: v3(&sp.position),
            velocity: v3(&sp.velocity),
            acceleration: v3(&sp.acceleration),
            quaternion: quat(&sp.orientation),
            angular_rate: v3(&sp.angular_rate),
        }),
        Intent::PackedPoses(items) => Uplink::ExtPosePacked(ExtPosePacked {
            items: items
                .iter()
                .map(|p| PackedPose {
                    id: p.id,
                    position: v3(&p.position),
                    quaternion: quat(&p.orientation),
                })
                .collect(),
        }),
        Intent::Poll => Uplink::Null,
        Intent::MemoryCount => Uplink::MemoryCountQuery,
        Intent::MemoryInfo { id } => Uplink::MemoryInfoQuery { memory_id: *id },
    }
}

/// Radio bytes of an intent.
pub fn encode(intent: &Intent) -> Result<Vec<u8>, EmitError> {
    to_uplink(intent).to_bytes()
}

/// The scheduler's pose encoder: one packed-external-pose packet for up to two poses.
/// A pose the codec refuses (non-finite; the tracker never passes one) yields a null packet.
pub fn encode_poses(items: &[PoseItem]) -> Vec<u8> {
    encode(&Intent::PackedPoses(items.to_vec())).unwrap_or_else(|_| vec![0xFF])
}

/// What a downlink packet says, in station vocabulary.
pub fn decode_answer(radio_bytes: &[u8]) -> Answer {
    match Downlink::parse(radio_bytes) {
        Ok(Downlink::ProtocolVersion(v)) => Answer::ProtocolVersion {
            version: u8::try_from(v.version).unwrap_or(u8::MAX),
        },
        Ok(Downlink::ParamSetByNameAnswer(a)) => Answer::ParamSet {
            group: a.group,
            name: a.name,
            error: a.error,
        },
        Ok(Downlink::ArmAnswer(a)) => Answer::Arm {
            success: a.success,
            armed: a.armed,
        },
        Ok(Downlink::HlAnswer(a)) => Answer::HighLevel {
            command: a.command,
            errno: a.errno,
        },
        Ok(Downlink::SupervisorState(s)) => Answer::Supervisor { bits: s.0 },
        Ok(Downlink::MemoryWriteAnswer(a)) if a.status != 0 => Answer::MemoryWriteRefused {
            memory_id: a.memory_id,
            address: a.address,
            status: a.status,
        },
        Ok(Downlink::MemoryCount { count }) => Answer::MemoryCount { count },
        Ok(Downlink::MemoryInfo(i)) => Answer::MemoryInfo {
            id: i.memory_id,
            memory_type: i.memory_type,
            size: i.size,
        },
        Ok(other) => Answer::Other {
            kind: downlink_kind(&other).to_string(),
        },
        Err(e) => Answer::Malformed {
            error: e.to_string(),
        },
    }
}

fn downlink_kind(d: &Downlink) -> &'static str {
    match d {
        Downlink::Null => "null",
        Downlink::Console { .. } => "console",
        Downlink::LogData(_) => "log_data",
        _ => "other",
    }
}

/// The short name of radio bytes (for recordings of raw packets).
pub fn uplink_kind(radio_bytes: &[u8]) -> &'static str {
    match Uplink::parse(radio_bytes) {
        Ok(u) => u.kind(),
        Err(_) => "malformed",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{FullStateSetpoint, Quat, Vec3};

    #[test]
    fn every_intent_encodes_and_parses_back_as_the_same_kind() {
        let intents = [
            Intent::VersionQuery,
            Intent::ParamSetU8 {
                group: "stabilizer",
                name: "estimator",
                value: 2,
            },
            Intent::Arm(true),
            Intent::EmergencyStop,
            Intent::EstopKeepAlive,
            Intent::SupervisorQuery,
            Intent::StopSetpoint,
            Intent::Takeoff {
                height: 1.0,
                yaw: 0.0,
                duration_s: 2.0,
            },
            Intent::Land {
                height: 0.0,
                yaw: 0.0,
                duration_s: 3.0,
            },
            Intent::HlStop,
            Intent::GoTo {
                position: Vec3::new(0.5, -1.0, 1.0),
                yaw: 0.0,
                duration_s: 0.3,
                linear: true,
            },
            Intent::NotifySetpointStop,
            Intent::FullState(FullStateSetpoint::hold(Vec3::new(1.0, -2.0, 1.0), 0.3)),
            Intent::PackedPoses(vec![
                PoseItem {
                    id: 1,
                    position: Vec3::new(0.5, 0.0, 1.0),
                    orientation: Quat::identity(),
                },
                PoseItem {
                    id: 2,
                    position: Vec3::new(-0.5, 0.0, 1.0),
                    orientation: Quat::identity(),
                },
            ]),
            Intent::Poll,
        ];
        for intent in &intents {
            let bytes = encode(intent).unwrap_or_else(|e| panic!("{intent:?}: {e}"));
            assert!(bytes.len() <= 31);
            let back = Uplink::parse(&bytes).unwrap_or_else(|e| panic!("{intent:?}: {e}"));
            assert_eq!(back.kind(), to_uplink(intent).kind(), "{intent:?}");
            // The station's name for the intent is the kind of the packet it becomes.
            assert_eq!(intent.kind(), back.packet_kind(), "{intent:?}");
            assert_eq!(back.to_bytes().unwrap(), bytes, "{intent:?}");
        }
        // The set-by-name example cflib's `param.set_value` produces.
        let b = encode(&intents[1]).unwrap();
        assert_eq!(b[0], 0x2F);
        assert_eq!(&b[1..], b"\x00stabilizer\x00estimator\x00\x08\x02");
    }

    #[test]
    fn nan_setpoint_is_an_error_not_a_panic() {
        let sp = FullStateSetpoint::hold(Vec3::new(f64::NAN, 0.0, 1.0), 0.0);
        assert!(encode(&Intent::FullState(sp)).is_err());
        assert_eq!(
            encode_poses(&[PoseItem {
                id: 1,
                position: Vec3::new(f64::NAN, 0.0, 0.0),
                orientation: Quat::identity()
            }]),
            vec![0xFF]
        );
    }

    #[test]
    fn answers_decode_and_garbage_is_malformed() {
        assert_eq!(
            decode_answer(&[0xDD, 0x00, 12, 0, 0, 0]),
            Answer::ProtocolVersion { version: 12 }
        );
        assert!(matches!(
            decode_answer(&[0x9D, 0x81]),
            Answer::Malformed { .. }
        ));
        assert!(matches!(decode_answer(&[]), Answer::Malformed { .. }));
        // Supervisor state bitfield (port 9 channel 0, query 0x0C, u16 LE).
        let locked = Downlink::SupervisorState(firmware_protocol::wire::SupervisorState(
            (1 << 6) | (1 << 1),
        ))
        .to_bytes()
        .unwrap();
        assert_eq!(decode_answer(&locked), Answer::Supervisor { bits: 0x42 });
        assert_eq!(decode_answer(&locked).motors_stopped(), Some(true));
        let flying = Answer::Supervisor {
            bits: (1 << 3) | (1 << 4),
        };
        assert_eq!(flying.motors_stopped(), Some(false));
        let ready = Answer::Supervisor { bits: 1 << 3 };
        assert_eq!(ready.motors_stopped(), Some(false), "can fly: may spin up");
        assert_eq!(Answer::Supervisor { bits: 0 }.motors_stopped(), Some(true));
        assert_eq!(
            Answer::Arm {
                success: true,
                armed: false
            }
            .motors_stopped(),
            None
        );
        let _ = firmware_protocol::wire::MAX_PACKET;
    }
}
