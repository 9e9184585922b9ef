//! The high-level commander (port 8): takeoff, land, go-to, stop, group masks, stored
//! trajectories (define, start: see [`super::piecewise`]), run at 100 Hz.
//!
//! Firmware rules (the firmware's `crtp_commander_high_level.c` and `planner.c`):
//! - Planner states: stopped (idle), flying a segment, landing (the firmware's "disabled"
//!   state is never entered by CRTP commands and is not modelled). While stopped it copies
//!   the state estimate into its "last setpoint" (position, velocity, yaw) so later plans
//!   start from where the drone is, and outputs the **null setpoint** (motors off) every
//!   10 ms.
//! - Takeoff (v1 and v2) plans from the last setpoint to (x, y, height) and is refused
//!   unless the planner is stopped; land plans to (x, y, height) and, when finished, the
//!   planner stops (motors off). Go-to works from any state (from a stopped planner it
//!   starts at the last state estimate); `relative` adds to the current setpoint.
//! - Group mask 0 means every drone; otherwise the command applies when
//!   `mask & hlCommander.groupmask != 0`. Commands outside the group are answered 0.
//! - Output: position, velocity, acceleration, jerk, yaw (abs, degrees) and yaw rate
//!   (the planner's ω_z: dψ/dt times the z component of the unit thrust direction
//!   a + 9.81·e3); x, y, z abs, quaternion disabled. After its end a plan holds the end point
//!   with zero velocity, acceleration and jerk.
//!
//! Trajectory shape (the firmware's `pptraj.c`): every plan is one piece of four 7th-order
//! polynomials (x, y, z, yaw) over its duration, built from boundary conditions with zero
//! jerk at both ends ([`Poly7::no_jerk`]: position, velocity, acceleration at start and end).
//! - Takeoff and land: from the last setpoint at rest to the target at rest (the
//!   7th-order smoothstep, matching the firmware's `plan_takeoff` to float32 rounding, see
//!   the golden test). A land while landing is refused (EPERM), as `plan_land` does.
//! - Go-to (`plan_go_to`): the start state is the running plan evaluated at the instant the
//!   command is handled (position, velocity, acceleration, yaw, yaw rate); from a stopped
//!   planner it is the last setpoint the planner copied from the estimate (position,
//!   velocity; acceleration and yaw rate 0). `relative` adds the start position and yaw to
//!   the target. The yaw starts at the start yaw wrapped to [−π, π) and ends at the target
//!   yaw reached along the shortest angle. Smooth go-tos end at rest (velocity and
//!   acceleration 0); `linear` go-tos start and end at the constant velocity
//!   (target − start)/duration with acceleration 0 (so the polynomial is a straight line
//!   flown at that speed, and the yaw turns at a constant rate).
//! - Evaluation: the planner's ω_z is the yaw rate times the z of the unit thrust direction
//!   a + 9.81·e3; after its end a plan holds its end point and yaw with zero velocity,
//!   acceleration, jerk and yaw rate.

pub use crate::model::Poly7;
use crate::model::Vec3;
use crate::sim::firmware::piecewise::{StoredTrajectory, TrajectoryDefinition, TrajectoryMemory};
use crate::sim::setpoint::{AxisMode, EstimatedState, Setpoint};

/// errno values the firmware answers with.
pub const ERR_OK: u8 = 0;
pub const ERR_EPERM: u8 = 1;
pub const ERR_ENOEXEC: u8 = 8;
pub const ERR_EBUSY: u8 = 16;
pub const ERR_EINVAL: u8 = 22;

/// One plan piece: x, y, z, yaw polynomials from `start_s` for `duration_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    start_s: f64,
    duration_s: f64,
    axes: [Poly7; 4],
}

/// Gravity the firmware's trajectory evaluation uses for the thrust direction, m/s².
const PLANNER_GRAVITY: f64 = 9.81;

/// Wrap to [−π, π) (the firmware's shortest signed angle).
pub(crate) fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut a = (a + std::f64::consts::PI) % two_pi;
    if a < 0.0 {
        a += two_pi;
    }
    a - std::f64::consts::PI
}

/// One evaluation of the plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanPoint {
    pub position: Vec3,
    pub velocity: Vec3,
    pub acceleration: Vec3,
    pub jerk: Vec3,
    pub yaw: f64,
    pub yaw_rate: f64,
}

/// A plan's start or end: position, velocity, acceleration, yaw, yaw rate.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Boundary {
    position: Vec3,
    velocity: Vec3,
    acceleration: Vec3,
    yaw: f64,
    yaw_rate: f64,
}

impl Boundary {
    fn at_rest(position: Vec3, yaw: f64) -> Self {
        Self {
            position,
            velocity: Vec3::zeros(),
            acceleration: Vec3::zeros(),
            yaw,
            yaw_rate: 0.0,
        }
    }
}

impl Segment {
    fn new(start_s: f64, duration_s: f64, from: &Boundary, to: &Boundary) -> Self {
        let axis = |i: usize| {
            Poly7::no_jerk(
                duration_s,
                from.position[i],
                from.velocity[i],
                from.acceleration[i],
                to.position[i],
                to.velocity[i],
                to.acceleration[i],
            )
        };
        let yaw = Poly7::no_jerk(
            duration_s,
            from.yaw,
            from.yaw_rate,
            0.0,
            to.yaw,
            to.yaw_rate,
            0.0,
        );
        Self {
            start_s,
            duration_s,
            axes: [axis(0), axis(1), axis(2), yaw],
        }
    }

    /// The plan at firmware time `t`, and whether it has ended.
    fn eval(&self, t: f64) -> (PlanPoint, bool) {
        let local = t - self.start_s;
        let ended = local >= self.duration_s || local.is_nan();
        let local = local.clamp(0.0, self.duration_s.max(0.0));
        let point = plan_point(&self.axes, local);
        if ended {
            let point = PlanPoint {
                velocity: Vec3::zeros(),
                acceleration: Vec3::zeros(),
                jerk: Vec3::zeros(),
                yaw_rate: 0.0,
                ..point
            };
            return (point, true);
        }
        (point, false)
    }
}

/// The firmware's `poly4d_eval` of x, y, z, yaw polynomials at `t` (from their start):
/// position, velocity, acceleration, jerk, yaw, and the planner's ω_z (yaw rate times the
/// z of the unit thrust direction a + g·e3).
pub(crate) fn plan_point(axes: &[Poly7; 4], t: f64) -> PlanPoint {
    let [x, y, z, yaw] = axes.map(|p| p.eval(t));
    let component = |k: usize| Vec3::new(x[k], y[k], z[k]);
    let acceleration = component(2);
    let thrust_dir = acceleration + Vec3::z() * PLANNER_GRAVITY;
    let tilt = if thrust_dir.norm() > 0.0 {
        thrust_dir.z / thrust_dir.norm()
    } else {
        1.0
    };
    PlanPoint {
        position: component(0),
        velocity: component(1),
        acceleration,
        jerk: component(3),
        yaw: yaw[0],
        yaw_rate: yaw[1] * tilt,
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum PlanState {
    Stopped,
    Flying(Segment),
    Landing(Segment),
    /// A trajectory started from the trajectory memory.
    Stored(StoredTrajectory),
}

/// What a high-level command asks for (decoded from port 8 by the firmware model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HighLevelCommand {
    SetGroupMask(u8),
    Takeoff {
        group_mask: u8,
        height: f64,
        yaw: Option<f64>,
        duration_s: f64,
    },
    Land {
        group_mask: u8,
        height: f64,
        yaw: Option<f64>,
        duration_s: f64,
    },
    Stop {
        group_mask: u8,
    },
    GoTo {
        group_mask: u8,
        relative: bool,
        linear: bool,
        position: Vec3,
        yaw: f64,
        duration_s: f64,
    },
    /// Record where trajectory `id` is stored.
    DefineTrajectory {
        id: u8,
        definition: TrajectoryDefinition,
    },
    /// Fly stored trajectory `id` from now.
    StartTrajectory {
        group_mask: u8,
        relative_position: bool,
        relative_yaw: bool,
        reversed: bool,
        id: u8,
        timescale: f64,
    },
}

#[derive(Debug, Clone)]
pub struct HighLevelCommander {
    state: PlanState,
    memory: TrajectoryMemory,
    group_mask: u8,
    last_position: Vec3,
    last_velocity: Vec3,
    last_yaw: f64,
    finished: bool,
}

impl Default for HighLevelCommander {
    fn default() -> Self {
        Self::new()
    }
}

/// The HL commander runs every 10 ms.
pub const HIGH_LEVEL_PERIOD_MS: u64 = 10;

impl HighLevelCommander {
    pub fn new() -> Self {
        Self {
            state: PlanState::Stopped,
            memory: TrajectoryMemory::default(),
            group_mask: 0,
            last_position: Vec3::zeros(),
            last_velocity: Vec3::zeros(),
            last_yaw: 0.0,
            finished: false,
        }
    }

    pub fn group_mask(&self) -> u8 {
        self.group_mask
    }

    pub fn set_group_mask(&mut self, mask: u8) {
        self.group_mask = mask;
    }

    /// The trajectory memory (written over port 4).
    pub fn memory(&self) -> &TrajectoryMemory {
        &self.memory
    }

    pub fn memory_mut(&mut self) -> &mut TrajectoryMemory {
        &mut self.memory
    }

    fn in_group(&self, mask: u8) -> bool {
        mask == 0 || mask & self.group_mask != 0
    }

    /// Whether a plan is running (not stopped/disabled).
    pub fn is_active(&self) -> bool {
        matches!(
            self.state,
            PlanState::Flying(_) | PlanState::Landing(_) | PlanState::Stored(_)
        )
    }

    /// Whether the last plan reached its end.
    pub fn is_finished(&self) -> bool {
        self.finished
    }

    pub fn is_stopped(&self) -> bool {
        self.state == PlanState::Stopped
    }

    /// Planner to idle (what a CRTP setpoint taking over or an HL stop does).
    pub fn stop(&mut self) {
        self.state = PlanState::Stopped;
    }

    /// Handle one command at firmware time `now_s`; returns the errno to answer.
    /// `can_fly` is the supervisor's verdict (false → EBUSY).
    pub fn handle(&mut self, now_s: f64, command: HighLevelCommand, can_fly: bool) -> u8 {
        match command {
            HighLevelCommand::SetGroupMask(mask) => {
                self.group_mask = mask;
                return ERR_OK;
            }
            // Defining is not gated by the supervisor (the firmware's `define_trajectory`).
            HighLevelCommand::DefineTrajectory { id, definition } => {
                return if self.memory.define(id, definition) {
                    ERR_OK
                } else {
                    ERR_ENOEXEC
                };
            }
            _ => {}
        }
        if !can_fly {
            return ERR_EBUSY;
        }
        match command {
            HighLevelCommand::SetGroupMask(_) | HighLevelCommand::DefineTrajectory { .. } => ERR_OK,
            HighLevelCommand::StartTrajectory {
                group_mask,
                relative_position,
                relative_yaw,
                reversed,
                id,
                timescale,
            } => {
                if !self.in_group(group_mask) {
                    return ERR_OK;
                }
                self.start_trajectory(
                    now_s,
                    relative_position,
                    relative_yaw,
                    reversed,
                    id,
                    timescale,
                )
            }
            HighLevelCommand::Takeoff {
                group_mask,
                height,
                yaw,
                duration_s,
            } => {
                if !self.in_group(group_mask) {
                    return ERR_OK;
                }
                if !height.is_finite() || !duration_s.is_finite() || duration_s <= 0.0 {
                    return ERR_EINVAL;
                }
                if self.state != PlanState::Stopped {
                    return ERR_EPERM;
                }
                let mut to = self.last_position;
                to.z = height;
                self.start_at_rest(now_s, to, yaw.unwrap_or(self.last_yaw), duration_s, false);
                ERR_OK
            }
            HighLevelCommand::Land {
                group_mask,
                height,
                yaw,
                duration_s,
            } => {
                if !self.in_group(group_mask) {
                    return ERR_OK;
                }
                if !height.is_finite() || !duration_s.is_finite() || duration_s <= 0.0 {
                    return ERR_EINVAL;
                }
                if matches!(self.state, PlanState::Landing(_)) {
                    return ERR_EPERM;
                }
                let mut to = self.last_position;
                to.z = height;
                self.start_at_rest(now_s, to, yaw.unwrap_or(self.last_yaw), duration_s, true);
                ERR_OK
            }
            HighLevelCommand::Stop { group_mask } => {
                if self.in_group(group_mask) {
                    self.stop();
                }
                ERR_OK
            }
            HighLevelCommand::GoTo {
                group_mask,
                relative,
                linear,
                position,
                yaw,
                duration_s,
            } => {
                if !self.in_group(group_mask) {
                    return ERR_OK;
                }
                let finite = position.iter().all(|c| c.is_finite()) && yaw.is_finite();
                if !finite || !duration_s.is_finite() || duration_s <= 0.0 {
                    return ERR_EINVAL;
                }
                self.go_to(now_s, relative, linear, position, yaw, duration_s);
                ERR_OK
            }
        }
    }

    /// `start_trajectory2`: an undefined id does nothing (answered 0, as the firmware
    /// does); reversed and compressed trajectories are not modelled (ENOEXEC); a time scale
    /// that is not a positive number is refused (EINVAL).
    fn start_trajectory(
        &mut self,
        now_s: f64,
        relative_position: bool,
        relative_yaw: bool,
        reversed: bool,
        id: u8,
        timescale: f64,
    ) -> u8 {
        let Some(definition) = self.memory.definition(id) else {
            return ERR_OK;
        };
        if !definition.is_poly4d_in_memory() || reversed {
            return ERR_ENOEXEC;
        }
        if !timescale.is_finite() || timescale <= 0.0 {
            return ERR_EINVAL;
        }
        let relative =
            relative_position.then_some((self.last_position, self.last_yaw, relative_yaw));
        let trajectory =
            StoredTrajectory::start(&self.memory, &definition, now_s, timescale, relative);
        self.finished = false;
        self.state = PlanState::Stored(trajectory);
        ERR_OK
    }

    /// The state a new plan starts from at `now_s`: the running plan evaluated now, or
    /// (stopped) the last setpoint the planner copied from the estimate.
    fn current(&self, now_s: f64) -> Boundary {
        match self.state {
            PlanState::Flying(s) | PlanState::Landing(s) => {
                let (p, _) = s.eval(now_s);
                Boundary {
                    position: p.position,
                    velocity: p.velocity,
                    acceleration: p.acceleration,
                    yaw: p.yaw,
                    yaw_rate: p.yaw_rate,
                }
            }
            PlanState::Stored(t) => {
                let (p, _) = t.eval(&self.memory, now_s);
                Boundary {
                    position: p.position,
                    velocity: p.velocity,
                    acceleration: p.acceleration,
                    yaw: p.yaw,
                    yaw_rate: p.yaw_rate,
                }
            }
            PlanState::Stopped => Boundary {
                position: self.last_position,
                velocity: self.last_velocity,
                acceleration: Vec3::zeros(),
                yaw: self.last_yaw,
                yaw_rate: 0.0,
            },
        }
    }

    /// Takeoff and land: from the last setpoint at rest to `to` at rest.
    fn start_at_rest(&mut self, now_s: f64, to: Vec3, yaw: f64, duration_s: f64, land: bool) {
        let from_yaw = wrap_angle(self.last_yaw);
        let from = Boundary::at_rest(self.last_position, from_yaw);
        let to = Boundary::at_rest(to, from_yaw + wrap_angle(yaw - from_yaw));
        self.begin(Segment::new(now_s, duration_s, &from, &to), land);
    }

    /// Go-to (see the module docs).
    fn go_to(
        &mut self,
        now_s: f64,
        relative: bool,
        linear: bool,
        position: Vec3,
        yaw: f64,
        duration_s: f64,
    ) {
        let mut from = self.current(now_s);
        let (target, target_yaw) = if relative {
            (from.position + position, from.yaw + yaw)
        } else {
            (position, yaw)
        };
        from.yaw = wrap_angle(from.yaw);
        let goal_yaw = from.yaw + wrap_angle(wrap_angle(target_yaw) - from.yaw);
        let to = if linear {
            let velocity = (target - from.position) / duration_s;
            let yaw_rate = (goal_yaw - from.yaw) / duration_s;
            from.velocity = velocity;
            from.acceleration = Vec3::zeros();
            from.yaw_rate = yaw_rate;
            Boundary {
                position: target,
                velocity,
                acceleration: Vec3::zeros(),
                yaw: goal_yaw,
                yaw_rate,
            }
        } else {
            Boundary::at_rest(target, goal_yaw)
        };
        self.begin(Segment::new(now_s, duration_s, &from, &to), false);
    }

    fn begin(&mut self, segment: Segment, land: bool) {
        self.finished = false;
        self.state = if land {
            PlanState::Landing(segment)
        } else {
            PlanState::Flying(segment)
        };
    }

    /// The 100 Hz evaluation: the setpoint to offer the commander (at high-level
    /// priority). Always `Some` (the firmware's disabled planner, which offers nothing, is
    /// not modelled).
    pub fn update(&mut self, now_s: f64, state: &EstimatedState) -> Option<Setpoint> {
        let (point, done) = match self.state {
            PlanState::Stopped => {
                self.last_position = state.position;
                self.last_velocity = state.velocity;
                self.last_yaw = state.yaw();
                return Some(Setpoint::default());
            }
            PlanState::Flying(s) | PlanState::Landing(s) => s.eval(now_s),
            PlanState::Stored(t) => t.eval(&self.memory, now_s),
        };
        self.last_position = point.position;
        self.last_velocity = point.velocity;
        self.last_yaw = point.yaw;
        if done {
            self.finished = true;
            if matches!(self.state, PlanState::Landing(_)) {
                self.state = PlanState::Stopped;
                return Some(Setpoint::default());
            }
        }
        let mut sp = Setpoint {
            position: point.position,
            velocity: point.velocity,
            acceleration: point.acceleration,
            jerk: point.jerk,
            ..Setpoint::default()
        };
        sp.attitude.z = point.yaw.to_degrees();
        sp.attitude_rate.z = point.yaw_rate.to_degrees();
        sp.mode.x = AxisMode::Abs;
        sp.mode.y = AxisMode::Abs;
        sp.mode.z = AxisMode::Abs;
        sp.mode.yaw = AxisMode::Abs;
        Some(sp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 7th-order no-jerk polynomial in the closed form the firmware's `pptraj.c`
    /// documents for `poly7_nojerk`, written out independently here as the reference.
    fn closed_form(t: f64, x0: f64, v0: f64, a0: f64, x1: f64, v1: f64, a1: f64) -> [f64; 8] {
        let (t2, t4) = (t * t, t.powi(4));
        [
            x0,
            v0,
            a0 / 2.0,
            0.0,
            -5.0 * (14.0 * (x0 - x1) + t * (8.0 * v0 + 6.0 * v1) + t2 * (2.0 * a0 - a1))
                / (2.0 * t4),
            (84.0 * (x0 - x1) + t * (45.0 * v0 + 39.0 * v1) + t2 * (10.0 * a0 - 7.0 * a1))
                / t.powi(5),
            -(140.0 * (x0 - x1) + t * (72.0 * v0 + 68.0 * v1) + t2 * (15.0 * a0 - 13.0 * a1))
                / (2.0 * t.powi(6)),
            2.0 * (10.0 * (x0 - x1) + 5.0 * t * (v0 + v1) + t2 * (a0 - a1)) / t.powi(7),
        ]
    }

    const CASES: [[f64; 7]; 4] = [
        // duration, x0, v0, a0, x1, v1, a1
        [2.0, 0.05, 0.0, 0.0, 1.0, 0.0, 0.0],
        [0.3, -1.0, 0.8, -2.0, -0.7, 0.0, 0.0],
        [0.25, 2.0, -0.4, 0.5, 1.9, -0.4, 0.0],
        [1.7, 0.0, 1.5, 3.0, -0.5, 0.3, -1.0],
    ];

    #[test]
    fn no_jerk_polynomial_meets_its_boundary_conditions() {
        for [t, x0, v0, a0, x1, v1, a1] in CASES {
            let p = Poly7::no_jerk(t, x0, v0, a0, x1, v1, a1);
            let start = p.eval(0.0);
            let end = p.eval(t);
            let scale = 1.0 + x0.abs() + x1.abs();
            for (got, want) in [
                (start[0], x0),
                (start[1], v0),
                (start[2], a0),
                (start[3], 0.0),
                (end[0], x1),
                (end[1], v1),
                (end[2], a1),
                (end[3], 0.0),
            ] {
                assert!(
                    (got - want).abs() < 1e-9 * scale / t.powi(3).min(1.0),
                    "case {t} {x0} {v0} {a0} → {x1} {v1} {a1}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn no_jerk_polynomial_equals_the_closed_form() {
        for [t, x0, v0, a0, x1, v1, a1] in CASES {
            let ours = Poly7::no_jerk(t, x0, v0, a0, x1, v1, a1);
            let reference = Poly7 {
                coefficients: closed_form(t, x0, v0, a0, x1, v1, a1),
            };
            for k in 0..=20 {
                let at = t * f64::from(k) / 20.0;
                let (a, b) = (ours.eval(at), reference.eval(at));
                for d in 0..4 {
                    let tol = 1e-9 * (1.0 + b[d].abs()) / t.powi(d as i32).min(1.0);
                    assert!(
                        (a[d] - b[d]).abs() < tol,
                        "t {at} d{d}: {} vs {}",
                        a[d],
                        b[d]
                    );
                }
            }
        }
        // From rest to rest it is the smoothstep 35u⁴ − 84u⁵ + 70u⁶ − 20u⁷.
        let p = Poly7::no_jerk(2.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        for u in [0.1f64, 0.5, 0.9] {
            let s = 35.0 * u.powi(4) - 84.0 * u.powi(5) + 70.0 * u.powi(6) - 20.0 * u.powi(7);
            assert!((p.eval(2.0 * u)[0] - s).abs() < 1e-12);
        }
    }

    fn hover_at(position: Vec3, velocity: Vec3) -> EstimatedState {
        EstimatedState {
            position,
            velocity,
            orientation: crate::model::Quat::identity(),
            gyro_deg_s: Vec3::zeros(),
        }
    }

    fn go_to(position: Vec3, duration_s: f64, relative: bool, linear: bool) -> HighLevelCommand {
        HighLevelCommand::GoTo {
            group_mask: 0,
            relative,
            linear,
            position,
            yaw: 0.0,
            duration_s,
        }
    }

    fn flying_commander() -> HighLevelCommander {
        let mut hl = HighLevelCommander::new();
        let ground = hover_at(Vec3::new(0.0, 0.0, 1.0), Vec3::zeros());
        hl.update(0.0, &ground);
        hl
    }

    #[test]
    fn go_to_while_flying_starts_from_the_running_plan() {
        let mut hl = flying_commander();
        let state = hover_at(Vec3::zeros(), Vec3::zeros());
        assert_eq!(
            hl.handle(
                0.0,
                go_to(Vec3::new(1.0, 0.0, 1.0), 1.0, false, false),
                true
            ),
            ERR_OK
        );
        let before = hl.update(0.4, &state).unwrap();
        assert!(before.velocity.x > 0.5 && before.acceleration.x.abs() > 0.1);
        // A new go-to at t = 0.4 starts from the plan's state then: position, velocity and
        // acceleration are continuous across the switch, and it ends at rest at its target.
        let target = Vec3::new(0.2, 0.5, 1.0);
        assert_eq!(
            hl.handle(0.4, go_to(target, 0.8, false, false), true),
            ERR_OK
        );
        let after = hl.update(0.4, &state).unwrap();
        assert!((after.position - before.position).norm() < 1e-12);
        assert!((after.velocity - before.velocity).norm() < 1e-12);
        assert!((after.acceleration - before.acceleration).norm() < 1e-9);
        let end = hl.update(1.2, &state).unwrap();
        assert!((end.position - target).norm() < 1e-9, "{}", end.position);
        assert!(end.velocity.norm() < 1e-9 && end.acceleration.norm() < 1e-9);
        let held = hl.update(5.0, &state).unwrap();
        assert!((held.position - target).norm() < 1e-9);
        assert_eq!(held.velocity, Vec3::zeros());
        assert!(hl.is_finished());
    }

    #[test]
    fn go_to_from_a_stopped_planner_starts_at_the_estimate() {
        let mut hl = HighLevelCommander::new();
        let moving = hover_at(Vec3::new(1.0, 2.0, 0.5), Vec3::new(0.3, 0.0, 0.0));
        hl.update(0.0, &moving);
        assert_eq!(
            hl.handle(0.0, go_to(Vec3::new(0.0, 0.0, 0.5), 1.0, true, false), true),
            ERR_OK
        );
        let sp = hl.update(0.0, &moving).unwrap();
        assert!((sp.position - moving.position).norm() < 1e-12);
        assert!((sp.velocity - moving.velocity).norm() < 1e-12);
        assert_eq!(sp.acceleration, Vec3::zeros());
        // Relative: the target is the start plus the offset.
        let end = hl.update(1.0, &moving).unwrap();
        assert!((end.position - Vec3::new(1.0, 2.0, 1.0)).norm() < 1e-9);
    }

    #[test]
    fn linear_go_to_flies_a_straight_line_at_constant_speed() {
        let mut hl = flying_commander();
        let state = hover_at(Vec3::zeros(), Vec3::zeros());
        // Moving first, so the linear go-to's velocity jump is visible.
        hl.handle(
            0.0,
            go_to(Vec3::new(0.0, 1.0, 1.0), 2.0, false, false),
            true,
        );
        hl.update(0.5, &state);
        let start = hl.update(0.5, &state).unwrap().position;
        let target = Vec3::new(0.6, -0.3, 1.2);
        assert_eq!(
            hl.handle(0.5, go_to(target, 0.3, false, true), true),
            ERR_OK
        );
        let velocity = (target - start) / 0.3;
        for k in 0..=10 {
            let t = 0.03 * f64::from(k);
            let sp = hl.update(0.5 + t, &state).unwrap();
            if k < 10 {
                assert!(
                    (sp.velocity - velocity).norm() < 1e-9,
                    "t {t}: {}",
                    sp.velocity
                );
                assert!(sp.acceleration.norm() < 1e-9);
            }
            assert!(
                (sp.position - (start + velocity * t)).norm() < 1e-9,
                "t {t}"
            );
        }
        let held = hl.update(2.0, &state).unwrap();
        assert!((held.position - target).norm() < 1e-9);
        assert_eq!(held.velocity, Vec3::zeros());
    }

    #[test]
    fn go_to_turns_the_shortest_way_and_a_land_is_not_restarted() {
        let mut hl = flying_commander();
        let state = hover_at(Vec3::zeros(), Vec3::zeros());
        let turn = HighLevelCommand::GoTo {
            group_mask: 0,
            relative: false,
            linear: false,
            position: Vec3::new(0.0, 0.0, 1.0),
            // 350° is −10° the short way.
            yaw: 350f64.to_radians(),
            duration_s: 1.0,
        };
        hl.handle(0.0, turn, true);
        let mid = hl.update(0.5, &state).unwrap();
        assert!(
            mid.attitude.z < 0.0 && mid.attitude.z > -10.0,
            "{}",
            mid.attitude.z
        );
        let land = HighLevelCommand::Land {
            group_mask: 0,
            height: 0.0,
            yaw: None,
            duration_s: 2.0,
        };
        assert_eq!(hl.handle(1.0, land, true), ERR_OK);
        assert_eq!(hl.handle(1.5, land, true), ERR_EPERM);
    }

    #[test]
    fn group_mask_filters_commands() {
        let mut hl = HighLevelCommander::new();
        hl.set_group_mask(0b10);
        let takeoff = |mask| HighLevelCommand::Takeoff {
            group_mask: mask,
            height: 1.0,
            yaw: None,
            duration_s: 2.0,
        };
        assert_eq!(hl.handle(0.0, takeoff(0b01), true), ERR_OK);
        assert!(!hl.is_active());
        assert_eq!(hl.handle(0.0, takeoff(0b10), true), ERR_OK);
        assert!(hl.is_active());
        assert_eq!(hl.handle(0.0, takeoff(0), true), ERR_EPERM);
    }
}
