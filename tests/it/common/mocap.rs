//! Mocap fixtures: polling a live source until frames arrive, and the QTM payload the
//! fuzzer found.

use std::time::{Duration, Instant};

use flockd::mocap::{MocapFrame, MocapSource};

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
