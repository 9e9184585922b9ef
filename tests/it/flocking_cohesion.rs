//! The `flockd` preset holds together: 50 robots in 2D and in 3D end as one component at a
//! safe spacing, and a migrating flock travels as one, aligned. Point-mass swarm, virtual
//! time (no timing assertions); the starts are denser than the paper's so that the runs
//! are short.

use flockd::flocking::metrics::{quantile, SwarmMetrics};
use flockd::flocking::pointmass::{initial_states, PointMassSwarm};
use flockd::flocking::{build_controller, ControllerConfig, RoostPath};
use flockd::model::Vec3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

struct Run {
    /// (time s, metrics) every period.
    samples: Vec<(f64, SwarmMetrics)>,
    /// Every robot's nearest-neighbour distance over the last `window_s`.
    nearest_in_window: Vec<f64>,
    collision_substeps: usize,
    /// Smallest pair distance on any sub-step from 5 s on (the random start is only
    /// ≥ 0.5 m apart).
    min_separation: f64,
}

#[allow(clippy::too_many_arguments)]
fn fly(
    n: usize,
    dims: usize,
    k: usize,
    d_u: f64,
    arena: f64,
    seed: u64,
    seconds: f64,
    window_s: f64,
    roost: &RoostPath,
) -> Run {
    let mut cfg = ControllerConfig {
        k,
        dims,
        ..ControllerConfig::default()
    };
    cfg.params.d_u = Some(d_u);
    let mut ctl = build_controller(&cfg, n).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut swarm = PointMassSwarm::new(initial_states(n, dims, arena, 0.5, &mut rng).unwrap(), 4);
    let period = ctl.planning_period_s();
    let periods = (seconds / period).round() as usize;
    let mut run = Run {
        samples: Vec::new(),
        nearest_in_window: Vec::new(),
        collision_substeps: 0,
        min_separation: f64::INFINITY,
    };
    for tick in 0..periods {
        ctl.set_roost(roost.at(tick as f64 * period));
        let plan = ctl.plan(&swarm.robots, &mut rng);
        let outcome = swarm.advance(&plan, period).unwrap();
        run.collision_substeps += outcome.collision_substeps;
        if tick as f64 * period >= 5.0 {
            run.min_separation = run.min_separation.min(outcome.minimum_separation);
        }
        let t = (tick + 1) as f64 * period;
        let positions = swarm.positions();
        if t > seconds - window_s {
            run.nearest_in_window
                .extend(flockd::flocking::metrics::nearest_distances(&positions));
        }
        run.samples
            .push((t, SwarmMetrics::measure(&positions, &swarm.velocities(), k)));
    }
    run
}

fn window(run: &Run, from_s: f64) -> Vec<&SwarmMetrics> {
    run.samples
        .iter()
        .filter(|(t, _)| *t > from_s)
        .map(|(_, m)| m)
        .collect()
}

fn assert_one_component(tail: &[&SwarmMetrics], what: &str) {
    for m in tail {
        assert_eq!(
            (m.components, m.cohesion_components),
            (1, 1),
            "{what}: fragmented (k-NN, cohesion components)"
        );
    }
}

fn assert_cohesive_and_separated(run: &Run, from_s: f64, what: &str) {
    assert_eq!(run.collision_substeps, 0, "{what}: collisions");
    assert!(
        run.min_separation >= 0.8,
        "{what}: d_min {} m",
        run.min_separation
    );
    let p01 = quantile(&run.nearest_in_window, 0.01);
    assert!(p01 >= 1.0, "{what}: 1st percentile spacing {p01} m");
    let tail = window(run, from_s);
    assert_one_component(&tail, what);
    let d_nn = tail
        .iter()
        .map(|m| m.nearest_neighbour_spacing)
        .sum::<f64>()
        / tail.len() as f64;
    assert!(
        (1.2..=2.0).contains(&d_nn),
        "{what}: d_nn {d_nn} m, the Morse minimum is 1.648 m"
    );
    let dv = tail
        .iter()
        .map(|m| m.neighbour_velocity_difference)
        .sum::<f64>()
        / tail.len() as f64;
    assert!(dv < 0.1, "{what}: D_v^nb {dv} m/s");
}

#[test]
fn fifty_robots_in_the_plane_form_one_spaced_flock() {
    let roost = RoostPath::Fixed(Vec3::zeros());
    let run = fly(50, 2, 5, 0.5, 25.0, 0, 40.0, 10.0, &roost);
    assert_cohesive_and_separated(&run, 30.0, "2D");
    // Compact: every robot within a disc a hexagonal packing of 50 at 2 m would fill.
    let tail = window(&run, 30.0);
    let r_max = tail
        .iter()
        .map(|m| m.max_centroid_distance)
        .fold(0.0, f64::max);
    assert!(
        r_max < 9.0,
        "2D: farthest robot {r_max} m from the centroid"
    );
}

#[test]
fn fifty_robots_in_space_form_one_spaced_flock() {
    let roost = RoostPath::Fixed(Vec3::zeros());
    let run = fly(50, 3, 7, 0.5, 12.0, 1, 30.0, 10.0, &roost);
    assert_cohesive_and_separated(&run, 20.0, "3D");
}

#[test]
fn a_migrating_flock_travels_as_one_aligned_group() {
    let velocity = Vec3::new(0.3, 0.2, 0.0);
    let roost = RoostPath::new_migration(Vec3::zeros(), velocity).unwrap();
    let run = fly(30, 2, 5, 0.5, 15.0, 2, 50.0, 15.0, &roost);
    assert_eq!(run.collision_substeps, 0);
    assert!(run.min_separation >= 0.8, "d_min {}", run.min_separation);
    let tail = window(&run, 35.0);
    assert_one_component(&tail, "migrating");
    for m in &tail {
        let order = m
            .moving_order_parameter
            .expect("the flock moves while the roost migrates");
        assert!(order >= 0.9, "order {order}");
        // It keeps up with the roost: mean speed near the migration speed.
        assert!(
            (m.mean_speed - velocity.norm()).abs() < 0.15,
            "mean speed {} vs {}",
            m.mean_speed,
            velocity.norm()
        );
    }
}
