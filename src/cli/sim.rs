//! `flockd sim [CONFIG]`: fly a simulated swarm in virtual time (the driver is
//! [`crate::drive::sim`]); prints a summary, writes `--report FILE.json`, picks the exit code.

use std::path::PathBuf;
use std::process::ExitCode;

use super::CliResult;
use crate::config::ranges::{self, count_flag, float_flag};
use crate::config::FlockdConfig;
use crate::drive::sim::{run_sim, SimError, SimOptions, SimReport, COLLISION_M};

/// Examples under `flockd sim --help`.
pub const EXAMPLES: &str = "\
Examples:
  flockd sim                                            the built-in default config: 10 drones, 30 s of flocking
  flockd sim configs/sim_50.toml --duration 10 --report report.json
  flockd sim configs/default.toml --no-record --realtime
  flockd sim configs/default.toml --live                 watch it in Foxglove: ws://127.0.0.1:8765 (paced to the wall clock)
  flockd sim configs/default.toml --stations 3          the same swarm split across 3 stations (s1, s2, s3) in lock-step
  flockd sim east.toml west.toml                        one station per config, each with its own [swarm] station";

#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Config file (TOML); the built-in `configs/default.toml` when absent. Several: one
    /// station of one swarm each (every one with a `[swarm]` table), simulated together.
    #[arg(value_name = "CONFIG")]
    pub configs: Vec<PathBuf>,
    /// Split the config's drones into this many stations of one swarm (`s1`, `s2`, …),
    /// simulated together over an in-process bus.
    #[arg(long, value_parser = count_flag(&ranges::SIM_STATIONS))]
    pub stations: Option<usize>,
    /// This config is one station of a swarm whose other stations are simulated by other
    /// `flockd sim --join-swarm` processes: join them over the config's Zenoh bus
    /// (`[swarm]`, `[swarm.zenoh]`) and keep one simulated clock with them.
    #[arg(long)]
    pub join_swarm: bool,
    /// Pace the simulation to the wall clock.
    #[arg(long)]
    pub realtime: bool,
    /// Flocking time before the automatic landing, s (overrides `flight.mission_duration_s`).
    #[arg(long, value_parser = float_flag(&ranges::SIM_DURATION))]
    pub duration: Option<f64>,
    /// Write the run's metrics as JSON to this file.
    #[arg(long, value_name = "FILE.json")]
    pub report: Option<PathBuf>,
    /// Write the recording here (default: the config's `[recording]` settings).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Do not write a recording.
    #[arg(long)]
    pub no_record: bool,
    /// Serving live paces the simulation to the wall clock (as `--realtime`).
    #[command(flatten)]
    pub live: super::live::LiveArgs,
}

/// A few lines for the terminal.
pub fn summary(report: &SimReport) -> String {
    let mut s = String::new();
    let phases: Vec<String> = report
        .phases_reached
        .iter()
        .map(|p| p.name().to_string())
        .collect();
    s += &format!(
        "flockd sim: {} drones, {:.1} s simulated in {:.1} s ({:.1}x real time), {}\n",
        report.drones,
        report.sim_time_s,
        report.wall_time_s,
        report.real_time_factor,
        if report.finished {
            "finished"
        } else {
            "NOT finished"
        }
    );
    s += &format!("  phases: {}\n", phases.join(" → "));
    if let Some(m) = &report.flock_metrics {
        s += &format!(
                "  flock ({:.1} s): d_nn {:.2} m, mean distance {:.2} m, D_v^nb {:.3} m/s, order {:.2}, components {}\n",
                report.flock_time_s,
                m.nearest_neighbour_spacing,
                m.average_distance,
                m.neighbour_velocity_difference,
                m.order_parameter,
                m.components
            );
    }
    s += &format!(
            "  safety: min separation {:.2} m, collisions (< {COLLISION_M} m) {}, failsafes {}, rejected poses {}\n",
            report.min_separation_m,
            report.collisions,
            report.failsafe_events,
            report.tracker.rejected()
        );
    for c in &report.collision_events {
        s += &format!(
            "  collision at {:.2} s: {} ({}) and {} ({}), closest {:.3} m\n",
            c.t_s,
            c.drones[0],
            c.phases[0].name(),
            c.drones[1],
            c.phases[1].name(),
            c.closest_m
        );
    }
    let o = &report.outcomes;
    s += &format!(
        "  tracking error: rms {:.3} m, max {:.3} m; on the ground {}/{}; outcomes: landed {}, stopped blind {}, stopped {}, lost {}, e-stopped {}, takeoff failed {}, not flown {}, in flight {}\n",
        report.tracking_error_rms_m,
        report.tracking_error_max_m,
        report.per_drone.iter().filter(|d| d.landed).count(),
        report.drones,
        o.landed,
        o.stopped_blind,
        o.stopped,
        o.lost,
        o.emergency_stopped,
        o.takeoff_failed,
        o.not_flown,
        o.in_flight
    );
    let problems = verdict(report);
    s += &if problems.is_empty() {
        "  verdict: PASS\n".to_string()
    } else {
        format!("  verdict: FAIL: {}\n", problems.join("; "))
    };
    for r in &report.radios {
        s += &format!(
                "  {}: {} drones, {:.0} packets/s mean, {} peak (budget {:.0}); flocking: {:.0} setpoints/s, {:.0} poses/s\n",
                r.name,
                r.drones,
                r.mean_packets_per_s,
                r.peak_packets_per_s,
                r.budget_packets_per_s,
                r.flock_setpoints_per_s,
                r.flock_poses_per_s
            );
    }
    if let Some(p) = &report.recording {
        s += &format!("  recording: {}\n", p.display());
    }
    s
}

pub fn run(args: SimArgs) -> CliResult {
    if args.join_swarm {
        return super::sim_joined::run(args);
    }
    if args.configs.len() > 1 || args.stations.is_some() {
        return super::sim_stations::run(args);
    }
    let (config, name) = match args.configs.first() {
        Some(path) => match FlockdConfig::load(path) {
            Ok(c) => (c, path.display().to_string()),
            Err(e) => {
                eprintln!("flockd sim: {e}");
                return Ok(ExitCode::from(2));
            }
        },
        None => (
            FlockdConfig::default_config()?,
            crate::config::DEFAULT_CONFIG_NAME.to_string(),
        ),
    };
    let record = recording_path(&args, &config);
    if let Err(code) = prepare_recording(record.as_deref())? {
        return Ok(code);
    }
    let live = match args.live.start(&config, "sim") {
        Ok(l) => l,
        Err(e) => {
            eprintln!("flockd sim: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    let progress = super::progress::SimProgressDisplay::for_stderr();
    let options = SimOptions {
        mission_s: args.duration,
        realtime: args.realtime || live.is_some(),
        record,
        live: live.as_ref().map(crate::live::LiveServer::feed),
        config_source: name.clone(),
        progress: Some(progress.hook()),
        ..SimOptions::default()
    };
    let run = run_sim(&config, &options);
    progress.finish();
    let mut report = run?;
    report.config = name;
    print!("{}", summary(&report));
    if let Some(line) = super::live::finish(live) {
        println!("{line}");
    }
    write_report(args.report.as_deref(), &report, verdict(&report).is_empty())
}

/// Write `report` as JSON to `path` (when asked for); exit 0 when it `passed`, else 1.
pub fn write_report(
    path: Option<&std::path::Path>,
    report: &impl serde::Serialize,
    passed: bool,
) -> CliResult {
    if let Some(path) = path {
        let json = serde_json::to_string_pretty(report)?;
        std::fs::write(path, json).map_err(|e| SimError::Report {
            path: path.display().to_string(),
            detail: e.to_string(),
        })?;
    }
    Ok(if passed {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// Where the run is recorded: `--record`, else the config's `[recording]` (none with
/// `--no-record` or `recording.enabled = false`).
pub fn recording_path(args: &SimArgs, config: &FlockdConfig) -> Option<PathBuf> {
    if args.no_record || !config.recording.enabled {
        return None;
    }
    Some(args.record.clone().unwrap_or_else(|| {
        let unix = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        config.recording.file_for_run(unix)
    }))
}

/// Refuse to overwrite a recording (before anything is created or simulated: `Err` holds
/// the exit code) and create its directory.
pub fn prepare_recording(
    record: Option<&std::path::Path>,
) -> std::io::Result<Result<(), ExitCode>> {
    if let Some(Err(e)) = record.map(crate::record::refuse_existing) {
        eprintln!("flockd sim: recording: {e}");
        return Ok(Err(ExitCode::from(2)));
    }
    if let Some(dir) = record.and_then(|p| p.parent()) {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir)?;
        }
    }
    Ok(Ok(()))
}

/// What makes the run a failure (empty: it passed): the mission did not finish, drones
/// collided, a drone did not end on the ground at rest, or the station had to stop a drone
/// blind, lost one, or left one in flight.
pub fn verdict(report: &SimReport) -> Vec<String> {
    let mut problems = Vec::new();
    if !report.finished {
        problems.push("the mission did not finish".to_string());
    }
    if report.collisions > 0 {
        problems.push(format!("{} collisions", report.collisions));
    }
    let not_down: Vec<&str> = report
        .per_drone
        .iter()
        .filter(|d| !(d.landed && d.motors_off))
        .map(|d| d.name.as_str())
        .collect();
    if !not_down.is_empty() {
        problems.push(format!(
            "{} drones not on the ground with motors off at the end ({})",
            not_down.len(),
            not_down.join(", ")
        ));
    }
    let o = &report.outcomes;
    for (n, what) in [
        (o.stopped_blind, "stopped blind"),
        (o.stopped, "stopped in the air"),
        (o.lost, "lost"),
        (o.in_flight, "still in flight"),
        (o.takeoff_failed, "failed to take off"),
    ] {
        if n > 0 {
            problems.push(format!("{n} {what}"));
        }
    }
    problems
}
