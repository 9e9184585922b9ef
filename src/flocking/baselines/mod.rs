//! Classic flocking models on the MFA controller's interface, for comparison on the same
//! seeds and scenarios (the paper compares against Vicsek): topological Vicsek, Reynolds
//! boids, Olfati-Saber 2006 Algorithm 2.
//!
//! Contract: each baseline turns its model's desired behaviour into one constant
//! acceleration per planning period (the same polynomial plan as MFA:
//! p(t) = p + v·t + ½·a·t²). Obstacles are never planned for and are seen by others as
//! robots at rest. Parameters come from `[flocking.params]` (`baseline_speed`,
//! `vicsek_noise`, `baseline_max_accel`, `baseline_spacing`) with the defaults documented on
//! each model.

mod boids;
mod olfati_saber;
mod vicsek;

pub use boids::Boids;
pub use olfati_saber::OlfatiSaber;
pub use vicsek::Vicsek;

use crate::model::Vec3;

use super::{RobotInput, RobotStatus};

/// Velocity a robot is seen with by its neighbours (obstacles: at rest).
pub(crate) fn seen_velocity(r: &RobotInput) -> Vec3 {
    match r.status {
        RobotStatus::Active | RobotStatus::Neighbour => r.velocity,
        RobotStatus::Obstacle => Vec3::zeros(),
    }
}

/// Scale `a` down to at most `max` in norm.
pub(crate) fn clamp_norm(a: Vec3, max: f64) -> Vec3 {
    let n = a.norm();
    if n > max && n > 0.0 {
        a * (max / n)
    } else {
        a
    }
}

/// Zero the z component in 2D.
pub(crate) fn planar(v: Vec3, dims: usize) -> Vec3 {
    if dims == 2 {
        Vec3::new(v.x, v.y, 0.0)
    } else {
        v
    }
}
