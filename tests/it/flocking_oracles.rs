//! Flocking oracles as behaviour tests on the point-mass swarm: the spacing, separation,
//! cohesion and alignment a code-faithful MFA prototype reached on the 2D ideal double
//! integrator (5 Hz, 60 s, last 20 s), e.g. d_nn ≈ 1.60 m for N = 10, k = 3 (virtual time:
//! 60 s of a 10-robot swarm at 5 Hz is 300 planning periods).

use flockd::flocking::metrics::SwarmMetrics;
use flockd::flocking::pointmass::{initial_states, PointMassSwarm};
use flockd::flocking::{build_controller, ControllerConfig, ControllerKind, Preset};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

struct Run {
    /// (time s, metrics) every period.
    samples: Vec<(f64, SwarmMetrics)>,
    collision_substeps: usize,
    min_separation: f64,
}

fn fly(
    controller: ControllerKind,
    preset: Preset,
    n: usize,
    k: usize,
    seed: u64,
    seconds: f64,
) -> Run {
    let cfg = ControllerConfig {
        controller,
        preset,
        k,
        ..ControllerConfig::default()
    };
    let mut ctl = build_controller(&cfg, n).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut swarm = PointMassSwarm::new(initial_states(n, 2, 20.0, 0.5, &mut rng).unwrap(), 10);
    let period = ctl.planning_period_s();
    let mut run = Run {
        samples: Vec::new(),
        collision_substeps: 0,
        min_separation: f64::INFINITY,
    };
    let periods = (seconds / period).round() as usize;
    for tick in 1..=periods {
        let plan = ctl.plan(&swarm.robots, &mut rng);
        let outcome = swarm.advance(&plan, period).unwrap();
        run.collision_substeps += outcome.collision_substeps;
        run.min_separation = run.min_separation.min(outcome.minimum_separation);
        run.samples.push((
            tick as f64 * period,
            SwarmMetrics::measure(&swarm.positions(), &swarm.velocities(), k),
        ));
    }
    run
}

fn mean_over(run: &Run, from_s: f64, f: impl Fn(&SwarmMetrics) -> f64) -> f64 {
    let xs: Vec<f64> = run
        .samples
        .iter()
        .filter(|(t, _)| *t >= from_s)
        .map(|(_, m)| f(m))
        .collect();
    xs.iter().sum::<f64>() / xs.len() as f64
}

fn first_time_below(run: &Run, threshold: f64, f: impl Fn(&SwarmMetrics) -> f64) -> Option<f64> {
    run.samples
        .iter()
        .find(|(_, m)| f(m) < threshold)
        .map(|(t, _)| *t)
}

#[test]
fn flockd_preset_ten_robots_k3_flocks_without_collisions() {
    for seed in 0..3 {
        let run = fly(ControllerKind::Mfa, Preset::Flockd, 10, 3, seed, 60.0);
        assert_eq!(run.collision_substeps, 0, "seed {seed}");
        assert!(
            run.min_separation >= 0.5,
            "seed {seed}: d_min {}",
            run.min_separation
        );
        for (t, m) in &run.samples {
            if *t >= 40.0 {
                assert_eq!(m.components, 1, "seed {seed} fragmented at {t} s");
            }
        }
        // Spacing settles near the static minimum of Σψ on the k-NN graph (1.60 m for k = 3).
        let d_nn = mean_over(&run, 40.0, |m| m.nearest_neighbour_spacing);
        assert!((d_nn - 1.60).abs() < 0.25, "seed {seed}: d_nn {d_nn}");
        // Neighbour velocity difference below 0.2 m/s by 40 s, and it stays there.
        let dv = mean_over(&run, 40.0, |m| m.neighbour_velocity_difference);
        assert!(dv < 0.2, "seed {seed}: D_v^nb {dv}");
        assert!(first_time_below(&run, 0.2, |m| m.neighbour_velocity_difference).unwrap() <= 40.0);
    }
}

#[test]
fn released_preset_spacing_matches_the_code_faithful_oracle() {
    let run = fly(ControllerKind::Mfa, Preset::Released, 10, 3, 0, 60.0);
    assert_eq!(run.collision_substeps, 0);
    let d_nn = mean_over(&run, 40.0, |m| m.nearest_neighbour_spacing);
    assert!((d_nn - 1.60).abs() < 0.2, "d_nn {d_nn}");
    assert_eq!(run.samples.last().unwrap().1.components, 1);
}

#[test]
fn vicsek_aligns_faster_but_does_not_cohere() {
    for seed in 0..2 {
        let mfa = fly(ControllerKind::Mfa, Preset::Flockd, 10, 3, seed, 60.0);
        let vicsek = fly(ControllerKind::Vicsek, Preset::Flockd, 10, 3, seed, 60.0);
        let global_dv = |m: &SwarmMetrics| m.velocity_difference;
        // Vicsek reaches a common heading sooner…
        let t_vicsek = first_time_below(&vicsek, 0.2, global_dv).expect("Vicsek aligns");
        let t_mfa = first_time_below(&mfa, 0.2, global_dv).expect("MFA aligns");
        assert!(
            t_vicsek < t_mfa,
            "seed {seed}: Vicsek {t_vicsek} s vs MFA {t_mfa} s"
        );
        assert!(
            t_vicsek <= 5.0,
            "seed {seed}: Vicsek aligned only at {t_vicsek} s"
        );
        // …but keeps its initial spread, while MFA gathers at Morse spacing.
        let spread_vicsek = mean_over(&vicsek, 40.0, |m| m.average_distance);
        let spread_mfa = mean_over(&mfa, 40.0, |m| m.average_distance);
        let start = vicsek.samples[0].1.average_distance;
        assert!(
            spread_vicsek > 0.8 * start,
            "seed {seed}: Vicsek contracted to {spread_vicsek}"
        );
        assert!(
            spread_mfa < 0.6 * spread_vicsek,
            "seed {seed}: MFA {spread_mfa} vs Vicsek {spread_vicsek}"
        );
    }
}

#[test]
fn boids_and_olfati_saber_run_on_the_same_interface() {
    for kind in [ControllerKind::Boids, ControllerKind::OlfatiSaber] {
        let run = fly(kind, Preset::Flockd, 10, 3, 0, 30.0);
        assert_eq!(run.collision_substeps, 0, "{kind:?}");
        let start = run.samples[0].1.average_distance;
        let end = run.samples.last().unwrap().1.average_distance;
        assert!(
            end < 0.6 * start,
            "{kind:?} does not cohere: {start} → {end}"
        );
    }
}
