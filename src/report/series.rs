//! A time series of bounded size for the report's figures.
//!
//! Contract ([`BoundedSeries`]): points are pushed in any order of time (the recording's
//! order); non-finite points are dropped. Time is cut into buckets of `bucket_s` seconds
//! (starting at [`FIRST_BUCKET_S`], finer than any recorded rate), and each bucket keeps its
//! lowest and its highest point, so peaks and dips survive. When more than `cap` buckets
//! exist, the bucket width doubles and neighbouring buckets merge: memory stays at most
//! `cap` buckets (two points each) whatever the length of the flight. [`BoundedSeries::points`]
//! returns the kept points in time order.

use std::collections::BTreeMap;

/// The initial bucket width, s (10 ms: one bucket per 100 Hz mocap frame).
pub const FIRST_BUCKET_S: f64 = 0.01;

/// The default number of buckets kept per series (at most twice as many points).
pub const DEFAULT_CAP: usize = 1500;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Bucket {
    lo: (f64, f64),
    hi: (f64, f64),
}

impl Bucket {
    fn merge(&mut self, other: &Bucket) {
        if other.lo.1 < self.lo.1 {
            self.lo = other.lo;
        }
        if other.hi.1 > self.hi.1 {
            self.hi = other.hi;
        }
    }
}

/// See the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundedSeries {
    bucket_s: f64,
    cap: usize,
    buckets: BTreeMap<i64, Bucket>,
    pushed: u64,
}

impl Default for BoundedSeries {
    fn default() -> Self {
        Self::with_cap(DEFAULT_CAP)
    }
}

impl BoundedSeries {
    /// A series that keeps at most `cap` buckets (at least 2).
    pub fn with_cap(cap: usize) -> Self {
        Self {
            bucket_s: FIRST_BUCKET_S,
            cap: cap.max(2),
            buckets: BTreeMap::new(),
            pushed: 0,
        }
    }

    fn index(&self, t: f64) -> i64 {
        // Saturating float-to-int conversion: absurd times land in the end buckets.
        (t / self.bucket_s).floor() as i64
    }

    /// Add the point (`t` s, `y`).
    pub fn push(&mut self, t: f64, y: f64) {
        if !t.is_finite() || !y.is_finite() {
            return;
        }
        self.pushed += 1;
        let i = self.index(t);
        let point = Bucket {
            lo: (t, y),
            hi: (t, y),
        };
        self.buckets
            .entry(i)
            .and_modify(|b| b.merge(&point))
            .or_insert(point);
        while self.buckets.len() > self.cap {
            self.coarsen();
        }
    }

    /// Double the bucket width, merging neighbours.
    fn coarsen(&mut self) {
        self.bucket_s *= 2.0;
        let old = std::mem::take(&mut self.buckets);
        for (i, b) in old {
            self.buckets
                .entry(i.div_euclid(2))
                .and_modify(|m| m.merge(&b))
                .or_insert(b);
        }
    }

    /// The kept points in time order (each bucket's low and high point).
    pub fn points(&self) -> Vec<(f64, f64)> {
        let mut out = Vec::with_capacity(2 * self.buckets.len());
        for b in self.buckets.values() {
            let (a, c) = if b.lo.0 <= b.hi.0 {
                (b.lo, b.hi)
            } else {
                (b.hi, b.lo)
            };
            out.push(a);
            if c != a {
                out.push(c);
            }
        }
        out
    }

    /// Finite points pushed so far (kept or merged).
    pub fn pushed(&self) -> u64 {
        self.pushed
    }

    pub fn is_empty(&self) -> bool {
        self.buckets.is_empty()
    }

    /// The current bucket width, s.
    pub fn bucket_s(&self) -> f64 {
        self.bucket_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_series_is_kept_whole() {
        let mut s = BoundedSeries::with_cap(100);
        for i in 0..50 {
            s.push(i as f64 * 0.1, i as f64);
        }
        let p = s.points();
        assert_eq!(p.len(), 50);
        assert_eq!(p[10], (1.0, 10.0));
        assert_eq!(s.pushed(), 50);
    }

    #[test]
    fn a_long_series_stays_bounded_and_keeps_its_extremes() {
        let mut s = BoundedSeries::with_cap(64);
        for i in 0..100_000 {
            let t = f64::from(i) * 0.01;
            let y = if i == 54_321 {
                9.0
            } else if i == 7_777 {
                -3.0
            } else {
                (t * 0.7).sin()
            };
            s.push(t, y);
        }
        let p = s.points();
        assert!(p.len() <= 128, "{} points", p.len());
        assert!(p.contains(&(54_321.0 * 0.01, 9.0)));
        assert!(p.contains(&(7_777.0 * 0.01, -3.0)));
        assert!(p.windows(2).all(|w| w[0].0 <= w[1].0));
        assert_eq!(s.pushed(), 100_000);
    }

    #[test]
    fn non_finite_points_are_dropped() {
        let mut s = BoundedSeries::default();
        s.push(f64::NAN, 1.0);
        s.push(1.0, f64::INFINITY);
        assert!(s.is_empty());
        s.push(1.0, 2.0);
        assert_eq!(s.points(), vec![(1.0, 2.0)]);
    }
}
