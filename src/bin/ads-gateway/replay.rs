//! `ads-gateway replay`: the sensor frames of a candump log through the core,
//! as fast as possible, outputs written as a candump log.

use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::PathBuf;

use ads_gateway::can::candump::LogWriter;
use ads_gateway::can::frame::Timestamp;
use ads_gateway::can::logformat::LogSource;
use ads_gateway::gateway::config::GatewayConfig;
use ads_gateway::gateway::pipeline::{FrameOutcome, OutputFrame, Pipeline};
use ads_gateway::gateway::replay_clock::ReplayClock;
use ads_gateway::gateway::state_file;
use anyhow::Context;

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// Gateway configuration (TOML); default: built-in defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// DBC file(s), replacing those of the configuration.
    #[arg(long)]
    pub dbc: Vec<PathBuf>,
    /// Start with the calibration persisted in this state file (as `run` does).
    #[arg(long)]
    pub state: Option<PathBuf>,
    /// Log to replay (candump, ASC or BLF).
    pub log: PathBuf,
    #[command(flatten)]
    pub input: crate::input_format::InputArgs,
    /// Where to write the output frames (candump log).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: ReplayArgs) -> anyhow::Result<std::process::ExitCode> {
    let mut config = match GatewayConfig::load_or_default(args.config.as_deref()) {
        Ok(c) => c,
        Err(e) => return Ok(crate::bad_config(&e)),
    };
    if !args.dbc.is_empty() {
        config.dbc.files = args.dbc.clone();
    }
    let resolved = match config.resolve() {
        Ok(r) => r,
        Err(e) => return Ok(crate::bad_config(&e)),
    };
    let calibration = match &args.state {
        Some(path) => match state_file::load(path) {
            Ok(c) => Some(c),
            Err(e) => {
                eprintln!("replay: {e}; starting without a calibration");
                None
            }
        },
        None => None,
    };
    let latency = resolved.config.replay.output_latency_s;
    let mut pipeline = match Pipeline::new(
        resolved.inputs,
        resolved.outputs,
        &resolved.config.estimator,
        calibration,
    ) {
        Ok(p) => p.with_supervision(&resolved.config.supervision),
        Err(e) => return Ok(crate::bad_config(&e)),
    };

    let input = File::open(&args.log).with_context(|| format!("opening {}", args.log.display()))?;
    let progress = crate::progress::reading(&input, "replay");
    let format = args.input.format_of(&args.log);
    let mut reader = LogSource::new(
        BufReader::with_capacity(1 << 16, progress.wrap_read(input)),
        format,
        args.input.names(),
    );
    let out_file =
        File::create(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let mut writer = LogWriter::new(BufWriter::with_capacity(1 << 16, out_file));

    let mut iface: Option<String> = None;
    let mut clock = ReplayClock::new();
    let mut outputs: Vec<OutputFrame> = Vec::with_capacity(64);
    let mut frames_read: u64 = 0;
    let mut frames_written: u64 = 0;
    let mut malformed_reported = 0u32;
    while let Some(item) = reader.next_record() {
        let record = match item {
            Ok(r) => r,
            Err(e) => {
                if malformed_reported < 10 {
                    eprintln!("replay: {}: {e}", args.log.display());
                    malformed_reported += 1;
                }
                continue;
            }
        };
        frames_read += 1;
        // Outputs go under the log's interface name; take it once, not per frame.
        let iface_name: &str = iface.get_or_insert_with(|| record.iface.to_owned());
        outputs.clear();
        // The log's receive times drive the status timer, so a replay sends
        // the status frames a live run sent while sensors were silent,
        // deterministically (deadlines before this frame are handled at
        // their own time, in the pipeline; see ReplayClock for the frames
        // the gateway itself sent).
        clock.before_frame(&mut pipeline, record.time, &record.frame, &mut outputs);
        let (outcome, _accepted) = pipeline.handle_frame(&record.frame, &mut outputs);
        if let FrameOutcome::Rejected(e) = outcome {
            let count = pipeline.assembler().counters().rejected(e.reason);
            if count <= 3 {
                eprintln!(
                    "replay: rejected frame at {}: {e}",
                    record.time.as_secs_f64()
                );
            }
        }
        frames_written += write_outputs(&mut writer, iface_name, &outputs, latency)?;
    }
    outputs.clear();
    clock.finish(&mut pipeline, &mut outputs);
    if let Some(iface_name) = iface.as_deref() {
        frames_written += write_outputs(&mut writer, iface_name, &outputs, latency)?;
    }
    writer.flush()?;
    progress.finish_and_clear();
    let a = pipeline.assembler().counters();
    let c = pipeline.counters();
    eprintln!("replay summary:");
    eprintln!("  frames read            {frames_read}");
    eprintln!("  malformed log lines    {}", reader.malformed_count());
    eprintln!("  frames not sensor data {}", a.frames_ignored);
    for (reason, count) in a.rejected.iter() {
        eprintln!("  rejected {:<18} {count}", reason.as_str());
    }
    for (event, count) in a.events.iter() {
        eprintln!("  {:<27} {count}", event.as_str());
    }
    eprintln!(
        "  IMU samples            {} ({} missing)",
        a.imu_samples, a.imu_samples_missing
    );
    eprintln!(
        "  star measurements      {} ({} missing)",
        a.star_measurements, a.star_measurements_missing
    );
    eprintln!("  outputs                {}", c.outputs);
    eprintln!("  output frames written  {frames_written}");
    eprintln!("  calibrations accepted  {}", c.calibrations_accepted);
    Ok(std::process::ExitCode::SUCCESS)
}

/// Writes `outputs` under `iface`, each stamped at its time of validity plus
/// the configured output latency; returns how many were written.
fn write_outputs<W: std::io::Write>(
    writer: &mut LogWriter<W>,
    iface: &str,
    outputs: &[OutputFrame],
    latency: f64,
) -> anyhow::Result<u64> {
    for o in outputs {
        let t = Timestamp::from_micros(((o.tov + latency) * 1e6).round() as i64);
        writer.write_frame(t, iface, &o.frame)?;
    }
    Ok(outputs.len() as u64)
}
