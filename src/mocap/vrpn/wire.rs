//! VRPN wire format (protocol 07.xx, as VRPN 07.35 speaks it). Pure: bytes in, values out.
//!
//! Facts this module depends on (from the VRPN sources and protocol notes, `vrpn/vrpn`):
//!
//! - **Cookie**: each side first sends 24 bytes, `"vrpn: ver. 07.35  M"` (two spaces, `M` =
//!   remote-logging digit, `'0'` for none) padded with NULs. Only the major version (07)
//!   must match.
//! - **Message framing** (TCP stream and UDP datagrams alike; one datagram may hold several
//!   messages): five big-endian 32-bit fields — `length`, `tv_sec`, `tv_usec`, `sender`,
//!   `type` — padded to 24 bytes, then the body padded with zeros to a multiple of 8.
//!   `length` = 24 + the *unpadded* body length.
//! - **System messages** have negative types: −1 sender description, −2 type description
//!   (body: `u32` name length including the NUL, the name, NUL; the header's `sender` field
//!   carries the id being described), −3 UDP description (body: NUL-terminated IP address
//!   to send to; `sender` carries the UDP port), −4 log description, −5 disconnect.
//! - **Connection request** (UDP mode): before any TCP connection the client sends one
//!   datagram to the server's port (3883 by default, the same number as its TCP port): the
//!   text `"<client IPv4 address> <client TCP port>"`, NUL-terminated, no framing. The server
//!   reads at most 199 bytes of it, requires a host of letters, digits and dots and a port of
//!   1024 or above, and connects back to that TCP port; the cookie exchange then runs on
//!   that connection. Clients repeat the request until the call-back arrives.
//! - **`vrpn_Tracker Pos_Quat`** body: `i32` sensor, 4 bytes padding, `f64` position x y z,
//!   `f64` quaternion x y z w (VRPN's quatlib order, w last), all big-endian.
//!
//! Contract: every parser takes untrusted bytes and returns a [`VrpnWireError`] naming
//! what was wrong and at which byte offset; nothing here panics on input.

use std::fmt;

/// The cookie this client sends.
pub const COOKIE: &str = "vrpn: ver. 07.35";
/// Cookie length on the wire.
pub const COOKIE_LEN: usize = 24;
/// VRPN's alignment.
pub const ALIGN: usize = 8;
/// Padded header length.
pub const HEADER_LEN: usize = 24;
/// Largest message this client accepts (VRPN's own buffers are 64 000 bytes).
pub const MAX_MESSAGE_LEN: usize = 1 << 20;

pub const SENDER_DESCRIPTION: i32 = -1;
pub const TYPE_DESCRIPTION: i32 = -2;
pub const UDP_DESCRIPTION: i32 = -3;
pub const LOG_DESCRIPTION: i32 = -4;
pub const DISCONNECT_MESSAGE: i32 = -5;

/// Type name of tracker position/orientation reports.
pub const TRACKER_POS_QUAT: &str = "vrpn_Tracker Pos_Quat";
/// Body length of a Pos_Quat report.
pub const POS_QUAT_LEN: usize = 64;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum VrpnWireError {
    #[error("VRPN cookie: expected \"vrpn: ver. 07.xx\", got {got:?}")]
    BadCookie { got: String },
    #[error("VRPN cookie: server speaks major version {major}, this client 07")]
    IncompatibleVersion { major: u32 },
    #[error("VRPN message at offset {offset}: length field {length} is below the 24-byte header or above {MAX_MESSAGE_LEN}")]
    BadLength { offset: usize, length: u32 },
    #[error("VRPN message at offset {offset}: needs {need} bytes, datagram has {have}")]
    Truncated {
        offset: usize,
        need: usize,
        have: usize,
    },
    #[error("VRPN {what} description: {detail}")]
    BadDescription { what: &'static str, detail: String },
    #[error("VRPN {TRACKER_POS_QUAT}: body is {len} bytes, expected {POS_QUAT_LEN}")]
    BadPosQuat { len: usize },
    #[error("VRPN connection request, byte {offset} ({field}): {detail}")]
    BadRequest {
        offset: usize,
        field: &'static str,
        detail: String,
    },
}

/// `struct timeval` as VRPN sends it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct VrpnTime {
    pub sec: i32,
    pub usec: i32,
}

impl VrpnTime {
    pub fn as_secs_f64(self) -> f64 {
        f64::from(self.sec) + f64::from(self.usec) * 1e-6
    }

    pub fn from_secs_f64(t: f64) -> Self {
        let sec = t.floor();
        let usec = ((t - sec) * 1e6).round().clamp(0.0, 999_999.0);
        Self {
            sec: sec as i32,
            usec: usec as i32,
        }
    }
}

/// One framed message.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    pub time: VrpnTime,
    pub sender: i32,
    pub message_type: i32,
    pub body: Vec<u8>,
}

/// The 24-byte cookie with remote-logging mode 0.
pub fn cookie() -> [u8; COOKIE_LEN] {
    let mut out = [0u8; COOKIE_LEN];
    let text = format!("{COOKIE}  0");
    out[..text.len()].copy_from_slice(text.as_bytes());
    out
}

/// Check the peer's cookie: `vrpn: ver. MM.mm` with major 07. Returns `(major, minor)`.
pub fn check_cookie(bytes: &[u8]) -> Result<(u32, u32), VrpnWireError> {
    let shown = || {
        String::from_utf8_lossy(bytes)
            .trim_end_matches('\0')
            .to_string()
    };
    let prefix = b"vrpn: ver. ";
    if bytes.len() < prefix.len() + 5 || !bytes.starts_with(prefix) {
        return Err(VrpnWireError::BadCookie { got: shown() });
    }
    let version = &bytes[prefix.len()..prefix.len() + 5];
    let digits = |b: &[u8]| -> Option<u32> {
        if b.iter().all(u8::is_ascii_digit) {
            std::str::from_utf8(b).ok()?.parse().ok()
        } else {
            None
        }
    };
    let (Some(major), Some(minor), b'.') =
        (digits(&version[..2]), digits(&version[3..5]), version[2])
    else {
        return Err(VrpnWireError::BadCookie { got: shown() });
    };
    if major != 7 {
        return Err(VrpnWireError::IncompatibleVersion { major });
    }
    Ok((major, minor))
}

fn padded(len: usize) -> usize {
    len.div_ceil(ALIGN) * ALIGN
}

fn be_u32(b: &[u8], at: usize) -> u32 {
    // Callers have checked `at + 4 <= b.len()`.
    u32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Append one framed message to `out`.
pub fn emit_message(out: &mut Vec<u8>, message: &Message) {
    let length = (HEADER_LEN + message.body.len()) as u32;
    out.extend_from_slice(&length.to_be_bytes());
    out.extend_from_slice(&message.time.sec.to_be_bytes());
    out.extend_from_slice(&message.time.usec.to_be_bytes());
    out.extend_from_slice(&message.sender.to_be_bytes());
    out.extend_from_slice(&message.message_type.to_be_bytes());
    out.extend_from_slice(&[0u8; 4]);
    out.extend_from_slice(&message.body);
    out.resize(
        out.len() + padded(message.body.len()) - message.body.len(),
        0,
    );
}

/// Parse the message starting at `offset` of `buf`. `Ok(None)`: not all of it is there yet
/// (TCP). On success returns the message and the padded length it occupies.
pub fn parse_message(buf: &[u8], offset: usize) -> Result<Option<(Message, usize)>, VrpnWireError> {
    let rest = buf.get(offset..).unwrap_or(&[]);
    if rest.len() < HEADER_LEN {
        return Ok(None);
    }
    let length = be_u32(rest, 0);
    let len = length as usize;
    if !(HEADER_LEN..=MAX_MESSAGE_LEN).contains(&len) {
        return Err(VrpnWireError::BadLength { offset, length });
    }
    let total = HEADER_LEN + padded(len - HEADER_LEN);
    if rest.len() < total {
        return Ok(None);
    }
    let message = Message {
        time: VrpnTime {
            sec: be_u32(rest, 4) as i32,
            usec: be_u32(rest, 8) as i32,
        },
        sender: be_u32(rest, 12) as i32,
        message_type: be_u32(rest, 16) as i32,
        body: rest[HEADER_LEN..len].to_vec(),
    };
    Ok(Some((message, total)))
}

/// Every message of one UDP datagram. A datagram that ends inside a message is malformed.
pub fn parse_datagram(datagram: &[u8]) -> Result<Vec<Message>, VrpnWireError> {
    let mut out = Vec::new();
    let mut offset = 0;
    while offset < datagram.len() {
        match parse_message(datagram, offset)? {
            Some((message, used)) => {
                out.push(message);
                offset += used;
            }
            None => {
                let rest = &datagram[offset..];
                let need = if rest.len() >= 4 {
                    HEADER_LEN + padded((be_u32(rest, 0) as usize).saturating_sub(HEADER_LEN))
                } else {
                    HEADER_LEN
                };
                return Err(VrpnWireError::Truncated {
                    offset,
                    need,
                    have: rest.len(),
                });
            }
        }
    }
    Ok(out)
}

/// Incremental decoder for the TCP stream: feed bytes in any chunking, take messages out.
#[derive(Debug, Default, Clone)]
pub struct StreamDecoder {
    buf: Vec<u8>,
    consumed: usize,
}

impl StreamDecoder {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn feed(&mut self, bytes: &[u8]) {
        if self.consumed > 0 && self.consumed == self.buf.len() {
            self.buf.clear();
            self.consumed = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete message. After an error the stream is desynchronised: reconnect.
    pub fn next_message(&mut self) -> Result<Option<Message>, VrpnWireError> {
        match parse_message(&self.buf, self.consumed)? {
            Some((m, used)) => {
                self.consumed += used;
                if self.consumed > 64 * 1024 {
                    self.buf.drain(..self.consumed);
                    self.consumed = 0;
                }
                Ok(Some(m))
            }
            None => Ok(None),
        }
    }
}

/// Body of a sender or type description: `u32` length (with NUL), name, NUL.
pub fn emit_description(name: &str) -> Vec<u8> {
    let mut body = Vec::with_capacity(name.len() + 5);
    body.extend_from_slice(&((name.len() + 1) as u32).to_be_bytes());
    body.extend_from_slice(name.as_bytes());
    body.push(0);
    body
}

/// The name in a sender/type description body.
pub fn parse_description(what: &'static str, body: &[u8]) -> Result<String, VrpnWireError> {
    let bad = |detail: String| VrpnWireError::BadDescription { what, detail };
    if body.len() < 4 {
        return Err(bad(format!(
            "body is {} bytes, needs a 4-byte length",
            body.len()
        )));
    }
    let len = be_u32(body, 0) as usize;
    let Some(name) = body.get(4..4usize.saturating_add(len)) else {
        return Err(bad(format!(
            "name length {len} at offset 0 runs past the {}-byte body",
            body.len()
        )));
    };
    let name = name.strip_suffix(&[0]).unwrap_or(name);
    if name.contains(&0) {
        return Err(bad("name contains a NUL byte".into()));
    }
    String::from_utf8(name.to_vec()).map_err(|_| bad("name is not UTF-8".into()))
}

/// Body of a UDP description: the NUL-terminated address.
pub fn emit_udp_description(address: &str) -> Vec<u8> {
    let mut body = address.as_bytes().to_vec();
    body.push(0);
    body
}

/// The address in a UDP description body.
pub fn parse_udp_description(body: &[u8]) -> Result<String, VrpnWireError> {
    let end = body.iter().position(|&b| b == 0).unwrap_or(body.len());
    String::from_utf8(body[..end].to_vec()).map_err(|_| VrpnWireError::BadDescription {
        what: "UDP",
        detail: "address is not UTF-8".into(),
    })
}

/// Longest connection request a server reads (its buffer is 200 bytes with the NUL).
pub const MAX_REQUEST_LEN: usize = 199;
/// Lowest TCP port a server calls back (lower ports are reserved).
pub const MIN_CALL_BACK_PORT: u16 = 1024;

/// A UDP-mode client's connection request: call me back at `host:port` (TCP).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConnectionRequest {
    pub host: String,
    pub port: u16,
}

/// The request datagram: `"<host> <port>"` and a NUL.
pub fn emit_connection_request(request: &ConnectionRequest) -> Vec<u8> {
    let mut out = format!("{} {}", request.host, request.port).into_bytes();
    out.push(0);
    out
}

fn is_request_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\n' | b'\r')
}

/// The next space-separated field of a request's text at or after `from`: its byte range
/// (empty at the end of the text).
fn request_field(text: &[u8], from: usize) -> (usize, usize) {
    let start = text[from..]
        .iter()
        .position(|&b| !is_request_space(b))
        .map_or(text.len(), |n| from + n);
    let end = text[start..]
        .iter()
        .position(|&b| is_request_space(b))
        .map_or(text.len(), |n| start + n);
    (start, end)
}

/// Parse a connection request datagram (text up to the first NUL or the end; spaces around
/// the fields are allowed, nothing else). Errors name the field and its byte offset.
pub fn parse_connection_request(datagram: &[u8]) -> Result<ConnectionRequest, VrpnWireError> {
    let bad = |offset: usize, field: &'static str, detail: String| VrpnWireError::BadRequest {
        offset,
        field,
        detail,
    };
    let end = datagram
        .iter()
        .position(|&b| b == 0)
        .unwrap_or(datagram.len());
    if end > MAX_REQUEST_LEN {
        return Err(bad(
            MAX_REQUEST_LEN,
            "length",
            format!("{end} bytes of text, at most {MAX_REQUEST_LEN}"),
        ));
    }
    let text = &datagram[..end];
    let (host_start, host_end) = request_field(text, 0);
    if host_start == host_end {
        return Err(bad(host_start, "host", "missing".into()));
    }
    if let Some(i) = text[host_start..host_end]
        .iter()
        .position(|&b| !(b.is_ascii_alphanumeric() || b == b'.'))
    {
        return Err(bad(
            host_start + i,
            "host",
            format!(
                "byte 0x{:02x} is not a letter, digit or dot",
                text[host_start + i]
            ),
        ));
    }
    let (port_start, port_end) = request_field(text, host_end);
    if port_start == port_end {
        return Err(bad(port_start, "port", "missing".into()));
    }
    let digits = &text[port_start..port_end];
    let port = if digits.iter().all(u8::is_ascii_digit) && digits.len() <= 5 {
        std::str::from_utf8(digits)
            .ok()
            .and_then(|d| d.parse::<u32>().ok())
    } else {
        None
    };
    let port = match port.map(u16::try_from) {
        Some(Ok(p)) if p >= MIN_CALL_BACK_PORT => p,
        Some(Ok(p)) => {
            return Err(bad(
                port_start,
                "port",
                format!("{p} is below {MIN_CALL_BACK_PORT} (reserved ports are not called back)"),
            ))
        }
        _ => {
            return Err(bad(
                port_start,
                "port",
                format!("{:?} is not a port number", String::from_utf8_lossy(digits)),
            ))
        }
    };
    if let Some(n) = text[port_end..].iter().position(|&b| !is_request_space(b)) {
        return Err(bad(port_end + n, "end", "text after the port".into()));
    }
    Ok(ConnectionRequest {
        // Letters, digits and dots only: ASCII.
        host: String::from_utf8_lossy(&text[host_start..host_end]).into_owned(),
        port,
    })
}

/// A tracker position/orientation report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PosQuat {
    pub sensor: i32,
    pub position: [f64; 3],
    /// x, y, z, w.
    pub quaternion: [f64; 4],
}

impl fmt::Display for PosQuat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "sensor {} pos {:?} quat {:?}",
            self.sensor, self.position, self.quaternion
        )
    }
}

pub fn parse_pos_quat(body: &[u8]) -> Result<PosQuat, VrpnWireError> {
    if body.len() != POS_QUAT_LEN {
        return Err(VrpnWireError::BadPosQuat { len: body.len() });
    }
    let f = |i: usize| {
        let at = 8 + 8 * i;
        let mut b = [0u8; 8];
        b.copy_from_slice(&body[at..at + 8]);
        f64::from_be_bytes(b)
    };
    Ok(PosQuat {
        sensor: be_u32(body, 0) as i32,
        position: [f(0), f(1), f(2)],
        quaternion: [f(3), f(4), f(5), f(6)],
    })
}

pub fn emit_pos_quat(report: &PosQuat) -> Vec<u8> {
    let mut body = Vec::with_capacity(POS_QUAT_LEN);
    body.extend_from_slice(&report.sensor.to_be_bytes());
    body.extend_from_slice(&report.sensor.to_be_bytes());
    for v in report.position.iter().chain(report.quaternion.iter()) {
        body.extend_from_slice(&v.to_be_bytes());
    }
    body
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cookie_is_24_bytes_with_two_spaces_and_mode_digit() {
        let c = cookie();
        assert_eq!(&c[..19], b"vrpn: ver. 07.35  0");
        assert!(c[19..].iter().all(|&b| b == 0));
        assert_eq!(check_cookie(&c), Ok((7, 35)));
        assert_eq!(check_cookie(b"vrpn: ver. 07.28  0\0\0\0\0\0"), Ok((7, 28)));
        assert_eq!(
            check_cookie(b"vrpn: ver. 08.00  0\0\0\0\0\0"),
            Err(VrpnWireError::IncompatibleVersion { major: 8 })
        );
        assert!(matches!(
            check_cookie(b"HTTP/1.1 400 Bad Request"),
            Err(VrpnWireError::BadCookie { .. })
        ));
    }

    #[test]
    fn message_round_trips_and_pads_to_eight() {
        let m = Message {
            time: VrpnTime { sec: 5, usec: 250 },
            sender: 2,
            message_type: SENDER_DESCRIPTION,
            body: emit_description("cf1"),
        };
        let mut out = vec![];
        emit_message(&mut out, &m);
        // 24 header + 8 body ("\0\0\0\x04cf1\0"): length field 32, no padding needed.
        assert_eq!(out.len(), 32);
        assert_eq!(&out[..4], &32u32.to_be_bytes());
        let (back, used) = parse_message(&out, 0).unwrap().unwrap();
        assert_eq!((back, used), (m, 32));
        assert_eq!(parse_description("sender", &out[24..]).unwrap(), "cf1");
    }

    #[test]
    fn stream_decoder_accepts_any_chunking() {
        let mut stream = vec![];
        for i in 0..5 {
            emit_message(
                &mut stream,
                &Message {
                    time: VrpnTime { sec: i, usec: 0 },
                    sender: i,
                    message_type: TYPE_DESCRIPTION,
                    body: emit_description(&"t".repeat(i as usize)),
                },
            );
        }
        for chunk in 1..stream.len() {
            let mut d = StreamDecoder::new();
            let mut got = vec![];
            for c in stream.chunks(chunk) {
                d.feed(c);
                while let Some(m) = d.next_message().unwrap() {
                    got.push(m.sender);
                }
            }
            assert_eq!(got, vec![0, 1, 2, 3, 4], "chunk size {chunk}");
        }
    }

    #[test]
    fn bad_length_and_truncation_name_the_offset() {
        let mut d = vec![];
        emit_message(
            &mut d,
            &Message {
                time: VrpnTime::default(),
                sender: 0,
                message_type: 0,
                body: vec![1; 3],
            },
        );
        let first = d.len();
        d.extend_from_slice(&10u32.to_be_bytes());
        d.extend_from_slice(&[0; 20]);
        assert_eq!(
            parse_datagram(&d),
            Err(VrpnWireError::BadLength {
                offset: first,
                length: 10
            })
        );
        d.truncate(first + 10);
        assert!(matches!(
            parse_datagram(&d),
            Err(VrpnWireError::Truncated { offset, .. }) if offset == first
        ));
    }

    #[test]
    fn pos_quat_round_trips_and_checks_length() {
        let r = PosQuat {
            sensor: 3,
            position: [1.0, -2.0, 0.5],
            quaternion: [0.0, 0.0, 0.0, 1.0],
        };
        let b = emit_pos_quat(&r);
        assert_eq!(b.len(), POS_QUAT_LEN);
        assert_eq!(parse_pos_quat(&b), Ok(r));
        assert_eq!(
            parse_pos_quat(&b[..60]),
            Err(VrpnWireError::BadPosQuat { len: 60 })
        );
        assert!(parse_description("type", &[0, 0, 0, 200, b'a']).is_err());
    }

    #[test]
    fn connection_request_round_trips_and_is_nul_terminated_text() {
        let r = ConnectionRequest {
            host: "192.168.1.20".into(),
            port: 40123,
        };
        let d = emit_connection_request(&r);
        assert_eq!(d, b"192.168.1.20 40123\0");
        assert_eq!(parse_connection_request(&d), Ok(r.clone()));
        // Without the NUL, with padding after it, with extra spaces: the same request.
        assert_eq!(
            parse_connection_request(b"192.168.1.20 40123"),
            Ok(r.clone())
        );
        assert_eq!(
            parse_connection_request(b"  192.168.1.20   40123 \0garbage"),
            Ok(r)
        );
        assert_eq!(
            parse_connection_request(b"tracker.lab 2000\0")
                .unwrap()
                .host,
            "tracker.lab"
        );
    }

    #[test]
    fn bad_connection_requests_name_the_field_and_offset() {
        let field_at = |d: &[u8]| match parse_connection_request(d) {
            Err(VrpnWireError::BadRequest { offset, field, .. }) => (field, offset),
            other => panic!("{d:?}: {other:?}"),
        };
        assert_eq!(field_at(b""), ("host", 0));
        assert_eq!(field_at(b"10.0.0.1"), ("port", 8));
        assert_eq!(field_at(b"10.0.0.1 "), ("port", 9));
        assert_eq!(field_at(b"10.0;0.1 4000"), ("host", 4));
        assert_eq!(field_at(b"10.0.0.1 80"), ("port", 9));
        assert_eq!(field_at(b"10.0.0.1 70000"), ("port", 9));
        assert_eq!(field_at(b"10.0.0.1 4x00"), ("port", 9));
        assert_eq!(field_at(b"10.0.0.1 4000 5"), ("end", 14));
        assert_eq!(field_at(&[b'a'; 300]), ("length", MAX_REQUEST_LEN));
        assert_eq!(field_at(&[0xff, b' ', b'9', b'9', b'9', b'9']), ("host", 0));
        let e = parse_connection_request(b"10.0.0.1 80")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("byte 9 (port)") && e.contains("below 1024"),
            "{e}"
        );
    }
}
