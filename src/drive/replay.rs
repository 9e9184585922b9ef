//! Replay (`flockd replay`): re-run a recording through the station core and compare.
//!
//! The recording holds the config (`/flockd/run`), the driver's step grid
//! (`/station/driver`), every input the core saw (`/station/inputs`: mocap frames, the
//! outcomes of the packets it sent, operator commands) and every event it produced
//! (`/station/events`: plans with solver diagnostics, setpoints, phases, failsafes, …).
//! Replay builds a fresh `Station` from the recorded config, steps it at the recorded
//! times with the recorded inputs, and compares every event it produces with the recorded
//! one, in order, as JSON values (floats round-trip exactly). The core is a deterministic
//! function of its inputs, so any difference is a bug or a changed build; the first one is
//! printed and the exit status is 1. Plans are inputs too, but the recording keeps only
//! in which step each plan request was answered: replay computes every answer again with
//! the recorded config's planner (an answer is a function of its request). Recordings of
//! builds that planned inside the core hold no answers; their flocking does not replay.
//!
//! The file is streamed ([`RecordingStream`]): replay holds the messages of the step being
//! replayed and the events not yet compared, never the whole recording. Format-2 files keep
//! each step's mocap frames on `/mocap/frames` only; replay puts them back into the step's
//! inputs. Format-4 files batch the steps' inputs (`InputsBatch`, written after the steps'
//! events): replay reads on to the batch of the step it replays (at most 100 ms of the
//! run ahead). A torn recording (crash, Ctrl-C) replays up to the tear: the reader says
//! where the file ends, and events after the last recorded message (format 4: after the
//! last step whose inputs were recorded) are not compared. A corrupt recording (damage in the middle, a CRC mismatch) is an error.
//!
//! `--preset NAME` / `--params KEY=VALUE` (keys inside `[flocking]`, e.g. `k=4` or
//! `params.morse_b=10`) re-plan the same recorded inputs with other flocking settings and
//! report how the plans differ (periods, actions changed, |Δu|) instead of matching.
//! `--speed 1.0` paces the replay to real time (2.0 = twice as fast); by default it runs
//! as fast as possible.
//!
//! `--record FILE.mcap` writes the replay as a new recording (driver `replay`, the run's
//! original start time, the config replayed): the recorded mocap frames, inputs and operator
//! commands, the replayed core's events, and the Foxglove view derived from them, as
//! `sim` and `fly` write them (one code path: `drive::exchange::RunRecorder`). A replay has
//! no radios, so the packet and radio-statistics topics are not written; link counters in
//! the drones' status stay at zero.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use serde_json::Value;

use super::exchange::{input_items, RecordItem, RunRecorder};
use crate::config::FlockdConfig;
use crate::model::MocapFrame;
use crate::record::names::strip_names;
use crate::record::{
    topics, DriverMessage, InputsBatch, Publisher, RecordError, RecordedMessage, Recorder,
    RecordingEnd, RecordingStream,
};
use crate::station::planner::PlannerGlue;
use crate::station::{PlanAnswer, PlanRequest, Station, StationInputs, StationOutputs};

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("{0}")]
    Record(#[from] RecordError),
    #[error("{path}: recorded config does not load: {detail}")]
    Config { path: PathBuf, detail: String },
    #[error("{path}: {topic} message at {now:.3} s: {detail}")]
    BadMessage {
        path: PathBuf,
        topic: String,
        now: f64,
        detail: String,
    },
    #[error("station: {0}")]
    Station(#[from] crate::station::StationError),
    #[error("--params {arg}: {detail}")]
    Params { arg: String, detail: String },
    #[error("--preset {name}: {detail}")]
    Preset { name: String, detail: String },
    #[error("--speed: {}", crate::config::ranges::REPLAY_SPEED.outside_message(*.0))]
    Speed(f64),
}

/// How to replay.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReplayOptions {
    /// Re-plan with another preset.
    pub preset: Option<String>,
    /// `[flocking]` overrides, `KEY=VALUE` in TOML.
    pub params: Vec<String>,
    /// Pace factor (1.0 = real time); `None` = as fast as possible.
    pub speed: Option<f64>,
    /// Write the replay as a new recording here, with the topics of a flown run (see the
    /// module docs).
    pub record: Option<PathBuf>,
}

impl ReplayOptions {
    fn replans(&self) -> bool {
        self.preset.is_some() || !self.params.is_empty()
    }
}

/// The first event that differs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mismatch {
    /// Index of the event in the recording's event stream.
    pub index: usize,
    pub t_s: f64,
    pub kind: String,
    /// Recorded event as JSON (`null` when the recording has no more events).
    pub recorded: Value,
    /// Replayed event as JSON (`null` when the core produced no more events).
    pub replayed: Value,
}

/// How re-planned plans differ from the recorded ones.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PlanDiff {
    pub periods_compared: usize,
    pub robot_plans_compared: usize,
    /// Robot plans whose executed acceleration differs.
    pub actions_changed: usize,
    pub mean_accel_diff_m_s2: f64,
    pub max_accel_diff_m_s2: f64,
    /// Time of the first period with a different action.
    pub first_change_t_s: Option<f64>,
    /// Mean solver sweeps per solve, recorded vs re-planned.
    pub mean_sweeps_recorded: Option<f64>,
    pub mean_sweeps_replanned: Option<f64>,
}

/// What `flockd replay` found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplayReport {
    pub recording: PathBuf,
    /// How the file ends (`complete` or where it is torn).
    pub recording_end: String,
    pub torn: bool,
    /// The driver that wrote the recording (`sim`, `fly`), when recorded.
    pub driver: Option<String>,
    pub steps: u64,
    /// Recorded time covered, s.
    pub recorded_s: f64,
    pub events_recorded: usize,
    pub events_replayed: usize,
    /// Events compared and equal, by kind (`plan`, `setpoints`, …).
    pub matched_by_kind: std::collections::BTreeMap<String, usize>,
    pub matched: bool,
    pub first_mismatch: Option<Mismatch>,
    /// Present when re-planning with other settings.
    pub replanned: Option<PlanDiff>,
    /// The recording the replay wrote (`--record`).
    #[serde(default)]
    pub recording_written: Option<PathBuf>,
    pub wall_time_s: f64,
}

fn event_kind(v: &Value) -> String {
    match v {
        Value::Object(m) => match m.get("event") {
            Some(Value::String(s)) => s.clone(),
            _ => m.keys().next().cloned().unwrap_or_else(|| "?".into()),
        },
        _ => "?".into(),
    }
}

/// Apply `--preset` and `--params` to the recorded config's `[flocking]` table.
pub fn replanned_config(
    config: &FlockdConfig,
    options: &ReplayOptions,
) -> Result<FlockdConfig, ReplayError> {
    let mut table = toml::Table::try_from(&config.flocking).map_err(|e| ReplayError::Params {
        arg: String::new(),
        detail: e.to_string(),
    })?;
    if let Some(p) = &options.preset {
        let preset = toml::Value::String(p.clone());
        // Checked alone so that a bad name is blamed on `--preset`, not on `--params`.
        preset
            .clone()
            .try_into::<crate::flocking::Preset>()
            .map_err(|e| ReplayError::Preset {
                name: p.clone(),
                detail: e.message().to_string(),
            })?;
        table.insert("preset".into(), preset);
    }
    for arg in &options.params {
        let parsed: toml::Table = toml::from_str(arg).map_err(|e| ReplayError::Params {
            arg: arg.clone(),
            detail: e.message().to_string(),
        })?;
        merge(&mut table, parsed);
    }
    let flocking = toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| ReplayError::Params {
            arg: options.params.join(" "),
            detail: e.message().to_string(),
        })?;
    let mut out = config.clone();
    out.flocking = flocking;
    out.validate().map_err(|e| ReplayError::Params {
        arg: options.params.join(" "),
        detail: e.to_string(),
    })?;
    Ok(out)
}

fn merge(into: &mut toml::Table, from: toml::Table) {
    for (k, v) in from {
        match (into.get_mut(&k), v) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
            (_, v) => {
                into.insert(k, v);
            }
        }
    }
}

/// The recording read front to back as the replay needs it: the inputs of each step, the
/// recorded events in order, never more than the messages up to the step being replayed.
struct Feed {
    path: PathBuf,
    stream: RecordingStream,
    format: u32,
    driver: Option<DriverMessage>,
    /// The first message after the current horizon (read, not yet taken).
    lookahead: Option<RecordedMessage>,
    /// Format 2: `/mocap/frames` messages since the last `/station/inputs` message.
    frames: Vec<MocapFrame>,
    /// Recorded steps: inputs and the plan requests answered in them.
    inputs: VecDeque<(Duration, StationInputs, Vec<u64>)>,
    /// Recorded events not yet compared.
    events: VecDeque<(Duration, Value)>,
    events_recorded: usize,
    last_recorded: Duration,
    /// The last step whose inputs were read (format 4 writes them in batches after the
    /// steps' events).
    inputs_through: Duration,
    exhausted: bool,
}

impl Feed {
    fn open(path: &Path) -> Result<Self, ReplayError> {
        let mut stream = RecordingStream::open(path)?;
        let first = stream.next();
        let format = stream.run_info().map_or(1, |r| r.recording_format);
        let mut feed = Self {
            path: path.to_path_buf(),
            stream,
            format,
            driver: None,
            lookahead: None,
            frames: Vec::new(),
            inputs: VecDeque::new(),
            events: VecDeque::new(),
            events_recorded: 0,
            last_recorded: Duration::ZERO,
            inputs_through: Duration::ZERO,
            exhausted: false,
        };
        match first {
            Some(m) => feed.take(m)?,
            None => feed.finish_stream()?,
        }
        Ok(feed)
    }

    fn bad(&self, topic: &str, now: Duration, detail: String) -> ReplayError {
        ReplayError::BadMessage {
            path: self.path.clone(),
            topic: topic.into(),
            now: now.as_secs_f64(),
            detail,
        }
    }

    fn next_message(&mut self) -> Option<RecordedMessage> {
        match self.lookahead.take() {
            Some(m) => Some(m),
            None => self.stream.next(),
        }
    }

    /// Take every message recorded at or before `horizon`.
    fn advance_to(&mut self, horizon: Duration) -> Result<(), ReplayError> {
        while !self.exhausted {
            match self.next_message() {
                Some(m) if m.now > horizon => {
                    self.last_recorded = self.last_recorded.max(m.now);
                    self.lookahead = Some(m);
                    return Ok(());
                }
                Some(m) => self.take(m)?,
                None => self.finish_stream()?,
            }
        }
        Ok(())
    }

    /// Whether the inputs come in batches written after their steps' events (format 4).
    fn batched(&self) -> bool {
        self.format >= 4
    }

    /// Take every message recorded at or before `horizon`, and, when the inputs are
    /// batched, read on until the inputs of every step up to `horizon` are known (the
    /// batch holding them, or a later one, is read) or the file ends.
    fn advance_inputs_to(&mut self, horizon: Duration) -> Result<(), ReplayError> {
        self.advance_to(horizon)?;
        while self.batched() && self.inputs_through < horizon && !self.exhausted {
            match self.next_message() {
                Some(m) => self.take(m)?,
                None => self.finish_stream()?,
            }
        }
        Ok(())
    }

    /// The time after which a torn recording is not compared: its last message, or, when
    /// the inputs are batched, the last step whose inputs it holds (the events of later
    /// steps may be recorded, their inputs lost with the tear).
    fn compared_until(&self) -> Duration {
        if self.batched() && self.torn() {
            self.inputs_through.min(self.last_recorded)
        } else {
            self.last_recorded
        }
    }

    /// Read on until an input is queued or the file ends.
    fn advance_to_next_input(&mut self) -> Result<(), ReplayError> {
        while self.inputs.is_empty() && !self.exhausted {
            match self.next_message() {
                Some(m) => self.take(m)?,
                None => self.finish_stream()?,
            }
        }
        Ok(())
    }

    fn finish_stream(&mut self) -> Result<(), ReplayError> {
        self.exhausted = true;
        if let Some(end) = self.stream.end().filter(|e| e.is_corrupt()) {
            return Err(ReplayError::Record(RecordError::Corrupt {
                path: self.path.clone(),
                end: Box::new(end.clone()),
            }));
        }
        Ok(())
    }

    fn take(&mut self, m: RecordedMessage) -> Result<(), ReplayError> {
        self.last_recorded = self.last_recorded.max(m.now);
        match &*m.topic {
            topics::STATION_DRIVER if self.driver.is_none() => {
                let d = m
                    .decode()
                    .map_err(|e| self.bad(topics::STATION_DRIVER, m.now, e.to_string()))?;
                self.driver = Some(d);
            }
            topics::MOCAP_FRAMES if self.format >= 2 => {
                let f = m
                    .decode_frame()
                    .map_err(|e| self.bad(topics::MOCAP_FRAMES, m.now, e.to_string()))?;
                self.frames.push(f);
            }
            topics::STATION_INPUTS => {
                let steps = InputsBatch::decode(&m.encoding, m.now, &m.data)
                    .map_err(|e| self.bad(topics::STATION_INPUTS, m.now, e))?;
                let mut frames = std::mem::take(&mut self.frames).into_iter();
                let mut left = frames.len();
                for (at, mut msg) in steps {
                    if self.format >= 2 {
                        let expected = msg.mocap_frames.unwrap_or(0) as usize;
                        if expected > left {
                            return Err(self.bad(
                                topics::STATION_INPUTS,
                                m.now,
                                format!(
                                    "the step at {:.3} s had {expected} mocap frames, the recording holds {left} more on {} before it",
                                    at.as_secs_f64(),
                                    topics::MOCAP_FRAMES
                                ),
                            ));
                        }
                        left -= expected;
                        msg.inputs.mocap = frames.by_ref().take(expected).collect();
                    }
                    self.inputs_through = self.inputs_through.max(at);
                    self.inputs.push_back((at, msg.inputs, msg.plan_answers));
                }
                if left > 0 {
                    return Err(self.bad(
                        topics::STATION_INPUTS,
                        m.now,
                        format!(
                            "{left} mocap frames on {} belong to no step",
                            topics::MOCAP_FRAMES
                        ),
                    ));
                }
            }
            topics::STATION_EVENTS => {
                let mut v: Value = m
                    .decode()
                    .map_err(|e| self.bad(topics::STATION_EVENTS, m.now, e.to_string()))?;
                // The core's own events carry no names; recordings add them.
                strip_names(&mut v);
                self.events.push_back((m.now, v));
                self.events_recorded += 1;
            }
            _ => {}
        }
        Ok(())
    }

    fn torn(&self) -> bool {
        !matches!(self.stream.end(), Some(RecordingEnd::Complete))
    }
}

/// Compares the replayed events with the recorded ones as both come (or pairs their plans
/// when re-planning), holding only the events not yet paired.
#[derive(Default)]
struct Comparison {
    replayed: VecDeque<(Duration, Value)>,
    events_replayed: usize,
    compared: usize,
    matched_by_kind: std::collections::BTreeMap<String, usize>,
    first_mismatch: Option<Mismatch>,
    /// Re-planning: the running difference, and the plans not yet paired.
    replan: Option<PlanDiffSum>,
    recorded_plans: VecDeque<(Duration, Vec<Value>)>,
    replayed_plans: VecDeque<(Duration, Vec<Value>)>,
}

impl Comparison {
    fn push_replayed(&mut self, now: Duration, out: &crate::station::StationOutputs) {
        for e in &out.events {
            if let Ok(v) = serde_json::to_value(e) {
                self.events_replayed += 1;
                self.replayed.push_back((now, v));
            }
        }
    }

    fn mismatch(&mut self, a: Option<(Duration, Value)>, b: Option<(Duration, Value)>) {
        let first = a.as_ref().or(b.as_ref());
        let kind = first.map(|(_, v)| event_kind(v)).unwrap_or_default();
        let t_s = first.map(|(t, _)| t.as_secs_f64()).unwrap_or(0.0);
        self.first_mismatch = Some(Mismatch {
            index: self.compared,
            t_s,
            kind,
            recorded: a.map(|(_, v)| v).unwrap_or(Value::Null),
            replayed: b.map(|(_, v)| v).unwrap_or(Value::Null),
        });
    }

    /// Pair every recorded event with its replayed one while both sides have one.
    fn drain(&mut self, recorded: &mut VecDeque<(Duration, Value)>) {
        if let Some(sum) = self.replan.as_mut() {
            self.recorded_plans
                .extend(recorded.drain(..).filter_map(plan_robots));
            self.replayed_plans
                .extend(self.replayed.drain(..).filter_map(plan_robots));
            while let (Some((t, a)), Some((_, b))) =
                (self.recorded_plans.front(), self.replayed_plans.front())
            {
                sum.add(*t, a, b);
                self.recorded_plans.pop_front();
                self.replayed_plans.pop_front();
            }
            return;
        }
        if self.first_mismatch.is_some() {
            recorded.clear();
            self.replayed.clear();
            return;
        }
        while !recorded.is_empty() && !self.replayed.is_empty() {
            let (Some(a), Some(b)) = (recorded.pop_front(), self.replayed.pop_front()) else {
                break;
            };
            if a.0 == b.0 && a.1 == b.1 {
                *self.matched_by_kind.entry(event_kind(&a.1)).or_insert(0) += 1;
                self.compared += 1;
            } else {
                self.mismatch(Some(a), Some(b));
                recorded.clear();
                self.replayed.clear();
                return;
            }
        }
    }

    /// After the last step: what is left on one side is a mismatch, except replayed events
    /// past the end of a torn file.
    fn finish(
        &mut self,
        recorded: &mut VecDeque<(Duration, Value)>,
        torn: bool,
        last_recorded: Duration,
    ) {
        self.drain(recorded);
        if self.replan.is_some() || self.first_mismatch.is_some() {
            return;
        }
        if let Some(a) = recorded.pop_front() {
            self.mismatch(Some(a), None);
            return;
        }
        while let Some(b) = self.replayed.pop_front() {
            if torn && b.0 >= last_recorded {
                continue;
            }
            self.mismatch(None, Some(b));
            return;
        }
    }
}

/// The plans of a replay: the recording says in which step each request was answered;
/// the answers are computed again (`station::planner`: an answer is a function of its
/// request), with the recorded config's planner or the `--preset`/`--params` one.
struct PlanReplay {
    planner: PlannerGlue,
    /// Requests of the replayed core not answered yet, oldest first.
    asked: VecDeque<PlanRequest>,
}

impl PlanReplay {
    fn new(planner: PlannerGlue) -> Self {
        Self {
            planner,
            asked: VecDeque::new(),
        }
    }

    fn note(&mut self, out: &StationOutputs) {
        if let Some(r) = &out.plan_request {
            self.asked.push_back(r.clone());
        }
    }

    /// The answers to the recorded request numbers. A number the replayed core never
    /// asked for answers nothing (the replay then differs, and says where).
    fn answer(&mut self, answered: &[u64]) -> Vec<PlanAnswer> {
        let mut out = Vec::with_capacity(answered.len());
        for id in answered {
            while self.asked.front().is_some_and(|r| r.id < *id) {
                self.asked.pop_front();
            }
            if let Some(r) = self.asked.front().filter(|r| r.id == *id) {
                out.push(self.planner.answer(r));
                self.asked.pop_front();
            }
        }
        out
    }
}

/// Replay a recording file, streaming it (memory does not grow with the file). See the
/// module docs. A corrupt file is an error ([`RecordError::Corrupt`]); a torn one replays up
/// to the tear.
pub fn replay_file(path: &Path, options: &ReplayOptions) -> Result<ReplayReport, ReplayError> {
    let wall_start = Instant::now();
    let path = path.to_path_buf();
    if let Some(s) = options.speed {
        if !crate::config::ranges::REPLAY_SPEED.contains(s) {
            return Err(ReplayError::Speed(s));
        }
    }
    let mut feed = Feed::open(&path)?;
    let run = feed
        .stream
        .run_info()
        .cloned()
        .ok_or_else(|| RecordError::MissingRunInfo {
            path: path.clone(),
            topic: topics::RUN.into(),
        })?;
    let recorded_config = FlockdConfig::from_toml_str(
        &run.config_toml,
        &format!("{}:{}", path.display(), topics::RUN),
    )
    .map_err(|e| ReplayError::Config {
        path: path.clone(),
        detail: e.to_string(),
    })?;
    let config = if options.replans() {
        replanned_config(&recorded_config, options)?
    } else {
        recorded_config
    };
    // The driver description is written at t = 0, before the first step.
    feed.advance_to(Duration::ZERO)?;
    let driver = feed.driver.clone().unwrap_or_default();

    let station_config = config.station_config().map_err(|e| ReplayError::Config {
        path: path.clone(),
        detail: e.to_string(),
    })?;
    let mut station = Station::new(&station_config, driver.station_options())?;
    let mut plans = PlanReplay::new(station.planner()?);
    let mut comparison = Comparison {
        replan: options.replans().then(PlanDiffSum::default),
        ..Comparison::default()
    };
    let mut rerecord = match &options.record {
        Some(out) => {
            let recorder = Recorder::create_with(
                out,
                &config,
                "replay",
                &path.display().to_string(),
                run.start_unix_ns,
            )?;
            let mut r = RunRecorder::new(Publisher::new(Some(recorder), None), &config);
            r.write(&RecordItem::Driver(driver.clone()))?;
            Some(r)
        }
        None => None,
    };
    let every_step = driver.step_s.is_none_or(|s| !(s.is_finite() && s > 0.0));
    // One step of the core, written to the new recording when there is one.
    let mut step_core = |station: &mut Station,
                         now: Duration,
                         inputs: StationInputs|
     -> Result<crate::station::StationOutputs, ReplayError> {
        let Some(r) = rerecord.as_mut() else {
            return Ok(station.step(now, inputs));
        };
        for item in input_items(now, &inputs, every_step) {
            r.write(&item)?;
        }
        let started = Instant::now();
        let out = station.step(now, inputs);
        if out
            .events
            .iter()
            .any(|e| matches!(e, crate::station::StationEvent::Plan { due: None, .. }))
        {
            r.write(&RecordItem::PlanStepTime(now, started.elapsed()))?;
        }
        for e in &out.events {
            r.write(&RecordItem::Event(now, e.clone()))?;
        }
        Ok(out)
    };
    let mut steps = 0u64;
    let pace = |now: Duration| {
        if let Some(speed) = options.speed {
            // `speed` is range-checked (`config::ranges::REPLAY_SPEED`); a recording's
            // times are not, so an absurd one saturates instead of overflowing.
            let target =
                wall_start.checked_add(crate::model::saturating_secs(now.as_secs_f64() / speed));
            let wall = Instant::now();
            if let Some(target) = target.filter(|t| *t > wall) {
                std::thread::sleep(target - wall);
            }
        }
    };
    match driver.step_s.filter(|s| s.is_finite() && *s > 0.0) {
        Some(step_s) => {
            // Fixed grid (the sim driver): a step every `step_s`, inputs where recorded.
            let step = crate::model::saturating_secs(step_s);
            let mut k: u32 = 0;
            loop {
                let now = step * k;
                feed.advance_inputs_to(now)?;
                if feed.exhausted && now > feed.compared_until() {
                    break;
                }
                let mut step_inputs = StationInputs::default();
                while feed.inputs.front().is_some_and(|(t, _, _)| *t <= now) {
                    if let Some((_, i, answered)) = feed.inputs.pop_front() {
                        step_inputs.mocap.extend(i.mocap);
                        step_inputs.outcomes.extend(i.outcomes);
                        step_inputs.commands.extend(i.commands);
                        step_inputs.swarm.extend(i.swarm);
                        step_inputs.plans.extend(plans.answer(&answered));
                    }
                }
                pace(now);
                let out = step_core(&mut station, now, step_inputs)?;
                plans.note(&out);
                steps += 1;
                comparison.push_replayed(now, &out);
                comparison.drain(&mut feed.events);
                if out.finished {
                    break;
                }
                k = k.saturating_add(1);
                if k == u32::MAX {
                    break;
                }
            }
        }
        None => {
            // Every step recorded (the fly driver).
            loop {
                feed.advance_to_next_input()?;
                let Some((now, mut i, answered)) = feed.inputs.pop_front() else {
                    break;
                };
                i.plans = plans.answer(&answered);
                // This step's events follow its inputs in the file.
                feed.advance_to(now)?;
                pace(now);
                let out = step_core(&mut station, now, i)?;
                plans.note(&out);
                steps += 1;
                comparison.push_replayed(now, &out);
                comparison.drain(&mut feed.events);
                if out.finished {
                    break;
                }
            }
        }
    }
    // The recorded events after the last replayed step count too (and must match).
    while !feed.exhausted {
        feed.advance_to(Duration::MAX)?;
        comparison.drain(&mut feed.events);
    }
    let torn = feed.torn();
    let until = feed.compared_until();
    if torn {
        // Recorded events of steps whose inputs the tear took are not compared.
        feed.events.retain(|(t, _)| *t <= until);
    }
    comparison.finish(&mut feed.events, torn, until);
    let recording_written = rerecord.map(RunRecorder::finish).transpose()?.flatten();

    Ok(ReplayReport {
        recording: path.clone(),
        recording_end: feed
            .stream
            .end()
            .map_or_else(|| "complete".to_string(), |e| e.to_string()),
        torn,
        driver: (!driver.driver.is_empty()).then(|| driver.driver.clone()),
        steps,
        recorded_s: feed.last_recorded.as_secs_f64(),
        events_recorded: feed.events_recorded,
        events_replayed: comparison.events_replayed,
        matched: comparison.replan.is_none() && comparison.first_mismatch.is_none(),
        matched_by_kind: comparison.matched_by_kind,
        first_mismatch: comparison.first_mismatch,
        replanned: comparison.replan.map(PlanDiffSum::finish),
        recording_written,
        wall_time_s: wall_start.elapsed().as_secs_f64(),
    })
}

fn accel(v: &Value) -> Option<[f64; 3]> {
    let a = v.get("plan")?.get("acceleration")?.as_array()?;
    // nalgebra serializes a Vector3 as [x, y, z] (or nested [[x, y, z]]).
    let flat: Vec<f64> = match a.first() {
        Some(Value::Array(inner)) => inner.iter().filter_map(Value::as_f64).collect(),
        _ => a.iter().filter_map(Value::as_f64).collect(),
    };
    (flat.len() == 3).then(|| [flat[0], flat[1], flat[2]])
}

fn sweeps(v: &Value) -> Option<f64> {
    v.get("plan")?.get("diagnostics")?.get("sweeps")?.as_f64()
}

/// The robots of a plan event, with its time.
fn plan_robots((t, v): (Duration, Value)) -> Option<(Duration, Vec<Value>)> {
    if event_kind(&v) != "plan" {
        return None;
    }
    match v {
        Value::Object(mut m) => match m.remove("robots") {
            Some(Value::Array(r)) => Some((t, r)),
            _ => None,
        },
        _ => None,
    }
}

/// The running sums behind a [`PlanDiff`], one pair of plans at a time.
#[derive(Default)]
struct PlanDiffSum {
    d: PlanDiff,
    sum: f64,
    sweeps_recorded: (f64, usize),
    sweeps_replanned: (f64, usize),
}

impl PlanDiffSum {
    fn add(&mut self, t: Duration, ra: &[Value], rb: &[Value]) {
        let d = &mut self.d;
        d.periods_compared += 1;
        for (x, y) in ra.iter().zip(rb.iter()) {
            if let Some(s) = sweeps(x) {
                self.sweeps_recorded.0 += s;
                self.sweeps_recorded.1 += 1;
            }
            if let Some(s) = sweeps(y) {
                self.sweeps_replanned.0 += s;
                self.sweeps_replanned.1 += 1;
            }
            let (Some(ux), Some(uy)) = (accel(x), accel(y)) else {
                continue;
            };
            d.robot_plans_compared += 1;
            let diff =
                ((ux[0] - uy[0]).powi(2) + (ux[1] - uy[1]).powi(2) + (ux[2] - uy[2]).powi(2))
                    .sqrt();
            self.sum += diff;
            d.max_accel_diff_m_s2 = d.max_accel_diff_m_s2.max(diff);
            if diff > 0.0 {
                d.actions_changed += 1;
                d.first_change_t_s.get_or_insert(t.as_secs_f64());
            }
        }
    }

    fn finish(self) -> PlanDiff {
        let mut d = self.d;
        if d.robot_plans_compared > 0 {
            d.mean_accel_diff_m_s2 = self.sum / d.robot_plans_compared as f64;
        }
        let mean = |(s, n): (f64, usize)| (n > 0).then(|| s / n as f64);
        d.mean_sweeps_recorded = mean(self.sweeps_recorded);
        d.mean_sweeps_replanned = mean(self.sweeps_replanned);
        d
    }
}
