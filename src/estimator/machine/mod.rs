//! The sans-IO estimator state machine (in the manner of quinn-proto): feed
//! it IMU samples and star-tracker measurements with [`Estimator::handle_imu`]
//! and [`Estimator::handle_star`], poll attitude outputs and calibration
//! results. It reads no clock and does no I/O; every time is a sensor time of
//! validity, so the same inputs always give bit-identical outputs.
//!
//! Pipeline (paper §3, DESIGN.md §4), per main interval [t_k, t_k+1]:
//! increments → two-pass filter (ĩ_k(τ) in G) → compensation (î_k(τ) in B,
//! with the current m̂, Ŝ^Δ and b̂, or the bias forecast during a maneuver) →
//! ODE45 of σ̇ = F^σ(σ, ω̂_k(τ)) from σ̂_k(0) = MRP(Λ̂_k), dense output at the
//! IMU points → estimate history and output filter (T_p) → outputs. R̂_k is
//! the quaternion of σ̂_k(T_o). Star-tracker measurements are compared with
//! the estimate at their own time of validity t_a and the Luenberger
//! correction is transported to the front (see [`crate::estimator::attitude::observer`]).
//!
//! When to fuse is decided by [`crate::estimator::attitude::fusion_gate`]; the gains come from the
//! single-axis covariance of [`crate::estimator::attitude::observer_gains`].
//!
//! Initial condition: from the first usable star-tracker measurement only
//! (paper: "formed by AS signals in the time moment t_0 only"). Until it
//! arrives the pipeline runs from a provisional identity attitude (no output
//! is emitted), so that the estimate at its — already past — t_a exists; the
//! whole provisional trajectory is then rotated so that the estimate at t_a
//! equals the measurement. Afterwards the observer alone corrects it.
//!
//! Observer uncertainty model (what makes the gains right): the single-axis
//! covariance of Farrenkopf's model, plus the residual calibration error M
//! (scale and misalignment, σ_c per rad: from the configuration before the
//! first calibration, from the calibration's own 1σ after it). Its part at
//! the rate of the last update is absorbed by b̂; the rest grows the attitude
//! variance with ∫(ω̂ − ω_ref) (large after a maneuver, so the first update
//! after it has K_θ ≈ 1) and the bias variance with |ω̂ − ω_ref|² at updates.
//!
//! Maneuvers (|ω̂| ≥ 1 deg/s): star-tracker corrections are refused, b̂
//! follows the straight-line forecast fitted to the last 20 s of
//! astro-corrected estimates ([`crate::estimator::imu::bias_forecast`]), the attitude is
//! propagated inertially.
//!
//! Calibration (paper §4, [`crate::estimator::calibration`]): rate pairs from the IMU
//! (compensated with a bias frozen during the last quiet astro-corrected
//! interval) and from the star tracker are accumulated; every
//! `calibration.attempt_interval_s` they are solved, and an accepted result is
//! applied to the compensation (and b̂ re-referenced to it), emitted through
//! [`Estimator::poll_calibration`], and accumulation starts afresh.
//!
//! IMU gaps (a missing sample is never integrated as zero rate):
//! - up to `imu.max_bridged_gap_samples` missing samples are bridged with the
//!   increments of the last fitted rate and acceleration (the two-pass
//!   filter's latest window), counted, and every output whose filter windows
//!   touch a bridged sample carries `IMU_GAP | OUTPUT_EXTRAPOLATED`; the
//!   attitude error this costs is ≈ ½ε·(gap)², micro-arcseconds for 4 samples;
//! - a longer gap, a time of validity inconsistent with the sequence number,
//!   or a failed/saturated sample run beyond the bridge, breaks the attitude
//!   chain: the pipeline restarts, the mode is `Degraded` and no output is
//!   produced until the attitude is re-initialised from the next usable
//!   star-tracker measurement (the bias estimate and its covariance are kept:
//!   the bias does not change because samples were lost).
//!
//! Output delay: the output for the IMU point s (a multiple of D = T_p/T_q)
//! needs the output filter's point s + D − 1, which lies in the interval
//! ending at s + D, which needs the IMU sample s + D + n (n = 4: the window
//! half-width). The fixed delay is therefore (D + n)·T_q = 20/128 s =
//! 156.25 ms with the defaults ([`Estimator::output_delay`]); the output's
//! time of validity is the time the estimate is *of*.
//!
//! No heap allocation per sample: every buffer is allocated in `new`.

use crate::estimator::attitude::estimate_history::{EstimateHistory, HistoryPoint};
use crate::estimator::attitude::fusion_gate::{
    mode, ManeuverDetector, ManeuverEdge, ModeInputs, StarChecks, StarRejection,
};
use crate::estimator::attitude::mrp_kinematics::mrp_rate;
use crate::estimator::attitude::observer::{
    corrected_front, correction, inertial_rotation, Correction,
};
use crate::estimator::attitude::observer_gains::{
    ObserverGains, SingleAxisCovariance, SingleAxisNoise, SteadyStateGains,
};
use crate::estimator::attitude::ode45::{self, Ode45Options};
use crate::estimator::attitude::rotation::{error_angle, mrp_from_quaternion, quaternion_from_mrp};
use crate::estimator::calibration::{
    CalibrationAccumulator, CalibrationThresholdsError, PairBuilderConfigError, RatePairBuilder,
};
use crate::estimator::config::{ConfigError, EstimatorConfig, GainSchedule};
use crate::estimator::imu::bias_forecast::{BiasForecastError, BiasForecaster, BiasLine};
use crate::estimator::imu::compensation::Compensation;
use crate::estimator::imu::two_pass_filter::{
    QuinticSegment, RawSegment, TwoPassFilter, TwoPassFilterError, MAX_HALF_WINDOW,
};
use crate::estimator::output::euler312::roll_yaw_pitch_orbital;
use crate::estimator::output::orbit::{CircularOrbit, OrbitError};
use crate::estimator::output::output_filter::{FilteredAttitude, OutputFilter, OutputFilterError};
use crate::estimator::types::{
    AttitudeOutput, Calibration, HealthFlags, ImuSample, ImuStatus, Mode, StarMeasurement,
};
use nalgebra::{UnitQuaternion, Vector3};
use thiserror::Error;

/// Sample times kept for the two-pass filter's segments (≥ 3n + bridge).
const TOV_RING: usize = 64;
/// Star-tracker measurements waiting for the IMU to catch up.
const PENDING_STARS: usize = 8;
/// Outputs waiting to be polled.
const OUTPUT_QUEUE: usize = 64;
/// Dense points per main interval, at most 2n.
const MAX_POINTS: usize = 2 * MAX_HALF_WINDOW;

/// Why the estimator could not be built.
#[derive(Debug, Error)]
pub enum EstimatorError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("two-pass filter: {0}")]
    Filter(#[from] TwoPassFilterError),
    #[error("output filter: {0}")]
    OutputFilter(#[from] OutputFilterError),
    #[error("bias forecast: {0}")]
    BiasForecast(#[from] BiasForecastError),
    #[error("orbit: {0}")]
    Orbit(#[from] OrbitError),
    #[error("calibration: {0}")]
    Calibration(#[from] CalibrationThresholdsError),
    #[error("calibration pairs: {0}")]
    PairBuilder(#[from] PairBuilderConfigError),
}

/// Counters of everything the core accepted, bridged, rejected or produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EstimatorStats {
    pub imu_samples: u64,
    /// Duplicate or out-of-order sequence numbers.
    pub imu_rejected_sequence: u64,
    /// Non-finite increment or time.
    pub imu_rejected_invalid: u64,
    /// Samples flagged failed or saturated by the IMU (treated as missing).
    pub imu_rejected_status: u64,
    pub imu_degraded_samples: u64,
    /// Samples missing from the sequence (including rejected ones).
    pub imu_missing_samples: u64,
    pub imu_gap_events: u64,
    pub imu_bridged_samples: u64,
    /// Times of validity inconsistent with the sequence number.
    pub imu_time_jumps: u64,
    /// Attitude chain broken (gap too long, time jump).
    pub imu_restarts: u64,
    pub star_received: u64,
    pub star_fused: u64,
    pub star_rejected_invalid: u64,
    pub star_rejected_few_stars: u64,
    pub star_rejected_non_finite: u64,
    pub star_rejected_stale: u64,
    /// Not fused because the body was maneuvering (astro-correction gated).
    pub star_gated_maneuver: u64,
    pub star_rejected_innovation: u64,
    pub star_rejected_overflow: u64,
    pub star_initialisations: u64,
    pub star_reinitialisations: u64,
    pub segments: u64,
    pub ode_steps: u64,
    pub ode_rejected_steps: u64,
    pub ode_evaluations: u64,
    pub ode_failures: u64,
    pub outputs: u64,
    /// Outputs overwritten because nobody polled them.
    pub outputs_dropped: u64,
    /// Rate pairs accumulated for the calibration.
    pub calibration_pairs: u64,
    /// Rate pairs refused (too slow, too fast, inconsistent).
    pub calibration_pairs_rejected: u64,
    pub calibrations_accepted: u64,
    /// Attempts to solve that were refused (too few pairs, ill-conditioned,
    /// too noisy).
    pub calibrations_rejected: u64,
}

impl EstimatorStats {
    /// All star-tracker measurements not fused, whatever the reason
    /// (`ADS_StRejected`).
    pub fn star_rejected_total(&self) -> u64 {
        self.star_rejected_invalid
            + self.star_rejected_few_stars
            + self.star_rejected_non_finite
            + self.star_rejected_stale
            + self.star_rejected_innovation
            + self.star_rejected_overflow
    }

    fn count_rejection(&mut self, reason: StarRejection) {
        let counter = match reason {
            StarRejection::Invalid => &mut self.star_rejected_invalid,
            StarRejection::TooFewStars => &mut self.star_rejected_few_stars,
            StarRejection::NonFinite => &mut self.star_rejected_non_finite,
            StarRejection::Stale => &mut self.star_rejected_stale,
            StarRejection::Maneuver => &mut self.star_gated_maneuver,
            StarRejection::Innovation => &mut self.star_rejected_innovation,
            StarRejection::Overflow => &mut self.star_rejected_overflow,
        };
        *counter += 1;
    }
}

/// The integration front: the estimate Λ̂_k at the window centre t_k.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Front {
    seq: u64,
    tov: f64,
    q_inertial_to_body: UnitQuaternion<f64>,
}

/// Where the IMU stream is.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ImuTrack {
    last_seq: Option<u64>,
    last_tov: f64,
    tov_ring: [f64; TOV_RING],
}

impl ImuTrack {
    fn tov(&self, seq: u64) -> f64 {
        self.tov_ring[(seq % TOV_RING as u64) as usize]
    }
}

/// Health conditions held until the next output reports them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct PendingHealth {
    star_rejected: bool,
    imu_degraded: bool,
    /// Outputs with centre sequence numbers in this range saw bridged samples.
    bridged_range: Option<(u64, u64)>,
    /// The next output follows a restart of the attitude chain.
    after_restart: bool,
}

/// A fixed-capacity FIFO of outputs.
#[derive(Debug, Clone)]
struct OutputQueue {
    items: [Option<AttitudeOutput>; OUTPUT_QUEUE],
    head: usize,
    len: usize,
}

impl OutputQueue {
    fn new() -> OutputQueue {
        OutputQueue {
            items: [None; OUTPUT_QUEUE],
            head: 0,
            len: 0,
        }
    }

    /// Push; returns true when the oldest output had to be dropped.
    fn push(&mut self, output: AttitudeOutput) -> bool {
        let dropped = self.len == OUTPUT_QUEUE;
        if dropped {
            self.head = (self.head + 1) % OUTPUT_QUEUE;
            self.len -= 1;
        }
        self.items[(self.head + self.len) % OUTPUT_QUEUE] = Some(output);
        self.len += 1;
        dropped
    }

    fn pop(&mut self) -> Option<AttitudeOutput> {
        if self.len == 0 {
            return None;
        }
        let item = self.items[self.head].take();
        self.head = (self.head + 1) % OUTPUT_QUEUE;
        self.len -= 1;
        item
    }
}

/// The off-line calibration's data collection (paper §4).
#[derive(Debug, Clone)]
struct CalibrationWork {
    pairs: RatePairBuilder,
    accumulator: CalibrationAccumulator,
    /// b̂ frozen during the last quiet interval, compensating the calibration
    /// increments (see `config::CalibrationConfig`).
    bias_g: Option<Vector3<f64>>,
    quiet_since: Option<f64>,
    next_attempt: f64,
    count: u32,
}

/// The estimator core.
#[derive(Debug, Clone)]
pub struct Estimator {
    config: EstimatorConfig,
    checks: StarChecks,
    noise: SingleAxisNoise,
    steady: SteadyStateGains,
    ode_options: Ode45Options,
    imu_period: f64,
    main_period: f64,
    half: u64,
    segment_samples: u64,
    output_decimation: u64,

    filter: TwoPassFilter,
    output_filter: OutputFilter,
    history: EstimateHistory,
    forecaster: BiasForecaster,
    orbit: CircularOrbit,
    maneuver: ManeuverDetector,

    imu: ImuTrack,
    /// The integration front; before initialisation it carries a
    /// provisional attitude (identity at the first interval).
    front: Option<Front>,
    /// The attitude has been initialised from the star tracker.
    initialised: bool,
    lost: bool,
    compensation: Compensation,
    covariance: Option<SingleAxisCovariance>,
    /// ω̂ at the last update (the rate whose calibration error the bias
    /// estimate has absorbed) and ∫(ω̂ − ω_ref)dτ since then.
    omega_at_update: Vector3<f64>,
    turned_since_update: Vector3<f64>,
    forecast: Option<BiasLine>,
    pending: [Option<StarMeasurement>; PENDING_STARS],
    last_used_star_tov: Option<f64>,
    last_fused_star_tov: Option<f64>,
    consecutive_rejections: u32,
    calibration: Option<Calibration>,
    /// σ_c: 1σ of the residual scale/misalignment error per rad turned.
    calibration_error_sigma: f64,
    calibration_work: CalibrationWork,
    health: PendingHealth,
    outputs: OutputQueue,
    calibration_out: Option<Calibration>,
    stats: EstimatorStats,
}

/// Dense output of one main interval: the MRP at τ_j = j·T_q, j = 0..=2n.
type IntervalPoints = [Vector3<f64>; MAX_POINTS + 1];

impl Estimator {
    pub fn new(config: EstimatorConfig) -> Result<Estimator, EstimatorError> {
        config.validate()?;
        let half = config.half_window();
        let imu_period = config.imu_period();
        let noise = SingleAxisNoise {
            star_tracker_sigma: config.star_tracker_sigma(),
            angle_random_walk: config.angle_random_walk(),
            rate_random_walk: config.rate_random_walk(),
        };
        let orbit = CircularOrbit::new(
            config.orbit.altitude_km * 1e3,
            config.orbit.inclination_deg.to_radians(),
            config.orbit.raan_deg.to_radians(),
            config.orbit.arg_latitude_deg.to_radians(),
            config.orbit.epoch_s,
        )?;
        Ok(Estimator {
            checks: StarChecks::from_config(&config),
            steady: SteadyStateGains::new(&noise, config.star_tracker.period_s),
            noise,
            ode_options: config.ode_options(),
            imu_period,
            main_period: config.main_period(),
            half: half as u64,
            segment_samples: 2 * half as u64,
            output_decimation: config.filter.output_period_samples as u64,
            filter: TwoPassFilter::new(half, imu_period)?,
            output_filter: OutputFilter::new(config.filter.output_period_samples as usize)?,
            history: EstimateHistory::new(),
            forecaster: BiasForecaster::new(
                config.gating.bias_forecast_window_s,
                config.main_period(),
            )?,
            orbit,
            maneuver: ManeuverDetector::new(config.maneuver_rate()),
            imu: ImuTrack {
                last_seq: None,
                last_tov: f64::NAN,
                tov_ring: [f64::NAN; TOV_RING],
            },
            front: None,
            initialised: false,
            lost: false,
            compensation: Compensation::identity(config.compensation.scale_model),
            covariance: None,
            omega_at_update: Vector3::zeros(),
            turned_since_update: Vector3::zeros(),
            forecast: None,
            pending: [None; PENDING_STARS],
            last_used_star_tov: None,
            last_fused_star_tov: None,
            consecutive_rejections: 0,
            calibration: None,
            calibration_error_sigma: config.turn_error_sigma(false),
            calibration_work: CalibrationWork {
                pairs: RatePairBuilder::new(config.pair_builder_config())?,
                accumulator: CalibrationAccumulator::new(config.calibration_thresholds())?,
                bias_g: None,
                quiet_since: None,
                next_attempt: f64::NEG_INFINITY,
                count: 0,
            },
            health: PendingHealth::default(),
            outputs: OutputQueue::new(),
            calibration_out: None,
            stats: EstimatorStats::default(),
            config,
        })
    }

    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    pub fn stats(&self) -> &EstimatorStats {
        &self.stats
    }

    /// The fixed delay between the newest IMU sample needed for an output and
    /// that output's time of validity, (D + n)·T_q (s).
    pub fn output_delay(&self) -> f64 {
        (self.output_decimation + self.half) as f64 * self.imu_period
    }

    /// The current estimator mode.
    pub fn mode(&self) -> Mode {
        mode(&ModeInputs {
            initialised: self.initialised && self.front.is_some(),
            lost: self.lost,
            maneuvering: self.maneuver.is_maneuvering(),
            star_age: self.star_age(),
            star_timeout: self.config.star_tracker.timeout_s,
        })
    }

    /// The compensation in use (m̂, Ŝ^Δ, b̂).
    pub fn compensation(&self) -> &Compensation {
        &self.compensation
    }

    /// The attitude at the integration front (time, Λ̂), if initialised.
    pub fn front_attitude(&self) -> Option<(f64, UnitQuaternion<f64>)> {
        self.front
            .filter(|_| self.initialised)
            .map(|f| (f.tov, f.q_inertial_to_body))
    }

    /// Per-axis σ of the attitude and bias from the observer covariance.
    pub fn uncertainty(&self) -> Option<(f64, f64)> {
        self.covariance
            .map(|c| (c.attitude_sigma(), c.bias_sigma()))
    }

    /// The Farrenkopf steady state for the configured sensors.
    pub fn steady_state(&self) -> &SteadyStateGains {
        &self.steady
    }

    pub fn poll_output(&mut self) -> Option<AttitudeOutput> {
        self.outputs.pop()
    }

    pub fn poll_calibration(&mut self) -> Option<Calibration> {
        self.calibration_out.take()
    }

    /// Use a calibration from outside (configured, or from an earlier run):
    /// m̂ and Ŝ^Δ apply to every interval integrated from now on; its
    /// uncertainty is taken from `compensation.*_calibrated` in the config.
    pub fn apply_calibration(&mut self, calibration: Calibration) {
        let sigma = self.config.turn_error_sigma(true);
        self.apply_calibration_with_sigma(calibration, sigma);
    }

    /// `sigma`: 1σ of the residual scale/misalignment error it leaves.
    ///
    /// The observer's b̂ had absorbed the old calibration error at the rate
    /// of the last update, b̂ ≈ ω_m − (1 + m̂_old)Ŝ_old ω; with the new one it
    /// should be ω_m − (1 + m̂)Ŝ ω, so it is re-referenced by
    /// [(1 + m̂_old)Ŝ_old − (1 + m̂)Ŝ]·ω_ref at once instead of being
    /// re-learned over the next minute. The bias covariance is left as it is:
    /// it already carries the observer's tracking uncertainty of the apparent
    /// bias (the calibration-error jumps of `rebase_calibration_error`), which
    /// is what the re-referenced estimate is uncertain by.
    fn apply_calibration_with_sigma(&mut self, calibration: Calibration, sigma: f64) {
        let old_forward =
            self.compensation.s_delta_g_from_a * (1.0 + self.compensation.scale_error);
        let new_s_delta =
            Compensation::misalignment_matrix(&Vector3::from(calibration.misalignment));
        let new_forward = new_s_delta * (1.0 + calibration.scale_error);
        self.compensation.bias_g += (old_forward - new_forward) * self.omega_at_update;
        self.compensation.scale_error = calibration.scale_error;
        self.compensation.s_delta_g_from_a = new_s_delta;
        self.calibration = Some(calibration);
        self.calibration_error_sigma = sigma;
    }

    // ------------------------------------------------------------------
    // IMU input
    // ------------------------------------------------------------------

    pub fn handle_imu(&mut self, sample: ImuSample) {
        self.stats.imu_samples += 1;
        if !sample.tov.is_finite() || !sample.dtheta_g.iter().all(|v| v.is_finite()) {
            self.stats.imu_rejected_invalid += 1;
            return;
        }
        if let Some(last) = self.imu.last_seq {
            if sample.seq <= last {
                self.stats.imu_rejected_sequence += 1;
                return;
            }
        }
        match sample.status {
            ImuStatus::Failed | ImuStatus::Saturated => {
                // Treated as missing: the next good sample sees the gap.
                self.stats.imu_rejected_status += 1;
                return;
            }
            ImuStatus::Degraded => {
                self.stats.imu_degraded_samples += 1;
                self.health.imu_degraded = true;
            }
            ImuStatus::Ok => {}
        }
        if let Some(last) = self.imu.last_seq {
            let expected = self.imu.last_tov + (sample.seq - last) as f64 * self.imu_period;
            if (sample.tov - expected).abs() > self.config.imu.time_tolerance_s {
                self.stats.imu_time_jumps += 1;
                self.restart_chain();
            } else if sample.seq > last + 1 {
                self.handle_gap(last, sample.seq);
            }
        }
        self.feed(sample.seq, sample.tov, sample.dtheta_g);
    }

    /// Missing samples between `last` and `next`.
    fn handle_gap(&mut self, last: u64, next: u64) {
        let missing = next - last - 1;
        self.stats.imu_missing_samples += missing;
        self.stats.imu_gap_events += 1;
        let fit = self.filter.latest_fit();
        match fit {
            Some((centre, fit)) if missing <= self.config.imu.max_bridged_gap_samples as u64 => {
                let t_centre = self.imu.tov(centre);
                for seq in last + 1..next {
                    let tov = self.imu.last_tov + self.imu_period;
                    // ∫ over (tov − T_q, tov] of ω_c + ε_c (t − t_c).
                    let t_mid = tov - 0.5 * self.imu_period - t_centre;
                    let increment = (fit.rate + fit.accel * t_mid) * self.imu_period;
                    self.stats.imu_bridged_samples += 1;
                    self.feed(seq, tov, increment);
                }
                self.mark_bridged(last + 1, next - 1);
            }
            _ => self.restart_chain(),
        }
    }

    /// Outputs whose windows (two-pass: ±3n, output filter: ±D) touch the
    /// bridged samples carry the gap flags.
    fn mark_bridged(&mut self, first: u64, last: u64) {
        let reach = 3 * self.half + self.output_decimation;
        let from = first.saturating_sub(reach);
        let until = last + reach;
        self.health.bridged_range = Some(match self.health.bridged_range {
            Some((a, b)) => (a.min(from), b.max(until)),
            None => (from, until),
        });
    }

    /// Break the attitude chain: everything downstream of the IMU restarts.
    fn restart_chain(&mut self) {
        self.filter.reset();
        self.output_filter.reset();
        self.history.clear();
        self.maneuver.reset();
        self.forecast = None;
        self.imu.last_seq = None;
        self.calibration_work.pairs.reset();
        self.front = None;
        if self.initialised {
            self.initialised = false;
            self.lost = true;
            self.stats.imu_restarts += 1;
            self.health.after_restart = true;
        }
    }

    fn feed(&mut self, seq: u64, tov: f64, dtheta_g: Vector3<f64>) {
        self.feed_calibration_imu(tov, &dtheta_g);
        self.imu.tov_ring[(seq % TOV_RING as u64) as usize] = tov;
        self.imu.last_seq = Some(seq);
        self.imu.last_tov = tov;
        match self.filter.push(seq, dtheta_g) {
            Ok(Some(segment)) => self.process_segment(&segment),
            Ok(None) => {}
            Err(_) => {
                // Contiguity is guaranteed above; a failure here means the
                // chain must restart rather than integrate a hole.
                self.restart_chain();
            }
        }
    }

    // ------------------------------------------------------------------
    // One main interval
    // ------------------------------------------------------------------

    fn process_segment(&mut self, segment: &RawSegment) {
        self.stats.segments += 1;
        let start_seq = segment.start_seq;
        let end_seq = start_seq + self.segment_samples;
        let t_start = self.imu.tov(start_seq);
        let t_end = self.imu.tov(end_seq);
        if self.maneuver.is_maneuvering() {
            if let Some(line) = self.forecast {
                self.compensation.bias_g = line.at(t_start);
            }
        }
        let compensated = self.compensation.apply(&segment.spline);

        let front = match self.front {
            Some(front) if front.seq == start_seq => front,
            Some(_) => {
                self.restart_chain();
                return;
            }
            None => {
                // A provisional attitude, so that the history exists when the
                // first star-tracker measurement arrives (usually after the
                // interval that contains its time of validity).
                self.history.clear();
                Front {
                    seq: start_seq,
                    tov: t_start,
                    q_inertial_to_body: UnitQuaternion::identity(),
                }
            }
        };
        let Some(points) = self.integrate_interval(&front.q_inertial_to_body, &compensated) else {
            self.stats.ode_failures += 1;
            self.restart_chain();
            return;
        };
        let first_point = if self.history.is_empty() { 0 } else { 1 };
        for j in first_point..=self.segment_samples {
            let seq = start_seq + j;
            let tau = j as f64 * self.imu_period;
            let point = HistoryPoint {
                time: self.imu.tov(seq),
                q_inertial_to_body: quaternion_from_mrp(&points[j as usize]),
                omega_body: compensated.rate(tau),
            };
            self.history.push(point);
            if !self.initialised {
                continue;
            }
            if let Some(filtered) = self.output_filter.push(
                seq,
                point.time,
                &point.q_inertial_to_body,
                &point.omega_body,
            ) {
                self.emit(&filtered);
            }
        }
        let q_end = quaternion_from_mrp(&points[self.segment_samples as usize]);
        self.front = Some(Front {
            seq: end_seq,
            tov: t_end,
            q_inertial_to_body: q_end,
        });
        self.propagate_covariance(&compensated);
        let omega_end = compensated.rate(self.main_period);
        self.update_maneuver_state(t_end, &omega_end);
        self.process_pending_stars(t_end);
        self.update_calibration(t_end, &omega_end);
    }

    /// ODE45 on [0, T_o] from σ̂_k(0) = MRP(Λ̂_k); the MRP at every IMU point.
    fn integrate_interval(
        &mut self,
        q_start: &UnitQuaternion<f64>,
        compensated: &QuinticSegment,
    ) -> Option<IntervalPoints> {
        let n_points = self.segment_samples as usize;
        let imu_period = self.imu_period;
        let mut points: IntervalPoints = [Vector3::zeros(); MAX_POINTS + 1];
        points[0] = mrp_from_quaternion(q_start);
        let mut next = 1usize;
        let rhs = |tau: f64, sigma: &Vector3<f64>| mrp_rate(sigma, &compensated.rate(tau));
        let result = ode45::integrate(
            rhs,
            0.0,
            points[0],
            self.main_period,
            &self.ode_options,
            |step| {
                // Interior points from the continuous extension; the end point
                // is the step's own solution (set below).
                while next < n_points
                    && next as f64 * imu_period <= step.t_end() + 1e-12 * imu_period
                {
                    points[next] = step.eval(next as f64 * imu_period);
                    next += 1;
                }
            },
        );
        match result {
            Ok((sigma_end, stats)) => {
                self.stats.ode_steps += stats.accepted as u64;
                self.stats.ode_rejected_steps += stats.rejected as u64;
                self.stats.ode_evaluations += stats.evaluations as u64;
                points[n_points] = sigma_end;
                Some(points)
            }
            Err(_) => None,
        }
    }

    /// P ← ΦPΦᵀ + Q over T_o, plus the systematic calibration-error
    /// variance. The residual scale/misalignment error M (σ_c per axis) makes
    /// the compensated rate wrong by Mω̂; the part Mω_ref at the rate of the
    /// last update has been absorbed by the bias estimate, so the attitude
    /// error grows as M∫(ω̂ − ω_ref)dτ: with A that angle, each interval adds
    /// σ_c²((A + δ)² − A²) to the attitude variance. Constant-rate scanning
    /// adds nothing; a maneuver adds (σ_c·angle)².
    fn propagate_covariance(&mut self, compensated: &QuinticSegment) {
        let sigma_c = self.calibration_error_sigma;
        let before = self.turned_since_update.norm();
        self.turned_since_update +=
            compensated.value(self.main_period) - self.omega_at_update * self.main_period;
        let after = self.turned_since_update.norm();
        let extra = sigma_c * sigma_c * (after * after - before * before);
        if let Some(cov) = self.covariance.as_mut() {
            cov.propagate(self.main_period, &self.noise, extra);
        }
    }

    /// At an update: the apparent bias has moved by M(ω̂ − ω_ref) since the
    /// last one (variance σ_c²|ω̂ − ω_ref|²); the new rate becomes the reference.
    fn rebase_calibration_error(&mut self, omega_body: &Vector3<f64>) {
        let sigma_c = self.calibration_error_sigma;
        let jump = (omega_body - self.omega_at_update).norm_squared() * sigma_c * sigma_c;
        if let Some(cov) = self.covariance.as_mut() {
            cov.add_bias_variance(jump);
        }
        self.omega_at_update = *omega_body;
        self.turned_since_update = Vector3::zeros();
    }

    fn update_maneuver_state(&mut self, t_end: f64, omega_end: &Vector3<f64>) {
        match self.maneuver.update(omega_end) {
            Some(ManeuverEdge::Started) => self.forecast = self.forecaster.fit(),
            Some(ManeuverEdge::Ended) => self.forecast = None,
            None => {}
        }
        if !self.maneuver.is_maneuvering() && self.mode() == Mode::AstroCorrected {
            // Times increase by construction; a failed push only loses one
            // forecast sample.
            let _ = self.forecaster.push(t_end, self.compensation.bias_g);
        }
    }

    // ------------------------------------------------------------------
    // Star tracker input
    // ------------------------------------------------------------------

    pub fn handle_star(&mut self, measurement: StarMeasurement) {
        self.stats.star_received += 1;
        let newest = self.imu.last_seq.map(|_| self.imu.last_tov);
        if let Err(reason) = self
            .checks
            .precheck(&measurement, newest, self.last_used_star_tov)
        {
            self.reject_star(reason);
            return;
        }
        self.feed_calibration_star(&measurement);
        match self.front {
            Some(front) if measurement.tov <= front.tov => self.fuse_star(&measurement),
            _ => self.enqueue_star(measurement),
        }
    }

    fn reject_star(&mut self, reason: StarRejection) {
        self.stats.count_rejection(reason);
        if reason != StarRejection::Maneuver {
            self.health.star_rejected = true;
        }
    }

    fn enqueue_star(&mut self, measurement: StarMeasurement) {
        if let Some(slot) = self.pending.iter_mut().find(|s| s.is_none()) {
            *slot = Some(measurement);
            return;
        }
        // Full: drop the oldest.
        let oldest = self
            .pending
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.map(|m| (i, m.tov)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i);
        if let Some(i) = oldest {
            self.pending[i] = Some(measurement);
            self.reject_star(StarRejection::Overflow);
        }
    }

    /// Fuse, in time order, the pending measurements the front has reached.
    fn process_pending_stars(&mut self, t_front: f64) {
        loop {
            let next = self
                .pending
                .iter()
                .enumerate()
                .filter_map(|(i, s)| s.filter(|m| m.tov <= t_front).map(|m| (i, m.tov)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(i, _)| i);
            let Some(i) = next else { break };
            if let Some(measurement) = self.pending[i].take() {
                self.fuse_star(&measurement);
            }
        }
    }

    /// Compare with the estimate at t_a and correct (the observer).
    fn fuse_star(&mut self, measurement: &StarMeasurement) {
        let (Some(front), Some(at)) = (self.front, self.history.at(measurement.tov)) else {
            self.reject_star(StarRejection::Stale);
            return;
        };
        if self
            .last_used_star_tov
            .is_some_and(|t| measurement.tov <= t)
        {
            self.reject_star(StarRejection::Stale);
            return;
        }
        if !self.initialised {
            self.initialise_from(measurement, &at, &front);
            return;
        }
        if let Err(reason) = self.checks.rate_check(&at.omega_body) {
            self.reject_star(reason);
            return;
        }
        let Some(covariance) = self.covariance else {
            return;
        };
        let sigma_n = self.noise.star_tracker_sigma;
        let angle = error_angle(&measurement.q_inertial_to_sensor, &at.q_inertial_to_body);
        if let Err(reason) = self
            .checks
            .innovation_check(angle, covariance.innovation_sigma(sigma_n))
        {
            self.reject_star(reason);
            self.consecutive_rejections += 1;
            if self.consecutive_rejections >= self.config.star_tracker.reinitialise_after_rejections
            {
                self.reinitialise_from(measurement, &at, &front);
            }
            return;
        }
        self.rebase_calibration_error(&at.omega_body);
        let gains = self.fusion_gains();
        let c = correction(
            &measurement.q_inertial_to_sensor,
            &at.q_inertial_to_body,
            &gains,
        );
        self.apply_correction(&c, measurement.tov, &at, &front);
        self.consecutive_rejections = 0;
        self.stats.star_fused += 1;
    }

    /// Gains per the configured schedule; the covariance is updated either way.
    fn fusion_gains(&mut self) -> ObserverGains {
        let sigma_n = self.noise.star_tracker_sigma;
        let kalman = match self.covariance.as_mut() {
            Some(cov) => cov.update(sigma_n),
            None => self.steady.observer_gains(),
        };
        match self.config.observer.gain_schedule {
            GainSchedule::Covariance => kalman,
            GainSchedule::SteadyState => self.steady.observer_gains(),
        }
    }

    fn apply_correction(&mut self, c: &Correction, t_a: f64, at: &HistoryPoint, front: &Front) {
        let q_front = corrected_front(
            &front.q_inertial_to_body,
            &at.q_inertial_to_body,
            c,
            front.tov - t_a,
        );
        self.history
            .rotate_inertial(&inertial_rotation(&at.q_inertial_to_body, c));
        self.compensation.bias_g += self.compensation.bias_change_g(&c.rate_excess_body);
        self.front = Some(Front {
            q_inertial_to_body: q_front,
            ..*front
        });
        self.last_used_star_tov = Some(t_a);
        self.last_fused_star_tov = Some(t_a);
    }

    /// The estimate, not the tracker, is presumed wrong after repeated gate
    /// failures: take the measurement's attitude (g1 = 1), keep the bias.
    fn reinitialise_from(
        &mut self,
        measurement: &StarMeasurement,
        at: &HistoryPoint,
        front: &Front,
    ) {
        let c = correction(
            &measurement.q_inertial_to_sensor,
            &at.q_inertial_to_body,
            &ObserverGains { g1: 1.0, g2: 0.0 },
        );
        self.apply_correction(&c, measurement.tov, at, front);
        self.rebase_calibration_error(&at.omega_body);
        if let Some(cov) = self.covariance.as_mut() {
            cov.reset_attitude(self.noise.star_tracker_sigma);
        }
        self.consecutive_rejections = 0;
        self.stats.star_reinitialisations += 1;
    }

    /// Initial condition (paper: "formed by AS signals in the time moment t_0
    /// only"): the provisional trajectory is rotated, as a whole, so that the
    /// estimate at t_a equals the measurement; the bias estimate (kept across
    /// a restart) stays.
    fn initialise_from(&mut self, measurement: &StarMeasurement, at: &HistoryPoint, front: &Front) {
        let c = correction(
            &measurement.q_inertial_to_sensor,
            &at.q_inertial_to_body,
            &ObserverGains { g1: 1.0, g2: 0.0 },
        );
        self.apply_correction(&c, measurement.tov, at, front);
        let sigma_n = self.noise.star_tracker_sigma;
        match self.covariance.as_mut() {
            Some(cov) => cov.reset_attitude(sigma_n),
            None => {
                self.covariance = Some(SingleAxisCovariance::new(
                    sigma_n,
                    self.config.initial_bias_sigma(),
                ))
            }
        }
        self.omega_at_update = at.omega_body;
        self.turned_since_update = Vector3::zeros();
        self.consecutive_rejections = 0;
        self.output_filter.reset();
        self.initialised = true;
        self.lost = false;
        self.stats.star_initialisations += 1;
    }

    fn star_age(&self) -> Option<f64> {
        let front = self.front?;
        self.last_fused_star_tov.map(|t| front.tov - t)
    }

    // ------------------------------------------------------------------
    // Calibration (paper §4)
    // ------------------------------------------------------------------

    fn feed_calibration_imu(&mut self, tov: f64, dtheta_g: &Vector3<f64>) {
        if !self.config.calibration.enabled {
            return;
        }
        let Some(bias_g) = self.calibration_work.bias_g else {
            return;
        };
        let compensated = dtheta_g - bias_g * self.imu_period;
        if let Some(pair) = self.calibration_work.pairs.push_imu(tov, &compensated) {
            self.add_calibration_pair(&pair);
        }
    }

    fn feed_calibration_star(&mut self, measurement: &StarMeasurement) {
        if !self.config.calibration.enabled || self.calibration_work.bias_g.is_none() {
            return;
        }
        if let Some(pair) = self
            .calibration_work
            .pairs
            .push_star(measurement.tov, &measurement.q_inertial_to_sensor)
        {
            self.add_calibration_pair(&pair);
        }
    }

    fn add_calibration_pair(&mut self, pair: &crate::estimator::calibration::RatePair) {
        match self.calibration_work.accumulator.add(pair) {
            Ok(()) => self.stats.calibration_pairs += 1,
            Err(_) => self.stats.calibration_pairs_rejected += 1,
        }
    }

    /// Freeze the bias during quiet astro-corrected intervals; attempt a
    /// solution now and then.
    fn update_calibration(&mut self, t_end: f64, omega_end: &Vector3<f64>) {
        if !self.config.calibration.enabled {
            return;
        }
        let c = &self.config.calibration;
        let quiet = omega_end.norm() < c.quiet_rate_deg_per_s.to_radians()
            && self.mode() == Mode::AstroCorrected;
        let work = &mut self.calibration_work;
        if quiet {
            let since = *work.quiet_since.get_or_insert(t_end);
            if t_end - since >= c.quiet_time_s {
                // A new frozen bias starts new baselines (no informative
                // pair is lost: the body is quiet).
                if work.bias_g != Some(self.compensation.bias_g) {
                    work.bias_g = Some(self.compensation.bias_g);
                    work.pairs.reset();
                }
            }
        } else {
            work.quiet_since = None;
        }
        if t_end < work.next_attempt || work.accumulator.pair_count() < c.min_pairs as u64 {
            return;
        }
        work.next_attempt = t_end + c.attempt_interval_s;
        match work.accumulator.solve() {
            Ok(estimate) => {
                work.count += 1;
                work.accumulator.clear();
                let calibration = estimate.to_calibration(t_end, work.count);
                // Its own 1σ, with a margin for what the scatter of the pairs
                // cannot show.
                let sigma = self.config.compensation.calibrated_sigma_factor
                    * (estimate.scale_error_std.powi(2) + estimate.misalignment_std.norm_squared())
                        .sqrt();
                self.stats.calibrations_accepted += 1;
                self.apply_calibration_with_sigma(calibration, sigma);
                self.calibration_out = Some(calibration);
            }
            Err(_) => self.stats.calibrations_rejected += 1,
        }
    }

    // ------------------------------------------------------------------
    // Outputs
    // ------------------------------------------------------------------

    fn emit(&mut self, filtered: &FilteredAttitude) {
        let output = AttitudeOutput {
            tov: filtered.tov,
            q_inertial_to_body: filtered.q_inertial_to_body,
            omega_body: filtered.omega_body,
            bias_g: self.compensation.bias_g,
            roll_yaw_pitch_orbital: roll_yaw_pitch_orbital(
                &self.orbit.q_inertial_to_orbital(filtered.tov),
                &filtered.q_inertial_to_body,
            )
            .to_array(),
            mode: self.mode(),
            health: self.take_health(filtered.seq),
        };
        self.stats.outputs += 1;
        if self.outputs.push(output) {
            self.stats.outputs_dropped += 1;
        }
    }

    fn take_health(&mut self, centre_seq: u64) -> HealthFlags {
        let mut flags = HealthFlags::default();
        let bridged = self
            .health
            .bridged_range
            .is_some_and(|(a, b)| (a..=b).contains(&centre_seq));
        if self
            .health
            .bridged_range
            .is_some_and(|(_, b)| centre_seq > b)
        {
            self.health.bridged_range = None;
        }
        flags.set(HealthFlags::IMU_GAP, bridged || self.health.after_restart);
        flags.set(HealthFlags::OUTPUT_EXTRAPOLATED, bridged);
        let stale = self
            .star_age()
            .is_none_or(|age| age > self.config.star_tracker.timeout_s);
        flags.set(HealthFlags::ST_STALE, stale);
        flags.set(HealthFlags::ST_REJECTED, self.health.star_rejected);
        flags.set(HealthFlags::MANEUVER_GATING, self.maneuver.is_maneuvering());
        flags.set(HealthFlags::CALIBRATION_INVALID, self.calibration.is_none());
        flags.set(HealthFlags::IMU_DEGRADED, self.health.imu_degraded);
        self.health.star_rejected = false;
        self.health.imu_degraded = false;
        self.health.after_restart = false;
        flags
    }
}
