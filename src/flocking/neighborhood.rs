//! k-nearest neighbourhoods with the authors' ordering.
//!
//! Contract: the neighbourhood of root r is r followed by its k nearest robots by Euclidean
//! distance on current positions, in ascending distance. The authors sort every robot
//! (root included, at distance 0) and take the first k + 1; flockd does the same with a
//! deterministic tie-break: the root always comes first, then equal distances by ascending
//! robot index. Non-finite distances sort last.

use crate::model::Vec3;

/// Root first, then its `k` nearest robots in ascending distance (ties: lower index first).
/// Returns fewer than k + 1 entries only when there are fewer robots.
pub fn k_nearest(positions: &[Vec3], root: usize, k: usize) -> Vec<usize> {
    let Some(p_root) = positions.get(root) else {
        return Vec::new();
    };
    let mut others: Vec<(f64, usize)> = positions
        .iter()
        .enumerate()
        .filter(|&(j, _)| j != root)
        .map(|(j, p)| {
            let d = (p - p_root).norm();
            (if d.is_nan() { f64::INFINITY } else { d }, j)
        })
        .collect();
    let take = k.min(others.len());
    let by_distance = |a: &(f64, usize), b: &(f64, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
    if take < others.len() && take > 0 {
        others.select_nth_unstable_by(take - 1, by_distance);
        others.truncate(take);
    } else {
        others.truncate(take);
    }
    others.sort_by(by_distance);
    let mut out = Vec::with_capacity(take + 1);
    out.push(root);
    out.extend(others.into_iter().map(|(_, j)| j));
    out
}

/// Every robot's neighbourhood (in robot order); the same result as [`k_nearest`] for each
/// root. Robots are bucketed on a uniform grid over their bounding box (about two per
/// cell, at most n/2 cells); each root scans rings of cells around its own (Chebyshev
/// distance 0, 1, 2, …) and stops once its k-th distance is strictly below the distance any
/// unscanned cell can have (ring·cell side), so ties are resolved exactly as [`k_nearest`]
/// does. Roots are spread over rayon's pool.
pub fn all_neighbourhoods(positions: &[Vec3], k: usize) -> Vec<Vec<usize>> {
    use rayon::prelude::*;
    match NeighbourSearch::new(positions, k) {
        NeighbourSearch::Scan => (0..positions.len())
            .into_par_iter()
            .map(|r| k_nearest(positions, r, k))
            .collect(),
        NeighbourSearch::Grid(grid, take) => (0..positions.len())
            .into_par_iter()
            .map(|root| grid.nearest(positions, root, take))
            .collect(),
    }
}

/// [`all_neighbourhoods`] on the caller's thread (for metrics, which spawn no threads).
pub fn all_neighbourhoods_sequential(positions: &[Vec3], k: usize) -> Vec<Vec<usize>> {
    match NeighbourSearch::new(positions, k) {
        NeighbourSearch::Scan => (0..positions.len())
            .map(|r| k_nearest(positions, r, k))
            .collect(),
        NeighbourSearch::Grid(grid, take) => (0..positions.len())
            .map(|root| grid.nearest(positions, root, take))
            .collect(),
    }
}

/// How [`all_neighbourhoods`] searches: one [`k_nearest`] scan per root for small or
/// non-finite swarms, else the grid with the number of neighbours to take.
enum NeighbourSearch {
    Scan,
    Grid(Grid, usize),
}

impl NeighbourSearch {
    fn new(positions: &[Vec3], k: usize) -> Self {
        let n = positions.len();
        let all_finite = positions.iter().all(|p| p.iter().all(|c| c.is_finite()));
        if !all_finite || n <= 32 || k == 0 {
            Self::Scan
        } else {
            Self::Grid(Grid::new(positions), k.min(n - 1))
        }
    }
}

/// Robots bucketed on a uniform grid (cells in x-major order, robots of a cell ascending).
struct Grid {
    lo: [f64; 3],
    side: [f64; 3],
    cells: [usize; 3],
    /// Robots of cell c: `robots[start[c]..start[c + 1]]`.
    start: Vec<usize>,
    robots: Vec<usize>,
    /// The smallest side among axes with more than one cell (the ring-distance unit).
    ring_unit: f64,
}

impl Grid {
    fn new(positions: &[Vec3]) -> Self {
        let n = positions.len();
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in positions {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let extent: Vec<f64> = (0..3).map(|a| hi[a] - lo[a]).collect();
        let mut spread: Vec<usize> = (0..3).filter(|&a| extent[a] > 0.0).collect();
        // About two robots per cell: side = (volume / (n/2))^(1/d) over the spread axes. An
        // axis thinner than that side gets a single cell and leaves the volume (else a
        // nearly flat swarm would get up to (4n)² cells).
        let target = loop {
            let volume: f64 = spread.iter().map(|&a| extent[a]).product();
            let d = spread.len().max(1) as f64;
            let target = (volume / (n as f64 / 2.0)).powf(1.0 / d);
            let thinnest = spread
                .iter()
                .enumerate()
                .min_by(|a, b| extent[*a.1].total_cmp(&extent[*b.1]))
                .map(|(at, &axis)| (at, axis));
            match thinnest {
                Some((at, axis)) if spread.len() > 1 && extent[axis] < target => {
                    spread.remove(at);
                }
                _ => break target,
            }
        };
        let mut cells = [1usize; 3];
        let mut side = [1.0f64; 3];
        for &a in &spread {
            let c = ((extent[a] / target).floor() as usize).clamp(1, 4 * n);
            cells[a] = c;
            side[a] = extent[a] / c as f64;
        }
        let ring_unit = spread
            .iter()
            .filter(|&&a| cells[a] > 1)
            .map(|&a| side[a])
            .fold(f64::INFINITY, f64::min);
        let total = cells[0] * cells[1] * cells[2];
        let mut grid = Self {
            lo,
            side,
            cells,
            start: vec![0; total + 1],
            robots: vec![0; n],
            ring_unit,
        };
        let cell_of: Vec<usize> = positions.iter().map(|p| grid.flat(grid.cell(p))).collect();
        for &c in &cell_of {
            grid.start[c + 1] += 1;
        }
        for c in 0..total {
            grid.start[c + 1] += grid.start[c];
        }
        let mut fill = grid.start.clone();
        for (i, &c) in cell_of.iter().enumerate() {
            grid.robots[fill[c]] = i;
            fill[c] += 1;
        }
        grid
    }

    fn cell(&self, p: &Vec3) -> [usize; 3] {
        let mut c = [0usize; 3];
        for a in 0..3 {
            if self.cells[a] > 1 {
                let t = ((p[a] - self.lo[a]) / self.side[a]).floor();
                c[a] = (t.max(0.0) as usize).min(self.cells[a] - 1);
            }
        }
        c
    }

    fn flat(&self, c: [usize; 3]) -> usize {
        (c[0] * self.cells[1] + c[1]) * self.cells[2] + c[2]
    }

    /// Root first, then its `take` nearest (ties: lower index first).
    fn nearest(&self, positions: &[Vec3], root: usize, take: usize) -> Vec<usize> {
        let p = positions[root];
        let before = |a: &(f64, usize), b: &(f64, usize)| {
            a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)) == std::cmp::Ordering::Less
        };
        let mut best: Vec<(f64, usize)> = Vec::with_capacity(take + 1);
        let centre = self.cell(&p);
        let max_ring = (0..3)
            .map(|a| centre[a].max(self.cells[a] - 1 - centre[a]))
            .max()
            .unwrap_or(0);
        for ring in 0..=max_ring {
            self.for_ring(centre, ring, |c| {
                for &j in &self.robots[self.start[c]..self.start[c + 1]] {
                    if j == root {
                        continue;
                    }
                    let e = ((positions[j] - p).norm(), j);
                    if best.len() < take || best.last().is_some_and(|last| before(&e, last)) {
                        let at = best.partition_point(|x| before(x, &e));
                        best.insert(at, e);
                        best.truncate(take);
                    }
                }
            });
            // A margin for the rounding of the cell assignment.
            let bound = ring as f64 * self.ring_unit * (1.0 - 1e-9) - 1e-9;
            if best.len() == take && best.last().is_some_and(|b| b.0 < bound) {
                break;
            }
        }
        let mut out = Vec::with_capacity(take + 1);
        out.push(root);
        out.extend(best.into_iter().map(|(_, j)| j));
        out
    }

    /// Visit every cell at Chebyshev distance exactly `ring` from `centre`.
    fn for_ring(&self, centre: [usize; 3], ring: usize, mut visit: impl FnMut(usize)) {
        let range = |a: usize| {
            let lo = centre[a].saturating_sub(ring);
            let hi = (centre[a] + ring).min(self.cells[a] - 1);
            lo..=hi
        };
        for x in range(0) {
            let dx = x.abs_diff(centre[0]);
            for y in range(1) {
                let dy = y.abs_diff(centre[1]);
                for z in range(2) {
                    let dz = z.abs_diff(centre[2]);
                    if dx.max(dy).max(dz) == ring {
                        visit(self.flat([x, y, z]));
                    }
                }
            }
        }
    }
}

/// Robot indices in Z-order (Morton order) of their x–y(–z) positions: robots close in
/// space end up close in the order, so work done in this order reuses cached data of
/// nearby robots. Positions are quantised on the bounding box of the finite ones
/// (non-finite coordinates count as its minimum); ties keep robot order.
pub fn spatial_order(positions: &[Vec3], dims: usize) -> Vec<usize> {
    let axes = if dims == 3 { 3 } else { 2 };
    let bits: u32 = if axes == 3 { 21 } else { 32 };
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in positions {
        for a in 0..axes {
            if p[a].is_finite() {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
    }
    let cells = ((1u64 << bits) - 1) as f64;
    let code = |p: &Vec3| -> u64 {
        let mut c = 0u64;
        for a in 0..axes {
            let span = hi[a] - lo[a];
            let t = if p[a].is_finite() && span > 0.0 {
                ((p[a] - lo[a]) / span * cells).clamp(0.0, cells) as u64
            } else {
                0
            };
            for b in 0..bits as usize {
                c |= ((t >> b) & 1) << (b * axes + a);
            }
        }
        c
    };
    let mut keyed: Vec<(u64, usize)> = positions.iter().map(code).zip(0..).collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn root_first_then_ascending_distance_with_index_ties() {
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(3.0, 0.0, 0.0),
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
        ];
        assert_eq!(k_nearest(&p, 0, 3), vec![0, 2, 3, 4]);
        assert_eq!(k_nearest(&p, 0, 10), vec![0, 2, 3, 4, 1]);
        assert_eq!(k_nearest(&p, 4, 2), vec![4, 1, 0]);
        // A robot at the root's position does not displace the root.
        let q = vec![Vec3::zeros(), Vec3::zeros(), Vec3::new(1.0, 0.0, 0.0)];
        assert_eq!(k_nearest(&q, 1, 2), vec![1, 0, 2]);
        assert!(k_nearest(&q, 7, 2).is_empty());
    }

    #[test]
    fn the_sweep_matches_brute_force_including_ties() {
        use rand::{Rng, SeedableRng};
        for seed in 0..20u64 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let n = rng.gen_range(33..200);
            // Integer grid positions make many exact distance ties and duplicates.
            let p: Vec<Vec3> = (0..n)
                .map(|_| {
                    Vec3::new(
                        rng.gen_range(-6..6) as f64,
                        rng.gen_range(-6..6) as f64,
                        if seed % 2 == 0 {
                            0.0
                        } else {
                            rng.gen_range(-2..2) as f64
                        },
                    )
                })
                .collect();
            for k in [1, 3, 7, n - 1, n + 5] {
                let fast = all_neighbourhoods(&p, k);
                for (r, hood) in fast.iter().enumerate() {
                    assert_eq!(hood, &k_nearest(&p, r, k), "seed {seed} k {k} root {r}");
                }
            }
        }
    }

    #[test]
    fn nan_positions_sort_last() {
        let p = vec![
            Vec3::zeros(),
            Vec3::new(f64::NAN, 0.0, 0.0),
            Vec3::new(5.0, 0.0, 0.0),
        ];
        assert_eq!(k_nearest(&p, 0, 1), vec![0, 2]);
    }

    #[test]
    fn spatial_order_is_a_permutation_that_keeps_neighbours_close() {
        let mut p = Vec::new();
        for i in 0..16 {
            for j in 0..16 {
                // Scrambled indices: robot index says nothing about position.
                let _ = (i, j);
                p.push(Vec3::new(((i * 7) % 16) as f64, ((j * 5) % 16) as f64, 0.0));
            }
        }
        p.push(Vec3::new(f64::NAN, 1.0, 0.0));
        let order = spatial_order(&p, 2);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..p.len()).collect::<Vec<_>>());
        // Consecutive robots in Z-order over a 16×16 grid are mostly adjacent cells.
        let mean_step = |ids: &[usize]| {
            let finite: Vec<&Vec3> = ids
                .iter()
                .map(|&i| &p[i])
                .filter(|q| q.x.is_finite())
                .collect();
            finite.windows(2).map(|w| (w[0] - w[1]).norm()).sum::<f64>() / (finite.len() - 1) as f64
        };
        let by_index: Vec<usize> = (0..p.len()).collect();
        let (z, scrambled) = (mean_step(&order), mean_step(&by_index));
        assert!(
            z < 0.4 * scrambled,
            "Z-order mean step {z} vs index order {scrambled}"
        );
        // The 2×2 block at the origin comes first.
        let first: Vec<Vec3> = order
            .iter()
            .map(|&i| p[i])
            .filter(|q| q.x.is_finite())
            .take(4)
            .collect();
        assert!(first.iter().all(|q| q.x <= 1.0 && q.y <= 1.0), "{first:?}");
    }

    #[test]
    fn the_grid_matches_brute_force_on_clustered_and_spread_swarms() {
        use rand::{Rng, SeedableRng};
        for seed in 0..12u64 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let n = rng.gen_range(40..400);
            let flat = seed % 3 == 0;
            // Two tight clusters far apart plus scattered robots: empty cells, long rings.
            let p: Vec<Vec3> = (0..n)
                .map(|i| {
                    let (c, spread) = match i % 3 {
                        0 => (Vec3::new(-50.0, 3.0, 1.0), 0.5),
                        1 => (Vec3::new(40.0, -20.0, 0.0), 2.0),
                        _ => (Vec3::zeros(), 60.0),
                    };
                    let z = if flat {
                        0.0
                    } else {
                        rng.gen_range(-spread..spread)
                    };
                    c + Vec3::new(
                        rng.gen_range(-spread..spread),
                        rng.gen_range(-spread..spread),
                        z,
                    )
                })
                .collect();
            for k in [1, 4, 7, 30] {
                let fast = all_neighbourhoods(&p, k);
                for (r, hood) in fast.iter().enumerate() {
                    assert_eq!(hood, &k_nearest(&p, r, k), "seed {seed} k {k} root {r}");
                }
            }
        }
    }
    #[test]
    fn a_nearly_flat_swarm_gets_few_cells_and_the_same_neighbours() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        // A 2D swarm whose z carries rounding noise: z must not be cut into cells.
        let p: Vec<Vec3> = (0..500)
            .map(|_| {
                Vec3::new(
                    rng.gen_range(-30.0..30.0),
                    rng.gen_range(-30.0..30.0),
                    rng.gen_range(-1e-12..1e-12),
                )
            })
            .collect();
        let grid = Grid::new(&p);
        assert!(grid.start.len() <= p.len() / 2 + 1, "{:?}", grid.cells);
        assert_eq!(grid.cells[2], 1);
        for k in [1, 7] {
            let fast = all_neighbourhoods(&p, k);
            assert_eq!(fast, all_neighbourhoods_sequential(&p, k));
            for (r, hood) in fast.iter().enumerate() {
                assert_eq!(hood, &k_nearest(&p, r, k), "k {k} root {r}");
            }
        }
    }
}
