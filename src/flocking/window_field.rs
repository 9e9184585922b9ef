//! The fast path's pair expectation: Σ_l′ Q_j(l′)·φ_ij(l, l′) read from the shared
//! difference tables of [`super::pair_tables`] as a correlation over contiguous windows.
//!
//! Contract:
//! - With G the table of the pair lo < hi (G[C + pad(b) − pad(a)] = φ(a of lo, b of hi)):
//!   the field on lo is E_lo[a] = Σ_b Q_hi(b)·G[pad(b) + (C − pad(a))] and the field on hi is
//!   E_hi[b] = Σ_a Q_lo(a)·G[(C − pad(a)) + pad(b)]. Both are
//!   `acc[x] = Σ_n q_n·G[s_n + x]` over one window x ∈ [0, window) — the source's labels give
//!   the starts s_n (pad(b) for a source above the receiver, C − pad(a) below it) and the
//!   receiver reads its labels at the other offset. No per-neighbourhood matrices are built.
//! - The kernel sums in f32, lane by lane, in a fixed order (two interleaved partial sums
//!   over the source labels, even and odd, added at the end) with fused multiply-adds
//!   (`f32::mul_add`: one rounding per term on every machine — a hardware FMA on AVX2 and
//!   AVX-512, the correctly rounded library routine elsewhere); it is compiled for several
//!   instruction sets (`multiversion`) with the same operations on each, so results are
//!   identical on every machine and thread count. Each pair's f32 window sum is added to an
//!   f64 window (one for sources above the receiver, one for sources below, in node order)
//!   and a node update reads its labels out of the two once.
//! - `constant` mode: the bool quirk's bit-identical label pairs are subtracted again (the
//!   exact f32 product the window added, in f64), so φ = 0 there up to the f32 rounding of
//!   the window sum.
//! - A pair with a fixed node (an obstacle) has no table and is computed directly in f64.

use std::cell::RefCell;

use super::energy::PairFactor;
use super::mfa::{DirectFactors, Neighbourhood, PairExpectation};
use super::pair_tables::{PairTables, LANES};
use super::planner::RobotLabels;

const NO_TABLE: u32 = u32::MAX;

/// Per-neighbourhood view of the shared tables.
pub struct WindowField<'a> {
    tables: &'a PairTables,
    nb: &'a Neighbourhood<'a>,
    direct: DirectFactors<'a>,
    /// Per node and kept label: pad(l) (borrowed from the per-robot label data).
    pad: Vec<&'a [u32]>,
    /// Per node and kept label: C − pad(l).
    flipped: Vec<&'a [u32]>,
    /// Node pair i·n + j → table index, or [`NO_TABLE`] (direct path).
    table_of: Vec<u32>,
    scratch: RefCell<Scratch>,
}

#[derive(Default)]
struct Scratch {
    q: Vec<f32>,
    /// Window sums of sources below / above the receiver (f64).
    below: Vec<f64>,
    above: Vec<f64>,
}

impl<'a> WindowField<'a> {
    pub(super) fn new(
        tables: &'a PairTables,
        nb: &'a Neighbourhood<'a>,
        factor: PairFactor,
        labels: &'a [RobotLabels],
    ) -> Self {
        let pad = nb
            .nodes
            .iter()
            .map(|n| labels[n.robot].pad.as_slice())
            .collect();
        let flipped = nb
            .nodes
            .iter()
            .map(|n| labels[n.robot].flipped.as_slice())
            .collect();
        let n = nb.nodes.len();
        let mut table_of = vec![NO_TABLE; n * n];
        for (i, ni) in nb.nodes.iter().enumerate() {
            for (j, nj) in nb.nodes.iter().enumerate().skip(i + 1) {
                if ni.fixed || nj.fixed || ni.robot == nj.robot {
                    continue;
                }
                if let Some(t) = tables.lookup(ni.robot, nj.robot) {
                    table_of[i * n + j] = t as u32;
                    table_of[j * n + i] = t as u32;
                }
            }
        }
        Self {
            tables,
            nb,
            direct: DirectFactors {
                neighbourhood: nb,
                factor,
            },
            pad,
            flipped,
            table_of,
            scratch: RefCell::new(Scratch::default()),
        }
    }
}

impl WindowField<'_> {
    /// The table of node pair (i, j), if it has one.
    #[inline]
    fn table_index(&self, i: usize, j: usize) -> Option<usize> {
        let n = self.nb.nodes.len();
        match self.table_of.get(i * n + j) {
            Some(&t) if t != NO_TABLE => Some(t as usize),
            _ => None,
        }
    }

    /// (window starts from the source's labels, read offsets of the receiver's labels, and
    /// whether the receiver is the pair's lower robot).
    #[inline]
    fn offsets(&self, i: usize, j: usize) -> (&[u32], &[u32], bool) {
        let receiver_is_lo = self.nb.nodes[i].robot < self.nb.nodes[j].robot;
        if receiver_is_lo {
            (self.pad[j], self.flipped[i], true)
        } else {
            (self.flipped[j], self.pad[i], false)
        }
    }

    /// Subtract the `constant` quirk's bit-identical label pairs of table t again.
    fn remove_identical(&self, i: usize, j: usize, t: usize, q_j: &[f32], out: &mut [f64]) {
        let identical = self.tables.identical(t);
        if identical.is_empty() {
            return;
        }
        let table = self.tables.table(t);
        let (starts, reads, receiver_is_lo) = self.offsets(i, j);
        let (ni, nj) = (&self.nb.nodes[i], &self.nb.nodes[j]);
        for &(l_lo, l_hi) in identical {
            let (l_i, l_j) = if receiver_is_lo {
                (l_lo, l_hi)
            } else {
                (l_hi, l_lo)
            };
            if let (Ok(a), Ok(b)) = (ni.labels.binary_search(&l_i), nj.labels.binary_search(&l_j)) {
                let g = table[(starts[b] + reads[a]) as usize];
                out[a] -= (q_j[b] * g) as f64;
            }
        }
    }
}

impl PairExpectation for WindowField<'_> {
    fn accumulate(&self, i: usize, j: usize, q_j: &[f64], out: &mut [f64]) {
        let Some(t) = self.table_index(i, j) else {
            return self.direct.accumulate(i, j, q_j, out);
        };
        let (starts, reads, _) = self.offsets(i, j);
        let mut scratch = self.scratch.borrow_mut();
        let Scratch { q, below, .. } = &mut *scratch;
        q.clear();
        q.extend(q_j.iter().map(|&x| x as f32));
        below.clear();
        below.resize(self.tables.layout.window, 0.0);
        correlate(self.tables.table(t), starts, q, below);
        for (o, &x) in out.iter_mut().zip(reads) {
            *o += below[x as usize];
        }
        self.remove_identical(i, j, t, q, out);
    }

    /// One window sum per source into two f64 windows (sources above the receiver, read at
    /// C − pad, and below it, read at pad), then one read-out: E(a) += above + below.
    fn field(&self, i: usize, marginals: &[Vec<f64>], out: &mut [f64]) {
        let window = self.tables.layout.window;
        let mut scratch = self.scratch.borrow_mut();
        let Scratch { q, below, above } = &mut *scratch;
        below.clear();
        below.resize(window, 0.0);
        above.clear();
        above.resize(window, 0.0);
        for (j, q_j) in marginals.iter().enumerate() {
            if j == i {
                continue;
            }
            let Some(t) = self.table_index(i, j) else {
                self.direct.accumulate(i, j, q_j, out);
                continue;
            };
            let (starts, _, receiver_is_lo) = self.offsets(i, j);
            q.clear();
            q.extend(q_j.iter().map(|&x| x as f32));
            let into = if receiver_is_lo {
                &mut *above
            } else {
                &mut *below
            };
            correlate(self.tables.table(t), starts, q, into);
            self.remove_identical(i, j, t, q, out);
        }
        let (pad, flipped) = (self.pad[i], self.flipped[i]);
        for ((o, &p), &f) in out.iter_mut().zip(pad).zip(flipped) {
            *o += above[f as usize] + below[p as usize];
        }
    }
}

multiversioned! {
    /// acc[x] += Σ_n q[n]·table[starts[n] + x] for x ∈ [0, acc.len()), acc.len() a multiple
    /// of [`LANES`], every window inside `table`: summed in f32 per window (see the module
    /// contract for the order), then added to the f64 accumulator.
    fn correlate(table: &[f32], starts: &[u32], q: &[f32], acc: &mut [f64]) {
        match acc.len() / LANES {
            1 => correlate_blocks::<1>(table, starts, q, acc),
            2 => correlate_blocks::<2>(table, starts, q, acc),
            3 => correlate_blocks::<3>(table, starts, q, acc),
            _ => {
                for (c, chunk) in acc.chunks_exact_mut(3 * LANES).enumerate() {
                    let shifted = &table[c * 3 * LANES..];
                    correlate_blocks::<3>(shifted, starts, q, chunk);
                }
                let done = acc.len() / (3 * LANES) * 3 * LANES;
                let rest = &mut acc[done..];
                let shifted = &table[done..];
                match rest.len() / LANES {
                    1 => correlate_blocks::<1>(shifted, starts, q, rest),
                    2 => correlate_blocks::<2>(shifted, starts, q, rest),
                    _ => {}
                }
            }
        }
    }
}

/// [`correlate`] over exactly `C` blocks of [`LANES`]: for every source label (in order,
/// alternating between two partial sums), C window blocks are multiplied by q and added;
/// the two partial sums are added at the end, converted and added to `acc`.
#[inline(always)]
fn correlate_blocks<const C: usize>(table: &[f32], starts: &[u32], q: &[f32], acc: &mut [f64]) {
    let len = starts.len().min(q.len());
    let mut even = [[0.0f32; LANES]; C];
    let mut odd = [[0.0f32; LANES]; C];
    let mut n = 0;
    while n + 1 < len {
        add_window::<C>(&mut even, table, starts[n], q[n]);
        add_window::<C>(&mut odd, table, starts[n + 1], q[n + 1]);
        n += 2;
    }
    if n < len {
        add_window::<C>(&mut even, table, starts[n], q[n]);
    }
    for (c, out) in acc.chunks_exact_mut(LANES).take(C).enumerate() {
        for l in 0..LANES {
            out[l] += (even[c][l] + odd[c][l]) as f64;
        }
    }
}

/// part += qn·table[start..start + C·LANES].
#[inline(always)]
fn add_window<const C: usize>(part: &mut [[f32; LANES]; C], table: &[f32], start: u32, qn: f32) {
    let s = start as usize;
    let w = &table[s..s + C * LANES];
    for c in 0..C {
        let wc: &[f32; LANES] = w[c * LANES..(c + 1) * LANES]
            .try_into()
            .expect("block of LANES");
        for l in 0..LANES {
            part[c][l] = qn.mul_add(wc[l], part[c][l]);
        }
    }
}
