//! The live view's shared state: the advertised channels, the connected clients and each
//! client's outbox, touched by the publishing thread (never blocked by a client) and by the
//! server's connection tasks.
//!
//! Contract: [`Hub::publish`] only appends to the outboxes of clients subscribed to the
//! channel and wakes them; an outbox holds at most `queue_limit` messages and drops its
//! oldest message to take a new one, counting each drop ([`LiveStats::messages_dropped`]).
//! Advertisements (a client's `serverInfo` and `advertise` messages) are never dropped and
//! go out before any message data, so a client learns a channel before its first message.

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use serde::{Deserialize, Serialize};
use tokio::sync::Notify;

use super::protocol::{self, AdvertisedChannel};

/// What the live view did over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LiveStats {
    /// Clients that connected (over the run, not at once).
    pub clients: u64,
    /// Messages handed to clients' connections.
    pub messages_sent: u64,
    /// Messages dropped from a slow client's full outbox (oldest first).
    pub messages_dropped: u64,
}

/// What a connection task takes from its outbox at once.
#[derive(Debug, Default)]
pub struct Outgoing {
    pub control: Vec<String>,
    pub data: Vec<Vec<u8>>,
}

#[derive(Debug, Default)]
struct Outbox {
    control: VecDeque<String>,
    data: VecDeque<Vec<u8>>,
}

/// One connected client.
#[derive(Debug)]
pub struct Client {
    /// Subscriptions: channel id → the client's subscription id.
    subscriptions: Mutex<HashMap<u32, u32>>,
    outbox: Mutex<Outbox>,
    /// Woken whenever the outbox gains something.
    pub wake: Notify,
}

fn locked<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A task that panicked while holding a lock left plain data behind: keep serving.
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl Client {
    /// Everything queued so far (control messages first).
    pub fn take_outgoing(&self) -> Outgoing {
        let mut o = locked(&self.outbox);
        Outgoing {
            control: o.control.drain(..).collect(),
            data: o.data.drain(..).collect(),
        }
    }

    /// Queue a `status` text (never dropped, like advertisements).
    pub fn push_status(&self, text: String) {
        self.push_control(text);
    }

    fn push_control(&self, text: String) {
        locked(&self.outbox).control.push_back(text);
        self.wake.notify_one();
    }
}

/// See the module docs.
#[derive(Debug)]
pub struct Hub {
    name: String,
    session_id: String,
    queue_limit: usize,
    channels: Mutex<Vec<AdvertisedChannel>>,
    clients: Mutex<Vec<Arc<Client>>>,
    clients_total: AtomicU64,
    sent: AtomicU64,
    dropped: AtomicU64,
}

impl Hub {
    /// A hub whose clients' outboxes hold at most `queue_limit` messages (at least 1).
    pub fn new(name: &str, session_id: &str, queue_limit: usize) -> Self {
        Self {
            name: name.to_string(),
            session_id: session_id.to_string(),
            queue_limit: queue_limit.max(1),
            channels: Mutex::new(Vec::new()),
            clients: Mutex::new(Vec::new()),
            clients_total: AtomicU64::new(0),
            sent: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
        }
    }

    /// Advertise a new channel to every client; returns its id (ids start at 1).
    pub fn add_channel(
        &self,
        topic: &str,
        encoding: &str,
        schema_name: &str,
        schema: String,
        schema_encoding: &str,
    ) -> u32 {
        let channel = {
            let mut channels = locked(&self.channels);
            let channel = AdvertisedChannel {
                id: u32::try_from(channels.len() + 1).unwrap_or(u32::MAX),
                topic: topic.to_string(),
                encoding: encoding.to_string(),
                schema_name: schema_name.to_string(),
                schema,
                schema_encoding: schema_encoding.to_string(),
            };
            channels.push(channel.clone());
            channel
        };
        let text = protocol::advertise(std::slice::from_ref(&channel));
        for c in locked(&self.clients).iter() {
            c.push_control(text.clone());
        }
        channel.id
    }

    /// A new client: it is sent `serverInfo` and every channel advertised so far.
    pub fn connect(&self) -> Arc<Client> {
        let client = Arc::new(Client {
            subscriptions: Mutex::new(HashMap::new()),
            outbox: Mutex::new(Outbox::default()),
            wake: Notify::new(),
        });
        // The channel list is held while the client joins, so no channel added meanwhile is
        // advertised twice or missed.
        let channels = locked(&self.channels);
        client.push_control(protocol::server_info(&self.name, &self.session_id));
        if !channels.is_empty() {
            client.push_control(protocol::advertise(&channels));
        }
        locked(&self.clients).push(client.clone());
        drop(channels);
        self.clients_total.fetch_add(1, Ordering::Relaxed);
        client
    }

    /// A client is gone.
    pub fn disconnect(&self, client: &Arc<Client>) {
        locked(&self.clients).retain(|c| !Arc::ptr_eq(c, client));
    }

    /// Subscribe `client` to a channel; errs naming an unknown channel.
    pub fn subscribe(
        &self,
        client: &Client,
        subscription: u32,
        channel: u32,
    ) -> Result<(), String> {
        let known = locked(&self.channels).iter().any(|c| c.id == channel);
        if !known {
            return Err(format!("subscription {subscription}: no channel {channel}"));
        }
        locked(&client.subscriptions).insert(channel, subscription);
        Ok(())
    }

    /// End subscriptions of `client` by their ids (unknown ids are ignored).
    pub fn unsubscribe(&self, client: &Client, subscriptions: &[u32]) {
        locked(&client.subscriptions).retain(|_, s| !subscriptions.contains(s));
    }

    /// Whether any client is subscribed to `channel`.
    pub fn has_subscribers(&self, channel: u32) -> bool {
        locked(&self.clients)
            .iter()
            .any(|c| locked(&c.subscriptions).contains_key(&channel))
    }

    /// Queue `payload` on `channel` for every subscribed client (see the module docs).
    pub fn publish(&self, channel: u32, log_time_ns: u64, payload: &[u8]) {
        for c in locked(&self.clients).iter() {
            let Some(subscription) = locked(&c.subscriptions).get(&channel).copied() else {
                continue;
            };
            let frame = protocol::message_data(subscription, log_time_ns, payload);
            {
                let mut o = locked(&c.outbox);
                while o.data.len() >= self.queue_limit {
                    o.data.pop_front();
                    self.dropped.fetch_add(1, Ordering::Relaxed);
                }
                o.data.push_back(frame);
            }
            c.wake.notify_one();
        }
    }

    /// Count messages a connection task handed to its socket.
    pub fn count_sent(&self, n: usize) {
        self.sent.fetch_add(n as u64, Ordering::Relaxed);
    }

    pub fn stats(&self) -> LiveStats {
        LiveStats {
            clients: self.clients_total.load(Ordering::Relaxed),
            messages_sent: self.sent.load(Ordering::Relaxed),
            messages_dropped: self.dropped.load(Ordering::Relaxed),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn subscribed_hub(limit: usize) -> (Hub, Arc<Client>, u32) {
        let hub = Hub::new("flockd", "test", limit);
        let tf = hub.add_channel(
            "/tf",
            "json",
            "foxglove.FrameTransforms",
            "{}".into(),
            "jsonschema",
        );
        let client = hub.connect();
        hub.subscribe(&client, 5, tf).unwrap();
        (hub, client, tf)
    }

    #[test]
    fn a_client_learns_the_server_and_its_channels_first() {
        let hub = Hub::new("flockd", "test", 4);
        hub.add_channel(
            "/tf",
            "json",
            "foxglove.FrameTransforms",
            "{}".into(),
            "jsonschema",
        );
        let client = hub.connect();
        hub.add_channel("/log", "json", "foxglove.Log", "{}".into(), "jsonschema");
        let out = client.take_outgoing();
        assert_eq!(out.control.len(), 3);
        assert!(out.control[0].contains("serverInfo"));
        assert!(out.control[1].contains("/tf"));
        assert!(out.control[2].contains("/log") && !out.control[2].contains("/tf"));
        assert!(out.data.is_empty());
    }

    #[test]
    fn only_subscribed_channels_are_queued_with_the_clients_subscription_id() {
        let (hub, client, tf) = subscribed_hub(4);
        let log = hub.add_channel("/log", "json", "foxglove.Log", "{}".into(), "jsonschema");
        assert!(hub.has_subscribers(tf));
        assert!(!hub.has_subscribers(log));
        hub.publish(log, 1, b"no");
        hub.publish(tf, 2, b"yes");
        let out = client.take_outgoing();
        assert_eq!(out.data.len(), 1);
        assert_eq!(u32::from_le_bytes(out.data[0][1..5].try_into().unwrap()), 5);
        assert!(out.data[0].ends_with(b"yes"));
        hub.unsubscribe(&client, &[5]);
        assert!(!hub.has_subscribers(tf));
        assert!(hub
            .subscribe(&client, 6, 99)
            .unwrap_err()
            .contains("no channel 99"));
    }

    #[test]
    fn a_slow_client_loses_its_oldest_messages_and_they_are_counted() {
        let (hub, client, tf) = subscribed_hub(3);
        for i in 0..10u8 {
            hub.publish(tf, u64::from(i), &[i]);
        }
        let out = client.take_outgoing();
        let kept: Vec<u8> = out.data.iter().map(|f| *f.last().unwrap()).collect();
        assert_eq!(kept, vec![7, 8, 9]);
        assert_eq!(hub.stats().messages_dropped, 7);
        hub.disconnect(&client);
        hub.publish(tf, 11, b"x");
        assert!(client.take_outgoing().data.is_empty());
        assert_eq!(hub.stats().clients, 1);
    }
}
