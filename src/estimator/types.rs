//! Inputs and outputs of the estimator core.
//!
//! Conventions (used throughout the estimator): quaternions are scalar first, Hamilton product;
//! `q_inertial_to_body` (the paper's Λ) turns the inertial basis I into the
//! body basis B, so body coordinates map to inertial ones as
//! `v_inertial = q ⊗ v_body ⊗ q̃` (nalgebra: `q.transform_vector(&v_body)`),
//! and the kinematics read Λ̇ = ½ Λ ∘ ω with ω in B.
//! Times are seconds on the vehicle time base (already unwrapped from the
//! bus's 32-bit microsecond counters). Angles in rad, rates in rad/s.

use crate::estimator::calibration::head_alignment::ALIGNED_HEADS;
use nalgebra::{UnitQuaternion, Vector3};

/// One IMU increment: the integral of the measured rate over one IMU period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Sample sequence number, unwrapped, +1 per IMU period; a jump > 1 is a gap.
    pub seq: u64,
    /// Time of validity: the end of the integration interval (s, vehicle time).
    pub tov: f64,
    /// Quasi-coordinate increment i^ω_m,s in the IMU basis G (rad).
    pub dtheta_g: Vector3<f64>,
    /// IMU-reported health for this sample.
    pub status: ImuStatus,
    /// Axes whose increment did not arrive (one of the sample's two frames
    /// was lost): the core fills them from its latest fit, as it bridges a
    /// whole missing sample. Their values in `dtheta_g` are not used.
    pub missing: MissingAxes,
}

/// Which increment axes of an [`ImuSample`] are missing. The gateway's IMU
/// sends a sample in two frames (x and y in one, z in the other), so a lost
/// frame leaves half a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MissingAxes {
    /// All three axes measured.
    #[default]
    None,
    /// x and y missing (the XY frame was lost).
    Xy,
    /// z missing (the Z frame was lost).
    Z,
}

impl MissingAxes {
    /// Whether axis `i` (0 = x) was measured.
    pub fn is_measured(self, i: usize) -> bool {
        match self {
            MissingAxes::None => true,
            MissingAxes::Xy => i == 2,
            MissingAxes::Z => i != 2,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
/// IMU-reported health of one sample.
pub enum ImuStatus {
    #[default]
    /// Nominal.
    Ok,
    /// Usable, with reduced performance (flagged in the output).
    Degraded,
    /// Saturated: treated as missing.
    Saturated,
    /// Failed: treated as missing.
    Failed,
}

/// One star-tracker (AS) measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StarMeasurement {
    /// Which head measured it (0-based; `[[estimator.star_tracker.heads]]`
    /// in order, 0 when there is one).
    pub head: usize,
    /// Time of validity (s, vehicle time).
    pub tov: f64,
    /// Measured attitude Λ^a_m, inertial basis I to the head's sensor basis
    /// S (= B for one head mounted with the identity).
    pub q_inertial_to_sensor: UnitQuaternion<f64>,
    /// The tracker's own validity flag.
    pub valid: bool,
    /// Stars the tracker used.
    pub num_stars: u8,
}

/// Estimator mode, as on the bus (`ADS_Mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    #[default]
    /// No attitude yet (waiting for the first usable star-tracker measurement).
    Initialising = 0,
    /// Corrected by the star tracker.
    AstroCorrected = 1,
    /// Propagated on the IMU alone (maneuver, or star tracker timed out).
    InertialOnly = 2,
    /// The attitude chain broke; waiting to re-initialise.
    Degraded = 3,
}

/// Health flags, bit positions as `ADS_HealthFlags` in `dbc/ads.dbc`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HealthFlags(pub u16);

impl HealthFlags {
    /// An IMU gap was bridged, or the chain restarted, near this output.
    pub const IMU_GAP: u16 = 1 << 0;
    /// No star-tracker measurement fused within `star_tracker.timeout_s`.
    pub const ST_STALE: u16 = 1 << 1;
    /// A star-tracker measurement was rejected since the last output.
    pub const ST_REJECTED: u16 = 1 << 2;
    /// Astro-correction disabled: maneuvering.
    pub const MANEUVER_GATING: u16 = 1 << 3;
    /// No calibration in use.
    pub const CALIBRATION_INVALID: u16 = 1 << 4;
    /// The IMU flagged a sample degraded since the last output.
    pub const IMU_DEGRADED: u16 = 1 << 5;
    /// The output used bridged (extrapolated) IMU samples.
    pub const OUTPUT_EXTRAPOLATED: u16 = 1 << 6;
    /// The bias estimate has not (re-)converged since a re-initialisation:
    /// the attitude error is not bounded by the observer's covariance yet.
    pub const ESTIMATE_UNCONVERGED: u16 = 1 << 7;

    /// Set or clear `flag`.
    pub fn set(&mut self, flag: u16, on: bool) {
        if on {
            self.0 |= flag;
        } else {
            self.0 &= !flag;
        }
    }

    /// Whether `flag` is set.
    pub fn contains(self, flag: u16) -> bool {
        self.0 & flag != 0
    }
}

/// One output of the core at the output period T_p.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeOutput {
    /// Time of validity of this estimate (s, vehicle time); the fixed delay
    /// T_d is already accounted for: this is the time the estimate is *of*.
    pub tov: f64,
    /// Λ̂: inertial basis I to body basis B.
    pub q_inertial_to_body: UnitQuaternion<f64>,
    /// Angular rate of B with respect to I, in B (rad/s).
    pub omega_body: Vector3<f64>,
    /// Gyro bias as it appears in the measured rate, in G (rad/s).
    pub bias_g: Vector3<f64>,
    /// 1σ of the attitude error per body axis (rad), from the covariance the
    /// estimator carries: the observer's single-axis one (the same on every
    /// axis) or the MEKF's, taken at the output's time of validity and
    /// through the output filter (`output/output_covariance.rs`), not at the
    /// integration front 156 ms later.
    pub attitude_sigma_body: Vector3<f64>,
    /// 1σ of the error of `bias_g` per axis (rad/s): the filter's bias σ at
    /// the front plus the calibration error the estimate absorbed; G differs
    /// from B by the misalignment only (arcseconds), which leaves σ unchanged.
    pub bias_sigma_body: Vector3<f64>,
    /// Roll φ1, yaw φ2, pitch φ3 of B with respect to O, sequence 3-1-2 (rad).
    pub roll_yaw_pitch_orbital: [f64; 3],
    /// Estimator mode when the output was formed.
    pub mode: Mode,
    /// Health flags (`ADS_HealthFlags`).
    pub health: HealthFlags,
}

/// An accepted calibration (paper §4, or the calibration filter).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Calibration {
    /// Misalignment vector Δ of G with respect to A, S^Δ ≈ I + [Δ×] (rad).
    pub misalignment: [f64; 3],
    /// Scale-factor variation m.
    pub scale_error: f64,
    /// Vehicle time at which it was accepted (s).
    pub accepted_at: f64,
    /// How many calibrations have been accepted so far.
    pub count: u32,
    /// Its 1σ, when the method gives one (absent in older state files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<CalibrationUncertainty>,
    /// The full gyro matrix M̂ (G from body, row-major), when the full model
    /// is estimated; then it, not Δ and m, is what the compensation uses
    /// (Δ and m are its closest (1 + m)S^Δ). Absent in older state files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gyro_matrix: Option<[[f64; 3]; 3]>,
    /// Star-tracker heads 2 and 3 (index 0 and 1): each one's mounting
    /// error relative to its configured mounting, when the filter estimates
    /// it (two or more heads). Absent in older state files.
    #[serde(default, skip_serializing_if = "no_head_mounting")]
    pub head_mounting: [Option<HeadMountingError>; ALIGNED_HEADS],
}

fn no_head_mounting(heads: &[Option<HeadMountingError>; ALIGNED_HEADS]) -> bool {
    heads.iter().all(Option::is_none)
}

/// A star-tracker head's mounting error found by the calibration filter:
/// the head is mounted at exp(ε/2) ∘ q_BS(configured), ε about body axes,
/// relative to head 1 (which defines the body frame).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadMountingError {
    /// ε about body x, y, z (rad).
    pub error: [f64; 3],
    /// Its 1σ per axis (rad).
    pub sigma: [f64; 3],
}

/// The calibration filter's live progress before a calibration is in use:
/// how far the data have brought the worst-determined combination of the
/// calibration parameters (the observability measure of
/// [`crate::estimator::calibration::filter_acceptance`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CalibrationProgress {
    /// σ_worst = √λ_max(P_cc) of the filter now (dimensionless; its prior
    /// until the measurements bring it down).
    pub worst_sigma: f64,
    /// σ_worst ≤ `calibration.filter_max_sigma_arcsec`: the rate directions
    /// have spanned 3-D and enough angle was turned (the next attempt
    /// accepts it).
    pub observable: bool,
}

/// The 1σ of a calibration.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct CalibrationUncertainty {
    /// σ of Δ per axis (rad).
    pub misalignment_sigma: [f64; 3],
    /// σ of m.
    pub scale_error_sigma: f64,
    /// σ of the worst-determined combination of the calibration parameters
    /// (dimensionless; the filter's observability measure, `√λ_max(P_cc)`).
    pub worst_sigma: f64,
    /// The full gyro model's: σ of its per-axis scale factors and
    /// non-orthogonality (absent for the paper model and in older state
    /// files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gyro_matrix_sigma: Option<GyroMatrixSigma>,
}

/// 1σ of the full gyro model's parameters beyond the paper's (the split of
/// `GyroMatrix::decompose`), to first order from the filter covariance
/// ([`crate::estimator::calibration::decomposition_sigma`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroMatrixSigma {
    /// σ of T_ii − 1 per axis (dimensionless).
    pub scale_per_axis: [f64; 3],
    /// σ of the non-orthogonality [a, b, c] (rad).
    pub nonorthogonality: [f64; 3],
}
