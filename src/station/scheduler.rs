//! Per-radio packet scheduler: fits e-stop, commands, setpoints and poses into one radio's
//! packet budget.
//!
//! Contract:
//! - **Budget**: a token bucket in virtual time. Tokens accrue at `budget_packets_per_s`
//!   up to a small burst (`BURST_S` of budget, at least 2 packets); every packet costs one
//!   token, whatever its kind (a Crazyradio exchange is the unit of cost). [`poll`] never
//!   returns more packets than there are tokens, so the transport's own budget is respected.
//! - **Priorities**, strictly: e-stop > flight commands > setpoints > poses. A lower class
//!   only gets tokens left over by the higher ones at that instant.
//! - **E-stop** is a broadcast repeated `repeats` times; pushing it drops every other queued
//!   packet on the radio (nothing else matters after an emergency stop).
//! - **Commands** are FIFO (so "land, then notify-stop" leave in that order); a poll (null
//!   packet) to a drone that already has one queued is dropped (counted as superseded); a broadcast
//!   command is repeated `repeats` times at least `REPEAT_GAP` apart (Crazyswarm2: 15× at
//!   1 ms), interleaved with nothing else of the command class.
//! - **Setpoints**: one latest-wins slot per drone; a setpoint that is replaced before it
//!   went out is counted as superseded. Slots are served round robin.
//! - **Poses**: one latest-wins slot per drone of *this radio*; packed two per broadcast
//!   packet (the firmware's packed external pose, localization port 6 type 9), round robin.
//! - **Staggering** ([`RadioScheduler::paced`]): with rates granted (see
//!   [`crate::station::rate_plan`]), drone `i` of `N` on this radio may send a setpoint only
//!   at its slots `i·T/N + k·T` (T = 1/setpoint rate), and pose pair `p` of `⌈N/2⌉` (the
//!   radio's drones `2p` and `2p + 1`, packed together) only at `p·T'/⌈N/2⌉ + k·T'`
//!   (T' = 1/pose rate). A value waits in its slot for the next slot time; a slot time that
//!   passed unused may still be used late, and after a send the next slot is the first one
//!   after now, so a drone never sends more than one of each per period. The load is then
//!   spread evenly over the period instead of falling due at one instant, and a rate that
//!   was granted below the requested one is enforced by latest-wins (the newest value goes
//!   out at each slot). Among values due at once, the most overdue goes first within a
//!   class; the class priorities above still hold.
//! - **Stats**: packets sent per class, acked, not acked, superseded, queue age (time from
//!   enqueue to send, max and mean per class).
//!
//! [`poll`]: RadioScheduler::poll

use std::collections::VecDeque;
use std::time::Duration;

use firmware_protocol::wire::UplinkKind;
use serde::{Deserialize, Serialize};

use crate::model::{Destination, SendOutcome};
use crate::model::{DroneIndex, Quat, Vec3};

/// Burst size of the token bucket, in seconds of budget.
pub const BURST_S: f64 = 0.004;
/// Minimum gap between two repeats of one broadcast command.
pub const REPEAT_GAP: Duration = Duration::from_millis(1);

/// Traffic class, highest priority first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Priority {
    EmergencyStop = 0,
    Command = 1,
    Setpoint = 2,
    Pose = 3,
}

impl Priority {
    pub const ALL: [Priority; 4] = [
        Priority::EmergencyStop,
        Priority::Command,
        Priority::Setpoint,
        Priority::Pose,
    ];
}

/// One drone's pose for the packed external-pose broadcast.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseItem {
    /// Firmware id: the low byte of the drone's radio address.
    pub id: u8,
    pub position: Vec3,
    pub orientation: Quat,
}

/// Encodes up to two poses into one packed-external-pose radio packet.
pub type PoseEncoder = fn(&[PoseItem]) -> Vec<u8>;

/// A packet the scheduler chose to send now.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScheduledPacket {
    /// Unique per station run; outcomes are reported against it.
    pub id: u64,
    pub radio: usize,
    /// `None` for a broadcast.
    pub unicast_to: Option<DroneIndex>,
    /// The radio address bytes for a unicast (URI order).
    pub address: Option<[u8; 5]>,
    /// Radio bytes: CRTP header + payload.
    pub bytes: Vec<u8>,
    /// Short name of what it is (`full_state`, `packed_pose`, `hl_takeoff`, …).
    pub kind: UplinkKind,
    pub priority: Priority,
    /// Drones whose data this packet carries (the unicast target, or the packed poses).
    pub drones: Vec<DroneIndex>,
    /// Time it waited in the queue, s.
    pub queued_s: f64,
}

impl ScheduledPacket {
    pub fn destination(&self) -> Destination {
        match self.address {
            Some(a) => Destination::Unicast(crate::model::RadioAddress(a)),
            None => Destination::Broadcast,
        }
    }
}

/// Counters of one traffic class.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ClassStats {
    pub sent: u64,
    pub acked: u64,
    pub no_ack: u64,
    pub over_budget: u64,
    pub superseded: u64,
    pub queue_age_max_s: f64,
    pub queue_age_sum_s: f64,
}

impl ClassStats {
    pub fn queue_age_mean_s(&self) -> f64 {
        if self.sent == 0 {
            0.0
        } else {
            self.queue_age_sum_s / self.sent as f64
        }
    }
}

/// Counters of one radio.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SchedulerStats {
    pub estop: ClassStats,
    pub command: ClassStats,
    pub setpoint: ClassStats,
    pub pose: ClassStats,
}

impl SchedulerStats {
    pub fn class(&self, p: Priority) -> &ClassStats {
        match p {
            Priority::EmergencyStop => &self.estop,
            Priority::Command => &self.command,
            Priority::Setpoint => &self.setpoint,
            Priority::Pose => &self.pose,
        }
    }
    fn class_mut(&mut self, p: Priority) -> &mut ClassStats {
        match p {
            Priority::EmergencyStop => &mut self.estop,
            Priority::Command => &mut self.command,
            Priority::Setpoint => &mut self.setpoint,
            Priority::Pose => &mut self.pose,
        }
    }
    /// Packets sent, all classes.
    pub fn total_sent(&self) -> u64 {
        Priority::ALL.iter().map(|p| self.class(*p).sent).sum()
    }
}

#[derive(Debug, Clone)]
struct QueuedCommand {
    unicast_to: Option<DroneIndex>,
    bytes: Vec<u8>,
    kind: UplinkKind,
    remaining: u32,
    not_before: Duration,
    enqueued: Duration,
}

#[derive(Debug, Clone)]
struct Slot<T> {
    value: T,
    enqueued: Duration,
}

/// One radio's scheduler. See the module docs.
#[derive(Debug, Clone)]
pub struct RadioScheduler {
    radio: usize,
    budget_per_s: f64,
    burst: f64,
    tokens: f64,
    last_refill: Duration,
    /// The drones of this radio (global index, address), in config order.
    drones: Vec<(DroneIndex, [u8; 5])>,
    estop: Option<QueuedCommand>,
    commands: VecDeque<QueuedCommand>,
    setpoints: Vec<Option<Slot<Vec<u8>>>>,
    setpoint_cursor: usize,
    poses: Vec<Option<Slot<PoseItem>>>,
    pose_cursor: usize,
    pose_encoder: PoseEncoder,
    stats: SchedulerStats,
    /// Staggered slots; `None` serves every filled slot at once (unpaced).
    pacing: Option<Pacing>,
}

/// The slot grids of a paced scheduler (see the module docs, "Staggering").
#[derive(Debug, Clone)]
struct Pacing {
    setpoints: Grid,
    /// One slot per pose pair.
    poses: Grid,
}

/// Slot times `phase[i] + k·period` of each member, and each member's next usable slot.
#[derive(Debug, Clone)]
struct Grid {
    period: Duration,
    phase: Vec<Duration>,
    next: Vec<Duration>,
}

impl Grid {
    fn new(members: usize, hz: f64) -> Self {
        let period = if hz.is_finite() && hz > 0.0 {
            crate::station::saturating_secs(1.0 / hz)
        } else {
            Duration::MAX
        };
        let phase: Vec<Duration> = (0..members)
            .map(|i| {
                let offset = period.as_secs_f64() * i as f64 / members as f64;
                crate::station::saturating_secs(offset)
            })
            .collect();
        Self {
            period,
            next: phase.clone(),
            phase,
        }
    }

    fn is_due(&self, member: usize, now: Duration) -> bool {
        self.next[member] <= now
    }

    /// The first slot of `member` strictly after `now`.
    fn advance(&mut self, member: usize, now: Duration) {
        let phase = self.phase[member];
        let period = self.period.as_nanos().max(1);
        self.next[member] = if now < phase {
            phase
        } else {
            let k = (now - phase).as_nanos() / period + 1;
            let offset = k.saturating_mul(period);
            let offset = u64::try_from(offset).map_or(Duration::MAX, Duration::from_nanos);
            phase.saturating_add(offset)
        };
    }
}

impl RadioScheduler {
    /// `drones`: (global index, radio address) of every drone on this radio.
    pub fn new(
        radio: usize,
        budget_per_s: f64,
        drones: Vec<(DroneIndex, [u8; 5])>,
        pose_encoder: PoseEncoder,
    ) -> Self {
        let budget_per_s = if budget_per_s.is_finite() && budget_per_s > 0.0 {
            budget_per_s
        } else {
            1.0
        };
        let burst = (budget_per_s * BURST_S).max(2.0);
        let n = drones.len();
        Self {
            radio,
            budget_per_s,
            burst,
            tokens: burst,
            last_refill: Duration::ZERO,
            drones,
            estop: None,
            commands: VecDeque::new(),
            setpoints: vec![None; n],
            setpoint_cursor: 0,
            poses: vec![None; n],
            pose_cursor: 0,
            pose_encoder,
            stats: SchedulerStats::default(),
            pacing: None,
        }
    }

    /// Stagger this radio's setpoints and poses at the given rates per drone, Hz (see the
    /// module docs, "Staggering"); a rate that is not positive and finite never sends.
    pub fn paced(mut self, setpoint_hz: f64, pose_hz: f64) -> Self {
        let n = self.drones.len();
        self.pacing = Some(Pacing {
            setpoints: Grid::new(n, setpoint_hz),
            poses: Grid::new(n.div_ceil(2), pose_hz),
        });
        self
    }

    pub fn radio(&self) -> usize {
        self.radio
    }

    pub fn budget_per_s(&self) -> f64 {
        self.budget_per_s
    }

    pub fn stats(&self) -> &SchedulerStats {
        &self.stats
    }

    /// The drones this radio carries.
    pub fn drones(&self) -> impl Iterator<Item = DroneIndex> + '_ {
        self.drones.iter().map(|(d, _)| *d)
    }

    fn local(&self, drone: DroneIndex) -> Option<usize> {
        self.drones.iter().position(|(d, _)| *d == drone)
    }

    /// Queue the emergency stop (broadcast, `repeats` times); drops everything else queued.
    pub fn push_estop(&mut self, now: Duration, bytes: Vec<u8>, repeats: u32) {
        for slot in self.setpoints.iter_mut().chain(std::iter::empty()) {
            if slot.take().is_some() {
                self.stats.setpoint.superseded += 1;
            }
        }
        for slot in self.poses.iter_mut() {
            if slot.take().is_some() {
                self.stats.pose.superseded += 1;
            }
        }
        self.stats.command.superseded += self.commands.len() as u64;
        self.commands.clear();
        self.estop = Some(QueuedCommand {
            unicast_to: None,
            bytes,
            kind: UplinkKind::EmergencyStop,
            remaining: repeats.max(1),
            not_before: now,
            enqueued: now,
        });
    }

    /// Queue a flight command: a broadcast (`unicast_to = None`) repeated `repeats` times, or
    /// a unicast to one of this radio's drones (sent once; the caller retries on no answer).
    pub fn push_command(
        &mut self,
        now: Duration,
        unicast_to: Option<DroneIndex>,
        bytes: Vec<u8>,
        kind: UplinkKind,
        repeats: u32,
    ) {
        if let Some(d) = unicast_to {
            if self.local(d).is_none() {
                return;
            }
        }
        // A poll still waiting for its turn fetches whatever the drone queued meanwhile:
        // a second one would only lengthen the queue.
        if kind == UplinkKind::Null
            && self
                .commands
                .iter()
                .any(|c| c.kind == UplinkKind::Null && c.unicast_to == unicast_to)
        {
            self.stats.command.superseded += 1;
            return;
        }
        self.commands.push_back(QueuedCommand {
            unicast_to,
            bytes,
            kind,
            remaining: if unicast_to.is_some() {
                1
            } else {
                repeats.max(1)
            },
            not_before: now,
            enqueued: now,
        });
    }

    /// Drop the queued unicast commands of `kind` to `drone` (counted as superseded);
    /// returns how many were dropped.
    pub fn cancel_commands(&mut self, drone: DroneIndex, kind: UplinkKind) -> usize {
        let before = self.commands.len();
        self.commands
            .retain(|c| !(c.unicast_to == Some(drone) && c.kind == kind));
        let dropped = before - self.commands.len();
        self.stats.command.superseded += dropped as u64;
        dropped
    }

    /// Number of queued commands (each repeat of a broadcast counts once).
    pub fn pending_commands(&self) -> usize {
        self.commands.len() + usize::from(self.estop.is_some())
    }

    /// Put a drone's newest setpoint in its slot (latest wins).
    pub fn set_setpoint(&mut self, now: Duration, drone: DroneIndex, bytes: Vec<u8>) {
        if let Some(i) = self.local(drone) {
            if self.setpoints[i].is_some() {
                self.stats.setpoint.superseded += 1;
            }
            self.setpoints[i] = Some(Slot {
                value: bytes,
                enqueued: now,
            });
        }
    }

    /// Empty a drone's setpoint slot (the drone left streaming).
    pub fn clear_setpoint(&mut self, drone: DroneIndex) {
        if let Some(i) = self.local(drone) {
            if self.setpoints[i].take().is_some() {
                self.stats.setpoint.superseded += 1;
            }
        }
    }

    /// Put a drone's newest pose in its slot (latest wins).
    pub fn set_pose(&mut self, now: Duration, drone: DroneIndex, pose: PoseItem) {
        if let Some(i) = self.local(drone) {
            if self.poses[i].is_some() {
                self.stats.pose.superseded += 1;
            }
            self.poses[i] = Some(Slot {
                value: pose,
                enqueued: now,
            });
        }
    }

    fn refill(&mut self, now: Duration) {
        if now > self.last_refill {
            let dt = (now - self.last_refill).as_secs_f64();
            self.tokens = (self.tokens + dt * self.budget_per_s).min(self.burst);
            self.last_refill = now;
        }
    }

    fn has_work(&self, now: Duration) -> bool {
        self.estop.as_ref().is_some_and(|c| c.not_before <= now)
            || self.commands.front().is_some_and(|c| c.not_before <= now)
            || self.next_stream_slot().is_some_and(|t| t <= now)
    }

    /// The earliest time a queued setpoint or pose may go out (`ZERO` when unpaced).
    fn next_stream_slot(&self) -> Option<Duration> {
        let setpoint = |i: usize| match &self.pacing {
            Some(p) => p.setpoints.next[i],
            None => Duration::ZERO,
        };
        let pose = |i: usize| match &self.pacing {
            Some(p) => p.poses.next[i / 2],
            None => Duration::ZERO,
        };
        let setpoints = (0..self.setpoints.len())
            .filter(|&i| self.setpoints[i].is_some())
            .map(setpoint);
        let poses = (0..self.poses.len())
            .filter(|&i| self.poses[i].is_some())
            .map(pose);
        setpoints.chain(poses).min()
    }

    /// When `poll` may next return something (None when nothing is queued).
    pub fn next_deadline(&self, now: Duration) -> Option<Duration> {
        let mut due: Option<Duration> = None;
        let mut consider = |t: Duration| due = Some(due.map_or(t, |d| d.min(t)));
        if let Some(c) = &self.estop {
            consider(c.not_before);
        }
        if let Some(c) = self.commands.front() {
            consider(c.not_before);
        }
        if let Some(t) = self.next_stream_slot() {
            consider(t);
        }
        let due = due?.max(now);
        if self.tokens >= 1.0 {
            Some(due)
        } else {
            let wait = crate::station::saturating_secs((1.0 - self.tokens) / self.budget_per_s);
            Some(due.max(now.saturating_add(wait)))
        }
    }

    /// Choose the packets to send at `now` within the budget.
    pub fn poll(&mut self, now: Duration, next_id: &mut u64) -> Vec<ScheduledPacket> {
        self.refill(now);
        let mut out = Vec::new();
        while self.tokens >= 1.0 && self.has_work(now) {
            let Some(packet) = self.next_packet(now, next_id) else {
                break;
            };
            self.tokens -= 1.0;
            let stats = self.stats.class_mut(packet.priority);
            stats.sent += 1;
            stats.queue_age_sum_s += packet.queued_s;
            stats.queue_age_max_s = stats.queue_age_max_s.max(packet.queued_s);
            out.push(packet);
        }
        out
    }

    fn take_command(
        queue_head: &mut Option<QueuedCommand>,
        now: Duration,
    ) -> Option<(QueuedCommand, bool)> {
        let head = queue_head.as_mut()?;
        if head.not_before > now {
            return None;
        }
        head.remaining -= 1;
        head.not_before = now + REPEAT_GAP;
        let done = head.remaining == 0;
        let copy = head.clone();
        if done {
            *queue_head = None;
        }
        Some((copy, done))
    }

    fn command_packet(
        &self,
        c: QueuedCommand,
        priority: Priority,
        now: Duration,
        next_id: &mut u64,
    ) -> ScheduledPacket {
        let address = c
            .unicast_to
            .and_then(|d| self.local(d))
            .map(|i| self.drones[i].1);
        *next_id += 1;
        ScheduledPacket {
            id: *next_id,
            radio: self.radio,
            unicast_to: c.unicast_to,
            address,
            bytes: c.bytes,
            kind: c.kind,
            priority,
            drones: c.unicast_to.into_iter().collect(),
            queued_s: now.saturating_sub(c.enqueued).as_secs_f64(),
        }
    }

    fn next_packet(&mut self, now: Duration, next_id: &mut u64) -> Option<ScheduledPacket> {
        if let Some((c, _)) = Self::take_command(&mut self.estop, now) {
            return Some(self.command_packet(c, Priority::EmergencyStop, now, next_id));
        }
        let mut head = self.commands.pop_front();
        let taken = Self::take_command(&mut head, now);
        if let Some(h) = head {
            self.commands.push_front(h);
        }
        if let Some((c, _)) = taken {
            return Some(self.command_packet(c, Priority::Command, now, next_id));
        }
        if let Some(i) = self.due_setpoint(now) {
            let slot = self.setpoints[i].take()?;
            let (drone, address) = self.drones[i];
            *next_id += 1;
            return Some(ScheduledPacket {
                id: *next_id,
                radio: self.radio,
                unicast_to: Some(drone),
                address: Some(address),
                bytes: slot.value,
                kind: UplinkKind::FullState,
                priority: Priority::Setpoint,
                drones: vec![drone],
                queued_s: now.saturating_sub(slot.enqueued).as_secs_f64(),
            });
        }
        let members = self.due_poses(now);
        let mut items = Vec::with_capacity(2);
        let mut drones = Vec::with_capacity(2);
        let mut oldest = now;
        for i in members {
            if let Some(slot) = self.poses[i].take() {
                items.push(slot.value);
                drones.push(self.drones[i].0);
                oldest = oldest.min(slot.enqueued);
            }
        }
        if items.is_empty() {
            return None;
        }
        *next_id += 1;
        Some(ScheduledPacket {
            id: *next_id,
            radio: self.radio,
            unicast_to: None,
            address: None,
            bytes: (self.pose_encoder)(&items),
            kind: UplinkKind::ExtPosePacked,
            priority: Priority::Pose,
            drones,
            queued_s: now.saturating_sub(oldest).as_secs_f64(),
        })
    }

    /// The local index of the setpoint to send now, if any; advances its cursor or slot.
    fn due_setpoint(&mut self, now: Duration) -> Option<usize> {
        let n = self.drones.len();
        match &mut self.pacing {
            None => {
                let i = (0..n)
                    .map(|k| (self.setpoint_cursor + k) % n)
                    .find(|&i| self.setpoints[i].is_some())?;
                self.setpoint_cursor = (i + 1) % n;
                Some(i)
            }
            Some(p) => {
                let grid = &mut p.setpoints;
                let i = (0..n)
                    .filter(|&i| self.setpoints[i].is_some() && grid.is_due(i, now))
                    .min_by_key(|&i| grid.next[i])?;
                grid.advance(i, now);
                Some(i)
            }
        }
    }

    /// The local indices whose poses go into the next packet (at most two); advances the
    /// cursor or the pair's slot.
    fn due_poses(&mut self, now: Duration) -> Vec<usize> {
        let n = self.drones.len();
        match &mut self.pacing {
            None => {
                let chosen: Vec<usize> = (0..n)
                    .map(|k| (self.pose_cursor + k) % n)
                    .filter(|&i| self.poses[i].is_some())
                    .take(2)
                    .collect();
                if let Some(last) = chosen.last() {
                    self.pose_cursor = (last + 1) % n;
                }
                chosen
            }
            Some(p) => {
                let grid = &mut p.poses;
                let filled = |pair: usize| {
                    (2 * pair..(2 * pair + 2).min(n)).any(|i| self.poses[i].is_some())
                };
                let Some(pair) = (0..n.div_ceil(2))
                    .filter(|&pair| filled(pair) && grid.is_due(pair, now))
                    .min_by_key(|&pair| grid.next[pair])
                else {
                    return Vec::new();
                };
                grid.advance(pair, now);
                (2 * pair..(2 * pair + 2).min(n)).collect()
            }
        }
    }

    /// Account for what became of a packet this scheduler produced.
    pub fn report(&mut self, priority: Priority, outcome: &SendOutcome) {
        let stats = self.stats.class_mut(priority);
        match outcome {
            SendOutcome::Acked(_) => stats.acked += 1,
            SendOutcome::NoAck => stats.no_ack += 1,
            SendOutcome::Broadcast => {}
            SendOutcome::OverBudget => stats.over_budget += 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::station::rate_plan::{plan_rates, RatePolicy, StreamRates, YieldFirst};

    fn enc(items: &[PoseItem]) -> Vec<u8> {
        let mut v = vec![0x6D, 0x09];
        v.extend(items.iter().map(|p| p.id));
        v
    }

    fn sched(n: usize, budget: f64) -> RadioScheduler {
        let drones = (0..n)
            .map(|i| (DroneIndex(i), [0xE7, 0xE7, 0xE7, 0xE7, i as u8]))
            .collect();
        RadioScheduler::new(0, budget, drones, enc)
    }

    fn pose(id: u8) -> PoseItem {
        PoseItem {
            id,
            position: Vec3::zeros(),
            orientation: Quat::identity(),
        }
    }

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    #[test]
    fn priorities_are_strict_and_budget_is_respected() {
        let mut s = sched(4, 1000.0);
        let mut id = 0;
        s.poll(ms(0), &mut id); // drain the initial burst of nothing
        for d in 0..4 {
            s.set_pose(ms(0), DroneIndex(d), pose(d as u8));
            s.set_setpoint(ms(0), DroneIndex(d), vec![0x7C, 6, d as u8]);
        }
        s.push_command(ms(0), None, vec![0x8C, 7], UplinkKind::Takeoff, 2);
        s.push_estop(ms(0), vec![0x9D, 3], 1);
        // estop dropped everything queued before it; queue again after it.
        for d in 0..4 {
            s.set_pose(ms(0), DroneIndex(d), pose(d as u8));
            s.set_setpoint(ms(0), DroneIndex(d), vec![0x7C, 6, d as u8]);
        }
        s.push_command(ms(0), None, vec![0x8C, 7], UplinkKind::Takeoff, 2);
        let mut all = Vec::new();
        for t in 0..20 {
            all.extend(s.poll(ms(t), &mut id));
        }
        let kinds: Vec<UplinkKind> = all.iter().map(|p| p.kind).collect();
        assert_eq!(
            kinds,
            [
                UplinkKind::EmergencyStop,
                UplinkKind::Takeoff,
                UplinkKind::FullState,
                UplinkKind::FullState,
                UplinkKind::Takeoff,
                UplinkKind::FullState,
                UplinkKind::FullState,
                UplinkKind::ExtPosePacked,
                UplinkKind::ExtPosePacked
            ]
        );
        // Budget: 1000/s, burst 4: over 19 ms at most 4 + 19 packets; here fewer were queued.
        assert_eq!(s.stats().total_sent(), 9);
        // Two poses per packet, only this radio's ids.
        assert_eq!(all[7].bytes, vec![0x6D, 0x09, 0, 1]);
        assert_eq!(all[8].bytes, vec![0x6D, 0x09, 2, 3]);
        assert_eq!(s.stats().setpoint.superseded, 4);
    }

    #[test]
    fn budget_limits_packets_per_second() {
        let mut s = sched(10, 500.0);
        let mut id = 0;
        let mut sent = 0;
        for t in 0..1000u64 {
            for d in 0..10 {
                s.set_setpoint(ms(t), DroneIndex(d), vec![0x7C]);
            }
            sent += s.poll(ms(t), &mut id).len();
        }
        // 500/s for 1 s plus the initial burst of 2.
        assert!((500..=502).contains(&sent), "{sent}");
        // Round robin: every drone got its share.
        assert!(s.stats().setpoint.superseded > 0);
        let deadline = s.next_deadline(ms(1000)).unwrap();
        assert!(deadline >= ms(1000) && deadline <= ms(1002));
    }

    #[test]
    fn a_drone_has_at_most_one_poll_queued() {
        let d = DroneIndex(0);
        let mut s = RadioScheduler::new(0, 1000.0, vec![(d, [0xE7; 5])], |_| vec![0xFF]);
        for _ in 0..5 {
            s.push_command(Duration::ZERO, Some(d), vec![0xFF], UplinkKind::Null, 1);
        }
        s.push_command(
            Duration::ZERO,
            Some(d),
            vec![0x2F],
            UplinkKind::ParamSetByName,
            1,
        );
        assert_eq!(s.pending_commands(), 2);
        assert_eq!(s.stats().command.superseded, 4);
        let mut id = 0;
        let sent = s.poll(Duration::from_millis(10), &mut id);
        assert_eq!(sent.len(), 2);
        // Once it left, the next poll queues again.
        s.push_command(
            Duration::from_millis(10),
            Some(d),
            vec![0xFF],
            UplinkKind::Null,
            1,
        );
        assert_eq!(s.pending_commands(), 1);
    }

    #[test]
    fn latest_setpoint_wins() {
        let mut s = sched(1, 1000.0);
        let mut id = 0;
        s.set_setpoint(ms(0), DroneIndex(0), vec![1]);
        s.set_setpoint(ms(1), DroneIndex(0), vec![2]);
        let out = s.poll(ms(1), &mut id);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].bytes, vec![2]);
        assert_eq!(out[0].address, Some([0xE7, 0xE7, 0xE7, 0xE7, 0]));
        assert_eq!(s.stats().setpoint.superseded, 1);
    }

    #[test]
    fn broadcast_repeats_are_spaced_and_fifo() {
        let mut s = sched(2, 10_000.0);
        let mut id = 0;
        s.push_command(ms(0), None, vec![0x8C, 8], UplinkKind::Land, 3);
        s.push_command(
            ms(0),
            Some(DroneIndex(1)),
            vec![0x7D, 0],
            UplinkKind::NotifySetpointStop,
            5,
        );
        s.push_command(
            ms(0),
            Some(DroneIndex(9)),
            vec![0x7D, 0],
            UplinkKind::HlStop,
            1,
        );
        let mut per_ms = Vec::new();
        for t in 0..5 {
            let out = s.poll(ms(t), &mut id);
            per_ms.push(out.iter().map(|p| p.kind).collect::<Vec<_>>());
        }
        assert_eq!(per_ms[0], [UplinkKind::Land]);
        assert_eq!(per_ms[1], [UplinkKind::Land]);
        assert_eq!(
            per_ms[2],
            [UplinkKind::Land, UplinkKind::NotifySetpointStop]
        );
        assert!(per_ms[3].is_empty() && per_ms[4].is_empty());
        assert_eq!(s.pending_commands(), 0);
    }

    #[test]
    fn outcomes_are_counted() {
        let mut s = sched(1, 100.0);
        s.report(Priority::Setpoint, &SendOutcome::NoAck);
        s.report(Priority::Setpoint, &SendOutcome::Acked(Default::default()));
        s.report(Priority::Pose, &SendOutcome::OverBudget);
        assert_eq!(s.stats().setpoint.no_ack, 1);
        assert_eq!(s.stats().setpoint.acked, 1);
        assert_eq!(s.stats().pose.over_budget, 1);
    }
    /// Per-drone setpoint and pose rates, Hz, of `n` drones on a 1 300 packets/s radio over
    /// 4 s of virtual time polled every 100 µs, with every drone's setpoint (50 Hz) and pose
    /// (100 Hz) falling due at the same instant.
    fn measured_rates(n: usize, policy: &RatePolicy) -> (Vec<f64>, Vec<f64>) {
        let requested = StreamRates {
            setpoint_hz: 50.0,
            pose_hz: 100.0,
        };
        let plan = plan_rates(n, 1300.0, requested, policy);
        let mut s = sched(n, 1300.0).paced(plan.setpoint_hz, plan.pose_hz);
        let mut id = 0;
        let (mut setpoints, mut poses) = (vec![0u32; n], vec![0u32; n]);
        let seconds = 4;
        for tick in 0..seconds * 10_000u64 {
            let now = Duration::from_micros(tick * 100);
            if tick % 200 == 0 {
                for d in 0..n {
                    s.set_setpoint(now, DroneIndex(d), vec![0x7C, d as u8]);
                }
            }
            if tick % 100 == 0 {
                for d in 0..n {
                    s.set_pose(now, DroneIndex(d), pose(d as u8));
                }
            }
            for p in s.poll(now, &mut id) {
                let counts = match p.priority {
                    Priority::Setpoint => &mut setpoints,
                    Priority::Pose => &mut poses,
                    _ => continue,
                };
                for d in p.drones {
                    counts[d.0] += 1;
                }
            }
        }
        let hz = |c: Vec<u32>| {
            c.into_iter()
                .map(|k| f64::from(k) / seconds as f64)
                .collect()
        };
        (hz(setpoints), hz(poses))
    }

    const POSES_FIRST: RatePolicy = RatePolicy {
        yield_first: YieldFirst::Poses,
        min_setpoint_hz: 20.0,
        min_pose_hz: 30.0,
    };

    #[test]
    fn staggered_slots_give_twelve_drones_the_full_rates() {
        let (setpoints, poses) = measured_rates(12, &POSES_FIRST);
        for d in 0..12 {
            assert!(setpoints[d] >= 49.5, "drone {d}: setpoints {setpoints:?}");
            assert!(poses[d] >= 99.0, "drone {d}: poses {poses:?}");
        }
    }

    #[test]
    fn past_the_budget_poses_yield_down_to_their_floor_not_to_starvation() {
        let (setpoints, poses) = measured_rates(24, &POSES_FIRST);
        let plan = plan_rates(
            24,
            1300.0,
            StreamRates {
                setpoint_hz: 50.0,
                pose_hz: 100.0,
            },
            &POSES_FIRST,
        );
        for d in 0..24 {
            assert!(poses[d] >= 30.0, "drone {d}: poses {poses:?}");
            assert!(
                setpoints[d] >= plan.setpoint_hz - 0.5,
                "drone {d}: setpoints {setpoints:?}, plan {plan:?}"
            );
        }
    }

    #[test]
    fn setpoints_can_be_the_rate_that_yields() {
        let policy = RatePolicy {
            yield_first: YieldFirst::Setpoints,
            ..POSES_FIRST
        };
        let (setpoints, poses) = measured_rates(16, &policy);
        for d in 0..16 {
            assert!(poses[d] >= 99.0, "drone {d}: poses {poses:?}");
            assert!(setpoints[d] >= 20.0, "drone {d}: setpoints {setpoints:?}");
        }
    }

    #[test]
    fn a_paced_drone_waits_for_its_slot() {
        // 4 drones at 50 Hz: slots every 5 ms, drone 3's first at 15 ms.
        let mut s = sched(4, 10_000.0).paced(50.0, 100.0);
        let mut id = 0;
        s.set_setpoint(ms(0), DroneIndex(3), vec![3]);
        assert!(s.poll(ms(0), &mut id).is_empty());
        assert_eq!(s.next_deadline(ms(0)), Some(ms(15)));
        assert!(s.poll(ms(14), &mut id).is_empty());
        assert_eq!(s.poll(ms(15), &mut id).len(), 1);
        // The next value waits a whole period, then goes out late if it came late.
        s.set_setpoint(ms(16), DroneIndex(3), vec![3]);
        assert!(s.poll(ms(34), &mut id).is_empty());
        s.set_setpoint(ms(40), DroneIndex(3), vec![3]);
        assert_eq!(s.poll(ms(40), &mut id).len(), 1);
        assert_eq!(s.next_deadline(ms(40)), None);
        s.set_setpoint(ms(41), DroneIndex(3), vec![3]);
        assert_eq!(s.next_deadline(ms(41)), Some(ms(55)));
    }
}
