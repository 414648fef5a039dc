//! `ads-gateway replay`: the sensor frames of a candump log through the core,
//! as fast as possible, outputs written as a candump log.

use std::fs::File;
use std::io::{BufReader, BufWriter, IsTerminal};
use std::path::PathBuf;

use ads_gateway::can::candump::LogWriter;
use ads_gateway::can::frame::Timestamp;
use ads_gateway::can::logformat::LogSource;
use ads_gateway::gateway::config::GatewayConfig;
use ads_gateway::gateway::pipeline::{FrameOutcome, OutputFrame, Pipeline};
use ads_gateway::gateway::sensors::RejectReason;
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
        Err(e) => return Ok(bad_config(&e)),
    };
    if !args.dbc.is_empty() {
        config.dbc.files = args.dbc.clone();
    }
    let resolved = match config.resolve() {
        Ok(r) => r,
        Err(e) => return Ok(bad_config(&e)),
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
        Ok(p) => p,
        Err(e) => return Ok(bad_config(&e)),
    };

    let input = File::open(&args.log).with_context(|| format!("opening {}", args.log.display()))?;
    let total_bytes = input.metadata().map(|m| m.len()).unwrap_or(0);
    let progress = progress_bar(total_bytes);
    let format = args.input.format_of(&args.log);
    let mut reader = LogSource::new(
        BufReader::with_capacity(1 << 16, input),
        format,
        args.input.names(),
    );
    let out_file =
        File::create(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let mut writer = LogWriter::new(BufWriter::with_capacity(1 << 16, out_file));

    let mut iface: Option<String> = None;
    let mut outputs: Vec<OutputFrame> = Vec::with_capacity(64);
    let mut frames_read: u64 = 0;
    let mut frames_written: u64 = 0;
    let mut malformed_reported = 0u32;
    for (n, item) in (&mut reader).enumerate() {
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
        if n % 4096 == 0 {
            if let Some(p) = &progress {
                p.set_position(reader_position_estimate(
                    frames_read,
                    total_bytes,
                    p.length(),
                ));
            }
        }
        // Outputs go under the log's interface name; take it once, not per frame.
        let iface_name: &str = iface.get_or_insert_with(|| record.iface.clone());
        outputs.clear();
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
        for o in &outputs {
            let t = Timestamp::from_micros(((o.tov + latency) * 1e6).round() as i64);
            writer.write_frame(t, iface_name, &o.frame)?;
            frames_written += 1;
        }
    }
    writer.flush()?;
    if let Some(p) = progress {
        p.finish_and_clear();
    }
    let a = pipeline.assembler().counters();
    let c = pipeline.counters();
    eprintln!("replay summary:");
    eprintln!("  frames read            {frames_read}");
    eprintln!("  malformed log lines    {}", reader.malformed_count());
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
    eprintln!("  outputs                {}", c.outputs);
    eprintln!("  output frames written  {frames_written}");
    eprintln!("  calibrations accepted  {}", c.calibrations_accepted);
    Ok(std::process::ExitCode::SUCCESS)
}

fn reader_position_estimate(frames: u64, total_bytes: u64, length: Option<u64>) -> u64 {
    // candump lines of 8-byte frames are ~45 bytes; good enough for a bar.
    (frames * 45).min(length.unwrap_or(total_bytes))
}

fn progress_bar(total_bytes: u64) -> Option<indicatif::ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new(total_bytes);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("replay {bar:40} {percent}% {elapsed}/{eta}")
    {
        bar.set_style(style);
    }
    Some(bar)
}

fn bad_config(e: &dyn std::fmt::Display) -> std::process::ExitCode {
    eprintln!("ads-gateway: bad configuration: {e}");
    std::process::ExitCode::from(crate::EXIT_BAD_CONFIG)
}
