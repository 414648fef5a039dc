//! Every accepted calibration in a log, against the true calibration at the
//! time it was accepted.
//!
//! The gateway sends its calibration group (ADS_Calibration_Alignment then
//! ADS_Calibration_Scale, paired by their E2E counter) at 1 Hz and whenever
//! a calibration is accepted; ADS_CalibrationCount says which accepted
//! calibration is in use. A group with valid = 1 and a count not seen just
//! before is a newly accepted calibration. Its time is the group's log time
//! mapped onto run time through the latest output group's log − validity
//! offset (as `calibrated_at_s`).
//!
//! Truth at that time: Δ(t) (the configured Δ plus the thermal drift, if the
//! scenario has one) and m; and the gyro matrix M(t) = (I + D + L)(1 + m)S^Δ(t)
//! of the full model. The estimate's matrix is the paper model's
//! M̂ = (1 + m̂)·S^Δ̂ built from the frames, so on a full-model scenario
//! `gyro_matrix_error_ppm` shows what the paper's model leaves (D and L).

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::Serialize;

use crate::output_frames::{AlignmentRecord, ScaleRecord};
use crate::simulation::Simulation;
use crate::units::{arcsec_to_rad, rad_to_arcsec};

/// One accepted calibration, scored.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationScore {
    /// ADS_CalibrationCount of the group.
    pub count: u8,
    /// Run time (s) of its first group; None if no output came before it.
    pub accepted_at_s: Option<f64>,
    /// Δ at that time (arcsec).
    pub true_misalignment_arcsec: [f64; 3],
    /// Δ̂ − Δ(t) (arcsec).
    pub alignment_error_arcsec: [f64; 3],
    /// (m̂ − m)·100 %.
    pub scale_factor_error_pct: f64,
    /// (M̂ − M(t))·10⁶, row by row, M̂ = (1 + m̂)·S^Δ̂.
    pub gyro_matrix_error_ppm: [[f64; 3]; 3],
    /// Largest |element| of `gyro_matrix_error_ppm`.
    pub gyro_matrix_error_max_ppm: f64,
}

/// The true Δ at run time t (arcsec): the configured value itself when it
/// does not drift (so the figure is exactly the configured one).
pub fn true_misalignment_arcsec(sim: &Simulation, t_run: f64) -> [f64; 3] {
    let imu = &sim.scenario().imu;
    if imu.misalignment_drift.is_active() {
        sim.imu.misalignment_at(t_run).map(rad_to_arcsec).into()
    } else {
        imu.misalignment_arcsec
    }
}

/// M̂ of the paper's model from a reported Δ̂ (arcsec) and m̂.
pub fn paper_model_matrix(align_arcsec: [f64; 3], scale_error: f64) -> Matrix3<f64> {
    let delta = Vector3::from(align_arcsec).map(arcsec_to_rad);
    Rotation3::new(delta).into_inner() * (1.0 + scale_error)
}

/// Score one calibration group against the truth at `t_run` (s).
pub fn score_calibration(
    sim: &Simulation,
    alignment: &AlignmentRecord,
    scale: &ScaleRecord,
    accepted_at_s: Option<f64>,
) -> CalibrationScore {
    let t = accepted_at_s.unwrap_or(0.0);
    let delta = true_misalignment_arcsec(sim, t);
    let error = (paper_model_matrix(alignment.align_arcsec, scale.scale_error)
        - sim.imu.gyro_matrix_at(t))
        * 1e6;
    CalibrationScore {
        count: scale.count,
        accepted_at_s,
        true_misalignment_arcsec: delta,
        alignment_error_arcsec: [0, 1, 2].map(|k| alignment.align_arcsec[k] - delta[k]),
        scale_factor_error_pct: (scale.scale_error - sim.scenario().imu.scale_error) * 100.0,
        gyro_matrix_error_ppm: [0, 1, 2].map(|r| [error[(r, 0)], error[(r, 1)], error[(r, 2)]]),
        gyro_matrix_error_max_ppm: error.amax(),
    }
}

/// The accepted calibrations of a log, in order.
#[derive(Debug, Default)]
pub struct CalibrationHistory {
    pub accepted: Vec<CalibrationScore>,
    last_count: Option<u8>,
}

impl CalibrationHistory {
    /// A complete calibration group (alignment, then scale) at `t_run`.
    pub fn push_group(
        &mut self,
        sim: &Simulation,
        alignment: Option<&AlignmentRecord>,
        scale: &ScaleRecord,
        t_run: Option<f64>,
    ) {
        let Some(alignment) = alignment.filter(|a| a.valid && scale.valid) else {
            return;
        };
        if self.last_count == Some(scale.count) {
            return;
        }
        self.last_count = Some(scale.count);
        self.accepted
            .push(score_calibration(sim, alignment, scale, t_run));
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::scenario::ScenarioFile;
    use approx::assert_abs_diff_eq;
    use std::path::Path;

    fn sim(imu_lines: &str) -> Simulation {
        let text = format!(
            "name = \"t\"\nduration_s = 100\n[imu]\nscale_error = 0.005\nmisalignment_arcsec = [20, -15, 30]\n{imu_lines}\n[[segment]]\nkind = \"hold\"\n"
        );
        Simulation::new(ScenarioFile::parse(&text, Path::new("t.toml")).unwrap()).unwrap()
    }

    fn group(align: [f64; 3], m: f64, count: u8) -> (AlignmentRecord, ScaleRecord) {
        (
            AlignmentRecord {
                valid: true,
                align_arcsec: align,
            },
            ScaleRecord {
                valid: true,
                scale_error: m,
                count,
                time_s: 0.0,
            },
        )
    }

    #[test]
    fn each_new_count_is_one_accepted_calibration_scored_at_its_time() {
        let sim = sim("[imu.misalignment_drift]\namplitude_arcsec = [3, 0, 0]\nperiod_s = 100");
        let mut history = CalibrationHistory::default();
        let (a, s) = group([20.5, -15.0, 30.0], 0.005001, 1);
        history.push_group(&sim, Some(&a), &s, Some(0.0));
        history.push_group(&sim, Some(&a), &s, Some(1.0)); // the same one, resent
        let (a2, s2) = group([23.0, -15.0, 30.0], 0.005, 2);
        history.push_group(&sim, Some(&a2), &s2, Some(25.0)); // Δx(25) = 20 + 3
        let invalid = AlignmentRecord { valid: false, ..a2 };
        history.push_group(&sim, Some(&invalid), &group([0.0; 3], 0.0, 3).1, Some(30.0));
        assert_eq!(history.accepted.len(), 2);
        let [first, second] = [&history.accepted[0], &history.accepted[1]];
        assert_abs_diff_eq!(first.alignment_error_arcsec[0], 0.5, epsilon = 1e-9);
        assert_abs_diff_eq!(first.scale_factor_error_pct, 1e-4, epsilon = 1e-12);
        assert_abs_diff_eq!(second.alignment_error_arcsec[0], 0.0, epsilon = 1e-9);
        assert_abs_diff_eq!(second.true_misalignment_arcsec[0], 23.0, epsilon = 1e-9);
        // A pure Δx error of 0.5": the matrix error is ±0.5" in rad at (1,2)/(2,1).
        assert_abs_diff_eq!(
            first.gyro_matrix_error_ppm[2][1],
            0.5 * 4.848_137 * 1.005,
            epsilon = 2e-3
        );
    }

    #[test]
    fn the_paper_model_leaves_the_triad_errors_in_the_matrix() {
        let sim = sim("scale_error_per_axis = [3e-4, 0, 0]\nnonorthogonality_arcsec = [0, 0, 20]");
        let (a, s) = group([20.0, -15.0, 30.0], 0.005, 1);
        let score = score_calibration(&sim, &a, &s, Some(10.0));
        assert_abs_diff_eq!(score.alignment_error_arcsec[0], 0.0);
        // M − M̂ = (D + L)(1 + m)S^Δ: D_xx = 300 ppm, L_zy = 20" = 97 ppm, times 1 + m.
        assert_abs_diff_eq!(
            score.gyro_matrix_error_ppm[0][0],
            -300.0 * 1.005,
            epsilon = 0.1
        );
        assert_abs_diff_eq!(
            score.gyro_matrix_error_ppm[2][1],
            -20.0 * 4.848_137 * 1.005,
            epsilon = 0.1
        );
        assert_abs_diff_eq!(score.gyro_matrix_error_max_ppm, 301.5, epsilon = 0.1);
    }
}
