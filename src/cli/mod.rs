//! Command-line interface: one file per subcommand, each with its clap `Args` and `run`.
//!
//! Contract: `run` returns the process exit code for expected outcomes (including bad
//! user input, which prints one clear line on stderr and exits non-zero) and `Err` only for
//! unexpected failures, which `main` prints and turns into exit status 1.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub mod bench;
pub mod check;
pub mod crtp;
pub mod ctl;
pub mod flock;
pub mod flock_suite;
pub mod fly;
pub mod lab;
pub mod live;
pub mod mocap;
pub mod plan;
pub mod preflight;
pub mod progress;
pub mod replay;
pub mod report;
pub mod scan;
pub mod sim;
pub mod sim_check;
pub mod sim_joined;
pub mod sim_stations;
pub mod stdout;

/// Result of a subcommand.
pub type CliResult = Result<ExitCode, Box<dyn std::error::Error + Send + Sync>>;

#[derive(Debug, Parser)]
#[command(
    name = "flockd",
    version,
    about = "Crazyflie swarm ground station with mean-field flocking control"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Encode or decode CRTP packets (JSON <-> radio bytes).
    Crtp(crtp::CrtpArgs),
    /// Solve one planning period for a scene and print the plans as JSON.
    Plan(plan::PlanArgs),
    /// Run a point-mass swarm with a flocking controller; write metrics and plots.
    #[command(after_help = flock::EXAMPLES)]
    Flock(flock::FlockArgs),
    /// Benchmarks that print numbers.
    #[command(after_help = bench::EXAMPLES)]
    Bench(bench::BenchArgs),
    /// Fly a few simulated drones through takeoff, a trajectory and landing over CRTP.
    SimCheck(sim_check::SimCheckArgs),
    /// Fly a simulated swarm in virtual time (the default config when none is given).
    #[command(after_help = sim::EXAMPLES)]
    Sim(sim::SimArgs),
    /// Fly in real time with the configured radios and mocap.
    #[command(after_help = fly::EXAMPLES)]
    Fly(fly::FlyArgs),
    /// Serve simulated Crazyflies over UDP in real time (cflib's `udp://` links).
    Lab(lab::LabArgs),
    /// Re-run a recording through the station core and compare.
    Replay(replay::ReplayArgs),
    /// Write an HTML report with figures of a recorded flight.
    #[command(after_help = report::EXAMPLES)]
    Report(report::ReportArgs),
    /// Talk to a running daemon (status, land, estop, takeoff).
    #[command(after_help = ctl::EXAMPLES)]
    Ctl(ctl::CtlArgs),
    /// Validate a config file and explain it.
    #[command(after_help = check::EXAMPLES)]
    Check(check::CheckArgs),
    /// List Crazyradio dongles and the Crazyflies that answer.
    Scan(scan::ScanArgs),
    /// Show live mocap bodies and rates.
    Mocap(mocap::MocapArgs),
    /// Check every drone before flying: link, battery, mocap pose, firmware params.
    #[command(after_help = preflight::EXAMPLES)]
    Preflight(preflight::PreflightArgs),
}

pub fn run(cli: Cli) -> CliResult {
    match cli.command {
        Command::Crtp(a) => crtp::run(a),
        Command::Plan(a) => plan::run(a),
        Command::Flock(a) => flock::run(a),
        Command::Bench(a) => bench::run(a),
        Command::SimCheck(a) => sim_check::run(a),
        Command::Sim(a) => sim::run(a),
        Command::Fly(a) => fly::run(a),
        Command::Lab(a) => lab::run(a),
        Command::Replay(a) => replay::run(a),
        Command::Report(a) => report::run(a),
        Command::Ctl(a) => ctl::run(a),
        Command::Check(a) => check::run(a),
        Command::Scan(a) => scan::run(a),
        Command::Mocap(a) => mocap::run(a),
        Command::Preflight(a) => preflight::run(a),
    }
}
