//! Drone and radio URIs as the config holds them.
//!
//! Shapes (cflib's, plus flockd's simulated radios):
//! - `radio://<dongle index or serial>/<channel 0..=125>/<250K|1M|2M>[/<address hex>][?k=v…]`;
//!   the address defaults to `E7E7E7E7E7` and short addresses are left-padded with zeros
//!   (`radio://0/80/2M/1` → `00 00 00 00 01`), as cflib does;
//! - `serial://<port>[?baud=N]` — one drone per UART link; its radio address is the default;
//! - `sim://<radio>[/<address hex>]` — a drone on simulated radio `<radio>`;
//! - `udp://<host>:<port>` — one drone (or simulator) per UDP port, cflib's UDP driver
//!   convention; its radio address is the default, and its radio URI is the drone URI.
//!
//! The part before the address is the radio part: a drone belongs to the radio whose URI
//! equals it. Drone URIs are parsed by the link layer's `firmware_protocol::link::LinkUri`
//! (the one grammar); this module adds the radio part and the radio-URI form.

use firmware_protocol::link::LinkUri;

use crate::model::RadioAddress;

/// The transport family of a URI.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UriScheme {
    Radio,
    Serial,
    Sim,
    Udp,
}

/// A parsed drone URI.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DroneUri {
    pub scheme: UriScheme,
    /// The radio this drone is reached through, normalised (`radio://0/80/2M`, `sim://0`).
    pub radio_part: String,
    /// The radio address (cflib's default for serial links, which have none).
    pub address: RadioAddress,
    /// The link layer's typed URI.
    pub link: LinkUri,
}

/// cflib's default address.
pub const DEFAULT_ADDRESS: RadioAddress =
    RadioAddress(firmware_protocol::link::uri::DEFAULT_ADDRESS);

/// Parse a drone URI; the error says which part is wrong.
pub fn parse_drone_uri(uri: &str) -> Result<DroneUri, String> {
    let link = LinkUri::parse(uri).map_err(|e| format!("`{uri}`: {e}"))?;
    let (scheme, radio_part, address) = match &link {
        LinkUri::Radio(r) => (
            UriScheme::Radio,
            format!("radio://{}/{}/{}", r.dongle, r.channel, r.datarate.as_str()),
            RadioAddress(r.address),
        ),
        LinkUri::Serial(s) => (
            UriScheme::Serial,
            format!("serial://{}", s.port),
            DEFAULT_ADDRESS,
        ),
        LinkUri::Sim(s) => (
            UriScheme::Sim,
            format!("sim://{}", s.radio),
            RadioAddress(s.address),
        ),
        LinkUri::Udp(u) => (UriScheme::Udp, u.to_string(), DEFAULT_ADDRESS),
    };
    Ok(DroneUri {
        scheme,
        radio_part,
        address,
        link,
    })
}

/// A parsed radio URI (`[[radios]] uri`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RadioUri {
    pub scheme: UriScheme,
    /// Normalised form (`radio://0/80/2M`, `sim://0`, `serial:///dev/ttyUSB0`): drones whose
    /// URI starts with it are on this radio.
    pub radio_part: String,
    /// The link layer's typed URI, with cflib's default address (what opening the radio
    /// needs: dongle, channel, data rate, query options; the serial port and baud rate).
    pub link: LinkUri,
}

/// Parse a radio URI (a drone URI without the address: `radio://0/80/2M`, `sim://0`,
/// `serial://ttyUSB0`).
pub fn parse_radio_uri(uri: &str) -> Result<RadioUri, String> {
    let path = uri
        .split_once("://")
        .map(|(_, rest)| rest.split('?').next().unwrap_or(""))
        .unwrap_or("");
    let slashes = path.matches('/').count();
    let as_drone = if uri.starts_with("radio://") {
        if slashes != 2 {
            return Err(format!(
                "`{uri}`: expected radio://<dongle>/<channel>/<rate> (no address)"
            ));
        }
        uri.to_string()
    } else if uri.starts_with("sim://") {
        if slashes != 0 || path.is_empty() {
            return Err(format!(
                "`{uri}`: expected sim://<radio index> (no address)"
            ));
        }
        format!("sim://{path}/E7E7E7E7E7")
    } else {
        uri.to_string()
    };
    let d = parse_drone_uri(&as_drone).map_err(|e| e.replace(&as_drone, uri))?;
    Ok(RadioUri {
        scheme: d.scheme,
        radio_part: d.radio_part,
        link: d.link,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cflib_padding_and_defaults() {
        let d = parse_drone_uri("radio://0/80/2M/1").unwrap();
        assert_eq!(d.address, RadioAddress([0, 0, 0, 0, 1]));
        assert_eq!(d.radio_part, "radio://0/80/2M");
        let d = parse_drone_uri("radio://0/80/2M").unwrap();
        assert_eq!(d.address, DEFAULT_ADDRESS);
        let d = parse_drone_uri("sim://0/E7E7E7E70A").unwrap();
        assert_eq!(d.address.drone_id(), 0x0A);
        assert_eq!(d.radio_part, "sim://0");
    }

    #[test]
    fn bad_parts_are_named() {
        assert!(parse_drone_uri("radio://0/126/2M/E7")
            .unwrap_err()
            .contains("channel"));
        assert!(parse_drone_uri("radio://0/80/3M/E7")
            .unwrap_err()
            .contains("datarate"));
        assert!(parse_drone_uri("radio://0/80/2M/XYZ")
            .unwrap_err()
            .contains("address"));
        assert!(parse_drone_uri("udp://x").is_err());
        let d = parse_drone_uri("udp://127.0.0.1:19851").unwrap();
        assert_eq!(
            (d.scheme, d.radio_part.as_str(), d.address),
            (UriScheme::Udp, "udp://127.0.0.1:19851", DEFAULT_ADDRESS)
        );
        assert_eq!(
            parse_radio_uri("udp://127.0.0.1:19851").unwrap().radio_part,
            d.radio_part
        );
        assert!(parse_radio_uri("radio://0/80/2M/E7").is_err());
        assert_eq!(
            parse_radio_uri("radio://0/80/2M").unwrap().radio_part,
            "radio://0/80/2M"
        );
    }
}
