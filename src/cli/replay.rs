//! `flockd replay RECORDING.mcap`: re-run a recording through the station core (the driver
//! is [`crate::drive::replay`]); prints MATCH or the first mismatch (or how re-planned plans
//! differ), writes `--report FILE.json`, picks the exit code.

use std::path::PathBuf;
use std::process::ExitCode;

use serde_json::Value;

use super::CliResult;
use crate::config::ranges::{self, float_flag};
use crate::drive::replay::{replay_file, ReplayOptions, ReplayReport};

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The recording (MCAP) to replay.
    pub recording: PathBuf,
    /// Re-plan with this flocking preset (`released`, `paper`, `flockd`) and report the difference.
    #[arg(long)]
    pub preset: Option<String>,
    /// Re-plan with this `[flocking]` setting changed (KEY=VALUE in TOML, repeatable).
    #[arg(long = "params", value_name = "KEY=VALUE")]
    pub params: Vec<String>,
    /// Pace to the recorded time: 1.0 = real time; default as fast as possible.
    #[arg(long, value_parser = float_flag(&ranges::REPLAY_SPEED))]
    pub speed: Option<f64>,
    /// Write the replay report as JSON to this file.
    #[arg(long, value_name = "FILE.json")]
    pub report: Option<PathBuf>,
    /// Write the replay as a new recording (the Foxglove topics of a flown run, from the
    /// replayed core's events; no packet topics).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
}

fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 400 {
        let mut end = 400;
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        format!("{}…", &s[..end])
    } else {
        s
    }
}

/// The lines `flockd replay` prints.
pub fn summary(report: &ReplayReport) -> String {
    let mut s = String::new();
    if report.torn {
        s += &format!(
            "recording {}: {}\n",
            report.recording.display(),
            report.recording_end
        );
    }
    if let Some(d) = &report.replanned {
        s += &format!(
            "replay: re-planned {} periods ({} robot plans) of {:.3} s: {} actions changed ({:.1}%), |Δu| mean {:.4} max {:.4} m/s², first change at {}\n",
            d.periods_compared,
            d.robot_plans_compared,
            report.recorded_s,
            d.actions_changed,
            100.0 * d.actions_changed as f64 / (d.robot_plans_compared.max(1)) as f64,
            d.mean_accel_diff_m_s2,
            d.max_accel_diff_m_s2,
            d.first_change_t_s.map_or("never".into(), |t| format!("{t:.3} s")),
        );
        if let (Some(a), Some(b)) = (d.mean_sweeps_recorded, d.mean_sweeps_replanned) {
            s += &format!("  solver sweeps per solve: recorded {a:.2}, re-planned {b:.2}\n");
        }
        return s;
    }
    let kinds: Vec<String> = report
        .matched_by_kind
        .iter()
        .map(|(k, n)| format!("{k} {n}"))
        .collect();
    match &report.first_mismatch {
        None => {
            s += &format!(
                "replay: MATCH: {} events identical over {:.3} s ({} steps; {}){}\n",
                report.matched_by_kind.values().sum::<usize>(),
                report.recorded_s,
                report.steps,
                kinds.join(", "),
                if report.torn { "; up to the tear" } else { "" }
            );
        }
        Some(m) => {
            s += &format!(
                "replay: MISMATCH at event #{} ({}, t = {:.3} s) after {} identical events\n  recorded: {}\n  replayed: {}\n",
                m.index,
                m.kind,
                m.t_s,
                report.matched_by_kind.values().sum::<usize>(),
                short(&m.recorded),
                short(&m.replayed)
            );
        }
    }
    s
}

pub fn run(args: ReplayArgs) -> CliResult {
    let options = ReplayOptions {
        preset: args.preset,
        params: args.params,
        speed: args.speed,
        record: args.record,
    };
    let report = match replay_file(&args.recording, &options) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    print!("{}", summary(&report));
    if let Some(p) = &report.recording_written {
        println!("  recording written: {}", p.display());
    }
    if let Some(p) = &args.report {
        let text = serde_json::to_string_pretty(&report)?;
        std::fs::write(p, text).map_err(|e| format!("{}: {e}", p.display()))?;
    }
    if report.replanned.is_some() || report.matched {
        Ok(ExitCode::SUCCESS)
    } else {
        Ok(ExitCode::from(1))
    }
}
