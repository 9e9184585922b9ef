//! Runs every `sh` command block of README.md that needs no hardware, with the built
//! binary first on PATH, and checks the output where the README shows it.
//!
//! Rules (the README's own markup):
//! - a block preceded by `<!-- readme-test: skip (reason) -->` is not run (hardware, sudo,
//!   long-running servers, heavyweight benchmarks); the reason is required;
//! - a block whose lines start with `$ ` is a transcript: each `$ command` runs alone and its
//!   stdout must equal the lines after it, up to the next `$ ` line;
//! - any other block runs as one `sh -e` script and must exit 0.
//!
//! Blocks run in a fresh directory where `configs/` and `scripts/` point at the repository's,
//! so outputs (`recordings/`, `report.json`, `scene.json`) never land in the work tree.

use std::path::{Path, PathBuf};
use std::process::Command;

const SKIP: &str = "<!-- readme-test: skip";

#[derive(Debug)]
struct Block {
    /// 1-based line of the opening fence.
    line: usize,
    text: String,
    skip_reason: Option<String>,
}

fn sh_blocks(readme: &str) -> Vec<Block> {
    let lines: Vec<&str> = readme.lines().collect();
    let mut blocks = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        if lines[i].trim() == "```sh" {
            let indent = lines[i].len() - lines[i].trim_start().len();
            let skip_reason = lines[..i]
                .iter()
                .rev()
                .find(|l| !l.trim().is_empty())
                .and_then(|l| l.trim().strip_prefix(SKIP))
                .map(|rest| rest.trim_end_matches("-->").trim().to_string());
            let mut body = Vec::new();
            let mut j = i + 1;
            while j < lines.len() && lines[j].trim() != "```" {
                body.push(lines[j].get(indent..).unwrap_or(lines[j].trim_start()));
                j += 1;
            }
            blocks.push(Block {
                line: i + 1,
                text: body.join("\n"),
                skip_reason,
            });
            i = j;
        }
        i += 1;
    }
    blocks
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn workdir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for name in ["configs", "scripts"] {
        std::os::unix::fs::symlink(repo().join(name), dir.path().join(name)).unwrap();
    }
    dir
}

fn shell(dir: &Path, script: &str) -> std::process::Output {
    let bin_dir = Path::new(env!("CARGO_BIN_EXE_flockd")).parent().unwrap();
    let path = format!(
        "{}:{}",
        bin_dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    Command::new("sh")
        .arg("-e")
        .arg("-c")
        .arg(script)
        .current_dir(dir)
        .env("PATH", path)
        .env_remove("RUST_LOG")
        .output()
        .unwrap()
}

/// `(command, expected stdout lines)` of a transcript block.
fn transcript(text: &str) -> Vec<(String, Vec<String>)> {
    let mut out: Vec<(String, Vec<String>)> = Vec::new();
    for line in text.lines() {
        if let Some(cmd) = line.strip_prefix("$ ") {
            out.push((cmd.to_string(), Vec::new()));
        } else if let Some(last) = out.last_mut() {
            last.1.push(line.to_string());
        }
    }
    out
}

#[test]
fn every_readme_command_block_without_hardware_runs_and_prints_what_the_readme_shows() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let blocks = sh_blocks(&readme);
    assert!(blocks.len() >= 10, "found only {} sh blocks", blocks.len());
    let mut ran = 0;
    for b in &blocks {
        if let Some(reason) = &b.skip_reason {
            assert!(
                reason.starts_with('(') && reason.len() > 2,
                "README.md:{}: a skipped block needs a reason: {reason:?}",
                b.line
            );
            continue;
        }
        let dir = workdir();
        if b.text.lines().any(|l| l.starts_with("$ ")) {
            for (cmd, expected) in transcript(&b.text) {
                let out = shell(dir.path(), &cmd);
                let stdout = String::from_utf8_lossy(&out.stdout);
                assert!(
                    out.status.success(),
                    "README.md:{}: `{cmd}` failed: {}",
                    b.line,
                    String::from_utf8_lossy(&out.stderr)
                );
                let got: Vec<&str> = stdout.lines().collect();
                assert_eq!(got, expected, "README.md:{}: `{cmd}`", b.line);
            }
        } else {
            let out = shell(dir.path(), &b.text);
            assert!(
                out.status.success(),
                "README.md:{}: block failed ({}):\n{}\nstdout:\n{}\nstderr:\n{}",
                b.line,
                out.status,
                b.text,
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        ran += 1;
    }
    assert!(ran >= 5, "only {ran} blocks ran");
}

#[test]
fn the_readme_has_no_pipeline_of_operator_commands() {
    // Pasted, `flockd ctl land | flockd ctl estop` would send both at once.
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    for b in sh_blocks(&readme) {
        for line in b.text.lines() {
            let code = line.split(" #").next().unwrap_or("");
            assert!(
                !(code.contains("flockd ctl") && code.contains('|')),
                "README.md:{}: {line}",
                b.line
            );
        }
    }
}

#[test]
fn the_block_parser_reads_transcripts_and_skip_markers() {
    let text = "x\n<!-- readme-test: skip (needs a radio) -->\n```sh\nflockd scan\n```\n\n```sh\n$ echo a\na\n$ echo b\nb\n```\n";
    let blocks = sh_blocks(text);
    assert_eq!(blocks.len(), 2);
    assert_eq!(blocks[0].skip_reason.as_deref(), Some("(needs a radio)"));
    assert_eq!(blocks[1].skip_reason, None);
    assert_eq!(
        transcript(&blocks[1].text),
        vec![
            ("echo a".to_string(), vec!["a".to_string()]),
            ("echo b".to_string(), vec!["b".to_string()])
        ]
    );
}
