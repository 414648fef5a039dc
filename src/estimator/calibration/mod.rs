//! Off-line alignment and scale-factor calibration, paper §4: "comparing the
//! angular rate vector values, which are recovered autonomously from the IMU
//! signals (vectors ω̂^g) and from the AS correction signals (vectors ω̂^a) at
//! the same time moments", unit vectors of both to QUEST → Ŝ^Δ, and
//! m_l from the moduli → least squares → m̂.
//!
//! # Model and directions
//! The IMU model is ω_m^g = (1 + m)S^Δ(ω + b^g) (paper eq. 1), ω in B = S = A.
//! With the bias removed, ω̂^g = (1 + m)S^Δ ω̂^a: S^Δ maps A components to G
//! components. In Wahba's problem the G unit vectors are the "body"
//! observations and the A unit vectors the "reference", so QUEST's attitude
//! matrix is S^Δ itself. We return it as `q_g_to_a` (project convention:
//! `q_g_to_a.transform_vector(&v_a) = v_g`, rotation matrix S^Δ) and the
//! misalignment Δ as its rotation vector, S^Δ = exp([Δ×]) ≈ I + [Δ×], the
//! vector of `Calibration::misalignment`. The compensation of the core,
//! î = (1 − m̂)(Ŝ^Δ)ᵀ(ĩ − b̂τ), then takes G back to A.
//!
//! # Scale factor: sign of m_l
//! The paper writes m_l = 1 − ω̂^g_l/ω̂^a_l. Under its own model
//! ω̂^g/ω̂^a = 1 + m, so that expression equals −m: read literally it would
//! estimate −m. We keep the paper's set-and-least-squares procedure with the
//! ratio the model implies, m_l = ω̂^g_l/ω̂^a_l − 1 (exactly m for exact data,
//! no small-m approximation). Note that the paper's compensation factor
//! (1 − m̂) undoes (1 + m) only to first order: (1 − m)(1 + m) = 1 − m², a
//! residual 2.5e-5 (0.0025 %) for m = 0.005 — as large as our scale target;
//! [`CalibrationEstimate::compensation_scale`] gives the exact 1/(1 + m̂).
//!
//! # Where the rate pairs come from (design decision)
//! The paper forms the pairs at the output period T_p. But the AS gives
//! attitudes at 1 Hz with σ_a = 0.33″ per axis: a rate differenced over 1 s
//! has √2·σ_a ≈ 0.47″/s noise on rates of 200–3600″/s, i.e. 1.3e-4…2.6e-3 rad
//! of direction noise per pair, and T_p samples in between carry no new AS
//! information. We therefore recover both rates over a longer baseline
//! [t₁, t₂] of N seconds (default 10 s) between two AS measurements:
//! - ω̂^a = rotvec(Λ̃_a(t₁) ∘ Λ_a(t₂))/(t₂ − t₁) from the AS quaternions (in A);
//! - ω̂^g = rotvec(Λ̃_g(t₁) ∘ Λ_g(t₂))/(t₂ − t₁), Λ_g the integral of the
//!   bias-compensated IMU increments in G, interpolated to the AS times of
//!   validity.
//!
//! These are still rate pairs of the IMU and the AS at the same moments (the
//! mean rate over the same interval, time of validity at its middle), and for
//! a constant-axis rotation S^Δ maps one exactly onto the other (for m = 0
//! for any motion, since Λ_g is then Λ_a seen through S^Δ). Expected
//! precision per pair: σ_dir = σ_m = √2σ_a/(|ω|N), e.g. 2.6e-5 rad (5.3″,
//! 0.0026 %) at 0.5°/s over 10 s, against 2.6e-4 rad for 1-s differences.
//! Consecutive baselines share their end points, so along one constant-rate
//! leg of L seconds the pairs telescope to one end-to-end measurement,
//! √2σ_a/(|ω|L); K legs in varied directions give σ_m ≈ √2σ_a/(|ω|L√K) and
//! σ_Δ ≈ √(3/2)·σ_m per axis. For the paper-like calibration phase (≈ 600 s at
//! 0.5°/s, 10 legs of 60 s) that is ≈ 1.4e-6 (0.00014 %) and ≈ 0.35″, far
//! inside the 0.025 % / 3″ of the paper and the 0.002 % needed for 60°
//! inertial maneuvers (tests below measure it). A baseline is restarted when
//! the rate direction turns by more than `max_direction_change` inside it
//! (the pair would then mix directions; with m ≠ 0 the non-commutative
//! part scales as (1 + m)², not 1 + m), or when an AS or IMU gap occurs.
//!
//! # What limits it: the bias
//! A bias error δb in the compensated increments enters ω̂^g directly: it
//! tilts the pair direction by |δb_⊥|/|ω| and changes m_l by δb_∥/|ω|.
//! 0.02″/s at 0.5°/s is 1.1e-5 rad (2.3″) and 0.0011 %. Varied directions
//! average a constant δb out, but an observer whose bias estimate follows
//! the rate-proportional error (m + [Δ×])ω during a scanning leg (it cannot
//! tell it from bias on one leg) returns exactly the pairs that show no
//! error. The caller must therefore compensate the calibration increments
//! with a bias that does not adapt during the legs (e.g. the 20-s forecast
//! frozen at the start of the calibration phase from a quiet, low-rate
//! interval), not with the running observer estimate.
//!
//! # Bounded memory
//! The accumulator keeps sufficient statistics only: the QUEST attitude
//! profile (B = Σ w ê^g ê^aᵀ and the scatter Σ w ê^a ê^aᵀ) and Σw, Σw m_l,
//! Σw m_l². Weights w_l = (|ω̂^a_l|·N_l)² ∝ 1/σ_l² (rotation angle over the
//! baseline, squared). The pair builder keeps a fixed ring of IMU attitudes
//! (to interpolate at AS times of validity that arrive late) and one pending
//! AS measurement (for those that arrive early). Nothing grows.
//!
//! ```
//! use ads_gateway::estimator::calibration::{CalibrationAccumulator, CalibrationThresholds, RatePair};
//! use nalgebra::{UnitQuaternion, Vector3};
//!
//! let arcsec = std::f64::consts::PI / 648_000.0;
//! let q_g_to_a = UnitQuaternion::from_scaled_axis(Vector3::new(20.0, -25.0, 30.0) * arcsec);
//! let m = 0.005;
//! let mut accumulator = CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
//! for k in 0..30 {
//!     let direction = Vector3::new((k as f64).cos(), (k as f64 * 0.7).sin(), ((k % 3) as f64) - 1.0);
//!     let omega_a = direction.normalize() * 0.5f64.to_radians();
//!     let omega_g = q_g_to_a.transform_vector(&omega_a) * (1.0 + m);
//!     accumulator.add(&RatePair { tov: 10.0 * k as f64, omega_g, omega_a, duration: 10.0 }).unwrap();
//! }
//! let estimate = accumulator.solve().unwrap();
//! assert!((estimate.scale_error - m).abs() < 1e-12);
//! assert!((estimate.misalignment - q_g_to_a.scaled_axis()).norm() < 1e-12);
//! ```

pub mod quest;

use self::quest::{AttitudeProfile, Conditioning, QuestError};
use super::types::Calibration;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::units::ARCSEC;

/// Thresholds of the calibration (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationThresholds {
    /// Pairs with |ω̂^a| below this are not informative (rad/s; default 0.05°/s).
    pub min_rate: f64,
    /// Pairs with |ω̂^a| above this are outside the AS validity (rad/s; default 1°/s,
    /// the astro-correction gate).
    pub max_rate: f64,
    /// A result needs at least this many accepted pairs.
    pub min_pairs: u64,
    /// Smallest eigenvalue of Σ w ê^a ê^aᵀ/Σw (1/3 = isotropic); below it the
    /// rate directions are not varied enough (default 0.05).
    pub min_scatter_eigenvalue: f64,
    /// A pair whose G and A directions differ by more than this is an outlier
    /// (rad; default 0.005 ≈ 17′, two orders above any real misalignment).
    pub max_pair_angle: f64,
    /// A pair with |m_l| above this is an outlier (default 0.05).
    pub max_pair_scale_error: f64,
    /// The result is refused when the 1σ misalignment uncertainty of any axis
    /// exceeds this (rad; default 2″).
    pub max_misalignment_std: f64,
    /// The result is refused when the 1σ uncertainty of m̂ exceeds this
    /// (default 1e-5 = 0.001 %).
    pub max_scale_error_std: f64,
}

impl Default for CalibrationThresholds {
    fn default() -> Self {
        Self {
            min_rate: 0.05f64.to_radians(),
            max_rate: 1.0f64.to_radians(),
            min_pairs: 20,
            min_scatter_eigenvalue: 0.05,
            max_pair_angle: 0.005,
            max_pair_scale_error: 0.05,
            max_misalignment_std: 2.0 * ARCSEC,
            max_scale_error_std: 1e-5,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CalibrationThresholdsError {
    #[error("calibration parameter `{0}` is out of range")]
    OutOfRange(&'static str),
}

impl CalibrationThresholds {
    pub fn validate(&self) -> Result<(), CalibrationThresholdsError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(self.min_rate) {
            return Err(CalibrationThresholdsError::OutOfRange("min_rate"));
        }
        if !(positive(self.max_rate) && self.max_rate > self.min_rate) {
            return Err(CalibrationThresholdsError::OutOfRange("max_rate"));
        }
        if self.min_pairs < 2 {
            return Err(CalibrationThresholdsError::OutOfRange("min_pairs"));
        }
        if !(self.min_scatter_eigenvalue.is_finite()
            && (0.0..=1.0 / 3.0).contains(&self.min_scatter_eigenvalue))
        {
            return Err(CalibrationThresholdsError::OutOfRange(
                "min_scatter_eigenvalue",
            ));
        }
        if !positive(self.max_pair_angle) {
            return Err(CalibrationThresholdsError::OutOfRange("max_pair_angle"));
        }
        if !positive(self.max_pair_scale_error) {
            return Err(CalibrationThresholdsError::OutOfRange(
                "max_pair_scale_error",
            ));
        }
        if !positive(self.max_misalignment_std) {
            return Err(CalibrationThresholdsError::OutOfRange(
                "max_misalignment_std",
            ));
        }
        if !positive(self.max_scale_error_std) {
            return Err(CalibrationThresholdsError::OutOfRange(
                "max_scale_error_std",
            ));
        }
        Ok(())
    }
}

/// One pair of rates at the same moment: ω̂^g (IMU, in G, bias compensated)
/// and ω̂^a (AS, in A), both the mean over `duration` seconds centred on `tov`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RatePair {
    pub tov: f64,
    pub omega_g: Vector3<f64>,
    pub omega_a: Vector3<f64>,
    /// Averaging interval (s): the baseline N, or T_p for instantaneous rates.
    pub duration: f64,
}

/// Why a pair was not accumulated.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PairRejection {
    #[error("non-finite rate or time")]
    NonFinite,
    #[error("averaging interval {0} s is not positive")]
    BadDuration(f64),
    #[error("rate {0} rad/s below the informative threshold")]
    RateTooLow(f64),
    #[error("rate {0} rad/s above the star-tracker validity limit")]
    RateTooHigh(f64),
    #[error("G and A rates disagree: {angle} rad apart, scale {scale_error}")]
    Inconsistent { angle: f64, scale_error: f64 },
}

/// Counts of rejected pairs, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PairRejectionCounts {
    pub non_finite: u64,
    pub bad_duration: u64,
    pub too_slow: u64,
    pub too_fast: u64,
    pub inconsistent: u64,
}

/// Why no calibration result was accepted.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CalibrationRejection {
    #[error("{have} informative pairs, {need} needed")]
    TooFewPairs { have: u64, need: u64 },
    #[error("rate directions not varied enough: scatter eigenvalue {min_scatter_eigenvalue} < {threshold}")]
    IllConditioned {
        min_scatter_eigenvalue: f64,
        threshold: f64,
    },
    #[error("QUEST failed: {0}")]
    Quest(#[from] QuestError),
    #[error("too noisy: misalignment 1σ {misalignment_std} rad, scale 1σ {scale_error_std}")]
    TooNoisy {
        misalignment_std: f64,
        scale_error_std: f64,
    },
}

/// An accepted calibration result with its statistics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationEstimate {
    /// Rotation matrix Ŝ^Δ: `q_g_to_a.transform_vector(&v_a) = v_g`.
    pub q_g_to_a: UnitQuaternion<f64>,
    /// Δ̂, the rotation vector of Ŝ^Δ (rad).
    pub misalignment: Vector3<f64>,
    /// m̂.
    pub scale_error: f64,
    /// 1σ of each component of Δ̂ from the scatter of the pairs (rad).
    pub misalignment_std: Vector3<f64>,
    /// 1σ of m̂ from the scatter of the m_l.
    pub scale_error_std: f64,
    pub pair_count: u64,
    pub conditioning: Conditioning,
    /// Time span of the accepted pairs (s).
    pub first_tov: f64,
    pub last_tov: f64,
}

impl CalibrationEstimate {
    /// Ŝ^Δ (A components → G components).
    pub fn s_delta(&self) -> Matrix3<f64> {
        *self.q_g_to_a.to_rotation_matrix().matrix()
    }

    /// The exact inverse of (1 + m̂): the factor that removes the scale error.
    pub fn compensation_scale(&self) -> f64 {
        1.0 / (1.0 + self.scale_error)
    }

    /// As the core's shared type (accepted at vehicle time `accepted_at`).
    pub fn to_calibration(&self, accepted_at: f64, count: u32) -> Calibration {
        Calibration {
            misalignment: [
                self.misalignment.x,
                self.misalignment.y,
                self.misalignment.z,
            ],
            scale_error: self.scale_error,
            accepted_at,
            count,
        }
    }
}

/// Sufficient statistics of the rate pairs.
#[derive(Debug, Clone)]
pub struct CalibrationAccumulator {
    config: CalibrationThresholds,
    profile: AttitudeProfile,
    /// m_l are accumulated relative to the first one to avoid cancellation.
    scale_shift: Option<f64>,
    scale_weighted_sum: f64,
    scale_weighted_square_sum: f64,
    first_tov: f64,
    last_tov: f64,
    rejected: PairRejectionCounts,
}

impl CalibrationAccumulator {
    pub fn new(config: CalibrationThresholds) -> Result<Self, CalibrationThresholdsError> {
        config.validate()?;
        Ok(Self::new_unchecked(config))
    }

    pub fn config(&self) -> &CalibrationThresholds {
        &self.config
    }

    /// Forgets every pair (after a result was accepted, or on request); the
    /// rejection counters keep counting.
    pub fn clear(&mut self) {
        let config = self.config;
        let rejected = self.rejected;
        *self = Self {
            rejected,
            ..Self::new_unchecked(config)
        };
    }

    fn new_unchecked(config: CalibrationThresholds) -> Self {
        Self {
            config,
            profile: AttitudeProfile::new(),
            scale_shift: None,
            scale_weighted_sum: 0.0,
            scale_weighted_square_sum: 0.0,
            first_tov: f64::NAN,
            last_tov: f64::NAN,
            rejected: PairRejectionCounts::default(),
        }
    }

    pub fn pair_count(&self) -> u64 {
        self.profile.count()
    }

    pub fn rejected(&self) -> &PairRejectionCounts {
        &self.rejected
    }

    /// The QUEST attitude profile accumulated so far.
    pub fn profile(&self) -> &AttitudeProfile {
        &self.profile
    }

    /// Accumulates one pair if it is informative and consistent.
    pub fn add(&mut self, pair: &RatePair) -> Result<(), PairRejection> {
        let verdict = self.check(pair);
        match verdict {
            Err(PairRejection::NonFinite) => self.rejected.non_finite += 1,
            Err(PairRejection::BadDuration(_)) => self.rejected.bad_duration += 1,
            Err(PairRejection::RateTooLow(_)) => self.rejected.too_slow += 1,
            Err(PairRejection::RateTooHigh(_)) => self.rejected.too_fast += 1,
            Err(PairRejection::Inconsistent { .. }) => self.rejected.inconsistent += 1,
            Ok(()) => {}
        }
        verdict?;
        let rate_a = pair.omega_a.norm();
        let scale_error = pair.omega_g.norm() / rate_a - 1.0;
        let weight = (rate_a * pair.duration).powi(2);
        if self
            .profile
            .add(&pair.omega_g, &pair.omega_a, weight)
            .is_err()
        {
            // Unreachable after `check`, but never panic on input.
            self.rejected.non_finite += 1;
            return Err(PairRejection::NonFinite);
        }
        let shift = *self.scale_shift.get_or_insert(scale_error);
        let centred = scale_error - shift;
        self.scale_weighted_sum += weight * centred;
        self.scale_weighted_square_sum += weight * centred * centred;
        if self.first_tov.is_nan() {
            self.first_tov = pair.tov;
        }
        self.last_tov = pair.tov;
        Ok(())
    }

    fn check(&self, pair: &RatePair) -> Result<(), PairRejection> {
        let finite = pair.tov.is_finite()
            && pair.duration.is_finite()
            && pair
                .omega_g
                .iter()
                .chain(pair.omega_a.iter())
                .all(|c| c.is_finite());
        if !finite {
            return Err(PairRejection::NonFinite);
        }
        if pair.duration <= 0.0 {
            return Err(PairRejection::BadDuration(pair.duration));
        }
        let rate_a = pair.omega_a.norm();
        if rate_a < self.config.min_rate {
            return Err(PairRejection::RateTooLow(rate_a));
        }
        if rate_a > self.config.max_rate {
            return Err(PairRejection::RateTooHigh(rate_a));
        }
        let rate_g = pair.omega_g.norm();
        let scale_error = rate_g / rate_a - 1.0;
        let angle = pair.omega_g.angle(&pair.omega_a);
        if !(angle <= self.config.max_pair_angle
            && scale_error.abs() <= self.config.max_pair_scale_error)
        {
            return Err(PairRejection::Inconsistent { angle, scale_error });
        }
        Ok(())
    }

    /// QUEST on the unit vectors and the weighted least-squares m̂, if the data
    /// are numerous, varied and precise enough.
    pub fn solve(&self) -> Result<CalibrationEstimate, CalibrationRejection> {
        let count = self.profile.count();
        if count < self.config.min_pairs {
            return Err(CalibrationRejection::TooFewPairs {
                have: count,
                need: self.config.min_pairs,
            });
        }
        let conditioning = self.profile.conditioning()?;
        if conditioning.min_scatter_eigenvalue < self.config.min_scatter_eigenvalue {
            return Err(CalibrationRejection::IllConditioned {
                min_scatter_eigenvalue: conditioning.min_scatter_eigenvalue,
                threshold: self.config.min_scatter_eigenvalue,
            });
        }
        let solution = self.profile.solve()?;
        // QUEST's q_reference_to_body is q_a_to_g (rotation matrix (S^Δ)ᵀ).
        let q_g_to_a = solution.q_reference_to_body.inverse();
        let misalignment = q_g_to_a.scaled_axis();

        let total_weight = self.profile.total_weight();
        let mean_centred = self.scale_weighted_sum / total_weight;
        let scale_error = self.scale_shift.unwrap_or(0.0) + mean_centred;
        let n = count as f64;
        // Weighted residual variance, unit weight: Σw(m_l − m̂)²/(n − 1).
        let residual =
            (self.scale_weighted_square_sum - mean_centred * self.scale_weighted_sum).max(0.0);
        let scale_error_std = (residual / (n - 1.0) / total_weight).sqrt();

        let misalignment_std = self.misalignment_std(&solution.attitude_matrix(), solution.loss, n);
        let worst_axis = misalignment_std.max();
        if !(worst_axis <= self.config.max_misalignment_std
            && scale_error_std <= self.config.max_scale_error_std)
        {
            return Err(CalibrationRejection::TooNoisy {
                misalignment_std: worst_axis,
                scale_error_std,
            });
        }
        Ok(CalibrationEstimate {
            q_g_to_a,
            misalignment,
            scale_error,
            misalignment_std,
            scale_error_std,
            pair_count: count,
            conditioning,
            first_tov: self.first_tov,
            last_tov: self.last_tov,
        })
    }

    /// QUEST covariance, P = c·[Σw(I − ê^g ê^gᵀ)]⁻¹ with the unit-weight
    /// variance c = 2·loss/(2n − 3) estimated from the Wahba loss (each pair's
    /// direction residual has two degrees of freedom, three are fitted).
    fn misalignment_std(&self, s_delta: &Matrix3<f64>, loss: f64, n: f64) -> Vector3<f64> {
        let total_weight = self.profile.total_weight();
        let body_scatter = s_delta * self.profile.reference_scatter() * s_delta.transpose();
        let information = Matrix3::identity() * total_weight - body_scatter;
        let unit_variance = (2.0 * loss.max(0.0) / (2.0 * n - 3.0)).max(0.0);
        match information.try_inverse() {
            Some(inverse) => inverse
                .diagonal()
                .map(|d| (unit_variance * d.max(0.0)).sqrt()),
            None => Vector3::repeat(f64::INFINITY),
        }
    }
}

/// Configuration of [`RatePairBuilder`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairBuilderConfig {
    /// Baseline N between the two AS measurements of a pair (s; default 10).
    pub baseline: f64,
    /// IMU attitudes kept for AS measurements that arrive late (default 512,
    /// 4 s at 128 Hz).
    pub imu_history_samples: usize,
    /// An IMU time step longer than this is a gap (s; default 0.02).
    pub max_imu_step: f64,
    /// Consecutive AS measurements further apart than this restart the baseline
    /// (s; default 1.5).
    pub max_star_step: f64,
    /// The baseline restarts when the rate direction turns by more than this
    /// within it (rad; default 5°).
    pub max_direction_change: f64,
}

impl Default for PairBuilderConfig {
    fn default() -> Self {
        Self {
            baseline: 10.0,
            imu_history_samples: 512,
            max_imu_step: 0.02,
            max_star_step: 1.5,
            max_direction_change: 5.0f64.to_radians(),
        }
    }
}

/// Counters of the pair builder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PairBuilderCounts {
    pub pairs: u64,
    pub imu_gaps: u64,
    pub star_gaps: u64,
    pub direction_changes: u64,
    /// AS measurements older than the IMU history, or superseded while pending.
    pub stars_dropped: u64,
}

#[derive(Debug, Clone, Copy)]
struct Anchor {
    tov: f64,
    q_inertial_to_a: UnitQuaternion<f64>,
    q_inertial_to_g: UnitQuaternion<f64>,
}

/// Forms long-baseline rate pairs from bias-compensated IMU increments and AS
/// quaternions (see the module doc).
#[derive(Debug, Clone)]
pub struct RatePairBuilder {
    config: PairBuilderConfig,
    imu_times: Box<[f64]>,
    imu_attitudes: Box<[UnitQuaternion<f64>]>,
    /// Index of the oldest stored IMU attitude.
    head: usize,
    len: usize,
    /// Λ_g at the newest IMU sample (integral of the compensated increments).
    q_inertial_to_g: UnitQuaternion<f64>,
    pending_star: Option<(f64, UnitQuaternion<f64>)>,
    anchor: Option<Anchor>,
    previous_star: Option<(f64, UnitQuaternion<f64>)>,
    /// Rate of the first AS interval of the current baseline (in A).
    anchor_direction: Option<Vector3<f64>>,
    counts: PairBuilderCounts,
}

#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PairBuilderConfigError {
    #[error("pair builder parameter `{0}` is out of range")]
    OutOfRange(&'static str),
}

impl RatePairBuilder {
    pub fn new(config: PairBuilderConfig) -> Result<Self, PairBuilderConfigError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(config.baseline) {
            return Err(PairBuilderConfigError::OutOfRange("baseline"));
        }
        if config.imu_history_samples < 2 {
            return Err(PairBuilderConfigError::OutOfRange("imu_history_samples"));
        }
        if !positive(config.max_imu_step) {
            return Err(PairBuilderConfigError::OutOfRange("max_imu_step"));
        }
        if !positive(config.max_star_step) {
            return Err(PairBuilderConfigError::OutOfRange("max_star_step"));
        }
        if !positive(config.max_direction_change) {
            return Err(PairBuilderConfigError::OutOfRange("max_direction_change"));
        }
        let capacity = config.imu_history_samples;
        Ok(Self {
            config,
            imu_times: vec![0.0; capacity].into_boxed_slice(),
            imu_attitudes: vec![UnitQuaternion::identity(); capacity].into_boxed_slice(),
            head: 0,
            len: 0,
            q_inertial_to_g: UnitQuaternion::identity(),
            pending_star: None,
            anchor: None,
            previous_star: None,
            anchor_direction: None,
            counts: PairBuilderCounts::default(),
        })
    }

    pub fn counts(&self) -> &PairBuilderCounts {
        &self.counts
    }

    /// Forgets the IMU history and the current baseline (IMU failure, re-init).
    pub fn reset(&mut self) {
        self.head = 0;
        self.len = 0;
        self.q_inertial_to_g = UnitQuaternion::identity();
        self.pending_star = None;
        self.restart_baseline();
    }

    fn restart_baseline(&mut self) {
        self.anchor = None;
        self.previous_star = None;
        self.anchor_direction = None;
    }

    /// Adds one IMU increment over (previous tov, `tov`], already compensated
    /// for the bias (rad, in G). Returns a pair when a pending AS measurement
    /// becomes covered and completes a baseline.
    pub fn push_imu(&mut self, tov: f64, dtheta_g: &Vector3<f64>) -> Option<RatePair> {
        if !(tov.is_finite() && dtheta_g.iter().all(|c| c.is_finite())) {
            self.counts.imu_gaps += 1;
            self.reset();
            return None;
        }
        match self.newest_imu_time() {
            Some(previous) if !(tov > previous && tov - previous <= self.config.max_imu_step) => {
                self.counts.imu_gaps += 1;
                self.reset();
                // The new sample only marks the start of the new history.
                self.store_imu(tov, UnitQuaternion::identity());
                return None;
            }
            Some(_) => {
                self.q_inertial_to_g *= UnitQuaternion::from_scaled_axis(*dtheta_g);
                self.q_inertial_to_g.renormalize_fast();
            }
            None => {
                // The first sample starts the history; its increment lies before it.
            }
        }
        let q = self.q_inertial_to_g;
        self.store_imu(tov, q);
        match self.pending_star {
            Some((star_tov, _)) if star_tov <= tov => {
                let (star_tov, q_star) = self.pending_star.take()?;
                self.process_star(star_tov, &q_star)
            }
            _ => None,
        }
    }

    /// Adds one valid AS measurement (I → A). Returns a pair when it completes
    /// a baseline.
    pub fn push_star(
        &mut self,
        tov: f64,
        q_inertial_to_a: &UnitQuaternion<f64>,
    ) -> Option<RatePair> {
        if !tov.is_finite() {
            self.counts.stars_dropped += 1;
            return None;
        }
        match self.newest_imu_time() {
            Some(newest) if tov > newest => {
                if self.pending_star.replace((tov, *q_inertial_to_a)).is_some() {
                    self.counts.stars_dropped += 1;
                }
                None
            }
            _ => self.process_star(tov, q_inertial_to_a),
        }
    }

    fn process_star(
        &mut self,
        tov: f64,
        q_inertial_to_a: &UnitQuaternion<f64>,
    ) -> Option<RatePair> {
        let Some(q_inertial_to_g) = self.imu_attitude_at(tov) else {
            self.counts.stars_dropped += 1;
            return None;
        };
        if let Some((previous_tov, q_previous)) = self.previous_star {
            let step = tov - previous_tov;
            if !(step > 0.0 && step <= self.config.max_star_step) {
                self.counts.star_gaps += 1;
                self.restart_baseline();
            } else if self.direction_changed(step, &q_previous, q_inertial_to_a) {
                self.counts.direction_changes += 1;
                self.restart_baseline();
            }
        }
        self.previous_star = Some((tov, *q_inertial_to_a));
        let Some(anchor) = self.anchor else {
            self.anchor = Some(Anchor {
                tov,
                q_inertial_to_a: *q_inertial_to_a,
                q_inertial_to_g,
            });
            return None;
        };
        let duration = tov - anchor.tov;
        if duration < self.config.baseline - 1e-3 {
            return None;
        }
        let omega_a = (anchor.q_inertial_to_a.inverse() * q_inertial_to_a).scaled_axis() / duration;
        let omega_g = (anchor.q_inertial_to_g.inverse() * q_inertial_to_g).scaled_axis() / duration;
        self.anchor = Some(Anchor {
            tov,
            q_inertial_to_a: *q_inertial_to_a,
            q_inertial_to_g,
        });
        self.anchor_direction = None;
        self.counts.pairs += 1;
        Some(RatePair {
            tov: anchor.tov + 0.5 * duration,
            omega_g,
            omega_a,
            duration,
        })
    }

    /// Compares the rate of the AS interval just completed with the first
    /// interval of the baseline.
    fn direction_changed(
        &mut self,
        step: f64,
        q_previous: &UnitQuaternion<f64>,
        q_current: &UnitQuaternion<f64>,
    ) -> bool {
        let interval_rate = (q_previous.inverse() * q_current).scaled_axis() / step;
        match self.anchor_direction {
            None => {
                self.anchor_direction = Some(interval_rate);
                false
            }
            Some(first) => first.angle(&interval_rate) > self.config.max_direction_change,
        }
    }

    /// Λ_g at `tov`, interpolated inside the IMU sample that contains it
    /// (constant rate within one sample).
    fn imu_attitude_at(&self, tov: f64) -> Option<UnitQuaternion<f64>> {
        let capacity = self.imu_times.len();
        let slot = |i: usize| (self.head + i) % capacity;
        if self.len == 0 || tov < self.imu_times[self.head] {
            return None;
        }
        for i in (1..self.len).rev() {
            let (earlier, later) = (slot(i - 1), slot(i));
            if tov >= self.imu_times[earlier] {
                let (t0, t1) = (self.imu_times[earlier], self.imu_times[later]);
                let fraction = ((tov - t0) / (t1 - t0)).clamp(0.0, 1.0);
                let q0 = self.imu_attitudes[earlier];
                let increment = (q0.inverse() * self.imu_attitudes[later]).scaled_axis();
                return Some(q0 * UnitQuaternion::from_scaled_axis(increment * fraction));
            }
        }
        // tov equals the oldest stored time.
        Some(self.imu_attitudes[self.head])
    }

    fn store_imu(&mut self, tov: f64, q: UnitQuaternion<f64>) {
        let capacity = self.imu_times.len();
        if self.len == capacity {
            self.head = (self.head + 1) % capacity;
            self.len -= 1;
        }
        let slot = (self.head + self.len) % capacity;
        self.imu_times[slot] = tov;
        self.imu_attitudes[slot] = q;
        self.len += 1;
    }

    fn newest_imu_time(&self) -> Option<f64> {
        (self.len > 0).then(|| self.imu_times[(self.head + self.len - 1) % self.imu_times.len()])
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const T_Q: f64 = 1.0 / 128.0;
    const DEG: f64 = std::f64::consts::PI / 180.0;

    fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    fn gaussian_vector(rng: &mut ChaCha8Rng) -> Vector3<f64> {
        Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng))
    }

    fn random_unit(rng: &mut ChaCha8Rng) -> Vector3<f64> {
        loop {
            let v = gaussian_vector(rng);
            if v.norm() > 1e-3 {
                return v.normalize();
            }
        }
    }

    fn truth_misalignment() -> Vector3<f64> {
        Vector3::new(22.0, -27.0, 18.0) * ARCSEC
    }

    /// Constant-rate scanning legs of `leg` seconds, directions random; the
    /// leg changes fall on the IMU grid.
    struct Scenario {
        legs: Vec<Vector3<f64>>,
        leg: f64,
    }

    impl Scenario {
        fn new(rng: &mut ChaCha8Rng, count: usize, leg: f64) -> Self {
            let legs = (0..count)
                .map(|_| random_unit(rng) * rng.random_range(0.2..0.9) * DEG)
                .collect();
            Self { legs, leg }
        }

        fn duration(&self) -> f64 {
            self.legs.len() as f64 * self.leg
        }

        fn leg_start(&self, k: usize) -> f64 {
            k as f64 * self.leg
        }

        /// Λ(t) for the piecewise-constant body rate, exactly.
        fn attitude(&self, t: f64) -> UnitQuaternion<f64> {
            let mut q = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.2, 0.1));
            q *= UnitQuaternion::from_scaled_axis(self.rate_integral_from_zero_per_leg(t));
            q
        }

        /// Rotation vector of the whole motion up to t, composed leg by leg.
        fn rate_integral_from_zero_per_leg(&self, t: f64) -> Vector3<f64> {
            let mut q = UnitQuaternion::identity();
            for (k, omega) in self.legs.iter().enumerate() {
                let start = self.leg_start(k);
                let end = self.leg_start(k + 1);
                let dt = t.min(end) - start;
                if dt <= 0.0 {
                    break;
                }
                q *= UnitQuaternion::from_scaled_axis(omega * dt);
            }
            q.scaled_axis()
        }

        /// ∫ω over (t0, t1], split at the leg boundaries inside it.
        fn rate_integral(&self, t0: f64, t1: f64) -> Vector3<f64> {
            let mut integral = Vector3::zeros();
            for (k, omega) in self.legs.iter().enumerate() {
                let start = self.leg_start(k).max(t0);
                let end = if k + 1 == self.legs.len() {
                    t1
                } else {
                    self.leg_start(k + 1).min(t1)
                };
                if end > start {
                    integral += omega * (end - start);
                }
            }
            integral
        }
    }

    struct Sensors {
        star_noise: f64,
        imu_noise: f64,
        star_period: f64,
        /// AS time of validity offset against the IMU grid (s).
        star_phase: f64,
        /// AS latency behind the IMU stream (s).
        star_latency: f64,
    }

    fn run_builder(
        scenario: &Scenario,
        sensors: &Sensors,
        m: f64,
        q_g_to_a: &UnitQuaternion<f64>,
        rng: &mut ChaCha8Rng,
        builder_config: PairBuilderConfig,
    ) -> (CalibrationAccumulator, RatePairBuilder) {
        let mut builder = RatePairBuilder::new(builder_config).unwrap();
        let mut accumulator =
            CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
        let mut next_star = sensors.star_phase;
        let mut stars_due: Vec<(f64, UnitQuaternion<f64>)> = Vec::new();
        let samples = (scenario.duration() / T_Q).round() as u64;
        for s in 0..=samples {
            let t = s as f64 * T_Q;
            let exact = if s == 0 {
                Vector3::zeros()
            } else {
                scenario.rate_integral(t - T_Q, t)
            };
            let dtheta_g = q_g_to_a.transform_vector(&exact) * (1.0 + m)
                + gaussian_vector(rng) * sensors.imu_noise;
            if let Some(pair) = builder.push_imu(t, &dtheta_g) {
                let _ = accumulator.add(&pair);
            }
            // Stars are made up to 1 s ahead so that a negative latency can
            // deliver them before the IMU has reached their time of validity.
            while next_star <= t + 1.0 {
                let noise =
                    UnitQuaternion::from_scaled_axis(gaussian_vector(rng) * sensors.star_noise);
                stars_due.push((next_star, scenario.attitude(next_star) * noise));
                next_star += sensors.star_period;
            }
            // Deliver the stars whose latency has elapsed.
            while let Some(&(star_tov, q)) = stars_due.first() {
                if star_tov + sensors.star_latency > t {
                    break;
                }
                stars_due.remove(0);
                if let Some(pair) = builder.push_star(star_tov, &q) {
                    let _ = accumulator.add(&pair);
                }
            }
        }
        (accumulator, builder)
    }

    #[test]
    fn exact_pairs_recover_misalignment_and_scale_to_1e_9() {
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let q_g_to_a = UnitQuaternion::from_scaled_axis(truth_misalignment());
        let m = 0.005;
        let mut accumulator =
            CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
        for k in 0..40 {
            let omega_a = random_unit(&mut rng) * rng.random_range(0.1..0.9) * DEG;
            let omega_g = q_g_to_a.transform_vector(&omega_a) * (1.0 + m);
            accumulator
                .add(&RatePair {
                    tov: k as f64 * 10.0,
                    omega_g,
                    omega_a,
                    duration: 10.0,
                })
                .unwrap();
        }
        let estimate = accumulator.solve().unwrap();
        assert_abs_diff_eq!(estimate.misalignment, truth_misalignment(), epsilon = 1e-9);
        assert_abs_diff_eq!(estimate.scale_error, m, epsilon = 1e-9);
        assert_abs_diff_eq!(
            estimate.compensation_scale() * (1.0 + m),
            1.0,
            epsilon = 1e-12
        );
        // S^Δ = exp([Δ×]) maps A to G and is I + [Δ×] to first order.
        let delta = truth_misalignment();
        let exact = *nalgebra::Rotation3::new(delta).matrix();
        assert_abs_diff_eq!(estimate.s_delta(), exact, epsilon = 1e-12);
        let first_order = Matrix3::identity() + delta.cross_matrix();
        assert_abs_diff_eq!(
            estimate.s_delta(),
            first_order,
            epsilon = delta.norm_squared()
        );
        assert!(estimate.s_delta()[(0, 1)] < 0.0 && delta.z > 0.0);
        let calibration = estimate.to_calibration(123.0, 1);
        assert_abs_diff_eq!(calibration.misalignment[1], delta.y, epsilon = 1e-9);
        assert_eq!(calibration.count, 1);
    }

    #[test]
    fn exact_sensors_through_the_builder_recover_to_1e_9() {
        // Legs aligned with the baselines, AS at 1 Hz off the IMU grid and late.
        let mut rng = ChaCha8Rng::seed_from_u64(32);
        let scenario = Scenario::new(&mut rng, 30, 20.0);
        let sensors = Sensors {
            star_noise: 0.0,
            imu_noise: 0.0,
            star_period: 1.0,
            star_phase: 0.0,
            star_latency: 0.3,
        };
        let q_g_to_a = UnitQuaternion::from_scaled_axis(truth_misalignment());
        let (accumulator, builder) = run_builder(
            &scenario,
            &sensors,
            0.005,
            &q_g_to_a,
            &mut rng,
            PairBuilderConfig::default(),
        );
        assert_eq!(builder.counts().pairs, 59);
        let estimate = accumulator.solve().unwrap();
        assert_abs_diff_eq!(estimate.misalignment, truth_misalignment(), epsilon = 1e-9);
        assert_abs_diff_eq!(estimate.scale_error, 0.005, epsilon = 1e-9);
    }

    #[test]
    fn stars_ahead_of_the_imu_and_between_samples_are_interpolated() {
        // AS 0.3 s *ahead* of the IMU stream (held pending) and 1/300 s off the
        // IMU grid (interpolated inside a sample). With m = 0 the IMU attitude
        // is the AS attitude seen through S^Δ for any motion, so even the
        // baselines that straddle a leg change by 1/300 s are exact.
        let mut rng = ChaCha8Rng::seed_from_u64(33);
        let scenario = Scenario::new(&mut rng, 30, 20.0);
        let sensors = Sensors {
            star_noise: 0.0,
            imu_noise: 0.0,
            star_period: 1.0,
            star_phase: 1.0 / 300.0,
            star_latency: -0.3,
        };
        let q_g_to_a = UnitQuaternion::from_scaled_axis(truth_misalignment());
        let (accumulator, builder) = run_builder(
            &scenario,
            &sensors,
            0.0,
            &q_g_to_a,
            &mut rng,
            PairBuilderConfig::default(),
        );
        assert_eq!(builder.counts().pairs, 59);
        assert_eq!(builder.counts().stars_dropped, 0);
        let estimate = accumulator.solve().unwrap();
        assert_abs_diff_eq!(estimate.misalignment, truth_misalignment(), epsilon = 1e-9);
        assert_abs_diff_eq!(estimate.scale_error, 0.0, epsilon = 1e-9);
    }

    #[test]
    fn paper_scenario_noise_meets_the_targets() {
        // AS 0.33″ per axis at 1 Hz, IMU 0.001″ per sample at 128 Hz, 10 legs of
        // 60 s (600 s) at 0.2–0.9°/s, m = 0.005, Δ ≈ 20–30″. Several seeds: the
        // errors stay far inside 3″ / 0.025 % (and inside 0.002 %), and the
        // reported 1σ are consistent with the errors.
        let q_g_to_a = UnitQuaternion::from_scaled_axis(truth_misalignment());
        let m = 0.005;
        let mut normalized_squares = Vec::new();
        let (mut delta_squares, mut scale_squares) = (Vec::new(), Vec::new());
        for seed in 0..6 {
            let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
            let scenario = Scenario::new(&mut rng, 10, 60.0);
            let sensors = Sensors {
                star_noise: 0.33 * ARCSEC,
                imu_noise: 0.001 * ARCSEC,
                star_period: 1.0,
                star_phase: 0.37,
                star_latency: 0.2,
            };
            let (accumulator, _) = run_builder(
                &scenario,
                &sensors,
                m,
                &q_g_to_a,
                &mut rng,
                PairBuilderConfig::default(),
            );
            let estimate = accumulator.solve().unwrap();
            let delta_error = (estimate.misalignment - truth_misalignment()) / ARCSEC;
            let scale_error_pct = (estimate.scale_error - m) * 100.0;
            eprintln!(
                "seed {seed}: Δ error {:.3?}″ (1σ {:.3?}″), m error {:.6}% (1σ {:.6}%), {} pairs",
                delta_error.as_slice(),
                (estimate.misalignment_std / ARCSEC).as_slice(),
                scale_error_pct,
                estimate.scale_error_std * 100.0,
                estimate.pair_count
            );
            for axis in 0..3 {
                // Paper parity: 3″ per axis.
                assert!(delta_error[axis].abs() < 3.0, "Δ error {delta_error:?}″");
                delta_squares.push(delta_error[axis].powi(2));
                normalized_squares
                    .push((delta_error[axis] * ARCSEC / estimate.misalignment_std[axis]).powi(2));
            }
            // What 60° inertial maneuvers need: 0.002 % (paper: 0.025 %).
            assert!(scale_error_pct.abs() < 0.002, "m error {scale_error_pct}%");
            scale_squares.push(scale_error_pct.powi(2));
            normalized_squares
                .push(((estimate.scale_error - m) / estimate.scale_error_std).powi(2));
        }
        // Against the module doc's prediction for 10 legs of ≈ 0.55°/s × 60 s:
        // σ_Δ ≈ 0.3″ per axis, σ_m ≈ 0.00012 %. The bounds leave room for the
        // 18 (6) samples' statistical spread of the RMS.
        let rms = |v: &[f64]| (v.iter().sum::<f64>() / v.len() as f64).sqrt();
        let (delta_rms, scale_rms) = (rms(&delta_squares), rms(&scale_squares));
        eprintln!("RMS over seeds: Δ {delta_rms:.3}″, m {scale_rms:.6}%");
        assert!(delta_rms < 0.5, "Δ RMS {delta_rms}″");
        assert!(scale_rms < 0.0003, "m RMS {scale_rms}%");
        // The 1σ figures are not optimistic: mean normalised square error
        // below 1 (≈ 1 for honest figures; they are pessimistic because
        // consecutive pairs share their end points, see the module doc).
        let mean = normalized_squares.iter().sum::<f64>() / normalized_squares.len() as f64;
        eprintln!("mean normalised squared error {mean:.3}");
        assert!(mean < 1.0, "1σ figures too optimistic: {mean}");
    }

    /// Smooth motion: legs whose rate vector also turns slowly (0.15°/s), joined
    /// by 6-s C² (quintic smoothstep) blends; truth by RK4 on Λ̇ = ½Λ∘ω, IMU
    /// increments by Simpson quadrature of the measured rate.
    #[test]
    fn smooth_turning_motion_with_paper_noise_meets_the_targets() {
        let q_g_to_a = UnitQuaternion::from_scaled_axis(truth_misalignment());
        let m = 0.005;
        let mut rng = ChaCha8Rng::seed_from_u64(200);
        let legs: Vec<(Vector3<f64>, Vector3<f64>)> = (0..12)
            .map(|_| {
                let rate = random_unit(&mut rng) * rng.random_range(0.3..0.9) * DEG;
                (rate, random_unit(&mut rng))
            })
            .collect();
        let (leg, blend, turn_rate) = (60.0, 6.0, 0.15 * DEG);
        let leg_rate = |k: usize, t: f64| -> Vector3<f64> {
            let (rate, turn_axis) = legs[k.min(legs.len() - 1)];
            UnitQuaternion::from_scaled_axis(turn_axis * (turn_rate * (t - k as f64 * leg)))
                .transform_vector(&rate)
        };
        let rate = |t: f64| -> Vector3<f64> {
            let k = (t / leg) as usize;
            let into = t - k as f64 * leg;
            if k == 0 || into >= blend {
                return leg_rate(k, t);
            }
            let x = into / blend;
            let smooth = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
            leg_rate(k - 1, t) * (1.0 - smooth) + leg_rate(k, t) * smooth
        };
        let substeps = 8;
        let h = T_Q / substeps as f64;
        let mut q = *UnitQuaternion::from_scaled_axis(Vector3::new(0.1, 0.2, -0.3)).quaternion();
        let mut builder = RatePairBuilder::new(PairBuilderConfig::default()).unwrap();
        let mut accumulator =
            CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
        let samples = (legs.len() as f64 * leg / T_Q) as u64;
        for s in 0..=samples {
            let t = s as f64 * T_Q;
            let mut increment = Vector3::zeros();
            if s > 0 {
                let t0 = t - T_Q;
                for k in 0..substeps {
                    let a = t0 + k as f64 * h;
                    // Simpson on each substep for ∫ω; RK4 for Λ.
                    increment += (rate(a) + rate(a + h / 2.0) * 4.0 + rate(a + h)) * (h / 6.0);
                    let f = |t: f64, q: &nalgebra::Quaternion<f64>| {
                        q * nalgebra::Quaternion::from_imag(rate(t)) * 0.5
                    };
                    let k1 = f(a, &q);
                    let k2 = f(a + h / 2.0, &(q + k1 * (h / 2.0)));
                    let k3 = f(a + h / 2.0, &(q + k2 * (h / 2.0)));
                    let k4 = f(a + h, &(q + k3 * h));
                    q += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
                }
                q = q.normalize();
            }
            let dtheta_g = q_g_to_a.transform_vector(&increment) * (1.0 + m)
                + gaussian_vector(&mut rng) * (0.001 * ARCSEC);
            if let Some(pair) = builder.push_imu(t, &dtheta_g) {
                let _ = accumulator.add(&pair);
            }
            if s % 128 == 0 {
                let noise =
                    UnitQuaternion::from_scaled_axis(gaussian_vector(&mut rng) * (0.33 * ARCSEC));
                let q_star = UnitQuaternion::from_quaternion(q) * noise;
                if let Some(pair) = builder.push_star(t, &q_star) {
                    let _ = accumulator.add(&pair);
                }
            }
        }
        let estimate = accumulator.solve().unwrap();
        let delta_error = (estimate.misalignment - truth_misalignment()) / ARCSEC;
        let scale_error_pct = (estimate.scale_error - m) * 100.0;
        eprintln!(
            "smooth: Δ error {:.3?}″ (1σ {:.3?}″), m error {:.6}% (1σ {:.6}%), {} pairs, {:?}",
            delta_error.as_slice(),
            (estimate.misalignment_std / ARCSEC).as_slice(),
            scale_error_pct,
            estimate.scale_error_std * 100.0,
            estimate.pair_count,
            builder.counts()
        );
        for axis in 0..3 {
            assert!(delta_error[axis].abs() < 3.0 * estimate.misalignment_std[axis] / ARCSEC);
        }
        assert!(scale_error_pct.abs() < 3.0 * estimate.scale_error_std * 100.0);
        assert!(scale_error_pct.abs() < 0.002);
    }

    #[test]
    fn residual_bias_maps_into_the_result_as_predicted() {
        // A constant 0.02″/s bias error along +x, legs along x, y and z in turn
        // at 0.5°/s: the x legs see δb ∥ ω (a scale error δb/|ω| = 1.1e-5),
        // the y and z legs are tilted by δb/|ω|.
        let delta_b = Vector3::new(0.02, 0.0, 0.0) * ARCSEC;
        let rate = 0.5 * DEG;
        let q_g_to_a = UnitQuaternion::identity();
        let mut accumulator =
            CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
        for k in 0..60 {
            let axis = [Vector3::x(), Vector3::y(), Vector3::z()][k % 3];
            let omega_a = axis * rate;
            let omega_g = q_g_to_a.transform_vector(&omega_a) + delta_b;
            accumulator
                .add(&RatePair {
                    tov: k as f64 * 10.0,
                    omega_g,
                    omega_a,
                    duration: 10.0,
                })
                .unwrap();
        }
        let estimate = accumulator.solve().unwrap();
        // Only the x legs see δb ∥ ω: m error δb/|ω| on a third of the weight.
        assert_abs_diff_eq!(estimate.scale_error, delta_b.x / rate / 3.0, epsilon = 1e-9);
        // The y and z legs are tilted about z and y by δb/|ω|; QUEST averages.
        let tilt = delta_b.x / rate;
        assert!(estimate.misalignment.norm() > 0.2 * tilt);
        assert!(estimate.misalignment.norm() < tilt);
    }

    #[test]
    fn uninformative_and_inconsistent_pairs_are_rejected_and_counted() {
        let mut accumulator =
            CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
        let slow = Vector3::x() * 0.01 * DEG;
        let fast = Vector3::x() * 2.0 * DEG;
        let normal = Vector3::y() * 0.5 * DEG;
        let pair = |omega_g: Vector3<f64>, omega_a: Vector3<f64>| RatePair {
            tov: 0.0,
            omega_g,
            omega_a,
            duration: 10.0,
        };
        assert!(matches!(
            accumulator.add(&pair(slow, slow)),
            Err(PairRejection::RateTooLow(_))
        ));
        assert!(matches!(
            accumulator.add(&pair(fast, fast)),
            Err(PairRejection::RateTooHigh(_))
        ));
        assert!(matches!(
            accumulator.add(&pair(normal * 1.2, normal)),
            Err(PairRejection::Inconsistent { .. })
        ));
        assert!(matches!(
            accumulator.add(&pair(Vector3::z() * 0.5 * DEG, normal)),
            Err(PairRejection::Inconsistent { .. })
        ));
        assert_eq!(
            accumulator.add(&pair(Vector3::new(f64::NAN, 0.0, 0.0), normal)),
            Err(PairRejection::NonFinite)
        );
        assert_eq!(
            accumulator.add(&RatePair {
                duration: 0.0,
                ..pair(normal, normal)
            }),
            Err(PairRejection::BadDuration(0.0))
        );
        assert_eq!(accumulator.pair_count(), 0);
        assert_eq!(
            *accumulator.rejected(),
            PairRejectionCounts {
                non_finite: 1,
                bad_duration: 1,
                too_slow: 1,
                too_fast: 1,
                inconsistent: 2
            }
        );
    }

    #[test]
    fn too_few_pairs_or_planar_directions_are_typed_rejections() {
        let mut accumulator =
            CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
        let add = |accumulator: &mut CalibrationAccumulator, direction: Vector3<f64>| {
            let omega = direction.normalize() * 0.5 * DEG;
            accumulator
                .add(&RatePair {
                    tov: 0.0,
                    omega_g: omega,
                    omega_a: omega,
                    duration: 10.0,
                })
                .unwrap();
        };
        for k in 0..10 {
            add(
                &mut accumulator,
                Vector3::new((k as f64).cos(), (k as f64).sin(), 0.0),
            );
        }
        assert_eq!(
            accumulator.solve(),
            Err(CalibrationRejection::TooFewPairs { have: 10, need: 20 })
        );
        for k in 10..40 {
            add(
                &mut accumulator,
                Vector3::new((k as f64).cos(), (k as f64).sin(), 0.0),
            );
        }
        assert!(matches!(
            accumulator.solve(),
            Err(CalibrationRejection::IllConditioned { .. })
        ));
        for k in 0..20 {
            add(&mut accumulator, Vector3::new(0.0, (k as f64).cos(), 1.0));
        }
        assert!(accumulator.solve().is_ok());
        accumulator.clear();
        assert_eq!(accumulator.pair_count(), 0);
    }

    #[test]
    fn noisy_pairs_beyond_the_precision_limits_are_refused() {
        let mut rng = ChaCha8Rng::seed_from_u64(34);
        let mut accumulator =
            CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
        for k in 0..40 {
            let omega_a = random_unit(&mut rng) * 0.1 * DEG;
            // 1e-4 rad of direction noise per pair (≈ 20″).
            let omega_g = omega_a + gaussian_vector(&mut rng) * (1e-4 * 0.1 * DEG);
            accumulator
                .add(&RatePair {
                    tov: k as f64,
                    omega_g,
                    omega_a,
                    duration: 10.0,
                })
                .unwrap();
        }
        assert!(matches!(
            accumulator.solve(),
            Err(CalibrationRejection::TooNoisy { .. })
        ));
    }

    #[test]
    fn gaps_and_turns_restart_the_baseline() {
        let mut builder = RatePairBuilder::new(PairBuilderConfig::default()).unwrap();
        let omega = Vector3::z() * 0.5 * DEG;
        let mut pairs = 0;
        let mut t = 0.0;
        let mut q = UnitQuaternion::identity();
        // 25 s about z, then a turn to x for 25 s, with an IMU gap at 40 s.
        for s in 0..(50 * 128) {
            t = s as f64 * T_Q;
            let rate = if t < 25.0 {
                omega
            } else {
                Vector3::x() * 0.5 * DEG
            };
            if s > 0 {
                q *= UnitQuaternion::from_scaled_axis(rate * T_Q);
            }
            let skip = (40.0..40.1).contains(&t);
            if !skip && builder.push_imu(t, &(rate * T_Q)).is_some() {
                pairs += 1;
            }
            if s % 128 == 0 && builder.push_star(t, &q).is_some() {
                pairs += 1;
            }
        }
        let counts = *builder.counts();
        assert_eq!(counts.imu_gaps, 1);
        assert!(counts.direction_changes >= 1);
        // 0–20 s: two pairs; the turn at 25 s and the gap at 40 s leave 26–36 only.
        assert_eq!(pairs, 3, "{counts:?} at t = {t}");
        assert_eq!(counts.pairs, 3);
    }

    #[test]
    fn bad_configurations_are_typed_errors() {
        let config = CalibrationThresholds {
            max_rate: 0.0,
            ..CalibrationThresholds::default()
        };
        assert_eq!(
            CalibrationAccumulator::new(config).err(),
            Some(CalibrationThresholdsError::OutOfRange("max_rate"))
        );
        let config = PairBuilderConfig {
            baseline: -1.0,
            ..PairBuilderConfig::default()
        };
        assert_eq!(
            RatePairBuilder::new(config).err(),
            Some(PairBuilderConfigError::OutOfRange("baseline"))
        );
    }
}
