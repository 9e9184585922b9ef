//! A point-mass (ideal double-integrator) swarm for evaluating controllers (the 2D ideal
//! double integrator the flocking oracles and the baselines comparison run on).
//!
//! Contract: pure and deterministic. Each planning period the caller asks a controller for a
//! [`SwarmPlan`] and calls [`PointMassSwarm::advance`], which integrates every robot exactly
//! along its plan p(t) = p + v·t + ½·a·t² over the period in `substeps` sub-steps and checks
//! collisions (pairs closer than 0.2 m) on every sub-step. Initial positions are uniform in
//! the arena (a square / cube of side `arena_m` centred on the origin, z = 0 in 2D) with a
//! minimum separation, at rest, drawn from a seeded `ChaCha8Rng` (rejection sampling: a
//! draw closer than the separation to a placed robot is dropped; the placed robots are
//! looked up by cell, so placing n robots costs O(n log n), not O(n²)).

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use thiserror::Error;

use super::metrics::{minimum_separation, pairs_closer_than, COLLISION_DISTANCE_M};
use super::proximity::SeparationCells;
use super::{RobotInput, SwarmPlan};
use crate::model::Vec3;

#[derive(Debug, Clone, PartialEq, Error)]
pub enum ScenarioError {
    #[error("cannot place {n} robots {min_separation} m apart in a {arena} m arena after {attempts} attempts; use a larger --arena")]
    Crowded {
        n: usize,
        min_separation: f64,
        arena: f64,
        attempts: usize,
    },
    #[error("the plan has {got} robots, the swarm {expected}")]
    PlanSize { got: usize, expected: usize },
}

/// One uniform point in the cube of half-side `half` (the square at z = 0 when `dims` is 2),
/// drawn x, y, then z.
fn random_point(rng: &mut ChaCha8Rng, half: f64, dims: usize) -> Vec3 {
    Vec3::new(
        rng.gen_range(-half..=half),
        rng.gen_range(-half..=half),
        if dims == 3 {
            rng.gen_range(-half..=half)
        } else {
            0.0
        },
    )
}

/// Uniform random start at rest with pairwise separation ≥ `min_separation`.
pub fn initial_states(
    n: usize,
    dims: usize,
    arena_m: f64,
    min_separation: f64,
    rng: &mut ChaCha8Rng,
) -> Result<Vec<RobotInput>, ScenarioError> {
    let half = arena_m / 2.0;
    let mut positions: Vec<Vec3> = Vec::with_capacity(n);
    let mut placed = SeparationCells::new(min_separation);
    let attempts = 1000 * n.max(1);
    let mut tries = 0;
    while positions.len() < n {
        tries += 1;
        if tries > attempts {
            return Err(ScenarioError::Crowded {
                n,
                min_separation,
                arena: arena_m,
                attempts,
            });
        }
        let p = random_point(rng, half, dims);
        if placed.keeps_separation(&p) {
            placed.insert(p);
            positions.push(p);
        }
    }
    Ok(positions
        .into_iter()
        .map(|p| RobotInput::active(p, Vec3::zeros()))
        .collect())
}

/// What happened during one period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodOutcome {
    /// Smallest pair distance seen on any sub-step.
    pub minimum_separation: f64,
    /// Collisions counted on sub-steps (pair-substeps closer than 0.2 m).
    pub collision_substeps: usize,
}

/// The swarm.
#[derive(Debug, Clone, PartialEq)]
pub struct PointMassSwarm {
    pub robots: Vec<RobotInput>,
    pub substeps: usize,
}

impl PointMassSwarm {
    pub fn new(robots: Vec<RobotInput>, substeps: usize) -> Self {
        Self {
            robots,
            substeps: substeps.max(1),
        }
    }

    pub fn positions(&self) -> Vec<Vec3> {
        self.robots.iter().map(|r| r.position).collect()
    }

    pub fn velocities(&self) -> Vec<Vec3> {
        self.robots.iter().map(|r| r.velocity).collect()
    }

    /// Fly every robot along its plan for `period_s`.
    pub fn advance(
        &mut self,
        plan: &SwarmPlan,
        period_s: f64,
    ) -> Result<PeriodOutcome, ScenarioError> {
        if plan.robots.len() != self.robots.len() {
            return Err(ScenarioError::PlanSize {
                got: plan.robots.len(),
                expected: self.robots.len(),
            });
        }
        let dt = period_s / self.substeps as f64;
        let mut outcome = PeriodOutcome {
            minimum_separation: f64::INFINITY,
            collision_substeps: 0,
        };
        for _ in 0..self.substeps {
            for (r, p) in self.robots.iter_mut().zip(&plan.robots) {
                let a = p.acceleration;
                r.position += r.velocity * dt + a * (0.5 * dt * dt);
                r.velocity += a * dt;
            }
            let pos = self.positions();
            outcome.minimum_separation = outcome.minimum_separation.min(minimum_separation(&pos));
            outcome.collision_substeps += pairs_closer_than(&pos, COLLISION_DISTANCE_M);
        }
        Ok(outcome)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// The definition: a draw is kept when every placed robot is at least the separation
    /// away, checked against all of them.
    fn all_pairs_reference(
        n: usize,
        dims: usize,
        arena_m: f64,
        min_separation: f64,
        rng: &mut ChaCha8Rng,
    ) -> Vec<Vec3> {
        let half = arena_m / 2.0;
        let mut positions: Vec<Vec3> = Vec::new();
        while positions.len() < n {
            let p = random_point(rng, half, dims);
            if positions.iter().all(|q| (q - p).norm() >= min_separation) {
                positions.push(p);
            }
        }
        positions
    }

    #[test]
    fn initial_states_are_the_all_pairs_rejection_sample() {
        // Crowded arenas reject many draws, so the cell lookup decides often and near the
        // separation.
        for (seed, n, dims, arena, separation) in [
            (0u64, 300, 2, 12.0, 0.5),
            (1, 400, 3, 6.0, 0.5),
            (2, 200, 2, 7.5, 0.45),
            (3, 50, 2, 3.0, 0.3),
        ] {
            let mut a = ChaCha8Rng::seed_from_u64(seed);
            let mut b = ChaCha8Rng::seed_from_u64(seed);
            let got = initial_states(n, dims, arena, separation, &mut a).unwrap();
            let want = all_pairs_reference(n, dims, arena, separation, &mut b);
            let got: Vec<Vec3> = got.iter().map(|r| r.position).collect();
            assert_eq!(got, want, "seed {seed}");
            // The generators consumed the same draws.
            assert_eq!(a.gen::<u64>(), b.gen::<u64>());
            assert!(minimum_separation(&got) >= separation);
        }
    }

    #[test]
    fn a_crowded_arena_is_refused() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let err = initial_states(50, 2, 1.0, 0.5, &mut rng).unwrap_err();
        assert!(matches!(err, ScenarioError::Crowded { n: 50, .. }), "{err}");
    }
}
