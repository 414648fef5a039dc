//! `ads-sim score --series FILE.csv`: one row per scored output, in log
//! order, so that error histories (re-convergence after a fault, the
//! effect of a maneuver) can be plotted. Columns, with units in the names:
//! `t_run_s, mode, health_flags, healthy, attitude_error_{x,y,z}_arcsec,
//! attitude_error_norm_arcsec, rate_error_{x,y,z}_arcsec_s,
//! bias_error_{x,y,z}_arcsec_s`; empty cells where the output lacked the
//! value. Errors are estimate minus truth, as in [`crate::score`].

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::error::SimError;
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

#[cfg(test)]
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    #[test]
    fn rows_have_one_cell_per_column_and_empty_cells_for_missing_values() {
        let e = OutputError {
            t_run: 12.5,
            mode: 1,
            health: 1,
            attitude_arcsec: [3.0, 4.0, 0.0],
            rate_arcsec_s: None,
            bias_arcsec_s: Some([0.1, 0.2, 0.3]),
            orbit_angles_deg: None,
            omega_true_rad_s: [0.0; 3],
            attitude_sigma_arcsec: None,
            bias_sigma_arcsec_s: None,
        };
        let row = series_row(&e);
        assert_eq!(row.split(',').count(), SERIES_COLUMNS.split(',').count());
        assert!(
            row.starts_with("12.500000,1,1,0,3.000000,4.000000,0.000000,5.000000,,,,0.100000"),
            "{row}"
        );
    }
}
