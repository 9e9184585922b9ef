//! Writing a command's answer to standard output when the reader may stop early.
//!
//! Contract: [`write_answer`] writes the whole text and flushes it. A reader that closes the
//! pipe first (`flockd ctl status --json | head -3`) is the reader's choice, not an error:
//! the broken pipe is swallowed and the command keeps its own exit status. Any other write
//! error is returned. (`print!` would panic on the broken pipe instead, because Rust
//! programs ignore SIGPIPE.)

use std::io::{self, Write};

/// Write `text` to standard output; a closed pipe is not an error.
pub fn write_answer(text: &str) -> io::Result<()> {
    write_to(&mut io::stdout().lock(), text)
}

fn write_to(out: &mut impl Write, text: &str) -> io::Result<()> {
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(()),
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct ClosedPipe;
    impl Write for ClosedPipe {
        fn write(&mut self, _: &[u8]) -> io::Result<usize> {
            Err(io::ErrorKind::BrokenPipe.into())
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    struct FullDisk;
    impl Write for FullDisk {
        fn write(&mut self, _: &[u8]) -> io::Result<usize> {
            Err(io::Error::other("no space left"))
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn a_closed_pipe_is_not_an_error_but_other_failures_are() {
        assert!(write_to(&mut ClosedPipe, "status\n").is_ok());
        assert!(write_to(&mut FullDisk, "status\n").is_err());
        let mut buffer = Vec::new();
        write_to(&mut buffer, "phase flock\n").unwrap();
        assert_eq!(buffer, b"phase flock\n");
    }
}
