//! The star-tracker heads in the calibration filter: each head's measurement
//! model (its configured mounting and anisotropic noise, as the attitude
//! estimators use it: [`crate::estimator::attitude::star_head`]) and, for
//! every head after the first, three states of its mounting error.
//!
//! The body frame B is the one the configuration defines through head 1's
//! mounting: Λ^B_m = Λ^S_m ∘ q̃_BS for head 1 is the body attitude, so the
//! gyro misalignment Δ the filter estimates is the IMU's with respect to
//! head 1 (for one head mounted with the identity, B = S = A as in the
//! paper). Head 1's own mounting error cannot be told from a redefinition of
//! B and is not estimated. Head k ≥ 2 is really mounted at
//! q_BS,k = exp(ε_k/2) ∘ q_BS,k(configured): ε_k, a small rotation about body
//! axes, is its alignment error relative to head 1 (a departure from the
//! paper, whose single tracker defines B).
//!
//! Measurement of head k with its configured mounting taken off (the core
//! does that before any estimator sees it, `machine/star_fusion.rs`) and
//! the estimated ε̂_k: Λ^B_k = Λ^S_m ∘ q̃_BS,k ∘ exp(−ε̂_k/2) ≈ Λ ∘ exp((ε_k − ε̂_k + C n)/2), so the
//! innovation y = rotvec(Λ̃^B_k ∘ Λ̂) ≈ δθ + δε_k − C n (δε = ε̂ − ε, estimate
//! minus truth as every state of the filter): H = [I 0 0 … I(at ε_k) …],
//! R = R_B = C diag(σ_c², σ_c², σ_b²) Cᵀ of the head.
//!
//! ε_k is constant (Φ = I, no process noise): a random walk would let it
//! follow thermal bending, not needed on the scenarios here. So its
//! covariance is kept here, apart from the filter's P: the propagation
//! leaves P_εε alone and takes P_xε to Φ P_xε, and only the update (1–2 Hz)
//! works on the augmented matrix; a one-head filter pays nothing for it.

use super::augmented_filter::{FilterMatrix, FILTER_STATES};
use crate::estimator::attitude::rotation::quaternion_from_rotation_vector;
use crate::estimator::attitude::star_head::StarHeadModel;
use crate::estimator::config::MAX_STAR_HEADS;
use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};

/// Heads with mounting-error states: every head but the first.
pub const ALIGNED_HEADS: usize = MAX_STAR_HEADS - 1;
/// Mounting-error states: 3 per head after the first.
pub const ALIGNMENT_STATES: usize = 3 * ALIGNED_HEADS;
/// Index of the first mounting-error state in the augmented state (after
/// attitude, bias and the calibration parameters).
pub const FIRST_ALIGNMENT_STATE: usize = FILTER_STATES;
/// Size of the augmented error state of an update.
pub const AUGMENTED_STATES: usize = FILTER_STATES + ALIGNMENT_STATES;
/// The augmented error covariance.
pub type AugmentedMatrix = SMatrix<f64, AUGMENTED_STATES, AUGMENTED_STATES>;
/// The measurement matrix of one head.
pub type HeadJacobian = SMatrix<f64, 3, AUGMENTED_STATES>;
/// P_xε: the filter's states against the mounting errors.
type CrossCovariance = SMatrix<f64, FILTER_STATES, ALIGNMENT_STATES>;
/// P_εε.
type AlignmentCovariance = SMatrix<f64, ALIGNMENT_STATES, ALIGNMENT_STATES>;

/// A head's mounting error relative to its configured mounting, estimated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MountingErrorEstimate {
    /// ε̂ about body x, y, z (rad).
    pub error_body: Vector3<f64>,
    /// Its 1σ per axis (rad).
    pub sigma_body: Vector3<f64>,
}

/// The heads' measurement models and the estimated mounting errors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadAlignment {
    heads: [StarHeadModel; MAX_STAR_HEADS],
    head_count: usize,
    /// ε̂_k, index k − 1 for head k + 1 (0-based head k ≥ 1).
    mounting_error_body: [Vector3<f64>; ALIGNED_HEADS],
    p_cross: CrossCovariance,
    p_alignment: AlignmentCovariance,
}

impl HeadAlignment {
    /// The configured heads, head 1 first (at most [`MAX_STAR_HEADS`]; more
    /// are ignored: the configuration refuses them at load). With none, one
    /// isotropic head of σ `fallback_sigma` (rad).
    pub fn new(heads: &[StarHeadModel], fallback_sigma: f64) -> HeadAlignment {
        let fallback = StarHeadModel::isotropic(fallback_sigma);
        let head_count = heads.len().clamp(1, MAX_STAR_HEADS);
        HeadAlignment {
            heads: std::array::from_fn(|k| heads.get(k).copied().unwrap_or(fallback)),
            head_count,
            mounting_error_body: [Vector3::zeros(); ALIGNED_HEADS],
            p_cross: CrossCovariance::zeros(),
            p_alignment: AlignmentCovariance::zeros(),
        }
    }

    /// Index of head `head`'s first mounting-error state, for heads after
    /// the first that exist.
    pub fn state_index(&self, head: usize) -> Option<usize> {
        (head >= 1 && head < self.head_count).then(|| FIRST_ALIGNMENT_STATE + 3 * (head - 1))
    }

    /// The prior σ (rad) of every estimated mounting error, uncorrelated;
    /// the states of heads that do not exist stay exactly zero.
    pub fn initialise_covariance(&mut self, mounting_sigma: f64) {
        for k in 0..3 * (self.head_count - 1) {
            self.p_alignment[(k, k)] = mounting_sigma * mounting_sigma;
        }
    }

    /// The augmented covariance [[P, P_xε], [P_εx, P_εε]].
    pub fn augment(&self, p: &FilterMatrix) -> AugmentedMatrix {
        let mut full = AugmentedMatrix::zeros();
        full.fixed_view_mut::<FILTER_STATES, FILTER_STATES>(0, 0)
            .copy_from(p);
        full.fixed_view_mut::<FILTER_STATES, ALIGNMENT_STATES>(0, FILTER_STATES)
            .copy_from(&self.p_cross);
        full.fixed_view_mut::<ALIGNMENT_STATES, FILTER_STATES>(FILTER_STATES, 0)
            .copy_from(&self.p_cross.transpose());
        full.fixed_view_mut::<ALIGNMENT_STATES, ALIGNMENT_STATES>(FILTER_STATES, FILTER_STATES)
            .copy_from(&self.p_alignment);
        full
    }

    /// Keep the mounting-error blocks of `full`; return the filter's P.
    pub fn split(&mut self, full: &AugmentedMatrix) -> FilterMatrix {
        self.p_cross = full
            .fixed_view::<FILTER_STATES, ALIGNMENT_STATES>(0, FILTER_STATES)
            .into_owned();
        self.p_alignment = full
            .fixed_view::<ALIGNMENT_STATES, ALIGNMENT_STATES>(FILTER_STATES, FILTER_STATES)
            .into_owned();
        full.fixed_view::<FILTER_STATES, FILTER_STATES>(0, 0)
            .into_owned()
    }

    /// A covariance step of the filter with transition `phi`: P_xε ← Φ P_xε
    /// (ε constant, P_εε unchanged). Nothing to do for one head.
    pub fn propagate(&mut self, phi: &FilterMatrix) {
        if self.head_count > 1 {
            self.p_cross = phi * self.p_cross;
        }
    }

    /// Λ^B_k of a head's measurement `q_configured_body` (Λ^S_m ∘ q̃_BS,k,
    /// the configured mounting already off): the estimated mounting error
    /// taken off too. `None` for a head that is not configured.
    pub fn measured_body(
        &self,
        head: usize,
        q_configured_body: &UnitQuaternion<f64>,
    ) -> Option<UnitQuaternion<f64>> {
        if head >= self.head_count {
            return None;
        }
        let q_body = *q_configured_body;
        Some(match self.state_index(head) {
            None => q_body,
            Some(_) => {
                q_body * quaternion_from_rotation_vector(&-self.mounting_error_body[head - 1])
            }
        })
    }

    /// R_B of a head (rad²).
    pub fn noise_covariance_body(&self, head: usize) -> Matrix3<f64> {
        self.heads[head.min(MAX_STAR_HEADS - 1)].noise_covariance_body()
    }

    /// H = [I 0 0 … I(at ε_k) …] for head `head`.
    pub fn jacobian(&self, head: usize) -> HeadJacobian {
        let mut h = HeadJacobian::zeros();
        h.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        if let Some(i) = self.state_index(head) {
            h.fixed_view_mut::<3, 3>(0, i)
                .copy_from(&Matrix3::identity());
        }
        h
    }

    /// Attitude (re-)initialised from a measurement of `head`: δθ = C n − δε_k,
    /// so the attitude rows of P become R_B + P_εε and −P_ε· (just R_B and
    /// zero for head 1).
    pub fn initialise_attitude_covariance(&self, p: &mut AugmentedMatrix, head: usize) {
        let r = self.noise_covariance_body(head);
        let alignment_rows: Option<SMatrix<f64, 3, AUGMENTED_STATES>> = self
            .state_index(head)
            .map(|i| p.fixed_view::<3, AUGMENTED_STATES>(i, 0).into_owned());
        for i in 0..3 {
            for j in 0..AUGMENTED_STATES {
                let value = alignment_rows.as_ref().map_or(0.0, |rows| -rows[(i, j)]);
                p[(i, j)] = value;
                p[(j, i)] = value;
            }
        }
        let p_ee = alignment_rows
            .as_ref()
            .zip(self.state_index(head))
            .map_or_else(Matrix3::zeros, |(rows, i)| {
                rows.fixed_view::<3, 3>(0, i).into_owned()
            });
        p.fixed_view_mut::<3, 3>(0, 0).copy_from(&(r + p_ee));
    }

    /// ε̂_k ← ε̂_k − δε̂_k for every estimated head.
    pub fn correct(&mut self, x: &SVector<f64, AUGMENTED_STATES>) {
        for head in 1..self.head_count {
            if let Some(i) = self.state_index(head) {
                self.mounting_error_body[head - 1] -= x.fixed_rows::<3>(i).into_owned();
            }
        }
    }

    /// The mounting error of each head after the first (index k − 2 for
    /// head k), `None` for heads not configured.
    pub fn mounting_errors(&self) -> [Option<MountingErrorEstimate>; ALIGNED_HEADS] {
        let p = &self.p_alignment;
        std::array::from_fn(|k| {
            self.state_index(k + 1).map(|_| {
                let i = 3 * k;
                MountingErrorEstimate {
                    error_body: self.mounting_error_body[k],
                    sigma_body: Vector3::new(p[(i, i)], p[(i + 1, i + 1)], p[(i + 2, i + 2)])
                        .map(f64::sqrt),
                }
            })
        })
    }
}

#[cfg(test)]
// Exact float comparisons are of structural zeros and ones, set, not computed.
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::units::ARCSEC;
    use approx::assert_abs_diff_eq;

    fn two_heads() -> HeadAlignment {
        let along_x =
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
        HeadAlignment::new(
            &[
                StarHeadModel::mounted(UnitQuaternion::identity(), 1.0 * ARCSEC, 8.0 * ARCSEC),
                StarHeadModel::mounted(along_x, 1.0 * ARCSEC, 8.0 * ARCSEC),
            ],
            0.33 * ARCSEC,
        )
    }

    #[test]
    fn only_heads_after_the_first_have_mounting_states() {
        let mut heads = two_heads();
        assert_eq!(heads.state_index(0), None);
        assert_eq!(heads.state_index(1), Some(FIRST_ALIGNMENT_STATE));
        assert_eq!(heads.state_index(2), None);
        heads.initialise_covariance(30.0 * ARCSEC);
        let p = heads.augment(&FilterMatrix::zeros());
        assert_abs_diff_eq!(p[(15, 15)], (30.0 * ARCSEC).powi(2));
        assert_eq!(p[(18, 18)], 0.0);
        let h = heads.jacobian(1);
        assert_eq!(h[(0, 0)], 1.0);
        assert_eq!(h[(2, FIRST_ALIGNMENT_STATE + 2)], 1.0);
        assert_eq!(heads.jacobian(0).fixed_view::<3, 6>(0, 15).norm(), 0.0);
    }

    #[test]
    fn the_estimated_mounting_error_comes_off_the_measurement() {
        let mut heads = two_heads();
        let epsilon = Vector3::new(3.0, -4.0, 5.0) * ARCSEC;
        let q_body = quaternion_from_rotation_vector(&Vector3::new(0.3, -0.2, 1.1));
        let q_bs_cfg =
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2);
        let q_sensor = q_body * quaternion_from_rotation_vector(&epsilon) * q_bs_cfg;
        // What the core passes on: the configured mounting off.
        let q_configured_body = q_sensor * q_bs_cfg.inverse();
        // Not yet estimated: the innovation is the mounting error.
        let seen = heads.measured_body(1, &q_configured_body).unwrap();
        assert_abs_diff_eq!(
            (q_body.inverse() * seen).scaled_axis(),
            epsilon,
            epsilon = 1e-14
        );
        // ε̂ = ε after a correction of δε = −ε: the measurement is the body.
        let mut x = SVector::<f64, AUGMENTED_STATES>::zeros();
        x.fixed_rows_mut::<3>(FIRST_ALIGNMENT_STATE)
            .copy_from(&-epsilon);
        heads.correct(&x);
        let seen = heads.measured_body(1, &q_configured_body).unwrap();
        assert!(seen.angle_to(&q_body) < 1e-14);
        assert_eq!(heads.measured_body(2, &q_configured_body), None);
    }

    #[test]
    fn an_attitude_from_an_aligned_head_inherits_its_mounting_uncertainty() {
        let mut heads = two_heads();
        heads.initialise_covariance(30.0 * ARCSEC);
        let mut p = heads.augment(&(FilterMatrix::identity() * 1e-12));
        heads.initialise_attitude_covariance(&mut p, 1);
        let s2 = (30.0 * ARCSEC).powi(2);
        // Head 2's boresight is body x: 8″ about x, 1″ about y and z.
        assert_abs_diff_eq!(p[(0, 0)], s2 + (8.0 * ARCSEC).powi(2), epsilon = 1e-22);
        assert_abs_diff_eq!(p[(1, 1)], s2 + (1.0 * ARCSEC).powi(2), epsilon = 1e-22);
        assert_abs_diff_eq!(p[(0, FIRST_ALIGNMENT_STATE)], -s2);
        assert_eq!(p[(0, 3)], 0.0);
        heads.initialise_attitude_covariance(&mut p, 0);
        assert_eq!(p[(0, FIRST_ALIGNMENT_STATE)], 0.0);
        assert_abs_diff_eq!(p[(2, 2)], (8.0 * ARCSEC).powi(2), epsilon = 1e-22);
    }
}
