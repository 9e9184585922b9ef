//! The real [`UsbDongle`]: a Crazyradio through libusb (`rusb`, the library the
//! `crazyradio` crate is built on).
//!
//! flockd drives the USB requests itself rather than through `crazyradio::Crazyradio`,
//! because that type hides the control and bulk transfers the [`UsbDongle`] seam needs
//! (and runs its own reset sequence). Device ids, endpoints and the version rule are the
//! ones `crazyradio` 0.7 uses: VID:PID 1915:7777, configuration 1, interface 0, EP 0x01
//! OUT / 0x81 IN, firmware ≥ 0.5.
//!
//! Every transfer has a timeout (bulk 250 ms — a radio exchange with ARC 15 and the longest
//! ARD takes under 70 ms — control 1 s), so nothing here can hang.
//!
//! Nothing here panics: every lookup runs in a libusb context flockd creates and owns
//! ([`usb_context`], fallible), never rusb's global context, whose lazy creation panics
//! when libusb cannot start (no USB subsystem, as in many containers and VMs). Such a
//! machine gets [`UsbError::Unavailable`] naming the cause.

use std::time::Duration;

use firmware_protocol::link::{DongleSelector, RadioUri};
use rusb::UsbContext;

use super::usb::{DongleInfo, UsbDongle, UsbError, PRODUCT_ID, VENDOR_ID, VENDOR_IN, VENDOR_OUT};
use super::{usb_error, CrazyradioConfig, CrazyradioTransport};
use crate::transport::TransportError;

const BULK_OUT_ENDPOINT: u8 = 0x01;
const BULK_IN_ENDPOINT: u8 = 0x81;
const BULK_TIMEOUT: Duration = Duration::from_millis(250);
const DRAIN_TIMEOUT: Duration = Duration::from_millis(1);
const CONTROL_TIMEOUT: Duration = Duration::from_secs(1);

fn map_error(error: rusb::Error) -> UsbError {
    match error {
        rusb::Error::Pipe => UsbError::Stall,
        rusb::Error::Timeout => UsbError::Timeout,
        rusb::Error::NoDevice => UsbError::Disconnected,
        rusb::Error::Access => UsbError::PermissionDenied,
        rusb::Error::Busy => UsbError::Busy,
        rusb::Error::NotFound => UsbError::NotFound,
        other => UsbError::Other(format!("USB error: {other}")),
    }
}

fn bcd_of(version: rusb::Version) -> u16 {
    let major = version.major() as u16;
    ((major / 10) << 12)
        | ((major % 10) << 8)
        | ((version.minor() as u16) << 4)
        | version.sub_minor() as u16
}

/// One Crazyradio found on the bus.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DongleListing {
    /// Index for `radio://<index>/…` (enumeration order, as cflib and crazyradio count).
    pub index: u32,
    pub info: DongleInfo,
    /// Why the device could not be opened to read its serial, if so.
    pub open_error: Option<UsbError>,
}

/// Where Linux's libusb looks for USB devices.
const USBFS: &str = "/dev/bus/usb";

/// A fresh libusb context owned by the caller (dropping it, and every device and handle
/// taken from it, ends the libusb session).
pub fn usb_context() -> Result<rusb::Context, UsbError> {
    rusb::Context::new().map_err(|e| usb_unavailable(&e))
}

/// What a failed libusb start becomes: the cause, with the likely reason when this Linux
/// machine has no USB bus at all.
pub fn usb_unavailable(libusb_error: &dyn std::fmt::Display) -> UsbError {
    let mut cause = format!("libusb cannot start ({libusb_error})");
    if cfg!(target_os = "linux") && !std::path::Path::new(USBFS).exists() {
        cause.push_str(&format!(
            "; {USBFS} is missing: no USB subsystem here (a container or VM without USB?)"
        ));
    }
    UsbError::Unavailable(cause)
}

fn crazyradios(context: &rusb::Context) -> Result<Vec<rusb::Device<rusb::Context>>, UsbError> {
    let devices = context.devices().map_err(map_error)?;
    let mut found = Vec::new();
    for device in devices.iter() {
        let Ok(desc) = device.device_descriptor() else {
            continue;
        };
        if desc.vendor_id() == VENDOR_ID && desc.product_id() == PRODUCT_ID {
            found.push(device);
        }
    }
    Ok(found)
}

fn read_serial(
    handle: &rusb::DeviceHandle<rusb::Context>,
    desc: &rusb::DeviceDescriptor,
) -> String {
    handle
        .read_serial_number_string_ascii(desc)
        .unwrap_or_default()
}

/// Every Crazyradio on the bus (empty when none; `Err` only when libusb itself fails,
/// [`UsbError::Unavailable`] when it cannot start at all).
pub fn list_dongles() -> Result<Vec<DongleListing>, UsbError> {
    let context = usb_context()?;
    let mut out = Vec::new();
    for (index, device) in crazyradios(&context)?.into_iter().enumerate() {
        let Ok(desc) = device.device_descriptor() else {
            continue;
        };
        let bcd_device = bcd_of(desc.device_version());
        let (serial, open_error) = match device.open() {
            Ok(handle) => (read_serial(&handle, &desc), None),
            Err(e) => (String::new(), Some(map_error(e))),
        };
        out.push(DongleListing {
            index: index as u32,
            info: DongleInfo { serial, bcd_device },
            open_error,
        });
    }
    Ok(out)
}

/// A claimed Crazyradio (its handle keeps its own libusb context alive).
pub struct RusbDongle {
    handle: rusb::DeviceHandle<rusb::Context>,
    info: DongleInfo,
}

impl RusbDongle {
    /// Open and claim the dongle `selector` names.
    pub fn open(selector: &DongleSelector) -> Result<RusbDongle, UsbError> {
        let devices = crazyradios(&usb_context()?)?;
        let mut chosen = None;
        for (index, device) in devices.into_iter().enumerate() {
            let desc = device.device_descriptor().map_err(map_error)?;
            match selector {
                DongleSelector::Index(i) if *i as usize == index => {
                    chosen = Some((device, desc));
                    break;
                }
                DongleSelector::Serial(s) => {
                    let Ok(handle) = device.open() else { continue };
                    if read_serial(&handle, &desc).eq_ignore_ascii_case(s) {
                        chosen = Some((device, desc));
                        break;
                    }
                }
                _ => {}
            }
        }
        let (device, desc) = chosen.ok_or(UsbError::NotFound)?;
        let handle = device.open().map_err(map_error)?;
        // Linux: a kernel driver never binds the Crazyradio, but be safe.
        let _ = handle.set_auto_detach_kernel_driver(true);
        if let Ok(config) = handle.active_configuration() {
            if config != 1 {
                handle.set_active_configuration(1).map_err(map_error)?;
            }
        }
        handle.claim_interface(0).map_err(map_error)?;
        let info = DongleInfo {
            serial: read_serial(&handle, &desc),
            bcd_device: bcd_of(desc.device_version()),
        };
        Ok(RusbDongle { handle, info })
    }
}

impl UsbDongle for RusbDongle {
    fn info(&self) -> DongleInfo {
        self.info.clone()
    }

    fn control_out(
        &mut self,
        request: u8,
        value: u16,
        index: u16,
        data: &[u8],
    ) -> Result<(), UsbError> {
        self.handle
            .write_control(VENDOR_OUT, request, value, index, data, CONTROL_TIMEOUT)
            .map(|_| ())
            .map_err(map_error)
    }

    fn control_in(
        &mut self,
        request: u8,
        value: u16,
        index: u16,
        buf: &mut [u8],
    ) -> Result<usize, UsbError> {
        self.handle
            .read_control(VENDOR_IN, request, value, index, buf, CONTROL_TIMEOUT)
            .map_err(map_error)
    }

    fn bulk_out(&mut self, data: &[u8]) -> Result<(), UsbError> {
        let n = self
            .handle
            .write_bulk(BULK_OUT_ENDPOINT, data, BULK_TIMEOUT)
            .map_err(map_error)?;
        if n != data.len() {
            return Err(UsbError::Other(format!(
                "bulk OUT wrote {n} of {} bytes",
                data.len()
            )));
        }
        Ok(())
    }

    fn bulk_in(&mut self, buf: &mut [u8]) -> Result<usize, UsbError> {
        self.handle
            .read_bulk(BULK_IN_ENDPOINT, buf, BULK_TIMEOUT)
            .map_err(map_error)
    }

    fn bulk_in_drain(&mut self, buf: &mut [u8]) -> Result<usize, UsbError> {
        self.handle
            .read_bulk(BULK_IN_ENDPOINT, buf, DRAIN_TIMEOUT)
            .map_err(map_error)
    }
}

/// Open the dongle of a `radio://` URI with the URI's settings; the transport is named
/// `radio://<dongle>/<channel>/<datarate>`.
pub fn open_radio(uri: &RadioUri) -> Result<CrazyradioTransport<RusbDongle>, TransportError> {
    open_radio_with(uri, CrazyradioConfig::from_uri(uri))
}

/// As [`open_radio`], with explicit settings.
pub fn open_radio_with(
    uri: &RadioUri,
    config: CrazyradioConfig,
) -> Result<CrazyradioTransport<RusbDongle>, TransportError> {
    let name = format!(
        "radio://{}/{}/{}",
        uri.dongle,
        config.channel,
        config.datarate.as_str()
    );
    let dongle = RusbDongle::open(&uri.dongle).map_err(|e| match e {
        UsbError::NotFound => TransportError::NotFound {
            what: format!("{name}: Crazyradio {}", uri.dongle),
        },
        other => usb_error(&name, other),
    })?;
    CrazyradioTransport::open(dongle, &name, config)
}
