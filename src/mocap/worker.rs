//! A [`MocapSource`] fed by socket threads (the edge: I/O and the wall clock live here).
//!
//! Contract: each system's client runs as one or more blocking loops on their own threads
//! (`std::thread`, named `mocap-<system>`), decoding with the pure decoders and handing
//! [`WorkerEvent`]s over a bounded channel. [`ThreadedSource::poll`] never blocks: it drains
//! the channel and runs each frame through the [`Pipeline`]. Loops check
//! [`WorkerContext::should_stop`] between blocking calls (socket read timeouts ≤ 50 ms while
//! streaming); dropping the source stops and joins them, which can take as long as a
//! handshake step in progress (connect 1 s, a command reply 2 s). A lost connection is not an error of `poll`
//! (the loop reconnects; see [`SourceStatistics::connected`]); a loop that gives up for good
//! sends [`WorkerEvent::Fatal`], after which `poll` returns the error.
//!
//! Each loop is one link (one server) with its own status in
//! [`SourceStatistics::links`]: a link's `Connected` clears its current error, its
//! `Disconnected`/`Malformed`/`Warning` set it. The source is `connected` only while every
//! link is, so one server down leaves the source steadily not connected (and the other
//! link steadily connected) however often the dead one is retried.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::pipeline::{LinkStatistics, Pipeline, RawFrame, SourceStatistics};
use super::{MocapError, MocapFrame, MocapSource};

/// Frames buffered between a socket thread and `poll` (10 s at 100 Hz).
const CHANNEL_CAPACITY: usize = 1024;

/// What a socket thread reports.
#[derive(Debug, Clone, PartialEq)]
pub enum WorkerEvent {
    Frame(RawFrame),
    /// A datagram or packet that did not decode (what and where).
    Malformed(String),
    Connected(String),
    Disconnected(String),
    /// A problem that does not stop the stream (e.g. a configured name the server does not
    /// have): becomes the link's current error until it reconnects.
    Warning(String),
    /// The loop gave up (e.g. the local socket cannot be bound).
    Fatal(String),
}

/// Handle a socket thread uses to report and to learn when to stop.
#[derive(Debug, Clone)]
pub struct WorkerContext {
    tx: SyncSender<(usize, WorkerEvent)>,
    /// This loop's index in the source's links.
    link: usize,
    stop: Arc<AtomicBool>,
    overflowed: Arc<AtomicU64>,
    run_start: Instant,
}

impl WorkerContext {
    pub fn should_stop(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// Time since the start of the run (the `received_at` clock).
    pub fn now(&self) -> Duration {
        self.run_start.elapsed()
    }

    /// Report an event. Frames are dropped (and counted) when the channel is full; other
    /// events wait for room. Returns false when the source is gone.
    pub fn send(&self, event: WorkerEvent) -> bool {
        match self.tx.try_send((self.link, event)) {
            Ok(()) => true,
            Err(TrySendError::Full((_, WorkerEvent::Frame(_)))) => {
                self.overflowed.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(TrySendError::Full(other)) => self.tx.send(other).is_ok(),
            Err(TrySendError::Disconnected(_)) => false,
        }
    }

    /// The connect → stream → reconnect loop of a networked source: runs `session` until it
    /// returns `Ok` (asked to stop) or the source is gone; after each failure reports
    /// `Disconnected("<peer>: <error>")` and waits `retry` before the next attempt.
    pub fn reconnect_loop(
        &self,
        peer: &str,
        retry: Duration,
        mut session: impl FnMut() -> Result<(), String>,
    ) {
        while !self.should_stop() {
            match session() {
                Ok(()) => return,
                Err(e) => {
                    if !self.send(WorkerEvent::Disconnected(format!("{peer}: {e}"))) {
                        return;
                    }
                    self.sleep(retry);
                }
            }
        }
    }

    /// Sleep up to `d`, waking early when asked to stop.
    pub fn sleep(&self, d: Duration) {
        let end = Instant::now() + d;
        while !self.should_stop() {
            let left = end.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            std::thread::sleep(left.min(Duration::from_millis(20)));
        }
    }
}

/// A loop body run on its own thread.
pub type WorkerLoop = Box<dyn FnOnce(WorkerContext) + Send + 'static>;

/// The `MocapSource` over one or more socket threads.
pub struct ThreadedSource {
    name: String,
    rx: Receiver<(usize, WorkerEvent)>,
    pipeline: Pipeline,
    /// Per link: its status and the sequence number of its current error.
    links: Vec<(LinkStatistics, u64)>,
    error_sequence: u64,
    stop: Arc<AtomicBool>,
    overflowed: Arc<AtomicU64>,
    threads: Vec<JoinHandle<()>>,
    fatal: Option<String>,
}

impl ThreadedSource {
    /// Start `loops` (one thread each) feeding `pipeline`; links are named after the
    /// source (`name`, or `name #i` when there are several).
    pub fn spawn(
        name: String,
        pipeline: Pipeline,
        run_start: Instant,
        loops: Vec<WorkerLoop>,
    ) -> Result<Self, MocapError> {
        let count = loops.len();
        let named = loops
            .into_iter()
            .enumerate()
            .map(|(i, l)| {
                let link = if count == 1 {
                    name.clone()
                } else {
                    format!("{name} #{i}")
                };
                (link, l)
            })
            .collect();
        Self::spawn_links(name, pipeline, run_start, named)
    }

    /// Start one thread per `(link name, loop)` feeding `pipeline`.
    pub fn spawn_links(
        name: String,
        pipeline: Pipeline,
        run_start: Instant,
        loops: Vec<(String, WorkerLoop)>,
    ) -> Result<Self, MocapError> {
        let (tx, rx) = mpsc::sync_channel(CHANNEL_CAPACITY);
        let stop = Arc::new(AtomicBool::new(false));
        let overflowed = Arc::new(AtomicU64::new(0));
        let mut source = Self {
            name: name.clone(),
            rx,
            pipeline,
            links: loops
                .iter()
                .map(|(link, _)| {
                    let status = LinkStatistics {
                        name: link.clone(),
                        ..LinkStatistics::default()
                    };
                    (status, 0)
                })
                .collect(),
            error_sequence: 0,
            stop: stop.clone(),
            overflowed: overflowed.clone(),
            threads: Vec::new(),
            fatal: None,
        };
        let system = name
            .split_whitespace()
            .next()
            .unwrap_or("source")
            .to_string();
        for (link, (_, body)) in loops.into_iter().enumerate() {
            let ctx = WorkerContext {
                tx: tx.clone(),
                link,
                stop: stop.clone(),
                overflowed: overflowed.clone(),
                run_start,
            };
            let handle = std::thread::Builder::new()
                .name(format!("mocap-{system}"))
                .spawn(move || body(ctx))
                .map_err(|e| MocapError::Io {
                    source_name: name.clone(),
                    detail: format!("cannot start the socket thread: {e}"),
                })?;
            source.threads.push(handle);
        }
        Ok(source)
    }
}

impl ThreadedSource {
    fn set_link_error(&mut self, link: usize, detail: String) {
        self.error_sequence += 1;
        if let Some((status, sequence)) = self.links.get_mut(link) {
            status.last_error = Some(detail);
            *sequence = self.error_sequence;
        }
    }

    /// The source-level status from the links (see module docs).
    fn summarise_links(&mut self) {
        let s = self.pipeline.statistics_mut();
        s.connected = !self.links.is_empty() && self.links.iter().all(|(l, _)| l.connected);
        s.connects = self.links.iter().map(|(l, _)| l.connects).sum();
        s.last_error = self
            .links
            .iter()
            .filter(|(l, _)| l.last_error.is_some())
            .max_by_key(|(_, sequence)| *sequence)
            .and_then(|(l, _)| l.last_error.clone());
        s.links = self.links.iter().map(|(l, _)| l.clone()).collect();
    }
}

impl MocapSource for ThreadedSource {
    fn name(&self) -> &str {
        &self.name
    }

    fn poll(&mut self, now: Duration) -> Result<Vec<MocapFrame>, MocapError> {
        let mut out = Vec::new();
        loop {
            let (link, event) = match self.rx.try_recv() {
                Ok(received) => received,
                Err(mpsc::TryRecvError::Empty) => break,
                Err(mpsc::TryRecvError::Disconnected) => {
                    if self.fatal.is_none() && !self.threads.is_empty() {
                        self.fatal = Some("the socket thread ended".into());
                    }
                    break;
                }
            };
            match event {
                WorkerEvent::Frame(raw) => out.extend(self.pipeline.process(raw, now)),
                WorkerEvent::Malformed(detail) => {
                    self.pipeline.statistics_mut().malformed += 1;
                    self.set_link_error(link, detail);
                }
                WorkerEvent::Warning(detail) => self.set_link_error(link, detail),
                WorkerEvent::Connected(_) => {
                    if let Some((status, _)) = self.links.get_mut(link) {
                        status.connected = true;
                        status.connects += 1;
                        status.last_error = None;
                    }
                }
                WorkerEvent::Disconnected(detail) => {
                    if let Some((status, _)) = self.links.get_mut(link) {
                        status.connected = false;
                        status.last_disconnect = Some(detail.clone());
                    }
                    self.set_link_error(link, detail);
                }
                WorkerEvent::Fatal(detail) => self.fatal = Some(detail),
            }
        }
        self.summarise_links();
        self.pipeline.statistics_mut().overflowed = self.overflowed.load(Ordering::Relaxed);
        match &self.fatal {
            Some(detail) if out.is_empty() => Err(MocapError::Disconnected {
                source_name: self.name.clone(),
                detail: detail.clone(),
            }),
            _ => Ok(out),
        }
    }

    fn statistics(&self) -> Option<SourceStatistics> {
        Some(self.pipeline.statistics().clone())
    }
}

impl Drop for ThreadedSource {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        // Unblock a thread waiting for channel room.
        while self.rx.try_recv().is_ok() {}
        for handle in self.threads.drain(..) {
            let _ = handle.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mocap::config::{FrameConfig, ValidationConfig};
    use crate::mocap::frame_convert::SystemFrameDefaults;

    fn pipeline() -> Pipeline {
        Pipeline::new(
            "test",
            &[],
            &FrameConfig::default(),
            SystemFrameDefaults {
                up_axis: crate::mocap::config::UpAxis::Z,
                units: crate::mocap::config::LengthUnit::M,
            },
            &ValidationConfig::default(),
        )
        .unwrap()
    }

    /// Poll until `cond` holds (a bound against a hang, not a timing assertion).
    fn poll_until(source: &mut ThreadedSource, cond: impl Fn(&SourceStatistics) -> bool) {
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            source.poll(Duration::ZERO).unwrap();
            let stats = source.statistics().unwrap();
            if cond(&stats) {
                return;
            }
            assert!(Instant::now() < deadline, "never reached: {stats:?}");
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    #[test]
    fn one_link_down_keeps_the_source_steadily_not_connected_and_a_reconnect_clears_its_error() {
        let (step, steps) = mpsc::channel::<WorkerEvent>();
        let up: WorkerLoop = Box::new(|ctx| {
            ctx.send(WorkerEvent::Connected("a".into()));
            while !ctx.should_stop() {
                ctx.sleep(Duration::from_millis(5));
            }
        });
        let flaky: WorkerLoop = Box::new(move |ctx| {
            while let Ok(event) = steps.recv() {
                ctx.send(event);
            }
            while !ctx.should_stop() {
                ctx.sleep(Duration::from_millis(5));
            }
        });
        let mut source = ThreadedSource::spawn_links(
            "vrpn a,b".into(),
            pipeline(),
            Instant::now(),
            vec![("a:3883".into(), up), ("b:3883".into(), flaky)],
        )
        .unwrap();
        for k in 1..=3 {
            step.send(WorkerEvent::Disconnected(format!("b:3883: refused {k}")))
                .unwrap();
            let want = format!("b:3883: refused {k}");
            poll_until(&mut source, |s| {
                s.links[0].connected && s.links[1].last_error.as_deref() == Some(want.as_str())
            });
            let s = source.statistics().unwrap();
            assert!(!s.connected, "one server down: not connected ({k})");
            assert!(!s.links[1].connected);
            assert_eq!(
                (s.links[0].name.as_str(), s.links[0].connects),
                ("a:3883", 1)
            );
            assert_eq!(s.last_error.as_deref(), Some(want.as_str()));
        }
        step.send(WorkerEvent::Connected("b".into())).unwrap();
        poll_until(&mut source, |s| s.links[1].connected);
        let s = source.statistics().unwrap();
        assert!(s.connected);
        assert_eq!(s.connects, 2);
        assert_eq!(s.last_error, None, "the reconnect cleared the error");
        assert_eq!(s.links[1].last_error, None);
        assert_eq!(
            s.links[1].last_disconnect.as_deref(),
            Some("b:3883: refused 3")
        );
        // A warning on one link is that link's current error, and the source's.
        step.send(WorkerEvent::Warning("b:3883: tracker \"cf7\" ...".into()))
            .unwrap();
        poll_until(&mut source, |s| s.last_error.is_some());
        let s = source.statistics().unwrap();
        assert!(s.connected && s.links[1].last_error.is_some() && s.links[0].last_error.is_none());
        drop(step);
    }
}
