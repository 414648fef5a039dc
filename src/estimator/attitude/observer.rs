//! The discrete nonlinear Luenberger observer for attitude and gyro bias
//! (paper §3; paper map in [`crate::estimator`]):
//!
//! Q_k = Λ̃^a_m,k ∘ Λ̂_k = (cos φ/2, e^q sin φ/2),
//! Λ̂_k+1 = R̂_k ∘ ΔP_k,  ΔP_k = Q(e^q, −g1·φ),
//! b̂_k+1 = b̂_k + Δp_k,  Δp_k = 4·g2·σ^q  (σ^q = MRP of Q_k, 4σ^q ≈ φ e^q).
//!
//! Signs. Λ̂ = Λ^a_m ∘ Q, so Q is the body-frame rotation that carries the
//! measurement onto the estimate; the correction must turn the estimate back
//! *toward* the measurement, i.e. by −g1·φ about e^q (the paper's ΔP written
//! with +g1φ assumes the opposite order in Q). An estimate ahead of the
//! measurement by φe^q means the compensated rate was too high, i.e. b̂ too
//! small: 4g2σ^q is the body-rate excess to remove, and b̂ (in G, as it
//! appears in the measured rate) grows by the G-image of it
//! ([`Compensation::bias_change_g`]). The unit tests pin both signs: a
//! perturbed estimate converges, and a wrong bias is learned.
//!
//! Late measurements. The measurement is valid at t_a, which lies in the past
//! of the integration front t. With R = Λ̂(t_a)⁻¹ ∘ Λ̂(t) (the body rotation
//! from t_a to t) the correction is transported:
//! Λ̂'(t) = Λ̂(t) ∘ (R̃ ∘ ΔP ∘ R) = [Λ̂(t_a) ∘ ΔP ∘ Λ̂(t_a)⁻¹] ∘ Λ̂(t),
//! a left multiplication by one inertial rotation. The bias estimate changed
//! at t_a too, but the stretch (t_a, t] was integrated with the old one; the
//! front is therefore also rotated by −Δω·(t − t_a) in the body frame, Δω the
//! body-rate change, which is the first-order effect of having applied the
//! new bias from t_a; the neglected commutator ½|ω×Δω|(t − t_a)² is below
//! 1e-3 arcsec for rates under 1 deg/s, latencies under 0.3 s and bias steps
//! up to 1 arcsec/s (the largest, at the first updates).
//!
//! [`Compensation::bias_change_g`]: crate::estimator::imu::compensation::Compensation::bias_change_g

use crate::estimator::attitude::observer_gains::ObserverGains;
use crate::estimator::attitude::rotation::{
    error_quaternion_body, mrp_from_quaternion, quaternion_from_rotation_vector, renormalised,
    rotation_vector_from_quaternion,
};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// The observer's correction for one measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correction {
    /// φ e^q: rotation vector of Q (body frame, rad), estimate minus measurement.
    pub error_body: Vector3<f64>,
    /// ΔP = Q(e^q, −g1 φ), applied on the right of the estimate at t_a.
    pub dq_body: UnitQuaternion<f64>,
    /// 4·g2·σ^q: body-rate excess to remove from the compensated rate (rad/s).
    pub rate_excess_body: Vector3<f64>,
}

impl Correction {
    /// Error angle φ (rad).
    pub fn angle(&self) -> f64 {
        self.error_body.norm()
    }
}

/// φe^q and σ^q of Q = Λ̃^a_m ∘ Λ̂ (body frame).
fn error_and_mrp(
    q_measured: &UnitQuaternion<f64>,
    q_estimate_at_measurement: &UnitQuaternion<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let q_error = error_quaternion_body(q_measured, q_estimate_at_measurement);
    (
        rotation_vector_from_quaternion(&q_error),
        mrp_from_quaternion(&q_error),
    )
}

/// The correction of the estimate at t_a by the measurement valid at t_a.
pub fn correction(
    q_measured: &UnitQuaternion<f64>,
    q_estimate_at_measurement: &UnitQuaternion<f64>,
    gains: &ObserverGains,
) -> Correction {
    let (error_body, sigma_q) = error_and_mrp(q_measured, q_estimate_at_measurement);
    Correction {
        error_body,
        dq_body: quaternion_from_rotation_vector(&(error_body * -gains.g1)),
        rate_excess_body: sigma_q * (4.0 * gains.g2),
    }
}

/// The same correction with a gain matrix per term (body frame): ΔP =
/// exp(−G1·φe^q), Δp = G2·4σ^q — for a head whose noise differs between
/// axes ([`crate::estimator::attitude::star_head`]); `g1 = g·I` is
/// [`correction`].
pub fn correction_with_gain_matrices(
    q_measured: &UnitQuaternion<f64>,
    q_estimate_at_measurement: &UnitQuaternion<f64>,
    g1: &Matrix3<f64>,
    g2: &Matrix3<f64>,
) -> Correction {
    let (error_body, sigma_q) = error_and_mrp(q_measured, q_estimate_at_measurement);
    Correction {
        error_body,
        dq_body: quaternion_from_rotation_vector(&-(g1 * error_body)),
        rate_excess_body: g2 * (sigma_q * 4.0),
    }
}

/// The inertial-frame rotation Λ̂(t_a) ∘ ΔP ∘ Λ̂(t_a)⁻¹ that the correction
/// amounts to on the whole trajectory.
pub fn inertial_rotation(
    q_estimate_at_measurement: &UnitQuaternion<f64>,
    correction: &Correction,
) -> UnitQuaternion<f64> {
    renormalised(
        &(q_estimate_at_measurement * correction.dq_body * q_estimate_at_measurement.inverse()),
    )
}

/// The corrected estimate at the front t, `elapsed` = t − t_a after the
/// measurement: the transported attitude correction, then the effect of the
/// bias change over the elapsed time.
pub fn corrected_front(
    q_front: &UnitQuaternion<f64>,
    q_estimate_at_measurement: &UnitQuaternion<f64>,
    correction: &Correction,
    elapsed: f64,
) -> UnitQuaternion<f64> {
    let transported = inertial_rotation(q_estimate_at_measurement, correction) * q_front;
    renormalised(
        &(transported * quaternion_from_rotation_vector(&(correction.rate_excess_body * -elapsed))),
    )
}

#[cfg(test)]
// Exact float comparisons in the tests are of exactly representable values.
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::estimator::attitude::observer_gains::{SingleAxisCovariance, SingleAxisNoise};
    use crate::estimator::attitude::rotation::error_angle;
    use approx::assert_abs_diff_eq;

    use crate::units::ARCSEC;

    fn attitude() -> UnitQuaternion<f64> {
        quaternion_from_rotation_vector(&Vector3::new(0.4, -1.1, 0.7))
    }

    #[test]
    fn error_is_estimate_minus_measurement_in_body() {
        let q_m = attitude();
        let delta = Vector3::new(10.0, -5.0, 2.0) * ARCSEC;
        let q_est = q_m * quaternion_from_rotation_vector(&delta);
        let c = correction(&q_m, &q_est, &ObserverGains { g1: 0.5, g2: 0.01 });
        // Absolute rounding of the quaternion components, ~1e-16 rad.
        assert_abs_diff_eq!(c.error_body, delta, epsilon = 1e-15);
        // 4σ^q ≈ φe^q to third order.
        assert_abs_diff_eq!(c.rate_excess_body, delta * 0.01, epsilon = 1e-16);
    }

    #[test]
    fn perturbed_estimate_converges_toward_the_measurement() {
        let q_true = attitude();
        let mut q_est = q_true
            * quaternion_from_rotation_vector(&(Vector3::new(1.0, 2.0, -2.0) * 100.0 * ARCSEC));
        let gains = ObserverGains { g1: 0.3, g2: 0.0 };
        let mut previous = error_angle(&q_est, &q_true);
        assert_abs_diff_eq!(previous, 300.0 * ARCSEC, epsilon = 1e-12);
        for _ in 0..50 {
            let c = correction(&q_true, &q_est, &gains);
            q_est = corrected_front(&q_est, &q_est, &c, 0.0);
            let err = error_angle(&q_est, &q_true);
            // Each update removes the fraction g1 of the error.
            assert_abs_diff_eq!(err, previous * 0.7, epsilon = 1e-14);
            previous = err;
        }
        assert!(previous < 1e-4 * ARCSEC);
    }

    #[test]
    fn g1_of_one_lands_on_the_measurement() {
        let q_m = attitude();
        let q_est = q_m * quaternion_from_rotation_vector(&Vector3::new(0.01, 0.02, 0.0));
        let c = correction(&q_m, &q_est, &ObserverGains { g1: 1.0, g2: 0.0 });
        assert!(error_angle(&corrected_front(&q_est, &q_est, &c, 0.0), &q_m) < 1e-15);
    }

    #[test]
    fn transport_equals_correcting_at_ta_then_propagating() {
        // Estimate at t_a, then a known body rotation R to the front t.
        let q_ta = attitude();
        let r = quaternion_from_rotation_vector(&Vector3::new(0.003, -0.002, 0.004));
        let q_front = q_ta * r;
        let q_m = q_ta * quaternion_from_rotation_vector(&(Vector3::new(-3.0, 4.0, 1.0) * ARCSEC));
        let c = correction(&q_m, &q_ta, &ObserverGains { g1: 0.4, g2: 0.0 });
        // Corrected at t_a, then the same body motion R.
        let expected = q_ta * c.dq_body * r;
        let transported = corrected_front(&q_front, &q_ta, &c, 0.25);
        assert!(error_angle(&transported, &expected) < 1e-15);
        // The paper's form Λ̂(t) ∘ (R̃ ∘ ΔP ∘ R) is the same thing.
        let paper = q_front * (r.inverse() * c.dq_body * r);
        assert!(error_angle(&paper, &expected) < 1e-15);
    }

    /// Single-axis truth with a constant bias: the estimator integrates the
    /// measured rate minus b̂, the star tracker measures exactly once per
    /// second, the gains come from the time-varying covariance. Both attitude
    /// and bias must converge (this pins the sign of the bias update).
    #[test]
    fn bias_is_learned_with_the_right_sign() {
        let noise = SingleAxisNoise {
            star_tracker_sigma: 0.33 * ARCSEC,
            angle_random_walk: 0.0113 * ARCSEC,
            rate_random_walk: 1e-3 * ARCSEC,
        };
        let true_bias_body = Vector3::new(0.8, -0.5, 0.3) * ARCSEC; // rad/s
        let rate = Vector3::new(0.02, 0.01, -0.015); // rad/s, constant
        let mut cov = SingleAxisCovariance::new(0.33 * ARCSEC, 1.0 * ARCSEC);
        let mut q_true = attitude();
        let mut q_est = q_true;
        let mut bias_est_body = Vector3::zeros();
        let dt = 1.0 / 16.0;
        for second in 0..300 {
            for _ in 0..16 {
                q_true *= quaternion_from_rotation_vector(&(rate * dt));
                let measured = rate + true_bias_body;
                q_est *= quaternion_from_rotation_vector(&((measured - bias_est_body) * dt));
                cov.propagate(dt, &noise, 0.0);
            }
            let gains = cov.update(noise.star_tracker_sigma);
            let c = correction(&q_true, &q_est, &gains);
            q_est = corrected_front(&q_est, &q_est, &c, 0.0);
            bias_est_body += c.rate_excess_body;
            if second == 299 {
                let bias_error = (bias_est_body - true_bias_body).norm() / ARCSEC;
                let attitude_error = error_angle(&q_est, &q_true) / ARCSEC;
                println!("after 300 s: bias error {bias_error:.2e} arcsec/s, attitude {attitude_error:.2e} arcsec");
                // today: 9.32e-8″/s and 1.16e-6″ (noiseless, so the figure
                // is the gains' convergence alone; `cargo test -p ads-gateway --lib observer::tests::bias_is_learned -- --nocapture`).
                assert!(bias_error < 2e-7, "{bias_error:e}");
                assert!(attitude_error < 2.5e-6, "{attitude_error:e}");
            }
        }
    }

    #[test]
    fn bias_change_over_the_latency_is_accounted_for() {
        // The front was propagated with a body rate too high by δ for
        // `elapsed` seconds: with g1 = 0 and the rate excess set to δ, the
        // corrected front equals propagating with the right rate.
        let q_ta = attitude();
        let omega = Vector3::new(0.01, 0.0, 0.0);
        let delta = Vector3::new(2e-5, -1e-5, 3e-5);
        let elapsed = 0.3;
        let q_front_wrong = q_ta * quaternion_from_rotation_vector(&((omega + delta) * elapsed));
        let q_front_right = q_ta * quaternion_from_rotation_vector(&(omega * elapsed));
        let c = Correction {
            error_body: Vector3::zeros(),
            dq_body: UnitQuaternion::identity(),
            rate_excess_body: delta,
        };
        let fixed = corrected_front(&q_front_wrong, &q_ta, &c, elapsed);
        // Residual is the commutator ½|ω×δ|t² ≈ 1.6e-8 rad ≈ 3.4e-3 arcsec
        // here, for a bias step ten times the largest the observer makes.
        let residual = error_angle(&fixed, &q_front_right);
        assert_abs_diff_eq!(
            residual,
            0.5 * omega.cross(&delta).norm() * elapsed * elapsed,
            epsilon = 1e-10
        );
        assert!(error_angle(&q_front_wrong, &q_front_right) > 1.0 * ARCSEC);
    }
}
