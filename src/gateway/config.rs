//! The gateway's configuration file (TOML), shared by `run` and `replay`.
//!
//! Every key has a default, so no file is needed with `dbc/ads.dbc`; the
//! example `examples/gateway.toml` documents each key. Unknown keys are
//! rejected. [`GatewayConfig::resolve`] loads the DBC files and checks every
//! mapping name against them, so a bad configuration fails at start with a
//! message naming the key, the value and what was expected.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::can::dbc::{Database, DbcError};
use crate::estimator::config::EstimatorConfig;
use crate::gateway::mapping::{
    MappingError, OutputMapping, ResolvedOutputMapping, ResolvedSensorMapping, SensorMapping,
};
use crate::gateway::supervision::{self, SupervisionConfig};

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read configuration {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("configuration {path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("configuration key `{key}` = {value}: expected {expected}")]
    Invalid {
        key: String,
        value: String,
        expected: String,
    },
    #[error("DBC: {0}")]
    Dbc(#[from] DbcError),
    #[error("{0}")]
    Mapping(#[from] MappingError),
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BusConfig {
    /// Interface to read sensor frames from (the `--iface` option overrides it).
    pub iface: Option<String>,
    /// Interface to write outputs to; default: the input interface.
    pub output_iface: Option<String>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DbcConfig {
    /// DBC files, merged; empty: the built-in `dbc/ads.dbc`.
    pub files: Vec<PathBuf>,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StateConfig {
    /// Where accepted calibrations are persisted (`--state` overrides it).
    pub file: Option<PathBuf>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LogConfig {
    /// candump log of every frame seen and sent (`--log` overrides it).
    pub file: Option<PathBuf>,
    /// Frames the logging queue holds before it counts drops.
    pub queue_capacity: usize,
    /// Seconds between repeated log lines about the same kind of bad frame.
    pub rate_limit_s: f64,
}

impl Default for LogConfig {
    fn default() -> Self {
        Self {
            file: None,
            queue_capacity: 65_536,
            rate_limit_s: 10.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplayConfig {
    /// Output frames of a replay are stamped with their time of validity
    /// plus this latency (s).
    pub output_latency_s: f64,
}

impl Default for ReplayConfig {
    fn default() -> Self {
        Self {
            output_latency_s: 0.001,
        }
    }
}

/// The whole configuration file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GatewayConfig {
    pub bus: BusConfig,
    pub dbc: DbcConfig,
    pub inputs: SensorMapping,
    pub outputs: OutputMapping,
    pub estimator: EstimatorConfig,
    pub supervision: SupervisionConfig,
    pub state: StateConfig,
    pub log: LogConfig,
    pub replay: ReplayConfig,
}

/// A configuration with its DBC loaded and mappings checked.
#[derive(Debug, Clone)]
pub struct ResolvedConfig {
    pub config: GatewayConfig,
    pub database: Database,
    /// How the DBC is named in messages.
    pub dbc_name: String,
    pub inputs: ResolvedSensorMapping,
    pub outputs: ResolvedOutputMapping,
}

impl GatewayConfig {
    /// Reads and parses a configuration file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = crate::capped_file::read_capped_to_string(
            path,
            crate::capped_file::TEXT_FILE_CAP_BYTES,
        )
        .map_err(|source| ConfigError::Read {
            path: path.into(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Reads `path`, or gives the defaults when there is none.
    pub fn load_or_default(path: Option<&Path>) -> Result<Self, ConfigError> {
        match path {
            Some(path) => Self::load(path),
            None => Ok(Self::default()),
        }
    }

    /// Parses configuration text (`path` only names it in errors).
    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.into(),
            message: e.to_string(),
        })
    }

    /// Checks values, loads the DBC and resolves the mappings.
    pub fn resolve(self) -> Result<ResolvedConfig, ConfigError> {
        self.validate()?;
        let (database, dbc_name) = if self.dbc.files.is_empty() {
            (
                Database::builtin_ads(),
                "the built-in dbc/ads.dbc".to_string(),
            )
        } else {
            let names: Vec<String> = self
                .dbc
                .files
                .iter()
                .map(|p| p.display().to_string())
                .collect();
            (Database::from_files(&self.dbc.files)?, names.join(" + "))
        };
        let heads = self.estimator.star_tracker.head_count();
        let inputs = self.inputs.resolve_heads(&database, &dbc_name, heads)?;
        let outputs = self.outputs.resolve(&database, &dbc_name)?;
        Ok(ResolvedConfig {
            config: self,
            database,
            dbc_name,
            inputs,
            outputs,
        })
    }

    fn validate(&self) -> Result<(), ConfigError> {
        // The logging queue is allocated (and its semaphore sized) from
        // this: 2^24 frames is minutes of a saturated 1 Mbit/s bus.
        let capacity = self.log.queue_capacity;
        if !(1..=MAX_LOG_QUEUE_CAPACITY).contains(&capacity) {
            return Err(invalid(
                "log.queue_capacity",
                capacity,
                format!("1 to {MAX_LOG_QUEUE_CAPACITY} frames"),
            ));
        }
        in_range(
            "log.rate_limit_s",
            self.log.rate_limit_s,
            0.0,
            86_400.0,
            "s",
        )?;
        in_range(
            "replay.output_latency_s",
            self.replay.output_latency_s,
            0.0,
            60.0,
            "s",
        )?;
        self.supervision
            .validate()
            .map_err(|e| ConfigError::Invalid {
                key: format!("supervision.{}", e.key),
                value: e.value,
                expected: e.expected,
            })?;
        self.estimator.validate().map_err(|e| ConfigError::Invalid {
            key: format!("estimator.{}", e.key),
            value: e.value,
            expected: e.expected.to_string(),
        })
    }
}

/// The largest `log.queue_capacity` (frames).
pub const MAX_LOG_QUEUE_CAPACITY: usize = 1 << 24;

fn invalid(key: &str, value: impl std::fmt::Display, expected: String) -> ConfigError {
    ConfigError::Invalid {
        key: key.into(),
        value: value.to_string(),
        expected,
    }
}

fn in_range(
    key: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    unit: &str,
) -> Result<(), ConfigError> {
    supervision::in_range(key, value, lo, hi, unit).map_err(|e| ConfigError::Invalid {
        key: e.key.into(),
        value: e.value,
        expected: e.expected,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_gives_the_defaults_and_resolves() {
        let config = GatewayConfig::parse("", Path::new("x.toml")).unwrap();
        assert_eq!(config, GatewayConfig::default());
        assert!(config.resolve().is_ok());
    }

    #[test]
    fn unknown_key_is_named() {
        let err = GatewayConfig::parse("[bus]\nifase = \"vcan0\"\n", Path::new("x.toml"))
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("ifase"), "{err}");
    }

    #[test]
    fn a_signal_the_dbc_lacks_is_named_with_its_dbc() {
        let text = "[inputs.imu_xy]\ndelta_angle_x = \"NoSuchSignal\"\n";
        let err = GatewayConfig::parse(text, Path::new("x.toml"))
            .unwrap()
            .resolve()
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("NoSuchSignal"), "{err}");
        assert!(err.contains("inputs.imu_xy.delta_angle_x"), "{err}");
        assert!(err.contains("dbc/ads.dbc"), "{err}");
    }
}
