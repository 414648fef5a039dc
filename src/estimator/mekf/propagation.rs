//! Covariance propagation of the MEKF over one main interval T_o (Markley &
//! Crassidis 2014, §6.2.4; Lefferts, Markley & Shuster 1982), with a
//! bias-rate state α added to the attitude error δθ and bias error δβ, and,
//! with the orbit-harmonic bias model, the centre β_c the bias oscillates
//! about. The random-walk model (`mekf.bias_model = "random_walk"`):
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
//! The orbit-harmonic model (`"orbit_harmonic"`): a thermal bias that repeats
//! once per orbit, b = β_c + s with s̈ = −Ω²s (Ω = 2π/orbit period), the
//! centre moved by the gyro's bias random walk:
//!
//! δβ̇ = δα − η_u,  δα̇ = −Ω²(δβ − δβ_c) − η_a,  δβ̇_c = −η_u,
//!
//! i.e. the bias-rate state follows a harmonic oscillator about an unknown
//! centre instead of a random walk (at Ω = 0 the (δθ, δβ, δα) part is the
//! random-walk model's and δβ_c is unobservable). With δs = δβ − δβ_c,
//! exactly, C = cos ΩΔt, S = sin ΩΔt:
//!
//! Φ_ββ = Φ_αα = C, Φ_βα = S/Ω, Φ_βc = 1 − C, Φ_αβ = −ΩS, Φ_αc = ΩS, Φ_cc = I;
//!
//! the attitude rows add to the random-walk ones the leading Ω² terms at
//! ω̂ = 0 (δβ(u) = δβ + uδα − Ω²u²/2·(δβ − δβ_c) − Ω²u³/6·δα + …):
//! Φ_θβ += Ω²Δt³/6, Φ_θc = −Ω²Δt³/6, Φ_θα += Ω²Δt⁴/24 (per axis, times I),
//! neglecting (ΩΔt)² times the rotation per step wΔt (≈ 1e-13 at 5 deg/s,
//! Ω = 2π/5926 s, Δt = 1/16 s) and (ΩΔt)⁴. The process noise is the
//! random-walk model's with η_u driving β_c as it drives β, so the
//! oscillation δs is driven by η_a alone: Q_θc = −σ_u²Δt²/2, Q_βc = Q_cc =
//! σ_u²Δt (its Ω terms are (ΩΔt)² ≈ 4e-9 of these, neglected).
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
use crate::estimator::mekf::error_covariance::{MekfCovariance, StateMatrix, CENTRE};
use nalgebra::{Matrix3, Vector3};

/// Below this rotation per step the series of the closed forms is used
/// (their cancellation error would exceed the neglected terms).
const SMALL_ROTATION: f64 = 1e-3;

/// What the bias-rate state α follows between measurements (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum BiasProcess {
    /// α̇ = −η_a; no centre state.
    #[default]
    RandomWalk,
    /// α̇ = −Ω²(β − β_c) − η_a, β_c moved by η_u.
    OrbitHarmonic {
        /// Ω = 2π / period of the thermal cycle (rad/s).
        angular_frequency: f64,
    },
}

/// The process model the MEKF is tuned to: the single-axis noises, the bias
/// acceleration random walk σ_a (rad/s^(5/2)) and the bias model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MekfNoise {
    /// σ_n, σ_v, σ_u as in the single-axis model.
    pub single_axis: SingleAxisNoise,
    /// σ_a (rad/s^(5/2)).
    pub bias_acceleration_random_walk: f64,
    /// What α follows.
    pub bias_process: BiasProcess,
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

/// The error-state transition Φ over `dt` at a constant body rate, with the
/// random-walk bias model.
pub fn transition(omega_body: &Vector3<f64>, dt: f64) -> StateMatrix {
    let w_cross = omega_body.cross_matrix();
    let w2 = w_cross * w_cross;
    let c = coefficients(omega_body.norm(), dt);
    let mut phi = StateMatrix::identity();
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

/// Φ over `dt` for the bias model of `process` (module docs).
pub fn model_transition(omega_body: &Vector3<f64>, dt: f64, process: &BiasProcess) -> StateMatrix {
    let mut phi = transition(omega_body, dt);
    let BiasProcess::OrbitHarmonic {
        angular_frequency: w0,
    } = *process
    else {
        return phi;
    };
    let (s, c) = (w0 * dt).sin_cos();
    // S/Ω → Δt as Ω → 0 (Ω = 0 is allowed: the centre then decouples).
    let s_over_w0 = if w0 > 0.0 { s / w0 } else { dt };
    let w02 = w0 * w0;
    let i3 = Matrix3::identity();
    let blocks = [
        (3, 3, c),
        (3, 6, s_over_w0),
        (3, CENTRE, 1.0 - c),
        (6, 3, -w0 * s),
        (6, 6, c),
        (6, CENTRE, w0 * s),
    ];
    for (row, col, value) in blocks {
        phi.fixed_view_mut::<3, 3>(row, col)
            .copy_from(&(i3 * value));
    }
    let attitude_terms = [
        (3, w02 * dt.powi(3) / 6.0),
        (6, w02 * dt.powi(4) / 24.0),
        (CENTRE, -w02 * dt.powi(3) / 6.0),
    ];
    for (col, value) in attitude_terms {
        let block = phi.fixed_view::<3, 3>(0, col).into_owned() + i3 * value;
        phi.fixed_view_mut::<3, 3>(0, col).copy_from(&block);
    }
    phi
}

/// The discrete process noise over `dt`, per axis as in the module docs.
pub fn process_noise(noise: &MekfNoise, dt: f64) -> StateMatrix {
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
    let mut q12 = StateMatrix::zeros();
    for k in 0..3 {
        for (i, row) in per_axis.iter().enumerate() {
            for (j, value) in row.iter().enumerate() {
                q12[(3 * i + k, 3 * j + k)] = *value;
            }
        }
    }
    if let BiasProcess::OrbitHarmonic { .. } = noise.bias_process {
        // η_u moves the centre with the bias (module docs).
        let su2 = noise.single_axis.rate_random_walk.powi(2);
        for k in 0..3 {
            let (c, t, b) = (CENTRE + k, k, 3 + k);
            q12[(c, c)] = su2 * dt;
            q12[(c, b)] = su2 * dt;
            q12[(b, c)] = su2 * dt;
            q12[(c, t)] = -su2 * dt * dt / 2.0;
            q12[(t, c)] = -su2 * dt * dt / 2.0;
        }
    }
    q12
}

impl MekfCovariance {
    /// P ← ΦPΦᵀ + Q over `dt` at the mean compensated rate.
    pub fn propagate(&mut self, omega_body: &Vector3<f64>, dt: f64, noise: &MekfNoise) {
        let phi = model_transition(omega_body, dt, &noise.bias_process);
        self.p = phi * self.p * phi.transpose() + process_noise(noise, dt);
        self.symmetrise();
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;
    use crate::estimator::attitude::rotation::{
        quaternion_from_rotation_vector, rotation_vector_from_quaternion,
    };
    use crate::units::ARCSEC;
    use approx::assert_relative_eq;
    use nalgebra::{SMatrix, SVector};

    /// The continuous error dynamics A = [[−W, −I, 0, 0], [0, 0, I, 0],
    /// [0, −Ω²I, 0, Ω²I], [0, 0, 0, 0]] (Ω = 0: the random-walk model).
    fn harmonic_dynamics(omega: &Vector3<f64>, w0: f64) -> StateMatrix {
        let mut a = dynamics(omega);
        let w02 = Matrix3::identity() * (w0 * w0);
        a.fixed_view_mut::<3, 3>(6, 3).copy_from(&-w02);
        a.fixed_view_mut::<3, 3>(6, CENTRE).copy_from(&w02);
        a
    }

    /// The continuous error dynamics A = [[−W, −I, 0], [0, 0, I], [0, 0, 0]]
    /// (the centre's rows and columns zero).
    fn dynamics(omega: &Vector3<f64>) -> StateMatrix {
        let mut a = StateMatrix::zeros();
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
        let mut x0 = SVector::<f64, 12>::zeros();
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

    fn test_noise(bias_process: BiasProcess) -> MekfNoise {
        MekfNoise {
            single_axis: SingleAxisNoise {
                star_tracker_sigma: 0.33 * ARCSEC,
                angle_random_walk: 0.3,
                rate_random_walk: 0.2,
            },
            bias_acceleration_random_walk: 0.1,
            bias_process,
        }
    }

    /// Q = ∫₀^Δt Φ(s) G Q_c Gᵀ Φ(s)ᵀ ds at rest, by Van Loan's method; for
    /// the harmonic model at Ω = 0 (where its Q is exact), with η_u driving
    /// β and β_c alike.
    #[test]
    fn process_noise_is_the_integral_of_the_continuous_noise() {
        let harmonic = BiasProcess::OrbitHarmonic {
            angular_frequency: 0.0,
        };
        for process in [BiasProcess::RandomWalk, harmonic] {
            let noise = test_noise(process);
            let dt = 0.7;
            let a = dynamics(&Vector3::zeros());
            let mut qc = StateMatrix::zeros();
            for k in 0..3 {
                qc[(k, k)] = 0.3f64.powi(2);
                qc[(k + 3, k + 3)] = 0.2f64.powi(2);
                qc[(k + 6, k + 6)] = 0.1f64.powi(2);
                if process == harmonic {
                    qc[(k + CENTRE, k + CENTRE)] = 0.2f64.powi(2);
                    qc[(k + CENTRE, k + 3)] = 0.2f64.powi(2);
                    qc[(k + 3, k + CENTRE)] = 0.2f64.powi(2);
                }
            }
            let mut van_loan = SMatrix::<f64, 24, 24>::zeros();
            van_loan.fixed_view_mut::<12, 12>(0, 0).copy_from(&-a);
            van_loan.fixed_view_mut::<12, 12>(0, 12).copy_from(&qc);
            van_loan
                .fixed_view_mut::<12, 12>(12, 12)
                .copy_from(&a.transpose());
            let e = (van_loan * dt).exp();
            let phi = e.fixed_view::<12, 12>(12, 12).transpose();
            let reference = phi * e.fixed_view::<12, 12>(0, 12);
            let q = process_noise(&noise, dt);
            assert!((q - reference).norm() < 1e-13, "{}", (q - reference).norm());
        }
    }

    /// At Ω = 0 the harmonic model's (δθ, δβ, δα) propagation is the
    /// random-walk model's, bit for bit, whatever the centre's covariance:
    /// the centre does not feed back.
    #[test]
    fn harmonic_propagation_at_zero_frequency_is_the_random_walk_one() {
        let omega = Vector3::new(0.01, -0.02, 0.015);
        let dt = 1.0 / 16.0;
        let mut random_walk =
            MekfCovariance::with_bias_rate(3.0 * ARCSEC, 0.5 * ARCSEC, 1e-4 * ARCSEC);
        random_walk.p[(0, 4)] = 1e-14;
        random_walk.p[(4, 0)] = 1e-14;
        let mut harmonic = random_walk.with_bias_centre(0.05 * ARCSEC);
        let zero = BiasProcess::OrbitHarmonic {
            angular_frequency: 0.0,
        };
        for _ in 0..160 {
            random_walk.propagate(&omega, dt, &test_noise(BiasProcess::RandomWalk));
            harmonic.propagate(&omega, dt, &test_noise(zero));
        }
        let shared = |c: &MekfCovariance| c.p.fixed_view::<9, 9>(0, 0).into_owned();
        assert_eq!(shared(&harmonic), shared(&random_walk));
        assert_eq!(
            model_transition(&omega, dt, &zero),
            transition(&omega, dt),
            "Φ at Ω = 0"
        );
        // The random-walk model leaves the centre's block at zero (exactly:
        // nothing drives it).
        assert_eq!(random_walk.p.fixed_view::<3, 12>(CENTRE, 0).norm(), 0.0);
    }

    /// The harmonic Φ against exp(AΔt): exact in the bias block, the
    /// attitude rows within the neglected (ΩΔt)²·wΔt and (ΩΔt)⁴ terms.
    #[test]
    fn harmonic_transition_is_the_matrix_exponential_of_its_dynamics() {
        let w0 = std::f64::consts::TAU / 5926.0;
        for (rate, dt) in [
            (0.0, 1.0),
            (0.0, 1.0 / 16.0),
            (5f64.to_radians(), 1.0 / 16.0),
        ] {
            let omega = Vector3::new(0.6, -0.8, 0.0) * rate;
            let process = BiasProcess::OrbitHarmonic {
                angular_frequency: w0,
            };
            let reference = (harmonic_dynamics(&omega, w0) * dt).exp();
            let phi = model_transition(&omega, dt, &process);
            let bias_error =
                (phi.fixed_view::<9, 12>(3, 0) - reference.fixed_view::<9, 12>(3, 0)).norm();
            let attitude_error =
                (phi.fixed_view::<3, 12>(0, 0) - reference.fixed_view::<3, 12>(0, 0)).norm();
            let neglected = (w0 * dt).powi(2) * dt * (rate * dt + (w0 * dt).powi(2));
            println!("rate {rate:.3} rad/s, dt {dt}: bias rows {bias_error:.1e}, attitude rows {attitude_error:.1e} (neglected ≈ {neglected:.1e})");
            assert!(bias_error < 1e-15, "{bias_error}");
            assert!(attitude_error < neglected + 1e-15, "{attitude_error}");
        }
    }

    #[test]
    fn splitting_the_interval_gives_the_same_transition() {
        let omega = Vector3::new(0.01, 0.02, -0.015);
        let whole = transition(&omega, 1.0);
        let half = transition(&omega, 0.5);
        assert!((whole - half * half).norm() < 1e-14);
    }
}
