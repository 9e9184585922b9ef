//! The simulated Crazyflie firmware driven by encoded CRTP bytes only (virtual time):
//! watchdog, e-stop, HL commander, params, logs, localization, protocol version.

use firmware_protocol::wire::{
    self, Arm, Downlink, ExtPosePacked, FullState, GoTo, LogBlockVariables, LogStartBlock, LogType,
    LogVariable, NotifySetpointStop, PackedPose, ParamSetByName, ParamValue, TakeoffLand, Uplink,
};
use flockd::model::Vec3;
use flockd::sim::firmware::estimator::EstimatorMode;
use flockd::sim::firmware::supervisor::{LockReason, SupervisorState};
use flockd::sim::firmware::{SimCrazyflie, SimFirmwareParams};
use flockd::transport::RadioAddress;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const ADDRESS: RadioAddress = RadioAddress([0xE7, 0xE7, 0xE7, 0xE7, 0x05]);

fn drone_with(params: SimFirmwareParams) -> SimCrazyflie {
    SimCrazyflie::new(
        ADDRESS,
        Vec3::new(0.5, -0.5, 0.0),
        params,
        ChaCha8Rng::seed_from_u64(1),
    )
}

fn drone() -> SimCrazyflie {
    drone_with(SimFirmwareParams::default())
}

/// Hand one encoded packet to the firmware (its ack payload is not consumed, so every
/// answer is left for [`drain`]).
fn send(cf: &mut SimCrazyflie, packet: Uplink) {
    let bytes = packet.to_bytes().expect("test packets encode");
    cf.handle_crtp(&bytes);
}

/// Poll with null packets until the drone has nothing left; return what came down.
fn drain(cf: &mut SimCrazyflie) -> Vec<Downlink> {
    let mut out = Vec::new();
    for _ in 0..64 {
        let ack = cf.handle_uplink(&[0xFF]);
        match Downlink::parse(&ack).expect("drone emits valid CRTP") {
            Downlink::Null => break,
            d => out.push(d),
        }
    }
    out
}

fn hover_at(x: f64, y: f64, z: f64) -> Uplink {
    Uplink::FullState(FullState {
        position: [x as f32, y as f32, z as f32],
        ..FullState::default()
    })
}

/// Stream `setpoint` at 50 Hz for `ms` milliseconds.
fn stream(cf: &mut SimCrazyflie, setpoint: &Uplink, ms: u64) {
    for t in 0..ms {
        if t.is_multiple_of(20) {
            send(cf, setpoint.clone());
        }
        cf.step_tick();
    }
}

#[test]
fn answers_protocol_version_12_on_the_next_ack() {
    let mut cf = drone();
    let ack = cf.handle_uplink(&Uplink::ProtocolVersionQuery.to_bytes().unwrap());
    assert_eq!(
        Downlink::parse(&ack).unwrap(),
        Downlink::Null,
        "answer comes later"
    );
    let answers = drain(&mut cf);
    assert_eq!(
        answers,
        vec![Downlink::ProtocolVersion(wire::ProtocolVersion {
            version: 12
        })]
    );
}

#[test]
fn streamed_full_state_takes_off_and_holds() {
    let mut cf = drone();
    stream(&mut cf, &hover_at(0.5, -0.5, 1.0), 4000);
    let p = cf.true_state().position;
    assert!((p - Vec3::new(0.5, -0.5, 1.0)).norm() < 0.02, "{p:?}");
    assert_eq!(cf.supervisor_state(), SupervisorState::Flying);
}

#[test]
fn watchdog_levels_out_at_half_a_second_and_locks_at_two() {
    let mut cf = drone();
    stream(&mut cf, &hover_at(0.5, -0.5, 1.0), 3000);
    assert_eq!(cf.supervisor_state(), SupervisorState::Flying);
    // Last setpoint was at tick 2980; stop streaming.
    let last = 2980;
    let state_at = |cf: &mut SimCrazyflie, t: u64| {
        while cf.now_ms() < t {
            cf.step_tick();
        }
        cf.supervisor_state()
    };
    assert_eq!(state_at(&mut cf, last + 480), SupervisorState::Flying);
    // > 500 ms, evaluated every 40 ms: at most 40 ms late.
    assert_eq!(
        state_at(&mut cf, last + 545),
        SupervisorState::WarningLevelOut
    );
    assert!(
        cf.motor_commands().iter().any(|&f| f > 0.0),
        "level-out still flies"
    );
    assert_eq!(
        state_at(&mut cf, last + 1990),
        SupervisorState::WarningLevelOut
    );
    let z_during_level_out = cf.true_state().position.z;
    assert!((z_during_level_out - 1.0).abs() < 0.05);
    let s = state_at(&mut cf, last + 2090);
    assert_eq!(s, SupervisorState::Locked);
    assert_eq!(
        cf.supervisor().lock_reason(),
        Some(LockReason::CommanderWatchdog)
    );
    assert_eq!(cf.motor_commands(), [0.0; 4]);
    // Locked: new setpoints change nothing; the drone falls to the floor.
    stream(&mut cf, &hover_at(0.5, -0.5, 1.0), 1500);
    assert_eq!(cf.supervisor_state(), SupervisorState::Locked);
    assert_eq!(cf.true_state().position.z, 0.0);
    assert_eq!(cf.motor_commands(), [0.0; 4]);
    // Only a reboot unlocks.
    cf.reboot();
    assert_eq!(cf.supervisor_state(), SupervisorState::ReadyToFly);
    stream(&mut cf, &hover_at(0.5, -0.5, 0.5), 3000);
    assert!((cf.true_state().position.z - 0.5).abs() < 0.02);
}

#[test]
fn fresh_setpoint_during_level_out_returns_to_flying() {
    let mut cf = drone();
    stream(&mut cf, &hover_at(0.5, -0.5, 1.0), 2000);
    cf.run_ms(700);
    assert_eq!(cf.supervisor_state(), SupervisorState::WarningLevelOut);
    stream(&mut cf, &hover_at(0.5, -0.5, 1.0), 100);
    assert_eq!(cf.supervisor_state(), SupervisorState::Flying);
}

#[test]
fn emergency_stop_locks_until_reboot() {
    let mut cf = drone();
    stream(&mut cf, &hover_at(0.5, -0.5, 1.0), 3000);
    send(&mut cf, Uplink::EmergencyStop);
    assert_eq!(cf.supervisor_state(), SupervisorState::Locked);
    assert_eq!(
        cf.supervisor().lock_reason(),
        Some(LockReason::EmergencyStop)
    );
    stream(&mut cf, &hover_at(0.5, -0.5, 1.0), 1000);
    assert_eq!(cf.motor_commands(), [0.0; 4]);
    assert_eq!(cf.true_state().position.z, 0.0, "fell and landed");
    // HL commands are refused with EBUSY while locked.
    drain(&mut cf);
    send(
        &mut cf,
        Uplink::Takeoff(TakeoffLand {
            group_mask: 0,
            height: 1.0,
            yaw: 0.0,
            use_current_yaw: true,
            duration: 2.0,
        }),
    );
    let answers = drain(&mut cf);
    assert!(
        matches!(answers.as_slice(), [Downlink::HlAnswer(a)] if a.errno == 16),
        "{answers:?}"
    );
    // Arming is refused too.
    send(&mut cf, Uplink::Arm(Arm { armed: true }));
    assert!(matches!(drain(&mut cf).as_slice(), [Downlink::ArmAnswer(a)] if !a.success));
    cf.reboot();
    assert!(!cf.supervisor().is_locked());
}

#[test]
fn emergency_stop_watchdog_locks_after_one_second_without_keep_alive() {
    let mut cf = drone();
    send(&mut cf, Uplink::EmergencyStopWatchdog);
    for _ in 0..9 {
        stream(&mut cf, &hover_at(0.5, -0.5, 0.5), 100);
        send(&mut cf, Uplink::EmergencyStopWatchdog);
    }
    assert!(!cf.supervisor().is_locked());
    stream(&mut cf, &hover_at(0.5, -0.5, 0.5), 1100);
    assert_eq!(cf.supervisor_state(), SupervisorState::Locked);
    assert_eq!(
        cf.supervisor().lock_reason(),
        Some(LockReason::EmergencyStopWatchdog)
    );
}

#[test]
fn high_level_takeoff_go_to_and_land() {
    let mut cf = drone();
    // Booted and idle for a moment: the HL commander has seen the state estimate.
    cf.run_ms(100);
    send(
        &mut cf,
        Uplink::Takeoff(TakeoffLand {
            group_mask: 0,
            height: 1.0,
            yaw: 0.0,
            use_current_yaw: true,
            duration: 2.0,
        }),
    );
    let answers = drain(&mut cf);
    assert!(
        matches!(answers.as_slice(), [Downlink::HlAnswer(a)] if a.command == 7 && a.errno == 0)
    );
    cf.run_ms(1000);
    let mid = cf.true_state().position.z;
    assert!(mid > 0.3 && mid < 0.7, "halfway up: {mid}");
    cf.run_ms(2000);
    let p = cf.true_state().position;
    assert!((p - Vec3::new(0.5, -0.5, 1.0)).norm() < 0.02, "{p:?}");
    assert_eq!(cf.supervisor_state(), SupervisorState::Flying);

    send(
        &mut cf,
        Uplink::GoTo(GoTo {
            group_mask: 0,
            relative: true,
            linear: false,
            position: [0.5, 0.0, 0.0],
            yaw: 0.0,
            duration: 2.0,
        }),
    );
    cf.run_ms(3000);
    let p = cf.true_state().position;
    assert!((p - Vec3::new(1.0, -0.5, 1.0)).norm() < 0.02, "{p:?}");

    send(
        &mut cf,
        Uplink::Land(TakeoffLand {
            group_mask: 0,
            height: 0.0,
            yaw: 0.0,
            use_current_yaw: true,
            duration: 2.0,
        }),
    );
    cf.run_ms(2500);
    assert_eq!(cf.true_state().position.z, 0.0);
    assert_eq!(cf.motor_commands(), [0.0; 4]);
    cf.run_ms(2100);
    assert_eq!(cf.supervisor_state(), SupervisorState::Landed);
    cf.run_ms(3100);
    assert_eq!(cf.supervisor_state(), SupervisorState::ReadyToFly);
}

#[test]
fn streaming_preempts_high_level_and_notify_stop_hands_back() {
    let mut cf = drone();
    let takeoff = Uplink::Takeoff(TakeoffLand {
        group_mask: 0,
        height: 1.0,
        yaw: 0.0,
        use_current_yaw: true,
        duration: 1.5,
    });
    send(&mut cf, takeoff);
    cf.run_ms(2500);
    // A streamed setpoint takes over and stops the planner.
    stream(&mut cf, &hover_at(0.0, 0.0, 1.2), 3000);
    assert!(cf.high_level().is_stopped());
    assert!((cf.true_state().position - Vec3::new(0.0, 0.0, 1.2)).norm() < 0.02);
    // Hand back: HL go-to, then notify-stop; the HL plan starts at the current state.
    send(
        &mut cf,
        Uplink::GoTo(GoTo {
            group_mask: 0,
            relative: false,
            linear: false,
            position: [0.0, 0.0, 0.8],
            yaw: 0.0,
            duration: 1.0,
        }),
    );
    send(
        &mut cf,
        Uplink::NotifySetpointStop(NotifySetpointStop { remain_valid_ms: 0 }),
    );
    cf.run_ms(3000);
    assert!((cf.true_state().position - Vec3::new(0.0, 0.0, 0.8)).norm() < 0.02);
    assert_eq!(
        cf.supervisor_state(),
        SupervisorState::Flying,
        "HL refreshes the watchdog"
    );
}

#[test]
fn group_mask_param_selects_who_takes_off() {
    let mut cf = drone();
    send(
        &mut cf,
        Uplink::ParamSetByName(ParamSetByName {
            group: "hlCommander".into(),
            name: "groupmask".into(),
            value: ParamValue::U8(0b0100),
        }),
    );
    let takeoff = |mask| {
        Uplink::Takeoff(TakeoffLand {
            group_mask: mask,
            height: 1.0,
            yaw: 0.0,
            use_current_yaw: true,
            duration: 1.0,
        })
    };
    send(&mut cf, takeoff(0b0011));
    cf.run_ms(1500);
    assert_eq!(cf.true_state().position.z, 0.0, "not in group 1 or 2");
    send(&mut cf, takeoff(0b0100));
    cf.run_ms(1500);
    assert!(cf.true_state().position.z > 0.9);
}

#[test]
fn params_set_by_name_answer_with_firmware_errors() {
    let mut cf = drone();
    let set = |group: &str, name: &str, value| {
        Uplink::ParamSetByName(ParamSetByName {
            group: group.into(),
            name: name.into(),
            value,
        })
    };
    send(&mut cf, set("stabilizer", "controller", ParamValue::U8(5)));
    send(&mut cf, set("stabilizer", "nonexistent", ParamValue::U8(1)));
    send(
        &mut cf,
        set("stabilizer", "estimator", ParamValue::F32(2.0)),
    );
    send(&mut cf, set("firmware", "modified", ParamValue::U8(1)));
    send(
        &mut cf,
        set("locSrv", "extPosStdDev", ParamValue::F32(0.001)),
    );
    let errors: Vec<u8> = drain(&mut cf)
        .into_iter()
        .map(|d| match d {
            Downlink::ParamSetByNameAnswer(a) => a.error,
            other => panic!("unexpected {other:?}"),
        })
        .collect();
    assert_eq!(errors, vec![0, 2, 22, 13, 0]);
    assert_eq!(cf.unmodelled_controller(), None);
    assert_eq!(
        cf.params().get("locSrv", "extPosStdDev"),
        Some(flockd::sim::firmware::params::ParamValue::Float(0.001))
    );
    send(&mut cf, set("stabilizer", "controller", ParamValue::U8(2)));
    assert_eq!(cf.unmodelled_controller(), Some(2));
    // resetEstimation clears itself.
    send(&mut cf, set("kalman", "resetEstimation", ParamValue::U8(1)));
    assert_eq!(
        cf.params().get("kalman", "resetEstimation"),
        Some(flockd::sim::firmware::params::ParamValue::U8(0))
    );
}

#[test]
fn log_block_streams_state_estimate_and_battery() {
    let mut cf = drone();
    let z = flockd::sim::firmware::log::variable_id("stateEstimate", "z").unwrap();
    let vbat = flockd::sim::firmware::log::variable_id("pm", "vbat").unwrap();
    send(
        &mut cf,
        Uplink::LogCreateBlock(LogBlockVariables {
            block_id: 3,
            variables: vec![
                LogVariable::toc(z, LogType::Float),
                LogVariable::toc(vbat, LogType::Float),
            ],
        }),
    );
    send(
        &mut cf,
        Uplink::LogStartBlock(LogStartBlock {
            block_id: 3,
            period_ms: 100,
        }),
    );
    let answers = drain(&mut cf);
    assert!(answers
        .iter()
        .all(|a| matches!(a, Downlink::LogControlAnswer(c) if c.errno == 0 && c.block_id == 3)));
    assert_eq!(answers.len(), 2);
    stream(&mut cf, &hover_at(0.5, -0.5, 1.0), 3000);
    let data: Vec<_> = drain(&mut cf)
        .into_iter()
        .filter_map(|d| match d {
            Downlink::LogData(d) => Some(d),
            _ => None,
        })
        .collect();
    assert!((29..=30).contains(&data.len()), "{} blocks", data.len());
    let last = data.last().unwrap();
    let values = last.decode(&[LogType::Float, LogType::Float]).unwrap();
    assert!((values[0].as_f64() - 1.0).abs() < 0.05, "z {:?}", values[0]);
    assert!(
        values[1].as_f64() > 3.5 && values[1].as_f64() < 4.2,
        "vbat {:?}",
        values[1]
    );
    // Unknown variable → ENOENT; duplicate block → EEXIST.
    send(
        &mut cf,
        Uplink::LogCreateBlock(LogBlockVariables {
            block_id: 4,
            variables: vec![LogVariable::toc(999, LogType::Float)],
        }),
    );
    send(
        &mut cf,
        Uplink::LogCreateBlock(LogBlockVariables {
            block_id: 3,
            variables: vec![LogVariable::toc(z, LogType::Float)],
        }),
    );
    let errnos: Vec<u8> = drain(&mut cf)
        .into_iter()
        .filter_map(|d| match d {
            Downlink::LogControlAnswer(c) => Some(c.errno),
            _ => None,
        })
        .collect();
    assert_eq!(errnos, vec![2, 17]);
}

#[test]
fn packed_poses_for_own_id_feed_the_external_pose_estimator() {
    let mut params = SimFirmwareParams::default();
    params.estimator.mode = EstimatorMode::ExternalPose;
    let mut cf = drone_with(params);
    // Before any pose, the estimate sits at the origin, not at the true (0.5, -0.5, 0).
    assert!(cf.estimate().position.norm() < 1e-6);
    for _ in 0..100 {
        let pose = |id, x: f32| PackedPose {
            id,
            position: [x, -0.5, 0.0],
            quaternion: [0.0, 0.0, 0.0, 1.0],
        };
        send(
            &mut cf,
            Uplink::ExtPosePacked(ExtPosePacked {
                items: vec![pose(9, 3.0), pose(5, 0.5)],
            }),
        );
        cf.run_ms(10);
    }
    let est = cf.estimate().position;
    assert!((est - Vec3::new(0.5, -0.5, 0.0)).norm() < 0.01, "{est:?}");
    // Fly on mocap-fed estimates.
    for _ in 0..300 {
        let p = cf.true_state().position;
        send(
            &mut cf,
            Uplink::ExtPosePacked(ExtPosePacked {
                items: vec![PackedPose {
                    id: 5,
                    position: [p.x as f32, p.y as f32, p.z as f32],
                    quaternion: [0.0, 0.0, 0.0, 1.0],
                }],
            }),
        );
        if cf.now_ms().is_multiple_of(20) {
            send(&mut cf, hover_at(0.5, -0.5, 1.0));
        }
        cf.run_ms(10);
    }
    let p = cf.true_state().position;
    assert!((p - Vec3::new(0.5, -0.5, 1.0)).norm() < 0.03, "{p:?}");
}

#[test]
fn garbage_packets_never_panic_and_are_counted() {
    let mut cf = drone();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    use rand::Rng;
    for _ in 0..5000 {
        let len = rng.gen_range(0..=32);
        let bytes: Vec<u8> = (0..len).map(|_| rng.gen()).collect();
        cf.handle_uplink(&bytes);
        cf.handle_broadcast(&bytes);
        cf.step_tick();
    }
    assert!(cf.malformed_packets() > 0);
}

/// Takeoff in the very first millisecond: the HL commander has not yet copied the state
/// estimate, so (as in the firmware) the plan starts at the origin, 0.7 m from the drone.
/// The drone must still lift off and reach the plan's end instead of winding up its
/// attitude integral on the floor.
#[test]
fn takeoff_with_a_horizontal_offset_on_the_floor_still_lifts_off() {
    let mut cf = drone();
    send(
        &mut cf,
        Uplink::Takeoff(TakeoffLand {
            group_mask: 0,
            height: 1.0,
            yaw: 0.0,
            use_current_yaw: true,
            duration: 2.0,
        }),
    );
    cf.run_ms(5000);
    let p = cf.true_state().position;
    assert!((p - Vec3::new(0.0, 0.0, 1.0)).norm() < 0.03, "{p:?}");
}
