//! CRTP over UDP: one Crazyflie or simulator per `udp://host:port` link, one CRTP packet
//! per datagram (cflib's UDP driver convention; `flockd lab` and CrazySim's
//! software-in-the-loop firmware serve it).
//!
//! Contract, chosen to match the radio transports so the station needs no special case:
//! - **Unicast** = send the packet as one datagram (null polls `[0xFF]` included: the peer
//!   answers them, which keeps the link alive when the drone has nothing else to say),
//!   then take every datagram that has arrived (never waiting). The outcome is `Acked`
//!   while the peer was heard within `link_timeout`, and its downlink is the oldest
//!   non-null packet received and not yet handed out (answers come on later exchanges, as
//!   on the radio, and the station polls for them); `NoAck` when the peer has been silent
//!   longer or refused the datagram (nobody listening on the port). `retries` is always 0.
//! - **Keep-alive**: a send when the peer has been silent for [`KEEPALIVE`] (and no probe
//!   went out in that time) is followed by the probe `[0xFF]`, which the peer answers: a
//!   drone with nothing to say (no log blocks, no pending answers) stays linked while
//!   the station streams setpoints and poses, as the radio's acks keep it.
//! - **Broadcast** = send the datagram (the one peer is also one of "all"), no reply.
//! - **Greeting**: a lone `0xF3` from the peer before it sent any CRTP data is answered
//!   with a lone `0xF3` (CrazySim's SITL firmware repeats `0xF3` until answered).
//! - **Connect** sends the probe `[0xFF]` and waits up to `connect_timeout` (real time,
//!   default 100 ms, cflib's scan timeout) for any datagram.
//! - **Link loss**: nothing received for longer than `link_timeout` (virtual `now`).
//! - Datagrams from other addresses are dropped (the socket is connected to the peer);
//!   empty and over-long ones are counted and dropped. No read ever blocks.
//!
//! A UDP link has no radio addressing: the drone's address is the default `E7E7E7E7E7`.

use std::collections::VecDeque;
use std::net::{ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

use firmware_protocol::link::health::{LinkHealth, DEFAULT_LINK_TIMEOUT};
use firmware_protocol::link::safelink::is_null_header;
use firmware_protocol::link::UdpUri;

use super::{
    Ack, Destination, RadioAddress, SendOutcome, Transport, TransportError, TransportStats,
};

pub use crate::transport::MAX_CRTP_PACKET;
/// The probe: a lone null packet (cflib's scan sends the same).
pub const PROBE: u8 = 0xFF;
/// The greeting CrazySim's SITL firmware repeats until it is answered with the same byte.
pub const GREETING: u8 = 0xF3;

/// Silence after which a send is followed by a probe (see the module docs).
pub const KEEPALIVE: Duration = Duration::from_millis(100);

/// Settings of one UDP link.
#[derive(Debug, Clone, PartialEq)]
pub struct UdpConfig {
    pub connect_timeout: Duration,
    pub link_timeout: Duration,
    /// Packets per second the station may send on this link.
    pub budget_packets_per_s: f64,
}

impl Default for UdpConfig {
    fn default() -> Self {
        UdpConfig {
            connect_timeout: Duration::from_millis(100),
            link_timeout: DEFAULT_LINK_TIMEOUT,
            budget_packets_per_s: 1000.0,
        }
    }
}

/// Counters specific to the UDP link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct UdpCounters {
    pub datagrams_in: u64,
    pub datagrams_out: u64,
    /// Lone `0xF3` greetings answered.
    pub greetings_answered: u64,
    /// Empty or over-long datagrams dropped.
    pub bad_datagrams: u64,
}

/// A CRTP-over-UDP link as a [`Transport`].
#[derive(Debug)]
pub struct UdpTransport {
    socket: UdpSocket,
    name: String,
    config: UdpConfig,
    inbox: VecDeque<Vec<u8>>,
    /// When the peer was last heard, on the caller's clock.
    health: Option<LinkHealth>,
    heard_since_send: bool,
    /// When the peer was last heard and the last probe went out, on the caller's clock.
    last_heard: Option<Duration>,
    last_probe: Option<Duration>,
    refused: bool,
    crtp_seen: bool,
    stats: TransportStats,
    counters: UdpCounters,
}

fn io_error(what: &str, e: &std::io::Error) -> TransportError {
    TransportError::Device {
        what: what.to_string(),
        detail: e.to_string(),
    }
}

/// Open a `udp://` link: a local socket on an ephemeral port, connected to the peer.
pub fn open_udp(uri: &UdpUri, config: UdpConfig) -> Result<UdpTransport, TransportError> {
    let name = uri.to_string();
    let peer = uri
        .socket_address()
        .to_socket_addrs()
        .map_err(|e| io_error(&name, &e))?
        .next()
        .ok_or_else(|| TransportError::NotFound {
            what: format!("{name}: the host has no address"),
        })?;
    let local = if peer.is_ipv4() {
        "0.0.0.0:0"
    } else {
        "[::]:0"
    };
    let socket = UdpSocket::bind(local).map_err(|e| io_error(&name, &e))?;
    socket.connect(peer).map_err(|e| io_error(&name, &e))?;
    UdpTransport::new(socket, &name, config)
}

impl UdpTransport {
    /// Wrap a UDP socket already connected to its peer.
    pub fn new(socket: UdpSocket, name: &str, config: UdpConfig) -> Result<Self, TransportError> {
        socket
            .set_nonblocking(true)
            .map_err(|e| io_error(name, &e))?;
        Ok(UdpTransport {
            socket,
            name: name.to_string(),
            config,
            inbox: VecDeque::new(),
            health: None,
            heard_since_send: false,
            last_heard: None,
            last_probe: None,
            refused: false,
            crtp_seen: false,
            stats: TransportStats::default(),
            counters: UdpCounters::default(),
        })
    }

    /// The radio address to use for this drone.
    pub fn address(&self) -> RadioAddress {
        RadioAddress([0xE7; 5])
    }

    pub fn counters(&self) -> UdpCounters {
        self.counters
    }

    fn health(&mut self, now: Duration) -> &mut LinkHealth {
        let timeout = self.config.link_timeout;
        self.health
            .get_or_insert_with(|| LinkHealth::new(now, timeout))
    }

    fn send_datagram(&mut self, packet: &[u8]) -> Result<(), TransportError> {
        match self.socket.send(packet) {
            Ok(_) => {
                self.counters.datagrams_out += 1;
                Ok(())
            }
            // A connected UDP socket reports the peer's "port unreachable" on a later call.
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {
                self.refused = true;
                Ok(())
            }
            Err(e) => Err(io_error(&self.name, &e)),
        }
    }

    /// Take every datagram that has arrived; returns how many.
    fn pump(&mut self) -> Result<usize, TransportError> {
        let mut buf = [0u8; 64];
        let mut arrived = 0;
        loop {
            match self.socket.recv(&mut buf) {
                Ok(n) => {
                    arrived += 1;
                    self.counters.datagrams_in += 1;
                    self.refused = false;
                    let packet = &buf[..n];
                    if packet.is_empty() || packet.len() > MAX_CRTP_PACKET {
                        self.counters.bad_datagrams += 1;
                        continue;
                    }
                    if is_null_header(packet[0]) {
                        if packet == [GREETING] && !self.crtp_seen {
                            self.send_datagram(&[GREETING])?;
                            self.counters.greetings_answered += 1;
                        }
                        continue;
                    }
                    self.crtp_seen = true;
                    self.inbox.push_back(packet.to_vec());
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted
                    ) =>
                {
                    return Ok(arrived)
                }
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {
                    self.refused = true;
                    return Ok(arrived);
                }
                Err(e) => return Err(io_error(&self.name, &e)),
            }
        }
    }

    /// Take what arrived and note the peer as heard at `now` if anything did.
    fn listen(&mut self, now: Duration) -> Result<(), TransportError> {
        if self.pump()? > 0 {
            self.heard_since_send = true;
            self.last_heard = Some(now);
            self.health(now).on_ack(now, 0, false, None);
        }
        Ok(())
    }
}

impl Transport for UdpTransport {
    fn name(&self) -> &str {
        &self.name
    }

    fn budget_packets_per_s(&self) -> f64 {
        self.config.budget_packets_per_s
    }

    fn send(
        &mut self,
        now: Duration,
        destination: Destination,
        packet: &[u8],
    ) -> Result<SendOutcome, TransportError> {
        crate::transport::check_packet(&self.name, packet)?;
        self.health(now);
        self.send_datagram(packet)?;
        self.listen(now)?;
        let silent =
            |since: Option<Duration>| since.is_none_or(|t| now.saturating_sub(t) >= KEEPALIVE);
        if packet != [PROBE] && silent(self.last_heard) && silent(self.last_probe) {
            self.send_datagram(&[PROBE])?;
            self.last_probe = Some(now);
        }
        match destination {
            Destination::Broadcast => {
                self.stats.broadcast_sent += 1;
                Ok(SendOutcome::Broadcast)
            }
            Destination::Unicast(_) => {
                self.stats.unicast_sent += 1;
                let alive = !self.refused && !self.health(now).is_lost(now);
                if !alive {
                    self.health(now).on_no_ack(0);
                    return Ok(SendOutcome::NoAck);
                }
                self.stats.unicast_acked += 1;
                let downlink = self.inbox.pop_front();
                if downlink.is_some() {
                    self.health(now).on_downlink(false);
                    self.stats.downlink_received += 1;
                }
                Ok(SendOutcome::Acked(Ack {
                    downlink,
                    ..Ack::default()
                }))
            }
        }
    }

    fn stats(&self) -> TransportStats {
        self.stats.clone()
    }

    /// Probe the peer and wait up to `connect_timeout` for any datagram; starts the
    /// link-loss clock at `now`.
    fn connect(&mut self, now: Duration, _address: RadioAddress) -> Result<bool, TransportError> {
        self.health = Some(LinkHealth::new(now, self.config.link_timeout));
        self.heard_since_send = false;
        self.send_datagram(&[PROBE])?;
        self.last_probe = Some(now);
        self.stats.unicast_sent += 1;
        let deadline = Instant::now() + self.config.connect_timeout;
        loop {
            self.listen(now)?;
            if self.heard_since_send {
                self.stats.unicast_acked += 1;
                return Ok(true);
            }
            if Instant::now() >= deadline {
                return Ok(false);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn lost_links(&self, now: Duration) -> Vec<RadioAddress> {
        match &self.health {
            Some(h) if h.is_lost(now) => vec![self.address()],
            _ => Vec::new(),
        }
    }
}
