//! Mocap fixtures: polling a live source until frames arrive, a frame of one moving body,
//! and the QTM payload the fuzzer found.

use std::time::{Duration, Instant};

use flockd::mocap::{BodySample, MocapFrame, MocapSource};
use flockd::model::Vec3;

/// The fuzzer's reproducer (hex): a QTM data payload that aborts the `qualisys` crate's
/// decoder (0.2.1). flockd's own checks must reject it with an error.
pub const QUALISYS_REPRODUCER: &str = "5d85969696969696969696969600000016000000000000100040003b00ff00ff00003000ff004d000000030000000100000000000000250000b4000000000000000000020000000000004c000000565656565696969696964496000100000000000400160000000010008d4025252525003b00ff00ff000000252525";

/// Polls `source` (clock: time since `start`) until `want` frames came out or 10 s passed.
pub fn collect(source: &mut dyn MocapSource, start: Instant, want: usize) -> Vec<MocapFrame> {
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut out = Vec::new();
    while out.len() < want && Instant::now() < deadline {
        out.extend(source.poll(start.elapsed()).unwrap());
        std::thread::sleep(Duration::from_millis(2));
    }
    out
}

/// Frame `i` of one body, `cf1`, moving 1 cm per frame along x at 1 m height, received
/// 10 ms apart.
pub fn moving_frame(i: u64) -> MocapFrame {
    MocapFrame {
        frame_number: i,
        source_time_s: None,
        received_at: Duration::from_millis(10 * i),
        bodies: vec![BodySample {
            name: "cf1".into(),
            id: None,
            position: Vec3::new(i as f64 * 0.01, 0.0, 1.0),
            orientation: None,
            tracked: true,
        }],
    }
}
