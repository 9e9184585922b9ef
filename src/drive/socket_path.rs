//! Where the operator socket lives, and whether the daemon may bind there.
//!
//! Default path ([`default_socket_path`]): `$XDG_RUNTIME_DIR/flockd.sock` when that variable
//! names an absolute directory, else `/tmp/flockd-<uid>/flockd.sock` (a per-user directory,
//! never a file straight in `/tmp`).
//!
//! Before the daemon binds, [`prepare`] enforces, for the socket's directory:
//! - a missing directory (and missing parents) is created with mode 0700, whatever the umask;
//! - the directory must be a real directory (not a symlink), owned by the daemon's uid or by
//!   root, and writable by nobody else (no group or other write bit): otherwise another
//!   user could replace the socket. Anything else is refused with an error naming it.
//!
//! and for the socket path itself:
//! - nothing there: fine;
//! - a socket owned by the daemon's uid that nobody answers (a stale socket of ours): removed;
//! - a socket somebody answers: [`CtlError::InUse`] (one daemon per socket);
//! - anything else (a regular file, a directory, a symlink, another user's socket) is an
//!   error naming it and is left untouched: flockd deletes nothing but its own stale socket.

use std::io::ErrorKind;
use std::os::unix::fs::{DirBuilderExt, FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};

use super::operator_socket::CtlError;

/// The effective uid of this process: the identity the socket rules compare with.
pub fn own_uid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// The per-user directory used when `XDG_RUNTIME_DIR` is not set.
pub fn fallback_socket_dir(uid: u32) -> PathBuf {
    PathBuf::from(format!("/tmp/flockd-{uid}"))
}

/// `$XDG_RUNTIME_DIR/flockd.sock`, else `/tmp/flockd-<uid>/flockd.sock`.
pub fn default_socket_path() -> PathBuf {
    match std::env::var_os("XDG_RUNTIME_DIR").map(PathBuf::from) {
        Some(dir) if dir.is_absolute() => dir.join("flockd.sock"),
        _ => fallback_socket_dir(own_uid()).join("flockd.sock"),
    }
}

/// The directory a socket path lives in (`.` for a bare file name).
fn socket_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    }
}

fn io_error(path: &Path, e: std::io::Error) -> CtlError {
    CtlError::Socket {
        path: path.to_path_buf(),
        detail: e.to_string(),
    }
}

fn unsafe_dir(dir: &Path, reason: String) -> CtlError {
    CtlError::UnsafeDir {
        path: dir.to_path_buf(),
        reason,
    }
}

/// Make `path` ready for the daemon of `uid` to bind (see the module docs for the rules).
pub fn prepare(path: &Path, uid: u32) -> Result<(), CtlError> {
    let dir = socket_dir(path);
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
        .map_err(|e| io_error(dir, e))?;
    check_dir(dir, uid)?;
    clear_stale_socket(path, uid)
}

/// The socket's directory must be a real directory of `uid` (or root) nobody else can write.
pub fn check_dir(dir: &Path, uid: u32) -> Result<(), CtlError> {
    let meta = std::fs::symlink_metadata(dir).map_err(|e| io_error(dir, e))?;
    if meta.file_type().is_symlink() {
        return Err(unsafe_dir(dir, "is a symlink".into()));
    }
    if !meta.is_dir() {
        return Err(unsafe_dir(dir, "is not a directory".into()));
    }
    if meta.uid() != uid && meta.uid() != 0 {
        return Err(unsafe_dir(
            dir,
            format!("belongs to uid {}, not to uid {uid} or root", meta.uid()),
        ));
    }
    let mode = meta.mode() & 0o7777;
    if mode & 0o022 != 0 {
        return Err(unsafe_dir(
            dir,
            format!("is writable by group or others (mode {mode:04o})"),
        ));
    }
    Ok(())
}

fn kind_of(file_type: std::fs::FileType) -> &'static str {
    if file_type.is_file() {
        "a regular file"
    } else if file_type.is_dir() {
        "a directory"
    } else if file_type.is_symlink() {
        "a symlink"
    } else if file_type.is_fifo() {
        "a named pipe"
    } else if file_type.is_block_device() || file_type.is_char_device() {
        "a device"
    } else {
        "not a socket"
    }
}

/// Remove a stale socket of `uid` at `path`; refuse a live one and anything else.
fn clear_stale_socket(path: &Path, uid: u32) -> Result<(), CtlError> {
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(io_error(path, e)),
    };
    let occupied = |what: String| CtlError::Occupied {
        path: path.to_path_buf(),
        what,
    };
    if !meta.file_type().is_socket() {
        return Err(occupied(kind_of(meta.file_type()).into()));
    }
    if meta.uid() != uid {
        return Err(occupied(format!("a socket of uid {}", meta.uid())));
    }
    match std::os::unix::net::UnixStream::connect(path) {
        Ok(_) => Err(CtlError::InUse {
            path: path.to_path_buf(),
        }),
        Err(e) if e.kind() == ErrorKind::ConnectionRefused => {
            std::fs::remove_file(path).map_err(|e| io_error(path, e))
        }
        Err(e) => Err(io_error(path, e)),
    }
}
