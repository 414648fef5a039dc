//! When the calibration filter's estimate is taken into use, and again later.
//!
//! Observability: the calibration parameters c are observable when the
//! information the measurements gave about them, P_cc⁻¹ (of the active
//! parameters: 4 for the paper model, 9 for the full one), is large in
//! every direction: λ_min(P_cc⁻¹) ≥ 1/σ_max², i.e. the worst-determined
//! combination of parameters has σ_worst = √λ_max(P_cc) ≤ σ_max. It holds
//! only when the rate directions have spanned 3-D (a rotation about one
//! axis leaves the misalignment about that axis and the scale of the other
//! axes unobserved: their σ stays at the prior) and enough angle has been
//! turned (σ ∝ σ_n/angle per leg). Δ and m (and the elements of N) are
//! dimensionless, so one σ_max serves all of them. σ_worst goes out with the
//! calibration (arcsec in the DBC).
//!
//! Acceptance of a new candidate c₁ (P₁) after the one in use c₀ (P₀):
//! - more precise: σ_worst(P₁) ≤ σ_worst(P₀)/k (k = `improvement_factor`,
//!   default 2), or
//! - significantly different: d² = (c₁ − c₀)ᵀ(P₀ + P₁)⁻¹(c₁ − c₀) above the
//!   99.9 % point of χ² with n = 4 or 9 degrees of freedom. P₀ + P₁
//!   overstates the covariance of the difference of two estimates of one
//!   filter (for a constant c it is P₀ − P₁), so the test errs on the side of
//!   keeping the calibration in use; a real change (a thermal drift of Δ,
//!   tracked with the parameter random walk) passes it once it is several σ.

use super::gyro_model::{GyroModel, PARAMETERS};
use nalgebra::{SMatrix, SVector};

/// 99.9 % points of χ² with 4 and 9 degrees of freedom.
pub const CHI_SQUARE_4DOF_999: f64 = 18.467;
/// See [`CHI_SQUARE_4DOF_999`].
pub const CHI_SQUARE_9DOF_999: f64 = 27.877;

/// The thresholds of the rule (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterAcceptance {
    /// σ_max of the observability condition (rad, dimensionless).
    pub max_worst_sigma: f64,
    /// k of the precision criterion.
    pub improvement_factor: f64,
}

/// A candidate the rule looks at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterCandidate {
    /// The model the parameters belong to.
    pub model: GyroModel,
    /// c (unused entries zero).
    pub parameters: SVector<f64, PARAMETERS>,
    /// P_cc (unused rows and columns zero).
    pub covariance: SMatrix<f64, PARAMETERS, PARAMETERS>,
}

/// Why the candidate was accepted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AcceptanceReason {
    /// No calibration from the filter in use yet.
    First,
    /// σ_worst improved by at least k.
    MorePrecise,
    /// d² of the difference above the χ² point.
    Different {
        /// d².
        chi_square: f64,
    },
}

/// Why it was not.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AcceptanceRefusal {
    /// σ_worst above σ_max: the rotation history did not span 3-D or did
    /// not turn enough yet.
    Unobservable {
        /// σ_worst (dimensionless).
        worst_sigma: f64,
    },
    /// Neither more precise nor significantly different.
    NoNews,
}

impl FilterCandidate {
    /// σ_worst = √λ_max(P_cc) over the active parameters.
    pub fn worst_sigma(&self) -> f64 {
        let n = self.model.parameter_count();
        let mut p = self.covariance;
        // Unused parameters: exactly zero rows, so they add zero eigenvalues.
        for k in n..PARAMETERS {
            p[(k, k)] = 0.0;
        }
        p.symmetric_eigenvalues().max().max(0.0).sqrt()
    }

    /// d² of the difference against `other` (module docs), over the active
    /// parameters; None if the combined covariance is singular.
    pub fn chi_square_against(&self, other: &FilterCandidate) -> Option<f64> {
        let n = self.model.parameter_count();
        let mut combined = self.covariance + other.covariance;
        for k in n..PARAMETERS {
            combined[(k, k)] = 1.0;
        }
        let diff = self.parameters - other.parameters;
        let inverse = combined.cholesky()?.inverse();
        Some(diff.dot(&(inverse * diff)))
    }
}

impl FilterAcceptance {
    /// The χ² point for the model's degrees of freedom.
    fn chi_square_threshold(model: GyroModel) -> f64 {
        match model {
            GyroModel::Paper => CHI_SQUARE_4DOF_999,
            GyroModel::Full => CHI_SQUARE_9DOF_999,
        }
    }

    /// The rule of the module docs.
    pub fn judge(
        &self,
        candidate: &FilterCandidate,
        in_use: Option<&FilterCandidate>,
    ) -> Result<AcceptanceReason, AcceptanceRefusal> {
        let worst_sigma = candidate.worst_sigma();
        // A NaN σ is unobservable too.
        if worst_sigma.is_nan() || worst_sigma > self.max_worst_sigma {
            return Err(AcceptanceRefusal::Unobservable { worst_sigma });
        }
        let Some(previous) = in_use else {
            return Ok(AcceptanceReason::First);
        };
        if worst_sigma * self.improvement_factor <= previous.worst_sigma() {
            return Ok(AcceptanceReason::MorePrecise);
        }
        match candidate.chi_square_against(previous) {
            Some(chi_square) if chi_square > Self::chi_square_threshold(candidate.model) => {
                Ok(AcceptanceReason::Different { chi_square })
            }
            _ => Err(AcceptanceRefusal::NoNews),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn candidate(value: f64, sigma: f64) -> FilterCandidate {
        let mut covariance = SMatrix::<f64, PARAMETERS, PARAMETERS>::zeros();
        let mut parameters = SVector::<f64, PARAMETERS>::zeros();
        for k in 0..4 {
            covariance[(k, k)] = sigma * sigma;
            parameters[k] = value;
        }
        FilterCandidate {
            model: GyroModel::Paper,
            parameters,
            covariance,
        }
    }

    const RULE: FilterAcceptance = FilterAcceptance {
        max_worst_sigma: 1e-5,
        improvement_factor: 2.0,
    };

    #[test]
    fn unobservable_until_sigma_worst_is_small_then_first() {
        let refused = RULE.judge(&candidate(0.0, 2e-5), None);
        assert!(matches!(
            refused,
            Err(AcceptanceRefusal::Unobservable { worst_sigma }) if (worst_sigma - 2e-5).abs() < 1e-18
        ));
        assert_eq!(
            RULE.judge(&candidate(0.0, 1e-5), None),
            Ok(AcceptanceReason::First)
        );
    }

    #[test]
    fn more_precise_by_the_factor_or_different_beyond_chi_square() {
        let in_use = candidate(0.0, 4e-6);
        assert_eq!(
            RULE.judge(&candidate(0.0, 2e-6), Some(&in_use)),
            Ok(AcceptanceReason::MorePrecise)
        );
        // 3e-6 with σ 4e-6 and 3e-6: d² = 4·9/25 = 1.44, no news.
        assert_eq!(
            RULE.judge(&candidate(3e-6, 3e-6), Some(&in_use)),
            Err(AcceptanceRefusal::NoNews)
        );
        // 2e-5 per parameter: d² = 4·400/25 = 64 > 18.5.
        let judged = RULE.judge(&candidate(2e-5, 3e-6), Some(&in_use));
        assert!(
            matches!(judged, Ok(AcceptanceReason::Different { chi_square }) if (chi_square - 64.0).abs() < 1e-9)
        );
    }
}
