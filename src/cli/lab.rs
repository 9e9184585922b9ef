//! `flockd lab [CONFIG]`: serve the config's drones as simulated Crazyflies over UDP in
//! real time (the driver is [`crate::drive::lab`]), one port per drone in cflib's
//! convention. Prints the URIs at start, a one-line summary per drone at the end, and
//! writes `--report FILE.json`. Ctrl-C stops it; so does `--duration`.

use std::net::IpAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use super::CliResult;
use crate::config::ranges::{self, count_flag, float_flag};
use crate::config::{FlockdConfig, SimEstimator};
use crate::drive::lab::{Lab, LabOptions, DEFAULT_BASE_PORT};
use crate::model::saturating_secs;

#[derive(Debug, clap::Args)]
pub struct LabArgs {
    /// Config file (TOML); the built-in `configs/default.toml` when absent.
    pub config: Option<PathBuf>,
    /// Serve the first N configured drones (default: all).
    #[arg(long, value_parser = count_flag(&ranges::LAB_DRONES))]
    pub drones: Option<usize>,
    /// UDP port of the first drone; drone i listens on BASE_PORT + i.
    #[arg(long, default_value_t = DEFAULT_BASE_PORT)]
    pub base_port: u16,
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: IpAddr,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long, value_parser = float_flag(&ranges::LAB_DURATION))]
    pub duration: Option<f64>,
    /// Estimator of the simulated drones (default: the config's `[sim] estimator`);
    /// `true-state` for clients that send no mocap poses.
    #[arg(long, value_enum)]
    pub estimator: Option<EstimatorArg>,
    /// Also serve the simulated mocap as a VRPN tracker server on this TCP and UDP port
    /// (UDP-mode and TCP-only clients; one tracker per drone, named as its mocap body;
    /// VRPN's usual port is 3883).
    #[arg(long, value_name = "PORT")]
    pub vrpn_port: Option<u16>,
    /// Write the lab's report (per drone: datagrams, highest and final position) as JSON.
    #[arg(long, value_name = "FILE.json")]
    pub report: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum EstimatorArg {
    TrueState,
    ExternalPose,
}

pub fn run(args: LabArgs) -> CliResult {
    let config = match &args.config {
        Some(path) => match FlockdConfig::load(path) {
            Ok(c) => c,
            Err(e) => {
                eprintln!("error: {e}");
                return Ok(ExitCode::from(2));
            }
        },
        None => FlockdConfig::default_config()?,
    };
    // `--duration` is range-checked by its parser.
    let duration = args.duration.map(saturating_secs);
    let options = LabOptions {
        drones: args.drones,
        host: args.host,
        base_port: args.base_port,
        duration,
        estimator: args.estimator.map(|e| match e {
            EstimatorArg::TrueState => SimEstimator::TrueState,
            EstimatorArg::ExternalPose => SimEstimator::ExternalPose,
        }),
        vrpn_port: args.vrpn_port,
    };
    let lab = match Lab::bind(&config, &options) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    let names: Vec<&str> = config.drones.iter().map(|d| d.name.as_str()).collect();
    for (name, uri) in names.iter().zip(lab.uris()) {
        println!("flockd lab: {name} on {uri}");
    }
    if let Some(address) = lab.vrpn_address() {
        let bodies: Vec<&str> = lab.swarm().specs.iter().map(|s| s.name.as_str()).collect();
        println!(
            "flockd lab: mocap (VRPN trackers {}) on {address}",
            bodies.join(", ")
        );
    }
    println!("flockd lab: serving (Ctrl-C to stop)");
    let stop = Arc::new(AtomicBool::new(false));
    // Ctrl-C ends the run; the watcher thread is left to end with the process.
    {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let runtime = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build();
            if let Ok(runtime) = runtime {
                if runtime.block_on(tokio::signal::ctrl_c()).is_ok() {
                    stop.store(true, Ordering::Relaxed);
                }
            }
        });
    }
    let report = lab.run(&stop);
    for d in &report.drones {
        let [x, y, z] = d.final_position;
        println!(
            "flockd lab: {} ({}): {} datagrams in, {} out; highest {:.2} m; final ({x:.2}, {y:.2}, {z:.2}){}",
            d.name,
            d.uri,
            d.datagrams_in,
            d.datagrams_out,
            d.highest_position[2],
            if d.on_ground { ", on the ground" } else { "" }
        );
    }
    if let Some(path) = &args.report {
        std::fs::write(path, serde_json::to_string_pretty(&report)?)
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}
