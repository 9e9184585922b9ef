//! The QTM fuzz body as the tests run it: flockd's own checks
//! (`flockd::mocap::fuzz_bodies::qualisys_packet`) and then the comparison with the
//! `qualisys` crate (`qualisys_oracle`), the same pair the fuzz target runs.

#[path = "../../../scripts/fuzz/fuzz_targets/qualisys_oracle.rs"]
mod qualisys_oracle;

/// Runs both checks on `data`; panics on a broken invariant or a disagreement.
pub fn qualisys_packet(data: &[u8]) {
    flockd::mocap::fuzz_bodies::qualisys_packet(data);
    qualisys_oracle::crate_agrees(data);
}
