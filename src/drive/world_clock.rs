//! Simulated time kept on a wall clock: [`WorldPacer`] decides, from the wall time it is
//! given, how many 1 ms ticks the `sim://` world steps now. Contract: the world never skips
//! time and never runs ahead of the wall clock; after a stall (the process stopped, a loaded
//! machine) it catches up in bursts of at most [`CATCH_UP_BURST`] ticks, so the driver looks
//! at its stop flag between bursts, and it reports each stall longer than [`STALL_REPORT`]
//! once. While it catches up it runs at most [`CATCH_UP_LEAD`] ahead of the time its
//! follower (the station core, which polls the simulated mocap and streams setpoints) has
//! looked at it ([`WorldPacer::advance_followed`]), so the core sees the caught-up second
//! frame by frame rather than one jump longer than its tracking-stale limit; in step with
//! the wall clock the follower never holds the world back (a slow core stays visible).
//! Pure: no clock reads, so catching up is tested in virtual time.

use std::time::Duration;

/// Ticks the real-time world steps between two looks at the stop flag while catching up.
pub const CATCH_UP_BURST: u32 = 200;
/// A world this far behind the wall clock is reported as a stall.
pub const STALL_REPORT: Duration = Duration::from_millis(200);
/// While catching up, the world runs at most this far ahead of its follower.
pub const CATCH_UP_LEAD: Duration = Duration::from_millis(20);

/// Keeps simulated time on a wall clock in 1 ms ticks: how many ticks to step now, and
/// whether a stall began. Pure (the wall time is an argument), so catching up after a stall
/// is tested in virtual time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WorldPacer {
    simulated: Duration,
    stalled: bool,
}

/// What [`WorldPacer::advance`] decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaceStep {
    /// 1 ms ticks to step now (at most [`CATCH_UP_BURST`]).
    pub ticks: u32,
    /// `Some(behind)` when the world just fell more than [`STALL_REPORT`] behind (once per
    /// stall).
    pub stall_began: Option<Duration>,
    /// True when the world is level with the wall clock after these ticks.
    pub caught_up: bool,
}

impl WorldPacer {
    /// One tick of the simulated world.
    pub const TICK: Duration = Duration::from_millis(1);

    /// Simulated time so far.
    pub fn simulated(&self) -> Duration {
        self.simulated
    }

    /// The ticks due at wall time `wall` (since the world started); the caller steps them.
    /// Never skips time: after a stall the world catches up in bursts.
    pub fn advance(&mut self, wall: Duration) -> PaceStep {
        self.advance_followed(wall, Duration::MAX)
    }

    /// [`Self::advance`], and while catching up after a stall the world stays within
    /// [`CATCH_UP_LEAD`] of `followed` (the simulated time the follower has looked at so
    /// far); `ticks` may then be 0 with `caught_up` false (wait for the follower).
    pub fn advance_followed(&mut self, wall: Duration, followed: Duration) -> PaceStep {
        let behind = wall.saturating_sub(self.simulated);
        let stall_began = (behind > STALL_REPORT && !self.stalled).then_some(behind);
        // A stall lasts until the world is level with the wall clock again.
        let catching_up = self.stalled || behind > STALL_REPORT;
        let mut due = behind;
        if catching_up {
            let room = followed
                .saturating_add(CATCH_UP_LEAD)
                .saturating_sub(self.simulated);
            due = due.min(room);
        }
        let due = due.as_millis() / Self::TICK.as_millis();
        let ticks = u32::try_from(due).unwrap_or(u32::MAX).min(CATCH_UP_BURST);
        self.simulated += Self::TICK * ticks;
        let level = wall.saturating_sub(self.simulated) < Self::TICK;
        self.stalled = catching_up && !level;
        PaceStep {
            ticks,
            stall_began,
            caught_up: ticks < CATCH_UP_BURST && level,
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
    fn the_world_follows_the_wall_clock_tick_by_tick() {
        let mut pacer = WorldPacer::default();
        for wall in 0..1000 {
            let step = pacer.advance(ms(wall) + Duration::from_micros(300));
            assert!(step.ticks <= 1 && step.caught_up && step.stall_began.is_none());
            assert_eq!(pacer.simulated(), ms(wall));
        }
    }

    #[test]
    fn after_a_one_second_stall_it_catches_up_in_bursts_and_reports_once() {
        let mut pacer = WorldPacer::default();
        for wall in 0..=500 {
            pacer.advance(ms(wall));
        }
        // The process stops for 1 s; then the driver loops, each loop taking 0.1 ms.
        let mut wall = ms(1500);
        let mut reports = Vec::new();
        let mut loops = 0;
        loop {
            let step = pacer.advance(wall);
            reports.extend(step.stall_began);
            loops += 1;
            assert!(pacer.simulated() <= wall, "never ahead of the wall clock");
            if step.caught_up {
                break;
            }
            wall += Duration::from_micros(100);
        }
        assert_eq!(reports, vec![ms(1000)], "one report for the stall");
        assert_eq!(loops, 6, "1000 ticks in bursts of {CATCH_UP_BURST}");
        assert!(wall - pacer.simulated() < WorldPacer::TICK, "level again");
        // Level again: a later stall is reported again.
        let later = pacer.advance(wall + ms(300));
        assert!(later.stall_began.is_some());
    }

    #[test]
    fn while_catching_up_the_world_waits_for_its_follower() {
        let mut pacer = WorldPacer::default();
        for wall in 0..=500 {
            pacer.advance_followed(ms(wall), ms(wall));
        }
        // A 1 s stall; the follower looks at the world only every other loop.
        let mut wall = ms(1500);
        let mut followed = pacer.simulated();
        let mut reports = 0;
        for loops in 0.. {
            let step = pacer.advance_followed(wall, followed);
            reports += usize::from(step.stall_began.is_some());
            assert!(
                pacer.simulated() <= followed + CATCH_UP_LEAD,
                "{:?} ahead of {followed:?}",
                pacer.simulated()
            );
            if step.caught_up {
                break;
            }
            if loops % 2 == 1 {
                followed = pacer.simulated();
            }
            wall += Duration::from_micros(100);
            assert!(loops < 1000, "never caught up");
        }
        assert_eq!(reports, 1);
        assert!(wall - pacer.simulated() < WorldPacer::TICK, "level again");
        // In step with the wall clock a follower that lags does not hold the world back.
        for k in 1..=100 {
            let step = pacer.advance_followed(wall + ms(k), followed);
            assert!(step.caught_up, "at {k} ms");
        }
        assert!(wall + ms(100) - pacer.simulated() < WorldPacer::TICK);
    }

    #[test]
    fn an_absurd_wall_time_neither_overflows_nor_skips() {
        let mut pacer = WorldPacer::default();
        let step = pacer.advance(Duration::MAX);
        assert_eq!(step.ticks, CATCH_UP_BURST);
        assert_eq!(pacer.simulated(), WorldPacer::TICK * CATCH_UP_BURST);
    }
}
