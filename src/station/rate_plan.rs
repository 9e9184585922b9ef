//! How one radio's packet budget is shared between full-state setpoints and packed poses.
//!
//! Contract:
//! - A radio with N drones needs `N·setpoint_hz` unicast setpoints plus `⌈N/2⌉·pose_hz`
//!   packed-pose broadcasts (two poses per packet) per second. Streaming may use
//!   [`STREAMING_SHARE`] of the budget; the rest is left for flight commands and the
//!   token bucket's jitter.
//! - When the requested rates fit, they are granted as they are.
//! - Past that, the class named by [`YieldFirst`] yields first, down to its floor; then the
//!   other class yields, down to its own floor. When even both floors do not fit, both
//!   rates are the floors scaled down by the same factor until they fit, and
//!   [`RatePlan::floors_met`] is false (`flockd check` reports it as an error).
//! - A floor above the requested rate is the requested rate (a floor never raises a rate).
//! - Pure: a function of its arguments.

use serde::{Deserialize, Serialize};

/// Fraction of a radio's budget that streaming (setpoints + poses) may use.
pub const STREAMING_SHARE: f64 = 0.95;

/// Which rate gives way first when a radio cannot carry both in full.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum YieldFirst {
    /// Poses slow down first (setpoints keep their rate while the pose floor holds).
    Poses,
    /// Setpoints slow down first (poses keep their rate while the setpoint floor holds).
    Setpoints,
}

impl YieldFirst {
    /// The config value (`poses`, `setpoints`).
    pub fn name(self) -> &'static str {
        match self {
            YieldFirst::Poses => "poses",
            YieldFirst::Setpoints => "setpoints",
        }
    }
}

/// Rates per drone, Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StreamRates {
    pub setpoint_hz: f64,
    pub pose_hz: f64,
}

/// The degradation policy: which rate yields first and the floors of both, Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RatePolicy {
    pub yield_first: YieldFirst,
    pub min_setpoint_hz: f64,
    pub min_pose_hz: f64,
}

/// The rates one radio grants each of its drones.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RatePlan {
    pub drones: usize,
    /// Setpoints per drone per second.
    pub setpoint_hz: f64,
    /// Poses per drone per second.
    pub pose_hz: f64,
    /// Streaming packets per second at these rates.
    pub packets_per_s: f64,
    /// False when even both floors do not fit in the streaming share of the budget.
    pub floors_met: bool,
}

impl RatePlan {
    /// Whether every drone gets the requested rates.
    pub fn is_full(&self, requested: StreamRates) -> bool {
        self.setpoint_hz >= requested.setpoint_hz && self.pose_hz >= requested.pose_hz
    }
}

/// Streaming packets per second of `drones` drones at `rates`.
pub fn packets_per_s(drones: usize, rates: StreamRates) -> f64 {
    drones as f64 * rates.setpoint_hz + drones.div_ceil(2) as f64 * rates.pose_hz
}

/// The rates a radio with `drones` drones and `budget_per_s` packets/s grants. See the
/// module docs.
pub fn plan_rates(
    drones: usize,
    budget_per_s: f64,
    requested: StreamRates,
    policy: &RatePolicy,
) -> RatePlan {
    let usable = budget_per_s.max(0.0) * STREAMING_SHARE;
    // Packets per second per Hz of each class.
    let setpoint_weight = drones as f64;
    let pose_weight = drones.div_ceil(2) as f64;
    let min_setpoint = policy.min_setpoint_hz.min(requested.setpoint_hz).max(0.0);
    let min_pose = policy.min_pose_hz.min(requested.pose_hz).max(0.0);
    let plan = |setpoint_hz: f64, pose_hz: f64, floors_met: bool| RatePlan {
        drones,
        setpoint_hz,
        pose_hz,
        packets_per_s: setpoint_weight * setpoint_hz + pose_weight * pose_hz,
        floors_met,
    };
    if drones == 0 || packets_per_s(drones, requested) <= usable {
        return plan(requested.setpoint_hz, requested.pose_hz, true);
    }
    // (rate, weight, floor) of the class that yields first, then of the other one.
    let (first, second) = match policy.yield_first {
        YieldFirst::Poses => (
            (requested.pose_hz, pose_weight, min_pose),
            (requested.setpoint_hz, setpoint_weight, min_setpoint),
        ),
        YieldFirst::Setpoints => (
            (requested.setpoint_hz, setpoint_weight, min_setpoint),
            (requested.pose_hz, pose_weight, min_pose),
        ),
    };
    let first_hz = ((usable - second.1 * second.0) / first.1).clamp(first.2, first.0);
    let second_hz = ((usable - first.1 * first_hz) / second.1).min(second.0);
    // The floor test tolerates rounding: a second rate that is its floor up to float error
    // (the budget exactly used up) meets it.
    let (first_hz, second_hz, floors_met) = if second_hz >= second.2 * (1.0 - 1e-12) - 1e-12 {
        (first_hz, second_hz, true)
    } else {
        let floors = first.1 * first.2 + second.1 * second.2;
        let scale = if floors > 0.0 { usable / floors } else { 0.0 };
        (first.2 * scale, second.2 * scale, false)
    };
    match policy.yield_first {
        YieldFirst::Poses => plan(second_hz, first_hz, floors_met),
        YieldFirst::Setpoints => plan(first_hz, second_hz, floors_met),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const REQUESTED: StreamRates = StreamRates {
        setpoint_hz: 50.0,
        pose_hz: 100.0,
    };

    fn policy(yield_first: YieldFirst) -> RatePolicy {
        RatePolicy {
            yield_first,
            min_setpoint_hz: 20.0,
            min_pose_hz: 30.0,
        }
    }

    #[test]
    fn twelve_drones_get_the_full_rates() {
        let p = plan_rates(12, 1300.0, REQUESTED, &policy(YieldFirst::Poses));
        assert!(p.is_full(REQUESTED) && p.floors_met);
        assert_eq!(p.packets_per_s, 1200.0);
        let p = plan_rates(13, 1300.0, REQUESTED, &policy(YieldFirst::Poses));
        assert!(!p.is_full(REQUESTED));
        assert_eq!(p.setpoint_hz, 50.0);
        assert!(p.packets_per_s <= 1300.0 * STREAMING_SHARE + 1e-9);
    }

    #[test]
    fn the_chosen_rate_yields_first_down_to_its_floor() {
        let p = plan_rates(24, 1300.0, REQUESTED, &policy(YieldFirst::Poses));
        assert!(p.floors_met);
        assert_eq!(p.pose_hz, 30.0);
        assert!(p.setpoint_hz < 50.0 && p.setpoint_hz >= 20.0, "{p:?}");
        assert!((p.packets_per_s - 1300.0 * STREAMING_SHARE).abs() < 1e-6);

        let p = plan_rates(16, 1300.0, REQUESTED, &policy(YieldFirst::Setpoints));
        assert!(p.floors_met);
        assert_eq!(p.pose_hz, 100.0);
        assert!(p.setpoint_hz < 50.0 && p.setpoint_hz >= 20.0, "{p:?}");
    }

    #[test]
    fn floors_that_do_not_fit_are_scaled_and_flagged() {
        let p = plan_rates(60, 1300.0, REQUESTED, &policy(YieldFirst::Poses));
        assert!(!p.floors_met);
        assert!((p.packets_per_s - 1300.0 * STREAMING_SHARE).abs() < 1e-6);
        assert!((p.pose_hz / p.setpoint_hz - 30.0 / 20.0).abs() < 1e-9);
    }

    #[test]
    fn a_floor_met_up_to_rounding_is_met() {
        // 46 drones at 5 Hz + 23 pose pairs: the pose rate that uses the budget up leaves
        // exactly the 5 Hz floor, which float rounding must not turn into a miss.
        let policy = RatePolicy {
            yield_first: YieldFirst::Poses,
            min_setpoint_hz: 5.0,
            min_pose_hz: 30.0,
        };
        let requested = StreamRates {
            setpoint_hz: 5.0,
            pose_hz: 100.0,
        };
        for n in 30..=60 {
            let p = plan_rates(n, 1300.0, requested, &policy);
            let fits = n as f64 * 5.0 + n.div_ceil(2) as f64 * 30.0 <= 1235.0;
            assert_eq!(p.floors_met, fits, "{n} drones: {p:?}");
        }
    }

    #[test]
    fn a_floor_never_raises_a_rate() {
        let low = StreamRates {
            setpoint_hz: 10.0,
            pose_hz: 10.0,
        };
        let p = plan_rates(4, 1300.0, low, &policy(YieldFirst::Poses));
        assert_eq!((p.setpoint_hz, p.pose_hz), (10.0, 10.0));
    }
}
