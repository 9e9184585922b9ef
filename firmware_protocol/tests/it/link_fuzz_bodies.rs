//! The `link_*` fuzz target bodies (`fuzz/fuzz_targets/link_bodies.rs`) run through a
//! normal test binary: over every seed-corpus file, over single-byte mutations of them,
//! and over random inputs (`PROPTEST_CASES` / `PROPTEST_RNG_SEED` for longer or
//! reproducible runs, see `scripts/fuzz.sh`). The fallback where cargo-fuzz is not
//! available, and keeps the bodies compiling in CI.

#[path = "../../fuzz/fuzz_targets/link_bodies.rs"]
mod link_bodies;

use crate::common;

use common::Body;
use proptest::prelude::*;

const TARGETS: [(&str, Body); 4] = [
    ("link_uri", link_bodies::uri),
    ("link_syslink", link_bodies::syslink),
    ("link_radio_answer", link_bodies::radio_answer),
    ("link_safelink", link_bodies::safelink),
];

#[test]
fn corpus_and_every_single_byte_mutation() {
    common::run_corpus_and_single_byte_mutations(
        &TARGETS,
        &[0x00, 0x01, 0x2F, 0x7F, 0x80, 0xBC, 0xCF, 0xFF],
    );
}

proptest! {
    #[test]
    fn random_uri_text(text in "(radio|serial|sim|x)://[0-9A-Fa-f/?=&a-z_.KM]{0,40}") {
        link_bodies::uri(text.as_bytes());
    }

    #[test]
    fn random_uri_bytes(data in prop::collection::vec(any::<u8>(), 0..60)) {
        link_bodies::uri(&data);
    }

    #[test]
    fn random_syslink(data in prop::collection::vec(any::<u8>(), 0..300)) {
        link_bodies::syslink(&data);
    }

    /// Streams made mostly of start bytes and short lengths, where resync is exercised.
    #[test]
    fn random_syslink_dense(data in prop::collection::vec(
        prop::sample::select(vec![0xBCu8, 0xCF, 0x00, 0x01, 0x02, 0x03, 0xFF]), 0..300)) {
        link_bodies::syslink(&data);
    }

    #[test]
    fn random_radio_answer(data in prop::collection::vec(any::<u8>(), 0..70)) {
        link_bodies::radio_answer(&data);
    }

    #[test]
    fn random_safelink(data in prop::collection::vec(any::<u8>(), 0..200)) {
        link_bodies::safelink(&data);
    }
}
