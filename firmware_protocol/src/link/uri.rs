//! Typed link URIs: `radio://`, `serial://`, `sim://` and `udp://`.
//!
//! Grammar (cflib's parser is the reference for `radio://`):
//!
//! ```text
//! radio://<dongle>[/<channel>[/<datarate>[/<address>]]][?rate_limit=<Hz>&safelink=<0|1>]
//!   dongle   = decimal index (< 10 digits) or the dongle's USB serial string
//!   channel  = 0..=125, default 2
//!   datarate = 250K | 1M | 2M, default 2M
//!   address  = 1..=10 hex digits, left-padded with zeros to 10 digits, default E7E7E7E7E7
//! serial://<port path or name>[?baud=<N>]         (default baud 115200)
//! sim://<radio index>/<address hex>                (address as for radio://)
//! udp://<host>:<port>                              (cflib's UDP driver; host as written,
//!                                                   an IPv6 address in brackets)
//! ```
//!
//! The five address bytes are taken in written order (most significant first); that is
//! the order `SET_RADIO_ADDRESS` sends them to the dongle. The firmware's "my id" (used by
//! packed localization packets) is the lowest address byte, i.e. the last two hex digits.
//!
//! `Display` writes the canonical form (every part explicit, address as 10 upper-case hex
//! digits, parameters only when set); `parse(display(uri)) == uri` for every value.
//!
//! ```
//! use firmware_protocol::link::{Datarate, LinkUri};
//!
//! let uri = LinkUri::parse("radio://0/80/2M/E7E7E7E701").unwrap();
//! let LinkUri::Radio(radio) = &uri else { unreachable!() };
//! assert_eq!((radio.channel, radio.datarate), (80, Datarate::Dr2M));
//! assert_eq!(uri.drone_id(), Some(0x01));
//! assert_eq!(LinkUri::parse(&uri.to_string()).unwrap(), uri);
//! assert!(LinkUri::parse("radio://0/126").is_err()); // channel above 125
//! ```

use alloc::string::{String, ToString};
use alloc::vec::Vec;
use core::fmt;
use core::str::FromStr;

/// The address every Crazyflie answers to unless reconfigured.
pub const DEFAULT_ADDRESS: [u8; 5] = [0xE7; 5];
/// cflib's default channel when the URI omits it.
pub const DEFAULT_CHANNEL: u8 = 2;
/// Highest channel a Crazyradio accepts (2400 + 125 MHz).
pub const MAX_CHANNEL: u8 = 125;
/// Default baud rate of `serial://` URIs.
pub const DEFAULT_BAUD: u32 = 115_200;

/// Radio data rate as sent in `SET_DATA_RATE` (0/1/2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Datarate {
    /// 250 kbit/s (not available on Crazyradio 2.0 inline mode).
    Dr250K = 0,
    /// 1 Mbit/s.
    Dr1M = 1,
    /// 2 Mbit/s (the Crazyflie default).
    Dr2M = 2,
}

impl Datarate {
    /// The `wValue` of `SET_DATA_RATE` and the inline-mode datarate bits.
    pub fn code(self) -> u8 {
        self as u8
    }
    /// Inverse of [`Datarate::code`].
    pub fn from_code(code: u8) -> Option<Datarate> {
        match code {
            0 => Some(Datarate::Dr250K),
            1 => Some(Datarate::Dr1M),
            2 => Some(Datarate::Dr2M),
            _ => None,
        }
    }
    /// The URI spelling (`250K`, `1M`, `2M`).
    pub fn as_str(self) -> &'static str {
        match self {
            Datarate::Dr250K => "250K",
            Datarate::Dr1M => "1M",
            Datarate::Dr2M => "2M",
        }
    }
}

/// Which Crazyradio a `radio://` URI names.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum DongleSelector {
    /// n-th Crazyradio in USB enumeration order.
    Index(u32),
    /// The dongle whose USB serial string is this.
    Serial(String),
}

impl fmt::Display for DongleSelector {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DongleSelector::Index(i) => write!(f, "{i}"),
            DongleSelector::Serial(s) => f.write_str(s),
        }
    }
}

/// A Crazyflie reached through a Crazyradio.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RadioUri {
    /// Which dongle to use.
    pub dongle: DongleSelector,
    /// Radio channel 0..=125.
    pub channel: u8,
    /// Radio data rate.
    pub datarate: Datarate,
    /// Address bytes in URI order (sent to the dongle in this order).
    pub address: [u8; 5],
    /// cflib's `rate_limit` (packets per second), if given.
    pub rate_limit: Option<u32>,
    /// Safelink on (default) or off (`safelink=0`, as crazyflie-link-cpp/-rs spell it).
    pub safelink: bool,
}

impl RadioUri {
    /// A URI with cflib's defaults for everything but the dongle index.
    pub fn new(dongle_index: u32, channel: u8, datarate: Datarate, address: [u8; 5]) -> Self {
        RadioUri {
            dongle: DongleSelector::Index(dongle_index),
            channel,
            datarate,
            address,
            rate_limit: None,
            safelink: true,
        }
    }
    /// Firmware "my id": the lowest address byte.
    pub fn drone_id(&self) -> u8 {
        self.address[4]
    }
}

/// A Crazyflie reached over a UART running syslink (firmware built with `UART2_LINK`).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct SerialUri {
    /// As written: a path (`/dev/ttyUSB0`) or a bare name (`ttyUSB0`).
    pub port: String,
    /// Baud rate.
    pub baud: u32,
}

impl SerialUri {
    /// The device path to open: bare names get `/dev/` in front.
    pub fn device_path(&self) -> String {
        if self.port.contains('/') {
            self.port.clone()
        } else {
            let mut p = String::from("/dev/");
            p.push_str(&self.port);
            p
        }
    }
}

/// A simulated Crazyflie on simulated radio `radio`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SimUri {
    /// Index of the simulated radio.
    pub radio: u32,
    /// Address bytes in URI order; the last is the drone's id.
    pub address: [u8; 5],
}

impl SimUri {
    /// Firmware "my id": the lowest address byte.
    pub fn drone_id(&self) -> u8 {
        self.address[4]
    }
}

/// A Crazyflie (or simulator) reached over UDP, one CRTP packet per datagram.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct UdpUri {
    /// Host name or address as written (`127.0.0.1`, `localhost`, `[::1]`).
    pub host: String,
    /// UDP port (cflib's simulators use 19850 and up).
    pub port: u16,
}

impl UdpUri {
    /// The `host:port` to resolve (brackets kept around IPv6 addresses).
    pub fn socket_address(&self) -> String {
        let mut s = self.host.clone();
        s.push(':');
        s.push_str(&self.port.to_string());
        s
    }
}

/// Any link flockd can open.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum LinkUri {
    /// `radio://…`: a Crazyflie through a Crazyradio.
    Radio(RadioUri),
    /// `serial://…`: a Crazyflie over a UART.
    Serial(SerialUri),
    /// `sim://…`: a simulated Crazyflie.
    Sim(SimUri),
    /// `udp://…`: a Crazyflie or simulator over UDP.
    Udp(UdpUri),
}

impl LinkUri {
    /// Parse a URI; see the module docs for the grammar.
    pub fn parse(text: &str) -> Result<LinkUri, UriError> {
        let (scheme, rest) = match text.find("://") {
            Some(i) => (&text[..i], &text[i + 3..]),
            None => return Err(UriError::MissingScheme),
        };
        match scheme {
            "radio" => parse_radio(rest).map(LinkUri::Radio),
            "serial" => parse_serial(rest).map(LinkUri::Serial),
            "sim" => parse_sim(rest).map(LinkUri::Sim),
            "udp" => parse_udp(rest).map(LinkUri::Udp),
            other => Err(UriError::UnknownScheme(other.to_string())),
        }
    }

    /// The 5-byte radio address (`None` for serial and UDP links, which have no address).
    pub fn address(&self) -> Option<[u8; 5]> {
        match self {
            LinkUri::Radio(r) => Some(r.address),
            LinkUri::Sim(s) => Some(s.address),
            LinkUri::Serial(_) | LinkUri::Udp(_) => None,
        }
    }

    /// Firmware "my id" (lowest address byte); `None` for serial and UDP links.
    pub fn drone_id(&self) -> Option<u8> {
        self.address().map(|a| a[4])
    }
}

impl FromStr for LinkUri {
    type Err = UriError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        LinkUri::parse(s)
    }
}

fn write_address(f: &mut fmt::Formatter<'_>, address: &[u8; 5]) -> fmt::Result {
    for b in address {
        write!(f, "{b:02X}")?;
    }
    Ok(())
}

impl fmt::Display for RadioUri {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "radio://{}/{}/{}/",
            self.dongle,
            self.channel,
            self.datarate.as_str()
        )?;
        write_address(f, &self.address)?;
        let mut sep = '?';
        if let Some(rate) = self.rate_limit {
            write!(f, "{sep}rate_limit={rate}")?;
            sep = '&';
        }
        if !self.safelink {
            write!(f, "{sep}safelink=0")?;
        }
        Ok(())
    }
}

impl fmt::Display for SerialUri {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "serial://{}", self.port)?;
        if self.baud != DEFAULT_BAUD {
            write!(f, "?baud={}", self.baud)?;
        }
        Ok(())
    }
}

impl fmt::Display for SimUri {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "sim://{}/", self.radio)?;
        write_address(f, &self.address)
    }
}

impl fmt::Display for UdpUri {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "udp://{}:{}", self.host, self.port)
    }
}

impl fmt::Display for LinkUri {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LinkUri::Radio(r) => r.fmt(f),
            LinkUri::Serial(s) => s.fmt(f),
            LinkUri::Sim(s) => s.fmt(f),
            LinkUri::Udp(u) => u.fmt(f),
        }
    }
}

/// What was wrong with a URI. Each variant names the part and quotes the offending text.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum UriError {
    /// No `scheme://` prefix.
    MissingScheme,
    /// Scheme other than radio, serial, sim, udp.
    UnknownScheme(String),
    /// A required part is empty or absent (`"dongle"`, `"port"`, `"radio"`, `"address"`,
    /// `"host"`).
    MissingPart(&'static str),
    /// The radio channel is not a number in 0..=125.
    BadChannel(String),
    /// The datarate is not 250K, 1M or 2M.
    BadDatarate(String),
    /// The address is not 1..=10 hex digits.
    BadAddress(String),
    /// The sim radio index is not a decimal number.
    BadRadioIndex(String),
    /// More path segments than the scheme has.
    TrailingSegments(String),
    /// A query parameter this scheme does not know.
    UnknownParam(String),
    /// A known query parameter with a bad value (`name`, `value`).
    BadParam(&'static str, String),
}

impl fmt::Display for UriError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UriError::MissingScheme => {
                f.write_str("URI has no scheme (expected radio://, serial://, sim:// or udp://)")
            }
            UriError::UnknownScheme(s) => write!(
                f,
                "unknown URI scheme `{s}` (expected radio, serial, sim or udp)"
            ),
            UriError::MissingPart(p) => write!(f, "URI has no {p}"),
            UriError::BadChannel(s) => write!(f, "bad radio channel `{s}` (expected 0..=125)"),
            UriError::BadDatarate(s) => {
                write!(f, "bad datarate `{s}` (expected 250K, 1M or 2M)")
            }
            UriError::BadAddress(s) => {
                write!(f, "bad radio address `{s}` (expected 1 to 10 hex digits)")
            }
            UriError::BadRadioIndex(s) => write!(f, "bad sim radio index `{s}`"),
            UriError::TrailingSegments(s) => write!(f, "unexpected extra URI path `{s}`"),
            UriError::UnknownParam(s) => write!(f, "unknown URI parameter `{s}`"),
            UriError::BadParam(name, value) => {
                write!(f, "bad value `{value}` for URI parameter `{name}`")
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for UriError {}

/// Split `path?query` and iterate the query's `name=value` pairs.
fn split_query(rest: &str) -> (&str, Option<&str>) {
    match rest.find('?') {
        Some(i) => (&rest[..i], Some(&rest[i + 1..])),
        None => (rest, None),
    }
}

fn query_pairs(query: &str) -> impl Iterator<Item = (&str, &str)> {
    query
        .split('&')
        .filter(|p| !p.is_empty())
        .map(|pair| match pair.find('=') {
            Some(i) => (&pair[..i], &pair[i + 1..]),
            None => (pair, ""),
        })
}

/// Parse 1..=10 hex digits, left-padded to 10, into 5 bytes in written order.
pub fn parse_address(text: &str) -> Result<[u8; 5], UriError> {
    let bad = || UriError::BadAddress(text.to_string());
    if text.is_empty() || text.len() > 10 || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(bad());
    }
    let value = u64::from_str_radix(text, 16).map_err(|_| bad())?;
    let be = value.to_be_bytes();
    let mut address = [0u8; 5];
    address.copy_from_slice(&be[3..8]);
    Ok(address)
}

fn parse_channel(text: &str) -> Result<u8, UriError> {
    let bad = || UriError::BadChannel(text.to_string());
    if text.is_empty() || text.len() > 3 || !text.bytes().all(|b| b.is_ascii_digit()) {
        return Err(bad());
    }
    let value: u16 = text.parse().map_err(|_| bad())?;
    if value > MAX_CHANNEL as u16 {
        return Err(bad());
    }
    Ok(value as u8)
}

fn parse_datarate(text: &str) -> Result<Datarate, UriError> {
    match text {
        "250K" => Ok(Datarate::Dr250K),
        "1M" => Ok(Datarate::Dr1M),
        "2M" => Ok(Datarate::Dr2M),
        other => Err(UriError::BadDatarate(other.to_string())),
    }
}

fn parse_radio(rest: &str) -> Result<RadioUri, UriError> {
    let (path, query) = split_query(rest);
    let mut segments = path.split('/');
    let dongle_text = segments.next().unwrap_or("");
    if dongle_text.is_empty() {
        return Err(UriError::MissingPart("dongle"));
    }
    // cflib: a short all-digit string is an index, anything else a USB serial.
    let dongle = if dongle_text.len() < 10 && dongle_text.bytes().all(|b| b.is_ascii_digit()) {
        DongleSelector::Index(
            dongle_text
                .parse()
                .map_err(|_| UriError::MissingPart("dongle"))?,
        )
    } else {
        DongleSelector::Serial(dongle_text.to_string())
    };
    let mut uri = RadioUri {
        dongle,
        channel: DEFAULT_CHANNEL,
        datarate: Datarate::Dr2M,
        address: DEFAULT_ADDRESS,
        rate_limit: None,
        safelink: true,
    };
    if let Some(ch) = segments.next() {
        uri.channel = parse_channel(ch)?;
    }
    if let Some(dr) = segments.next() {
        uri.datarate = parse_datarate(dr)?;
    }
    if let Some(addr) = segments.next() {
        uri.address = parse_address(addr)?;
    }
    let trailing: Vec<&str> = segments.collect();
    if !trailing.is_empty() {
        return Err(UriError::TrailingSegments(trailing.join("/")));
    }
    if let Some(query) = query {
        for (name, value) in query_pairs(query) {
            match name {
                "rate_limit" => {
                    uri.rate_limit = Some(
                        value
                            .parse()
                            .map_err(|_| UriError::BadParam("rate_limit", value.to_string()))?,
                    )
                }
                "safelink" => {
                    uri.safelink = match value {
                        "0" => false,
                        "1" => true,
                        _ => return Err(UriError::BadParam("safelink", value.to_string())),
                    }
                }
                other => return Err(UriError::UnknownParam(other.to_string())),
            }
        }
    }
    Ok(uri)
}

fn parse_serial(rest: &str) -> Result<SerialUri, UriError> {
    let (port, query) = split_query(rest);
    if port.is_empty() {
        return Err(UriError::MissingPart("port"));
    }
    let mut uri = SerialUri {
        port: port.to_string(),
        baud: DEFAULT_BAUD,
    };
    if let Some(query) = query {
        for (name, value) in query_pairs(query) {
            match name {
                "baud" => {
                    uri.baud = match value.parse::<u32>() {
                        Ok(b) if b > 0 => b,
                        _ => return Err(UriError::BadParam("baud", value.to_string())),
                    }
                }
                other => return Err(UriError::UnknownParam(other.to_string())),
            }
        }
    }
    Ok(uri)
}

fn parse_sim(rest: &str) -> Result<SimUri, UriError> {
    let (path, query) = split_query(rest);
    if let Some(q) = query {
        if let Some((name, _)) = query_pairs(q).next() {
            return Err(UriError::UnknownParam(name.to_string()));
        }
    }
    let mut segments = path.split('/');
    let radio_text = segments.next().unwrap_or("");
    if radio_text.is_empty() {
        return Err(UriError::MissingPart("radio"));
    }
    if radio_text.len() > 9 || !radio_text.bytes().all(|b| b.is_ascii_digit()) {
        return Err(UriError::BadRadioIndex(radio_text.to_string()));
    }
    let radio = radio_text
        .parse()
        .map_err(|_| UriError::BadRadioIndex(radio_text.to_string()))?;
    let address = match segments.next() {
        Some(a) if !a.is_empty() => parse_address(a)?,
        _ => return Err(UriError::MissingPart("address")),
    };
    let trailing: Vec<&str> = segments.collect();
    if !trailing.is_empty() {
        return Err(UriError::TrailingSegments(trailing.join("/")));
    }
    Ok(SimUri { radio, address })
}

fn parse_udp(rest: &str) -> Result<UdpUri, UriError> {
    let (authority, query) = split_query(rest);
    if let Some(q) = query {
        if let Some((name, _)) = query_pairs(q).next() {
            return Err(UriError::UnknownParam(name.to_string()));
        }
    }
    if let Some(i) = authority.find('/') {
        if !authority[i + 1..].is_empty() {
            return Err(UriError::TrailingSegments(authority[i + 1..].to_string()));
        }
    }
    let authority = authority.trim_end_matches('/');
    let (host, port_text) = match authority.rfind(':') {
        Some(i) => (&authority[..i], &authority[i + 1..]),
        None => (authority, ""),
    };
    let bracketed = host.starts_with('[') && host.ends_with(']') && host.len() > 2;
    if host.is_empty() {
        return Err(UriError::MissingPart("host"));
    }
    if host.contains(':') && !bracketed {
        // An IPv6 address needs brackets: udp://[::1]:19850.
        return Err(UriError::BadParam("host", host.to_string()));
    }
    if port_text.is_empty() {
        return Err(UriError::MissingPart("port"));
    }
    let port = match port_text.parse::<u16>() {
        Ok(p) if p > 0 && port_text.bytes().all(|b| b.is_ascii_digit()) => p,
        _ => return Err(UriError::BadParam("port", port_text.to_string())),
    };
    Ok(UdpUri {
        host: host.to_string(),
        port,
    })
}
