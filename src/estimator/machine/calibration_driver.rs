//! The calibration driver (paper §4): feeds the rate-pair builder with
//! bias-compensated IMU increments and star-tracker attitudes, freezes the
//! bias used for that during quiet astro-corrected intervals, attempts a
//! solution every `calibration.attempt_interval_s`, and applies an accepted
//! one to the compensation (and its heads' mounting errors to the star
//! measurement model).

use super::calibration_filter_driver::FilterDriver;
use super::Estimator;
use crate::estimator::attitude::mounting_correction::MountingCorrections;
use crate::estimator::calibration::gyro_model::from_row_major;
use crate::estimator::calibration::{CalibrationAccumulator, RatePair, RatePairBuilder};
use crate::estimator::imu::compensation::Compensation;
use crate::estimator::imu::turn_error::TurnErrorModel;
use crate::estimator::types::{Calibration, Mode, StarMeasurement};
use nalgebra::Vector3;

/// The off-line calibration's data collection and the calibration in use.
#[derive(Debug, Clone)]
pub(super) struct CalibrationDriver {
    pub(super) pairs: RatePairBuilder,
    accumulator: CalibrationAccumulator,
    /// b̂ frozen during the last quiet interval, compensating the calibration
    /// increments (see `config::CalibrationConfig`).
    bias_g: Option<Vector3<f64>>,
    quiet_since: Option<f64>,
    next_attempt: f64,
    pub(super) count: u32,
    /// The calibration applied to the compensation, if any.
    pub(super) current: Option<Calibration>,
    /// σ_c: 1σ of the residual scale/misalignment error per rad turned, as
    /// the observer's gain design charges it on every axis.
    pub(super) error_sigma: f64,
    /// The same error per axis without margin: what the reported σ and the
    /// MEKF carry.
    pub(super) error_model: TurnErrorModel,
    /// `method = "filter"`: the calibration filter (then the pairs, the
    /// accumulator and the frozen bias are unused).
    pub(super) filter: Option<FilterDriver>,
}

impl CalibrationDriver {
    pub(super) fn new(
        pairs: RatePairBuilder,
        accumulator: CalibrationAccumulator,
        (error_sigma, error_model): (f64, TurnErrorModel),
        filter: Option<FilterDriver>,
    ) -> CalibrationDriver {
        CalibrationDriver {
            pairs,
            accumulator,
            bias_g: None,
            quiet_since: None,
            next_attempt: f64::NEG_INFINITY,
            count: 0,
            current: None,
            error_sigma,
            error_model,
            filter,
        }
    }

    /// Forget the baselines and the quiet-interval timing (after a clock
    /// step); the accumulated pairs and the frozen bias stay.
    pub(super) fn reset_times(&mut self) {
        self.pairs.reset();
        self.quiet_since = None;
        self.next_attempt = f64::NEG_INFINITY;
        if let Some(filter) = self.filter.as_mut() {
            filter.input.break_chain();
        }
    }
}

impl Estimator {
    /// Use a calibration from outside (configured, or from an earlier run):
    /// m̂ and Ŝ^Δ apply to every interval integrated from now on, its heads'
    /// mounting errors to every star measurement fused from now on; its
    /// uncertainty is taken from `compensation.*_calibrated` in the config.
    pub fn apply_calibration(&mut self, calibration: Calibration) {
        let sigma = self.config.turn_error_sigma(true);
        let model = self.config.turn_error(true);
        self.apply_calibration_with_sigma(calibration, (sigma, model));
    }

    /// `sigma`: 1σ of the residual scale/misalignment error it leaves, as
    /// the gain design's scalar and per axis.
    ///
    /// The observer's b̂ had absorbed the old calibration error at the rate
    /// of the last update, b̂ ≈ ω_m − (1 + m̂_old)Ŝ_old ω; with the new one it
    /// should be ω_m − (1 + m̂)Ŝ ω, so it is re-referenced by
    /// [(1 + m̂_old)Ŝ_old − (1 + m̂)Ŝ]·ω_ref at once instead of being
    /// re-learned over the next minute. The bias covariance is left as it is:
    /// it already carries the observer's tracking uncertainty of the apparent
    /// bias (the calibration-error jumps at each update), which is what the
    /// re-referenced estimate is uncertain by. (The MEKF's error covariance
    /// does change: it swaps its calibration consider parameters, below.)
    pub(super) fn apply_calibration_with_sigma(
        &mut self,
        calibration: Calibration,
        (sigma, model): (f64, TurnErrorModel),
    ) {
        let old_forward = self.compensation.body_to_g();
        self.compensation.scale_error = calibration.scale_error;
        self.compensation.s_delta_g_from_a =
            Compensation::misalignment_matrix(&Vector3::from(calibration.misalignment));
        self.compensation.gyro_matrix = calibration.gyro_matrix.as_ref().map(from_row_major);
        let new_forward = self.compensation.body_to_g();
        self.compensation.bias_g += (old_forward - new_forward) * self.observer.omega_at_update;
        // The heads' mountings as this calibration found them, where it
        // found them beyond their noise (configured elsewhere).
        let c = &self.config.calibration;
        if c.apply_head_mounting {
            self.stars.mounting = MountingCorrections::from_mounting_errors(
                &calibration.head_mounting,
                c.head_mounting_significance,
            );
        }
        self.calibration.current = Some(calibration);
        self.calibration.error_sigma = sigma;
        self.calibration.error_model = model;
        // The MEKF's error covariance swaps its consider parameters at the
        // same re-referenced rate.
        if let Some(mekf) = self.observer.mekf.as_mut() {
            mekf.replace_calibration(&model, &self.observer.omega_at_update);
        }
    }

    /// `dtheta_g`: the raw increment (the filter compensates it itself).
    pub(super) fn feed_calibration_imu(&mut self, tov: f64, dtheta_g: &Vector3<f64>) {
        if !self.config.calibration.enabled {
            return;
        }
        if let Some(filter) = self.calibration.filter.as_mut() {
            filter.input.push_imu(tov, dtheta_g);
            return;
        }
        let Some(bias_g) = self.calibration.bias_g else {
            return;
        };
        let compensated = dtheta_g - bias_g * self.grid.imu_period;
        if let Some(pair) = self.calibration.pairs.push_imu(tov, &compensated) {
            self.add_calibration_pair(&pair);
        }
    }

    pub(super) fn feed_calibration_star(&mut self, measurement: &StarMeasurement) {
        // QUEST: head 1 is the reference A of the calibration: pairs of its own
        // measurements only. Pairs straddling two heads would carry both
        // heads' boresight noise and any error of the configured mountings
        // (measured on sim/scenarios/two-heads.toml, seed 1: misalignment
        // error 6.2″ with every head's pairs against 0.7″ with head 1's).
        // The calibration filter takes every head, each with its own
        // noise and (after the first) estimated mounting error:
        // calibration::head_alignment (the configured mounting is already
        // off `q_inertial_to_sensor` here, star_fusion.rs).
        if !self.config.calibration.enabled {
            return;
        }
        if let Some(filter) = self.calibration.filter.as_mut() {
            filter.input.push_star(
                measurement.tov,
                measurement.head,
                &measurement.q_inertial_to_sensor,
            );
            return;
        }
        if measurement.head != 0 {
            return;
        }
        if self.calibration.bias_g.is_none() {
            return;
        }
        if let Some(pair) = self
            .calibration
            .pairs
            .push_star(measurement.tov, &measurement.q_inertial_to_sensor)
        {
            self.add_calibration_pair(&pair);
        }
    }

    fn add_calibration_pair(&mut self, pair: &RatePair) {
        match self.calibration.accumulator.add(pair) {
            Ok(()) => self.stats.calibration_pairs += 1,
            Err(_) => self.stats.calibration_pairs_rejected += 1,
        }
    }

    /// Freeze the bias during quiet astro-corrected intervals; attempt a
    /// solution now and then.
    pub(super) fn update_calibration(&mut self, t_end: f64, omega_end: &Vector3<f64>) {
        if !self.config.calibration.enabled {
            return;
        }
        if self.calibration.filter.is_some() {
            if t_end >= self.calibration.next_attempt {
                self.calibration.next_attempt = t_end + self.config.calibration_attempt_interval();
                self.attempt_filter_calibration(t_end);
            }
            return;
        }
        self.freeze_bias_when_quiet(t_end, omega_end);
        let c = &self.config.calibration;
        let driver = &mut self.calibration;
        if t_end < driver.next_attempt || driver.accumulator.pair_count() < c.min_pairs as u64 {
            return;
        }
        driver.next_attempt = t_end + self.config.calibration_attempt_interval();
        self.attempt_calibration(t_end);
    }

    fn freeze_bias_when_quiet(&mut self, t_end: f64, omega_end: &Vector3<f64>) {
        let c = &self.config.calibration;
        let quiet = omega_end.norm() < c.quiet_rate_deg_per_s.to_radians()
            && self.mode() == Mode::AstroCorrected;
        let driver = &mut self.calibration;
        if !quiet {
            driver.quiet_since = None;
            return;
        }
        let since = *driver.quiet_since.get_or_insert(t_end);
        // A new frozen bias starts new baselines (no informative pair is
        // lost: the body is quiet).
        if t_end - since >= c.quiet_time_s && driver.bias_g != Some(self.compensation.bias_g) {
            driver.bias_g = Some(self.compensation.bias_g);
            driver.pairs.reset();
        }
    }

    fn attempt_calibration(&mut self, t_end: f64) {
        let driver = &mut self.calibration;
        match driver.accumulator.solve() {
            Ok(estimate) => {
                driver.count += 1;
                driver.accumulator.clear();
                let calibration = estimate.to_calibration(t_end, driver.count);
                self.accept_calibration(calibration);
            }
            Err(_) => self.stats.calibrations_rejected += 1,
        }
    }

    /// A calibration accepted by either method: counted, put in use with
    /// its own 1σ per axis as the residual error (the observer's gain design
    /// takes it times `calibrated_sigma_factor` on every axis), and queued
    /// for the bus.
    pub(super) fn accept_calibration(&mut self, calibration: Calibration) {
        let model = calibration.uncertainty.map_or(TurnErrorModel::zero(), |u| {
            TurnErrorModel::from_uncertainty(&u, 1.0)
        });
        let sigma = self.config.compensation.calibrated_sigma_factor * model.scalar_sigma();
        self.stats.calibrations_accepted += 1;
        self.apply_calibration_with_sigma(calibration, (sigma, model));
        self.output.calibration = Some(calibration);
    }
}
