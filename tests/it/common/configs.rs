//! The shipped configuration files (`configs/`).

use std::path::PathBuf;

/// The repository's `configs/` directory.
pub fn configs_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs")
}

/// The shipped configuration file `name` (e.g. `"sim_50.toml"`).
pub fn config_path(name: &str) -> PathBuf {
    configs_dir().join(name)
}
