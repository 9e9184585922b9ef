//! Energies on predicted states: the Morse pairwise potential ψ_p(d), the roost unary
//! potential ψ_u(p′) = w_R·exp(‖p′ − C_R‖/k_R) (the growing form of the authors' code; the
//! paper prints exp(−‖·‖/k_R), which would push robots away from the roost) and the pair
//! factor φ_ij(l, l′) under the velocity-compatibility modes of [`CompatibilityMode`].
//!
//! Contract: all functions are pure and take predicted states (p′, v′). The `constant` mode
//! reproduces the released code's bool cast exactly: the factor is 0 when the two predicted
//! velocities are bit-identical (`v′_i == v′_j` component-wise) and c·ψ_p otherwise.

use super::actions::Prediction;
use super::config::{CompatibilityMode, MfaParams};
use super::fastmath;
use crate::model::Vec3;

/// ψ_p(d) = scale·(−a·e^(−d/k_a) + b·e^(−d/k_r)) + offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Morse {
    pub a: f64,
    pub b: f64,
    pub ka: f64,
    pub kr: f64,
    pub scale: f64,
    pub offset: f64,
}

impl Morse {
    pub fn from_params(p: &MfaParams) -> Self {
        Self {
            a: p.morse_a,
            b: p.morse_b,
            ka: p.morse_ka,
            kr: p.morse_kr,
            scale: p.pair_scale,
            offset: p.pair_offset,
        }
    }

    /// The paper's numbers: a = 5, b = 15, k_a = 1.5, k_r = 0.5.
    pub fn paper() -> Self {
        Self {
            a: 5.0,
            b: 15.0,
            ka: 1.5,
            kr: 0.5,
            scale: 1.0,
            offset: 0.0,
        }
    }

    #[inline]
    pub fn energy(&self, d: f64) -> f64 {
        self.scale * (-self.a * (-d / self.ka).exp() + self.b * (-d / self.kr).exp()) + self.offset
    }

    /// When k_a/k_r is a small integer n (3 in every preset), e^(−d/k_r) = (e^(−d/k_a))^n:
    /// [`Morse::energy_one_exp`] then needs one exp instead of two.
    pub fn repulsion_power(&self) -> Option<i32> {
        let r = self.ka / self.kr;
        let n = r.round();
        ((r - n).abs() < 1e-12 && (2.0..=8.0).contains(&n)).then_some(n as i32)
    }

    /// ψ_p(d) with one exp when `power` = [`Morse::repulsion_power`] (equal to
    /// [`Morse::energy`] up to rounding), else the two-exp form.
    #[inline]
    pub fn energy_one_exp(&self, d: f64, power: Option<i32>) -> f64 {
        match power {
            Some(n) => {
                let ea = (-d / self.ka).exp();
                self.scale * (-self.a * ea + self.b * ea.powi(n)) + self.offset
            }
            None => self.energy(d),
        }
    }

    /// Distance of the minimum: d* = ln(b·k_a/(a·k_r)) / (1/k_r − 1/k_a), when it exists.
    pub fn minimum_distance(&self) -> Option<f64> {
        let ratio = self.b * self.ka / (self.a * self.kr);
        if ratio <= 1.0 || self.ka <= self.kr || self.a <= 0.0 {
            return None;
        }
        Some(ratio.ln() / (1.0 / self.kr - 1.0 / self.ka))
    }
}

/// ψ_u(p′, v′) = weight·exp(‖p′ − C_R‖ / length) + velocity_weight·‖v′ − V_R‖ (the code's
/// growing, attracting form, plus flockd's optional damping toward the roost's velocity;
/// `velocity_weight` = 0 leaves the position term alone, bit for bit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Roost {
    pub weight: f64,
    pub length: f64,
    pub center: Vec3,
    pub velocity_weight: f64,
    pub velocity: Vec3,
}

impl Roost {
    pub fn from_params(p: &MfaParams) -> Self {
        Self {
            weight: p.roost_weight,
            length: p.roost_length,
            center: p.roost_center(),
            velocity_weight: p.roost_velocity_weight,
            velocity: Vec3::zeros(),
        }
    }

    /// The position term of ψ_u.
    #[inline]
    pub fn energy(&self, predicted_position: &Vec3) -> f64 {
        self.weight * ((predicted_position - self.center).norm() / self.length).exp()
    }

    /// ψ_u of one prediction (position and velocity terms).
    #[inline]
    pub fn energy_of(&self, prediction: &Prediction) -> f64 {
        let e = self.energy(&prediction.position);
        if self.velocity_weight == 0.0 {
            e
        } else {
            e + self.velocity_weight * (prediction.velocity - self.velocity).norm()
        }
    }
}

impl Roost {
    /// ψ_u of every predicted position, into `out` (same length): [`Roost::energy`] with
    /// the vectorised exp of [`super::fastmath`] (equal to ~1e-15 relative).
    pub fn energies(&self, predictions: &[Prediction], out: &mut [f64]) {
        roost_energies(self, predictions, out);
        if self.velocity_weight != 0.0 {
            for (o, pr) in out.iter_mut().zip(predictions) {
                *o += self.velocity_weight * (pr.velocity - self.velocity).norm();
            }
        }
    }
}

multiversioned! {
    fn roost_energies(roost: &Roost, predictions: &[Prediction], out: &mut [f64]) {
        let inv = 1.0 / roost.length;
        for (o, pr) in out.iter_mut().zip(predictions) {
            let d = pr.position - roost.center;
            let r = (d.x * d.x + d.y * d.y + d.z * d.z).sqrt();
            *o = roost.weight * fastmath::exp(r * inv);
        }
    }
}

/// The pair factor φ_ij(l, l′): the Morse potential of the predicted distance combined with
/// the predicted velocity difference as the [`CompatibilityMode`] says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairFactor {
    pub morse: Morse,
    pub mode: CompatibilityMode,
    pub weight: f64,
}

impl PairFactor {
    pub fn from_params(p: &MfaParams) -> Self {
        Self {
            morse: Morse::from_params(p),
            mode: p.compatibility,
            weight: p.compatibility_weight,
        }
    }

    /// φ from the predicted position and velocity differences. `velocities_identical`
    /// is the released code's bool (only read in `constant` mode).
    #[inline]
    pub fn from_differences(
        &self,
        position_difference: f64,
        velocity_difference: f64,
        velocities_identical: bool,
    ) -> f64 {
        let psi = self.morse.energy(position_difference);
        match self.mode {
            CompatibilityMode::Constant => {
                if velocities_identical {
                    0.0
                } else {
                    self.weight * psi
                }
            }
            CompatibilityMode::Multiplicative => velocity_difference * psi,
            CompatibilityMode::Additive => psi + self.weight * velocity_difference,
            CompatibilityMode::AdditiveLocal => {
                psi + self.weight
                    * (-position_difference / self.morse.ka).exp()
                    * velocity_difference
            }
        }
    }

    /// [`PairFactor::from_differences`] with ψ_p from [`Morse::energy_one_exp`] (tables).
    #[inline]
    pub fn from_differences_one_exp(
        &self,
        position_difference: f64,
        velocity_difference: f64,
        power: Option<i32>,
    ) -> f64 {
        let psi = self.morse.energy_one_exp(position_difference, power);
        match self.mode {
            CompatibilityMode::Constant => self.weight * psi,
            CompatibilityMode::Multiplicative => velocity_difference * psi,
            CompatibilityMode::Additive => psi + self.weight * velocity_difference,
            CompatibilityMode::AdditiveLocal => {
                psi + self.weight
                    * (-position_difference / self.morse.ka).exp()
                    * velocity_difference
            }
        }
    }

    /// φ_ij(l, l′) from two predicted states, computed the straightforward way.
    #[inline]
    pub fn evaluate(&self, pi: &Vec3, vi: &Vec3, pj: &Vec3, vj: &Vec3) -> f64 {
        let dv = vi - vj;
        self.from_differences((pi - pj).norm(), dv.norm(), vi == vj)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morse_landmarks_of_the_paper() {
        let m = Morse::paper();
        let d_star = m.minimum_distance().unwrap();
        assert!((d_star - 9f64.ln() / (4.0 / 3.0)).abs() < 1e-12);
        assert!((d_star - 1.648).abs() < 1e-3, "d* = {d_star}");
        assert!((m.energy(d_star) - (-1.111)).abs() < 1e-3);
        // It is the minimum: neighbours on both sides are higher.
        assert!(m.energy(d_star - 0.01) > m.energy(d_star));
        assert!(m.energy(d_star + 0.01) > m.energy(d_star));
        // Repulsive at contact, vanishing far away.
        assert!((m.energy(0.0) - 10.0).abs() < 1e-12);
        assert!(m.energy(20.0).abs() < 1e-4);
    }

    #[test]
    fn one_exp_form_matches_the_two_exp_form() {
        let m = Morse::paper();
        assert_eq!(m.repulsion_power(), Some(3));
        for i in 0..200 {
            let d = i as f64 * 0.05;
            let (one, two) = (m.energy_one_exp(d, Some(3)), m.energy(d));
            assert!(
                (one - two).abs() <= 1e-13 * two.abs().max(1.0),
                "{d}: {one} vs {two}"
            );
        }
        let odd = Morse { kr: 0.7, ..m };
        assert_eq!(odd.repulsion_power(), None);
        assert_eq!(odd.energy_one_exp(1.0, None), odd.energy(1.0));
    }

    #[test]
    fn released_morse_is_the_paper_plus_a_constant() {
        let p = MfaParams::preset(super::super::config::Preset::Released);
        let r = Morse::from_params(&p);
        let paper = Morse::paper();
        for d in [0.1, 0.7, 1.648, 3.0, 8.0] {
            assert!((r.energy(d) - (paper.energy(d) + 1.0)).abs() < 1e-12);
        }
    }

    #[test]
    fn roost_grows_away_from_the_centre() {
        let r = Roost {
            weight: 3.0,
            length: 30.0,
            center: Vec3::zeros(),
            velocity_weight: 0.0,
            velocity: Vec3::zeros(),
        };
        assert!((r.energy(&Vec3::zeros()) - 3.0).abs() < 1e-12);
        assert!(r.energy(&Vec3::new(3.0, 4.0, 0.0)) > r.energy(&Vec3::new(1.0, 0.0, 0.0)));
        assert!((r.energy(&Vec3::new(3.0, 4.0, 0.0)) - 3.0 * (5.0f64 / 30.0).exp()).abs() < 1e-12);
    }

    #[test]
    fn vectorised_roost_energies_match_the_scalar_form() {
        let r = Roost {
            weight: 3.0,
            length: 30.0,
            center: Vec3::new(1.0, -2.0, 0.5),
            velocity_weight: 0.0,
            velocity: Vec3::zeros(),
        };
        let preds: Vec<Prediction> = (0..37)
            .map(|i| Prediction {
                position: Vec3::new(i as f64 * 1.7 - 20.0, (i as f64).sin() * 9.0, 0.3),
                velocity: Vec3::zeros(),
            })
            .collect();
        let mut out = vec![0.0; preds.len()];
        r.energies(&preds, &mut out);
        for (o, p) in out.iter().zip(&preds) {
            let want = r.energy(&p.position);
            assert!((o - want).abs() <= 1e-14 * want, "{o} vs {want}");
        }
        let damped = Roost {
            velocity_weight: 0.5,
            velocity: Vec3::new(0.2, 0.0, 0.0),
            ..r
        };
        let moving = Prediction {
            position: Vec3::new(1.0, -2.0, 0.5),
            velocity: Vec3::new(0.2, 0.3, 0.0),
        };
        assert!((damped.energy_of(&moving) - (3.0 + 0.5 * 0.3)).abs() < 1e-12);
        damped.energies(&preds, &mut out);
        for (o, p) in out.iter().zip(&preds) {
            let want = damped.energy_of(p);
            assert!((o - want).abs() <= 1e-14 * want, "{o} vs {want}");
        }
    }

    #[test]
    fn constant_mode_has_the_bool_quirk() {
        let f = PairFactor {
            morse: Morse::paper(),
            mode: CompatibilityMode::Constant,
            weight: 1.5,
        };
        let p0 = Vec3::zeros();
        let p1 = Vec3::new(1.0, 0.0, 0.0);
        let v = Vec3::new(0.5, 0.0, 0.0);
        assert_eq!(f.evaluate(&p0, &v, &p1, &v), 0.0);
        let v2 = Vec3::new(0.5 + 1e-15, 0.0, 0.0);
        assert!((f.evaluate(&p0, &v, &p1, &v2) - 1.5 * Morse::paper().energy(1.0)).abs() < 1e-12);
    }

    #[test]
    fn additive_and_multiplicative_modes() {
        let m = Morse::paper();
        let add = PairFactor {
            morse: m,
            mode: CompatibilityMode::Additive,
            weight: 2.0,
        };
        let mul = PairFactor {
            morse: m,
            mode: CompatibilityMode::Multiplicative,
            weight: 1.0,
        };
        let p0 = Vec3::zeros();
        let p1 = Vec3::new(0.0, 2.0, 0.0);
        let v0 = Vec3::new(0.0, 0.0, 0.0);
        let v1 = Vec3::new(0.3, 0.4, 0.0);
        assert!((add.evaluate(&p0, &v0, &p1, &v1) - (m.energy(2.0) + 2.0 * 0.5)).abs() < 1e-12);
        assert!((mul.evaluate(&p0, &v0, &p1, &v1) - 0.5 * m.energy(2.0)).abs() < 1e-12);
        let local = PairFactor {
            mode: CompatibilityMode::AdditiveLocal,
            ..add
        };
        let reach = (-2.0f64 / 1.5).exp();
        assert!(
            (local.evaluate(&p0, &v0, &p1, &v1) - (m.energy(2.0) + 2.0 * reach * 0.5)).abs()
                < 1e-12
        );
        // Far apart, the alignment term fades with the Morse attraction.
        let far = Vec3::new(0.0, 30.0, 0.0);
        assert!((local.evaluate(&p0, &v0, &far, &v1) - m.energy(30.0)).abs() < 1e-8);
    }
}
