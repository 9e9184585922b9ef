//! `flockd sim STATION.toml --join-swarm`: one station of a swarm whose stations are
//! simulated by separate processes, on one simulated clock over Zenoh (the driver is
//! [`crate::drive::sim_joined`]). Prints the station's summary and a `lock-step:` line
//! (peers, wall time waited for them, Zenoh traffic), writes its recording and
//! `--report FILE.json`; the exit code is 0 when the station passed.

use std::process::ExitCode;

use super::sim::{prepare_recording, recording_path, summary, verdict, write_report, SimArgs};
use super::CliResult;
use crate::config::FlockdConfig;
use crate::drive::sim::{SimError, SimOptions};
use crate::drive::sim_joined::{run_sim_joined, JoinedSimReport};

/// Run one joined station (see the module docs).
pub fn run(args: SimArgs) -> CliResult {
    let refuse = |why: &str| {
        eprintln!("flockd sim: {why}");
        Ok(ExitCode::from(2))
    };
    if args.stations.is_some() || args.configs.len() != 1 {
        return refuse(
            "--join-swarm runs one station: give exactly one config, without --stations",
        );
    }
    if args.live.live.is_some() {
        return refuse("--join-swarm does not serve a live view");
    }
    let path = &args.configs[0];
    let config = match FlockdConfig::load(path) {
        Ok(c) => c,
        Err(e) => return refuse(&e.to_string()),
    };
    let record = recording_path(&args, &config);
    if let Err(code) = prepare_recording(record.as_deref())? {
        return Ok(code);
    }
    let options = SimOptions {
        mission_s: args.duration,
        realtime: args.realtime,
        record,
        config_source: path.display().to_string(),
        ..SimOptions::default()
    };
    let mut joined = match run_sim_joined(&config, &options) {
        Ok(r) => r,
        Err(SimError::Stations(e)) => return refuse(&e),
        Err(e) => return Err(e.into()),
    };
    joined.report.config = path.display().to_string();
    print!("station {}:\n{}", joined.station, summary(&joined.report));
    println!("{}", lockstep_line(&joined));
    let passed = verdict(&joined.report).is_empty();
    write_report(args.report.as_deref(), &joined, passed)
}

/// The `lock-step:` line.
pub fn lockstep_line(r: &JoinedSimReport) -> String {
    let wall = r.report.wall_time_s.max(1e-9);
    let names = |v: &[String]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    format!(
        "lock-step: waited {:.1} s of {:.1} s for peers; missing at start: {}; gone: {}; given up on: {}; zenoh sent {} messages ({:.0}/s, {:.2} MB/s), received {} ({:.0}/s, {:.2} MB/s)",
        r.waited_s,
        r.report.wall_time_s,
        names(&r.missing_at_start),
        names(&r.peers_gone),
        names(&r.given_up_on),
        r.sent_messages,
        r.sent_messages as f64 / wall,
        r.sent_bytes as f64 / wall / 1e6,
        r.received_messages,
        r.received_messages as f64 / wall,
        r.received_bytes as f64 / wall / 1e6,
    )
}
