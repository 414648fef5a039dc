//! The analytic noise floor: the steady-state per-axis attitude and bias σ
//! that the configured sensors allow an attitude/bias filter with star-tracker
//! updates every Δt (Farrenkopf 1978; Markley & Crassidis 2014, §6.3), from the
//! closed form in [`crate::estimator::attitude::observer_gains`].
//!
//! With ξ and the gains K_θ, K_β of [`SteadyStateGains`] and the prior
//! innovation variance S = σ_n²ξ²:
//! - attitude σ just after an update σ_n√(1 − ξ⁻²), just before σ_n√(ξ² − 1);
//! - bias σ just after an update, from the (θ, β) entry of
//!   P⁻ = ΦP⁺Φᵀ + Q and P⁺ = P⁻ − KSKᵀ: P⁺_ββ = −σ_u²Δt/2 − K_θK_βS/Δt;
//! - the attitude variance averaged over the interval between updates (what
//!   an output RMS over time is compared with), from
//!   P_θθ(t) = P⁺_θθ − 2tP⁺_θβ + t²P⁺_ββ + σ_v²t + σ_u²t³/3 with
//!   P⁺_θβ = P⁻_θβ − K_θK_βS, P⁻_θβ = K_βS:
//!   ⟨P_θθ⟩ = P⁺_θθ − ΔtP⁺_θβ + Δt²P⁺_ββ/3 + σ_v²Δt/2 + σ_u²Δt³/12.
//!
//! For the paper's sensors (0.33″ at 1 Hz, 0.001″ per 1/128-s increment, i.e.
//! σ_v = 0.0113″/√s, and σ_u = 1e-4″/s^1.5 as in `sim/scenarios/paper.toml`)
//! the posterior σ is 0.0671″ and the interval average 0.0678″ per axis; the
//! gyro's angle random walk, not the bias walk, sets most of it (with σ_v → 0
//! it would be 0.0515″).

use crate::estimator::attitude::observer_gains::{SingleAxisNoise, SteadyStateGains};
use crate::estimator::config::EstimatorConfig;

/// The paper's sensors (§5: 0.33″ at 1 Hz, 0.001″ per 1/128-s increment, so
/// σ_v = 0.001″·√128 per √s) with the bias random walk of
/// `sim/scenarios/paper.toml`, 1e-4″/s^1.5.
pub fn paper_sensor_noise() -> SingleAxisNoise {
    use crate::units::ARCSEC;
    SingleAxisNoise {
        star_tracker_sigma: 0.33 * ARCSEC,
        angle_random_walk: 0.001 * ARCSEC * 128f64.sqrt(),
        rate_random_walk: 1e-4 * ARCSEC,
    }
}

/// Steady-state σ per axis (rad, rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseFloor {
    /// Attitude σ just after an update (rad).
    pub attitude_sigma_posterior: f64,
    /// Attitude σ just before an update (rad).
    pub attitude_sigma_prior: f64,
    /// RMS over the interval between updates of the attitude σ (rad).
    pub attitude_sigma_mean: f64,
    /// Bias σ just after an update (rad/s).
    pub bias_sigma_posterior: f64,
}

impl NoiseFloor {
    /// For the noises and the update interval `dt` (s).
    pub fn new(noise: &SingleAxisNoise, dt: f64) -> NoiseFloor {
        let steady = SteadyStateGains::new(noise, dt);
        let sn2 = noise.star_tracker_sigma * noise.star_tracker_sigma;
        let su2 = noise.rate_random_walk * noise.rate_random_walk;
        let sv2 = noise.angle_random_walk * noise.angle_random_walk;
        let s = sn2 * steady.xi * steady.xi;
        let p_tt = steady.posterior_sigma * steady.posterior_sigma;
        let p_bb = -su2 * dt / 2.0 - steady.k_theta * steady.k_beta * s / dt;
        let p_tb = steady.k_beta * s - steady.k_theta * steady.k_beta * s;
        let mean =
            p_tt - dt * p_tb + dt * dt * p_bb / 3.0 + sv2 * dt / 2.0 + su2 * dt.powi(3) / 12.0;
        NoiseFloor {
            attitude_sigma_posterior: steady.posterior_sigma,
            attitude_sigma_prior: steady.prior_sigma,
            attitude_sigma_mean: mean.max(0.0).sqrt(),
            bias_sigma_posterior: p_bb.max(0.0).sqrt(),
        }
    }

    /// For the sensors an estimator configuration describes (σ_u: the IMU's,
    /// not a filter's tuning).
    pub fn from_config(config: &EstimatorConfig) -> NoiseFloor {
        let noise = SingleAxisNoise {
            star_tracker_sigma: config.star_tracker_sigma(),
            angle_random_walk: config.angle_random_walk(),
            rate_random_walk: config.rate_random_walk(),
        };
        NoiseFloor::new(&noise, config.star_tracker.period_s)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::estimator::mekf::measurement_update::{InnovationGate, CHI_SQUARE_3DOF_999};
    use crate::estimator::mekf::propagation::{BiasProcess, MekfNoise};
    use crate::estimator::mekf::MekfCovariance;
    use crate::units::ARCSEC;
    use nalgebra::{UnitQuaternion, Vector3};

    /// Iterate the MEKF's own Riccati recursion (16 propagations at T_o, one
    /// update per second) and compare every figure with the closed form.
    #[test]
    fn closed_form_matches_the_iterated_riccati_equation() {
        for (noise, dt) in [
            (paper_sensor_noise(), 1.0),
            (
                SingleAxisNoise {
                    rate_random_walk: 3e-4 * ARCSEC,
                    ..paper_sensor_noise()
                },
                1.0,
            ),
            (
                SingleAxisNoise {
                    star_tracker_sigma: 5.0 * ARCSEC,
                    angle_random_walk: 0.1 * ARCSEC,
                    rate_random_walk: 0.01 * ARCSEC,
                },
                0.5,
            ),
        ] {
            let floor = NoiseFloor::new(&noise, dt);
            let steps = 16;
            let step = dt / steps as f64;
            let gate = InnovationGate {
                chi_square_threshold: CHI_SQUARE_3DOF_999,
            };
            let q = UnitQuaternion::identity();
            let mut cov = MekfCovariance::new(10.0 * noise.star_tracker_sigma, 1.0 * ARCSEC);
            let mekf_noise = MekfNoise {
                single_axis: noise,
                bias_acceleration_random_walk: 0.0,
                bias_process: BiasProcess::RandomWalk,
            };
            for _ in 0..50_000 {
                for _ in 0..steps {
                    cov.propagate(&Vector3::zeros(), step, &mekf_noise);
                }
                cov.update(&q, &q, noise.star_tracker_sigma, &gate).unwrap();
            }
            let posterior = cov.attitude_sigma_body().x;
            let bias = cov.bias_sigma_body().x;
            // Mean over the interval by the trapezoid rule on a fine grid.
            let fine = 4096;
            let mut sum = 0.0;
            let mut walk = cov;
            let mut previous = walk.p[(0, 0)];
            for _ in 0..fine {
                walk.propagate(&Vector3::zeros(), dt / fine as f64, &mekf_noise);
                sum += 0.5 * (previous + walk.p[(0, 0)]);
                previous = walk.p[(0, 0)];
            }
            let mean = (sum / fine as f64).sqrt();
            let prior = walk.attitude_sigma_body().x;
            println!(
                "dt {dt}: posterior {:.5}/{:.5}, prior {:.5}/{:.5}, mean {:.5}/{:.5} arcsec, \
                 bias {:.3e}/{:.3e} arcsec/s (closed form / Riccati)",
                floor.attitude_sigma_posterior / ARCSEC,
                posterior / ARCSEC,
                floor.attitude_sigma_prior / ARCSEC,
                prior / ARCSEC,
                floor.attitude_sigma_mean / ARCSEC,
                mean / ARCSEC,
                floor.bias_sigma_posterior / ARCSEC,
                bias / ARCSEC
            );
            let close = |a: f64, b: f64, tol: f64| (a / b - 1.0).abs() < tol;
            assert!(close(floor.attitude_sigma_posterior, posterior, 1e-9));
            assert!(close(floor.attitude_sigma_prior, prior, 1e-9));
            assert!(close(floor.bias_sigma_posterior, bias, 1e-8));
            // Trapezoid error on a quadratic-plus-cubic over 4096 steps.
            assert!(close(floor.attitude_sigma_mean, mean, 1e-7));
        }
    }

    #[test]
    fn paper_sensors_floor() {
        let floor = NoiseFloor::new(&paper_sensor_noise(), 1.0);
        let posterior = floor.attitude_sigma_posterior / ARCSEC;
        let mean = floor.attitude_sigma_mean / ARCSEC;
        println!("paper sensors: posterior {posterior:.4}, mean {mean:.4} arcsec per axis");
        assert!((posterior - 0.0671).abs() < 5e-4, "{posterior}");
        assert!((mean - 0.0678).abs() < 5e-4, "{mean}");
        let without_arw = NoiseFloor::new(
            &SingleAxisNoise {
                angle_random_walk: 0.0,
                ..paper_sensor_noise()
            },
            1.0,
        );
        let without_arw = without_arw.attitude_sigma_posterior / ARCSEC;
        println!("without the angle random walk: posterior {without_arw:.4} arcsec per axis");
        assert!((without_arw - 0.0513).abs() < 5e-4);
    }
}
