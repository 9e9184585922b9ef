//! Compressed quaternions ("quatcompress", J. Preiss), as used in the full-state setpoint
//! (port 7 type 6) and the packed external pose (port 6 type 9).
//!
//! Component order is **x, y, z, w**. Layout of the 32-bit value:
//!
//! | bits  | content                                                     |
//! |-------|-------------------------------------------------------------|
//! | 31–30 | index of the largest-magnitude component (0 = x … 3 = w)    |
//! | 29–20 | first remaining component (ascending index): sign, 9-bit mag |
//! | 19–10 | second remaining component                                  |
//! | 9–0   | third remaining component                                   |
//!
//! Rules this module follows (firmware `quatcompress.h`, checked against the
//! `quatcompress_*` vectors):
//!
//! * the largest component is found with a strict `>` scan over 1..3, so ties keep the
//!   earliest index;
//! * if it is negative the quaternion is conceptually negated: every other component's
//!   sign bit is `(q_k < 0) XOR negate`, so zero components get sign bit 1 then
//!   (`[0,0,0,-1]` → `0xE0080200`);
//! * magnitude = `trunc(511 · (|q_k| / (1/√2)) + 0.5)`.
//!
//! [`compress`] uses the firmware's `f32` arithmetic, so its bytes equal the firmware's for
//! unit inputs. Unlike the firmware it normalises inputs whose norm is not 1 (the firmware
//! silently produces garbage for `[0,0,2,2]`) and clamps magnitudes to 511 so rounding can
//! never spill into the sign bit. [`compress_f64`] reproduces cflib (normalise in `f64`,
//! `f64` arithmetic): it differs from the firmware only on exact ties broken differently by
//! rounding (vector `quatcompress_yaw_+90_from_sin_cos_f64`). Both refuse zero and
//! non-finite quaternions (`None`).
//!
//! [`decompress`] mirrors the firmware's `f32` decoder: each field is
//! `±(√½ · mag) / 511`, and the largest component is `sqrt(1 − Σ others²)`, clamped at 0 so
//! that inconsistent bit patterns decode to a finite quaternion instead of NaN.
//!
//! ```
//! use firmware_protocol::wire::quaternion::{compress, decompress};
//!
//! assert_eq!(compress([0.0, 0.0, 0.0, 1.0]), Some(0xC000_0000));
//! assert_eq!(decompress(0xC000_0000), [0.0, 0.0, 0.0, 1.0]);
//! assert_eq!(compress([0.0; 4]), None);
//! let q = decompress(compress([0.0, 0.0, 0.382_683_43, 0.923_879_5]).unwrap());
//! assert!((q[2] - 0.382_683_43).abs() < 2e-3);
//! ```

/// `(float)M_SQRT1_2` as the firmware computes it.
const SMALL_MAX_F32: f32 = core::f32::consts::FRAC_1_SQRT_2;
/// cflib's `1.0 / np.sqrt(2)`, computed the same way (it is one ulp below the correctly
/// rounded `FRAC_1_SQRT_2` in f64).
fn small_max_cflib() -> f64 {
    1.0 / libm::sqrt(2.0)
}
const MAG_MAX: u32 = 511;
/// Inputs whose squared norm is within this of 1 are compressed as given (bit-exact with
/// the firmware); others are normalised first.
const UNIT_TOLERANCE: f64 = 1e-6;

/// Compresses `q = [x, y, z, w]` with the firmware's `f32` arithmetic (see module docs).
/// Returns `None` for a zero or non-finite quaternion.
pub fn compress(q: [f32; 4]) -> Option<u32> {
    let norm2: f64 = q.iter().map(|&c| f64::from(c) * f64::from(c)).sum();
    if !norm2.is_finite() || norm2 == 0.0 {
        return None;
    }
    let q = if (norm2 - 1.0).abs() > UNIT_TOLERANCE {
        let n = libm::sqrt(norm2);
        q.map(|c| (f64::from(c) / n) as f32)
    } else {
        q
    };
    let largest = largest_index(&q.map(f64::from));
    let negate = q[largest] < 0.0;
    let mut comp = largest as u32;
    for (i, &c) in q.iter().enumerate() {
        if i == largest {
            continue;
        }
        let negbit = u32::from((c < 0.0) ^ negate);
        let mag = ((MAG_MAX as f32) * (libm::fabsf(c) / SMALL_MAX_F32) + 0.5f32) as u32;
        comp = (comp << 10) | (negbit << 9) | mag.min(MAG_MAX);
    }
    Some(comp)
}

/// Compresses `q = [x, y, z, w]` exactly as cflib 0.1.34 does (normalise and compute in
/// `f64`), plus the 511 clamp. Returns `None` for a zero or non-finite quaternion.
pub fn compress_f64(q: [f64; 4]) -> Option<u32> {
    let norm2: f64 = q.iter().map(|c| c * c).sum();
    if !norm2.is_finite() || norm2 == 0.0 {
        return None;
    }
    let n = libm::sqrt(norm2);
    let q = q.map(|c| c / n);
    let largest = largest_index(&q);
    let negate = q[largest] < 0.0;
    let small_max = small_max_cflib();
    let mut comp = largest as u32;
    for (i, &c) in q.iter().enumerate() {
        if i == largest {
            continue;
        }
        let negbit = u32::from((c < 0.0) ^ negate);
        let mag = ((MAG_MAX as f64) * (libm::fabs(c) / small_max) + 0.5) as u32;
        comp = (comp << 10) | (negbit << 9) | mag.min(MAG_MAX);
    }
    Some(comp)
}

fn largest_index(q: &[f64; 4]) -> usize {
    let mut largest = 0;
    for i in 1..4 {
        if libm::fabs(q[i]) > libm::fabs(q[largest]) {
            largest = i;
        }
    }
    largest
}

/// Decompresses to `[x, y, z, w]` with the firmware's `f32` arithmetic. Every `u32` decodes
/// to a finite quaternion; the largest component is always `>= 0`.
pub fn decompress(comp: u32) -> [f32; 4] {
    let largest = (comp >> 30) as usize;
    let mut q = [0f32; 4];
    let mut bits = comp;
    let mut sum_squares = 0f32;
    for i in (0..4).rev() {
        if i == largest {
            continue;
        }
        let mag = bits & MAG_MAX;
        let negative = (bits >> 9) & 1 == 1;
        bits >>= 10;
        let v = SMALL_MAX_F32 * (mag as f32) / (MAG_MAX as f32);
        q[i] = if negative { -v } else { v };
        sum_squares += q[i] * q[i];
    }
    q[largest] = libm::sqrtf((1.0f32 - sum_squares).max(0.0));
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn firmware_compression_corner_cases() {
        // sin(pi/4) in f64 is one ulp below cos(pi/4).
        let below = f64::from_bits(core::f64::consts::FRAC_1_SQRT_2.to_bits() - 1);
        assert_eq!(compress([0.0, 0.0, 0.0, 1.0]), Some(0xC000_0000));
        assert_eq!(compress([0.0, 0.0, 0.0, -1.0]), Some(0xE008_0200));
        let h = core::f32::consts::FRAC_1_SQRT_2;
        assert_eq!(compress([0.0, 0.0, h, h]), Some(0x8000_01FF));
        assert_eq!(compress([0.0, 0.0, 2.0, 2.0]), Some(0x8000_01FF));
        assert_eq!(
            compress_f64([0.0, 0.0, below, core::f64::consts::FRAC_1_SQRT_2]),
            Some(0xC000_01FF)
        );
        assert_eq!(compress([0.0; 4]), None);
        assert_eq!(compress([f32::NAN, 0.0, 0.0, 1.0]), None);
        assert_eq!(compress_f64([0.0, 0.0, 0.0, f64::INFINITY]), None);
    }

    #[test]
    fn decompress_never_nan() {
        for comp in [0u32, u32::MAX, 0x3FFF_FFFF, 0x7FFF_FFFF, 0xBFFF_FFFF] {
            assert!(decompress(comp).iter().all(|c| c.is_finite()));
        }
    }
}
