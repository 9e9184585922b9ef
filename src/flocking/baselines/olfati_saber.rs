//! Olfati-Saber 2006, Algorithm 2: α-lattice flocking with a γ (navigational feedback)
//! term toward the roost.
//!
//! u_i = Σ_{j∈N_i} φ_α(‖p_j − p_i‖_σ)·n_ij + Σ_{j∈N_i} a_ij(p)·(v_j − v_i)
//!       − c₁·(p_i − p_r) − c₂·(v_i − v_r),
//! with the σ-norm ‖z‖_σ = (√(1 + ε‖z‖²) − 1)/ε, n_ij = (p_j − p_i)/√(1 + ε‖p_j − p_i‖²),
//! the bump ρ_h (1 below h, a cosine ramp to 0 at 1), φ_α(z) = ρ_h(z/r_α)·φ(z − d_α),
//! φ(z) = ½[(a + b)·σ₁(z + c) + (a − b)], σ₁(z) = z/√(1 + z²), c = |a − b|/√(4ab),
//! a_ij = ρ_h(‖p_j − p_i‖_σ / r_α). N_i: robots within r = 1.2·d (metric, as in the paper).
//! Constants: d = `baseline_spacing` (1.6 m), ε = 0.1, a = b = 5, h = 0.2 for both bumps,
//! c₁ = 0.05, c₂ = 2√c₁,
//! (p_r, v_r) = the roost ([`Controller::set_roost`]; `params.roost_center` at rest until
//! set). The result is limited to `baseline_max_accel` (1 m/s²) and the
//! speed after one period to `baseline_speed` (1 m/s).

use rand_chacha::ChaCha8Rng;

use super::super::config::ControllerConfig;
use super::super::{Controller, RobotInput, RobotPlan, RoostState, SwarmPlan};
use super::boids::respect_speed;
use super::{clamp_norm, planar, seen_velocity};
use crate::model::Vec3;

const EPS: f64 = 0.1;
const A: f64 = 5.0;
const B: f64 = 5.0;
const H: f64 = 0.2;
const C1: f64 = 0.05;

#[derive(Debug, Clone)]
pub struct OlfatiSaber {
    pub dims: usize,
    pub spacing: f64,
    pub max_speed: f64,
    pub max_accel: f64,
    pub period_s: f64,
    pub roost: RoostState,
}

fn sigma_norm(z: f64) -> f64 {
    ((1.0 + EPS * z * z).sqrt() - 1.0) / EPS
}

fn bump(z: f64) -> f64 {
    if z < H {
        1.0
    } else if z <= 1.0 {
        0.5 * (1.0 + (std::f64::consts::PI * (z - H) / (1.0 - H)).cos())
    } else {
        0.0
    }
}

fn sigma1(z: f64) -> f64 {
    z / (1.0 + z * z).sqrt()
}

fn phi(z: f64) -> f64 {
    let c = (A - B).abs() / (4.0 * A * B).sqrt();
    0.5 * ((A + B) * sigma1(z + c) + (A - B))
}

impl OlfatiSaber {
    pub fn new(config: &ControllerConfig) -> Self {
        let p = &config.params;
        Self {
            dims: config.dims,
            spacing: p.baseline_spacing.unwrap_or(1.6),
            max_speed: p.baseline_speed.unwrap_or(1.0),
            max_accel: p.baseline_max_accel.unwrap_or(1.0),
            period_s: 1.0 / p.planning_rate_hz.unwrap_or(5.0),
            roost: RoostState::fixed(config.resolve().roost_center()),
        }
    }

    /// φ_α at σ-distance z.
    fn phi_alpha(&self, z: f64) -> f64 {
        let r_alpha = sigma_norm(1.2 * self.spacing);
        let d_alpha = sigma_norm(self.spacing);
        bump(z / r_alpha) * phi(z - d_alpha)
    }
}

impl Controller for OlfatiSaber {
    fn plan(&mut self, robots: &[RobotInput], _rng: &mut ChaCha8Rng) -> SwarmPlan {
        let range = 1.2 * self.spacing;
        let r_alpha = sigma_norm(range);
        let c2 = 2.0 * C1.sqrt();
        let plans = robots
            .iter()
            .enumerate()
            .map(|(i, r)| {
                if !r.status.is_planned() {
                    return RobotPlan::hold();
                }
                let mut neighbors = vec![i];
                let mut u = Vec3::zeros();
                for (j, other) in robots.iter().enumerate() {
                    if j == i {
                        continue;
                    }
                    let d = other.position - r.position;
                    let dist = d.norm();
                    if dist.is_nan() || dist >= range {
                        continue;
                    }
                    neighbors.push(j);
                    let z = sigma_norm(dist);
                    let n_ij = d / (1.0 + EPS * dist * dist).sqrt();
                    u += self.phi_alpha(z) * n_ij;
                    u += bump(z / r_alpha) * (seen_velocity(other) - r.velocity);
                }
                u += -C1 * (r.position - self.roost.position)
                    - c2 * (r.velocity - self.roost.velocity);
                let a = clamp_norm(planar(u, self.dims), self.max_accel);
                let a = respect_speed(
                    planar(r.velocity, self.dims),
                    a,
                    self.period_s,
                    self.max_speed,
                );
                RobotPlan {
                    acceleration: a,
                    label_index: None,
                    neighbors,
                    diagnostics: None,
                }
            })
            .collect();
        SwarmPlan { robots: plans }
    }

    fn planning_period_s(&self) -> f64 {
        self.period_s
    }

    fn set_roost(&mut self, roost: RoostState) {
        self.roost = roost;
    }

    fn name(&self) -> String {
        "olfati_saber".into()
    }
}
