//! Alignment and scale-factor calibration. Two methods
//! (`[estimator.calibration] method`):
//!
//! - `"filter"` (default): [`augmented_filter`] — an MEKF whose state is
//!   augmented with the calibration (Pittelkau 2001), bias estimated jointly,
//!   so no inertial hold is needed; the model is the paper's Δ, m or the full
//!   9-parameter matrix ([`gyro_model`]); when an estimate is taken into use
//!   is decided by [`filter_acceptance`] (observability, then precision or
//!   χ² of the difference). [`filter_input`] orders its inputs in time;
//!   [`head_alignment`] is its star-tracker model: every head with its
//!   mounting and anisotropic noise, and the mounting error of each head
//!   after the first, estimated with the calibration.
//! - `"quest"`: the paper's off-line method, described below.
//!
//! Off-line alignment and scale-factor calibration, paper §4: "comparing the
//! angular rate vector values, which are recovered autonomously from the IMU
//! signals (vectors ω̂^g) and from the AS correction signals (vectors ω̂^a) at
//! the same time moments", unit vectors of both to QUEST → Ŝ^Δ, and
//! m_l from the moduli → least squares → m̂.
//!
//! # Model and directions
//! The IMU model is ω_m^g = (1 + m)S^Δ(ω + b^g) (paper eq. 1), ω in B = S = A.
//! With the bias removed, ω̂^g = (1 + m)S^Δ ω̂^a: S^Δ maps A components to G
//! components. In Wahba's problem the G unit vectors are the "body"
//! observations and the A unit vectors the "reference", so QUEST's attitude
//! matrix is S^Δ itself. We return it as `q_g_to_a` (project convention:
//! `q_g_to_a.transform_vector(&v_a) = v_g`, rotation matrix S^Δ) and the
//! misalignment Δ as its rotation vector, S^Δ = exp([Δ×]) ≈ I + [Δ×], the
//! vector of `Calibration::misalignment`. The compensation of the core,
//! î = (1 − m̂)(Ŝ^Δ)ᵀ(ĩ − b̂τ), then takes G back to A.
//!
//! # Scale factor: sign of m_l
//! The paper writes m_l = 1 − ω̂^g_l/ω̂^a_l. Under its own model
//! ω̂^g/ω̂^a = 1 + m, so that expression equals −m: read literally it would
//! estimate −m. We keep the paper's set-and-least-squares procedure with the
//! ratio the model implies, m_l = ω̂^g_l/ω̂^a_l − 1 (exactly m for exact data,
//! no small-m approximation). Note that the paper's compensation factor
//! (1 − m̂) undoes (1 + m) only to first order: (1 − m)(1 + m) = 1 − m², a
//! residual 2.5e-5 (0.0025 %) for m = 0.005 — as large as our scale target;
//! [`CalibrationEstimate::compensation_scale`] gives the exact 1/(1 + m̂).
//!
//! # Where the rate pairs come from (design decision)
//! The paper forms the pairs at the output period T_p. But the AS gives
//! attitudes at 1 Hz with σ_a = 0.33″ per axis: a rate differenced over 1 s
//! has √2·σ_a ≈ 0.47″/s noise on rates of 200–3600″/s, i.e. 1.3e-4…2.6e-3 rad
//! of direction noise per pair, and T_p samples in between carry no new AS
//! information. We therefore recover both rates over a longer baseline
//! [t₁, t₂] of N seconds (default 10 s) between two AS measurements:
//! - ω̂^a = rotvec(Λ̃_a(t₁) ∘ Λ_a(t₂))/(t₂ − t₁) from the AS quaternions (in A);
//! - ω̂^g = rotvec(Λ̃_g(t₁) ∘ Λ_g(t₂))/(t₂ − t₁), Λ_g the integral of the
//!   bias-compensated IMU increments in G, interpolated to the AS times of
//!   validity.
//!
//! These are still rate pairs of the IMU and the AS at the same moments (the
//! mean rate over the same interval, time of validity at its middle), and for
//! a constant-axis rotation S^Δ maps one exactly onto the other (for m = 0
//! for any motion, since Λ_g is then Λ_a seen through S^Δ). Expected
//! precision per pair: σ_dir = σ_m = √2σ_a/(|ω|N), e.g. 2.6e-5 rad (5.3″,
//! 0.0026 %) at 0.5°/s over 10 s, against 2.6e-4 rad for 1-s differences.
//! Consecutive baselines share their end points, so along one constant-rate
//! leg of L seconds the pairs telescope to one end-to-end measurement,
//! √2σ_a/(|ω|L); K legs in varied directions give σ_m ≈ √2σ_a/(|ω|L√K) and
//! σ_Δ ≈ √(3/2)·σ_m per axis. For the paper-like calibration phase (≈ 600 s at
//! 0.5°/s, 10 legs of 60 s) that is ≈ 1.4e-6 (0.00014 %) and ≈ 0.35″, far
//! inside the 0.025 % / 3″ of the paper and the 0.002 % needed for 60°
//! inertial maneuvers (tests below measure it). A baseline is restarted when
//! the rate direction turns by more than `max_direction_change` inside it
//! (the pair would then mix directions; with m ≠ 0 the non-commutative
//! part scales as (1 + m)², not 1 + m), or when an AS or IMU gap occurs.
//!
//! # What limits it: the bias
//! A bias error δb in the compensated increments enters ω̂^g directly: it
//! tilts the pair direction by |δb_⊥|/|ω| and changes m_l by δb_∥/|ω|.
//! 0.02″/s at 0.5°/s is 1.1e-5 rad (2.3″) and 0.0011 %. Varied directions
//! average a constant δb out, but an observer whose bias estimate follows
//! the rate-proportional error (m + [Δ×])ω during a scanning leg (it cannot
//! tell it from bias on one leg) returns exactly the pairs that show no
//! error. The caller must therefore compensate the calibration increments
//! with a bias that does not adapt during the legs (e.g. the 20-s forecast
//! frozen at the start of the calibration phase from a quiet, low-rate
//! interval), not with the running observer estimate.
//!
//! # Bounded memory
//! The accumulator keeps sufficient statistics only: the QUEST attitude
//! profile (B = Σ w ê^g ê^aᵀ and the scatter Σ w ê^a ê^aᵀ) and Σw, Σw m_l,
//! Σw m_l². Weights w_l = (|ω̂^a_l|·N_l)² ∝ 1/σ_l² (rotation angle over the
//! baseline, squared). The pair builder keeps a fixed ring of IMU attitudes
//! (to interpolate at AS times of validity that arrive late) and one pending
//! AS measurement (for those that arrive early). Nothing grows.
//!
//! ```
//! use ads_gateway::estimator::calibration::{CalibrationAccumulator, CalibrationThresholds, RatePair};
//! use nalgebra::{UnitQuaternion, Vector3};
//!
//! let arcsec = std::f64::consts::PI / 648_000.0;
//! let q_g_to_a = UnitQuaternion::from_scaled_axis(Vector3::new(20.0, -25.0, 30.0) * arcsec);
//! let m = 0.005;
//! let mut accumulator = CalibrationAccumulator::new(CalibrationThresholds::default()).unwrap();
//! for k in 0..30 {
//!     let direction = Vector3::new((k as f64).cos(), (k as f64 * 0.7).sin(), ((k % 3) as f64) - 1.0);
//!     let omega_a = direction.normalize() * 0.5f64.to_radians();
//!     let omega_g = q_g_to_a.transform_vector(&omega_a) * (1.0 + m);
//!     accumulator.add(&RatePair { tov: 10.0 * k as f64, omega_g, omega_a, duration: 10.0 }).unwrap();
//! }
//! let estimate = accumulator.solve().unwrap();
//! assert!((estimate.scale_error - m).abs() < 1e-12);
//! assert!((estimate.misalignment - q_g_to_a.scaled_axis()).norm() < 1e-12);
//! ```

pub mod acceptance;
pub mod accumulator;
pub mod augmented_filter;
pub mod decomposition_sigma;
pub mod filter_acceptance;
pub mod filter_input;
pub mod gyro_model;
pub mod head_alignment;
pub mod pair_builder;
pub mod quest;
#[cfg(test)]
mod tests;

pub use acceptance::{
    CalibrationEstimate, CalibrationRejection, CalibrationThresholds, CalibrationThresholdsError,
};
pub use accumulator::{CalibrationAccumulator, PairRejection, PairRejectionCounts};
pub use pair_builder::{
    PairBuilderConfig, PairBuilderConfigError, PairBuilderCounts, RatePair, RatePairBuilder,
};
