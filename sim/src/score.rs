//! `ads-sim score`: the gateway's outputs against the truth.
//!
//! Outputs are read from a candump log through the DBC ([`crate::output_frames`]),
//! each group's time of validity (ADS_TimeOfValidity, µs mod 2³²) unwrapped
//! onto the vehicle time base (the candidate nearest the previous output, the
//! first one nearest the run start), and compared with the truth at exactly
//! that instant, recomputed analytically from truth.json (no interpolation of
//! tables, never of the estimate).
//!
//! Errors are estimate minus truth:
//! - attitude: the rotation vector δφ of Λ_true⁻¹ ∘ Λ̂ (body frame, arcsec), so
//!   Λ̂ = Λ_true ∘ exp(δφ/2);
//! - rate: ω̂ − ω (body, arcsec/s);
//! - bias: b̂ − (1 + m)·S^Δ·b^g (IMU basis G, arcsec/s) — the bias as it
//!   appears in the measured rate, the quantity the observer estimates;
//! - alignment: Δ̂ − Δ (arcsec) from the last ADS_Calibration_Alignment with
//!   ADS_CalibValid = 1; scale: (m̂ − m)·100 % from the last
//!   ADS_Calibration_Scale with ADS_ScaleValid = 1; Δ is the truth at the
//!   time that calibration was accepted (it changes when the scenario has a
//!   thermal drift of Δ). `calibrations` scores every accepted calibration,
//!   gyro matrix included ([`crate::calibration_score`]).
//!
//! Classes: "astro" = ADS_Mode 1 (star-tracker correction active),
//! "inertial" = ADS_Mode 2, "all" = every scored output whatever its mode.
//! The first `exclude_first_s` (60 s, convergence) are left out of every
//! statistic except "all". `post_calibration` / `pre_calibration` restrict
//! the same statistics to outputs after / before (in log order) the first
//! ADS_Calibration_Alignment with valid = 1; `calibrated_at_s` is the run time
//! of that frame, from its log time and the log-time − validity offset of
//! the nearest output group.
//!
//! Windows and health: `from_s` / `to_s` restrict everything to outputs
//! valid in [from, to] (run time). An output is *healthy* when its mode is
//! astro or inertial and none of the [`UNHEALTHY_FLAGS`] is set; `healthy`
//! and `unhealthy` repeat the statistics for each kind, because the error of
//! the outputs flagged healthy is the figure that matters (an output must
//! never be flagged healthy while its error is known to be unbounded).
//! `fault_effects` ([`crate::fault_recovery`]) says, per fault listed in
//! truth.json, the worst error during it and, given the clean run of the
//! same scenario and seed ([`FaultBaseline`]: its error series and the
//! spans where the faulted run's inputs allowed no estimate), the
//! re-convergence time; `outputs_kept` compares the two runs' outputs
//! ([`crate::input_coverage`]); `status_cadence` is the longest time
//! without an ADS_Status frame ([`crate::status_cadence`]), placed by the
//! frames' log times: a replay's are the scenario's bus epoch plus vehicle
//! time, a live capture's the host's clock ([`LogClock`], told from the
//! first output group), on which the gaps are read as they happened.
//!
//! Vehicle clock steps (`[[faults.clock_step]]`) move the times of validity
//! the gateway stamps its outputs with; they are undone
//! ([`crate::clock_map`]) so each output meets the truth it describes.
//!
//! `expected_outputs` = ⌊(t_last_imu − t_first_valid_star) / T_p⌋: the
//! number of T_p epochs between the first valid star-tracker measurement (the
//! estimator cannot start before it: its initial attitude comes from the
//! tracker) and the last IMU sample.

use std::path::Path;

use ads_gateway::can::candump::LogReader;
use ads_gateway::can::dbc::Database;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::calibration_score::{true_misalignment_arcsec, CalibrationHistory, CalibrationScore};
use crate::clock_map::ClockMap;
use crate::error::SimError;
use crate::fault_recovery::{fault_effects, CleanReference, ErrorSample, FaultEffect};
use crate::input_coverage::{outputs_kept, OutputsKept, Uncovered};
use crate::nees::{NeesInput, NeesReport, NeesStats};
use crate::output_frames::{
    AlignmentRecord, OutputAssembler, OutputEvent, OutputRecord, ScaleRecord,
};
use crate::score_current::CurrentTimeScorer;
use crate::status_cadence::{CadenceReport, StatusCadence};
use crate::truth_files::TruthDir;
use crate::units::{rad_to_arcsec, US_PER_S, VEHICLE_COUNTER_MODULUS_US};
use ads_gateway::estimator::types::HealthFlags;

/// Options of `score`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreOptions {
    /// The estimator's output period T_p (s), for `expected_outputs`.
    pub output_period_s: f64,
    /// Convergence time left out of every statistic but "all" (s).
    pub exclude_first_s: f64,
    /// Score only outputs valid at or after this run time (s).
    pub from_s: Option<f64>,
    /// Score only outputs valid at or before this run time (s).
    pub to_s: Option<f64>,
}

/// What a faulted run is measured against: the clean run of the same
/// scenario and seed, and where the faulted run's inputs allowed no estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultBaseline {
    pub clean: CleanReference,
    /// The clean run's output times (true run time, s).
    pub clean_times_s: Vec<f64>,
    pub uncovered: Vec<Uncovered>,
}

impl FaultBaseline {
    pub fn new(clean: Vec<ErrorSample>, output_period_s: f64, uncovered: Vec<Uncovered>) -> Self {
        let clean_times_s = clean.iter().map(|e| e.t_run).collect();
        Self {
            clean: CleanReference::new(clean, output_period_s),
            clean_times_s,
            uncovered,
        }
    }
}

impl Default for ScoreOptions {
    fn default() -> Self {
        Self {
            output_period_s: 0.125,
            exclude_first_s: 60.0,
            from_s: None,
            to_s: None,
        }
    }
}

impl ScoreOptions {
    /// Check the options against their ranges (`duration_s`: the run's).
    pub fn validate(&self, duration_s: f64) -> Result<(), SimError> {
        let bad = |field: &str, reason: String| SimError::ScenarioInvalid {
            file: "command line".into(),
            field: field.to_string(),
            reason,
        };
        let in_range = |v: f64, lo: f64, hi: f64, field: &str| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(bad(field, format!("must be in [{lo}, {hi}] (got {v})")))
            }
        };
        in_range(self.output_period_s, 1e-4, 60.0, "--output-period")?;
        in_range(self.exclude_first_s, 0.0, duration_s, "--exclude-first")?;
        let from = self.from_s.unwrap_or(0.0);
        in_range(from, 0.0, duration_s, "--from")?;
        in_range(self.to_s.unwrap_or(duration_s), from, duration_s, "--to")?;
        Ok(())
    }
}

/// ADS_HealthFlags bits that make an output unhealthy (dbc/ads.dbc): bit 0
/// imu_gap, bit 5 imu_degraded, bit 6 output_extrapolated, bit 7
/// estimate_unconverged (the estimator's own covariance says its error is
/// not bounded yet). The others (st_stale, st_rejected, maneuver_gating,
/// calibration_invalid) describe normal operation: inertial propagation
/// between star updates, an outlier rejected, a maneuver, calibration
/// pending.
pub const UNHEALTHY_FLAGS: u16 = HealthFlags::IMU_GAP
    | HealthFlags::IMU_DEGRADED
    | HealthFlags::OUTPUT_EXTRAPOLATED
    | HealthFlags::ESTIMATE_UNCONVERGED;

/// Is an output with this mode and these health flags healthy?
pub fn is_healthy(mode: u8, health: u16) -> bool {
    matches!(mode, 1 | 2) && health & UNHEALTHY_FLAGS == 0
}

/// RMS and max of a 3-vector error.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Accumulator {
    pub count: u64,
    sum_squares: [f64; 3],
    max_abs: [f64; 3],
}

impl Accumulator {
    pub fn add(&mut self, e: [f64; 3]) {
        self.count += 1;
        for k in 0..3 {
            self.sum_squares[k] += e[k] * e[k];
            self.max_abs[k] = self.max_abs[k].max(e[k].abs());
        }
    }

    pub fn rms(&self) -> Option<[f64; 3]> {
        (self.count > 0).then(|| self.sum_squares.map(|s| (s / self.count as f64).sqrt()))
    }

    pub fn max(&self) -> Option<[f64; 3]> {
        (self.count > 0).then_some(self.max_abs)
    }
}

/// Statistics of one class (astro / inertial / all).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ClassStats {
    pub attitude: Accumulator,
    pub rate: Accumulator,
}

/// Least-squares time offset δ with Λ̂(t) ≈ Λ(t + δ): since
/// Λ(t + δ) ≈ Λ(t) ∘ exp(ω δ/2), the attitude error is δφ ≈ ω·δ, so
/// δ = Σ ω·δφ / Σ |ω|² over outputs that are turning.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TimeOffset {
    sum_rate_error: f64,
    sum_rate_squared: f64,
    count: u64,
}

/// Below this |ω| an output says nothing about timing (rad/s; 0.1 deg/s).
const TIMING_MIN_RATE: f64 = 0.1 * std::f64::consts::PI / 180.0;

impl TimeOffset {
    fn add(&mut self, omega: &[f64; 3], attitude_error_rad: &[f64; 3]) {
        let w2: f64 = omega.iter().map(|w| w * w).sum();
        if w2.sqrt() < TIMING_MIN_RATE {
            return;
        }
        self.sum_rate_error += (0..3)
            .map(|k| omega[k] * attitude_error_rad[k])
            .sum::<f64>();
        self.sum_rate_squared += w2;
        self.count += 1;
    }

    /// δ (s), if any output was turning.
    pub fn seconds(&self) -> Option<f64> {
        (self.count > 0).then(|| self.sum_rate_error / self.sum_rate_squared)
    }
}

/// All statistics over a set of outputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Statistics {
    pub astro: ClassStats,
    pub inertial: ClassStats,
    pub all: ClassStats,
    pub bias: Accumulator,
    /// Roll, yaw, pitch to the orbital frame (deg).
    pub orbit_angles: Accumulator,
    pub timing: TimeOffset,
    pub outputs: u64,
    /// NEES of the attitude and bias against the σ the frames carry.
    pub nees: NeesStats,
}

/// Errors of one output against truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputError {
    pub t_run: f64,
    pub mode: u8,
    /// ADS_HealthFlags as sent.
    pub health: u16,
    pub attitude_arcsec: [f64; 3],
    pub rate_arcsec_s: Option<[f64; 3]>,
    pub bias_arcsec_s: Option<[f64; 3]>,
    /// Roll, yaw, pitch error to the orbital frame (deg, wrapped to ±180).
    pub orbit_angles_deg: Option<[f64; 3]>,
    /// True ω at the output's time of validity (rad/s), for the timing fit.
    pub omega_true_rad_s: [f64; 3],
    /// The 1σ the output carried: attitude (arcsec), bias (arcsec/s).
    pub attitude_sigma_arcsec: Option<[f64; 3]>,
    pub bias_sigma_arcsec_s: Option<[f64; 3]>,
}

impl Statistics {
    fn add(&mut self, e: &OutputError, options: &ScoreOptions) {
        let exclude_first_s = options.exclude_first_s;
        self.outputs += 1;
        add_class(&mut self.all, e);
        if e.t_run < exclude_first_s {
            return;
        }
        match e.mode {
            1 => add_class(&mut self.astro, e),
            2 => add_class(&mut self.inertial, e),
            _ => {}
        }
        if let Some(b) = e.bias_arcsec_s {
            self.bias.add(b);
        }
        if let Some(a) = e.orbit_angles_deg {
            self.orbit_angles.add(a);
        }
        let attitude_rad = e.attitude_arcsec.map(crate::units::arcsec_to_rad);
        self.timing.add(&e.omega_true_rad_s, &attitude_rad);
        self.nees.add(
            &NeesInput {
                t_run: e.t_run,
                mode: e.mode,
                attitude_error: e.attitude_arcsec,
                attitude_sigma: e.attitude_sigma_arcsec,
                bias_error: e.bias_arcsec_s,
                bias_sigma: e.bias_sigma_arcsec_s,
            },
            options.output_period_s,
        );
    }
}

fn add_class(class: &mut ClassStats, e: &OutputError) {
    class.attitude.add(e.attitude_arcsec);
    if let Some(r) = e.rate_arcsec_s {
        class.rate.add(r);
    }
}

/// Rotation vector (rad) of a unit quaternion, shortest way.
pub fn rotation_vector(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    // nalgebra takes |λ0| and flips the axis for λ0 < 0, with atan2: accurate
    // for the tiny angles scored here.
    q.scaled_axis()
}

/// Unwraps 32-bit µs counters onto the vehicle time base.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Unwrapper {
    reference_us: u64,
}

impl Unwrapper {
    pub fn new(reference_us: u64) -> Self {
        Self { reference_us }
    }

    /// The value ≡ `raw` (mod 2³²) nearest the previous one.
    pub fn unwrap(&mut self, raw: u32) -> u64 {
        let m = VEHICLE_COUNTER_MODULUS_US as i128;
        let reference = self.reference_us as i128;
        let raw = i128::from(raw);
        let k = ((reference - raw) as f64 / m as f64).round() as i128;
        let value = (raw + k * m).max(0) as u64;
        self.reference_us = value;
        value
    }
}

/// The whole report (serialised as the `--json` object).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScoreReport {
    pub scenario: String,
    pub seed: u64,
    pub outputs: u64,
    pub expected_outputs: u64,
    pub attitude_rms_arcsec: ClassTriple,
    pub attitude_max_arcsec: ClassTriple,
    pub rate_rms_arcsec_s: ClassTriple,
    pub bias_rms_arcsec_s: Option<[f64; 3]>,
    pub orbit_angles_rms_deg: Option<[f64; 3]>,
    pub alignment_error_arcsec: Option<[f64; 3]>,
    pub scale_factor_error_pct: Option<f64>,
    pub calibrated_at_s: Option<f64>,
    /// Every accepted calibration against the truth at its time.
    pub calibrations: Vec<CalibrationScore>,
    /// See [`PhaseReport::apparent_time_offset_s`] (after the first 60 s).
    pub apparent_time_offset_s: Option<f64>,
    pub post_calibration: Option<PhaseReport>,
    pub pre_calibration: PhaseReport,
    /// Outputs flagged healthy (see [`is_healthy`]) and the others.
    pub healthy: PhaseReport,
    pub unhealthy: PhaseReport,
    /// The scored window of run time (s).
    pub window_s: [f64; 2],
    /// ADS_Status frames in the log (any page).
    pub status_frames: u64,
    /// The longest time without an ADS_Status frame of a page.
    pub status_cadence: CadenceReport,
    /// Per injected fault (truth.json `faults`).
    pub fault_effects: Vec<FaultEffect>,
    /// Outputs against the clean run's where the inputs allowed an
    /// estimate (with a [`FaultBaseline`]).
    pub outputs_kept: Option<OutputsKept>,
    /// Where the inputs allowed no estimate (with a [`FaultBaseline`]).
    pub uncovered_spans: Vec<Uncovered>,
    /// Issue 9's "Must show" for a faulted run (with a [`FaultBaseline`]).
    pub verdict: Option<FaultVerdict>,
    pub counts: Counts,
    /// NEES of the whole run (per phase: in the phase reports).
    pub nees: NeesReport,
    pub problems: Problems,
    pub notes: Notes,
    /// The current-time output (`ADS_Now_*`), scored on its own
    /// ([`crate::score_current`]); None when the DBC has no such group.
    pub current_time: Option<crate::score_current::CurrentTimeReport>,
    /// How the log is stamped ([`LogClock`]).
    pub log_clock: LogClock,
    /// Every scored output's errors (for `--series`; not in the JSON).
    #[serde(skip)]
    pub series: Vec<OutputError>,
}

/// Whether a faulted run "ends well" (issue 9, Must show): outputs ≥ 99 % of
/// expected wherever the inputs allow an estimate, status frames at 1 Hz
/// throughout, and every fault re-converged within its bar.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct FaultVerdict {
    pub outputs_kept: bool,
    pub status_at_1_hz: bool,
    pub reconverged_in_time: bool,
    pub pass: bool,
}

impl FaultVerdict {
    pub fn of(kept: &OutputsKept, cadence: &CadenceReport, effects: &[FaultEffect]) -> Self {
        let reconverged = !effects.is_empty() && effects.iter().all(|e| e.reconverged_in_time);
        Self {
            outputs_kept: kept.enough,
            status_at_1_hz: cadence.at_1_hz,
            reconverged_in_time: reconverged,
            pass: kept.enough && cadence.at_1_hz && reconverged,
        }
    }
}

/// Per-class values, null where a class had no outputs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ClassTriple {
    pub astro: Option<[f64; 3]>,
    pub inertial: Option<[f64; 3]>,
    pub all: Option<[f64; 3]>,
}

/// The statistics restricted to part of the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PhaseReport {
    pub outputs: u64,
    pub attitude_rms_arcsec: ClassTriple,
    pub attitude_max_arcsec: ClassTriple,
    pub rate_rms_arcsec_s: ClassTriple,
    pub bias_rms_arcsec_s: Option<[f64; 3]>,
    /// Roll, yaw, pitch (3-1-2) to the orbital frame, RMS error (deg); needs
    /// the gateway's orbit configuration to equal the scenario's `[orbit]`.
    pub orbit_angles_rms_deg: Option<[f64; 3]>,
    /// Least-squares δ with estimate(t) ≈ truth(t + δ) over turning outputs
    /// (s): a time-of-validity error shows up here.
    pub apparent_time_offset_s: Option<f64>,
    pub counts: Counts,
    /// NEES per class against the frames' σ, with the χ² 95 % bounds of its
    /// mean (`nees.rs`).
    pub nees: NeesReport,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Counts {
    pub astro: u64,
    pub inertial: u64,
    pub all: u64,
}

/// What could not be scored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct Problems {
    pub outputs_outside_run: u64,
    pub incomplete_groups: u64,
    pub stale_members: u64,
    pub crc_errors: u64,
    pub decode_errors: u64,
    pub malformed_lines: u64,
    pub valid_calibrations_seen: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Notes {
    pub excluded_first_s: f64,
    pub output_period_s: f64,
    pub errors: &'static str,
    pub bias_truth: &'static str,
    pub classes: &'static str,
    pub expected_outputs: &'static str,
    pub calibrated_at: &'static str,
    pub orbit_angles: &'static str,
    pub apparent_time_offset: &'static str,
    pub healthy: &'static str,
    pub fault_effects: &'static str,
    pub outputs_kept: &'static str,
    pub status_cadence: &'static str,
    pub clock_steps: &'static str,
}

impl PhaseReport {
    fn from(stats: &Statistics) -> Self {
        Self {
            outputs: stats.outputs,
            attitude_rms_arcsec: triple(stats, |c| c.attitude.rms()),
            attitude_max_arcsec: triple(stats, |c| c.attitude.max()),
            rate_rms_arcsec_s: triple(stats, |c| c.rate.rms()),
            bias_rms_arcsec_s: stats.bias.rms(),
            orbit_angles_rms_deg: stats.orbit_angles.rms(),
            apparent_time_offset_s: stats.timing.seconds(),
            nees: stats.nees.report(),
            counts: Counts {
                astro: stats.astro.attitude.count,
                inertial: stats.inertial.attitude.count,
                all: stats.all.attitude.count,
            },
        }
    }
}

fn triple(stats: &Statistics, f: impl Fn(&ClassStats) -> Option<[f64; 3]>) -> ClassTriple {
    ClassTriple {
        astro: f(&stats.astro),
        inertial: f(&stats.inertial),
        all: f(&stats.all),
    }
}

/// The errors of one output group against the truth (None if it has no
/// attitude or lies outside the run).
pub fn output_error(
    truth: &TruthDir,
    record: &OutputRecord,
    tov_vehicle_us: u64,
) -> Option<OutputError> {
    let sim = &truth.sim;
    let start = sim.vehicle_start_us();
    if tov_vehicle_us < start {
        return None;
    }
    let t_run = (tov_vehicle_us - start) as f64 / US_PER_S;
    if t_run > sim.duration() {
        return None;
    }
    let [w, x, y, z] = record.q_wxyz?;
    let raw = Quaternion::new(w, x, y, z);
    let norm = raw.norm();
    if norm.is_nan() || norm <= 0.5 {
        return None;
    }
    let estimate = UnitQuaternion::from_quaternion(raw);
    let t = sim.truth(t_run);
    let attitude = rotation_vector(&(t.q_inertial_to_body.inverse() * estimate)).map(rad_to_arcsec);
    let omega = t.omega_body.map(rad_to_arcsec);
    let bias = t.bias_g.map(rad_to_arcsec);
    Some(OutputError {
        t_run,
        mode: record.mode,
        health: record.health,
        attitude_arcsec: attitude.into(),
        rate_arcsec_s: record
            .rate_arcsec_s
            .map(|r| [r[0] - omega.x, r[1] - omega.y, r[2] - omega.z]),
        bias_arcsec_s: record
            .bias_arcsec_s
            .map(|b| [b[0] - bias.x, b[1] - bias.y, b[2] - bias.z]),
        orbit_angles_deg: record.roll_yaw_pitch_deg.map(|a| {
            [0, 1, 2].map(|k| wrap_degrees(a[k] - t.roll_yaw_pitch_orbital[k].to_degrees()))
        }),
        omega_true_rad_s: t.omega_body.into(),
        attitude_sigma_arcsec: record.attitude_sigma_arcsec,
        bias_sigma_arcsec_s: record.bias_sigma_arcsec_s,
    })
}

/// An angle difference in (−180, 180] deg.
fn wrap_degrees(d: f64) -> f64 {
    let w = d.rem_euclid(360.0);
    if w > 180.0 {
        w - 360.0
    } else {
        w
    }
}

/// `expected_outputs` (see the module docs).
pub fn expected_outputs(truth: &TruthDir, output_period_s: f64) -> u64 {
    let sim = &truth.sim;
    let last_imu = sim.imu.sample_time(sim.imu_sample_count());
    match truth.json.star_tracker.first_valid_t_run_s {
        Some(first) if last_imu > first => {
            ((last_imu - first) / output_period_s + 1e-9).floor() as u64
        }
        _ => 0,
    }
}

/// Score a candump log of gateway outputs against a truth directory.
pub fn score_log(
    truth: &TruthDir,
    log_path: &Path,
    options: &ScoreOptions,
) -> Result<ScoreReport, SimError> {
    let reader = LogReader::open(log_path)
        .map_err(|e| SimError::io(format!("opening {}", log_path.display()), e))?;
    score_records(truth, reader, log_path, options, None)
}

/// Calibration bookkeeping while reading the log.
#[derive(Debug, Default)]
struct CalibrationTrack {
    first_accepted: bool,
    last_alignment: Option<AlignmentRecord>,
    last_scale: Option<ScaleRecord>,
    valid_seen: u64,
    calibrated_at_s: Option<f64>,
    /// First valid calibration frame's log time, waiting for an output to
    /// convert it (when no output came before it).
    pending_log_time_us: Option<i128>,
}

fn log_time_us(t: &ads_gateway::can::frame::Timestamp) -> i128 {
    i128::from(t.secs) * 1_000_000 + i128::from(t.nanos / 1000)
}

/// The run time (s) of a status frame's log time: replay logs are stamped
/// on the vehicle time base, live captures on the Unix epoch.
fn status_clock_s(truth: &TruthDir, log_us: i128) -> f64 {
    let json = &truth.json;
    let epoch_us = i128::from(json.bus_epoch_unix_s) * 1_000_000;
    let base_us = if log_us >= epoch_us { epoch_us } else { 0 };
    (log_us - base_us - i128::from(json.vehicle_start_us)) as f64 / US_PER_S
}

/// How a log is stamped, told from its first output group: a replay (and
/// `ads-sim generate`) stamps frames on the scenario's bus epoch plus vehicle
/// time, a live capture (`ads-gateway run --log`, candump) on the host's
/// realtime clock, which truth does not know.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LogClock {
    /// Bus epoch + vehicle time: status frames are placed by their log time.
    Replay,
    /// The host's clock: status frames are placed by their log time less
    /// the latest output group's log time − time of validity (the elapsed
    /// host time since that output added to its vehicle time, so a capture
    /// of an emulation faster than real time is placed right too), and the
    /// current-time output's latency (host clock − vehicle clock) is not
    /// measurable.
    Host,
}

/// A first output whose replay-convention run time lies this far (s) from
/// its own time of validity comes from a host clock (a replay's differ by
/// the output delay, a fraction of a second).
const HOST_CLOCK_THRESHOLD_S: f64 = 60.0;

/// The log clock, from the first output group's log time `log_us` and time
/// of validity `tov_us` (vehicle µs).
fn log_clock_of(truth: &TruthDir, log_us: i128, tov_us: u64) -> LogClock {
    let tov_run_s = (tov_us as f64 - truth.sim.vehicle_start_us() as f64) / US_PER_S;
    if (status_clock_s(truth, log_us) - tov_run_s).abs() > HOST_CLOCK_THRESHOLD_S {
        LogClock::Host
    } else {
        LogClock::Replay
    }
}

/// One status frame of `page` logged at `log_us`, placed on the run's time
/// base under `clock`: on a host clock through the latest output group's
/// log time − time of validity `output_offset_us`, so that an emulation
/// faster than real time (demo: 20×) places each frame at its output's
/// vehicle time; a live capture goes on after the run (the gateway idles
/// until it is stopped), which is not part of the run.
fn place_status(
    truth: &TruthDir,
    (cadence, status_clock): (&mut StatusCadence, &mut ClockMap),
    clock: LogClock,
    output_offset_us: i128,
    page: u8,
    log_us: i128,
) {
    let t = match clock {
        LogClock::Replay => status_clock_s(truth, log_us),
        LogClock::Host => {
            (log_us - output_offset_us - truth.sim.vehicle_start_us() as i128) as f64 / US_PER_S
        }
    };
    if clock == LogClock::Replay || t <= truth.sim.duration() {
        cadence.push(page, status_clock.true_time(t));
    }
}

/// As [`score_log`] for any record source (lines already parsed), against
/// a clean run when `baseline` is given.
pub fn score_records<R: std::io::BufRead>(
    truth: &TruthDir,
    mut reader: LogReader<R>,
    log_path: &Path,
    options: &ScoreOptions,
    baseline: Option<&FaultBaseline>,
) -> Result<ScoreReport, SimError> {
    let db = Database::builtin_ads();
    let mut assembler = OutputAssembler::new(&db)?;
    let status = db.message_by_name("ADS_Status");
    let status_id = status.map(|m| m.id);
    let status_page = status.and_then(|m| m.signal("ADS_StatusPage")).cloned();
    let mut status_frames = 0u64;
    let clock_steps = &truth.json.scenario.faults.clock_step;
    let mut output_clock = ClockMap::new(clock_steps);
    let mut status_clock = ClockMap::new(clock_steps);
    let mut cadence = StatusCadence::new(0.0);
    // Known at the first output group; status frames wait for it.
    let mut log_clock: Option<LogClock> = None;
    let mut waiting_status: Vec<(u8, i128)> = Vec::new();
    let from_s = options.from_s.unwrap_or(0.0);
    let to_s = options.to_s.unwrap_or(truth.sim.duration());
    let mut healthy = Statistics::default();
    let mut unhealthy = Statistics::default();
    let mut series = Vec::new();
    let mut unwrapper = Unwrapper::new(truth.sim.vehicle_start_us());
    let mut overall = Statistics::default();
    let mut pre = Statistics::default();
    let mut post = Statistics::default();
    let mut problems = Problems::default();
    let mut calibration = CalibrationTrack::default();
    let mut history = CalibrationHistory::default();
    // log time − time of validity of the latest output group (µs).
    let mut latest_offset_us: Option<i128> = None;
    let start_us = truth.sim.vehicle_start_us() as i128;
    let mut current = CurrentTimeScorer::new(&db, truth.sim.vehicle_start_us(), clock_steps)?;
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
        let now_us = log_time_us(&record.time);
        if Some(record.frame.id()) == status_id {
            status_frames += 1;
            let page = status_page
                .as_ref()
                .and_then(|p| p.decode_raw(record.frame.data()).ok());
            if let Some(page) = page {
                let page = page as u8;
                match log_clock.zip(latest_offset_us) {
                    Some((clock, offset)) => place_status(
                        truth,
                        (&mut cadence, &mut status_clock),
                        clock,
                        offset,
                        page,
                        now_us,
                    ),
                    None => waiting_status.push((page, now_us)),
                }
            }
        }
        if let Some(current) = current.as_mut() {
            let calibrated = calibration.first_accepted;
            current.push(
                &record.frame,
                now_us,
                truth,
                calibrated,
                options.exclude_first_s,
            );
        }
        let Some(event) = assembler.push(&record.frame) else {
            continue;
        };
        match event {
            OutputEvent::Output(output) => {
                let tov = unwrapper.unwrap(output.tov_us);
                latest_offset_us = Some(now_us - tov as i128);
                if log_clock.is_none() {
                    let clock = log_clock_of(truth, now_us, tov);
                    log_clock = Some(clock);
                    for (page, log_us) in waiting_status.drain(..) {
                        let offset = now_us - tov as i128;
                        let places = (&mut cadence, &mut status_clock);
                        place_status(truth, places, clock, offset, page, log_us);
                    }
                }
                if let Some(current) = current.as_mut() {
                    current.note_delayed(tov);
                }
                if let Some(pending) = calibration.pending_log_time_us.take() {
                    calibration.calibrated_at_s =
                        Some((pending - (now_us - tov as i128) - start_us) as f64 / US_PER_S);
                }
                let true_tov = output_clock.true_tov_us(tov, truth.sim.vehicle_start_us());
                match output_error(truth, &output, true_tov) {
                    Some(error) if error.t_run < from_s || error.t_run > to_s => {}
                    Some(error) => {
                        overall.add(&error, options);
                        if is_healthy(error.mode, error.health) {
                            healthy.add(&error, options);
                        } else {
                            unhealthy.add(&error, options);
                        }
                        series.push(error);
                        // Post-calibration: the output says it used a calibration
                        // (CALIBRATION_INVALID clear). Outputs valid before the
                        // acceptance leave after its frames (the 156-ms output delay),
                        // still carrying the pre-calibration bias.
                        let calibrated = error.health & HealthFlags::CALIBRATION_INVALID == 0;
                        let phase = if calibration.first_accepted && calibrated {
                            &mut post
                        } else {
                            &mut pre
                        };
                        phase.add(&error, options);
                    }
                    None if output.q_wxyz.is_some() => problems.outputs_outside_run += 1,
                    None => {}
                }
            }
            OutputEvent::Alignment(alignment) => {
                if alignment.valid {
                    calibration.valid_seen += 1;
                    calibration.last_alignment = Some(alignment);
                    if !calibration.first_accepted {
                        calibration.first_accepted = true;
                        match latest_offset_us {
                            Some(offset) => {
                                calibration.calibrated_at_s =
                                    Some((now_us - offset - start_us) as f64 / US_PER_S);
                            }
                            None => calibration.pending_log_time_us = Some(now_us),
                        }
                    }
                }
            }
            OutputEvent::GyroMatrix(record) => history.push_gyro_matrix(record),
            OutputEvent::Scale(scale) => {
                if scale.valid {
                    calibration.last_scale = Some(scale);
                }
                let t_run =
                    latest_offset_us.map(|offset| (now_us - offset - start_us) as f64 / US_PER_S);
                history.push_group(
                    &truth.sim,
                    calibration.last_alignment.as_ref(),
                    &scale,
                    t_run,
                );
            }
        }
    }
    let stats = assembler.stats;
    problems.incomplete_groups = stats.incomplete_groups;
    problems.stale_members = stats.stale_members;
    problems.crc_errors = stats.crc_errors;
    problems.decode_errors = stats.decode_errors;
    problems.malformed_lines = reader.malformed_count() as u64;
    problems.valid_calibrations_seen = calibration.valid_seen;
    let json = &truth.json;
    let whole = PhaseReport::from(&overall);
    let samples: Vec<ErrorSample> = series
        .iter()
        .map(|e| ErrorSample {
            t_run: e.t_run,
            attitude_norm_arcsec: e.attitude_arcsec.iter().map(|a| a * a).sum::<f64>().sqrt(),
        })
        .collect();
    let effects = fault_effects(&json.faults, &samples, baseline.map(|b| &b.clean), to_s);
    let kept = baseline.map(|b| {
        let faulted: Vec<f64> = samples.iter().map(|s| s.t_run).collect();
        let clean: Vec<f64> = b
            .clean_times_s
            .iter()
            .copied()
            .filter(|t| (from_s..=to_s).contains(t))
            .collect();
        outputs_kept(&clean, &faulted, &b.uncovered, options.output_period_s)
    });
    // No output at all: the status frames are placed as a replay's.
    for (page, log_us) in waiting_status.drain(..) {
        let places = (&mut cadence, &mut status_clock);
        place_status(truth, places, LogClock::Replay, 0, page, log_us);
    }
    let clock = log_clock.unwrap_or(LogClock::Replay);
    let status_cadence = cadence.report(truth.sim.duration());
    let verdict = kept.map(|k| FaultVerdict::of(&k, &status_cadence, &effects));
    Ok(ScoreReport {
        scenario: json.scenario_name.clone(),
        seed: json.seed,
        outputs: overall.outputs,
        expected_outputs: expected_outputs(truth, options.output_period_s),
        attitude_rms_arcsec: whole.attitude_rms_arcsec,
        attitude_max_arcsec: whole.attitude_max_arcsec,
        rate_rms_arcsec_s: whole.rate_rms_arcsec_s,
        bias_rms_arcsec_s: whole.bias_rms_arcsec_s,
        orbit_angles_rms_deg: whole.orbit_angles_rms_deg,
        alignment_error_arcsec: calibration.last_alignment.map(|a| {
            let accepted_at = history
                .accepted
                .last()
                .and_then(|c| c.accepted_at_s)
                .unwrap_or(0.0);
            let delta = true_misalignment_arcsec(&truth.sim, accepted_at);
            [0, 1, 2].map(|k| a.align_arcsec[k] - delta[k])
        }),
        scale_factor_error_pct: calibration.last_scale.map(|s| (s.scale_error - json.scale_error) * 100.0),
        calibrated_at_s: calibration.calibrated_at_s,
        calibrations: history.accepted,
        apparent_time_offset_s: whole.apparent_time_offset_s,
        post_calibration: calibration.first_accepted.then(|| PhaseReport::from(&post)),
        pre_calibration: PhaseReport::from(&pre),
        healthy: PhaseReport::from(&healthy),
        unhealthy: PhaseReport::from(&unhealthy),
        window_s: [from_s, to_s],
        status_frames,
        status_cadence,
        fault_effects: effects,
        outputs_kept: kept,
        uncovered_spans: baseline.map(|b| b.uncovered.clone()).unwrap_or_default(),
        verdict,
        counts: whole.counts,
        nees: whole.nees,
        problems,
        notes: Notes {
            excluded_first_s: options.exclude_first_s,
            output_period_s: options.output_period_s,
            errors: "estimate minus truth; attitude as the rotation vector of truth^-1 * estimate in the body frame",
            bias_truth: "(1+m) S^Delta b^g in the IMU basis G, as the bias appears in the measured rate",
            classes: "astro = ADS_Mode 1, inertial = ADS_Mode 2, all = every output; the first excluded_first_s seconds count only in all",
            expected_outputs: "T_p epochs from the first valid star-tracker measurement to the last IMU sample",
            calibrated_at: "run time (s since the scenario start) of the first ADS_Calibration_Alignment with valid = 1",
            orbit_angles: "roll, yaw, pitch (3-1-2) to the orbital frame of the scenario's [orbit]; meaningful only if the gateway is configured with the same orbit",
            healthy: "healthy = ADS_Mode astro (1) or inertial (2) with none of ADS_HealthFlags imu_gap (bit 0), imu_degraded (5), output_extrapolated (6), estimate_unconverged (7); the error of healthy outputs is the figure that matters",
            fault_effects: "per injected fault: outputs and worst |attitude error| from its first to its last hit; with a clean series, re-convergence = time from its end until every output up to the next fault has |attitude error| <= max(2 x the clean run's RMS |attitude error| over the 10 s around it, the clean run's |attitude error| at that instant); null = never; bar 10 s, 30 s after a clock step or sensor restart",
            outputs_kept: "clean outputs valid outside the spans where the faulted run's inputs allowed no estimate (an IMU gap longer than the gateway bridges, until the next usable star fix), and of them those with a faulted output within half an output period",
            status_cadence: "longest time without an ADS_Status frame of a page, run start and end included, on the run's time base; for a live capture (log_clock host) on the host clock, and the current-time output's latency is then null",
            clock_steps: "outputs after a vehicle clock step are scored at the true time they describe (the step undone)",
            apparent_time_offset: "least-squares d with estimate(ToV) = truth(ToV + d), from outputs turning faster than 0.1 deg/s after excluded_first_s; nonzero means the output time of validity is off; uncalibrated scale-factor and misalignment errors project onto it too, so read it after calibration",
        },
        current_time: current.map(|c| {
            let mut report = c.report(calibration.first_accepted);
            if clock == LogClock::Host {
                report.latency_mean_s = None;
                report.latency_max_s = None;
            }
            report
        }),
        log_clock: clock,
        series,
    })
}

fn fmt3(v: Option<[f64; 3]>, precision: usize) -> String {
    match v {
        Some(v) => format!(
            "{:>11.prec$} {:>11.prec$} {:>11.prec$}",
            v[0],
            v[1],
            v[2],
            prec = precision
        ),
        None => format!("{:>11} {:>11} {:>11}", "-", "-", "-"),
    }
}

fn phase_table(out: &mut String, title: &str, p: &PhaseReport) {
    use std::fmt::Write;
    let _ = writeln!(
        out,
        "{title} ({} outputs; astro {}, inertial {}):",
        p.outputs, p.counts.astro, p.counts.inertial
    );
    let _ = writeln!(out, "  {:<34} {:>11} {:>11} {:>11}", "", "x", "y", "z");
    let rows: [(&str, Option<[f64; 3]>, usize); 9] = [
        (
            "attitude RMS, astro (arcsec)",
            p.attitude_rms_arcsec.astro,
            4,
        ),
        (
            "attitude RMS, inertial (arcsec)",
            p.attitude_rms_arcsec.inertial,
            4,
        ),
        ("attitude RMS, all (arcsec)", p.attitude_rms_arcsec.all, 4),
        (
            "attitude max, astro (arcsec)",
            p.attitude_max_arcsec.astro,
            4,
        ),
        (
            "attitude max, inertial (arcsec)",
            p.attitude_max_arcsec.inertial,
            4,
        ),
        ("attitude max, all (arcsec)", p.attitude_max_arcsec.all, 4),
        ("rate RMS, astro (arcsec/s)", p.rate_rms_arcsec_s.astro, 5),
        (
            "rate RMS, inertial (arcsec/s)",
            p.rate_rms_arcsec_s.inertial,
            5,
        ),
        ("rate RMS, all (arcsec/s)", p.rate_rms_arcsec_s.all, 5),
    ];
    for (name, v, precision) in rows {
        let _ = writeln!(out, "  {name:<34} {}", fmt3(v, precision));
    }
    let _ = writeln!(
        out,
        "  {:<34} {}",
        "bias RMS, in G (arcsec/s)",
        fmt3(p.bias_rms_arcsec_s, 5)
    );
    let _ = writeln!(
        out,
        "  {:<34} {}",
        "roll/yaw/pitch RMS to ORF (deg)",
        fmt3(p.orbit_angles_rms_deg, 6)
    );
    let offset = p
        .apparent_time_offset_s
        .map_or("-".to_string(), |d| format!("{:>11.3}", d * 1e3));
    let _ = writeln!(out, "  {:<34} {offset}", "apparent time offset (ms)");
    nees_rows(out, &p.nees);
}

/// NEES lines of a phase: mean over every output, mean over the 30-s grid
/// with its χ² 95 % bounds.
fn nees_rows(out: &mut String, nees: &NeesReport) {
    use std::fmt::Write;
    let classes = [
        ("attitude NEES, astro", &nees.attitude_astro),
        ("attitude NEES, inertial", &nees.attitude_inertial),
        ("bias NEES, astro", &nees.bias_astro),
        ("bias NEES, inertial", &nees.bias_inertial),
    ];
    for (name, figures) in classes {
        let Some(f) = figures else {
            let _ = writeln!(out, "  {name:<34} -");
            continue;
        };
        let grid = match (f.mean, f.bounds_95) {
            (Some(m), Some([lo, hi])) => format!(
                "; 30-s grid {m:.2} of {} in [{lo:.2}, {hi:.2}]: {}",
                f.samples,
                if lo <= m && m <= hi {
                    "inside"
                } else {
                    "outside"
                }
            ),
            _ => String::new(),
        };
        let _ = writeln!(
            out,
            "  {name:<34} {:>11.2} over {} outputs (3 if consistent){grid}",
            f.mean_all, f.outputs
        );
    }
}

impl ScoreReport {
    /// The human-readable table.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "scenario {} seed {}: {} outputs scored, {} expected",
            self.scenario, self.seed, self.outputs, self.expected_outputs
        );
        let _ = writeln!(
            out,
            "errors are estimate minus truth; attitude as a body-frame rotation vector; the first {} s are left out of every statistic but \"all\";",
            self.notes.excluded_first_s
        );
        let _ = writeln!(out, "bias truth = {}.", self.notes.bias_truth);
        let whole = PhaseReport {
            outputs: self.outputs,
            attitude_rms_arcsec: self.attitude_rms_arcsec,
            attitude_max_arcsec: self.attitude_max_arcsec,
            rate_rms_arcsec_s: self.rate_rms_arcsec_s,
            bias_rms_arcsec_s: self.bias_rms_arcsec_s,
            orbit_angles_rms_deg: self.orbit_angles_rms_deg,
            apparent_time_offset_s: self.apparent_time_offset_s,
            counts: self.counts,
            nees: self.nees,
        };
        phase_table(&mut out, "whole run", &whole);
        phase_table(
            &mut out,
            "before the first accepted calibration",
            &self.pre_calibration,
        );
        match &self.post_calibration {
            Some(p) => phase_table(&mut out, "after the first accepted calibration", p),
            None => {
                let _ = writeln!(out, "no accepted calibration in the log");
            }
        }
        let _ = writeln!(
            out,
            "alignment error (last valid, arcsec): {}",
            fmt3(self.alignment_error_arcsec, 3)
        );
        let _ = writeln!(
            out,
            "scale-factor error (last valid):      {}",
            self.scale_factor_error_pct
                .map_or("-".to_string(), |v| format!("{v:.5} %"))
        );
        let _ = writeln!(
            out,
            "first accepted calibration at:        {}",
            self.calibrated_at_s
                .map_or("-".to_string(), |t| format!("{t:.3} s (run time)"))
        );
        let _ = writeln!(
            out,
            "accepted calibrations:                {} (each against the truth at its time: Δ̂ − Δ(t) arcsec, m̂ − m %, max |M̂ − M(t)| ppm)",
            self.calibrations.len()
        );
        for c in &self.calibrations {
            let _ = writeln!(
                out,
                "  #{:<3} at {:>9} s: {}  {:>10.6} %  {:>9.2} ppm",
                c.count,
                c.accepted_at_s
                    .map_or("-".to_string(), |t| format!("{t:.1}")),
                fmt3(Some(c.alignment_error_arcsec), 3),
                c.scale_factor_error_pct,
                c.gyro_matrix_error_max_ppm
            );
            if let (Some(s), Some(n)) =
                (c.scale_per_axis_error_ppm, c.nonorthogonality_error_arcsec)
            {
                let _ = writeln!(
                    out,
                    "       full model: per-axis scale {} ppm, non-orthogonality {} arcsec",
                    fmt3(Some(s), 3),
                    fmt3(Some(n), 3)
                );
            }
        }
        phase_table(&mut out, "outputs flagged healthy", &self.healthy);
        phase_table(&mut out, "outputs flagged unhealthy", &self.unhealthy);
        let _ = writeln!(
            out,
            "scored window: {} s to {} s of run time; {} ADS_Status frames",
            self.window_s[0], self.window_s[1], self.status_frames
        );
        let c = &self.status_cadence;
        let _ = writeln!(
            out,
            "longest time without an ADS_Status frame: {} ({} pages; bar {} s){}",
            c.longest_gap_s
                .map_or("no status frame at all".to_string(), |g| format!(
                    "{g:.3} s"
                )),
            c.pages,
            c.bar_s,
            match self.log_clock {
                LogClock::Replay => "",
                LogClock::Host => "; on the host clock of a live capture",
            }
        );
        if let Some(k) = &self.outputs_kept {
            let _ = writeln!(
                out,
                "outputs kept where the inputs allowed an estimate: {} of {} ({}; {} clean outputs where they did not)",
                k.kept,
                k.expected,
                k.fraction
                    .map_or("-".to_string(), |f| format!("{:.2} %", 100.0 * f)),
                k.uncovered
            );
        }
        for e in &self.fault_effects {
            let opt = |v: Option<f64>, unit: &str| {
                v.map_or("-".to_string(), |v| format!("{v:.3} {unit}"))
            };
            let _ = writeln!(
                out,
                "fault {}[{}] ({}): {} hits, {:.3}-{:.3} s, {} outputs during, worst |error| during {}, after {}, re-converged {} (bar {} s)",
                e.class,
                e.index,
                e.description,
                e.hits,
                e.start_s,
                e.end_s,
                e.outputs_during,
                opt(e.worst_attitude_error_during_arcsec, "arcsec"),
                opt(e.worst_attitude_error_after_arcsec, "arcsec"),
                e.reconvergence_s.map_or("never".to_string(), |t| format!("after {t:.3} s")),
                e.reconvergence_bar_s,
            );
        }
        let p = &self.problems;
        let _ = writeln!(
            out,
            "not scored: {} outside the run, {} incomplete groups, {} stale members, {} CRC errors, {} decode errors, {} malformed lines",
            p.outputs_outside_run, p.incomplete_groups, p.stale_members, p.crc_errors, p.decode_errors, p.malformed_lines
        );
        if let Some(current) = &self.current_time {
            out.push_str(&current.table());
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn a_fault_run_passes_only_when_every_clause_holds() {
        use crate::fault_recovery::fault_effects;
        use crate::faults::InjectedFault;
        use crate::input_coverage::outputs_kept;
        use crate::status_cadence::StatusCadence;

        let times: Vec<f64> = (0..800).map(|k| f64::from(k) * 0.125).collect();
        let samples: Vec<ErrorSample> = times
            .iter()
            .map(|&t| ErrorSample {
                t_run: t,
                attitude_norm_arcsec: if (50.0..53.0).contains(&t) { 9.0 } else { 1.0 },
            })
            .collect();
        let clean = CleanReference::new(
            times
                .iter()
                .map(|&t| ErrorSample {
                    t_run: t,
                    attitude_norm_arcsec: 1.0,
                })
                .collect(),
            0.125,
        );
        let fault = InjectedFault {
            class: "imu_spike".into(),
            index: 0,
            start_s: 50.0,
            end_s: 50.0,
            description: String::new(),
            hits: 1,
            first_hit_s: None,
            last_hit_s: None,
        };
        let effects = fault_effects(&[fault], &samples, Some(&clean), 100.0);
        let mut cadence = StatusCadence::new(0.0);
        for k in 0..100 {
            cadence.push(0, f64::from(k) + 0.5);
        }
        let all = outputs_kept(&times, &times, &[], 0.125);
        let verdict = FaultVerdict::of(&all, &cadence.report(100.0), &effects);
        // Back under 2″ at 53 s: 3 s after the fault, within 10 s.
        assert_eq!(effects[0].reconvergence_s, Some(3.0));
        assert!(verdict.pass, "{verdict:?}");
        let half = outputs_kept(&times, &times[..400], &[], 0.125);
        assert!(!FaultVerdict::of(&half, &cadence.report(100.0), &effects).pass);
        assert!(!FaultVerdict::of(&all, &cadence.report(102.0), &effects).pass);
        assert!(!FaultVerdict::of(&all, &cadence.report(100.0), &[]).pass);
    }

    #[test]
    fn angle_differences_wrap_to_plus_minus_180() {
        assert_abs_diff_eq!(wrap_degrees(359.0), -1.0, epsilon = 1e-12);
        assert_abs_diff_eq!(wrap_degrees(-181.0), 179.0, epsilon = 1e-12);
        assert_abs_diff_eq!(wrap_degrees(180.0), 180.0);
        assert_abs_diff_eq!(wrap_degrees(0.25), 0.25);
    }

    #[test]
    fn unwrapper_follows_the_counter_across_the_wrap() {
        let mut u = Unwrapper::new(4_294_000_000);
        assert_eq!(u.unwrap(4_294_900_000), 4_294_900_000);
        assert_eq!(u.unwrap(30_000), (1u64 << 32) + 30_000);
        assert_eq!(u.unwrap(4_294_967_000), 4_294_967_000);
        assert_eq!(u.unwrap(5), (1u64 << 32) + 5);
    }

    #[test]
    fn accumulator_rms_and_max() {
        let mut a = Accumulator::default();
        assert_eq!(a.rms(), None);
        a.add([3.0, -1.0, 0.0]);
        a.add([-4.0, 1.0, 0.0]);
        let rms = a.rms().unwrap_or_default();
        assert_abs_diff_eq!(rms[0], (12.5f64).sqrt());
        assert_abs_diff_eq!(rms[1], 1.0);
        assert_eq!(a.max(), Some([4.0, 1.0, 0.0]));
    }

    #[test]
    fn rotation_vector_is_accurate_for_tiny_angles() {
        let v = Vector3::new(1e-9, -2e-9, 3e-10);
        let q = UnitQuaternion::from_scaled_axis(v);
        assert_abs_diff_eq!((rotation_vector(&q) - v).norm(), 0.0, epsilon = 1e-22);
        let flipped = UnitQuaternion::new_unchecked(-q.into_inner());
        assert_abs_diff_eq!((rotation_vector(&flipped) - v).norm(), 0.0, epsilon = 1e-22);
    }
}
