//! The tools independent of flockd that check its Foxglove output: python3 with `mcap` and
//! `jsonschema`, node with Foxglove's official JSON schemas (npm `@foxglove/schemas`) and
//! Foxglove's WebSocket protocol client (npm `@foxglove/ws-protocol` over `ws`), all
//! installed by `scripts/setup.sh` under `$FLOCKD_TOOLS_DIR` (default `~/.cache/flockd`).
//!
//! A test that needs them skips with a message when one is missing outside CI; under CI
//! (`CI` set) it fails instead.

use std::path::{Path, PathBuf};
use std::process::Command;

fn tools_dir() -> PathBuf {
    std::env::var_os("FLOCKD_TOOLS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(std::env::var_os("HOME").unwrap_or_default()).join(".cache/flockd")
        })
}

/// The installed `@foxglove/schemas` package.
pub fn schemas_package() -> PathBuf {
    tools_dir().join("foxglove-schemas/node_modules/@foxglove/schemas")
}

/// The `node_modules` holding `@foxglove/ws-protocol` and `ws` (for `NODE_PATH`).
pub fn ws_client_modules() -> PathBuf {
    tools_dir().join("foxglove-ws-client/node_modules")
}

/// Whether python3 (mcap, mcap-protobuf-support, foxglove-schemas-protobuf, jsonschema), node and every path in `packages` are there; skips
/// (false, with a message) or, under CI, fails when not. `test` names the caller.
pub fn tools_available(test: &str, packages: &[PathBuf]) -> bool {
    let python = Command::new("python3")
        .args([
            "-c",
            "import mcap.reader, jsonschema, mcap_protobuf.decoder, foxglove_schemas_protobuf",
        ])
        .output()
        .is_ok_and(|o| o.status.success());
    let node = Command::new("node")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    let missing: Vec<String> = packages
        .iter()
        .filter(|p| !p.join("package.json").exists())
        .map(|p| p.display().to_string())
        .collect();
    let ok = python && node && missing.is_empty();
    if !ok {
        assert!(
            std::env::var_os("CI").is_none(),
            "python3 (mcap, mcap-protobuf-support, foxglove-schemas-protobuf, jsonschema), node or {missing:?} missing under CI: .ci/run installs them (scripts/setup.sh)"
        );
        eprintln!(
            "SKIPPED {test}: python3 with mcap, mcap-protobuf-support, foxglove-schemas-protobuf and jsonschema, node, or {missing:?} missing (run scripts/setup.sh)"
        );
    }
    ok
}

/// Foxglove's official JSON schemas, by name (`SceneUpdate`, …), written to `out`.
pub fn export_schemas(package: &Path, out: &Path) {
    let script = format!(
        "process.stdout.write(JSON.stringify(require({:?})))",
        package.join("jsonschema").display().to_string()
    );
    let o = Command::new("node").args(["-e", &script]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(out, &o.stdout).unwrap();
}
