//! `flockd scan`: list the Crazyradio dongles and the Crazyflies that answer.
//!
//! For every dongle (or the ones `--dongle` names) it prints one line — index, serial,
//! firmware, model, USB protocol (inline mode with or without RSSI, or legacy) — then
//! pings every address on every channel and data rate asked for with a null packet
//! (`FF`) and prints a `radio://` URI for each one that acks, ready for a `flockd fly`
//! config. Exit status: 0 when at least one Crazyflie answered, 1 when no dongle is
//! present or none answered (one line on stderr says which), 2 for bad arguments.

use std::process::ExitCode;
use std::time::Duration;

use firmware_protocol::link::uri::parse_address;
use firmware_protocol::link::{Datarate, DongleSelector, RadioUri};

use super::CliResult;
#[cfg(feature = "radio")]
use crate::transport::crazyradio::rusb_dongle::{list_dongles, RusbDongle};
#[cfg(feature = "radio")]
use crate::transport::crazyradio::{CrazyradioConfig, UsbError};
use crate::transport::crazyradio::{CrazyradioTransport, DongleInfo, UsbDongle, UsbProtocol};
use crate::transport::{Destination, RadioAddress, SendOutcome, Transport, TransportError};

#[derive(Debug, clap::Args)]
pub struct ScanArgs {
    /// Channels to scan: a list and/or ranges, e.g. `80`, `20,40,80`, `0-125`.
    #[arg(long, default_value = "0-125")]
    pub channels: String,
    /// Data rates to scan (comma separated): 250K, 1M, 2M.
    #[arg(long, default_value = "2M")]
    pub datarates: String,
    /// Addresses to ping (hex, comma separated, cflib padding), e.g. `E7E7E7E701,E7E7E7E702`.
    #[arg(long, default_value = "E7E7E7E7E7")]
    pub addresses: String,
    /// Only these dongles (index or serial, comma separated). Default: all.
    #[arg(long)]
    pub dongle: Option<String>,
}

/// What to ping.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScanPlan {
    pub channels: Vec<u8>,
    pub datarates: Vec<Datarate>,
    pub addresses: Vec<[u8; 5]>,
}

/// Parse `80`, `20,40`, `0-125` (inclusive ranges) into a sorted, de-duplicated list.
pub fn parse_channels(text: &str) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let parse = |s: &str| -> Result<u8, String> {
            match s.trim().parse::<u8>() {
                Ok(c) if c <= 125 => Ok(c),
                _ => Err(format!("--channels: `{s}` is not a channel 0..=125")),
            }
        };
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (parse(a)?, parse(b)?);
                if a > b {
                    return Err(format!("--channels: range `{part}` runs backwards"));
                }
                out.extend(a..=b);
            }
            None => out.push(parse(part)?),
        }
    }
    if out.is_empty() {
        return Err("--channels: no channel given".into());
    }
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

fn parse_datarates(text: &str) -> Result<Vec<Datarate>, String> {
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        out.push(match part {
            "250K" => Datarate::Dr250K,
            "1M" => Datarate::Dr1M,
            "2M" => Datarate::Dr2M,
            other => return Err(format!("--datarates: `{other}` is not 250K, 1M or 2M")),
        });
    }
    if out.is_empty() {
        return Err("--datarates: no data rate given".into());
    }
    Ok(out)
}

fn parse_addresses(text: &str) -> Result<Vec<[u8; 5]>, String> {
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        out.push(parse_address(part).map_err(|e| format!("--addresses: {e}"))?);
    }
    if out.is_empty() {
        return Err("--addresses: no address given".into());
    }
    Ok(out)
}

impl ScanPlan {
    pub fn from_args(args: &ScanArgs) -> Result<ScanPlan, String> {
        Ok(ScanPlan {
            channels: parse_channels(&args.channels)?,
            datarates: parse_datarates(&args.datarates)?,
            addresses: parse_addresses(&args.addresses)?,
        })
    }
}

/// One line describing a dongle.
pub fn describe_dongle(index: u32, info: &DongleInfo, protocol: Option<UsbProtocol>) -> String {
    let model = if info.is_crazyradio_pa() {
        "Crazyradio PA"
    } else {
        "Crazyradio 2.0"
    };
    let serial = if info.serial.is_empty() {
        "?"
    } else {
        &info.serial
    };
    let proto = match protocol {
        Some(UsbProtocol::Inline(firmware_protocol::link::InlineMode::WithRssi)) => {
            "inline mode with RSSI"
        }
        Some(UsbProtocol::Inline(_)) => "inline mode",
        Some(UsbProtocol::Legacy) => "legacy protocol (no inline mode)",
        None => "not opened",
    };
    format!(
        "radio://{index}  serial {serial}  firmware {}  {model}  {proto}",
        info.version_string()
    )
}

/// Ping every (data rate, channel, address) of `plan` on one open dongle; returns the URIs
/// of the Crazyflies that acked, in scan order.
pub fn scan_dongle<D: UsbDongle>(
    transport: &mut CrazyradioTransport<D>,
    dongle: &DongleSelector,
    plan: &ScanPlan,
) -> Result<Vec<RadioUri>, TransportError> {
    let mut found = Vec::new();
    for &datarate in &plan.datarates {
        for &channel in &plan.channels {
            transport.retune(channel, datarate)?;
            for &address in &plan.addresses {
                let outcome = transport.send(
                    Duration::ZERO,
                    Destination::Unicast(RadioAddress(address)),
                    &firmware_protocol::link::NULL_PACKET,
                );
                match outcome {
                    Ok(SendOutcome::Acked(_)) => found.push(RadioUri {
                        dongle: dongle.clone(),
                        channel,
                        datarate,
                        address,
                        rate_limit: None,
                        safelink: true,
                    }),
                    Ok(_) => {}
                    // A CR 2.0 refuses 250K and channels above 100: skip them, not abort.
                    Err(TransportError::Device { detail, .. }) if detail.contains("refused") => {
                        break
                    }
                    Err(e) => return Err(e),
                }
            }
        }
    }
    Ok(found)
}

#[cfg(feature = "radio")]
fn selected(index: u32, serial: &str, filter: &Option<String>) -> bool {
    let Some(filter) = filter else { return true };
    filter
        .split(',')
        .map(str::trim)
        .any(|f| f == index.to_string() || (!serial.is_empty() && f.eq_ignore_ascii_case(serial)))
}

#[cfg(not(feature = "radio"))]
pub fn run(_args: ScanArgs) -> CliResult {
    eprintln!(
        "flockd scan: this flockd is built without the `radio` feature (Crazyradio over USB)"
    );
    Ok(ExitCode::from(1))
}

#[cfg(feature = "radio")]
pub fn run(args: ScanArgs) -> CliResult {
    let plan = match ScanPlan::from_args(&args) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("flockd scan: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    let dongles = match list_dongles() {
        Ok(d) => d,
        Err(e) => {
            eprintln!("flockd scan: cannot look for a Crazyradio (USB id 1915:7777): {e}");
            return Ok(ExitCode::from(1));
        }
    };
    if dongles.is_empty() {
        eprintln!("flockd scan: no Crazyradio found (plugged in? USB id 1915:7777; see the README's hardware section)");
        return Ok(ExitCode::from(1));
    }
    let mut answered = 0usize;
    for listing in dongles {
        if !selected(listing.index, &listing.info.serial, &args.dongle) {
            continue;
        }
        if let Some(e) = &listing.open_error {
            let hint = if *e == UsbError::PermissionDenied {
                " (install scripts/99-crazyradio.rules, then replug)"
            } else {
                ""
            };
            println!(
                "{}  cannot open: {e}{hint}",
                describe_dongle(listing.index, &listing.info, None)
            );
            continue;
        }
        let selector = DongleSelector::Index(listing.index);
        let opened = RusbDongle::open(&selector)
            .map_err(|e| e.to_string())
            .and_then(|d| {
                CrazyradioTransport::open(
                    d,
                    &format!("radio://{}", listing.index),
                    CrazyradioConfig {
                        safelink: false,
                        ..CrazyradioConfig::default()
                    },
                )
                .map_err(|e| e.to_string())
            });
        let mut transport = match opened {
            Ok(t) => t,
            Err(e) => {
                println!(
                    "{}  cannot open: {e}",
                    describe_dongle(listing.index, &listing.info, None)
                );
                continue;
            }
        };
        println!(
            "{}",
            describe_dongle(listing.index, transport.info(), Some(transport.protocol()))
        );
        match scan_dongle(&mut transport, &selector, &plan) {
            Ok(found) => {
                for uri in &found {
                    println!("  {uri}");
                }
                answered += found.len();
            }
            Err(e) => println!("  scan stopped: {e}"),
        }
    }
    if answered == 0 {
        eprintln!(
            "flockd scan: no Crazyflie answered on the channels, data rates and addresses scanned"
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
