//! MRP kinematics (paper §1; conventions in [`crate::estimator::types`]).
//!
//! For the MRP σ of the attitude Λ (inertial basis I to body basis B) and the
//! body angular rate ω in B, with Λ̇ = ½ Λ ∘ ω:
//!
//! σ̇ = F^σ(σ, ω) = ¼(1 − σ²)ω + ½ σ × ω + ½ σ⟨σ, ω⟩,
//!
//! and its inverse, which recovers the rate from an MRP trajectory
//! (used to obtain ω̂^a from star-tracker attitudes for the alignment):
//!
//! ω = 4[(1 − σ²)σ̇ − 2 σ × σ̇ + 2 σ⟨σ̇, σ⟩]/(1 + σ²)².
//!
//! Both follow from σ̇ = ¼ B(σ) ω with B = (1 − σ²)I + 2[σ×] + 2σσᵀ and
//! B⁻¹ = Bᵀ/(1 + σ²)².

use nalgebra::Vector3;

/// σ̇ = F^σ(σ, ω) for the body rate `omega_body` (rad/s).
pub fn mrp_rate(sigma: &Vector3<f64>, omega_body: &Vector3<f64>) -> Vector3<f64> {
    let s2 = sigma.norm_squared();
    omega_body * (0.25 * (1.0 - s2))
        + sigma.cross(omega_body) * 0.5
        + sigma * (0.5 * sigma.dot(omega_body))
}

/// ω = 4[(1 − σ²)σ̇ − 2σ×σ̇ + 2σ⟨σ̇,σ⟩]/(1 + σ²)²: the body rate (rad/s) that
/// produces the MRP rate `sigma_dot`.
pub fn body_rate_from_mrp_rate(sigma: &Vector3<f64>, sigma_dot: &Vector3<f64>) -> Vector3<f64> {
    let s2 = sigma.norm_squared();
    let denom = (1.0 + s2) * (1.0 + s2);
    (sigma_dot * (1.0 - s2) - sigma.cross(sigma_dot) * 2.0 + sigma * (2.0 * sigma_dot.dot(sigma)))
        * (4.0 / denom)
}

#[cfg(test)]
// Exact float comparisons in the tests are of exactly representable values.
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::estimator::attitude::rotation::{
        mrp_from_quaternion, quaternion_from_rotation_vector,
    };
    use approx::assert_abs_diff_eq;
    use nalgebra::{Quaternion, UnitQuaternion};
    use proptest::prelude::*;

    fn vec3(range: f64) -> impl Strategy<Value = Vector3<f64>> {
        (-range..range, -range..range, -range..range).prop_map(|(x, y, z)| Vector3::new(x, y, z))
    }

    /// Λ̇ = ½ Λ ∘ (0, ω), as a raw quaternion.
    fn quaternion_rate(q: &Quaternion<f64>, omega_body: &Vector3<f64>) -> Quaternion<f64> {
        q * Quaternion::from_imag(*omega_body) * 0.5
    }

    /// One classical RK4 step of the quaternion kinematics with constant ω.
    fn rk4_quaternion_step(q: &Quaternion<f64>, omega: &Vector3<f64>, h: f64) -> Quaternion<f64> {
        let k1 = quaternion_rate(q, omega);
        let k2 = quaternion_rate(&(q + k1 * (h / 2.0)), omega);
        let k3 = quaternion_rate(&(q + k2 * (h / 2.0)), omega);
        let k4 = quaternion_rate(&(q + k3 * h), omega);
        q + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
    }

    #[test]
    fn zero_attitude_rate_is_quarter_omega() {
        let omega = Vector3::new(0.1, -0.2, 0.3);
        assert_abs_diff_eq!(
            mrp_rate(&Vector3::zeros(), &omega),
            omega * 0.25,
            epsilon = 0.0
        );
    }

    #[test]
    fn rotation_about_the_mrp_axis_grows_it_as_tan_quarter_angle() {
        // σ(t) = e·tan(ωt/4) for a constant rate ω along e: σ̇ = (ω/4)(1 + σ²).
        let e = Vector3::new(0.0, 0.6, 0.8);
        let rate: f64 = 0.7;
        let t = 0.9;
        let sigma = e * (rate * t / 4.0).tan();
        let expected = e * (rate / 4.0 * (1.0 + sigma.norm_squared()));
        assert_abs_diff_eq!(mrp_rate(&sigma, &(e * rate)), expected, epsilon = 1e-15);
    }

    proptest! {
        #[test]
        fn inverse_after_forward_is_identity(sigma in vec3(0.577), omega in vec3(0.2)) {
            let sigma_dot = mrp_rate(&sigma, &omega);
            let back = body_rate_from_mrp_rate(&sigma, &sigma_dot);
            prop_assert!((back - omega).norm() <= 1e-15 + 1e-13 * omega.norm());
        }

        #[test]
        fn forward_after_inverse_is_identity(sigma in vec3(0.577), sigma_dot in vec3(0.05)) {
            let omega = body_rate_from_mrp_rate(&sigma, &sigma_dot);
            let again = mrp_rate(&sigma, &omega);
            prop_assert!((again - sigma_dot).norm() <= 1e-16 + 1e-13 * sigma_dot.norm());
        }

        /// F^σ equals the time derivative of MRP(Λ(t)) when Λ(t) obeys
        /// Λ̇ = ½ Λ ∘ ω: integrate the quaternion a short step either side with
        /// RK4 and take a central difference of the MRP.
        #[test]
        fn matches_derivative_of_quaternion_integration(
            phi in vec3(1.6), omega in vec3(0.1)
        ) {
            let q0 = quaternion_from_rotation_vector(&phi);
            let h = 1e-4;
            let q_plus = rk4_quaternion_step(q0.quaternion(), &omega, h);
            let q_minus = rk4_quaternion_step(q0.quaternion(), &omega, -h);
            let sigma_plus = mrp_from_quaternion(&UnitQuaternion::new_normalize(q_plus));
            let sigma_minus = mrp_from_quaternion(&UnitQuaternion::new_normalize(q_minus));
            let finite_difference = (sigma_plus - sigma_minus) / (2.0 * h);
            let analytic = mrp_rate(&mrp_from_quaternion(&q0), &omega);
            // Central-difference truncation h²/6·|σ⃛| ≲ 3e-12 plus rounding
            // ≈ 1e-16/h = 1e-12.
            prop_assert!(
                (finite_difference - analytic).norm() <= 1e-11,
                "fd {finite_difference:?} analytic {analytic:?}"
            );
        }
    }
}
