//! Onboard-trajectory mode (`[streaming] mode = "trajectory"`): each planning period every
//! drone gets its plan as high-level-commander commands instead of a stream of full-state
//! setpoints, and its firmware flies it at its own rate: one **linear go-to**
//! (`trajectory_command = "go_to"`, [`TrajectoryStreamer::plan_period`]) or one
//! **polynomial piece** written into its trajectory memory and started
//! (`trajectory_command = "polynomial"`, [`TrajectoryStreamer::plan_piece`], see
//! [`crate::station::onboard_piece`]).
//!
//! Contract (shaping and replicas, both commands; the rest of this list is the go-to):
//! - The safety layer applies to what is sent exactly as in streaming mode: at each planning
//!   instant `now` the drone's plan is run through the same [`SetpointShaper`] (limits,
//!   geofence braking, the separation constraints of `now`) at the streaming sample period
//!   `dt`, ahead of time, from its last shaped sample up to the first sample at or after
//!   `now + period` (`end`, at `p_end`). These samples are what the drone should fly; the
//!   station records them (see [`TrajectoryStreamer::sample_at`]) and plans the next period
//!   from the last one (`SetpointShaper::state_at`), as in streaming mode.
//! - The go-to starts where the drone's high-level commander is at `now` (`p_now`: the
//!   station's replica of the go-to it flies, [`OnboardGoTo`]; the first go-to starts at the
//!   first shaped sample) and is linear: the firmware flies the straight line at the
//!   constant velocity `(p_end − p_now)/(end − now)`, so it passes `p_end` at `end`. Its
//!   duration is [`GO_TO_OVERLAP`] times that span, so the motion stays continuous when the
//!   next go-to comes a little late; the target is the point the line reaches then. A
//!   target outside the geofence is pulled back along the line to the fence (duration
//!   shortened so the velocity is kept), and the velocity never exceeds `max_speed`.
//! - Why linear: a smooth go-to ends at rest, so chaining one per period either lags the plan
//!   or (matching the plan's position at the period end) feeds the firmware's leftover
//!   deceleration into the next go-to; the linear go-to depends only on the start position,
//!   which the station knows, so consecutive go-tos join without drift. Its price is a
//!   velocity step of `u·T` at each period boundary (the plan's acceleration times the
//!   period) and a position error of at most `|u|·T²/8` against the quadratic plan.
//! - A go-to the drone did not ack ([`TrajectoryStreamer::not_acked`]) is taken back from
//!   the replica: the drone keeps flying the previous one. The same holds for a piece
//!   whose write or start was not acked; its slot is then written whole next time.
//! - Pure: time is an argument.

use std::time::Duration;

use firmware_protocol::wire::memory::MemoryWrite;
use firmware_protocol::wire::{DefineTrajectory, StartTrajectory};

use crate::model::{DroneIndex, FullStateSetpoint, Vec3};
use crate::station::onboard_piece::{
    carry_on, fit_piece, slot_definitions, slot_start, slot_writes, MotionState, OnboardPiece,
    PIECE_PERIODS,
};
use crate::station::safety::{ClampReport, Limits};
use crate::station::separation::VelocityConstraint;
use crate::station::streamer::{PlanSegment, SetpointShaper, StreamerConfig};

/// A go-to's duration over the span to the period's last shaped sample.
pub const GO_TO_OVERLAP: f64 = 1.5;

/// The linear go-to a drone's high-level commander flies, as the station sent it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnboardGoTo {
    pub start: Duration,
    pub from: Vec3,
    pub to: Vec3,
    pub duration: Duration,
}

impl OnboardGoTo {
    /// Where the firmware's setpoint is at `now`: on the line, then held at the target.
    pub fn position_at(&self, now: Duration) -> Vec3 {
        let d = self.duration.as_secs_f64();
        if d <= 0.0 {
            return self.to;
        }
        let u = (now.saturating_sub(self.start).as_secs_f64() / d).min(1.0);
        self.from + (self.to - self.from) * u
    }

    /// The velocity of the line, m/s.
    pub fn velocity(&self) -> Vec3 {
        let d = self.duration.as_secs_f64();
        if d <= 0.0 {
            Vec3::zeros()
        } else {
            (self.to - self.from) / d
        }
    }
}

/// What a drone's high-level commander flies, as the station sent it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Onboard {
    GoTo(OnboardGoTo),
    Piece(OnboardPiece),
}

impl Onboard {
    /// The commander's setpoint state at `now`.
    pub fn state_at(&self, now: Duration) -> MotionState {
        match self {
            Onboard::GoTo(g) => MotionState {
                position: g.position_at(now),
                velocity: if now < g.start + g.duration {
                    g.velocity()
                } else {
                    Vec3::zeros()
                },
                acceleration: Vec3::zeros(),
            },
            Onboard::Piece(p) => p.state_at(now),
        }
    }
}

/// One drone's polynomial piece for the coming period and the packets that put it onboard,
/// in sending order: `defines`, `writes`, then `start`.
#[derive(Debug, Clone, PartialEq)]
pub struct PiecePlan {
    pub piece: OnboardPiece,
    pub defines: Vec<DefineTrajectory>,
    pub writes: Vec<MemoryWrite>,
    pub start: StartTrajectory,
    /// The shaped sample the piece passes at the end of the period.
    pub end: Duration,
    pub clamped: ClampReport,
}

/// One drone's go-to for the coming period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoToPlan {
    pub go_to: OnboardGoTo,
    /// The shaped sample the go-to passes at the end of the period.
    pub end: Duration,
    /// Whether any shaped sample or the go-to itself was clamped (limits, fence,
    /// separation).
    pub clamped: ClampReport,
}

#[derive(Debug, Clone, Default)]
struct DroneTrajectory {
    /// The go-to or piece the drone flies (acked or not yet reported).
    onboard: Option<Onboard>,
    /// The one before, restored when the latest is not acked.
    previous: Option<Onboard>,
    /// Both trajectory ids defined on the drone.
    defined: bool,
    /// Which memory slots hold a whole piece of the current duration and yaw.
    slot_whole: [bool; 2],
    /// Shaped samples of the current period, oldest first.
    samples: Vec<(Duration, FullStateSetpoint, ClampReport)>,
}

/// Go-tos from plans, per drone. See the module docs.
#[derive(Debug, Clone, Default)]
pub struct TrajectoryStreamer {
    drones: Vec<DroneTrajectory>,
}

/// Every flag raised in `report` raised in `into` too.
fn merge(into: &mut ClampReport, report: &ClampReport) {
    into.position |= report.position;
    into.speed |= report.speed;
    into.acceleration |= report.acceleration;
    into.not_finite |= report.not_finite;
    into.reshaped |= report.reshaped;
    into.separation |= report.separation;
}

/// `to` pulled back along the line from `from` so it stays inside the fence; returns the
/// share of the segment kept (1 when it was inside). `from` must be inside.
fn keep_inside(limits: &Limits, from: &Vec3, to: &Vec3) -> f64 {
    let mut share: f64 = 1.0;
    for i in 0..3 {
        let delta = to[i] - from[i];
        if to[i] > limits.geofence_max[i] && delta > 0.0 {
            share = share.min(((limits.geofence_max[i] - from[i]) / delta).max(0.0));
        }
        if to[i] < limits.geofence_min[i] && delta < 0.0 {
            share = share.min(((limits.geofence_min[i] - from[i]) / delta).max(0.0));
        }
    }
    share
}

impl TrajectoryStreamer {
    pub fn new(drones: usize) -> Self {
        Self {
            drones: vec![DroneTrajectory::default(); drones],
        }
    }

    /// The go-to or piece `drone` flies now (the replica).
    pub fn onboard(&self, drone: DroneIndex) -> Option<Onboard> {
        self.drones.get(drone.0).and_then(|d| d.onboard)
    }

    /// Forget the drone's go-tos and samples (it left flocking).
    pub fn clear(&mut self, drone: DroneIndex) {
        if let Some(d) = self.drones.get_mut(drone.0) {
            *d = DroneTrajectory::default();
        }
    }

    /// The latest go-to, or a write or the start of the latest piece, got no ack: the drone
    /// still flies the one before (a piece's slot is written whole next time). Once per
    /// command: a second report for the same one changes nothing.
    pub fn not_acked(&mut self, drone: DroneIndex) {
        if let Some(d) = self.drones.get_mut(drone.0) {
            let Some(latest) = d.onboard else {
                return;
            };
            if let Onboard::Piece(p) = latest {
                if let Some(whole) = d.slot_whole.get_mut(usize::from(p.slot)) {
                    *whole = false;
                }
                // Defines are cheap; send them again with the next piece.
                d.defined = false;
            }
            if d.previous.is_some() || matches!(latest, Onboard::GoTo(_)) {
                d.onboard = d.previous.take();
            }
        }
    }

    /// The latest shaped sample at or before `now` (what the drone should be flying), if
    /// the current period has one.
    pub fn sample_at(
        &self,
        drone: DroneIndex,
        now: Duration,
    ) -> Option<(FullStateSetpoint, ClampReport)> {
        let d = self.drones.get(drone.0)?;
        d.samples
            .iter()
            .take_while(|(t, _, _)| *t <= now)
            .last()
            .map(|(_, sp, r)| (*sp, *r))
    }

    /// Shape `drone`'s plan over the coming period and build its go-to (see the module
    /// docs). `dt` is the shaping sample period, `period` the planning period.
    #[allow(clippy::too_many_arguments)]
    pub fn plan_period(
        &mut self,
        config: &StreamerConfig,
        shaper: &mut SetpointShaper,
        drone: DroneIndex,
        plan: &PlanSegment,
        now: Duration,
        period: Duration,
        dt: Duration,
        constraints: &[VelocityConstraint],
    ) -> Option<GoToPlan> {
        let mut clamped =
            self.shape_period(config, shaper, drone, plan, now, period, dt, constraints)?;
        let d = self.drones.get_mut(drone.0)?;
        let dt = dt.max(Duration::from_millis(1));
        let &(end, last, _) = d.samples.last()?;
        let from = match d.onboard {
            Some(g) => g.state_at(now).position,
            None => d.samples.first().map(|s| s.1.position)?,
        };
        let span = end.saturating_sub(now).as_secs_f64().max(dt.as_secs_f64());
        let limits = &config.limits;
        let mut velocity = (last.position - from) / span;
        if velocity.norm() > limits.max_speed && velocity.norm() > 0.0 {
            velocity *= limits.max_speed / velocity.norm();
            clamped.reshaped = true;
        }
        if config.planar {
            velocity.z = 0.0;
        }
        let reach = velocity * (span * GO_TO_OVERLAP);
        let share = if limits.contains(&from) {
            keep_inside(limits, &from, &(from + reach))
        } else {
            clamped.position = true;
            0.0
        };
        if share < 1.0 {
            clamped.position = true;
        }
        let duration = crate::station::saturating_secs(span * GO_TO_OVERLAP * share.max(1e-3));
        let go_to = OnboardGoTo {
            start: now,
            from,
            to: from + reach * share,
            duration,
        };
        d.previous = d.onboard.replace(Onboard::GoTo(go_to));
        Some(GoToPlan {
            go_to,
            end,
            clamped,
        })
    }

    /// Shape `drone`'s plan from its last shaped sample to the first sample at or after
    /// `now + period` into the drone's samples; returns the merged clamp flags.
    #[allow(clippy::too_many_arguments)]
    fn shape_period(
        &mut self,
        config: &StreamerConfig,
        shaper: &mut SetpointShaper,
        drone: DroneIndex,
        plan: &PlanSegment,
        now: Duration,
        period: Duration,
        dt: Duration,
        constraints: &[VelocityConstraint],
    ) -> Option<ClampReport> {
        let d = self.drones.get_mut(drone.0)?;
        let dt = dt.max(Duration::from_millis(1));
        let horizon = now.saturating_add(period);
        // Continue from the last shaped sample; start afresh at `now` without one.
        let mut t = match shaper.last_at(drone) {
            Some(at) if at <= now && now - at <= SetpointShaper::RESTART_AFTER => at + dt,
            _ => now,
        };
        d.samples.clear();
        let mut clamped = ClampReport::default();
        loop {
            let (sp, report) = shaper.shape(config, drone, plan, t, constraints);
            merge(&mut clamped, &report);
            d.samples.push((t, sp, report));
            if t >= horizon {
                break;
            }
            t = t.saturating_add(dt);
        }
        Some(clamped)
    }

    /// Shape `drone`'s plan over the coming period and build its polynomial piece (see
    /// [`crate::station::onboard_piece`]), to be started at `start` (when the station
    /// expects the start command to reach the drone, at or after `now`). `dt` is the shaping
    /// sample period, `period` the planning period, `yaw` the constant yaw; `memory_id` is
    /// the drone's trajectory memory (from its memory list).
    #[allow(clippy::too_many_arguments)]
    pub fn plan_piece(
        &mut self,
        config: &StreamerConfig,
        shaper: &mut SetpointShaper,
        drone: DroneIndex,
        plan: &PlanSegment,
        now: Duration,
        start: Duration,
        period: Duration,
        dt: Duration,
        constraints: &[VelocityConstraint],
        memory_id: u8,
    ) -> Option<PiecePlan> {
        let mut clamped =
            self.shape_period(config, shaper, drone, plan, now, period, dt, constraints)?;
        let d = self.drones.get_mut(drone.0)?;
        let &(end, last, _) = d.samples.last()?;
        let from = match d.onboard {
            Some(o) => o.state_at(start),
            None => MotionState::of_setpoint(&d.samples.first()?.1),
        };
        let duration = period.as_secs_f64() * PIECE_PERIODS;
        let piece_end = start.saturating_add(crate::station::saturating_secs(duration));
        let last = MotionState::of_setpoint(&last);
        let h = piece_end.saturating_sub(end).as_secs_f64();
        let to = carry_on(&config.limits, &last, h, &mut clamped);
        let piece = fit_piece(&from, &to, duration, config.yaw);
        let slot = match d.onboard {
            Some(Onboard::Piece(p)) => 1 - p.slot.min(1),
            _ => 0,
        };
        let onboard = OnboardPiece { start, piece, slot };
        let defines = if d.defined {
            Vec::new()
        } else {
            d.defined = true;
            slot_definitions().to_vec()
        };
        let whole = !d.slot_whole[usize::from(slot)];
        d.slot_whole[usize::from(slot)] = true;
        let writes = slot_writes(&piece, memory_id, slot, whole);
        d.previous = d.onboard.replace(Onboard::Piece(onboard));
        Some(PiecePlan {
            piece: onboard,
            defines,
            writes,
            start: slot_start(slot),
            end,
            clamped,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> StreamerConfig {
        StreamerConfig {
            planar: true,
            height: 1.0,
            yaw: 0.0,
            limits: Limits {
                geofence_min: Vec3::new(-5.0, -5.0, 0.0),
                geofence_max: Vec3::new(5.0, 5.0, 2.0),
                max_speed: 1.5,
                max_acceleration: 3.0,
            },
        }
    }

    const PERIOD: Duration = Duration::from_millis(200);
    const DT: Duration = Duration::from_millis(20);

    fn plan(start: Duration, position: Vec3, velocity: Vec3, acceleration: Vec3) -> PlanSegment {
        PlanSegment {
            start,
            position,
            velocity,
            acceleration,
            horizon: PERIOD * 3 / 2,
        }
    }

    #[test]
    fn the_go_to_passes_the_shaped_plan_at_the_period_end() {
        let config = config();
        let mut shaper = SetpointShaper::new(1);
        let mut t = TrajectoryStreamer::new(1);
        let drone = DroneIndex(0);
        let mut p = Vec3::new(0.0, 0.0, 1.0);
        let mut v = Vec3::zeros();
        // Twelve periods stay below the shaper's speed cap (`SPEED_HEADROOM`), where the
        // shaped plan is the plan.
        for k in 0..12u32 {
            let now = PERIOD * k;
            // A gentle, changing acceleration within the limits.
            let u = Vec3::new(0.5 * f64::from(k % 3) - 0.5, 0.3, 0.0);
            let segment = plan(now, p, v, u);
            let g = t
                .plan_period(&config, &mut shaper, drone, &segment, now, PERIOD, DT, &[])
                .expect("a go-to");
            assert_eq!(g.end, now + PERIOD);
            let (sp, _) = t.sample_at(drone, g.end).unwrap();
            // Flown along the go-to's line, the drone is at the shaped sample at the end.
            assert!((g.go_to.position_at(g.end) - sp.position).norm() < 1e-9);
            // And the shaped plan is the plan (feasible, so unchanged), within |u|T²/8 of the
            // line in between.
            for s in 1..10u32 {
                let at = now + DT * s;
                let (plan_p, _, _) = segment.sample(at);
                let err = (g.go_to.position_at(at) - Vec3::new(plan_p.x, plan_p.y, 1.0)).norm();
                assert!(
                    err <= u.norm() * 0.04 / 8.0 + 1e-9,
                    "period {k} at {at:?}: {err}"
                );
            }
            assert_eq!(g.go_to.duration, PERIOD * 3 / 2);
            let (p_next, v_next) = shaper.state_at(drone, g.end).unwrap();
            p = p_next;
            v = v_next;
        }
    }

    #[test]
    fn a_go_to_stops_at_the_geofence_and_keeps_its_speed() {
        let config = config();
        let mut shaper = SetpointShaper::new(1);
        let mut t = TrajectoryStreamer::new(1);
        let drone = DroneIndex(0);
        // 1 m/s at x = 4.75: the shaped plan brakes for the face, the go-to never crosses it.
        let segment = plan(
            Duration::ZERO,
            Vec3::new(4.75, 0.0, 1.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::zeros(),
        );
        let g = t
            .plan_period(
                &config,
                &mut shaper,
                drone,
                &segment,
                Duration::ZERO,
                PERIOD,
                DT,
                &[],
            )
            .unwrap();
        assert!(g.go_to.to.x <= 5.0 + 1e-12, "{}", g.go_to.to);
        assert!(g.go_to.velocity().norm() <= 1.5 + 1e-12);
    }

    #[test]
    fn a_go_to_that_was_not_acked_is_taken_back() {
        let config = config();
        let mut shaper = SetpointShaper::new(1);
        let mut t = TrajectoryStreamer::new(1);
        let drone = DroneIndex(0);
        let p0 = Vec3::new(0.0, 0.0, 1.0);
        let first = plan(Duration::ZERO, p0, Vec3::new(0.5, 0.0, 0.0), Vec3::zeros());
        let a = t
            .plan_period(
                &config,
                &mut shaper,
                drone,
                &first,
                Duration::ZERO,
                PERIOD,
                DT,
                &[],
            )
            .unwrap();
        let (p, v) = shaper.state_at(drone, PERIOD).unwrap();
        let second = plan(PERIOD, p, v, Vec3::zeros());
        let b = t
            .plan_period(
                &config,
                &mut shaper,
                drone,
                &second,
                PERIOD,
                PERIOD,
                DT,
                &[],
            )
            .unwrap();
        assert_eq!(t.onboard(drone), Some(Onboard::GoTo(b.go_to)));
        t.not_acked(drone);
        assert_eq!(t.onboard(drone), Some(Onboard::GoTo(a.go_to)));
    }
}
