//! The loopback simulated transport, fault injection and simulated mocap, in virtual time.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use firmware_protocol::wire::{Downlink, TakeoffLand, Uplink};
use flockd::mocap::config::{SimMocapConfig, SimMocapOutage};
use flockd::mocap::sim::SimMocapSource;
use flockd::mocap::MocapSource;
use flockd::model::Vec3;
use flockd::sim::firmware::SimFirmwareParams;
use flockd::sim::world::{SharedWorld, SimDroneSpec, World, WorldError};
use flockd::transport::fault::{Fault, FaultInjector};
use flockd::transport::sim::{LatencyTarget, LatencyWindow, SimRadio, SimRadioConfig};
use flockd::transport::{Destination, RadioAddress, SendOutcome, Transport};

fn address(id: u8) -> RadioAddress {
    RadioAddress([0xE7, 0xE7, 0xE7, 0xE7, id])
}

fn specs() -> Vec<SimDroneSpec> {
    vec![
        SimDroneSpec::new("cf1", address(1), 80, Vec3::new(0.0, 0.0, 0.0)),
        SimDroneSpec::new("cf2", address(2), 80, Vec3::new(1.0, 0.0, 0.0)),
        SimDroneSpec::new("cf3", address(3), 90, Vec3::new(2.0, 0.0, 0.0)),
    ]
}

fn world(seed: u64) -> SharedWorld {
    Arc::new(Mutex::new(
        World::new(&specs(), SimFirmwareParams::default(), seed).unwrap(),
    ))
}

fn takeoff() -> Vec<u8> {
    Uplink::Takeoff(TakeoffLand {
        group_mask: 0,
        height: 1.0,
        yaw: 0.0,
        use_current_yaw: true,
        duration: 1.0,
    })
    .to_bytes()
    .unwrap()
}

fn heights(world: &SharedWorld) -> Vec<f64> {
    world
        .lock()
        .unwrap()
        .true_states()
        .iter()
        .map(|s| s.position.z)
        .collect()
}

#[test]
fn world_rejects_duplicate_addresses_naming_both() {
    let mut s = specs();
    s[1].address = address(1);
    let err = World::new(&s, SimFirmwareParams::default(), 0).unwrap_err();
    assert!(matches!(
        err,
        WorldError::DuplicateAddress {
            first: 0,
            second: 1,
            ..
        }
    ));
    assert!(err.to_string().contains("channel 80"), "{err}");
}

#[test]
fn unicast_is_acked_and_the_answer_comes_in_a_later_ack() {
    let world = world(1);
    let mut radio = SimRadio::new(world.clone(), SimRadioConfig::on_channel(80, 1));
    let query = Uplink::ProtocolVersionQuery.to_bytes().unwrap();
    let now = Duration::ZERO;
    let first = radio
        .send(now, Destination::Unicast(address(2)), &query)
        .unwrap();
    assert!(
        matches!(first, SendOutcome::Acked(ref a) if a.downlink.is_none()),
        "{first:?}"
    );
    let poll = radio
        .send(now, Destination::Unicast(address(2)), &[0xFF])
        .unwrap();
    let SendOutcome::Acked(ack) = poll else {
        panic!("{poll:?}")
    };
    let answer = Downlink::parse(ack.downlink.as_deref().unwrap()).unwrap();
    assert!(matches!(answer, Downlink::ProtocolVersion(v) if v.version == 12));
    // Nobody with address 3 on channel 80 (cf3 listens on 90).
    let none = radio
        .send(now, Destination::Unicast(address(3)), &[0xFF])
        .unwrap();
    assert_eq!(none, SendOutcome::NoAck);
    assert!(radio.stats().unicast_acked >= 2);
}

#[test]
fn broadcast_reaches_every_drone_on_its_channel_only() {
    let world = world(1);
    let mut radio = SimRadio::new(world.clone(), SimRadioConfig::on_channel(80, 1));
    world.lock().unwrap().step(0.1);
    let outcome = radio
        .send(
            Duration::from_millis(100),
            Destination::Broadcast,
            &takeoff(),
        )
        .unwrap();
    assert_eq!(outcome, SendOutcome::Broadcast);
    world.lock().unwrap().step(2.0);
    let z = heights(&world);
    assert!(z[0] > 0.95 && z[1] > 0.95, "{z:?}");
    assert_eq!(z[2], 0.0, "other channel");
}

#[test]
fn latency_windows_delay_one_drone_or_the_whole_radio_while_active() {
    let world = world(1);
    let mut radio = SimRadio::new(world.clone(), SimRadioConfig::on_channel(80, 1));
    let ms = Duration::from_millis;
    radio.add_latency_window(LatencyWindow {
        target: LatencyTarget::Drone(address(1)),
        from: ms(0),
        until: ms(1000),
        extra: ms(500),
    });
    radio.add_latency_window(LatencyWindow {
        target: LatencyTarget::Radio,
        from: ms(3000),
        until: ms(4000),
        extra: ms(400),
    });
    world.lock().unwrap().step(0.1);
    for id in [1, 2] {
        let sent = radio
            .send(ms(100), Destination::Unicast(address(id)), &takeoff())
            .unwrap();
        assert!(matches!(sent, SendOutcome::Acked(_)), "{sent:?}");
    }
    world.lock().unwrap().step(0.3);
    let z = heights(&world);
    assert!(z[1] > 0.0, "cf2 without extra latency has started: {z:?}");
    assert_eq!(z[0], 0.0, "cf1's takeoff is still 500 ms on its way");
    world.lock().unwrap().step(2.5);
    let z = heights(&world);
    assert!(z[0] > 0.95 && z[1] > 0.95, "both took off: {z:?}");

    // A radio-wide window delays broadcasts too; outside every window nothing is delayed.
    let land = Uplink::Land(TakeoffLand {
        group_mask: 0,
        height: 0.0,
        yaw: 0.0,
        use_current_yaw: true,
        duration: 1.0,
    })
    .to_bytes()
    .unwrap();
    let now = ms(3000);
    world.lock().unwrap().step(0.1);
    assert_eq!(
        radio.send(now, Destination::Broadcast, &land).unwrap(),
        SendOutcome::Broadcast
    );
    world.lock().unwrap().step(0.3);
    let z = heights(&world);
    assert!(
        z[0] > 0.95 && z[1] > 0.95,
        "the land is still on its way: {z:?}"
    );
    world.lock().unwrap().step(2.0);
    let z = heights(&world);
    assert!(z[0] < 0.05 && z[1] < 0.05, "landed: {z:?}");
}

#[test]
fn packet_budget_is_counted_in_virtual_time() {
    let world = world(1);
    let mut radio = SimRadio::new(world, SimRadioConfig::on_channel(80, 1));
    let mut sent = 0;
    let mut refused = 0;
    // 2 000 broadcasts offered evenly over one virtual second.
    for i in 0..2000u64 {
        let now = Duration::from_micros(i * 500);
        match radio.send(now, Destination::Broadcast, &[0xFF]).unwrap() {
            SendOutcome::Broadcast => sent += 1,
            SendOutcome::OverBudget => refused += 1,
            other => panic!("{other:?}"),
        }
    }
    // 1 300/s over 1 s plus the initial bucket of 26.
    assert!((1300..=1330).contains(&sent), "sent {sent}");
    assert_eq!(sent + refused, 2000);
    assert_eq!(radio.stats().over_budget, refused);
}

#[test]
fn seeded_loss_uses_retries_and_is_deterministic() {
    let run = |seed| {
        let world = world(1);
        let mut config = SimRadioConfig::on_channel(80, seed);
        config.uplink_loss = 0.4;
        config.ack_loss = 0.2;
        let mut radio = SimRadio::new(world, config);
        (0..300u64)
            .map(|i| {
                let now = Duration::from_millis(i * 5);
                radio
                    .send(now, Destination::Unicast(address(1)), &[0xFF])
                    .unwrap()
            })
            .collect::<Vec<_>>()
    };
    let a = run(7);
    assert_eq!(a, run(7));
    assert_ne!(a, run(8));
    let retried = a
        .iter()
        .filter(|o| matches!(o, SendOutcome::Acked(ack) if ack.retries > 0))
        .count();
    let lost = a.iter().filter(|o| **o == SendOutcome::NoAck).count();
    assert!(retried > 50, "retried {retried}");
    // P(4 attempts all fail) = (1 - 0.6·0.8)^4 ≈ 7 %.
    assert!((5..=50).contains(&lost), "lost {lost}");
}

#[test]
fn link_cut_stops_unicast_and_broadcast_for_one_drone_then_heals() {
    let world = world(1);
    let radio = SimRadio::new(world.clone(), SimRadioConfig::on_channel(80, 1));
    let cut = Fault::LinkCut {
        address: address(1),
        from: Duration::from_millis(100),
        until: Some(Duration::from_millis(3000)),
    };
    let mut radio = FaultInjector::new(radio, vec![cut], 5);
    assert!(radio.connect(Duration::ZERO, address(1)).unwrap());
    assert!(radio.connect(Duration::ZERO, address(2)).unwrap());
    let t = Duration::from_millis(200);
    world.lock().unwrap().step(0.2);
    assert_eq!(
        radio
            .send(t, Destination::Unicast(address(1)), &[0xFF])
            .unwrap(),
        SendOutcome::NoAck
    );
    assert!(matches!(
        radio
            .send(t, Destination::Unicast(address(2)), &[0xFF])
            .unwrap(),
        SendOutcome::Acked(_)
    ));
    radio.send(t, Destination::Broadcast, &takeoff()).unwrap();
    world.lock().unwrap().step(1.5);
    let z = heights(&world);
    assert_eq!(z[0], 0.0, "cut drone did not hear the broadcast");
    assert!(z[1] > 0.95);
    // The inner radio's link-loss clock saw no ack for cf1 since connecting.
    let t = Duration::from_millis(1700);
    radio
        .send(t, Destination::Unicast(address(2)), &[0xFF])
        .unwrap();
    assert_eq!(radio.lost_links(t), vec![address(1)]);
    // After the cut it hears broadcasts again.
    let t = Duration::from_millis(3100);
    world.lock().unwrap().step(1.4);
    assert!(matches!(
        radio
            .send(t, Destination::Unicast(address(1)), &[0xFF])
            .unwrap(),
        SendOutcome::Acked(_)
    ));
    radio.send(t, Destination::Broadcast, &takeoff()).unwrap();
    world.lock().unwrap().step(1.5);
    assert!(heights(&world)[0] > 0.95);
    assert!(radio.fault_stats().unicast_dropped >= 1);
}

#[test]
fn loss_burst_drops_everything_in_its_window() {
    let world = world(1);
    let radio = SimRadio::new(world, SimRadioConfig::on_channel(80, 1));
    let burst = Fault::LossBurst {
        from: Duration::from_millis(100),
        until: Duration::from_millis(200),
        probability: 1.0,
    };
    let mut radio = FaultInjector::new(radio, vec![burst], 5);
    let outcome = |radio: &mut FaultInjector<SimRadio>, ms| {
        radio
            .send(
                Duration::from_millis(ms),
                Destination::Unicast(address(2)),
                &[0xFF],
            )
            .unwrap()
    };
    assert!(matches!(outcome(&mut radio, 50), SendOutcome::Acked(_)));
    for ms in 100..200 {
        assert_eq!(outcome(&mut radio, ms), SendOutcome::NoAck);
    }
    assert!(matches!(outcome(&mut radio, 200), SendOutcome::Acked(_)));
}

#[test]
fn mocap_frames_have_rate_latency_and_scheduled_outages() {
    let world = world(3);
    let config = SimMocapConfig {
        rate_hz: 100.0,
        latency_ms: 5.0,
        position_noise_m: 0.001,
        outages: vec![SimMocapOutage {
            body: "cf2".into(),
            from_s: 1.0,
            until_s: Some(2.0),
        }],
        ..SimMocapConfig::default()
    };
    let mut mocap = SimMocapSource::new(world.clone(), config, 11).unwrap();
    let mut frames = Vec::new();
    for _ in 0..3000 {
        world.lock().unwrap().step(0.001);
        let now = world.lock().unwrap().time();
        frames.extend(mocap.poll(now).unwrap());
    }
    // Exposures at 0, 10, …, 2990 ms; the last delivered at 2995 ms → 300 frames.
    assert_eq!(frames.len(), 300);
    for (k, f) in frames.iter().enumerate() {
        assert_eq!(f.frame_number, k as u64);
        let t = f.source_time_s.unwrap();
        assert!((t - k as f64 * 0.01).abs() < 1e-9);
        assert_eq!(
            f.received_at,
            Duration::from_secs_f64(t) + Duration::from_millis(5)
        );
        let names: Vec<&str> = f.bodies.iter().map(|b| b.name.as_str()).collect();
        // Float32 values, as a mocap system's wire carries them.
        for b in &f.bodies {
            let q = b.orientation.unwrap();
            for c in b.position.iter().chain(q.coords.iter()) {
                assert_eq!(f64::from(*c as f32), *c, "{} at {t}", b.name);
            }
        }
        if (1.0..2.0).contains(&t) {
            assert_eq!(names, vec!["cf1", "cf3"], "t {t}");
        } else {
            assert_eq!(names, vec!["cf1", "cf2", "cf3"], "t {t}");
        }
    }
    let cf2 = &frames[0].bodies[1];
    assert_eq!(cf2.id, Some(2));
    let error = (cf2.position - Vec3::new(1.0, 0.0, 0.0)).norm();
    assert!(error > 0.0 && error < 0.01, "noise {error}");
    assert_eq!(mocap.mocap().skipped_exposures(), 0);
}

#[test]
fn mocap_dropouts_and_noise_are_deterministic_for_a_seed() {
    let run = |seed| {
        let world = world(3);
        let config = SimMocapConfig {
            dropout_probability: 0.3,
            ..SimMocapConfig::default()
        };
        let mut mocap = SimMocapSource::new(world.clone(), config, seed).unwrap();
        let mut frames = Vec::new();
        for _ in 0..500 {
            world.lock().unwrap().step(0.002);
            let now = world.lock().unwrap().time();
            frames.extend(mocap.poll(now).unwrap());
        }
        frames
    };
    let a = run(1);
    assert_eq!(a, run(1));
    assert_ne!(a, run(2));
    let bodies: usize = a.iter().map(|f| f.bodies.len()).sum();
    let expected = a.len() * 3;
    let kept = bodies as f64 / expected as f64;
    assert!((0.6..0.8).contains(&kept), "kept {kept}");
}

#[test]
fn bad_mocap_config_is_refused_with_the_key() {
    let world = world(1);
    let config = SimMocapConfig {
        rate_hz: 0.0,
        ..SimMocapConfig::default()
    };
    let err = SimMocapSource::new(world, config, 0).err().unwrap();
    assert!(err.to_string().contains("mocap.rate_hz"), "{err}");
}
