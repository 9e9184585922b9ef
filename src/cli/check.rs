//! `flockd check CONFIG`: validate a config file and explain what it would fly.
//!
//! Prints the swarm (drones, their radios and mocap bodies), the packet budget of every
//! radio (⌈N/2⌉·pose_rate broadcast poses + N·setpoint_rate unicast setpoints, or in trajectory
//! mode N·planning_rate go-tos, against the
//! radio's budget) and the rates each of its drones gets (the scheduler's staggered slots at
//! the rates `station::rate_plan` grants: the full rates, or degraded by `rates.yield_first`
//! down to the floors), the flocking controller, rates, flight profile, failsafes and the
//! warnings. A bad config prints one line naming file, line, key path and problem and exits
//! with status 2. `--quiet` prints only problems.

use std::path::PathBuf;
use std::process::ExitCode;

use super::CliResult;
use crate::config::{ConfigError, FlockdConfig, Warning};

/// Examples under `flockd check --help`.
pub const EXAMPLES: &str = "\
Examples:
  flockd check configs/lab_radio.toml            explain the swarm, radios, budgets, warnings
  flockd check --quiet my.toml && flockd fly my.toml";

#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// Config file (TOML).
    pub config: PathBuf,
    /// Print only warnings and errors.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: CheckArgs) -> CliResult {
    match FlockdConfig::load_with_warnings(&args.config) {
        Ok((config, warnings)) => {
            if !args.quiet {
                print!("{}", explain(&config, &warnings)?);
            } else {
                for w in &warnings {
                    println!("warning: {w}");
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            eprintln!("error: {e}");
            Ok(ExitCode::from(2))
        }
    }
}

/// A unit enum as the config file spells it (its serialized name).
fn serialized_name<T: serde::Serialize>(value: &T) -> String {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::String(s)) => s,
        _ => "?".to_string(),
    }
}

/// `1 radio`, `2 radios`.
fn count(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// The widest of `items` (in characters), at least `min`: a column that never shifts.
fn width<'a>(items: impl Iterator<Item = &'a str>, min: usize) -> usize {
    items.map(|s| s.chars().count()).max().unwrap_or(0).max(min)
}

fn fmt_pos(p: &[f64; 3]) -> String {
    format!("[{:.2}, {:.2}, {:.2}]", p[0], p[1], p[2])
}

/// The human-readable explanation `flockd check` prints.
pub fn explain(config: &FlockdConfig, warnings: &[Warning]) -> Result<String, ConfigError> {
    use std::fmt::Write;
    let mut s = String::new();
    let n = config.drones.len();
    let assignment = config.drone_radio_indices()?;
    let loads = config.radio_loads()?;
    let _ = writeln!(
        s,
        "config OK: {}, {}",
        count(n, "drone", "drones"),
        count(config.radios.len(), "radio", "radios")
    );
    if !config.description.is_empty() {
        let _ = writeln!(s, "  {}", config.description);
    }
    let _ = writeln!(s, "\ndrones:");
    let index_w = n.saturating_sub(1).to_string().len() + 2;
    let name_w = width(config.drones.iter().map(|d| d.name.as_str()), 8);
    let uri_w = width(config.drones.iter().map(|d| d.uri.as_str()), 30);
    let body_w = width(config.drones.iter().map(|d| d.mocap_body_name()), 8);
    let radio_w = width(config.radios.iter().map(|r| r.name.as_str()), 8);
    for (i, d) in config.drones.iter().enumerate() {
        let radio = config
            .radios
            .get(assignment[i])
            .map_or("?", |r| r.name.as_str());
        let _ = writeln!(
            s,
            "  {:<index_w$} {:<name_w$} {:<uri_w$} radio {:<radio_w$} body {:<body_w$} start {}",
            format!("[{i}]"),
            d.name,
            d.uri,
            radio,
            d.mocap_body_name(),
            fmt_pos(&d.initial_position)
        );
    }
    let r = &config.rates;
    let mode = config.streaming.mode;
    let trajectory = mode == crate::config::StreamingMode::Trajectory;
    let (what, uplink_hz) = (
        config.streaming.plan_packets_name(),
        r.uplink_hz(&config.streaming),
    );
    let _ = writeln!(
        s,
        "\nradios (streaming.mode = \"{}\": poses broadcast 2 per packet at {} Hz, {what} unicast at {} Hz):",
        mode.name(),
        r.pose_hz,
        uplink_hz
    );
    for load in &loads {
        let radio = &config.radios[load.radio];
        let k = load.drones.len();
        let _ = writeln!(
            s,
            "  {:<8} {:<18} {k:>3} {}: ⌈{k}/2⌉·{} + {k}·{} = {:.0} + {:.0} = {:.0} packets/s of {:.0} ({:.0}%){}",
            radio.name,
            radio.uri,
            if k == 1 { "drone" } else { "drones" },
            r.pose_hz,
            uplink_hz,
            load.pose_packets_per_s,
            load.setpoint_packets_per_s,
            load.total_packets_per_s,
            load.budget_packets_per_s,
            100.0 * load.utilisation(),
            if load.utilisation() > 1.0 { "  OVER BUDGET" } else { "" }
        );
        let plan = &load.plan;
        let verdict = if !plan.floors_met {
            "below the floors"
        } else if plan.setpoint_hz >= uplink_hz && plan.pose_hz >= r.pose_hz {
            "full rates"
        } else {
            "degraded"
        };
        let policy = if trajectory {
            format!("{what} never yield")
        } else {
            format!("yield first: {}", r.yield_first.name())
        };
        let _ = writeln!(
            s,
            "           each drone gets {:.1} Hz {what} + {:.1} Hz poses, staggered ({:.0} packets/s; {verdict}; {policy})",
            plan.setpoint_hz, plan.pose_hz, plan.packets_per_s
        );
    }
    let f = &config.flocking;
    let p = f.resolve();
    let _ = writeln!(
        s,
        "\nflocking: {} controller, {} preset, k = {}, {}D, {} labels, planning at {} Hz (controller assumes {} Hz)",
        serialized_name(&f.controller),
        serialized_name(&f.preset),
        f.k,
        f.dims,
        p.n_labels(),
        r.planning_hz,
        p.planning_rate_hz
    );
    let fl = &config.flight;
    let mission = if fl.mission_duration_s > 0.0 {
        format!("{} s", fl.mission_duration_s)
    } else {
        "until an operator command".to_string()
    };
    let _ = writeln!(
        s,
        "flight: height {} m, takeoff {} s, flock {mission}, land {} s, firmware controller {} (stabilizer.controller = {})",
        fl.height_m,
        fl.takeoff_duration_s,
        fl.land_duration_s,
        serialized_name(&fl.controller),
        fl.controller.param_value()
    );
    let fs = &config.failsafe;
    let _ = writeln!(
        s,
        "failsafes: tracking stale after {} s → {}; link lost after {} s; pose jumps > {} m rejected; e-stop keep-alive {}",
        fs.tracking_stale_s,
        serialized_name(&fs.tracking_lost_action),
        fs.link_lost_s,
        fs.max_pose_jump_m,
        if fs.estop_watchdog {
            format!("every {} s", fs.estop_watchdog_period_s)
        } else {
            "off".to_string()
        }
    );
    let _ = writeln!(
        s,
        "limits: geofence {} .. {}, speed ≤ {} m/s, acceleration ≤ {} m/s²",
        fmt_pos(&config.geofence.min),
        fmt_pos(&config.geofence.max),
        config.limits.max_speed_m_s,
        config.limits.max_acceleration_m_s2
    );
    let _ = writeln!(s, "mocap: {}", config.mocap.kind());
    let rec = &config.recording;
    let _ = writeln!(
        s,
        "recording: {}",
        if rec.enabled {
            match &rec.path {
                Some(p) => p.display().to_string(),
                None => format!("{}/flockd-<unix time>.mcap", rec.dir.display()),
            }
        } else {
            "off".to_string()
        }
    );
    let _ = writeln!(
        s,
        "operator socket: {}",
        config.operator.socket_path().display()
    );
    if warnings.is_empty() {
        let _ = writeln!(s, "\nno warnings");
    } else {
        let _ = writeln!(s, "\n{}:", count(warnings.len(), "warning", "warnings"));
        for w in warnings {
            let _ = writeln!(s, "  warning: {w}");
        }
    }
    Ok(s)
}
