//! The MEKF's output attitude blended with the calibration filter's
//! (`mekf.calibration_filter_attitude_weight` = w, 0 = off): at each star
//! measurement both filters fuse (valid at t_a), the body-frame difference
//!
//! δ = rotvec(Λ̂_mekf(t_a)⁻¹ ∘ Λ̂_cal(t_a)),
//!
//! is taken, and every output until the next such measurement is
//! Λ̂_out = Λ̂ ∘ exp(w·δ): the weighted mean of the two estimates, the
//! MEKF's own state untouched (its next innovation is its own). Only
//! astro-corrected outputs are blended: on the IMU alone the two estimates
//! drift apart with their own bias errors and a δ from before the gap is
//! stale (held over the inertial-only outputs, as first tried, it raised
//! their RMS on the paper scenario).
//!
//! The σ out of a blended output is (1 − w)·σ_mekf + w·σ_cal per body axis
//! (their ratio at t_a applied to the MEKF's σ at the output's time of
//! validity): the σ of the weighted mean of two fully correlated errors,
//! an upper bound whatever their correlation (0.7–0.9 measured). With the
//! MEKF's σ alone, before the first calibration, the σ sent was ~1.7× the
//! blend's error (`scripts/floor-gap` row 1h: pre-calibration attitude NEES
//! 1.08 against [1.98, 4.23]; with this σ 2.37).
//!
//! Why: the calibration filter estimates attitude jointly with the gyro
//! calibration (and so without the residual calibration error the MEKF
//! carries only as consider parameters), the MEKF with its own bias model
//! (the orbit harmonic): their errors share the star noise but not the
//! rest, so their mean is better than either (README, "Observer or MEKF,
//! against the analytic floor": `scripts/floor-gap` row 1h against 1g).
//!
//! A calibration filter that has just (re)initialised its attitude from one
//! measurement (σ_n, ~5× the MEKF's steady σ) or whose last measurement was
//! gated gives no δ (the previous one is dropped): the blend is used only
//! while its worst-axis attitude σ is within [`SIGMA_RATIO_MAX`] of the
//! MEKF's.

use crate::estimator::attitude::rotation::{
    error_quaternion_body, quaternion_from_rotation_vector, rotation_vector_from_quaternion,
};
use crate::estimator::config::{EstimatorConfig, EstimatorKind};
use crate::estimator::types::Mode;
use nalgebra::{UnitQuaternion, Vector3};

/// The calibration filter's worst-axis attitude σ may be at most this
/// multiple of the MEKF's for its attitude to be blended in: a freshly
/// initialised one (σ_n = 0.33″ against the MEKF's ~0.07″) is not.
pub const SIGMA_RATIO_MAX: f64 = 2.0;

/// The offset applied to the outputs (body frame, rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AttitudeBlend {
    /// w (0: off).
    weight: f64,
    /// w·δ from the last measurement both filters fused.
    offset_body: Vector3<f64>,
    /// (1 − w) + w·σ_cal/σ_mekf per body axis at that measurement (1: no
    /// blend).
    sigma_scale_body: Vector3<f64>,
}

impl AttitudeBlend {
    /// A blend with weight `weight` ∈ [0, 1] on the calibration filter.
    pub fn new(weight: f64) -> AttitudeBlend {
        AttitudeBlend {
            weight,
            offset_body: Vector3::zeros(),
            sigma_scale_body: Vector3::repeat(1.0),
        }
    }

    /// The configuration's blend: `mekf.calibration_filter_attitude_weight`
    /// with the MEKF, off with the observer.
    pub fn from_config(config: &EstimatorConfig) -> AttitudeBlend {
        AttitudeBlend::new(match config.kind {
            EstimatorKind::Mekf => config.mekf.calibration_filter_attitude_weight,
            EstimatorKind::Observer => 0.0,
        })
    }

    /// Whether it can change an output.
    pub fn is_on(&self) -> bool {
        self.weight > 0.0
    }

    /// Both filters at the same t_a: the MEKF's attitude and σ per body
    /// axis, the calibration filter's if it updated there (None: no blend
    /// until the next measurement).
    pub fn update(
        &mut self,
        (q_mekf, sigma_mekf): (&UnitQuaternion<f64>, &Vector3<f64>),
        calibration_filter: Option<(UnitQuaternion<f64>, Vector3<f64>)>,
    ) {
        let usable = |sigma_cal: &Vector3<f64>| {
            sigma_cal.max() <= SIGMA_RATIO_MAX * sigma_mekf.max() && sigma_mekf.min() > 0.0
        };
        let Some((q_cal, sigma_cal)) = calibration_filter.filter(|(_, sigma)| usable(sigma)) else {
            self.clear();
            return;
        };
        // error_quaternion_body(a, b) = a⁻¹ ∘ b: Λ̂_cal = Λ̂_mekf ∘ exp(δ).
        let delta = rotation_vector_from_quaternion(&error_quaternion_body(q_mekf, &q_cal));
        self.offset_body = delta * self.weight;
        let w = self.weight;
        self.sigma_scale_body =
            sigma_cal.zip_map(sigma_mekf, |cal, mekf| (1.0 - w) + w * cal / mekf);
    }

    /// Forget the offset (the attitude was re-initialised).
    pub fn clear(&mut self) {
        self.offset_body = Vector3::zeros();
        self.sigma_scale_body = Vector3::repeat(1.0);
    }

    /// Λ̂ ∘ exp(w·δ) for an output of `mode` astro-corrected, Λ̂ otherwise.
    pub fn apply(
        &self,
        q_inertial_to_body: &UnitQuaternion<f64>,
        mode: Mode,
    ) -> UnitQuaternion<f64> {
        if mode != Mode::AstroCorrected || self.offset_body == Vector3::zeros() {
            return *q_inertial_to_body;
        }
        q_inertial_to_body * quaternion_from_rotation_vector(&self.offset_body)
    }

    /// The σ per body axis of an output of `mode` whose MEKF σ is
    /// `sigma_mekf_body`, scaled as the blend is ([`AttitudeBlend::apply`]).
    pub fn apply_sigma(&self, sigma_mekf_body: &Vector3<f64>, mode: Mode) -> Vector3<f64> {
        if mode != Mode::AstroCorrected {
            return *sigma_mekf_body;
        }
        sigma_mekf_body.component_mul(&self.sigma_scale_body)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::estimator::attitude::rotation::error_angle;

    const ASTRO: Mode = Mode::AstroCorrected;
    const ARCSEC: f64 = std::f64::consts::PI / 648_000.0;

    fn estimates() -> (UnitQuaternion<f64>, UnitQuaternion<f64>) {
        let q_mekf = UnitQuaternion::from_euler_angles(0.3, -1.1, 2.0);
        let delta = Vector3::new(0.4, -0.2, 0.1) * ARCSEC;
        (q_mekf, q_mekf * quaternion_from_rotation_vector(&delta))
    }

    /// w = 0.5: the output lies halfway between the two estimates, 0 from
    /// each by half their distance; w = 1 is the calibration filter's.
    #[test]
    fn the_blend_lies_between_the_two_estimates_by_the_weight() {
        let (q_mekf, q_cal) = estimates();
        let sigma = Vector3::repeat(0.07 * ARCSEC);
        let distance = error_angle(&q_cal, &q_mekf);
        let mut half = AttitudeBlend::new(0.5);
        half.update((&q_mekf, &sigma), Some((q_cal, sigma)));
        let out = half.apply(&q_mekf, ASTRO);
        approx::assert_relative_eq!(
            error_angle(&out, &q_mekf),
            distance / 2.0,
            max_relative = 1e-6
        );
        approx::assert_relative_eq!(
            error_angle(&out, &q_cal),
            distance / 2.0,
            max_relative = 1e-6
        );
        let mut full = AttitudeBlend::new(1.0);
        full.update((&q_mekf, &sigma), Some((q_cal, sigma)));
        assert!(error_angle(&full.apply(&q_mekf, ASTRO), &q_cal) < 1e-6 * ARCSEC);
    }

    /// σ out of a blended output: (1 − w)σ_mekf + wσ_cal, their ratio at
    /// t_a applied to the σ it is given; the MEKF's where not blended.
    #[test]
    fn the_blended_sigma_is_the_weighted_sum_of_the_two() {
        let (q_mekf, q_cal) = estimates();
        let sigma_mekf = Vector3::repeat(0.08 * ARCSEC);
        let mut blend = AttitudeBlend::new(0.5);
        blend.update(
            (&q_mekf, &sigma_mekf),
            Some((q_cal, Vector3::repeat(0.06 * ARCSEC))),
        );
        let expected = Vector3::repeat(0.07 * ARCSEC);
        approx::assert_relative_eq!(
            blend.apply_sigma(&sigma_mekf, ASTRO),
            expected,
            max_relative = 1e-12
        );
        // The MEKF's σ at the output's own time of validity, 0.16″: 0.14″.
        approx::assert_relative_eq!(
            blend.apply_sigma(&(sigma_mekf * 2.0), ASTRO),
            expected * 2.0,
            max_relative = 1e-12
        );
        assert_eq!(
            blend.apply_sigma(&sigma_mekf, Mode::InertialOnly),
            sigma_mekf
        );
        blend.clear();
        assert_eq!(blend.apply_sigma(&sigma_mekf, ASTRO), sigma_mekf);
    }

    /// Off (w = 0), a calibration filter just initialised (σ 0.33″ against
    /// 0.07″), one that did not update at t_a, an inertial-only output and
    /// a cleared blend leave the MEKF's attitude exactly as it is.
    #[test]
    fn no_blend_when_off_unconverged_missing_or_cleared() {
        let (q_mekf, q_cal) = estimates();
        let sigma = Vector3::repeat(0.07 * ARCSEC);
        let mut off = AttitudeBlend::new(0.0);
        off.update((&q_mekf, &sigma), Some((q_cal, sigma)));
        assert!(!off.is_on());
        assert_eq!(off.apply(&q_mekf, ASTRO), q_mekf);
        let mut blend = AttitudeBlend::new(0.5);
        blend.update(
            (&q_mekf, &sigma),
            Some((q_cal, Vector3::repeat(0.33 * ARCSEC))),
        );
        assert_eq!(blend.apply(&q_mekf, ASTRO), q_mekf);
        blend.update((&q_mekf, &sigma), None);
        assert_eq!(blend.apply(&q_mekf, ASTRO), q_mekf);
        blend.update((&q_mekf, &sigma), Some((q_cal, sigma)));
        assert!(blend.apply(&q_mekf, ASTRO) != q_mekf);
        assert_eq!(blend.apply(&q_mekf, Mode::InertialOnly), q_mekf);
        blend.clear();
        assert_eq!(blend.apply(&q_mekf, ASTRO), q_mekf);
    }
}
