//! A scripted fake Crazyradio: speaks the dongle's USB protocol (the PA's legacy protocol,
//! or the 2.0's with inline mode) so the transport's real code runs without hardware.
//!
//! What it models (vendor control requests, legacy send/ack, safelink payloads and the
//! Crazyradio 2.0 inline mode, as the dongle firmwares implement them):
//! - control requests update the radio settings; `SET_INLINE_MODE` STALLs on a PA and on
//!   a CR 2.0 older than 5.1 (mode 2 needs ≥ 5.3); channel/address/datarate/ack-enable
//!   requests turn inline mode off, as the CR 2.0 firmware does;
//! - legacy bulk OUT: one radio packet; if ack is enabled the next bulk IN returns
//!   `[status, payload]` (failure = `0x00`); with ack disabled an OUT over 32 bytes is
//!   split into two packets of half the length and no IN follows;
//! - inline bulk OUT: settings from the frame; every OUT gets an inline IN answer; 250K or
//!   channel > 100 is answered with the invalid-settings bit on a CR 2.0.
//!
//! The air side is a closure ([`FakeDongle::with_air`]) that sees every radio packet
//! ([`AirPacket`]) and says whether and how it was acked. Every USB operation is logged
//! ([`UsbOp`]) for tests to compare against the recorded request shapes. Faults: STALL
//! or fail a given request, unplug the dongle.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use firmware_protocol::link::crazyradio::{
    build_inline_answer, parse_inline_out, AckStatus, InlineMode,
};
use firmware_protocol::link::Datarate;

use super::usb::{request, DongleInfo, UsbDongle, UsbError};

/// One radio packet as the fake dongle put it on air.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AirPacket {
    pub channel: u8,
    pub datarate: Datarate,
    pub address: [u8; 5],
    pub ack_enabled: bool,
    pub payload: Vec<u8>,
}

/// What came back over the air for one packet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AirReply {
    /// No ack after all retries.
    NoAck,
    /// Acked after `retries` retransmissions with this ack payload.
    Ack {
        retries: u8,
        rssi_dbm: i16,
        payload: Vec<u8>,
    },
}

impl AirReply {
    /// An immediate ack carrying `payload`, at −50 dBm.
    pub fn ack(payload: &[u8]) -> AirReply {
        AirReply::Ack {
            retries: 0,
            rssi_dbm: -50,
            payload: payload.to_vec(),
        }
    }
}

/// A logged USB operation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum UsbOp {
    ControlOut {
        request: u8,
        value: u16,
        index: u16,
        data: Vec<u8>,
    },
    ControlIn {
        request: u8,
    },
    BulkOut(Vec<u8>),
    BulkIn(Vec<u8>),
}

/// Which dongle the fake pretends to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FakeKind {
    /// Crazyradio PA, firmware 99.55: legacy protocol only.
    CrazyradioPa,
    /// Crazyradio 2.0 with this BCD firmware version (e.g. 0x0504 = 5.4).
    Crazyradio2 { bcd: u16 },
}

type Air = Box<dyn FnMut(&AirPacket) -> AirReply + Send>;

struct State {
    kind: FakeKind,
    serial: String,
    channel: u8,
    datarate: Datarate,
    address: [u8; 5],
    ack_enabled: bool,
    arc: u8,
    inline: Option<InlineMode>,
    pending_in: VecDeque<Vec<u8>>,
    air: Air,
    log: Vec<UsbOp>,
    on_air: Vec<AirPacket>,
    unplugged: bool,
    stall_requests: Vec<u8>,
    fail_next_bulk: Option<UsbError>,
    recording: bool,
}

/// The fake dongle (cheap to clone: clones share one state, so a test keeps a clone to
/// inspect the log while the transport owns the other).
#[derive(Clone)]
pub struct FakeDongle {
    state: Arc<Mutex<State>>,
}

impl FakeDongle {
    /// A dongle of `kind` whose air side acks every packet with an empty payload.
    pub fn new(kind: FakeKind) -> FakeDongle {
        FakeDongle::with_air(kind, |_| AirReply::ack(&[]))
    }

    /// A dongle of `kind` whose air side is `air`.
    pub fn with_air<F>(kind: FakeKind, air: F) -> FakeDongle
    where
        F: FnMut(&AirPacket) -> AirReply + Send + 'static,
    {
        FakeDongle {
            state: Arc::new(Mutex::new(State {
                kind,
                serial: "FAKE000001".to_string(),
                channel: 2,
                datarate: Datarate::Dr2M,
                address: [0xE7; 5],
                ack_enabled: true,
                arc: 3,
                inline: None,
                pending_in: VecDeque::new(),
                air: Box::new(air),
                log: Vec::new(),
                on_air: Vec::new(),
                unplugged: false,
                stall_requests: Vec::new(),
                fail_next_bulk: None,
                recording: true,
            })),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State> {
        // A test that panicked while holding the lock leaves valid data behind.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Replace the air side.
    pub fn set_air<F>(&self, air: F)
    where
        F: FnMut(&AirPacket) -> AirReply + Send + 'static,
    {
        self.lock().air = Box::new(air);
    }

    /// Every USB operation so far.
    pub fn log(&self) -> Vec<UsbOp> {
        self.lock().log.clone()
    }

    /// Only the control OUT requests so far, as `(request, value, data)`.
    pub fn control_requests(&self) -> Vec<(u8, u16, Vec<u8>)> {
        self.lock()
            .log
            .iter()
            .filter_map(|op| match op {
                UsbOp::ControlOut {
                    request,
                    value,
                    data,
                    ..
                } => Some((*request, *value, data.clone())),
                _ => None,
            })
            .collect()
    }

    /// Every packet put on air so far.
    pub fn on_air(&self) -> Vec<AirPacket> {
        self.lock().on_air.clone()
    }

    /// Forget the log and the air history.
    pub fn clear_log(&self) {
        let mut s = self.lock();
        s.log.clear();
        s.on_air.clear();
    }

    /// Stop recording the USB log and the air history (benches: memory stays flat).
    pub fn stop_recording(&self) {
        let mut s = self.lock();
        s.recording = false;
        s.log.clear();
        s.on_air.clear();
    }

    /// Unplug: every later transfer fails with [`UsbError::Disconnected`].
    pub fn unplug(&self) {
        self.lock().unplugged = true;
    }

    /// Make control request `request` STALL (as old firmware does for unknown requests).
    pub fn stall_request(&self, request: u8) {
        self.lock().stall_requests.push(request);
    }

    /// The next bulk transfer fails with `error`.
    pub fn fail_next_bulk(&self, error: UsbError) {
        self.lock().fail_next_bulk = Some(error);
    }

    /// The inline mode the fake is in now.
    pub fn inline_mode(&self) -> Option<InlineMode> {
        self.lock().inline
    }

    /// Put a stale answer in the IN endpoint (left over from a previous session).
    pub fn queue_stale_in(&self, bytes: &[u8]) {
        self.lock().pending_in.push_back(bytes.to_vec());
    }
}

impl State {
    fn record(&mut self, op: UsbOp) {
        if self.recording {
            self.log.push(op);
        }
    }

    fn supports_inline(&self, mode: u16) -> bool {
        match self.kind {
            FakeKind::CrazyradioPa => false,
            FakeKind::Crazyradio2 { bcd } => match mode {
                0 => true,
                1 => bcd >= 0x0501,
                2 => bcd >= 0x0503,
                _ => false,
            },
        }
    }

    fn transmit(&mut self, packet: AirPacket) -> AirReply {
        let reply = (self.air)(&packet);
        if self.recording {
            self.on_air.push(packet);
        }
        reply
    }

    fn legacy_out(&mut self, data: &[u8]) {
        let packets: Vec<Vec<u8>> = if !self.ack_enabled && data.len() > 32 {
            let half = data.len() / 2;
            vec![data[..half].to_vec(), data[half..2 * half].to_vec()]
        } else {
            vec![data.to_vec()]
        };
        for payload in packets {
            let packet = AirPacket {
                channel: self.channel,
                datarate: self.datarate,
                address: self.address,
                ack_enabled: self.ack_enabled,
                payload,
            };
            let reply = self.transmit(packet);
            if self.ack_enabled {
                let answer = match reply {
                    AirReply::NoAck => vec![0x00],
                    AirReply::Ack {
                        retries,
                        rssi_dbm,
                        payload,
                    } => {
                        let status = AckStatus {
                            acked: true,
                            power_detector: rssi_dbm > -64,
                            invalid_settings: false,
                            retries: retries.min(self.arc),
                        };
                        let mut a = vec![status.to_byte()];
                        a.extend_from_slice(&payload);
                        a
                    }
                };
                self.pending_in.push_back(answer);
            }
        }
    }

    fn inline_out(&mut self, mode: InlineMode, frame: &[u8]) -> Result<(), UsbError> {
        let (settings, payload) = parse_inline_out(frame)
            .map_err(|e| UsbError::Other(format!("fake dongle: bad inline frame: {e}")))?;
        let invalid = settings.datarate == Datarate::Dr250K || settings.channel > 100;
        let mut out = [0u8; 64];
        let (status, rssi, ack_payload) = if invalid {
            let status = AckStatus {
                invalid_settings: true,
                ..AckStatus::default()
            };
            (status, 0, Vec::new())
        } else {
            let reply = self.transmit(AirPacket {
                channel: settings.channel,
                datarate: settings.datarate,
                address: settings.address,
                ack_enabled: settings.ack_enable,
                payload: payload.to_vec(),
            });
            match reply {
                AirReply::Ack {
                    retries,
                    rssi_dbm,
                    payload,
                } if settings.ack_enable => (
                    AckStatus {
                        acked: true,
                        power_detector: rssi_dbm > -64,
                        invalid_settings: false,
                        retries: retries.min(self.arc),
                    },
                    rssi_dbm,
                    payload,
                ),
                _ => (AckStatus::default(), 0, Vec::new()),
            }
        };
        let n = build_inline_answer(mode, status, rssi, &ack_payload, &mut out)
            .map_err(|e| UsbError::Other(format!("fake dongle: {e}")))?;
        self.pending_in.push_back(out[..n].to_vec());
        Ok(())
    }
}

impl UsbDongle for FakeDongle {
    fn info(&self) -> DongleInfo {
        let s = self.lock();
        DongleInfo {
            serial: s.serial.clone(),
            bcd_device: match s.kind {
                FakeKind::CrazyradioPa => 0x9955,
                FakeKind::Crazyradio2 { bcd } => bcd,
            },
        }
    }

    fn control_out(
        &mut self,
        req: u8,
        value: u16,
        index: u16,
        data: &[u8],
    ) -> Result<(), UsbError> {
        let mut s = self.lock();
        if s.unplugged {
            return Err(UsbError::Disconnected);
        }
        s.record(UsbOp::ControlOut {
            request: req,
            value,
            index,
            data: data.to_vec(),
        });
        if s.stall_requests.contains(&req) {
            return Err(UsbError::Stall);
        }
        match req {
            request::SET_RADIO_CHANNEL => {
                if value <= 125 {
                    s.channel = value as u8;
                }
                s.inline = None;
            }
            request::SET_RADIO_ADDRESS => {
                let addr: [u8; 5] = data.try_into().map_err(|_| UsbError::Stall)?;
                s.address = addr;
                s.inline = None;
            }
            request::SET_DATA_RATE => {
                s.datarate = Datarate::from_code(value as u8).ok_or(UsbError::Stall)?;
                s.inline = None;
            }
            request::ACK_ENABLE => {
                s.ack_enabled = value != 0;
                s.inline = None;
            }
            request::SET_RADIO_ARC => s.arc = (value as u8).min(15),
            request::SET_RADIO_POWER | request::SET_RADIO_ARD | request::SET_CONT_CARRIER => {}
            request::SET_INLINE_MODE => {
                if !s.supports_inline(value) {
                    return Err(UsbError::Stall);
                }
                s.inline = match value {
                    1 => Some(InlineMode::Plain),
                    2 => Some(InlineMode::WithRssi),
                    _ => None,
                };
            }
            request::SET_PACKET_LOSS_SIMULATION => {
                if s.kind == FakeKind::CrazyradioPa {
                    return Err(UsbError::Stall);
                }
            }
            _ => return Err(UsbError::Stall),
        }
        Ok(())
    }

    fn control_in(
        &mut self,
        req: u8,
        _value: u16,
        _index: u16,
        _buf: &mut [u8],
    ) -> Result<usize, UsbError> {
        let mut s = self.lock();
        if s.unplugged {
            return Err(UsbError::Disconnected);
        }
        s.record(UsbOp::ControlIn { request: req });
        Err(UsbError::Stall)
    }

    fn bulk_out(&mut self, data: &[u8]) -> Result<(), UsbError> {
        let mut s = self.lock();
        if s.unplugged {
            return Err(UsbError::Disconnected);
        }
        if let Some(e) = s.fail_next_bulk.take() {
            return Err(e);
        }
        if s.recording {
            s.log.push(UsbOp::BulkOut(data.to_vec()));
        }
        if data.len() > 64 {
            return Err(UsbError::Other("bulk OUT over 64 bytes".into()));
        }
        match s.inline {
            Some(mode) => s.inline_out(mode, data),
            None => {
                s.legacy_out(data);
                Ok(())
            }
        }
    }

    fn bulk_in(&mut self, buf: &mut [u8]) -> Result<usize, UsbError> {
        let mut s = self.lock();
        if s.unplugged {
            return Err(UsbError::Disconnected);
        }
        if let Some(e) = s.fail_next_bulk.take() {
            return Err(e);
        }
        let Some(answer) = s.pending_in.pop_front() else {
            return Err(UsbError::Timeout);
        };
        if s.recording {
            s.log.push(UsbOp::BulkIn(answer.clone()));
        }
        let n = answer.len().min(buf.len());
        buf[..n].copy_from_slice(&answer[..n]);
        Ok(n)
    }
}
