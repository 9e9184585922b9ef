//! Planner glue: runs the whole-swarm flocking controller once per planning period on a
//! snapshot of the tracked states.
//!
//! Contract: the controller comes from `flocking::build_controller` (MFA or a baseline); its
//! randomness is a `ChaCha8Rng` seeded from the config's seed, owned here, so a run's plans
//! are a deterministic function of the snapshots. Robots that are not flocking (holding,
//! landing, lost, failed, on the ground) are passed as `RobotStatus::Obstacle` at their last
//! known position with zero velocity: they take part in their neighbours' neighbourhoods and
//! are never planned for. The plan of one period is `p(t) = p + v·t + ½·a·t²`, sampled by the
//! streamer. The solve runs inline (rayon inside the planner); a real-time driver that
//! wants it off its I/O thread runs the whole core on its own thread.

use std::time::Duration;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::flocking::{
    build_controller, Controller, ControllerConfig, ParamError, RobotInput, SwarmPlan,
};

/// The flocking controller and its RNG.
pub struct PlannerGlue {
    controller: Box<dyn Controller>,
    rng: ChaCha8Rng,
    period: Duration,
    periods: u64,
}

impl std::fmt::Debug for PlannerGlue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlannerGlue")
            .field("controller", &self.controller.name())
            .field("period", &self.period)
            .field("periods", &self.periods)
            .finish()
    }
}

impl PlannerGlue {
    /// Build the controller for `n_robots`; `planning_hz` overrides the controller's own
    /// period when positive (the config's `rates.planning_hz`).
    pub fn new(
        config: &ControllerConfig,
        n_robots: usize,
        seed: u64,
        planning_hz: f64,
    ) -> Result<Self, ParamError> {
        let controller = build_controller(config, n_robots)?;
        let secs = if planning_hz.is_finite() && planning_hz > 0.0 {
            1.0 / planning_hz
        } else {
            controller.planning_period_s()
        };
        Ok(Self {
            controller,
            rng: ChaCha8Rng::seed_from_u64(seed),
            period: crate::station::saturating_secs(secs).max(Duration::from_millis(1)),
            periods: 0,
        })
    }

    pub fn period(&self) -> Duration {
        self.period
    }

    pub fn name(&self) -> String {
        self.controller.name()
    }

    /// Periods planned so far.
    pub fn periods(&self) -> u64 {
        self.periods
    }

    /// Plan one period for every robot (robot order in and out).
    pub fn plan(&mut self, robots: &[RobotInput]) -> SwarmPlan {
        self.periods += 1;
        self.controller.plan(robots, &mut self.rng)
    }
}
