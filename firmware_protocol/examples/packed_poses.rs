//! Encodes mocap poses of a swarm as packed-pose broadcasts (two drones per packet) and
//! packed positions (four per packet), as the station sends them.
//!
//! `cargo run -p firmware_protocol --example packed_poses`

use firmware_protocol::wire::localization::{MAX_PACKED_POSES, MAX_PACKED_POSITIONS};
use firmware_protocol::wire::{
    ExtPosePacked, ExtPositionPacked, PackedPose, PackedPosition, Uplink,
};

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

pub fn main() {
    // Five drones on a line; each id is the low byte of that drone's radio address.
    let poses: Vec<PackedPose> = (1..=5u8)
        .map(|id| PackedPose {
            id,
            position: [f32::from(id) * 0.5, 0.0, 1.0],
            quaternion: [0.0, 0.0, 0.0, 1.0],
        })
        .collect();

    for chunk in poses.chunks(MAX_PACKED_POSES) {
        let packet = Uplink::ExtPosePacked(ExtPosePacked {
            items: chunk.to_vec(),
        });
        let bytes = packet.to_bytes().expect("at most two finite poses fit");
        let ids: Vec<u8> = chunk.iter().map(|p| p.id).collect();
        println!("{} for drones {ids:?}: {}", packet.kind(), hex(&bytes));
    }

    let positions: Vec<PackedPosition> = poses
        .iter()
        .map(|p| PackedPosition {
            id: p.id,
            position: p.position,
        })
        .collect();
    for chunk in positions.chunks(MAX_PACKED_POSITIONS) {
        let packet = Uplink::ExtPositionPacked(ExtPositionPacked {
            items: chunk.to_vec(),
        });
        println!(
            "{}: {}",
            packet.kind(),
            hex(&packet.to_bytes().expect("fits"))
        );
    }

    // Too many items is an error naming the field, never a truncated packet.
    let too_many = Uplink::ExtPosePacked(ExtPosePacked {
        items: poses[..3].to_vec(),
    });
    println!("three poses: {}", too_many.to_bytes().unwrap_err());
}
