//! The measurement model of one star-tracker head: its mounting on the body
//! and its anisotropic noise (a departure from the paper, whose one tracker
//! has S = B and σ per axis; see the departures table in [`crate::estimator`]).
//!
//! A head reports Λ^S_m = Λ ∘ q_BS ∘ exp(n_S/2): the body attitude Λ, the
//! mounting q_BS (`q_body_to_sensor`, v_B = q_BS ⊗ v_S ⊗ q̃_BS) and a small
//! noise rotation n_S in the sensor basis with covariance
//! R_S = diag(σ_c², σ_c², σ_b²) — σ_c about the two cross-boresight axes, σ_b
//! about the boresight (sensor z), typically 6–10× σ_c. Taking the mounting
//! off, Λ^B_m = Λ^S_m ∘ q̃_BS = Λ ∘ exp(C n_S / 2) with C = C_BS the matrix of
//! q_BS, so the noise in B has the covariance R_B = C R_S Cᵀ (the brief's
//! Cᵀ diag(σ_c², σ_c², σ_b²) C with C the body-to-sensor matrix).
//!
//! The MEKF takes R_B as it is. The observer's uncertainty model is a
//! single-axis 2×2 covariance (attitude, bias) per axis; for the paper's
//! isotropic head one shared by the three axes. With an anisotropic head the
//! honest equivalent is one single-axis covariance per body axis
//! ([`BodyAxisCovariances`]), each updated with the variance the head's noise
//! has about that axis, (R_B)_ii, and giving that axis its own gains
//! (g1_i, g2_i); the off-diagonal terms of R_B are dropped. For heads whose
//! boresights lie along body axes (as in `sim/scenarios/two-heads.toml`)
//! R_B is diagonal and nothing is dropped; a head mounted obliquely has its
//! cross-axis correlation ignored by the observer (not by the MEKF). The
//! innovation gate normalises each body axis by its own innovation σ
//! ([`StarHeadModel::gate_angle`]).

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::estimator::attitude::observer_gains::{
    ObserverGains, SingleAxisCovariance, SingleAxisNoise,
};
use crate::estimator::config::StarHeadConfig;
use crate::units::ARCSEC;

/// One head's mounting and noise, in SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StarHeadModel {
    /// q_BS; `None` for the identity (S = B), which is then skipped exactly.
    q_body_to_sensor: Option<UnitQuaternion<f64>>,
    /// σ_c about sensor x and y (rad).
    cross_boresight_sigma: f64,
    /// σ_b about sensor z (rad).
    boresight_sigma: f64,
}

impl StarHeadModel {
    /// A head mounted with the identity, σ on every axis (rad): the paper's.
    pub fn isotropic(sigma: f64) -> StarHeadModel {
        StarHeadModel {
            q_body_to_sensor: None,
            cross_boresight_sigma: sigma,
            boresight_sigma: sigma,
        }
    }

    /// From a checked configuration (arcsec, quaternion normalised here).
    pub fn from_config(config: &StarHeadConfig) -> StarHeadModel {
        let [w, x, y, z] = config.q_body_to_sensor;
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        StarHeadModel {
            q_body_to_sensor: (q.angle() != 0.0).then_some(q),
            cross_boresight_sigma: config.cross_boresight_noise_arcsec * ARCSEC,
            boresight_sigma: config.boresight_noise_arcsec * ARCSEC,
        }
    }

    /// A head with the given mounting and σ_c, σ_b (rad).
    pub fn mounted(
        q_body_to_sensor: UnitQuaternion<f64>,
        cross_boresight_sigma: f64,
        boresight_sigma: f64,
    ) -> StarHeadModel {
        StarHeadModel {
            q_body_to_sensor: Some(q_body_to_sensor),
            cross_boresight_sigma,
            boresight_sigma,
        }
    }

    /// σ the same about every axis: mounting and rotation of R do not matter.
    // Exact on purpose: the same configured number takes the scalar path.
    #[allow(clippy::float_cmp)]
    pub fn is_isotropic(&self) -> bool {
        self.cross_boresight_sigma == self.boresight_sigma
    }

    /// σ_c (rad); for an isotropic head, its σ.
    pub fn cross_boresight_sigma(&self) -> f64 {
        self.cross_boresight_sigma
    }

    /// σ per sensor axis (x, y, z = boresight) (rad).
    pub fn sensor_sigmas(&self) -> Vector3<f64> {
        Vector3::new(
            self.cross_boresight_sigma,
            self.cross_boresight_sigma,
            self.boresight_sigma,
        )
    }

    /// The isotropic σ with the same mean information per axis (rad):
    /// 1/σ² = (2/σ_c² + 1/σ_b²)/3; σ itself for an isotropic head.
    pub fn isotropic_equivalent_sigma(&self) -> f64 {
        if self.is_isotropic() {
            return self.cross_boresight_sigma;
        }
        let info =
            (2.0 / self.cross_boresight_sigma.powi(2) + 1.0 / self.boresight_sigma.powi(2)) / 3.0;
        (1.0 / info).sqrt()
    }

    /// C = C_BS: sensor coordinates to body coordinates.
    pub fn body_from_sensor(&self) -> Matrix3<f64> {
        self.q_body_to_sensor
            .map_or_else(Matrix3::identity, |q| q.to_rotation_matrix().into_inner())
    }

    /// The measured body attitude Λ^B_m = Λ^S_m ∘ q̃_BS.
    pub fn q_inertial_to_body(
        &self,
        q_inertial_to_sensor: &UnitQuaternion<f64>,
    ) -> UnitQuaternion<f64> {
        match &self.q_body_to_sensor {
            None => *q_inertial_to_sensor,
            Some(q_bs) => q_inertial_to_sensor * q_bs.inverse(),
        }
    }

    /// R_B = C diag(σ_c², σ_c², σ_b²) Cᵀ (rad²); σ² I for an isotropic head.
    pub fn noise_covariance_body(&self) -> Matrix3<f64> {
        if self.is_isotropic() {
            let s = self.cross_boresight_sigma;
            return Matrix3::identity() * (s * s);
        }
        let c = self.body_from_sensor();
        let r_sensor = Matrix3::from_diagonal(&self.sensor_sigmas().map(|s| s * s));
        c * r_sensor * c.transpose()
    }

    /// σ of the head's noise about each body axis, √(R_B)_ii (rad).
    pub fn body_axis_sigmas(&self) -> Vector3<f64> {
        let r = self.noise_covariance_body();
        Vector3::new(r[(0, 0)], r[(1, 1)], r[(2, 2)]).map(f64::sqrt)
    }

    /// The innovation normalised per body axis and scaled back to the best
    /// axis: |e_i · s_min / s_i| with s_i the innovation σ of axis i; to be
    /// gated against s_min (returned second). An error about the boresight
    /// counts s_b/s_c times less than one across it.
    pub fn gate_angle(&self, error_body: &Vector3<f64>, covs: &BodyAxisCovariances) -> (f64, f64) {
        let s = covs.innovation_sigmas(&self.body_axis_sigmas());
        let s_min = s.min();
        ((error_body.component_div(&s) * s_min).norm(), s_min)
    }
}

/// One single-axis covariance per body axis, for the observer with
/// anisotropic heads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyAxisCovariances {
    /// Body x, y, z.
    pub axes: [SingleAxisCovariance; 3],
}

impl BodyAxisCovariances {
    /// The same uncorrelated prior on every axis (rad, rad/s).
    pub fn new(attitude_sigma: f64, bias_sigma: f64) -> BodyAxisCovariances {
        BodyAxisCovariances {
            axes: [SingleAxisCovariance::new(attitude_sigma, bias_sigma); 3],
        }
    }

    /// √(P_θθ,i + σ_i²) per axis (rad).
    pub fn innovation_sigmas(&self, sigmas: &Vector3<f64>) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.axes[i].innovation_sigma(sigmas[i]))
    }

    /// Update every axis with the head's σ about it; the gain matrices
    /// (G1, G2) = (diag g1_i, diag g2_i).
    pub fn update(&mut self, head: &StarHeadModel) -> (Matrix3<f64>, Matrix3<f64>) {
        let sigmas = head.body_axis_sigmas();
        let gains: [ObserverGains; 3] = std::array::from_fn(|i| self.axes[i].update(sigmas[i]));
        (
            Matrix3::from_diagonal(&Vector3::from_fn(|i, _| gains[i].g1)),
            Matrix3::from_diagonal(&Vector3::from_fn(|i, _| gains[i].g2)),
        )
    }

    /// P ← Φ P Φᵀ + Q on every axis.
    pub fn propagate(&mut self, dt: f64, noise: &SingleAxisNoise, extra_attitude_variance: f64) {
        for axis in &mut self.axes {
            axis.propagate(dt, noise, extra_attitude_variance);
        }
    }

    /// Add bias variance on every axis (rad²/s²).
    pub fn add_bias_variance(&mut self, variance: f64) {
        for axis in &mut self.axes {
            axis.add_bias_variance(variance);
        }
    }

    /// Reset the attitude part of every axis (rad).
    pub fn reset_attitude(&mut self, attitude_sigma: f64) {
        for axis in &mut self.axes {
            axis.reset_attitude(attitude_sigma);
        }
    }

    /// Set the bias σ of every axis (rad/s).
    pub fn reset_bias(&mut self, bias_sigma: f64) {
        for axis in &mut self.axes {
            axis.reset_bias(bias_sigma);
        }
    }

    /// σ per body axis of the attitude (rad) and bias (rad/s) errors.
    pub fn sigmas(&self) -> (Vector3<f64>, Vector3<f64>) {
        (
            Vector3::from_fn(|i, _| self.axes[i].attitude_sigma()),
            Vector3::from_fn(|i, _| self.axes[i].bias_sigma()),
        )
    }
}

#[cfg(test)]
// Exact float comparisons in the tests are of values passed through unchanged.
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::estimator::attitude::observer::{correction, correction_with_gain_matrices};
    use crate::estimator::attitude::rotation::quaternion_from_rotation_vector;
    use approx::assert_abs_diff_eq;

    /// Boresight along body x: the sensor z axis is body x.
    fn boresight_along_body_x() -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2)
    }

    fn head() -> StarHeadModel {
        StarHeadModel::mounted(boresight_along_body_x(), 1.0 * ARCSEC, 8.0 * ARCSEC)
    }

    /// A prior of 0.5″ on the attitude and the bias correlation of a
    /// converged filter, on every axis.
    fn prior() -> BodyAxisCovariances {
        let mut cov = SingleAxisCovariance::new(0.5 * ARCSEC, 0.01 * ARCSEC);
        cov.p[(0, 1)] = -0.2 * ARCSEC * 0.01 * ARCSEC;
        cov.p[(1, 0)] = cov.p[(0, 1)];
        BodyAxisCovariances { axes: [cov; 3] }
    }

    #[test]
    fn mounting_comes_off_the_measured_attitude() {
        let q_inertial_to_body = quaternion_from_rotation_vector(&Vector3::new(0.3, -0.2, 1.1));
        let q_inertial_to_sensor = q_inertial_to_body * boresight_along_body_x();
        let back = head().q_inertial_to_body(&q_inertial_to_sensor);
        assert!(back.angle_to(&q_inertial_to_body) < 1e-15);
        // The boresight (sensor z) is body x.
        let z_in_body = head().body_from_sensor() * Vector3::z();
        assert_abs_diff_eq!(z_in_body, Vector3::x(), epsilon = 1e-15);
    }

    #[test]
    fn noise_in_the_body_frame_is_the_rotated_sensor_noise() {
        let r = head().noise_covariance_body();
        // Boresight along body x: the large σ is on body x.
        let expected = Matrix3::from_diagonal(&Vector3::new(64.0, 1.0, 1.0)) * ARCSEC * ARCSEC;
        // Rounding of the rotation: 3e-25 rad² off the diagonal.
        assert_abs_diff_eq!(r, expected, epsilon = 1e-23);
        // Isotropic: σ² I exactly, whatever the mounting.
        let iso = StarHeadModel::mounted(boresight_along_body_x(), 0.33 * ARCSEC, 0.33 * ARCSEC);
        assert_eq!(
            iso.noise_covariance_body(),
            Matrix3::identity() * (0.33 * ARCSEC * (0.33 * ARCSEC))
        );
    }

    #[test]
    fn a_boresight_only_error_is_down_weighted() {
        let mut covs = prior();
        let across = covs.axes[1].gains(1.0 * ARCSEC);
        let about = covs.axes[0].gains(8.0 * ARCSEC);
        let (g1, g2) = covs.update(&head());
        // 0.25/(0.25 + 1) = 0.2 across, 0.25/(0.25 + 64) = 0.0039 about it.
        assert_abs_diff_eq!(g1[(0, 0)], about.g1, epsilon = 1e-15);
        assert_abs_diff_eq!(g1[(1, 1)], across.g1, epsilon = 1e-15);
        assert_abs_diff_eq!(g1[(2, 2)], across.g1, epsilon = 1e-15);
        assert!(about.g1 < across.g1 / 50.0);
        assert_abs_diff_eq!(g2[(0, 0)], about.g2, epsilon = 1e-15);
        // The boresight axis keeps most of its variance; the others do not.
        assert!(covs.axes[0].attitude_sigma() > 0.49 * ARCSEC);
        assert!(covs.axes[1].attitude_sigma() < 0.45 * ARCSEC);
        // An error of 2″ about the boresight (body x) moves the estimate by
        // g1(8″)·2″, 1/51 of what the same error across it does.
        let q_m = quaternion_from_rotation_vector(&Vector3::new(0.1, 0.2, 0.3));
        let error = Vector3::new(2.0, 0.0, 0.0) * ARCSEC;
        let q_est = q_m * quaternion_from_rotation_vector(&error);
        let c = correction_with_gain_matrices(&q_m, &q_est, &g1, &g2);
        // Rounding of the quaternion round trip: 2e-18 rad on a 3.8e-8 rad step.
        assert_abs_diff_eq!(c.dq_body.scaled_axis(), -error * about.g1, epsilon = 1e-16);
        let q_est = q_m * quaternion_from_rotation_vector(&(Vector3::new(0.0, 2.0, 0.0) * ARCSEC));
        let c_across = correction_with_gain_matrices(&q_m, &q_est, &g1, &g2);
        assert!(c_across.dq_body.angle() > 50.0 * c.dq_body.angle());
    }

    #[test]
    fn isotropic_gain_matrices_equal_the_scalar_gains() {
        let mut covs = prior();
        let mut single = covs.axes[0];
        let iso = StarHeadModel::mounted(boresight_along_body_x(), 0.33 * ARCSEC, 0.33 * ARCSEC);
        let (g1, g2) = covs.update(&iso);
        let gains = single.update(0.33 * ARCSEC);
        let q_m = quaternion_from_rotation_vector(&Vector3::new(0.1, 0.2, 0.3));
        let q_est = q_m * quaternion_from_rotation_vector(&(Vector3::new(1.0, -2.0, 0.5) * ARCSEC));
        let a = correction_with_gain_matrices(&q_m, &q_est, &g1, &g2);
        let b = correction(&q_m, &q_est, &gains);
        assert!(a.dq_body.angle_to(&b.dq_body) < 1e-20);
        assert_abs_diff_eq!(a.rate_excess_body, b.rate_excess_body, epsilon = 1e-20);
    }

    #[test]
    fn the_gate_counts_a_boresight_error_less() {
        let covs = prior();
        let h = head();
        let (about, s_min) = h.gate_angle(&(Vector3::x() * 8.0 * ARCSEC), &covs);
        let (across, _) = h.gate_angle(&(Vector3::y() * 8.0 * ARCSEC), &covs);
        // s_c = √(0.25 + 1)″, s_b = √(0.25 + 64)″: 8″ about the boresight
        // is 8·s_c/s_b = 1.12″ against s_c; across it stays 8″.
        assert_abs_diff_eq!(s_min, 1.25f64.sqrt() * ARCSEC, epsilon = 1e-18);
        assert_abs_diff_eq!(
            about,
            8.0 * (1.25f64 / 64.25).sqrt() * ARCSEC,
            epsilon = 1e-15
        );
        assert_abs_diff_eq!(across, 8.0 * ARCSEC, epsilon = 1e-15);
    }

    #[test]
    fn equivalent_sigma_keeps_the_mean_information() {
        let sigma = head().isotropic_equivalent_sigma();
        // 1/σ² = (2 + 1/64)/3 per arcsec²: σ = 1.2198″.
        assert_abs_diff_eq!(
            sigma / ARCSEC,
            (3.0f64 / (2.0 + 1.0 / 64.0)).sqrt(),
            epsilon = 1e-12
        );
        assert_eq!(
            StarHeadModel::isotropic(0.33).isotropic_equivalent_sigma(),
            0.33
        );
    }
}
