//! The multiplicative extended Kalman filter (MEKF) for attitude and gyro
//! bias (Lefferts, Markley & Shuster 1982; Markley & Crassidis 2014, ch. 6),
//! selectable instead of the paper's Luenberger observer with
//! `[estimator] kind = "mekf"`.
//!
//! The MEKF does not integrate the attitude itself: the estimator's own
//! pipeline (two-pass filter → compensation → ODE45 of σ̇ = F^σ(σ, ω̂), paper
//! §3) propagates the reference attitude Λ̂ and the compensation carries the
//! bias estimate b̂. The filter carries the covariance of the error state
//! x = (δθ, δβ, δα, δβ_c) in the body frame B:
//!
//! - δθ: the small rotation vector with Λ̂ = Λ ∘ exp(δθ/2), estimate minus
//!   truth (the sign of the single-axis model in
//!   [`crate::estimator::attitude::observer_gains`]);
//! - δβ: the error of the body-rate bias the compensation removes, so that the
//!   compensated rate is ω̂ = ω − δβ + η_v;
//! - δα: the error of the bias rate (zero without a bias-rate state: the
//!   6-state filter);
//! - δβ_c: the error of the centre the orbit-harmonic bias model oscillates
//!   about (`mekf.bias_model = "orbit_harmonic"`; zero with the default
//!   random walk: the 9-state filter).
//!
//! Files, one concept each:
//! - [`error_covariance`]: P, its construction, resets and σ per axis;
//! - [`consider_covariance`]: the error covariance of the filter as it runs
//!   (its σ out), with the calibration's residual error as consider
//!   parameters;
//! - [`filter`]: the calls the estimator state machine makes;
//! - [`propagation`]: P ← ΦPΦᵀ + Q over one main interval T_o with the
//!   compensated rate;
//! - [`measurement_update`]: innovation, χ² gate (3 dof) and Joseph-form update
//!   at a star-tracker measurement's time of validity;
//! - [`noise_floor`]: the steady-state σ the configured sensors allow
//!   (Farrenkopf's closed form).

pub mod consider_covariance;
pub mod error_covariance;
pub mod filter;
pub mod measurement_update;
pub mod noise_floor;
pub mod propagation;
#[cfg(test)]
mod test_noise;

pub use consider_covariance::ConsiderCovariance;
pub use error_covariance::MekfCovariance;
pub use filter::Mekf;
pub use measurement_update::{InnovationGate, MekfRejection, MekfUpdate};
pub use noise_floor::NoiseFloor;
