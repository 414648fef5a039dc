//! The MEKF as the estimator pipeline uses it: the covariance (created at the
//! attitude's initialisation from the star tracker), the noises it is tuned
//! to and the χ² gate, behind the few calls the state machine makes — one
//! propagation per main interval, a gate check and an update per star-tracker
//! measurement, resets at (re-)initialisation.
//!
//! The covariance is propagated to the integration front, while a measurement
//! is valid at t_a up to one main interval plus the tracker's latency earlier
//! (≈ 0.1 s); using P(front) for P(t_a) overstates P_θθ by σ_v²(t − t_a) ≈
//! (0.004″)², 0.3 % of the steady-state value, which is why the update is not
//! re-run from t_a (the observer's covariance is handled the same way).

use crate::estimator::attitude::observer::Correction;
use crate::estimator::attitude::observer_gains::SingleAxisNoise;
use crate::estimator::config::EstimatorConfig;
use crate::estimator::mekf::error_covariance::MekfCovariance;
use crate::estimator::mekf::measurement_update::{InnovationGate, MekfRejection};
use crate::estimator::mekf::propagation::MekfNoise;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// The MEKF's state besides the pipeline's attitude and bias estimates.
#[derive(Debug, Clone, PartialEq)]
pub struct Mekf {
    noise: MekfNoise,
    gate: InnovationGate,
    initial_bias_sigma: f64,
    initial_bias_rate_sigma: f64,
    covariance: Option<MekfCovariance>,
    /// α̂: the bias-rate estimate (rad/s², body), by which the pipeline
    /// advances b̂ every main interval.
    bias_rate_body: Vector3<f64>,
    /// d² of the last accepted innovation (NIS).
    last_chi_square: Option<f64>,
}

impl Mekf {
    /// Tuned from the configuration; no covariance until the attitude is
    /// initialised.
    pub fn new(config: &EstimatorConfig) -> Mekf {
        Mekf {
            noise: MekfNoise {
                single_axis: SingleAxisNoise {
                    star_tracker_sigma: config.star_tracker_sigma(),
                    angle_random_walk: config.angle_random_walk(),
                    rate_random_walk: config.mekf_rate_random_walk(),
                },
                bias_acceleration_random_walk: config.mekf_bias_acceleration_random_walk(),
            },
            gate: InnovationGate {
                chi_square_threshold: config.mekf.innovation_gate_chi2,
            },
            initial_bias_sigma: config.initial_bias_sigma(),
            initial_bias_rate_sigma: config.mekf_initial_bias_rate_sigma(),
            covariance: None,
            bias_rate_body: Vector3::zeros(),
            last_chi_square: None,
        }
    }

    /// The attitude was (re-)initialised from the star tracker: attitude σ =
    /// σ_n, the bias uncertainty kept (or the prior at the first time).
    pub fn reset_attitude(&mut self) {
        let sigma_n = self.noise.single_axis.star_tracker_sigma;
        match self.covariance.as_mut() {
            Some(cov) => cov.reset_attitude(sigma_n),
            None => {
                self.covariance = Some(MekfCovariance::with_bias_rate(
                    sigma_n,
                    self.initial_bias_sigma,
                    self.initial_bias_rate_sigma,
                ))
            }
        }
    }

    /// One main interval of `dt` at the mean compensated body rate.
    /// `extra_attitude_variance`: rad² per body axis for the errors the
    /// model does not carry (the residual calibration times the angle turned).
    pub fn propagate(
        &mut self,
        omega_body: &Vector3<f64>,
        dt: f64,
        extra_attitude_variance: &Vector3<f64>,
    ) {
        if let Some(cov) = self.covariance.as_mut() {
            cov.propagate(omega_body, dt, &self.noise);
            cov.add_attitude_variance_per_axis(extra_attitude_variance);
        }
    }

    /// Variance per axis of the bias step an update makes now (rad²/s²).
    pub fn bias_step_variance(&self) -> Vector3<f64> {
        let sigma_n = self.noise.single_axis.star_tracker_sigma;
        self.covariance.as_ref().map_or(Vector3::zeros(), |c| {
            c.bias_step_variance(sigma_n * sigma_n)
        })
    }

    /// A jump of the apparent bias (rad²/s² per body axis).
    pub fn add_bias_variance(&mut self, variance: &Vector3<f64>) {
        if let Some(cov) = self.covariance.as_mut() {
            cov.add_bias_variance_per_axis(variance);
        }
    }

    /// [`Self::gate`] for a measurement of noise covariance `r_body` in B.
    pub fn gate_with_noise(
        &self,
        q_measured: &UnitQuaternion<f64>,
        q_estimate_at_measurement: &UnitQuaternion<f64>,
        r_body: &Matrix3<f64>,
    ) -> Result<f64, MekfRejection> {
        let cov = self.covariance.as_ref().ok_or(MekfRejection::Singular)?;
        cov.innovation_with_noise(q_measured, q_estimate_at_measurement, r_body)
            .chi_square(&self.gate)
    }

    /// [`Self::fuse`] for a measurement of noise covariance `r_body` in B.
    pub fn fuse_with_noise(
        &mut self,
        q_measured: &UnitQuaternion<f64>,
        q_estimate_at_measurement: &UnitQuaternion<f64>,
        r_body: &Matrix3<f64>,
    ) -> Result<Correction, MekfRejection> {
        let cov = self.covariance.as_mut().ok_or(MekfRejection::Singular)?;
        let update =
            cov.update_with_noise(q_measured, q_estimate_at_measurement, r_body, &self.gate)?;
        self.last_chi_square = Some(update.chi_square);
        self.bias_rate_body += update.bias_rate_change_body;
        Ok(update.correction)
    }

    /// Gate and update at a measurement; P is left unchanged on refusal.
    pub fn fuse(
        &mut self,
        q_measured: &UnitQuaternion<f64>,
        q_estimate_at_measurement: &UnitQuaternion<f64>,
    ) -> Result<Correction, MekfRejection> {
        let cov = self.covariance.as_mut().ok_or(MekfRejection::Singular)?;
        let update = cov.update(
            q_measured,
            q_estimate_at_measurement,
            self.noise.single_axis.star_tracker_sigma,
            &self.gate,
        )?;
        self.last_chi_square = Some(update.chi_square);
        self.bias_rate_body += update.bias_rate_change_body;
        Ok(update.correction)
    }

    /// How much b̂ moves over `dt` by the bias-rate estimate, as a body-rate
    /// excess to remove (the observer's `rate_excess_body` convention).
    pub fn bias_drift_body(&self, dt: f64) -> Vector3<f64> {
        self.bias_rate_body * dt
    }

    /// α̂ (rad/s², body).
    pub fn bias_rate_body(&self) -> Vector3<f64> {
        self.bias_rate_body
    }

    /// σ per body axis of the attitude (rad) and bias (rad/s) errors.
    pub fn uncertainty(&self) -> Option<(Vector3<f64>, Vector3<f64>)> {
        self.covariance
            .map(|c| (c.attitude_sigma_body(), c.bias_sigma_body()))
    }

    /// The covariance, once initialised.
    pub fn covariance(&self) -> Option<&MekfCovariance> {
        self.covariance.as_ref()
    }

    /// d² of the last accepted innovation.
    pub fn last_chi_square(&self) -> Option<f64> {
        self.last_chi_square
    }
}

#[cfg(test)]
// Exact float comparisons are of values computed the same way.
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::estimator::config::EstimatorKind;
    use crate::units::ARCSEC;

    #[test]
    fn nothing_is_fused_before_initialisation_and_tuning_comes_from_the_config() {
        let mut config = EstimatorConfig {
            kind: EstimatorKind::Mekf,
            ..EstimatorConfig::default()
        };
        config.mekf.bias_random_walk_arcsec_per_s_per_sqrt_s = Some(3e-4);
        let mut mekf = Mekf::new(&config);
        let q = UnitQuaternion::identity();
        assert!(mekf.fuse(&q, &q).is_err());
        assert!(mekf.uncertainty().is_none());
        mekf.reset_attitude();
        let (attitude, bias) = mekf.uncertainty().unwrap();
        assert!((attitude.x / ARCSEC - 0.33).abs() < 1e-12);
        assert!((bias.z / ARCSEC - 1.0).abs() < 1e-12);
        assert_eq!(mekf.noise.single_axis.rate_random_walk, 3e-4 * ARCSEC);
        mekf.propagate(&Vector3::zeros(), 1.0, &Vector3::zeros());
        mekf.fuse(&q, &q).unwrap();
        assert_eq!(mekf.last_chi_square(), Some(0.0));
        assert!(mekf.uncertainty().unwrap().0.x < 0.33 * ARCSEC);
    }
}
