//! Crazyflie CRTP wire format and link-layer state machines.
//!
//! Pure: no I/O, no clock, no global state, no threads. Time arrives as a `Duration`
//! argument and bytes as slices; the crate is `no_std` + `alloc` without the default `std`
//! feature. Bad input is an error naming what and where, never a panic.
//!
//! # Layout
//!
//! * [`wire`]: the packets. [`wire::Uplink`] and [`wire::Downlink`] are generated from one
//!   table per direction (module [`wire::kind`]) together with their kind vocabulary
//!   ([`wire::UplinkKind`], [`wire::DownlinkKind`]) and, with the `serde` feature, their
//!   JSON form (`wire::json`). One module per CRTP port holds the payload structs and
//!   their byte layout ([`wire::setpoint`], [`wire::localization`], [`wire::supervisor`],
//!   [`wire::hl_commander`], [`wire::param`], [`wire::log`], …); [`wire::quaternion`]
//!   holds the firmware's quaternion compression and [`wire::error`] the error types.
//! * [`link`]: everything between packets and the bytes on a Crazyradio or a UART:
//!   [`link::safelink`] sequence bits, [`link::crazyradio`] status bytes and inline frames,
//!   [`link::syslink`] UART framing, [`link::health`] link quality and loss, [`link::uri`]
//!   typed link URIs.
//!
//! Features: `std` (default) adds `std::error::Error` impls; `serde` adds the JSON form.
//!
//! # The typed API
//!
//! [`wire::Uplink`] is everything the host sends, [`wire::Downlink`] everything a drone
//! answers. Both work on **radio bytes** (the CRTP header byte followed by at most 30
//! payload bytes) and use SI units: metres, m/s, m/s², radians, rad/s, seconds, and
//! quaternions `[x, y, z, w]` — also where the wire carries degrees or fixed point.
//!
//! ```
//! use firmware_protocol::wire::{FullState, Uplink, Downlink, ParseError};
//!
//! // Station side: a full-state setpoint (round to nearest, saturate to i16 on the wire).
//! let setpoint = Uplink::FullState(FullState {
//!     position: [0.0, 0.0, 1.0],
//!     ..FullState::default()
//! });
//! let mut buf = [0u8; firmware_protocol::wire::MAX_PACKET];
//! let n = setpoint.emit(&mut buf).unwrap();
//! assert_eq!(&buf[..2], &[0x7C, 0x06]); // port 7 channel 0, type 6
//! assert_eq!(n, 30);
//!
//! // Simulator side: decode what arrived.
//! match Uplink::parse(&buf[..n]).unwrap() {
//!     Uplink::FullState(fs) => assert_eq!(fs.position, [0.0, 0.0, 1.0]),
//!     other => panic!("unexpected {}", other.kind()),
//! }
//!
//! // Answers: the supervisor's arm answer `[0x81, success, is_armed]` on 9:1.
//! let answer = Downlink::parse(&[0x9D, 0x81, 0x01, 0x01]).unwrap();
//! assert_eq!(answer.kind(), "arm_answer");
//!
//! // Bad input is an error naming the radio-byte offset, never a panic.
//! let err = Uplink::parse(&[0x7C, 0x06, 0x00]).unwrap_err();
//! assert!(matches!(err, ParseError::Truncated { offset: 3, .. }));
//! ```
//!
//! Headers are built as cflib builds them, `(port << 4) | 0x0C | channel`; the link layer
//! rewrites bits 3–2 for safelink, and parsing ignores them. For byte-exact comparisons
//! with cflib use [`wire::FullStateWire::from_si_f64`] with
//! [`wire::Quantization::CflibCompatible`].
//!
//! # Firmware rules callers depend on
//!
//! * Setpoint streams (port 7) must be refreshed: 500 ms without one levels the drone out,
//!   2000 ms locks it until reboot. Streaming stops the high-level commander; hand back
//!   with notify-setpoint-stop followed immediately by an HL command.
//! * Emergency stop (port 9 cmd 3) latches until reboot; the e-stop watchdog, once fed,
//!   must be fed at least every 1000 ms.
//! * Packed poses/positions are broadcasts: each drone picks the item whose id equals the
//!   low byte of its radio address.
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

extern crate alloc;

/// The README's example, compiled and run as a doctest.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctest;

pub mod link;
pub mod wire;
