//! Shared value types: drone identity, poses, states and time, mocap frames, radio
//! addresses and send outcomes — everything the pure layers (`flocking`, `sim`, `station`)
//! share with the edges, so they import only this module and `firmware_protocol`.
//!
//! Contract: every pure module (flocking, sim, station core) takes time as an argument —
//! `now: Duration` measured from the start of the run (virtual in `sim`/`replay`, wall-clock
//! in `fly`) and `dt: f64` seconds for integration steps. Nothing here reads a clock.
//! World frame: metres, z up (ENU-like), quaternions body→world, Hamilton convention.

mod link;
mod mocap;
mod poly7;
mod saturating;

pub use link::{Ack, Destination, RadioAddress, SendOutcome};
pub use mocap::{BodySample, MocapFrame};
pub use poly7::Poly7;
pub use saturating::{saturating_count, saturating_millis, saturating_secs};

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// 3-vector in SI units (m, m/s, m/s², rad/s).
pub type Vec3 = Vector3<f64>;
/// Unit quaternion, body → world.
pub type Quat = UnitQuaternion<f64>;

/// Index of a drone in the configured swarm (position in the config's `drones` list).
/// Stable for a run; used as the robot index by the planner and in recordings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct DroneIndex(pub usize);

/// Position and attitude of a rigid body in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Vec3,
    pub orientation: Quat,
}

impl Pose {
    pub fn from_position(position: Vec3) -> Self {
        Self {
            position,
            orientation: Quat::identity(),
        }
    }
}

/// Kinematic state of one robot as the planner sees it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KinematicState {
    pub position: Vec3,
    pub velocity: Vec3,
}

/// A full-state setpoint in SI units (what port 7 type 6 carries).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FullStateSetpoint {
    pub position: Vec3,
    pub velocity: Vec3,
    pub acceleration: Vec3,
    pub orientation: Quat,
    /// Body rates, rad/s.
    pub angular_rate: Vec3,
}

impl FullStateSetpoint {
    /// Hold `position` with zero velocity/acceleration and the given yaw (rad).
    pub fn hold(position: Vec3, yaw: f64) -> Self {
        Self {
            position,
            velocity: Vec3::zeros(),
            acceleration: Vec3::zeros(),
            orientation: Quat::from_euler_angles(0.0, 0.0, yaw),
            angular_rate: Vec3::zeros(),
        }
    }
}
