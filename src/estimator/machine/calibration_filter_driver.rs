//! The calibration filter in the state machine (`calibration.method =
//! "filter"`): raw increments and every star-tracker measurement that
//! passed the checks go to the filter
//! ([`crate::estimator::calibration::augmented_filter`]); every
//! `calibration.attempt_interval_s` its calibration estimate is judged by
//! [`crate::estimator::calibration::filter_acceptance`] and, when accepted,
//! applied to the compensation and emitted with its 1σ (for the full gyro
//! model also that of its per-axis scale and non-orthogonality,
//! [`crate::estimator::calibration::decomposition_sigma`]) and the mounting
//! errors of heads 2 and 3 found with it, which the attitude estimators
//! then take off those heads' measurements
//! ([`crate::estimator::attitude::mounting_correction`]; the filter itself
//! keeps estimating them relative to the configured mountings). No bias is
//! frozen: the filter estimates its own jointly with the calibration.

use super::Estimator;
use crate::estimator::calibration::augmented_filter::CalibrationFilter;
use crate::estimator::calibration::decomposition_sigma::decomposition_sigma;
use crate::estimator::calibration::filter_acceptance::{FilterAcceptance, FilterCandidate, InUse};
use crate::estimator::calibration::filter_input::FilterInput;
use crate::estimator::calibration::gyro_model::{to_row_major, GyroModel, PARAMETERS};
use crate::estimator::calibration::head_alignment::ALIGNED_HEADS;
use crate::estimator::types::{
    Calibration, CalibrationProgress, CalibrationUncertainty, HeadMountingError,
};
use nalgebra::{SMatrix, Vector3};

/// The filter, the rule and the candidate in use.
#[derive(Debug, Clone)]
pub(super) struct FilterDriver {
    pub(super) input: FilterInput,
    acceptance: FilterAcceptance,
    in_use: Option<InUse>,
}

impl FilterDriver {
    pub(super) fn new(input: FilterInput, acceptance: FilterAcceptance) -> FilterDriver {
        FilterDriver {
            input,
            acceptance,
            in_use: None,
        }
    }

    /// The filter's current estimate as a candidate.
    fn candidate(&self) -> FilterCandidate {
        let filter = &self.input.filter;
        FilterCandidate {
            model: filter.gyro().model,
            parameters: filter.gyro().parameters(),
            covariance: filter.parameter_covariance(),
        }
    }
}

/// σ of Δ and m from P_cc: directly for the paper model; for the full one
/// to first order (N ≈ I − E, Δ_x = −E_yz, Δ_y = E_xz, Δ_z = −E_xy for a
/// lower-triangular T, m = mean of the diagonal).
fn paper_sigmas(model: GyroModel, p: &SMatrix<f64, PARAMETERS, PARAMETERS>) -> (Vector3<f64>, f64) {
    match model {
        GyroModel::Paper => (
            Vector3::new(p[(0, 0)], p[(1, 1)], p[(2, 2)]).map(f64::sqrt),
            p[(3, 3)].sqrt(),
        ),
        GyroModel::Full => {
            let diagonal = [0, 4, 8];
            let scale_variance: f64 = diagonal
                .iter()
                .flat_map(|&i| diagonal.iter().map(move |&j| p[(i, j)]))
                .sum::<f64>()
                / 9.0;
            (
                Vector3::new(p[(5, 5)], p[(2, 2)], p[(1, 1)]).map(f64::sqrt),
                scale_variance.sqrt(),
            )
        }
    }
}

/// The filter's mounting errors of heads 2 and 3 as reported (taken with
/// the calibration they were estimated with).
fn head_mounting(filter: &CalibrationFilter) -> [Option<HeadMountingError>; ALIGNED_HEADS] {
    filter.mounting_errors().map(|estimate| {
        estimate.map(|e| HeadMountingError {
            error: e.error_body.into(),
            sigma: e.sigma_body.into(),
        })
    })
}

impl Estimator {
    /// The calibration filter's live σ_worst and observability condition
    /// while no calibration is in use (`method = "filter"`, calibration
    /// enabled; None otherwise): what the bus shows as calibration progress
    /// before the first acceptance.
    pub fn calibration_progress(&self) -> Option<CalibrationProgress> {
        if !self.config.calibration.enabled || self.calibration.current.is_some() {
            return None;
        }
        let driver = self.calibration.filter.as_ref()?;
        let worst_sigma = driver.candidate().worst_sigma();
        Some(CalibrationProgress {
            worst_sigma,
            observable: driver.acceptance.is_observable(worst_sigma),
        })
    }

    /// Judge the filter's estimate; apply and emit it if accepted.
    pub(super) fn attempt_filter_calibration(&mut self, t_end: f64) {
        let Some(driver) = self.calibration.filter.as_mut() else {
            return;
        };
        if !driver.input.filter.has_attitude() {
            return;
        }
        let candidate = driver.candidate();
        if driver
            .acceptance
            .judge(&candidate, t_end, driver.in_use.as_ref())
            .is_err()
        {
            self.stats.calibrations_rejected += 1;
            return;
        }
        driver.in_use = Some(InUse {
            candidate,
            accepted_at: t_end,
        });
        let gyro = *driver.input.filter.gyro();
        let (misalignment, scale_error) = gyro.paper_view();
        let (misalignment_sigma, scale_error_sigma) =
            paper_sigmas(gyro.model, &candidate.covariance);
        self.calibration.count += 1;
        let calibration = Calibration {
            misalignment: misalignment.into(),
            scale_error,
            accepted_at: t_end,
            count: self.calibration.count,
            uncertainty: Some(CalibrationUncertainty {
                misalignment_sigma: misalignment_sigma.into(),
                scale_error_sigma,
                worst_sigma: candidate.worst_sigma(),
                gyro_matrix_sigma: (gyro.model == GyroModel::Full)
                    .then(|| decomposition_sigma(&gyro, &candidate.covariance)),
            }),
            gyro_matrix: (gyro.model == GyroModel::Full).then(|| to_row_major(&gyro.g_from_body())),
            head_mounting: head_mounting(&driver.input.filter),
        };
        self.accept_calibration(calibration);
    }
}
