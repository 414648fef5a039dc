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
//!
//! What it reports (σ out) is not the covariance its gains come from but the
//! error covariance of the filter as it runs
//! ([`super::consider_covariance`]: the gyro's own bias random walk, the
//! calibration's residual error as consider parameters), updated with the
//! same gains, so the estimate is the design filter's.
//! A 6-state filter (no bias-rate state) also lags the slow thermal bias
//! ramp (`compensation.error_bias_ramp_arcsec_per_s2`), which the error
//! covariance carries as a consider parameter too; with the bias-rate state
//! the ramp is estimated and followed without a steady lag.
//!
//! The estimate side of the bias model ([`super::propagation`]): b̂ moves by
//! α̂ every interval; with the orbit-harmonic model the oscillation
//! ŝ = b̂ − b̂_c and α̂ turn as the oscillator does, exactly over the
//! interval, (ŝ, α̂) ← (ŝC + α̂S/Ω, −ŝΩS + α̂C), and b̂ moves by the change
//! of ŝ. ŝ rather than b̂_c is what is kept: a new calibration re-references
//! b̂ (`machine/calibration_driver.rs`) and b̂_c with it (an apparent
//! constant bias change), which leaves ŝ as it is, and so does anything
//! else that sets b̂ from outside (the maneuvers' forecast line).

use crate::estimator::attitude::observer::Correction;
use crate::estimator::attitude::observer_gains::SingleAxisNoise;
use crate::estimator::config::EstimatorConfig;
use crate::estimator::imu::turn_error::TurnErrorModel;
use crate::estimator::mekf::consider_covariance::{parameter_covariance, ConsiderCovariance};
use crate::estimator::mekf::error_covariance::MekfCovariance;
use crate::estimator::mekf::measurement_update::{InnovationGate, MekfRejection, MekfUpdate};
use crate::estimator::mekf::propagation::{BiasProcess, MekfNoise};
use nalgebra::{Matrix3, Matrix4, UnitQuaternion, Vector3};

/// The MEKF's state besides the pipeline's attitude and bias estimates.
#[derive(Debug, Clone, PartialEq)]
pub struct Mekf {
    noise: MekfNoise,
    gate: InnovationGate,
    initial_bias_sigma: f64,
    initial_bias_rate_sigma: f64,
    covariance: Option<MekfCovariance>,
    /// The error covariance its σ out is (module docs), created with
    /// `covariance`.
    errors: Option<ConsiderCovariance>,
    /// The noise that drives the errors: the design's with the gyro's own
    /// bias random walk.
    error_noise: MekfNoise,
    /// P_pp of the calibration in use (the configured prior before one).
    calibration_covariance: Matrix4<f64>,
    /// σ of the bias ramp the error covariance considers (rad/s²; zero with
    /// a bias-rate state).
    ramp_sigma: f64,
    /// α̂: the bias-rate estimate (rad/s², body), by which the pipeline
    /// advances b̂ every main interval.
    bias_rate_body: Vector3<f64>,
    /// ŝ = b̂ − b̂_c: the orbit-harmonic model's oscillation estimate (rad/s,
    /// body; stays zero with the random-walk model).
    bias_oscillation_body: Vector3<f64>,
    /// Prior σ per axis of the oscillation (rad/s; orbit-harmonic model).
    initial_oscillation_sigma: f64,
    /// d² of the last accepted innovation (NIS).
    last_chi_square: Option<f64>,
}

impl Mekf {
    /// Tuned from the configuration; no covariance until the attitude is
    /// initialised.
    pub fn new(config: &EstimatorConfig) -> Mekf {
        let noise = MekfNoise {
            single_axis: SingleAxisNoise {
                star_tracker_sigma: config.star_tracker_sigma(),
                angle_random_walk: config.angle_random_walk(),
                rate_random_walk: config.mekf_rate_random_walk(),
            },
            bias_acceleration_random_walk: config.mekf_bias_acceleration_random_walk(),
            bias_process: config.mekf_bias_process(),
        };
        let error_noise = MekfNoise {
            single_axis: SingleAxisNoise {
                rate_random_walk: config.error_model_noise().rate_random_walk,
                ..noise.single_axis
            },
            ..noise
        };
        let bias_rate_state = noise.bias_acceleration_random_walk > 0.0
            || config.mekf_initial_bias_rate_sigma() > 0.0
            || noise.bias_process != BiasProcess::RandomWalk;
        Mekf {
            noise,
            error_noise,
            calibration_covariance: parameter_covariance(&config.turn_error(false)),
            ramp_sigma: if bias_rate_state {
                0.0
            } else {
                config.error_bias_ramp()
            },
            errors: None,
            gate: InnovationGate {
                chi_square_threshold: config.mekf.innovation_gate_chi2,
            },
            initial_bias_sigma: config.initial_bias_sigma(),
            initial_bias_rate_sigma: match noise.bias_process {
                BiasProcess::RandomWalk => config.mekf_initial_bias_rate_sigma(),
                // The rate of an oscillation of σ_s at a phase uniform over
                // the orbit: σ_α = Ω σ_s (its α and s/Ω share the variance).
                BiasProcess::OrbitHarmonic { angular_frequency } => {
                    angular_frequency * config.mekf_initial_oscillation_sigma()
                }
            },
            covariance: None,
            bias_rate_body: Vector3::zeros(),
            bias_oscillation_body: Vector3::zeros(),
            initial_oscillation_sigma: config.mekf_initial_oscillation_sigma(),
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
                let prior = MekfCovariance::with_bias_rate(
                    sigma_n,
                    self.initial_bias_sigma,
                    self.initial_bias_rate_sigma,
                );
                self.covariance = Some(match self.noise.bias_process {
                    BiasProcess::RandomWalk => prior,
                    BiasProcess::OrbitHarmonic { .. } => {
                        prior.with_bias_centre(self.initial_oscillation_sigma)
                    }
                })
            }
        }
        match (self.errors.as_mut(), self.covariance) {
            (Some(errors), _) => errors.reset_attitude(sigma_n),
            (None, Some(prior)) => {
                self.errors = Some(ConsiderCovariance::new(
                    prior,
                    &self.calibration_covariance,
                    self.ramp_sigma,
                ))
            }
            (None, None) => {}
        }
    }

    /// A new calibration in use: its residual error model, b̂ re-referenced
    /// at `omega_ref_body` (the rate of the last update).
    pub fn replace_calibration(&mut self, model: &TurnErrorModel, omega_ref_body: &Vector3<f64>) {
        self.calibration_covariance = parameter_covariance(model);
        if let Some(errors) = self.errors.as_mut() {
            errors.replace_calibration(&self.calibration_covariance, omega_ref_body);
        }
    }

    /// One main interval of `dt` at the mean compensated body rate.
    /// `extra_attitude_variance`: rad² per body axis for the errors the
    /// design model does not carry (the residual calibration times the
    /// angle turned); the error covariance carries them itself. `forecast`:
    /// b̂ follows the bias forecast over the interval
    /// ([`ConsiderCovariance::propagate`]).
    pub fn propagate(
        &mut self,
        omega_body: &Vector3<f64>,
        dt: f64,
        extra_attitude_variance: &Vector3<f64>,
        forecast: bool,
    ) {
        if let Some(cov) = self.covariance.as_mut() {
            cov.propagate(omega_body, dt, &self.noise);
            cov.add_attitude_variance_per_axis(extra_attitude_variance);
        }
        if let Some(errors) = self.errors.as_mut() {
            errors.propagate(omega_body, dt, &self.error_noise, forecast);
        }
    }

    /// Variance per axis of the bias step an update makes now (rad²/s²).
    pub fn bias_step_variance(&self) -> Vector3<f64> {
        let sigma_n = self.noise.single_axis.star_tracker_sigma;
        self.covariance.as_ref().map_or(Vector3::zeros(), |c| {
            c.bias_step_variance(sigma_n * sigma_n)
        })
    }

    /// Bias variance neither model carries (rad²/s² per body axis: the
    /// forecast's slope error, a re-initialisation), in both covariances.
    pub fn add_bias_variance(&mut self, variance: &Vector3<f64>) {
        self.add_apparent_bias_jump(variance);
        if let Some(errors) = self.errors.as_mut() {
            errors.errors.add_bias_variance_per_axis(variance);
        }
    }

    /// A jump of the apparent bias by the calibration error times the rate
    /// change (rad²/s² per body axis): in the design covariance only, the
    /// error covariance carries it through its consider parameters.
    pub fn add_apparent_bias_jump(&mut self, variance: &Vector3<f64>) {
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
        Ok(self.accept(&update, r_body))
    }

    /// An accepted update: the error covariance takes the same gain.
    fn accept(&mut self, update: &MekfUpdate, r_body: &Matrix3<f64>) -> Correction {
        if let Some(errors) = self.errors.as_mut() {
            errors.update_with_gain(&update.gain, r_body);
        }
        self.last_chi_square = Some(update.chi_square);
        self.bias_rate_body += update.bias_rate_change_body;
        if self.noise.bias_process != BiasProcess::RandomWalk {
            // b̂ moves by −x̂_β, b̂_c by −x̂_c.
            self.bias_oscillation_body +=
                update.correction.rate_excess_body - update.bias_centre_change_body;
        }
        update.correction
    }

    /// Gate and update at a measurement; P is left unchanged on refusal.
    pub fn fuse(
        &mut self,
        q_measured: &UnitQuaternion<f64>,
        q_estimate_at_measurement: &UnitQuaternion<f64>,
    ) -> Result<Correction, MekfRejection> {
        let sigma_n = self.noise.single_axis.star_tracker_sigma;
        let r_body = Matrix3::identity() * (sigma_n * sigma_n);
        self.fuse_with_noise(q_measured, q_estimate_at_measurement, &r_body)
    }

    /// Advance the bias model's estimate over `dt` and return how much b̂
    /// moves by it, as a body-rate excess to remove (the observer's
    /// `rate_excess_body` convention): α̂·dt with the random-walk model
    /// (α̂ held), the change of ŝ with the orbit-harmonic one (module docs).
    pub fn advance_bias_body(&mut self, dt: f64) -> Vector3<f64> {
        let BiasProcess::OrbitHarmonic {
            angular_frequency: w0,
        } = self.noise.bias_process
        else {
            return self.bias_rate_body * dt;
        };
        let (s, c) = (w0 * dt).sin_cos();
        let s_over_w0 = if w0 > 0.0 { s / w0 } else { dt };
        let oscillation = self.bias_oscillation_body;
        self.bias_oscillation_body = oscillation * c + self.bias_rate_body * s_over_w0;
        self.bias_rate_body = self.bias_rate_body * c - oscillation * (w0 * s);
        self.bias_oscillation_body - oscillation
    }

    /// ŝ = b̂ − b̂_c (rad/s, body; zero with the random-walk model).
    pub fn bias_oscillation_body(&self) -> Vector3<f64> {
        self.bias_oscillation_body
    }

    /// α̂ (rad/s², body).
    pub fn bias_rate_body(&self) -> Vector3<f64> {
        self.bias_rate_body
    }

    /// σ per body axis of the attitude (rad) and bias (rad/s) errors: the
    /// error covariance's (module docs).
    pub fn uncertainty(&self) -> Option<(Vector3<f64>, Vector3<f64>)> {
        self.errors
            .map(|c| (c.errors.attitude_sigma_body(), c.errors.bias_sigma_body()))
    }

    /// The covariance its gains come from, once initialised.
    pub fn covariance(&self) -> Option<&MekfCovariance> {
        self.covariance.as_ref()
    }

    /// The error covariance (σ out), once initialised.
    pub fn error_covariance(&self) -> Option<&ConsiderCovariance> {
        self.errors.as_ref()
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
            ..EstimatorConfig::paper()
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
        mekf.propagate(&Vector3::zeros(), 1.0, &Vector3::zeros(), false);
        mekf.fuse(&q, &q).unwrap();
        assert_eq!(mekf.last_chi_square(), Some(0.0));
        assert!(mekf.uncertainty().unwrap().0.x < 0.33 * ARCSEC);
    }

    /// At rest, 1-Hz star fixes of the paper's noise, the gyro's angle
    /// noise, and a bias that is a constant plus the paper scenario's
    /// once-per-orbit sinusoid (0.05″/s, 5926 s; no random walk): attitude
    /// and bias RMS (per axis, pooled) over the second half of 3600 s.
    fn follow_sinusoid(config: &EstimatorConfig) -> (f64, f64) {
        use crate::estimator::attitude::observer::corrected_front;
        use crate::estimator::attitude::rotation::{
            quaternion_from_rotation_vector, rotation_vector_from_quaternion,
        };
        use crate::estimator::mekf::test_noise::gaussian3;
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let w0 = std::f64::consts::TAU / 5926.0;
        let phase = Vector3::new(0.0, 2.1, 4.2);
        let true_bias = |t: f64| {
            Vector3::new(0.3, -0.2, 0.1) * ARCSEC
                + Vector3::from_fn(|k, _| 0.05 * ARCSEC * (w0 * t + phase[k]).sin())
        };
        let mut mekf = Mekf::new(config);
        let sigma_n = config.star_tracker_sigma();
        let sigma_v = config.angle_random_walk();
        let q_true = quaternion_from_rotation_vector(&Vector3::new(0.4, -1.1, 0.7));
        let mut q_est = q_true;
        mekf.reset_attitude();
        let mut bias_est = Vector3::zeros();
        let (mut attitude_sq, mut bias_sq, mut n) = (0.0, 0.0, 0);
        let dt = 1.0;
        for step in 1..=3600 {
            let t = step as f64 * dt;
            // ω̂ = ω + b − b̂ + η_v, ω = 0; b̂ moved by the bias model first.
            bias_est += mekf.advance_bias_body(dt);
            let turned = (true_bias(t - 0.5 * dt) - bias_est) * dt
                + gaussian3(&mut rng) * (sigma_v * dt.sqrt());
            q_est *= quaternion_from_rotation_vector(&turned);
            mekf.propagate(&Vector3::zeros(), dt, &Vector3::zeros(), false);
            let q_m = q_true * quaternion_from_rotation_vector(&(gaussian3(&mut rng) * sigma_n));
            if let Ok(correction) = mekf.fuse(&q_m, &q_est) {
                q_est = corrected_front(&q_est, &q_est, &correction, 0.0);
                bias_est += correction.rate_excess_body;
            }
            if step > 1800 {
                let error = rotation_vector_from_quaternion(&(q_true.inverse() * q_est));
                attitude_sq += error.norm_squared();
                bias_sq += (bias_est - true_bias(t)).norm_squared();
                n += 3;
            }
        }
        (
            (attitude_sq / n as f64).sqrt() / ARCSEC,
            (bias_sq / n as f64).sqrt() / ARCSEC,
        )
    }

    /// The orbit-harmonic model follows a pure once-per-orbit bias better
    /// than the 9-state random-walk one tuned to it (README "Observer or
    /// MEKF": σ_a 1e-6, α prior 1e-4).
    #[test]
    fn the_orbit_harmonic_model_follows_a_sinusoidal_bias_better() {
        let mut random_walk = EstimatorConfig {
            kind: EstimatorKind::Mekf,
            ..EstimatorConfig::paper()
        };
        random_walk.mekf.bias_random_walk_arcsec_per_s_per_sqrt_s = Some(1e-4);
        random_walk
            .mekf
            .bias_acceleration_random_walk_arcsec_per_s2_per_sqrt_s = Some(1e-6);
        random_walk.mekf.initial_bias_rate_sigma_arcsec_per_s2 = 1e-4;
        let mut harmonic = random_walk.clone();
        harmonic.mekf.bias_model = crate::estimator::config::MekfBiasModel::OrbitHarmonic;
        harmonic
            .mekf
            .bias_acceleration_random_walk_arcsec_per_s2_per_sqrt_s = Some(1e-8);
        let (rw_attitude, rw_bias) = follow_sinusoid(&random_walk);
        let (h_attitude, h_bias) = follow_sinusoid(&harmonic);
        println!(
            "second half: random walk attitude {rw_attitude:.4}″ bias {rw_bias:.2e}″/s, \
             orbit harmonic attitude {h_attitude:.4}″ bias {h_bias:.2e}″/s"
        );
        // today: attitude 0.0639″ against 0.0686″ (7 % less), bias 9.3e-4
        // against 1.52e-3″/s (39 % less) (`cargo test -p ads-gateway --lib
        // mekf::filter -- --nocapture`); half those gains at least.
        assert!(
            h_attitude < 0.965 * rw_attitude,
            "{h_attitude} vs {rw_attitude}"
        );
        assert!(h_bias < 0.8 * rw_bias, "{h_bias} vs {rw_bias}");
        assert!(h_attitude < 0.13, "{h_attitude}");
    }
}
