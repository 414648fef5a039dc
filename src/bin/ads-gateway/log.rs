//! `ads-gateway log`: record every frame on a CAN interface to a candump log
//! until SIGINT or SIGTERM, then flush and exit 0; SIGHUP reopens the log
//! (see `ads_gateway::daemon::bus_logger`).

use std::path::PathBuf;

use ads_gateway::can::candump::{LogWriter, TimePrecision};
use ads_gateway::can::socketcan::DEFAULT_RCVBUF_BYTES;
use ads_gateway::daemon::bus_logger as logger;
use ads_gateway::daemon::control::Signals;
use ads_gateway::daemon::log_file;
use anyhow::Context as _;
use tracing::info;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    Candump,
    Asc,
}

#[derive(Debug, clap::Args)]
pub struct LogArgs {
    /// CAN interface to record (vcan0, can0, ...).
    #[arg(long, value_name = "IFACE")]
    pub iface: String,
    /// candump log to write (created, or truncated if it exists).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Timestamps with nine decimals instead of candump's six (canplayer
    /// needs six).
    #[arg(long)]
    pub nanos: bool,
    /// Log format: candump (`candump -l`), or Vector ASC (times to the µs).
    #[arg(long, value_enum, default_value_t = LogFormat::Candump)]
    pub format: LogFormat,
    /// Socket receive buffer to ask the kernel for, in bytes.
    #[arg(long, value_name = "BYTES", default_value_t = DEFAULT_RCVBUF_BYTES)]
    pub rcvbuf: usize,
}

pub fn run(args: &LogArgs) -> anyhow::Result<()> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")?
        .block_on(log(args))
}

async fn log(args: &LogArgs) -> anyhow::Result<()> {
    // Handlers first: a signal that comes right after "listening" must stop
    // us cleanly rather than kill us with the log unflushed.
    let signals = Signals::install().context("cannot install the signal handlers")?;

    let mut config = logger::LoggerConfig::new(&args.iface);
    config.rcvbuf_bytes = args.rcvbuf;
    // The socket before the file, so a wrong --iface leaves no empty log behind.
    let socket = logger::open(&config)?;
    let file = log_file::create(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let precision = if args.nanos {
        TimePrecision::Nanos
    } else {
        TimePrecision::Micros
    };
    let stats = match args.format {
        LogFormat::Candump => {
            let mut writer = LogWriter::with_precision(file, precision);
            logger::run(&config, socket, &mut writer, &args.out, signals).await?
        }
        LogFormat::Asc => logger::run_asc(&config, socket, file, &args.out, signals).await?,
    };
    info!(
        frames = stats.frames,
        kernel_drops = stats.kernel_drops,
        went_down = stats.went_down,
        reopened = stats.reopened,
        bad_frames = stats.bad_frames,
        fallback_timestamps = stats.fallback_timestamps,
        "logged {} frames to {} ({} dropped by the kernel)",
        stats.frames,
        args.out.display(),
        stats.kernel_drops
    );
    Ok(())
}
