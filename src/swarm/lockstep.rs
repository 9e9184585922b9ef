//! Lock-step simulated time across stations in different processes: when a station may
//! step its simulated world on.
//!
//! Several `flockd sim` processes that fly one swarm (each a station with its own
//! simulated drones, joined by a real bus such as Zenoh) keep one simulated clock this
//! way: after each step a station announces the simulated time it has finished, and it
//! steps again only when every peer it waits for has finished that time too. Messages of
//! one sender arrive in their sending order and a station announces a time after
//! publishing that step's messages, so when it may step on it has received everything its
//! peers sent up to that time. A peer may already be a step further and its next messages
//! under way; the bus stamps each message with the last time its sender had announced when
//! it arrived ([`LockstepBoard::finished_by`]) and delivers it only once the receiver has
//! passed that time. So a station sees another's step-`t` messages in its step after `t`,
//! never earlier or later, whatever the machine's load, and the flight does not depend on
//! how fast each process runs.
//!
//! Contract of [`LockstepBoard`]:
//! - the peers waited for are the stations the config expects (`[swarm] stations`, less
//!   this one) and any other station that announced a time; a station that left (its
//!   process ended or vanished) is never waited for again, even if it comes back;
//! - [`LockstepBoard::missing_at_start`]: expected peers not yet present, the first step
//!   waits for them;
//! - [`LockstepBoard::holding`]: the peers a station at simulated time `t` still waits
//!   for (present or expected, not gone, and not yet at `t`).
//!
//! Pure: the caller feeds what its bus heard; no clock, no I/O.

use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

/// Who has finished which simulated time. See the module docs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LockstepBoard {
    own: String,
    expected: BTreeSet<String>,
    present: BTreeSet<String>,
    gone: BTreeSet<String>,
    finished: BTreeMap<String, Duration>,
}

impl LockstepBoard {
    /// Station `own`, which expects the stations `expected` (its own name among them or
    /// not).
    pub fn new(own: &str, expected: &[String]) -> Self {
        Self {
            own: own.to_string(),
            expected: expected
                .iter()
                .filter(|s| s.as_str() != own)
                .cloned()
                .collect(),
            ..Self::default()
        }
    }

    /// Also expect the stations `stations` (this one's name among them or not).
    pub fn expect(&mut self, stations: &[String]) {
        let own = self.own.clone();
        self.expected
            .extend(stations.iter().filter(|s| **s != own).cloned());
    }

    /// Station `station` is on the bus.
    pub fn joined(&mut self, station: &str) {
        if station != self.own {
            self.present.insert(station.to_string());
        }
    }

    /// Station `station` left the bus: never waited for again.
    pub fn left(&mut self, station: &str) {
        if station != self.own {
            self.present.remove(station);
            self.gone.insert(station.to_string());
        }
    }

    /// Station `station` has finished simulated time `t` (announcements may repeat or
    /// arrive late; the latest time counts).
    pub fn finished(&mut self, station: &str, t: Duration) {
        if station == self.own || self.gone.contains(station) {
            return;
        }
        let entry = self.finished.entry(station.to_string()).or_default();
        *entry = (*entry).max(t);
    }

    /// The latest simulated time `station` announced it has finished, if any.
    pub fn finished_by(&self, station: &str) -> Option<Duration> {
        self.finished.get(station).copied()
    }

    /// Expected peers that have not joined yet (and have not left).
    pub fn missing_at_start(&self) -> Vec<String> {
        self.expected
            .iter()
            .filter(|s| !self.present.contains(*s) && !self.gone.contains(*s))
            .cloned()
            .collect()
    }

    /// The peers a station that has finished simulated time `t` still waits for before
    /// its next step.
    pub fn holding(&self, t: Duration) -> Vec<String> {
        self.expected
            .iter()
            .chain(self.finished.keys())
            .collect::<BTreeSet<_>>()
            .into_iter()
            .filter(|s| !self.gone.contains(*s))
            .filter(|s| self.finished.get(*s).is_none_or(|reached| *reached < t))
            .cloned()
            .collect()
    }

    /// Stop waiting for `station` (it stalled too long): treated as gone.
    pub fn give_up_on(&mut self, station: &str) {
        self.left(station);
    }

    /// Stations that left (or were given up on), in name order.
    pub fn gone(&self) -> impl Iterator<Item = &str> {
        self.gone.iter().map(String::as_str)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    fn board() -> LockstepBoard {
        LockstepBoard::new("b", &["a".into(), "b".into(), "c".into()])
    }

    #[test]
    fn the_first_step_waits_for_every_expected_peer() {
        let mut b = board();
        assert_eq!(b.missing_at_start(), vec!["a", "c"]);
        b.joined("a");
        b.joined("b");
        assert_eq!(b.missing_at_start(), vec!["c"]);
        b.joined("c");
        assert!(b.missing_at_start().is_empty());
    }

    #[test]
    fn a_station_steps_on_only_when_every_peer_finished_its_time() {
        let mut b = board();
        for s in ["a", "c"] {
            b.joined(s);
        }
        assert_eq!(b.holding(ms(1)), vec!["a", "c"]);
        b.finished("a", ms(1));
        assert_eq!(b.holding(ms(1)), vec!["c"]);
        b.finished("c", ms(3));
        assert!(b.holding(ms(1)).is_empty());
        assert_eq!(b.holding(ms(2)), vec!["a"]);
        // A late, older announcement does not move a peer back.
        b.finished("c", ms(2));
        assert!(b.holding(ms(3)) == vec!["a"]);
    }

    #[test]
    fn a_peer_that_left_is_never_waited_for_again() {
        let mut b = board();
        b.joined("a");
        b.joined("c");
        b.finished("a", ms(5));
        b.left("c");
        assert!(b.holding(ms(5)).is_empty());
        b.joined("c");
        b.finished("c", ms(1));
        assert!(
            b.holding(ms(5)).is_empty(),
            "c came back: still not waited for"
        );
        assert!(b.missing_at_start().is_empty());
        assert_eq!(b.gone().collect::<Vec<_>>(), vec!["c"]);
    }

    #[test]
    fn an_unexpected_station_that_announces_a_time_is_waited_for() {
        let mut b = LockstepBoard::new("b", &[]);
        assert!(b.holding(ms(1)).is_empty());
        b.joined("x");
        assert!(b.holding(ms(1)).is_empty(), "present but not in lock step");
        b.finished("x", ms(1));
        assert_eq!(b.holding(ms(2)), vec!["x"]);
        b.give_up_on("x");
        assert!(b.holding(ms(2)).is_empty());
    }

    #[test]
    fn its_own_announcements_and_presence_are_ignored() {
        let mut b = board();
        b.joined("b");
        b.finished("b", ms(9));
        b.left("b");
        assert_eq!(b.holding(ms(1)), vec!["a", "c"]);
        assert_eq!(b.gone().count(), 0);
    }
}
