//! The `--live [ADDR]` flag of `flockd sim` and `flockd fly`: start the live view
//! ([`crate::live`]) before the run, say where to connect, and count what it served after.

use std::net::SocketAddr;

use crate::config::FlockdConfig;
use crate::live::{LiveError, LiveOptions, LiveServer};

/// The flag: `--live` (the config's `[live] address`), `--live ADDR`, or absent (served only
/// when `[live] enabled`).
#[derive(Debug, Clone, clap::Args)]
pub struct LiveArgs {
    /// Serve the run's topics live over the Foxglove WebSocket protocol (connect Foxglove to
    /// ws://ADDR). ADDR defaults to `[live] address` (127.0.0.1:8765, loopback only).
    #[arg(long, value_name = "ADDR", num_args = 0..=1)]
    pub live: Option<Option<SocketAddr>>,
}

impl LiveArgs {
    /// Where to serve, if at all.
    pub fn address(&self, config: &FlockdConfig) -> Option<SocketAddr> {
        match self.live {
            Some(Some(address)) => Some(address),
            Some(None) => Some(config.live.address),
            None => config.live.enabled.then_some(config.live.address),
        }
    }

    /// Start the live view when asked; prints where to connect on stderr (`command`: the
    /// subcommand's name).
    pub fn start(
        &self,
        config: &FlockdConfig,
        command: &str,
    ) -> Result<Option<LiveServer>, LiveError> {
        let Some(address) = self.address(config) else {
            return Ok(None);
        };
        let options = LiveOptions {
            client_queue: config.live.client_queue,
            ..LiveOptions::default()
        };
        let server = LiveServer::start(address, &options)?;
        eprintln!(
            "flockd {command}: live view on ws://{} (Foxglove: Open connection → Foxglove WebSocket){}",
            server.local_addr(),
            if server.local_addr().ip().is_loopback() {
                ""
            } else {
                "; not loopback: anyone on the network can watch"
            }
        );
        Ok(Some(server))
    }
}

/// Stop the live view; a line saying what it served (`None` without one).
pub fn finish(server: Option<LiveServer>) -> Option<String> {
    server.map(|server| {
        let s = server.stop();
        format!(
            "  live view: {} client{}, {} messages sent, {} dropped for slow clients",
            s.clients,
            if s.clients == 1 { "" } else { "s" },
            s.messages_sent,
            s.messages_dropped
        )
    })
}
