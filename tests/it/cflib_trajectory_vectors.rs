//! The station's trajectory-memory uploads byte for byte against cflib's own encoders
//! (`scripts/cflib_trajectory_vectors.py`: `Poly4D.pack` and cflib's memory write
//! request): a whole piece written into either slot, and the partial upload (x, y, z
//! coefficients only) the station sends once a slot holds a piece, to a trajectory memory
//! of id 1 (a Crazyflie 2.1's, as the simulated firmware lists it).
//!
//! Skips (with a message) only when Python or cflib is missing outside CI; under CI
//! (`CI` set) it fails instead, since `.ci/run` installs cflib.

use crate::common::python::run_cflib_script;
use firmware_protocol::wire::Uplink;
use flockd::model::Vec3;
use flockd::station::onboard_piece::{fit_piece, slot_offset, slot_writes, MotionState};
use serde_json::{json, Value};

/// cflib's packets for `job`, or `None` (skipped) when cflib cannot be imported outside CI.
fn cflib_packets(job: &Value) -> Option<Vec<Vec<String>>> {
    let answer = run_cflib_script(
        "cflib_trajectory_vectors.py",
        "cflib_trajectory_vectors",
        job,
    )?;
    Some(
        answer["uploads"]
            .as_array()
            .expect("uploads")
            .iter()
            .map(|u| {
                u.as_array()
                    .expect("packets")
                    .iter()
                    .map(|p| p.as_str().expect("hex").to_string())
                    .collect()
            })
            .collect(),
    )
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn station_uploads_match_cflib_byte_for_byte() {
    let from = MotionState {
        position: Vec3::new(0.31, -1.2, 1.0),
        velocity: Vec3::new(0.25, 0.1, 0.0),
        acceleration: Vec3::new(-0.4, 0.2, 0.0),
    };
    let to = MotionState {
        position: Vec3::new(0.38, -1.17, 1.0),
        velocity: Vec3::new(0.1, 0.2, 0.0),
        acceleration: Vec3::new(-0.3, 0.25, 0.0),
    };
    let piece = fit_piece(&from, &to, 0.3, 0.5);
    let axis = |i: usize| piece.axes[i].iter().map(|&c| json!(c)).collect::<Vec<_>>();
    let json_piece = json!({
        "x": axis(0), "y": axis(1), "z": axis(2), "yaw": axis(3), "duration": piece.duration
    });
    let partial = &piece.to_bytes()[..96];
    let memory_id = flockd::sim::firmware::crtp::TRAJECTORY_MEMORY_ID;
    let job = json!({"memory_id": memory_id, "uploads": [
        {"address": slot_offset(0), "pieces": [json_piece.clone()]},
        {"address": slot_offset(1), "pieces": [json_piece]},
        {"address": slot_offset(1), "data_hex": hex(partial)},
    ]});
    let Some(expected) = cflib_packets(&job) else {
        return;
    };
    let ours = [
        slot_writes(&piece, memory_id, 0, true),
        slot_writes(&piece, memory_id, 1, true),
        slot_writes(&piece, memory_id, 1, false),
    ];
    for (upload, (mine, theirs)) in ours.iter().zip(&expected).enumerate() {
        let mine: Vec<String> = mine
            .iter()
            .map(|w| hex(&Uplink::MemoryWrite(w.clone()).to_bytes().expect("encodes")))
            .collect();
        assert_eq!(&mine, theirs, "upload {upload}");
    }
    assert_eq!(expected.iter().map(Vec::len).collect::<Vec<_>>(), [6, 6, 4]);
}
