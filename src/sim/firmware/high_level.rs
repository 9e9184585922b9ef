//! The high-level commander (port 8): takeoff, land, go-to, stop, group masks, run at 100 Hz.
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
//! Trajectory shape: each segment is p(t) = p0 + (p1 − p0)·s(u), u = t/T, with the
//! 7th-order smoothstep s(u) = 35u⁴ − 84u⁵ + 70u⁶ − 20u⁷, which has zero velocity,
//! acceleration and jerk at both ends. From rest to rest this is the firmware's
//! `piecewise_plan_7th_order_no_jerk` polynomial (takeoff and land are exactly that, and
//! match the firmware's `plan_takeoff` to float32 rounding, see the golden test). Yaw
//! starts from the last yaw wrapped to [−π, π) and follows the same profile along the
//! shortest angle. `linear` go-tos use s(u) = u. The initial velocity of a go-to started
//! while moving is not blended in (the firmware's planner does blend it).

use crate::model::Vec3;
use crate::sim::setpoint::{AxisMode, EstimatedState, Setpoint};

/// errno values the firmware answers with.
pub const ERR_OK: u8 = 0;
pub const ERR_EPERM: u8 = 1;
pub const ERR_ENOEXEC: u8 = 8;
pub const ERR_EBUSY: u8 = 16;
pub const ERR_EINVAL: u8 = 22;

#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    start_s: f64,
    duration_s: f64,
    from: Vec3,
    to: Vec3,
    yaw_from: f64,
    yaw_to: f64,
    linear: bool,
}

/// Profile value and its first three derivatives with respect to u.
fn profile(u: f64, linear: bool) -> [f64; 4] {
    let u = u.clamp(0.0, 1.0);
    if linear {
        let d = if u < 1.0 { 1.0 } else { 0.0 };
        return [u, d, 0.0, 0.0];
    }
    let (u2, u3) = (u * u, u * u * u);
    let (u4, u5, u6, u7) = (u3 * u, u3 * u2, u3 * u3, u3 * u3 * u);
    [
        35.0 * u4 - 84.0 * u5 + 70.0 * u6 - 20.0 * u7,
        140.0 * u3 - 420.0 * u4 + 420.0 * u5 - 140.0 * u6,
        420.0 * u2 - 1680.0 * u3 + 2100.0 * u4 - 840.0 * u5,
        840.0 * u - 5040.0 * u2 + 8400.0 * u3 - 4200.0 * u4,
    ]
}

/// Gravity the firmware's trajectory evaluation uses for the thrust direction, m/s².
const PLANNER_GRAVITY: f64 = 9.81;

/// Wrap to [−π, π) (the firmware's shortest signed angle).
fn wrap_angle(a: f64) -> f64 {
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

impl Segment {
    fn eval(&self, t: f64) -> (PlanPoint, bool) {
        let duration = self.duration_s.max(1e-3);
        let u = (t - self.start_s) / duration;
        let [s, ds, dds, ddds] = profile(u, self.linear);
        let delta = self.to - self.from;
        let dyaw = wrap_angle(self.yaw_to - self.yaw_from);
        let acceleration = delta * (dds / duration.powi(2));
        // The firmware's ω_z: yaw rate times the z of the thrust direction a + g·e3.
        let thrust_dir = acceleration + Vec3::z() * PLANNER_GRAVITY;
        let tilt = if thrust_dir.norm() > 0.0 {
            thrust_dir.z / thrust_dir.norm()
        } else {
            1.0
        };
        let point = PlanPoint {
            position: self.from + delta * s,
            velocity: delta * (ds / duration),
            acceleration,
            jerk: delta * (ddds / duration.powi(3)),
            yaw: self.yaw_from + dyaw * s,
            yaw_rate: dyaw * ds / duration * tilt,
        };
        (point, u >= 1.0)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum PlanState {
    Stopped,
    Flying(Segment),
    Landing(Segment),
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
}

#[derive(Debug, Clone)]
pub struct HighLevelCommander {
    state: PlanState,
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

    fn in_group(&self, mask: u8) -> bool {
        mask == 0 || mask & self.group_mask != 0
    }

    /// Whether a plan is running (not stopped/disabled).
    pub fn is_active(&self) -> bool {
        matches!(self.state, PlanState::Flying(_) | PlanState::Landing(_))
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
        if let HighLevelCommand::SetGroupMask(mask) = command {
            self.group_mask = mask;
            return ERR_OK;
        }
        if !can_fly {
            return ERR_EBUSY;
        }
        match command {
            HighLevelCommand::SetGroupMask(_) => ERR_OK,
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
                self.start(
                    now_s,
                    to,
                    yaw.unwrap_or(self.last_yaw),
                    duration_s,
                    false,
                    false,
                );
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
                let mut to = self.last_position;
                to.z = height;
                self.start(
                    now_s,
                    to,
                    yaw.unwrap_or(self.last_yaw),
                    duration_s,
                    false,
                    true,
                );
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
                let (to, to_yaw) = if relative {
                    (self.last_position + position, self.last_yaw + yaw)
                } else {
                    (position, yaw)
                };
                self.start(now_s, to, to_yaw, duration_s, linear, false);
                ERR_OK
            }
        }
    }

    fn start(&mut self, now_s: f64, to: Vec3, yaw: f64, duration_s: f64, linear: bool, land: bool) {
        let segment = Segment {
            start_s: now_s,
            duration_s,
            from: self.last_position,
            to,
            yaw_from: wrap_angle(self.last_yaw),
            yaw_to: yaw,
            linear,
        };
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
        let segment = match self.state {
            PlanState::Stopped => {
                self.last_position = state.position;
                self.last_velocity = state.velocity;
                self.last_yaw = state.yaw();
                return Some(Setpoint::default());
            }
            PlanState::Flying(s) | PlanState::Landing(s) => s,
        };
        let (point, done) = segment.eval(now_s);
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

    #[test]
    fn profile_has_zero_end_derivatives() {
        for u in [0.0, 1.0] {
            let [_, d1, d2, d3] = profile(u, false);
            assert!(
                d1.abs() < 1e-12 && d2.abs() < 1e-9 && d3.abs() < 1e-9,
                "u {u}"
            );
        }
        assert!((profile(1.0, false)[0] - 1.0).abs() < 1e-12);
        assert!((profile(0.5, false)[0] - 0.5).abs() < 1e-12);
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
