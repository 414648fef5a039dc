//! The calibration filter: an MEKF whose state is augmented with the gyro
//! calibration (Pittelkau 2001, "Kalman filtering for spacecraft system
//! alignment calibration"), fed with the raw increments and the
//! star-tracker attitudes. It estimates the bias jointly with the
//! misalignment and scale, so no inertial hold is needed: any rotation
//! history whose rate directions span 3-D calibrates.
//!
//! Error state (15, body frame, estimate minus truth): δθ (3, as in
//! [`crate::estimator::mekf`]: Λ̂ = Λ ∘ exp(δθ/2)), δb (3, the body-frame
//! bias of ω_m = M(ω + b)), δc (the calibration parameters of
//! [`GyroModel`]: 4 for the paper's Δ, m, 9 for the full matrix; unused
//! entries stay exactly zero in P); augmented by δε_k, 3 per star-tracker
//! head after the first (its mounting error), whose covariance
//! [`super::head_alignment`] keeps.
//!
//! The filter integrates its own attitude from the raw increments,
//! Λ̂ ← Λ̂ ∘ exp(N̂·Δθ_m − b̂·T_q), so that the calibration it estimates is
//! not the one it applies. Error dynamics (with the rate error of
//! [`crate::estimator::calibration::gyro_model`], δω = G_c δc − δb):
//!
//! δθ̇ = −[ω̂×]δθ − δb + G_c δc − η_v,   δḃ = −η_u,   δċ = −η_c.
//!
//! Over a covariance step Δt at the mean rate (the MEKF's closed forms,
//! [`crate::estimator::mekf::propagation::transition`]):
//! Φ_θθ = exp(−[ω̂×]Δt), Φ_θb = −J₁, Φ_θc = J₁G_c, the rest I; Q as in the
//! single-axis model on (θ, b) and σ_c²Δt on c (a random walk of the
//! calibration, `calibration.filter_parameter_random_walk_arcsec_per_sqrt_s`,
//! 0 by default = a constant calibration: it lets a thermally drifting
//! alignment be tracked. A drift of rate r is covered by σ_c ≈ r·√T with T
//! the time over which the rotation history renews the information, ~50 s
//! on thermal-alignment.toml: σ_c = 0.03″/√s for r = 0.0042″/s; the filter's
//! σ then stays at the level the last T seconds support instead of
//! shrinking. [`super::filter_acceptance`] ages the calibration in use by
//! the same σ_c).
//!
//! Update at a measurement of head k (model in [`super::head_alignment`]):
//! y = rotvec(Λ̃^B_k ∘ Λ̂) ≈ δθ + δε_k − C n, H = [I 0 0 … I(at ε_k) …],
//! R = R_B of the head, χ² gate (3 dof), Joseph form, reset of Λ̂, b̂, c
//! and ε̂_k. The mounting errors have Φ = I and no process noise.
//! Fixed-size matrices: nothing is allocated.

use super::gyro_model::{GyroMatrix, GyroModel, PARAMETERS};
use super::head_alignment::{
    AugmentedMatrix, HeadAlignment, MountingErrorEstimate, ALIGNED_HEADS, AUGMENTED_STATES,
};
use crate::estimator::attitude::observer_gains::SingleAxisNoise;
use crate::estimator::attitude::rotation::{
    error_quaternion_body, quaternion_from_rotation_vector, renormalised,
    rotation_vector_from_quaternion,
};
use crate::estimator::attitude::star_head::StarHeadModel;
use crate::estimator::mekf::measurement_update::{InnovationGate, MekfRejection};
use crate::estimator::mekf::propagation::transition;
use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};

/// Error-state size: attitude 3, bias 3, calibration up to 9.
pub const FILTER_STATES: usize = 6 + PARAMETERS;
/// The error covariance.
pub type FilterMatrix = SMatrix<f64, FILTER_STATES, FILTER_STATES>;
const CAL: usize = 6;

/// Tuning of the calibration filter (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationFilterTuning {
    /// σ_n, σ_v, σ_u.
    pub noise: SingleAxisNoise,
    /// σ_c: random walk of each calibration parameter (1/√s).
    pub parameter_random_walk: f64,
    /// Prior σ of the bias (rad/s).
    pub initial_bias_sigma: f64,
    /// Prior σ of the misalignment / off-diagonal elements (rad).
    pub initial_misalignment_sigma: f64,
    /// Prior σ of the scale factor / diagonal elements.
    pub initial_scale_sigma: f64,
    /// Innovation gate.
    pub gate: InnovationGate,
    /// Covariance step (s): P is propagated at the mean rate over it.
    pub covariance_step: f64,
    /// Prior σ of each head's mounting error (rad, heads after the first).
    pub initial_mounting_sigma: f64,
}

/// Attitude, bias and calibration estimates with their covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationFilter {
    tuning: CalibrationFilterTuning,
    /// Λ̂ at the filter's front, inertial to body.
    q_inertial_to_body: Option<UnitQuaternion<f64>>,
    /// b̂ in the body frame (rad/s).
    bias_body: Vector3<f64>,
    gyro: GyroMatrix,
    /// N̂ = `gyro.body_from_g()`, kept: it changes only at an update (1 Hz),
    /// the increments it maps come at 128 Hz.
    body_from_g: Matrix3<f64>,
    p: FilterMatrix,
    /// The heads' measurement models and mounting errors.
    heads: HeadAlignment,
    /// Increments since the last covariance step: compensated (body), raw
    /// (G) and their duration.
    step_body: Vector3<f64>,
    step_g: Vector3<f64>,
    step_dt: f64,
}

impl CalibrationFilter {
    /// A filter for `model` and the configured star-tracker `heads` (head 1
    /// first; none: one isotropic head of σ_n), with no attitude yet.
    pub fn new(
        model: GyroModel,
        tuning: CalibrationFilterTuning,
        heads: &[StarHeadModel],
    ) -> CalibrationFilter {
        let mut p = FilterMatrix::zeros();
        for k in 3..6 {
            p[(k, k)] = tuning.initial_bias_sigma.powi(2);
        }
        let (sd, sm) = (
            tuning.initial_misalignment_sigma.powi(2),
            tuning.initial_scale_sigma.powi(2),
        );
        match model {
            GyroModel::Paper => {
                for k in 0..3 {
                    p[(CAL + k, CAL + k)] = sd;
                }
                p[(CAL + 3, CAL + 3)] = sm;
            }
            GyroModel::Full => {
                for i in 0..3 {
                    for j in 0..3 {
                        p[(CAL + 3 * i + j, CAL + 3 * i + j)] = if i == j { sm } else { sd };
                    }
                }
            }
        }
        let mut heads = HeadAlignment::new(heads, tuning.noise.star_tracker_sigma);
        heads.initialise_covariance(tuning.initial_mounting_sigma);
        let gyro = GyroMatrix::identity(model);
        CalibrationFilter {
            tuning,
            q_inertial_to_body: None,
            bias_body: Vector3::zeros(),
            body_from_g: gyro.body_from_g(),
            gyro,
            p,
            heads,
            step_body: Vector3::zeros(),
            step_g: Vector3::zeros(),
            step_dt: 0.0,
        }
    }

    /// Whether an attitude has been set.
    pub fn has_attitude(&self) -> bool {
        self.q_inertial_to_body.is_some()
    }

    /// (Re-)initialise the attitude from head `head`'s measurement, in the
    /// body frame (mounting and estimated mounting error off): R_B of the
    /// head on δθ (plus the mounting error's uncertainty, for heads after
    /// the first), its correlations with bias and calibration cleared (they
    /// are kept).
    fn initialise_attitude(&mut self, head: usize, q_measured_body: &UnitQuaternion<f64>) {
        self.q_inertial_to_body = Some(*q_measured_body);
        let mut p = self.heads.augment(&self.p);
        self.heads.initialise_attitude_covariance(&mut p, head);
        self.p = self.heads.split(&p);
        self.step_body = Vector3::zeros();
        self.step_g = Vector3::zeros();
        self.step_dt = 0.0;
    }

    /// Forget the attitude (the increments stopped): the next measurement
    /// initialises it again.
    pub fn lose_attitude(&mut self) {
        self.q_inertial_to_body = None;
    }

    /// Integrate one raw increment Δθ_m (G, rad) over `dt` (s).
    pub fn propagate(&mut self, dtheta_g: &Vector3<f64>, dt: f64) {
        let Some(q) = self.q_inertial_to_body else {
            return;
        };
        let dtheta_body = self.body_from_g * dtheta_g - self.bias_body * dt;
        self.q_inertial_to_body = Some(renormalised(
            &(q * quaternion_from_rotation_vector(&dtheta_body)),
        ));
        self.step_body += dtheta_body;
        self.step_g += dtheta_g;
        self.step_dt += dt;
        if self.step_dt >= self.tuning.covariance_step {
            self.propagate_covariance();
        }
    }

    /// P ← ΦPΦᵀ + Q over the increments since the last step.
    fn propagate_covariance(&mut self) {
        let dt = self.step_dt;
        if dt <= 0.0 {
            return;
        }
        let omega_body = self.step_body / dt;
        let omega_g = self.step_g / dt;
        let mekf_phi = transition(&omega_body, dt);
        let j1: Matrix3<f64> = -mekf_phi.fixed_view::<3, 3>(0, 3).into_owned();
        let mut phi = FilterMatrix::identity();
        phi.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&mekf_phi.fixed_view::<3, 3>(0, 0));
        phi.fixed_view_mut::<3, 3>(0, 3).copy_from(&-j1);
        let g_c = self.gyro.model.rate_jacobian(&omega_body, &omega_g);
        phi.fixed_view_mut::<3, PARAMETERS>(0, CAL)
            .copy_from(&(j1 * g_c));
        let mut q = FilterMatrix::zeros();
        let q2 = self.tuning.noise.process_noise(dt);
        for k in 0..3 {
            q[(k, k)] = q2[(0, 0)];
            q[(k, k + 3)] = q2[(0, 1)];
            q[(k + 3, k)] = q2[(1, 0)];
            q[(k + 3, k + 3)] = q2[(1, 1)];
        }
        let sc2 = self.tuning.parameter_random_walk.powi(2) * dt;
        for k in 0..self.gyro.model.parameter_count() {
            q[(CAL + k, CAL + k)] = sc2;
        }
        self.p = phi * self.p * phi.transpose() + q;
        self.heads.propagate(&phi);
        self.symmetrise();
        self.step_body = Vector3::zeros();
        self.step_g = Vector3::zeros();
        self.step_dt = 0.0;
    }

    fn symmetrise(&mut self) {
        self.p = (self.p + self.p.transpose()) * 0.5;
    }

    /// Gate and update at a measurement of head `head` (0-based) valid at
    /// the filter's front, `q_configured_body` = Λ^S_m ∘ q̃_BS (its
    /// configured mounting off, as the core passes it on); returns d² of the
    /// innovation. Without an attitude the measurement initialises it
    /// (d² = 0).
    pub fn update(
        &mut self,
        head: usize,
        q_configured_body: &UnitQuaternion<f64>,
    ) -> Result<f64, MekfRejection> {
        let q_measured = self
            .heads
            .measured_body(head, q_configured_body)
            .ok_or(MekfRejection::UnknownHead { head })?;
        let Some(q_estimate) = self.q_inertial_to_body else {
            self.initialise_attitude(head, &q_measured);
            return Ok(0.0);
        };
        self.propagate_covariance();
        let y = rotation_vector_from_quaternion(&error_quaternion_body(&q_measured, &q_estimate));
        let r = self.heads.noise_covariance_body(head);
        let h = self.heads.jacobian(head);
        let p = self.heads.augment(&self.p);
        let p_ht: SMatrix<f64, AUGMENTED_STATES, 3> = p * h.transpose();
        let s = h * p_ht + r;
        let s_inverse = s.cholesky().ok_or(MekfRejection::Singular)?.inverse();
        let chi_square = y.dot(&(s_inverse * y));
        if !chi_square.is_finite() || chi_square > self.tuning.gate.chi_square_threshold {
            return Err(MekfRejection::Innovation {
                chi_square,
                threshold: self.tuning.gate.chi_square_threshold,
            });
        }
        let gain: SMatrix<f64, AUGMENTED_STATES, 3> = p_ht * s_inverse;
        let x: SVector<f64, AUGMENTED_STATES> = gain * y;
        let i_kh = AugmentedMatrix::identity() - gain * h;
        let p = i_kh * p * i_kh.transpose() + gain * r * gain.transpose();
        self.p = self.heads.split(&((p + p.transpose()) * 0.5));
        self.heads.correct(&x);
        let dtheta = x.fixed_rows::<3>(0).into_owned();
        self.q_inertial_to_body = Some(renormalised(
            &(q_estimate * quaternion_from_rotation_vector(&-dtheta)),
        ));
        self.bias_body -= x.fixed_rows::<3>(3).into_owned();
        self.gyro
            .correct(&x.fixed_rows::<PARAMETERS>(CAL).into_owned());
        self.body_from_g = self.gyro.body_from_g();
        Ok(chi_square)
    }

    /// Λ̂ at the filter's front, estimated jointly with the calibration
    /// (None before the first measurement or after a gap).
    pub fn q_inertial_to_body(&self) -> Option<UnitQuaternion<f64>> {
        self.q_inertial_to_body
    }

    /// 1σ of Λ̂ per body axis (rad), √diag P_θθ.
    pub fn attitude_sigma_body(&self) -> Vector3<f64> {
        Vector3::new(self.p[(0, 0)], self.p[(1, 1)], self.p[(2, 2)]).map(f64::sqrt)
    }

    /// The calibration estimate.
    pub fn gyro(&self) -> &GyroMatrix {
        &self.gyro
    }

    /// The estimated mounting error of each head after the first (index
    /// k − 2 for head k; `None` for heads not configured).
    pub fn mounting_errors(&self) -> [Option<MountingErrorEstimate>; ALIGNED_HEADS] {
        self.heads.mounting_errors()
    }

    /// The covariance of the calibration parameters (unused ones zero).
    pub fn parameter_covariance(&self) -> SMatrix<f64, PARAMETERS, PARAMETERS> {
        self.p
            .fixed_view::<PARAMETERS, PARAMETERS>(CAL, CAL)
            .into_owned()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod process_noise_tests {
    use super::*;

    fn tuning(parameter_random_walk: f64) -> CalibrationFilterTuning {
        CalibrationFilterTuning {
            noise: SingleAxisNoise {
                star_tracker_sigma: 1.6e-6,
                angle_random_walk: 5.5e-8,
                rate_random_walk: 1.5e-9,
            },
            parameter_random_walk,
            initial_bias_sigma: 1e-5,
            initial_misalignment_sigma: 1e-4,
            initial_scale_sigma: 1e-2,
            initial_mounting_sigma: 1e-4,
            gate: InnovationGate {
                chi_square_threshold: 16.0,
            },
            covariance_step: 0.125,
        }
    }

    /// 100 s at rest (G_c = 0: nothing couples c to θ): P_cc grows by
    /// exactly σ_c²·100 s on the active parameters, and the unused
    /// parameters of the paper model stay exactly zero.
    #[test]
    fn the_calibration_random_walk_grows_p_cc_by_sigma_c_squared_t() {
        let sigma_c = 1e-6;
        let mut filter = CalibrationFilter::new(GyroModel::Paper, tuning(sigma_c), &[]);
        let before = filter.parameter_covariance();
        filter.initialise_attitude(0, &UnitQuaternion::identity());
        for _ in 0..12_800 {
            filter.propagate(&Vector3::zeros(), 1.0 / 128.0);
        }
        let after = filter.parameter_covariance();
        for k in 0..4 {
            approx::assert_relative_eq!(
                after[(k, k)] - before[(k, k)],
                sigma_c * sigma_c * 100.0,
                max_relative = 1e-6
            );
        }
        for k in 4..PARAMETERS {
            assert!(after[(k, k)] == 0.0, "{}", after[(k, k)]);
        }
        // σ_c = 0: a constant calibration, P_cc unchanged at rest.
        let mut constant = CalibrationFilter::new(GyroModel::Paper, tuning(0.0), &[]);
        constant.initialise_attitude(0, &UnitQuaternion::identity());
        for _ in 0..1_280 {
            constant.propagate(&Vector3::zeros(), 1.0 / 128.0);
        }
        assert_eq!(constant.parameter_covariance(), before);
    }
}
