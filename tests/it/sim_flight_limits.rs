//! Kinematic limits on the whole streamed trajectory (virtual time): with
//! `limits.max_speed_m_s = 0.2` the default 10-drone flight streams setpoints whose
//! positions, velocities and accelerations all respect the speed and acceleration limits and
//! the geofence, and the simulated drones fly within them (measured on their mocap track:
//! noise-free mocap at 100 Hz, tracker snapshots at 100 Hz), over several seeds.

use flockd::config::FlockdConfig;
use flockd::drive::sim::{run_sim, SimOptions, SimReport};
use flockd::mocap::config::MocapConfig;
use flockd::model::Vec3;
use flockd::station::flight::SwarmPhase;
use flockd::station::io::StationEvent;
use flockd::station::streamer::SetpointShaper;

const MAX_SPEED: f64 = 0.2;
const MAX_ACCELERATION: f64 = 1.0;

/// Flights the test covers: the default seed and three whose drones flew past the limit
/// after sharp turns before the shaper lowered its cap while the stream turns.
const SEEDS: [u64; 4] = [1, 4, 5, 7];

fn fly(seed: u64) -> (FlockdConfig, SimReport) {
    let mut config = FlockdConfig::default_config().unwrap();
    config.sim.seed = seed;
    config.limits.max_speed_m_s = MAX_SPEED;
    config.limits.max_acceleration_m_s2 = MAX_ACCELERATION;
    config.rates.status_hz = 100.0;
    let MocapConfig::Sim(mocap) = &mut config.mocap else {
        panic!("the default config uses the simulated mocap");
    };
    mocap.position_noise_m = 0.0;
    config.validate().expect("valid config");
    let options = SimOptions {
        mission_s: Some(10.0),
        keep_events: true,
        ..SimOptions::default()
    };
    let r = run_sim(&config, &options).expect("sim run");
    print!("{}", flockd::cli::sim::summary(&r));
    assert!(r.finished);
    assert_eq!(r.failsafe_events, 0);
    (config, r)
}

/// (start, end) of the flock phase, s.
fn flock_window(r: &SimReport) -> (f64, f64) {
    let start = r.phase_time(SwarmPhase::Flock).expect("flock");
    let end = r.phase_time(SwarmPhase::Land).expect("land");
    (start, end)
}

#[test]
fn streamed_setpoints_and_flown_trajectories_respect_the_limits() {
    for seed in SEEDS {
        println!("seed {seed}");
        check_flight(seed);
    }
}

fn check_flight(seed: u64) {
    let (config, r) = fly(seed);
    let n = config.drones.len();
    let (start, end) = flock_window(&r);
    let fence = (config.geofence.min_vec(), config.geofence.max_vec());

    // Streamed setpoints: consecutive ones of each drone.
    let mut last: Vec<Option<(f64, Vec3, Vec3)>> = vec![None; n];
    let (mut max_step_speed, mut max_speed, mut max_accel, mut max_dv) = (0f64, 0f64, 0f64, 0f64);
    let mut streamed = 0;
    for (t, e) in &r.events {
        let StationEvent::Setpoints { setpoints, .. } = e else {
            continue;
        };
        for s in setpoints {
            let sp = &s.setpoint;
            assert!(
                (0..3).all(|k| sp.position[k] >= fence.0[k] && sp.position[k] <= fence.1[k]),
                "outside the geofence: {sp:?}"
            );
            max_speed = max_speed.max(sp.velocity.norm());
            max_accel = max_accel.max(sp.acceleration.norm());
            if let Some((t0, p0, v0)) = last[s.drone.0] {
                let dt = t - t0;
                max_step_speed = max_step_speed.max((sp.position - p0).norm() / dt);
                max_dv = max_dv.max((sp.velocity - v0).norm() / dt);
            }
            last[s.drone.0] = Some((*t, sp.position, sp.velocity));
            streamed += 1;
        }
    }
    assert!(streamed > 10 * 50 * 9, "{streamed} setpoints");
    let tol = 1e-6;
    assert!(max_speed <= MAX_SPEED + tol, "setpoint speed {max_speed}");
    assert!(
        max_step_speed <= MAX_SPEED + tol,
        "setpoint position speed {max_step_speed}"
    );
    assert!(
        max_accel <= MAX_ACCELERATION + tol,
        "setpoint acceleration {max_accel}"
    );
    assert!(
        max_dv <= MAX_ACCELERATION + tol,
        "setpoint velocity change {max_dv}"
    );
    // The speed cap below the limit is reached: the flock wants to go faster.
    let cap = (1.0 - SetpointShaper::SPEED_HEADROOM) * MAX_SPEED;
    assert!(max_step_speed > 0.95 * cap, "{max_step_speed}");
    assert!(max_step_speed <= cap + tol, "{max_step_speed}");

    // Flown: the measured mocap positions of every drone, 100 Hz, during the flock (after
    // the first second, which still carries the takeoff's settling).
    let mut track: Vec<Vec<(f64, Vec3)>> = vec![Vec::new(); n];
    for (t, e) in &r.events {
        let StationEvent::Tracker { tracks, .. } = e else {
            continue;
        };
        for s in tracks {
            let (Some(p), Some(age)) = (s.measured, s.age_s) else {
                continue;
            };
            let sampled = t - age;
            let series = &mut track[s.drone.0];
            if sampled > start + 1.0
                && sampled < end
                && series.last().is_none_or(|(t0, _)| sampled > t0 + 1e-6)
            {
                series.push((sampled, p));
            }
        }
    }
    let (mut flown_speed, mut flown_accel) = (0f64, 0f64);
    let mut all_speeds = Vec::new();
    for series in &track {
        assert!(series.len() > 100);
        let v: Vec<(f64, Vec3)> = series
            .windows(2)
            .map(|w| {
                (
                    0.5 * (w[0].0 + w[1].0),
                    (w[1].1 - w[0].1) / (w[1].0 - w[0].0),
                )
            })
            .collect();
        for w in v.windows(2) {
            flown_accel = flown_accel.max((w[1].1 - w[0].1).norm() / (w[1].0 - w[0].0));
        }
        all_speeds.extend(v.iter().map(|(_, v)| v.norm()));
        flown_speed = flown_speed.max(v.iter().map(|(_, v)| v.norm()).fold(0.0, f64::max));
    }
    all_speeds.sort_by(f64::total_cmp);
    let percentile = |q: f64| all_speeds[((all_speeds.len() - 1) as f64 * q) as usize];
    let (median, p99) = (percentile(0.5), percentile(0.99));
    println!(
        "flown: speed median {median:.3} m/s, p99 {p99:.3} m/s, max {flown_speed:.3} m/s; max acceleration {flown_accel:.3} m/s²"
    );
    // The flown speed and acceleration stay within the limits: the shaper approaches its cap
    // gently, leaves `SetpointShaper::SPEED_HEADROOM` of the limit for the drone's own
    // overshoot, lowers the cap while the stream turns (`TURN_HEADROOM_SHARE`) and sends half
    // the acceleration as feed-forward (see `station::streamer`). Without the turn
    // headroom, seeds 4, 5 and 7 flew at 0.203, 0.215 and 0.210 m/s.
    assert!(median <= MAX_SPEED, "median flown speed {median}");
    assert!(p99 <= MAX_SPEED, "p99 flown speed {p99}");
    assert!(flown_speed <= MAX_SPEED, "flown at {flown_speed} m/s");
    assert!(
        flown_accel <= MAX_ACCELERATION,
        "flown acceleration {flown_accel} m/s²"
    );
}
