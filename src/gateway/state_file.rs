//! Persistence of the accepted calibration across restarts.
//!
//! Written atomically: a new temporary file in the same directory (opened
//! with `O_CREAT|O_EXCL|O_NOFOLLOW`, so a symlink or a file planted under its
//! name is refused rather than followed or overwritten), `fsync`, `rename`
//! over the old file, `fsync` of the directory, so that a crash or a SIGKILL
//! at any point leaves either the old or the new state, never a torn file
//! (at worst a stray temporary file, which is never read).
//!
//! A missing or corrupt file is an error value; the caller reports it and
//! starts from defaults. Values outside their physical range are corrupt
//! too, named by key: the estimator would otherwise apply them as they are
//! (a misalignment of 1e10 rad, or a scale-factor error of 0.49, turns into
//! tens of thousands of arcseconds of error in the next slew).

use std::io::Write;
use std::os::unix::fs::OpenOptionsExt as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::estimator::types::{Calibration, CalibrationUncertainty, HeadMountingError};

const FORMAT_VERSION: u32 = 1;

/// Largest misalignment component accepted (rad): 5 degrees. A mounted IMU
/// is aligned to arcminutes; degrees mean a wrong file, not a wrong mount.
pub const MAX_MISALIGNMENT_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// Largest head mounting error (and its σ) accepted per axis (rad): 1°,
/// the configuration's prior at most; more means a wrong file.
pub const MAX_HEAD_MOUNTING_RAD: f64 = std::f64::consts::PI / 180.0;
/// Largest scale-factor variation |m| accepted: 5 % (gyros are specified
/// to hundreds of ppm; the configuration's prior is |m| <= 0.01).
pub const MAX_SCALE_ERROR: f64 = 0.05;
/// Largest |M̂_ij − I_ij| of the full gyro matrix accepted: (1 + m)S^Δ's
/// bounds plus non-orthogonality. The full model's σ of its per-axis scale
/// and non-orthogonality are bounded by it too.
pub const MAX_GYRO_MATRIX_ELEMENT_ERROR: f64 = MAX_SCALE_ERROR + MAX_MISALIGNMENT_RAD;
/// Tries at a fresh temporary name when one is taken (a stray file left by
/// a killed process with the same pid).
const TEMP_NAME_ATTEMPTS: u32 = 16;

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
    #[error("state file {path}: `{key}` = {value}: expected {expected}")]
    OutOfRange {
        path: PathBuf,
        key: String,
        value: String,
        expected: String,
    },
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
    let text = match crate::capped_file::read_capped_to_string(
        path,
        crate::capped_file::TEXT_FILE_CAP_BYTES,
    ) {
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
    check_ranges(&doc.calibration).map_err(|(key, value, expected)| StateError::OutOfRange {
        path: path.into(),
        key,
        value,
        expected,
    })?;
    Ok(doc.calibration)
}

/// The first value outside its physical range, as (key, value, expected).
fn check_ranges(c: &Calibration) -> Result<(), (String, String, String)> {
    for (axis, &value) in c.misalignment.iter().enumerate() {
        if !(value.is_finite() && value.abs() <= MAX_MISALIGNMENT_RAD) {
            return Err((
                format!("calibration.misalignment[{axis}]"),
                format!("{value} rad"),
                format!("|value| <= {MAX_MISALIGNMENT_RAD:.4} rad (5 deg)"),
            ));
        }
    }
    if !(c.scale_error.is_finite() && c.scale_error.abs() <= MAX_SCALE_ERROR) {
        return Err((
            "calibration.scale_error".into(),
            c.scale_error.to_string(),
            format!("|value| <= {MAX_SCALE_ERROR}"),
        ));
    }
    if !c.accepted_at.is_finite() {
        return Err((
            "calibration.accepted_at".into(),
            c.accepted_at.to_string(),
            "a finite vehicle time (s)".into(),
        ));
    }
    if let Some(u) = &c.uncertainty {
        check_uncertainty(u)?;
    }
    if let Some(rows) = &c.gyro_matrix {
        check_gyro_matrix(rows)?;
    }
    for (index, head) in c.head_mounting.iter().enumerate() {
        if let Some(head) = head {
            check_head_mounting(index, head)?;
        }
    }
    Ok(())
}

/// ε and its σ within [`MAX_HEAD_MOUNTING_RAD`] (σ ≥ 0); `index` 0 is
/// head 2.
fn check_head_mounting(
    index: usize,
    head: &HeadMountingError,
) -> Result<(), (String, String, String)> {
    for axis in 0..3 {
        let (error, sigma) = (head.error[axis], head.sigma[axis]);
        if !(error.is_finite() && error.abs() <= MAX_HEAD_MOUNTING_RAD) {
            return Err((
                format!("calibration.head_mounting[{index}].error[{axis}]"),
                format!("{error} rad"),
                format!("|value| <= {MAX_HEAD_MOUNTING_RAD:.5} rad (1 deg)"),
            ));
        }
        if !(sigma.is_finite() && (0.0..=MAX_HEAD_MOUNTING_RAD).contains(&sigma)) {
            return Err((
                format!("calibration.head_mounting[{index}].sigma[{axis}]"),
                format!("{sigma} rad"),
                format!("0 <= value <= {MAX_HEAD_MOUNTING_RAD:.5} rad (1 deg)"),
            ));
        }
    }
    Ok(())
}

/// σ's are ≥ 0 and no larger than the ranges of the values they belong to.
fn check_uncertainty(u: &CalibrationUncertainty) -> Result<(), (String, String, String)> {
    let sigmas = u
        .misalignment_sigma
        .iter()
        .enumerate()
        .map(|(axis, &v)| {
            (
                format!("calibration.uncertainty.misalignment_sigma[{axis}]"),
                v,
                MAX_MISALIGNMENT_RAD,
            )
        })
        .chain([
            (
                "calibration.uncertainty.scale_error_sigma".to_string(),
                u.scale_error_sigma,
                MAX_SCALE_ERROR,
            ),
            (
                "calibration.uncertainty.worst_sigma".to_string(),
                u.worst_sigma,
                MAX_MISALIGNMENT_RAD,
            ),
        ])
        .chain(u.gyro_matrix_sigma.iter().flat_map(|g| {
            let per_axis = |name: &'static str, values: [f64; 3]| {
                values.into_iter().enumerate().map(move |(axis, v)| {
                    (
                        format!("calibration.uncertainty.gyro_matrix_sigma.{name}[{axis}]"),
                        v,
                        MAX_GYRO_MATRIX_ELEMENT_ERROR,
                    )
                })
            };
            per_axis("scale_per_axis", g.scale_per_axis)
                .chain(per_axis("nonorthogonality", g.nonorthogonality))
        }));
    for (key, value, max) in sigmas {
        if !(value.is_finite() && (0.0..=max).contains(&value)) {
            return Err((key, value.to_string(), format!("0 <= value <= {max:.4}")));
        }
    }
    Ok(())
}

/// M̂ within the ranges of (1 + m)S^Δ plus non-orthogonality: every element
/// within [`MAX_GYRO_MATRIX_ELEMENT_ERROR`] of the identity's.
fn check_gyro_matrix(rows: &[[f64; 3]; 3]) -> Result<(), (String, String, String)> {
    let max = MAX_GYRO_MATRIX_ELEMENT_ERROR;
    for (i, row) in rows.iter().enumerate() {
        for (j, &value) in row.iter().enumerate() {
            let identity = if i == j { 1.0 } else { 0.0 };
            if !(value.is_finite() && (value - identity).abs() <= max) {
                return Err((
                    format!("calibration.gyro_matrix[{i}][{j}]"),
                    value.to_string(),
                    format!("|value - {identity}| <= {max:.4}"),
                ));
            }
        }
    }
    Ok(())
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
    let (tmp, mut file) = create_temp(&dir, &file_name).map_err(write_err)?;
    let result = (|| {
        file.write_all(text.as_bytes())?;
        file.sync_all()?;
        drop(file);
        std::fs::rename(&tmp, path)?;
        std::fs::File::open(&dir)?.sync_all()
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(write_err)
}

/// A new temporary file next to the state file, never an existing one nor
/// through a symlink.
fn create_temp(dir: &Path, file_name: &str) -> std::io::Result<(PathBuf, std::fs::File)> {
    let mut last_error = None;
    for attempt in 0..TEMP_NAME_ATTEMPTS {
        let tmp = dir.join(format!(".{file_name}.tmp.{}.{attempt}", std::process::id()));
        let opened = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true) // O_CREAT | O_EXCL
            .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
            .mode(0o644)
            .open(&tmp);
        match opened {
            Ok(file) => return Ok((tmp, file)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => last_error = Some(e),
            Err(e) => return Err(e),
        }
    }
    Err(last_error.unwrap_or_else(|| std::io::Error::other("no temporary name left")))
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
            ..Calibration::default()
        }
    }

    /// A file written before the uncertainty and the full matrix existed
    /// loads; one with them round-trips.
    #[test]
    fn uncertainty_and_gyro_matrix_are_optional() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.json");
        std::fs::write(
            &path,
            format!("{{\"version\": {FORMAT_VERSION}, \"calibration\": {{\"misalignment\": [1e-4, 0.0, 0.0], \"scale_error\": 0.005, \"accepted_at\": 10.0, \"count\": 1}}}}"),
        )
        .unwrap();
        let old = load(&path).unwrap();
        assert_eq!(old.uncertainty, None);
        assert_eq!(old.gyro_matrix, None);
        let full = Calibration {
            uncertainty: Some(CalibrationUncertainty {
                misalignment_sigma: [2e-7, 3e-7, 2.5e-7],
                scale_error_sigma: 1e-7,
                worst_sigma: 3.1e-7,
                gyro_matrix_sigma: None,
            }),
            gyro_matrix: Some([[1.005, 1e-4, 0.0], [-1e-4, 1.005, 2e-5], [3e-5, 0.0, 1.004]]),
            ..sample()
        };
        save(&path, &full).unwrap();
        assert_eq!(load(&path).unwrap(), full);
        assert_eq!(old.head_mounting, [None; 2]);
        assert!(!std::fs::read_to_string(&path)
            .unwrap()
            .contains("head_mounting"));
    }

    /// The full model's σ of its per-axis scale and non-orthogonality
    /// round-trips; a file without it (the test above) loads with None; a
    /// negative or too large one is refused by key.
    #[test]
    fn gyro_matrix_sigma_round_trips_and_is_range_checked() {
        use crate::estimator::types::GyroMatrixSigma;
        let with = |scale_per_axis: [f64; 3], nonorthogonality: [f64; 3]| Calibration {
            uncertainty: Some(CalibrationUncertainty {
                misalignment_sigma: [2e-7; 3],
                scale_error_sigma: 1e-7,
                worst_sigma: 3e-7,
                gyro_matrix_sigma: Some(GyroMatrixSigma {
                    scale_per_axis,
                    nonorthogonality,
                }),
            }),
            gyro_matrix: Some([[1.005, 1e-4, 0.0], [-1e-4, 1.005, 2e-5], [3e-5, 0.0, 1.004]]),
            ..sample()
        };
        let found = with([4.6e-7, 5.0e-7, 4.1e-7], [6.8e-7, 6.4e-7, 6.3e-7]);
        assert_eq!(load_with(found).unwrap(), found);
        for (calibration, key) in [
            (
                with([4.6e-7, -1e-9, 4.1e-7], [6.8e-7; 3]),
                "calibration.uncertainty.gyro_matrix_sigma.scale_per_axis[1]",
            ),
            (
                with(
                    [4.6e-7; 3],
                    [0.0, 0.0, MAX_GYRO_MATRIX_ELEMENT_ERROR * 1.01],
                ),
                "calibration.uncertainty.gyro_matrix_sigma.nonorthogonality[2]",
            ),
        ] {
            let err = load_with(calibration).unwrap_err();
            assert!(
                matches!(&err, StateError::OutOfRange { key: k, .. } if k == key),
                "{key}: {err}"
            );
        }
    }

    /// Head 2's mounting error round-trips; one beyond 1° or with a
    /// negative σ is refused by key.
    #[test]
    fn head_mounting_errors_round_trip_and_are_range_checked() {
        let arcsec = std::f64::consts::PI / 648_000.0;
        let with = |error: [f64; 3], sigma: [f64; 3]| Calibration {
            head_mounting: [Some(HeadMountingError { error, sigma }), None],
            ..sample()
        };
        let found = with(
            [3.1 * arcsec, -4.0 * arcsec, 5.0 * arcsec],
            [0.1 * arcsec; 3],
        );
        assert_eq!(load_with(found).unwrap(), found);
        for (calibration, key) in [
            (
                with([0.0, 0.02, 0.0], [0.0; 3]),
                "calibration.head_mounting[0].error[1]",
            ),
            (
                with([0.0; 3], [0.0, 0.0, -1e-9]),
                "calibration.head_mounting[0].sigma[2]",
            ),
        ] {
            let err = load_with(calibration).unwrap_err();
            assert!(err.to_string().contains(key), "{key}: {err}");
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

    fn load_with(calibration: Calibration) -> Result<Calibration, StateError> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.json");
        let doc = StateDocument {
            version: FORMAT_VERSION,
            calibration,
        };
        std::fs::write(&path, serde_json::to_string(&doc).unwrap()).unwrap();
        load(&path)
    }

    #[test]
    fn values_out_of_their_physical_range_are_refused_by_key() {
        let cases = [
            (
                Calibration {
                    misalignment: [0.0, 1e10, 0.0],
                    ..sample()
                },
                "calibration.misalignment[1]",
            ),
            (
                Calibration {
                    scale_error: 0.49,
                    ..sample()
                },
                "calibration.scale_error",
            ),
            (
                Calibration {
                    uncertainty: Some(CalibrationUncertainty {
                        misalignment_sigma: [1e-7, -1e-7, 1e-7],
                        ..CalibrationUncertainty::default()
                    }),
                    ..sample()
                },
                "calibration.uncertainty.misalignment_sigma[1]",
            ),
            (
                Calibration {
                    gyro_matrix: Some([[1.0, 0.0, 0.0], [0.0, 1.0, 2.0], [0.0, 0.0, 1.0]]),
                    ..sample()
                },
                "calibration.gyro_matrix[1][2]",
            ),
        ];
        for (calibration, key) in cases {
            let err = load_with(calibration).unwrap_err();
            assert!(
                matches!(&err, StateError::OutOfRange { key: k, .. } if k == key),
                "{err}"
            );
            assert!(err.to_string().contains(key), "{err}");
        }
        // At the limits: accepted.
        let edge = Calibration {
            misalignment: [MAX_MISALIGNMENT_RAD, -MAX_MISALIGNMENT_RAD, 0.0],
            scale_error: -MAX_SCALE_ERROR,
            ..sample()
        };
        assert_eq!(load_with(edge).unwrap(), edge);
    }

    #[test]
    fn a_symlink_or_a_file_at_the_temporary_name_is_not_written_through() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.json");
        let victim = dir.path().join("victim");
        std::fs::write(&victim, "untouched").unwrap();
        // Every name save() may pick is already a symlink to the victim.
        for attempt in 0..TEMP_NAME_ATTEMPTS {
            let tmp = dir
                .path()
                .join(format!(".state.json.tmp.{}.{attempt}", std::process::id()));
            std::os::unix::fs::symlink(&victim, tmp).unwrap();
        }
        assert!(matches!(
            save(&path, &sample()),
            Err(StateError::Write { .. })
        ));
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "untouched");
        assert!(!path.exists());
        // One name free: saved there, the symlinks left alone.
        let first = dir
            .path()
            .join(format!(".state.json.tmp.{}.0", std::process::id()));
        std::fs::remove_file(first).unwrap();
        save(&path, &sample()).unwrap();
        assert_eq!(load(&path).unwrap(), sample());
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "untouched");
    }

    /// The calibrations the save loop below writes, one per iteration.
    fn nth(n: u32) -> Calibration {
        Calibration {
            misalignment: [1e-5 * f64::from(n % 100), -2e-6, 3e-6],
            scale_error: 1e-4 * f64::from(n % 50),
            accepted_at: f64::from(n),
            count: n,
            ..Calibration::default()
        }
    }

    /// Not a test of its own: the child process of the next test, which
    /// saves `nth(0), nth(1), ...` until it is killed.
    #[test]
    #[ignore = "child process of a_sigkill_mid_save_leaves_the_old_or_the_new_state"]
    fn save_loop_child() {
        let Some(path) = std::env::var_os("ADS_STATE_SAVE_LOOP") else {
            return;
        };
        let path = PathBuf::from(path);
        for n in 0.. {
            save(&path, &nth(n)).unwrap();
            if n == 0 {
                // Tell the parent the first save is done.
                std::fs::write(path.with_extension("started"), "").unwrap();
            }
        }
    }

    #[test]
    fn a_sigkill_mid_save_leaves_the_old_or_the_new_state() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.json");
        let exe = std::env::current_exe().unwrap();
        // 20 kills at different points of the save loop (figure: every one
        // left a loadable state of the loop's sequence).
        for kill in 0..20u64 {
            let mut child = std::process::Command::new(&exe)
                .args([
                    "gateway::state_file::tests::save_loop_child",
                    "--exact",
                    "--ignored",
                    "--quiet",
                ])
                .env("ADS_STATE_SAVE_LOOP", &path)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .unwrap();
            let started = path.with_extension("started");
            while !started.exists() {
                assert!(child.try_wait().unwrap().is_none(), "the child exited");
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            std::thread::sleep(std::time::Duration::from_micros(500 * kill));
            child.kill().unwrap(); // SIGKILL
            child.wait().unwrap();
            std::fs::remove_file(&started).unwrap();
            let loaded = load(&path).unwrap_or_else(|e| panic!("after kill {kill}: {e}"));
            // As saved: serde_json's default float parser is not correctly
            // rounded, so a value can come back one ulp off (0.0012000000000000001
            // reads as 0.0012); compare with what a save and load of it gives.
            let expected: Calibration =
                serde_json::from_str(&serde_json::to_string(&nth(loaded.count)).unwrap()).unwrap();
            assert_eq!(loaded, expected, "after kill {kill}");
        }
    }
}
