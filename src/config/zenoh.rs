//! The `[swarm.zenoh]` table: how a station's Zenoh session finds the other stations
//! (`drive::zenoh_bus` opens it).
//!
//! Contract:
//! - Absent, a station is a Zenoh **peer on loopback**: station number `i` of
//!   `swarm.stations` listens on `tcp/127.0.0.1:<port_base + i>` and connects to every other
//!   station's port there (a missing peer is retried in the background), with multicast
//!   scouting off, so nothing leaves the machine and no multicast is needed.
//! - `listen` / `connect` (Zenoh endpoints such as `tcp/127.0.0.1:7447`,
//!   `udp/10.0.0.5:7447`, `tcp/[::1]:7447`) replace those defaults: a router's address with
//!   `mode = "client"`, the other stations' hosts between machines.
//! - `multicast_scouting = true` finds peers and routers by Zenoh's UDP multicast scouting
//!   (224.0.0.224:7446 on `multicast_interface`): it sends on the network.
//! - A swarm and station name is one key chunk ([`check_key_chunk`]): it names the Zenoh
//!   keys every message goes on.
//!
//! Pure: the table's values in, endpoints out.

use serde::{Deserialize, Serialize};

use super::ConfigError;

/// The station's role in Zenoh's routing.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ZenohMode {
    /// Talks to the other peers directly (and through a router when connected to one).
    #[default]
    Peer,
    /// Talks only through the router(s) in `connect`.
    Client,
    /// Routes for others too (clients may connect to this station).
    Router,
}

impl ZenohMode {
    /// The name Zenoh's own config uses (`mode`).
    pub fn as_str(self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Client => "client",
            ZenohMode::Router => "router",
        }
    }
}

/// `[swarm.zenoh]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ZenohConfig {
    pub mode: ZenohMode,
    /// Endpoints to listen on; empty: the loopback default (see the module docs).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub listen: Vec<String>,
    /// Endpoints to connect to (retried in the background while absent); empty: the
    /// loopback default.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub connect: Vec<String>,
    /// Find peers and routers by UDP multicast scouting (sends on the network).
    pub multicast_scouting: bool,
    /// The interface multicast scouting uses: a name (`eth0`), an address, or `auto`.
    pub multicast_interface: String,
    /// First port of the loopback default: station `i` of `swarm.stations` listens on
    /// `port_base + i`.
    pub port_base: u16,
}

/// Zenoh's own default port, the loopback default's first.
pub const DEFAULT_PORT_BASE: u16 = 7447;

impl Default for ZenohConfig {
    fn default() -> Self {
        Self {
            mode: ZenohMode::Peer,
            listen: Vec::new(),
            connect: Vec::new(),
            multicast_scouting: false,
            multicast_interface: "auto".into(),
            port_base: DEFAULT_PORT_BASE,
        }
    }
}

/// Where a station's session listens and what it connects to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ZenohEndpoints {
    pub listen: Vec<String>,
    pub connect: Vec<String>,
}

/// Transport protocols this build of flockd speaks (the `zenoh` crate's TCP and UDP links).
pub const PROTOCOLS: [&str; 2] = ["tcp", "udp"];

impl ZenohConfig {
    /// The endpoints of station `station` among `stations` (`swarm.stations`): the
    /// configured ones, or the loopback default. Errors name the key.
    pub fn endpoints(
        &self,
        station: &str,
        stations: &[String],
    ) -> Result<ZenohEndpoints, ConfigError> {
        for (key, list) in [
            ("swarm.zenoh.listen", &self.listen),
            ("swarm.zenoh.connect", &self.connect),
        ] {
            for (i, endpoint) in list.iter().enumerate() {
                check_endpoint(endpoint)
                    .map_err(|e| ConfigError::invalid(format!("{key}[{i}]"), e))?;
            }
        }
        if self.mode == ZenohMode::Client && !self.listen.is_empty() {
            return Err(ConfigError::invalid(
                "swarm.zenoh.listen",
                "a client does not listen: remove listen, or use mode = \"peer\" or \"router\"",
            ));
        }
        if self.mode == ZenohMode::Client && self.connect.is_empty() && !self.multicast_scouting {
            return Err(ConfigError::invalid(
                "swarm.zenoh.connect",
                "a client needs a router: give its endpoint (e.g. \"tcp/127.0.0.1:7447\") or set multicast_scouting = true",
            ));
        }
        if !self.listen.is_empty() || !self.connect.is_empty() || self.multicast_scouting {
            return Ok(ZenohEndpoints {
                listen: self.listen.clone(),
                connect: self.connect.clone(),
            });
        }
        let index = stations.iter().position(|s| s == station).ok_or_else(|| {
            ConfigError::invalid(
                "swarm.stations",
                format!(
                    "the loopback Zenoh default gives station number i of swarm.stations the port swarm.zenoh.port_base + i, \
                     and {station:?} is not listed: list every station (this one included), or set swarm.zenoh.listen and connect"
                ),
            )
        })?;
        let port = |i: usize| {
            u16::try_from(i)
                .ok()
                .and_then(|i| self.port_base.checked_add(i))
                .ok_or_else(|| {
                    ConfigError::invalid(
                        "swarm.zenoh.port_base",
                        format!(
                            "{} + {} stations runs past port 65535",
                            self.port_base,
                            stations.len()
                        ),
                    )
                })
        };
        let loopback = |i: usize| port(i).map(|p| format!("tcp/127.0.0.1:{p}"));
        Ok(ZenohEndpoints {
            listen: vec![loopback(index)?],
            connect: (0..stations.len())
                .filter(|&i| i != index)
                .map(loopback)
                .collect::<Result<_, _>>()?,
        })
    }
}

/// Why `endpoint` is not a `<protocol>/<address>:<port>` this build can use.
pub fn check_endpoint(endpoint: &str) -> Result<(), String> {
    let (protocol, address) = endpoint.split_once('/').ok_or_else(|| {
        format!("{endpoint:?} is not an endpoint: write <protocol>/<host>:<port>, e.g. \"tcp/127.0.0.1:7447\"")
    })?;
    if !PROTOCOLS.contains(&protocol) {
        return Err(format!(
            "{endpoint:?}: protocol {protocol:?} is not one of {PROTOCOLS:?} (this build of flockd speaks TCP and UDP)"
        ));
    }
    // Zenoh's own options and metadata (`#…`, `?…`) follow the address.
    let address = address.split(['#', '?']).next().unwrap_or_default();
    let (host, port) = address
        .rsplit_once(':')
        .ok_or_else(|| format!("{endpoint:?} has no port: write <host>:<port>"))?;
    if host.is_empty() {
        return Err(format!("{endpoint:?} has no host"));
    }
    port.parse::<u16>()
        .map_err(|_| format!("{endpoint:?}: port {port:?} is not a number from 0 to 65535"))?;
    Ok(())
}

/// Why `name` (the value of key `what`) cannot be one chunk of a Zenoh key expression:
/// 1 to [`MAX_KEY_CHUNK_LEN`] characters from `A–Z a–z 0–9 _ - .`, so it holds no
/// separator (`/`), wildcard (`*`) or Zenoh's reserved `$ ? # @`.
pub fn check_key_chunk(what: &str, name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err(format!("{what} is empty"));
    }
    if name.len() > MAX_KEY_CHUNK_LEN {
        return Err(format!(
            "{what} {name:?} is {} characters long; at most {MAX_KEY_CHUNK_LEN}",
            name.len()
        ));
    }
    match name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.')))
    {
        Some(c) => Err(format!(
            "{what} {name:?} has {c:?}: use only letters, digits, '_', '-' and '.' (it is part of the swarm's Zenoh keys)"
        )),
        None => Ok(()),
    }
}

/// Longest swarm or station name.
pub const MAX_KEY_CHUNK_LEN: usize = 64;

#[cfg(test)]
mod tests {
    use super::*;

    fn names(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn the_default_is_a_loopback_mesh_by_station_number() {
        let z = ZenohConfig::default();
        let stations = names(&["a", "b", "c"]);
        assert_eq!(
            z.endpoints("b", &stations).unwrap(),
            ZenohEndpoints {
                listen: names(&["tcp/127.0.0.1:7448"]),
                connect: names(&["tcp/127.0.0.1:7447", "tcp/127.0.0.1:7449"]),
            }
        );
        let e = z.endpoints("d", &stations).unwrap_err();
        assert_eq!(e.key_path, "swarm.stations");
        assert!(e.to_string().contains("\"d\" is not listed"), "{e}");
    }

    #[test]
    fn the_default_ports_stay_in_range() {
        let z = ZenohConfig {
            port_base: 65535,
            ..ZenohConfig::default()
        };
        let e = z.endpoints("a", &names(&["a", "b"])).unwrap_err();
        assert_eq!(e.key_path, "swarm.zenoh.port_base");
    }

    #[test]
    fn configured_endpoints_replace_the_default() {
        let z = ZenohConfig {
            listen: names(&["tcp/127.0.0.1:9000"]),
            connect: names(&["udp/127.0.0.1:9001"]),
            ..ZenohConfig::default()
        };
        let e = z.endpoints("x", &[]).unwrap();
        assert_eq!(e.listen, z.listen);
        assert_eq!(e.connect, z.connect);
        let scouting = ZenohConfig {
            multicast_scouting: true,
            ..ZenohConfig::default()
        };
        assert_eq!(
            scouting.endpoints("x", &[]).unwrap(),
            ZenohEndpoints {
                listen: vec![],
                connect: vec![]
            }
        );
    }

    #[test]
    fn a_client_connects_and_never_listens() {
        let client = ZenohConfig {
            mode: ZenohMode::Client,
            ..ZenohConfig::default()
        };
        assert_eq!(
            client.endpoints("a", &names(&["a"])).unwrap_err().key_path,
            "swarm.zenoh.connect"
        );
        let listening = ZenohConfig {
            listen: names(&["tcp/127.0.0.1:1"]),
            connect: names(&["tcp/127.0.0.1:7447"]),
            ..client.clone()
        };
        assert_eq!(
            listening.endpoints("a", &[]).unwrap_err().key_path,
            "swarm.zenoh.listen"
        );
        let ok = ZenohConfig {
            connect: names(&["tcp/127.0.0.1:7447"]),
            ..client
        };
        assert!(ok.endpoints("a", &[]).is_ok());
    }

    #[test]
    fn endpoints_are_checked_with_the_key_named() {
        for bad in [
            "127.0.0.1:7447",
            "quic/127.0.0.1:7447",
            "tcp/127.0.0.1",
            "tcp/:7447",
            "tcp/127.0.0.1:99999",
        ] {
            assert!(check_endpoint(bad).is_err(), "{bad}");
        }
        for good in [
            "tcp/127.0.0.1:0",
            "udp/localhost:7447",
            "tcp/[::1]:7447",
            "tcp/127.0.0.1:7447#iface=lo",
        ] {
            assert_eq!(check_endpoint(good), Ok(()), "{good}");
        }
        let z = ZenohConfig {
            connect: names(&["tcp/127.0.0.1:1", "tcp/x"]),
            ..ZenohConfig::default()
        };
        assert_eq!(
            z.endpoints("a", &[]).unwrap_err().key_path,
            "swarm.zenoh.connect[1]"
        );
    }

    #[test]
    fn names_are_single_plain_key_chunks() {
        assert!(check_key_chunk("swarm.name", "lab-1_a.b").is_ok());
        for bad in ["", "a/b", "a*", "$x", "a?b", "a#", "@x", "a b", "é"] {
            let e = check_key_chunk("swarm.station", bad).unwrap_err();
            assert!(e.starts_with("swarm.station"), "{e}");
        }
        assert!(check_key_chunk("n", &"x".repeat(MAX_KEY_CHUNK_LEN)).is_ok());
        assert!(check_key_chunk("n", &"x".repeat(MAX_KEY_CHUNK_LEN + 1)).is_err());
    }
}
