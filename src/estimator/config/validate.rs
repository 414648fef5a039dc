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

/// lo ≤ value ≤ hi, finite.
pub(super) fn within(
    value: f64,
    key: &'static str,
    lo: f64,
    hi: f64,
    expected: &'static str,
) -> Result<(), ConfigError> {
    check(
        value.is_finite() && (lo..=hi).contains(&value),
        key,
        value,
        expected,
    )
}

fn finite(value: f64, key: &'static str) -> Result<(), ConfigError> {
    check(value.is_finite(), key, value, "a finite number")
}

impl ImuConfig {
    /// Check this section; the first offending key is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(self.period_s, "imu.period_s")?;
        check(
            self.period_s >= 1e-4,
            "imu.period_s",
            self.period_s,
            "at least 1e-4 s (an IMU of at most 10 kHz)",
        )?;
        check(
            self.period_s <= 0.1,
            "imu.period_s",
            self.period_s,
            "at most 0.1 s",
        )?;
        positive(self.increment_noise_arcsec, "imu.increment_noise_arcsec")?;
        within(
            self.increment_noise_arcsec,
            "imu.increment_noise_arcsec",
            0.0,
            3600.0,
            "at most 3600 arcsec per increment",
        )?;
        within(
            self.bias_random_walk_arcsec_per_s_per_sqrt_s,
            "imu.bias_random_walk_arcsec_per_s_per_sqrt_s",
            0.0,
            10.0,
            "between 0 and 10 arcsec/s/√s",
        )?;
        within(
            self.initial_bias_sigma_arcsec_per_s,
            "imu.initial_bias_sigma_arcsec_per_s",
            0.0,
            3600.0,
            "at most 3600 arcsec/s (1 deg/s)",
        )?;
        non_negative(
            self.bias_random_walk_arcsec_per_s_per_sqrt_s,
            "imu.bias_random_walk_arcsec_per_s_per_sqrt_s",
        )?;
        positive(
            self.initial_bias_sigma_arcsec_per_s,
            "imu.initial_bias_sigma_arcsec_per_s",
        )?;
        check(
            self.max_bridged_gap_samples <= 16,
            "imu.max_bridged_gap_samples",
            self.max_bridged_gap_samples,
            "at most 16 samples",
        )?;
        positive(self.time_tolerance_s, "imu.time_tolerance_s")?;
        check(
            self.time_tolerance_s < 0.5 * self.period_s,
            "imu.time_tolerance_s",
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

impl StarHeadConfig {
    /// Check one head (`number` from 1, named in the value of an error).
    pub fn validate(&self, number: usize) -> Result<(), ConfigError> {
        let q = self.q_body_to_sensor;
        let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
        check(
            norm.is_finite() && (norm - 1.0).abs() <= 1e-6,
            "star_tracker.heads.q_body_to_sensor",
            format!("{q:?} (head {number}, norm {norm})"),
            "a unit quaternion [w, x, y, z] (norm 1 within 1e-6)",
        )?;
        for (sigma, key) in [
            (
                self.cross_boresight_noise_arcsec,
                "star_tracker.heads.cross_boresight_noise_arcsec",
            ),
            (
                self.boresight_noise_arcsec,
                "star_tracker.heads.boresight_noise_arcsec",
            ),
        ] {
            check(
                sigma.is_finite() && (1e-3..=3600.0).contains(&sigma),
                key,
                format!("{sigma} (head {number})"),
                "between 0.001 and 3600 arcsec",
            )?;
        }
        Ok(())
    }
}

impl StarTrackerConfig {
    /// Check this section; the first offending key is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(self.noise_arcsec, "star_tracker.noise_arcsec")?;
        within(
            self.noise_arcsec,
            "star_tracker.noise_arcsec",
            0.0,
            3600.0,
            "at most 3600 arcsec",
        )?;
        positive(self.period_s, "star_tracker.period_s")?;
        within(
            self.period_s,
            "star_tracker.period_s",
            1e-3,
            100.0,
            "between 0.001 and 100 s",
        )?;
        positive(self.max_age_s, "star_tracker.max_age_s")?;
        check(
            self.max_age_s <= 3.5,
            "star_tracker.max_age_s",
            self.max_age_s,
            "at most 3.5 s (the estimate history holds 4 s)",
        )?;
        positive(self.timeout_s, "star_tracker.timeout_s")?;
        within(
            self.timeout_s,
            "star_tracker.timeout_s",
            0.0,
            3600.0,
            "at most 3600 s",
        )?;
        within(
            self.innovation_gate_sigma,
            "star_tracker.innovation_gate_sigma",
            3.0,
            100.0,
            "between 3 and 100",
        )?;
        within(
            self.innovation_gate_floor_arcsec,
            "star_tracker.innovation_gate_floor_arcsec",
            0.0,
            3600.0,
            "at most 3600 arcsec",
        )?;
        check(
            self.reinitialise_after_rejections <= MAX_REINITIALISE_AFTER_REJECTIONS,
            "star_tracker.reinitialise_after_rejections",
            self.reinitialise_after_rejections,
            "at most 16 (the rejected measurements are kept for the bias re-estimate)",
        )?;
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
        check(
            self.heads.len() <= MAX_STAR_HEADS,
            "star_tracker.heads",
            self.heads.len(),
            "at most 3 heads (each its own DBC message set)",
        )?;
        for (i, head) in self.heads.iter().enumerate() {
            head.validate(i + 1)?;
        }
        Ok(())
    }
}

impl ObserverConfig {
    /// Check this section; the first offending key is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let (lo, hi) = GAIN_SCALE_RANGE;
        within(
            self.gain_scale,
            "observer.gain_scale",
            lo,
            hi,
            "between 0.1 and 10 (1: the tuned gains)",
        )
    }
}

impl MekfConfig {
    /// Check this section; the first offending key is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check(
            self.innovation_gate_chi2.is_finite()
                && (7.81..=1e4).contains(&self.innovation_gate_chi2),
            "mekf.innovation_gate_chi2",
            self.innovation_gate_chi2,
            "between 7.81 (95 % point of chi-square, 3 dof) and 10000",
        )?;
        if let Some(rw) = self.bias_random_walk_arcsec_per_s_per_sqrt_s {
            within(
                rw,
                "mekf.bias_random_walk_arcsec_per_s_per_sqrt_s",
                0.0,
                1.0,
                "between 0 and 1 arcsec/s per √s",
            )?;
        }
        if let Some(rw) = self.bias_acceleration_random_walk_arcsec_per_s2_per_sqrt_s {
            within(
                rw,
                "mekf.bias_acceleration_random_walk_arcsec_per_s2_per_sqrt_s",
                0.0,
                0.1,
                "between 0 and 0.1 arcsec/s² per √s",
            )?;
        }
        within(
            self.initial_bias_rate_sigma_arcsec_per_s2,
            "mekf.initial_bias_rate_sigma_arcsec_per_s2",
            0.0,
            1.0,
            "between 0 and 1 arcsec/s²",
        )?;
        if let Some(period) = self.thermal_period_s {
            within(
                period,
                "mekf.thermal_period_s",
                600.0,
                200_000.0,
                "between 600 and 200000 s (low orbits to beyond geostationary)",
            )?;
        }
        within(
            self.initial_thermal_amplitude_sigma_arcsec_per_s,
            "mekf.initial_thermal_amplitude_sigma_arcsec_per_s",
            0.0,
            1.0,
            "between 0 and 1 arcsec/s",
        )?;
        within(
            self.calibration_filter_attitude_weight,
            "mekf.calibration_filter_attitude_weight",
            0.0,
            1.0,
            "between 0 (the MEKF's attitude) and 1 (the calibration filter's)",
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
        within(
            self.bias_forecast_window_s,
            "gating.bias_forecast_window_s",
            0.0,
            600.0,
            "at most 600 s (one stored b̂ per main period)",
        )?;
        within(
            self.maneuver_rate_deg_per_s,
            "gating.maneuver_rate_deg_per_s",
            0.0,
            180.0,
            "at most 180 deg/s",
        )?;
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
            check(
                value <= if key.ends_with("arcsec") { 3600.0 } else { 0.1 },
                key,
                value,
                "at most 0.1 (scale) or 3600 arcsec (misalignment)",
            )?;
        }
        check(
            self.calibrated_sigma_factor.is_finite()
                && (1.0..=100.0).contains(&self.calibrated_sigma_factor),
            "compensation.calibrated_sigma_factor",
            self.calibrated_sigma_factor,
            "between 1 and 100",
        )?;
        for (value, key, max) in [
            (
                self.error_bias_random_walk_arcsec_per_s_per_sqrt_s,
                "compensation.error_bias_random_walk_arcsec_per_s_per_sqrt_s",
                0.1,
            ),
            (
                self.error_bias_ramp_arcsec_per_s2,
                "compensation.error_bias_ramp_arcsec_per_s2",
                0.01,
            ),
        ] {
            non_negative(value, key)?;
            check(
                value <= max,
                key,
                value,
                "at most 0.1 (random walk) or 0.01 (ramp)",
            )?;
        }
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
        self.validate_acceptance()?;
        self.validate_timing()?;
        self.validate_filter()?;
        self.validate_head_mounting()
    }

    /// The prior of the heads' mounting errors: above what the filter's
    /// small-angle model holds (1°) is a wrong configuration, not a mount.
    /// The significance of an applied one: beyond 10σ a Gaussian estimate
    /// never gets, so a larger setting would apply nothing.
    fn validate_head_mounting(&self) -> Result<(), ConfigError> {
        within(
            self.filter_head_mounting_sigma_arcsec,
            "calibration.filter_head_mounting_sigma_arcsec",
            0.01,
            3600.0,
            "between 0.01 and 3600 arcsec",
        )?;
        within(
            self.head_mounting_significance,
            "calibration.head_mounting_significance",
            0.0,
            10.0,
            "between 0 and 10 (sigma)",
        )
    }

    /// The calibration filter's tuning and acceptance (the method and model
    /// are enums: serde refuses other names at load).
    fn validate_filter(&self) -> Result<(), ConfigError> {
        within(
            self.filter_max_sigma_arcsec,
            "calibration.filter_max_sigma_arcsec",
            1e-4,
            60.0,
            "between 1e-4 and 60 arcsec",
        )?;
        within(
            self.filter_improvement_factor,
            "calibration.filter_improvement_factor",
            1.05,
            100.0,
            "between 1.05 and 100",
        )?;
        within(
            self.filter_bias_random_walk_arcsec_per_s_per_sqrt_s,
            "calibration.filter_bias_random_walk_arcsec_per_s_per_sqrt_s",
            1e-7,
            1.0,
            "between 1e-7 and 1 arcsec/s/√s",
        )?;
        within(
            self.filter_parameter_random_walk_arcsec_per_sqrt_s,
            "calibration.filter_parameter_random_walk_arcsec_per_sqrt_s",
            0.0,
            1.0,
            "between 0 and 1 arcsec/√s",
        )?;
        check(
            !(self.gyro_model == GyroModel::Full && self.method == CalibrationMethod::Quest),
            "calibration.gyro_model",
            "full",
            "\"paper\" with method = \"quest\" (the full model needs the filter)",
        )
    }

    /// Rates and thresholds a pair and a solution must meet.
    fn validate_acceptance(&self) -> Result<(), ConfigError> {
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
        Ok(())
    }

    /// Baselines, quiet intervals and attempts.
    fn validate_timing(&self) -> Result<(), ConfigError> {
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
        within(
            self.quiet_time_s,
            "calibration.quiet_time_s",
            0.0,
            3600.0,
            "at most 3600 s",
        )?;
        within(
            self.max_rate_deg_per_s,
            "calibration.max_rate_deg_per_s",
            0.0,
            180.0,
            "at most 180 deg/s",
        )?;
        within(
            self.quiet_rate_deg_per_s,
            "calibration.quiet_rate_deg_per_s",
            0.0,
            180.0,
            "at most 180 deg/s",
        )?;
        within(
            self.max_direction_change_deg,
            "calibration.max_direction_change_deg",
            0.0,
            180.0,
            "at most 180 deg",
        )?;
        check(
            self.min_pairs <= 1_000_000,
            "calibration.min_pairs",
            self.min_pairs,
            "at most 1000000",
        )?;
        if let Some(interval) = self.attempt_interval_s {
            positive(interval, "calibration.attempt_interval_s")?;
            within(
                interval,
                "calibration.attempt_interval_s",
                0.0,
                86400.0,
                "at most 86400 s",
            )?;
        }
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

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// (TOML, key the error must name)
    const OUT_OF_RANGE: &[(&str, &str)] = &[
        (
            "[gating]\nbias_forecast_window_s = 1e9",
            "gating.bias_forecast_window_s",
        ),
        ("[imu]\nperiod_s = 1e-9", "imu.period_s"),
        (
            "[imu]\nincrement_noise_arcsec = -1",
            "imu.increment_noise_arcsec",
        ),
        ("[imu]\ntime_tolerance_s = 1", "imu.time_tolerance_s"),
        ("[star_tracker]\nperiod_s = 1e6", "star_tracker.period_s"),
        ("[star_tracker]\nmax_age_s = -1", "star_tracker.max_age_s"),
        ("[star_tracker]\ntimeout_s = 1e12", "star_tracker.timeout_s"),
        (
            "[star_tracker]\nreinitialise_after_rejections = 100000",
            "star_tracker.reinitialise_after_rejections",
        ),
        ("[calibration]\nbaseline_s = 1e9", "calibration.baseline_s"),
        (
            "[calibration]\nattempt_interval_s = 1e12",
            "calibration.attempt_interval_s",
        ),
        (
            "[calibration]\nmin_pairs = 4000000000",
            "calibration.min_pairs",
        ),
        (
            "[compensation]\nscale_sigma_calibrated = 5",
            "compensation.scale_sigma_calibrated",
        ),
        ("[orbit]\naltitude_km = 1e9", "orbit.altitude_km"),
        ("[mekf]\nthermal_period_s = 10", "mekf.thermal_period_s"),
        ("[mekf]\nthermal_period_s = 1e7", "mekf.thermal_period_s"),
        (
            "[mekf]\ninitial_thermal_amplitude_sigma_arcsec_per_s = -0.1",
            "mekf.initial_thermal_amplitude_sigma_arcsec_per_s",
        ),
        (
            "[mekf]\ninitial_thermal_amplitude_sigma_arcsec_per_s = 5",
            "mekf.initial_thermal_amplitude_sigma_arcsec_per_s",
        ),
        (
            "[mekf]\ncalibration_filter_attitude_weight = 1.5",
            "mekf.calibration_filter_attitude_weight",
        ),
        (
            "[mekf]\ncalibration_filter_attitude_weight = -0.1",
            "mekf.calibration_filter_attitude_weight",
        ),
        ("[observer]\ngain_scale = 20", "observer.gain_scale"),
        ("[observer]\ngain_scale = 0.05", "observer.gain_scale"),
        ("[observer]\ngain_scale = nan", "observer.gain_scale"),
        (
            "[[star_tracker.heads]]\nq_body_to_sensor = [1.0, 0.1, 0.0, 0.0]\ncross_boresight_noise_arcsec = 1.0\nboresight_noise_arcsec = 8.0",
            "star_tracker.heads.q_body_to_sensor",
        ),
        (
            "[[star_tracker.heads]]\nq_body_to_sensor = [1.0, 0.0, 0.0, 0.0]\ncross_boresight_noise_arcsec = 0.0\nboresight_noise_arcsec = 8.0",
            "star_tracker.heads.cross_boresight_noise_arcsec",
        ),
        (
            "[[star_tracker.heads]]\nq_body_to_sensor = [1.0, 0.0, 0.0, 0.0]\ncross_boresight_noise_arcsec = 1.0\nboresight_noise_arcsec = 1e5",
            "star_tracker.heads.boresight_noise_arcsec",
        ),
        (
            "[[star_tracker.heads]]\nq_body_to_sensor = [1.0, 0.0, 0.0, 0.0]\ncross_boresight_noise_arcsec = 1.0\nboresight_noise_arcsec = nan",
            "star_tracker.heads.boresight_noise_arcsec",
        ),
    ];

    #[test]
    fn at_most_three_star_tracker_heads() {
        let head = "[[star_tracker.heads]]\nq_body_to_sensor = [1.0, 0.0, 0.0, 0.0]\ncross_boresight_noise_arcsec = 1.0\nboresight_noise_arcsec = 8.0\n";
        let three = EstimatorConfig::from_toml(&head.repeat(3)).unwrap();
        assert_eq!(three.star_tracker.head_count(), 3);
        let err = EstimatorConfig::from_toml(&head.repeat(4)).unwrap_err();
        assert!(err.to_string().contains("star_tracker.heads"), "{err}");
        assert_eq!(EstimatorConfig::default().star_tracker.head_count(), 1);
    }

    #[test]
    fn out_of_range_values_name_their_key() {
        for (text, key) in OUT_OF_RANGE {
            match EstimatorConfig::from_toml(text) {
                Err(ConfigLoadError::Invalid(e)) => assert_eq!(e.key, *key, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
    }

    #[test]
    fn every_key_named_is_dotted_by_its_section() {
        let sections = [
            "imu.",
            "filter.",
            "star_tracker.",
            "gating.",
            "compensation.",
            "integration.",
            "calibration.",
            "orbit.",
            "mekf.",
            "observer.",
        ];
        let source = include_str!("validate.rs");
        for line in source.lines().map(str::trim) {
            if line.starts_with('"') && line.contains('.') && !line.contains(' ') {
                assert!(
                    sections.iter().any(|s| line.starts_with(&format!("\"{s}"))),
                    "{line}"
                );
            }
        }
    }
}
