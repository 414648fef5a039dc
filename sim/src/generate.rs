//! `ads-sim generate`: a run's sensor frames as a candump log plus its truth.
//!
//! DIR/sensors.log: every sensor frame of [`crate::sensor_stream`], in bus
//! order, timestamped with its bus arrival time (µs, candump `-l` format via
//! `ads_gateway::can::candump::LogWriter`); DIR/truth.csv and DIR/truth.json per
//! [`crate::truth_files`]. Same scenario and seed → byte-identical files:
//! seeded ChaCha streams, no hash-map iteration, fixed float formatting, and
//! no wall-clock value in any file.

use std::fs::File;
use std::io::{BufWriter, IsTerminal, Write};
use std::path::Path;

use ads_gateway::can::candump::LogWriter;
use ads_gateway::can::dbc::Database;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::error::SimError;
use crate::faults::Hits;
use crate::sensor_stream::{SensorStream, StreamStats};
use crate::simulation::Simulation;
use crate::truth_files::{write_truth_csv, write_truth_json, TRUTH_CSV, TRUTH_JSON};

/// The sensor log's file name.
pub const SENSORS_LOG: &str = "sensors.log";

/// Options of `generate`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GenerateOptions {
    /// Interface name written in the log.
    pub iface: String,
    /// truth.csv row every this many IMU periods.
    pub truth_every: u64,
    /// Draw a progress bar on stderr (only if stderr is a terminal).
    pub progress: bool,
}

impl Default for GenerateOptions {
    fn default() -> Self {
        Self {
            iface: "vcan0".to_string(),
            truth_every: 1,
            progress: true,
        }
    }
}

/// A progress bar on stderr when it is a terminal, hidden otherwise.
pub fn progress_bar(total: u64, wanted: bool, message: &'static str) -> ProgressBar {
    if !(wanted && std::io::stderr().is_terminal()) {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    let style = ProgressStyle::with_template("{msg} [{bar:40}] {percent:>3}% {elapsed}/{duration}")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    bar.set_style(style);
    bar.set_message(message);
    bar
}

/// What writing the sensor log produced.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorLogSummary {
    pub stats: StreamStats,
    /// What each injected fault hit (flat fault order).
    pub fault_hits: Vec<Hits>,
}

/// Write the sensor frames of `sim` as a candump log.
pub fn write_sensor_log(
    sim: &Simulation,
    path: &Path,
    iface: &str,
    progress: bool,
) -> Result<SensorLogSummary, SimError> {
    let db = Database::builtin_ads();
    let mut stream = SensorStream::new(sim, &db)?;
    let file =
        File::create(path).map_err(|e| SimError::io(format!("creating {}", path.display()), e))?;
    let mut log = LogWriter::new(BufWriter::with_capacity(1 << 20, file));
    let bar = progress_bar(sim.imu_sample_count(), progress, "sensors.log");
    let write_error = |e| SimError::io(format!("writing {}", path.display()), e);
    let mut frames = 0u64;
    while let Some(item) = stream.next() {
        let bus_frame = item?;
        log.write_frame(bus_frame.timestamp(), iface, &bus_frame.frame)
            .map_err(write_error)?;
        frames += 1;
        if frames.is_multiple_of(4096) {
            bar.set_position(stream.progress().0);
        }
    }
    log.flush().map_err(write_error)?;
    bar.finish_and_clear();
    Ok(SensorLogSummary {
        stats: stream.stats(),
        fault_hits: stream.fault_hits(),
    })
}

/// What the injected faults hit, from a pass over the run's frames that
/// writes nothing (for `emulate --truth`, which writes the truth first).
pub fn count_fault_hits(sim: &Simulation) -> Result<Vec<Hits>, SimError> {
    if sim.scenario().faults.is_empty() {
        return Ok(Vec::new());
    }
    let db = Database::builtin_ads();
    let mut stream = SensorStream::new(sim, &db)?;
    for item in stream.by_ref() {
        item?;
    }
    Ok(stream.fault_hits())
}

/// `generate`: sensors.log, truth.csv and truth.json into `out_dir`.
pub fn generate(
    sim: &Simulation,
    out_dir: &Path,
    options: &GenerateOptions,
) -> Result<StreamStats, SimError> {
    std::fs::create_dir_all(out_dir)
        .map_err(|e| SimError::io(format!("creating {}", out_dir.display()), e))?;
    let summary = write_sensor_log(
        sim,
        &out_dir.join(SENSORS_LOG),
        &options.iface,
        options.progress,
    )?;
    write_truth_files(
        sim,
        out_dir,
        options.truth_every,
        options.progress,
        &summary.fault_hits,
    )?;
    Ok(summary.stats)
}

/// truth.csv and truth.json into `out_dir` (`emulate --truth`); the faults'
/// hits come from a dry pass over the frames.
pub fn write_truth(
    sim: &Simulation,
    out_dir: &Path,
    every: u64,
    progress: bool,
) -> Result<(), SimError> {
    let hits = count_fault_hits(sim)?;
    write_truth_files(sim, out_dir, every, progress, &hits)
}

fn write_truth_files(
    sim: &Simulation,
    out_dir: &Path,
    every: u64,
    progress: bool,
    fault_hits: &[Hits],
) -> Result<(), SimError> {
    std::fs::create_dir_all(out_dir)
        .map_err(|e| SimError::io(format!("creating {}", out_dir.display()), e))?;
    let bar = progress_bar(sim.imu_sample_count(), progress, "truth.csv  ");
    write_truth_csv(sim, &out_dir.join(TRUTH_CSV), every, |n| {
        if n % 4096 == 0 {
            bar.set_position(n);
        }
    })?;
    bar.finish_and_clear();
    write_truth_json(sim, &out_dir.join(TRUTH_JSON), every, fault_hits)?;
    std::io::stderr().flush().ok();
    Ok(())
}
