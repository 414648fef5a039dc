//! report.md: the score table of [`crate::score::ScoreReport::table`], how to
//! read the figures, and the figures themselves.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::SimError;
use crate::score::ScoreReport;

use super::figure::FIGURES;
use super::series::RunSeries;

/// Write report.md at `path`.
pub fn write(
    path: &Path,
    log: &Path,
    score: &ScoreReport,
    series: &RunSeries,
) -> Result<(), SimError> {
    std::fs::write(path, render(log, score, series))
        .map_err(|e| SimError::io(format!("writing {}", path.display()), e))
}

/// The Markdown text.
pub fn render(log: &Path, score: &ScoreReport, series: &RunSeries) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Accuracy report: scenario {}, seed {}\n",
        score.scenario, score.seed
    );
    let _ = writeln!(
        md,
        "Outputs of `{}` scored against the analytic truth (`ads-sim score`): \
         {} outputs scored of {} expected.\n",
        log.display(),
        score.outputs,
        score.expected_outputs
    );
    let calibrations = if series.calibrations_s.is_empty() {
        "none".to_string()
    } else {
        series
            .calibrations_s
            .iter()
            .map(|t| format!("{t:.1} s"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(md, "Accepted calibrations (run time): {calibrations}.\n");
    let _ = writeln!(md, "## Score\n\n```text\n{}```\n", score.table());
    let _ = writeln!(
        md,
        "## Figures\n\nErrors are estimate minus truth. Grey: inertial mode (ADS_Mode 2, \
         no star-tracker correction); red vertical lines: accepted calibrations. \
         Each panel's y axis is fitted to the outputs after the first 60 s.\n"
    );
    for spec in FIGURES {
        let _ = writeln!(
            md,
            "### {}\n\n![{}]({})\n",
            spec.title, spec.title, spec.file
        );
    }
    md
}
