//! The simulated firmware's high-level go-to driven by encoded CRTP bytes (virtual time), as
//! trajectory mode uses it: chained linear go-tos, one per 200 ms period with a 300 ms
//! duration, are flown as straight lines at constant speed that join without a position
//! jump; a smooth go-to sent while moving starts from the running plan (no velocity jump)
//! and ends at rest at its target.

use firmware_protocol::wire::{Downlink, GoTo, TakeoffLand, Uplink};
use flockd::model::Vec3;
use flockd::sim::firmware::{SimCrazyflie, SimFirmwareParams};
use flockd::transport::RadioAddress;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn hovering_drone() -> SimCrazyflie {
    let mut cf = SimCrazyflie::new(
        RadioAddress([0xE7, 0xE7, 0xE7, 0xE7, 0x07]),
        Vec3::new(0.0, 0.0, 0.0),
        SimFirmwareParams::default(),
        ChaCha8Rng::seed_from_u64(3),
    );
    cf.run_ms(100);
    send(
        &mut cf,
        Uplink::Takeoff(TakeoffLand {
            group_mask: 0,
            height: 1.0,
            yaw: 0.0,
            use_current_yaw: false,
            duration: 2.0,
        }),
    );
    cf.run_ms(3000);
    cf
}

/// Hand one packet to the firmware; every high-level answer that comes down must say ok.
fn send(cf: &mut SimCrazyflie, packet: Uplink) {
    cf.handle_crtp(&packet.to_bytes().expect("test packets encode"));
    for _ in 0..8 {
        let ack = cf.handle_uplink(&[0xFF]);
        match Downlink::parse(&ack).expect("valid downlink") {
            Downlink::Null => break,
            Downlink::HlAnswer(a) => assert_eq!(a.errno, 0, "answer {a:?}"),
            _ => {}
        }
    }
}

fn go_to(position: Vec3, duration: f32, linear: bool) -> Uplink {
    Uplink::GoTo(GoTo {
        group_mask: 0,
        relative: false,
        linear,
        position: [position.x as f32, position.y as f32, position.z as f32],
        yaw: 0.0,
        duration,
    })
}

#[test]
fn chained_linear_go_tos_fly_the_lines_and_join_without_jumps() {
    let mut cf = hovering_drone();
    let start = cf.commander().setpoint().position;
    // A curve sampled every 200 ms: each go-to flies from where the last one has got to
    // towards the next sample, its target 1.5 periods along the line.
    let curve = |k: u32| {
        let s = f64::from(k) * 0.2;
        start + Vec3::new(0.4 * s, 0.3 * (s * 1.5).sin(), 0.0)
    };
    let mut worst_line: f64 = 0.0;
    let mut worst_end: f64 = 0.0;
    let mut from = start;
    for k in 0..15u32 {
        let end = curve(k + 1);
        let target = from + (end - from) * 1.5;
        send(&mut cf, go_to(target, 0.3, true));
        let velocity = (target - from) / 0.3;
        for ms in 1..=200u32 {
            cf.step_tick();
            let sp = cf.commander().setpoint();
            // The commander holds the high-level commander's last 10 ms evaluation, so the
            // setpoint is the line up to 10 ms behind.
            let t = f64::from(ms) / 1000.0;
            let behind = (sp.position - (from + velocity * t)).norm();
            worst_line = worst_line.max(behind);
            if ms >= 10 {
                assert!(
                    (sp.velocity - velocity).norm() < 1e-3,
                    "period {k} at {ms} ms: {} vs {velocity}",
                    sp.velocity
                );
                assert!(sp.acceleration.norm() < 1e-4);
            }
        }
        // 200 ms along the line the go-to is at the curve sample: the next go-to starts
        // there (the firmware takes its start from its running plan).
        from += velocity * 0.2;
        worst_end = worst_end.max((from - end).norm());
    }
    let line_speed = 1.0; // m/s: an upper bound of the curve's speed
    assert!(
        worst_line <= line_speed * 0.011,
        "off the line by {worst_line} m"
    );
    assert!(worst_end < 1e-6, "off the curve by {worst_end} m");
    // The drone itself follows: within 5 cm of its setpoint while moving at ≤ 0.6 m/s.
    let flown = cf.true_state().position;
    assert!((flown - from).norm() < 0.05, "{flown} vs {from}");
    // Without a next go-to the last one ends and holds its target.
    cf.run_ms(500);
    let held = cf.commander().setpoint();
    assert_eq!(held.velocity, Vec3::zeros());
}

#[test]
fn a_smooth_go_to_while_moving_keeps_the_velocity_and_ends_at_rest() {
    let mut cf = hovering_drone();
    let start = cf.commander().setpoint().position;
    send(&mut cf, go_to(start + Vec3::new(1.0, 0.0, 0.0), 2.0, false));
    cf.run_ms(700);
    let before = *cf.commander().setpoint();
    assert!(before.velocity.x > 0.3, "{}", before.velocity);
    let target = start + Vec3::new(0.5, 0.8, 0.0);
    send(&mut cf, go_to(target, 2.0, false));
    cf.run_ms(10);
    let after = *cf.commander().setpoint();
    // One 10 ms evaluation later: the velocity moved by no more than the acceleration
    // allows, instead of restarting from rest.
    assert!(
        (after.velocity - before.velocity).norm() < 0.1,
        "{} → {}",
        before.velocity,
        after.velocity
    );
    cf.run_ms(2500);
    let end = *cf.commander().setpoint();
    assert!((end.position - target).norm() < 1e-4, "{}", end.position);
    assert_eq!(end.velocity, Vec3::zeros());
    assert!((cf.true_state().position - target).norm() < 0.03);
}
