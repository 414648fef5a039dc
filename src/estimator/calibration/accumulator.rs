//! Accumulation of rate pairs (paper §4): the checks a pair must pass,
//! and the sufficient statistics — QUEST's attitude profile of the unit
//! vectors and the weighted sums of m_l = |ω̂^g|/|ω̂^a| − 1 — from which
//! [`CalibrationAccumulator::solve`] forms Ŝ^Δ and m̂ by least squares.

use super::acceptance::{
    CalibrationEstimate, CalibrationRejection, CalibrationThresholds, CalibrationThresholdsError,
};
use super::pair_builder::RatePair;
use super::quest::AttitudeProfile;
use nalgebra::{Matrix3, Vector3};

/// Why a pair was not accumulated.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PairRejection {
    #[error("non-finite rate or time")]
    /// Non-finite rate or time.
    NonFinite,
    #[error("averaging interval {0} s is not positive")]
    /// Non-positive averaging interval (s).
    BadDuration(f64),
    #[error("rate {0} rad/s below the informative threshold")]
    /// |ω̂^a| below `min_rate` (rad/s).
    RateTooLow(f64),
    #[error("rate {0} rad/s above the star-tracker validity limit")]
    /// |ω̂^a| above `max_rate` (rad/s).
    RateTooHigh(f64),
    #[error("G and A rates disagree: {angle} rad apart, scale {scale_error}")]
    /// The G and A rates disagree beyond any plausible calibration error.
    Inconsistent {
        /// Angle between the two rates (rad).
        angle: f64,
        /// m_l of the pair.
        scale_error: f64,
    },
}

/// Counts of rejected pairs, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PairRejectionCounts {
    /// Non-finite pairs.
    pub non_finite: u64,
    /// Pairs with a non-positive interval.
    pub bad_duration: u64,
    /// Pairs below the informative rate.
    pub too_slow: u64,
    /// Pairs above the star-tracker validity limit.
    pub too_fast: u64,
    /// Pairs whose rates disagree.
    pub inconsistent: u64,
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
    /// An empty accumulator; the thresholds are checked.
    pub fn new(config: CalibrationThresholds) -> Result<Self, CalibrationThresholdsError> {
        config.validate()?;
        Ok(Self::new_unchecked(config))
    }

    /// Its thresholds.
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

    /// Pairs accumulated.
    pub fn pair_count(&self) -> u64 {
        self.profile.count()
    }

    /// Pairs refused, by reason.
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
