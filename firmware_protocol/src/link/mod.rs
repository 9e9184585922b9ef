//! Link layer: everything between CRTP packets and the bytes a Crazyradio or UART carries.
//!
//! - [`uri`]: typed `radio://`, `serial://`, `sim://` URIs ([`LinkUri`]).
//! - [`safelink`]: the per-link up/down sequence bits as a pure state machine.
//! - [`crazyradio`]: the dongle's ack status byte, legacy answers, CR 2.0 inline frames.
//! - [`syslink`]: `BC CF type len data ck_a ck_b` framing for CRTP over UART, with an
//!   incremental decoder.
//! - [`health`]: per-link counters, cflib's link quality and link-loss timing.
//!
//! All of it is pure: no I/O, no clock (time arrives as `now: Duration`), no allocation on
//! the per-packet paths.
//!
//! ```
//! use firmware_protocol::link::{LinkUri, NULL_PACKET};
//! use firmware_protocol::wire::Uplink;
//!
//! let uri = LinkUri::parse("sim://0/E7E7E7E703").unwrap();
//! assert_eq!(uri.drone_id(), Some(3)); // the drone's id: the lowest address byte
//! assert_eq!(Uplink::parse(&NULL_PACKET).unwrap(), Uplink::Null);
//! ```

pub mod crazyradio;
pub mod health;
pub mod safelink;
pub mod syslink;
pub mod uri;

pub use crazyradio::{AckStatus, FrameError, InlineMode, InlineSettings, RadioAnswer};
pub use health::{LinkCounters, LinkHealth, DEFAULT_LINK_TIMEOUT};
pub use safelink::{Downlink, Safelink};
pub use syslink::{SyslinkDecoder, SyslinkError, SyslinkFrame, SyslinkType};
pub use uri::{Datarate, DongleSelector, LinkUri, RadioUri, SerialUri, SimUri, UdpUri, UriError};

/// The bare null packet: the canonical uplink poll (port 15, channel 3).
pub const NULL_PACKET: [u8; 1] = [0xFF];
/// The broadcast address every Crazyflie listens on, in dongle byte order.
pub const BROADCAST_ADDRESS: [u8; 5] = [0xFF, 0xE7, 0xE7, 0xE7, 0xE7];
