//! The simulated lab's motion capture as a VRPN server, so `flockd fly` (`mocap.kind =
//! "vrpn"`) and other VRPN clients see the lab's drones as a real tracker would show them.
//!
//! Contract: a TCP listener (VRPN's TCP connection mode: the client dials the server);
//! each client gets the cookie exchange (major version 7 checked, [`wire::check_cookie`]),
//! then one sender description per body (sender id = body index + 1, name = the
//! simulated mocap's body name, e.g. `cf1`) and the `vrpn_Tracker Pos_Quat` type
//! (id 1), then one Pos_Quat report (sensor 0) per body of every frame
//! [`VrpnPublisher::publish`] is given, over TCP, timestamped with the frame's source time.
//! What clients send after their cookie (their own descriptions, a UDP description) is
//! read and ignored; reports always travel by TCP. A client whose handshake fails or
//! whose socket errors or is full is dropped; accepting never blocks the caller for longer than the
//! handshake timeout of one new client.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::time::Duration;

use crate::mocap::vrpn::wire::{
    self, emit_description, emit_message, emit_pos_quat, Message, PosQuat, VrpnTime, COOKIE_LEN,
    SENDER_DESCRIPTION, TRACKER_POS_QUAT, TYPE_DESCRIPTION,
};
use crate::model::MocapFrame;

/// Longest wait for a new client's cookie.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_millis(500);
/// The Pos_Quat type's id on this server.
const POS_QUAT_TYPE: i32 = 1;

/// A VRPN tracker server for a fixed set of body names.
pub struct VrpnPublisher {
    listener: TcpListener,
    bodies: Vec<String>,
    clients: Vec<TcpStream>,
    /// Clients that completed the handshake, in total.
    pub clients_served: u64,
}

impl VrpnPublisher {
    /// Listen on `address` for clients of the trackers `bodies`.
    pub fn bind(address: SocketAddr, bodies: Vec<String>) -> std::io::Result<Self> {
        let listener = TcpListener::bind(address)?;
        listener.set_nonblocking(true)?;
        Ok(VrpnPublisher {
            listener,
            bodies,
            clients: Vec::new(),
            clients_served: 0,
        })
    }

    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// Accept waiting clients (handshake each), then drop what clients sent.
    pub fn accept(&mut self) {
        while let Ok((stream, _)) = self.listener.accept() {
            if let Ok(stream) = self.handshake(stream) {
                self.clients.push(stream);
                self.clients_served += 1;
            }
        }
        let mut buf = [0u8; 512];
        self.clients.retain_mut(|c| loop {
            match c.read(&mut buf) {
                Ok(0) => return false,
                Ok(_) => continue,
                Err(e) if e.kind() == ErrorKind::WouldBlock => return true,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(_) => return false,
            }
        });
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
        let mut out = Vec::new();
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
            emit_message(
                &mut out,
                &Message {
                    time,
                    sender: index as i32 + 1,
                    message_type: POS_QUAT_TYPE,
                    body: emit_pos_quat(&report),
                },
            );
        }
        // A client that cannot take a frame at once is dropped (a partial write would
        // desynchronise its stream); VRPN clients reconnect.
        self.clients.retain_mut(|c| c.write_all(&out).is_ok());
    }
}
