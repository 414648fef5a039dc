//! Acceptance of a calibration result (paper §4: only informative data
//! count): the thresholds a pair and a solution must meet, why a solution
//! is refused, and the accepted estimate with its 1σ.

use super::head_alignment::ALIGNED_HEADS;
use super::quest::{Conditioning, QuestError};
use crate::estimator::types::Calibration;
use crate::units::ARCSEC;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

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
/// Thresholds out of range.
pub enum CalibrationThresholdsError {
    #[error("calibration parameter `{0}` is out of range")]
    /// The named threshold is out of its range.
    OutOfRange(&'static str),
}

impl CalibrationThresholds {
    /// Check every threshold.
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

/// Why no calibration result was accepted.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CalibrationRejection {
    #[error("{have} informative pairs, {need} needed")]
    /// Not enough accepted pairs yet.
    TooFewPairs {
        /// Pairs accumulated.
        have: u64,
        /// `min_pairs`.
        need: u64,
    },
    #[error("rate directions not varied enough: scatter eigenvalue {min_scatter_eigenvalue} < {threshold}")]
    /// The rate directions are too nearly planar or parallel.
    IllConditioned {
        /// Smallest eigenvalue of the direction scatter.
        min_scatter_eigenvalue: f64,
        /// `min_scatter_eigenvalue`.
        threshold: f64,
    },
    #[error("QUEST failed: {0}")]
    /// QUEST itself failed.
    Quest(#[from] QuestError),
    #[error("too noisy: misalignment 1σ {misalignment_std} rad, scale 1σ {scale_error_std}")]
    /// The result is less precise than the thresholds.
    TooNoisy {
        /// Worst 1σ misalignment component (rad).
        misalignment_std: f64,
        /// 1σ of m̂.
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
    /// Pairs behind the result.
    pub pair_count: u64,
    /// Conditioning of the attitude profile.
    pub conditioning: Conditioning,
    /// Time span of the accepted pairs (s).
    pub first_tov: f64,
    /// Time of the newest pair (s).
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
            uncertainty: Some(crate::estimator::types::CalibrationUncertainty {
                misalignment_sigma: self.misalignment_std.into(),
                scale_error_sigma: self.scale_error_std,
                worst_sigma: self.misalignment_std.max().max(self.scale_error_std),
                gyro_matrix_sigma: None,
            }),
            gyro_matrix: None,
            head_mounting: [None; ALIGNED_HEADS],
        }
    }
}
