//! The default 10-drone `flockd sim` flight (virtual time): every phase, no collisions, all
//! landed, flocking metrics of the simulated quadrotors consistent with the point-mass
//! swarm flown by the same controller from the same start (the planner inputs of the first
//! flocking period) and with the point-mass flocking oracles (d_nn ≈ 1.60 m and
//! D_v^nb < 0.2 m/s for N = 10, k = 3), and bit-for-bit determinism of the
//! core's events.

use flockd::config::FlockdConfig;
use flockd::drive::sim::{run_sim, SimOptions, SimReport};
use flockd::flocking::metrics::SwarmMetrics;
use flockd::flocking::pointmass::PointMassSwarm;
use flockd::flocking::{build_controller, RobotInput};
use flockd::station::flight::SwarmPhase;
use flockd::station::io::StationEvent;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const MISSION_S: f64 = 30.0;

fn fly_default() -> (FlockdConfig, SimReport) {
    let config = FlockdConfig::default_config().expect("default config");
    let options = SimOptions {
        mission_s: Some(MISSION_S),
        keep_events: true,
        ..SimOptions::default()
    };
    let report = run_sim(&config, &options).expect("sim run");
    (config, report)
}

/// The planner inputs of the first flocking period.
fn first_plan_inputs(r: &SimReport) -> Vec<RobotInput> {
    r.events
        .iter()
        .find_map(|(_, e)| match e {
            StationEvent::Plan { robots, .. } => Some(
                robots
                    .iter()
                    .map(|p| RobotInput {
                        position: p.position,
                        velocity: p.velocity,
                        status: p.status,
                    })
                    .collect(),
            ),
            _ => None,
        })
        .expect("a plan")
}

/// The same controller on ideal double integrators from `robots`, for `seconds`, with the
/// roost of the config's `[flocking.mission]` on the same mission clock.
fn point_mass_reference(
    config: &FlockdConfig,
    robots: Vec<RobotInput>,
    seconds: f64,
) -> SwarmMetrics {
    let cc = config.flocking.clone();
    let n = config.drones.len();
    let mut ctl = build_controller(&cc, n).unwrap();
    let period = 1.0 / config.rates.planning_hz;
    let mut swarm = PointMassSwarm::new(robots, 10);
    let mut rng = ChaCha8Rng::seed_from_u64(config.sim.seed);
    let roost = cc.roost_path().unwrap();
    for tick in 0..(seconds / period).round() as usize {
        ctl.set_roost(roost.at(tick as f64 * period));
        let plan = ctl.plan(&swarm.robots, &mut rng);
        swarm.advance(&plan, period).unwrap();
    }
    SwarmMetrics::measure(&swarm.positions(), &swarm.velocities(), cc.k)
}

#[test]
fn ten_drones_fly_every_phase_without_collisions_and_flock_like_point_masses() {
    let (config, r) = fly_default();
    print!("{}", flockd::cli::sim::summary(&r));
    assert!(r.finished, "the flight did not finish");
    // Every phase in flight order, all but the emergency stop.
    let normal_flight: Vec<SwarmPhase> = SwarmPhase::ALL
        .into_iter()
        .filter(|p| *p != SwarmPhase::EmergencyStop)
        .collect();
    assert_eq!(r.phases_reached, normal_flight);
    assert_eq!(r.collisions, 0);
    assert!(
        r.min_separation_m >= 0.2,
        "min separation {}",
        r.min_separation_m
    );
    assert!(r.all_landed, "{:?}", r.per_drone);
    assert_eq!(r.failsafe_events, 0);
    assert!(
        (r.flock_time_s - MISSION_S).abs() < 0.01,
        "flocked {} s",
        r.flock_time_s
    );
    assert!(
        r.tracking_error_rms_m < 0.05,
        "tracking rms {}",
        r.tracking_error_rms_m
    );

    let m = r.flock_metrics.expect("flock metrics");
    let pm = point_mass_reference(&config, first_plan_inputs(&r), MISSION_S);
    println!("quadrotors: {m:?}\npoint masses: {pm:?}");
    assert_eq!(m.components, 1);
    assert_eq!(m.collisions, 0);
    assert!(
        m.minimum_separation >= 0.5,
        "d_min {}",
        m.minimum_separation
    );
    assert!(
        (m.nearest_neighbour_spacing - pm.nearest_neighbour_spacing).abs() < 0.05,
        "d_nn {} vs point masses {}",
        m.nearest_neighbour_spacing,
        pm.nearest_neighbour_spacing
    );
    assert!(
        (m.average_distance - pm.average_distance).abs() < 0.1,
        "mean distance {} vs point masses {}",
        m.average_distance,
        pm.average_distance
    );
    // Point-mass flocking oracles (N = 10, k = 3): d_nn ≈ 1.60 m, D_v^nb < 0.2 m/s within ~20–40 s.
    assert!(
        (m.nearest_neighbour_spacing - 1.60).abs() < 0.25,
        "d_nn {}",
        m.nearest_neighbour_spacing
    );
    assert!(
        m.neighbour_velocity_difference < 0.2,
        "D_v^nb {}",
        m.neighbour_velocity_difference
    );

    // The radio stayed within its budget with the configured streams.
    let radio = &r.radios[0];
    assert!(radio.peak_packets_per_s as f64 <= radio.budget_packets_per_s + 10.0);
    let n = config.drones.len() as f64;
    assert!(
        (radio.flock_setpoints_per_s - n * config.rates.setpoint_hz).abs()
            < 0.05 * n * config.rates.setpoint_hz
    );
    let pose_packets = (n / 2.0).ceil() * config.rates.pose_hz;
    assert!((radio.flock_poses_per_s - pose_packets).abs() < 0.05 * pose_packets);
}

#[test]
fn the_core_is_deterministic() {
    let config = FlockdConfig::default_config().unwrap();
    let options = SimOptions {
        mission_s: Some(3.0),
        keep_events: true,
        ..SimOptions::default()
    };
    let a = run_sim(&config, &options).unwrap();
    let b = run_sim(&config, &options).unwrap();
    assert!(a.finished && b.finished);
    assert!(a.events.len() > 1000, "{} events", a.events.len());
    let ja = serde_json::to_string(&a.events).unwrap();
    let jb = serde_json::to_string(&b.events).unwrap();
    assert!(
        ja == jb,
        "two runs of the same config produced different events"
    );
}
