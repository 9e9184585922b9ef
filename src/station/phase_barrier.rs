//! The swarm phase barrier: stations of one swarm take off, start flocking and land
//! together (pure).
//!
//! Contract: a station that is ready for the next swarm phase (`take_off`, `flock`,
//! `land`) publishes it as its `ready_for` and asks [`PhaseBarrier::open`] whether it may
//! enter it. The barrier opens when every other station is **satisfied**: ready for the
//! same phase, already in it or past it (flight order, `station::flight::SwarmPhase`), or
//! gone (its bus said it left, or it has been silent for `stale_after_s`: its drones land
//! by their own station's failsafes). A station expected by the config but never heard from
//! counts as not ready. Whatever the others say, the barrier opens `phase_timeout_s` after
//! this station started waiting for that phase, so a station that hangs cannot hold the
//! swarm on the ground or in the air. Landing and emergency stops that must not wait are
//! forwarded as commands instead (`station::core`).

use std::time::Duration;

use crate::station::flight::SwarmPhase;
use crate::station::remote::RemoteStation;

/// See the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseBarrier {
    timeout: Duration,
    stale_after: Duration,
    /// The phase waited for and since when.
    waiting: Option<(SwarmPhase, Duration)>,
}

/// Whether the barrier opened, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BarrierState {
    /// Every other station is satisfied.
    Open,
    /// Opened by the timeout; the stations still not ready.
    TimedOut(Vec<String>),
    /// Still waiting for these stations.
    Waiting(Vec<String>),
}

impl BarrierState {
    pub fn is_open(&self) -> bool {
        !matches!(self, BarrierState::Waiting(_))
    }
}

impl PhaseBarrier {
    pub fn new(timeout: Duration, stale_after: Duration) -> Self {
        Self {
            timeout,
            stale_after,
            waiting: None,
        }
    }

    /// Whether this station may enter `target` at `now`, the other stations as they are.
    /// The wait for `target` starts at the first call asking for it.
    pub fn open(
        &mut self,
        now: Duration,
        target: SwarmPhase,
        others: &[RemoteStation],
    ) -> BarrierState {
        let since = match self.waiting {
            Some((phase, since)) if phase == target => since,
            _ => {
                self.waiting = Some((target, now));
                now
            }
        };
        let not_ready: Vec<String> = others
            .iter()
            .filter(|s| !self.satisfied(s, target, now))
            .map(|s| s.name.clone())
            .collect();
        if not_ready.is_empty() {
            BarrierState::Open
        } else if now >= since.saturating_add(self.timeout) {
            BarrierState::TimedOut(not_ready)
        } else {
            BarrierState::Waiting(not_ready)
        }
    }

    fn satisfied(&self, station: &RemoteStation, target: SwarmPhase, now: Duration) -> bool {
        station.is_gone(now, self.stale_after)
            || station.ready_for == Some(target)
            || station.phase.is_some_and(|p| p >= target)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn station(name: &str, heard_ms: Option<u64>) -> RemoteStation {
        RemoteStation {
            name: name.into(),
            last_heard: heard_ms.map(Duration::from_millis),
            left: false,
            phase: Some(SwarmPhase::Ready),
            ready_for: None,
            drone_count: 2,
            airborne: 0,
            drones: Vec::new(),
        }
    }

    fn barrier() -> PhaseBarrier {
        PhaseBarrier::new(Duration::from_secs(10), Duration::from_millis(500))
    }

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    #[test]
    fn opens_when_every_live_station_is_ready_or_past_it() {
        let mut b = barrier();
        let mut others = vec![station("b", Some(1000)), station("c", Some(1000))];
        assert_eq!(
            b.open(ms(1000), SwarmPhase::TakeOff, &others),
            BarrierState::Waiting(vec!["b".into(), "c".into()])
        );
        others[0].ready_for = Some(SwarmPhase::TakeOff);
        assert_eq!(
            b.open(ms(1100), SwarmPhase::TakeOff, &others),
            BarrierState::Waiting(vec!["c".into()])
        );
        // c already took off (it saw everyone ready first): past the target counts.
        others[1].phase = Some(SwarmPhase::TakeOff);
        assert_eq!(
            b.open(ms(1200), SwarmPhase::TakeOff, &others),
            BarrierState::Open
        );
        // No other station: open at once (a station alone flies as before).
        assert_eq!(
            barrier().open(ms(0), SwarmPhase::Flock, &[]),
            BarrierState::Open
        );
    }

    #[test]
    fn a_silent_or_departed_station_is_dropped_from_the_barrier() {
        let mut b = barrier();
        let mut others = vec![station("b", Some(1000)), station("c", Some(1000))];
        others[0].ready_for = Some(SwarmPhase::Land);
        assert!(!b.open(ms(1400), SwarmPhase::Land, &others).is_open());
        // c silent for more than stale_after: gone.
        assert_eq!(
            b.open(ms(1501), SwarmPhase::Land, &others),
            BarrierState::Open
        );
        let mut b = barrier();
        others[1].last_heard = Some(ms(1500));
        others[1].left = true;
        assert_eq!(
            b.open(ms(1510), SwarmPhase::Land, &others),
            BarrierState::Open
        );
    }

    #[test]
    fn the_timeout_opens_the_barrier_for_stations_never_ready() {
        let mut b = barrier();
        // Expected by the config, never heard from.
        let others = vec![station("b", None)];
        assert!(!b.open(ms(0), SwarmPhase::TakeOff, &others).is_open());
        assert!(!b.open(ms(9_999), SwarmPhase::TakeOff, &others).is_open());
        assert_eq!(
            b.open(ms(10_000), SwarmPhase::TakeOff, &others),
            BarrierState::TimedOut(vec!["b".into()])
        );
        // A new target starts a new wait.
        assert!(!b.open(ms(10_001), SwarmPhase::Flock, &others).is_open());
    }
}
