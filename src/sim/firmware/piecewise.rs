//! The high-level commander's trajectory memory and the stored trajectories it flies
//! (the firmware's `crtp_commander_high_level.c` memory handler and definitions, and
//! `pptraj.c`'s `piecewise_eval`).
//!
//! Contract:
//! - [`TrajectoryMemory`] is the firmware's 4096-byte trajectory memory: a write inside it
//!   is copied byte for byte, one reaching past its end is refused whole (the firmware's
//!   EIO). Definitions (31 ids) record location, type, offset and piece count; an id out
//!   of range is refused (ENOEXEC), as `define_trajectory` does.
//! - A started trajectory ([`StoredTrajectory`]) reads its pieces **from the memory at
//!   every evaluation** (the firmware keeps a pointer into the memory), so bytes written
//!   while it runs change what it flies.
//! - Evaluation at firmware time t (`piecewise_eval`): τ = t − t_begin; walk the pieces,
//!   subtracting each `duration · timescale`, to the first with τ ≤ `duration · timescale`;
//!   evaluate that piece with its time stretched by `timescale` (coefficient k divided by
//!   timescale^k); rotate position, velocity and acceleration about z by `shift_yaw`, add
//!   `shift` to the position and `shift_yaw` to the yaw. Past the last piece: the last
//!   piece (not stretched) at its own duration, transformed the same way, with zero
//!   velocity, acceleration, jerk and yaw rate.
//! - Relative start (`plan_start_trajectory`): `shift` is the last setpoint minus the
//!   trajectory's position at its start; with relative yaw, `shift_yaw` is the shortest
//!   signed angle from the trajectory's start yaw to the last setpoint's yaw. Absolute:
//!   both 0. Reversed trajectories and compressed pieces are not modelled (refused with
//!   ENOEXEC by the commander).

use firmware_protocol::wire::trajectory_memory::{
    TrajectoryPiece, LOCATION_MEMORY, PIECE_LEN, TRAJECTORY_MEMORY_SIZE, TYPE_POLY4D,
};

use crate::model::Vec3;
use crate::sim::firmware::high_level::{plan_point, wrap_angle, PlanPoint, Poly7};

/// Trajectory ids the firmware can define.
pub const TRAJECTORY_DEFINITIONS: usize = 31;

/// Where a defined trajectory is (the firmware's `trajectoryDescription`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrajectoryDefinition {
    pub location: u8,
    pub trajectory_type: u8,
    pub offset: u32,
    pub n_pieces: u8,
}

impl TrajectoryDefinition {
    /// Whether the simulation can fly it: uncompressed pieces in the trajectory memory.
    pub fn is_poly4d_in_memory(&self) -> bool {
        self.location == LOCATION_MEMORY && self.trajectory_type == TYPE_POLY4D
    }
}

/// The trajectory memory and the definitions table.
#[derive(Debug, Clone)]
pub struct TrajectoryMemory {
    bytes: Vec<u8>,
    definitions: [Option<TrajectoryDefinition>; TRAJECTORY_DEFINITIONS],
}

impl Default for TrajectoryMemory {
    fn default() -> Self {
        Self {
            bytes: vec![0; TRAJECTORY_MEMORY_SIZE as usize],
            definitions: [None; TRAJECTORY_DEFINITIONS],
        }
    }
}

impl TrajectoryMemory {
    /// Copy `data` to `address`; false (nothing written) when it does not fit.
    pub fn write(&mut self, address: u32, data: &[u8]) -> bool {
        let start = address as usize;
        match start
            .checked_add(data.len())
            .and_then(|end| self.bytes.get_mut(start..end))
        {
            Some(dst) => {
                dst.copy_from_slice(data);
                true
            }
            None => false,
        }
    }

    /// The bytes at `address`, if inside the memory.
    pub fn read(&self, address: u32, len: usize) -> Option<&[u8]> {
        let start = address as usize;
        self.bytes.get(start..start.checked_add(len)?)
    }

    /// Record a definition; false for an id out of range.
    pub fn define(&mut self, id: u8, definition: TrajectoryDefinition) -> bool {
        match self.definitions.get_mut(usize::from(id)) {
            Some(slot) => {
                *slot = Some(definition);
                true
            }
            None => false,
        }
    }

    pub fn definition(&self, id: u8) -> Option<TrajectoryDefinition> {
        self.definitions.get(usize::from(id)).copied().flatten()
    }

    /// Piece `index` of a trajectory at `offset`, as the firmware reads it (bytes outside
    /// the memory read as a zero piece).
    fn piece(&self, offset: u32, index: usize) -> TrajectoryPiece {
        let at = offset as usize + index * PIECE_LEN;
        self.bytes
            .get(at..at + PIECE_LEN)
            .and_then(|b| TrajectoryPiece::from_bytes(b).ok())
            .unwrap_or_default()
    }
}

/// A started stored trajectory (the firmware's `piecewise_traj` pointing into memory).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StoredTrajectory {
    pub t_begin: f64,
    pub timescale: f64,
    pub offset: u32,
    pub n_pieces: u8,
    pub shift: Vec3,
    pub shift_yaw: f64,
}

/// A piece's polynomials with time stretched by `s`.
fn stretched(piece: &TrajectoryPiece, s: f64) -> [Poly7; 4] {
    piece.axes.map(|axis| {
        let mut coefficients = [0.0; 8];
        let mut scale = 1.0;
        for (c, &a) in coefficients.iter_mut().zip(axis.iter()) {
            *c = f64::from(a) * scale;
            scale /= s;
        }
        Poly7 { coefficients }
    })
}

impl StoredTrajectory {
    /// Start `definition` at `t_begin`; `from` (position, yaw) is the last setpoint, used
    /// when relative (see the module docs).
    pub fn start(
        memory: &TrajectoryMemory,
        definition: &TrajectoryDefinition,
        t_begin: f64,
        timescale: f64,
        relative: Option<(Vec3, f64, bool)>,
    ) -> Self {
        let mut trajectory = Self {
            t_begin,
            timescale,
            offset: definition.offset,
            n_pieces: definition.n_pieces,
            shift: Vec3::zeros(),
            shift_yaw: 0.0,
        };
        if let Some((position, yaw, relative_yaw)) = relative {
            let (init, _) = trajectory.eval(memory, t_begin);
            trajectory.shift = position - init.position;
            if relative_yaw {
                let from = wrap_angle(init.yaw);
                trajectory.shift_yaw = wrap_angle(wrap_angle(yaw) - from);
            }
        }
        trajectory
    }

    /// Total duration on the firmware's clock, s.
    pub fn duration(&self, memory: &TrajectoryMemory) -> f64 {
        (0..usize::from(self.n_pieces))
            .map(|i| f64::from(memory.piece(self.offset, i).duration) * self.timescale)
            .sum()
    }

    /// The trajectory at firmware time `t` and whether it has ended.
    pub fn eval(&self, memory: &TrajectoryMemory, t: f64) -> (PlanPoint, bool) {
        let mut tau = t - self.t_begin;
        let n = usize::from(self.n_pieces);
        for i in 0..n {
            let piece = memory.piece(self.offset, i);
            let span = f64::from(piece.duration) * self.timescale;
            if tau <= span {
                let point = plan_point(&stretched(&piece, self.timescale), tau);
                return (self.transform(point), false);
            }
            tau -= span;
        }
        let last = memory.piece(self.offset, n.saturating_sub(1));
        let end = plan_point(&stretched(&last, 1.0), f64::from(last.duration));
        let end = self.transform(end);
        let point = PlanPoint {
            velocity: Vec3::zeros(),
            acceleration: Vec3::zeros(),
            jerk: Vec3::zeros(),
            yaw_rate: 0.0,
            ..end
        };
        (point, true)
    }

    /// The firmware's `traj_eval_transform`: rotate about z by `shift_yaw`, then shift.
    fn transform(&self, mut p: PlanPoint) -> PlanPoint {
        let rotation = wrap_angle(self.shift_yaw);
        let (s, c) = rotation.sin_cos();
        let rotate = |v: Vec3| Vec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z);
        p.position = rotate(p.position) + self.shift;
        p.velocity = rotate(p.velocity);
        p.acceleration = rotate(p.acceleration);
        p.yaw += rotation;
        p
    }
}
