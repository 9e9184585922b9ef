//! The live view: a run's topics served over the Foxglove WebSocket protocol while it flies,
//! so Foxglove (or any `foxglove.websocket.v1` client) shows the swarm as the recording would.
//!
//! Contract:
//! - [`LiveServer::start`] binds `address` at once (an address in use is an error before
//!   anything flies) and serves from its own thread and async runtime; the flight never
//!   runs on it.
//! - The messages served are the recording's, encoded once: the publishing side
//!   ([`LiveFeed`], used by `record::Publisher`) advertises each topic with the schema the
//!   recording declares for it and hands each encoded message to the clients subscribed to
//!   that topic. A topic nobody subscribed to costs a lookup, not an encoding, when no
//!   recording is written.
//! - Publishing never waits for a client: each client has an outbox of at most
//!   [`LiveOptions::client_queue`] messages that drops its oldest message to take a new one;
//!   drops are counted ([`LiveStats`]).
//! - [`LiveServer::stop`] closes every connection, joins the thread and returns the counts.

mod hub;
pub mod protocol;
mod server;

use std::net::SocketAddr;
use std::sync::Arc;

use hub::Hub;
pub use hub::LiveStats;

/// The address the live view listens on unless told otherwise (loopback: only this
/// machine's Foxglove connects).
pub const DEFAULT_ADDRESS: SocketAddr = SocketAddr::V4(std::net::SocketAddrV4::new(
    std::net::Ipv4Addr::LOCALHOST,
    8765,
));

/// Messages a client's outbox holds before its oldest is dropped.
pub const DEFAULT_CLIENT_QUEUE: usize = 1024;

/// How to serve.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveOptions {
    /// Shown to clients as the server's name.
    pub name: String,
    /// See [`DEFAULT_CLIENT_QUEUE`].
    pub client_queue: usize,
}

impl Default for LiveOptions {
    fn default() -> Self {
        Self {
            name: "flockd".into(),
            client_queue: DEFAULT_CLIENT_QUEUE,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("live view: cannot listen on {address}: {source}")]
    Bind {
        address: SocketAddr,
        source: std::io::Error,
    },
    #[error("live view: {0}")]
    Runtime(std::io::Error),
}

/// The publishing side of a running live view (cheap to clone; equal to its clones only).
#[derive(Debug, Clone)]
pub struct LiveFeed {
    hub: Arc<Hub>,
}

impl PartialEq for LiveFeed {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.hub, &other.hub)
    }
}

impl LiveFeed {
    /// Advertise a new channel; returns its id. Callers advertise each topic once.
    pub fn add_channel(
        &self,
        topic: &str,
        encoding: &str,
        schema_name: &str,
        schema: String,
        schema_encoding: &str,
    ) -> u32 {
        self.hub
            .add_channel(topic, encoding, schema_name, schema, schema_encoding)
    }

    /// Whether any client listens to `channel` now.
    pub fn has_subscribers(&self, channel: u32) -> bool {
        self.hub.has_subscribers(channel)
    }

    /// Hand an encoded message to every client subscribed to `channel` (never waits).
    pub fn publish(&self, channel: u32, log_time_ns: u64, payload: &[u8]) {
        self.hub.publish(channel, log_time_ns, payload);
    }

    pub fn stats(&self) -> LiveStats {
        self.hub.stats()
    }
}

/// A running live view. See the module docs.
#[derive(Debug)]
pub struct LiveServer {
    address: SocketAddr,
    hub: Arc<Hub>,
    stop: tokio::sync::watch::Sender<bool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl LiveServer {
    /// Listen on `address` (port 0: any free port, see [`LiveServer::local_addr`]).
    pub fn start(address: SocketAddr, options: &LiveOptions) -> Result<Self, LiveError> {
        let listener = std::net::TcpListener::bind(address)
            .map_err(|source| LiveError::Bind { address, source })?;
        let bound = listener
            .local_addr()
            .map_err(|source| LiveError::Bind { address, source })?;
        listener
            .set_nonblocking(true)
            .map_err(|source| LiveError::Bind { address, source })?;
        let session = format!(
            "flockd-{}-{}",
            std::process::id(),
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_millis())
                .unwrap_or(0)
        );
        let hub = Arc::new(Hub::new(&options.name, &session, options.client_queue));
        let (stop, stop_rx) = tokio::sync::watch::channel(false);
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(LiveError::Runtime)?;
        let served = hub.clone();
        let thread = std::thread::Builder::new()
            .name("flockd-live".into())
            .spawn(move || {
                runtime.block_on(async move {
                    match tokio::net::TcpListener::from_std(listener) {
                        Ok(l) => server::serve(l, served, stop_rx).await,
                        Err(e) => tracing::warn!("live view: {e}"),
                    }
                });
            })
            .map_err(LiveError::Runtime)?;
        Ok(Self {
            address: bound,
            hub,
            stop,
            thread: Some(thread),
        })
    }

    /// The address clients connect to (`ws://<this>`).
    pub fn local_addr(&self) -> SocketAddr {
        self.address
    }

    pub fn feed(&self) -> LiveFeed {
        LiveFeed {
            hub: self.hub.clone(),
        }
    }

    /// Close every connection and stop serving; the run's counts.
    pub fn stop(mut self) -> LiveStats {
        self.shut_down();
        self.hub.stats()
    }

    fn shut_down(&mut self) {
        let _ = self.stop.send(true);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.shut_down();
    }
}
