//! The `[faults]` section of a scenario (or of a separate faults file given
//! to `ads-sim generate/emulate --faults FILE`): what goes wrong, when, and
//! how often. Every fault is a time window in run time (s since the
//! scenario start); single events (`at_s`) are windows of zero length. See
//! `sim/scenarios/README.md` for every field.
//!
//! Faults never touch the truth: they act on what the sensors put on the
//! bus, after the clean values have been drawn from the clean random
//! streams, and draw their own randomness from streams of their own
//! ([`super::fault_rng`]), so a run with faults carries exactly the clean
//! run's values wherever no fault acts.

use std::path::Path;

use ads_gateway::can::dbc::Database;
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::scenario::{in_range, FieldError};

/// Largest reorder window (frames).
pub const MAX_REORDER_WINDOW: u32 = 256;
/// Largest error-frame rate (frames per second of bus time).
pub const MAX_ERROR_FRAME_RATE_HZ: f64 = 1000.0;
/// Largest injected value error (arcsec): beyond this a "spike" is no longer
/// a plausible CRC-valid measurement.
pub const MAX_VALUE_ERROR_ARCSEC: f64 = 3600.0;
/// Largest vehicle clock step (s), well inside the 32-bit µs counter.
pub const MAX_CLOCK_STEP_S: f64 = 2000.0;

/// All faults of a run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FaultsConfig {
    /// Frames lost on the bus.
    pub frame_loss: Vec<FrameRateFault>,
    /// Frames with one bit flipped (the E2E CRC no longer matches).
    pub crc_corruption: Vec<FrameRateFault>,
    /// Frames delivered twice, bit for bit.
    pub duplicate: Vec<FrameRateFault>,
    /// Frames shuffled within windows of `window` consecutive frames.
    pub reorder: Vec<ReorderFault>,
    /// Nothing at all on the bus.
    pub bus_silence: Vec<Span>,
    /// CAN error frames at a given rate.
    pub error_frames: Vec<ErrorFrameFault>,
    /// CRC-valid IMU increments carrying an extra angle.
    pub imu_spike: Vec<ValueFault>,
    /// IMU samples not sent (the sample index jumps over them).
    pub imu_gap: Vec<Span>,
    /// IMU_Status other than ok.
    pub imu_status: Vec<ImuStatusFault>,
    /// CRC-valid star-tracker attitudes rotated by an extra angle.
    pub star_outlier: Vec<ValueFault>,
    /// Star-tracker measurements not sent.
    pub star_dropout: Vec<Span>,
    /// Star tracker reports ST_Valid = 0 (no solution).
    pub star_loss_of_lock: Vec<Span>,
    /// A sensor restarts: rolling counters from 0, IMU sample index moved.
    pub sensor_restart: Vec<SensorRestart>,
    /// The vehicle clock steps: every time of validity from `at_s` on moves.
    pub clock_step: Vec<ClockStep>,
}

/// A time window [start_s, end_s) in run time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Span {
    pub start_s: f64,
    pub end_s: f64,
}

/// A per-frame fault: each matching frame in the window is hit with
/// probability `rate`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameRateFault {
    pub start_s: f64,
    pub end_s: f64,
    /// Probability per frame, in [0, 1].
    pub rate: f64,
    /// DBC message names hit; empty = every sensor message.
    #[serde(default)]
    pub messages: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReorderFault {
    pub start_s: f64,
    pub end_s: f64,
    /// Frames permuted together (2..=256).
    pub window: u32,
    #[serde(default)]
    pub messages: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ErrorFrameFault {
    pub start_s: f64,
    pub end_s: f64,
    /// Error frames per second of bus time, evenly spaced.
    pub rate_hz: f64,
}

/// A CRC-valid value error of `size_arcsec`: a single sample or measurement
/// (the first one valid at or after `start_s`) when `end_s` is absent,
/// otherwise each one in [start_s, end_s) with probability `rate` (a burst
/// when `rate` = 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValueFault {
    pub start_s: f64,
    pub end_s: Option<f64>,
    #[serde(default = "one")]
    pub rate: f64,
    pub size_arcsec: f64,
    /// Direction (normalised); absent = a random direction per event.
    pub axis: Option<[f64; 3]>,
}

fn one() -> f64 {
    1.0
}

/// IMU_Status values a fault can report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImuStatusValue {
    Degraded,
    Saturated,
    Failed,
}

impl ImuStatusValue {
    /// The IMU_Status raw value (DBC comment: 1 degraded, 2 saturated, 3 failed).
    pub fn raw(self) -> u8 {
        match self {
            ImuStatusValue::Degraded => 1,
            ImuStatusValue::Saturated => 2,
            ImuStatusValue::Failed => 3,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuStatusFault {
    pub start_s: f64,
    pub end_s: f64,
    pub status: ImuStatusValue,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sensor {
    Imu,
    StarTracker,
}

/// A sensor restart at `at_s`: its rolling counters start again from 0 and
/// (IMU) its sample index moves by `sample_index_step` (mod 2¹⁶).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorRestart {
    pub at_s: f64,
    pub sensor: Sensor,
    #[serde(default)]
    pub sample_index_step: i32,
}

/// From `at_s` on, the times of validity of `sensors` (default both) are
/// `step_s` later (negative: earlier) than the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClockStep {
    pub at_s: f64,
    pub step_s: f64,
    #[serde(default = "both_sensors")]
    pub sensors: Vec<Sensor>,
}

fn both_sensors() -> Vec<Sensor> {
    vec![Sensor::Imu, Sensor::StarTracker]
}

/// A faults file: a `[faults]` section and nothing else.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FaultsFile {
    #[serde(default)]
    faults: FaultsConfig,
}

/// The sensor messages a frame fault may name.
pub const SENSOR_MESSAGES: [&str; 8] = [
    "IMU_Increment_XY",
    "IMU_Increment_Z",
    "IMU_Time",
    "ST_Quaternion_W",
    "ST_Quaternion_X",
    "ST_Quaternion_Y",
    "ST_Quaternion_Z",
    "ST_Time",
];

impl FaultsConfig {
    /// Parse a faults file (a `[faults]` section), unchecked.
    pub fn parse_file(text: &str, path: &Path) -> Result<Self, SimError> {
        let file: FaultsFile = toml::from_str(text).map_err(|e| SimError::ScenarioParse {
            file: path.to_path_buf(),
            message: e.to_string().trim_end().to_string(),
        })?;
        Ok(file.faults)
    }

    pub fn is_empty(&self) -> bool {
        self.count() == 0
    }

    /// Number of configured faults.
    pub fn count(&self) -> usize {
        self.frame_loss.len()
            + self.crc_corruption.len()
            + self.duplicate.len()
            + self.reorder.len()
            + self.bus_silence.len()
            + self.error_frames.len()
            + self.imu_spike.len()
            + self.imu_gap.len()
            + self.imu_status.len()
            + self.star_outlier.len()
            + self.star_dropout.len()
            + self.star_loss_of_lock.len()
            + self.sensor_restart.len()
            + self.clock_step.len()
    }

    /// Append another set of faults (a `--faults` file to a scenario's own).
    pub fn extend(&mut self, other: FaultsConfig) {
        self.frame_loss.extend(other.frame_loss);
        self.crc_corruption.extend(other.crc_corruption);
        self.duplicate.extend(other.duplicate);
        self.reorder.extend(other.reorder);
        self.bus_silence.extend(other.bus_silence);
        self.error_frames.extend(other.error_frames);
        self.imu_spike.extend(other.imu_spike);
        self.imu_gap.extend(other.imu_gap);
        self.imu_status.extend(other.imu_status);
        self.star_outlier.extend(other.star_outlier);
        self.star_dropout.extend(other.star_dropout);
        self.star_loss_of_lock.extend(other.star_loss_of_lock);
        self.sensor_restart.extend(other.sensor_restart);
        self.clock_step.extend(other.clock_step);
    }

    /// Check every value against its physical range (`duration_s`: the run).
    pub fn validate(&self, duration_s: f64) -> Result<(), FieldError> {
        let key = |kind: &str, i: usize, field: &str| format!("faults.{kind}[{i}].{field}");
        let db = Database::builtin_ads();
        for (kind, list) in [
            ("frame_loss", &self.frame_loss),
            ("crc_corruption", &self.crc_corruption),
            ("duplicate", &self.duplicate),
        ] {
            for (i, f) in list.iter().enumerate() {
                window(f.start_s, f.end_s, duration_s, &|n| key(kind, i, n))?;
                probability(f.rate, &key(kind, i, "rate"))?;
                messages(&f.messages, &db, &key(kind, i, "messages"))?;
            }
        }
        for (i, f) in self.reorder.iter().enumerate() {
            window(f.start_s, f.end_s, duration_s, &|n| key("reorder", i, n))?;
            in_range(
                f64::from(f.window),
                2.0,
                f64::from(MAX_REORDER_WINDOW),
                &key("reorder", i, "window"),
                "frames",
            )?;
            messages(&f.messages, &db, &key("reorder", i, "messages"))?;
        }
        for (kind, list) in [
            ("bus_silence", &self.bus_silence),
            ("imu_gap", &self.imu_gap),
            ("star_dropout", &self.star_dropout),
            ("star_loss_of_lock", &self.star_loss_of_lock),
        ] {
            for (i, s) in list.iter().enumerate() {
                window(s.start_s, s.end_s, duration_s, &|n| key(kind, i, n))?;
            }
        }
        for (i, f) in self.error_frames.iter().enumerate() {
            window(f.start_s, f.end_s, duration_s, &|n| {
                key("error_frames", i, n)
            })?;
            in_range(
                f.rate_hz,
                f64::MIN_POSITIVE,
                MAX_ERROR_FRAME_RATE_HZ,
                &key("error_frames", i, "rate_hz"),
                "Hz",
            )?;
        }
        for (kind, list) in [
            ("imu_spike", &self.imu_spike),
            ("star_outlier", &self.star_outlier),
        ] {
            for (i, f) in list.iter().enumerate() {
                let end = f.end_s.unwrap_or(f.start_s);
                window(f.start_s, end, duration_s, &|n| key(kind, i, n))?;
                probability(f.rate, &key(kind, i, "rate"))?;
                in_range(
                    f.size_arcsec,
                    0.0,
                    MAX_VALUE_ERROR_ARCSEC,
                    &key(kind, i, "size_arcsec"),
                    "arcsec",
                )?;
                if let Some(axis) = f.axis {
                    let norm = axis.iter().map(|a| a * a).sum::<f64>().sqrt();
                    if !(norm.is_finite() && norm > 1e-9) {
                        return Err(FieldError::new(
                            key(kind, i, "axis"),
                            format!("must be a nonzero finite vector (got {axis:?})"),
                        ));
                    }
                }
            }
        }
        for (i, f) in self.imu_status.iter().enumerate() {
            window(f.start_s, f.end_s, duration_s, &|n| key("imu_status", i, n))?;
        }
        for (i, f) in self.sensor_restart.iter().enumerate() {
            in_range(
                f.at_s,
                0.0,
                duration_s,
                &key("sensor_restart", i, "at_s"),
                "s",
            )?;
            in_range(
                f64::from(f.sample_index_step),
                -65535.0,
                65535.0,
                &key("sensor_restart", i, "sample_index_step"),
                "samples",
            )?;
            if f.sensor == Sensor::StarTracker && f.sample_index_step != 0 {
                return Err(FieldError::new(
                    key("sensor_restart", i, "sample_index_step"),
                    "the star tracker has no sample index (use sensor = \"imu\")",
                ));
            }
        }
        for (i, f) in self.clock_step.iter().enumerate() {
            in_range(f.at_s, 0.0, duration_s, &key("clock_step", i, "at_s"), "s")?;
            in_range(
                f.step_s,
                -MAX_CLOCK_STEP_S,
                MAX_CLOCK_STEP_S,
                &key("clock_step", i, "step_s"),
                "s",
            )?;
            let us = f.step_s * 1e6;
            if (us - us.round()).abs() > 1e-6 || f.step_s == 0.0 {
                return Err(FieldError::new(
                    key("clock_step", i, "step_s"),
                    format!(
                        "must be a nonzero whole number of microseconds (got {})",
                        f.step_s
                    ),
                ));
            }
            if f.sensors.is_empty() {
                return Err(FieldError::new(
                    key("clock_step", i, "sensors"),
                    "must name at least one sensor",
                ));
            }
        }
        Ok(())
    }
}

fn probability(value: f64, field: &str) -> Result<(), FieldError> {
    in_range(value, 0.0, 1.0, field, "(a probability)")
}

fn window(
    start: f64,
    end: f64,
    duration_s: f64,
    key: &dyn Fn(&str) -> String,
) -> Result<(), FieldError> {
    in_range(start, 0.0, duration_s, &key("start_s"), "s (the run)")?;
    in_range(
        end,
        start,
        duration_s,
        &key("end_s"),
        "s (start_s to the run end)",
    )
}

fn messages(names: &[String], db: &Database, field: &str) -> Result<(), FieldError> {
    for name in names {
        if !SENSOR_MESSAGES.contains(&name.as_str()) || db.message_by_name(name).is_none() {
            return Err(FieldError::new(
                field,
                format!(
                    "{name:?} is not a sensor message (one of {})",
                    SENSOR_MESSAGES.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;

    fn parse(text: &str) -> FaultsConfig {
        FaultsConfig::parse_file(text, Path::new("f.toml")).unwrap()
    }

    #[test]
    fn a_faults_file_parses_every_kind() {
        let f = parse(
            r#"
[[faults.frame_loss]]
start_s = 1
end_s = 2
rate = 0.1
messages = ["IMU_Increment_XY"]
[[faults.imu_spike]]
start_s = 3
size_arcsec = 100
[[faults.clock_step]]
at_s = 5
step_s = -60
"#,
        );
        assert_eq!(f.count(), 3);
        assert_eq!(f.imu_spike[0].rate, 1.0);
        assert_eq!(f.clock_step[0].sensors.len(), 2);
        f.validate(10.0).unwrap();
    }

    #[test]
    fn unknown_fields_and_kinds_are_rejected() {
        for text in [
            "[[faults.frame_los]]\nstart_s = 1\nend_s = 2\nrate = 0.1\n",
            "[[faults.frame_loss]]\nstart_s = 1\nend_s = 2\nrate = 0.1\nrat = 2\n",
            "[other]\n",
        ] {
            assert!(FaultsConfig::parse_file(text, Path::new("f.toml")).is_err());
        }
    }

    #[test]
    fn out_of_range_values_name_their_key() {
        let cases = [
            (
                "[[faults.frame_loss]]\nstart_s = 1\nend_s = 2\nrate = 1.5\n",
                "faults.frame_loss[0].rate",
            ),
            (
                "[[faults.frame_loss]]\nstart_s = 1\nend_s = 200\nrate = 0.5\n",
                "faults.frame_loss[0].end_s",
            ),
            (
                "[[faults.reorder]]\nstart_s = 1\nend_s = 2\nwindow = 100000\n",
                "faults.reorder[0].window",
            ),
            (
                "[[faults.error_frames]]\nstart_s = 1\nend_s = 2\nrate_hz = 1e9\n",
                "faults.error_frames[0].rate_hz",
            ),
            (
                "[[faults.star_outlier]]\nstart_s = 1\nsize_arcsec = 1e9\n",
                "faults.star_outlier[0].size_arcsec",
            ),
            (
                "[[faults.clock_step]]\nat_s = 1\nstep_s = 1e-9\n",
                "faults.clock_step[0].step_s",
            ),
            (
                "[[faults.duplicate]]\nstart_s = 1\nend_s = 2\nrate = 0.5\nmessages = [\"ADS_Status\"]\n",
                "faults.duplicate[0].messages",
            ),
            (
                "[[faults.sensor_restart]]\nat_s = 1\nsensor = \"star_tracker\"\nsample_index_step = 4\n",
                "faults.sensor_restart[0].sample_index_step",
            ),
        ];
        for (text, key) in cases {
            let err = parse(text).validate(100.0).unwrap_err();
            assert_eq!(err.field, key, "{text}: {}", err.reason);
        }
    }
}
