//! How promptly a real-time flight loop turns mocap into setpoints, measured in flight.
//!
//! Two figures, both from wall-clock times the driver passes in (this module reads no
//! clock):
//!
//! - **frame → setpoint**: for every mocap frame received while setpoints stream (within
//!   [`STREAMING_WINDOW`] of the last one: not during connect, takeoff or landing, which
//!   stream none), the time from its reception (`MocapFrame::received_at`) to the end of
//!   the first step after it that queued a full-state setpoint (handed to the
//!   transports). A planner solving inside the step holds every frame that arrives
//!   meanwhile.
//! - **setpoint jitter**: for every drone, how far each interval between two of its
//!   setpoints is from the interval its radio grants (`|Δt − 1/rate|`).
//!
//! Samples go into fixed histograms (0.05 ms bins up to 2 s, the rest counted in the last
//! bin), so memory does not grow with the flight; percentiles are read from them.

use std::time::Duration;

use serde::{Deserialize, Serialize};

/// A frame received longer than this after the last setpoint is not timed.
pub const STREAMING_WINDOW: Duration = Duration::from_secs(1);
/// Histogram bin width, s.
const BIN_S: f64 = 50e-6;
/// Bins (2 s).
const BINS: usize = 40_000;

/// A histogram of durations (see the module docs).
#[derive(Debug, Clone)]
struct Histogram {
    counts: Vec<u64>,
    total: u64,
    max_s: f64,
}

impl Histogram {
    fn new() -> Self {
        Self {
            counts: vec![0; BINS],
            total: 0,
            max_s: 0.0,
        }
    }

    fn add(&mut self, s: f64) {
        let s = s.max(0.0);
        let bin = ((s / BIN_S) as usize).min(BINS - 1);
        self.counts[bin] += 1;
        self.total += 1;
        self.max_s = self.max_s.max(s);
    }

    /// Upper edge of the bin holding quantile `q` (0..1), ms; `None` without samples.
    fn quantile_ms(&self, q: f64) -> Option<f64> {
        if self.total == 0 {
            return None;
        }
        let rank = ((q * self.total as f64).ceil() as u64).clamp(1, self.total);
        let mut seen = 0;
        for (i, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Some(((i + 1) as f64 * BIN_S).min(self.max_s) * 1e3);
            }
        }
        Some(self.max_s * 1e3)
    }
}

/// Percentiles of one measured figure, ms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    pub samples: u64,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

/// What [`LoopTiming`] measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LoopTimingSummary {
    pub frame_to_setpoint: Option<Percentiles>,
    pub setpoint_jitter: Option<Percentiles>,
}

impl std::fmt::Display for LoopTimingSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let show = |f: &mut std::fmt::Formatter<'_>, name: &str, p: &Option<Percentiles>| match p {
            Some(p) => write!(
                f,
                "{name} p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms ({} samples)",
                p.p50_ms, p.p99_ms, p.max_ms, p.samples
            ),
            None => write!(f, "{name}: no samples"),
        };
        show(f, "mocap frame → setpoint queued", &self.frame_to_setpoint)?;
        f.write_str("; ")?;
        show(f, "setpoint jitter", &self.setpoint_jitter)
    }
}

/// The collector (see the module docs).
#[derive(Debug, Clone)]
pub struct LoopTiming {
    frame_to_setpoint: Histogram,
    jitter: Histogram,
    /// Reception times of frames not yet followed by a setpoint.
    waiting: Vec<Duration>,
    /// Per drone: when its last setpoint was queued, and the interval its radio grants.
    last_setpoint: Vec<Option<Duration>>,
    nominal: Vec<Duration>,
    /// When any setpoint was last queued.
    last_any: Option<Duration>,
}

impl LoopTiming {
    /// `nominal[d]`: drone `d`'s setpoint interval.
    pub fn new(nominal: Vec<Duration>) -> Self {
        Self {
            frame_to_setpoint: Histogram::new(),
            jitter: Histogram::new(),
            waiting: Vec::new(),
            last_setpoint: vec![None; nominal.len()],
            nominal,
            last_any: None,
        }
    }

    /// Frames received at these times enter the next step (those outside streaming are
    /// not timed, see the module docs).
    pub fn frames(&mut self, received_at: impl IntoIterator<Item = Duration>) {
        let Some(last) = self.last_any else { return };
        self.waiting.extend(
            received_at
                .into_iter()
                .filter(|r| r.saturating_sub(last) <= STREAMING_WINDOW),
        );
    }

    /// A step that ended at `at` queued setpoints for `drones`. Each interval of a drone
    /// that had no setpoint for more than four intervals (before it flew, a gap in
    /// streaming) starts a new series instead of counting as jitter.
    pub fn setpoints(&mut self, at: Duration, drones: impl IntoIterator<Item = usize>) {
        let mut any = false;
        for d in drones {
            any = true;
            let Some(nominal) = self.nominal.get(d).copied() else {
                continue;
            };
            if let Some(last) = self.last_setpoint[d] {
                let dt = at.saturating_sub(last);
                if dt <= nominal * 4 {
                    self.jitter
                        .add((dt.as_secs_f64() - nominal.as_secs_f64()).abs());
                }
            }
            self.last_setpoint[d] = Some(at);
        }
        if any {
            self.last_any = Some(at);
            for r in self.waiting.drain(..) {
                self.frame_to_setpoint
                    .add(at.saturating_sub(r).as_secs_f64());
            }
        }
    }

    pub fn summary(&self) -> LoopTimingSummary {
        let p = |h: &Histogram| {
            Some(Percentiles {
                samples: h.total,
                p50_ms: h.quantile_ms(0.5)?,
                p99_ms: h.quantile_ms(0.99)?,
                max_ms: h.max_s * 1e3,
            })
        };
        LoopTimingSummary {
            frame_to_setpoint: p(&self.frame_to_setpoint),
            setpoint_jitter: p(&self.jitter),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    #[test]
    fn frames_wait_for_the_next_setpoint() {
        let mut t = LoopTiming::new(vec![ms(20)]);
        t.frames([ms(0)]);
        t.setpoints(ms(0), [0]);
        assert_eq!(
            t.summary().frame_to_setpoint,
            None,
            "no frame before streaming"
        );
        t.frames([ms(0), ms(10)]);
        t.setpoints(ms(5), []);
        t.setpoints(ms(30), [0]);
        let f = t.summary().frame_to_setpoint.unwrap();
        assert_eq!(f.samples, 2);
        assert!((f.max_ms - 30.0).abs() < 1e-9, "{f:?}");
        assert!((f.p50_ms - 20.0).abs() < 0.051, "{f:?}");
    }

    #[test]
    fn frames_outside_streaming_are_not_timed() {
        let mut t = LoopTiming::new(vec![ms(20)]);
        t.setpoints(ms(0), [0]);
        t.frames([ms(3_000)]);
        t.setpoints(ms(3_010), [0]);
        assert_eq!(t.summary().frame_to_setpoint, None);
    }

    #[test]
    fn jitter_is_the_distance_from_the_granted_interval() {
        let mut t = LoopTiming::new(vec![ms(20)]);
        for at in [0, 20, 41, 60, 500, 520] {
            t.setpoints(ms(at), [0]);
        }
        let j = t.summary().setpoint_jitter.unwrap();
        // 20, 21, 19 and (after the gap) 20 ms: |Δ| = 0, 1, 1, 0 ms.
        assert_eq!(j.samples, 4);
        assert!((j.max_ms - 1.0).abs() < 1e-9, "{j:?}");
        assert!(j.p50_ms <= 0.051, "{j:?}");
    }

    #[test]
    fn no_samples_say_so() {
        let t = LoopTiming::new(vec![ms(20)]);
        assert_eq!(t.summary().frame_to_setpoint, None);
        assert!(t.summary().to_string().contains("no samples"));
    }
}
