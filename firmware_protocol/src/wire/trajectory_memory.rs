//! The high-level commander's trajectory memory: the bytes a drone flies a stored
//! trajectory from (written over port 4, [`super::memory`]).
//!
//! Firmware facts (`crtp_commander_high_level.c`, `pptraj.h`): the memory is
//! [`TRAJECTORY_MEMORY_SIZE`] = 4096 bytes, listed with type [`MEMORY_TYPE_TRAJECTORY`]
//! (0x12); an uncompressed (poly4d) trajectory is `n_pieces` consecutive pieces from the
//! offset given to `define_trajectory`. A piece is packed, little-endian:
//! 8 `f32` coefficients of x, then of y, z and yaw (coefficient k multiplies t^k, t in s
//! from the piece start, yaw in rad), then the `f32` duration in s: [`PIECE_LEN`] = 132
//! bytes (cflib's `Poly4D.pack` writes the same). The firmware reads the pieces from the
//! memory while it flies them, so a running trajectory's bytes must not be overwritten.

use super::ParseError;

/// Bytes of the trajectory memory.
pub const TRAJECTORY_MEMORY_SIZE: u32 = 4096;
/// Memory type of the trajectory memory in the drone's memory list.
pub const MEMORY_TYPE_TRAJECTORY: u8 = 0x12;
/// Coefficients per axis polynomial.
pub const COEFFICIENTS: usize = 8;
/// Bytes of one axis polynomial.
pub const AXIS_LEN: usize = 4 * COEFFICIENTS;
/// Bytes of one piece: four axis polynomials and the duration.
pub const PIECE_LEN: usize = 4 * AXIS_LEN + 4;
/// `define_trajectory` location of the trajectory memory.
pub const LOCATION_MEMORY: u8 = 1;
/// `define_trajectory` type of uncompressed pieces.
pub const TYPE_POLY4D: u8 = 0;

/// One piece: x, y, z, yaw polynomials (index 0..4) over `duration` seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrajectoryPiece {
    /// Coefficients of t^0..t^7 of x, y, z (m) and yaw (rad).
    pub axes: [[f32; COEFFICIENTS]; 4],
    /// Seconds.
    pub duration: f32,
}

impl TrajectoryPiece {
    /// The packed bytes as the firmware stores them.
    pub fn to_bytes(&self) -> [u8; PIECE_LEN] {
        let mut out = [0u8; PIECE_LEN];
        let floats = self
            .axes
            .iter()
            .flatten()
            .chain(core::iter::once(&self.duration));
        for (slot, v) in out.chunks_exact_mut(4).zip(floats) {
            slot.copy_from_slice(&v.to_le_bytes());
        }
        out
    }

    /// The piece stored at the start of `bytes` (which must hold [`PIECE_LEN`] bytes).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ParseError> {
        let bytes = bytes.get(..PIECE_LEN).ok_or(ParseError::Truncated {
            kind: "trajectory_piece",
            offset: bytes.len(),
            needed: PIECE_LEN - bytes.len(),
        })?;
        let mut floats = bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]));
        let mut piece = TrajectoryPiece::default();
        for axis in piece.axes.iter_mut() {
            for c in axis.iter_mut() {
                *c = floats.next().unwrap_or(0.0);
            }
        }
        piece.duration = floats.next().unwrap_or(0.0);
        Ok(piece)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_piece_round_trips_through_its_bytes() {
        let mut piece = TrajectoryPiece {
            duration: 0.3,
            ..TrajectoryPiece::default()
        };
        for (a, axis) in piece.axes.iter_mut().enumerate() {
            for (k, c) in axis.iter_mut().enumerate() {
                *c = (a * 10 + k) as f32 * 0.5 - 3.0;
            }
        }
        let bytes = piece.to_bytes();
        assert_eq!(&bytes[..4], &(-3.0f32).to_le_bytes());
        assert_eq!(&bytes[128..], &0.3f32.to_le_bytes());
        assert_eq!(TrajectoryPiece::from_bytes(&bytes), Ok(piece));
        assert!(TrajectoryPiece::from_bytes(&bytes[..131]).is_err());
    }
}
