//! The `wire_*` fuzz target bodies (`fuzz/fuzz_targets/wire_bodies.rs`) run through a
//! normal test binary: over every seed-corpus file, over single-byte mutations of them,
//! and over random inputs (proptest; `PROPTEST_CASES` and `PROPTEST_RNG_SEED` make a longer
//! or reproducible run, see `scripts/fuzz.sh`). This is the fallback where cargo-fuzz is
//! not available, and keeps the bodies compiling in CI.

#[path = "../../fuzz/fuzz_targets/wire_bodies.rs"]
mod wire_bodies;

use crate::common;

use common::Body;
use proptest::prelude::*;

const TARGETS: [(&str, Body); 4] = [
    ("wire_uplink", wire_bodies::uplink),
    ("wire_downlink", wire_bodies::downlink),
    ("wire_log_data", wire_bodies::log_data),
    ("wire_quaternion", wire_bodies::quaternion),
];

#[test]
fn corpus_and_every_single_byte_mutation() {
    common::run_corpus_and_single_byte_mutations(&TARGETS, &[0x00, 0x01, 0x7F, 0x80, 0xFF]);
}

proptest! {
    #[test]
    fn random_uplink(data in prop::collection::vec(any::<u8>(), 0..40)) {
        wire_bodies::uplink(&data);
    }

    #[test]
    fn random_uplink_on_known_headers(
        header in prop::sample::select(vec![
            0x2Cu8, 0x2D, 0x2E, 0x2F, 0x3C, 0x5C, 0x5D, 0x6C, 0x6D, 0x6E, 0x7C, 0x7D, 0x8C,
            0x9C, 0x9D, 0xDC, 0xDD, 0xFD,
        ]),
        body in prop::collection::vec(any::<u8>(), 0..31),
    ) {
        let mut data = vec![header];
        data.extend(body);
        wire_bodies::uplink(&data);
    }

    #[test]
    fn random_downlink(data in prop::collection::vec(any::<u8>(), 0..40)) {
        wire_bodies::downlink(&data);
    }

    #[test]
    fn random_log_data(data in prop::collection::vec(any::<u8>(), 0..40)) {
        wire_bodies::log_data(&data);
    }

    #[test]
    fn random_quaternion(data in prop::collection::vec(any::<u8>(), 0..20)) {
        wire_bodies::quaternion(&data);
    }

    #[test]
    fn random_unit_quaternion(q in [-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0]) {
        let bytes: Vec<u8> = q.iter().flat_map(|c| c.to_le_bytes()).collect();
        wire_bodies::quaternion(&bytes);
    }
}
