//! `ads-sim score --series FILE.csv`: one row per scored output, in log
//! order, so that error histories (re-convergence after a fault, the
//! effect of a maneuver) can be plotted. Columns, with units in the names:
//! `t_run_s, mode, health_flags, healthy, attitude_error_{x,y,z}_arcsec,
//! attitude_error_norm_arcsec, rate_error_{x,y,z}_arcsec_s,
//! bias_error_{x,y,z}_arcsec_s`; empty cells where the output lacked the
//! value. Errors are estimate minus truth, as in [`crate::score`].
//! [`read_series`] reads one back (the clean run's, for `score
//! --clean-series`).

use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::Path;

use crate::error::SimError;
use crate::fault_recovery::ErrorSample;
use crate::score::{is_healthy, OutputError};

/// The header line.
pub const SERIES_COLUMNS: &str = "t_run_s,mode,health_flags,healthy,\
attitude_error_x_arcsec,attitude_error_y_arcsec,attitude_error_z_arcsec,attitude_error_norm_arcsec,\
rate_error_x_arcsec_s,rate_error_y_arcsec_s,rate_error_z_arcsec_s,\
bias_error_x_arcsec_s,bias_error_y_arcsec_s,bias_error_z_arcsec_s";

fn cells(v: Option<[f64; 3]>, out: &mut String) {
    use std::fmt::Write;
    for k in 0..3 {
        match v {
            Some(v) => {
                let _ = write!(out, ",{:.6}", v[k]);
            }
            None => out.push(','),
        }
    }
}

/// One CSV row (no newline).
pub fn series_row(e: &OutputError) -> String {
    use std::fmt::Write;
    let mut row = String::with_capacity(160);
    let norm = e.attitude_arcsec.iter().map(|a| a * a).sum::<f64>().sqrt();
    let _ = write!(
        row,
        "{:.6},{},{},{}",
        e.t_run,
        e.mode,
        e.health,
        u8::from(is_healthy(e.mode, e.health))
    );
    cells(Some(e.attitude_arcsec), &mut row);
    let _ = write!(row, ",{norm:.6}");
    cells(e.rate_arcsec_s, &mut row);
    cells(e.bias_arcsec_s, &mut row);
    row
}

/// Write the series file.
pub fn write_series(path: &Path, series: &[OutputError]) -> Result<(), SimError> {
    let context = || format!("writing {}", path.display());
    let file = File::create(path).map_err(|e| SimError::io(context(), e))?;
    let mut out = BufWriter::new(file);
    let mut write = || -> std::io::Result<()> {
        writeln!(out, "{SERIES_COLUMNS}")?;
        for e in series {
            writeln!(out, "{}", series_row(e))?;
        }
        out.flush()
    };
    write().map_err(|e| SimError::io(context(), e))
}

/// The (t_run_s, attitude_error_norm_arcsec) of every row of a series
/// file, by column name.
pub fn read_series(path: &Path) -> Result<Vec<ErrorSample>, SimError> {
    let file =
        File::open(path).map_err(|e| SimError::io(format!("opening {}", path.display()), e))?;
    parse_series(BufReader::new(file), path)
}

fn parse_series(text: impl BufRead, path: &Path) -> Result<Vec<ErrorSample>, SimError> {
    let bad = |line: usize, reason: String| SimError::Log {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut lines = text.lines();
    let header = match lines.next() {
        Some(Ok(h)) => h,
        Some(Err(e)) => return Err(SimError::io(format!("reading {}", path.display()), e)),
        None => return Err(bad(1, "empty series file (no header)".into())),
    };
    let column = |name: &str| {
        header
            .split(',')
            .position(|c| c == name)
            .ok_or_else(|| bad(1, format!("no column {name}")))
    };
    let (t_col, norm_col) = (column("t_run_s")?, column("attitude_error_norm_arcsec")?);
    let mut out = Vec::new();
    for (k, line) in lines.enumerate() {
        let line = line.map_err(|e| SimError::io(format!("reading {}", path.display()), e))?;
        let cells: Vec<&str> = line.split(',').collect();
        let number = |col: usize| -> Result<f64, SimError> {
            cells
                .get(col)
                .and_then(|c| c.parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(k + 2, format!("column {} is not a finite number", col + 1)))
        };
        out.push(ErrorSample {
            t_run: number(t_col)?,
            attitude_norm_arcsec: number(norm_col)?,
        });
    }
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    /// An astro-mode output 3-4-0″ off, without rate or orbit angles.
    fn output(t_run: f64, health: u16, bias_arcsec_s: Option<[f64; 3]>) -> OutputError {
        OutputError {
            t_run,
            mode: 1,
            health,
            attitude_arcsec: [3.0, 4.0, 0.0],
            rate_arcsec_s: None,
            bias_arcsec_s,
            orbit_angles_deg: None,
            omega_true_rad_s: [0.0; 3],
            attitude_sigma_arcsec: None,
            bias_sigma_arcsec_s: None,
        }
    }

    #[test]
    fn a_written_row_reads_back_and_a_bad_cell_is_named() {
        let e = output(3.25, 0, None);
        let text = format!("{SERIES_COLUMNS}\n{}\n", series_row(&e));
        let back = parse_series(text.as_bytes(), Path::new("s.csv")).unwrap_or_default();
        assert_eq!(
            back,
            [ErrorSample {
                t_run: 3.25,
                attitude_norm_arcsec: 5.0
            }]
        );
        let broken = format!("{SERIES_COLUMNS}\nx,1\n");
        let err = parse_series(broken.as_bytes(), Path::new("s.csv"))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(err.contains("s.csv") && err.contains("line 2"), "{err}");
        assert!(parse_series("a,b\n".as_bytes(), Path::new("s.csv")).is_err());
    }

    #[test]
    fn rows_have_one_cell_per_column_and_empty_cells_for_missing_values() {
        let e = output(12.5, 1, Some([0.1, 0.2, 0.3]));
        let row = series_row(&e);
        assert_eq!(row.split(',').count(), SERIES_COLUMNS.split(',').count());
        assert!(
            row.starts_with("12.500000,1,1,0,3.000000,4.000000,0.000000,5.000000,,,,0.100000"),
            "{row}"
        );
    }
}
