//! `ads-sim score-state`: the calibration a gateway state file holds, against
//! the truth at the time it was accepted, parameter by parameter.
//!
//! The state file holds what the full model (`calibration.gyro_model =
//! "full"`) estimates beyond the paper's Δ̂ and m̂ — the per-axis scale
//! factors and the non-orthogonality of Pittelkau's nine parameters — as M̂
//! row by row (`gyro_matrix`); the bus carries the same split since
//! ADS_Calibration_AxisScale/_NonOrthogonality, which `ads-sim score` scores
//! against the same truth split ([`true_split`],
//! [`crate::calibration_score`]). Both matrices, M̂ and the truth's M(t) = (I + D + L)(1 + m)S^Δ(t),
//! are split the same way ([`decompose_matrix`]: M = T·R, T lower
//! triangular with the scale factors on its diagonal and the
//! non-orthogonality below it, R the misalignment), so the errors are of the
//! same parameters the scenario configures. A state file without
//! `gyro_matrix` holds the paper model, M̂ = (1 + m̂)S^Δ̂: its per-axis scale
//! errors and non-orthogonality errors are then what that model leaves.

use std::path::Path;

use ads_gateway::estimator::calibration::gyro_model::{
    decompose_matrix, from_row_major, GyroDecomposition, GyroMatrix, GyroModel,
};
use ads_gateway::estimator::types::Calibration;
use ads_gateway::gateway::state_file;
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use crate::error::SimError;
use crate::simulation::Simulation;
use crate::units::rad_to_arcsec;

/// A state file's calibration, scored.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StateScore {
    /// "full" when the file has the full gyro matrix, else "paper".
    pub model: &'static str,
    /// The count of the accepted calibration (ADS_CalibrationCount).
    pub count: u32,
    /// Run time (s) it was accepted at, where the truth is taken.
    pub accepted_at_s: f64,
    /// Per-axis scale factor (1 + m)(1 + s_i) − 1: estimate − truth (ppm).
    pub scale_per_axis_error_ppm: [f64; 3],
    /// Non-orthogonality [a, b, c] (y toward x, z toward x, z toward y):
    /// estimate − truth (arcsec).
    pub nonorthogonality_error_arcsec: [f64; 3],
    /// Misalignment Δ of the rotation part: estimate − truth (arcsec).
    pub misalignment_error_arcsec: [f64; 3],
    /// The truth's per-axis scale factors (ppm) and non-orthogonality
    /// (arcsec) at that time, for scale.
    pub true_scale_per_axis_ppm: [f64; 3],
    pub true_nonorthogonality_arcsec: [f64; 3],
    /// max |M̂ − M(t)| over the nine elements (ppm).
    pub gyro_matrix_error_max_ppm: f64,
}

/// M̂ of a persisted calibration, as the compensation would apply it: the
/// full model's matrix, or the paper model's (1 + m̂)S^Δ̂.
fn estimated_matrix(calibration: &Calibration) -> Matrix3<f64> {
    match &calibration.gyro_matrix {
        Some(rows) => from_row_major(rows),
        None => GyroMatrix {
            model: GyroModel::Paper,
            misalignment: Vector3::from(calibration.misalignment),
            scale_error: calibration.scale_error,
            inverse: Matrix3::identity(),
        }
        .g_from_body(),
    }
}

fn arcsec3(v: &Vector3<f64>) -> [f64; 3] {
    [0, 1, 2].map(|k| rad_to_arcsec(v[k]))
}

/// The truth's M(t) at run time `t_run` (s) and its split, the one every
/// estimate is scored against.
pub fn true_split(sim: &Simulation, t_run: f64) -> (Matrix3<f64>, GyroDecomposition) {
    let m_true = sim.imu.gyro_matrix_at(t_run);
    (m_true, decompose_matrix(&m_true))
}

/// Score a calibration against the truth of `sim` at its acceptance time.
pub fn score_state(sim: &Simulation, calibration: &Calibration) -> StateScore {
    let t_run = calibration.accepted_at - sim.vehicle_start_us() as f64 * 1e-6;
    let (m_true, t) = true_split(sim, t_run);
    let estimate = estimated_matrix(calibration);
    let e = decompose_matrix(&estimate);
    StateScore {
        model: if calibration.gyro_matrix.is_some() {
            "full"
        } else {
            "paper"
        },
        count: calibration.count,
        accepted_at_s: t_run,
        scale_per_axis_error_ppm: ((e.scale_per_axis - t.scale_per_axis) * 1e6).into(),
        nonorthogonality_error_arcsec: arcsec3(&(e.nonorthogonality - t.nonorthogonality)),
        misalignment_error_arcsec: arcsec3(&(e.misalignment - t.misalignment)),
        true_scale_per_axis_ppm: (t.scale_per_axis * 1e6).into(),
        true_nonorthogonality_arcsec: arcsec3(&t.nonorthogonality),
        gyro_matrix_error_max_ppm: ((estimate - m_true) * 1e6).amax(),
    }
}

/// Load a state file and score it.
pub fn score_state_file(sim: &Simulation, path: &Path) -> Result<StateScore, SimError> {
    // The gateway's error names the file and, when out of range, the key.
    let calibration = state_file::load(path).map_err(|e| SimError::State(e.to_string()))?;
    Ok(score_state(sim, &calibration))
}

impl StateScore {
    /// A short human-readable table.
    pub fn table(&self) -> String {
        let f = |v: [f64; 3], d: usize| format!("({:.d$}, {:.d$}, {:.d$})", v[0], v[1], v[2]);
        format!(
            "model {} (calibration {} accepted at {:.1} s)\n\
             per-axis scale error, ppm        {}  (truth {})\n\
             non-orthogonality error, arcsec  {}  (truth {})\n\
             misalignment error, arcsec       {}\n\
             max |M̂ − M|, ppm                 {:.2}\n",
            self.model,
            self.count,
            self.accepted_at_s,
            f(self.scale_per_axis_error_ppm, 2),
            f(self.true_scale_per_axis_ppm, 1),
            f(self.nonorthogonality_error_arcsec, 3),
            f(self.true_nonorthogonality_arcsec, 2),
            f(self.misalignment_error_arcsec, 3),
            self.gyro_matrix_error_max_ppm
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::ScenarioFile;
    use ads_gateway::estimator::calibration::gyro_model::to_row_major;

    fn full_gyro() -> Simulation {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/full-gyro.toml");
        let file = ScenarioFile::load(Path::new(path)).unwrap_or_else(|e| panic!("{e}"));
        Simulation::new(file).unwrap_or_else(|e| panic!("{e}"))
    }

    fn accepted_at(sim: &Simulation, t_run: f64) -> f64 {
        sim.vehicle_start_us() as f64 * 1e-6 + t_run
    }

    #[test]
    fn the_true_matrix_scores_zero_and_recovers_the_configured_parameters() {
        let sim = full_gyro();
        let calibration = Calibration {
            gyro_matrix: Some(to_row_major(&sim.imu.gyro_matrix_at(100.0))),
            accepted_at: accepted_at(&sim, 100.0),
            ..Calibration::default()
        };
        let s = score_state(&sim, &calibration);
        assert_eq!(s.model, "full");
        for k in 0..3 {
            assert!(s.scale_per_axis_error_ppm[k].abs() < 1e-6, "{s:?}");
            assert!(s.nonorthogonality_error_arcsec[k].abs() < 1e-6, "{s:?}");
            assert!(s.misalignment_error_arcsec[k].abs() < 1e-6, "{s:?}");
        }
        // full-gyro.toml: D = (300, −200, 450) ppm on top of m = 0.005, L =
        // (12, −25, 18)″; T_ii − 1 = (1 + m)(1 + s_i) − 1.
        let m = 0.005;
        for (k, s_i) in [3.0e-4, -2.0e-4, 4.5e-4].into_iter().enumerate() {
            let expected = ((1.0 + m) * (1.0 + s_i) - 1.0) * 1e6;
            assert!(
                (s.true_scale_per_axis_ppm[k] - expected).abs() < 0.01,
                "{s:?}"
            );
        }
        for (k, l) in [12.0, -25.0, 18.0].into_iter().enumerate() {
            assert!(
                (s.true_nonorthogonality_arcsec[k] - l).abs() < 0.01,
                "{s:?}"
            );
        }
    }

    #[test]
    fn the_paper_model_leaves_the_per_axis_scale_and_the_non_orthogonality() {
        let sim = full_gyro();
        // The paper model with the true Δ and m exactly: what is left is D and L.
        let calibration = Calibration {
            misalignment: sim.imu.misalignment_at(0.0).into(),
            scale_error: 0.005,
            accepted_at: accepted_at(&sim, 0.0),
            ..Calibration::default()
        };
        let s = score_state(&sim, &calibration);
        assert_eq!(s.model, "paper");
        for k in 0..3 {
            assert!(
                (s.scale_per_axis_error_ppm[k] + s.true_scale_per_axis_ppm[k] - 5000.0).abs()
                    < 0.01,
                "{s:?}"
            );
            assert!(
                (s.nonorthogonality_error_arcsec[k] + s.true_nonorthogonality_arcsec[k]).abs()
                    < 1e-6,
                "{s:?}"
            );
        }
    }
}
