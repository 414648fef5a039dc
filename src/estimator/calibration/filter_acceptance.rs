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
//! Acceptance of a new candidate c₁ (P₁, at time t₁) after the one in use
//! c₀ (P₀, accepted at t₀). The calibration may drift (the filter's
//! parameter random walk σ_c, [`super::augmented_filter`]): as an estimate of
//! the calibration *now*, c₀ has aged to P₀' = P₀ + σ_c²(t₁ − t₀)·I on the
//! active parameters (P₀' = P₀ when σ_c = 0, a constant calibration). It
//! is replaced when the candidate is
//! - significantly more precise: σ_worst(P₁) ≤ σ_worst(P₀')/k
//!   (k = `improvement_factor`, default 2). With σ_c > 0 this is what keeps
//!   a drifting calibration tracked: the calibration in use is replaced once
//!   its model uncertainty about the present value is k times the filter's,
//!   so (if σ_c covers the drift) it never lags the truth by much more than
//!   k·σ_worst of the filter; or
//! - significantly different: d² = (c₁ − c₀)ᵀ(P₀' + P₁)⁻¹(c₁ − c₀) above
//!   the 99.9 % point of χ² with n = 4 or 9 degrees of freedom (the
//!   distribution of d² if both were independent unbiased estimates of the
//!   same present value). For two estimates of one filter the covariance of
//!   the difference is smaller (P₀ − P₁ for a constant c, by the filter's
//!   orthogonality), so P₀' + P₁ errs on the side of keeping the
//!   calibration in use: a false replacement has probability below 0.1 %
//!   per attempt; a drift faster than σ_c allows passes once it is several
//!   σ.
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
    /// σ_c, the random walk of each calibration parameter (1/√s) the
    /// filter assumes: how fast the calibration in use ages.
    pub parameter_random_walk: f64,
}

/// The calibration in use and when it was accepted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InUse {
    /// c₀, P₀.
    pub candidate: FilterCandidate,
    /// t₀ (s, any time base shared with the judge's `now`).
    pub accepted_at: f64,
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

    /// The same estimate as an estimate of the calibration `elapsed`
    /// seconds later under a random walk σ_c: P + σ_c²·elapsed on the
    /// active parameters.
    pub fn aged(&self, random_walk: f64, elapsed: f64) -> FilterCandidate {
        let mut aged = *self;
        let growth = random_walk * random_walk * elapsed.max(0.0);
        for k in 0..self.model.parameter_count() {
            aged.covariance[(k, k)] += growth;
        }
        aged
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

    /// The observability condition alone: σ_worst ≤ σ_max (a NaN σ is
    /// unobservable too).
    pub fn is_observable(&self, worst_sigma: f64) -> bool {
        worst_sigma <= self.max_worst_sigma
    }

    /// The rule of the module docs.
    pub fn judge(
        &self,
        candidate: &FilterCandidate,
        now: f64,
        in_use: Option<&InUse>,
    ) -> Result<AcceptanceReason, AcceptanceRefusal> {
        let worst_sigma = candidate.worst_sigma();
        if !self.is_observable(worst_sigma) {
            return Err(AcceptanceRefusal::Unobservable { worst_sigma });
        }
        let Some(in_use) = in_use else {
            return Ok(AcceptanceReason::First);
        };
        let previous = in_use
            .candidate
            .aged(self.parameter_random_walk, now - in_use.accepted_at);
        if worst_sigma * self.improvement_factor <= previous.worst_sigma() {
            return Ok(AcceptanceReason::MorePrecise);
        }
        match candidate.chi_square_against(&previous) {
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
        parameter_random_walk: 0.0,
    };

    fn in_use(value: f64, sigma: f64) -> InUse {
        InUse {
            candidate: candidate(value, sigma),
            accepted_at: 0.0,
        }
    }

    #[test]
    fn unobservable_until_sigma_worst_is_small_then_first() {
        let refused = RULE.judge(&candidate(0.0, 2e-5), 0.0, None);
        assert!(matches!(
            refused,
            Err(AcceptanceRefusal::Unobservable { worst_sigma }) if (worst_sigma - 2e-5).abs() < 1e-18
        ));
        assert_eq!(
            RULE.judge(&candidate(0.0, 1e-5), 0.0, None),
            Ok(AcceptanceReason::First)
        );
    }

    #[test]
    fn more_precise_by_the_factor_or_different_beyond_chi_square() {
        let in_use = in_use(0.0, 4e-6);
        assert_eq!(
            RULE.judge(&candidate(0.0, 2e-6), 10.0, Some(&in_use)),
            Ok(AcceptanceReason::MorePrecise)
        );
        // 3e-6 with σ 4e-6 and 3e-6: d² = 4·9/25 = 1.44, no news.
        assert_eq!(
            RULE.judge(&candidate(3e-6, 3e-6), 10.0, Some(&in_use)),
            Err(AcceptanceRefusal::NoNews)
        );
        // 2e-5 per parameter: d² = 4·400/25 = 64 > 18.5.
        let judged = RULE.judge(&candidate(2e-5, 3e-6), 10.0, Some(&in_use));
        assert!(
            matches!(judged, Ok(AcceptanceReason::Different { chi_square }) if (chi_square - 64.0).abs() < 1e-9)
        );
    }

    #[test]
    fn a_drifting_calibration_in_use_ages_until_a_candidate_is_more_precise() {
        // σ_c = 1e-7/√s: after t, P₀' = (3e-6)² + 1e-14·t. A candidate with
        // the same σ (3e-6) is no news at first and more precise by k = 2
        // once 1e-14·t ≥ 3·(3e-6)², t ≥ 2700 s.
        let rule = FilterAcceptance {
            parameter_random_walk: 1e-7,
            ..RULE
        };
        let in_use = in_use(0.0, 3e-6);
        let same = candidate(0.0, 3e-6);
        assert_eq!(
            rule.judge(&same, 2600.0, Some(&in_use)),
            Err(AcceptanceRefusal::NoNews)
        );
        assert_eq!(
            rule.judge(&same, 2800.0, Some(&in_use)),
            Ok(AcceptanceReason::MorePrecise)
        );
        // Without the random walk the calibration in use never ages.
        assert_eq!(
            RULE.judge(&same, 1e6, Some(&in_use)),
            Err(AcceptanceRefusal::NoNews)
        );
    }
}
