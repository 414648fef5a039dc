//! Counters of everything the estimator accepted, bridged, rejected or
//! produced; the gateway's status frame reports them.

use crate::estimator::attitude::fusion_gate::StarRejection;

/// Counters of everything the core accepted, bridged, rejected or produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EstimatorStats {
    /// IMU samples handed to [`handle_imu`](super::Estimator::handle_imu).
    pub imu_samples: u64,
    /// Duplicate or out-of-order sequence numbers.
    pub imu_rejected_sequence: u64,
    /// Non-finite increment or time.
    pub imu_rejected_invalid: u64,
    /// Samples flagged failed or saturated by the IMU (treated as missing).
    pub imu_rejected_status: u64,
    /// Samples the IMU flagged degraded (used, and flagged in the output).
    pub imu_degraded_samples: u64,
    /// Samples missing from the sequence (including rejected ones).
    pub imu_missing_samples: u64,
    /// Gaps in the sequence, whatever their length.
    pub imu_gap_events: u64,
    /// Missing samples replaced by increments of the last fitted rate.
    pub imu_bridged_samples: u64,
    /// Half samples (one of the two IMU frames lost) whose missing axes were
    /// filled from the latest fit.
    pub imu_half_samples: u64,
    /// Times of validity inconsistent with the sequence number.
    pub imu_time_jumps: u64,
    /// Attitude chain broken (gap too long, time jump).
    pub imu_restarts: u64,
    /// Vehicle clock steps: an IMU time of validity behind the expected one,
    /// or ahead of it by more than `star_tracker.max_age_s`. Each also
    /// counts as a time jump and resets every stored time.
    pub clock_steps: u64,
    /// Star-tracker measurements handed to
    /// [`handle_star`](super::Estimator::handle_star).
    pub star_received: u64,
    /// Measurements that corrected the estimate (observer updates).
    pub star_fused: u64,
    /// The tracker flagged the measurement invalid.
    pub star_rejected_invalid: u64,
    /// Fewer stars than `star_tracker.min_stars`.
    pub star_rejected_few_stars: u64,
    /// Non-finite time or quaternion.
    pub star_rejected_non_finite: u64,
    /// Too old, not after the last one used, or too far ahead of the IMU.
    pub star_rejected_stale: u64,
    /// Not fused because the body was maneuvering (astro-correction gated).
    pub star_gated_maneuver: u64,
    /// Failed the innovation gate.
    pub star_rejected_innovation: u64,
    /// Outliers: measurements the innovation gate kept out of the observer
    /// and of the calibration pairs (today the same count as
    /// `star_rejected_innovation`; the name the status frame should carry).
    pub star_outliers_rejected: u64,
    /// Dropped from a full pending queue.
    pub star_rejected_overflow: u64,
    /// Attitude initialised from a measurement (first, or after a restart).
    pub star_initialisations: u64,
    /// Attitude reset to the star tracker, bias re-estimated, after
    /// `star_tracker.reinitialise_after_rejections` consistent gate failures.
    pub star_reinitialisations: u64,
    /// Main intervals T_o integrated.
    pub segments: u64,
    /// Accepted ODE45 steps.
    pub ode_steps: u64,
    /// Rejected ODE45 steps (error too large, step shrunk).
    pub ode_rejected_steps: u64,
    /// Right-hand-side evaluations of σ̇ = F^σ(σ, ω).
    pub ode_evaluations: u64,
    /// Intervals whose integration failed (the chain restarted).
    pub ode_failures: u64,
    /// Attitude outputs produced.
    pub outputs: u64,
    /// Outputs overwritten because nobody polled them.
    pub outputs_dropped: u64,
    /// Current-time outputs produced (one per T_p, see
    /// [`poll_current_output`](super::Estimator::poll_current_output)).
    pub current_outputs: u64,
    /// Current-time outputs overwritten because nobody polled them (a
    /// caller that only wants the delayed output sees this grow).
    pub current_outputs_dropped: u64,
    /// Rate pairs accumulated for the calibration.
    pub calibration_pairs: u64,
    /// Rate pairs refused (too slow, too fast, inconsistent).
    pub calibration_pairs_rejected: u64,
    /// Calibrations solved and applied.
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

    pub(super) fn count_rejection(&mut self, reason: StarRejection) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maneuver_gating_is_not_a_rejection() {
        let mut stats = EstimatorStats::default();
        for reason in [
            StarRejection::Invalid,
            StarRejection::TooFewStars,
            StarRejection::NonFinite,
            StarRejection::Stale,
            StarRejection::Maneuver,
            StarRejection::Innovation,
            StarRejection::Overflow,
        ] {
            stats.count_rejection(reason);
        }
        assert_eq!(stats.star_rejected_total(), 6);
        assert_eq!(stats.star_gated_maneuver, 1);
    }
}
