//! `flockd report RECORDING [--out DIR] [--force]`: write the report of a recorded flight
//! ([`crate::report`]): `index.html` and its figures, by default in `<stem>_report/`
//! beside the recording. Exit 0 when written (a torn recording is reported, with a note),
//! 2 when the recording cannot be read (missing, not MCAP, corrupt: file and byte offset)
//! or a report file exists and `--force` is not given.

use std::path::PathBuf;
use std::process::ExitCode;

use super::CliResult;
use crate::report::{default_out_dir, read_recording, write_report, ReportError};

/// Examples under `flockd report --help`.
pub const EXAMPLES: &str = "\
Examples:
  flockd report recordings/flockd-1765940000.mcap          writes recordings/flockd-1765940000_report/index.html
  flockd report run.mcap --out run_report --force          replaces the files of an earlier report";

#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// The recording (MCAP) of a `sim` or `fly` run.
    pub recording: PathBuf,
    /// Directory for `index.html` and the figures (default: `<recording stem>_report` beside
    /// the recording).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Replace the report's files when they exist (other files are left alone).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: ReportArgs) -> CliResult {
    let fail = |e: ReportError| {
        eprintln!("flockd report: {e}");
        Ok(ExitCode::from(2))
    };
    let model = match read_recording(&args.recording) {
        Ok(m) => m,
        Err(e) => return fail(e),
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| default_out_dir(&args.recording));
    let name = args
        .recording
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| args.recording.display().to_string());
    let files = match write_report(&model, &name, &out, args.force) {
        Ok(f) => f,
        Err(e) => return fail(e),
    };
    if let crate::report::model::RecordingState::Torn(detail) = &model.header.recording {
        println!("recording {}: {detail}", args.recording.display());
    }
    println!(
        "flockd report: {} ({} figures) for {} drones, {:.1} s",
        files[0].display(),
        (files.len() - 1) / 2,
        model.drones.len(),
        model.header.duration_s
    );
    Ok(ExitCode::SUCCESS)
}
