//! `flockd sim-check`'s flight: takeoff, streamed full-state circle and landing over CRTP
//! on the loopback transport; and world determinism for a seed.

use flockd::cli::sim_check::{fly_check, SimCheckArgs};
use flockd::model::Vec3;
use flockd::sim::firmware::estimator::EstimatorMode;
use flockd::sim::firmware::SimFirmwareParams;
use flockd::sim::world::{SimDroneSpec, World};
use flockd::transport::RadioAddress;

#[test]
fn check_flight_passes_with_mm_tracking() {
    let args = SimCheckArgs {
        drones: 2,
        circle_s: 6.0,
        ..SimCheckArgs::default()
    };
    let report = fly_check(&args).unwrap();
    assert!(report.passed, "{report:?}");
    assert_eq!(report.param_answers_ok, 6);
    for (name, rms, max) in &report.tracking {
        // r = 0.5 m at 1 rad/s: the reference 5.2 mm RMS of a 1 m circle at
        // 1 rad/s, scaled linearly, is ≈ 3 mm, plus mocap noise.
        assert!(*rms > 0.0005 && *rms < 0.008, "{name}: RMS {rms}");
        assert!(*max < 0.02, "{name}: max {max}");
    }
    assert_eq!(report.landed, vec![true, true]);
    assert_eq!(report.locked, vec![false, false]);
    // Same seed, same flight.
    assert_eq!(fly_check(&args).unwrap(), report);
}

#[test]
fn tight_threshold_fails() {
    let args = SimCheckArgs {
        drones: 1,
        circle_s: 4.0,
        max_rms_m: 0.0001,
        ..SimCheckArgs::default()
    };
    assert!(!fly_check(&args).unwrap().passed);
}

#[test]
fn bad_arguments_are_errors_naming_the_flag() {
    let args = SimCheckArgs {
        radius: -1.0,
        ..SimCheckArgs::default()
    };
    let err = fly_check(&args).unwrap_err().to_string();
    assert!(err.contains("--radius"), "{err}");
}

fn noisy_world(seed: u64) -> World {
    let specs: Vec<SimDroneSpec> = (0..3u8)
        .map(|i| {
            SimDroneSpec::new(
                &format!("cf{i}"),
                RadioAddress([0xE7, 0xE7, 0xE7, 0xE7, i + 1]),
                80,
                Vec3::new(f64::from(i), 0.0, 0.0),
            )
        })
        .collect();
    let mut params = SimFirmwareParams::default();
    params.estimator.mode = EstimatorMode::ExternalPose;
    World::new(&specs, params, seed).unwrap()
}

#[test]
fn world_is_bit_identical_for_a_seed() {
    let run = |seed| {
        let mut world = noisy_world(seed);
        let takeoff =
            firmware_protocol::wire::Uplink::Takeoff(firmware_protocol::wire::TakeoffLand {
                group_mask: 0,
                height: 1.0,
                yaw: 0.0,
                use_current_yaw: true,
                duration: 1.0,
            })
            .to_bytes()
            .unwrap();
        world.step(0.1);
        world.broadcast(80, &takeoff, std::time::Duration::ZERO);
        // No mocap: the estimates drift with each drone's own seeded IMU noise.
        world.step(2.0);
        (
            world.true_states(),
            world
                .drones()
                .iter()
                .map(|d| d.firmware.estimate().position)
                .collect::<Vec<_>>(),
        )
    };
    let a = run(42);
    assert_eq!(a, run(42));
    assert_ne!(a.1, run(43).1);
}
