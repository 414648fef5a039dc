//! The gateway's processing chain, shared by `replay` and `run`.
//!
//! frames → [`SensorAssembler`] → [`Estimator`] → [`OutputEncoder`] → frames.
//! Both commands feed frames in bus order through this one type, so a live
//! run and a replay of its log produce the same output frames, bit for bit.
//! Outputs are clocked by sensor times of validity only: the attitude group
//! at every output epoch, and the calibration and status frames once per
//! second of vehicle time (and at once when a calibration is accepted).

use crate::can::frame::CanFrame;
use crate::estimator::config::EstimatorConfig;
use crate::estimator::machine::{Estimator, EstimatorError};
use crate::estimator::types::{Calibration, Mode};
use crate::gateway::mapping::{ResolvedOutputMapping, ResolvedSensorMapping};
use crate::gateway::output_encoder::{OutputEncodeError, OutputEncoder, StatusReport};
use crate::gateway::sensors::{RejectReason, SensorAssembler, SensorError, SensorEvent};

/// What handling one frame did, for the caller's counters and logs.
#[derive(Debug, Clone, PartialEq)]
pub enum FrameOutcome {
    /// Not a sensor frame, or a part of a sample not yet complete.
    Nothing,
    /// Completed a sensor sample and it went to the estimator.
    Consumed,
    /// Rejected (already counted).
    Rejected(SensorError),
}

/// An output frame with the time of validity of the output it belongs to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputFrame {
    pub tov: f64,
    pub frame: CanFrame,
}

/// Counters kept by the pipeline itself (besides the assembler's).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PipelineCounters {
    pub outputs: u64,
    pub calibrations_accepted: u64,
    pub encode_errors: u64,
    /// CAN error frames seen on the bus (reported in the status frame).
    pub bus_error_frames: u64,
    /// Filled in by the I/O driver, reported in the status frame.
    pub tx_retries: u64,
    pub log_dropped: u64,
}

/// The chain from sensor frames to output frames.
#[derive(Debug)]
pub struct Pipeline {
    assembler: SensorAssembler,
    estimator: Estimator,
    encoder: OutputEncoder,
    calibration: Option<Calibration>,
    next_status_second: Option<i64>,
    last_mode: Mode,
    counters: PipelineCounters,
    /// Reused buffer for the encoder (no allocation per output).
    scratch: Vec<CanFrame>,
}

impl Pipeline {
    pub fn new(
        inputs: ResolvedSensorMapping,
        outputs: ResolvedOutputMapping,
        config: &EstimatorConfig,
        calibration: Option<Calibration>,
    ) -> Result<Self, EstimatorError> {
        let mut estimator = Estimator::new(config.clone())?;
        if let Some(c) = calibration {
            estimator.apply_calibration(c);
        }
        Ok(Self {
            assembler: SensorAssembler::new(inputs, config.imu_period()),
            estimator,
            encoder: OutputEncoder::new(outputs),
            calibration,
            next_status_second: None,
            last_mode: Mode::Initialising,
            counters: PipelineCounters::default(),
            scratch: Vec::with_capacity(32),
        })
    }

    pub fn counters(&self) -> &PipelineCounters {
        &self.counters
    }

    pub fn counters_mut(&mut self) -> &mut PipelineCounters {
        &mut self.counters
    }

    pub fn assembler(&self) -> &SensorAssembler {
        &self.assembler
    }

    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }

    /// The calibration in use, if any.
    pub fn calibration(&self) -> Option<&Calibration> {
        self.calibration.as_ref()
    }

    /// Feeds one frame; appends any output frames it caused to `out`, and
    /// returns a newly accepted calibration (for the caller to persist).
    pub fn handle_frame(
        &mut self,
        frame: &CanFrame,
        out: &mut Vec<OutputFrame>,
    ) -> (FrameOutcome, Option<Calibration>) {
        if frame.kind() == crate::can::frame::FrameKind::Error {
            self.counters.bus_error_frames += 1;
            return (FrameOutcome::Nothing, None);
        }
        let outcome = match self.assembler.handle_frame(frame) {
            Ok(None) => FrameOutcome::Nothing,
            Ok(Some(SensorEvent::Imu(sample))) => {
                self.estimator.handle_imu(sample);
                FrameOutcome::Consumed
            }
            Ok(Some(SensorEvent::Star(measurement))) => {
                self.estimator.handle_star(measurement);
                FrameOutcome::Consumed
            }
            Err(e) => FrameOutcome::Rejected(e),
        };
        let accepted = self.drain_outputs(out);
        (outcome, accepted)
    }

    fn drain_outputs(&mut self, out: &mut Vec<OutputFrame>) -> Option<Calibration> {
        let mut accepted = None;
        while let Some(calibration) = self.estimator.poll_calibration() {
            self.counters.calibrations_accepted += 1;
            self.calibration = Some(calibration);
            accepted = Some(calibration);
            let tov = calibration.accepted_at;
            self.encode_or_count(
                tov,
                |enc, out| enc.encode_calibration(Some(&calibration), out),
                out,
            );
        }
        while let Some(output) = self.estimator.poll_output() {
            self.counters.outputs += 1;
            self.last_mode = output.mode;
            let tov = output.tov;
            self.encode_or_count(tov, |enc, out| enc.encode_attitude(&output, out), out);
            let second = output.tov.floor() as i64;
            let due = match self.next_status_second {
                None => true,
                Some(next) => second >= next,
            };
            if due {
                self.next_status_second = Some(second + 1);
                let calibration = self.calibration;
                self.encode_or_count(
                    tov,
                    |enc, out| enc.encode_calibration(calibration.as_ref(), out),
                    out,
                );
                let report = self.status_report();
                self.encode_or_count(tov, |enc, out| enc.encode_status(&report, out), out);
            }
        }
        accepted
    }

    fn encode_or_count(
        &mut self,
        tov: f64,
        encode: impl FnOnce(&mut OutputEncoder, &mut Vec<CanFrame>) -> Result<(), OutputEncodeError>,
        out: &mut Vec<OutputFrame>,
    ) {
        self.scratch.clear();
        // A group that failed half-way is dropped whole: a receiver must
        // never see a mixed group under one counter value.
        match encode(&mut self.encoder, &mut self.scratch) {
            Ok(()) => out.extend(self.scratch.iter().map(|&frame| OutputFrame { tov, frame })),
            Err(_) => self.counters.encode_errors += 1,
        }
    }

    /// The counters as the status frame reports them.
    pub fn status_report(&self) -> StatusReport {
        let a = self.assembler.counters();
        let stats = self.estimator.stats();
        StatusReport {
            mode: self.last_mode,
            rejected_crc: a.rejected(RejectReason::Crc),
            rejected_sequence: a.rejected(RejectReason::Duplicate)
                + a.rejected(RejectReason::Unpaired)
                + a.rejected(RejectReason::NoTimeReference),
            calibration_valid: self.calibration.is_some(),
            rejected_decode: a.rejected(RejectReason::Decode)
                + a.rejected(RejectReason::InvalidQuaternion),
            imu_gaps: a.imu_samples_missing,
            st_rejected: stats.star_rejected_total(),
            bus_error_frames: self.counters.bus_error_frames,
            tx_retries: self.counters.tx_retries,
            log_dropped: self.counters.log_dropped,
        }
    }
}
