//! The edges behind one exchange step: what every driver does around `Station::step`.
//!
//! [`Edges`] owns one transport per configured radio (indexed like `[[radios]]`), the mocap
//! source and the recording sink. [`Edges::step`] is the one step every live driver runs:
//!
//! ```text
//! inputs = mocap frames + the outcomes of the previous step's packets + operator commands
//!          + the plans the planner finished
//! record(frames, inputs, commands)        // /mocap/frames, /mocap/poses, /station/inputs, …
//! outputs = station.step(now, inputs)     // inputs also: what the swarm bus received
//! publish(outputs.swarm)                  // to the swarm's other stations, if any
//! record(events)                          // /station/events
//! if outputs.plan_request: planner.submit(it)   // drive::plan_worker
//! for packet in outputs.packets: outcome = transports[packet.radio].send(now, …); batch it
//! every 100 ms: record the packet batches      // /radio/<name>/packets
//! ```
//!
//! The outcomes are kept for the next step's inputs, so the core sees exactly what the
//! recording holds and `flockd replay` reproduces the run. Transport errors become
//! `LinkOutcome::Error` (the core counts them as no-acks), never a failed step. A recording
//! error never loses a packet either: the step completes, recording stops, and the error
//! waits in [`Edges::take_record_error`] (`sim` then fails the run; `fly` flies on, and its
//! writer thread reports the error at the end).
//!
//! Recording: [`RecordSink::File`] writes on the calling thread; [`RecordSink::Writer`] hands
//! [`RecordItem`]s to a writer thread ([`write_items`]) so a slow disk never delays a packet;
//! [`RecordSink::Thread`] does the same through a bounded queue (the simulation waits for
//! its writer instead of queueing without bound).
//! Both go through [`RecordItem::write_to`], so both drivers write the same topics with the
//! same types.

use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Duration;

use crate::config::FlockdConfig;
use crate::drive::plan_worker::PlanWorker;
use crate::live::LiveFeed;
use crate::mocap::{MocapError, MocapSource};
use crate::model::MocapFrame;
use crate::model::{Destination, SendOutcome};
use crate::record::names::RunNames;
use crate::record::view::{DroneLinkCounters, SwarmView, VIEW_PERIOD};
use crate::record::{
    topics, BatchedPacket, DriverMessage, InputsBatch, InputsMessage, OperatorMessage, PacketBatch,
    Publisher, RadioStatsMessage, RecordError, Recorder, INPUTS_BATCH_PERIOD, PACKET_BATCH_PERIOD,
};
use crate::station::{
    LinkOutcome, OperatorCommand, PacketOutcome, Station, StationEvent, StationInputs,
    StationOutputs,
};
use crate::swarm::{BusEvent, ReceivedSwarmMessage, SwarmBus};
use crate::transport::Transport;

/// How often each radio's transport counters are recorded.
pub const RADIO_STATS_PERIOD: Duration = Duration::from_secs(1);

/// One message for the recording, with its station time.
#[derive(Debug, Clone)]
pub enum RecordItem {
    /// The driver description, at t = 0 (`/station/driver`).
    Driver(DriverMessage),
    /// A mocap frame as received: `/mocap/frames` (the Foxglove view derives poses).
    Frame(Duration, MocapFrame),
    Inputs(Duration, InputsMessage),
    Event(Duration, StationEvent),
    Operator(Duration, OperatorMessage),
    /// The packets of one radio since the previous batch, on `/radio/<name>/packets`.
    Packets(Duration, PacketBatch),
    RadioStats(Duration, RadioStatsMessage),
    /// The pre-flight report (`fly`), on `/station/preflight`.
    Preflight(Duration, super::preflight::PreflightMessage),
    /// Every drone's link counters, by drone index (not a topic of its own: the view shows
    /// them in `/drones/<name>/status`).
    Links(Duration, Vec<DroneLinkCounters>),
    /// The wall time of the next plan's solve: the planner's (`drive::plan_worker`), or the
    /// station step's when the core planned inside it (not a topic of its own: the view
    /// reports it with `/flock/metrics`).
    PlanStepTime(Duration, Duration),
}

impl RecordItem {
    /// Publish this item on its topics, drones and radios named as `names` says.
    fn write_to(&self, recorder: &mut Publisher, names: &RunNames) -> Result<(), RecordError> {
        match self {
            RecordItem::Driver(m) => {
                recorder.write_typed(topics::STATION_DRIVER, Duration::ZERO, m)
            }
            RecordItem::Frame(now, frame) => {
                recorder.write_typed(topics::MOCAP_FRAMES, *now, frame)
            }
            // [`RunRecorder::write`] batches them; alone, a step is a batch of one.
            RecordItem::Inputs(now, m) => recorder.write_typed(
                topics::STATION_INPUTS,
                *now,
                &InputsBatch {
                    steps_ns: vec![u64::try_from(now.as_nanos()).unwrap_or(u64::MAX)],
                    steps: vec![m.clone()],
                },
            ),
            RecordItem::Event(now, e) => {
                let named = names.name_event(e).map_err(|e| RecordError::Encode {
                    topic: topics::STATION_EVENTS.into(),
                    detail: e.to_string(),
                })?;
                recorder.write_typed(topics::STATION_EVENTS, *now, &named)
            }
            RecordItem::Operator(now, m) => recorder.write_typed(topics::OPERATOR, *now, m),
            RecordItem::Packets(now, p) => {
                recorder.write_typed(&topics::radio_packets(&p.radio), *now, p)
            }
            RecordItem::Preflight(now, m) => {
                recorder.write_typed(super::preflight::PREFLIGHT_TOPIC, *now, m)
            }
            RecordItem::RadioStats(now, m) => {
                recorder.write_typed(&topics::radio_stats(&m.radio), *now, m)
            }
            RecordItem::Links(..) | RecordItem::PlanStepTime(..) => Ok(()),
        }
    }
}

/// A run's published topics: the recorded items and their Foxglove view
/// ([`crate::record::view`]), written by both sinks to the recording and/or the live view.
pub struct RunRecorder {
    recorder: Publisher,
    view: SwarmView,
    names: RunNames,
    /// Steps' inputs not yet written (`/station/inputs` batches, [`INPUTS_BATCH_PERIOD`]).
    inputs: InputsBatch,
    /// Times of the first and the last step in `inputs`.
    inputs_span: (Duration, Duration),
}

impl RunRecorder {
    /// Publish a run flown with `config` to `recorder` and/or `live`; `None` when neither.
    pub fn publishing(
        recorder: Option<Recorder>,
        live: Option<LiveFeed>,
        config: &FlockdConfig,
    ) -> Option<Self> {
        (recorder.is_some() || live.is_some())
            .then(|| Self::new(Publisher::new(recorder, live), config))
    }

    /// Publish a run flown with `config` through `publisher`.
    pub fn new(publisher: Publisher, config: &FlockdConfig) -> Self {
        Self {
            recorder: publisher,
            view: SwarmView::new(config),
            names: RunNames::of(config),
            inputs: InputsBatch::default(),
            inputs_span: (Duration::ZERO, Duration::ZERO),
        }
    }

    /// Write an item to its topics, then what the view derives from it.
    pub fn write(&mut self, item: &RecordItem) -> Result<(), RecordError> {
        if let RecordItem::Inputs(now, m) = item {
            // Batched: the step's frames are written already, before the batch.
            if self.inputs.steps.is_empty() {
                self.inputs_span.0 = *now;
            }
            self.inputs_span.1 = *now;
            self.inputs.push(*now, m.clone());
            if now.saturating_sub(self.inputs_span.0) >= INPUTS_BATCH_PERIOD {
                self.write_inputs()?;
            }
            return Ok(());
        }
        item.write_to(&mut self.recorder, &self.names)?;
        match item {
            RecordItem::Frame(now, frame) => self.view.on_frame(&mut self.recorder, *now, frame),
            RecordItem::Event(now, event) => self.view.on_event(&mut self.recorder, *now, event),
            RecordItem::Links(_, links) => {
                self.view.on_links(links);
                Ok(())
            }
            RecordItem::PlanStepTime(_, step) => {
                self.view.on_plan_step_time(*step);
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// Write the batched inputs, stamped with their last step's time.
    fn write_inputs(&mut self) -> Result<(), RecordError> {
        if self.inputs.steps.is_empty() {
            return Ok(());
        }
        let batch = std::mem::take(&mut self.inputs);
        self.recorder
            .write_typed(topics::STATION_INPUTS, self.inputs_span.1, &batch)
    }

    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.recorder.flush()
    }

    /// Write what is batched and close the recording; returns its path (`None`: live
    /// view only).
    pub fn finish(mut self) -> Result<Option<PathBuf>, RecordError> {
        self.write_inputs()?;
        self.recorder.finish()
    }
}

/// Where recorded items go.
pub enum RecordSink {
    /// Written at once on the driver's thread.
    File(Box<RunRecorder>),
    /// Sent to a writer thread running [`write_items`] (`fly`: never blocks).
    Writer(mpsc::Sender<RecordItem>),
    /// Sent to this sink's own writer thread through a bounded queue (`sim`: encoding and
    /// compression run beside the simulation, which waits when the queue is full, so
    /// memory stays bounded however fast it runs).
    /// Items go in batches ([`RECORD_SEND_ITEMS`], or a step's worth once
    /// [`RECORD_SEND_PERIOD`] passed), so the writer is woken once per batch, not per item.
    Thread {
        tx: mpsc::SyncSender<Vec<RecordItem>>,
        /// Items not sent yet, and the time of the last send.
        pending: Vec<RecordItem>,
        sent_at: Duration,
        writer: std::thread::JoinHandle<Result<Option<PathBuf>, RecordError>>,
    },
}

/// Items the [`RecordSink::Thread`] queue holds before the driver waits.
pub const RECORD_QUEUE_ITEMS: usize = 16_384;

/// Items a [`RecordSink::Thread`] sends at once.
pub const RECORD_SEND_ITEMS: usize = 256;

/// At most this much of `now` passes between two sends of a [`RecordSink::Thread`] (the
/// live view waits no longer).
pub const RECORD_SEND_PERIOD: Duration = Duration::from_millis(20);

impl RecordSink {
    /// A sink with its own writer thread writing into `recorder`.
    pub fn spawn(recorder: RunRecorder) -> Result<Self, RecordError> {
        let path = recorder
            .recorder
            .recorder()
            .map(|r| r.path().to_path_buf())
            .unwrap_or_default();
        let (tx, rx) = mpsc::sync_channel(RECORD_QUEUE_ITEMS / RECORD_SEND_ITEMS);
        let writer = std::thread::Builder::new()
            .name("flockd-recorder".into())
            .spawn(move || write_batches(recorder, rx))
            .map_err(|source| RecordError::Io { path, source })?;
        Ok(RecordSink::Thread {
            tx,
            pending: Vec::with_capacity(RECORD_SEND_ITEMS),
            sent_at: Duration::ZERO,
            writer,
        })
    }

    /// The end of a step at `now`: a [`RecordSink::Thread`] sends what it holds once
    /// [`RECORD_SEND_PERIOD`] passed since its last send.
    fn end_step(&mut self, now: Duration) -> Result<(), RecordError> {
        match self {
            RecordSink::Thread {
                pending, sent_at, ..
            } if !pending.is_empty() && now.saturating_sub(*sent_at) >= RECORD_SEND_PERIOD => {
                *sent_at = now;
                self.send_pending()
            }
            _ => Ok(()),
        }
    }

    /// Send the items a [`RecordSink::Thread`] holds.
    fn send_pending(&mut self) -> Result<(), RecordError> {
        let RecordSink::Thread { tx, pending, .. } = self else {
            return Ok(());
        };
        if pending.is_empty() {
            return Ok(());
        }
        let items = std::mem::replace(pending, Vec::with_capacity(RECORD_SEND_ITEMS));
        // A writer thread that stopped returns its error when the sink is closed.
        tx.send(items).map_err(|_| RecordError::Mcap {
            path: PathBuf::new(),
            detail: "the recording writer stopped".into(),
        })
    }

    fn put(&mut self, item: RecordItem) -> Result<(), RecordError> {
        match self {
            RecordSink::File(recorder) => recorder.write(&item),
            RecordSink::Writer(tx) => {
                // A writer that stopped has reported its own error; the flight goes on.
                let _ = tx.send(item);
                Ok(())
            }
            RecordSink::Thread { pending, .. } => {
                pending.push(item);
                if pending.len() >= RECORD_SEND_ITEMS {
                    self.send_pending()?;
                }
                Ok(())
            }
        }
    }

    /// Close the recording: the file's path, or the error that stopped it.
    fn close(mut self) -> Result<Option<PathBuf>, RecordError> {
        // A writer that stopped reports its own error below.
        let _ = self.send_pending();
        match self {
            RecordSink::File(recorder) => (*recorder).finish(),
            RecordSink::Writer(_) => Ok(None),
            RecordSink::Thread { tx, writer, .. } => {
                drop(tx);
                match writer.join() {
                    Ok(result) => result,
                    Err(_) => Err(RecordError::Mcap {
                        path: PathBuf::new(),
                        detail: "the recording writer thread panicked".into(),
                    }),
                }
            }
        }
    }
}

/// The writer thread's loop: drains `rx` into `recorder`, flushing at least every 500 ms
/// of wall time, until every sender is gone; then closes the file (its path; `None` when
/// the run is only served live).
pub fn write_items(
    mut recorder: RunRecorder,
    rx: mpsc::Receiver<RecordItem>,
) -> Result<Option<PathBuf>, RecordError> {
    // The file's chunks are closed by `now` (at least every second of it) as items come.
    loop {
        match rx.recv_timeout(Duration::from_millis(500)) {
            Ok(item) => recorder.write(&item)?,
            Err(mpsc::RecvTimeoutError::Timeout) => recorder.flush()?,
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    recorder.finish()
}

/// [`write_items`] for batches of items ([`RecordSink::Thread`]).
fn write_batches(
    mut recorder: RunRecorder,
    rx: mpsc::Receiver<Vec<RecordItem>>,
) -> Result<Option<PathBuf>, RecordError> {
    loop {
        match rx.recv_timeout(Duration::from_millis(500)) {
            Ok(items) => {
                for item in &items {
                    recorder.write(item)?;
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => recorder.flush()?,
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    recorder.finish()
}

/// What to record besides the core's inputs and events.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordPolicy {
    /// Every packet and downlink answer (`[recording] packets`).
    pub packets: bool,
    /// Record the inputs of every step, even empty ones (drivers without a fixed grid).
    pub every_step: bool,
}

/// The transports, the mocap source and the recording of one run. See the module docs.
pub struct Edges {
    transports: Vec<Box<dyn Transport>>,
    radio_names: Vec<String>,
    mocap: Box<dyn MocapSource>,
    sink: Option<RecordSink>,
    policy: RecordPolicy,
    outcomes: Vec<PacketOutcome>,
    next_radio_stats: Duration,
    /// Packets not yet recorded, one batch per radio, and when the oldest was sent.
    packet_batches: Vec<PacketBatch>,
    batch_start: Option<Duration>,
    record_error: Option<RecordError>,
    planner: PlanWorker,
    /// Wall time of every plan the planner solved, s.
    solve_s: Vec<f64>,
    /// Per drone index: what became of its unicasts.
    links: Vec<DroneLinkCounters>,
    next_links: Duration,
    /// The bus to the swarm's other stations (`None`: the station flies alone).
    swarm_bus: Option<Box<dyn SwarmBus>>,
    /// Messages the bus refused to send, and the last reason.
    swarm_send_errors: u64,
    last_swarm_error: Option<String>,
}

impl Drop for Edges {
    /// Packets still batched are recorded (a driver that drops its edges without
    /// [`Edges::finish`], e.g. `fly`'s core thread, hands them to its writer thread).
    fn drop(&mut self) {
        self.record_packet_batches();
        if let Some(sink) = self.sink.as_mut() {
            // A stopped writer reported its error already.
            let _ = sink.send_pending();
        }
    }
}

impl Edges {
    /// `transports[r]` carries `[[radios]]` entry `r`, named `radio_names[r]`; `planner`
    /// answers the core's plan requests.
    pub fn new(
        transports: Vec<Box<dyn Transport>>,
        radio_names: Vec<String>,
        mocap: Box<dyn MocapSource>,
        sink: Option<RecordSink>,
        policy: RecordPolicy,
        planner: PlanWorker,
    ) -> Self {
        Self {
            transports,
            radio_names,
            mocap,
            sink,
            policy,
            outcomes: Vec::new(),
            next_radio_stats: Duration::ZERO,
            packet_batches: Vec::new(),
            batch_start: None,
            record_error: None,
            planner,
            solve_s: Vec::new(),
            links: Vec::new(),
            next_links: Duration::ZERO,
            swarm_bus: None,
            swarm_send_errors: 0,
            last_swarm_error: None,
        }
    }

    /// Connect this station to the swarm's other stations: every step passes what `bus`
    /// received to the core (stamped with the step's time) and publishes what the core
    /// wants sent.
    pub fn set_swarm_bus(&mut self, bus: Box<dyn SwarmBus>) {
        self.swarm_bus = Some(bus);
    }

    /// Disconnect from the swarm (the bus is dropped: the others see this station leave).
    pub fn drop_swarm_bus(&mut self) {
        self.swarm_bus = None;
    }

    /// Swarm messages the bus failed to send, and the last error.
    pub fn swarm_send_errors(&self) -> (u64, Option<&str>) {
        (self.swarm_send_errors, self.last_swarm_error.as_deref())
    }

    /// Everything the swarm bus received since the previous step, as the core's inputs.
    fn receive_swarm(&mut self, now: Duration) -> Vec<ReceivedSwarmMessage> {
        let Some(bus) = self.swarm_bus.as_mut() else {
            return Vec::new();
        };
        bus.receive()
            .into_iter()
            .map(|event| match event {
                BusEvent::Message(message) => ReceivedSwarmMessage::Message {
                    received_at: now,
                    message,
                },
                BusEvent::StationJoined(station) => ReceivedSwarmMessage::Joined {
                    received_at: now,
                    station,
                },
                BusEvent::StationLeft(station) => ReceivedSwarmMessage::Left {
                    received_at: now,
                    station,
                },
            })
            .collect()
    }

    /// Publish the core's swarm messages (best effort: a failure is counted, never fatal).
    fn publish_swarm(&mut self, outputs: &StationOutputs) {
        let Some(bus) = self.swarm_bus.as_mut() else {
            return;
        };
        for message in &outputs.swarm {
            if let Err(e) = bus.publish(message) {
                self.swarm_send_errors += 1;
                self.last_swarm_error = Some(e.to_string());
            }
        }
    }

    /// Wall time of every plan the planner solved so far, s (in answer order).
    pub fn solve_times_s(&self) -> &[f64] {
        &self.solve_s
    }

    /// The transports, indexed like `[[radios]]` (link set-up before the first step).
    pub fn transports_mut(&mut self) -> &mut [Box<dyn Transport>] {
        &mut self.transports
    }

    /// Whether packets of the previous step still wait to be reported to the core.
    pub fn has_pending_outcomes(&self) -> bool {
        !self.outcomes.is_empty()
    }

    /// Every mocap frame that arrived up to `now` (never blocks).
    pub fn poll_mocap(&mut self, now: Duration) -> Result<Vec<MocapFrame>, MocapError> {
        self.mocap.poll(now)
    }

    /// Record an item (drivers add their own, e.g. the driver description). The first
    /// error stops the recording (see the module docs).
    pub fn record(&mut self, item: RecordItem) {
        if let Some(sink) = self.sink.as_mut() {
            if let Err(e) = sink.put(item) {
                self.fail_recording(e);
            }
        }
    }

    /// Stop the recording after `e` (a stopped writer thread knows the real error).
    fn fail_recording(&mut self, e: RecordError) {
        let e = match self.sink.take().map(RecordSink::close) {
            Some(Err(real)) => real,
            _ => e,
        };
        self.record_error = Some(e);
    }

    /// The error that stopped the recording, once.
    pub fn take_record_error(&mut self) -> Option<RecordError> {
        self.record_error.take()
    }

    /// One exchange step at `now`. See the module docs.
    pub fn step(
        &mut self,
        station: &mut Station,
        now: Duration,
        mocap: Vec<MocapFrame>,
        commands: Vec<OperatorCommand>,
    ) -> StationOutputs {
        let inputs = StationInputs {
            mocap,
            outcomes: std::mem::take(&mut self.outcomes),
            commands,
            plans: self.planner.collect(),
            swarm: self.receive_swarm(now),
        };
        for t in self.planner.take_solve_times() {
            self.solve_s.push(t.solve.as_secs_f64());
            if self.sink.is_some() {
                // The view reports it with the plan's `/flock/metrics`.
                self.record(RecordItem::PlanStepTime(now, t.solve));
            }
        }
        if self.sink.is_some() {
            self.record_inputs(now, &inputs);
        }
        let started = self.sink.is_some().then(std::time::Instant::now);
        let outputs = station.step(now, inputs);
        self.publish_swarm(&outputs);
        if let Some(request) = &outputs.plan_request {
            self.planner.submit(request.clone());
        }
        if let Some(started) = started {
            // Planned inside the step (`StationOptions::plan_in_step`): the step's
            // wall time is the solve's.
            let planned = outputs
                .events
                .iter()
                .any(|e| matches!(e, StationEvent::Plan { due: None, .. }));
            if planned {
                self.record(RecordItem::PlanStepTime(now, started.elapsed()));
            }
        }
        if self.sink.is_some() {
            for e in &outputs.events {
                self.record(RecordItem::Event(now, e.clone()));
            }
        }
        for p in &outputs.packets {
            let outcome = match self.transports.get_mut(p.radio) {
                Some(t) => match t.send(now, p.destination(), &p.bytes) {
                    Ok(o) => {
                        if let Some(drone) = p.unicast_to {
                            count_link(&mut self.links, drone.0, &o);
                        }
                        LinkOutcome::from(&o)
                    }
                    Err(e) => LinkOutcome::Error {
                        detail: e.to_string(),
                    },
                },
                None => LinkOutcome::Error {
                    detail: format!("no radio {}", p.radio),
                },
            };
            if self.sink.is_some() && self.policy.packets {
                let (up, down) = BatchedPacket::sent(now, p, &outcome);
                self.batch_packet(p.radio, up);
                if let Some(down) = down {
                    self.batch_packet(p.radio, down);
                }
            }
            self.outcomes.push(PacketOutcome {
                packet_id: p.id,
                outcome,
            });
        }
        if self
            .batch_start
            .is_some_and(|start| now.saturating_sub(start) >= PACKET_BATCH_PERIOD)
        {
            self.record_packet_batches();
        }
        if self.sink.is_some() && now >= self.next_links {
            self.next_links = now + VIEW_PERIOD;
            self.record(RecordItem::Links(now, self.links.clone()));
        }
        if self.sink.is_some() && now >= self.next_radio_stats {
            self.next_radio_stats = now + RADIO_STATS_PERIOD;
            for r in 0..self.transports.len() {
                let message = RadioStatsMessage {
                    radio: self.radio_name(r),
                    stats: self.transports[r].stats(),
                };
                self.record(RecordItem::RadioStats(now, message));
            }
        }
        if let Some(sink) = self.sink.as_mut() {
            if let Err(e) = sink.end_step(now) {
                self.fail_recording(e);
            }
        }
        outputs
    }

    /// Broadcast raw CRTP bytes on every radio (no core involved: the last-resort path),
    /// recording each packet.
    pub fn broadcast(&mut self, now: Duration, bytes: &[u8]) {
        for r in 0..self.transports.len() {
            let outcome = match self.transports[r].send(now, Destination::Broadcast, bytes) {
                Ok(o) => LinkOutcome::from(&o),
                Err(e) => LinkOutcome::Error {
                    detail: e.to_string(),
                },
            };
            if self.sink.is_some() && self.policy.packets {
                self.batch_packet(r, BatchedPacket::broadcast(now, bytes, &outcome));
            }
        }
    }

    /// Close the recording: the file's path for [`RecordSink::File`]; a writer thread
    /// closes its own file once this drops its sender. Errs with the error that stopped
    /// the recording, if one did.
    pub fn finish(mut self) -> Result<Option<PathBuf>, RecordError> {
        self.record_packet_batches();
        if let Some(e) = self.record_error.take() {
            return Err(e);
        }
        match self.sink.take() {
            Some(sink) => sink.close(),
            None => Ok(None),
        }
    }

    fn record_inputs(&mut self, now: Duration, inputs: &StationInputs) {
        for item in input_items(now, inputs, self.policy.every_step) {
            self.record(item);
        }
    }

    /// Add a packet to its radio's batch (recorded by [`Edges::step`] once the oldest
    /// packet in the batches is [`PACKET_BATCH_PERIOD`] old, and by [`Edges::finish`]).
    fn batch_packet(&mut self, radio: usize, packet: BatchedPacket) {
        if self.packet_batches.len() <= radio {
            self.packet_batches
                .resize_with(radio + 1, PacketBatch::default);
        }
        if self.packet_batches[radio].packets.is_empty() {
            self.packet_batches[radio].radio = self.radio_name(radio);
        }
        self.batch_start.get_or_insert(packet.at);
        self.packet_batches[radio].packets.push(packet);
    }

    /// Record every non-empty packet batch, stamped with its last packet's time.
    fn record_packet_batches(&mut self) {
        self.batch_start = None;
        for r in 0..self.packet_batches.len() {
            let batch = std::mem::take(&mut self.packet_batches[r]);
            if let Some(at) = batch.packets.last().map(|p| p.at) {
                self.record(RecordItem::Packets(at, batch));
            }
        }
    }

    fn radio_name(&self, radio: usize) -> String {
        self.radio_names
            .get(radio)
            .cloned()
            .unwrap_or_else(|| format!("radio{radio}"))
    }
}

/// The items recorded for one step's inputs at `now`: its mocap frames, its operator
/// commands, and the inputs message when the step had any input (every step when
/// `every_step`).
pub fn input_items(now: Duration, inputs: &StationInputs, every_step: bool) -> Vec<RecordItem> {
    let mut items: Vec<RecordItem> = inputs
        .mocap
        .iter()
        .map(|f| RecordItem::Frame(now, f.clone()))
        .collect();
    items.extend(inputs.commands.iter().map(|c| {
        RecordItem::Operator(
            now,
            OperatorMessage {
                t: now.as_secs_f64(),
                command: *c,
            },
        )
    }));
    let any = !inputs.mocap.is_empty()
        || !inputs.outcomes.is_empty()
        || !inputs.commands.is_empty()
        || !inputs.plans.is_empty()
        || !inputs.swarm.is_empty();
    if any || every_step {
        items.push(RecordItem::Inputs(
            now,
            InputsMessage::without_frames(now.as_secs_f64(), inputs),
        ));
    }
    items
}

/// Count one unicast to drone `drone` that went on the air, and whether it was acked.
fn count_link(links: &mut Vec<DroneLinkCounters>, drone: usize, outcome: &SendOutcome) {
    if links.len() <= drone {
        links.resize(drone + 1, DroneLinkCounters::default());
    }
    let l = &mut links[drone];
    match outcome {
        SendOutcome::Acked(ack) => {
            l.sent += 1;
            l.acked += 1;
            l.retries += u64::from(ack.retries);
            if ack.rssi_dbm.is_some() {
                l.last_rssi_dbm = ack.rssi_dbm;
            }
        }
        SendOutcome::NoAck => l.sent += 1,
        // Never on the air.
        SendOutcome::Broadcast | SendOutcome::OverBudget => {}
    }
}
