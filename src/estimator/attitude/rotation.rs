//! Quaternion and modified-Rodrigues-parameter (MRP) utilities (conventions in [`crate::estimator::types`]).
//!
//! The paper's quaternion Λ = (λ0, λ) is scalar first and composed with the
//! Hamilton product ∘; here it is nalgebra's [`UnitQuaternion`], whose `*` is
//! the Hamilton product. Λ turns the inertial basis I into the body basis B;
//! the kinematics read Λ̇ = ½ Λ ∘ ω with ω in B, so a rotation expressed in the
//! body frame multiplies from the right and one expressed in the inertial frame
//! from the left. The helpers below carry that frame in their names so that a
//! call site says which frame a small rotation lives in.
//!
//! MRP (paper §1): σ = e·tan(Φ/4), Λ ⇒ σ by σ = λ/(1 + λ0) and σ ⇒ Λ by
//! λ = 2σ/(1 + σ²), λ0 = (1 − σ²)/(1 + σ²). The two quaternions ±Λ give the
//! MRP σ and its shadow −σ/|σ|²; we always return the one with |σ| ≤ 1 (the
//! short rotation, Φ ≤ 180°), which keeps the integration of σ̇ away from the
//! singularity at Φ = 360°.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// Below this rotation angle (rad) series expansions replace the closed forms
/// of the exponential and logarithm maps; the truncation error there is below
/// 1e-17 relative, i.e. at the rounding level.
const SMALL_ANGLE_RAD: f64 = 1e-6;

/// MRP of a quaternion, σ = λ/(1 + λ0), choosing the sign of Λ so that
/// λ0 ≥ 0 and hence |σ| ≤ 1 (never dividing by a number near zero).
pub fn mrp_from_quaternion(q_inertial_to_body: &UnitQuaternion<f64>) -> Vector3<f64> {
    let q = q_inertial_to_body.quaternion();
    if q.w >= 0.0 {
        q.imag() / (1.0 + q.w)
    } else {
        -q.imag() / (1.0 - q.w)
    }
}

/// Quaternion of an MRP vector: λ = 2σ/(1 + σ²), λ0 = (1 − σ²)/(1 + σ²).
/// Any σ (shadow or not) is accepted; the result is renormalised to absorb
/// rounding.
pub fn quaternion_from_mrp(sigma: &Vector3<f64>) -> UnitQuaternion<f64> {
    let s2 = sigma.norm_squared();
    let inv = 1.0 / (1.0 + s2);
    let v = sigma * (2.0 * inv);
    UnitQuaternion::new_normalize(Quaternion::new((1.0 - s2) * inv, v.x, v.y, v.z))
}

/// The shadow MRP −σ/|σ|², which describes the same attitude (σ ≠ 0).
pub fn mrp_shadow(sigma: &Vector3<f64>) -> Vector3<f64> {
    -sigma / sigma.norm_squared()
}

/// The representative with |σ| ≤ 1: σ itself, or its shadow when |σ| > 1.
pub fn mrp_canonical(sigma: &Vector3<f64>) -> Vector3<f64> {
    if sigma.norm_squared() > 1.0 {
        mrp_shadow(sigma)
    } else {
        *sigma
    }
}

/// Quaternion of a rotation vector φ = e·Φ (exponential map), accurate for
/// arbitrarily small angles.
pub fn quaternion_from_rotation_vector(phi: &Vector3<f64>) -> UnitQuaternion<f64> {
    let angle = phi.norm();
    let half = 0.5 * angle;
    // sin(Φ/2)/Φ, with its Taylor series near zero.
    let sinc_half = if angle < SMALL_ANGLE_RAD {
        0.5 - angle * angle / 48.0
    } else {
        half.sin() / angle
    };
    let v = phi * sinc_half;
    UnitQuaternion::new_normalize(Quaternion::new(half.cos(), v.x, v.y, v.z))
}

/// Rotation vector of a quaternion (logarithm map), the short way round
/// (Φ ≤ π), accurate for arbitrarily small angles.
pub fn rotation_vector_from_quaternion(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let quat = q.quaternion();
    let (w, v) = if quat.w >= 0.0 {
        (quat.w, quat.imag())
    } else {
        (-quat.w, -quat.imag())
    };
    let n = v.norm();
    // Φ/|λ| = 2·atan2(|λ|, λ0)/|λ|, with its series near zero.
    let scale = if n < SMALL_ANGLE_RAD {
        2.0 / w * (1.0 - n * n / (3.0 * w * w))
    } else {
        2.0 * n.atan2(w) / n
    };
    v * scale
}

/// Rotation angle (rad, in [0, π]) between two attitudes, i.e. the angle of
/// Λ̃_a ∘ Λ_b.
pub fn error_angle(q_a: &UnitQuaternion<f64>, q_b: &UnitQuaternion<f64>) -> f64 {
    let d = q_a.inverse() * q_b;
    let quat = d.quaternion();
    2.0 * quat.imag().norm().atan2(quat.w.abs())
}

/// Λ ∘ δΛ: apply a rotation δΛ expressed in the body frame B (right product),
/// as the kinematics Λ̇ = ½ Λ ∘ ω do.
pub fn rotate_in_body(
    q_inertial_to_body: &UnitQuaternion<f64>,
    dq_body: &UnitQuaternion<f64>,
) -> UnitQuaternion<f64> {
    q_inertial_to_body * dq_body
}

/// δΛ ∘ Λ: apply a rotation δΛ expressed in the inertial frame I (left product).
pub fn rotate_in_inertial(
    dq_inertial: &UnitQuaternion<f64>,
    q_inertial_to_body: &UnitQuaternion<f64>,
) -> UnitQuaternion<f64> {
    dq_inertial * q_inertial_to_body
}

/// The body-frame error of an estimate with respect to a measurement,
/// Q = Λ̃_m ∘ Λ̂ (paper §3): Λ̂ = Λ_m ∘ Q, so Q is the rotation, in the body
/// frame, that carries the measured attitude onto the estimate.
pub fn error_quaternion_body(
    q_measured: &UnitQuaternion<f64>,
    q_estimate: &UnitQuaternion<f64>,
) -> UnitQuaternion<f64> {
    q_measured.inverse() * q_estimate
}

/// The same body-frame rotation expressed in the inertial frame:
/// δΛ_I = Λ ∘ δΛ_B ∘ Λ̃, so that δΛ_I ∘ Λ = Λ ∘ δΛ_B.
pub fn body_rotation_in_inertial(
    q_inertial_to_body: &UnitQuaternion<f64>,
    dq_body: &UnitQuaternion<f64>,
) -> UnitQuaternion<f64> {
    q_inertial_to_body * dq_body * q_inertial_to_body.inverse()
}

/// Remove the rounding drift of |Λ| that products of unit quaternions
/// accumulate (nalgebra's inverse is the conjugate, which assumes |Λ| = 1).
pub fn renormalised(q: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(q.into_inner())
}

/// Rotation about the same axis by a fraction of the (short) angle: Q(e, f·φ).
pub fn scale_rotation(q: &UnitQuaternion<f64>, fraction: f64) -> UnitQuaternion<f64> {
    quaternion_from_rotation_vector(&(rotation_vector_from_quaternion(q) * fraction))
}

#[cfg(test)]
// Exact float comparisons in the tests are of exactly representable values.
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;
    use std::f64::consts::PI;

    fn axis_angle(axis: [f64; 3], angle: f64) -> UnitQuaternion<f64> {
        let e = Vector3::from(axis).normalize();
        UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_unchecked(e), angle)
    }

    #[test]
    fn mrp_is_axis_times_tan_quarter_angle() {
        let angle = 1.2;
        let q = axis_angle([1.0, 2.0, -2.0], angle);
        let sigma = mrp_from_quaternion(&q);
        let expected = Vector3::new(1.0, 2.0, -2.0) / 3.0 * (angle / 4.0).tan();
        assert_abs_diff_eq!(sigma, expected, epsilon = 1e-15);
    }

    #[test]
    fn mrp_round_trip_and_sign_independence() {
        for &angle in &[0.0, 1e-9, 0.3, 2.0, PI - 1e-6, PI] {
            let q = axis_angle([0.3, -0.5, 0.8], angle);
            let sigma = mrp_from_quaternion(&q);
            assert!(sigma.norm() <= 1.0 + 1e-15);
            // −Λ is the same attitude and must give the same (short) MRP.
            let minus_q = UnitQuaternion::new_unchecked(-q.into_inner());
            assert_abs_diff_eq!(mrp_from_quaternion(&minus_q), sigma, epsilon = 1e-15);
            assert!(error_angle(&quaternion_from_mrp(&sigma), &q) < 1e-15);
        }
    }

    #[test]
    fn long_rotation_maps_to_short_mrp() {
        // 270° about z is −90° about z: |σ| = tan(90°/4) ≤ 1.
        let q = axis_angle([0.0, 0.0, 1.0], 1.5 * PI);
        let sigma = mrp_from_quaternion(&q);
        assert_abs_diff_eq!(
            sigma,
            Vector3::new(0.0, 0.0, -(PI / 8.0).tan()),
            epsilon = 1e-15
        );
    }

    #[test]
    fn shadow_set_is_the_same_attitude() {
        let sigma = Vector3::new(0.9, -0.7, 0.4); // |σ| > 1
        let shadow = mrp_shadow(&sigma);
        assert_abs_diff_eq!(shadow.norm() * sigma.norm(), 1.0, epsilon = 1e-15);
        assert!(error_angle(&quaternion_from_mrp(&sigma), &quaternion_from_mrp(&shadow)) < 1e-14);
        let canonical = mrp_canonical(&sigma);
        assert!(canonical.norm() < 1.0);
        assert_abs_diff_eq!(canonical, shadow, epsilon = 0.0);
        let inside = Vector3::new(0.1, 0.2, 0.3);
        assert_abs_diff_eq!(mrp_canonical(&inside), inside, epsilon = 0.0);
    }

    #[test]
    fn quaternion_from_mrp_is_the_paper_formula() {
        let sigma = Vector3::new(0.2, -0.1, 0.05);
        let s2 = sigma.norm_squared();
        let q = quaternion_from_mrp(&sigma);
        assert_abs_diff_eq!(q.w, (1.0 - s2) / (1.0 + s2), epsilon = 2e-16);
        assert_abs_diff_eq!(q.imag(), sigma * 2.0 / (1.0 + s2), epsilon = 2e-16);
    }

    #[test]
    fn rotation_vector_round_trip_small_and_large() {
        for &scale in &[0.0, 1e-12, 1e-7, 1e-3, 0.5, 3.0] {
            let phi = Vector3::new(0.6, -0.64, 0.48) * scale;
            let q = quaternion_from_rotation_vector(&phi);
            assert_abs_diff_eq!(rotation_vector_from_quaternion(&q), phi, epsilon = 1e-15);
            assert_abs_diff_eq!(q.angle(), scale, epsilon = 1e-15);
        }
    }

    #[test]
    fn rotation_vector_agrees_with_nalgebra() {
        let phi = Vector3::new(0.1, 0.2, -0.3);
        let q = quaternion_from_rotation_vector(&phi);
        let reference = UnitQuaternion::from_scaled_axis(phi);
        assert!(error_angle(&q, &reference) < 1e-15);
    }

    #[test]
    fn error_angle_of_known_rotations() {
        let a = axis_angle([1.0, 1.0, 0.0], 0.4);
        let b = a * axis_angle([0.0, 0.0, 1.0], 1e-6);
        assert_abs_diff_eq!(error_angle(&a, &b), 1e-6, epsilon = 2e-15);
        assert_abs_diff_eq!(error_angle(&a, &a), 0.0, epsilon = 0.0);
        let c = a * axis_angle([0.0, 1.0, 0.0], PI);
        assert_abs_diff_eq!(error_angle(&a, &c), PI, epsilon = 1e-12);
    }

    #[test]
    fn body_and_inertial_rotations_are_consistent() {
        let q = axis_angle([0.2, -0.9, 0.4], 0.8);
        let d_body = axis_angle([1.0, 0.0, 0.0], 0.01);
        let via_body = rotate_in_body(&q, &d_body);
        let via_inertial = rotate_in_inertial(&body_rotation_in_inertial(&q, &d_body), &q);
        assert!(error_angle(&via_body, &via_inertial) < 1e-15);
        // A body-frame rotation about body x leaves the body x axis fixed in I.
        let x_inertial_before = q.transform_vector(&Vector3::x());
        let x_inertial_after = via_body.transform_vector(&Vector3::x());
        assert_abs_diff_eq!(x_inertial_before, x_inertial_after, epsilon = 1e-15);
    }

    #[test]
    fn error_quaternion_carries_measurement_onto_estimate() {
        let q_measured = axis_angle([0.0, 1.0, 1.0], 1.0);
        let delta = axis_angle([1.0, -1.0, 0.5], 2e-5);
        let q_estimate = q_measured * delta;
        let err = error_quaternion_body(&q_measured, &q_estimate);
        assert!(error_angle(&err, &delta) < 1e-15);
    }

    #[test]
    fn scale_rotation_takes_a_fraction_of_the_angle() {
        let q = axis_angle([0.0, 0.6, 0.8], 0.5);
        let half = scale_rotation(&q, 0.5);
        assert!(error_angle(&(half * half), &q) < 1e-15);
        let back = scale_rotation(&q, -1.0);
        assert!(error_angle(&(q * back), &UnitQuaternion::identity()) < 1e-15);
    }
}
