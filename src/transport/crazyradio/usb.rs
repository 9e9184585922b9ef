//! The USB seam of the Crazyradio transport: vendor control requests and the two bulk
//! endpoints, nothing else.
//!
//! Request numbers and meanings are those of the Crazyradio PA and 2.0 firmwares
//! (Bitcraze's crazyradio-firmware and crazyradio2-firmware; cflib's `drivers/crazyradio.py`
//! sends the same numbers). Everything above this trait (open sequence, inline or legacy framing,
//! safelink, link loss) is transport logic and is tested against [`super::fake`].

use std::fmt;

/// USB vendor request numbers (`bRequest`).
pub mod request {
    pub const SET_RADIO_CHANNEL: u8 = 0x01;
    pub const SET_RADIO_ADDRESS: u8 = 0x02;
    pub const SET_DATA_RATE: u8 = 0x03;
    pub const SET_RADIO_POWER: u8 = 0x04;
    pub const SET_RADIO_ARD: u8 = 0x05;
    pub const SET_RADIO_ARC: u8 = 0x06;
    pub const ACK_ENABLE: u8 = 0x10;
    pub const SET_CONT_CARRIER: u8 = 0x20;
    pub const SET_INLINE_MODE: u8 = 0x23;
    pub const SET_PACKET_LOSS_SIMULATION: u8 = 0x30;
}

/// `bmRequestType` of host-to-device vendor requests.
pub const VENDOR_OUT: u8 = 0x40;
/// `bmRequestType` of device-to-host vendor requests.
pub const VENDOR_IN: u8 = 0xC0;
/// Crazyradio (PA, and 2.0 with the legacy protocol) USB ids.
pub const VENDOR_ID: u16 = 0x1915;
pub const PRODUCT_ID: u16 = 0x7777;
/// Largest bulk transfer either endpoint carries.
pub const MAX_BULK: usize = 64;

/// What the dongle reports about itself.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DongleInfo {
    /// USB serial string (empty when unreadable).
    pub serial: String,
    /// `bcdDevice`: `0x9955` for the PA's official firmware, `0x0504` for CR 2.0 5.4.
    pub bcd_device: u16,
}

impl DongleInfo {
    /// Firmware version as `major.minor` from the BCD (`99.55`, `5.4`).
    pub fn version_string(&self) -> String {
        let major = (self.bcd_device >> 8) as u8;
        let minor = (self.bcd_device & 0xFF) as u8;
        let bcd = |b: u8| (b >> 4) * 10 + (b & 0x0F);
        format!("{}.{}", bcd(major), bcd(minor))
    }

    /// crazyradio-rs refuses dongles below 0.5 (BCD 0x0050); so does flockd.
    pub fn is_supported(&self) -> bool {
        self.bcd_device >= 0x0050
    }

    /// A Crazyradio PA (nRF24LU1+) has BCD 0x99xx; a Crazyradio 2.0 reports its version.
    pub fn is_crazyradio_pa(&self) -> bool {
        self.bcd_device >> 8 == 0x99
    }
}

/// USB failures, classified the way a user needs to hear about them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum UsbError {
    /// The request is not implemented by this firmware (endpoint STALL).
    Stall,
    /// No answer within the transfer timeout.
    Timeout,
    /// The device went away (unplugged).
    Disconnected,
    /// The OS refused access (udev rule missing).
    PermissionDenied,
    /// Another process has claimed the device.
    Busy,
    /// No such device.
    NotFound,
    /// libusb cannot start on this machine (no USB subsystem, no access to it); the cause.
    Unavailable(String),
    /// Anything else, with libusb's wording.
    Other(String),
}

impl fmt::Display for UsbError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UsbError::Stall => f.write_str("request not supported by the dongle firmware"),
            UsbError::Timeout => f.write_str("USB transfer timed out"),
            UsbError::Disconnected => f.write_str("dongle disconnected"),
            UsbError::PermissionDenied => f.write_str("permission denied"),
            UsbError::Busy => f.write_str("device busy"),
            UsbError::NotFound => f.write_str("device not found"),
            UsbError::Unavailable(cause) => write!(f, "USB unavailable: {cause}"),
            UsbError::Other(s) => f.write_str(s),
        }
    }
}

impl std::error::Error for UsbError {}

/// One Crazyradio, at the level of USB transfers. Implementations bound every transfer by
/// a timeout and never panic.
pub trait UsbDongle: Send {
    /// What the dongle says about itself.
    fn info(&self) -> DongleInfo;
    /// Vendor OUT control request (`bmRequestType` 0x40).
    fn control_out(
        &mut self,
        request: u8,
        value: u16,
        index: u16,
        data: &[u8],
    ) -> Result<(), UsbError>;
    /// Vendor IN control request (`bmRequestType` 0xC0); returns the bytes read.
    fn control_in(
        &mut self,
        request: u8,
        value: u16,
        index: u16,
        buf: &mut [u8],
    ) -> Result<usize, UsbError>;
    /// Bulk OUT on endpoint 0x01.
    fn bulk_out(&mut self, data: &[u8]) -> Result<(), UsbError>;
    /// Bulk IN on endpoint 0x81 with the normal timeout; returns the bytes read.
    fn bulk_in(&mut self, buf: &mut [u8]) -> Result<usize, UsbError>;
    /// Bulk IN with a very short timeout, to drain stale answers at open.
    fn bulk_in_drain(&mut self, buf: &mut [u8]) -> Result<usize, UsbError> {
        self.bulk_in(buf)
    }
}

impl<D: UsbDongle + ?Sized> UsbDongle for Box<D> {
    fn info(&self) -> DongleInfo {
        (**self).info()
    }
    fn control_out(
        &mut self,
        request: u8,
        value: u16,
        index: u16,
        data: &[u8],
    ) -> Result<(), UsbError> {
        (**self).control_out(request, value, index, data)
    }
    fn control_in(
        &mut self,
        request: u8,
        value: u16,
        index: u16,
        buf: &mut [u8],
    ) -> Result<usize, UsbError> {
        (**self).control_in(request, value, index, buf)
    }
    fn bulk_out(&mut self, data: &[u8]) -> Result<(), UsbError> {
        (**self).bulk_out(data)
    }
    fn bulk_in(&mut self, buf: &mut [u8]) -> Result<usize, UsbError> {
        (**self).bulk_in(buf)
    }
    fn bulk_in_drain(&mut self, buf: &mut [u8]) -> Result<usize, UsbError> {
        (**self).bulk_in_drain(buf)
    }
}
