//! NEES, the normalised estimation error squared, of the gateway's outputs
//! against truth: ε = Σ_k (e_k/σ_k)² over the three axes, with e the error
//! (estimate minus truth) and σ the 1σ the output frames carry
//! (ADS_AttSigmaX/Y/Z for the attitude, ADS_BiasSigmaX/Y/Z for the bias).
//! If the reported covariance is honest and the errors Gaussian, ε of one
//! output is χ² with 3 degrees of freedom (the per-axis σ of a diagonal,
//! near-isotropic P; the off-diagonal terms the frames do not carry are
//! small for both estimators), so its mean is 3.
//!
//! # The χ² 95 % bounds of the mean
//!
//! The mean of n *independent* ε is χ²(3n)/n, so its two-sided 95 % bounds are
//! the 2.5 % and 97.5 % quantiles of χ²(3n), divided by n (Bar-Shalom, Li &
//! Kirubarajan 2001, §5.4.2). Consecutive outputs are not independent: the
//! attitude error is a filtered process whose correlation falls to
//! ρ = 0.36–0.43 at 10 s, 0.02–0.21 at 20 s and ≤ 0.2 at 30 s on the paper
//! scenario (post-calibration, astro-corrected, seed 1), and ε, a sum of
//! squares, is correlated by ρ², ≤ 0.04 at 30 s; the bias error's ρ at 30 s
//! is ≤ 0.22 (ρ² ≤ 0.05). So the bounds use only outputs on a fixed
//! [`DECIMATION_S`] = 30 s grid of run time, which are independent to a few
//! percent: n is the number of grid points whose output lies in the class,
//! the dof is 3n.
//!
//! The grid is fixed in time on purpose: taking "the first output at least
//! 30 s after the last one sampled" instead picks the first output of every
//! astro-corrected stretch after a long maneuver — the least converged ones —
//! and biases the mean upwards (that is what made 30-s samples of the MEKF's
//! NEES average 8.7 where all outputs average 2.8–3.3).
//!
//! The quantiles are Wilson–Hilferty's, χ²_p(k) ≈ k(1 − 2/(9k) + z_p√(2/(9k)))³,
//! relative error below 1e-3 for k ≥ 30.

use serde::Serialize;

/// Spacing of the samples the χ² bounds use (s of run time).
pub const DECIMATION_S: f64 = 30.0;

/// Degrees of freedom of one output's ε (three axes).
pub const DOF: f64 = 3.0;

/// z of the two-sided 95 % interval.
const Z_95: f64 = 1.959_964;

/// The two-sided 95 % bounds of the mean of `n` independent χ²(`dof`)
/// samples: χ²(dof·n) quantiles over n (Wilson–Hilferty). None for n = 0.
pub fn mean_bounds_95(dof: f64, n: u64) -> Option<[f64; 2]> {
    if n == 0 {
        return None;
    }
    let k = dof * n as f64;
    let c = 2.0 / (9.0 * k);
    let quantile = |z: f64| k * (1.0 - c + z * c.sqrt()).powi(3);
    Some([quantile(-Z_95) / n as f64, quantile(Z_95) / n as f64])
}

/// ε of one output: Σ (e_k/σ_k)². None when no σ was sent or one is not
/// positive (no covariance yet, or a log without the sigma frames).
pub fn nees(error: &[f64; 3], sigma: &[f64; 3]) -> Option<f64> {
    nees_per_axis(error, sigma).map(|axes| axes.iter().sum())
}

/// Whether the output at `t_run` is the one nearest a grid point k·30 s
/// (outputs come every `output_period_s`).
pub fn on_grid(t_run: f64, output_period_s: f64) -> bool {
    let nearest = (t_run / DECIMATION_S).round() * DECIMATION_S;
    (t_run - nearest).abs() < 0.5 * output_period_s
}

/// (e_k/σ_k)² per axis of one output: each is χ²(1), mean 1, when the σ of
/// that axis is honest (the per-axis picture behind ε). None as [`nees`].
pub fn nees_per_axis(error: &[f64; 3], sigma: &[f64; 3]) -> Option<[f64; 3]> {
    if !sigma.iter().all(|s| s.is_finite() && *s > 0.0) {
        return None;
    }
    Some(std::array::from_fn(|k| (error[k] / sigma[k]).powi(2)))
}

/// Running sums of ε for one class of outputs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NeesAccumulator {
    sum: f64,
    count: u64,
    grid_sum: f64,
    grid_count: u64,
    /// Σ (e_k/σ_k)² per axis over the grid samples.
    grid_axis_sum: [f64; 3],
}

impl NeesAccumulator {
    /// One output's ε; `on_grid` when it is a decimated sample.
    pub fn add(&mut self, nees: f64, on_grid: bool) {
        self.sum += nees;
        self.count += 1;
        if on_grid {
            self.grid_sum += nees;
            self.grid_count += 1;
        }
    }

    /// One output's (e_k/σ_k)² per axis; ε is their sum.
    pub fn add_axes(&mut self, per_axis: &[f64; 3], on_grid: bool) {
        self.add(per_axis.iter().sum(), on_grid);
        if on_grid {
            for (sum, e) in self.grid_axis_sum.iter_mut().zip(per_axis) {
                *sum += e;
            }
        }
    }

    /// The figures of the class; None when no output had a σ.
    pub fn report(&self) -> Option<NeesFigures> {
        (self.count > 0).then(|| {
            let grid_mean = (self.grid_count > 0).then(|| self.grid_sum / self.grid_count as f64);
            let bounds = mean_bounds_95(DOF, self.grid_count);
            let n = self.grid_count as f64;
            NeesFigures {
                mean_all: self.sum / self.count as f64,
                outputs: self.count,
                mean: grid_mean,
                samples: self.grid_count,
                mean_per_axis: (self.grid_count > 0).then(|| self.grid_axis_sum.map(|s| s / n)),
                bounds_95_per_axis: mean_bounds_95(1.0, self.grid_count),
                bounds_95: bounds,
                inside: match (grid_mean, bounds) {
                    (Some(m), Some([lo, hi])) => Some(lo <= m && m <= hi),
                    _ => None,
                },
            }
        })
    }

    /// Sums of both, e.g. the same class over several seeds.
    pub fn merge(&mut self, other: &NeesAccumulator) {
        self.sum += other.sum;
        self.count += other.count;
        self.grid_sum += other.grid_sum;
        self.grid_count += other.grid_count;
        for (sum, other) in self.grid_axis_sum.iter_mut().zip(other.grid_axis_sum) {
            *sum += other;
        }
    }
}

/// NEES of one class of outputs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NeesFigures {
    /// Mean ε over every output of the class (3 if consistent; not for the
    /// χ² test, the outputs are correlated).
    pub mean_all: f64,
    pub outputs: u64,
    /// Mean ε over the outputs on the 30-s grid.
    pub mean: Option<f64>,
    /// How many: n, the independent samples of the bounds.
    pub samples: u64,
    /// χ²(3n)/n, 2.5 % and 97.5 %.
    pub bounds_95: Option<[f64; 2]>,
    /// Mean (e_k/σ_k)² per body axis over the grid samples (1 if that
    /// axis's σ is honest): which axis a mean ε off its bounds comes from.
    pub mean_per_axis: Option<[f64; 3]>,
    /// χ²(n)/n, 2.5 % and 97.5 %: the bounds of each per-axis mean.
    pub bounds_95_per_axis: Option<[f64; 2]>,
    /// `mean` within `bounds_95`.
    pub inside: Option<bool>,
}

/// Attitude and bias NEES accumulators of the astro-corrected and the
/// inertial-only outputs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NeesStats {
    pub attitude_astro: NeesAccumulator,
    pub attitude_inertial: NeesAccumulator,
    pub bias_astro: NeesAccumulator,
    pub bias_inertial: NeesAccumulator,
}

/// One output's errors and σ, as [`NeesStats::add`] takes them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NeesInput {
    pub t_run: f64,
    /// ADS_Mode: 1 astro-corrected, 2 inertial-only (others are not scored).
    pub mode: u8,
    pub attitude_error: [f64; 3],
    pub attitude_sigma: Option<[f64; 3]>,
    pub bias_error: Option<[f64; 3]>,
    pub bias_sigma: Option<[f64; 3]>,
}

impl NeesStats {
    pub fn add(&mut self, input: &NeesInput, output_period_s: f64) {
        let grid = on_grid(input.t_run, output_period_s);
        let (attitude, bias) = match input.mode {
            1 => (&mut self.attitude_astro, &mut self.bias_astro),
            2 => (&mut self.attitude_inertial, &mut self.bias_inertial),
            _ => return,
        };
        if let Some(e) = input
            .attitude_sigma
            .and_then(|s| nees_per_axis(&input.attitude_error, &s))
        {
            attitude.add_axes(&e, grid);
        }
        if let (Some(error), Some(sigma)) = (input.bias_error, input.bias_sigma) {
            if let Some(e) = nees_per_axis(&error, &sigma) {
                bias.add_axes(&e, grid);
            }
        }
    }

    pub fn merge(&mut self, other: &NeesStats) {
        self.attitude_astro.merge(&other.attitude_astro);
        self.attitude_inertial.merge(&other.attitude_inertial);
        self.bias_astro.merge(&other.bias_astro);
        self.bias_inertial.merge(&other.bias_inertial);
    }

    pub fn report(&self) -> NeesReport {
        NeesReport {
            attitude_astro: self.attitude_astro.report(),
            attitude_inertial: self.attitude_inertial.report(),
            bias_astro: self.bias_astro.report(),
            bias_inertial: self.bias_inertial.report(),
        }
    }
}

/// NEES of one phase, per class (None: no output of the class had a σ).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NeesReport {
    pub attitude_astro: Option<NeesFigures>,
    pub attitude_inertial: Option<NeesFigures>,
    pub bias_astro: Option<NeesFigures>,
    pub bias_inertial: Option<NeesFigures>,
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn bounds_match_chi_square_quantiles() {
        // χ²(300) 2.5 % / 97.5 % quantiles are 253.9 and 349.9 (tables).
        let [lo, hi] = mean_bounds_95(3.0, 100).unwrap();
        assert!((lo * 100.0 - 253.9).abs() < 0.3, "{lo}");
        assert!((hi * 100.0 - 349.9).abs() < 0.3, "{hi}");
        assert!(mean_bounds_95(3.0, 0).is_none());
    }

    #[test]
    fn only_outputs_nearest_the_grid_are_samples() {
        assert!(on_grid(60.0, 0.125));
        assert!(on_grid(59.95, 0.125));
        assert!(!on_grid(60.0625, 0.125));
        assert!(!on_grid(75.0, 0.125));
    }

    #[test]
    fn nees_needs_a_positive_sigma_and_sums_the_axes() {
        assert_eq!(nees(&[1.0, 2.0, 2.0], &[1.0, 2.0, 1.0]), Some(6.0));
        assert_eq!(nees(&[1.0, 2.0, 2.0], &[1.0, 0.0, 1.0]), None);
        let mut stats = NeesStats::default();
        for k in 0..=240 {
            stats.add(
                &NeesInput {
                    t_run: k as f64 * 0.125,
                    mode: 1,
                    attitude_error: [1.0, 1.0, 1.0],
                    attitude_sigma: Some([1.0; 3]),
                    bias_error: None,
                    bias_sigma: None,
                },
                0.125,
            );
        }
        let report = stats.report();
        let a = report.attitude_astro.unwrap();
        assert_eq!((a.outputs, a.samples), (241, 2));
        assert_eq!(a.mean, Some(3.0));
        assert_eq!(a.mean_per_axis, Some([1.0; 3]));
        assert!(report.bias_astro.is_none() && report.attitude_inertial.is_none());
    }
}
