//! The simulated world: N simulated Crazyflies on radio channels, stepped in virtual time.
//!
//! Contract:
//! - `World::new(specs, params, seed)`: one [`SimCrazyflie`] per spec, each with its own
//!   `ChaCha8Rng` drawn from one master seeded with `seed`, so a seed fixes every noise
//!   sample of the run (determinism is tested).
//! - `world.step(dt)` advances every drone by `dt` seconds in 1 ms firmware ticks (a
//!   remainder below 1 ms is carried to the next call); from [`PARALLEL_TICK_FROM`] drones
//!   a tick steps the drones in parallel, with the same result. Radio packets handed to the world
//!   with a latency are handled at the first tick at or after their delivery time.
//! - Radio routing is by (channel, 5-byte address): a unicast reaches the one drone with
//!   that address on that channel and returns its ack payload at once (prepared before the
//!   packet is handled, like the nRF); a broadcast reaches every drone on the channel
//!   (minus those excluded by a fault) and returns nothing.
//! - Datagram links (one CRTP packet per datagram, as cflib's UDP driver and CrazySim's
//!   SITL firmware carry them) bypass the nRF: [`World::datagram`] hands a packet to the
//!   drone at once (in order with its delayed radio packets; null packets, header
//!   `0xF3`-masked, never reach CRTP) and [`World::take_downlink`] takes what the drone
//!   queued for downlink.
//! - The world is a plain value: lock-step drivers own it or share it as a [`SharedWorld`]
//!   (`Arc<Mutex<World>>`) with the simulated radios (`crate::transport::sim::SimRadio`)
//!   and the simulated mocap source (`crate::mocap::sim::SimMocapSource`). A real-time run
//!   steps the same shared world from its own thread.
//!
//! Lock-step usage (the `flockd sim` driver):
//!
//! ```
//! use std::sync::{Arc, Mutex};
//! use std::time::Duration;
//! use flockd::model::Vec3;
//! use flockd::sim::world::{SimDroneSpec, World};
//! use flockd::sim::firmware::SimFirmwareParams;
//! use flockd::transport::{Destination, RadioAddress, Transport};
//! use flockd::transport::sim::{SimRadio, SimRadioConfig};
//!
//! let specs = [SimDroneSpec::new("cf1", RadioAddress([0xE7, 0xE7, 0xE7, 0xE7, 0x01]), 80,
//!                                Vec3::new(0.0, 0.0, 0.0))];
//! let world = Arc::new(Mutex::new(World::new(&specs, SimFirmwareParams::default(), 7).unwrap()));
//! let mut radio = SimRadio::new(world.clone(), SimRadioConfig::on_channel(80, 1));
//! let dt = Duration::from_millis(10);
//! let mut now = Duration::ZERO;
//! for _ in 0..10 {
//!     // station.step(now) would produce packets here
//!     let outcome = radio
//!         .send(now, Destination::Unicast(specs[0].address), &[0xFF])
//!         .unwrap();
//!     let _ = outcome; // Acked(ack) with ack.downlink = the drone's queued packet, if any
//!     world.lock().unwrap().step(dt.as_secs_f64());
//!     now += dt;
//! }
//! assert_eq!(world.lock().unwrap().time(), Duration::from_millis(100));
//! ```

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::model::RadioAddress;
use crate::model::Vec3;
use crate::sim::firmware::{SimCrazyflie, SimFirmwareParams};
use crate::sim::quadrotor::QuadrotorState;

/// A world shared between the driver, the simulated radios and the simulated mocap.
pub type SharedWorld = Arc<Mutex<World>>;

/// One simulated drone to create.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimDroneSpec {
    /// Rigid-body name in the simulated mocap, e.g. `cf1`.
    pub name: String,
    pub address: RadioAddress,
    /// Radio channel 0..=125.
    pub channel: u8,
    pub initial_position: Vec3,
}

impl SimDroneSpec {
    pub fn new(name: &str, address: RadioAddress, channel: u8, initial_position: Vec3) -> Self {
        Self {
            name: name.to_string(),
            address,
            channel,
            initial_position,
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum WorldError {
    #[error("simulated drone {index} ({name}): radio channel {channel} is above 125")]
    BadChannel {
        index: usize,
        name: String,
        channel: u8,
    },
    #[error(
        "simulated drones {first} and {second} share address {address:02X?} on channel {channel}"
    )]
    DuplicateAddress {
        first: usize,
        second: usize,
        address: [u8; 5],
        channel: u8,
    },
    #[error("simulated drone {index} ({name}): the broadcast address cannot be a drone address")]
    BroadcastAddress { index: usize, name: String },
    #[error("simulated drone {index} ({name}): initial position is not finite")]
    BadPosition { index: usize, name: String },
}

/// A delayed radio packet.
#[derive(Debug, Clone)]
struct Pending {
    deliver_at_ms: u64,
    bytes: Vec<u8>,
}

/// A drone in the world.
#[derive(Debug, Clone)]
pub struct WorldDrone {
    pub spec: SimDroneSpec,
    pub firmware: SimCrazyflie,
    inbox: VecDeque<Pending>,
    broadcast_excluded: bool,
}

/// From this many drones a tick steps them on rayon's threads (in chunks of at least half
/// as many); below, one after another. Each drone has its own random stream, so the result
/// is the same either way.
pub const PARALLEL_TICK_FROM: usize = 64;

/// N simulated Crazyflies in virtual time.
#[derive(Debug, Clone)]
pub struct World {
    drones: Vec<WorldDrone>,
    tick_ms: u64,
    remainder_s: f64,
    parallel_tick_from: usize,
}

impl World {
    /// Create the drones. Errors name the offending spec.
    pub fn new(
        specs: &[SimDroneSpec],
        params: SimFirmwareParams,
        seed: u64,
    ) -> Result<World, WorldError> {
        for (index, spec) in specs.iter().enumerate() {
            if spec.channel > 125 {
                return Err(WorldError::BadChannel {
                    index,
                    name: spec.name.clone(),
                    channel: spec.channel,
                });
            }
            if spec.address == RadioAddress::BROADCAST {
                return Err(WorldError::BroadcastAddress {
                    index,
                    name: spec.name.clone(),
                });
            }
            if !spec.initial_position.iter().all(|c| c.is_finite()) {
                return Err(WorldError::BadPosition {
                    index,
                    name: spec.name.clone(),
                });
            }
            if let Some(first) = specs[..index]
                .iter()
                .position(|s| s.address == spec.address && s.channel == spec.channel)
            {
                return Err(WorldError::DuplicateAddress {
                    first,
                    second: index,
                    address: spec.address.0,
                    channel: spec.channel,
                });
            }
        }
        let mut master = ChaCha8Rng::seed_from_u64(seed);
        let drones = specs
            .iter()
            .map(|spec| {
                let rng = ChaCha8Rng::from_seed(master.gen());
                WorldDrone {
                    firmware: SimCrazyflie::new(spec.address, spec.initial_position, params, rng),
                    spec: spec.clone(),
                    inbox: VecDeque::new(),
                    broadcast_excluded: false,
                }
            })
            .collect();
        Ok(World {
            drones,
            tick_ms: 0,
            remainder_s: 0.0,
            parallel_tick_from: PARALLEL_TICK_FROM,
        })
    }

    /// Virtual time since the world started.
    pub fn time(&self) -> Duration {
        Duration::from_millis(self.tick_ms)
    }

    pub fn len(&self) -> usize {
        self.drones.len()
    }

    pub fn is_empty(&self) -> bool {
        self.drones.is_empty()
    }

    pub fn drones(&self) -> &[WorldDrone] {
        &self.drones
    }

    pub fn drone(&self, index: usize) -> Option<&SimCrazyflie> {
        self.drones.get(index).map(|d| &d.firmware)
    }

    pub fn drone_mut(&mut self, index: usize) -> Option<&mut SimCrazyflie> {
        self.drones.get_mut(index).map(|d| &mut d.firmware)
    }

    /// Index of the drone called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.drones.iter().position(|d| d.spec.name == name)
    }

    /// Index of the drone with `address` on `channel`.
    pub fn find(&self, channel: u8, address: RadioAddress) -> Option<usize> {
        self.drones
            .iter()
            .position(|d| d.spec.channel == channel && d.spec.address == address)
    }

    /// True states of every drone, in spec order.
    pub fn true_states(&self) -> Vec<QuadrotorState> {
        self.drones
            .iter()
            .map(|d| *d.firmware.true_state())
            .collect()
    }

    /// Step the drones in parallel from `drones` drones on (default [`PARALLEL_TICK_FROM`];
    /// `usize::MAX`: always one after another).
    pub fn set_parallel_tick_from(&mut self, drones: usize) {
        self.parallel_tick_from = drones.max(1);
    }

    /// Advance by `dt` seconds (1 ms ticks; sub-millisecond remainders carry over).
    pub fn step(&mut self, dt: f64) {
        if !dt.is_finite() || dt <= 0.0 {
            return;
        }
        self.remainder_s += dt;
        // Round to absorb floating-point error in sums like 10 × 0.001.
        let ticks = (self.remainder_s * 1000.0 + 1e-6).floor();
        self.remainder_s = (self.remainder_s - ticks / 1000.0).max(0.0);
        for _ in 0..crate::model::saturating_count(ticks) {
            self.tick();
        }
    }

    fn tick(&mut self) {
        let now = self.tick_ms;
        if self.drones.len() >= self.parallel_tick_from {
            use rayon::prelude::*;
            self.drones
                .par_iter_mut()
                .with_min_len((self.parallel_tick_from / 2).max(1))
                .for_each(|drone| Self::tick_drone(drone, now));
        } else {
            for drone in &mut self.drones {
                Self::tick_drone(drone, now);
            }
        }
        self.tick_ms += 1;
    }

    /// One drone's firmware tick: its packets due by `now_ms`, then its step. Drones do
    /// not touch each other, so the order they tick in does not matter.
    fn tick_drone(drone: &mut WorldDrone, now_ms: u64) {
        while drone
            .inbox
            .front()
            .is_some_and(|p| p.deliver_at_ms <= now_ms)
        {
            if let Some(p) = drone.inbox.pop_front() {
                drone.firmware.handle_crtp(&p.bytes);
            }
        }
        drone.firmware.step_tick();
    }

    fn deliver(drone: &mut WorldDrone, now_ms: u64, bytes: Vec<u8>, latency: Duration) {
        if latency.is_zero() && drone.inbox.is_empty() {
            drone.firmware.handle_crtp(&bytes);
            return;
        }
        let delay_ms = latency.as_secs_f64() * 1000.0;
        let deliver_at_ms = now_ms.saturating_add(crate::model::saturating_count(delay_ms.ceil()));
        // Keep delivery order per drone (the radio link is ordered).
        let deliver_at_ms = drone
            .inbox
            .back()
            .map_or(deliver_at_ms, |p| p.deliver_at_ms.max(deliver_at_ms));
        drone.inbox.push_back(Pending {
            deliver_at_ms,
            bytes,
        });
    }

    /// A unicast radio packet on `channel` to `address`. Returns the ack payload, or `None`
    /// when no drone with that address listens on the channel. The CRTP content is handled
    /// after `latency`.
    pub fn unicast(
        &mut self,
        channel: u8,
        address: RadioAddress,
        bytes: &[u8],
        latency: Duration,
    ) -> Option<Vec<u8>> {
        let now = self.tick_ms;
        let index = self.find(channel, address)?;
        let drone = &mut self.drones[index];
        let exchange = drone.firmware.radio_unicast(bytes);
        if let Some(crtp) = exchange.deliver {
            Self::deliver(drone, now, crtp, latency);
        }
        Some(exchange.ack_payload)
    }

    /// A CRTP packet from a datagram link for drone `index` (see the module docs); returns
    /// whether that drone exists. Null packets are accepted and not handled.
    pub fn datagram(&mut self, index: usize, bytes: &[u8]) -> bool {
        let now = self.tick_ms;
        let Some(drone) = self.drones.get_mut(index) else {
            return false;
        };
        match bytes.first() {
            Some(&h) if h & 0xF3 != 0xF3 => {
                Self::deliver(drone, now, bytes.to_vec(), Duration::ZERO)
            }
            _ => {}
        }
        true
    }

    /// The downlink packets drone `index` queued since the last call, oldest first (empty
    /// for an unknown index).
    pub fn take_downlink(&mut self, index: usize) -> Vec<Vec<u8>> {
        self.drones
            .get_mut(index)
            .map(|d| d.firmware.take_downlink())
            .unwrap_or_default()
    }

    /// A broadcast radio packet on `channel`; returns how many drones received it.
    pub fn broadcast(&mut self, channel: u8, bytes: &[u8], latency: Duration) -> usize {
        let now = self.tick_ms;
        let mut received = 0;
        for drone in self
            .drones
            .iter_mut()
            .filter(|d| d.spec.channel == channel && !d.broadcast_excluded)
        {
            received += 1;
            if let Some(crtp) = drone.firmware.radio_broadcast(bytes) {
                Self::deliver(drone, now, crtp, latency);
            }
        }
        received
    }

    /// Stop (or resume) delivering broadcasts on its channel to the drone with `address`
    /// (a link cut by fault injection). Returns whether such a drone exists.
    pub fn set_broadcast_excluded(
        &mut self,
        channel: u8,
        address: RadioAddress,
        excluded: bool,
    ) -> bool {
        match self.find(channel, address) {
            Some(i) => {
                self.drones[i].broadcast_excluded = excluded;
                true
            }
            None => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_drone() -> World {
        let specs = [SimDroneSpec::new(
            "cf1",
            RadioAddress([0xE7; 5]),
            0,
            Vec3::new(0.0, 0.0, 0.0),
        )];
        World::new(&specs, SimFirmwareParams::default(), 3).unwrap()
    }

    #[test]
    fn stepping_drones_in_parallel_gives_the_same_world_as_one_after_another() {
        let specs: Vec<SimDroneSpec> = (0..PARALLEL_TICK_FROM + 6)
            .map(|i| {
                SimDroneSpec::new(
                    &format!("cf{}", i + 1),
                    RadioAddress([0xE7, 0xE7, 0xE7, 0xE7, i as u8]),
                    80,
                    // In the air: they fall, land and settle, every sensor drawing noise.
                    Vec3::new(i as f64 * 0.3, 0.0, 0.5 + 0.01 * i as f64),
                )
            })
            .collect();
        let parallel = World::new(&specs, SimFirmwareParams::default(), 5).unwrap();
        let mut serial = parallel.clone();
        serial.set_parallel_tick_from(usize::MAX);
        let mut parallel = parallel;
        parallel.set_parallel_tick_from(2);
        for _ in 0..50 {
            parallel.step(0.01);
            serial.step(0.01);
        }
        assert_eq!(parallel.true_states(), serial.true_states());
        assert!(
            parallel.true_states()[3].position.z < 0.5,
            "the drones moved"
        );
        let strip = |w: &World| format!("{:?}", w.drones);
        assert_eq!(strip(&parallel), strip(&serial));
    }

    #[test]
    fn datagrams_reach_the_firmware_and_answers_come_back_without_acks() {
        let mut world = one_drone();
        // Null packets (probe, greeting) never reach CRTP; an unknown drone is refused.
        assert!(world.datagram(0, &[0xFF]));
        assert!(world.datagram(0, &[0xF3]));
        assert!(!world.datagram(1, &[0xFF]));
        assert!(world.take_downlink(0).is_empty());
        // Protocol version query (platform port 13, channel 1), then the link services
        // cflib's connection waits for: link source (port 15 ch 1), echo (port 15 ch 0) and
        // memory count (port 4 ch 0, command 1: five memories, a Crazyflie 2.1's).
        world.datagram(0, &[0xDD, 0x00]);
        world.datagram(0, &[0xF1, 0x00]);
        world.datagram(0, &[0xF0, 0x01, 0x02, 0x03]);
        world.datagram(0, &[0x40, 0x01]);
        let down = world.take_downlink(0);
        assert_eq!(down.len(), 4, "{down:02X?}");
        // Headers as the codec writes them: (port << 4) | 0x0C | channel.
        assert_eq!(&down[0][..3], &[0xDD, 0x00, 12]);
        assert_eq!(down[1].len(), 31);
        assert_eq!(&down[1][..19], b"\xFDBitcraze Crazyflie");
        assert!(down[1][19..].iter().all(|&b| b == 0));
        assert_eq!(down[2], vec![0xFC, 0x01, 0x02, 0x03]);
        assert_eq!(down[3], vec![0x4C, 0x01, 0x05]);
        assert!(world.take_downlink(0).is_empty());
        assert_eq!(world.drone(0).unwrap().malformed_packets(), 0);
    }
}
