//! Polynomial pieces for the drones' trajectory memories (`[streaming] mode =
//! "trajectory"`, `trajectory_command = "polynomial"`): the piece a drone flies for one
//! planning period, the station's replica of it, and the packets that put it onboard.
//!
//! Contract:
//! - A piece is four 7th-order polynomials (x, y, z, yaw) over [`PIECE_PERIODS`] planning
//!   periods, built with the firmware's no-jerk boundary conditions ([`Poly7::no_jerk`]):
//!   at its start the state the drone's commander is in then (position, velocity,
//!   acceleration of the piece it flies, from the replica), at its end the plan carried on
//!   from its last shaped sample at constant acceleration. When the start state lies on
//!   the plan (the plan is quadratic over the period) the piece *is* the plan: it passes the
//!   last shaped sample at the period end with the plan's velocity. Longer than one period
//!   so a late next piece finds the drone still moving along the plan; at its end the
//!   firmware holds the end point.
//! - The end state is kept safe: an end point outside the geofence is pulled back onto it
//!   at rest, an end speed above `max_speed` is scaled down (both flagged).
//! - Coefficients are rounded to `f32` before the replica uses them, so the replica is
//!   what the firmware evaluates.
//! - Memory: the pieces go to the drone's trajectory memory by the id its memory list gives
//!   it (the station discovers it during setup, see `station::flight`; on a Crazyflie 2.1
//!   it is 1, after the EEPROM); a memory smaller than [`SLOTS_LEN`] cannot be flown.
//! - Double buffering: each drone's memory holds two piece slots (trajectory ids 0 and 1 at
//!   offsets 0 and [`PIECE_LEN`]); a new piece goes into the slot the drone is **not**
//!   flying, then is started, so a running piece is never overwritten. The first piece in
//!   a slot is written whole (132 bytes, 6 packets); later ones only their x, y, z
//!   coefficients (96 bytes, 4 packets), since duration and yaw do not change. Both ids are
//!   defined once, before the first start.
//! - Pure: time is an argument.

use std::time::Duration;

use firmware_protocol::wire::memory::{write_chunks, MemoryWrite};
use firmware_protocol::wire::trajectory_memory::{
    TrajectoryPiece, AXIS_LEN, LOCATION_MEMORY, PIECE_LEN, TYPE_POLY4D,
};
use firmware_protocol::wire::{DefineTrajectory, StartTrajectory};

use crate::model::{FullStateSetpoint, Poly7, Vec3};
use crate::station::safety::{ClampReport, Limits};

/// A piece's duration in planning periods.
pub const PIECE_PERIODS: f64 = 1.5;

/// Bytes of the trajectory memory the two slots take.
pub const SLOTS_LEN: u32 = 2 * PIECE_LEN as u32;

/// Position, velocity, acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionState {
    pub position: Vec3,
    pub velocity: Vec3,
    pub acceleration: Vec3,
}

impl MotionState {
    /// The motion a setpoint commands (its position, velocity and acceleration).
    pub fn of_setpoint(sp: &FullStateSetpoint) -> Self {
        Self {
            position: sp.position,
            velocity: sp.velocity,
            acceleration: sp.acceleration,
        }
    }
}

/// A piece as the drone flies it (f32 coefficients), from `start` on the station clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnboardPiece {
    pub start: Duration,
    pub piece: TrajectoryPiece,
    /// The memory slot (and trajectory id) it is stored in.
    pub slot: u8,
}

impl OnboardPiece {
    /// What the firmware's setpoint is at `now`: the polynomials, then the end point at rest.
    pub fn state_at(&self, now: Duration) -> MotionState {
        let duration = f64::from(self.piece.duration);
        let t = now.saturating_sub(self.start).as_secs_f64();
        let axis = |i: usize| Poly7 {
            coefficients: self.piece.axes[i].map(f64::from),
        };
        let [x, y, z] = [axis(0), axis(1), axis(2)].map(|p| p.eval(t.min(duration)));
        let moving = t < duration;
        let d = |k: usize| {
            if moving || k == 0 {
                Vec3::new(x[k], y[k], z[k])
            } else {
                Vec3::zeros()
            }
        };
        MotionState {
            position: d(0),
            velocity: d(1),
            acceleration: d(2),
        }
    }
}

/// The piece from `from` (at the piece start) to `to` (at its end) over `duration`, with
/// a constant `yaw`.
pub fn fit_piece(from: &MotionState, to: &MotionState, duration: f64, yaw: f64) -> TrajectoryPiece {
    let axis = |i: usize| {
        Poly7::no_jerk(
            duration,
            from.position[i],
            from.velocity[i],
            from.acceleration[i],
            to.position[i],
            to.velocity[i],
            to.acceleration[i],
        )
        .coefficients
        .map(|c| c as f32)
    };
    let mut yaw_axis = [0.0f32; 8];
    yaw_axis[0] = yaw as f32;
    TrajectoryPiece {
        axes: [axis(0), axis(1), axis(2), yaw_axis],
        duration: duration as f32,
    }
}

/// The plan's last shaped sample `last` carried on for `h` seconds at its acceleration,
/// kept inside the geofence (at rest on it) and below `max_speed` (see the module docs).
pub fn carry_on(
    limits: &Limits,
    last: &MotionState,
    h: f64,
    clamped: &mut ClampReport,
) -> MotionState {
    let mut end = MotionState {
        position: last.position + last.velocity * h + last.acceleration * (h * h / 2.0),
        velocity: last.velocity + last.acceleration * h,
        acceleration: last.acceleration,
    };
    if !limits.contains(&end.position) {
        let mut p = end.position;
        for i in 0..3 {
            p[i] = p[i].clamp(limits.geofence_min[i], limits.geofence_max[i]);
        }
        end = MotionState {
            position: p,
            velocity: Vec3::zeros(),
            acceleration: Vec3::zeros(),
        };
        clamped.position = true;
    }
    let speed = end.velocity.norm();
    if speed > limits.max_speed && speed > 0.0 {
        end.velocity *= limits.max_speed / speed;
        clamped.reshaped = true;
    }
    end
}

/// Offset of `slot` in the trajectory memory.
pub fn slot_offset(slot: u8) -> u32 {
    u32::from(slot) * PIECE_LEN as u32
}

/// The definitions of both slots (trajectory id = slot, one piece each).
pub fn slot_definitions() -> [DefineTrajectory; 2] {
    [0u8, 1].map(|slot| DefineTrajectory {
        trajectory_id: slot,
        location: LOCATION_MEMORY,
        trajectory_type: TYPE_POLY4D,
        offset: slot_offset(slot),
        n_pieces: 1,
    })
}

/// The writes that put `piece` into `slot` of the trajectory memory `memory_id`: the whole
/// piece, or (`whole` false, the slot already holds this duration and yaw) only its x, y, z
/// coefficients.
pub fn slot_writes(
    piece: &TrajectoryPiece,
    memory_id: u8,
    slot: u8,
    whole: bool,
) -> Vec<MemoryWrite> {
    let bytes = piece.to_bytes();
    let len = if whole { PIECE_LEN } else { 3 * AXIS_LEN };
    write_chunks(memory_id, slot_offset(slot), &bytes[..len]).collect()
}

/// Start the piece in `slot` now, absolute, on the drone that receives it.
pub fn slot_start(slot: u8) -> StartTrajectory {
    StartTrajectory {
        group_mask: 0,
        relative_position: false,
        relative_yaw: false,
        reversed: false,
        trajectory_id: slot,
        time_scale: 1.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(p: Vec3, v: Vec3, a: Vec3) -> MotionState {
        MotionState {
            position: p,
            velocity: v,
            acceleration: a,
        }
    }

    #[test]
    fn a_piece_between_two_states_of_one_quadratic_is_that_quadratic() {
        let (p0, v0, a) = (
            Vec3::new(0.3, -1.0, 1.0),
            Vec3::new(0.4, 0.2, 0.0),
            Vec3::new(-0.5, 0.3, 0.0),
        );
        let d = 0.3;
        let at = |t: f64| state(p0 + v0 * t + a * (t * t / 2.0), v0 + a * t, a);
        let piece = fit_piece(&at(0.0), &at(d), d, 0.0);
        let onboard = OnboardPiece {
            start: Duration::from_secs(2),
            piece,
            slot: 1,
        };
        for ms in [0u64, 50, 100, 200, 299] {
            let t = ms as f64 / 1000.0;
            let s = onboard.state_at(Duration::from_secs(2) + Duration::from_millis(ms));
            let e = at(t);
            assert!(
                (s.position - e.position).norm() < 1e-5,
                "{ms}: {}",
                s.position
            );
            assert!(
                (s.velocity - e.velocity).norm() < 1e-4,
                "{ms}: {}",
                s.velocity
            );
        }
        // After its end the firmware holds the end point at rest.
        let after = onboard.state_at(Duration::from_secs(3));
        assert!((after.position - at(d).position).norm() < 1e-5);
        assert_eq!(after.velocity, Vec3::zeros());
    }

    #[test]
    fn the_end_state_stays_in_the_fence_and_below_the_speed_limit() {
        let limits = Limits {
            geofence_min: Vec3::new(-2.0, -2.0, 0.0),
            geofence_max: Vec3::new(2.0, 2.0, 2.0),
            max_speed: 1.0,
            max_acceleration: 3.0,
        };
        let mut clamped = ClampReport::default();
        let last = state(
            Vec3::new(1.9, 0.0, 1.0),
            Vec3::new(0.8, 0.0, 0.0),
            Vec3::zeros(),
        );
        let end = carry_on(&limits, &last, 0.2, &mut clamped);
        assert_eq!(end.position, Vec3::new(2.0, 0.0, 1.0));
        assert_eq!(end.velocity, Vec3::zeros());
        assert!(clamped.position);
        let mut clamped = ClampReport::default();
        let last = state(
            Vec3::zeros(),
            Vec3::new(0.9, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
        );
        let end = carry_on(&limits, &last, 0.1, &mut clamped);
        assert!((end.velocity.norm() - 1.0).abs() < 1e-12);
        assert!(clamped.reshaped);
    }

    #[test]
    fn slots_never_overlap_and_later_uploads_skip_duration_and_yaw() {
        let piece = fit_piece(
            &state(Vec3::zeros(), Vec3::zeros(), Vec3::zeros()),
            &state(Vec3::new(0.1, 0.0, 1.0), Vec3::zeros(), Vec3::zeros()),
            0.3,
            0.0,
        );
        let whole = slot_writes(&piece, 1, 1, true);
        assert_eq!(whole.len(), 6);
        assert_eq!(whole[0].address, 132);
        assert!(whole.iter().all(|w| w.memory_id == 1));
        let end = whole.last().map(|w| w.address as usize + w.data.len());
        assert_eq!(end, Some(264));
        let partial = slot_writes(&piece, 1, 0, false);
        assert_eq!(partial.len(), 4);
        assert_eq!(partial.iter().map(|w| w.data.len()).sum::<usize>(), 96);
        let defs = slot_definitions();
        assert_eq!((defs[0].offset, defs[1].offset), (0, 132));
    }
}
