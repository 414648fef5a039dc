//! The `[supervision]` configuration: the limits the gateway holds its
//! sensors to, and the time-outs after which it calls a sensor lost.
//!
//! Values are in the units engineers quote (deg/s, deg/s², s, samples) and
//! each has a physical range checked at load ([`SupervisionConfig::validate`]);
//! [`SupervisionConfig::assembly_limits`] gives them to sensor assembly in SI.

use serde::{Deserialize, Serialize};

use crate::gateway::sensors::imu_reorder::MAX_DEPTH as MAX_REORDER_DEPTH;
use crate::units::DEG;

/// A value outside its range: the key, the value and the range, for
/// [`crate::gateway::config::ConfigError::Invalid`].
#[derive(Debug, Clone, PartialEq)]
pub struct RangeError {
    pub key: &'static str,
    pub value: String,
    pub expected: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisionConfig {
    /// IMU plausibility: the largest body rate about any gyro axis (deg/s);
    /// a sample whose increment means a faster rate is rejected.
    pub imu_max_rate_deg_s: f64,
    /// IMU plausibility: the largest change of rate between samples
    /// (deg/s²); a sample that jumps by more (a spike) is rejected.
    pub imu_max_accel_deg_s2: f64,
    /// An IMU sample index this many samples or more behind the last one is
    /// a sensor restart; a smaller step back is a late or repeated sample.
    pub imu_restart_back_samples: u32,
    /// An `IMU_Time` more than this off the time the sample count predicts
    /// is a vehicle clock step (s).
    pub clock_step_tolerance_s: f64,
    /// IMU samples arriving up to this many places out of order are put
    /// back in sequence; a missing one is waited for until this many later
    /// samples are in (at most (depth + 1)·T_q of bus time, 70 ms at 8 and
    /// 128 Hz: inside the 156.25-ms output delay). 0 = no reordering.
    pub imu_reorder_depth_samples: u32,

    /// An `ST_Time` more than this off the star tracker's own cadence is a
    /// star-tracker clock step (s): well above its timing jitter (±2 ms in
    /// the paper's scenario), well below half its period.
    pub star_clock_step_tolerance_s: f64,
    /// No IMU sample for this long (receive time, s): the IMU is lost.
    pub imu_timeout_s: f64,
    /// No star-tracker measurement for this long (receive time, s): the
    /// star tracker is lost.
    pub star_timeout_s: f64,
}

impl Default for SupervisionConfig {
    fn default() -> Self {
        Self {
            imu_max_rate_deg_s: 10.0,
            imu_max_accel_deg_s2: 10.0,
            imu_restart_back_samples: 128,
            clock_step_tolerance_s: 0.002,
            imu_reorder_depth_samples: 8,

            star_clock_step_tolerance_s: 0.02,
            imu_timeout_s: 0.1,
            star_timeout_s: 5.0,
        }
    }
}

/// The IMU checks of sensor assembly, in SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AssemblyLimits {
    pub max_rate_rad_s: f64,
    pub max_accel_rad_s2: f64,
    pub restart_back_samples: u16,
    pub clock_step_tolerance_s: f64,
    pub reorder_depth: u16,

    pub star_clock_step_tolerance_s: f64,
}

impl Default for AssemblyLimits {
    fn default() -> Self {
        SupervisionConfig::default().assembly_limits()
    }
}

/// `Ok` when `value` is finite and within `[lo, hi]` (in `unit`).
pub fn in_range(
    key: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    unit: &str,
) -> Result<(), RangeError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(RangeError {
            key,
            value: value.to_string(),
            expected: format!("{lo} to {hi} {unit}"),
        })
    }
}

impl SupervisionConfig {
    /// Checks every value against its physical range.
    pub fn validate(&self) -> Result<(), RangeError> {
        // Above 1000 deg/s no spacecraft gyro reads, and the DBC increment
        // range (±1677.7″ per 1/128 s sample) ends near 60 deg/s anyway.
        in_range(
            "imu_max_rate_deg_s",
            self.imu_max_rate_deg_s,
            0.001,
            1000.0,
            "deg/s",
        )?;
        in_range(
            "imu_max_accel_deg_s2",
            self.imu_max_accel_deg_s2,
            0.001,
            1e6,
            "deg/s²",
        )?;
        // At most half the 16-bit index range: a bigger step back cannot be
        // told from a step forward.
        let back = self.imu_restart_back_samples;
        if !(2..=32_767).contains(&back) {
            return Err(RangeError {
                key: "imu_restart_back_samples",
                value: back.to_string(),
                expected: "2 to 32767 samples".into(),
            });
        }
        in_range(
            "clock_step_tolerance_s",
            self.clock_step_tolerance_s,
            1e-6,
            10.0,
            "s",
        )?;
        // Bounded by the 4-bit E2E counter a lone XY frame is placed by
        // (see `sensors::imu_reorder::MAX_DEPTH`).
        let depth = self.imu_reorder_depth_samples;
        if depth > u32::from(MAX_REORDER_DEPTH) {
            return Err(RangeError {
                key: "imu_reorder_depth_samples",
                value: depth.to_string(),
                expected: format!("0 to {MAX_REORDER_DEPTH} samples"),
            });
        }

        in_range(
            "star_clock_step_tolerance_s",
            self.star_clock_step_tolerance_s,
            1e-4,
            1.0,
            "s",
        )?;
        in_range("imu_timeout_s", self.imu_timeout_s, 0.001, 60.0, "s")?;
        in_range("star_timeout_s", self.star_timeout_s, 0.01, 3600.0, "s")?;
        Ok(())
    }

    pub fn assembly_limits(&self) -> AssemblyLimits {
        AssemblyLimits {
            max_rate_rad_s: self.imu_max_rate_deg_s * DEG,
            max_accel_rad_s2: self.imu_max_accel_deg_s2 * DEG,
            restart_back_samples: self.imu_restart_back_samples.clamp(2, 32_767) as u16,
            clock_step_tolerance_s: self.clock_step_tolerance_s,
            reorder_depth: self
                .imu_reorder_depth_samples
                .min(u32::from(MAX_REORDER_DEPTH)) as u16,
            star_clock_step_tolerance_s: self.star_clock_step_tolerance_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_in_range() {
        assert_eq!(SupervisionConfig::default().validate(), Ok(()));
    }

    #[test]
    fn an_out_of_range_value_is_named_with_its_range() {
        let config = SupervisionConfig {
            imu_timeout_s: f64::INFINITY,
            ..SupervisionConfig::default()
        };
        let e = config.validate().err();
        assert_eq!(e.as_ref().map(|e| e.key), Some("imu_timeout_s"));
        assert_eq!(e.map(|e| e.expected), Some("0.001 to 60 s".to_string()));
        let config = SupervisionConfig {
            imu_restart_back_samples: 40_000,
            ..SupervisionConfig::default()
        };
        assert_eq!(
            config.validate().err().map(|e| e.key),
            Some("imu_restart_back_samples")
        );
        let config = SupervisionConfig {
            imu_reorder_depth_samples: 13,
            ..SupervisionConfig::default()
        };
        let e = config.validate().err();
        assert_eq!(e.as_ref().map(|e| e.key), Some("imu_reorder_depth_samples"));
        assert_eq!(e.map(|e| e.expected), Some("0 to 12 samples".to_string()));
    }
}
