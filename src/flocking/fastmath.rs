//! Branch-free `exp` and `ln` in f64 that the compiler can vectorise, and the slice loops
//! of the MFA solve built on them (softmax numerators, KL terms).
//!
//! Contract:
//! - [`exp`] and [`ln`] agree with the standard library to a few ulp (tested: relative
//!   error ≤ 1e-15 over the ranges the planner uses). They are written as straight-line
//!   arithmetic on bit patterns with selects instead of branches, so a loop over a slice
//!   vectorises (libm calls do not). Their polynomials use `mul_add` (one rounding per
//!   step on every machine); call them from the multiversioned loops below, where it is a
//!   hardware FMA — elsewhere it is the slower library routine.
//! - `exp(x)` is +∞ above 709.78, 0 below −707.7 (an absolute error below 1.1e-307), NaN
//!   for NaN.
//! - `ln(x)` handles subnormals exactly like normal numbers; `ln(0) = −∞`, `ln(x < 0)` and
//!   `ln(NaN)` are NaN, `ln(+∞) = +∞`.
//! - The slice functions are compiled for several instruction sets and pick one at run
//!   time (`multiversion`); every lane does the same IEEE operations in the same order on
//!   every instruction set (fused multiply-adds exactly where written, no reassociation),
//!   so results are bit-identical whichever is picked.

const LOG2_E: f64 = std::f64::consts::LOG2_E;
/// ln 2 split so that n·LN2_HI is exact for |n| < 2^11.
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// 1.5·2^52: adding it rounds a |t| < 2^51 to an integer held in the low mantissa bits.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;
const EXP_OVERFLOW: f64 = 709.782_712_893_384;
/// Below this e^x < 1.1e-307 is returned as 0 (so 2^(n−1) stays a normal number).
const EXP_UNDERFLOW: f64 = -707.7;

/// 1/k! for k = 13 down to 0 (Horner order).
const EXP_TAYLOR: [f64; 14] = [
    1.0 / 6_227_020_800.0,
    1.0 / 479_001_600.0,
    1.0 / 39_916_800.0,
    1.0 / 3_628_800.0,
    1.0 / 362_880.0,
    1.0 / 40_320.0,
    1.0 / 5_040.0,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    0.5,
    1.0,
    1.0,
];

/// Σ_{k=0}^{13} r^k/k! by Estrin's scheme (depth 5 instead of Horner's 13: the exp is
/// latency-bound in the short softmax loops).
#[inline(always)]
fn estrin_exp(r: f64) -> f64 {
    // EXP_TAYLOR holds 1/13! … 1/0!.
    const fn c(k: usize) -> f64 {
        EXP_TAYLOR[13 - k]
    }
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let p01 = c(1).mul_add(r, c(0));
    let p23 = c(3).mul_add(r, c(2));
    let p45 = c(5).mul_add(r, c(4));
    let p67 = c(7).mul_add(r, c(6));
    let p89 = c(9).mul_add(r, c(8));
    let p1011 = c(11).mul_add(r, c(10));
    let p1213 = c(13).mul_add(r, c(12));
    let q0 = p23.mul_add(r2, p01);
    let q1 = p67.mul_add(r2, p45);
    let q2 = p1011.mul_add(r2, p89);
    let s0 = q1.mul_add(r4, q0);
    let s1 = p1213.mul_add(r4, q2);
    s1.mul_add(r8, s0)
}

/// Σ_{k=0}^{10} s2^k/(2k+1) by Estrin's scheme.
#[inline(always)]
fn estrin_ln(s2: f64) -> f64 {
    // LN_ATANH holds 1/21 … 1/1.
    const fn c(k: usize) -> f64 {
        LN_ATANH[10 - k]
    }
    let x2 = s2 * s2;
    let x4 = x2 * x2;
    let x8 = x4 * x4;
    let p01 = c(1).mul_add(s2, c(0));
    let p23 = c(3).mul_add(s2, c(2));
    let p45 = c(5).mul_add(s2, c(4));
    let p67 = c(7).mul_add(s2, c(6));
    let p89 = c(9).mul_add(s2, c(8));
    let q0 = p23.mul_add(x2, p01);
    let q1 = p67.mul_add(x2, p45);
    let q2 = c(10).mul_add(x2, p89);
    let s0 = q1.mul_add(x4, q0);
    q2.mul_add(x8, s0)
}

/// e^x (see the module contract).
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    let xc = x.clamp(EXP_UNDERFLOW, EXP_OVERFLOW);
    let t = xc * LOG2_E + ROUND_MAGIC;
    let n = t - ROUND_MAGIC;
    // r = x − n·ln 2 in [−0.35, 0.35], Cody–Waite split for accuracy.
    let r = (xc - n * LN2_HI) - n * LN2_LO;
    let p = estrin_exp(r);
    // n ∈ [−1021, 1024] sits in t's low mantissa bits; 2^(n−1) is a normal number for all
    // of them, so e^x = (2p)·2^(n−1) needs only unsigned 64-bit lane arithmetic.
    let biased = t
        .to_bits()
        .wrapping_sub(ROUND_MAGIC.to_bits())
        .wrapping_add(1022);
    let v = (p + p) * f64::from_bits(biased << 52);
    let v = if x > EXP_OVERFLOW { f64::INFINITY } else { v };
    if x < EXP_UNDERFLOW {
        0.0
    } else {
        v
    }
}

/// 1/(2k+1) for k = 10 down to 0 (Horner order in s²).
const LN_ATANH: [f64; 11] = [
    1.0 / 21.0,
    1.0 / 19.0,
    1.0 / 17.0,
    1.0 / 15.0,
    1.0 / 13.0,
    1.0 / 11.0,
    1.0 / 9.0,
    1.0 / 7.0,
    1.0 / 5.0,
    1.0 / 3.0,
    1.0,
];

/// Natural logarithm (see the module contract).
#[inline(always)]
pub fn ln(x: f64) -> f64 {
    // Subnormals: scale into the normal range first.
    let tiny = x < f64::MIN_POSITIVE;
    let xs = if tiny {
        x * 18_014_398_509_481_984.0
    } else {
        x
    }; // 2^54
    let bits = xs.to_bits();
    // The biased exponent as an f64 through the 2^52 trick (no integer → float convert).
    let biased = f64::from_bits(0x4330_0000_0000_0000 | ((bits >> 52) & 0x7ff));
    let e = biased - (4_503_599_627_370_496.0 + 1023.0);
    let e = if tiny { e - 54.0 } else { e };
    let m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    // m in [1, 2); fold to [√½, √2).
    let big = m > std::f64::consts::SQRT_2;
    let m = if big { m * 0.5 } else { m };
    let e = if big { e + 1.0 } else { e };
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let p = estrin_ln(s2);
    let v = e * LN2_HI + (2.0 * s * p + e * LN2_LO);
    let v = if x == f64::INFINITY { f64::INFINITY } else { v };
    let v = if x == 0.0 { f64::NEG_INFINITY } else { v };
    if x < 0.0 || x.is_nan() {
        f64::NAN
    } else {
        v
    }
}

/// Lanes of the slice loops below (one AVX-512 vector of f64).
const F64_LANES: usize = 8;

/// `x[at..at + 8]`, padded with `pad` past the end of `x`.
#[inline(always)]
fn chunk_at(x: &[f64], at: usize, pad: f64) -> [f64; F64_LANES] {
    if let Some(whole) = x.get(at..at + F64_LANES) {
        return whole.try_into().expect("whole chunk");
    }
    let mut c = [pad; F64_LANES];
    for (l, v) in x.iter().skip(at).enumerate().take(F64_LANES) {
        c[l] = *v;
    }
    c
}

/// Fixed-order sum of the lanes.
#[inline(always)]
fn lane_sum(l: &[f64; F64_LANES]) -> f64 {
    ((l[0] + l[4]) + (l[1] + l[5])) + ((l[2] + l[6]) + (l[3] + l[7]))
}

multiversioned! {
    /// Q ∝ exp(−E) on `out` (same length as `energies`), the minimum finite energy
    /// subtracted first; uniform when the sum is 0 or not finite (e.g. every energy +∞).
    /// Returns c with ln Q_l = c − E_l (`None` for the uniform fallback).
    /// Minimum and sum run over eight lanes (l mod 8, the last chunk padded with +∞)
    /// combined in a fixed order. (No closures here: they would not inherit the
    /// instruction set of the version they sit in.)
    pub fn softmax_neg_into(energies: &[f64], out: &mut [f64]) -> Option<f64> {
        softmax_core(energies, out, None)
    }
}

multiversioned! {
    /// [`softmax_neg_into`] that also writes ln Q_l = c − E_l into `log_out` (ln(1/n) for
    /// the uniform fallback), in the same pass.
    pub fn softmax_neg_with_logs_into(energies: &[f64], out: &mut [f64], log_out: &mut [f64]) {
        softmax_core(energies, out, Some(log_out));
    }
}

#[inline(always)]
fn softmax_core(energies: &[f64], out: &mut [f64], log_out: Option<&mut [f64]>) -> Option<f64> {
    let n = energies.len().min(out.len());
    let energies = &energies[..n];
    let mut lanes = [f64::INFINITY; F64_LANES];
    let mut at = 0;
    while at < n {
        let e = chunk_at(energies, at, f64::INFINITY);
        for l in 0..F64_LANES {
            lanes[l] = if e[l] < lanes[l] { e[l] } else { lanes[l] };
        }
        at += F64_LANES;
    }
    let mut min = f64::INFINITY;
    for v in lanes {
        min = if v < min { v } else { min };
    }
    let shift = if min.is_finite() { min } else { 0.0 };
    let mut sums = [0.0; F64_LANES];
    let mut at = 0;
    while at < n {
        let e = chunk_at(energies, at, f64::INFINITY);
        let mut v = [0.0; F64_LANES];
        for l in 0..F64_LANES {
            v[l] = exp(-(e[l] - shift));
            sums[l] += v[l];
        }
        if let Some(whole) = out.get_mut(at..at + F64_LANES) {
            whole.copy_from_slice(&v);
        } else {
            for (o, x) in out[at..n].iter_mut().zip(v) {
                *o = x;
            }
        }
        at += F64_LANES;
    }
    let z = lane_sum(&sums);
    if z > 0.0 && z.is_finite() {
        let inv = 1.0 / z;
        for o in out[..n].iter_mut() {
            *o *= inv;
        }
        let c = shift - ln(z);
        if let Some(log_out) = log_out {
            for (l, e) in log_out.iter_mut().zip(energies) {
                *l = c - e;
            }
        }
        Some(c)
    } else {
        let u = 1.0 / n.max(1) as f64;
        for o in out[..n].iter_mut() {
            *o = u;
        }
        if let Some(log_out) = log_out {
            let lu = -ln(n.max(1) as f64);
            for l in log_out.iter_mut().take(n) {
                *l = lu;
            }
        }
        None
    }
}

/// ln(1e-300): the floor of ln Q_old in the KL terms (Q_old is clamped at 1e-300).
const LN_FLOOR: f64 = -690.775_527_898_213_7;

multiversioned! {
    /// `out[l] = ln q[l]`.
    pub fn ln_into(q: &[f64], out: &mut [f64]) {
        for (o, x) in out.iter_mut().zip(q) {
            *o = ln(*x);
        }
    }
}

multiversioned! {
    /// KL(new ‖ old) terms from log-probabilities:
    /// Σ_{new_l > 0} new_l·(ln new_l − max(ln old_l, ln 1e-300)), the same quantity as
    /// Σ new·ln(new/old) without a logarithm per label; eight lanes in a fixed order.
    pub fn kl_terms_from_logs(new: &[f64], ln_new: &[f64], ln_old: &[f64]) -> f64 {
        let len = new.len().min(ln_new.len()).min(ln_old.len());
        let mut lanes = [0.0f64; F64_LANES];
        let mut at = 0;
        while at < len {
            let n = chunk_at(&new[..len], at, 0.0);
            let a = chunk_at(&ln_new[..len], at, 0.0);
            let b = chunk_at(&ln_old[..len], at, 0.0);
            for l in 0..F64_LANES {
                let floor = if b[l] > LN_FLOOR { b[l] } else { LN_FLOOR };
                let t = n[l] * (a[l] - floor);
                lanes[l] += if n[l] > 0.0 { t } else { 0.0 };
            }
            at += F64_LANES;
        }
        lane_sum(&lanes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        a == b || (a - b).abs() <= 1e-15 * b.abs()
    }

    #[test]
    fn exp_matches_std_to_a_few_ulp() {
        let mut worst: f64 = 0.0;
        for i in -200_000..=200_000 {
            let x = i as f64 * 3.5e-3; // −700 … 700
            if x < -707.0 {
                continue;
            }
            let (a, b) = (exp(x), x.exp());
            assert!(close(a, b), "exp({x}) = {a} vs {b}");
            worst = worst.max((a - b).abs() / b);
        }
        assert!(worst < 1e-15, "worst relative error {worst}");
        for x in [0.0, -0.0, 1e-300, -1e-300, 0.5, -0.5, 1.0, 709.0, -707.0] {
            assert!(close(exp(x), x.exp()), "exp({x})");
        }
    }

    #[test]
    fn exp_edges() {
        assert_eq!(exp(710.0), f64::INFINITY);
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert_eq!(exp(-708.0), 0.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert!(exp(f64::NAN).is_nan());
        assert!(close(exp(709.78), 709.78f64.exp()));
    }

    #[test]
    fn ln_matches_std_to_a_few_ulp() {
        let mut x = 1e-310;
        while x < 1e300 {
            for f in [1.0, 1.000_000_1, 1.414, 1.415, 1.9999] {
                let y = x * f;
                let (a, b) = (ln(y), y.ln());
                assert!(
                    (a - b).abs() <= 1e-15 * b.abs().max(1e-300) || a == b,
                    "ln({y}) = {a} vs {b}"
                );
            }
            x *= 1.37;
        }
        for y in [0.999_999, 1.000_001, 0.9, 1.1, 0.5, 2.0] {
            let (a, b) = (ln(y), f64::ln(y));
            assert!((a - b).abs() <= 4e-16 * b.abs(), "ln({y}) = {a} vs {b}");
        }
        assert_eq!(ln(1.0), 0.0);
    }

    #[test]
    fn ln_edges() {
        assert_eq!(ln(0.0), f64::NEG_INFINITY);
        assert_eq!(ln(f64::INFINITY), f64::INFINITY);
        assert!(ln(-1.0).is_nan());
        assert!(ln(f64::NAN).is_nan());
        assert!(close(ln(5e-324), (5e-324f64).ln()));
    }

    #[test]
    fn slice_helpers_match_the_scalar_forms() {
        for len in [1usize, 7, 8, 9, 25, 37] {
            let e: Vec<f64> = (0..len).map(|i| (i as f64 * 0.731).sin() * 9.0).collect();
            let mut q = vec![0.0; len];
            softmax_neg_into(&e, &mut q);
            let min = e.iter().copied().fold(f64::INFINITY, f64::min);
            let z: f64 = e.iter().map(|x| (-(x - min)).exp()).sum();
            for (qi, x) in q.iter().zip(&e) {
                let want = (-(x - min)).exp() / z;
                assert!(
                    (qi - want).abs() <= 1e-15 * want.max(1e-300) + 1e-17,
                    "{len}: {qi} vs {want}"
                );
            }
            assert!((q.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        }
        // All +∞ → uniform; a NaN energy makes the sum NaN → uniform as well.
        let mut q = vec![0.0; 3];
        softmax_neg_into(&[f64::INFINITY; 3], &mut q);
        assert_eq!(q, vec![1.0 / 3.0; 3]);
        softmax_neg_into(&[f64::NAN, 0.0, 1.0], &mut q);
        assert_eq!(q, vec![1.0 / 3.0; 3]);
        // One +∞ label gets probability 0, the rest share.
        softmax_neg_into(&[f64::INFINITY, 0.0, 0.0], &mut q);
        assert_eq!(q, vec![0.0, 0.5, 0.5]);
    }

    #[test]
    fn kl_from_logs_matches_kl_from_probabilities() {
        for len in [1usize, 8, 25, 30] {
            let e: Vec<f64> = (0..len).map(|i| (i as f64 * 1.37).cos() * 6.0).collect();
            let e2: Vec<f64> = e.iter().map(|x| x * 0.9 + 0.3).collect();
            let (mut q, mut q2) = (vec![0.0; len], vec![0.0; len]);
            let (mut l, mut l2) = (vec![0.0; len], vec![0.0; len]);
            softmax_neg_with_logs_into(&e, &mut q, &mut l);
            softmax_neg_with_logs_into(&e2, &mut q2, &mut l2);
            let mut plain = vec![0.0; len];
            let c = softmax_neg_into(&e, &mut plain).unwrap();
            assert_eq!(plain, q);
            assert!((l[0] - (c - e[0])).abs() < 1e-15);
            for (a, b) in l.iter().zip(&q) {
                assert!((a - b.ln()).abs() < 1e-13, "{a} vs ln {b}");
            }
            let mut l3 = vec![0.0; len];
            ln_into(&q, &mut l3);
            for (a, b) in l3.iter().zip(&l) {
                assert!((a - b).abs() < 1e-13);
            }
            let via_q: f64 = q2.iter().zip(&q).map(|(n, o)| n * (n / o).ln()).sum();
            let via_logs = kl_terms_from_logs(&q2, &l2, &l);
            assert!((via_logs - via_q).abs() < 1e-13, "{via_logs} vs {via_q}");
        }
        // Zero new probability contributes nothing, even against ln 0 = −∞.
        assert_eq!(
            kl_terms_from_logs(&[0.0, 1.0], &[f64::NEG_INFINITY, 0.0], &[0.0, 0.0]),
            0.0
        );
        let floor = kl_terms_from_logs(&[1.0], &[0.0], &[f64::NEG_INFINITY]);
        assert!((floor - 690.775_527_898_213_7).abs() < 1e-9);
    }
}
