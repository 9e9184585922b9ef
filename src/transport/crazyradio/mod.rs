//! Crazyradio PA / 2.0 USB transport.
//!
//! One [`CrazyradioTransport`] is one dongle on one channel and data rate, serving every
//! drone on that channel. It runs over any [`UsbDongle`]: [`rusb_dongle::RusbDongle`] for
//! real hardware, [`fake::FakeDongle`] in tests and benches.
//!
//! Contract (the dongle's USB protocol as the Crazyradio PA and 2.0 firmwares, cflib and
//! crazyflie-link-cpp define and use it):
//! - **Open**: drain stale IN answers, then the reset sequence cflib, crazyflie-link-cpp
//!   and crazyradio-rs all use (vector `crazyradio_open_sequence`: 2M, channel 2, carrier
//!   off, address E7E7E7E7E7, 0 dBm, ARC 3, ARD 0xA0, ack on), then the configured
//!   channel, data rate, ARC and ARD. Dongles below firmware 0.5 are refused.
//! - **Inline mode** (Crazyradio 2.0 ≥ 5.1): probed after the setup requests (which would
//!   turn it off again) with `SET_INLINE_MODE` 1 then 2; a STALL keeps the best mode that
//!   worked, or the legacy protocol. Inline frames carry channel, rate, address and
//!   ack-enable in every bulk OUT, so re-addressing costs nothing; every OUT gets an IN.
//!   RSSI is reported with mode 2.
//! - **Legacy mode**: `SET_RADIO_ADDRESS` / `ACK_ENABLE` only when they change (a control
//!   transfer costs ≈ 2.5 ms); unicast = bulk OUT + bulk IN `[status, ack payload]`;
//!   broadcast = ack off, address `FF E7 E7 E7 E7`, bulk OUT, no IN.
//! - **Safelink** per unicast link after [`CrazyradioTransport::connect`] (handshake
//!   `FF 05 01`, up to 10 tries); without `connect`, or with `safelink=0`, packets go out
//!   unchanged and every non-null ack payload is delivered. Broadcasts never use it. On
//!   no-ack the caller decides whether to resend; the link keeps the same bits so a resend
//!   is byte-identical and delivered at most once.
//! - **Link loss**: a link is lost when no ack came for `link_timeout` (default 1 s, from
//!   `connect` or the first send) — [`Transport::lost_links`], in the caller's virtual
//!   `now`.
//! - **Budget**: 1 300 packets/s in inline mode (the rate Bitcraze published for the
//!   Crazyradio 2.0), about 300/s in legacy mode (one control transfer of ≈ 2.5 ms per
//!   re-addressing), or
//!   the URI's `rate_limit`. The station's scheduler keeps to it; `send` itself never
//!   returns `OverBudget`.
//! - **Errors**: every USB failure becomes one [`TransportError`] naming the radio; no
//!   transfer waits longer than the dongle impl's timeout, nothing panics.

use std::collections::BTreeMap;
use std::time::Duration;

use firmware_protocol::link::crazyradio::{
    build_inline_out, parse_inline_answer, parse_legacy_answer, AckStatus, InlineMode,
    InlineSettings, MAX_INLINE_OUT_LEN,
};
use firmware_protocol::link::health::{LinkCounters, LinkHealth, DEFAULT_LINK_TIMEOUT};
use firmware_protocol::link::safelink::{self, Downlink, Safelink};
use firmware_protocol::link::{Datarate, RadioUri};

use super::{
    Ack, Destination, RadioAddress, SendOutcome, Transport, TransportError, TransportStats,
};

pub mod fake;
pub mod runner;
#[cfg(feature = "radio")]
pub mod rusb_dongle;
pub mod usb;

use usb::{request, MAX_BULK};
pub use usb::{DongleInfo, UsbDongle, UsbError};

pub use crate::transport::MAX_CRTP_PACKET;
/// Packets per second of a Crazyradio 2.0 in inline mode (the rate Bitcraze published).
pub const INLINE_BUDGET_PER_S: f64 = 1300.0;
/// Packets per second with legacy re-addressing.
pub const LEGACY_BUDGET_PER_S: f64 = 300.0;

/// Radio settings of one dongle.
#[derive(Debug, Clone, PartialEq)]
pub struct CrazyradioConfig {
    pub channel: u8,
    pub datarate: Datarate,
    /// Auto-retransmit count 0..=15 (dongle default 3).
    pub arc: u8,
    /// Auto-retransmit delay as "long enough for an ack of n bytes" (default 32 → 0xA0).
    pub ard_ack_bytes: u8,
    /// 0 = −18, 1 = −12, 2 = −6, 3 = 0 dBm.
    pub power: u8,
    pub link_timeout: Duration,
    /// Run the safelink handshake in `connect`.
    pub safelink: bool,
    /// Use CR 2.0 inline mode when the dongle has it.
    pub try_inline: bool,
    /// Packets per second the scheduler may use (`None`: by protocol).
    pub rate_limit: Option<f64>,
}

impl Default for CrazyradioConfig {
    fn default() -> Self {
        CrazyradioConfig {
            channel: 80,
            datarate: Datarate::Dr2M,
            arc: 3,
            ard_ack_bytes: 32,
            power: 3,
            link_timeout: DEFAULT_LINK_TIMEOUT,
            safelink: true,
            try_inline: true,
            rate_limit: None,
        }
    }
}

impl CrazyradioConfig {
    /// Channel, data rate, safelink and rate limit from a `radio://` URI, the rest default.
    pub fn from_uri(uri: &RadioUri) -> Self {
        CrazyradioConfig {
            channel: uri.channel,
            datarate: uri.datarate,
            safelink: uri.safelink,
            rate_limit: uri.rate_limit.map(f64::from),
            ..CrazyradioConfig::default()
        }
    }
}

/// Which USB protocol the dongle speaks after opening.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UsbProtocol {
    Legacy,
    Inline(InlineMode),
}

/// Result of [`CrazyradioTransport::connect`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkSetup {
    /// The drone answered at all.
    pub answered: bool,
    /// The safelink handshake succeeded.
    pub safelink: bool,
    /// Exchanges spent.
    pub attempts: u32,
}

/// Statistics of one unicast link.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkReport {
    pub address: RadioAddress,
    pub counters: LinkCounters,
    pub ack_rate: Option<f32>,
    /// cflib's link quality, %.
    pub quality_percent: Option<f32>,
    pub last_rssi_dbm: Option<i16>,
    pub safelink: bool,
    pub lost: bool,
}

struct LinkState {
    safelink: Safelink,
    health: LinkHealth,
}

/// What one exchange returned.
struct Exchange {
    status: AckStatus,
    rssi_dbm: Option<i16>,
    payload: [u8; 32],
    payload_len: usize,
}

/// A Crazyradio dongle as a [`Transport`]. See the module docs.
pub struct CrazyradioTransport<D: UsbDongle> {
    dongle: D,
    name: String,
    info: DongleInfo,
    config: CrazyradioConfig,
    protocol: UsbProtocol,
    /// Legacy mode: what the dongle is set to now.
    current_address: [u8; 5],
    current_ack: bool,
    links: BTreeMap<RadioAddress, LinkState>,
    stats: TransportStats,
}

impl<D: UsbDongle> std::fmt::Debug for CrazyradioTransport<D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CrazyradioTransport")
            .field("name", &self.name)
            .field("info", &self.info)
            .field("protocol", &self.protocol)
            .finish()
    }
}

/// The transport error a USB failure on the dongle named `what` becomes.
pub(crate) fn usb_error(what: &str, error: UsbError) -> TransportError {
    let what = what.to_string();
    match error {
        UsbError::Disconnected => TransportError::Disconnected { what },
        UsbError::PermissionDenied => TransportError::PermissionDenied { what },
        UsbError::Busy => TransportError::Busy { what },
        UsbError::NotFound => TransportError::NotFound { what },
        other => TransportError::Device {
            what,
            detail: other.to_string(),
        },
    }
}

impl<D: UsbDongle> CrazyradioTransport<D> {
    /// Open `dongle` under the display name `name` (e.g. `radio://0/80/2M`); see the module
    /// docs for the request sequence.
    pub fn open(dongle: D, name: &str, config: CrazyradioConfig) -> Result<Self, TransportError> {
        let info = dongle.info();
        if !info.is_supported() {
            return Err(TransportError::Device {
                what: name.to_string(),
                detail: format!(
                    "Crazyradio firmware {} is too old (need 0.5 or later; update the dongle)",
                    info.version_string()
                ),
            });
        }
        if config.channel > firmware_protocol::link::uri::MAX_CHANNEL {
            return Err(TransportError::Device {
                what: name.to_string(),
                detail: format!("channel {} is above 125", config.channel),
            });
        }
        let mut t = CrazyradioTransport {
            dongle,
            name: name.to_string(),
            info,
            config,
            protocol: UsbProtocol::Legacy,
            current_address: [0xE7; 5],
            current_ack: true,
            links: BTreeMap::new(),
            stats: TransportStats::default(),
        };
        t.reset()?;
        Ok(t)
    }

    fn control(&mut self, req: u8, value: u16, data: &[u8]) -> Result<(), TransportError> {
        self.dongle
            .control_out(req, value, 0, data)
            .map_err(|e| usb_error(&self.name, e))
    }

    fn reset(&mut self) -> Result<(), TransportError> {
        let mut buf = [0u8; MAX_BULK];
        for _ in 0..64 {
            match self.dongle.bulk_in_drain(&mut buf) {
                Ok(_) => continue,
                Err(UsbError::Timeout) | Err(UsbError::Stall) => break,
                Err(e) => return Err(usb_error(&self.name, e)),
            }
        }
        // The shared reset sequence (vector `crazyradio_open_sequence`).
        self.control(request::SET_DATA_RATE, Datarate::Dr2M.code() as u16, &[])?;
        self.control(request::SET_RADIO_CHANNEL, 2, &[])?;
        self.control(request::SET_CONT_CARRIER, 0, &[])?;
        self.control(request::SET_RADIO_ADDRESS, 0, &[0xE7; 5])?;
        self.control(request::SET_RADIO_POWER, 3, &[])?;
        self.control(request::SET_RADIO_ARC, 3, &[])?;
        self.control(request::SET_RADIO_ARD, 0xA0, &[])?;
        self.control(request::ACK_ENABLE, 1, &[])?;
        // The configured settings.
        let c = self.config.clone();
        if c.datarate != Datarate::Dr2M {
            self.control(request::SET_DATA_RATE, c.datarate.code() as u16, &[])?;
        }
        if c.channel != 2 {
            self.control(request::SET_RADIO_CHANNEL, c.channel as u16, &[])?;
        }
        if c.power != 3 {
            self.control(request::SET_RADIO_POWER, c.power.min(3) as u16, &[])?;
        }
        if c.arc != 3 {
            self.control(request::SET_RADIO_ARC, c.arc.min(15) as u16, &[])?;
        }
        if c.ard_ack_bytes != 32 {
            self.control(
                request::SET_RADIO_ARD,
                0x80 | (c.ard_ack_bytes.min(32) as u16),
                &[],
            )?;
        }
        self.current_address = [0xE7; 5];
        self.current_ack = true;
        self.protocol = UsbProtocol::Legacy;
        if c.try_inline {
            for mode in [InlineMode::Plain, InlineMode::WithRssi] {
                match self
                    .dongle
                    .control_out(request::SET_INLINE_MODE, mode.code(), 0, &[])
                {
                    Ok(()) => self.protocol = UsbProtocol::Inline(mode),
                    Err(UsbError::Stall) | Err(UsbError::Timeout) | Err(UsbError::Other(_)) => {
                        break
                    }
                    Err(e) => return Err(usb_error(&self.name, e)),
                }
            }
        }
        Ok(())
    }

    /// Move the radio to another channel / data rate (scanning). Inline mode: settings
    /// travel in every frame, nothing is sent now. Legacy: one control request each.
    pub fn retune(&mut self, channel: u8, datarate: Datarate) -> Result<(), TransportError> {
        if channel > firmware_protocol::link::uri::MAX_CHANNEL {
            return Err(TransportError::Device {
                what: self.name.clone(),
                detail: format!("channel {channel} is above 125"),
            });
        }
        if self.protocol == UsbProtocol::Legacy {
            if channel != self.config.channel {
                self.control(request::SET_RADIO_CHANNEL, channel as u16, &[])?;
            }
            if datarate != self.config.datarate {
                self.control(request::SET_DATA_RATE, datarate.code() as u16, &[])?;
            }
        }
        self.config.channel = channel;
        self.config.datarate = datarate;
        Ok(())
    }

    /// The dongle's serial and firmware.
    pub fn info(&self) -> &DongleInfo {
        &self.info
    }

    /// The USB protocol in use.
    pub fn protocol(&self) -> UsbProtocol {
        self.protocol
    }

    /// The settings this radio was opened with.
    pub fn config(&self) -> &CrazyradioConfig {
        &self.config
    }

    /// Access the dongle (tests, diagnostics).
    pub fn dongle(&self) -> &D {
        &self.dongle
    }

    fn link(&mut self, now: Duration, address: RadioAddress) -> &mut LinkState {
        let timeout = self.config.link_timeout;
        self.links.entry(address).or_insert_with(|| LinkState {
            safelink: Safelink::new(),
            health: LinkHealth::new(now, timeout),
        })
    }

    /// One radio exchange: put `packet` on air to `address`, read the answer if any.
    fn exchange(
        &mut self,
        address: [u8; 5],
        ack: bool,
        packet: &[u8],
    ) -> Result<Option<Exchange>, TransportError> {
        let mut answer = [0u8; MAX_BULK];
        match self.protocol {
            UsbProtocol::Inline(mode) => {
                let settings = InlineSettings {
                    datarate: self.config.datarate,
                    channel: self.config.channel,
                    address,
                    ack_enable: ack,
                };
                let mut frame = [0u8; MAX_INLINE_OUT_LEN];
                let n = build_inline_out(&settings, packet, &mut frame).map_err(|e| {
                    TransportError::Device {
                        what: self.name.clone(),
                        detail: e.to_string(),
                    }
                })?;
                self.dongle
                    .bulk_out(&frame[..n])
                    .map_err(|e| usb_error(&self.name, e))?;
                let len = self
                    .dongle
                    .bulk_in(&mut answer)
                    .map_err(|e| usb_error(&self.name, e))?;
                let parsed =
                    parse_inline_answer(mode, &answer[..len.min(MAX_BULK)]).map_err(|e| {
                        TransportError::Device {
                            what: self.name.clone(),
                            detail: format!("{e} (update the dongle firmware)"),
                        }
                    })?;
                if parsed.status.invalid_settings {
                    return Err(TransportError::Device {
                        what: self.name.clone(),
                        detail: format!(
                            "dongle refused channel {} at {} (Crazyradio 2.0: channel ≤ 100, no 250K)",
                            self.config.channel,
                            self.config.datarate.as_str()
                        ),
                    });
                }
                let mut out = Exchange {
                    status: parsed.status,
                    rssi_dbm: parsed.rssi_dbm,
                    payload: [0; 32],
                    payload_len: parsed.payload.len(),
                };
                out.payload[..parsed.payload.len()].copy_from_slice(parsed.payload);
                Ok(if ack { Some(out) } else { None })
            }
            UsbProtocol::Legacy => {
                if self.current_address != address {
                    self.control(request::SET_RADIO_ADDRESS, 0, &address)?;
                    self.current_address = address;
                }
                if self.current_ack != ack {
                    self.control(request::ACK_ENABLE, ack as u16, &[])?;
                    self.current_ack = ack;
                }
                self.dongle
                    .bulk_out(packet)
                    .map_err(|e| usb_error(&self.name, e))?;
                if !ack {
                    return Ok(None);
                }
                let len = self
                    .dongle
                    .bulk_in(&mut answer)
                    .map_err(|e| usb_error(&self.name, e))?;
                let parsed = parse_legacy_answer(&answer[..len.min(MAX_BULK)]).map_err(|e| {
                    TransportError::Device {
                        what: self.name.clone(),
                        detail: e.to_string(),
                    }
                })?;
                let mut out = Exchange {
                    status: parsed.status,
                    rssi_dbm: None,
                    payload: [0; 32],
                    payload_len: parsed.payload.len(),
                };
                out.payload[..parsed.payload.len()].copy_from_slice(parsed.payload);
                Ok(Some(out))
            }
        }
    }

    /// Set up the link to one drone: the safelink handshake (when configured), up to 10
    /// exchanges. Starts the link-loss clock. A drone that never answers is not an error:
    /// `answered` is false.
    pub fn connect(
        &mut self,
        now: Duration,
        address: RadioAddress,
    ) -> Result<LinkSetup, TransportError> {
        self.link(now, address);
        let mut setup = LinkSetup {
            answered: false,
            safelink: false,
            attempts: 0,
        };
        if !self.config.safelink {
            let ex = self.exchange(address.0, true, &firmware_protocol::link::NULL_PACKET)?;
            setup.attempts = 1;
            setup.answered = ex.as_ref().is_some_and(|e| e.status.acked);
            self.record_plain(now, address, ex.as_ref());
            return Ok(setup);
        }
        for _ in 0..safelink::ENABLE_ATTEMPTS {
            setup.attempts += 1;
            let ex = self.exchange(address.0, true, &safelink::ENABLE_PACKET)?;
            self.record_plain(now, address, ex.as_ref());
            let Some(ex) = ex.filter(|e| e.status.acked) else {
                continue;
            };
            setup.answered = true;
            let payload = &ex.payload[..ex.payload_len];
            let link = self.link(now, address);
            if link.safelink.on_enable_answer(Some(payload)) {
                setup.safelink = true;
                break;
            }
        }
        Ok(setup)
    }

    /// Account an exchange that is not a safelink-sequenced data packet.
    fn record_plain(&mut self, now: Duration, address: RadioAddress, ex: Option<&Exchange>) {
        let arc = self.config.arc;
        self.stats.unicast_sent += 1;
        let link = self.link(now, address);
        match ex {
            Some(e) if e.status.acked => {
                link.health
                    .on_ack(now, e.status.retries, e.status.power_detector, e.rssi_dbm);
                self.stats.unicast_acked += 1;
                self.stats.retries += e.status.retries as u64;
            }
            _ => {
                link.health.on_no_ack(arc);
                self.stats.retries += arc as u64;
            }
        }
    }

    /// Per-link statistics.
    pub fn link_report(&self, now: Duration, address: RadioAddress) -> Option<LinkReport> {
        self.links.get(&address).map(|l| LinkReport {
            address,
            counters: l.health.counters(),
            ack_rate: l.health.ack_rate(),
            quality_percent: l.health.quality_percent(),
            last_rssi_dbm: l.health.last_rssi_dbm(),
            safelink: l.safelink.is_active(),
            lost: l.health.is_lost(now),
        })
    }

    /// Reports of every link this radio has talked to.
    pub fn link_reports(&self, now: Duration) -> Vec<LinkReport> {
        self.links
            .keys()
            .filter_map(|a| self.link_report(now, *a))
            .collect()
    }

    fn send_unicast(
        &mut self,
        now: Duration,
        address: RadioAddress,
        packet: &[u8],
    ) -> Result<SendOutcome, TransportError> {
        let mut bytes = [0u8; MAX_CRTP_PACKET];
        let bytes = &mut bytes[..packet.len()];
        bytes.copy_from_slice(packet);
        self.link(now, address).safelink.stamp(bytes);
        let ex = self.exchange(address.0, true, bytes)?;
        let arc = self.config.arc;
        self.stats.unicast_sent += 1;
        let link = self.link(now, address);
        let Some(ex) = ex.filter(|e| e.status.acked) else {
            link.health.on_no_ack(arc);
            link.safelink.on_exchange(None);
            self.stats.retries += arc as u64;
            return Ok(SendOutcome::NoAck);
        };
        link.health.on_ack(
            now,
            ex.status.retries,
            ex.status.power_detector,
            ex.rssi_dbm,
        );
        let payload = &ex.payload[..ex.payload_len];
        let downlink = match link.safelink.on_exchange(Some(payload)) {
            Downlink::Data(d) => {
                link.health.on_downlink(false);
                Some(d.to_vec())
            }
            Downlink::Duplicate => {
                link.health.on_downlink(true);
                None
            }
            Downlink::Empty | Downlink::NoAck => None,
        };
        self.stats.unicast_acked += 1;
        self.stats.retries += ex.status.retries as u64;
        if downlink.is_some() {
            self.stats.downlink_received += 1;
        }
        Ok(SendOutcome::Acked(Ack {
            retries: ex.status.retries,
            power_detector: ex.status.power_detector,
            rssi_dbm: ex.rssi_dbm,
            downlink,
        }))
    }

    /// Two broadcasts in one USB transfer where the dongle allows it (legacy protocol,
    /// equal lengths, together over 32 bytes: the dongle splits such a no-ack OUT in two
    /// packets); otherwise two ordinary broadcasts.
    pub fn send_broadcast_pair(
        &mut self,
        now: Duration,
        first: &[u8],
        second: &[u8],
    ) -> Result<SendOutcome, TransportError> {
        for p in [first, second] {
            if p.len() > MAX_CRTP_PACKET {
                return Err(TransportError::PacketTooLong { len: p.len() });
            }
        }
        let combinable = self.protocol == UsbProtocol::Legacy
            && first.len() == second.len()
            && first.len() * 2 > 32;
        if !combinable {
            self.send(now, Destination::Broadcast, first)?;
            return self.send(now, Destination::Broadcast, second);
        }
        let mut both = [0u8; 2 * MAX_CRTP_PACKET];
        both[..first.len()].copy_from_slice(first);
        both[first.len()..2 * first.len()].copy_from_slice(second);
        self.exchange(RadioAddress::BROADCAST.0, false, &both[..2 * first.len()])?;
        self.stats.broadcast_sent += 2;
        Ok(SendOutcome::Broadcast)
    }
}

impl<D: UsbDongle> Transport for CrazyradioTransport<D> {
    fn name(&self) -> &str {
        &self.name
    }

    fn budget_packets_per_s(&self) -> f64 {
        if let Some(rate) = self.config.rate_limit {
            return rate;
        }
        match self.protocol {
            UsbProtocol::Inline(_) => INLINE_BUDGET_PER_S,
            UsbProtocol::Legacy => LEGACY_BUDGET_PER_S,
        }
    }

    fn send(
        &mut self,
        now: Duration,
        destination: Destination,
        packet: &[u8],
    ) -> Result<SendOutcome, TransportError> {
        crate::transport::check_packet(&self.name, packet)?;
        match destination {
            Destination::Unicast(address) => self.send_unicast(now, address, packet),
            Destination::Broadcast => {
                self.exchange(RadioAddress::BROADCAST.0, false, packet)?;
                self.stats.broadcast_sent += 1;
                Ok(SendOutcome::Broadcast)
            }
        }
    }

    fn stats(&self) -> TransportStats {
        self.stats.clone()
    }

    fn connect(&mut self, now: Duration, address: RadioAddress) -> Result<bool, TransportError> {
        CrazyradioTransport::connect(self, now, address).map(|s| s.answered)
    }

    fn lost_links(&self, now: Duration) -> Vec<RadioAddress> {
        self.links
            .iter()
            .filter(|(_, l)| l.health.is_lost(now))
            .map(|(a, _)| *a)
            .collect()
    }
}
