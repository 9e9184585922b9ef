//! Shared harness for the fuzz-body test binaries (`wire_fuzz_bodies.rs`,
//! `link_fuzz_bodies.rs`): the committed seed corpus of a cargo-fuzz target, and a run of a
//! target body over every corpus file, every single-byte mutation of it and every prefix.

use std::path::Path;

/// A fuzz target body: must not panic on any input.
pub type Body = fn(&[u8]);

/// The seed corpus files of `target` (`fuzz/corpus/<target>`), sorted by name.
pub fn corpus(target: &str) -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/corpus")
        .join(target);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("corpus entry").path())
        .collect();
    files.sort();
    files
        .iter()
        .map(|p| std::fs::read(p).expect("corpus file"))
        .collect()
}

/// Runs each body over its corpus, each single-byte mutation (every byte set to each of
/// `values` and to itself XOR 0x55) and each proper prefix. Panics name the target.
pub fn run_corpus_and_single_byte_mutations(targets: &[(&str, Body)], values: &[u8]) {
    for &(target, body) in targets {
        let inputs = corpus(target);
        assert!(!inputs.is_empty(), "{target}: empty seed corpus");
        for input in &inputs {
            body(input);
            for i in 0..input.len() {
                for value in values.iter().copied().chain([input[i] ^ 0x55]) {
                    let mut m = input.clone();
                    m[i] = value;
                    body(&m);
                }
                body(&input[..i]);
            }
        }
    }
}
