//! Shared per-period pair tables over the difference lattice (φ_ij depends on robots i and
//! j's current states only, so one table serves every neighbourhood holding both), in the padded
//! layout the window kernel of [`super::window_field`] reads.
//!
//! Contract:
//! - φ_ij(l, l′) depends on the labels only through u_l − u_l′. Label l with per-axis lattice
//!   coordinates c has the *padded position* pad(l) = Σ c_axis·W^(D−1−axis), W = 2m − 1
//!   (x outer). For a robot pair lo < hi the table holds
//!   G[C + pad(b) − pad(a)] = φ(label a of lo, label b of hi), C = pad(last label), for every
//!   difference (all (2m − 1)^D entries of [0, 2C]); the base-W digits of a difference are
//!   unique because |c_b − c_a| ≤ m − 1 per axis. Entries past 2C are 0 so that every read
//!   of the window kernel (from a start s ∈ [0, C], see [`PaddedLattice`]'s slabs) lies
//!   inside the table.
//! - Entries are computed in f64 from the pair's predicted differences
//!   p′_lo − p′_hi = (p_lo + v_lo·τ) − (p_hi + v_hi·τ) + ½·(u_a − u_b)·τ² and
//!   v′_lo − v′_hi = v_lo − v_hi + (u_a − u_b)·τ, then stored as f32.
//! - A table exists for every unordered pair of non-fixed robots that share an active
//!   robot's neighbourhood. Tables are stored by their *owner*, the pair member earlier in
//!   a given robot order (the planner passes the spatial Z-order, so the tables of nearby
//!   robots sit together in memory); [`PairTables::lookup`] binary-searches the owner's
//!   sorted partner list. Storage order never changes a value.
//! - `constant` mode: the released code's bool cast makes φ = 0 where the two predicted
//!   velocities are bit-identical, which is not a function of the difference in floating
//!   point; each table keeps the exact list of such (label of lo, label of hi) pairs.
//! - Pure and deterministic: the build runs on rayon but every entry is a function of its
//!   pair alone.

use rayon::prelude::*;

use super::actions::{Horizon, LabelSet, Lattice};
use super::config::{CompatibilityMode, MfaParams};
use super::energy::{Morse, PairFactor};
use super::fastmath;
use super::planner::RobotLabels;
use super::{RobotInput, RobotStatus};
use crate::model::Vec3;

/// Lanes of the window kernel: windows are whole multiples of this.
pub const LANES: usize = 16;

/// The padded label layout of one lattice.
#[derive(Debug, Clone)]
pub struct PaddedLattice {
    /// pad(l) for every lattice label, in label order.
    pub pad: Vec<u32>,
    /// C = pad(last label); also the table index of the zero difference.
    pub centre: u32,
    /// The accumulation window is cut into `slabs` slabs (x-slabs in 3D, W² apart in the
    /// padded layout; one slab in 2D): padded position p lies in slab p / `slab_stride`
    /// at offset p mod `slab_stride` < `slab_window`. Only the slabs are summed, not the
    /// unused padded positions between them.
    pub slabs: usize,
    pub slab_stride: usize,
    /// Span of one slab's positions, rounded up to a multiple of [`LANES`].
    pub slab_window: usize,
    /// Accumulation window: slabs × slab_window (the compact positions of [`Self::compact`]).
    pub window: usize,
    /// Table length: C + (slabs − 1)·slab_stride + slab_window, so that every slab read
    /// from a start in [0, C] lies inside.
    pub table_len: usize,
    /// (u_a − u_b)/(d_u·execution_scale) per axis for each table entry e ∈ [0, 2C]
    /// (structure of arrays: x, y, z).
    steps: [Vec<f64>; 3],
}

impl PaddedLattice {
    pub fn new(lattice: &Lattice) -> Self {
        let m = lattice.per_axis;
        let w = 2 * m - 1;
        let strides: [usize; 3] = if lattice.dims == 3 {
            [w * w, w, 1]
        } else {
            [w, 1, 0]
        };
        let pad: Vec<u32> = (0..lattice.len())
            .map(|l| {
                let c = lattice.coordinates(l);
                (c[0] * strides[0] + c[1] * strides[1] + c[2] * strides[2]) as u32
            })
            .collect();
        let centre = pad.last().copied().unwrap_or(0);
        let (slabs, slab_stride, slab_span) = if lattice.dims == 3 {
            (m, w * w, (m - 1) * (w + 1) + 1)
        } else {
            (1, centre as usize + 1, centre as usize + 1)
        };
        let slab_window = slab_span.div_ceil(LANES) * LANES;
        let window = slabs * slab_window;
        let table_len = centre as usize + (slabs - 1) * slab_stride + slab_window;
        let entries = 2 * centre as usize + 1;
        let mut steps = [vec![0.0; entries], vec![0.0; entries], vec![0.0; entries]];
        let span = m as i64 - 1;
        let z_range = if lattice.dims == 3 {
            -span..=span
        } else {
            0..=0
        };
        for dx in -span..=span {
            for dy in -span..=span {
                for dz in z_range.clone() {
                    // d = c_b − c_a; the entry stores u_a − u_b, i.e. −d.
                    let e = centre as i64
                        + dx * strides[0] as i64
                        + dy * strides[1] as i64
                        + dz * strides[2] as i64;
                    let e = e as usize;
                    steps[0][e] = -dx as f64;
                    steps[1][e] = -dy as f64;
                    steps[2][e] = -dz as f64;
                }
            }
        }
        Self {
            pad,
            centre,
            slabs,
            slab_stride,
            slab_window,
            window,
            table_len,
            steps,
        }
    }
}

impl PaddedLattice {
    /// The accumulation-window position of padded position `p` (in [0, C]).
    #[inline]
    pub fn compact(&self, p: u32) -> u32 {
        let p = p as usize;
        ((p / self.slab_stride) * self.slab_window + p % self.slab_stride) as u32
    }
}

/// (label of the lower-index robot, label of the higher) with bit-identical v′.
pub type IdenticalPair = (usize, usize);

/// The period's shared pair tables.
pub struct PairTables {
    pub layout: PaddedLattice,
    /// Storage rank of every robot.
    rank: Vec<u32>,
    /// Partners of the owner with rank r: `partners[offsets[r]..offsets[r + 1]]`, ascending
    /// robot indices; the table index is the position in `partners`.
    offsets: Vec<u32>,
    partners: Vec<u32>,
    /// Table t is `values[t·table_len..(t + 1)·table_len]`.
    values: Vec<f32>,
    /// `constant` mode only: per table, the label pairs the bool quirk zeroes.
    identical: Vec<Vec<IdenticalPair>>,
}

impl PairTables {
    /// Tables for every pair of non-fixed robots sharing the neighbourhood of an active
    /// root (`hoods`: (root, members); a root is planned when its status is active),
    /// stored in the robot order `order` (a permutation of the robot indices). `reuse` is
    /// a buffer for the table values (its contents do not matter; see
    /// [`PairTables::into_values`]).
    pub(super) fn build(
        params: &MfaParams,
        layout: PaddedLattice,
        robots: &[RobotInput],
        hoods: &[(usize, Vec<usize>)],
        labels: &[RobotLabels],
        order: &[usize],
        reuse: Vec<f32>,
    ) -> Self {
        let active = |root: usize| robots[root].status == RobotStatus::Active;
        let mut rank = vec![0u32; robots.len()];
        for (r, &robot) in order.iter().enumerate() {
            rank[robot] = r as u32;
        }
        let (offsets, partners) = unique_pairs(&rank, hoods, active, labels);
        let factor = PairFactor::from_params(params);
        let horizon = Horizon::from_params(params);
        let tau = horizon.lookahead_s;
        let step = params.d_u * params.execution_scale;
        let coefficients = EntryCoefficients {
            position: horizon.position_gain * step,
            velocity: horizon.velocity_gain * step,
        };
        let table_len = layout.table_len;
        let mut values = reuse;
        values.clear();
        values.resize(partners.len() * table_len, 0.0);
        let owner_of: Vec<u32> = order
            .iter()
            .enumerate()
            .flat_map(|(r, &owner)| {
                let count = offsets[r + 1] - offsets[r];
                std::iter::repeat_n(owner as u32, count as usize)
            })
            .collect();
        values
            .par_chunks_mut(table_len.max(1))
            .zip(partners.par_iter().zip(&owner_of))
            .for_each(|(table, (&partner, &owner))| {
                let (lo, hi) = (owner.min(partner) as usize, owner.max(partner) as usize);
                let (ri, rj) = (&robots[lo], &robots[hi]);
                let dp0 = (ri.position + ri.velocity * tau) - (rj.position + rj.velocity * tau);
                let dv0 = ri.velocity - rj.velocity;
                let entries = layout.steps[0].len();
                fill_table(
                    &mut table[..entries],
                    &layout.steps,
                    &dp0,
                    &dv0,
                    &coefficients,
                    &factor,
                );
            });
        let identical = if factor.mode == CompatibilityMode::Constant {
            partners
                .par_iter()
                .zip(&owner_of)
                .map(|(&partner, &owner)| {
                    let (lo, hi) = (owner.min(partner) as usize, owner.max(partner) as usize);
                    identical_velocity_pairs(&labels[lo].set, &labels[hi].set)
                })
                .collect()
        } else {
            Vec::new()
        };
        Self {
            layout,
            rank,
            offsets,
            partners,
            values,
            identical,
        }
    }

    /// Table index of the pair {i, j}.
    #[inline]
    pub fn lookup(&self, i: usize, j: usize) -> Option<usize> {
        let (ri, rj) = (*self.rank.get(i)?, *self.rank.get(j)?);
        let (owner_rank, partner) = if ri < rj { (ri, j) } else { (rj, i) };
        let r = owner_rank as usize;
        let (start, end) = (self.offsets[r] as usize, self.offsets[r + 1] as usize);
        let found = self.partners[start..end]
            .binary_search(&(partner as u32))
            .ok()?;
        Some(start + found)
    }

    /// Every table, back to back (table t starts at t·`layout.table_len`).
    #[inline]
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    #[inline]
    pub fn table(&self, t: usize) -> &[f32] {
        let n = self.layout.table_len;
        &self.values[t * n..(t + 1) * n]
    }

    /// The label pairs of table t whose factor the `constant` quirk zeroes (empty in other
    /// modes).
    #[inline]
    pub fn identical(&self, t: usize) -> &[IdenticalPair] {
        self.identical.get(t).map_or(&[], Vec::as_slice)
    }

    /// Whether the tables keep `constant`-quirk label pairs at all (`constant` mode).
    #[inline]
    pub fn tracks_identical(&self) -> bool {
        !self.identical.is_empty()
    }

    /// The values buffer, for the next period's `PairTables::build` (a large buffer
    /// reused instead of fresh pages every period).
    pub fn into_values(self) -> Vec<f32> {
        self.values
    }
}

/// CSR of the unique pairs by owner rank. Each robot's memberships (the active
/// neighbourhoods it is in) are gathered by a counting sort; then, in parallel per owner,
/// its partners are the other members of those neighbourhoods that come later in the order
/// (sorted, deduplicated).
fn unique_pairs(
    rank: &[u32],
    hoods: &[(usize, Vec<usize>)],
    active: impl Fn(usize) -> bool,
    labels: &[RobotLabels],
) -> (Vec<u32>, Vec<u32>) {
    let n = rank.len();
    let free = |m: usize| !labels[m].fixed;
    let mut counts = vec![0u32; n + 1];
    for (root, members) in hoods {
        if active(*root) {
            for &m in members.iter().filter(|&&m| free(m)) {
                counts[m + 1] += 1;
            }
        }
    }
    for i in 0..n {
        counts[i + 1] += counts[i];
    }
    let mut member_of = vec![0u32; counts[n] as usize];
    let mut fill = counts.clone();
    for (h, (root, members)) in hoods.iter().enumerate() {
        if active(*root) {
            for &m in members.iter().filter(|&&m| free(m)) {
                member_of[fill[m] as usize] = h as u32;
                fill[m] += 1;
            }
        }
    }
    let mut owner_at_rank = vec![0usize; n];
    for (robot, &r) in rank.iter().enumerate() {
        owner_at_rank[r as usize] = robot;
    }
    let lists: Vec<Vec<u32>> = owner_at_rank
        .par_iter()
        .map(|&owner| {
            let mut partners: Vec<u32> = Vec::new();
            let hoods_of = &member_of[counts[owner] as usize..counts[owner + 1] as usize];
            for &h in hoods_of {
                for &m in &hoods[h as usize].1 {
                    if m != owner && free(m) && rank[m] > rank[owner] {
                        partners.push(m as u32);
                    }
                }
            }
            partners.sort_unstable();
            partners.dedup();
            partners
        })
        .collect();
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0u32);
    let mut total = 0u32;
    for l in &lists {
        total += l.len() as u32;
        offsets.push(total);
    }
    let partners = lists.concat();
    (offsets, partners)
}

/// Scale of a lattice-step difference in the predicted position and velocity differences.
struct EntryCoefficients {
    /// ½·τ²·d_u·execution_scale.
    position: f64,
    /// τ·d_u·execution_scale.
    velocity: f64,
}

/// ‖p′_lo − p′_hi‖ and ‖v′_lo − v′_hi‖ of table entry e.
#[inline(always)]
fn entry_distances(
    e: usize,
    steps: &[Vec<f64>; 3],
    dp0: &Vec3,
    dv0: &Vec3,
    k: &EntryCoefficients,
) -> (f64, f64) {
    let (x, y, z) = (steps[0][e], steps[1][e], steps[2][e]);
    let px = dp0.x + x * k.position;
    let py = dp0.y + y * k.position;
    let pz = dp0.z + z * k.position;
    let vx = dv0.x + x * k.velocity;
    let vy = dv0.y + y * k.velocity;
    let vz = dv0.z + z * k.velocity;
    (
        (px * px + py * py + pz * pz).sqrt(),
        (vx * vx + vy * vy + vz * vz).sqrt(),
    )
}

/// ψ_p(d) with the fast exp; e^(−d/k_r) = (e^(−d/k_a))³ when `cube` (k_a = 3·k_r).
#[inline(always)]
fn morse(m: &Morse, d: f64, cube: bool) -> f64 {
    morse_and_reach(m, d, cube).0
}

/// (ψ_p(d), e^(−d/k_a)): the Morse energy and its attraction factor.
#[inline(always)]
fn morse_and_reach(m: &Morse, d: f64, cube: bool) -> (f64, f64) {
    let ea = fastmath::exp(-d * (1.0 / m.ka));
    let er = if cube {
        ea * ea * ea
    } else {
        fastmath::exp(-d * (1.0 / m.kr))
    };
    (m.scale * (-m.a * ea + m.b * er) + m.offset, ea)
}

multiversioned! {
    /// Fill table entries e ∈ [0, 2C] of one pair (branch-free per entry, so it vectorises).
    fn fill_table(
        out: &mut [f32],
        steps: &[Vec<f64>; 3],
        dp0: &Vec3,
        dv0: &Vec3,
        k: &EntryCoefficients,
        factor: &PairFactor,
    ) {
        let m = factor.morse;
        let cube = m.repulsion_power() == Some(3);
        let w = factor.weight;
        let len = out.len().min(steps[0].len());
        let out = &mut out[..len];
        match factor.mode {
            CompatibilityMode::Constant => {
                for (e, o) in out.iter_mut().enumerate() {
                    let (dp, _) = entry_distances(e, steps, dp0, dv0, k);
                    *o = (w * morse(&m, dp, cube)) as f32;
                }
            }
            CompatibilityMode::Multiplicative => {
                for (e, o) in out.iter_mut().enumerate() {
                    let (dp, dv) = entry_distances(e, steps, dp0, dv0, k);
                    *o = (dv * morse(&m, dp, cube)) as f32;
                }
            }
            CompatibilityMode::Additive => {
                for (e, o) in out.iter_mut().enumerate() {
                    let (dp, dv) = entry_distances(e, steps, dp0, dv0, k);
                    *o = (morse(&m, dp, cube) + w * dv) as f32;
                }
            }
            CompatibilityMode::AdditiveLocal => {
                for (e, o) in out.iter_mut().enumerate() {
                    let (dp, dv) = entry_distances(e, steps, dp0, dv0, k);
                    let (psi, reach) = morse_and_reach(&m, dp, cube);
                    *o = (psi + w * reach * dv) as f32;
                }
            }
        }
    }
}

/// Label pairs (a of i, b of j) whose predicted velocities are bit-identical (±0 equal).
fn identical_velocity_pairs(i: &LabelSet, j: &LabelSet) -> Vec<IdenticalPair> {
    let key = |v: &Vec3| [v.x + 0.0, v.y + 0.0, v.z + 0.0].map(f64::to_bits);
    let mut by_velocity: Vec<([u64; 3], usize)> = j
        .predictions
        .iter()
        .enumerate()
        .map(|(b, pr)| (key(&pr.velocity), b))
        .collect();
    by_velocity.sort_unstable();
    let mut out = Vec::new();
    for (a, pa) in i.predictions.iter().enumerate() {
        let k = key(&pa.velocity);
        let first = by_velocity.partition_point(|(v, _)| *v < k);
        for &(_, b) in by_velocity[first..].iter().take_while(|(v, _)| *v == k) {
            out.push((i.labels[a], j.labels[b]));
        }
    }
    out
}
