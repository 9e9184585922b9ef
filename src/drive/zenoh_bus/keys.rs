//! The swarm's Zenoh key space: what a key expression names and how to read one back.
//!
//! Contract (the README section "Reading the swarm from other tools" shows the same):
//! - every message of station `S` in swarm `W` on topic `T` is put on the key
//!   `flockd/W/S/T`, its payload one JSON document (encoding `application/json`);
//! - every running station of `W` holds the liveliness token `flockd/W/S` (liveliness is a
//!   key space of its own: a subscriber on `flockd/**` sees the messages, a liveliness
//!   subscriber on `flockd/W/*` sees the stations come and go);
//! - swarm and station names are one key chunk each
//!   ([`crate::config::zenoh::check_key_chunk`]: no separator, wildcard or reserved
//!   character); a topic is one or more such chunks joined by `/`.
//!
//! Pure: strings in, strings out.

use crate::config::zenoh::check_key_chunk;

/// The first chunk of every flockd key.
pub const ROOT: &str = "flockd";

/// Why a topic cannot end a key: one or more valid chunks joined by `/`.
pub fn check_topic(topic: &str) -> Result<(), String> {
    topic
        .split('/')
        .try_for_each(|chunk| check_key_chunk("topic chunk", chunk))
        .map_err(|e| format!("topic {topic:?}: {e}"))
}

/// The key of station `station`'s messages on `topic`: `flockd/<swarm>/<station>/<topic>`.
pub fn message_key(swarm: &str, station: &str, topic: &str) -> String {
    format!("{ROOT}/{swarm}/{station}/{topic}")
}

/// The key every station of `swarm` publishes under: `flockd/<swarm>/**`.
pub fn swarm_messages(swarm: &str) -> String {
    format!("{ROOT}/{swarm}/**")
}

/// Station `station`'s liveliness token: `flockd/<swarm>/<station>`.
pub fn presence_key(swarm: &str, station: &str) -> String {
    format!("{ROOT}/{swarm}/{station}")
}

/// The liveliness key expression matching every station of `swarm`: `flockd/<swarm>/*`.
pub fn swarm_presence(swarm: &str) -> String {
    format!("{ROOT}/{swarm}/*")
}

/// A message key read back: whose message, on which topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageKey<'a> {
    pub station: &'a str,
    pub topic: &'a str,
}

/// `flockd/<swarm>/<station>/<topic>` read back, or why it is not one of `swarm`'s keys.
pub fn parse_message_key<'a>(swarm: &str, key: &'a str) -> Result<MessageKey<'a>, String> {
    let rest = strip_swarm(swarm, key)?;
    let (station, topic) = rest
        .split_once('/')
        .ok_or_else(|| format!("key {key:?} has no topic after the station"))?;
    check_key_chunk("station", station).map_err(|e| format!("key {key:?}: {e}"))?;
    check_topic(topic).map_err(|e| format!("key {key:?}: {e}"))?;
    Ok(MessageKey { station, topic })
}

/// The station named by the liveliness token `flockd/<swarm>/<station>`.
pub fn parse_presence_key<'a>(swarm: &str, key: &'a str) -> Result<&'a str, String> {
    let station = strip_swarm(swarm, key)?;
    check_key_chunk("station", station).map_err(|e| format!("liveliness token {key:?}: {e}"))?;
    Ok(station)
}

fn strip_swarm<'a>(swarm: &str, key: &'a str) -> Result<&'a str, String> {
    key.strip_prefix(ROOT)
        .and_then(|k| k.strip_prefix('/'))
        .and_then(|k| k.strip_prefix(swarm))
        .and_then(|k| k.strip_prefix('/'))
        .ok_or_else(|| format!("key {key:?} is not under {ROOT}/{swarm}/"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_may_have_several_chunks() {
        assert!(check_topic("states").is_ok());
        assert!(check_topic("ctl/request").is_ok());
        assert!(check_topic("ctl//request").is_err());
        assert!(check_topic("").is_err());
        assert!(check_topic("*").is_err());
    }

    #[test]
    fn keys_read_back() {
        let key = message_key("w", "north", "states");
        assert_eq!(key, "flockd/w/north/states");
        assert_eq!(
            parse_message_key("w", &key),
            Ok(MessageKey {
                station: "north",
                topic: "states"
            })
        );
        assert_eq!(
            parse_message_key("w", "flockd/w/north/ctl/request")
                .unwrap()
                .topic,
            "ctl/request"
        );
        assert_eq!(
            parse_presence_key("w", &presence_key("w", "south")),
            Ok("south")
        );
        assert_eq!(swarm_messages("w"), "flockd/w/**");
        assert_eq!(swarm_presence("w"), "flockd/w/*");
    }

    #[test]
    fn foreign_keys_are_refused_with_a_reason() {
        assert!(parse_message_key("w", "flockd/other/north/states").is_err());
        assert!(parse_message_key("w", "flockd/wx/north/states").is_err());
        assert!(parse_message_key("w", "flockd/w/north").is_err());
        assert!(parse_message_key("w", "elsewhere/w/north/states").is_err());
        assert!(parse_presence_key("w", "flockd/w/a/b").is_err());
        assert!(parse_presence_key("w", "flockd/w/").is_err());
    }
}
