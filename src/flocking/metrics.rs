//! Flocking metrics (those of the paper's evaluation, Fig. 4, and more) as pure functions on
//! position/velocity slices.
//!
//! Definitions (N robots, pairs are unordered, i ≠ j):
//! - average inter-robot distance D̄ = mean over pairs ‖p_i − p_j‖ (the paper's Fig. 4c, d);
//! - nearest-neighbour spacing d_nn = mean_i min_j ‖p_i − p_j‖; minimum separation d_min;
//! - velocity difference D_v = mean over pairs ‖v_i − v_j‖ (global) and D_v^nb = mean over
//!   the edges of the symmetrised k-NN graph (the paper's Fig. 4e, f);
//! - Vicsek order parameter φ = ‖Σ v_i‖ / Σ ‖v_i‖ (1 when all move alike; 0 at rest);
//! - collisions: pairs closer than [`COLLISION_DISTANCE_M`] (0.2 m, Crazyflie radius 0.1 m);
//!   near misses: pairs closer than [`NEAR_MISS_DISTANCE_M`] (0.5 m);
//! - connected components of the symmetrised k-NN graph (fragmentation), and cohesion
//!   components: those of the graph of pairs closer than [`COHESION_RANGE_M`] (a swarm spread
//!   evenly over the arena is one k-NN component but many cohesion components);
//! - cohesion about the centroid c = mean p_i: mean and max ‖p_i − c‖ (a swarm cannot look
//!   cohesive by clustering in several tight groups: the max sees the farthest robot);
//! - separation percentiles: the q-quantile of the robots' nearest-neighbour distances
//!   ([`quantile`], linear interpolation between order statistics);
//! - alignment while moving: the order parameter only when the mean speed is at least
//!   [`MOVING_SPEED_FLOOR_M_S`] (`None` otherwise: a swarm at rest, or jittering in place,
//!   has no meaningful heading and must not score on it);
//! - time to converge ([`convergence_time`]): the first sample time from which every later
//!   sample has one k-NN component, one cohesion component and
//!   D_v^nb ≤ [`CONVERGED_VELOCITY_DIFFERENCE_M_S`].
//!
//! Empty or single-robot swarms give 0 (distances, differences) and 1 component per robot.
//!
//! Cost: nearest distances and the k-NN graph come from the k-NN grid
//! ([`super::neighborhood`]), pair counts and cohesion links from cells
//! ([`super::proximity`]): O(n log n) for a spread swarm, with the same results as an
//! all-pairs scan. D̄ and D_v are means over every pair and stay O(n²).

use serde::Serialize;

use super::neighborhood::all_neighbourhoods_sequential;
use super::proximity::for_each_pair_closer_than;
use crate::model::Vec3;

/// Pairs closer than this collide.
pub const COLLISION_DISTANCE_M: f64 = 0.2;
/// Pairs closer than this are near misses.
pub const NEAR_MISS_DISTANCE_M: f64 = 0.5;

/// Mean speed below which [`moving_order_parameter`] is undefined (m/s).
pub const MOVING_SPEED_FLOOR_M_S: f64 = 0.05;
/// Pairs closer than this are linked for cohesion (m; 1.5 × the Morse minimum 1.648 m).
pub const COHESION_RANGE_M: f64 = 2.5;
/// D_v^nb at or below which a single-component swarm counts as converged (m/s).
pub const CONVERGED_VELOCITY_DIFFERENCE_M_S: f64 = 0.1;

fn pair_mean(values: &[Vec3]) -> f64 {
    let n = values.len();
    if n < 2 {
        return 0.0;
    }
    let mut sum = 0.0;
    for i in 0..n {
        for j in i + 1..n {
            sum += (values[i] - values[j]).norm();
        }
    }
    sum / (n * (n - 1) / 2) as f64
}

/// D̄: mean distance over all pairs.
pub fn average_distance(positions: &[Vec3]) -> f64 {
    pair_mean(positions)
}

/// D_v: mean velocity difference over all pairs.
pub fn velocity_difference(velocities: &[Vec3]) -> f64 {
    pair_mean(velocities)
}

/// Each robot's distance to its nearest other robot (robot order; empty below 2 robots).
/// Finite swarms go through the k-NN grid (the same distances as a scan of every pair).
pub fn nearest_distances(positions: &[Vec3]) -> Vec<f64> {
    if positions.len() < 2 {
        return Vec::new();
    }
    if positions.iter().all(|p| p.iter().all(|c| c.is_finite())) {
        return all_neighbourhoods_sequential(positions, 1)
            .iter()
            .map(|hood| (positions[hood[1]] - positions[hood[0]]).norm())
            .collect();
    }
    (0..positions.len())
        .map(|i| {
            positions
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, p)| (p - positions[i]).norm())
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

/// d_nn: mean over robots of the distance to the nearest other robot.
pub fn nearest_neighbour_spacing(positions: &[Vec3]) -> f64 {
    if positions.len() < 2 {
        return 0.0;
    }
    let d = nearest_distances(positions);
    d.iter().sum::<f64>() / d.len() as f64
}

/// d_min: the smallest pair distance.
pub fn minimum_separation(positions: &[Vec3]) -> f64 {
    if positions.len() < 2 {
        return 0.0;
    }
    nearest_distances(positions)
        .into_iter()
        .fold(f64::INFINITY, f64::min)
}

/// The q-quantile (q in [0, 1]) of `values`, linear between order statistics; NaN for
/// an empty slice.
pub fn quantile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (lo, hi) = (rank.floor() as usize, rank.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (rank - lo as f64)
}

/// Mean position (zero for an empty swarm).
pub fn centroid(positions: &[Vec3]) -> Vec3 {
    if positions.is_empty() {
        return Vec3::zeros();
    }
    positions.iter().sum::<Vec3>() / positions.len() as f64
}

/// (mean, max) distance of the robots to their centroid.
pub fn centroid_distances(positions: &[Vec3]) -> (f64, f64) {
    if positions.is_empty() {
        return (0.0, 0.0);
    }
    let c = centroid(positions);
    let d: Vec<f64> = positions.iter().map(|p| (p - c).norm()).collect();
    (
        d.iter().sum::<f64>() / d.len() as f64,
        d.iter().copied().fold(0.0, f64::max),
    )
}

/// Mean speed ‖v_i‖.
pub fn mean_speed(velocities: &[Vec3]) -> f64 {
    if velocities.is_empty() {
        return 0.0;
    }
    velocities.iter().map(|v| v.norm()).sum::<f64>() / velocities.len() as f64
}

/// The order parameter when the swarm moves (mean speed ≥ [`MOVING_SPEED_FLOOR_M_S`]).
pub fn moving_order_parameter(velocities: &[Vec3]) -> Option<f64> {
    (mean_speed(velocities) >= MOVING_SPEED_FLOOR_M_S).then(|| order_parameter(velocities))
}

/// Whether one sample counts as converged: one component and aligned neighbours.
pub fn is_converged(m: &SwarmMetrics) -> bool {
    m.components == 1
        && m.cohesion_components == 1
        && m.neighbour_velocity_difference <= CONVERGED_VELOCITY_DIFFERENCE_M_S
}

/// The first sample time from which every later sample [`is_converged`] (`None` if the last
/// one is not).
pub fn convergence_time(samples: &[(f64, SwarmMetrics)]) -> Option<f64> {
    let mut since = None;
    for (t, m) in samples {
        if is_converged(m) {
            since.get_or_insert(*t);
        } else {
            since = None;
        }
    }
    since
}

/// Number of pairs closer than `distance`.
pub fn pairs_closer_than(positions: &[Vec3], distance: f64) -> usize {
    let mut count = 0;
    for_each_pair_closer_than(positions, distance, |_, _| count += 1);
    count
}

/// Edges {i, j}, i < j, of the symmetrised k-NN graph, sorted.
pub fn knn_edges(positions: &[Vec3], k: usize) -> Vec<(usize, usize)> {
    let mut edges = Vec::new();
    for (i, hood) in all_neighbourhoods_sequential(positions, k)
        .iter()
        .enumerate()
    {
        for &j in hood.iter().skip(1) {
            edges.push((i.min(j), i.max(j)));
        }
    }
    edges.sort_unstable();
    edges.dedup();
    edges
}

/// D_v^nb: mean velocity difference over the symmetrised k-NN edges.
pub fn neighbour_velocity_difference(positions: &[Vec3], velocities: &[Vec3], k: usize) -> f64 {
    let edges = knn_edges(positions, k);
    if edges.is_empty() {
        return 0.0;
    }
    edges
        .iter()
        .map(|&(i, j)| (velocities[i] - velocities[j]).norm())
        .sum::<f64>()
        / edges.len() as f64
}

/// Vicsek order parameter φ = ‖Σ v‖ / Σ ‖v‖ (0 when every robot is at rest).
pub fn order_parameter(velocities: &[Vec3]) -> f64 {
    let total: f64 = velocities.iter().map(|v| v.norm()).sum();
    if total <= 0.0 {
        return 0.0;
    }
    velocities.iter().sum::<Vec3>().norm() / total
}

/// Connected components of the graph on `n` nodes with `edges`.
fn count_components(n: usize, edges: impl IntoIterator<Item = (usize, usize)>) -> usize {
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    for (i, j) in edges {
        let (a, b) = (find(&mut parent, i), find(&mut parent, j));
        if a != b {
            parent[a.max(b)] = a.min(b);
        }
    }
    (0..n).filter(|&i| find(&mut parent, i) == i).count()
}

/// Connected components of the symmetrised k-NN graph.
pub fn components(positions: &[Vec3], k: usize) -> usize {
    count_components(positions.len(), knn_edges(positions, k))
}

/// Connected components of the graph of pairs closer than `range`.
pub fn range_components(positions: &[Vec3], range: f64) -> usize {
    let mut edges = Vec::new();
    for_each_pair_closer_than(positions, range, |i, j| edges.push((i, j)));
    count_components(positions.len(), edges)
}

/// Every metric of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SwarmMetrics {
    pub average_distance: f64,
    pub nearest_neighbour_spacing: f64,
    pub minimum_separation: f64,
    pub velocity_difference: f64,
    pub neighbour_velocity_difference: f64,
    pub order_parameter: f64,
    pub collisions: usize,
    pub near_misses: usize,
    pub components: usize,
    /// Components of the graph of pairs closer than [`COHESION_RANGE_M`].
    pub cohesion_components: usize,
    pub mean_centroid_distance: f64,
    pub max_centroid_distance: f64,
    pub mean_speed: f64,
    /// Order parameter while moving ([`moving_order_parameter`]).
    pub moving_order_parameter: Option<f64>,
}

impl SwarmMetrics {
    /// Measure a swarm; `k` defines the neighbour graph.
    pub fn measure(positions: &[Vec3], velocities: &[Vec3], k: usize) -> Self {
        let (mean_centroid_distance, max_centroid_distance) = centroid_distances(positions);
        Self {
            mean_centroid_distance,
            max_centroid_distance,
            mean_speed: mean_speed(velocities),
            moving_order_parameter: moving_order_parameter(velocities),
            average_distance: average_distance(positions),
            nearest_neighbour_spacing: nearest_neighbour_spacing(positions),
            minimum_separation: minimum_separation(positions),
            velocity_difference: velocity_difference(velocities),
            neighbour_velocity_difference: neighbour_velocity_difference(positions, velocities, k),
            order_parameter: order_parameter(velocities),
            collisions: pairs_closer_than(positions, COLLISION_DISTANCE_M),
            near_misses: pairs_closer_than(positions, NEAR_MISS_DISTANCE_M),
            components: components(positions, k),
            cohesion_components: range_components(positions, COHESION_RANGE_M),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vec3 {
        Vec3::new(x, y, 0.0)
    }

    #[test]
    fn distances_on_a_unit_square() {
        let p = [v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)];
        let expected = (4.0 + 2.0 * 2f64.sqrt()) / 6.0;
        assert!((average_distance(&p) - expected).abs() < 1e-12);
        assert!((nearest_neighbour_spacing(&p) - 1.0).abs() < 1e-12);
        assert!((minimum_separation(&p) - 1.0).abs() < 1e-12);
        assert_eq!(pairs_closer_than(&p, 1.01), 4);
        assert_eq!(components(&p, 1), 1);
    }

    #[test]
    fn velocities_and_order() {
        let same = [v(1.0, 0.0), v(1.0, 0.0), v(1.0, 0.0)];
        assert_eq!(velocity_difference(&same), 0.0);
        assert!((order_parameter(&same) - 1.0).abs() < 1e-12);
        let opposite = [v(1.0, 0.0), v(-1.0, 0.0)];
        assert!((velocity_difference(&opposite) - 2.0).abs() < 1e-12);
        assert!(order_parameter(&opposite) < 1e-12);
        assert_eq!(order_parameter(&[Vec3::zeros(); 3]), 0.0);
        let p = [v(0.0, 0.0), v(1.0, 0.0), v(10.0, 0.0)];
        let vel = [v(0.0, 0.0), v(1.0, 0.0), v(0.0, 0.0)];
        // k = 1 edges: {0,1} and {1,2}: differences 1 and 1.
        assert!((neighbour_velocity_difference(&p, &vel, 1) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn fragmentation_counts_components() {
        let p = [v(0.0, 0.0), v(1.0, 0.0), v(50.0, 0.0), v(51.0, 0.0)];
        assert_eq!(components(&p, 1), 2);
        assert_eq!(components(&p, 2), 1);
        assert_eq!(components(&[], 3), 0);
        // Evenly spread 5 m apart: one k-NN component, but no cohesion at all.
        let spread: Vec<Vec3> = (0..6).map(|i| v(5.0 * i as f64, 0.0)).collect();
        assert_eq!(components(&spread, 2), 1);
        assert_eq!(range_components(&spread, COHESION_RANGE_M), 6);
        assert_eq!(range_components(&p, COHESION_RANGE_M), 2);
    }

    #[test]
    fn cohesion_about_the_centroid() {
        let p = [v(-1.0, 0.0), v(1.0, 0.0), v(0.0, 3.0), v(0.0, -3.0)];
        assert_eq!(centroid(&p), Vec3::zeros());
        let (mean, max) = centroid_distances(&p);
        assert!((mean - 2.0).abs() < 1e-12 && (max - 3.0).abs() < 1e-12);
        assert_eq!(centroid_distances(&[]), (0.0, 0.0));
    }

    #[test]
    fn quantiles_interpolate_order_statistics() {
        let xs = [4.0, 1.0, 3.0, 2.0, 5.0];
        assert_eq!(quantile(&xs, 0.0), 1.0);
        assert_eq!(quantile(&xs, 1.0), 5.0);
        assert_eq!(quantile(&xs, 0.5), 3.0);
        assert!((quantile(&xs, 0.01) - 1.04).abs() < 1e-12);
        assert!(quantile(&[], 0.5).is_nan());
        let p = [v(0.0, 0.0), v(1.0, 0.0), v(5.0, 0.0)];
        assert_eq!(nearest_distances(&p), vec![1.0, 1.0, 4.0]);
    }

    #[test]
    fn order_counts_only_while_moving() {
        // Two robots jittering in place in the same direction: order 1, but not moving.
        let jitter = [v(0.01, 0.0), v(0.01, 0.0)];
        assert!((order_parameter(&jitter) - 1.0).abs() < 1e-12);
        assert_eq!(moving_order_parameter(&jitter), None);
        let cruising = [v(0.3, 0.0), v(0.3, 0.1)];
        let phi = moving_order_parameter(&cruising).unwrap();
        assert!((phi - order_parameter(&cruising)).abs() < 1e-15);
    }

    #[test]
    fn convergence_time_is_when_it_stays_converged() {
        let p = [v(0.0, 0.0), v(1.0, 0.0), v(2.0, 0.0)];
        let split = [v(0.0, 0.0), v(1.0, 0.0), v(50.0, 0.0)];
        let sparse = [v(0.0, 0.0), v(4.0, 0.0), v(8.0, 0.0)];
        let still = [Vec3::zeros(); 3];
        let shaking = [v(0.5, 0.0), v(-0.5, 0.0), v(0.5, 0.0)];
        let good = SwarmMetrics::measure(&p, &still, 1);
        let apart = SwarmMetrics::measure(&split, &still, 1);
        let unaligned = SwarmMetrics::measure(&p, &shaking, 1);
        let frozen_apart = SwarmMetrics::measure(&sparse, &still, 1);
        assert_eq!(frozen_apart.components, 1);
        assert!(is_converged(&good) && !is_converged(&apart) && !is_converged(&unaligned));
        assert!(
            !is_converged(&frozen_apart),
            "a frozen, spread swarm has not converged"
        );
        let series = [
            (0.0, apart),
            (1.0, good),
            (2.0, unaligned),
            (3.0, good),
            (4.0, good),
        ];
        assert_eq!(convergence_time(&series), Some(3.0));
        assert_eq!(convergence_time(&series[..3]), None);
        assert_eq!(convergence_time(&[]), None);
    }
    #[test]
    fn cell_and_grid_metrics_equal_the_all_pairs_definitions() {
        use crate::flocking::neighborhood::k_nearest;
        use rand::{Rng, SeedableRng};
        let brute_nearest = |p: &[Vec3]| -> Vec<f64> {
            (0..p.len())
                .map(|i| {
                    (0..p.len())
                        .filter(|&j| j != i)
                        .map(|j| (p[j] - p[i]).norm())
                        .fold(f64::INFINITY, f64::min)
                })
                .collect()
        };
        let brute_pairs = |p: &[Vec3], d: f64| -> Vec<(usize, usize)> {
            let mut out = Vec::new();
            for i in 0..p.len() {
                for j in i + 1..p.len() {
                    if (p[i] - p[j]).norm() < d {
                        out.push((i, j));
                    }
                }
            }
            out
        };
        let brute_edges = |p: &[Vec3], k: usize| -> Vec<(usize, usize)> {
            let mut edges = Vec::new();
            for i in 0..p.len() {
                for &j in k_nearest(p, i, k).iter().skip(1) {
                    edges.push((i.min(j), i.max(j)));
                }
            }
            edges.sort_unstable();
            edges.dedup();
            edges
        };
        for seed in 0..6u64 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let n = rng.gen_range(100..400);
            let p: Vec<Vec3> = (0..n)
                .map(|i| {
                    // Half on a 0.5 m lattice (exact ties at 0.5, 1.0, 2.5 m), half spread.
                    if i % 2 == 0 {
                        Vec3::new(
                            f64::from(rng.gen_range(-12i32..12)) * 0.5,
                            f64::from(rng.gen_range(-12i32..12)) * 0.5,
                            0.0,
                        )
                    } else {
                        let z = if seed % 2 == 0 {
                            0.0
                        } else {
                            rng.gen_range(-2.0..2.0)
                        };
                        Vec3::new(rng.gen_range(-8.0..8.0), rng.gen_range(-8.0..8.0), z)
                    }
                })
                .collect();
            assert_eq!(nearest_distances(&p), brute_nearest(&p), "seed {seed}");
            for d in [COLLISION_DISTANCE_M, NEAR_MISS_DISTANCE_M, COHESION_RANGE_M] {
                let pairs = brute_pairs(&p, d);
                assert_eq!(pairs_closer_than(&p, d), pairs.len(), "seed {seed} d {d}");
                let mut fast = Vec::new();
                for_each_pair_closer_than(&p, d, |i, j| fast.push((i, j)));
                fast.sort_unstable();
                assert_eq!(fast, pairs, "seed {seed} d {d}");
                assert_eq!(
                    range_components(&p, d),
                    count_components(p.len(), pairs),
                    "seed {seed} d {d}"
                );
            }
            for k in [1, 3, 7] {
                assert_eq!(knn_edges(&p, k), brute_edges(&p, k), "seed {seed} k {k}");
            }
        }
        // Non-finite positions keep the scan's answers.
        let odd = [
            v(0.0, 0.0),
            v(f64::NAN, 0.0),
            v(0.1, 0.0),
            v(f64::INFINITY, 1.0),
        ];
        assert_eq!(nearest_distances(&odd), brute_nearest(&odd));
        assert_eq!(pairs_closer_than(&odd, 0.2), 1);
    }
}
