//! Health and mode: the state of the attitude chain (one enum), the mode
//! derived from it, and the health flags each output carries.
//!
//! Mode transitions (`ADS_Mode`):
//! - `Initialising` → `AstroCorrected`/`InertialOnly`: the attitude is
//!   initialised from a star-tracker measurement;
//! - `AstroCorrected` ↔ `InertialOnly`: a maneuver starts/ends, or the last
//!   fused measurement is older/younger than `star_tracker.timeout_s`;
//! - any initialised mode → `Degraded`: the attitude chain broke (IMU gap
//!   beyond the bridge, time of validity inconsistent with the sequence,
//!   integration failure);
//! - `Degraded` → `AstroCorrected`/`InertialOnly`: re-initialised from the
//!   next usable measurement.
//!
//! Convergence (`ESTIMATE_UNCONVERGED`, [`Estimator::converged`]): from the
//! covariance the filter carries, not from a count of fusions. An output is
//! unconverged while the per-axis 1σ of the bias error exceeds
//! `health.max_bias_sigma_arcsec_per_s` (before the first fixes, after a
//! re-initialisation that re-estimated the bias, after a slew that moved the
//! apparent bias by the residual calibration error), while the attitude 1σ
//! exceeds `health.max_attitude_sigma_arcsec`, or while the innovations
//! disagree with it (two or more gate rejections in a row). A restart of the
//! chain (IMU gap, time jump, clock step) keeps the bias and its covariance:
//! the attitude is re-initialised from the star tracker with σ_n, so the
//! outputs after it are as converged as the bias was.

use super::Estimator;
use crate::estimator::attitude::fusion_gate::{mode, ModeInputs};
use crate::estimator::types::{HealthFlags, Mode};

/// Where the attitude chain stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ChainState {
    /// Never initialised: a provisional attitude runs, no output is emitted.
    #[default]
    Uninitialised,
    /// Initialised from the star tracker; the observer corrects it.
    Tracking,
    /// The chain broke after it had been initialised; waiting for the next
    /// usable star-tracker measurement.
    Lost,
}

/// Health conditions held until the next output reports them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct PendingHealth {
    pub(super) star_rejected: bool,
    pub(super) imu_degraded: bool,
    /// Outputs with centre sequence numbers in this range saw bridged samples.
    pub(super) bridged_range: Option<(u64, u64)>,
    /// The next output follows a restart of the attitude chain.
    pub(super) after_restart: bool,
}

impl PendingHealth {
    /// Widen the bridged range to cover [from, until].
    pub(super) fn mark_bridged(&mut self, from: u64, until: u64) {
        self.bridged_range = Some(match self.bridged_range {
            Some((a, b)) => (a.min(from), b.max(until)),
            None => (from, until),
        });
    }

    /// Whether the output centred at `centre_seq` saw a bridged sample;
    /// forgets the range once outputs have passed it.
    fn take_bridged(&mut self, centre_seq: u64) -> bool {
        let bridged = self
            .bridged_range
            .is_some_and(|(a, b)| (a..=b).contains(&centre_seq));
        if self.bridged_range.is_some_and(|(_, b)| centre_seq > b) {
            self.bridged_range = None;
        }
        bridged
    }
}

impl Estimator {
    /// The current estimator mode.
    pub fn mode(&self) -> Mode {
        let tracking = self.chain.state == ChainState::Tracking && self.chain.front.is_some();
        mode(&ModeInputs {
            initialised: tracking,
            lost: self.chain.state == ChainState::Lost,
            maneuvering: self.gating.detector.is_maneuvering(),
            star_age: self.star_age(),
            star_timeout: self.config.star_tracker.timeout_s,
        })
    }

    /// The state of the attitude chain.
    pub fn chain_state(&self) -> ChainState {
        self.chain.state
    }

    /// Seconds from the last fused measurement's time of validity to the
    /// integration front.
    pub(super) fn star_age(&self) -> Option<f64> {
        let front = self.chain.front?;
        self.stars.last_fused_tov.map(|t| front.tov - t)
    }

    /// Whether the estimate's error is bounded by what the filter carries:
    /// the 1σ of the attitude and of the bias from its covariance (the
    /// MEKF's, or the observer's single-axis one) under the `[health]`
    /// thresholds, and the innovations consistent with it (fewer than two
    /// gate rejections in a row). Never before the first fix.
    pub fn converged(&self) -> bool {
        let Some((attitude_sigma, bias_sigma)) = self.uncertainty_per_axis() else {
            return false;
        };
        let health = &self.config.health;
        self.chain.state == ChainState::Tracking
            && attitude_sigma.max() <= health.max_attitude_sigma()
            && bias_sigma.max() <= health.max_bias_sigma()
            && self.stars.consecutive_rejections < 2
    }

    pub(super) fn take_health(&mut self, centre_seq: u64) -> HealthFlags {
        let mut flags = HealthFlags::default();
        let health = &mut self.output.health;
        let bridged = health.take_bridged(centre_seq);
        flags.set(HealthFlags::IMU_GAP, bridged || health.after_restart);
        flags.set(HealthFlags::OUTPUT_EXTRAPOLATED, bridged);
        flags.set(HealthFlags::ST_REJECTED, health.star_rejected);
        flags.set(HealthFlags::IMU_DEGRADED, health.imu_degraded);
        health.star_rejected = false;
        health.imu_degraded = false;
        health.after_restart = false;
        let stale = self
            .star_age()
            .is_none_or(|age| age > self.config.star_tracker.timeout_s);
        flags.set(HealthFlags::ST_STALE, stale);
        flags.set(
            HealthFlags::MANEUVER_GATING,
            self.gating.detector.is_maneuvering(),
        );
        flags.set(HealthFlags::ESTIMATE_UNCONVERGED, !self.converged());
        flags.set(
            HealthFlags::CALIBRATION_INVALID,
            self.calibration.current.is_none(),
        );
        flags
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bridged_range_widens_and_is_forgotten_once_passed() {
        let mut health = PendingHealth::default();
        health.mark_bridged(10, 20);
        health.mark_bridged(15, 30);
        assert_eq!(health.bridged_range, Some((10, 30)));
        assert!(!health.take_bridged(9));
        assert!(health.take_bridged(10));
        assert!(health.take_bridged(30));
        assert_eq!(health.bridged_range, Some((10, 30)));
        assert!(!health.take_bridged(31));
        assert_eq!(health.bridged_range, None);
    }
}
