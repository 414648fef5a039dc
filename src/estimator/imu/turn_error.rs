//! The residual scale-factor and misalignment error of the compensation in
//! use, as a per-axis error model for the covariances the estimators report.
//!
//! Why: the compensated rate is wrong by δω = (δm·I + [δΔ×])ω (first order
//! in the residual scale error δm and misalignment δΔ of G against A; paper
//! eq. for ω̂ = (1 − m̂)(Ŝ^Δ)ᵀ(ω_m − b̂), §2), so an angle θ turned (body frame)
//! leaves the attitude error e = δm·θ + δΔ × θ. With δm and the three δΔ_k
//! independent (σ_m, σ_Δk), its variance about body axis i is
//!
//! var e_x = σ_m²θ_x² + σ_Δy²θ_z² + σ_Δz²θ_y²,
//! var e_y = σ_m²θ_y² + σ_Δz²θ_x² + σ_Δx²θ_z²,
//! var e_z = σ_m²θ_z² + σ_Δx²θ_y² + σ_Δy²θ_x²:
//!
//! a turn about x puts the scale error on x and the misalignment on y and z.
//! The same map takes a rate change to the change of the apparent bias.
//! Charging every axis with (σ_m² + |σ_Δ|²)|θ|², as one scalar σ does,
//! over-states each axis's variance by 3–4× after a turn about one axis.
//!
//! The σ are the calibration's own (its covariance), or the configured
//! uncalibrated / externally calibrated ones
//! (`[estimator.compensation]`), per axis.

use crate::estimator::types::CalibrationUncertainty;
use nalgebra::Vector3;

/// 1σ of the residual scale error and of the misalignment per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnErrorModel {
    /// σ_m (dimensionless).
    pub scale_sigma: f64,
    /// σ_Δ per axis of G against A (rad).
    pub misalignment_sigma: Vector3<f64>,
}

impl TurnErrorModel {
    /// The same misalignment σ about every axis (rad).
    pub fn isotropic(scale_sigma: f64, misalignment_sigma: f64) -> TurnErrorModel {
        TurnErrorModel {
            scale_sigma,
            misalignment_sigma: Vector3::repeat(misalignment_sigma),
        }
    }

    /// A calibration's own 1σ times `factor`.
    pub fn from_uncertainty(uncertainty: &CalibrationUncertainty, factor: f64) -> TurnErrorModel {
        TurnErrorModel {
            scale_sigma: factor * uncertainty.scale_error_sigma,
            misalignment_sigma: Vector3::from(uncertainty.misalignment_sigma) * factor,
        }
    }

    /// No residual error (a calibration without an uncertainty).
    pub fn zero() -> TurnErrorModel {
        TurnErrorModel::isotropic(0.0, 0.0)
    }

    /// One σ for all of it, √(σ_m² + |σ_Δ|²): the scalar charged on every
    /// axis by the observer's gain design.
    pub fn scalar_sigma(&self) -> f64 {
        (self.scale_sigma.powi(2) + self.misalignment_sigma.norm_squared()).sqrt()
    }

    /// Variance per body axis of (δm·I + [δΔ×])·`v` (rad² per rad² of `v`:
    /// an angle turned gives an attitude variance, a rate a rate variance).
    pub fn variance_per_axis(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let s2 = self
            .misalignment_sigma
            .component_mul(&self.misalignment_sigma);
        let m2 = self.scale_sigma * self.scale_sigma;
        let v2 = v.component_mul(v);
        Vector3::new(
            m2 * v2.x + s2.y * v2.z + s2.z * v2.y,
            m2 * v2.y + s2.z * v2.x + s2.x * v2.z,
            m2 * v2.z + s2.x * v2.y + s2.y * v2.x,
        )
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn a_turn_about_one_axis_puts_scale_on_it_and_misalignment_across() {
        let model = TurnErrorModel {
            scale_sigma: 2.0,
            misalignment_sigma: Vector3::new(3.0, 5.0, 7.0),
        };
        let v = model.variance_per_axis(&Vector3::new(1.0, 0.0, 0.0));
        assert_eq!(v, Vector3::new(4.0, 49.0, 25.0));
        let v = model.variance_per_axis(&Vector3::new(0.0, 0.0, 2.0));
        assert_eq!(v, Vector3::new(100.0, 36.0, 16.0));
    }

    /// The closed form against sampled errors (δm·I + [δΔ×])·θ.
    #[test]
    fn matches_the_variance_of_sampled_errors() {
        let model = TurnErrorModel {
            scale_sigma: 1e-5,
            misalignment_sigma: Vector3::new(2e-7, 1e-7, 3e-7),
        };
        let theta = Vector3::new(0.7, -1.1, 0.4);
        // Every sign combination of ±1σ: the mean square per axis is exact.
        let mut sum = Vector3::zeros();
        let mut n = 0.0;
        for bits in 0..16u32 {
            let sign = |k: u32| if bits & (1 << k) == 0 { 1.0 } else { -1.0 };
            let dm = sign(0) * model.scale_sigma;
            let dd = Vector3::new(
                sign(1) * model.misalignment_sigma.x,
                sign(2) * model.misalignment_sigma.y,
                sign(3) * model.misalignment_sigma.z,
            );
            let e = theta * dm + dd.cross(&theta);
            sum += e.component_mul(&e);
            n += 1.0;
        }
        assert_relative_eq!(
            sum / n,
            model.variance_per_axis(&theta),
            max_relative = 1e-12
        );
        // The scalar model charges every axis with the whole of it.
        let scalar = model.scalar_sigma().powi(2) * theta.norm_squared();
        assert!(model.variance_per_axis(&theta).max() < scalar);
    }
}
