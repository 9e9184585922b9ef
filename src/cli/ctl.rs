//! `flockd ctl status|land|estop|takeoff`: talk to a running `flockd fly` over its operator
//! socket (protocol and security: `crate::drive::operator_socket`; where the socket lives:
//! `crate::drive::socket_path`).

use std::path::PathBuf;
use std::process::ExitCode;

use super::CliResult;
use crate::config::FlockdConfig;
use crate::drive::operator_socket::{request, Request};
use crate::station::io::StatusReport;

/// Examples under `flockd ctl --help`.
pub const EXAMPLES: &str = "\
Examples (from another shell while `flockd fly` runs; one command at a time):
  flockd ctl status                 phase, drones, links as tables
  flockd ctl status --json          the same as one JSON object (stable field names)
  flockd ctl takeoff                start the takeoff of `flockd fly --wait-for-takeoff`
  flockd ctl land                   land every drone and end the flight
  flockd ctl estop                  emergency stop: motors off, locked until reboot
  flockd ctl --config configs/lab_radio.toml status   the socket named in that config's [operator] table";

#[derive(Debug, clap::Args)]
pub struct CtlArgs {
    #[command(subcommand)]
    pub command: CtlCommand,
    /// Socket path. Default: the `[operator] socket` of --config, else
    /// $XDG_RUNTIME_DIR/flockd.sock (when that names an absolute directory), else the
    /// fallback /tmp/flockd-<uid>/flockd.sock. Only a daemon of your own uid is talked to.
    #[arg(long, global = true)]
    pub socket: Option<PathBuf>,
    /// Read the socket path from this config's `[operator]` table.
    #[arg(long, global = true)]
    pub config: Option<PathBuf>,
    /// Print the daemon's answer as one JSON object: `ok`, then `message`, `error` or `status`
    /// (`t`, `phase`, `drones[]`, `radios[]`, `tracker`; phases by their snake_case names).
    #[arg(long, global = true)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::Subcommand)]
pub enum CtlCommand {
    /// Phase, per-drone state and link quality.
    Status,
    /// Land every drone and end the flight.
    Land,
    /// Emergency stop every drone (motors off, locked until reboot).
    Estop,
    /// Start the takeoff (when the daemon waits for it).
    Takeoff,
}

impl From<CtlCommand> for Request {
    fn from(c: CtlCommand) -> Self {
        match c {
            CtlCommand::Status => Request::Status,
            CtlCommand::Land => Request::Land,
            CtlCommand::Estop => Request::Estop,
            CtlCommand::Takeoff => Request::Takeoff,
        }
    }
}

/// The text `flockd ctl status` prints: one header line, a table of drones (phase and
/// failsafe by their serialized names, as in every other output), a table of radios, and
/// for a station of a swarm of several the other stations and their drones.
pub fn format_status(report: &StatusReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let airborne = report
        .drones
        .iter()
        .filter(|d| d.phase.is_airborne())
        .count();
    let _ = writeln!(
        s,
        "t = {:.1} s, phase {}, {} drones ({} airborne)",
        report.t,
        report.phase.name(),
        report.drones.len(),
        airborne
    );
    let name_w = report
        .drones
        .iter()
        .map(|d| d.name.chars().count())
        .max()
        .unwrap_or(0)
        .max("drone".len());
    let _ = writeln!(
        s,
        "  {:<name_w$}  {:<17}  {:>22}  {:>6}  {:<8}  failsafe",
        "drone", "phase", "position m", "link", "tracking"
    );
    for d in &report.drones {
        // Fixed-width components (and no "-0.00"), so every column lines up.
        let pos = d.position.map_or("-".to_string(), |p| {
            let c = |v: f64| if v.abs() < 0.005 { 0.0 } else { v };
            format!("{:>6.2} {:>6.2} {:>5.2}", c(p.x), c(p.y), c(p.z))
        });
        let _ = writeln!(
            s,
            "  {:<name_w$}  {:<17}  {:>22}  {:>5.1}%  {:<8}  {}",
            d.name,
            d.phase.name(),
            pos,
            100.0 * d.link_quality,
            if d.tracking_stale { "stale" } else { "ok" },
            d.failsafe.map_or("-", |f| f.name())
        );
    }
    if !report.radios.is_empty() {
        let _ = writeln!(
            s,
            "  {:<5}  {:>8}  {:>9}  {:>9}  {:>8}  {:>8}  {:>6}  {:>11}  {:>10}",
            "radio",
            "budget/s",
            "setpoints",
            "poses",
            "commands",
            "e-stops",
            "acked",
            "over budget",
            "max wait"
        );
    }
    for r in &report.radios {
        let st = &r.stats;
        let unicast = st.command.sent + st.setpoint.sent + st.estop.sent;
        let acked = st.command.acked + st.setpoint.acked + st.estop.acked;
        let acked_pct = if unicast == 0 {
            "-".to_string()
        } else {
            format!("{:.1}%", 100.0 * acked as f64 / unicast as f64)
        };
        let over_budget = st.estop.over_budget
            + st.command.over_budget
            + st.setpoint.over_budget
            + st.pose.over_budget;
        let max_wait_ms = 1000.0
            * [&st.estop, &st.command, &st.setpoint, &st.pose]
                .iter()
                .map(|c| c.queue_age_max_s)
                .fold(0.0, f64::max);
        let _ = writeln!(
            s,
            "  {:<5}  {:>8.0}  {:>9}  {:>9}  {:>8}  {:>8}  {:>6}  {:>11}  {:>7.1} ms",
            r.radio,
            r.budget_packets_per_s,
            st.setpoint.sent,
            st.pose.sent,
            st.command.sent,
            st.estop.sent,
            acked_pct,
            over_budget,
            max_wait_ms
        );
    }
    format_swarm(&mut s, report);
    s
}

/// The other stations of the swarm (a station of several): one line per station, then
/// one per drone of it, as last heard.
fn format_swarm(s: &mut String, report: &StatusReport) {
    use std::fmt::Write;
    if report.stations.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "swarm: this station {}, {} other stations",
        report.station.as_deref().unwrap_or("-"),
        report.stations.len()
    );
    for st in &report.stations {
        let heard = st
            .silent_s
            .map_or("never heard".to_string(), |t| format!("heard {t:.1} s ago"));
        let _ = writeln!(
            s,
            "  station {}: phase {}, ready for {}, {heard}{}",
            st.station,
            st.phase.map_or("-", |p| p.name()),
            st.ready_for.map_or("-", |p| p.name()),
            if st.gone { ", GONE" } else { "" }
        );
        for d in &st.drones {
            let p = d.position;
            let _ = writeln!(
                s,
                "    {:<10}  {:<17}  {:>6.2} {:>6.2} {:>5.2}  {}",
                d.name,
                d.phase.name(),
                p.x,
                p.y,
                p.z,
                if d.stale { "stale" } else { "ok" }
            );
        }
    }
}

fn socket_path(args: &CtlArgs) -> Result<PathBuf, String> {
    if let Some(p) = &args.socket {
        return Ok(p.clone());
    }
    if let Some(c) = &args.config {
        let config = FlockdConfig::load(c).map_err(|e| e.to_string())?;
        return Ok(config.operator.socket_path());
    }
    Ok(crate::config::default_socket_path())
}

pub fn run(args: CtlArgs) -> CliResult {
    let path = match socket_path(&args) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let answer = runtime.block_on(request(&path, args.command.into()));
    match answer {
        Ok(response) => {
            if args.json {
                let json = serde_json::to_string_pretty(&response)?;
                super::stdout::write_answer(&format!("{json}\n"))?;
            } else if let Some(status) = &response.status {
                super::stdout::write_answer(&format_status(status))?;
            } else if let Some(m) = &response.message {
                super::stdout::write_answer(&format!("{m}\n"))?;
            }
            if response.ok {
                Ok(ExitCode::SUCCESS)
            } else {
                if !args.json {
                    eprintln!(
                        "error: {}",
                        response.error.as_deref().unwrap_or("the daemon refused")
                    );
                }
                Ok(ExitCode::from(1))
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            Ok(ExitCode::from(2))
        }
    }
}
