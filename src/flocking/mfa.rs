//! One neighbourhood solve: mean-field inference on the complete MRF of a root and its k
//! nearest robots (the paper's mean-field iterations, with the authors' sequential schedule
//! and a synchronous one).
//!
//! Contract:
//! - Node 0 is the root. Each node carries its kept (unmasked) labels with predictions and
//!   unary energies; marginals Q_i live on the kept labels only (masked labels have
//!   probability 0 by construction). A *fixed* node (an obstacle) has one "hold" label and
//!   is never updated.
//! - Initialisation Q_i ∝ exp(−ψ_u). Update E_i(l) = ψ_u(l) + Σ_{j≠i} Σ_l′ Q_j(l′)·φ_ij(l, l′),
//!   Q_i = softmax(−E_i) with the minimum energy subtracted before exp (log-sum-exp).
//! - The pair expectation Σ_l′ Q_j(l′)·φ_ij(l, l′) is supplied by a [`PairExpectation`]:
//!   [`DirectFactors`] recomputes every factor from the predictions (the straightforward
//!   path, as the authors do); the planner's shared difference tables are the fast path.
//!   The schedule logic below is the same for both, so they differ only in the factor
//!   arithmetic.
//! - `sequential`: FIFO [0, 1, …, k]; pop, recompute in place, push back if some probability
//!   moved by more than the absolute tolerance; capped at `max_sweeps·n` node updates. A
//!   "sweep" is one pass over the queue as it stood when the pass began.
//! - `synchronous`: all nodes from the previous sweep; optional damping; stop when
//!   max_i KL(Q_i^new ‖ Q_i^old) < ε or at `max_sweeps`.
//! - Diagnostics: sweeps, node updates, max_i KL(new ‖ old) of each sweep, final KL. KL is
//!   computed from ln Q = c − E, which the softmax gives without a logarithm per label
//!   (a damped update takes the logarithm of its mixture).
//! - The action is argmax Q_root, first maximum wins ties.

use std::borrow::Cow;
use std::collections::VecDeque;

use super::actions::Prediction;
use super::config::ScheduleMode;
use super::energy::PairFactor;
use super::fastmath;
use super::SolveDiagnostics;

/// One MRF variable. The label data is borrowed from the planner's per-robot tables
/// (owned when built by hand, e.g. in tests).
#[derive(Debug, Clone, PartialEq)]
pub struct Node<'a> {
    /// Robot index in the swarm.
    pub robot: usize,
    /// Kept lattice label indices, ascending.
    pub labels: Cow<'a, [usize]>,
    pub predictions: Cow<'a, [Prediction]>,
    /// ψ_u per kept label.
    pub unary: Cow<'a, [f64]>,
    /// An obstacle: single hold label, never updated.
    pub fixed: bool,
}

/// The root (node 0) and its neighbours.
#[derive(Debug, Clone, PartialEq)]
pub struct Neighbourhood<'a> {
    pub nodes: Vec<Node<'a>>,
}

/// Stopping and schedule settings of one solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    pub mode: ScheduleMode,
    pub tolerance: f64,
    pub kl_epsilon: f64,
    pub max_sweeps: usize,
    pub damping: f64,
}

/// Supplies Σ_l′ Q_j(l′)·φ_ij(l, l′) for every kept label l of node i.
pub trait PairExpectation {
    /// Add the expectation for every kept label of node `i` into `out` (len = labels of i).
    fn accumulate(&self, i: usize, j: usize, q_j: &[f64], out: &mut [f64]);

    /// The solve's promise: `q_i` is node i's marginal that the following [`field`] calls
    /// read, until node i is observed again (called for every node before the first
    /// update and whenever a marginal the updates read changes). The default ignores it.
    ///
    /// [`field`]: PairExpectation::field
    fn observe(&self, _i: usize, _q_i: &[f64]) {}

    /// Add Σ_{j≠i} of the expectations of node `i` into `out`: the whole pairwise field of
    /// one node update. `marginals` are the observed ones. The default sums
    /// [`PairExpectation::accumulate`] in node order; an implementation may group the
    /// terms differently (in a fixed order).
    fn field(&self, i: usize, marginals: &[Vec<f64>], out: &mut [f64]) {
        for (j, q_j) in marginals.iter().enumerate() {
            if j != i {
                self.accumulate(i, j, q_j, out);
            }
        }
    }
}

/// The straightforward path: every factor recomputed from the two predictions.
pub struct DirectFactors<'a> {
    pub neighbourhood: &'a Neighbourhood<'a>,
    pub factor: PairFactor,
}

impl PairExpectation for DirectFactors<'_> {
    fn accumulate(&self, i: usize, j: usize, q_j: &[f64], out: &mut [f64]) {
        let ni = &self.neighbourhood.nodes[i];
        let nj = &self.neighbourhood.nodes[j];
        for (o, pi) in out.iter_mut().zip(ni.predictions.iter()) {
            let mut sum = 0.0;
            for (q, pj) in q_j.iter().zip(nj.predictions.iter()) {
                if *q != 0.0 {
                    sum += q * self.factor.evaluate(
                        &pi.position,
                        &pi.velocity,
                        &pj.position,
                        &pj.velocity,
                    );
                }
            }
            *o += sum;
        }
    }
}

/// Result of one solve.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// Marginals on each node's kept labels.
    pub marginals: Vec<Vec<f64>>,
    pub diagnostics: SolveDiagnostics,
}

impl Solution {
    /// Index (into the root's kept labels) of the root's most probable label; first max wins.
    pub fn root_choice(&self) -> usize {
        argmax_first(&self.marginals[0])
    }
}

/// First index of the maximum (NaN never wins).
pub fn argmax_first(values: &[f64]) -> usize {
    let mut best = 0;
    let mut best_value = f64::NEG_INFINITY;
    for (i, &v) in values.iter().enumerate() {
        if v > best_value {
            best = i;
            best_value = v;
        }
    }
    best
}

/// Q ∝ exp(−E), subtracting the minimum energy first.
pub fn softmax_neg(energies: &[f64], out: &mut Vec<f64>) {
    out.clear();
    out.resize(energies.len(), 0.0);
    fastmath::softmax_neg_into(energies, out);
}

/// [`softmax_neg`] that also writes ln Q into `log_out` (exact from the energies; for the
/// uniform fallback ln(1/n)).
pub fn softmax_neg_with_logs(energies: &[f64], out: &mut Vec<f64>, log_out: &mut Vec<f64>) {
    out.resize(energies.len(), 0.0);
    log_out.resize(energies.len(), 0.0);
    fastmath::softmax_neg_with_logs_into(energies, out, log_out);
}

/// Buffers of one node update, reused across updates.
#[derive(Default)]
struct Update {
    energies: Vec<f64>,
    /// The node's new marginal and its logarithm.
    q: Vec<f64>,
    log_q: Vec<f64>,
}

impl Update {
    /// Recompute node i from the (observed) `marginals`.
    fn compute(
        &mut self,
        nb: &Neighbourhood,
        field: &impl PairExpectation,
        i: usize,
        marginals: &[Vec<f64>],
    ) {
        self.energies.clear();
        self.energies.extend_from_slice(&nb.nodes[i].unary);
        field.field(i, marginals, &mut self.energies);
        softmax_neg_with_logs(&self.energies, &mut self.q, &mut self.log_q);
    }
}

/// KL(new ‖ old) in nats from the marginals and their logarithms (terms with new = 0
/// contribute 0; ln old is floored at ln 1e-300).
fn kl_from_logs(new: &[f64], ln_new: &[f64], ln_old: &[f64]) -> f64 {
    fastmath::kl_terms_from_logs(new, ln_new, ln_old).max(0.0)
}

/// The initial marginals Q_i ∝ exp(−ψ_u).
pub fn initial_marginals(nb: &Neighbourhood) -> Vec<Vec<f64>> {
    nb.nodes
        .iter()
        .map(|n| {
            let mut q = Vec::new();
            softmax_neg(&n.unary, &mut q);
            q
        })
        .collect()
}

/// Run mean-field inference on one neighbourhood.
pub fn solve(nb: &Neighbourhood, field: &impl PairExpectation, schedule: &Schedule) -> Solution {
    let (mut marginals, mut logs) = (Vec::new(), Vec::new());
    for n in &nb.nodes {
        let (mut q, mut l) = (Vec::new(), Vec::new());
        softmax_neg_with_logs(&n.unary, &mut q, &mut l);
        marginals.push(q);
        logs.push(l);
    }
    solve_from(nb, field, schedule, Initial { marginals, logs })
}

/// Initial marginals softmax(−ψ_u) of every node and their logarithms.
#[derive(Debug, Clone, PartialEq)]
pub struct Initial {
    pub marginals: Vec<Vec<f64>>,
    pub logs: Vec<Vec<f64>>,
}

/// [`solve`] from given initial marginals (e.g. computed once per robot per period by the
/// planner; they must be those of [`softmax_neg_with_logs`] of each node's unaries).
pub fn solve_from(
    nb: &Neighbourhood,
    field: &impl PairExpectation,
    schedule: &Schedule,
    initial: Initial,
) -> Solution {
    let Initial {
        mut marginals,
        mut logs,
    } = initial;
    for (i, q) in marginals.iter().enumerate() {
        field.observe(i, q);
    }
    let free: Vec<usize> = (0..nb.nodes.len())
        .filter(|&i| !nb.nodes[i].fixed)
        .collect();
    let mut diag = SolveDiagnostics {
        sweeps: 0,
        node_updates: 0,
        kl_per_sweep: Vec::new(),
        final_kl: 0.0,
    };
    let mut update = Update::default();
    match schedule.mode {
        ScheduleMode::Sequential => {
            let cap = schedule.max_sweeps.saturating_mul(free.len().max(1));
            let mut queue: VecDeque<usize> = free.iter().copied().collect();
            let mut left_in_sweep = queue.len();
            let mut sweep_kl: f64 = 0.0;
            let mut updates_in_sweep = 0usize;
            while let Some(i) = queue.pop_front() {
                if diag.node_updates >= cap {
                    break;
                }
                update.compute(nb, field, i, &marginals);
                diag.node_updates += 1;
                updates_in_sweep += 1;
                let old = &marginals[i];
                sweep_kl = sweep_kl.max(kl_from_logs(&update.q, &update.log_q, &logs[i]));
                let moved = update
                    .q
                    .iter()
                    .zip(old)
                    .any(|(n, o)| (n - o).abs() > schedule.tolerance);
                std::mem::swap(&mut marginals[i], &mut update.q);
                std::mem::swap(&mut logs[i], &mut update.log_q);
                field.observe(i, &marginals[i]);
                if moved {
                    queue.push_back(i);
                }
                left_in_sweep -= 1;
                if left_in_sweep == 0 {
                    diag.sweeps += 1;
                    diag.kl_per_sweep.push(sweep_kl);
                    sweep_kl = 0.0;
                    updates_in_sweep = 0;
                    left_in_sweep = queue.len();
                }
            }
            if updates_in_sweep > 0 {
                // Stopped by the cap inside a sweep: record the partial sweep.
                diag.sweeps += 1;
                diag.kl_per_sweep.push(sweep_kl);
            }
        }
        ScheduleMode::Synchronous => {
            let mut next = marginals.clone();
            let mut next_logs = logs.clone();
            let lambda = schedule.damping;
            while diag.sweeps < schedule.max_sweeps {
                let mut max_kl: f64 = 0.0;
                for &i in &free {
                    update.compute(nb, field, i, &marginals);
                    if lambda < 1.0 {
                        for (f, o) in update.q.iter_mut().zip(&marginals[i]) {
                            *f = (1.0 - lambda) * o + lambda * *f;
                        }
                        // A mixture: its logarithm is not linear in the energies.
                        fastmath::ln_into(&update.q, &mut update.log_q);
                    }
                    max_kl = max_kl.max(kl_from_logs(&update.q, &update.log_q, &logs[i]));
                    next[i].clone_from(&update.q);
                    next_logs[i].clone_from(&update.log_q);
                }
                diag.node_updates += free.len();
                diag.sweeps += 1;
                diag.kl_per_sweep.push(max_kl);
                std::mem::swap(&mut marginals, &mut next);
                std::mem::swap(&mut logs, &mut next_logs);
                for &i in &free {
                    field.observe(i, &marginals[i]);
                }
                if max_kl < schedule.kl_epsilon {
                    break;
                }
            }
        }
    }
    diag.final_kl = diag.kl_per_sweep.last().copied().unwrap_or(0.0);
    Solution {
        marginals,
        diagnostics: diag,
    }
}

/// The mean-field free energy F(Q) = Σ_i E_Q\[ψ_u\] + Σ_{i<j} E_Q\[φ_ij\] − H(Q), which equals
/// KL(Q ‖ P) − ln Z. Coordinate (sequential) updates never increase it (for symmetric φ).
pub fn free_energy(
    nb: &Neighbourhood,
    field: &impl PairExpectation,
    marginals: &[Vec<f64>],
) -> f64 {
    let mut f = 0.0;
    for (i, node) in nb.nodes.iter().enumerate() {
        let q = &marginals[i];
        for (qa, ua) in q.iter().zip(node.unary.iter()) {
            if *qa > 0.0 {
                f += qa * (ua + qa.ln());
            }
        }
        for (j, q_j) in marginals.iter().enumerate().skip(i + 1) {
            let mut e = vec![0.0; q.len()];
            field.accumulate(i, j, q_j, &mut e);
            f += q.iter().zip(&e).map(|(a, b)| a * b).sum::<f64>();
        }
    }
    f
}
