//! Loopback simulated transport: one [`SimRadio`] per simulated Crazyradio (one channel),
//! delivering CRTP radio bytes to the simulated Crazyflies of a shared
//! [`World`](crate::sim::world::World).
//!
//! Contract (the same as a real radio's, see [`crate::transport`]):
//! - Unicast to a 5-byte address on this radio's channel reaches the one drone with that
//!   address; it is acknowledged and the ack carries the drone's queued downlink packet (the
//!   nRF prepares the ack payload *before* handling the packet, so answers arrive on a later
//!   exchange; poll with the null packet `[0xFF]`). An address nobody listens on gives
//!   [`SendOutcome::NoAck`].
//! - Broadcast goes to every drone on the channel, unacknowledged, no downlink.
//! - Safelink (on by default, like cflib and crazyflie-link): on the first unicast to an
//!   address the radio performs the `FF 05 01` handshake, then stamps every unicast and
//!   interprets acks with `firmware_protocol::link::Safelink`, so retransmissions are
//!   delivered exactly once and duplicate downlinks are dropped.
//! - Seeded loss: each radio attempt loses the uplink with `uplink_loss` and the ack with
//!   `ack_loss`; a unicast makes up to `1 + retries` attempts (ESB auto-retransmit, ARC 3)
//!   and reports the retries used. A lost broadcast simply does not arrive.
//! - Latency: the drone handles the CRTP content `latency_ms` (+ uniform jitter) after the
//!   send, in the world's virtual time; the ack itself is immediate. [`LatencyWindow`]s
//!   (failure drills) add to it while active: one for a drone delays what is sent to that
//!   drone alone, one for the radio also delays its broadcasts.
//! - Packet budget, counted in the caller's `now` (virtual time in `sim`): a token bucket
//!   refilled at `budget_packets_per_s` (default 1 300/s, a Crazyradio 2.0 in inline mode)
//!   holding at most `burst_packets`. Every send (unicast or broadcast, plus the safelink
//!   handshake) costs one token; without a token the send is refused with
//!   [`SendOutcome::OverBudget`] and nothing reaches the drones.
//!
//! - Link loss: [`Transport::lost_links`] lists addresses without an ack for more than
//!   1000 ms (`firmware_protocol::link::health`); [`Transport::connect`] runs the handshake
//!   (up to 10 attempts) and starts that clock.
//!
//! Usage in lock-step and in real time: see the example in [`crate::sim::world`]. The world
//! is shared as `Arc<Mutex<World>>`; every send locks it briefly.

use std::collections::HashMap;
use std::time::Duration;

use firmware_protocol::link::health::{LinkHealth, DEFAULT_LINK_TIMEOUT};
use firmware_protocol::link::safelink::{self, Safelink};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{
    Ack, Destination, RadioAddress, SendOutcome, Transport, TransportError, TransportStats,
};
use crate::sim::world::SharedWorld;

/// Configuration of one simulated radio.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimRadioConfig {
    /// Name reported by [`Transport::name`], e.g. `sim://radio0`.
    pub name: String,
    pub channel: u8,
    pub budget_packets_per_s: f64,
    /// Bucket size of the packet budget.
    pub burst_packets: f64,
    /// Probability that one radio attempt loses the uplink packet.
    pub uplink_loss: f64,
    /// Probability that one radio attempt loses the ack.
    pub ack_loss: f64,
    /// ESB auto-retransmits per unicast (Crazyradio ARC, default 3).
    pub retries: u8,
    pub latency_ms: f64,
    pub latency_jitter_ms: f64,
    pub safelink: bool,
    pub seed: u64,
}

impl Default for SimRadioConfig {
    fn default() -> Self {
        Self {
            name: "sim://radio0".to_string(),
            channel: 80,
            budget_packets_per_s: 1300.0,
            burst_packets: 26.0,
            uplink_loss: 0.0,
            ack_loss: 0.0,
            retries: 3,
            latency_ms: 0.0,
            latency_jitter_ms: 0.0,
            safelink: true,
            seed: 0,
        }
    }
}

impl SimRadioConfig {
    /// Defaults on `channel`, named `sim://ch<channel>`, with its own loss/latency seed.
    pub fn on_channel(channel: u8, seed: u64) -> Self {
        Self {
            name: format!("sim://ch{channel}"),
            channel,
            seed,
            ..Self::default()
        }
    }
}

/// Who a [`LatencyWindow`] slows down.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LatencyTarget {
    /// Unicasts to this drone.
    Drone(RadioAddress),
    /// Everything this radio sends.
    Radio,
}

/// Extra latency in `[from, until)` (a failure drill).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LatencyWindow {
    pub target: LatencyTarget,
    pub from: Duration,
    pub until: Duration,
    pub extra: Duration,
}

impl LatencyWindow {
    /// The extra latency for a send at `now` to `address` (`None`: a broadcast).
    fn extra_for(&self, now: Duration, address: Option<RadioAddress>) -> Duration {
        let hits = match self.target {
            LatencyTarget::Radio => true,
            LatencyTarget::Drone(a) => address == Some(a),
        };
        if hits && now >= self.from && now < self.until {
            self.extra
        } else {
            Duration::ZERO
        }
    }
}

/// A simulated Crazyradio on one channel.
pub struct SimRadio {
    world: SharedWorld,
    config: SimRadioConfig,
    rng: ChaCha8Rng,
    tokens: f64,
    last_refill: Option<Duration>,
    links: HashMap<RadioAddress, Link>,
    stats: TransportStats,
    latency_windows: Vec<LatencyWindow>,
}

/// Per-drone link state: safelink bits and link health (loss after 1000 ms without ack).
#[derive(Debug, Clone)]
struct Link {
    safelink: Safelink,
    health: LinkHealth,
}

impl SimRadio {
    pub fn new(world: SharedWorld, config: SimRadioConfig) -> Self {
        Self {
            world,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            tokens: config.burst_packets.max(1.0),
            last_refill: None,
            links: HashMap::new(),
            stats: TransportStats::default(),
            latency_windows: Vec::new(),
            config,
        }
    }

    /// Add extra latency while `window` is active.
    pub fn add_latency_window(&mut self, window: LatencyWindow) {
        self.latency_windows.push(window);
    }

    pub fn config(&self) -> &SimRadioConfig {
        &self.config
    }

    fn refill(&mut self, now: Duration) {
        let capacity = self.config.burst_packets.max(1.0);
        if let Some(last) = self.last_refill {
            if now > last {
                let elapsed = (now - last).as_secs_f64();
                self.tokens =
                    (self.tokens + elapsed * self.config.budget_packets_per_s).min(capacity);
            }
        }
        if self.last_refill.is_none_or(|last| now > last) {
            self.last_refill = Some(now);
        }
    }

    fn take_token(&mut self, now: Duration) -> bool {
        self.refill(now);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }

    /// Delivery latency of a send at `now` to `address` (`None`: a broadcast).
    fn latency(&mut self, now: Duration, address: Option<RadioAddress>) -> Duration {
        let jitter = if self.config.latency_jitter_ms > 0.0 {
            self.rng.gen_range(0.0..self.config.latency_jitter_ms)
        } else {
            0.0
        };
        let base = crate::model::saturating_millis(self.config.latency_ms + jitter);
        self.latency_windows
            .iter()
            .fold(base, |sum, w| sum.saturating_add(w.extra_for(now, address)))
    }

    fn lost(&mut self, probability: f64) -> bool {
        probability > 0.0 && self.rng.gen_bool(probability.clamp(0.0, 1.0))
    }

    /// One ESB exchange with retries: the ack payload and the retries used, or `None`.
    fn exchange(
        &mut self,
        now: Duration,
        address: RadioAddress,
        bytes: &[u8],
    ) -> Option<(Vec<u8>, u8)> {
        let latency = self.latency(now, Some(address));
        for attempt in 0..=self.config.retries {
            if self.lost(self.config.uplink_loss) {
                continue;
            }
            let ack = {
                let mut world = self.world.lock().unwrap_or_else(|p| p.into_inner());
                world.unicast(self.config.channel, address, bytes, latency)
            };
            let payload = ack?;
            if self.lost(self.config.ack_loss) {
                continue;
            }
            return Some((payload, attempt));
        }
        None
    }

    fn link(&mut self, now: Duration, address: RadioAddress) -> Link {
        self.links.get(&address).cloned().unwrap_or_else(|| Link {
            safelink: Safelink::new(),
            health: LinkHealth::new(now, DEFAULT_LINK_TIMEOUT),
        })
    }

    /// One safelink handshake attempt; `None` when over budget.
    fn handshake(&mut self, now: Duration, address: RadioAddress, link: &mut Link) -> Option<bool> {
        if !self.take_token(now) {
            self.stats.over_budget += 1;
            return None;
        }
        self.stats.unicast_sent += 1;
        let answer = self.exchange(now, address, &safelink::ENABLE_PACKET);
        match &answer {
            Some((_, retries)) => {
                self.stats.unicast_acked += 1;
                link.health.on_ack(now, *retries, true, None);
            }
            None => link.health.on_no_ack(self.config.retries),
        }
        Some(
            link.safelink
                .on_enable_answer(answer.as_ref().map(|(p, _)| p.as_slice())),
        )
    }

    fn unicast(
        &mut self,
        now: Duration,
        address: RadioAddress,
        packet: &[u8],
    ) -> Result<SendOutcome, TransportError> {
        let mut link = self.link(now, address);
        if self.config.safelink && !link.safelink.is_active() {
            let active = self.handshake(now, address, &mut link);
            self.links.insert(address, link.clone());
            match active {
                None => return Ok(SendOutcome::OverBudget),
                Some(false) => return Ok(SendOutcome::NoAck),
                Some(true) => {}
            }
        }
        if !self.take_token(now) {
            self.stats.over_budget += 1;
            return Ok(SendOutcome::OverBudget);
        }
        let mut bytes = packet.to_vec();
        if self.config.safelink {
            link.safelink.stamp(&mut bytes);
        }
        self.stats.unicast_sent += 1;
        let Some((payload, retries)) = self.exchange(now, address, &bytes) else {
            self.stats.retries += u64::from(self.config.retries);
            if self.config.safelink {
                link.safelink.on_exchange(None);
            }
            link.health.on_no_ack(self.config.retries);
            self.links.insert(address, link);
            return Ok(SendOutcome::NoAck);
        };
        self.stats.unicast_acked += 1;
        self.stats.retries += u64::from(retries);
        link.health.on_ack(now, retries, true, None);
        let downlink = if self.config.safelink {
            match link.safelink.on_exchange(Some(&payload)) {
                safelink::Downlink::Data(d) => Some(d.to_vec()),
                safelink::Downlink::Duplicate => {
                    link.health.on_downlink(true);
                    None
                }
                _ => None,
            }
        } else if payload
            .first()
            .is_some_and(|&h| !safelink::is_null_header(h))
        {
            Some(payload)
        } else {
            None
        };
        if downlink.is_some() {
            link.health.on_downlink(false);
            self.stats.downlink_received += 1;
        }
        self.links.insert(address, link);
        Ok(SendOutcome::Acked(Ack {
            retries,
            power_detector: true,
            rssi_dbm: None,
            downlink,
        }))
    }
}

impl Transport for SimRadio {
    fn name(&self) -> &str {
        &self.config.name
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
        if packet.len() > 31 {
            return Err(TransportError::PacketTooLong { len: packet.len() });
        }
        match destination {
            Destination::Unicast(address) => self.unicast(now, address, packet),
            Destination::Broadcast => {
                if !self.take_token(now) {
                    self.stats.over_budget += 1;
                    return Ok(SendOutcome::OverBudget);
                }
                self.stats.broadcast_sent += 1;
                if !self.lost(self.config.uplink_loss) {
                    let latency = self.latency(now, None);
                    let mut world = self.world.lock().unwrap_or_else(|p| p.into_inner());
                    world.broadcast(self.config.channel, packet, latency);
                }
                Ok(SendOutcome::Broadcast)
            }
        }
    }

    fn stats(&self) -> TransportStats {
        self.stats.clone()
    }

    /// Safelink handshake (up to 10 attempts, when safelink is on) and start of the
    /// link-loss clock. Returns whether the drone answered.
    fn connect(&mut self, now: Duration, address: RadioAddress) -> Result<bool, TransportError> {
        let mut link = Link {
            safelink: Safelink::new(),
            health: LinkHealth::new(now, DEFAULT_LINK_TIMEOUT),
        };
        let mut answered = false;
        if self.config.safelink {
            for _ in 0..safelink::ENABLE_ATTEMPTS {
                match self.handshake(now, address, &mut link) {
                    Some(true) => {
                        answered = true;
                        break;
                    }
                    Some(false) => {}
                    None => break,
                }
            }
        } else if self.take_token(now) {
            self.stats.unicast_sent += 1;
            if let Some((_, retries)) = self.exchange(now, address, &[0xFF]) {
                self.stats.unicast_acked += 1;
                link.health.on_ack(now, retries, true, None);
                answered = true;
            }
        } else {
            self.stats.over_budget += 1;
        }
        self.links.insert(address, link);
        Ok(answered)
    }

    /// Links with no ack for more than 1000 ms (crazyflie-link-rs' default).
    fn lost_links(&self, now: Duration) -> Vec<RadioAddress> {
        let mut lost: Vec<RadioAddress> = self
            .links
            .iter()
            .filter(|(_, l)| l.health.is_lost(now))
            .map(|(a, _)| *a)
            .collect();
        lost.sort();
        lost
    }

    fn exclude_from_broadcast(&mut self, address: RadioAddress, excluded: bool) -> bool {
        let mut world = self.world.lock().unwrap_or_else(|p| p.into_inner());
        world.set_broadcast_excluded(self.config.channel, address, excluded)
    }
}
