//! The fast path's pair expectation: Σ_l′ Q_j(l′)·φ_ij(l, l′) read from the shared
//! difference tables of [`super::pair_tables`] as a correlation over contiguous windows.
//!
//! Contract:
//! - With G the table of the pair lo < hi (G[C + pad(b) − pad(a)] = φ(a of lo, b of hi)):
//!   the field on lo is E_lo\[a\] = Σ_b Q_hi(b)·G[pad(b) + (C − pad(a))] and the field on hi is
//!   E_hi\[b\] = Σ_a Q_lo(a)·G[(C − pad(a)) + pad(b)]. Both are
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
//! - The solve reports every marginal it will read next through
//!   [`PairExpectation::observe`]; the field keeps them in f32 (one conversion per node
//!   update instead of one per pair) and sums a node's whole field in one call of the
//!   kernel.

use std::cell::RefCell;

use super::energy::PairFactor;
use super::mfa::{DirectFactors, Neighbourhood, PairExpectation};
use super::pair_tables::{PaddedLattice, PairTables, LANES};
use super::planner::RobotLabels;

const NO_TABLE: u32 = u32::MAX;

/// How node i sees node j: the pair's table (or [`NO_TABLE`]: direct path) and whether i
/// is the pair's lower robot.
#[derive(Debug, Clone, Copy)]
struct Link {
    table: u32,
    receiver_is_lo: bool,
}

/// Per-neighbourhood view of the shared tables.
pub struct WindowField<'a> {
    tables: &'a PairTables,
    nb: &'a Neighbourhood<'a>,
    direct: DirectFactors<'a>,
    /// Per node: its robot's label data (window starts `pad`/`flipped`, read-out offsets
    /// `pad_read`/`flipped_read`).
    node_labels: Vec<&'a RobotLabels>,
    /// Node pair i·n + j → link.
    links: Vec<Link>,
    /// Start of node i's labels in the flat f32 marginal buffer.
    q_start: Vec<usize>,
    scratch: RefCell<Scratch>,
}

#[derive(Default)]
struct Scratch {
    /// The observed marginals of every node, f32, flat.
    q: Vec<f32>,
    /// A single pair's source marginal ([`PairExpectation::accumulate`]).
    single: Vec<f32>,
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
        let node_labels = nb.nodes.iter().map(|n| &labels[n.robot]).collect();
        let n = nb.nodes.len();
        let none = Link {
            table: NO_TABLE,
            receiver_is_lo: false,
        };
        let mut links = vec![none; n * n];
        for (i, ni) in nb.nodes.iter().enumerate() {
            for (j, nj) in nb.nodes.iter().enumerate().skip(i + 1) {
                if ni.fixed || nj.fixed || ni.robot == nj.robot {
                    continue;
                }
                if let Some(t) = tables.lookup(ni.robot, nj.robot) {
                    let i_lo = ni.robot < nj.robot;
                    links[i * n + j] = Link {
                        table: t as u32,
                        receiver_is_lo: i_lo,
                    };
                    links[j * n + i] = Link {
                        table: t as u32,
                        receiver_is_lo: !i_lo,
                    };
                }
            }
        }
        let mut q_start = Vec::with_capacity(n + 1);
        let mut at = 0;
        for node in &nb.nodes {
            q_start.push(at);
            at += node.labels.len();
        }
        q_start.push(at);
        let scratch = Scratch {
            q: vec![0.0; at],
            ..Scratch::default()
        };
        Self {
            tables,
            nb,
            direct: DirectFactors {
                neighbourhood: nb,
                factor,
            },
            node_labels,
            links,
            q_start,
            scratch: RefCell::new(scratch),
        }
    }

    /// (window starts from the source's labels, read offsets of the receiver's labels).
    #[inline]
    fn offsets(&self, i: usize, j: usize, receiver_is_lo: bool) -> (&[u32], &[u32]) {
        if receiver_is_lo {
            (&self.node_labels[j].pad, &self.node_labels[i].flipped)
        } else {
            (&self.node_labels[j].flipped, &self.node_labels[i].pad)
        }
    }

    /// Subtract the `constant` quirk's bit-identical label pairs of table t again.
    fn remove_identical(&self, i: usize, j: usize, link: Link, q_j: &[f32], out: &mut [f64]) {
        let t = link.table as usize;
        let identical = self.tables.identical(t);
        if identical.is_empty() {
            return;
        }
        let table = self.tables.table(t);
        let (starts, reads) = self.offsets(i, j, link.receiver_is_lo);
        let (ni, nj) = (&self.nb.nodes[i], &self.nb.nodes[j]);
        for &(l_lo, l_hi) in identical {
            let (l_i, l_j) = if link.receiver_is_lo {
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
    fn observe(&self, i: usize, q_i: &[f64]) {
        let mut scratch = self.scratch.borrow_mut();
        let (start, end) = (self.q_start[i], self.q_start[i + 1]);
        for (d, &x) in scratch.q[start..end].iter_mut().zip(q_i) {
            *d = x as f32;
        }
    }

    fn accumulate(&self, i: usize, j: usize, q_j: &[f64], out: &mut [f64]) {
        let n = self.nb.nodes.len();
        let link = self.links[i * n + j];
        if link.table == NO_TABLE {
            return self.direct.accumulate(i, j, q_j, out);
        }
        let (starts, _) = self.offsets(i, j, link.receiver_is_lo);
        let reads = if link.receiver_is_lo {
            &self.node_labels[i].flipped_read
        } else {
            &self.node_labels[i].pad_read
        };
        let mut scratch = self.scratch.borrow_mut();
        let Scratch { single, below, .. } = &mut *scratch;
        single.clear();
        single.extend(q_j.iter().map(|&x| x as f32));
        below.clear();
        below.resize(self.tables.layout.window, 0.0);
        let table = self.tables.table(link.table as usize);
        correlate_one(table, starts, single, below, &self.tables.layout);
        for (o, &x) in out.iter_mut().zip(reads) {
            *o += below[x as usize];
        }
        self.remove_identical(i, j, link, single, out);
    }

    /// All sources' window sums into two f64 windows (sources above the receiver, read at
    /// C − pad, and below it, read at pad) in one kernel call, then one read-out:
    /// E(a) += above + below. Reads the observed f32 marginals.
    fn field(&self, i: usize, marginals: &[Vec<f64>], out: &mut [f64]) {
        let n = self.nb.nodes.len();
        let window = self.tables.layout.window;
        let mut scratch = self.scratch.borrow_mut();
        let Scratch {
            q, below, above, ..
        } = &mut *scratch;
        below.clear();
        below.resize(window, 0.0);
        above.clear();
        above.resize(window, 0.0);
        let links = &self.links[i * n..(i + 1) * n];
        for (j, (link, q_j)) in links.iter().zip(marginals).enumerate() {
            if j != i && link.table == NO_TABLE {
                self.direct.accumulate(i, j, q_j, out);
            }
        }
        let sources = Sources {
            values: self.tables.values(),
            layout: &self.tables.layout,
            links,
            receiver: i,
            node_labels: &self.node_labels,
            q,
            q_start: &self.q_start,
        };
        field_windows(&sources, above, below);
        for (j, link) in links.iter().enumerate() {
            if self.tables.tracks_identical() && j != i && link.table != NO_TABLE {
                let q_j = &q[self.q_start[j]..self.q_start[j + 1]];
                self.remove_identical(i, j, *link, q_j, out);
            }
        }
        let (pad, flipped) = (
            &self.node_labels[i].pad_read,
            &self.node_labels[i].flipped_read,
        );
        for ((o, &p), &f) in out.iter_mut().zip(pad).zip(flipped) {
            *o += above[f as usize] + below[p as usize];
        }
    }
}

/// Everything [`field_windows`] reads for one receiver.
struct Sources<'s> {
    values: &'s [f32],
    layout: &'s PaddedLattice,
    links: &'s [Link],
    receiver: usize,
    node_labels: &'s [&'s RobotLabels],
    q: &'s [f32],
    q_start: &'s [usize],
}

multiversioned! {
    /// For every source j ≠ receiver with a table, in node order: its window sum into
    /// `above` (receiver is the lower robot: starts pad(b)) or `below` (starts C − pad(a)).
    fn field_windows(s: &Sources, above: &mut [f64], below: &mut [f64]) {
        for (j, link) in s.links.iter().enumerate() {
            if j == s.receiver || link.table == NO_TABLE {
                continue;
            }
            let t = link.table as usize;
            let len = s.layout.table_len;
            let table = &s.values[t * len..(t + 1) * len];
            let q = &s.q[s.q_start[j]..s.q_start[j + 1]];
            if link.receiver_is_lo {
                correlate_slabs(table, &s.node_labels[j].pad, q, above, s.layout);
            } else {
                correlate_slabs(table, &s.node_labels[j].flipped, q, below, s.layout);
            }
        }
    }
}

multiversioned! {
    /// One source's window sum (see [`correlate`]).
    fn correlate_one(
        table: &[f32],
        starts: &[u32],
        q: &[f32],
        acc: &mut [f64],
        layout: &PaddedLattice,
    ) {
        correlate_slabs(table, starts, q, acc, layout);
    }
}

/// [`correlate`] slab by slab: slab s of the compact window `acc` sums the table from
/// offset s·slab_stride (see [`PaddedLattice`]).
#[inline(always)]
fn correlate_slabs(
    table: &[f32],
    starts: &[u32],
    q: &[f32],
    acc: &mut [f64],
    layout: &PaddedLattice,
) {
    for (s, slab) in acc.chunks_exact_mut(layout.slab_window).enumerate() {
        correlate(&table[s * layout.slab_stride..], starts, q, slab);
    }
}

/// acc[x] += Σ_n q[n]·table[starts[n] + x] for x ∈ [0, acc.len()), acc.len() a multiple of
/// [`LANES`], every window inside `table`: summed in f32 per window (see the module
/// contract for the order), then added to the f64 accumulator.
#[inline(always)]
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
