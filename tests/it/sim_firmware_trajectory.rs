//! The simulated firmware's stored trajectories driven by encoded CRTP bytes (virtual time):
//! pieces written into the trajectory memory over port 4 (cflib's 24-byte chunks, each
//! answered ok), defined and started over port 8, are flown as the firmware's
//! `piecewise_eval` does (checked against an independent closed-form evaluation: time
//! stretch, relative shift, piece hand-over, hold at the end); a write past the memory's
//! end is refused, and so is a write to another memory id; the memory list is a Crazyflie
//! 2.1's, the trajectory memory at id 1.

use firmware_protocol::wire::memory::{write_chunks, STATUS_EIO, STATUS_OK};
use firmware_protocol::wire::trajectory_memory::{TrajectoryPiece, PIECE_LEN};
use firmware_protocol::wire::{DefineTrajectory, Downlink, StartTrajectory, TakeoffLand, Uplink};
use flockd::model::Vec3;
use flockd::sim::firmware::crtp::{MEMORIES, TRAJECTORY_MEMORY_ID};
use flockd::sim::firmware::{SimCrazyflie, SimFirmwareParams};
use flockd::transport::RadioAddress;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn hovering_drone() -> SimCrazyflie {
    let mut cf = SimCrazyflie::new(
        RadioAddress([0xE7, 0xE7, 0xE7, 0xE7, 0x09]),
        Vec3::new(0.0, 0.0, 0.0),
        SimFirmwareParams::default(),
        ChaCha8Rng::seed_from_u64(5),
    );
    cf.run_ms(100);
    send(
        &mut cf,
        Uplink::Takeoff(TakeoffLand {
            group_mask: 0,
            height: 1.0,
            yaw: 0.0,
            use_current_yaw: false,
            duration: 2.0,
        }),
    );
    cf.run_ms(3000);
    cf
}

/// Hand one packet to the firmware; returns the answers that came down.
fn send(cf: &mut SimCrazyflie, packet: Uplink) -> Vec<Downlink> {
    cf.handle_crtp(&packet.to_bytes().expect("test packets encode"));
    let mut answers = Vec::new();
    for _ in 0..8 {
        let ack = cf.handle_uplink(&[0xFF]);
        match Downlink::parse(&ack).expect("valid downlink") {
            Downlink::Null => break,
            Downlink::HlAnswer(a) => {
                assert_eq!(a.errno, 0, "answer {a:?}");
                answers.push(Downlink::HlAnswer(a));
            }
            other => answers.push(other),
        }
    }
    answers
}

/// Two pieces: a curve in x, y and z over 0.6 s, then a slower one over 0.4 s that starts
/// where the first ends (the firmware does not check; the test does not need it).
fn pieces() -> [TrajectoryPiece; 2] {
    let first = TrajectoryPiece {
        axes: [
            [0.5, 0.8, -0.3, 0.2, 0.05, -0.02, 0.01, 0.003],
            [-0.2, 0.1, 0.4, -0.25, 0.06, 0.0, -0.01, 0.002],
            [1.2, 0.0, 0.1, -0.05, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ],
        duration: 0.6,
    };
    let second = TrajectoryPiece {
        axes: [
            [0.9, 0.2, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.1, -0.3, 0.0, 0.05, 0.0, 0.0, 0.0, 0.0],
            [1.25, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.18, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ],
        duration: 0.4,
    };
    [first, second]
}

/// Σ c_k (τ/s)^k and its τ-derivative, in f64 from the f32 coefficients.
fn closed_form(c: &[f32; 8], tau: f64, s: f64) -> (f64, f64) {
    let u = tau / s;
    let p = (0..8).map(|k| f64::from(c[k]) * u.powi(k as i32)).sum();
    let v = (1..8)
        .map(|k| k as f64 * f64::from(c[k]) * u.powi(k as i32 - 1) / s)
        .sum();
    (p, v)
}

/// Where the stored trajectory is at `tau` after its start (absolute, before the shift),
/// with its velocity; past the end, the last piece's end at rest.
fn expected(pieces: &[TrajectoryPiece; 2], tau: f64, s: f64) -> (Vec3, Vec3) {
    let mut local = tau;
    for piece in pieces {
        let span = f64::from(piece.duration) * s;
        if local <= span {
            let axis = |i: usize| closed_form(&piece.axes[i], local, s);
            let (x, y, z) = (axis(0), axis(1), axis(2));
            return (Vec3::new(x.0, y.0, z.0), Vec3::new(x.1, y.1, z.1));
        }
        local -= span;
    }
    let last = &pieces[1];
    let d = f64::from(last.duration);
    let axis = |i: usize| closed_form(&last.axes[i], d, 1.0).0;
    (Vec3::new(axis(0), axis(1), axis(2)), Vec3::zeros())
}

fn upload(cf: &mut SimCrazyflie, offset: u32, pieces: &[TrajectoryPiece]) {
    let bytes: Vec<u8> = pieces.iter().flat_map(|p| p.to_bytes()).collect();
    let writes: Vec<_> = write_chunks(TRAJECTORY_MEMORY_ID, offset, &bytes).collect();
    assert_eq!(writes.len(), (PIECE_LEN * pieces.len()).div_ceil(24));
    for w in writes {
        let answers = send(cf, Uplink::MemoryWrite(w.clone()));
        let ok = answers.iter().any(|a| {
            matches!(a, Downlink::MemoryWriteAnswer(r)
                if r.address == w.address && r.memory_id == TRAJECTORY_MEMORY_ID && r.status == STATUS_OK)
        });
        assert!(ok, "write at {} answered {answers:?}", w.address);
    }
}

#[test]
fn an_uploaded_trajectory_is_flown_as_the_firmware_evaluates_it() {
    let mut cf = hovering_drone();
    let pieces = pieces();
    let offset = 2 * PIECE_LEN as u32;
    upload(&mut cf, offset, &pieces);
    send(
        &mut cf,
        Uplink::DefineTrajectory(DefineTrajectory {
            trajectory_id: 4,
            location: 1,
            trajectory_type: 0,
            offset,
            n_pieces: 2,
        }),
    );
    // Let the hover setpoint settle on a 10 ms boundary, then start relative, 1.25× slower.
    cf.run_ms(10 - cf.now_ms() % 10);
    let here = cf.commander().setpoint().position;
    let scale = 1.25;
    send(
        &mut cf,
        Uplink::StartTrajectory(StartTrajectory {
            group_mask: 0,
            relative_position: true,
            relative_yaw: false,
            reversed: false,
            trajectory_id: 4,
            time_scale: scale as f32,
        }),
    );
    let t0 = cf.now_ms();
    let shift = here - expected(&pieces, 0.0, scale).0;
    let total_ms = ((0.6 + 0.4) * scale * 1000.0) as u64;
    let mut checked = 0;
    for _ in 0..total_ms + 300 {
        cf.step_tick();
        let now = cf.now_ms();
        // The HL commander evaluates at ticks that are multiples of 10 ms; the setpoint
        // seen after tick `now - 1` ran is the evaluation at `now - 1` rounded down to 10.
        let evaluated = (now - 1) / 10 * 10;
        if evaluated < t0 {
            continue;
        }
        let tau = (evaluated - t0) as f64 / 1000.0;
        let (p, v) = expected(&pieces, tau, scale);
        let sp = cf.commander().setpoint();
        assert!(
            (sp.position - (p + shift)).norm() < 1e-5,
            "τ {tau}: {} vs {}",
            sp.position,
            p + shift
        );
        assert!(
            (sp.velocity - v).norm() < 1e-4,
            "τ {tau}: {} vs {v}",
            sp.velocity
        );
        checked += 1;
    }
    assert!(checked > 1000, "{checked}");
    // Ended: holds the last piece's end, at rest.
    assert!(cf.high_level().is_finished());
}

#[test]
fn a_write_past_the_memory_end_is_refused_and_the_memory_is_listed() {
    let mut cf = hovering_drone();
    assert_eq!(
        write_status(&mut cf, TRAJECTORY_MEMORY_ID, 4096 - 8),
        Some(STATUS_EIO)
    );
    assert_eq!(
        write_status(&mut cf, TRAJECTORY_MEMORY_ID, 4096 - 12),
        Some(STATUS_OK)
    );
    // Memory 0 is the EEPROM, which the simulation does not model: refused.
    assert_eq!(write_status(&mut cf, 0, 0), Some(STATUS_EIO));
    // Memory count, then the details of each memory, as the firmware's `crtp_mem.c` sends
    // them; the trajectory memory is id 1.
    cf.handle_crtp(&[0x4C, 1]);
    assert_eq!(cf.handle_uplink(&[0xFF]), vec![0x4C, 1, 5]);
    cf.handle_crtp(&[0x4C, 2, 1]);
    assert_eq!(
        cf.handle_uplink(&[0xFF]),
        vec![0x4C, 2, 1, 0x12, 0x00, 0x10, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    );
    for (id, &(memory_type, size)) in MEMORIES.iter().enumerate() {
        let answers = send(
            &mut cf,
            Uplink::MemoryInfoQuery {
                memory_id: id as u8,
            },
        );
        assert!(
            matches!(&answers[..], [Downlink::MemoryInfo(i)]
                if usize::from(i.memory_id) == id && i.memory_type == memory_type
                    && i.size == size && i.serial == [0; 8]),
            "{id}: {answers:?}"
        );
    }
    assert_eq!(MEMORIES[usize::from(TRAJECTORY_MEMORY_ID)].0, 0x12);
    // Past the count: no answer (the firmware halts on its ASSERT).
    let answers = send(&mut cf, Uplink::MemoryInfoQuery { memory_id: 5 });
    assert!(answers.is_empty(), "{answers:?}");
}

/// The memory list of a drone whose trajectory memory is `trajectory_memory`, read as a
/// client reads it: the count, then each id's type and size.
fn listed_memories(trajectory_memory: Option<u8>) -> (SimCrazyflie, Vec<(u8, u32)>) {
    let params = SimFirmwareParams {
        trajectory_memory,
        ..SimFirmwareParams::default()
    };
    let mut cf = SimCrazyflie::new(
        RadioAddress([0xE7, 0xE7, 0xE7, 0xE7, 0x0A]),
        Vec3::zeros(),
        params,
        ChaCha8Rng::seed_from_u64(6),
    );
    cf.run_ms(10);
    let count = match &send(&mut cf, Uplink::MemoryCountQuery)[..] {
        [Downlink::MemoryCount { count }] => *count,
        other => panic!("{other:?}"),
    };
    let list = (0..count)
        .map(
            |memory_id| match &send(&mut cf, Uplink::MemoryInfoQuery { memory_id })[..] {
                [Downlink::MemoryInfo(i)] if i.memory_id == memory_id => (i.memory_type, i.size),
                other => panic!("{memory_id}: {other:?}"),
            },
        )
        .collect();
    (cf, list)
}

/// The status the simulated firmware answers a 12-byte write to memory `memory_id` at
/// `address` with.
fn write_status(cf: &mut SimCrazyflie, memory_id: u8, address: u32) -> Option<u8> {
    let w = write_chunks(memory_id, address, &[1u8; 12]).next().unwrap();
    send(cf, Uplink::MemoryWrite(w))
        .iter()
        .find_map(|a| match a {
            Downlink::MemoryWriteAnswer(r) => Some(r.status),
            _ => None,
        })
}

#[test]
fn the_trajectory_memory_can_be_listed_at_another_id_or_not_at_all() {
    // Moved to id 3: the other memories keep their order around it, and only id 3 takes
    // trajectory bytes.
    let (mut cf, list) = listed_memories(Some(3));
    let types: Vec<u8> = list.iter().map(|m| m.0).collect();
    assert_eq!(types, [0x00, 0x15, 0x19, 0x12, 0x20]);
    assert_eq!(list[3], MEMORIES[usize::from(TRAJECTORY_MEMORY_ID)]);
    assert_eq!(write_status(&mut cf, 3, 0), Some(STATUS_OK));
    assert_eq!(
        write_status(&mut cf, TRAJECTORY_MEMORY_ID, 0),
        Some(STATUS_EIO)
    );
    // Left out: four memories, none of the trajectory type, and every write refused.
    let (mut cf, list) = listed_memories(None);
    assert_eq!(list.len(), MEMORIES.len() - 1);
    assert!(list.iter().all(|m| m.0 != 0x12), "{list:?}");
    for id in 0..=MEMORIES.len() as u8 {
        assert_eq!(write_status(&mut cf, id, 0), Some(STATUS_EIO), "{id}");
    }
    // The default is the Crazyflie 2.1's list.
    assert_eq!(listed_memories(Some(TRAJECTORY_MEMORY_ID)).1, MEMORIES);
}
