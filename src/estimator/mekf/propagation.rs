//! Covariance propagation of the MEKF over one main interval T_o (Markley &
//! Crassidis 2014, §6.2.4; Lefferts, Markley & Shuster 1982), with a
//! bias-rate state α added to the attitude error δθ and bias error δβ:
//!
//! δθ̇ = −[ω̂×]δθ − δβ − η_v,  δβ̇ = δα − η_u,  δα̇ = −η_a.
//!
//! Why a bias rate: a two-state filter follows a bias *ramp* r only with a
//! steady attitude lag r·Δt/|K_β| (K_β ≈ −3e-4 /s for the paper's sensors), so
//! the scenario's slow thermal bias sinusoid (0.05″/s over one orbit, ramps of
//! 5e-5″/s²) alone costs ≈ 0.17″, and so does the apparent bias of a residual
//! scale/misalignment error while the rate vector turns; with α in the state
//! the lag is that of the bias *acceleration*, which is negligible.
//!
//! ω̂ is the compensated body rate, held at its mean over the interval (the
//! increment of the compensated spline divided by T_o: the rotation per T_o is
//! at most 0.3° at 5 deg/s, so its variation within the interval changes Φ by
//! a second-order amount). With W = [ω̂×], w = |ω̂|, θ = wΔt:
//!
//! Φ_θθ = exp(−WΔt) = I − W sin θ/w + W²(1 − cos θ)/w²,
//! Φ_θβ = −J₁, J₁ = ∫₀^Δt exp(−Wu) du = IΔt − W(1 − cos θ)/w² + W²(θ − sin θ)/w³,
//! Φ_θα = −J₂, J₂ = ∫₀^Δt exp(−Wu)(Δt − u) du
//!      = IΔt²/2 − W(θ − sin θ)/w³ + W²(cos θ − 1 + θ²/2)/w⁴,
//! Φ_ββ = Φ_αα = I, Φ_βα = IΔt, the rest 0,
//!
//! and the discrete process noise per axis (exact at ω̂ = 0; isotropic, so the
//! rotation within the interval leaves it unchanged to first order):
//! Q_θθ = σ_v²Δt + σ_u²Δt³/3 + σ_a²Δt⁵/20, Q_θβ = −σ_u²Δt²/2 − σ_a²Δt⁴/8,
//! Q_θα = −σ_a²Δt³/6, Q_ββ = σ_u²Δt + σ_a²Δt³/3, Q_βα = σ_a²Δt²/2, Q_αα = σ_a²Δt.
//! At ω̂ = 0 and σ_a = 0 the filter is three copies of the single-axis one of
//! [`SingleAxisNoise::process_noise`], which is what lets its steady state be
//! checked against Farrenkopf's.

use crate::estimator::attitude::observer_gains::SingleAxisNoise;
use crate::estimator::mekf::error_covariance::{Matrix9, MekfCovariance};
use nalgebra::{Matrix3, Vector3};

/// Below this rotation per step the series of the closed forms is used
/// (their cancellation error would exceed the neglected terms).
const SMALL_ROTATION: f64 = 1e-3;

/// The noises the MEKF is tuned to: the single-axis ones plus the bias
/// acceleration random walk σ_a (rad/s^(5/2)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MekfNoise {
    /// σ_n, σ_v, σ_u as in the single-axis model.
    pub single_axis: SingleAxisNoise,
    /// σ_a (rad/s^(5/2)).
    pub bias_acceleration_random_walk: f64,
}

/// Coefficients (of I, W, W²) of exp(−WΔt), J₁ and J₂.
struct Coefficients {
    exp: [f64; 3],
    j1: [f64; 3],
    j2: [f64; 3],
}

fn coefficients(w: f64, dt: f64) -> Coefficients {
    let theta = w * dt;
    let (dt2, dt3, dt4, dt5) = (dt * dt, dt.powi(3), dt.powi(4), dt.powi(5));
    if theta < SMALL_ROTATION {
        // Series to the first neglected power of θ² (relative 1e-12 here).
        let w2 = w * w;
        return Coefficients {
            exp: [
                1.0,
                dt * (1.0 - theta * theta / 6.0),
                dt2 / 2.0 * (1.0 - theta * theta / 12.0),
            ],
            j1: [
                dt,
                dt2 / 2.0 * (1.0 - theta * theta / 12.0),
                dt3 / 6.0 - w2 * dt5 / 120.0,
            ],
            j2: [
                dt2 / 2.0,
                dt3 / 6.0 - w2 * dt5 / 120.0,
                dt4 / 24.0 - w2 * dt.powi(6) / 720.0,
            ],
        };
    }
    let s = theta.sin();
    // 1 − cos θ as 2 sin²(θ/2): no cancellation at small θ.
    let one_minus_cos = 2.0 * (0.5 * theta).sin().powi(2);
    let (w2, w3, w4) = (w * w, w.powi(3), w.powi(4));
    Coefficients {
        exp: [1.0, s / w, one_minus_cos / w2],
        j1: [dt, one_minus_cos / w2, (theta - s) / w3],
        j2: [
            dt2 / 2.0,
            (theta - s) / w3,
            (theta * theta / 2.0 - one_minus_cos) / w4,
        ],
    }
}

fn series_matrix(c: &[f64; 3], w_cross: &Matrix3<f64>, w2: &Matrix3<f64>) -> Matrix3<f64> {
    Matrix3::identity() * c[0] - w_cross * c[1] + w2 * c[2]
}

/// The error-state transition Φ over `dt` at a constant body rate.
pub fn transition(omega_body: &Vector3<f64>, dt: f64) -> Matrix9 {
    let w_cross = omega_body.cross_matrix();
    let w2 = w_cross * w_cross;
    let c = coefficients(omega_body.norm(), dt);
    let mut phi = Matrix9::identity();
    phi.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&series_matrix(&c.exp, &w_cross, &w2));
    phi.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&-series_matrix(&c.j1, &w_cross, &w2));
    phi.fixed_view_mut::<3, 3>(0, 6)
        .copy_from(&-series_matrix(&c.j2, &w_cross, &w2));
    phi.fixed_view_mut::<3, 3>(3, 6)
        .copy_from(&(Matrix3::identity() * dt));
    phi
}

/// The discrete process noise over `dt`, per axis as in the module docs.
pub fn process_noise(noise: &MekfNoise, dt: f64) -> Matrix9 {
    let q = noise.single_axis.process_noise(dt);
    let sa2 = noise.bias_acceleration_random_walk.powi(2);
    let per_axis = [
        [
            q[(0, 0)] + sa2 * dt.powi(5) / 20.0,
            q[(0, 1)] - sa2 * dt.powi(4) / 8.0,
            -sa2 * dt.powi(3) / 6.0,
        ],
        [
            q[(1, 0)] - sa2 * dt.powi(4) / 8.0,
            q[(1, 1)] + sa2 * dt.powi(3) / 3.0,
            sa2 * dt * dt / 2.0,
        ],
        [-sa2 * dt.powi(3) / 6.0, sa2 * dt * dt / 2.0, sa2 * dt],
    ];
    let mut q9 = Matrix9::zeros();
    for k in 0..3 {
        for (i, row) in per_axis.iter().enumerate() {
            for (j, value) in row.iter().enumerate() {
                q9[(3 * i + k, 3 * j + k)] = *value;
            }
        }
    }
    q9
}

impl MekfCovariance {
    /// P ← ΦPΦᵀ + Q over `dt` at the mean compensated rate.
    pub fn propagate(&mut self, omega_body: &Vector3<f64>, dt: f64, noise: &MekfNoise) {
        let phi = transition(omega_body, dt);
        self.p = phi * self.p * phi.transpose() + process_noise(noise, dt);
        self.symmetrise();
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::estimator::attitude::rotation::{
        quaternion_from_rotation_vector, rotation_vector_from_quaternion,
    };
    use crate::units::ARCSEC;
    use approx::assert_relative_eq;
    use nalgebra::{SMatrix, SVector};

    /// The continuous error dynamics A = [[−W, −I, 0], [0, 0, I], [0, 0, 0]].
    fn dynamics(omega: &Vector3<f64>) -> Matrix9 {
        let mut a = Matrix9::zeros();
        a.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&-omega.cross_matrix());
        a.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&-Matrix3::identity());
        a.fixed_view_mut::<3, 3>(3, 6)
            .copy_from(&Matrix3::identity());
        a
    }

    /// Φ against the truth it linearises: propagate the estimate with the
    /// compensated rate ω − δβ and the truth with ω, from Λ̂ = Λ ∘ exp(δθ₀),
    /// and compare the final body-frame error with Φ·x₀ (δα = 0 here; the
    /// bias-rate column is pinned by the matrix exponential below).
    #[test]
    fn transition_matches_the_nonlinear_error_propagation() {
        let omega = Vector3::new(0.05, -0.03, 0.08); // rad/s, ≈ 5.6 deg/s
        let dt = 1.0 / 16.0;
        let dtheta0 = Vector3::new(2.0, -1.0, 3.0) * ARCSEC;
        let dbeta = Vector3::new(0.5, 0.2, -0.4) * ARCSEC;
        let q_true0 = quaternion_from_rotation_vector(&Vector3::new(0.3, 0.2, -0.1));
        let q_est0 = q_true0 * quaternion_from_rotation_vector(&dtheta0);
        let q_true = q_true0 * quaternion_from_rotation_vector(&(omega * dt));
        let q_est = q_est0 * quaternion_from_rotation_vector(&((omega - dbeta) * dt));
        let error = rotation_vector_from_quaternion(&(q_true.inverse() * q_est));
        let phi = transition(&omega, dt);
        let mut x0 = SVector::<f64, 9>::zeros();
        x0.fixed_rows_mut::<3>(0).copy_from(&dtheta0);
        x0.fixed_rows_mut::<3>(3).copy_from(&dbeta);
        let predicted = (phi * x0).fixed_rows::<3>(0).into_owned();
        // Neglected: the second-order term ½ δθ × δβΔt of composing the
        // rotations, ≈ ½·1.8e-5·2.1e-7 ≈ 2e-12 rad here (found: 1.8e-12).
        let residual = (error - predicted).norm();
        println!("linearisation residual {residual:.2e} rad");
        assert!(residual < 4e-12, "{error} vs {predicted}");
    }

    /// Φ = exp(AΔt), on both sides of the switch to the series and at the
    /// largest rates.
    #[test]
    fn transition_is_the_matrix_exponential_of_the_error_dynamics() {
        let dt = 1.0 / 16.0;
        let axis = Vector3::new(0.6, -0.8, 0.0);
        for rate in [
            0.0,
            0.5 * SMALL_ROTATION / dt,
            0.999 * SMALL_ROTATION / dt,
            1.001 * SMALL_ROTATION / dt,
            1f64.to_radians(),
            5f64.to_radians(),
        ] {
            let omega = axis * rate;
            let reference = (dynamics(&omega) * dt).exp();
            let phi = transition(&omega, dt);
            let error = (phi - reference).norm();
            // Rounding of the closed forms near the switch: ≈ 1e-16.
            assert!(error < 1e-14, "rate {rate}: {error}");
        }
        assert_relative_eq!(transition(&Vector3::zeros(), dt)[(0, 3)], -dt);
    }

    /// Q = ∫₀^Δt Φ(s) G Q_c Gᵀ Φ(s)ᵀ ds at rest, by Van Loan's method.
    #[test]
    fn process_noise_is_the_integral_of_the_continuous_noise() {
        let noise = MekfNoise {
            single_axis: SingleAxisNoise {
                star_tracker_sigma: 0.33 * ARCSEC,
                angle_random_walk: 0.3,
                rate_random_walk: 0.2,
            },
            bias_acceleration_random_walk: 0.1,
        };
        let dt = 0.7;
        let a = dynamics(&Vector3::zeros());
        let mut qc = Matrix9::zeros();
        for k in 0..3 {
            qc[(k, k)] = 0.3f64.powi(2);
            qc[(k + 3, k + 3)] = 0.2f64.powi(2);
            qc[(k + 6, k + 6)] = 0.1f64.powi(2);
        }
        let mut van_loan = SMatrix::<f64, 18, 18>::zeros();
        van_loan.fixed_view_mut::<9, 9>(0, 0).copy_from(&-a);
        van_loan.fixed_view_mut::<9, 9>(0, 9).copy_from(&qc);
        van_loan
            .fixed_view_mut::<9, 9>(9, 9)
            .copy_from(&a.transpose());
        let e = (van_loan * dt).exp();
        let phi = e.fixed_view::<9, 9>(9, 9).transpose();
        let reference = phi * e.fixed_view::<9, 9>(0, 9);
        let q = process_noise(&noise, dt);
        assert!((q - reference).norm() < 1e-13, "{}", (q - reference).norm());
    }

    #[test]
    fn splitting_the_interval_gives_the_same_transition() {
        let omega = Vector3::new(0.01, 0.02, -0.015);
        let whole = transition(&omega, 1.0);
        let half = transition(&omega, 0.5);
        assert!((whole - half * half).norm() < 1e-14);
    }
}
