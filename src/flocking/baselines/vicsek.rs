//! Topological Vicsek model (Vicsek et al. 1995 with k-nearest neighbours, the paper's
//! comparison): every period each robot takes the mean heading of itself and its k nearest
//! neighbours, perturbed by noise, at a constant speed v₀.
//!
//! Defaults: v₀ = `baseline_speed` = 0.5 m/s, η = `vicsek_noise` = 0.3 rad (2D: the heading
//! angle gets a uniform offset in [−η/2, η/2]; 3D: the unit heading gets a uniform random
//! vector of norm ≤ η/2 added, then is renormalised). A robot at rest has a random heading
//! (drawn from the RNG, in robot order). The desired velocity is reached at the end of the
//! period: a = (v₀·ĥ − v)/T (no acceleration limit unless `baseline_max_accel` is set).

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::super::config::ControllerConfig;
use super::super::neighborhood::all_neighbourhoods;
use super::super::{Controller, RobotInput, RobotPlan, RoostState, SwarmPlan};
use super::{clamp_norm, planar, seen_velocity};
use crate::model::Vec3;

#[derive(Debug, Clone)]
pub struct Vicsek {
    pub k: usize,
    pub dims: usize,
    pub speed: f64,
    pub noise: f64,
    pub max_accel: Option<f64>,
    pub period_s: f64,
}

impl Vicsek {
    pub fn new(config: &ControllerConfig) -> Self {
        let p = &config.params;
        Self {
            k: config.k,
            dims: config.dims,
            speed: p.baseline_speed.unwrap_or(0.5),
            noise: p.vicsek_noise.unwrap_or(0.3),
            max_accel: p.baseline_max_accel,
            period_s: 1.0 / p.planning_rate_hz.unwrap_or(5.0),
        }
    }

    fn random_unit(&self, rng: &mut ChaCha8Rng) -> Vec3 {
        if self.dims == 2 {
            let a: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
            Vec3::new(a.cos(), a.sin(), 0.0)
        } else {
            loop {
                let v = Vec3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                );
                let n = v.norm();
                if n > 1e-3 && n <= 1.0 {
                    return v / n;
                }
            }
        }
    }
}

impl Controller for Vicsek {
    fn plan(&mut self, robots: &[RobotInput], rng: &mut ChaCha8Rng) -> SwarmPlan {
        let positions: Vec<Vec3> = robots.iter().map(|r| r.position).collect();
        let hoods = all_neighbourhoods(&positions, self.k);
        let headings: Vec<Vec3> = robots
            .iter()
            .map(|r| {
                let v = planar(seen_velocity(r), self.dims);
                if v.norm() > 1e-9 {
                    v.normalize()
                } else {
                    self.random_unit(rng)
                }
            })
            .collect();
        let plans = robots
            .iter()
            .zip(hoods)
            .map(|(r, members)| {
                if !r.status.is_planned() {
                    return RobotPlan::hold();
                }
                let mean: Vec3 = members.iter().map(|&j| headings[j]).sum();
                let mut heading = if mean.norm() > 1e-9 {
                    mean.normalize()
                } else {
                    headings[members[0]]
                };
                if self.dims == 2 {
                    let angle = heading.y.atan2(heading.x) + rng.gen_range(-0.5..=0.5) * self.noise;
                    heading = Vec3::new(angle.cos(), angle.sin(), 0.0);
                } else {
                    let jitter = self.random_unit(rng) * (rng.gen_range(0.0..=0.5) * self.noise);
                    let h = heading + jitter;
                    if h.norm() > 1e-9 {
                        heading = h.normalize();
                    }
                }
                let mut a = (heading * self.speed - planar(r.velocity, self.dims)) / self.period_s;
                if let Some(max) = self.max_accel {
                    a = clamp_norm(a, max);
                }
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
        "vicsek".into()
    }

    /// The Vicsek model has no roost term (it aligns headings only).
    fn set_roost(&mut self, _roost: RoostState) {}
}
