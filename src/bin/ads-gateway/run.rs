//! `ads-gateway run`: the live gateway daemon on a SocketCAN interface. This
//! file reads the arguments and prints the summary; the work is the
//! library's [`ads_gateway::daemon::serve`] (the loop) and
//! [`ads_gateway::daemon::gateway`] (per frame).
//!
//! Life cycle: the configuration is checked before any socket is opened
//! (bad: exit 2); the state file's calibration is loaded (missing: info,
//! corrupt: warning, defaults either way); "listening on IFACE" is logged once
//! the sockets are open. On SIGINT/SIGTERM the loop drains and stops, the
//! writer flushes and syncs the log, a summary goes to stderr and the exit
//! status is 0.

use std::path::PathBuf;
use std::process::ExitCode;

use ads_gateway::can::socketcan::BusSocket;
use ads_gateway::daemon::control::Signals;
use ads_gateway::daemon::gateway::{calibration_at_start, Gateway};
use ads_gateway::daemon::sd_notify;
use ads_gateway::daemon::serve::{self, ServeSettings, Summary};
use ads_gateway::daemon::supervision::{InterfaceStats, SupervisionPolicy};
use ads_gateway::gateway::config::{ConfigError, GatewayConfig, ResolvedConfig};
use ads_gateway::gateway::pipeline::Pipeline;
use ads_gateway::gateway::sensors::RejectReason;
use anyhow::Context;
use tracing::{info, warn};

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
    #[arg(long, value_enum, default_value_t = crate::LogFormat::Text)]
    pub log_format: crate::LogFormat,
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

    fn serve_settings(&self) -> ServeSettings {
        let log = &self.resolved.config.log;
        ServeSettings {
            output_iface: self.output_iface.clone(),
            log_path: self.log_path.clone(),
            state_path: self.state_path.clone(),
            log_queue_capacity: log.queue_capacity,
            policy: SupervisionPolicy {
                rate_limit_s: log.rate_limit_s,
                ..SupervisionPolicy::default()
            },
            ..ServeSettings::new(&self.input_iface)
        }
    }
}

pub fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    // Configuration first, before any socket: a bad one exits 2 wherever it runs.
    let settings = match Settings::from_args(&args) {
        Ok(s) => s,
        Err(e) => return Ok(crate::bad_config(&e)),
    };
    let calibration = calibration_at_start(settings.state_path.as_deref());
    let resolved = &settings.resolved;
    // The estimator refuses parameters that passed validation but cannot
    // be built on (a filter or orbit it cannot set up): configuration too.
    let pipeline = match Pipeline::new(
        resolved.inputs.clone(),
        resolved.outputs.clone(),
        &resolved.config.estimator,
        calibration,
    ) {
        Ok(p) => p.with_supervision(&resolved.config.supervision),
        Err(e) => return Ok(crate::bad_config(&e)),
    };
    let gateway = Gateway::new(pipeline, resolved.config.log.rate_limit_s);
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_io()
        .enable_time()
        .build()
        .context("starting the tokio runtime")?;
    let summary = runtime.block_on(async {
        // Handlers first: a signal right after "listening" must stop us cleanly.
        let signals = Signals::install().context("installing the signal handlers")?;
        let serve_settings = settings.serve_settings();
        anyhow::Ok(serve::serve(&serve_settings, gateway, signals, announce).await?)
    })?;
    print_summary(&summary);
    if let Some(Err(e)) = summary.writer {
        return Err(e.into());
    }
    match summary.state_writer {
        Some(Err(e)) => Err(e.into()),
        _ => Ok(ExitCode::SUCCESS),
    }
}

/// "listening": the sockets are open and the log is created; systemd is
/// told so when it started us (`Type=notify`).
fn announce(settings: &ServeSettings, input: &BusSocket) {
    let state = format!("READY=1\nSTATUS=listening on {}", settings.input_iface);
    if let Err(e) = sd_notify::notify(&state) {
        warn!("cannot tell systemd we are ready: {e}");
    }
    info!(
        iface = settings.input_iface,
        output_iface = settings.output_name(),
        rcvbuf_bytes = input.setup().rcvbuf_bytes,
        "listening on {}",
        settings.input_iface
    );
}

fn print_summary(summary: &Summary) {
    let stats = &summary.run;
    let span_s = match (stats.first_frame, stats.last_frame) {
        (Some(first), Some(last)) => last.duration_since(first).as_secs_f64(),
        _ => 0.0,
    };
    let rate = |n: u64, s: f64| if s > 0.0 { n as f64 / s } else { 0.0 };
    let busy_s = stats.busy.as_secs_f64();
    let a = &summary.assembly;
    let p = &summary.pipeline;
    let input = &summary.input;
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
    eprintln!("  kernel drops           {}", input.kernel_drops);
    eprintln!(
        "  receive errors         {}",
        input.errors + input.bad_frames
    );
    print_interface("input", input);
    if let Some(output) = &summary.output {
        print_interface("output", output);
    }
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
    if let Some(Ok(w)) = &summary.writer {
        eprintln!("  log frames written     {}", w.frames_written);
        eprintln!("  log DROPCOUNT lines    {}", w.drop_lines);
    }
    match &summary.state_writer {
        Some(Ok(s)) => {
            eprintln!("  state saved            {}", s.saved);
            eprintln!("  state save failures    {}", s.failed);
            eprintln!("  state saves superseded {}", s.superseded);
        }
        Some(Err(e)) => eprintln!("  state writer           {e}"),
        None => {}
    }
}

fn print_interface(role: &str, stats: &InterfaceStats) {
    eprintln!(
        "  {role:<6} went down/lost/reopened {}/{}/{}",
        stats.went_down, stats.lost, stats.reopened
    );
}
