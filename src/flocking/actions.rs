//! The control lattice, label prediction over the look-ahead τ and speed-limit masking.
//!
//! Contract:
//! - Label order is x outer, then y, then z, each ascending from −u_max in steps of d_u
//!   (the authors' loop order). A label index is the position in this order, before
//!   masking; in 2D the z control is 0 and there are m² labels (m = 2·u_max/d_u + 1).
//! - Axis values are generated as −u_max + i·d_u (bit-identical to the released code's
//!   `for (dx = -max; dx <= max; dx += 0.5)` for the binary-exact steps it uses).
//! - A label u is predicted and executed as u_e = execution_scale·u (0.5 in `released`):
//!   p′ = p + v·τ + ½·u_e·τ², v′ = v + u_e·τ — the acceleration held over the whole
//!   look-ahead τ (the paper's and the authors' model). With a hold h < τ
//!   (`label_hold_s`, [`Horizon`]) the label is held for h and the robot coasts after it:
//!   p′ = p + v·τ + u_e·h·(τ − h/2), v′ = v + u_e·h (h = the planning period makes v′ the
//!   velocity the robot really has when it next plans).
//! - Masking drops labels whose v′ breaks the speed limit; if every label of a robot is
//!   masked, the single label with the smallest ‖v′‖ is kept (it brakes hardest; first one
//!   wins ties).

use super::config::{MfaParams, SpeedLimitMode};
use crate::model::Vec3;

/// The lattice U with its execution scale.
#[derive(Debug, Clone, PartialEq)]
pub struct Lattice {
    /// 2 or 3.
    pub dims: usize,
    /// Values per axis m.
    pub per_axis: usize,
    /// Per-axis values, ascending.
    pub axis_values: Vec<f64>,
    /// Executed accelerations u_e of every label, in label order.
    pub executed: Vec<Vec3>,
}

impl Lattice {
    pub fn new(dims: usize, u_max: f64, d_u: f64, execution_scale: f64) -> Self {
        let per_axis = ((2.0 * u_max / d_u).round() as usize) + 1;
        let axis_values: Vec<f64> = (0..per_axis).map(|i| -u_max + i as f64 * d_u).collect();
        let mut executed = Vec::with_capacity(per_axis.pow(dims as u32));
        for &x in &axis_values {
            for &y in &axis_values {
                if dims == 3 {
                    for &z in &axis_values {
                        executed.push(Vec3::new(x, y, z) * execution_scale);
                    }
                } else {
                    executed.push(Vec3::new(x * execution_scale, y * execution_scale, 0.0));
                }
            }
        }
        Self {
            dims,
            per_axis,
            axis_values,
            executed,
        }
    }

    pub fn from_params(p: &MfaParams) -> Self {
        Self::new(p.dims, p.u_max, p.d_u, p.execution_scale)
    }

    pub fn len(&self) -> usize {
        self.executed.len()
    }

    pub fn is_empty(&self) -> bool {
        self.executed.is_empty()
    }

    /// Per-axis indices (x, y, z) of a label (z = 0 in 2D).
    pub fn coordinates(&self, label: usize) -> [usize; 3] {
        let m = self.per_axis;
        if self.dims == 3 {
            [label / (m * m), (label / m) % m, label % m]
        } else {
            [label / m, label % m, 0]
        }
    }
}

/// How a label is predicted: p′ = p + v·τ + position_gain·u_e, v′ = v + velocity_gain·u_e.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Horizon {
    /// Look-ahead τ (s).
    pub lookahead_s: f64,
    pub position_gain: f64,
    pub velocity_gain: f64,
}

impl Horizon {
    /// The acceleration held over the whole look-ahead: gains ½·τ² and τ.
    pub fn held(lookahead_s: f64) -> Self {
        Self {
            lookahead_s,
            position_gain: 0.5 * lookahead_s * lookahead_s,
            velocity_gain: lookahead_s,
        }
    }

    /// Held for `hold_s` ≤ τ, then coasting: gains h·(τ − h/2) and h.
    pub fn hold_then_coast(lookahead_s: f64, hold_s: f64) -> Self {
        Self {
            lookahead_s,
            position_gain: hold_s * (lookahead_s - 0.5 * hold_s),
            velocity_gain: hold_s,
        }
    }

    pub fn from_params(p: &MfaParams) -> Self {
        match p.label_hold_s {
            None => Self::held(p.lookahead_s),
            Some(h) => Self::hold_then_coast(p.lookahead_s, h),
        }
    }
}

/// Predicted state of one label.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    pub position: Vec3,
    pub velocity: Vec3,
}

/// p′ = p + v·τ + c_p·u_e, v′ = v + c_v·u_e (the released code's expression order; with
/// [`Horizon::held`], c_p = ½·τ² and c_v = τ exactly as it computes them).
#[inline]
pub fn predict(position: &Vec3, velocity: &Vec3, executed: &Vec3, horizon: &Horizon) -> Prediction {
    Prediction {
        position: executed * horizon.position_gain + velocity * horizon.lookahead_s + position,
        velocity: executed * horizon.velocity_gain + velocity,
    }
}

/// The speed limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedLimit {
    pub mode: SpeedLimitMode,
    pub v_max: f64,
    pub dims: usize,
}

impl SpeedLimit {
    pub fn from_params(p: &MfaParams) -> Self {
        Self {
            mode: p.speed_limit,
            v_max: p.v_max,
            dims: p.dims,
        }
    }

    /// Whether a predicted velocity respects the limit.
    #[inline]
    pub fn allows(&self, v: &Vec3) -> bool {
        match self.mode {
            SpeedLimitMode::Norm => v.norm() <= self.v_max + 1e-12,
            SpeedLimitMode::PerAxis => {
                v.x.abs() < self.v_max
                    && v.y.abs() < self.v_max
                    && (self.dims == 2 || v.z.abs() < self.v_max)
            }
        }
    }
}

/// The unmasked labels of one robot with their predictions, in label order.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelSet {
    /// Lattice indices of the kept labels, ascending.
    pub labels: Vec<usize>,
    /// Predictions of the kept labels (same order).
    pub predictions: Vec<Prediction>,
}

/// Predict every label of a robot and mask by the speed limit (with the all-masked fallback).
pub fn masked_labels(
    lattice: &Lattice,
    position: &Vec3,
    velocity: &Vec3,
    horizon: &Horizon,
    limit: &SpeedLimit,
) -> LabelSet {
    let mut labels = Vec::with_capacity(lattice.len());
    let mut predictions = Vec::with_capacity(lattice.len());
    let mut slowest: Option<(usize, f64, Prediction)> = None;
    for (l, u) in lattice.executed.iter().enumerate() {
        let pr = predict(position, velocity, u, horizon);
        if limit.allows(&pr.velocity) {
            labels.push(l);
            predictions.push(pr);
        }
        let speed = pr.velocity.norm();
        if slowest.as_ref().is_none_or(|(_, s, _)| speed < *s) {
            slowest = Some((l, speed, pr));
        }
    }
    if labels.is_empty() {
        if let Some((l, _, pr)) = slowest {
            labels.push(l);
            predictions.push(pr);
        }
    }
    LabelSet {
        labels,
        predictions,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_order_is_x_outer_then_y_then_z_ascending() {
        let l2 = Lattice::new(2, 1.0, 0.5, 1.0);
        assert_eq!(l2.len(), 25);
        assert_eq!(l2.executed[0], Vec3::new(-1.0, -1.0, 0.0));
        assert_eq!(l2.executed[1], Vec3::new(-1.0, -0.5, 0.0));
        assert_eq!(l2.executed[5], Vec3::new(-0.5, -1.0, 0.0));
        assert_eq!(l2.executed[12], Vec3::zeros());
        assert_eq!(l2.executed[24], Vec3::new(1.0, 1.0, 0.0));
        assert_eq!(l2.coordinates(7), [1, 2, 0]);
        let l3 = Lattice::new(3, 1.0, 0.5, 1.0);
        assert_eq!(l3.len(), 125);
        assert_eq!(l3.executed[1], Vec3::new(-1.0, -1.0, -0.5));
        assert_eq!(l3.executed[5], Vec3::new(-1.0, -0.5, -1.0));
        assert_eq!(l3.executed[25], Vec3::new(-0.5, -1.0, -1.0));
        assert_eq!(l3.executed[62], Vec3::zeros());
        assert_eq!(l3.coordinates(62), [2, 2, 2]);
        let l9 = Lattice::new(2, 1.0, 1.0, 1.0);
        assert_eq!(l9.len(), 9);
        let released = Lattice::new(2, 1.0, 0.5, 0.5);
        assert_eq!(released.executed[0], Vec3::new(-0.5, -0.5, 0.0));
        assert_eq!(released.executed[24], Vec3::new(0.5, 0.5, 0.0));
    }

    #[test]
    fn prediction_is_constant_acceleration() {
        let pr = predict(
            &Vec3::new(1.0, 2.0, 0.0),
            &Vec3::new(0.5, 0.0, 0.0),
            &Vec3::new(1.0, -1.0, 0.0),
            &Horizon::held(2.0),
        );
        assert_eq!(pr.position, Vec3::new(1.0 + 1.0 + 2.0, 2.0 - 2.0, 0.0));
        assert_eq!(pr.velocity, Vec3::new(2.5, -2.0, 0.0));
        // Held for 0.5 s of the 2 s, then coasting: Δp = u·0.5·1.75, Δv = u·0.5.
        let coast = predict(
            &Vec3::new(1.0, 2.0, 0.0),
            &Vec3::new(0.5, 0.0, 0.0),
            &Vec3::new(1.0, -1.0, 0.0),
            &Horizon::hold_then_coast(2.0, 0.5),
        );
        assert_eq!(
            coast.position,
            Vec3::new(1.0 + 1.0 + 0.875, 2.0 - 0.875, 0.0)
        );
        assert_eq!(coast.velocity, Vec3::new(1.0, -0.5, 0.0));
        assert_eq!(Horizon::hold_then_coast(2.0, 2.0), Horizon::held(2.0));
    }

    #[test]
    fn norm_masking_keeps_the_disc() {
        let lat = Lattice::new(2, 1.0, 0.5, 1.0);
        let lim = SpeedLimit {
            mode: SpeedLimitMode::Norm,
            v_max: 1.0,
            dims: 2,
        };
        let set = masked_labels(
            &lat,
            &Vec3::zeros(),
            &Vec3::zeros(),
            &Horizon::held(1.0),
            &lim,
        );
        // Labels with ‖u‖ ≤ 1: the 9 inner ones plus the 4 axis tips.
        assert_eq!(set.labels.len(), 13);
        assert!(set.labels.contains(&2) && !set.labels.contains(&0));
    }

    #[test]
    fn per_axis_masking_is_strict_and_ignores_z_in_2d() {
        let lat = Lattice::new(2, 1.0, 0.5, 0.5);
        let lim = SpeedLimit {
            mode: SpeedLimitMode::PerAxis,
            v_max: 1.0,
            dims: 2,
        };
        // v = (0.5, 0, 5): labels with u_x/2 = +0.5 give |v′_x| = 1, not < 1 → masked.
        let set = masked_labels(
            &lat,
            &Vec3::zeros(),
            &Vec3::new(0.5, 0.0, 5.0),
            &Horizon::held(1.0),
            &lim,
        );
        assert_eq!(set.labels.len(), 20);
        assert!(set.labels.iter().all(|&l| l < 20));
    }

    #[test]
    fn all_masked_falls_back_to_the_hardest_brake() {
        let lat = Lattice::new(2, 1.0, 0.5, 1.0);
        let lim = SpeedLimit {
            mode: SpeedLimitMode::Norm,
            v_max: 1.0,
            dims: 2,
        };
        let set = masked_labels(
            &lat,
            &Vec3::zeros(),
            &Vec3::new(3.0, 0.0, 0.0),
            &Horizon::held(1.0),
            &lim,
        );
        assert_eq!(set.labels, vec![2]); // u = (−1, 0): v′ = (2, 0)
        assert_eq!(set.predictions[0].velocity, Vec3::new(2.0, 0.0, 0.0));
    }
}
