//! The built `flockd` binary, for tests that run it end to end.

use std::process::Command;

/// A command running the `flockd` binary cargo built for this test crate.
pub fn flockd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_flockd"))
}
