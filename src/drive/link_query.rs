//! Request/answer exchanges with one drone over its radio, outside the station core: the
//! link probe, the param and log TOCs (v2 commands), param set and read, and one-shot log
//! blocks. `drive::preflight` uses it before any station step.
//!
//! Contract:
//! - Every exchange is a unicast on the drone's [`Transport`]; answers arrive in later acks
//!   (as the nRF prepares the ack payload before it handles a packet), so after a request
//!   the drone is polled with null packets until the matching [`Downlink`] arrives or
//!   `timeout` passes (an error naming what was asked). Downlinks that match nothing
//!   (console text, a late answer) are skipped.
//! - Time comes from a [`LinkClock`]: the caller decides whether waiting sleeps (real
//!   links, a simulated world on its own thread) or steps a simulated world (virtual time,
//!   tests). A radio over its packet budget is retried after 1 ms, within `timeout`.
//! - A request whose unicast got no ack is sent again (safelink delivers a resend once).
//! - TOCs are read item by item (`[0x03]` info, then `[0x02, id]` per item) only until the
//!   wanted `group.name` entries are found; item type bytes are the firmware's (log: the
//!   low nibble is the type; param: [`ParamTypeCode`]). A [`TocCache`] keeps what was
//!   found per TOC CRC (ids are stable for one firmware build), so a swarm on one
//!   firmware reads each TOC once.
//! - A log block lives only for one [`DroneSession::log_samples`] call: created, started,
//!   sampled, stopped and deleted; a block with the same id left by an earlier run is
//!   deleted and created again.

use std::collections::HashMap;
use std::time::Duration;

use firmware_protocol::wire::{
    log::command as log_command, Downlink, LogBlockVariables, LogStartBlock, LogType, LogValue,
    LogVariable, ParamRead, ParamSetByName, ParamType, ParamTypeCode, ParamValue, TocItem, Uplink,
};

use crate::transport::{Ack, Destination, RadioAddress, SendOutcome, Transport};

/// The passing of time for exchanges with a drone.
pub trait LinkClock {
    /// Time since the start of the run.
    fn now(&self) -> Duration;
    /// Let `dt` pass (sleep, or step a simulated world).
    fn wait(&mut self, dt: Duration);
}

/// Why an exchange failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QueryError {
    #[error("no answer to {what} within {timeout_s} s")]
    NoAnswer { what: String, timeout_s: f64 },
    #[error("the radio failed: {0}")]
    Radio(String),
    #[error("{0}")]
    Refused(String),
}

/// The firmware's errno for "block exists" (log `create`).
const EEXIST: u8 = 17;

/// One poll step while waiting for an answer.
pub const POLL_STEP: Duration = Duration::from_millis(1);

/// Which TOC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Toc {
    Param,
    Log,
}

/// TOC entries found so far, by TOC and CRC.
#[derive(Debug, Clone, Default)]
pub struct TocCache {
    found: HashMap<(Toc, u32), Vec<TocItem>>,
}

impl TocCache {
    /// The cached entries of `wanted`, when every one of them is cached.
    fn lookup(&self, toc: Toc, crc: u32, wanted: &[(&str, &str)]) -> Option<Vec<TocItem>> {
        let cached = self.found.get(&(toc, crc))?;
        wanted
            .iter()
            .map(|(g, n)| {
                cached
                    .iter()
                    .find(|i| i.group == *g && i.name == *n)
                    .cloned()
            })
            .collect()
    }

    fn store(&mut self, toc: Toc, crc: u32, items: &[TocItem]) {
        let cached = self.found.entry((toc, crc)).or_default();
        for item in items {
            if !cached.iter().any(|c| c.id == item.id) {
                cached.push(item.clone());
            }
        }
    }
}

/// What a link probe measured.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ProbeResult {
    pub sent: u32,
    pub acked: u32,
    pub retries: u32,
    /// Mean RSSI of the acks that reported one, dBm.
    pub rssi_dbm: Option<f64>,
}

/// Exchanges with one drone.
pub struct DroneSession<'a> {
    transport: &'a mut dyn Transport,
    address: RadioAddress,
    clock: &'a mut dyn LinkClock,
    timeout: Duration,
}

fn encode(packet: &Uplink) -> Result<Vec<u8>, QueryError> {
    packet
        .to_bytes()
        .map_err(|e| QueryError::Refused(format!("cannot encode the request: {e}")))
}

impl<'a> DroneSession<'a> {
    pub fn new(
        transport: &'a mut dyn Transport,
        address: RadioAddress,
        clock: &'a mut dyn LinkClock,
        timeout: Duration,
    ) -> Self {
        Self {
            transport,
            address,
            clock,
            timeout,
        }
    }

    /// One unicast; `Ok(None)` when it was not acked. Over budget: retried every
    /// [`POLL_STEP`] until `deadline`.
    fn send(&mut self, bytes: &[u8], deadline: Duration) -> Result<Option<Ack>, QueryError> {
        loop {
            let now = self.clock.now();
            match self
                .transport
                .send(now, Destination::Unicast(self.address), bytes)
                .map_err(|e| QueryError::Radio(e.to_string()))?
            {
                SendOutcome::Acked(ack) => return Ok(Some(ack)),
                SendOutcome::NoAck | SendOutcome::Broadcast => return Ok(None),
                SendOutcome::OverBudget if now < deadline => self.clock.wait(POLL_STEP),
                SendOutcome::OverBudget => return Ok(None),
            }
        }
    }

    /// Send `request` and poll until `answer` accepts a downlink.
    fn ask<T>(
        &mut self,
        request: &Uplink,
        what: &str,
        mut answer: impl FnMut(&Downlink) -> Option<T>,
    ) -> Result<T, QueryError> {
        let request = encode(request)?;
        let null = encode(&Uplink::Null)?;
        let deadline = self.clock.now() + self.timeout;
        let mut delivered = false;
        loop {
            let bytes = if delivered { &null } else { &request };
            let ack = self.send(bytes, deadline)?;
            if ack.is_some() {
                delivered = true;
            }
            if let Some(downlink) = ack.and_then(|a| a.downlink) {
                if let Some(t) = Downlink::parse(&downlink)
                    .ok()
                    .as_ref()
                    .and_then(&mut answer)
                {
                    return Ok(t);
                }
                // More may be queued: poll again at once.
                continue;
            }
            if self.clock.now() >= deadline {
                return Err(QueryError::NoAnswer {
                    what: what.to_string(),
                    timeout_s: self.timeout.as_secs_f64(),
                });
            }
            self.clock.wait(POLL_STEP);
        }
    }

    /// Send `count` null packets and count the acks, retries and RSSI.
    pub fn probe(&mut self, count: u32) -> Result<ProbeResult, QueryError> {
        let null = encode(&Uplink::Null)?;
        let mut out = ProbeResult::default();
        let (mut rssi_sum, mut rssi_n) = (0.0, 0u32);
        for _ in 0..count {
            let deadline = self.clock.now() + self.timeout;
            out.sent += 1;
            if let Some(ack) = self.send(&null, deadline)? {
                out.acked += 1;
                out.retries += u32::from(ack.retries);
                if let Some(r) = ack.rssi_dbm {
                    rssi_sum += f64::from(r);
                    rssi_n += 1;
                }
            }
            self.clock.wait(POLL_STEP);
        }
        out.rssi_dbm = (rssi_n > 0).then(|| rssi_sum / f64::from(rssi_n));
        Ok(out)
    }

    /// Poll until an ack comes back empty (nothing left queued on the drone), at most
    /// `timeout`.
    pub fn drain(&mut self) -> Result<(), QueryError> {
        let null = encode(&Uplink::Null)?;
        let deadline = self.clock.now() + self.timeout;
        while self.clock.now() < deadline {
            match self.send(&null, deadline)? {
                Some(ack) if ack.downlink.is_some() => {}
                Some(_) => return Ok(()),
                None => self.clock.wait(POLL_STEP),
            }
        }
        Ok(())
    }

    /// The TOC entries named `wanted` (`(group, name)`), from `cache` when it has them
    /// all for this TOC's CRC, else read item by item until all are found; entries the TOC
    /// does not have are absent from the answer.
    pub fn find_in_toc(
        &mut self,
        toc: Toc,
        wanted: &[(&str, &str)],
        cache: &mut TocCache,
    ) -> Result<Vec<TocItem>, QueryError> {
        let (info, what) = match toc {
            Toc::Param => (Uplink::ParamTocInfoRequest, "the param TOC info"),
            Toc::Log => (Uplink::LogTocInfoRequest, "the log TOC info"),
        };
        let (count, crc) = self.ask(&info, what, |d| match (toc, d) {
            (Toc::Param, Downlink::ParamTocInfo(i)) => Some((i.count, i.crc)),
            (Toc::Log, Downlink::LogTocInfo(i)) => Some((i.count, i.crc)),
            _ => None,
        })?;
        if let Some(items) = cache.lookup(toc, crc, wanted) {
            return Ok(items);
        }
        let mut found: Vec<TocItem> = Vec::new();
        for id in 0..count {
            if found.len() == wanted.len() {
                break;
            }
            let request = match toc {
                Toc::Param => Uplink::ParamTocItemRequest { id },
                Toc::Log => Uplink::LogTocItemRequest { id },
            };
            let item = self.ask(&request, &format!("TOC item {id}"), |d| match (toc, d) {
                (Toc::Param, Downlink::ParamTocItem(i)) | (Toc::Log, Downlink::LogTocItem(i))
                    if i.id == id =>
                {
                    Some(Some(i.clone()))
                }
                (Toc::Param, Downlink::ParamTocItemMissing)
                | (Toc::Log, Downlink::LogTocItemMissing) => Some(None),
                _ => None,
            })?;
            let Some(item) = item else { break };
            if wanted
                .iter()
                .any(|(g, n)| item.group == *g && item.name == *n)
                && !found.iter().any(|f| f.id == item.id)
            {
                found.push(item);
            }
        }
        cache.store(toc, crc, &found);
        Ok(found)
    }

    /// Set a `uint8` param by name; `Ok(errno)` (0: accepted).
    pub fn set_param_u8(&mut self, group: &str, name: &str, value: u8) -> Result<u8, QueryError> {
        let request = Uplink::ParamSetByName(ParamSetByName {
            group: group.to_string(),
            name: name.to_string(),
            value: ParamValue::U8(value),
        });
        self.ask(&request, &format!("setting {group}.{name}"), |d| match d {
            Downlink::ParamSetByNameAnswer(a) if a.group == group && a.name == name => {
                Some(a.error)
            }
            _ => None,
        })
    }

    /// Read the param of TOC `item` as a number.
    pub fn read_param(&mut self, item: &TocItem) -> Result<f64, QueryError> {
        let ty = ParamTypeCode(item.type_code).value_type();
        let what = format!("reading {}.{}", item.group, item.name);
        let (status, bytes) = self.ask(
            &Uplink::ParamRead(ParamRead { id: item.id }),
            &what,
            |d| match d {
                Downlink::ParamReadAnswer(a) if a.id == item.id => {
                    Some((a.status, a.value.clone()))
                }
                _ => None,
            },
        )?;
        if status != 0 {
            return Err(QueryError::Refused(format!(
                "{}.{}: the firmware answered error {status}",
                item.group, item.name
            )));
        }
        match (ty, ParamValue::from_le_bytes(ty, &bytes)) {
            (ParamType::Unknown(code), _) => Err(QueryError::Refused(format!(
                "{}.{}: unknown param type {code}",
                item.group, item.name
            ))),
            (_, Some(v)) => Ok(param_number(&v)),
            (_, None) => Err(QueryError::Refused(format!(
                "{}.{}: {} value bytes do not fit its type {}",
                item.group,
                item.name,
                bytes.len(),
                ty.name()
            ))),
        }
    }

    /// Answer of a log control command for `block_id`.
    fn log_control(
        &mut self,
        request: &Uplink,
        command: u8,
        block_id: u8,
        what: &str,
    ) -> Result<u8, QueryError> {
        self.ask(request, what, |d| match d {
            Downlink::LogControlAnswer(a) if a.command == command && a.block_id == block_id => {
                Some(a.errno)
            }
            _ => None,
        })
    }

    /// Log `variables` (TOC items, in order) in block `block_id` every `period_ms` until
    /// `samples` samples arrived; returns them, the block deleted again.
    pub fn log_samples(
        &mut self,
        block_id: u8,
        variables: &[TocItem],
        period_ms: u16,
        samples: usize,
    ) -> Result<Vec<Vec<LogValue>>, QueryError> {
        let layout: Vec<LogType> = variables
            .iter()
            .map(|v| LogType::from_code(v.type_code & 0x0F))
            .collect();
        let create = Uplink::LogCreateBlock(LogBlockVariables {
            block_id,
            variables: variables
                .iter()
                .zip(&layout)
                .map(|(v, ty)| LogVariable::toc(v.id, *ty))
                .collect(),
        });
        let what = format!("creating log block {block_id}");
        let mut errno = self.log_control(&create, log_command::CREATE_BLOCK_V2, block_id, &what)?;
        if errno == EEXIST {
            let delete = Uplink::LogDeleteBlock { block_id };
            self.log_control(&delete, log_command::DELETE_BLOCK, block_id, &what)?;
            errno = self.log_control(&create, log_command::CREATE_BLOCK_V2, block_id, &what)?;
        }
        if errno != 0 {
            return Err(QueryError::Refused(format!(
                "the firmware refused log block {block_id} (error {errno})"
            )));
        }
        let start = Uplink::LogStartBlock(LogStartBlock {
            block_id,
            period_ms,
        });
        let what = format!("starting log block {block_id}");
        let errno = self.log_control(&start, log_command::START_BLOCK_V2, block_id, &what)?;
        let mut out = Vec::new();
        let mut failure = (errno != 0).then(|| {
            QueryError::Refused(format!(
                "the firmware refused to start log block {block_id} (error {errno})"
            ))
        });
        while failure.is_none() && out.len() < samples {
            let what = format!("log block {block_id} data");
            match self.ask(&Uplink::Null, &what, |d| match d {
                Downlink::LogData(data) if data.block_id == block_id => {
                    Some(data.decode(&layout).map_err(|e| e.to_string()))
                }
                _ => None,
            }) {
                Ok(Ok(values)) => out.push(values),
                Ok(Err(e)) => {
                    failure = Some(QueryError::Refused(format!(
                        "log block {block_id} data does not fit its variables: {e}"
                    )))
                }
                Err(e) => failure = Some(e),
            }
        }
        let stop = Uplink::LogStopBlock { block_id };
        let delete = Uplink::LogDeleteBlock { block_id };
        let what = format!("removing log block {block_id}");
        let stopped = self.log_control(&stop, log_command::STOP_BLOCK, block_id, &what);
        let deleted = self.log_control(&delete, log_command::DELETE_BLOCK, block_id, &what);
        if let Some(e) = failure {
            return Err(e);
        }
        stopped?;
        deleted?;
        Ok(out)
    }
}

/// A param value as a number (64-bit integers beyond 2^53 rounded).
fn param_number(v: &ParamValue) -> f64 {
    match *v {
        ParamValue::U8(x) => x.into(),
        ParamValue::U16(x) => x.into(),
        ParamValue::U32(x) => x.into(),
        ParamValue::U64(x) => x as f64,
        ParamValue::I8(x) => x.into(),
        ParamValue::I16(x) => x.into(),
        ParamValue::I32(x) => x.into(),
        ParamValue::I64(x) => x as f64,
        ParamValue::F16(h) => firmware_protocol::wire::log::f16_to_f32(h).into(),
        ParamValue::F32(x) => x.into(),
        ParamValue::F64(x) => x,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::FlockdConfig;
    use crate::drive::sim_world::{build_world, SimScope, SimSwarm};

    /// Virtual time stepping the simulated world.
    struct Lockstep<'a> {
        swarm: &'a SimSwarm,
        now: Duration,
    }

    impl LinkClock for Lockstep<'_> {
        fn now(&self) -> Duration {
            self.now
        }
        fn wait(&mut self, dt: Duration) {
            let ticks = dt.as_millis().max(1);
            for _ in 0..ticks {
                self.swarm.step(POLL_STEP);
            }
            self.now += POLL_STEP * ticks as u32;
        }
    }

    /// The first `drones` drones of the default config and their simulated radio.
    fn swarm_and_radio(drones: usize) -> (SimSwarm, Box<dyn Transport>) {
        let mut config = FlockdConfig::default_config().unwrap();
        config.drones.truncate(drones);
        let swarm = build_world(&config, SimScope::EveryDrone).unwrap().unwrap();
        let radio = swarm
            .open_radio(&config, 0, &config.radios[0], Vec::new(), Vec::new())
            .unwrap();
        (swarm, Box::new(radio))
    }

    #[test]
    fn a_second_drone_on_the_same_firmware_reads_the_toc_from_the_cache() {
        let (swarm, mut radio) = swarm_and_radio(2);
        let mut clock = Lockstep {
            swarm: &swarm,
            now: Duration::ZERO,
        };
        let mut cache = TocCache::default();
        let wanted = [("pm", "vbat"), ("pm", "state")];
        let mut sent = Vec::new();
        for k in 0..2 {
            let address = swarm.specs[k].address;
            let before = radio.stats().unicast_sent;
            let mut drone = DroneSession::new(
                radio.as_mut(),
                address,
                &mut clock,
                Duration::from_millis(500),
            );
            let items = drone.find_in_toc(Toc::Log, &wanted, &mut cache).unwrap();
            let names: Vec<&str> = items.iter().map(|i| i.name.as_str()).collect();
            assert_eq!(names, ["vbat", "state"]);
            // The battery is really read through a log block.
            let samples = drone.log_samples(7, &items, 20, 2).unwrap();
            assert_eq!(samples.len(), 2);
            assert!((samples[0][0].as_f64() - 4.15).abs() < 0.01, "{samples:?}");
            sent.push(radio.stats().unicast_sent - before);
        }
        // The first drone walked the TOC up to pm.state; the second asked only its info.
        assert!(sent[1] + 20 < sent[0], "{sent:?}");
    }

    #[test]
    fn an_address_nobody_answers_is_a_named_timeout() {
        let (swarm, mut radio) = swarm_and_radio(1);
        let mut clock = Lockstep {
            swarm: &swarm,
            now: Duration::ZERO,
        };
        let nobody = RadioAddress([0xE7, 0xE7, 0xE7, 0xE7, 0x55]);
        let mut drone = DroneSession::new(
            radio.as_mut(),
            nobody,
            &mut clock,
            Duration::from_millis(50),
        );
        assert_eq!(drone.probe(5).unwrap().acked, 0);
        let err = drone
            .set_param_u8("stabilizer", "estimator", 2)
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "no answer to setting stabilizer.estimator within 0.05 s"
        );
    }
}
