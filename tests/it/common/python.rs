//! Tests that run a Python tool: whether python3 can import what it needs.

use std::process::Command;

/// Whether `python3 -c "import MODULE"` works. When it does not: under CI (`CI` set) it
/// panics, since `.ci/run` installs every Python package the tests use
/// (scripts/setup.sh); elsewhere it prints that `test` is skipped and how to install it.
pub fn python_imports(module: &str, test: &str, install: &str) -> bool {
    let ok = Command::new("python3")
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        assert!(
            std::env::var_os("CI").is_none(),
            "python3 cannot import {module} under CI: .ci/run installs it (scripts/setup.sh)"
        );
        eprintln!("SKIPPED {test}: python3 cannot import {module} ({install})");
    }
    ok
}
