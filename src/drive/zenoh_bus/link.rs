//! One station's Zenoh session, for any message type: publish, receive, presence.
//!
//! Contract:
//! - [`ZenohLink::open`] opens a session with the given mode and endpoints (peers that are
//!   not there yet are retried in the background: opening never waits for another
//!   station), declares the station's liveliness token and subscribes to the swarm's
//!   messages and presence (see [`super::keys`] for the keys).
//! - [`ZenohLink::publish`] puts one message as JSON on `flockd/<swarm>/<station>/<topic>`
//!   (one publisher per topic, declared on first use), dropping it rather than waiting when
//!   the link is congested.
//! - [`ZenohLink::receive`] returns every event since the previous call, oldest first,
//!   without blocking: messages of other stations (decoded on Zenoh's threads, never on the
//!   caller's), and stations joining (their token appears, including those already there
//!   when this one opens) or leaving (their token goes: the process ended, crashed or lost
//!   its link). This station's own messages and token are never delivered.
//! - A payload that is not a message of the swarm, station and topic its key names (bad
//!   JSON, another station's name inside, a key outside the swarm) is counted in
//!   [`Traffic::rejected`] and logged once per station, never delivered.
//! - At most `inbox_limit` events wait between two `receive` calls; past that the oldest
//!   message is dropped (counted in [`Traffic::dropped`]); joins and leaves are kept.
//! - Lock-stepped simulations ([`ZenohLink::lockstep`], `flockd sim --join-swarm`): a
//!   station announces each simulated time it has finished on
//!   `flockd/<swarm>/<station>/clock` (JSON `{"swarm", "station", "finished_us"}`, never
//!   dropped under congestion) after that step's messages; the link keeps who finished what
//!   on a [`LockstepBoard`] beside the inbox (never delivered as a message), and the
//!   [`Lockstep`] handle waits on it. Zenoh delivers one session's puts in order, so a peer's
//!   announcement of `t` comes after its messages of `t`.
//! - Dropping the link undeclares the token and closes the session: the other stations see
//!   this one leave. It logs its [`Traffic`] then (at `info`, target
//!   `flockd::drive::zenoh_bus::link`).

use std::collections::{HashMap, HashSet, VecDeque};
use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use serde::de::DeserializeOwned;
use serde::Serialize;
use zenoh::bytes::Encoding;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::{Locality, Sample, SampleKind};
use zenoh::{Session, Wait};

use super::keys;
use crate::config::zenoh::ZenohMode;
use crate::swarm::LockstepBoard;

/// The topic of lock-step announcements (see the module docs).
pub const CLOCK_TOPIC: &str = "clock";

/// A lock-step announcement: `station` has finished simulated time `finished_us`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, serde::Deserialize)]
pub struct ClockAnnouncement {
    pub swarm: String,
    pub station: String,
    /// Simulated time finished, µs since the simulation started.
    pub finished_us: u64,
}

/// Who finished which simulated time, kept by Zenoh's callbacks; `changed` wakes a waiter.
struct SharedBoard {
    board: Mutex<LockstepBoard>,
    changed: Condvar,
}

impl SharedBoard {
    fn update(&self, change: impl FnOnce(&mut LockstepBoard)) {
        change(&mut lock(&self.board));
        self.changed.notify_all();
    }
}

/// A message a [`ZenohLink`] can carry: JSON both ways, and it names its sender and stream.
pub trait BusMessage: Serialize + DeserializeOwned + Send + 'static {
    /// The swarm it was sent in.
    fn swarm(&self) -> &str;
    /// The sending station.
    fn station(&self) -> &str;
    /// The stream it belongs to (the key's last chunks).
    fn topic(&self) -> &'static str;
}

/// What [`ZenohLink::receive`] returns.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkEvent<M> {
    Message(M),
    Joined(String),
    Left(String),
}

/// How to open a [`ZenohLink`].
#[derive(Debug, Clone, PartialEq)]
pub struct LinkSettings {
    pub swarm: String,
    pub station: String,
    pub mode: ZenohMode,
    /// Zenoh endpoints (`tcp/127.0.0.1:7447`); empty: Zenoh's default for the mode.
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    pub multicast_scouting: bool,
    pub multicast_interface: String,
    /// Events held between two `receive` calls before the oldest message is dropped.
    pub inbox_limit: usize,
}

/// Events held by default between two `receive` calls.
pub const DEFAULT_INBOX_LIMIT: usize = 65_536;

/// Counts since the link opened (payload bytes, without Zenoh's framing).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Traffic {
    pub sent_messages: u64,
    pub sent_bytes: u64,
    /// Messages that could not be sent (the session refused them).
    pub send_errors: u64,
    pub received_messages: u64,
    pub received_bytes: u64,
    /// Payloads that were not a valid message of the key's station and topic.
    pub rejected: u64,
    /// Messages dropped because the inbox was full.
    pub dropped: u64,
}

impl Traffic {
    /// One line: counts, and rates over `seconds`.
    pub fn summary(&self, seconds: f64) -> String {
        let rate = |n: u64| n as f64 / seconds.max(1e-9);
        format!(
            "{:.1} s: sent {} messages ({:.0}/s), {} bytes ({:.0} B/s); received {} messages ({:.0}/s), {} bytes ({:.0} B/s); {} rejected, {} dropped, {} send errors",
            seconds,
            self.sent_messages,
            rate(self.sent_messages),
            self.sent_bytes,
            rate(self.sent_bytes),
            self.received_messages,
            rate(self.received_messages),
            self.received_bytes,
            rate(self.received_bytes),
            self.rejected,
            self.dropped,
            self.send_errors
        )
    }
}

#[derive(Debug, Default)]
struct Counters {
    sent_messages: AtomicU64,
    sent_bytes: AtomicU64,
    send_errors: AtomicU64,
    received_messages: AtomicU64,
    received_bytes: AtomicU64,
    rejected: AtomicU64,
    dropped: AtomicU64,
}

impl Counters {
    fn snapshot(&self) -> Traffic {
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        Traffic {
            sent_messages: get(&self.sent_messages),
            sent_bytes: get(&self.sent_bytes),
            send_errors: get(&self.send_errors),
            received_messages: get(&self.received_messages),
            received_bytes: get(&self.received_bytes),
            rejected: get(&self.rejected),
            dropped: get(&self.dropped),
        }
    }
}

fn add(counter: &AtomicU64, n: usize) {
    counter.fetch_add(n as u64, Ordering::Relaxed);
}

/// Events waiting for `receive`, filled by Zenoh's callbacks.
struct Inbox<M> {
    events: VecDeque<Queued<M>>,
    limit: usize,
    /// Stations whose rejected payloads were already logged.
    warned: HashSet<String>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A callback that panicked while holding the lock left a queue that is still whole.
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// An event in the inbox and, for a message, the simulated time its sender had last
/// announced when it arrived (zero before its first announcement): under lock step it is
/// delivered only once this station has passed that time.
struct Queued<M> {
    event: LinkEvent<M>,
    sender_finished: Duration,
}

impl<M> Queued<M> {
    /// May be delivered to a station that may see what its peers sent before `released`?
    fn ready(&self, released: Duration) -> bool {
        !matches!(self.event, LinkEvent::Message(_)) || self.sender_finished < released
    }
}

/// No lock step: every message is delivered at once.
const RELEASE_ALL: u64 = u64::MAX;

impl<M> Inbox<M> {
    fn push(&mut self, event: LinkEvent<M>, counters: &Counters) {
        self.push_stamped(event, Duration::ZERO, counters);
    }

    fn push_stamped(
        &mut self,
        event: LinkEvent<M>,
        sender_finished: Duration,
        counters: &Counters,
    ) {
        if self.events.len() >= self.limit.max(1) {
            match self
                .events
                .iter()
                .position(|e| matches!(e.event, LinkEvent::Message(_)))
            {
                Some(oldest) => {
                    self.events.remove(oldest);
                    add(&counters.dropped, 1);
                }
                // Only joins and leaves are waiting: a new message is the one to drop.
                None if matches!(event, LinkEvent::Message(_)) => {
                    add(&counters.dropped, 1);
                    return;
                }
                None => {}
            }
        }
        self.events.push_back(Queued {
            event,
            sender_finished,
        });
    }

    /// The events that may be delivered when messages sent before `released_us` may; the
    /// others stay, in order.
    fn take_ready(&mut self, released_us: u64) -> Vec<LinkEvent<M>> {
        if released_us == RELEASE_ALL {
            return self.events.drain(..).map(|q| q.event).collect();
        }
        let released = Duration::from_micros(released_us);
        let (ready, held): (VecDeque<_>, VecDeque<_>) =
            self.events.drain(..).partition(|q| q.ready(released));
        self.events = held;
        ready.into_iter().map(|q| q.event).collect()
    }
}

/// Why a [`ZenohLink`] could not open or send.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LinkError {
    #[error("Zenoh config: {0}")]
    Config(String),
    #[error("Zenoh: {0}")]
    Zenoh(String),
    #[error("cannot encode the {topic} message as JSON: {detail}")]
    Encode { topic: &'static str, detail: String },
    #[error("the {topic} message is from swarm/station {found:?}, this link is {own:?}")]
    NotOwnMessage {
        topic: &'static str,
        found: String,
        own: String,
    },
}

fn zenoh_error(what: &str) -> impl Fn(zenoh::Error) -> LinkError + '_ {
    move |e| LinkError::Zenoh(format!("{what}: {e}"))
}

/// The Zenoh session config for `settings`.
pub fn session_config(settings: &LinkSettings) -> Result<zenoh::Config, LinkError> {
    let mut config = zenoh::Config::default();
    let mut set = |key: &str, value: String| {
        config
            .insert_json5(key, &value)
            .map_err(|e| LinkError::Config(format!("{key} = {value}: {e}")))
    };
    set("mode", json(settings.mode.as_str()))?;
    if !settings.listen.is_empty() {
        set("listen/endpoints", json(&settings.listen))?;
    }
    set("connect/endpoints", json(&settings.connect))?;
    // A peer that is not there yet is tried again soon: stations start in any order.
    set(
        "connect/retry",
        r#"{"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2}"#.into(),
    )?;
    set(
        "scouting/multicast/enabled",
        json(&settings.multicast_scouting),
    )?;
    set(
        "scouting/multicast/interface",
        json(settings.multicast_interface.as_str()),
    )?;
    Ok(config)
}

/// A value as JSON (valid JSON5) for Zenoh's config.
fn json<T: Serialize + ?Sized>(value: &T) -> String {
    // Strings, booleans and lists of strings always serialise.
    serde_json::to_string(value).unwrap_or_default()
}

/// One station's session on the swarm's key space. See the module docs.
pub struct ZenohLink<M: BusMessage> {
    swarm: String,
    station: String,
    publishers: HashMap<&'static str, Publisher<'static>>,
    inbox: Arc<Mutex<Inbox<M>>>,
    counters: Arc<Counters>,
    board: Arc<SharedBoard>,
    /// Under lock step, messages their senders sent before this simulated time (µs) may be
    /// delivered; [`RELEASE_ALL`] otherwise.
    released_us: Arc<AtomicU64>,
    // Declared for their side effects; dropped (undeclared) before the session closes.
    _messages: Subscriber<()>,
    _presence: Subscriber<()>,
    token: Option<LivelinessToken>,
    session: Session,
    opened: std::time::Instant,
    _message: PhantomData<fn() -> M>,
}

impl<M: BusMessage> ZenohLink<M> {
    /// Open the session and declare the token and subscribers. See the module docs.
    pub fn open(settings: &LinkSettings) -> Result<Self, LinkError> {
        for (what, name) in [
            ("swarm name", &settings.swarm),
            ("station name", &settings.station),
        ] {
            crate::config::zenoh::check_key_chunk(what, name).map_err(LinkError::Config)?;
        }
        let config = session_config(settings)?;
        let session = zenoh::open(config)
            .wait()
            .map_err(zenoh_error("cannot open the session"))?;
        let inbox = Arc::new(Mutex::new(Inbox {
            events: VecDeque::new(),
            limit: settings.inbox_limit,
            warned: HashSet::new(),
        }));
        let counters = Arc::new(Counters::default());
        let board = Arc::new(SharedBoard {
            board: Mutex::new(LockstepBoard::new(&settings.station, &[])),
            changed: Condvar::new(),
        });

        let messages = {
            let (inbox, counters, board) = (inbox.clone(), counters.clone(), board.clone());
            let (swarm, own) = (settings.swarm.clone(), settings.station.clone());
            session
                .declare_subscriber(keys::swarm_messages(&settings.swarm))
                .allowed_origin(Locality::Remote)
                .callback(move |sample| {
                    on_message::<M>(&swarm, &own, &sample, &inbox, &counters, &board)
                })
                .wait()
                .map_err(zenoh_error("cannot subscribe to the swarm's messages"))?
        };
        let presence = {
            let (inbox, counters, board) = (inbox.clone(), counters.clone(), board.clone());
            let (swarm, own) = (settings.swarm.clone(), settings.station.clone());
            session
                .liveliness()
                .declare_subscriber(keys::swarm_presence(&settings.swarm))
                .history(true)
                .callback(move |sample| {
                    on_presence(&swarm, &own, &sample, &inbox, &counters, &board)
                })
                .wait()
                .map_err(zenoh_error("cannot subscribe to the swarm's stations"))?
        };
        let token = session
            .liveliness()
            .declare_token(keys::presence_key(&settings.swarm, &settings.station))
            .wait()
            .map_err(zenoh_error(
                "cannot declare this station's liveliness token",
            ))?;
        Ok(Self {
            swarm: settings.swarm.clone(),
            station: settings.station.clone(),
            publishers: HashMap::new(),
            inbox,
            counters,
            board,
            released_us: Arc::new(AtomicU64::new(RELEASE_ALL)),
            _messages: messages,
            _presence: presence,
            token: Some(token),
            session,
            opened: std::time::Instant::now(),
            _message: PhantomData,
        })
    }

    /// This station's name.
    pub fn station(&self) -> &str {
        &self.station
    }

    /// The swarm's name.
    pub fn swarm(&self) -> &str {
        &self.swarm
    }

    /// The Zenoh session (its id, its peers: `session.info()`).
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// Counts since the link opened.
    pub fn traffic(&self) -> Traffic {
        self.counters.snapshot()
    }

    /// Put `message` on its key. See the module docs.
    pub fn publish(&mut self, message: &M) -> Result<(), LinkError> {
        let topic = message.topic();
        if message.station() != self.station || message.swarm() != self.swarm {
            return Err(LinkError::NotOwnMessage {
                topic,
                found: format!("{}/{}", message.swarm(), message.station()),
                own: format!("{}/{}", self.swarm, self.station),
            });
        }
        let payload = serde_json::to_vec(message).map_err(|e| LinkError::Encode {
            topic,
            detail: e.to_string(),
        })?;
        let publisher = match self.publishers.entry(topic) {
            std::collections::hash_map::Entry::Occupied(p) => p.into_mut(),
            std::collections::hash_map::Entry::Vacant(slot) => {
                keys::check_topic(topic).map_err(LinkError::Config)?;
                let publisher = self
                    .session
                    .declare_publisher(keys::message_key(&self.swarm, &self.station, topic))
                    .encoding(Encoding::APPLICATION_JSON)
                    .congestion_control(CongestionControl::Drop)
                    .wait()
                    .map_err(zenoh_error("cannot declare a publisher"))?;
                slot.insert(publisher)
            }
        };
        let bytes = payload.len();
        match publisher.put(payload).wait() {
            Ok(()) => {
                add(&self.counters.sent_messages, 1);
                add(&self.counters.sent_bytes, bytes);
                Ok(())
            }
            Err(e) => {
                add(&self.counters.send_errors, 1);
                Err(LinkError::Zenoh(format!(
                    "cannot put the {topic} message: {e}"
                )))
            }
        }
    }

    /// Every event since the previous call, oldest first; never blocks on the network.
    ///
    /// Under lock step ([`ZenohLink::lockstep`]) a message waits until this station has
    /// passed the time its sender had last announced when it arrived.
    pub fn receive(&mut self) -> Vec<LinkEvent<M>> {
        let released = self.released_us.load(Ordering::Acquire);
        lock(&self.inbox).take_ready(released)
    }

    /// This station's lock-step handle (see the module docs), expecting the stations
    /// `expected` besides any that announce a time.
    pub fn lockstep(&self, expected: &[String]) -> Result<Lockstep, LinkError> {
        lock(&self.board.board).expect(expected);
        // Nothing a peer sends is delivered before this station has finished its first step.
        self.released_us.store(0, Ordering::Release);
        let publisher = self
            .session
            .declare_publisher(keys::message_key(&self.swarm, &self.station, CLOCK_TOPIC))
            .encoding(Encoding::APPLICATION_JSON)
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(zenoh_error("cannot declare the clock publisher"))?;
        Ok(Lockstep {
            swarm: self.swarm.clone(),
            station: self.station.clone(),
            board: self.board.clone(),
            counters: self.counters.clone(),
            released_us: self.released_us.clone(),
            publisher,
            announced: None,
        })
    }
}

/// A station's side of a lock-stepped simulation over its [`ZenohLink`]: announce the
/// simulated time finished, wait for the peers. Drop it before its link.
pub struct Lockstep {
    swarm: String,
    station: String,
    board: Arc<SharedBoard>,
    counters: Arc<Counters>,
    released_us: Arc<AtomicU64>,
    publisher: Publisher<'static>,
    announced: Option<Duration>,
}

impl Lockstep {
    /// Announce that this station has finished simulated time `t`.
    pub fn announce(&mut self, t: Duration) -> Result<(), LinkError> {
        let announcement = ClockAnnouncement {
            swarm: self.swarm.clone(),
            station: self.station.clone(),
            finished_us: u64::try_from(t.as_micros()).unwrap_or(u64::MAX),
        };
        self.publisher
            .put(json(&announcement))
            .wait()
            .map_err(|e| LinkError::Zenoh(format!("cannot put the clock announcement: {e}")))?;
        self.announced = Some(t);
        Ok(())
    }

    /// Wait until every expected peer has joined, at most `patience`: those still missing.
    pub fn wait_for_peers(&self, patience: Duration) -> Vec<String> {
        self.wait_until(patience, |b| b.missing_at_start())
    }

    /// Wait until no peer holds simulated time `t` (every one finished it or left), at most
    /// `patience`; while waiting, the last announcement is repeated every `repeat` (a
    /// peer that joined late hears it). Returns the peers still holding. From then on the
    /// link delivers what peers sent up to `t`, and nothing they sent after.
    pub fn wait_for_time(
        &mut self,
        t: Duration,
        patience: Duration,
        repeat: Duration,
    ) -> Vec<String> {
        let started = Instant::now();
        loop {
            let slice = repeat.min(patience.saturating_sub(started.elapsed()));
            let holding = self.wait_until(slice, |b| b.holding(t));
            if holding.is_empty() || started.elapsed() >= patience {
                let t_us = u64::try_from(t.as_micros()).unwrap_or(RELEASE_ALL - 1);
                self.released_us.store(t_us, Ordering::Release);
                return holding;
            }
            if let Some(last) = self.announced {
                // A failed repeat is retried at the next slice.
                let _ = self.announce(last);
            }
        }
    }

    /// The link's counts so far (its swarm messages; announcements are not counted).
    pub fn traffic(&self) -> Traffic {
        self.counters.snapshot()
    }

    /// Stop waiting for `station` (it stalled): never waited for again.
    pub fn give_up_on(&self, station: &str) {
        self.board.update(|b| b.give_up_on(station));
    }

    /// Stations that left the swarm (or were given up on) so far.
    pub fn gone(&self) -> Vec<String> {
        lock(&self.board.board).gone().map(str::to_string).collect()
    }

    fn wait_until(
        &self,
        patience: Duration,
        blocking: impl Fn(&LockstepBoard) -> Vec<String>,
    ) -> Vec<String> {
        let deadline = Instant::now() + patience;
        let mut board = lock(&self.board.board);
        loop {
            let holding = blocking(&board);
            let left = deadline.saturating_duration_since(Instant::now());
            if holding.is_empty() || left.is_zero() {
                return holding;
            }
            board = self
                .board
                .changed
                .wait_timeout(board, left)
                .map(|(guard, _)| guard)
                .unwrap_or_else(|poisoned| poisoned.into_inner().0);
        }
    }
}

impl<M: BusMessage> Drop for ZenohLink<M> {
    fn drop(&mut self) {
        tracing::info!(
            "swarm bus {}/{}: {}",
            self.swarm,
            self.station,
            self.traffic().summary(self.opened.elapsed().as_secs_f64())
        );
        if let Some(token) = self.token.take() {
            let _ = token.undeclare().wait();
        }
        self.publishers.clear();
        let _ = self.session.close().wait();
    }
}

/// A sample on the swarm's messages: decode it, check it names the key's station and topic,
/// queue it.
fn on_message<M: BusMessage>(
    swarm: &str,
    own: &str,
    sample: &Sample,
    inbox: &Mutex<Inbox<M>>,
    counters: &Counters,
    board: &SharedBoard,
) {
    if sample.kind() != SampleKind::Put {
        return;
    }
    let key = sample.key_expr().as_str();
    let payload = sample.payload().to_bytes();
    if let Ok(k) = keys::parse_message_key(swarm, key) {
        if k.topic == CLOCK_TOPIC {
            match serde_json::from_slice::<ClockAnnouncement>(&payload) {
                Ok(a) if a.swarm == swarm && a.station == k.station && a.station != own => {
                    board.update(|b| b.finished(&a.station, Duration::from_micros(a.finished_us)))
                }
                Ok(_) => reject(
                    inbox,
                    counters,
                    key,
                    &format!("key {key:?}: the clock announcement names another swarm or station"),
                ),
                Err(e) => reject(
                    inbox,
                    counters,
                    key,
                    &format!("key {key:?}: the payload is not a clock announcement: {e}"),
                ),
            }
            return;
        }
    }
    let decoded = keys::parse_message_key(swarm, key).and_then(|k| {
        let message: M = serde_json::from_slice(&payload)
            .map_err(|e| format!("key {key:?}: the payload is not a flockd message: {e}"))?;
        if message.swarm() != swarm || message.station() != k.station || message.topic() != k.topic
        {
            return Err(format!(
                "key {key:?} carries a {} message of station {:?} in swarm {:?}",
                message.topic(),
                message.station(),
                message.swarm()
            ));
        }
        Ok((k.station.to_string(), message))
    });
    match decoded {
        // Another session using this station's name: never delivered as another station.
        Ok((station, _)) if station == own => reject(inbox, counters, key, &format!(
            "key {key:?}: another session publishes as this station ({own:?}); give every station its own swarm.station"
        )),
        Ok((_, message)) => {
            add(&counters.received_messages, 1);
            add(&counters.received_bytes, payload.len());
            let sender_finished = lock(&board.board)
                .finished_by(message.station())
                .unwrap_or_default();
            lock(inbox).push_stamped(LinkEvent::Message(message), sender_finished, counters);
        }
        Err(why) => reject(inbox, counters, key, &why),
    }
}

/// Count a rejected payload; log it once per sending station (the key's third chunk).
fn reject<M>(inbox: &Mutex<Inbox<M>>, counters: &Counters, key: &str, why: &str) {
    add(&counters.rejected, 1);
    let sender = key.split('/').nth(2).unwrap_or(key).to_string();
    if lock(inbox).warned.insert(sender) {
        tracing::warn!(
            "swarm bus: ignored a message: {why} (further ones from there are counted, not logged)"
        );
    }
}

/// A liveliness sample: a station's token appeared or went.
fn on_presence<M>(
    swarm: &str,
    own: &str,
    sample: &Sample,
    inbox: &Mutex<Inbox<M>>,
    counters: &Counters,
    board: &SharedBoard,
) {
    let key = sample.key_expr().as_str();
    let station = match keys::parse_presence_key(swarm, key) {
        Ok(s) if s == own => return,
        Ok(s) => s.to_string(),
        Err(why) => {
            tracing::warn!("swarm bus: ignored a liveliness token: {why}");
            return;
        }
    };
    let event = match sample.kind() {
        SampleKind::Put => LinkEvent::Joined(station),
        SampleKind::Delete => LinkEvent::Left(station),
    };
    board.update(|b| match &event {
        LinkEvent::Joined(s) => b.joined(s),
        LinkEvent::Left(s) => b.left(s),
        LinkEvent::Message(_) => {}
    });
    lock(inbox).push(event, counters);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> LinkSettings {
        LinkSettings {
            swarm: "w".into(),
            station: "a".into(),
            mode: ZenohMode::Peer,
            listen: vec!["tcp/127.0.0.1:0".into()],
            connect: vec!["tcp/127.0.0.1:7999".into()],
            multicast_scouting: false,
            multicast_interface: "lo".into(),
            inbox_limit: 4,
        }
    }

    #[test]
    fn the_session_config_carries_the_settings() {
        let c = session_config(&settings()).unwrap();
        assert_eq!(c.get_json("mode").unwrap(), "\"peer\"");
        assert_eq!(
            c.get_json("listen/endpoints").unwrap(),
            "[\"tcp/127.0.0.1:0\"]"
        );
        assert_eq!(
            c.get_json("connect/endpoints").unwrap(),
            "[\"tcp/127.0.0.1:7999\"]"
        );
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(
            c.get_json("scouting/multicast/interface").unwrap(),
            "\"lo\""
        );
        let bad = LinkSettings {
            connect: vec!["nonsense".into()],
            ..settings()
        };
        assert!(matches!(session_config(&bad), Err(LinkError::Config(_))));
    }

    #[test]
    fn the_traffic_summary_gives_rates() {
        let t = Traffic {
            sent_messages: 10,
            sent_bytes: 1000,
            received_messages: 4,
            received_bytes: 800,
            ..Traffic::default()
        };
        let line = t.summary(2.0);
        assert!(
            line.starts_with("2.0 s: sent 10 messages (5/s), 1000 bytes (500 B/s)"),
            "{line}"
        );
        assert!(
            line.contains("received 4 messages (2/s), 800 bytes (400 B/s)"),
            "{line}"
        );
    }

    #[test]
    fn a_full_inbox_drops_the_oldest_message_and_keeps_presence() {
        let counters = Counters::default();
        let mut inbox = Inbox::<u32> {
            events: VecDeque::new(),
            limit: 3,
            warned: HashSet::new(),
        };
        inbox.push(LinkEvent::Joined("b".into()), &counters);
        for m in 0..4 {
            inbox.push(LinkEvent::Message(m), &counters);
        }
        assert_eq!(
            inbox
                .events
                .iter()
                .map(|q| q.event.clone())
                .collect::<Vec<_>>(),
            vec![
                LinkEvent::Joined("b".into()),
                LinkEvent::Message(2),
                LinkEvent::Message(3)
            ]
        );
        inbox.push(LinkEvent::Left("b".into()), &counters);
        inbox.push(LinkEvent::Left("c".into()), &counters);
        inbox.push(LinkEvent::Left("d".into()), &counters);
        assert!(inbox
            .events
            .iter()
            .all(|q| !matches!(q.event, LinkEvent::Message(_))));
        inbox.push(LinkEvent::Message(9), &counters);
        assert_eq!(inbox.events.len(), 4);
        assert_eq!(counters.snapshot().dropped, 5);
    }

    #[test]
    fn under_lock_step_a_message_waits_until_its_senders_step_is_passed() {
        let counters = Counters::default();
        let mut inbox = Inbox::<u32> {
            events: VecDeque::new(),
            limit: 16,
            warned: HashSet::new(),
        };
        let ms = Duration::from_millis;
        // Sent in the sender's first step (before it announced anything), then in its
        // second (after it announced 1 ms), and a join.
        inbox.push_stamped(LinkEvent::Message(1), Duration::ZERO, &counters);
        inbox.push_stamped(LinkEvent::Message(2), ms(1), &counters);
        inbox.push(LinkEvent::Joined("c".into()), &counters);
        // Before this station's first step is done: only the join.
        assert_eq!(inbox.take_ready(0), vec![LinkEvent::Joined("c".into())]);
        assert_eq!(inbox.take_ready(1_000), vec![LinkEvent::Message(1)]);
        assert_eq!(inbox.take_ready(1_000), vec![]);
        assert_eq!(inbox.take_ready(2_000), vec![LinkEvent::Message(2)]);
        inbox.push_stamped(LinkEvent::Message(3), ms(5), &counters);
        assert_eq!(inbox.take_ready(RELEASE_ALL), vec![LinkEvent::Message(3)]);
    }
}
