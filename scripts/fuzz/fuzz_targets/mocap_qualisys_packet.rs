//! Fuzz target: `flockd::mocap::fuzz_bodies::qualisys_packet` (see that module for the
//! invariants), then the comparison with the `qualisys` crate (`qualisys_oracle`).
#![no_main]

use libfuzzer_sys::fuzz_target;

mod qualisys_oracle;

fuzz_target!(|data: &[u8]| {
    flockd::mocap::fuzz_bodies::qualisys_packet(data);
    qualisys_oracle::crate_agrees(data);
});
