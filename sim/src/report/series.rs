//! The time series a report plots, read from a candump log of gateway
//! outputs: per output group its run time, mode, errors against the truth
//! ([`crate::score::output_error`]) and the drift estimate beside its truth;
//! plus the run times at which a calibration was accepted.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use ads_gateway::can::candump::LogReader;
use ads_gateway::can::dbc::Database;

use crate::error::SimError;
use crate::generate::progress_bar;
use crate::output_frames::{OutputAssembler, OutputEvent};
use crate::score::{output_error, Unwrapper};
use crate::truth_files::TruthDir;
use crate::units::{rad_to_arcsec, US_PER_S};

/// One scored output group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputPoint {
    /// Run time of the output's time of validity (s).
    pub t_run_s: f64,
    /// ADS_Mode: 1 astro, 2 inertial.
    pub mode: u8,
    /// δφ^f, body frame (arcsec).
    pub attitude_error_arcsec: [f64; 3],
    /// δω^f, body frame (arcsec/s).
    pub rate_error_arcsec_s: Option<[f64; 3]>,
    /// b̂ in the IMU basis G (arcsec/s).
    pub bias_estimate_arcsec_s: Option<[f64; 3]>,
    /// (1 + m)·S^Δ·b^g in G at the same instant (arcsec/s).
    pub bias_truth_arcsec_s: [f64; 3],
}

impl OutputPoint {
    /// δb̂ = b̂ − b (arcsec/s).
    pub fn bias_error_arcsec_s(&self) -> Option<[f64; 3]> {
        let e = self.bias_estimate_arcsec_s?;
        let t = self.bias_truth_arcsec_s;
        Some([e[0] - t[0], e[1] - t[1], e[2] - t[2]])
    }
}

/// Everything a report plots.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunSeries {
    /// In log order.
    pub outputs: Vec<OutputPoint>,
    /// Run times (s) at which ADS_CalibrationCount changed with a valid calibration.
    pub calibrations_s: Vec<f64>,
}

impl RunSeries {
    /// [start, end) run times of the stretches in inertial mode (ADS_Mode 2).
    pub fn inertial_spans(&self) -> Vec<(f64, f64)> {
        let mut spans = Vec::new();
        let mut open: Option<f64> = None;
        for p in &self.outputs {
            match (p.mode == 2, open) {
                (true, None) => open = Some(p.t_run_s),
                (false, Some(start)) => {
                    spans.push((start, p.t_run_s));
                    open = None;
                }
                _ => {}
            }
        }
        if let (Some(start), Some(last)) = (open, self.outputs.last()) {
            spans.push((start, last.t_run_s));
        }
        spans
    }

    /// Run-time range of the outputs (s).
    pub fn time_range(&self) -> Option<(f64, f64)> {
        Some((self.outputs.first()?.t_run_s, self.outputs.last()?.t_run_s))
    }
}

/// Read the outputs of `log_path` and score each against `truth`.
pub fn read_series(
    truth: &TruthDir,
    log_path: &Path,
    progress: bool,
) -> Result<RunSeries, SimError> {
    let file = File::open(log_path)
        .map_err(|e| SimError::io(format!("opening {}", log_path.display()), e))?;
    let length = file.metadata().map(|m| m.len()).unwrap_or(0);
    let bar = progress_bar(length, progress, "report");
    let mut reader = LogReader::new(BufReader::with_capacity(1 << 16, bar.wrap_read(file)));
    let db = Database::builtin_ads();
    let mut assembler = OutputAssembler::new(&db)?;
    let start_us = truth.sim.vehicle_start_us();
    let mut unwrapper = Unwrapper::new(start_us);
    let mut series = RunSeries::default();
    // log time − unwrapped time of validity of the latest output (µs): turns
    // the log time of a calibration frame into run time.
    let mut latest_offset_us: Option<i128> = None;
    let mut last_count: Option<u8> = None;
    for item in reader.by_ref() {
        let record = match item {
            Ok(record) => record,
            Err(e) if e.is_malformed() => continue,
            Err(e) => {
                return Err(SimError::Log {
                    path: log_path.to_path_buf(),
                    line: e.line,
                    reason: e.to_string(),
                })
            }
        };
        let log_us =
            i128::from(record.time.secs) * 1_000_000 + i128::from(record.time.nanos / 1000);
        match assembler.push(&record.frame) {
            Some(OutputEvent::Output(output)) => {
                let tov = unwrapper.unwrap(output.tov_us);
                latest_offset_us = Some(log_us - tov as i128);
                if let Some(error) = output_error(truth, &output, tov) {
                    let bias_truth = truth.sim.truth(error.t_run).bias_g.map(rad_to_arcsec);
                    series.outputs.push(OutputPoint {
                        t_run_s: error.t_run,
                        mode: error.mode,
                        attitude_error_arcsec: error.attitude_arcsec,
                        rate_error_arcsec_s: error.rate_arcsec_s,
                        bias_estimate_arcsec_s: output.bias_arcsec_s,
                        bias_truth_arcsec_s: bias_truth.into(),
                    });
                }
            }
            Some(OutputEvent::Scale(scale)) if scale.valid && last_count != Some(scale.count) => {
                last_count = Some(scale.count);
                if let Some(offset) = latest_offset_us {
                    let t = (log_us - offset - start_us as i128) as f64 / US_PER_S;
                    series.calibrations_s.push(t);
                }
            }
            _ => {}
        }
    }
    bar.finish_and_clear();
    Ok(series)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(t: f64, mode: u8) -> OutputPoint {
        OutputPoint {
            t_run_s: t,
            mode,
            attitude_error_arcsec: [0.0; 3],
            rate_error_arcsec_s: None,
            bias_estimate_arcsec_s: Some([1.0, 2.0, 3.0]),
            bias_truth_arcsec_s: [0.5, 2.5, 3.0],
        }
    }

    #[test]
    fn inertial_spans_open_and_close_on_mode_changes() {
        let series = RunSeries {
            outputs: vec![
                point(0.0, 1),
                point(1.0, 2),
                point(2.0, 2),
                point(3.0, 1),
                point(4.0, 2),
                point(5.0, 2),
            ],
            calibrations_s: vec![],
        };
        assert_eq!(series.inertial_spans(), vec![(1.0, 3.0), (4.0, 5.0)]);
        assert_eq!(series.time_range(), Some((0.0, 5.0)));
    }

    #[test]
    fn bias_error_is_estimate_minus_truth() {
        assert_eq!(point(0.0, 1).bias_error_arcsec_s(), Some([0.5, -0.5, 0.0]));
    }
}
