//! One axis of a 7th-order polynomial trajectory piece, as the Crazyflie firmware's
//! `pptraj.c` builds and evaluates them: coefficients of t^0..t^7, t in s from the piece
//! start; [`Poly7::no_jerk`] is the firmware's `poly7_nojerk` (boundary position,
//! velocity and acceleration at both ends, zero jerk at both ends). Pure math, used by the
//! simulated firmware and by the station's onboard-trajectory replica alike.

/// One axis of a plan: `x(t) = Σ c[k]·t^k`, t from the start of the piece, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poly7 {
    pub coefficients: [f64; 8],
}

impl Poly7 {
    /// The polynomial over `duration` with the given position, velocity and acceleration
    /// at both ends and zero jerk at both ends (8 conditions, 8 coefficients). A duration
    /// that is not positive gives the constant end state (the firmware's degenerate case).
    #[allow(clippy::too_many_arguments)]
    pub fn no_jerk(duration: f64, x0: f64, v0: f64, a0: f64, x1: f64, v1: f64, a1: f64) -> Self {
        if duration.is_nan() || duration <= 0.0 {
            return Self {
                coefficients: [x1, v1, a1 / 2.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            };
        }
        let t = duration;
        // The start fixes c0..c3 (jerk 0 at the start: c3 = 0). Writing c_k = d_k / T^k for
        // k = 4..7, the end conditions on position, velocity·T, acceleration·T² and jerk·T³
        // are linear in d with a constant matrix (row j: the j-th derivative factor of t^k).
        let rest = [
            x1 - x0 - v0 * t - a0 * t * t / 2.0,
            (v1 - v0 - a0 * t) * t,
            (a1 - a0) * t * t,
            0.0,
        ];
        let m = nalgebra::Matrix4::new(
            1.0, 1.0, 1.0, 1.0, //
            4.0, 5.0, 6.0, 7.0, //
            12.0, 20.0, 30.0, 42.0, //
            24.0, 60.0, 120.0, 210.0,
        );
        let d = m
            .lu()
            .solve(&nalgebra::Vector4::from(rest))
            .unwrap_or_else(nalgebra::Vector4::zeros);
        let mut c = [x0, v0, a0 / 2.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        for k in 0..4 {
            c[k + 4] = d[k] / t.powi(k as i32 + 4);
        }
        Self { coefficients: c }
    }

    /// Value and first three derivatives at `t`.
    pub fn eval(&self, t: f64) -> [f64; 4] {
        let c = &self.coefficients;
        let mut out = [0.0; 4];
        for (order, slot) in out.iter_mut().enumerate() {
            // Horner on the `order`-th derivative.
            let mut acc = 0.0;
            for k in (order..8).rev() {
                let factor: f64 = (k - order + 1..=k).map(|f| f as f64).product();
                acc = acc * t + c[k] * factor;
            }
            *slot = acc;
        }
        out
    }
}
