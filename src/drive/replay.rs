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
//! printed and the exit status is 1.
//!
//! A torn recording (crash, Ctrl-C) replays up to the tear: the reader says where the file
//! ends, and events the core produces after the last recorded message are not compared.
//!
//! `--preset NAME` / `--params KEY=VALUE` (keys inside `[flocking]`, e.g. `k=4` or
//! `params.morse_b=10`) re-plan the same recorded inputs with other flocking settings and
//! report how the plans differ (periods, actions changed, |Δu|) instead of matching.
//! `--speed 1.0` paces the replay to real time (2.0 = twice as fast); by default it runs
//! as fast as possible.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::config::FlockdConfig;
use crate::record::{topics, DriverMessage, InputsMessage, RecordError, RecordingReader};
use crate::station::{Station, StationInputs};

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

/// Replay a recording read into memory. See the module docs.
pub fn replay_recording(
    reader: &RecordingReader,
    options: &ReplayOptions,
) -> Result<ReplayReport, ReplayError> {
    let wall_start = Instant::now();
    let path = reader.path().to_path_buf();
    if let Some(s) = options.speed {
        if !crate::config::ranges::REPLAY_SPEED.contains(s) {
            return Err(ReplayError::Speed(s));
        }
    }
    let run = reader.require_run_info()?;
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
    let bad = |topic: &str, now: Duration, detail: String| ReplayError::BadMessage {
        path: path.clone(),
        topic: topic.into(),
        now: now.as_secs_f64(),
        detail,
    };
    let driver: DriverMessage = match reader.messages_on(topics::STATION_DRIVER).next() {
        Some(m) => m
            .decode()
            .map_err(|e| bad(topics::STATION_DRIVER, m.now, e.to_string()))?,
        None => DriverMessage::default(),
    };
    let mut inputs: Vec<(Duration, StationInputs)> = Vec::new();
    for m in reader.messages_on(topics::STATION_INPUTS) {
        let msg: InputsMessage = m
            .decode()
            .map_err(|e| bad(topics::STATION_INPUTS, m.now, e.to_string()))?;
        inputs.push((m.now, msg.inputs));
    }
    let mut recorded: Vec<(Duration, Value)> = Vec::new();
    for m in reader.messages_on(topics::STATION_EVENTS) {
        let v: Value = m
            .decode()
            .map_err(|e| bad(topics::STATION_EVENTS, m.now, e.to_string()))?;
        recorded.push((m.now, v));
    }
    let last_recorded = reader
        .messages()
        .iter()
        .map(|m| m.now)
        .max()
        .unwrap_or(Duration::ZERO);
    let torn = !reader.is_complete();

    let station_config = config.station_config().map_err(|e| ReplayError::Config {
        path: path.clone(),
        detail: e.to_string(),
    })?;
    let mut station = Station::new(&station_config, driver.station_options())?;
    let mut replayed: Vec<(Duration, Value)> = Vec::new();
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
    let mut push_events = |now: Duration, out: &crate::station::StationOutputs| {
        for e in &out.events {
            if let Ok(v) = serde_json::to_value(e) {
                replayed.push((now, v));
            }
        }
    };
    match driver.step_s.filter(|s| s.is_finite() && *s > 0.0) {
        Some(step_s) => {
            // Fixed grid (the sim driver): a step every `step_s`, inputs where recorded.
            let step = crate::model::saturating_secs(step_s);
            let mut next_input = inputs.into_iter().peekable();
            let mut k: u32 = 0;
            loop {
                let now = step * k;
                if now > last_recorded {
                    break;
                }
                let mut step_inputs = StationInputs::default();
                while let Some((t, _)) = next_input.peek() {
                    if *t <= now {
                        if let Some((_, i)) = next_input.next() {
                            step_inputs.mocap.extend(i.mocap);
                            step_inputs.outcomes.extend(i.outcomes);
                            step_inputs.commands.extend(i.commands);
                        }
                    } else {
                        break;
                    }
                }
                pace(now);
                let out = station.step(now, step_inputs);
                steps += 1;
                push_events(now, &out);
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
            for (now, i) in inputs {
                pace(now);
                let out = station.step(now, i);
                steps += 1;
                push_events(now, &out);
                if out.finished {
                    break;
                }
            }
        }
    }

    let mut report = ReplayReport {
        recording: path.clone(),
        recording_end: reader.end().to_string(),
        torn,
        driver: (!driver.driver.is_empty()).then(|| driver.driver.clone()),
        steps,
        recorded_s: last_recorded.as_secs_f64(),
        events_recorded: recorded.len(),
        events_replayed: replayed.len(),
        matched_by_kind: Default::default(),
        matched: false,
        first_mismatch: None,
        replanned: None,
        wall_time_s: 0.0,
    };
    if options.replans() {
        report.replanned = Some(diff_plans(&recorded, &replayed));
    } else {
        compare(&recorded, &replayed, torn, last_recorded, &mut report);
    }
    report.wall_time_s = wall_start.elapsed().as_secs_f64();
    Ok(report)
}

fn compare(
    recorded: &[(Duration, Value)],
    replayed: &[(Duration, Value)],
    torn: bool,
    last_recorded: Duration,
    report: &mut ReplayReport,
) {
    let n = recorded.len().max(replayed.len());
    for i in 0..n {
        match (recorded.get(i), replayed.get(i)) {
            (Some((ta, a)), Some((tb, b))) if ta == tb && a == b => {
                *report.matched_by_kind.entry(event_kind(a)).or_insert(0) += 1;
            }
            // A torn file may stop in the middle of the last step's events.
            (None, Some((tb, _))) if torn && *tb >= last_recorded => continue,
            (a, b) => {
                let kind = a.or(b).map(|(_, v)| event_kind(v)).unwrap_or_default();
                report.first_mismatch = Some(Mismatch {
                    index: i,
                    t_s: a.or(b).map(|(t, _)| t.as_secs_f64()).unwrap_or(0.0),
                    kind,
                    recorded: a.map(|(_, v)| v.clone()).unwrap_or(Value::Null),
                    replayed: b.map(|(_, v)| v.clone()).unwrap_or(Value::Null),
                });
                return;
            }
        }
    }
    report.matched = true;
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

fn plans(events: &[(Duration, Value)]) -> Vec<(Duration, &Vec<Value>)> {
    events
        .iter()
        .filter(|(_, v)| event_kind(v) == "plan")
        .filter_map(|(t, v)| v.get("robots").and_then(Value::as_array).map(|r| (*t, r)))
        .collect()
}

fn diff_plans(recorded: &[(Duration, Value)], replanned: &[(Duration, Value)]) -> PlanDiff {
    let a = plans(recorded);
    let b = plans(replanned);
    let mut d = PlanDiff::default();
    let mut sum = 0.0;
    let (mut sa, mut na, mut sb, mut nb) = (0.0, 0usize, 0.0, 0usize);
    for ((t, ra), (_, rb)) in a.iter().zip(&b) {
        d.periods_compared += 1;
        for (x, y) in ra.iter().zip(rb.iter()) {
            if let Some(s) = sweeps(x) {
                sa += s;
                na += 1;
            }
            if let Some(s) = sweeps(y) {
                sb += s;
                nb += 1;
            }
            let (Some(ux), Some(uy)) = (accel(x), accel(y)) else {
                continue;
            };
            d.robot_plans_compared += 1;
            let diff =
                ((ux[0] - uy[0]).powi(2) + (ux[1] - uy[1]).powi(2) + (ux[2] - uy[2]).powi(2))
                    .sqrt();
            sum += diff;
            d.max_accel_diff_m_s2 = d.max_accel_diff_m_s2.max(diff);
            if diff > 0.0 {
                d.actions_changed += 1;
                d.first_change_t_s.get_or_insert(t.as_secs_f64());
            }
        }
    }
    if d.robot_plans_compared > 0 {
        d.mean_accel_diff_m_s2 = sum / d.robot_plans_compared as f64;
    }
    d.mean_sweeps_recorded = (na > 0).then(|| sa / na as f64);
    d.mean_sweeps_replanned = (nb > 0).then(|| sb / nb as f64);
    d
}

/// Open a recording and replay it.
pub fn replay_file(path: &Path, options: &ReplayOptions) -> Result<ReplayReport, ReplayError> {
    let reader = RecordingReader::open(path)?;
    replay_recording(&reader, options)
}
