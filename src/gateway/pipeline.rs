//! The gateway's processing chain, shared by `replay` and `run`.
//!
//! frames → [`SensorAssembler`] → [`Estimator`] → [`OutputEncoder`] → frames.
//! Both commands feed frames in bus order through this one type, so a live
//! run and a replay of its log produce the same output frames, bit for bit.
//! Attitude outputs are clocked by sensor times of validity only: the
//! attitude group at every output epoch, the calibration frames at once when
//! a calibration is accepted.
//!
//! The core runs on the assembler's continuous time base, which a vehicle
//! clock step does not move ([`crate::gateway::sensors::core_time`]); every
//! frame that leaves is stamped back on the vehicle clock as it read at the
//! instant the frame describes (an output valid after a step carries the new
//! vehicle time). Without a step the two are the same number.
//!
//! Status (and calibration) frames go at 1 Hz whatever the sensors do. While
//! outputs flow, the status rides on the first output of each second of
//! vehicle time (bit for bit as a replay of the same frames gives it). When
//! no output carried it for [`STATUS_PERIOD_S`] + [`STATUS_GRACE_S`] of
//! receive time, a timer sends it on its own, every [`STATUS_PERIOD_S`],
//! until outputs come back. The timer is sans-IO, in the manner of smoltcp's
//! `poll_at` and quinn-proto's `poll_timeout`: the pipeline reads no clock;
//! the caller asks [`Pipeline::poll_timeout`] when to wake and calls
//! [`Pipeline::handle_timeout`] with its `now`:
//!
//! - replay: `handle_timeout(frame_time)` before each `handle_frame`, with
//!   the log's receive times (deadlines that fell before the frame are sent
//!   at their own deadline, so the result depends on the log only);
//! - live: the same before each received frame (kernel receive time), and,
//!   while no frame comes, sleep until `poll_timeout()` and call
//!   `handle_timeout` with the clock of the same base (the realtime clock,
//!   as kernel timestamps are), sending what it appended.
//!
//! The status frame reports, besides the counters of each fault class, the
//! flags IMU lost / star tracker lost (no sample for `[supervision]`
//! `imu_timeout_s` / `star_timeout_s` of receive time), and whether an IMU
//! failed or saturated sample, a clock step, an IMU restart, a refused spike
//! happened, or no output was made, since the previous status.

use crate::can::frame::{CanFrame, Timestamp};
use crate::estimator::config::EstimatorConfig;
use crate::estimator::machine::{Estimator, EstimatorError};
use crate::estimator::types::{Calibration, Mode};
use crate::gateway::mapping::{ResolvedOutputMapping, ResolvedSensorMapping};
use crate::gateway::output_encoder::{FaultFlags, OutputEncodeError, OutputEncoder, StatusReport};
use crate::gateway::sensors::{
    AssemblyEvent, RejectReason, SensorAssembler, SensorError, SensorEvent,
};
use crate::gateway::supervision::SupervisionConfig;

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

/// The status period (s): the README's 1 Hz.
pub const STATUS_PERIOD_S: f64 = 1.0;
/// How long past its period a status frame waits for an attitude output to
/// carry it before the timer sends it on its own (s). Output-driven status
/// frames keep their place on the vehicle time base while outputs flow (their
/// receive times are 1 s apart to within the bus latency jitter, a few ms);
/// the timer only takes over when they stop. The longest gap between status
/// frames is then 1.05 s of receive time, 1.21 s on the outputs' own time
/// stamps (their times of validity, 156.25 ms before they leave).
pub const STATUS_GRACE_S: f64 = 0.05;
/// At most this many overdue status frames are sent by one
/// [`Pipeline::handle_timeout`]; after a longer silence of the caller's clock
/// the timer starts afresh at `now` (no loop over an unchecked time span).
const MAX_OVERDUE_STATUS: u32 = 16;
/// Status periods over which the star-tracker outlier rate is taken.
const OUTLIER_WINDOW: usize = 10;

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
    timer: StatusTimer,
    imu_timeout_s: f64,
    star_timeout_s: f64,
}

/// The receive-time side of the pipeline: when the caller's clock last
/// ticked, when the sensors last delivered, when the status last went out.
#[derive(Debug, Clone, Default)]
struct StatusTimer {
    /// The latest `now` given to [`Pipeline::handle_timeout`].
    now: Option<Timestamp>,
    /// The first `now`: the base of the first deadline.
    started: Option<Timestamp>,
    last_status_at: Option<Timestamp>,
    /// Whether the last status frame was sent by the timer.
    last_status_by_timer: bool,
    last_imu_at: Option<Timestamp>,
    last_star_at: Option<Timestamp>,
    /// Time of validity (on the core's time base) minus receive time of the
    /// latest sensor sample (s): stamps timer-driven frames.
    tov_minus_receive_s: Option<f64>,
    /// The report of the previous status frame, for the "since the previous
    /// status" flags.
    previous: StatusReport,
    outputs_at_previous: u64,
    /// (star measurements received, refused by the innovation gate) at the
    /// last `OUTLIER_WINDOW` status frames, oldest first.
    star_history: [(u64, u64); OUTLIER_WINDOW],
    star_history_len: usize,
}

fn seconds_between(later: Timestamp, earlier: Timestamp) -> f64 {
    (later.as_micros() - earlier.as_micros()) as f64 * 1e-6
}

fn after(t: Timestamp, seconds: f64) -> Timestamp {
    Timestamp::from_micros(t.as_micros() + (seconds * 1e6).round() as i64)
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
        let supervision = SupervisionConfig::default();
        Ok(Self {
            assembler: SensorAssembler::new(inputs, config.imu_period())
                .with_star_period(config.star_tracker.period_s),
            estimator,
            encoder: OutputEncoder::new(outputs)
                .with_star_heads(config.star_tracker.star_heads().len())
                .with_gyro_model(config.calibration.gyro_model),
            calibration,
            next_status_second: None,
            last_mode: Mode::Initialising,
            counters: PipelineCounters::default(),
            scratch: Vec::with_capacity(32),
            timer: StatusTimer::default(),
            imu_timeout_s: supervision.imu_timeout_s,
            star_timeout_s: supervision.star_timeout_s,
        })
    }

    /// The limits and time-outs of `[supervision]` (instead of its
    /// defaults); call before the first frame.
    pub fn with_supervision(mut self, supervision: &SupervisionConfig) -> Self {
        self.assembler = self
            .assembler
            .with_assembly_limits(supervision.assembly_limits());
        self.imu_timeout_s = supervision.imu_timeout_s;
        self.star_timeout_s = supervision.star_timeout_s;
        self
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

    /// When [`Pipeline::handle_timeout`] must be called next, on the
    /// receive-time base of the `now` values given to it: the time the next
    /// status frame is due if no attitude output brings it first.
    ///
    /// A soft deadline, in the manner of smoltcp's `Interface::poll_at`: call
    /// `handle_timeout` at that time or later (calling it earlier, or more
    /// often, is harmless: it does nothing before a deadline). The deadline
    /// moves whenever a frame or a timeout is handled, so ask again after
    /// each. `None` until the first `handle_timeout`, which starts the clock.
    pub fn poll_timeout(&self) -> Option<Timestamp> {
        let t = &self.timer;
        match t.last_status_at {
            Some(last) if t.last_status_by_timer => Some(after(last, STATUS_PERIOD_S)),
            Some(last) => Some(after(last, STATUS_PERIOD_S + STATUS_GRACE_S)),
            None => t
                .started
                .map(|start| after(start, STATUS_PERIOD_S + STATUS_GRACE_S)),
        }
    }

    /// Advances the pipeline's receive-time clock to `now` and sends every
    /// status frame that fell due by then, each stamped at its own deadline
    /// (so a replay that calls this with the log time of each frame, before
    /// handing the frame over, gets the same frames as a live loop that
    /// woke at each deadline). Call it before every
    /// [`Pipeline::handle_frame`] with the frame's receive time, and when
    /// [`Pipeline::poll_timeout`] passes.
    pub fn handle_timeout(&mut self, now: Timestamp, out: &mut Vec<OutputFrame>) {
        let t = &mut self.timer;
        t.started.get_or_insert(now);
        // A clock that went back (a new log, a stepped host clock) restarts
        // the timer rather than silencing it until it catches up again.
        if let Some(last) = t.last_status_at {
            if now < last {
                t.last_status_at = Some(now);
            }
        }
        t.now = Some(now);
        let mut sent = 0;
        while let Some(deadline) = self.poll_timeout() {
            if deadline > now {
                break;
            }
            if sent == MAX_OVERDUE_STATUS {
                self.timer.last_status_at = Some(now);
                self.timer.last_status_by_timer = true;
                break;
            }
            // The status describes the bus at its own deadline (sensors lost
            // or not), whenever the caller got round to this call: a live
            // loop waking at each deadline and a replay catching up at the
            // next frame send the same frames.
            self.timer.now = Some(deadline);
            self.send_status_by_timer(deadline, out);
            sent += 1;
        }
        self.timer.now = Some(now);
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
        let now = self.timer.now;
        let mut outcome = match self.assembler.handle_frame(frame) {
            Ok(()) => FrameOutcome::Nothing,
            Err(e) => FrameOutcome::Rejected(e),
        };
        // One frame can release several samples (reordered ones falling
        // into place), in sequence order; the first rejection is reported.
        while let Some(released) = self.assembler.poll_sample() {
            let event = match released {
                Ok(event) => event,
                Err(e) => {
                    if !matches!(outcome, FrameOutcome::Rejected(_)) {
                        outcome = FrameOutcome::Rejected(e);
                    }
                    continue;
                }
            };
            match event {
                SensorEvent::Imu(sample) => {
                    self.timer.last_imu_at = now;
                    self.note_sensor_time(sample.tov);
                    self.estimator.handle_imu(sample);
                }
                SensorEvent::Star(measurement) => {
                    self.timer.last_star_at = now;
                    self.note_sensor_time(measurement.tov);
                    self.estimator.handle_star(measurement);
                }
            }
            if outcome == FrameOutcome::Nothing {
                outcome = FrameOutcome::Consumed;
            }
        }
        let accepted = self.drain_outputs(out);
        (outcome, accepted)
    }

    fn note_sensor_time(&mut self, tov: f64) {
        if let Some(now) = self.timer.now {
            self.timer.tov_minus_receive_s = Some(tov - now.as_secs_f64());
        }
    }

    fn drain_outputs(&mut self, out: &mut Vec<OutputFrame>) -> Option<Calibration> {
        let mut accepted = None;
        while let Some(mut calibration) = self.estimator.poll_calibration() {
            calibration.accepted_at = self.assembler.vehicle_time(calibration.accepted_at);
            self.counters.calibrations_accepted += 1;
            self.calibration = Some(calibration);
            accepted = Some(calibration);
            let tov = calibration.accepted_at;
            self.encode_or_count(
                tov,
                |enc, out| enc.encode_calibration(Some(&calibration), None, out),
                out,
            );
        }
        while let Some(mut output) = self.estimator.poll_output() {
            self.counters.outputs += 1;
            self.last_mode = output.mode;
            // The status cadence follows the core's seconds, which do not
            // step; the frames carry the vehicle time.
            let second = output.tov.floor() as i64;
            output.tov = self.assembler.vehicle_time(output.tov);
            let tov = output.tov;
            self.encode_or_count(tov, |enc, out| enc.encode_attitude(&output, out), out);
            let due = match self.next_status_second {
                None => true,
                // Also when the core's time went back by more than a second
                // (a clock step right after an IMU restart, which the
                // assembler cannot absorb): the old second may not come
                // again soon.
                Some(next) => second >= next || second < next - 2,
            };
            if due {
                self.next_status_second = Some(second + 1);
                self.send_status(tov, out);
                self.timer.last_status_at = self.timer.now;
                self.timer.last_status_by_timer = false;
            }
        }
        while let Some(mut current) = self.estimator.poll_current_output() {
            current.tov = self.assembler.vehicle_time(current.tov);
            let tov = current.tov;
            self.encode_or_count(tov, |enc, out| enc.encode_current(&current, out), out);
        }
        accepted
    }

    /// The status (and calibration) frames on their own, at `deadline`.
    fn send_status_by_timer(&mut self, deadline: Timestamp, out: &mut Vec<OutputFrame>) {
        let core_tov = deadline.as_secs_f64() + self.timer.tov_minus_receive_s.unwrap_or(0.0);
        self.send_status(self.assembler.vehicle_time(core_tov), out);
        self.timer.last_status_at = Some(deadline);
        self.timer.last_status_by_timer = true;
        // An output in the same second of (core) time need not repeat it.
        if core_tov.is_finite() {
            self.next_status_second = Some(core_tov.floor() as i64 + 1);
        }
    }

    fn send_status(&mut self, tov: f64, out: &mut Vec<OutputFrame>) {
        let calibration = self.calibration;
        let progress = self.estimator.calibration_progress();
        self.encode_or_count(
            tov,
            |enc, out| enc.encode_calibration(calibration.as_ref(), progress.as_ref(), out),
            out,
        );
        let report = self.status_report();
        self.encode_or_count(tov, |enc, out| enc.encode_status(&report, out), out);
        self.remember_status(&report);
    }

    fn remember_status(&mut self, report: &StatusReport) {
        let stats = self.estimator.stats();
        let t = &mut self.timer;
        t.previous = *report;
        t.outputs_at_previous = self.counters.outputs;
        let sample = (stats.star_received, stats.star_rejected_innovation);
        if t.star_history_len < OUTLIER_WINDOW {
            t.star_history[t.star_history_len] = sample;
            t.star_history_len += 1;
        } else {
            t.star_history.rotate_left(1);
            t.star_history[OUTLIER_WINDOW - 1] = sample;
        }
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

    /// Whether a sensor last seen at `last` is lost at the current time.
    fn lost(&self, last: Option<Timestamp>, timeout_s: f64) -> bool {
        let Some(now) = self.timer.now else {
            return false;
        };
        let since = last.or(self.timer.started).unwrap_or(now);
        seconds_between(now, since) > timeout_s
    }

    /// Star-tracker outliers in percent of those received, over the window.
    fn star_outlier_percent(&self) -> u8 {
        let stats = self.estimator.stats();
        let t = &self.timer;
        let (received0, rejected0) = if t.star_history_len == 0 {
            (0, 0)
        } else {
            t.star_history[0]
        };
        let received = stats.star_received.saturating_sub(received0);
        let rejected = stats.star_rejected_innovation.saturating_sub(rejected0);
        if received == 0 {
            return 0;
        }
        (100 * rejected.min(received) / received) as u8
    }

    /// The counters and flags as the status frame reports them.
    pub fn status_report(&self) -> StatusReport {
        let a = self.assembler.counters();
        let stats = self.estimator.stats();
        let previous = &self.timer.previous;
        let imu_restarts = a.events.get(AssemblyEvent::ImuRestart);
        let clock_steps = a.clock_steps();
        let imu_implausible = a.rejected(RejectReason::Implausible);
        let imu_status_bad = stats.imu_rejected_status;
        let output_saturated = self.encoder.clamped_values();
        let flags = FaultFlags::of(&[
            (
                FaultFlags::IMU_LOST,
                self.lost(self.timer.last_imu_at, self.imu_timeout_s),
            ),
            (
                FaultFlags::STAR_TRACKER_LOST,
                self.lost(self.timer.last_star_at, self.star_timeout_s),
            ),
            (
                FaultFlags::IMU_STATUS_BAD,
                imu_status_bad > previous.imu_status_bad,
            ),
            (FaultFlags::CLOCK_STEP, clock_steps > previous.clock_steps),
            (
                FaultFlags::IMU_RESTART,
                imu_restarts > previous.imu_restarts,
            ),
            (
                FaultFlags::IMU_IMPLAUSIBLE,
                imu_implausible > previous.imu_implausible,
            ),
            (
                FaultFlags::NO_OUTPUT,
                self.counters.outputs == self.timer.outputs_at_previous,
            ),
            (
                FaultFlags::OUTPUT_SATURATED,
                output_saturated > previous.output_saturated,
            ),
        ]);
        StatusReport {
            mode: self.last_mode,
            rejected_crc: a.rejected(RejectReason::Crc),
            rejected_sequence: a.rejected(RejectReason::Duplicate)
                + a.rejected(RejectReason::Unpaired)
                + a.rejected(RejectReason::NoTimeReference)
                + a.rejected(RejectReason::AmbiguousEpoch),
            calibration_valid: self.calibration.is_some(),
            rejected_decode: a.rejected(RejectReason::Decode)
                + a.rejected(RejectReason::InvalidQuaternion),
            imu_gaps: a.imu_samples_missing,
            st_rejected: stats.star_rejected_total(),
            bus_error_frames: self.counters.bus_error_frames,
            tx_retries: self.counters.tx_retries,
            log_dropped: self.counters.log_dropped,
            fault_flags: flags,
            st_outlier_percent: self.star_outlier_percent(),
            imu_restarts,
            clock_steps,
            imu_implausible,
            imu_status_bad,
            core_restarts: stats.imu_restarts,
            output_saturated,
        }
    }
}
