//! The sans-IO estimator state machine (in the manner of quinn-proto): feed
//! it IMU samples and star-tracker measurements with [`Estimator::handle_imu`]
//! and [`Estimator::handle_star`], poll attitude outputs and calibration
//! results. It reads no clock and does no I/O; every time is a sensor time of
//! validity, so the same inputs always give bit-identical outputs.
//!
//! Pipeline (paper §3; the paper map in [`crate::estimator`]), per main interval [t_k, t_k+1]:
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
//! astro-corrected estimates ([`crate::estimator::imu::bias_forecast`]; an
//! IMU outage or a star dropout before it does not count toward the 20 s),
//! the attitude is propagated inertially.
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
//!
//! Files, one question each: `imu_input.rs` (IMU checks, gaps, restart),
//! `interval.rs` (one main interval: compensation, ODE45, covariance
//! propagation, maneuver gating), `star_fusion.rs` (star-tracker checks,
//! pending queue, observer update, (re)initialisation),
//! `calibration_driver.rs` (paper §4 data collection and application),
//! `health.rs` (chain state, mode, health flags), `stats.rs` (counters),
//! `output.rs` (output queue and `poll_*`).
mod attitude_blend;
mod calibration_driver;
mod calibration_filter_driver;
mod health;
mod imu_input;
mod interval;
mod output;
mod star_fusion;
mod stats;
#[cfg(test)]
mod tests;

pub use health::ChainState;
pub use stats::EstimatorStats;

use crate::estimator::attitude::estimate_history::EstimateHistory;
use crate::estimator::attitude::fusion_gate::{ManeuverDetector, StarChecks};
use crate::estimator::attitude::mounting_correction::MountingCorrections;
use crate::estimator::attitude::observer_error_covariance::RampLag;
use crate::estimator::attitude::observer_gains::{SingleAxisNoise, SteadyStateGains};
use crate::estimator::calibration::augmented_filter::CalibrationFilter;
use crate::estimator::calibration::filter_input::FilterInput;
use crate::estimator::calibration::{
    CalibrationAccumulator, CalibrationThresholdsError, PairBuilderConfigError, RatePairBuilder,
};
use crate::estimator::config::{CalibrationMethod, ConfigError, EstimatorConfig, EstimatorKind};
use crate::estimator::imu::bias_forecast::{BiasForecastError, BiasForecaster, BiasLine};
use crate::estimator::imu::compensation::Compensation;
use crate::estimator::imu::two_pass_filter::{TwoPassFilter, TwoPassFilterError};
use crate::estimator::mekf::Mekf;
use crate::estimator::output::orbit::{CircularOrbit, OrbitError};
use crate::estimator::output::output_covariance::OutputCovariance;
use crate::estimator::output::output_filter::{OutputFilter, OutputFilterError};
use crate::estimator::output::output_predictor::OutputPredictor;
use calibration_driver::CalibrationDriver;
use calibration_filter_driver::FilterDriver;
use imu_input::ImuInput;
use interval::Chain;
use nalgebra::{UnitQuaternion, Vector3};
use output::{OutputQueue, OutputStage};
use star_fusion::{Observer, StarInput, PENDING_STARS};
use thiserror::Error;

/// Why the estimator could not be built.
#[derive(Debug, Error)]
pub enum EstimatorError {
    /// A configuration value out of its range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The two-pass filter refused its window.
    #[error("two-pass filter: {0}")]
    Filter(#[from] TwoPassFilterError),
    /// The output filter refused its decimation.
    #[error("output filter: {0}")]
    OutputFilter(#[from] OutputFilterError),
    /// The bias forecaster refused its window.
    #[error("bias forecast: {0}")]
    BiasForecast(#[from] BiasForecastError),
    /// The orbit is not a valid circular orbit.
    #[error("orbit: {0}")]
    Orbit(#[from] OrbitError),
    /// Calibration acceptance thresholds out of range.
    #[error("calibration: {0}")]
    Calibration(#[from] CalibrationThresholdsError),
    /// Calibration pair-builder settings out of range.
    #[error("calibration pairs: {0}")]
    PairBuilder(#[from] PairBuilderConfigError),
}

/// The time grid, derived once from the configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Grid {
    /// T_q (s).
    imu_period: f64,
    /// T_o (s).
    main_period: f64,
    /// n: half a filter window, in samples.
    half: u64,
    /// 2n: IMU samples per main interval.
    segment_samples: u64,
    /// D = T_p/T_q.
    output_decimation: u64,
}

/// Maneuver gating (paper §3): the detector and the bias forecast.
#[derive(Debug, Clone)]
struct Gating {
    detector: ManeuverDetector,
    forecaster: BiasForecaster,
    /// The straight line b̂ follows while maneuvering.
    forecast: Option<BiasLine>,
    /// Variance per axis of its slope's error (rad²/s⁴), charged to the
    /// error covariances while it is followed.
    forecast_slope_variance: Vector3<f64>,
    /// No maneuver has started since the forecaster's newest sample: a
    /// stale star tracker now is a dropout the window reaches over.
    quiet_since_sample: bool,
}

/// Attitude determination and calibration state and logic for one vehicle
/// (paper §3–4).
///
/// Objects of this type receive IMU increments and star-tracker
/// measurements and emit attitude outputs and calibrations. They read no
/// clock and do no I/O: every time is a sensor time of validity, so the
/// same inputs always give bit-identical outputs (live and replay alike).
///
/// `Estimator` has four kinds of methods:
///
/// - A. Getters, taking `&self`: [`config`](Self::config),
///   `stats.rs`(Self::stats), [`mode`](Self::mode),
///   [`chain_state`](Self::chain_state),
///   [`output_delay`](Self::output_delay),
///   [`compensation`](Self::compensation),
///   [`front_attitude`](Self::front_attitude),
///   [`uncertainty`](Self::uncertainty),
///   [`steady_state`](Self::steady_state).
/// - B. Handlers for sensor inputs, named `handle_*`:
///   [`handle_imu`](Self::handle_imu), [`handle_star`](Self::handle_star).
/// - C. Mutators, for commands from the caller:
///   [`apply_calibration`](Self::apply_calibration) (a calibration from a
///   configuration or a state file).
/// - D. Polling functions for outputs, named `poll_*`:
///   [`poll_calibration`](Self::poll_calibration),
///   [`poll_output`](Self::poll_output),
///   [`poll_current_output`](Self::poll_current_output).
///
/// After each call of (B) or (C), call the polling functions (D) until they
/// return `None`, in this order:
///
/// 1. [`poll_calibration`](Self::poll_calibration)
/// 2. [`poll_output`](Self::poll_output)
/// 3. [`poll_current_output`](Self::poll_current_output) (the current-time
///    output; a caller that does not want it need not poll it)
///
/// A calibration is accepted at the end of a main interval and is in use
/// for the outputs queued after it; polling it first lets the caller report
/// it (the gateway's pipeline encodes the calibration and status frames it
/// sends with the outputs from what it polled last, see
/// `gateway::pipeline::Pipeline::handle_frame`). Up to 64 outputs wait;
/// older ones are dropped and counted. (A) may be called whenever desired.
///
/// # Time rules
///
/// Times of validity are seconds on the vehicle time base. Today:
///
/// - IMU samples must come with increasing sequence numbers; a duplicate or
///   an older one is rejected and counted (`imu_rejected_sequence`). A time
///   of validity more than `imu.time_tolerance_s` away from
///   `last + Δseq·T_q` — backwards by any amount beyond that tolerance, or
///   forwards — is a time jump: counted (`imu_time_jumps`), the attitude
///   chain restarts from that sample (mode `Degraded` until the next usable
///   star-tracker measurement re-initialises it).
/// - A star-tracker measurement must be valid after the last one used
///   (equal or earlier: rejected as stale) and within
///   `star_tracker.max_age_s` of the newest IMU sample, either side (else
///   stale). It may arrive late: one behind the integration front is
///   compared with the stored estimate at its own time of validity; one
///   ahead of it waits (at most 8; the oldest is dropped) until the IMU
///   catches up.
/// - A vehicle clock step — an IMU time of validity behind the expected one
///   by more than the tolerance, or ahead by more than
///   `star_tracker.max_age_s` — restarts the chain and forgets every stored
///   time (last star used and fused, pending stars, bias-forecast samples,
///   calibration baselines; counted in `clock_steps`), so measurements on
///   the new time base initialise the attitude again. The bias, its
///   covariance, the calibration and the accumulated rate pairs are kept.
///   Faults of every class are listed in [`crate::estimator`].
#[derive(Debug, Clone)]
pub struct Estimator {
    config: EstimatorConfig,
    grid: Grid,
    imu: ImuInput,
    chain: Chain,
    observer: Observer,
    stars: StarInput,
    gating: Gating,
    /// m̂, Ŝ^Δ and b̂ in use.
    compensation: Compensation,
    calibration: CalibrationDriver,
    output: OutputStage,
    stats: EstimatorStats,
}

impl Estimator {
    /// Build an estimator; the configuration is validated first.
    pub fn new(config: EstimatorConfig) -> Result<Estimator, EstimatorError> {
        config.validate()?;
        let half = config.half_window();
        let imu_period = config.imu_period();
        let main_period = config.main_period();
        let noise = SingleAxisNoise {
            star_tracker_sigma: config.star_tracker_sigma(),
            angle_random_walk: config.angle_random_walk(),
            rate_random_walk: config.rate_random_walk(),
        };
        let steady = SteadyStateGains::new(&noise, config.star_tracker.period_s);
        let orbit = CircularOrbit::new(
            config.orbit.altitude_km * 1e3,
            config.orbit.inclination_deg.to_radians(),
            config.orbit.raan_deg.to_radians(),
            config.orbit.arg_latitude_deg.to_radians(),
            config.orbit.epoch_s,
        )?;
        let output_decimation = config.filter.output_period_samples;
        Ok(Estimator {
            grid: Grid {
                imu_period,
                main_period,
                half: half as u64,
                segment_samples: 2 * half as u64,
                output_decimation: output_decimation as u64,
            },
            imu: ImuInput::new(TwoPassFilter::new(half, imu_period)?),
            chain: Chain {
                state: ChainState::Uninitialised,
                front: None,
                history: EstimateHistory::new(),
                ode_options: config.ode_options(),
            },
            observer: Observer {
                steady,
                noise,
                covariance: None,
                axis_covariances: None,
                error_covariance: None,
                error_noise: config.error_model_noise(),
                ramp_lag: RampLag::new(
                    &steady,
                    config.error_bias_ramp(),
                    config.star_tracker.period_s,
                ),
                per_axis: config
                    .star_tracker
                    .star_heads()
                    .iter()
                    .any(|h| !h.is_isotropic()),
                omega_at_update: nalgebra::Vector3::zeros(),
                turned_since_update: nalgebra::Vector3::zeros(),
                mekf: (config.kind == EstimatorKind::Mekf).then(|| Mekf::new(&config)),
                blend: attitude_blend::AttitudeBlend::from_config(&config),
            },
            stars: StarInput {
                checks: StarChecks::from_config(&config),
                pending: [None; PENDING_STARS],
                last_used_tov: None,
                last_used_head: 0,
                last_fused_tov: None,
                consecutive_rejections: 0,
                rejected: star_fusion::RejectedSet::new(),
                heads: config.star_tracker.star_heads(),
                mounting: MountingCorrections::default(),
            },
            gating: Gating {
                detector: ManeuverDetector::new(config.maneuver_rate()),
                forecaster: BiasForecaster::new(config.gating.bias_forecast_window_s, main_period)?,
                forecast: None,
                forecast_slope_variance: Vector3::zeros(),
                quiet_since_sample: false,
            },
            compensation: Compensation::identity(config.compensation.scale_model),
            calibration: CalibrationDriver::new(
                RatePairBuilder::new(config.pair_builder_config())?,
                CalibrationAccumulator::new(config.calibration_thresholds())?,
                (config.turn_error_sigma(false), config.turn_error(false)),
                (config.calibration.method == CalibrationMethod::Filter).then(|| {
                    FilterDriver::new(
                        FilterInput::new(
                            CalibrationFilter::new(
                                config.calibration.gyro_model,
                                config.calibration_filter_tuning(),
                                &config.star_tracker.star_heads(),
                            ),
                            imu_period,
                        ),
                        config.calibration_filter_acceptance(),
                    )
                }),
            ),
            output: OutputStage {
                filter: OutputFilter::new(output_decimation as usize)?,
                orbit,
                health: health::PendingHealth::default(),
                queue: OutputQueue::new(),
                // τ = T_p: see the output_predictor module doc.
                predictor: OutputPredictor::new(imu_period, config.output_period()),
                current_queue: OutputQueue::new(),
                calibration: None,
                covariance: OutputCovariance::new(),
            },
            stats: EstimatorStats::default(),
            config,
        })
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// Counters of everything accepted, bridged, rejected or produced.
    pub fn stats(&self) -> &EstimatorStats {
        &self.stats
    }

    /// The fixed delay between the newest IMU sample needed for an output and
    /// that output's time of validity, (D + n)·T_q (s).
    pub fn output_delay(&self) -> f64 {
        (self.grid.output_decimation + self.grid.half) as f64 * self.grid.imu_period
    }

    /// The compensation in use (m̂, Ŝ^Δ, b̂).
    pub fn compensation(&self) -> &Compensation {
        &self.compensation
    }

    /// The attitude at the integration front (time, Λ̂), if initialised.
    pub fn front_attitude(&self) -> Option<(f64, UnitQuaternion<f64>)> {
        self.chain
            .front
            .filter(|_| self.chain.state == ChainState::Tracking)
            .map(|f| (f.tov, f.q_inertial_to_body))
    }

    /// Per-axis σ of the attitude and bias from the observer covariance.
    pub fn uncertainty(&self) -> Option<(f64, f64)> {
        self.observer
            .covariance
            .map(|c| (c.attitude_sigma(), c.bias_sigma()))
    }

    /// σ per body axis of the attitude (rad) and bias (rad/s) errors, from
    /// the covariance of the filter in use: the MEKF's, or the observer's
    /// error covariance (its gains' covariance is a design model, see
    /// [`crate::estimator::attitude::observer_error_covariance`]).
    /// The two differ in what their bias σ is of, and so in what the health
    /// test (`converged`) waits for: the MEKF's is the physical bias, its
    /// calibration consider parameters included (before a calibration a
    /// fast scan can hold it above `health.max_bias_sigma`); the observer's
    /// is the apparent bias, the part b̂ absorbed being added only to the
    /// σ it sends.
    pub fn uncertainty_per_axis(&self) -> Option<(Vector3<f64>, Vector3<f64>)> {
        match &self.observer.mekf {
            Some(mekf) => mekf.uncertainty(),
            None => self
                .observer
                .error_covariance
                .map(|c| c.sigmas(&self.observer.ramp_lag)),
        }
    }

    /// The MEKF, when it is the filter in use.
    pub fn mekf(&self) -> Option<&Mekf> {
        self.observer.mekf.as_ref()
    }

    /// The Farrenkopf steady state for the configured sensors.
    pub fn steady_state(&self) -> &SteadyStateGains {
        &self.observer.steady
    }
}
