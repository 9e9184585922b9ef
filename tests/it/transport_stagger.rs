//! Staggered streaming through the real paced scheduler and the real Crazyradio transport
//! over the fake Crazyradio 2.0 (virtual time, 1 ms steps): 12 drones on one radio get
//! their full 50 Hz setpoints and 100 Hz poses, counted on the air side (what the fake
//! dongle put on the air, per drone address and packet kind).

use std::sync::{Arc, Mutex};
use std::time::Duration;

use firmware_protocol::link::safelink::ENABLE_PACKET;
use firmware_protocol::wire::{FullState, Uplink};
use flockd::model::{DroneIndex, Quat, Vec3};
use flockd::station::config::RatesConfig;
use flockd::station::packets::encode_poses;
use flockd::station::scheduler::{PoseItem, RadioScheduler};
use flockd::transport::crazyradio::fake::{AirReply, FakeDongle, FakeKind};
use flockd::transport::crazyradio::{CrazyradioConfig, CrazyradioTransport};
use flockd::transport::{RadioAddress, Transport};

/// Per drone id: full-state setpoints and poses seen on the air.
struct Air {
    setpoints: [u64; 256],
    poses: [u64; 256],
}

fn air_counts(drones: usize, seconds: u64) -> (Vec<u64>, Vec<u64>) {
    let air = Arc::new(Mutex::new(Air {
        setpoints: [0; 256],
        poses: [0; 256],
    }));
    let seen = Arc::clone(&air);
    let fake = FakeDongle::with_air(FakeKind::Crazyradio2 { bcd: 0x0504 }, move |p| {
        if p.payload == ENABLE_PACKET {
            return AirReply::ack(&ENABLE_PACKET);
        }
        // Safelink flips bits in the header; the CRTP packet is the rest.
        let mut crtp = p.payload.clone();
        if let Some(h) = crtp.first_mut() {
            *h |= 0x0C;
        }
        let mut a = seen.lock().unwrap();
        match Uplink::parse(&crtp) {
            Ok(Uplink::FullState(_)) => a.setpoints[usize::from(p.address[4])] += 1,
            Ok(Uplink::ExtPosePacked(packed)) => {
                for item in packed.items {
                    a.poses[usize::from(item.id)] += 1;
                }
            }
            _ => {}
        }
        AirReply::ack(&[0xF3 | (p.payload[0] & 0x04)])
    });
    let mut t =
        CrazyradioTransport::open(fake.clone(), "radio://0/80/2M", CrazyradioConfig::default())
            .expect("fake dongle opens");
    let address = |i: usize| [0xE7, 0xE7, 0xE7, 0xE7, i as u8 + 1];
    let members: Vec<(DroneIndex, [u8; 5])> =
        (0..drones).map(|i| (DroneIndex(i), address(i))).collect();
    for (_, a) in &members {
        t.connect(Duration::ZERO, RadioAddress(*a))
            .expect("connect");
    }
    let budget = t.budget_packets_per_s();
    let plan = RatesConfig::default().plan(drones, budget);
    let mut sched =
        RadioScheduler::new(0, budget, members, encode_poses).paced(plan.setpoint_hz, plan.pose_hz);
    let setpoint = Uplink::FullState(FullState::default())
        .to_bytes()
        .expect("encodes");
    let mut next_id = 0;
    // Everything is handed over at the same instant, every 20 ms and every 10 ms.
    for ms in 0..seconds * 1000 {
        let now = Duration::from_millis(ms);
        for i in 0..drones {
            if ms.is_multiple_of(20) {
                sched.set_setpoint(now, DroneIndex(i), setpoint.clone());
            }
            if ms.is_multiple_of(10) {
                let pose = PoseItem {
                    id: address(i)[4],
                    position: Vec3::new(i as f64, 0.0, 1.0),
                    orientation: Quat::identity(),
                };
                sched.set_pose(now, DroneIndex(i), pose);
            }
        }
        for packet in sched.poll(now, &mut next_id) {
            let outcome = t
                .send(now, packet.destination(), &packet.bytes)
                .expect("fake send");
            sched.report(packet.priority, &outcome);
        }
    }
    let a = air.lock().unwrap();
    let ids = (0..drones).map(|i| usize::from(address(i)[4]));
    (
        ids.clone().map(|id| a.setpoints[id]).collect(),
        ids.map(|id| a.poses[id]).collect(),
    )
}

#[test]
fn twelve_drones_get_fifty_hz_setpoints_and_a_hundred_hz_poses_on_the_air() {
    let seconds = 4;
    let (setpoints, poses) = air_counts(12, seconds);
    for (i, (s, p)) in setpoints.iter().zip(&poses).enumerate() {
        // The first slot of each drone may fall after the end of the run: one short at most.
        assert!(
            *s >= 50 * seconds - 1,
            "drone {i}: {s} setpoints in {seconds} s"
        );
        assert!(
            *p >= 100 * seconds - 1,
            "drone {i}: {p} poses in {seconds} s"
        );
    }
}

#[test]
fn sixteen_drones_keep_their_setpoints_and_poses_yield_evenly() {
    let seconds = 4;
    let (setpoints, poses) = air_counts(16, seconds);
    let plan = RatesConfig::default().plan(16, 1300.0);
    assert!(plan.pose_hz < 100.0 && plan.pose_hz >= 30.0);
    let (min, max) = (
        poses.iter().min().copied().unwrap_or(0),
        poses.iter().max().copied().unwrap_or(0),
    );
    assert!(
        setpoints.iter().all(|s| *s >= 50 * seconds - 1),
        "{setpoints:?}"
    );
    assert!(
        min as f64 >= (plan.pose_hz - 1.0) * seconds as f64,
        "{poses:?}"
    );
    assert!(max - min <= 2, "poses shared unevenly: {poses:?}");
}
