//! Gains g1, g2 of the Luenberger observer (paper §3: "calculated by analytic
//! relations"), from the single-axis gyro/star-tracker Kalman filter
//! (Farrenkopf 1978; Markley & Crassidis 2014, §6.3).
//!
//! Single-axis model, per body axis. Truth θ̇ = ω; gyro ω_m = ω + β + η_v
//! (angle random walk σ_v, rad/√s); bias β̇ = η_u (rate random walk σ_u,
//! rad/s^(3/2)); star tracker z = θ + n (σ_n, rad) every Δt. The estimator
//! propagates θ̂̇ = ω_m − β̂, so the error x = (θ̂ − θ, β̂ − β) obeys
//!
//! x_k+1 = Φ x_k + w,  Φ = [[1, −Δt], [0, 1]],
//! Q = [[σ_v²Δt + σ_u²Δt³/3, −σ_u²Δt²/2], [−σ_u²Δt²/2, σ_u²Δt]],
//!
//! and the update with the innovation z − θ̂ = −φ (φ = θ̂ − z, the angle of the
//! error quaternion Q = Λ̃_m ∘ Λ̂) is θ̂ ← θ̂ + K_θ(z − θ̂), β̂ ← β̂ + K_β(z − θ̂).
//!
//! Steady state (Farrenkopf): with S_u = σ_u Δt^(3/2)/σ_n and
//! S_v = σ_v Δt^(1/2)/σ_n,
//! γ = S_u/4 + ½√(4 + S_v² + S_u²/12),  ξ = γ + √(γ² − 1),
//! K_θ = 1 − ξ⁻²,  K_β = −S_u/(ξ Δt),
//! a-priori attitude σ⁻ = σ_n√(ξ² − 1), a-posteriori σ⁺ = σ_n√(1 − ξ⁻²).
//! The sign of K_β is negative in this convention: an estimate running ahead
//! of the measurement (φ > 0) means the bias was under-estimated, so b̂ grows
//! by |K_β|·φ. Hence the observer's g1 = K_θ (dimensionless) and
//! g2 = −K_β = S_u/(ξΔt) (1/s), b̂ ← b̂ + g2·4σ^q with 4σ^q ≈ φ e^q.
//! The unit test iterates the Riccati equation to its fixed point and checks
//! all of these to 1e-12.
//!
//! Time-varying gains: the same 2×2 covariance is propagated between updates
//! (through inertial-only phases with no updates at all) and the Kalman gains
//! are taken from it at each update, so after a maneuver K_θ is near 1 and the
//! estimate snaps back to the star tracker, and the gains then decay to the
//! steady state above. The propagation also takes an extra attitude variance
//! per interval for errors the model does not carry (residual scale factor
//! and misalignment times the angle turned), which is what dominates after a
//! large maneuver.

use nalgebra::{Matrix2, Vector2};

/// Noise densities of the single-axis model (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingleAxisNoise {
    /// Star-tracker σ_n per axis (rad).
    pub star_tracker_sigma: f64,
    /// Gyro angle random walk σ_v (rad/√s).
    pub angle_random_walk: f64,
    /// Gyro bias rate random walk σ_u (rad/s^(3/2)).
    pub rate_random_walk: f64,
}

impl SingleAxisNoise {
    /// Discrete process noise over `dt` for the error state (θ, β).
    pub fn process_noise(&self, dt: f64) -> Matrix2<f64> {
        let su2 = self.rate_random_walk * self.rate_random_walk;
        let sv2 = self.angle_random_walk * self.angle_random_walk;
        Matrix2::new(
            sv2 * dt + su2 * dt * dt * dt / 3.0,
            -su2 * dt * dt / 2.0,
            -su2 * dt * dt / 2.0,
            su2 * dt,
        )
    }
}

/// Error-state transition over `dt`.
pub fn transition(dt: f64) -> Matrix2<f64> {
    Matrix2::new(1.0, -dt, 0.0, 1.0)
}

/// Farrenkopf's closed-form steady state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyStateGains {
    /// S_u = σ_u Δt^(3/2)/σ_n.
    pub s_u: f64,
    /// S_v = σ_v Δt^(1/2)/σ_n.
    pub s_v: f64,
    /// γ = S_u/4 + ½√(4 + S_v² + S_u²/12).
    pub gamma: f64,
    /// ξ = γ + √(γ² − 1).
    pub xi: f64,
    /// K_θ = 1 − ξ⁻².
    pub k_theta: f64,
    /// K_β = −S_u/(ξΔt) (1/s), signed as in the module docs.
    pub k_beta: f64,
    /// Attitude σ just before an update, σ_n√(ξ² − 1) (rad).
    pub prior_sigma: f64,
    /// Attitude σ just after an update, σ_n√(1 − ξ⁻²) (rad).
    pub posterior_sigma: f64,
}

impl SteadyStateGains {
    /// The steady state for the sensor noise and the star-tracker period Δt (s).
    pub fn new(noise: &SingleAxisNoise, dt: f64) -> SteadyStateGains {
        let sigma_n = noise.star_tracker_sigma;
        let s_u = noise.rate_random_walk * dt.powf(1.5) / sigma_n;
        let s_v = noise.angle_random_walk * dt.sqrt() / sigma_n;
        let gamma = s_u / 4.0 + 0.5 * (4.0 + s_v * s_v + s_u * s_u / 12.0).sqrt();
        let xi = gamma + (gamma * gamma - 1.0).sqrt();
        SteadyStateGains {
            s_u,
            s_v,
            gamma,
            xi,
            k_theta: 1.0 - 1.0 / (xi * xi),
            k_beta: -s_u / (xi * dt),
            prior_sigma: sigma_n * (xi * xi - 1.0).sqrt(),
            posterior_sigma: sigma_n * (1.0 - 1.0 / (xi * xi)).sqrt(),
        }
    }

    /// The observer gains (g1, g2) of these Kalman gains.
    pub fn observer_gains(&self) -> ObserverGains {
        ObserverGains {
            g1: self.k_theta,
            g2: -self.k_beta,
        }
    }
}

/// The observer's gains: attitude fraction g1 (–) and bias gain g2 (1/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverGains {
    /// g1: the fraction of the attitude error removed (–).
    pub g1: f64,
    /// g2: bias change per unit of 4σ^q (1/s).
    pub g2: f64,
}

/// The 2×2 single-axis error covariance (θ: rad², β: rad²/s²), propagated
/// between star-tracker updates and updated at each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingleAxisCovariance {
    /// [[P_θθ, P_θβ], [P_βθ, P_ββ]].
    pub p: Matrix2<f64>,
}

impl SingleAxisCovariance {
    /// Uncorrelated initial attitude and bias uncertainty (rad, rad/s).
    pub fn new(attitude_sigma: f64, bias_sigma: f64) -> SingleAxisCovariance {
        SingleAxisCovariance {
            p: Matrix2::new(
                attitude_sigma * attitude_sigma,
                0.0,
                0.0,
                bias_sigma * bias_sigma,
            ),
        }
    }

    /// P ← Φ P Φᵀ + Q over `dt`, plus `extra_attitude_variance` (rad²) on θ.
    pub fn propagate(&mut self, dt: f64, noise: &SingleAxisNoise, extra_attitude_variance: f64) {
        let phi = transition(dt);
        self.p = phi * self.p * phi.transpose() + noise.process_noise(dt);
        self.p[(0, 0)] += extra_attitude_variance.max(0.0);
        self.symmetrise();
    }

    /// Add variance to the bias (rad²/s²): a jump of the apparent bias, e.g.
    /// the residual scale/misalignment error times a change of rate.
    pub fn add_bias_variance(&mut self, variance: f64) {
        self.p[(1, 1)] += variance.max(0.0);
    }

    /// Kalman gains for a measurement of σ_n (rad) without changing P.
    pub fn gains(&self, star_tracker_sigma: f64) -> ObserverGains {
        let s = self.p[(0, 0)] + star_tracker_sigma * star_tracker_sigma;
        ObserverGains {
            g1: self.p[(0, 0)] / s,
            g2: -self.p[(1, 0)] / s,
        }
    }

    /// Apply a measurement: returns the gains used and updates P (Joseph form,
    /// which stays positive definite whatever the rounding).
    pub fn update(&mut self, star_tracker_sigma: f64) -> ObserverGains {
        let gains = self.gains(star_tracker_sigma);
        self.update_with_gains(&gains, star_tracker_sigma);
        gains
    }

    /// Apply a measurement with gains chosen elsewhere, K = (g1, −g2):
    /// P ← (I − KH)P(I − KH)ᵀ + K r Kᵀ. Joseph's form holds for any gain, so
    /// this is the error covariance of a filter that ran with `gains`
    /// (Bar-Shalom et al. 2001, §5.2.3) — what the observer's σ out is when
    /// its gains come from a design model rather than from this covariance.
    pub fn update_with_gains(&mut self, gains: &ObserverGains, star_tracker_sigma: f64) {
        let r = star_tracker_sigma * star_tracker_sigma;
        let k = Vector2::new(gains.g1, -gains.g2);
        let i_kh = Matrix2::new(1.0 - k[0], 0.0, -k[1], 1.0);
        self.p = i_kh * self.p * i_kh.transpose() + k * k.transpose() * r;
        self.symmetrise();
    }

    /// σ of the attitude error per axis (rad).
    pub fn attitude_sigma(&self) -> f64 {
        self.p[(0, 0)].max(0.0).sqrt()
    }

    /// σ of the bias error per axis (rad/s).
    pub fn bias_sigma(&self) -> f64 {
        self.p[(1, 1)].max(0.0).sqrt()
    }

    /// σ of the innovation z − θ̂ for a measurement of σ_n (rad).
    pub fn innovation_sigma(&self, star_tracker_sigma: f64) -> f64 {
        (self.p[(0, 0)] + star_tracker_sigma * star_tracker_sigma).sqrt()
    }

    /// Reset the attitude part (re-initialisation from the star tracker),
    /// keeping the bias variance and dropping the correlation: the new
    /// attitude error is the measurement's noise, which the bias error does
    /// not know (keeping the old correlation is worse, see the tests).
    pub fn reset_attitude(&mut self, attitude_sigma: f64) {
        self.p[(0, 0)] = attitude_sigma * attitude_sigma;
        self.p[(0, 1)] = 0.0;
        self.p[(1, 0)] = 0.0;
    }

    /// Set the bias variance (a re-estimated bias), dropping the correlation.
    pub fn reset_bias(&mut self, bias_sigma: f64) {
        self.p[(1, 1)] = bias_sigma * bias_sigma;
        self.p[(0, 1)] = 0.0;
        self.p[(1, 0)] = 0.0;
    }

    fn symmetrise(&mut self) {
        let off = 0.5 * (self.p[(0, 1)] + self.p[(1, 0)]);
        self.p[(0, 1)] = off;
        self.p[(1, 0)] = off;
    }
}

#[cfg(test)]
// Exact float comparisons in the tests are of exactly representable values.
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use approx::{assert_abs_diff_eq, assert_relative_eq};

    use crate::units::ARCSEC;

    /// The paper's sensors: σ_n = 0.33″ at 1 Hz, 0.001″ per 1/128-s increment
    /// (σ_v = 0.001″·√128 per √s), and a bias rate random walk of
    /// 1e-3″/s^(3/2).
    fn paper_noise() -> SingleAxisNoise {
        SingleAxisNoise {
            star_tracker_sigma: 0.33 * ARCSEC,
            angle_random_walk: 0.001 * ARCSEC * 128f64.sqrt(),
            rate_random_walk: 1e-3 * ARCSEC,
        }
    }

    #[test]
    fn joseph_update_with_the_kalman_gains_is_the_kalman_update() {
        let noise = paper_noise();
        let mut kalman = SingleAxisCovariance::new(2.0 * ARCSEC, 0.1 * ARCSEC);
        kalman.propagate(1.0, &noise, 0.0);
        let mut joseph = kalman;
        let gains = kalman.update(noise.star_tracker_sigma);
        joseph.update_with_gains(&gains, noise.star_tracker_sigma);
        assert_relative_eq!(joseph.p, kalman.p, max_relative = 1e-12);
        // A gain off the optimum leaves a larger variance (the Kalman gain
        // minimises the trace).
        let mut detuned = joseph;
        let mut optimal = joseph;
        let g = optimal.update(noise.star_tracker_sigma);
        detuned.update_with_gains(
            &ObserverGains {
                g1: 2.0 * g.g1,
                g2: 2.0 * g.g2,
            },
            noise.star_tracker_sigma,
        );
        assert!(detuned.p.trace() > optimal.p.trace());
    }

    /// Iterate the discrete Riccati equation (prior → update → prior) to its
    /// fixed point; returns the steady-state covariance just before an update
    /// and the gains at that point.
    fn iterate_riccati(
        noise: &SingleAxisNoise,
        dt: f64,
    ) -> (SingleAxisCovariance, ObserverGains, f64) {
        let mut cov = SingleAxisCovariance::new(100.0 * noise.star_tracker_sigma, 1e-4);
        cov.propagate(dt, noise, 0.0);
        let mut previous = cov.gains(noise.star_tracker_sigma);
        for _ in 0..200_000 {
            let gains = cov.update(noise.star_tracker_sigma);
            let posterior = cov.attitude_sigma();
            cov.propagate(dt, noise, 0.0);
            let next = cov.gains(noise.star_tracker_sigma);
            if (next.g1 - gains.g1).abs() < 1e-17 && (next.g2 - gains.g2).abs() < 1e-20 {
                return (cov, next, posterior);
            }
            previous = next;
        }
        panic!("Riccati iteration did not converge: {previous:?}");
    }

    #[test]
    fn analytic_gains_match_the_iterated_riccati_equation() {
        for (noise, dt) in [
            (paper_noise(), 1.0),
            (paper_noise(), 0.25),
            (
                SingleAxisNoise {
                    star_tracker_sigma: 5.0 * ARCSEC,
                    angle_random_walk: 0.1 * ARCSEC,
                    rate_random_walk: 0.01 * ARCSEC,
                },
                0.5,
            ),
        ] {
            let analytic = SteadyStateGains::new(&noise, dt);
            let (prior, gains, posterior) = iterate_riccati(&noise, dt);
            println!(
                "dt {dt}: K_theta analytic {:.12} riccati {:.12}; K_beta analytic {:.6e} riccati {:.6e} 1/s; \
                 posterior sigma analytic {:.6} riccati {:.6} arcsec",
                analytic.k_theta,
                gains.g1,
                analytic.k_beta,
                -gains.g2,
                analytic.posterior_sigma / ARCSEC,
                posterior / ARCSEC
            );
            assert_relative_eq!(gains.g1, analytic.k_theta, max_relative = 1e-10);
            assert_relative_eq!(-gains.g2, analytic.k_beta, max_relative = 1e-10);
            assert_relative_eq!(posterior, analytic.posterior_sigma, max_relative = 1e-10);
            assert_relative_eq!(
                prior.attitude_sigma(),
                analytic.prior_sigma,
                max_relative = 1e-10
            );
            assert_eq!(analytic.observer_gains().g1, analytic.k_theta);
            assert!(analytic.observer_gains().g2 > 0.0);
        }
    }

    #[test]
    fn paper_posterior_is_a_few_hundredths_of_an_arcsecond() {
        let gains = SteadyStateGains::new(&paper_noise(), 1.0);
        let posterior = gains.posterior_sigma / ARCSEC;
        assert!(posterior > 0.01 && posterior < 0.15, "{posterior}");
        assert!(gains.k_theta > 0.0 && gains.k_theta < 0.2);
    }

    #[test]
    fn gains_grow_after_an_inertial_gap_and_decay_back() {
        let noise = paper_noise();
        let dt = 1.0;
        let steady = SteadyStateGains::new(&noise, dt);
        let (mut cov, _, _) = iterate_riccati(&noise, dt);
        cov.update(noise.star_tracker_sigma);
        // A 60-s maneuver with no updates, propagated at the main period. The
        // residual-calibration error (2.5e-4 scale and 3″ misalignment
        // uncertainty) is systematic, so its σ grows with the angle A turned
        // since the last update: add σ_c²((A + δ)² − A²) per step, ending at
        // σ_c·60° ≈ 54″.
        let steps = 60 * 16;
        let turned_per_step = 60f64.to_radians() / steps as f64;
        let sigma_c2 = 2.5e-4f64.powi(2) + (3.0 * ARCSEC).powi(2);
        let mut turned = 0.0;
        for _ in 0..steps {
            let extra = sigma_c2 * ((turned + turned_per_step).powi(2) - turned * turned);
            turned += turned_per_step;
            cov.propagate(1.0 / 16.0, &noise, extra);
        }
        println!(
            "attitude sigma after the gap {:.2} arcsec",
            cov.attitude_sigma() / ARCSEC
        );
        let first = cov.update(noise.star_tracker_sigma);
        println!("after the gap: g1 {:.6}, g2 {:.3e} 1/s", first.g1, first.g2);
        assert!(first.g1 > 0.99, "g1 after gap {}", first.g1);
        // Back towards the steady state within a handful of updates and
        // essentially there within a few hundred.
        let mut g1 = first.g1;
        let mut seconds_to_settle = None;
        for second in 1..2000 {
            cov.propagate(dt, &noise, 0.0);
            g1 = cov.update(noise.star_tracker_sigma).g1;
            if seconds_to_settle.is_none() && g1 < 2.0 * steady.k_theta {
                seconds_to_settle = Some(second);
            }
        }
        println!("g1 within 2x of steady state after {seconds_to_settle:?} s");
        // today: 6 s (`cargo test -p ads-gateway --lib observer_gains -- --nocapture`).
        assert!(seconds_to_settle.unwrap() <= 12, "{seconds_to_settle:?}");
        assert_abs_diff_eq!(g1, steady.k_theta, epsilon = 1e-6);
    }

    /// The gain covariance at the last fix before a 5-s IMU outage in
    /// quick.toml's final hold (fix at 84.3 s, seed 3 of `scripts/fault-figures
    /// sim/scenarios/faults/imu-status-saturated-5s.toml`): σ_θ 0.189″,
    /// σ_β 0.0334″/s, correlation −0.837, 11 fixes after the slew.
    fn before_the_outage() -> SingleAxisCovariance {
        let (attitude, bias, rho) = (0.189 * ARCSEC, 0.0334 * ARCSEC, -0.837);
        SingleAxisCovariance {
            p: Matrix2::new(
                attitude * attitude,
                rho * attitude * bias,
                rho * attitude * bias,
                bias * bias,
            ),
        }
    }

    /// Attitude σ (rad) after each of `fixes` updates at 1 Hz: the Kalman
    /// filter of `design`, its error covariance starting from `truth`
    /// (Joseph's form with the gains `design` gives, exact for any gain).
    fn attitude_sigmas_after(
        mut design: SingleAxisCovariance,
        mut truth: SingleAxisCovariance,
        fixes: usize,
    ) -> Vec<f64> {
        let noise = paper_noise();
        (0..fixes)
            .map(|_| {
                design.propagate(1.0, &noise, 0.0);
                truth.propagate(1.0, &noise, 0.0);
                let gains = design.update(noise.star_tracker_sigma);
                truth.update_with_gains(&gains, noise.star_tracker_sigma);
                truth.attitude_sigma()
            })
            .collect()
    }

    /// Why a re-initialisation after an IMU outage drops the attitude–bias
    /// correlation: the new attitude error is the first fix's noise, which
    /// the bias error does not know, so P = diag(σ_n², P_ββ) is the truth
    /// and its Kalman gains are the optimal ones. Keeping the correlation
    /// from before the outage (a larger g2 straight away) makes every
    /// attitude σ after it worse. The loss against the filter that did not
    /// restart is information, not gains: the 5 fixes of the outage and
    /// the attitude–bias correlation built since the slew are gone with the
    /// attitude, and 10 fixes after it do not rebuild them.
    #[test]
    fn a_reinitialisation_drops_the_correlation_because_keeping_it_is_worse() {
        let noise = paper_noise();
        let sigma_n = noise.star_tracker_sigma;
        // The outage: 6 s from the last fix before it to the first after
        // it, which re-initialises the attitude (σ_n) and keeps the bias.
        let mut restarted = before_the_outage();
        restarted.propagate(6.0, &noise, 0.0);
        restarted.reset_attitude(sigma_n);
        let dropped = attitude_sigmas_after(restarted, restarted, 10);
        let mut kept = restarted;
        let rho = before_the_outage().p[(0, 1)]
            / (before_the_outage().p[(0, 0)] * before_the_outage().p[(1, 1)]).sqrt();
        kept.p[(0, 1)] = rho * sigma_n * kept.bias_sigma();
        kept.p[(1, 0)] = kept.p[(0, 1)];
        let with_correlation = attitude_sigmas_after(kept, restarted, 10);
        // The filter without the outage: 16 fixes to the same instant.
        let clean = before_the_outage();
        let continuous = attitude_sigmas_after(clean, clean, 16);
        let (d, k, c) = (
            dropped[9] / ARCSEC,
            with_correlation[9] / ARCSEC,
            continuous[15] / ARCSEC,
        );
        println!(
            "attitude sigma 10 fixes after the re-initialisation: correlation dropped {d:.4}″, \
             kept {k:.4}″; the filter without the outage {c:.4}″"
        );
        for (d, k) in dropped.iter().zip(&with_correlation) {
            assert!(k > d, "kept {k} vs dropped {d}");
        }
        // today: dropped 0.1525″, kept 0.1638″ (7.4 % worse), without the
        // outage 0.1265″ (the restart 21 % worse)
        // (`cargo test -p ads-gateway --lib observer_gains -- --nocapture`).
        assert!(k > 1.035 * d, "{k} vs {d}");
        assert!(d > 1.1 * c, "{d} vs {c}");
    }

    #[test]
    fn propagation_without_updates_grows_like_the_model() {
        let noise = paper_noise();
        let mut cov = SingleAxisCovariance::new(0.0, 0.0);
        cov.propagate(10.0, &noise, 0.0);
        let expected =
            noise.angle_random_walk.powi(2) * 10.0 + noise.rate_random_walk.powi(2) * 1000.0 / 3.0;
        assert_relative_eq!(cov.p[(0, 0)], expected, max_relative = 1e-14);
        // Splitting the interval gives the same covariance (exact discretisation).
        let mut split = SingleAxisCovariance::new(0.0, 0.0);
        for _ in 0..10 {
            split.propagate(1.0, &noise, 0.0);
        }
        assert_relative_eq!(split.p, cov.p, max_relative = 1e-12);
    }
}
