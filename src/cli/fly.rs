//! `flockd fly CONFIG`: fly in real time with the configured radios and mocap (the driver
//! is [`crate::drive::fly`]); prints the outcome and picks the exit code.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{SystemTime, UNIX_EPOCH};

use super::CliResult;
use crate::config::ranges::{self, float_flag};
use crate::config::FlockdConfig;
use crate::drive::fly::{run_fly, FlyOptions};
use crate::station::flight::SwarmPhase;

/// Examples under `flockd fly --help`.
pub const EXAMPLES: &str = "\
Examples:
  flockd fly configs/default.toml --duration 10        the simulated swarm (sim:// drones) in real time
  flockd fly configs/lab_radio.toml --wait-for-takeoff  connect, arm, then wait for `flockd ctl takeoff`
  flockd fly configs/lab_radio.toml --time-limit 120    land after 2 minutes at the latest
Before takeoff `fly` runs the pre-flight checks (`flockd preflight`) and refuses to take off,
exit status 1, when one fails; `--skip-preflight` skips them (dangerous).
  flockd fly configs/lab_radio.toml --live              watch it in Foxglove: ws://127.0.0.1:8765
Ctrl-C lands every drone; a second Ctrl-C (or `flockd ctl estop`) sends the emergency stop.";

#[derive(Debug, clap::Args)]
pub struct FlyArgs {
    /// Config file (TOML).
    pub config: PathBuf,
    /// Flocking time before the automatic landing, s (overrides `flight.mission_duration_s`).
    #[arg(long, value_parser = float_flag(&ranges::FLY_DURATION))]
    pub duration: Option<f64>,
    /// Write the recording here (default: the config's `[recording]` settings).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Do not write a recording.
    #[arg(long)]
    pub no_record: bool,
    /// Operator socket path. Default: the config's `[operator] socket`, else
    /// $XDG_RUNTIME_DIR/flockd.sock, else the fallback /tmp/flockd-<uid>/flockd.sock.
    #[arg(long)]
    pub socket: Option<PathBuf>,
    /// Wait for `flockd ctl takeoff` instead of taking off when armed.
    #[arg(long)]
    pub wait_for_takeoff: bool,
    /// Land at this many seconds after start if the flight is not over.
    #[arg(long, value_parser = float_flag(&ranges::FLY_TIME_LIMIT))]
    pub time_limit: Option<f64>,
    /// Seconds between the status lines on stderr (phase, drones airborne, link quality,
    /// failsafes).
    #[arg(long, default_value_t = 5.0, value_name = "SECONDS", value_parser = float_flag(&ranges::FLY_STATUS_INTERVAL))]
    pub status_interval: f64,
    /// Where plans are solved: `thread` (a planner thread; setpoints and poses keep their
    /// rates while it solves) or `in-step` (inside the core's step, which holds the loop
    /// for the solve; for comparing the loop timing the summary prints)
    #[arg(long, value_enum, default_value_t = PlannerPlacement::Thread)]
    pub planner: PlannerPlacement,
    /// DANGEROUS: take off without the pre-flight checks (battery, link, mocap pose,
    /// firmware params; see `flockd preflight`). Without it `fly` refuses to take off when
    /// a check fails.
    #[arg(long)]
    pub skip_preflight: bool,
    #[command(flatten)]
    pub live: super::live::LiveArgs,
}

/// `fly --planner`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlannerPlacement {
    Thread,
    InStep,
}

pub fn run(args: FlyArgs) -> CliResult {
    let config = match FlockdConfig::load(&args.config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    let record = if args.no_record || !config.recording.enabled {
        None
    } else {
        Some(args.record.clone().unwrap_or_else(|| {
            let unix = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0);
            config.recording.file_for_run(unix)
        }))
    };
    // A recording is never overwritten: refuse before anything is created or flown.
    if let Some(Err(e)) = record.as_deref().map(crate::record::refuse_existing) {
        eprintln!("error: recording: {e}");
        return Ok(ExitCode::from(2));
    }
    let live = match args.live.start(&config, "fly") {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    let options = FlyOptions {
        mission_s: args.duration,
        record,
        live: live.as_ref().map(crate::live::LiveServer::feed),
        socket: args
            .socket
            .clone()
            .unwrap_or_else(|| config.operator.socket_path()),
        auto_takeoff: !args.wait_for_takeoff,
        time_limit: args.time_limit.map(crate::model::saturating_secs),
        handle_signals: true,
        fail_core_at: None,
        config_source: args.config.display().to_string(),
        status_interval: Some(crate::model::saturating_secs(args.status_interval)),
        plan_in_step: args.planner == PlannerPlacement::InStep,
        skip_preflight: args.skip_preflight,
        swarm_bus: None,
    };
    eprintln!(
        "flockd fly: {} drone{}, {} radio{}; operator socket {}",
        config.drones.len(),
        if config.drones.len() == 1 { "" } else { "s" },
        config.radios.len(),
        if config.radios.len() == 1 { "" } else { "s" },
        options.socket.display()
    );
    if args.skip_preflight {
        eprintln!("flockd fly: --skip-preflight: taking off WITHOUT the pre-flight checks");
    }
    let flown = run_fly(&config, &options);
    let live_line = super::live::finish(live);
    match flown {
        Ok(report) if report.refused_by_preflight() => {
            if let Some(p) = &report.preflight {
                for problem in p.problems() {
                    eprintln!("preflight: {problem}");
                }
                eprintln!(
                    "flockd fly: refused to take off: the pre-flight checks failed for {} (`--skip-preflight` flies anyway: dangerous)",
                    p.failed_summary()
                );
            }
            if let Some(path) = &report.recording {
                println!("  recording: {}", path.display());
            }
            Ok(ExitCode::from(1))
        }
        Ok(report) => {
            let phases: Vec<String> = report
                .phases_reached
                .iter()
                .map(|p| p.name().to_string())
                .collect();
            println!(
                "flockd fly: {} after {:.1} s ({} steps); phases: {}",
                if report.finished {
                    "finished"
                } else {
                    "stopped"
                },
                report.duration_s,
                report.steps,
                phases.join(" → ")
            );
            if let Some(p) = &report.recording {
                println!("  recording: {}", p.display());
            }
            if let Some(line) = &live_line {
                println!("{line}");
            }
            println!("  loop: {}", report.loop_timing);
            let plans = &report.planning;
            let solve = report.solve_ms.map_or_else(String::new, |[p50, p99, max]| {
                format!("; solve p50 {p50:.1} ms, p99 {p99:.1} ms, max {max:.1} ms")
            });
            println!(
                "  plans: {} asked, {} applied ({} late), {} dropped{solve}",
                plans.requested, plans.applied, plans.late, plans.dropped
            );
            // An emergency stop ends the run (`finished`) but is never a success.
            let estopped = report.phases_reached.contains(&SwarmPhase::EmergencyStop);
            if estopped {
                println!(
                    "  the swarm was emergency-stopped: motors locked until each drone reboots"
                );
            }
            Ok(if report.finished && !estopped {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
        Err(e) => {
            eprintln!("error: {e}");
            Ok(ExitCode::from(2))
        }
    }
}
