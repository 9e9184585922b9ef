//! The simulated lab's motion capture as a VRPN server, so `flockd fly` (`mocap.kind =
//! "vrpn"`) and other VRPN clients see the lab's drones as a real tracker would show them.
//!
//! Contract: a TCP listener and a UDP socket on the same port, serving both of VRPN's
//! connection modes as a real VRPN server does:
//!
//! - **UDP mode** (a real `vrpn_Tracker_Remote`, flockd's `transport = "udp"`): a connection
//!   request datagram (`"<client address> <client TCP port>"`, [`wire::parse_connection_request`])
//!   makes the server connect back to that TCP port; reports go by UDP to the address and
//!   port of the client's UDP description, by TCP until that description has arrived. A
//!   request for a call-back address already connected is ignored (clients repeat requests
//!   until called back); a malformed request is counted in `bad_requests` and ignored.
//! - **TCP-only mode** (the client dials the port): reports always travel by TCP; a UDP
//!   description from such a client is ignored, as a real server does.
//!
//! Each client gets the cookie exchange (major version 7 checked, [`wire::check_cookie`]),
//! then one sender description per body (sender id = body index + 1, name = the simulated
//! mocap's body name, e.g. `cf1`) and the `vrpn_Tracker Pos_Quat` type (id 1), then one
//! Pos_Quat report (sensor 0) per body of every frame [`VrpnPublisher::publish`] is given,
//! timestamped with the frame's source time (UDP: messages packed into datagrams of at most
//! [`MAX_DATAGRAM`] bytes). What clients send besides a UDP description is read and
//! ignored. A client whose handshake fails, whose TCP stream does not frame or whose
//! socket errors or is full is dropped; [`VrpnPublisher::accept`] never blocks the caller for
//! longer than the connect and handshake timeouts of one new client.

use std::io::{ErrorKind, Read, Write};
use std::net::{IpAddr, SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::time::Duration;

use crate::mocap::vrpn::wire::{
    self, emit_description, emit_message, emit_pos_quat, Message, PosQuat, StreamDecoder, VrpnTime,
    COOKIE_LEN, SENDER_DESCRIPTION, TRACKER_POS_QUAT, TYPE_DESCRIPTION, UDP_DESCRIPTION,
};
use crate::model::MocapFrame;

/// Longest wait for a new client's cookie.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_millis(500);
/// The Pos_Quat type's id on this server.
const POS_QUAT_TYPE: i32 = 1;
/// Largest report datagram (VRPN's own UDP buffer: an Ethernet frame's UDP payload).
pub const MAX_DATAGRAM: usize = 1472;

/// One connected client.
struct Client {
    tcp: TcpStream,
    decoder: StreamDecoder,
    /// UDP mode: the address this client asked to be called back at.
    called_back: Option<SocketAddr>,
    /// UDP mode, once the client's UDP description arrived: where reports go.
    udp_to: Option<SocketAddr>,
}

/// A VRPN tracker server for a fixed set of body names.
pub struct VrpnPublisher {
    listener: TcpListener,
    /// Connection requests in, reports out (UDP mode).
    udp: UdpSocket,
    bodies: Vec<String>,
    clients: Vec<Client>,
    /// Clients that completed the handshake, in total (both modes).
    pub clients_served: u64,
    /// Of those, clients called back after a UDP connection request.
    pub udp_clients_served: u64,
    /// Connection request datagrams that did not parse, or named a host that is not an
    /// IP address, or whose call-back failed.
    pub bad_requests: u64,
}

impl VrpnPublisher {
    /// Listen on `address` (TCP and UDP, the same port) for clients of the trackers
    /// `bodies`. Port 0 picks a port free for TCP, then binds UDP on the same number.
    pub fn bind(address: SocketAddr, bodies: Vec<String>) -> std::io::Result<Self> {
        let listener = TcpListener::bind(address)?;
        listener.set_nonblocking(true)?;
        let udp = UdpSocket::bind(listener.local_addr()?)?;
        udp.set_nonblocking(true)?;
        Ok(VrpnPublisher {
            listener,
            udp,
            bodies,
            clients: Vec::new(),
            clients_served: 0,
            udp_clients_served: 0,
            bad_requests: 0,
        })
    }

    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// Accept waiting clients of both modes (handshake each), then read what clients sent.
    pub fn accept(&mut self) {
        while let Ok((stream, _)) = self.listener.accept() {
            if let Ok(tcp) = self.handshake(stream) {
                self.clients.push(Client {
                    tcp,
                    decoder: StreamDecoder::new(),
                    called_back: None,
                    udp_to: None,
                });
                self.clients_served += 1;
            }
        }
        self.answer_connection_requests();
        let mut buf = [0u8; 2048];
        self.clients.retain_mut(|c| loop {
            match c.tcp.read(&mut buf) {
                Ok(0) => return false,
                Ok(n) => {
                    c.decoder.feed(&buf[..n]);
                    loop {
                        match c.decoder.next_message() {
                            Ok(Some(m)) if m.message_type == UDP_DESCRIPTION => {
                                // A TCP-only client's UDP description is ignored.
                                if c.called_back.is_some() {
                                    c.udp_to = udp_destination(&m);
                                }
                            }
                            Ok(Some(_)) => {}
                            Ok(None) => break,
                            Err(_) => return false,
                        }
                    }
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => return true,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(_) => return false,
            }
        });
    }

    /// UDP mode: call back every client whose connection request is waiting.
    fn answer_connection_requests(&mut self) {
        let mut buf = [0u8; 512];
        while let Ok((n, _from)) = self.udp.recv_from(&mut buf) {
            let Ok(request) = wire::parse_connection_request(&buf[..n]) else {
                self.bad_requests += 1;
                continue;
            };
            let Ok(ip) = request.host.parse::<IpAddr>() else {
                self.bad_requests += 1;
                continue;
            };
            let call_back = SocketAddr::new(ip, request.port);
            if self
                .clients
                .iter()
                .any(|c| c.called_back == Some(call_back))
            {
                continue; // a repeat of a request already answered
            }
            let connected = TcpStream::connect_timeout(&call_back, HANDSHAKE_TIMEOUT)
                .and_then(|stream| self.handshake(stream));
            match connected {
                Ok(tcp) => {
                    self.clients.push(Client {
                        tcp,
                        decoder: StreamDecoder::new(),
                        called_back: Some(call_back),
                        udp_to: None,
                    });
                    self.clients_served += 1;
                    self.udp_clients_served += 1;
                }
                Err(_) => self.bad_requests += 1,
            }
        }
    }

    fn handshake(&self, mut stream: TcpStream) -> std::io::Result<TcpStream> {
        stream.set_nonblocking(false)?;
        stream.set_read_timeout(Some(HANDSHAKE_TIMEOUT))?;
        stream.set_nodelay(true)?;
        stream.write_all(&wire::cookie())?;
        let mut theirs = [0u8; COOKIE_LEN];
        stream.read_exact(&mut theirs)?;
        wire::check_cookie(&theirs)
            .map_err(|e| std::io::Error::new(ErrorKind::InvalidData, e.to_string()))?;
        let mut out = Vec::new();
        for (id, name) in (1..).zip(&self.bodies) {
            emit_message(
                &mut out,
                &Message {
                    time: VrpnTime::default(),
                    sender: id,
                    message_type: SENDER_DESCRIPTION,
                    body: emit_description(name),
                },
            );
        }
        emit_message(
            &mut out,
            &Message {
                time: VrpnTime::default(),
                sender: POS_QUAT_TYPE,
                message_type: TYPE_DESCRIPTION,
                body: emit_description(TRACKER_POS_QUAT),
            },
        );
        stream.write_all(&out)?;
        stream.set_nonblocking(true)?;
        Ok(stream)
    }

    /// Send one report per known body of `frame` to every client.
    pub fn publish(&mut self, frame: &MocapFrame) {
        if self.clients.is_empty() {
            return;
        }
        let time = VrpnTime::from_secs_f64(
            frame
                .source_time_s
                .unwrap_or(frame.received_at.as_secs_f64()),
        );
        // One byte string for TCP clients; the same messages cut into datagrams for UDP.
        let mut stream = Vec::new();
        let mut datagrams: Vec<Vec<u8>> = vec![Vec::new()];
        for body in &frame.bodies {
            let Some(index) = self.bodies.iter().position(|n| *n == body.name) else {
                continue;
            };
            let q = body
                .orientation
                .unwrap_or_else(crate::model::Quat::identity);
            let report = PosQuat {
                sensor: 0,
                position: body.position.into(),
                quaternion: [q.i, q.j, q.k, q.w],
            };
            let mut message = Vec::new();
            emit_message(
                &mut message,
                &Message {
                    time,
                    sender: index as i32 + 1,
                    message_type: POS_QUAT_TYPE,
                    body: emit_pos_quat(&report),
                },
            );
            stream.extend_from_slice(&message);
            match datagrams.last_mut() {
                Some(d) if d.len() + message.len() <= MAX_DATAGRAM => d.extend(message),
                _ => datagrams.push(message),
            }
        }
        let udp = &self.udp;
        // A client that cannot take a frame at once is dropped (a partial write would
        // desynchronise its stream); VRPN clients reconnect. A lost datagram is only lost.
        self.clients.retain_mut(|c| match c.udp_to {
            Some(to) => {
                for d in datagrams.iter().filter(|d| !d.is_empty()) {
                    let _ = udp.send_to(d, to);
                }
                true
            }
            None => c.tcp.write_all(&stream).is_ok(),
        });
    }
}

/// Where a UDP description asks reports to go: its body's address, its sender field's port.
fn udp_destination(m: &Message) -> Option<SocketAddr> {
    let ip: IpAddr = wire::parse_udp_description(&m.body).ok()?.parse().ok()?;
    let port = u16::try_from(m.sender).ok()?;
    Some(SocketAddr::new(ip, port))
}
