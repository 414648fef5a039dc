//! The `ads-sim` command line: generate, emulate, score, report,
//! truth-as-output, true-calibration, score-state.
//! See the library docs (`ads_sim`) for what each does and why.

use std::fs::File;
use std::io::{BufReader, BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use ads_gateway::can::candump::{LogReader, LogWriter};
use ads_sim::emulate::{emulate, NullSink, SocketSink, Speed};
use ads_sim::error_series::{read_series, write_series};
use ads_sim::generate::{generate, progress_bar, write_truth, GenerateOptions, SENSORS_LOG};
use ads_sim::input_coverage::{uncovered_spans, usable_inputs};
use ads_sim::report::write_report;
use ads_sim::scenario::ScenarioFile;
use ads_sim::score::{score_records, FaultBaseline, ScoreOptions};
use ads_sim::simulation::Simulation;
use ads_sim::state_score::score_state_file;
use ads_sim::true_calibration::write_true_calibration;
use ads_sim::truth_files::TruthDir;
use ads_sim::truth_outputs::{truth_output_frames, TruthOutputOptions};
use anyhow::Context;
use clap::{Args, Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "ads-sim",
    version,
    about = "Truth simulator, sensor emulator and scorer for ads-gateway"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Args)]
struct ScenarioArgs {
    /// Scenario TOML file (see sim/scenarios/README.md).
    #[arg(long)]
    scenario: PathBuf,
    /// Random seed (default: the scenario's `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Run length in seconds (default: the scenario's `duration_s`).
    #[arg(long)]
    duration: Option<f64>,
    /// A faults file (a `[faults]` section) added to the scenario's own faults.
    #[arg(long, value_name = "FILE")]
    faults: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Write DIR/sensors.log (candump), DIR/truth.csv and DIR/truth.json.
    Generate {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Output directory (created if needed).
        #[arg(long)]
        out: PathBuf,
        /// Interface name written in the log.
        #[arg(long, default_value = "vcan0")]
        iface: String,
        /// truth.csv row every N IMU periods.
        #[arg(long, default_value_t = 1)]
        truth_every: u64,
    },
    /// Play the sensor frames onto a CAN interface in real time (× speed).
    Emulate {
        /// CAN interface (vcan0, can0, ...).
        #[arg(long)]
        iface: String,
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Real-time factor (e.g. 1, 10) or "max".
        #[arg(long, default_value = "1")]
        speed: Speed,
        /// Also write truth.csv and truth.json into this directory (before playing).
        #[arg(long)]
        truth: Option<PathBuf>,
        /// Keep the schedule but send nothing (measures the host's timing).
        #[arg(long)]
        dry_run: bool,
    },
    /// The Cramér–Rao lower bound of the gyro calibration (Δ, m; and the
    /// full 9-parameter model) on a scenario run.
    Bound {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// Print exactly one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Compare the gateway's output frames in a candump log with the truth.
    Score {
        /// Truth directory written by generate or emulate --truth.
        #[arg(long)]
        truth: PathBuf,
        /// candump log with ADS_* output frames.
        #[arg(long)]
        log: PathBuf,
        /// Print exactly one JSON object.
        #[arg(long)]
        json: bool,
        /// The estimator's output period T_p (s), for expected_outputs.
        #[arg(long, default_value_t = 0.125)]
        output_period: f64,
        /// Seconds of convergence left out of every statistic but "all".
        #[arg(long, default_value_t = 60.0)]
        exclude_first: f64,
        /// Score only outputs valid from this run time on (s).
        #[arg(long)]
        from: Option<f64>,
        /// Score only outputs valid up to this run time (s).
        #[arg(long)]
        to: Option<f64>,
        /// Write every scored output's errors to this CSV file.
        #[arg(long, value_name = "FILE.csv")]
        series: Option<PathBuf>,
        /// The clean run's series (score --series of the same scenario and
        /// seed without faults): re-convergence, outputs kept.
        #[arg(long, value_name = "FILE.csv")]
        clean_series: Option<PathBuf>,
        /// The faulted run's sensor frames, for where they allowed no
        /// estimate (default: TRUTH/sensors.log).
        #[arg(long, value_name = "FILE.log")]
        inputs: Option<PathBuf>,
        /// IMU samples the gateway bridges (its imu.max_bridged_gap_samples;
        /// default: the gateway's default).
        #[arg(long)]
        max_bridged_gap_samples: Option<u32>,
    },
    /// Write a gateway state file with the run's true calibration (truth.json
    /// misalignment and scale-factor variation), for `ads-gateway replay --state`.
    TrueCalibration {
        /// Truth directory written by generate or emulate --truth.
        #[arg(long)]
        truth: PathBuf,
        /// The state file to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// Score the calibration of a gateway state file (`replay --save-state`) against
    /// the truth at the time it was accepted: per-axis scale factors,
    /// non-orthogonality and misalignment (the full model's nine parameters, which
    /// only the state file carries; a paper-model file shows what that model leaves).
    ScoreState {
        /// Truth directory written by generate or emulate --truth.
        #[arg(long)]
        truth: PathBuf,
        /// The state file to score.
        #[arg(long)]
        state: PathBuf,
        /// Print exactly one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Score a log and draw figures like the paper's Figs. 6-9: OUT/report.md and OUT/*.png.
    Report {
        /// Truth directory written by generate or emulate --truth.
        #[arg(long)]
        truth: PathBuf,
        /// candump log with ADS_* output frames.
        #[arg(long)]
        log: PathBuf,
        /// Output directory (created if needed).
        #[arg(long)]
        out: PathBuf,
        /// The estimator's output period T_p (s), for expected_outputs.
        #[arg(long, default_value_t = 0.125)]
        output_period: f64,
        /// Seconds of convergence left out of every statistic but "all".
        #[arg(long, default_value_t = 60.0)]
        exclude_first: f64,
    },
    /// Write the truth as gateway output frames (a perfect estimator, optionally
    /// with a known constant attitude error): a check of `score`.
    TruthAsOutput {
        #[arg(long)]
        truth: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "vcan0")]
        iface: String,
        /// Constant attitude error δφ x,y,z (arcsec, body frame).
        #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
        attitude_error_arcsec: Option<Vec<f64>>,
        /// Report a valid calibration (the true Δ and m) from this run time on (s).
        #[arg(long)]
        calibration_at: Option<f64>,
    },
}

fn load_simulation(args: &ScenarioArgs) -> anyhow::Result<Simulation> {
    let mut file = ScenarioFile::load(&args.scenario)?.with_overrides(args.seed, args.duration)?;
    if let Some(faults) = &args.faults {
        file = file.with_faults_file(faults)?;
    }
    Ok(Simulation::new(file)?)
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Generate {
            scenario,
            out,
            iface,
            truth_every,
        } => {
            let sim = load_simulation(&scenario)?;
            let options = GenerateOptions {
                iface,
                truth_every,
                progress: true,
            };
            let stats = generate(&sim, &out, &options)?;
            eprintln!(
                "{}: seed {}, {} IMU samples, {} star-tracker measurements ({} invalid), {} frames -> {}",
                sim.scenario().name,
                sim.seed(),
                stats.imu_samples,
                stats.star_measurements,
                stats.star_invalid,
                stats.frames,
                out.display()
            );
        }
        Command::Bound { scenario, json } => {
            let sim = load_simulation(&scenario)?;
            let bound = ads_sim::bound::calibration_bound(&sim);
            if json {
                println!("{}", serde_json::to_string(&bound)?);
            } else {
                print!("{}", bound.table());
            }
        }
        Command::Emulate {
            iface,
            scenario,
            speed,
            truth,
            dry_run,
        } => {
            let sim = load_simulation(&scenario)?;
            if let Some(dir) = &truth {
                write_truth(&sim, dir, 1, true)?;
            }
            let report = if dry_run {
                emulate(&sim, &mut NullSink::default(), speed, true)?
            } else {
                let mut sink = SocketSink::open(&iface)?;
                emulate(&sim, &mut sink, speed, true)?
            };
            println!(
                "{}{}",
                if dry_run { "dry run: " } else { "" },
                report.summary()
            );
        }
        Command::Score {
            truth,
            log,
            json,
            output_period,
            exclude_first,
            from,
            to,
            series,
            clean_series,
            inputs,
            max_bridged_gap_samples,
        } => {
            let truth = TruthDir::load(&truth)?;
            let options = ScoreOptions {
                output_period_s: output_period,
                exclude_first_s: exclude_first,
                from_s: from,
                to_s: to,
            };
            options.validate(truth.sim.duration())?;
            let baseline = match &clean_series {
                Some(path) => Some(fault_baseline(
                    &truth,
                    path,
                    inputs.as_deref(),
                    max_bridged_gap_samples,
                    output_period,
                )?),
                None => None,
            };
            let file = File::open(&log).with_context(|| format!("opening {}", log.display()))?;
            let bar = progress_bar(file.metadata().map_or(0, |m| m.len()), true, "score");
            let reader = LogReader::new(BufReader::with_capacity(1 << 16, bar.wrap_read(file)));
            let report = score_records(&truth, reader, &log, &options, baseline.as_ref())?;
            bar.finish_and_clear();
            if let Some(path) = &series {
                write_series(path, &report.series)?;
            }
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                print!("{}", report.table());
            }
        }
        Command::TrueCalibration { truth, out } => {
            let truth = TruthDir::load(&truth)?;
            write_true_calibration(&truth.json, &out)?;
            eprintln!("true calibration -> {}", out.display());
        }
        Command::ScoreState { truth, state, json } => {
            let truth = TruthDir::load(&truth)?;
            let score = score_state_file(&truth.sim, &state)?;
            if json {
                println!("{}", serde_json::to_string(&score)?);
            } else {
                print!("{}", score.table());
            }
        }
        Command::Report {
            truth,
            log,
            out,
            output_period,
            exclude_first,
        } => {
            let truth = TruthDir::load(&truth)?;
            let options = ScoreOptions {
                output_period_s: output_period,
                exclude_first_s: exclude_first,
                ..ScoreOptions::default()
            };
            let files = write_report(&truth, &log, &out, &options, true)?;
            println!("{}", files.markdown.display());
        }
        Command::TruthAsOutput {
            truth,
            out,
            iface,
            attitude_error_arcsec,
            calibration_at,
        } => {
            let truth = TruthDir::load(&truth)?;
            let mut options = TruthOutputOptions {
                calibration_at_s: calibration_at,
                ..TruthOutputOptions::default()
            };
            if let Some(e) = attitude_error_arcsec {
                let [x, y, z] = e[..] else {
                    anyhow::bail!("--attitude-error-arcsec takes three numbers x,y,z (got {e:?})");
                };
                options.attitude_error_arcsec = [x, y, z];
            }
            let frames = truth_output_frames(&truth.sim, &options)?;
            let file = File::create(&out).with_context(|| format!("creating {}", out.display()))?;
            let mut log = LogWriter::new(BufWriter::new(file));
            for f in &frames {
                log.write_frame(f.timestamp(), &iface, &f.frame)?;
            }
            log.flush()?;
            eprintln!("{} output frames -> {}", frames.len(), out.display());
        }
    }
    Ok(())
}

/// The clean run's series and the faulted run's uncovered spans.
/// The gateway's own upper limit of imu.max_bridged_gap_samples.
const MAX_BRIDGED_GAP_SAMPLES: u32 = 16;

fn fault_baseline(
    truth: &TruthDir,
    clean_series: &Path,
    inputs: Option<&Path>,
    max_bridged_gap_samples: Option<u32>,
    output_period_s: f64,
) -> anyhow::Result<FaultBaseline> {
    let bridged = max_bridged_gap_samples
        .unwrap_or(ads_gateway::estimator::config::ImuConfig::default().max_bridged_gap_samples);
    anyhow::ensure!(
        bridged <= MAX_BRIDGED_GAP_SAMPLES,
        "--max-bridged-gap-samples must be at most {MAX_BRIDGED_GAP_SAMPLES} (got {bridged})"
    );
    let period = truth.json.imu_period_s;
    let max_gap_s = (f64::from(bridged) + 1.5) * period;
    let inputs_path = inputs.map_or_else(|| truth.dir.join(SENSORS_LOG), Path::to_path_buf);
    let usable = usable_inputs(&inputs_path, &truth.json)?;
    let uncovered = uncovered_spans(&usable, max_gap_s, truth.sim.duration());
    let clean = read_series(clean_series)?;
    Ok(FaultBaseline::new(clean, output_period_s, uncovered))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let _ = std::io::stdout().flush();
            let colour = std::io::stderr().is_terminal();
            if colour {
                eprintln!("\x1b[1;31merror:\x1b[0m {e:#}");
            } else {
                eprintln!("error: {e:#}");
            }
            ExitCode::FAILURE
        }
    }
}
