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
//! `gyro_matrix_error_ppm` shows what the paper's model leaves (D and L) —
//! unless the group carries the full model's frames
//! (`calibration.gyro_model = "full"`): then M̂ = T·S^Δ̂ is rebuilt from
//! them (T_ii = 1 + m̂ + ADS_AxisScale_i, T_yx = a·T_xx, T_zx = b·T_xx,
//! T_zy = c·T_yy), and its per-axis scale and non-orthogonality are scored
//! against the truth's split, the one `ads-sim score-state` uses
//! ([`crate::state_score::true_split`]), with their 1σ from the bus.

use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::Serialize;

use crate::output_frames::{AlignmentRecord, GyroMatrixPart, GyroMatrixRecord, ScaleRecord};
use crate::simulation::Simulation;
use crate::state_score::true_split;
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
    /// (M̂ − M(t))·10⁶, row by row, M̂ = (1 + m̂)·S^Δ̂, or the full model's
    /// rebuilt from its frames (module docs).
    pub gyro_matrix_error_ppm: [[f64; 3]; 3],
    /// Largest |element| of `gyro_matrix_error_ppm`.
    pub gyro_matrix_error_max_ppm: f64,
    /// With the full model's frames: per-axis scale T_ii − 1, estimate −
    /// truth (ppm).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scale_per_axis_error_ppm: Option<[f64; 3]>,
    /// Likewise the non-orthogonality [a, b, c], estimate − truth (arcsec).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nonorthogonality_error_arcsec: Option<[f64; 3]>,
    /// Their 1σ as the bus sends them (ppm, arcsec), when it does.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scale_per_axis_sigma_ppm: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nonorthogonality_sigma_arcsec: Option<[f64; 3]>,
}

/// The full model's frames of one calibration group, by [`GyroMatrixPart`].
pub type GyroMatrixFrames = [Option<GyroMatrixRecord>; 4];

/// The valid values of `part` in `frames`.
fn valid_values(frames: &GyroMatrixFrames, part: GyroMatrixPart) -> Option<[f64; 3]> {
    frames[part as usize]
        .filter(|r| r.valid && r.part == part)
        .map(|r| r.values)
}

/// The full M̂ = T·S^Δ̂ from the bus: s_i = m̂ + offset_i, [a, b, c] in
/// arcsec (module docs).
pub fn full_model_matrix(
    align_arcsec: [f64; 3],
    scale_error: f64,
    offsets: [f64; 3],
    nonorthogonality_arcsec: [f64; 3],
) -> Matrix3<f64> {
    let [a, b, c] = nonorthogonality_arcsec.map(arcsec_to_rad);
    let mut t = Matrix3::from_diagonal(&Vector3::from(offsets).add_scalar(1.0 + scale_error));
    t[(1, 0)] = a * t[(0, 0)];
    t[(2, 0)] = b * t[(0, 0)];
    t[(2, 1)] = c * t[(1, 1)];
    t * paper_model_matrix(align_arcsec, 0.0)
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

/// Score one calibration group (with the full model's frames, if any)
/// against the truth at `t_run` (s).
pub fn score_calibration(
    sim: &Simulation,
    alignment: &AlignmentRecord,
    scale: &ScaleRecord,
    full: &GyroMatrixFrames,
    accepted_at_s: Option<f64>,
) -> CalibrationScore {
    let t = accepted_at_s.unwrap_or(0.0);
    let delta = true_misalignment_arcsec(sim, t);
    let (m_true, truth) = true_split(sim, t);
    let split = valid_values(full, GyroMatrixPart::AxisScale)
        .zip(valid_values(full, GyroMatrixPart::NonOrthogonality));
    let m_hat = match split {
        Some((offsets, abc)) => {
            full_model_matrix(alignment.align_arcsec, scale.scale_error, offsets, abc)
        }
        None => paper_model_matrix(alignment.align_arcsec, scale.scale_error),
    };
    let error = (m_hat - m_true) * 1e6;
    let scale_ppm = |offsets: [f64; 3]| {
        [0, 1, 2].map(|k| (scale.scale_error + offsets[k] - truth.scale_per_axis[k]) * 1e6)
    };
    let nonorth =
        |abc: [f64; 3]| [0, 1, 2].map(|k| abc[k] - rad_to_arcsec(truth.nonorthogonality[k]));
    let sigmas = valid_values(full, GyroMatrixPart::AxisScaleSigma)
        .zip(valid_values(full, GyroMatrixPart::NonOrthogonalitySigma))
        .filter(|_| split.is_some());
    CalibrationScore {
        count: scale.count,
        accepted_at_s,
        true_misalignment_arcsec: delta,
        alignment_error_arcsec: [0, 1, 2].map(|k| alignment.align_arcsec[k] - delta[k]),
        scale_factor_error_pct: (scale.scale_error - sim.scenario().imu.scale_error) * 100.0,
        gyro_matrix_error_ppm: [0, 1, 2].map(|r| [error[(r, 0)], error[(r, 1)], error[(r, 2)]]),
        gyro_matrix_error_max_ppm: error.amax(),
        scale_per_axis_error_ppm: split.map(|(offsets, _)| scale_ppm(offsets)),
        nonorthogonality_error_arcsec: split.map(|(_, abc)| nonorth(abc)),
        scale_per_axis_sigma_ppm: sigmas.map(|(s, _)| s.map(|v| v * 1e6)),
        nonorthogonality_sigma_arcsec: sigmas.map(|(_, n)| n),
    }
}

/// The accepted calibrations of a log, in order.
#[derive(Debug, Default)]
pub struct CalibrationHistory {
    pub accepted: Vec<CalibrationScore>,
    last_count: Option<u8>,
    /// The full model's frames since the last group completed.
    pending_full: GyroMatrixFrames,
}

impl CalibrationHistory {
    /// One of the full model's frames of the group under way (sent before
    /// its scale frame).
    pub fn push_gyro_matrix(&mut self, record: GyroMatrixRecord) {
        self.pending_full[record.part as usize] = Some(record);
    }

    /// A complete calibration group (alignment, then scale) at `t_run`.
    pub fn push_group(
        &mut self,
        sim: &Simulation,
        alignment: Option<&AlignmentRecord>,
        scale: &ScaleRecord,
        t_run: Option<f64>,
    ) {
        let full = std::mem::take(&mut self.pending_full);
        let Some(alignment) = alignment.filter(|a| a.valid && scale.valid) else {
            return;
        };
        if self.last_count == Some(scale.count) {
            return;
        }
        self.last_count = Some(scale.count);
        self.accepted
            .push(score_calibration(sim, alignment, scale, &full, t_run));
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

    /// The gateway's encoder sends a full-model calibration; decoded and
    /// scored here, its per-axis scale and non-orthogonality errors equal
    /// `score-state`'s of the same calibration within the DBC resolution.
    #[test]
    fn the_bus_figures_of_the_full_model_equal_the_state_files() {
        use crate::output_frames::{OutputAssembler, OutputEvent};
        use crate::state_score::score_state;
        use ads_gateway::can::dbc::Database;
        use ads_gateway::estimator::calibration::gyro_model::{
            to_row_major, GyroMatrix, GyroModel,
        };
        use ads_gateway::estimator::types::{Calibration, CalibrationUncertainty, GyroMatrixSigma};
        use ads_gateway::gateway::mapping::OutputMapping;
        use ads_gateway::gateway::output_encoder::OutputEncoder;
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/full-gyro.toml");
        let sim = Simulation::new(ScenarioFile::load(Path::new(path)).unwrap()).unwrap();
        let t_run = 690.3;
        // The truth with errors of the size the filter leaves (~0.5 ppm).
        let mut m_hat = sim.imu.gyro_matrix_at(t_run);
        for (k, e) in [0.42, -0.3, 0.5, 0.7, -0.29, 0.1, -0.6, 0.2, 0.05]
            .into_iter()
            .enumerate()
        {
            m_hat[(k / 3, k % 3)] += e * 1e-6;
        }
        let gyro = GyroMatrix {
            model: GyroModel::Full,
            inverse: m_hat.try_inverse().unwrap(),
            ..GyroMatrix::identity(GyroModel::Full)
        };
        let (delta, m) = gyro.paper_view();
        let sigma = GyroMatrixSigma {
            scale_per_axis: [4.6e-7, 5.0e-7, 4.1e-7],
            nonorthogonality: [
                arcsec_to_rad(0.141),
                arcsec_to_rad(0.132),
                arcsec_to_rad(0.130),
            ],
        };
        let calibration = Calibration {
            misalignment: delta.into(),
            scale_error: m,
            accepted_at: sim.vehicle_start_us() as f64 * 1e-6 + t_run,
            count: 2,
            uncertainty: Some(CalibrationUncertainty {
                gyro_matrix_sigma: Some(sigma),
                ..CalibrationUncertainty::default()
            }),
            gyro_matrix: Some(to_row_major(&m_hat)),
            head_mounting: [None, None],
        };
        let db = Database::builtin_ads();
        let mut encoder =
            OutputEncoder::new(OutputMapping::default().resolve(&db, "ads.dbc").unwrap())
                .with_gyro_model(GyroModel::Full);
        let mut frames = Vec::new();
        encoder
            .encode_calibration(Some(&calibration), None, &mut frames)
            .unwrap();
        let mut assembler = OutputAssembler::new(&db).unwrap();
        let (mut history, mut alignment) = (CalibrationHistory::default(), None);
        for frame in &frames {
            match assembler.push(frame) {
                Some(OutputEvent::Alignment(a)) => alignment = Some(a),
                Some(OutputEvent::GyroMatrix(g)) => history.push_gyro_matrix(g),
                Some(OutputEvent::Scale(s)) => {
                    history.push_group(&sim, alignment.as_ref(), &s, Some(t_run))
                }
                // ADS_Calibration_Sigma and _Observability: not scored.
                _ => {}
            }
        }
        let bus = &history.accepted[0];
        let state = score_state(&sim, &calibration);
        let (scale, nonorth) = (
            bus.scale_per_axis_error_ppm.unwrap(),
            bus.nonorthogonality_error_arcsec.unwrap(),
        );
        let worst =
            |a: [f64; 3], b: [f64; 3]| (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max);
        let (d_scale, d_nonorth) = (
            worst(scale, state.scale_per_axis_error_ppm),
            worst(nonorth, state.nonorthogonality_error_arcsec),
        );
        let state_matrix = (m_hat - sim.imu.gyro_matrix_at(t_run)) * 1e6;
        let d_matrix = (0..9)
            .map(|k| (bus.gyro_matrix_error_ppm[k / 3][k % 3] - state_matrix[(k / 3, k % 3)]).abs())
            .fold(0.0, f64::max);
        eprintln!("bus − state file: scale {d_scale:.4} ppm, non-orthogonality {d_nonorth:.5}″, M̂ elements {d_matrix:.4} ppm");
        // The bounds are half an LSB each: m̂ (0.005 ppm) + s_i − m̂ (0.025
        // ppm); a, b, c 0.005″; M̂ rebuilt from Δ̂, s_i and a, b, c (0.024 +
        // 0.03 + 0.024 ppm). today: 0.0100 ppm, 0.00482″, 0.0273 ppm (cargo
        // test -p ads-sim --lib the_bus_figures -- --nocapture).
        assert!(d_scale <= 0.03 + 1e-9, "{d_scale}");
        assert!(d_nonorth <= 0.005 + 1e-9, "{d_nonorth}");
        assert!(d_matrix <= 0.08, "{d_matrix}");
        let sigma_ppm = bus.scale_per_axis_sigma_ppm.unwrap();
        let sigma_arcsec = bus.nonorthogonality_sigma_arcsec.unwrap();
        for k in 0..3 {
            assert_abs_diff_eq!(
                sigma_ppm[k],
                sigma.scale_per_axis[k] * 1e6,
                epsilon = 0.005 + 1e-9
            );
            assert_abs_diff_eq!(
                sigma_arcsec[k],
                rad_to_arcsec(sigma.nonorthogonality[k]),
                epsilon = 5e-4 + 1e-9
            );
        }
    }

    #[test]
    fn the_paper_model_leaves_the_triad_errors_in_the_matrix() {
        let sim = sim("scale_error_per_axis = [3e-4, 0, 0]\nnonorthogonality_arcsec = [0, 0, 20]");
        let (a, s) = group([20.0, -15.0, 30.0], 0.005, 1);
        let score = score_calibration(&sim, &a, &s, &GyroMatrixFrames::default(), Some(10.0));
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
