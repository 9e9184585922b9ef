//! `udp://` links (`transport::udp`) against a peer socket playing the drone: the connect
//! probe, answers delivered as later acks' downlinks, CrazySim's `0xF3` greeting, and link
//! loss after silence (virtual time).

use std::net::UdpSocket;
use std::time::Duration;

use firmware_protocol::link::{LinkUri, UdpUri};
use flockd::transport::udp::{open_udp, UdpConfig};
use flockd::transport::{Destination, RadioAddress, SendOutcome, Transport};

fn peer() -> (UdpSocket, UdpUri) {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    socket
        .set_read_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    let port = socket.local_addr().unwrap().port();
    let LinkUri::Udp(uri) = LinkUri::parse(&format!("udp://127.0.0.1:{port}")).unwrap() else {
        unreachable!()
    };
    (socket, uri)
}

fn recv(socket: &UdpSocket) -> (Vec<u8>, std::net::SocketAddr) {
    let mut buf = [0u8; 64];
    let (n, from) = socket.recv_from(&mut buf).unwrap();
    (buf[..n].to_vec(), from)
}

/// The next datagram that is not a lone null packet (probes, polls, greeting answers).
fn recv_crtp(socket: &UdpSocket) -> Vec<u8> {
    loop {
        let (packet, _) = recv(socket);
        if !(packet.len() == 1 && packet[0] & 0xF3 == 0xF3) {
            return packet;
        }
    }
}

/// Unicast `packet` at `now` until the transport has taken what the peer sent (datagrams
/// on loopback arrive within microseconds; the loop bounds the wait).
fn downlink_after(link: &mut impl Transport, now: Duration) -> Option<Vec<u8>> {
    for _ in 0..200 {
        match link
            .send(now, Destination::Unicast(RadioAddress([0xE7; 5])), &[0xFF])
            .unwrap()
        {
            SendOutcome::Acked(ack) if ack.downlink.is_some() => return ack.downlink,
            _ => std::thread::sleep(Duration::from_millis(1)),
        }
    }
    None
}

#[test]
fn probe_answers_and_downlinks_in_order() {
    let (drone, uri) = peer();
    let mut link = open_udp(&uri, UdpConfig::default()).unwrap();
    assert_eq!(link.name(), uri.to_string());
    // Connect: the probe goes out, the drone answers with a null packet.
    let answerer = std::thread::spawn(move || {
        let (probe, host) = recv(&drone);
        drone.send_to(&[0xF3], host).unwrap();
        (drone, probe, host)
    });
    assert!(link.connect(Duration::ZERO, link.address()).unwrap());
    let (drone, probe, host) = answerer.join().unwrap();
    assert_eq!(probe, vec![0xFF]);

    // A request travels as one datagram; the answers come back on later exchanges, in
    // order, and null packets are never handed out as downlinks.
    let outcome = link
        .send(
            Duration::from_millis(10),
            Destination::Unicast(link.address()),
            &[0xDD, 0x00],
        )
        .unwrap();
    assert!(matches!(outcome, SendOutcome::Acked(ref a) if a.downlink.is_none()));
    assert_eq!(recv_crtp(&drone), vec![0xDD, 0x00]);
    drone.send_to(&[0xF3], host).unwrap();
    drone.send_to(&[0xDD, 0x00, 12], host).unwrap();
    drone.send_to(&[0x5C, 0x01], host).unwrap();
    let now = Duration::from_millis(20);
    assert_eq!(downlink_after(&mut link, now), Some(vec![0xDD, 0x00, 12]));
    assert_eq!(downlink_after(&mut link, now), Some(vec![0x5C, 0x01]));
    assert_eq!(link.stats().downlink_received, 2);
    // A broadcast is one datagram too, never acked.
    assert_eq!(
        link.send(now, Destination::Broadcast, &[0x7C, 0x01])
            .unwrap(),
        SendOutcome::Broadcast
    );
    assert_eq!(recv_crtp(&drone), vec![0x7C, 0x01]);
    assert!(link.lost_links(now).is_empty());
}

#[test]
fn the_sitl_greeting_is_answered_until_crtp_flows() {
    let (drone, uri) = peer();
    let mut link = open_udp(&uri, UdpConfig::default()).unwrap();
    link.send(
        Duration::ZERO,
        Destination::Unicast(link.address()),
        &[0x7C],
    )
    .unwrap();
    let (_, host) = recv(&drone);
    drone.send_to(&[0xF3], host).unwrap();
    // The next exchange takes the greeting and answers it with 0xF3.
    let mut answered = false;
    for _ in 0..200 {
        link.send(Duration::ZERO, Destination::Broadcast, &[0x7C])
            .unwrap();
        if link.counters().greetings_answered == 1 {
            answered = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(answered);
    let mut seen = Vec::new();
    while seen.last() != Some(&vec![0xF3]) {
        seen.push(recv(&drone).0);
    }
    // Once CRTP data arrived, a stray 0xF3 is just a null packet.
    drone.send_to(&[0x5C, 0x01], host).unwrap();
    assert_eq!(
        downlink_after(&mut link, Duration::ZERO),
        Some(vec![0x5C, 0x01])
    );
    drone.send_to(&[0xF3], host).unwrap();
    for _ in 0..20 {
        link.send(Duration::ZERO, Destination::Broadcast, &[0x7C])
            .unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(link.counters().greetings_answered, 1);
}

#[test]
fn silence_loses_the_link_and_nobody_listening_answers_nothing() {
    let (drone, uri) = peer();
    let mut link = open_udp(&uri, UdpConfig::default()).unwrap();
    link.send(
        Duration::ZERO,
        Destination::Unicast(link.address()),
        &[0xFF],
    )
    .unwrap();
    let (_, host) = recv(&drone);
    drone.send_to(&[0xF3], host).unwrap();
    assert_eq!(downlink_after(&mut link, Duration::ZERO), None);
    // Virtual time: heard at about 0 s; after the 1 s link timeout without a datagram the
    // link is lost and unicasts are no longer acked.
    let later = Duration::from_millis(1500);
    assert_eq!(link.lost_links(later), vec![link.address()]);
    let outcome = link
        .send(later, Destination::Unicast(link.address()), &[0xFF])
        .unwrap();
    assert_eq!(outcome, SendOutcome::NoAck);

    // A port nobody listens on: the probe gets no answer.
    drop(drone);
    let mut orphan = open_udp(&uri, UdpConfig::default()).unwrap();
    assert!(!orphan.connect(Duration::ZERO, orphan.address()).unwrap());
}
