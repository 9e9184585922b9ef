//! Planner glue: runs the whole-swarm flocking controller once per planning period on a
//! snapshot of the tracked states.
//!
//! Contract: the controller comes from `flocking::build_controller` (MFA or a baseline); its
//! randomness is a `ChaCha8Rng` seeded from the config's seed, owned here, so a run's plans
//! are a deterministic function of the snapshots. Robots that are not flocking (holding,
//! landing, lost, failed, on the ground) are passed as `RobotStatus::Obstacle` at their last
//! known position with zero velocity: they take part in their neighbours' neighbourhoods and
//! are never planned for. The plan of one period is `p(t) = p + v·t + ½·a·t²`, sampled by the
//! streamer. The roost follows `[flocking.mission]` (`flocking::RoostPath`): before period n
//! (n = 0, 1, …) the controller is given the roost at mission time n·T, T the planning period,
//! so the mission clock starts with the first flocking plan and advances in virtual time with
//! the plans (a pause in flocking pauses the roost).
//!
//! The core does not own the planner: it asks for a plan ([`PlanRequest`] in its outputs)
//! and receives the answer as an input ([`PlanAnswer`]). Drivers hold a `PlannerGlue`
//! (built by `Station::planner`) and answer every request in order with
//! [`PlannerGlue::answer`] — inline in virtual time, on a planner thread in real time
//! (`drive::plan_worker`) — so the flight loop keeps streaming while the swarm is solved
//! (rayon inside the controller), and replay computes the same answers again.

use std::time::Duration;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::flocking::{
    build_controller, Controller, ControllerConfig, ParamError, RobotInput, RoostPath, RoostState,
    SwarmPlan,
};
use crate::station::io::{PlanAnswer, PlanRequest};

/// The flocking controller and its RNG.
pub struct PlannerGlue {
    controller: Box<dyn Controller>,
    rng: ChaCha8Rng,
    seed: u64,
    period: Duration,
    periods: u64,
    roost: RoostPath,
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
        let roost = config.roost_path()?;
        let secs = if planning_hz.is_finite() && planning_hz > 0.0 {
            1.0 / planning_hz
        } else {
            controller.planning_period_s()
        };
        Ok(Self {
            controller,
            rng: ChaCha8Rng::seed_from_u64(seed),
            seed,
            period: crate::station::saturating_secs(secs).max(Duration::from_millis(1)),
            periods: 0,
            roost,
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

    /// The roost the next plan is given (mission time = periods planned · period).
    pub fn roost(&self) -> RoostState {
        self.roost
            .at(self.periods as f64 * self.period.as_secs_f64())
    }

    /// Plan one period for every robot (robot order in and out).
    pub fn plan(&mut self, robots: &[RobotInput]) -> SwarmPlan {
        let roost = self.roost();
        self.controller.set_roost(roost);
        self.periods += 1;
        self.controller.plan(robots, &mut self.rng)
    }

    /// Answer one request of the core. The answer is a function of the request alone, so
    /// a driver may skip requests and replay computes the same answers: request `n` is
    /// planning period `n` (its roost at mission time n·T) and draws its random choices
    /// from stream `n` of the seeded generator.
    pub fn answer(&mut self, request: &PlanRequest) -> PlanAnswer {
        self.periods = request.id;
        self.rng = ChaCha8Rng::seed_from_u64(self.seed);
        self.rng.set_stream(request.id);
        self.answer_in_order(request)
    }

    /// Answer `request` as the next period of one running sequence: one generator and
    /// mission clock across all requests (how the core planned inside its step, kept so
    /// its recordings replay; `StationOptions::plan_in_step`).
    pub fn answer_in_order(&mut self, request: &PlanRequest) -> PlanAnswer {
        let plan = self.plan(&request.robots);
        PlanAnswer {
            request: request.id,
            period: self.periods,
            controller: self.name(),
            robots: plan.robots,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flocking::MissionConfig;
    use crate::model::Vec3;

    fn swarm() -> Vec<RobotInput> {
        (0..4)
            .map(|i| RobotInput::active(Vec3::new(i as f64 * 1.6, 0.0, 1.0), Vec3::zeros()))
            .collect()
    }

    #[test]
    fn the_roost_follows_the_mission_clock_of_the_plans() {
        let config = ControllerConfig {
            mission: MissionConfig {
                waypoints: vec![[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]],
                speed_m_s: Some(0.5),
                ..MissionConfig::default()
            },
            ..ControllerConfig::default()
        };
        let mut glue = PlannerGlue::new(&config, 4, 1, 5.0).unwrap();
        assert_eq!(glue.roost().position, Vec3::new(0.0, 0.0, 1.0));
        for _ in 0..5 {
            glue.plan(&swarm());
        }
        // 5 periods of 0.2 s at 0.5 m/s: 0.5 m along the first leg.
        let r = glue.roost();
        assert!((r.position - Vec3::new(0.5, 0.0, 1.0)).norm() < 1e-12);
        assert!((r.velocity - Vec3::new(0.5, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn a_fixed_roost_plans_exactly_as_without_a_mission() {
        let mut with = PlannerGlue::new(&ControllerConfig::default(), 4, 1, 5.0).unwrap();
        let mut controller = build_controller(&ControllerConfig::default(), 4).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..3 {
            assert_eq!(with.plan(&swarm()), controller.plan(&swarm(), &mut rng));
        }
    }

    #[test]
    fn a_bad_mission_is_refused_by_key() {
        let config = ControllerConfig {
            mission: MissionConfig {
                waypoints: vec![[0.0, 0.0, 1.0]],
                ..MissionConfig::default()
            },
            ..ControllerConfig::default()
        };
        let err = PlannerGlue::new(&config, 4, 1, 5.0).unwrap_err();
        assert!(
            err.to_string().contains("flocking.mission.speed_m_s"),
            "{err}"
        );
    }
}
