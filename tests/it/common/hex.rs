//! Hex strings as bytes, for vectors written as hex in tests.

/// The bytes of an even-length hex string; panics on anything else (the input is a test
/// literal).
pub fn hex(s: &str) -> Vec<u8> {
    assert!(s.len().is_multiple_of(2), "odd-length hex string: {s}");
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}
