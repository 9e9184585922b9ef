//! Controller configuration: the `[flocking]` table, the three MFA presets (`released`,
//! `paper`, `flockd`), field-by-field overrides, and validation.
//!
//! Contract:
//! - [`ControllerConfig`] is what a flockd config's `[flocking]` table holds; every table is
//!   `deny_unknown_fields`. `Default` is the `flockd` preset, k = 3, 2D, controller `mfa`.
//! - [`ControllerConfig::resolve`] turns preset + overrides into the fully explicit
//!   [`MfaParams`] the solver runs on. Every field of a preset can be overridden in `params`.
//! - [`ControllerConfig::validate`] is pure; it returns warnings where the paper's own
//!   constraints fail (e.g. b·k_r/(a·k_a) < 1 sits on the boundary for the paper's numbers)
//!   and a [`ParamError`] naming the offending field otherwise.
//!
//! Why the `flockd` preset is what it is. The earlier `flockd` values (roost weight 1, the
//! label held over the whole τ = 1 s look-ahead, φ = ψ_p + 0.02·‖Δv′‖) fragmented 50 robots
//! in 2D into 4 groups (D̄ 17.7 m) and did not gather at all in 3D (d_nn 3.4–4.9 m). Three
//! causes, each measured by changing one value:
//! - *A quantised step against a stiff lattice.* With 25 labels a label step moves the
//!   predicted position by ½·d_u·τ² = 0.25 m. Inside a group the k Morse neighbours resist
//!   a lone 0.25 m step with ≈ ½·k·ψ″(d*)·0.25² ≈ 0.1 (ψ″(1.648 m) ≈ 1.5), while the
//!   roost 1·exp(r/30) offers only ≈ 0.25·e^(r/30)/30 ≈ 0.01. A group cannot step toward
//!   the roost, groups never meet, and MF at this energy scale (differences ≪ 1) gives
//!   nearly uniform neighbour marginals, so no joint move is predicted either.
//! - *Alignment without range.* ‖Δv′‖ counts the same for a neighbour 12 m away as for one
//!   at 1.6 m. Spread out at rest (3D at the paper's density: ≈ 12 m apart), k = 7 terms of
//!   0.02·‖Δv′‖ outweigh the roost, so everyone keeps the neighbours' velocity: zero; the
//!   swarm barely moves. A larger w_v (0.1 and up) froze 2D as well.
//! - *A velocity dead band.* The prediction v′ = v + u·τ resolves velocity in d_u·τ =
//!   0.5 m/s steps, but a label is executed for one period only (0.1 m/s). Residual speeds
//!   below a prediction step cannot be corrected: robots jitter (D_v^nb 0.07–0.1 m/s) and
//!   a flock held together by alignment drifts rigidly at the 0.1 m/s quantum.
//!
//! So `flockd` (a) predicts a label held for one planning period and coasting for the rest
//! of τ (`label_hold_s` = 1/planning rate): v′ is the velocity the robot really has when it
//! next plans, and a step moves p′ by d_u·T·(τ − T/2) = 0.09 m; (b) aligns only within
//! the Morse attraction's reach, φ = ψ_p + w_v·e^(−d/k_a)·‖Δv′‖ with w_v = 0.3
//! (`additive_local`); (c) damps the flock's common motion toward the roost's velocity,
//! ψ_u += 0.1·‖v′ − V_R‖ (which is also what makes a migrating flock keep the roost's
//! pace); (d) pulls harder to the roost, weight 5. The Morse terms stay the paper's, so the
//! spacing sits just under the Morse minimum (d_nn ≈ 1.35–1.5 m: the roost compresses a
//! little). Each of (a)–(c) alone was not enough in the measurements, and a roost velocity
//! weight of 0.2 already froze the start (the robots, at rest, would not pay to speed up).

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::roost_path::{MissionConfig, MissionError, RoostPath};
use crate::model::Vec3;

/// Which controller flies the swarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// Mean-field approximation (Fernando 2021).
    #[default]
    Mfa,
    /// Topological Vicsek model (the paper's comparison).
    Vicsek,
    /// Reynolds boids (separation, alignment, cohesion).
    Boids,
    /// Olfati-Saber 2006, Algorithm 2 (α-lattice + γ term).
    OlfatiSaber,
}

/// MFA parameter preset: `released` reproduces the authors' code (malintha/mean_field_flocking,
/// commit f644fbb), `paper` the paper's literal text, `flockd` this project's default.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The authors' released code, quirks included.
    Released,
    /// The paper's literal text.
    Paper,
    /// flockd's reading of the paper's intent (default).
    #[default]
    Flockd,
}

/// How the speed limit masks labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpeedLimitMode {
    /// ‖v′‖ ≤ v_max.
    Norm,
    /// Strict |v′_x| < v_max and |v′_y| < v_max (and |v′_z| < v_max in 3D), as the
    /// released code does (2D: z is unchecked).
    PerAxis,
}

/// Velocity compatibility: how the predicted velocity difference ‖v′_l − v′_l′‖ enters the
/// pair factor φ_ij(l, l′) beside the Morse potential ψ_p.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CompatibilityMode {
    /// φ = c·ψ_p·[v′_l ≠ v′_l′] — the released code's bool cast (μ = 0 only when the two
    /// predicted velocities are bit-identical).
    Constant,
    /// φ = ‖v′_l − v′_l′‖·ψ_p — the paper's text.
    Multiplicative,
    /// φ = ψ_p + w_v·‖v′_l − v′_l′‖ — an alignment term of the same weight at any distance.
    Additive,
    /// φ = ψ_p + w_v·e^(−d/k_a)·‖v′_l − v′_l′‖ — alignment with the reach of the Morse
    /// attraction (d the predicted distance): near neighbours align, far ones (which the
    /// topological neighbourhood still holds while the swarm gathers) do not hold the robot
    /// back. flockd's reading.
    AdditiveLocal,
}

/// Mean-field update schedule: in-place FIFO updates as in the authors' code, or synchronous
/// (Jacobi) sweeps stopped by a KL threshold or a sweep cap.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScheduleMode {
    /// FIFO queue, in-place updates, re-push when some probability moved more than the
    /// absolute tolerance.
    Sequential,
    /// Jacobi sweeps from the previous sweep's marginals, stop at max KL < ε or the cap.
    Synchronous,
}

/// Fully resolved MFA parameters (preset + overrides).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MfaParams {
    /// Morse attraction amplitude a.
    pub morse_a: f64,
    /// Morse repulsion amplitude b.
    pub morse_b: f64,
    /// Morse attraction length k_a (m).
    pub morse_ka: f64,
    /// Morse repulsion length k_r (m).
    pub morse_kr: f64,
    /// ψ_p is `pair_scale·(−a e^(−d/k_a) + b e^(−d/k_r)) + pair_offset`.
    pub pair_scale: f64,
    pub pair_offset: f64,
    /// Roost ψ_u = roost_weight·exp(‖p′ − C_R‖ / roost_length).
    pub roost_weight: f64,
    pub roost_length: f64,
    pub roost_center: [f64; 3],
    /// Roost velocity damping: ψ_u gains roost_velocity_weight·‖v′ − V_R‖ (V_R the roost's
    /// velocity, 0 unless it moves); 0 in `released` and `paper`.
    pub roost_velocity_weight: f64,
    /// 2 or 3 controlled axes.
    pub dims: usize,
    /// Lattice half-width (m/s²) and step.
    pub u_max: f64,
    pub d_u: f64,
    /// Labels are predicted and executed as `execution_scale·u` (0.5 in `released`).
    pub execution_scale: f64,
    /// Look-ahead τ (s) used for label prediction.
    pub lookahead_s: f64,
    /// How long the prediction holds a label's acceleration before coasting (s, ≤ τ);
    /// `None`: the whole look-ahead (the paper's and the authors' model).
    pub label_hold_s: Option<f64>,
    pub v_max: f64,
    pub speed_limit: SpeedLimitMode,
    pub compatibility: CompatibilityMode,
    /// c (constant), unused (multiplicative) or w_v (additive).
    pub compatibility_weight: f64,
    pub schedule: ScheduleMode,
    /// Sequential: absolute probability tolerance.
    pub tolerance: f64,
    /// Synchronous: KL stopping threshold.
    pub kl_epsilon: f64,
    /// Cap on sweeps (sequential: on node updates / n).
    pub max_sweeps: usize,
    /// Synchronous damping λ in Q ← (1−λ)·Q_old + λ·Q_new (1 = no damping).
    pub damping: f64,
    /// Planning rate 1/T_H (Hz).
    pub planning_rate_hz: f64,
}

impl MfaParams {
    /// The preset's values (2D unless overridden): `released` as the authors' code sets them,
    /// quirks included; `paper` as the paper's text states them; `flockd` as argued at the top
    /// of this module.
    pub fn preset(preset: Preset) -> Self {
        match preset {
            Preset::Released => Self {
                morse_a: 1.0,
                morse_b: 3.0,
                morse_ka: 1.5,
                morse_kr: 0.5,
                pair_scale: 5.0,
                pair_offset: 1.0,
                roost_weight: 3.0,
                roost_length: 30.0,
                roost_center: [0.0; 3],
                roost_velocity_weight: 0.0,
                dims: 2,
                u_max: 1.0,
                d_u: 0.5,
                execution_scale: 0.5,
                lookahead_s: 1.0,
                label_hold_s: None,
                v_max: 1.0,
                speed_limit: SpeedLimitMode::PerAxis,
                compatibility: CompatibilityMode::Constant,
                compatibility_weight: 1.5,
                schedule: ScheduleMode::Sequential,
                tolerance: 1e-2,
                kl_epsilon: 1e-6,
                max_sweeps: 200,
                damping: 1.0,
                planning_rate_hz: 3.0,
            },
            Preset::Paper => Self {
                morse_a: 5.0,
                morse_b: 15.0,
                morse_ka: 1.5,
                morse_kr: 0.5,
                pair_scale: 1.0,
                pair_offset: 0.0,
                roost_weight: 1.0,
                roost_length: 30.0,
                roost_center: [0.0; 3],
                roost_velocity_weight: 0.0,
                dims: 2,
                u_max: 1.0,
                d_u: 0.5,
                execution_scale: 1.0,
                lookahead_s: 0.2,
                label_hold_s: None,
                v_max: 1.0,
                speed_limit: SpeedLimitMode::Norm,
                compatibility: CompatibilityMode::Multiplicative,
                compatibility_weight: 1.0,
                schedule: ScheduleMode::Sequential,
                tolerance: 1e-9,
                kl_epsilon: 1e-6,
                max_sweeps: 200,
                damping: 1.0,
                planning_rate_hz: 5.0,
            },
            Preset::Flockd => Self {
                morse_a: 5.0,
                morse_b: 15.0,
                morse_ka: 1.5,
                morse_kr: 0.5,
                pair_scale: 1.0,
                pair_offset: 0.0,
                roost_weight: 5.0,
                roost_length: 30.0,
                roost_center: [0.0; 3],
                roost_velocity_weight: 0.1,
                dims: 2,
                u_max: 1.0,
                d_u: 0.5,
                execution_scale: 1.0,
                lookahead_s: 1.0,
                label_hold_s: Some(0.2),
                v_max: 1.0,
                speed_limit: SpeedLimitMode::Norm,
                compatibility: CompatibilityMode::AdditiveLocal,
                compatibility_weight: 0.3,
                schedule: ScheduleMode::Synchronous,
                tolerance: 1e-2,
                kl_epsilon: 1e-6,
                max_sweeps: 50,
                damping: 1.0,
                planning_rate_hz: 5.0,
            },
        }
    }

    /// Roost centre as a vector.
    pub fn roost_center(&self) -> Vec3 {
        Vec3::new(
            self.roost_center[0],
            self.roost_center[1],
            self.roost_center[2],
        )
    }

    /// Labels per axis: 2·u_max/d_u + 1 (rounded; validation checks divisibility).
    pub fn values_per_axis(&self) -> usize {
        ((2.0 * self.u_max / self.d_u).round() as usize) + 1
    }

    /// Number of lattice labels M.
    pub fn n_labels(&self) -> usize {
        self.values_per_axis().pow(self.dims as u32)
    }
}

/// Overrides of every [`MfaParams`] field (the `[flocking.params]` sub-table), plus the
/// baselines' parameters. Absent keys keep the preset's value.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ParamOverrides {
    pub morse_a: Option<f64>,
    pub morse_b: Option<f64>,
    pub morse_ka: Option<f64>,
    pub morse_kr: Option<f64>,
    pub pair_scale: Option<f64>,
    pub pair_offset: Option<f64>,
    pub roost_weight: Option<f64>,
    pub roost_length: Option<f64>,
    pub roost_center: Option<[f64; 3]>,
    pub roost_velocity_weight: Option<f64>,
    pub u_max: Option<f64>,
    pub d_u: Option<f64>,
    pub execution_scale: Option<f64>,
    pub lookahead_s: Option<f64>,
    pub label_hold_s: Option<f64>,
    pub v_max: Option<f64>,
    pub speed_limit: Option<SpeedLimitMode>,
    pub compatibility: Option<CompatibilityMode>,
    pub compatibility_weight: Option<f64>,
    pub schedule: Option<ScheduleMode>,
    pub tolerance: Option<f64>,
    pub kl_epsilon: Option<f64>,
    pub max_sweeps: Option<usize>,
    pub damping: Option<f64>,
    pub planning_rate_hz: Option<f64>,
    /// Baselines: cruise speed (Vicsek) / maximum speed (boids, Olfati-Saber), m/s.
    pub baseline_speed: Option<f64>,
    /// Vicsek heading noise η (rad, uniform in [−η/2, η/2]).
    pub vicsek_noise: Option<f64>,
    /// Baselines: acceleration limit, m/s².
    pub baseline_max_accel: Option<f64>,
    /// Boids / Olfati-Saber desired spacing (m).
    pub baseline_spacing: Option<f64>,
}

/// The `[flocking]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    pub controller: ControllerKind,
    pub preset: Preset,
    /// Neighbours per robot (topological); the neighbourhood has k + 1 robots.
    pub k: usize,
    /// 2 (planar, z control 0) or 3.
    pub dims: usize,
    pub params: ParamOverrides,
    /// A moving roost (`[flocking.mission]`); empty keeps the roost fixed.
    pub mission: MissionConfig,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            controller: ControllerKind::Mfa,
            preset: Preset::Flockd,
            k: 3,
            dims: 2,
            params: ParamOverrides::default(),
            mission: MissionConfig::default(),
        }
    }
}

/// A hard parameter error; names the field (as a `[flocking]` key path).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ParamError {
    #[error("flocking.k = {k}: a neighbourhood needs 1 ≤ k < N = {n_robots} robots")]
    NeighbourCount { k: usize, n_robots: usize },
    #[error("flocking.dims = {0}: must be 2 or 3")]
    Dims(usize),
    #[error("flocking.params.{field} = {value}: {reason}")]
    Field {
        field: &'static str,
        value: f64,
        reason: &'static str,
    },
    #[error(
        "flocking.params.d_u = {d_u}: must divide 2·u_max = {two_u_max} into a whole number of steps"
    )]
    LatticeStep { d_u: f64, two_u_max: f64 },
    #[error("flocking.params: k_a = {ka} must be greater than k_r = {kr} (Morse attraction is the longer range)")]
    MorseLengths { ka: f64, kr: f64 },
    #[error("flocking.params: the lattice has {labels} labels, more than the supported 4096")]
    TooManyLabels { labels: usize },
    #[error("{0}")]
    Mission(MissionError),
}

/// Something that flies but contradicts the paper's own constraints or looks wrong.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Warning {
    /// Key path, e.g. `flocking.params.morse_b`.
    pub field: String,
    pub message: String,
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

impl ControllerConfig {
    /// Preset values with the overrides applied, and `dims` from the table.
    pub fn resolve(&self) -> MfaParams {
        let mut p = MfaParams::preset(self.preset);
        let o = &self.params;
        macro_rules! take {
            ($($f:ident),*) => { $( if let Some(v) = o.$f { p.$f = v; } )* };
        }
        take!(
            morse_a,
            morse_b,
            morse_ka,
            morse_kr,
            pair_scale,
            pair_offset,
            roost_weight,
            roost_length,
            roost_center,
            roost_velocity_weight,
            u_max,
            d_u,
            execution_scale,
            lookahead_s,
            v_max,
            speed_limit,
            compatibility,
            compatibility_weight,
            schedule,
            tolerance,
            kl_epsilon,
            max_sweeps,
            damping,
            planning_rate_hz
        );
        if let Some(h) = o.label_hold_s {
            p.label_hold_s = Some(h);
        }
        p.dims = self.dims;
        // The paper's look-ahead is the planning period: follow a changed rate unless the
        // look-ahead itself was overridden.
        if self.preset == Preset::Paper && o.lookahead_s.is_none() {
            p.lookahead_s = 1.0 / p.planning_rate_hz;
        }
        // flockd holds a label for one planning period: follow a changed rate too.
        if self.preset == Preset::Flockd && o.label_hold_s.is_none() {
            p.label_hold_s = Some((1.0 / p.planning_rate_hz).min(p.lookahead_s));
        }
        p
    }

    /// The roost path of `[flocking.mission]` (fixed at `params.roost_center` when empty).
    pub fn roost_path(&self) -> Result<RoostPath, ParamError> {
        self.mission
            .roost_path(self.resolve().roost_center())
            .map_err(ParamError::Mission)
    }

    /// Check the configuration for a swarm of `n_robots`.
    pub fn validate(&self, n_robots: usize) -> Result<Vec<Warning>, ParamError> {
        if self.k == 0 || self.k >= n_robots {
            return Err(ParamError::NeighbourCount {
                k: self.k,
                n_robots,
            });
        }
        if self.dims != 2 && self.dims != 3 {
            return Err(ParamError::Dims(self.dims));
        }
        let p = self.resolve();
        let positive: [(&'static str, f64); 8] = [
            ("morse_ka", p.morse_ka),
            ("morse_kr", p.morse_kr),
            ("roost_length", p.roost_length),
            ("u_max", p.u_max),
            ("d_u", p.d_u),
            ("execution_scale", p.execution_scale),
            ("lookahead_s", p.lookahead_s),
            ("planning_rate_hz", p.planning_rate_hz),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ParamError::Field {
                    field,
                    value,
                    reason: "must be a finite number > 0",
                });
            }
        }
        let finite: [(&'static str, f64); 10] = [
            ("morse_a", p.morse_a),
            ("morse_b", p.morse_b),
            ("pair_scale", p.pair_scale),
            ("pair_offset", p.pair_offset),
            ("roost_weight", p.roost_weight),
            ("roost_velocity_weight", p.roost_velocity_weight),
            ("compatibility_weight", p.compatibility_weight),
            ("roost_center[0]", p.roost_center[0]),
            ("roost_center[1]", p.roost_center[1]),
            ("roost_center[2]", p.roost_center[2]),
        ];
        for (field, value) in finite {
            if !value.is_finite() {
                return Err(ParamError::Field {
                    field,
                    value,
                    reason: "must be finite",
                });
            }
        }
        if let Some(h) = p.label_hold_s {
            if !(h.is_finite() && h > 0.0 && h <= p.lookahead_s) {
                return Err(ParamError::Field {
                    field: "label_hold_s",
                    value: h,
                    reason: "must be in (0, lookahead_s]",
                });
            }
        }
        if !(p.v_max.is_finite() && p.v_max > 0.0) {
            return Err(ParamError::Field {
                field: "v_max",
                value: p.v_max,
                reason: "must be a finite speed > 0",
            });
        }
        if !(p.tolerance.is_finite() && p.tolerance > 0.0) {
            return Err(ParamError::Field {
                field: "tolerance",
                value: p.tolerance,
                reason: "must be > 0",
            });
        }
        if !(p.kl_epsilon.is_finite() && p.kl_epsilon > 0.0) {
            return Err(ParamError::Field {
                field: "kl_epsilon",
                value: p.kl_epsilon,
                reason: "must be > 0",
            });
        }
        if !(p.damping > 0.0 && p.damping <= 1.0) {
            return Err(ParamError::Field {
                field: "damping",
                value: p.damping,
                reason: "must be in (0, 1]",
            });
        }
        if p.max_sweeps == 0 {
            return Err(ParamError::Field {
                field: "max_sweeps",
                value: 0.0,
                reason: "must be ≥ 1",
            });
        }
        let steps = 2.0 * p.u_max / p.d_u;
        if (steps - steps.round()).abs() > 1e-9 * steps.max(1.0) {
            return Err(ParamError::LatticeStep {
                d_u: p.d_u,
                two_u_max: 2.0 * p.u_max,
            });
        }
        if p.n_labels() > 4096 {
            return Err(ParamError::TooManyLabels {
                labels: p.n_labels(),
            });
        }
        if p.morse_ka <= p.morse_kr {
            return Err(ParamError::MorseLengths {
                ka: p.morse_ka,
                kr: p.morse_kr,
            });
        }
        self.roost_path()?;
        let mut warnings = Vec::new();
        // Every preset sits on the paper's boundary b·k_r/(a·k_a) = 1 (the paper's own
        // numbers, kept on purpose): only Morse values the user set are warned about, under
        // the first key they set.
        let ratio = p.morse_b * p.morse_kr / (p.morse_a * p.morse_ka);
        let o = &self.params;
        let set_morse_key = [
            ("morse_b", o.morse_b),
            ("morse_a", o.morse_a),
            ("morse_kr", o.morse_kr),
            ("morse_ka", o.morse_ka),
        ]
        .into_iter()
        .find_map(|(key, v)| v.map(|_| key));
        if let Some(key) = set_morse_key {
            if ratio >= 1.0 - 1e-12 {
                warnings.push(Warning {
                    field: format!("flocking.params.{key}"),
                    message: format!(
                        "b·k_r/(a·k_a) = {ratio:.3}: the paper requires < 1 (its own numbers, which every preset keeps, give exactly 1.0)"
                    ),
                });
            }
        }
        if p.compatibility == CompatibilityMode::Multiplicative {
            warnings.push(Warning {
                field: "flocking.params.compatibility".into(),
                message: "multiplicative compatibility (the paper's text) rewards misalignment where ψ_p < 0; small swarms freeze".into(),
            });
        }
        if self.controller == ControllerKind::Mfa
            && p.n_labels().saturating_mul(self.k.saturating_add(1)) > 4096
        {
            warnings.push(Warning {
                field: "flocking.k".into(),
                message: format!(
                    "{} labels × {} robots per neighbourhood: a period may not fit 1/T_H",
                    p.n_labels(),
                    self.k.saturating_add(1)
                ),
            });
        }
        Ok(warnings)
    }
}
