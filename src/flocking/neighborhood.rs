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
/// root, found by a sweep over the robots sorted by x (a candidate is skipped only once its
/// x distance alone exceeds the current k-th distance), in O(N log N + N·w).
pub fn all_neighbourhoods(positions: &[Vec3], k: usize) -> Vec<Vec<usize>> {
    use rayon::prelude::*;
    let n = positions.len();
    let all_finite = positions.iter().all(|p| p.iter().all(|c| c.is_finite()));
    if !all_finite || n <= 32 || k == 0 {
        return (0..n)
            .into_par_iter()
            .map(|r| k_nearest(positions, r, k))
            .collect();
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| positions[a].x.total_cmp(&positions[b].x).then(a.cmp(&b)));
    let mut rank = vec![0usize; n];
    for (r, &i) in order.iter().enumerate() {
        rank[i] = r;
    }
    let take = k.min(n - 1);
    (0..n)
        .into_par_iter()
        .map(|root| {
            let p = positions[root];
            let mut best: Vec<(f64, usize)> = Vec::with_capacity(take + 1);
            let consider = |j: usize, best: &mut Vec<(f64, usize)>| {
                let e = ((positions[j] - p).norm(), j);
                let before = |a: &(f64, usize), b: &(f64, usize)| {
                    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)) == std::cmp::Ordering::Less
                };
                if best.len() < take || best.last().is_some_and(|last| before(&e, last)) {
                    let at = best.partition_point(|x| before(x, &e));
                    best.insert(at, e);
                    best.truncate(take);
                }
            };
            let r = rank[root];
            let (mut lo, mut hi) = (r, r + 1);
            let (mut lo_open, mut hi_open) = (r > 0, r + 1 < n);
            while lo_open || hi_open {
                let bound = if best.len() == take {
                    best.last().map_or(f64::INFINITY, |b| b.0)
                } else {
                    f64::INFINITY
                };
                if lo_open {
                    let j = order[lo - 1];
                    if p.x - positions[j].x <= bound {
                        consider(j, &mut best);
                        lo -= 1;
                        lo_open = lo > 0;
                    } else {
                        lo_open = false;
                    }
                }
                if hi_open {
                    let j = order[hi];
                    if positions[j].x - p.x <= bound {
                        consider(j, &mut best);
                        hi += 1;
                        hi_open = hi < n;
                    } else {
                        hi_open = false;
                    }
                }
            }
            let mut out = Vec::with_capacity(take + 1);
            out.push(root);
            out.extend(best.into_iter().map(|(_, j)| j));
            out
        })
        .collect()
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
}
