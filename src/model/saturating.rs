//! Floating-point numbers as durations and counts, saturating: the one place in the crate
//! where a floating-point number of seconds becomes a [`Duration`], and where a real
//! number becomes a count of steps, periods or slots.
//!
//! Contract: nothing here panics. [`saturating_count`] rounds to the nearest whole
//! number; NaN and negative numbers are 0, numbers beyond `u64::MAX` are `u64::MAX`.
//! [`saturating_secs`] never panics. Negative seconds and NaN are zero; more
//! seconds than a `Duration` holds (about 1.8e19 s) or +∞ are [`Duration::MAX`], which
//! every caller treats as "never". Values come from validated configs and flags (see
//! `config::ranges`), so the saturation is a last line of defence, not a feature.
//! A test of the crate refuses any other `Duration::from_secs_f64` in `src/`.

use std::time::Duration;

/// `secs` seconds as a `Duration`: NaN and negative are zero, too large is `Duration::MAX`.
pub fn saturating_secs(secs: f64) -> Duration {
    if secs.is_nan() || secs <= 0.0 {
        return Duration::ZERO;
    }
    Duration::try_from_secs_f64(secs).unwrap_or(Duration::MAX)
}

/// `millis` milliseconds as a `Duration`, saturating like [`saturating_secs`].
pub fn saturating_millis(millis: f64) -> Duration {
    saturating_secs(millis / 1000.0)
}

/// `x` rounded to the nearest whole number as a count: NaN and negative are 0, beyond
/// `u64::MAX` is `u64::MAX`.
pub fn saturating_count(x: f64) -> u64 {
    if x.is_nan() || x <= 0.0 {
        return 0;
    }
    // `as` saturates at u64::MAX; the guard above makes NaN and negatives explicit.
    x.round() as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extremes_saturate_instead_of_panicking() {
        assert_eq!(saturating_secs(f64::NAN), Duration::ZERO);
        assert_eq!(saturating_secs(-1e300), Duration::ZERO);
        assert_eq!(saturating_secs(-0.0), Duration::ZERO);
        assert_eq!(saturating_secs(1e-300), Duration::ZERO);
        assert_eq!(saturating_secs(1e20), Duration::MAX);
        assert_eq!(saturating_secs(1e300), Duration::MAX);
        assert_eq!(saturating_secs(f64::INFINITY), Duration::MAX);
        assert_eq!(saturating_secs(2.5), Duration::from_millis(2500));
        assert_eq!(saturating_millis(5.0), Duration::from_millis(5));
        assert_eq!(saturating_millis(f64::NAN), Duration::ZERO);
    }

    #[test]
    fn counts_round_and_saturate() {
        assert_eq!(saturating_count(2.5), 3);
        assert_eq!(saturating_count(2.4), 2);
        assert_eq!(saturating_count(f64::NAN), 0);
        assert_eq!(saturating_count(-7.0), 0);
        assert_eq!(saturating_count(1e300), u64::MAX);
        assert_eq!(saturating_count(f64::INFINITY), u64::MAX);
    }
}
