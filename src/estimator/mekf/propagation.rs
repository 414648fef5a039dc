//! Covariance propagation of the MEKF over one main interval T_o (Markley &
//! Crassidis 2014, §6.2.4; Lefferts, Markley & Shuster 1982):
//!
//! δθ̇ = −[ω̂×]δθ − δβ − η_v,  δβ̇ = η_u,
//!
//! with ω̂ the compensated body rate (held at its mean over the interval, the
//! increment of the compensated spline divided by T_o: the rotation per T_o
//! is at most 0.3° at 5 deg/s, so its variation within the interval changes Φ
//! by a second-order amount). With W = [ω̂×], w = |ω̂|, Δt = T_o:
//!
//! Φ_θθ = exp(−WΔt) = I − W sin(wΔt)/w + W²(1 − cos wΔt)/w²,
//! Φ_θβ = −∫₀^Δt exp(−Ws) ds = −IΔt + W(1 − cos wΔt)/w² − W²(wΔt − sin wΔt)/w³,
//! Φ_βθ = 0, Φ_ββ = I,
//!
//! and the discrete process noise of the single-axis model on each axis,
//! Q = [[σ_v²Δt + σ_u²Δt³/3, −σ_u²Δt²/2], [−σ_u²Δt²/2, σ_u²Δt]] ⊗ I₃
//! ([`SingleAxisNoise::process_noise`]), exact at ω̂ = 0 and isotropic, so the
//! rotation within the interval leaves it unchanged to first order. At ω̂ = 0
//! the filter is three copies of the single-axis one, which is what lets its
//! steady state be checked against Farrenkopf's.

use crate::estimator::attitude::observer_gains::SingleAxisNoise;
use crate::estimator::mekf::error_covariance::MekfCovariance;
use nalgebra::{Matrix3, Matrix6, Vector3};

/// Below this rotation per step the series of the closed forms is used
/// (their cancellation error would exceed the neglected terms).
const SMALL_ROTATION: f64 = 1e-4;

/// The error-state transition Φ over `dt` at a constant body rate.
pub fn transition(omega_body: &Vector3<f64>, dt: f64) -> Matrix6<f64> {
    let w_cross = omega_body.cross_matrix();
    let w2 = w_cross * w_cross;
    let w = omega_body.norm();
    let angle = w * dt;
    // Coefficients of W and W² in exp(−W dt) and in ∫₀^dt exp(−W s) ds.
    let (a1, a2, b1, b2) = if angle < SMALL_ROTATION {
        (
            dt * (1.0 - angle * angle / 6.0),
            dt * dt / 2.0 * (1.0 - angle * angle / 12.0),
            dt * dt / 2.0,
            dt * dt * dt / 6.0,
        )
    } else {
        // 1 − cos θ as 2 sin²(θ/2): no cancellation at small θ.
        let one_minus_cos = 2.0 * (0.5 * angle).sin().powi(2);
        let s = angle.sin();
        (
            s / w,
            one_minus_cos / (w * w),
            one_minus_cos / (w * w),
            (angle - s) / (w * w * w),
        )
    };
    let phi_theta_theta = Matrix3::identity() - w_cross * a1 + w2 * a2;
    let phi_theta_beta = -(Matrix3::identity() * dt - w_cross * b1 + w2 * b2);
    let mut phi = Matrix6::identity();
    phi.fixed_view_mut::<3, 3>(0, 0).copy_from(&phi_theta_theta);
    phi.fixed_view_mut::<3, 3>(0, 3).copy_from(&phi_theta_beta);
    phi
}

/// The discrete process noise over `dt`: the single-axis Q on each axis.
pub fn process_noise(noise: &SingleAxisNoise, dt: f64) -> Matrix6<f64> {
    let q = noise.process_noise(dt);
    let mut q6 = Matrix6::zeros();
    for k in 0..3 {
        q6[(k, k)] = q[(0, 0)];
        q6[(k, k + 3)] = q[(0, 1)];
        q6[(k + 3, k)] = q[(1, 0)];
        q6[(k + 3, k + 3)] = q[(1, 1)];
    }
    q6
}

impl MekfCovariance {
    /// P ← ΦPΦᵀ + Q over `dt` at the mean compensated rate, plus
    /// `extra_attitude_variance` (rad², isotropic) for the errors the model
    /// does not carry.
    pub fn propagate(
        &mut self,
        omega_body: &Vector3<f64>,
        dt: f64,
        noise: &SingleAxisNoise,
        extra_attitude_variance: f64,
    ) {
        let phi = transition(omega_body, dt);
        self.p = phi * self.p * phi.transpose() + process_noise(noise, dt);
        self.add_attitude_variance(extra_attitude_variance);
        self.symmetrise();
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::estimator::attitude::rotation::{
        quaternion_from_rotation_vector, rotation_vector_from_quaternion,
    };
    use crate::units::ARCSEC;
    use approx::assert_relative_eq;

    /// Φ against the truth it linearises: propagate the estimate with the
    /// compensated rate ω − δβ and the truth with ω, from Λ̂ = Λ ∘ exp(δθ₀),
    /// and compare the final body-frame error with Φ·x₀.
    #[test]
    fn transition_matches_the_nonlinear_error_propagation() {
        let omega = Vector3::new(0.05, -0.03, 0.08); // rad/s, ≈ 5.6 deg/s
        let dt = 1.0 / 16.0;
        let dtheta0 = Vector3::new(2.0, -1.0, 3.0) * ARCSEC;
        let dbeta = Vector3::new(0.5, 0.2, -0.4) * ARCSEC;
        let q_true0 = quaternion_from_rotation_vector(&Vector3::new(0.3, 0.2, -0.1));
        let q_est0 = q_true0 * quaternion_from_rotation_vector(&dtheta0);
        let q_true = q_true0 * quaternion_from_rotation_vector(&(omega * dt));
        let q_est = q_est0 * quaternion_from_rotation_vector(&((omega - dbeta) * dt));
        let error = rotation_vector_from_quaternion(&(q_true.inverse() * q_est));
        let phi = transition(&omega, dt);
        let x0 = nalgebra::Vector6::new(dtheta0.x, dtheta0.y, dtheta0.z, dbeta.x, dbeta.y, dbeta.z);
        let predicted = (phi * x0).fixed_rows::<3>(0).into_owned();
        // Neglected: the second-order term ½ δθ × δβΔt of composing the
        // rotations, ≈ ½·1.8e-5·2.1e-7 ≈ 2e-12 rad here (found: 1.7e-12).
        let residual = (error - predicted).norm();
        println!("linearisation residual {residual:.2e} rad");
        assert!(residual < 4e-12, "{error} vs {predicted}");
    }

    /// Φ = exp(AΔt) of the continuous error dynamics A = [[−W, −I], [0, 0]],
    /// on both sides of the switch to the series and at the largest rates.
    #[test]
    fn transition_is_the_matrix_exponential_of_the_error_dynamics() {
        let dt = 1.0 / 16.0;
        let axis = Vector3::new(0.6, -0.8, 0.0);
        for rate in [
            0.0,
            0.5 * SMALL_ROTATION / dt,
            0.999 * SMALL_ROTATION / dt,
            1.001 * SMALL_ROTATION / dt,
            1f64.to_radians(),
            5f64.to_radians(),
        ] {
            let omega = axis * rate;
            let mut a = Matrix6::zeros();
            a.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&-omega.cross_matrix());
            a.fixed_view_mut::<3, 3>(0, 3)
                .copy_from(&-Matrix3::identity());
            let reference = (a * dt).exp();
            let phi = transition(&omega, dt);
            // Rounding of the closed forms near the switch: ≈ 1e-15.
            assert!(
                (phi - reference).norm() < 1e-14,
                "rate {rate}: {}",
                (phi - reference).norm()
            );
        }
        assert_relative_eq!(transition(&Vector3::zeros(), dt)[(0, 3)], -dt);
    }

    #[test]
    fn splitting_the_interval_gives_the_same_transition() {
        let omega = Vector3::new(0.01, 0.02, -0.015);
        let whole = transition(&omega, 1.0);
        let half = transition(&omega, 0.5);
        assert!((whole - half * half).norm() < 1e-14);
    }
}
