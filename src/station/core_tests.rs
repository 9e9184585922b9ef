//! Scripted input → output tests of the station core: a hand-built [`StationConfig`], inputs
//! written out step by step, and assertions on the packets and events that come back.

use std::time::Duration;

use firmware_protocol::wire::UplinkKind;

use super::*;
use crate::flocking::ControllerConfig;
use crate::model::{MocapFrame, RadioAddress};
use crate::station::config::{
    FailsafeConfig, FlightConfig, GeofenceConfig, LimitsConfig, RatesConfig, SeparationConfig,
    StreamingConfig, TrackingConfig,
};
use crate::station::config::{StationDrone, StationRadio};
use crate::station::io::PacketOutcome;
use crate::station::scheduler::ScheduledPacket;

/// Two drones on radio 0, one on radio 1.
fn config() -> StationConfig {
    let drone = |i: u8, radio: usize| StationDrone {
        name: format!("cf{i}"),
        mocap_body: format!("cf{i}"),
        radio,
        address: RadioAddress([0xE7, 0xE7, 0xE7, 0xE7, i]),
        initial_position: Vec3::new(f64::from(i), 0.0, 0.0),
    };
    let radio = |name: &str| StationRadio {
        name: name.into(),
        budget_packets_per_s: 1000.0,
    };
    StationConfig {
        drones: vec![drone(1, 0), drone(2, 0), drone(3, 1)],
        radios: vec![radio("radio0"), radio("radio1")],
        rates: RatesConfig::default(),
        streaming: StreamingConfig::default(),
        flight: FlightConfig::default(),
        failsafe: FailsafeConfig::default(),
        geofence: GeofenceConfig::default(),
        limits: LimitsConfig::default(),
        tracking: TrackingConfig::default(),
        separation: SeparationConfig::default(),
        flocking: ControllerConfig {
            k: 2,
            ..ControllerConfig::default()
        },
        planner_seed: 0,
        swarm: None,
    }
}

fn ms(t: u64) -> Duration {
    Duration::from_millis(t)
}

/// The drone's answer to a protocol-version query: platform port 13, channel 1,
/// `[GET_PROTOCOL_VERSION = 0, version]`.
fn version_answer(version: u8) -> Vec<u8> {
    vec![0xDD, 0x00, version]
}

fn acked_with(packet: &ScheduledPacket, downlink: Option<Vec<u8>>) -> PacketOutcome {
    PacketOutcome {
        packet_id: packet.id,
        outcome: LinkOutcome::Acked {
            retries: 0,
            downlink,
        },
    }
}

#[test]
fn the_answer_fixture_is_a_protocol_version_answer() {
    assert_eq!(
        packets::decode_answer(&version_answer(12)),
        Answer::ProtocolVersion { version: 12 }
    );
}

#[test]
fn first_step_asks_every_drone_for_its_protocol_version_on_its_own_radio() {
    let c = config();
    let mut station = Station::new(&c, StationOptions::default()).unwrap();
    let out = station.step(ms(0), StationInputs::default());
    assert!(matches!(
        out.events.first(),
        Some(StationEvent::SwarmPhase {
            to: SwarmPhase::Connect,
            ..
        })
    ));
    let queries: Vec<&ScheduledPacket> = out
        .packets
        .iter()
        .filter(|p| p.kind == UplinkKind::ProtocolVersionQuery)
        .collect();
    assert_eq!(queries.len(), 3, "{:?}", out.packets);
    for (i, d) in c.drones.iter().enumerate() {
        let q = queries
            .iter()
            .find(|p| p.unicast_to == Some(DroneIndex(i)))
            .expect("a query per drone");
        assert_eq!(q.radio, d.radio);
        assert_eq!(q.address, Some(d.address.0));
    }
    assert!(out.next_deadline > ms(0) && out.next_deadline <= MAX_STEP);
    assert!(!out.finished);
}

#[test]
fn a_version_answer_moves_that_drone_on_and_an_old_firmware_fails_it() {
    let mut station = Station::new(&config(), StationOptions::default()).unwrap();
    let out = station.step(ms(0), StationInputs::default());
    let query = |d: usize| {
        out.packets
            .iter()
            .find(|p| {
                p.kind == UplinkKind::ProtocolVersionQuery && p.unicast_to == Some(DroneIndex(d))
            })
            .unwrap()
    };
    let inputs = StationInputs {
        outcomes: vec![
            acked_with(query(0), Some(version_answer(12))),
            acked_with(query(1), Some(version_answer(3))),
        ],
        ..StationInputs::default()
    };
    let out = station.step(ms(5), inputs);
    assert_eq!(
        station.drone_phase(DroneIndex(0)),
        Some(DronePhase::Configuring)
    );
    assert_eq!(station.drone_phase(DroneIndex(1)), Some(DronePhase::Failed));
    assert_eq!(
        station.drone_phase(DroneIndex(2)),
        Some(DronePhase::Connecting)
    );
    assert!(out.events.iter().any(|e| matches!(
        e,
        StationEvent::Answer {
            drone: DroneIndex(0),
            answer: Answer::ProtocolVersion { version: 12 },
            ..
        }
    )));
}

#[test]
fn an_operator_estop_is_broadcast_on_every_radio_and_ends_the_run() {
    let mut station = Station::new(&config(), StationOptions::default()).unwrap();
    station.step(ms(0), StationInputs::default());
    let out = station.step(
        ms(10),
        StationInputs {
            commands: vec![OperatorCommand::EmergencyStop],
            ..StationInputs::default()
        },
    );
    assert_eq!(station.phase(), SwarmPhase::EmergencyStop);
    for radio in 0..2 {
        assert!(
            out.packets.iter().any(|p| p.radio == radio
                && p.kind == UplinkKind::EmergencyStop
                && p.address.is_none()),
            "radio {radio}: {:?}",
            out.packets
        );
    }
    for d in 0..3 {
        assert_eq!(
            station.drone_phase(DroneIndex(d)),
            Some(DronePhase::EmergencyStopped)
        );
    }
    // The repeats go out, then the run is over.
    let mut t = 10;
    while !station.is_finished() && t < 10_000 {
        t += 1;
        station.step(ms(t), StationInputs::default());
    }
    assert!(station.is_finished(), "still running at {t} ms");
}

#[test]
fn a_drone_on_a_radio_that_does_not_exist_is_refused() {
    let mut c = config();
    c.drones[2].radio = 7;
    let err = Station::new(&c, StationOptions::default()).unwrap_err();
    assert!(matches!(err, StationError::NoRadio { drone: 2, radio: 7 }));
}

#[test]
fn the_same_inputs_give_the_same_outputs() {
    let run = || {
        let mut station = Station::new(&config(), StationOptions::default()).unwrap();
        let mut log = Vec::new();
        let mut pending: Vec<PacketOutcome> = Vec::new();
        for t in 0..300 {
            let out = station.step(
                ms(t),
                StationInputs {
                    outcomes: std::mem::take(&mut pending),
                    ..StationInputs::default()
                },
            );
            pending = out
                .packets
                .iter()
                .map(|p| {
                    let answer =
                        (p.kind == UplinkKind::ProtocolVersionQuery).then(|| version_answer(12));
                    acked_with(p, answer)
                })
                .collect();
            log.push(serde_json::to_string(&out).unwrap());
        }
        log
    };
    assert_eq!(run(), run());
}

#[test]
fn each_mocap_sample_is_forwarded_once_and_nothing_while_the_body_is_unseen() {
    let mut station = Station::new(&config(), StationOptions::default()).unwrap();
    let frame = |t: u64| MocapFrame {
        frame_number: t,
        source_time_s: None,
        received_at: ms(t),
        bodies: vec![crate::model::BodySample {
            name: "cf1".into(),
            id: None,
            position: Vec3::new(1.0, 0.0, 0.0),
            orientation: None,
            tracked: true,
        }],
    };
    // cf1 is seen every 20 ms for 200 ms, then not at all; poses are due every 10 ms.
    let mut pose_packets = Vec::new();
    let mut pending: Vec<PacketOutcome> = Vec::new();
    for t in 0..400 {
        let mocap = if t <= 200 && t % 20 == 0 {
            vec![frame(t)]
        } else {
            Vec::new()
        };
        let out = station.step(
            ms(t),
            StationInputs {
                mocap,
                outcomes: std::mem::take(&mut pending),
                ..StationInputs::default()
            },
        );
        pending = out.packets.iter().map(|p| acked_with(p, None)).collect();
        pose_packets.extend(
            out.packets
                .iter()
                .filter(|p| p.kind == UplinkKind::ExtPosePacked)
                .map(|_| t),
        );
    }
    // One packet per frame (11 frames), none after the last one was forwarded.
    assert_eq!(pose_packets.len(), 11, "{pose_packets:?}");
    assert!(pose_packets.iter().all(|t| *t <= 210), "{pose_packets:?}");
}

/// What a scripted drone answers to `packet`, riding on its ack: its protocol version,
/// param sets accepted, and the memory list `memories` (type, size) by id.
fn scripted_answer(packet: &[u8], memories: &[(u8, u32)]) -> Option<Vec<u8>> {
    use firmware_protocol::wire::{Downlink, MemoryInfo, ParamSetByNameAnswer, Uplink};
    let answer = match Uplink::parse(packet).ok()? {
        Uplink::ProtocolVersionQuery => return Some(version_answer(12)),
        Uplink::ParamSetByName(p) => Downlink::ParamSetByNameAnswer(ParamSetByNameAnswer {
            group: p.group,
            name: p.name,
            error: 0,
        }),
        Uplink::MemoryCountQuery => Downlink::MemoryCount {
            count: memories.len() as u8,
        },
        Uplink::MemoryInfoQuery { memory_id } => {
            let &(memory_type, size) = memories.get(usize::from(memory_id))?;
            Downlink::MemoryInfo(MemoryInfo {
                memory_id,
                memory_type,
                size,
                serial: Vec::new(),
            })
        }
        _ => return None,
    };
    answer.to_bytes().ok()
}

#[test]
fn polynomial_mode_finds_each_drones_trajectory_memory_or_fails_the_drone() {
    let mut c = config();
    c.streaming.mode = StreamingMode::Trajectory;
    c.streaming.trajectory_command = TrajectoryCommand::Polynomial;
    // cf1: a Crazyflie 2.1's list (EEPROM first, the trajectory memory at id 1); cf2: no
    // trajectory memory; cf3: one too small for two pieces.
    let lists: [&[(u8, u32)]; 3] = [
        &[(0x00, 0x1FFF), (0x12, 4096), (0x15, 0x1000)],
        &[(0x00, 0x1FFF), (0x15, 0x1000)],
        &[(0x12, 200)],
    ];
    let mut station = Station::new(&c, StationOptions::default()).unwrap();
    let mut inputs = StationInputs::default();
    let mut events = Vec::new();
    let mut asked = vec![Vec::new(); 3];
    for t in 0..300 {
        let out = station.step(ms(t), std::mem::take(&mut inputs));
        events.extend(out.events);
        for p in &out.packets {
            let Some(d) = p.unicast_to else { continue };
            if p.kind == UplinkKind::MemoryInfoQuery {
                asked[d.0].push(p.bytes[2]);
            }
            let downlink = scripted_answer(&p.bytes, lists[d.0]);
            inputs.outcomes.push(acked_with(p, downlink));
        }
    }
    // cf1 asked ids 0 and 1 (as cflib does, in turn) and stopped at the trajectory memory.
    assert_eq!(asked[0], [0, 1]);
    assert_eq!(station.drones[0].trajectory_memory, Some(1));
    assert_eq!(
        station.drone_phase(DroneIndex(0)),
        Some(DronePhase::Configuring)
    );
    // cf2 went through its whole list, cf3 stopped at the small one: both failed, named.
    assert_eq!(asked[1], [0, 1]);
    assert_eq!(asked[2], [0]);
    for (d, why) in [(1, "none of its 2 memories"), (2, "has 200 bytes")] {
        assert_eq!(station.drone_phase(DroneIndex(d)), Some(DronePhase::Failed));
        assert_eq!(
            station.drone_failsafe(DroneIndex(d)),
            Some(Failsafe::NoTrajectoryMemory)
        );
        let detail = events
            .iter()
            .find_map(|e| match e {
                StationEvent::Failsafe { drone, detail, .. } if drone.0 == d => Some(detail),
                _ => None,
            })
            .expect("a failsafe event");
        let name = format!("drone cf{}", d + 1);
        assert!(detail.contains(&name) && detail.contains(why), "{detail}");
    }
}

#[test]
fn streaming_mode_does_not_read_the_memory_list() {
    let mut station = Station::new(&config(), StationOptions::default()).unwrap();
    let mut inputs = StationInputs::default();
    for t in 0..200 {
        let out = station.step(ms(t), std::mem::take(&mut inputs));
        for p in &out.packets {
            assert_ne!(p.kind, UplinkKind::MemoryCountQuery);
            if p.unicast_to.is_none() {
                continue;
            }
            let downlink = scripted_answer(&p.bytes, &[]);
            inputs.outcomes.push(acked_with(p, downlink));
        }
    }
    assert_eq!(
        station.drone_phase(DroneIndex(0)),
        Some(DronePhase::Configuring)
    );
}
