//! CRTP over UART: one Crazyflie on a serial line, syslink framing (`serialport`).
//!
//! The Crazyflie side is the firmware built with `UART2_LINK` (CRTP on UART2, pins TX2/RX2
//! of the right expansion header) at the URI's baud rate (default 115 200). Framing is
//! syslink (`BC CF type len data ck_a ck_b`, [`firmware_protocol::link::syslink`]): every
//! CRTP packet travels as one `RADIO_RAW` (0x00) frame, header byte first.
//!
//! Contract, chosen to match the radio transports so the station needs no special case:
//! - **Unicast** = write one frame, then wait up to `reply_timeout` (real time, default
//!   20 ms) for one `RADIO_RAW` frame from the drone: that frame is the "ack" and its
//!   CRTP packet the downlink (a null packet `0xF3`-style means "nothing to say"). No
//!   reply in time is `NoAck`. A UART does not lose packets, so there is no safelink and
//!   no retry count (`retries` is always 0). Frames of other types (RSSI, battery) and
//!   extra `RADIO_RAW` frames are kept: extra packets are delivered with the next acks.
//! - **Broadcast** = write the frame, expect no reply (the drone on the line is also one of
//!   "all").
//! - **Link loss**: no frame from the drone for `link_timeout` (virtual `now`).
//! - **Errors**: open and I/O failures are one line naming the port (not found, permission
//!   denied, busy, disconnected); corrupted input is counted, resynchronised and skipped.
//!   No read waits longer than `reply_timeout`.
//!
//! The address of a serial link is the default `E7E7E7E7E7` (a UART has no addressing);
//! [`SerialTransport::address`] tells callers which one to use.

use std::collections::VecDeque;
use std::io::{Read, Write};
use std::time::{Duration, Instant};

use firmware_protocol::link::health::{LinkHealth, DEFAULT_LINK_TIMEOUT};
use firmware_protocol::link::safelink::is_null_header;
use firmware_protocol::link::syslink::{encode_crtp, SyslinkDecoder, SyslinkType, MAX_FRAME_LEN};
#[cfg(feature = "serial")]
use firmware_protocol::link::SerialUri;

use super::{
    Ack, Destination, RadioAddress, SendOutcome, Transport, TransportError, TransportStats,
};

pub use crate::transport::MAX_CRTP_PACKET;
/// The address a serial link answers to.
pub const SERIAL_ADDRESS: RadioAddress = RadioAddress([0xE7; 5]);

/// Settings of one serial link.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialConfig {
    pub reply_timeout: Duration,
    pub link_timeout: Duration,
}

impl Default for SerialConfig {
    fn default() -> Self {
        SerialConfig {
            reply_timeout: Duration::from_millis(20),
            link_timeout: DEFAULT_LINK_TIMEOUT,
        }
    }
}

/// Counters specific to the serial link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SerialCounters {
    pub frames_in: u64,
    pub checksum_errors: u64,
    pub length_errors: u64,
    pub skipped_bytes: u64,
    /// Frames of other syslink types received (and ignored).
    pub other_frames: u64,
}

/// A CRTP-over-UART link as a [`Transport`], over any byte stream (a `serialport` port in
/// production; tests use a pseudo-terminal).
pub struct SerialTransport<P: Read + Write + Send> {
    port: P,
    name: String,
    baud: u32,
    config: SerialConfig,
    decoder: SyslinkDecoder,
    /// CRTP packets received and not yet handed out.
    inbox: VecDeque<Vec<u8>>,
    health: Option<LinkHealth>,
    stats: TransportStats,
    other_frames: u64,
}

impl<P: Read + Write + Send> std::fmt::Debug for SerialTransport<P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialTransport")
            .field("name", &self.name)
            .field("baud", &self.baud)
            .field("counters", &self.counters())
            .finish()
    }
}

fn io_error(what: &str, e: &std::io::Error) -> TransportError {
    use std::io::ErrorKind as K;
    let what = what.to_string();
    match e.kind() {
        K::NotFound => TransportError::NotFound { what },
        K::PermissionDenied => TransportError::PermissionDenied { what },
        K::BrokenPipe | K::UnexpectedEof | K::ConnectionReset => {
            TransportError::Disconnected { what }
        }
        _ if e.raw_os_error() == Some(libc::EBUSY) => TransportError::Busy { what },
        _ if e.raw_os_error() == Some(libc::EIO) || e.raw_os_error() == Some(libc::ENXIO) => {
            TransportError::Disconnected { what }
        }
        _ => TransportError::Device {
            what,
            detail: e.to_string(),
        },
    }
}

#[cfg(feature = "serial")]
fn serialport_error(what: &str, e: serialport::Error) -> TransportError {
    match e.kind() {
        serialport::ErrorKind::Io(kind) => {
            io_error(what, &std::io::Error::new(kind, e.description))
        }
        serialport::ErrorKind::NoDevice => {
            // serialport reports both "missing" and "busy" as NoDevice; its text says which.
            if e.description.to_lowercase().contains("busy") {
                TransportError::Busy {
                    what: what.to_string(),
                }
            } else {
                TransportError::NotFound {
                    what: what.to_string(),
                }
            }
        }
        _ => TransportError::Device {
            what: what.to_string(),
            detail: e.description,
        },
    }
}

/// Open the port of a `serial://` URI.
#[cfg(feature = "serial")]
pub fn open_serial(
    uri: &SerialUri,
    config: SerialConfig,
) -> Result<SerialTransport<serialport::TTYPort>, TransportError> {
    let name = uri.to_string();
    let path = uri.device_path();
    if !std::path::Path::new(&path).exists() {
        return Err(TransportError::NotFound {
            what: format!("{name}: {path}"),
        });
    }
    let port = serialport::new(&path, uri.baud)
        .timeout(Duration::from_millis(2))
        .open_native()
        .map_err(|e| serialport_error(&format!("{name}: {path}"), e))?;
    Ok(SerialTransport::new(port, &name, uri.baud, config))
}

impl<P: Read + Write + Send> SerialTransport<P> {
    /// Wrap an open byte stream whose reads time out quickly (a few ms).
    pub fn new(port: P, name: &str, baud: u32, config: SerialConfig) -> Self {
        SerialTransport {
            port,
            name: name.to_string(),
            baud,
            config,
            decoder: SyslinkDecoder::new(),
            inbox: VecDeque::new(),
            health: None,
            stats: TransportStats::default(),
            other_frames: 0,
        }
    }

    /// The radio address to use for this drone.
    pub fn address(&self) -> RadioAddress {
        SERIAL_ADDRESS
    }

    pub fn baud(&self) -> u32 {
        self.baud
    }

    /// Framing counters.
    pub fn counters(&self) -> SerialCounters {
        let d = self.decoder.stats();
        SerialCounters {
            frames_in: d.frames,
            checksum_errors: d.checksum_errors,
            length_errors: d.length_errors,
            skipped_bytes: d.skipped_bytes,
            other_frames: self.other_frames,
        }
    }

    fn health(&mut self, now: Duration) -> &mut LinkHealth {
        let timeout = self.config.link_timeout;
        self.health
            .get_or_insert_with(|| LinkHealth::new(now, timeout))
    }

    fn write_packet(&mut self, packet: &[u8]) -> Result<(), TransportError> {
        let mut frame = [0u8; MAX_FRAME_LEN];
        let n = encode_crtp(packet, &mut frame).map_err(|e| TransportError::Device {
            what: self.name.clone(),
            detail: e.to_string(),
        })?;
        self.port
            .write_all(&frame[..n])
            .and_then(|_| self.port.flush())
            .map_err(|e| io_error(&self.name, &e))
    }

    /// Read what is there (one read call, bounded by the port's timeout) into the inbox;
    /// returns how many CRTP packets arrived.
    fn pump(&mut self) -> Result<usize, TransportError> {
        let mut buf = [0u8; 256];
        let n = match self.port.read(&mut buf) {
            Ok(0) => {
                return Err(TransportError::Disconnected {
                    what: self.name.clone(),
                })
            }
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::Interrupted
                ) =>
            {
                return Ok(0)
            }
            Err(e) => return Err(io_error(&self.name, &e)),
        };
        let mut arrived = 0;
        let inbox = &mut self.inbox;
        let other = &mut self.other_frames;
        self.decoder.feed(&buf[..n], |r| {
            if let Ok(frame) = r {
                if frame.kind == SyslinkType::RadioRaw && !frame.data().is_empty() {
                    inbox.push_back(frame.data().to_vec());
                    arrived += 1;
                } else {
                    *other += 1;
                }
            }
        });
        Ok(arrived)
    }

    /// Wait up to `reply_timeout` for one CRTP packet from the drone.
    fn wait_reply(&mut self) -> Result<Option<Vec<u8>>, TransportError> {
        let deadline = Instant::now() + self.config.reply_timeout;
        loop {
            if let Some(p) = self.inbox.pop_front() {
                return Ok(Some(p));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            self.pump()?;
        }
    }
}

impl<P: Read + Write + Send> Transport for SerialTransport<P> {
    fn name(&self) -> &str {
        &self.name
    }

    /// A syslink frame of a 31-byte packet is 37 bytes = 370 bits at 8N1; halve that for
    /// the request/reply turn-around.
    fn budget_packets_per_s(&self) -> f64 {
        self.baud as f64 / 10.0 / 37.0 / 2.0
    }

    fn send(
        &mut self,
        now: Duration,
        destination: Destination,
        packet: &[u8],
    ) -> Result<SendOutcome, TransportError> {
        crate::transport::check_packet(&self.name, packet)?;
        self.health(now);
        match destination {
            Destination::Broadcast => {
                self.write_packet(packet)?;
                self.stats.broadcast_sent += 1;
                Ok(SendOutcome::Broadcast)
            }
            Destination::Unicast(_) => {
                self.write_packet(packet)?;
                self.stats.unicast_sent += 1;
                match self.wait_reply()? {
                    None => {
                        self.health(now).on_no_ack(0);
                        Ok(SendOutcome::NoAck)
                    }
                    Some(reply) => {
                        self.stats.unicast_acked += 1;
                        let health = self.health(now);
                        health.on_ack(now, 0, false, None);
                        let downlink = match reply.first() {
                            Some(&h) if !is_null_header(h) => {
                                health.on_downlink(false);
                                Some(reply)
                            }
                            _ => None,
                        };
                        if downlink.is_some() {
                            self.stats.downlink_received += 1;
                        }
                        Ok(SendOutcome::Acked(Ack {
                            downlink,
                            ..Ack::default()
                        }))
                    }
                }
            }
        }
    }

    fn stats(&self) -> TransportStats {
        self.stats.clone()
    }

    fn connect(&mut self, now: Duration, _address: RadioAddress) -> Result<bool, TransportError> {
        self.health(now);
        let out = self.send(now, Destination::Unicast(SERIAL_ADDRESS), &[0xFF])?;
        Ok(matches!(out, SendOutcome::Acked(_)))
    }

    fn lost_links(&self, now: Duration) -> Vec<RadioAddress> {
        match &self.health {
            Some(h) if h.is_lost(now) => vec![SERIAL_ADDRESS],
            _ => Vec::new(),
        }
    }
}
