//! The heads' mounting corrections the attitude estimators use: the
//! mounting errors ε̂_k of heads 2 and 3 carried by the calibration in use
//! (accepted in this run or loaded from a state file), applied to each
//! head's star measurement model.
//!
//! Head k is mounted at q_BS,k = exp(ε_k/2) ∘ q_BS,k(configured), ε_k about
//! body axes relative to head 1
//! ([`crate::estimator::calibration::head_alignment`]). With the estimate in
//! place of the configured mounting the measured body attitude is
//! Λ^B_m = Λ^S_m ∘ (exp(ε̂_k/2) ∘ q_BS,k)~ = (Λ^S_m ∘ q̃_BS,k) ∘ exp(−ε̂_k/2):
//! the configured mounting is taken off when the measurement arrives
//! (`machine/star_fusion.rs`), and exp(−ε̂_k/2) is taken off here when it is
//! fused, so the calibration filter, which estimates ε_k relative to the
//! configured mounting, keeps receiving the measurement without it. The
//! noise model keeps the configured C_BS: ε̂ is arcseconds and turns R_B by
//! as much.
//!
//! Only the axes estimated beyond n σ (`calibration.head_mounting_significance`,
//! 3 by default) are applied, ε̂_i where |ε̂_i| > n σ_i and 0 elsewhere: the
//! configured mounting is kept unless the estimate contradicts it. Applying
//! an estimate that is only its own noise moves the attitude by that noise:
//! on `sim/scenarios/two-heads.toml` (heads mounted as configured) applying
//! every axis took the post-calibration RMS about body z from 0.34–0.35″ to
//! 0.48–0.52″ (seeds 1, 2), the ε̂_z of the first calibration being ±0.35–0.5″
//! with σ 0.41″ (body z is head 1's boresight, so head 2's alignment about
//! it is seen through 8″).
//!
//! Head 1 defines the body frame and has no correction; a calibration
//! without mounting errors (one head, QUEST, an older state file) or with
//! none beyond n σ leaves every head at its configured mounting, exactly
//! (no multiplication).

use nalgebra::{UnitQuaternion, Vector3};

use crate::estimator::attitude::rotation::quaternion_from_rotation_vector;
use crate::estimator::calibration::head_alignment::ALIGNED_HEADS;
use crate::estimator::types::HeadMountingError;

/// exp(−ε̂_k/2) of heads 2 and 3 (index k − 2), when the calibration in use
/// has their mounting errors.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MountingCorrections {
    q_correction: [Option<UnitQuaternion<f64>>; ALIGNED_HEADS],
}

impl MountingCorrections {
    /// The corrections of a calibration's mounting errors (heads 2 and 3):
    /// the axes beyond `significance` σ of each.
    pub fn from_mounting_errors(
        errors: &[Option<HeadMountingError>; ALIGNED_HEADS],
        significance: f64,
    ) -> MountingCorrections {
        MountingCorrections {
            q_correction: (*errors).map(|e| {
                let e = e?;
                let applied = Vector3::from_fn(|i, _| {
                    if e.error[i].abs() > significance * e.sigma[i] {
                        e.error[i]
                    } else {
                        0.0
                    }
                });
                (applied != Vector3::zeros()).then(|| quaternion_from_rotation_vector(&-applied))
            }),
        }
    }

    /// Λ^B of a measurement of `head` (0-based) whose configured mounting is
    /// already off: its estimated mounting error taken off too; unchanged
    /// for head 1 and for heads without an estimate.
    pub fn q_inertial_to_body(
        &self,
        head: usize,
        q_configured_body: &UnitQuaternion<f64>,
    ) -> UnitQuaternion<f64> {
        match head.checked_sub(1).and_then(|k| self.q_correction.get(k)) {
            Some(Some(q)) => q_configured_body * q,
            _ => *q_configured_body,
        }
    }
}

#[cfg(test)]
// Exact comparison: a head without a correction is passed through untouched.
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::units::ARCSEC;
    use approx::assert_abs_diff_eq;

    #[test]
    fn the_estimated_mounting_replaces_the_configured_one() {
        let epsilon = Vector3::new(3.0, -4.0, 5.0) * ARCSEC;
        let q_body = quaternion_from_rotation_vector(&Vector3::new(0.3, -0.2, 1.1));
        let q_bs_configured =
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
        // Head 2 mounted ε off its configured mounting.
        let q_sensor = q_body * quaternion_from_rotation_vector(&epsilon) * q_bs_configured;
        let q_configured_body = q_sensor * q_bs_configured.inverse();
        let corrections = MountingCorrections::from_mounting_errors(
            &[
                Some(HeadMountingError {
                    error: epsilon.into(),
                    sigma: [0.2 * ARCSEC; 3],
                }),
                None,
            ],
            3.0,
        );
        let corrected = corrections.q_inertial_to_body(1, &q_configured_body);
        assert!(corrected.angle_to(&q_body) < 1e-14);
        // The same as taking off the composed mounting exp(ε̂/2) ∘ q_BS.
        let composed = quaternion_from_rotation_vector(&epsilon) * q_bs_configured;
        assert!(corrected.angle_to(&(q_sensor * composed.inverse())) < 1e-14);
        // Head 1 and head 3 (no estimate): untouched.
        assert_eq!(
            corrections.q_inertial_to_body(0, &q_configured_body),
            q_configured_body
        );
        assert_eq!(
            corrections.q_inertial_to_body(2, &q_configured_body),
            q_configured_body
        );
        assert_abs_diff_eq!(
            (q_configured_body.inverse() * corrected).scaled_axis(),
            -epsilon,
            epsilon = 1e-14
        );
    }

    #[test]
    fn no_mounting_errors_leave_every_head_as_configured() {
        let none = MountingCorrections::from_mounting_errors(&[None, None], 3.0);
        assert_eq!(none, MountingCorrections::default());
        let q = quaternion_from_rotation_vector(&Vector3::new(0.1, 0.2, 0.3));
        for head in 0..4 {
            assert_eq!(none.q_inertial_to_body(head, &q), q);
        }
        // Within 3σ on every axis: the configured mounting stays.
        let within = HeadMountingError {
            error: [0.46 * ARCSEC, 0.08 * ARCSEC, -0.19 * ARCSEC],
            sigma: [0.24 * ARCSEC, 0.04 * ARCSEC, 0.24 * ARCSEC],
        };
        let kept = MountingCorrections::from_mounting_errors(&[Some(within), None], 3.0);
        assert_eq!(kept, MountingCorrections::default());
        // Only the axis beyond 3σ (y: 0.2″ against σ 0.04″) is applied.
        let one_axis = HeadMountingError {
            error: [0.46 * ARCSEC, 0.2 * ARCSEC, -0.19 * ARCSEC],
            ..within
        };
        let applied = MountingCorrections::from_mounting_errors(&[Some(one_axis), None], 3.0);
        assert_abs_diff_eq!(
            (q.inverse() * applied.q_inertial_to_body(1, &q)).scaled_axis(),
            Vector3::new(0.0, -0.2 * ARCSEC, 0.0),
            epsilon = 1e-15
        );
        // Significance 0: every axis.
        let all = MountingCorrections::from_mounting_errors(&[Some(within), None], 0.0);
        assert_abs_diff_eq!(
            (q.inverse() * all.q_inertial_to_body(1, &q)).scaled_axis(),
            -Vector3::from(within.error),
            epsilon = 1e-15
        );
    }
}
