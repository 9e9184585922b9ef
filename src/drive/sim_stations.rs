//! Several stations of one swarm simulated in one process (`flockd sim A.toml B.toml …`,
//! `flockd sim --stations N`): one [`SimRun`] per station, each with its own simulated
//! world, radios, mocap, core and recording, joined by an in-process [`LoopbackHub`] and
//! stepped in lock-step virtual time.
//!
//! Contract: every config has a `[swarm]` table with the same `name` and its own `station`
//! (names unique), and drone names are unique across the stations. Each 1 ms the stations
//! step in the order given, then their worlds; a message one station publishes is seen by
//! the stations after it in the same millisecond and by those before it in the next one,
//! always the same way, so the whole run is deterministic. A station whose run is over
//! (finished and settled, or at its time limit) leaves the bus (the others see it leave);
//! [`SimStations::drop_bus`] makes one leave mid-flight (a station that vanished: it flies
//! on alone, the others keep clear of its drones' last known positions). Separation is
//! measured across stations too, from the true states of every world
//! ([`SwarmSimReport::cross_min_separation_m`], [`SwarmSimReport::cross_collisions`]).

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::Serialize;

use super::sim::{SimError, SimOptions, SimReport, SimRun, COLLISION_M};
use crate::config::swarm::SwarmConfig;
use crate::config::FlockdConfig;
use crate::model::Vec3;
use crate::swarm::LoopbackHub;

/// Several stations' simulated flights in lock-step. See the module docs.
pub struct SimStations {
    hub: LoopbackHub,
    names: Vec<String>,
    runs: Vec<SimRun>,
    running: Vec<bool>,
    cross: CrossStation,
}

/// What the stations flew, together.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SwarmSimReport {
    /// Each station's name and its report (as `flockd sim` gives for one station).
    pub stations: Vec<(String, SimReport)>,
    /// Smallest distance between two drones of different stations, m.
    pub cross_min_separation_m: f64,
    /// Approaches closer than `COLLISION_M` between drones of different stations.
    pub cross_collisions: usize,
}

impl SwarmSimReport {
    /// Collisions within and across stations.
    pub fn collisions(&self) -> usize {
        self.cross_collisions
            + self
                .stations
                .iter()
                .map(|(_, r)| r.collisions)
                .sum::<usize>()
    }

    /// Smallest distance between any two drones of the swarm, m.
    pub fn min_separation_m(&self) -> f64 {
        self.stations
            .iter()
            .map(|(_, r)| r.min_separation_m)
            .fold(self.cross_min_separation_m, f64::min)
    }
}

#[derive(Debug, Default)]
struct CrossStation {
    min_separation: f64,
    /// Pairs (global drone indices) in an ongoing approach.
    close: std::collections::BTreeSet<(usize, usize)>,
    collisions: usize,
}

impl SimStations {
    /// Check the configs (see the module docs) and start every station; `options[i]` is
    /// station `i`'s.
    pub fn start(configs: &[FlockdConfig], options: &[SimOptions]) -> Result<Self, SimError> {
        let names = check_stations(configs)?;
        let hub = LoopbackHub::new();
        let mut runs = Vec::with_capacity(configs.len());
        for (config, options) in configs.iter().zip(options) {
            let mut run = SimRun::start(config, options)?;
            let name = config.swarm.as_ref().map_or("", |s| s.station.as_str());
            run.edges_mut().set_swarm_bus(Box::new(hub.endpoint(name)));
            runs.push(run);
        }
        Ok(Self {
            hub,
            running: vec![true; runs.len()],
            names,
            runs,
            cross: CrossStation {
                min_separation: f64::INFINITY,
                ..CrossStation::default()
            },
        })
    }

    /// The stations, in the order given.
    pub fn runs(&self) -> &[SimRun] {
        &self.runs
    }

    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Stations still on the bus, in joining order.
    pub fn on_bus(&self) -> Vec<String> {
        self.hub.stations()
    }

    /// The simulated time (every station's).
    pub fn now(&self) -> Duration {
        self.runs
            .iter()
            .zip(&self.running)
            .filter(|(_, r)| **r)
            .map(|(run, _)| run.now())
            .max()
            .unwrap_or_default()
    }

    /// Station `station` leaves the bus now (it flies on alone).
    pub fn drop_bus(&mut self, station: usize) {
        if let Some(run) = self.runs.get_mut(station) {
            run.edges_mut().drop_swarm_bus();
        }
    }

    /// One millisecond of every station still running. False once none is.
    pub fn step(&mut self) -> Result<bool, SimError> {
        let sample = self.now().as_millis().is_multiple_of(10);
        if sample {
            self.sample_cross();
        }
        for (run, running) in self.runs.iter_mut().zip(self.running.iter_mut()) {
            if *running && !run.step()? {
                *running = false;
                run.edges_mut().drop_swarm_bus();
            }
        }
        Ok(self.running.iter().any(|r| *r))
    }

    /// Sleep until the wall clock catches up (`--realtime`; the first station's pace).
    pub fn pace(&self) {
        if let Some(run) = self.runs.first() {
            run.pace();
        }
    }

    fn sample_cross(&mut self) {
        let mut drones: Vec<(usize, Vec3)> = Vec::new();
        for (s, run) in self.runs.iter().enumerate() {
            if let Ok(w) = run.world().lock() {
                drones.extend(w.true_states().iter().map(|st| (s, st.position)));
            }
        }
        for i in 0..drones.len() {
            for j in (i + 1)..drones.len() {
                if drones[i].0 == drones[j].0 {
                    continue;
                }
                let d = (drones[i].1 - drones[j].1).norm();
                self.cross.min_separation = self.cross.min_separation.min(d);
                if d < COLLISION_M {
                    if self.cross.close.insert((i, j)) {
                        self.cross.collisions += 1;
                    }
                } else {
                    self.cross.close.remove(&(i, j));
                }
            }
        }
    }

    /// End every station's run: the reports.
    pub fn finish(self) -> Result<SwarmSimReport, SimError> {
        let mut stations = Vec::with_capacity(self.runs.len());
        for (name, run) in self.names.into_iter().zip(self.runs) {
            stations.push((name, run.finish()?));
        }
        Ok(SwarmSimReport {
            stations,
            cross_min_separation_m: self.cross.min_separation,
            cross_collisions: self.cross.collisions,
        })
    }
}

/// Fly several stations of one swarm to the end (see the module docs).
pub fn run_sim_stations(
    configs: &[FlockdConfig],
    options: &[SimOptions],
) -> Result<SwarmSimReport, SimError> {
    let mut sim = SimStations::start(configs, options)?;
    while sim.step()? {
        sim.pace();
    }
    sim.finish()
}

/// The station names, after checking the configs belong together.
fn check_stations(configs: &[FlockdConfig]) -> Result<Vec<String>, SimError> {
    let invalid = |detail: String| SimError::Stations(detail);
    let mut names: Vec<String> = Vec::new();
    let mut swarm_name: Option<&str> = None;
    let mut drones: Vec<(&str, usize)> = Vec::new();
    for (i, config) in configs.iter().enumerate() {
        let Some(swarm) = &config.swarm else {
            return Err(invalid(format!(
                "station {}: the config has no [swarm] table (name, station)",
                i + 1
            )));
        };
        match swarm_name {
            Some(n) if n != swarm.name => {
                return Err(invalid(format!(
                    "station {}: swarm.name `{}` differs from `{n}`",
                    i + 1,
                    swarm.name
                )))
            }
            _ => swarm_name = Some(&swarm.name),
        }
        if names.contains(&swarm.station) {
            return Err(invalid(format!(
                "station {}: swarm.station `{}` is used twice",
                i + 1,
                swarm.station
            )));
        }
        names.push(swarm.station.clone());
        for d in &config.drones {
            if let Some((_, other)) = drones.iter().find(|(n, _)| *n == d.name) {
                return Err(invalid(format!(
                    "drone `{}` is in stations {} and {}",
                    d.name,
                    other + 1,
                    i + 1
                )));
            }
            drones.push((&d.name, i));
        }
    }
    Ok(names)
}

/// `path` with `-<station>` before its extension (`run.mcap` → `run-east.mcap`).
pub fn station_path(path: &Path, station: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = match path.extension() {
        Some(ext) => format!("{stem}-{station}.{}", ext.to_string_lossy()),
        None => format!("{stem}-{station}"),
    };
    path.with_file_name(name)
}

/// Split one config's swarm into `stations` configs of contiguous blocks of drones (as
/// equal as possible), named `s1`, `s2`, … in a swarm named after `swarm_name`; each keeps
/// every other table (radios, mocap, flight, …) and the failure drills of its own drones
/// (and those naming none), and gets the seed `sim.seed + i`.
pub fn split_config(
    config: &FlockdConfig,
    stations: usize,
    swarm_name: &str,
) -> Result<Vec<FlockdConfig>, SimError> {
    let n = config.drones.len();
    if stations == 0 || stations > n {
        return Err(SimError::Stations(format!(
            "cannot split {n} drones into {stations} stations"
        )));
    }
    let names: Vec<String> = (1..=stations).map(|i| format!("s{i}")).collect();
    let mut out = Vec::with_capacity(stations);
    let mut start = 0;
    for (i, name) in names.iter().enumerate() {
        let count = n / stations + usize::from(i < n % stations);
        let mut c = config.clone();
        c.drones = config.drones[start..start + count].to_vec();
        start += count;
        c.sim.seed = config.sim.seed.wrapping_add(i as u64);
        let own = &c.drones;
        c.sim
            .faults
            .retain(|f| f.drone().is_none_or(|d| own.iter().any(|o| o.name == d)));
        let mut swarm = config
            .swarm
            .clone()
            .unwrap_or_else(|| SwarmConfig::named(swarm_name, name));
        swarm.station = name.clone();
        swarm.stations = names.clone();
        c.swarm = Some(swarm);
        c.validate().map_err(SimError::Config)?;
        out.push(c);
    }
    Ok(out)
}
