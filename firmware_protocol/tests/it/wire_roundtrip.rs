//! Property tests of the typed wire API: every packet kind survives emit → parse within
//! its wire quantisation; `emit` never writes past the packet and refuses small buffers
//! without touching them; `parse` never panics and reports offsets inside the input.

use firmware_protocol::wire::*;
use proptest::prelude::*;
use proptest::strategy::{BoxedStrategy, Union};

fn f() -> impl Strategy<Value = f32> + Clone {
    -1000.0f32..1000.0
}
fn metres() -> impl Strategy<Value = f32> + Clone {
    // Beyond ±32.767 to exercise saturation of the fixed-point fields.
    -40.0f32..40.0
}
fn angle() -> impl Strategy<Value = f32> + Clone {
    -10.0f32..10.0
}
fn v3(s: impl Strategy<Value = f32> + Clone) -> impl Strategy<Value = [f32; 3]> {
    [s.clone(), s.clone(), s]
}
fn quat() -> impl Strategy<Value = [f32; 4]> {
    [-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0].prop_filter("non-degenerate", |q| {
        q.iter().map(|c| c * c).sum::<f32>() > 0.01
    })
}
fn name() -> impl Strategy<Value = String> {
    "[a-zA-Z][a-zA-Z0-9_]{0,8}"
}

fn uplinks() -> BoxedStrategy<Uplink> {
    let takeoff =
        (any::<u8>(), f(), angle(), any::<bool>(), f()).prop_map(|(m, h, y, u, d)| TakeoffLand {
            group_mask: m,
            height: h,
            yaw: y,
            use_current_yaw: u,
            duration: d,
        });
    let go_to = (
        any::<u8>(),
        any::<bool>(),
        any::<bool>(),
        v3(f()),
        angle(),
        f(),
    )
        .prop_map(|(m, r, l, p, y, d)| GoTo {
            group_mask: m,
            relative: r,
            linear: l,
            position: p,
            yaw: y,
            duration: d,
        })
        .boxed();
    let param_value = prop_oneof![
        any::<u8>().prop_map(ParamValue::U8),
        any::<i8>().prop_map(ParamValue::I8),
        any::<u16>().prop_map(ParamValue::U16),
        any::<i16>().prop_map(ParamValue::I16),
        any::<u32>().prop_map(ParamValue::U32),
        any::<i32>().prop_map(ParamValue::I32),
        f().prop_map(ParamValue::F32),
    ];
    let log_type = prop_oneof![
        Just(LogType::U8),
        Just(LogType::U16),
        Just(LogType::U32),
        Just(LogType::I8),
        Just(LogType::I16),
        Just(LogType::I32),
        Just(LogType::Float),
        Just(LogType::Fp16),
    ];
    let block = (
        any::<u8>(),
        prop::collection::vec((0u16..0xFFFF, log_type.clone(), log_type), 0..=9),
    )
        .prop_map(|(id, vars)| LogBlockVariables {
            block_id: id,
            variables: vars
                .into_iter()
                .map(|(toc_id, fetch, storage)| LogVariable {
                    toc_id,
                    fetch,
                    storage,
                })
                .collect(),
        });
    let arms: Vec<BoxedStrategy<Uplink>> = vec![
        Just(Uplink::Null).boxed(),
        Just(Uplink::Stop).boxed(),
        (v3(f()), angle())
            .prop_map(|(v, r)| {
                Uplink::VelocityWorld(VelocityWorld {
                    velocity: v,
                    yaw_rate: r,
                })
            })
            .boxed(),
        (v3(f()), angle())
            .prop_map(|(v, r)| {
                Uplink::VelocityWorldLegacy(VelocityWorld {
                    velocity: v,
                    yaw_rate: r,
                })
            })
            .boxed(),
        (angle(), angle(), angle(), f())
            .prop_map(|(r, p, y, z)| {
                Uplink::ZDistance(ZDistance {
                    roll: r,
                    pitch: p,
                    yaw_rate: y,
                    z_distance: z,
                })
            })
            .boxed(),
        ([f(), f()], angle(), f())
            .prop_map(|(v, y, z)| {
                Uplink::Hover(Hover {
                    velocity: v,
                    yaw_rate: y,
                    z_distance: z,
                })
            })
            .boxed(),
        (
            v3(metres()),
            v3(metres()),
            v3(metres()),
            quat(),
            v3(metres()),
        )
            .prop_map(|(p, v, a, q, w)| {
                Uplink::FullState(FullState {
                    position: p,
                    velocity: v,
                    acceleration: a,
                    quaternion: q,
                    angular_rate: w,
                })
            })
            .boxed(),
        (v3(f()), angle())
            .prop_map(|(p, y)| {
                Uplink::Position(Position {
                    position: p,
                    yaw: y,
                })
            })
            .boxed(),
        (angle(), angle(), angle(), any::<u16>(), any::<bool>())
            .prop_map(|(r, p, y, t, m)| {
                Uplink::Manual(Manual {
                    roll: r,
                    pitch: p,
                    yaw_rate: y,
                    thrust: t,
                    rate_mode: m,
                })
            })
            .boxed(),
        (angle(), angle(), angle(), any::<u16>())
            .prop_map(|(r, p, y, t)| {
                Uplink::Rpyt(Rpyt {
                    roll: r,
                    pitch: p,
                    yaw_rate: y,
                    thrust: t,
                })
            })
            .boxed(),
        any::<u32>()
            .prop_map(|ms| {
                Uplink::NotifySetpointStop(NotifySetpointStop {
                    remain_valid_ms: ms,
                })
            })
            .boxed(),
        v3(f())
            .prop_map(|p| Uplink::ExtPosition(ExtPosition { position: p }))
            .boxed(),
        (v3(f()), [f(), f(), f(), f()])
            .prop_map(|(p, q)| {
                Uplink::ExtPose(ExtPose {
                    position: p,
                    quaternion: q,
                })
            })
            .boxed(),
        prop::collection::vec((any::<u8>(), v3(metres()), quat()), 0..=2)
            .prop_map(|items| {
                Uplink::ExtPosePacked(ExtPosePacked {
                    items: items
                        .into_iter()
                        .map(|(id, p, q)| PackedPose {
                            id,
                            position: p,
                            quaternion: q,
                        })
                        .collect(),
                })
            })
            .boxed(),
        prop::collection::vec((any::<u8>(), v3(metres())), 0..=4)
            .prop_map(|items| {
                Uplink::ExtPositionPacked(ExtPositionPacked {
                    items: items
                        .into_iter()
                        .map(|(id, p)| PackedPosition { id, position: p })
                        .collect(),
                })
            })
            .boxed(),
        Just(Uplink::EmergencyStopLegacy).boxed(),
        Just(Uplink::EmergencyStopWatchdogLegacy).boxed(),
        any::<bool>()
            .prop_map(|a| Uplink::Arm(Arm { armed: a }))
            .boxed(),
        Just(Uplink::Recover).boxed(),
        Just(Uplink::EmergencyStop).boxed(),
        Just(Uplink::EmergencyStopWatchdog).boxed(),
        any::<u8>()
            .prop_map(|q| Uplink::SupervisorQuery(SupervisorQuery::from_byte(q)))
            .boxed(),
        any::<bool>()
            .prop_map(|a| Uplink::PlatformArm(Arm { armed: a }))
            .boxed(),
        any::<bool>()
            .prop_map(|s| Uplink::UserNotification(UserNotification { success: s }))
            .boxed(),
        Just(Uplink::ProtocolVersionQuery).boxed(),
        Just(Uplink::LinkSourceRequest).boxed(),
        (
            any::<u8>(),
            any::<u32>(),
            proptest::collection::vec(any::<u8>(), 0..=25),
        )
            .prop_map(|(memory_id, address, data)| {
                Uplink::MemoryWrite(MemoryWrite {
                    memory_id,
                    address,
                    data,
                })
            })
            .boxed(),
        Just(Uplink::MemoryCountQuery).boxed(),
        any::<u8>()
            .prop_map(|memory_id| Uplink::MemoryInfoQuery { memory_id })
            .boxed(),
        takeoff.clone().prop_map(Uplink::Takeoff).boxed(),
        takeoff.prop_map(Uplink::Land).boxed(),
        any::<u8>()
            .prop_map(|m| Uplink::HlStop { group_mask: m })
            .boxed(),
        go_to.clone().prop_map(Uplink::GoTo).boxed(),
        go_to
            .prop_map(|mut g| {
                g.linear = false;
                Uplink::GoToLegacy(g)
            })
            .boxed(),
        (
            any::<u8>(),
            any::<bool>(),
            any::<bool>(),
            any::<bool>(),
            any::<u8>(),
            f(),
        )
            .prop_map(|(m, p, y, r, id, s)| {
                Uplink::StartTrajectory(StartTrajectory {
                    group_mask: m,
                    relative_position: p,
                    relative_yaw: y,
                    reversed: r,
                    trajectory_id: id,
                    time_scale: s,
                })
            })
            .boxed(),
        (
            any::<u8>(),
            any::<u8>(),
            any::<u8>(),
            any::<u32>(),
            any::<u8>(),
        )
            .prop_map(|(id, l, t, o, n)| {
                Uplink::DefineTrajectory(DefineTrajectory {
                    trajectory_id: id,
                    location: l,
                    trajectory_type: t,
                    offset: o,
                    n_pieces: n,
                })
            })
            .boxed(),
        any::<u8>()
            .prop_map(|m| Uplink::SetGroupMask { group_mask: m })
            .boxed(),
        Just(Uplink::ParamTocInfoRequest).boxed(),
        any::<u16>()
            .prop_map(|id| Uplink::ParamTocItemRequest { id })
            .boxed(),
        any::<u16>()
            .prop_map(|id| Uplink::ParamRead(ParamRead { id }))
            .boxed(),
        (any::<u16>(), prop::collection::vec(any::<u8>(), 0..=28))
            .prop_map(|(id, value)| Uplink::ParamWrite(ParamWrite { id, value }))
            .boxed(),
        (name(), name(), param_value)
            .prop_map(|(group, name, value)| {
                Uplink::ParamSetByName(ParamSetByName { group, name, value })
            })
            .boxed(),
        Just(Uplink::LogTocInfoRequest).boxed(),
        any::<u16>()
            .prop_map(|id| Uplink::LogTocItemRequest { id })
            .boxed(),
        block.clone().prop_map(Uplink::LogCreateBlock).boxed(),
        block.prop_map(Uplink::LogAppendBlock).boxed(),
        (any::<u8>(), any::<u16>())
            .prop_map(|(b, p)| {
                Uplink::LogStartBlock(LogStartBlock {
                    block_id: b,
                    period_ms: p,
                })
            })
            .boxed(),
        (any::<u8>(), any::<u8>())
            .prop_map(|(b, p)| {
                Uplink::LogStartBlockLegacy(LogStartBlockLegacy {
                    block_id: b,
                    period_10ms: p,
                })
            })
            .boxed(),
        any::<u8>()
            .prop_map(|b| Uplink::LogStopBlock { block_id: b })
            .boxed(),
        any::<u8>()
            .prop_map(|b| Uplink::LogDeleteBlock { block_id: b })
            .boxed(),
        Just(Uplink::LogReset).boxed(),
    ];
    Union::new(arms).boxed()
}

fn downlinks() -> BoxedStrategy<Downlink> {
    let toc_item = (any::<u16>(), any::<u8>(), name(), name())
        .prop_map(|(id, t, g, n)| TocItem {
            id,
            type_code: t,
            group: g,
            name: n,
        })
        .boxed();
    let single_queries = (1u8..=11).prop_map(SupervisorQuery::from_byte);
    let arms: Vec<BoxedStrategy<Downlink>> = vec![
        Just(Downlink::Null).boxed(),
        prop::collection::vec(any::<u8>(), 0..=30)
            .prop_map(|text| Downlink::Console { text })
            .boxed(),
        (any::<bool>(), any::<bool>())
            .prop_map(|(s, a)| {
                Downlink::ArmAnswer(ArmAnswer {
                    success: s,
                    armed: a,
                })
            })
            .boxed(),
        (any::<bool>(), any::<bool>())
            .prop_map(|(s, r)| {
                Downlink::RecoverAnswer(RecoverAnswer {
                    success: s,
                    recovered: r,
                })
            })
            .boxed(),
        (single_queries, any::<bool>())
            .prop_map(|(query, value)| Downlink::SupervisorInfo(InfoAnswer { query, value }))
            .boxed(),
        any::<u16>()
            .prop_map(|b| Downlink::SupervisorState(SupervisorState(b)))
            .boxed(),
        (any::<bool>(), any::<bool>())
            .prop_map(|(s, a)| {
                Downlink::PlatformArmAnswer(ArmAnswer {
                    success: s,
                    armed: a,
                })
            })
            .boxed(),
        any::<u32>()
            .prop_map(|v| Downlink::ProtocolVersion(ProtocolVersion { version: v }))
            .boxed(),
        (any::<u8>(), any::<[u8; 2]>(), any::<u8>())
            .prop_map(|(c, d, e)| {
                Downlink::HlAnswer(HlAnswer {
                    command: c,
                    data: d,
                    errno: e,
                })
            })
            .boxed(),
        (any::<u8>(), any::<u32>(), any::<u8>())
            .prop_map(|(memory_id, address, status)| {
                Downlink::MemoryWriteAnswer(MemoryWriteAnswer {
                    memory_id,
                    address,
                    status,
                })
            })
            .boxed(),
        any::<u8>()
            .prop_map(|count| Downlink::MemoryCount { count })
            .boxed(),
        (
            any::<u8>(),
            any::<u8>(),
            any::<u32>(),
            proptest::collection::vec(any::<u8>(), 8..=12),
        )
            .prop_map(|(memory_id, memory_type, size, serial)| {
                Downlink::MemoryInfo(MemoryInfo {
                    memory_id,
                    memory_type,
                    size,
                    serial,
                })
            })
            .boxed(),
        (any::<u16>(), any::<u32>())
            .prop_map(|(count, crc)| Downlink::ParamTocInfo(ParamTocInfo { count, crc }))
            .boxed(),
        toc_item.clone().prop_map(Downlink::ParamTocItem).boxed(),
        Just(Downlink::ParamTocItemMissing).boxed(),
        (
            any::<u16>(),
            any::<u8>(),
            prop::collection::vec(any::<u8>(), 0..=8),
        )
            .prop_map(|(id, status, value)| {
                Downlink::ParamReadAnswer(ParamReadAnswer { id, status, value })
            })
            .boxed(),
        (any::<u16>(), prop::collection::vec(any::<u8>(), 0..=8))
            .prop_map(|(id, value)| Downlink::ParamWriteAnswer(ParamWrite { id, value }))
            .boxed(),
        (name(), name(), any::<u8>())
            .prop_map(|(group, name, error)| {
                Downlink::ParamSetByNameAnswer(ParamSetByNameAnswer { group, name, error })
            })
            .boxed(),
        (any::<u16>(), prop::collection::vec(any::<u8>(), 0..=8))
            .prop_map(|(id, value)| Downlink::ParamValueUpdated(ParamWrite { id, value }))
            .boxed(),
        (any::<u16>(), any::<u32>(), any::<u8>(), any::<u8>())
            .prop_map(|(count, crc, max_blocks, max_ops)| {
                Downlink::LogTocInfo(LogTocInfo {
                    count,
                    crc,
                    max_blocks,
                    max_ops,
                })
            })
            .boxed(),
        toc_item.prop_map(Downlink::LogTocItem).boxed(),
        Just(Downlink::LogTocItemMissing).boxed(),
        (any::<u8>(), any::<u8>(), any::<u8>())
            .prop_map(|(command, block_id, errno)| {
                Downlink::LogControlAnswer(LogControlAnswer {
                    command,
                    block_id,
                    errno,
                })
            })
            .boxed(),
        (
            any::<u8>(),
            0u32..=0xFF_FFFF,
            prop::collection::vec(any::<u8>(), 0..=26),
        )
            .prop_map(|(block_id, timestamp_ms, data)| {
                Downlink::LogData(LogData {
                    block_id,
                    timestamp_ms,
                    data,
                })
            })
            .boxed(),
    ];
    Union::new(arms).boxed()
}

fn near(a: f32, b: f32, tol: f32) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}
fn near_all(a: &[f32], b: &[f32], tol: f32) -> bool {
    a.iter().zip(b).all(|(x, y)| near(*x, *y, tol))
}
/// Expected value of a fixed-point field: clamped to ±32.767, then within half a mm.
fn milli_ok(decoded: &[f32], input: &[f32]) -> bool {
    decoded
        .iter()
        .zip(input)
        .all(|(d, i)| (d - i.clamp(-32.768, 32.767)).abs() <= 0.000_501)
}
fn rotation_ok(decoded: [f32; 4], input: [f32; 4]) -> bool {
    let n = input.iter().map(|c| c * c).sum::<f32>().sqrt();
    let q = input.map(|c| c / n);
    let dot: f32 = decoded.iter().zip(q).map(|(a, b)| a * b).sum();
    // |dot| = cos(half the angle between them); 0.99999 ≈ 0.5°.
    dot.abs() > 0.999_99
}

/// Compares a parsed packet with the one emitted, within each kind's quantisation.
fn same_within_quantisation(got: &Uplink, sent: &Uplink) -> bool {
    use Uplink as U;
    // Degree conversions cost at most a couple of f32 ulps.
    const DEG: f32 = 4e-7;
    match (got, sent) {
        (U::VelocityWorld(a), U::VelocityWorld(b))
        | (U::VelocityWorldLegacy(a), U::VelocityWorldLegacy(b)) => {
            a.velocity == b.velocity && near(a.yaw_rate, b.yaw_rate, DEG)
        }
        (U::ZDistance(a), U::ZDistance(b)) => {
            near_all(
                &[a.roll, a.pitch, a.yaw_rate],
                &[b.roll, b.pitch, b.yaw_rate],
                DEG,
            ) && a.z_distance == b.z_distance
        }
        (U::Hover(a), U::Hover(b)) => {
            a.velocity == b.velocity
                && near(a.yaw_rate, b.yaw_rate, DEG)
                && a.z_distance == b.z_distance
        }
        (U::Position(a), U::Position(b)) => a.position == b.position && near(a.yaw, b.yaw, DEG),
        (U::Manual(a), U::Manual(b)) => {
            near_all(
                &[a.roll, a.pitch, a.yaw_rate],
                &[b.roll, b.pitch, b.yaw_rate],
                DEG,
            ) && a.thrust == b.thrust
                && a.rate_mode == b.rate_mode
        }
        (U::Rpyt(a), U::Rpyt(b)) => {
            near_all(
                &[a.roll, a.pitch, a.yaw_rate],
                &[b.roll, b.pitch, b.yaw_rate],
                DEG,
            ) && a.thrust == b.thrust
        }
        (U::FullState(a), U::FullState(b)) => {
            milli_ok(&a.position, &b.position)
                && milli_ok(&a.velocity, &b.velocity)
                && milli_ok(&a.acceleration, &b.acceleration)
                && milli_ok(&a.angular_rate, &b.angular_rate)
                && rotation_ok(a.quaternion, b.quaternion)
        }
        (U::ExtPosePacked(a), U::ExtPosePacked(b)) => {
            a.items.len() == b.items.len()
                && a.items.iter().zip(&b.items).all(|(x, y)| {
                    x.id == y.id
                        && milli_ok(&x.position, &y.position)
                        && rotation_ok(x.quaternion, y.quaternion)
                })
        }
        (U::ExtPositionPacked(a), U::ExtPositionPacked(b)) => {
            a.items.len() == b.items.len()
                && a.items
                    .iter()
                    .zip(&b.items)
                    .all(|(x, y)| x.id == y.id && milli_ok(&x.position, &y.position))
        }
        _ => got == sent,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn uplink_round_trip(p in uplinks()) {
        let bytes = p.to_bytes().unwrap();
        prop_assert!(bytes.len() <= MAX_PACKET);
        prop_assert_eq!(bytes[0], p.header());
        let back = Uplink::parse(&bytes).unwrap();
        prop_assert_eq!(back.kind(), p.kind());
        prop_assert_eq!((back.port(), back.channel()), (p.port(), p.channel()));
        prop_assert!(same_within_quantisation(&back, &p), "sent {:?}\ngot  {:?}", p, back);
    }

    #[test]
    fn downlink_round_trip(p in downlinks()) {
        let bytes = p.to_bytes().unwrap();
        prop_assert!(bytes.len() <= MAX_PACKET);
        let back = Downlink::parse(&bytes).unwrap();
        prop_assert_eq!(back, p);
    }

    #[test]
    fn emit_respects_buffer_bounds(p in uplinks(), extra in 0usize..8) {
        let n = p.to_bytes().unwrap().len();
        let mut buf = vec![0xa5u8; n + extra];
        prop_assert_eq!(p.emit(&mut buf).unwrap(), n);
        prop_assert!(buf[n..].iter().all(|&b| b == 0xa5));
        for size in 0..n {
            let mut small = vec![0xa5u8; size];
            prop_assert_eq!(
                p.emit(&mut small),
                Err(EmitError::BufferTooSmall { needed: n, available: size })
            );
            prop_assert!(small.iter().all(|&b| b == 0xa5));
        }
    }

    #[test]
    fn downlink_emit_respects_buffer_bounds(p in downlinks()) {
        let n = p.to_bytes().unwrap().len();
        let mut buf = [0xa5u8; 40];
        prop_assert_eq!(p.emit(&mut buf).unwrap(), n);
        prop_assert!(buf[n..].iter().all(|&b| b == 0xa5));
        let mut small = vec![0xa5u8; n - 1];
        prop_assert!(p.emit(&mut small).is_err());
        prop_assert!(small.iter().all(|&b| b == 0xa5));
    }

    #[test]
    fn parse_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..40)) {
        for result in [Uplink::parse(&bytes).map(|p| p.kind()), Downlink::parse(&bytes).map(|p| p.kind())] {
            if let Err(e) = result {
                prop_assert!(e.offset() <= bytes.len().max(1) + 1, "{} for {:02x?}", e, bytes);
            }
        }
        if let Ok(p) = Uplink::parse(&bytes) {
            // Re-emitting may refuse what it cannot send (NaN from the wire) but never panics,
            // and what it emits parses back to the same kind.
            if let Ok(again) = p.to_bytes() {
                prop_assert_eq!(Uplink::parse(&again).unwrap().kind(), p.kind());
            }
        }
        if let Ok(p) = Downlink::parse(&bytes) {
            let again = p.to_bytes().unwrap();
            prop_assert_eq!(Downlink::parse(&again).unwrap(), p);
        }
    }

    /// Mutating one byte of a valid packet gives a clean result either way.
    #[test]
    fn corrupted_packets(p in uplinks(), at in any::<prop::sample::Index>(), value in any::<u8>()) {
        let mut bytes = p.to_bytes().unwrap();
        let i = at.index(bytes.len());
        bytes[i] = value;
        let _ = Uplink::parse(&bytes);
        bytes.truncate(i);
        if let Err(e) = Uplink::parse(&bytes) {
            prop_assert!(e.offset() <= bytes.len() + 1);
        }
    }
}

#[test]
fn oversize_lists_and_names_are_refused() {
    let pose = PackedPose {
        id: 1,
        position: [0.0; 3],
        quaternion: [0.0, 0.0, 0.0, 1.0],
    };
    let e = Uplink::ExtPosePacked(ExtPosePacked {
        items: vec![pose; 3],
    })
    .to_bytes();
    assert!(matches!(
        e,
        Err(EmitError::TooManyItems {
            count: 3,
            max: 2,
            ..
        })
    ));
    let long = Uplink::ParamSetByName(ParamSetByName {
        group: "a".repeat(20),
        name: "b".repeat(10),
        value: ParamValue::U8(1),
    });
    assert!(matches!(
        long.to_bytes(),
        Err(EmitError::PayloadTooLong { .. })
    ));
    let nul = Uplink::ParamSetByName(ParamSetByName {
        group: "a\0b".into(),
        name: "c".into(),
        value: ParamValue::U8(1),
    });
    assert!(matches!(
        nul.to_bytes(),
        Err(EmitError::InvalidValue { field: "group", .. })
    ));
}

#[test]
fn non_finite_values_are_refused_with_the_field_name() {
    let p = Uplink::Position(Position {
        position: [0.0, f32::NAN, 0.0],
        yaw: 0.0,
    });
    assert_eq!(
        p.to_bytes(),
        Err(EmitError::NonFinite {
            kind: "position",
            field: "position"
        })
    );
    let fs = Uplink::FullState(FullState {
        angular_rate: [0.0, 0.0, f32::INFINITY],
        ..FullState::default()
    });
    assert!(matches!(
        fs.to_bytes(),
        Err(EmitError::NonFinite {
            field: "angular_rate",
            ..
        })
    ));
    let zero_q = Uplink::FullState(FullState {
        quaternion: [0.0; 4],
        ..FullState::default()
    });
    assert!(matches!(
        zero_q.to_bytes(),
        Err(EmitError::InvalidValue {
            field: "quaternion",
            ..
        })
    ));
}

#[test]
fn full_state_saturates_instead_of_wrapping() {
    let fs = Uplink::FullState(FullState {
        position: [100.0, -100.0, 32.7674],
        velocity: [32.7676, 0.0, 0.0],
        ..FullState::default()
    });
    let bytes = fs.to_bytes().unwrap();
    let wire = setpoint::FullStateWire::parse_payload(&bytes[1..]).unwrap();
    assert_eq!(wire.position_mm, [i16::MAX, i16::MIN, 32767]);
    assert_eq!(wire.velocity_mm_s[0], i16::MAX);
    // cflib mode refuses instead.
    let e = FullStateWire::from_si_f64(
        [0.0, 0.0, 33.0],
        [0.0; 3],
        [0.0; 3],
        [0.0, 0.0, 0.0, 1.0],
        [0.0; 3],
        Quantization::CflibCompatible,
    );
    assert_eq!(
        e,
        Err(EmitError::OutOfRange {
            kind: "full_state",
            field: "position"
        })
    );
}

#[test]
fn parse_errors_name_offsets() {
    // Full state one byte short: the packet ends at offset 29, one more byte needed.
    let mut fs = Uplink::FullState(FullState::default()).to_bytes().unwrap();
    fs.pop();
    assert_eq!(
        Uplink::parse(&fs),
        Err(ParseError::Truncated {
            kind: "full_state",
            offset: 29,
            needed: 1
        })
    );
    // Unknown setpoint type byte at offset 1.
    assert_eq!(
        Uplink::parse(&[0x7C, 0x63]),
        Err(ParseError::UnknownCommand {
            port: 7,
            channel: 0,
            offset: 1,
            value: 0x63
        })
    );
    // Trailing byte after a stop setpoint.
    assert_eq!(
        Uplink::parse(&[0x7C, 0x00, 0x00]),
        Err(ParseError::TrailingBytes {
            kind: "stop",
            offset: 2
        })
    );
    assert_eq!(Uplink::parse(&[]), Err(ParseError::Empty));
    assert_eq!(
        Uplink::parse(&[0xFF, 0x05, 0x01]),
        Err(ParseError::LinkControl { offset: 1 })
    );
    assert_eq!(
        Uplink::parse(&[0x7C; 32]),
        Err(ParseError::PayloadTooLong { len: 31 })
    );
    // Set-by-name without the name terminator: the name starts at offset 4.
    assert_eq!(
        Uplink::parse(&[0x2F, 0x00, b'a', 0x00, b'b']),
        Err(ParseError::InvalidField {
            kind: "param_set_by_name",
            field: "name",
            offset: 4
        })
    );
    // Link bits are ignored: safelink-rewritten headers parse the same.
    assert_eq!(Uplink::parse(&[0x70, 0x00]), Ok(Uplink::Stop));
}

/// JSON text of a packet, read back as a `Value` (as `flockd crtp` does).
#[cfg(feature = "serde")]
fn json_of<T: serde::Serialize>(packet: &T) -> serde_json::Value {
    serde_json::from_str(&serde_json::to_string(packet).unwrap()).unwrap()
}

/// `p` goes to JSON naming `kind` and back, through the derived and the per-kind reader.
#[cfg(feature = "serde")]
fn json_round_trip<P>(
    p: &P,
    kind: &str,
    read_fields: impl Fn(&str, serde_json::Value) -> Result<P, serde_json::Error>,
) -> Result<(), TestCaseError>
where
    P: serde::Serialize + serde::de::DeserializeOwned + PartialEq + std::fmt::Debug,
{
    let mut json = json_of(p);
    prop_assert_eq!(&json["kind"], kind);
    prop_assert_eq!(&serde_json::from_value::<P>(json.clone()).unwrap(), p);
    json.as_object_mut().unwrap().remove("kind");
    prop_assert_eq!(&read_fields(kind, json).unwrap(), p);
    Ok(())
}

#[cfg(feature = "serde")]
proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    /// JSON → packet is exact: f32 fields print as their shortest decimal.
    #[test]
    fn uplink_json_round_trip(p in uplinks()) {
        if let Uplink::ParamSetByName(ParamSetByName { value: ParamValue::F16(_), .. }) = p {
            return Ok(()); // fp16 params are written out but not read from JSON
        }
        json_round_trip(&p, p.kind(), |kind, fields| {
            Uplink::deserialize_fields(kind.parse().unwrap(), fields)
        })?;
    }

    #[test]
    fn downlink_json_round_trip(p in downlinks()) {
        if let Downlink::Console { text } = &p {
            if std::str::from_utf8(text).is_err() {
                return Ok(()); // console text is shown lossily
            }
        }
        json_round_trip(&p, p.kind(), |kind, fields| {
            Downlink::deserialize_fields(kind.parse().unwrap(), fields)
        })?;
    }
}
