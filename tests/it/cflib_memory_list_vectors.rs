//! The trajectory memory's discovery byte for byte against cflib's memory subsystem
//! (`scripts/cflib_memory_list_vectors.py` runs cflib's `Memory.refresh` against the
//! simulated firmware's answers): the station's count and details requests are the
//! packets cflib sends, and the simulated Crazyflie 2.1's answers (`crtp_mem.c`'s layout)
//! are read by cflib as the memory list the simulation models, the trajectory memory at
//! id 1; the station's decoder reads the same answers the same way.
//!
//! Skips (with a message) only when Python or cflib is missing outside CI; under CI
//! (`CI` set) it fails instead, since `.ci/run` installs cflib.

use crate::common::python::run_cflib_script;
use flockd::model::Vec3;
use flockd::sim::firmware::crtp::{MEMORIES, TRAJECTORY_MEMORY_ID};
use flockd::sim::firmware::{SimCrazyflie, SimFirmwareParams};
use flockd::station::intent::{Answer, Intent};
use flockd::station::packets::{decode_answer, encode};
use flockd::transport::RadioAddress;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Map, Value};

/// cflib's run against `answers`, or `None` (skipped) when cflib cannot be imported
/// outside CI.
fn cflib_refresh(answers: &Map<String, Value>) -> Option<Value> {
    run_cflib_script(
        "cflib_memory_list_vectors.py",
        "cflib_memory_list_vectors",
        &json!({ "answers": answers }),
    )
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The simulated firmware's answer to `request` (riding on the next ack).
fn sim_answer(cf: &mut SimCrazyflie, request: &[u8]) -> Vec<u8> {
    cf.handle_crtp(request);
    cf.handle_uplink(&[0xFF])
}

#[test]
fn the_memory_list_matches_cflib_byte_for_byte() {
    let mut cf = SimCrazyflie::new(
        RadioAddress([0xE7, 0xE7, 0xE7, 0xE7, 0x01]),
        Vec3::zeros(),
        SimFirmwareParams::default(),
        ChaCha8Rng::seed_from_u64(1),
    );
    cf.run_ms(10);
    // The station's requests: the count, then the details of every listed id.
    let mut requests = vec![encode(&Intent::MemoryCount).expect("encodes")];
    for id in 0..MEMORIES.len() as u8 {
        requests.push(encode(&Intent::MemoryInfo { id }).expect("encodes"));
    }
    let mut answers = Map::new();
    for request in &requests {
        let answer = sim_answer(&mut cf, request);
        answers.insert(hex(request), Value::String(hex(&answer)));
    }
    // The station reads the count and each memory as cflib will.
    assert_eq!(
        decode_answer(&sim_answer(&mut cf, &requests[0])),
        Answer::MemoryCount {
            count: MEMORIES.len() as u8
        }
    );
    for (id, &(memory_type, size)) in MEMORIES.iter().enumerate() {
        let answer = decode_answer(&sim_answer(&mut cf, &requests[id + 1]));
        assert_eq!(
            answer,
            Answer::MemoryInfo {
                id: id as u8,
                memory_type,
                size
            }
        );
    }
    let Some(run) = cflib_refresh(&answers) else {
        return;
    };
    let sent: Vec<String> = run["sent"]
        .as_array()
        .expect("sent")
        .iter()
        .map(|p| p.as_str().expect("hex").to_string())
        .collect();
    let ours: Vec<String> = requests.iter().map(|r| hex(r)).collect();
    assert_eq!(sent, ours, "cflib's requests against the station's");
    assert_eq!(run["done"], json!(true), "cflib finished its refresh");
    let listed: Vec<(u64, u64, u64)> = run["memories"]
        .as_array()
        .expect("memories")
        .iter()
        .map(|m| {
            let field = |k: &str| m[k].as_u64().expect("number");
            (field("id"), field("type"), field("size"))
        })
        .collect();
    let expected: Vec<(u64, u64, u64)> = MEMORIES
        .iter()
        .enumerate()
        .map(|(id, &(t, size))| (id as u64, u64::from(t), u64::from(size)))
        .collect();
    assert_eq!(listed, expected);
    // cflib's `TYPE_TRAJ` (0x12) is at the id the simulation gives it, not 0.
    assert_eq!(listed[usize::from(TRAJECTORY_MEMORY_ID)].1, 0x12);
    assert_ne!(TRAJECTORY_MEMORY_ID, 0);
}
