//! The error covariance of the observer as it runs: what its σ out
//! (ADS_AttSigma*, ADS_BiasSigma*) says, kept apart from the covariance its
//! gains come from ([`super::observer_gains`]).
//!
//! Why two: the gains are a design choice — the observer's model takes a
//! bias random walk σ_u of 1e-3″/s^1.5 and the scalar calibration σ times a
//! margin (`compensation.calibrated_sigma_factor`) on every axis, which
//! keeps it quick after maneuvers — but a covariance computed with that model
//! over-states the errors the filter actually makes (mean NEES 2.44 against
//! [2.61, 3.41] after calibration, 0.5 inertial-only, 0.9 for the bias, paper
//! scenario, seeds 1–3). The error covariance of a filter whose gains K come
//! from elsewhere is still exact: propagate it with the noise that really
//! drives the errors and update it in Joseph's form with the K actually used,
//! P⁺ = (I − KH)P⁻(I − KH)ᵀ + KRKᵀ (Bar-Shalom, Li & Kirubarajan 2001,
//! §5.2.3; [`SingleAxisCovariance::update_with_gains`]). Per body axis, so
//! the residual calibration error lands on the axes a turn moves
//! ([`crate::estimator::imu::turn_error`]).
//!
//! The noise it models (`[estimator.compensation] error_*` keys): the gyro's angle random
//! walk σ_v, the bias random walk σ_u the gyro really has, the star tracker's
//! σ per axis, the calibration's own σ (no margin), and a slow bias *ramp* r
//! (the once-per-orbit thermal term, RMS rate per axis). A ramp is not a
//! random walk: the observer's loop follows it with a steady lag, attitude
//! r·Δt/g2 and bias g1·r/g2 at the steady-state gains (from θ̇ error = −δβ −
//! g1θ/Δt and δβ̇ = g2θ/Δt − r at rest), which is added in quadrature to the
//! σ out (0.017″ and 0.0013″/s for the paper's observer at r = 5e-5″/s²:
//! 1–2 % of the variances).

use crate::estimator::attitude::observer_gains::{
    ObserverGains, SingleAxisNoise, SteadyStateGains,
};
use crate::estimator::attitude::star_head::BodyAxisCovariances;
use nalgebra::{Matrix3, Vector3};

/// Steady lag of the observer's loop behind a bias ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RampLag {
    /// Attitude lag r·Δt/g2 (rad).
    pub attitude: f64,
    /// Bias lag g1·r/g2 (rad/s).
    pub bias: f64,
}

impl RampLag {
    /// The lag of a loop with the steady-state `gains` behind a bias ramp of
    /// `ramp` (rad/s²), updates every `dt` (s).
    pub fn new(steady: &SteadyStateGains, ramp: f64, dt: f64) -> RampLag {
        let g = steady.observer_gains();
        if g.g2 <= 0.0 {
            return RampLag {
                attitude: 0.0,
                bias: 0.0,
            };
        }
        RampLag {
            attitude: ramp * dt / g.g2,
            bias: g.g1 * ramp / g.g2,
        }
    }
}

/// The observer's error covariance per body axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverErrorCovariance {
    /// Body x, y, z.
    body: BodyAxisCovariances,
}

impl ObserverErrorCovariance {
    /// The same uncorrelated prior on every axis (rad, rad/s).
    pub fn new(attitude_sigma: f64, bias_sigma: f64) -> ObserverErrorCovariance {
        ObserverErrorCovariance {
            body: BodyAxisCovariances::new(attitude_sigma, bias_sigma),
        }
    }

    /// P ← ΦPΦᵀ + Q over `dt` on every axis, plus `extra_attitude_variance`
    /// per axis (rad²).
    pub fn propagate(
        &mut self,
        dt: f64,
        noise: &SingleAxisNoise,
        extra_attitude_variance: &Vector3<f64>,
    ) {
        for (axis, extra) in self
            .body
            .axes
            .iter_mut()
            .zip(extra_attitude_variance.iter())
        {
            axis.propagate(dt, noise, *extra);
        }
    }

    /// A jump of the apparent bias, per axis (rad²/s²).
    pub fn add_bias_variance(&mut self, variance: &Vector3<f64>) {
        for (axis, v) in self.body.axes.iter_mut().zip(variance.iter()) {
            axis.add_bias_variance(*v);
        }
    }

    /// A measurement fused with the observer's gains: scalar (g1, g2) for
    /// every axis, σ per body axis of the measurement (rad).
    pub fn update_isotropic(&mut self, gains: &ObserverGains, sigmas: &Vector3<f64>) {
        for (axis, sigma) in self.body.axes.iter_mut().zip(sigmas.iter()) {
            axis.update_with_gains(gains, *sigma);
        }
    }

    /// A measurement fused with gain matrices (G1, G2): each axis takes the
    /// diagonal (they are diagonal for the per-axis observer of
    /// [`super::star_head`]).
    pub fn update_with_matrices(
        &mut self,
        g1: &Matrix3<f64>,
        g2: &Matrix3<f64>,
        sigmas: &Vector3<f64>,
    ) {
        for (i, (axis, sigma)) in self.body.axes.iter_mut().zip(sigmas.iter()).enumerate() {
            let gains = ObserverGains {
                g1: g1[(i, i)],
                g2: g2[(i, i)],
            };
            axis.update_with_gains(&gains, *sigma);
        }
    }

    /// Variance per axis of the step an update with bias gain `g2` makes in
    /// b̂, g2²(P_θθ + σ²) (rad²/s²): the b̂ the bias forecast fits moves by
    /// these white steps ([`forecast_slope_variance`]).
    pub fn bias_step_variance(&self, g2: f64, sigmas: &Vector3<f64>) -> Vector3<f64> {
        Vector3::from_fn(|i, _| g2 * g2 * (self.body.axes[i].p[(0, 0)] + sigmas[i] * sigmas[i]))
    }

    /// Reset the attitude part of every axis (rad).
    pub fn reset_attitude(&mut self, attitude_sigma: f64) {
        self.body.reset_attitude(attitude_sigma);
    }

    /// Set the bias σ of every axis (rad/s).
    pub fn reset_bias(&mut self, bias_sigma: f64) {
        self.body.reset_bias(bias_sigma);
    }

    /// σ per body axis of the attitude (rad) and bias (rad/s) errors, the
    /// ramp lag included.
    pub fn sigmas(&self, lag: &RampLag) -> (Vector3<f64>, Vector3<f64>) {
        let (attitude, bias) = self.body.sigmas();
        (
            attitude.map(|s| s.hypot(lag.attitude)),
            bias.map(|s| s.hypot(lag.bias)),
        )
    }
}

/// Variance per axis of the slope (rad²/s⁴) a straight-line least-squares
/// fit over `span` (s) finds in an estimate that moves by white steps of
/// variance `step_variance` every `step_period` (s): a random walk of
/// diffusion q = step/period, whose fitted slope has variance 6q/(5·span).
/// The paper's 20-s bias forecast extrapolates that slope over a maneuver:
/// its error grows as σ_slope·(t − t̄) and is what the bias error after a
/// maneuver mostly is (0.005–0.017″/s per axis over the paper scenario's
/// 22–39-s maneuvers, seeds 1–2, i.e. σ_slope ≈ 2.5e-4″/s² where this gives
/// 2.5e-4 for the observer's steady state).
pub fn forecast_slope_variance(
    step_variance: &Vector3<f64>,
    step_period: f64,
    span: f64,
) -> Vector3<f64> {
    if !(span > 0.0 && step_period > 0.0) {
        return Vector3::zeros();
    }
    step_variance * (1.2 / (step_period * span))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::estimator::attitude::observer_gains::SingleAxisCovariance;
    use crate::units::ARCSEC;
    use approx::assert_relative_eq;

    fn noise(rate_random_walk_arcsec: f64) -> SingleAxisNoise {
        SingleAxisNoise {
            star_tracker_sigma: 0.33 * ARCSEC,
            angle_random_walk: 0.001 * ARCSEC * 128f64.sqrt(),
            rate_random_walk: rate_random_walk_arcsec * ARCSEC,
        }
    }

    /// A filter run with gains designed for σ_u = 1e-3 on a gyro whose bias
    /// walks at 1e-4: its error covariance settles below the design
    /// covariance, and above the Kalman filter's for the true noise (a
    /// suboptimal gain costs variance).
    #[test]
    fn design_gains_on_a_quieter_gyro_give_less_than_the_design_covariance() {
        let (design, truth) = (noise(1e-3), noise(1e-4));
        let mut gains_cov = SingleAxisCovariance::new(1.0 * ARCSEC, 0.1 * ARCSEC);
        let mut kalman = gains_cov;
        let mut errors = ObserverErrorCovariance::new(1.0 * ARCSEC, 0.1 * ARCSEC);
        let sigmas = Vector3::repeat(truth.star_tracker_sigma);
        for _ in 0..5000 {
            gains_cov.propagate(1.0, &design, 0.0);
            kalman.propagate(1.0, &truth, 0.0);
            errors.propagate(1.0, &truth, &Vector3::zeros());
            let gains = gains_cov.update(design.star_tracker_sigma);
            kalman.update(truth.star_tracker_sigma);
            errors.update_isotropic(&gains, &sigmas);
        }
        let none = RampLag {
            attitude: 0.0,
            bias: 0.0,
        };
        let (attitude, bias) = errors.sigmas(&none);
        assert!(attitude.x < gains_cov.attitude_sigma());
        assert!(attitude.x > kalman.attitude_sigma());
        assert!(bias.x < gains_cov.bias_sigma());
        assert!(bias.x > kalman.bias_sigma());
        assert_relative_eq!(attitude.x, attitude.z, max_relative = 1e-12);
    }

    /// The lag formulas against a simulated loop: a bias ramp, the
    /// steady-state gains, no noise.
    #[test]
    fn ramp_lag_matches_the_loop_at_rest() {
        let design = noise(1e-3);
        let steady = SteadyStateGains::new(&design, 1.0);
        let gains = steady.observer_gains();
        let ramp = 5e-5 * ARCSEC;
        let (mut theta_error, mut bias_error) = (0.0f64, 0.0f64);
        let mut t = 0.0;
        for _ in 0..20_000 {
            // One second of propagation with a bias error that drifts by the
            // ramp (the true bias grows, the estimate does not).
            theta_error -= bias_error + 0.5 * (-ramp);
            bias_error -= ramp;
            t += 1.0;
            // Update: the estimate moves by −g1 θ, the bias by g2 θ.
            bias_error += gains.g2 * theta_error;
            theta_error -= gains.g1 * theta_error;
        }
        let lag = RampLag::new(&steady, ramp, 1.0);
        assert!(t > 0.0);
        // θ before the update is the a-priori lag; after it (1 − g1) of it.
        assert_relative_eq!(
            theta_error.abs() / (1.0 - gains.g1),
            lag.attitude,
            max_relative = 0.05
        );
        assert_relative_eq!(bias_error.abs(), lag.bias, max_relative = 0.1);
    }
}
