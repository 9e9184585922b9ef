//! The whole-swarm MFA planner: every active robot's neighbourhood solved each period, in
//! parallel, results in robot order.
//!
//! Two paths that must choose the same actions (tested):
//! - [`PlannerPath::Straightforward`]: one root after another, every pair factor recomputed
//!   from the two predictions in f64 (the authors' approach).
//! - [`PlannerPath::Optimised`]: (1) neighbourhoods from a uniform grid (ring scan), labels,
//!   predictions and unaries computed once per robot per period; (2) *shared pair tables*
//!   ([`super::pair_tables`]): φ_ij depends on l, l′ only through the lattice difference
//!   u_l − u_l′ (both predicted differences are affine in it), so for every unordered
//!   pair {i, j} that occurs in any neighbourhood one table over the (2m−1)^D differences is computed once per period
//!   (f64 with a vectorised exp, stored as f32); (3) every pair expectation is a
//!   correlation of the source's marginal with a contiguous window of that table
//!   ([`super::window_field`]) — no per-neighbourhood matrices; (4) softmax and KL with a
//!   vectorised exp/ln ([`super::fastmath`], shared with the straightforward path);
//!   (5) roots are solved in spatial Z-order and tables stored in that order, so
//!   neighbouring roots find their tables in cache; (6) rayon across table builds and
//!   across roots. Everything is a pure function of the inputs and every reduction runs
//!   in a fixed order, so the plan is identical run to run, for any thread count and on
//!   any instruction set.
//!
//! The `constant` mode's bool quirk (factor 0 when the two predicted velocities are
//! bit-identical) is not a function of the difference alone in floating point, so the fast
//! path keeps, per pair, the exact list of label pairs whose predicted velocities are
//! bit-identical and removes those terms again.

use std::borrow::Cow;

use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::actions::{masked_labels, Horizon, LabelSet, Lattice, Prediction, SpeedLimit};
use super::config::{ControllerConfig, MfaParams, ParamError};
use super::energy::{PairFactor, Roost};
use super::mfa::{
    softmax_neg_with_logs, solve_from, DirectFactors, Initial, Neighbourhood, Node, Schedule,
};
use super::pair_tables::{PaddedLattice, PairTables};
use super::window_field::WindowField;
use super::{Controller, RobotInput, RobotPlan, RobotStatus, RoostState, SwarmPlan};
use crate::model::Vec3;

/// Which implementation plans the swarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlannerPath {
    Optimised,
    Straightforward,
}

/// The MFA controller.
#[derive(Debug, Clone)]
pub struct MfaController {
    pub params: MfaParams,
    pub k: usize,
    pub path: PlannerPath,
    lattice: Lattice,
    padded: PaddedLattice,
    name: String,
    table_buffer: TableBuffer,
    /// The roost of the next plans (`params.roost_center` at rest until set).
    roost: RoostState,
}

/// The pair-table values buffer kept between periods (only an allocation: no value in it
/// is ever read before it is written, so plans do not depend on it). A clone starts empty.
#[derive(Default)]
struct TableBuffer(std::sync::Mutex<Vec<f32>>);

impl TableBuffer {
    fn take(&self) -> Vec<f32> {
        self.0
            .lock()
            .map(|mut b| std::mem::take(&mut *b))
            .unwrap_or_default()
    }

    /// Keep the larger of the kept and the returned buffer (a one-root plan must not
    /// replace the whole swarm's buffer with a small one).
    fn give_back(&self, values: Vec<f32>) {
        if let Ok(mut b) = self.0.lock() {
            if values.capacity() > b.capacity() {
                *b = values;
            }
        }
    }
}

impl Clone for TableBuffer {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl std::fmt::Debug for TableBuffer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("TableBuffer")
    }
}

/// Per-robot label data for one period (shared by every neighbourhood holding the robot).
#[derive(Debug, Clone)]
pub(super) struct RobotLabels {
    pub(super) set: LabelSet,
    pub(super) unary: Vec<f64>,
    /// softmax(−ψ_u) and its logarithm: the robot's initial marginal in every
    /// neighbourhood.
    pub(super) initial: Vec<f64>,
    pub(super) initial_log: Vec<f64>,
    /// Padded positions pad(l) and C − pad(l) of the kept labels (empty when fixed): the
    /// window starts of this robot as a source, and (compacted, `*_read`) where it reads
    /// its field as a receiver.
    pub(super) pad: Vec<u32>,
    pub(super) flipped: Vec<u32>,
    pub(super) pad_read: Vec<u32>,
    pub(super) flipped_read: Vec<u32>,
    pub(super) fixed: bool,
}

impl RobotLabels {
    /// Placeholder for a robot no neighbourhood of this call contains.
    fn unused() -> Self {
        Self {
            set: LabelSet {
                labels: Vec::new(),
                predictions: Vec::new(),
            },
            unary: Vec::new(),
            initial: Vec::new(),
            initial_log: Vec::new(),
            pad: Vec::new(),
            flipped: Vec::new(),
            pad_read: Vec::new(),
            flipped_read: Vec::new(),
            fixed: true,
        }
    }

    fn new(set: LabelSet, unary: Vec<f64>, fixed: bool, padded: &PaddedLattice) -> Self {
        let (mut initial, mut initial_log) = (Vec::new(), Vec::new());
        softmax_neg_with_logs(&unary, &mut initial, &mut initial_log);
        let pad: Vec<u32> = if fixed {
            Vec::new()
        } else {
            set.labels.iter().map(|&l| padded.pad[l]).collect()
        };
        let flipped: Vec<u32> = pad.iter().map(|&x| padded.centre - x).collect();
        let pad_read = pad.iter().map(|&x| padded.compact(x)).collect();
        let flipped_read = flipped.iter().map(|&x| padded.compact(x)).collect();
        Self {
            set,
            unary,
            initial,
            initial_log,
            pad,
            flipped,
            pad_read,
            flipped_read,
            fixed,
        }
    }
}

/// The members' initial marginals (and their logarithms) from the per-robot tables.
fn initial(members: &[usize], labels: &[RobotLabels]) -> Initial {
    Initial {
        marginals: members.iter().map(|&j| labels[j].initial.clone()).collect(),
        logs: members
            .iter()
            .map(|&j| labels[j].initial_log.clone())
            .collect(),
    }
}

impl MfaController {
    /// Build from a config (not validated against a swarm size here; see
    /// [`super::build_controller`]).
    pub fn new(config: &ControllerConfig, path: PlannerPath) -> Result<Self, ParamError> {
        if config.dims != 2 && config.dims != 3 {
            return Err(ParamError::Dims(config.dims));
        }
        let params = config.resolve();
        Ok(Self::from_params(
            params,
            config.k,
            path,
            format!("mfa/{:?}", config.preset).to_lowercase(),
        ))
    }

    /// Build from explicit parameters.
    pub fn from_params(params: MfaParams, k: usize, path: PlannerPath, name: String) -> Self {
        let lattice = Lattice::from_params(&params);
        let roost = RoostState::fixed(params.roost_center());
        Self {
            roost,
            params,
            k,
            path,
            padded: PaddedLattice::new(&lattice),
            lattice,
            name,
            table_buffer: TableBuffer::default(),
        }
    }

    pub fn lattice(&self) -> &Lattice {
        &self.lattice
    }

    fn schedule(&self) -> Schedule {
        Schedule {
            mode: self.params.schedule,
            tolerance: self.params.tolerance,
            kl_epsilon: self.params.kl_epsilon,
            max_sweeps: self.params.max_sweeps,
            damping: self.params.damping,
        }
    }

    /// The roost energy of this period: predictions (at t + τ) are scored against where
    /// the roost will be at t + τ.
    fn roost_energy(&self) -> Roost {
        Roost {
            center: self.roost.ahead(self.params.lookahead_s),
            velocity: self.roost.velocity,
            ..Roost::from_params(&self.params)
        }
    }

    fn robot_labels(&self, r: &RobotInput) -> RobotLabels {
        let roost = self.roost_energy();
        match r.status {
            RobotStatus::Obstacle => {
                let pr = Prediction {
                    position: r.position,
                    velocity: Vec3::zeros(),
                };
                RobotLabels::new(
                    LabelSet {
                        labels: vec![usize::MAX],
                        predictions: vec![pr],
                    },
                    vec![roost.energy_of(&pr)],
                    true,
                    &self.padded,
                )
            }
            RobotStatus::Active | RobotStatus::Neighbour => {
                let limit = SpeedLimit::from_params(&self.params);
                let set = masked_labels(
                    &self.lattice,
                    &r.position,
                    &r.velocity,
                    &Horizon::from_params(&self.params),
                    &limit,
                );
                let mut unary = vec![0.0; set.predictions.len()];
                roost.energies(&set.predictions, &mut unary);
                RobotLabels::new(set, unary, false, &self.padded)
            }
        }
    }

    fn neighbourhood<'a>(&self, members: &[usize], labels: &'a [RobotLabels]) -> Neighbourhood<'a> {
        Neighbourhood {
            nodes: members
                .iter()
                .map(|&j| Node {
                    robot: j,
                    labels: Cow::Borrowed(&labels[j].set.labels),
                    predictions: Cow::Borrowed(&labels[j].set.predictions),
                    unary: Cow::Borrowed(&labels[j].unary),
                    fixed: labels[j].fixed,
                })
                .collect(),
        }
    }

    fn finish(
        &self,
        nb: &Neighbourhood,
        sol: super::mfa::Solution,
        members: Vec<usize>,
    ) -> RobotPlan {
        let choice = sol.root_choice();
        let label = nb.nodes[0].labels[choice];
        RobotPlan {
            acceleration: self.lattice.executed[label],
            label_index: Some(label),
            neighbors: members,
            diagnostics: Some(sol.diagnostics),
        }
    }

    /// Plan with the straightforward path regardless of `self.path`.
    pub fn plan_straightforward(&self, robots: &[RobotInput]) -> SwarmPlan {
        let positions: Vec<Vec3> = robots.iter().map(|r| r.position).collect();
        let factor = PairFactor::from_params(&self.params);
        let schedule = self.schedule();
        let labels: Vec<RobotLabels> = robots.iter().map(|r| self.robot_labels(r)).collect();
        let robots_out = (0..robots.len())
            .map(|root| {
                if !robots[root].status.is_planned() {
                    return RobotPlan::hold();
                }
                let members = super::neighborhood::k_nearest(&positions, root, self.k);
                let nb = self.neighbourhood(&members, &labels);
                let field = DirectFactors {
                    neighbourhood: &nb,
                    factor,
                };
                let sol = solve_from(&nb, &field, &schedule, initial(&members, &labels));
                self.finish(&nb, sol, members)
            })
            .collect();
        SwarmPlan { robots: robots_out }
    }

    /// Plan with the optimised path regardless of `self.path`.
    pub fn plan_optimised(&self, robots: &[RobotInput]) -> SwarmPlan {
        let positions: Vec<Vec3> = robots.iter().map(|r| r.position).collect();
        let hoods = super::neighborhood::all_neighbourhoods(&positions, self.k)
            .into_iter()
            .enumerate()
            .collect();
        SwarmPlan {
            robots: self.plan_neighbourhoods(robots, hoods),
        }
    }

    /// The optimised path for some roots only (one plan per entry of `roots`, in order):
    /// labels and pair tables are built just for the robots and pairs those roots need.
    /// `plan_roots(robots, &[r])` is one neighbourhood solve, tables included.
    pub fn plan_roots(&self, robots: &[RobotInput], roots: &[usize]) -> Vec<RobotPlan> {
        let positions: Vec<Vec3> = robots.iter().map(|r| r.position).collect();
        let hoods: Vec<(usize, Vec<usize>)> = roots
            .par_iter()
            .filter(|&&r| r < robots.len())
            .map(|&r| (r, super::neighborhood::k_nearest(&positions, r, self.k)))
            .collect();
        self.plan_neighbourhoods(robots, hoods)
    }

    /// Solve the given (root, members) neighbourhoods with shared tables.
    fn plan_neighbourhoods(
        &self,
        robots: &[RobotInput],
        hoods: Vec<(usize, Vec<usize>)>,
    ) -> Vec<RobotPlan> {
        let positions: Vec<Vec3> = robots.iter().map(|r| r.position).collect();
        // Z-order only pays off for many neighbourhoods (it orders storage, not values).
        let order = if hoods.len() >= 64 {
            super::neighborhood::spatial_order(&positions, self.params.dims)
        } else {
            (0..robots.len()).collect()
        };
        let mut needed = vec![false; robots.len()];
        for (root, members) in &hoods {
            if robots[*root].status == RobotStatus::Active {
                members.iter().for_each(|&j| needed[j] = true);
            }
        }
        let labels: Vec<RobotLabels> = robots
            .par_iter()
            .zip(&needed)
            .map(|(r, &need)| {
                if need {
                    self.robot_labels(r)
                } else {
                    RobotLabels::unused()
                }
            })
            .collect();
        let tables = PairTables::build(
            &self.params,
            self.padded.clone(),
            robots,
            &hoods,
            &labels,
            &order,
            self.table_buffer.take(),
        );
        let factor = PairFactor::from_params(&self.params);
        let schedule = self.schedule();
        // Solve in the spatial order of the roots (neighbouring roots share tables, so
        // they stay in cache), then put the plans back in the order of `hoods`.
        let mut rank = vec![0usize; robots.len()];
        for (r, &robot) in order.iter().enumerate() {
            rank[robot] = r;
        }
        let mut visit: Vec<(usize, usize)> = hoods
            .iter()
            .enumerate()
            .map(|(h, (root, _))| (rank[*root], h))
            .collect();
        visit.sort_unstable();
        let solved: Vec<RobotPlan> = visit
            .par_iter()
            .map(|&(_, h)| {
                let (root, members) = &hoods[h];
                if !robots[*root].status.is_planned() {
                    return RobotPlan::hold();
                }
                let nb = self.neighbourhood(members, &labels);
                let field = WindowField::new(&tables, &nb, factor, &labels);
                let sol = solve_from(&nb, &field, &schedule, initial(members, &labels));
                self.finish(&nb, sol, members.clone())
            })
            .collect();
        let mut in_order: Vec<Option<RobotPlan>> = vec![None; hoods.len()];
        for (&(_, h), plan) in visit.iter().zip(solved) {
            in_order[h] = Some(plan);
        }
        self.table_buffer.give_back(tables.into_values());
        in_order
            .into_iter()
            .map(|p| p.unwrap_or_else(RobotPlan::hold))
            .collect()
    }
}

impl Controller for MfaController {
    fn plan(&mut self, robots: &[RobotInput], _rng: &mut ChaCha8Rng) -> SwarmPlan {
        match self.path {
            PlannerPath::Optimised => self.plan_optimised(robots),
            PlannerPath::Straightforward => self.plan_straightforward(robots),
        }
    }

    fn planning_period_s(&self) -> f64 {
        1.0 / self.params.planning_rate_hz
    }

    fn name(&self) -> String {
        self.name.clone()
    }

    fn set_roost(&mut self, roost: RoostState) {
        self.roost = roost;
    }
}
