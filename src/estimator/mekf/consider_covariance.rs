//! The error covariance of the MEKF as it runs: what its σ out
//! (ADS_AttSigma*, ADS_BiasSigma*) says, kept apart from the covariance its
//! gains come from ([`super::error_covariance`]), as the observer's is
//! ([`crate::estimator::attitude::observer_error_covariance`]).
//!
//! Why two: the gains are a design choice (σ_u tuned above the gyro's own
//! bias random walk, the residual calibration error charged as a white
//! variance per axis of the angle turned and of the rate change at each
//! update), but a covariance computed with that design model is not what
//! the errors are. The error covariance of a filter whose gains K come from
//! elsewhere is still exact if propagated with what really drives the errors
//! and updated in Joseph's form with the K actually used,
//! P⁺ = (I − KH)P⁻(I − KH)ᵀ + KRKᵀ (Bar-Shalom, Li & Kirubarajan 2001,
//! §5.2.3).
//!
//! What drives them besides the sensor noise, both constant over the
//! filter's time constants and not in its state:
//! - the residual scale error δm and misalignment δΔ of the compensation
//!   in use, constant between calibrations, so the compensated rate is
//!   ω̂ = ω − δβ + Mω with Mω = δm·ω + δΔ × ω = J_ω(δm, δΔ), J_ω =
//!   [ω̂ | −[ω̂×]] (3×4; [`crate::estimator::imu::turn_error`] is its
//!   per-axis variance);
//! - a slow bias ramp ρ = ḃ (the once-per-orbit thermal term), which a
//!   filter without a bias-rate state lags: δβ̇ = −ρ, i.e. ρ acts as a
//!   constant bias-rate error δα = −ρ (variance r² per axis with
//!   `compensation.error_bias_ramp_arcsec_per_s2`; zero for a filter with
//!   the bias-rate state, which estimates it).
//!
//! p = (δm, δΔ_x, δΔ_y, δΔ_z, ρ_x, ρ_y, ρ_z) are *consider* parameters
//! (Schmidt 1966; Tapley, Schutz & Born 2004, §6.8): not estimated, but
//! their covariance P_pp and their cross-covariance P_xp with the error
//! state x = (δθ, δβ, δα, δβ_c) are carried. With δθ̇ = −[ω̂×]δθ − δβ + J_ω(δm, δΔ)
//! − η_v and δβ̇ = δα − ρ − η_u, over one interval
//!
//! x⁺ = Φx + Γp, Γ = [J₁J_ω, J₂; 0, −IΔt; 0, 0; 0, 0] (J₁, J₂ of
//! [`super::propagation`]: Γ_ρ = −Φ's δα column; Γ_ρ = 0 while b̂ follows
//! the bias forecast's line, which ramps with the lagging b̂ it was fitted
//! to),
//! P_xx ← ΦP_xxΦᵀ + ΦP_xpΓᵀ + ΓP_pxΦᵀ + ΓP_ppΓᵀ + Q, P_xp ← ΦP_xp + ΓP_pp,
//!
//! and at an update with the gain K (measurements do not see p, H_p = 0)
//! P_xx ← (I − KH)P_xx(I − KH)ᵀ + KRKᵀ, P_xp ← (I − KH)P_xp.
//!
//! This is the Q_cal = J P_cal Jᵀ of the calibration uncertainty, but
//! with its correlation over time: a white Mω per interval would grow the
//! attitude error as √t, the constant one grows it as t, and the bias
//! estimate absorbs Mω at the rate of the updates (P_βp), which is what the
//! bias *reported* (the physical one) is then wrong by; a rate vector that
//! keeps turning during a scan makes that absorbed part a ramp the loop lags.
//! For the thermal ramp it gives the loop's steady lag (r·Δt/|K_β| in
//! attitude before an update, K_θ·r/|K_β| in bias at the steady-state
//! gains, as the observer's `RampLag`: 0.045″ and 0.0024″/s for σ_u =
//! 3e-4″/s^1.5 at r = 4e-5″/s²) with the gains actually used, and its growth
//! while no update comes (inertial-only: the bias lag integrates).
//!
//! A new calibration replaces p: the pipeline re-references b̂ so that the
//! compensated rate at the rate of the last update ω_ref does not jump
//! (`machine/calibration_driver.rs`), i.e. δβ' = δβ + J(ω_ref)(p_new −
//! p_old); with G = [0; J(ω_ref); 0; 0] (with the orbit-harmonic model b̂_c
//! is re-referenced with b̂, a calibration change being an apparent
//! constant bias change, so G = [0; J(ω_ref); 0; J(ω_ref)]), x' = x +
//! G(p_new − p_old). The calibrations come one after another from the same
//! calibration filter, whose parameters are constant (no parameter random
//! walk by default), so p_new is not independent of p_old: for an optimal
//! estimator the later error is orthogonal to the earlier estimate, so
//! Cov(p_new, p_old) = P_new and Var(p_new − p_old) = P_old − P_new, the
//! information gained, not P_old + P_new (the orthogonality principle: the
//! change is the update's innovation-driven part). Per parameter (P is
//! kept diagonal), p_new = A·p_old + w with A = diag(min(1, P_new/P_old))
//! and w, independent of x and p_old, of covariance W = P_new − A·P_oldAᵀ
//! (a component whose σ grew, A = 1, takes the growth as a random step).
//! With S = A − I:
//!
//! P_xx ← P_xx + G·S·P_px + P_xp·SᵀGᵀ + G(S·P_old·Sᵀ + W)Gᵀ,
//! P_xp ← P_xp·Aᵀ + G(S·P_old·Aᵀ + W), P_pp ← P_new
//!
//! (the calibration block; the ramp's are kept, it is uncorrelated with the
//! calibration). Re-accepting the calibration in use changes nothing; taking
//! each new calibration as independent of the last (the form used before)
//! charged its whole σ at every acceptance, and with acceptances seconds
//! apart (`calibration.filter_improvement_factor` 1.05, `attempt_interval_s`
//! = 1) the bias σ came out a few percent high (`scripts/floor-gap` row 1d:
//! bias astro NEES 2.60 against [2.61, 3.41], now 2.67; row 1g 2.55, now
//! 2.66).
//!
//! The process noise Q is the design's with the gyro's own bias random walk
//! σ_u (`compensation.error_bias_random_walk_arcsec_per_s_per_sqrt_s`) in
//! place of the tuned one; the bias acceleration σ_a stays the design's.

use crate::estimator::imu::turn_error::TurnErrorModel;
use crate::estimator::mekf::error_covariance::CENTRE;
use crate::estimator::mekf::error_covariance::{MekfCovariance, StateMatrix, STATES};
use crate::estimator::mekf::propagation::{model_transition, process_noise, MekfNoise};
use nalgebra::{Matrix3, Matrix4, SMatrix, Vector3};

/// Consider parameters: δm, δΔ (x, y, z), ρ (x, y, z).
pub const PARAMETERS: usize = 7;
/// The calibration's: δm and δΔ.
pub const CALIBRATION: usize = 4;

/// J_ω = ∂(Mω)/∂(δm, δΔ) = [ω | −[ω×]] (rad/s per unit).
pub fn rate_jacobian(omega_body: &Vector3<f64>) -> SMatrix<f64, 3, CALIBRATION> {
    let mut j = SMatrix::<f64, 3, CALIBRATION>::zeros();
    j.fixed_view_mut::<3, 1>(0, 0).copy_from(omega_body);
    j.fixed_view_mut::<3, 3>(0, 1)
        .copy_from(&-omega_body.cross_matrix());
    j
}

/// The calibration block of P_pp for a turn-error model: diag(σ_m², σ_Δx²,
/// σ_Δy², σ_Δz²).
pub fn parameter_covariance(model: &TurnErrorModel) -> Matrix4<f64> {
    let s = model.misalignment_sigma;
    Matrix4::from_diagonal(&nalgebra::Vector4::new(
        model.scale_sigma * model.scale_sigma,
        s.x * s.x,
        s.y * s.y,
        s.z * s.z,
    ))
}

/// The MEKF's error covariance with the calibration's consider parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConsiderCovariance {
    /// P_xx: the error state (δθ, δβ, δα, δβ_c), as [`MekfCovariance`].
    pub errors: MekfCovariance,
    /// P_xp (12×7).
    pub p_xp: SMatrix<f64, STATES, PARAMETERS>,
    /// P_pp (7×7).
    pub p_pp: SMatrix<f64, PARAMETERS, PARAMETERS>,
}

impl ConsiderCovariance {
    /// The error state's prior `errors`, uncorrelated with p: the
    /// calibration's `calibration` (4×4) and a ramp of σ `ramp_sigma`
    /// (rad/s²) per axis.
    pub fn new(
        errors: MekfCovariance,
        calibration: &Matrix4<f64>,
        ramp_sigma: f64,
    ) -> ConsiderCovariance {
        let mut p_pp = SMatrix::<f64, PARAMETERS, PARAMETERS>::zeros();
        p_pp.fixed_view_mut::<CALIBRATION, CALIBRATION>(0, 0)
            .copy_from(calibration);
        for k in CALIBRATION..PARAMETERS {
            p_pp[(k, k)] = ramp_sigma * ramp_sigma;
        }
        ConsiderCovariance {
            errors,
            p_xp: SMatrix::zeros(),
            p_pp,
        }
    }

    /// One interval of `dt` at the mean compensated rate, noise `noise`.
    /// `forecast`: b̂ follows the bias forecast's line over the interval,
    /// whose slope, fitted to the lagging b̂, is the ramp's, so ρ does not
    /// move δβ (the line's slope error is charged apart, `machine/interval.rs`).
    pub fn propagate(
        &mut self,
        omega_body: &Vector3<f64>,
        dt: f64,
        noise: &MekfNoise,
        forecast: bool,
    ) {
        let mut phi = model_transition(omega_body, dt, &noise.bias_process);
        if forecast {
            // b̂ follows the line, not α̂ (nor the harmonic oscillator): a
            // bias-rate or centre error moves neither δβ nor, through it, δθ
            // (the slope error is charged apart).
            phi.fixed_view_mut::<6, 6>(0, 6).fill(0.0);
            phi.fixed_view_mut::<3, 3>(3, 3)
                .copy_from(&Matrix3::identity());
        }
        let j1: Matrix3<f64> = -phi.fixed_view::<3, 3>(0, 3).into_owned();
        let mut gamma = SMatrix::<f64, STATES, PARAMETERS>::zeros();
        gamma
            .fixed_view_mut::<3, CALIBRATION>(0, 0)
            .copy_from(&(j1 * rate_jacobian(omega_body)));
        // ρ enters as the constant bias-rate error δα = −ρ.
        gamma
            .fixed_view_mut::<STATES, 3>(0, CALIBRATION)
            .copy_from(&-phi.fixed_view::<STATES, 3>(0, 6));
        // (Following the forecast, Φ's δα columns are zero above, so ρ's
        // columns are zero too.)
        gamma.fixed_view_mut::<3, 3>(6, CALIBRATION).fill(0.0);
        let cross = phi * self.p_xp * gamma.transpose();
        self.errors.p = phi * self.errors.p * phi.transpose()
            + cross
            + cross.transpose()
            + gamma * self.p_pp * gamma.transpose()
            + process_noise(noise, dt);
        self.errors.symmetrise();
        self.p_xp = phi * self.p_xp + gamma * self.p_pp;
    }

    /// A measurement of noise `r_body` (rad², B) fused with the gain `gain`.
    pub fn update_with_gain(&mut self, gain: &SMatrix<f64, STATES, 3>, r_body: &Matrix3<f64>) {
        let mut h = SMatrix::<f64, 3, STATES>::zeros();
        h.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        let i_kh = StateMatrix::identity() - gain * h;
        self.errors.p = i_kh * self.errors.p * i_kh.transpose() + gain * r_body * gain.transpose();
        self.errors.symmetrise();
        self.p_xp = i_kh * self.p_xp;
    }

    /// Re-initialisation of the attitude from the star tracker: as
    /// [`MekfCovariance::reset_attitude`], and δθ no longer correlated with p.
    pub fn reset_attitude(&mut self, attitude_sigma: f64) {
        self.errors.reset_attitude(attitude_sigma);
        self.p_xp.fixed_view_mut::<3, PARAMETERS>(0, 0).fill(0.0);
    }

    /// A new calibration in use, of parameter covariance `p_new`, b̂
    /// re-referenced at `omega_ref_body` (module docs).
    pub fn replace_calibration(&mut self, p_new: &Matrix4<f64>, omega_ref_body: &Vector3<f64>) {
        let mut g = SMatrix::<f64, STATES, CALIBRATION>::zeros();
        g.fixed_view_mut::<3, CALIBRATION>(3, 0)
            .copy_from(&rate_jacobian(omega_ref_body));
        if self.errors.bias_centre {
            // b̂_c is re-referenced with b̂: a calibration change is an
            // apparent constant bias change.
            g.fixed_view_mut::<3, CALIBRATION>(CENTRE, 0)
                .copy_from(&rate_jacobian(omega_ref_body));
        }
        let p_old = self
            .p_pp
            .fixed_view::<CALIBRATION, CALIBRATION>(0, 0)
            .into_owned();
        let a = nested_estimate_gain(&p_old, p_new);
        let p_xc = self
            .p_xp
            .fixed_view::<STATES, CALIBRATION>(0, 0)
            .into_owned();
        // x' = x + G(p_new − p_old) with p_new = A·p_old + w, w ⟂ (x, p_old)
        // of covariance P_new − A·P_old·Aᵀ (module docs).
        let step = a - Matrix4::identity();
        let w = p_new - a * p_old * a.transpose();
        let cross = g * step * p_xc.transpose();
        self.errors.p = self.errors.p
            + cross
            + cross.transpose()
            + g * (step * p_old * step.transpose() + w) * g.transpose();
        self.errors.symmetrise();
        let p_xc_new = p_xc * a.transpose() + g * (step * p_old * a.transpose() + w);
        self.p_xp
            .fixed_view_mut::<STATES, CALIBRATION>(0, 0)
            .copy_from(&p_xc_new);
        self.p_pp
            .fixed_view_mut::<CALIBRATION, CALIBRATION>(0, 0)
            .copy_from(p_new);
    }
}

/// A = diag(min(1, P_new,k / P_old,k)): the regression of the new
/// calibration's error on the old one's, Cov(p_new, p_old) = A·P_old.
fn nested_estimate_gain(p_old: &Matrix4<f64>, p_new: &Matrix4<f64>) -> Matrix4<f64> {
    Matrix4::from_fn(|i, j| {
        if i != j || p_old[(i, i)] <= 0.0 {
            0.0
        } else {
            (p_new[(i, i)] / p_old[(i, i)]).min(1.0)
        }
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::estimator::mekf::noise_floor::paper_sensor_noise;
    use crate::estimator::mekf::propagation::BiasProcess;
    use crate::units::ARCSEC;
    use approx::assert_relative_eq;

    fn quiet() -> MekfNoise {
        MekfNoise {
            single_axis: crate::estimator::attitude::observer_gains::SingleAxisNoise {
                rate_random_walk: 0.0,
                angle_random_walk: 0.0,
                ..paper_sensor_noise()
            },
            bias_acceleration_random_walk: 0.0,
            bias_process: BiasProcess::RandomWalk,
        }
    }

    /// Without updates and noise, a constant p turns into the attitude error
    /// M·(angle A turned): the per-axis variance of
    /// [`TurnErrorModel::variance_per_axis`], except that the body-frame
    /// error rotates with the body during the turn: the misalignment part
    /// δΔ × ω, perpendicular to ω, integrates to a chord, not an arc, i.e.
    /// its variance is that of A times (sin(θ/2)/(θ/2))² (isotropic δΔ keeps
    /// it isotropic in the plane, so the per-axis split is the model's).
    #[test]
    fn a_turn_without_updates_gives_the_turn_error_models_variance() {
        let (scale, misalignment) = (0.0058, 60.0 * ARCSEC);
        let model = TurnErrorModel::isotropic(scale, misalignment);
        let mut cov = ConsiderCovariance::new(
            MekfCovariance::new(0.0, 0.0),
            &parameter_covariance(&model),
            0.0,
        );
        let omega = Vector3::new(0.3, -0.5, 0.8).normalize() * 2f64.to_radians();
        let dt = 1.0 / 16.0;
        for _ in 0..320 {
            cov.propagate(&omega, dt, &quiet(), false);
        }
        let turned = omega * 320.0 * dt;
        let half = 0.5 * turned.norm();
        let chord = (half.sin() / half).powi(2);
        let expected = TurnErrorModel::isotropic(scale, 0.0).variance_per_axis(&turned)
            + TurnErrorModel::isotropic(0.0, misalignment).variance_per_axis(&turned) * chord;
        let found = cov.errors.p.fixed_view::<3, 3>(0, 0).diagonal();
        assert_relative_eq!(found, expected, max_relative = 1e-9);
    }

    /// The mechanism behind the frequent-acceptance bias NEES (2.60 against
    /// [2.61, 3.41], row 1d of `scripts/floor-gap`): accepting again the
    /// calibration in use (the filter learnt nothing since) must leave the
    /// error covariance as it is. Taking the new calibration as independent
    /// of the old charged G(P_old + P_new)Gᵀ against the cross terms and
    /// dropped δθ's correlation with p, so every acceptance moved the σ.
    #[test]
    fn accepting_the_calibration_in_use_again_changes_nothing() {
        let model = TurnErrorModel {
            scale_sigma: 1e-3,
            misalignment_sigma: Vector3::new(20.0, 40.0, 30.0) * ARCSEC,
        };
        let p_cal = parameter_covariance(&model);
        let mut cov = ConsiderCovariance::new(
            MekfCovariance::with_bias_rate(1e-6, 1e-7, 1e-9).with_bias_centre(1e-7),
            &p_cal,
            0.0,
        );
        let mut gain = SMatrix::<f64, STATES, 3>::zeros();
        gain.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * 0.3));
        gain.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(Matrix3::identity() * -0.02));
        let noise = MekfNoise {
            bias_process: BiasProcess::OrbitHarmonic {
                angular_frequency: std::f64::consts::TAU / 60.0,
            },
            ..quiet()
        };
        let omega = Vector3::new(0.6, -0.2, 0.3) * 0.01;
        for k in 0..40 {
            cov.propagate(&(omega * (1.0 + 0.1 * k as f64)), 0.25, &noise, false);
            if k % 4 == 3 {
                cov.update_with_gain(&gain, &(Matrix3::identity() * 1e-12));
            }
        }
        let before = cov;
        cov.replace_calibration(&p_cal, &omega);
        assert_relative_eq!(cov.errors.p, before.errors.p, max_relative = 1e-12);
        assert_relative_eq!(cov.p_xp, before.p_xp, max_relative = 1e-12);
    }

    /// Monte Carlo over p: sampled constant parameters, the error state
    /// propagated and updated with a fixed gain (no sensor noise), against
    /// the consider covariance, including a calibration replaced mid-way and
    /// then five times more, a second apart, each the calibration filter's
    /// next estimate (error correlated with the last one's, module docs).
    /// The sampled ramp drives the truth through Φ's own bias-rate column
    /// (δα = −ρ held, never updated), not through Γ.
    #[test]
    fn matches_the_sampled_errors_of_constant_parameters() {
        check_sampled_against_consider(None);
    }

    /// The same with the orbit-harmonic model (an oscillation of 60 s, so
    /// that it turns within the run; sampled oscillation and bias rate, no
    /// ramp): the centre shifts with the bias at the new calibration, and
    /// the bias-rate and centre variances match too.
    #[test]
    fn matches_the_sampled_errors_with_the_orbit_harmonic_model() {
        check_sampled_against_consider(Some(std::f64::consts::TAU / 60.0));
    }

    /// `harmonic`: Ω of the orbit-harmonic model, None for the random walk.
    fn check_sampled_against_consider(harmonic: Option<f64>) {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let model = TurnErrorModel {
            scale_sigma: 1e-3,
            misalignment_sigma: Vector3::new(20.0, 40.0, 30.0) * ARCSEC,
        };
        let p_pp = parameter_covariance(&model);
        let steps = 200;
        // The calibrations in use: the prior, then the first accepted one
        // (1 % of its variance) at half-way, then one 1.05x better every
        // second (4 steps) five times, as with row 1d's acceptance.
        let replaced = |j: usize| match j {
            0 => p_pp,
            j => p_pp * 0.01 / 1.05f64.powi(2 * (j as i32 - 1)),
        };
        let replacement = |k: usize| {
            (k >= steps / 2 && (k - steps / 2).is_multiple_of(4) && (k - steps / 2) / 4 < 6)
                .then(|| (k - steps / 2) / 4)
        };
        let (oscillation_sigma, bias_rate_sigma) = (0.05 * ARCSEC, 2e-3 * ARCSEC);
        let (process, ramp_sigma, prior) = match harmonic {
            None => (
                BiasProcess::RandomWalk,
                1e-3 * ARCSEC,
                MekfCovariance::new(0.0, 0.0),
            ),
            Some(w0) => (
                BiasProcess::OrbitHarmonic {
                    angular_frequency: w0,
                },
                0.0,
                MekfCovariance::with_bias_rate(0.0, 0.0, bias_rate_sigma)
                    .with_bias_centre(oscillation_sigma),
            ),
        };
        let noise = MekfNoise {
            bias_process: process,
            ..quiet()
        };
        let mut gain = SMatrix::<f64, STATES, 3>::zeros();
        gain.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * 0.3));
        gain.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(Matrix3::identity() * -0.02));
        if harmonic.is_some() {
            gain.fixed_view_mut::<3, 3>(6, 0)
                .copy_from(&(Matrix3::identity() * -1e-3));
            gain.fixed_view_mut::<3, 3>(CENTRE, 0)
                .copy_from(&(Matrix3::identity() * -0.01));
        }
        let r = Matrix3::zeros();
        let rate = |k: usize| {
            Vector3::new(0.6, (k as f64 * 0.01).sin(), 0.3 * (k as f64 * 0.02).cos()) * 0.01
        };
        let dt = 0.25;
        let mut cov = ConsiderCovariance::new(prior, &p_pp, ramp_sigma);
        let trials = 4000;
        let mut sum = StateMatrix::zeros();
        let normal = crate::estimator::mekf::test_noise::gaussian;
        for trial in 0..=trials {
            let mut p = nalgebra::Vector4::from_fn(|i, _| normal(&mut rng) * p_pp[(i, i)].sqrt());
            let mut x = nalgebra::SVector::<f64, STATES>::zeros();
            for i in 6..9 {
                x[i] = match harmonic {
                    None => -normal(&mut rng) * ramp_sigma,
                    Some(_) => normal(&mut rng) * bias_rate_sigma,
                };
            }
            if harmonic.is_some() {
                // δβ = 0 at the start: the centre's error is −δs.
                for i in CENTRE..STATES {
                    x[i] = normal(&mut rng) * oscillation_sigma;
                }
            }
            for k in 0..steps {
                let omega = rate(k);
                let phi = model_transition(&omega, dt, &process);
                let j1: Matrix3<f64> = -phi.fixed_view::<3, 3>(0, 3).into_owned();
                let drive = j1 * rate_jacobian(&omega) * p;
                x = phi * x;
                for i in 0..3 {
                    x[i] += drive[i];
                }
                if trial == 0 {
                    cov.propagate(&omega, dt, &noise, false);
                }
                if k % 4 == 3 {
                    let y = x.fixed_rows::<3>(0).into_owned();
                    x -= gain * y;
                    if trial == 0 {
                        cov.update_with_gain(&gain, &r);
                    }
                }
                if let Some(j) = replacement(k) {
                    // The calibration filter's next estimate: its error
                    // regressed on the last one's, p_next = A·p + w.
                    let (before, after) = (replaced(j), replaced(j + 1));
                    let p_next = nalgebra::Vector4::from_fn(|i, _| {
                        let a = after[(i, i)] / before[(i, i)];
                        a * p[i]
                            + normal(&mut rng) * (after[(i, i)] - a * a * before[(i, i)]).sqrt()
                    });
                    let jacobian = rate_jacobian(&omega);
                    let shift = jacobian * (p_next - p);
                    for i in 0..3 {
                        x[i + 3] += shift[i];
                        if harmonic.is_some() {
                            x[i + CENTRE] += shift[i];
                        }
                    }
                    p = p_next;
                    if trial == 0 {
                        cov.replace_calibration(&after, &omega);
                    }
                }
            }
            if trial > 0 {
                sum += x * x.transpose();
            }
        }
        let sampled = sum / trials as f64;
        let checked = if harmonic.is_some() { STATES } else { 6 };
        for i in 0..checked {
            let (found, expected) = (sampled[(i, i)], cov.errors.p[(i, i)]);
            // Sampling error of a variance from 4000 draws: √(2/4000) ≈ 2.2 %;
            // 0.08 is ≈ 3.6σ, so that none of the states fails by chance.
            assert!(
                (found / expected - 1.0).abs() < 0.08,
                "state {i}: sampled {found:.3e}, consider {expected:.3e}"
            );
        }
    }
}
