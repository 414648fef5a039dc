//! Estimator parameters (issue 4, item 5): a TOML table whose defaults are the
//! paper's (§5: T_q = 1/128 s, T_o = 8·T_q, T_p = 16·T_q, star tracker 0.33″
//! at 1 Hz, gyro increment noise 0.001″ per sample, gating at 1 deg/s, 20-s
//! bias forecast window).
//!
//! Units: the file speaks arcsec, deg, s, km, each field named with its unit
//! (`noise_arcsec`, `maneuver_rate_deg_per_s`); the methods on
//! [`EstimatorConfig`] hand the core SI values (rad, rad/s, s, m). Unknown keys
//! are rejected by serde; [`EstimatorConfig::validate`] checks every value and
//! names the offending key, its value and what was expected.

use crate::estimator::attitude::observer_gains::{ObserverGains, SingleAxisNoise};
use crate::estimator::attitude::ode45::Ode45Options;
use crate::estimator::attitude::star_head::StarHeadModel;
use crate::estimator::calibration::augmented_filter::CalibrationFilterTuning;
use crate::estimator::calibration::filter_acceptance::FilterAcceptance;
pub use crate::estimator::calibration::gyro_model::GyroModel;
use crate::estimator::calibration::{CalibrationThresholds, PairBuilderConfig};
use crate::estimator::imu::compensation::ScaleModel;
use crate::estimator::imu::turn_error::TurnErrorModel;
use crate::estimator::mekf::measurement_update::InnovationGate;
use crate::estimator::mekf::propagation::BiasProcess;
use crate::estimator::output::orbit::{EARTH_MU, EARTH_RADIUS};
use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use crate::units::ARCSEC;

mod health;
mod validate;

pub use health::HealthConfig;

/// Most consecutive gate rejections before a re-initialisation (bounds the
/// rejected measurements kept for the bias re-estimate).
pub const MAX_REINITIALISE_AFTER_REJECTIONS: u32 = 16;

/// A rejected parameter.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("estimator config: `{key}` = {value} is invalid: expected {expected}")]
pub struct ConfigError {
    /// Dotted path of the key, e.g. `star_tracker.noise_arcsec`.
    pub key: &'static str,
    /// The value as read.
    pub value: String,
    /// The range it must be in.
    pub expected: &'static str,
}

/// Errors reading a configuration file.
#[derive(Debug, Error)]
pub enum ConfigLoadError {
    #[error("estimator config: {0}")]
    /// Not TOML, or a key unknown or of the wrong type.
    Parse(#[from] toml::de::Error),
    #[error(transparent)]
    /// A value out of its range.
    Invalid(#[from] ConfigError),
}

/// The whole estimator configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorConfig {
    /// Which attitude filter fuses the star tracker (default: the MEKF, with
    /// the orbit-harmonic bias model; [`EstimatorConfig::paper`] is the
    /// paper's observer).
    pub kind: EstimatorKind,
    /// IMU sensor and stream.
    pub imu: ImuConfig,
    /// Two-pass filter and output periods.
    pub filter: FilterConfig,
    /// Star tracker and the fusion gate.
    pub star_tracker: StarTrackerConfig,
    /// Observer gains.
    pub observer: ObserverConfig,
    /// The MEKF's settings (with `kind = "mekf"`).
    pub mekf: MekfConfig,
    /// Maneuver gating and bias forecast.
    pub gating: GatingConfig,
    /// Compensation and calibration uncertainty.
    pub compensation: CompensationConfig,
    /// ODE45 tolerances.
    pub integration: IntegrationConfig,
    /// Alignment and scale calibration (paper §4).
    pub calibration: CalibrationConfig,
    /// Circular orbit for the orbital frame.
    pub orbit: OrbitConfig,
    /// When outputs are flagged converged.
    pub health: HealthConfig,
}

/// The gyro unit (basis G).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImuConfig {
    /// Increment period T_q (s).
    pub period_s: f64,
    /// White noise on each increment, σ per axis per sample (arcsec).
    pub increment_noise_arcsec: f64,
    /// Bias rate random walk σ_u (arcsec/s per √s). The default, 1e-3, lets
    /// the bias wander by 0.06″/s (0.06°/h) in an hour: a navigation-grade
    /// gyro whose bias "slowly changes" within ±1″/s, as in the paper.
    pub bias_random_walk_arcsec_per_s_per_sqrt_s: f64,
    /// Prior σ of each bias component at switch-on (arcsec/s).
    pub initial_bias_sigma_arcsec_per_s: f64,
    /// Gaps of up to this many missing samples are bridged by extrapolating
    /// the last fitted rate and acceleration (and flagged); longer ones
    /// restart the pipeline. At most 16 (125 ms at 128 Hz, inside the
    /// 156.25-ms output delay): the bridge extrapolates one 9-sample window
    /// fit whose centre is already up to 12 samples behind the newest
    /// sample; further out the extrapolated rate is a guess.
    pub max_bridged_gap_samples: u32,
    /// A time of validity further than this from the one implied by the
    /// sequence number restarts the pipeline (s).
    pub time_tolerance_s: f64,
}

impl Default for ImuConfig {
    fn default() -> Self {
        ImuConfig {
            period_s: 1.0 / 128.0,
            increment_noise_arcsec: 0.001,
            bias_random_walk_arcsec_per_s_per_sqrt_s: 1e-3,
            initial_bias_sigma_arcsec_per_s: 1.0,
            max_bridged_gap_samples: 16,
            time_tolerance_s: 0.002,
        }
    }
}

/// The two-pass filter and the output filter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterConfig {
    /// T_o/T_q: samples per main period; the least-squares windows have one
    /// more sample (8 → 9-sample windows, the paper's).
    pub main_period_samples: u32,
    /// T_p/T_q: samples per output period (16 → 8 Hz, the paper's).
    pub output_period_samples: u32,
}

impl Default for FilterConfig {
    fn default() -> Self {
        FilterConfig {
            main_period_samples: 8,
            output_period_samples: 16,
        }
    }
}

/// The star tracker (basis A = B).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StarTrackerConfig {
    /// σ per axis of one measurement (arcsec).
    pub noise_arcsec: f64,
    /// Nominal measurement period Δt (s), for the steady-state gains.
    pub period_s: f64,
    /// Measurements older than this behind the newest IMU sample are stale (s).
    pub max_age_s: f64,
    /// Without an accepted measurement for this long the mode falls back to
    /// inertial-only (s).
    pub timeout_s: f64,
    /// Reject a measurement whose innovation exceeds this many σ of its
    /// predicted distribution (σ from the covariance, ≥ the floor below).
    pub innovation_gate_sigma: f64,
    /// The innovation gate is never tighter than this (arcsec).
    pub innovation_gate_floor_arcsec: f64,
    /// After this many consecutive gate rejections the estimate is
    /// re-initialised from the star tracker (the estimate, not the tracker,
    /// is then presumed wrong).
    pub reinitialise_after_rejections: u32,
    /// Measurements with fewer stars are rejected.
    pub min_stars: u8,
    /// The heads, head 1 first (at most [`MAX_STAR_HEADS`]); empty: one head
    /// mounted with the identity (S = B) and isotropic `noise_arcsec`, the
    /// paper's tracker. When set, each head's own noise replaces
    /// `noise_arcsec`.
    pub heads: Vec<StarHeadConfig>,
}

/// Most star-tracker heads (each its own DBC message set).
pub const MAX_STAR_HEADS: usize = 3;

/// One star-tracker head: where it is mounted and how it sees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StarHeadConfig {
    /// Body → sensor quaternion, scalar first (v_body = q ⊗ v_sensor ⊗ q̃:
    /// it turns the body basis B into the head's basis S). The boresight is
    /// the sensor z axis. Norm 1 within 1e-6.
    pub q_body_to_sensor: [f64; 4],
    /// σ of the measured attitude about each cross-boresight axis, sensor x
    /// and y (arcsec).
    pub cross_boresight_noise_arcsec: f64,
    /// σ about the boresight, sensor z (arcsec); typically 6-10× the
    /// cross-boresight σ.
    pub boresight_noise_arcsec: f64,
}

impl StarTrackerConfig {
    /// Number of heads (1 when `heads` is empty).
    pub fn head_count(&self) -> usize {
        self.heads.len().clamp(1, MAX_STAR_HEADS)
    }

    /// The measurement model of each head, head 1 first, in SI.
    pub fn star_heads(&self) -> Vec<StarHeadModel> {
        if self.heads.is_empty() {
            vec![StarHeadModel::isotropic(self.noise_arcsec * ARCSEC)]
        } else {
            self.heads.iter().map(StarHeadModel::from_config).collect()
        }
    }
}

impl Default for StarTrackerConfig {
    fn default() -> Self {
        StarTrackerConfig {
            noise_arcsec: 0.33,
            period_s: 1.0,
            max_age_s: 2.0,
            timeout_s: 3.5,
            innovation_gate_sigma: 6.0,
            innovation_gate_floor_arcsec: 3.0,
            reinitialise_after_rejections: 5,
            min_stars: 3,
            heads: Vec::new(),
        }
    }
}

/// How the observer gains are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GainSchedule {
    /// Kalman gains of the propagated single-axis covariance (grow after
    /// gaps, converge to the steady state).
    #[default]
    Covariance,
    /// Farrenkopf's steady-state gains throughout.
    SteadyState,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
/// How the observer gains are chosen.
pub struct ObserverConfig {
    /// Covariance-scheduled or steady-state gains.
    pub gain_schedule: GainSchedule,
    /// Factor on both gains g1, g2 as the schedule gives them (g1 then
    /// capped at 1: no correction beyond the measurement). 1 is the tuned
    /// observer; other values detune it on purpose, which is how the
    /// accuracy tests show they would catch a gain error of 2× either way.
    pub gain_scale: f64,
}

/// Range of `observer.gain_scale`: a detuning of 10× either way at most.
pub const GAIN_SCALE_RANGE: (f64, f64) = (0.1, 10.0);

impl ObserverConfig {
    /// The gains the observer applies: the schedule's, times `gain_scale`,
    /// g1 capped at 1.
    pub fn scaled(&self, gains: ObserverGains) -> ObserverGains {
        ObserverGains {
            g1: (gains.g1 * self.gain_scale).min(1.0),
            g2: gains.g2 * self.gain_scale,
        }
    }
}

impl Default for ObserverConfig {
    fn default() -> Self {
        ObserverConfig {
            gain_schedule: GainSchedule::Covariance,
            gain_scale: 1.0,
        }
    }
}

/// The attitude filter (`[estimator] kind`).
///
/// The default is the one that scores better on the paper's scenario
/// (README "Observer or MEKF, against the analytic floor", `scripts/floor-gap`
/// row 1g: worst axis 1.35× the floor against the paper observer's 1.55×
/// in `scripts/paper-figures`), and that passes the same fault rows
/// (`scripts/fault-figures`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    /// The paper's discrete nonlinear Luenberger observer (§3) with gains
    /// from the single-axis covariance.
    Observer,
    /// The multiplicative extended Kalman filter of attitude error and gyro
    /// bias ([`crate::estimator::mekf`]).
    #[default]
    Mekf,
}

/// The MEKF's own settings (used with `kind = "mekf"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MekfConfig {
    /// χ² gate on the innovation (3 degrees of freedom): 16.266 refuses one
    /// normal measurement in a thousand (99.9 % point). The calibration
    /// filter (`calibration.method = "filter"`) gates with it too, whatever
    /// the `kind`.
    pub innovation_gate_chi2: f64,
    /// Bias rate random walk σ_u the MEKF is tuned to (arcsec/s per √s);
    /// default 1e-4, the paper scenario's gyro (as
    /// `compensation.error_bias_random_walk_arcsec_per_s_per_sqrt_s`); unset:
    /// `imu.bias_random_walk_arcsec_per_s_per_sqrt_s`, the observer's design
    /// value.
    pub bias_random_walk_arcsec_per_s_per_sqrt_s: Option<f64>,
    /// Random walk σ_a of the bias rate, the MEKF's third state
    /// (arcsec/s² per √s); unset: 1e-6 with `bias_model = "random_walk"`,
    /// 1e-8 with `"orbit_harmonic"` (README "Observer or MEKF": where each
    /// scores best). 0 with `initial_bias_rate_sigma_arcsec_per_s2` = 0 is
    /// the classical 6-state filter.
    pub bias_acceleration_random_walk_arcsec_per_s2_per_sqrt_s: Option<f64>,
    /// Prior σ of each bias-rate component (arcsec/s²); not used with
    /// `bias_model = "orbit_harmonic"`, whose bias-rate prior is Ω times
    /// `initial_thermal_amplitude_sigma_arcsec_per_s`.
    pub initial_bias_rate_sigma_arcsec_per_s2: f64,
    /// What the bias rate follows between measurements
    /// ([`crate::estimator::mekf::propagation`]).
    pub bias_model: MekfBiasModel,
    /// Period of the thermal bias cycle of `bias_model = "orbit_harmonic"`
    /// (s); unset: the period of the configured orbit (`orbit.altitude_km`,
    /// Kepler: 5926 s at 700 km).
    pub thermal_period_s: Option<f64>,
    /// Prior σ per axis of the orbit-harmonic oscillation about the bias
    /// centre (arcsec/s): the thermal amplitude expected.
    pub initial_thermal_amplitude_sigma_arcsec_per_s: f64,
    /// Weight w ∈ [0, 1] of the calibration filter's attitude in the
    /// outputs (`calibration.method = "filter"`): each output is the MEKF's
    /// turned by w times the two filters' difference at the last star
    /// measurement both fused ([`crate::estimator::machine`],
    /// `attitude_blend.rs`); 0 (default): the MEKF's alone. 0.5, the plain
    /// mean, meets the 1.3× floor bar on the paper scenario's seeds 1–3
    /// (`scripts/floor-gap` row 1h against 1g), but after an IMU gap the
    /// calibration filter's re-initialised attitude slows the re-convergence
    /// to the clean run (README "Observer or MEKF": why it is not the
    /// default).
    pub calibration_filter_attitude_weight: f64,
}

impl Default for MekfConfig {
    fn default() -> Self {
        MekfConfig {
            innovation_gate_chi2: crate::estimator::mekf::measurement_update::CHI_SQUARE_3DOF_999,
            bias_random_walk_arcsec_per_s_per_sqrt_s: Some(1e-4),
            bias_acceleration_random_walk_arcsec_per_s2_per_sqrt_s: None,
            initial_bias_rate_sigma_arcsec_per_s2: 1e-3,
            bias_model: MekfBiasModel::OrbitHarmonic,
            thermal_period_s: None,
            initial_thermal_amplitude_sigma_arcsec_per_s: 0.05,
            calibration_filter_attitude_weight: 0.0,
        }
    }
}

/// The MEKF's bias model (`mekf.bias_model`; default the orbit-harmonic
/// one, which scores better on the paper's scenario and no worse without a
/// thermal term: `scripts/floor-gap` rows 1g, 3b, 4b against 1d, 3, 4c).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MekfBiasModel {
    /// The bias rate is a random walk (σ_a): the 9-state filter.
    RandomWalk,
    /// The bias oscillates once per thermal period about a centre that
    /// follows the bias random walk: the 12-state filter.
    #[default]
    OrbitHarmonic,
}

impl MekfBiasModel {
    /// σ_a when `mekf.bias_acceleration_random_walk…` is unset (arcsec/s²
    /// per √s): where each model scores best (README "Observer or MEKF").
    pub fn default_bias_acceleration_random_walk(self) -> f64 {
        match self {
            MekfBiasModel::RandomWalk => 1e-6,
            MekfBiasModel::OrbitHarmonic => 1e-8,
        }
    }
}

/// When to fuse: maneuver gating and bias forecast.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GatingConfig {
    /// Star-tracker correction is disabled while |ω| ≥ this (deg/s).
    pub maneuver_rate_deg_per_s: f64,
    /// Straight-line bias forecast over the last this many seconds (s).
    pub bias_forecast_window_s: f64,
}

impl Default for GatingConfig {
    fn default() -> Self {
        GatingConfig {
            maneuver_rate_deg_per_s: 1.0,
            bias_forecast_window_s: 20.0,
        }
    }
}

/// Compensation and the uncertainty of the calibration it applies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CompensationConfig {
    /// How the scale factor is compensated: 1/(1 + m̂) or the paper's 1 − m̂.
    pub scale_model: ScaleModel,
    /// σ of the scale-factor variation before any calibration (|m| ≤ 0.01 ⇒ 0.01/√3).
    pub scale_sigma_uncalibrated: f64,
    /// σ of the residual scale-factor error after a calibration applied from
    /// outside (the on-board calibration reports its own).
    pub scale_sigma_calibrated: f64,
    /// σ of the misalignment before any calibration (arcsec).
    pub misalignment_sigma_uncalibrated_arcsec: f64,
    /// σ of the residual misalignment after a calibration applied from
    /// outside (arcsec).
    pub misalignment_sigma_calibrated_arcsec: f64,
    /// The observer's gain design charges the on-board calibration's own
    /// 1σ times this on every axis (a margin that keeps it quick after
    /// maneuvers). Only its gains: the σ the outputs report, and the MEKF,
    /// take the calibration's own σ per axis
    /// (`src/estimator/imu/turn_error.rs`).
    pub calibrated_sigma_factor: f64,
    /// The bias random walk σ_u the gyro really has (arcsec/s per √s): what
    /// the observer's reported σ is propagated with
    /// (`src/estimator/attitude/observer_error_covariance.rs`); its gains
    /// keep `imu.bias_random_walk_arcsec_per_s_per_sqrt_s`. The default is
    /// the paper scenario's gyro, 1e-4.
    pub error_bias_random_walk_arcsec_per_s_per_sqrt_s: f64,
    /// RMS per axis of a slow bias ramp (arcsec/s²), e.g. the once-per-orbit
    /// thermal term: amplitude·2π/period/√2. The default, 4e-5, is the
    /// paper scenario's (0.04–0.06″/s over 5926 s).
    pub error_bias_ramp_arcsec_per_s2: f64,
}

impl Default for CompensationConfig {
    fn default() -> Self {
        CompensationConfig {
            scale_model: ScaleModel::ExactInverse,
            scale_sigma_uncalibrated: 0.01 / 3f64.sqrt(),
            scale_sigma_calibrated: 2.5e-4,
            misalignment_sigma_uncalibrated_arcsec: 60.0,
            misalignment_sigma_calibrated_arcsec: 3.0,
            calibrated_sigma_factor: 3.0,
            error_bias_random_walk_arcsec_per_s_per_sqrt_s: 1e-4,
            error_bias_ramp_arcsec_per_s2: 4e-5,
        }
    }
}

/// ODE45 tolerances for σ̇ = F^σ(σ, ω̂). They bound the error estimate of
/// the embedded 4th-order solution; the propagated 5th-order one is far more
/// accurate. With the defaults one step per main interval is the rule (7
/// evaluations of F^σ) and the bound is ≈ 1e-10 on σ, i.e. 4e-10 rad
/// (0.1 milli-arcsecond) per interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IntegrationConfig {
    /// Relative tolerance of ODE45.
    pub ode_rtol: f64,
    /// On the MRP components (≈ rad/4).
    pub ode_atol: f64,
}

impl Default for IntegrationConfig {
    fn default() -> Self {
        IntegrationConfig {
            ode_rtol: 1e-9,
            ode_atol: 1e-10,
        }
    }
}

/// Alignment and scale calibration policy (the methods are in
/// [`crate::estimator::calibration`]).
///
/// `method = "filter"` (default): the calibration filter runs on the raw
/// increments and the star-tracker attitudes; every `attempt_interval_s`
/// its estimate is accepted when the worst-determined parameter combination
/// has σ ≤ `filter_max_sigma_arcsec` and it is the first, or σ improved by
/// `filter_improvement_factor`, or it differs from the one in use beyond the
/// 99.9 % χ² point. The pair, hold and QUEST keys below are then unused.
///
/// `method = "quest"` (paper §4):
/// Rate pairs (ω̂^g from the IMU, ω̂^a from the star tracker) are formed over
/// `baseline_s` between two tracker measurements; the IMU increments are
/// compensated with a bias estimate frozen during the last quiet interval
/// (|ω̂| below `quiet_rate_deg_per_s` for `quiet_time_s`), because during a
/// scanning leg the running observer estimate absorbs the very
/// rate-proportional error being calibrated. Every `attempt_interval_s` the
/// accumulated pairs are solved; a result is accepted only if the rate
/// directions were varied enough and its own 1σ is within the limits, then it
/// is applied to the compensation and the accumulation starts afresh.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibrationConfig {
    /// Run the calibration at all.
    pub enabled: bool,
    /// `"filter"` (default: the MEKF augmented with the calibration, no
    /// holds needed, 0.04–0.05″ and ≤ 0.00002 % on the paper scenario) or
    /// `"quest"` (the paper's rate pairs and QUEST, 0.4–2″).
    pub method: CalibrationMethod,
    /// `"paper"`: (1 + m)S^Δ; `"full"`: the 9-parameter gyro matrix
    /// (filter method only).
    pub gyro_model: GyroModel,
    /// Filter method: observability, the worst-determined parameter
    /// combination must have σ at most this (arcsec; dimensionless σ shown
    /// in arcsec) before a calibration is accepted.
    pub filter_max_sigma_arcsec: f64,
    /// Filter method: a later calibration is accepted when its worst σ is
    /// this many times smaller (or the χ² test says it differs).
    pub filter_improvement_factor: f64,
    /// Filter method: bias random walk the filter is tuned to
    /// (arcsec/s/√s; covers the thermal drift, hence above the sensor's).
    pub filter_bias_random_walk_arcsec_per_s_per_sqrt_s: f64,
    /// Filter method: random walk of each calibration parameter
    /// (arcsec/√s, dimensionless parameters in arcsec; 0 = constant, the
    /// paper's assumption), for a thermally drifting alignment: ≈ r·√(50 s)
    /// for a drift rate r (0.03 for thermal-alignment.toml's 0.0042″/s,
    /// with `filter_improvement_factor = 1.2`; README "Calibration in
    /// flight"). The calibration in use ages by it in the acceptance rule.
    pub filter_parameter_random_walk_arcsec_per_sqrt_s: f64,
    /// Pairs with |ω̂^a| below this are not informative (deg/s).
    pub min_rate_deg_per_s: f64,
    /// Pairs with |ω̂^a| above this are not used (deg/s).
    pub max_rate_deg_per_s: f64,
    /// A result needs at least this many accepted pairs.
    pub min_pairs: u32,
    /// Smallest eigenvalue of the normalised scatter of the rate directions
    /// (1/3 = isotropic); below it the directions are not varied enough.
    pub min_scatter_eigenvalue: f64,
    /// A pair whose G and A directions differ more is an outlier (arcsec).
    pub max_pair_angle_arcsec: f64,
    /// A pair with |m_l| above this is an outlier.
    pub max_pair_scale_error: f64,
    /// Refuse a result whose misalignment 1σ exceeds this on any axis (arcsec).
    pub max_misalignment_std_arcsec: f64,
    /// Refuse a result whose scale-factor 1σ exceeds this.
    pub max_scale_error_std: f64,
    /// Baseline between the two tracker measurements of a pair (s).
    pub baseline_s: f64,
    /// A baseline restarts when the rate direction turns more than this (deg).
    pub max_direction_change_deg: f64,
    /// Quiet = |ω̂| below this (deg/s) ...
    pub quiet_rate_deg_per_s: f64,
    /// ... for at least this long (s): the bias estimate is then free of
    /// rate-proportional errors and is frozen for the calibration.
    pub quiet_time_s: f64,
    /// Time between attempts to solve (s); unset: 1 s for the filter method
    /// (its live estimate judged as often as it improves: `scripts/floor-gap`
    /// row 1d against 1c), 10 s for QUEST (each attempt solves the pairs
    /// accumulated since the last acceptance).
    pub attempt_interval_s: Option<f64>,
    /// Filter method, two or more star-tracker heads: prior 1σ of each
    /// head's mounting error relative to head 1 (per body axis, arcsec);
    /// it is estimated with the calibration.
    pub filter_head_mounting_sigma_arcsec: f64,
    /// Take the mounting errors of heads 2 and 3 that the calibration in
    /// use carries off those heads' measurements in the observer and the
    /// MEKF (true); false keeps the configured mountings (the estimate is
    /// still reported), for comparison.
    pub apply_head_mounting: bool,
    /// Only the axes of a head's mounting error estimated beyond this many
    /// of its σ are applied (|ε̂_i| > n σ_i): a correction within its own
    /// noise would move the attitude by that noise when the configured
    /// mounting is right (0: every axis).
    pub head_mounting_significance: f64,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        CalibrationConfig {
            enabled: true,
            method: CalibrationMethod::Filter,
            gyro_model: GyroModel::Paper,
            filter_max_sigma_arcsec: 0.5,
            filter_improvement_factor: 1.05,
            filter_bias_random_walk_arcsec_per_s_per_sqrt_s: 3e-4,
            filter_parameter_random_walk_arcsec_per_sqrt_s: 0.0,
            min_rate_deg_per_s: 0.05,
            max_rate_deg_per_s: 1.0,
            min_pairs: 20,
            min_scatter_eigenvalue: 0.05,
            max_pair_angle_arcsec: 0.005 / ARCSEC,
            max_pair_scale_error: 0.05,
            max_misalignment_std_arcsec: 2.0,
            max_scale_error_std: 1e-5,
            baseline_s: 10.0,
            max_direction_change_deg: 5.0,
            quiet_rate_deg_per_s: 0.01,
            quiet_time_s: 10.0,
            attempt_interval_s: None,
            filter_head_mounting_sigma_arcsec: 30.0,
            apply_head_mounting: true,
            head_mounting_significance: 3.0,
        }
    }
}

/// Which calibration runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CalibrationMethod {
    /// The paper's §4: rate pairs, QUEST and least squares (needs holds).
    Quest,
    /// The MEKF augmented with the calibration states.
    #[default]
    Filter,
}

impl CalibrationMethod {
    /// `calibration.attempt_interval_s` when unset (s): the filter's live
    /// estimate is judged every second, QUEST solves every 10 s.
    pub fn default_attempt_interval_s(self) -> f64 {
        match self {
            CalibrationMethod::Filter => 1.0,
            CalibrationMethod::Quest => 10.0,
        }
    }
}

/// The circular orbit for the orbital frame O.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OrbitConfig {
    /// Altitude above a spherical Earth (km).
    pub altitude_km: f64,
    /// Inclination (deg).
    pub inclination_deg: f64,
    /// Right ascension of the ascending node (deg).
    pub raan_deg: f64,
    /// Argument of latitude at `epoch_s` (deg).
    pub arg_latitude_deg: f64,
    /// Vehicle time of that argument of latitude (s).
    pub epoch_s: f64,
}

impl Default for OrbitConfig {
    fn default() -> Self {
        OrbitConfig {
            altitude_km: 700.0,
            inclination_deg: 97.8,
            raan_deg: 0.0,
            arg_latitude_deg: 0.0,
            epoch_s: 0.0,
        }
    }
}

impl EstimatorConfig {
    /// The paper's estimator: its observer (§3) fuses the star tracker, the
    /// calibration filter's estimate is judged every 10 s and accepted when
    /// its worst σ halves; with `kind` set to the MEKF, the 9-state
    /// random-walk filter tuned to `imu`'s bias random walk, 1e-3 (σ_a 1e-6).
    /// These were the defaults before the MEKF scored better; every observer
    /// figure in the README is measured with it (`examples/paper.toml` is
    /// the same as a file).
    pub fn paper() -> EstimatorConfig {
        let mut config = EstimatorConfig {
            kind: EstimatorKind::Observer,
            ..EstimatorConfig::default()
        };
        config.mekf.bias_random_walk_arcsec_per_s_per_sqrt_s =
            Some(config.imu.bias_random_walk_arcsec_per_s_per_sqrt_s);
        config.mekf.bias_model = MekfBiasModel::RandomWalk;
        config
            .mekf
            .bias_acceleration_random_walk_arcsec_per_s2_per_sqrt_s =
            Some(MekfBiasModel::RandomWalk.default_bias_acceleration_random_walk());
        config.calibration.filter_improvement_factor = 2.0;
        config.calibration.attempt_interval_s = Some(10.0);
        config
    }

    /// Parse and validate a TOML text.
    pub fn from_toml(text: &str) -> Result<EstimatorConfig, ConfigLoadError> {
        let config: EstimatorConfig = toml::from_str(text)?;
        config.validate()?;
        Ok(config)
    }

    /// Check every section; the first offending key is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.imu.validate()?;
        self.filter.validate()?;
        self.star_tracker.validate()?;
        self.observer.validate()?;
        self.mekf.validate()?;
        self.gating.validate()?;
        self.compensation.validate()?;
        self.integration.validate()?;
        self.calibration.validate()?;
        self.orbit.validate()?;
        self.health.validate()?;
        Ok(())
    }

    // ---- SI views for the core ----

    /// T_q (s).
    pub fn imu_period(&self) -> f64 {
        self.imu.period_s
    }

    /// n: half the least-squares window, T_o = 2n·T_q.
    pub fn half_window(&self) -> usize {
        (self.filter.main_period_samples / 2) as usize
    }

    /// T_o (s).
    pub fn main_period(&self) -> f64 {
        self.filter.main_period_samples as f64 * self.imu.period_s
    }

    /// T_p (s).
    pub fn output_period(&self) -> f64 {
        self.filter.output_period_samples as f64 * self.imu.period_s
    }

    /// σ_n (rad): the isotropic σ of head 1 — `noise_arcsec`, or, with
    /// `heads` set, the σ of the same mean information per axis,
    /// 1/σ_n² = (2/σ_c² + 1/σ_b²)/3 (what the single-axis observer model and
    /// the steady-state gains take; [`StarTrackerConfig::star_heads`] has the
    /// full model).
    pub fn star_tracker_sigma(&self) -> f64 {
        match self.star_tracker.heads.first() {
            None => self.star_tracker.noise_arcsec * ARCSEC,
            Some(head) => StarHeadModel::from_config(head).isotropic_equivalent_sigma(),
        }
    }

    /// σ_v = σ_increment/√T_q (rad/√s).
    pub fn angle_random_walk(&self) -> f64 {
        self.imu.increment_noise_arcsec * ARCSEC / self.imu.period_s.sqrt()
    }

    /// σ_u (rad/s^(3/2)).
    pub fn rate_random_walk(&self) -> f64 {
        self.imu.bias_random_walk_arcsec_per_s_per_sqrt_s * ARCSEC
    }

    /// σ_u the MEKF is tuned to (rad/s^(3/2)).
    pub fn mekf_rate_random_walk(&self) -> f64 {
        self.mekf
            .bias_random_walk_arcsec_per_s_per_sqrt_s
            .map_or(self.rate_random_walk(), |rw| rw * ARCSEC)
    }

    /// σ_a of the MEKF's bias-rate state (rad/s^(5/2)): as configured, or
    /// its bias model's default.
    pub fn mekf_bias_acceleration_random_walk(&self) -> f64 {
        self.mekf
            .bias_acceleration_random_walk_arcsec_per_s2_per_sqrt_s
            .unwrap_or(self.mekf.bias_model.default_bias_acceleration_random_walk())
            * ARCSEC
    }

    /// Time between calibration attempts (s): as configured, or its method's
    /// default.
    pub fn calibration_attempt_interval(&self) -> f64 {
        self.calibration
            .attempt_interval_s
            .unwrap_or(self.calibration.method.default_attempt_interval_s())
    }

    /// Prior σ of the MEKF's bias rate (rad/s²).
    pub fn mekf_initial_bias_rate_sigma(&self) -> f64 {
        self.mekf.initial_bias_rate_sigma_arcsec_per_s2 * ARCSEC
    }

    /// The MEKF's bias process: with the orbit-harmonic model Ω = 2π / the
    /// thermal period, the configured orbit's (2π√(r³/μ)) unless set.
    pub fn mekf_bias_process(&self) -> BiasProcess {
        match self.mekf.bias_model {
            MekfBiasModel::RandomWalk => BiasProcess::RandomWalk,
            MekfBiasModel::OrbitHarmonic => {
                let period = self.mekf.thermal_period_s.unwrap_or_else(|| {
                    let radius = EARTH_RADIUS + self.orbit.altitude_km * 1e3;
                    std::f64::consts::TAU * (radius.powi(3) / EARTH_MU).sqrt()
                });
                BiasProcess::OrbitHarmonic {
                    angular_frequency: std::f64::consts::TAU / period,
                }
            }
        }
    }

    /// Prior σ of the MEKF's orbit-harmonic oscillation (rad/s).
    pub fn mekf_initial_oscillation_sigma(&self) -> f64 {
        self.mekf.initial_thermal_amplitude_sigma_arcsec_per_s * ARCSEC
    }

    /// Prior bias σ (rad/s).
    pub fn initial_bias_sigma(&self) -> f64 {
        self.imu.initial_bias_sigma_arcsec_per_s * ARCSEC
    }

    /// The gating threshold (rad/s).
    pub fn maneuver_rate(&self) -> f64 {
        self.gating.maneuver_rate_deg_per_s.to_radians()
    }

    /// The innovation gate floor (rad).
    pub fn innovation_gate_floor(&self) -> f64 {
        self.star_tracker.innovation_gate_floor_arcsec * ARCSEC
    }

    /// ODE45 settings: the whole main period as the first step (it is
    /// normally accepted: the rotation per T_o is small).
    pub fn ode_options(&self) -> Ode45Options {
        Ode45Options {
            rtol: self.integration.ode_rtol,
            atol: self.integration.ode_atol,
            initial_step: Some(self.main_period()),
            max_step: self.main_period(),
            min_step: self.main_period() * 1e-6,
            max_steps: 10_000,
            ..Ode45Options::default()
        }
    }

    /// The calibration's acceptance thresholds in SI.
    pub fn calibration_thresholds(&self) -> CalibrationThresholds {
        let c = &self.calibration;
        CalibrationThresholds {
            min_rate: c.min_rate_deg_per_s.to_radians(),
            max_rate: c.max_rate_deg_per_s.to_radians(),
            min_pairs: c.min_pairs as u64,
            min_scatter_eigenvalue: c.min_scatter_eigenvalue,
            max_pair_angle: c.max_pair_angle_arcsec * ARCSEC,
            max_pair_scale_error: c.max_pair_scale_error,
            max_misalignment_std: c.max_misalignment_std_arcsec * ARCSEC,
            max_scale_error_std: c.max_scale_error_std,
        }
    }

    /// The calibration filter's tuning in SI.
    pub fn calibration_filter_tuning(&self) -> CalibrationFilterTuning {
        let c = &self.calibration;
        CalibrationFilterTuning {
            noise: SingleAxisNoise {
                star_tracker_sigma: self.star_tracker_sigma(),
                angle_random_walk: self.angle_random_walk(),
                rate_random_walk: c.filter_bias_random_walk_arcsec_per_s_per_sqrt_s * ARCSEC,
            },
            parameter_random_walk: c.filter_parameter_random_walk_arcsec_per_sqrt_s * ARCSEC,
            initial_bias_sigma: self.initial_bias_sigma(),
            initial_misalignment_sigma: self.compensation.misalignment_sigma_uncalibrated_arcsec
                * ARCSEC,
            initial_scale_sigma: self.compensation.scale_sigma_uncalibrated,
            gate: InnovationGate {
                chi_square_threshold: self.mekf.innovation_gate_chi2,
            },
            covariance_step: self.main_period(),
            initial_mounting_sigma: c.filter_head_mounting_sigma_arcsec * ARCSEC,
        }
    }

    /// The calibration filter's acceptance rule in SI.
    pub fn calibration_filter_acceptance(&self) -> FilterAcceptance {
        FilterAcceptance {
            max_worst_sigma: self.calibration.filter_max_sigma_arcsec * ARCSEC,
            improvement_factor: self.calibration.filter_improvement_factor,
            parameter_random_walk: self
                .calibration
                .filter_parameter_random_walk_arcsec_per_sqrt_s
                * ARCSEC,
        }
    }

    /// The rate-pair builder's settings in SI: IMU history as long as the
    /// estimate history, a gap = two missing IMU periods.
    pub fn pair_builder_config(&self) -> PairBuilderConfig {
        PairBuilderConfig {
            baseline: self.calibration.baseline_s,
            imu_history_samples: 512,
            max_imu_step: 2.5 * self.imu.period_s,
            max_star_step: 1.5 * self.star_tracker.period_s,
            max_direction_change: self.calibration.max_direction_change_deg.to_radians(),
        }
    }

    /// σ of the scale error and of the misalignment (rad) before any
    /// calibration / after one applied from outside.
    fn configured_turn_error(&self, calibrated: bool) -> (f64, f64) {
        let c = &self.compensation;
        let (scale, misalignment) = if calibrated {
            (
                c.scale_sigma_calibrated,
                c.misalignment_sigma_calibrated_arcsec,
            )
        } else {
            (
                c.scale_sigma_uncalibrated,
                c.misalignment_sigma_uncalibrated_arcsec,
            )
        };
        (scale, misalignment * ARCSEC)
    }

    /// σ of the rate-proportional error (scale and misalignment) as one
    /// number per rad turned, before / after a calibration: what the
    /// observer's gain design charges every axis with.
    pub fn turn_error_sigma(&self, calibrated: bool) -> f64 {
        let (scale, misalignment) = self.configured_turn_error(calibrated);
        (scale * scale + misalignment.powi(2)).sqrt()
    }

    /// The rate-proportional error (scale and misalignment σ, per axis)
    /// before any calibration / after one applied from outside.
    pub fn turn_error(&self, calibrated: bool) -> TurnErrorModel {
        let (scale, misalignment) = self.configured_turn_error(calibrated);
        TurnErrorModel::isotropic(scale, misalignment)
    }

    /// The noise the observer's reported σ is propagated with: the gains'
    /// sensors, the gyro's own bias random walk.
    pub fn error_model_noise(&self) -> SingleAxisNoise {
        SingleAxisNoise {
            star_tracker_sigma: self.star_tracker_sigma(),
            angle_random_walk: self.angle_random_walk(),
            rate_random_walk: self
                .compensation
                .error_bias_random_walk_arcsec_per_s_per_sqrt_s
                * ARCSEC,
        }
    }

    /// The slow bias ramp of the error model (rad/s²).
    pub fn error_bias_ramp(&self) -> f64 {
        self.compensation.error_bias_ramp_arcsec_per_s2 * ARCSEC
    }
}

#[cfg(test)]
// Exact float comparisons in the tests are of exactly representable values.
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn defaults_are_the_papers_and_valid() {
        let c = EstimatorConfig::default();
        c.validate().unwrap();
        assert_eq!(c.imu_period(), 1.0 / 128.0);
        assert_eq!(c.main_period(), 8.0 / 128.0);
        assert_eq!(c.output_period(), 16.0 / 128.0);
        assert_eq!(c.half_window(), 4);
        assert_relative_eq!(
            c.star_tracker_sigma(),
            0.33 / 206_264.806_247_096_36,
            max_relative = 1e-15
        );
        assert_relative_eq!(
            c.angle_random_walk(),
            0.001 * ARCSEC * 128f64.sqrt(),
            max_relative = 1e-15
        );
        assert_relative_eq!(
            c.maneuver_rate(),
            std::f64::consts::PI / 180.0,
            max_relative = 1e-15
        );
        assert_eq!(c.gating.bias_forecast_window_s, 20.0);
        assert_eq!(c.observer.gain_scale, 1.0);
    }

    /// σ_a and the attempt interval default per bias model and per
    /// calibration method; set, they are taken as they are.
    #[test]
    fn unset_sigma_a_and_attempt_interval_follow_the_model_and_method() {
        let c = EstimatorConfig::default();
        assert_relative_eq!(
            c.mekf_bias_acceleration_random_walk(),
            1e-8 * ARCSEC,
            max_relative = 1e-15
        );
        assert_eq!(c.calibration_attempt_interval(), 1.0);
        let random_walk =
            EstimatorConfig::from_toml("[mekf]\nbias_model = \"random_walk\"\n").unwrap();
        assert_relative_eq!(
            random_walk.mekf_bias_acceleration_random_walk(),
            1e-6 * ARCSEC,
            max_relative = 1e-15
        );
        let quest = EstimatorConfig::from_toml("[calibration]\nmethod = \"quest\"\n").unwrap();
        assert_eq!(quest.calibration_attempt_interval(), 10.0);
        let set = EstimatorConfig::from_toml(
            "[mekf]\nbias_acceleration_random_walk_arcsec_per_s2_per_sqrt_s = 2e-6\n\
             [calibration]\nmethod = \"quest\"\nattempt_interval_s = 3\n",
        )
        .unwrap();
        assert_relative_eq!(
            set.mekf_bias_acceleration_random_walk(),
            2e-6 * ARCSEC,
            max_relative = 1e-15
        );
        assert_eq!(set.calibration_attempt_interval(), 3.0);
        assert_eq!(
            EstimatorConfig::paper().calibration_attempt_interval(),
            10.0
        );
    }

    #[test]
    fn gain_scale_multiplies_both_gains_and_caps_g1_at_one() {
        let gains = ObserverGains { g1: 0.75, g2: 0.5 };
        let tuned = ObserverConfig::default();
        assert_eq!(tuned.scaled(gains), gains);
        let doubled = ObserverConfig {
            gain_scale: 2.0,
            ..ObserverConfig::default()
        };
        assert_eq!(doubled.scaled(gains), ObserverGains { g1: 1.0, g2: 1.0 });
        let halved = ObserverConfig {
            gain_scale: 0.5,
            ..ObserverConfig::default()
        };
        assert_eq!(
            halved.scaled(gains),
            ObserverGains {
                g1: 0.375,
                g2: 0.25
            }
        );
    }

    #[test]
    fn empty_toml_gives_defaults_and_partial_tables_merge() {
        assert_eq!(
            EstimatorConfig::from_toml("").unwrap(),
            EstimatorConfig::default()
        );
        let c = EstimatorConfig::from_toml("[star_tracker]\nnoise_arcsec = 1.5\n").unwrap();
        assert_eq!(c.star_tracker.noise_arcsec, 1.5);
        assert_eq!(c.star_tracker.period_s, 1.0);
        assert_eq!(c.imu, ImuConfig::default());
    }

    #[test]
    fn default_config_round_trips_through_toml() {
        let text = toml::to_string(&EstimatorConfig::default()).unwrap();
        assert_eq!(
            EstimatorConfig::from_toml(&text).unwrap(),
            EstimatorConfig::default()
        );
    }

    #[test]
    fn unknown_keys_are_rejected_with_their_name() {
        let err = EstimatorConfig::from_toml("[star_tracker]\nnoise = 0.3\n").unwrap_err();
        assert!(err.to_string().contains("noise"), "{err}");
        let err = EstimatorConfig::from_toml("[imu_typo]\n").unwrap_err();
        assert!(err.to_string().contains("imu_typo"), "{err}");
    }

    #[test]
    fn bad_values_name_key_value_and_expectation() {
        let err = EstimatorConfig::from_toml("[star_tracker]\nnoise_arcsec = -0.33\n").unwrap_err();
        match err {
            ConfigLoadError::Invalid(e) => {
                assert_eq!(e.key, "star_tracker.noise_arcsec");
                assert_eq!(e.value, "-0.33");
                assert!(e.to_string().contains("> 0"));
            }
            other => panic!("unexpected {other:?}"),
        }
        let mut c = EstimatorConfig::default();
        c.filter.main_period_samples = 7;
        assert_eq!(c.validate().unwrap_err().key, "filter.main_period_samples");
        c.filter.main_period_samples = 8;
        c.filter.output_period_samples = 12;
        assert_eq!(
            c.validate().unwrap_err().key,
            "filter.output_period_samples"
        );
        c.filter.output_period_samples = 16;
        c.gating.maneuver_rate_deg_per_s = f64::NAN;
        assert_eq!(
            c.validate().unwrap_err().key,
            "gating.maneuver_rate_deg_per_s"
        );
        let mut c = EstimatorConfig::default();
        c.orbit.altitude_km = 10.0;
        let e = c.validate().unwrap_err();
        assert_eq!(e.key, "orbit.altitude_km");
        assert_eq!(
            e.to_string(),
            "estimator config: `orbit.altitude_km` = 10 is invalid: expected between 100 and 100000 km"
        );
    }

    #[test]
    fn calibration_settings_convert_to_si_and_validate() {
        let c = EstimatorConfig::default();
        let thresholds = c.calibration_thresholds();
        thresholds.validate().unwrap();
        assert_relative_eq!(thresholds.max_pair_angle, 0.005, max_relative = 1e-12);
        assert_relative_eq!(
            thresholds.max_misalignment_std,
            2.0 * ARCSEC,
            max_relative = 1e-15
        );
        let builder = c.pair_builder_config();
        assert_eq!(builder.baseline, 10.0);
        let mut bad = c.clone();
        bad.calibration.max_rate_deg_per_s = 0.01;
        assert_eq!(
            bad.validate().unwrap_err().key,
            "calibration.max_rate_deg_per_s"
        );
    }

    #[test]
    fn calibration_method_and_filter_keys_are_checked_at_load() {
        assert_eq!(
            EstimatorConfig::default().calibration.method,
            CalibrationMethod::Filter
        );
        let c = EstimatorConfig::from_toml(
            "[calibration]\nmethod = \"quest\"\ngyro_model = \"paper\"\n",
        )
        .unwrap();
        assert_eq!(c.calibration.method, CalibrationMethod::Quest);
        assert!(EstimatorConfig::from_toml("[calibration]\nmethod = \"kalman\"\n").is_err());
        assert!(EstimatorConfig::from_toml("[calibration]\ngyro_model = \"12\"\n").is_err());
        for (text, key) in [
            (
                "filter_max_sigma_arcsec = 0.0",
                "calibration.filter_max_sigma_arcsec",
            ),
            (
                "filter_improvement_factor = 1.0",
                "calibration.filter_improvement_factor",
            ),
            (
                "filter_bias_random_walk_arcsec_per_s_per_sqrt_s = -1.0",
                "calibration.filter_bias_random_walk_arcsec_per_s_per_sqrt_s",
            ),
            (
                "filter_parameter_random_walk_arcsec_per_sqrt_s = 2.0",
                "calibration.filter_parameter_random_walk_arcsec_per_sqrt_s",
            ),
            (
                "method = \"quest\"\ngyro_model = \"full\"",
                "calibration.gyro_model",
            ),
        ] {
            let err = EstimatorConfig::from_toml(&format!("[calibration]\n{text}\n")).unwrap_err();
            assert!(err.to_string().contains(key), "{text}: {err}");
        }
    }

    #[test]
    fn the_head_mounting_significance_is_range_checked() {
        for text in ["-1.0", "11.0", "nan"] {
            let err = EstimatorConfig::from_toml(&format!(
                "[calibration]\nhead_mounting_significance = {text}\n"
            ))
            .unwrap_err();
            assert!(
                err.to_string()
                    .contains("calibration.head_mounting_significance"),
                "{text}: {err}"
            );
        }
        assert!(
            EstimatorConfig::from_toml("[calibration]\nhead_mounting_significance = 0.0\n").is_ok()
        );
    }

    #[test]
    fn the_head_mounting_prior_is_range_checked() {
        for text in ["0.0", "4000.0", "nan"] {
            let err = EstimatorConfig::from_toml(&format!(
                "[calibration]\nfilter_head_mounting_sigma_arcsec = {text}\n"
            ))
            .unwrap_err();
            assert!(
                err.to_string()
                    .contains("calibration.filter_head_mounting_sigma_arcsec"),
                "{text}: {err}"
            );
        }
        let c =
            EstimatorConfig::from_toml("[calibration]\nfilter_head_mounting_sigma_arcsec = 5.0\n")
                .unwrap();
        assert_relative_eq!(
            c.calibration_filter_tuning().initial_mounting_sigma,
            5.0 * ARCSEC,
            max_relative = 1e-15
        );
    }

    /// The orbit-harmonic bias model takes its period from the orbit
    /// (Kepler: 5926 s at the default 700 km, the paper scenario's thermal
    /// period) unless `mekf.thermal_period_s` sets it; the default is the
    /// orbit-harmonic model, the paper configuration's the random walk.
    #[test]
    fn the_thermal_period_follows_the_orbit_unless_set() {
        assert!(matches!(
            EstimatorConfig::default().mekf_bias_process(),
            BiasProcess::OrbitHarmonic { .. }
        ));
        assert_eq!(
            EstimatorConfig::paper().mekf_bias_process(),
            BiasProcess::RandomWalk
        );
        let period = |text: &str| match EstimatorConfig::from_toml(text)
            .unwrap()
            .mekf_bias_process()
        {
            BiasProcess::OrbitHarmonic { angular_frequency } => {
                std::f64::consts::TAU / angular_frequency
            }
            BiasProcess::RandomWalk => f64::NAN,
        };
        let orbit = period("[mekf]\nbias_model = \"orbit_harmonic\"\n");
        assert!((orbit - 5926.0).abs() < 1.0, "{orbit}");
        let set = period("[mekf]\nbias_model = \"orbit_harmonic\"\nthermal_period_s = 6000\n");
        assert_relative_eq!(set, 6000.0, max_relative = 1e-12);
        assert!(EstimatorConfig::from_toml("[mekf]\nbias_model = \"sinusoid\"\n").is_err());
    }

    #[test]
    fn estimator_kind_defaults_to_the_mekf_and_mekf_settings_are_checked() {
        assert_eq!(EstimatorConfig::default().kind, EstimatorKind::Mekf);
        assert_eq!(EstimatorConfig::paper().kind, EstimatorKind::Observer);
        let c = EstimatorConfig::from_toml(
            "kind = \"mekf\"\n[mekf]\nbias_random_walk_arcsec_per_s_per_sqrt_s = 3e-4\n",
        )
        .unwrap();
        assert_eq!(c.kind, EstimatorKind::Mekf);
        assert_relative_eq!(
            c.mekf_rate_random_walk(),
            3e-4 * ARCSEC,
            max_relative = 1e-15
        );
        // The default is the gyro's own random walk, the one the observer's
        // reported σ is propagated with; the paper's falls back to imu's.
        assert_relative_eq!(
            EstimatorConfig::default().mekf_rate_random_walk(),
            EstimatorConfig::default()
                .error_model_noise()
                .rate_random_walk,
            max_relative = 1e-15
        );
        assert_eq!(
            EstimatorConfig::paper().mekf_rate_random_walk(),
            EstimatorConfig::paper().rate_random_walk()
        );
        assert!(EstimatorConfig::from_toml("kind = \"ukf\"\n").is_err());
        let err = EstimatorConfig::from_toml("[mekf]\ninnovation_gate_chi2 = 3.0\n").unwrap_err();
        assert!(
            err.to_string().contains("mekf.innovation_gate_chi2"),
            "{err}"
        );
        let err =
            EstimatorConfig::from_toml("[mekf]\nbias_random_walk_arcsec_per_s_per_sqrt_s = -1.0\n")
                .unwrap_err();
        assert!(err.to_string().contains("bias_random_walk"), "{err}");
    }

    #[test]
    fn scale_model_is_configurable_by_name() {
        let c = EstimatorConfig::from_toml("[compensation]\nscale_model = \"paper_first_order\"\n")
            .unwrap();
        assert_eq!(c.compensation.scale_model, ScaleModel::PaperFirstOrder);
        assert!(EstimatorConfig::from_toml("[compensation]\nscale_model = \"cubic\"\n").is_err());
    }
}
