//! `flockd sim A.toml B.toml …` and `flockd sim [CONFIG] --stations N`: several stations
//! of one swarm simulated together in lock-step (the driver is
//! [`crate::drive::sim_stations`]). Prints each station's summary and the swarm's, writes
//! one recording per station (`<file>-<station>.mcap`, each replays on its own) and
//! `--report FILE.json` with every station's report; the exit code is 0 when every
//! station passed and no drones of different stations collided.

use std::process::ExitCode;

use super::sim::{prepare_recording, recording_path, summary, verdict, write_report, SimArgs};
use super::CliResult;
use crate::config::FlockdConfig;
use crate::drive::sim::COLLISION_M;
use crate::drive::sim::{SimError, SimOptions};
use crate::drive::sim_stations::{run_sim_stations, split_config, station_path, SwarmSimReport};

/// Run several stations (see the module docs).
pub fn run(args: SimArgs) -> CliResult {
    if args.live.live.is_some() {
        eprintln!("flockd sim: --live serves one station; run several stations without it");
        return Ok(ExitCode::from(2));
    }
    let mut loaded = Vec::new();
    if args.configs.is_empty() {
        loaded.push((
            FlockdConfig::default_config()?,
            crate::config::DEFAULT_CONFIG_NAME.to_string(),
        ));
    }
    for path in &args.configs {
        match FlockdConfig::load(path) {
            Ok(c) => loaded.push((c, path.display().to_string())),
            Err(e) => {
                eprintln!("flockd sim: {e}");
                return Ok(ExitCode::from(2));
            }
        }
    }
    let stations: Vec<(FlockdConfig, String)> = match args.stations {
        Some(n) => {
            if loaded.len() != 1 {
                eprintln!(
                    "flockd sim: --stations splits one config; {} given",
                    loaded.len()
                );
                return Ok(ExitCode::from(2));
            }
            let (config, name) = loaded.remove(0);
            match split_config(&config, n, "sim") {
                Ok(configs) => configs.into_iter().map(|c| (c, name.clone())).collect(),
                Err(e) => {
                    eprintln!("flockd sim: {e}");
                    return Ok(ExitCode::from(2));
                }
            }
        }
        None => loaded,
    };
    let mut options = Vec::with_capacity(stations.len());
    for (config, source) in &stations {
        let station = config.swarm.as_ref().map_or("", |s| s.station.as_str());
        let record = recording_path(&args, config).map(|p| station_path(&p, station));
        if let Err(code) = prepare_recording(record.as_deref())? {
            return Ok(code);
        }
        options.push(SimOptions {
            mission_s: args.duration,
            realtime: args.realtime,
            record,
            config_source: source.clone(),
            ..SimOptions::default()
        });
    }
    let configs: Vec<FlockdConfig> = stations.iter().map(|(c, _)| c.clone()).collect();
    let mut report = match run_sim_stations(&configs, &options) {
        Ok(r) => r,
        Err(SimError::Stations(e)) => {
            eprintln!("flockd sim: {e}");
            return Ok(ExitCode::from(2));
        }
        Err(e) => return Err(e.into()),
    };
    for ((_, r), (_, source)) in report.stations.iter_mut().zip(&stations) {
        r.config = source.clone();
    }
    print!("{}", swarm_summary(&report));
    let passed = swarm_verdict(&report).is_empty();
    write_report(args.report.as_deref(), &report, passed)
}

/// Every station's summary, then the swarm's lines.
pub fn swarm_summary(report: &SwarmSimReport) -> String {
    let mut s = String::new();
    for (name, r) in &report.stations {
        s += &format!("station {name}:\n{}", summary(r));
    }
    let drones: usize = report.stations.iter().map(|(_, r)| r.drones).sum();
    s += &format!(
        "swarm: {} stations, {drones} drones; min separation {:.2} m (across stations {:.2} m), collisions (< {COLLISION_M} m) {} ({} across stations)\n",
        report.stations.len(),
        report.min_separation_m(),
        report.cross_min_separation_m,
        report.collisions(),
        report.cross_collisions
    );
    let problems = swarm_verdict(report);
    s += &if problems.is_empty() {
        "swarm verdict: PASS\n".to_string()
    } else {
        format!("swarm verdict: FAIL: {}\n", problems.join("; "))
    };
    s
}

/// What makes the swarm's run a failure: any station's verdict, collisions across stations.
pub fn swarm_verdict(report: &SwarmSimReport) -> Vec<String> {
    let mut problems: Vec<String> = report
        .stations
        .iter()
        .flat_map(|(name, r)| verdict(r).into_iter().map(move |p| format!("{name}: {p}")))
        .collect();
    if report.cross_collisions > 0 {
        problems.push(format!(
            "{} collisions across stations",
            report.cross_collisions
        ));
    }
    problems
}
