//! `flockd crtp decode <HEX>` / `flockd crtp encode '<JSON>'`: CRTP radio bytes ↔ JSON.
//!
//! Radio bytes are the CRTP header byte followed by the payload, written as hex (spaces,
//! `:` and a leading `0x` are accepted on input; output is lowercase without separators).
//! The JSON form of a packet (`"kind"` and the packet's fields in SI units) is
//! `firmware_protocol`'s, from its `serde` feature; this command adds what is specific to
//! it: `decode` adds `"port"` and `"channel"` (`encode` accepts them back if they match),
//! keys are printed sorted, and `decode --downlink --layout float,uint16` adds the decoded
//! `values` of log data (which `encode` ignores: the bytes are in `data_hex`).
//! `--downlink` switches both commands to drone → host packets.
//!
//! Unknown or malformed input prints one line naming the byte offset (hex) or the JSON
//! field, and exits with status 2.

use std::fmt;
use std::process::ExitCode;

use firmware_protocol::wire::{Downlink, DownlinkKind, LogType, Uplink, UplinkKind};
use serde::Serialize;
use serde_json::{Map, Value};

use super::CliResult;

#[derive(Debug, clap::Args)]
pub struct CrtpArgs {
    #[command(subcommand)]
    pub command: CrtpCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum CrtpCommand {
    /// Decode radio bytes (hex: header byte, then payload) into one JSON object.
    Decode {
        /// e.g. 7c0600000000e803000000000000000000000000000000c0000000000000
        hex: String,
        /// Decode a drone → host packet instead of a host → drone one.
        #[arg(long)]
        downlink: bool,
        /// Log block layout for `log_data` (comma-separated log types, e.g.
        /// `float,float,uint16`); adds the decoded `values`.
        #[arg(long, requires = "downlink")]
        layout: Option<String>,
    },
    /// Encode one JSON object into radio bytes, printed as lowercase hex.
    Encode {
        /// e.g. '{"kind":"takeoff","group_mask":0,"height":0.5,"yaw":0,"use_current_yaw":false,"duration":2}'
        json: String,
        /// Encode a drone → host packet instead of a host → drone one.
        #[arg(long)]
        downlink: bool,
    },
}

pub fn run(args: CrtpArgs) -> CliResult {
    let result = match args.command {
        CrtpCommand::Decode {
            hex,
            downlink,
            layout,
        } => decode(&hex, downlink, layout.as_deref()),
        CrtpCommand::Encode { json, downlink } => encode(&json, downlink),
    };
    match result {
        Ok(line) => {
            println!("{line}");
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            eprintln!("error: {e}");
            Ok(ExitCode::from(2))
        }
    }
}

/// A one-line description of bad input.
#[derive(Debug)]
pub struct InputError(String);

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

fn err<T>(msg: impl Into<String>) -> Result<T, InputError> {
    Err(InputError(msg.into()))
}

/// Decodes hex radio bytes into the JSON line.
pub fn decode(hex: &str, downlink: bool, layout: Option<&str>) -> Result<String, InputError> {
    let bytes = parse_hex(hex)?;
    let object = if downlink {
        let layout = layout.map(parse_layout).transpose()?;
        let packet =
            Downlink::parse(&bytes).or_else(|e| err(format!("invalid downlink packet: {e}")))?;
        let mut object = json_object(&packet, packet.port(), packet.channel());
        if let (Downlink::LogData(data), Some(layout)) = (&packet, layout) {
            let values = data
                .decode(&layout)
                .or_else(|e| err(format!("log data does not match --layout: {e}")))?;
            object.insert("values".into(), json_value(&values));
        }
        object
    } else {
        let packet =
            Uplink::parse(&bytes).or_else(|e| err(format!("invalid uplink packet: {e}")))?;
        json_object(&packet, packet.port(), packet.channel())
    };
    Ok(Value::Object(object).to_string())
}

/// Encodes a JSON object into lowercase hex radio bytes.
pub fn encode(text: &str, downlink: bool) -> Result<String, InputError> {
    let value: Value = serde_json::from_str(text).or_else(|e| err(format!("invalid JSON: {e}")))?;
    let Value::Object(mut fields) = value else {
        return err("JSON input must be an object with a \"kind\" field");
    };
    let kind = match fields.remove("kind") {
        Some(Value::String(kind)) => kind,
        Some(_) => return err("field `kind`: expected a string"),
        None => return err("missing field `kind`"),
    };
    let port = fields.remove("port");
    let channel = fields.remove("channel");
    let (bytes, expected_port, expected_channel) = if downlink {
        let kind: DownlinkKind = kind
            .parse()
            .or_else(|e| err(format!("field `kind`: {e}")))?;
        if kind == DownlinkKind::LogData {
            // Decoded values (from `--layout`) are informational; the bytes are in `data_hex`.
            fields.remove("values");
        }
        let packet = with_field_path(fields, |d| Downlink::deserialize_fields(kind, d))?;
        let bytes = packet
            .to_bytes()
            .or_else(|e| err(format!("cannot encode: {e}")))?;
        (bytes, packet.port(), packet.channel())
    } else {
        let kind: UplinkKind = kind
            .parse()
            .or_else(|e| err(format!("field `kind`: {e}")))?;
        let packet = with_field_path(fields, |d| Uplink::deserialize_fields(kind, d))?;
        let bytes = packet
            .to_bytes()
            .or_else(|e| err(format!("cannot encode: {e}")))?;
        (bytes, packet.port(), packet.channel())
    };
    check_matches("port", port, expected_port)?;
    check_matches("channel", channel, expected_channel)?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

/// The packet's JSON object plus `port` and `channel`.
fn json_object<T: Serialize>(packet: &T, port: u8, channel: u8) -> Map<String, Value> {
    let mut object = match json_value(packet) {
        Value::Object(object) => object,
        _ => Map::new(),
    };
    object.insert("port".into(), port.into());
    object.insert("channel".into(), channel.into());
    object
}

/// A value's JSON through its text, so f32 fields keep their shortest decimal (a direct
/// `serde_json::to_value` widens them to f64 digits).
fn json_value<T: Serialize>(x: &T) -> Value {
    serde_json::to_string(x)
        .ok()
        .and_then(|text| serde_json::from_str(&text).ok())
        .unwrap_or(Value::Null)
}

/// Runs `read` on the fields; an error names the field path where it arose.
fn with_field_path<T>(
    fields: Map<String, Value>,
    read: impl FnOnce(serde_path_to_error::Deserializer<'_, '_, Value>) -> Result<T, serde_json::Error>,
) -> Result<T, InputError> {
    let mut track = serde_path_to_error::Track::new();
    let tracked = serde_path_to_error::Deserializer::new(Value::Object(fields), &mut track);
    read(tracked).or_else(|e| {
        let path = track.path().to_string();
        let message = e.to_string();
        // The path of an unknown field ends in the field itself: name it once, in full.
        let unknown = message
            .strip_prefix("unknown field `")
            .and_then(|rest| rest.split_once('`'));
        match unknown {
            Some((_, rest)) => err(format!("unknown field `{path}`{rest}")),
            None if path == "." => err(message),
            None => err(format!("field `{path}`: {message}")),
        }
    })
}

/// An optional integer field that, when present, must equal `expected`.
fn check_matches(key: &str, given: Option<Value>, expected: u8) -> Result<(), InputError> {
    match given {
        None => Ok(()),
        Some(v) if v.as_u64() == Some(u64::from(expected)) => Ok(()),
        Some(_) => err(format!(
            "field `{key}`: does not match the packet kind (expected {expected})"
        )),
    }
}

fn parse_hex(text: &str) -> Result<Vec<u8>, InputError> {
    let trimmed = text.trim();
    let body = trimmed
        .strip_prefix("0x")
        .or_else(|| trimmed.strip_prefix("0X"))
        .unwrap_or(trimmed);
    let digits: Vec<(usize, char)> = body
        .char_indices()
        .filter(|(_, c)| !c.is_whitespace() && *c != ':')
        .collect();
    if digits.is_empty() {
        return err("empty hex input: expected at least the header byte");
    }
    if let Some((at, c)) = digits.iter().find(|(_, c)| !c.is_ascii_hexdigit()) {
        return err(format!("invalid hex digit {c:?} at character {at}"));
    }
    if !digits.len().is_multiple_of(2) {
        return err(format!(
            "odd number of hex digits ({}): byte {} is incomplete",
            digits.len(),
            digits.len() / 2
        ));
    }
    Ok(digits
        .chunks(2)
        .map(|pair| {
            let hi = pair[0].1.to_digit(16).unwrap_or(0) as u8;
            let lo = pair[1].1.to_digit(16).unwrap_or(0) as u8;
            hi << 4 | lo
        })
        .collect())
}

fn parse_layout(text: &str) -> Result<Vec<LogType>, InputError> {
    text.split(',')
        .enumerate()
        .map(|(i, name)| {
            LogType::from_name(name.trim()).ok_or_else(|| {
                InputError(format!(
                    "--layout entry {i} {name:?} is not a log type (uint8, uint16, uint32, int8, int16, int32, float, fp16)"
                ))
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_input_forms() {
        assert_eq!(parse_hex("0x7C 00").unwrap(), vec![0x7C, 0x00]);
        assert_eq!(parse_hex("7c:00").unwrap(), vec![0x7C, 0x00]);
        assert!(parse_hex("7c0").unwrap_err().0.contains("byte 1"));
        assert!(parse_hex("7g").unwrap_err().0.contains("character 1"));
        assert!(parse_hex("  ").is_err());
    }

    #[test]
    fn f32_numbers_print_shortest() {
        assert_eq!(json_value(&0.1f32).to_string(), "0.1");
        assert_eq!(json_value(&-1.2f32).to_string(), "-1.2");
        assert_eq!(json_value(&f32::NAN), Value::Null);
    }

    #[test]
    fn decode_then_encode_is_identity_for_vectors() {
        for hex in [
            "7c0600000000e803000000000000000000000000000000c0000000000000",
            "8c07000000003f000000000000000040",
            "2f0073746162696c697a657200657374696d61746f72000802",
            "6d0901f40106ffe803000000c00a50fbd0072c01ff010080",
        ] {
            let json = decode(hex, false, None).unwrap();
            assert_eq!(encode(&json, false).unwrap(), hex, "{json}");
        }
    }

    #[test]
    fn errors_name_the_field() {
        let e = encode(r#"{"kind":"position","position":[1,2],"yaw":0}"#, false).unwrap_err();
        assert!(e.0.contains("`position`"), "{e}");
        let e = encode(r#"{"kind":"stop","extra":1}"#, false).unwrap_err();
        assert!(e.0.contains("`extra`"), "{e}");
        let e = encode(
            r#"{"kind":"ext_position_packed","items":[{"id":1,"position":[0,0,"a"]}]}"#,
            false,
        )
        .unwrap_err();
        assert!(e.0.contains("items[0].position[2]"), "{e}");
        let e = encode(r#"{"kind":"stop","port":8}"#, false).unwrap_err();
        assert!(e.0.contains("`port`"), "{e}");
    }
}
