//! Reynolds boids on k-nearest neighbourhoods: separation, alignment and cohesion, plus a
//! weak pull toward the roost (p_r, v_r) so the flock stays in the arena like MFA's
//! ([`Controller::set_roost`]; `params.roost_center` at rest until set).
//!
//! a = 1.5·Σ_{d<s} (p_i − p_j)/d² + 1.0·(v̄_nb − v_i) + 0.3·(p̄_nb − p_i) − 0.02·(p_i − p_r),
//! plus 0.2·(v_r − v_i) while the roost moves (v_r ≠ 0), limited
//! to `baseline_max_accel` (1 m/s²) and so that the speed after one period stays ≤
//! `baseline_speed` (1 m/s). s = `baseline_spacing` (1.6 m, near MFA's Morse minimum).

use rand_chacha::ChaCha8Rng;

use super::super::config::ControllerConfig;
use super::super::neighborhood::all_neighbourhoods;
use super::super::{Controller, RobotInput, RobotPlan, RoostState, SwarmPlan};
use super::{clamp_norm, planar, seen_velocity};
use crate::model::Vec3;

#[derive(Debug, Clone)]
pub struct Boids {
    pub k: usize,
    pub dims: usize,
    pub max_speed: f64,
    pub max_accel: f64,
    pub spacing: f64,
    pub period_s: f64,
    pub roost: RoostState,
}

impl Boids {
    pub fn new(config: &ControllerConfig) -> Self {
        let p = &config.params;
        Self {
            k: config.k,
            dims: config.dims,
            max_speed: p.baseline_speed.unwrap_or(1.0),
            max_accel: p.baseline_max_accel.unwrap_or(1.0),
            spacing: p.baseline_spacing.unwrap_or(1.6),
            period_s: 1.0 / p.planning_rate_hz.unwrap_or(5.0),
            roost: RoostState::fixed(config.resolve().roost_center()),
        }
    }
}

/// Limit `a` so that ‖v + a·T‖ ≤ v_max (by scaling the velocity change).
pub(crate) fn respect_speed(v: Vec3, a: Vec3, period: f64, v_max: f64) -> Vec3 {
    let next = v + a * period;
    let n = next.norm();
    if n > v_max && n > 0.0 {
        (next * (v_max / n) - v) / period
    } else {
        a
    }
}

impl Controller for Boids {
    fn plan(&mut self, robots: &[RobotInput], _rng: &mut ChaCha8Rng) -> SwarmPlan {
        let positions: Vec<Vec3> = robots.iter().map(|r| r.position).collect();
        let hoods = all_neighbourhoods(&positions, self.k);
        let plans = robots
            .iter()
            .zip(hoods)
            .map(|(r, members)| {
                if !r.status.is_planned() {
                    return RobotPlan::hold();
                }
                let others = &members[1..];
                let mut separation = Vec3::zeros();
                let mut mean_v = Vec3::zeros();
                let mut mean_p = Vec3::zeros();
                for &j in others {
                    let d = r.position - robots[j].position;
                    let dist = d.norm();
                    if dist < self.spacing && dist > 1e-9 {
                        separation += d / (dist * dist);
                    }
                    mean_v += seen_velocity(&robots[j]);
                    mean_p += robots[j].position;
                }
                let n = others.len().max(1) as f64;
                let a = 1.5 * separation
                    + 1.0 * (mean_v / n - r.velocity)
                    + 0.3 * (mean_p / n - r.position)
                    - 0.02 * (r.position - self.roost.position);
                let a = if self.roost.velocity == Vec3::zeros() {
                    a
                } else {
                    a + 0.2 * (self.roost.velocity - r.velocity)
                };
                let a = clamp_norm(planar(a, self.dims), self.max_accel);
                let a = respect_speed(
                    planar(r.velocity, self.dims),
                    a,
                    self.period_s,
                    self.max_speed,
                );
                RobotPlan {
                    acceleration: a,
                    label_index: None,
                    neighbors: members,
                    diagnostics: None,
                }
            })
            .collect();
        SwarmPlan { robots: plans }
    }

    fn planning_period_s(&self) -> f64 {
        self.period_s
    }

    fn name(&self) -> String {
        "boids".into()
    }

    fn set_roost(&mut self, roost: RoostState) {
        self.roost = roost;
    }
}
