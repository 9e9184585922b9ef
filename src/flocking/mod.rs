//! Mean-field flocking (pure): energies, the action lattice, neighbourhoods, the MFA solve,
//! the parallel whole-swarm planner, classic baselines and flocking metrics.
//!
//! Method: Fernando, "Online Flocking Control of UAVs with Mean-Field Approximation"
//! (ICRA 2021), and the authors' released code (malintha/mean_field_flocking, commit f644fbb),
//! which disagrees with the paper's text in places; each disagreement is a named parameter
//! (see [`config`]).
//!
//! Contract (what the station core relies on):
//! - Pure: no I/O, no clock reads, no global state, no threads spawned except rayon's pool
//!   inside the planner. Randomness comes in as a `ChaCha8Rng` (MFA itself is
//!   deterministic; Vicsek's heading noise draws from it). Same inputs ⇒ same plan, bit for
//!   bit, whatever the thread count.
//! - [`Controller::plan`] takes every robot's state in robot order and returns one
//!   [`RobotPlan`] per robot in the same order. The plan for one period is the polynomial
//!   **p(t) = p + v·t + ½·a·t², t ∈ [0, T]**, T = [`Controller::planning_period_s`], with `a`
//!   the executed [`RobotPlan::acceleration`] (already scaled, e.g. u/2 in `released`); the
//!   station samples it for setpoints and re-plans every period.
//! - A robot with [`RobotStatus::Obstacle`] (lost tracking, lost link, landing) is never
//!   planned for (zero acceleration, no label, no neighbours) but takes part in other
//!   robots' neighbourhoods as a fixed robot with a single "hold" label: it is predicted to
//!   stay at its current position with zero velocity.
//! - A robot with [`RobotStatus::Neighbour`] (flocking under another station) takes part in
//!   neighbourhoods exactly like an active robot (its full label set) but is not planned
//!   for here: its plan is a hold, its own station plans it.
//! - Label indices are in lattice order: x outer, then y, then z, ascending.

/// Wraps a hot slice loop so that it is compiled for several x86-64 instruction sets
/// (AVX-512, AVX2, SSE4.1, baseline) and picks one at run time (`multiversion`). The
/// loops it wraps never reassociate and fuse a multiply-add only where the source says
/// `mul_add` (fused on every version), so every version gives bit-identical results.
/// Closures inside a wrapped function do not inherit its instruction set: write the loops
/// inline or with `#[inline(always)]` helper functions. The dispatch caches the detected
/// CPU features in a static; that never changes a result, only which version computes it.
macro_rules! multiversioned {
    ($(#[$meta:meta])* $vis:vis fn $($rest:tt)*) => {
        $(#[$meta])*
        #[multiversion::multiversion(targets(
            "x86_64+avx512f+avx512bw+avx512cd+avx512dq+avx512vl",
            "x86_64+avx2+fma",
            "x86_64+sse4.1",
        ))]
        $vis fn $($rest)*
    };
}

pub mod actions;
pub mod baselines;
pub mod config;
pub mod energy;
pub mod fastmath;
pub mod metrics;
pub mod mfa;
pub mod neighborhood;
pub mod pair_tables;
pub mod planner;
pub mod plots;
pub mod pointmass;
pub mod proximity;
pub mod roost_path;
pub mod window_field;

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::model::Vec3;

pub use config::{
    CompatibilityMode, ControllerConfig, ControllerKind, MfaParams, ParamError, ParamOverrides,
    Preset, ScheduleMode, SpeedLimitMode, Warning,
};
pub use planner::{MfaController, PlannerPath};
pub use roost_path::{MissionConfig, RoostPath, RoostState};

/// Whether a robot is planned for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RobotStatus {
    /// Flocking: planned every period.
    #[default]
    Active,
    /// Fixed obstacle: in neighbourhoods with a single hold label, never planned.
    Obstacle,
    /// Flocking, planned elsewhere (a drone of another station of the swarm): in
    /// neighbourhoods with its full label set like an active robot, never planned here
    /// (its plan is a hold).
    Neighbour,
}

impl RobotStatus {
    /// Planned for by this controller (only [`RobotStatus::Active`]).
    pub fn is_planned(self) -> bool {
        self == RobotStatus::Active
    }
}

/// One robot's state as the planner sees it (world frame, m and m/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotInput {
    pub position: Vec3,
    pub velocity: Vec3,
    #[serde(default)]
    pub status: RobotStatus,
}

impl RobotInput {
    pub fn active(position: Vec3, velocity: Vec3) -> Self {
        Self {
            position,
            velocity,
            status: RobotStatus::Active,
        }
    }
}

/// Per-solve diagnostics of one MFA neighbourhood solve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolveDiagnostics {
    /// Sweeps run (sequential: passes over the FIFO queue).
    pub sweeps: usize,
    /// Node marginal recomputations.
    pub node_updates: usize,
    /// max_i KL(Q_i^new ‖ Q_i^old) of each sweep, nats.
    pub kl_per_sweep: Vec<f64>,
    /// The last sweep's KL.
    pub final_kl: f64,
}

/// One robot's plan for the period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotPlan {
    /// Executed acceleration a of p(t) = p + v·t + ½·a·t² (m/s²).
    pub acceleration: Vec3,
    /// Chosen lattice label (MFA only; `None` for baselines and obstacles).
    pub label_index: Option<usize>,
    /// The neighbourhood used, root first (empty for obstacles).
    pub neighbors: Vec<usize>,
    /// MFA solve diagnostics (`None` for baselines and obstacles).
    pub diagnostics: Option<SolveDiagnostics>,
}

impl RobotPlan {
    /// The plan of a robot that is not planned for.
    pub fn hold() -> Self {
        Self {
            acceleration: Vec3::zeros(),
            label_index: None,
            neighbors: Vec::new(),
            diagnostics: None,
        }
    }
}

/// Plans of the whole swarm, in robot order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SwarmPlan {
    pub robots: Vec<RobotPlan>,
}

/// A flocking controller: MFA or a baseline.
pub trait Controller: Send {
    /// Plan one period for every robot (robot order in, robot order out).
    fn plan(&mut self, robots: &[RobotInput], rng: &mut ChaCha8Rng) -> SwarmPlan;
    /// The planning period T = 1/T_H this controller assumes (s).
    fn planning_period_s(&self) -> f64;
    /// Short name for reports and plots (`mfa/flockd`, `vicsek`, …).
    fn name(&self) -> String;
    /// Where the roost is now (and how it moves) for the following plans; until the first
    /// call it is `params.roost_center` at rest (MFA, Olfati-Saber, boids). Vicsek has no
    /// roost term: its plans do not depend on it.
    fn set_roost(&mut self, roost: RoostState);
}

/// Validate `config` for `n_robots` and build its controller.
pub fn build_controller(
    config: &ControllerConfig,
    n_robots: usize,
) -> Result<Box<dyn Controller>, ParamError> {
    config.validate(n_robots)?;
    Ok(match config.controller {
        ControllerKind::Mfa => Box::new(MfaController::new(config, PlannerPath::Optimised)?),
        ControllerKind::Vicsek => Box::new(baselines::Vicsek::new(config)),
        ControllerKind::Boids => Box::new(baselines::Boids::new(config)),
        ControllerKind::OlfatiSaber => Box::new(baselines::OlfatiSaber::new(config)),
    })
}
