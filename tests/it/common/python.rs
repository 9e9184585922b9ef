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

/// Run the cflib script `scripts/<script>` with `job` (JSON) on its stdin and return the JSON
/// it prints, or `None` when the test `test` is skipped: no python3, or cflib not importable
/// (the script exits 3). Under CI (`CI` set) both panic instead, since `.ci/run` installs
/// cflib (scripts/setup.sh).
pub fn run_cflib_script(
    script: &str,
    test: &str,
    job: &serde_json::Value,
) -> Option<serde_json::Value> {
    use std::io::Write;
    use std::process::Stdio;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scripts")
        .join(script);
    let mut child = match Command::new("python3")
        .arg(&path)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
    {
        Ok(c) => c,
        Err(e) => {
            assert!(
                std::env::var_os("CI").is_none(),
                "python3 missing under CI: {e}"
            );
            eprintln!("SKIPPED {test}: no python3 ({e})");
            return None;
        }
    };
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(job.to_string().as_bytes())
        .expect("job written");
    let out = child.wait_with_output().expect("script ran");
    if out.status.code() == Some(3) {
        assert!(
            std::env::var_os("CI").is_none(),
            "cflib is not importable by python3 under CI: .ci/run installs it (scripts/setup.sh)"
        );
        eprintln!("SKIPPED {test}: cflib is not installed (pip install cflib==0.1.34)");
        return None;
    }
    assert!(
        out.status.success(),
        "{script} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(serde_json::from_slice(&out.stdout).expect("script prints JSON"))
}
