//! Pairs of robots closer than a distance, found through cubic cells instead of all pairs.
//!
//! Contract: [`for_each_pair_closer_than`] visits exactly the unordered pairs {i, j} whose
//! `(p_i − p_j).norm() < distance`, the test an all-pairs loop would make, each once
//! with i < j, in a deterministic order; [`SeparationCells`] answers "is any stored point
//! closer than the separation?" exactly as a scan over every stored point would.
//! Points are keyed by the integer cell ⌊p / s⌋ of side s slightly larger than the distance,
//! so a close pair always lies in the same or adjacent cells; cells are kept sparse (sorted
//! keys, a `BTreeMap`), so memory is O(n) whatever the extent of the swarm. Work is O(n log n)
//! plus the number of pairs within a cell's reach.
//!
//! Pairs with a non-finite coordinate are never closer than anything (their distance is NaN
//! or ∞) and are skipped. Points so far out that their cell index would lose precision
//! (|p| / s > 10⁹) are checked against every other point, and a distance that is not a
//! finite positive number falls back to the all-pairs scan, so the answer is the same in
//! every case.

use std::collections::BTreeMap;

use crate::model::Vec3;

/// Cell side relative to the distance: the margin covers the rounding of ⌊p / s⌋.
const SIDE_MARGIN: f64 = 1.0 + 1e-6;
/// Beyond this |p| / s the division's rounding could exceed the margin.
const MAX_CELL_INDEX: f64 = 1e9;

type Cell = [i64; 3];

fn cell_side(distance: f64) -> Option<f64> {
    (distance.is_finite() && distance > 0.0).then_some(distance * SIDE_MARGIN)
}

/// The cell of a finite point, if its indices stay exact.
fn cell_of(p: &Vec3, side: f64) -> Option<Cell> {
    let mut c = [0i64; 3];
    for a in 0..3 {
        let t = (p[a] / side).floor();
        if !t.is_finite() || t.abs() > MAX_CELL_INDEX {
            return None;
        }
        c[a] = t as i64;
    }
    Some(c)
}

/// The cells at Chebyshev distance ≤ 1 from `c` (itself included), ascending.
fn around(c: Cell) -> impl Iterator<Item = Cell> {
    (-1i64..=1).flat_map(move |dx| {
        (-1i64..=1).flat_map(move |dy| (-1i64..=1).map(move |dz| [c[0] + dx, c[1] + dy, c[2] + dz]))
    })
}

fn is_finite(p: &Vec3) -> bool {
    p.iter().all(|c| c.is_finite())
}

/// Call `visit(i, j)` for every pair i < j with `(p_i − p_j).norm() < distance`, once each,
/// in a deterministic order.
pub fn for_each_pair_closer_than(
    positions: &[Vec3],
    distance: f64,
    mut visit: impl FnMut(usize, usize),
) {
    let close = |i: usize, j: usize| (positions[i] - positions[j]).norm() < distance;
    let Some(side) = cell_side(distance) else {
        for i in 0..positions.len() {
            for j in i + 1..positions.len() {
                if close(i, j) {
                    visit(i, j);
                }
            }
        }
        return;
    };
    let mut keyed = Vec::with_capacity(positions.len());
    let mut loose = Vec::new();
    let mut by_robot: Vec<Option<Cell>> = vec![None; positions.len()];
    for (i, p) in positions.iter().enumerate() {
        if !is_finite(p) {
            continue;
        }
        match cell_of(p, side) {
            Some(c) => {
                keyed.push((c, i));
                by_robot[i] = Some(c);
            }
            None => loose.push(i),
        }
    }
    keyed.sort_unstable();
    for (i, cell) in by_robot.iter().enumerate() {
        let Some(cell) = *cell else { continue };
        for near in around(cell) {
            let from = keyed.partition_point(|(c, _)| *c < near);
            for &(_, j) in keyed[from..].iter().take_while(|(c, _)| *c == near) {
                if j > i && close(i, j) {
                    visit(i, j);
                }
            }
        }
    }
    // Finite points too far out for an exact cell: against every other finite point.
    for (n, &l) in loose.iter().enumerate() {
        let others = keyed
            .iter()
            .map(|&(_, j)| j)
            .chain(loose[n + 1..].iter().copied());
        for j in others {
            if close(l, j) {
                visit(l.min(j), l.max(j));
            }
        }
    }
}

/// Points added one at a time, asked whether a candidate keeps a separation from all of
/// them (rejection sampling of well-separated starts).
#[derive(Debug, Clone)]
pub struct SeparationCells {
    separation: f64,
    side: Option<f64>,
    cells: BTreeMap<Cell, Vec<Vec3>>,
    /// Points that have no exact cell (non-finite or huge), checked one by one.
    loose: Vec<Vec3>,
}

impl SeparationCells {
    pub fn new(separation: f64) -> Self {
        Self {
            separation,
            side: cell_side(separation),
            cells: BTreeMap::new(),
            loose: Vec::new(),
        }
    }

    /// Whether every stored point q has `(q − p).norm() >= separation`.
    pub fn keeps_separation(&self, p: &Vec3) -> bool {
        let far = |q: &Vec3| (q - p).norm() >= self.separation;
        if !self.loose.iter().all(far) {
            return false;
        }
        match self.side.and_then(|side| cell_of(p, side)) {
            Some(cell) => around(cell)
                .filter_map(|c| self.cells.get(&c))
                .all(|points| points.iter().all(far)),
            None => self.cells.values().flatten().all(far),
        }
    }

    pub fn insert(&mut self, p: Vec3) {
        match self.side.and_then(|side| cell_of(&p, side)) {
            Some(cell) => self.cells.entry(cell).or_default().push(p),
            None => self.loose.push(p),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn all_pairs(positions: &[Vec3], distance: f64) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for i in 0..positions.len() {
            for j in i + 1..positions.len() {
                if (positions[i] - positions[j]).norm() < distance {
                    out.push((i, j));
                }
            }
        }
        out
    }

    fn cell_pairs(positions: &[Vec3], distance: f64) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for_each_pair_closer_than(positions, distance, |i, j| out.push((i, j)));
        out.sort_unstable();
        out
    }

    #[test]
    fn pairs_match_all_pairs_on_lattices_clusters_and_odd_values() {
        for seed in 0..10u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let n = rng.gen_range(2..300);
            // Integer coordinates put many pairs exactly at the distance (the `<` edge).
            let mut p: Vec<Vec3> = (0..n)
                .map(|i| {
                    if i % 2 == 0 {
                        Vec3::new(
                            f64::from(rng.gen_range(-5i32..5)),
                            f64::from(rng.gen_range(-5i32..5)),
                            if seed % 2 == 0 { 0.0 } else { 1.0 },
                        )
                    } else {
                        Vec3::new(
                            rng.gen_range(-3.0..3.0),
                            rng.gen_range(-3.0..3.0),
                            rng.gen_range(-0.5..0.5),
                        )
                    }
                })
                .collect();
            p.push(Vec3::new(f64::NAN, 0.0, 0.0));
            p.push(Vec3::new(f64::INFINITY, 0.0, 0.0));
            p.push(Vec3::new(1e300, 0.0, 0.0));
            for distance in [0.2, 1.0, 2.0, 2.5, 0.0, -1.0, f64::NAN, f64::INFINITY] {
                assert_eq!(
                    cell_pairs(&p, distance),
                    all_pairs(&p, distance),
                    "seed {seed} distance {distance}"
                );
            }
        }
    }

    #[test]
    fn separation_cells_answer_like_a_scan() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for separation in [0.5, 1.0, 0.0, f64::NAN] {
            let mut cells = SeparationCells::new(separation);
            let mut stored: Vec<Vec3> = Vec::new();
            for _ in 0..400 {
                let p = Vec3::new(
                    f64::from(rng.gen_range(-8i32..8)) * 0.5,
                    rng.gen_range(-4.0..4.0),
                    0.0,
                );
                let scan = stored.iter().all(|q| (q - p).norm() >= separation);
                assert_eq!(cells.keeps_separation(&p), scan, "separation {separation}");
                if scan || stored.len() < 5 {
                    cells.insert(p);
                    stored.push(p);
                }
            }
            cells.insert(Vec3::new(f64::INFINITY, 0.0, 0.0));
            stored.push(Vec3::new(f64::INFINITY, 0.0, 0.0));
            let p = Vec3::new(0.1, 0.2, 0.0);
            let scan = stored.iter().all(|q| (q - p).norm() >= separation);
            assert_eq!(cells.keeps_separation(&p), scan);
        }
    }
}
