//! The MEKF measurement update at a star-tracker measurement, at the
//! measurement's own time of validity t_a (Markley & Crassidis 2014, §6.2.4).
//!
//! Measurement model: Λ_m = Λ ∘ exp(n/2), n ~ N(0, σ_n² I₃) in B. With the
//! estimate Λ̂ = Λ ∘ exp(δθ/2), the residual is the rotation vector of the
//! error quaternion Q = Λ̃_m ∘ Λ̂ (the observer's, paper §3),
//! y = 2·vec(Q)·sign ≈ δθ − n, i.e. y = Hx + v with H = [I₃ 0 0 0], R = σ_n² I₃.
//!
//! - Innovation covariance S = H P Hᵀ + R = P_θθ + R.
//! - χ² gate (3 dof): d² = yᵀ S⁻¹ y; above the threshold the measurement is
//!   refused and P is left as it was. The default threshold 16.27 is the
//!   99.9 % point of χ²(3): one normal measurement in a thousand is refused,
//!   a 30″ outlier (d² ≈ 8000 at the steady state) always is.
//! - Gain K = P Hᵀ S⁻¹, error estimate x̂ = K y.
//! - Joseph form P ← (I − KH) P (I − KH)ᵀ + K R Kᵀ: positive semi-definite
//!   whatever the rounding (the 0.33″ measurement against a 0.07″ prior makes
//!   the simple form lose symmetry and definiteness over hours).
//! - Reset: the estimate is corrected by Λ̂ ← Λ̂ ∘ exp(−x̂_θ/2), the bias
//!   rate by −x̂_α, the bias centre (orbit-harmonic model) by −x̂_c, and the
//!   compensated body rate by −x̂_β, handed over as the
//!   observer's
//!   [`Correction`] (rotation ΔP and body-rate excess to remove), so the
//!   pipeline transports it to the integration front exactly as it does the
//!   observer's.

use crate::estimator::attitude::observer::Correction;
use crate::estimator::attitude::rotation::{
    error_quaternion_body, quaternion_from_rotation_vector, rotation_vector_from_quaternion,
};
use crate::estimator::mekf::error_covariance::{MekfCovariance, StateMatrix, CENTRE, STATES};
use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};
use thiserror::Error;

/// The 99.9 % point of χ² with 3 degrees of freedom.
pub const CHI_SQUARE_3DOF_999: f64 = 16.266;

/// The χ² innovation gate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InnovationGate {
    /// Largest accepted d² = yᵀ S⁻¹ y.
    pub chi_square_threshold: f64,
}

/// Why a measurement was not fused.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum MekfRejection {
    /// d² above the gate.
    #[error("innovation χ² {chi_square:.1} above the gate {threshold:.1}")]
    Innovation {
        /// d² = yᵀS⁻¹y.
        chi_square: f64,
        /// The gate it exceeded.
        threshold: f64,
    },
    /// S not positive definite, or no covariance yet.
    #[error("innovation covariance not positive definite")]
    Singular,
    /// A measurement of a star-tracker head that is not configured.
    #[error("star-tracker head {} is not configured", head + 1)]
    UnknownHead {
        /// The head (0-based).
        head: usize,
    },
}

/// The residual and its predicted covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Innovation {
    /// y: rotation vector of Q = Λ̃_m ∘ Λ̂, body frame (rad).
    pub residual_body: Vector3<f64>,
    /// S = P_θθ + σ_n² I (rad²).
    pub covariance: Matrix3<f64>,
}

/// An accepted update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MekfUpdate {
    /// What to apply to the pipeline's estimate and compensation.
    pub correction: Correction,
    /// −x̂_α: to add to the bias-rate estimate (rad/s², body).
    pub bias_rate_change_body: Vector3<f64>,
    /// −x̂_c: to add to the bias centre's estimate (rad/s, body; zero with
    /// the random-walk model).
    pub bias_centre_change_body: Vector3<f64>,
    /// d² of the innovation (for NEES/NIS statistics).
    pub chi_square: f64,
    /// K = P Hᵀ S⁻¹ (the error covariance is updated with it,
    /// [`super::consider_covariance`]).
    pub gain: SMatrix<f64, STATES, 3>,
}

impl Innovation {
    /// d² = yᵀS⁻¹y if it passes the gate.
    pub fn chi_square(&self, gate: &InnovationGate) -> Result<f64, MekfRejection> {
        let s_inverse = self.s_inverse()?;
        let chi_square = self.residual_body.dot(&(s_inverse * self.residual_body));
        if !chi_square.is_finite() || chi_square > gate.chi_square_threshold {
            return Err(MekfRejection::Innovation {
                chi_square,
                threshold: gate.chi_square_threshold,
            });
        }
        Ok(chi_square)
    }

    fn s_inverse(&self) -> Result<Matrix3<f64>, MekfRejection> {
        Ok(self
            .covariance
            .cholesky()
            .ok_or(MekfRejection::Singular)?
            .inverse())
    }
}

fn observation() -> SMatrix<f64, 3, STATES> {
    let mut h = SMatrix::<f64, 3, STATES>::zeros();
    h.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&Matrix3::identity());
    h
}

impl MekfCovariance {
    /// The innovation for a measurement whose noise covariance in B is
    /// `r_body` (rad²; a mounted, anisotropic head).
    pub fn innovation_with_noise(
        &self,
        q_measured: &UnitQuaternion<f64>,
        q_estimate_at_measurement: &UnitQuaternion<f64>,
        r_body: &Matrix3<f64>,
    ) -> Innovation {
        let q_error = error_quaternion_body(q_measured, q_estimate_at_measurement);
        Innovation {
            residual_body: rotation_vector_from_quaternion(&q_error),
            covariance: self.attitude_block() + r_body,
        }
    }

    /// Gate, then update P (Joseph form) and return the correction.
    pub fn update(
        &mut self,
        q_measured: &UnitQuaternion<f64>,
        q_estimate_at_measurement: &UnitQuaternion<f64>,
        star_tracker_sigma: f64,
        gate: &InnovationGate,
    ) -> Result<MekfUpdate, MekfRejection> {
        let r = Matrix3::identity() * (star_tracker_sigma * star_tracker_sigma);
        self.update_with_noise(q_measured, q_estimate_at_measurement, &r, gate)
    }

    /// [`Self::update`] for a measurement of noise covariance `r_body` in B
    /// (rad²): R = C diag(σ_c², σ_c², σ_b²) Cᵀ for a mounted head.
    pub fn update_with_noise(
        &mut self,
        q_measured: &UnitQuaternion<f64>,
        q_estimate_at_measurement: &UnitQuaternion<f64>,
        r_body: &Matrix3<f64>,
        gate: &InnovationGate,
    ) -> Result<MekfUpdate, MekfRejection> {
        let innovation = self.innovation_with_noise(q_measured, q_estimate_at_measurement, r_body);
        let chi_square = innovation.chi_square(gate)?;
        let s_inverse = innovation.s_inverse()?;
        let y = innovation.residual_body;
        let h = observation();
        let gain: SMatrix<f64, STATES, 3> = self.p * h.transpose() * s_inverse;
        let x: SVector<f64, STATES> = gain * y;
        let r = r_body;
        let i_kh = StateMatrix::identity() - gain * h;
        self.p = i_kh * self.p * i_kh.transpose() + gain * r * gain.transpose();
        self.symmetrise();
        let dtheta_body = x.fixed_rows::<3>(0).into_owned();
        let dbeta_body = x.fixed_rows::<3>(3).into_owned();
        let dalpha_body = x.fixed_rows::<3>(6).into_owned();
        let dcentre_body = x.fixed_rows::<3>(CENTRE).into_owned();
        Ok(MekfUpdate {
            correction: Correction {
                error_body: y,
                dq_body: quaternion_from_rotation_vector(&-dtheta_body),
                rate_excess_body: -dbeta_body,
            },
            bias_rate_change_body: -dalpha_body,
            bias_centre_change_body: -dcentre_body,
            chi_square,
            gain,
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::estimator::attitude::observer::corrected_front;
    use crate::estimator::attitude::observer_gains::SteadyStateGains;
    use crate::estimator::attitude::rotation::error_angle;
    use crate::estimator::mekf::noise_floor::paper_sensor_noise;
    use crate::estimator::mekf::propagation::{BiasProcess, MekfNoise};
    use crate::estimator::mekf::test_noise::gaussian3;
    use crate::units::ARCSEC;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const GATE: InnovationGate = InnovationGate {
        chi_square_threshold: CHI_SQUARE_3DOF_999,
    };

    /// Without a bias acceleration: the 6-state filter.
    fn paper_noise() -> MekfNoise {
        MekfNoise {
            single_axis: paper_sensor_noise(),
            bias_acceleration_random_walk: 0.0,
            bias_process: BiasProcess::RandomWalk,
        }
    }

    fn attitude() -> UnitQuaternion<f64> {
        quaternion_from_rotation_vector(&Vector3::new(0.4, -1.1, 0.7))
    }

    /// The steady-state covariance of 1-Hz updates, propagated at T_o.
    fn steady_covariance(noise: &MekfNoise, omega: &Vector3<f64>) -> MekfCovariance {
        let mut cov = MekfCovariance::new(100.0 * ARCSEC, 1.0 * ARCSEC);
        let q = attitude();
        for _ in 0..20_000 {
            for _ in 0..16 {
                cov.propagate(omega, 1.0 / 16.0, noise);
            }
            cov.update(&q, &q, noise.single_axis.star_tracker_sigma, &GATE)
                .unwrap();
        }
        cov
    }

    /// At rest the MEKF is three single-axis filters: its steady-state
    /// covariance is Farrenkopf's, and so are its gains.
    #[test]
    fn covariance_converges_to_farrenkopfs_steady_state() {
        let noise = paper_noise();
        let steady = SteadyStateGains::new(&noise.single_axis, 1.0);
        let cov = steady_covariance(&noise, &Vector3::zeros());
        let sigma = cov.attitude_sigma_body();
        println!(
            "MEKF posterior sigma {:.6} arcsec, Farrenkopf {:.6} arcsec",
            sigma.x / ARCSEC,
            steady.posterior_sigma / ARCSEC
        );
        for k in 0..3 {
            assert!((sigma[k] / steady.posterior_sigma - 1.0).abs() < 1e-9);
        }
        // The gain of the next update equals K_θ and K_β.
        let mut prior = cov;
        for _ in 0..16 {
            prior.propagate(&Vector3::zeros(), 1.0 / 16.0, &noise);
        }
        let s = prior.p[(0, 0)] + noise.single_axis.star_tracker_sigma.powi(2);
        assert!((prior.p[(0, 0)] / s / steady.k_theta - 1.0).abs() < 1e-9);
        assert!((prior.p[(3, 0)] / s / steady.k_beta - 1.0).abs() < 1e-9);
    }

    /// Turning at 0.5 deg/s mixes the attitude and bias axes through Φ; the
    /// steady state moves by 0.15 % (printed figure: 1.47e-3).
    #[test]
    fn steady_state_at_a_scanning_rate_is_nearly_farrenkopfs() {
        let noise = paper_noise();
        let steady = SteadyStateGains::new(&noise.single_axis, 1.0);
        let omega = Vector3::new(0.3, -0.2, 0.35).normalize() * 0.5f64.to_radians();
        let sigma = steady_covariance(&noise, &omega).attitude_sigma_body();
        let worst = (0..3)
            .map(|k| (sigma[k] / steady.posterior_sigma - 1.0).abs())
            .fold(0.0, f64::max);
        println!("relative change of the posterior sigma at 0.5 deg/s: {worst:.2e}");
        assert!(worst < 3e-3);
    }

    /// A perturbed estimate with a wrong bias converges: 1-Hz measurements of
    /// the truth with the paper's noise; the estimate integrates the measured
    /// rate minus b̂ (single-axis truth as in the observer's test, 3-D here).
    #[test]
    fn perturbed_estimate_and_wrong_bias_converge() {
        let noise = paper_noise();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let true_bias_body = Vector3::new(0.8, -0.5, 0.3) * ARCSEC;
        let rate = Vector3::new(0.004, 0.002, -0.003);
        let mut cov = MekfCovariance::new(100.0 * ARCSEC, 1.0 * ARCSEC);
        let mut q_true = attitude();
        let mut q_est =
            q_true * quaternion_from_rotation_vector(&(Vector3::new(60.0, -40.0, 80.0) * ARCSEC));
        let mut bias_est_body = Vector3::zeros();
        let dt = 1.0 / 16.0;
        let mut errors = Vec::new();
        for _ in 0..600 {
            for _ in 0..16 {
                q_true *= quaternion_from_rotation_vector(&(rate * dt));
                let measured = rate
                    + true_bias_body
                    + gaussian3(&mut rng) * (noise.single_axis.angle_random_walk / dt.sqrt());
                let omega_est = measured - bias_est_body;
                q_est *= quaternion_from_rotation_vector(&(omega_est * dt));
                cov.propagate(&omega_est, dt, &noise);
            }
            let q_m = q_true
                * quaternion_from_rotation_vector(
                    &(gaussian3(&mut rng) * noise.single_axis.star_tracker_sigma),
                );
            let update = cov
                .update(&q_m, &q_est, noise.single_axis.star_tracker_sigma, &GATE)
                .unwrap();
            q_est = corrected_front(&q_est, &q_est, &update.correction, 0.0);
            bias_est_body += update.correction.rate_excess_body;
            errors.push((
                error_angle(&q_est, &q_true),
                (bias_est_body - true_bias_body).norm(),
            ));
        }
        let first = errors[0].0 / ARCSEC;
        let late: Vec<_> = errors[300..].iter().collect();
        let rms_angle =
            (late.iter().map(|e| e.0 * e.0).sum::<f64>() / late.len() as f64).sqrt() / ARCSEC;
        let rms_bias =
            (late.iter().map(|e| e.1 * e.1).sum::<f64>() / late.len() as f64).sqrt() / ARCSEC;
        println!("first update leaves {first:.3} arcsec; last 300 s: attitude RMS {rms_angle:.4} arcsec, bias RMS {rms_bias:.2e} arcsec/s");
        // The 3-D angle's RMS is √3 the per-axis σ (0.067″): ≈ 0.12″.
        // today: first 0.216″, RMS 0.1247″, bias 1.87e-3″/s (`cargo test -p ads-gateway --lib mekf::measurement_update -- --nocapture`).
        assert!(first < 0.45, "{first}");
        assert!(rms_angle < 0.25, "{rms_angle}");
        // Steady-state bias σ per axis ≈ 4e-4″/s, √3 for the vector.
        assert!(rms_bias < 2e-3, "{rms_bias}");
    }

    #[test]
    fn gate_rejects_a_30_arcsec_outlier_and_accepts_normal_measurements() {
        let noise = paper_noise();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut cov = steady_covariance(&noise, &Vector3::zeros());
        let q = attitude();
        let propagate_one_second = |cov: &mut MekfCovariance| {
            for _ in 0..16 {
                cov.propagate(&Vector3::zeros(), 1.0 / 16.0, &noise);
            }
        };
        // Measurements of the estimate's own attitude with the model's noise
        // (the estimate's error at steady state is within the prior).
        let mut rejected = 0;
        let trials = 2000;
        for _ in 0..trials {
            propagate_one_second(&mut cov);
            let prior_error = gaussian3(&mut rng).component_mul(&cov.attitude_sigma_body());
            let q_est = q * quaternion_from_rotation_vector(&prior_error);
            let q_m = q * quaternion_from_rotation_vector(
                &(gaussian3(&mut rng) * noise.single_axis.star_tracker_sigma),
            );
            if cov
                .update(&q_m, &q_est, noise.single_axis.star_tracker_sigma, &GATE)
                .is_err()
            {
                rejected += 1;
            }
        }
        println!("normal measurements refused: {rejected} of {trials} (expected 0.1 %: 2)");
        assert!(rejected <= 4);
        propagate_one_second(&mut cov);
        let before = cov;
        let outlier = q * quaternion_from_rotation_vector(&(Vector3::new(30.0, 0.0, 0.0) * ARCSEC));
        match cov.update(&outlier, &q, noise.single_axis.star_tracker_sigma, &GATE) {
            Err(MekfRejection::Innovation { chi_square, .. }) => {
                println!("30-arcsec outlier: chi square {chi_square:.0}");
                assert!(chi_square > 1000.0);
            }
            other => panic!("30-arcsec outlier accepted: {other:?}"),
        }
        assert_eq!(cov, before, "a refused measurement leaves P as it was");
    }

    #[test]
    fn joseph_update_equals_the_simple_form_when_exact() {
        let noise = paper_noise();
        let mut cov = MekfCovariance::new(3.0 * ARCSEC, 0.1 * ARCSEC);
        cov.p[(0, 3)] = -1e-12;
        cov.p[(3, 0)] = -1e-12;
        let before = cov.p;
        let q = attitude();
        cov.update(&q, &q, noise.single_axis.star_tracker_sigma, &GATE)
            .unwrap();
        let h = observation();
        let r = Matrix3::identity() * noise.single_axis.star_tracker_sigma.powi(2);
        let s = h * before * h.transpose() + r;
        let k = before * h.transpose() * s.try_inverse().unwrap();
        let simple = (StateMatrix::identity() - k * h) * before;
        assert!((cov.p - simple).norm() < 1e-12 * before.norm());
    }
}
