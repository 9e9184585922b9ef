//! Seconds become a `Duration` in one place only (`flockd::model::saturating_secs`): a raw
//! `Duration::from_secs_f64` (or `mul_f64`/`div_f64`, which panic the same way) anywhere
//! else in `src/` fails this test.

use std::path::{Path, PathBuf};

/// The one file allowed to convert seconds itself.
const HELPER: &str = "src/model/saturating.rs";
const PANICKING: &[&str] = &[
    "Duration::from_secs_f64(",
    "Duration::from_secs_f32(",
    ".mul_f64(",
    ".div_f64(",
    ".mul_f32(",
    ".div_f32(",
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn no_raw_seconds_to_duration_conversion_outside_the_helper() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    assert!(files.len() > 50, "found only {} files", files.len());
    let mut found = Vec::new();
    for file in files {
        let relative = file
            .strip_prefix(root)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        if relative == HELPER {
            continue;
        }
        let text = std::fs::read_to_string(&file).unwrap();
        for (i, line) in text.lines().enumerate() {
            if PANICKING.iter().any(|p| line.contains(p)) {
                found.push(format!("{relative}:{}: {}", i + 1, line.trim()));
            }
        }
    }
    assert!(
        found.is_empty(),
        "use flockd::model::saturating_secs instead:\n{}",
        found.join("\n")
    );
}

#[test]
fn the_helper_is_where_the_test_looks() {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(HELPER)).unwrap();
    assert!(text.contains("pub fn saturating_secs"));
}
