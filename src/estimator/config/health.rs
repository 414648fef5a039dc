//! When an output may be flagged healthy: thresholds on the uncertainty the
//! filter in use carries (the observer's single-axis covariance, or the
//! MEKF's), so that `ESTIMATE_UNCONVERGED` says what the estimator knows
//! about its own error instead of counting fusions.

use super::validate::within;
use super::{ConfigError, ARCSEC};
use serde::{Deserialize, Serialize};

/// `[health]`: the convergence thresholds of `ESTIMATE_UNCONVERGED`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HealthConfig {
    /// The estimate is unconverged while the 1σ of the bias error about any
    /// axis exceeds this (arcsec/s): before the first fixes (prior
    /// 1″/s), after a re-initialisation that re-estimated the bias, after a
    /// maneuver before calibration (the residual scale and misalignment
    /// error moves the apparent bias). The default, 0.05″/s, builds 0.18″ —
    /// about half the star tracker's σ — over the 3.5-s star-tracker
    /// timeout.
    pub max_bias_sigma_arcsec_per_s: f64,
    /// The estimate is unconverged while the 1σ of the attitude error about
    /// any axis exceeds this (arcsec): long inertial propagation, a slew
    /// with an uncalibrated IMU.
    pub max_attitude_sigma_arcsec: f64,
}

impl Default for HealthConfig {
    fn default() -> Self {
        HealthConfig {
            max_bias_sigma_arcsec_per_s: 0.05,
            max_attitude_sigma_arcsec: 20.0,
        }
    }
}

impl HealthConfig {
    /// Check this section; the first offending key is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        within(
            self.max_bias_sigma_arcsec_per_s,
            "health.max_bias_sigma_arcsec_per_s",
            1e-6,
            3600.0,
            "between 1e-6 and 3600 arcsec/s",
        )?;
        within(
            self.max_attitude_sigma_arcsec,
            "health.max_attitude_sigma_arcsec",
            1e-3,
            3600.0,
            "between 0.001 and 3600 arcsec",
        )
    }

    /// The bias threshold (rad/s).
    pub fn max_bias_sigma(&self) -> f64 {
        self.max_bias_sigma_arcsec_per_s * ARCSEC
    }

    /// The attitude threshold (rad).
    pub fn max_attitude_sigma(&self) -> f64 {
        self.max_attitude_sigma_arcsec * ARCSEC
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_pass_and_out_of_range_values_name_their_key() {
        assert!(HealthConfig::default().validate().is_ok());
        for (config, key) in [
            (
                HealthConfig {
                    max_bias_sigma_arcsec_per_s: 0.0,
                    ..HealthConfig::default()
                },
                "health.max_bias_sigma_arcsec_per_s",
            ),
            (
                HealthConfig {
                    max_attitude_sigma_arcsec: f64::NAN,
                    ..HealthConfig::default()
                },
                "health.max_attitude_sigma_arcsec",
            ),
            (
                HealthConfig {
                    max_attitude_sigma_arcsec: 1e9,
                    ..HealthConfig::default()
                },
                "health.max_attitude_sigma_arcsec",
            ),
        ] {
            assert_eq!(config.validate().expect_err("out of range").key, key);
        }
    }
}
