//! `ads-sim report`: the accuracy report of one run as PNG figures plus a
//! `report.md`, in the layout of the paper's Figs. 6–9 (Somov et al.): the
//! gyro-drift estimate against its truth and its error δb̂ (Fig. 6), the
//! attitude error after the 8 Hz output filter δφ^f (Fig. 7), the rate error
//! δω^f (Fig. 8) and a short fragment of it (Fig. 9). One figure per
//! quantity, one panel per component; the inertial-mode stretches (no
//! star-tracker correction) are shaded and every accepted calibration is a
//! vertical line.
//!
//! The numbers come from the scorer: the error of each output is
//! [`crate::score::output_error`] (estimate minus truth at the output's time
//! of validity, analytic truth) and the table in report.md is
//! [`crate::score::ScoreReport::table`] of [`crate::score::score_log`], so
//! the figures and the table cannot disagree.

mod figure;
mod font;
mod markdown;
mod series;

use std::path::{Path, PathBuf};

use crate::error::SimError;
use crate::score::{score_log, ScoreOptions};
use crate::truth_files::TruthDir;

pub use figure::FIGURES;
pub use series::{read_series, OutputPoint, RunSeries};

/// The report's Markdown file name.
pub const REPORT_MD: &str = "report.md";

/// What can go wrong while writing a report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Reading the truth or the log, or scoring, failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// No TrueType font to label the figures with.
    #[error("no font for the figure labels: {0}")]
    Font(String),
    /// Drawing or encoding a figure failed.
    #[error("figure {path}: {reason}")]
    Plot { path: PathBuf, reason: String },
    /// The log holds no output the truth could score.
    #[error("log {0}: no scorable ADS output in it, nothing to plot")]
    NoOutputs(PathBuf),
}

/// The files a report wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportFiles {
    pub markdown: PathBuf,
    pub figures: Vec<PathBuf>,
}

/// Score `log` against `truth`, draw the figures and write report.md into `out_dir`.
pub fn write_report(
    truth: &TruthDir,
    log: &Path,
    out_dir: &Path,
    options: &ScoreOptions,
    progress: bool,
) -> Result<ReportFiles, ReportError> {
    std::fs::create_dir_all(out_dir)
        .map_err(|e| SimError::io(format!("creating {}", out_dir.display()), e))?;
    font::register_sans_serif()?;
    let score = score_log(truth, log, options)?;
    let series = read_series(truth, log, progress)?;
    if series.outputs.is_empty() {
        return Err(ReportError::NoOutputs(log.to_path_buf()));
    }
    let mut figures = Vec::with_capacity(FIGURES.len());
    for spec in FIGURES {
        let path = out_dir.join(spec.file);
        figure::draw(&spec, &series, &path)?;
        figures.push(path);
    }
    let markdown = out_dir.join(REPORT_MD);
    markdown::write(&markdown, log, &score, &series)?;
    Ok(ReportFiles { markdown, figures })
}
