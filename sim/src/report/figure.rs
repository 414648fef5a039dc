//! One PNG figure: a quantity's three components in three stacked panels
//! against run time, inertial-mode stretches shaded grey, accepted
//! calibrations as vertical red lines. The y axis of each panel is fitted to
//! the outputs after the convergence time (the first seconds of an
//! estimator start far off and would flatten everything else).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::series::{OutputPoint, RunSeries};
use super::ReportError;

/// Pixel size of every figure.
const SIZE: (u32, u32) = (1400, 1000);
/// Length of the fragment of the rate error (Fig. 9 of the paper), at the run's end (s).
const FRAGMENT_S: f64 = 30.0;
/// Seconds from the first output left out of the y-axis fit.
const FIT_AFTER_S: f64 = 60.0;

const COMPONENT_COLOURS: [RGBColor; 3] = [
    RGBColor(200, 30, 30),
    RGBColor(20, 140, 40),
    RGBColor(30, 70, 210),
];
const COMPONENT_NAMES: [&str; 3] = ["x", "y", "z"];
const SHADE: RGBColor = RGBColor(225, 225, 225);
const CALIBRATION: RGBColor = RGBColor(230, 60, 0);

/// What a figure shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// b̂ (coloured) and the truth b (black), arcsec/s.
    BiasAgainstTruth,
    /// δb̂ = b̂ − b, arcsec/s (paper Fig. 6).
    BiasError,
    /// δφ^f, arcsec (paper Fig. 7).
    AttitudeError,
    /// δω^f, arcsec/s (paper Fig. 8).
    RateError,
    /// δω^f over the last [`FRAGMENT_S`] s (paper Fig. 9).
    RateErrorFragment,
}

/// One figure of the report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FigureSpec {
    pub file: &'static str,
    pub title: &'static str,
    pub unit: &'static str,
    pub quantity: Quantity,
}

/// The report's figures, in report order.
pub const FIGURES: [FigureSpec; 5] = [
    FigureSpec {
        file: "bias.png",
        title: "gyro drift: estimate (colour) and truth (black), basis G",
        unit: "arcsec/s",
        quantity: Quantity::BiasAgainstTruth,
    },
    FigureSpec {
        file: "bias_error.png",
        title: "drift estimation error, estimate minus truth, basis G (paper Fig. 6)",
        unit: "arcsec/s",
        quantity: Quantity::BiasError,
    },
    FigureSpec {
        file: "attitude_error.png",
        title: "attitude error after the output filter δφ, body (paper Fig. 7)",
        unit: "arcsec",
        quantity: Quantity::AttitudeError,
    },
    FigureSpec {
        file: "rate_error.png",
        title: "rate error after the output filter δω, body (paper Fig. 8)",
        unit: "arcsec/s",
        quantity: Quantity::RateError,
    },
    FigureSpec {
        file: "rate_error_fragment.png",
        title: "rate error δω, last 30 s (paper Fig. 9)",
        unit: "arcsec/s",
        quantity: Quantity::RateErrorFragment,
    },
];

impl Quantity {
    /// The plotted (coloured) value of component `k`.
    fn value(self, p: &OutputPoint, k: usize) -> Option<f64> {
        match self {
            Quantity::BiasAgainstTruth => p.bias_estimate_arcsec_s.map(|b| b[k]),
            Quantity::BiasError => p.bias_error_arcsec_s().map(|b| b[k]),
            Quantity::AttitudeError => Some(p.attitude_error_arcsec[k]),
            Quantity::RateError | Quantity::RateErrorFragment => {
                p.rate_error_arcsec_s.map(|r| r[k])
            }
        }
    }

    /// A reference curve drawn in black (the truth), if any.
    fn reference(self, p: &OutputPoint, k: usize) -> Option<f64> {
        match self {
            Quantity::BiasAgainstTruth => Some(p.bias_truth_arcsec_s[k]),
            _ => None,
        }
    }

    fn window(self, series: &RunSeries) -> Option<(f64, f64)> {
        let (first, last) = series.time_range()?;
        match self {
            Quantity::RateErrorFragment => Some(((last - FRAGMENT_S).max(first), last)),
            _ => Some((first, last)),
        }
    }
}

fn plot_error(path: &Path, e: impl std::fmt::Display) -> ReportError {
    ReportError::Plot {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// Draw `spec` from `series` into the PNG file `path`.
pub fn draw(spec: &FigureSpec, series: &RunSeries, path: &Path) -> Result<(), ReportError> {
    let Some(window) = spec.quantity.window(series) else {
        return Err(plot_error(path, "no outputs"));
    };
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
    let root = root
        .titled(spec.title, ("sans-serif", 28))
        .map_err(|e| plot_error(path, e))?;
    for (k, panel) in root.split_evenly((3, 1)).iter().enumerate() {
        draw_panel(spec, series, window, k, panel).map_err(|e| plot_error(path, e))?;
    }
    root.present().map_err(|e| plot_error(path, e))
}

/// Symmetric-free y range over the fit window, padded by 10 %.
fn y_range(spec: &FigureSpec, series: &RunSeries, window: (f64, f64), k: usize) -> (f64, f64) {
    let fit_from = if spec.quantity == Quantity::RateErrorFragment {
        window.0
    } else {
        window.0 + FIT_AFTER_S
    };
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for p in series
        .outputs
        .iter()
        .filter(|p| p.t_run_s >= fit_from && p.t_run_s <= window.1)
    {
        for v in [spec.quantity.value(p, k), spec.quantity.reference(p, k)]
            .into_iter()
            .flatten()
            .filter(|v| v.is_finite())
        {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.1).max(1e-9);
    (lo - pad, hi + pad)
}

fn draw_panel(
    spec: &FigureSpec,
    series: &RunSeries,
    window: (f64, f64),
    k: usize,
    panel: &DrawingArea<BitMapBackend<'_>, Shift>,
) -> Result<(), Box<dyn std::error::Error>> {
    let (y0, y1) = y_range(spec, series, window, k);
    let mut chart = ChartBuilder::on(panel)
        .margin(12)
        .margin_right(40)
        .x_label_area_size(40)
        .y_label_area_size(90)
        .build_cartesian_2d(window.0..window.1, y0..y1)?;
    let x_desc = if k == 2 { "run time (s)" } else { "" };
    chart
        .configure_mesh()
        .light_line_style(WHITE.mix(0.0))
        .x_desc(x_desc)
        .y_desc(format!("{} ({})", COMPONENT_NAMES[k], spec.unit))
        .label_style(("sans-serif", 18))
        .axis_desc_style(("sans-serif", 20))
        .draw()?;
    chart.draw_series(
        series
            .inertial_spans()
            .into_iter()
            .filter(|(a, b)| *b >= window.0 && *a <= window.1)
            .map(|(a, b)| {
                Rectangle::new(
                    [(a.max(window.0), y0), (b.min(window.1), y1)],
                    SHADE.filled(),
                )
            }),
    )?;
    let inside = |p: &&OutputPoint| p.t_run_s >= window.0 && p.t_run_s <= window.1;
    if spec.quantity.reference(&series.outputs[0], k).is_some() {
        chart.draw_series(LineSeries::new(
            series
                .outputs
                .iter()
                .filter(inside)
                .filter_map(|p| Some((p.t_run_s, spec.quantity.reference(p, k)?))),
            BLACK.stroke_width(2),
        ))?;
    }
    chart.draw_series(LineSeries::new(
        series
            .outputs
            .iter()
            .filter(inside)
            .filter_map(|p| Some((p.t_run_s, spec.quantity.value(p, k)?))),
        COMPONENT_COLOURS[k].stroke_width(1),
    ))?;
    chart.draw_series(
        series
            .calibrations_s
            .iter()
            .filter(|t| **t >= window.0 && **t <= window.1)
            .map(|t| PathElement::new(vec![(*t, y0), (*t, y1)], CALIBRATION.stroke_width(2))),
    )?;
    Ok(())
}
