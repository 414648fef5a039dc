//! Persistence of the accepted calibration across restarts.
//!
//! Written atomically: a temporary file in the same directory, `fsync`,
//! rename over the old file, `fsync` of the directory — so a crash leaves
//! either the old or the new state, never a torn file. A missing or corrupt
//! file is an error value; the caller reports it and starts from defaults.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::estimator::types::Calibration;

const FORMAT_VERSION: u32 = 1;

#[derive(Debug, thiserror::Error)]
pub enum StateError {
    #[error("state file {path} does not exist")]
    Missing { path: PathBuf },
    #[error("cannot read state file {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("state file {path} is corrupt: {message}")]
    Corrupt { path: PathBuf, message: String },
    #[error("cannot write state file {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct StateDocument {
    version: u32,
    calibration: Calibration,
}

/// Loads the persisted calibration.
pub fn load(path: &Path) -> Result<Calibration, StateError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(StateError::Missing { path: path.into() })
        }
        Err(source) => {
            return Err(StateError::Read {
                path: path.into(),
                source,
            })
        }
    };
    parse(&text, path)
}

/// Parses the text of a state file (`path` only names it in errors) and
/// range-checks the calibration it holds.
pub fn parse(text: &str, path: &Path) -> Result<Calibration, StateError> {
    let corrupt = |message: String| StateError::Corrupt {
        path: path.into(),
        message,
    };
    let doc: StateDocument = serde_json::from_str(text).map_err(|e| corrupt(e.to_string()))?;
    if doc.version != FORMAT_VERSION {
        return Err(corrupt(format!(
            "format version {} (expected {FORMAT_VERSION})",
            doc.version
        )));
    }
    let c = &doc.calibration;
    let finite = c.misalignment.iter().all(|v| v.is_finite())
        && c.scale_error.is_finite()
        && c.accepted_at.is_finite();
    if !finite || c.scale_error.abs() > 0.5 {
        return Err(corrupt("calibration values out of range".into()));
    }
    Ok(doc.calibration)
}

/// Saves `calibration` atomically.
pub fn save(path: &Path, calibration: &Calibration) -> Result<(), StateError> {
    let write_err = |source| StateError::Write {
        path: path.into(),
        source,
    };
    let doc = StateDocument {
        version: FORMAT_VERSION,
        calibration: *calibration,
    };
    let mut text =
        serde_json::to_string_pretty(&doc).map_err(|e| write_err(std::io::Error::other(e)))?;
    text.push('\n');
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let file_name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "state".into());
    let tmp = dir.join(format!(".{file_name}.tmp.{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)?;
        std::fs::File::open(&dir)?.sync_all()
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(write_err)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn sample() -> Calibration {
        Calibration {
            misalignment: [1e-4, -2e-5, 3e-6],
            scale_error: 0.005,
            accepted_at: 1234.5,
            count: 2,
        }
    }

    #[test]
    fn round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.json");
        save(&path, &sample()).unwrap();
        assert_eq!(load(&path).unwrap(), sample());
    }

    #[test]
    fn missing_and_corrupt_are_errors_not_panics() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.json");
        assert!(matches!(load(&path), Err(StateError::Missing { .. })));
        std::fs::write(&path, "{\"version\": 1, \"calibration\": ").unwrap();
        assert!(matches!(load(&path), Err(StateError::Corrupt { .. })));
        std::fs::write(&path, [0xff, 0xfe, 0x00]).unwrap();
        assert!(load(&path).is_err());
    }
}
