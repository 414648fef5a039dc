//! The `ads-gateway` command line: one subcommand per job.
//!
//! - `decode`: decode a bus log (candump, ASC, BLF) with DBC files (text like cantools,
//!   JSON lines, or CSV/Parquet tables);
//! - `log`: record everything on a CAN interface to a candump log;
//! - `replay`: run the sensor frames of a log (candump, ASC, BLF) through the estimator core;
//! - `run`: the live gateway daemon on a CAN interface;
//! - `check-config`: validate a configuration against its DBCs, offline.

mod check_config;
mod decode;
mod input_format;
mod log;
mod progress;
mod replay;
mod run;

use std::io::IsTerminal as _;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Exit status for a configuration that cannot be used (`run` and `replay`).
pub const EXIT_BAD_CONFIG: u8 = 2;

#[derive(Debug, Parser)]
#[command(
    name = "ads-gateway",
    version,
    about = "Astro-inertial attitude determination gateway on CAN"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Decode a bus log (candump, ASC, BLF) with DBC files, like `cantools decode`.
    Decode(decode::DecodeArgs),
    /// Record every frame on a CAN interface to a candump log (until SIGINT/SIGTERM).
    Log(log::LogArgs),
    /// Run the sensor frames of a candump log through the estimator, as fast as possible.
    Replay(replay::ReplayArgs),
    /// The live gateway: sensor frames in, attitude frames out (until SIGINT/SIGTERM).
    Run(run::RunArgs),
    /// Validate a configuration against its DBC files without opening a socket (exit 0 ok, 2 bad).
    CheckConfig(check_config::CheckConfigArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let log_format = match &cli.command {
        Command::Run(args) => args.log_format,
        _ => LogFormat::Text,
    };
    init_tracing(log_format);
    let result = match cli.command {
        Command::Decode(args) => decode::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Log(args) => log::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Replay(args) => replay::run(args),
        Command::Run(args) => run::run(args),
        Command::CheckConfig(args) => Ok(check_config::run(&args)),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("ads-gateway: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Prints why a configuration cannot be used; the exit status says so too.
pub fn bad_config(e: &dyn std::fmt::Display) -> ExitCode {
    eprintln!("ads-gateway: bad configuration: {e}");
    ExitCode::from(EXIT_BAD_CONFIG)
}

/// Format of the process's own diagnostics on stderr.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    Text,
    /// One JSON object per line (for journald or a log shipper).
    Json,
}

/// Diagnostics to stderr, `info` and up unless `RUST_LOG` says otherwise.
fn init_tracing(format: LogFormat) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal());
    match format {
        LogFormat::Text => builder.init(),
        LogFormat::Json => builder.json().init(),
    }
}
