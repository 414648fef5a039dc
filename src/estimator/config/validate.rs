//! Range checks of the estimator configuration, one `validate` per section:
//! every number a user can set has a physical range, checked at load, and
//! the error names the key.

use super::*;

fn check(
    ok: bool,
    key: &'static str,
    value: impl ToString,
    expected: &'static str,
) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError {
            key,
            value: value.to_string(),
            expected,
        })
    }
}

fn positive(value: f64, key: &'static str) -> Result<(), ConfigError> {
    check(
        value.is_finite() && value > 0.0,
        key,
        value,
        "a finite number > 0",
    )
}

fn non_negative(value: f64, key: &'static str) -> Result<(), ConfigError> {
    check(
        value.is_finite() && value >= 0.0,
        key,
        value,
        "a finite number ≥ 0",
    )
}

fn finite(value: f64, key: &'static str) -> Result<(), ConfigError> {
    check(value.is_finite(), key, value, "a finite number")
}

impl ImuConfig {
    /// Check this section; the first offending key is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(self.period_s, "self.period_s")?;
        check(
            self.period_s <= 0.1,
            "self.period_s",
            self.period_s,
            "at most 0.1 s",
        )?;
        positive(self.increment_noise_arcsec, "self.increment_noise_arcsec")?;
        non_negative(
            self.bias_random_walk_arcsec_per_s_per_sqrt_s,
            "self.bias_random_walk_arcsec_per_s_per_sqrt_s",
        )?;
        positive(
            self.initial_bias_sigma_arcsec_per_s,
            "self.initial_bias_sigma_arcsec_per_s",
        )?;
        check(
            self.max_bridged_gap_samples <= 16,
            "self.max_bridged_gap_samples",
            self.max_bridged_gap_samples,
            "at most 16 samples",
        )?;
        positive(self.time_tolerance_s, "self.time_tolerance_s")?;
        check(
            self.time_tolerance_s < 0.5 * self.period_s,
            "self.time_tolerance_s",
            self.time_tolerance_s,
            "less than half the IMU period",
        )?;
        Ok(())
    }
}

impl FilterConfig {
    /// Check this section; the first offending key is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            self.main_period_samples.is_multiple_of(2)
                && (4..=16).contains(&self.main_period_samples),
            "filter.main_period_samples",
            self.main_period_samples,
            "an even number in 4..=16 (windows of main_period_samples + 1 samples)",
        )?;
        check(
            self.output_period_samples >= self.main_period_samples
                && self
                    .output_period_samples
                    .is_multiple_of(self.main_period_samples)
                && self.output_period_samples <= 64,
            "filter.output_period_samples",
            self.output_period_samples,
            "a multiple of filter.main_period_samples, at most 64",
        )?;
        Ok(())
    }
}

impl StarTrackerConfig {
    /// Check this section; the first offending key is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(self.noise_arcsec, "star_tracker.noise_arcsec")?;
        positive(self.period_s, "star_tracker.period_s")?;
        positive(self.max_age_s, "star_tracker.max_age_s")?;
        check(
            self.max_age_s <= 3.5,
            "star_tracker.max_age_s",
            self.max_age_s,
            "at most 3.5 s (the estimate history holds 4 s)",
        )?;
        positive(self.timeout_s, "star_tracker.timeout_s")?;
        check(
            self.innovation_gate_sigma.is_finite() && self.innovation_gate_sigma >= 3.0,
            "star_tracker.innovation_gate_sigma",
            self.innovation_gate_sigma,
            "a finite number ≥ 3",
        )?;
        positive(
            self.innovation_gate_floor_arcsec,
            "star_tracker.innovation_gate_floor_arcsec",
        )?;
        check(
            self.reinitialise_after_rejections >= 1,
            "star_tracker.reinitialise_after_rejections",
            self.reinitialise_after_rejections,
            "at least 1",
        )?;
        Ok(())
    }
}

impl GatingConfig {
    /// Check this section; the first offending key is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(
            self.maneuver_rate_deg_per_s,
            "gating.maneuver_rate_deg_per_s",
        )?;
        positive(self.bias_forecast_window_s, "gating.bias_forecast_window_s")?;
        Ok(())
    }
}

impl CompensationConfig {
    /// Check this section; the first offending key is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (value, key) in [
            (
                self.scale_sigma_uncalibrated,
                "compensation.scale_sigma_uncalibrated",
            ),
            (
                self.scale_sigma_calibrated,
                "compensation.scale_sigma_calibrated",
            ),
            (
                self.misalignment_sigma_uncalibrated_arcsec,
                "compensation.misalignment_sigma_uncalibrated_arcsec",
            ),
            (
                self.misalignment_sigma_calibrated_arcsec,
                "compensation.misalignment_sigma_calibrated_arcsec",
            ),
        ] {
            non_negative(value, key)?;
        }
        check(
            self.calibrated_sigma_factor.is_finite() && self.calibrated_sigma_factor >= 1.0,
            "compensation.calibrated_sigma_factor",
            self.calibrated_sigma_factor,
            "a finite number ≥ 1",
        )?;
        Ok(())
    }
}

impl IntegrationConfig {
    /// Check this section; the first offending key is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            self.ode_rtol.is_finite() && self.ode_rtol > 1e-15 && self.ode_rtol < 1e-3,
            "integration.ode_rtol",
            self.ode_rtol,
            "in (1e-15, 1e-3)",
        )?;
        check(
            self.ode_atol.is_finite() && self.ode_atol > 0.0 && self.ode_atol < 1e-3,
            "integration.ode_atol",
            self.ode_atol,
            "in (0, 1e-3)",
        )?;
        Ok(())
    }
}

impl CalibrationConfig {
    /// Check this section; the first offending key is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(self.min_rate_deg_per_s, "calibration.min_rate_deg_per_s")?;
        check(
            self.max_rate_deg_per_s.is_finite()
                && self.max_rate_deg_per_s > self.min_rate_deg_per_s,
            "calibration.max_rate_deg_per_s",
            self.max_rate_deg_per_s,
            "a finite number above calibration.min_rate_deg_per_s",
        )?;
        check(
            self.min_pairs >= 2,
            "calibration.min_pairs",
            self.min_pairs,
            "at least 2",
        )?;
        check(
            self.min_scatter_eigenvalue.is_finite()
                && (0.0..=1.0 / 3.0).contains(&self.min_scatter_eigenvalue),
            "calibration.min_scatter_eigenvalue",
            self.min_scatter_eigenvalue,
            "between 0 and 1/3",
        )?;
        positive(
            self.max_pair_angle_arcsec,
            "calibration.max_pair_angle_arcsec",
        )?;
        positive(
            self.max_pair_scale_error,
            "calibration.max_pair_scale_error",
        )?;
        positive(
            self.max_misalignment_std_arcsec,
            "calibration.max_misalignment_std_arcsec",
        )?;
        positive(self.max_scale_error_std, "calibration.max_scale_error_std")?;
        positive(self.baseline_s, "calibration.baseline_s")?;
        check(
            self.baseline_s <= 300.0,
            "calibration.baseline_s",
            self.baseline_s,
            "at most 300 s",
        )?;
        positive(
            self.max_direction_change_deg,
            "calibration.max_direction_change_deg",
        )?;
        positive(
            self.quiet_rate_deg_per_s,
            "calibration.quiet_rate_deg_per_s",
        )?;
        positive(self.quiet_time_s, "calibration.quiet_time_s")?;
        positive(self.attempt_interval_s, "calibration.attempt_interval_s")?;
        Ok(())
    }
}

impl OrbitConfig {
    /// Check this section; the first offending key is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            self.altitude_km.is_finite()
                && self.altitude_km >= 100.0
                && self.altitude_km <= 100_000.0,
            "orbit.altitude_km",
            self.altitude_km,
            "between 100 and 100000 km",
        )?;
        check(
            self.inclination_deg.is_finite() && (0.0..=180.0).contains(&self.inclination_deg),
            "orbit.inclination_deg",
            self.inclination_deg,
            "between 0 and 180 deg",
        )?;
        finite(self.raan_deg, "orbit.raan_deg")?;
        finite(self.arg_latitude_deg, "orbit.arg_latitude_deg")?;
        finite(self.epoch_s, "orbit.epoch_s")?;
        Ok(())
    }
}
