//! `flockd fly` as a child process: spawn it on a config, wait until it flocks (asked through
//! `flockd ctl status --json`), wait for it to exit.

use std::path::Path;
use std::process::{Child, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use super::bin::flockd;

/// `flockd fly CONFIG --socket SOCKET [--record RECORDING] --time-limit LIMIT`, stdout and
/// stderr piped.
pub fn spawn_fly(
    config: &Path,
    socket: &Path,
    recording: Option<&Path>,
    time_limit_s: u32,
) -> Child {
    let mut command = flockd();
    command.arg("fly").arg(config).arg("--socket").arg(socket);
    if let Some(path) = recording {
        command.arg("--record").arg(path);
    }
    command
        .arg("--time-limit")
        .arg(time_limit_s.to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("flockd fly starts")
}

/// True once the daemon on `socket` reports the flock phase, false after `within`.
pub fn wait_until_flocking(socket: &Path, within: Duration) -> bool {
    let start = Instant::now();
    while start.elapsed() < within {
        let out = flockd()
            .args(["ctl", "status", "--json", "--socket"])
            .arg(socket)
            .output()
            .unwrap();
        if out.status.success() {
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            if v["status"]["phase"] == "flock" {
                return true;
            }
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    false
}

/// The child's exit status; kills it and panics, naming `after`, when it runs past `within`.
pub fn wait_for_exit(child: &mut Child, within: Duration, after: &str) -> ExitStatus {
    let deadline = Instant::now() + within;
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("flockd fly did not exit after {after}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}
