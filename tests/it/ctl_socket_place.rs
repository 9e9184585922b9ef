//! Where the operator socket lives and what the daemon may do there: the default path, the
//! directory rules (created 0700, a real directory of ours nobody else can write) and the
//! path rules (only a stale socket of ours is ever removed; that one being replaced is in
//! `ctl_socket`).

use std::os::unix::fs::{symlink, MetadataExt, PermissionsExt};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::time::Duration;

use flockd::drive::operator_socket::{bind, CtlError};
use flockd::drive::socket_path::{check_dir, own_uid, prepare};

use crate::common::bin::flockd;

/// A uid that is not ours, to own files (when running as root) or to act as.
const OTHER_UID: u32 = 65534;

fn mode(path: &Path) -> u32 {
    std::fs::symlink_metadata(path)
        .unwrap()
        .permissions()
        .mode()
        & 0o7777
}

fn stale_socket(path: &Path) {
    drop(std::os::unix::net::UnixListener::bind(path).unwrap());
    assert!(path.exists());
}

#[test]
fn default_path_is_the_runtime_dir_else_a_per_user_directory() {
    let runtime_dir = tempfile::tempdir().unwrap();
    let out = flockd()
        .args(["ctl", "status"])
        .env("XDG_RUNTIME_DIR", runtime_dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let expected = runtime_dir.path().join("flockd.sock");
    assert!(stderr.contains(&expected.display().to_string()), "{stderr}");
    assert_eq!(out.status.code(), Some(2), "{stderr}");

    let fallback = format!("/tmp/flockd-{}/flockd.sock", own_uid());
    let out = flockd()
        .args(["ctl", "status"])
        .env_remove("XDG_RUNTIME_DIR")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&fallback), "{stderr}");

    let help = flockd().args(["ctl", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(help.contains("/tmp/flockd-<uid>/flockd.sock"), "{help}");
}

#[test]
fn missing_directories_are_created_owner_only_even_under_umask_000() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("a/b/flockd.sock");
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/default.toml");
    let mut command = flockd();
    command
        .args([
            "fly",
            config,
            "--no-record",
            "--wait-for-takeoff",
            "--socket",
        ])
        .arg(&socket)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    // SAFETY: umask is async-signal-safe and touches only the child.
    unsafe {
        command.pre_exec(|| {
            libc::umask(0);
            Ok(())
        });
    }
    let mut daemon = command.spawn().unwrap();
    for _ in 0..1500 {
        if socket.exists() || daemon.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let bound = socket.exists();
    let _ = daemon.kill();
    let _ = daemon.wait();
    assert!(bound, "the daemon never bound {}", socket.display());
    assert_eq!(mode(&dir.path().join("a")), 0o700);
    assert_eq!(mode(&dir.path().join("a/b")), 0o700);
    assert_eq!(mode(&socket), 0o600);
}

#[tokio::test]
async fn a_directory_others_can_write_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    for open_mode in [0o777, 0o770, 0o1777] {
        let shared = dir.path().join(format!("shared-{open_mode:o}"));
        std::fs::create_dir(&shared).unwrap();
        std::fs::set_permissions(&shared, std::fs::Permissions::from_mode(open_mode)).unwrap();
        let path = shared.join("flockd.sock");
        let e = bind(&path).unwrap_err();
        assert!(matches!(e, CtlError::UnsafeDir { .. }), "{e}");
        let text = e.to_string();
        assert!(text.contains(&shared.display().to_string()), "{text}");
        assert!(text.contains("writable by group or others"), "{text}");
        assert!(!path.exists());
    }
}

#[tokio::test]
async fn a_symlinked_directory_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let real = dir.path().join("real");
    std::fs::create_dir(&real).unwrap();
    let link = dir.path().join("link");
    symlink(&real, &link).unwrap();
    let e = bind(&link.join("flockd.sock")).unwrap_err();
    assert!(e.to_string().contains("is a symlink"), "{e}");
    assert!(!real.join("flockd.sock").exists());
}

#[test]
fn a_directory_of_another_user_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let theirs = dir.path().join("theirs");
    std::fs::create_dir(&theirs).unwrap();
    // As root, hand the directory to another user; otherwise act as another user.
    let (owner, acting) = if own_uid() == 0 {
        std::os::unix::fs::chown(&theirs, Some(OTHER_UID), None).unwrap();
        (OTHER_UID, 0)
    } else {
        (own_uid(), own_uid() + 1)
    };
    assert_eq!(std::fs::metadata(&theirs).unwrap().uid(), owner);
    let e = check_dir(&theirs, acting).unwrap_err();
    assert!(
        e.to_string().contains(&format!("belongs to uid {owner}")),
        "{e}"
    );
    let e = prepare(&theirs.join("flockd.sock"), acting).unwrap_err();
    assert!(matches!(e, CtlError::UnsafeDir { .. }), "{e}");
}

#[tokio::test]
async fn whatever_is_not_a_socket_at_the_path_is_an_error_and_left_alone() {
    let dir = tempfile::tempdir().unwrap();

    let file = dir.path().join("file.sock");
    std::fs::write(&file, b"precious").unwrap();
    let e = bind(&file).unwrap_err();
    assert!(matches!(e, CtlError::Occupied { .. }), "{e}");
    let text = e.to_string();
    assert!(
        text.contains("file.sock") && text.contains("a regular file"),
        "{text}"
    );
    assert_eq!(std::fs::read(&file).unwrap(), b"precious");

    let subdir = dir.path().join("dir.sock");
    std::fs::create_dir(&subdir).unwrap();
    let e = bind(&subdir).unwrap_err();
    assert!(e.to_string().contains("a directory"), "{e}");
    assert!(subdir.is_dir());

    // A symlink, even to a stale socket of ours, is not followed or removed.
    let target = dir.path().join("target.sock");
    stale_socket(&target);
    let link = dir.path().join("link.sock");
    symlink(&target, &link).unwrap();
    let e = bind(&link).unwrap_err();
    assert!(e.to_string().contains("a symlink"), "{e}");
    assert!(std::fs::symlink_metadata(&link).unwrap().is_symlink());
    assert!(target.exists());
}

#[test]
fn a_stale_socket_of_another_user_is_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flockd.sock");
    stale_socket(&path);
    let result = if own_uid() == 0 {
        std::os::unix::fs::chown(&path, Some(OTHER_UID), None).unwrap();
        let e = prepare(&path, 0).unwrap_err();
        assert!(
            e.to_string()
                .contains(&format!("a socket of uid {OTHER_UID}")),
            "{e}"
        );
        Err(e)
    } else {
        prepare(&path, own_uid() + 1)
    };
    assert!(result.is_err());
    assert!(
        std::fs::symlink_metadata(&path).is_ok(),
        "the socket was removed"
    );
}
