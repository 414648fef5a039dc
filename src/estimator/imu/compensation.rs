//! Compensation of the filtered IMU signal (paper §3).
//!
//! The IMU measures ω^g_m = (1 + m)·S^Δ·(ω + b^g) in its basis G (paper eq. 1).
//! With the current estimates m̂, Ŝ^Δ and b̂ — where b̂ is the bias *as it
//! appears in the measured rate*, (1 + m)S^Δ b^g in G, which is what the
//! observer can see — the paper forms on each interval [t_k, t_k+1]
//!
//! î_k(τ) = (1 − m̂)(Ŝ^Δ)ᵀ(ĩ_k(τ) − b̂τ),   ω̂_k(τ) = dî_k/dτ,
//!
//! i.e. the quasi-coordinate increment and rate in the star-tracker basis A,
//! which is the body basis B under the paper's simplification B = S.
//!
//! Scale model: (1 − m̂) is the first-order inverse of (1 + m̂); the paper
//! accepts it because 1 − m² ≈ 1. At |m| = 0.01 the neglected m² = 1e-4 is
//! four times the paper's own calibration accuracy of 0.025 %, so the exact
//! inverse 1/(1 + m̂) is the default and the paper's form an option.
//!
//! ĩ_k is a quintic in τ and the map is affine, so î_k is again a quintic:
//! the compensated segment is computed once per interval and the ODE right
//! hand side evaluates a polynomial.

use crate::estimator::imu::two_pass_filter::QuinticSegment;
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// How the scale-factor estimate m̂ is removed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScaleModel {
    /// 1/(1 + m̂): exact.
    #[default]
    ExactInverse,
    /// (1 − m̂): the paper's first-order form.
    PaperFirstOrder,
}

/// The current calibration and bias estimates used to compensate the IMU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compensation {
    /// m̂: scale-factor variation.
    pub scale_error: f64,
    /// Ŝ^Δ: orthogonal matrix taking A (= B) coordinates to G coordinates.
    pub s_delta_g_from_a: Matrix3<f64>,
    /// b̂ in G (rad/s), as it appears in the measured rate.
    pub bias_g: Vector3<f64>,
    /// 1/(1 + m̂) or 1 − m̂.
    pub scale_model: ScaleModel,
    /// The full gyro matrix M̂ (G from body), when the full model is
    /// calibrated: then the linear part is M̂⁻¹ and m̂, Ŝ^Δ are only its
    /// paper-model view.
    pub gyro_matrix: Option<Matrix3<f64>>,
}

impl Compensation {
    /// No calibration, no bias.
    pub fn identity(scale_model: ScaleModel) -> Compensation {
        Compensation {
            scale_error: 0.0,
            s_delta_g_from_a: Matrix3::identity(),
            bias_g: Vector3::zeros(),
            scale_model,
            gyro_matrix: None,
        }
    }

    /// S^Δ as the exact rotation of the misalignment vector Δ (rad),
    /// S^Δ = exp([Δ×]) ≈ I + [Δ×].
    pub fn misalignment_matrix(misalignment: &Vector3<f64>) -> Matrix3<f64> {
        *Rotation3::from_scaled_axis(*misalignment).matrix()
    }

    /// The scalar that undoes (1 + m̂).
    pub fn scale_inverse(&self) -> f64 {
        match self.scale_model {
            ScaleModel::ExactInverse => 1.0 / (1.0 + self.scale_error),
            ScaleModel::PaperFirstOrder => 1.0 - self.scale_error,
        }
    }

    /// The linear part of the map, G → A: k·(Ŝ^Δ)ᵀ, or M̂⁻¹ for the full
    /// model.
    pub fn g_to_body(&self) -> Matrix3<f64> {
        match self.gyro_matrix.and_then(|m| m.try_inverse()) {
            Some(inverse) => inverse,
            None => self.s_delta_g_from_a.transpose() * self.scale_inverse(),
        }
    }

    /// The sensor model's forward map, body → G: (1 + m̂)Ŝ^Δ, or M̂.
    pub fn body_to_g(&self) -> Matrix3<f64> {
        self.gyro_matrix
            .unwrap_or(self.s_delta_g_from_a * (1.0 + self.scale_error))
    }

    /// ω̂ in B for a measured rate in G (rad/s).
    pub fn rate_body(&self, omega_g: &Vector3<f64>) -> Vector3<f64> {
        self.g_to_body() * (omega_g - self.bias_g)
    }

    /// The change of b̂ (in G) that changes the compensated body rate by
    /// −`delta_rate_body`; the inverse of the linear part.
    pub fn bias_change_g(&self, delta_rate_body: &Vector3<f64>) -> Vector3<f64> {
        match self.gyro_matrix {
            Some(m) => m * delta_rate_body,
            None => self.s_delta_g_from_a * delta_rate_body / self.scale_inverse(),
        }
    }

    /// î_k(τ) = k(Ŝ^Δ)ᵀ(ĩ_k(τ) − b̂τ) as a quintic segment in B.
    pub fn apply(&self, raw_g: &QuinticSegment) -> QuinticSegment {
        let m = self.g_to_body();
        let mut coeffs = raw_g.coeffs.map(|c| m * c);
        // −b̂τ = −b̂·h·u adds to the linear coefficient in u.
        coeffs[1] -= m * (self.bias_g * raw_g.duration);
        QuinticSegment {
            coeffs,
            duration: raw_g.duration,
        }
    }
}

#[cfg(test)]
// Exact float comparisons in the tests are of exactly representable values.
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn sample_segment() -> QuinticSegment {
        QuinticSegment::hermite(
            [
                Vector3::zeros(),
                Vector3::new(1e-3, -2e-3, 5e-4),
                Vector3::new(1e-4, 0.0, -3e-4),
            ],
            [
                Vector3::new(7e-5, -1.2e-4, 3e-5),
                Vector3::new(1.1e-3, -1.9e-3, 4e-4),
                Vector3::new(2e-4, 1e-4, -3e-4),
            ],
            0.0625,
        )
    }

    fn calibrated(model: ScaleModel) -> Compensation {
        Compensation {
            scale_error: 0.008,
            s_delta_g_from_a: Compensation::misalignment_matrix(&Vector3::new(1e-4, -2e-4, 5e-5)),
            bias_g: Vector3::new(4.8e-6, -2.4e-6, 1e-6),
            scale_model: model,
            gyro_matrix: None,
        }
    }

    #[test]
    fn identity_passes_the_signal_through() {
        let raw = sample_segment();
        let out = Compensation::identity(ScaleModel::ExactInverse).apply(&raw);
        assert_eq!(out, raw);
    }

    #[test]
    fn compensated_segment_is_the_paper_formula_pointwise() {
        let raw = sample_segment();
        for model in [ScaleModel::ExactInverse, ScaleModel::PaperFirstOrder] {
            let c = calibrated(model);
            let out = c.apply(&raw);
            let k = match model {
                ScaleModel::ExactInverse => 1.0 / 1.008,
                ScaleModel::PaperFirstOrder => 1.0 - 0.008,
            };
            for j in 0..=8 {
                let tau = j as f64 / 8.0 * raw.duration;
                let expected =
                    c.s_delta_g_from_a.transpose() * (raw.value(tau) - c.bias_g * tau) * k;
                assert_abs_diff_eq!(out.value(tau), expected, epsilon = 1e-19);
                let expected_rate = c.s_delta_g_from_a.transpose() * (raw.rate(tau) - c.bias_g) * k;
                assert_abs_diff_eq!(out.rate(tau), expected_rate, epsilon = 1e-18);
                assert_abs_diff_eq!(out.rate(tau), c.rate_body(&raw.rate(tau)), epsilon = 1e-18);
            }
        }
    }

    #[test]
    fn exact_model_recovers_the_true_rate() {
        // Measured rate of the paper's model with known m, S^Δ, b: the exact
        // compensation with the true parameters returns ω exactly.
        let m = 0.01;
        let s = Compensation::misalignment_matrix(&Vector3::new(3e-5, 1e-5, -2e-5));
        let b = Vector3::new(4e-6, -1e-6, 2e-6);
        let omega = Vector3::new(0.05, -0.07, 0.03);
        let measured = s * (omega + b) * (1.0 + m);
        let c = Compensation {
            scale_error: m,
            s_delta_g_from_a: s,
            bias_g: s * b * (1.0 + m),
            scale_model: ScaleModel::ExactInverse,
            gyro_matrix: None,
        };
        assert_abs_diff_eq!(c.rate_body(&measured), omega, epsilon = 1e-16);
        // The paper's first-order form leaves the m² term.
        let paper = Compensation {
            scale_model: ScaleModel::PaperFirstOrder,
            ..c
        };
        assert_abs_diff_eq!(
            paper.rate_body(&measured),
            omega * (1.0 - m * m),
            epsilon = 1e-16
        );
    }

    #[test]
    fn bias_change_moves_the_body_rate_by_minus_delta() {
        let c = calibrated(ScaleModel::ExactInverse);
        let omega_g = Vector3::new(0.01, 0.02, -0.01);
        let delta_body = Vector3::new(1e-6, -3e-6, 2e-6);
        let mut moved = c;
        moved.bias_g += c.bias_change_g(&delta_body);
        assert_abs_diff_eq!(
            moved.rate_body(&omega_g),
            c.rate_body(&omega_g) - delta_body,
            epsilon = 1e-17
        );
    }

    #[test]
    fn full_gyro_matrix_is_inverted_exactly() {
        let mut m = Compensation::misalignment_matrix(&Vector3::new(3e-5, 1e-5, -2e-5)) * 1.004;
        m[(1, 0)] += 5e-5;
        m[(2, 2)] += 2e-4;
        let b = Vector3::new(4e-6, -1e-6, 2e-6);
        let omega = Vector3::new(0.05, -0.07, 0.03);
        let c = Compensation {
            gyro_matrix: Some(m),
            bias_g: m * b,
            ..Compensation::identity(ScaleModel::ExactInverse)
        };
        assert_abs_diff_eq!(c.rate_body(&(m * (omega + b))), omega, epsilon = 1e-16);
        assert_abs_diff_eq!(c.body_to_g(), m, epsilon = 0.0);
        let delta = Vector3::new(1e-6, -3e-6, 2e-6);
        assert_abs_diff_eq!(
            c.g_to_body() * c.bias_change_g(&delta),
            delta,
            epsilon = 1e-18
        );
    }

    #[test]
    fn misalignment_matrix_is_first_order_cross_product() {
        let delta = Vector3::new(1e-5, -2e-5, 3e-5);
        let s = Compensation::misalignment_matrix(&delta);
        let first_order = Matrix3::identity() + delta.cross_matrix();
        assert_abs_diff_eq!(s, first_order, epsilon = 1e-9);
        assert_abs_diff_eq!(s * s.transpose(), Matrix3::identity(), epsilon = 1e-15);
    }
}
