//! `ads-gateway run`: the live gateway daemon on a SocketCAN interface.
//!
//! Sensor frames are read with kernel receive timestamps, fed in bus order
//! through the same [`Pipeline`] that `replay` uses, and every output frame
//! is written back at once; with `--log` every frame seen and sent goes to a
//! candump log through a bounded queue that never blocks the estimator.
//!
//! Runtime: tokio's current-thread runtime. The pipeline is one sequential
//! state machine fed in bus order, so a single thread keeps the order (and so
//! the outputs) identical to replay's without locks or `Send` bounds, and
//! between frames it has nothing else to do. The one job that may block, file
//! I/O for the log, runs on its own OS thread (see [`run_log_writer`]), which
//! on our two-core machines leaves a core to each.
//!
//! Life cycle: the configuration is checked before any socket is opened
//! (bad: exit 2); the state file's calibration is loaded (missing: info,
//! corrupt: warning, defaults either way); "listening on IFACE" is logged once
//! the socket is open. An interface that goes down is waited for with the
//! socket kept; one that disappears is reopened with back-off; the estimator
//! state is kept throughout. On SIGINT/SIGTERM the frames the kernel already
//! holds are still handled (no new ones are waited for), every output is
//! written, the log queue is closed and the writer flushes and syncs the
//! log; then a summary goes to stderr and the exit status is 0.
//!
//! [`run_log_writer`]: crate::run_log_writer

use std::io::IsTerminal as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use ads_gateway::can::socketcan::{BusError, BusSocket, DEFAULT_RCVBUF_BYTES};
use ads_gateway::daemon::log_queue::{LogQueue, LogQueueStats};
use ads_gateway::estimator::types::Calibration;
use ads_gateway::gateway::config::{ConfigError, GatewayConfig, ResolvedConfig};
use ads_gateway::gateway::pipeline::{Pipeline, PipelineCounters};
use ads_gateway::gateway::sensors::{AssemblyCounters, RejectReason};
use ads_gateway::gateway::state_file::{self, StateError};
use anyhow::Context;
use tokio::signal::unix::{signal, Signal, SignalKind};
use tracing::{debug, info, warn};

use crate::run_gateway::{Gateway, RunStats};
use crate::run_log_writer::{LogWriterThread, WriterSummary};

/// At shutdown, frames already queued in the kernel are still handled, up to
/// this many (the receive buffer holds a few thousand), so that nothing the
/// bus delivered before the signal is missing from the log.
const SHUTDOWN_DRAIN_LIMIT: usize = 100_000;

/// Pause after a receive error other than a bad frame.
const RECEIVE_ERROR_PAUSE: Duration = Duration::from_millis(10);

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LogFormat {
    Text,
    Json,
}

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// CAN interface to read sensor frames from (overrides `bus.iface`).
    #[arg(long)]
    pub iface: Option<String>,
    /// Gateway configuration (TOML, see examples/gateway.toml); default: built-in defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// candump log of every frame seen and sent (overrides `log.file`).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Calibration state file, loaded at start and saved on every accepted
    /// calibration (overrides `state.file`).
    #[arg(long)]
    pub state: Option<PathBuf>,
    /// Format of the daemon's own log lines on stderr.
    #[arg(long, value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
}

/// What the daemon needs, from the command line over the configuration file.
#[derive(Debug)]
struct Settings {
    resolved: ResolvedConfig,
    input_iface: String,
    /// Set only when it differs from the input interface.
    output_iface: Option<String>,
    log_path: Option<PathBuf>,
    state_path: Option<PathBuf>,
}

impl Settings {
    fn from_args(args: &RunArgs) -> Result<Self, ConfigError> {
        let resolved = GatewayConfig::load_or_default(args.config.as_deref())?.resolve()?;
        let bus = &resolved.config.bus;
        let input_iface = match args.iface.clone().or_else(|| bus.iface.clone()) {
            Some(iface) if !iface.is_empty() => iface,
            other => {
                return Err(ConfigError::Invalid {
                    key: "bus.iface".into(),
                    value: format!("{other:?}"),
                    expected: "a CAN interface name (or the --iface option)".into(),
                })
            }
        };
        let output_iface = bus.output_iface.clone().filter(|o| *o != input_iface);
        let log_path = args
            .log
            .clone()
            .or_else(|| resolved.config.log.file.clone());
        let state_path = args
            .state
            .clone()
            .or_else(|| resolved.config.state.file.clone());
        Ok(Self {
            resolved,
            input_iface,
            output_iface,
            log_path,
            state_path,
        })
    }
}

pub fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    // Configuration first, before any socket: a bad one exits 2 wherever it runs.
    let settings = match Settings::from_args(&args) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("ads-gateway: bad configuration: {e}");
            return Ok(ExitCode::from(crate::EXIT_BAD_CONFIG));
        }
    };
    init_tracing(args.log_format);

    let calibration = load_state(settings.state_path.as_deref());
    let resolved = &settings.resolved;
    // The estimator refuses parameters that passed validation but cannot
    // be built on (a filter or orbit it cannot set up): configuration too.
    let pipeline = match Pipeline::new(
        resolved.inputs.clone(),
        resolved.outputs.clone(),
        &resolved.config.estimator,
        calibration,
    ) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("ads-gateway: bad configuration: {e}");
            return Ok(ExitCode::from(crate::EXIT_BAD_CONFIG));
        }
    };
    let gateway = Gateway::new(
        pipeline,
        settings.state_path.clone(),
        resolved.config.log.rate_limit_s,
    );

    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_io()
        .enable_time()
        .build()
        .context("starting the tokio runtime")?;
    let mut writer = None;
    let served = runtime.block_on(serve(&settings, gateway, &mut writer));
    // Whatever happened, let the writer finish the log.
    let writer_summary = writer.map(LogWriterThread::join).transpose();
    let summary = served?;
    let writer_summary = writer_summary?;
    print_summary(&summary, writer_summary);
    Ok(ExitCode::SUCCESS)
}

fn init_tracing(format: LogFormat) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal());
    // A subscriber already installed (by a test harness) is fine.
    let _ = match format {
        LogFormat::Text => builder.try_init(),
        LogFormat::Json => builder.json().try_init(),
    };
}

/// The persisted calibration, or none: a missing or corrupt state file is
/// reported and the defaults are used.
fn load_state(path: Option<&std::path::Path>) -> Option<Calibration> {
    let path = path?;
    match state_file::load(path) {
        Ok(c) => {
            info!(
                count = c.count,
                accepted_at = c.accepted_at,
                "calibration loaded from {}",
                path.display()
            );
            Some(c)
        }
        Err(e @ StateError::Missing { .. }) => {
            info!("{e}: starting without a calibration");
            None
        }
        Err(e) => {
            warn!("{e}: starting without a calibration");
            None
        }
    }
}

/// The input socket and, when outputs go elsewhere, the output socket.
#[derive(Debug)]
struct Sockets {
    input: BusSocket,
    output: Option<BusSocket>,
}

impl Sockets {
    fn open(settings: &Settings) -> Result<Self, BusError> {
        let input = BusSocket::open(&settings.input_iface, DEFAULT_RCVBUF_BYTES)?;
        let output = match &settings.output_iface {
            Some(iface) => Some(BusSocket::open(iface, DEFAULT_RCVBUF_BYTES)?),
            None => None,
        };
        Ok(Self { input, output })
    }

    fn output(&self) -> &BusSocket {
        self.output.as_ref().unwrap_or(&self.input)
    }
}

/// SIGINT and SIGTERM.
struct Shutdown {
    interrupt: Signal,
    terminate: Signal,
}

impl Shutdown {
    fn install() -> anyhow::Result<Self> {
        Ok(Self {
            interrupt: signal(SignalKind::interrupt()).context("installing the SIGINT handler")?,
            terminate: signal(SignalKind::terminate()).context("installing the SIGTERM handler")?,
        })
    }

    async fn requested(&mut self) -> &'static str {
        tokio::select! {
            _ = self.interrupt.recv() => "SIGINT",
            _ = self.terminate.recv() => "SIGTERM",
        }
    }
}

/// The figures of the exit summary.
#[derive(Debug)]
struct Summary {
    run: RunStats,
    queue: Option<LogQueueStats>,
    pipeline: PipelineCounters,
    assembly: AssemblyCounters,
}

/// Runs until SIGINT/SIGTERM; `writer` receives the log writer thread, for
/// the caller to join whatever happens here.
async fn serve(
    settings: &Settings,
    mut gateway: Gateway,
    writer: &mut Option<LogWriterThread>,
) -> anyhow::Result<Summary> {
    // Handlers first: a signal right after "listening" must stop us cleanly.
    let mut shutdown = Shutdown::install()?;
    // At start an interface that cannot be opened is an error (a typo
    // should not look like a quiet bus); later, one that goes away is waited
    // for. The socket before the log file, so that a wrong --iface leaves no
    // empty log behind.
    let mut sockets = Sockets::open(settings)?;
    if let Some(path) = &settings.log_path {
        let output_iface = settings
            .output_iface
            .as_ref()
            .unwrap_or(&settings.input_iface);
        let (sink, thread) = LogWriterThread::spawn(
            path,
            settings.resolved.config.log.queue_capacity,
            settings.input_iface.clone(),
            output_iface.clone(),
        )?;
        *writer = Some(thread);
        gateway.attach_log(LogQueue::new(sink));
        info!("logging every frame seen and sent to {}", path.display());
    }
    info!(
        iface = settings.input_iface,
        output_iface = settings
            .output_iface
            .as_deref()
            .unwrap_or(&settings.input_iface),
        rcvbuf_bytes = sockets.input.setup().rcvbuf_bytes,
        "listening on {}",
        settings.input_iface
    );
    let mut down_since: Option<std::time::Instant> = None;
    loop {
        tokio::select! {
            biased;
            signal = shutdown.requested() => {
                info!("{signal}: stopping");
                drain(&mut sockets, &mut gateway).await;
                break;
            }
            received = sockets.input.recv() => match received {
                Ok(frame) => {
                    if let Some(since) = down_since.take() {
                        info!(
                            "{} is up again after {:.1} s: resumed, estimator state kept",
                            settings.input_iface,
                            since.elapsed().as_secs_f64()
                        );
                    }
                    gateway.handle(frame, sockets.output()).await;
                }
                Err(e) if e.is_interface_down() => {
                    if down_since.is_none() {
                        warn!("{} went down; waiting for it to come back", settings.input_iface);
                        down_since = Some(std::time::Instant::now());
                    }
                }
                Err(e) if e.is_interface_gone() => {
                    warn!("{e}: {} disappeared; reopening", settings.input_iface);
                    down_since.get_or_insert_with(std::time::Instant::now);
                    match reopen(settings, &mut shutdown).await {
                        Some(s) => {
                            sockets = s;
                            gateway.socket_reopened();
                            info!("{} reopened: listening", settings.input_iface);
                        }
                        None => break,
                    }
                }
                Err(e) => {
                    gateway.receive_error(&e);
                    if !matches!(e, BusError::Frame { .. }) {
                        // A socket error that persists must not become a busy loop.
                        tokio::time::sleep(RECEIVE_ERROR_PAUSE).await;
                    }
                }
            }
        }
    }
    let queue = gateway.close_log().await;
    Ok(Summary {
        run: gateway.stats(),
        queue,
        pipeline: *gateway.pipeline().counters(),
        assembly: *gateway.pipeline().assembler().counters(),
    })
}

/// Handles what the kernel already holds for us, without waiting for more.
async fn drain(sockets: &mut Sockets, gateway: &mut Gateway) {
    for _ in 0..SHUTDOWN_DRAIN_LIMIT {
        match sockets.input.try_recv() {
            Ok(Some(frame)) => gateway.handle(frame, sockets.output()).await,
            Ok(None) => return,
            Err(e) => {
                debug!("draining at shutdown: {e}");
                return;
            }
        }
    }
}

/// Reopens the sockets with back-off until it works or a signal asks to stop.
async fn reopen(settings: &Settings, shutdown: &mut Shutdown) -> Option<Sockets> {
    let mut backoff = ads_gateway::daemon::backoff::Backoff::new(
        Duration::from_millis(100),
        Duration::from_secs(2),
        None,
    );
    loop {
        match Sockets::open(settings) {
            Ok(s) => return Some(s),
            Err(e) => debug!("reopening: {e}"),
        }
        let delay = backoff.next_delay().unwrap_or(Duration::from_secs(2));
        tokio::select! {
            signal = shutdown.requested() => {
                info!("{signal}: stopping while waiting for {}", settings.input_iface);
                return None;
            }
            _ = tokio::time::sleep(delay) => {}
        }
    }
}

fn print_summary(summary: &Summary, writer: Option<WriterSummary>) {
    let stats = &summary.run;
    let span_s = match (stats.first_frame, stats.last_frame) {
        (Some(first), Some(last)) => last.duration_since(first).as_secs_f64(),
        _ => 0.0,
    };
    let rate = |n: u64, s: f64| if s > 0.0 { n as f64 / s } else { 0.0 };
    let busy_s = stats.busy.as_secs_f64();
    let a = &summary.assembly;
    let p = &summary.pipeline;
    eprintln!("run summary:");
    eprintln!("  frames received        {}", stats.frames_received);
    eprintln!("  frames not sensor data {}", a.frames_ignored);
    for reason in RejectReason::ALL {
        eprintln!("  rejected {:<14} {}", reason.as_str(), a.rejected(reason));
    }
    eprintln!(
        "  IMU samples            {} ({} missing)",
        a.imu_samples, a.imu_samples_missing
    );
    eprintln!(
        "  star measurements      {} ({} missing)",
        a.star_measurements, a.star_measurements_missing
    );
    eprintln!("  bus error frames       {}", p.bus_error_frames);
    eprintln!("  outputs                {}", p.outputs);
    eprintln!("  calibrations accepted  {}", p.calibrations_accepted);
    eprintln!("  frames sent            {}", stats.frames_sent);
    eprintln!("  frames not sent        {}", stats.frames_not_sent);
    eprintln!("  tx retries             {}", p.tx_retries);
    eprintln!("  kernel drops           {}", stats.kernel_drops);
    eprintln!("  receive errors         {}", stats.receive_errors);
    eprintln!(
        "  received rate          {:.0} frames/s over {span_s:.1} s",
        rate(stats.frames_received, span_s)
    );
    eprintln!(
        "  processing capacity    {:.0} frames/s ({busy_s:.3} s busy)",
        rate(stats.frames_received, busy_s)
    );
    if let Some(q) = summary.queue {
        eprintln!("  log queue entries      {}", q.queued);
        eprintln!("  log queue dropped      {}", q.dropped);
        eprintln!("  log queue high water   {}", q.high_water);
    }
    if let Some(w) = writer {
        eprintln!("  log frames written     {}", w.frames_written);
        eprintln!("  log DROPCOUNT lines    {}", w.drop_lines);
    }
}
