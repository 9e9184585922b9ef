//! One readiness wait over several sockets (`poll(2)`), so the VRPN client sleeps until
//! its TCP stream or its UDP socket has data instead of waiting on one while the other is
//! idle.
//!
//! Contract: [`wait_readable`] blocks for at most `timeout` and returns, per socket in the
//! order given, whether a read would not block (data, end of stream or an error to
//! collect). An interrupted wait returns all `false`; the caller simply waits again.

use std::io;
use std::os::fd::{AsRawFd, RawFd};
use std::time::Duration;

/// Which of `sockets` are readable within `timeout`.
pub fn wait_readable(sockets: &[&dyn AsRawFd], timeout: Duration) -> io::Result<Vec<bool>> {
    let mut fds: Vec<libc::pollfd> = sockets
        .iter()
        .map(|s| libc::pollfd {
            fd: s.as_raw_fd() as RawFd,
            events: libc::POLLIN,
            revents: 0,
        })
        .collect();
    let millis = libc::c_int::try_from(timeout.as_millis()).unwrap_or(libc::c_int::MAX);
    // SAFETY: `fds` is a valid, exclusively borrowed array of `fds.len()` pollfd structs
    // for the duration of the call; poll(2) only writes their `revents` fields.
    let rc = unsafe { libc::poll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, millis) };
    if rc < 0 {
        let e = io::Error::last_os_error();
        if e.kind() == io::ErrorKind::Interrupted {
            return Ok(vec![false; fds.len()]);
        }
        return Err(e);
    }
    let ready = libc::POLLIN | libc::POLLHUP | libc::POLLERR | libc::POLLNVAL;
    Ok(fds.iter().map(|f| f.revents & ready != 0).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::UdpSocket;

    #[test]
    fn reports_the_socket_that_has_data_and_not_the_idle_one() {
        let idle = UdpSocket::bind("127.0.0.1:0").unwrap();
        let busy = UdpSocket::bind("127.0.0.1:0").unwrap();
        let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
        assert_eq!(
            wait_readable(&[&idle, &busy], Duration::ZERO).unwrap(),
            vec![false, false]
        );
        sender.send_to(b"x", busy.local_addr().unwrap()).unwrap();
        // Event-driven: the wait returns as soon as the datagram is there (the bound is
        // only a guard against a hang).
        assert_eq!(
            wait_readable(&[&idle, &busy], Duration::from_secs(10)).unwrap(),
            vec![false, true]
        );
    }
}
