//! `flockd preflight CONFIG`: the pre-flight checks (link, battery, mocap, firmware params)
//! of every drone over its real link, without flying (the driver is
//! [`crate::drive::preflight`]; `flockd fly` runs the same checks before takeoff).
//!
//! Prints per drone one line per check (PASS / WARN / FAIL and what was measured, with
//! units), then one line per problem on stderr (`preflight: cf3: battery: FAIL: …`) and the
//! verdict. `--json` prints the report as one JSON object instead (`ok`, `drones[]` with
//! `name`, `uri`, `ok`, `checks[]` of `check`, `status`, `measured`, `problem`, `values`).
//! Exit status: 0 when no check fails (warnings pass), 1 when one does, 2 when the config
//! cannot be loaded or a radio or the mocap cannot be opened.

use std::path::PathBuf;
use std::process::ExitCode;

use super::CliResult;
use crate::config::FlockdConfig;
use crate::drive::preflight::run_standalone;

/// Examples under `flockd preflight --help`.
pub const EXAMPLES: &str = "\
Examples:
  flockd preflight configs/default.toml          the simulated swarm (virtual time)
  flockd preflight configs/lab_radio.toml        every real drone: link, battery, mocap, params
  flockd preflight my.toml --json | jq .ok       the report as JSON
Exit status: 0 all checks pass (warnings allowed), 1 a check fails, 2 config or device errors.";

#[derive(Debug, clap::Args)]
pub struct PreflightArgs {
    /// Config file (TOML): its drones, radios, mocap and `[preflight]` thresholds.
    pub config: PathBuf,
    /// Print the report as one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: PreflightArgs) -> CliResult {
    let config = match FlockdConfig::load(&args.config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    let report = match run_standalone(&config) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    if args.json {
        let json = serde_json::to_string(&report)?;
        super::stdout::write_answer(&format!("{json}\n"))?;
    } else {
        for problem in report.problems() {
            eprintln!("preflight: {problem}");
        }
        super::stdout::write_answer(&report.table())?;
    }
    Ok(if report.ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
