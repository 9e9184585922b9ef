//! flockd entry point: parse the command line, set up logging, run the subcommand.

use std::process::ExitCode;

use clap::Parser;

/// mimalloc: the planner and the station allocate many small buffers per period on
/// several threads; its thread-local free lists make that cheap.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = flockd::cli::Cli::parse();
    match flockd::cli::run(cli) {
        Ok(code) => code,
        Err(e) => {
            let e = anyhow::anyhow!(e);
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
