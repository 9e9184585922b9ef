//! The Crazyflie's radio side (the nRF51): ack payloads, safelink peer, nRF-only packets.
//!
//! Rules (the nRF51 radio firmware, crazyflie2-nrf-firmware, and cflib's safelink):
//! - The ack payload is prepared **before** the received packet is handled: an answer to
//!   a request arrives in the ack of a *later* exchange (the station polls with null
//!   packets, as cflib does). An empty queue acks with a null packet `0xF3 | down << 2`.
//! - `FF 05 01` enables safelink (the nRF resets its counters and echoes `FF 05 01` in the
//!   ack); `FF 05 00` disables it. With safelink on: a packet whose up bit (bit 3) equals the
//!   last accepted one is a retransmission and is acked but not handled; the downlink
//!   packet in flight (data or null) carries the down bit (bit 2) and is repeated until the
//!   host's down bit shows it was received.
//! - Null packets (`header & 0xF3 == 0xF3`) never reach CRTP; those with byte 1 = 0x05,
//!   0x03 or 0xFE are nRF commands.
//! - Broadcasts are never acked, carry no downlink and bypass safelink.

use std::collections::VecDeque;

/// Firmware TX queue depth.
pub const TX_QUEUE_DEPTH: usize = 200;

const UP_BIT: u8 = 0x08;
const DOWN_BIT: u8 = 0x04;
const NULL_HEADER: u8 = 0xF3;

/// The result of one unicast exchange on the drone's side.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Exchange {
    /// The ack payload (a null packet when there is nothing to send).
    pub ack_payload: Vec<u8>,
    /// CRTP bytes to hand to the firmware, if the packet was new CRTP data.
    pub deliver: Option<Vec<u8>>,
}

/// nRF51 link state plus the firmware's downlink queue.
#[derive(Debug, Clone, Default)]
pub struct RadioLink {
    outbox: VecDeque<Vec<u8>>,
    dropped: u64,
    safelink: bool,
    last_up: Option<bool>,
    down: bool,
    in_flight: Option<Vec<u8>>,
    pub unicast_received: u64,
    pub broadcast_received: u64,
}

fn is_null(header: u8) -> bool {
    header & 0xF3 == 0xF3
}

impl RadioLink {
    pub fn new() -> Self {
        Self::default()
    }

    /// Queue a downlink CRTP packet (header + payload); dropped when the queue is full.
    pub fn queue(&mut self, packet: Vec<u8>) {
        if self.outbox.len() >= TX_QUEUE_DEPTH {
            self.dropped += 1;
        } else {
            self.outbox.push_back(packet);
        }
    }

    /// Take every queued downlink packet, oldest first (a datagram link, which has no acks
    /// to carry them, sends them as they come). Nothing in flight under safelink is taken.
    pub fn take_queued(&mut self) -> Vec<Vec<u8>> {
        self.outbox.drain(..).collect()
    }

    /// Downlink packets dropped because the TX queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Packets waiting to go down.
    pub fn pending(&self) -> usize {
        self.outbox.len() + usize::from(self.in_flight.as_ref().is_some_and(|p| !is_null(p[0])))
    }

    pub fn safelink_enabled(&self) -> bool {
        self.safelink
    }

    /// One unicast packet arrives.
    pub fn unicast(&mut self, bytes: &[u8]) -> Exchange {
        self.unicast_received = self.unicast_received.wrapping_add(1);
        let Some(&header) = bytes.first() else {
            return Exchange {
                ack_payload: self.plain_ack(),
                deliver: None,
            };
        };
        if is_null(header) && bytes.len() >= 3 && bytes[1] == 0x05 {
            self.safelink = bytes[2] != 0;
            self.last_up = None;
            self.down = false;
            self.in_flight = None;
            return Exchange {
                ack_payload: bytes[..3].to_vec(),
                deliver: None,
            };
        }
        if !self.safelink {
            let ack_payload = self.plain_ack();
            let deliver = (!is_null(header)).then(|| bytes.to_vec());
            return Exchange {
                ack_payload,
                deliver,
            };
        }
        let host_down = header & DOWN_BIT != 0;
        if self.in_flight.is_some() && host_down != self.down {
            self.in_flight = None;
            self.down = !self.down;
        }
        let packet = self
            .in_flight
            .get_or_insert_with(|| self.outbox.pop_front().unwrap_or_else(|| vec![NULL_HEADER]));
        let mut ack_payload = packet.clone();
        ack_payload[0] = (ack_payload[0] & 0xF3) | if self.down { DOWN_BIT } else { 0 };
        let up = header & UP_BIT != 0;
        let duplicate = self.last_up == Some(up);
        self.last_up = Some(up);
        let deliver = (!duplicate && !is_null(header)).then(|| bytes.to_vec());
        Exchange {
            ack_payload,
            deliver,
        }
    }

    /// One broadcast packet arrives: CRTP bytes to hand to the firmware, if any.
    pub fn broadcast(&mut self, bytes: &[u8]) -> Option<Vec<u8>> {
        self.broadcast_received = self.broadcast_received.wrapping_add(1);
        match bytes.first() {
            Some(&h) if !is_null(h) => Some(bytes.to_vec()),
            _ => None,
        }
    }

    fn plain_ack(&mut self) -> Vec<u8> {
        self.outbox.pop_front().unwrap_or_else(|| vec![NULL_HEADER])
    }

    /// Forget the link state and the queue (reboot).
    pub fn reset(&mut self) {
        *self = Self::new();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answer_arrives_on_the_next_exchange() {
        let mut link = RadioLink::new();
        let ex = link.unicast(&[0xDD, 0x00]);
        assert_eq!(ex.ack_payload, vec![0xF3]);
        assert_eq!(ex.deliver, Some(vec![0xDD, 0x00]));
        link.queue(vec![0xDC, 0x00, 12, 0, 0, 0]);
        let ex = link.unicast(&[0xFF]);
        assert_eq!(ex.ack_payload, vec![0xDC, 0x00, 12, 0, 0, 0]);
        assert_eq!(ex.deliver, None);
    }

    #[test]
    fn safelink_drops_retransmissions_and_repeats_unreceived_downlink() {
        let mut link = RadioLink::new();
        assert_eq!(
            link.unicast(&[0xFF, 0x05, 0x01]).ack_payload,
            vec![0xFF, 0x05, 0x01]
        );
        link.queue(vec![0x5C, 0x01]);
        // up 0, down 0: new packet; downlink goes out with down bit 0.
        let ex = link.unicast(&[0x70, 0x00]);
        assert!(ex.deliver.is_some());
        assert_eq!(ex.ack_payload, vec![0x50, 0x01]);
        // Same up bit again (host lost our ack): not delivered, downlink repeated.
        let ex = link.unicast(&[0x70, 0x00]);
        assert!(ex.deliver.is_none());
        assert_eq!(ex.ack_payload, vec![0x50, 0x01]);
        // Host received it (its down bit toggled to 1), up toggled: new null with down 1.
        let ex = link.unicast(&[0x70 | UP_BIT | DOWN_BIT, 0x00]);
        assert!(ex.deliver.is_some());
        assert_eq!(ex.ack_payload, vec![0xF3 | DOWN_BIT]);
    }
}
